r"""Eigenvalue sweep of ``A(k) = A0 + k b c^T`` and its exact stability boundaries.

The characteristic polynomial is affine in ``k``:
``det(sI - A(k)) = D(s) - k N(s)`` with ``D = det(sI - A0)`` and
``N = D - det(sI - A0 - b c^T)`` (a root locus in ``k``).  An eigenvalue
crosses the imaginary axis at ``s = j w`` where ``D(jw) = k N(jw)`` with
``k`` real: ``Im(D(jw) conj(N(jw))) = 0``, a real polynomial in ``w``.  Each
real root ``w >= 0`` with a real ``k >= 0`` is a candidate; it is refined by
Brent's method on the spectral abscissa and kept if the abscissa changes
sign there (``w = 0``: a real crossing, ``w > 0``: a Hopf crossing).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from twr.robust.uncertainty import TractionFamily

__all__ = ["Crossing", "EigenSweep", "spectral_abscissa", "stability_boundaries", "eigen_sweep", "stable_intervals"]


def spectral_abscissa(fam: TractionFamily, k: float) -> float:
    """``max Re(eig A(k))``; ``k = inf``: of the slow no-slip system."""
    return float(np.max(fam.eigenvalues(k).real))


@dataclass(frozen=True)
class Crossing:
    """An eigenvalue on the imaginary axis at ``k`` (frequency ``omega`` rad/s)."""

    k: float
    omega: float
    kind: str  # "hopf" or "real"
    direction: str  # "stabilising" or "destabilising" as k increases


def _char_polys(fam: TractionFamily) -> tuple[np.ndarray, np.ndarray]:
    D = np.poly(fam.A0)
    N = D - np.poly(fam.A0 + np.outer(fam.b, fam.c))
    return D, N


def _poly_jw(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Real and imaginary parts of ``p(jw)`` as real polynomials in ``w``."""
    n = len(p) - 1
    re = np.zeros(n + 1)
    im = np.zeros(n + 1)
    for i, coef in enumerate(p):
        power = n - i
        unit = 1j**power
        idx = n - power
        re[idx] += coef * unit.real
        im[idx] += coef * unit.imag
    return re, im


def stability_boundaries(fam: TractionFamily, k_max: float = 1e9) -> list[Crossing]:
    """Every ``k`` in ``[0, k_max]`` at which an eigenvalue crosses the imaginary axis."""
    D, N = _char_polys(fam)
    Dr, Di = _poly_jw(D)
    Nr, Ni = _poly_jw(np.concatenate([np.zeros(len(D) - len(N)), N]))
    # Im(D conj N) = Di Nr - Dr Ni
    cross = np.polysub(np.polymul(Di, Nr), np.polymul(Dr, Ni))
    roots = np.roots(np.trim_zeros(cross, "f")) if np.any(cross) else np.array([])
    omegas = sorted({float(abs(r.real)) for r in roots if abs(r.imag) <= 1e-7 * max(1.0, abs(r))} | {0.0})
    out: list[Crossing] = []
    for w in omegas:
        s = 1j * w
        n_val = np.polyval(N, s)
        if abs(n_val) < 1e-14 * max(1.0, abs(np.polyval(D, s))):
            continue
        kc = np.polyval(D, s) / n_val
        if abs(kc.imag) > 1e-6 * max(1.0, abs(kc.real)) or not (0.0 < kc.real <= k_max):
            continue
        k0 = float(kc.real)
        lo, hi = k0 * (1 - 1e-3), k0 * (1 + 1e-3)
        a_lo, a_hi = spectral_abscissa(fam, lo), spectral_abscissa(fam, hi)
        if a_lo * a_hi >= 0:
            continue  # touches the axis without crossing, or another eigenvalue dominates
        k_ref = brentq(lambda k: spectral_abscissa(fam, k), lo, hi, xtol=1e-14 * k0, rtol=1e-13)
        out.append(
            Crossing(
                k=float(k_ref),
                omega=w,
                kind="real" if w < 1e-9 else "hopf",
                direction="stabilising" if a_lo > 0 else "destabilising",
            )
        )
    out.sort(key=lambda c: c.k)
    unique: list[Crossing] = []
    for c in out:  # +-w roots of the same crossing
        if not unique or abs(c.k - unique[-1].k) > 1e-9 * c.k:
            unique.append(c)
    return unique


def stable_intervals(fam: TractionFamily, crossings: list[Crossing] | None = None) -> list[tuple[float, float]]:
    """Maximal intervals of ``k`` in ``[0, inf]`` on which ``A(k)`` is Hurwitz (``inf`` = no-slip limit)."""
    crossings = stability_boundaries(fam) if crossings is None else crossings
    edges = [0.0] + [c.k for c in crossings] + [np.inf]
    out: list[tuple[float, float]] = []
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        mid = (lo + hi) / 2 if np.isfinite(hi) else (max(lo, 1.0) * 10.0)
        if lo == 0.0 and np.isfinite(hi):
            mid = hi / 2
        if spectral_abscissa(fam, mid) < 0:
            if out and out[-1][1] == lo:
                out[-1] = (out[-1][0], hi)
            else:
                out.append((lo, hi))
    return out


@dataclass(frozen=True)
class EigenSweep:
    """Eigenvalues of ``A(k)`` on a grid of ``k`` (the last entry is the no-slip limit)."""

    k: np.ndarray
    eigenvalues: np.ndarray  # (len(k), n); the inf row has a NaN for the fast eigenvalue
    abscissa: np.ndarray
    crossings: tuple[Crossing, ...]
    abscissa_inf: float


def eigen_sweep(fam: TractionFamily, k_grid: np.ndarray | None = None) -> EigenSweep:
    """Sweep ``k`` over ``[0] + logspace(-4, 6)`` and the exact no-slip limit."""
    if k_grid is None:
        k_grid = np.concatenate([[0.0], np.logspace(-4, 6, 401)])
    eig = np.array([np.sort_complex(fam.eigenvalues(k)) for k in k_grid])
    return EigenSweep(
        k=np.asarray(k_grid, float),
        eigenvalues=eig,
        abscissa=eig.real.max(axis=1),
        crossings=tuple(stability_boundaries(fam)),
        abscissa_inf=spectral_abscissa(fam, np.inf),
    )
