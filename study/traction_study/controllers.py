"""The traction study's controllers: names, loop settings, and how each is built for a scenario.

**Feedback** (:data:`FEEDBACKS`).  ``"robot"`` (the default): every controller feeds back the robot's own
estimate of its ground position and speed (:meth:`twr.estimation.TractionObserver.feedback` with
``feed_ground_speed``: the accelerometer's velocity increments, corrected by the wheel speed where the
ground grips), never the true ``x`` and ``x_dot``.  ``"ideal"``: the true ``x`` and ``x_dot`` (the study's
earlier loop), kept as the labelled comparison.  The observer is the same in both (it estimates the
friction from the same measurements); only what the control law reads differs.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from study.common.controllers import EXTRA_CONTROLLERS
from study.traction_study.nmpc import NMPC_CONTROLLERS, make_observed_nmpc
from study.traction_study.scenarios import Scenario, ScenarioError
from twr.controller_spec import OFFSET, ControllerSpec
from twr.estimation import MeasurementModel, TractionObserver
from twr.interpretation import MAIN
from twr.lqr import design, tuned_weights
from twr.params import PlantParams
from twr.reference import Reference, ReferenceTracking
from twr.rig.sensors import SECTION5_SENSOR, SensorModel
from twr.scheduled import TractionScheduled, default_schedule
from twr.simulate import SimConfig

__all__ = ["CONTROL_RATE_HZ", "SUBSTEPS", "CONTROLLERS", "OFFSET_CONTROLLERS", "FIXED_CONTROLLERS", "DITHER_A",
           "DITHER_HZ", "FEEDBACKS", "ROBOT", "IDEAL", "check_controllers", "check_feedback", "runs_on", "sim_config",
           "fixed_gain", "observer", "make_controller", "ObservedTracking"]

ROBOT = "robot"
"""Feedback of the robot's sensor set: ``x`` and ``x_dot`` estimated (the default)."""
IDEAL = "ideal"
"""Feedback of the true ``x`` and ``x_dot`` (the comparison)."""
FEEDBACKS: tuple[str, ...] = (ROBOT, IDEAL)

CONTROL_RATE_HZ = 50.0  # the robot's loop (Sec. 5)
SUBSTEPS = 20  # RK4 step 1 ms: resolves the dry law's slip mode (about -1400 1/s) and the transitions
OFFSET_CONTROLLERS: tuple[str, ...] = tuple(
    str(ControllerSpec.parse(c).with_estimator(OFFSET)) for c in ("traction_aware", *NMPC_CONTROLLERS))
"""Variants that feed back the observer's current-time, tilt-offset-free state (run with the sensor in the loop)."""
CONTROLLERS: tuple[str, ...] = ("baseline", "low_friction", "reaction_wheel", "robust", "traction_aware",
                                 "traction_aware[passive]", *NMPC_CONTROLLERS, *OFFSET_CONTROLLERS)
FIXED_CONTROLLERS: tuple[str, ...] = ("baseline", "low_friction", "reaction_wheel", "robust")
"""Controllers with one fixed gain (tracking the reference through it)."""
DITHER_A = 1.5  # probing drive current of the traction-aware controller (A); "[passive]" runs without it
DITHER_HZ = 2.0


def check_controllers(controllers: Sequence[str]) -> None:
    """Every controller name known (:data:`CONTROLLERS`), checked before any run."""
    unknown = [c for c in controllers if c not in CONTROLLERS]
    if unknown:
        raise ScenarioError(f"unknown controllers {unknown}; known: {list(CONTROLLERS)}")


def check_feedback(feedback: str) -> None:
    """``feedback`` is one of :data:`FEEDBACKS`."""
    if feedback not in FEEDBACKS:
        raise ScenarioError(f"unknown feedback {feedback!r}; one of {list(FEEDBACKS)}")


def runs_on(controller: str, scenario: Scenario) -> bool:
    """Whether the study runs ``controller`` on ``scenario``: ``[offset]`` variants need the sensor in the loop."""
    return scenario.sensor_in_loop or ControllerSpec.parse(controller).estimator != OFFSET


def sim_config(duration_s: float) -> SimConfig:
    return SimConfig(duration_s=duration_s, control_rate_hz=CONTROL_RATE_HZ, substeps=SUBSTEPS)


def fixed_gain(name: str, p: PlantParams) -> np.ndarray:
    if name == "robust":
        return np.asarray(EXTRA_CONTROLLERS["robust"](MAIN, p).gain, float)  # type: ignore[attr-defined]
    return design(name, p, tuned_weights(MAIN, name)).plant_gain


