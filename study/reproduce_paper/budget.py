r"""Torque and impulse budgets: why a controller can or cannot recover from a tilt.

Necessary conditions from the physics, computed from the plant parameters; the
simulations are the verdict, the budgets explain them, and
:func:`bound_comparison` shows how close each is to the simulated limit.

**No-slip.** Holding the tilt ``theta_0`` needs the drive torque
``T_hold = a m_O g sin(theta_0) / (m_O + a cos(theta_0) / r)`` (Eq. 6 with
``theta_dd = theta_dot = 0``).

**Frictionless: torque.** With ``mu = 0`` Eq. 9 reads
``theta_dd = m_T (a g sin(theta) - T) / d2`` with ``T = T_M + T_R`` and
``d2 = m_T I_O - a^2 cos^2(theta) > 0``.  Without gear friction
``|T| <= T_max = k_d i_d + k_r i_r``, so the robot can be brought back from rest
at ``theta_0`` if and only if ``T_max > a g sin(theta_0)``: the torque margin
``T_max - a g sin(theta_0)`` (keys ``*_static_torque_margin_Nm``) must be
positive, and ``asin(T_max / (a g))`` is the exact limit of the lossless case.
With gear friction the margin is no longer a proof (friction could in
principle hand a rotor's stored momentum to the body), but the friction torque
opposes the push whenever the rotor spins the way it pushes, so it remains the
ceiling; it is far from sufficient: the torque decays as the rotor spins up.

**Frictionless: time-weighted impulse.** Linearised,
``J theta_dd = a g theta - T`` with ``J = (m_T I_O - a^2) / m_T`` and the
unstable pole ``lambda = sqrt(a g / J)``.  The unstable mode
``s = lambda theta + theta_dot`` obeys ``s_dot = lambda s - T / J``, so
``s(t) e^{-lambda t} = lambda theta_0 - (1/J) int_0^t e^{-lambda t'} T(t') dt'``;
the robot returns (``s`` bounded) only if the *time-weighted impulse*
``int_0^inf e^{-lambda t} T(t) dt`` reaches ``J lambda theta_0``
(key ``frictionless_needed_impulse_Nms``): torque delivered at time ``t``
counts with the weight ``e^{-lambda t}``.

A rotor of inertia ``I`` driven by a current-controlled motor (output torque
constant ``k``, limit ``i``) through gears with friction ``b`` (friction on the
rotor speed ``w``; the body's rate in it is neglected here) obeys
``I w_dot = T = k u - b w``, so ``w(t) = (k/I) int_0^t e^{-(t-s)/tau} u(s) ds``
with ``tau = I / b``, and the weighted impulse is::

    int e^{-lambda t} T dt = int k u(s) e^{-lambda s} [1 - (b/I) / (lambda + 1/tau)] ds
                           = (lambda I / (lambda I + b)) int k u(s) e^{-lambda s} ds
                          <= k i I / (lambda I + b),

with equality for ``u = i`` held from rest.  That is the *time-weighted
capacity* (keys ``*_weighted_capacity_Nms``); it replaces the asymptotic
momentum ``I k i / b`` of a free wheel (kept as ``*_impulse_capacity_Nms``,
which counts torque delivered long after the body has fallen, and so
overstates the capacity ``1 + lambda I / b``-fold: 1.67-fold for the geared drive).
For ``b -> 0`` it is ``k i / lambda``; for ``lambda -> 0`` the free wheel's
``I k i / b``.  Drive and RW add up.  The largest tilt it allows is
``theta_max = C / (J lambda)`` (keys ``*_weighted_max_tilt_deg``).

The exact linear limit, with the body rate in the friction speed and the
friction's coupling to the body, is :func:`study.common.frontier.linear_bound_deg`
(keys ``*_linear_max_tilt_deg``); the nonlinear limit for any admissible input
is the frontier of :mod:`study.common.frontier` (optimal control).
"""

from __future__ import annotations

import math
from typing import Any

from twr.interpretation import get_interpretation, resolve
from twr.params import PlantParams

