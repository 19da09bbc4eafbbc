"""Traction-aware balancing on a course that changes under the wheels, and the traction campaign.

``python -m study.traction_study [--quick] [--out DIR]`` runs every controller
on the course scenarios (velocity commands and pushes) in the robot's 50 Hz
loop, with a friction estimator in every run, then the traction campaign
(:mod:`study.traction_study.campaign`: randomized courses, every controller on
the same ones), every run a task of the campaign engine, and publishes
``reports/out/traction_study/``:

- ``metrics.json``: one record per controller x scenario with the robot's
  sensor set (the default feedback: ``x`` and ``x_dot`` estimated, see
  :mod:`study.traction_study.controllers`);
- ``ideal_feedback.json``: the same scenarios with the true ``x`` and ``x_dot``
  fed back (:data:`IDEAL_CONTROLLERS`), the labelled comparison;
- ``campaign_summary.json``: per controller x feedback x scenario kind: runs,
  completed with its Wilson interval, speed RMS error, drift, falls, invalid
  runs, peak currents, RW momentum
  (:func:`study.traction_study.campaign_summary.summary_records`);
- ``campaign.json``: the campaign's settings, its draws (course, command, push,
  seed), the completion rule, the ``findings`` (where the traction-aware
  controllers win or lose against the best fixed controller, and why) and
  the robot-against-ideal comparison per controller and kind;
- ``campaign_runs.json``: one record per campaign run;
- ``checks.json``: integrator check across a transition, stability
  certificates of the schedule, estimator settings, the sensor ablation;
  ``series.npz``: every scenario run's time series (robot feedback);
  ``session.json``: wall clock.

Completion is judged per scenario kind by :mod:`study.traction_study.completion`
(position and final speed within tolerance, not fallen, physically valid).
The NMPC variants (fixed, estimated and switched prediction models) are in
:mod:`study.traction_study.nmpc`; they track each scenario's reference.

``--quick`` (CI) runs the same scenarios with a coarser certificate grid, the
ideal twins of the linear designs only (:data:`QUICK_IDEAL_CONTROLLERS`) and a
small campaign (:data:`QUICK_PER_KIND` draw per kind), to stay near 3 min on 2 cores.  Scenarios are checked
before any run: a malformed one stops the session with exit code 2 and a
message naming it.

The ``[offset]`` variants (:data:`OFFSET_CONTROLLERS`: the traction-aware
controller and each NMPC variant) run only where the Section 5 sensor is in
the loop (:func:`runs_on`): their observer's EKF carries a tilt-offset state
beside the IMU's one-period delay (:mod:`twr.estimation.ekf`) and they feed
back its current-time, offset-free tilt and tilt rate
(:meth:`twr.estimation.TractionObserver.feedback`) instead of the measured
ones.
"""

from __future__ import annotations

import argparse
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from study.common.bundle import write_json, write_series
from study.common.session import Context, InputError, Session, run
from study.traction_study.ablation import ABLATION_CONTROLLERS, ablation_record, ablation_specs
from study.traction_study.campaign import CAMPAIGN_CONTROLLERS, CampaignSettings
from study.traction_study.campaign import specs as campaign_specs
from study.traction_study.campaign_summary import feedback_records, findings, summary_records
from study.traction_study.certificates import schedule_checks, write_certificates
from study.traction_study.completion import RULE
from study.traction_study.controllers import (
    CONTROL_RATE_HZ,
    CONTROLLERS,
    DITHER_A,
    DITHER_HZ,
    IDEAL,
    ROBOT,
    SUBSTEPS,
    check_controllers,
    runs_on,
    sim_config,
)
from study.traction_study.metrics import PEAK_TOL
from study.traction_study.nmpc import NMPC_CONTROLLERS, NMPC_HORIZON, SWITCHED_MODELS, TERMINAL_UPDATE_REL
from study.traction_study.runs import CourseRun, RunOutcome, run_batch
from study.traction_study.scenarios import SCENARIOS, Scenario, ScenarioError, check_scenarios
from twr.controller_spec import OFFSET, ControllerSpec
from twr.course import COURSES
from twr.estimation import MeasurementModel
from twr.estimation.ekf import EKFTuning
from twr.estimation.inertial import InertialTuning
from twr.interpretation import MAIN, resolve
from twr.lqr import design, tuned_weights
from twr.params import PlantParams
from twr.reference import ProfileError
from twr.rig.sensors import SECTION5_SENSOR
from twr.scheduled import DRIVE_DESIGN, RW_DESIGN
from twr.simulate import SimConfig, simulate
from twr.state import N_STATES, PHI_DOT, THETA, X_DOT, X
from twr.surfaces import get_surface

