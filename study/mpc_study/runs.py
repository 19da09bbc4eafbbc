"""The NMPC study's runs as plain specs, and one pure function that builds and runs each (the engine's task).

:func:`study_specs` lists every closed-loop run of the study in the order of its records; :func:`run_spec` builds
the controller a spec names (in the process that runs it: workers load the compiled functions from the disk
cache) and returns the run's record, series and wall-clock figures.  A spec carries what makes its controller
(:class:`Build`), not the controller, so specs can be sent to any worker and the results do not depend on where
they ran.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Any

import numpy as np

from mpc import MPCConfig, make_nmpc
from mpc.controller import shared_ocp
from mpc.faults import FaultInjection
from mpc.problem import cost_outputs, terminal_lqr
from mpc.rti import SoftBound
from mpc.stats import TIMING_KEYS, StepStats, summarize_stats
from study.common.controllers import EXTRA_CONTROLLERS
from study.common.records import Run, metrics_record
from twr.controller import Controller, LinearStateFeedback
from twr.estimation.delay_offset import compensate
from twr.interpretation import MAIN, resolve
from twr.lqr import PAPER_CONTROLLERS, design, tuned_weights
from twr.metrics import tilt_metrics
from twr.params import PlantParams
from twr.rig.sensors import SECTION5_SENSOR
from twr.simulate import SimConfig, SimResult, simulate
from twr.state import initial_state
from twr.surfaces import PAPER_SURFACES, get_surface

__all__ = ["Build", "RunSpec", "RunOutcome", "study_specs", "run_spec", "run_specs", "closed_loop_cost",
           "step_stats", "run_key", "MATCHED_MODEL", "MISMATCH_MODELS", "FAULT_SEED", "FAULT_RATE",
           "RW_SPEED_BOUND", "SLIP_BOUND", "SENSOR_SEED", "plant", "nmpc_config"]

log = logging.getLogger("study.mpc_study")

MISMATCH_MODELS = ("ice", "frictionless", "ice_coulomb")
MATCHED_MODEL = {"no_slip": "no_slip", "ice": "ice", "frictionless": "frictionless"}
FAULT_SEED = 90210
"""Seed of the injected solver failures and late solutions (part 4)."""
FAULT_RATE = 0.1
"""Probability of an injected failure, and of an injected late solution, per step (part 4)."""
RW_SPEED_BOUND = 20.0
"""rad/s: soft bound on the RW speed (part 4b); the unconstrained NMPC reaches about 34 rad/s from 10 deg on ice."""
SLIP_BOUND = 0.1
"""m/s: soft bound on the slip velocity (part 4b); the unconstrained NMPC reaches about 0.2 m/s."""
SENSOR_SEED = 20100501
"""Seed of the sensor's error sequence in the study's sensor runs: the Section 5 replica's first seed, so that the
NMPC and the LQRs here see the errors the rig's runs see."""


@lru_cache(maxsize=1)
def plant() -> PlantParams:
    """The study's plant: the reference interpretation's (:data:`twr.interpretation.MAIN`)."""
    return resolve(MAIN)


@dataclass(frozen=True)
class Build:
    """How to make a run's controller.

    ``kind``: ``"lqr"`` (a paper LQR, ``name``), ``"robust"`` (the LMI design), ``"lqr_nmpc_cost"`` (the NMPC's
    terminal LQR, clipped), ``"nmpc"`` (``method`` with ``mpc``; ``faults``, ``soft_bounds``, ``ipopt_options``).
    ``estimator``: the delay/offset estimator around it, designed on ``mpc``'s model surface and Section 5's sensor.
    """

    kind: str
    name: str
    mpc: MPCConfig | None = None
    method: str | None = None
    faults: FaultInjection | None = None
    soft_bounds: tuple[tuple[str, SoftBound], ...] = ()
    ipopt_options: tuple[tuple[str, Any], ...] = ()
    estimator: str | None = None  # the wrapped controller's name


