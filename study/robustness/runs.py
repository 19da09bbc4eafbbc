"""One robustness run as a pure function of (controller, surface, parameter draw, seed).

:func:`run_batch` is the campaign's batch function: it builds each run's
plant, surface, initial state and sensor errors from its :class:`RunSpec`,
simulates it with :func:`twr.simulate.simulate` (whose compiled loop takes the plant's numbers as inputs, so
every perturbed plant of a structure shares one compiled function), and returns one flat record.
Controllers are designed once per worker process (:func:`controller`), from
Table 1's nominal plant (the *geared* reading): the designer does not know
the perturbation, so every controller meets the perturbed plant as it would
meet a real robot.  Wall-clock figures (NMPC solve times) are returned apart
(keys starting with ``timing_``), so the run records are identical on every
machine, cluster and worker count.

**The estimator entries** (``NAME[est]``, :data:`ESTIMATED_CONTROLLERS`): the
controller ``NAME`` behind the delay/offset estimator of
:mod:`twr.estimation.delay_offset` (:func:`~twr.estimation.delay_offset.compensate`),
run at the robot's 50 Hz.  The estimator is designed like the controller,
before any draw, from what the designer knows:

- the model: Table 1's nominal plant on the nominal surface the run's ground is
  named after (the nominal ice law on ice, as the NMPC's model), discretised
  as the simulated plant (:data:`SUBSTEPS` RK4 steps per period);
- the IMU delay: Section 5's datasheet value, :data:`NOMINAL_IMU_DELAY_MS`
  (one 50 Hz period on tilt and tilt rate, as :data:`twr.rig.sensors.SECTION5_SENSOR`),
  *not* the draw's delay.  The draw's delay is spread from 0 to 20 ms and
  rounded to control periods (0 or 1 at 50 Hz), so in about half of the draws
  the estimator's delay assumption is wrong (it assumes one period where
  there is none); that mismatch is part of what a robustness campaign should
  reveal, and the analysis reports the outcome split by the draw's delay
  (:func:`study.robustness.analysis.estimator_records`).  A designer who had
  measured each robot's delay would do better than this; the campaign does
  not assume that measurement;
- the noise tuning: :meth:`~twr.estimation.delay_offset.DelayOffsetTuning.for_sensor`
  of that nominal sensor (Section 5's white noise, :data:`SECTION5_NOISE`,
  which every draw shares; the tilt bias is not noise but what the offset
  state learns, together with the COM offset).

The wrapper is cached with the other designs (:func:`controller`) and reset
by :func:`twr.simulate.simulate` at the start of every run (the estimate and
the inner controller's warm start), so a run stays a pure function of its spec.
Its inner controller is its own instance, not the cached bare one.

**The robot's sensor set** (every controller by default).  A robot measures its tilt
and tilt rate, its wheel angle and speed and its RW speed, not its ground position
``x`` or ground speed ``x_dot`` (:func:`sensor_for` still draws the sensor errors
of the channels it has).  Every controller therefore feeds back ``x`` and
``x_dot`` from the steady-state Kalman filter of
:mod:`twr.estimation.ground_speed` (:func:`~twr.estimation.ground_speed.robot_feedback`),
designed like the controller before any draw: Table 1's nominal plant on the
nominal surface the run's ground is named after, at the controller's rate, for the
nominal sensor's noise.  With a linear design the filter and the gain are one
:class:`~twr.controller.LinearController` (the compiled loop; its matrices have zero
columns on ``x`` and ``x_dot``); any other controller is wrapped (the filter predicts
with the clipped current).  For an ``[est]`` entry the ground-speed filter comes
first, then the delay/offset estimator.

**The ideal comparison** (:data:`IDEAL_CONTROLLERS`, ``NAME[ideal]``): the same
controller fed the measured ``x`` and ``x_dot`` (the true ones plus the sensor
model's noise on them, none by default), as the campaign ran before.  They run on
the first ``nmpc_runs`` draws (paired with the default entries there) at the
default entry's rate.  The robot NMPC (below) has no ground-speed filter in front and
no ``[ideal]`` twin: its own estimator reads the robot's channels only.

**The robot NMPC** (``nmpc_rti[offset-free]``, :data:`ROBOT_NMPC_CONTROLLERS`):
:func:`mpc.robot.make_robot_nmpc`, the RTI at 50 Hz on the nominal plant and the
nominal surface of the run's ground, with the tuned RW LQR's cost, solving from its
own offset-free estimator (:mod:`mpc.estimator`), which reads only the robot's
channels (tilt, tilt rate, wheel angle and speed, RW speed: not the measured ``x``
and ``x_dot``) and identifies the IMU delay among 0 and 1 period.  The variants
``[delay=1]`` and ``[delay=0]`` assume one delay instead (the datasheet's, or none),
so that the campaign shows what an assumption costs where the draw's delay differs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Any

import numpy as np

from study.robustness.spreads import Draw
from twr.controller import Controller, LinearStateFeedback
from twr.controller_spec import ControllerSpec
from twr.disturbance import Push
from twr.friction import Frictionless, PaperFriction
from twr.interpretation import MAIN, resolve
from twr.metrics import settling_time
from twr.params import PlantParams
from twr.rig.sensors import SECTION5_SENSOR, SensorModel
from twr.simulate import SimConfig, SimResult, simulate
from twr.state import N_STATES, THETA, THETA_DOT
from twr.surfaces import Surface
from twr.tolerances import PLANT_FACTORS, perturbed_ice, perturbed_plant
from twr.validity import ValidityLimits, limits_for

__all__ = [
    "MAIN",
    "LQR_CONTROLLERS",
    "CONTROLLERS",
    "ESTIMATED",
    "ESTIMATED_CONTROLLERS",
    "ROBOT_NMPC_CONTROLLERS",
    "OFFSET_FREE",
    "FIFTY_HZ_CONTROLLERS",
    "IDEAL",
    "IDEAL_CONTROLLERS",
    "is_linear",
    "NOMINAL_IMU_DELAY_MS",
    "SUBSTEPS",
    "base_controller",
    "nominal_sensor",
    "imu_delay_steps",
    "SURFACES",
    "RunSpec",
    "run_batch",
    "simulate_run",
    "surface_for",
    "sensor_for",
    "plant_for",
    "controller",
    "SECTION5_NOISE",
    "RECOVERED_WITHIN_DEG",
]

LQR_CONTROLLERS: tuple[str, ...] = ("baseline", "low_friction", "reaction_wheel", "robust", "robust_spread")
"""Linear state feedback designs (the compiled closed loop of twr.simulate).  ``robust_spread`` is the stored
design certified over a share of the spread (:mod:`twr.robust.design_file`: a worker loads its gain, never
synthesises)."""
NO_GROUND_FEEDBACK: tuple[str, ...] = ("robust_spread",)
"""Designs with zero gain on ``x`` and ``x_dot``: their ``[ideal]`` twin would be the same loop, so it is not run."""
ESTIMATED = "[est]"
"""Suffix of a controller behind the delay/offset estimator (as study.mpc_study.session)."""
ESTIMATED_CONTROLLERS: tuple[str, ...] = ("nmpc_rti[est]", "reaction_wheel[est]")
"""The estimator entries (module docstring); 50 Hz, the Python loop (the wrapper is not a linear controller)."""
OFFSET_FREE = "offset-free"
"""The option of the robot NMPC's names (:mod:`mpc.robot`)."""
ROBOT_NMPC_CONTROLLERS: tuple[str, ...] = (
    "nmpc_rti[offset-free]", "nmpc_rti[offset-free][delay=1]", "nmpc_rti[offset-free][delay=0]")
