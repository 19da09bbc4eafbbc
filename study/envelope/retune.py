"""Does re-tuning at a point change its verdict?  A short weight search at a few points of the envelope.

The envelope designs every point's LQRs with the base reading's tuned weights
(:data:`study.common.envelope.CHOICES`).  The paper tuned each controller for its
own robot, so at a few points (:func:`check_points`: the base reading's own point,
``motor_side``'s, and the two sides of the envelope's edge in torque and in speed)
each controller is tuned again for that point's plant, by the search of
:mod:`twr.tuning` (the same objective and surfaces, seeded, on the paper's model of
Sec. 4, current demand without back-EMF, as the stored weights were), shortened to
:data:`RETUNE_MAXITER` generations of :data:`RETUNE_POPSIZE` per dimension, and the
point is judged again with the better of the new and the stored weights by that
search's objective at the point (a short search may find worse weights than the
stored ones: then the stored ones are the best known there), with its back-EMF and
validity, as in the envelope.  The no-load speed does not enter the tuning (the
paper's model has no back-EMF), so points that differ only in it share one search.
Each record says whether the verdict changed, the tuning cost of the stored and the
new weights at that point, which weights were used, and which new weights are at the
edge of the search box.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from study.common.envelope import evaluate_point
from twr.actuators import ActuatorPoint, point_of, point_plant
from twr.interpretation import MAIN, resolve
from twr.lqr import PAPER_CONTROLLERS, LQRWeights, tuned_weights
from twr.tuning import TUNING_SURFACES, TuningProblem, objective, tune

__all__ = ["RETUNE_MAXITER", "RETUNE_POPSIZE", "RETUNE_SEED", "check_points", "retune_task", "retuning_check"]

RETUNE_MAXITER = 5
"""Generations of the short search (the stored weights: 30)."""
RETUNE_POPSIZE = 6
"""Population per dimension of the short search (the stored weights: 12)."""
RETUNE_SEED = 2010
"""The seed of the stored weights' search."""

MapLike = Callable[[Callable[[Any], Any], Iterable[Any]], Iterable[Any]]

_KEYS = ("peak_drive_torque_Nm", "no_load_wheel_speed_rad_s", "gear_friction_scale", "peak_rw_torque_Nm")


def _point(rec: dict[str, Any]) -> ActuatorPoint:
    return ActuatorPoint(*(rec[k] for k in _KEYS))


def _edge(recs: Sequence[dict[str, Any]], axis: str) -> list[tuple[str, dict[str, Any]]]:
    """Along ``axis`` (records sorted by it): the first inside point and the outside one just below it."""
    recs = sorted(recs, key=lambda r: r[axis])
    for i, r in enumerate(recs):
        if r["inside"]:
            out = [(f"first inside along {axis}", r)]
            if i > 0:
                out.insert(0, (f"last outside along {axis}", recs[i - 1]))
            return out
    return []


def check_points(env: dict[str, Any], base: str = MAIN) -> list[tuple[str, ActuatorPoint]]:
    """The points of the check, each with why it was chosen (module docstring), from an envelope's grid records."""
    grid = {tuple(r[k] for k in _KEYS): r for r in env["records"]}
    out: list[tuple[str, ActuatorPoint]] = []

    def add(why: str, rec: dict[str, Any]) -> None:
        pt = _point(rec)
        if all(p != pt for _, p in out):
            out.append((why, pt))

    main = point_of(base)
    for name, pt in ((base, main), ("motor_side", point_of("motor_side"))):
        rec = grid.get(tuple(pt.record()[k] for k in _KEYS))
        if rec is not None:
            add(f"the {name} reading's point", rec)
    row = [r for r in env["records"] if (r["no_load_wheel_speed_rad_s"], r["gear_friction_scale"],
                                          r["peak_rw_torque_Nm"]) == (main.no_load_wheel_speed_rad_s,
                                                                      main.gear_friction_scale,
                                                                      main.peak_rw_torque_Nm)]
    edge_T = _edge(row, "peak_drive_torque_Nm")
    for why, rec in edge_T:
        add(f"{why} (at the {base} reading's speed, friction and RW)", rec)
    inside_T = [rec for why, rec in edge_T if why.startswith("first inside")]
    if inside_T:
        T = inside_T[0]["peak_drive_torque_Nm"]
        col = [r for r in env["records"] if (r["peak_drive_torque_Nm"], r["gear_friction_scale"],
                                              r["peak_rw_torque_Nm"]) == (T, main.gear_friction_scale,
                                                                          main.peak_rw_torque_Nm)]
        for why, rec in _edge(col, "no_load_wheel_speed_rad_s"):
            add(f"{why} (at {T:g} N m)", rec)
    return out


