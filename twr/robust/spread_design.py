r"""The robust design over the campaign's spread (controller ``robust_spread``): its synthesis and its stored result.

The gain ``u = sat(K y)`` on the measured states, with ``K w = 0`` (module
:mod:`twr.robust.spread_certificate`), is sought together with its certified sets
over the polytope of :mod:`twr.robust.polytope` by an alternation of convex
problems (cvxpy + Clarabel), each of which keeps the previous point feasible:

1. *start*: for each ground (slip, no-slip) on its own, the unstructured robust
   state feedback with decay ``alpha`` (Q-form, ``Y = K Q``); its ``P = Q^{-1}`` seeds
   the next step;
2. *decay*: with the Lyapunov matrices fixed, the structured gain ``K = K_bar T``
   (``T y = [theta + c phi, theta_dot, phi_dot, omega]``, so ``K w = 0``) that
   maximises the common decay ``beta`` over every vertex (linear in ``K``); with
   the gain fixed, each ground's Lyapunov matrix that maximises it (a generalised
   eigenvalue problem, by bisection); repeated until ``beta >= alpha``;
3. *size*: with the gain fixed, the Hu-Lin sets (Q-form, ``Z = H Q``) that hold the
   largest box of starts (tilt ``t``, wheel displacement ``offset_per_tilt t / c``,
   tilt rate ``rate_per_tilt t``); with the sets fixed, the structured gain and
   auxiliary gains that use the least current on them; repeated while ``t`` grows.

Every problem is solved on an *active set* of vertices: solve, check every vertex
in NumPy, add the violated ones, solve again.  The result is re-checked at every
vertex by :func:`twr.robust.spread_certificate.verify_spread`.  Each convex step
is optimal for its half of the variables; the alternation is a local method (the
joint problem is not convex), so the certified set is the one this procedure
found, not the largest one that exists.

The synthesis takes minutes, so its result for Table 1's plant under the main
reading is stored in ``twr/data/robust_design.json`` (written by
``python -m twr.robust.spread_design --write``, with the settings and the git
commit that made it); :func:`spread_design` returns the stored design, re-checked,
when the plant and tolerances are the stored ones and runs the synthesis otherwise.
``nox -s lmi_study`` re-runs the synthesis (outside ``--quick``) and reports whether
it reproduces the stored gain.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

import cvxpy as cp
import numpy as np

from twr.controller import LinearStateFeedback
from twr.params import PlantParams
from twr.robust.checks import REL_MARGIN
from twr.robust.lmi import solve, sym
from twr.robust.polytope import PrimitiveBox, ice_slope_max, primitive_box
from twr.robust.spread_certificate import (
    SATURATION_VERTICES,
    SpreadCertificate,
    lyapunov_eigs,
    structure_direction,
    verify_spread,
    vertex_models,
)
from twr.tolerances import Tolerance, scaled

__all__ = ["DesignSettings", "SpreadDesign", "Feasibility", "quadratic_feasibility",
           "structured_feasibility", "decay_feasibility", "synthesise"]

log = logging.getLogger(__name__)

DATA_FILE = "data/robust_design.json"
"""The stored design, relative to the ``twr`` package."""
_I2 = np.eye(2)


@dataclass(frozen=True)
class DesignSettings:
    """The choices of the synthesis (recorded with the design).

    Parameters
    ----------
    c
        Structure ratio ``K[:, phi] = c K[:, theta]``: a COM offset ``d`` parks the wheel ``d / c`` rad away.
    alpha
        Decay rate certified for the measured-state part of the Lyapunov function (1/s).
    offset_per_tilt, rate_per_tilt
        Shape of the box of starts whose size ``t`` is maximised: offset ``d = offset_per_tilt t`` and tilt rate
        ``rate_per_tilt t`` (1/s) at tilt ``t``: the campaign's 4 deg of offset and 20 deg/s at 10 deg.
    iterations
        Largest number of alternations of the decay stage (and of the polytope stage).
    size_iterations
        Largest number of alternations of the size stage.  Each takes minutes (saturation LMIs at every active
        vertex) and the certified box of starts still grew by about 6 % per alternation when it was stopped at 5:
        the set is the one this budget found, not the largest this method would reach.
    rel_tol
        Stop the size stage when ``t`` grows by less than this.
    scale, p_scale
        Initial scaling of the measured states (rad, rad, rad/s, rad/s, rad/s) and of the momentum (kg m/s).
    eps
        Strictness margin of every LMI (on matrices scaled to unit norm).
    """

    c: float = 0.025
    alpha: float = 0.02
    offset_per_tilt: float = 0.4
    rate_per_tilt: float = 2.0
    iterations: int = 30
    size_iterations: int = 5
    rel_tol: float = 2e-3
    scale: tuple[float, ...] = (0.1, 1.0, 1.0, 3.0, 20.0)
    p_scale: float = 3.0
    eps: float = 1e-6

    def __post_init__(self) -> None:
        for name in ("c", "rel_tol", "p_scale", "eps"):
            if not (getattr(self, name) > 0):
                raise ValueError(f"DesignSettings.{name} must be > 0, got {getattr(self, name)!r}")
        if self.iterations < 1 or self.size_iterations < 1:
            raise ValueError("DesignSettings.iterations and size_iterations must be >= 1")
        if self.alpha < 0 or self.offset_per_tilt < 0 or self.rate_per_tilt < 0:
            raise ValueError("DesignSettings.alpha, offset_per_tilt and rate_per_tilt must be >= 0")
        if len(self.scale) != 5 or min(self.scale) <= 0:
            raise ValueError(f"DesignSettings.scale must be five positive numbers, got {self.scale!r}")


@dataclass(frozen=True)
class SpreadDesign:
    """A robust design: its certificate, the settings that made it and its synthesis record."""

    certificate: SpreadCertificate
    settings: DesignSettings
    history: dict[str, list[float]] = field(default_factory=dict)
    verified: bool = False
    checks: dict[str, float] = field(default_factory=dict)
    solve_time_s: float | None = field(default=None, compare=False)
    """Wall time of the synthesis (``None`` for a stored design); never written to a result file."""
    search: dict[str, Any] = field(default_factory=dict, compare=False)
    """How the design's spread was chosen (:mod:`twr.robust.spread_scale`; stored with the design)."""

    @property
    def rho(self) -> float:
        """The share of the campaign's tolerances the design is certified over (:mod:`twr.robust.spread_scale`)."""
        return self.certificate.rho

    @property
    def gain(self) -> np.ndarray:
        """``(2, 7)`` plant-state gain."""
        return self.certificate.gain

    def feedback(self) -> LinearStateFeedback:
        """The controller as the simulator runs it (name ``robust_spread``)."""
        return LinearStateFeedback("robust_spread", self.gain)