"""The robot NMPC (module docstring): the IMU delay identified among 0 and 1 period, or assumed (``delay=D``)."""
FIFTY_HZ_CONTROLLERS: tuple[str, ...] = ("nmpc_rti",) + ESTIMATED_CONTROLLERS + ROBOT_NMPC_CONTROLLERS
"""Run at the robot's 50 Hz in the Python loop, on the campaign's first ``nmpc_runs`` draws."""
IDEAL = "ideal"
"""Option of a controller fed the measured ``x`` and ``x_dot`` instead of the robot's estimate (``NAME[ideal]``)."""
IDEAL_CONTROLLERS: tuple[str, ...] = tuple(
    str(replace(spec, options=(*spec.options, IDEAL)))
    for spec in map(ControllerSpec.parse, tuple(c for c in LQR_CONTROLLERS if c not in NO_GROUND_FEEDBACK)
                    + ("nmpc_rti",) + ESTIMATED_CONTROLLERS))
"""Every controller with the ideal feedback (module docstring), run on the first ``nmpc_runs`` draws."""
CONTROLLERS: tuple[str, ...] = LQR_CONTROLLERS + FIFTY_HZ_CONTROLLERS + IDEAL_CONTROLLERS
NOMINAL_IMU_DELAY_MS = 20.0
"""The IMU delay the estimator is designed for: Section 5's one 50 Hz period (twr.rig.sensors.SECTION5_SENSOR)."""
SUBSTEPS = 4
"""RK4 steps per control period of every run (RunSpec's default) and of the estimator's model."""
SURFACES: tuple[str, ...] = ("no_slip", "ice", "frictionless")
RECOVERED_WITHIN_DEG = 1.0
"""A run *recovered* if it did not fall and ends within this tilt (deg) of its balance tilt (the shared rule)."""

