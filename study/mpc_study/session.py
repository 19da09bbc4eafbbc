"""NMPC study: can one optimisation-based controller at 50 Hz balance on every surface, and where does it win?

``python -m study.mpc_study [--quick] [--out DIR]`` (or ``nox -s mpc_study``) publishes one bundle
(:mod:`study.common.session`) as ``DIR/mpc_study/`` (default ``reports/out``) with the PDF rendered from it.
Every run, ablation run and basin bisection is one task of the campaign engine (all cores; a run's results do not
depend on where it ran), except the runs whose real-time figures the report states (the NMPCs of part 1): these
run once, after the engine's work, one at a time in the session's own quiet process (a run is deterministic, so
their records are the ones the engine would give).

- ``metrics.json``: one record per run: the format of
  :func:`study.common.records.metrics_record` (without its wall time) plus the run's
  part, method, model, ``closed_loop_cost`` and the deterministic solver
  counts (failures, late discards, injected faults, fallback steps).  The
  solve-time keys (``solve_ms_median``, ``solve_ms_p95``, ``solve_ms_max``,
  ``feedback_ms_median``, ``feedback_ms_max``, ``preparation_ms_median``) are
  present and ``null``: wall-clock figures live in ``timings.json`` under the
  same run key, so that two identical runs give a byte-identical
  ``metrics.json``;
- ``timings.json``: per run the solve, feedback and preparation times
  (median, p95, p99, max, first), the run's wall time and ``measured`` (``"quiet"``: alone in the session's
  process; ``"parallel"``: on the engine beside other runs);
- ``series.npz``: every run's time series (``run|channel``; states, currents,
  torques, slip, the controller's per-step ``info_*`` record without the wall
  times) and ``timings.npz``: the per-step wall times (``info_*_ms``);
- ``basin.json``: the basin of attraction (largest recovered initial tilt per
  initial tilt rate, by bisection) for the RTI, the clipped LQR of the NMPC's
  cost and the reaction-wheel LQR, and IPOPT on ice (full study only);
- ``sensor_ablation.json``: see part 5 below;
- ``session.json``: settings, provenance, the machine (cpu count, load before
  and after), the engine, wall clock.

Parts, all on the geared plant from rest at 10 deg at the robot's 50 Hz unless noted:

1. **main**: the three LQRs of the paper, the robust LMI design, the clipped
   LQR of the NMPC's cost and the NMPC (IPOPT and RTI) with the model of the
   surface it runs on, on the three surfaces;
2. **mismatch**: RTI NMPCs designed with the ice, frictionless and
   conservative low-traction (``ice_coulomb``) models, each on all three surfaces;
3. **horizon**: N = 10, 25, 50 (and 100 in the full study) on ice;
4. **failures** and **constraints**: IPOPT starved of iterations (every step falls back to the
   LQR), and the RTI and IPOPT with 10 % seeded solver failures and 10 % late
   solutions injected (:class:`mpc.faults.FaultInjection`), which
   exercise the shifted-plan fallback (IPOPT's only in the full study); the RTI
   with a soft bound on the RW speed (20 rad/s), and on the RW speed and the
   slip (0.1 m/s), on ice;
5. **sensor**: Section 5's sensor model (bias, drift, noise, one-period IMU
   delay, :data:`twr.rig.sensors.SECTION5_SENSOR`) at 50 Hz for the RTI and the
   reaction-wheel LQR, each bare and behind the delay/offset estimator
   (:mod:`twr.estimation.delay_offset`, run name suffix ``[est]``), and the
   ablation of :mod:`study.mpc_study.sensor_ablation` (``sensor_ablation.json``: each
   error alone, and the delayed-loop spectral radii);
6. **lqr_1khz**: the LQRs at the paper's 1 kHz, for reference;
7. **basin**: see ``basin.json`` above.

``--quick`` shortens the runs (3 s instead of 10 s), the sweep (horizons 10-50, by the RTI alone) and the basin, for
CI.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mpc import MPCConfig
from mpc.faults import FaultInjection
from study.common.bundle import write_json, write_series
from study.common.recovery import RECOVERED_WITHIN_DEG
from study.common.session import Context, Session, run
from study.mpc_study.basin import BASIN_MAX_DEG, BasinTask, basin_record, basin_tasks
from study.mpc_study.runs import (
    FAULT_RATE,
    FAULT_SEED,
    MATCHED_MODEL,
    SENSOR_SEED,
    Build,
    RunOutcome,
    RunSpec,
    build_controller,
    nmpc_config,
    plant,
    run_spec,
    study_specs,
)
from study.mpc_study.sensor_ablation import CASES, AblationTask, ablation_tasks, case_sensor, spectral_radii
from twr.interpretation import MAIN
from twr.rig.sensors import SECTION5_SENSOR
from twr.simulate import SimConfig
from twr.surfaces import PAPER_SURFACES

__all__ = ["StudySettings", "MPCStudy", "run_mpc_study", "write_bundle", "MPCStudySession", "main", "NAME"]

log = logging.getLogger("study.mpc_study")

NAME = "mpc_study"


@dataclass(frozen=True)
class StudySettings:
    """What the study runs (``quick`` for CI)."""

    quick: bool = False
    initial_tilt_deg: float = 10.0
    control_rate_hz: float = 50.0
    mpc: MPCConfig = field(default_factory=MPCConfig)

    @property
    def duration_s(self) -> float:
        return 3.0 if self.quick else 10.0

    @property
    def horizons(self) -> tuple[int, ...]:
        return (10, 25, 50) if self.quick else (10, 25, 50, 100)

    @property
    def sim(self) -> SimConfig:
        return SimConfig(duration_s=self.duration_s, control_rate_hz=self.control_rate_hz)

    @property
    def basin_rates_deg_s(self) -> tuple[float, ...]:
        """Initial tilt rates of the basin map (deg/s; + is away from upright for a + tilt)."""
        return (-60.0, 0.0, 60.0) if self.quick else (-120.0, -80.0, -40.0, 0.0, 40.0, 80.0, 120.0)

    @property
    def basin_tol_deg(self) -> float:
        """Bisection resolution of the basin map (deg)."""
        return 0.5 if self.quick else 0.1

    @property
    def basin_surfaces(self) -> tuple[str, ...]:
        return ("ice",) if self.quick else tuple(PAPER_SURFACES)

    @property
    def basin_sim(self) -> SimConfig:
        return SimConfig(duration_s=2.0 if self.quick else 3.0, control_rate_hz=self.control_rate_hz)

    def as_dict(self) -> dict[str, Any]:
        return {"quick": self.quick, "interpretation": MAIN, "initial_tilt_deg": self.initial_tilt_deg,
                "duration_s": self.duration_s, "control_rate_hz": self.control_rate_hz,
                "horizons": list(self.horizons), "mpc": self.mpc.as_dict(),
                "plant_integrator": self.sim.integrator_record(),
                "faults": FaultInjection(FAULT_RATE, FAULT_RATE, FAULT_SEED).as_dict(),
                "sensor": SECTION5_SENSOR.record(), "sensor_seed": SENSOR_SEED,
                "basin": {"rates_deg_s": list(self.basin_rates_deg_s), "tol_deg": self.basin_tol_deg,
                          "surfaces": list(self.basin_surfaces), "duration_s": self.basin_sim.duration_s,
                          "recovered_within_deg": RECOVERED_WITHIN_DEG, "max_tilt_deg": BASIN_MAX_DEG}}


@dataclass
class MPCStudy:
    """Everything the study computed: records, series and timings per run, the basin map and the ablation."""

    settings: StudySettings
    records: list[dict[str, Any]] = field(default_factory=list)
    series: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    timing_series: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # per-step wall times
    timings: dict[str, dict[str, Any]] = field(default_factory=dict)  # wall-clock figures per run key
    basin: dict[str, Any] = field(default_factory=dict)
    ablation: dict[str, Any] = field(default_factory=dict)  # sensor_ablation.json
    wall_s: float = 0.0

    def add(self, spec: RunSpec, out: RunOutcome, measured: str) -> None:
        self.records.append(out.record)
        self.series[spec.key] = out.series
        if out.timing_series:
            self.timing_series[spec.key] = out.timing_series
        self.timings[spec.key] = {**out.timing, "measured": measured}


Task = RunSpec | AblationTask | BasinTask


def _execute(batch: list[Task]) -> list[Any]:
    """The engine's batch function: every task of the study is one run or one bisection."""
    return [run_spec(t) if isinstance(t, RunSpec) else t.run() for t in batch]


