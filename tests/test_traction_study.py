"""The traction study: scenario checks before any run, metrics, and a report from the bundle alone."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from reports import render
from study.common.bundle import write_json, write_series
from study.traction_study.controllers import check_controllers, make_controller
from study.traction_study.metrics import lead_time
from study.traction_study.scenarios import SCENARIOS, Scenario, ScenarioError, check_scenarios
from study.traction_study.session import main, run_study
from twr.interpretation import resolve
from twr.reference import VelocityProfile

GOOD = Scenario("short_strip", "course_ice_strip", VelocityProfile.ramp(0.3, 0.2, 1.0), 3.0)


def _never(*args, **kwargs):
    raise AssertionError("a run started before the scenarios were checked")


@pytest.mark.parametrize("bad, match", [
    (replace(GOOD, name="bad", surface="mud"), "unknown surface 'mud'"),
    (replace(GOOD, name="bad", duration_s=-1.0), "duration_s must be > 0"),
    (replace(GOOD, name="bad", pushes=((5.0, 3.0),)), "outside the run"),
    (replace(GOOD, name="bad", pushes=((1.0,),)), r"a push is \(t_s, impulse_Ns\)"),
    (replace(GOOD, name="bad", profile=VelocityProfile.step(3.0, 1.0)), "exceeds 1 m/s"),
    (replace(GOOD, name="bad", tilt0_deg=float("nan")), "tilt0_deg"),
])
def test_malformed_scenario_is_rejected_before_any_run(bad, match):
    with pytest.raises(ScenarioError, match=match) as exc:
        run_study([GOOD, bad], map_runs=_never)
    assert "scenario 'bad'" in str(exc.value)


def test_unknown_controller_and_duplicate_names_are_rejected():
    with pytest.raises(ScenarioError, match="unknown controllers"):
        check_controllers(["baseline", "pid"])
    with pytest.raises(ScenarioError, match="duplicate"):
        check_scenarios([GOOD, GOOD])


def test_the_registered_scenarios_are_well_formed():
    check_scenarios(SCENARIOS)


def test_main_exits_2_on_a_bad_output_directory(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["--quick", "--out", str(blocker)]) == 2
    assert "traction_study" in capsys.readouterr().err


def test_lead_time_definition():
    t = np.arange(6) * 0.1
    within = np.array([False, True, True, True, False, True])
    assert lead_time(t, within, np.array([0, 0, 0, 1, 1, 0], bool)) == pytest.approx(0.2)
    assert lead_time(t, within, np.array([0, 0, 0, 0, 1, 0], bool)) == 0.0
    assert lead_time(t, within, np.zeros(6, bool)) is None


@pytest.mark.slow
def test_small_study_metrics_and_report(tmp_path):
    res = run_study([GOOD], ["low_friction", "traction_aware"], quick=True)
    assert len(res.records) == 2 and len(res.ideal) == 2  # the ideal-feedback twins
    assert {r["feedback"] for r in res.records} == {"robot"} and {r["feedback"] for r in res.ideal} == {"ideal"}
    keys = {"controller", "scenario", "fell", "t_fall_s", "max_tilt_deg", "velocity_rms_error_mps", "distance_m",
            "peak_drive_current_A", "peak_rw_current_A", "rw_speed_max_rad_s", "mu_peak_estimate_error_pct",
            "mu_peak_lead_time_s"}
    for r in res.records:
        assert keys <= set(r)
        assert not r["fell"] and r["distance_m"] > 0
    assert "lambda" in res.series["traction_aware@short_strip"]
    assert all(c["verified"] for c in res.checks["schedule"]["certificates"])
    assert res.checks["integrator"]["max_abs_error"]["all_states"] < 1e-6
    write_json(tmp_path / "metrics.json", res.records)
    write_json(tmp_path / "ideal_feedback.json", res.ideal)
    write_json(tmp_path / "checks.json", res.checks)
    write_series(tmp_path / "series.npz", res.series)
    report = render("traction_study", tmp_path)
    out = report.write(tmp_path / "traction_study.pdf")
    assert out.stat().st_size > 10_000
    # the same study gives the same result files (no wall clock in them)
    again = run_study([GOOD], ["low_friction", "traction_aware"], quick=True)
    assert json.dumps(again.records) == json.dumps(res.records)


def test_switched_model_nmpc_picks_its_model_by_the_estimated_slope():
    from study.traction_study.nmpc import SWITCHED_MODELS, ObservedNMPC

    class Dummy:
        def reset(self):
            pass

    models = {m: Dummy() for m, _ in SWITCHED_MODELS}
    c = ObservedNMPC("nmpc", models, observer=None)  # type: ignore[arg-type]
    assert [c._select(k) for k in (0.0, 0.04, 0.195, 1.0, 12.0)] == \
        ["frictionless", "frictionless", "ice", "ice", "no_slip"]
    c1 = ObservedNMPC("nmpc", {"ice": Dummy()}, observer=None)  # type: ignore[arg-type]
    c1._active = "ice"
    assert c1._select(12.0) == "ice"  # the fixed-model NMPC never switches


PUSHED = Scenario("short_push", "ice", VelocityProfile.hold(), 3.0, pushes=((1.0, 10.0),))


@pytest.mark.slow
def test_estimated_model_nmpc_updates_its_model_without_rebuilding():
    """One problem and one compiled preparation for the whole run; the model's law follows the estimate."""
    from mpc.controller import built_problems
    from mpc.rti import built_function_sets
    run_study([PUSHED], ["nmpc_rti[estimated model]"], quick=True, ideal_controllers=())  # builds what it needs
    n_ocp, n_rti = built_problems(), built_function_sets()
    res = run_study([PUSHED], ["nmpc_rti[estimated model]"], quick=True, ideal_controllers=())
    assert (built_problems(), built_function_sets()) == (n_ocp, n_rti)
    s = res.series["nmpc_rti[estimated model]@short_push"]
    assert np.unique(s["model_slope"]).size > 10  # the law changed during the run
    ctrl = make_controller("nmpc_rti[estimated model]", resolve("geared"), PUSHED, 0, {})
    assert ctrl.controller.ocp.law_fields == ("C1", "C2", "A1", "A2")
    assert np.all(s["model_slope"] <= ctrl.max_slope)
    np.testing.assert_allclose(s["model_slope"], np.minimum(np.minimum(s["k_hat"], s["k_secant_hat"]).clip(0),
                                                            ctrl.max_slope), rtol=1e-12, atol=1e-15)
    rec = res.records[0]
    assert rec["nmpc_model"]["terminal_updates"] >= 1