PUSH_DURATION_S = 0.02
"""Length of a push pulse (twr.disturbance.Push's default: a sharp shove)."""

SECTION5_NOISE = {k: getattr(SECTION5_SENSOR, k) for k in (
    "tilt_noise_deg", "rate_noise_deg_s", "rw_noise_rad_s", "wheel_noise_rad_s", "tilt_drift_deg_per_sqrt_s")}
"""White noise per 50 Hz sample and tilt drift of the Section 5 sensor model (twr.rig.sensors.SECTION5_SENSOR).

At another sample rate the white-noise standard deviations are scaled by
``sqrt(rate / 50 Hz)``: the same noise density, sampled faster."""


@dataclass(frozen=True)
class RunSpec:
    """One run of the campaign (plain, picklable data)."""

    run_id: int
    controller: str
    surface: str
    draw: Draw
    duration_s: float
    control_rate_hz: float
    max_delay_ms: float = 20.0
    sensor: bool = True
    substeps: int = SUBSTEPS
    fall_angle_deg: float = 45.0
    replay: bool = False
    """A certificate replay (:mod:`study.robustness.certified`): the draw's plant, ground, start, COM offset and
    tilt bias, without what the certificate does not cover (sensor noise and drift, IMU delay, the push)."""

    @property
    def group(self) -> tuple[str, str, float]:
        """Runs that share compiled loops and a controller design."""
        return (self.controller, self.surface, self.control_rate_hz)

    def config(self) -> SimConfig:
        return SimConfig(duration_s=self.duration_s, control_rate_hz=self.control_rate_hz, substeps=self.substeps,
                         fall_angle_deg=self.fall_angle_deg)

    @property
    def n_steps(self) -> int:
        return int(round(self.duration_s * self.control_rate_hz))


@lru_cache(maxsize=1)
def _nominal() -> PlantParams:
    return resolve(MAIN)


def plant_for(values: dict[str, float]) -> tuple[PlantParams, PaperFriction]:
    """The perturbed plant and ice law of a draw (quantities that are not drawn stay nominal), as
    :func:`twr.tolerances.perturbed_plant` and :func:`~twr.tolerances.perturbed_ice` make them (the robust
    design's polytope is built from the same functions)."""
    factors = {k: values.get(k, 1.0) for k in PLANT_FACTORS}
    plant = perturbed_plant(_nominal(), factors, values.get("com_offset_deg", 0.0))
    return plant, perturbed_ice(values.get("ice_peak_scale", 1.0), values.get("ice_shape_scale", 1.0))


def base_controller(name: str) -> str:
    """The design behind a campaign controller name: without its feedback and estimator options
    (``nmpc_rti[ideal][est]`` -> ``nmpc_rti``; ``nmpc_rti[offset-free][delay=1]`` is its own design).

    Raises
    ------
    KeyError
        An unknown name (the message lists the known ones).
    """
    if name not in CONTROLLERS:
        raise KeyError(f"unknown campaign controller {name!r}; known: {', '.join(CONTROLLERS)}")
    spec = ControllerSpec.parse(name)
    return str(replace(spec, options=tuple(o for o in spec.options if o != IDEAL), estimator=None))


def is_linear(name: str) -> bool:
    """Whether a campaign controller is a linear design without the delay/offset estimator (run at 1 kHz)."""
    spec = ControllerSpec.parse(name)
    return spec.estimator is None and spec.base in LQR_CONTROLLERS


def _ideal(name: str) -> bool:
    return IDEAL in ControllerSpec.parse(name).options


