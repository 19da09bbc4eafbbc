"""The NMPC study report, rendered from its bundle (``reports/out/mpc_study/``) alone, as a paper.

``render(bundle_dir) -> Report`` reads ``metrics.json``, ``timings.json``, ``basin.json``, ``sensor_ablation.json``,
``session.json``, ``series.npz`` and ``timings.npz`` (written by ``nox -s mpc_study``); it imports nothing from
``study/``.  Names and colours come from :mod:`reports.common.style`, figure helpers from
:mod:`reports.common.figures`, numbers in words from :mod:`reports.common.text`.

Page 1 holds the abstract (question, method, the findings with their numbers from the bundle, the caveats); then
the introduction, method, results, a discussion of the causes and, apart from the results, the real-time figures
of this run with the machine's load; the appendices hold every run, the optimal control problem, provenance and
how to reproduce.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from reports.common import style  # noqa: E402
from reports.common.bundle import read_json, read_series  # noqa: E402
from reports.common.figures import (  # noqa: E402
    Caption,
    Trace,
    apply_rc,
    coinciding_groups,
    draw_traces,
    legend_below,
    transient_end,
)
from reports.common.pdf import Report  # noqa: E402
from reports.common.style import label, reading_label, surface_label  # noqa: E402
from reports.common.text import NOT_SETTLED, and_list, num, violation_text  # noqa: E402

__all__ = ["render", "TARGETS", "Bundle", "RunView"]

SURFACES = ("no_slip", "ice", "frictionless")
"""The paper's three surfaces, in the order of every table."""
TARGETS = {"feedback_median_ms": 0.3, "feedback_max_ms": 1.0, "step_median_ms": 1.0, "step_p99_ms": 3.0,
           "tilt_vs_ipopt_deg": 0.1}
"""The real-time targets of the RTI at N = 50 on ice (the NMPC benchmark checks them too, with repeats)."""
PAPER_LQRS = ("baseline", "low_friction", "reaction_wheel")


# --------------------------------------------------------------------------- #
# The bundle                                                                   #
# --------------------------------------------------------------------------- #

@dataclass
class _Series:
    ch: dict[str, np.ndarray]

    @property
    def t(self) -> np.ndarray:
        return self.ch["t"]

    @property
    def theta_deg(self) -> np.ndarray:
        return np.degrees(self.ch["theta"])

    @property
    def omega(self) -> np.ndarray:
        return self.ch["omega"]

    def __getitem__(self, k: str) -> np.ndarray:
        return self.ch[k]


@dataclass
class RunView:
    """One run of the bundle: its ``metrics.json`` record, timings and (lazily) time series."""

    rec: dict[str, Any]
    timing: dict[str, Any]
    bundle: Bundle = field(repr=False)

    @property
    def controller(self) -> str:
        return self.rec["controller"]

    @property
    def surface(self) -> str:
        return self.rec["surface"]

    @property
    def part(self) -> str:
        return self.rec["part"]

    @property
    def fell(self) -> bool:
        return bool(self.rec["fell"])

    @property
    def series(self) -> _Series:
        return _Series(self.bundle.series[self.rec["run"]])


class Bundle:
    """The files of one ``mpc_study`` bundle."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.records: list[dict[str, Any]] = read_json(self.path, "metrics.json")
        self.timings: dict[str, dict[str, Any]] = read_json(self.path, "timings.json")
        self.basin: dict[str, Any] = read_json(self.path, "basin.json")
        self.session: dict[str, Any] = read_json(self.path, "session.json")
        abl = self.path / "sensor_ablation.json"  # written since the delay/offset estimator; older bundles lack it
        self.ablation: dict[str, Any] = read_json(self.path, abl.name) if abl.exists() else {}
        self.runs = [RunView(r, self.timings.get(r["run"], {}), self) for r in self.records]

    @cached_property
    def series(self) -> dict[str, dict[str, np.ndarray]]:
        return read_series(self.path / "series.npz")[0]

    @cached_property
    def step_times(self) -> dict[str, dict[str, np.ndarray]]:
        return read_series(self.path / "timings.npz")[0]

    def part(self, name: str) -> list[RunView]:
        return [r for r in self.runs if r.part == name]

    def get(self, part: str, controller: str, surface: str) -> RunView | None:
        for r in self.runs:
            if r.part == part and r.controller == controller and r.surface == surface:
                return r
        return None


# --------------------------------------------------------------------------- #
# Figures                                                                      #


# --------------------------------------------------------------------------- #
# Words                                                                        #
# --------------------------------------------------------------------------- #

def _surface(s: str) -> str:
    """A surface in this report's words (the ice is the curve of Eq. 2)."""
    return {"no_slip": "no-slip ground", "ice": "ice (Eq. 2)", "frictionless": "frictionless ground"}.get(
        s, surface_label(s))


def _s(v: float | None, missing: str = NOT_SETTLED) -> str:
    return num(v, 2, "s", missing=missing)


def _outcome(r: RunView) -> str:
    """A run's outcome in words: fell (when), settled (when) or stayed up without settling; invalid flagged."""
    rec = r.rec
    if rec["fell"]:
        text = f"fell at {num(rec['t_fall_s'], 2, 's')}"
    elif rec.get("settling_time_s") is None:
        text = "up, not settled"
    else:
        text = f"settled in {num(rec['settling_time_s'], 2, 's')}"
    if rec.get("physically_valid") is False:
        text += "; physically invalid (" + violation_text(rec.get("validity_violations") or []) + ")"
    return text


def _valid_run(r: RunView | None) -> bool:
    """A success counts only if the run did not fall and stayed within the model's validity."""
    return r is not None and not r.fell and r.rec.get("physically_valid") is not False


def _pct_change(new: float, ref: float) -> str:
    """``2.0 % lower``, ``1.3 % higher``; ``no lower`` where the difference is below 0.05 %."""
    d = 100.0 * (new - ref) / ref
    if abs(d) < 0.05:
        return "no lower (within 0.05 %)"
    return f"{num(abs(d), 1)} % {'lower' if d < 0 else 'higher'}"


def _cost_of(b: Bundle, part: str, name: str, s: str) -> float | None:
    r = b.get(part, name, s)
    return r.rec["closed_loop_cost"] if _valid_run(r) else None


def _gap(main: Sequence[RunView]) -> dict[str, float | None]:
    """Largest closed-loop tilt difference RTI vs IPOPT per surface (deg)."""
    out: dict[str, float | None] = {}
    for s in SURFACES:
        a = next((r for r in main if r.controller == "nmpc_rti" and r.surface == s), None)
        c = next((r for r in main if r.controller == "nmpc_ipopt" and r.surface == s), None)
        if a is None or c is None:
            out[s] = None
            continue
        n = min(len(a.series.t), len(c.series.t))
        out[s] = float(np.max(np.abs(a.series.theta_deg[:n] - c.series.theta_deg[:n])))
    return out


def _targets(timing: dict[str, Any], gap_ice: float | None) -> list[tuple[str, float | None, float, str]]:
    vals = {"feedback_median_ms": timing.get("feedback_ms_median"), "feedback_max_ms": timing.get("feedback_ms_max"),
            "step_median_ms": timing.get("solve_ms_median"), "step_p99_ms": timing.get("solve_ms_p99"),
            "tilt_vs_ipopt_deg": gap_ice}
    out = []
    for k, lim in TARGETS.items():
        v = vals[k]
        verdict = "not measured" if v is None else ("met" if v < lim else f"missed ({num(v / lim, 1)} times the limit)")
        out.append((k, v, lim, verdict))
    return out


_MEASURED = {"quiet": "alone, after the simulations", "parallel": "on a worker, beside other runs"}
"""How a run's wall-clock figures were taken (its timings record says)."""
_TARGET_WORDS = {"feedback_median_ms": "feedback time, median (ms)", "feedback_max_ms": "feedback time, largest (ms)",
                 "step_median_ms": "whole step, median (ms)", "step_p99_ms": "whole step, 99th percentile (ms)",
                 "tilt_vs_ipopt_deg": "largest tilt difference to converged IPOPT (deg)"}


def _rw_growing(r: RunView) -> bool:
    om = np.abs(r.series.omega)
    k = int(0.6 * (om.size - 1))
    return bool(om[-1] > 10.0 and om[-1] > 1.05 * om[k])


def _saturated(r: RunView, b: Bundle) -> float:
    """Share of control periods with either applied current at its Table 1 limit (5 A)."""
    lim = b.ablation.get("current_limits_a") or (5.0, 5.0)  # Table 1 (bundles before the ablation lack the key)
    u = np.column_stack([r.series["u_drive"], r.series["u_rw"]])[:-1]
    if u.shape[0] == 0:
        return 0.0
    return float(np.mean(np.any(np.abs(u) >= np.asarray(lim, float) * (1 - 1e-9), axis=1)))


def _ms_text(v: float | None) -> str:
    return num(v, 2 if v is not None and v < 10 else 0, "ms", missing="not measured")


def _load_text(machine: dict[str, Any]) -> str:
    before, after = machine.get("load_average_before") or [], machine.get("load_average_after") or []
    return (f"{num(machine.get('cpu_count'), missing='an unknown number of')} cores, one-minute load average "
            f"{num(before[0] if before else None, 1, missing='not recorded')} at the start of the session and "
            f"{num(after[0] if after else None, 1, missing='not recorded')} at its end")


# --------------------------------------------------------------------------- #
# Figures                                                                      #
# --------------------------------------------------------------------------- #

