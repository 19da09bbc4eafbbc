"""Traction-aware balancing on a course that changes under the wheels (issue 11).

``python -m study.traction_study [--quick] [--out DIR]`` runs every controller
on the course scenarios (velocity commands and pushes) in the robot's 50 Hz
loop, with a friction estimator in every run, and publishes
``reports/out/traction_study/`` (``metrics.json``: one record per controller x
scenario; ``checks.json``: integrator check across a transition, stability
certificates of the schedule, estimator settings; ``series.npz``: every run's
time series; ``session.json``: wall clock) and ``traction_study.pdf``.
The NMPC variants (fixed, estimated and switched prediction models) are in
:mod:`study.traction_nmpc`; they track each scenario's reference.

``--quick`` (CI) runs the same scenarios with a coarser certificate grid.
Scenarios are checked before any run: a malformed one stops the session with
exit code 2 and a message naming it.

The ``[offset]`` variants (:data:`OFFSET_CONTROLLERS`: the traction-aware
controller and each NMPC variant) run only where the Section 5 sensor is in
the loop (:func:`runs_on`): their observer's EKF carries a tilt-offset state
beside the IMU's one-period delay (:mod:`twr.estimation.ekf`) and they feed
back its current-time, offset-free tilt and tilt rate
(:meth:`twr.estimation.TractionObserver.feedback`) instead of the measured
ones.  Where the feedback is exact there is nothing to correct, and the
existing controllers are unchanged everywhere.
"""

from __future__ import annotations

import argparse
import inspect
import logging
import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from study.traction_ablation import ABLATION_CONTROLLERS, sensor_ablation
from study.traction_nmpc import (
    NMPC_CONTROLLERS,
    NMPC_HORIZON,
    SWITCHED_MODELS,
    TERMINAL_UPDATE_REL,
    make_observed_nmpc,
)
from twr.course import COURSES, peak_along
from twr.estimation import ESTIMATOR_SENSOR, MeasurementModel, PeakMap, TractionObserver
from twr.estimation.ekf import EKFTuning
from twr.interpretation import resolve
from twr.lqr import design, tuned_weights
from twr.metrics import saturated_fraction
from twr.params import PlantParams
from twr.reference import EstimatingTracking, ProfileError, Reference, ReferenceTracking, VelocityProfile
from twr.rig.sensors import SensorModel
from twr.scheduled import (
    DRIVE_DESIGN,
    RW_DESIGN,
    TractionScheduled,
    certify_schedule,
    default_schedule,
    frozen_eigenvalues,
)
from twr.scheduled_certificate import certify_interval, max_rate, max_slope_gradient, schedule_family
from twr.simulate import SimConfig, simulate
from twr.state import N_STATES, OMEGA, PHI, PHI_DOT, THETA, X_DOT, X
from twr.surfaces import UnknownSurfaceError, get_surface

__all__ = ["Scenario", "ScenarioError", "SCENARIOS", "CONTROLLERS", "OFFSET", "OFFSET_CONTROLLERS", "runs_on",
           "check_scenarios", "run_study", "main"]

log = logging.getLogger("study.traction_study")

NAME = "traction_study"
CONFIGURATION = "geared"
DEFAULT_OUT = Path(__file__).resolve().parents[1] / "reports" / "out"
CONTROL_RATE_HZ = 50.0  # the robot's loop (Sec. 5)
SUBSTEPS = 20  # RK4 step 1 ms: resolves the dry law's slip mode (about -1400 1/s) and the transitions
BASE_SEED = 20261215
PEAK_TOL = 0.20  # "within 20 % of the truth"
OFFSET = "[offset]"
"""Suffix of a variant that feeds back the observer's current-time, tilt-offset-free state (module docstring)."""
OFFSET_CONTROLLERS: tuple[str, ...] = tuple(f"{c}{OFFSET}" for c in ("traction_aware", *NMPC_CONTROLLERS))
CONTROLLERS: tuple[str, ...] = ("baseline", "low_friction", "reaction_wheel", "robust", "traction_aware",
                                 "traction_aware[passive]", *NMPC_CONTROLLERS, *OFFSET_CONTROLLERS)
DITHER_A = 1.5  # probing drive current of the traction-aware controller (A); "[passive]" runs without it
DITHER_HZ = 2.0


class ScenarioError(ValueError):
    """A malformed scenario; the message names it and the problem."""


