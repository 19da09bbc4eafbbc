"""The seeded sensor model and the 50 Hz loop that uses it (``simulate`` with ``sensor=``).

Deterministic for a seed; the bias shifts the measurement by its value; the
delay shifts it by its number of periods; the compiled loop measures exactly
what the NumPy reference :func:`twr.rig.sensors.measure` says.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from twr.interpretation import resolve
from twr.rig.config import rig_config
from twr.rig.designs import RW_AUGMENTED, RW_REDUCED, design_rig_controller, rig_controller
from twr.rig.modes import loop_modes
from twr.rig.sensors import IDEAL, SEC5_CHANNELS, SensorModel, measure
from twr.simulate import simulate
from twr.state import N_STATES, OMEGA, PHI, PHI_DOT, THETA, THETA_DOT, X_DOT, X, initial_state
from twr.surfaces import get_surface

NOISY = SensorModel(tilt_bias_deg=0.7, tilt_drift_deg_per_sqrt_s=0.02, tilt_noise_deg=0.1, rate_noise_deg_s=0.3,
                    rw_noise_rad_s=0.05, wheel_noise_rad_s=0.05, delay_steps=(2, 1, 0, 3))


def test_errors_are_seeded_and_deterministic():
    a = NOISY.errors(1000, 0.02, seed=5)
    b = NOISY.errors(1000, 0.02, seed=5)
    c = NOISY.errors(1000, 0.02, seed=6)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_a_shorter_run_is_a_prefix_of_a_longer_one():
    """White noise and drift come from separate seeded streams: the drift path does not depend on the run length."""
    short = NOISY.errors(3000, 0.02, seed=7)
    long = NOISY.errors(30000, 0.02, seed=7)
    np.testing.assert_array_equal(short, long[:3000])


def test_bias_is_the_mean_tilt_error():
    s = SensorModel(tilt_bias_deg=1.0)
    e = s.errors(500, 0.02, seed=1)
    assert e.shape == (500, N_STATES)
    np.testing.assert_allclose(e[:, THETA], math.radians(1.0), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(np.delete(e, THETA, axis=1), 0.0)
    # with noise, the mean error is still the bias (to 4 sigma / sqrt(n))
    s = SensorModel(tilt_bias_deg=1.0, tilt_noise_deg=0.2)
    e = s.errors(20000, 0.02, seed=2)
    assert np.mean(e[:, THETA]) == pytest.approx(math.radians(1.0), abs=4 * math.radians(0.2) / math.sqrt(20000))
    assert np.std(e[:, THETA]) == pytest.approx(math.radians(0.2), rel=0.03)


def test_drift_is_a_random_walk():
    s = SensorModel(tilt_drift_deg_per_sqrt_s=0.05)
    final = np.array([s.errors(2501, 0.02, seed=k)[-1, THETA] for k in range(300)])  # after 50 s
    assert np.std(final) == pytest.approx(math.radians(0.05) * math.sqrt(50.0), rel=0.15)


def test_zeroing_a_channel_keeps_the_others():
    a = NOISY.errors(200, 0.02, seed=3)
    b = SensorModel(tilt_bias_deg=0.7, tilt_drift_deg_per_sqrt_s=0.02, tilt_noise_deg=0.1, rate_noise_deg_s=0.0,
                    rw_noise_rad_s=0.05, wheel_noise_rad_s=0.05, delay_steps=(2, 1, 0, 3)).errors(200, 0.02, seed=3)
    np.testing.assert_array_equal(a[:, [THETA, OMEGA, PHI_DOT]], b[:, [THETA, OMEGA, PHI_DOT]])
    np.testing.assert_array_equal(b[:, THETA_DOT], 0.0)


def test_the_four_sec5_channels_draw_what_the_four_channel_model_drew():
    """The 7-channel model keeps the draws of the former (theta, theta_dot, omega, phi_dot) model seed for seed:
    the same two SeedSequence children, drawn the same way (this is what keeps the Sec. 5 numbers unchanged)."""
    s = SensorModel(tilt_bias_deg=0.7, tilt_drift_deg_per_sqrt_s=0.02, tilt_noise_deg=0.1, rate_noise_deg_s=0.3,
                    rw_noise_rad_s=0.05, wheel_noise_rad_s=0.05, position_noise_m=0.01)
    n, dt, seed = 400, 0.02, 9
    white_seq, walk_seq = np.random.SeedSequence(seed).spawn(2)
    white = np.random.default_rng(white_seq).standard_normal((n, 4))
    walk = np.random.default_rng(walk_seq).standard_normal(n)
    drift = math.radians(0.02) * math.sqrt(dt) * np.concatenate([[0.0], np.cumsum(walk[:-1])])
    e = s.errors(n, dt, seed)
    np.testing.assert_array_equal(e[:, THETA], math.radians(0.7) + drift + math.radians(0.1) * white[:, 0])
    np.testing.assert_array_equal(e[:, THETA_DOT], math.radians(0.3) * white[:, 1])
    np.testing.assert_array_equal(e[:, OMEGA], 0.05 * white[:, 2])
    np.testing.assert_array_equal(e[:, PHI_DOT], 0.05 * white[:, 3])
    assert np.std(e[:, X]) == pytest.approx(0.01, rel=0.2)  # the added channels: their own stream
    np.testing.assert_array_equal(e[:, [PHI, X_DOT]], 0.0)


def test_x_phi_x_dot_take_the_wheel_encoder_delay():
    s = SensorModel(delay_steps=(1, 2, 3, 4))
    d = s.state_delays
    assert (d[THETA], d[THETA_DOT], d[OMEGA], d[PHI_DOT]) == (1, 2, 3, 4)
    assert d[X] == d[PHI] == d[X_DOT] == 4
    assert SensorModel(delay_steps=(1, 2, 3, 4, 5, 6, 7)).state_delays == (1, 2, 3, 4, 5, 6, 7)
    assert tuple(SEC5_CHANNELS) == (THETA, THETA_DOT, OMEGA, PHI_DOT)


def test_delay_shifts_by_its_number_of_periods(rng):
    z = rng.normal(size=(50, 7))
    y = measure(SensorModel(delay_steps=(3, 1, 0, 2)), z, np.zeros((50, 7)))
    np.testing.assert_array_equal(y[3:, THETA], z[:-3, THETA])
    np.testing.assert_array_equal(y[1:, THETA_DOT], z[:-1, THETA_DOT])
    np.testing.assert_array_equal(y[:, OMEGA], z[:, OMEGA])
    np.testing.assert_array_equal(y[2:, PHI_DOT], z[:-2, PHI_DOT])
    np.testing.assert_array_equal(y[2:, X], z[:-2, X])  # odometry: the wheel encoder's delay
    np.testing.assert_array_equal(y[:3, THETA], z[0, THETA])  # holds the first sample before it


def test_invalid_sensor_values_are_rejected():
    with pytest.raises(ValueError, match="delay_steps"):
        SensorModel(delay_steps=(1, 1, 0))
    with pytest.raises(ValueError, match="delay_steps"):
        SensorModel(delay_steps=(1, 1, 0, -1))
    with pytest.raises(ValueError, match="tilt_noise_deg"):
        SensorModel(tilt_noise_deg=-1.0)
    with pytest.raises(ValueError, match="position_noise_m"):
        SensorModel(position_noise_m=float("nan"))


def test_a_random_sensor_needs_a_seed():
    p = resolve("geared")
    ctrl = rig_controller(RW_REDUCED, p, 0.02)
    with pytest.raises(ValueError, match="seed"):
        simulate(p, get_surface("rig"), ctrl, initial_state(2.0), rig_config(1.0),
                 sensor=SensorModel(tilt_noise_deg=0.1))
    # a bias alone is deterministic: no seed needed
    simulate(p, get_surface("rig"), ctrl, initial_state(2.0), rig_config(1.0), sensor=SensorModel(tilt_bias_deg=1.0))


@pytest.fixture(scope="module")
def rig_setup():
    p = resolve("geared")
    return p, get_surface("rig"), design_rig_controller(RW_AUGMENTED, p)


def test_compiled_loop_measures_what_the_reference_says(rig_setup):
    """The delay line and the error input of the compiled loop equal :func:`measure` on its own trajectory,
    and the controller's integral and output are those of the design (u = G y + G_int xi, xi += dt y_omega)."""
    p, rig, d = rig_setup
    cfg = rig_config(4.0)
    run = simulate(p, rig, d.feedback(cfg.dt), initial_state(2.0), cfg, sensor=NOISY, seed=11)
    assert run.meta["loop"] == "compiled" and run.meta["seed"] == 11
    e = NOISY.errors(cfg.n_steps + 1, cfg.dt, 11)
    ref = measure(NOISY, run.z, e)
    np.testing.assert_allclose(run.y[:-1], ref[:-1], rtol=0, atol=1e-12)
    xi = np.concatenate([[0.0], np.cumsum(run.y[:-1, OMEGA]) * cfg.dt])
    u = run.y @ d.plant_gain.T + xi[:, None] @ d.integral_gain.T
    np.testing.assert_allclose(run.u[:-1], np.clip(u[:-1], -p.i_max_rw, p.i_max_rw), atol=1e-9)
    assert np.ptp(xi) > 1e-3  # the integral is exercised


