"""Linearisation and the LQR designs of Sec. 3."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from twr.dynamics import state_derivative
from twr.interpretation import resolve
from twr.linearize import linearize
from twr.lqr import CONTROLLERS, LQRWeights, design, design_lqr, design_model, tuned_weights
from twr.state import N_STATES, OMEGA, PHI, THETA_DOT, X_DOT, X
from twr.surfaces import get_surface


@pytest.mark.parametrize("surface", ["no_slip", "ice", "frictionless", "ice_magic_formula", "ice_coulomb"])
def test_linearisation_matches_finite_differences(plant, surface):
    surf = get_surface(surface)
    lin = linearize(plant, surf)
    f0 = np.asarray(state_derivative(plant, surf, np.zeros(N_STATES), np.zeros(2)), float).ravel()
    assert np.allclose(f0, 0)  # upright rest is an equilibrium
    h = 1e-6
    A_fd = np.column_stack(
        [
            (
                np.asarray(state_derivative(plant, surf, h * e, np.zeros(2)), float).ravel()
                - np.asarray(state_derivative(plant, surf, -h * e, np.zeros(2)), float).ravel()
            )
            / (2 * h)
            for e in np.eye(N_STATES)
        ]
    )
    B_fd = np.column_stack(
        [
            (
                np.asarray(state_derivative(plant, surf, np.zeros(N_STATES), h * e), float).ravel()
                - np.asarray(state_derivative(plant, surf, np.zeros(N_STATES), -h * e), float).ravel()
            )
            / (2 * h)
            for e in np.eye(2)
        ]
    )
    # rtol 1e-5: Eq. 2 is sign(v) g(|v|) with g'' != 0, so central differences at v = 0 carry an O(h) error
    np.testing.assert_allclose(lin.A, A_fd, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(lin.B, B_fd, rtol=1e-5, atol=1e-6)


def test_frictionless_body_pole(plant):
    """Without gear losses, at mu = 0 the body's unstable pole is sqrt(a g m_T / (m_T I_O - a^2))."""
    plant = dataclasses.replace(plant, b_drive=0.0, b_rw=0.0)
    A, _, _ = design_model(CONTROLLERS["low_friction"], plant)
    lam = np.sqrt(plant.a * plant.g * plant.m_T / (plant.m_T * plant.I_O - plant.a**2))
    assert np.max(np.linalg.eigvals(A).real) == pytest.approx(lam, rel=1e-3)


def test_lqr_on_a_scalar_integrator():
    """dx/dt = u, cost q x^2 + r u^2: K = sqrt(q/r), S = sqrt(q r), pole -sqrt(q/r)."""
    K, S, E = design_lqr(np.zeros((1, 1)), np.ones((1, 1)), np.array([[4.0]]), np.array([[1.0]]))
    assert K[0, 0] == pytest.approx(2.0) and S[0, 0] == pytest.approx(2.0) and E[0] == pytest.approx(-2.0)


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_reduced_design_model_is_exact(plant, name, rng):
    """C A z = A_c C z on the subspace where the reduction holds (any x, phi shift; zero momentum for slip)."""
    spec = CONTROLLERS[name]
    lin = linearize(plant, get_surface(spec.design_surface))
    A_c, B_c, C = design_model(spec, plant)
    V = spec.embedding(plant)
    np.testing.assert_allclose(C @ V, np.eye(C.shape[0]), atol=1e-14)
    for _ in range(5):
        z = V @ rng.normal(size=C.shape[0])
        shift = rng.normal()
        z[X] += shift * plant.r  # translation invariance: moving the robot changes nothing
        z[PHI] += shift
        if spec.uses_rw is False and plant.friction_speed == "relative":
            assert z[OMEGA] == pytest.approx(z[THETA_DOT])
        np.testing.assert_allclose(C @ lin.A @ z, A_c @ C @ z, rtol=1e-10, atol=1e-10)
    if spec.design_surface == "frictionless":
        assert V[X_DOT] @ np.ones(C.shape[0]) == pytest.approx(
            -plant.a / plant.m_T * V[THETA_DOT] @ np.ones(C.shape[0])
        )


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_designs_are_stabilising_on_their_design_model(name):
    for conf in ("geared", "literal"):
        d = design(name, resolve(conf), tuned_weights(conf, name))
        assert np.all(np.linalg.eigvals(d.A - d.B @ d.K).real < 0)
        np.testing.assert_allclose(
            np.sort_complex(np.linalg.eigvals(d.A - d.B @ d.K)), np.sort_complex(d.poles), rtol=1e-6
        )
        G = d.plant_gain
        assert G.shape == (2, N_STATES)
        if not d.spec.uses_rw:
            assert np.all(G[1] == 0)  # no RW current


