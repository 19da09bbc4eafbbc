"""``python -m study.robustness`` (``nox -s robustness``): the robustness campaign, its bundle and report.

Writes ``OUT/robustness/`` (published atomically, with ``OUT/robustness.pdf``):

- ``runs.parquet``: one row per run: controller, surface, draw, seed, every
  drawn quantity (``p_*``: factors on Table 1 for relative spreads, values for
  absolute ones) and the outcome (fell, fall time, max tilt, overshoot,
  settling time, peak currents, NMPC solver counts) with the run's validity (``physically_valid``, the smallest
  normal force, the largest friction utilisation and relative wheel speed, the violated limits): a run outside
  the model's validity counts as a failure in every rate (:func:`study.robustness.analysis.failed`);
- ``timings.parquet``: wall-clock NMPC solve times by ``run_id`` (apart, so
  that ``runs.parquet`` is the same on every machine);
- ``summary.json``: per controller x surface: runs, falls, success rate and
  its 95 % Wilson interval, medians and 95th percentiles of the outcomes;
- ``sensitivity.json``: logistic fits of the falls on the drawn quantities;
- ``feedback.json``: each controller with the robot's sensor set (its default entry: ``x`` and ``x_dot``
  estimated by :mod:`twr.estimation.ground_speed`) against its ``NAME[ideal]`` entry (measured ``x`` and
  ``x_dot``) on the same draws (:func:`study.robustness.feedback.feedback_records`);
- ``estimator.json``: each controller behind the delay/offset estimator
  (``NAME[est]``) against the bare one on the same draws, per surface, over
  all draws and split by the draw's IMU delay
  (:func:`study.robustness.analysis.estimator_records`);
- ``delay.json``: every controller's success per surface split by the draw's IMU delay in 50 Hz
  periods (:func:`study.robustness.analysis.delay_records`): what the robot NMPC's delay assumption
  or identification costs where the draw's delay differs, beside the others on the same draws;
- ``certified.json``: the share of each surface's draws that the robust design's certificate covers and
  every controller's success on those draws (:func:`study.robustness.certified.certified_records`);
- ``recoverability.parquet``: per draw and surface, whether some admissible
  input recovers it (:mod:`study.robustness.recoverable`: ``recoverable``,
  ``recoverability_method``, the OCP's and the linear model's frontier tilt);
  ``runs.parquet`` carries each run's ``recoverable`` and ``recoverability_method``,
  ``summary.json`` the success over recoverable draws (``recoverable_*``);
- ``campaign.json``: settings, spreads with their sources, the root entropy
  of the SeedSequence, notes, the recoverability surrogates; ``session.json``: cluster, wall times, load.

Options beyond the session skeleton's (:mod:`study.common.session`): ``--runs N`` (draws per controller x
surface), ``--nmpc-runs N``, ``--duration S``, ``--seed N``, ``--spread NAME=PCT%`` / ``NAME=LOW:HIGH`` (change
one spread).  A bad spread is bad input (exit 2).
"""

from __future__ import annotations

import argparse
import logging
from dataclasses import replace
from pathlib import Path
from typing import Any

import pandas as pd

from study.common.bundle import write_json
from study.common.session import Context, InputError, Session, run
from study.robustness.analysis import delay_records, estimator_records, sensitivity, summary_records
from study.robustness.campaign import (
    DEFAULT_ENTROPY,
    CampaignSettings,
    classify_campaign,
    run_campaign,
    spread_ranges,
    with_recoverability,
)
from study.robustness.certified import (
    CERTIFIED_CONTROLLER,
    certified_records,
    check_replays,
    draw_coverage,
    replay_specs,
    summary_columns,
)
from study.robustness.feedback import feedback_records
from study.robustness.runs import run_batch
from study.robustness.spreads import DEFAULT_SPREADS, SpreadError, check_spreads, parse_spread

__all__ = ["main", "settings_from_args", "write_bundle", "Robustness", "NAME", "NOTES"]

log = logging.getLogger("study.robustness")

NAME = "robustness"