TILT_AXIS_DEG = (-6.0, 14.0)
"""Tilt axis of the comparison figure: the 10 deg start and the undershoot (a fall leaves it at the top)."""
GROUPS = (("the paper's LQRs and the robust gain", ("baseline", "low_friction", "reaction_wheel", "robust")),
          ("the NMPC, its reference and its LQR", ("reaction_wheel", "lqr_nmpc_cost", "nmpc_ipopt", "nmpc_rti")))
"""The two panels of each surface in the tilt figure (at most five curves a panel; the RW LQR in both)."""


def _traces(runs: Sequence[RunView], names: Sequence[str], s: str, signal: str = "theta") -> list[Trace]:
    out = []
    for n in names:
        r = next((x for x in runs if x.controller == n and x.surface == s), None)
        if r is None:
            continue
        y = r.series.theta_deg if signal == "theta" else r.series[signal]
        out.append(Trace.from_record(n, r.series.t, y, r.rec))
    return out


def _tilt_figure(runs: Sequence[RunView]) -> tuple[plt.Figure, float, float, list[Trace]]:
    """Tilt from 10 deg: one row per surface, two panels (the paper's designs; the NMPC and its references)."""
    apply_rc()
    surfaces = [s for s in SURFACES if any(r.surface == s for r in runs)]
    everything = [tr for s in surfaces for _, names in GROUPS for tr in _traces(runs, names, s)]
    window = transient_end(everything, band=0.02, atol=0.1, margin=0.3, minimum=0.5)
    duration = max(float(tr.t[-1]) for tr in everything)
    fig, axes = plt.subplots(len(surfaces), 2, figsize=(6.6, 1.9 * len(surfaces) + 0.9), sharex=True, sharey=True,
                             layout="constrained", squeeze=False)
    top = TILT_AXIS_DEG[1]
    for i, s in enumerate(surfaces):
        for j, (title, names) in enumerate(GROUPS):
            ax = axes[i, j]
            traces = _traces(runs, names, s)
            draw_traces(ax, traces, t_end=window, widest_first=True, mark_falls=False)
            for tr in traces:  # a fall leaves the axis at its top: the cross is drawn where it leaves
                out = np.flatnonzero(tr.y > top)
                if tr.fell and out.size:
                    ax.plot(tr.t[out[0]], top, "x", color=style.color(tr.name), ms=7, mew=2, clip_on=False)
            ax.axhline(0.0, color=style.REFERENCE_COLOR, lw=0.5)
            ax.set_xlim(0, window)
            ax.set_ylim(*TILT_AXIS_DEG)
            ax.set_title(f"{_surface(s)}: {title}", fontsize=7.5, loc="left")
            if j == 0:
                ax.set_ylabel("tilt (deg)")
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    names = list(dict.fromkeys(n for _, group in GROUPS for n in group if any(r.controller == n for r in runs)))
    handles = [Line2D([], [], **style.look(n).kwargs()) for n in names]
    fig.legend(handles, [label(n, capitalise=True) for n in names], loc="outside lower center", ncol=3)
    return fig, window, duration, everything


def _zoom_figure(runs: Sequence[RunView]) -> plt.Figure:
    """RTI minus IPOPT tilt, and the clipped LQR of the same cost minus IPOPT (the curves hide each other)."""
    apply_rc()
    fig, axes = plt.subplots(1, len(SURFACES), figsize=(6.6, 2.3), layout="constrained", sharey=False)
    for ax, s in zip(axes, SURFACES, strict=True):
        ref = next((r for r in runs if r.controller == "nmpc_ipopt" and r.surface == s), None)
        if ref is None:
            continue
        for name in ("nmpc_rti", "lqr_nmpc_cost"):
            r = next((x for x in runs if x.controller == name and x.surface == s), None)
            if r is None:
                continue
            n = min(len(r.series.t), len(ref.series.t))
            lk = style.look(name, label_text=f"{label(name, capitalise=True)} minus IPOPT")
            ax.plot(r.series.t[:n], r.series.theta_deg[:n] - ref.series.theta_deg[:n], **lk.kwargs())
        ax.set_title(_surface(s), fontsize=8)
        ax.set_xlabel("time (s)")
        ax.set_xlim(0, 0.6)
        ax.set_yscale("symlog", linthresh=1e-6)
    axes[0].set_ylabel("tilt difference (deg)")
    legend_below(fig, list(axes), ncol=2)
    return fig


def _inputs_figure(runs: Sequence[RunView], window: float) -> plt.Figure:
    """Drive and RW currents of the NMPC (RTI) and the RW LQR on each surface."""
    apply_rc()
    fig, axes = plt.subplots(2, len(SURFACES), figsize=(6.6, 3.6), sharex=True, sharey="row", layout="constrained")
    for j, s in enumerate(SURFACES):
        for name in ("reaction_wheel", "nmpc_rti"):
            r = next((x for x in runs if x.controller == name and x.surface == s), None)
            if r is None:
                continue
            sr, lk = r.series, style.look(name)
            axes[0, j].step(sr.t, sr["u_drive"], where="post", **lk.kwargs())
            axes[1, j].step(sr.t, sr["u_rw"], where="post", **lk.kwargs())
        axes[0, j].set_title(_surface(s), fontsize=8)
        axes[1, j].set_xlabel("time (s)")
        axes[1, j].set_xlim(0, window)
    axes[0, 0].set_ylabel("drive current (A)")
    axes[1, 0].set_ylabel("RW current (A)")
    legend_below(fig, list(axes.flat), ncol=2)
    return fig


def _sensor_figure(runs: Sequence[RunView], s: str) -> tuple[plt.Figure, list[Trace]]:
    """Tilt under the rig sensor on one surface: bare and behind the estimator."""
    apply_rc()
    names = [n for n in ("reaction_wheel", "nmpc_rti", "reaction_wheel[est]", "nmpc_rti[est]")
             if any(r.controller == n and r.surface == s for r in runs)]
    traces = _traces(runs, names, s)
    fig, ax = plt.subplots(figsize=(6.4, 2.6), layout="constrained")
    draw_traces(ax, traces, widest_first=False)
    ax.axhline(0.0, color=style.REFERENCE_COLOR, lw=0.5)
    ax.set_xlim(0, max(float(tr.t[-1]) for tr in traces))
    ax.set_xlabel("time (s), the whole run")
    ax.set_ylabel("true tilt (deg)")
    legend_below(fig, [ax], ncol=2)
    return fig, traces


def _cdf_figure(series: dict[str, np.ndarray]) -> plt.Figure:
    apply_rc()
    fig, ax = plt.subplots(figsize=(6.4, 2.6), layout="constrained")
    looks = {"RTI: feedback": style.look("nmpc_rti", label_text="NMPC (RTI): feedback only"),
             "RTI: whole step": style.look("nmpc_rti[faults]", label_text="NMPC (RTI): whole step"),
             "IPOPT": style.look("nmpc_ipopt", label_text="NMPC (IPOPT): whole step")}
    for name, ms in series.items():
        v = np.sort(np.asarray(ms))
        lk = looks[name]
        ax.step(v, np.arange(1, v.size + 1) / v.size, where="post", color=lk.color, lw=1.4, label=lk.label,
                ls="-" if name != "RTI: whole step" else "--")
    ax.axvline(20.0, color=style.REFERENCE_COLOR, lw=0.6, ls=":")
    ax.annotate("control period", (20.0, 0.05), xytext=(3, 0), textcoords="offset points", fontsize=7)
    ax.set_xscale("log")
    ax.set_xlabel("wall time per control step (ms)")
    ax.set_ylabel("fraction of steps")
    legend_below(fig, [ax], ncol=3)
    return fig


def _basin_figure(basin: dict[str, Any]) -> plt.Figure:
    apply_rc()
    surfaces = sorted({s for d in basin["tilt_deg"].values() for s in d},
                      key=lambda s: SURFACES.index(s) if s in SURFACES else 9)
    fig, axes = plt.subplots(1, len(surfaces), figsize=(3.6 * len(surfaces), 2.6), squeeze=False,
                             layout="constrained")
    rates = basin["rates_deg_s"]
    names = list(basin["tilt_deg"])
    for ax, s in zip(axes[0], surfaces, strict=True):
        for i, name in enumerate(names):
            by_s = basin["tilt_deg"][name]
            if s not in by_s:
                continue
            v = [np.nan if x is None else x for x in by_s[s]]
            lk = style.look(name, linewidth=2.6 - 0.7 * i)
            ax.plot(rates, v, **lk.kwargs(marker="os^"[i % 3], markevery=1, ms=7 - 1.5 * i, mfc="white"))
        ax.set_title(_surface(s), fontsize=8)
        ax.set_xlabel("initial tilt rate (deg/s)")
    axes[0, 0].set_ylabel("largest recovered tilt (deg)")
    legend_below(fig, list(axes[0]), ncol=3)
    return fig


_CASE_LABEL = {"ideal": "ideal sensor", "noise": "noise only", "bias": "1 deg bias only", "delay": "delay only",
               "full": "the full sensor"}


def _cell(r: dict[str, Any]) -> str:
    if r["fell"]:
        return f"fell at {num(r['t_fall_s'], 2, 's')}"
    return f"up, {num(100 * r['saturated_fraction'], 0)} % at a limit"


