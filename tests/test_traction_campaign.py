"""The traction campaign (issue 17): the robot's sensor set, seeded paired draws, the completion rule, the summary."""

from __future__ import annotations

import math

import numpy as np
import pytest

from study.traction_study.campaign import AWARE, FIXED, CampaignSettings, draw_scenario, draw_seed, draws, specs
from study.traction_study.campaign_summary import SUMMARY_KEYS, findings, summary_records
from study.traction_study.completion import RULE, end_errors, judge
from study.traction_study.controllers import IDEAL, ROBOT, make_controller
from study.traction_study.runs import CourseRun, gains, plant, run_course
from study.traction_study.scenarios import KINDS, Scenario
from twr.reference import VelocityProfile
from twr.state import N_STATES, PHI, PHI_DOT, THETA, X_DOT, X

SC = Scenario("short_patch", "course_ice_patch", VelocityProfile.ramp(0.3, 0.2, 1.0), 2.0, x0_m=0.5)


# -- the robot's sensor set ------------------------------------------------------------------------------------

def _measurements(n: int = 12) -> list[np.ndarray]:
    """A smooth, plausible sampled state (rolling forward with a little slip), as the loop would give it."""
    out = []
    for k in range(n):
        t = 0.02 * k
        z = np.zeros(N_STATES)
        z[X_DOT] = 0.3 * t
        z[X] = 0.5 + 0.15 * t * t
        z[PHI_DOT] = (z[X_DOT] + 0.01 * math.sin(7 * t)) / plant().r
        z[PHI] = z[X] / plant().r
        z[THETA] = 0.02 * math.sin(3 * t)
        out.append(z)
    return out


def _currents(name: str, feedback: str, poison: bool) -> np.ndarray:
    """The controller's currents on :func:`_measurements`; ``poison``: x is NaN and x_dot offset by 5 m/s."""
    ctrl = make_controller(name, plant(), SC, 3, gains(), feedback=feedback)
    ctrl.reset()
    us = []
    for k, z in enumerate(_measurements()):
        y = z.copy()
        if poison:
            y[X], y[X_DOT] = np.nan, y[X_DOT] + 5.0
        us.append(np.asarray(ctrl(0.02 * k, y), float))
    return np.array(us)


@pytest.mark.parametrize("name", ["baseline", "robust", "traction_aware", "nmpc_rti[estimated model]"])
def test_the_robot_sensor_set_feeds_back_no_exact_x_or_x_dot(name):
    """The control law never sees the measurement's x or x_dot: NaN in x and a 5 m/s offset on x_dot change nothing.

    Only the accelerometer reads the ground speed, as increments (a constant offset cancels; to rounding, since
    ``(v + c) - (v' + c)`` is not ``v - v'`` bit for bit).  The ideal twin reads them, so its currents move: the
    check can fail.
    """
    clean, poisoned = _currents(name, ROBOT, False), _currents(name, ROBOT, True)
    assert np.all(np.isfinite(poisoned))
    np.testing.assert_allclose(poisoned, clean, rtol=0, atol=1e-8)
    ideal = _currents(name, IDEAL, False)
    shifted = make_controller(name, plant(), SC, 3, gains(), feedback=IDEAL)
    shifted.reset()
    moved = []
    for k, z in enumerate(_measurements()):
        y = z.copy()
        y[X], y[X_DOT] = y[X] + 1.0, y[X_DOT] + 0.5
        moved.append(np.asarray(shifted(0.02 * k, y), float))
    assert np.max(np.abs(np.array(moved) - ideal)) > 1e-2


def test_the_fixed_law_gets_the_observer_estimate():
    """What the fixed gain multiplies: the observer's x and x_dot, not the measured ones."""
    ctrl = make_controller("reaction_wheel", plant(), SC, 3, gains(), feedback=ROBOT)
    seen = []
    inner = ctrl.inner

    class Spy:
        def __call__(self, t, z):
            seen.append(np.array(z))
            return inner(t, z)

        def info(self):
            return inner.info()

        def reset(self):
            inner.reset()

    ctrl.inner = Spy()
    ctrl.reset()
    for k, z in enumerate(_measurements()):
        ctrl(0.02 * k, z)
        est = ctrl.observer.estimate
        assert seen[-1][X] == est.x and seen[-1][X_DOT] == est.x_dot
        np.testing.assert_array_equal(np.delete(seen[-1], [X, X_DOT]), np.delete(z, [X, X_DOT]))
    assert any(abs(s[X_DOT] - z[X_DOT]) > 0 for s, z in zip(seen, _measurements(), strict=True))