__all__ = ["BASE_SEED", "IDEAL_CONTROLLERS", "QUICK_IDEAL_CONTROLLERS", "QUICK_PER_KIND", "FULL_PER_KIND",
           "StudyResult", "run_study", "TractionStudy", "main"]

log = logging.getLogger("study.traction_study")

NAME = "traction_study"
BASE_SEED = 20261215
IDEAL_CONTROLLERS: tuple[str, ...] = CAMPAIGN_CONTROLLERS
"""The controllers also run with the true ``x`` and ``x_dot`` on the scenarios (the labelled comparison)."""
QUICK_IDEAL_CONTROLLERS: tuple[str, ...] = tuple(c for c in CAMPAIGN_CONTROLLERS if not c.startswith("nmpc"))
"""``--quick``: the ideal twins of the linear designs only (an NMPC run costs about twenty of theirs)."""
QUICK_PER_KIND, FULL_PER_KIND = 1, 20
"""Campaign draws per scenario kind (``--quick`` and full)."""


@dataclass
class StudyResult:
    """Everything the study computed: run records and series, checks, wall times, the schedule's certificates."""

    records: list[dict[str, Any]] = field(default_factory=list)
    series: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    checks: dict[str, Any] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    certificates: dict[str, Any] = field(default_factory=dict)
    ideal: list[dict[str, Any]] = field(default_factory=list)
    campaign: dict[str, Any] = field(default_factory=dict)
    campaign_runs: list[dict[str, Any]] = field(default_factory=list)
    campaign_summary: list[dict[str, Any]] = field(default_factory=list)


def integrator_check(p: PlantParams, quick: bool) -> dict[str, Any]:
    """RK4 at the study's step against a 4x finer step, driving across the dry-to-ice transition at 0.5 m/s."""
    z0 = np.zeros(N_STATES)
    z0[X], z0[X_DOT], z0[PHI_DOT] = 0.6, 0.5, 0.5 / p.r
    ctrl = design(DRIVE_DESIGN, p, tuned_weights(MAIN, DRIVE_DESIGN)).feedback()
    surface = get_surface("course_ice_patch")
    dur = 2.0
    coarse = simulate(p, surface, ctrl, z0, sim_config(dur))
    fine = simulate(p, surface, ctrl, z0, SimConfig(duration_s=dur, control_rate_hz=CONTROL_RATE_HZ,
                                                    substeps=4 * SUBSTEPS))
    err = np.abs(coarse.z - fine.z).max(axis=0)
    return {"surface": surface.name, "transition_m": COURSES[surface.name].transition_m,
            "x_start_m": float(coarse.z[0, X]), "x_end_m": float(coarse.z[-1, X]),
            "step_s": 1.0 / CONTROL_RATE_HZ / SUBSTEPS, "fine_step_s": 1.0 / CONTROL_RATE_HZ / SUBSTEPS / 4,
            "max_abs_error": {"x_m": float(err[X]), "theta_rad": float(err[THETA]), "x_dot_mps": float(err[X_DOT]),
                              "phi_dot_rad_s": float(err[PHI_DOT]), "all_states": float(err.max())},
            "mu_range": [float(coarse.mu.min()), float(coarse.mu.max())]}