def _cost(t: Task) -> float:
    """A rough cost (an IPOPT step about 30 RTI steps, a bisection about ten runs): long tasks start first."""
    if isinstance(t, BasinTask):  # IPOPT's: the RTI's bisection and two IPOPT runs (basin.py)
        return 2 * 30.0 + 10.0 if t.controller == "nmpc_ipopt" else 10.0 * (1.0 if t.controller == "nmpc_rti" else 0.05)
    build = t.build if isinstance(t, RunSpec) else Build("nmpc" if t.controller == "nmpc_rti" else "lqr", "")
    return 30.0 if build.method == "ipopt" else 1.0 if build.kind == "nmpc" else 0.05


def run_mpc_study(st: StudySettings, ctx: Context) -> MPCStudy:
    """Run the study (the module docstring): every task on the campaign engine, then the quiet timing runs."""
    start = time.perf_counter()
    specs = study_specs(st)
    parallel = [s for s in specs if not s.timing]
    quiet = [s for s in specs if s.timing]
    ablation = ablation_tasks(st.mpc, st.sim, tuple(PAPER_SURFACES), st.initial_tilt_deg)
    basin = basin_tasks(st)
    tasks: list[Task] = [*parallel, *ablation, *basin]
    order = sorted(range(len(tasks)), key=lambda i: -_cost(tasks[i]))  # longest first: the workers finish together
    engine = ctx.engine()
    with ctx.phase("runs, ablation and basin on the engine", unit="task"):
        results = engine.map_batches(_execute, tasks, [[i] for i in order], name="mpc_study",
                                     desc="mpc_study tasks")
    outcomes: dict[str, tuple[RunOutcome, str]] = {
        spec.key: (out, "parallel") for spec, out in zip(parallel, results[:len(parallel)], strict=True)}
    # the runs whose real-time figures are reported run once, alone in this process after the engine's work (no
    # parallel work can disturb their wall-clock figures); a run is deterministic, so its record is the one the
    # engine would give
    with ctx.phase("real-time figures (one run at a time, this process)", total=len(quiet)) as bar:
        for spec in quiet:
            outcomes[spec.key] = (run_spec(spec), "quiet")
            bar.update()
    study = MPCStudy(st)
    for spec in specs:  # in the order of the study's specs (metrics.json)
        out, measured = outcomes[spec.key]
        study.add(spec, out, measured)
    rest = results[len(parallel):]
    study.ablation = sensor_ablation_record(st, rest[:len(ablation)])
    study.basin = basin_record(st, basin, rest[len(ablation):])
    study.wall_s = time.perf_counter() - start
    return study


