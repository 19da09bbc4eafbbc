"""Invariant ellipsoids: no-saturation tilt and the Hu-Lin saturation-aware estimate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twr.interpretation import resolve
from twr.lqr import design, tuned_weights
from twr.robust.ellipsoid import _saturated_loop, no_saturation_ellipsoid, saturation_aware
from twr.robust.uncertainty import ICE_SLOPE, TractionFamily, closed_loop_family
from twr.robust.verify import check_lyapunov
from twr.simulate import SimConfig, simulate
from twr.state import initial_state
from twr.surfaces import linear_traction_surface


def scalar_like() -> TractionFamily:
    """x' = -x + u with u = -g x saturated at 1 on a 2-state decoupled system.

    The state is [y, theta] with theta' = -theta + u, u = -theta (g = 1):
    the closed loop is theta' = -2 theta, and |u| = |theta| <= 1 on the
    ellipsoid. Without saturation the largest certified 'tilt' (theta0) is
    exactly 1: the ellipsoid must fit within |theta| <= 1 and contain theta0.
    """
    A0 = np.diag([-1.0, -2.0])
    G = np.array([[0.0, -1.0], [0.0, 0.0]])
    return TractionFamily.from_matrices(A0, [-1.0, 0.0], [1.0, 0.0], "decoupled", G=G, u_max=(1.0, 1.0))


def test_no_saturation_tilt_known_answer() -> None:
    e = no_saturation_ellipsoid(scalar_like(), 0.0, math.inf)
    assert e.ok
    assert e.value == pytest.approx(math.degrees(1.0), rel=1e-4)


@pytest.fixture(scope="module")
def rw():
    p = resolve("geared")
    G = design("reaction_wheel", p, tuned_weights("geared", "reaction_wheel")).plant_gain
    return p, G, closed_loop_family(p, G, "reaction_wheel")


def test_saturated_loop_is_the_linear_loop_when_unsaturated(rw) -> None:
    _, _, fam = rw
    for k in (0.0, ICE_SLOPE):
        Ap, B, G, _ = _saturated_loop(fam, k)
        assert np.allclose(Ap + B @ G, fam.A(k), atol=1e-9 * np.abs(fam.A(k)).max())
    Ap, B, G, _ = _saturated_loop(fam, math.inf)
    assert np.allclose(Ap + B @ G, fam.A_inf(), atol=1e-9 * np.abs(fam.A_inf()).max())


def test_saturation_aware_exceeds_no_saturation_and_is_verified(rw) -> None:
    _, _, fam = rw
    plain = no_saturation_ellipsoid(fam, ICE_SLOPE, ICE_SLOPE)
    sat = saturation_aware(fam, ICE_SLOPE)
    assert plain.ok and sat.ok
    assert sat.value > 2.0 * plain.value  # letting the current saturate certifies far larger tilts


def test_saturation_aware_is_not_beaten_by_simulation(rw) -> None:
    """The certified tilt recovers in the nonlinear simulation on the same (linear-traction) surface."""
    p, G, fam = rw
    sat = saturation_aware(fam, ICE_SLOPE)
    from twr.controller import LinearStateFeedback

    r = simulate(p, linear_traction_surface(ICE_SLOPE), LinearStateFeedback("rw", G), initial_state(0.97 * sat.value),
                 SimConfig(duration_s=6.0))
    assert not r.fell and abs(r.theta_deg[-1]) < 1.0


def test_perturbed_auxiliary_gain_is_rejected(rw) -> None:
    _, _, fam = rw
    sat = saturation_aware(fam, ICE_SLOPE)
    Ap, B, G, _ = _saturated_loop(fam, ICE_SLOPE)
    P, H = sat.matrices["P"], sat.matrices["H"]
    assert check_lyapunov(Ap + B @ H, P).ok
    assert not check_lyapunov(Ap + B @ (-H), P).ok  # the wrong sign destabilises the D = 0 vertex
