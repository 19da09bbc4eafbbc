"""The robustness report (issue 10), rendered from the bundle ``reports/out/robustness/`` alone.

Reads ``campaign.json`` (settings, spreads and their sources, notes),
``summary.json`` (success rates with Wilson intervals), ``sensitivity.json``
(logistic fits), ``estimator.json`` (the ``[est]`` entries against the bare
controllers, paired; optional, older bundles lack it), ``session.json``
(cluster, wall time) and ``runs.parquet`` (the distributions).  Every sentence
with a number is computed from those files.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from reports.common.bundle import read_json
from reports.common.pdf import Report
from reports.common.style import color, label, surface_label
from reports.common.text import num
from reports.common.text import pct as _pct

__all__ = ["render"]


def _success_table(rep: Report, summary: list[dict[str, Any]]) -> None:
    rows = []
    highlight = {}
    for k, r in enumerate(summary):
        rows.append(
            [
                label(r["controller"]),
                surface_label(r["surface"]),
                r["runs"],
                r["falls"],
                _pct(r["success_rate"]),
                f"{_pct(r['ci_low'])} - {_pct(r['ci_high'])}",
                r.get("recoverable_runs", "-"),
                _recoverable_cell(r),
                r.get("recovered", "-"),
                num(r.get("max_tilt_deg_median")),
                num(r.get("settling_time_s_median"), missing="none settled"),
                num(r.get("peak_drive_current_A_p95")),
                num(r.get("peak_rw_current_A_p95")),
            ]
        )
        if r["ci_high"] < 0.5:
            highlight[(k, 4)] = "#f4c7c3"
        elif r["ci_low"] > 0.95:
            highlight[(k, 4)] = "#d9ead3"
    rep.table(
        [
            "controller",
            "surface",
            "runs",
            "falls",
            "success",
            "95 % Wilson",
            "runs on recoverable draws",
            "success there (95 % Wilson)",
            "recovered",
            "max tilt median (deg)",
            "t_s median (s)",
            "drive A p95",
            "RW A p95",
        ],
        rows,
        caption="Success (not fallen) per controller and surface with 95 % Wilson intervals, over all runs and over "
        "the runs whose draw some admissible input can recover (the physical limit, see below); the outcome "
        "columns are over the runs that did not fall (t_s: 2 % settling time about the balance tilt, "
        "over the runs that settled).",
        col_widths=[1.4, 1.1, 0.5, 0.5, 0.7, 1.6, 0.9, 1.5, 0.8, 0.8, 0.8, 0.7, 0.6],
        highlight=highlight,
    )


def _recoverable_cell(r: dict[str, Any]) -> str:
    n = r.get("recoverable_runs")
    if not n:
        return "-"
    return (f"{_pct(r['recoverable_success_rate'])} ({num(100 * r['recoverable_ci_low'], 1)} - "
            f"{num(100 * r['recoverable_ci_high'], 1)})")


_METHOD_WORDS = {"ocp": "exact", "linear_surrogate": "screened by the linear model",
                 "ocp_failed": "solver failed (unclassified)"}
"""The verdicts' methods (recoverability.parquet) in words."""