NOTES: dict[str, str] = {
    "designs": "Every controller is designed once from Table 1's nominal plant under the 'geared' reading (the tuned "
    "LQR weights of twr/data/tuned_weights.json, the robust LMI design of study.common.controllers and "
    "robust_spread, certified over the polytope of these plant spreads scaled by its rho (the largest share the "
    "synthesis certified), the ice sector and any COM offset and tilt bias (the stored design of "
    "twr.robust.design_file; certified.json gives the share of draws its set covers), the NMPC with "
    "the nominal model of the surface it runs on) and reused unchanged on every perturbed plant: the "
    "designer does not know the perturbation.",
    "outcome": "Success = not fallen (|theta| stays below 45 deg for the whole run). Overshoot and settling time "
    "are measured about the perturbed body's balance tilt -com_offset (2 % band of the initial "
    "deviation); 'recovered' = not fallen and within 1 deg of the balance tilt at the end.",
    "sampling": "Plain Monte Carlo, uniform in every spread; draw i from SeedSequence(entropy, spawn_key=(i,)); the "
    "same draw for every controller and surface (paired comparison). The NMPC uses the first "
    "nmpc_runs draws, and so do the estimator entries (NAME[est]), on the same draws and seeds as the NMPC.",
    "sensor": "Section 5 sensor model (twr.rig.sensors.SensorModel): tilt bias as drawn, tilt drift 0.01 deg/sqrt(s), "
    "white noise 0.1 deg, 0.3 deg/s, 0.05 rad/s, 0.05 rad/s per 50 Hz sample (scaled by sqrt(rate/50 Hz) at "
    "1 kHz: the same noise density), the drawn delay on the IMU channels (tilt, tilt rate), none on the "
    "encoders.",
    "feedback": "The robot's sensor set by default: a robot measures tilt, tilt rate, wheel angle and speed and RW "
    "speed, not its ground position x or speed x_dot; every controller feeds back x and x_dot from the "
    "steady-state Kalman filter of twr.estimation.ground_speed, designed on Table 1's nominal plant and the nominal "
    "surface (the rolling constraint on no-slip ground, the horizontal momentum on frictionless ground, the slip "
    "dynamics on ice), at the controller's rate; with a linear design the filter and gain are one linear "
    "controller in the compiled loop, any other controller is wrapped. NAME[ideal] feeds back the measured x and "
    "x_dot (the true ones: the sensor model puts no noise on them) as the campaign did before, on the first "
    "nmpc_runs draws, paired with the default entries (feedback.json).",
    "rates": "LQR and robust designs at the paper's 1 kHz; the NMPC at the robot's 50 Hz (real-time iteration); the "
    "estimator entries at 50 Hz too (the Python loop: the wrapper is not a linear controller), so reaction_wheel[est] "
    "is a different loop from the 1 kHz reaction_wheel, not the same loop with an estimator added.",
    "estimator": "NAME[est] is NAME behind the delay/offset estimator of twr.estimation.delay_offset (delay lines and "
    "a tilt-offset state, constant Kalman gain), designed like the controller before any draw: on Table 1's nominal "
    "plant and the nominal surface, for Section 5's datasheet IMU delay of one 50 Hz period (not the draw's delay, "
    "which is 0 or 1 period), with the noise tuning DelayOffsetTuning.for_sensor of Section 5's sensor noise. In the "
    "draws whose IMU delay rounds to 0 periods the delay assumption is wrong; the estimator section splits the "
    "outcome by the draw's delay. The offset state learns tilt bias minus COM offset.",
    "robot_nmpc": "nmpc_rti[offset-free] is the NMPC for the real robot (mpc.robot): the RTI at 50 Hz on Table 1's "
    "nominal plant and the nominal surface, with the stage cost of the tuned reaction-wheel LQR, solving from its own "
    "estimator (mpc.estimator: extended Kalman filters on the NMPC's model with a tilt-offset state, which COM offset "
    "and tilt bias produce together, and the IMU's delay lines), which reads only tilt, tilt rate, wheel angle and "
    "speed and RW speed (not x or x_dot) and identifies the IMU delay among 0 and 1 period from the innovations. "
    "nmpc_rti[offset-free][delay=1] and [delay=0] assume one delay instead (the datasheet's 20 ms, or none); "
    "delay.json splits their outcome by the draw's delay.",
    "integration": "The plant of twr.dynamics with CasADi's RK4 at 4 steps per control period (the default of "
    "twr.simulate); every run is a twr.simulate.simulate run, whose compiled loop takes the plant parameters as "
    "inputs (one compiled function per structure).",
    "pushes": "One push per run (twr.disturbance.Push, 20 ms), its force held per control period as in "
    "twr.simulate (twr.disturbance.period_forces), entering the equations of motion as the generalised forces of "
    "twr.dynamics (Q_x = F, Q_theta = c_P cos(theta + beta) F).",
    "recoverable": "A draw is recoverable on a surface if some admissible input (drive and RW currents within "
    "+-5 A) brings the draw's plant from its start, through its push (known in advance), to an upright equilibrium "
    "within 45 deg while the wheels keep contact, the no-slip floor's friction stays within mu = 1 and the wheel "
    "speed within the drive's no-load speed (study.robustness.recoverable: the frontier OCP of twr.recoverability "
    "on the draw). The sensor errors do not enter. Exact on the first recoverable_exact_draws draws of each "
    "surface; the rest are screened by the linear model's frontier mapped by a line fitted on the exact draws, "
    "outside 1.5 x its largest leave-one-out residual, and the OCP decides the others. The recoverable success "
    "rate counts the runs on recoverable draws only.",
    "validity": "Every run is checked against the physics the model assumes: the wheels keep contact (normal "
    "force > 0), the no-slip floor's friction stays within mu = 1, and the wheels turn slower than the drive's "
    "no-load speed (48 rad/s on Table 1's motor, scaled by 1/K_t for the draw's torque constant). A run that stayed "
    "up outside these limits is a failure in every success rate and is counted as 'invalid' beside the falls.",
    "simulator": "twr.simulate.simulate, the one closed loop (sensor model and pushes as its options); its compiled "
    "loop takes the plant's numbers and the ice law's coefficients as inputs (twr.symbolic), so the perturbed plants "
    "of one structure (controller, surface, IMU delay) share one compiled function.",
}


