r"""The uncertainty model of the robust design: how the robot's tolerances enter its linearised model.

**Design coordinates.**  The design feeds back what a robot measures:
``y = [theta, phi, theta_dot, phi_dot, omega]`` (tilt and tilt rate from the IMU,
wheel angle and speed from the encoders, the RW speed), never the ground position
``x`` or speed ``x_dot``.  The plant does not depend on ``x``, so on no-slip
ground (``x = r phi``) these five are the whole state; on slip ground the
horizontal momentum ``p = m_T x_dot + a theta_dot`` is a sixth
(:data:`SLIP_STATES`).  Linearised about upright at rest, with the COM offset
``beta`` entering through ``theta + beta`` (it is the disturbance ``A e_theta beta``):

*slip ground* (friction ``F = mu N``, ``mu = k v_r``, ``N = m_T g``; ``m_T v_r = a theta_dot + s phi_dot - p``)::

    theta_dd = inv_J (a g theta - T_M - T_R - rho F)       J = I_O - a^2 / m_T,  rho = a / m_T
    phi_dd   = inv_I_W (T_M - r F)
    omega_d  = T_R / I_R
    p_dot    = F = k g (a theta_dot + s phi_dot - p)       s = m_T r

*no-slip ground* (``M [theta_dd, phi_dd] = [a g theta - T_M - T_R, T_M]``, ``M = [[I_O, a r], [a r, m_O r^2]]``)::

    theta_dd = n11 (a g theta - T_M - T_R) - n12 T_M        n11 = m_O / D,  n12 = a / (r D)
    phi_dd   = n22 T_M - n12 (a g theta - T_M - T_R)        n22 = I_O / (r^2 D),  D = I_O m_O - a^2
    (a g n11 = g an11 and a g n12 = g an12: the gravity terms)

with ``T_M = k_scale K_d u_d - f_scale B_d (phi_dot - theta_dot)`` and
``T_R = k_scale K_r u_r - f_scale B_r (omega - theta_dot)`` (Eq. 3, gear friction
on the speed relative to the body, as the *geared* reading; ``K_d, K_r, B_d, B_r``
nominal, ``k_scale = K_t``, ``f_scale = K_f`` the tolerance factors).  The tests check
both against CasADi's Jacobians of :func:`twr.dynamics.state_derivative`.

**The polytope.**  The physical parameters enter rationally.  Every entry of
``A``, ``B`` and ``E = A e_theta`` above is a product of distinct *primitives*
(:data:`SLIP_PRIMITIVES`: ``inv_J, a, rho, inv_I_W, r, s, k_scale, f_scale``;
:data:`NO_SLIP_PRIMITIVES`: ``n11, n12, n22, an11, an12, k_scale, f_scale``), each to the
first power, times ``k`` on slip ground: the model is *multi-affine* in the
primitives (affine in each one, or in each group that never multiplies itself).  A
multi-affine function on a product of polytopes is a convex combination of its
values at the products of their vertices, so an LMI that is affine in ``(A, B, E)``
and holds at every such vertex (and at ``k = 0`` and ``k = k_max``) holds for every
plant whose primitives lie in the set.  Treating the primitives as independent
over-bounds the set of plants (conservative, never optimistic).

**The bound, and its check.**  *Slip ground*: the primitives multiply one another,
so their set is over-bounded by a box, each range the extremes at the 64 corners of
the six inertial factors (``k_scale`` and ``f_scale`` are factors themselves), then
searched inside the box for a value beyond them (a fixed scrambled Sobol sample of
``2^13`` points, then SciPy's bounded L-BFGS-B on the primitive's closed form from the
extreme corner, the centre and the most extreme sample points; anything found widens
the range and is recorded in ``PrimitiveBox.interior_extensions``).  *No-slip ground*: the model is affine in the vector
``n = (n11, n12, n22, an11, an12)`` (``an11 = a n11``, ``an12 = a n12``, the gravity
terms; they never multiply one another), so any polytope that holds ``n`` will do;
a box would not (its corner ``n11 n22 < n12^2`` is a mass matrix that is not
positive definite, and no gain stabilises it; and it would pair the largest
gravity with the smallest inertia).  The polytope is the hull of ``n`` at the 64
corners with each facet moved out to the largest value of its normal over the
whole tolerance box (its *support*, searched as the ranges are; every move is
recorded in ``interior_extensions``.  The image of the box is thin in the directions
of ``an11 ~ a n11`` and ``an12 ~ a n12``, and curved, so points inside the box lie
beyond the corner hull's facets by up to 1 % of their offsets: a search from the
corners alone misses them; the sample finds them), so it contains ``n``
of every tolerated plant; its vertices (many: the moved facets cut the hull's
corners), times the corners of ``k_scale`` and ``f_scale``, are the no-slip vertices.  The tests
sample the tolerance box and check every sample lies in both sets.

**The traction sector.**  On slip ground ``k`` is the secant ``mu(v_r) / v_r``: a
law with ``0 <= mu(v) / v <= k_max`` for every ``v`` is a friction that varies in
time within ``[0, k_max]``, and the LMIs are affine in ``k``.  Eq. 2's ice law lies
in the sector of its slope at zero (its slope falls from there and ``mu >= 0``), so
``k_max`` is the largest slope of the tolerated ice laws (:func:`ice_slope_max`).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.optimize import minimize
from scipy.spatial import ConvexHull, HalfspaceIntersection

from twr.friction import PaperFriction
from twr.params import PlantParams
from twr.state import N_STATES, OMEGA, PHI, PHI_DOT, THETA, THETA_DOT, X_DOT, X
from twr.tolerances import (
    ICE_PEAK_SCALE,
    ICE_SHAPE_SCALE,
    PLANT_FACTORS,
    PLANT_TOLERANCES,
    Tolerance,
    factor_range,
    perturbed_ice,
)

__all__ = [
    "MEASURED_STATES",
    "SLIP_STATES",
    "SLIP_PRIMITIVES",
    "NO_SLIP_PRIMITIVES",
    "NO_SLIP_GROUP",
    "INERTIAL_FACTORS",
    "PrimitiveBox",
    "primitive_box",
    "box_from_factors",
    "slip_primitives",
    "no_slip_primitives",
    "slip_model",
    "no_slip_model",
    "plant_gain",
    "measured",
    "momentum",
    "ice_slope_max",
    "is_multi_affine",
]

MEASURED_STATES: tuple[int, ...] = (THETA, PHI, THETA_DOT, PHI_DOT, OMEGA)
"""Plant-state indices of the design coordinates ``y = [theta, phi, theta_dot, phi_dot, omega]``."""
SLIP_STATES: tuple[str, ...] = ("theta", "phi", "theta_dot", "phi_dot", "omega", "p")
"""Design coordinates on slip ground: the five measured states and the horizontal momentum ``p`` (kg m/s)."""
SLIP_PRIMITIVES: tuple[str, ...] = ("inv_J", "a", "rho", "inv_I_W", "r", "s", "k_scale", "f_scale")
NO_SLIP_PRIMITIVES: tuple[str, ...] = ("n11", "n12", "n22", "an11", "an12", "k_scale", "f_scale")
NO_SLIP_GROUP: tuple[str, ...] = ("n11", "n12", "n22", "an11", "an12")
"""The no-slip primitives that enter affinely together (held by one polytope)."""
INERTIAL_FACTORS: tuple[str, ...] = ("m_P", "I_P", "c_P", "m_W", "I_W", "r")
"""The Table 1 factors the inertial primitives depend on (``K_t``, ``K_f`` are primitives themselves)."""

_N = len(MEASURED_STATES)
_WIDEN = 1e-12
"""A value found inside the box beyond the corners by more than this (relative) is recorded as an extension."""
_TH, _PH, _THD, _PHD, _OM, _P = range(6)
SEARCH_SEED = 20100
"""Seed of the search's Sobol sample of the tolerance box (the tests check the sets on another sample)."""
SEARCH_SAMPLE_LOG2 = 13
"""The search samples ``2^13`` points of the box; L-BFGS-B starts from the best corner, the centre and the
``_TOP`` most extreme sample points of each bound."""
_TOP = 3


