"""The robot's ground-speed estimates: the model-based filter (twr.estimation.ground_speed) and the inertial
odometry (twr.estimation.inertial), checked against closed forms and the physics they encode."""

from __future__ import annotations

import numpy as np
import pytest

from twr.controller import LinearStateFeedback
from twr.estimation.ground_speed import (
    GroundSpeedFeedback,
    ground_speed_filter,
    invariants,
    robot_feedback,
    unobservable_subspace,
)
from twr.estimation.inertial import InertialOdometry, InertialTuning
from twr.interpretation import resolve
from twr.lqr import design, tuned_weights
from twr.rig.sensors import SECTION5_SENSOR
from twr.simulate import SimConfig, simulate
from twr.state import N_STATES, PHI_DOT, THETA_DOT, X_DOT, X, initial_state
from twr.surfaces import get_surface

P = resolve("geared")
CFG = SimConfig(duration_s=3.0, control_rate_hz=50.0, substeps=4)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def test_the_invariants_are_the_rolling_constraint_and_the_momentum():
    """No-slip ground: x_dot - r phi_dot; frictionless: m_T x_dot + a theta_dot (closed forms of Table 1's plant)."""
    roll = np.zeros(N_STATES)
    roll[X_DOT], roll[PHI_DOT] = 1.0, -P.r
    momentum = np.zeros(N_STATES)
    momentum[X_DOT], momentum[THETA_DOT] = P.m_T, P.a
    for surface, expected in (("no_slip", roll), ("frictionless", momentum)):
        f = ground_speed_filter(P, get_surface(surface), SECTION5_SENSOR, CFG)
        assert f.invariant_rows.shape == (1, N_STATES)
        w = f.invariant_rows[0] * np.sign(f.invariant_rows[0] @ expected)
        np.testing.assert_allclose(w, _unit(expected), atol=1e-6)  # the discretised model's, to its rounding
        assert f.integrated_position and f.error_radius < 1.0


def test_on_ice_the_slip_makes_the_speed_observable():
    f = ground_speed_filter(P, get_surface("ice"), SECTION5_SENSOR, CFG)
    Cm = f.C[:5]
    left = unobservable_subspace(f.A, Cm)  # without any invariant: x alone is unobservable
    assert left.shape[1] == 1 and abs(left[X, 0]) == pytest.approx(1.0, abs=1e-9)
    assert f.error_radius < 1.0


def test_unobservable_subspace_of_a_known_system():
    """Two decoupled integrators, only the first measured: the second is the unobservable subspace."""
    A = np.eye(2)
    C = np.array([[1.0, 0.0]])
    N = unobservable_subspace(A, C)
    assert N.shape == (2, 1) and abs(N[1, 0]) == pytest.approx(1.0)
    assert unobservable_subspace(A, np.eye(2)).shape == (2, 0)
    # a chain: x2 drives x1, x1 measured: observable
    A2 = np.array([[1.0, 0.1], [0.0, 1.0]])
    assert unobservable_subspace(A2, C).shape == (2, 0)
    assert invariants(np.eye(2), np.zeros((2, 1)), C).shape == (1, 2)


@pytest.mark.parametrize("surface", ["no_slip", "ice", "frictionless"])
def test_linear_form_and_wrapper_are_one_filter_below_the_limits(surface):
    """The LinearController form and the Python wrapper give the same loop while no current saturates."""
    G = design("reaction_wheel", P, tuned_weights("geared", "reaction_wheel")).feedback()
    f = ground_speed_filter(P, get_surface(surface), SECTION5_SENSOR, CFG)
    lin = robot_feedback(G, f, "rw_robot")
    wrap = GroundSpeedFeedback(G, ground_speed_filter(P, get_surface(surface), SECTION5_SENSOR, CFG), "rw_robot")
    a = simulate(P, get_surface(surface), lin, initial_state(0.5), CFG)
    b = simulate(P, get_surface(surface), wrap, initial_state(0.5), CFG)
    assert a.meta["loop"] == "compiled" and b.meta["loop"] == "python"
    assert np.max(np.abs(a.u)) < P.i_max_drive  # the comparison is below the limits
    np.testing.assert_allclose(a.z, b.z, atol=1e-9)


