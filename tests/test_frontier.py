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
from twr.recoverability import (
    CONSTRAINTS,
    Case,
    FrontierOCP,
    OCPSettings,
    applicable_constraints,
    bisect_frontier,
    frontier_ocp,
    linear_frontier_deg,
    mirrored,
    push_forces,
    solve_frontier,
)
from twr.validity import ValidityLimits, limits_for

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
    # the any-input frontier of the paper's model grows with torque and falls with gear friction
    f = {
        (r["surface"], r["actuators"], r["peak_drive_torque_Nm"], r["gear_friction_scale"]): r["max_recovered_tilt_deg"]
        for r in recs
        if r["controller"] == "any_input" and r["interpretation"] is None and not r["constraints"]
    }
    for (s, a, T, k), v in f.items():
        assert v <= f[s, a, T, 0.0] + 1e-3
        bigger = [t for t in QUICK_PEAK_DRIVE_TORQUES_NM if t > T]
        if bigger:
            assert v <= f[s, a, bigger[0], k] + 1e-3
    # with physics: at Table 1's friction on the grid and at the named reading, never above the paper's model
    con = [r for r in recs if r["constraints"]]
    assert {(r["surface"], r["peak_drive_torque_Nm"]) for r in con if r["interpretation"] is None} == {
        (s, T) for s in ("ice", "frictionless") for T in QUICK_PEAK_DRIVE_TORQUES_NM}
    assert {r["surface"] for r in con if r["interpretation"] == "geared"} == {"no_slip", "ice", "frictionless"}
    assert {r["surface"] for r in con if r["interpretation"] == "geared" and r["actuators"] == "drive"} == {
        "no_slip", "ice", "frictionless"}
    free = {(r["surface"], r["actuators"], r["interpretation"], r["peak_drive_torque_Nm"], r["gear_friction_scale"]):
            r["max_recovered_tilt_deg"] for r in recs if r["controller"] == "any_input" and not r["constraints"]
            and r["method"] == "ocp_max_tilt"}
    for r in con:
        assert r["gear_friction_scale"] in (1.0,) or r["interpretation"] is not None
        key = (r["surface"], r["actuators"], r["interpretation"], r["peak_drive_torque_Nm"], r["gear_friction_scale"])
        assert r["max_recovered_tilt_deg"] <= free[key] + 1e-3, r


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


# ---------------------------------------------------------------------------- the physical constraints (issue 20)
MOTOR_SIDE = resolve("motor_side")


def test_case_refuses_bad_constraints_and_limits():
    with pytest.raises(ValueError, match="unknown constraint"):
        Case(GEARED, constraints=("contact",))
    with pytest.raises(ValueError, match="twice"):
        Case(GEARED, constraints=("lift_off", "lift_off"))
    with pytest.raises(ValueError, match="no_load_wheel_speed"):
        Case(GEARED, constraints=("wheel_speed",))
    with pytest.raises(ValueError, match="start"):
        Case(GEARED, start=(0.0, 1.0))
    assert Case(GEARED, constraints=("wheel_speed", "lift_off"), limits=limits_for("geared")).constraints == (
        "lift_off", "wheel_speed")  # kept in the order of CONSTRAINTS
    with pytest.raises(ValueError, match="friction"):  # a slip surface's law bounds |F|/N itself
        frontier_ocp("frictionless", "drive", physical=True).case(Case(GEARED, constraints=("friction",)))
    with pytest.raises(ValueError, match="physical=True"):
        frontier_ocp("frictionless", "drive").case(Case(GEARED, constraints=("lift_off",)))
    assert applicable_constraints("no_slip") == CONSTRAINTS
    with pytest.raises(ValueError, match="rig"):
        applicable_constraints("rig")