def _nmpc_settings(p: PlantParams, controllers: Sequence[str]) -> dict[str, Any]:
    """What the NMPC variants were: horizon, the estimated model's mapping and cap, the switched thresholds."""
    rec: dict[str, Any] = {"horizon": NMPC_HORIZON, "method": "rti", "variants": [c for c in controllers
                                                                                 if c in NMPC_CONTROLLERS],
                           "runs_on": "every scenario, tracking the scenario's plant reference (a parameter of "
                                      "the problem over the horizon)",
                           "switched_models_by_slope": [list(m) for m in SWITCHED_MODELS]}
    if "nmpc_rti[estimated model]" in controllers:
        from mpc.controller import shared_ocp
        from mpc.friction_model import (
            ICE_PEAK,
            ICE_SLOPE,
            RESOLUTION_TOL,
            resolved_slope,
            scaled_ice,
            slip_resolution,
        )
        from mpc.problem import MPCConfig
        from twr.course import DRY

        ocp = shared_ocp(MPCConfig(horizon=NMPC_HORIZON, dt=1.0 / CONTROL_RATE_HZ), p)
        cap = resolved_slope(ocp, p)
        dry = slip_resolution(ocp, p, DRY)
        rec["estimated_model"] = {
            "law": "mu(v_r) = s mu_ice(a v_r), s = mu_peak_hat / mu_peak_ice, a = k_hat / (s k_ice)",
            "slope": "k_schedule = min(k, k_secant)", "ice_slope": ICE_SLOPE, "ice_peak": ICE_PEAK,
            "max_slope": cap, "resolution_tol": RESOLUTION_TOL, "rk4_substeps": ocp.cfg.substeps,
            "slip_mode_at_cap": slip_resolution(ocp, p, scaled_ice(1.0, cap / ICE_SLOPE)),
            "slip_mode_dry": dry, "terminal_update_rel": TERMINAL_UPDATE_REL}
    return rec


def _cost(spec: CourseRun) -> float:
    """A rough cost (an NMPC period about 20 of the others): the long runs start first."""
    return spec.scenario.duration_s * (20.0 if spec.controller.startswith("nmpc") else 1.0)


def serial_map(specs: Sequence[CourseRun]) -> list[RunOutcome]:
    """The runs one after the other in this process (tests, and a study without an engine)."""
    return run_batch(list(specs))


def engine_map(engine: Any) -> Callable[[Sequence[CourseRun]], list[RunOutcome]]:
    """The runs as single-run tasks of the campaign engine, the longest first."""
    def run_all(specs: Sequence[CourseRun]) -> list[RunOutcome]:
        specs = list(specs)
        order = sorted(range(len(specs)), key=lambda i: -_cost(specs[i]))
        return engine.map_batches(run_batch, specs, [[i] for i in order], name=NAME, desc="traction runs")
    return run_all


def study_specs(scenarios: Sequence[Scenario], controllers: Sequence[str],
                ideal_controllers: Sequence[str]) -> tuple[list[CourseRun], list[CourseRun], list[CourseRun]]:
    """The scenario runs (robot feedback, with series), their ideal-feedback twins, and the sensor ablation."""
    robot = [CourseRun(sc, c, ROBOT, BASE_SEED + i) for i, sc in enumerate(scenarios) for c in controllers
             if runs_on(c, sc)]
    ideal = [CourseRun(sc, c, IDEAL, BASE_SEED + i, series=False) for i, sc in enumerate(scenarios)
             for c in ideal_controllers if c in controllers and runs_on(c, sc)]
    ablation = ablation_specs([(s, BASE_SEED + i) for i, s in enumerate(scenarios) if s.sensor_in_loop],
                              [c for c in ABLATION_CONTROLLERS if c in controllers])
    return robot, ideal, ablation


