"""Which part of Section 5's sensor defeats a controller on a sensor-in-the-loop scenario of the traction study.

For each scenario with the sensor in the loop and each controller of :data:`ABLATION_CONTROLLERS`, the run is
repeated with one part of :data:`twr.rig.sensors.SECTION5_SENSOR` at a time on the feedback (:data:`CASES`:
the 1 deg tilt bias alone, the one-period IMU delay alone, the full sensor without its bias and drift), the
controller's observer reading the same sensor.  Each record: outcome, distance, velocity RMS error and the
fraction of periods with a current at its limit (``checks.json`` ``sensor_ablation``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

from study.traction_study.controllers import ROBOT
from study.traction_study.runs import CourseRun, RunOutcome
from study.traction_study.scenarios import Scenario
from twr.rig.sensors import SECTION5_SENSOR, SensorModel

__all__ = ["ABLATION_CONTROLLERS", "CASES", "ABLATION_KEYS", "case_sensor", "ablation_specs", "ablation_record"]

ABLATION_CONTROLLERS: tuple[str, ...] = ("traction_aware", "nmpc_rti[ice model]")
CASES: tuple[str, ...] = ("bias", "delay", "no_bias")
"""The tilt bias alone; the IMU delay alone; the full sensor less its bias and drift (delay and noise)."""


def case_sensor(case: str) -> SensorModel:
    """The sensor of an ablation case (parts of :data:`twr.rig.sensors.SECTION5_SENSOR`)."""
    s, quiet = SECTION5_SENSOR, SensorModel()
    cases = {"bias": replace(quiet, tilt_bias_deg=s.tilt_bias_deg),
             "delay": replace(quiet, delay_steps=s.delay_steps),
             "no_bias": replace(s, tilt_bias_deg=0.0, tilt_drift_deg_per_sqrt_s=0.0)}
    if case not in cases:
        raise ValueError(f"unknown sensor case {case!r}; one of {CASES}")
    return cases[case]


ABLATION_KEYS: tuple[str, ...] = ("fell", "t_fall_s", "completed", "distance_m", "commanded_distance_m",
                                  "velocity_rms_error_mps", "saturated_fraction", "max_tilt_deg", "feedback")


def ablation_specs(runs: Sequence[tuple[Scenario, int]], controllers: Sequence[str],
                   feedback: str = ROBOT) -> list[CourseRun]:
    """One run per (scenario, controller, case) for ``(scenario, seed)`` pairs (scenarios with the sensor in the loop).

    Pass the seed the study used for the scenario: the noise and drift of the cases are then those of its run.
    """
    return [CourseRun(sc, name, feedback, seed, series=False, sensor=case_sensor(case))
            for sc, seed in runs for name in controllers for case in CASES]


def ablation_record(spec: CourseRun, out: RunOutcome) -> dict[str, Any]:
    """The ``checks.json`` ``sensor_ablation`` record of one ablation run."""
    case = next(c for c in CASES if case_sensor(c) == spec.sensor)
    return {"scenario": spec.scenario.name, "controller": spec.controller, "case": case, "sensor": spec.sensor.record(),
            **{k: out.record[k] for k in ABLATION_KEYS}}
