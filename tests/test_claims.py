"""Claim statuses and margins on synthetic run records, and the main-reading criterion (v2)."""

from __future__ import annotations

import copy
from collections.abc import Callable

import pytest

from study.reproduce_paper.claims import CLAIMS, THRESHOLDS, Margin, evaluate_claims, settling_resolution
from study.reproduce_paper.criterion import (
    CRITERION_CLAIMS,
    EXPECTED_OUTCOMES,
    choose_main,
    consistent_with_text,
    mark_calibrated,
    reference_plant,
)

CTRLS = ("baseline", "low_friction", "reaction_wheel")
SURFS = ("no_slip", "ice", "frictionless")


def _rec(
    interp: str,
    ctrl: str,
    surf: str,
    *,
    model: str = "paper",
    fell: bool = False,
    ts: float | None = 1.0,
    overshoot: float = 5.0,
    final: float = 0.01,
    abscissa: float = -0.5,
    early_frac: float = 1.0,
    rw_peak: float = 0.0,
    long: bool = True,
) -> dict:
    rec = {
        "interpretation": interp,
        "model": model,
        "controller": ctrl,
        "surface": surf,
        "fell": fell,
        "t_fall_s": 0.3 if fell else None,
        "recovered": not fell,
        "settling_time_s": None if fell else ts,
        "settling_time_5pct_s": None if fell or ts is None else 0.8 * ts,
        "overshoot_pct": None if fell else overshoot,
        "final_tilt_deg": 20.0 if fell else final,
        "linear_abscissa_per_s": abscissa,
        "early_peak_drive_current_fraction": early_frac,
        "early_peak_rw_torque_Nm": rw_peak,
        "drive_saturated_until_s": None if early_frac < 0.999 else (0.3 if fell else 0.015),
        "initial_tilt_deg": 10.0,
        "duration_s": 10.0,
        "control_rate_hz": 1000.0,
        "physically_valid": True,
        "validity_violations": [],
    }
    if long:
        rec.update(long_horizon_s=30.0, long_fell=fell, long_t_fall_s=0.3 if fell else None, long_recovered=not fell,
                   long_final_tilt_deg=20.0 if fell else final / 10, long_physically_valid=True,
                   long_validity_violations=[])
    return rec


def paper_like(interp: str = "x", model: str = "paper") -> list[dict]:
    """Records that reproduce the paper's pattern: everything recovers except the baseline on frictionless."""
    recs = []
    for c in CTRLS:
        for s in SURFS:
            ts = {"baseline": 2.0, "low_friction": 1.0, "reaction_wheel": 0.5}[c] * (1 + SURFS.index(s))
            recs.append(
                _rec(
                    interp,
                    c,
                    s,
                    model=model,
                    fell=(c, s) == ("baseline", "frictionless"),
                    ts=ts,
                    overshoot=15.0 if s != "no_slip" else 3.0,
                    final=0.5 if c == "baseline" else 0.01,
                    abscissa=1.0 if (c, s) == ("baseline", "frictionless") else -0.5,
                    rw_peak=30.0 if c == "reaction_wheel" else 0.1,
                )
            )
    return recs


def both_models(interp: str = "x") -> list[dict]:
    return paper_like(interp, "paper") + paper_like(interp, "physical")


def _edit(recs: list[dict], ctrl: str, surf: str, model: str | None = None, **changes) -> list[dict]:
    for r in recs:
        if (r["controller"], r["surface"]) == (ctrl, surf) and (model is None or r["model"] == model):
            r.update(changes)
    return recs


def _fall(recs: list[dict], ctrl: str, surf: str, t: float = 0.4, model: str | None = None) -> list[dict]:
    return _edit(recs, ctrl, surf, model, fell=True, recovered=False, t_fall_s=t, settling_time_s=None,
                 settling_time_5pct_s=None, overshoot_pct=None, long_fell=True, long_recovered=False, long_t_fall_s=t)


