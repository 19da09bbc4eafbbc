"""The traction study report, rendered from its bundle (``reports/out/traction_study/``) alone, as a paper.

``render(bundle_dir) -> Report`` reads ``metrics.json``, ``checks.json``, ``series.npz``, ``session.json`` and,
where present, ``ideal_feedback.json``, ``campaign.json`` and ``campaign_summary.json`` (written by
``nox -s traction_study``); it imports nothing from ``study/``.  It computes nothing but what it plots and the
comparisons it prints (counts, differences and a stopping distance from saved numbers).

Page 1 holds the abstract (question, method, the findings with their numbers, the main caveat) and the
comparison of the traction-aware controller with the paper's reaction-wheel LQR and the best fixed controller,
per scenario kind; then the method (with the completion rule per kind), the results, a discussion of the causes
and a conclusion.  The appendices hold every run, the campaign in full, the sensor in the loop, the friction
estimate, the NMPC variants, the schedule's certificates, numerics and provenance, and how to reproduce.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from reports.common import style  # noqa: E402
from reports.common.bundle import read_json, read_series  # noqa: E402
from reports.common.figures import Caption, Trace, apply_rc, draw_traces, legend_below, mark_invalid_patch  # noqa: E402
from reports.common.pdf import Report  # noqa: E402
from reports.common.text import and_list, num, violation_text  # noqa: E402

__all__ = ["render", "Bundle", "scenario_label", "KIND_WORDS", "FIXED", "AWARE"]

FIXED: tuple[str, ...] = ("baseline", "low_friction", "reaction_wheel", "robust")
"""The fixed controllers (one gain each); the best of them per kind and metric is the comparison."""
AWARE = "traction_aware"
RW = "reaction_wheel"
NMPC_EST = "nmpc_rti[estimated model]"
NMPC_ICE = "nmpc_rti[ice model]"
KINDS: tuple[str, ...] = ("drive", "stop", "hold", "push")
KIND_WORDS: dict[str, str] = {
    "drive": "drive (a speed command that ends moving)",
    "stop": "stop (drive, then stop at a commanded point)",
    "hold": "hold (no command: stay where it starts)",
    "push": "push (a push while holding or cruising)",
}
"""Each scenario kind in words (method section)."""
SCENARIO_WORDS: dict[str, str] = {
    "strip_drive_stop": "drive and stop on the strip course",
    "strip_drive_stop_sensors": "drive and stop, sensor errors on the feedback",
    "strip_cruise": "cruise across the strip course",
    "patch_step": "speed step across the ice patch",
    "ice_hard_start": "hard start on ice",
    "strip_push": "push on the frictionless strip",
    "strip_start": "start on the frictionless strip",
    "strip_hold": "hold on the frictionless strip",
    "patch_hold": "hold on the ice patch",
    "ice_brake": "braking on ice",
    "ice_overdrive": "overdrive on ice",
    "ice_push": "push on ice",
}
"""The fixed scenarios in words (a scenario without an entry: its name in words)."""
CLOSER_M = 0.1
"""Two runs end at different distances from their command only if they differ by more than this (m)."""
G = 9.81
"""Standard gravity (m/s^2), for the stopping distance on ice."""
SIGN_TEST_ALPHA = 0.05


def scenario_label(name: str) -> str:
    """A scenario in words: ``ice_push`` -> ``push on ice``; a campaign draw ``hold_002`` -> ``hold course 2``."""
    if name in SCENARIO_WORDS:
        return SCENARIO_WORDS[name]
    m = re.fullmatch(r"([a-z]+)_(\d+)", name)
    if m:
        return f"{m.group(1)} course {int(m.group(2))}"
    return name.replace("_", " ")


def _description(spec: dict[str, Any]) -> str:
    """A scenario's description with the scenario names in it in words."""
    text = spec["description"]
    for name in sorted(SCENARIO_WORDS, key=len, reverse=True):
        text = re.sub(rf"\b{name}\b", "the " + SCENARIO_WORDS[name], text)
    return text.replace("_", " ")