# -- the vertices --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Ground:
    """The stacked vertex models of one ground (``k``: NaN on no-slip ground)."""

    name: str
    A: np.ndarray
    B: np.ndarray
    k: np.ndarray

    def __len__(self) -> int:
        return len(self.A)

    @property
    def slip(self) -> bool:
        return self.name == "slip"

    def violations(self, K: np.ndarray, H: np.ndarray, P5: np.ndarray, gamma: float, alpha: float,
                   Ds: tuple[np.ndarray, ...], eps: float) -> np.ndarray:
        """Per vertex, the worst scaled eigenvalue (relative to the inequality's norm) plus ``eps``: > 0 violates."""
        worst = np.full(len(self), -np.inf)
        for D in Ds:
            lam, nrm, row = lyapunov_eigs(self.A, self.B, self.k, K, H, P5, gamma, alpha, D)
            worst = np.maximum(worst, lam / np.maximum(nrm, 1e-300) + eps)
        return worst


def _grounds(box: PrimitiveBox, k_max: float, no_slip: str = "no_slip_hull") -> dict[str, _Ground]:
    return {g: _Ground(g, *m) for g, m in vertex_models(box, k_max, no_slip).items()}


def _structure(c: float) -> np.ndarray:
    """``T`` with ``K = K_bar T``: ``T y = [theta + c phi, theta_dot, phi_dot, omega]``."""
    T = np.zeros((4, 5))
    T[0, 0], T[0, 1] = 1.0, c
    T[1, 2] = T[2, 3] = T[3, 4] = 1.0
    return T


def _full(P5: Any, gamma: Any) -> Any:
    """The slip Lyapunov matrix ``blkdiag(P5, gamma)`` (cvxpy)."""
    return cp.bmat([[P5, np.zeros((5, 1))], [np.zeros((1, 5)), cp.reshape(gamma, (1, 1), order="F")]])


def _measured_block(P5: Any) -> Any:
    """``blkdiag(P5, 0)``: the decay term acts on the measured states only (cvxpy or NumPy)."""
    if isinstance(P5, cp.Expression):
        return cp.bmat([[P5, np.zeros((5, 1))], [np.zeros((1, 5)), np.zeros((1, 1))]])
    out = np.zeros((6, 6))
    out[:5, :5] = P5
    return out


def _pad(M: Any) -> Any:
    """A ``(2, 5)`` gain extended by a zero column for the momentum."""
    return cp.hstack([M, np.zeros((2, 1))]) if isinstance(M, cp.Expression) else np.hstack([M, np.zeros((2, 1))])


