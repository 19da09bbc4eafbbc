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
from twr.robust.lmi import solve, sym
from twr.robust.quadratic import COND_MAX
from twr.robust.uncertainty import TractionFamily
from twr.robust.verify import check_negative, check_positive_definite

__all__ = ["popov", "popov_matrix", "verify_popov"]


def popov_matrix(A1: np.ndarray, b: np.ndarray, c: np.ndarray, P: np.ndarray, q: float, tau: float, delta: float) -> np.ndarray:
    """The Popov block matrix (NumPy), ``delta = inf`` for the no-slip end."""
    n = A1.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A1.T @ P + P @ A1
    off = P @ b + q * A1.T @ c + (tau * c if math.isinf(delta) else tau * delta * c)
    M[:n, n] = off
    M[n, :n] = off
    M[n, n] = 2 * q * (c @ b) - (0.0 if math.isinf(delta) else 2 * tau)
    return M


def verify_popov(fam: TractionFamily, k1: float, k2: float, P: np.ndarray, q: float, tau: float) -> tuple[bool, dict[str, float]]:
    """NumPy check of a Popov certificate on ``[k1, k2]`` (un-normalised ``b``, ``c``)."""
    delta = math.inf if math.isinf(k2) else k2 - k1
    pd = check_positive_definite(P)
    neg = check_negative(popov_matrix(fam.A(k1), fam.b, fam.c, P, q, tau, delta))
    ok = pd.ok and neg.ok and q >= 0 and tau >= 0
    return bool(ok), {"P_pd": pd.margin, "popov_lmi": neg.margin, "q": float(q), "tau": float(tau)}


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
    M = cp.bmat([[A1.T @ P + P @ A1, cp.reshape(off, (n, 1), order="F")],
                 [cp.reshape(off, (1, n), order="F"), cp.reshape(corner, (1, 1), order="F")]])
    cons = [P >> np.eye(n), P << t * np.eye(n), t <= COND_MAX, sym(M) / sA << -np.eye(n + 1) * 1e-3, q <= 1e6 * sA]
    rec = solve(cp.Problem(cp.Minimize(t), cons))
    if not rec.solved or P.value is None:
        return Certificate("popov", k1, k2, False, False, solve=rec)
    Pv = 0.5 * (P.value + P.value.T)
    # undo the normalisation: psi_hat = nb nc psi  =>  q = q_hat / (nb nc)... kept in normalised units
    ok, checks = _verify_normalised(A1, bh, ch, Pv, float(q.value), float(tau.value), math.inf if inf else dh)
    return Certificate("popov", k1, k2, True, ok, {"P": Pv, "q": np.array(float(q.value)), "tau": np.array(float(tau.value))},
                       solve=rec, checks=checks)


def _verify_normalised(A1: np.ndarray, bh: np.ndarray, ch: np.ndarray, P: np.ndarray, q: float, tau: float,
                       delta_hat: float) -> tuple[bool, dict[str, float]]:
    pd = check_positive_definite(P)
    neg = check_negative(popov_matrix(A1, bh, ch, P, q, tau, delta_hat))
    ok = pd.ok and neg.ok and q >= 0 and tau >= 0
    return bool(ok), {"P_pd": pd.margin, "popov_lmi": neg.margin, "q": q, "tau": tau}