def _sensor_cause(rep: Report, b: Bundle) -> None:
    """The ablation table, the delayed-loop radii and a sentence per mechanism, from ``sensor_ablation.json``."""
    ab = b.ablation
    if not ab.get("runs"):
        return
    runs, cases = ab["runs"], list(ab["cases"])
    rows = []
    keys = sorted({(r["controller"], r["estimator"], r["surface"]) for r in runs},
                  key=lambda k: (k[1], k[0], SURFACES.index(k[2]) if k[2] in SURFACES else 9))
    for c, est, s in keys:
        cells = {r["case"]: r for r in runs if (r["controller"], r["estimator"], r["surface"]) == (c, est, s)}
        rows.append([label(c + ("[est]" if est else ""), capitalise=True), _surface(s)]
                    + [_cell(cells[k]) if k in cells else "not run" for k in cases])
    rep.paragraph("<b>Which error of the sensor matters: an ablation.</b> Each error of the rig sensor alone, "
                  f"with the same seed ({ab['seed']}), {num(ab['duration_s'], 0, 's')} from "
                  f"{num(ab['initial_tilt_deg'], 0)} deg (Table {len(rep.tables) + 1}; 'up, X % at a limit': stayed "
                  "up with X % of the control periods at a current limit; the 10 deg start alone saturates a few).")
    rep.table(["controller", "surface"] + [_CASE_LABEL.get(k, k) for k in cases], rows,
              caption="Sensor ablation. Noise: white noise on every channel; bias: the constant 1 deg tilt error; "
                      "delay: one control period on tilt and tilt rate; the full sensor: all of them and the drift.")
    rad = ab.get("spectral_radius", {})
    rrows = []
    for s, by in rad.items():
        for g, v in by.items():
            rrows.append([label(g, capitalise=True), _surface(s), num(v["ideal"], 4), num(v["delay"], 3),
                          num(v["delay_estimator"], 4), num(v["estimator_error"], 3)])
    if rrows:
        rep.table(["gain", "surface", "no delay", "one-period delay", "delay and estimator", "estimator error"], rrows,
                  caption="Spectral radius of the linear 50 Hz loop near upright without current limits (above 1: "
                          "unstable). The NMPC is represented by its terminal LQR, which it equals near upright "
                          "with no limit active; modes no feedback changes are left out.")
    bare = [r for r in runs if not r["estimator"]]
    comp = [r for r in runs if r["estimator"]]

    def by(rs: list[dict[str, Any]], case: str) -> list[dict[str, Any]]:
        return [r for r in rs if r["case"] == case]

    def sat(rs: list[dict[str, Any]]) -> str:
        v = [100 * r["saturated_fraction"] for r in rs]
        return f"{num(min(v), 0)} to {num(max(v), 0)} %" if v else "not run"

    def falls(rs: list[dict[str, Any]]) -> str:
        return and_list([f"{label(r['controller'])} on {_surface(r['surface'])}" for r in rs if r["fell"]],
                        empty="none")

    sentences = [f"Noise alone changes nothing that matters: falls: {falls(by(bare, 'noise'))}; at a current limit "
                 f"{sat(by(bare, 'noise'))} of the periods, against {sat(by(bare, 'ideal'))} with the ideal sensor."]
    if rad:
        d = [v["delay"] for by_s in rad.values() for v in by_s.values()]
        i = [v["ideal"] for by_s in rad.values() for v in by_s.values()]
        e = [v["delay_estimator"] for by_s in rad.values() for v in by_s.values()]
        sentences.append(f"The delay alone makes the linear loop unstable (radius {num(min(d), 2)} to {num(max(d), 2)} "
                         f"against at most {num(max(i), 4)} without it, for both gains; {num(max(e), 4)} with the "
                         f"estimator); the current limits hold the growing oscillation in a limit cycle: at a limit "
                         f"{sat(by(bare, 'delay'))} of the periods; falls: {falls(by(bare, 'delay'))}.")
    sentences.append(f"The 1 deg bias alone: falls: {falls(by(bare, 'bias'))}. The NMPC has no integral action, and "
                     "its small wheel-speed weights give a tilt offset a steady state with wheel and RW speeds and a "
                     "drive current beyond the limits, so it drifts towards them.")
    sentences.append(f"All together: falls: {falls(by(bare, 'full'))}. Behind the estimator: falls: {falls(comp)} "
                     f"over all cases, at a limit {sat(by(comp, 'full'))} of the periods with the full sensor.")
    rep.bullets(sentences)


# --------------------------------------------------------------------------- #
# The findings, read from the bundle                                           #
# --------------------------------------------------------------------------- #

@dataclass(frozen=True)
class _Findings:
    """The numbers page 1 states, computed once from the bundle."""

    rti_up: list[str]
    rti_settle: dict[str, float | None]
    cost: dict[str, float | None]
    """Closed-loop cost on ice of the RTI, the clipped LQR of its cost, the RW LQR at 50 Hz and at 1 kHz."""
    paper_falls: list[str]
    basin_margin_rw: float | None
    basin_margin_lqr: float | None
    basin_tol: float | None


def _findings(b: Bundle) -> _Findings:
    rti = [r for r in b.part("main") if r.controller == "nmpc_rti"]
    cost = {"rti": _cost_of(b, "main", "nmpc_rti", "ice"), "lqr": _cost_of(b, "main", "lqr_nmpc_cost", "ice"),
            "rw50": _cost_of(b, "main", "reaction_wheel", "ice"),
            "rw1k": _cost_of(b, "lqr_1khz", "reaction_wheel", "ice")}
    falls = [f"{label(r.controller)} on {_surface(r.surface)}" for r in b.part("main")
             if r.fell and r.controller in PAPER_LQRS]
    bt = b.basin.get("tilt_deg", {})

    def margin(other: str) -> float | None:
        if "nmpc_rti" not in bt or other not in bt:
            return None
        d = [v - u for s, vals in bt["nmpc_rti"].items() for v, u in zip(vals, bt[other].get(s, []), strict=False)
             if v is not None and u is not None]
        return max(d) if d else None

    return _Findings([r.surface for r in rti if _valid_run(r)],
                     {r.surface: r.rec.get("settling_time_s") for r in rti}, cost, falls,
                     margin("reaction_wheel"), margin("lqr_nmpc_cost"), b.basin.get("tol_deg"))


def _sensor_summary(b: Bundle) -> str:
    sens = b.part("sensor")
    if not sens:
        return ""
    bare = [r for r in sens if r.controller in ("nmpc_rti", "reaction_wheel")]
    est = [r for r in sens if r.controller.endswith("[est]")]
    fell = [f"{label(r.controller)} on {_surface(r.surface)}" for r in bare if r.fell]
    unsettled = [r for r in bare if not r.fell and r.rec.get("settling_time_s") is None]
    settled = [r for r in est if _valid_run(r) and r.rec.get("settling_time_s") is not None]
    ts = [r.rec["settling_time_s"] for r in settled]
    text = ("With the sensor of the paper's test rig (delay, bias, noise), "
            + ("the bare NMPC and RW LQR stay up without settling in "
               f"{len(unsettled)} of {len(bare)} runs" if unsettled else "")
            + (f" and {len(fell)} falls" if fell else "")
            + (f"; behind a delay/offset estimator {len(settled)} of {len(est)} settle" if settled and ts else "")
            + ".")
    return text


RW_AT_REST_RAD_S = 1.0
"""An RW speed below this at the end of a run counts as at rest (Table 1's RW turns at tens of rad/s in a recovery)."""


def _spinning(b: Bundle) -> list[str]:
    """Where the NMPC (RTI) ends its run with the RW still turning while the RW LQR's is at rest (from the series)."""
    out = []
    for s in SURFACES:
        n, r = b.get("main", "nmpc_rti", s), b.get("main", "reaction_wheel", s)
        if not (_valid_run(n) and _valid_run(r)):
            continue
        wn, wr = abs(float(n.series.omega[-1])), abs(float(r.series.omega[-1]))
        if wn >= RW_AT_REST_RAD_S > wr:
            out.append(f"on {_surface(s)} the NMPC's RW still turns at {num(wn, 0)} rad/s after "
                       f"{num(float(n.series.t[-1]), 0, 's')}, the RW LQR's at {num(wr, 1)} rad/s")
    return out


def _paper_model(b: Bundle) -> bool:
    """Whether every run used the paper's plant model (two-sided contact, currents as demanded; the records say)."""
    return bool(b.runs) and all(r.rec.get("contact_model") == "two_sided" and r.rec.get("drive_model") ==
                                "current_demand" for r in b.runs)


