"""A back-EMF-limited drive: the current controller cannot exceed its supply voltage.

Eq. 3 assumes the drivers always deliver the demanded current.  A real driver
applies a terminal voltage ``|v| <= V_s``; with the electrical time constant
neglected (milliseconds, against a 20 ms control period) the winding current
of each motor is ``i = (v - k_e N w_rel) / R``, so the deliverable current is
the window

    (-V_s - k_e N w_rel) / R  <=  i  <=  (V_s - k_e N w_rel) / R

where ``w_rel = phi_dot - theta_dot`` is the wheel speed relative to the body
(the stator is fixed to the body) and ``N`` the gear ratio.  Sec. 5.1: "the
wheels quickly reached a maximum velocity at which the motor back-EMF voltage
matched the supply voltage ... The high gear ratio of 24 ... [is] the main
contributing factor".  The paper gives no electrical values; the Segway-class
values of :data:`SEGWAY_CLASS_DRIVE` are documented one by one below.

The back-EMF constant follows the reading of Table 1's torque constant
(:func:`drive_for`): in SI units ``k_e = k_t`` for the same motor, so the
back-EMF per wheel speed ``k_e N`` equals one motor's torque constant at the
wheel, ``K_t,M x`` the reading's drive factor.  With the 72 V supply:

- ``geared`` (and ``literal``): ``K_t,M`` = 1.5 N m/A is already at the wheel,
  so the motor's own constant is 1.5/24 = 0.0625 V s/rad, ``k_e N`` = 1.5 V s/rad
  and the no-load wheel speed is 72 / 1.5 = 48 rad/s (9.4 m/s at r = 0.196 m);
- ``motor_side``: ``K_t,M`` = 1.5 N m/A is the motor's own constant, so
  ``k_e`` = 1.5 V s/rad at the motor, ``k_e N`` = 1.5 x 24 = 36 V s/rad at the
  wheel and the no-load wheel speed is 72 / 36 = 2 rad/s (0.39 m/s).

The demanded current is first clipped to Table 1's +-5 A, then to the window,
then turned into torque by Eq. 3 (:func:`twr.motor.motor_torques`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from twr import backend as bk
from twr.dynamics import closed_form_rhs
from twr.interpretation import DRIVE_GEAR_RATIO, Interpretation, get_interpretation
from twr.motor import motor_torques, saturate
from twr.params import TABLE_1, PlantParams, RobotParams
from twr.state import PHI_DOT, THETA_DOT
from twr.surfaces import Surface

__all__ = ["VoltageLimitedDrive", "SEGWAY_CLASS_DRIVE", "SUPPLY_V", "RESISTANCE_OHM", "drive_for", "current_window",
           "limited_currents", "limited_state_derivative"]

SUPPLY_V = 72.0
"""V: the Segway p133/i167 HT runs from a nominal 72 V battery pack (NiMH, later Li-ion)."""
RESISTANCE_OHM = 0.3
"""ohm: a low-voltage, high-current servo of ~1-2 kW has a few tenths of an ohm; at 5 A the resistive drop
(1.5 V) is small beside the back-EMF, so the value matters little."""


@dataclass(frozen=True)
class VoltageLimitedDrive:
    """Electrical limits of each drive motor.

    Parameters
    ----------
    supply_V
        Supply (battery) voltage available to the driver, V.
    resistance_ohm
        Winding resistance (terminal to terminal), ohm.
    k_e
        Back-EMF constant of the motor (rotor side), V s/rad; in SI units it
        equals the motor torque constant.
    gear_ratio
        Motor speed / wheel speed.
    label
        One line for tables and the report.
    reasons
        Why each value was chosen (one sentence per field), recorded with the drive.
    """

    supply_V: float
    resistance_ohm: float
    k_e: float
    gear_ratio: float
    label: str = ""
    reasons: Mapping[str, str] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        for name in ("supply_V", "resistance_ohm", "k_e", "gear_ratio"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"VoltageLimitedDrive.{name} must be > 0, got {v!r}")

    @property
    def k_e_wheel(self) -> float:
        """Back-EMF per wheel speed, ``k_e N`` (V s/rad)."""
        return self.k_e * self.gear_ratio

    def no_load_speed(self) -> float:
        """Relative wheel speed (rad/s) at which the back-EMF equals the supply: no current is possible."""
        return self.supply_V / self.k_e_wheel

    def full_current_speed(self, current_A: float) -> float:
        """Largest relative wheel speed (rad/s) at which ``current_A`` can still be driven."""
        return (self.supply_V - self.resistance_ohm * current_A) / self.k_e_wheel

    def record(self) -> dict[str, Any]:
        out = asdict(self)
        out["reasons"] = dict(self.reasons)
        out.update(k_e_wheel=self.k_e_wheel, no_load_wheel_speed_rad_s=self.no_load_speed())
        return out


def drive_for(interpretation: Interpretation | str, robot: RobotParams = TABLE_1) -> VoltageLimitedDrive:
    """The voltage-limited drive consistent with a reading of Table 1's drive torque constant.

    The gearbox is the 24 of Sec. 5.1 in every reading (it is stated in the
    text, independently of Table 1).  The reading decides where Table 1's
    ``K_t,M`` sits: one motor's torque constant at the wheel is
    ``k_t,wheel = K_t,M x drive_gear_ratio`` (1.5 N m/A for ``geared`` and
    ``literal``, 36 N m/A for ``motor_side``).  In SI units the same motor's
    back-EMF constant equals its torque constant, so

        k_e N = k_t,wheel,    k_e = k_t,wheel / 24,    no-load speed = V_s / (k_e N).

    ``geared``: k_e = 1.5 / 24 = 0.0625 V s/rad, k_e N = 1.5 V s/rad, no-load
    speed 72 / 1.5 = 48 rad/s.  ``motor_side``: k_e = 36 / 24 = 1.5 V s/rad (the
    printed K_t,M itself), k_e N = 36 V s/rad, no-load speed 72 / 36 = 2 rad/s.
    The supply (:data:`SUPPLY_V`) and resistance (:data:`RESISTANCE_OHM`) are the
    same in every reading: they are properties of the Segway base, not of Table 1.

    Parameters
    ----------
    interpretation
        A reading (or its name) of :mod:`twr.interpretation`.
    robot
        Table 1 values (``K_t,M``).
    """
    interp = get_interpretation(interpretation) if isinstance(interpretation, str) else interpretation
    k_wheel = robot.K_tM * interp.drive_gear_ratio
    n = DRIVE_GEAR_RATIO
    k_e = k_wheel / n
    where = ("at the wheel (the reading's drive factor is 1), so the motor's own constant is K_t,M / 24"
             if interp.drive_gear_ratio == 1.0 else
             f"the motor's own constant times the reading's drive factor {interp.drive_gear_ratio:g} at the wheel")
    reasons = {
        "supply_V": "Segway p133/i167 HT nominal 72 V battery pack (the rig is built on a Segway p133 base).",
        "resistance_ohm": "A few tenths of an ohm for a ~1-2 kW low-voltage servo; the 1.5 V drop at 5 A is small.",
        "k_e": (f"Reading '{interp.name}': Table 1's K_t,M = {robot.K_tM:g} N m/A is {where}: "
                f"{k_wheel:g} N m/A at the wheel / {n:g} = {k_e:.4g} V s/rad (SI: k_e = k_t)."),
        "gear_ratio": "Sec. 5.1: 'The high gear ratio of 24 in the drive wheels' (the same in every reading).",
    }
    w0 = SUPPLY_V / k_wheel
    return VoltageLimitedDrive(
        supply_V=SUPPLY_V,
        resistance_ohm=RESISTANCE_OHM,
        k_e=k_e,
        gear_ratio=n,
        label=(f"Segway-class ({interp.name}): {SUPPLY_V:g} V, {RESISTANCE_OHM:g} ohm, k_e = {k_e:.4g} V s/rad, "
               f"N = {n:g} (k_e N = {k_wheel:g} V s/rad, no-load wheel speed {w0:.3g} rad/s)"),
        reasons=reasons,
    )


SEGWAY_CLASS_DRIVE = drive_for("geared")
"""The ``geared`` reading's drive: Table 1's K_t,M = 1.5 N m/A at the wheel, so k_e = 1.5/24 = 0.0625 V s/rad,
N = 24 (no-load wheel speed 72 / 1.5 = 48 rad/s, 9.4 m/s)."""


def current_window(drive: VoltageLimitedDrive, w_rel: Any) -> tuple[Any, Any]:
    """``(i_lo, i_hi)``: the currents (A) a driver at ``+-V_s`` can sustain at relative wheel speed ``w_rel``."""
    emf = drive.k_e_wheel * w_rel
    return (-drive.supply_V - emf) / drive.resistance_ohm, (drive.supply_V - emf) / drive.resistance_ohm


def _clip(x: Any, lo: Any, hi: Any) -> Any:
    if bk.is_symbolic(x, lo, hi):
        return ca.fmin(ca.fmax(x, lo), hi)
    return np.minimum(np.maximum(x, lo), hi)


def limited_currents(p: PlantParams, drive: VoltageLimitedDrive | None, z: Any, u: Any) -> tuple[Any, Any]:
    """Currents actually flowing: Table 1 limits, then (drive only) the voltage window."""
    u_d, u_r = saturate(p, u[0], u[1])
    if drive is not None:
        lo, hi = current_window(drive, z[PHI_DOT] - z[THETA_DOT])
        u_d = _clip(u_d, lo, hi)
    return u_d, u_r


def limited_state_derivative(p: PlantParams, surface: Surface, z: Any, u: Any, drive: VoltageLimitedDrive | None,
                             f_push: Any = None) -> Any:
    """:func:`twr.dynamics.state_derivative` with the drive's voltage limit (``drive=None``: identical)."""
    u_d, u_r = limited_currents(p, drive, z, u)
    T_M, T_R = motor_torques(p, z, u_d, u_r)
    return closed_form_rhs(p, surface, z, T_M, T_R, f_push)