def _inertial(p: PlantParams, f: Mapping[str, float]) -> dict[str, float]:
    """Masses, inertias and lengths of ``p`` scaled by the inertial factors ``f``."""
    m_P, I_P, c_P = p.m_P * f["m_P"], p.I_P * f["I_P"], p.c_P * f["c_P"]
    m_W, I_W, r = p.m_W * f["m_W"], p.I_W * f["I_W"], p.r * f["r"]
    a = m_P * c_P
    m_T = m_P + m_W
    return {"a": a, "I_O": I_P + m_P * c_P**2, "m_T": m_T, "m_O": I_W / r**2 + m_T, "I_W": I_W, "r": r}


def slip_primitives(p: PlantParams, f: Mapping[str, float]) -> dict[str, float]:
    """The slip-model primitives of the nominal plant ``p`` under the tolerance factors ``f`` (all eight given)."""
    q = _inertial(p, f)
    J = q["I_O"] - q["a"] ** 2 / q["m_T"]
    return {"inv_J": 1.0 / J, "a": q["a"], "rho": q["a"] / q["m_T"], "inv_I_W": 1.0 / q["I_W"], "r": q["r"],
            "s": q["m_T"] * q["r"], "k_scale": float(f["K_t"]), "f_scale": float(f["K_f"])}