def _abstract(b: Bundle, f: _Findings, st: dict[str, Any], reading: str) -> str:
    parts = [
        "Does nonlinear model predictive control (NMPC) at the robot's 50 Hz balance it better than the paper's "
        f"LQR designs? On the reference plant (the {reading} of Table 1) we simulate a real-time NMPC, an LQR of "
        f"its cost and the paper's LQRs from {num(st['initial_tilt_deg'], 0)} deg on no-slip, ice and frictionless "
        "ground, with model error, solver faults, sensor errors and initial tilt rates.",
    ]
    if f.rti_up:
        ts = [v for v in f.rti_settle.values() if v is not None]
        parts.append(f"The NMPC recovers on {len(f.rti_up)} of {len(SURFACES)} surfaces"
                     + (f", settling in {num(min(ts), 2)} to {num(max(ts), 2)} s" if ts else "")
                     + (f", where the paper's {and_list(sorted({n.split(' on ')[0] for n in f.paper_falls}))} fall "
                        "on " + and_list(sorted({n.split(' on ')[1] for n in f.paper_falls})) if f.paper_falls
                        else "")
                     + ".")
    spin = _spinning(b)
    if spin:
        parts.append("But a settled tilt is not rest: " + and_list(spin) + ".")
    c = f.cost
    if c["rti"] is not None and c["rw50"] is not None:
        s = f"On ice its closed-loop cost is {_pct_change(c['rti'], c['rw50'])} than the RW LQR's at 50 Hz"
        if c["lqr"] is not None:
            s += f" and only {_pct_change(c['rti'], c['lqr'])} than an LQR of its own cost"
        if c["rw1k"] is not None and c["rw1k"] < c["rti"]:
            s += (f"; the paper's RW LQR at 1 kHz does better than the NMPC ({num(c['rw1k'], 1)} against "
                  f"{num(c['rti'], 1)})")
        parts.append(s + ".")
    if f.basin_margin_rw is not None:
        parts.append(f"It recovers from no larger a tilt than the RW LQR (to {num(f.basin_tol, 1)} deg)."
                     if f.basin_margin_rw <= (f.basin_tol or 0) else
                     f"It recovers from initial tilts up to {num(f.basin_margin_rw, 1)} deg larger than the RW "
                     "LQR.")
    parts.append(_sensor_summary(b))
    motors = ", the paper's contact and motor model (no back electromotive force or speed limit)"
    parts.append("Caveats: runs of " + num(st["duration_s"], 0, "s") + (" (quick)" if st["quick"] else "")
                 + ", nominal parameters" + (motors if _paper_model(b) else "") + ".")
    return " ".join(p for p in parts if p)


# --------------------------------------------------------------------------- #
# The report                                                                   #
# --------------------------------------------------------------------------- #

