r"""Equations of motion of the two-wheeled robot with a reaction wheel.

Derived here from the Lagrangian (and checked independently in
``tests/test_dynamics.py`` by a SymPy derivation)::

    T = 1/2 m_T x_dot^2 + a cos(theta) x_dot theta_dot + 1/2 I_O theta_dot^2
        + 1/2 I_W phi_dot^2 + 1/2 I_R omega^2,        V = a g cos(theta)

with ``a = m_P c_P``.  The drive torque ``T_M`` acts on the wheels and ``-T_M``
on the body, the RW torque ``T_R`` on the RW and ``-T_R`` on the body.  The
ground pushes the wheels forward with ``F = mu N`` at the contact.

**No-slip** (Eq. 4 ``x = r phi``; Eqs. 5-6 are correct as printed once
``a = m_P c_P``)::

    m_O x_dd + a c theta_dd = a s theta_dot^2 + T_M / r
    a c x_dd + I_O theta_dd = a g s - T_M - T_R

**Slip-inclusive** (Eqs. 7-10), with ``N = m_T g - a (s theta_dd + c theta_dot^2)``::

    m_T x_dd + a c theta_dd - a s theta_dot^2 = mu N
    a c x_dd + I_O theta_dd = a g s - T_M - T_R
    I_W phi_dd = T_M - r mu N

**Test rig** (Sec. 5: bearings on the drive axles carry the robot, the axle
is fixed, ``x = 0``, and the wheels spin freely off the ground)::

    I_O theta_dd = a g s - T_M - T_R,    I_W phi_dd = T_M

All use Eq. 11, ``omega_dot = T_R / I_R``.

**External push** (:mod:`twr.disturbance`).  A horizontal force ``F_p`` (N,
positive forward) at the body's centre of mass, at horizontal position
``x + c_P sin(theta + beta)``, does the virtual work
``F_p (dx + c_P cos(theta + beta) dtheta)``: the generalised forces are
``Q_x = F_p`` and ``Q_theta = c_P cos(theta + beta) F_p`` (none on ``phi`` or
the RW).  ``Q_x`` adds to the right-hand side of the horizontal equation,
``Q_theta`` to that of the tilt equation (the first equation of each model
above).  On the rig the axle is held, so only the moment ``Q_theta`` about the
axle acts (the bearings take ``Q_x``).  Every function below takes it as
``f_push`` (default ``None``: no push, and exactly the expressions without it).

**Mass imbalance.** ``p.com_offset`` (default 0) places the IB centre of mass
at ``theta + com_offset`` from vertical; ``theta`` enters the equations only
through the direction of the centre of mass, so every ``s, c`` above is taken
at ``theta + com_offset``.  All functions take NumPy values or CasADi symbols.
"""

from __future__ import annotations

from typing import Any

from twr import backend as bk
from twr.motor import motor_torques, saturate
from twr.params import PlantParams
from twr.state import OMEGA, PHI_DOT, THETA, THETA_DOT, X_DOT, X
from twr.surfaces import Surface

__all__ = [
    "slip_accelerations",
    "no_slip_accelerations",
    "rig_accelerations",
    "relative_velocity",
    "traction",
    "state_derivative",
    "closed_form_rhs",
    "energy",
    "horizontal_momentum",
    "com_velocity",
    "contact_forces",
]


def relative_velocity(p: PlantParams, z: Any) -> Any:
    """``v_r = r phi_dot - x_dot`` (m/s), the argument of every friction law."""
    return p.r * z[PHI_DOT] - z[X_DOT]


def traction(p: PlantParams, surface: Surface, z: Any) -> Any:
    """Friction coefficient ``mu`` of a slip surface at state ``z``.

    A constant law is ``mu(v_r)``; a position-dependent one (a course of
    :mod:`twr.course`, which has ``at_position``) is ``mu(v_r, x)``.
    """
    law = surface.friction
    at_position = getattr(law, "at_position", None)
    if at_position is None:
        return law(relative_velocity(p, z))  # type: ignore[misc]
    return at_position(relative_velocity(p, z), z[X])


def _push_moment(p: PlantParams, c: Any, f_push: Any) -> Any:
    """``Q_theta = c_P cos(theta + beta) F_p``: the push's moment about the axle."""
    return p.c_P * c * f_push


