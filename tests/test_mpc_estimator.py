"""The NMPC's offset-free, delay-compensating estimator (mpc.estimator) and the robot NMPC (mpc.robot)."""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

from mpc import EstimatorConfig, MPCConfig, make_nmpc, make_robot_nmpc, robot_weights
from mpc.estimator import ROBOT_CHANNELS, DelayFilter
from mpc.robot import robot_config
from twr.dynamics import state_derivative
from twr.interpretation import MAIN, resolve
from twr.lqr import tuned_weights
from twr.rig.sensors import SensorModel
from twr.simulate import SimConfig, simulate
from twr.state import N_STATES, OMEGA, PHI, PHI_DOT, THETA, THETA_DOT, X_DOT, X, initial_state
from twr.surfaces import get_surface

P = resolve(MAIN)
CFG = SimConfig(duration_s=2.0, control_rate_hz=50.0)


@pytest.fixture(scope="module")
def robot() -> dict:
    """The robot NMPC on each surface (built once: the problems and the filters' functions compile once)."""
    return {s: make_robot_nmpc("robot", P, s) for s in ("no_slip", "ice", "frictionless")}


# -- why one offset state ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("surface", ["no_slip", "ice", "frictionless"])
def test_a_com_offset_is_a_shift_of_the_tilt_in_the_equations_of_motion(surface, rng):
    """twr.dynamics with COM offset c at tilt theta is the nominal plant at tilt theta + c, at any state.

    This is why the estimator carries one offset state: with y_theta = theta + b the measurements see b - c only.
    """
    surf = get_surface(surface)
    for _ in range(20):
        c = rng.uniform(-0.1, 0.1)
        z = rng.normal(0.0, [0.1, 0.3, 1.0, 0.3, 0.5, 2.0, 20.0])
        u = rng.uniform(-5.0, 5.0, 2)
        zs = z.copy()
        zs[THETA] += c
        a = np.asarray(state_derivative(dataclasses.replace(P, com_offset=c), surf, z, u), float).ravel()
        b = np.asarray(state_derivative(P, surf, zs, u), float).ravel()
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


def test_the_loop_sees_the_tilt_bias_minus_the_com_offset_only(robot):
    """Two robots whose COM offset and tilt bias differ by the same delta, the second started delta lower, give the
    same measurements and the same commands (to rounding): no estimator could tell them apart."""
    sensor = lambda b: SensorModel(tilt_bias_deg=b, tilt_noise_deg=0.1, rate_noise_deg_s=0.3,  # noqa: E731
                                   delay_steps=(1, 1, 0, 0))
    c, b, delta = 2.0, 0.5, 1.5
    runs = []
    for shift in (0.0, delta):
        p = dataclasses.replace(P, com_offset=math.radians(c + shift))
        runs.append(simulate(p, get_surface("ice"), robot["ice"], initial_state(8.0 - shift), CFG,
                             sensor=sensor(b + shift), seed=3))
    assert not runs[0].fell
    np.testing.assert_allclose(runs[0].y, runs[1].y, atol=1e-9)
    np.testing.assert_allclose(runs[0].u, runs[1].u, atol=1e-7)  # currents in A; the QP's tolerance is ~1e-9
    np.testing.assert_allclose(runs[0].theta_deg - runs[1].theta_deg, delta, atol=1e-7)


# -- offset-free ----------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("surface", ["no_slip", "frictionless"])
def test_offset_free_reaches_the_true_balance_point_and_the_bare_nmpc_does_not(robot, surface):
    """A 2 deg COM offset, a 0.8 deg tilt bias and a one-period IMU delay (no noise), 10 s from 5 deg.

    The robot NMPC ends at rest at the true balance tilt -c: within 0.05 deg, wheels and RW below 0.05 rad/s,
    its offset estimate within 0.01 deg of b - c.  The same NMPC without its estimator (the measurement as its
    state) never comes to rest: its balance point is wrong by the offsets, and the loop settles rolling at
    more than 1 rad/s of wheel speed (or falls).
    """
    c, b = 2.0, 0.8
    p = dataclasses.replace(P, com_offset=math.radians(c))
    sensor = SensorModel(tilt_bias_deg=b, delay_steps=(1, 1, 0, 0))
    cfg = SimConfig(duration_s=10.0, control_rate_hz=50.0)
    r = simulate(p, get_surface(surface), robot[surface], initial_state(5.0), cfg, sensor=sensor)
    assert not r.fell
    assert r.theta_deg[-1] == pytest.approx(-c, abs=0.05)
    assert abs(r.z[-1, PHI_DOT]) < 0.05 and abs(r.z[-1, OMEGA]) < 0.05
    assert math.degrees(r.info["offset_hat"][-1]) == pytest.approx(b - c, abs=0.01)
    bare = make_nmpc("bare", robot_config(P, surface), P, "rti")
    rb = simulate(p, get_surface(surface), bare, initial_state(5.0), cfg, sensor=sensor)
    assert rb.fell or abs(rb.z[-1, PHI_DOT]) > 1.0