def render(bundle_dir: Path) -> Report:
    """The NMPC study report from the bundle in ``bundle_dir``."""
    b = Bundle(Path(bundle_dir))
    ses = b.session
    st = ses["settings"]
    mpc = st["mpc"]
    main = b.part("main")
    gap = _gap(main)
    machine = ses.get("machine", {})
    reading = reading_label(st.get("interpretation", "geared"))
    f = _findings(b)
    rti_ice = b.get("main", "nmpc_rti", "ice")

    rep = Report("A real-time NMPC against the paper's LQRs on low-traction ground",
                 f"Reference plant: the {reading} of Table 1; control at 50 Hz; "
                 f"{'quick run (the continuous-integration setting)' if st['quick'] else 'full run'}")
    rep.abstract(_abstract(b, f, st, reading))

    # -- 1 introduction -------------------------------------------------------------------------
    rep.section("Introduction")
    rep.paragraph(
        "The paper balances a two-wheeled robot with a reaction wheel (RW) by three LQR designs, one per surface: "
        "no slip, the ice-like friction curve of Eq. 2 and frictionless ground. An NMPC optimises the same kind of "
        "cost over a horizon on a nonlinear model with the friction law, respects the current limits exactly and "
        "can bound the RW speed and the slip, which an LQR cannot. We ask whether that buys anything at the "
        "robot's 50 Hz: a lower cost, faster settling, larger recoverable tilts, robustness to model error, "
        "solver faults and the sensor of the paper's test rig (its Section 5); and whether it runs in real time.")
    rep.paragraph(
        f"All runs use the reference plant of the studies beyond the paper, the {reading} of Table 1, with "
        "nominal parameters. The Monte Carlo campaign over parameter and sensor spreads is a separate study.")

    # -- 2 method -------------------------------------------------------------------------------
    rep.section("Method")
    rep.subsection("The controller")
    rep.paragraph(
        f"Multiple shooting over N = {mpc['horizon']} intervals of the {num(1e3 * mpc['dt'], 0)} ms control period "
        "on the plant model with the friction law of the design surface (the no-slip model on no-slip ground), "
        f"integrated by CasADi's fixed-step RK4 with {mpc['substeps']} steps per interval and the currents held; "
        "hard bounds of 5 A on both currents. The stage cost weights the tilt, tilt rate, wheel speed, RW speed, "
        "slip speed and both currents (Appendix B); the terminal cost is the cost-to-go of the discrete-time LQR "
        "of the same stage cost on the model linearised upright. The clipped LQR of that cost is simulated as a "
        "controller too: it shows what the optimisation adds to its own linear part.")
    rep.paragraph(
        "Two solvers: IPOPT to convergence (the reference) and the real-time iteration (RTI): one Gauss-Newton "
        "sequential-quadratic-programming step per sample, split into a <i>feedback</i> phase, from the "
        "measurement to the command (one quadratic program (QP) in the inputs, solved by DAQP), and a "
        "<i>preparation</i> phase after the command (shift, linearise and condense along the last plan). A failed "
        "or late solve never reaches the motors: the controller flies the rest of its last plan, then the "
        "terminal LQR; every command is clipped to the limits.")
    rep.subsection("The runs")
    rep.paragraph(
        f"Every run starts at rest from {num(st['initial_tilt_deg'], 0)} deg and lasts "
        f"{num(st['duration_s'], 0, 's')}. The controllers: the paper's three LQRs, the robust LMI gain (a state "
        "feedback designed by LMIs for every traction at once), the clipped LQR of the NMPC's cost, and the NMPC "
        f"with either solver. They run at {num(st['control_rate_hz'], 0)} Hz, the plant is "
        "integrated by the same simulator for every controller. The paper's LQRs are also run at 1 kHz. A run "
        "counts as a success only if it does not fall and stays within the model's validity (the wheels keep "
        "contact and the friction needed stays below the ground's); the motors' speed limit is not part of these "
        "checks." + (" The plant is the paper's model: the contact force may pull the wheels to the ground (a "
                     "negative normal force is flagged as invalid, not prevented) and the demanded currents flow, "
                     "with no limit from the motors' back electromotive force." if _paper_model(b) else "")
        + " The settling time is the time after which the tilt stays within 2 % of the initial tilt of upright; the "
        "closed-loop cost is the NMPC's stage cost summed along the run, the same for every controller.")
    rep.paragraph(
        "The variations: the NMPC designed on one surface's friction and run on another (model error); horizons "
        "of " + and_list([str(n) for n in st.get("horizons", [])]) + " with and without the terminal cost; "
        f"seeded solver faults ({num(100 * st['faults']['p_failure'], 0)} % of the steps fail and "
        f"{num(100 * st['faults']['p_late'], 0)} % are late, seed {st['faults']['seed']}) and IPOPT with no "
        "iteration at all; soft bounds on the RW speed and the slip; the sensor model of the paper's test rig, "
        f"the <i>rig sensor</i> (seed {st.get('sensor_seed')}), bare and behind a delay/offset estimator, and an "
        "ablation of its errors one at a time; and the largest recovered initial tilt for each initial tilt rate, "
        "found by bisection to "
        f"{num(st['basin']['tol_deg'], 1)} deg (recovered: up and within "
        f"{num(st['basin']['recovered_within_deg'], 0)} deg of upright after {num(st['basin']['duration_s'], 0, 's')}"
        ").")

    # -- 3 results ------------------------------------------------------------------------------
    rep.section("Results")
    rep.subsection("From 10 deg on the three surfaces")
    rows, hl = [], {}
    order = ("baseline", "low_friction", "reaction_wheel", "robust", "lqr_nmpc_cost", "nmpc_ipopt", "nmpc_rti")
    for name in order:
        row = [label(name, capitalise=True)]
        for s in SURFACES:
            r = b.get("main", name, s)
            row.append("not run" if r is None else _outcome(r))
            if r is not None and not _valid_run(r):
                hl[(len(rows), len(row) - 1)] = "#f4cccc"
        r_ice = b.get("main", name, "ice")
        row.append(num(r_ice.rec["closed_loop_cost"], 1) if _valid_run(r_ice) else "fell")
        rows.append(row)
    rep.table(["controller"] + [_surface(s) for s in SURFACES] + ["cost on ice"], rows, highlight=hl,
              caption=f"Outcome of each controller from {num(st['initial_tilt_deg'], 0)} deg at 50 Hz (red: fell or "
                      "physically invalid, never a success), and the closed-loop cost on ice (lower is better).",
              col_widths=[1.6, 1.2, 1.2, 1.2, 0.8])
    if main:
        fig, window, duration, traces = _tilt_figure(main)
        cap = Caption("Tilt from 10 deg on each surface; left: the paper's LQRs and the robust gain, right: the NMPC "
                      "(RTI), its converged IPOPT reference and the clipped LQR of its cost, with the RW LQR in both "
                      "columns for comparison")
        cap.see(_settle_compare(b))
        cap.window(window, duration, False).falls([tr for tr in traces if tr.fell]).invalid(traces)
        cap.note(_coincide_words(main, window))
        cap.note(_paper_coincide_words(b, main))
        rep.figure(fig, cap.text())
        rep.figure(_zoom_figure(main),
                   Caption("The differences behind the coinciding curves: the tilt of the RTI and of the clipped "
                           "LQR minus that of the converged IPOPT solution (a logarithmic scale around zero)")
                   .see("the RTI stays within " + and_list([f"{num(v, spec='.1e')} deg on {_surface(s_)}"
                                                            for s_, v in gap.items() if v is not None])
                        + " of the converged solution; the clipped LQR differs by up to "
                        + num(_lqr_gap(main), spec=".2g") + " deg").text())
        rep.figure(_inputs_figure(main, window),
                   Caption("Demanded currents of the NMPC (RTI) and the RW LQR").see(_limit_words(main))
                   .window(window, duration, False).text())
        spin = _spinning(b)
        if spin:
            rep.paragraph("The tilt settles, the robot does not come to rest: " + and_list(spin) + " (Figure 3: "
                          "the NMPC keeps a steady RW current). The discussion gives the cause.")

    rep.subsection("The cost of the comparison")
    rows = []
    for name in ("reaction_wheel", "lqr_nmpc_cost", "nmpc_ipopt", "nmpc_rti"):
        row = [label(name, capitalise=True)]
        for s in SURFACES:
            c = _cost_of(b, "main", name, s)
            row.append(num(c, 1, missing="fell"))
        rows.append(row)
    fast = b.part("lqr_1khz")
    for name in PAPER_LQRS:
        if b.get("lqr_1khz", name, "ice") is None or name != "reaction_wheel":
            continue
        rows.append([label(name, capitalise=True) + " at 1 kHz"]
                    + [num(_cost_of(b, "lqr_1khz", name, s), 1, missing="fell") for s in SURFACES])
    rep.table(["controller"] + [_surface(s) for s in SURFACES], rows,
              caption="Closed-loop cost (the NMPC's stage cost along the run; lower is better). The NMPC minimises "
                      "this cost, so it should win at 50 Hz; at 1 kHz the paper's RW LQR is compared at its own rate.",
              col_widths=[2.0, 1.0, 1.0, 1.0])
    rep.paragraph(_cost_words(b))

    mism = b.part("mismatch")
    if mism:
        rep.subsection("Model error")
        models = []
        for r in mism:
            if r.rec["model_surface"] not in models:
                models.append(r.rec["model_surface"])
        rows, hl = [], {}
        for m in models:
            row = [label(f"nmpc_rti[{m}]", capitalise=True)]
            for s in SURFACES:
                r = b.get("mismatch", f"nmpc_rti[{m}]", s)
                if r is None:
                    row.append("not run")
                    continue
                extra = "" if r.fell else f", cost {num(r.rec['closed_loop_cost'], 1)}"
                extra += "; RW speed still growing" if (not r.fell and _rw_growing(r)) else ""
                row.append(_outcome(r) + extra)
                if not _valid_run(r):
                    hl[(len(rows), len(row) - 1)] = "#f4cccc"
            rows.append(row)
        rep.table(["NMPC designed with"] + [f"run on {_surface(s)}" for s in SURFACES], rows, highlight=hl,
                  caption="The NMPC designed with one friction model and run on each surface (the smoothed-Coulomb "
                          "ice has the ice curve's sliding level and never more traction beyond its peak).",
                  col_widths=[1.6, 1.3, 1.3, 1.3])
        n_ok = sum(_valid_run(r) for r in mism)
        growing = [r for r in mism if not r.fell and _rw_growing(r)]
        rep.paragraph(f"{n_ok} of {len(mism)} runs of this table recover; the cost changes by at most "
                      + num(_max_rel_cost_change(b, mism), 1, "%") + " against the NMPC designed on the surface it "
                      "runs on: from a 10 deg start the friction law matters little for the tilt."
                      + (f" In {len(growing)} of them the RW speed is still growing at the end of the "
                         f"{num(b.session['settings']['duration_s'], 0, 's')} run (" + and_list(
                             [f"{label(r.controller)} on {_surface(r.surface)}" for r in growing])
                         + "): the model's wrong friction leaves a steady RW acceleration, which a longer run would "
                         "have to show bounded." if growing else ""))

    hor = b.part("horizon")
    if hor:
        rep.subsection("Horizon and terminal cost")
        rows = []
        for r in sorted(hor, key=lambda r: (r.rec["method"], r.rec.get("terminal", "lqr"), r.rec["horizon"])):
            rows.append([("IPOPT" if r.rec["method"] == "ipopt" else "RTI"),
                         "LQR cost-to-go" if r.rec.get("terminal", "lqr") == "lqr" else "none",
                         str(r.rec["horizon"]), _outcome(r), num(r.rec["overshoot_deg"], 3, "deg", missing="fell"),
                         num(r.rec["closed_loop_cost"], 3) if not r.fell else "fell"])
        rep.table(["solver", "terminal cost", "horizon N", "outcome", "overshoot", "cost"], rows,
                  caption="Horizon sweep on ice (computation times: in the section on real-time figures).",
                  col_widths=[0.8, 1.2, 0.8, 1.6, 1.0, 1.0])
        costs = [r.rec["closed_loop_cost"] for r in hor if not r.fell]
        if costs:
            rep.paragraph(f"Across the sweep the closed-loop cost varies by "
                          f"{num(100.0 * (max(costs) - min(costs)) / min(costs), 3, '%')} and "
                          f"{sum(r.fell for r in hor)} runs fall"
                          + (f": even N = {min(r.rec['horizon'] for r in hor)} is as good as the longest horizon, "
                             "so the horizon buys nothing on this task." if (max(costs) - min(costs)) / min(costs)
                             < 1e-3 else "."))

    fail = b.part("failures")
    if fail:
        rep.subsection("Solver faults")
        rows = []
        for r in fail:
            e = r.rec
            rows.append([label(r.controller, capitalise=True), _outcome(r), f"{e['steps']}",
                         f"{e['solver_failures']} ({e['injected_failures']} injected)",
                         f"{e['late_discards']} ({e['injected_late']} injected)",
                         f"{e['fallback_shift_steps']} / {e['fallback_lqr_steps']}"])
        rep.table(["controller", "outcome", "steps", "failed solves", "late solutions",
                   "steps on the last plan / on the LQR"], rows,
                  caption="Ice. With no solver iteration every step falls back to the terminal LQR; the injected "
                          "faults discard the solver's result (seeded).", col_widths=[2.2, 1.2, 0.6, 1.1, 1.1, 1.3])
        genuine = [r for r in b.runs if r.rec.get("steps") and r.part != "failures"]
        rep.paragraph(("Both fallbacks keep the robot up. " if all(_valid_run(r) for r in fail) else
                       "Not every fallback keeps the robot up (the table). ")
                      + f"In the other {len(genuine)} NMPC runs "
                      f"{sum(r.rec['solver_failures'] for r in genuine)} solves failed by themselves and "
                      f"{sum(r.rec['fallback_steps'] for r in genuine)} steps used a fallback.")

    cons = b.part("constraints")
    if cons:
        rep.subsection("Bounds an LQR cannot respect")
        rows = []
        for r in [b.get("main", n, "ice") for n in ("reaction_wheel", "lqr_nmpc_cost", "nmpc_rti")] + cons:
            if r is None:
                continue
            sr = r.series
            bounds = r.rec.get("soft_bounds") or {}
            rows.append([label(r.controller, capitalise=True),
                         num(float(np.max(np.abs(sr.omega))), 1), num(float(np.max(np.abs(sr["v_r"]))), 3),
                         _outcome(r), num(r.rec["closed_loop_cost"], 1) if not r.fell else "fell",
                         "none" if not bounds else and_list([_bound_words(k, v) for k, v in bounds.items()])])
        rep.table(["controller", "largest RW speed (rad/s)", "largest slip (m/s)", "outcome", "cost on ice",
                   "soft bounds"], rows,
                  caption="Ice, 10 deg: soft bounds on the predicted RW speed and slip over the horizon (one slack "
                          "per bound); largest values over the simulated run.", col_widths=[2.2, 0.9, 0.9, 1.2, 0.8,
                                                                                             1.4])
        rep.paragraph(_bound_verdicts(cons))

    sens = b.part("sensor")
    if sens:
        rep.subsection("The rig sensor")
        rows, hl = [], {}
        names = []
        for r in sens:
            if r.controller not in names:
                names.append(r.controller)
        for name in names:
            row = [label(name, capitalise=True)]
            for s in SURFACES:
                r = b.get("sensor", name, s)
                if r is None:
                    row.append("not run")
                    continue
                row.append(_outcome(r) + ("" if r.fell else f", {num(100 * _saturated(r, b), 0)} % at a limit"))
                if not _valid_run(r):
                    hl[(len(rows), len(row) - 1)] = "#f4cccc"
            rows.append(row)
        rep.table(["controller"] + [_surface(s) for s in SURFACES], rows, highlight=hl,
                  caption="With the rig sensor (tilt bias, drift, noise, a one-period delay of tilt and tilt "
                          "rate), bare and behind the delay/offset estimator; the share of control periods with a "
                          "current at its limit. Red: fell or physically invalid.", col_widths=[2.2, 1.3, 1.3, 1.3])
        s_fig = "frictionless" if any(r.surface == "frictionless" for r in sens) else sens[0].surface
        fig, traces = _sensor_figure(sens, s_fig)
        rep.figure(fig, Caption(f"True tilt with the rig sensor on {_surface(s_fig)}, the whole run")
                   .see(_sensor_see(b, sens)).falls(traces).invalid(traces).text())
        _sensor_cause(rep, b)

    if b.basin.get("tilt_deg"):
        rep.subsection("Largest recoverable tilt")
        rates = b.basin["rates_deg_s"]
        rows = []
        for name, by_s in b.basin["tilt_deg"].items():
            for s, vals in by_s.items():
                rows.append([label(name, capitalise=True), _surface(s)]
                            + [num(v, 1, missing="not even upright") for v in vals])
        rep.table(["controller", "surface"] + [f"from {num(r, 0)} deg/s" for r in rates], rows,
                  caption="Largest recovered initial tilt (deg) for each initial tilt rate (bisection to "
                          f"{num(b.basin['tol_deg'], 1)} deg).")
        bt = b.basin["tilt_deg"]
        same = len({json.dumps(v, sort_keys=True) for v in bt.values()}) == 1 and len(bt) > 1
        cap = Caption("Largest recovered initial tilt against the initial tilt rate")
        if same:
            cap.note(f"The curves of the {and_list([label(n) for n in bt])} coincide exactly (the same tilts at the "
                     "bisection's resolution), so the widest is drawn first; the likely cause is given in the "
                     "discussion")
        else:
            cap.see("the differences between the controllers are at most a few bisection steps")
        rep.figure(_basin_figure(b.basin), cap.text())

    if fast:
        rep.subsection("The paper's LQRs at 1 kHz and at 50 Hz")
        rows = []
        for n in PAPER_LQRS:
            for s in SURFACES:
                a, c = b.get("lqr_1khz", n, s), b.get("main", n, s)
                if a is None or c is None:
                    continue
                rows.append([label(n, capitalise=True), _surface(s), _outcome(a), _outcome(c)])
        rep.table(["controller", "surface", "at 1 kHz", "at 50 Hz"], rows,
                  caption="The paper's LQRs at the paper's rate and at the robot's 50 Hz.", col_widths=[1.6, 1.3, 1.6,
                                                                                                        1.6])
        rep.paragraph(_rate_words(b))

    # -- 4 discussion (causes) ---------------------------------------------------------------------
    rep.section("Discussion")
    for p in _discussion(b, f):
        rep.paragraph(p)

    # -- 5 real-time figures, apart from the results ---------------------------------------------
    rep.section("Real-time figures (one run, a shared machine)")
    rep.paragraph(
        "These are wall-clock times of this session: each timed run was run again alone in the session's own "
        f"process after the simulations (the last column says where each was measured), on {_load_text(machine)}. "
        "Other jobs on the machine lengthen them, the tails "
        "most; the benchmark of the NMPC repeats the measurement on a quiet machine and reports the spread. They "
        "are no result of the study.")
    if rti_ice is not None and rti_ice.timing.get("feedback_ms_median") is not None:
        t = rti_ice.timing
        rows = [[_TARGET_WORDS[k], num(v, spec=".2g" if k == "tilt_vs_ipopt_deg" else ".3g", missing="not measured"),
                 num(lim, spec="g"), verdict] for k, v, lim, verdict in _targets(t, gap.get("ice"))]
        rep.table(["measure (RTI, ice, N = 50)", "this run", "target", "verdict"], rows,
                  caption=f"The run named 'NMPC (RTI) on ice, N = {mpc['horizon']}' of the comparison above: its "
                          f"{num(rti_ice.rec.get('steps') or 0)} control steps. Deadline misses (a step longer than "
                          f"the 20 ms period): {num(t.get('deadline_misses'), missing='not recorded')}.",
                  col_widths=[2.4, 0.9, 0.7, 1.6])
    rows = []
    for r in b.runs:
        t = r.timing
        if t.get("feedback_ms_median") is None or r.rec.get("method") not in ("rti", "ipopt"):
            continue
        if r.part not in ("main", "horizon", "constraints"):
            continue
        rows.append([label(r.controller, capitalise=True), _surface(r.surface), _ms_text(t["feedback_ms_median"]),
                     _ms_text(t["solve_ms_median"]), _ms_text(t.get("solve_ms_p99")), _ms_text(t["solve_ms_max"]),
                     _MEASURED.get(t.get("measured"), "not recorded")])
    if rows:
        rep.table(["run", "surface", "feedback, median", "whole step, median", "whole step, 99th percentile",
                   "whole step, largest", "measured"], rows,
                  caption="Wall time per control step of each NMPC run (this session; IPOPT's feedback is its "
                          "whole solve).", col_widths=[2.2, 1.0, 0.8, 0.8, 0.9, 0.8, 1.2])
    series = {}
    for name, r, key in (("RTI: feedback", rti_ice, "info_feedback_ms"), ("RTI: whole step", rti_ice, "info_solve_ms"),
                         ("IPOPT", b.get("main", "nmpc_ipopt", "ice"), "info_solve_ms")):
        if r is None or r.rec["run"] not in b.step_times or key not in b.step_times[r.rec["run"]]:
            continue
        series[name] = b.step_times[r.rec["run"]][key]
    if series:
        words = {"RTI: feedback": "the RTI's feedback", "RTI: whole step": "the RTI's whole step",
                 "IPOPT": "the converged IPOPT solve"}
        within = and_list([f"{words[k]} in {num(100 * float(np.mean(np.asarray(v) <= 1e3 * mpc['dt'])), 0)} % of "
                           "the steps" for k, v in series.items()])
        rep.figure(_cdf_figure(series), Caption("Distribution of the wall time per control step on ice, N = "
                                                f"{mpc['horizon']}, in this session").see(
            f"within the {num(1e3 * mpc['dt'], 0)} ms control period (dotted): {within}").text())

    # -- 6 conclusion ------------------------------------------------------------------------------
    rep.section("Conclusion")
    rep.paragraph(_conclusion(b, f))

    # -- appendices --------------------------------------------------------------------------------
    rep.appendices()
    _appendix_runs(rep, b)
    _appendix_problem(rep, mpc)
    _appendix_provenance(rep, b)
    _appendix_reproduce(rep)
    return rep


