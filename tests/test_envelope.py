"""The actuator envelope (issue 20, item 5): its grid plant and drive, the expected outcomes and orderings, the
contact rule, points known inside and outside, and determinism."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from study.common.bundle import clean_json
from study.common.envelope import EnvelopeGrid, RunTask, compute_envelope, point_verdict, run_task, runs_to_rerun
from study.common.envelope.contact_run import contact_result
from study.common.envelope.runs import CONTACT_SIM
from study.common.paper_outcomes import (
    EXPECTED_OUTCOMES,
    ORDERING_RESOLUTION_SAMPLES,
    ORDERINGS,
    ordering_verdicts,
    orderings_matched,
    outcome_verdict,
)
from twr.actuators import (
    RESISTIVE_FRACTION,
    ActuatorPoint,
    differs_from_point_plant,
    grid_plant,
    point_drive,
    point_of,
    point_plant,
)
from twr.contact import Contact
from twr.interpretation import INTERPRETATIONS, MAIN, get_interpretation, resolve
from twr.lqr import design
from twr.params import PlantParams
from twr.rig.voltage_motor import current_window, drive_for
from twr.simulate import simulate
from twr.state import initial_state
from twr.surfaces import get_surface

BASE = resolve(MAIN)
DT = 1e-3


# --------------------------------------------------------------------------- #
# the grid plant and drive                                                     #
# --------------------------------------------------------------------------- #


@pytest.mark.parametrize("name", ["geared", "geared_lossless", "motor_side"])
def test_grid_plant_is_the_named_reading_at_its_point(name):
    """At a named reading's point the map's plant and drive are that reading's (field by field, to rounding)."""
    point = point_of(name)
    mine, theirs = point_plant(point, BASE), resolve(name)
    for f in dataclasses.fields(PlantParams):
        a, b = getattr(mine, f.name), getattr(theirs, f.name)
        assert a == pytest.approx(b, rel=1e-12, abs=1e-15) if isinstance(a, float) else a == b, f.name
    d_mine, d_theirs = point_drive(point, get_interpretation(name).n_drive_motors), drive_for(name)
    for f in ("supply_V", "resistance_ohm", "k_e", "gear_ratio"):
        assert getattr(d_mine, f) == pytest.approx(getattr(d_theirs, f), rel=1e-12), f
    assert differs_from_point_plant(name, BASE) == []


def test_literal_is_off_the_map_in_the_named_fields_only():
    """Table 1 as printed has gear friction on the absolute speed and the RW's friction at another scale than its
    drive's (one drive train): it lies near, not on, the map; everything else is its own."""
    assert set(differs_from_point_plant("literal", BASE)) == {"friction_speed", "b_rw"}
    p = point_of("literal")
    assert (p.peak_drive_torque_Nm, p.no_load_wheel_speed_rad_s, p.peak_rw_torque_Nm) == pytest.approx((7.5, 48, 3.75))


def test_grid_plant_changes_only_the_actuators_and_can_differ():
    p = point_plant(ActuatorPoint(45.0, 12.0, 0.3, 15.0), BASE)
    assert (p.k_drive, p.b_drive, p.k_rw, p.b_rw) == pytest.approx((9.0, 0.3 * 2.8, 3.0, 0.3 * 0.7))
    same = [f.name for f in dataclasses.fields(PlantParams) if getattr(p, f.name) == getattr(BASE, f.name)]
    assert set(same) == {f.name for f in dataclasses.fields(PlantParams)} - {"k_drive", "b_drive", "k_rw", "b_rw"}
    # the frontier's use: the RW stays the base plant's unless asked
    q = grid_plant(BASE, 45.0, 0.3)
    assert (q.k_rw, q.b_rw) == (BASE.k_rw, BASE.b_rw)


@pytest.mark.parametrize("bad", [dict(peak_drive_torque_Nm=0.0), dict(no_load_wheel_speed_rad_s=-1.0),
                                 dict(gear_friction_scale=-0.1), dict(peak_rw_torque_Nm=math.inf),
                                 dict(peak_drive_torque_Nm=True)])
def test_bad_points_are_refused_naming_the_field(bad):
    args = dict(peak_drive_torque_Nm=15.0, no_load_wheel_speed_rad_s=48.0, gear_friction_scale=1.0,
                peak_rw_torque_Nm=30.0) | bad
    with pytest.raises(ValueError, match=next(iter(bad))):
        ActuatorPoint(**args)