def _invalid(recs: list[dict], ctrl: str, surf: str, model: str | None = None) -> list[dict]:
    return _edit(recs, ctrl, surf, model, physically_valid=False, long_physically_valid=False,
                 validity_violations=[{"name": "lift_off", "t_s": 0.014}],
                 long_validity_violations=[{"name": "lift_off", "t_s": 0.014}])


def _reading(rw_ratio: float = 1.0, scale: float = 1.0) -> dict:
    return {
        "choices": {"rw_gear_ratio": rw_ratio, "gear_friction_scale": scale},
        "plant": {"i_max_rw": 5.0},
        "K_tR": 0.75,
    }


def _by_id(claims: list[dict], interp: str = "x", model: str = "paper") -> dict[str, dict]:
    return {c["id"]: c for c in claims if c["interpretation"] == interp and c["model"] == model}


def test_every_claim_holds_on_the_papers_pattern():
    claims = evaluate_claims(both_models(), ["x"])
    assert len(claims) == 2 * len(CLAIMS)
    for model in ("paper", "physical"):
        c = _by_id(claims, model=model)
        assert set(c) == {cl.id for cl in CLAIMS}
        assert {x["status"] for x in c.values()} == {"holds"}, {k: x["evidence"] for k, x in c.items()
                                                                  if x["status"] != "holds"}
        assert all(x["holds"] is True and x["interpretation"] == "x" and "configuration" not in x for x in c.values())
    outcome = _by_id(claims)["s4-only-new-frictionless"]
    assert outcome["horizon_s"] == 30.0 and outcome["run_length_status"] == "holds" and outcome["run_length_s"] == 10


# For each claim, an edit of the paper's pattern under which it fails (not: is not evaluated).
BREAKS: dict[str, Callable[[list[dict]], list[dict]]] = {
    "s3-baseline-unstable-frictionless": lambda r: _edit(r, "baseline", "frictionless", linear_abscissa_per_s=-0.2),
    "s3-baseline-falls-frictionless": lambda r: _edit(
        r, "baseline", "frictionless", fell=False, recovered=True, t_fall_s=None, settling_time_s=3.0,
        settling_time_5pct_s=2.4, overshoot_pct=15.0, final_tilt_deg=0.01, long_fell=False, long_recovered=True,
        long_t_fall_s=None, long_final_tilt_deg=0.0),
    "s3-baseline-deteriorates": lambda r: _edit(r, "baseline", "ice", settling_time_s=0.5, settling_time_5pct_s=0.4),
    "s4-all-recover-no-slip": lambda r: _fall(r, "low_friction", "no_slip"),
    "s4-baseline-final-error": lambda r: _edit(r, "baseline", "no_slip", final_tilt_deg=0.014),  # 0.004 deg more
    "s4-lf-faster-no-slip": lambda r: _edit(r, "low_friction", "no_slip", settling_time_s=3.0,
                                            settling_time_5pct_s=2.4),
    "s4-rw-fastest-no-slip": lambda r: _edit(r, "reaction_wheel", "no_slip", settling_time_s=5.0,
                                             settling_time_5pct_s=4.0),
    "s4-drive-saturates-early": lambda r: _edit(r, "baseline", "no_slip", early_peak_drive_current_fraction=0.5,
                                                drive_saturated_until_s=None),
    "s4-rw-adds-30Nm": lambda r: _edit(r, "reaction_wheel", "no_slip", early_peak_rw_torque_Nm=11.0),
    "s4-all-recover-ice": lambda r: _fall(r, "reaction_wheel", "ice"),
    "s4-new-beat-baseline-ice": lambda r: _edit(r, "low_friction", "ice", settling_time_s=6.0,
                                                settling_time_5pct_s=4.8),
    "s4-rw-fastest-ice": lambda r: _edit(r, "reaction_wheel", "ice", settling_time_s=5.0, settling_time_5pct_s=4.0),
    "s4-rw-overshoot-ice": lambda r: _edit(r, "reaction_wheel", "ice", overshoot_pct=5.0),
    "s4-only-new-frictionless": lambda r: _fall(r, "low_friction", "frictionless"),
    "s4-new-overshoot-frictionless": lambda r: _edit(r, "low_friction", "frictionless", overshoot_pct=3.0),
    "s4-new-outperform-baseline": lambda r: _edit(r, "low_friction", "no_slip", settling_time_s=3.0,
                                                  settling_time_5pct_s=2.4),
    "s6-new-stable-linear": lambda r: _edit(r, "low_friction", "ice", linear_abscissa_per_s=0.3),
}


