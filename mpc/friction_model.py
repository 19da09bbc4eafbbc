r"""The NMPC's traction law from a friction estimate: the paper's ice law scaled in amplitude and slip speed.

The observer (:class:`twr.estimation.TractionEstimate`) reports a slope of
``mu(v_r)`` at zero slip and a predicted peak coefficient.  The prediction model
of :class:`mpc.problem.OCP` on the ``"ice"`` surface has the paper's Eq. 2 with
its coefficients as parameters, so the estimate enters it as a law of that
family::

    mu_{s,a}(v_r) = s mu_ice(a v_r):   C1, C2 -> s C1, s C2;   A1, A2 -> a A1, a A2

with ``mu_ice`` the ice law of Sec. 2.3 (:data:`twr.friction.ICE`).  Its slope
at zero is ``s a k_ice``, its peak ``s mu_peak_ice`` at the slip
``v_peak_ice / a``, and its shape (the ratio of peak to large-slip limit, the
fall past the peak) the ice's.  The two numbers the observer estimates fix the
two scales::

    s = mu_peak_hat / mu_peak_ice,     a = k_hat / (s k_ice)

so the model's slope and peak are the estimate's: the slope is what the
balancing near zero slip feels, the peak what bounds the traction when the
wheel spins.  The family is the one the paper gives and that contains the
truth on ice exactly (``s = a = 1``); the dry law of :mod:`twr.course` is not in
it (its peak-to-limit ratio differs), so on dry ground the model is an
approximation through two matched numbers.  A zero slope gives ``a = 0``,
i.e. ``mu = 0`` at every slip (the frictionless model); a zero peak gives
``s = 0``, ``mu = 0`` too.

**Stiffness.**  The slip mode of the linearised plant has an eigenvalue nearly
proportional to the traction slope (:func:`slip_eigenvalue`, geared robot:
-37 1/s at the ice's 0.195 s/m, -141 1/s at 1 s/m, -1596 1/s on the dry law's
12 s/m).  The NMPC integrates its prediction with ``MPCConfig.substeps``
classical RK4 steps of ``h = dt / substeps`` (10 ms at 50 Hz and 2 steps),
whose stability function ``R(lambda h)`` (:func:`rk4_factor`) is below 1 in
modulus only for ``lambda h > -2.79`` and follows ``exp(lambda h)`` only for
``|lambda h|`` up to about 1.  Measured on the problem's own interval map
(:func:`slip_resolution`: the eigenvalue of its discrete model ``A_d``, by AD,
against ``exp(lambda dt)``), the decay of the slip mode over one interval is
off by 0.2 % at 0.5 s/m, 2 % at 1 s/m, 11 % at 1.5 s/m, and at 2 s/m the mode
is nearly undamped (0.84 per interval instead of 0.004); beyond about 2.2 s/m
it grows.  The dry ground's 12 s/m would give a prediction that diverges by a
factor 4.6e6 per interval.  The model's slope is therefore capped
(:func:`resolved_slope`) at the largest slope whose decay is within
:data:`RESOLUTION_TOL` (5 %): 1.27 s/m at 50 Hz with 2 substeps (``lambda``
about -170 1/s, a 6 ms time constant).  Above the cap the slip decays within
one 20 ms interval in the model as in the plant, so the capped model is a
nearly no-slip model that the integrator resolves.  Capping keeps one problem
(its warm start kept from period to period), where switching to the no-slip
problem above a threshold would change the problem's structure (another
compiled function, a cold start at every switch) and a finer integrator would
make every period's preparation more expensive.
"""

from __future__ import annotations

import math

import numpy as np

from mpc.problem import OCP
from twr.friction import ICE, PaperFriction
from twr.linearize import linearize
from twr.params import PlantParams
from twr.surfaces import Surface

__all__ = ["ICE_PEAK", "ICE_SLOPE", "RESOLUTION_TOL", "scaled_ice", "estimated_law", "slip_eigenvalue",
           "rk4_factor", "slip_resolution", "resolved_slope"]

ICE_SLOPE: float = ICE.slope_at_zero
"""Slope of the ice law at zero slip (s/m): 0.195."""
ICE_PEAK: float = ICE.peak[1]
"""Peak coefficient of the ice law (about 0.0425)."""
RESOLUTION_TOL: float = 0.05
"""Largest relative error of the RK4 discrete slip eigenvalue against ``exp(lambda dt)`` the cap accepts."""