def test_stall_torque_times_no_load_speed_is_the_electrical_power(rng):
    """T w_0 = n V i_max for every point (closed form), and the drive's torque-speed corners are (T, w_0)."""
    for _ in range(20):
        T, w0 = float(rng.uniform(5, 400)), float(rng.uniform(1, 100))
        n = int(rng.integers(1, 3))
        pt = ActuatorPoint(T, w0, 1.0, 30.0)
        d = point_drive(pt, n)
        assert pt.electrical_power_W == pytest.approx(n * d.supply_V * 5.0, rel=1e-12)
        assert d.no_load_speed() == pytest.approx(w0, rel=1e-12)
        # stall: the current limit binds (the window is far wider), so the torque is T
        lo, hi = current_window(d, 0.0)
        assert hi > 5.0 and n * d.k_e_wheel * 5.0 == pytest.approx(T, rel=1e-12)
        # full current until (1 - R i / V) w_0, nothing at w_0
        assert d.full_current_speed(5.0) == pytest.approx((1 - RESISTIVE_FRACTION) * w0, rel=1e-12)
        assert current_window(d, w0)[1] == pytest.approx(0.0, abs=1e-9)
    # Table 1's 72 V x 5 A x 2 motors: geared and motor_side are on one iso-power line, literal (one motor) at half
    assert point_of("geared").electrical_power_W == pytest.approx(720.0)
    assert point_of("motor_side").electrical_power_W == pytest.approx(720.0)
    assert point_of("literal").electrical_power_W == pytest.approx(360.0)


def test_grid_axes_are_checked():
    with pytest.raises(ValueError, match="increasing"):
        EnvelopeGrid((15.0, 7.5), (48.0,), (1.0,), (30.0,))
    with pytest.raises(ValueError, match="non-empty"):
        EnvelopeGrid((), (48.0,), (1.0,), (30.0,))
    with pytest.raises(ValueError, match="no_load"):
        EnvelopeGrid((15.0,), (0.0,), (1.0,), (30.0,))
    g = EnvelopeGrid((7.5, 15.0), (12.0, 48.0), (0.0, 1.0), (15.0, 30.0))
    assert len(g) == len(g.points()) == 16 and len(g.drive_points()) == 8


# --------------------------------------------------------------------------- #
# expected outcomes and orderings                                              #
# --------------------------------------------------------------------------- #


def _table(**changes) -> dict:
    """Records as the paper reports them: every run recovers and settles except the baseline on frictionless
    ground; settling times in the paper's order (RW < low-friction < baseline; no-slip < ice)."""
    ts = {"reaction_wheel": 0.05, "low_friction": 0.08, "baseline": 0.12}
    out = {}
    for (c, s), want in EXPECTED_OUTCOMES.items():
        out[c, s] = {"recovered": want, "settling_time_s": ts[c] * (1.5 if s == "ice" else 1.0) if want else None,
                     "fell": not want}
    for key, rec in changes.items():
        c, s = key.split("__")
        out[c, s] = {**out[c, s], **rec}
    return out


def test_expected_outcomes_are_figs_5_to_9_and_the_verdict_can_fail():
    assert sum(EXPECTED_OUTCOMES.values()) == 8 and not EXPECTED_OUTCOMES["baseline", "frictionless"]
    assert outcome_verdict(_table())["outcomes_matched"]
    v = outcome_verdict(_table(baseline__frictionless={"recovered": True}))
    assert not v["outcomes_matched"] and v["missed"] == ["baseline/frictionless"] and v["n_outcomes_matched"] == 8
    v = outcome_verdict(_table(reaction_wheel__ice={"recovered": False}))
    assert v["missed"] == ["reaction_wheel/ice"]
    with pytest.raises(KeyError, match="baseline/ice"):
        outcome_verdict({k: r for k, r in _table().items() if k != ("baseline", "ice")})