def test_same_seed_same_run_different_seed_different_run(rig_setup):
    p, rig, d = rig_setup
    cfg = rig_config(3.0)
    ctrl = d.feedback(cfg.dt)
    a = simulate(p, rig, ctrl, initial_state(2.0), cfg, sensor=NOISY, seed=1).z
    b = simulate(p, rig, ctrl, initial_state(2.0), cfg, sensor=NOISY, seed=1).z
    c = simulate(p, rig, ctrl, initial_state(2.0), cfg, sensor=NOISY, seed=2).z
    np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(a - c)) > 1e-6


def test_bias_makes_the_reduced_controller_hold_a_spinning_rw(rig_setup):
    """A tilt bias b: the reduced controller balances the true robot (theta -> 0), its RW settles at the
    speed where the current -K_theta b - K_omega omega balances the RW friction; with no bias, at rest."""
    p, rig, _ = rig_setup
    d = design_rig_controller(RW_REDUCED, p)
    cfg = rig_config(40.0)
    for bias in (0.0, 1.0):
        run = simulate(p, rig, d.feedback(), initial_state(1.0), cfg, sensor=SensorModel(tilt_bias_deg=bias))
        z = run.z[-1]
        assert z[THETA] == pytest.approx(0.0, abs=1e-6)
        g = d.plant_gain[1]
        omega_eq = g[THETA] * math.radians(bias) / (p.b_rw / p.k_rw - g[OMEGA])
        assert z[6] == pytest.approx(omega_eq, abs=1e-3 + 1e-3 * abs(omega_eq))
        if bias:
            assert abs(omega_eq) > 1.0


