"""Study files, claims, errata, tuning objective and the reproduce_paper session end to end."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from study.claims import CLAIMS, evaluate_claims
from study.config import StudyError, StudySpec, load_study
from study.errata import check_errata
from study.runner import metrics_record, run_study
from twr.interpretation import resolve
from twr.lqr import tuned_weights
from twr.simulate import SimConfig
from twr.tuning import TuningProblem, objective

ROOT = Path(__file__).resolve().parents[1]


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "study.toml"
    p.write_text(text)
    return p


def test_paper_study_file_loads():
    spec = load_study(ROOT / "study" / "studies" / "paper.toml")
    assert spec == StudySpec()


@pytest.mark.parametrize("text,match", [
    ("[study]\nsurfaces = ['sand']\n", "unknown entry 'sand' in study.surfaces"),
    ("[study]\ncontrolers = ['baseline']\n", "unknown key study.controlers"),
    ("[study]\nduration_s = 'long'\n", "study.duration_s has the wrong type"),
    ("[study]\nname = 'x'\n[robot]\nm_P = -4.0\n", "m_P must be > 0"),
    ("[study]\n[robot]\nmass = 3.0\n", "unknown key robot.mass"),
    ("[study\nname = 1\n", "malformed TOML"),
    ("[other]\n", "unknown section"),
    ("[study]\nconfigurations = ['geared']\nmain_configuration = 'literal'\n", "main_configuration"),
    ("[study]\ninitial_tilt_deg = 0\n", "initial_tilt_deg"),
])
def test_bad_study_files_are_refused(tmp_path, text, match):
    with pytest.raises(StudyError, match=match):
        load_study(_write(tmp_path, text))


def test_missing_study_file(tmp_path):
    with pytest.raises(StudyError, match="not found"):
        load_study(tmp_path / "nope.toml")


def test_errata_are_demonstrated():
    rows = {r["id"]: r for r in check_errata(resolve("geared"))}
    for key in ("a-definition", "eq8-mu-term", "eq10-d2"):
        assert rows[key]["max_relative_discrepancy"] > 0.1
        assert rows[key]["corrected_dimensionally_consistent"] is True
    assert rows["eq8-mu-term"]["printed_dimensionally_consistent"] is False
    assert rows["eq10-d2"]["printed_dimensionally_consistent"] is False


def test_tuning_objective_orders_outcomes():
    p = resolve("geared")
    prob = TuningProblem("reaction_wheel", ("ice",), sim=SimConfig(duration_s=3.0))
    good = objective(p, prob, tuned_weights("geared", "reaction_wheel"))
    # without the RW no controller recovers on ice from 10 deg (impulse budget): a fall's score
    fall = TuningProblem("low_friction", ("ice",), sim=SimConfig(duration_s=3.0))
    bad = objective(p, fall, tuned_weights("geared", "low_friction"))
    assert good < 3.0 < 2 * 3.0 < bad < 3 * 3.0


@pytest.fixture(scope="module")
def small_runs():
    spec = StudySpec(duration_s=3.0, extras=())
    return spec, run_study(spec, progress=False)


def test_metrics_records_have_the_documented_keys(small_runs):
    spec, runs = small_runs
    keys = {"controller", "surface", "configuration", "fell", "overshoot_deg", "overshoot_pct", "settling_time_s",
            "settling_time_5pct_s", "final_tilt_deg", "peak_drive_torque_Nm", "peak_rw_torque_Nm"}
    recs = [metrics_record(r) for r in runs]
    assert len(recs) == len(spec.configurations) * len(spec.controllers) * len(spec.surfaces)
    for rec in recs:
        assert keys <= set(rec)
        assert all(v is None or np.isfinite(v) for v in rec.values() if isinstance(v, float))
        json.dumps(rec)


def test_claims_are_computed_per_configuration(small_runs):
    spec, runs = small_runs
    claims = evaluate_claims(runs, list(spec.configurations))
    assert len(claims) == len(CLAIMS) * len(spec.configurations)
    assert all(c["id"].startswith("s4-") and isinstance(c["holds"], bool) for c in claims)
    by = {(c["id"], c["configuration"]): c["holds"] for c in claims}
    # Physics, not the paper: 7.5 N m cannot hold 10 deg on no-slip (8.1 N m needed).
    assert by["s4-all-recover-no-slip", "literal"] is False
    assert by["s4-baseline-unstable-frictionless", "geared"] is True


def test_claims_follow_the_data(small_runs):
    """Flip a run's outcome: the verdict of a claim that depends on it flips too."""
    import dataclasses

    spec, runs = small_runs
    geared = [r for r in runs if r.configuration == "geared"]
    base = {c["id"]: c["holds"] for c in evaluate_claims(geared, ["geared"])}
    flipped = []
    for r in geared:
        if (r.controller, r.surface) == ("baseline", "frictionless"):
            m = dataclasses.replace(r.metrics, fell=not r.metrics.fell, t_fall_s=None, settling_time_s=1.0,
                                    overshoot_pct=0.0, overshoot_deg=0.0, final_tilt_deg=0.0)
            r = dataclasses.replace(r, metrics=m)
        flipped.append(r)
    after = {c["id"]: c["holds"] for c in evaluate_claims(flipped, ["geared"])}
    assert after["s4-baseline-unstable-frictionless"] != base["s4-baseline-unstable-frictionless"]