@lru_cache(maxsize=32)
def controller(name: str, surface: str, control_rate_hz: float) -> Controller:
    """The controller, designed once per process from the nominal plant (and, for ``[est]``, the nominal sensor).

    Raises
    ------
    KeyError
        An unknown controller or surface name.
    """
    base = base_controller(name)
    model = surface_for(surface, plant_for({})[1])  # the nominal ground (nominal ice law)
    cfg = SimConfig(control_rate_hz=control_rate_hz, substeps=SUBSTEPS)
    inner = _design(base, surface, control_rate_hz)  # its own instance: a cached one is not shared
    if ControllerSpec.parse(name).estimator is not None:
        from twr.estimation.delay_offset import compensate

        inner = compensate(inner, _nominal(), model, nominal_sensor(control_rate_hz), cfg, name=name)
    if _ideal(name):
        if type(inner) is LinearStateFeedback:
            return LinearStateFeedback(name, inner.gain)
        inner.name = name
        return inner
    if OFFSET_FREE in ControllerSpec.parse(name).options:
        return inner  # the robot NMPC's own estimator reads the robot's channels only (mpc.estimator)
    from twr.estimation.ground_speed import ground_speed_filter, robot_feedback

    est = ground_speed_filter(_nominal(), model, nominal_sensor(control_rate_hz), cfg)
    return robot_feedback(inner, est, name)


def _design(name: str, surface: str, control_rate_hz: float) -> Controller:
    p = _nominal()
    spec = ControllerSpec.parse(name)
    if spec.base == "nmpc_rti" and OFFSET_FREE in spec.options:
        from mpc import EstimatorConfig, make_robot_nmpc

        delay = spec.option("delay")
        estimator = EstimatorConfig() if delay is None else EstimatorConfig(imu_delay=int(delay))
        return make_robot_nmpc(name, p, surface, control_rate_hz, estimator)  # the nominal surface, not the draw
    if name in ("baseline", "low_friction", "reaction_wheel"):
        from twr.lqr import design, tuned_weights

        return design(name, p, tuned_weights(MAIN, name)).feedback()
    if name in ("robust", "robust_spread"):
        from study.common.controllers import EXTRA_CONTROLLERS

        return EXTRA_CONTROLLERS[name](MAIN, p)
    if name == "nmpc_rti":
        from mpc import MPCConfig, make_nmpc

        cfg = MPCConfig(dt=1.0 / control_rate_hz, model_surface=surface)  # the NMPC knows the surface, not the draw
        return make_nmpc("nmpc_rti", cfg, p, "rti")
    raise KeyError(f"unknown campaign controller {name!r}; known: {', '.join(CONTROLLERS)}")


def surface_for(name: str, law: PaperFriction) -> Surface:
    """The run's ground: no-slip, the draw's ice law (Eq. 2) or frictionless."""
    if name == "no_slip":
        return Surface("no_slip", "no_slip")
    if name == "ice":
        return Surface("ice", "slip", law)
    if name == "frictionless":
        return Surface("frictionless", "slip", Frictionless())
    raise KeyError(f"unknown campaign surface {name!r}; known: {', '.join(SURFACES)}")


def imu_delay_steps(values: dict[str, float], control_rate_hz: float) -> int:
    """The draw's IMU delay in whole control periods (0 or 1 at 50 Hz for delays up to 20 ms)."""
    return int(round(values.get("imu_delay_ms", 0.0) * 1e-3 * control_rate_hz))


def _sensor(values: dict[str, float], control_rate_hz: float, errors: bool) -> SensorModel:
    delay = imu_delay_steps(values, control_rate_hz)
    if not errors:
        return SensorModel(delay_steps=(delay, delay, 0, 0))
    scale = math.sqrt(control_rate_hz / 50.0)
    return SensorModel(
        tilt_bias_deg=values.get("tilt_bias_deg", 0.0),
        tilt_drift_deg_per_sqrt_s=SECTION5_NOISE["tilt_drift_deg_per_sqrt_s"],
        tilt_noise_deg=SECTION5_NOISE["tilt_noise_deg"] * scale,
        rate_noise_deg_s=SECTION5_NOISE["rate_noise_deg_s"] * scale,
        rw_noise_rad_s=SECTION5_NOISE["rw_noise_rad_s"] * scale,
        wheel_noise_rad_s=SECTION5_NOISE["wheel_noise_rad_s"] * scale,
        delay_steps=(delay, delay, 0, 0),
    )