# -- the convex steps ----------------------------------------------------------------------------------------------


def _lmi(L: Any, m: int, scale: float, eps: float) -> Any:
    return sym(L) / scale << -eps * np.eye(m)


def _q_step(gr: _Ground, active: list[int], K: np.ndarray | None, S5: np.ndarray, ps: float,
            u_max: np.ndarray, alpha: float, eps: float, points: list[tuple[np.ndarray, float]] | None,
            saturation: bool) -> tuple[str, dict[str, Any] | None]:
    """Q-form step on one ground, in the scaled states ``y = S5 zeta`` (momentum ``p = ps zeta_p``) and inputs
    ``u = u_max nu``: ``K`` fixed (or free, ``Y = K Q``, when ``None``); maximise ``t`` (``points``) or feasibility."""
    n = 5
    Q5 = cp.Variable((n, n), symmetric=True)
    gq = cp.Variable() if gr.slip else None
    Q = _full(Q5, gq) if gr.slip else Q5
    Qy = _measured_block(Q5) if gr.slip else Q5
    Y = cp.Variable((2, n)) if K is None else ((K / u_max[:, None]) @ np.diag(S5)) @ Q5
    Z = cp.Variable((2, n)) if saturation else Y
    cons = [Q5 >> eps * np.eye(n)] + ([gq >= eps] if gr.slip else [])
    Ds = SATURATION_VERTICES if saturation else (_I2,)
    S = np.r_[S5, ps] if gr.slip else S5
    Yf, Zf = (_pad(Y), _pad(Z)) if gr.slip else (Y, Z)
    for i in active:
        A = gr.A[i] * S[None, :] / S[:, None]
        B = gr.B[i] * u_max[None, :] / S[:, None]
        sc = max(np.linalg.norm(A, 2), 1.0)
        for D in Ds:
            M = A @ Q + B @ (D @ Yf + (_I2 - D) @ Zf)
            L = M + M.T + 2.0 * alpha * Qy
            if gr.slip and gr.k[i] == 0.0:
                cons.append(_lmi(L[:n, :n], n, sc, eps))
            else:
                cons.append(_lmi(L, Q.shape[0], sc, eps))
    t = cp.Variable(nonneg=True)
    if points is not None:
        for j in range(2):
            cons.append(cp.bmat([[np.ones((1, 1)), Z[j:j + 1, :]], [Z[j:j + 1, :].T, Q5]]) >> 0)
        for y, p in points:
            zz = t * (y / S5)
            if gr.slip:
                z6 = cp.hstack([zz, t * p / ps])
                cons.append(cp.bmat([[np.ones((1, 1)), cp.reshape(z6, (1, n + 1), order="F")],
                                     [cp.reshape(z6, (n + 1, 1), order="F"), Q]]) >> 0)
            else:
                cons.append(cp.bmat([[np.ones((1, 1)), cp.reshape(zz, (1, n), order="F")],
                                     [cp.reshape(zz, (n, 1), order="F"), Q5]]) >> 0)
        prob = cp.Problem(cp.Maximize(t), cons)
    else:
        cons += [Q5 << 1e6 * np.eye(n), Q5 >> np.eye(n)]
        prob = cp.Problem(cp.Minimize(0), cons)
    rec = solve(prob)
    if not rec.solved or Q5.value is None:
        return rec.status, None
    Q5v = 0.5 * (Q5.value + Q5.value.T)
    Sm = np.diag(S5)
    P5 = np.linalg.inv(Sm @ Q5v @ Sm)
    out: dict[str, Any] = {"P5": 0.5 * (P5 + P5.T), "gamma": 1.0 / (float(gq.value) * ps**2) if gr.slip else 0.0,
                           "t": float(t.value) if points is not None else None, "solve_s": rec.solve_time_s}
    if K is None:
        out["K"] = u_max[:, None] * (Y.value @ np.linalg.inv(Q5v)) @ np.diag(1.0 / S5)
    if saturation:
        out["H"] = u_max[:, None] * (Z.value @ np.linalg.inv(Q5v)) @ np.diag(1.0 / S5)
    return rec.status, out


def _active_solve(gr: _Ground, violations, solve_on, start: list[int], rounds: int = 40,
                  add: int = 12) -> tuple[str, dict[str, Any] | None, list[int]]:
    """Solve on an active set of vertices, adding the most violated ones until every vertex holds.

    ``violations(sol)`` returns one number per vertex (``> 0``: violated).
    """
    active = list(dict.fromkeys(start))
    for _ in range(rounds):
        status, sol = solve_on(active)
        log.debug("  %s: active set of %d vertices: %s", gr.name, len(active), status)
        if sol is None:
            return status, None, active
        v = violations(sol)
        v[active] = -np.inf
        bad = [int(i) for i in np.argsort(-v) if v[i] > 0]
        if not bad:
            return status, sol, active
        active += bad[:add]
    return "active set did not converge", None, active


