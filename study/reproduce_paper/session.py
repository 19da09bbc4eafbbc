"""``nox -s reproduce_paper``: reproduce Secs. 1-5 of Jones and Stol (2010).

The bundle (``reports/out/reproduce_paper/``; another study file writes ``study_NAME/``):

- ``metrics.json``: one record per interpretation x controller x surface x plant model (key ``model``:
  ``"paper"``, the paper's two-sided contact and current demand, or ``"physical"``, the unilateral Coulomb contact
  and the reading's back-EMF), each with its validity and, for the paper's controllers, its outcome over
  :data:`~study.reproduce_paper.runner.LONG_HORIZON_S` (``long_*``); no wall-clock figure;
- ``claims.json``: each claim's ``id``, ``text``, ``interpretation``, ``model``, ``status``, ``holds``,
  ``evidence``, ``margins`` (outcome claims: over the long horizon, ``run_length_*`` beside);
- ``study.json``: the study, the interpretations, budgets, errata, designs, the main-interpretation criterion
  (v2), the reference plant of the other studies and why, the validity of each reading's runs, the paper's model
  beside the physical one case by case, the integrator and sampling checks;
- ``runs/*.npz``: the time series (``NAME.npz`` the paper's model, ``NAME_physical.npz`` the physical one);
  ``curves.npz``: the friction curves;
- ``section5/``: the Section 5 replica under the main interpretation, ``section5_NAME/`` under the
  alternative (paper study only); ``frontier.json``: the recoverability frontier (paper study only);
- ``envelope.json``: the coarse actuator envelope (:mod:`study.common.envelope`; paper study only; the fine one is
  ``nox -s envelope``);
- ``session.json`` and ``session.log``: wall clock, machine, provenance (:mod:`study.common.session`).

Options (beyond the skeleton's): ``--study FILE`` (a study TOML file, see :mod:`study.reproduce_paper.spec`).
Section 5 and the frontier grid run on the campaign engine (a local Dask cluster, or ``--scheduler``) while
this process simulates the study.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from study.common.bundle import OutputError, check_name, write_json, write_series
from study.common.envelope import COARSE_GRID, compute_envelope
from study.common.records import Run, metrics_record
from study.common.session import Context, InputError, Session, run
from study.reproduce_paper.budget import budget
from study.reproduce_paper.checks import REFERENCE_REFINEMENT, integrator_check, sampling_check
from study.reproduce_paper.claims import THRESHOLDS, evaluate_claims
from study.reproduce_paper.criterion import choose_main, mark_calibrated, reference_plant
from study.reproduce_paper.errata import check_errata
from study.reproduce_paper.frontier import compute_frontier, disagreements
from study.reproduce_paper.physics import model_comparison, validity_table, verdict_changes
from study.reproduce_paper.runner import LONG_HORIZON_S, MODELS, run_study
from study.reproduce_paper.section5 import run_section5
from study.reproduce_paper.section5 import write as write_section5
from study.reproduce_paper.section5_claims import section5_claims, with_alternative
from study.reproduce_paper.spec import PAPER_STUDY, StudyError, StudySpec, load_study
from twr.friction import ICE, MagicFormula, SmoothCoulomb
from twr.interpretation import MAIN, get_interpretation, resolve
from twr.lqr import design, tuned_weights
from twr.params import TABLE_1

__all__ = ["ReproducePaper", "compute", "main", "SECTION5_INTERPRETATIONS", "run_file"]

ROOT = Path(__file__).resolve().parents[2]

SECTION5_INTERPRETATIONS = ("motor_side", "geared")
"""Interpretations under which Section 5 runs (on the campaign engine, while the study simulates): the main one is
among them (the criterion's choice, known only after the study), the other is the alternative reported beside it."""


def run_file(r: Run | dict[str, Any]) -> str:
    """The file of a run's series in the bundle: ``runs/<reading>_<controller>_<surface>[_<model>].npz``."""
    if isinstance(r, Run):
        name, ctrl, surf, model = r.interpretation, r.controller, r.surface, r.model
    else:
        name, ctrl, surf, model = r["interpretation"], r["controller"], r["surface"], r.get("model", "paper")
    return f"runs/{name}_{ctrl}_{surf}" + ("" if model == "paper" else f"_{model}") + ".npz"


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


def _timed_section5(quick: bool, interpretation: str) -> tuple[dict[str, Any], float]:
    """:func:`~study.reproduce_paper.section5.run_section5` under one interpretation, and its wall time."""
    t0 = time.perf_counter()
    return run_section5(quick=quick, interpretation=interpretation), time.perf_counter() - t0


def compute(spec: StudySpec, ctx: Context) -> dict[str, Any]:
    """Every result of the study (plain data); wall-clock figures go to ``ctx.timings`` and ``"run_wall_s"``."""
    quick = ctx.quick
    paper = spec.includes_section5
    s5_jobs = {}
    if paper:  # independent of the rest: the longest tasks, first on the engine's workers
        engine = ctx.engine()
        s5_jobs = {n: engine.submit(_timed_section5, quick, n, name=f"section5-{n}") for n in SECTION5_INTERPRETATIONS}
    n_runs = len(MODELS) * len(spec.interpretations) * (len(spec.controllers) + len(spec.extras)) * len(spec.surfaces)
    skipped: list[dict[str, str]] = []
    with ctx.phase("simulate the study", total=n_runs) as bar:  # every case on the campaign engine's workers
        engine = ctx.engine()
        runs = run_study(spec, skipped=skipped, on_run=lambda run: bar.update(), models=MODELS,
                         long_horizon_s=LONG_HORIZON_S,
                         map_fn=lambda fn, items: engine.map(fn, items, batches_per_worker=8, name="cases"))
    paper_runs = [r for r in runs if r.model == "paper"]
    records = [metrics_record(r) for r in runs]
    with ctx.phase("claims and the main interpretation", unit="claim"):
        rd = readings(spec)
        claims = evaluate_claims(records, spec.interpretations, rd)
        criterion = choose_main(claims, records, rd, list(spec.interpretations))
        mark_calibrated(claims, criterion)
        main = criterion["main_interpretation"]
    with ctx.phase("integrator and sampling checks", unit="check"):
        check = integrator_check(spec, paper_runs, main, 2.0 if quick else spec.duration_s)
        sampling = sampling_check(spec, paper_runs, main)
    frontier = None
    if paper:
        with ctx.phase("recoverability frontier", unit="task"):
            frontier = compute_frontier(quick=quick, map_fn=ctx.engine(), main_interpretation=main,
                                        named=list(spec.interpretations))
    envelope = None
    if paper:  # the actuator envelope on the coarse grid (study.common.envelope; the fine one: nox -s envelope)
        with ctx.phase("actuator envelope", unit="point"):
            envelope = compute_envelope(COARSE_GRID, ctx.engine(), main_reading=main)
        ctx.timings["actuator envelope (CPU of its runs)"] = sum(envelope.pop("cpu_s").values())
    section5 = section5_alt = None
    if paper:
        with ctx.phase("Section 5 replica", unit="reading"):
            done = {n: job.result() for n, job in s5_jobs.items()}
            if main not in done:  # the criterion chose an interpretation outside SECTION5_INTERPRETATIONS
                done[main] = _timed_section5(quick, main)
        section5, ctx.timings["section5 (in its worker)"] = done[main]
        alt = next((n for n in SECTION5_INTERPRETATIONS if n != main), None)
        if alt is not None:
            section5_alt, ctx.timings["section5 alternative (in its worker)"] = done[alt]
        s5_claims = section5_claims(section5)  # evaluated under the main interpretation; the alternative beside it
        if section5_alt is not None:
            with_alternative(s5_claims, section5_claims(section5_alt))
        claims += s5_claims
    cfg = paper_runs[0].result.config
    study = {
        "spec": _spec_record(spec),
        "quick": quick,
        "thresholds": THRESHOLDS,
        "readings": rd,
        "criterion": criterion,
        "main_interpretation": main,
        "reference_plant": reference_plant(criterion, MAIN),
        "models": {
            "paper": "two-sided contact (Eqs. 4-10: N may be negative, no-slip ground gives any friction), the "
                     "demanded current always delivered (Eq. 3)",
            "physical": "unilateral Coulomb contact (twr.contact, mu_max = 1 on the no-slip floor, plastic "
                        "landing) and the reading's back-EMF (twr.rig.voltage_motor.drive_for)",
            "verdicts": "every claim under each model; a run outside its model's validity is no result; the "
                        "criterion counts outcomes that hold under both",
        },
        "long_horizon_s": LONG_HORIZON_S,
        "validity": {m: validity_table(records, m) for m in MODELS},
        "model_comparison": model_comparison(records),
        "verdict_changes": verdict_changes(claims),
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
        "min_normal_force_N": min(float(np.min(r.result.normal_force)) for r in paper_runs),
        "min_normal_force_N_physical": min((float(np.min(r.result.normal_force)) for r in runs
                                            if r.model == "physical"), default=None),
        "table1": dataclasses.asdict(TABLE_1),
        "section5": section5 is not None,
        "section5_interpretation": section5["interpretation"] if section5 is not None else None,
        "section5_alternative": section5_alt["interpretation"] if section5_alt is not None else None,
        "frontier": frontier is not None,
        "frontier_disagreements": disagreements(frontier) if frontier is not None else None,
        "envelope": envelope is not None,
    }
    return {"spec": spec, "runs": runs, "records": records, "claims": claims, "study": study, "section5": section5,
            "section5_alternative": section5_alt, "frontier": frontier, "envelope": envelope,
            "run_wall_s": {f"{r.model}/{r.interpretation}/{r.controller}/{r.surface}": r.wall_s for r in runs}}


def write_bundle(b: Path, results: dict[str, Any], quick: bool) -> None:
    """Write every file of the bundle into the staging directory ``b`` (everything but the PDF and session.json)."""
    spec: StudySpec = results["spec"]
    (b / "runs").mkdir()
    for r in results["runs"]:
        r.result.meta.update(study=spec.name, quick=quick)
        r.result.save_npz(str(b / run_file(r)))
    write_json(b / "metrics.json", results["records"])
    write_json(b / "claims.json", results["claims"])
    write_json(b / "study.json", results["study"])
    write_series(b / "curves.npz", friction_curves(), {"what": "Fig. 4 friction curves: mu(v_r)"})
    if results["section5"] is not None:
        write_section5(results["section5"], b / "section5")
        alt = results.get("section5_alternative")
        if alt is not None:
            write_section5(alt, b / f"section5_{alt['interpretation']}")
    if results["frontier"] is not None:
        write_json(b / "frontier.json", results["frontier"])
    if results.get("envelope") is not None:
        write_json(b / "envelope.json", results["envelope"])


class ReproducePaper(Session):
    """The paper study, or one described by a study file (``--study``)."""

    name = "reproduce_paper"
    title = "Reproduce Jones and Stol (2010), Secs. 1-5: every interpretation of Table 1, claims, frontier, Sec. 5"
    uses_engine = True
    quick_help = "shorter integrator checks and Section 5 runs, the coarse frontier grid (CI)"

    def add_arguments(self, ap: argparse.ArgumentParser) -> None:
        ap.add_argument("--study", type=Path,
                        help="study TOML file (default: the paper's, study/reproduce_paper/studies/paper.toml)")

    def check(self, args: argparse.Namespace) -> None:
        try:
            self.spec = load_study(args.study) if args.study else PAPER_STUDY
            for name in self.spec.interpretations:
                for ctrl in self.spec.controllers:
                    tuned_weights(name, ctrl)
            check_name(self.spec.output_name)
        except (StudyError, OutputError) as exc:
            raise InputError(str(exc)) from None
        except KeyError as exc:
            raise InputError(str(exc.args[0]) if exc.args else str(exc)) from None

    def output_name(self, args: argparse.Namespace) -> str:
        return self.spec.output_name

    def compute(self, ctx: Context) -> dict[str, Any]:
        results = compute(self.spec, ctx)
        self.details["run_wall_s"] = results.pop("run_wall_s")
        return results

    def write(self, ctx: Context, results: dict[str, Any]) -> None:
        write_bundle(ctx.bundle, results, ctx.quick)

    def settings(self, args: argparse.Namespace, results: dict[str, Any]) -> dict[str, Any]:
        return {"study": self.spec.name, "main_interpretation": results["study"]["main_interpretation"]}

    def summary(self, results: dict[str, Any]) -> list[str]:
        st = results["study"]
        main = st["main_interpretation"]
        crit = st["criterion"]
        lines = [f"main interpretation: {main} (chosen by the criterion): {crit['why']}"]
        for model in MODELS:
            mine = [c for c in results["claims"] if c["interpretation"] == main and c.get("model") == model]
            counts = {s: sum(1 for c in mine if c["status"] == s) for s in ("holds", "fails", "not_evaluated",
                                                                              "calibrated")}
            lines.append(f"claims under it, {model} model: "
                         + ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in counts.items()))
        if not st["reference_plant"]["same"]:
            lines.append(st["reference_plant"]["why"])
        return lines


def main(argv: list[str] | None = None) -> int:
    """``python -m study.reproduce_paper [--quick] [--study FILE] [--out DIR] ...``; returns the exit code."""
    return run(ReproducePaper(), argv)