def sensor_for(spec: RunSpec) -> SensorModel:
    """The run's sensor: Sec. 5's errors (if ``spec.sensor``) and the draw's IMU delay (tilt and tilt rate); a
    replay's: the draw's tilt bias alone."""
    if spec.replay:
        return SensorModel(tilt_bias_deg=spec.draw.values.get("tilt_bias_deg", 0.0))
    return _sensor(spec.draw.values, spec.control_rate_hz, spec.sensor)


def nominal_sensor(control_rate_hz: float) -> SensorModel:
    """The sensor the estimator entries are designed for: Sec. 5's noise and its delay :data:`NOMINAL_IMU_DELAY_MS`.

    No tilt bias (the estimator's offset state learns it; it is not part of the tuning).
    """
    return _sensor({"imu_delay_ms": NOMINAL_IMU_DELAY_MS}, control_rate_hz, True)


def limits_for_draw(values: dict[str, float]) -> ValidityLimits:
    """The contact and motor limits a draw's run is checked against: the reference reading's
    (:func:`twr.validity.limits_for`), its motors' no-load speed scaled by the drawn torque constant (the back-EMF
    constant is the same motor constant, so the no-load speed falls as ``K_t`` grows)."""
    nominal = limits_for(MAIN)
    return replace(nominal, no_load_wheel_speed_rad_s=nominal.no_load_wheel_speed_rad_s / values.get("K_t", 1.0))


def simulate_run(spec: RunSpec) -> tuple[SimResult, PlantParams]:
    """The run of ``spec``: its perturbed plant, ground, sensor and push through :func:`twr.simulate.simulate`."""
    v = spec.draw.values
    plant, law = plant_for(v)
    z0 = np.zeros(N_STATES)
    z0[THETA] = math.radians(v.get("tilt0_deg", 10.0))
    z0[THETA_DOT] = math.radians(v.get("tilt_rate0_deg_s", 0.0))
    res = simulate(
        plant,
        surface_for(spec.surface, law),
        controller(spec.controller, spec.surface, spec.control_rate_hz),
        z0,
        spec.config(),
        sensor=sensor_for(spec),
        seed=spec.draw.seed,
        pushes=() if spec.replay else push_for(v, spec.duration_s),
        limits=limits_for_draw(v),
    )
    return res, plant


def push_for(values: dict[str, float], duration_s: float) -> tuple[Push, ...]:
    """The draw's push (an impulse on the body's centre of mass, :class:`twr.disturbance.Push`), if it has one."""
    if "push_impulse_Ns" not in values or values["push_time_s"] >= duration_s:
        return ()
    return (Push(t_s=values["push_time_s"], impulse_Ns=values["push_impulse_Ns"], duration_s=PUSH_DURATION_S),)


def _record(spec: RunSpec, tr: SimResult, plant: PlantParams) -> dict[str, Any]:
    dt = 1.0 / spec.control_rate_hz
    theta = np.degrees(tr.z[:, THETA])
    balance = -math.degrees(plant.com_offset)  # the tilt at which the perturbed body balances
    dev = theta - balance
    dev0 = float(dev[0])
    u = (
        np.clip(tr.u, [-plant.i_max_drive, -plant.i_max_rw], [plant.i_max_drive, plant.i_max_rw])
        if len(tr.u)
        else np.zeros((1, 2))
    )
    t = np.arange(len(theta)) * dt
    rec: dict[str, Any] = {
        "run_id": spec.run_id,
        "draw": spec.draw.index,
        "controller": spec.controller,
        "surface": spec.surface,
        "seed": spec.draw.seed,
        "duration_s": spec.duration_s,
        "control_rate_hz": spec.control_rate_hz,
        "imu_delay_steps": imu_delay_steps(spec.draw.values, spec.control_rate_hz),
        "fell": bool(tr.fell),
        "t_fall_s": float(t[-1]) if tr.fell else math.nan,
        "max_tilt_deg": float(np.max(np.abs(theta))),
        "balance_tilt_deg": balance,
        "peak_drive_current_A": float(np.max(np.abs(u[:, 0]))),
        "peak_rw_current_A": float(np.max(np.abs(u[:, 1]))),
        "overshoot_deg": math.nan,
        "settling_time_s": math.nan,
        "settling_time_5pct_s": math.nan,
        "final_tilt_deg": math.nan,
        "recovered": False,
        # the physics the run assumes (limits_for_draw): a run outside it is a failure in every rate (analysis.py)
        "physically_valid": bool(tr.validity.physically_valid),
        "min_normal_force_N": float(tr.validity.min_normal_force_N),
        "max_friction_utilisation": float(tr.validity.max_friction_utilisation),
        "max_relative_wheel_speed_rad_s": float(tr.validity.max_relative_wheel_speed_rad_s),
        "validity_violations": ",".join(v.name for v in tr.validity.validity_violations),
    }
    if not tr.fell:
        over = max(0.0, float(np.max(-np.sign(dev0) * dev))) if dev0 != 0 else float(np.max(np.abs(dev)))
        ts2 = settling_time(t, dev, 0.02 * abs(dev0)) if dev0 != 0 else None
        ts5 = settling_time(t, dev, 0.05 * abs(dev0)) if dev0 != 0 else None
        rec.update(
            overshoot_deg=over,
            settling_time_s=math.nan if ts2 is None else ts2,
            settling_time_5pct_s=math.nan if ts5 is None else ts5,
            final_tilt_deg=float(theta[-1]),
            recovered=bool(abs(float(dev[-1])) < RECOVERED_WITHIN_DEG),
        )
    for k, val in spec.draw.values.items():
        rec[f"p_{k}"] = val
    if spec.replay:  # the certificate's check (study.robustness.certified) also asks whether the run stayed valid
        rec["physically_valid"] = bool(tr.validity.physically_valid)
        rec["validity_violations"] = ", ".join(v.name for v in tr.validity.validity_violations)
    return rec


