"""The envelope session's grids."""

from __future__ import annotations

from study.common.envelope import COARSE_GRID, EnvelopeGrid

__all__ = ["FINE_GRID", "QUICK_GRID"]

FINE_GRID = EnvelopeGrid(
    peak_drive_torques_Nm=(7.5, 10.0, 15.0, 22.5, 30.0, 45.0, 60.0, 90.0, 120.0, 180.0, 360.0),
    no_load_wheel_speeds_rad_s=(2.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0, 48.0, 96.0),
    gear_friction_scales=(0.0, 0.1, 0.3, 1.0),
    peak_rw_torques_Nm=(3.75, 15.0, 30.0, 60.0),
)
"""Peak drive torque from Table 1 as printed (7.5 N m) through ``geared`` (15) to ``motor_side`` (360); no-load
wheel speeds from ``motor_side``'s 2 rad/s through ``geared``'s 48 to twice that; gear friction from none to
Table 1's; RW torque from Table 1 as printed (3.75 N m) through Sec. 4.1's 30 N m to twice that (1,584 points)."""

QUICK_GRID = COARSE_GRID
"""``--quick`` (CI): the reproduction session's coarse grid."""