def test_same_study_gives_same_tables():
    spec = StudySpec(configurations=("geared",), main_configuration="geared", duration_s=2.0, extras=())
    a = [metrics_record(r) for r in run_study(spec, progress=False)]
    b = [metrics_record(r) for r in run_study(spec, progress=False)]
    strip = lambda recs: [{k: v for k, v in r.items() if k != "wall_s"} for r in recs]  # noqa: E731
    assert strip(a) == strip(b)


def test_reproduce_paper_quick_end_to_end(tmp_path):
    from study.reproduce_paper import main

    assert main(["--quick", "--out", str(tmp_path)]) == 0
    pdf = tmp_path / "reproduce_paper.pdf"
    assert pdf.read_bytes()[:5] == b"%PDF-" and pdf.stat().st_size > 50_000
    metrics = json.loads((tmp_path / "reproduce_paper" / "metrics.json").read_text())
    claims = json.loads((tmp_path / "reproduce_paper" / "claims.json").read_text())
    paper = {(m["configuration"], m["controller"], m["surface"]) for m in metrics if m["controller"] != "robust"}
    assert len(paper) == 27  # 3 configurations x 3 controllers x 3 surfaces
    assert any(m["controller"] == "robust" and m["configuration"] == "geared" for m in metrics)  # the extra
    assert {c["configuration"] for c in claims if c["id"].startswith("s4-")} == {"geared", "literal", "geared_lossless"}
    s5 = [c for c in claims if c["id"].startswith("s5-")]
    assert s5 and all(isinstance(c["holds"], bool) for c in s5)
    assert all(not c["evaluated"] for c in s5 if c["id"] == "s5-augmented-balances-10min")  # --quick cannot test it
    assert (tmp_path / "reproduce_paper" / "section5" / "section5.json").exists()
    assert len(list((tmp_path / "reproduce_paper" / "runs").glob("*.npz"))) == len(metrics)
    versions = list((tmp_path / ".reproduce_paper.versions").iterdir())  # no staging leftovers: the published one only
    assert versions == [(tmp_path / "reproduce_paper").resolve()]


def test_bad_study_writes_nothing(tmp_path):
    from study.reproduce_paper import main

    bad = _write(tmp_path, "[study]\nsurfaces = ['mud']\n")
    out = tmp_path / "out"
    assert main(["--study", str(bad), "--out", str(out)]) == 2
    assert not out.exists()


def test_failed_report_leaves_previous_outputs(tmp_path, monkeypatch):
    from study import reproduce_paper as rp

    (tmp_path / "reproduce_paper").mkdir()
    (tmp_path / "reproduce_paper" / "metrics.json").write_text("previous")

    def boom(ctx):
        raise RuntimeError("plotting failed")

    monkeypatch.setattr(rp, "build_report", boom)
    spec_file = _write(tmp_path, "[study]\nconfigurations = ['geared']\nduration_s = 1.0\n")
    with pytest.raises(RuntimeError, match="plotting failed"):
        rp.main(["--quick", "--study", str(spec_file), "--out", str(tmp_path)])
    assert not (tmp_path / "study_paper.pdf").exists() and not (tmp_path / "reproduce_paper.pdf").exists()
    assert (tmp_path / "reproduce_paper" / "metrics.json").read_text() == "previous"
    assert not list((tmp_path / ".study_paper.versions").glob("*"))  # the failed run's staging is gone


def test_tuning_is_seeded_and_repeatable():
    from twr.tuning import tune

    p = resolve("geared")
    prob = TuningProblem("baseline", ("no_slip",), sim=SimConfig(duration_s=2.0), maxiter=1, popsize=2, seed=3)
    a, b = tune(p, prob), tune(p, prob)
    assert a.weights == b.weights and a.cost == b.cost
    c = tune(p, TuningProblem("baseline", ("no_slip",), sim=SimConfig(duration_s=2.0), maxiter=1, popsize=2, seed=4))
    assert c.weights != a.weights  # the seed matters


def test_largest_recovered_tilt_brackets_the_paper_start():
    """The RW LQR recovers from 10 deg on no-slip (geared), the literal baseline does not (8.1 N m > 7.5 N m)."""
    from study.recovery import largest_recovered_tilt, recovers
    from twr.lqr import design
    from twr.surfaces import get_surface

    sim = SimConfig(duration_s=3.0)
    g = resolve("geared")
    rw = design("reaction_wheel", g, tuned_weights("geared", "reaction_wheel")).feedback()
    tilt = largest_recovered_tilt(g, get_surface("no_slip"), rw, sim, tol_deg=0.5)
    assert 10.0 < tilt < 44.0
    assert recovers(g, get_surface("no_slip"), rw, tilt, sim) and not recovers(g, get_surface("no_slip"), rw, tilt + 0.5, sim)
    lit = resolve("literal")
    base = design("baseline", lit, tuned_weights("literal", "baseline")).feedback()
    assert largest_recovered_tilt(lit, get_surface("no_slip"), base, sim, tol_deg=0.5) < 10.0
