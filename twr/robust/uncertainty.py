r"""The friction-uncertain closed loop ``A(k) = A0 + k b c^T`` and its quotient.

Near ``v_r = 0`` traction is a slope, ``mu ~ k v_r``.  The linearised plant is
affine in ``k`` with a rank-one term: friction acts through the single
generalised force ``F = k N v_r`` (``N = m_T g`` at the upright equilibrium),
so ``A(k) = A0 + k b c^T`` with ``c^T z = v_r = r phi_dot - x_dot`` and ``b``
the state-space direction of that force.  Both come from CasADi's Jacobians
of :func:`twr.dynamics.state_derivative`: ``A0`` from the frictionless
linearisation, ``b c^T`` from the derivative of the Jacobian with respect to
the traction slope (:func:`traction_family`).

**No-slip limit.**  As ``k -> inf`` one eigenvalue, ``~ k c^T b``, goes to
``-inf`` (``c^T b < 0``: traction opposes slip) and the others converge to
those of the slow system ``Pi A0`` on ``ker c^T`` with the oblique projector
``Pi = I - b c^T / (c^T b)`` (singular perturbation; the projection along ``b``
is the constraint force).  The tests check that this equals the no-slip model
:func:`twr.linearize.linearize` on ``no_slip``.

**Conserved modes.**  Every loop has directions ``v`` with ``A0 v = 0`` and
``c^T v = 0``, so ``A(k) v = 0`` for every ``k``: the wheel angle when the
controller does not feed it back, the translation ``(x, phi) -> (x + r d,
phi + d)``, and (for controllers that feed back the slip integral) a steady
roll at constant speed, the partner of the conserved quantity
``m_T x_dot + a theta_dot - k m_T g r (phi - x / r)``.  The subspace ``V0``
spanned by them (found by repeated null-space steps) is invariant for every
``k``, so the quotient ``z_bar = T z`` (``ker T = V0``) has exact dynamics
``T A(k) T^T``.  The analyses work on this quotient: a strict Lyapunov
inequality is otherwise infeasible.

**Currents on the quotient.**  The input ``u = G z`` may not vanish on ``V0``
(a steady roll needs current against gear friction).  For a constant surface
``k`` and a start from rest with a tilt, the conserved quantities are zero,
which fixes the ``V0`` part of ``z`` as a linear function of ``z_bar``; the
resulting input map ``G_bar(k)`` is a convex combination of its values at
the two ends of any interval ``[k1, k2]`` (:meth:`TractionFamily.input_map`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.linalg as sl

from twr.dynamics import state_derivative
from twr.friction import ICE
from twr.params import PlantParams
from twr.state import N_STATES, PHI_DOT, THETA
from twr.surfaces import Surface

__all__ = ["PlantFamily", "TractionFamily", "plant_family", "closed_loop_family", "traction_family", "ICE_SLOPE"]

ICE_SLOPE = ICE.slope_at_zero
"""``C1 A1 - C2 A2`` = 0.195 s/m: the ice curve's slope at ``v_r = 0`` (Eq. 2, Sec. 2.3; :data:`twr.friction.ICE`)."""

_NULL_RTOL = 1e-9


@dataclass(frozen=True)
class _SymbolicSlope:
    """``mu = k v_r`` with a CasADi symbol ``k``, so the plant can be differentiated in ``k``."""

    k: object
    name: str = "linear_symbolic"

    def __call__(self, v_r: object) -> object:
        return self.k * v_r

    @property
    def slope_at_zero(self) -> float:  # pragma: no cover - never asked of a symbolic law
        raise TypeError("symbolic slope")


@dataclass(frozen=True)
class PlantFamily:
    """Open-loop plant ``dz/dt = (A0 + k b c^T) z + B u`` (plant coordinates, 7 states)."""

    A0: np.ndarray
    b: np.ndarray
    c: np.ndarray
    B: np.ndarray

    def A(self, k: float) -> np.ndarray:
        """``A0 + k b c^T`` for finite ``k >= 0``."""
        return self.A0 + k * np.outer(self.b, self.c)