# -- seeded and paired draws -----------------------------------------------------------------------------------

def test_draws_are_seeded_balanced_and_independent_of_the_campaign_size():
    a, b = CampaignSettings(per_kind=2, entropy=5), CampaignSettings(per_kind=4, entropy=5)
    small, big = draws(a), draws(b)
    assert [s.kind for s, _ in small] == list(KINDS) * 2
    assert [(s.record(), seed) for s, seed in small] == [(s.record(), seed) for s, seed in big[:len(small)]]
    assert draw_scenario(5, 3).record() == draw_scenario(5, 3).record()
    assert draw_scenario(6, 3).record() != draw_scenario(5, 3).record()  # the entropy is the seed
    assert len({seed for _, seed in big}) == len(big) and draw_seed(5, 0) == small[0][1]
    for s, _ in big:
        assert s.course is not None and s.ground().friction is s.course
        if s.kind in ("hold", "push"):
            lo = s.course.starts[0]
            assert lo < s.x0_m < s.course.starts[-1]  # it starts on the low traction


def test_every_controller_and_feedback_meets_the_same_draw():
    st = CampaignSettings(per_kind=1, entropy=9)
    runs = specs(st)
    assert len(runs) == st.n_draws * len(st.controllers) * len(st.feedbacks)
    by: dict[str, set] = {}
    for r in runs:
        by.setdefault(r.scenario.name, set()).add((r.seed, repr(r.scenario.record())))
        assert not r.series
    assert all(len(v) == 1 for v in by.values())  # one scenario and one seed per draw, whoever runs it
    assert {(r.controller, r.feedback) for r in runs if r.scenario.name == runs[0].scenario.name} == {
        (c, f) for c in st.controllers for f in st.feedbacks}
    assert set(AWARE) <= set(st.controllers) and set(FIXED) <= set(st.controllers)


def test_bad_campaign_settings_are_named():
    with pytest.raises(ValueError, match="per_kind"):
        CampaignSettings(per_kind=-1)
    with pytest.raises(ValueError, match="unknown campaign controllers"):
        CampaignSettings(controllers=("pid",))
    with pytest.raises(ValueError, match="unknown feedback"):
        CampaignSettings(feedbacks=("oracle",))


def test_a_campaign_run_is_a_function_of_its_spec():
    sc, seed = draw_scenario(11, 3), draw_seed(11, 3)  # a push draw
    assert sc.kind == "push"
    short = Scenario(sc.name, sc.surface, sc.profile, 2.5, pushes=((1.0, sc.pushes[0][1]),), x0_m=sc.x0_m,
                     course=sc.course)
    spec = CourseRun(short, "low_friction", ROBOT, seed, series=False)
    a, b = run_course(spec), run_course(spec)
    assert a.record == b.record and a.series is None
    assert a.record["kind"] == "push" and a.record["feedback"] == ROBOT and a.record["seed"] == seed
    assert {"physically_valid", "drift_m", "final_speed_error_mps", "rw_momentum_max_Nms",
            "not_completed_because"} <= set(a.record)


# -- the completion rule -----------------------------------------------------------------------------------------

def test_a_drifting_hold_is_not_completed():
    """Standing up while creeping away is not a hold: ice_push's old record (0.2 m/s against 0) fails."""
    t = np.arange(0, 6.0, 0.02)
    zero = np.zeros_like(t)
    for v in (0.2, 0.12):  # creeping at 0.2 m/s; and slower, but long enough to leave the tolerance
        x = v * t
        pos, speed = end_errors(t, x, np.full_like(t, v), zero, zero, RULE.final_window_s)
        assert speed == pytest.approx(v) and pos == pytest.approx(v * t[-1])
        assert judge(False, True, pos, speed, 0.0) in ("position", "speed")
    # it came to rest, but 0.4 m away: the position test
    assert judge(False, True, 0.4, 0.0, 0.0) == "position"
    # back home but still moving at 0.15 m/s
    assert judge(False, True, 0.05, 0.15, 0.0) == "speed"
    # a real hold passes; a fall or an invalid run never does, however close
    assert judge(False, True, 0.05, 0.02, 0.0) is None
    assert judge(True, True, 0.0, 0.0, 0.0) == "fell"
    assert judge(False, False, 0.0, 0.0, 0.0) == "invalid"


