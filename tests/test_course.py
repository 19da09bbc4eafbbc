"""Courses (twr.course): position-dependent traction, registered as surfaces."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from twr.course import COURSES, DRY, Course
from twr.dynamics import state_derivative, traction
from twr.friction import ICE, Frictionless
from twr.interpretation import resolve
from twr.linearize import linearize
from twr.lqr import design, tuned_weights
from twr.params import ParameterError
from twr.simulate import SimConfig, simulate
from twr.state import N_STATES, PHI_DOT, X_DOT, X, initial_state
from twr.surfaces import ICE_SURFACE, Surface, get_surface, linear_traction_surface

P = resolve("geared")
CFG = SimConfig(duration_s=3.0, control_rate_hz=50.0, substeps=20)


def _rw():
    return design("reaction_wheel", P, tuned_weights("geared", "reaction_wheel")).feedback()


def test_courses_are_registered_surfaces():
    for name in COURSES:
        s = get_surface(name)
        assert s.model == "slip" and s.friction is COURSES[name]


def test_single_segment_course_equals_the_constant_surface():
    """course_dry has no transition: same trajectory as the constant dry law, to rounding."""
    const = Surface("dry_const", "slip", DRY)
    z0 = initial_state(5.0)
    a = simulate(P, get_surface("course_dry"), _rw(), z0, CFG)
    b = simulate(P, const, _rw(), z0, CFG)
    assert np.allclose(a.z, b.z, rtol=0, atol=1e-12)
    assert np.allclose(a.mu, b.mu, rtol=0, atol=1e-12)


def test_inside_a_segment_the_course_is_that_segment_law():
    """Around x = 2 m (about 21 length scales from either boundary) the strip course is the ice law."""
    course = get_surface("course_ice_strip")
    rng = np.random.default_rng(0)
    for _ in range(20):
        z = rng.normal(size=N_STATES) * 0.3
        z[X] = 2.0 + rng.uniform(-0.05, 0.05)
        u = rng.uniform(-5, 5, size=2)
        f_course, f_ice = state_derivative(P, course, z, u), state_derivative(P, ICE_SURFACE, z, u)
        assert np.allclose(f_course, f_ice, rtol=1e-7, atol=1e-6)
    z_eq = np.zeros(N_STATES)
    z_eq[X] = 2.0
    lc, li = linearize(P, course, z_eq), linearize(P, ICE_SURFACE, z_eq)
    assert np.allclose(lc.A, li.A, atol=1e-7) and np.allclose(lc.B, li.B, atol=1e-7)
    # anywhere (also mid-transition) the linearisation is that of mu = k v_r with the course's local slope
    for x in (0.9, 1.0, 2.9, 3.5, 4.05):
        z_eq[X] = x
        ref = linearize(P, linear_traction_surface(course.friction.slope_at(x)), z_eq)
        assert np.allclose(linearize(P, course, z_eq).A, ref.A, rtol=1e-9, atol=1e-9)


def test_constant_surfaces_are_unchanged_by_the_traction_helper():
    z = np.array([0.3, 0.1, 2.0, 0.4, -0.2, 3.0, 1.0])
    v_r = P.r * z[PHI_DOT] - z[X_DOT]
    assert traction(P, ICE_SURFACE, z) == ICE(v_r)


def test_weights_are_a_smooth_partition_of_unity():
    course = COURSES["course_ice_strip"]
    x = np.linspace(-2, 7, 2001)
    w = np.array(course.weights(x))
    assert np.all(w >= -1e-15)
    assert np.allclose(w.sum(axis=0), 1.0, atol=1e-12)
    # 10 % -> 90 % over the stated transition length around each boundary
    for j, xs in enumerate(course.starts):
        for frac, dx in ((0.1, -0.5), (0.9, 0.5)):
            nxt = float(np.sum(course.weights(xs + dx * course.transition_m)[j + 1:]))
            assert nxt == pytest.approx(frac, abs=1e-9)


def test_mu_is_smooth_in_x_with_the_logistic_bound_on_its_derivative():
    """d mu / dx (CasADi AD) never exceeds |mu_next - mu_prev| / (4 ell) at one transition."""
    course = Course("two", (DRY, Frictionless()), (1.0,), transition_m=0.2)
    xs, vs = ca.SX.sym("x"), ca.SX.sym("v")
    dmu = ca.Function("dmu", [vs, xs], [ca.jacobian(course.at_position(vs, xs), xs)])
    x = np.linspace(0.0, 2.0, 4001)
    for v in (0.05, 0.3, 1.0):
        d = np.abs(np.asarray(dmu(v, x)).ravel())
        bound = abs(float(DRY(v))) / (4 * course.scale_m)
        assert d.max() <= bound * (1 + 1e-9)
        assert d.max() >= 0.99 * bound  # and it is reached at the boundary: the transition is as sharp as stated
        assert np.all(np.isfinite(d))


@pytest.mark.slow
def test_rk4_error_across_a_transition_is_small():
    """Drive from dry onto ice at about 0.5 m/s: the 1 ms RK4 step agrees with a 4x finer step."""
    z0 = np.zeros(N_STATES)
    z0[X], z0[X_DOT], z0[PHI_DOT] = 0.6, 0.5, 0.5 / P.r
    ctrl = design("low_friction", P, tuned_weights("geared", "low_friction")).feedback()  # keeps the wheel speed
    surface = get_surface("course_ice_patch")
    cfg = SimConfig(duration_s=2.0, control_rate_hz=50.0, substeps=20)
    coarse = simulate(P, surface, ctrl, z0, cfg)
    fine = simulate(P, surface, ctrl, z0, SimConfig(duration_s=2.0, control_rate_hz=50.0, substeps=80))
    assert not coarse.fell
    assert coarse.z[0, X] < 1.0 - 0.2 < 1.0 + 0.2 < coarse.z[-1, X]  # the whole transition is crossed
    assert np.ptp(coarse.mu) > 0.01  # and the traction changes along the way
    err = np.abs(coarse.z - fine.z).max(axis=0)
    assert err.max() < 1e-6, err


@pytest.mark.parametrize("kwargs, match", [
    ({"laws": (DRY, ICE), "starts": ()}, "need 1 starts"),
    ({"laws": (DRY, ICE, DRY), "starts": (2.0, 1.0)}, "increasing"),
    ({"laws": (DRY, ICE), "starts": (1.0,), "transition_m": 0.0}, "transition_m"),
    ({"laws": (DRY, ICE, DRY), "starts": (1.0, 1.1)}, "shorter than two transition"),
])
def test_malformed_course_is_rejected(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        Course("bad", **kwargs)


def test_course_without_position_names_the_problem():
    with pytest.raises(TypeError, match="at_position"):
        COURSES["course_ice_strip"](0.1)
    assert math.isclose(COURSES["course_ice_strip"].slope_at(2.0), ICE.slope_at_zero, rel_tol=1e-7)
