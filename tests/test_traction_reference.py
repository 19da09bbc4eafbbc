"""Velocity commands (twr.reference): exact integrals, an equilibrium reference, the wrapper."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from twr.controller import LinearStateFeedback
from twr.dynamics import state_derivative
from twr.interpretation import resolve
from twr.lqr import design, tuned_weights
from twr.reference import ProfileError, Reference, ReferenceTracking, VelocityProfile
from twr.simulate import SimConfig, simulate
from twr.state import PHI_DOT, THETA, X_DOT, X, initial_state
from twr.surfaces import get_surface

P = resolve("geared")


@pytest.mark.parametrize("prof", [
    VelocityProfile.step(0.3, 1.0), VelocityProfile.ramp(-0.4, 0.5, 2.5),
    VelocityProfile.drive_then_stop(0.4, 1.0, 2.0, 3.0),
    VelocityProfile("knots", (0.5, 1.0, 1.0, 3.0), (0.1, 0.2, -0.1, 0.3)),
])
def test_position_is_the_exact_integral_of_velocity(prof):
    for t in (0.0, 0.3, 1.0, 1.7, 2.6, 4.0, 9.0):
        ref, _ = quad(prof.velocity, 0.0, t, points=[x for x in prof.times if x < t] or None, limit=200)
        assert prof.position(t) == pytest.approx(ref, abs=1e-9)
    assert prof.velocity(100.0) == prof.speeds[-1]


def test_drive_then_stop_shape():
    prof = VelocityProfile.drive_then_stop(0.4, 1.0, 2.0, 3.0)
    assert prof.velocity(0.5) == 0.0 and prof.velocity(2.0) == pytest.approx(0.2)
    assert prof.velocity(4.0) == pytest.approx(0.4) and prof.velocity(8.5) == 0.0
    assert prof.acceleration(2.0) == pytest.approx(0.2) and prof.acceleration(7.0) == pytest.approx(-0.2)
    assert prof.position(10.0) == pytest.approx(0.4 * 3.0 + 0.4 * 2.0)


@pytest.mark.parametrize("times, speeds, match", [
    ((0.0, 1.0), (0.0,), "as many speeds"),
    ((1.0, 0.5), (0.0, 1.0), "non-decreasing"),
    ((-1.0,), (0.0,), ">= 0"),
    ((0.0, float("nan")), (0.0, 1.0), "finite"),
])
def test_malformed_profile_is_rejected(times, speeds, match):
    with pytest.raises(ProfileError, match=match):
        VelocityProfile("bad", times, speeds)


@pytest.mark.parametrize("surface", ["no_slip", "ice", "course_ice_strip", "frictionless"])
def test_reference_at_constant_speed_is_an_equilibrium_of_the_plant(surface):
    """Rolling at v_ref with u_ref: every acceleration vanishes (v_r = 0, so any surface)."""
    ref = Reference(VelocityProfile.step(0.35, 0.0), P)
    z, u = ref.state(2.0), ref.input(2.0)
    assert z[THETA] == 0.0 and z[X] == pytest.approx(0.7) and z[PHI_DOT] * P.r == pytest.approx(z[X_DOT])
    f = np.asarray(state_derivative(P, get_surface(surface), z, u)).ravel()
    assert np.allclose(f[3:], 0.0, atol=1e-12)
    assert f[0] == pytest.approx(0.35)


def test_reference_acceleration_lean_balances_the_body():
    """At constant commanded acceleration on no-slip the reference gives theta_dd ~ 0 and x_dd ~ a_ref."""
    ref = Reference(VelocityProfile.ramp(0.4, 0.0, 2.0), P)
    z, u = ref.state(1.0), ref.input(1.0)
    f = np.asarray(state_derivative(P, get_surface("no_slip"), z, u)).ravel()
    assert f[3] == pytest.approx(0.2, rel=0.02)  # x_dd = a_ref to the small-tilt approximation
    assert abs(f[4]) < 0.02 * abs(z[THETA]) * 100  # theta_dd small against the lean it holds (rad/s^2)


def test_zero_command_is_the_plain_regulator():
    G = design("reaction_wheel", P, tuned_weights("geared", "reaction_wheel")).plant_gain
    cfg = SimConfig(duration_s=2.0, control_rate_hz=50.0, substeps=20, compile=False)
    a = simulate(P, get_surface("ice"), ReferenceTracking("rw", G, Reference(VelocityProfile.hold(), P)),
                 initial_state(5.0), cfg)
    b = simulate(P, get_surface("ice"), LinearStateFeedback("rw", G), initial_state(5.0), cfg)
    assert np.allclose(a.z, b.z, atol=1e-12)


def test_tracking_follows_the_command_on_dry_ground():
    """The drive-only low-friction LQR at 50 Hz (the baseline chatters at 50 Hz on stiff ground: see the study)."""
    G = design("low_friction", P, tuned_weights("geared", "low_friction")).plant_gain
    prof = VelocityProfile.drive_then_stop(0.3, 0.5, 2.0, 3.0)
    ctrl = ReferenceTracking("low_friction", G, Reference(prof, P))
    res = simulate(P, get_surface("course_dry"), ctrl, np.zeros(7), SimConfig(duration_s=10.0, control_rate_hz=50.0,
                                                                                 substeps=20))
    assert not res.fell
    v_ref = np.array([prof.velocity(t) for t in res.t])
    assert np.sqrt(np.mean((res.z[:, X_DOT] - v_ref) ** 2)) < 0.05  # 1/6 of the commanded speed
    assert res.z[-1, X] == pytest.approx(prof.position(10.0), abs=0.05)
    assert ctrl.info()["v_ref"] == pytest.approx(prof.velocity(res.t[-2]))