def _number_word(n: int) -> str:
    words = ("no", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten", "eleven", "twelve")
    return words[n] if 0 <= n < len(words) else str(n)


def _lbl(name: str, capitalise: bool = False) -> str:
    return style.label(name, capitalise=capitalise)


def _cap(text: str) -> str:
    return text[:1].upper() + text[1:]


# --------------------------------------------------------------------------- #
# the bundle                                                                  #
# --------------------------------------------------------------------------- #

def _optional(bundle_dir: Path, name: str) -> Any:
    return read_json(bundle_dir, name) if (bundle_dir / name).is_file() else None


@dataclass
class Bundle:
    """What the report reads: the scenario runs, the checks, the series and the campaign (if run)."""

    records: list[dict[str, Any]]
    checks: dict[str, Any]
    series: dict[str, dict[str, np.ndarray]]
    session: dict[str, Any]
    ideal: list[dict[str, Any]]
    campaign: dict[str, Any] | None
    summary: list[dict[str, Any]] | None

    @classmethod
    def load(cls, bundle_dir: Path) -> Bundle:
        bundle_dir = Path(bundle_dir)
        series, _meta = read_series(bundle_dir / "series.npz")
        campaign, summary = _optional(bundle_dir, "campaign.json"), _optional(bundle_dir, "campaign_summary.json")
        if (campaign is None) != (summary is None):
            raise ValueError(f"bundle {bundle_dir} has only one of campaign.json and campaign_summary.json")
        return cls(read_json(bundle_dir, "metrics.json"), read_json(bundle_dir, "checks.json"), series,
                   _optional(bundle_dir, "session.json") or {}, _optional(bundle_dir, "ideal_feedback.json") or [],
                   campaign, summary)

    @property
    def settings(self) -> dict[str, Any]:
        return self.checks["settings"]

    @property
    def scenarios(self) -> list[str]:
        return list(dict.fromkeys(r["scenario"] for r in self.records))

    @property
    def controllers(self) -> list[str]:
        return list(dict.fromkeys(r["controller"] for r in self.records))

    @property
    def scenario_specs(self) -> dict[str, dict[str, Any]]:
        return {s["name"]: s for s in self.checks["scenarios"]}

    def run(self, controller: str, scenario: str) -> dict[str, Any] | None:
        return self.by.get((controller, scenario))

    @cached_property
    def by(self) -> dict[tuple[str, str], dict[str, Any]]:
        """(controller, scenario) -> its run record."""
        return {(r["controller"], r["scenario"]): r for r in self.records}

    def kind_of(self, scenario: str) -> str:
        return self.scenario_specs[scenario]["kind"]

    def scenarios_of(self, kind: str) -> list[str]:
        return [s for s in self.scenarios if self.kind_of(s) == kind]

    def completed(self, controller: str, scenarios: Sequence[str] | None = None) -> list[str]:
        return [s for s in (self.scenarios if scenarios is None else scenarios)
                if (r := self.run(controller, s)) is not None and r["completed"]]

    def best_fixed(self, kind: str) -> str | None:
        """The fixed controller that completes most scenarios of ``kind`` (ties: fewer falls, then less drift)."""
        scs = self.scenarios_of(kind)
        rows = []
        for c in FIXED:
            rs = [r for s in scs if (r := self.run(c, s)) is not None]
            if rs:
                rows.append((sum(r["completed"] for r in rs), -sum(r["fell"] for r in rs),
                             -float(np.median([r["drift_m"] for r in rs])), -FIXED.index(c), c))
        return max(rows)[-1] if rows else None

    def finding(self, controller: str, kind: str, metric: str) -> dict[str, Any] | None:
        return next((f for f in (self.campaign or {}).get("findings", []) if f["controller"] == controller
                     and f["scenario_kind"] == kind and f["metric"] == metric), None)

    def summary_row(self, controller: str, kind: str, feedback: str = "robot") -> dict[str, Any] | None:
        return next((r for r in self.summary or [] if r["controller"] == controller and r["scenario_kind"] == kind
                     and r["feedback"] == feedback), None)


# --------------------------------------------------------------------------- #
# what the bundle says, in words                                               #
# --------------------------------------------------------------------------- #

def _outcome(r: dict[str, Any] | None) -> str:
    """A run's outcome in a table cell."""
    if r is None:
        return "not run"
    if r["fell"]:
        return f"fell at {num(r['t_fall_s'], 1, 's')}" + (
            "" if r["physically_valid"] else "; invalid (" + violation_text(r.get("validity_violations") or []) + ")")
    if not r["physically_valid"]:
        return "invalid (" + violation_text(r.get("validity_violations") or []) + ")"
    if r["completed"]:
        return "completed"
    why = r.get("not_completed_because")
    if why == "speed":
        return f"speed off by {num(r['final_speed_error_mps'], 2, 'm/s')}"
    return f"{num(r['drift_m'], 2, 'm')} off"


def _closer(b: Bundle, a: str, c: str) -> list[str]:
    """Scenarios that neither ``a`` nor ``c`` completes on which ``a`` ends closer to its command by > CLOSER_M."""
    out = []
    for s in b.scenarios:
        ra, rc = b.run(a, s), b.run(c, s)
        if ra is None or rc is None or ra["fell"] or rc["fell"] or ra["completed"] or rc["completed"]:
            continue
        if ra["drift_m"] < rc["drift_m"] - CLOSER_M:
            out.append(s)
    return out


def _lower_speed_error(b: Bundle, a: str, c: str) -> tuple[int, int]:
    """On how many scenarios (both runs up) ``a``'s velocity RMS error is lower than ``c``'s at 1 mm/s; of how many."""
    n = k = 0
    for s in b.scenarios:
        ra, rc = b.run(a, s), b.run(c, s)
        if ra is None or rc is None or ra["fell"] or rc["fell"]:
            continue
        n += 1
        k += round(ra["velocity_rms_error_mps"], 3) < round(rc["velocity_rms_error_mps"], 3)
    return k, n


def _scen_list(names: Sequence[str]) -> str:
    return and_list([scenario_label(s) for s in names])


def _fixed_scenarios_sentence(b: Bundle) -> str:
    """Page 1: the traction-aware controller against the paper's RW LQR on the fixed scenarios."""
    ta, rw = b.completed(AWARE), b.completed(RW)
    only_ta, only_rw = [s for s in ta if s not in rw], [s for s in rw if s not in ta]
    text = f"It completes {len(ta)} of the {len(b.scenarios)} scenarios, the paper's RW LQR {len(rw)}"
    if not only_ta and not only_rw:
        text += " (the same ones)"
    else:
        parts = ([f"only the RW LQR: {_scen_list(only_rw)}"] if only_rw else []) + \
            ([f"only the traction-aware: {_scen_list(only_ta)}"] if only_ta else [])
        text += " (" + "; ".join(parts) + ")" if len(only_ta) + len(only_rw) <= 2 else ""
    text += ": it is no better." if len(ta) <= len(rw) else "."
    closer = _closer(b, RW, AWARE)
    if closer:
        text += f" Where neither completes, the RW LQR ends closer to its command on {len(closer)}"
    k, m = _lower_speed_error(b, RW, AWARE)
    if m:
        text += (" and its" if closer else " The RW LQR's") + f" velocity RMS error is lower on {k} of {m}"
    text += "."
    return text


def _campaign_sentence(b: Bundle) -> str:
    """Page 1: completion on the campaign per kind, traction-aware against the best fixed controller."""
    if b.campaign is None:
        return "The randomized campaign was not run."
    st = b.campaign["settings"]
    fs = [(k, f) for k in KINDS if (f := b.finding(AWARE, k, "completed")) is not None]
    text = ("On the randomized courses it completes " + and_list([num(100 * f["value"], 0) for _, f in fs])
            + " % of the " + and_list([k for k, _ in fs]) + " courses")
    if all(abs(f["value"] - f["best_fixed_value"]) < 1e-9 for _, f in fs):
        text += ", as the best fixed controller of each kind does"
    else:
        text += (", the best fixed controller of each kind "
                 + and_list([num(100 * f["best_fixed_value"], 0) for _, f in fs]) + " %")
    wins = [k for k, f in fs if f["verdict"] == "wins"]
    loses = [k for k, f in fs if f["verdict"] == "loses"]
    if wins or loses:
        text += f"; paired sign tests show it winning on {and_list(wins)} and losing on {and_list(loses)}."
    else:
        differ = [(k, f) for k, f in fs if abs(f["value"] - f["best_fixed_value"]) > 1e-9]
        if _min_pairs() > st["per_kind"]:
            text += (f"; with {st['per_kind']} draw{'s' if st['per_kind'] != 1 else ''} per kind no difference "
                     "could show.")
        elif differ:
            text += ("; no difference is significant (" + ", ".join(
                f"{k}: p = {num(f['sign_test_p'], spec='.2g', missing='no course differs')}" for k, f in differ) + ").")
        else:
            text += "; no kind shows a difference."
    return text


def _min_pairs(alpha: float = SIGN_TEST_ALPHA) -> int:
    """The fewest discordant pairs with which an exact two-sided sign test can reach p < alpha."""
    n = 1
    while 2.0 * 0.5 ** n >= alpha:
        n += 1
    return n


GROUNDS: dict[str, tuple[float, float]] = {"dry": (0.5, math.inf), "ice": (0.03, 0.06), "frictionless": (-1.0, 1e-3)}
"""Kinds of ground by the true peak friction coefficient under the wheel (transitions left out)."""


def blend_by_ground(b: Bundle, controller: str = AWARE) -> dict[str, float]:
    """Mean scheduling weight of the drive design (0: the RW design) over every sample on each kind of ground."""
    acc: dict[str, list[np.ndarray]] = {g: [] for g in GROUNDS}
    for key, s in b.series.items():
        if not key.startswith(controller + "@") or "lambda" not in s or "mu_peak_true" not in s:
            continue
        for g, (lo, hi) in GROUNDS.items():
            w = (s["mu_peak_true"] > lo) & (s["mu_peak_true"] < hi)
            acc[g].append(s["lambda"][w])
    out = {}
    for g, parts in acc.items():
        v = np.concatenate(parts) if parts else np.zeros(0)
        if v.size:
            out[g] = float(np.mean(v))
    return out


def ground_slope(b: Bundle, ground: str) -> float | None:
    """The true slope at zero slip (s/m) of a kind of ground, read from the saved runs (median over its samples)."""
    lo, hi = GROUNDS[ground]
    vals = [s["k_true"][(s["mu_peak_true"] > lo) & (s["mu_peak_true"] < hi)] for s in b.series.values()
            if "k_true" in s and "mu_peak_true" in s]
    v = np.concatenate(vals) if vals else np.zeros(0)
    return float(np.median(v)) if v.size else None


def _slope_text(k: float | None) -> str:
    """A ground's slope for a caption: 3 significant figures; below 0.001 s/m (frictionless ground) 0."""
    return num(0.0 if k is not None and k < 1e-3 else k, spec=".3g", missing="not run")


def _ice_scenarios(b: Bundle) -> list[str]:
    return [s for s in b.scenarios if b.scenario_specs[s]["surface"] == "ice"]


def _ice_compare(b: Bundle, a: str, c: str) -> tuple[list[str], list[str]]:
    """Constant-ice scenarios where both stay up: those where ``a`` ends closer than ``c`` by > CLOSER_M, and all."""
    both = [s for s in _ice_scenarios(b) if (ra := b.run(a, s)) is not None and (rc := b.run(c, s)) is not None
            and not ra["fell"] and not rc["fell"]]
    return [s for s in both if b.run(a, s)["drift_m"] < b.run(c, s)["drift_m"] - CLOSER_M], both


def _cause_sentence(b: Bundle) -> str:
    """Page 1: which design the schedule picks on ice, and how that design does there against the RW LQR."""
    blend = blend_by_ground(b)
    sch = b.checks["schedule"]["schedule"]
    if "ice" not in blend:
        return ""
    drive = sch["drive_design"]
    on = drive if blend["ice"] > 0.5 else sch["rw_design"]
    weight = blend["ice"] if on == drive else 1.0 - blend["ice"]
    text = f"The cause: on ice its blend leans to the {_lbl(on)} (weight {num(weight, 2)})"
    if on != RW:
        better, both = _ice_compare(b, RW, on)
        if both:
            text += (f", which ends farther from the command than the RW LQR on {len(better)} of {len(both)} ice "
                     "scenarios")
    return text + "."


def _certificate_caveat(b: Bundle) -> str:
    sc = b.checks["schedule"]
    rate, cr = sc.get("rate"), sc.get("course_rates", [])
    if rate is None or not cr:
        return "The stability certificate of the schedule is not in this bundle."
    worst = max(r["max_dk_dt_per_s"] for r in cr)
    if sc.get("course_covered"):
        return "Its stability certificate covers the courses' traction changes."
    cert = (f"slopes of {num(rate['k_min'], 3)}-{num(rate['k_max'], 2)} s/m changing by at most "
            f"{num(rate['value'], spec='.2g')} s/m per s" if rate["verified"] else "no changing traction")
    return (f"Caveat: its stability certificate covers {cert}; the courses change it at up to "
            f"{num(worst, 0)} s/m per s.")


def abstract_text(b: Bundle) -> str:
    """The abstract (from the bundle's records)."""
    st = b.settings
    camp = b.campaign["settings"] if b.campaign else None
    return " ".join(x for x in (
        "Does knowing the traction help a balancing robot with a reaction wheel (RW) on ice? "
        f"On the {style.reading_label(st['interpretation'])} of Table 1, at "
        f"{num(st['control_rate_hz'], 0)} Hz on its own measurements, a traction-aware controller, "
        "blending two of the paper's linear-quadratic regulators (LQRs) by its friction estimate, runs "
        f"with the paper's LQRs, a robust gain and a predictive controller on {len(b.scenarios)} fixed scenarios"
        + (f" and {camp['n_draws']} randomized courses, every controller on the same ones" if camp else "")
        + ". A run completes only if it stays up, physically valid, near the commanded position and speed: a hold "
        "cannot pass by drifting.",
        _fixed_scenarios_sentence(b), _campaign_sentence(b), _cause_sentence(b), _certificate_caveat(b)) if x)


# --------------------------------------------------------------------------- #
# figures                                                                     #
# --------------------------------------------------------------------------- #

BAR_CONTROLLERS: tuple[str, ...] = ("low_friction", "reaction_wheel", "robust", AWARE, NMPC_EST)
"""The controllers of the per-kind bars, with the best fixed controller of any kind added (the others: tables)."""


def campaign_bars(b: Bundle, controllers: Sequence[str] = BAR_CONTROLLERS) -> tuple[plt.Figure, list[str]]:
    """Per kind: completion (with its Wilson interval), median speed RMS error and median drift, per controller.

    Returns the figure and the groups (controller, kind) with physically invalid runs (hatched).
    """
    apply_rc()
    best = {f["best_fixed"] for k in KINDS if (f := b.finding(AWARE, k, "completed")) is not None}
    wanted = [c for c in (*FIXED, *controllers) if c in controllers or c in best]
    ctrls = [c for c in dict.fromkeys(wanted) if any(r["controller"] == c for r in b.summary or [])]
    fig, axes = plt.subplots(1, 3, figsize=(7.6, 2.9), layout="constrained")
    width = 0.8 / max(len(ctrls), 1)
    invalid = []
    for j, c in enumerate(ctrls):
        for i, k in enumerate(KINDS):
            r = b.summary_row(c, k)
            if r is None:
                continue
            x = i - 0.4 + width * (j + 0.5)
            rate = r["completed"] / r["runs"] if r["runs"] else 0.0
            err = [[100 * (rate - r["ci_low"])], [100 * (r["ci_high"] - rate)]]
            bars = [axes[0].bar(x, 100 * rate, width, color=style.color(c), label=_lbl(c, True) if i == 0 else None,
                                yerr=err, error_kw={"lw": 0.7, "capsize": 1.5, "ecolor": "0.3"})]
            for ax, key in ((axes[1], "speed_rms_error_mps"), (axes[2], "drift_m")):
                if r[key] is not None:
                    bars.append(ax.bar(x, r[key], width, color=style.color(c)))
            if r["invalid"]:
                invalid.append(f"{_lbl(c)} on {k}")
                for bar in bars:
                    for patch in bar.patches:
                        mark_invalid_patch(patch)
    for ax, title in zip(axes, ("completed (%)", "median speed RMS error (m/s)", "median drift (m)"), strict=True):
        ax.set_xticks(range(len(KINDS)), KINDS)
        ax.set_title(title, fontsize=8.5)
    axes[0].set_ylim(0, 105)
    axes[2].set_yscale("log")
    legend_below(fig, [axes[0]], ncol=3)
    return fig, invalid


def scenario_figure(b: Bundle, controllers: Sequence[str] = (RW, "robust", AWARE, NMPC_EST)) -> plt.Figure:
    """Where each run ends against its command, scenario by scenario (log scale), with the completion tolerance."""
    apply_rc()
    rule = b.settings["completion"]
    scs = b.scenarios
    fig, ax = plt.subplots(figsize=(7.4, 0.36 * len(scs) + 1.3), layout="constrained")
    h = 0.8 / len(controllers)
    lo = 5e-3
    for j, c in enumerate(controllers):
        for i, s in enumerate(scs):
            r = b.run(c, s)
            if r is None:
                continue
            y = i - 0.4 + h * (j + 0.5)
            if r["fell"]:
                ax.plot(lo * 1.3, y, "x", color=style.color(c), ms=5, mew=1.5)
                continue
            bar = ax.barh(y, max(r["drift_m"], lo), h, left=0, color=style.color(c))
            if not r["physically_valid"]:
                mark_invalid_patch(bar.patches[0])
    for i, s in enumerate(scs):
        r0 = next((b.run(c, s) for c in controllers if b.run(c, s) is not None), None)
        if r0 is not None:
            tol = rule["position_abs_m"] + rule["position_rel"] * abs(r0["commanded_distance_m"])
            ax.plot([tol, tol], [i - 0.45, i + 0.45], color=style.REFERENCE_COLOR, lw=1.2)
    ax.set_yticks(range(len(scs)), [f"{scenario_label(s)} ({b.kind_of(s)})" for s in scs], fontsize=7.5)
    ax.invert_yaxis()
    ax.set_xscale("log")
    ax.set_xlim(lo, None)
    ax.set_xlabel("distance from the commanded position at the end, |x(T) - x_ref(T)| (m)")
    for c in controllers:
        ax.barh([0], [lo], height=0, left=lo, color=style.color(c), label=_lbl(c, True))
    ax.plot([], [], "x", color="0.3", label="fell (at the left edge)")
    ax.plot([], [], color=style.REFERENCE_COLOR, lw=1.2, label="completion tolerance")
    legend_below(fig, [ax], ncol=3)
    return fig


def _bands(s: dict[str, np.ndarray]) -> list[tuple[float, float, str]]:
    """Stretches of x the run crossed that are ice or frictionless (from the true peak under the wheel)."""
    order = np.argsort(s["x"])
    x, pk = s["x"][order], s["mu_peak_true"][order]
    cls = np.where(pk < 1e-3, 2, np.where(pk < 0.1, 1, 0))
    out = []
    i = 0
    while i < len(x):
        j = i
        while j + 1 < len(x) and cls[j + 1] == cls[i]:
            j += 1
        if cls[i] and x[j] - x[i] > MIN_BAND_M:
            out.append((float(x[i]), float(x[j]), "ice" if cls[i] == 1 else "frictionless"))
        i = j + 1
    return out


MIN_BAND_M = 0.25
"""Shortest stretch of ice or frictionless ground shaded (a transition between two grounds is 0.2 m long)."""
_BAND_COLOR = {"ice": "#cfe3f3", "frictionless": "#e6e6e6"}


def _trace(controller: str, t: np.ndarray, y: np.ndarray, r: dict[str, Any]) -> Trace:
    """A curve with its run's outcome; a physically invalid run says so in its legend (the records name the
    violations but not when they began, so the curve is not faded from a time)."""
    label = _lbl(controller, True)
    if not r["physically_valid"]:
        label += " (physically invalid: " + violation_text(r.get("validity_violations") or []) + ")"
    return Trace(controller, t, y, label=label, fell=bool(r["fell"]), t_fall=r.get("t_fall_s"))


def course_trace_figure(b: Bundle, scenario: str, controllers: Sequence[str]) -> tuple[plt.Figure, list[Trace]]:
    """Position (with the ice and the strip shaded) and speed against time, the command in black."""
    apply_rc()
    fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(7.2, 4.6), sharex=True, layout="constrained",
                                   gridspec_kw={"height_ratios": [1.4, 1]})
    traces, speeds = [], []
    for c in controllers:
        s, r = b.series.get(f"{c}@{scenario}"), b.run(c, scenario)
        if s is None or r is None:
            continue
        traces.append(_trace(c, s["t"], s["x"], r))
        speeds.append(_trace(c, s["t"], s["x_dot"], r))
    if not traces:
        raise ValueError(f"no series of {scenario!r} for {list(controllers)}")
    ref = b.series[f"{traces[0].name}@{scenario}"]
    for x0, x1, what in _bands(ref):
        ax0.axhspan(x0, x1, color=_BAND_COLOR[what], lw=0, zorder=0)
        ax0.text(ref["t"][0] + 0.1, 0.5 * (x0 + x1), what, fontsize=7, va="center", color="0.35")
    draw_traces(ax0, traces)
    draw_traces(ax1, speeds)
    ax0.plot(ref["t"], ref["x_ref"], color=style.REFERENCE_COLOR, lw=0.9, ls=":", label="command")
    ax1.plot(ref["t"], ref["v_ref"], color=style.REFERENCE_COLOR, lw=0.9, ls=":")
    t_end = max(float(tr.t[-1]) for tr in traces)
    ax0.set_xlim(float(ref["t"][0]), t_end)
    ax0.set_ylabel("position x (m)")
    ax1.set_ylabel("speed (m/s)")
    ax1.set_xlabel("time (s)")
    legend_below(fig, [ax0], ncol=3)
    return fig, traces