def _k_step(grounds: dict[str, _Ground], active: dict[str, list[int]], sol: dict[str, dict[str, Any]],
            c: float, u_max: np.ndarray, alpha: float | None, eps: float, saturation: bool) -> tuple[str, Any]:
    """P-form step: Lyapunov matrices fixed; structured gain (and auxiliary gains) free.

    ``alpha=None``: maximise the common decay ``beta``; else minimise the current used on the sets at decay ``alpha``.
    """
    T = _structure(c)
    Kb = cp.Variable((2, 4))
    K = Kb @ T
    beta = cp.Variable()
    rho = cp.Variable()
    Hs = {g: cp.Variable((2, 5)) if saturation else K for g in grounds}
    cons = []
    Ds = SATURATION_VERTICES if saturation else (_I2,)
    for g, gr in grounds.items():
        s = sol[g]
        P5 = s["P5"]
        if gr.slip:
            P = np.zeros((6, 6))
            P[:5, :5], P[5, 5] = P5, s["gamma"]
        else:
            P = P5
        Py = _measured_block(P5) if gr.slip else P5
        Sd = np.diag(np.sqrt(np.diag(np.linalg.inv(P))))  # congruence scaling by the set's extents
        Kf, Hf = (_pad(K), _pad(Hs[g])) if gr.slip else (K, Hs[g])
        for i in active[g]:
            A, B = gr.A[i], gr.B[i]
            sc = max(np.linalg.norm(Sd @ A.T @ P @ Sd, 2), 1.0)
            for D in Ds:
                Acl = A + B @ (D @ Kf + (_I2 - D) @ Hf)
                L = Sd @ (Acl.T @ P + P @ Acl + 2.0 * (beta if alpha is None else alpha) * Py) @ Sd
                if gr.slip and gr.k[i] == 0.0:
                    cons.append(_lmi(L[:5, :5], 5, sc, eps))
                else:
                    cons.append(_lmi(L, L.shape[0], sc, eps))
        if alpha is not None:
            Su = np.diag(1.0 / np.sqrt(np.diag(P5)))
            for j in range(2):
                row = (Hs[g][j:j + 1, :] / u_max[j]) @ Su
                cons.append(cp.bmat([[cp.reshape(rho, (1, 1), order="F"), row], [row.T, Su @ P5 @ Su]]) >> 0)
    if alpha is None:
        cons.append(beta <= 50.0)
        prob = cp.Problem(cp.Maximize(beta), cons)
    else:
        prob = cp.Problem(cp.Minimize(rho), cons)
    rec = solve(prob)
    if not rec.solved or Kb.value is None:
        return rec.status, None
    out = {"K": Kb.value @ T, "beta": None if alpha is not None else float(beta.value),
           "rho": float(rho.value) if alpha is not None else None, "solve_s": rec.solve_time_s}
    if saturation:
        out["H"] = {g: Hs[g].value for g in grounds}
    return rec.status, out


# -- the cheap test: quadratic stabilisability over the vertices -------------------------------------------------


@dataclass(frozen=True)
class Feasibility:
    """Whether some (unstructured) gain makes each ground quadratically stable with decay ``alpha`` at every vertex.

    Attributes
    ----------
    feasible
        Both grounds feasible *and* re-checked in NumPy at every vertex (the solver's status is not the verdict).
    status
        ``ground -> cvxpy status`` of the last solve (or why the active set stopped).
    worst_margin
        ``ground -> `` the largest scaled eigenvalue plus ``eps`` over every vertex of the gain found (``< 0``
        holds; ``None`` where the solver returned no point).
    vertices
        ``ground -> `` number of vertex models (slip: box corners x the two traction ends).
    active
        ``ground -> `` vertices the last solve carried (the active set).
    """

    feasible: bool
    status: dict[str, str]
    worst_margin: dict[str, float | None]
    vertices: dict[str, int]
    active: dict[str, int]

    def as_dict(self) -> dict[str, Any]:
        return {"feasible": self.feasible, "status": dict(self.status), "worst_margin": dict(self.worst_margin),
                "vertices": dict(self.vertices), "active": dict(self.active)}


