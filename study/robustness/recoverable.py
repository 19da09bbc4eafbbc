r"""Which campaign draws some admissible input can recover: the physical limit the controllers are measured against.

A draw of :mod:`study.robustness.spreads` fixes the plant, the ice law, the start
and the push; the surface is the campaign's.  It is *recoverable* on a surface if
some admissible input brings the robot from the draw's start, through its push, to
an upright equilibrium (the end condition of :mod:`twr.recoverability`) within the
45 deg fall threshold, with the physics of :mod:`twr.validity` kept throughout:

- the inputs: drive and RW currents within Table 1's +-5 A (the robot has both
  actuators, so a drive-only controller is measured against what both could do:
  leaving the RW idle is the controller's choice, not the robot's limit);
- the constraints: the wheels keep contact (``lift_off``), on no-slip ground the
  friction stays within :data:`twr.validity.MU_MAX_FLOOR` (``friction``), and the
  wheel speed relative to the body stays below the drive's no-load speed
  (``wheel_speed``: the ``geared`` reading's 48 rad/s, divided by the draw's torque-
  constant factor, since the back-EMF constant is the torque constant in SI units);
- the plant: the draw's (:func:`study.robustness.runs.plant_for`: body, wheel, motor
  and gear-friction factors, the COM offset, so upright means the COM above the axle)
  on the draw's ground (the ice law's drawn coefficients);
- the start: the drawn tilt and tilt rate (everything else at rest);
- the push: the draw's push (:func:`study.robustness.runs.push_for`), known in
  advance, held per 12.5 ms RK4 substep at its mean (its impulse exact);
- not the sensor: tilt bias, noise and the IMU delay are what a controller sees,
  not what the robot can do, so they do not enter.

**Exact** (:data:`EXACT`, ``recoverability_method = "ocp"``): the frontier OCP of
:mod:`twr.recoverability` for the draw (:func:`classify_exact`).  It maximises the
initial tilt ``theta*`` with everything else of the draw fixed; first without the
constraints (a relaxation: if its optimum keeps them, it is the constrained optimum
too), else with them.  Then:

- ``theta_0 > theta* + TIE_DEG``: not recoverable (no admissible input reaches the
  end condition from a tilt above ``theta*``; this needs the maximisation's optimum to
  be global, which the tests cross-check by bisection on draws);
- otherwise a feasibility problem at the drawn ``theta_0`` (warm-started from the
  maximiser) decides, and a feasible solution is the witness: recoverable.  Where it
  fails although ``theta_0 < theta* - TIE_DEG`` the draw is left unclassified
  (``recoverable`` is null, method ``"ocp_failed"``), and counted.

**Bound for the rest** (``recoverability_method = "linear_surrogate"``): the draws past
the first ``exact_draws`` of a surface are screened by the exact frontier of the model
linearised at the draw's balance (:func:`twr.recoverability.linear_frontier_deg`:
same plant, start and push, closed form), mapped to the nonlinear frontier by a
straight line fitted on the exact draws of the surface (``theta*_OCP ~ a + b
theta*_lin``).  A draw is classified by it only where its margin ``|a + b
theta*_lin - theta_0|`` exceeds :data:`BAND_FACTOR` times the largest leave-one-out
residual of that fit over the exact draws; every other draw gets the exact OCP.  What
this is sufficient for: the draws are independent and identically distributed, so a
new draw's residual exceeds the largest of ``n`` exact ones with probability at most
``1 / (n + 1)`` (exchangeability), and it must exceed ``BAND_FACTOR`` times it to
flip a verdict; with ``n >= 200`` and the factor 1.5, a screened verdict is the OCP's
own unless the new draw lies outside the fitted residuals' range by half their
maximum.  It is a statistical bound, not a proof: the count of screened draws is
reported next to the exact ones, so a reader can restrict to the exact draws.

Cost (measured 2026-12-21, 2 cores at load 11-15 from other work): 600 exact draws (``--runs 200``, three
surfaces) in 1148 s wall on two workers, about 0.4 (frictionless) to 3 s (ice) of wall time per draw in one process
at that load; the default campaign's 1000 draws need the same 600 plus the screened draws inside the band.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from study.robustness.runs import PUSH_DURATION_S, plant_for, push_for
from study.robustness.spreads import Draw
from twr.interpretation import MAIN
from twr.recoverability import (
    Case,
    FrontierOCP,
    OCPSettings,
    applicable_constraints,
    feasible_constrained,
    frontier_ocp,
    keeps,
    linear_frontier_deg,
    mirrored,
    push_forces,
    solve_constrained,
    solve_frontier,
)
from twr.rig.voltage_motor import drive_for
from twr.validity import MU_MAX_FLOOR, ValidityLimits

__all__ = [
    "ACTUATORS",
    "EXACT",
    "SURROGATE",
    "FAILED",
    "TIE_DEG",
    "BAND_FACTOR",
    "SETTLE_AFTER_PUSH_S",
    "ocp_settings",
    "draw_case",
    "classify_exact",
    "linear_frontier",
    "DrawClass",
]

ACTUATORS = "drive+rw"
"""What the robot has: a draw is recoverable if drive and RW together can recover it."""
EXACT = "ocp"
SURROGATE = "linear_surrogate"
FAILED = "ocp_failed"
TIE_DEG = 0.05
"""deg: a drawn tilt within this of the maximised ``theta*`` is decided by the feasibility problem at the tilt."""
BAND_FACTOR = 1.5
"""The surrogate classifies a draw only where its margin exceeds this times the largest leave-one-out residual."""
SETTLE_AFTER_PUSH_S = 2.5
"""s after the latest push the horizon leaves to reach the equilibrium (the frontier's horizon, 25 time constants)."""


def ocp_settings(latest_push_end_s: float) -> OCPSettings:
    """The discretisation: the frontier's 50 ms intervals, to the latest push's end + :data:`SETTLE_AFTER_PUSH_S`.

    ``latest_push_end_s``: when the latest push a draw can have ends (the spread's upper end plus the pulse), so
    that every draw of a campaign shares one problem.
    """
    base = OCPSettings()
    span = max(latest_push_end_s, 0.0) + SETTLE_AFTER_PUSH_S
    horizon = base.interval_s * math.ceil(span / base.interval_s - 1e-9)
    return OCPSettings(horizon_s=round(horizon, 9), interval_s=base.interval_s, substeps=base.substeps)


@lru_cache(maxsize=1)
def _no_load_speed() -> float:
    return float(drive_for(MAIN).no_load_speed())


def draw_case(values: dict[str, float], surface: str, duration_s: float, settings: OCPSettings) -> tuple[Case, float]:
    """The OCP case of a draw on a surface, and its initial tilt (deg); see the module docstring."""
    plant, law = plant_for(values)
    push = push_for(values, duration_s)
    if push and push[-1].t_s + push[-1].duration_s > settings.horizon_s - SETTLE_AFTER_PUSH_S + 1e-6:
        raise ValueError(f"the draw's push at {push[-1].t_s:g} s lies beyond the OCP horizon's push window "
                         f"({settings.horizon_s - SETTLE_AFTER_PUSH_S:g} s); build the settings with ocp_settings")
    case = Case(
        plant,
        law=law if surface == "ice" else None,
        constraints=applicable_constraints(surface),
        limits=ValidityLimits(mu_max_floor=MU_MAX_FLOOR,
                              no_load_wheel_speed_rad_s=_no_load_speed() / values.get("K_t", 1.0)),
        start=(0.0, math.radians(values.get("tilt_rate0_deg_s", 0.0)), 0.0, 0.0),
        push_N=push_forces(push, settings),
    )
    return case, float(values.get("tilt0_deg", 10.0))


def _problems(surface: str, settings: OCPSettings) -> tuple[FrontierOCP, FrontierOCP]:
    """The problem without the constraint rows (the relaxation, solved first) and with them."""
    # without the wheel-speed rows: under the geared drive (48 rad/s) no draw comes near the limit
    plain = frontier_ocp(surface, ACTUATORS, "relative", settings, pushes=True, speed_rows=False)
    # in the CasADi VM: needed only where the relaxation breaks a constraint (none so far under the geared drive)
    physical = frontier_ocp(surface, ACTUATORS, "relative", settings, False, physical=True, pushes=True)
    return plain, physical


@dataclass(frozen=True)
class DrawClass:
    """One draw on one surface: the verdict and what it rests on (a flat record, see :meth:`record`)."""

    draw: int
    surface: str
    recoverable: bool | None
    method: str
    tilt0_deg: float
    frontier_tilt_deg: float | None  # theta* of the OCP (physical), None where not computed
    linear_frontier_tilt_deg: float
    constraints_bind: bool | None  # whether the unconstrained optimum broke a constraint
    status: str

    def record(self) -> dict[str, Any]:
        return {
            "draw": self.draw,
            "surface": self.surface,
            "recoverable": self.recoverable,
            "recoverability_method": self.method,
            "tilt0_deg": self.tilt0_deg,
            "frontier_tilt_deg": self.frontier_tilt_deg,
            "linear_frontier_tilt_deg": self.linear_frontier_tilt_deg,
            "constraints_bind": self.constraints_bind,
            "recoverability_status": self.status,
        }


def linear_frontier(draw: Draw, surface: str, duration_s: float, settings: OCPSettings) -> tuple[float, float]:
    """``(theta*_lin, theta_0)`` in deg, both on the side the draw leans to (mirrored if it leans backwards)."""
    case, th0 = draw_case(draw.values, surface, duration_s, settings)
    if th0 < 0:
        case, th0 = mirrored(case), -th0
    return linear_frontier_deg(case, surface, ACTUATORS, settings), th0


def classify_exact(draw: Draw, surface: str, duration_s: float, settings: OCPSettings) -> DrawClass:
    """The exact verdict of the module docstring for one draw on one surface."""
    case, th0 = draw_case(draw.values, surface, duration_s, settings)
    if th0 < 0:  # the model is symmetric: solve the mirror image, which leans forwards
        case, th0 = mirrored(case), -th0
    lin = linear_frontier_deg(case, surface, ACTUATORS, settings)
    plain, physical = _problems(surface, settings)
    relaxed = dataclasses.replace(case, constraints=())
    free = solve_frontier(plain, relaxed, guess_deg=th0)
    if not free.success:  # the relaxation: infeasible there, infeasible with the constraints too
        if free.status == "Infeasible_Problem_Detected":
            return DrawClass(draw.index, surface, False, EXACT, th0, None, lin, None,
                             "no admissible tilt (infeasible from 0 deg up)")
        return DrawClass(draw.index, surface, None, FAILED, th0, None, lin, None, f"maximisation: {free.status}")
    binds = not keeps(plain, free.w, case)
    sol = solve_constrained(plain, lambda: physical, case, free)
    if not sol.success:
        return DrawClass(draw.index, surface, None, FAILED, th0, None, lin, binds, f"maximisation: {sol.status}")
    star = sol.max_tilt_deg
    if th0 > star + TIE_DEG:
        return DrawClass(draw.index, surface, False, EXACT, th0, star, lin, binds, "above the maximised tilt")
    if feasible_constrained(plain, lambda: physical, case, th0, sol.w):
        return DrawClass(draw.index, surface, True, EXACT, th0, star, lin, binds, "feasible at the drawn tilt")
    if th0 >= star - TIE_DEG:
        return DrawClass(draw.index, surface, False, EXACT, th0, star, lin, binds,
                         "at the maximised tilt, infeasible there")
    return DrawClass(draw.index, surface, None, FAILED, th0, star, lin, binds,
                     "infeasible below the maximised tilt")


# ----------------------------------------------------------------------------- the campaign's draws
Item = tuple[Draw, str, float, OCPSettings]


def exact_task(item: Item) -> dict[str, Any]:
    """One exact verdict as a record (a campaign-engine task: pure and deterministic)."""
    d, surface, duration_s, settings = item
    return classify_exact(d, surface, duration_s, settings).record()


def linear_task(item: Item) -> tuple[float, float]:
    """``(theta*_lin, theta_0)`` of one draw on one surface (a campaign-engine task)."""
    d, surface, duration_s, settings = item
    return linear_frontier(d, surface, duration_s, settings)


@dataclass(frozen=True)
class Surrogate:
    """``theta*_OCP ~ intercept + slope theta*_lin`` on one surface, and the band within which it does not decide."""

    surface: str
    intercept: float
    slope: float
    band_deg: float
    fitted_on: int

    def predict(self, theta_lin: float) -> float:
        return self.intercept + self.slope * theta_lin

    def record(self) -> dict[str, Any]:
        return {"surface": self.surface, "intercept_deg": self.intercept, "slope": self.slope,
                "band_deg": self.band_deg, "fitted_on": self.fitted_on, "band_factor": BAND_FACTOR}


MIN_FIT = 10
"""Exact draws (with a finite ``theta*``) a surface needs before its surrogate may classify anything."""


def fit_surrogate(surface: str, lin: np.ndarray, star: np.ndarray) -> Surrogate | None:
    """Least squares of ``star`` on ``lin`` and the band: :data:`BAND_FACTOR` x the largest leave-one-out residual.

    ``None`` (nothing is screened) with fewer than :data:`MIN_FIT` finite pairs.  Leave-one-out residuals of a
    straight line are ``e_i / (1 - h_ii)`` (``h``: the hat matrix), the residual each draw would have had if the
    line had been fitted without it: the exchangeability argument of the module docstring is about those.
    """
    ok = np.isfinite(lin) & np.isfinite(star)
    x, y = lin[ok], star[ok]
    if x.size < MIN_FIT or np.ptp(x) == 0:
        return None
    X = np.column_stack([np.ones_like(x), x])
    beta, *_ = np.linalg.lstsq(X, y, rcond=None)
    hat = np.einsum("ij,jk,ik->i", X, np.linalg.inv(X.T @ X), X)
    loo = (y - X @ beta) / (1.0 - hat)
    return Surrogate(surface, float(beta[0]), float(beta[1]), BAND_FACTOR * float(np.max(np.abs(loo))), int(x.size))


def classify_draws(
    draws: Sequence[Draw],
    surfaces: Sequence[str],
    duration_s: float,
    exact_draws: int,
    latest_push_s: float,
    map_fn: Callable[[Callable[[Any], Any], Iterable[Any]], Iterable[Any]] = map,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The verdict of every draw on every surface, and each surface's surrogate (see the module docstring).

    Parameters
    ----------
    draws
        The campaign's draws (draw ``i`` at position ``i``).
    surfaces
        Campaign surfaces (``no_slip``, ``ice``, ``frictionless``).
    duration_s
        The runs' length (a push at or after it is not applied, as in the runs).
    exact_draws
        The first this many draws of each surface get the exact OCP; the rest are screened by the surrogate, and
        the OCP decides those it does not.
    latest_push_s
        The latest push start any draw can have (the spread's upper end): the horizon of the one problem every
        draw shares (:func:`ocp_settings`), whatever the run's length (a push the run does not reach is not
        applied, as in the runs, and the horizon stays: one compiled problem per surface for every campaign).
    map_fn
        ``map``-like function for the tasks (the campaign engine's ``map``).

    Returns
    -------
    records, surrogates
        One record per draw and surface (:meth:`DrawClass.record`, plus ``linear_margin_deg``), in (surface,
        draw) order; one :meth:`Surrogate.record` per surface with a fit.
    """
    if exact_draws < 0:
        raise ValueError(f"exact_draws must be >= 0, got {exact_draws!r}")
    settings = ocp_settings(latest_push_s + PUSH_DURATION_S)
    items = [(d, s, duration_s, settings) for s in surfaces for d in draws]
    linear = dict(zip([(d.index, s) for d, s, _, _ in items], list(map_fn(linear_task, items)), strict=True))
    first = [it for it in items if it[0].index < exact_draws]
    done = {(r["draw"], r["surface"]): r for r in map_fn(exact_task, first)}
    surrogates: dict[str, Surrogate] = {}
    for s in surfaces:
        exact = [r for r in done.values() if r["surface"] == s and r["frontier_tilt_deg"] is not None]
        fit = fit_surrogate(s, np.array([r["linear_frontier_tilt_deg"] for r in exact], float),
                            np.array([r["frontier_tilt_deg"] for r in exact], float))
        if fit is not None:
            surrogates[s] = fit
    later: list[Item] = []
    screened: dict[tuple[int, str], dict[str, Any]] = {}
    for it in items:
        d, s = it[0], it[1]
        if d.index < exact_draws:
            continue
        lin, th0 = linear[d.index, s]
        fit = surrogates.get(s)
        margin = fit.predict(lin) - th0 if fit is not None and math.isfinite(lin) else math.nan
        if fit is not None and abs(margin) > fit.band_deg:
            screened[d.index, s] = DrawClass(d.index, s, bool(margin > 0), SURROGATE, th0, None, lin, None,
                                             "outside the surrogate's band").record()
        else:
            later.append(it)
    done.update({(r["draw"], r["surface"]): r for r in map_fn(exact_task, later)})
    done.update(screened)
    out = []
    for d, s, _, _ in items:
        rec = dict(done[d.index, s])
        fit = surrogates.get(s)
        lin, th0 = linear[d.index, s]
        rec["linear_margin_deg"] = fit.predict(lin) - th0 if fit is not None and math.isfinite(lin) else math.nan
        out.append(rec)
    return out, [surrogates[s].record() for s in surfaces if s in surrogates]
