"""The actuator grids the recoverability frontier is computed on: fine (``nox -s envelope``), coarse (the reproduction).

A grid is peak drive torque at the wheels x drive gear-friction scale (``b_drive = scale x 2.8 N m s/rad``), with
two options that set its cost: which friction rows get the bisection cross-check (:attr:`FrontierGrid.bisect_scales`)
and whether the paper's controllers are searched at every grid point (:attr:`FrontierGrid.grid_controllers`).

Measured cost per grid row (CPU s per task, at load about 12, so about half that at low load; ice, 7 torques): 4.4,
4.4, 4.9, 6.4 and 9.4 s for scales 0, 0.01, 0.03, 0.1 and 0.3, and 26.8 s for scale 1 (bisection, constrained solves
and the controllers' searches); frictionless ground alike.  So the reproduction session computes the coarse grid
(what its map and sentences need beside the named readings) and the envelope session the fine one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

__all__ = ["FrontierGrid", "FINE_GRID", "COARSE_GRID", "QUICK_GRID"]


def _axis(name: str, values: tuple[float, ...], allow_zero: bool) -> tuple[float, ...]:
    if not isinstance(values, tuple) or not values:
        raise ValueError(f"FrontierGrid.{name} must be a non-empty tuple, got {values!r}")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 \
                or (v == 0 and not allow_zero):
            raise ValueError(f"FrontierGrid.{name} must hold finite numbers {'>= 0' if allow_zero else '> 0'}, "
                             f"got {v!r}")
    if list(values) != sorted(set(values)):
        raise ValueError(f"FrontierGrid.{name} must be increasing without repeats, got {values!r}")
    return tuple(float(v) for v in values)


@dataclass(frozen=True)
class FrontierGrid:
    """The frontier's map: every (peak drive torque, gear-friction scale) on both low-traction surfaces.

    Parameters
    ----------
    peak_drive_torques_Nm
        Peak drive torque at the wheels (N m), increasing.
    gear_friction_scales
        Factor on two drive trains of Table 1's ``K_f,M = 1.4`` (2.8 N m s/rad), increasing; 0 allowed.
    bisect_scales
        Friction rows whose points at :data:`~study.common.frontier.tasks.BISECTION_TORQUES_NM` are cross-checked by
        bisection on feasibility problems (each scale must be on the grid).
    grid_controllers
        Whether each paper controller's largest recovered tilt is searched at every grid point (else at the named
        readings only): about 85 % of a grid's cost.
    """

    peak_drive_torques_Nm: tuple[float, ...]
    gear_friction_scales: tuple[float, ...]
    bisect_scales: tuple[float, ...] = ()
    grid_controllers: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "peak_drive_torques_Nm", _axis("peak_drive_torques_Nm", self.peak_drive_torques_Nm,
                                                                 allow_zero=False))
        object.__setattr__(self, "gear_friction_scales", _axis("gear_friction_scales", self.gear_friction_scales,
                                                                allow_zero=True))
        if not isinstance(self.bisect_scales, tuple):
            raise ValueError(f"FrontierGrid.bisect_scales must be a tuple, got {self.bisect_scales!r}")
        off = [s for s in self.bisect_scales if s not in self.gear_friction_scales]
        if off:
            raise ValueError(f"FrontierGrid.bisect_scales {off!r} are not friction scales of the grid "
                             f"{self.gear_friction_scales!r}")
        if not isinstance(self.grid_controllers, bool):
            raise ValueError(f"FrontierGrid.grid_controllers must be a bool, got {self.grid_controllers!r}")

    def contains(self, peak_drive_torque_Nm: float, gear_friction_scale: float) -> bool:
        """Whether the point lies inside the grid's range (not necessarily on a node)."""
        T, s = self.peak_drive_torques_Nm, self.gear_friction_scales
        return bool(T[0] <= peak_drive_torque_Nm <= T[-1] and s[0] <= gear_friction_scale <= s[-1])

    def record(self) -> dict[str, Any]:
        """The grid, for result files."""
        return {"peak_drive_torques_Nm": list(self.peak_drive_torques_Nm),
                "gear_friction_scales": list(self.gear_friction_scales), "bisect_scales": list(self.bisect_scales),
                "grid_controllers": self.grid_controllers,
                "n_points": len(self.peak_drive_torques_Nm) * len(self.gear_friction_scales)}


FINE_GRID = FrontierGrid(
    peak_drive_torques_Nm=(7.5, 15.0, 30.0, 45.0, 60.0, 90.0, 180.0),
    gear_friction_scales=(0.0, 0.01, 0.03, 0.1, 0.3, 1.0),
    bisect_scales=(1.0,),
    grid_controllers=True,
)
"""The envelope session's map (``nox -s envelope``): Table 1's torque as printed (7.5 N m) through ``geared``'s 15 N m
to 180 N m, gear friction from none to Table 1's, the bisection cross-check at 45 N m on Table 1's row, and the
controllers at every point (42 points per surface)."""

COARSE_GRID = FrontierGrid(
    peak_drive_torques_Nm=(7.5, 15.0, 45.0, 180.0),
    gear_friction_scales=(0.0, 0.1, 1.0),
)
"""The reproduction session's map: Table 1's torque as printed (7.5 N m), ``geared``'s 15 N m, 45 N m (where the fine
grid's bisection cross-check sits and the actuator envelope begins) and 180 N m; no gear friction, a tenth and Table
1's; no bisection, the controllers at the named readings only (12 points per surface).  Measured serially in one
process (2026-12-21, load about 10, CPU s): its tasks 10.2 against the fine grid's 76.6, beside the named readings'
21.3 (which both reproductions compute); the former quick grid (15, 60, 180 N m x 0, 1) cost 8.3 at load 13 against
this grid's 9.3.  The fine map is the envelope session's."""

QUICK_GRID = COARSE_GRID
"""``--quick`` (CI), in both sessions: the coarse grid."""