def test_the_mirror_image_is_a_solution_of_the_same_model():
    """The symmetry mirrored() relies on: f(-z, -u, -F; -beta) = -f(z, u, F; beta) for the plant of the NLP."""
    from twr.dynamics import closed_form_rhs
    from twr.motor import motor_torques
    from twr.surfaces import get_surface

    rng = np.random.default_rng(7)
    p = dataclasses.replace(GEARED, com_offset=math.radians(2.5))
    q = mirrored(Case(p)).plant
    assert q.com_offset == -p.com_offset
    for surface in ("no_slip", "ice", "frictionless"):
        surf = get_surface(surface)
        for _ in range(5):
            z, u, f = rng.normal(size=7) * 0.5, rng.normal(size=2) * 3, float(rng.normal() * 50)
            T = motor_torques(p, z, u[0], u[1])
            Tm = motor_torques(q, -z, -u[0], -u[1])
            a = np.asarray(closed_form_rhs(p, surf, z, *T, f), float).ravel()
            b = np.asarray(closed_form_rhs(q, surf, -z, *Tm, -f), float).ravel()
            np.testing.assert_allclose(b, -a, rtol=1e-12, atol=1e-12)


def _linear_mode_path(p, surface, actuators, theta0, start, push, settings, t_end=3.0):
    """The unstable mode ``l . r`` of the linear flow at the balance under constant maximal currents against it and
    the push (held per substep), by RK4 with 50 steps per substep: independent of the closed form."""
    from twr.recoverability import balance_jacobians, model_vector

    A, B, e = (np.asarray(m, float) for m in balance_jacobians(surface, p.friction_speed)(model_vector(p, surface)))
    ev, left = np.linalg.eig(A.T)
    k = int(np.argmax(ev.real))
    ell = np.real(left[:, k]) * np.sign(np.real(left[0, k]))
    n = 2 if actuators == "drive+rw" else 1
    u = -np.sign(ell @ B[:, :n]) * np.array([p.i_max_drive, p.i_max_rw])[:n]  # every current against the mode
    h = settings.substep_s
    dt = h / 50
    x = np.array([theta0 + p.com_offset, *start])
    modes = []
    for j in range(int(round(t_end / h))):
        f = push[j] if j < len(push) else 0.0

        def rhs(y, f=f):
            return A @ y + B[:, :n] @ u + e.ravel() * f

        for _ in range(50):
            k1 = rhs(x)
            k2 = rhs(x + dt / 2 * k1)
            k3 = rhs(x + dt / 2 * k2)
            k4 = rhs(x + dt * k3)
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        modes.append(ell @ x)
    return np.array(modes)


@pytest.mark.parametrize("surface", ["frictionless", "ice", "no_slip"])
def test_linear_frontier_with_a_start_rate_and_a_push_separates_the_unstable_mode(surface):
    """From 0.99 x the linear frontier (a tilt rate, a COM offset and a push against recovery) the unstable mode of
    the linear flow under maximal currents crosses zero; from 1.01 x it grows without end.  The closed form
    (left eigenvector, the push's exponentially weighted impulse) is not used by the check."""
    from twr.disturbance import Push

    p = dataclasses.replace(GEARED, com_offset=math.radians(-1.5))
    st = OCPSettings(horizon_s=3.0)
    push = push_forces([Push(0.4, 4.0)], st)
    case = Case(p, start=(0.0, math.radians(8.0), 0.0, 0.0), push_N=push)
    th = math.radians(linear_frontier_deg(case, surface, "drive+rw", st))
    below = _linear_mode_path(p, surface, "drive+rw", 0.99 * (th + p.com_offset) - p.com_offset, case.start, push, st)
    above = _linear_mode_path(p, surface, "drive+rw", 1.01 * (th + p.com_offset) - p.com_offset, case.start, push, st)
    assert below.min() < 0
    assert above.min() > 0 and above[-1] > 10 * above[0]
    # the push and the rate matter: without them the frontier is another
    assert abs(linear_frontier_deg(Case(p), surface, "drive+rw") - math.degrees(th)) > 0.5


def test_push_forces_keep_the_impulse():
    from twr.disturbance import Push

    st = OCPSettings(horizon_s=3.0)
    f = np.array(push_forces([Push(1.234, 6.0, 0.02)], st))
    assert f.size == st.n_intervals * st.substeps
    assert float(np.sum(f) * st.substep_s) == pytest.approx(6.0, rel=1e-12)
    assert np.count_nonzero(f) == 3  # [1.234, 1.254) s overlaps the 12.5 ms substeps 98, 99 and 100


class _Held:
    """Open loop: the current ``u`` held (the simulator's controller protocol)."""

    name = "held"

    def __init__(self, u: np.ndarray) -> None:
        self.u = np.array([u[0], u[1] if len(u) > 1 else 0.0])

    def reset(self) -> None:
        pass

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        return self.u