def schedule_figure(b: Bundle, scenario: str) -> plt.Figure:
    """The scheduling variable of the traction-aware controller along the course, with the true peak."""
    apply_rc()
    s = b.series[f"{AWARE}@{scenario}"]
    fig, ax = plt.subplots(figsize=(7.0, 2.4), layout="constrained")
    for x0, x1, what in _bands(s):
        ax.axvspan(x0, x1, color=_BAND_COLOR[what], lw=0, zorder=0)
        ax.text(0.5 * (x0 + x1), 1.05, what, fontsize=7, ha="center", color="0.35")
    ax.plot(s["x"], s["lambda"], color=style.color(AWARE), lw=1.4, label="scheduling variable (1: drive design)")
    ax.plot(s["x"], np.clip(s["mu_peak_true"] / 0.85, 0, 1), color=style.REFERENCE_COLOR, lw=0.8, ls=":",
            label="true peak friction coefficient / 0.85")
    ax.set_ylim(-0.05, 1.15)
    ax.set_xlabel("position x (m)")
    ax.set_ylabel("weight of the drive design")
    legend_below(fig, [ax], ncol=2)
    return fig


def estimate_figure(b: Bundle, key: str) -> plt.Figure:
    """The friction estimate against the truth under the wheel (coefficient, slope at zero slip, peak)."""
    apply_rc()
    s = b.series[key]
    fig, axs = plt.subplots(3, 1, figsize=(7.2, 5.4), sharex=True, layout="constrained")
    truth, est = style.REFERENCE_COLOR, style.color(AWARE)
    axs[0].plot(s["t"], s["mu"], color=truth, lw=1, label="truth under the wheel")
    axs[0].plot(s["t"], s["mu_hat"], color=est, lw=0.8, label="estimate")
    axs[0].set_ylabel("friction coefficient")
    axs[1].semilogy(s["t"], np.maximum(s["k_true"], 1e-3), color=truth, lw=1)
    axs[1].semilogy(s["t"], np.maximum(s["k_hat"], 1e-3), color=est, lw=0.8)
    axs[1].set_ylabel("slope at zero slip (s/m)")
    axs[2].fill_between(s["t"], 0.8 * s["mu_peak_true"], 1.2 * s["mu_peak_true"], color="0.88", lw=0,
                        label="truth within 20 %")
    axs[2].plot(s["t"], s["mu_peak_true"], color=truth, lw=1)
    axs[2].plot(s["t"], s["mu_peak_hat"], color=est, lw=0.8)
    axs[2].set_ylabel("peak coefficient")
    axs[2].set_xlabel("time (s)")
    axs[0].set_xlim(float(s["t"][0]), float(s["t"][-1]))
    legend_below(fig, list(axs), ncol=3)
    return fig


# --------------------------------------------------------------------------- #
# the report                                                                  #
# --------------------------------------------------------------------------- #

def render(bundle_dir: Path) -> Report:
    """The traction study report from its bundle directory alone."""
    b = Bundle.load(Path(bundle_dir))
    st = b.settings
    reading = style.reading_label(st["interpretation"])
    rep = Report("Does knowing the traction help a balancing robot on ice?",
                 f"Reference plant: the {reading} of Table 1; the robot's {num(st['control_rate_hz'], 0)} Hz loop; "
                 + ("quick run (the continuous-integration setting)" if st["quick"] else "full run"))
    rep.abstract(abstract_text(b))
    _introduction(rep, b)
    _method(rep, b)
    _results(rep, b)
    _discussion(rep, b)
    _conclusion(rep, b)
    rep.appendices()
    _appendix_runs(rep, b)
    _appendix_campaign(rep, b)
    _appendix_sensor(rep, b)
    _appendix_estimation(rep, b)
    _appendix_nmpc(rep, b)
    _appendix_certificates(rep, b)
    _appendix_numerics(rep, b)
    _appendix_reproduce(rep)
    return rep


def _glance_rows(b: Bundle) -> list[list[str]]:
    """Per kind: completions on the fixed scenarios and on the campaign, traction-aware / RW LQR / best fixed."""
    rows = []
    for k in KINDS:
        scs = b.scenarios_of(k)
        best = b.best_fixed(k)
        row = [k, str(len(scs)), str(len(b.completed(AWARE, scs))), str(len(b.completed(RW, scs))),
               f"{len(b.completed(best, scs))} ({_lbl(best)})" if best else "n/a"]
        f = b.finding(AWARE, k, "completed")
        if f is not None:
            rw = b.summary_row(RW, k)
            row += [f"{num(100 * f['value'], 0)} %", f"{num(100 * rw['completed'] / rw['runs'], 0)} %" if rw else "n/a",
                    f"{num(100 * f['best_fixed_value'], 0)} % ({_lbl(f['best_fixed'])})", f["verdict"]]
        else:
            row += ["not run"] * 4
        rows.append(row)
    return rows


