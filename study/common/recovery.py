"""The recovery rule of every study, and the largest initial tilt a controller recovers from.

A run *recovers* if it does not fall and ends within :data:`RECOVERED_WITHIN_DEG`
of its balance tilt (upright unless the body's centre of mass is offset).  The
search for the largest recovered tilt is a bisection, which assumes that
recovery is monotone in the initial tilt.  Given the reading's validity limits
(:func:`twr.validity.limits_for`), a run recovers only if it also stays within
them (contact kept, friction within the floor's, wheels within the motor's
no-load speed): a run outside the model's validity is no result, so never a
recovery.
"""

from __future__ import annotations

import math

import numpy as np

from twr.controller import Controller
from twr.params import PlantParams
from twr.simulate import SimConfig, SimResult, simulate
from twr.state import THETA_DOT, initial_state
from twr.surfaces import Surface
from twr.validity import ValidityLimits

__all__ = ["RECOVERED_WITHIN_DEG", "recovered", "run_recovered", "valid_recovery", "recovers", "largest_recovered_tilt"]

RECOVERED_WITHIN_DEG = 1.0
"""A run recovers if it does not fall and ends within this tilt (deg) of its balance tilt."""


def recovered(fell: bool, final_tilt_deg: float, balance_tilt_deg: float = 0.0) -> bool:
    """The rule: not fallen, and the final tilt within :data:`RECOVERED_WITHIN_DEG` of the balance tilt."""
    return (not fell) and math.isfinite(final_tilt_deg) and abs(final_tilt_deg - balance_tilt_deg) < \
        RECOVERED_WITHIN_DEG


def run_recovered(res: SimResult, balance_tilt_deg: float = 0.0) -> bool:
    """:func:`recovered` for a simulated run (its validity is judged apart: :func:`valid_recovery`)."""
    return recovered(res.fell, float(res.theta_deg[-1]), balance_tilt_deg)


def valid_recovery(res: SimResult, balance_tilt_deg: float = 0.0) -> bool:
    """Recovered (:func:`run_recovered`) and physically valid (``res.validity``: the limits it was simulated with,
    else the default ones: contact kept and friction within the floor's, no motor speed limit)."""
    return run_recovered(res, balance_tilt_deg) and res.validity.physically_valid


def recovers(p: PlantParams, surface: Surface, ctrl: Controller, tilt_deg: float, sim: SimConfig,
             rate_deg_s: float = 0.0, limits: ValidityLimits | None = None) -> bool:
    """Whether the closed loop recovers from ``tilt_deg`` with the initial tilt rate ``rate_deg_s`` (else at rest),
    within ``limits`` if given (:func:`valid_recovery`)."""
    z0 = initial_state(tilt_deg)
    z0[THETA_DOT] = np.radians(rate_deg_s)
    res = simulate(p, surface, ctrl, z0, sim, limits=limits)
    return run_recovered(res) if limits is None else valid_recovery(res)


def largest_recovered_tilt(p: PlantParams, surface: Surface, ctrl: Controller, sim: SimConfig, *,
                           tol_deg: float = 0.1, max_deg: float = 44.0, min_deg: float | None = None,
                           rate_deg_s: float = 0.0, limits: ValidityLimits | None = None) -> float | None:
    """Largest initial tilt (deg, up to ``max_deg``) recovered from, to within ``tol_deg``, by bisection.

    ``min_deg`` is the lower end of the search (default ``tol_deg``): if the
    loop does not recover from it the result is ``0.0`` for the default, and
    ``None`` when ``min_deg`` is given (e.g. ``min_deg=0`` with a large initial
    rate toward the wrong side: not even upright is recovered).  With
    ``limits``, a run outside them is not a recovery (:func:`valid_recovery`).
    """
    lo = tol_deg if min_deg is None else min_deg
    at_lo, at_max = (recovers(p, surface, ctrl, x, sim, rate_deg_s, limits) for x in (lo, max_deg))
    if min_deg is None and at_max:
        return max_deg
    if not at_lo:
        return 0.0 if min_deg is None else None
    if at_max:
        return max_deg
    hi = max_deg
    while hi - lo > tol_deg:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if recovers(p, surface, ctrl, mid, sim, rate_deg_s, limits) else (lo, mid)
    return lo