def test_every_claim_has_an_input_on_which_it_fails():
    assert set(BREAKS) == {c.id for c in CLAIMS}


@pytest.mark.parametrize("cid", sorted(BREAKS))
def test_each_claim_can_fail(cid):
    recs = BREAKS[cid](paper_like())
    c = _by_id(evaluate_claims(recs, ["x"]))[cid]
    assert c["status"] == "fails" and c["holds"] is False, c["evidence"]


def test_linear_stability_is_tested_apart_from_recovery():
    """A baseline that falls from 10 deg but is linearly stable on frictionless: the 'unstable' claim fails."""
    recs = _edit(paper_like(), "baseline", "frictionless", linear_abscissa_per_s=-0.2)
    c = _by_id(evaluate_claims(recs, ["x"]))
    assert c["s3-baseline-unstable-frictionless"]["status"] == "fails"
    assert c["s3-baseline-falls-frictionless"]["status"] == "holds"
    m = c["s3-baseline-unstable-frictionless"]["margins"][0]
    assert m["value"] == -0.2 and m["margin"] == pytest.approx(-0.2 - THRESHOLDS["linear_stability_tol_per_s"])


def test_a_failed_precondition_is_not_evaluated():
    """The RW falls on ice: its overshoot there and the ice ranking cannot be evaluated (holds is null)."""
    recs = _fall(paper_like(), "reaction_wheel", "ice")
    c = _by_id(evaluate_claims(recs, ["x"]))
    for cid in ("s4-rw-overshoot-ice", "s4-rw-fastest-ice"):
        assert c[cid]["status"] == "not_evaluated" and c[cid]["holds"] is None
        assert c[cid]["evidence"].startswith("not evaluated:") and "RW on ice fell" in c[cid]["evidence"]
    assert c["s4-all-recover-ice"]["status"] == "fails"  # the outcome itself is a test, not a precondition
    assert c["s4-new-beat-baseline-ice"]["status"] == "fails"


def test_deteriorates_requires_the_baseline_to_recover_on_ice():
    recs = _fall(paper_like(), "baseline", "ice", t=0.38)
    c = _by_id(evaluate_claims(recs, ["x"]))
    assert c["s3-baseline-deteriorates"]["status"] == "fails"
    assert "must still recover" in c["s3-baseline-deteriorates"]["evidence"]
    assert c["s4-new-beat-baseline-ice"]["status"] == "not_evaluated"  # compared with a recovering baseline


def test_threshold_verdicts_show_their_margin():
    recs = _edit(paper_like(), "reaction_wheel", "ice", overshoot_pct=8.6)
    c = _by_id(evaluate_claims(recs, ["x"]))["s4-rw-overshoot-ice"]
    assert c["status"] == "fails"
    (m,) = c["margins"]
    assert (m["value"], m["threshold"], m["sense"], m["unit"]) == (8.6, 10.0, ">=", "%")
    assert m["margin"] == pytest.approx(-1.4)
    assert "8.6 % against >= 10 %" in c["evidence"] and "margin -1.4" in c["evidence"]


def test_margin_sign_sense_and_resolution():
    assert Margin("q", 3.0, 2.0, ">=").margin == 1.0 and Margin("q", 3.0, 2.0, "<=").margin == -1.0
    assert Margin("q", 2.0, 2.0, ">=").met
    assert not Margin("q", 2.001, 2.0, ">=", resolution=0.002).decided
    assert Margin("q", 2.003, 2.0, ">=", resolution=0.002).decided
    assert Margin("q", float("inf"), 2.0, ">=", resolution=float("inf")).decided
    with pytest.raises(ValueError):
        Margin("q", 1.0, 1.0, ">")