def _introduction(rep: Report, b: Bundle) -> None:
    sch = b.checks["schedule"]["schedule"]
    rep.section("Introduction")
    rep.paragraph(
        "The paper designs three LQRs for a two-wheeled robot with a reaction wheel, each for one surface: a baseline "
        "for no-slip ground, a low-friction design for no traction and a reaction-wheel design that adds the "
        "reaction wheel's torque. A robot crossing a floor "
        "meets all of them in one run: dry ground, an ice patch, a frictionless strip. A traction-aware controller "
        "estimates the friction under its wheels while it drives and blends two of the paper's gains by the "
        f"estimated traction: the {_lbl(sch['rw_design'])} where the estimated slope of the friction curve is low "
        f"(below {num(sch['k_lo'], 2)} s/m) and the {_lbl(sch['drive_design'])} where it is high (above "
        f"{num(sch['k_hi'], 2)} s/m). We ask whether that awareness earns its place: does it complete more of the "
        "tasks a robot is given, or complete them better, than the paper's RW LQR and the best controller with one "
        "fixed gain? A controller by nonlinear model predictive control (NMPC) that predicts with the estimated "
        "friction asks the same question for a model-based "
        "design.")
    rows = _glance_rows(b)
    rep.table(["kind", "fixed scenarios", "traction-aware", "RW LQR", "best fixed",
               "campaign: traction-aware", "RW LQR", "best fixed", "verdict (paired sign test)"], rows,
              col_widths=[0.6, 0.6, 0.7, 0.55, 1.4, 0.8, 0.55, 1.4, 1.0],
              caption="At a glance, per scenario kind: how many fixed scenarios each completes, and the share of the "
                      "randomized courses each completes (best fixed: the controller with one gain that completes "
                      "most; the verdict compares the traction-aware controller with it on the same courses).")
    if b.campaign:
        rows = []
        for k in KINDS:
            ta, rw = b.summary_row(AWARE, k), b.summary_row(RW, k)
            if ta is None or rw is None:
                continue
            rows.append([k] + [f"{num(ta[m], d)} / {num(rw[m], d)}" for m, d in
                               (("speed_rms_error_mps", 3), ("drift_m", 2), ("peak_drive_current_A", 1),
                                ("peak_rw_current_A", 1), ("rw_momentum_Nms", 2))])
        rep.table(["kind", "speed RMS error (m/s)", "drift (m)", "peak drive (A)", "peak RW (A)",
                   "RW momentum (N m s)"], rows, col_widths=[0.6, 1.0, 1.0, 1.0, 1.0, 1.0],
                  caption="The same randomized courses, traction-aware controller / RW LQR: medians over the runs "
                          "that did not fall of the speed RMS error, the final distance from the commanded position "
                          "(drift), the peak currents and the largest RW momentum.")


def _method(rep: Report, b: Bundle) -> None:
    st = b.settings
    rule = st["completion"]
    fb = st.get("feedback", {})
    rep.section("Method")
    rep.subsection("Plant, loop and measurements")
    rep.paragraph(
        f"Every run simulates the reference plant, the {style.reading_label(st['interpretation'])} of Table 1, on "
        "the nonlinear slip model with the friction law of the ground under the wheel (dry ground, the paper's ice "
        "curve of Eq. 2, or none), in the robot's "
        f"{num(st['control_rate_hz'], 0)} Hz loop with the 5 A current limits, integrated by RK4 with "
        f"{st['rk4_substeps']} steps per period. Each run is checked against the plant's limits: the wheels must "
        "stay on the ground, need no more friction than the floor gives, and turn below the motor's no-load speed; "
        "a run that leaves these limits is not counted as completed. Every controller reads what the robot "
        "measures, with the Section 5 sensor errors (tilt bias and drift, noise, a one-period IMU delay) in the "
        "friction estimator: tilt and tilt rate, the wheel and RW encoders, an accelerometer. Ground position and "
        "speed are estimated from the accelerometer, corrected by the wheel speed where the ground grips; the true "
        "ones never reach a control law. "
        + ("The same runs with the true position and speed fed back are reported beside them (Appendix C). "
           if fb else ""))
    rep.subsection("Controllers")
    dith = st["dither"]
    items = [
        f"<b>{_lbl('baseline', True)}, {_lbl('low_friction')}, {_lbl('reaction_wheel')}</b>: the paper's three "
        "designs with the tuned weights of this reading, each tracking the command through its fixed gain.",
        f"<b>{_lbl('robust', True)}</b>: one state feedback synthesised by LMIs for every traction from "
        "frictionless to no slip.",
        f"<b>{_lbl(AWARE, True)}</b>: the friction estimator (an EKF with the friction coefficient as a random-walk "
        "state, a slip-slope fit and a peak predicted from the slope) and the blend of two fixed gains described "
        f"above, rate-limited; it adds a {num(dith['amplitude_A'], 1)} A, {num(dith['frequency_hz'], 0)} Hz probing "
        "current to the drive so that the slip carries information (its variant without it is run too).",
        f"<b>{_lbl(NMPC_ICE, True)}</b> and <b>{_lbl(NMPC_EST)}</b>: the NMPC predicting with the ice curve "
        "throughout, and with the ice curve rescaled every period to the estimated slope and peak (Appendix E).",
    ]
    rep.bullets(items)
    rep.subsection("Scenarios, courses and the randomized campaign")
    rep.paragraph(
        f"{_cap(_number_word(len(b.scenarios)))} fixed scenarios (Appendix A lists them) combine a course "
        "(dry ground, an ice patch from 1 to 4 m; or "
        "dry, ice from 1 to 3 m, a frictionless strip from 3 to 4 m, dry), or constant ice, with a command: a "
        "cruise, a step, a drive and stop, a hold from a tilt, a push. Each has a kind, which decides how it is "
        "scored: " + "; ".join(KIND_WORDS[k] for k in KINDS) + ".")
    if b.campaign:
        cs = b.campaign["settings"]
        rep.paragraph(
            f"The randomized campaign draws {cs['n_draws']} courses, {cs['per_kind']} of each kind, from a seeded "
            f"generator (entropy {cs['entropy']}, recorded with every draw). Each course is dry ground, an ice patch "
            "whose peak friction is scaled by 0.5 to 1.5 and whose slip speeds by 0.5 to 2, on drive and hold courses "
            "a frictionless strip after it with probability one half, then dry ground; speeds, positions, start "
            "tilts and push impulses are drawn too. Every controller, with the robot's and with the ideal "
            "feedback, runs on the same courses with the same sensor seed: the comparison is paired.")
    rep.subsection("When a run counts as completed")
    rep.paragraph(
        f"A run is completed if it does not fall, stays within the plant's limits, ends within "
        f"{num(rule['position_abs_m'], 2, 'm')} plus {num(100 * rule['position_rel'], 0)} % of the commanded distance "
        "of the commanded position, and has an RMS speed error of at most "
        f"{num(rule['final_speed_mps'], 2, 'm/s')} over its last {num(rule['final_window_s'], 0, 's')}. The same two "
        "tests serve every kind; what changes is the commanded position: the moving command for a drive, the stop "
        "point for a stop, the start for a hold and for a push while holding. So a hold or a push cannot pass by "
        "staying up while drifting: a robot that creeps away fails the speed test, one carried off fails the "
        "position test. The tolerance is a little more than a wheel radius; it was set from the robot, not from "
        "the results.")
    rep.subsection("Comparisons")
    rep.paragraph(
        "On the campaign the completion rate has a 95 % Wilson interval; speed errors, drifts, currents and RW "
        "momentum are medians over the runs that did not fall. Each traction-aware controller is compared with the "
        "best fixed controller of each kind and metric on the same courses: the draws on which it does better and "
        f"worse, and the exact two-sided sign test; a verdict needs p &lt; {num(SIGN_TEST_ALPHA, 2)} (at least "
        f"{_min_pairs()} courses on which the two differ).")


def _results(rep: Report, b: Bundle) -> None:
    rep.section("Results")
    rep.subsection("The fixed scenarios")
    main = [c for c in (*FIXED, AWARE, NMPC_ICE, NMPC_EST) if c in b.controllers]
    rows = [[scenario_label(s), b.kind_of(s)] + [_outcome(b.run(c, s)) for c in main] for s in b.scenarios]
    hl = {}
    for i, s in enumerate(b.scenarios):
        for j, c in enumerate(main):
            r = b.run(c, s)
            if r is not None:
                hl[(i, j + 2)] = "#f4cccc" if r["fell"] else "#d9ead3" if r["completed"] else "#fff2cc"
    rep.table(["scenario", "kind"] + [_lbl(c) for c in main], rows, highlight=hl,
              col_widths=[1.6, 0.45] + [0.8] * len(main),
              caption="Outcome of every run with the robot's feedback: completed (green), fell (red), or how far from "
                      "the commanded position it ended (yellow: it stayed up but did not complete).")
    rep.figure(scenario_figure(b), _scenario_caption(b))
    _ta_vs_rw_table(rep, b)

    if b.campaign:
        rep.subsection("The randomized campaign")
        fig, invalid = campaign_bars(b)
        cap = Caption(
            "The randomized courses per kind, robot feedback: share completed (with its 95 % interval), and the "
            "medians of the speed RMS error and of the final distance from the commanded position over the runs that "
            "did not fall").see(_bars_see(b))
        if invalid:
            cap.note("Hatched: groups with physically invalid runs (" + and_list(invalid) + "), never counted as "
                     "completed")
        rep.figure(fig, cap.note("The controllers not drawn are in Appendix B").text())
        _campaign_compare_table(rep, b)
        rep.paragraph(" ".join(x for x in [_falls_words(b)] + [_verdict_words(b, c) for c in (AWARE, NMPC_EST)]
                               if x))

    rep.subsection("Two courses as the robot drives them")
    for scenario, ctrls in (("strip_drive_stop", (RW, "robust", AWARE, NMPC_EST)),
                            ("ice_push", ("low_friction", RW, "robust", AWARE))):
        if f"{AWARE}@{scenario}" not in b.series:
            continue
        fig, traces = course_trace_figure(b, scenario, ctrls)
        rep.figure(fig, _trace_caption(b, scenario, traces))

    rep.subsection("What the schedule does on the course")
    if f"{AWARE}@strip_cruise" in b.series and "lambda" in b.series[f"{AWARE}@strip_cruise"]:
        sch = b.checks["schedule"]["schedule"]
        blend = blend_by_ground(b)
        rep.figure(schedule_figure(b, "strip_cruise"),
                   Caption(f"The traction-aware controller's blend along the course of the cruise (0: the "
                           f"{_lbl(sch['rw_design'])}'s gain, 1: the {_lbl(sch['drive_design'])}'s), with the "
                           "true peak friction under the wheel").see(
                       "where the blend sits on each ground; over every scenario its mean is "
                       + and_list([f"{num(v, 2)} on {'ice' if g == 'ice' else g + ' ground'}"
                                   for g, v in blend.items()])
                       + f": the ice's slope at zero slip ({num(ground_slope(b, 'ice'), 3)} s/m) is above the "
                         f"{num(sch['k_hi'], 2)} s/m where "
                         "the blend reaches the drive design, so the schedule treats ice as ground with traction")
                   .text())

    rep.subsection("What the stability certificate covers")
    rep.paragraph(_certificate_words(b))