def _replay_validity(ocp, case, sol, surface):
    """Each interval of the optimiser's trajectory replayed in the simulator from its own node (1 kHz, RK4, the
    interval's currents held), with the case's limits: the worst of each validity figure over all intervals.

    From its node, not from the start: open loop, the unstable body would amplify the NLP's 1e-5 rad RK4 error
    (see test_the_ocp_intervals_follow_the_simulator) by e^(lambda t) over the horizon."""
    from twr.simulate import SimConfig, simulate
    from twr.surfaces import get_surface

    cfg = SimConfig(duration_s=ocp.settings.interval_s, control_rate_hz=1000.0)
    worst = {"min_normal_force_N": np.inf, "max_friction_utilisation": 0.0, "max_relative_wheel_speed_rad_s": 0.0}
    for k in range(ocp.N):
        z = np.zeros(7)
        z[[1, 3, 4, 5, 6]] = sol.X[k]
        res = simulate(case.plant, get_surface(surface), _Held(sol.U[k]), z, cfg, limits=case.limits)
        v = res.validity
        worst["min_normal_force_N"] = min(worst["min_normal_force_N"], v.min_normal_force_N)
        worst["max_friction_utilisation"] = max(worst["max_friction_utilisation"], v.max_friction_utilisation)
        worst["max_relative_wheel_speed_rad_s"] = max(worst["max_relative_wheel_speed_rad_s"],
                                                      v.max_relative_wheel_speed_rad_s)
    return worst


# Where each constraint must bind (each case says why), and the settings of its problem:
BINDING = {
    # motor_side's drive (24 x geared's torque constant, so 1/24 of its no-load speed: 2 rad/s) spins its wheels
    # far beyond that without the limit (issue 20: 37-39 rad/s in the Sec. 4 runs)
    "wheel_speed": ("frictionless", MOTOR_SIDE, limits_for("motor_side"), OCPSettings()),
    # a 360 N m drive made to bring the robot upright within 0.3 s must turn the body fast, and the centripetal
    # load a c theta_dot^2 (and a s theta_dd) unloads the wheels once theta_dot^2 > m_T g / (a c), about 7 rad/s
    "lift_off": ("ice", MOTOR_SIDE, ValidityLimits(), OCPSettings(horizon_s=0.3, interval_s=0.01, substeps=2)),
    # holding a large lean on no-slip ground needs a horizontal ground force of the order of the weight times the
    # lean of the whole robot's centre of mass (the friction cone): a floor of mu_max = 0.3 cannot give it at the
    # 44 deg that an unlimited floor allows
    "friction": ("no_slip", MOTOR_SIDE, ValidityLimits(mu_max_floor=0.3), OCPSettings()),
}


@pytest.fixture(scope="module")
def binding_solutions():
    out = {}
    for name, (surface, p, limits, st) in BINDING.items():
        ocp = FrontierOCP(surface, "drive", p.friction_speed, st, compile_native=False, physical=True)
        free = solve_frontier(ocp, Case(p, limits=limits))
        only = Case(p, constraints=(name,), limits=limits)
        con = solve_frontier(ocp, only, free.w)
        names = [c for c in applicable_constraints(surface)
                 if c != "wheel_speed" or limits.no_load_wheel_speed_rad_s is not None]
        every = Case(p, constraints=names, limits=limits)
        both = solve_frontier(ocp, every, con.w)
        out[name] = (ocp, free, only, con, every, both)
    return out


@pytest.mark.parametrize("name", list(BINDING))
def test_each_constraint_binds_where_it_should(binding_solutions, name):
    """The unconstrained optimum breaks the constraint, the constrained one lowers the frontier and keeps it
    active (its smallest normalised row at zero, within IPOPT's tolerance)."""
    ocp, free, only, con, _, _ = binding_solutions[name]
    assert free.success and con.success
    assert ocp.margins(free.w, only)[name] < -0.01  # needed beyond the limit without the constraint
    assert con.max_tilt_deg < free.max_tilt_deg - 1.0
    assert abs(ocp.margins(con.w, only)[name]) < 1e-6  # active at the constrained optimum
    for other, value in ocp.margins(con.w, only).items():
        if other in only.constraints:
            assert value >= -1e-7