def test_orderings_hold_fail_and_tie_within_the_sampling_resolution():
    ok = ordering_verdicts(_table(), DT)
    assert orderings_matched(ok) is True and all(o["status"] == "holds" for o in ok.values())
    # the RW settling one sample before the low-friction controller on ice: a tie, not a verdict; two samples: holds
    name = "reaction_wheel/ice < low_friction/ice"
    assert ORDERING_RESOLUTION_SAMPLES == 2
    tie = ordering_verdicts(_table(reaction_wheel__ice={"settling_time_s": 0.08 * 1.5 - DT}), DT)
    assert tie[name]["status"] == "not_evaluated" and orderings_matched(tie) is None
    two = ordering_verdicts(_table(reaction_wheel__ice={"settling_time_s": 0.08 * 1.5 - 2 * DT}), DT)
    assert two[name]["status"] == "holds" and orderings_matched(two) is True
    bad = ordering_verdicts(_table(reaction_wheel__ice={"settling_time_s": 0.5}), DT)
    assert bad[name]["status"] == "fails" and bad[name]["margin_s"] == pytest.approx(0.12 - 0.5)
    assert orderings_matched(bad) is False
    gone = ordering_verdicts(_table(baseline__ice={"recovered": False, "settling_time_s": None}), DT)
    assert gone["baseline/no_slip < baseline/ice"]["status"] == "not_evaluated"


def test_orderings_are_the_claims_settling_time_comparisons():
    """Each ordering names claims of the reproduction; on records where one ordering fails, every claim containing
    it fails and the claims containing only holding orderings hold (the two definitions agree)."""
    from study.reproduce_paper.claims import CLAIMS, claim_record

    by_id = {c.id: c for c in CLAIMS}
    named = {cid for o in ORDERINGS for cid in o.claims}
    assert named <= set(by_id)

    def records(table):
        # the claims resolve a settling-time difference by the 2 % and the 5 % band: both are given (equal)
        return {k: {**r, "final_tilt_deg": 0.0, "overshoot_pct": 0.0, "t_fall_s": 1.0 if r["fell"] else None,
                    "settling_time_5pct_s": r["settling_time_s"]}
                for k, r in table.items()}

    base = records(_table())
    assert all(claim_record(by_id[cid], "x", base)["holds"] for cid in named)
    for o in ORDERINGS:
        fast, slow = o.faster, o.slower
        t = _table()
        table = records({**t, fast: {**t[fast], "settling_time_s": t[slow]["settling_time_s"] + 0.05}})
        assert ordering_verdicts(table, DT)[o.name]["status"] == "fails"
        for cid in named:
            contains = any(cid in p.claims and ordering_verdicts(table, DT)[p.name]["status"] == "fails"
                           for p in ORDERINGS)
            assert claim_record(by_id[cid], "x", table)["holds"] is (not contains), (o.name, cid)


# --------------------------------------------------------------------------- #
# the contact rule                                                             #
# --------------------------------------------------------------------------- #


def _run(c: str, s: str, *, recovered: bool | None = None, violations: tuple[str, ...] = (),
         model: str = "two_sided") -> dict:
    want = EXPECTED_OUTCOMES[c, s]
    return {"controller": c, "surface": s, "model": model, "recovered": want if recovered is None else recovered,
            "settling_time_s": 0.1 if (want if recovered is None else recovered) else None, "t_fall_s": None,
            "physically_valid": not violations,
            "validity_violations": [{"name": v, "t_s": 0.01} for v in violations], "flight_time_s": None,
            "slide_time_s": None, "max_relative_wheel_speed_rad_s": 1.0, "min_normal_force_N": 100.0,
            "max_friction_utilisation": 0.1}


def _runs(**special) -> dict:
    out = {k: _run(*k) for k in EXPECTED_OUTCOMES}
    for key, run in special.items():
        out[tuple(key.split("__"))] = run
    return out


def test_contact_reruns_only_where_they_can_change_the_verdict():
    lifted = _run("baseline", "no_slip", violations=("lift_off",))
    assert runs_to_rerun(_runs(baseline__no_slip=lifted)) == [("baseline", "no_slip")]
    # a standing run with the wrong outcome, or beyond the no-load speed, decides the point: no rerun
    assert runs_to_rerun(_runs(baseline__no_slip=lifted, reaction_wheel__ice=_run("reaction_wheel", "ice",
                                                                                  recovered=False))) == []
    fast = _run("low_friction", "frictionless", violations=("wheel_speed",))
    assert runs_to_rerun(_runs(baseline__no_slip=lifted, low_friction__frictionless=fast)) == []
    # a run invalid for contact and for speed is still rerun (sliding changes the wheel speed)
    both = _run("baseline", "no_slip", violations=("friction", "wheel_speed"))
    assert runs_to_rerun(_runs(baseline__no_slip=both)) == [("baseline", "no_slip")]