def traction_family(p: PlantParams) -> PlantFamily:
    """``A0``, ``b``, ``c``, ``B`` from CasADi Jacobians of the plant (no finite differences).

    ``d/dk (df/dz)`` is exactly rank one; it is factored by an SVD with ``c``
    normalised to unit length and the sign chosen so that ``c^T z`` is a
    positive multiple of ``v_r``.
    """
    z = ca.SX.sym("z", N_STATES)
    u = ca.SX.sym("u", 2)
    k = ca.SX.sym("k")
    f = state_derivative(p, Surface("symbolic_slope", "slip", _SymbolicSlope(k)), z, u)  # type: ignore[arg-type]
    Jz = ca.jacobian(f, z)
    dJ = ca.jacobian(ca.vec(Jz), k)
    fun = ca.Function("traction_family", [z, u, k], [Jz, ca.jacobian(f, u), dJ])
    A0, B, dA = fun(np.zeros(N_STATES), np.zeros(2), 0.0)
    A0, B = np.asarray(A0, float), np.asarray(B, float)
    dA = np.asarray(dA, float).reshape(N_STATES, N_STATES, order="F")
    U, s, Vt = np.linalg.svd(dA)
    if s[1] > 1e-9 * s[0]:
        raise ValueError(f"traction term is not rank one (singular values {s[:3]})")
    c = Vt[0]
    sign = 1.0 if c[PHI_DOT] > 0 else -1.0  # v_r = r phi_dot - x_dot: positive phi_dot coefficient
    c = sign * c
    b = sign * U[:, 0] * s[0]
    return PlantFamily(A0=A0, b=b, c=c, B=B)


def plant_family(p: PlantParams) -> PlantFamily:
    """Alias of :func:`traction_family` (cached per plant)."""
    return _family_cache(p)


_CACHE: dict[PlantParams, PlantFamily] = {}


def _family_cache(p: PlantParams) -> PlantFamily:
    if p not in _CACHE:
        _CACHE[p] = traction_family(p)
    return _CACHE[p]


def _null(M: np.ndarray) -> np.ndarray:
    """Orthonormal basis of ``ker M`` with a relative rank tolerance."""
    return sl.null_space(M, rcond=_NULL_RTOL)