def scaled_ice(s: float, a: float, name: str = "estimated") -> PaperFriction:
    """``mu(v_r) = s mu_ice(a v_r)``: the ice law scaled by ``s`` in amplitude and ``a`` in slip speed."""
    if not (math.isfinite(s) and math.isfinite(a) and s >= 0 and a >= 0):
        raise ValueError(f"scales must be finite and >= 0, got s={s!r}, a={a!r}")
    return PaperFriction(C1=s * ICE.C1, C2=s * ICE.C2, A1=a * ICE.A1, A2=a * ICE.A2, name=name)


def estimated_law(slope: float, mu_peak: float, *, max_slope: float = math.inf,
                  name: str = "estimated") -> PaperFriction:
    """The scaled ice law with slope ``min(slope, max_slope)`` at zero slip and peak ``mu_peak``.

    Parameters
    ----------
    slope
        Estimated ``d mu / d v_r`` at zero slip (s/m); negative values are taken as zero.
    mu_peak
        Estimated peak coefficient; negative values are taken as zero.
    max_slope
        The cap of the model's slope (:func:`resolved_slope`).

    Returns
    -------
    PaperFriction
        ``s = mu_peak / ICE_PEAK``, ``a = slope / (s ICE_SLOPE)`` (see the module docstring); all
        coefficients zero (``mu = 0``) when the peak is zero.
    """
    if not (math.isfinite(slope) and math.isfinite(mu_peak)) or math.isnan(max_slope) or max_slope < 0:
        raise ValueError(f"need a finite slope and peak and a cap >= 0, got {slope!r}, {mu_peak!r}, {max_slope!r}")
    k = min(max(slope, 0.0), max_slope)
    s = max(mu_peak, 0.0) / ICE_PEAK
    if s == 0.0:
        return scaled_ice(0.0, 0.0, name)
    return scaled_ice(s, k / (s * ICE_SLOPE), name)


def slip_eigenvalue(p: PlantParams, law: PaperFriction) -> float:
    """The eigenvalue of most negative real part of the plant linearised upright with ``law`` (1/s).

    With a traction slope well above the ice's it is the slip mode's (real), nearly proportional to the slope.
    """
    lam = np.linalg.eigvals(linearize(p, Surface("model", "slip", law)).A)
    return float(lam[np.argmin(lam.real)].real)


def rk4_factor(lam_h: complex) -> complex:
    """Stability function of one classical RK4 step, ``R(lambda h) = sum_{j<=4} (lambda h)^j / j!``."""
    return sum(lam_h**j / math.factorial(j) for j in range(5))


def slip_resolution(ocp: OCP, p: PlantParams, law: PaperFriction) -> dict[str, float]:
    """How the problem's interval map ``F`` resolves the slip mode of ``law``.

    Returns
    -------
    dict
        ``lambda``: the continuous eigenvalue (:func:`slip_eigenvalue`, 1/s); ``exact``: ``exp(lambda dt)``;
        ``discrete``: the eigenvalue of the problem's own discrete model ``A_d`` (by AD) closest to
        ``R(lambda h)^substeps``; ``rk4_theory``: that power; ``rel_error``: ``|discrete - exact| / (1 - exact)``,
        the relative error of the mode's decay over one interval.
    """
    lam = slip_eigenvalue(p, law)
    A, _ = ocp.linear_model(p, law)
    h = ocp.cfg.dt / ocp.cfg.substeps
    theory = rk4_factor(lam * h) ** ocp.cfg.substeps
    mu = np.linalg.eigvals(A)
    disc = mu[np.argmin(np.abs(mu - theory))]
    exact = math.exp(lam * ocp.cfg.dt)
    return {"lambda": lam, "exact": exact, "discrete": float(disc.real), "rk4_theory": float(theory.real),
            "rel_error": float(abs(disc - exact) / (1.0 - exact))}


def resolved_slope(ocp: OCP, p: PlantParams, tol: float = RESOLUTION_TOL, hi: float = 50.0) -> float:
    """The largest model slope (s/m) whose slip mode the problem's RK4 resolves within ``tol`` (bisection).

    ``ocp``: a problem whose law's coefficients are parameters.  The slip mode is that of the ice law scaled
    in slip speed (:func:`scaled_ice` with ``s = 1``); the error grows with the slope over the bisection
    range (checked in the tests).

    Raises
    ------
    ValueError
        If even the ice law's slip mode is not resolved.
    """
    def ok(k: float) -> bool:
        return slip_resolution(ocp, p, scaled_ice(1.0, k / ICE_SLOPE))["rel_error"] <= tol

    lo = ICE_SLOPE
    if not ok(lo):
        raise ValueError("the problem's integrator does not resolve even the ice law's slip mode")
    if ok(hi):
        return hi
    while hi - lo > 1e-3 * lo:
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo
