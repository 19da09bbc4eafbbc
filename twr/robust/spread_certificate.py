r"""The certificate of the robust design over the campaign's spread, and its NumPy check.

**What is certified.**  The loop ``u = sat(K y)`` on the measured states
``y = [theta, phi, theta_dot, phi_dot, omega]`` (:mod:`twr.robust.polytope`), for
every plant in the primitive box, on

- *slip ground* with any friction in the sector ``0 <= mu(v_r) / v_r <= k_max``, varying
  in time as it likes (frictionless ground, every tolerated ice law, and switching
  between them), in the coordinates ``(y, p)`` of :data:`~twr.robust.polytope.SLIP_STATES`;
- *no-slip ground*;

with a constant COM offset ``beta`` and a constant tilt-sensor bias ``b`` of any size.

**Why any offset.**  The gain annihilates ``w = e_phi - c e_theta``
(``K w = 0``: the wheel-angle gain is ``c`` times the tilt gain).  The sensor reads
``theta + b``, the body balances at ``theta = -beta``, and with ``d = beta - b``
the deviation ``e = y_measured - (d / c) w`` obeys exactly the undisturbed loop
``e_dot = A e + B sat(K e)`` of the linearised model: ``A w = -c A e_theta`` (the
plant does not depend on ``phi``) and ``K w = 0``.  At rest the robot parks its
wheel ``d / c`` rad away, the body at its balance tilt, the RW stopped and both
currents zero, whatever ``d`` and the plant: the wheel angle is the integrator
that the offset needs, and no current is spent holding it (a steady RW spin
against gear friction would be).

**The sets.**  ``E_slip = {(e, p): e' P_s e + gamma p^2 <= 1}`` and
``E_ns = {e: e' P_n e <= 1}`` are contractively invariant for the saturated loop by
the criterion of Hu and Lin (2001): auxiliary gains ``H`` with
``|h_j e| <= i_max_j`` on the set and the Lyapunov inequality
``A_D' P + P A_D + 2 alpha P_y < 0`` for ``A_D = A + B (D K + (I - D) H)`` at every
0/1 diagonal ``D``, every corner of the primitive box and, on slip ground,
``k = 0`` and ``k = k_max`` (``P_y``: the measured-state block; the momentum is
conserved on frictionless ground, so its row of the inequality is identically zero
there, and only the measured-state block is checked at ``k = 0``).  A start inside a
set stays inside, with the currents within Table 1's limits wherever the loop does
not saturate and a saturated current a convex combination of ``K`` and ``H``.

**Not certified** (tested by simulation instead): the nonlinear terms (``sin``,
``cos``, the normal force's variation), the 1 kHz zero-order hold, sensor noise,
tilt drift, IMU delay and pushes.

The checks use the margins of :mod:`twr.robust.checks`, on each inequality
congruence-scaled by the set's extents (which leaves its sign unchanged and its
eigenvalues well scaled).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from twr.params import PlantParams
from twr.robust.checks import REL_MARGIN, check_positive_definite
from twr.robust.polytope import PrimitiveBox, no_slip_model, plant_gain, slip_model

__all__ = [
    "SpreadCertificate",
    "SpreadCheck",
    "SATURATION_VERTICES",
    "STRUCTURE_RTOL",
    "structure_direction",
    "verify_spread",
    "vertex_models",
    "lyapunov_eigs",
    "lyapunov_margins",
]

STRUCTURE_RTOL = 1e-12
"""``|K w| <= STRUCTURE_RTOL |K|``: the gain annihilates the offset direction to rounding."""
_I2 = np.eye(2)
SATURATION_VERTICES: tuple[np.ndarray, ...] = tuple(np.diag(b).astype(float) for b in itertools.product((0, 1),
                                                                                                        repeat=2))
"""The four 0/1 diagonal matrices ``D`` of Hu and Lin's saturation polytope (drive, RW)."""