def test_wrong_number_of_weights():
    with pytest.raises(ValueError, match="needs 4 state weights"):
        design("baseline", resolve("geared"), LQRWeights((1.0, 1.0), (1.0,)))
    with pytest.raises(ValueError, match="input weights"):
        LQRWeights((1.0,), (0.0,))
    with pytest.raises(KeyError, match="unknown controller"):
        design("pid", resolve("geared"), LQRWeights((1.0,), (1.0,)))


# --------------------------------------------------------------------------- #
# integral action (python-control) and the rig designs                         #
# --------------------------------------------------------------------------- #


def test_integral_action_is_the_augmented_lqr(plant):
    """design() with integral_of = python-control's integral_action equals an LQR on the augmented model built by
    hand (d/dt int omega = omega), and its poles are those of the augmented closed loop."""
    import control

    from twr.rig.designs import DEFAULT_WEIGHTS, RIG_CONTROLLERS, RW_AUGMENTED

    d = design(RIG_CONTROLLERS[RW_AUGMENTED], plant, DEFAULT_WEIGHTS[RW_AUGMENTED])
    A, B, _ = design_model(RIG_CONTROLLERS[RW_AUGMENTED], plant)
    Aa = np.block([[A, np.zeros((3, 1))], [np.array([[0.0, 0.0, 1.0]]), np.zeros((1, 1))]])
    Ba = np.vstack([B, np.zeros((1, 1))])
    K, _, _ = control.lqr(Aa, Ba, np.diag(DEFAULT_WEIGHTS[RW_AUGMENTED].q), np.diag(DEFAULT_WEIGHTS[RW_AUGMENTED].r))
    np.testing.assert_allclose(d.K, K, rtol=1e-12)
    np.testing.assert_allclose(d.A, Aa)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(d.A - d.B @ d.K)), np.sort_complex(d.poles), rtol=1e-6)
    assert np.all(d.poles.real < 0) and d.state_names[-1] == "int_omega"


def test_feedback_with_integral_action_is_a_forward_euler_linear_controller(plant):
    from twr.controller import LinearController, LinearStateFeedback
    from twr.rig.designs import RW_AUGMENTED, RW_REDUCED, design_rig_controller

    d = design_rig_controller(RW_AUGMENTED, plant)
    with pytest.raises(ValueError, match="dt"):
        d.feedback()
    c = d.feedback(0.02)
    assert isinstance(c, LinearController) and c.dt == 0.02
    np.testing.assert_array_equal(c.A, [[1.0]])
    e = np.zeros(N_STATES)
    e[OMEGA] = 0.02
    np.testing.assert_array_equal(c.B, e[None, :])  # xi[k+1] = xi[k] + dt y_omega[k]
    np.testing.assert_array_equal(c.D, d.plant_gain)
    np.testing.assert_array_equal(c.C, d.integral_gain)
    # the controller integrates: three calls with omega = 1 give u = G y + G_int * (0, 0.02, 0.04)
    c.reset()
    y = np.zeros(N_STATES)
    y[OMEGA] = 1.0
    us = [c(0.0, y) for _ in range(3)]
    np.testing.assert_allclose(
        [u[1] for u in us], [d.plant_gain[1] @ y + d.integral_gain[1, 0] * xi for xi in (0.0, 0.02, 0.04)], rtol=1e-12
    )
    c.reset()
    np.testing.assert_allclose(c(0.0, y), us[0])
    assert isinstance(design_rig_controller(RW_REDUCED, plant).feedback(), LinearStateFeedback)


def test_rig_specs_are_known_to_design_and_bad_integral_is_rejected(plant):
    from twr.lqr import ControllerSpec, get_controller_spec
    from twr.rig.designs import RIG_CONTROLLERS

    assert get_controller_spec(RIG_CONTROLLERS["rw_augmented"]).integral_of == ("omega",)
    with pytest.raises(KeyError, match="baseline"):
        get_controller_spec("nope")
    with pytest.raises(ValueError, match="integral_of"):
        ControllerSpec(
            "bad", "bad", ("a",), "rig", ("u",), lambda p: None, lambda p: None, np.eye(2)[:, :1], integral_of=("b",)
        )
    with pytest.raises(ValueError, match="needs 4 state weights"):
        design(RIG_CONTROLLERS["rw_augmented"], plant, LQRWeights((1.0, 1.0, 1.0), (1.0,)))
