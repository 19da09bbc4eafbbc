"""Torque and impulse budgets: why a controller can or cannot recover from 10 deg.

These are necessary conditions from the linearised physics, computed from the
plant parameters; the simulations are the verdict, the budgets explain them.

- No-slip: holding the tilt ``theta_0`` needs the drive torque
  ``T_hold = a m_O g sin(theta_0) / (m_O + a/r)`` (Eq. 6 with ``theta_dd = 0``).
- Frictionless: linearised, ``J theta_dd = a g theta - T`` with
  ``J = (m_T I_O - a^2) / m_T`` and unstable pole ``lambda = sqrt(a g / J)``.
  Returning from rest at ``theta_0`` needs a torque impulse of at least
  ``J lambda theta_0`` (the unstable mode must be cancelled).  A free-spinning
  rotor of inertia ``I`` with torque constant ``k``, current limit ``i`` and gear
  friction ``b`` can deliver at most about ``I k i / b`` (its speed saturates at
  ``k i / b``).
"""

from __future__ import annotations

import math

from twr.params import PlantParams

__all__ = ["budget"]


def budget(p: PlantParams, tilt_deg: float = 10.0) -> dict[str, float]:
    """Torque and impulse budget of plant ``p`` for an initial tilt (SI units)."""
    th = math.radians(tilt_deg)
    s = math.sin(th)
    t_hold = p.a * p.m_O * p.g * s / (p.m_O + p.a * math.cos(th) / p.r)
    J = (p.m_T * p.I_O - p.a**2) / p.m_T
    lam = math.sqrt(p.a * p.g / J)
    drive_impulse = p.I_W * p.max_drive_torque / p.b_drive if p.b_drive > 0 else math.inf
    rw_impulse = p.I_R * p.max_rw_torque / p.b_rw if p.b_rw > 0 else math.inf
    return {
        "max_drive_torque_Nm": p.max_drive_torque,
        "max_rw_torque_Nm": p.max_rw_torque,
        "no_slip_holding_torque_Nm": t_hold,
        "frictionless_static_torque_Nm": p.a * p.g * s,
        "frictionless_inertia_kgm2": J,
        "frictionless_pole_rad_s": lam,
        "frictionless_needed_impulse_Nms": J * lam * th,
        "drive_impulse_capacity_Nms": drive_impulse,
        "rw_impulse_capacity_Nms": rw_impulse,
    }