def _recoverable_paragraph(rep: Report, campaign: dict[str, Any], summary: list[dict[str, Any]]) -> None:
    """What share of the draws any admissible input can recover, and each controller's rate over them."""
    info = campaign.get("recoverability")
    if not info:
        return
    shares = [
        f"{surface_label(c['surface'])} {c['recoverable']} of {c['draws']}"
        + (f" ({c['unclassified']} unclassified)" if c["unclassified"] else "")
        for c in info["by_surface"]
    ]
    methods = "; ".join(
        f"{surface_label(c['surface'])}: " + ", ".join(f"{_METHOD_WORDS.get(m, m)} {k}"
                                                     for m, k in c["by_method"].items())
        for c in info["by_surface"]
    )
    best: dict[str, dict[str, Any]] = {}
    for r in summary:
        if r.get("recoverable_runs") and (r["surface"] not in best or r["recoverable_success_rate"]
                                          > best[r["surface"]]["recoverable_success_rate"]):
            best[r["surface"]] = r
    rates = [
        f"on {surface_label(s)} {label(r['controller'])} stays up in {_pct(r['recoverable_success_rate'])} "
        f"({_pct(r['recoverable_ci_low'])} - {_pct(r['recoverable_ci_high'])}) of its runs on recoverable draws, "
        f"against {_pct(r['success_rate'])} of all its runs"
        for s, r in best.items()
    ]
    bad = [r for r in summary if r.get("unrecoverable_successes")]
    rep.paragraph(
        "<b>Against the physical limit.</b> A draw is recoverable if some admissible input (both actuators within "
        "their current limits, the push known in advance) brings its plant from its start to an upright equilibrium "
        "while the wheels keep contact, the no-slip floor's friction and the drive's no-load speed are respected "
        f"(the frontier optimal control problem on the draw). Recoverable draws: {'; '.join(shares)} "
        f"(by method: {methods}). "
        + ("Highest rate over recoverable draws: " + "; ".join(rates) + ". " if rates else "")
        + (
            "Runs that stayed up on a draw classified not recoverable: "
            + "; ".join(f"{label(r['controller'])} on {surface_label(r['surface'])} {r['unrecoverable_successes']}"
                        for r in bad)
            + " (a fall slower than the run, or a verdict to check)."
            if bad
            else "No run stayed up on a draw classified not recoverable."
        )
    )


