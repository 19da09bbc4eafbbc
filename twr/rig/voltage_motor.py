"""A back-EMF-limited drive: the current controller cannot exceed its supply voltage.

Eq. 3 assumes the drivers always deliver the demanded current.  A real driver
applies a terminal voltage ``|v| <= V_s``; with the electrical time constant
neglected (milliseconds, against a 20 ms control period) the winding current
of each motor is ``i = (v - k_e N w_rel) / R``, so the deliverable current is
the window

    (-V_s - k_e N w_rel) / R  <=  i  <=  (V_s - k_e N w_rel) / R

where ``w_rel = phi_dot - theta_dot`` is the wheel speed relative to the body
(the stator is fixed to the body) and ``N`` the gear ratio.  Sec. 5.1: "the
wheels quickly reached a maximum velocity at which the motor back-EMF voltage
matched the supply voltage ... The high gear ratio of 24 ... [is] the main
contributing factor".  The paper gives no electrical values; the Segway-class
values of :data:`SEGWAY_CLASS_DRIVE` are documented one by one below.

The demanded current is first clipped to Table 1's +-5 A, then to the window,
then turned into torque by Eq. 3 (:func:`twr.motor.motor_torques`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import casadi as ca
import numpy as np

from twr import backend as bk
from twr.dynamics import closed_form_rhs
from twr.motor import motor_torques, saturate
from twr.params import PlantParams
from twr.state import PHI_DOT, THETA_DOT
from twr.surfaces import Surface

__all__ = ["VoltageLimitedDrive", "SEGWAY_CLASS_DRIVE", "current_window", "limited_currents",
           "limited_state_derivative"]


@dataclass(frozen=True)
class VoltageLimitedDrive:
    """Electrical limits of each drive motor.

    Parameters
    ----------
    supply_V
        Supply (battery) voltage available to the driver, V.
    resistance_ohm
        Winding resistance (terminal to terminal), ohm.
    k_e
        Back-EMF constant of the motor (rotor side), V s/rad; in SI units it
        equals the motor torque constant.
    gear_ratio
        Motor speed / wheel speed.
    """

    supply_V: float
    resistance_ohm: float
    k_e: float
    gear_ratio: float
    label: str = ""

    def __post_init__(self) -> None:
        for name in ("supply_V", "resistance_ohm", "k_e", "gear_ratio"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"VoltageLimitedDrive.{name} must be > 0, got {v!r}")

    @property
    def k_e_wheel(self) -> float:
        """Back-EMF per wheel speed, ``k_e N`` (V s/rad)."""
        return self.k_e * self.gear_ratio

    def no_load_speed(self) -> float:
        """Relative wheel speed (rad/s) at which the back-EMF equals the supply: no current is possible."""
        return self.supply_V / self.k_e_wheel

    def full_current_speed(self, current_A: float) -> float:
        """Largest relative wheel speed (rad/s) at which ``current_A`` can still be driven."""
        return (self.supply_V - self.resistance_ohm * current_A) / self.k_e_wheel

    def record(self) -> dict[str, Any]:
        out = asdict(self)
        out.update(no_load_wheel_speed_rad_s=self.no_load_speed())
        return out


SEGWAY_CLASS_DRIVE = VoltageLimitedDrive(
    # The Segway p133/i167 HT runs from a nominal 72 V battery pack (NiMH, later Li-ion).
    supply_V=72.0,
    # Low-voltage, high-current servo of ~1-2 kW: a few tenths of an ohm; at 5 A the
    # resistive drop (1.5 V) is small beside the back-EMF, so the value matters little.
    resistance_ohm=0.3,
    # Table 1's K_t,M = 1.5 N m/A at the wheel divided by the gear ratio 24 of Sec. 5.1
    # (the "geared" interpretation); in SI units k_e = k_t.
    k_e=1.5 / 24.0,
    # Sec. 5.1: "The high gear ratio of 24 in the drive wheels".
    gear_ratio=24.0,
    label="Segway-class: 72 V, 0.3 ohm, k_e = 0.0625 V s/rad, N = 24",
)
"""Plausible values for the paper's Segway p133 HT drive (no-load wheel speed 48 rad/s, 9.4 m/s)."""


def current_window(drive: VoltageLimitedDrive, w_rel: Any) -> tuple[Any, Any]:
    """``(i_lo, i_hi)``: the currents (A) a driver at ``+-V_s`` can sustain at relative wheel speed ``w_rel``."""
    emf = drive.k_e_wheel * w_rel
    return (-drive.supply_V - emf) / drive.resistance_ohm, (drive.supply_V - emf) / drive.resistance_ohm


def _clip(x: Any, lo: Any, hi: Any) -> Any:
    if bk.is_symbolic(x, lo, hi):
        return ca.fmin(ca.fmax(x, lo), hi)
    return np.minimum(np.maximum(x, lo), hi)


def limited_currents(p: PlantParams, drive: VoltageLimitedDrive | None, z: Any, u: Any) -> tuple[Any, Any]:
    """Currents actually flowing: Table 1 limits, then (drive only) the voltage window."""
    u_d, u_r = saturate(p, u[0], u[1])
    if drive is not None:
        lo, hi = current_window(drive, z[PHI_DOT] - z[THETA_DOT])
        u_d = _clip(u_d, lo, hi)
    return u_d, u_r


def limited_state_derivative(p: PlantParams, surface: Surface, z: Any, u: Any, drive: VoltageLimitedDrive | None,
                             f_push: Any = None) -> Any:
    """:func:`twr.dynamics.state_derivative` with the drive's voltage limit (``drive=None``: identical)."""
    u_d, u_r = limited_currents(p, drive, z, u)
    T_M, T_R = motor_torques(p, z, u_d, u_r)
    return closed_form_rhs(p, surface, z, T_M, T_R, f_push)
