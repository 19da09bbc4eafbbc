r"""An actuator set as a point of a map: what plant, drive and validity limits it gives.

The readings of :mod:`twr.interpretation` are a few points of a larger space: a
drive's peak torque at the wheels, its no-load wheel speed (set by the supply
voltage through the back-EMF), the gear friction and the reaction wheel's (RW)
peak torque.  :class:`ActuatorPoint` is one point of that space, and

- :func:`grid_plant` / :func:`point_plant`: a base plant (the main reading's) with
  the point's actuators (everything else, body, wheels and RW inertia, friction
  speed, current limits, unchanged);
- :func:`point_drive`: the voltage-limited drive (:mod:`twr.rig.voltage_motor`)
  with the point's no-load wheel speed;
- :func:`point_limits`: the validity limits (:mod:`twr.validity`) of that drive;
- :func:`point_of`: where a named reading lies.

**The physics of the two drive axes.**  A DC motor of torque constant ``k``
(``= k_e`` in SI units) at the wheel, current limit ``i_max`` and supply ``V``
has the stall torque ``T = k i_max`` and the no-load speed ``w_0 = V / k``, so

    T w_0 = V i_max

per motor: the product is the electrical power at the current limit, and does
not depend on the gear ratio (a gearbox of ratio ``N`` multiplies ``T`` by ``N``
and divides ``w_0`` by ``N``).  With ``n`` drive motors the map's
``T w_0 = n V i_max`` (:attr:`ActuatorPoint.electrical_power_W`): Table 1's
72 V x 5 A x 2 motors = 720 W is the curve on which ``geared`` (15 N m, 48 rad/s)
and ``motor_side`` (360 N m, 2 rad/s) both lie; ``literal`` (one motor) is at 360 W.

**The drive of a point** is the Segway-class drive of :func:`twr.rig.voltage_motor.drive_for`
scaled to the point: one motor's torque constant at the wheel is
``k_w = T / (n i_max)`` (SI: the back-EMF per wheel speed ``k_e N = k_w``), the
supply ``V = w_0 k_w`` and the winding resistance ``R`` such that the resistive
drop at the current limit is the same fraction of the supply as for the
Segway-class drive (``R i_max / V = 0.3 ohm x 5 A / 72 V``), so every point's
torque-speed curve has the same shape, full torque up to
``w_0 (1 - R i_max / V) = 0.979 w_0`` and then falling linearly to zero at
``w_0``; only its two corners ``(T, w_0)`` differ.  At a named reading's point
(72 V) this is that reading's :func:`~twr.rig.voltage_motor.drive_for` exactly.

**Gear friction** is a scale on Table 1's constants: ``b_drive = scale x 2 x
1.4 N m s/rad`` (two drive trains) and, in :func:`point_plant`, ``b_rw = scale x
0.7 N m s/rad`` (the readings scale both, as ``geared_lossless`` does).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from twr.interpretation import DRIVE_GEAR_RATIO, Interpretation, get_interpretation, resolve
from twr.params import TABLE_1, PlantParams
from twr.rig.voltage_motor import RESISTANCE_OHM, SUPPLY_V, VoltageLimitedDrive, drive_for
from twr.validity import MU_MAX_FLOOR, ValidityLimits

__all__ = [
    "ActuatorPoint",
    "DRIVE_GEAR_FRICTION_AT_SCALE_1",
    "RW_GEAR_FRICTION_AT_SCALE_1",
    "RESISTIVE_FRACTION",
    "grid_plant",
    "point_plant",
    "point_drive",
    "point_limits",
    "point_of",
    "differs_from_point_plant",
]

DRIVE_GEAR_FRICTION_AT_SCALE_1 = 2.0 * TABLE_1.K_fM
"""N m s/rad at the wheels: two drive trains of Table 1's ``K_f,M`` (scale 1)."""

RW_GEAR_FRICTION_AT_SCALE_1 = TABLE_1.K_fR
"""N m s/rad: Table 1's ``K_f,R`` (scale 1)."""

RESISTIVE_FRACTION = RESISTANCE_OHM * TABLE_1.i_max_M / SUPPLY_V
"""``R i_max / V`` of the Segway-class drive (0.3 ohm x 5 A / 72 V): kept at every point (see the module docstring)."""


