r"""Invariant ellipsoids inside the linear region of the current limits.

With ``Q = P^{-1}``, the ellipsoid ``E = {z : z^T P z <= 1}`` is invariant for
every ``A(k)``, ``k`` in ``[k1, k2]``, when ``A(k) Q + Q A(k)^T < 0`` at the
vertices (``Q c = -lambda b`` for the no-slip end, the dual of
``P b = -lambda c``).  The currents stay within ``|u_j| <= i_max`` on ``E``
when ``g_j Q g_j^T <= i_max^2`` for the input rows ``g_j`` of both vertex
input maps ``G_bar(k1)``, ``G_bar(k2)`` (the map is a convex combination of
them, :meth:`~twr.robust.uncertainty.TractionFamily.input_map`; it assumes a
constant surface when the removed modes carry current).  A start from rest
at tilt ``theta0`` lies in ``E`` when ``[[1, theta0 e^T], [theta0 e, Q]] >= 0``.
Maximising ``theta0`` gives the largest tilt from which the linear loop
provably never saturates, so the nonlinear loop (saturation is the only
difference at small angles, apart from the trigonometric terms) is the
linear one.

The certified tilt is recomputed in NumPy from ``P`` alone:
``theta0 = sqrt(min_j i_max_j^2 / (g_j Q g_j^T) / (e^T P e))``.
"""

from __future__ import annotations

import math

import cvxpy as cp
import numpy as np

from twr.robust.certificate import Certificate
from twr.robust.lmi import solve, sym
from twr.robust.quadratic import polish_no_slip, verify_quadratic
from twr.robust.uncertainty import TractionFamily

__all__ = ["no_saturation_ellipsoid", "certified_tilt"]


def _input_rows(fam: TractionFamily, k1: float, k2: float) -> list[tuple[np.ndarray, float]]:
    rows = []
    for k in (k1, k2):
        Gk = fam.input_map(k)
        for j in range(2):
            if np.linalg.norm(Gk[j]) > 0:
                rows.append((Gk[j], float(fam.u_max[j])))
    return rows


def certified_tilt(fam: TractionFamily, P: np.ndarray, k1: float, k2: float) -> float:
    """Largest tilt (rad) whose rest state lies in a level set of ``z^T P z`` inside the linear region."""
    Q = np.linalg.inv(0.5 * (P + P.T))
    rho = min(u * u / float(g @ Q @ g) for g, u in _input_rows(fam, k1, k2))
    e = fam.initial_state(1.0)
    return math.sqrt(rho / float(e @ P @ e))


def no_saturation_ellipsoid(fam: TractionFamily, k1: float, k2: float) -> Certificate:
    """Largest certified saturation-free initial tilt on ``[k1, k2]`` (``value`` in degrees)."""
    n = fam.n
    Q = cp.Variable((n, n), symmetric=True)
    th = cp.Variable(nonneg=True)
    e = fam.initial_state(1.0).reshape(n, 1)
    cons = [Q >> 1e-9 * np.eye(n)]
    for k in [k1] if math.isinf(k2) else [k1, k2]:
        A = fam.A(k)
        cons.append(sym(A @ Q + Q @ A.T) / np.linalg.norm(A, 2) << -1e-6 * np.eye(n))
    if math.isinf(k2):
        lam = cp.Variable(nonneg=True)
        cons.append(Q @ (fam.c / np.linalg.norm(fam.c)) == -lam * fam.b / np.linalg.norm(fam.b))
    for g, u in _input_rows(fam, k1, k2):
        cons.append(g @ Q @ g <= u * u)
    cons.append(cp.bmat([[np.ones((1, 1)), th * e.T], [th * e, Q]]) >> 0)
    rec = solve(cp.Problem(cp.Maximize(th), cons))
    if not rec.solved or Q.value is None:
        return Certificate("ellipsoid_no_saturation", k1, k2, False, False, solve=rec)
    P = np.linalg.inv(0.5 * (Q.value + Q.value.T))
    P = 0.5 * (P + P.T)
    if math.isinf(k2):
        P = polish_no_slip(P, fam.b, fam.c)
    lyap = verify_quadratic(fam, P, k1, k2)
    tilt = certified_tilt(fam, P, k1, k2)
    checks = dict(lyap.checks, tilt_solver_deg=math.degrees(float(th.value)))
    return Certificate("ellipsoid_no_saturation", k1, k2, True, lyap.verified and tilt > 0, {"P": P},
                       value=math.degrees(tilt), solve=rec, checks=checks)
