"""The LQR weight search (twr.tuning): the validity penalty, the edge report, and the stored designs' validity.

The penalty and edge tests use synthetic runs and results built here, so their outcomes are known by
construction; the last test re-simulates every stored design on its tuning surfaces and checks the
validity its tuning record claims.
"""

from __future__ import annotations

import json
from importlib import resources

import numpy as np
import pytest

from twr.interpretation import INTERPRETATIONS, resolve
from twr.lqr import PAPER_CONTROLLERS, LQRWeights, design, tuned_weights
from twr.simulate import SimConfig, SimResult, simulate
from twr.simulate.result import Loads
from twr.state import N_STATES, PHI_DOT, THETA, initial_state
from twr.surfaces import get_surface
from twr.tuning import (
    LOG10_BOUNDS,
    TuningProblem,
    edge_weights,
    evaluate,
    run_cost,
    run_performance,
    violation_excess,
)
from twr.validity import ValidityLimits, limits_for

WEIGHT_N = 500.0  # a synthetic robot's weight m_T g (N)
LIMITS = ValidityLimits(mu_max_floor=1.0, no_load_wheel_speed_rad_s=2.0)
CFG = SimConfig(duration_s=2.0)


def _run(theta_deg: np.ndarray, *, N: float | np.ndarray = WEIGHT_N, mu: float = 0.1, wheel: float = 1.0,
         fell: bool = False, surface: str = "no_slip") -> SimResult:
    """A synthetic run of CFG's length: the given tilt, normal force, traction and relative wheel speed."""
    n = theta_deg.size
    t = np.arange(n) * CFG.dt
    z = np.zeros((n, N_STATES))
    z[:, THETA] = np.deg2rad(theta_deg)
    z[:, PHI_DOT] = wheel
    loads = Loads.given(T_M=np.zeros(n), T_R=np.zeros(n), v_r=np.zeros(n), mu=np.full(n, mu),
                        normal_force=np.broadcast_to(np.asarray(N, float), (n,)).copy())
    return SimResult(t=t, z=z, u=np.zeros((n, 2)), fell=fell, t_fall=float(t[-1]) if fell else None,
                     controller="synthetic", surface=surface, config=CFG, loads=loads,
                     surface_model=get_surface(surface).model, limits=LIMITS)


def _settles_at(t_s: float) -> np.ndarray:
    """10 deg until ``t_s``, then 0 to the end of CFG's run."""
    n = CFG.n_steps + 1
    theta = np.zeros(n)
    theta[: int(round(t_s / CFG.dt))] = 10.0
    return theta


def _falls_at_once() -> np.ndarray:
    """10 deg, then past the 45 deg fall angle at the second sample."""
    return np.array([10.0, 46.0])


PROBLEM = TuningProblem("baseline", ("no_slip",), limits=LIMITS, sim=CFG)
PROBLEM3 = TuningProblem("low_friction", ("frictionless", "ice", "no_slip"), limits=LIMITS, sim=CFG)


def test_performance_orders_recovery_unsettled_and_fall_below_the_bound():
    fast, slow = run_performance(_run(_settles_at(0.1)), PROBLEM), run_performance(_run(_settles_at(1.9)), PROBLEM)
    unsettled = np.full(CFG.n_steps + 1, 10.0)
    upright = run_performance(_run(unsettled), PROBLEM)
    upright_far = run_performance(_run(np.full(CFG.n_steps + 1, 44.0)), PROBLEM)
    fall = run_performance(_run(_falls_at_once(), fell=True), PROBLEM)
    assert fast[1] == pytest.approx(0.1, abs=CFG.dt) and slow[1] == pytest.approx(1.9, abs=CFG.dt)
    assert upright[1] is None and fall[1] is None
    T = CFG.duration_s
    tier = T + PROBLEM.tie_bound
    assert fast[0] < slow[0] < tier <= upright[0] < upright_far[0] < 2 * tier <= fall[0] < PROBLEM.run_bound


