"""The robustness campaign: every controller x surface over the parameter, sensor and start spreads.

:func:`build_specs` lays out the runs (a deterministic function of the
settings), :func:`run_campaign` maps :func:`study.robustness.runs.run_batch`
over them with the Dask :class:`~study.campaign.Engine` and returns one row
per run.  The draws come from one ``numpy.random.SeedSequence(entropy)``
(recorded), draw ``i`` from its child ``spawn_key=(i,)``, and the same draw is
used for every controller and surface.

Rates: the linear designs (:data:`~study.robustness.runs.LQR_CONTROLLERS`) run
at the paper's 1 kHz on ``runs`` draws; the 50 Hz controllers
(:data:`~study.robustness.runs.FIFTY_HZ_CONTROLLERS`: the NMPC and the
estimator entries ``NAME[est]``) at the robot's 50 Hz in the Python loop, on
the first ``nmpc_runs`` draws, so ``nmpc_rti`` and ``nmpc_rti[est]`` (and
``reaction_wheel[est]``) meet the same plants, sensors, starts, pushes and
seeds (a paired comparison).  The ``NAME[ideal]`` entries (the measured ``x`` and
``x_dot`` fed back instead of the robot's estimate) run at their design's rate on
the same first ``nmpc_runs`` draws.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass, field
from typing import Any

import pandas as pd

from study.campaign import Engine, make_batches
from study.robustness.recoverable import classify_draws
from study.robustness.runs import CONTROLLERS, LQR_CONTROLLERS, SURFACES, RunSpec, is_linear, run_batch
from study.robustness.spreads import DEFAULT_SPREADS, Draw, Spread, check_spreads, draw

__all__ = ["CampaignSettings", "build_specs", "run_campaign", "spread_ranges", "rate_for", "runs_for",
           "DEFAULT_ENTROPY", "campaign_draws", "classify_campaign", "with_recoverability"]

log = logging.getLogger(__name__)

DEFAULT_ENTROPY = 20101201
"""Root entropy of the campaign's SeedSequence (recorded in the bundle)."""
LQR_RATE_HZ = 1000.0
"""The paper's simulation rate for the LQR designs (as study.reproduce_paper.session)."""
NMPC_RATE_HZ = 50.0
"""The real-time NMPC runs at the robot's 50 Hz (as study.mpc_study.session)."""


