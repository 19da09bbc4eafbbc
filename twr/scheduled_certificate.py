r"""Certificates of the traction schedule for slopes that change in time: intervals and a rate bound.

**Fixed coordinates on a moving subspace.**  On the quotient by the
translation ``v`` (``A(k, lambda) v = 0``, ``c^T v = 0`` for every gain; valid
for *any* time variation, 6 states ``z``) the closed loop
``A(k, lambda) = (1 - lambda) A_RW + lambda A_drive + k b c^T`` has, for every
frozen ``(k, lambda)``, the conserved quantity ``q = w(k)^T z`` (momentum less
friction impulse), ``w(k) = w0 + k w1`` with ``w1^T b = 0`` (normalised to
``w(k)^T b = 1``).  :func:`twr.scheduled.reduced_loops` restricts to
``ker w(k)^T`` with a basis ``W(k)`` that moves with ``k``, so it cannot carry
one Lyapunov function across slopes.  Here the same subspace gets a *fixed*
basis: ``y = M z`` with ``M`` (5 x 6, orthonormal rows) annihilating ``b``.
Then ``z = E(k) y + b q`` with ``E(k) = (I - b w(k)^T) M^T``, and, exactly for
time-varying ``k(t)`` and ``lambda(t)``,

.. math::  \dot y = F(k, \lambda)\, y + g(\lambda)\, q,\qquad \dot q = \dot k\, h^T y,

with ``F(k, lambda) = M A(k, lambda) E(k) = F0 + k Fk + lambda Fl + k lambda Fkl``
(``M b = 0`` removes the ``k^2`` term; ``Fkl`` comes from the gain acting on
``b``), ``g = M A b`` and ``h = M w1``.  ``F`` is similar to the reduced loop
of :func:`~twr.scheduled.reduced_loops` at every frozen ``(k, lambda)`` (the
tests check the spectra).  A diagonal balancing ``y = S y_s`` is applied once.

**What is certified** is exponential stability of ``dy/dt = F(k(t), lambda(t)) y``
(so ``y`` is input-to-state stable with respect to ``q``):

- *interval* (:func:`certify_interval`, analysis ``schedule_interval``): one
  ``P`` with ``F^T P + P F < 0`` at the four vertices of ``[k1, k2] x [0, 1]``.
  ``F`` is multi-affine in ``(k, lambda)``, so ``L(k, lambda) = F^T P + P F``
  is affine in each variable with the other fixed; a negative definite matrix
  at the two ends of a segment is negative definite on it, so the four vertices
  give ``L < 0`` on the box, and ``V = y^T P y`` decreases for *every*
  ``k(t), lambda(t)`` in the box, of any rate;
- *rate* (:func:`certify_rate`, analysis ``schedule_rate``): ``P(k)``
  continuous and piecewise affine with nodes ``k_0 < ... < k_n``, ``D_i =
  dP/dk`` on interval ``i``, ``|dk/dt| <= nu``.  ``V = y^T P(k(t)) y`` is
  absolutely continuous (``P`` is Lipschitz, ``k(t)`` too) and, almost
  everywhere, ``dV/dt = y^T L y`` with ``L = F^T P(k) + P(k) F + dk/dt D_i``
  (where ``k(t)`` sits on a node over a set of positive measure, ``dk/dt = 0``
  there and both neighbouring intervals' conditions apply).  On interval ``i``
  with ``k = k_i + s h_i``, ``L`` is quadratic in ``s`` for fixed ``(lambda,
  dk/dt)``: ``L(s) = (1 - s) L(0) + s L(1) - s (1 - s) h_i^2 L2(lambda)``,
  ``L2(lambda) = C^T D_i + D_i C`` with ``C = Fk + lambda Fkl``.  With a slack
  ``X_i >= 0``, ``X_i + L2(lambda) >= 0`` at ``lambda = 0, 1`` (so for every
  ``lambda``: affine), ``-s (1 - s) h^2 L2 <= s (1 - s) h^2 X_i <= (1 - s) h^2 X_i / 4
  + s h^2 X_i / 4``, hence ``L(s) <= (1 - s) [L(0) + h^2 X_i / 4] + s [L(1) + h^2
  X_i / 4]``; each bracket is affine in ``(lambda, dk/dt)``, so negative
  definiteness at the 8 vertices ``{k_i, k_{i+1}} x {0, 1} x {-nu, nu}`` of
  every interval proves ``dV/dt < 0``.  ``X_i = 0`` is multi-convexity (the
  ``k^2`` coefficient ``L2`` positive semidefinite); the slack only relaxes it.
  ``P(k_j) > 0`` at the nodes gives ``P(k) > 0`` (convex combinations).  With
  ``nu = 0`` and one ``P`` this is the interval certificate.

**What is not certified**: ``q``.  It is zero from rest, constant while ``k``
is, and moves only as ``dq/dt = dk/dt h^T y`` (the slip integral times the
change of slope); the frozen loop on the full 6 states always has a zero
eigenvalue (a steady roll for ``q != 0``), so no strict Lyapunov inequality
holds there.  The certificate is the exact statement for ``q = 0`` and an ISS
statement otherwise.

**Re-check** (:func:`verify_interval`, :func:`verify_rate`): NumPy only.  Every
vertex matrix held to ``lambda_max <= -REL_MARGIN ||F|| ||P||`` (margins of
:mod:`twr.robust.checks`); the saved slack ``X`` is repaired, not trusted:
``X' = X + delta I`` with ``delta`` the smallest shift that makes ``X' >= 0``
and ``X' + L2 >= 0`` at ``lambda = 0, 1`` (by eigenvalues), and the vertices are
checked with ``X'``.  As a second, independent check, ``lambda_max L`` is
evaluated on a dense grid of ``(k, lambda)`` in every interval at ``dk/dt = +-nu``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cvxpy as cp
import numpy as np
import scipy.linalg as sl

from twr.params import PlantParams
from twr.robust.certificate import Certificate
from twr.robust.checks import REL_MARGIN, check_positive_definite
from twr.robust.lmi import solve, sym
from twr.robust.uncertainty import plant_family
from twr.scheduled import Schedule

__all__ = ["ScheduleFamily", "schedule_family", "certify_interval", "verify_interval", "certify_rate",
           "verify_rate", "max_rate", "max_slope_gradient", "GRID_K", "GRID_LAMBDA", "COND_MAX"]

_RTOL = 1e-9
COND_MAX = 1e8
"""Bound on ``lambda_max(P) / lambda_min(P)`` in the solves (``P >= I``, ``P <= t I``)."""
GRID_K = 12
"""Interior slopes per interval of the dense second check."""
GRID_LAMBDA = 11
"""Values of ``lambda`` in ``[0, 1]`` of the dense second check."""


@dataclass(frozen=True)
class ScheduleFamily:
    """``F(k, lambda) = F0 + k Fk + lambda Fl + k lambda Fkl`` on the fixed coordinates ``y_s`` (module docstring).

    Attributes
    ----------
    F0, Fk, Fl, Fkl
        The four coefficient matrices (5 x 5, balanced coordinates).
    g0, g1
        ``g(lambda) = (1 - lambda) g0 + lambda g1``: how ``q`` drives ``y_s``.
    h
        ``dq/dt = dk/dt h^T y_s``.
    G_rw, G_drive
        The two plant-state gains (2 x 7) the family was built from.
    """

    F0: np.ndarray
    Fk: np.ndarray
    Fl: np.ndarray
    Fkl: np.ndarray
    g0: np.ndarray
    g1: np.ndarray
    h: np.ndarray
    G_rw: np.ndarray
    G_drive: np.ndarray

    _ARRAYS = ("F0", "Fk", "Fl", "Fkl", "g0", "g1", "h", "G_rw", "G_drive")

    @property
    def n(self) -> int:
        return self.F0.shape[0]

    def F(self, k: float, lam: float) -> np.ndarray:
        """The reduced closed loop at ``(k, lambda)``."""
        return self.F0 + k * self.Fk + lam * self.Fl + k * lam * self.Fkl

    def C(self, lam: float) -> np.ndarray:
        """``dF/dk = Fk + lambda Fkl``."""
        return self.Fk + lam * self.Fkl

    def arrays(self) -> dict[str, np.ndarray]:
        """Every matrix as plain arrays (:meth:`from_arrays` reads them back)."""
        return {k: np.asarray(getattr(self, k), float) for k in self._ARRAYS}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> ScheduleFamily:
        """The family saved by :meth:`arrays` (a missing matrix raises ``KeyError`` naming it)."""
        missing = [k for k in cls._ARRAYS if k not in arrays]
        if missing:
            raise KeyError(f"schedule family lacks {missing}")
        return cls(**{k: np.asarray(arrays[k], float) for k in cls._ARRAYS})

    def matches(self, other: ScheduleFamily, rtol: float = 1e-8) -> bool:
        """Every matrix equal to ``other``'s within ``rtol`` (relative to the largest entry)."""
        for key, arr in self.arrays().items():
            ref = other.arrays()[key]
            if arr.shape != ref.shape or not np.allclose(arr, ref, rtol=rtol,
                                                         atol=rtol * max(float(np.abs(ref).max()), 1.0)):
                return False
        return True


def _null(M: np.ndarray) -> np.ndarray:
    return sl.null_space(M, rcond=_RTOL)


def schedule_family(p: PlantParams, schedule: Schedule) -> ScheduleFamily:
    """Build :class:`ScheduleFamily` from the plant's Jacobians and the two gains (see the module docstring).

    Raises
    ------
    ValueError
        If the translation is not the only common conserved mode, the conserved
        quantity is not unique or not affine in ``k``, or ``w(k)^T b = 0``.
    """
    pf = plant_family(p)
    G = (np.asarray(schedule.G_rw, float), np.asarray(schedule.G_drive, float))
    Acl = [pf.A0 + pf.B @ g for g in G]
    V = _null(np.vstack([*Acl, pf.c[None, :]]))
    if V.shape[1] != 1:
        raise ValueError(f"expected one common conserved mode (the translation), got {V.shape[1]}")
    Q = _null(V.T)  # 7 x 6, orthonormal basis of v^perp
    A = [Q.T @ a @ Q for a in Acl]
    b, c = Q.T @ pf.b, Q.T @ pf.c
    bc = np.outer(b, c)

    def w_at(k: float) -> np.ndarray:
        Wl = _null(np.vstack([(a + k * bc).T for a in A]))
        if Wl.shape[1] != 1:
            raise ValueError(f"expected one conserved quantity at k={k:g}, got {Wl.shape[1]}")
        w = Wl[:, 0]
        if abs(w @ b) <= 1e-9 * np.linalg.norm(w) * np.linalg.norm(b):
            raise ValueError(f"the conserved quantity does not see the friction force at k={k:g}")
        return w / (w @ b)

    w0 = w_at(0.0)
    w1 = w_at(1.0) - w0
    for k in (0.1, 10.0, 100.0):
        if np.linalg.norm(w_at(k) - (w0 + k * w1)) > 1e-7 * max(np.linalg.norm(w0 + k * w1), 1.0):
            raise ValueError(f"the conserved quantity is not affine in k (checked at k={k:g})")
    M = _null(b[None, :]).T  # 5 x 6, M b = 0
    n = M.shape[0]

    def F_at(k: float, lam: float) -> np.ndarray:
        Ak = (1.0 - lam) * A[0] + lam * A[1] + k * bc
        return M @ Ak @ (np.eye(n + 1) - np.outer(b, w0 + k * w1)) @ M.T

    F0 = F_at(0.0, 0.0)
    Fk = F_at(1.0, 0.0) - F0
    Fl = F_at(0.0, 1.0) - F0
    Fkl = F_at(1.0, 1.0) - F0 - Fk - Fl
    ref = F0 + Fk + 0.5 * Fl + 0.5 * Fkl  # k = 1 s/m, lambda = 1/2: the middle of the log range
    _, (S, _perm) = sl.matrix_balance(ref, permute=False, separate=True)
    Si = 1.0 / S

    def bal(X: np.ndarray) -> np.ndarray:
        return Si[:, None] * X * S[None, :]

    return ScheduleFamily(F0=bal(F0), Fk=bal(Fk), Fl=bal(Fl), Fkl=bal(Fkl), g0=Si * (M @ A[0] @ b),
                          g1=Si * (M @ A[1] @ b), h=S * (M @ w1), G_rw=G[0], G_drive=G[1])


# ---------------------------------------------------------------- interval (common quadratic)


def _vertex_margin(L: np.ndarray, F: np.ndarray, P: np.ndarray) -> float:
    """``-lambda_max(L) - REL_MARGIN ||F|| ||P||`` (positive is good)."""
    lmax = float(np.linalg.eigvalsh(0.5 * (L + L.T))[-1])
    return -lmax - REL_MARGIN * float(np.linalg.norm(F, 2)) * float(np.linalg.norm(P, 2))


def verify_interval(fam: ScheduleFamily, k1: float, k2: float, P: np.ndarray) -> tuple[bool, dict[str, float]]:
    """NumPy check of one ``P`` on ``[k1, k2] x [0, 1]`` (four vertices; a dense grid as a second check)."""
    P = np.asarray(P, float)
    pd = check_positive_definite(P)
    checks: dict[str, float] = {"P_pd": pd.margin}
    ok = pd.ok
    for k in (k1, k2):
        for lam in (0.0, 1.0):
            F = fam.F(k, lam)
            m = _vertex_margin(F.T @ P + P @ F, F, P)
            checks[f"vertex_k={k:g}_lambda={lam:g}"] = m
            ok &= m > 0
    grid = -math.inf
    for k in np.linspace(k1, k2, GRID_K + 2):
        for lam in np.linspace(0.0, 1.0, GRID_LAMBDA):
            F = fam.F(float(k), float(lam))
            grid = max(grid, float(np.linalg.eigvalsh(sym_np(F.T @ P + P @ F))[-1]))
    checks["grid_lambda_max"] = grid
    return bool(ok and grid < 0), checks