def slip_accelerations(p: PlantParams, mu: Any, theta: Any, theta_dot: Any, T_M: Any, T_R: Any,
                       f_push: Any = None) -> tuple[Any, Any, Any, Any]:
    """Slip-inclusive model (corrected Eqs. 8-10), optionally with a push ``f_push`` (N) at the body's COM.

    Returns
    -------
    x_dd, theta_dd, phi_dd, N
        Accelerations and the normal force ``N`` (N) at the contact.
    """
    s, c = bk.sin(theta + p.com_offset), bk.cos(theta + p.com_offset)
    a, I_O, m_T, g = p.a, p.I_O, p.m_T, p.g
    T = T_M + T_R
    w2 = theta_dot * theta_dot
    d2 = m_T * I_O - a * a * c * (c + mu * s)
    x_dd = (a * (c + mu * s) * (T - a * g * s) + a * I_O * w2 * (s - mu * c) + mu * g * m_T * I_O) / d2
    theta_dd = ((mu * c - s) * (a * a * w2 * c - a * g * m_T) - m_T * T) / d2
    N = ((m_T * g - a * c * w2) * (m_T * I_O - a * a) + a * m_T * s * T) / d2
    if f_push is not None:
        # the linear response to (Q_x, Q_theta): [[m_T, a (c + mu s)], [a c, I_O]] [dx_dd, dtheta_dd] = Q,
        # with N = m_T g - a (s theta_dd + c theta_dot^2) eliminated
        q_x, q_th = f_push, _push_moment(p, c, f_push)
        d_theta = (m_T * q_th - a * c * q_x) / d2
        x_dd = x_dd + (I_O * q_x - a * (c + mu * s) * q_th) / d2
        theta_dd = theta_dd + d_theta
        N = N - a * s * d_theta
    phi_dd = (T_M - p.r * mu * N) / p.I_W
    return x_dd, theta_dd, phi_dd, N


def no_slip_accelerations(p: PlantParams, theta: Any, theta_dot: Any, T_M: Any, T_R: Any,
                          f_push: Any = None) -> tuple[Any, Any, Any]:
    """No-slip model (Eqs. 5-6 with ``a = m_P c_P``); ``phi_dd = x_dd / r`` (Eq. 4); optional push (N)."""
    s, c = bk.sin(theta + p.com_offset), bk.cos(theta + p.com_offset)
    a, I_O, m_O, g, r = p.a, p.I_O, p.m_O, p.g, p.r
    w2 = theta_dot * theta_dot
    d1 = I_O * m_O - a * a * c * c
    x_dd = (a * I_O * w2 * s - a * a * g * s * c + T_M * (I_O / r + a * c) + T_R * a * c) / d1
    theta_dd = (-a * a * w2 * s * c + a * m_O * g * s - T_M * (m_O + a * c / r) - T_R * m_O) / d1
    if f_push is not None:  # [[m_O, a c], [a c, I_O]] [dx_dd, dtheta_dd] = [Q_x, Q_theta]
        q_x, q_th = f_push, _push_moment(p, c, f_push)
        x_dd = x_dd + (I_O * q_x - a * c * q_th) / d1
        theta_dd = theta_dd + (m_O * q_th - a * c * q_x) / d1
    return x_dd, theta_dd, x_dd / r


def rig_accelerations(p: PlantParams, theta: Any, theta_dot: Any, T_M: Any, T_R: Any,
                      f_push: Any = None) -> tuple[Any, Any, Any]:
    """Test rig of Sec. 5: the body pivots about the fixed axle, the wheels spin freely.

    Returns ``(x_dd, theta_dd, phi_dd)`` with ``x_dd = 0`` (the axle is held;
    ``theta_dot`` does not enter: no centripetal coupling without axle motion).
    A push ``f_push`` (N) acts through its moment about the axle only.
    """
    theta_dd = (p.a * p.g * bk.sin(theta + p.com_offset) - T_M - T_R) / p.I_O
    if f_push is not None:
        theta_dd = theta_dd + _push_moment(p, bk.cos(theta + p.com_offset), f_push) / p.I_O
    return 0.0 * theta_dd, theta_dd, T_M / p.I_W