# -- the IMU delay ----------------------------------------------------------------------------------------------------
def _closed_loop(A: np.ndarray, B: np.ndarray, K: np.ndarray, filt: DelayFilter | None) -> np.ndarray:
    """The linear sampled loop ``u = -K (state)`` on the plant ``(A, B)`` whose tilt and tilt rate arrive one period
    late: fed the delayed measurement (``filt=None``), or the filter's current-time estimate with its gain.

    Built here from ``A`` and the delay, independently of the filter's own augmented model.
    """
    n = A.shape[0]
    d = [THETA, THETA_DOT]
    # plant with its delay lines: s = [z, theta_{k-1}, theta_dot_{k-1}], y = Cp s
    Ap = np.zeros((n + 2, n + 2))
    Ap[:n, :n] = A
    Ap[n, THETA] = Ap[n + 1, THETA_DOT] = 1.0
    Bp = np.vstack([B, np.zeros((2, B.shape[1]))])
    Cp = np.zeros((n, n + 2))
    Cp[:, :n] = np.eye(n)
    for i, j in enumerate(d):
        Cp[j, j], Cp[j, n + i] = 0.0, 1.0
    if filt is None:
        return Ap - Bp @ K @ Cp
    # the filter's model: [z, lines (theta, theta_dot), o]; the prior of the next sample is its loop state
    na = filt.na
    Aa = np.zeros((na, na))
    Aa[:n, :n] = A
    Aa[filt.lines[THETA][0], THETA] = Aa[filt.lines[THETA_DOT][0], THETA_DOT] = 1.0
    Aa[filt.i_offset, filt.i_offset] = 1.0
    Ba = np.vstack([B, np.zeros((na - n, B.shape[1]))])
    L, C = filt.gain, filt.C
    Cm = Cp[list(filt.measured)]
    E = np.eye(na, n).T  # z of xa
    # xa_k = prior_k + L (Cm s_k - C prior_k);  u_k = -K E xa_k;  prior_{k+1} = Aa xa_k + Ba u_k
    X_s, X_p = L @ Cm, np.eye(na) - L @ C  # xa_k = X_s s_k + X_p prior_k
    U_s, U_p = -K @ E @ X_s, -K @ E @ X_p
    top = np.hstack([Ap + Bp @ U_s, Bp @ U_p])
    bottom = np.hstack([Aa @ X_s + Ba @ U_s, Aa @ X_p + Ba @ U_p])
    return np.vstack([top, bottom])


def _radius_without_constant_modes(M: np.ndarray, n_constant: int) -> float:
    ev = sorted(np.linalg.eigvals(M), key=lambda e: abs(e - 1.0))
    assert all(abs(e - 1.0) < 1e-6 for e in ev[:n_constant])  # positions, and what no channel sees
    return float(max(abs(e) for e in ev[n_constant:]))


