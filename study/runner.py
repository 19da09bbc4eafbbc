"""Run a study: every interpretation x controller x surface, with metrics and records.

One harness and one metric extractor (:func:`twr.metrics.tilt_metrics`) serve
every controller, so the comparison is fair by construction.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from study.claims import THRESHOLDS
from study.config import StudySpec
from study.extras import EXTRA_CONTROLLERS, ControllerFactory
from study.recovery import RECOVERED_WITHIN_DEG
from twr.controller import LinearStateFeedback
from twr.interpretation import get_interpretation, resolve
from twr.lqr import design, tuned_weights
from twr.metrics import TiltMetrics, tilt_metrics
from twr.params import PlantParams
from twr.robust.eigen import spectral_abscissa
from twr.robust.uncertainty import closed_loop_family
from twr.simulate import SimConfig, SimResult, simulate
from twr.state import initial_state
from twr.surfaces import get_surface

__all__ = [
    "Run",
    "run_study",
    "metrics_record",
    "lqr_controllers",
    "controller_factories",
    "ControllerFactory",
    "EXTRA_CONTROLLERS",
    "linear_abscissae",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Run:
    """One simulated run and its metrics.

    ``linear_abscissa`` is the spectral abscissa (1/s) of the closed loop
    linearised at the surface's traction slope (``None`` if the controller is
    not a static linear feedback).  ``wall_s`` is wall-clock time: it goes to
    ``session.json``, never to ``metrics.json``.
    """

    interpretation: str
    controller: str
    surface: str
    result: SimResult
    metrics: TiltMetrics
    wall_s: float
    extra: dict[str, Any] = field(default_factory=dict)
    linear_abscissa: float | None = None

    @property
    def configuration(self) -> str:
        """Old name of :attr:`interpretation` (kept for the ``configuration`` key of the records)."""
        return self.interpretation


def _early_window(res: SimResult) -> np.ndarray:
    return res.t <= THRESHOLDS["early_window_s"] + 1e-12


def metrics_record(run: Run) -> dict[str, Any]:
    """The ``metrics.json`` record of one run (shared by every study's ``metrics.json``).

    Deterministic: no wall-clock figure.  ``recovered`` is the criterion of
    :mod:`study.recovery`; ``early_*`` are the first ``THRESHOLDS["early_window_s"]``
    of the run (Sec. 4.1's 0.02 s).  ``configuration`` and ``interpretation``
    carry the same value (the old and the new name).
    """
    m = run.metrics
    res = run.result
    plant = res.meta.get("plant") if isinstance(res.meta, dict) else None
    w = _early_window(res)
    early_frac = None
    if plant is not None and np.any(w):
        early_frac = float(np.max(np.abs(res.u[w, 0]))) / float(plant["i_max_drive"])
    a = run.linear_abscissa
    tol = THRESHOLDS["linear_stability_tol_per_s"]
    rec: dict[str, Any] = {
        "controller": run.controller,
        "surface": run.surface,
        "configuration": run.interpretation,
        "interpretation": run.interpretation,
        "recovered": bool((not m.fell) and abs(float(res.theta_deg[-1])) < RECOVERED_WITHIN_DEG),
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
        "early_peak_drive_current_fraction": early_frac,
        "early_peak_rw_torque_Nm": float(np.max(np.abs(res.T_R[w]))) if np.any(w) else None,
        "linear_abscissa_per_s": a,
        "linearly_stable": None if a is None else bool(a < -tol),
        "initial_tilt_deg": float(res.theta_deg[0]),
        "duration_s": res.config.duration_s,
        "control_rate_hz": res.config.control_rate_hz,
    }
    rec.update(run.extra)
    return rec


def linear_abscissae(p: PlantParams, ctrl: object, surfaces: Iterable[str]) -> dict[str, float | None]:
    """Spectral abscissa (1/s) of the loop ``u = G z`` linearised at each surface's traction slope.

    ``None`` for a controller that is not a :class:`LinearStateFeedback` or a
    loop whose quotient by its conserved modes is not defined
    (:func:`twr.robust.uncertainty.closed_loop_family` raises).
    """
    if not isinstance(ctrl, LinearStateFeedback):
        return {s: None for s in surfaces}
    try:
        fam = closed_loop_family(p, ctrl.gain, getattr(ctrl, "name", ""))
    except (ValueError, np.linalg.LinAlgError) as exc:
        log.warning("no linear model for %s: %s", getattr(ctrl, "name", ctrl), exc)
        return {s: None for s in surfaces}
    return {s: spectral_abscissa(fam, get_surface(s).traction_slope) for s in surfaces}


def lqr_controllers(names: Iterable[str]) -> dict[str, ControllerFactory]:
    """Factories for the paper's LQR controllers with the stored tuned weights."""

    def factory(name: str) -> ControllerFactory:
        return lambda interp, p: design(name, p, tuned_weights(interp, name)).feedback()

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
    """Simulate every interpretation x controller x surface of ``spec``.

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
        If given, receives ``{interpretation, controller, reason}`` for each extra
        controller whose design failed under an interpretation (it is then skipped).
    """
    sim = sim or SimConfig(duration_s=spec.duration_s, control_rate_hz=spec.control_rate_hz)
    factories = controllers if controllers is not None else controller_factories(spec)
    runs: list[Run] = []
    total = len(spec.interpretations) * len(factories) * len(spec.surfaces)
    for conf in spec.interpretations:
        p = resolve(get_interpretation(conf), spec.robot)
        for ctrl_name, factory in factories.items():
            try:
                ctrl = factory(conf, p)
            except Exception as exc:  # an extra design may be infeasible under some interpretation
                if ctrl_name not in spec.extras:
                    raise
                log.warning("extra controller %r is not available under %s: %s", ctrl_name, conf, exc)
                if skipped is not None:
                    skipped.append(
                        {
                            "interpretation": conf,
                            "configuration": conf,
                            "controller": ctrl_name,
                            "reason": f"{type(exc).__name__}: {exc}",
                        }
                    )
                continue
            abscissa = linear_abscissae(p, ctrl, spec.surfaces)
            for surf_name in spec.surfaces:
                start = time.perf_counter()
                res = simulate(
                    p,
                    get_surface(surf_name),
                    ctrl,
                    initial_state(spec.initial_tilt_deg),
                    sim,
                    meta={
                        "configuration": conf,
                        "interpretation": conf,
                        "plant": p.as_dict(),
                        "choices": get_interpretation(conf).choices(),
                    },
                )
                wall = time.perf_counter() - start
                run = Run(conf, ctrl_name, surf_name, res, tilt_metrics(res), wall, linear_abscissa=abscissa[surf_name])
                runs.append(run)
                if progress:
                    m = run.metrics
                    outcome = (
                        f"fell at {m.t_fall_s:.2f} s"
                        if m.fell
                        else (f"t_s = {m.settling_time_s:.2f} s" if m.settling_time_s is not None else "not settled")
                    )
                    log.info(
                        "[%d/%d] %-8s %-15s %-13s %s (%.0f ms)",
                        len(runs),
                        total,
                        conf,
                        ctrl_name,
                        surf_name,
                        outcome,
                        1e3 * wall,
                    )
    return runs
