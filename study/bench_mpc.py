"""Benchmark: NMPC solve time per control step, IPOPT reference against the real-time iteration.

``python -m study.bench_mpc`` (or ``nox -s bench_mpc``): geared plant, ice
surface, N = 50, 20 ms step, closed loop from rest at 10 deg.  Both methods run
in the same process, one after the other, each on ``--repeats`` closed-loop
runs; the first step of every run (cold start from an LQR rollout) is
included.  Prints the median, p95 and max wall time per step, their ratio
IPOPT / RTI, and the largest tilt difference between the two closed loops.

Numbers are wall times on whatever machine runs this; on a shared machine the
tails (p95, max) measure the other jobs as much as the solver.  Nothing here is
asserted: the tests contain no timing.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time

import numpy as np

from mpc import MPCConfig, make_nmpc
from mpc.controller import summarize_stats
from twr.interpretation import resolve
from twr.simulate import SimConfig, simulate
from twr.state import initial_state
from twr.surfaces import get_surface

__all__ = ["main"]

log = logging.getLogger("study.bench_mpc")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench_mpc", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--horizon", type=int, default=50)
    ap.add_argument("--duration", type=float, default=4.0, help="seconds of closed loop per run (default 4)")
    ap.add_argument("--repeats", type=int, default=2, help="closed-loop runs per method (default 2)")
    ap.add_argument("--qpsol", default="hpipm", choices=("hpipm", "qrqp", "osqp"), help="QP solver of the RTI")
    ap.add_argument("--all-qp", action="store_true", help="also time the RTI with every QP solver")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")

    p = resolve("geared")
    cfg = MPCConfig(horizon=args.horizon, model_surface="ice")
    sim = SimConfig(duration_s=args.duration, control_rate_hz=50.0)
    surface = get_surface("ice")
    variants = [("ipopt", "ipopt", {}), (f"rti/{args.qpsol}", "rti", {"qpsol": args.qpsol})]
    if args.all_qp:
        variants += [(f"rti/{q}", "rti", {"qpsol": q}) for q in ("hpipm", "qrqp", "osqp") if q != args.qpsol]
    summaries: dict[str, dict] = {}
    theta: dict[str, np.ndarray] = {}
    for label, method, kw in variants:
        build = time.perf_counter()
        ctrl = make_nmpc(f"bench_{method}", cfg, p, method, **kw)
        log.info("%s: built in %.1f s", label, time.perf_counter() - build)
        steps = []
        for _ in range(args.repeats):
            res = simulate(p, surface, ctrl, initial_state(10.0), sim)
            steps += ctrl.stats
            fails = sum(not s.success for s in ctrl.stats)
            if fails:
                log.warning("%s: %d failed solves", label, fails)
        summaries[label] = summarize_stats(steps)
        theta[label] = res.theta_deg
        log.info("%s: %d steps timed", label, len(steps))

    print(f"\nNMPC solve time per 20 ms step, geared, ice, N = {args.horizon}, {args.repeats} x {args.duration:g} s closed loop "
          f"(cpu_count {os.cpu_count()}, load average {', '.join(f'{v:.2f}' for v in os.getloadavg())})")
    print(f"{'method':<12} {'median ms':>10} {'p95 ms':>10} {'max ms':>10} {'first ms':>10} {'steps':>6}")
    stats = {k: {"median": v["solve_ms_median"], "p95": v["solve_ms_p95"], "max": v["solve_ms_max"],
                 "first": v["solve_ms_first"], "steps": v["steps"]} for k, v in summaries.items()}
    for k, s in stats.items():
        print(f"{k:<12} {s['median']:>10.3f} {s['p95']:>10.3f} {s['max']:>10.3f} {s['first']:>10.3f} {s['steps']:>6d}")
    ref = stats["ipopt"]
    for k, s in stats.items():
        if k == "ipopt":
            continue
        print(f"ratio ipopt / {k}: median {ref['median'] / s['median']:.1f}x, p95 {ref['p95'] / s['p95']:.1f}x, "
              f"max {ref['max'] / s['max']:.1f}x")
        n = min(theta["ipopt"].size, theta[k].size)
        print(f"largest closed-loop tilt difference {k} vs ipopt: {np.max(np.abs(theta[k][:n] - theta['ipopt'][:n])):.2e} deg")
    rti = stats[variants[1][0]]
    print(f"targets for the real-time variant: median < 1 ms ({'met' if rti['median'] < 1 else 'missed'}), "
          f"max < 5 ms ({'met' if rti['max'] < 5 else 'missed'}) on this run")
    print("note: IPOPT evaluates its functions in CasADi's virtual machine; the RTI's QP data is compiled C, "
          "so the ratio is partly compiled against interpreted code")
    return 0


if __name__ == "__main__":
    sys.exit(main())
