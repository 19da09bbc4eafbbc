"""The largest initial tilt a controller recovers from, found by simulation.

One criterion for every study: a run *recovers* if it does not fall and ends
within :data:`RECOVERED_WITHIN_DEG` of upright.  The search is a bisection,
which assumes that recovery is monotone in the initial tilt.
"""

from __future__ import annotations

from twr.controller import Controller
from twr.params import PlantParams
from twr.simulate import SimConfig, simulate
from twr.state import initial_state
from twr.surfaces import Surface

__all__ = ["RECOVERED_WITHIN_DEG", "recovers", "largest_recovered_tilt"]

RECOVERED_WITHIN_DEG = 1.0
"""A run recovers if it does not fall and ends within this tilt (deg) of upright."""


def recovers(p: PlantParams, surface: Surface, ctrl: Controller, tilt_deg: float, sim: SimConfig) -> bool:
    """Whether the closed loop recovers from rest at ``tilt_deg``."""
    res = simulate(p, surface, ctrl, initial_state(tilt_deg), sim)
    return (not res.fell) and abs(float(res.theta_deg[-1])) < RECOVERED_WITHIN_DEG


def largest_recovered_tilt(
    p: PlantParams, surface: Surface, ctrl: Controller, sim: SimConfig, *, tol_deg: float = 0.1, max_deg: float = 44.0
) -> float:
    """Largest initial tilt (deg, up to ``max_deg``) recovered from, to within ``tol_deg``; 0 if not ``tol_deg``."""
    if recovers(p, surface, ctrl, max_deg, sim):
        return max_deg
    if not recovers(p, surface, ctrl, tol_deg, sim):
        return 0.0
    lo, hi = tol_deg, max_deg
    while hi - lo > tol_deg:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if recovers(p, surface, ctrl, mid, sim) else (lo, mid)
    return lo