def test_a_settling_difference_within_the_resolution_is_not_evaluated():
    """1 ms apart at 1 kHz (two samples resolve 2 ms), or an ordering that the 5 % band reverses: not a pass."""
    recs = _edit(paper_like(), "reaction_wheel", "no_slip", settling_time_s=0.999, settling_time_5pct_s=0.799)
    recs = _edit(recs, "low_friction", "no_slip", settling_time_s=1.0, settling_time_5pct_s=0.8)
    c = _by_id(evaluate_claims(recs, ["x"]))["s4-rw-fastest-no-slip"]
    assert c["status"] == "not_evaluated" and c["holds"] is None and "resolution" in c["evidence"]
    m = next(m for m in c["margins"] if "low-friction" in m["quantity"])
    assert m["margin"] == pytest.approx(0.001) and m["resolution"] == pytest.approx(0.002) and not m["decided"]
    # 20 ms faster in the 2 % band but 30 ms slower in the 5 % band: the band decides, not the paper
    recs = _edit(paper_like(), "low_friction", "no_slip", settling_time_s=1.98, settling_time_5pct_s=1.63)
    base = next(r for r in recs if (r["controller"], r["surface"]) == ("baseline", "no_slip"))
    base["settling_time_5pct_s"] = 1.6
    lf = next(r for r in recs if (r["controller"], r["surface"]) == ("low_friction", "no_slip"))
    assert settling_resolution(lf, base) == pytest.approx(0.05)
    assert _by_id(evaluate_claims(recs, ["x"]))["s4-lf-faster-no-slip"]["status"] == "not_evaluated"
    # a clear failure elsewhere still fails the claim
    recs = _edit(recs, "low_friction", "no_slip", settling_time_s=3.0, settling_time_5pct_s=2.4)
    assert _by_id(evaluate_claims(recs, ["x"]))["s4-lf-faster-no-slip"]["status"] == "fails"


def test_a_run_outside_its_models_validity_is_no_result():
    """The paper model's baseline lifts off on frictionless ground: the fall is no result there; the physical
    model's valid run decides there; eigenvalue claims do not read runs."""
    recs = _invalid(both_models(), "baseline", "frictionless", model="paper")
    claims = evaluate_claims(recs, ["x"])
    paper, phys = _by_id(claims), _by_id(claims, model="physical")
    for cid in ("s3-baseline-falls-frictionless", "s4-only-new-frictionless"):
        assert paper[cid]["status"] == "not_evaluated" and "validity" in paper[cid]["evidence"]
        assert "lift_off at 0.014 s" in paper[cid]["evidence"]
        assert phys[cid]["status"] == "holds"
    assert paper["s3-baseline-unstable-frictionless"]["status"] == "holds"


def test_outcomes_are_judged_over_the_long_horizon_with_the_run_length_beside():
    """A baseline that is up at 10 s and falls at 22 s on frictionless ground; an RW that falls at 20 s on no-slip."""
    recs = _edit(paper_like(), "baseline", "frictionless", fell=False, recovered=True, t_fall_s=None,
                 settling_time_s=4.0, settling_time_5pct_s=3.2, overshoot_pct=20.0, final_tilt_deg=0.2,
                 long_fell=True, long_recovered=False, long_t_fall_s=22.0, long_final_tilt_deg=45.1)
    recs = _edit(recs, "reaction_wheel", "no_slip", long_fell=True, long_recovered=False, long_t_fall_s=20.0)
    recs.append(_rec("x", "robust", "no_slip", long=False))  # an extra controller has no long run; no claim reads it
    c = _by_id(evaluate_claims(recs, ["x"]))
    falls = c["s3-baseline-falls-frictionless"]
    assert (falls["status"], falls["run_length_status"], falls["horizon_s"]) == ("holds", "fails", 30.0)
    assert "fell at 22.00 s" in falls["evidence"]
    rec = c["s4-all-recover-no-slip"]
    assert (rec["status"], rec["run_length_status"]) == ("fails", "holds")
    # without long-horizon keys the run length decides
    short = [{k: v for k, v in r.items() if not k.startswith("long_")} for r in recs]
    assert _by_id(evaluate_claims(short, ["x"]))["s3-baseline-falls-frictionless"]["status"] == "fails"


