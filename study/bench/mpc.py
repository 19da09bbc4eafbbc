"""Benchmark: the NMPC's time per control step, split RTI against a plain CasADi RTI and compiled IPOPT.

``python -m study.bench.mpc`` (or ``nox -s bench_mpc``): geared plant, ice,
N = 50, 20 ms step, closed loop from rest at 10 deg.  In one process, with the
runs interleaved (``A B C A B C ...``) so that the machine's load falls on
every method alike:

- ``rti``: the project's split real-time iteration (:mod:`mpc.rti`):
  compiled preparation after the command, feedback = one call of the dense
  condensed QP (DAQP);
- ``plain_rti``: the same Gauss-Newton step written plainly in CasADi
  (:class:`PlainRTI` below): at the measurement, shift the last solution in
  NumPy, evaluate the compiled sparse QP data (:attr:`mpc.problem.OCP.qp_data`)
  and solve the uncondensed QP with qrqp; no split;
- ``ipopt``: IPOPT to convergence with its NLP functions compiled
  (:func:`mpc.build.compiled_nlpsol`; the first use compiles for a minute or
  more, then it is cached), so the IPOPT / RTI ratio is compiled against
  compiled; ``--ipopt-vm`` adds IPOPT on the inlined SX NLP in the CasADi VM;
- ``robot``: the NMPC for the real robot (:func:`mpc.robot.make_robot_nmpc`: the
  same split RTI with the tuned RW cost, behind its offset-free estimator, two
  delay hypotheses) on Section 5's sensor (one-period IMU delay, 1 deg bias,
  noise; a seed per run): its feedback is the estimator's measurement update
  and the one QP, its preparation the two filters' predictions and the RTI's.

Every step of every run counts, the first (cold start from an LQR rollout)
included.  Printed: per method the median, p99 and max of the full step, the
feedback (measurement to command) and the preparation, pooled over the
``--repeats`` runs, with the spread of the per-run medians (min-max); the
ratios; the largest closed-loop tilt difference to IPOPT; the first build from
an empty cache (a fresh process with ``TWR_CACHE_DIR`` a new empty directory);
the machine (cpu count, load average before and after); and the targets of
issue 9 as met or missed, computed from these figures.  ``--json PATH`` also
writes them (wall-clock figures: a ``timings`` file, never ``metrics.json``).

Nothing here is asserted: the tests contain no timing.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import logging
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from mpc import MPCConfig, make_nmpc, make_robot_nmpc
from mpc.controller import shared_ocp
from mpc.problem import OCP, terminal_lqr
from mpc.rollout import rollout_function
from study.common.provenance import provenance
from twr.interpretation import resolve
from twr.params import PlantParams
from twr.rig.sensors import SECTION5_SENSOR
from twr.simulate import SimConfig, simulate
from twr.state import initial_state
from twr.surfaces import get_surface

__all__ = ["main", "PlainRTI", "TARGETS"]

log = logging.getLogger("study.bench.mpc")

TARGETS = {  # issue 9, N = 50, ice, 20 ms
    "feedback_median_ms": 0.3,
    "feedback_max_ms": 1.0,
    "step_median_ms": 1.0,
    "step_p99_ms": 3.0,
    "tilt_vs_ipopt_deg": 0.1,
    "first_build_s": 15.0,
}


class PlainRTI:
    """The real-time iteration written plainly in CasADi: the reference of the benchmark.

    Each call: shift the last solution one stage (NumPy; clipped terminal LQR
    appended), evaluate the compiled sparse QP data at it, solve the
    uncondensed QP with ``qpsol`` (``x_0`` fixed by its bounds), take the full
    step.  Everything happens between the measurement and the command.
    """

    def __init__(self, name: str, ocp: OCP, p: PlantParams, qpsol: str = "qrqp") -> None:
        self.name, self.ocp = name, ocp
        self.P, self.K = terminal_lqr(ocp, p, ocp.cfg.weights)
        self.limits = np.array([p.i_max_drive, p.i_max_rw])
        self.lbw, self.ubw = ocp.input_bounds(p)
        self.par_tail = ocp.parameters(np.zeros(ocp.nx), p, self.P, ocp.cfg.weights)[ocp.nx:]
        self.model = self.par_tail[: ocp.n_model]
        self.qp_data = ocp.qp_data
        opts: dict[str, Any] = {"error_on_fail": False}
        if qpsol == "qrqp":
            opts.update(print_iter=False, print_header=False, print_info=False, max_iter=200)
        self.qp = ca.conic(f"plain_rti_{qpsol}", qpsol, {"h": ocp.H_sparsity, "a": ocp.A_sparsity}, opts)
        self.rollout = rollout_function(ocp, True)
        self.times: list[float] = []
        self.reset()

    def reset(self) -> None:
        self.w: np.ndarray | None = None
        self.times = []

    def __call__(self, t: float, z: np.ndarray) -> np.ndarray:
        start = time.perf_counter()
        ocp = self.ocp
        if self.w is None:
            w = np.asarray(self.rollout(z, self.K, self.limits, self.model)).ravel()
        else:
            w = ocp.shift_w(self.w)
            x_last = w[ocp.x_idx[-1]]
            u_last = np.clip(-self.K @ x_last, -self.limits, self.limits)
            w[ocp.u_idx[-1]] = u_last
            w[ocp.x_idx[-1]] = np.asarray(ocp.step(x_last, u_last, self.model)).ravel()
        par = np.concatenate([z, self.par_tail])
        H, g, A, b = self.qp_data(w, par)
        lbx, ubx = self.lbw - w, self.ubw - w
        x0 = ocp.x_idx[0]
        lbx[x0] = ubx[x0] = z - w[x0]
        sol = self.qp(h=H, g=g, a=A, lba=-b, uba=-b, lbx=lbx, ubx=ubx)
        ok = self.qp.stats()["success"]
        self.w = w + np.asarray(sol["x"]).ravel() if ok else None
        u = np.clip(w[ocp.u_idx[0]] + np.asarray(sol["x"]).ravel()[ocp.u_idx[0]], -self.limits, self.limits)
        if not ok:
            u = np.clip(-self.K @ z, -self.limits, self.limits)
        self.times.append(1e3 * (time.perf_counter() - start))
        return u


def first_build_seconds(horizon: int) -> dict[str, Any]:
    """Construct the RTI controller in a fresh process with an empty compile cache; wall seconds."""
    code = ("import time, json; t0 = time.perf_counter()\n"
            "from mpc import MPCConfig, make_nmpc, make_robot_nmpc\nfrom mpc.build import last_build\n"
            "from twr.interpretation import resolve\n"
            f"make_nmpc('nmpc_rti', MPCConfig(horizon={horizon}), resolve('geared'), 'rti')\n"
            "print(json.dumps({'total_s': time.perf_counter() - t0, 'compile_s': last_build()}))\n")
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, TWR_CACHE_DIR=cache)
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
        wall = time.perf_counter() - start
    if proc.returncode != 0:
        return {"error": proc.stderr.strip()[-500:]}
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    out["process_wall_s"] = wall
    return out


def _best_ms(fn: Any, n: int = 50, rounds: int = 7) -> dict[str, float]:
    """Per-call wall time of ``fn``: the median over rounds of the mean of ``n`` calls, and the best round (ms)."""
    fn()
    per = []
    for _ in range(rounds):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        per.append(1e3 * (time.perf_counter() - t) / n)
    return {"median": float(np.median(per)), "best": float(min(per))}


def profile_step(ctrl: Any, p: PlantParams, cfg: MPCConfig) -> dict[str, dict[str, float]]:
    """Where a split RTI step's time goes, on the prepared data of a typical state (1 s into the 10 deg run).

    ``feedback`` is the whole feedback call; ``qp`` the dense QP alone (the
    same plugin called directly, same data); ``preparation`` the compiled
    preparation; ``linearisation`` the same graph with only the
    linearisation output (update, shift and Jacobians; no condensing).
    """
    from mpc.build import compiled_many
    from mpc.rti import dense_qp, prepare_graph

    sim = SimConfig(duration_s=1.0, control_rate_hz=50.0)
    res = simulate(p, get_surface("ice"), ctrl, initial_state(10.0), sim)
    z = ca.DM(res.z[-1])
    rti = ctrl.solver
    prep = rti.prepared
    fb_args = rti.feedback_arguments(z)
    prep_args = rti.preparation_arguments()
    qp = dense_qp(ctrl.ocp, ctrl.qpsol)
    red = [1, 3, 4, 5, 6]
    g = prep[3] + ca.mtimes(prep[4], (z - prep[7])[red])
    e = ca.DM(0, 1)
    lin_only = compiled_many([prepare_graph(ctrl.ocp, (0, 1))])[0]
    return {
        "feedback": _best_ms(lambda: rti.functions.feedback.call(fb_args)),
        "qp": _best_ms(lambda: qp.call([prep[2], g, e, e, e, prep[5], prep[6], e, e, e, e, e])),
        "preparation": _best_ms(lambda: rti.functions.prepare.call(prep_args)),
        "linearisation": _best_ms(lambda: lin_only.call(prep_args)),
    }


def _pool(values: list[np.ndarray]) -> dict[str, Any]:
    allv = np.concatenate(values)
    meds = [float(np.median(v)) for v in values]
    return {"median": float(np.median(allv)), "p99": float(np.percentile(allv, 99)), "max": float(np.max(allv)),
            "first_max": float(max(v[0] for v in values)),
            "run_medians_min": min(meds), "run_medians_max": max(meds), "n": int(allv.size)}


def _fmt(s: dict[str, Any]) -> str:
    return (f"{s['median']:>8.3f} {s['p99']:>8.3f} {s['max']:>8.3f}   "
            f"[{s['run_medians_min']:.3f}-{s['run_medians_max']:.3f}]")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench_mpc", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--horizon", type=int, default=50)
    ap.add_argument("--duration", type=float, default=4.0, help="seconds of closed loop per run (default 4)")
    ap.add_argument("--repeats", type=int, default=5, help="closed-loop runs per method (default 5, at least 5)")
    ap.add_argument("--qpsol", default="daqp", choices=("daqp", "qpoases", "qrqp"), help="dense QP of the RTI")
    ap.add_argument("--ipopt-vm", action="store_true", help="also IPOPT on the SX NLP in the CasADi VM")
    ap.add_argument("--no-build", action="store_true", help="skip the empty-cache build measurement")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures to this JSON file")
    args = ap.parse_args(argv)
    if args.repeats < 5:
        ap.error("--repeats must be at least 5 (the spread needs runs)")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    load_before = os.getloadavg()
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")

    build = None if args.no_build else first_build_seconds(args.horizon)
    p = resolve("geared")
    cfg = MPCConfig(horizon=args.horizon, model_surface="ice")
    sim = SimConfig(duration_s=args.duration, control_rate_hz=50.0)
    surface = get_surface("ice")
    t0 = time.perf_counter()
    ctrls: dict[str, Any] = {"rti": make_nmpc("bench_rti", cfg, p, "rti", qpsol=args.qpsol)}
    build_s = {"rti": time.perf_counter() - t0}
    t0 = time.perf_counter()
    ctrls["plain_rti"] = PlainRTI("bench_plain_rti", shared_ocp(cfg, p), p)
    build_s["plain_rti"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    log.info("building the compiled IPOPT reference (the first time compiles for a minute or more; cached)")
    ctrls["ipopt"] = make_nmpc("bench_ipopt", cfg, p, "ipopt", compile_nlp=True)
    build_s["ipopt"] = time.perf_counter() - t0
    if args.ipopt_vm:
        t0 = time.perf_counter()
        ctrls["ipopt_vm"] = make_nmpc("bench_ipopt_vm", cfg, p, "ipopt")
        build_s["ipopt_vm"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    ctrls["robot"] = make_robot_nmpc("bench_robot", p, "ice", 50.0, horizon=args.horizon)
    build_s["robot"] = time.perf_counter() - t0

    steps: dict[str, list[np.ndarray]] = {k: [] for k in ctrls}
    fb: dict[str, list[np.ndarray]] = {k: [] for k in ctrls}
    prep: dict[str, list[np.ndarray]] = {k: [] for k in ctrls}
    theta: dict[str, np.ndarray] = {}
    failures: dict[str, int] = dict.fromkeys(ctrls, 0)
    for r in range(args.repeats):
        for name, ctrl in ctrls.items():
            if name == "robot":  # on the robot's sensor (a seed per run)
                res = simulate(p, surface, ctrl, initial_state(10.0), sim, sensor=SECTION5_SENSOR, seed=r)
            else:
                res = simulate(p, surface, ctrl, initial_state(10.0), sim)
            if name == "plain_rti":
                steps[name].append(np.array(ctrl.times))
                fb[name].append(np.array(ctrl.times))
                prep[name].append(np.zeros(len(ctrl.times)))
            else:
                steps[name].append(np.array([s.solve_ms for s in ctrl.stats]))
                fb[name].append(np.array([s.feedback_ms for s in ctrl.stats]))
                prep[name].append(np.array([s.preparation_ms for s in ctrl.stats]))
                failures[name] += sum(not s.success for s in ctrl.stats)
            theta[name] = res.theta_deg
        log.info("run %d/%d done (load %.2f)", r + 1, args.repeats, os.getloadavg()[0])
    load_after = os.getloadavg()
    prof = profile_step(ctrls["rti"], p, cfg)

    summary = {k: {"step": _pool(steps[k]), "feedback": _pool(fb[k]), "preparation": _pool(prep[k]),
                   "failures": failures[k], "build_s": build_s[k]} for k in ctrls}
    tilt = {k: float(np.max(np.abs(theta[k] - theta["ipopt"]))) for k in ctrls if k not in ("ipopt", "robot")}
    rti = summary["rti"]
    ratio = {k: summary[k]["step"]["median"] / rti["step"]["median"] for k in ctrls if k != "rti"}
    ratio_fb = {k: summary[k]["feedback"]["median"] / rti["feedback"]["median"] for k in ctrls if k != "rti"}
    checks = {
        "feedback_median_ms": rti["feedback"]["median"],
        "feedback_max_ms": rti["feedback"]["max"],
        "step_median_ms": rti["step"]["median"],
        "step_p99_ms": rti["step"]["p99"],
        "tilt_vs_ipopt_deg": tilt["rti"],
        "first_build_s": None if build is None or "error" in build else build["process_wall_s"],
        "robot_feedback_median_ms": summary["robot"]["feedback"]["median"],
        "robot_feedback_max_ms": summary["robot"]["feedback"]["max"],
        "robot_step_median_ms": summary["robot"]["step"]["median"],
        "robot_step_p99_ms": summary["robot"]["step"]["p99"],
    }

    run_id = f"bench_mpc {stamp} commit {provenance().get('git_commit', '?')[:10]}"
    print(f"\n{run_id}")
    print(f"machine: cpu_count {os.cpu_count()}, load average {', '.join(f'{v:.2f}' for v in load_before)} (before), "
          f"{', '.join(f'{v:.2f}' for v in load_after)} (after)")
    print(f"problem: geared, ice, N = {args.horizon}, 20 ms step, {args.repeats} x {args.duration:g} s closed loop "
          f"from 10 deg per method, interleaved; every step counted, first steps included")
    print(f"\n{'ms per step':<12} {'':<12} {'median':>8} {'p99':>8} {'max':>8}   [per-run medians min-max]")
    for k, s in summary.items():
        for part in ("step", "feedback", "preparation"):
            print(f"{k if part == 'step' else '':<12} {part:<12} {_fmt(s[part])}")
    print("\nfirst step (max over runs): "
          + ", ".join(f"{k} {s['step']['first_max']:.2f} ms" for k, s in summary.items()))
    print("failed solves: " + ", ".join(f"{k} {v}" for k, v in failures.items()))
    print("construction in this process (warm cache): " + ", ".join(f"{k} {v:.1f} s" for k, v in build_s.items()))
    for k in ratio:
        print(f"ratio {k} / rti: full step median {ratio[k]:.1f}x, measurement-to-command median {ratio_fb[k]:.1f}x")
    for k, v in tilt.items():
        print(f"largest closed-loop tilt difference {k} vs ipopt: {v:.2e} deg")
    print("where the split step's time goes (per call, median of 7 rounds of 50 calls [best round]): "
          + ", ".join(f"{k} {v['median']:.3f} ms [{v['best']:.3f}]" for k, v in prof.items())
          + f"; so the feedback is {100 * prof['qp']['median'] / prof['feedback']['median']:.0f} % QP solver, the "
          f"preparation {100 * prof['linearisation']['median'] / prof['preparation']['median']:.0f} % linearisation "
          "and the rest condensing")
    if build is not None:
        print(f"first build from an empty cache (fresh process): {json.dumps(build)}")
    print("\ntargets (issue 9; the robot NMPC's against the RTI's) on this run:")
    verdict = {}
    limits = {**TARGETS, **{f"robot_{k}": TARGETS[k] for k in ("feedback_median_ms", "feedback_max_ms",
                                                                   "step_median_ms", "step_p99_ms")}}
    for key, limit in limits.items():
        v = checks[key]
        verdict[key] = None if v is None else bool(v < limit)
        state = ("not measured" if v is None
                 else "met" if v < limit else f"missed by {v - limit:.3g} ({v / limit:.2f}x)")
        print(f"  {key:<26} {'-' if v is None else f'{v:.4g}':>10} < {limit:<6g} {state}")
    if args.json:
        data = {"run_id": run_id, "utc": stamp, "cpu_count": os.cpu_count(), "load_before": load_before,
                "load_after": load_after, "horizon": args.horizon, "repeats": args.repeats,
                "duration_s": args.duration, "summary": summary, "ratio_step_median": ratio,
                "ratio_feedback_median": ratio_fb, "tilt_vs_ipopt_deg": tilt, "profile": prof, "first_build": build,
                "targets": limits, "values": checks, "met": verdict, "provenance": provenance()}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(data, indent=2, default=str) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
