"""Which robustness draws some admissible input can recover (issue 17 item 1): the classification and its checks.

The verdicts come from the frontier OCP of :mod:`twr.recoverability` on each draw.  They are checked against what
the OCP cannot see: a closed-loop run of the campaign that recovers is a witness that the draw is recoverable, and
bisection on feasibility problems cross-checks the maximised tilt the unrecoverable verdicts rest on.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from study.robustness import recoverable as rc
from study.robustness.analysis import recoverable_summary, wilson
from study.robustness.campaign import with_recoverability
from study.robustness.runs import RunSpec, plant_for, push_for, run_batch
from study.robustness.spreads import DEFAULT_SPREADS, Draw, draw
from twr.recoverability import bisect_frontier, frontier_ocp, mirrored, solve_frontier

ENTROPY = 20101201  # the campaign's default root entropy
SETTINGS = rc.ocp_settings(4.0 + 0.02)  # the default spreads' latest push (4 s) and its 20 ms pulse
DURATION = 10.0


def _draws(n: int) -> list[Draw]:
    return [draw(DEFAULT_SPREADS, ENTROPY, i) for i in range(n)]


@pytest.fixture(scope="module")
def frictionless_classes() -> dict[int, rc.DrawClass]:
    """The exact verdicts of the first 12 campaign draws on frictionless ground (the surface where the start
    spread straddles the frontier, so both verdicts occur)."""
    return {d.index: rc.classify_exact(d, "frictionless", DURATION, SETTINGS) for d in _draws(12)}


def test_the_case_is_the_draw():
    d = draw(DEFAULT_SPREADS, ENTROPY, 3)
    v = d.values
    case, th0 = rc.draw_case(v, "ice", DURATION, SETTINGS)
    plant, law = plant_for(v)
    assert case.plant == plant and case.law == law and th0 == v["tilt0_deg"]
    assert case.start == (0.0, math.radians(v["tilt_rate0_deg_s"]), 0.0, 0.0)
    assert sum(case.push_N) * SETTINGS.substep_s == pytest.approx(v["push_impulse_Ns"], rel=1e-12)
    assert case.constraints == ("lift_off", "wheel_speed")
    assert case.limits.no_load_wheel_speed_rad_s == pytest.approx(48.0 / v["K_t"], rel=1e-12)  # 72 V / 1.5 V s/rad
    no_slip, _ = rc.draw_case(v, "no_slip", DURATION, SETTINGS)
    assert no_slip.law is None and no_slip.constraints == ("lift_off", "friction", "wheel_speed")
    # a push the run does not reach is not applied (as in the runs)
    short, _ = rc.draw_case(v, "ice", v["push_time_s"] - 0.1, SETTINGS)
    assert not any(short.push_N) and push_for(v, v["push_time_s"] - 0.1) == ()
    with pytest.raises(ValueError, match="horizon"):
        rc.draw_case(v, "ice", DURATION, rc.ocp_settings(0.5))


def test_the_sensor_does_not_enter():
    """Tilt bias, noise seed and IMU delay are what a controller sees, not what the robot can do."""
    d = draw(DEFAULT_SPREADS, ENTROPY, 5)
    other = dict(d.values, tilt_bias_deg=-d.values["tilt_bias_deg"], imu_delay_ms=19.0)
    for s in ("no_slip", "ice", "frictionless"):
        assert rc.draw_case(d.values, s, DURATION, SETTINGS) == rc.draw_case(other, s, DURATION, SETTINGS)


def test_both_verdicts_occur_and_rest_on_the_maximised_tilt(frictionless_classes):
    got = list(frictionless_classes.values())
    assert {c.recoverable for c in got} == {True, False}  # the spread straddles the frontier on frictionless ground
    for c in got:
        assert c.method == rc.EXACT and c.frontier_tilt_deg is not None, c
        if c.recoverable:
            assert c.tilt0_deg <= c.frontier_tilt_deg + rc.TIE_DEG
        else:
            assert c.tilt0_deg >= c.frontier_tilt_deg - rc.TIE_DEG


def test_a_run_that_recovers_is_a_witness_of_a_recoverable_draw(frictionless_classes):
    """Whenever a campaign controller keeps the robot up and brings it back to its balance (the campaign's own
    'recovered'), its currents are an admissible input that recovers the draw: the OCP must have found it
    recoverable.  The reaction-wheel LQR at 1 kHz with Section 5's sensor errors, on the same draws, 10 s."""
    specs = [RunSpec(run_id=i, controller="reaction_wheel", surface="frictionless", draw=d, duration_s=DURATION,
                     control_rate_hz=1000.0) for i, d in enumerate(_draws(12))]
    records = run_batch(specs)
    witnessed = [r["draw"] for r in records if r["recovered"]]
    assert witnessed  # the check is not empty
    for i in witnessed:
        assert frictionless_classes[i].recoverable is True, (i, frictionless_classes[i])
    # and none stays up on a draw no admissible input recovers (a 10 s run is far longer than a fall, ~1 s)
    for r in records:
        if frictionless_classes[r["draw"]].recoverable is False:
            assert r["fell"], r


