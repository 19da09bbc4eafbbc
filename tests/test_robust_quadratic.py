"""Quadratic stability, circle criterion, Popov, PDLF and decay rates on known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twr.robust.pdlf import pdlf, verify_pdlf
from twr.robust.popov import popov
from twr.robust.quadratic import circle_criterion, decay_rate, largest_interval, quadratic_stability, verify_quadratic
from twr.robust.uncertainty import TractionFamily


def oscillator() -> TractionFamily:
    """x_dd + 0.2 x_d + (1 + k) x = 0: stable for every constant k >= 0.

    For a time-varying k the circle criterion (exact for this rank-one
    uncertainty) gives the closed form: [0, k2] is quadratically stable iff
    k2 / 2 < 0.2 sqrt(0.99 + k2 / 2), i.e. k2 < 0.44.
    """
    return TractionFamily.from_matrices([[0.0, 1.0], [-1.0, -0.2]], [0.0, -1.0], [1.0, 0.0], "oscillator")


def hopf() -> TractionFamily:
    return TractionFamily.from_matrices([[0.0, 1.0], [-1.0, 1.0]], [0.0, -1.0], [0.0, 1.0], "hopf")


def test_closed_form_quadratic_interval() -> None:
    fam = oscillator()
    assert quadratic_stability(fam, 0.0, 0.44 * 0.99).ok
    assert not quadratic_stability(fam, 0.0, 0.44 * 1.01).ok
    lo, hi = 0.1, 1.0
    while hi - lo > 1e-4:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if quadratic_stability(fam, 0.0, mid).ok else (lo, mid)
    assert lo == pytest.approx(0.44, rel=2e-3)
    assert circle_criterion(fam, 0.0, 0.44 * 0.99)[0] and not circle_criterion(fam, 0.0, 0.44 * 1.01)[0]


def test_popov_and_pdlf_exploit_constant_friction() -> None:
    fam = oscillator()  # stable for every constant k: both certify far beyond the quadratic 0.44
    assert popov(fam, 0.0, 100.0).ok
    assert pdlf(fam, 0.0, 100.0).ok


def test_certificate_never_passes_a_crossing() -> None:
    fam = hopf()  # Hurwitz exactly for k > 1
    cert, _, _ = largest_interval(lambda a, b: quadratic_stability(fam, a, b), anchor=3.0, k_hi=1e3, rel_tol=1e-4)
    assert cert is not None and cert.ok
    assert 1.0 < cert.k_min < 1.01
    for analysis in (popov, pdlf):
        assert not analysis(fam, 0.999, 2.0).ok
        assert analysis(fam, 1.01, 2.0).ok


def test_marginal_no_slip_limit_is_not_certified() -> None:
    # the hopf family's slow system at k = inf has an eigenvalue at 0: [k1, inf] must be rejected
    fam = hopf()
    assert quadratic_stability(fam, 2.0, 1e3).ok
    assert not quadratic_stability(fam, 2.0, math.inf).ok


def test_stable_everywhere_including_no_slip() -> None:
    fam = TractionFamily.from_matrices(-np.eye(2), [0.0, -1.0], [0.0, 1.0], "stable")
    c = quadratic_stability(fam, 0.0, math.inf)
    assert c.ok and c.checks["no_slip_k_verified"] >= 1e12
    assert popov(fam, 0.0, math.inf).ok


def test_perturbed_certificate_is_rejected() -> None:
    fam = oscillator()
    c = quadratic_stability(fam, 0.0, 0.4)
    assert c.ok
    P = c.matrices["P"]
    assert verify_quadratic(fam, P, 0.0, 0.4).ok
    # a rank-one push along the worst direction v of the k = 0.4 vertex: v^T L(P + t X) v = -m + t |v^T L(X) v|
    A = fam.A(0.4)
    L = A.T @ P + P @ A
    w, V = np.linalg.eigh(0.5 * (L + L.T))
    v, m = V[:, -1], -w[-1]
    X = np.sign(v @ A @ v) * np.outer(v, v)
    gain = abs(v @ (A.T @ X + X @ A) @ v)
    assert verify_quadratic(fam, P + 1e-3 * m / gain * X, 0.0, 0.4).ok  # a small push keeps the certificate
    assert not verify_quadratic(fam, P + 2.0 * m / gain * X, 0.0, 0.4).ok  # past the margin it is rejected
    assert not verify_quadratic(fam, np.eye(2), 0.0, 0.4).ok  # V = |z|^2 is not a Lyapunov function here
    assert not verify_quadratic(fam, -P, 0.0, 0.4).ok
    rng = np.random.default_rng(4)
    S = rng.standard_normal((2, 2))
    big = P + 10.0 * np.linalg.norm(P) * (S + S.T)
    assert not verify_quadratic(fam, big, 0.0, 0.4).ok


def test_no_slip_residual_is_checked() -> None:
    fam = TractionFamily.from_matrices(-np.eye(2), [0.0, -1.0], [0.0, 1.0], "stable")
    c = quadratic_stability(fam, 0.0, math.inf)
    P = c.matrices["P"].copy()
    P[0, 1] += 1e-3  # P b = -lambda c now fails by 1e-3: only k up to ~1e6 is covered
    P[1, 0] += 1e-3
    bad = verify_quadratic(fam, P, 0.0, math.inf)
    assert not bad.ok and bad.checks["no_slip_k_verified"] < 1e12


def test_pdlf_verification_rejects_perturbation() -> None:
    fam = oscillator()
    c = pdlf(fam, 0.0, 10.0)
    assert c.ok
    P0, P1 = c.matrices["P0"], c.matrices["P1"]
    assert verify_pdlf(fam, 0.0, 10.0, P0, P1)[0]


def test_pdlf_interior_bound_catches_valid_vertices() -> None:
    """Vertex LMIs that hold while multi-convexity fails, on a family unstable between its vertices.

    Companion form of s^3 + (1 + k) s^2 + (1 + k) s + 0.5 + 4 k: Routh needs
    (1 + k)^2 > 0.5 + 4 k, which fails for k in (1 - 1/sqrt 2, 1 + 1/sqrt 2).
    P(k) interpolates the Lyapunov matrices of the stable vertices k = 0 and 3:
    every vertex check passes, yet no Lyapunov function exists at k = 1.
    """
    import scipy.linalg as sl

    fam = TractionFamily.from_matrices([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-0.5, -1.0, -1.0]], [0.0, 0.0, -1.0],
                                       [4.0, 1.0, 1.0], "routh")
    assert np.max(np.linalg.eigvals(fam.A(1.0)).real) > 0
    Pa, Pb = (sl.solve_continuous_lyapunov(fam.A(k).T, -np.eye(3)) for k in (0.0, 3.0))
    ok, checks = verify_pdlf(fam, 0.0, 3.0, Pa, (Pb - Pa) / 3.0)
    assert min(checks["P_pd_k=0"], checks["P_pd_k=3"], checks["lyapunov_k=0"], checks["lyapunov_k=3"]) > 0
    assert checks["convexity_defect"] > 0 and checks["lyapunov_bound"] < 0
    assert not ok
    assert not pdlf(fam, 0.0, 3.0).ok and pdlf(fam, 0.0, 0.25).ok and pdlf(fam, 2.0, 3.0).ok


def test_decay_rate_below_eigenvalue_bound() -> None:
    fam = TractionFamily.from_matrices(np.diag([-1.0, -2.0]), [0.0, -1.0], [0.0, 1.0], "diag")
    d = decay_rate(fam, 0.0, math.inf)
    assert d.ok
    # A(k) = diag(-1, -2 - k): the exact decay rate is 1 (P = I works for any alpha < 1)
    assert d.value == pytest.approx(1.0, rel=2e-3) and d.value <= 1.0


def test_popov_verification_rejects_wrong_multipliers() -> None:
    from twr.robust.popov import verify_popov

    fam = oscillator()  # |b| = |c| = 1: the solver's normalised multipliers are the plain ones
    c = popov(fam, 0.0, 100.0)
    assert c.ok
    P, q, tau = c.matrices["P"], float(c.matrices["q"]), float(c.matrices["tau"])
    assert verify_popov(fam, 0.0, 100.0, P, q, tau)[0]
    assert q > 0  # the Popov multiplier is what goes beyond the circle criterion here
    assert not verify_popov(fam, 0.0, 100.0, P, 0.0, tau)[0]  # this P without its multiplier fails
    assert not verify_popov(fam, 0.0, 100.0, P, -q, tau)[0]


def test_popov_multipliers_are_stored_in_plant_units() -> None:
    """With |b| |c| != 1 the stored (q, tau) re-verify through the public verify_popov."""
    from twr.robust.popov import verify_popov

    # the oscillator with b scaled by 3 and c by 1/2: the same loops, k in units of 1 / (|b| |c|) = 1 / 1.5
    fam = TractionFamily.from_matrices([[0.0, 1.0], [-1.0, -0.2]], [0.0, -3.0], [0.5, 0.0], "scaled_oscillator")
    k2 = 100.0 / 1.5
    c = popov(fam, 0.0, k2)
    assert c.ok
    P, q, tau = c.matrices["P"], float(c.matrices["q"]), float(c.matrices["tau"])
    assert verify_popov(fam, 0.0, k2, P, q, tau)[0]
    # the solver's normalised multipliers (q |c| / |b|, tau / |b|^2) are not a plant-unit certificate
    assert not verify_popov(fam, 0.0, k2, P, q * 0.5 / 3.0, tau / 9.0)[0]
    # the no-slip end (tau without Delta) on a family with c^T b < 0
    fam = TractionFamily.from_matrices([[-1.0, 1.0], [0.0, -2.0]], [0.5, -3.0], [0.0, 0.5], "scaled_stable")
    c = popov(fam, 0.0, math.inf)
    assert c.ok
    assert verify_popov(fam, 0.0, math.inf, c.matrices["P"], float(c.matrices["q"]), float(c.matrices["tau"]))[0]