@dataclass(frozen=True)
class RunSpec:
    """One run of the study: its part, name, surface, controller, loop settings and the record's extra keys."""

    part: str
    name: str
    surface: str
    build: Build
    mpc: MPCConfig  # the study's NMPC settings (the closed-loop cost's weights)
    initial_tilt_deg: float
    sim: SimConfig
    extra: dict[str, Any] = field(default_factory=dict, compare=False)
    sensor: bool = False
    timing: bool = False  # run alone in the session's quiet process, for its wall-clock figures

    @property
    def key(self) -> str:
        return run_key(self.part, self.name, self.surface)


@dataclass
class RunOutcome:
    """What a run gives the study: its ``metrics.json`` record, its series (no wall times) and its timings."""

    record: dict[str, Any]
    series: dict[str, np.ndarray]
    timing_series: dict[str, np.ndarray]
    timing: dict[str, Any]


def run_key(part: str, controller: str, surface: str) -> str:
    """The key of a run in ``timings.json`` and ``series.npz`` (also in its ``metrics.json`` record as ``run``)."""
    return f"{part}:{controller}:{surface}"


def nmpc_config(base: MPCConfig, surface: str | None = None, **changes: Any) -> MPCConfig:
    """``base`` with the model of ``surface`` (matched) and any other changes."""
    if surface is not None:
        changes.setdefault("model_surface", MATCHED_MODEL[surface])
    return replace(base, **changes)


@lru_cache(maxsize=8)
def _robust() -> Controller:
    return EXTRA_CONTROLLERS["robust"](MAIN, plant())


def build_controller(b: Build, sim: SimConfig) -> Controller:
    """The controller ``b`` describes, for the loop ``sim``."""
    p = plant()
    if b.estimator is not None:
        inner = build_controller(replace(b, estimator=None, name=b.estimator), sim)
        model = get_surface(b.mpc.model_surface)  # type: ignore[union-attr]
        return compensate(inner, p, model, SECTION5_SENSOR, sim, name=b.name)
    if b.kind == "lqr":
        return design(b.name, p, tuned_weights(MAIN, b.name)).feedback()
    if b.kind == "robust":
        return _robust()
    if b.kind == "lqr_nmpc_cost":
        _, K = terminal_lqr(shared_ocp(b.mpc, p), p, b.mpc.weights)  # type: ignore[arg-type]
        return LinearStateFeedback("lqr_nmpc_cost", -K)
    if b.kind == "nmpc":
        kwargs: dict[str, Any] = {}
        if b.faults is not None:
            kwargs["faults"] = b.faults
        if b.soft_bounds:
            kwargs["soft_bounds"] = dict(b.soft_bounds)
        if b.ipopt_options:
            kwargs["ipopt_options"] = dict(b.ipopt_options)
        return make_nmpc(b.name, b.mpc, p, b.method, **kwargs)  # type: ignore[arg-type]
    raise ValueError(f"unknown controller kind {b.kind!r}")


def closed_loop_cost(res: SimResult, cfg: MPCConfig, p: PlantParams) -> float:
    """The NMPC's stage cost summed over the control periods of a run: ``sum dt (y' W y + u' R u)``.

    ``y`` are the NMPC's own cost outputs (:func:`mpc.problem.cost_outputs`); the
    last sample starts no period, so it is not counted.
    """
    w = cfg.weights
    y = np.asarray(cost_outputs(p, res.z[:-1].T), dtype=float).T
    u = res.u[:-1]
    stage = np.einsum("ij,j,ij->i", y, np.diag(w.W), y) + np.einsum("ij,j,ij->i", u, np.diag(w.R), u)
    return float(res.config.dt * np.sum(stage))


def step_stats(res: SimResult) -> list[StepStats]:
    """The NMPC's per-step records from the run's ``info`` (empty for a controller without ``info()``)."""
    info = res.info
    if not info or "solve_ms" not in info:
        return []
    n = len(info["solve_ms"])
    return [StepStats(float(res.t[k]), float(info["solve_ms"][k]), float(info["preparation_ms"][k]),
                      float(info["feedback_ms"][k]), int(info["iterations"][k]), bool(info["success"][k]),
                      str(info["fallback"][k]), str(info["status"][k]), str(info["injected"][k])) for k in range(n)]


