r"""NumPy re-verification of LMI certificates, independent of the solver.

Margins (scale-free, stated once here and in the report):

- ``P`` positive definite: ``lambda_min(P) >= REL_MARGIN * lambda_max(P)``;
- a Lyapunov inequality ``L = A^T P + P A + 2 alpha P < 0`` at a vertex:
  ``lambda_max(L) <= -REL_MARGIN * ||A||_2 * ||P||_2``;
- a negative-definite block LMI ``M < 0``: ``lambda_max(M) <= -REL_MARGIN * ||M||_2``.

**No-slip end** (``k_max = inf``).  ``L(k) = L(k1) + (k - k1) (c v^T + v c^T)``
with ``v = P b``.  The LMI asks for ``P b = -lambda c`` (``lambda >= 0``), which
makes the ``k`` term negative semidefinite.  In floating point the equality has
a residual ``e = P b + lambda c``; if ``L(k1) <= -m I`` then
``z^T L(k) z <= (-m + (k - k1) |e|^2 / (2 lambda)) |z|^2``, so the certificate
holds exactly for every ``k <= k1 + 2 lambda m / |e|^2`` (reported as
``k_verified``, required ``>= K_VERIFIED_MIN``), and on the no-slip subspace
``ker c^T`` the slow system ``W^T Pi A0 W`` has the Lyapunov matrix
``W^T P W`` with ``W^T L(k1) W < 0`` (checked too).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["REL_MARGIN", "K_VERIFIED_MIN", "Check", "check_positive_definite", "check_lyapunov", "check_negative",
           "check_no_slip_end"]

REL_MARGIN = 1e-9
K_VERIFIED_MIN = 1e12


@dataclass(frozen=True)
class Check:
    """One verified inequality: ``ok`` and the worst margin found (positive is good)."""

    ok: bool
    margin: float
    detail: dict[str, float] = field(default_factory=dict)


def _sym(M: np.ndarray) -> np.ndarray:
    return 0.5 * (M + M.T)


def check_positive_definite(P: np.ndarray) -> Check:
    """``P = P^T > 0`` with the relative margin."""
    P = np.asarray(P, float)
    asym = float(np.abs(P - P.T).max())
    ev = np.linalg.eigvalsh(_sym(P))
    margin = float(ev[0] - REL_MARGIN * ev[-1])
    return Check(
        ok=bool(ev[-1] > 0 and margin > 0 and asym <= 1e-9 * abs(ev[-1])),
        margin=margin,
        detail={"lambda_min": float(ev[0]), "lambda_max": float(ev[-1]), "asymmetry": asym},
    )


def check_lyapunov(A: np.ndarray, P: np.ndarray, alpha: float = 0.0) -> Check:
    """``A^T P + P A + 2 alpha P < 0`` with the relative margin."""
    P = _sym(np.asarray(P, float))
    L = A.T @ P + P @ A + 2.0 * alpha * P
    lmax = float(np.linalg.eigvalsh(_sym(L))[-1])
    need = REL_MARGIN * np.linalg.norm(A, 2) * np.linalg.norm(P, 2)
    return Check(ok=bool(lmax <= -need), margin=float(-lmax - need), detail={"lambda_max_L": lmax})


def check_negative(M: np.ndarray) -> Check:
    """A symmetric block matrix ``M < 0`` with the relative margin."""
    M = _sym(np.asarray(M, float))
    lmax = float(np.linalg.eigvalsh(M)[-1])
    need = REL_MARGIN * np.linalg.norm(M, 2)
    return Check(ok=bool(lmax <= -need), margin=float(-lmax - need), detail={"lambda_max": lmax})


def check_no_slip_end(
    A1: np.ndarray, b: np.ndarray, c: np.ndarray, P: np.ndarray, k1: float, alpha: float = 0.0
) -> Check:
    """``L(k) < 0`` for every ``k >= k1`` including the no-slip limit (see the module docstring)."""
    P = _sym(np.asarray(P, float))
    v = P @ b
    lam = float(-(c @ v) / (c @ c))
    e = v + lam * c
    L1 = _sym(A1.T @ P + P @ A1 + 2.0 * alpha * P)
    m = float(-np.linalg.eigvalsh(L1)[-1])
    enorm2 = float(e @ e)
    if lam <= 0 or m <= 0:
        k_ver = k1 if m > 0 and enorm2 == 0 and lam == 0 else -np.inf
    else:
        k_ver = np.inf if enorm2 == 0 else k1 + 2.0 * lam * m / enorm2
    # slow (no-slip) system on ker c^T
    W = np.linalg.svd(c[None, :])[2][1:].T
    slow = float(np.linalg.eigvalsh(_sym(W.T @ L1 @ W))[-1])
    ok = bool(lam > 0 and m > 0 and k_ver >= K_VERIFIED_MIN and slow < 0)
    return Check(
        ok=ok,
        margin=min(m, -slow),
        detail={"lambda": lam, "residual": float(np.sqrt(enorm2)), "k_verified": float(k_ver), "slow_lambda_max": slow},
    )