def _scenario_caption(b: Bundle) -> str:
    ta, rw = b.completed(AWARE), b.completed(RW)
    none = [s for s in b.scenarios if not any(r["completed"] for r in b.records if r["scenario"] == s)]
    return (Caption("Distance from the commanded position at the end of each fixed scenario (log scale; bar inside "
                    "the black tick: within the completion tolerance, if the speed test passes too)")
            .see(f"the RW LQR ends closer to its command than the traction-aware controller on "
                 f"{len(_closer(b, RW, AWARE))} scenarios that neither completes, farther on "
                 f"{len(_closer(b, AWARE, RW))}; they complete {len(ta)} and {len(rw)}"
                 + (f"; no controller completes {_scen_list(none)}" if none else ""))
            .note("Crosses: falls").text())


def _ta_vs_rw_table(rep: Report, b: Bundle) -> None:
    rows = []
    for s in b.scenarios:
        ra, rr = b.run(AWARE, s), b.run(RW, s)
        best = b.best_fixed(b.kind_of(s))
        if ra is None or rr is None:
            continue

        def pair(key: str, digits: int, ra: dict[str, Any] = ra, rr: dict[str, Any] = rr) -> str:
            return f"{num(ra[key], digits)} / {num(rr[key], digits)}"
        rows.append([scenario_label(s), _outcome(ra), _outcome(rr), pair("distance_m", 2),
                     pair("velocity_rms_error_mps", 3), pair("peak_drive_current_A", 1),
                     pair("peak_rw_current_A", 1), pair("rw_momentum_max_Nms", 2),
                     f"{_outcome(b.run(best, s))} ({_lbl(best)})" if best and best not in (RW,) else
                     "the RW LQR" if best == RW else "n/a"])
    rep.table(["scenario", "traction-aware", "RW LQR", "distance (m)", "velocity RMS error (m/s)", "peak drive (A)",
               "peak RW (A)", "RW momentum (N m s)", "best fixed of the kind"], rows,
              col_widths=[1.5, 0.9, 0.9, 0.75, 0.75, 0.6, 0.6, 0.7, 1.5],
              caption="The traction-aware controller against the paper's RW LQR, scenario by scenario (pairs: "
                      "traction-aware / RW LQR): outcome, distance travelled, velocity RMS error over the run, peak "
                      "currents and the largest RW momentum; and the outcome of the best fixed controller of the "
                      "scenario's kind (the one with one gain that completes most scenarios of that kind).")


def _bars_see(b: Bundle) -> str:
    parts = []
    for k in KINDS:
        f = b.finding(AWARE, k, "completed")
        if f is None:
            continue
        diff = 100 * (f["value"] - f["best_fixed_value"])
        parts.append(f"{k} {num(diff, 0, signed=True)} points against the {_lbl(f['best_fixed'])}")
    return ("the traction-aware controller's completion differs from the best fixed controller's by "
            + and_list(parts) if parts else "the campaign's completion per kind")


METRIC_WORDS: dict[str, str] = {"completed": "completion", "speed_rms_error_mps": "speed error", "drift_m": "drift",
                                "peak_drive_current_A": "peak drive current", "peak_rw_current_A": "peak RW current",
                                "rw_momentum_Nms": "RW momentum"}
REASON_WORDS: dict[str, str] = {"fell": "fell", "invalid": "left the plant's limits",
                                "position": "ended too far from the command", "speed": "still moved at the end"}


def _falls_words(b: Bundle) -> str:
    """Kinds on which the best fixed controller by completion falls more often than the traction-aware one."""
    parts = []
    for k in KINDS:
        f = b.finding(AWARE, k, "completed")
        if f is None:
            continue
        best, aware = b.summary_row(f["best_fixed"], k), b.summary_row(AWARE, k)
        if best and aware and best["falls"] > aware["falls"]:
            parts.append(f"on {k} courses the {_lbl(f['best_fixed'])} completes {best['completed']} of "
                         f"{best['runs']} but falls on {best['falls']}, the traction-aware controller on "
                         f"{aware['falls']}")
    return ("Completion is not the whole story: " + "; ".join(parts) + ".") if parts else ""


def _verdict_words(b: Bundle, controller: str) -> str:
    """Where ``controller`` wins and loses against the best fixed controller, metric by metric (the findings)."""
    fs = [f for f in (b.campaign or {}).get("findings", []) if f["controller"] == controller]
    if not fs:
        return ""
    def by_kind(verdict: str) -> list[str]:
        out = []
        for k in KINDS:
            ms = [METRIC_WORDS.get(f["metric"], f["metric"]) for f in fs if f["scenario_kind"] == k
                  and f["verdict"] == verdict]
            if ms:
                out.append(f"{k} ({and_list(ms)})")
        return out
    win, lose = by_kind("wins"), by_kind("loses")
    text = f"The {_lbl(controller)} against the best fixed controller of each metric and kind: "
    if not win and not lose:
        text += f"no metric on any kind shows a difference at p &lt; {num(SIGN_TEST_ALPHA, 2)}"
    else:
        text += f"it wins on {and_list(win)} and loses on {and_list(lose)}"
    why = {}
    for k in KINDS:
        r = b.summary_row(controller, k)
        if r is not None:
            for reason, n in r["not_completed_because"].items():
                why[reason] = why.get(reason, 0) + n
    if controller == AWARE and any(f["metric"] == "peak_drive_current_A" and f["verdict"] == "loses" for f in fs):
        text += (f" (its probing current alone adds up to {num(b.settings['dither']['amplitude_A'], 1, 'A')} to the "
                 "drive)")
    failed = [f"{n} {REASON_WORDS.get(w, w)}" for w, n in why.items() if n]
    return text + ("; of its runs that did not complete, " + and_list(failed) + "." if failed else ".")


def _campaign_compare_table(rep: Report, b: Bundle) -> None:
    """Per kind: the traction-aware controller, the RW LQR and the best fixed controller on the campaign."""
    rows = []
    for k in KINDS:
        f = b.finding(AWARE, k, "completed")
        names = list(dict.fromkeys([AWARE, RW] + ([f["best_fixed"]] if f else [])))
        for c in names:
            r = b.summary_row(c, k)
            if r is None:
                continue
            verdict = ""
            if f is not None and c == AWARE:
                verdict = f["verdict"] + (f" (p = {num(f['sign_test_p'], spec='.2g')})" if f["sign_test_p"] is not None
                                          else " (no course differs)")
            rows.append([k if c == AWARE else "", _lbl(c) + (" (best fixed)" if f and c == f["best_fixed"] else ""),
                         f"{r['completed']}/{r['runs']}", f"{num(100 * r['ci_low'], 0)}-{num(100 * r['ci_high'], 0)} %",
                         str(r["falls"]), num(r["speed_rms_error_mps"], 3), num(r["drift_m"], 2),
                         num(r["peak_drive_current_A"], 1), num(r["peak_rw_current_A"], 1),
                         num(r["rw_momentum_Nms"], 2), verdict])
    rep.table(["kind", "controller", "completed", "95 % interval", "falls", "speed RMS error (m/s)", "drift (m)",
               "peak drive (A)", "peak RW (A)", "RW momentum (N m s)", "against the best fixed"], rows,
              col_widths=[0.45, 1.9, 0.6, 0.7, 0.4, 0.6, 0.5, 0.5, 0.5, 0.6, 1.1],
              caption="The randomized courses per kind, robot feedback: the traction-aware controller, the paper's RW "
                      "LQR and the best fixed controller of the kind on completion (ties: fewer falls, then less "
                      "drift); medians over the runs that did not fall. The last column compares the traction-aware "
                      "controller with the best fixed one on the same courses (exact sign test). Every metric's "
                      "comparison, and "
                      "the NMPC's, are in Appendix B.")


def _campaign_table(rep: Report, b: Bundle) -> None:
    rows = []
    for k in KINDS:
        for c in (AWARE, NMPC_EST):
            f = b.finding(c, k, "completed")
            if f is None:
                continue
            for metric, words, digits in (("completed", "completed", 0),
                                          ("speed_rms_error_mps", "speed RMS error (m/s)", 3),
                                          ("drift_m", "drift (m)", 2), ("peak_drive_current_A", "peak drive (A)", 1),
                                          ("peak_rw_current_A", "peak RW (A)", 1),
                                          ("rw_momentum_Nms", "RW momentum (N m s)", 2)):
                g = b.finding(c, k, metric)
                if g is None:
                    continue
                scale = 100 if metric == "completed" else 1
                unit = " %" if metric == "completed" else ""
                rows.append([k if (c == AWARE and metric == "completed") else "",
                             _lbl(c) if metric == "completed" else "", words,
                             num(scale * g["value"], digits) + unit if g["value"] is not None else "n/a",
                             num(scale * g["best_fixed_value"], digits) + unit + f" ({_lbl(g['best_fixed'])})",
                             f"{g['draws_better']} / {g['draws_worse']} of {g['pairs']}",
                             num(g["sign_test_p"], spec=".2g", missing="no pair differs"), g["verdict"]])
    rep.table(["kind", "controller", "metric", "value", "best fixed", "better / worse draws", "sign test p",
               "verdict"], rows, col_widths=[0.5, 1.4, 1.1, 0.6, 1.5, 0.8, 0.7, 0.9],
              caption="Each controller that uses the friction estimate against the best fixed controller per kind and "
                      "metric on the same courses (robot feedback; medians over the runs that did not fall).")


def _trace_caption(b: Bundle, scenario: str, traces: Sequence[Trace]) -> str:
    spec = b.scenario_specs[scenario]
    cap = Caption(f"The {scenario_label(scenario)} ({_description(spec)}): position with the ice "
                  "and the frictionless ground it crosses shaded (top) and speed (bottom), the command dotted")
    if scenario == "strip_drive_stop":
        cap.see("the controllers cross the patch and the strip alike; they end "
                + and_list([f"{num(b.run(tr.name, scenario)['drift_m'], 2, 'm')} ({_lbl(tr.name)})" for tr in traces
                            if not tr.fell]) + " from the stop point")
    else:
        up = [tr for tr in traces if not tr.fell]
        if up:
            rs = [b.run(tr.name, scenario) for tr in up]
            closest = min(rs, key=lambda r: r["drift_m"])
            fse = [r["final_speed_error_mps"] for r in rs]
            cap.see("after the push no controller brings the robot back to where it was told to stay; over the last "
                    f"second they still move at {num(min(fse), 2)} to {num(max(fse), 2, 'm/s')} (RMS), and the "
                    f"closest, the {_lbl(closest['controller'])}, ends {num(closest['drift_m'], 2, 'm')} away")
    bad = [tr for tr in traces if not b.run(tr.name, scenario)["physically_valid"]]
    if bad:
        cap.note("Physically invalid, not a result: " + and_list([_lbl(tr.name) for tr in bad]))
    return cap.falls(traces).text()