def test_point_verdict_counts_only_valid_runs():
    v = point_verdict(_runs(), DT)
    assert v["inside"] and v["physically_valid"] and v["paper_model_valid"] and v["orderings_matched"] is None
    lifted = _run("baseline", "no_slip", violations=("lift_off",))
    v = point_verdict(_runs(baseline__no_slip=lifted), DT)
    assert v["outcomes_matched"] and not v["physically_valid"] and not v["inside"]
    assert v["orderings_matched"] is None and v["violations"] == ["baseline/no_slip: lift_off at 0.010 s"]
    replaced = {**_run("baseline", "no_slip", model="contact"), "flight_time_s": 0.02, "slide_time_s": 0.03}
    v = point_verdict(_runs(baseline__no_slip=replaced), DT)
    assert v["inside"] and not v["paper_model_valid"] and v["contact_model_runs"] == ["baseline/no_slip"]
    assert (v["max_flight_time_s"], v["max_slide_time_s"]) == (0.02, 0.03)


def test_contact_run_joined_after_the_transient_is_the_full_contact_run():
    """360 N m at 48 rad/s: the RW controller's wheels slide on the no-slip floor for about 20 ms.  The unilateral
    contact for 1 s and then the two-sided model is the unilateral contact throughout, to rounding."""
    task = RunTask("reaction_wheel", ActuatorPoint(360.0, 48.0, 1.0, 30.0), ("no_slip",), MAIN, MAIN, contact=True)
    p, drive, limits = task.setup()
    ctrl = design("reaction_wheel", p, task.lqr_weights()).feedback()
    surface, z0 = get_surface("no_slip"), initial_state(10.0)
    joined, v, how = contact_result(p, surface, ctrl, z0, CONTACT_SIM, Contact(), drive, limits)
    full = simulate(p, surface, ctrl, z0, CONTACT_SIM, drive=drive, contact=Contact(), limits=limits)
    assert how.startswith("contact then two-sided")
    assert full.validity.slide_time_s > 0.005  # the case has a transient to model
    assert joined.t.shape == full.t.shape and np.array_equal(joined.t, full.t)
    np.testing.assert_allclose(joined.theta_deg, full.theta_deg, rtol=0, atol=1e-9)
    np.testing.assert_allclose(joined.z, full.z, rtol=0, atol=1e-8)
    fv = full.validity
    assert v.physically_valid == fv.physically_valid and v.slide_time_s == pytest.approx(fv.slide_time_s)
    assert v.min_normal_force_N == pytest.approx(fv.min_normal_force_N, rel=1e-9)
    assert v.max_relative_wheel_speed_rad_s == pytest.approx(fv.max_relative_wheel_speed_rad_s, rel=1e-9)


# --------------------------------------------------------------------------- #
# points known inside and outside, determinism                                 #
# --------------------------------------------------------------------------- #


@pytest.fixture(scope="module")
def small_envelope() -> dict:
    """Table 1's 7.5 N m and 45 N m, at 12 rad/s, Table 1's friction, the 30 N m RW; the geared reading."""
    grid = EnvelopeGrid((7.5, 45.0), (12.0,), (1.0,), (30.0,))
    env = compute_envelope(grid, named=["geared"], main_reading="geared")
    cpu = env.pop("cpu_s")  # a measurement, for session.json: not part of the result
    assert cpu["two_sided_runs"] > 0 and cpu["contact_runs"] == 0
    return env


def test_table_1_as_printed_cannot_hold_10_deg_and_is_outside(small_envelope):
    """7.5 N m is below the 8.1 N m that holding 10 deg on no-slip ground takes: nothing recovers there, whatever the
    speed; the point is outside."""
    rec = next(r for r in small_envelope["records"] if r["peak_drive_torque_Nm"] == 7.5)
    assert not rec["inside"] and not rec["outcomes_matched"]
    assert {"baseline/no_slip", "low_friction/no_slip"} <= set(rec["outcomes_missed"])
    assert not rec["runs"]["baseline/no_slip"]["recovered"]


def test_7_5_Nm_cannot_hold_10_deg_on_no_slip_ground():
    """The reason, from the equations of motion alone: at rest at 10 deg on no-slip ground the full drive torque
    (against the tilt) still leaves the tilt accelerating away from upright at 7.5 N m, and no longer at 8.5 N m."""
    from twr.dynamics import state_derivative
    from twr.state import THETA_DOT

    z = initial_state(10.0)
    for T, falls in ((7.5, True), (8.5, False)):
        p = point_plant(ActuatorPoint(T, 48.0, 1.0, 30.0), BASE)
        theta_dd = float(np.asarray(state_derivative(p, get_surface("no_slip"), z, np.array([5.0, 0.0])))[THETA_DOT])
        assert (theta_dd > 0.05) if falls else (theta_dd < -0.05), (T, theta_dd)


