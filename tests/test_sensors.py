"""The seeded sensor model and the 50 Hz loop that uses it.

Deterministic for a seed; the bias shifts the measurement by its value; the
delay shifts it by its number of periods; the compiled loop measures exactly
what the NumPy reference :func:`twr.sensors.measure` says.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from twr.interpretation import resolve
from twr.reduced_rw import RW_AUGMENTED, RW_REDUCED, design_rig_controller
from twr.sampled import LoopConfig, loop_modes, simulate_sampled
from twr.sensors import IDEAL, SensorModel, measure, true_outputs
from twr.state import THETA, initial_state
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
    np.testing.assert_allclose(e[:, 0], math.radians(1.0), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(e[:, 1:], 0.0)
    # with noise, the mean error is still the bias (to 4 sigma / sqrt(n))
    s = SensorModel(tilt_bias_deg=1.0, tilt_noise_deg=0.2)
    e = s.errors(20000, 0.02, seed=2)
    assert np.mean(e[:, 0]) == pytest.approx(math.radians(1.0), abs=4 * math.radians(0.2) / math.sqrt(20000))
    assert np.std(e[:, 0]) == pytest.approx(math.radians(0.2), rel=0.03)


def test_drift_is_a_random_walk():
    s = SensorModel(tilt_drift_deg_per_sqrt_s=0.05)
    final = np.array([s.errors(2501, 0.02, seed=k)[-1, 0] for k in range(300)])  # after 50 s
    assert np.std(final) == pytest.approx(math.radians(0.05) * math.sqrt(50.0), rel=0.15)


def test_zeroing_a_channel_keeps_the_others():
    a = NOISY.errors(200, 0.02, seed=3)
    b = SensorModel(tilt_bias_deg=0.7, tilt_drift_deg_per_sqrt_s=0.02, tilt_noise_deg=0.1, rate_noise_deg_s=0.0,
                    rw_noise_rad_s=0.05, wheel_noise_rad_s=0.05, delay_steps=(2, 1, 0, 3)).errors(200, 0.02, seed=3)
    np.testing.assert_array_equal(a[:, [0, 2, 3]], b[:, [0, 2, 3]])
    np.testing.assert_array_equal(b[:, 1], 0.0)


def test_delay_shifts_by_its_number_of_periods(rng):
    z = rng.normal(size=(50, 7))
    y = measure(SensorModel(delay_steps=(3, 1, 0, 2)), z, np.zeros((50, 4)))
    yt = true_outputs(z)
    np.testing.assert_array_equal(y[3:, 0], yt[:-3, 0])
    np.testing.assert_array_equal(y[1:, 1], yt[:-1, 1])
    np.testing.assert_array_equal(y[:, 2], yt[:, 2])
    np.testing.assert_array_equal(y[2:, 3], yt[:-2, 3])
    np.testing.assert_array_equal(y[:3, 0], yt[0, 0])  # holds the first sample before it


def test_invalid_sensor_values_are_rejected():
    with pytest.raises(ValueError):
        SensorModel(delay_steps=(1, 1, 0))
    with pytest.raises(ValueError):
        SensorModel(tilt_noise_deg=-1.0)


@pytest.fixture(scope="module")
def rig_setup():
    p = resolve("geared")
    return p, get_surface("rig"), design_rig_controller(RW_AUGMENTED, p)


def test_compiled_loop_measures_what_the_reference_says(rig_setup):
    """The delay line and the error input of the compiled loop equal :func:`measure` on its own trajectory."""
    p, rig, d = rig_setup
    run = simulate_sampled(p, rig, d.gain, initial_state(2.0), NOISY, 11, LoopConfig(duration_s=4.0))
    ref = measure(NOISY, run.result.z, run.errors)
    np.testing.assert_allclose(run.measured[:-1], ref[:-1], rtol=0, atol=1e-12)
    # the integrator integrates the measured RW speed (forward Euler)
    np.testing.assert_allclose(run.xi[1:], np.cumsum(run.measured[:-1, 2]) * 0.02, atol=1e-12)
    # the controller output is the gain on [y; xi]
    np.testing.assert_allclose(run.u_demanded[:-1], (d.gain @ np.column_stack([run.measured, run.xi])[:-1].T).T, atol=1e-9)


def test_same_seed_same_run_different_seed_different_run(rig_setup):
    p, rig, d = rig_setup
    cfg = LoopConfig(duration_s=3.0)
    a = simulate_sampled(p, rig, d.gain, initial_state(2.0), NOISY, 1, cfg).result.z
    b = simulate_sampled(p, rig, d.gain, initial_state(2.0), NOISY, 1, cfg).result.z
    c = simulate_sampled(p, rig, d.gain, initial_state(2.0), NOISY, 2, cfg).result.z
    np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(a - c)) > 1e-6


def test_bias_makes_the_reduced_controller_hold_a_spinning_rw(rig_setup):
    """A tilt bias b: the reduced controller balances the true robot (theta -> 0), its RW settles at the
    speed where the current -K_theta b - K_omega omega balances the RW friction; with no bias, at rest."""
    p, rig, _ = rig_setup
    d = design_rig_controller(RW_REDUCED, p)
    cfg = LoopConfig(duration_s=40.0)
    for bias in (0.0, 1.0):
        run = simulate_sampled(p, rig, d.gain, initial_state(1.0), SensorModel(tilt_bias_deg=bias), 0, cfg)
        z = run.result.z[-1]
        assert z[THETA] == pytest.approx(0.0, abs=1e-6)
        g = d.gain[1]
        omega_eq = g[0] * math.radians(bias) / (p.b_rw / p.k_rw - g[2])
        assert z[6] == pytest.approx(omega_eq, abs=1e-3 + 1e-3 * abs(omega_eq))
        if bias:
            assert abs(omega_eq) > 1.0


def test_delay_lengthens_the_loop_oscillation_and_destabilises_it(rig_setup):
    p, rig, d = rig_setup
    modes = [loop_modes(p, rig, d.gain, (k, k, 0, 0)) for k in (1, 2, 3)]
    periods = [m.period_s for m in modes]
    assert periods[0] < periods[1] < periods[2]
    assert modes[0].stable and not modes[2].stable


def test_ideal_sensor_has_no_error():
    np.testing.assert_array_equal(IDEAL.errors(10, 0.02, 0), 0.0)


def test_compiled_loop_equals_the_library_simulator_with_ideal_sensors(rig_setup):
    """No errors, no delay, no integrator: the 50 Hz loop is u = G z, which :func:`twr.simulate.simulate`
    runs with its own compiled closed loop; the two trajectories agree to round-off."""
    from twr.controller import LinearStateFeedback
    from twr.sensors import MEASURED
    from twr.simulate import SimConfig, simulate

    p, rig, _ = rig_setup
    d = design_rig_controller(RW_REDUCED, p)
    G7 = np.zeros((2, 7))
    G7[:, list(MEASURED)] = d.gain[:, :4]
    ref = simulate(p, rig, LinearStateFeedback("reduced", G7), initial_state(4.0),
                   SimConfig(duration_s=6.0, control_rate_hz=50.0, substeps=8))
    run = simulate_sampled(p, rig, d.gain, initial_state(4.0), IDEAL, 0, LoopConfig(duration_s=6.0))
    np.testing.assert_allclose(run.result.z, ref.z, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(run.result.T_R, ref.T_R, rtol=1e-9, atol=1e-9)