def _certificate_words(b: Bundle) -> str:
    sc = b.checks["schedule"]
    rate, cr = sc["rate"], sc["course_rates"]
    worst = max((r["max_dk_dt_per_s"] for r in cr), default=0.0)
    ivs = sc.get("intervals", [])
    none_iv = all(not c["verified"] for c in ivs) if ivs else False
    tried = rate.get("tried", [])
    edge = bool(tried) and all(ok for _nu, ok in tried)
    fr = sc["frozen"]
    text = (
        "The blend is certified at each frozen traction: one CQLF, a single quadratic Lyapunov function for every "
        "time-varying blend between the two gains, at each slope of a table, checked outside the solver; the loop "
        f"is stable at every frozen (slope, blend) point of a {len(fr['k'])} by {len(fr['lambda'])} grid "
        f"(largest real part {num(fr['worst'], 3)} 1/s)" + ("" if fr["all_stable"] else ", <b>not</b> all stable")
        + ". ")
    if none_iv:
        text += ("When the traction itself changes, no single Lyapunov function holds on any interval of slopes of "
                 "the partition, so fast changes of traction are not certified at all. ")
    if rate["verified"]:
        text += (f"A Lyapunov function that varies with the slope certifies slopes from {num(rate['k_min'], 3)} to "
                 f"{num(rate['k_max'], 2)} s/m changing at most {num(rate['value'], spec='.2g')} s/m per s"
                 + (" (every rate tried passed, so this is a lower bound of what can be certified, not the largest)"
                    if edge else "") + ". ")
    text += (f"The courses change the slope at up to {num(worst, 0)} s/m per s where dry ground begins or ends, and "
             f"dry ground's slope is {num(ground_slope(b, 'dry'), 0)} s/m: the certificate "
             + ("covers" if sc.get("course_covered") else "does <b>not</b> cover")
             + " the courses. It also leaves out the 50 Hz sampling and the sensor delay, the current limits, large "
               "tilts and the probing current: the course results above are simulations, not guarantees (Appendix F).")
    return text


def _discussion(rep: Report, b: Bundle) -> None:
    rep.section("Discussion")
    sch = b.checks["schedule"]["schedule"]
    blend = blend_by_ground(b)
    paras = []
    drive, rwd = sch["drive_design"], sch["rw_design"]
    if "ice" in blend:
        on = drive if blend["ice"] > 0.5 else rwd
        text = (f"<b>Why awareness does not help here.</b> The schedule blends by the estimated slope of the friction "
                f"curve at zero slip, between the {_lbl(rwd)} below {num(sch['k_lo'], 2)} s/m and the {_lbl(drive)} "
                f"above {num(sch['k_hi'], 2)} s/m. The ice of Eq. 2 has a slope of {num(ground_slope(b, 'ice'), 3)} "
                "s/m, so a correct estimate "
                f"puts ice on the {_lbl(drive)}'s side: the mean blend is " + and_list(
                    [f"{num(v, 2)} on {'ice' if g == 'ice' else g + ' ground'}" for g, v in blend.items()]) + ". ")
        if on != rwd:
            near = [s for s in _ice_compare(b, on, AWARE)[1]
                    if abs(b.run(on, s)["drift_m"] - b.run(AWARE, s)["drift_m"]) <= CLOSER_M]
            better, both = _ice_compare(b, RW, on)
            n_ice = len(_ice_compare(b, on, AWARE)[1])
            text += (f"On constant ice it therefore behaves like the {_lbl(on)}: it ends within "
                     f"{num(100 * CLOSER_M, 0)} cm of it on {len(near)} of the {n_ice} ice "
                     f"scenarios both survive. And the {_lbl(on)} is the weaker design on ice for these tasks: the "
                     f"RW LQR ends closer to the command on {len(better)} of the {len(both)} ice scenarios both "
                     "survive ("
                     + and_list([f"{scenario_label(s)}, {num(b.run(RW, s)['drift_m'], 2)} against "
                                 f"{num(b.run(on, s)['drift_m'], 2)} m" for s in better])
                     + "). The better the estimate, the more surely it selects the weaker gain on ice. ")
        text += ("On the frictionless strip the blend is at the RW design, so there it is the RW LQR (with the "
                 "probing current), and the two end alike. Awareness pays only if the schedule maps each ground to "
                 "the gain that is better there; this one was not designed from the tasks' outcomes.")
        paras.append(text)
    pt, ps = b.run(AWARE, "patch_step"), b.run(AWARE + "[passive]", "patch_step")
    if pt is not None and ps is not None:
        sp, spp = b.run(AWARE, "strip_push"), b.run(AWARE + "[passive]", "strip_push")
        paras.append(
            f"<b>What the probing current costs.</b> The {num(b.settings['dither']['amplitude_A'], 1)} A probe that "
            "makes the slip informative also disturbs the drive: on the "
            f"{scenario_label('patch_step')} the controller covers {num(pt['distance_m'], 2)} m with it and "
            f"{num(ps['distance_m'], 2)} m without (the RW LQR {num(b.run(RW, 'patch_step')['distance_m'], 2)} m)"
            + (f"; on the {scenario_label('strip_push')} it {'completes' if sp['completed'] else 'fails'} with it "
               f"and {'completes' if spp['completed'] else 'fails'} without" if sp is not None and spp is not None
               else "") + ".")
    paras.append(_ice_limits(b))
    strip = b.run(RW, "strip_start")
    if strip is not None and not any(r["completed"] for r in b.records if r["scenario"] == "strip_start"):
        paras.append(
            f"<b>A task no controller can do.</b> The {scenario_label('strip_start')} begins at rest there: with "
            "no horizontal force the robot's horizontal momentum is conserved (zero), so "
            "no input moves it towards the dry ground it is told to reach. "
            + _cap(and_list(["the " + _lbl(r["controller"]) for r in b.records
                             if r["scenario"] == "strip_start" and not r["fell"]], empty="no controller"))
            + " balance in place, the others fall. It is a check of the model, not of the controllers.")
    sens = [r for r in b.records if r["scenario"] == "strip_drive_stop_sensors"]
    if sens:
        done = [r["controller"] for r in sens if r["completed"]]
        paras.append(
            "<b>The sensor errors on the feedback.</b> With the Section 5 tilt bias and IMU delay on the feedback "
            f"as well, only {and_list(['the ' + _lbl(c) for c in done]) if done else 'no controller'} "
            f"complete{'s' if len(done) == 1 else ''} the drive and stop: a constant tilt "
            "bias is held as a lean the robot must accelerate under, so it drives away from its command, unless "
            "the controller feeds back the estimator's offset-free tilt (Appendix C).")
    if b.campaign:
        fb = b.campaign.get("feedback", [])
        cost = {}
        for r in fb:
            cost[r["controller"]] = cost.get(r["controller"], 0) + r["cost_completed"]
        if cost:
            lost = {c: n for c, n in cost.items() if n}
            draws = b.campaign["settings"]["n_draws"]
            paras.append(
                "<b>What measuring only what the robot has costs.</b> With the robot's position and speed estimates "
                f"instead of the true ones, over the {draws} randomized courses, "
                + ("no controller completes fewer runs." if not lost else
                   "the completed runs change by " + and_list([f"{-n:+d} for the {_lbl(c)}" for c, n in lost.items()])
                   + (" (the others: no change)" if len(lost) < len(cost) else "") + ".")
                + " Appendix C gives the same comparison on the fixed scenarios.")
    for p in paras:
        rep.paragraph(p)


def _ice_limits(b: Bundle) -> str:
    """Why the ice scenarios fail: the stopping distance the ice's peak allows, against the tolerance."""
    s = b.series.get(f"{RW}@ice_brake")
    spec = b.scenario_specs.get("ice_brake")
    if s is None or spec is None:
        return ("<b>What the ice allows.</b> The ice's peak friction bounds every horizontal acceleration; the "
                "braking scenario is not in this bundle.")
    mu = float(np.median(s["mu_peak_true"]))
    v = max(spec["profile"]["speeds_mps"])
    stop = v * v / (2 * mu * G)
    rule = b.settings["completion"]
    tol = rule["position_abs_m"] + rule["position_rel"] * abs(b.run(RW, "ice_brake")["commanded_distance_m"])
    best = min((r for r in b.records if r["scenario"] == "ice_brake" and not r["fell"]), key=lambda r: r["drift_m"])
    push = [r for r in b.records if r["scenario"] == "ice_push" and not r["fell"]]
    text = (
        f"<b>What the ice allows.</b> The ice's peak friction coefficient, {num(mu, 3)}, bounds every horizontal "
        f"acceleration of the robot to {num(mu * G, 2, 'm/s^2')}, whatever the controller. Braking from "
        f"{num(v, 1, 'm/s')} at once therefore needs at least {num(stop, 2, 'm')}, inside the "
        f"{num(tol, 2, 'm')} tolerance only if the wheel brakes at the peak throughout; the closest run, the "
        f"{_lbl(best['controller'])}'s, overshoots by {num(best['drift_m'], 2, 'm')}. Braking harder than the peak "
        "makes the wheel slide, and on the falling side of the curve it gives less: a controller that knew the peak "
        "could brake at it, but the traction-aware controller's blend depends on the estimated slope only, not on "
        "the predicted peak.")
    if push:
        closest = min(push, key=lambda r: r["drift_m"])
        t_push = b.scenario_specs["ice_push"]["pushes"][0][0]
        v0 = [float(np.max(np.abs(sr["x_dot"][sr["t"] >= t_push]))) for r in push
              if (sr := b.series.get(f"{r['controller']}@ice_push")) is not None]
        fse = [r["final_speed_error_mps"] for r in push]
        if v0:
            text += (f" The push on ice sets the robot moving at up to {num(max(v0), 2, 'm/s')}; the ice's peak alone "
                     f"would allow a stop within {num(max(v0) ** 2 / (2 * mu * G), 2, 'm')}. Yet every controller that "
                     "stays up "
                     f"is still moving over the last second ({num(min(fse), 2)} to {num(max(fse), 2, 'm/s')} RMS) and "
                     f"ends {num(closest['drift_m'], 2)} m or more away: the gains bring the robot to rest far more "
                     "slowly than the ice's friction would allow, so here the limit is the controllers', not the "
                     "ground's, and the position test of a push is what catches it.")
    return text


