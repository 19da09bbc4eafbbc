"""Bounds on the frontier and the controllers' own search: closed forms, constant current, the recovery bisection."""

from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca
import numpy as np

from study.common.recovery import largest_recovered_tilt
from twr.linearize import linearize
from twr.lqr import design, tuned_weights
from twr.params import PlantParams
from twr.recoverability import (
    FALL_DEG,
    TILT_CAP_DEG,
    Actuators,
    interval_functions,
    linear_frontier_deg,
    model_vector,
)
from twr.simulate import SimConfig
from twr.surfaces import get_surface

__all__ = ["CONTROLLER_ACTUATORS", "SIM", "reduced_linear_model", "linear_bound_deg", "constant_current_deg",
           "controller_recovered_tilt"]

CONTROLLER_ACTUATORS: dict[str, Actuators] = {
    "baseline": "drive",
    "low_friction": "drive",
    "reaction_wheel": "drive+rw",
}

"""The actuators each paper controller uses (``reaction_wheel``: drive + RW)."""

SIM = SimConfig()  # the study's runs: 10 s at 1 kHz, RK4, fall at 45 deg


def reduced_linear_model(p: PlantParams, surface: str) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` upright on ``(theta, x_dot, theta_dot, phi_dot, omega)`` (``x``, ``phi`` do not enter)."""
    lin = linearize(p, get_surface(surface))
    idx = [1, 3, 4, 5, 6]
    return lin.A[np.ix_(idx, idx)], lin.B[idx]


def linear_bound_deg(p: PlantParams, surface: str, actuators: Actuators) -> float:
    r"""The exact frontier of the model linearised upright (deg; may exceed the nonlinear range).

    Derivation.  Linearised, ``r_dot = A r + B u`` has one unstable eigenvalue
    ``lambda`` (the body falling); let ``l`` be its left eigenvector
    (``l A = lambda l``).  The mode ``m = l r`` obeys ``m_dot = lambda m + l B u``,
    so ``m(t) e^{-lambda t} = m_0 + int_0^t e^{-lambda s} l B u(s) ds``.  The
    trajectory stays bounded (and so can reach upright) only if the integral
    reaches ``-m_0``; with ``|u_j| <= i_j`` it is at most
    ``sum_j |l B_j| i_j / lambda`` in size, attained by constant maximal currents.
    From rest at ``theta_0``, ``m_0 = l_theta theta_0``, so::

        theta_max = sum_j |l B_j| i_j / (lambda |l_theta|).

    The other modes are stable or marginal (momentum, a lossless wheel's speed),
    so the condition is also sufficient (null controllability with bounded
    inputs).  ``l`` carries everything the linear model knows: the wheel's
    spin-up through gear friction, the friction's coupling to the body rate and,
    on ice, the traction slope.  For the frictionless body with one actuator of
    torque constant ``k``, gear friction ``b`` and rotor inertia ``I``, neglecting
    the body rate in the friction speed, it reduces to the time-weighted
    capacity of :func:`study.reproduce_paper.budget.budget`: ``theta_max = k i I / ((b + lambda I) J lambda)``.
    """
    return linear_frontier_deg(p, surface, actuators)  # the one implementation (start, push and COM offset zero)


@lru_cache(maxsize=16)
def _rollout(
    surface: str, actuators: Actuators, friction_speed: str, step_s: float = 0.005, duration_s: float = 2.0
) -> ca.Function:
    """``theta`` at every step of the plant under constant currents: ``(r0, u, model) -> (1, n)``."""
    step = interval_functions(surface, 2 if actuators == "drive+rw" else 1, friction_speed, step_s, 1).step
    acc = step.mapaccum("cc_roll", int(round(duration_s / step_s)))
    r0, u, m = ca.MX.sym("r0", 5), ca.MX.sym("u", step.size1_in(1)), ca.MX.sym("m", step.size1_in(2))
    return ca.Function("cc_tilt", [r0, u, m], [acc(r0, u, m)[0, :]])


def constant_current_deg(p: PlantParams, surface: str, actuators: Actuators, *, tol_deg: float = 0.01) -> float:
    """Largest tilt (deg, up to the cap) from which the maximal currents held from rest bring the tilt to zero.

    RK4 with 5 ms steps over 2 s; "reaches zero" means ``theta <= 0`` at a step
    before ``|theta|`` exceeds 45 deg.  Bisection on the tilt (the outcome is
    monotone in it: a larger tilt only adds gravity torque).
    """
    roll = _rollout(surface, actuators, p.friction_speed)
    m = model_vector(p, surface)
    u = np.array([p.i_max_drive, p.i_max_rw])[: 2 if actuators == "drive+rw" else 1]
    fall = math.radians(FALL_DEG)

    def reaches(th_deg: float) -> bool:
        r0 = np.array([math.radians(th_deg), 0, 0, 0, 0])
        th = np.asarray(roll(r0, u, m)).ravel()
        down = np.flatnonzero(th <= 0.0)
        if down.size == 0:
            return False
        return bool(np.all(np.abs(th[: down[0]]) < fall))

    if reaches(TILT_CAP_DEG):
        return TILT_CAP_DEG
    lo, hi = 0.0, TILT_CAP_DEG
    while hi - lo > tol_deg:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if reaches(mid) else (lo, mid)
    return lo


def controller_recovered_tilt(
    p: PlantParams, surface: str, controller: str, weights_from: str, max_deg: float = TILT_CAP_DEG
) -> float | None:
    """:func:`study.common.recovery.largest_recovered_tilt` of an LQR designed for ``p`` with stored weights.

    None if no LQR exists for the plant.
    """
    try:
        ctrl = design(controller, p, tuned_weights(weights_from, controller)).feedback()
    except (ValueError, np.linalg.LinAlgError, ArithmeticError) as exc:  # no stabilising Riccati solution
        del exc
        return None
    return largest_recovered_tilt(p, get_surface(surface), ctrl, SIM, max_deg=max_deg)