def sym_np(M: np.ndarray) -> np.ndarray:
    """``(M + M^T) / 2`` of an array."""
    return 0.5 * (M + M.T)


def certify_interval(fam: ScheduleFamily, k1: float, k2: float, cond_max: float = COND_MAX) -> Certificate:
    """One quadratic Lyapunov function for every ``k(t)`` in ``[k1, k2]`` and ``lambda(t)`` in ``[0, 1]``.

    Returns a :class:`~twr.robust.certificate.Certificate` of analysis
    ``schedule_interval``, verified by :func:`verify_interval` (never by the
    solver's status).  ``k1 = k2`` is the frozen certificate of
    :func:`twr.scheduled.certify_schedule` in other coordinates.
    """
    if not (0 <= k1 <= k2 and math.isfinite(k2)):
        raise ValueError(f"certify_interval needs 0 <= k1 <= k2 < inf, got {k1!r}, {k2!r}")
    n = fam.n
    P = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    cons = [P >> np.eye(n), P << t * np.eye(n), t <= cond_max]
    for k in sorted({k1, k2}):
        for lam in (0.0, 1.0):
            F = fam.F(k, lam)
            cons.append(sym(F.T @ P + P @ F) / np.linalg.norm(F, 2) << -np.eye(n))
    rec = solve(cp.Problem(cp.Minimize(t), cons))
    if not rec.solved or P.value is None:
        return Certificate("schedule_interval", k1, k2, False, False, solve=rec)
    Pv = sym_np(P.value)
    ok, checks = verify_interval(fam, k1, k2, Pv)
    return Certificate("schedule_interval", k1, k2, True, ok, matrices={"P": Pv}, solve=rec, checks=checks)


# ---------------------------------------------------------------- rate-bounded PDLF


def _L(fam: ScheduleFamily, k: float, lam: float, P: np.ndarray, D: np.ndarray, kdot: float) -> np.ndarray:
    F = fam.F(k, lam)
    return sym_np(F.T @ P + P @ F + kdot * D)


def _repair(fam: ScheduleFamily, D: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, float]:
    """``X + delta I`` with the least ``delta >= 0`` making it ``>= 0`` and ``>= -L2(lambda)`` at ``lambda = 0, 1``."""
    X = sym_np(np.asarray(X, float))
    L2 = [sym_np(fam.C(lam).T @ D + D @ fam.C(lam)) for lam in (0.0, 1.0)]
    worst = min(float(np.linalg.eigvalsh(M)[0]) for M in (X, X + L2[0], X + L2[1]))
    # eigenvalues are exact to about eps ||.||: the extra 1e-12 relative shift covers that rounding
    scale = max(float(np.linalg.norm(M, 2)) for M in (X, *L2))
    delta = max(0.0, -worst) + 1e-12 * scale
    return X + delta * np.eye(X.shape[0]), delta