def _conclusion(rep: Report, b: Bundle) -> None:
    rep.section("Conclusion")
    ta, rw = b.completed(AWARE), b.completed(RW)
    text = (f"On these courses, knowing the traction does not make the balancing robot better: the traction-aware "
            f"controller completes {len(ta)} of {len(b.scenarios)} fixed scenarios against the RW LQR's {len(rw)}, ")
    wins = [k for k in KINDS if (f := b.finding(AWARE, k, "completed")) is not None and f["verdict"] == "wins"]
    if len(ta) > len(rw) or wins:
        text = (f"Knowing the traction helps on some tasks: the traction-aware controller completes {len(ta)} of "
                f"{len(b.scenarios)} fixed scenarios against the RW LQR's {len(rw)}, ")
    text += ("and on the randomized courses it wins on " + and_list(wins) + "." if wins else
             "and on the randomized courses no kind shows it ahead of the best fixed controller.")
    blend = blend_by_ground(b)
    sch = b.checks["schedule"]["schedule"]
    if "ice" in blend:
        on = sch["drive_design"] if blend["ice"] > 0.5 else sch["rw_design"]
        text += (f" The reason is in the schedule's mapping more than in the estimate: it puts ice on the "
                 f"{_lbl(on)}'s side"
                 + (", which does worse than the RW LQR on ice in these tasks" if on != RW else "")
                 + ", and on the frictionless strip it is the RW LQR. The limits that decide the hard tasks (the "
                 "ice's peak, a strip without friction) bind every controller alike, and where they do not (a push "
                 "on ice) the gains, not the ground, leave the robot away from its command.")
    text += (" Awareness would pay with a schedule that maps each ground to the gain that does better there, or if "
             "the estimated peak entered the command (braking at the peak, a speed the ice can carry). Its stability "
             "certificate does not cover the courses; every course result is a simulation on the reference plant "
             "with the robot's measurements.")
    rep.paragraph(text)


# --------------------------------------------------------------------------- #
# appendices                                                                  #
# --------------------------------------------------------------------------- #

def _appendix_runs(rep: Report, b: Bundle) -> None:
    rep.section("Every scenario run")
    rows = []
    for s, spec in b.scenario_specs.items():
        rows.append([scenario_label(s), spec["kind"], _description(spec),
                     num(spec["duration_s"], 0, "s")])
    rep.table(["scenario", "kind", "what it asks", "duration"], rows, col_widths=[1.4, 0.45, 4.2, 0.55],
              caption="The fixed scenarios.")
    keys = ("max_tilt_deg", "velocity_rms_error_mps", "distance_m", "drift_m", "peak_drive_current_A",
            "peak_rw_current_A", "rw_momentum_max_Nms", "drive_current_chatter_A")
    for s in b.scenarios:
        rows = []
        for c in b.controllers:
            r = b.run(c, s)
            if r is None:
                continue
            rows.append([_lbl(c), _outcome(r), *[num(r[k], 3 if k == "velocity_rms_error_mps" else 2) for k in keys]])
        rep.table(["controller", "outcome", "max tilt (deg)", "velocity RMS error (m/s)", "distance (m)",
                   "final position error (m)", "peak drive (A)", "peak RW (A)", "RW momentum (N m s)",
                   "drive chatter (A)"], rows, col_widths=[2.2, 1.0, 0.5, 0.6, 0.5, 0.6, 0.5, 0.5, 0.6, 0.5],
                  caption=f"Every run of the {scenario_label(s)} (drive chatter: RMS of the change of the drive "
                          "current from one period to the next).")


def _appendix_campaign(rep: Report, b: Bundle) -> None:
    rep.section("The randomized campaign in full")
    if not b.campaign:
        rep.paragraph("The campaign was not run in this bundle.")
        return
    _campaign_table(rep, b)
    rows = [[scenario_label(d["name"]), d["kind"], _description(d)] for d in b.campaign["draws"]]
    rep.table(["course", "kind", "what it asks"], rows, col_widths=[0.9, 0.45, 5.0],
              caption="The drawn courses (the same for every controller and feedback).")
    for fb in ("robot", "ideal"):
        rows = []
        for k in KINDS:
            for r in b.summary or []:
                if r["scenario_kind"] != k or r["feedback"] != fb:
                    continue
                why = ", ".join(f"{n} {w}" for w, n in r["not_completed_because"].items() if n)
                rows.append([_lbl(r["controller"]), k, f"{r['completed']}/{r['runs']}",
                             f"{num(100 * r['ci_low'], 0)}-{num(100 * r['ci_high'], 0)} %",
                             num(r["speed_rms_error_mps"], 3), num(r["drift_m"], 2), str(r["falls"]),
                             str(r["invalid"]), num(r["peak_drive_current_A"], 1), num(r["peak_rw_current_A"], 1),
                             num(r["rw_momentum_Nms"], 2), why or "all completed"])
        if rows:
            rep.table(["controller", "kind", "completed", "95 % interval", "speed RMS error (m/s)", "drift (m)",
                       "falls", "invalid", "peak drive (A)", "peak RW (A)", "RW momentum (N m s)",
                       "not completed because"], rows,
                      col_widths=[1.6, 0.45, 0.55, 0.65, 0.6, 0.45, 0.4, 0.45, 0.5, 0.5, 0.6, 1.2],
                      caption=("With the robot's measurements (position and speed estimated)." if fb == "robot" else
                               "With the true position and speed fed back, the comparison.")
                      + " Medians over the runs that did not fall.")
    fbr = b.campaign.get("feedback", [])
    if fbr:
        rows = [[_lbl(r["controller"]), r["scenario_kind"], str(r["draws"]), str(r["robot"]["completed"]),
                 str(r["ideal"]["completed"]), num(r["mcnemar_p"], spec=".2g", missing="no pair differs"),
                 num(r["robot"]["drift_m"], 2), num(r["ideal"]["drift_m"], 2)] for r in fbr]
        rep.table(["controller", "kind", "draws", "completed, robot", "completed, ideal", "McNemar p",
                   "drift, robot (m)", "drift, ideal (m)"], rows,
                  col_widths=[1.8, 0.5, 0.45, 0.7, 0.7, 0.8, 0.7, 0.7],
                  caption="What the robot's measurements cost each controller on the same courses: completed with "
                          "the estimated and with the true position and speed, the exact McNemar test of the "
                          "difference, and the median drifts.")


ABLATION_WORDS: dict[str, str] = {"bias": "the tilt bias alone", "delay": "the IMU delay alone",
                                  "no_bias": "all but the bias and drift"}
"""The sensor ablation's cases in words."""


def _sat(r: dict[str, Any]) -> str:
    f = r.get("saturated_fraction")
    return "" if f is None else f", a current at its limit in {num(100 * f, 0 if f >= 0.1 else 1)} % of the periods"


def sensor_evidence(controller: str, scenario: str, by: dict[tuple[str, str], dict[str, Any]],
                    ablation: Sequence[dict[str, Any]]) -> str:
    """What the records say about ``controller`` with the sensor on the feedback: its run, one part of the sensor
    at a time (the ablation), and its variant with the offset-free state (``by``: (controller, scenario) -> run)."""
    r = by[(controller, scenario)]
    text = (f"The {_lbl(controller)}: {_outcome(r)}, {num(r['distance_m'], 2)} m of "
            f"{num(r['commanded_distance_m'], 2)} m{_sat(r)}.")
    parts = [f"{ABLATION_WORDS.get(a['case'], a['case'])}: "
             + (f"fell at {num(a['t_fall_s'], 1, 's')}" if a["fell"] else "completed" if a["completed"] else "up")
             + f", {num(a['distance_m'], 2)} m{_sat(a)}"
             for a in ablation if a["scenario"] == scenario and a["controller"] == controller]
    if parts:
        text += " One part of the sensor at a time on the feedback: " + "; ".join(parts) + "."
    fix = by.get((controller + "[offset]", scenario))
    if fix is not None:
        text += (f" Its variant with the offset-free state: {_outcome(fix)}, {num(fix['distance_m'], 2)} m{_sat(fix)}"
                 + ("" if fix.get("tilt_offset_hat_final_deg") is None else
                    f", offset estimate {num(fix['tilt_offset_hat_final_deg'], 2)} deg at the end against the "
                    f"sensor's {num(fix.get('tilt_error_final_deg'), 2)} deg (bias plus drift)") + ".")
    return text


def _appendix_sensor(rep: Report, b: Bundle) -> None:
    rep.section("The sensor on the feedback, and the ideal feedback")
    scen = "strip_drive_stop_sensors"
    rows = []
    for r in b.records:
        if r["scenario"] != scen:
            continue
        rows.append([_lbl(r["controller"]), _outcome(r), num(r["distance_m"], 2), num(r["velocity_rms_error_mps"], 3),
                     num(r.get("saturated_fraction"), 3), num(r.get("tilt_offset_hat_final_deg"), 2,
                                                              missing="not estimated"),
                     num(r.get("tilt_error_final_deg"), 2, missing="not recorded")])
    if rows:
        rep.paragraph(
            f"In the {scenario_label(scen)} the Section 5 errors "
            f"({num(b.settings['estimator_sensor']['tilt_bias_deg'], 1)} deg tilt bias, drift, noise, one-period IMU "
            "delay) are on the feedback too. The variants with the offset-free state feed back the EKF's "
            "current-time tilt and tilt rate less its estimated tilt offset.")
        rep.table(["controller", "outcome", "distance (m)", "velocity RMS error (m/s)", "saturated fraction",
                   "offset estimate (deg)", "sensor tilt error (deg)"], rows,
                  col_widths=[2.8, 1.0, 0.6, 0.7, 0.6, 0.7, 0.7],
                  caption="Every run with the sensor on the feedback (saturated fraction: control periods with a "
                          "current at its limit; the offset estimate at the end against the sensor's tilt error over "
                          "the last second).")
    abl = b.checks.get("sensor_ablation") or []
    case = ABLATION_WORDS
    bare = [c for c in b.controllers if (c, scen) in b.by and (c + "[offset]", scen) in b.by]
    if bare:
        rep.paragraph(" ".join(sensor_evidence(c, scen, b.by, abl) for c in bare))
    if abl:
        rows = [[_lbl(a["controller"]), case.get(a["case"], a["case"]), _outcome({**a, "physically_valid": True,
                                                                                 "drift_m": abs(
                                                                                     a["distance_m"]
                                                                                     - a["commanded_distance_m"]),
                                                                                 "not_completed_because": None}),
                 num(a["distance_m"], 2), num(a["saturated_fraction"], 3)] for a in abl]
        rep.table(["controller", "errors on the feedback", "outcome", "distance (m)", "saturated fraction"], rows,
                  col_widths=[2.2, 1.6, 1.0, 0.7, 0.7],
                  caption="One part of the sensor at a time on the feedback (the outcome's distance is from the end "
                          "of the command).")
    rows = []
    diff = 0
    for r in b.ideal:
        rob = b.run(r["controller"], r["scenario"])
        if rob is None:
            continue
        diff += rob["completed"] != r["completed"]
        rows.append([_lbl(r["controller"]), scenario_label(r["scenario"]), _outcome(rob), _outcome(r),
                     num(rob["velocity_rms_error_mps"], 3), num(r["velocity_rms_error_mps"], 3)])
    if rows:
        rep.paragraph(f"The same scenarios with the true position and speed fed back (same seeds): the outcome "
                      f"differs in {diff} of {len(rows)} runs.")
        rep.table(["controller", "scenario", "robot feedback", "ideal feedback", "velocity RMS error, robot (m/s)",
                   "ideal (m/s)"], rows, col_widths=[1.6, 1.8, 1.0, 1.0, 0.8, 0.6],
                  caption="Each scenario run with the robot's and with the ideal feedback.")


