"""``nox -s reproduce_paper``: reproduce Secs. 1-4 of Jones and Stol (2010).

Writes, atomically (a failed run leaves the previous outputs untouched and no
partial files):

- ``reports/out/reproduce_paper.pdf``
- ``reports/out/reproduce_paper/metrics.json``: one record per controller x surface x configuration
- ``reports/out/reproduce_paper/claims.json``: each claim's ``id``, ``text``, ``configuration``, ``holds``
- ``reports/out/reproduce_paper/runs/*.npz``: time series with a metadata block

Options: ``--quick`` (CI: shortened integrator cross-check), ``--study FILE``
(a study TOML file, see :mod:`study.config`), ``--out DIR``.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from reports.reproduce_report import ReproductionContext, build_report
from reports.section5_report import add_section5, section5_claims
from study.budget import budget
from study.claims import evaluate_claims
from study.config import PAPER_STUDY, StudyError, StudySpec, load_study
from study.errata import check_errata
from study.io import staged_outputs, write_json
from study.provenance import provenance
from study.runner import Run, controller_factories, metrics_record, run_study
from study.section5 import run_section5
from study.section5 import write as save_section5
from twr.interpretation import get_interpretation, resolve
from twr.lqr import design, tuned_weights
from twr.simulate import SimConfig, simulate
from twr.state import initial_state
from twr.surfaces import get_surface

log = logging.getLogger("reproduce_paper")

ROOT = Path(__file__).resolve().parents[1]

DEFAULT_OUT = ROOT / "reports" / "out"


def integrator_check(spec: StudySpec, runs: list[Run], duration_s: float) -> list[dict[str, Any]]:
    """Re-run the main configuration with CVODES and compare with the RK4 runs."""
    out = []
    p = resolve(get_interpretation(spec.main_configuration), spec.robot)
    factories = controller_factories(spec)
    for run in (r for r in runs if r.configuration == spec.main_configuration):
        cfg = SimConfig(duration_s=min(duration_s, spec.duration_s), control_rate_hz=spec.control_rate_hz, integrator="cvodes")
        ctrl = factories[run.controller](spec.main_configuration, p)
        ref = simulate(p, get_surface(run.surface), ctrl, initial_state(spec.initial_tilt_deg), cfg)
        n = min(len(ref.t), len(run.result.t))
        same = ref.fell == run.result.fell or (cfg.duration_s < spec.duration_s and not ref.fell)
        out.append({
            "controller": run.controller, "surface": run.surface, "duration_s": float(ref.t[n - 1]),
            "max_abs_tilt_diff_deg": float(np.max(np.abs(ref.theta_deg[:n] - run.result.theta_deg[:n]))),
            "max_abs_state_diff": float(np.max(np.abs(ref.z[:n] - run.result.z[:n]))),
            "same_outcome": bool(same), "rtol": cfg.rtol, "atol": cfg.atol,
        })
    return out


def sampling_check(spec: StudySpec, runs: list[Run], factor: int = 4) -> list[dict[str, Any]]:
    """Re-run the main configuration with the controller sampled ``factor`` times faster and compare.

    A small difference shows that the study's sample rate is close to continuous-time control.
    """
    out = []
    p = resolve(get_interpretation(spec.main_configuration), spec.robot)
    factories = controller_factories(spec)
    for run in (r for r in runs if r.configuration == spec.main_configuration):
        cfg = SimConfig(duration_s=spec.duration_s, control_rate_hz=factor * spec.control_rate_hz)
        fast = simulate(p, get_surface(run.surface), factories[run.controller](spec.main_configuration, p),
                        initial_state(spec.initial_tilt_deg), cfg)
        n = min(len(run.result.t), (len(fast.t) - 1) // factor + 1)
        diff = np.abs(fast.theta_deg[: factor * (n - 1) + 1 : factor] - run.result.theta_deg[:n])
        out.append({"controller": run.controller, "surface": run.surface, "rate_hz": cfg.control_rate_hz,
                    "max_abs_tilt_diff_deg": float(np.max(diff)), "same_outcome": fast.fell == run.result.fell})
    return out


def designs_summary(spec: StudySpec) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for conf in spec.configurations:
        p = resolve(get_interpretation(conf), spec.robot)
        out[conf] = {}
        for name in spec.controllers:
            d = design(name, p, tuned_weights(conf, name))
            out[conf][name] = {"state_names": list(d.spec.state_names), "q": list(d.weights.q), "r": list(d.weights.r),
                               "K": d.K.tolist(), "poles": d.poles}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="reproduce_paper", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="shorter integrator cross-check (CI)")
    ap.add_argument("--study", type=Path, help="study TOML file (default: study/studies/paper.toml)")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output directory (default: reports/out)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    start = time.perf_counter()
    try:
        spec = load_study(args.study) if args.study else PAPER_STUDY
        for conf in spec.configurations:  # fail early, before running anything
            for ctrl in spec.controllers:
                tuned_weights(conf, ctrl)
    except (StudyError, KeyError) as exc:
        log.error("%s", exc)
        return 2

    log.info("study %r: %d configurations x %d controllers x %d surfaces", spec.name, len(spec.configurations),
             len(spec.controllers), len(spec.surfaces))
    skipped: list[dict[str, str]] = []
    runs = run_study(spec, skipped=skipped)
    claims = evaluate_claims(runs, list(spec.configurations))
    section5: dict[str, Any] | None = None
    if spec.name == "paper":
        log.info("Section 5 replica (rig, 50 Hz, sensor errors)%s", " - quick" if args.quick else "")
        section5 = run_section5(quick=args.quick)
        # section5_claims marks the 10-minute claims not evaluated in --quick itself, so claims.json and the
        # PDF's Section 5 table (add_section5 recomputes them) are the same list.
        claims += section5_claims(section5)
    log.info("cross-checking the integrator against CVODES")
    check = integrator_check(spec, runs, 1.5 if args.quick else spec.duration_s)
    sampling = sampling_check(spec, runs)
    prov = provenance()
    name = "reproduce_paper" if spec.name == "paper" else f"study_{spec.name}"
    with staged_outputs(args.out, name) as staging:
        (staging / "runs").mkdir()
        meta_common = {"provenance": prov, "study": spec.name, "quick": args.quick}
        for r in runs:
            r.result.meta.update(meta_common)
            r.result.save_npz(str(staging / "runs" / f"{r.configuration}_{r.controller}_{r.surface}.npz"))
        write_json(staging / "metrics.json", [metrics_record(r) for r in runs])
        write_json(staging / "claims.json", claims)
        write_json(staging / "integrator_check.json", check)
        write_json(staging / "sampling_check.json", sampling)
        tuning = json.loads((ROOT / "twr" / "data" / "tuned_weights.json").read_text()).get("tuning", {})
        ctx = ReproductionContext(
            spec=spec, runs=runs, claims=claims, errata=check_errata(resolve(spec.main_configuration, spec.robot)),
            integrator_check=check, sampling_check=sampling, budgets={c: budget(resolve(c, spec.robot), spec.initial_tilt_deg) for c in spec.configurations},
            tuning=tuning, designs=designs_summary(spec), provenance=prov, quick=args.quick, skipped=skipped,
        )
        if section5 is not None:
            save_section5(section5, staging / "section5")
            ctx.extra_sections.append(lambda rep: add_section5(rep, section5))
        ctx.wall_s = time.perf_counter() - start
        write_json(staging / "session.json", {"wall_s": ctx.wall_s, "quick": args.quick, "provenance": prov, "skipped": skipped,
                                              "budgets": ctx.budgets, "errata": ctx.errata})
        build_report(ctx).write(staging / f"{name}.pdf")
    held = sum(1 for c in claims if c["configuration"] == spec.main_configuration and c["holds"])
    total = sum(1 for c in claims if c["configuration"] == spec.main_configuration)
    log.info("wrote %s.pdf and %s/ (%d/%d claims hold under %s) in %.1f s", args.out / name, args.out / name, held, total,
             spec.main_configuration, time.perf_counter() - start)
    return 0


if __name__ == "__main__":
    sys.exit(main())