def quadratic_feasibility(p: PlantParams, rho: float = 1.0, k_max: float | None = None,
                          settings: DesignSettings = DesignSettings(), grounds: tuple[str, ...] = ("slip", "no_slip"),
                          tolerances: tuple[Tolerance, ...] | None = None) -> Feasibility:
    """The cheap necessary condition of the synthesis: per ground, a gain ``Y Q^{-1}`` and ``Q > 0`` with
    ``A_i Q + B_i Y + (.)' + 2 alpha Q_y < 0`` at every vertex (Q-form, one SDP per ground on an active set of
    vertices, every vertex re-checked in NumPy).

    The synthesis needs one structured gain with a quadratic Lyapunov function of decay ``alpha`` per ground and
    saturation on top; if even a free gain per ground has none, the synthesis is infeasible for these tolerances
    (the converse does not hold: feasible here is necessary, not sufficient).  The polytope is that of the
    campaign's tolerances scaled by ``rho`` (:func:`twr.tolerances.scaled`), or of ``tolerances`` if given.
    """
    box = primitive_box(p, scaled(rho) if tolerances is None else tuple(tolerances))
    k_max = ice_slope_max() if k_max is None else float(k_max)
    grs = {g: gr for g, gr in _grounds(box, k_max, "no_slip").items() if g in grounds}
    u_max = np.array([p.i_max_drive, p.i_max_rw])
    S5 = np.array(settings.scale, float)
    status: dict[str, str] = {}
    worst: dict[str, float | None] = {}
    active: dict[str, int] = {}
    ok = True
    for g, gr in grs.items():
        st, sol, act = _active_solve(
            gr, lambda s, gr=gr: gr.violations(s["K"], s["K"], s["P5"], s["gamma"], settings.alpha, (_I2,),
                                               settings.eps),
            lambda a, gr=gr: _q_step(gr, a, None, S5, settings.p_scale, u_max, settings.alpha, settings.eps, None,
                                     False), [0, len(gr) // 2, len(gr) - 1])
        status[g], active[g] = st, len(act)
        if sol is None:
            worst[g] = None
            ok = False
            continue
        v = gr.violations(sol["K"], sol["K"], sol["P5"], sol["gamma"], settings.alpha, (_I2,), REL_MARGIN)
        worst[g] = float(v.max())
        ok = ok and bool(v.max() < 0.0)
    return Feasibility(ok, status, worst, {g: len(gr) for g, gr in grs.items()}, active)


def _joint_step(grounds: dict[str, _Ground], active: dict[str, list[int]], c: float, S5: np.ndarray, ps: float,
                u_max: np.ndarray, alpha: float, eps: float) -> tuple[str, dict[str, Any] | None]:
    """Q-form step on both grounds at once: one ``Q5`` (the slip ground's ``blkdiag(Q5, q_p)``) and one ``Y``, with
    ``Q5 w = lambda w`` and ``Y w = 0`` for the offset direction ``w`` (so the gain ``K = Y Q5^{-1}`` has ``K w = 0``),
    in the scaled coordinates of :func:`_q_step`."""
    n = 5
    Q5 = cp.Variable((n, n), symmetric=True)
    gq = cp.Variable()
    lam = cp.Variable()
    Y = cp.Variable((2, n))
    w = structure_direction(c) / S5  # the offset direction in the scaled coordinates
    cons = [Q5 >> np.eye(n), Q5 << 1e6 * np.eye(n), gq >= eps, Q5 @ w == lam * w, Y @ w == 0]
    for g, gr in grounds.items():
        Q = _full(Q5, gq) if gr.slip else Q5
        Qy = _measured_block(Q5) if gr.slip else Q5
        S = np.r_[S5, ps] if gr.slip else S5
        Yf = _pad(Y) if gr.slip else Y
        for i in active[g]:
            A = gr.A[i] * S[None, :] / S[:, None]
            B = gr.B[i] * u_max[None, :] / S[:, None]
            sc = max(np.linalg.norm(A, 2), 1.0)
            M = A @ Q + B @ Yf
            L = M + M.T + 2.0 * alpha * Qy
            if gr.slip and gr.k[i] == 0.0:
                cons.append(_lmi(L[:n, :n], n, sc, eps))
            else:
                cons.append(_lmi(L, Q.shape[0], sc, eps))
    rec = solve(cp.Problem(cp.Minimize(0), cons))
    if not rec.solved or Q5.value is None:
        return rec.status, None
    Q5v = 0.5 * (Q5.value + Q5.value.T)
    Sm = np.diag(S5)
    P5 = np.linalg.inv(Sm @ Q5v @ Sm)
    K = u_max[:, None] * (Y.value @ np.linalg.inv(Q5v)) @ np.diag(1.0 / S5)
    K[:, 1] = c * K[:, 0]  # exact structure (the solver's equality holds to its tolerance)
    return rec.status, {"K": K, "P5": 0.5 * (P5 + P5.T), "gamma": 1.0 / (float(gq.value) * ps**2)}


def structured_feasibility(p: PlantParams, rho: float = 1.0, k_max: float | None = None,
                           settings: DesignSettings = DesignSettings(), rounds: int = 40, add: int = 12,
                           tolerances: tuple[Tolerance, ...] | None = None) -> tuple[Feasibility, np.ndarray | None]:
    """The cheap test of the design's own structure: *one* gain with ``K w = 0`` (wheel-angle gain ``c`` times the
    tilt gain) and one quadratic Lyapunov function on the measured states (the slip ground's with a momentum term)
    that decays at ``alpha`` at every vertex of both grounds (one SDP on an active set of vertices, every vertex
    re-checked in NumPy with the gain made exactly structured).

    Sufficient for the synthesis's first two stages (the gain it returns is their start), not necessary for them
    (they allow one Lyapunov function per ground), and silent on the saturation stage.

    Returns
    -------
    (Feasibility, gain)
        The verdict and the ``(2, 5)`` gain on the measured states (``None`` if none was found).  The polytope
        is that of the campaign's tolerances scaled by ``rho``, or of ``tolerances`` if given.
    """
    box = primitive_box(p, scaled(rho) if tolerances is None else tuple(tolerances))
    k_max = ice_slope_max() if k_max is None else float(k_max)
    grs = _grounds(box, k_max, "no_slip")
    u_max = np.array([p.i_max_drive, p.i_max_rw])
    S5 = np.array(settings.scale, float)
    active = {g: [0, len(gr) // 2, len(gr) - 1] for g, gr in grs.items()}
    status, worst = "active set did not converge", {g: None for g in grs}
    for _ in range(rounds):
        status, sol = _joint_step(grs, active, settings.c, S5, settings.p_scale, u_max, settings.alpha, settings.eps)
        if sol is None:
            break
        bad_any = False
        for g, gr in grs.items():
            v = gr.violations(sol["K"], sol["K"], sol["P5"], sol["gamma"], settings.alpha, (_I2,), REL_MARGIN)
            worst[g] = float(v.max())
            v[active[g]] = -np.inf
            bad = [int(i) for i in np.argsort(-v) if v[i] > 0]
            if bad:
                bad_any = True
                active[g] += bad[:add]
        if not bad_any:
            ok = all(w is not None and w < 0 for w in worst.values())
            f = Feasibility(ok, {g: status for g in grs}, worst, {g: len(gr) for g, gr in grs.items()},
                            {g: len(a) for g, a in active.items()})
            return f, sol["K"] if ok else None
    else:
        status = "active set did not converge"
    return Feasibility(False, {g: status for g in grs}, {g: None for g in grs}, {g: len(gr) for g, gr in grs.items()},
                       {g: len(a) for g, a in active.items()}), None


# -- the synthesis ---------------------------------------------------------------------------------------------------


def _points(settings: DesignSettings, a_max: float) -> list[tuple[np.ndarray, float]]:
    """Corners of the box of starts at unit tilt ``(y, p)``: the wheel at ``-d / c``, the momentum up to
    ``a theta_dot``."""
    out = []
    for sd in (1.0, -1.0):
        for sr in (1.0, -1.0):
            y = np.array([1.0, -sd * settings.offset_per_tilt / settings.c, sr * settings.rate_per_tilt, 0.0, 0.0])
            out += [(y, sp * settings.rate_per_tilt * a_max) for sp in (1.0, -1.0)]
    return out


def decay_feasibility(p: PlantParams, rho: float = 1.0, k_max: float | None = None,
                      settings: DesignSettings = DesignSettings(), tolerances: tuple[Tolerance, ...] | None = None
                      ) -> tuple[bool, str, np.ndarray | None, list[float]]:
    """Stages 1 and 2 of the synthesis alone: whether a structured gain with a Lyapunov function of decay ``alpha``
    on each ground exists at every vertex of the polytope of ``rho`` (as far as the alternation finds one).

    This is what decides whether the synthesis is feasible: its size stage starts from that gain and is feasible
    with it (the auxiliary gains equal to the gain and a small enough set satisfy every inequality).

    Returns
    -------
    (feasible, message, gain, decays)
        The verdict, the failure's message (empty if feasible), the ``(2, 5)`` gain and the decay certified after
        each alternation.
    """
    try:
        K, hist = _synthesis(p, rho, k_max, settings, None, decay_only=True, tolerances=tolerances)
    except RuntimeError as exc:
        return False, str(exc), None, []
    return True, "", K, list(hist["decay"])


def synthesise(p: PlantParams, rho: float = 1.0, k_max: float | None = None,
               settings: DesignSettings = DesignSettings(), start_gain: np.ndarray | None = None) -> SpreadDesign:
    """Run the synthesis of the module docstring for the nominal plant ``p`` over the campaign's tolerances scaled
    by ``rho`` (:func:`twr.tolerances.scaled`; 1: the full spread).

    ``start_gain`` (2, 5), if given, replaces stage 1 (a gain with ``K w = 0`` from an earlier run's decay stage).

    Raises
    ------
    RuntimeError
        A stage found no feasible point (the message names it).
    """
    return _synthesis(p, rho, k_max, settings, start_gain, decay_only=False)


def _synthesis(p: PlantParams, rho: float, k_max: float | None, settings: DesignSettings,
               start_gain: np.ndarray | None, decay_only: bool, tolerances: tuple[Tolerance, ...] | None = None) -> Any:
    """:func:`synthesise` (``decay_only``: stop after stage 2 and return ``(gain, history)``)."""
    start = time.perf_counter()
    box = primitive_box(p, scaled(rho) if tolerances is None else tuple(tolerances))
    k_max = ice_slope_max() if k_max is None else float(k_max)
    grounds = _grounds(box, k_max, "no_slip")  # every vertex of the no-slip polytope (the corner hull is not enough)
    u_max = np.array([p.i_max_drive, p.i_max_rw])
    S5 = np.array(settings.scale, float)
    ps = settings.p_scale
    eps = settings.eps
    hist: dict[str, list[float]] = {"decay": [], "tilt_deg": [], "current_ratio": []}
    active: dict[str, list[int]] = {g: [0, len(gr) // 2, len(gr) - 1] for g, gr in grounds.items()}
    plain = (_I2,)

    def solve_lyapunov(g: str, K: np.ndarray | None, decay: float, act: list[int]):
        gr = grounds[g]
        return _active_solve(
            gr, lambda s: gr.violations(s["K"] if K is None else K, s["K"] if K is None else K, s["P5"], s["gamma"],
                                        decay, plain, eps),
            lambda a: _q_step(gr, a, K, S5, ps, u_max, decay, eps, None, False), act)

    # 1. start: the unstructured robust feedback on slip ground, its wheel-angle gain replaced by c times its tilt
    #    gain (so K w = 0)
    if start_gain is None:
        log.info("robust synthesis: unstructured start on slip ground")
        st, s0, _ = solve_lyapunov("slip", None, settings.alpha, active["slip"])
        if s0 is None:
            raise RuntimeError(f"robust synthesis: no unstructured robust feedback on slip ground ({st})")
        K = np.array(s0["K"], float)
    else:
        K = np.array(start_gain, float).reshape(2, 5)
        hist["start_gain"] = K.ravel().tolist()
    K[:, 1] = settings.c * K[:, 0]
    sol: dict[str, dict[str, Any]] = {}

    def lyapunov(K: np.ndarray, decay: float) -> bool:
        """Lyapunov matrices with ``decay`` for the fixed gain ``K`` on both grounds (into ``sol``, ``active``)."""
        found = {}
        for g in grounds:
            st, s, act = solve_lyapunov(g, K, decay, active[g])
            if s is None:
                return False
            found[g] = (s, act)
        for g, (s, act) in found.items():
            sol[g], active[g] = s, act
        return True

    # 2. decay: the start gain's best decay, then alternate gain and Lyapunov matrices until alpha is certified
    beta = -math.inf
    lo, hi = -4.0, settings.alpha
    if lyapunov(K, settings.alpha):
        beta = settings.alpha
    else:
        for _ in range(8):
            mid = 0.5 * (lo + hi)
            if lyapunov(K, mid):
                lo, beta = mid, mid
            else:
                hi = mid
        if not math.isfinite(beta):
            raise RuntimeError("robust synthesis: the structured start gain has no common Lyapunov function")
    hist["decay"].append(beta)
    log.info("robust synthesis: start gain certified at decay %.3f 1/s", beta)
    for _ in range(settings.iterations):
        if beta >= settings.alpha:
            break
        st, ks = _k_step(grounds, active, sol, settings.c, u_max, None, eps, False)
        if ks is None:
            raise RuntimeError(f"robust synthesis: decay step for the structured gain failed ({st})")
        Kn, bk = ks["K"], min(ks["beta"], settings.alpha)
        if not lyapunov(Kn, bk):
            continue  # the gain was fitted to the active vertices only; they have grown
        K, beta = Kn, bk
        hi = settings.alpha
        for _ in range(3 if beta < settings.alpha else 0):  # the best Lyapunov matrices for the new gain
            mid = 0.5 * (beta + hi)
            if lyapunov(K, mid):
                beta = mid
            else:
                hi = mid
        hist["decay"].append(beta)
        log.info("robust synthesis: structured gain certified at decay %.3f 1/s", beta)
    if beta < settings.alpha:
        raise RuntimeError(f"robust synthesis: the structured gain reached decay {beta:.3g} 1/s, "
                           f"not {settings.alpha:g} 1/s")
    if decay_only:
        return K, hist
    # 3. size: Hu-Lin sets for the gain, then the gain that uses least current on them
    pts = _points(settings, box.slip["a"][1])
    best_design: tuple[np.ndarray, dict[str, dict[str, Any]]] | None = None
    log.info("robust synthesis: gain after the decay stage %s", np.array2string(K, precision=17, separator=","))
    for it in range(settings.size_iterations):
        new: dict[str, dict[str, Any]] = {}
        for g, gr in grounds.items():
            st, s, act = _active_solve(
                gr, lambda s, gr=gr, K=K: gr.violations(K, s["H"], s["P5"], s["gamma"], settings.alpha,
                                                        SATURATION_VERTICES, eps),
                lambda a, gr=gr, K=K: _q_step(gr, a, K, S5, ps, u_max, settings.alpha, eps, pts, True), active[g])
            if s is None:
                break
            new[g], active[g] = s, act
        if len(new) < len(grounds):
            if best_design is None:
                raise RuntimeError(f"robust synthesis: no certified set for the structured gain ({st})")
            break
        t = min(new[g]["t"] for g in grounds)
        previous = math.radians(hist["tilt_deg"][-1]) if hist["tilt_deg"] else 0.0
        if t >= previous:
            best_design = (K, new)
        hist["tilt_deg"].append(math.degrees(t))
        log.info("robust synthesis: certified box of starts at %.3f deg", math.degrees(t))
        if t < previous * (1.0 + settings.rel_tol) or it == settings.size_iterations - 1:
            break  # (a gain update after the last sizing would not be sized)
        st, ks = _k_step(grounds, active, new, settings.c, u_max, settings.alpha, eps, True)
        if ks is None:
            break
        hist["current_ratio"].append(ks["rho"])
        K = ks["K"]
    assert best_design is not None
    K, sets = best_design
    # 4. the certificate's polytope: the no-slip sets were fitted to the corner hull; where a vertex of the
    #    polytope is violated, it joins the design vertices and the sets are fitted again (same gain)
    full = _grounds(box, k_max, "no_slip")["no_slip"]
    for _ in range(settings.iterations):
        s = sets["no_slip"]
        v = full.violations(K, s["H"], s["P5"], 0.0, settings.alpha, SATURATION_VERTICES, 0.0)
        bad = np.flatnonzero(v > -REL_MARGIN)  # the rule of verify_spread (the active set used its own scaling)
        hist.setdefault("polytope_vertices_added", []).append(float(bad.size))
        log.info("robust synthesis: %d polytope vertices within half the margin; sets fitted again", bad.size)
        if not bad.size:
            break
        gr = grounds["no_slip"]
        grounds["no_slip"] = gr = _Ground("no_slip", np.concatenate([gr.A, full.A[bad]]),
                                         np.concatenate([gr.B, full.B[bad]]), np.concatenate([gr.k, full.k[bad]]))
        active["no_slip"] += list(range(len(gr) - bad.size, len(gr)))
        st, s, act = _active_solve(
            gr, lambda s, gr=gr: gr.violations(K, s["H"], s["P5"], s["gamma"], settings.alpha, SATURATION_VERTICES,
                                               eps),
            lambda a, gr=gr: _q_step(gr, a, K, S5, ps, u_max, settings.alpha, eps, pts, True), active["no_slip"])
        if s is None:
            raise RuntimeError(f"robust synthesis: no certified no-slip set on the polytope's vertices ({st})")
        sets["no_slip"], active["no_slip"] = s, act
    cert = SpreadCertificate(box=box, k_max=k_max, c=settings.c, alpha=settings.alpha, K=K,
                             P_slip=sets["slip"]["P5"], gamma=sets["slip"]["gamma"], H_slip=sets["slip"]["H"],
                             P_no_slip=sets["no_slip"]["P5"], H_no_slip=sets["no_slip"]["H"], rho=float(rho))
    log.info("robust synthesis: verifying every vertex inequality")
    chk = verify_spread(cert)
    return SpreadDesign(cert, settings, hist, chk.ok, chk.checks, time.perf_counter() - start)
