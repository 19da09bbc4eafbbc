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


def unstable_scalar() -> TractionFamily:
    """theta' = theta + u, u = sat(-2 theta) with |u| <= 1, next to a stable y' = -y.

    Known answers: no saturation on the ellipsoid needs |2 theta| <= 1, so the
    no-saturation tilt is 0.5 rad.  Hu-Lin needs an auxiliary h with 1 + h < 0
    and |h| theta0 <= 1, so its supremum is 1 rad (the true region of
    attraction, |theta| < 2, is larger: the criterion is conservative).
    """
    B = np.array([[0.0, 0.0], [1.0, 0.0]])
    G = np.array([[0.0, -2.0], [0.0, 0.0]])
    A_open = np.diag([-1.0, 1.0])
    return TractionFamily.from_matrices(A_open + B @ G, [-1.0, 0.0], [1.0, 0.0], "unstable_scalar", G=G, u_max=(1.0, 1.0), B=B)


def test_known_answers_with_and_without_saturation() -> None:
    fam = unstable_scalar()
    plain = no_saturation_ellipsoid(fam, 0.0, 0.0)
    assert plain.ok and plain.value == pytest.approx(math.degrees(0.5), rel=1e-4)
    sat = saturation_aware(fam, 0.0)
    assert sat.ok
    assert 0.95 * math.degrees(1.0) < sat.value <= math.degrees(1.0) * (1 + 1e-6)