def _nmpc_record(info: dict[str, np.ndarray] | None, rate_hz: float) -> tuple[dict[str, Any], dict[str, Any]]:
    """Solver counts (deterministic) and solve times (wall clock, apart) from the controller's per-step ``info()``."""
    if not info or "iterations" not in info:
        return {}, {}
    it = np.asarray(info["iterations"], float)
    fallback = np.asarray(info["fallback"]).astype(str)
    fixed = {
        "nmpc_steps": int(it.size),
        "nmpc_solver_failures": int(np.sum(~np.asarray(info["success"], bool))),
        "nmpc_fallback_steps": int(np.sum(fallback != "none")),
        "nmpc_fallback_lqr_steps": int(np.sum(fallback == "lqr")),
        "nmpc_iterations_median": float(np.median(it)),
        "nmpc_iterations_max": float(np.max(it)),
    }
    ms = np.asarray(info["solve_ms"], float)
    timing = {
        "timing_solve_ms_median": float(np.median(ms)),
        "timing_solve_ms_p95": float(np.percentile(ms, 95)),
        "timing_solve_ms_max": float(np.max(ms)),
        "timing_deadline_misses": int(np.sum(ms > 1e3 / rate_hz)),
    }
    return fixed, timing


def _estimator_record(spec: RunSpec, info: dict[str, np.ndarray] | None) -> dict[str, Any]:
    """The estimator's last tilt-offset estimate and the offset it should find (deg; ``[est]`` runs and the
    robot NMPC's), and the robot NMPC's identified IMU delay (periods) where it identifies one.

    The offset the estimator sees through the nominal model is the tilt bias minus the COM offset
    (:mod:`twr.estimation.delay_offset`, :mod:`mpc.estimator`); the tilt's drift adds to it during the run.
    """
    if not info or "offset_hat" not in info or not len(info["offset_hat"]):
        return {}
    v = spec.draw.values
    rec = {
        "est_offset_hat_final_deg": math.degrees(float(info["offset_hat"][-1])),
        "est_offset_drawn_deg": v.get("tilt_bias_deg", 0.0) - v.get("com_offset_deg", 0.0),
    }
    if "imu_delay_hat" in info:  # the robot NMPC's delay identification (periods, probability-weighted)
        rec["est_imu_delay_hat_final"] = float(info["imu_delay_hat"][-1])
    return rec


def run_batch(specs: list[RunSpec]) -> list[dict[str, Any]]:
    """The records of a batch of runs (any mix; runs of one structure share the compiled loop, and designs)."""
    out = []
    for spec in specs:
        res, plant = simulate_run(spec)
        rec = _record(spec, res, plant)
        fixed, timing = _nmpc_record(res.info, spec.control_rate_hz)
        rec.update(fixed)
        rec.update(_estimator_record(spec, res.info))
        rec.update(timing)
        out.append(rec)
    return out
