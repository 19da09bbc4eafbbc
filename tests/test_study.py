"""Study files, claims, errata, tuning objective and the reproduce_paper session end to end."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from study.common.records import VALIDITY_KEYS, metrics_record
from study.common.session import SESSION_KEYS
from study.reproduce_paper.claims import CLAIMS, evaluate_claims
from study.reproduce_paper.errata import check_errata
from study.reproduce_paper.runner import MODELS, run_study
from study.reproduce_paper.spec import PAPER_STUDY, StudyError, StudySpec, load_study
from twr.interpretation import MAIN, resolve
from twr.lqr import tuned_weights
from twr.rig.voltage_motor import drive_for
from twr.simulate import SimConfig
from twr.tuning import TuningProblem, objective

ROOT = Path(__file__).resolve().parents[1]


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "study.toml"
    p.write_text(text)
    return p


def test_paper_study_file_loads():
    spec = load_study(ROOT / "study" / "reproduce_paper" / "studies" / "paper.toml")
    assert spec == StudySpec()


@pytest.mark.parametrize(
    "text,match",
    [
        ("[study]\nsurfaces = ['sand']\n", "unknown entry 'sand' in study.surfaces"),
        ("[study]\ncontrolers = ['baseline']\n", "unknown key study.controlers"),
        ("[study]\nduration_s = 'long'\n", "study.duration_s has the wrong type"),
        ("[study]\nname = 'x'\n[robot]\nm_P = -4.0\n", "m_P must be > 0"),
        ("[study]\n[robot]\nmass = 3.0\n", "unknown key robot.mass"),
        ("[study\nname = 1\n", "malformed TOML"),
        ("[other]\n", "unknown section"),
        ("[study]\ninterpretations = ['geared']\nmain_configuration = 'literal'\n", "no longer set by hand"),
        ("[study]\ninitial_tilt_deg = 0\n", "initial_tilt_deg"),
        ("[study]\nname = 'a/b'\n", "not a safe identifier"),
        ("[study]\nname = 'x'\nduration_s = 0.0001\n", "at least 1"),
        ("[study]\nname = 'x'\nduration_s = 2000.0\n", "at most 1,000,000"),
        ("[study]\nname = 'paper'\ninitial_tilt_deg = 5.0\n", "reserved for the built-in paper study"),
        ("[study]\nname = 'x'\nconfigurations = ['geared']\n", "now called study.interpretations"),
    ],
)
def test_bad_study_files_are_refused(tmp_path, text, match):
    with pytest.raises(StudyError, match=match):
        load_study(_write(tmp_path, text))


def test_missing_study_file(tmp_path):
    with pytest.raises(StudyError, match="not found"):
        load_study(tmp_path / "nope.toml")


def test_a_directory_or_a_binary_file_is_refused(tmp_path):
    with pytest.raises(StudyError, match="is a directory"):
        load_study(tmp_path)
    binary = tmp_path / "b.toml"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    with pytest.raises(StudyError, match="not UTF-8"):
        load_study(binary)


def test_a_study_file_without_a_name_is_named_after_the_file(tmp_path):
    f = tmp_path / "tilt5.toml"
    f.write_text("[study]\ninitial_tilt_deg = 5.0\ninterpretations = ['geared']\n")
    spec = load_study(f)
    assert spec.name == "tilt5" and spec.interpretations == ("geared",) and spec.output_name == "study_tilt5"
    assert not spec.includes_section5 and PAPER_STUDY.includes_section5


def test_errata_are_demonstrated():
    rows = {r["id"]: r for r in check_errata(resolve("geared"))}
    for key in ("a-definition", "eq8-mu-term", "eq10-d2"):
        assert rows[key]["max_relative_discrepancy"] > 0.1
        assert rows[key]["corrected_dimensionally_consistent"] is True
    assert rows["eq8-mu-term"]["printed_dimensionally_consistent"] is False
    assert rows["eq10-d2"]["printed_dimensionally_consistent"] is False


def test_tuning_objective_orders_outcomes():
    p = resolve("geared")
    prob = TuningProblem.for_interpretation("reaction_wheel", "geared", sim=SimConfig(duration_s=3.0))
    prob = TuningProblem("reaction_wheel", ("ice",), limits=prob.limits, sim=prob.sim)
    good = objective(p, prob, tuned_weights("geared", "reaction_wheel"))
    # without the RW no controller recovers on ice from 10 deg (impulse budget): a fall's score
    fall = TuningProblem("low_friction", ("ice",), limits=prob.limits, sim=prob.sim)
    bad = objective(p, fall, tuned_weights("geared", "low_friction"))
    tier = 3.0 + prob.tie_bound  # a recovery scores below it, a fall from 2 tier to 3 tier (twr.tuning)
    assert good < tier < 2 * tier < bad < 3 * tier


@pytest.fixture(scope="module")
def small_runs():
    spec = StudySpec(duration_s=3.0, extras=())
    return spec, run_study(spec)


def test_metrics_records_have_the_documented_keys(small_runs):
    spec, runs = small_runs
    keys = {
        "controller",
        "surface",
        "interpretation",
        "interpretation",
        "fell",
        "recovered",
        "overshoot_deg",
        "overshoot_pct",
        "settling_time_s",
        "settling_time_5pct_s",
        "final_tilt_deg",
        "peak_drive_torque_Nm",
        "peak_rw_torque_Nm",
        "early_peak_drive_current_fraction",
        "early_peak_rw_torque_Nm",
        "linear_abscissa_per_s",
        "linearly_stable",
        "drive_saturated_until_s",
        "model",
        "contact_model",
        "drive_model",
        "validity_limits",
        *VALIDITY_KEYS,
    }
    recs = [metrics_record(r) for r in runs]
    assert len(recs) == len(spec.interpretations) * len(spec.controllers) * len(spec.surfaces)
    for rec in recs:
        assert keys <= set(rec) and "wall_s" not in rec  # wall clock goes to session.json only
        assert "configuration" not in rec
        assert all(v is None or np.isfinite(v) for v in rec.values() if isinstance(v, float))
        assert (rec["model"], rec["contact_model"], rec["drive_model"]) == ("paper", "two_sided", "current_demand")
        # the reading's back-EMF no-load speed applies to every run, also under the paper's model
        assert rec["no_load_wheel_speed_rad_s"] == pytest.approx(drive_for(rec["interpretation"]).no_load_speed())
        assert rec["validity_limits"]["no_load_wheel_speed_rad_s"] == rec["no_load_wheel_speed_rad_s"]
        json.dumps(rec)


def test_the_physical_model_runs_beside_the_papers():
    """motor_side's baseline (its design tuned within validity) recovers on frictionless ground under the paper's
    model only by spinning the wheels far past its 2 rad/s no-load speed (measured 56 rad/s); under the physical
    model (unilateral contact, back-EMF) the same case stays valid, its wheel speed pinned below the no-load speed,
    and falls; geared is valid under both.  Every physical record keeps N >= 0."""
    spec = StudySpec(interpretations=("motor_side", "geared"), controllers=("baseline", "low_friction"), extras=(),
                     surfaces=("no_slip", "frictionless"), duration_s=1.0)
    runs = run_study(spec, models=MODELS, long_horizon_s=2.0)
    recs = {(r["model"], r["interpretation"], r["controller"], r["surface"]): r for r in map(metrics_record, runs)}
    assert len(recs) == 2 * 2 * 2 * 2 and {m for m, *_ in recs} == set(MODELS)
    paper, phys = (recs[m, "motor_side", "baseline", "frictionless"] for m in MODELS)
    assert not paper["physically_valid"] and not paper["fell"]
    assert [v["name"] for v in paper["validity_violations"]] == ["wheel_speed"]
    assert phys["physically_valid"] and phys["fell"]
    assert (phys["contact_model"], phys["drive_model"]) == ("unilateral", "back_emf")
    no_load = 2.0
    assert phys["max_relative_wheel_speed_rad_s"] <= no_load * (1 + 1e-6)
    assert paper["max_relative_wheel_speed_rad_s"] > 10 * no_load
    for key, r in recs.items():
        if key[0] == "physical":
            assert r["min_normal_force_N"] >= 0.0, key
        if key[1] == "geared":
            assert r["physically_valid"], key
        assert r["long_horizon_s"] == 2.0 and isinstance(r["long_fell"], bool)
        if r["fell"]:
            assert r["long_fell"] and r["long_t_fall_s"] == pytest.approx(r["t_fall_s"])  # the same run, longer
    # the engine's map gives the same records as the in-process loop
    mapped = run_study(spec, models=MODELS, long_horizon_s=2.0, map_fn=lambda fn, items: [fn(x) for x in items])
    assert json.dumps([metrics_record(r) for r in mapped]) == json.dumps([metrics_record(r) for r in runs])


def test_claims_are_computed_per_interpretation(small_runs):
    spec, runs = small_runs
    recs = [metrics_record(r) for r in runs]
    claims = evaluate_claims(recs, list(spec.interpretations))
    assert len(claims) == len(CLAIMS) * len(spec.interpretations)
    for c in claims:
        assert c["status"] in ("holds", "fails", "not_evaluated", "calibrated")
        assert (c["holds"] is None) == (c["status"] == "not_evaluated")
    st = {(c["id"], c["interpretation"]): c["status"] for c in claims}
    # Physics, not the paper: 7.5 N m cannot hold 10 deg on no-slip (8.1 N m needed).
    assert st["s4-all-recover-no-slip", "literal"] == "fails"
    assert st["s4-lf-faster-no-slip", "literal"] == "not_evaluated"  # nothing recovers: nothing to compare
    # linear stability at the traction slope: the baseline loop is unstable on frictionless ground
    assert st["s3-baseline-unstable-frictionless", "geared"] == "holds"


def test_linear_abscissa_is_that_of_the_closed_loop(small_runs):
    """The record's abscissa is max Re(eig) of the loop linearised at the surface's slope (independent check)."""
    from twr.linearize import linearize
    from twr.lqr import design
    from twr.surfaces import get_surface

    _, runs = small_runs
    r = next(x for x in runs if (x.interpretation, x.controller, x.surface) == ("geared", "baseline", "frictionless"))
    p = resolve("geared")
    G = design("baseline", p, tuned_weights("geared", "baseline")).feedback().gain
    lin = linearize(p, get_surface("frictionless"))
    eig = np.linalg.eigvals(lin.A + lin.B @ G)
    assert r.linear_abscissa == pytest.approx(float(np.max(eig.real)), rel=1e-6)
    assert r.linear_abscissa > 0  # the baseline is unstable on frictionless ground


def test_same_study_gives_same_tables():
    spec = StudySpec(interpretations=("geared",), duration_s=2.0, extras=())
    a = [metrics_record(r) for r in run_study(spec)]
    b = [metrics_record(r) for r in run_study(spec)]
    assert json.dumps(a) == json.dumps(b)


def _paragraph_texts(rep) -> str:
    """Every paragraph of a report (captions and table cells included), joined."""
    from reportlab.platypus import KeepTogether, Paragraph, Table

    out = []

    def walk(items):
        for f in items:
            if isinstance(f, Paragraph):
                out.append(f.text)
            elif isinstance(f, KeepTogether):
                walk(f._content)
            elif isinstance(f, Table):
                walk([c for row in f._cellvalues for c in row])

    walk(rep._story)
    return "\n".join(out)


@pytest.mark.slow
def test_reproduce_paper_quick_end_to_end_and_deterministic(tmp_path):
    """Two --quick runs: the bundle is complete, and metrics.json and claims.json are byte-identical."""
    from study.reproduce_paper.session import main

    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["--quick", "--out", str(a)]) == 0
    assert main(["--quick", "--out", str(b)]) == 0
    for f in ("metrics.json", "claims.json", "envelope.json"):
        assert (a / "reproduce_paper" / f).read_bytes() == (b / "reproduce_paper" / f).read_bytes(), f
    pdf = a / "reproduce_paper.pdf"
    assert pdf.read_bytes()[:5] == b"%PDF-" and pdf.stat().st_size > 50_000
    bundle = a / "reproduce_paper"
    metrics = json.loads((bundle / "metrics.json").read_text())
    claims = json.loads((bundle / "claims.json").read_text())
    session = json.loads((bundle / "session.json").read_text())
    study = json.loads((bundle / "study.json").read_text())
    paper = {(m["interpretation"], m["controller"], m["surface"]) for m in metrics
             if m["controller"] != "robust" and m["model"] == "paper"}
    n = len(PAPER_STUDY.interpretations)
    assert len(paper) == 9 * n
    assert {m["model"] for m in metrics} == set(MODELS)
    assert all(set(VALIDITY_KEYS) <= set(m) for m in metrics)
    physical = [m for m in metrics if m["model"] == "physical"]
    assert len(physical) == len(metrics) // 2 and all(m["min_normal_force_N"] >= 0.0 for m in physical)
    assert {c["model"] for c in claims if not c["id"].startswith("s5-")} == set(MODELS)
    assert not any("wall" in k for m in metrics for k in m)  # wall clock only in session.json
    assert "s5-10min-run-seconds" not in {c["id"] for c in claims}
    for c in claims:
        assert {"id", "text", "interpretation", "status", "holds"} <= set(c) and "configuration" not in c
        assert c["status"] in ("holds", "fails", "not_evaluated", "calibrated")
    # the main interpretation is computed by the criterion, recorded in session.json and used for the checks
    main_name = session["settings"]["main_interpretation"]
    assert main_name == study["criterion"]["main_interpretation"] == study["main_interpretation"]
    assert set(session) == set(SESSION_KEYS)  # the one key set of every session
    assert {c["controller"] for c in study["integrator_check"]} >= {"baseline", "low_friction", "reaction_wheel"}
    calibrated = {c["id"] for c in claims if c["status"] == "calibrated" and c["interpretation"] == main_name}
    assert calibrated & set(study["criterion"]["criterion_claims"]) == set(
        study["criterion"]["readings"][main_name]["criterion_claims_held"]
    )
    assert {"simulate the study", "section5 (in its worker)", "integrator and sampling checks",
            "render the PDF"} <= set(session["timings_s"])
    assert all(
        c["observed_order"] is None or 3.0 < c["observed_order"] < 5.5
        for c in study["integrator_check"]
        if c["max_abs_state_diff"] > 1e-11
    )
    s5 = [c for c in claims if c["id"].startswith("s5-")]
    assert s5 and all(c["status"] == "not_evaluated" for c in s5 if c["id"] == "s5-augmented-balances-10min")
    assert (bundle / "section5" / "section5.json").exists()
    # Section 5 under the main reading (its claims) and under the alternative (saved beside it, shown in the report)
    assert study["section5_interpretation"] == main_name and study["section5_alternative"] not in (None, main_name)
    assert all(c["interpretation"].startswith(main_name + "/") for c in s5)
    assert (bundle / f"section5_{study['section5_alternative']}" / "section5.json").exists()
    assert len(list((bundle / "runs").glob("*.npz"))) == len(metrics)
    versions = list((a / ".reproduce_paper.versions").iterdir())  # no staging leftovers: the published one only
    assert versions == [(a / "reproduce_paper").resolve()]
    # the report is a function of the bundle: it renders again from the files alone
    from reports import render
    from reports.common.style import reading_label
    from reports.reproduce_paper.report import MAIN_RESULT_PNG, plain

    rep = render("reproduce_paper", bundle)
    text = _paragraph_texts(rep)
    assert f"The criterion chooses the <b>{reading_label(main_name)}</b>" in text
    assert plain(study["criterion"]["why"], study["spec"]["interpretations"]) in text
    ref = study["reference_plant"]
    assert ref["reference_interpretation"] == MAIN and ref["main_interpretation"] == main_name
    assert f"The studies beyond the paper use the {reading_label(MAIN)}" in text
    if any(not m["physically_valid"] for m in metrics if m["model"] == "paper"):
        assert "outside its model's validity" in text and "no result" in text
    # the main-result figure is published beside the PDF, a PNG about 1000 px wide
    png = (bundle / MAIN_RESULT_PNG).read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and abs(int.from_bytes(png[16:20], "big") - 1000) <= 20


@pytest.mark.slow
def test_custom_study_is_labelled_from_the_study(tmp_path):
    """A 5 deg study: labels say 5 deg, never 10 deg; it writes under its own name; no Section 5."""
    from reports import render
    from study.reproduce_paper.session import main

    f = tmp_path / "tilt5.toml"
    f.write_text(
        "[study]\nname = 'tilt5'\ninterpretations = ['geared']\ncontrollers = ['baseline', "
        "'reaction_wheel']\nextras = []\nsurfaces = ['no_slip', 'ice']\ninitial_tilt_deg = 5.0\n"
        "duration_s = 1.0\n[robot]\nm_P = 45.0\n"
    )
    out = tmp_path / "out"
    assert main(["--quick", "--study", str(f), "--out", str(out)]) == 0
    assert (out / "study_tilt5.pdf").exists() and not (out / "reproduce_paper").exists()
    bundle = out / "study_tilt5"
    assert not (bundle / "section5").exists()
    claims = json.loads((bundle / "claims.json").read_text())
    assert not any(c["id"].startswith("s5-") for c in claims)
    text = _paragraph_texts(render("reproduce_paper", bundle))
    assert "5 deg" in text and "10 deg" not in text
    assert "Study 'tilt5'" in render("reproduce_paper", bundle).title
    assert "the study's overrides (m_P)" in text and "<b>45</b>" in text  # the study's robot, not Table 1's
    # a frontier.json in the bundle (synthetic, in the frontier's record format) gives the map and its sentences
    (bundle / "frontier.json").write_text(json.dumps(synthetic_frontier()))
    rep = render("reproduce_paper", bundle)
    text = _paragraph_texts(rep)
    assert "Recoverability map" in text and "recoverability frontier" in text
    assert "some admissible input recovers from 5 deg" in text  # the abstract's frontier sentence, from the data
    # at scale 1: tilt = 10 T / 30 / 11 (+2 on ice, +3 with the RW): below 5 deg up to 60 N m on frictionless
    # ground with the drive alone; 2 + 3 + 0.23 >= 5 on ice with the RW from the smallest torque
    assert "not up to 60 N m on frictionless ground with the drive alone" in text
    assert "from 7.5 N m on ice with the RW" in text
    assert "largest excess of a controller's recovered tilt over the any-input frontier" in text


def synthetic_frontier() -> list[dict]:
    """Frontier records with a known answer: tilt = 10 deg x T / 30 N m / (1 + 10 s) on frictionless ground."""
    recs = []
    for surface, extra in (("ice", 2.0), ("frictionless", 0.0)):
        for act, rw in (("drive", 0.0), ("drive+rw", 3.0)):
            for T in (7.5, 15.0, 30.0, 60.0):
                for scale in (0.0, 0.1, 1.0):
                    tilt = 10.0 * T / 30.0 / (1 + 10 * scale) + extra + rw
                    base = {
                        "peak_drive_torque_Nm": T,
                        "gear_friction_scale": scale,
                        "drive_gear_friction_Nms": 2.8 * scale,
                        "surface": surface,
                        "actuators": act,
                        "interpretation": None,
                    }
                    recs.append(dict(base, controller="any_input", max_recovered_tilt_deg=tilt, method="ocp_max_tilt"))
                    recs.append(
                        dict(
                            base,
                            controller="any_input",
                            max_recovered_tilt_deg=1.2 * tilt,
                            method="linear_unstable_mode_impulse",
                        )
                    )
                    c = "reaction_wheel" if act == "drive+rw" else "low_friction"
                    recs.append(
                        dict(base, controller=c, max_recovered_tilt_deg=0.8 * tilt, method="recovery_bisection_sim")
                    )
    recs.append(
        {
            "peak_drive_torque_Nm": 15.0,
            "gear_friction_scale": 1.0,
            "drive_gear_friction_Nms": 2.8,
            "surface": "frictionless",
            "actuators": "drive",
            "controller": "any_input",
            "max_recovered_tilt_deg": 3.0,
            "method": "ocp_max_tilt",
            "interpretation": "geared",
        }
    )
    return recs


def test_recoverability_map_draws_the_frontier_and_the_markers():
    from reports.reproduce_paper import figures as fg

    recs = synthetic_frontier()
    assert fg.frontier_method(recs) == "ocp_max_tilt"
    fig = fg.recoverability_map(recs, {"geared": (15.0, 1.0), "literal": (7.5, 0.5)}, tilt_deg=10.0)
    axes = [a for a in fig.axes if a.get_title()]
    assert len(axes) == 4 and {a.get_title() for a in axes} >= {"frictionless, drive", "ice-like (Eq. 2), drive+rw"}
    fr = next(a for a in axes if a.get_title() == "frictionless, drive")
    # the 10 deg contour of tilt = 10 T / 30 / (1 + 10 s) passes through (30 N m, 0): a red line exists on that panel
    reds = [
        c
        for c in fr.collections
        if hasattr(c, "get_edgecolor")
        and len(c.get_edgecolor())
        and np.allclose(c.get_edgecolor()[0][:3], (0.69, 0.0, 0.0), atol=0.01)
    ]
    assert reds
    labels = {t.get_text() for t in fig.legends[0].get_texts()}
    assert "Low-friction LQR recovers from 10 deg" in labels and "Low-friction LQR does not" in labels
    # a controller's own result at a named reading is drawn beside that reading's star, open if it does not recover
    named = dict(recs[-1], controller="baseline", max_recovered_tilt_deg=4.0, method="recovery_bisection_sim")
    fig = fg.recoverability_map(recs + [named], {"geared": (15.0, 1.0)}, tilt_deg=10.0)
    fr = next(a for a in fig.axes if a.get_title() == "frictionless, drive")
    beside = [ln for ln in fr.lines if ln.get_label() == "Baseline LQR does not"]
    assert len(beside) == 1 and beside[0].get_markerfacecolor() == "none"
    assert tuple(beside[0].get_xydata()[0]) == (15.0, 1.0)
    assert "named reading" in labels and any("frontier" in lab for lab in labels)


@pytest.mark.parametrize(
    "text,match",
    [
        ("[study]\nsurfaces = ['mud']\n", "unknown entry 'mud'"),
        ("[study]\nname = 'paper'\n[robot]\nm_P = 50.0\n", "reserved"),
        ("[study]\nname = 'x'\nduration_s = 0.0001\n", "at least 1"),
    ],
)
def test_bad_study_writes_nothing(tmp_path, text, match, capsys):
    from study.reproduce_paper.session import main

    bad = _write(tmp_path, text)
    out = tmp_path / "out"
    assert main(["--study", str(bad), "--out", str(out)]) == 2
    assert not out.exists()
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1  # one line, no traceback


def test_output_path_that_is_a_file_is_refused_before_computing(tmp_path, monkeypatch):
    from study.reproduce_paper import session as rp

    monkeypatch.setattr(rp, "compute", lambda *a, **k: pytest.fail("computed before checking the output"))
    target = tmp_path / "file"
    target.write_text("x")
    assert rp.main(["--quick", "--out", str(target)]) == 2
    assert rp.main(["--quick", "--study", str(tmp_path), "--out", str(tmp_path / "o")]) == 2  # a directory


def test_failed_report_leaves_previous_outputs(tmp_path, monkeypatch):
    from study.reproduce_paper import session as rp

    spec_file = _write(
        tmp_path,
        "[study]\nname = 'one'\ninterpretations = ['geared']\nextras = []\nsurfaces = ['no_slip']\nduration_s = 1.0\n",
    )
    out = tmp_path / "out"
    assert rp.main(["--quick", "--study", str(spec_file), "--out", str(out)]) == 0
    before = (out / "study_one" / "metrics.json").read_bytes()

    def boom(name, b):
        raise RuntimeError("plotting failed")

    monkeypatch.setattr("study.common.session.render_pdf", boom)
    with pytest.raises(RuntimeError, match="plotting failed"):
        rp.main(["--quick", "--study", str(spec_file), "--out", str(out)])
    assert (out / "study_one" / "metrics.json").read_bytes() == before
    assert (out / "study_one.pdf").exists()
    # the failed run's staging is gone: only the published version is left
    assert list((out / ".study_one.versions").iterdir()) == [(out / "study_one").resolve()]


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
    from study.common.recovery import largest_recovered_tilt, recovers
    from twr.lqr import design
    from twr.surfaces import get_surface

    sim = SimConfig(duration_s=3.0)
    g = resolve("geared")
    rw = design("reaction_wheel", g, tuned_weights("geared", "reaction_wheel")).feedback()
    tilt = largest_recovered_tilt(g, get_surface("no_slip"), rw, sim, tol_deg=0.5)
    assert 10.0 < tilt < 44.0
    assert recovers(g, get_surface("no_slip"), rw, tilt, sim) and not recovers(
        g, get_surface("no_slip"), rw, tilt + 0.5, sim
    )
    lit = resolve("literal")
    base = design("baseline", lit, tuned_weights("literal", "baseline")).feedback()
    assert largest_recovered_tilt(lit, get_surface("no_slip"), base, sim, tol_deg=0.5) < 10.0


def test_a_second_concurrent_run_stops_at_once_with_exit_3(tmp_path, monkeypatch):
    """While another run holds the output name, the session exits 3 before computing and leaves it alone."""
    from study.common.bundle import publishing
    from study.reproduce_paper import session as rp

    monkeypatch.setattr(rp, "compute", lambda *a, **k: pytest.fail("computed while another run held the lock"))
    spec_file = _write(tmp_path, "[study]\nname = 'locked'\ninterpretations = ['geared']\nextras = []\n"
                       "surfaces = ['no_slip']\nduration_s = 1.0\n")
    out = tmp_path / "out"
    with publishing(out, "study_locked") as staging:
        (staging / "marker").write_text("first run")
        assert rp.main(["--quick", "--study", str(spec_file), "--out", str(out)]) == 3
    assert (out / "study_locked" / "marker").read_text() == "first run"


def test_figures_fade_and_label_runs_outside_their_models_validity():
    """A run is drawn faded from where it leaves its model's validity (an open diamond there), the legend explains the
    mark once, and the caption names the run and its violation; a valid run is drawn plain."""
    from reports.reproduce_paper import figures as fg

    t = np.linspace(0.0, 1.0, 101)

    def run(ctrl: str, valid: bool) -> fg.RunData:
        return fg.RunData("r", ctrl, "no_slip", t, 10.0 * np.exp(-5 * t), 0 * t, 0 * t, 0 * t, 0 * t, False, None,
                          45.0, 1.0, physically_valid=valid,
                          violations=() if valid else ({"name": "lift_off", "t_s": 0.4},))

    runs = [run("baseline", False), run("reaction_wheel", True)]
    fig, window = fg.tilt_panels([("no-slip", runs)])
    ax = fig.axes[0]
    faded = [ln for ln in ax.lines if ln.get_alpha() == fg.INVALID_ALPHA]
    assert len(faded) == 1 and faded[0].get_xdata()[0] == pytest.approx(0.4, abs=0.011)  # from the violation on
    assert all(ln.get_alpha() in (None, 1.0) for ln in ax.lines if ln.get_color() == "#009E73")  # the valid run
    labels = [tx.get_text() for tx in fig.legends[0].get_texts()]
    assert labels[:2] == ["Baseline LQR", "Reaction-wheel LQR"] and any("physically invalid" in x for x in labels)
    note = fg.invalid_note(runs)
    assert "baseline LQR" in note and "leave the ground" in note and fg.invalid_note(runs[1:]) == ""
    assert 0.5 <= window <= 1.0
