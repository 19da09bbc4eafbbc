r"""The Popov criterion: memoryless, time-invariant friction in a sector.

Write the traction as ``F = k1 y + psi(y)`` with ``y = c^T z`` and a
memoryless ``psi`` in the sector ``[0, Delta]``, ``Delta = k2 - k1``
(``[0, inf)`` for the no-slip end).  With the Lur'e-Postnikov function
``V = z^T P z + 2 q int_0^y psi``, ``q >= 0``, and the S-procedure on the
sector inequality ``psi (Delta y - psi) >= 0`` (``psi y >= 0`` if
``Delta = inf``), ``V_dot < 0`` for all ``(z, psi) != 0`` if

    [[A1^T P + P A1,  P b + q A1^T c + tau Delta c],
     [      *      ,  2 q c^T b - 2 tau           ]]  < 0        (A1 = A(k1))

(the ``-2 tau`` becomes ``0`` and ``tau Delta c`` becomes ``tau c`` for
``Delta = inf``).  With ``q = 0`` this is the circle criterion, so Popov
certifies at least the quadratic interval; ``q > 0`` makes the ``(2, 2)``
entry strictly negative (``c^T b < 0``), which lets the no-slip end be strict.
The certificate is valid for a fixed (time-invariant) friction curve only.
"""

from __future__ import annotations

import math

import cvxpy as cp
import numpy as np

from twr.robust.certificate import Certificate
from twr.robust.checks import check_negative, check_positive_definite
from twr.robust.lmi import solve, sym
from twr.robust.quadratic import COND_MAX
from twr.robust.uncertainty import TractionFamily

__all__ = ["popov", "popov_matrix", "to_plant_units", "verify_popov"]


def popov_matrix(
    A1: np.ndarray, b: np.ndarray, c: np.ndarray, P: np.ndarray, q: float, tau: float, delta: float
) -> np.ndarray:
    """The Popov block matrix (NumPy), ``delta = inf`` for the no-slip end."""
    n = A1.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A1.T @ P + P @ A1
    off = P @ b + q * A1.T @ c + (tau * c if math.isinf(delta) else tau * delta * c)
    M[:n, n] = off
    M[n, :n] = off
    M[n, n] = 2 * q * (c @ b) - (0.0 if math.isinf(delta) else 2 * tau)
    return M


def verify_popov(
    fam: TractionFamily, k1: float, k2: float, P: np.ndarray, q: float, tau: float
) -> tuple[bool, dict[str, float]]:
    """NumPy check of a Popov certificate on ``[k1, k2]`` in plant units (un-normalised ``b``, ``c``).

    The block matrix is checked after the congruence ``diag(I, 1/|b|)`` (which
    keeps its sign), so the relative margin is the one of the normalised
    design LMI: the multipliers stored by :func:`popov` re-verify here.
    """
    delta = math.inf if math.isinf(k2) else k2 - k1
    pd = check_positive_definite(P)
    M = popov_matrix(fam.A(k1), fam.b, fam.c, P, q, tau, delta)
    d = np.ones(fam.n + 1)
    d[-1] = 1.0 / np.linalg.norm(fam.b)
    neg = check_negative(d[:, None] * M * d[None, :])
    ok = pd.ok and neg.ok and q >= 0 and tau >= 0
    return bool(ok), {"P_pd": pd.margin, "popov_lmi": neg.margin, "q": float(q), "tau": float(tau)}


def to_plant_units(q_hat: float, tau_hat: float, nb: float, nc: float, infinite: bool) -> tuple[float, float]:
    """Multipliers of the normalised LMI (``b / |b|``, ``c / |c|``, ``Delta |b| |c|``) in plant units.

    The normalised matrix is ``diag(I, 1/|b|) M diag(I, 1/|b|)`` of the plant-unit
    one when ``q = q_hat |b| / |c|`` and ``tau = tau_hat |b|^2`` (``tau_hat |b| / |c|``
    for the no-slip end, whose sector term is ``tau c`` without ``Delta``).
    """
    return q_hat * nb / nc, tau_hat * (nb / nc if infinite else nb * nb)


def popov(fam: TractionFamily, k1: float, k2: float) -> Certificate:
    """Certify absolute stability on the sector ``[k1, k2]`` by the Popov criterion.

    A point sector (``k1 == k2``) has no nonlinearity left: it is a Lyapunov
    inequality at ``A(k1)`` (:func:`twr.robust.quadratic.quadratic_stability`).
    """
    if k1 == k2:
        from twr.robust.quadratic import quadratic_stability

        c = quadratic_stability(fam, k1, k1)
        return Certificate("popov", k1, k2, c.feasible, c.verified, c.matrices, solve=c.solve, checks=c.checks)
    n = fam.n
    A1 = fam.A(k1)
    sA = np.linalg.norm(A1, 2)
    nb, nc = np.linalg.norm(fam.b), np.linalg.norm(fam.c)
    bh, ch = fam.b / nb, fam.c / nc  # psi scaled by nb*nc: delta_hat = delta * nb * nc
    P = cp.Variable((n, n), symmetric=True)
    q = cp.Variable(nonneg=True)
    tau = cp.Variable(nonneg=True)
    t = cp.Variable()
    inf = math.isinf(k2)
    dh = None if inf else (k2 - k1) * nb * nc
    off = P @ bh + q * (A1.T @ ch) + (tau * ch if inf else tau * dh * ch)
    corner = 2 * q * float(ch @ bh) - (0 if inf else 2 * tau)
    M = cp.bmat(
        [
            [A1.T @ P + P @ A1, cp.reshape(off, (n, 1), order="F")],
            [cp.reshape(off, (1, n), order="F"), cp.reshape(corner, (1, 1), order="F")],
        ]
    )
    cons = [P >> np.eye(n), P << t * np.eye(n), t <= COND_MAX, sym(M) / sA << -np.eye(n + 1) * 1e-3, q <= 1e6 * sA]
    rec = solve(cp.Problem(cp.Minimize(t), cons))
    if not rec.solved or P.value is None:
        return Certificate("popov", k1, k2, False, False, solve=rec)
    Pv = 0.5 * (P.value + P.value.T)
    # stored in plant units, checked by the public verify_popov
    qv, tv = to_plant_units(max(float(q.value), 0.0), max(float(tau.value), 0.0), nb, nc, inf)
    ok, checks = verify_popov(fam, k1, k2, Pv, qv, tv)
    return Certificate(
        "popov", k1, k2, True, ok, {"P": Pv, "q": np.array(qv), "tau": np.array(tv)}, solve=rec, checks=checks
    )