@dataclass(frozen=True)
class TractionFamily:
    r"""Closed loop on the quotient: ``d z_bar/dt = (A0 + k b c^T) z_bar``.

    ``z_bar = S^{-1} T z`` with ``T`` orthonormal rows (``ker T = V0``) and
    ``S`` a diagonal balancing scaling.  Attributes are in these coordinates.

    Attributes
    ----------
    A0, b, c
        Quotient matrices; ``A(k) = A0 + k b c^T``.
    T
        ``(n_q, 7)`` map from plant states to quotient states (balancing included).
    V0
        ``(7, m)`` orthonormal basis of the removed conserved modes.
    G
        ``(2, 7)`` plant-state gain of the controller.
    G0, G1
        Input maps on the quotient for a constant surface: ``G_bar(k) = (G0 + k
        rho G1) / (1 + k rho)`` with ``rho >= 0`` (see :meth:`input_map`).
    u_max
        Current limits ``(i_max_drive, i_max_rw)`` (A).
    """

    name: str
    A0: np.ndarray
    b: np.ndarray
    c: np.ndarray
    T: np.ndarray
    V0: np.ndarray
    G: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    rho: float
    u_max: np.ndarray
    plant: PlantFamily = field(repr=False)

    @property
    def n(self) -> int:
        return self.A0.shape[0]

    @classmethod
    def from_matrices(
        cls,
        A0: np.ndarray,
        b: np.ndarray,
        c: np.ndarray,
        name: str = "",
        G: np.ndarray | None = None,
        u_max: tuple[float, float] = (1.0, 1.0),
        B: np.ndarray | None = None,
    ) -> TractionFamily:
        """A family given directly on its quotient (known-answer cases).

        ``A0`` is the closed loop, ``G`` maps the state to two currents and ``B``
        (``n x 2``) is the open-loop input matrix used by the saturation analysis.
        """
        A0 = np.asarray(A0, float)
        n = A0.shape[0]
        G = np.zeros((2, n)) if G is None else np.asarray(G, float)
        B = np.zeros((n, 2)) if B is None else np.asarray(B, float)
        return cls(
            name=name,
            A0=A0,
            b=np.asarray(b, float),
            c=np.asarray(c, float),
            T=np.eye(n),
            V0=np.zeros((n, 0)),
            G=G,
            G0=G,
            G1=G,
            rho=0.0,
            u_max=np.asarray(u_max, float),
            plant=PlantFamily(A0=A0 - B @ G, b=np.asarray(b, float), c=np.asarray(c, float), B=B),
        )

    def A(self, k: float) -> np.ndarray:
        """``A(k)`` on the quotient; ``k = inf`` gives the no-slip slow system (see :meth:`A_inf`)."""
        if np.isinf(k):
            return self.A_inf()
        return self.A0 + k * np.outer(self.b, self.c)

    @property
    def cb(self) -> float:
        """``c^T b`` (< 0): the fast slip eigenvalue is ``~ k c^T b``."""
        return float(self.c @ self.b)

    def slow_basis(self) -> np.ndarray:
        """Orthonormal basis ``W`` of ``ker c^T`` (the no-slip subspace of the quotient)."""
        return _null(self.c[None, :])

    def A_inf(self) -> np.ndarray:
        """Slow system ``W^T Pi A0 W`` of the no-slip limit (dimension ``n - 1``)."""
        W = self.slow_basis()
        Pi = np.eye(self.n) - np.outer(self.b, self.c) / self.cb
        return W.T @ Pi @ self.A0 @ W

    def eigenvalues(self, k: float) -> np.ndarray:
        """Eigenvalues of ``A(k)`` (``n - 1`` slow ones for ``k = inf``)."""
        return np.linalg.eigvals(self.A(k))

    def input_map(self, k: float) -> np.ndarray:
        """``G_bar(k)``: currents ``u = G_bar(k) z_bar`` for a constant surface ``k`` (from rest with a tilt)."""
        if np.isinf(k):
            return self.G1
        w = k * self.rho
        return (self.G0 + w * self.G1) / (1.0 + w)

    _ARRAYS = ("A0", "b", "c", "T", "V0", "G", "G0", "G1", "u_max")

    def arrays(self) -> dict[str, np.ndarray]:
        """Every matrix of the family as plain arrays (for a bundle; :meth:`from_arrays` reads them back)."""
        out = {k: np.asarray(getattr(self, k), float) for k in self._ARRAYS}
        out["rho"] = np.array(self.rho)
        out.update({f"plant_{k}": np.asarray(getattr(self.plant, k), float) for k in ("A0", "b", "c", "B")})
        return out

    @classmethod
    def from_arrays(cls, name: str, arrays: dict[str, np.ndarray]) -> TractionFamily:
        """The family saved by :meth:`arrays` (a missing matrix names itself)."""
        missing = [k for k in (*cls._ARRAYS, "rho", "plant_A0", "plant_b", "plant_c", "plant_B") if k not in arrays]
        if missing:
            raise KeyError(f"family {name!r} lacks {missing}")
        plant = PlantFamily(**{k: np.asarray(arrays[f"plant_{k}"], float) for k in ("A0", "b", "c", "B")})
        return cls(
            name=name, **{k: np.asarray(arrays[k], float) for k in cls._ARRAYS}, rho=float(arrays["rho"]), plant=plant
        )

    def initial_state(self, tilt_rad: float = 1.0) -> np.ndarray:
        """Quotient coordinates of the rest state with tilt ``tilt_rad`` (``theta`` is state 1 of a plant)."""
        z = np.zeros(self.T.shape[1])
        z[THETA] = tilt_rad
        return self.T @ z