def recoverability_counts(classes: Any) -> dict[str, Any]:
    """Per surface: draws, recoverable, not recoverable, unclassified, and how many by each method."""
    out = []
    for surf, g in classes.groupby("surface", sort=False):
        v = g["recoverable"]
        out.append({
            "surface": surf,
            "draws": len(g),
            "recoverable": int((v == True).sum()),  # noqa: E712 (nullable boolean)
            "not_recoverable": int((v == False).sum()),  # noqa: E712
            "unclassified": int(v.isna().sum()),
            "by_method": {m: int(k) for m, k in g["recoverability_method"].value_counts().sort_index().items()},
            "constraints_bind": int(g["constraints_bind"].fillna(False).astype(bool).sum()),
        })
    return {"by_surface": out}


def settings_from_args(args: argparse.Namespace) -> CampaignSettings:
    """The settings the options describe (bad spreads raise :class:`SpreadError`, other bad values ValueError)."""
    spreads = {s.name: s for s in DEFAULT_SPREADS}
    for text in args.spread or []:
        s = parse_spread(text, spreads)
        spreads[s.name] = s
    chosen = check_spreads(tuple(spreads.values()))
    base = (CampaignSettings(runs=40, nmpc_runs=3, duration_s=5.0, quick=True, recoverable_exact_draws=10)
            if args.quick else CampaignSettings())
    over: dict[str, Any] = {"spreads": chosen, "entropy": args.seed, "notes": NOTES}
    if args.runs is not None:
        over["runs"] = args.runs
    if args.nmpc_runs is not None:
        over["nmpc_runs"] = args.nmpc_runs
    if args.duration is not None:
        over["duration_s"] = args.duration
    return replace(base, **over)


def certificate_check(settings: CampaignSettings, runs: Any, engine: Any) -> dict[str, Any]:
    """``certified.json`` (:mod:`study.robustness.certified`): the stored design re-checked, the covered share, the
    success on covered draws, and the replays of every covered draw on the engine (a fall raises
    :class:`~study.robustness.certified.CertificateBug`)."""
    from twr.interpretation import MAIN, resolve
    from twr.robust.design_file import stored_design

    # every vertex inequality re-checked on the stored polytope (python -m twr.robust.verify and the tests also
    # rebuild the polytope from rho, minutes of support search)
    design = stored_design(resolve(MAIN), rebuild=False)
    if design is None:
        raise RuntimeError("robust_spread is in the campaign but no stored design exists for the main reading "
                           "(python -m twr.robust.design_file --write)")
    cert = design.certificate
    cov = draw_coverage(runs, cert)
    specs = replay_specs(runs, cov, settings.duration_s)
    log.info("certified set (rho %.3g): %d of %d draws covered; replaying them", cert.rho, int(cov["covered"].sum()),
             len(cov))
    records = engine.map_batches(run_batch, specs, [list(range(i, min(i + settings.lqr_batch_runs, len(specs))))
                                                    for i in range(0, len(specs), settings.lqr_batch_runs)],
                                 name="replays", desc="certificate replays") if specs else []
    replays = pd.DataFrame.from_records(records)
    if len(replays):
        replays = replays[[c for c in replays.columns if not c.startswith("timing_")]]
    replay = check_replays(replays)
    return certified_records(runs, settings.duration_s, cov, cert, replay)