@dataclass(frozen=True)
class Scenario:
    """One course run: a surface, a velocity command, pushes, a start tilt and a duration."""

    name: str
    surface: str
    profile: VelocityProfile
    duration_s: float
    pushes: tuple[tuple[float, float], ...] = ()  # (t_s, impulse_Ns)
    tilt0_deg: float = 0.0
    x0_m: float = 0.0
    sensor_in_loop: bool = False  # Section 5 errors on the feedback too (simulate's sensor=), not only the estimator
    description: str = ""

    def check(self) -> None:
        """Raise :class:`ScenarioError` naming the problem (before any run)."""
        where = f"scenario {self.name!r}"
        try:
            get_surface(self.surface)
        except UnknownSurfaceError as exc:
            raise ScenarioError(f"{where}: {exc}") from None
        if not (isinstance(self.duration_s, (int, float)) and math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ScenarioError(f"{where}: duration_s must be > 0, got {self.duration_s!r}")
        if not isinstance(self.profile, VelocityProfile):
            raise ScenarioError(f"{where}: profile must be a VelocityProfile, got {type(self.profile).__name__}")
        if self.profile.v_max > 1.0:
            raise ScenarioError(f"{where}: commanded speed {self.profile.v_max:g} m/s exceeds 1 m/s, which needs more "
                                "than the 5 A drive limit against gear friction (b_drive v / r / k_drive)")
        for push in self.pushes:
            if len(push) != 2 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in push):
                raise ScenarioError(f"{where}: a push is (t_s, impulse_Ns), got {push!r}")
            if not 0 <= push[0] < self.duration_s:
                raise ScenarioError(f"{where}: push at t={push[0]!r} s is outside the run (0, {self.duration_s:g})")
        if not (isinstance(self.x0_m, (int, float)) and math.isfinite(self.x0_m)):
            raise ScenarioError(f"{where}: x0_m must be a finite position, got {self.x0_m!r}")
        if not (math.isfinite(self.tilt0_deg) and abs(self.tilt0_deg) < 30):
            raise ScenarioError(f"{where}: tilt0_deg must be a finite angle below 30 deg, got {self.tilt0_deg!r}")

    def record(self) -> dict[str, Any]:
        return {"name": self.name, "surface": self.surface, "profile": self.profile.record(),
                "duration_s": self.duration_s, "pushes": [list(p) for p in self.pushes], "tilt0_deg": self.tilt0_deg,
                "x0_m": self.x0_m,
                "sensor_in_loop": self.sensor_in_loop,
                "description": self.description}


def _scenarios() -> tuple[Scenario, ...]:
    dts = VelocityProfile.drive_then_stop
    return (
        Scenario("strip_drive_stop", "course_ice_strip", dts(0.4, 1.0, 2.0, 8.0, name="drive_stop"), 16.0,
                 description="dry, ice (1-3 m), frictionless strip (3-4 m), dry; drive at 0.4 m/s, stop on the strip"),
        Scenario("strip_drive_stop_sensors", "course_ice_strip", dts(0.4, 1.0, 2.0, 8.0, name="drive_stop"), 16.0,
                 sensor_in_loop=True,
                 description="strip_drive_stop with the Section 5 sensor errors (1 deg tilt bias, drift, noise, "
                             "IMU delay) on the feedback as well"),
        Scenario("strip_cruise", "course_ice_strip", VelocityProfile.ramp(0.3, 1.0, 4.0, name="ramp_cruise"), 20.0,
                 description="ramp to 0.3 m/s and cruise across the whole course"),
        Scenario("patch_step", "course_ice_patch", VelocityProfile.step(0.3, 1.0, name="step"), 16.0,
                 description="dry, ice patch (1-4 m), dry; a 0.3 m/s step command"),
        Scenario("ice_hard_start", "ice", VelocityProfile.step(0.5, 0.5, name="step"), 8.0,
                 description="constant ice; a 0.5 m/s step spins the wheel past the peak of the curve"),
        Scenario("strip_push", "course_ice_strip", VelocityProfile.ramp(0.3, 1.0, 3.0, name="ramp_cruise"), 20.0,
                 pushes=((13.5, -8.0),),
                 description="cruise at 0.3 m/s; an 8 N s backward push on the frictionless strip (x = 3.5 m)"),
        Scenario("strip_start", "course_ice_strip", VelocityProfile.ramp(0.3, 1.0, 3.0, name="ramp_cruise"), 10.0,
                 tilt0_deg=5.0, x0_m=3.4,
                 description="start at rest with a 5 deg tilt on the frictionless strip, then drive onto dry ground"),
        Scenario("strip_hold", "course_ice_strip", VelocityProfile.hold(), 6.0, tilt0_deg=5.0, x0_m=3.4,
                 description="balance from a 5 deg tilt on the frictionless strip (no command)"),
        Scenario("patch_hold", "course_ice_patch", VelocityProfile.hold(), 6.0, tilt0_deg=8.0, x0_m=2.5,
                 description="balance from an 8 deg tilt on the ice patch (no command)"),
        Scenario("ice_brake", "ice", VelocityProfile("drive_brake", (0.5, 2.5, 5.0, 5.0), (0.0, 0.5, 0.5, 0.0)), 9.0,
                 description="constant ice; ramp to 0.5 m/s, then a stop command at once (braking slip)"),
        Scenario("ice_overdrive", "ice", VelocityProfile.ramp(1.0, 3.0, 3.5, name="overdrive"), 6.0,
                 description="constant ice; after 3 s of balancing, a 2 m/s^2 ramp to 1 m/s: five times what the "
                             "ice's peak (0.043 g) can give, so the wheel reaches the peak of the curve"),
        Scenario("ice_push", "ice", VelocityProfile.hold(), 6.0, pushes=((2.0, 10.0),),
                 description="balance on ice; a 10 N s forward push"),
    )