def _appendix_estimation(rep: Report, b: Bundle) -> None:
    rep.section("The friction estimate")
    pm = b.checks["schedule"]["peak_map"]
    rep.paragraph(
        "The EKF carries the friction coefficient as a random-walk state (CasADi RK4 prediction, Jacobians by "
        "algorithmic differentiation) on the tilt, tilt rate, RW and wheel encoders with the Section 5 errors; "
        "the slope at zero slip comes from a forgetting errors-in-variables fit of the high-passed slip and friction "
        f"coefficient, and the peak from the slip-slope map peak = {num(pm['a'], 3)} k^{num(pm['b'], 3)} through "
        "the ice and dry laws.")
    key = f"{AWARE}@strip_cruise"
    if key in b.series and "mu_hat" in b.series[key]:
        rep.figure(estimate_figure(b, key),
                   Caption("The friction estimate of the traction-aware controller on the cruise across the strip "
                           "course, against the truth under the wheel").see(
                       "how closely the estimate follows each change of ground; over this run the predicted peak is "
                       f"off by {num(b.run(AWARE, 'strip_cruise')['mu_peak_estimate_error_pct'], 0)} % (median, "
                       "ground with a peak below 0.01 left out), the coefficient's RMS error is in the table below")
                   .text())
    rows = []
    for r in b.records:
        e, k = r["mu_rms_error_by_surface"], r["k_hat_median_by_surface"]
        if r["controller"] != AWARE:
            continue
        rows.append([scenario_label(r["scenario"]), num(e["dry"], 3), num(e["ice"], 3), num(e["frictionless"], 3),
                     num(k["dry"], 2), num(k["ice"], 3), num(k["frictionless"], 3),
                     num(r["mu_peak_estimate_error_pct"], 0), num(r["mu_peak_lead_time_s"], 2,
                                                                  missing="peak not reached")])
    rep.table(["scenario", "coefficient RMS error, dry", "ice", "frictionless", "slope estimate, dry (s/m)",
               "ice (s/m)", "frictionless (s/m)", "peak error (%)", "lead time (s)"], rows,
              col_widths=[1.6, 0.8, 0.5, 0.7, 0.8, 0.5, 0.7, 0.5, 0.7],
              caption="The traction-aware controller's estimate on each kind of ground (true slopes "
                      + and_list([_slope_text(ground_slope(b, g)) for g in GROUNDS]) + " "
                      "s/m): RMS error of the coefficient, median slope estimate, median relative error of the "
                      "predicted peak, and how long before the wheel first reaches the peak the prediction has been "
                      "within 20 % (0: not within 20 % when it did).")


def _appendix_nmpc(rep: Report, b: Bundle) -> None:
    rep.section("The NMPC variants")
    nm = b.settings.get("nmpc", {})
    em = nm.get("estimated_model")
    text = (f"NMPC by RTI, horizon {nm.get('horizon', 'not recorded')} at {num(b.settings['control_rate_hz'], 0)} "
            "Hz, tracking each scenario's reference; the stage cost is on the outputs' and the currents' deviations "
            "from the reference, the terminal cost on the state's. The fixed model predicts with the ice curve "
            "throughout. ")
    if em:
        text += (
            "The estimated model has the ice curve scaled in amplitude and slip speed every period so that its slope "
            "at zero slip is the estimated slope and its peak the predicted peak (a zero slope: a frictionless "
            f"model); the slope is capped at {num(em['max_slope'], 2)} s/m, where the slip mode still decays "
            f"within the integrator's {em['rk4_substeps']} RK4 steps per period. The switched model selects one of "
            "three separately built problems by the estimated slope.")
    rep.paragraph(text)
    rows = []
    for r in b.records:
        if not r["controller"].startswith("nmpc"):
            continue
        m = r.get("nmpc_model", {})
        model = (f"slope {num(m['slope_median'], 2)} s/m, peak {num(m['peak_median'], 3)}" if "slope_median" in m
                 else f"{m['switches']} switches" if m.get("switches") else "ice curve")
        rows.append([_lbl(r["controller"]), scenario_label(r["scenario"]), _outcome(r), num(r["distance_m"], 2),
                     num(r["velocity_rms_error_mps"], 3), num(r["drive_current_chatter_A"], 3), model])
    if rows:
        rep.table(["controller", "scenario", "outcome", "distance (m)", "velocity RMS error (m/s)", "drive chatter (A)",
                   "prediction model (median)"], rows, col_widths=[2.4, 1.6, 0.9, 0.5, 0.6, 0.5, 1.2],
                  caption="Every NMPC run.")


def _appendix_certificates(rep: Report, b: Bundle) -> None:
    rep.section("The schedule's stability certificates")
    sc = b.checks["schedule"]
    rows = [[num(c["k_min"], 3), num(c["verified"]), num(c["checks"].get("P_pd"), 2),
             num(min((v for kk, v in c["checks"].items() if kk.startswith("lyapunov")), default=None), 2),
             num(min((v for kk, v in c["checks"].items() if kk.startswith("hurwitz")), default=None), 3)]
            for c in sc["certificates"]]
    rep.table(["slope (s/m)", "CQLF over every blend verified", "positive-definite margin", "Lyapunov margin",
               "decay of the slower end (1/s)"], rows, col_widths=[0.8, 1.2, 1.0, 1.0, 1.0],
              caption="At each frozen slope: one quadratic Lyapunov function for every time-varying blend, re-checked "
                      "outside the solver.")
    ivs = sc.get("intervals", [])
    rate = sc.get("rate")
    rows = [[f"{num(c['k_min'], 3)} to {num(c['k_max'], 3)}", "any" if c["verified"] else "none (infeasible)"]
            for c in ivs]
    if rate:
        rows.append([f"{num(rate['k_min'], 3)} to {num(rate['k_max'], 3)} ({rate['n_intervals']} pieces)",
                     num(rate["value"], spec=".3g") if rate["verified"] else "none"])
    if rows:
        rep.table(["slopes (s/m)", "certified rate of change (s/m per s)"], rows, col_widths=[2.0, 2.0],
                  caption="Changing traction: one quadratic Lyapunov function per interval (any rate), and a "
                          "piecewise-affine one in the slope with a rate bound (rates tried: "
                          + ", ".join(f"{num(t[0], spec='.3g')}{'' if t[1] else ' (fails)'}"
                                      for t in (rate or {}).get("tried", [])) + ").")
    cr = sc.get("course_rates", [])
    if cr:
        rows = [[scenario_label(r["scenario"]), num(r["v_max_mps"], 2), num(r["max_dk_dx_per_m"], 1),
                 num(r["max_dk_dt_per_s"], 1)] for r in cr]
        rep.table(["scenario", "top speed (m/s)", "steepest slope change (s/m per m)", "rate (s/m per s)"], rows,
                  col_widths=[1.8, 0.8, 1.2, 1.0],
                  caption="How fast the traction slope changes on the courses' transitions at the commanded top "
                          "speed (rate = change per metre times speed).")
    rep.paragraph(
        "What is certified: exponential stability of the linearised loop, with the translation and the conserved "
        "combination of momentum and friction impulse removed, for every blend in [0, 1] (any estimator error and any "
        "rate of the blend) and every slope in the stated range with the stated rate. What is not: slopes outside "
        "the range and faster changes, the conserved quantity itself, the 50 Hz sampling and the sensor delay, "
        "current saturation, large tilts, the velocity command (a moving equilibrium) and the probing current.",
        small=True)


def _appendix_numerics(rep: Report, b: Bundle) -> None:
    rep.section("Numerics and provenance")
    ic = b.checks["integrator"]
    st = b.settings
    err = ic["max_abs_error"]
    rep.paragraph(
        f"RK4 with a {num(ic['step_s'] * 1e3, 2)} ms step against a {num(ic['fine_step_s'] * 1e3, 2)} ms step, "
        f"driving across the dry-to-ice transition ({num(ic['x_start_m'], 1)} to {num(ic['x_end_m'], 1)} m): largest "
        f"state difference {num(err['all_states'], spec='.1e')} (position {num(err['x_m'], spec='.1e')} m, tilt "
        f"{num(err['theta_rad'], spec='.1e')} rad, wheel speed {num(err['phi_dot_rad_s'], spec='.1e')} rad/s). "
        f"Transitions between grounds are logistic blends of the two laws over {num(ic['transition_m'], 1)} m. "
        f"Sensor seeds: the scenarios from {st['base_seed']} up; the campaign's from its recorded entropy.", small=True)
    prov = b.session.get("provenance", {})
    machine = b.session.get("machine", {})
    load = machine.get("load_average_after") or []
    rep.paragraph(
        f"Provenance: commit {prov.get('git_commit', 'not recorded')}, Python {prov.get('python', 'not recorded')}; "
        + ", ".join(f"{k} {v}" for k, v in (prov.get("versions") or {}).items() if v)
        + f". Whole study {num(b.session.get('wall_s'), 0, 's', missing='not recorded')} of wall clock on "
        f"{num(machine.get('cpu_count'), missing='an unknown number of')} cores, load average "
        f"{num(load[0] if load else None, 1, missing='not recorded')} at the end (this run; not a result).",
        small=True)


def _appendix_reproduce(rep: Report) -> None:
    rep.section("How to reproduce")
    rep.paragraph(
        "nox -s traction_study runs the scenarios, the sensor ablation, the certificates and the randomized campaign, "
        "writes the bundle (metrics.json, ideal_feedback.json, checks.json, campaign.json, campaign_summary.json, "
        "campaign_runs.json, certificates.json, series.npz, session.json) and renders this report from it; "
        "python -m study.traction_study --quick --out DIR is the continuous-integration setting, and --per-kind N "
        "sets the campaign's draws per kind. nox -s report -- traction_study renders the report again from the "
        "saved bundle without simulating. The result files hold no wall clock: the same study on the same machine "
        "gives the same bytes; timings are in session.json.")
