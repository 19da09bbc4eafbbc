"""Run a study: every configuration x controller x surface, with metrics and records.

One harness and one metric extractor (:func:`twr.metrics.tilt_metrics`) serve
every controller, so the comparison is fair by construction.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from study.config import StudySpec
from study.extras import EXTRA_CONTROLLERS, ControllerFactory
from twr.interpretation import get_interpretation, resolve
from twr.lqr import design, tuned_weights
from twr.metrics import TiltMetrics, tilt_metrics
from twr.simulate import SimConfig, SimResult, simulate
from twr.state import initial_state
from twr.surfaces import get_surface

__all__ = ["Run", "run_study", "metrics_record", "lqr_controllers", "controller_factories", "ControllerFactory", "EXTRA_CONTROLLERS"]

log = logging.getLogger(__name__)



@dataclass(frozen=True)
class Run:
    """One simulated run and its metrics."""

    configuration: str
    controller: str
    surface: str
    result: SimResult
    metrics: TiltMetrics
    wall_s: float
    extra: dict[str, Any] = field(default_factory=dict)


def metrics_record(run: Run) -> dict[str, Any]:
    """The ``metrics.json`` record of one run (shared by every study's ``metrics.json``)."""
    m = run.metrics
    rec: dict[str, Any] = {
        "controller": run.controller,
        "surface": run.surface,
        "configuration": run.configuration,
        "fell": m.fell,
        "t_fall_s": m.t_fall_s,
        "overshoot_deg": m.overshoot_deg,
        "overshoot_pct": m.overshoot_pct,
        "settling_time_s": m.settling_time_s,
        "settling_time_5pct_s": m.settling_time_5pct_s,
        "final_tilt_deg": m.final_tilt_deg,
        "peak_drive_torque_Nm": m.peak_drive_torque_Nm,
        "peak_rw_torque_Nm": m.peak_rw_torque_Nm,
        "peak_drive_current_A": m.peak_drive_current_A,
        "peak_rw_current_A": m.peak_rw_current_A,
        "initial_tilt_deg": float(run.result.theta_deg[0]),
        "duration_s": run.result.config.duration_s,
        "control_rate_hz": run.result.config.control_rate_hz,
        "wall_s": run.wall_s,
    }
    rec.update(run.extra)
    return rec


def lqr_controllers(names: Iterable[str]) -> dict[str, ControllerFactory]:
    """Factories for the paper's LQR controllers with the stored tuned weights."""

    def factory(name: str) -> ControllerFactory:
        return lambda conf, p: design(name, p, tuned_weights(conf, name)).feedback()

    return {n: factory(n) for n in names}


def controller_factories(spec: StudySpec) -> dict[str, ControllerFactory]:
    """The study's paper controllers (tuned LQRs) followed by its extras."""
    factories = lqr_controllers(spec.controllers)
    factories.update({name: EXTRA_CONTROLLERS[name] for name in spec.extras})
    return factories


def run_study(
    spec: StudySpec,
    *,
    sim: SimConfig | None = None,
    controllers: dict[str, ControllerFactory] | None = None,
    progress: bool = True,
    skipped: list[dict[str, str]] | None = None,
) -> list[Run]:
    """Simulate every configuration x controller x surface of ``spec``.

    Parameters
    ----------
    spec
        The study.
    sim
        Simulation settings; by default ``spec``'s duration and sample rate with
        the default integrator.
    controllers
        Controller factories by name; default: ``spec.controllers`` as tuned LQRs.
    progress
        Log one line per run.
    skipped
        If given, receives ``{configuration, controller, reason}`` for each extra
        controller whose design failed under a configuration (it is then skipped).
    """
    sim = sim or SimConfig(duration_s=spec.duration_s, control_rate_hz=spec.control_rate_hz)
    factories = controllers if controllers is not None else controller_factories(spec)
    runs: list[Run] = []
    total = len(spec.configurations) * len(factories) * len(spec.surfaces)
    for conf in spec.configurations:
        p = resolve(get_interpretation(conf), spec.robot)
        for ctrl_name, factory in factories.items():
            try:
                ctrl = factory(conf, p)
            except Exception as exc:  # an extra design may be infeasible under some configuration
                if ctrl_name not in spec.extras:
                    raise
                log.warning("extra controller %r is not available under %s: %s", ctrl_name, conf, exc)
                if skipped is not None:
                    skipped.append({"configuration": conf, "controller": ctrl_name, "reason": f"{type(exc).__name__}: {exc}"})
                continue
            for surf_name in spec.surfaces:
                start = time.perf_counter()
                res = simulate(p, get_surface(surf_name), ctrl, initial_state(spec.initial_tilt_deg), sim,
                               meta={"configuration": conf, "plant": p.as_dict(),
                                     "interpretation": get_interpretation(conf).choices()})
                wall = time.perf_counter() - start
                run = Run(conf, ctrl_name, surf_name, res, tilt_metrics(res), wall)
                runs.append(run)
                if progress:
                    m = run.metrics
                    outcome = f"fell at {m.t_fall_s:.2f} s" if m.fell else (
                        f"t_s = {m.settling_time_s:.2f} s" if m.settling_time_s is not None else "not settled")
                    log.info("[%d/%d] %-8s %-15s %-13s %s (%.0f ms)", len(runs), total, conf, ctrl_name, surf_name, outcome, 1e3 * wall)
    return runs