def no_slip_primitives(p: PlantParams, f: Mapping[str, float]) -> dict[str, float]:
    """The no-slip-model primitives of the nominal plant ``p`` under the tolerance factors ``f``."""
    q = _inertial(p, f)
    D = q["I_O"] * q["m_O"] - q["a"] ** 2
    n11, n12 = q["m_O"] / D, q["a"] / (q["r"] * D)
    return {"n11": n11, "n12": n12, "n22": q["I_O"] / (q["r"] ** 2 * D), "an11": q["a"] * n11, "an12": q["a"] * n12,
            "k_scale": float(f["K_t"]), "f_scale": float(f["K_f"])}


def _torque_rows(p: PlantParams, prim: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``T_M = tm @ y + um @ u`` and ``T_R = tr @ y + ur @ u`` on the five measured states (Eq. 3)."""
    fs, ks = prim["f_scale"], prim["k_scale"]
    tm = np.zeros(_N)
    tm[_THD], tm[_PHD] = fs * p.b_drive, -fs * p.b_drive
    tr = np.zeros(_N)
    tr[_THD], tr[_OM] = fs * p.b_rw, -fs * p.b_rw
    return tm, tr, np.array([ks * p.k_drive, 0.0]), np.array([0.0, ks * p.k_rw])


def slip_model(p: PlantParams, prim: Mapping[str, float], k: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of the slip model in :data:`SLIP_STATES` at traction slope ``k`` (s/m); ``p`` gives the nominal
    motor constants, ``I_R`` and ``g``."""
    g = p.g
    A = np.zeros((6, 6))
    B = np.zeros((6, 2))
    A[_TH, _THD] = A[_PH, _PHD] = 1.0
    tm, tr, um, ur = _torque_rows(p, prim)
    F = np.zeros(6)  # F = k g (a theta_dot + s phi_dot - p)
    F[_THD], F[_PHD], F[_P] = k * g * prim["a"], k * g * prim["s"], -k * g
    grav = np.zeros(6)
    grav[_TH] = g * prim["a"]
    tm6, tr6 = np.r_[tm, 0.0], np.r_[tr, 0.0]
    A[_THD] = prim["inv_J"] * (grav - tm6 - tr6) - prim["rho"] * prim["inv_J"] * F
    A[_PHD] = prim["inv_I_W"] * tm6 - prim["r"] * prim["inv_I_W"] * F
    A[_OM] = tr6 / p.I_R
    A[_P] = F
    B[_THD] = -prim["inv_J"] * (um + ur)
    B[_PHD] = prim["inv_I_W"] * um
    B[_OM] = ur / p.I_R
    return A, B


def no_slip_model(p: PlantParams, prim: Mapping[str, float]) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of the no-slip model in the five measured states."""
    A = np.zeros((_N, _N))
    B = np.zeros((_N, 2))
    A[_TH, _THD] = A[_PH, _PHD] = 1.0
    tm, tr, um, ur = _torque_rows(p, prim)
    q1, q2 = -tm - tr, tm  # generalised forces on theta and phi (gravity apart: a g theta on theta)
    b1, b2 = -(um + ur), um
    n11, n12, n22 = prim["n11"], prim["n12"], prim["n22"]
    A[_THD] = n11 * q1 - n12 * q2
    A[_PHD] = n22 * q2 - n12 * q1
    A[_THD, _TH] += p.g * prim["an11"]
    A[_PHD, _TH] -= p.g * prim["an12"]
    A[_OM] = tr / p.I_R
    B[_THD] = n11 * b1 - n12 * b2
    B[_PHD] = n22 * b2 - n12 * b1
    B[_OM] = ur / p.I_R
    return A, B


def ice_slope_max(peak: Tolerance = ICE_PEAK_SCALE, shape: Tolerance = ICE_SHAPE_SCALE) -> float:
    """The largest slope at zero (s/m) of the tolerated ice laws: both factors at their tops (slope = peak x shape x
    Eq. 2's ``C1 A1 - C2 A2``)."""
    law: PaperFriction = perturbed_ice(factor_range(peak)[1], factor_range(shape)[1])
    return float(law.slope_at_zero)


@dataclass(frozen=True)
class PrimitiveBox:
    """The box of primitives that covers a tolerance box of the nominal plant ``plant``.

    Attributes
    ----------
    plant
        The nominal plant (Table 1 under the design's reading).
    factors
        ``name -> (low, high)`` of each Table 1 factor (:data:`twr.tolerances.PLANT_FACTORS`).
    slip, no_slip
        ``primitive -> (low, high)``.
    interior_extensions
        Primitives whose range a search inside the box widened beyond the corner values (with the amount).
    """

    plant: PlantParams
    factors: dict[str, tuple[float, float]]
    slip: dict[str, tuple[float, float]]
    no_slip: dict[str, tuple[float, float]]
    n_halfspaces: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 6)))
    n_vertices: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 5)))
    n_corner_hull: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 5)))
    interior_extensions: dict[str, float] = field(default_factory=dict)

    def corners(self, model: str) -> Iterator[dict[str, float]]:
        """Every vertex of the ``"slip"`` box (``2^8``) or of the ``"no_slip"`` polytope (``n``-vertices times the
        corners of ``k_scale`` and ``f_scale``); ``"no_slip_hull"``: the same with the vertices of the corner hull
        only (inside the polytope, by up to 1 % in its thin directions: sets fitted to these alone did not extend to
        the polytope, so the synthesis and the certificate both use the polytope's vertices)."""
        if model == "slip":
            names = list(self.slip)
            for values in itertools.product(*(self.slip[n] for n in names)):
                yield dict(zip(names, values, strict=True))
            return
        if model not in ("no_slip", "no_slip_hull"):
            raise KeyError(f"unknown model {model!r}; known: 'slip', 'no_slip', 'no_slip_hull'")
        rest = ("k_scale", "f_scale")
        for v in (self.n_vertices if model == "no_slip" else self.n_corner_hull):
            for values in itertools.product(*(self.no_slip[n] for n in rest)):
                yield {**dict(zip(NO_SLIP_GROUP, map(float, v), strict=True)), **dict(zip(rest, values, strict=True))}

    def contains(self, factors: Mapping[str, float], rtol: float = 1e-12) -> bool:
        """Whether the plant of these tolerance factors has its primitives in the sets of both models."""
        f = {k: float(factors.get(k, 1.0)) for k in self.factors}
        ps, pn = slip_primitives(self.plant, f), no_slip_primitives(self.plant, f)
        for prim, ranges in ((ps, self.slip), (pn, {k: self.no_slip[k] for k in ("k_scale", "f_scale")})):
            for name, (lo, hi) in ranges.items():
                if not (lo - rtol * abs(lo) <= prim[name] <= hi + rtol * abs(hi)):
                    return False
        n = np.array([pn[k] for k in NO_SLIP_GROUP])
        H = self.n_halfspaces
        return bool(np.all(H[:, :-1] @ n <= H[:, -1] + rtol * np.maximum(np.abs(H[:, -1]), 1.0)))

    @classmethod
    def from_arrays(cls, plant: PlantParams, arrays: Mapping[str, np.ndarray]) -> PrimitiveBox:
        """The sets saved by :meth:`arrays` (not recomputed: :func:`primitive_box` rebuilds them to compare)."""
        fr = np.asarray(arrays["factor_ranges"], float)
        sr = np.asarray(arrays["slip_ranges"], float)
        nr = np.asarray(arrays["no_slip_ranges"], float)
        return cls(plant=plant, factors={k: (float(a), float(b)) for k, (a, b) in zip(PLANT_FACTORS, fr, strict=True)},
                   slip={k: (float(a), float(b)) for k, (a, b) in zip(SLIP_PRIMITIVES, sr, strict=True)},
                   no_slip={k: (float(a), float(b)) for k, (a, b) in zip(NO_SLIP_PRIMITIVES, nr, strict=True)},
                   n_halfspaces=np.asarray(arrays["no_slip_halfspaces"], float),
                   n_vertices=np.asarray(arrays["no_slip_vertices"], float),
                   n_corner_hull=np.asarray(arrays["no_slip_corner_hull"], float))

    def arrays(self) -> dict[str, np.ndarray]:
        """The sets as arrays (for a bundle): factor and primitive ranges in the orders of this module, the
        no-slip polytope's halfspaces ``nu . n <= h`` (rows ``[nu, h]``) and vertices."""
        return {
            "factor_ranges": np.array([self.factors[k] for k in self.factors], float),
            "slip_ranges": np.array([self.slip[k] for k in SLIP_PRIMITIVES], float),
            "no_slip_ranges": np.array([self.no_slip[k] for k in NO_SLIP_PRIMITIVES], float),
            "no_slip_halfspaces": np.asarray(self.n_halfspaces, float),
            "no_slip_vertices": np.asarray(self.n_vertices, float),
            "no_slip_corner_hull": np.asarray(self.n_corner_hull, float),
        }