SCENARIOS: tuple[Scenario, ...] = _scenarios()


def check_scenarios(scenarios: Sequence[Scenario], controllers: Sequence[str] = CONTROLLERS) -> None:
    """Every scenario and controller name checked before any run."""
    names = [s.name for s in scenarios]
    if len(set(names)) != len(names):
        raise ScenarioError(f"duplicate scenario names: {names}")
    for s in scenarios:
        if not isinstance(s, Scenario):
            raise ScenarioError(f"not a Scenario: {s!r}")
        s.check()
    unknown = [c for c in controllers if c not in CONTROLLERS]
    if unknown:
        raise ScenarioError(f"unknown controllers {unknown}; known: {list(CONTROLLERS)}")


def runs_on(controller: str, scenario: Scenario) -> bool:
    """Whether the study runs ``controller`` on ``scenario``: ``[offset]`` variants need the sensor in the loop."""
    return scenario.sensor_in_loop or not controller.endswith(OFFSET)


def pushes_supported() -> bool:
    """Whether :func:`twr.simulate.simulate` has the loop helper's ``pushes=`` option."""
    return "pushes" in inspect.signature(simulate).parameters


def _sim_config(duration_s: float) -> SimConfig:
    return SimConfig(duration_s=duration_s, control_rate_hz=CONTROL_RATE_HZ, substeps=SUBSTEPS)


def _fixed_gain(name: str, p: PlantParams) -> np.ndarray:
    if name == "robust":
        from study.extras import EXTRA_CONTROLLERS

        return np.asarray(EXTRA_CONTROLLERS["robust"](CONFIGURATION, p).gain, float)  # type: ignore[attr-defined]
    return design(name, p, tuned_weights(CONFIGURATION, name)).plant_gain


def _observer(p: PlantParams, cfg: SimConfig, seed: int, errors_applied: bool = False,
              tilt_offset: bool = False, sensor: SensorModel = ESTIMATOR_SENSOR) -> TractionObserver:
    """The estimator on the Section 5 sensor; it adds the errors itself unless the simulator already did.

    ``tilt_offset``: the EKF with a tilt-offset state (the ``[offset]`` variants); ``sensor``: another sensor
    model (the sensor ablation's parts of Section 5's).
    """
    return TractionObserver(p, MeasurementModel(sensor, cfg.dt, cfg.n_steps + 1, seed=seed,
                                                apply_errors=not errors_applied), tilt_offset=tilt_offset)