def run_spec(spec: RunSpec) -> RunOutcome:
    """Build ``spec``'s controller and run it; deterministic apart from the wall-clock figures (``timing``)."""
    p = plant()
    ctrl = build_controller(spec.build, spec.sim)
    kwargs = {"sensor": SECTION5_SENSOR, "seed": SENSOR_SEED} if spec.sensor else {}
    start = time.perf_counter()
    res = simulate(p, get_surface(spec.surface), ctrl, initial_state(spec.initial_tilt_deg), spec.sim,
                   meta={"interpretation": MAIN, "part": spec.part}, **kwargs)
    wall = time.perf_counter() - start
    rec: dict[str, Any] = {"run": spec.key, "part": spec.part, **spec.extra,
                           "closed_loop_cost": closed_loop_cost(res, spec.mpc, p)}
    stats = step_stats(res)
    summary = summarize_stats(stats, 1e3 / spec.sim.control_rate_hz)
    timing = {k: summary.pop(k) for k in TIMING_KEYS}
    if stats:
        rec.update(summary)
    else:
        rec.update({"solver_failures": 0, "steps": None})
    rec.update({k: None for k in ("solve_ms_median", "solve_ms_p95", "solve_ms_max", "feedback_ms_median",
                                  "feedback_ms_max", "preparation_ms_median")})
    record = metrics_record(Run(MAIN, spec.name, spec.surface, res, tilt_metrics(res), wall, rec))
    record.pop("wall_s", None)  # wall clock: timings.json
    ch = res.series()
    m = tilt_metrics(res)
    log.info("%-9s %-24s %-13s %s (%.1f s)", spec.part, spec.name, spec.surface,
             f"fell at {m.t_fall_s:.2f} s" if m.fell else f"overshoot {m.overshoot_deg:.2f} deg", wall)
    return RunOutcome(record, {k: v for k, v in ch.items() if not k.endswith("_ms")},
                      {k: v for k, v in ch.items() if k.endswith("_ms")}, {**timing, "run_wall_s": wall})


def run_specs(specs: list[RunSpec]) -> list[RunOutcome]:
    """:func:`run_spec` over a batch (the campaign engine's batch function)."""
    return [run_spec(s) for s in specs]