__all__ = ["budget", "weighted_capacity", "BUDGET_KEYS", "bound_comparison"]

BUDGET_KEYS: dict[str, str] = {
    "max_drive_torque_Nm": "largest drive torque at the wheels, k_d i_d",
    "max_rw_torque_Nm": "largest RW torque, k_r i_r",
    "no_slip_holding_torque_Nm": "drive torque that holds theta_0 on a no-slip surface",
    "frictionless_static_torque_Nm": "gravity torque a g sin(theta_0) at the start on frictionless ground",
    "frictionless_inertia_kgm2": "J = (m_T I_O - a^2) / m_T, the body's inertia with the axle free (mu = 0)",
    "frictionless_pole_rad_s": "lambda = sqrt(a g / J), the unstable pole on frictionless ground (linearised)",
    "frictionless_needed_impulse_Nms": "J lambda theta_0: the time-weighted impulse the unstable mode needs",
    "drive_impulse_capacity_Nms": "I_W k_d i_d / b_d: a free drive wheel's asymptotic momentum (superseded)",
    "rw_impulse_capacity_Nms": "I_R k_r i_r / b_r: a free RW's asymptotic momentum (superseded)",
    "drive_weighted_capacity_Nms": "k_d i_d I_W / (lambda I_W + b_d): the drive's time-weighted capacity",
    "rw_weighted_capacity_Nms": "k_r i_r I_R / (lambda I_R + b_r): the RW's time-weighted capacity",
    "drive_weighted_margin_Nms": "drive capacity minus the needed impulse (>= 0 needed)",
    "drive_rw_weighted_margin_Nms": "drive + RW capacity minus the needed impulse (>= 0 needed)",
    "drive_weighted_max_tilt_deg": "largest tilt the drive's time-weighted capacity allows (linear, deg)",
    "drive_rw_weighted_max_tilt_deg": "largest tilt drive + RW capacities allow (linear, deg)",
    "drive_static_torque_margin_Nm": "k_d i_d - a g sin(theta_0): > 0 needed (sufficient without gear friction)",
    "drive_rw_static_torque_margin_Nm": "k_d i_d + k_r i_r - a g sin(theta_0)",
    "drive_static_max_tilt_deg": "asin(k_d i_d / (a g)): exact limit without gear friction (90 if above a g)",
    "drive_rw_static_max_tilt_deg": "asin((k_d i_d + k_r i_r) / (a g))",
}
"""Every key of :func:`budget` with its meaning (frictionless ground unless said)."""


def weighted_capacity(k: float, i_max: float, inertia: float, b: float, lam: float) -> float:
    """``k i I / (lambda I + b)``: the largest ``int e^{-lambda t} T dt`` of a rotor spun up from rest (N m s)."""
    return k * i_max * inertia / (lam * inertia + b)


def _asin_deg(x: float) -> float:
    return 90.0 if x >= 1.0 else math.degrees(math.asin(x))