@pytest.mark.parametrize("name", list(BINDING))
def test_adding_constraints_never_raises_the_frontier(binding_solutions, name):
    ocp, free, _, con, _, both = binding_solutions[name]
    assert both.success
    # IPOPT's tol 1e-8 on the objective in deg: far below 1e-3 deg
    assert con.max_tilt_deg <= free.max_tilt_deg + 1e-3
    assert both.max_tilt_deg <= con.max_tilt_deg + 1e-3


@pytest.mark.parametrize("name", list(BINDING))
def test_the_constrained_trajectory_keeps_the_constraints_in_the_simulator(binding_solutions, name):
    """The simulator (its own RK4 at 1 kHz and twr.validity's checks, sampled every 1 ms) finds the constrained
    optimum within the limits, and the unconstrained one outside them.

    Tolerance: the NLP imposes the limits at points 12.5 ms (lift-off case: 5 ms) apart, the simulator samples
    every 1 ms; between two points a quantity held at its limit at both bulges beyond it by about its curvature
    times (gap/2)^2 / 2.  Measured (2026-12-21): wheel speed 2.4e-5 of the limit over it, N -0.09 N (2e-4 of the
    weight), friction 3e-8 over; the tolerance is 1e-3 of the limit (of the weight m_T g for N), against an
    unconstrained optimum beyond it by 50 % or more."""
    ocp, free, only, con, _, _ = binding_solutions[name]
    surface, p, limits, _ = BINDING[name]
    got, base = _replay_validity(ocp, only, con, surface), _replay_validity(ocp, only, free, surface)
    if name == "wheel_speed":
        w0 = limits.no_load_wheel_speed_rad_s
        assert got["max_relative_wheel_speed_rad_s"] <= w0 * 1.001
        assert base["max_relative_wheel_speed_rad_s"] > w0 * 1.5
    elif name == "lift_off":
        assert got["min_normal_force_N"] >= -1e-3 * p.m_T * p.g
        assert base["min_normal_force_N"] < -0.5 * p.m_T * p.g
    else:
        assert got["min_normal_force_N"] > 0
        assert got["max_friction_utilisation"] <= limits.mu_max_floor * 1.001
        assert base["max_friction_utilisation"] > limits.mu_max_floor * 1.5


def test_the_relaxation_shortcut_equals_the_constrained_solve():
    """Where the unconstrained optimum keeps the constraints, solve_constrained returns it without a solve; it is
    the constrained problem's own optimum too (geared on ice: nothing binds)."""
    from twr.recoverability import solve_constrained as constrained_frontier

    lim = limits_for("geared")
    ocp = frontier_ocp("ice", "drive+rw")
    free = solve_frontier(ocp, GEARED)
    case = Case(GEARED, constraints=applicable_constraints("ice"), limits=lim)
    phys = FrontierOCP("ice", "drive+rw", "relative", OCPSettings(), compile_native=False, physical=True)
    calls = []

    def physical():
        calls.append(1)
        return phys

    assert constrained_frontier(ocp, physical, case, free) is free and not calls
    assert solve_frontier(phys, case).max_tilt_deg == pytest.approx(free.max_tilt_deg, abs=0.01)


def test_a_named_reading_task_has_the_constrained_records():
    task = {"surface": "frictionless", "scale": None, "torques": (), "main": "geared", "interpretation": "motor_side",
            "bisect": False, "controllers": (), "constrained": True, "bounds": False}
    recs = run_task(task)
    assert {r["controller"] for r in recs} == {"any_input"}
    by = {(r["actuators"], tuple(r["constraints"])): r for r in recs}
    assert set(by) == {(a, c) for a in ("drive", "drive+rw") for c in ((), ("lift_off", "wheel_speed"))}
    for a in ("drive", "drive+rw"):
        free, con = by[a, ()], by[a, ("lift_off", "wheel_speed")]
        assert free["limits"] is None and con["limits"]["no_load_wheel_speed_rad_s"] == pytest.approx(2.0)
        assert con["max_recovered_tilt_deg"] < free["max_recovered_tilt_deg"] - 1.0  # motor_side's 2 rad/s binds