def _conserved_modes(Acl: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Basis of the largest subspace ``V0`` with ``A0 V0 ⊂ V0`` and ``c^T V0 = 0`` built from null chains."""
    n = Acl.shape[0]
    V = np.zeros((n, 0))
    for _ in range(n):
        T = _null(V.T).T if V.shape[1] else np.eye(n)
        Aq = T @ Acl @ T.T
        cq = c @ T.T
        N = _null(np.vstack([Aq, cq[None, :]]))
        if N.shape[1] == 0:
            return V
        V = sl.orth(np.hstack([V, T.T @ N]))
    return V


def _conserved_quantities(Acl: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``W0, W1`` with ``(W0 + k W1)^T (A0 + k b c^T) = 0`` for every ``k`` (affine conserved quantities).

    Solves ``W0^T A0 = 0``, ``W1^T A0 + (W0^T b) c^T = 0``, ``W1^T b = 0`` as
    one null-space problem in ``(W0, W1)``.
    """
    n = Acl.shape[0]
    Z = np.zeros((n, n))
    # unknown x = [w0; w1]; rows: A0^T w0 = 0; A0^T w1 + c (b^T w0) = 0; b^T w1 = 0
    M = np.block(
        [
            [Acl.T, Z],
            [np.outer(c, b), Acl.T],
            [np.zeros((1, n)), b[None, :]],
        ]
    )
    N = _null(M)
    return N[:n], N[n:]


def closed_loop_family(p: PlantParams, G: np.ndarray, name: str = "", balance: bool = True) -> TractionFamily:
    """The closed loop ``u = G z`` on the quotient by its conserved modes.

    Raises
    ------
    ValueError
        If the input on the removed modes cannot be expressed through conserved
        quantities (then the quotient would misstate the currents).
    """
    pf = plant_family(p)
    G = np.asarray(G, float).reshape(2, N_STATES)
    Acl = pf.A0 + pf.B @ G
    V0 = _conserved_modes(Acl, pf.c)
    T = _null(V0.T).T if V0.shape[1] else np.eye(N_STATES)
    A0q, bq, cq = T @ Acl @ T.T, T @ pf.b, pf.c @ T.T
    # input on the quotient: u = G T^T z_bar + G V0 eta, with eta fixed by conserved quantities
    GV = G @ V0
    G0 = G1 = G @ T.T
    rho = 0.0
    if V0.shape[1] and np.linalg.norm(GV) > 1e-9 * max(np.linalg.norm(G), 1.0):
        W0, W1 = _conserved_quantities(Acl, pf.b, pf.c)
        z_tilt = np.zeros(N_STATES)
        z_tilt[THETA] = 1.0
        best = None
        for j in range(W0.shape[1]):
            w0, w1 = W0[:, j], W1[:, j]
            if abs(w0 @ z_tilt) > 1e-9 or abs(w1 @ z_tilt) > 1e-9:
                continue
            a0, a1 = w0 @ V0, w1 @ V0
            if np.linalg.norm(a0) > 1e-9 and np.linalg.norm(a1) > 1e-9:
                best = (w0, w1, a0, a1)
                break
        if best is None:
            raise ValueError("conserved modes carry current but no conserved quantity fixes them")
        w0, w1, a0, a1 = best
        # the V0 direction that carries current, fixed by (w0 + k w1)^T (T^T z_bar + V0 eta) = 0
        _, sg, Vtg = np.linalg.svd(GV)
        vu = Vtg[0]  # eta direction that carries current
        if len(sg) > 1 and sg[1] > 1e-9 * sg[0]:
            raise ValueError("more than one current-carrying conserved mode")
        s0, s1 = a0 @ vu, a1 @ vu
        if s0 * s1 <= 0:
            raise ValueError("conserved quantity changes sign over k; the input map is not a convex combination")
        # eta_u(k) = -(w0 + k w1)^T T^T z_bar / (s0 + k s1)
        h0 = -(T @ w0) / s0
        h1 = -(T @ w1) / s1
        gu = GV @ vu
        G0 = G @ T.T + np.outer(gu, h0)
        G1 = G @ T.T + np.outer(gu, h1)
        rho = s1 / s0
    n = A0q.shape[0]
    S = np.ones(n)
    if balance:
        ref = A0q + ICE_SLOPE * np.outer(bq, cq)
        _, (sc, _perm) = sl.matrix_balance(ref, permute=False, separate=True)
        S = sc
    Si = 1.0 / S
    return TractionFamily(
        name=name,
        A0=Si[:, None] * A0q * S[None, :],
        b=Si * bq,
        c=cq * S,
        T=Si[:, None] * T,
        V0=V0,
        G=G,
        G0=G0 * S[None, :],
        G1=G1 * S[None, :],
        rho=float(rho),
        u_max=np.array([p.i_max_drive, p.i_max_rw]),
        plant=pf,
    )