def test_no_slip_estimate_is_odometry():
    """On no-slip ground the estimate of x_dot is r phi_dot (the rolling constraint), once the filter has settled.

    Exact measurements here (no sensor): what is left is the filter's lag behind the wheel speed in the first
    periods (it weighs the model's prediction against the encoder by the tuned noise), a few mm/s after 0.5 s.
    """
    G = design("reaction_wheel", P, tuned_weights("geared", "reaction_wheel")).feedback()
    ctrl = GroundSpeedFeedback(G, ground_speed_filter(P, get_surface("no_slip"), SECTION5_SENSOR, CFG))
    res = simulate(P, get_surface("no_slip"), ctrl, initial_state(3.0), CFG)
    assert not res.fell
    late = res.t[:-1] >= 0.5
    np.testing.assert_allclose(res.info["x_dot_hat"][late], P.r * res.z[:-1, PHI_DOT][late], atol=5e-3)
    np.testing.assert_allclose(res.info["x_hat"][late], res.z[:-1, X][late], atol=5e-3)


def test_frictionless_estimate_is_the_conserved_momentum():
    """On frictionless ground from rest: x_dot_hat = -a theta_dot / m_T (the momentum stays zero)."""
    G = design("reaction_wheel", P, tuned_weights("geared", "reaction_wheel")).feedback()
    ctrl = GroundSpeedFeedback(G, ground_speed_filter(P, get_surface("frictionless"), SECTION5_SENSOR, CFG))
    res = simulate(P, get_surface("frictionless"), ctrl, initial_state(4.0), CFG)
    assert not res.fell
    np.testing.assert_allclose(res.info["x_dot_hat"], res.z[:-1, X_DOT], atol=2e-3)


def test_the_linear_form_reads_no_x_or_x_dot_and_rejects_a_bad_gain():
    f = ground_speed_filter(P, get_surface("ice"), SECTION5_SENSOR, CFG)
    lc = f.linear_controller(np.ones((2, N_STATES)), "c")
    assert np.all(lc.B[:, [X, X_DOT]] == 0.0) and np.all(lc.D[:, [X, X_DOT]] == 0.0)
    with pytest.raises(ValueError, match="gain must be"):
        f.linear_controller(np.ones((2, 3)), "c")
    assert isinstance(robot_feedback(LinearStateFeedback("z", np.zeros((2, N_STATES))), f), type(lc))


def test_inertial_odometry_integrates_an_exact_accelerometer():
    """A known speed profile, exact increments, no odometry: the speed and the trapezoidal position are exact."""
    dt = 0.02
    t = np.arange(200) * dt
    v = 0.5 * np.sin(t)
    f = InertialOdometry(dt, P.r, x0=1.0, odometry=False)
    xs, vs = [], []
    prev = 0.0
    for vk in v:
        vs.append(f.update(vk - prev, 0.0, 100.0))
        xs.append(f.x)
        prev = vk
    np.testing.assert_allclose(vs, v, atol=1e-12)
    exact = 1.0 + 0.5 * (1 - np.cos(t))
    assert np.max(np.abs(np.array(xs) - exact)) < 0.5 * dt**2 * t[-1]  # trapezoid on a smooth profile


def test_inertial_odometry_learns_the_bias_where_it_grips_and_rejects_a_slipping_wheel():
    dt, bias = 0.02, 0.05
    f = InertialOdometry(dt, P.r, tuning=InertialTuning(bias0_std_mps2=0.1))
    for _ in range(500):  # standing on stiff ground: the accelerometer reads its bias, the wheel is still
        f.update(bias * dt, 0.0, 12.0)
    assert f.s[2] == pytest.approx(bias, abs=5e-3) and abs(f.v) < 5e-3
    acc = f.accepted
    v_true = f.v
    f.update(bias * dt, 1.0 / P.r, 12.0)  # the wheel spins up to 1 m/s at once: a slip, rejected
    assert f.accepted == acc and not f.last_update and abs(f.v - v_true) < 1e-3
    f.update(bias * dt, 1.0 / P.r, 0.1)  # on ice (low slope) no update is tried at all
    assert f.accepted == acc and f.rejected == 1