def test_penalty_makes_an_invalid_design_lose_against_a_valid_one():
    """The slowest valid design (falling at once on every surface) against the fastest invalid one (settling at
    once, its only fault a normal force just below zero at one sample): the valid one wins, although the invalid
    one is better by every other measure."""
    worst_valid = [run_cost(_run(_falls_at_once(), fell=True, surface=s), PROBLEM3, WEIGHT_N)
                   for s in PROBLEM3.surfaces]
    N = np.full(CFG.n_steps + 1, WEIGHT_N)
    N[5] = -1e-3
    best_invalid = [run_cost(_run(_settles_at(0.0), surface=s), PROBLEM3, WEIGHT_N) for s in PROBLEM3.surfaces[:2]]
    best_invalid.append(run_cost(_run(_settles_at(0.0), N=N), PROBLEM3, WEIGHT_N))
    assert all(r.validity.physically_valid for r in worst_valid)
    assert [r.validity.physically_valid for r in best_invalid] == [True, True, False]
    assert [v.name for v in best_invalid[2].validity.validity_violations] == ["lift_off"]
    assert sum(r.performance for r in best_invalid) < sum(r.performance for r in worst_valid)
    assert sum(r.cost for r in worst_valid) < PROBLEM3.invalid_penalty <= sum(r.cost for r in best_invalid)


@pytest.mark.parametrize("fault", [
    dict(N=-50.0),  # lift-off
    dict(mu=1.5),  # more friction than the no-slip floor's mu_max = 1
    dict(wheel=2.5),  # faster than the 2 rad/s no-load speed
])
def test_each_kind_of_violation_is_penalised_and_a_larger_excess_costs_more(fault):
    (name, value), = fault.items()
    worse = {name: 2 * value}
    valid = run_cost(_run(_settles_at(1.9)), PROBLEM, WEIGHT_N)
    small = run_cost(_run(_settles_at(0.1), **fault), PROBLEM, WEIGHT_N)
    large = run_cost(_run(_settles_at(0.1), **worse), PROBLEM, WEIGHT_N)
    assert valid.validity.physically_valid and valid.excess == 0.0 and valid.margin_excess == 0.0
    assert not small.validity.physically_valid and 0 < small.excess < large.excess
    assert valid.cost < PROBLEM.invalid_penalty < small.cost < large.cost


def test_the_margin_is_a_soft_preference_among_valid_designs():
    """A run at 99 % of the no-load speed is valid but within the 5 % margin: it pays less than any invalid run,
    more than the same run clear of the limits; the excesses are the documented ratios."""
    clear = run_cost(_run(_settles_at(0.5), wheel=1.5), PROBLEM, WEIGHT_N)
    near = run_cost(_run(_settles_at(0.5), wheel=1.98), PROBLEM, WEIGHT_N)
    assert clear.validity.physically_valid and not clear.within_margin and clear.cost == clear.performance
    assert near.validity.physically_valid and near.within_margin and near.excess == 0.0
    assert near.margin_excess == pytest.approx(1.98 / (0.95 * 2.0) - 1.0, rel=1e-12)
    assert clear.cost < near.cost < PROBLEM.invalid_penalty
    N = np.full(CFG.n_steps + 1, WEIGHT_N)
    N[7] = -50.0  # lift-off at one sample; the friction is checked where N > 0
    v = _run(_settles_at(0.5), N=N, mu=1.5, wheel=3.0).validity
    assert violation_excess(v, LIMITS, WEIGHT_N, "no_slip") == pytest.approx(0.1 + 0.5 + 0.5, rel=1e-12)
    assert violation_excess(v, LIMITS, WEIGHT_N, "slip") == pytest.approx(0.1 + 0.5, rel=1e-12)  # no floor check
    with pytest.raises(ValueError, match="weight_N"):
        violation_excess(v, LIMITS, 0.0, "no_slip")