def test_delay_compensation_stabilises_the_loop_the_raw_delay_destabilises():
    """Frictionless ground (the fastest body mode): the robot NMPC's linear law near upright (its terminal LQR,
    which the long-horizon NMPC reproduces, tests/test_mpc_nmpc.py) with a one-period IMU delay.  Fed the delayed
    measurement the loop's spectral radius is above 1 by a clear margin; fed the filter's current-time estimate
    (its steady gain at upright) it is below 1.  Constant modes are left out: the positions x and phi, which no
    feedback acts on, and the filter's estimate of x and x_dot, which no channel sees on frictionless ground.
    """
    ctrl = make_robot_nmpc("robot", P, "frictionless", estimator=EstimatorConfig(imu_delay=1))
    A, B = ctrl.ocp.linear_model(P)
    K = ctrl.K
    raw = _radius_without_constant_modes(_closed_loop(A, B, K, None), 3)  # x, phi and the momentum direction
    assert raw > 1.1
    filt = ctrl.state_estimator.filters[0]
    filt.reset()
    filt.start(np.zeros(N_STATES))
    for _ in range(3000):  # the time-varying gain converges to the steady one (the linear model at upright)
        filt.predict(np.zeros(2), ctrl.state_estimator.model, ctrl.state_estimator.parameter_std)
        filt.correct(np.zeros(len(filt.measured)))
    filt.predict(np.zeros(2), ctrl.state_estimator.model, ctrl.state_estimator.parameter_std)
    comp = _radius_without_constant_modes(_closed_loop(A, B, K, filt), 5)
    assert comp < 0.99


@pytest.mark.parametrize("delay", [0, 1])
def test_the_imu_delay_is_identified_from_the_innovations(robot, delay):
    """With Section 5's noise, the bank's probability of the draw's delay exceeds 0.99 within 2 s on ice."""
    sensor = SensorModel(tilt_bias_deg=0.5, tilt_noise_deg=0.1, rate_noise_deg_s=0.3, rw_noise_rad_s=0.05,
                         wheel_noise_rad_s=0.05, delay_steps=(delay, delay, 0, 0))
    r = simulate(P, get_surface("ice"), robot["ice"], initial_state(8.0), CFG, sensor=sensor, seed=11)
    assert not r.fell
    assert r.info["imu_delay_hat"][-1] == pytest.approx(delay, abs=0.01)