def make_controller(name: str, p: PlantParams, scenario: Scenario, seed: int,
                    gains: dict[str, np.ndarray], sensor: SensorModel = ESTIMATOR_SENSOR) -> Any:
    """The controller ``name`` with the scenario's command and a traction observer (seeded).

    An ``[offset]`` variant needs the sensor in the loop (:func:`runs_on`); it raises :class:`ScenarioError`
    otherwise.  ``sensor``: the sensor model the observer reads (the loop's, if the scenario has it in the loop).
    """
    cfg = _sim_config(scenario.duration_s)
    offset = name.endswith(OFFSET)
    if offset and not scenario.sensor_in_loop:
        raise ScenarioError(f"{name!r} feeds back the estimate of a sensor in the loop; scenario {scenario.name!r} "
                            "has exact feedback")
    base = name.removesuffix(OFFSET)
    obs = _observer(p, cfg, seed, scenario.sensor_in_loop, tilt_offset=offset, sensor=sensor)
    ref = Reference(scenario.profile, p, x0=scenario.x0_m)
    if base.startswith("nmpc"):
        ctrl = make_observed_nmpc(base, p, obs, CONTROL_RATE_HZ, ref, estimated_feedback=offset)
        ctrl.name = name
        return ctrl
    if base.startswith("traction_aware"):
        dither = 0.0 if base.endswith("[passive]") else DITHER_A
        return TractionScheduled(name, default_schedule(p, CONFIGURATION), ref, obs,
                                 dither_A=dither, dither_hz=DITHER_HZ, estimated_feedback=offset)
    return EstimatingTracking(ReferenceTracking(name, gains[name], ref), obs)


def _lead_time(t: np.ndarray, within: np.ndarray, at_peak: np.ndarray) -> float | None:
    """How long before the wheel first reaches the peak the estimate has been within tolerance (s).

    ``None`` if the wheel never reaches the peak; 0 if the estimate is not
    within tolerance when it does.
    """
    hits = np.flatnonzero(at_peak)
    if hits.size == 0:
        return None
    i = int(hits[0])
    if not within[i]:
        return 0.0
    j = i
    while j > 0 and within[j - 1]:
        j -= 1
    return float(t[i] - t[j])


def _nmpc_model_record(hist: dict[str, np.ndarray], n: int) -> dict[str, Any]:
    """The NMPC's prediction model over the run: the estimated law's slope and peak, or the switched model."""
    if "model_slope" in hist:
        k, pk = hist["model_slope"][:n], hist["model_peak"][:n]
        return {"nmpc_model": {"slope_median": float(np.median(k)), "slope_max": float(np.max(k)),
                               "peak_median": float(np.median(pk)), "peak_max": float(np.max(pk)),
                               "terminal_updates": int(hist["terminal_updates"][n - 1])}}
    if "model_index" in hist:
        idx = hist["model_index"][:n]
        return {"nmpc_model": {"switches": int(np.count_nonzero(np.diff(idx))),
                               "fraction_by_model": [float(np.mean(idx == i)) for i in range(int(idx.max()) + 1)]}}
    return {}


def _offset_record(res: Any, hist: dict[str, np.ndarray], n: int) -> dict[str, Any]:
    """The EKF's final tilt-offset estimate against the sensor's tilt error (``[offset]`` variants only).

    The sensor's tilt error at sample ``k`` is ``y_theta[k] - theta[k - d]`` (``d`` the tilt's delay); its mean
    over the last second is the bias plus drift there (the white noise averages to about 0.014 deg).
    """
    if "tilt_offset_hat" not in hist or res.y is None:
        return {}
    d = int(res.meta["sensor"]["state_delays"][THETA])
    y, z = res.y[:n, THETA], res.z[:n, THETA]
    err = y[d:] - z[:n - d] if d else y - z
    last = int(round(1.0 / (res.t[1] - res.t[0]))) if n > 1 else 1
    return {"tilt_offset_hat_final_deg": float(np.rad2deg(hist["tilt_offset_hat"][n - 1])),
            "tilt_error_final_deg": float(np.rad2deg(np.mean(err[-last:])))}


