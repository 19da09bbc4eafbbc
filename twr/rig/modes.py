"""The modes of the linearised 50 Hz loop of Sec. 5.

:func:`loop_modes` linearises the one closed-loop step function that
:func:`twr.simulate.simulate` compiles and runs (plant over a period, sensor
delay line, linear controller with its state), at rest and upright, and
reports its eigenvalues, spectral radius and least-damped oscillation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from twr.controller import LinearController, LinearStateFeedback
from twr.params import PlantParams
from twr.rig.config import rig_config
from twr.rig.sensors import SensorModel
from twr.rig.voltage_motor import VoltageLimitedDrive
from twr.simulate import SimConfig, closed_loop_step
from twr.state import N_STATES
from twr.surfaces import Surface

__all__ = ["LoopModes", "loop_modes", "DEADBEAT_TOL"]

DEADBEAT_TOL = 1e-2
"""Eigenvalues with ``|lambda|`` below this are the loop's deadbeat zeros, not oscillations.

A delay line gives exact zero eigenvalues in Jordan blocks (the controller
reads a delayed value through a rank-one input), which ``eigvals`` returns as
complex numbers of size ``eps^(1/k)`` (1e-8 to 3e-4 here) with arbitrary
phases: spurious 2-8-period "modes".  A mode that decays by a factor of 100
within one period is none a sampled loop can show; every physical mode of the
Sec. 5 loops has ``|lambda| > 0.4``.
"""


@dataclass(frozen=True)
class LoopModes:
    """Eigenvalues of the linearised 50 Hz loop and its least-damped oscillation."""

    eigenvalues: np.ndarray
    spectral_radius: float  # over the modes that are not neutral (|lambda - 1| > 1e-9)
    period_s: float | None  # of the least-damped oscillatory mode
    damping: float | None  # its damping ratio (negative: growing)
    dt: float = 0.02  # control period of the eigenvalues (s)

    @property
    def stable(self) -> bool:
        return self.spectral_radius < 1.0

    def oscillatory_modes(self) -> list[tuple[float, float]]:
        """Every complex pair of the moving modes as ``(period_s, damping)``, sorted by period (shortest first).

        The least-damped pair (``period_s``) can switch between mode families (the fast delay mode and the
        slow tilt/RW mode) from one loop to the next; comparing the same family needs all of them.
        """
        ev = self.eigenvalues[(np.abs(self.eigenvalues - 1.0) > 1e-9) & (self.eigenvalues.imag > 1e-9)
                              & (np.abs(self.eigenvalues) >= DEADBEAT_TOL)]
        s = np.log(ev) / self.dt
        return sorted((float(2 * np.pi / abs(x.imag)), float(-x.real / abs(x))) for x in s)


def loop_modes(p: PlantParams, surface: Surface, controller: LinearStateFeedback | LinearController,
               delays: SensorModel | tuple[int, ...], cfg: SimConfig | None = None,
               drive: VoltageLimitedDrive | None = None) -> LoopModes:
    """Linearise the very step function the simulator runs (:func:`twr.simulate.closed_loop_step`) at rest, upright.

    ``delays``: a sensor model, or its ``delay_steps`` (4 or 7 integers, see
    :class:`~twr.rig.sensors.SensorModel`); its errors do not enter, nor do
    the delays of channels the controller does not read.  Neutral
    modes (axle position, wheel angle, an integrator the loop does not close:
    eigenvalue exactly 1) are excluded from the spectral radius.  For each
    complex pair the continuous equivalent ``s = log(lambda) / dt`` gives the
    period ``2 pi / |Im s|`` and the damping ratio ``-Re s / |s|``; the
    reported pair is the one with the smallest damping ratio (the mode that
    rings); eigenvalues below :data:`DEADBEAT_TOL` are not oscillations.
    Pass the nominal plant (``com_offset = 0``): upright at rest is then an
    equilibrium.
    """
    cfg = cfg or rig_config()
    sensor = delays if isinstance(delays, SensorModel) else SensorModel(delay_steps=tuple(delays))
    if isinstance(controller, LinearController):
        if not math.isclose(controller.dt, cfg.dt, rel_tol=1e-12):
            raise ValueError(f"controller {controller.name!r} is discretised for dt = {controller.dt} s, "
                             f"the loop runs at dt = {cfg.dt} s")
        n_xc, mats = controller.n_states, [controller.D, controller.A, controller.B, controller.C]
        if n_xc == 0:
            mats = mats[:1]
    elif isinstance(controller, LinearStateFeedback):
        n_xc, mats = 0, [controller.gain]
    else:
        raise TypeError(f"loop_modes needs a linear controller, got {type(controller).__name__}")
    # A channel the controller does not read has no effect on the loop: its delay line would only add exact zero
    # eigenvalues (nilpotent shift registers), which eigvals returns as spurious fast "oscillations" of size
    # eps^(1/d).  Those channels are modelled undelayed here; every other mode is unchanged.
    read = np.any(mats[0] != 0.0, axis=0) | (np.any(mats[2] != 0.0, axis=0) if n_xc else False)
    delays_read = tuple(d if read[j] else 0 for j, d in enumerate(sensor.state_delays))
    step = closed_loop_step(p, surface, cfg, delays=delays_read, n_xc=n_xc, drive=drive)
    n = step.size1_in(0)
    X = ca.SX.sym("X", n)
    J = ca.Function("J", [X], [ca.jacobian(step(X, np.zeros(N_STATES), *mats)[0], X)])
    ev = np.linalg.eigvals(np.asarray(J(np.zeros(n)), float))
    moving = ev[np.abs(ev - 1.0) > 1e-9]
    rho = float(np.max(np.abs(moving))) if moving.size else 0.0
    osc = moving[(np.abs(moving.imag) > 1e-9) & (np.abs(moving) >= DEADBEAT_TOL)]
    if osc.size == 0:
        return LoopModes(ev, rho, None, None, cfg.dt)
    s_all = np.log(osc) / cfg.dt
    s = s_all[np.argmin(-s_all.real / np.abs(s_all))]
    return LoopModes(ev, rho, float(2 * np.pi / abs(s.imag)), float(-s.real / abs(s)), cfg.dt)