@pytest.mark.slow
def test_estimated_model_nmpc_run_is_finite_and_deterministic():
    sc = PUSHED
    a = run_study([sc], ["nmpc_rti[ice model]", "nmpc_rti[estimated model]"], quick=True, ideal_controllers=())
    b = run_study([sc], ["nmpc_rti[ice model]", "nmpc_rti[estimated model]"], quick=True, ideal_controllers=())
    assert json.dumps(a.records) == json.dumps(b.records)
    for key, s in a.series.items():
        for name in ("theta_deg", "u_drive", "u_rw", "x"):
            assert np.all(np.isfinite(s[name])), (key, name)
    assert not any(r["fell"] for r in a.records)


@pytest.mark.slow
def test_report_with_every_nmpc_variant(tmp_path):
    from study.traction_study.nmpc import NMPC_CONTROLLERS

    sc = Scenario("short_ramp", "course_ice_patch", VelocityProfile.ramp(0.2, 0.2, 1.0), 2.5, x0_m=2.5)
    res = run_study([sc], list(NMPC_CONTROLLERS), quick=True, ideal_controllers=())
    assert [r["controller"] for r in res.records] == list(NMPC_CONTROLLERS)  # the NMPC runs with a command
    for c in NMPC_CONTROLLERS:
        s = res.series[f"{c}@short_ramp"]
        np.testing.assert_array_equal(s["v_ref"], [sc.profile.velocity(t) for t in s["t"]])
        assert abs(s["x_dot"][-1] - 0.2) < 0.05  # it tracks the command
    assert res.checks["settings"]["nmpc"]["estimated_model"]["max_slope"] > 0.195
    write_json(tmp_path / "metrics.json", res.records)
    write_json(tmp_path / "checks.json", res.checks)
    write_series(tmp_path / "series.npz", res.series)
    out = render("traction_study", tmp_path).write(tmp_path / "traction_study.pdf")
    assert out.stat().st_size > 10_000