def test_a_design_beyond_the_pole_limit_loses_against_any_within_it_and_a_failed_one_loses_against_all():
    """The tiers above the invalid designs: beyond the pole limit (not simulated), then a failed LQR."""
    n = len(PROBLEM3.surfaces)
    worst_invalid = PROBLEM3.valid_bound + n * PROBLEM3.invalid_penalty * 2.0  # every run invalid, excess unbounded
    # beyond the pole limit: [bandwidth_cost, bandwidth_cost + L), below a failed design's cost
    assert worst_invalid <= PROBLEM3.bandwidth_cost and PROBLEM3.bandwidth_cost + PROBLEM3.invalid_penalty <= (
        PROBLEM3.failure_cost)
    assert PROBLEM3.pole_limit_rad_s == pytest.approx(2 * np.pi * 1000.0 / 20.0, rel=1e-12)  # CFG: 1 kHz
    p = resolve("geared")
    problem = TuningProblem("baseline", ("no_slip",), limits=limits_for("geared"), sim=CFG)
    slow = evaluate(p, problem, LQRWeights(q=(1e-3, 1e-3, 1.0, 1e-3), r=(1.0,)))
    fast = evaluate(p, problem, LQRWeights(q=(1e-3, 1e-3, 1e9, 1e5), r=(1.0,)))
    faster = evaluate(p, problem, LQRWeights(q=(1e-3, 1e-3, 1e10, 1e6), r=(1.0,)))
    assert slow.within_bandwidth and len(slow.runs) == 1 and slow.fastest_pole_rad_s < problem.pole_limit_rad_s
    assert not fast.within_bandwidth and fast.runs == () and not fast.physically_valid
    assert problem.pole_limit_rad_s < fast.fastest_pole_rad_s < faster.fastest_pole_rad_s
    assert slow.cost < problem.bandwidth_cost < fast.cost < faster.cost < problem.failure_cost
    failed = evaluate(p, PROBLEM3, LQRWeights(q=(1.0, 1.0, 1.0), r=(1.0,)))  # one weight short
    assert failed.error is not None and failed.cost == PROBLEM3.failure_cost and not failed.physically_valid


def test_edge_report_finds_the_weights_at_an_edge_and_whether_the_box_binds():
    """A synthetic tuned vector: q_int_x_dot near the upper edge, q_theta_dot near the lower one, the rest inside.
    The synthetic cost falls beyond the upper edge only."""
    problem = TuningProblem("baseline", ("no_slip",), log10_bounds=(-3.0, 4.0))
    x = np.array([3.95, 0.5, 3.8, -2.99])
    lowered = []

    def score(y: np.ndarray) -> float:
        lowered.append(y.copy())
        return 1.0 - 0.5 * float(y[0] > 4.0)

    edges = edge_weights(problem, x, 1.0, score)
    assert [(e.name, e.edge) for e in edges] == [("q_int_x_dot", "upper"), ("q_theta_dot", "lower")]
    assert edges[0].value == pytest.approx(10**3.95, rel=1e-12) and edges[0].log10 == 3.95
    assert [e.binding for e in edges] == [True, False]
    np.testing.assert_array_equal(lowered[0], [5.0, 0.5, 3.8, -2.99])  # one decade beyond, others kept
    np.testing.assert_array_equal(lowered[1], [3.95, 0.5, 3.8, -4.0])
    rec = edges[0].record()
    assert rec == {"name": "q_int_x_dot", "edge": "upper", "value": edges[0].value, "log10": 3.95,
                   "cost_beyond_edge": 0.5, "binding": True}
    assert edge_weights(problem, np.array([3.8, 0.0, 1.0, -2.8]), 1.0, score) == []  # 0.2 decades in: not an edge
    assert [e.record()["cost_beyond_edge"] for e in edge_weights(problem, x, 1.0)] == [None, None]  # not probed
    with pytest.raises(ValueError, match="4 weights"):
        edge_weights(problem, x[:3], 1.0)


def test_problem_refuses_bad_input_by_name():
    with pytest.raises(ValueError, match="log10_bounds"):
        TuningProblem("baseline", ("no_slip",), log10_bounds=(4.0, -3.0))
    with pytest.raises(ValueError, match="margin"):
        TuningProblem("baseline", ("no_slip",), margin=1.0)
    with pytest.raises(ValueError, match="surfaces"):
        TuningProblem("baseline", ())
    with pytest.raises(KeyError, match="unknown controller"):
        TuningProblem("nope", ("no_slip",))
    with pytest.raises(ValueError, match="tilt_deg"):
        TuningProblem("baseline", ("no_slip",), tilt_deg=0.0)
    p = TuningProblem.for_interpretation("reaction_wheel", "motor_side")
    assert p.limits == limits_for("motor_side") and p.surfaces == ("frictionless", "ice", "no_slip")
    assert p.weight_names == ("q_int_slip", "q_theta", "q_theta_dot", "q_phi_dot", "q_omega", "r_u_rw")
    assert p.log10_bounds == LOG10_BOUNDS
    x = np.array([-1.0, 2.0, 0.5, -3.0, 1.0, -0.5])
    np.testing.assert_allclose(p.decision(p.weights(x)), x, rtol=0, atol=1e-12)


