r"""The largest share of the campaign's spread a robust design can be certified over.

The polytope of :mod:`twr.robust.polytope` is built from the eight Table 1
tolerances of :mod:`twr.tolerances`.  Scaling every one of them about the
nominal plant by a factor ``rho`` in ``(0, 1]`` (:func:`twr.tolerances.scaled`:
``value = nominal (1 + rho x)``, ``x`` in the tolerance's range; ``rho = 1`` is
the campaign's full spread) gives a family of polytopes that shrink to the
nominal plant.  What the certificate needs apart from the plant is kept whole at
every ``rho``: the traction sector ``0 <= mu / v_r <= k_max`` of every tolerated
ice law (:func:`twr.robust.polytope.ice_slope_max`) and no-slip ground, and any
constant COM offset and tilt-sensor bias (handled exactly by the gain's
structure, :mod:`twr.robust.spread_certificate`).

:func:`largest_rho` bisects on ``rho`` with the cheap test of
:func:`twr.robust.spread_design.quadratic_feasibility` (one SDP per ground and
``rho``: some gain makes every vertex quadratically stable with the design's
decay).  That test is *necessary* for the synthesis, so the ``rho`` it finds is an
upper bound of what the synthesis can certify; the synthesis is then run at that
``rho`` (and below it, if it fails there: :func:`twr.robust.spread_design.main`).
:func:`factor_limits` says which factor limits it: each factor at a trial
``rho`` with the others at a small one.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from twr.params import PlantParams
from twr.robust.spread_design import (
    DesignSettings,
    Feasibility,
    decay_feasibility,
    quadratic_feasibility,
    structured_feasibility,
)
from twr.tolerances import PLANT_FACTORS, REST_SCALE, scaled

__all__ = ["Bisection", "largest_rho", "factor_limits", "RHO_TOL"]

log = logging.getLogger(__name__)

RHO_TOL = 0.01
"""The bisection stops when the bracket of ``rho`` is narrower than this (absolute)."""


@dataclass(frozen=True)
class Bisection:
    """The bracket of the largest ``rho`` the cheap test passes, and every step (``rho`` ascending in time)."""

    feasible_rho: float | None
    """The largest ``rho`` found feasible (``None``: not even the smallest tried)."""
    infeasible_rho: float | None
    """The smallest ``rho`` found infeasible (``None``: feasible at the top of the range)."""
    steps: tuple[tuple[float, Feasibility], ...] = field(default=())
    gain: np.ndarray | None = field(default=None, compare=False)
    """The structured gain ``(2, 5)`` found at ``feasible_rho`` (the synthesis starts from it)."""

    test: str = "common"

    def as_dict(self) -> dict[str, Any]:
        return {"feasible_rho": self.feasible_rho, "infeasible_rho": self.infeasible_rho, "test": TESTS[self.test],
                "steps": [{"rho": r, **f.as_dict()} for r, f in self.steps]}


TESTS = {
    "common": "one structured gain (K w = 0) and one quadratic Lyapunov function with w as a principal axis for "
              "both grounds, decay alpha at every vertex (one SDP per rho)",
    "decay": "the synthesis's first two stages: a structured gain with one Lyapunov function of decay alpha per "
             "ground at every vertex (an alternation of SDPs per rho)",
}
"""The feasibility tests :func:`largest_rho` can bisect with."""


def largest_rho(p: PlantParams, settings: DesignSettings | None = None, k_max: float | None = None,
                low: float = 0.05, high: float = 1.0, tol: float = RHO_TOL, test: str = "decay") -> Bisection:
    """The largest ``rho`` in ``[low, high]`` that passes :func:`quadratic_feasibility` (the module docstring).

    ``high`` is tried first (feasible: done); then ``rho`` is halved until it passes (none down to ``low``: the
    result says so), and the bracket is bisected until it is narrower than ``tol``.  Each step builds the polytope
    of its ``rho`` (the slow part: a support search per facet) and solves one SDP per ground.
    """
    if not (0.0 < low < high <= 1.0) or not tol > 0:
        raise ValueError(f"need 0 < low < high <= 1 and tol > 0, got low={low!r}, high={high!r}, tol={tol!r}")
    if test not in TESTS:
        raise ValueError(f"unknown feasibility test {test!r}; known: {', '.join(TESTS)}")
    steps: list[tuple[float, Feasibility]] = []
    gains: dict[float, np.ndarray] = {}
    kind = test

    def test_at(rho: float) -> bool:
        if kind == "common":
            f, K = structured_feasibility(p, rho, k_max, settings or DesignSettings())
        else:
            ok, msg, K, decays = decay_feasibility(p, rho, k_max, settings or DesignSettings())
            f = Feasibility(ok, {"both": "feasible" if ok else msg}, {"decay_history": decays[-1] if decays else None},
                            {}, {})
        steps.append((rho, f))
        if K is not None:
            gains[rho] = K
        log.info("spread scale rho = %.4f: %s (%s)", rho, "feasible" if f.feasible else "infeasible",
                 ", ".join(f"{g} {s}" for g, s in f.status.items()))
        return f.feasible

    hi = high
    if test_at(hi):
        return Bisection(hi, None, tuple(steps), gains[hi], kind)
    lo = 0.5 * hi
    while not test_at(lo):
        hi = lo
        if lo <= low:
            return Bisection(None, hi, tuple(steps), None, kind)
        lo = max(0.5 * lo, low)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if test_at(mid):
            lo = mid
        else:
            hi = mid
    return Bisection(lo, hi, tuple(steps), gains[lo], kind)


def factor_limits(p: PlantParams, rho: float = 1.0, settings: DesignSettings | None = None,
                  k_max: float | None = None, rest: float = REST_SCALE) -> dict[str, dict[str, Any]]:
    """Per Table 1 factor, with that factor scaled by ``rho`` and the others by ``rest``: the decay-stage test
    (``decay``, the bisection's) and the necessary one (``free_gain_per_ground``)."""
    out: dict[str, dict[str, Any]] = {}
    st = settings or DesignSettings()
    for name in PLANT_FACTORS:
        tol = scaled(rho, only=name, rest=rest)
        ok, msg, _, decays = decay_feasibility(p, rho, k_max, st, tolerances=tol)
        out[name] = {"decay": {"feasible": ok, "message": msg, "decay_history": decays},
                     "free_gain_per_ground": quadratic_feasibility(p, rho, k_max, st, tolerances=tol).as_dict()}
        log.info("factor %s alone at rho = %g: decay stage %s", name, rho, "feasible" if ok else f"infeasible ({msg})")
    return out