def sensor_ablation_record(st: StudySettings, runs: list[dict[str, Any]]) -> dict[str, Any]:
    """``sensor_ablation.json``: the sensor cases per controller and surface, and the delayed-loop radii.

    See :mod:`study.mpc_study.sensor_ablation`.  The NMPCs are the matched RTI of part 5;
    the NMPC's linear stand-in for the radii is its terminal LQR.
    """
    p = plant()
    surfaces = tuple(PAPER_SURFACES)
    rw = build_controller(Build("lqr", "reaction_wheel"), st.sim)
    nmpcs = {s: build_controller(Build("nmpc", "nmpc_rti", nmpc_config(st.mpc, s), "rti"), st.sim)
             for s in surfaces}
    gains = {s: {"lqr_nmpc_cost": (nmpcs[s], -nmpcs[s].K), "reaction_wheel": (rw, rw.gain)} for s in surfaces}
    radii = spectral_radii(p, st.sim, surfaces, gains.__getitem__, MATCHED_MODEL.__getitem__)
    return {"cases": {c: case_sensor(c).record() for c in CASES}, "seed": SENSOR_SEED,
            "duration_s": st.sim.duration_s, "initial_tilt_deg": st.initial_tilt_deg,
            "estimator_model": dict(MATCHED_MODEL), "current_limits_a": [p.i_max_drive, p.i_max_rw], "runs": runs,
            "spectral_radius": radii}


def write_bundle(study: MPCStudy, bundle: Path) -> None:
    """Write the study's files into ``bundle`` (see the module docstring)."""
    write_json(bundle / "metrics.json", study.records)
    write_json(bundle / "timings.json", study.timings)
    write_json(bundle / "basin.json", study.basin)
    write_json(bundle / "sensor_ablation.json", study.ablation)
    write_series(bundle / "series.npz", study.series, {"study": NAME})
    write_series(bundle / "timings.npz", study.timing_series,
                 {"study": NAME, "note": "wall-clock per-step times (ms)"})


class MPCStudySession(Session):
    """``nox -s mpc_study``."""

    name = NAME
    title = "NMPC study: the real-time NMPC against the LQRs on the geared plant at 50 Hz"
    uses_engine = True
    quick_help = "3 s runs, a shorter horizon sweep and a coarse basin (CI)"

    def compute(self, ctx: Context) -> MPCStudy:
        study = run_mpc_study(StudySettings(quick=ctx.quick), ctx)
        self.details["runs_wall_s"] = study.wall_s
        return study

    def write(self, ctx: Context, results: MPCStudy) -> None:
        write_bundle(results, ctx.bundle)

    def settings(self, args: Any, results: MPCStudy) -> dict[str, Any]:
        return results.settings.as_dict()

    def summary(self, results: MPCStudy) -> list[str]:
        main = [r for r in results.records if r["part"] == "main"]
        falls = sorted({f"{r['controller']} on {r['surface']}" for r in main if r["fell"]})
        return [f"{len(results.records)} runs; falls in the main comparison: {', '.join(falls) or 'none'}"]


def main(argv: list[str] | None = None) -> int:
    """``python -m study.mpc_study [--quick] [--out DIR]``; returns the exit code."""
    return run(MPCStudySession(), argv)