# --------------------------------------------------------------------------- #
# Paragraphs                                                                   #
# --------------------------------------------------------------------------- #

def _settle_compare(b: Bundle) -> str:
    """The settling of the NMPC against the RW LQR, and the paper's falls, for the tilt figure's caption."""
    rti = [b.get("main", "nmpc_rti", s) for s in SURFACES]
    rw = [b.get("main", "reaction_wheel", s) for s in SURFACES]
    ts_rti = [r.rec["settling_time_s"] for r in rti if _valid_run(r) and r.rec["settling_time_s"] is not None]
    ts_rw = [r.rec["settling_time_s"] for r in rw if _valid_run(r) and r.rec["settling_time_s"] is not None]
    out = []
    if ts_rti and ts_rw:
        out.append(f"the NMPC settles in {num(min(ts_rti), 2)} to {num(max(ts_rti), 2)} s, the RW LQR in "
                   f"{num(min(ts_rw), 2)} to {num(max(ts_rw), 2)} s")
    fell = sorted({label(r.controller) for r in b.part("main") if r.fell})
    if fell:
        out.append(f"the {and_list(fell)} fall on " + and_list(sorted({_surface(r.surface) for r in b.part("main")
                                                                       if r.fell})))
    return "; ".join(out) or "every controller settles"


def _coincide_words(main: Sequence[RunView], window: float) -> str:
    """Which curves of the right-hand panels lie on top of each other on every surface, and why."""
    pairs: dict[tuple[str, ...], list[float]] = {}
    for s in SURFACES:
        traces = _traces(main, GROUPS[1][1], s)
        for g in coinciding_groups(traces, tol=0.05, t_max=window):
            pairs.setdefault(tuple(sorted(g.names)), []).append(g.max_diff)
    if not pairs:
        return ""
    why = {("nmpc_ipopt", "nmpc_rti"): "one real-time iteration per step reaches the converged solution",
           ("lqr_nmpc_cost", "nmpc_ipopt", "nmpc_rti"): "near upright the NMPC is the LQR of its cost, and the "
                                                         "limits are active for only a few steps"}
    out = []
    for names, diffs in pairs.items():
        out.append(f"The tilts of the {and_list([label(n) for n in names])} coincide (within "
                   f"{num(max(diffs), spec='.2g')} deg on {len(diffs)} of {len(SURFACES)} surfaces)"
                   + (f": {why[names]}" if names in why else "") + "; the widest curve is drawn first, so one "
                   "hides the other (Figure 2 shows the differences).")
    return " ".join(out)


def _paper_coincide_words(b: Bundle, main: Sequence[RunView]) -> str:
    """Paper LQRs whose runs coincide (the same cost to 1e-9): named, with the reason if both hold the drive limit."""
    out = []
    for s in SURFACES:
        runs = [r for r in main if r.controller in PAPER_LQRS and r.surface == s]
        for i, a in enumerate(runs):
            for c in runs[i + 1:]:
                ca, cc = a.rec["closed_loop_cost"], c.rec["closed_loop_cost"]
                if a.fell and c.fell and ca is not None and cc is not None and abs(ca - cc) <= 1e-9 * abs(ca):
                    held = all(_share_at_limit(r, "u_drive") >= 0.99 for r in (a, c))
                    out.append(f"on {_surface(s)} the {label(a.controller)} and the {label(c.controller)} coincide "
                               "until they fall" + (": both hold the drive current at its limit all the way, so the "
                                                    "same input gives the same fall" if held else ""))
    return ("The curves of the paper's LQRs that lie on top of each other: " + "; ".join(out) + ".") if out else ""


def _share_at_limit(r: RunView, channel: str, limit: float = 5.0) -> float:
    u = np.abs(np.asarray(r.series[channel]))[:-1]
    return float(np.mean(u >= limit * (1 - 1e-9))) if u.size else 0.0


def _lqr_gap(main: Sequence[RunView]) -> float | None:
    d = []
    for s in SURFACES:
        a = next((r for r in main if r.controller == "lqr_nmpc_cost" and r.surface == s), None)
        c = next((r for r in main if r.controller == "nmpc_ipopt" and r.surface == s), None)
        if a is not None and c is not None:
            n = min(len(a.series.t), len(c.series.t))
            d.append(float(np.max(np.abs(a.series.theta_deg[:n] - c.series.theta_deg[:n]))))
    return max(d) if d else None