def test_a_stronger_faster_drive_is_inside(small_envelope):
    """45 N m with a 12 rad/s no-load speed (540 W, less than Table 1's 720 W): every outcome of Figs. 5-9, every run
    valid."""
    rec = next(r for r in small_envelope["records"] if r["peak_drive_torque_Nm"] == 45.0)
    assert rec["inside"] and rec["physically_valid"] and rec["paper_model_valid"]
    assert rec["electrical_power_W"] == pytest.approx(540.0)
    runs = rec["runs"]
    assert runs["baseline/frictionless"]["t_fall_s"] is not None  # the expected fall is a fall, not a slow drift
    for key, r in runs.items():
        assert r["physically_valid"] and r["min_normal_force_N"] > 100.0, key  # far from lift-off
        # the back-EMF binds on slip ground (the wheel runs up to just below 12 rad/s: the motor cannot drive it
        # faster); on no-slip ground the speed stays far below it and the floor's friction is not exhausted
        assert r["max_relative_wheel_speed_rad_s"] < 12.0, key
        if key.endswith("no_slip"):
            assert r["max_relative_wheel_speed_rad_s"] < 6.0 and r["max_friction_utilisation"] < 0.5, key
    assert small_envelope["named_readings"][0]["interpretation"] == "geared"
    assert small_envelope["main_reading_inside"] is False  # geared: 15 N m cannot hold ice and frictionless ground


def test_drive_only_runs_do_not_depend_on_the_rw_torque():
    """The envelope runs the drive-only controllers once per drive: neither their design nor their runs see the RW's
    torque constant (they command no RW current)."""
    def runs(controller: str, rw: float) -> list[dict]:
        out = run_task(RunTask(controller, ActuatorPoint(45.0, 12.0, 1.0, rw), ("ice",), MAIN, MAIN))
        return [{k: v for k, v in r.items() if k != "cpu_s"} for r in out]  # the CPU time is a measurement

    assert runs("low_friction", 30.0) == runs("low_friction", 3.75)
    assert runs("reaction_wheel", 30.0) != runs("reaction_wheel", 3.75)  # the RW controller does


def test_envelope_records_are_deterministic(small_envelope):
    """The same grid twice gives byte-identical records (no wall clock, no order dependence)."""
    grid = EnvelopeGrid((7.5, 45.0), (12.0,), (1.0,), (30.0,))
    again = compute_envelope(grid, map_fn=lambda f, xs: [f(x) for x in reversed(list(xs))][::-1],
                             named=["geared"], main_reading="geared")
    again.pop("cpu_s")
    a = json.dumps(clean_json(small_envelope), sort_keys=True)
    b = json.dumps(clean_json(again), sort_keys=True)
    assert a == b
    keys = {"peak_drive_torque_Nm", "no_load_wheel_speed_rad_s", "gear_friction_scale", "peak_rw_torque_Nm",
            "outcomes_matched", "orderings_matched", "physically_valid"}
    assert all(keys <= set(r) for r in small_envelope["records"]) and "main_reading_inside" in small_envelope
    assert not any("wall" in k for r in small_envelope["records"] for k in r)


# --------------------------------------------------------------------------- #
# the session and the reports                                                  #
# --------------------------------------------------------------------------- #


def test_map_categories_never_count_an_invalid_run():
    from reports.envelope import category

    rec = {"inside": True, "orderings_matched": None, "outcomes_matched": True, "physically_valid": True}
    assert category(rec) == "inside"
    assert category({**rec, "orderings_matched": True}) == "orderings"
    assert category({**rec, "inside": False, "physically_valid": False}) == "invalid_match"
    assert category({**rec, "inside": False, "outcomes_matched": False}) == "outside"
    assert category({**rec, "inside": False, "outcomes_matched": False, "physically_valid": False}) == \
        "outside_invalid"


