"""The grid of actuator sets an envelope is computed on, and the coarse grid of the reproduction session."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

from twr.actuators import ActuatorPoint

__all__ = ["EnvelopeGrid", "COARSE_GRID"]


def _axis(name: str, values: tuple[float, ...], allow_zero: bool = False) -> tuple[float, ...]:
    if not isinstance(values, tuple) or not values:
        raise ValueError(f"EnvelopeGrid.{name} must be a non-empty tuple, got {values!r}")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 \
                or (v == 0 and not allow_zero):
            raise ValueError(f"EnvelopeGrid.{name} must hold finite numbers {'>= 0' if allow_zero else '> 0'}, "
                             f"got {v!r}")
    if list(values) != sorted(set(values)):
        raise ValueError(f"EnvelopeGrid.{name} must be increasing without repeats, got {values!r}")
    return tuple(float(v) for v in values)


@dataclass(frozen=True)
class EnvelopeGrid:
    """The four axes of an actuator map (each increasing): every combination is a point.

    Parameters
    ----------
    peak_drive_torques_Nm
        Peak drive torque at the wheels (N m).
    no_load_wheel_speeds_rad_s
        No-load wheel speed of the drive (rad/s).
    gear_friction_scales
        Factor on Table 1's gear friction (drive and RW); 0 allowed.
    peak_rw_torques_Nm
        Peak RW torque (N m).
    """

    peak_drive_torques_Nm: tuple[float, ...]
    no_load_wheel_speeds_rad_s: tuple[float, ...]
    gear_friction_scales: tuple[float, ...]
    peak_rw_torques_Nm: tuple[float, ...]

    def __post_init__(self) -> None:
        for name in ("peak_drive_torques_Nm", "no_load_wheel_speeds_rad_s", "gear_friction_scales",
                     "peak_rw_torques_Nm"):
            object.__setattr__(self, name, _axis(name, getattr(self, name), allow_zero=name == "gear_friction_scales"))

    def drive_points(self) -> list[tuple[float, float, float]]:
        """Every (peak drive torque, no-load speed, friction scale): what the drive-only controllers depend on."""
        return list(itertools.product(self.peak_drive_torques_Nm, self.no_load_wheel_speeds_rad_s,
                                      self.gear_friction_scales))

    def points(self) -> list[ActuatorPoint]:
        """Every point, in the order of the axes (torque slowest, RW torque fastest)."""
        return [ActuatorPoint(T, w0, s, rw) for (T, w0, s) in self.drive_points() for rw in self.peak_rw_torques_Nm]

    def __len__(self) -> int:
        return (len(self.peak_drive_torques_Nm) * len(self.no_load_wheel_speeds_rad_s)
                * len(self.gear_friction_scales) * len(self.peak_rw_torques_Nm))

    def record(self) -> dict[str, Any]:
        """The axes, for result files."""
        return {"peak_drive_torques_Nm": list(self.peak_drive_torques_Nm),
                "no_load_wheel_speeds_rad_s": list(self.no_load_wheel_speeds_rad_s),
                "gear_friction_scales": list(self.gear_friction_scales),
                "peak_rw_torques_Nm": list(self.peak_rw_torques_Nm), "n_points": len(self)}


COARSE_GRID = EnvelopeGrid(
    peak_drive_torques_Nm=(7.5, 15.0, 45.0, 120.0),
    no_load_wheel_speeds_rad_s=(2.0, 12.0, 48.0),
    gear_friction_scales=(0.0, 1.0),
    peak_rw_torques_Nm=(30.0,),
)
"""The reproduction session's envelope: Table 1's torque as printed (7.5 N m), ``geared``'s 15 N m and two above, the
named readings' no-load speeds (48 rad/s ``geared``, 2 rad/s ``motor_side``) and one between, Table 1's gear friction
and none, the 30 N m RW (24 points).  ``motor_side``'s 360 N m is left to the fine grid: there most runs need the
unilateral contact, which costs more than the rest of the coarse grid together."""