def _distribution_figure(runs: pd.DataFrame, column: str, xlabel: str, log: bool = False) -> Any:
    import matplotlib.pyplot as plt

    surfaces = list(dict.fromkeys(runs["surface"]))
    controllers = list(dict.fromkeys(runs["controller"]))
    fig, axes = plt.subplots(1, len(surfaces), figsize=(10, 3.2), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, surf in zip(axes, surfaces, strict=True):
        sub = runs[(runs["surface"] == surf) & (~runs["fell"])]
        data, names = [], []
        for c in controllers:
            v = sub.loc[sub["controller"] == c, column].dropna().to_numpy()
            data.append(v if v.size else np.array([np.nan]))
            names.append(label(c))
        parts = ax.boxplot(
            [d[np.isfinite(d)] if np.isfinite(d).any() else [np.nan] for d in data],
            orientation="horizontal",
            patch_artist=True,
            showfliers=True,
            flierprops={"markersize": 2},
        )
        for patch, c in zip(parts["boxes"], controllers, strict=True):
            patch.set_facecolor(color(c))
            patch.set_alpha(0.6)
        ax.set_yticks(range(1, len(names) + 1), names, fontsize=7)
        ax.set_title(surface_label(surf), fontsize=9)
        ax.set_xlabel(xlabel, fontsize=8)
        if log:
            ax.set_xscale("log")
        ax.tick_params(labelsize=7)
    fig.tight_layout()
    return fig


def _sensitivity_section(rep: Report, sens: list[dict[str, Any]]) -> list[str]:
    findings: list[str] = []
    fitted = [s for s in sens if s.get("fitted")]
    rows = []
    for s in fitted:
        top = [c for c in s["coefficients"] if abs(c["z"]) >= 3.0][:4]
        desc = ", ".join(f"{c['parameter']} ({c['coef']:+.1f} +- {c['se']:.1f})" for c in top) or "none with |z| >= 3"
        rows.append([label(s["controller"]), surface_label(s["surface"]), s["falls"], s["runs"], desc])
        if top:
            findings.append(
                f"{label(s['controller'])} on {surface_label(s['surface'])}: "
                + ", ".join(
                    f"{c['parameter']} ({'more' if c['coef'] > 0 else 'fewer'} falls at the high end)" for c in top[:2]
                )
            )
    skipped = [s for s in sens if not s.get("fitted")]
    if rows:
        rep.table(
            ["controller", "surface", "falls", "runs", "drivers of the falls: coefficient +- s.e. (|z| >= 3)"],
            rows,
            caption="Logistic fit of the falls on the drawn quantities, each scaled to [-1, 1] over its spread: a "
            "coefficient is the change of the log-odds of a fall from the middle to the top of the range "
            "(positive: the high end falls more); |x| is the magnitude of a quantity spread about zero. "
            "At most four per cell, largest first.",
            col_widths=[1.4, 1.2, 0.6, 0.6, 5.2],
        )
    if skipped:
        rep.paragraph(
            "Not fitted (fewer than 5 falls or fewer than 5 non-falls, so nothing to separate): "
            + "; ".join(
                f"{label(s['controller'])} on {surface_label(s['surface'])} ({s['falls']}/{s['runs']} falls)"
                for s in skipped
            )
            + ".",
            small=True,
        )
    return findings


def _estimator_section(rep: Report, est: list[dict[str, Any]]) -> None:
    rep.heading("Behind the delay/offset estimator")
    rep.paragraph(
        "Each [est] entry is its controller behind the delay/offset estimator (twr.estimation.delay_offset: delay "
        "lines and a tilt-offset state, constant Kalman gain), designed like the controller before any draw: from "
        "Table 1's nominal plant on the nominal surface, for Section 5's datasheet IMU delay of one 50 Hz period, "
        "with the noise tuning of Section 5's sensor noise (DelayOffsetTuning.for_sensor). The draw's IMU delay is "
        "spread from 0 to 20 ms and rounded to 50 Hz periods, so it is 0 or 1 period: in the draws with 0 the "
        "estimator assumes a delay that is not there. The table pairs each [est] entry with its bare controller on "
        "the same draws (same plant, sensor errors, start, push and seed) and splits them by the draw's delay."
    )
    rows, highlight = [], {}
    for r in est:
        d = r["delay"]
        rows.append(
            [
                label(r["controller"]),
                surface_label(r["surface"]),
                "all" if d == "all" else f"{d} ({'as assumed' if d == 1 else 'assumed 1'})",
                r["pairs"],
                f"{label(r['bare'])} {r['bare_rate_hz']:g} Hz",
                f"{_pct(r['bare_success_rate'])} ({_pct(r['bare_ci_low'])} - {_pct(r['bare_ci_high'])})",
                f"{_pct(r['est_success_rate'])} ({_pct(r['est_ci_low'])} - {_pct(r['est_ci_high'])})",
                f"{r['only_bare_fell']} / {r['only_est_fell']}",
                "-" if r["mcnemar_p"] is None else f"{r['mcnemar_p']:.2g}",
            ]
        )
        if d == "all":
            for col in (5, 6):
                highlight[(len(rows) - 1, col)] = "#eeeeee"
    rep.table(
        ["entry", "surface", "IMU delay (periods)", "pairs", "bare controller", "bare success",
         "[est] success (50 Hz)", "only bare / only [est] fell", "McNemar p"],
        rows,
        caption="Success (not fallen) of each [est] entry and of its bare controller on the same draws, with 95 % "
        "Wilson intervals, over all draws and by the draw's IMU delay in 50 Hz periods (the estimator assumes 1). "
        "The discordant pairs and the exact McNemar p-value test whether the estimator changes the fall rate on "
        "the same draws. The bare reaction-wheel LQR runs at 1 kHz, its [est] entry at 50 Hz: a different loop.",
        col_widths=[1.4, 1.1, 1.0, 0.5, 1.4, 1.6, 1.6, 1.0, 0.9],
        highlight=highlight,
    )
    alls = [r for r in est if r["delay"] == "all"]
    if alls:
        rep.paragraph(
            "Over all draws: "
            + "; ".join(
                f"{label(r['controller'])} on {surface_label(r['surface'])} {_pct(r['est_success_rate'])} against "
                f"{_pct(r['bare_success_rate'])} bare"
                for r in alls
            )
            + "."
        )
    by = {(r["controller"], r["surface"], r["delay"]): r for r in est}
    split = []
    for r in alls:
        right, wrong = by.get((r["controller"], r["surface"], 1)), by.get((r["controller"], r["surface"], 0))
        if right and wrong:
            split.append(
                f"{label(r['controller'])} on {surface_label(r['surface'])}: {_pct(right['est_success_rate'])} "
                f"(bare {_pct(right['bare_success_rate'])}) with the assumed one-period delay, "
                f"{_pct(wrong['est_success_rate'])} (bare {_pct(wrong['bare_success_rate'])}) without a delay"
            )
    if split:
        rep.paragraph("By the draw's IMU delay:")
        rep.bullets(split)


def _certified_section(rep: Report, cert: dict[str, Any]) -> None:
    """The share of the draws the robust design's certificate covers, its replays, and every controller's success
    on the covered draws."""
    rep.heading("Where the robust design is certified")
    shares = cert["shares"]
    replay = cert.get("replay") or {}
    tol = cert.get("tolerance_factors") or {}
    rep.paragraph(
        f"The certificate of {label(cert['controller'])} holds over the campaign's plant tolerances scaled by "
        f"rho = {cert['rho']:.3g} about Table 1's values (the share the stored design is certified for; "
        + ", ".join(f"{k} {lo:.3g} to {hi:.3g}" for k, (lo, hi) in tol.items())
        + "), the whole ice sector and any COM offset and tilt bias. It covers "
        f"{cert['covered_draws']} of {cert['draws']} draws ({_pct(cert['covered_share'])}): "
        + "; ".join(f"{surface_label(s['surface'])}: {s['covered']} of {s['draws']} ({_pct(s['covered_share'])}; "
                    f"plant inside in {_pct(s['plant_inside_share'])}, start inside in "
                    f"{_pct(s.get('start_inside_share'))})" for s in shares)
        + ". " + cert["note"] + " Replays of the covered draws without noise, delay or push: "
        f"{replay.get('replayed_draws', 0)}, falls {replay.get('falls', 0)}"
        + (f", outside the model's validity {replay['outside_validity']}" if replay.get("outside_validity") else "")
        + "."
    )
    rows = [[label(r["controller"]), surface_label(r["surface"]), _pct(r["success_rate"]),
             f"{r['covered_runs']}", f"{_pct(r['covered_success_rate'])} ({_pct(r['covered_ci_low'])} - "
             f"{_pct(r['covered_ci_high'])})", f"{r['covered_without_push_runs']}",
             _pct(r["covered_without_push_success_rate"])] for r in cert["controllers"]]
    rep.table(["controller", "surface", "all draws", "covered runs", "success on covered", "covered, no push",
               "success"], rows, caption="Success on the covered draws (the same draws for every controller).")


def render(bundle_dir: Path) -> Report:
    """The report from the files of ``bundle_dir``."""
    bundle_dir = Path(bundle_dir)
    campaign = read_json(bundle_dir, "campaign.json")
    summary = read_json(bundle_dir, "summary.json")
    sens = read_json(bundle_dir, "sensitivity.json")
    session = read_json(bundle_dir, "session.json")
    runs = pd.read_parquet(bundle_dir / "runs.parquet")
    n_total = len(runs)
    quick = " (quick run for CI: short runs, few draws)" if campaign.get("quick") else ""
    rep = Report("Robustness campaign", f"{n_total} closed-loop runs over parameter, sensor and start spreads{quick}")

    rep.heading("What was run")
    counts = runs.groupby("controller", sort=False).size()
    rep.paragraph(
        f"Each of {len(counts)} controllers on {runs['surface'].nunique()} surfaces: "
        + ", ".join(f"{label(c)} {n} runs" for c, n in counts.items())
        + f". Every run lasts {num(campaign['duration_s'], 1, 's')}; the linear designs run at "
        f"{campaign['lqr_rate_hz']:g} Hz, the NMPC at {campaign['nmpc_rate_hz']:g} Hz (fewer NMPC runs: "
        f"{campaign['nmpc_runs']} draws per surface, because each NMPC run solves a QP every period in Python)."
    )
    notes = campaign.get("notes", {})
    rep.bullets([f"<b>{k}.</b> {v}" for k, v in notes.items()])
    ss = campaign["seed_sequence"]
    rep.paragraph(
        f"Draws: numpy.random.SeedSequence(entropy={ss['entropy']}), draw i from {ss['child']}; the runs "
        "are pure functions of (controller, surface, draw, seed), so the table is the same for any number "
        "of workers, any scheduler and any task order.",
        small=True,
    )

    rep.heading("Spreads")
    rep.table(
        ["quantity", "range", "source or reason"],
        [[s["name"], s["range"], s["source"]] for s in campaign["spreads"]],
        caption="Uniform spreads. Relative ranges are factors on Table 1's values (geared reading); K_t and "
        "K_f scale the drive and the RW constants together.",
        col_widths=[1.3, 1.4, 6.0],
    )

    rep.heading("Success rates")
    _success_table(rep, summary)
    _recoverable_paragraph(rep, campaign, summary)
    best = {}
    for r in summary:
        cur = best.get(r["surface"])
        if cur is None or r["success_rate"] > cur["success_rate"]:
            best[r["surface"]] = r
    rep.paragraph(
        "Highest success per surface: "
        + "; ".join(
            f"{surface_label(s)}: {label(r['controller'])} {_pct(r['success_rate'])} "
            f"({_pct(r['ci_low'])} - {_pct(r['ci_high'])})"
            for s, r in best.items()
        )
        + "."
    )

    est = read_json(bundle_dir, "estimator.json") if (bundle_dir / "estimator.json").exists() else []
    if est:
        _estimator_section(rep, est)

    if (bundle_dir / "certified.json").exists():
        _certified_section(rep, read_json(bundle_dir, "certified.json"))

    rep.heading("Distributions")
    rep.figure(
        _distribution_figure(runs, "max_tilt_deg", "max |tilt| (deg), runs that did not fall"),
        "Largest tilt of the runs that did not fall, per surface and controller.",
    )
    rep.figure(
        _distribution_figure(runs, "settling_time_s", "2 % settling time (s), runs that settled"),
        "Settling time (2 % band of the initial deviation, about the balance tilt) of the runs that settled.",
    )
    rep.figure(
        _distribution_figure(runs, "settling_time_5pct_s", "5 % settling time (s), runs that settled"),
        "Settling time with the 5 % band. The 2 % band is narrow against the slow approach of an offset body to its "
        "balance tilt and the IMU drift, so many 2 % settling times sit near the end of the run.",
    )
    unsettled = sum(r.get("not_settled", 0) for r in summary)
    upright = sum(r["runs"] - r["falls"] for r in summary)
    if upright:
        rep.paragraph(
            f"Of the {upright} runs that did not fall, {unsettled} never settled into the 2 % band and "
            f"{sum(r.get('not_settled_5pct', 0) for r in summary)} never into the 5 % band within the run.",
            small=True,
        )

    rep.heading("What drives the falls")
    rep.paragraph(
        "A logistic regression of the fall indicator on the drawn quantities, per controller and surface. "
        "Chosen over Sobol indices because the outcome is binary, the draws are plain Monte Carlo (they "
        "also give the success rates, which need independent draws), a logistic model is well determined "
        "by 10^3 runs per cell and gives the direction of each effect as well as its size and a Wald "
        "standard error. It is a first-order (additive log-odds) model: interactions are not resolved."
    )
    findings = _sensitivity_section(rep, sens)
    if findings:
        rep.bullets(findings)

    rep.heading("Computation")
    eng = session.get("engine") or {}
    det = session["details"]
    load = session["machine"]["load_average_after"]
    untimed = "a time not recorded"
    rep.paragraph(
        f"Dask cluster {'(local)' if eng.get('local_cluster') else 'at ' + str(eng.get('scheduler'))}: "
        f"{eng.get('workers')} workers, started in {num(eng.get('cluster_start_s'), 2, 's', missing=untimed)}; "
        f"{det.get('runs')} runs in "
        f"{det.get('tasks')} tasks took {num(det.get('campaign_wall_s'), 1, 's', missing=untimed)} "
        f"({num(det.get('runs_per_s'), 1, 'runs/s', missing='rate not recorded')}, compile or cache load included)"
        + (f"; load average {', '.join(f'{x:.2f}' for x in load)} on {session['machine']['cpu_count']} cores"
           if load else "")
        + ". Wall-clock figures are from this session only (session.json, timings.parquet).",
        small=True,
    )
    return rep