def structure_direction(c: float) -> np.ndarray:
    """``w = e_phi - c e_theta`` in the measured states: the steady states a COM offset or tilt bias moves to."""
    w = np.zeros(5)
    w[0], w[1] = -c, 1.0
    return w


@dataclass(frozen=True)
class SpreadCertificate:
    """The robust design's gain and the sets that certify it (see the module docstring).

    Attributes
    ----------
    box
        The primitive box (nominal plant and tolerance factors included).
    k_max
        Top of the traction sector on slip ground (s/m).
    c
        Structure ratio: ``K[:, phi] = c K[:, theta]`` (rad of tilt per rad of wheel angle).
    alpha
        Certified decay of the measured-state part of the Lyapunov function (1/s).
    K
        ``(2, 5)`` gain on the measured states (A per rad, rad/s).
    P_slip, gamma, H_slip
        Slip set ``e' P_slip e + gamma p^2 <= 1`` and its auxiliary gain.
    P_no_slip, H_no_slip
        No-slip set and its auxiliary gain.
    rho
        The share of the campaign's tolerances the box covers (:func:`twr.tolerances.scaled`; 1: all of them).
    """

    box: PrimitiveBox
    k_max: float
    c: float
    alpha: float
    K: np.ndarray
    P_slip: np.ndarray
    gamma: float
    H_slip: np.ndarray
    P_no_slip: np.ndarray
    H_no_slip: np.ndarray
    rho: float = 1.0
    notes: dict[str, Any] = field(default_factory=dict, compare=False)

    @property
    def plant(self) -> PlantParams:
        return self.box.plant

    @property
    def u_max(self) -> np.ndarray:
        return np.array([self.plant.i_max_drive, self.plant.i_max_rw])

    @property
    def gain(self) -> np.ndarray:
        """The ``(2, 7)`` plant-state gain (zero on ``x`` and ``x_dot``)."""
        return plant_gain(self.K)

    def deviation(self, y: np.ndarray, d_rad: float) -> np.ndarray:
        """``e = y - (d / c) w``: measured states ``y`` (5,) relative to the steady state of the offset
        ``d = beta - b`` (rad)."""
        return np.asarray(y, float) - (d_rad / self.c) * structure_direction(self.c)

    def level(self, surface: str, y: np.ndarray, d_rad: float, p: float = 0.0) -> float:
        """The Lyapunov level of a state: ``<= 1`` is inside the certified set of ``surface`` (``"slip"`` or
        ``"no_slip"``); ``p`` is the momentum (kg m/s, slip ground only)."""
        e = self.deviation(y, d_rad)
        if surface == "no_slip":
            return float(e @ self.P_no_slip @ e)
        if surface == "slip":
            return float(e @ self.P_slip @ e + self.gamma * p * p)
        raise KeyError(f"unknown certificate surface {surface!r}; known: 'slip', 'no_slip'")

    def tilt_deg(self, surface: str) -> float:
        """Largest tilt deviation from the balance tilt certified from rest with no offset (deg)."""
        P = self.P_no_slip if surface == "no_slip" else self.P_slip
        return math.degrees(1.0 / math.sqrt(P[0, 0]))

    def arrays(self) -> dict[str, np.ndarray]:
        """Every matrix and number of the certificate, and the box (for ``certificates.npz``)."""
        out = {"K": self.K, "P_slip": self.P_slip, "gamma": np.array(self.gamma), "H_slip": self.H_slip,
               "P_no_slip": self.P_no_slip, "H_no_slip": self.H_no_slip, "c": np.array(self.c),
               "alpha": np.array(self.alpha), "k_max": np.array(self.k_max), "rho": np.array(self.rho)}
        out.update(self.box.arrays())
        return {k: np.asarray(v, float) for k, v in out.items()}

    @classmethod
    def from_arrays(cls, arrays: Mapping[str, np.ndarray], box: PrimitiveBox) -> SpreadCertificate:
        """The certificate saved by :meth:`arrays`, on ``box`` (rebuilt by the caller from the plant and factors)."""
        a = {k: np.asarray(v, float) for k, v in arrays.items()}
        return cls(box=box, k_max=float(a["k_max"]), c=float(a["c"]), alpha=float(a["alpha"]), K=a["K"],
                   P_slip=a["P_slip"], gamma=float(a["gamma"]), H_slip=a["H_slip"], P_no_slip=a["P_no_slip"],
                   H_no_slip=a["H_no_slip"], rho=float(a["rho"]) if "rho" in a else 1.0)