def test_reproduction_report_finds_the_envelope_published_next_to_it(tmp_path):
    from reports.envelope import find_envelope

    out = tmp_path / "out"
    staging = out / ".reproduce_paper.versions" / "20261221-1-abc"
    staging.mkdir(parents=True)
    assert find_envelope(staging) is None and find_envelope(out / "reproduce_paper") is None
    (out / "envelope").mkdir()
    (out / "envelope" / "envelope.json").write_text("{}")
    assert find_envelope(staging) == out / "envelope" / "envelope.json"  # rendered while being staged
    assert find_envelope(out / "reproduce_paper") == out / "envelope" / "envelope.json"  # re-rendered later


def test_envelope_session_end_to_end(tmp_path, monkeypatch):
    """The session on a two-point grid: its bundle, a PDF rendered from it, and the report's statements."""
    import study.envelope.session as session
    from reports import render
    from reports.envelope import envelope_maps

    monkeypatch.setattr(session, "QUICK_GRID", EnvelopeGrid((7.5, 45.0), (12.0,), (1.0,), (30.0,)))
    assert session.main(["--quick", "--out", str(tmp_path), "--workers", "1", "--no-progress"]) == 0
    bundle = tmp_path / "envelope"
    env = json.loads((bundle / "envelope.json").read_text())
    assert env["quick"] is True and env["retuning_check"] is None
    assert [r["inside"] for r in env["records"]] == [False, True]
    assert {r["interpretation"] for r in env["named_readings"]} == set(INTERPRETATIONS)
    assert env["main_reading"] == MAIN and env["main_reading_inside"] is False
    assert (tmp_path / "envelope.pdf").read_bytes()[:5] == b"%PDF-"
    figs = envelope_maps(env)
    assert len(figs) == 1  # one RW torque: one map, by gear friction
    rep = render("envelope", bundle)
    from reportlab.platypus import KeepTogether, Paragraph

    def texts(items):
        for f in items:
            if isinstance(f, Paragraph):
                yield f.text
            elif isinstance(f, KeepTogether):
                yield from texts(f._content)

    text = " ".join(texts(rep._story))
    assert "<b>1</b> reproduce all nine outcomes" in text and "at least 45 N m" in text
    assert "is <b>outside</b> the envelope" in text and "720 W" in text


def test_a_point_evaluated_alone_is_its_grid_record(small_envelope):
    """The re-tuning check judges a point by itself (evaluate_point); with the stored weights that is the grid's
    record of the point, bit for bit."""
    from study.common.envelope import evaluate_point

    alone = evaluate_point(ActuatorPoint(45.0, 12.0, 1.0, 30.0))
    grid = next(r for r in small_envelope["records"] if r["peak_drive_torque_Nm"] == 45.0)
    assert json.dumps(clean_json(alone), sort_keys=True) == json.dumps(clean_json(grid), sort_keys=True)


def test_check_points_are_the_named_points_and_the_edges():
    from study.envelope.retune import check_points

    def rec(T, w0, inside, s=1.0, rw=30.0):
        return {"peak_drive_torque_Nm": T, "no_load_wheel_speed_rad_s": w0, "gear_friction_scale": s,
                "peak_rw_torque_Nm": rw, "inside": inside}

    records = [rec(T, w0, T >= 45.0 and w0 >= 12.0) for T in (15.0, 30.0, 45.0, 360.0) for w0 in (2.0, 8.0, 12.0, 48.0)]
    pts = check_points({"records": records}, "geared")
    got = [(why.split(" (")[0], p.peak_drive_torque_Nm, p.no_load_wheel_speed_rad_s) for why, p in pts]
    assert got == [("the geared reading's point", 15.0, 48.0), ("the motor_side reading's point", 360.0, 2.0),
                   ("last outside along peak_drive_torque_Nm", 30.0, 48.0),
                   ("first inside along peak_drive_torque_Nm", 45.0, 48.0),
                   ("last outside along no_load_wheel_speed_rad_s", 45.0, 8.0),
                   ("first inside along no_load_wheel_speed_rad_s", 45.0, 12.0)]
    # nothing inside: only the named points
    assert len(check_points({"records": [dict(r, inside=False) for r in records]}, "geared")) == 2


def test_bad_envelope_arguments_are_refused_before_computing():
    grid = EnvelopeGrid((45.0,), (12.0,), (1.0,), (30.0,))
    with pytest.raises(KeyError, match="unknown interpretation 'gared'"):
        compute_envelope(grid, base="gared")
    with pytest.raises(ValueError, match="main_reading 'motor_side' must be one of the named readings"):
        compute_envelope(grid, named=["geared"], main_reading="motor_side")
