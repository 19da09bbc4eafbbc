r"""Unilateral frictional contact of the wheels with the ground: stick, slide and flight.

The paper's models (:mod:`twr.dynamics`) are two-sided: ``N`` may go negative, and
no-slip ground supplies any friction.  Here the axle gets its height ``h`` above the
contact (``h = 0`` on the ground), and the ground can only push (``N >= 0``) and
only up to Coulomb's limit.  This is an option of :func:`twr.simulate.simulate`
(``contact=Contact(...)``).

**Model.**  The body's centre of mass is at ``(x + c_P s, r + h + c_P c)`` with
``s, c = sin, cos(theta + beta)``, so, with ``a = m_P c_P``, ::

    T = 1/2 m_T (x_dot^2 + h_dot^2) + a c x_dot theta_dot - a s h_dot theta_dot
        + 1/2 I_O theta_dot^2 + 1/2 I_W phi_dot^2 + 1/2 I_R omega^2,
    V = m_T g h + a g c.

The ground's forces ``(F, N)`` act at the contact point, whose velocity is
``(x_dot - r phi_dot, h_dot) = (-v_r, h_dot)``: ``Q_x = F``, ``Q_phi = -r F``,
``Q_h = N``; the motors and a push (:mod:`twr.disturbance`) act as in
:mod:`twr.dynamics`.  Lagrange's equations, ``M(theta) q_dd = b + J^T [F, N]``
for ``q = (x, h, theta, phi)``::

    m_T x_dd            + a c theta_dd            = a s theta_dot^2 + F + F_p
            m_T h_dd    - a s theta_dd            = a c theta_dot^2 - m_T g + N
    a c x_dd - a s h_dd + I_O theta_dd            = a g s - T_M - T_R + c_P c F_p
                                       I_W phi_dd = T_M - r F

and ``I_R omega_dot = T_R`` (Eq. 11).  With ``h_dd = 0`` the second line is
:mod:`twr.dynamics`' ``N = m_T g - a (s theta_dd + c theta_dot^2)``.  Free of the
ground (``F = N = 0``) the body turns about the whole robot's centre of mass:
``theta_dd = (-T_M - T_R + (c_P - a / m_T) c F_p) / I_G`` with
``I_G = I_O - a^2 / m_T``.  The contact point's accelerations are
``J q_dd = alpha + W [F, N]`` with ``alpha`` their free values and the Delassus
matrix ``W = J M^-1 J^T`` (closed form below), which also gives the impulses.

**Modes** (:data:`STICK`, :data:`SLIDE`, :data:`FLIGHT`; the mode code of sliding
on the no-slip floor carries its direction, ``+1`` or ``-1`` = ``sign(v_r)``):

- STICK (no-slip floor): rolling without slip, ``W [F, N] = -alpha``;
  ``phi_dd = x_dd / r`` and ``N``, ``F`` equal :func:`twr.dynamics.contact_forces`'.
- SLIDE: ``h = 0``, ``F = mu N`` with ``mu = mu_max sign(v_r)`` (kinetic Coulomb) on
  the no-slip floor and the surface's own law ``mu(v_r)`` (:func:`twr.dynamics.traction`)
  on slip ground (ice, frictionless, courses), where contact is always SLIDE:
  this is :func:`twr.dynamics.slip_accelerations`.
- FLIGHT: ``F = N = 0``.

Transitions, checked before every substep (:func:`select_mode`) and after it
(:func:`after_substep`): STICK -> SLIDE when ``|F| > mu_max N``; any contact
mode -> FLIGHT when its ``N <= 0``; SLIDE -> STICK (no-slip floor) when ``v_r``
has changed sign over the substep and the stick force is admissible (the slip
left over from the substep is removed by the tangential impulse that nulls it;
otherwise the slide reverses); FLIGHT -> contact when ``h`` reaches 0, through
:func:`impact`: a normal impulse ``P_n`` that leaves ``h_dot = -e h_dot^-`` (plastic
for ``e = 0``) and a tangential impulse ``|P_t| <= mu P_n`` (Coulomb impact: stick
if that suffices to null the slip, else slide with ``P_t = mu sign P_n``).

**Integration** (:func:`period_function`): time stepping.  Each control period
has ``substeps`` classical RK4 steps (CasADi's ``rk`` integrator, the mode a
parameter held over the step); modes switch between substeps only.  A switch is
therefore late by less than one substep ``h_s = dt / substeps``, and a landing
is applied at the end of the substep in which ``h`` crossed 0 (the height reset
to 0, the velocity of that instant): each switch or landing commits an error
``O(h_s)`` in the velocities, so the scheme is first order in ``h_s`` across
events (fourth order between them).  With 1 kHz and 4 substeps, ``h_s`` = 0.25 ms.

Everything below takes NumPy values or CasADi symbols (:mod:`twr.backend`), as
:mod:`twr.dynamics` does.  The contact state is ``q = [z; h; h_dot]``: the 7
states of :mod:`twr.state`, then :data:`H` and :data:`H_DOT`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import casadi as ca
import numpy as np

from twr import backend as bk
from twr.dynamics import traction
from twr.motor import motor_torques
from twr.params import PlantParams
from twr.rig.voltage_motor import VoltageLimitedDrive, limited_currents
from twr.state import N_STATES, OMEGA, PHI_DOT, THETA, THETA_DOT, X_DOT
from twr.surfaces import Surface
from twr.validity import MU_MAX_FLOOR

__all__ = ["Contact", "ContactSeries", "STICK", "SLIDE", "FLIGHT", "H", "H_DOT", "N_CONTACT_STATES", "MODE_NAMES",
           "mode_name", "free_accelerations", "delassus", "contact_forces", "accelerations", "select_mode",
           "after_substep", "impact", "contact_rhs", "period_function", "initial_mode", "energy",
           "vertical_momentum"]

STICK, SLIDE, FLIGHT = 0, 1, 2
"""Mode codes.  Sliding on the no-slip floor is ``+1`` or ``-1``, the sign of ``v_r``; on slip ground ``+1``."""
MODE_NAMES = {STICK: "stick", SLIDE: "slide", -SLIDE: "slide", FLIGHT: "flight"}
H, H_DOT = N_STATES, N_STATES + 1
"""Indices of the axle height ``h`` (m) and its rate (m/s) in the contact state ``q``."""
N_CONTACT_STATES = N_STATES + 2


def mode_name(code: float) -> str:
    """``"stick"``, ``"slide"`` or ``"flight"`` for a mode code."""
    return MODE_NAMES[int(round(code))]


@dataclass(frozen=True)
class Contact:
    """A unilateral frictional contact of the wheels with the ground.

    Parameters
    ----------
    mu_max
        Coulomb coefficient of the no-slip floor, static = kinetic
        (:data:`twr.validity.MU_MAX_FLOOR`); slip ground uses its own law.
    restitution
        Normal restitution of a landing, ``0`` (plastic) to ``1``.
    name
        Identifier for records.
    """

    mu_max: float = MU_MAX_FLOOR
    restitution: float = 0.0
    name: str = "coulomb"

    def __post_init__(self) -> None:
        if not (isinstance(self.mu_max, (int, float)) and math.isfinite(self.mu_max) and self.mu_max > 0):
            raise ValueError(f"Contact.mu_max must be > 0, got {self.mu_max!r}")
        if not (isinstance(self.restitution, (int, float)) and 0.0 <= self.restitution <= 1.0):
            raise ValueError(f"Contact.restitution must be in [0, 1], got {self.restitution!r}")

    def record(self) -> dict[str, Any]:
        """Plain data for result metadata."""
        return asdict(self)


@dataclass(frozen=True)
class ContactSeries:
    """The contact part of a run, one entry per sample ``t_k``.

    ``h``, ``h_dot``: axle height above the contact (m) and its rate (m/s);
    ``mode``: the mode in effect from ``t_k`` (the one its first substep ran in,
    :func:`select_mode` with the period's currents).
    """

    model: Contact
    h: np.ndarray
    h_dot: np.ndarray
    mode: np.ndarray

    @staticmethod
    def in_flight(mode: np.ndarray) -> np.ndarray:
        """Samples in FLIGHT."""
        return np.asarray(mode) == FLIGHT

    @staticmethod
    def sliding(mode: np.ndarray) -> np.ndarray:
        """Samples in SLIDE (either direction)."""
        return np.abs(np.asarray(mode)) == SLIDE

    def series(self) -> dict[str, np.ndarray]:
        """``contact_h_m``, ``contact_h_dot_m_s``, ``contact_mode`` (for NPZ export)."""
        return {"contact_h_m": self.h, "contact_h_dot_m_s": self.h_dot, "contact_mode": self.mode}


# --------------------------------------------------------------------------- #
# the equations, written once                                                  #
# --------------------------------------------------------------------------- #


def _sc(p: PlantParams, q: Any) -> tuple[Any, Any]:
    return bk.sin(q[THETA] + p.com_offset), bk.cos(q[THETA] + p.com_offset)


def _sign(v: Any) -> Any:
    return bk.where(v >= 0, 1.0, -1.0)


def free_accelerations(p: PlantParams, q: Any, T_M: Any, T_R: Any, f_push: Any = None) -> tuple[Any, Any, Any, Any]:
    """``(x_dd, h_dd, theta_dd, phi_dd)`` with ``F = N = 0`` (the robot off the ground)."""
    s, c = _sc(p, q)
    a, m = p.a, p.m_T
    w2 = q[THETA_DOT] * q[THETA_DOT]
    I_G = p.I_O - a * a / m
    fp = 0.0 if f_push is None else f_push
    theta_dd = (-(T_M + T_R) + c * fp * (p.c_P - a / m)) / I_G
    x_dd = (a * s * w2 + fp - a * c * theta_dd) / m
    h_dd = (a * c * w2 - m * p.g + a * s * theta_dd) / m
    return x_dd, h_dd, theta_dd, T_M / p.I_W


def delassus(p: PlantParams, q: Any) -> tuple[tuple[Any, Any, Any, Any], tuple[Any, Any, Any, Any], Any, Any, Any]:
    """Responses to unit contact forces and the Delassus matrix ``W = J M^-1 J^T``.

    Returns ``(col_t, col_n, W_tt, W_tn, W_nn)``: ``col_t = M^-1 J_t^T`` and
    ``col_n = M^-1 J_n^T`` as ``(x, h, theta, phi)`` entries, with
    ``J_t = [1, 0, 0, -r]`` (the contact point's horizontal velocity ``-v_r``) and
    ``J_n = [0, 1, 0, 0]`` (``h_dot``).  ``M``'s body block
    ``[[m_T, 0, a c], [0, m_T, -a s], [a c, -a s, I_O]]`` has determinant
    ``m_T^2 I_G``; the wheel's entry is ``I_W``.
    """
    s, c = _sc(p, q)
    a, m, r = p.a, p.m_T, p.r
    det = m * m * (p.I_O - a * a / m)
    b_xx = (m * p.I_O - a * a * s * s) / det
    b_xh = -a * a * s * c / det
    b_xt = -m * a * c / det
    b_hh = (m * p.I_O - a * a * c * c) / det
    b_ht = m * a * s / det
    col_t = (b_xx, b_xh, b_xt, -r / p.I_W)
    col_n = (b_xh, b_hh, b_ht, 0.0 * b_hh)
    return col_t, col_n, b_xx + r * r / p.I_W, b_xh, b_hh


def _mu(p: PlantParams, surface: Surface, contact: Contact, q: Any, direction: Any) -> Any:
    """Sliding coefficient: ``mu_max`` times the direction on the no-slip floor, the law on slip ground."""
    if surface.model == "no_slip":
        return contact.mu_max * direction
    return traction(p, surface, q)


def _stick_forces(alpha_t: Any, alpha_n: Any, W_tt: Any, W_tn: Any, W_nn: Any) -> tuple[Any, Any]:
    det = W_tt * W_nn - W_tn * W_tn
    return (alpha_n * W_tn - alpha_t * W_nn) / det, (alpha_t * W_tn - alpha_n * W_tt) / det


def _slide_normal(alpha_n: Any, W_tn: Any, W_nn: Any, mu: Any) -> Any:
    return -alpha_n / (W_nn + mu * W_tn)


def contact_forces(p: PlantParams, surface: Surface, contact: Contact, q: Any, mode: Any, T_M: Any, T_R: Any,
                   f_push: Any = None) -> tuple[Any, Any]:
    """Friction ``F`` and normal force ``N`` (N) of the mode ``mode`` at ``q`` (``0, 0`` in flight)."""
    x_f, h_f, _, ph_f = free_accelerations(p, q, T_M, T_R, f_push)
    _, _, W_tt, W_tn, W_nn = delassus(p, q)
    alpha_t, alpha_n = x_f - p.r * ph_f, h_f
    mu = _mu(p, surface, contact, q, _sign(mode))
    N = _slide_normal(alpha_n, W_tn, W_nn, mu)
    F = mu * N
    if surface.model == "no_slip":
        F_st, N_st = _stick_forces(alpha_t, alpha_n, W_tt, W_tn, W_nn)
        stick = bk.fabs(mode) < 0.5
        F, N = bk.where(stick, F_st, F), bk.where(stick, N_st, N)
    flight = mode > 1.5
    return bk.where(flight, 0.0 * F, F), bk.where(flight, 0.0 * N, N)


def accelerations(p: PlantParams, surface: Surface, contact: Contact, q: Any, mode: Any, T_M: Any, T_R: Any,
                  f_push: Any = None) -> tuple[Any, Any, Any, Any, Any, Any]:
    """``(x_dd, theta_dd, phi_dd, h_dd, F, N)`` in the mode ``mode`` (held: no switching here)."""
    x_f, h_f, th_f, ph_f = free_accelerations(p, q, T_M, T_R, f_push)
    F, N = contact_forces(p, surface, contact, q, mode, T_M, T_R, f_push)
    col_t, col_n, _, _, _ = delassus(p, q)
    x_dd = x_f + F * col_t[0] + N * col_n[0]
    theta_dd = th_f + F * col_t[2] + N * col_n[2]
    phi_dd = ph_f + F * col_t[3]
    h_dd = bk.where(mode > 1.5, h_f + F * col_t[1] + N * col_n[1], 0.0 * h_f)  # on the ground: h = h_dot = 0
    if surface.model == "no_slip":
        phi_dd = bk.where(bk.fabs(mode) < 0.5, x_dd / p.r, phi_dd)  # rolling: exactly Eq. 4
    return x_dd, theta_dd, phi_dd, h_dd, F, N


def select_mode(p: PlantParams, surface: Surface, contact: Contact, q: Any, mode: Any, T_M: Any, T_R: Any,
                f_push: Any = None) -> Any:
    """The mode to integrate in from ``q``: contact -> FLIGHT if its ``N <= 0``, STICK -> SLIDE if ``|F| > mu N``.

    FLIGHT stays FLIGHT (landing is :func:`after_substep`'s).  Leaving STICK, the
    slide takes the direction of the stick force it could not supply.
    """
    x_f, h_f, _, ph_f = free_accelerations(p, q, T_M, T_R, f_push)
    _, _, W_tt, W_tn, W_nn = delassus(p, q)
    alpha_t, alpha_n = x_f - p.r * ph_f, h_f
    N_held = _slide_normal(alpha_n, W_tn, W_nn, _mu(p, surface, contact, q, _sign(mode)))
    flight = FLIGHT + 0.0 * mode
    if surface.model != "no_slip":
        return bk.where(mode > 1.5, flight, bk.where(N_held <= 0, flight, SLIDE + 0.0 * mode))
    from_slide = bk.where(N_held <= 0, flight, mode)
    F_st, N_st = _stick_forces(alpha_t, alpha_n, W_tt, W_tn, W_nn)
    direction = _sign(F_st)
    N_new = _slide_normal(alpha_n, W_tn, W_nn, contact.mu_max * direction)
    slips = bk.where(N_new <= 0, flight, direction)
    from_stick = bk.where(N_st <= 0, flight, bk.where(bk.fabs(F_st) > contact.mu_max * N_st, slips, STICK + 0.0 * mode))
    return bk.where(mode > 1.5, flight, bk.where(bk.fabs(mode) < 0.5, from_stick, from_slide))


def _with_velocities(q: Any, dv: tuple[Any, Any, Any, Any], h: Any = None) -> Any:
    """``q`` with ``(x_dot, h_dot, theta_dot, phi_dot)`` incremented by ``dv`` (and ``h`` replaced if given)."""
    rows = [q[i] for i in range(N_CONTACT_STATES)]
    rows[X_DOT] = rows[X_DOT] + dv[0]
    rows[H_DOT] = rows[H_DOT] + dv[1]
    rows[THETA_DOT] = rows[THETA_DOT] + dv[2]
    rows[PHI_DOT] = rows[PHI_DOT] + dv[3]
    if h is not None:
        rows[H] = h
    return bk.vertcat(*rows)


def _impulse(p: PlantParams, q: Any, P_t: Any, P_n: Any) -> tuple[Any, Any, Any, Any]:
    col_t, col_n, _, _, _ = delassus(p, q)
    return tuple(P_t * col_t[i] + P_n * col_n[i] for i in range(4))  # type: ignore[return-value]


def impact(p: PlantParams, surface: Surface, contact: Contact, q: Any) -> tuple[Any, Any]:
    """Landing at ``h = 0`` with ``h_dot < 0``: ``(q_plus, mode_plus)`` after the contact impulses.

    The impulses ``P = (P_t, P_n)`` change the velocities by ``M^-1 J^T P`` and the
    contact point's by ``W P``.  Stick: ``W P = (-v_t, -(1 + e) v_n)``, kept if
    ``|P_t| <= mu P_n``; else slide, ``P_t = mu sigma P_n`` with ``sigma = sign`` of
    the stick ``P_t`` and ``P_n`` from the normal row.  ``mu`` is ``mu_max`` on the
    no-slip floor and ``|mu(v_r^-)|`` of the surface's law on slip ground.  Returns
    the state with ``h = 0`` and the mode: STICK or the slide's direction on the
    no-slip floor, SLIDE on slip ground, FLIGHT if the wheel bounces (``e > 0``).
    """
    _, _, W_tt, W_tn, W_nn = delassus(p, q)
    v_t, v_n = q[X_DOT] - p.r * q[PHI_DOT], q[H_DOT]
    e = contact.restitution
    rhs_t, rhs_n = -v_t, -(1.0 + e) * v_n
    det = W_tt * W_nn - W_tn * W_tn
    P_t_st = (rhs_t * W_nn - rhs_n * W_tn) / det
    P_n_st = (rhs_n * W_tt - rhs_t * W_tn) / det
    mu = contact.mu_max if surface.model == "no_slip" else bk.fabs(traction(p, surface, q))
    sigma = _sign(P_t_st)
    P_n_sl = rhs_n / (W_nn + mu * sigma * W_tn)
    sticks = bk.fabs(P_t_st) <= mu * P_n_st
    P_t = bk.where(sticks, P_t_st, mu * sigma * P_n_sl)
    P_n = bk.where(sticks, P_n_st, P_n_sl)
    q_plus = _with_velocities(q, _impulse(p, q, P_t, P_n), h=0.0 * q[H])
    mode = bk.where(sticks, STICK + 0.0 * sigma, sigma) if surface.model == "no_slip" else SLIDE + 0.0 * sigma
    if e > 0:
        mode = bk.where(v_n < 0, FLIGHT + 0.0 * sigma, mode)
    return q_plus, mode


def after_substep(p: PlantParams, surface: Surface, contact: Contact, q: Any, mode: Any, torques: Any,
                  f_push: Any = None) -> tuple[Any, Any]:
    """Switches at the end of a substep: landing (FLIGHT with ``h <= 0``) and, on the no-slip floor, the end of a slide.

    ``torques(q)`` gives ``(T_M, T_R)`` at a state (the period's currents).  A slide
    whose ``v_r`` has reached or crossed 0 sticks if the stick force at the state
    with that slip removed (by the tangential impulse, :func:`delassus`) is
    admissible, ``N > 0`` and ``|F| <= mu_max N``; otherwise it reverses.
    """
    landed, landed_mode = impact(p, surface, contact, q)
    lands = (mode > 1.5) * (q[H] <= 0)
    if surface.model != "no_slip":
        return _pick(lands, landed, q), bk.where(lands, landed_mode, mode)
    _, _, W_tt, W_tn, W_nn = delassus(p, q)
    v_t = q[X_DOT] - p.r * q[PHI_DOT]
    det = W_tt * W_nn - W_tn * W_tn
    projected = _with_velocities(q, _impulse(p, q, -v_t * W_nn / det, v_t * W_tn / det))
    T_M, T_R = torques(projected)
    F_st, N_st = contact_forces(p, surface, contact, projected, STICK + 0.0 * mode, T_M, T_R, f_push)
    admissible = (N_st > 0) * (bk.fabs(F_st) <= contact.mu_max * N_st)
    v_r = -v_t
    ends = (bk.fabs(mode) > 0.5) * (mode < 1.5) * (v_r * mode <= 0)
    sticks = ends * admissible
    q_next = _pick(lands, landed, _pick(sticks, projected, q))
    mode_next = bk.where(lands, landed_mode, bk.where(sticks, STICK + 0.0 * mode, bk.where(ends, -mode, mode)))
    return q_next, mode_next


def _pick(cond: Any, a: Any, b: Any) -> Any:
    """Rows of ``a`` where ``cond``, else of ``b`` (``cond`` a scalar or one per column)."""
    return bk.vertcat(*[bk.where(cond, a[i], b[i]) for i in range(N_CONTACT_STATES)])


def contact_rhs(p: PlantParams, surface: Surface, contact: Contact, q: Any, mode: Any, T_M: Any, T_R: Any,
                f_push: Any = None) -> Any:
    """``q_dot`` in the held mode ``mode`` for output torques ``T_M``, ``T_R`` (N m)."""
    x_dd, theta_dd, phi_dd, h_dd, _, _ = accelerations(p, surface, contact, q, mode, T_M, T_R, f_push)
    # on the ground h = 0 is the constraint: its rate is zero there, not the round-off a landing's impulse leaves
    # in h_dot (which would otherwise let h creep below the ground by ~1e-25 m)
    h_rate = bk.where(mode > 1.5, q[H_DOT], 0.0 * q[H_DOT])
    return bk.vertcat(q[X_DOT], q[THETA_DOT], q[PHI_DOT], x_dd, theta_dd, phi_dd, T_R / p.I_R, h_rate, h_dd)


def initial_mode(p: PlantParams, surface: Surface, q: np.ndarray) -> float:
    """The mode a run starts in: FLIGHT above the ground, else STICK on the no-slip floor if ``v_r = 0``, else SLIDE."""
    if q[H] > 0 or q[H_DOT] > 0:
        return float(FLIGHT)
    if surface.model != "no_slip":
        return float(SLIDE)
    v_r = p.r * q[PHI_DOT] - q[X_DOT]
    return float(STICK) if v_r == 0 else float(np.sign(v_r))


def period_function(p: PlantParams, surface: Surface, contact: Contact, dt: float, substeps: int,
                    drive: VoltageLimitedDrive | None, push: bool, model: ca.SX | None = None) -> ca.Function:
    """One control period, ``(q, mode, u, [f_push], [model]) -> (q_next, mode_next)``, the currents ``u`` (A) held.

    ``substeps`` RK4 steps of CasADi's ``rk`` integrator with the mode as a
    parameter, :func:`select_mode` before and :func:`after_substep` after each.
    The currents pass Table 1's limits and the drive's voltage window
    (:func:`twr.rig.voltage_motor.limited_currents`) at every evaluation, as in
    the two-sided plant.  Returned expanded to SX, ready for :func:`twr.codegen.compiled`.

    ``model``: if the numbers of ``p`` (and of the surface's law or the drive) are
    entries of a symbol (:func:`twr.symbolic.assemble`), that symbol; it becomes the
    last input, so one function serves every plant of a structure.
    """
    if surface.model not in ("no_slip", "slip"):
        raise ValueError(f"the contact model needs ground under the wheels; surface {surface.name!r} is "
                         f"{surface.model!r}")
    qs = ca.SX.sym("q", N_CONTACT_STATES)
    ms = ca.SX.sym("mode")
    us = ca.SX.sym("u", 2)
    fs = ca.SX.sym("f_push") if push else None
    held = [us] + ([fs] if push else []) + ([model] if model is not None else [])  # what a period holds

    def torques(state: Any, u: Any) -> tuple[Any, Any]:
        u_d, u_r = limited_currents(p, drive, state, u)
        return motor_torques(p, state, u_d, u_r)

    ode = contact_rhs(p, surface, contact, qs, ms, *torques(qs, us), fs)
    rk = ca.integrator("contact_rk4", "rk", {"x": qs, "p": ca.vertcat(ms, *held), "ode": ode}, 0.0, dt / substeps,
                       {"number_of_finite_elements": 1, "simplify": True, "expand": True})
    select = ca.Function("contact_select", [qs, ms, *held],
                         [select_mode(p, surface, contact, qs, ms, *torques(qs, us), fs)])
    after = ca.Function("contact_after", [qs, ms, *held],
                        list(after_substep(p, surface, contact, qs, ms, lambda state: torques(state, us), fs)))
    q = ca.MX.sym("q", N_CONTACT_STATES)
    mode0 = ca.MX.sym("mode")
    ins, names = [q, mode0], ["q", "mode"]
    held_names = ["u"] + (["f_push"] if push else []) + (["model"] if model is not None else [])
    inputs = [ca.MX.sym(name, sym.shape[0]) for name, sym in zip(held_names, held, strict=True)]
    ins += inputs
    names += held_names
    x, m = q, mode0
    for _ in range(substeps):
        m = select(x, m, *inputs)
        x = rk(x0=x, p=ca.vertcat(m, *inputs))["xf"]
        x, m = after(x, m, *inputs)
    return ca.Function("contact_period", ins, [x, m], names, ["q_next", "mode_next"]).expand()


def energy(p: PlantParams, q: Any) -> Any:
    """Mechanical energy (J) of the contact state: ``T`` and ``V`` above, ``V = m_T g h + a g c``."""
    s, c = _sc(p, q)
    x_dot, h_dot, w = q[X_DOT], q[H_DOT], q[THETA_DOT]
    kinetic = (0.5 * p.m_T * (x_dot * x_dot + h_dot * h_dot) + p.a * c * x_dot * w - p.a * s * h_dot * w
               + 0.5 * p.I_O * w * w + 0.5 * p.I_W * q[PHI_DOT] ** 2 + 0.5 * p.I_R * q[OMEGA] ** 2)
    return kinetic + p.m_T * p.g * q[H] + p.a * p.g * c


def vertical_momentum(p: PlantParams, q: Any) -> Any:
    """Vertical momentum ``m_T h_dot - a s theta_dot`` (kg m/s); in flight its rate is ``-m_T g``."""
    s, _ = _sc(p, q)
    return p.m_T * q[H_DOT] - p.a * s * q[THETA_DOT]
