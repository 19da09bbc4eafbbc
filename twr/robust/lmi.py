"""Solving LMIs with cvxpy and Clarabel: one place for tolerances, timing and status.

The solver's status is recorded but never taken as the verdict: every
certificate is re-checked in NumPy (:mod:`twr.robust.verify`).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any

import cvxpy as cp

__all__ = ["SOLVER_SETTINGS", "SolveRecord", "solve", "sym"]

SOLVER_SETTINGS: dict[str, float | int] = {
    "tol_gap_abs": 1e-8,
    "tol_gap_rel": 1e-8,
    "tol_feas": 1e-8,
    "tol_infeas_abs": 1e-8,
    "tol_infeas_rel": 1e-8,
    "max_iter": 200,
}
"""Clarabel settings used for every LMI (recorded in ``certificates.json``)."""


@dataclass(frozen=True)
class SolveRecord:
    """Outcome of one solve: cvxpy status, solver iterations and wall time."""

    status: str
    solve_time_s: float
    iterations: int | None

    @property
    def solved(self) -> bool:
        """The solver returned a point (``optimal`` or ``optimal_inaccurate``); still to be verified."""
        return self.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE)


def solve(problem: cp.Problem) -> SolveRecord:
    """Solve quietly with Clarabel; solver failures become a status, never an exception."""
    start = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=cp.CLARABEL, verbose=False, **SOLVER_SETTINGS)
        status = str(problem.status)
    except cp.error.SolverError as exc:  # numerical breakdown: not certified
        status = f"solver_error: {exc}"[:120]
    wall = time.perf_counter() - start
    stats: Any = getattr(problem, "solver_stats", None)
    iters = getattr(stats, "num_iters", None) if stats is not None else None
    return SolveRecord(status=status, solve_time_s=wall, iterations=iters)


def sym(M: cp.Expression) -> cp.Expression:
    """``(M + M^T) / 2``: tells cvxpy a matrix expression is symmetric."""
    return 0.5 * (M + M.T)
