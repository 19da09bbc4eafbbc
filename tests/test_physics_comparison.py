"""The paper's plant model beside the physical one (study.reproduce_paper.physics), on synthetic records."""

from __future__ import annotations

import pytest

from study.reproduce_paper.physics import EFFECTS, model_comparison, validity_table, verdict_changes


def _rec(model: str, ctrl: str, surf: str, *, recovered: bool = True, valid: bool = True, long_fell: bool | None = None,
         **kw) -> dict:
    rec = {"interpretation": "r", "model": model, "controller": ctrl, "surface": surf, "fell": not recovered,
           "recovered": recovered, "duration_s": 10.0, "physically_valid": valid,
           "validity_violations": [] if valid else [{"name": "lift_off", "t_s": 0.014}],
           "min_normal_force_N": 300.0 if valid else -50.0, "max_friction_utilisation": 0.2 if valid else 5.0,
           "max_relative_wheel_speed_rad_s": 3.0, "no_load_wheel_speed_rad_s": 2.0 if model == "paper" else 2.0,
           "flight_time_s": 0.02 if model == "physical" else None, "slide_time_s": None}
    if long_fell is not None:
        rec.update(long_horizon_s=30.0, long_fell=long_fell, long_recovered=not long_fell,
                   long_physically_valid=valid, long_validity_violations=rec["validity_violations"])
    rec.update(kw)
    return rec


def test_a_violation_that_changes_nothing_reads_differently_from_one_that_changes_the_outcome():
    recs = [
        _rec("paper", "a", "no_slip"), _rec("physical", "a", "no_slip"),                          # valid
        _rec("paper", "b", "no_slip", valid=False), _rec("physical", "b", "no_slip"),             # same outcome
        _rec("paper", "c", "ice", valid=False), _rec("physical", "c", "ice", recovered=False),    # it falls
    ]
    out = {e["controller"]: e for e in model_comparison(recs)}
    assert [out[k]["effect"] for k in "abc"] == ["valid", "unchanged", "changed"]
    assert set(EFFECTS) == {"valid", "unchanged", "changed"}
    assert out["c"]["paper_outcome"] == "recovers" and out["c"]["physical_outcome"] == "falls"
    assert out["b"]["paper_violations"] == [{"name": "lift_off", "t_s": 0.014}]
    assert out["b"]["physical_flight_time_s"] == 0.02


def test_the_comparison_uses_the_long_horizon_when_both_runs_have_it():
    """Up at 10 s under both models, down by 30 s under the physical one only: the outcome changes."""
    recs = [_rec("paper", "a", "frictionless", valid=False, long_fell=False),
            _rec("physical", "a", "frictionless", long_fell=True)]
    (e,) = model_comparison(recs)
    assert (e["horizon_s"], e["paper_outcome"], e["physical_outcome"], e["effect"]) == (30.0, "recovers", "falls",
                                                                                      "changed")
    assert e["physical_outcome_run_length"] == "recovers"
    # a paper run valid over 10 s but not over 30 s is not valid
    recs = [_rec("paper", "a", "ice", long_fell=False), _rec("physical", "a", "ice", long_fell=False)]
    recs[0]["long_physically_valid"] = False
    assert model_comparison(recs)[0]["effect"] == "unchanged"


def test_validity_table_per_reading():
    recs = [_rec("paper", "a", "no_slip", valid=False), _rec("paper", "a", "ice"), _rec("physical", "a", "no_slip")]
    (row,) = validity_table(recs, "paper")
    assert row["min_normal_force_N"] == -50.0 and row["max_friction_utilisation_no_slip"] == 5.0
    assert (row["n_runs"], row["n_physically_valid"]) == (2, 1)
    assert validity_table(recs, "physical")[0]["n_runs"] == 1


def test_verdict_changes_lists_only_the_claims_that_differ():
    claims = [{"id": "c1", "interpretation": "r", "model": "paper", "status": "not_evaluated", "evidence": "e"},
              {"id": "c1", "interpretation": "r", "model": "physical", "status": "fails", "evidence": "f"},
              {"id": "c2", "interpretation": "r", "model": "paper", "status": "holds", "evidence": "e"},
              {"id": "c2", "interpretation": "r", "model": "physical", "status": "holds", "evidence": "e"}]
    (ch,) = verdict_changes(claims)
    assert (ch["id"], ch["paper"], ch["physical"]) == ("c1", "not_evaluated", "fails")


@pytest.mark.parametrize("model", ["paper", "physical"])
def test_records_of_the_other_model_are_ignored_without_a_partner(model):
    assert model_comparison([_rec(model, "a", "no_slip")]) == []