def write_bundle(bundle: Path, settings: CampaignSettings, runs: Any, timings: Any, classes: Any = None,
                 surrogates: list[dict[str, Any]] | None = None, certified: dict[str, Any] | None = None) -> None:
    """Write the bundle files (everything but the PDF) into ``bundle``; ``certified``: the record of
    :func:`certificate_check` (``certified.json``; its share and covered success rates also join ``summary.json``)."""
    runs.to_parquet(bundle / "runs.parquet", index=False)
    timings.to_parquet(bundle / "timings.parquet", index=False)
    if classes is not None:
        classes.to_parquet(bundle / "recoverability.parquet", index=False)
    summary = summary_records(runs)
    if certified is not None:
        cols = summary_columns(certified)
        for rec in summary:
            rec.update(cols.get((rec["controller"], rec["surface"]), {}))
    write_json(bundle / "summary.json", summary)
    write_json(bundle / "sensitivity.json", sensitivity(runs, spread_ranges(settings)))
    write_json(bundle / "estimator.json", estimator_records(runs))
    write_json(bundle / "feedback.json", feedback_records(runs))
    write_json(bundle / "delay.json", delay_records(runs))
    if certified is not None:
        write_json(bundle / "certified.json", certified)
    campaign = settings.as_dict()
    campaign["seed_sequence"] = {"entropy": settings.entropy, "child": "SeedSequence(entropy, spawn_key=(draw,))"}
    campaign["counts"] = (
        runs.groupby(["controller", "surface"], sort=False).size().reset_index(name="runs").to_dict(orient="records")
    )
    if classes is not None:
        campaign["recoverability"] = {"surrogates": surrogates or [], **recoverability_counts(classes)}
    write_json(bundle / "campaign.json", campaign)


class Robustness(Session):
    """``nox -s robustness``."""

    name = NAME
    title = "Robustness campaign on Dask: every controller over sourced parameter, sensor and push spreads"
    uses_engine = True
    quick_help = "CI: 5 s runs, 40 draws per cell, 3 per surface per 50 Hz controller"

    def add_arguments(self, ap: argparse.ArgumentParser) -> None:
        ap.add_argument("--runs", type=int, help="draws per controller x surface (linear controllers; default 1000)")
        ap.add_argument("--nmpc-runs", type=int,
                        help="draws per surface for each 50 Hz controller (NMPC, NAME[est]; default 200)")
        ap.add_argument("--duration", type=float, help="simulated seconds per run (default 10; quick 5)")
        ap.add_argument("--seed", type=int, default=DEFAULT_ENTROPY, help="root entropy of the SeedSequence")
        ap.add_argument("--spread", action="append", metavar="NAME=PCT%%|NAME=LOW:HIGH", help="change one spread")

    def check(self, args: argparse.Namespace) -> None:
        try:
            self.campaign = settings_from_args(args)
        except (SpreadError, ValueError) as exc:
            raise InputError(str(exc)) from None

    def compute(self, ctx: Context) -> tuple[Any, ...]:
        runs, timings, stats = run_campaign(self.campaign, ctx.engine())
        self.details.update(stats)
        self.certified = None
        if CERTIFIED_CONTROLLER in self.campaign.controllers:
            with ctx.phase("certified set: coverage and replays", unit="run"):
                self.certified = certificate_check(self.campaign, runs, ctx.engine())
        if not self.campaign.recoverability:
            return runs, timings
        with ctx.phase("recoverable draws", unit="task"):
            classes, surrogates, rstats = classify_campaign(self.campaign, ctx.engine())
        self.details.update(rstats)
        return with_recoverability(runs, classes), timings, classes, surrogates

    def write(self, ctx: Context, results: tuple[Any, ...]) -> None:
        write_bundle(ctx.bundle, self.campaign, *results, certified=self.certified)

    def settings(self, args: argparse.Namespace, results: Any) -> dict[str, Any]:
        return self.campaign.as_dict()

    def summary(self, results: tuple[Any, Any]) -> list[str]:
        rows = summary_records(results[0])
        out = [f"{r['controller']} on {r['surface']}: stays up in {100 * r['success_rate']:.0f} % of {r['runs']} runs"
               for r in rows if r["controller"] in ("reaction_wheel", "robust_spread", "nmpc_rti",
                                                    "nmpc_rti[offset-free]")]
        cert = getattr(self, "certified", None)
        if cert is not None:
            rp = cert["replay"]
            out.append(f"robust_spread certified over rho = {cert['rho']:.3g} of the spread: covers "
                       f"{cert['covered_draws']} of {cert['draws']} draws; replays {rp.get('replayed_draws')}, "
                       f"falls {rp.get('falls')}")
        return out


def main(argv: list[str] | None = None) -> int:
    """``python -m study.robustness [--quick] [--runs N] ... [--scheduler ADDRESS]``; returns the exit code."""
    return run(Robustness(), argv)