def _last_at_limit(r: RunView, channel: str, limit: float = 5.0) -> float | None:
    """The last time (s) a current of the run is at its limit (``None``: never)."""
    u = np.abs(np.asarray(r.series[channel]))
    at = np.flatnonzero(u >= limit * (1 - 1e-9))
    return float(r.series.t[at[-1]]) if at.size else None


def _limit_words(main: Sequence[RunView]) -> str:
    parts = []
    for name in ("reaction_wheel", "nmpc_rti"):
        ends = []
        for s in SURFACES:
            r = next((x for x in main if x.controller == name and x.surface == s), None)
            if r is None:
                continue
            t = [v for v in (_last_at_limit(r, "u_drive"), _last_at_limit(r, "u_rw")) if v is not None]
            ends.append(max(t) if t else None)
        known = [e for e in ends if e is not None]
        if known:
            parts.append(f"the {label(name)} holds a current at its 5 A limit until {num(min(known), 2)} to "
                         f"{num(max(known), 2)} s")
    return (and_list(parts) + "; after that both are linear feedbacks") if parts else "no current reaches its limit"


def _sensor_see(b: Bundle, sens: Sequence[RunView]) -> str:
    """What the sensor figure shows, from the share of periods at a current limit, bare and behind the estimator."""
    bare = [100 * _saturated(r, b) for r in sens if not r.controller.endswith("[est]") and not r.fell]
    est = [100 * _saturated(r, b) for r in sens if r.controller.endswith("[est]") and not r.fell]
    if not bare or not est:
        return "the bare loops against the loops behind the estimator"
    return (f"the bare loops that stay up spend {num(min(bare), 0)} to {num(max(bare), 0)} % of the periods at a "
            f"current limit, oscillating instead of settling; behind the estimator {num(min(est), 0)} to "
            f"{num(max(est), 0)} % (over the three surfaces; the start from 10 deg alone saturates a few)")


def _cost_words(b: Bundle) -> str:
    parts = []
    for s in SURFACES:
        rti, lqr, rw = (_cost_of(b, "main", n, s) for n in ("nmpc_rti", "lqr_nmpc_cost", "reaction_wheel"))
        rw1k = _cost_of(b, "lqr_1khz", "reaction_wheel", s)
        if rti is None or rw is None:
            continue
        t = (f"on {_surface(s)} the NMPC's cost is {_pct_change(rti, rw)} than the RW LQR's at 50 Hz"
             + (f" and {_pct_change(rti, lqr)} than its own LQR's" if lqr is not None else ""))
        if rw1k is not None:
            t += (f"; the RW LQR at 1 kHz has a {'lower' if rw1k < rti else 'higher'} cost than the NMPC at 50 Hz "
                  f"({num(rw1k, 1)} against {num(rti, 1)})")
        parts.append(t)
    if not parts:
        return ""
    text = "; ".join(parts)
    text = text[:1].upper() + text[1:] + "."
    words = _share_words(b)
    if words:
        text += " " + words + "."
    return text


def _lqr_share(b: Bundle) -> dict[str, float]:
    """Per surface: the part of the NMPC's cost gain over the RW LQR at 50 Hz that the clipped LQR of its cost has."""
    out = {}
    for s in SURFACES:
        rti, lqr, rw = (_cost_of(b, "main", n, s) for n in ("nmpc_rti", "lqr_nmpc_cost", "reaction_wheel"))
        if None not in (rti, lqr, rw) and rw > rti:
            out[s] = (rw - lqr) / (rw - rti)
    return out


def _share_words(b: Bundle) -> str:
    share = _lqr_share(b)
    if not share:
        return ""
    return ("Of the NMPC's cost gain over the RW LQR at 50 Hz, the clipped LQR of its cost already has "
            + and_list([f"{num(100 * v, 0)} % on {_surface(s)}" for s, v in share.items()]) + ": the rest is what "
            "the optimisation adds")


def _max_rel_cost_change(b: Bundle, mism: Sequence[RunView]) -> float | None:
    d = []
    for r in mism:
        ref = _cost_of(b, "main", "nmpc_rti", r.surface)
        if ref is not None and not r.fell:
            d.append(100.0 * abs(r.rec["closed_loop_cost"] - ref) / ref)
    return max(d) if d else None


def _bound_words(k: str, v: dict[str, Any]) -> str:
    what, unit = {"omega": ("RW speed", "rad/s"), "slip": ("slip", "m/s"), "v_r": ("slip", "m/s")}.get(k, (k, ""))
    return f"{what} at most {num(v['limit'], spec='g')} {unit}".strip()


def _bound_verdicts(cons: Sequence[RunView]) -> str:
    verdicts = []
    for r in cons:
        sr = r.series
        for k, v in (r.rec.get("soft_bounds") or {}).items():
            peak = float(np.max(np.abs(sr.omega if k == "omega" else sr["v_r"])))
            holds = peak <= 1.001 * v["limit"]
            verdicts.append(f"for the {label(r.controller)}, the {_bound_words(k, v)} bound "
                            + ("holds" if holds else "is exceeded") + f" (largest value {num(peak, spec='.3g')})")
    settled = [r for r in cons if r.rec.get("settling_time_s") is None and not r.fell]
    text = "On the simulated plant, " + "; ".join(verdicts) + ". "
    if settled:
        ratio = [r.rec["closed_loop_cost"] / ref for r in settled
                 if (ref := _cost_of(r.bundle, "main", "nmpc_rti", r.surface)) is not None]
        text += ("Bounding the slip as well costs the settling: the robot stays up but does not settle within the "
                 "run" + (f" (its cost is {num(max(ratio), 1)} times the unbounded one)" if ratio else "")
                 + ", because the slip of the first interval is set "
                 "by the first move and one slack for the whole horizon gives the optimiser no reason to bring the "
                 "later slip below that first violation. ")
    return text + "An LQR can only respect such a bound by retuning its weights for one initial condition."


def _rate_words(b: Bundle) -> str:
    flips, diffs = [], []
    for n in PAPER_LQRS:
        for s in SURFACES:
            a, c = b.get("lqr_1khz", n, s), b.get("main", n, s)
            if a is None or c is None:
                continue
            if a.fell != c.fell:
                flips.append(f"{label(n)} on {_surface(s)}")
            elif a.rec["settling_time_s"] is not None and c.rec["settling_time_s"] is not None:
                diffs.append((abs(a.rec["settling_time_s"] - c.rec["settling_time_s"]), n, s))
    out = []
    if diffs:
        d, n, s = max(diffs)
        out.append(f"The largest change in settling time between 1 kHz and 50 Hz is {num(d, 2, 's')} ({label(n)} on "
                   f"{_surface(s)}).")
    out.append("No LQR changes between falling and recovering with the rate." if not flips
               else "Falls and recoveries that change with the rate: " + and_list(flips) + ".")
    return " ".join(out)


def _discussion(b: Bundle, f: _Findings) -> list[str]:
    out = []
    falls = [r for r in b.part("main") if r.fell and r.controller in PAPER_LQRS]
    drive_only = {"baseline", "low_friction"}  # the paper's LQRs that command the drive wheels only (Sec. 3)
    if falls and all(r.controller in drive_only and r.surface != "no_slip" for r in falls):
        names = and_list(sorted({label(r.controller) for r in falls}))
        out.append(
            f"<b>Why the {names} fall.</b> They command only the drive wheels, which on ice and frictionless ground "
            "cannot push the robot under its body (there is little or no traction): the drive torque then only acts "
            "between the wheels and the body, against the wheels' small inertia, and at the current limit it does "
            f"not stop a 10 deg fall; the tilt runs away within {num(max(r.rec['t_fall_s'] for r in falls), 2, 's')}. "
            "The RW LQR and every design with the reaction wheel recover, because the RW torque acts on the body "
            "whatever the traction.")
    elif falls:
        out.append("<b>Falls of the paper's LQRs.</b> " + and_list(
            [f"the {label(r.controller)} on {_surface(r.surface)} at {num(r.rec['t_fall_s'], 2, 's')}" for r in falls])
            + "; see the tables for each run.")
    spin = _spinning(b)
    if spin:
        w = b.session["settings"]["mpc"]["weights"]
        lqr_end = [abs(float(r.series.omega[-1])) for r in b.part("main") if r.controller == "lqr_nmpc_cost"
                   and r.surface == "frictionless" and _valid_run(r)]
        out.append(
            "<b>Why the NMPC leaves the RW spinning.</b> Its stage cost weights the RW speed "
            f"{num(w['omega'], spec='g')} per (rad/s)<sup>2</sup> and the wheel speed {num(w['phi_dot'], spec='g')}, "
            f"against {num(w['theta'], spec='g')} per rad<sup>2</sup> for the tilt: once upright, a spinning RW "
            "costs almost nothing, so the NMPC has no reason to hurry it to rest."
            + (f" The clipped LQR of the same cost ends at {num(lqr_end[0], 0)} rad/s too: the cost, not the "
               "optimisation, decides." if lqr_end else "")
            + " The paper's RW LQR, tuned with its own weights, brings the RW to rest within the run. A longer run "
            "would show whether the NMPC's RW comes to rest or reaches the motor's speed limit, which these runs do "
            "not check.")
    c = f.cost
    if c["rti"] is not None and c["lqr"] is not None:
        small = abs(c["rti"] - c["lqr"]) / c["lqr"] < 0.05
        text = (("<b>Why the NMPC barely beats its own LQR.</b> " if small else
                 "<b>What the optimisation adds to its own LQR.</b> ")
                + "Near upright and with no limit active the NMPC is the LQR of its cost (its terminal cost is that "
                "LQR's cost-to-go), so the optimisation can only win while a current limit is active; from rest at "
                "10 deg that is the first few steps (Figure 3). " + (_share_words(b) + "." if _share_words(b) else ""))
        if c["rw1k"] is not None and c["rw50"] is not None:
            text += (f" For the paper's RW LQR itself, sampling at 1 kHz instead of 50 Hz makes the cost on ice "
                     f"{_pct_change(c['rw1k'], c['rw50'])}, while the NMPC at 50 Hz is "
                     f"{_pct_change(c['rti'], c['rw50'])} than it: on this task the sample rate matters "
                     + ("more than the optimisation." if abs(c["rw1k"] - c["rw50"]) > abs(c["rti"] - c["rw50"]) else
                        "less than the optimisation."))
        out.append(text)
    if f.basin_margin_rw is not None:
        out.append(
            "<b>Why the recoverable tilt hardly depends on the controller.</b> "
            + ("The NMPC, its LQR and the RW LQR recover from exactly the same largest tilts at every initial rate. "
               if f.basin_margin_rw is not None and f.basin_margin_rw <= 0 else
               "The largest recoverable tilts differ by at most a bisection step. ")
            + "The likely cause: near the largest recoverable tilt both currents sit at their limits for most of "
            "the recovery, where every loop applies the same input, so the limits, not the gain or the optimiser, "
            "decide. The currents of these runs are not saved, so this is an explanation, not a measurement.")
    if b.part("sensor"):
        rad = b.ablation.get("spectral_radius", {})
        d = [v["delay"] for by_s in rad.values() for v in by_s.values()]
        out.append(
            "<b>Why the rig sensor hurts both controllers.</b> The one-period delay of the tilt and tilt "
            "rate alone makes the linear 50 Hz loop unstable"
            + (f" (the spectral radius of the upright loop grows from below 1 to {num(min(d), 2)} to "
               f"{num(max(d), 2)})" if d else "")
            + "; the current limits turn the growing oscillation into a limit cycle at the limits, which is what "
            "'stays up without settling' means in the tables. The 1 deg bias adds a steady state the NMPC, which "
            "has no integral action, cannot reach. The delay/offset estimator predicts over the delay and estimates "
            "the offset, and removes both causes; without it, both controllers spend most of the run at the current "
            "limits.")
    return out