@dataclass(frozen=True)
class CampaignSettings:
    """What the campaign runs.

    Parameters
    ----------
    runs
        Draws per controller x surface for the linear controllers.
    nmpc_runs
        Draws per surface for each 50 Hz controller (the NMPC and the ``[est]`` entries): the first
        ``nmpc_runs`` draws, paired with each other and with the linear controllers' runs.
    duration_s
        Simulated time of every run.
    entropy
        Root of the SeedSequence.
    spreads
        The spreads (checked by :func:`~study.robustness.spreads.check_spreads`).
    controllers, surfaces
        Which to run.
    lqr_batch_runs, nmpc_batch_runs
        Runs per Dask task (scheduling overhead against load balance).
    recoverability
        Whether every draw is classified as recoverable or not by some admissible input
        (:mod:`study.robustness.recoverable`).
    recoverable_exact_draws
        The first this many draws of each surface are classified by the exact OCP (the rest are screened by the
        linear surrogate; the OCP decides those it leaves open).
    """

    runs: int = 1000
    nmpc_runs: int = 200  # per 50 Hz controller; 10 s in Python: NMPC 0.2-0.5 s, NMPC[est] 0.6 s, RW[est] 0.15 s
    duration_s: float = 10.0
    entropy: int = DEFAULT_ENTROPY
    spreads: tuple[Spread, ...] = DEFAULT_SPREADS
    controllers: tuple[str, ...] = CONTROLLERS
    surfaces: tuple[str, ...] = SURFACES
    lqr_batch_runs: int = 100
    nmpc_batch_runs: int = 10
    recoverability: bool = True
    recoverable_exact_draws: int = 200
    quick: bool = False
    notes: dict[str, str] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        for name in ("runs", "nmpc_runs", "lqr_batch_runs", "nmpc_batch_runs", "recoverable_exact_draws"):
            v = getattr(self, name)
            least = 0 if name in ("nmpc_runs", "recoverable_exact_draws") else 1
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= least):
                raise ValueError(f"CampaignSettings.{name} must be a positive integer, got {v!r}")
        if not (isinstance(self.duration_s, (int, float)) and 0 < self.duration_s <= 600):
            raise ValueError(f"CampaignSettings.duration_s must be in (0, 600] s, got {self.duration_s!r}")
        if not isinstance(self.entropy, int) or self.entropy < 0:
            raise ValueError(f"CampaignSettings.entropy must be an integer >= 0, got {self.entropy!r}")
        for c in self.controllers:
            if c not in CONTROLLERS:
                raise ValueError(f"unknown campaign controller {c!r}; known: {', '.join(CONTROLLERS)}")
        for s in self.surfaces:
            if s not in SURFACES:
                raise ValueError(f"unknown campaign surface {s!r}; known: {', '.join(SURFACES)}")
        object.__setattr__(self, "spreads", check_spreads(tuple(self.spreads)))

    @property
    def max_delay_ms(self) -> float:
        s = {sp.name: sp for sp in self.spreads}.get("imu_delay_ms")
        return s.high if s else 0.0

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["spreads"] = [{**asdict(s), "range": s.describe()} for s in self.spreads]
        d["lqr_rate_hz"] = LQR_RATE_HZ
        d["nmpc_rate_hz"] = NMPC_RATE_HZ
        return d


def campaign_draws(settings: CampaignSettings) -> list[Draw]:
    """The campaign's draws, draw ``i`` at position ``i`` (as many as the controller with the most runs needs)."""
    n_draws = max([runs_for(settings, c) for c in settings.controllers], default=0)
    return [draw(settings.spreads, settings.entropy, i) for i in range(n_draws)]


def spread_ranges(settings: CampaignSettings) -> dict[str, tuple[float, float]]:
    """Column ``p_NAME`` -> the range of the drawn value (factors for relative spreads)."""
    return {f"p_{s.name}": ((1 + s.low, 1 + s.high) if s.relative else (s.low, s.high)) for s in settings.spreads}


def rate_for(controller: str) -> float:
    """Control rate of a campaign controller: :data:`LQR_RATE_HZ` for the linear designs (with either feedback,
    :func:`~study.robustness.runs.is_linear`), else :data:`NMPC_RATE_HZ`."""
    return LQR_RATE_HZ if is_linear(controller) else NMPC_RATE_HZ


def runs_for(settings: CampaignSettings, controller: str) -> int:
    """Draws per surface of a controller: ``runs`` for the linear designs, ``nmpc_runs`` for the 50 Hz ones and
    for every ``[ideal]`` comparison entry (:data:`~study.robustness.runs.IDEAL_CONTROLLERS`)."""
    return settings.runs if controller in LQR_CONTROLLERS else settings.nmpc_runs


def build_specs(settings: CampaignSettings) -> list[RunSpec]:
    """Every run of the campaign, in a fixed order (controller, surface, draw)."""
    draws = campaign_draws(settings)
    specs: list[RunSpec] = []
    for ctrl in settings.controllers:
        n = runs_for(settings, ctrl)
        rate = rate_for(ctrl)
        for surf in settings.surfaces:
            for i in range(n):
                specs.append(
                    RunSpec(
                        run_id=len(specs),
                        controller=ctrl,
                        surface=surf,
                        draw=draws[i],
                        duration_s=settings.duration_s,
                        control_rate_hz=rate,
                        max_delay_ms=settings.max_delay_ms,
                    )
                )
    return specs


