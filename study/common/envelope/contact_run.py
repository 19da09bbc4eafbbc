"""A run with the unilateral contact over its transient, and the paper's model once the contact has settled.

The unilateral contact (:mod:`twr.contact`) runs in the simulator's Python loop, about 40 times as long as the
compiled two-sided loop, and over a 10 s recovery it matters only in the first tenth of a second (where the
wheels slide or leave the ground).  :func:`contact_result` therefore runs

1. the unilateral contact for :data:`CONTACT_WINDOW_S`; if the wheels are then on the ground, with no height
   and no vertical speed, and in the ground's own mode (rolling without slip on the no-slip floor, following the
   traction law on slip ground),
2. the paper's two-sided model from that state for the rest of the run.

That is the same run as the unilateral contact throughout, up to rounding: the controllers are static state
feedback (the state at the switch is everything), and in those modes the unilateral model's equations are the
two-sided model's (:mod:`twr.contact`: STICK gives :func:`twr.dynamics.contact_forces`' ``N`` and ``F``; SLIDE on
slip ground is :func:`twr.dynamics.slip_accelerations`), as long as no transition would happen, which the
two-sided part's own validity says (``N > 0`` and, on no-slip ground, ``|F| / N <= mu_max``).  If the contact
has not settled by the end of the window, or the two-sided part leaves its assumptions, the whole run is done
with the unilateral contact.  ``tests/test_envelope.py`` checks the composed run against the full one.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from twr.contact import SLIDE, STICK, Contact
from twr.controller import Controller
from twr.params import PlantParams
from twr.rig.voltage_motor import VoltageLimitedDrive
from twr.simulate import Loads, SimConfig, SimResult, simulate
from twr.surfaces import Surface
from twr.validity import Validity, ValidityLimits, Violation

__all__ = ["CONTACT_WINDOW_S", "contact_result"]

CONTACT_WINDOW_S = 1.0
"""How long the unilateral contact runs before the switch (s): ten times the longest contact transient of the
paper's runs (flight and slide end by about 0.1 s)."""

_CONTACT_VIOLATIONS = ("lift_off", "friction")


GROUND_TOL = (1e-12, 1e-12)
"""Height (m) and its rate (m/s) taken as zero: a landing's round-off leaves about 1e-20 m/s in the rate."""


def _settled(res: SimResult, surface: Surface) -> bool:
    """On the ground at the end of ``res`` (height and its rate zero to round-off: :data:`GROUND_TOL`), in the
    ground's own mode."""
    c = res.contact
    if c is None or abs(float(c.h[-1])) > GROUND_TOL[0] or abs(float(c.h_dot[-1])) > GROUND_TOL[1]:
        return False
    return int(c.mode[-1]) == (STICK if surface.model == "no_slip" else SLIDE)


def _joined(a: SimResult, b: SimResult, cfg: SimConfig) -> SimResult:
    """``a`` (up to its last sample, which is ``b``'s first) followed by ``b``, as one result of ``cfg``'s grid.

    Only what the tilt metrics read is joined (states, currents, torques, the fall); the loads are the parts' own
    (the unilateral model's in ``a``, the two-sided model's in ``b``).  Its validity is not this object's (see
    :func:`contact_result`).
    """
    z = np.vstack([a.z[:-1], b.z])
    u = np.vstack([a.u[:-1], b.u])
    t = np.arange(z.shape[0]) * cfg.dt
    loads = Loads.given(**{k: np.concatenate([getattr(a, k)[:-1], getattr(b, k)])
                           for k in ("T_M", "T_R", "v_r", "mu", "normal_force")})
    return SimResult(t=t, z=z, u=u, fell=b.fell, t_fall=float(t[-1]) if b.fell else None, controller=a.controller,
                     surface=a.surface, config=cfg, meta=dict(a.meta, joined_at_s=float(a.t[-1])), loads=loads,
                     surface_model=a.surface_model, limits=a.limits)


def _joined_validity(a: Validity, b: Validity, t_switch: float) -> Validity:
    shifted = tuple(Violation(v.name, t_switch + v.t_s) for v in b.validity_violations)
    found: dict[str, Violation] = {}
    for v in (*a.validity_violations, *shifted):
        found.setdefault(v.name, v)  # the first time of each
    return Validity(
        min_normal_force_N=min(a.min_normal_force_N, b.min_normal_force_N),
        max_friction_utilisation=max(a.max_friction_utilisation, b.max_friction_utilisation),
        max_relative_wheel_speed_rad_s=max(a.max_relative_wheel_speed_rad_s, b.max_relative_wheel_speed_rad_s),
        no_load_wheel_speed_rad_s=a.no_load_wheel_speed_rad_s,
        physically_valid=not found,
        validity_violations=tuple(found.values()),
        contact_run=True,
        flight_time_s=a.flight_time_s,
        max_height_m=a.max_height_m,
        slide_time_s=a.slide_time_s,  # the two-sided part rolls without slip (no-slip) or has none to count (slip)
    )


def contact_result(p: PlantParams, surface: Surface, ctrl: Controller, z0: np.ndarray, cfg: SimConfig,
                   contact: Contact, drive: VoltageLimitedDrive | None, limits: ValidityLimits,
                   window_s: float = CONTACT_WINDOW_S) -> tuple[SimResult, Validity, str]:
    """The run of ``ctrl`` from ``z0`` with the unilateral contact (module docstring).

    Returns
    -------
    tuple
        The result (joined, or the full unilateral run), its validity, and how it was computed
        (``"contact then two-sided from W s"`` or ``"contact throughout"``).
    """
    full = None
    if window_s < cfg.duration_s:
        a = simulate(p, surface, ctrl, z0, dataclasses.replace(cfg, duration_s=window_s), drive=drive,
                     contact=contact, limits=limits)
        if a.fell:
            return a, a.validity, "contact throughout (fell in the window)"
        if _settled(a, surface):
            rest = dataclasses.replace(cfg, duration_s=cfg.duration_s - window_s, compile=True)
            b = simulate(p, surface, ctrl, a.z[-1], rest, drive=drive, limits=limits)
            if not any(v.name in _CONTACT_VIOLATIONS for v in b.validity.validity_violations):
                return _joined(a, b, cfg), _joined_validity(a.validity, b.validity, window_s), \
                    f"contact then two-sided from {window_s:g} s"
    full = simulate(p, surface, ctrl, z0, cfg, drive=drive, contact=contact, limits=limits)
    return full, full.validity, "contact throughout"