def run_metrics(p: PlantParams, scenario: Scenario, res: Any, hist: dict[str, np.ndarray]) -> tuple[dict, dict]:
    """The metrics record and the saved series of one run."""
    law = get_surface(scenario.surface).friction
    n = min(len(res.t), len(hist["mu_hat"]))
    t, z = res.t[:n], res.z[:n]
    v_ref = np.array([scenario.profile.velocity(ti) for ti in t])
    v_peak, mu_peak = peak_along(law, z[:, X])
    slope = np.array([law.slope_at(xi) for xi in z[:, X]]) if hasattr(law, "slope_at") else \
        np.full(n, law.slope_at_zero)
    mu_peak_hat = hist["mu_peak_hat"][:n]
    valid = mu_peak > 0.01  # peaks below 0.01 (the strip and its edges) are left out of the relative error
    rel = np.full(n, np.nan)
    rel[valid] = np.abs(mu_peak_hat[valid] - mu_peak[valid]) / mu_peak[valid]
    within = np.where(valid, rel <= PEAK_TOL, False)
    at_peak = valid & (np.abs(res.v_r[:n]) >= v_peak)
    rec = {
        "controller": res.controller, "scenario": scenario.name,
        "fell": bool(res.fell), "t_fall_s": res.t_fall,
        "max_tilt_deg": float(np.max(np.abs(np.rad2deg(res.z[:, THETA])))),
        "velocity_rms_error_mps": float(np.sqrt(np.mean((z[:, X_DOT] - v_ref) ** 2))),
        "distance_m": float(res.z[-1, X] - res.z[0, X]),
        "commanded_distance_m": float(scenario.profile.position(scenario.duration_s)),
        "peak_drive_current_A": float(np.max(np.abs(res.u[:, 0]))),
        "peak_rw_current_A": float(np.max(np.abs(res.u[:, 1]))),
        "rw_speed_max_rad_s": float(np.max(np.abs(res.z[:, OMEGA]))),
        "mu_rms_error": float(np.sqrt(np.mean((hist["mu_hat"][:n] - res.mu[:n]) ** 2))),
        "mu_peak_estimate_error_pct": float(100 * np.nanmedian(rel)) if valid.any() else None,
        "mu_peak_lead_time_s": _lead_time(t, within, at_peak),
        "peak_reached": bool(at_peak.any()),
        "t_peak_reached_s": float(t[np.flatnonzero(at_peak)[0]]) if at_peak.any() else None,
    }
    rec["completed"] = bool(not res.fell and rec["distance_m"] >= 0.9 * rec["commanded_distance_m"] - 0.05)
    du = np.diff(res.u[:n, 0])
    rec["drive_current_chatter_A"] = float(np.sqrt(np.mean(du**2))) if du.size else 0.0
    tilt = np.rad2deg(z[:, THETA])
    rec["tilt_rms_deg"] = float(np.sqrt(np.mean(tilt**2)))
    rec["late_tilt_max_deg"] = float(np.max(np.abs(tilt[t >= t[-1] - 1.0])))  # the last second
    rec.update(_nmpc_model_record(hist, n))
    rec["saturated_fraction"] = saturated_fraction(res.u, p, n)
    rec.update(_offset_record(res, hist, n))
    # estimation by kind of ground under the wheel (transitions left out)
    kinds = {"dry": mu_peak > 0.5, "ice": (mu_peak > 0.03) & (mu_peak < 0.06), "frictionless": mu_peak < 1e-3}
    err = hist["mu_hat"][:n] - res.mu[:n]
    rec["mu_rms_error_by_surface"] = {k: (float(np.sqrt(np.mean(err[m] ** 2))) if m.any() else None)
                                      for k, m in kinds.items()}
    rec["k_hat_median_by_surface"] = {k: (float(np.median(hist["k_hat"][:n][m])) if m.any() else None)
                                      for k, m in kinds.items()}
    series = {
        "t": t, "x": z[:, X], "theta_deg": np.rad2deg(z[:, THETA]), "x_dot": z[:, X_DOT], "v_ref": v_ref,
        "phi_dot": z[:, PHI_DOT], "omega": z[:, OMEGA], "u_drive": res.u[:n, 0], "u_rw": res.u[:n, 1],
        "v_r": res.v_r[:n], "mu": res.mu[:n], "mu_peak_true": mu_peak, "k_true": slope,
        **{k: np.asarray(v[:n], float) for k, v in hist.items()},
    }
    return rec, series


@dataclass
class StudyResult:
    records: list[dict[str, Any]] = field(default_factory=list)
    series: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    checks: dict[str, Any] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    certificates: dict[str, Any] = field(default_factory=dict)


def integrator_check(p: PlantParams, quick: bool) -> dict[str, Any]:
    """RK4 at the study's step against a 4x finer step, driving across the dry-to-ice transition at 0.5 m/s."""
    z0 = np.zeros(N_STATES)
    z0[X], z0[X_DOT], z0[PHI_DOT] = 0.6, 0.5, 0.5 / p.r
    ctrl = design(DRIVE_DESIGN, p, tuned_weights(CONFIGURATION, DRIVE_DESIGN)).feedback()
    surface = get_surface("course_ice_patch")
    dur = 2.0
    coarse = simulate(p, surface, ctrl, z0, _sim_config(dur))
    fine = simulate(p, surface, ctrl, z0, SimConfig(duration_s=dur, control_rate_hz=CONTROL_RATE_HZ,
                                                    substeps=4 * SUBSTEPS))
    err = np.abs(coarse.z - fine.z).max(axis=0)
    return {"surface": surface.name, "transition_m": COURSES[surface.name].transition_m,
            "x_start_m": float(coarse.z[0, X]), "x_end_m": float(coarse.z[-1, X]),
            "step_s": 1.0 / CONTROL_RATE_HZ / SUBSTEPS, "fine_step_s": 1.0 / CONTROL_RATE_HZ / SUBSTEPS / 4,
            "max_abs_error": {"x_m": float(err[X]), "theta_rad": float(err[THETA]), "x_dot_mps": float(err[X_DOT]),
                              "phi_dot_rad_s": float(err[PHI_DOT]), "all_states": float(err.max())},
            "mu_range": [float(coarse.mu.min()), float(coarse.mu.max())]}