@dataclass(frozen=True)
class SpreadCheck:
    """The outcome of :func:`verify_spread`: every check's worst margin (positive is good) and the verdict."""

    ok: bool
    checks: dict[str, float]
    failures: tuple[str, ...]
    vertices: int


def vertex_models(box: PrimitiveBox, k_max: float, no_slip: str = "no_slip"
                  ) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``ground -> (A, B, k)``: the stacked vertex models (slip: every box corner at ``k = 0`` and ``k = k_max``;
    no-slip: every vertex of the polytope, or of the corner hull for ``no_slip="no_slip_hull"``; ``k`` is NaN
    there)."""
    p = box.plant
    slip = [(*slip_model(p, prim, k), k) for prim in box.corners("slip") for k in (0.0, k_max)]
    ns = [(*no_slip_model(p, prim), math.nan) for prim in box.corners(no_slip)]
    return {g: (np.array([m[0] for m in ms]), np.array([m[1] for m in ms]), np.array([m[2] for m in ms]))
            for g, ms in (("slip", slip), ("no_slip", ns))}


def lyapunov_eigs(A: np.ndarray, B: np.ndarray, k: np.ndarray, K: np.ndarray, H: np.ndarray, P5: np.ndarray,
                  gamma: float, alpha: float, D: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """At every vertex: the largest eigenvalue and the norm of the Lyapunov inequality
    ``A_D' P + P A_D + 2 alpha P_y`` congruence-scaled by the set's extents, and the size of its momentum row
    where ``k = 0`` (zero otherwise; the measured block alone is returned there).

    ``A, B`` are stacked ``(N, n, n)``, ``(N, n, 2)`` (``n = 6`` on slip ground, with the momentum; ``n = 5`` on
    no-slip ground, where ``gamma`` is unused).
    """
    n = A.shape[1]
    if n == 6:
        P = np.zeros((6, 6))
        P[:5, :5], P[5, 5] = P5, gamma
        Py = np.zeros((6, 6))
        Py[:5, :5] = P5
        K, H = np.hstack([K, np.zeros((2, 1))]), np.hstack([H, np.zeros((2, 1))])
    else:
        P = Py = np.asarray(P5, float)
    S = np.diag(np.sqrt(np.diag(np.linalg.inv(P))))
    G = D @ K + (_I2 - D) @ H
    Acl = A + B @ G
    L = np.swapaxes(Acl, 1, 2) @ P + P @ Acl + 2.0 * alpha * Py
    M = S @ L @ S
    M = 0.5 * (M + np.swapaxes(M, 1, 2))
    row = np.zeros(len(A))
    if n == 6:
        k0 = k == 0.0
        row[k0] = np.abs(M[k0, 5, :]).max(axis=1)
        lam = np.empty(len(A))
        nrm = np.empty(len(A))
        for mask, sub in ((k0, M[:, :5, :5]), (~k0, M)):
            if mask.any():
                ev = np.linalg.eigvalsh(sub[mask])
                lam[mask], nrm[mask] = ev[:, -1], np.abs(ev).max(axis=1)
        return lam, nrm, row
    ev = np.linalg.eigvalsh(M)
    return ev[:, -1], np.abs(ev).max(axis=1), row


def lyapunov_margins(cert: SpreadCertificate, surface: str) -> tuple[np.ndarray, np.ndarray]:
    """``(margins, ok)`` of every vertex inequality of ``surface`` over the saturation vertices (rows: vertices x D).

    The margin is ``-lambda_max - REL_MARGIN ||M||`` of the scaled inequality (positive is good; the rule of
    :func:`twr.robust.checks.check_negative`); at ``k = 0`` the momentum row must also vanish to that margin.
    """
    if surface not in ("slip", "no_slip"):
        raise KeyError(f"unknown certificate surface {surface!r}; known: 'slip', 'no_slip'")
    A, B, k = vertex_models(cert.box, cert.k_max)[surface]
    P5, H = (cert.P_slip, cert.H_slip) if surface == "slip" else (cert.P_no_slip, cert.H_no_slip)
    margins, oks = [], []
    for D in SATURATION_VERTICES:
        lam, nrm, row = lyapunov_eigs(A, B, k, np.asarray(cert.K, float), np.asarray(H, float),
                                      np.asarray(P5, float), cert.gamma, cert.alpha, D)
        m = -lam - REL_MARGIN * nrm
        margins.append(m)
        oks.append((m > 0) & (row <= REL_MARGIN * np.maximum(nrm, 1e-300)))
    return np.concatenate(margins), np.concatenate(oks)


def verify_spread(cert: SpreadCertificate) -> SpreadCheck:
    """Re-check every inequality of the certificate in NumPy (see the module docstring).

    Checks: ``K w = 0`` to :data:`STRUCTURE_RTOL`; ``P_slip``, ``gamma`` and ``P_no_slip`` positive definite;
    ``|h_j e| <= i_max_j`` on each set (``h_j P^{-1} h_j' <= i_max_j^2``); the Lyapunov inequality at every
    corner of the primitive box, traction end and saturation vertex; ``k_max >= 0``, ``c > 0``, ``alpha >= 0``.
    """
    checks: dict[str, float] = {}
    failures: list[str] = []

    def record(name: str, margin: float, ok: bool) -> None:
        checks[name] = float(margin)
        if not ok:
            failures.append(name)

    K = np.asarray(cert.K, float)
    if K.shape != (2, 5) or not np.all(np.isfinite(K)):
        return SpreadCheck(False, {}, ("gain shape",), 0)
    kw = float(np.abs(K @ structure_direction(cert.c)).max())
    record("structure", STRUCTURE_RTOL * np.abs(K).max() - kw, kw <= STRUCTURE_RTOL * np.abs(K).max())
    record("parameters", min(cert.k_max, cert.c, cert.alpha), cert.k_max >= 0 and cert.c > 0 and cert.alpha >= 0)
    for name, P in (("P_slip", cert.P_slip), ("P_no_slip", cert.P_no_slip)):
        pd = check_positive_definite(np.asarray(P, float))
        record(f"{name}_pd", pd.margin, pd.ok)
    record("gamma", cert.gamma, cert.gamma > 0)
    if failures:
        return SpreadCheck(False, checks, tuple(failures), 0)
    u_max = cert.u_max
    for name, P, H in (("slip", cert.P_slip, cert.H_slip), ("no_slip", cert.P_no_slip, cert.H_no_slip)):
        Qm = np.linalg.inv(np.asarray(P, float))
        for j in range(2):
            h = np.asarray(H, float)[j]
            need = float(h @ Qm @ h)
            record(f"current_{name}_{j}", u_max[j] ** 2 - need, need <= u_max[j] ** 2 * (1.0 - REL_MARGIN))
    n_vertices = 0
    for surface in ("slip", "no_slip"):
        margins, ok = lyapunov_margins(cert, surface)
        n_vertices += len(margins)
        record(f"lyapunov_{surface}_worst", float(margins.min()), bool(ok.all()))
        if not ok.all():
            failures.append(f"lyapunov_{surface}: {int((~ok).sum())} of {len(ok)} vertex inequalities")
    return SpreadCheck(not failures, checks, tuple(failures), n_vertices)
