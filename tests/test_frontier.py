"""The recoverability frontier against cases with analytic answers, its bounds, and the controllers below it."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg

from study.reproduce_paper.frontier import (
    CONTROLLER_ACTUATORS,
    RECORD_KEYS,
    constant_current_deg,
    grid_plant,
    linear_bound_deg,
    named_reading_points,
    reduced_linear_model,
    run_task,
)
from twr.interpretation import resolve
from twr.recoverability import FrontierOCP, OCPSettings, bisect_frontier, frontier_ocp, solve_frontier

GEARED = resolve("geared")


def _lossless(T: float) -> object:
    """Frictionless gears everywhere (drive and RW), drive of peak torque T."""
    return dataclasses.replace(grid_plant(GEARED, T, 0.0), b_rw=0.0)


@pytest.mark.parametrize("T", [7.5, 15.0])
def test_lossless_frictionless_frontier_is_the_static_torque_limit(T):
    """mu = 0, no gear friction: theta_dd has the sign of a g sin(theta) - T_M, so the exact answer is asin(T / (a g)).

    (Eq. 9 with mu = 0: theta_dd = m_T (a g sin(theta) - T) / d2, d2 = m_T I_O - a^2 cos^2 > 0, and |T_M| <= k i.)
    """
    p = _lossless(T)
    exact = math.degrees(math.asin(T / (p.a * p.g)))
    sol = solve_frontier(frontier_ocp("frictionless", "drive"), p)
    assert sol.success
    assert sol.max_tilt_deg <= exact + 1e-3  # no admissible input beats the exact limit
    assert sol.max_tilt_deg == pytest.approx(exact, abs=0.02)  # and the OCP finds it (from below)
    assert constant_current_deg(p, "frictionless", "drive") == pytest.approx(exact, abs=0.02)


def test_ocp_on_the_linear_model_attains_the_unstable_mode_bound():
    """The linearised frictionless body with gear friction: the OCP reaches the closed-form impulse bound."""
    p = grid_plant(GEARED, 15.0, 1.0)
    A, B = reduced_linear_model(p, "frictionless")
    bound = linear_bound_deg(p, "frictionless", "drive")
    ocp = FrontierOCP("frictionless", "drive", p.friction_speed, OCPSettings(), linear=(A, B), compile_native=False)
    sol = solve_frontier(ocp, p)
    assert sol.success
    assert sol.max_tilt_deg <= bound * (1 + 1e-4)
    assert sol.max_tilt_deg == pytest.approx(bound, rel=2e-3)


@pytest.mark.parametrize(
    "surface,actuators", [("frictionless", "drive"), ("frictionless", "drive+rw"), ("ice", "drive")]
)
def test_linear_bound_separates_recovery_from_falling_under_maximal_current(surface, actuators):
    """Independent of the eigenvector formula: the exact linear flow (matrix exponential) under constant maximal
    currents from 0.99 x the bound brings the tilt below zero; from 1.01 x the bound the tilt grows without end."""
    p = grid_plant(GEARED, 15.0, 1.0)
    A, B = reduced_linear_model(p, surface)
    n = 2 if actuators == "drive+rw" else 1
    u = np.array([p.i_max_drive, p.i_max_rw])[:n]
    bound = math.radians(linear_bound_deg(p, surface, actuators))
    M = np.zeros((5 + n, 5 + n))
    M[:5, :5], M[:5, 5:] = A, B[:, :n]
    t = np.linspace(0.0, 3.0, 601)

    def tilt(theta0: float) -> np.ndarray:
        x0 = np.concatenate([[theta0, 0, 0, 0, 0], u])
        return np.array([(scipy.linalg.expm(M * tk) @ x0)[0] for tk in t])

    assert tilt(0.99 * bound).min() < 0
    th = tilt(1.01 * bound)
    assert th.min() > 0 and th[-1] > 10 * bound


def test_time_weighted_capacity_is_the_linear_bound_without_body_rate_coupling():
    """With the friction on the absolute wheel speed (no body-rate term) and no RW, the left-eigenvector bound
    equals the closed form theta_max = k i I_W / ((b + lambda I_W) J lambda) of study.reproduce_paper.budget."""
    p = dataclasses.replace(grid_plant(GEARED, 15.0, 1.0), friction_speed="absolute", b_rw=0.0)
    J = (p.m_T * p.I_O - p.a**2) / p.m_T
    lam = math.sqrt(p.a * p.g / J)
    closed = p.k_drive * p.i_max_drive * p.I_W / ((p.b_drive + lam * p.I_W) * J * lam)
    assert linear_bound_deg(p, "frictionless", "drive") == pytest.approx(math.degrees(closed), rel=1e-9)


def test_bisection_agrees_with_the_maximised_tilt():
    p = grid_plant(GEARED, 30.0, 1.0)
    ocp = frontier_ocp("frictionless", "drive")
    best = solve_frontier(ocp, p).max_tilt_deg
    assert bisect_frontier(ocp, p, tol_deg=0.02) == pytest.approx(best, abs=0.03)


@pytest.mark.slow
def test_finer_intervals_and_a_longer_horizon_change_the_frontier_little():
    """At the hardest point found on the grid (ice, lossless 45 N m drive: stopping is traction-limited)."""
    p = grid_plant(GEARED, 45.0, 0.0)
    ref = solve_frontier(frontier_ocp("ice", "drive"), p).max_tilt_deg
    for st in (OCPSettings(interval_s=0.025), OCPSettings(horizon_s=4.0)):
        other = FrontierOCP("ice", "drive", p.friction_speed, st, compile_native=False)
        assert solve_frontier(other, p).max_tilt_deg == pytest.approx(ref, abs=0.02)


@pytest.fixture(scope="module")
def geared_records():
    recs = []
    for surface in ("frictionless", "ice"):
        recs += run_task(
            {
                "surface": surface,
                "scale": None,
                "torques": (),
                "main": "geared",
                "interpretation": "geared",
                "bisect": False,
                "controllers": tuple(CONTROLLER_ACTUATORS),
            }
        )
        recs += run_task(
            {
                "surface": surface,
                "scale": 0.0,
                "torques": (30.0,),
                "main": "geared",
                "interpretation": None,
                "bisect": False,
                "controllers": tuple(CONTROLLER_ACTUATORS),
            }
        )
    return recs


def test_no_controller_exceeds_the_any_input_frontier(geared_records):
    frontier = {
        (r["surface"], r["actuators"], r["peak_drive_torque_Nm"], r["gear_friction_scale"]): r["max_recovered_tilt_deg"]
        for r in geared_records
        if r["controller"] == "any_input"
    }
    checked = 0
    for r in geared_records:
        if r["controller"] in CONTROLLER_ACTUATORS and r["max_recovered_tilt_deg"] is not None:
            key = (r["surface"], r["actuators"], r["peak_drive_torque_Nm"], r["gear_friction_scale"])
            assert r["max_recovered_tilt_deg"] <= frontier[key] + 0.1, r  # 0.1 deg: the recovery bisection's tolerance
            checked += 1
    assert checked == 12


def test_records_have_the_documented_keys(geared_records):
    for r in geared_records:
        assert set(r) == set(RECORD_KEYS)
        assert r["actuators"] in ("drive", "drive+rw")
        assert r["drive_gear_friction_Nms"] == pytest.approx(2.8 * r["gear_friction_scale"])


def test_named_readings_on_the_map():
    pts = {d["interpretation"]: d for d in named_reading_points("motor_side")}
    assert (pts["geared"]["peak_drive_torque_Nm"], pts["geared"]["gear_friction_scale"]) == (15.0, 1.0)
    assert pts["geared"]["differs_from_grid_plant"] == [] and pts["geared"]["on_grid"]
    assert pts["geared_lossless"]["gear_friction_scale"] == 0.0
    assert pts["motor_side"]["peak_drive_torque_Nm"] == pytest.approx(360.0) and not pts["motor_side"]["on_grid"]
    assert {"k_rw", "friction_speed"} <= set(pts["literal"]["differs_from_grid_plant"])
    assert pts["geared_lossless"]["differs_from_grid_plant"] == ["b_rw"]


def test_grid_plant_rejects_bad_points():
    with pytest.raises(ValueError, match="peak_drive_torque_Nm"):
        grid_plant(GEARED, 0.0, 1.0)
    with pytest.raises(ValueError, match="gear_friction_scale"):
        grid_plant(GEARED, 15.0, -1.0)


def test_a_task_is_deterministic():
    task = {
        "surface": "frictionless",
        "scale": 0.3,
        "torques": (15.0, 45.0),
        "main": "geared",
        "interpretation": None,
        "bisect": False,
        "controllers": (),
    }
    assert run_task(task) == run_task(task)


def test_compute_frontier_quick_covers_the_coarse_grid():
    from study.reproduce_paper.frontier import QUICK_GEAR_FRICTION_SCALES, QUICK_PEAK_DRIVE_TORQUES_NM, compute_frontier

    recs = compute_frontier(
        quick=True, map_fn=map, main_interpretation="geared", named=["geared"], controllers=("low_friction",)
    )
    grid = {
        (r["surface"], r["actuators"], r["peak_drive_torque_Nm"], r["gear_friction_scale"])
        for r in recs
        if r["controller"] == "any_input" and r["interpretation"] is None
    }
    assert len(grid) == 2 * 2 * len(QUICK_PEAK_DRIVE_TORQUES_NM) * len(QUICK_GEAR_FRICTION_SCALES)
    assert {r["controller"] for r in recs if r["interpretation"] == "geared"} == {
        "any_input",
        "linear_bound",
        "constant_max_current",
        "low_friction",
    }
    assert not [
        r for r in recs if r["interpretation"] is None and r["controller"] == "low_friction"
    ]  # quick: named only
    # the any-input frontier grows with torque and falls with gear friction
    f = {
        (r["surface"], r["actuators"], r["peak_drive_torque_Nm"], r["gear_friction_scale"]): r["max_recovered_tilt_deg"]
        for r in recs
        if r["controller"] == "any_input" and r["interpretation"] is None
    }
    for (s, a, T, k), v in f.items():
        assert v <= f[s, a, T, 0.0] + 1e-3
        bigger = [t for t in QUICK_PEAK_DRIVE_TORQUES_NM if t > T]
        if bigger:
            assert v <= f[s, a, bigger[0], k] + 1e-3


def test_bad_arguments_are_refused_before_computing():
    from study.reproduce_paper.frontier import compute_frontier

    with pytest.raises(KeyError, match="unknown controller"):
        compute_frontier(quick=True, map_fn=map, controllers=("pid",))
    with pytest.raises(KeyError, match="unknown interpretation"):
        compute_frontier(quick=True, map_fn=map, main_interpretation="optimistic")


@pytest.mark.parametrize("surface,actuators", [("ice", "drive"), ("frictionless", "drive+rw")])
def test_the_ocp_intervals_follow_the_simulator(surface, actuators):
    """Replaying the optimiser's currents interval by interval in the project's simulator (1 kHz RK4, currents held)
    from each of its own nodes lands on its next node: the NLP integrates twr.dynamics, not a model of its own.

    What remains is the NLP's own RK4 error (12.5 ms steps, largest in the first interval's spin-up from rest):
    below 1e-5 rad in tilt and 1e-4 relative + 2e-4 absolute in the rates; a wrong model misses by far more.
    """
    from plant_reference import open_loop

    from twr.simulate import SimConfig
    from twr.surfaces import get_surface

    p = grid_plant(GEARED, 30.0, 0.3)
    ocp = frontier_ocp(surface, actuators)
    sol = solve_frontier(ocp, p)
    cfg = SimConfig(duration_s=ocp.settings.interval_s, control_rate_hz=1000.0)
    for k in (0, 1, 3, 6, 10):
        z = np.zeros(7)
        z[[1, 3, 4, 5, 6]] = sol.X[k]
        u = np.zeros(2)
        u[: ocp.nu] = sol.U[k]
        z_end = open_loop(p, get_surface(surface), z, u, cfg)[-1][[1, 3, 4, 5, 6]]
        err = np.abs(z_end - sol.X[k + 1])
        assert err[0] < 1e-5, (k, err)
        assert np.all(err[1:] < 1e-4 * np.maximum(np.abs(sol.X[k + 1][1:]), 1.0) + 2e-4), (k, err)