INTERVAL_NODES: tuple[float, ...] = (0.0, 0.005, 0.01, 0.02, 0.05, 0.1, 0.195, 0.5, 1.0, 2.0, 5.0, 12.0, 25.0, 50.0)
"""Partition of the slope range (s/m) for the interval certificates (log-spaced above 0.005)."""
INTERVAL_NODES_QUICK: tuple[float, ...] = (0.0, 0.05, 0.195, 1.0, 12.0, 50.0)
RATE_RANGE: tuple[float, float] = (0.195, 0.5)
"""Slopes (s/m) covered by the rate-bounded certificate: ice to 2.5x ice (see the report for why not more)."""
RATE_NODES, RATE_NODES_QUICK = 21, 21
RATE_SOLVES, RATE_SOLVES_QUICK = 10, 3
SCHEDULE_CONTROLLER = "traction_aware"


def course_rates(scenarios: Sequence[Scenario]) -> list[dict[str, Any]]:
    """``dk/dt = dk/dx x_dot`` a robot meets on each course scenario at its commanded top speed."""
    out = []
    for sc in scenarios:
        course = COURSES.get(sc.surface)
        if course is None or not course.starts:
            continue
        g, x_at = max_slope_gradient(course)
        out.append({"scenario": sc.name, "course": course.name, "transition_m": course.transition_m,
                    "max_dk_dx_per_m": g, "at_x_m": x_at, "v_max_mps": sc.profile.v_max,
                    "max_dk_dt_per_s": g * sc.profile.v_max})
    return out


def schedule_checks(p: PlantParams, quick: bool) -> tuple[dict[str, Any], float, dict[str, Any]]:
    """Frozen, interval and rate-bounded certificates of the schedule; returns checks, LMI wall time, bundle.

    The bundle is ``{"records": [...], "matrices": {...}}`` for ``certificates.json``
    / ``certificates.npz`` (re-checked by ``python -m twr.robust.verify``).
    """
    sch = default_schedule(p, CONFIGURATION)
    ks = [0.0, 0.195, 12.0] if quick else [0.0, 0.005, 0.02, 0.05, 0.1, 0.195, 0.5, 1.0, 3.0, 12.0, 50.0]
    certs, wall = [], 0.0
    for k in ks:
        c = certify_schedule(p, sch, k)
        rec = c.record()
        wall += rec.pop("solve_time_s") or 0.0
        certs.append(rec)
    fam = schedule_family(p, sch)
    records: list[dict[str, Any]] = []
    matrices: dict[str, dict[str, np.ndarray]] = {f"schedule_family.{SCHEDULE_CONTROLLER}": fam.arrays()}
    intervals = []
    nodes = INTERVAL_NODES_QUICK if quick else INTERVAL_NODES
    for k1, k2 in zip(nodes[:-1], nodes[1:], strict=True):
        c = certify_interval(fam, k1, k2)
        wall += c.solve.solve_time_s if c.solve else 0.0
        rec = {"id": f"{SCHEDULE_CONTROLLER}.schedule_interval[{k1:g},{k2:g}]", "controller": SCHEDULE_CONTROLLER,
               **c.record()}
        rec.pop("solve_time_s")
        if c.ok:
            matrices[rec["id"]] = dict(c.matrices)
        records.append(rec)
        intervals.append(rec)
    rate_nodes = np.geomspace(*RATE_RANGE, RATE_NODES_QUICK if quick else RATE_NODES)
    rc, tried = max_rate(fam, rate_nodes, max_solves=RATE_SOLVES_QUICK if quick else RATE_SOLVES)
    wall += rc.solve.solve_time_s if rc.solve else 0.0
    rate = {"id": f"{SCHEDULE_CONTROLLER}.schedule_rate", "controller": SCHEDULE_CONTROLLER, **rc.record(),
            "n_intervals": len(rate_nodes) - 1, "tried": [[nu, ok] for nu, ok in tried]}
    rate.pop("solve_time_s")
    if rc.ok:
        matrices[rate["id"]] = {k: np.asarray(v) for k, v in rc.matrices.items()}
    records.append(rate)
    frozen_hurwitz = {f"lambda={lam:g}": float(np.max(np.linalg.eigvals(fam.F(0.0, lam)).real)) for lam in (0.0, 1.0)}
    k_grid = np.geomspace(1e-3, 50.0, 15 if quick else 60)
    lam_grid = np.linspace(0.0, 1.0, 5 if quick else 21)
    eig = frozen_eigenvalues(p, sch, k_grid, lam_grid)
    a, b = PeakMap().coefficients
    rates = course_rates(SCENARIOS)
    nu_star = rc.value if rc.ok else None
    checks = {"schedule": sch.record(), "certificates": certs, "intervals": intervals,
              "rate": {k: v for k, v in rate.items() if k != "checks"} | {"checks": rate["checks"]},
              "course_rates": rates,
              "course_covered": bool(nu_star is not None and all(r["max_dk_dt_per_s"] <= nu_star for r in rates)),
              "k0_max_real_eig": frozen_hurwitz,
              "frozen": {"k": k_grid.tolist(), "lambda": lam_grid.tolist(), "max_real_eig": eig.tolist(),
                         "all_stable": bool(np.all(eig < 0)), "worst": float(eig.max())},
              "peak_map": {"a": a, "b": b, "form": "mu_peak = a k^b"}}
    bundle = {"metadata": {"plant": p.as_dict(), "configuration": CONFIGURATION, "quick": quick,
                           "schedule": sch.record()},
              "records": records, "matrices": matrices}
    return checks, wall, bundle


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