def test_the_drive_tolerance_grows_with_the_distance():
    assert RULE.position_tol(0.0) == pytest.approx(0.25)
    assert RULE.position_tol(4.0) == pytest.approx(0.65)
    assert judge(False, True, -0.6, 0.05, 4.0) is None and judge(False, True, -0.7, 0.05, 4.0) == "position"
    with pytest.raises(ValueError, match="final_window_s"):
        type(RULE)(final_window_s=0.0)


# -- the summary and the findings --------------------------------------------------------------------------------

def _rec(controller: str, draw: int, completed: bool, kind: str = "hold", feedback: str = ROBOT,
         fell: bool = False, reason: str | None = None) -> dict:
    return {"controller": controller, "scenario": f"{kind}_{draw:03d}", "kind": kind, "feedback": feedback,
            "completed": completed, "fell": fell, "physically_valid": True, "validity_violations": [],
            "not_completed_because": None if completed else (reason or ("fell" if fell else "speed")),
            "velocity_rms_error_mps": 0.01 * (draw + 1), "drift_m": 0.1, "final_speed_error_mps": 0.2,
            "peak_drive_current_A": 2.0, "peak_rw_current_A": 1.0, "rw_momentum_max_Nms": 0.5, "t_fall_s": 1.0}


def test_summary_has_its_keys_and_wilson_intervals():
    recs = [_rec("traction_aware", d, d < 3) for d in range(5)] + [_rec("baseline", d, False) for d in range(5)]
    summary = summary_records(recs)
    assert len(summary) == 2
    for s in summary:
        assert set(SUMMARY_KEYS) <= set(s)
        assert s["ci_low"] <= s["completed"] / s["runs"] <= s["ci_high"]
    zero = next(s for s in summary if s["controller"] == "baseline")
    z2 = 1.959963984540054**2
    assert zero["ci_low"] == pytest.approx(0.0, abs=1e-12)
    assert zero["ci_high"] == pytest.approx(z2 / (5 + z2), rel=1e-9)  # Wilson's upper bound at 0 of n
    assert zero["not_completed_because"]["speed"] == 5
    assert zero["speed_rms_error_mps"] == pytest.approx(0.03)  # median of 0.01..0.05


def test_findings_say_where_awareness_wins_and_loses():
    n = 8
    wins = [_rec("traction_aware", d, True) for d in range(n)] + [_rec(c, d, False) for c in FIXED
                                                                   for d in range(n)]
    f = [x for x in findings(wins, summary_records(wins)) if x["metric"] == "completed"]
    assert len(f) == 1 and f[0]["verdict"] == "wins" and f[0]["draws_better"] == n
    assert f[0]["sign_test_p"] == pytest.approx(2 * 0.5**n)
    loses = [_rec("traction_aware", d, False, reason="position") for d in range(n)] + \
        [_rec(c, d, c == "robust") for c in FIXED for d in range(n)]
    g = [x for x in findings(loses, summary_records(loses)) if x["metric"] == "completed"]
    assert g[0]["verdict"] == "loses" and g[0]["best_fixed"] == "robust"
    assert "8 position" in g[0]["why"] and "loses" in g[0]["text"]
    tie = [_rec("traction_aware", d, d % 2 == 0) for d in range(4)] + [_rec(c, d, d % 2 == 0) for c in FIXED
                                                                       for d in range(4)]
    h = [x for x in findings(tie, summary_records(tie)) if x["metric"] == "completed"]
    assert h[0]["verdict"] == "no difference shown" and h[0]["sign_test_p"] is None
    # all fail: the best fixed one is the one that does not fall, and the reason names what both failed on
    none = [_rec("traction_aware", d, False, reason="position") for d in range(4)] + \
        [_rec(c, d, False, fell=c != "robust") for c in FIXED for d in range(4)]
    k = [x for x in findings(none, summary_records(none)) if x["metric"] == "completed"]
    assert k[0]["best_fixed"] == "robust" and k[0]["verdict"] == "no difference shown"
    assert "both fail 4" in k[0]["why"] and "4 position" in k[0]["why"]