def test_the_drive_saturation_must_end_while_the_robot_recovers():
    """Saturated from the start until a fall (as under 'literal'), or until the end of the run: fails."""
    recs = _fall(paper_like(), "baseline", "no_slip", t=0.48)
    c = _by_id(evaluate_claims(recs, ["x"]))["s4-drive-saturates-early"]
    assert c["status"] == "fails" and "ends only with the run" in c["evidence"]
    recs = _edit(paper_like(), "low_friction", "no_slip", drive_saturated_until_s=10.0)
    assert _by_id(evaluate_claims(recs, ["x"]))["s4-drive-saturates-early"]["status"] == "fails"
    recs = _edit(paper_like(), "low_friction", "no_slip", drive_saturated_until_s=0.16)  # released later: holds
    c = _by_id(evaluate_claims(recs, ["x"]))["s4-drive-saturates-early"]
    assert c["status"] == "holds" and "until 0.160 s" in c["evidence"]


def test_the_final_error_needs_a_visible_difference_that_decays():
    recs = _edit(paper_like(), "baseline", "no_slip", final_tilt_deg=0.014)  # 0.004 deg above the others
    c = _by_id(evaluate_claims(recs, ["x"]))["s4-baseline-final-error"]
    assert c["status"] == "fails"
    assert c["margins"][0]["threshold"] == pytest.approx(THRESHOLDS["visible_tilt_error_pct"] / 100 * 10.0)
    recs = _edit(paper_like(), "baseline", "no_slip", long_final_tilt_deg=0.8)  # grows instead of reaching 0
    c = _by_id(evaluate_claims(recs, ["x"]))["s4-baseline-final-error"]
    assert c["status"] == "fails" and c["margins"][1]["margin"] == pytest.approx(0.5 - 0.8)


def test_the_30Nm_is_calibrated_only_where_the_gear_ratio_comes_from_it():
    recs = paper_like("a") + paper_like("b") + copy.deepcopy(paper_like("c"))
    for r in recs:
        if r["interpretation"] == "c" and r["controller"] == "reaction_wheel" and r["surface"] == "no_slip":
            r["early_peak_rw_torque_Nm"] = 11.0  # the capacity is there, the controller uses less of it
    readings = {"a": _reading(rw_ratio=8.0), "b": _reading(rw_ratio=1.0), "c": _reading(rw_ratio=8.0)}
    claims = evaluate_claims(recs, ["a", "b", "c"], readings)
    a, b, c = (_by_id(claims, n)["s4-rw-adds-30Nm"] for n in "abc")
    assert a["status"] == "calibrated" and a["holds"] is True and "30 N m / (K_t,R x i_max,R)" in a["calibrated_by"]
    assert b["status"] == "holds" and b["calibrated_by"] is None
    assert c["status"] == "fails" and c["holds"] is False  # a calibrated premise does not make a shortfall pass
    assert c["margins"][0]["margin"] == pytest.approx(11.0 - 24.0)


def _choose(recs: list[dict], order: list[str], readings: dict) -> tuple[dict, list[dict]]:
    claims = evaluate_claims(recs, order, readings)
    return choose_main(claims, recs, readings, order), claims