def _search_interior(fun, lo: np.ndarray, hi: np.ndarray, starts: list[np.ndarray], sense: float) -> float:
    """The most extreme ``sense * fun`` found by bounded L-BFGS-B from each start (``sense`` +1: max, -1: min)."""
    best = -math.inf
    for x0 in starts:
        res = minimize(lambda x: -sense * fun(x), x0, method="L-BFGS-B", bounds=list(zip(lo, hi, strict=True)))
        best = max(best, -float(res.fun))
    return sense * best


def primitive_box(p: PlantParams, tolerances: tuple[Tolerance, ...] = PLANT_TOLERANCES) -> PrimitiveBox:
    """The primitive sets covering the tolerance box around ``p`` (the module docstring gives the bound and its check).

    Raises
    ------
    ValueError
        A tolerance that is not one of the eight Table 1 factors, or one missing.
    """
    return box_from_factors(p, tuple((t.name, factor_range(t)) for t in tolerances))


@lru_cache(maxsize=8)
def box_from_factors(p: PlantParams, factor_ranges: tuple[tuple[str, tuple[float, float]], ...]) -> PrimitiveBox:
    """:func:`primitive_box` from the factor ranges ``((name, (low, high)), ...)`` themselves (cached)."""
    factors = {name: (float(lo), float(hi)) for name, (lo, hi) in factor_ranges}
    needed = (*INERTIAL_FACTORS, "K_t", "K_f")
    if set(factors) != set(needed) or len(factors) != len(factor_ranges):
        raise ValueError(f"the plant polytope needs exactly the tolerances {list(needed)}, got {list(factors)}")
    for name, (lo, hi) in factors.items():
        if not (0.0 < lo <= hi and math.isfinite(hi)):
            raise ValueError(f"tolerance factor range of {name!r} must satisfy 0 < low <= high, got ({lo}, {hi})")
    lo = np.array([factors[k][0] for k in INERTIAL_FACTORS])
    hi = np.array([factors[k][1] for k in INERTIAL_FACTORS])
    corners = [np.array(c) for c in itertools.product(*zip(lo, hi, strict=True))]
    sample = _sample(lo, hi)
    extensions: dict[str, float] = {}

    def box_of(prims, names: tuple[str, ...]) -> dict[str, tuple[float, float]]:
        out: dict[str, tuple[float, float]] = {}
        unit = {"K_t": 1.0, "K_f": 1.0}
        for name in names:
            if name in ("k_scale", "f_scale"):
                out[name] = factors["K_t" if name == "k_scale" else "K_f"]
                continue

            def fun(x: np.ndarray, name: str = name) -> float:
                return prims(p, {**dict(zip(INERTIAL_FACTORS, x, strict=True)), **unit})[name]

            vals = np.array([fun(c) for c in corners])
            cmin, cmax = float(vals.min()), float(vals.max())
            svals = prims(p, {**dict(zip(INERTIAL_FACTORS, sample.T, strict=True)), **unit})[name]
            order = np.argsort(svals)
            starts = [corners[int(vals.argmin())], 0.5 * (lo + hi), *sample[order[:_TOP]]]
            imin = min(_search_interior(fun, lo, hi, starts, -1.0), float(svals.min()))
            starts = [corners[int(vals.argmax())], 0.5 * (lo + hi), *sample[order[-_TOP:]]]
            imax = max(_search_interior(fun, lo, hi, starts, +1.0), float(svals.max()))
            if imin < cmin - _WIDEN * abs(cmin):
                extensions[f"{name}_min"] = cmin - imin
            if imax > cmax + _WIDEN * abs(cmax):
                extensions[f"{name}_max"] = imax - cmax
            out[name] = (min(cmin, imin), max(cmax, imax))
        return out

    slip = box_of(slip_primitives, SLIP_PRIMITIVES)
    no_slip = box_of(no_slip_primitives, NO_SLIP_PRIMITIVES)
    H, V, C = _n_polytope(p, lo, hi, corners, sample, extensions)
    return PrimitiveBox(plant=p, factors=factors, slip=slip, no_slip=no_slip, n_halfspaces=H, n_vertices=V,
                        n_corner_hull=C, interior_extensions=extensions)


