"""``nox -s tune``: re-run the LQR weight search and store the tuned weights.

Writes ``twr/data/tuned_weights.json``: for each interpretation and controller
the weights (``"weights"``, read by :func:`twr.lqr.tuned_weights`) and the
record of the search (``"tuning"``): the tuning surfaces, the reading's
validity limits, the cost, the settings of the search (seed, bounds,
generations, population, updating, margin, pole limit), the tuned design's
fastest closed-loop pole, its run on each surface (outcome, settling time,
validity), whether it is physically valid on every surface, and every weight at
an edge of the box with the cost one decade beyond it
(:func:`twr.tuning.edge_weights`).  The file holds no wall-clock figure:
the same search gives the same bytes (the log gives the times).

**Serial or on the campaign engine, the same search.**  The session always
uses SciPy's ``updating="deferred"``: each generation is evaluated as a whole,
in this process (the default) or on a Dask cluster with ``--workers N`` or
``--scheduler ADDRESS`` (:class:`study.campaign.Engine` as SciPy's map-like
``workers``); for a given seed the weights are the same on any number of
workers (``tests/test_campaign.py``).  The library's ``updating="immediate"``
(one trial at a time) is a different search and is serial only.

**The box** is :data:`twr.tuning.LOG10_BOUNDS` (``log10 w in [-4, 10]``; the
earlier ``[-3, 4]`` decided the designs: :mod:`twr.tuning` says why it
changed); ``--log10-bounds`` searches another for comparison.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from contextlib import nullcontext
from pathlib import Path
from typing import Any

import numpy as np

from study.common.provenance import provenance
from study.common.session import (
    EXIT_BAD_INPUT,
    EXIT_OK,
    InputError,
    check_scheduler_address,
    quiet_libraries,
    setup_console,
)
from twr.interpretation import INTERPRETATIONS, resolve
from twr.lqr import PAPER_CONTROLLERS
from twr.tuning import LOG10_BOUNDS, MapLike, Objective, TuningProblem, edge_weights, evaluate, tune

__all__ = ["main", "OUT", "OBJECTIVE", "tuning_record"]

OUT = Path(__file__).resolve().parents[2] / "twr" / "data" / "tuned_weights.json"

OBJECTIVE = (
    "sum over the tuning surfaces of a run's performance: settling time (2% band) if settled; "
    "(T + tau) + T |theta(T)|/theta_f if upright but unsettled; 2 (T + tau) + (T - t_fall) if fallen; plus "
    "0.01 * sum min(|theta|, theta_f)/|theta0| dt < tau = 0.01 (T + dt) theta_f/|theta0| (T = 10 s, theta0 = 10 deg, "
    "theta_f = 45 deg); B = the number n of surfaces x 3 (T + tau) bounds a valid design's sum. Each physically "
    "invalid run (lift-off, friction beyond the no-slip floor's, wheel speed beyond the no-load speed; twr.validity) "
    "adds L (1 + e/(1 + e)), L = (n + 1) B and e its relative excess over the limits, so any valid design beats any "
    "invalid one; a valid run within 5% of a limit adds B e_m/(1 + e_m), e_m its excess over the limits tightened "
    "by 5%. A design whose fastest closed-loop pole exceeds omega_s/20 (314 rad/s at 1 kHz) is not simulated and "
    "costs (2n + 1) L + L e_p/(1 + e_p), e_p the pole's relative excess; a failed LQR costs (2n + 2) L (twr.tuning)."
)


def main(argv: list[str] | None = None) -> int:
    """``python -m study.tune [--maxiter N] ... [--workers N | --scheduler ADDRESS]``; returns the exit code."""
    ap = argparse.ArgumentParser(prog="python -m study.tune", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--maxiter", type=int, default=30, help="differential-evolution generations")
    ap.add_argument("--popsize", type=int, default=12, help="population per dimension")
    ap.add_argument("--seed", type=int, default=2010)
    ap.add_argument("--log10-bounds", type=float, nargs=2, default=LOG10_BOUNDS, metavar=("LOWER", "UPPER"),
                    help=f"the search box of every log10 weight (default {LOG10_BOUNDS[0]:g} {LOG10_BOUNDS[1]:g})")
    ap.add_argument("--interpretations", nargs="*", default=sorted(INTERPRETATIONS))
    ap.add_argument("--controllers", nargs="*", default=list(PAPER_CONTROLLERS))
    ap.add_argument("--output", type=Path, default=OUT)
    ap.add_argument("--workers", type=int, help="evaluate each generation on a local Dask cluster of N workers")
    ap.add_argument("--scheduler", help="evaluate each generation on an existing Dask cluster")
    ap.add_argument("--verbose", action="store_true", help="the libraries' INFO lines too")
    args = ap.parse_args(argv)
    setup_console(True)  # the search reports each design as it finishes
    quiet_libraries(args.verbose)
    try:
        if args.workers is not None and args.workers < 1:
            raise InputError(f"--workers must be >= 1, got {args.workers}")
        for name in ("maxiter", "popsize"):
            if getattr(args, name) < 1:
                raise InputError(f"--{name} must be >= 1, got {getattr(args, name)}")
        lo, hi = args.log10_bounds
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise InputError(f"--log10-bounds must be finite with LOWER < UPPER, got {lo:g} {hi:g}")
        if args.scheduler is not None:
            args.scheduler = check_scheduler_address(args.scheduler)
        for name in args.interpretations:
            resolve(name)
        for name in args.controllers:
            if name not in PAPER_CONTROLLERS:
                raise InputError(f"unknown controller {name!r}; known: {list(PAPER_CONTROLLERS)}")
    except (InputError, KeyError) as exc:
        print(f"tune: bad input: {exc.args[0] if exc.args else exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    parallel = args.workers is not None or args.scheduler is not None

    data = json.loads(args.output.read_text()) if args.output.exists() else {"weights": {}, "tuning": {}}
    start = time.perf_counter()
    from study.campaign import Engine

    with Engine(workers=args.workers, scheduler=args.scheduler) if parallel else nullcontext() as engine:
        _tune_all(args, data, engine)
    data["objective"] = OBJECTIVE
    data["provenance"] = {k: v for k, v in provenance().items() if k != "created_utc"}  # no wall clock in the file
    args.output.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.output.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    tmp.replace(args.output)
    logging.info("wrote %s in %.1f s (%s)", args.output, time.perf_counter() - start,
                 f"{engine.info.workers} Dask workers" if parallel else "serial")
    return EXIT_OK


def tuning_record(p: Any, problem: TuningProblem, cost: float, x: np.ndarray, evaluations: int,
                  map: MapLike = map) -> dict[str, Any]:  # noqa: A002
    """The record of one tuning: settings, the tuned design's runs and validity, and its edge weights.

    Parameters
    ----------
    p, problem
        The plant and what was tuned.
    cost, x, evaluations
        The search's best cost, its decision vector and the number of evaluations.
    map
        How the edge probes (one evaluation per edge weight) are evaluated.
    """
    ev = evaluate(p, problem, problem.weights(x))
    edges = edge_weights(problem, x, cost, Objective(p, problem), map=map)
    return {
        "surfaces": list(problem.surfaces),
        "cost": cost,
        "evaluations": evaluations,
        "seed": problem.seed,
        "maxiter": problem.maxiter,
        "popsize": problem.popsize,
        "updating": problem.updating,
        "log10_bounds": list(problem.log10_bounds),
        "edge_tolerance_decades": problem.edge_tolerance_decades,
        "tilt_deg": problem.tilt_deg,
        "control_rate_hz": problem.sim.control_rate_hz,
        "duration_s": problem.sim.duration_s,
        "validity_limits": problem.limits.record(),
        "margin": problem.margin,
        "valid_bound": problem.valid_bound,
        "bandwidth_ratio": problem.bandwidth_ratio,
        "pole_limit_rad_s": problem.pole_limit_rad_s,
        "fastest_pole_rad_s": ev.fastest_pole_rad_s,
        "within_bandwidth": ev.within_bandwidth,
        "physically_valid": ev.physically_valid,
        "valid_on": {r.surface: r.validity.physically_valid for r in ev.runs},
        "runs": [r.record() for r in ev.runs],
        "edges": [e.record() for e in edges],
    }


def _tune_all(args: argparse.Namespace, data: dict, engine: Any) -> None:
    for conf in args.interpretations:
        p = resolve(conf)
        for ctrl in args.controllers:
            problem = TuningProblem.for_interpretation(ctrl, conf, seed=args.seed, maxiter=args.maxiter,
                                                       popsize=args.popsize, log10_bounds=tuple(args.log10_bounds),
                                                       updating="deferred")
            logging.info("tuning %s under %s on %s", ctrl, conf, "+".join(problem.surfaces))
            res = tune(p, problem, map=engine)
            rec = tuning_record(p, problem, res.cost, problem.decision(res.weights), res.evaluations,
                                map=engine if engine is not None else map)
            data["weights"].setdefault(conf, {})[ctrl] = res.weights.as_dict()
            data["tuning"].setdefault(conf, {})[ctrl] = rec
            invalid = [s for s, ok in rec["valid_on"].items() if not ok]
            logging.info("  -> q=%s r=%s cost=%.4f (%d evaluations, %.1f s); %s; edges: %s",
                         tuple(f"{w:.3g}" for w in res.weights.q), tuple(f"{w:.3g}" for w in res.weights.r),
                         res.cost, res.evaluations, res.wall_s,
                         "valid on every surface" if not invalid else "INVALID on " + ", ".join(invalid),
                         ", ".join(f"{e['name']} at {e['edge']}{' (binding)' if e['binding'] else ''}"
                                   for e in rec["edges"]) or "none")