def _stored() -> dict:
    return json.loads(resources.files("twr").joinpath("data/tuned_weights.json").read_text())


def _current(rec: dict) -> bool:
    """A record of the current search (the box, deferred updating, validity scored), not of the earlier one."""
    return rec.get("updating") == "deferred" and "valid_on" in rec


RECORDS = [(conf, ctrl) for conf, by in _stored()["tuning"].items()
           if conf in INTERPRETATIONS for ctrl in by if _current(by[ctrl])]
"""The stored designs of the current search: their records claim a validity, which is checked."""


def test_every_reading_and_paper_controller_has_stored_weights_and_a_tuning_record():
    """Every reading has a design per paper controller; a record of the current search states its box, validity and
    edges; a record of the earlier search (box [-3, 4], no validity scored: designs not re-tuned yet) states its box
    and claims no validity, so the report can say which search made each design."""
    stored = _stored()
    for conf in INTERPRETATIONS:
        for ctrl in PAPER_CONTROLLERS:
            assert ctrl in stored["weights"].get(conf, {}), (conf, ctrl)
            rec = stored["tuning"][conf][ctrl]
            if _current(rec):
                assert rec["log10_bounds"] == list(LOG10_BOUNDS), (conf, ctrl)
                assert isinstance(rec["edges"], list) and set(rec["valid_on"]) == set(rec["surfaces"]), (conf, ctrl)
            else:
                assert rec["log10_bounds"] == [-3.0, 4.0] and "valid_on" not in rec, (conf, ctrl)
    assert RECORDS, "no stored design of the current search"


@pytest.mark.parametrize(("conf", "ctrl"), RECORDS)
def test_each_stored_design_has_the_validity_its_tuning_record_claims(conf, ctrl):
    """Every stored design, re-simulated on each of its tuning surfaces with its reading's limits, is valid where
    its record says so; the record's extremes agree with the run's to 1e-6 (rounding of another machine's BLAS
    moves them far less), and a run recorded as valid clears each limit by more than that."""
    rec = _stored()["tuning"][conf][ctrl]
    p = resolve(conf)
    limits = limits_for(conf)
    assert rec["validity_limits"] == limits.record()
    lqr = design(ctrl, p, tuned_weights(conf, ctrl))
    assert float(np.max(np.abs(lqr.poles))) == pytest.approx(rec["fastest_pole_rad_s"], rel=1e-6)
    assert rec["within_bandwidth"] and rec["fastest_pole_rad_s"] < rec["pole_limit_rad_s"]
    cfg = SimConfig(duration_s=rec["duration_s"], control_rate_hz=rec["control_rate_hz"])
    ctrl_fb = lqr.feedback()
    assert [r["surface"] for r in rec["runs"]] == rec["surfaces"]
    for run in rec["runs"]:
        res = simulate(p, get_surface(run["surface"]), ctrl_fb, initial_state(rec["tilt_deg"]), cfg, limits=limits)
        v, want = res.validity, run["validity"]
        assert res.fell == run["fell"], run["surface"]
        for key in ("min_normal_force_N", "max_friction_utilisation", "max_relative_wheel_speed_rad_s"):
            assert getattr(v, key) == pytest.approx(want[key], rel=1e-6, abs=1e-9), (run["surface"], key)
        assert v.physically_valid == run["physically_valid"] == rec["valid_on"][run["surface"]]
        if run["physically_valid"]:
            assert v.min_normal_force_N > 1e-6 * p.m_T * p.g
            assert v.max_relative_wheel_speed_rad_s < (1 - 1e-6) * limits.no_load_wheel_speed_rad_s
            if get_surface(run["surface"]).model == "no_slip":
                assert v.max_friction_utilisation < (1 - 1e-6) * limits.mu_max_floor
    assert rec["physically_valid"] == all(rec["valid_on"].values())