def verify_rate(fam: ScheduleFamily, nodes: np.ndarray, Ps: np.ndarray, Xs: np.ndarray,
                nu: float) -> tuple[bool, dict[str, float]]:
    """NumPy check of the piecewise-affine ``P(k)`` on ``nodes`` for ``|dk/dt| <= nu`` (module docstring).

    Parameters
    ----------
    nodes
        ``n + 1`` increasing slopes (s/m).
    Ps
        ``(n + 1, m, m)``: ``P`` at each node.
    Xs
        ``(n, m, m)``: the slack of each interval (repaired, not trusted).
    nu
        Certified bound on ``|dk/dt|`` (s/m per s).
    """
    nodes = np.asarray(nodes, float)
    Ps, Xs = np.asarray(Ps, float), np.asarray(Xs, float)
    if nodes.ndim != 1 or len(nodes) < 2 or np.any(np.diff(nodes) <= 0) or nodes[0] < 0 or not nu >= 0:
        raise ValueError("verify_rate needs increasing nodes >= 0 and nu >= 0")
    if Ps.shape[0] != len(nodes) or Xs.shape[0] != len(nodes) - 1:
        raise ValueError(f"{len(nodes)} nodes need {len(nodes)} P and {len(nodes) - 1} X, got {Ps.shape}, {Xs.shape}")
    checks: dict[str, float] = {}
    ok = True
    worst_pd = min(check_positive_definite(P).margin for P in Ps)
    ok &= all(check_positive_definite(P).ok for P in Ps)
    checks["P_pd_worst"] = worst_pd
    worst_vertex, worst_grid, worst_delta = math.inf, -math.inf, 0.0
    for i in range(len(nodes) - 1):
        k1, k2 = float(nodes[i]), float(nodes[i + 1])
        h = k2 - k1
        D = (Ps[i + 1] - Ps[i]) / h
        X, delta = _repair(fam, D, Xs[i])
        worst_delta = max(worst_delta, delta)
        for k, P in ((k1, Ps[i]), (k2, Ps[i + 1])):
            for lam in (0.0, 1.0):
                for kd in (-nu, nu):
                    F = fam.F(k, lam)
                    m = _vertex_margin(_L(fam, k, lam, P, D, kd) + 0.25 * h * h * X, F, P)
                    worst_vertex = min(worst_vertex, m)
        for s in np.linspace(0.0, 1.0, GRID_K + 2):
            P = (1.0 - s) * Ps[i] + s * Ps[i + 1]
            for lam in np.linspace(0.0, 1.0, GRID_LAMBDA):
                for kd in (-nu, nu):
                    worst_grid = max(worst_grid, float(np.linalg.eigvalsh(_L(fam, k1 + s * h, lam, P, D, kd))[-1]))
    checks["vertex_worst"] = worst_vertex
    checks["grid_lambda_max"] = worst_grid
    checks["slack_repair"] = worst_delta
    return bool(ok and worst_vertex > 0 and worst_grid < 0), checks