def study_specs(st: Any) -> list[RunSpec]:
    """Every run of the study (``st``: :class:`study.mpc_study.session.StudySettings`), in the records' order."""
    base = {"mpc": st.mpc, "initial_tilt_deg": st.initial_tilt_deg, "sim": st.sim}
    out: list[RunSpec] = []

    def add(part: str, name: str, surface: str, b: Build, extra: dict[str, Any], **kw: Any) -> None:
        out.append(RunSpec(part, name, surface, b, extra=extra, **{**base, **kw}))

    # 1. main comparison
    for name in PAPER_CONTROLLERS:
        for surface in PAPER_SURFACES:
            add("main", name, surface, Build("lqr", name), {"method": "lqr", "model_surface": None})
    for surface in PAPER_SURFACES:
        add("main", "robust", surface, Build("robust", "robust"), {"method": "lmi", "model_surface": None})
    for surface in PAPER_SURFACES:  # the NMPC's own terminal LQR, clipped: what the optimisation adds over it
        cfg = nmpc_config(st.mpc, surface)
        add("main", "lqr_nmpc_cost", surface, Build("lqr_nmpc_cost", "lqr_nmpc_cost", cfg),
            {"method": "lqr", "model_surface": cfg.model_surface})
    for method in ("ipopt", "rti"):
        for surface in PAPER_SURFACES:
            cfg = nmpc_config(st.mpc, surface)
            add("main", f"nmpc_{method}", surface, Build("nmpc", f"nmpc_{method}", cfg, method),
                {"method": method, "model_surface": cfg.model_surface, "horizon": cfg.horizon}, timing=True)
    # 2. model mismatch (RTI)
    for model in MISMATCH_MODELS:
        cfg = replace(st.mpc, model_surface=model)
        for surface in PAPER_SURFACES:
            add("mismatch", f"nmpc_rti[{model}]", surface, Build("nmpc", f"nmpc_rti[{model}]", cfg, "rti"),
                {"method": "rti", "model_surface": model, "horizon": cfg.horizon})
    # 3. horizon sweep on ice, with the LQR terminal cost (both methods) and without (RTI)
    for N in st.horizons:
        cfg = replace(st.mpc, horizon=N, model_surface="ice")
        for method in ("ipopt", "rti"):
            if method == "ipopt" and st.quick:
                continue  # quick (CI): IPOPT only in the main part (N = 50), the sweep by the RTI alone
            name = f"nmpc_{method}[N={N}]"
            add("horizon", name, "ice", Build("nmpc", name, cfg, method),
                {"method": method, "model_surface": "ice", "horizon": N, "terminal": "lqr"})
        bare = replace(cfg, weights=replace(cfg.weights, terminal="none"))
        name = f"nmpc_rti_noterminal[N={N}]"
        add("horizon", name, "ice", Build("nmpc", name, bare, "rti"),
            {"method": "rti", "model_surface": "ice", "horizon": N, "terminal": "none"})
    # 4. failures: IPOPT limited to 0 iterations (the LQR level), injected faults (the shifted-plan level)
    cfg = replace(st.mpc, model_surface="ice")
    add("failures", "nmpc_ipopt[max_iter=0]", "ice",
        Build("nmpc", "nmpc_ipopt[max_iter=0]", cfg, "ipopt", ipopt_options=(("max_iter", 0),)),
        {"method": "ipopt", "model_surface": "ice", "horizon": cfg.horizon, "faults": None})
    faults = FaultInjection(p_failure=FAULT_RATE, p_late=FAULT_RATE, seed=FAULT_SEED)
    for method in ("rti",) if st.quick else ("rti", "ipopt"):
        name = f"nmpc_{method}[faults]"
        add("failures", name, "ice", Build("nmpc", name, cfg, method, faults=faults),
            {"method": method, "model_surface": "ice", "horizon": cfg.horizon, "faults": faults.as_dict()})
    # 4b. constraints an LQR cannot respect: a soft bound on the RW speed (and one on the slip as well)
    for name, bounds in (("nmpc_rti[omega<=20]", {"omega": SoftBound(RW_SPEED_BOUND)}),
                         ("nmpc_rti[omega<=20,slip<=0.1]", {"omega": SoftBound(RW_SPEED_BOUND),
                                                            "slip": SoftBound(SLIP_BOUND, l1=1e4, l2=1e4)})):
        add("constraints", name, "ice", Build("nmpc", name, cfg, "rti", soft_bounds=tuple(bounds.items())),
            {"method": "rti", "model_surface": "ice", "horizon": cfg.horizon,
             "soft_bounds": {k: dataclasses.asdict(v) for k, v in bounds.items()}})
    # 5. Section 5's sensor model at 50 Hz: bare, and behind the delay/offset estimator (same model as the NMPC)
    for surface in PAPER_SURFACES:
        cfg = nmpc_config(st.mpc, surface)
        bare = {"nmpc_rti": Build("nmpc", "nmpc_rti", cfg, "rti"), "reaction_wheel": Build("lqr", "reaction_wheel",
                                                                                          cfg)}
        builds = [*bare.items()] + [(f"{n}[est]", replace(b, name=f"{n}[est]", estimator=n)) for n, b in bare.items()]
        for name, b in builds:
            nmpc = name.startswith("nmpc_rti")
            est = b.estimator is not None
            add("sensor", name, surface, b,
                {"method": "rti" if nmpc else "lqr", "model_surface": cfg.model_surface if nmpc else None,
                 "sensor_seed": SENSOR_SEED, "estimator": est, "estimator_model": cfg.model_surface if est else None},
                sensor=True)
    # 6. the paper's LQRs at the paper's 1 kHz, for reference
    fast = replace(st, control_rate_hz=1000.0)
    for name in PAPER_CONTROLLERS:
        for surface in PAPER_SURFACES:
            add("lqr_1khz", name, surface, Build("lqr", name), {"method": "lqr", "model_surface": None},
                sim=fast.sim)
    return out
