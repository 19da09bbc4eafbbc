"""One traction-study run as a pure function of its spec (scenario, controller, feedback, seed): the engine's task.

:func:`run_course` builds the controller for the scenario (:func:`study.traction_study.controllers.make_controller`,
with its seeded observer), simulates it through :func:`twr.simulate.simulate` against the reference plant's
validity limits (:func:`twr.validity.limits_for`), and returns the run's record and, if asked, its series.
The plant and the fixed gains are built once per process.  Wall-clock figures never enter the record; the
run's own time is returned beside it (for ``session.json``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from study.traction_study.controllers import FIXED_CONTROLLERS, ROBOT, fixed_gain, make_controller, sim_config
from study.traction_study.metrics import run_metrics
from study.traction_study.scenarios import Scenario
from twr.disturbance import Push
from twr.interpretation import MAIN, resolve
from twr.params import PlantParams
from twr.rig.sensors import SECTION5_SENSOR, SensorModel
from twr.simulate import simulate
from twr.validity import ValidityLimits, limits_for

__all__ = ["CourseRun", "RunOutcome", "run_course", "run_batch", "plant", "gains", "validity_limits"]


@dataclass(frozen=True)
class CourseRun:
    """One run: what it is and where its result goes.

    Parameters
    ----------
    scenario
        The scenario (a registered one or a campaign course).
    controller
        A name of :data:`study.traction_study.controllers.CONTROLLERS`.
    feedback
        ``"robot"`` or ``"ideal"`` (:data:`study.traction_study.controllers.FEEDBACKS`).
    seed
        Seed of the sensor's errors (recorded).
    series
        Return the run's time series.
    sensor
        The sensor the observer reads (and the loop, if the scenario has it in the loop).
    """

    scenario: Scenario
    controller: str
    feedback: str = ROBOT
    seed: int = 0
    series: bool = True
    sensor: SensorModel = SECTION5_SENSOR

    @property
    def key(self) -> str:
        """``controller@scenario`` (robot feedback) or ``controller@scenario[ideal]``."""
        tail = "" if self.feedback == ROBOT else f"[{self.feedback}]"
        return f"{self.controller}@{self.scenario.name}{tail}"


@dataclass(frozen=True)
class RunOutcome:
    """The record (deterministic), the series (or ``None``) and the run's wall time (s)."""

    record: dict[str, Any]
    series: dict[str, np.ndarray] | None
    wall_s: float


@lru_cache(maxsize=1)
def plant() -> PlantParams:
    """The reference plant of the studies beyond the paper (:data:`twr.interpretation.MAIN`)."""
    return resolve(MAIN)


@lru_cache(maxsize=1)
def gains() -> dict[str, np.ndarray]:
    """The fixed controllers' plant gains, designed once per process."""
    return {c: fixed_gain(c, plant()) for c in FIXED_CONTROLLERS}


@lru_cache(maxsize=1)
def validity_limits() -> ValidityLimits:
    """The reference plant's limits: the floor's Coulomb coefficient and the motor's no-load speed."""
    return limits_for(MAIN)


def run_course(spec: CourseRun) -> RunOutcome:
    """The run of ``spec`` (the module docstring)."""
    p, sc = plant(), spec.scenario
    ctrl = make_controller(spec.controller, p, sc, spec.seed, gains(), sensor=spec.sensor, feedback=spec.feedback)
    kwargs: dict[str, Any] = {"meta": {"scenario": sc.name, "seed": spec.seed, "feedback": spec.feedback},
                              "limits": validity_limits()}
    if sc.sensor_in_loop:
        kwargs.update(sensor=spec.sensor, seed=spec.seed)
    if sc.pushes:
        kwargs["pushes"] = tuple(Push(t_s=t, impulse_Ns=j) for t, j in sc.pushes)
    t0 = time.perf_counter()
    res = simulate(p, sc.ground(), ctrl, sc.initial_state(p), sim_config(sc.duration_s), **kwargs)
    wall = time.perf_counter() - t0
    hist = {k: np.array([h[k] for h in ctrl.history]) for k in ctrl.history[0]}
    rec, series = run_metrics(p, sc, res, hist)
    rec.update(seed=spec.seed, feedback=spec.feedback)
    return RunOutcome(rec, series if spec.series else None, wall)


def run_batch(specs: list[CourseRun]) -> list[RunOutcome]:
    """:func:`run_course` over a batch (the campaign engine's batch function)."""
    return [run_course(s) for s in specs]
