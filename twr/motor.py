"""Motors in current control (Eq. 3) with demanded-current limits.

``T = K_t u - K_f w``: the torque applied to the wheel (drive) or to the
reaction wheel, reacted by the body.  ``u`` is the demanded current after
saturation, ``w`` the speed the gear friction acts on (see
:attr:`twr.interpretation.Interpretation.friction_speed`).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from twr import backend as bk
from twr.params import PlantParams
from twr.state import OMEGA, PHI_DOT, THETA_DOT

__all__ = ["saturate", "motor_torques", "gear_speeds"]


def saturate(p: PlantParams, u_drive: Any, u_rw: Any) -> tuple[Any, Any]:
    """Clip the demanded currents to ``+-i_max`` (Table 1: +-5 A)."""
    if bk.is_symbolic(u_drive, u_rw):
        return (
            ca.fmin(ca.fmax(u_drive, -p.i_max_drive), p.i_max_drive),
            ca.fmin(ca.fmax(u_rw, -p.i_max_rw), p.i_max_rw),
        )
    return np.clip(u_drive, -p.i_max_drive, p.i_max_drive), np.clip(u_rw, -p.i_max_rw, p.i_max_rw)


def gear_speeds(p: PlantParams, z: Any) -> tuple[Any, Any]:
    """Speeds on which the drive and RW gear friction act (rad/s)."""
    if p.friction_speed == "relative":
        return z[PHI_DOT] - z[THETA_DOT], z[OMEGA] - z[THETA_DOT]
    return z[PHI_DOT], z[OMEGA]


def motor_torques(p: PlantParams, z: Any, u_drive: Any, u_rw: Any) -> tuple[Any, Any]:
    """Drive and RW output torques ``(T_M, T_R)`` of Eq. 3 for saturated currents.

    Parameters
    ----------
    p
        Plant parameters.
    z
        Plant state (see :mod:`twr.state`).
    u_drive, u_rw
        Demanded currents in A, already saturated.
    """
    w_m, w_r = gear_speeds(p, z)
    return p.k_drive * u_drive - p.b_drive * w_m, p.k_rw * u_rw - p.b_rw * w_r