def test_delay_lengthens_the_loop_oscillation_and_destabilises_it(rig_setup):
    p, rig, d = rig_setup
    modes = [loop_modes(p, rig, d.feedback(0.02), (k, k, 0, 0)) for k in (1, 2, 3)]
    periods = [m.period_s for m in modes]
    assert periods[0] < periods[1] < periods[2]
    assert modes[0].stable and not modes[2].stable


def test_ideal_sensor_has_no_error():
    np.testing.assert_array_equal(IDEAL.errors(10, 0.02, 0), 0.0)
    assert not IDEAL.random and NOISY.random and not SensorModel(tilt_bias_deg=1.0).random


def test_ideal_sensor_is_the_exact_state(rig_setup):
    """No errors, no delay: the loop with the ideal sensor is the loop without a sensor, bit for bit, and the
    controller saw the state itself."""
    p, rig, _ = rig_setup
    ctrl = design_rig_controller(RW_REDUCED, p).feedback()
    cfg = rig_config(6.0)
    ref = simulate(p, rig, ctrl, initial_state(4.0), cfg)
    run = simulate(p, rig, ctrl, initial_state(4.0), cfg, sensor=IDEAL)
    assert ref.y is None
    np.testing.assert_array_equal(run.z, ref.z)
    np.testing.assert_array_equal(run.y[:-1], run.z[:-1])
    # the demand is the compiled loop's own with a sensor, recomputed as G z without one: equal to an ulp
    np.testing.assert_allclose(run.T_R, ref.T_R, rtol=1e-13, atol=1e-13)


def test_the_delay_lines_deadbeat_zeros_are_no_oscillation(rig_setup):
    """With a 4-period tilt delay the Jacobian has numerically zero eigenvalues (|lambda| ~ eps^(1/k)); they are not
    reported as modes, while every reported mode is one of the eigenvalues above the threshold."""
    from twr.rig.modes import DEADBEAT_TOL

    p, rig, d = rig_setup
    lm = loop_modes(p, rig, d.feedback(0.02), (4, 4, 0, 0))
    tiny = lm.eigenvalues[np.abs(lm.eigenvalues) < DEADBEAT_TOL]
    assert tiny.size >= 4 and np.max(np.abs(tiny)) < 1e-3  # the filter has something to remove, far below 1e-2
    kept = lm.eigenvalues[(np.abs(lm.eigenvalues) >= DEADBEAT_TOL) & (lm.eigenvalues.imag > 1e-9)
                          & (np.abs(lm.eigenvalues - 1.0) > 1e-9)]
    assert len(lm.oscillatory_modes()) == kept.size >= 2
    assert np.min(np.abs(kept)) > 0.3