def _positive(name: str, value: Any, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if value < 0 or (value == 0 and not allow_zero):
        raise ValueError(f"{name} must be {'>= 0' if allow_zero else '> 0'}, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class ActuatorPoint:
    """One actuator set.

    Parameters
    ----------
    peak_drive_torque_Nm
        Peak drive torque at the wheels, all drive motors together (N m): ``k_drive i_max``.
    no_load_wheel_speed_rad_s
        Relative wheel speed (rad/s) at which the drive's back-EMF equals its supply.
    gear_friction_scale
        Factor on Table 1's gear friction constants (drive and RW).
    peak_rw_torque_Nm
        Peak RW torque (N m): ``k_rw i_max``.
    """

    peak_drive_torque_Nm: float
    no_load_wheel_speed_rad_s: float
    gear_friction_scale: float
    peak_rw_torque_Nm: float

    def __post_init__(self) -> None:
        _positive("ActuatorPoint.peak_drive_torque_Nm", self.peak_drive_torque_Nm)
        _positive("ActuatorPoint.no_load_wheel_speed_rad_s", self.no_load_wheel_speed_rad_s)
        _positive("ActuatorPoint.gear_friction_scale", self.gear_friction_scale, allow_zero=True)
        _positive("ActuatorPoint.peak_rw_torque_Nm", self.peak_rw_torque_Nm)

    @property
    def electrical_power_W(self) -> float:
        """``T w_0 = n V i_max`` (W): the drive's electrical power at the current limit (module docstring)."""
        return self.peak_drive_torque_Nm * self.no_load_wheel_speed_rad_s

    def supply_V(self, n_drive_motors: int = 2, i_max_A: float = TABLE_1.i_max_M) -> float:
        """Supply voltage (V) of ``n_drive_motors`` motors with current limit ``i_max_A``: ``T w_0 / (n i_max)``."""
        return self.electrical_power_W / (n_drive_motors * i_max_A)

    def record(self) -> dict[str, float]:
        """The four coordinates, for records."""
        return dataclasses.asdict(self)


def grid_plant(base: PlantParams, peak_drive_torque_Nm: float, gear_friction_scale: float, *,
               peak_rw_torque_Nm: float | None = None, rw_gear_friction_scale: float | None = None) -> PlantParams:
    """``base`` with another drive (and optionally another RW): the plant of a point of a map.

    ``k_drive = T / i_max``, ``b_drive = scale x`` :data:`DRIVE_GEAR_FRICTION_AT_SCALE_1`; the RW is ``base``'s
    unless ``peak_rw_torque_Nm`` (``k_rw = T_R / i_max,R``) or ``rw_gear_friction_scale`` (``b_rw = scale x``
    :data:`RW_GEAR_FRICTION_AT_SCALE_1`) is given.  Everything else is ``base``'s.
    """
    T = _positive("peak_drive_torque_Nm", peak_drive_torque_Nm)
    s = _positive("gear_friction_scale", gear_friction_scale, allow_zero=True)
    changes: dict[str, float] = {"k_drive": T / base.i_max_drive, "b_drive": s * DRIVE_GEAR_FRICTION_AT_SCALE_1}
    if peak_rw_torque_Nm is not None:
        changes["k_rw"] = _positive("peak_rw_torque_Nm", peak_rw_torque_Nm) / base.i_max_rw
    if rw_gear_friction_scale is not None:
        changes["b_rw"] = _positive("rw_gear_friction_scale", rw_gear_friction_scale, allow_zero=True) \
            * RW_GEAR_FRICTION_AT_SCALE_1
    return dataclasses.replace(base, **changes)


def point_plant(point: ActuatorPoint, base: PlantParams) -> PlantParams:
    """The plant of ``point``: ``base`` with the point's drive and RW torques and its gear friction on both."""
    return grid_plant(base, point.peak_drive_torque_Nm, point.gear_friction_scale,
                      peak_rw_torque_Nm=point.peak_rw_torque_Nm, rw_gear_friction_scale=point.gear_friction_scale)


def point_drive(point: ActuatorPoint, n_drive_motors: int = 2, i_max_A: float = TABLE_1.i_max_M) -> VoltageLimitedDrive:
    """The voltage-limited drive of ``point`` (module docstring): no-load wheel speed ``w_0``, Segway-class shape.

    Parameters
    ----------
    point
        The actuator set.
    n_drive_motors
        Drive motors sharing the peak torque (the base reading's: 2 for ``geared`` and ``motor_side``).
    i_max_A
        Each motor's current limit (Table 1: 5 A).
    """
    if not (isinstance(n_drive_motors, int) and n_drive_motors >= 1):
        raise ValueError(f"n_drive_motors must be an integer >= 1, got {n_drive_motors!r}")
    i_max = _positive("i_max_A", i_max_A)
    k_wheel = point.peak_drive_torque_Nm / (n_drive_motors * i_max)
    V = point.supply_V(n_drive_motors, i_max)
    return VoltageLimitedDrive(
        supply_V=V,
        resistance_ohm=RESISTIVE_FRACTION * V / i_max,
        k_e=k_wheel / DRIVE_GEAR_RATIO,
        gear_ratio=DRIVE_GEAR_RATIO,
        label=(f"actuator point: {point.peak_drive_torque_Nm:g} N m, no-load {point.no_load_wheel_speed_rad_s:g} rad/s "
               f"({V:.3g} V, {n_drive_motors} x {i_max:g} A)"),
        reasons={
            "supply_V": "The point's no-load wheel speed times one motor's torque constant at the wheel (k_e = k_t).",
            "resistance_ohm": "The Segway-class drive's resistive drop at full current (1.5 V of 72 V), scaled.",
            "k_e": "One motor's torque constant at the wheel, T / (n i_max), over the gear ratio 24 of Sec. 5.1.",
            "gear_ratio": "Sec. 5.1: 'The high gear ratio of 24 in the drive wheels' (only k_e N enters).",
        },
    )


def point_limits(point: ActuatorPoint, mu_max_floor: float = MU_MAX_FLOOR) -> ValidityLimits:
    """The validity limits of ``point``: the no-slip floor's Coulomb coefficient and the point's no-load speed."""
    return ValidityLimits(mu_max_floor=mu_max_floor, no_load_wheel_speed_rad_s=point.no_load_wheel_speed_rad_s)


def point_of(interpretation: Interpretation | str) -> ActuatorPoint:
    """Where a named reading lies: its peak torques, its drive's no-load speed and its drive's gear-friction scale.

    The scale is the drive's (``b_drive`` / :data:`DRIVE_GEAR_FRICTION_AT_SCALE_1`); a reading whose RW friction
    has another scale, or that differs in any other plant field, is not exactly on the map
    (:func:`differs_from_point_plant` names the fields).
    """
    interp = get_interpretation(interpretation) if isinstance(interpretation, str) else interpretation
    p = resolve(interp)
    return ActuatorPoint(
        peak_drive_torque_Nm=p.max_drive_torque,
        no_load_wheel_speed_rad_s=drive_for(interp).no_load_speed(),
        gear_friction_scale=p.b_drive / DRIVE_GEAR_FRICTION_AT_SCALE_1,
        peak_rw_torque_Nm=p.max_rw_torque,
    )


def differs_from_point_plant(interpretation: Interpretation | str, base: PlantParams,
                             rel_tol: float = 1e-12) -> list[str]:
    """Plant fields in which a named reading differs from :func:`point_plant` at its :func:`point_of`
    (``[]``: the reading is exactly a point of the map built on ``base``); drive fields compared likewise."""
    interp = get_interpretation(interpretation) if isinstance(interpretation, str) else interpretation
    point = point_of(interp)
    mine, theirs = point_plant(point, base), resolve(interp)
    out = []
    for f in dataclasses.fields(PlantParams):
        a, b = getattr(mine, f.name), getattr(theirs, f.name)
        same = math.isclose(a, b, rel_tol=rel_tol, abs_tol=1e-15) if isinstance(a, float) and isinstance(b, float) \
            else a == b
        if not same:
            out.append(f.name)
    d_mine, d_theirs = point_drive(point, interp.n_drive_motors, base.i_max_drive), drive_for(interp)
    for name in ("supply_V", "resistance_ohm", "k_e", "gear_ratio"):
        if not math.isclose(getattr(d_mine, name), getattr(d_theirs, name), rel_tol=rel_tol):
            out.append(f"drive.{name}")
    return out