def closed_form_rhs(p: PlantParams, surface: Surface, z: Any, T_M: Any, T_R: Any, f_push: Any = None) -> Any:
    """``z_dot`` for given output torques ``T_M``, ``T_R`` (N m) and an optional push ``f_push`` (N)."""
    theta, theta_dot = z[THETA], z[THETA_DOT]
    if surface.model == "no_slip":
        x_dd, theta_dd, phi_dd = no_slip_accelerations(p, theta, theta_dot, T_M, T_R, f_push)
    elif surface.model == "rig":
        x_dd, theta_dd, phi_dd = rig_accelerations(p, theta, theta_dot, T_M, T_R, f_push)
    else:
        mu = traction(p, surface, z)
        x_dd, theta_dd, phi_dd, _ = slip_accelerations(p, mu, theta, theta_dot, T_M, T_R, f_push)
    return bk.vertcat(z[X_DOT], theta_dot, z[PHI_DOT], x_dd, theta_dd, phi_dd, T_R / p.I_R)


def state_derivative(p: PlantParams, surface: Surface, z: Any, u: Any, f_push: Any = None) -> Any:
    """The plant: ``z_dot = f(z, u)`` for demanded currents ``u = [u_drive, u_rw]`` (A).

    Currents are saturated to the limits of Table 1, then converted to output
    torques by the motor model (Eq. 3).  ``f_push``: an optional horizontal
    force (N) at the body's centre of mass.
    """
    u_d, u_r = saturate(p, u[0], u[1])
    T_M, T_R = motor_torques(p, z, u_d, u_r)
    return closed_form_rhs(p, surface, z, T_M, T_R, f_push)


def contact_forces(p: PlantParams, surface: Surface, z: Any, T_M: Any, T_R: Any,
                   f_push: Any = None) -> tuple[Any, Any, Any]:
    """Friction force ``F`` (N), normal force ``N`` (N) and ``mu = F / N`` at the contact.

    For no-slip, ``F`` is the force the constraint needs (from the whole-robot
    horizontal balance, in which a push ``f_push`` is the other external
    horizontal force), so ``mu`` is the traction the no-slip assumption uses.
    For the rig, ``F`` and ``N`` are the forces of the axle bearings.
    """
    theta, theta_dot = z[THETA], z[THETA_DOT]
    s, c = bk.sin(theta + p.com_offset), bk.cos(theta + p.com_offset)
    if surface.model in ("no_slip", "rig"):
        accelerations = no_slip_accelerations if surface.model == "no_slip" else rig_accelerations
        x_dd, theta_dd, _ = accelerations(p, theta, theta_dot, T_M, T_R, f_push)
        N = p.m_T * p.g - p.a * (s * theta_dd + c * theta_dot * theta_dot)
        F = p.m_T * x_dd + p.a * (c * theta_dd - s * theta_dot * theta_dot)
        if f_push is not None:
            F = F - f_push
        return F, N, F / N
    mu = traction(p, surface, z)
    _, _, _, N = slip_accelerations(p, mu, theta, theta_dot, T_M, T_R, f_push)
    return mu * N, N, mu


def energy(p: PlantParams, z: Any) -> Any:
    """Mechanical energy (J): kinetic plus potential, with ``V = a g cos(theta)``."""
    x_dot, theta, theta_dot, phi_dot, omega = z[X_DOT], z[THETA], z[THETA_DOT], z[PHI_DOT], z[OMEGA]
    c = bk.cos(theta + p.com_offset)
    kinetic = (
        0.5 * p.m_T * x_dot**2
        + p.a * c * x_dot * theta_dot
        + 0.5 * p.I_O * theta_dot**2
        + 0.5 * p.I_W * phi_dot**2
        + 0.5 * p.I_R * omega**2
    )
    return kinetic + p.a * p.g * c


def com_velocity(p: PlantParams, z: Any) -> Any:
    """Horizontal velocity of the body's centre of mass, ``x_dot + c_P cos(theta + beta) theta_dot`` (m/s).

    The velocity at which a push (:mod:`twr.disturbance`) does work.
    """
    return z[X_DOT] + p.c_P * bk.cos(z[THETA] + p.com_offset) * z[THETA_DOT]


def horizontal_momentum(p: PlantParams, z: Any) -> Any:
    """Horizontal linear momentum ``m_T x_dot + a cos(theta) theta_dot`` (kg m/s)."""
    return p.m_T * z[X_DOT] + p.a * bk.cos(z[THETA] + p.com_offset) * z[THETA_DOT]