def test_criterion_chooses_the_valid_reading_that_reproduces_under_both_models():
    """'fast' reproduces under the paper's model only through runs that lift off, and loses ice and frictionless
    ground under the physical one; 'good' reproduces under both; 'lossless' is a sensitivity case."""
    fast, good, lossless = both_models("fast"), both_models("good"), both_models("lossless")
    for c in CTRLS:
        for s in SURFS:
            _invalid(fast, c, s, model="paper")
            if s != "no_slip" and (c, s) != ("baseline", "frictionless"):
                _fall(fast, c, s, model="physical")
    order = ["fast", "lossless", "good"]
    readings = {"fast": _reading(), "lossless": _reading(scale=0.0), "good": _reading()}
    out, claims = _choose(fast + lossless + good, order, readings)
    assert out["main_interpretation"] == "good" and out["reproduces_all"] and not out["no_valid_reproducing_reading"]
    assert out["candidates"] == ["fast", "good"] and out["valid_reproducing_readings"] == ["good"]
    f = out["readings"]["fast"]
    assert (f["n_outcomes_paper"], f["n_outcomes_physical"], f["n_outcomes_both"]) == (0, 4, 0)
    assert f["outcomes"]["low_friction/ice"]["paper"]["outcome"] is None  # an invalid run is no outcome
    assert out["readings"]["good"]["n_outcomes_both"] == len(EXPECTED_OUTCOMES)
    mark_calibrated(claims, out)
    for c in claims:
        if c["id"] in CRITERION_CLAIMS:
            assert c["used_by_criterion"]
            assert (c["status"] == "calibrated") == (c["interpretation"] == "good")
        elif c["interpretation"] == "good":
            assert c["status"] == "holds"  # every other claim stays an independent test


def test_without_a_valid_reproducing_reading_the_stated_score_chooses_and_says_so():
    """'weak' falls on frictionless ground under both models (a valid 7 of 9); 'fast' reproduces all nine under the
    paper's model with valid runs but its physical runs fall on ice: 6 under both. 'weak' wins on outcomes under both,
    and the flag says that no reading is valid and reproducing."""
    weak, fast = both_models("weak"), both_models("fast")
    for c in ("low_friction", "reaction_wheel"):
        _fall(weak, c, "frictionless")
    for c in CTRLS:
        _fall(fast, c, "ice", model="physical")
    order = ["fast", "weak"]
    out, claims = _choose(fast + weak, order, {"fast": _reading(), "weak": _reading()})
    assert out["main_interpretation"] == "weak" and out["no_valid_reproducing_reading"] and not out["reproduces_all"]
    assert (out["readings"]["weak"]["n_outcomes_both"], out["readings"]["fast"]["n_outcomes_both"]) == (7, 6)
    assert out["why"].startswith("No reading consistent with the text is both physically valid and reproducing")
    mark_calibrated(claims, out)
    st = {(c["id"], c["model"]): c["status"] for c in claims if c["interpretation"] == "weak"}
    assert st["s4-only-new-frictionless", "paper"] == "fails"  # a criterion claim that fails is not calibrated
    assert st["s4-all-recover-no-slip", "paper"] == "calibrated"
    assert st["s4-all-recover-no-slip", "physical"] == "calibrated"


def test_ties_go_to_the_physical_model_then_the_orderings():
    a, b = both_models("a"), both_models("b")
    _fall(a, "low_friction", "ice", model="paper")  # a: 8 under both, 9 physical
    _fall(b, "low_friction", "ice", model="physical")  # b: 8 under both, 8 physical
    out, _ = _choose(b + a, ["b", "a"], {"a": _reading(), "b": _reading()})
    assert out["main_interpretation"] == "a"
    c, d = both_models("c"), both_models("d")
    _edit(c, "reaction_wheel", "ice", model="physical", overshoot_pct=5.0)  # one overshoot word fewer
    out, _ = _choose(c + d, ["c", "d"], {"c": _reading(), "d": _reading()})
    assert out["main_interpretation"] == "d" and out["readings"]["c"]["n_overshoot_both"] == 1


def test_reference_plant_says_why_the_other_studies_keep_their_plant():
    a, b = both_models("a"), both_models("b")
    _fall(b, "low_friction", "ice")
    out, _ = _choose(a + b, ["a", "b"], {"a": _reading(), "b": _reading()})
    same = reference_plant(out, "a")
    assert same["same"] and "the reading this criterion chooses" in same["why"]
    other = reference_plant(out, "b")
    assert not other["same"] and other["why"].startswith("The other studies keep b")
    assert "8 of 9 outcomes under both models" in other["why"] and "9 (9) for a" in other["why"]
    assert "did not run it" in reference_plant(out, "zz")["why"]


def test_consistency_with_the_text():
    assert consistent_with_text({"gear_friction_scale": 1.0})[0]
    ok, why = consistent_with_text({"gear_friction_scale": 0.0})
    assert not ok and "sensitivity case" in why