def budget(p: PlantParams, tilt_deg: float = 10.0) -> dict[str, float]:
    """Torque and impulse budget of plant ``p`` for an initial tilt (SI units; keys in :data:`BUDGET_KEYS`)."""
    if not (math.isfinite(tilt_deg) and 0 < abs(tilt_deg) < 90):
        raise ValueError(f"tilt_deg must be a finite angle in (0, 90) deg in size, got {tilt_deg!r}")
    th = math.radians(abs(tilt_deg))
    s = math.sin(th)
    t_hold = p.a * p.m_O * p.g * s / (p.m_O + p.a * math.cos(th) / p.r)
    J = (p.m_T * p.I_O - p.a**2) / p.m_T
    lam = math.sqrt(p.a * p.g / J)
    need = J * lam * th
    drive_impulse = p.I_W * p.max_drive_torque / p.b_drive if p.b_drive > 0 else math.inf
    rw_impulse = p.I_R * p.max_rw_torque / p.b_rw if p.b_rw > 0 else math.inf
    c_d = weighted_capacity(p.k_drive, p.i_max_drive, p.I_W, p.b_drive, lam)
    c_r = weighted_capacity(p.k_rw, p.i_max_rw, p.I_R, p.b_rw, lam)
    static = p.a * p.g * s
    return {
        "max_drive_torque_Nm": p.max_drive_torque,
        "max_rw_torque_Nm": p.max_rw_torque,
        "no_slip_holding_torque_Nm": t_hold,
        "frictionless_static_torque_Nm": static,
        "frictionless_inertia_kgm2": J,
        "frictionless_pole_rad_s": lam,
        "frictionless_needed_impulse_Nms": need,
        "drive_impulse_capacity_Nms": drive_impulse,
        "rw_impulse_capacity_Nms": rw_impulse,
        "drive_weighted_capacity_Nms": c_d,
        "rw_weighted_capacity_Nms": c_r,
        "drive_weighted_margin_Nms": c_d - need,
        "drive_rw_weighted_margin_Nms": c_d + c_r - need,
        "drive_weighted_max_tilt_deg": math.degrees(c_d / (J * lam)),
        "drive_rw_weighted_max_tilt_deg": math.degrees((c_d + c_r) / (J * lam)),
        "drive_static_torque_margin_Nm": p.max_drive_torque - static,
        "drive_rw_static_torque_margin_Nm": p.max_drive_torque + p.max_rw_torque - static,
        "drive_static_max_tilt_deg": _asin_deg(p.max_drive_torque / (p.a * p.g)),
        "drive_rw_static_max_tilt_deg": _asin_deg((p.max_drive_torque + p.max_rw_torque) / (p.a * p.g)),
    }


def bound_comparison(
    interpretation: str,
    surface: str = "frictionless",
    *,
    controllers: tuple[str, ...] = ("baseline", "low_friction", "reaction_wheel"),
) -> list[dict[str, Any]]:
    """Each bound's largest tilt next to the simulated limits, for a named reading on one surface.

    One record per actuator set (``"drive"``, ``"drive+rw"``) with, in deg:
    ``static_torque`` (asin of the torque ratio: exact without gear friction, frictionless only),
    ``time_weighted`` (the closed form above, frictionless only), ``linear`` (the exact linear limit),
    ``constant_max_current``, ``any_input`` (the nonlinear frontier by optimal control) and, for each
    controller using those actuators, its largest recovered tilt in simulation; plus each value's
    ratio to ``any_input`` (``ratio_to_any_input``).  The static and time-weighted keys are None on ice
    (they ignore traction).
    """
    from study.common.frontier import (
        CONTROLLER_ACTUATORS,
        constant_current_deg,
        controller_recovered_tilt,
        linear_bound_deg,
    )
    from twr.recoverability import TILT_CAP_DEG, frontier_ocp, solve_frontier

    get_interpretation(interpretation)
    p = resolve(interpretation)
    b = budget(p)
    out = []
    for act, key in (("drive", "drive"), ("drive+rw", "drive_rw")):
        sol = solve_frontier(frontier_ocp(surface, act, p.friction_speed), p)  # type: ignore[arg-type]
        values: dict[str, float | None] = {
            "static_torque": b[f"{key}_static_max_tilt_deg"] if surface == "frictionless" else None,
            "time_weighted": b[f"{key}_weighted_max_tilt_deg"] if surface == "frictionless" else None,
            "linear": linear_bound_deg(p, surface, act),  # type: ignore[arg-type]
            "constant_max_current": constant_current_deg(p, surface, act),  # type: ignore[arg-type]
            "any_input": sol.max_tilt_deg if sol.success else None,
        }
        for name in controllers:
            if CONTROLLER_ACTUATORS[name] == act:
                values[name] = controller_recovered_tilt(p, surface, name, interpretation, TILT_CAP_DEG)
        ref = values["any_input"]
        out.append(
            {
                "interpretation": interpretation,
                "surface": surface,
                "actuators": act,
                "max_tilt_deg": values,
                "ratio_to_any_input": {k: (None if v is None or not ref else v / ref) for k, v in values.items()},
            }
        )
    return out