def observer(p: PlantParams, cfg: SimConfig, seed: int, errors_applied: bool = False,
             tilt_offset: bool = False, sensor: SensorModel = SECTION5_SENSOR, feedback: str = ROBOT,
             x0_m: float = 0.0) -> TractionObserver:
    """The estimator on the Section 5 sensor; it adds the errors itself unless the simulator already did.

    ``tilt_offset``: the EKF with a tilt-offset state (the ``[offset]`` variants); ``sensor``: another sensor
    model (the sensor ablation's parts of Section 5's); ``feedback``: :data:`ROBOT` makes its
    :meth:`~twr.estimation.TractionObserver.feedback` replace ``x`` and ``x_dot`` by the estimates; ``x0_m``:
    the start position the robot knows.  The accelerometer was calibrated at rest: the tilt error's drift leaks
    into it (``tilt_leak_g_mps2 = g``, :class:`twr.estimation.MeasurementModel`).
    """
    check_feedback(feedback)
    meas = MeasurementModel(sensor, cfg.dt, cfg.n_steps + 1, seed=seed, apply_errors=not errors_applied,
                            tilt_leak_g_mps2=p.g)
    return TractionObserver(p, meas, tilt_offset=tilt_offset, feed_ground_speed=feedback == ROBOT, x0_m=x0_m)


@dataclass
class ObservedTracking:
    """A fixed-gain tracking controller with a traction observer; it feeds back the observer's state if asked.

    ``estimated_feedback=False``: the gain on ``y`` itself (the observer only watches, as
    :class:`twr.reference.EstimatingTracking`); ``True``: on :meth:`TractionObserver.feedback` (the robot's
    estimate of ``x`` and ``x_dot``, and with the offset state its tilt).
    """

    inner: ReferenceTracking
    observer: TractionObserver
    estimated_feedback: bool = False
    name: str = ""
    history: list[dict[str, float]] = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        self.name = self.name or self.inner.name

    def reset(self) -> None:
        self.inner.reset()
        self.observer.reset()
        self.history = []

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        self.observer.update(y)
        z = self.observer.feedback(y) if self.estimated_feedback else y
        u = self.inner(t, z)
        self.observer.applied(u)
        self.history.append(dict(self.info()))
        return u

    def info(self) -> Mapping[str, float]:
        return {**self.inner.info(), **self.observer.estimate.record()}


def make_controller(name: str, p: PlantParams, scenario: Scenario, seed: int,
                    gains: dict[str, np.ndarray], sensor: SensorModel = SECTION5_SENSOR,
                    feedback: str = ROBOT) -> Any:
    """The controller ``name`` with the scenario's command and a traction observer (seeded).

    An ``[offset]`` variant needs the sensor in the loop (:func:`runs_on`); it raises :class:`ScenarioError`
    otherwise.  ``sensor``: the sensor model the observer reads (the loop's, if the scenario has it in the loop);
    ``feedback``: :data:`ROBOT` (estimated ``x``, ``x_dot``) or :data:`IDEAL` (the true ones).
    """
    check_feedback(feedback)
    cfg = sim_config(scenario.duration_s)
    spec = ControllerSpec.parse(name)
    offset = spec.estimator == OFFSET
    if offset and not scenario.sensor_in_loop:
        raise ScenarioError(f"{name!r} feeds back the estimate of a sensor in the loop; scenario {scenario.name!r} "
                            "has exact feedback")
    obs = observer(p, cfg, seed, scenario.sensor_in_loop, tilt_offset=offset, sensor=sensor, feedback=feedback,
                   x0_m=scenario.x0_m)
    estimated = offset or feedback == ROBOT
    ref = Reference(scenario.profile, p, x0=scenario.x0_m)
    if spec.base.startswith("nmpc"):
        ctrl = make_observed_nmpc(str(spec.bare), p, obs, CONTROL_RATE_HZ, ref, estimated_feedback=estimated)
        ctrl.name = name
        return ctrl
    if spec.base == "traction_aware":
        dither = 0.0 if "passive" in spec.options else DITHER_A
        return TractionScheduled(name, default_schedule(p, MAIN), ref, obs,
                                 dither_A=dither, dither_hz=DITHER_HZ, estimated_feedback=estimated)
    return ObservedTracking(ReferenceTracking(name, gains[name], ref), obs, estimated_feedback=estimated)
