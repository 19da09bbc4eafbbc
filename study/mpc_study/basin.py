"""Basins of attraction: the largest recovered initial tilt per initial tilt rate, controller and surface.

Each (surface, controller, rate) is one bisection (:func:`study.common.recovery.largest_recovered_tilt`), one
task of the campaign engine; ``basin.json`` gathers them.  A run outside the reference reading's contact and motor
limits (:func:`twr.validity.limits_for`) is no recovery.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from mpc import MPCConfig
from study.common.recovery import largest_recovered_tilt
from study.mpc_study.runs import MATCHED_MODEL, Build, build_controller, plant
from twr.interpretation import MAIN
from twr.simulate import SimConfig
from twr.surfaces import get_surface
from twr.validity import limits_for

__all__ = ["BASIN_MAX_DEG", "BasinTask", "basin_tasks", "basin_record"]

BASIN_MAX_DEG = 44.0
"""Largest initial tilt the basin search tries (deg; the fall threshold is 45 deg)."""

_BUILDS = {"reaction_wheel": ("lqr", None), "lqr_nmpc_cost": ("lqr_nmpc_cost", None), "nmpc_rti": ("nmpc", "rti"),
           "nmpc_ipopt": ("nmpc", "ipopt")}


@dataclass(frozen=True)
class BasinTask:
    """One bisection: ``controller`` on ``surface`` from rest-in-position with the initial tilt rate ``rate_deg_s``."""

    surface: str
    controller: str
    rate_deg_s: float
    mpc: MPCConfig
    sim: SimConfig
    tol_deg: float

    def run(self) -> float | None:
        """The largest recovered tilt (deg), ``None`` if not even upright is recovered at this rate."""
        kind, method = _BUILDS[self.controller]
        cfg = replace(self.mpc, model_surface=MATCHED_MODEL[self.surface])
        ctrl = build_controller(Build(kind, self.controller, cfg, method), self.sim)
        return largest_recovered_tilt(plant(), get_surface(self.surface), ctrl, self.sim, tol_deg=self.tol_deg,
                                      max_deg=BASIN_MAX_DEG, min_deg=0.0, rate_deg_s=self.rate_deg_s,
                                      limits=limits_for(MAIN))


def basin_tasks(st: Any) -> list[BasinTask]:
    """Every bisection of the basin map (``st``: the study's settings), in the order of ``basin.json``."""
    out = []
    for surface in st.basin_surfaces:
        names = ["reaction_wheel", "lqr_nmpc_cost", "nmpc_rti"]
        if not st.quick and surface == "ice":  # IPOPT: about 30 ms a step, ice only
            names.append("nmpc_ipopt")
        out += [BasinTask(surface, n, r, st.mpc, st.basin_sim, st.basin_tol_deg) for n in names
                for r in st.basin_rates_deg_s]
    return out


def basin_record(st: Any, tasks: list[BasinTask], tilts: list[float | None]) -> dict[str, Any]:
    """``basin.json``: the largest recovered tilt per rate, by controller and surface."""
    out: dict[str, Any] = {"rates_deg_s": list(st.basin_rates_deg_s), "tol_deg": st.basin_tol_deg, "tilt_deg": {}}
    for t, v in zip(tasks, tilts, strict=True):
        out["tilt_deg"].setdefault(t.controller, {}).setdefault(t.surface, []).append(v)
    return out