def run_study(scenarios: Sequence[Scenario] = SCENARIOS, controllers: Sequence[str] = CONTROLLERS,
              quick: bool = False, campaign: CampaignSettings | None = None,
              ideal_controllers: Sequence[str] = IDEAL_CONTROLLERS,
              map_runs: Callable[[Sequence[CourseRun]], list[RunOutcome]] = serial_map,
              submit: Callable[..., Any] | None = None) -> StudyResult:
    """Every controller on every scenario (checked first), the ideal-feedback twins, the ablation and the campaign.

    ``map_runs`` runs a list of :class:`~study.traction_study.runs.CourseRun` (in this process by default, or
    on the engine: :func:`engine_map`); ``submit(fn, *args)`` (the engine's) computes the certificates beside
    the runs (``None``: here, after them).  ``campaign=None``: no campaign.
    """
    check_scenarios(scenarios)
    check_controllers(controllers)
    p = resolve(MAIN)
    out = StudyResult()
    robot, ideal, ablation = study_specs(scenarios, controllers, ideal_controllers)
    camp = campaign_specs(campaign) if campaign is not None else []
    future = submit(schedule_checks, p, quick, list(scenarios)) if submit is not None else None
    t0 = time.perf_counter()
    outs = map_runs([*robot, *ideal, *ablation, *camp])
    out.timings["runs_s"] = time.perf_counter() - t0
    o_robot = outs[:len(robot)]
    o_ideal = outs[len(robot):len(robot) + len(ideal)]
    o_abl = outs[len(robot) + len(ideal):len(robot) + len(ideal) + len(ablation)]
    o_camp = outs[len(robot) + len(ideal) + len(ablation):]
    for spec, o in zip(robot, o_robot, strict=True):
        out.records.append(o.record)
        out.series[spec.key] = o.series or {}
        out.timings[spec.key] = o.wall_s
        r = o.record
        log.info("%-15s %-17s fell=%-5s done=%-5s dist=%5.2f m  v_rms=%.3f  tilt=%5.1f deg  peak err=%s",
                 spec.controller, spec.scenario.name, r["fell"], r["completed"], r["distance_m"],
                 r["velocity_rms_error_mps"], r["max_tilt_deg"], r["mu_peak_estimate_error_pct"])
    for spec, o in zip(ideal, o_ideal, strict=True):
        out.ideal.append(o.record)
        out.timings[spec.key] = o.wall_s
    out.checks["sensor_ablation"] = [ablation_record(s, o) for s, o in zip(ablation, o_abl, strict=True)]
    if campaign is not None:
        out.campaign_runs = [o.record for o in o_camp]
        out.timings["campaign_run_s"] = float(sum(o.wall_s for o in o_camp))
        out.campaign_summary = summary_records(out.campaign_runs)
        out.campaign = {
            "settings": campaign.record(), "rule": RULE.record(),
            "draws": [{**s.scenario.record(), "seed": s.seed} for s in camp
                      if s.controller == campaign.controllers[0] and s.feedback == campaign.feedbacks[0]],
            "findings": findings(out.campaign_runs, out.campaign_summary),
            "feedback": feedback_records(out.campaign_runs),
        }
    t0 = time.perf_counter()
    out.checks["integrator"] = integrator_check(p, quick)
    sched, lmi_wall, out.certificates = future.result() if future is not None else schedule_checks(p, quick,
                                                                                                   scenarios)
    out.checks["schedule"] = sched
    out.timings["checks_s"] = time.perf_counter() - t0
    out.timings["lmi_solve_s"] = lmi_wall
    out.checks["scenarios"] = [s.record() for s in scenarios]
    out.checks["settings"] = {
        "interpretation": MAIN, "control_rate_hz": CONTROL_RATE_HZ, "rk4_substeps": SUBSTEPS,
        "quick": quick, "base_seed": BASE_SEED, "peak_tolerance": PEAK_TOL, "controllers": list(controllers),
        "completion": RULE.record(),
        "feedback": {
            "default": ROBOT, "comparison": IDEAL,
            "ideal_controllers": [c for c in ideal_controllers if c in controllers],
            ROBOT: "x and x_dot fed back are the observer's estimates (accelerometer velocity increments "
                   "with the tilt drift leaking in as g sin(drift), corrected by the wheel speed where the estimated "
                   "slope says the ground grips and the innovation passes its gate); the true x and x_dot never "
                   "reach the control law",
            IDEAL: "the true x and x_dot fed back (the study's earlier loop)",
            "ground_speed_filter": InertialTuning().record()},
        "fixed_designs": {"drive": DRIVE_DESIGN, "rw": RW_DESIGN},
        "dither": {"amplitude_A": DITHER_A, "frequency_hz": DITHER_HZ, "controllers": ["traction_aware"]},
        "estimator_sensor": SECTION5_SENSOR.record(),
        "estimator": "EKF (mu random walk) + errors-in-variables slip slope + slip-slope peak map; ground speed "
                     "by the inertial odometry filter",
        "offset_variants": {
            "controllers": [c for c in controllers if ControllerSpec.parse(c).estimator == OFFSET],
            "runs_on": [s.name for s in scenarios if s.sensor_in_loop],
            "feedback": "the EKF's current-time tilt and tilt rate less the estimated tilt offset, and the "
                        "estimated x and x_dot; the encoders as measured",
            "ekf": {"tilt_noise_deg": EKFTuning().tilt_noise_deg,
                    "offset_per_sqrt_s_deg": EKFTuning().offset_per_sqrt_s_deg,
                    "offset0_std_deg": EKFTuning().offset0_std_deg,
                    "delays_modelled": list(MeasurementModel(SECTION5_SENSOR, 0.02, 1, 0).channel_delays)}},
        "nmpc": _nmpc_settings(p, controllers),
    }
    return out