# -- the filter itself ---------------------------------------------------------------------------------------------
def test_the_compiled_prediction_is_the_extended_kalman_filter_step(robot, rng):
    """One prediction of the compiled filter against the EKF written out in NumPy (Jacobians by CasADi AD of the
    problem's interval map)."""
    ctrl = robot["ice"]
    est = ctrl.state_estimator
    filt = est.filters[1]
    assert filt.delay == 1
    y = rng.normal(0.0, [0.1, 0.15, 1.0, 0.3, 0.5, 2.0, 20.0])
    filt.reset()
    filt.start(y)
    xa, P0 = filt.xa.copy(), filt.P.copy()
    u = np.array([3.0, -4.0])
    filt.predict(u, est.model, est.parameter_std)
    ocp, n = ctrl.ocp, N_STATES
    zs, ms = ca.SX.sym("z", n), ca.SX.sym("m", ocp.n_model)
    f = ocp.step(zs, ca.DM(u), ms)
    jac = ca.Function("j", [zs, ms], [f, ca.jacobian(f, zs), ca.jacobian(f, ms)])
    fz, A, Jm = (np.asarray(v, float) for v in jac(xa[:n], est.model))
    Aa = np.zeros((filt.na, filt.na))
    Aa[:n, :n] = A
    Aa[filt.lines[THETA][0], THETA] = Aa[filt.lines[THETA_DOT][0], THETA_DOT] = 1.0
    Aa[filt.i_offset, filt.i_offset] = 1.0
    prior = Aa @ xa
    prior[:n] = fz.ravel()
    G = Jm * est.parameter_std
    Pm = Aa @ P0 @ Aa.T + np.diag(filt.q)
    Pm[:n, :n] += G @ G.T
    R = np.diag(filt.r)
    S = filt.C @ Pm @ filt.C.T + R
    L = Pm @ filt.C.T @ np.linalg.inv(S)
    I_LC = np.eye(filt.na) - L @ filt.C
    np.testing.assert_allclose(filt.prior, prior, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(filt.gain, L, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(filt.P, I_LC @ Pm @ I_LC.T + L @ R @ L.T, rtol=1e-8, atol=1e-16)


def test_ground_speed_and_position_channels_are_not_read(robot, rng):
    """The robot's channels only: x and x_dot in the measurement change nothing (NaN there is accepted)."""
    ctrl = robot["ice"]
    assert ROBOT_CHANNELS == (THETA, PHI, THETA_DOT, PHI_DOT, OMEGA)
    ys = rng.normal(0.0, [0.1, 0.1, 1.0, 0.3, 0.3, 2.0, 10.0], (30, N_STATES))
    out = []
    for fill in (0.0, np.nan, 5.0):
        ctrl.reset()
        us = []
        for k, y in enumerate(ys):
            y = y.copy()
            y[[X, X_DOT]] = fill
            us.append(ctrl(0.02 * k, y))
        out.append(np.array(us))
    assert np.array_equal(out[0], out[1]) and np.array_equal(out[0], out[2])


def test_commands_stay_within_the_current_limits(robot, rng):
    """Wild measurements (tilts to 40 deg, rates to 5 rad/s, RW to 100 rad/s): every command within +-5 A."""
    lim = np.array([P.i_max_drive, P.i_max_rw])
    for surface, ctrl in robot.items():
        ctrl.reset()
        for k in range(150):
            y = rng.normal(0.0, [0.5, 0.35, 5.0, 2.0, 5.0, 20.0, 100.0])
            u = ctrl(0.02 * k, y)
            assert np.all(np.abs(u) <= lim), (surface, u)


def test_robot_runs_are_deterministic_and_reset(robot):
    sensor = SensorModel(tilt_bias_deg=0.7, tilt_noise_deg=0.1, rate_noise_deg_s=0.3, delay_steps=(1, 1, 0, 0))
    a = simulate(P, get_surface("no_slip"), robot["no_slip"], initial_state(9.0), CFG, sensor=sensor, seed=5)
    simulate(P, get_surface("ice"), robot["no_slip"], initial_state(4.0), CFG, sensor=sensor, seed=6)  # in between
    b = simulate(P, get_surface("no_slip"), robot["no_slip"], initial_state(9.0), CFG, sensor=sensor, seed=5)
    assert np.array_equal(a.u, b.u) and np.array_equal(a.z, b.z)
    assert np.array_equal(a.info["offset_hat"], b.info["offset_hat"])


def test_robot_weights_are_the_tuned_rw_lqr_cost():
    w, q = robot_weights(P), tuned_weights(MAIN, "reaction_wheel")
    assert (w.theta, w.theta_dot, w.phi_dot, w.omega) == tuple(q.q[1:])
    assert (w.u_drive, w.u_rw) == tuple(q.r)
    assert w.slip == pytest.approx(q.q[3] / P.r**2, rel=1e-12)
    assert robot_config(P, "ice").weights == w and robot_config(P, "ice").dt == pytest.approx(0.02, rel=1e-12)


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"imu_delay": -1}, "imu_delay"),
    ({"imu_delay": (1, 1)}, "imu_delay"),
    ({"imu_delay": 0.5}, "imu_delay"),
    ({"measured": (PHI, OMEGA)}, "tilt channel"),
    ({"measured": (THETA, 9)}, "measured"),
    ({"process_std": (1.0,) * 6}, "process_std"),
    ({"measurement_std": (0.0,) * 7}, "measurement_std"),
    ({"offset_std_deg": -1.0}, "offset_std_deg"),
    ({"parameter_tolerance": (("m_X", 0.1),)}, "parameter_tolerance"),
    ({"parameter_tolerance": (("com_offset", 0.1),)}, "parameter_tolerance"),
])
def test_bad_estimator_settings_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        EstimatorConfig(**kwargs)


def test_estimator_call_order_is_enforced(robot):
    est = robot["ice"].state_estimator
    est.reset()
    with pytest.raises(RuntimeError, match="before the first correct"):
        est.predict(np.zeros(2))
    est.correct(np.zeros(N_STATES))
    with pytest.raises(RuntimeError, match="without predict"):
        est.correct(np.zeros(N_STATES))
    est.reset()


def test_study_weights_nmpc_behind_the_estimator_still_builds():
    """Any NMPC takes the estimator (make_nmpc(..., estimator=)); the bare make_nmpc is unchanged (no estimator)."""
    cfg = MPCConfig(model_surface="ice")
    assert make_nmpc("b", cfg, P).state_estimator is None
    c = make_nmpc("e", cfg, P, estimator=EstimatorConfig(imu_delay=1))
    assert c.state_estimator is not None and c.state_estimator.delays == (1,)