def retune_task(item: tuple[ActuatorPoint, str, str]) -> dict[str, Any]:
    """The short search for one controller at one point (pure): its weights, cost and evaluations."""
    point, controller, base = item
    p = point_plant(point, resolve(base))
    problem = TuningProblem(controller, TUNING_SURFACES[controller], seed=RETUNE_SEED, maxiter=RETUNE_MAXITER,
                            popsize=RETUNE_POPSIZE)
    res = tune(p, problem)
    stored = objective(p, problem, tuned_weights(base, controller))
    lo, hi = problem.log10_bounds
    logs = [math.log10(x) for x in res.weights.q] + [math.log10(x) for x in res.weights.r[1:]]
    names = [f"q{i}" for i in range(len(res.weights.q))] + [f"r{i + 1}" for i in range(len(res.weights.r) - 1)]
    return {"controller": controller, "q": list(res.weights.q), "r": list(res.weights.r), "cost": res.cost,
            "stored_cost": stored, "evaluations": res.evaluations,
            "at_box_edge": [n for n, v in zip(names, logs, strict=True) if min(v - lo, hi - v) < 1e-3 * (hi - lo)]}


def retuning_check(env: dict[str, Any], map_fn: MapLike | None = None, base: str = MAIN) -> dict[str, Any]:
    """For each of :func:`check_points`: the verdict with the stored and with re-tuned weights, and the searches."""
    mapper: MapLike = map if map_fn is None else map_fn
    points = check_points(env, base)
    # the tuning sees the plant only: one search per (torque, friction, RW torque) and controller
    plants: list[ActuatorPoint] = []
    for _, pt in points:
        key = ActuatorPoint(pt.peak_drive_torque_Nm, 1.0, pt.gear_friction_scale, pt.peak_rw_torque_Nm)
        if key not in plants:
            plants.append(key)
    items = [(pl, c, base) for pl in plants for c in PAPER_CONTROLLERS]
    searches = dict(zip([(pl, c) for pl, c, _ in items], mapper(retune_task, items), strict=True))
    grid = {tuple(r[k] for k in _KEYS): r for r in env["records"]}
    out = []
    for why, pt in points:
        pl = ActuatorPoint(pt.peak_drive_torque_Nm, 1.0, pt.gear_friction_scale, pt.peak_rw_torque_Nm)
        found = [{**searches[pl, c], "used": "re-tuned" if searches[pl, c]["cost"] < searches[pl, c]["stored_cost"]
                  else "stored"} for c in PAPER_CONTROLLERS]
        weights = {s["controller"]: (LQRWeights(q=tuple(s["q"]), r=tuple(s["r"])) if s["used"] == "re-tuned"
                                     else tuned_weights(base, s["controller"])) for s in found}
        new = evaluate_point(pt, map_fn, base=base, weights=weights)
        old = grid[tuple(pt.record()[k2] for k2 in _KEYS)]
        out.append({
            **pt.record(), "why": why,
            "stored": {k2: old[k2] for k2 in ("inside", "outcomes_matched", "n_outcomes_matched", "outcomes_missed",
                                               "physically_valid", "orderings_matched", "n_orderings_held")},
            "retuned": {k2: new[k2] for k2 in ("inside", "outcomes_matched", "n_outcomes_matched", "outcomes_missed",
                                               "physically_valid", "orderings_matched", "n_orderings_held")},
            "verdict_changed": bool(old["inside"] != new["inside"]),
            "orderings_changed": bool(old["orderings_matched"] != new["orderings_matched"]),
            "searches": found,
        })
    return {"method": (f"twr.tuning's search shortened to {RETUNE_MAXITER} generations of {RETUNE_POPSIZE} per "
                       f"dimension (seed {RETUNE_SEED}), on the point's plant without back-EMF (the paper's Sec. 4 "
                       "model, as the stored weights); the point then judged with its back-EMF and validity"),
            "maxiter": RETUNE_MAXITER, "popsize": RETUNE_POPSIZE, "seed": RETUNE_SEED, "points": out,
            "n_searches": len(items), "n_changed": sum(1 for r in out if r["verdict_changed"]),
            "n_orderings_changed": sum(1 for r in out if r["orderings_changed"])}
