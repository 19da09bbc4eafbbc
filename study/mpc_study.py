"""NMPC study: can one optimisation-based controller at 50 Hz balance on every surface?

``python -m study.mpc_study [--quick]`` (or ``nox -s mpc_study``) writes,
atomically (a failed run leaves the previous outputs untouched):

- ``reports/out/mpc_study.pdf``: the report (:mod:`reports.mpc_report`);
- ``reports/out/mpc_study/metrics.json``: one record per run, the format of
  :func:`study.runner.metrics_record` plus ``solve_ms_median``, ``solve_ms_p95``,
  ``solve_ms_max``, ``solver_failures`` (and fallback and deadline counts);
- ``reports/out/mpc_study/session.json``: configuration, provenance, wall time.

Six parts, all on the geared plant from rest at 10 deg, at the robot's 50 Hz unless noted:

1. **main**: the three LQRs of the paper, the NMPC (IPOPT reference and RTI)
   with the model of the surface it runs on (no-slip model on the no-slip
   surface), and that NMPC's own terminal LQR (clipped), on the three surfaces;
2. **mismatch**: RTI NMPCs designed with the ice, frictionless and
   conservative low-traction (``ice_coulomb``) models, each on all three surfaces;
3. **horizon**: N = 10, 25, 50 (and 100 in the full study) on ice, both methods
   with the LQR terminal cost and the RTI without it, with the closed-loop cost
   and the solve times;
4. **failures**: a run with IPOPT starved of iterations and one with IPOPT held
   to the 20 ms budget (late solutions discarded), to show the fallback;
5. **lqr_1khz**: the LQRs at the paper's 1 kHz, for reference;
6. **recovery**: the largest initial tilt each controller recovers from
   (bisection; in ``session.json``).

``--quick`` shortens the runs (3 s instead of 10 s) and the sweep, for CI.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from mpc import MPCConfig, MPCController, make_nmpc
from mpc.controller import shared_ocp, summarize_stats
from mpc.problem import cost_outputs, terminal_lqr
from study.extras import EXTRA_CONTROLLERS
from study.io import staged_outputs, write_json
from study.provenance import provenance
from study.recovery import largest_recovered_tilt
from study.runner import Run, metrics_record
from twr.controller import Controller, LinearStateFeedback
from twr.interpretation import get_interpretation, resolve
from twr.lqr import PAPER_CONTROLLERS, design, tuned_weights
from twr.metrics import tilt_metrics
from twr.params import PlantParams
from twr.simulate import SimConfig, SimResult, simulate
from twr.state import initial_state
from twr.surfaces import PAPER_SURFACES, get_surface

__all__ = ["StudySettings", "MPCStudy", "run_mpc_study", "main", "closed_loop_cost"]

log = logging.getLogger("study.mpc_study")

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "reports" / "out"
CONFIGURATION = "geared"
MISMATCH_MODELS = ("ice", "frictionless", "ice_coulomb")
MATCHED_MODEL = {"no_slip": "no_slip", "ice": "ice", "frictionless": "frictionless"}


@dataclass(frozen=True)
class StudySettings:
    """What the study runs (``quick`` for CI)."""

    quick: bool = False
    initial_tilt_deg: float = 10.0
    control_rate_hz: float = 50.0
    mpc: MPCConfig = field(default_factory=MPCConfig)

    @property
    def duration_s(self) -> float:
        return 3.0 if self.quick else 10.0

    @property
    def horizons(self) -> tuple[int, ...]:
        return (10, 25, 50) if self.quick else (10, 25, 50, 100)

    @property
    def sim(self) -> SimConfig:
        return SimConfig(duration_s=self.duration_s, control_rate_hz=self.control_rate_hz)

    def as_dict(self) -> dict[str, Any]:
        return {"quick": self.quick, "configuration": CONFIGURATION, "initial_tilt_deg": self.initial_tilt_deg,
                "duration_s": self.duration_s, "control_rate_hz": self.control_rate_hz,
                "horizons": list(self.horizons), "mpc": self.mpc.as_dict(),
                "plant_integrator": self.sim.integrator_record()}


@dataclass
class MPCStudy:
    """All runs of the study, by part."""

    settings: StudySettings
    plant: PlantParams
    runs: dict[str, list[Run]] = field(default_factory=dict)
    stats: dict[tuple[str, str, str], list[float]] = field(default_factory=dict)  # solve times per run
    recovery: dict[str, dict[str, float]] = field(default_factory=dict)  # largest recovered tilt (deg)
    wall_s: float = 0.0

    def records(self) -> list[dict[str, Any]]:
        return [metrics_record(r) for part in self.runs.values() for r in part]


def closed_loop_cost(res: SimResult, cfg: MPCConfig, p: PlantParams) -> float:
    """The NMPC's stage cost summed over the control periods of a run: ``sum dt (y' W y + u' R u)``.

    ``y`` are the NMPC's own cost outputs (:func:`mpc.problem.cost_outputs`); the
    last sample starts no period, so it is not counted.
    """
    w = cfg.weights
    y = np.asarray(cost_outputs(p, res.z[:-1].T), dtype=float).T
    u = res.u[:-1]
    stage = np.einsum("ij,j,ij->i", y, np.diag(w.W), y) + np.einsum("ij,j,ij->i", u, np.diag(w.R), u)
    return float(res.config.dt * np.sum(stage))


def _run(part: str, name: str, ctrl: Controller, p: PlantParams, surface: str, st: StudySettings,
         extra: dict[str, Any], study: MPCStudy, total: int) -> Run:
    start = time.perf_counter()
    res = simulate(p, get_surface(surface), ctrl, initial_state(st.initial_tilt_deg), st.sim,
                   meta={"configuration": CONFIGURATION, "part": part})
    wall = time.perf_counter() - start
    metrics = tilt_metrics(res)
    rec = {"part": part, **extra, "closed_loop_cost": closed_loop_cost(res, st.mpc, p)}
    if isinstance(ctrl, MPCController):
        rec.update(summarize_stats(ctrl.stats, 1e3 / st.control_rate_hz))
        study.stats[(part, name, surface)] = [s.solve_ms for s in ctrl.stats]
    else:
        rec.update({"solve_ms_median": None, "solve_ms_p95": None, "solve_ms_max": None, "solver_failures": 0})
    run = Run(CONFIGURATION, name, surface, res, metrics, wall, rec)
    study.runs.setdefault(part, []).append(run)
    done = sum(len(v) for v in study.runs.values())
    m = metrics
    outcome = f"fell at {m.t_fall_s:.2f} s" if m.fell else (
        f"overshoot {m.overshoot_deg:.2f} deg, t_s {m.settling_time_s:.2f} s" if m.settling_time_s is not None else "not settled")
    timing = f", solve median {rec['solve_ms_median']:.2f} ms" if rec.get("solve_ms_median") is not None else ""
    log.info("[%d/%d] %-9s %-22s %-13s %s%s (%.1f s)", done, total, part, name, surface, outcome, timing, wall)
    return run


def run_mpc_study(st: StudySettings) -> MPCStudy:
    """Run the four parts of the study (see the module docstring)."""
    start = time.perf_counter()
    p = resolve(get_interpretation(CONFIGURATION))
    study = MPCStudy(st, p)
    n_main = len(PAPER_SURFACES) * (len(PAPER_CONTROLLERS) + 4)
    total = n_main + len(PAPER_CONTROLLERS) * len(PAPER_SURFACES) + len(MISMATCH_MODELS) * len(PAPER_SURFACES) + 3 * len(st.horizons) + 2
    log.info("building the NMPC problems (first use compiles the QP data with gcc; cached on disk)")
    # 1. main comparison
    for name in PAPER_CONTROLLERS:
        lqr = design(name, p, tuned_weights(CONFIGURATION, name)).feedback()
        for surface in PAPER_SURFACES:
            _run("main", name, lqr, p, surface, st, {"method": "lqr", "model_surface": None}, study, total)
    robust = EXTRA_CONTROLLERS["robust"](CONFIGURATION, p)  # the LMI design of robust_study (issue 4)
    for surface in PAPER_SURFACES:
        _run("main", "robust", robust, p, surface, st, {"method": "lmi", "model_surface": None}, study, total)
    for surface in PAPER_SURFACES:  # the NMPC's own terminal LQR, clipped: what the optimisation adds over it
        cfg = replace(st.mpc, model_surface=MATCHED_MODEL[surface])
        _, K = terminal_lqr(shared_ocp(cfg, p), p, cfg.weights)
        _run("main", "lqr_nmpc_cost", LinearStateFeedback("lqr_nmpc_cost", -K), p, surface, st,
             {"method": "lqr", "model_surface": cfg.model_surface}, study, total)
    for method in ("ipopt", "rti"):
        for surface in PAPER_SURFACES:
            cfg = replace(st.mpc, model_surface=MATCHED_MODEL[surface])
            ctrl = make_nmpc(f"nmpc_{method}", cfg, p, method)
            _run("main", f"nmpc_{method}", ctrl, p, surface, st,
                 {"method": method, "model_surface": cfg.model_surface, "horizon": cfg.horizon}, study, total)
    # 2. model mismatch (RTI)
    for model in MISMATCH_MODELS:
        cfg = replace(st.mpc, model_surface=model)
        ctrl = make_nmpc(f"nmpc_rti[{model}]", cfg, p, "rti")
        for surface in PAPER_SURFACES:
            _run("mismatch", f"nmpc_rti[{model}]", ctrl, p, surface, st,
                 {"method": "rti", "model_surface": model, "horizon": cfg.horizon}, study, total)
    # 3. horizon sweep on ice, with the LQR terminal cost (both methods) and without (RTI)
    for N in st.horizons:
        cfg = replace(st.mpc, horizon=N, model_surface="ice")
        for method in ("ipopt", "rti"):
            ctrl = make_nmpc(f"nmpc_{method}[N={N}]", cfg, p, method)
            _run("horizon", f"nmpc_{method}[N={N}]", ctrl, p, "ice", st,
                 {"method": method, "model_surface": "ice", "horizon": N, "terminal": "lqr"}, study, total)
        bare = replace(cfg, weights=replace(cfg.weights, terminal="none"))
        ctrl = make_nmpc(f"nmpc_rti_noterminal[N={N}]", bare, p, "rti")
        _run("horizon", f"nmpc_rti_noterminal[N={N}]", ctrl, p, "ice", st,
             {"method": "rti", "model_surface": "ice", "horizon": N, "terminal": "none"}, study, total)
    # 4. forced failures: IPOPT limited to 0 iterations must fall back, never crash
    cfg = replace(st.mpc, model_surface="ice")
    ctrl = make_nmpc("nmpc_ipopt[max_iter=0]", cfg, p, "ipopt", ipopt_options={"max_iter": 0})
    _run("failures", "nmpc_ipopt[max_iter=0]", ctrl, p, "ice", st,
         {"method": "ipopt", "model_surface": "ice", "horizon": cfg.horizon}, study, total)
    # ... and IPOPT held to the 20 ms budget: late solutions are discarded (depends on the machine's speed and load)
    ctrl = make_nmpc("nmpc_ipopt[deadline=20ms]", cfg, p, "ipopt", deadline_ms=1e3 / st.control_rate_hz, enforce_deadline=True)
    _run("failures", "nmpc_ipopt[deadline=20ms]", ctrl, p, "ice", st,
         {"method": "ipopt", "model_surface": "ice", "horizon": cfg.horizon}, study, total)
    # the paper's LQRs at the paper's 1 kHz, for reference
    fast = replace(st, control_rate_hz=1000.0)
    for name in PAPER_CONTROLLERS:
        lqr = design(name, p, tuned_weights(CONFIGURATION, name)).feedback()
        for surface in PAPER_SURFACES:
            _run("lqr_1khz", name, lqr, p, surface, fast, {"method": "lqr", "model_surface": None}, study, total)
    # 6. largest recoverable tilt (bisection), where planning with the limits should matter most
    study.recovery = recovery_study(st, p)
    study.wall_s = time.perf_counter() - start
    return study


RECOVERY_TOL_DEG = {True: 1.0, False: 0.5}
"""Bisection tolerance of the largest recovered tilt (deg), quick and full."""


def recovery_study(st: StudySettings, p: PlantParams) -> dict[str, dict[str, float]]:
    """Largest initial tilt (deg) from which each controller brings the robot back upright.

    Uses :func:`study.recovery.largest_recovered_tilt` (the criterion shared by every study).
    """
    sim = SimConfig(duration_s=3.0 if st.quick else 5.0, control_rate_hz=st.control_rate_hz)
    out: dict[str, dict[str, float]] = {}
    for surface in PAPER_SURFACES:
        cfg = replace(st.mpc, model_surface=MATCHED_MODEL[surface])
        nmpc = make_nmpc("nmpc_rti", cfg, p, "rti")
        candidates: dict[str, Controller] = {
            "reaction_wheel": design("reaction_wheel", p, tuned_weights(CONFIGURATION, "reaction_wheel")).feedback(),
            "lqr_nmpc_cost": LinearStateFeedback("lqr_nmpc_cost", -nmpc.K),
            "nmpc_rti": nmpc,
        }
        for name, ctrl in candidates.items():
            tilt = largest_recovered_tilt(p, get_surface(surface), ctrl, sim, tol_deg=RECOVERY_TOL_DEG[st.quick])
            out.setdefault(name, {})[surface] = tilt
            log.info("recovery  %-15s %-13s largest recovered tilt %.2f deg", name, surface, tilt)
    return out


def publish(study: MPCStudy, out_dir: Path, session: dict[str, Any]) -> tuple[Path, Path]:
    """Write the PDF and the JSON to a staging directory, then rename them into place."""
    from reports.mpc_report import build_report

    name = "mpc_study"
    with staged_outputs(out_dir, name) as staging:
        write_json(staging / "metrics.json", study.records())
        write_json(staging / "session.json", session)
        build_report(study, session).write(staging / f"{name}.pdf")
    return out_dir / f"{name}.pdf", out_dir / name / "metrics.json"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="mpc_study", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="3 s runs and a shorter horizon sweep (CI)")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output directory (default: reports/out)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    start = time.perf_counter()
    st = StudySettings(quick=args.quick)
    study = run_mpc_study(st)
    session = {"settings": st.as_dict(), "provenance": provenance(), "runs_wall_s": study.wall_s,
               "largest_recovered_tilt_deg": study.recovery,
               "cpu_count": os.cpu_count(), "load_average": list(os.getloadavg())}
    session["wall_s"] = time.perf_counter() - start
    pdf, metrics = publish(study, args.out, session)
    log.info("wrote %s and %s in %.1f s", pdf, metrics, time.perf_counter() - start)
    return 0


if __name__ == "__main__":
    sys.exit(main())
