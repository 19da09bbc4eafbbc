"""The settings of the robot's real-time loop (Sec. 5)."""

from __future__ import annotations

from twr.simulate import SimConfig

__all__ = ["RIG_RATE_HZ", "RIG_SUBSTEPS", "rig_config"]

RIG_RATE_HZ = 50.0
"""Sec. 5, "using a sample rate of 50Hz"."""
RIG_SUBSTEPS = 8
"""RK4 steps per 20 ms period (2.5 ms; the fastest plant modes, the gear-friction time constants ``I_W / b`` and
``I_R / b``, are 64 and 71 ms)."""


def rig_config(duration_s: float = 600.0, *, fall_angle_deg: float = 45.0, compile: bool = True) -> SimConfig:
    """The :class:`~twr.simulate.SimConfig` of the robot's real-time loop: 50 Hz, RK4 with 8 steps per period."""
    return SimConfig(duration_s=duration_s, control_rate_hz=RIG_RATE_HZ, integrator="rk4", substeps=RIG_SUBSTEPS,
                     fall_angle_deg=fall_angle_deg, compile=compile)