def _conclusion(b: Bundle, f: _Findings) -> str:
    parts = []
    c = f.cost
    pairs = [(b.get("main", "nmpc_rti", s), b.get("main", "reaction_wheel", s)) for s in SURFACES]
    pairs = [(x, y) for x, y in pairs if _valid_run(x) and _valid_run(y)]
    faster = pairs and all((x.rec["settling_time_s"] or np.inf) < (y.rec["settling_time_s"] or np.inf)
                           for x, y in pairs)
    lower = pairs and all(x.rec["overshoot_deg"] < y.rec["overshoot_deg"] for x, y in pairs)
    if f.rti_up:
        parts.append(f"At 50 Hz the NMPC recovers from {num(b.session['settings']['initial_tilt_deg'], 0)} deg on "
                     f"{len(f.rti_up)} of {len(SURFACES)} surfaces"
                     + (", settling faster" if faster else "") + (" and with less overshoot" if lower else "")
                     + (" than the paper's RW LQR at the same rate" if faster or lower else "") + ".")
    if c["rti"] is not None and c["lqr"] is not None:
        hor = [r.rec["closed_loop_cost"] for r in b.part("horizon") if not r.fell]
        flat = bool(hor) and (max(hor) - min(hor)) / min(hor) < 1e-3
        no_basin = f.basin_margin_lqr is not None and f.basin_margin_lqr <= (f.basin_tol or 0)
        parts.append(f"It is {_pct_change(c['rti'], c['lqr'])} in cost than an LQR of its own cost on ice"
                     + (", recovers from no larger tilts than that LQR" if no_basin else "")
                     + (" and gains nothing from a longer horizon" if flat else "") + ".")
    rti_ice = b.get("main", "nmpc_rti", "ice")
    if rti_ice is not None and rti_ice.timing.get("deadline_misses") is not None and rti_ice.rec.get("steps"):
        steps, miss = rti_ice.rec["steps"], rti_ice.timing["deadline_misses"]
        parts.append(f"In this session's run on ice at N = {b.session['settings']['mpc']['horizon']} (a shared "
                     f"machine, {_load_text(b.session.get('machine', {}))}), {steps - miss} of its {steps} steps "
                     "finished within the control period; the sub-millisecond targets are for the benchmark to decide.")
    parts.append("Its real advantages are the bounds it can respect and its fallbacks under solver faults; its real "
                 "weakness is the same as the RW LQR's: the sensor's delay and bias, which need the estimator.")
    parts.append("Not covered here: parameter spreads, the motors' speed limit and long runs.")
    return " ".join(parts)


# --------------------------------------------------------------------------- #
# Appendices                                                                   #
# --------------------------------------------------------------------------- #

_PART_WORDS = {"main": "comparison", "mismatch": "model error", "horizon": "horizon", "failures": "solver faults",
               "constraints": "bounds", "sensor": "rig sensor", "lqr_1khz": "LQR at 1 kHz"}


def _appendix_runs(rep: Report, b: Bundle) -> None:
    rep.section("Every run")
    rows = []
    for r in b.runs:
        e = r.rec
        rows.append([_PART_WORDS.get(r.part, r.part.replace("_", " ")), label(r.controller, capitalise=True),
                     _surface(r.surface), _outcome(r), num(e.get("overshoot_deg"), 2, missing="fell"),
                     num(e.get("closed_loop_cost"), 2), num(e.get("peak_rw_current_A"), 2),
                     num(e.get("min_normal_force_N"), 0), num(e.get("max_friction_utilisation"), 2)])
    rep.table(["part", "controller", "surface", "outcome", "overshoot (deg)", "cost", "peak RW current (A)",
               "least normal force (N)", "friction used (share)"], rows,
              caption="Every run of the bundle with its physical-validity figures (least normal force of the "
                      "wheels on the ground; largest share of the available friction used).",
              col_widths=[0.9, 2.0, 1.0, 1.6, 0.7, 0.7, 0.7, 0.7, 0.7])
    ab = b.ablation
    if ab.get("runs"):
        rep.paragraph("The ablation runs and the bisection of the largest recoverable tilt record whether a run fell, "
                      "not its physical validity.", small=True)


def _appendix_problem(rep: Report, mpc: dict[str, Any]) -> None:
    w = mpc["weights"]
    rep.section("The optimal control problem")
    rep.code(
        "min   sum_k dt (y_k' W y_k + u_k' R u_k) + x_N' P x_N,   y = (tilt, tilt rate, wheel rate, RW speed, slip)\n"
        "s.t.  x_0 = measured state,  x_(k+1) = F(x_k, u_k) (RK4),  |drive current| <= 5 A,  |RW current| <= 5 A\n"
        "P:    discrete-time LQR cost-to-go of the same stage cost on the model linearised upright")
    rows = [["tilt", num(w["theta"], spec="g"), "1/rad^2"], ["tilt rate", num(w["theta_dot"], spec="g"),
                                                               "1/(rad/s)^2"],
            ["wheel rate", num(w["phi_dot"], spec="g"), "1/(rad/s)^2"], ["RW speed", num(w["omega"], spec="g"),
                                                                          "1/(rad/s)^2"],
            ["slip speed", num(w["slip"], spec="g"), "1/(m/s)^2"], ["drive current", num(w["u_drive"], spec="g"),
                                                                     "1/A^2"],
            ["RW current", num(w["u_rw"], spec="g"), "1/A^2"]]
    rep.table(["weighted quantity", "weight", "per"], rows,
              caption=f"Stage weights (the stage cost is multiplied by the {num(1e3 * mpc['dt'], 0)} ms period); "
                      f"horizon N = {mpc['horizon']}.", col_widths=[1.5, 1.0, 1.0])


def _appendix_provenance(rep: Report, b: Bundle) -> None:
    ses = b.session
    prov = ses.get("provenance", {})
    st = ses["settings"]
    rep.section("Provenance")
    rep.paragraph(
        f"Commit {prov.get('git_commit', 'not recorded')}; Python {prov.get('python', 'not recorded')}; "
        + ", ".join(f"{k} {v}" for k, v in (prov.get("versions") or {}).items() if v)
        + f". Seeds: solver faults {st['faults']['seed']}, sensor {st.get('sensor_seed')}. Machine: "
        f"{_load_text(ses.get('machine', {}))}; the whole session took {num(ses.get('wall_s'), 0, 's')} of wall "
        "clock. The result files hold no wall-clock figure (the timings are kept in their own files), so the same "
        "study on the same machine gives the same result files.", small=True)


def _appendix_reproduce(rep: Report) -> None:
    rep.section("How to reproduce")
    rep.paragraph(
        "nox -s mpc_study runs the study, writes its bundle (metrics.json, timings.json, series.npz, timings.npz, "
        "basin.json, sensor_ablation.json, session.json) and renders this report; --quick is the "
        "continuous-integration setting (python -m study.mpc_study --quick --out DIR). nox -s report -- mpc_study "
        "renders the report again from the saved bundle without simulating. nox -s bench_mpc measures the "
        "real-time figures with repeats.")