def _batch_size(settings: CampaignSettings, spec: RunSpec) -> int:
    return settings.lqr_batch_runs if spec.controller in LQR_CONTROLLERS else settings.nmpc_batch_runs


def run_campaign(settings: CampaignSettings, engine: Engine) -> tuple[pd.DataFrame, pd.DataFrame, dict[str, Any]]:
    """Run the campaign on ``engine``; return ``(runs, timings, stats)``.

    ``runs`` has one row per run (deterministic), ``timings`` the wall-clock
    columns (NMPC solve times) by ``run_id``, ``stats`` the task layout and
    wall time (for the session record).
    """
    specs = build_specs(settings)
    batches: list[list[int]] = []
    for size in sorted({_batch_size(settings, s) for s in specs}):
        members = [i for i, s in enumerate(specs) if _batch_size(settings, s) == size]
        sub = make_batches([specs[i] for i in members], key=lambda s: s.group, batch_size=size)
        batches.extend([members[j] for j in b] for b in sub)
    batches.sort(key=lambda b: b[0])
    # the slow groups first, so the long tasks do not trail at the end
    batches.sort(key=lambda b: specs[b[0]].controller in LQR_CONTROLLERS)
    log.info(
        "campaign: %d runs in %d tasks on %d workers",
        len(specs),
        len(batches),
        engine.info.workers if engine.info else -1,
    )
    start = time.perf_counter()
    records = engine.map_batches(run_batch, specs, batches, name="robustness", desc="robustness runs")
    wall = time.perf_counter() - start
    df = pd.DataFrame.from_records(records)
    timing_cols = [c for c in df.columns if c.startswith("timing_")]
    timings = (
        df[["run_id", "controller", "surface", *timing_cols]].copy()
        if timing_cols
        else pd.DataFrame({"run_id": df["run_id"]})
    )
    runs = df.drop(columns=timing_cols).sort_values("run_id").reset_index(drop=True)
    stats = {
        "runs": len(specs),
        "tasks": len(batches),
        "campaign_wall_s": wall,
        "runs_per_s": len(specs) / wall if wall > 0 else None,
    }
    return runs, timings.sort_values("run_id").reset_index(drop=True), stats


def classify_campaign(
    settings: CampaignSettings, engine: Engine
) -> tuple[pd.DataFrame, list[dict[str, Any]], dict[str, Any]]:
    """Each draw on each surface: recoverable or not (:func:`study.robustness.recoverable.classify_draws`).

    On the engine: the linear frontiers and the exact OCPs are its tasks.  Returns ``(classes, surrogates,
    stats)``: one row per (draw, surface), each surface's surrogate fit, and the wall time (for the session record).
    """
    draws = campaign_draws(settings)
    pushes = {s.name: s for s in settings.spreads}.get("push_time_s")
    latest = pushes.high if pushes is not None and "push_impulse_Ns" in {s.name for s in settings.spreads} else 0.0

    def on_engine(fn: Any, items: Any) -> list[Any]:
        return engine.map(fn, items, batches_per_worker=8, name="recoverability")

    start = time.perf_counter()
    records, surrogates = classify_draws(draws, settings.surfaces, settings.duration_s,
                                         min(settings.recoverable_exact_draws, len(draws)), latest, on_engine)
    wall = time.perf_counter() - start
    classes = pd.DataFrame.from_records(records)
    classes["recoverable"] = classes["recoverable"].astype("boolean")
    return classes, surrogates, {"recoverability_wall_s": wall, "recoverability_items": len(records)}


def with_recoverability(runs: pd.DataFrame, classes: pd.DataFrame) -> pd.DataFrame:
    """``runs`` with each run's draw verdict on its surface: columns ``recoverable`` and ``recoverability_method``."""
    cols = classes[["draw", "surface", "recoverable", "recoverability_method"]]
    out = runs.merge(cols, on=["draw", "surface"], how="left", validate="many_to_one")
    out["recoverable"] = out["recoverable"].astype("boolean")
    return out.sort_values("run_id").reset_index(drop=True)