def run_study(scenarios: Sequence[Scenario] = SCENARIOS, controllers: Sequence[str] = CONTROLLERS,
              quick: bool = False, runner: Callable[..., Any] = simulate) -> StudyResult:
    """Every controller on every scenario (checked first); the estimator runs in every loop."""
    check_scenarios(scenarios, controllers)
    p = resolve(CONFIGURATION)
    out = StudyResult()
    start = time.perf_counter()
    gains = {c: _fixed_gain(c, p) for c in controllers if not c.startswith(("traction_aware", "nmpc"))}
    out.timings["designs_s"] = time.perf_counter() - start
    push_ok = pushes_supported()
    skipped = []
    for i, sc in enumerate(scenarios):
        if sc.pushes and not push_ok:
            skipped.append({"scenario": sc.name, "reason": "twr.simulate.simulate has no pushes= option yet"})
            log.warning("skipping %s: simulate has no pushes= option in this tree", sc.name)
            continue
        seed = BASE_SEED + i
        cfg = _sim_config(sc.duration_s)
        z0 = np.zeros(N_STATES)
        z0[THETA] = math.radians(sc.tilt0_deg)
        z0[X], z0[PHI] = sc.x0_m, sc.x0_m / p.r  # rolled there: the slip integral phi - x / r is zero
        for name in controllers:
            if not runs_on(name, sc):
                continue
            ctrl = make_controller(name, p, sc, seed, gains)
            kwargs: dict[str, Any] = {"meta": {"scenario": sc.name, "seed": seed}}
            if sc.sensor_in_loop:
                kwargs.update(sensor=ESTIMATOR_SENSOR, seed=seed)
            if sc.pushes:
                from twr.disturbance import Push  # type: ignore[import-not-found]

                kwargs["pushes"] = tuple(Push(t_s=t, impulse_Ns=j) for t, j in sc.pushes)
            t0 = time.perf_counter()
            res = runner(p, get_surface(sc.surface), ctrl, z0, cfg, **kwargs)
            out.timings[f"{name}@{sc.name}"] = time.perf_counter() - t0
            hist = {k: np.array([h[k] for h in ctrl.history]) for k in ctrl.history[0]}
            rec, series = run_metrics(p, sc, res, hist)
            rec["seed"] = seed
            out.records.append(rec)
            out.series[f"{name}@{sc.name}"] = series
            log.info("%-15s %-17s fell=%-5s dist=%5.2f m  v_rms=%.3f  tilt=%5.1f deg  omega=%5.1f  peak err=%s",
                     name, sc.name, rec["fell"], rec["distance_m"], rec["velocity_rms_error_mps"],
                     rec["max_tilt_deg"], rec["rw_speed_max_rad_s"], rec["mu_peak_estimate_error_pct"])
    t0 = time.perf_counter()
    out.checks["sensor_ablation"] = sensor_ablation(
        p, [(s, BASE_SEED + i) for i, s in enumerate(scenarios) if s.sensor_in_loop],
        [c for c in ABLATION_CONTROLLERS if c in controllers])
    out.timings["sensor_ablation_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    out.checks["integrator"] = integrator_check(p, quick)
    sched, lmi_wall, out.certificates = schedule_checks(p, quick)
    out.checks["schedule"] = sched
    out.timings["checks_s"] = time.perf_counter() - t0
    out.timings["lmi_solve_s"] = lmi_wall
    out.checks["scenarios"] = [s.record() for s in scenarios]
    out.checks["skipped"] = skipped
    out.checks["settings"] = {
        "configuration": CONFIGURATION, "control_rate_hz": CONTROL_RATE_HZ, "rk4_substeps": SUBSTEPS,
        "quick": quick, "base_seed": BASE_SEED, "peak_tolerance": PEAK_TOL, "controllers": list(controllers),
        "fixed_designs": {"drive": DRIVE_DESIGN, "rw": RW_DESIGN},
        "dither": {"amplitude_A": DITHER_A, "frequency_hz": DITHER_HZ, "controllers": ["traction_aware"]},
        "estimator_sensor": ESTIMATOR_SENSOR.record(), "pushes_supported": push_ok,
        "estimator": "EKF (mu random walk) + errors-in-variables slip slope + slip-slope peak map",
        "offset_variants": {
            "controllers": [c for c in controllers if c.endswith(OFFSET)],
            "runs_on": [s.name for s in scenarios if s.sensor_in_loop],
            "feedback": "the EKF's current-time tilt and tilt rate less the estimated tilt offset; the encoders "
                        "and odometry as measured",
            "ekf": {"tilt_noise_deg": EKFTuning().tilt_noise_deg,
                    "offset_per_sqrt_s_deg": EKFTuning().offset_per_sqrt_s_deg,
                    "offset0_std_deg": EKFTuning().offset0_std_deg,
                    "delays_modelled": list(MeasurementModel(ESTIMATOR_SENSOR, 0.02, 1, 0).channel_delays)}},
        "nmpc": _nmpc_settings(p, controllers),
    }
    return out


def write_certificates(bundle: Path, certificates: dict[str, Any]) -> None:
    """``certificates.json`` / ``.npz`` of the schedule, re-checked from the files before the bundle is published."""
    from study.io import write_json, write_series
    from twr.robust.verify import verify_bundle

    write_json(bundle / "certificates.json", {"metadata": certificates["metadata"],
                                              "records": certificates["records"]})
    write_series(bundle / "certificates.npz", certificates["matrices"],
                 {"note": "certificate matrices by id; schedule_family.<controller>: F(k, lambda) coefficients"})
    failed = [r for r in verify_bundle(bundle) if not r.ok]
    if failed:
        raise RuntimeError("saved certificates do not re-verify: " + "; ".join(f"{r.id}: {r.detail}" for r in failed))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="traction_study", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="coarser certificate grid (CI)")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output directory (default: reports/out)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    from study.io import OutputError, check_output_dir, publishing, render_pdf, write_json, write_series
    from study.provenance import provenance

    try:
        check_scenarios(SCENARIOS)
        out_dir = check_output_dir(args.out)
    except (ScenarioError, ProfileError) as exc:
        print(f"traction_study: bad input: {exc}", file=sys.stderr)
        return 2
    except OutputError as exc:
        print(f"traction_study: {exc}", file=sys.stderr)
        return 2
    start = time.perf_counter()
    try:
        with publishing(out_dir, NAME) as bundle:
            res = run_study(quick=args.quick)
            write_json(bundle / "metrics.json", res.records)
            write_json(bundle / "checks.json", res.checks)
            write_certificates(bundle, res.certificates)
            write_series(bundle / "series.npz", res.series, meta={"runs": sorted(res.series)})
            write_json(bundle / "session.json", {
                "provenance": provenance(), "timings_s": res.timings, "wall_s": time.perf_counter() - start,
                "cpu_count": os.cpu_count(), "load_average": list(os.getloadavg())})
            render_pdf(NAME, bundle)
    except OutputError as exc:
        print(f"traction_study: {exc}", file=sys.stderr)
        return 1
    log.info("wrote %s in %.1f s", out_dir / f"{NAME}.pdf", time.perf_counter() - start)
    return 0


if __name__ == "__main__":
    sys.exit(main())