class TractionStudy(Session):
    """``nox -s traction_study``."""

    name = NAME
    title = "Traction-aware balancing on courses with an ice patch and a frictionless strip (50 Hz loop)"
    quick_help = f"coarser certificate grid and {QUICK_PER_KIND} campaign draws per kind (CI)"
    uses_engine = True

    def add_arguments(self, ap: argparse.ArgumentParser) -> None:
        ap.add_argument("--per-kind", type=int, help=f"campaign draws per scenario kind (default {FULL_PER_KIND}, "
                                                     f"quick {QUICK_PER_KIND}; 0: no campaign)")

    def check(self, args: Any) -> None:
        try:
            check_scenarios(SCENARIOS)
            check_controllers(CONTROLLERS)
            per_kind = args.per_kind if args.per_kind is not None else (QUICK_PER_KIND if args.quick
                                                                        else FULL_PER_KIND)
            self.campaign = CampaignSettings(per_kind=per_kind)
        except (ScenarioError, ProfileError) as exc:
            raise InputError(str(exc)) from None

    def compute(self, ctx: Context) -> StudyResult:
        engine = ctx.engine()
        with ctx.phase("course runs, sensor ablation and campaign on the engine", unit="run"):
            res = run_study(quick=ctx.quick, campaign=self.campaign if self.campaign.per_kind else None,
                            ideal_controllers=QUICK_IDEAL_CONTROLLERS if ctx.quick else IDEAL_CONTROLLERS,
                            map_runs=engine_map(engine), submit=engine.submit)
        self.details["timings_s"] = res.timings
        return res

    def write(self, ctx: Context, results: StudyResult) -> None:
        b = ctx.bundle
        write_json(b / "metrics.json", results.records)
        write_json(b / "ideal_feedback.json", results.ideal)
        write_json(b / "checks.json", results.checks)
        if results.campaign:
            write_json(b / "campaign.json", results.campaign)
            write_json(b / "campaign_summary.json", results.campaign_summary)
            write_json(b / "campaign_runs.json", results.campaign_runs)
        write_certificates(b, results.certificates)
        write_series(b / "series.npz", results.series, meta={"runs": sorted(results.series)})

    def settings(self, args: Any, results: StudyResult) -> dict[str, Any]:
        return {**results.checks["settings"], "campaign": results.campaign.get("settings")}

    def summary(self, results: StudyResult) -> list[str]:
        lines = []
        for c in ("reaction_wheel", "traction_aware"):
            rs = [r for r in results.records if r["controller"] == c]
            lines.append(f"{c}: {sum(r['completed'] for r in rs)} of {len(rs)} scenarios completed (robot feedback)")
        for f in results.campaign.get("findings", []):
            if f["metric"] == "completed":
                lines.append(f"campaign, {f['controller']} on {f['scenario_kind']}: {100 * f['value']:.0f} % against "
                             f"{100 * f['best_fixed_value']:.0f} % ({f['best_fixed']}): {f['verdict']}")
        return lines


def main(argv: list[str] | None = None) -> int:
    """``python -m study.traction_study [--quick] [--out DIR]``; returns the exit code."""
    return run(TractionStudy(), argv)