def _n_of(p: PlantParams, x: np.ndarray) -> np.ndarray:
    """``n`` of the inertial factors ``x`` (6,), or of columns of factors ``(6, m)`` (then ``(5, m)``)."""
    q = no_slip_primitives(p, {**dict(zip(INERTIAL_FACTORS, x, strict=True)), "K_t": 1.0, "K_f": 1.0})
    return np.array([q[k] for k in NO_SLIP_GROUP])


def _sample(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The search's fixed sample of the inertial factor box (scrambled Sobol, seed :data:`SEARCH_SEED`)."""
    from scipy.stats import qmc

    u = qmc.Sobol(d=len(lo), scramble=True, seed=SEARCH_SEED).random_base2(SEARCH_SAMPLE_LOG2)
    return lo + u * (hi - lo)


def _n_polytope(p: PlantParams, lo: np.ndarray, hi: np.ndarray, corners: list[np.ndarray], sample: np.ndarray,
                extensions: dict[str, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Halfspaces ``[nu, h]`` and vertices of the polytope holding ``n`` (:data:`NO_SLIP_GROUP`) over the tolerance
    box (the corner hull's facets, each moved out to its support over the box), and the corner hull's vertices."""
    pts = np.array([_n_of(p, c) for c in corners])
    ns = _n_of(p, sample.T).T
    hull = ConvexHull(pts)
    rows = []
    for i, eq in enumerate(hull.equations):
        nu, b = eq[:-1], -eq[-1]  # nu . x <= b on the hull
        best = corners[int((pts @ nu).argmax())]
        sv = ns @ nu
        starts = [best, *sample[np.argsort(sv)[-_TOP:]]]
        h = max(_search_interior(lambda x, nu=nu: float(nu @ _n_of(p, x)), lo, hi, starts, +1.0), float(sv.max()))
        if h > b + _WIDEN * max(abs(b), 1.0):
            extensions[f"n_facet_{i}"] = float(h - b)
        rows.append(np.r_[nu, max(h, b)])
    H = np.array(rows)
    hs = HalfspaceIntersection(np.column_stack([H[:, :-1], -H[:, -1]]), pts[hull.vertices].mean(axis=0))
    V = hs.intersections
    scale = np.abs(V).max(axis=0)
    V = V[np.unique(np.round(V / scale, 10), axis=0, return_index=True)[1]]
    C = pts[hull.vertices]
    return H, V[np.lexsort(V.T[::-1])], C[np.lexsort(C.T[::-1])]


def is_multi_affine(model, names: tuple[str, ...], base: Mapping[str, float], rtol: float = 1e-9) -> bool:
    """Numerical check that ``model(prim)`` is affine in each primitive separately (second differences vanish).

    ``model`` maps a primitive mapping to an array; each primitive is moved to ``0.5`` and ``2`` times its
    value in ``base`` and the three values must lie on a line.
    """
    for name in names:
        v = base[name]
        m0, m1, m2 = (np.asarray(model({**base, name: s * v}), float) for s in (0.5, 1.0, 2.0))
        # affine in the primitive: m(2v) - m(v) = 2 (m(v) - m(v/2))
        if not np.allclose(m2 - m1, 2.0 * (m1 - m0), rtol=rtol, atol=rtol * max(np.abs(m1).max(), 1.0)):
            return False
    return True


def plant_gain(K: np.ndarray) -> np.ndarray:
    """The ``(2, 7)`` plant-state gain of a gain on the measured states (zero on ``x`` and ``x_dot``)."""
    K = np.asarray(K, float).reshape(2, _N)
    G = np.zeros((2, N_STATES))
    G[:, list(MEASURED_STATES)] = K
    assert not G[:, [X, X_DOT]].any()
    return G


def measured(z: np.ndarray) -> np.ndarray:
    """The design coordinates ``y`` of a plant state ``z`` (7,) or of rows of states."""
    return np.asarray(z, float)[..., list(MEASURED_STATES)]


def momentum(p: PlantParams, z: np.ndarray) -> np.ndarray | float:
    """Linearised horizontal momentum ``m_T x_dot + a theta_dot`` (kg m/s) of plant states ``z``."""
    z = np.asarray(z, float)
    return p.m_T * z[..., X_DOT] + p.a * z[..., THETA_DOT]