def certify_rate(fam: ScheduleFamily, nodes: np.ndarray, nu: float, cond_max: float = COND_MAX) -> Certificate:
    """A continuous piecewise-affine ``P(k)`` on ``nodes`` for ``|dk/dt| <= nu`` (analysis ``schedule_rate``).

    ``value`` is ``nu``; matrices ``nodes``, ``P`` (one per node) and ``X``
    (one slack per interval).  Verified by :func:`verify_rate`.
    """
    nodes = np.asarray(nodes, float)
    if nodes.ndim != 1 or len(nodes) < 2 or np.any(np.diff(nodes) <= 0) or nodes[0] < 0 or not math.isfinite(nodes[-1]):
        raise ValueError(f"certify_rate needs finite increasing nodes >= 0, got {nodes!r}")
    if not (nu >= 0 and math.isfinite(nu)):
        raise ValueError(f"certify_rate needs a finite rate nu >= 0, got {nu!r}")
    n = fam.n
    Ps = [cp.Variable((n, n), symmetric=True) for _ in nodes]
    Xs = [cp.Variable((n, n), symmetric=True) for _ in nodes[1:]]
    t = cp.Variable()
    cons = [t <= cond_max]
    for P in Ps:
        cons += [P >> np.eye(n), P << t * np.eye(n)]
    for i, X in enumerate(Xs):
        h = float(nodes[i + 1] - nodes[i])
        D = (Ps[i + 1] - Ps[i]) / h
        cons.append(X >> 0)
        for lam in (0.0, 1.0):
            C = fam.C(lam)
            cons.append(X + sym(C.T @ D + D @ C) >> 0)
        for k, P in ((float(nodes[i]), Ps[i]), (float(nodes[i + 1]), Ps[i + 1])):
            for lam in (0.0, 1.0):
                F = fam.F(k, lam)
                sc = np.linalg.norm(F, 2)
                for kd in ((-nu, nu) if nu > 0 else (0.0,)):
                    cons.append(sym(F.T @ P + P @ F + kd * D + 0.25 * h * h * X) / sc << -np.eye(n))
    rec = solve(cp.Problem(cp.Minimize(t), cons))
    k1, k2 = float(nodes[0]), float(nodes[-1])
    if not rec.solved or any(P.value is None for P in Ps):
        return Certificate("schedule_rate", k1, k2, False, False, matrices={"nodes": nodes}, value=nu, solve=rec)
    Pv = np.array([sym_np(P.value) for P in Ps])
    Xv = np.array([sym_np(X.value) for X in Xs])
    ok, checks = verify_rate(fam, nodes, Pv, Xv, nu)
    return Certificate("schedule_rate", k1, k2, True, ok, matrices={"nodes": nodes, "P": Pv, "X": Xv}, value=nu,
                       solve=rec, checks=checks)


def max_rate(fam: ScheduleFamily, nodes: np.ndarray, nu_min: float = 1e-3, nu_hi: float = 1e4,
             rel_tol: float = 0.1, max_solves: int = 12) -> tuple[Certificate, list[tuple[float, bool]]]:
    """The largest certified ``nu`` on ``nodes`` by bisection in ``log nu``; returns it and every ``(nu, ok)`` tried.

    Starts at ``nu_min`` (a certificate for a rate also holds for every smaller
    rate, ``nu = 0`` included; the first probe is not ``0`` because Clarabel
    breaks down more often on the degenerate ``nu = 0`` problem).  If that
    fails, the returned certificate is the failed one and no rate is certified.
    It then brackets upwards by factors of 10 up to ``nu_hi`` and bisects
    geometrically until the bracket's ratio is below ``1 + rel_tol`` or
    ``max_solves`` is spent.  Only verified certificates count.
    """
    tried: list[tuple[float, bool]] = []
    best = certify_rate(fam, nodes, nu_min)
    tried.append((nu_min, best.ok))
    if not best.ok:
        return best, tried
    lo, hi = nu_min, math.nan
    nu = 10.0 * nu_min
    while nu <= nu_hi and len(tried) < max_solves:
        c = certify_rate(fam, nodes, nu)
        tried.append((nu, c.ok))
        if not c.ok:
            hi = nu
            break
        best, lo = c, nu
        nu *= 10.0
    while not math.isnan(hi) and len(tried) < max_solves and hi / lo > 1.0 + rel_tol:
        mid = math.sqrt(hi * lo)
        c = certify_rate(fam, nodes, mid)
        tried.append((mid, c.ok))
        if c.ok:
            best, lo = c, mid
        else:
            hi = mid
    return best, tried


def max_slope_gradient(course: object, points_per_m: int = 2000) -> tuple[float, float]:
    """``(max |dk/dx|, x at the max)`` of a course's slope ``k(x)`` (s/m per m), by central differences.

    ``course`` has ``slope_at(x)`` and ``starts`` (:class:`twr.course.Course`);
    the grid spans one metre beyond the first and last transition.  A course
    without transitions returns ``(0, nan)``.
    """
    starts = tuple(course.starts)  # type: ignore[attr-defined]
    if not starts:
        return 0.0, math.nan
    x = np.linspace(starts[0] - 1.0, starts[-1] + 1.0, int((starts[-1] - starts[0] + 2.0) * points_per_m) + 1)
    k = np.array([course.slope_at(float(xi)) for xi in x])  # type: ignore[attr-defined]
    dk = np.abs(np.gradient(k, x))
    i = int(np.argmax(dk))
    return float(dk[i]), float(x[i])