@pytest.mark.parametrize("index", [2, 7])
def test_the_maximised_tilt_is_the_bisection_frontier(frictionless_classes, index):
    """The unrecoverable verdicts rest on the maximisation reaching the largest feasible tilt (a global optimum);
    bisection on feasibility problems at fixed tilt finds the same frontier (0.1 deg: the bisection's tolerance
    plus the feasibility solves' own)."""
    d = _draws(index + 1)[index]
    case, th0 = rc.draw_case(d.values, "frictionless", DURATION, SETTINGS)
    if th0 < 0:
        case = mirrored(case)
    # the classifier's own problem (no wheel-speed rows: see study.robustness.recoverable._problems), compiled once
    ocp = frontier_ocp("frictionless", rc.ACTUATORS, "relative", SETTINGS, pushes=True, speed_rows=False)
    relaxed = type(case)(case.plant, law=case.law, limits=case.limits, start=case.start, push_N=case.push_N)
    star = solve_frontier(ocp, relaxed, guess_deg=th0).max_tilt_deg
    assert frictionless_classes[index].frontier_tilt_deg == pytest.approx(star, abs=1e-6)
    # a bracket off-centre about the maximised tilt (no midpoint is the maximised value itself); both ends checked
    assert bisect_frontier(ocp, relaxed, tol_deg=0.05, lo_deg=max(0.0, star - 0.4), hi_deg=star + 0.5) == (
        pytest.approx(star, abs=0.1))


def test_the_leave_one_out_residuals_are_those_of_refits():
    rng = np.random.default_rng(3)
    x = rng.uniform(5, 15, 30)
    y = 0.3 + 1.02 * x + rng.normal(0, 0.05, 30)
    fit = rc.fit_surrogate("ice", x, y)
    loo = []
    for i in range(30):
        keep = np.arange(30) != i
        b = np.polyfit(x[keep], y[keep], 1)
        loo.append(y[i] - np.polyval(b, x[i]))
    assert fit.band_deg == pytest.approx(rc.BAND_FACTOR * np.max(np.abs(loo)), rel=1e-9)
    assert (fit.intercept, fit.slope) == pytest.approx(tuple(np.polyfit(x, y, 1)[::-1]), rel=1e-9)
    assert rc.fit_surrogate("ice", x[:5], y[:5]) is None  # too few exact draws: nothing is screened


def test_screened_draws_get_the_verdict_of_the_ocp(frictionless_classes, monkeypatch):
    """With the first 9 draws exact, the surrogate screens some of the other three; every screened verdict is the
    one the OCP gives that draw (computed in the fixture), and the others are the OCP's own."""
    monkeypatch.setattr(rc, "MIN_FIT", 5)
    records, surrogates = rc.classify_draws(_draws(12), ["frictionless"], DURATION, 9, 4.0)
    assert len(records) == 12 and [r["draw"] for r in records] == list(range(12))
    assert len(surrogates) == 1 and surrogates[0]["fitted_on"] == 9
    methods = {r["recoverability_method"] for r in records[9:]}
    assert rc.SURROGATE in methods and methods <= {rc.EXACT, rc.SURROGATE}  # the screen is exercised
    for r in records:
        assert r["recoverable"] == frictionless_classes[r["draw"]].recoverable, r
        if r["draw"] < 9:
            assert r["recoverability_method"] == rc.EXACT


def _frame(fell, verdict, method):
    return pd.DataFrame({"fell": fell, "recoverable": pd.array(verdict, dtype="boolean"),
                         "recoverability_method": method})


def test_the_recoverable_summary_counts_only_recoverable_draws():
    g = _frame([False, True, False, True, False, False],
               [True, True, True, False, None, False],
               ["ocp", "ocp", "linear_surrogate", "ocp", "ocp_failed", "ocp"])
    s = recoverable_summary(g)
    assert (s["recoverable_runs"], s["recoverable_falls"]) == (3, 1)
    assert s["recoverable_success_rate"] == pytest.approx(2 / 3)
    assert (s["recoverable_ci_low"], s["recoverable_ci_high"]) == wilson(2, 3)
    assert s["recoverability_method"] == "linear_surrogate (1), ocp (4), ocp_failed (1)"
    assert (s["unrecoverable_runs"], s["unrecoverable_successes"], s["unclassified_runs"]) == (2, 1, 1)
    empty = recoverable_summary(_frame([True], [False], ["ocp"]))
    assert empty["recoverable_runs"] == 0 and math.isnan(empty["recoverable_success_rate"])


def test_every_run_gets_its_draws_verdict_on_its_surface():
    runs = pd.DataFrame({"run_id": [0, 1, 2, 3], "draw": [0, 1, 0, 1], "surface": ["ice", "ice", "no_slip", "no_slip"],
                         "controller": ["a", "a", "b", "b"], "fell": [False, True, False, False]})
    classes = pd.DataFrame({"draw": [0, 1, 0, 1], "surface": ["ice", "ice", "no_slip", "no_slip"],
                            "recoverable": pd.array([True, False, True, None], dtype="boolean"),
                            "recoverability_method": ["ocp", "ocp", "linear_surrogate", "ocp_failed"]})
    out = with_recoverability(runs, classes)
    assert list(out["run_id"]) == [0, 1, 2, 3]
    assert list(out["recoverability_method"]) == ["ocp", "ocp", "linear_surrogate", "ocp_failed"]
    assert out["recoverable"].tolist() == [True, False, True, pd.NA]
    with pytest.raises(pd.errors.MergeError):  # one verdict per draw and surface
        with_recoverability(runs, pd.concat([classes, classes]))
