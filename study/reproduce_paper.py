"""``nox -s reproduce_paper``: reproduce Secs. 1-5 of Jones and Stol (2010).

Checks every input before computing (study file, study name, number of control
steps, tuned weights, output directory), then computes, then writes its
*bundle* with :func:`study.io.publishing` (one atomic publication; a failed
run leaves the previous output untouched) and renders the PDF from the bundle
alone (:func:`study.io.render_pdf`):

- ``metrics.json``: one record per interpretation x controller x surface
  (deterministic: no wall-clock figure);
- ``claims.json``: each claim's ``id``, ``text``, ``configuration`` (=
  ``interpretation``), ``status``, ``holds``, ``evidence``, ``margins``;
- ``study.json``: the study, the interpretations, budgets, errata, designs, the
  main-reading criterion, the integrator and sampling checks (deterministic);
- ``session.json``: wall-clock timings, provenance, ``main_configuration`` and
  the criterion's outcome;
- ``runs/*.npz``: the time series; ``curves.npz``: the friction curves;
- ``section5/``: the Section 5 data under the main reading, ``section5_<reading>/`` under the
  alternative (paper study only); ``frontier.json`` when
  the frontier computation is available.

The paper study writes ``reproduce_paper/`` and ``reproduce_paper.pdf``; any
other study ``study_<name>/``.  Options: ``--quick`` (CI: shorter checks and
Section 5 runs), ``--study FILE`` (a study TOML file, see :mod:`study.config`),
``--out DIR``.  Exit codes: 0 done, 1 output locked by another run, 2 bad input.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import logging
import math
import multiprocessing
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from study.budget import budget
from study.claims import THRESHOLDS, evaluate_claims
from study.config import PAPER_STUDY, StudyError, StudySpec, load_study
from study.criterion import choose_main, mark_calibrated
from study.errata import check_errata
from study.io import OutputError, check_name, check_output_dir, publishing, render_pdf, write_json, write_series
from study.provenance import provenance
from study.runner import Run, controller_factories, metrics_record, run_study
from twr.friction import ICE, MagicFormula, SmoothCoulomb
from twr.interpretation import get_interpretation, resolve
from twr.lqr import design, tuned_weights
from twr.params import TABLE_1
from twr.simulate import SimConfig, simulate
from twr.state import initial_state
from twr.surfaces import get_surface

log = logging.getLogger("reproduce_paper")

ROOT = Path(__file__).resolve().parents[1]

DEFAULT_OUT = ROOT / "reports" / "out"

REFERENCE_REFINEMENT = 8
"""The integrator reference: the same RK4 with this many times more steps per control period."""


# --------------------------------------------------------------------------- #
# checks of the simulation                                                     #
# --------------------------------------------------------------------------- #


def integrator_check(
    spec: StudySpec, runs: Sequence[Run], interpretation: str, duration_s: float, refinement: int = REFERENCE_REFINEMENT
) -> list[dict[str, Any]]:
    """Compare the study's RK4 with the same RK4 at 2x and ``refinement`` x more steps per period.

    The finest run is the reference (its own error is about ``refinement^-4``
    of the study's); ``observed_order`` is ``log2(e_1 / e_2)`` with ``e_k`` the
    largest state difference of the run with ``k`` x the steps from the
    reference (4 for RK4 while the error is above round-off).
    """
    out = []
    p = resolve(get_interpretation(interpretation), spec.robot)
    factories = controller_factories(spec)
    for run in (r for r in runs if r.interpretation == interpretation):
        base = run.result.config
        dur = min(duration_s, spec.duration_s)
        z = {}
        for k in (1, 2, refinement):
            cfg = SimConfig(duration_s=dur, control_rate_hz=spec.control_rate_hz, substeps=base.substeps * k)
            res = (
                run.result
                if k == 1 and dur >= spec.duration_s
                else simulate(
                    p,
                    get_surface(run.surface),
                    factories[run.controller](interpretation, p),
                    initial_state(spec.initial_tilt_deg),
                    cfg,
                )
            )
            z[k] = res
        n = min(len(r.t) for r in z.values())
        e1 = float(np.max(np.abs(z[1].z[:n] - z[refinement].z[:n])))
        e2 = float(np.max(np.abs(z[2].z[:n] - z[refinement].z[:n])))
        th = float(np.max(np.abs(z[1].theta_deg[:n] - z[refinement].theta_deg[:n])))
        out.append(
            {
                "controller": run.controller,
                "surface": run.surface,
                "compared_over_s": float(z[1].t[n - 1]),
                "substeps": base.substeps,
                "reference_substeps": base.substeps * refinement,
                "max_abs_tilt_diff_deg": th,
                "max_abs_state_diff": e1,
                "max_abs_state_diff_2x": e2,
                "observed_order": math.log2(e1 / e2) if e1 > 0 and e2 > 0 else None,
                "same_outcome": bool(z[1].fell == z[refinement].fell),
            }
        )
    return out


def sampling_check(spec: StudySpec, runs: Sequence[Run], interpretation: str, factor: int = 4) -> list[dict[str, Any]]:
    """Re-run one interpretation with the controller sampled ``factor`` times faster and compare."""
    out = []
    p = resolve(get_interpretation(interpretation), spec.robot)
    factories = controller_factories(spec)
    for run in (r for r in runs if r.interpretation == interpretation):
        cfg = SimConfig(duration_s=spec.duration_s, control_rate_hz=factor * spec.control_rate_hz)
        fast = simulate(
            p,
            get_surface(run.surface),
            factories[run.controller](interpretation, p),
            initial_state(spec.initial_tilt_deg),
            cfg,
        )
        n = min(len(run.result.t), (len(fast.t) - 1) // factor + 1)
        diff = np.abs(fast.theta_deg[: factor * (n - 1) + 1 : factor] - run.result.theta_deg[:n])
        out.append(
            {
                "controller": run.controller,
                "surface": run.surface,
                "rate_hz": cfg.control_rate_hz,
                "max_abs_tilt_diff_deg": float(np.max(diff)),
                "same_outcome": fast.fell == run.result.fell,
            }
        )
    return out


# --------------------------------------------------------------------------- #
# deterministic context of the report                                          #
# --------------------------------------------------------------------------- #


def designs_summary(spec: StudySpec) -> dict[str, dict[str, Any]]:
    """LQR weights, gains and design poles per interpretation and paper controller."""
    out: dict[str, dict[str, Any]] = {}
    for name in spec.interpretations:
        p = resolve(get_interpretation(name), spec.robot)
        out[name] = {}
        for ctrl in spec.controllers:
            d = design(ctrl, p, tuned_weights(name, ctrl))
            out[name][ctrl] = {
                "state_names": list(d.spec.state_names),
                "q": list(d.weights.q),
                "r": list(d.weights.r),
                "K": d.K.tolist(),
                "poles": d.poles,
            }
    return out


def readings(spec: StudySpec) -> dict[str, dict[str, Any]]:
    """Per interpretation: its choices, their rationale and the resolved plant (for claims, criterion, report)."""
    out = {}
    for name in spec.interpretations:
        it = get_interpretation(name)
        out[name] = {
            "choices": it.choices(),
            "rationale": dict(it.rationale),
            "plant": resolve(it, spec.robot).as_dict(),
            "K_tR": spec.robot.K_tR,
        }
    return out


def friction_curves(v_max: float = 4.0) -> dict[str, dict[str, np.ndarray]]:
    """Fig. 4's curves: the ice law of Eq. 2 and the two fitted alternatives."""
    v = np.linspace(-v_max, v_max, 801)
    return {
        name: {"v_r": v, "mu": np.asarray(law(v), dtype=float)}
        for name, law in (("ice", ICE), ("magic_formula", MagicFormula()), ("smooth_coulomb", SmoothCoulomb()))
    }


def _spec_record(spec: StudySpec) -> dict[str, Any]:
    return {
        "name": spec.name,
        "interpretations": list(spec.interpretations),
        "controllers": list(spec.controllers),
        "extras": list(spec.extras),
        "surfaces": list(spec.surfaces),
        "initial_tilt_deg": spec.initial_tilt_deg,
        "duration_s": spec.duration_s,
        "control_rate_hz": spec.control_rate_hz,
        "robot": dataclasses.asdict(spec.robot),
        "control_steps": spec.control_steps,
        "output_name": spec.output_name,
    }


def _frontier(spec: StudySpec, main: str, quick: bool) -> list[dict[str, Any]] | None:
    """The recoverability frontier (``study.frontier.compute_frontier``) around the main reading.

    Only for the paper study (the grid is built on Table 1's robot), and only
    where ``study.frontier`` is available; ``None`` otherwise.
    """
    if spec.name != "paper":
        return None
    try:
        mod = importlib.import_module("study.frontier")
    except ImportError:
        return None
    fn = getattr(mod, "compute_frontier", None)
    if fn is None:
        log.warning("study.frontier has no compute_frontier(); frontier.json not written")
        return None
    log.info("recoverability frontier%s", " - quick (coarse grid)" if quick else "")
    return list(fn(quick=quick, main_configuration=main, named=list(spec.interpretations)))


# --------------------------------------------------------------------------- #
# the session                                                                  #
# --------------------------------------------------------------------------- #


SECTION5_READINGS = ("motor_side", "geared")
"""Readings under which Section 5 runs (in two more processes, while the study simulates): the main reading is one
of them (the criterion's choice, known only after the study), the other is the alternative reported beside it."""


def _timed_section5(quick: bool, interpretation: str) -> tuple[dict[str, Any], float]:
    """:func:`study.section5.run_section5` under one reading and its wall time (runs in another process)."""
    from study.section5 import run_section5

    t0 = time.perf_counter()
    return run_section5(quick=quick, interpretation=interpretation), time.perf_counter() - t0


def compute(spec: StudySpec, quick: bool) -> dict[str, Any]:
    """Every result of the study (plain data), with per-phase wall-clock timings under ``"timings"``."""
    timings: dict[str, float] = {}

    def lap(key: str, t0: float) -> float:
        timings[key] = time.perf_counter() - t0
        return time.perf_counter()

    t0 = time.perf_counter()
    s5_jobs: dict[str, Any] = {}
    pool = None
    if spec.includes_section5:
        # Section 5 is independent of the rest: it runs under both candidate readings in other processes while this
        # one simulates the study (its results do not depend on where it runs)
        log.info("Section 5 replica (rig, 50 Hz, sensor errors)%s under %s, in other processes",
                 " - quick" if quick else "", " and ".join(SECTION5_READINGS))
        pool = ProcessPoolExecutor(len(SECTION5_READINGS), mp_context=multiprocessing.get_context("spawn"))
        s5_jobs = {n: pool.submit(_timed_section5, quick, n) for n in SECTION5_READINGS}
    try:
        log.info(
            "study %r: %d interpretations x %d controllers x %d surfaces",
            spec.name,
            len(spec.interpretations),
            len(spec.controllers) + len(spec.extras),
            len(spec.surfaces),
        )
        skipped: list[dict[str, str]] = []
        runs = run_study(spec, skipped=skipped)
        records = [metrics_record(r) for r in runs]
        t0 = lap("runs_s", t0)
        rd = readings(spec)
        claims = evaluate_claims(records, spec.interpretations, rd)
        criterion = choose_main(claims, records, rd, list(spec.interpretations))
        mark_calibrated(claims, criterion)
        main = criterion["main_interpretation"]
        log.info("main interpretation by the criterion: %s", main)
        t0 = lap("claims_s", t0)
        log.info("integrator check: RK4 against the same RK4 at %dx the steps", REFERENCE_REFINEMENT)
        check = integrator_check(spec, runs, main, 2.0 if quick else spec.duration_s)
        t0 = lap("integrator_check_s", t0)
        sampling = sampling_check(spec, runs, main)
        t0 = lap("sampling_check_s", t0)
    except BaseException:
        if pool is not None:  # stop the Section 5 process instead of waiting for it
            pool.shutdown(wait=False, cancel_futures=True)
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.terminate()
        raise
    section5 = None
    section5_alt = None
    if s5_jobs and pool is not None:
        from study.section5_claims import section5_claims, with_alternative

        try:
            done = {n: job.result() for n, job in s5_jobs.items()}
        finally:
            pool.shutdown()
        if main not in done:  # the criterion chose a reading outside SECTION5_READINGS: run it here
            done[main] = _timed_section5(quick, main)
        section5, timings["section5_s"] = done[main]  # its own wall time, in its process
        alt = next((n for n in SECTION5_READINGS if n != main), None)
        if alt is not None:
            section5_alt, timings["section5_alternative_s"] = done[alt]
        s5_claims = section5_claims(section5)  # evaluated under the main reading; the alternative is shown beside
        if section5_alt is not None:
            with_alternative(s5_claims, section5_claims(section5_alt))
        claims += s5_claims
        t0 = lap("section5_wait_s", t0)
    frontier = _frontier(spec, main, quick)
    disagreements = None
    if frontier is not None:
        t0 = lap("frontier_s", t0)
        fn = getattr(importlib.import_module("study.frontier"), "disagreements", None)
        disagreements = fn(frontier) if fn is not None else None
    cfg = runs[0].result.config
    study = {
        "spec": _spec_record(spec),
        "quick": quick,
        "thresholds": THRESHOLDS,
        "readings": rd,
        "criterion": criterion,
        "main_interpretation": main,
        "main_configuration": main,
        "budgets": {c: budget(resolve(c, spec.robot), spec.initial_tilt_deg) for c in spec.interpretations},
        "errata": check_errata(resolve(main, spec.robot)),
        "designs": designs_summary(spec),
        "tuning": json.loads((ROOT / "twr" / "data" / "tuned_weights.json").read_text()).get("tuning", {}),
        "integrator_check": check,
        "sampling_check": sampling,
        "skipped": skipped,
        "sim": {
            "substeps": cfg.substeps,
            "dt_s": cfg.dt,
            "fall_angle_deg": cfg.fall_angle_deg,
            "duration_s": cfg.duration_s,
            "control_rate_hz": cfg.control_rate_hz,
            "reference_refinement": REFERENCE_REFINEMENT,
        },
        "friction": {
            "ice_slope_at_zero": ICE.slope_at_zero,
            "ice_peak_v_r": ICE.peak[0],
            "ice_peak_mu": ICE.peak[1],
            "ice_mu_infinity": ICE.mu_infinity,
            "ice_params": {"C1": ICE.C1, "C2": ICE.C2, "A1": ICE.A1, "A2": ICE.A2},
        },
        "min_normal_force_N": min(float(np.min(r.result.normal_force)) for r in runs),
        "table1": dataclasses.asdict(TABLE_1),
        "section5": section5 is not None,
        "section5_configuration": section5["configuration"] if section5 is not None else None,
        "section5_alternative": section5_alt["configuration"] if section5_alt is not None else None,
        "frontier": frontier is not None,
        "frontier_disagreements": disagreements,
    }
    return {
        "spec": spec,
        "runs": runs,
        "records": records,
        "claims": claims,
        "study": study,
        "section5": section5,
        "section5_alternative": section5_alt,
        "frontier": frontier,
        "timings": timings,
    }


def write_bundle(b: Path, results: dict[str, Any], quick: bool) -> None:
    """Write every file of the bundle into the staging directory ``b`` (everything but the PDF and session.json)."""
    spec: StudySpec = results["spec"]
    (b / "runs").mkdir()
    for r in results["runs"]:
        r.result.meta.update(study=spec.name, quick=quick)
        r.result.save_npz(str(b / "runs" / f"{r.interpretation}_{r.controller}_{r.surface}.npz"))
    write_json(b / "metrics.json", results["records"])
    write_json(b / "claims.json", results["claims"])
    write_json(b / "study.json", results["study"])
    write_series(b / "curves.npz", friction_curves(), {"what": "Fig. 4 friction curves: mu(v_r)"})
    if results["section5"] is not None:
        from study.section5 import write as write_section5

        write_section5(results["section5"], b / "section5")
        alt = results.get("section5_alternative")
        if alt is not None:
            write_section5(alt, b / f"section5_{alt['configuration']}")
    if results["frontier"] is not None:
        write_json(b / "frontier.json", results["frontier"])


def _render(name: str, b: Path) -> Path:
    """``b/name.pdf`` rendered from the bundle ``b`` alone (:func:`study.io.render_pdf`; ``study_NAME`` too)."""
    return render_pdf(name, b)


def check_inputs(argv_study: Path | None, out: Path) -> tuple[StudySpec, Path]:
    """Everything that can be checked before computing; raises StudyError, KeyError or OutputError."""
    spec = load_study(argv_study) if argv_study else PAPER_STUDY
    for name in spec.interpretations:
        for ctrl in spec.controllers:
            tuned_weights(name, ctrl)
    check_name(spec.output_name)
    return spec, check_output_dir(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="reproduce_paper", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="shorter checks and Section 5 runs (CI)")
    ap.add_argument("--study", type=Path, help="study TOML file (default: study/studies/paper.toml)")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output directory (default: reports/out)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    start = time.perf_counter()
    try:
        spec, out = check_inputs(args.study, args.out)
    except (StudyError, KeyError, OutputError) as exc:
        log.error("%s", exc.args[0] if isinstance(exc, KeyError) and exc.args else exc)
        return 2
    name = spec.output_name
    try:
        with publishing(out, name) as b:
            results = compute(spec, args.quick)
            t0 = time.perf_counter()
            write_bundle(b, results, args.quick)
            timings = dict(results["timings"], write_s=time.perf_counter() - t0)
            crit = results["study"]["criterion"]
            session = {
                "quick": args.quick,
                "provenance": provenance(),
                "timings": timings,
                "main_configuration": crit["main_configuration"],
                "main_interpretation": crit["main_interpretation"],
                "criterion": crit,
                "study": spec.name,
                "run_wall_s": {f"{r.interpretation}/{r.controller}/{r.surface}": r.wall_s for r in results["runs"]},
            }
            session["compute_wall_s"] = time.perf_counter() - start
            write_json(b / "session.json", session)  # rendered from: the PDF shows the compute time
            t0 = time.perf_counter()
            _render(name, b)
            timings["render_s"] = time.perf_counter() - t0
            session["timings"] = timings
            session["wall_s"] = time.perf_counter() - start
            write_json(b / "session.json", session)
    except OutputError as exc:
        log.error("%s", exc)
        return 1
    main_name = results["study"]["main_interpretation"]
    mine = [c for c in results["claims"] if c["interpretation"] == main_name]
    counts = {s: sum(1 for c in mine if c["status"] == s) for s in ("holds", "fails", "not_evaluated", "calibrated")}
    log.info(
        "wrote %s.pdf and %s/ (main interpretation %s: %s) in %.1f s",
        out / name,
        out / name,
        main_name,
        ", ".join(f"{v} {k}" for k, v in counts.items()),
        time.perf_counter() - start,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
