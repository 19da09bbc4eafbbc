"""The robustness report (``reports/out/robustness.pdf``), rendered from its bundle alone, as a paper.

The bundle (written by ``nox -s robustness``): ``summary.json`` (per controller and surface: runs, falls, success
rate and its Wilson interval, over all draws and over the recoverable ones), ``sensitivity.json`` (logistic fits of
the falls on the drawn quantities), ``estimator.json`` (each controller behind the delay/offset estimator against
the bare one on the same draws), ``delay.json`` (success split by the draw's IMU delay), ``feedback.json`` (the
robot's sensor set against the measured ground speed, paired), ``campaign.json`` (settings, spreads with their
sources, the recoverability counts), ``session.json`` (cluster, wall clock, provenance) and ``runs.parquet`` (one
row per run: only its columns are read, to say whether the runs carry their physical validity).  Every number a
sentence or figure states is read from those files; the report computes no statistic of its own.

Page 1 holds the abstract (question, method, findings with numbers, the caveat) and the comparison of the paper's
reaction-wheel LQR with the NMPC variants and the robust design, over all draws and over the recoverable ones,
with intervals; then method, results, discussion (causes) and conclusion; the appendices hold the full tables,
the per-factor fits, the spreads with their sources, the computation and provenance, and how to reproduce.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

from reports.common import style  # noqa: E402
from reports.common.bundle import read_json  # noqa: E402
from reports.common.figures import apply_rc  # noqa: E402
from reports.common.pdf import Report  # noqa: E402
from reports.common.text import and_list, num, pct  # noqa: E402

__all__ = ["render", "Campaign", "load", "verdict", "success_figure", "falls_figure", "factor_figure",
           "FACTOR_WORDS", "RW", "ROBOT_NMPC"]

SURFACES = ("no_slip", "ice", "frictionless")
"""The campaign's surfaces, in the order of every table and panel."""
RW = "reaction_wheel"
"""The paper's reaction-wheel LQR: the baseline every design beyond the paper is measured against."""
ROBOT_NMPC = "nmpc_rti[offset-free]"
"""The NMPC for the real robot (offset-free, its own estimator, the IMU delay identified)."""
ROBUST = "robust"
"""The robust LMI gain (designed for every traction on the nominal plant)."""
ROBUST_SPREAD = "robust_spread"
"""The robust design certified over (part of) the campaign's spread, where the bundle has it."""
NMPC_VARIANTS = ("nmpc_rti", "nmpc_rti[est]", ROBOT_NMPC, "nmpc_rti[offset-free][delay=1]",
                 "nmpc_rti[offset-free][delay=0]")
"""The NMPC variants, from the bare one to the robot's."""
MAIN = ("baseline", "low_friction", RW, ROBUST, ROBUST_SPREAD, "reaction_wheel[est]") + NMPC_VARIANTS
"""The controllers of the main figures, in their order (those the bundle lacks are left out)."""
IDEAL = "[ideal]"
"""Option of an entry that feeds back the measured ground position and speed (a comparison, not a robot)."""

FACTOR_WORDS: dict[str, str] = {
    "m_P": "body mass",
    "I_P": "body inertia",
    "c_P": "COM height",
    "m_W": "wheel mass",
    "I_W": "wheel inertia",
    "r": "wheel radius",
    "K_t": "motor torque constants",
    "K_f": "gear friction",
    "com_offset_deg": "COM offset",
    "ice_peak_scale": "ice friction peak",
    "ice_shape_scale": "ice slip-speed scale",
    "tilt0_deg": "initial tilt",
    "tilt_rate0_deg_s": "initial tilt rate",
    "tilt_bias_deg": "tilt-sensor bias",
    "imu_delay_ms": "IMU delay",
    "push_impulse_Ns": "push impulse",
    "push_time_s": "push time",
}
"""A drawn quantity of the campaign in words (the logistic fit's ``|x|`` terms read "size of the ...")."""

_METHOD_WORDS = {"ocp": "the exact OCP", "linear_surrogate": "screened by the linear model",
                 "ocp_failed": "left unclassified (solver failed)", "none": "unclassified"}
"""How a draw's recoverability was decided (``recoverability_method``), in words."""


def factor_words(name: str) -> str:
    """A drawn quantity (or its magnitude ``|x|``) in words: ``|com_offset_deg|`` -> ``size of the COM offset``."""
    if name.startswith("|") and name.endswith("|"):
        return "size of the " + factor_words(name[1:-1])
    return FACTOR_WORDS.get(name, name.replace("_", " "))


def _source_words(text: str) -> str:
    """A spread's source as the study wrote it, without references to the code (``(PlantParams.com_offset)``)."""
    text = re.sub(r"\s*\((?:[A-Z]\w*\.\w+|(?:twr|study|mpc)\.[\w.]+)\)", "", text)
    return text.replace("+-", "\u00b1")


# --------------------------------------------------------------------------- #
# the bundle                                                                  #
# --------------------------------------------------------------------------- #

@dataclass(frozen=True)
class Rate:
    """A success rate with its interval (fractions), over ``n`` runs."""

    rate: float
    low: float
    high: float
    n: int

    def text(self, digits: int = 0) -> str:
        """``88 % (76-95 %)``; ``no run`` without runs."""
        if not self.n or math.isnan(self.rate):
            return "no run"
        return f"{pct(self.rate, digits)} ({num(100 * self.low, digits)}-{pct(self.high, digits)})"


@dataclass(frozen=True)
class Campaign:
    """What the report reads from a robustness bundle."""

    summary: dict[tuple[str, str], dict[str, Any]]
    controllers: tuple[str, ...]
    campaign: dict[str, Any]
    session: dict[str, Any]
    sensitivity: list[dict[str, Any]]
    estimator: list[dict[str, Any]]
    delay: list[dict[str, Any]]
    feedback: list[dict[str, Any]]
    run_columns: tuple[str, ...]
    invalid_upright: int = 0
    """Runs that stayed up but left the model's validity (0 where the runs do not record it)."""
    certified: dict[str, Any] | None = None
    """The robust design's certified share of the draws and the success there (``certified.json``, if saved)."""

    def has(self, controller: str) -> bool:
        return controller in self.controllers

    def raw(self, controller: str, surface: str) -> Rate:
        r = self.summary[(controller, surface)]
        return Rate(r["success_rate"], r["ci_low"], r["ci_high"], r["runs"])

    def recoverable(self, controller: str, surface: str) -> Rate:
        r = self.summary[(controller, surface)]
        n = r.get("recoverable_runs") or 0
        if not n:
            return Rate(math.nan, math.nan, math.nan, 0)
        return Rate(r["recoverable_success_rate"], r["recoverable_ci_low"], r["recoverable_ci_high"], n)

    @property
    def classified(self) -> bool:
        """Whether the draws were classified as recoverable or not (the bundle has the counts)."""
        return bool(self.campaign.get("recoverability", {}).get("by_surface"))

    @property
    def validity_recorded(self) -> bool:
        """Whether each run carries its physical validity (contact, friction, motor speed)."""
        return "physically_valid" in self.run_columns

    @property
    def surfaces(self) -> tuple[str, ...]:
        present = {s for _, s in self.summary}
        return tuple(s for s in SURFACES if s in present) + tuple(sorted(present - set(SURFACES)))


def load(bundle_dir: Path) -> Campaign:
    """The report's view of a robustness bundle (missing optional files read as empty)."""
    bundle_dir = Path(bundle_dir)
    summary = read_json(bundle_dir, "summary.json")
    columns = tuple(pq.read_schema(bundle_dir / "runs.parquet").names)

    def optional(name: str) -> list[dict[str, Any]]:
        return read_json(bundle_dir, name) if (bundle_dir / name).exists() else []

    return Campaign(
        summary={(r["controller"], r["surface"]): r for r in summary},
        controllers=tuple(dict.fromkeys(r["controller"] for r in summary)),
        campaign=read_json(bundle_dir, "campaign.json"),
        session=read_json(bundle_dir, "session.json"),
        sensitivity=optional("sensitivity.json"),
        estimator=optional("estimator.json"),
        delay=optional("delay.json"),
        feedback=optional("feedback.json"),
        run_columns=columns,
        invalid_upright=_invalid_upright(bundle_dir / "runs.parquet", columns),
        certified=read_json(bundle_dir, "certified.json") if (bundle_dir / "certified.json").exists() else None,
    )


def _invalid_upright(path: Path, columns: tuple[str, ...]) -> int:
    """How many runs stayed up outside the model's validity (the runs' own flags; 0 if they record none)."""
    if "physically_valid" not in columns:
        return 0
    t = pq.read_table(path, columns=["fell", "physically_valid"]).to_pydict()
    return sum(1 for fell, ok in zip(t["fell"], t["physically_valid"], strict=True) if not fell and ok is False)


# --------------------------------------------------------------------------- #
# comparisons                                                                 #
# --------------------------------------------------------------------------- #

def verdict(new: Rate, ref: Rate) -> str:
    """How ``new`` compares with ``ref``: ``"below"`` / ``"above"`` (the 95 % intervals do not overlap),
    ``"below, within the intervals"`` / ``"above, within the intervals"`` (they overlap: not decided),
    ``"level"`` (the same rate to half a percentage point), or ``"not run"``."""
    if not new.n or not ref.n:
        return "not run"
    if new.high < ref.low:
        return "below"
    if new.low > ref.high:
        return "above"
    if abs(new.rate - ref.rate) < 0.005:
        return "level"
    return ("below" if new.rate < ref.rate else "above") + ", within the intervals"


VERDICTS = ("below", "below, within the intervals", "level", "above, within the intervals", "above", "not run")
"""The outcomes of :func:`verdict`, from the worst to the best (and no comparison)."""


def _surf(s: str) -> str:
    return style.surface_label(s) if s != "ice" else "ice"


def _lbl(name: str) -> str:
    return style.label(name)


def _get(c: Campaign, over: str) -> Any:
    return c.recoverable if over == "recoverable" else c.raw


def _comparison(c: Campaign, name: str, over: str = "recoverable") -> str:
    """How ``name`` does against the RW LQR on every surface, in words (``below the RW LQR on ice; level ...``)."""
    get = _get(c, over)
    by: dict[str, list[str]] = {v: [] for v in VERDICTS}
    for s in c.surfaces:
        by[verdict(get(name, s), get(RW, s))].append(s)
    parts = []
    for v in VERDICTS:
        if not by[v]:
            continue
        where = "every surface" if len(by[v]) == len(c.surfaces) > 1 else and_list([_surf(s) for s in by[v]])
        ref = "it" if parts else "the RW LQR"
        if v == "level":
            parts.append(f"level with {ref} on {where}")
        elif v == "not run":
            parts.append(f"not run on {where}")
        else:
            head, _, tail = v.partition(", ")
            parts.append(f"{head} {ref} on {where}"
                         + (" (intervals overlap)" if tail else " (intervals disjoint)"))
    return "; ".join(parts)


def _rates(c: Campaign, name: str, over: str = "recoverable", digits: int = 0) -> str:
    """``100, 88 and 68 %``: the rates on the campaign's surfaces, in their order."""
    get = _get(c, over)
    vals = [get(name, s) for s in c.surfaces]
    if any(not v.n for v in vals):
        return and_list([pct(v.rate, digits, missing="no run") if v.n else "no run" for v in vals])
    return and_list([num(100 * v.rate, digits) for v in vals]) + " %"


def _share_recoverable(c: Campaign) -> str:
    parts = []
    for r in c.campaign.get("recoverability", {}).get("by_surface", []):
        parts.append(f"{r['recoverable']} of {r['draws']} on {_surf(r['surface'])}")
    return and_list(parts)


def _recoverable_counts(c: Campaign) -> str:
    """``40, 35 and 27 of 40`` (or ``40 of 40, 35 of 41 ...`` where the surfaces have different draws)."""
    rows = {r["surface"]: r for r in c.campaign.get("recoverability", {}).get("by_surface", [])}
    rows_in_order = [rows[s] for s in c.surfaces if s in rows]
    draws = {r["draws"] for r in rows_in_order}
    if len(draws) == 1:
        return and_list([str(r["recoverable"]) for r in rows_in_order]) + f" of {draws.pop()}"
    return and_list([f"{r['recoverable']} of {r['draws']}" for r in rows_in_order])


def _nmpc_runs(c: Campaign) -> int:
    return int(c.campaign.get("nmpc_runs", 0))


ABSTRACT_NAMES: dict[str, str] = {
    ROBOT_NMPC: "The robot NMPC (offset-free, own estimator)",
    ROBUST: "The robust LMI gain",
    ROBUST_SPREAD: "The robust design certified over the spread",
}
"""The designs beyond the paper that page 1 compares with the RW LQR, as the abstract names them."""


def _abstract(c: Campaign) -> str:
    s_words = and_list([_surf(s) for s in c.surfaces])
    n_spreads = len(c.campaign.get("spreads", []))
    parts = [
        "How often does each balancing controller stay up when the robot's masses, motors, sensors, start and a "
        "push differ from its design, and how many falls could no controller prevent? On the reference plant (the "
        f"geared reading of Table 1) a Monte Carlo campaign draws {n_spreads} quantities from sourced spreads "
        f"({c.campaign['runs']} draws per controller and surface, {_nmpc_runs(c)} for the 50 Hz NMPC variants) on "
        f"{s_words} ground, in that order below.",
    ]
    over = "recoverable" if c.classified else "raw"
    if c.classified:
        screened = any(r["by_method"].get("linear_surrogate") for r in c.campaign["recoverability"]["by_surface"])
        parts.append("An optimal control problem on each draw"
                     + (f" (exact on {c.campaign.get('recoverable_exact_draws')} draws per surface, screened "
                        "linearly on the rest)" if screened else "")
                     + " decides whether any input within the current, contact, friction and speed limits recovers "
                     f"it: {_recoverable_counts(c)} do.")
    if c.has(RW):
        parts.append(("Over those draws (all draws in brackets) " if c.classified else "Over all draws ")
                     + f"the paper's RW LQR stays up in {_rates(c, RW, over)}"
                     + (f" ({_rates(c, RW, 'raw')})." if c.classified else "."))
        for name, words in ABSTRACT_NAMES.items():
            if c.has(name):
                parts.append(f"{words}: {_rates(c, name, over)}" + (f" ({_rates(c, name, 'raw')})" if c.classified
                                                                     else "")
                             + f", {_comparison(c, name, over)}.")
        best = _best_nmpc(c, over)
        if best is not None and not c.has(ROBOT_NMPC):
            parts.append(f"The best NMPC variant, the {_lbl(best)}: {_rates(c, best, over)}, "
                         f"{_comparison(c, best, over)}.")
    if not c.validity_recorded:
        validity = "the runs assume the paper's rigid contact and record no physical validity"
    elif c.invalid_upright:
        validity = (f"{c.invalid_upright} upright runs broke the contact, friction or wheel-speed limits and count "
                    "as failures")
    else:
        validity = "no upright run broke the contact, friction or wheel-speed limits"
    caveat = f"Caveat: {_nmpc_runs(c)} NMPC draws per surface give wide intervals; {validity}"
    parts.append(caveat + ("; quick run." if c.campaign.get("quick") else "."))
    return " ".join(parts)


def _best_nmpc(c: Campaign, over: str = "recoverable") -> str | None:
    """The NMPC variant with the highest worst-surface rate (ties: the earlier in :data:`NMPC_VARIANTS`)."""
    get = c.recoverable if over == "recoverable" else c.raw
    best, score = None, -1.0
    for name in NMPC_VARIANTS:
        if not c.has(name):
            continue
        rates = [get(name, s).rate for s in c.surfaces if get(name, s).n]
        if rates and min(rates) > score + 1e-12:
            best, score = name, min(rates)
    return best


# --------------------------------------------------------------------------- #
# figures                                                                     #
# --------------------------------------------------------------------------- #

def _shown(c: Campaign) -> list[str]:
    return [n for n in MAIN if c.has(n)]


def _rows_by_surface(n_rows: int, n_surfaces: int, row_height: float) -> tuple[Any, np.ndarray, np.ndarray]:
    """One panel per surface sharing a row per controller (top to bottom): the figure, its axes, the rows' y."""
    fig, axes = plt.subplots(1, n_surfaces, figsize=(9.5, row_height * n_rows + 1.6), sharey=True,
                             layout="constrained")
    return fig, np.atleast_1d(axes), np.arange(n_rows)[::-1]


def success_figure(c: Campaign) -> Any:
    """Success rate per controller and surface with 95 % intervals: over recoverable draws (filled) and all (open)."""
    names, surfaces = _shown(c), c.surfaces
    fig, axes, y = _rows_by_surface(len(names), len(surfaces), 0.32)
    for ax, s in zip(axes, surfaces, strict=True):
        for yi, name in zip(y, names, strict=True):
            col = style.color(name)
            for rate, dy, filled in ((c.recoverable(name, s), 0.15, True), (c.raw(name, s), -0.15, False)):
                if not rate.n:
                    continue
                err = [[100 * (rate.rate - rate.low)], [100 * (rate.high - rate.rate)]]
                ax.errorbar(100 * rate.rate, yi + dy, xerr=err, fmt="o", color=col, mfc=col if filled else "white",
                            mec=col, ms=4.5, lw=1.1, capsize=2)
        ax.set_xlim(-3, 103)
        ax.set_title(style.surface_label(s), fontsize=9)
        ax.set_xlabel("runs that stayed up (%)")
        ax.grid(axis="y", alpha=0)
    axes[0].set_yticks(y, [style.label(n, capitalise=True) for n in names], fontsize=7)
    handles = [Line2D([], [], marker="o", color="0.2", mfc="0.2", ls="", label="over recoverable draws"),
               Line2D([], [], marker="o", color="0.2", mfc="white", ls="", label="over all draws")]
    if c.classified:
        fig.legend(handles=handles, loc="outside lower center", ncol=2)
    return fig


def _falls_split(r: dict[str, Any]) -> tuple[int, int, int]:
    """A summary row's falls: on recoverable draws, on draws no input recovers, on unclassified draws."""
    rec = int(r.get("recoverable_falls", 0) or 0)
    unrec = int(r.get("unrecoverable_runs", 0) or 0) - int(r.get("unrecoverable_successes", 0) or 0)
    return rec, unrec, int(r["falls"]) - rec - unrec


def falls_figure(c: Campaign) -> Any:
    """Share of runs that fell, split into falls on recoverable draws and on draws no input recovers."""
    names, surfaces = _shown(c), c.surfaces
    fig, axes, y = _rows_by_surface(len(names), len(surfaces), 0.3)
    for ax, s in zip(axes, surfaces, strict=True):
        for yi, name in zip(y, names, strict=True):
            r = c.summary[(name, s)]
            n = r["runs"]
            rec, unrec, other = _falls_split(r)
            left = 0.0
            for value, kw in ((rec, {"color": style.color(name)}),
                              (unrec, {"color": "0.75", "hatch": "////", "edgecolor": "0.4"}),
                              (other, {"color": "0.92", "edgecolor": "0.6"})):
                w = 100.0 * value / n if n else 0.0
                if w > 0:
                    ax.barh(yi, w, left=left, height=0.6, lw=0.4, **kw)
                left += w
        ax.set_xlim(0, 100)
        ax.set_title(style.surface_label(s), fontsize=9)
        ax.set_xlabel("runs that fell (%)")
        ax.grid(axis="y", alpha=0)
    axes[0].set_yticks(y, [style.label(n, capitalise=True) for n in names], fontsize=7)
    handles = [Patch(color="0.35", label="fell on a recoverable draw (the controller's colour)"),
               Patch(facecolor="0.75", hatch="////", edgecolor="0.4", label="fell on a draw no input recovers"),
               Patch(facecolor="0.92", edgecolor="0.6", label="fell on an unclassified draw")]
    fig.legend(handles=handles, loc="outside lower center", ncol=3)
    return fig


def _fitted(c: Campaign, names: list[str]) -> list[dict[str, Any]]:
    order = {n: i for i, n in enumerate(names)}
    rows = [s for s in c.sensitivity if s.get("fitted") and s["controller"] in order]
    return sorted(rows, key=lambda s: (order[s["controller"]], c.surfaces.index(s["surface"])
                                       if s["surface"] in c.surfaces else 99))


def factor_figure(c: Campaign, rows: list[dict[str, Any]]) -> Any:
    """The logistic fit's coefficients (log-odds of a fall, low to high end of each spread) as a map."""
    factors: list[str] = []
    for s in rows:
        for k in s["coefficients"]:
            if k["parameter"] not in factors:
                factors.append(k["parameter"])
    base = [f for f in FACTOR_WORDS if f in factors] + [f for f in factors if f not in FACTOR_WORDS]
    factors = [f for f in base if not f.startswith("|")] + [f for f in base if f.startswith("|")]
    M = np.full((len(rows), len(factors)), np.nan)
    Z = np.zeros_like(M)
    for i, s in enumerate(rows):
        for k in s["coefficients"]:
            j = factors.index(k["parameter"])
            M[i, j], Z[i, j] = k["coef"], (k["z"] if k["z"] is not None and not math.isnan(k["z"]) else 0.0)
    lim = max(1.0, float(np.nanmax(np.abs(M)))) if M.size else 1.0
    fig, ax = plt.subplots(figsize=(9.5, 0.27 * len(rows) + 2.6), layout="constrained")
    im = ax.imshow(M, cmap="RdBu_r", vmin=-lim, vmax=lim, aspect="auto")
    for i in range(M.shape[0]):
        for j in range(M.shape[1]):
            if abs(Z[i, j]) >= 3.0:
                ax.text(j, i, "\u25cf", ha="center", va="center", fontsize=6, color="black")
    ax.set_xticks(range(len(factors)), [factor_words(f) for f in factors], rotation=60, ha="right", fontsize=7)
    ax.set_yticks(range(len(rows)), [f"{style.label(s['controller'], capitalise=True)}, "
                                     f"{style.surface_label(s['surface'])}" for s in rows], fontsize=7)
    ax.grid(False)
    fig.colorbar(im, ax=ax, label="change of the log-odds of a fall (middle to top of the spread)", shrink=0.8)
    return fig


# --------------------------------------------------------------------------- #
# text blocks                                                                 #
# --------------------------------------------------------------------------- #

def _headline_table(rep: Report, c: Campaign) -> None:
    names = [n for n in (RW, ROBUST, ROBUST_SPREAD) + NMPC_VARIANTS if c.has(n)]

    def cell(r: Rate) -> str:
        return "no run" if not r.n else f"{num(100 * r.rate, 0)} ({num(100 * r.low, 0)}-{num(100 * r.high, 0)})"

    rows = []
    for n in names:
        row = [style.label(n, capitalise=True)]
        for s in c.surfaces:
            row += ([cell(c.recoverable(n, s))] if c.classified else []) + [cell(c.raw(n, s))]
        rows.append(row)
    header = ["controller"]
    for s in c.surfaces:
        header += ([f"{_surf(s)}: recoverable (%)"] if c.classified else []) + [f"{_surf(s)}: all (%)"]
    rep.table(header, rows,
              caption="Runs that stayed up, in % with the 95 % Wilson interval, "
              + ("over the draws some admissible input recovers and over all draws, " if c.classified else
                 "over all draws, ")
              + "against the paper's reaction-wheel LQR (first row). The LQR designs ran on "
              f"{c.campaign['runs']} draws per surface, each NMPC variant on the first {_nmpc_runs(c)} of the same "
              "draws.",
              col_widths=[3.0] + [1.0] * (len(header) - 1))


def _physics_paragraph(c: Campaign) -> str:
    info = c.campaign.get("recoverability", {})
    rows = info.get("by_surface", [])
    if not rows:
        return "The draws were not classified as recoverable or not: every rate is over all draws."
    methods = "; ".join(
        f"{_surf(r['surface'])}: " + and_list([f"{k} by {_METHOD_WORDS.get(m, m.replace('_', ' '))}"
                                               for m, k in r["by_method"].items()])
        for r in rows)
    unclassified = sum(r["unclassified"] for r in rows)
    return ("Recoverable draws: " + _share_recoverable(c) + f" (how each verdict was reached: {methods})"
            + (f"; {unclassified} draws are unclassified and count in no recoverable rate." if unclassified else "."))


def _falls_words(c: Campaign, name: str) -> str:
    """``none of 40 runs on no-slip, 5 of 40 on ice (all on draws no input recovers)``, per surface."""
    parts = []
    for s in c.surfaces:
        r = c.summary[(name, s)]
        rec, unrec, other = _falls_split(r)
        if not r["falls"]:
            parts.append(f"none of {r['runs']}{'' if parts else ' runs'} on {_surf(s)}")
            continue
        if not c.classified:
            parts.append(f"{r['falls']} of {r['runs']}{'' if parts else ' runs'} on {_surf(s)}")
            continue
        split = ("all on draws no input recovers" if rec == other == 0 else "all on recoverable draws"
                 if unrec == other == 0 else f"{rec} on recoverable draws, {unrec} on draws no input recovers"
                 + (f", {other} unclassified" if other else ""))
        parts.append(f"{r['falls']} of {r['runs']}{'' if parts else ' runs'} on {_surf(s)} ({split})")
    return and_list(parts)


def _delay_words(c: Campaign, name: str) -> str:
    """``75 % of 4 draws without delay and 100 % of 6 with one period on no-slip; ...`` (from the delay split)."""
    parts = []
    for s in c.surfaces:
        recs = sorted((r for r in c.delay if r["controller"] == name and r["surface"] == s), key=lambda r: r["delay"])
        if len(recs) < 2:
            continue
        words = [f"{pct(r['success_rate'], 0)} of {r['runs']} draws "
                 + ("without delay" if r["delay"] == 0 else "with one period" if r["delay"] == 1 else
                    f"with {r['delay']} periods") for r in recs]
        parts.append(f"{and_list(words)} on {_surf(s)}")
    return "; ".join(parts)


def _physics_only(c: Campaign, name: str) -> bool:
    """Whether every fall of ``name`` is on a draw no admissible input recovers (and it fell at least once)."""
    splits = [_falls_split(c.summary[(name, s)]) for s in c.surfaces]
    return c.classified and any(u for _, u, _ in splits) and all(r == 0 and o == 0 for r, _, o in splits)


def _drivers(c: Campaign, name: str, k: int = 3) -> str:
    """The largest well-determined drivers of ``name``'s falls per surface (|z| >= 3), in words."""
    parts = []
    for s in c.sensitivity:
        if s["controller"] != name or not s.get("fitted"):
            continue
        top = [x for x in s["coefficients"] if x["z"] is not None and abs(x["z"]) >= 3.0][:k]
        if top:
            parts.append(f"on {_surf(s['surface'])} by " + and_list(
                [f"the {'high' if x['coef'] > 0 else 'low'} end of the {factor_words(x['parameter'])}"
                 for x in top]))
    return "; ".join(parts)


def _unrecoverable_successes(c: Campaign) -> list[str]:
    return [f"{_lbl(n)} on {_surf(s)} ({r['unrecoverable_successes']})" for (n, s), r in c.summary.items()
            if r.get("unrecoverable_successes")]


# --------------------------------------------------------------------------- #
# the report                                                                  #
# --------------------------------------------------------------------------- #

def render(bundle_dir: Path) -> Report:
    """The robustness report from its bundle directory alone."""
    apply_rc()
    c = load(Path(bundle_dir))
    quick = bool(c.campaign.get("quick"))
    n_runs = sum(r["runs"] for r in c.summary.values())
    rep = Report("How robust are the balancing controllers to the real robot's spreads?",
                 f"Reference plant: the geared reading of Table 1; {n_runs} closed-loop runs; "
                 + ("quick run (the continuous-integration setting)" if quick else "full run"))
    rep.abstract(_abstract(c))

    # -- 1 introduction --------------------------------------------------------------------------------------
    rep.section("Introduction")
    rep.paragraph(
        "The paper designs its LQRs for one plant, one surface and a start from rest. A real robot differs from "
        "Table 1 by its payload, its motors and gears, its COM offset, the bias and delay of its inertial "
        "measurement unit (IMU), and it is let go by hand and pushed. A success rate over such spreads mixes two "
        "things: how good the controller is, and whether the draw could be recovered at all with 5 A per actuator. "
        "We separate them, and compare the paper's RW LQR on the same draws with the designs beyond the paper: a "
        "robust LMI gain and NMPC variants solved by one real-time iteration (RTI) per period. Table 1 is the "
        "comparison this report is about.")
    if c.has(RW):
        _headline_table(rep, c)

    # -- 2 method ----------------------------------------------------------------------------------------------
    rep.section("Method")
    rep.subsection("Plant, controllers and surfaces")
    rates = f"{num(c.campaign['lqr_rate_hz'], 0)} Hz" if "lqr_rate_hz" in c.campaign else "the paper's rate"
    rep.paragraph(
        "Every controller is designed once, on Table 1's nominal plant under the geared reading, and then run "
        "unchanged on every perturbed plant: the designer does not know the draw. The linear designs (the paper's "
        f"baseline, low-friction and RW LQRs and the robust LMI gain) run at {rates}; the NMPC variants at the "
        f"robot's {num(c.campaign.get('nmpc_rate_hz'), 0)} Hz with one real-time iteration per period: the bare "
        "NMPC, the NMPC behind the delay/offset estimator (delay lines and a tilt-offset state), and the robot NMPC "
        "(offset-free: its own extended Kalman filters estimate the tilt offset that COM offset and sensor bias "
        "produce together, and identify the IMU delay as none or one period; two variants assume a delay instead). "
        "By default every controller sees only what a robot measures: tilt, tilt rate, wheel angle and speed and RW "
        "speed; the ground position and speed are estimated by a steady-state Kalman filter. Entries with the "
        "measured ground speed are a comparison (Appendix C). Surfaces: no-slip ground, the paper's ice law "
        "(Eq. 2, with its peak and slip-speed scale drawn) and frictionless ground. Each run lasts "
        f"{num(c.campaign['duration_s'], 0, 's')}.")
    rep.subsection("Spreads")
    names = [FACTOR_WORDS.get(s["name"], s["name"].replace("_", " ")) for s in c.campaign.get("spreads", [])]
    rep.paragraph(
        f"Uniform spreads of {len(names)} quantities, each with its source (Appendix D): {and_list(names)}. One draw "
        "gives the same plant, sensor errors, start, push and noise seed to every controller and surface, so the "
        "comparisons are paired.")
    rep.subsection("Outcome and the physical limit")
    rep.paragraph(
        "A run succeeds if the tilt stays below 45 deg for the whole run. "
        + ("A draw is recoverable on a surface if some admissible input (drive and RW currents within 5 A, the push "
           "known in advance) brings the draw's plant from its start to an upright equilibrium while the wheels keep "
           "contact, the no-slip floor's friction stays within mu = 1 and the wheels within the drive's no-load "
           "speed: an OCP on the draw, the same problem as the reproduction's recoverability frontier. It is exact "
           f"on the first {num(c.campaign.get('recoverable_exact_draws'), missing='(not recorded)')} draws of each "
           "surface; the others are screened by the linear model's frontier, calibrated on the exact draws, and the "
           "OCP decides those near the boundary. The sensor errors do not enter: a recoverable draw is one the best "
           "possible controller with perfect knowledge recovers. " if c.classified else "")
        + _physics_paragraph(c))
    rep.subsection("Statistics")
    rep.paragraph(
        "Rates carry 95 % Wilson intervals. A new design is called lower or higher than the RW LQR only where the "
        "two intervals are disjoint; otherwise the intervals overlap and the comparison is not decided. What drives "
        "the falls is a logistic "
        "regression of the fall on the drawn quantities per controller and surface, each scaled to -1 to 1 over "
        "its spread (a quantity spread about zero also enters by its size); it is first-order, so interactions are "
        "not resolved, and a cell with fewer than five falls or five successes is not fitted.")

    # -- 3 results ---------------------------------------------------------------------------------------------
    rep.section("Results")
    rep.subsection("Success against the physical limit")
    rep.figure(success_figure(c), _success_caption(c))
    if c.classified:
        rep.figure(falls_figure(c), _falls_caption(c))
        bad = _unrecoverable_successes(c)
        rep.paragraph(
            "No run stayed up on a draw classified as not recoverable, as it must not."
             if not bad else "Runs that stayed up on a draw classified as not recoverable: " + and_list(bad)
             + ". Either the fall is slower than the run, or the verdict is wrong; they are not counted as "
             "recoveries of unrecoverable draws.")
    rep.subsection("The NMPC variants, the estimator and the IMU delay")
    _nmpc_results(rep, c)
    if c.certified:
        _certified_results(rep, c)
    rep.subsection("What drives the falls")
    rows = _fitted(c, _shown(c))
    if rows:
        rep.figure(factor_figure(c, rows),
                   "Logistic fit of the falls on the drawn quantities, per controller and surface (rows): red, the "
                   "high end of a spread falls more; blue, the low end; a dot marks a coefficient at least three "
                   "standard errors from zero. What to see: which few quantities decide each controller's falls. "
                   "Cells with fewer than five falls or successes are not fitted and not shown; the numbers are in "
                   "Appendix B.")
    else:
        rep.paragraph("No controller and surface had five falls and five successes, so no fit was made.")

    # -- 4 discussion ------------------------------------------------------------------------------------------
    rep.section("Discussion")
    _discussion(rep, c)

    # -- 5 conclusion ------------------------------------------------------------------------------------------
    rep.section("Conclusion")
    rep.paragraph(_conclusion(c))

    rep.appendices()
    _appendix_success(rep, c)
    _appendix_factors(rep, c)
    _appendix_pairs(rep, c)
    _appendix_spreads(rep, c)
    _appendix_computation(rep, c)
    _appendix_reproduce(rep, c)
    return rep


def _success_caption(c: Campaign) -> str:
    rw = _lbl(RW)
    text = ("Runs that stayed up per controller (rows, marks in its colour) and surface (panels), with 95 % Wilson "
            "intervals" + (": filled, over the draws some admissible input recovers; open, over all draws. "
                           if c.classified else ". "))
    text += ("What to see: the gap between open and filled marks is the physics (draws no input recovers), the gap "
             f"to 100 % of the filled marks is the controller; compare each row with the {rw}")
    if c.classified and c.has(RW):
        gaps = [(c.recoverable(RW, s).rate - c.raw(RW, s).rate, s) for s in c.surfaces if c.recoverable(RW, s).n]
        if gaps:
            gap, s = max(gaps)
            text += (f" (it rises from {pct(c.raw(RW, s).rate, 0)} over all draws to "
                     f"{pct(c.recoverable(RW, s).rate, 0)} over recoverable ones on {_surf(s)} ground)")
    return text + f". The NMPC variants ran on {_nmpc_runs(c)} draws per surface, hence their wide bars."


def _falls_caption(c: Campaign) -> str:
    text = ("Share of each controller's runs that fell, split by the draw: on a recoverable draw (the controller's "
            "colour: a fall some input would have avoided), on a draw no admissible input recovers (hatched: a fall "
            "no controller avoids), or on an unclassified draw (light).")
    see = []
    for name in (RW, ROBUST, ROBOT_NMPC, "nmpc_rti"):
        if not c.has(name):
            continue
        parts = []
        for s in c.surfaces:
            rec, unrec, _ = _falls_split(c.summary[(name, s)])
            if rec + unrec:
                parts.append(f"{unrec} of {rec + unrec} hatched on {_surf(s)}")
        if parts:
            see.append(f"falls of the {_lbl(name)}: {and_list(parts)}")
    return text + (" What to see: " + "; ".join(see) + "." if see else "")


def _nmpc_results(rep: Report, c: Campaign) -> None:
    alls = [r for r in c.estimator if r["delay"] == "all" and IDEAL not in r["controller"]]
    if alls:
        rep.paragraph(
            "Behind the delay/offset estimator, on the same draws as the bare controller (the draws on which only the "
            "bare one fell / only the estimated one fell in brackets): "
            + "; ".join(f"{_lbl(r['controller'])} on {_surf(r['surface'])} stays up in {pct(r['est_success_rate'], 0)} "
                        f"against {pct(r['bare_success_rate'], 0)} bare ({r['only_bare_fell']} / {r['only_est_fell']})"
                        for r in alls) + ". Appendix C splits them by the draw's IMU delay.")
    rows = []
    for name in [n for n in NMPC_VARIANTS + (RW,) if c.has(n)]:
        recs = [r for r in c.delay if r["controller"] == name]
        if not recs:
            continue
        row = [style.label(name, capitalise=True)]
        for s in c.surfaces:
            cells = [f"{r['delay']}: {pct(r['success_rate'], 0)} of {r['runs']}" for r in recs if r["surface"] == s]
            row.append("; ".join(cells) or "not run")
        rows.append(row)
    if rows:
        rep.table(["controller"] + [style.surface_label(s) for s in c.surfaces], rows,
                  caption="Runs that stayed up, split by the draw's IMU delay in 50 Hz periods (0: none, 1: one "
                          "period, 20 ms); the RW LQR on the same split for comparison. The robot NMPC identifies "
                          "the delay; its two variants assume one period or none.",
                  col_widths=[3.2, 2.0, 2.0, 2.0])


def _covered_words(c: Campaign) -> str:
    """``12 of 40 draws on no-slip (30 %), ...``: the draws the robust design's certificate covers."""
    shares = [x for x in (c.certified or {}).get("shares", []) if "covered" in x and "draws" in x]
    return and_list([f"{x['covered']} of {x['draws']} draws on {_surf(x['surface'])} "
                     f"({pct(x.get('covered_share'), 0)})" for x in shares])


def _certified_results(rep: Report, c: Campaign) -> None:
    cert = c.certified or {}
    name = cert.get("controller", ROBUST_SPREAD)
    rep.subsection("Where the robust design is certified")
    falls = cert.get("robust_falls_without_push")
    rep.paragraph(
        f"The certificate of the {_lbl(name)} covers a draw when its plant lies in the certified polytope, its ice "
        "law in the certified traction sector and its start in the certified set about its offset's steady state. "
        f"It covers {_covered_words(c) or 'no draw'}. The covered runs still carry what the certificate does not "
        "bound (sensor noise and drift, the IMU delay, the push and the terms the linear model leaves out), so a fall "
        "there is not by itself a failure of the certificate"
        + ("." if falls is None else
           f"; on covered draws without a push the certified design fell {falls} times"
           + (": each is a case against the certificate, to be examined." if falls else ", as the certificate says."))
    )
    rows = []
    for r in cert.get("controllers", []):
        if IDEAL in r["controller"] or r["surface"] not in c.surfaces:
            continue
        covered = Rate(r.get("covered_success_rate", math.nan), r.get("covered_ci_low", math.nan),
                       r.get("covered_ci_high", math.nan), int(r.get("covered_runs", 0) or 0))
        rows.append([style.label(r["controller"], capitalise=True), style.surface_label(r["surface"]),
                     pct(r.get("success_rate"), 0), num(r.get("covered_runs")), covered.text(),
                     num(r.get("covered_without_push_runs")),
                     pct(r.get("covered_without_push_success_rate"), 0, missing="no run")])
    if rows:
        rep.table(["controller", "surface", "stayed up, all draws", "covered runs", "stayed up there (95 % interval)",
                   "covered runs without a push", "stayed up there"], rows,
                  caption="Success on the draws the robust design's certificate covers (the same draws for every "
                          "controller), beside the rate on all draws.",
                  col_widths=[2.8, 1.2, 1.0, 0.9, 1.6, 1.0, 1.0])


def _discussion(rep: Report, c: Campaign) -> None:
    rep.paragraph(
        "The causes below are read from the campaign: which draws are recoverable (the physics), which falls happen "
        "on recoverable draws (the controller), and which drawn quantities separate falls from successes (the "
        "logistic fit). Each paragraph is one controller.")
    if c.has(RW):
        words = _drivers(c, RW)
        rep.paragraph(
            f"<b>The paper's reaction-wheel LQR</b> fell in {_falls_words(c, RW)}. "
            + ("Every one of its falls is on a draw no admissible input recovers: they are the physics (the start "
               "and the push beyond what 5 A on the RW and the drive can catch), not the controller. "
               if _physics_only(c, RW) else "")
            + (f"Its falls are driven {words}." if words else "No drawn quantity separates its falls with three "
               "standard errors (too few falls to fit, or none dominant)."))
    for name, what in ((ROBUST, "Designed for every traction on the nominal plant, it knows nothing of the "
                        "parameter spreads, the offsets or the delay."),
                       (ROBUST_SPREAD, "Its certificate covers part of the campaign's draws"
                        + (f": {_covered_words(c)}." if _covered_words(c) else ".")),
                       ("nmpc_rti", "It has no model of the COM offset, the sensor bias or the IMU delay: it "
                        "predicts from the measured tilt as if it were true and current."),
                       ("nmpc_rti[est]", "The NMPC receives a tilt corrected for the offset and predicted over one "
                        "period of delay."),
                       (ROBOT_NMPC, "It estimates the tilt offset and the IMU delay itself, and solves from that "
                        "estimate."),
                       ("nmpc_rti[offset-free][delay=1]", "The robot NMPC with the IMU delay fixed at one period "
                        "(the datasheet's 20 ms) instead of identified: it predicts over a delay that some draws do "
                        "not have."),
                       ("nmpc_rti[offset-free][delay=0]", "The robot NMPC with no IMU delay assumed: it ignores the "
                        "delay the other draws have.")):
        if not c.has(name):
            continue
        words = _drivers(c, name)
        rep.paragraph(
            f"<b>{style.label(name, capitalise=True)}.</b> {what} It fell in {_falls_words(c, name)}. "
            + ("Every one of its falls is on a draw no admissible input recovers. " if _physics_only(c, name) else "")
            + (f"Against the RW LQR over recoverable draws: {_comparison(c, name)}. " if c.classified and c.has(RW)
               else "")
            + (f"Its falls are driven {words}." if words else "No drawn quantity separates its falls with three "
               "standard errors at this number of runs.")
            + (f" By the draw's IMU delay it stays up in {_delay_words(c, name)}." if name in NMPC_VARIANTS
               and _delay_words(c, name) else ""))
    cost = sorted([r for r in c.feedback if r["surface"] in c.surfaces and abs(r.get("cost_success_rate", 0.0)) > 0],
                  key=lambda r: -abs(r["cost_success_rate"]))
    rep.paragraph(
        "<b>The robot's sensors.</b> "
        + ("Feeding back the measured ground position and speed instead of the robot's estimate, on the same draws, "
           + and_list([f"{'raises' if r['cost_success_rate'] > 0 else 'lowers'} the rate of the "
                       f"{_lbl(r['controller'])} on {_surf(r['surface'])} by "
                       f"{num(abs(100 * r['cost_success_rate']), 0)} points"
                       for r in cost[:6]])
           + (" (the largest changes; every pair in Appendix C)." if len(cost) > 6 else " (Appendix C).")
           if cost else "Feeding back the measured ground position and speed instead of the robot's estimate changes "
           "no success rate on the paired draws (Appendix C)."))
    if not c.validity_recorded:
        rep.paragraph(
            "<b>What the rates do not check.</b> The runs use the paper's rigid contact model, without the motors' "
            "back-EMF, and record no physical validity: a run that stays up might have needed the wheels to pull "
            "on the ground, more friction than the floor gives, or a wheel speed beyond the drive's no-load speed. "
            "The recoverability verdicts do respect those limits, so a controller can succeed on a draw counted as "
            "recoverable in a way the physical model would not allow; the success rates are upper bounds in that "
            "sense.")
    else:
        rep.paragraph(
            "<b>What the rates check.</b> The runs use the paper's rigid contact model, without the motors' "
            "back-EMF, and each is checked against the physics that model assumes: the wheels keep contact, the "
            "no-slip floor's friction stays within its coefficient, and the wheels turn slower than the drive's "
            f"no-load speed. A run that stayed up outside these limits counts as a failure in every rate: "
            f"{c.invalid_upright} such run{'' if c.invalid_upright == 1 else 's'} in this campaign.")


def _conclusion(c: Campaign) -> str:
    if not c.has(RW):
        return "The bundle holds no run of the paper's reaction-wheel LQR, so no comparison is drawn."
    over = "recoverable" if c.classified else "raw"
    get = _get(c, over)
    beyond = [n for n in (ROBOT_NMPC, ROBUST, ROBUST_SPREAD) + NMPC_VARIANTS if c.has(n)]
    beats = [n for n in beyond if any(verdict(get(n, s), get(RW, s)) == "above" for s in c.surfaces)]
    parts = [f"Over {'recoverable' if c.classified else 'all'} draws the paper's RW LQR stays up in "
             f"{_rates(c, RW, over)} on {and_list([_surf(s) for s in c.surfaces])} ground."]
    if beats:
        parts.append(f"Decidedly above it (disjoint intervals) on some surface: {and_list([_lbl(n) for n in beats])}.")
    else:
        parts.append("No design beyond the paper is decidedly above it (disjoint intervals) on any surface: the "
                     "paper's controller remains the one to beat.")
    for name in (ROBOT_NMPC, ROBUST, ROBUST_SPREAD):
        if c.has(name):
            parts.append(f"The {_lbl(name)} is {_comparison(c, name, over)}.")
    if c.classified:
        parts.append("A success rate over all draws understates every controller where the campaign draws starts "
                     "no input recovers; the rate over recoverable draws is the one that measures the controller.")
    parts.append(f"With {_nmpc_runs(c)} NMPC runs per surface the NMPC comparisons are decided only where the gap "
                 "is large; a longer campaign narrows the intervals (Appendix F).")
    return " ".join(parts)


# --------------------------------------------------------------------------- #
# appendices                                                                  #
# --------------------------------------------------------------------------- #

def _appendix_success(rep: Report, c: Campaign) -> None:
    rep.section("Every controller and surface")
    rows = []
    for (name, s), r in c.summary.items():
        rows.append([style.label(name, capitalise=True), style.surface_label(s), r["runs"], r["falls"],
                     c.raw(name, s).text(1), r.get("recoverable_runs", "not classified"),
                     c.recoverable(name, s).text(1) if c.classified else "not classified",
                     num(r.get("max_tilt_deg_median"), 1, missing="every run fell"),
                     num(r.get("settling_time_5pct_s_median"), 2, missing="none settled"),
                     num(r.get("peak_drive_current_A_p95"), 1, missing="every run fell"),
                     num(r.get("peak_rw_current_A_p95"), 1, missing="every run fell")])
    rep.table(["controller", "surface", "runs", "falls", "stayed up (95 % interval)", "recoverable runs",
               "stayed up there (95 % interval)", "largest tilt, median (deg)", "5 % settling time, median (s)",
               "drive current, 95th percentile (A)", "RW current, 95th percentile (A)"], rows,
              caption="Every entry of the campaign. The outcome columns are over the runs that stayed up (settling: "
                      "into 5 % of the initial deviation about the perturbed body's balance tilt). Entries with "
                      "the measured ground speed are comparisons, not robots.",
              col_widths=[2.6, 1.2, 0.6, 0.6, 1.5, 1.0, 1.5, 0.9, 0.9, 0.9, 0.9])


def _appendix_factors(rep: Report, c: Campaign) -> None:
    rep.section("What drives the falls, per factor")
    rows = []
    for s in c.sensitivity:
        if not s.get("fitted"):
            continue
        top = [x for x in s["coefficients"] if x["z"] is not None and abs(x["z"]) >= 3.0][:4]
        rows.append([style.label(s["controller"], capitalise=True), style.surface_label(s["surface"]),
                     f"{s['falls']} of {s['runs']}",
                     "; ".join(f"{factor_words(x['parameter'])} {num(x['coef'], 1, signed=True)} \u00b1 "
                               f"{num(x['se'], 1)}" for x in top) or "none at three standard errors"])
    if rows:
        rep.table(["controller", "surface", "falls", "largest well-determined drivers: coefficient \u00b1 standard "
                   "error"], rows,
                  caption="Logistic fit of the falls: a coefficient is the change of the log-odds of a fall from the "
                          "middle to the top of the quantity's spread (positive: the high end falls more); at most "
                          "four per row, those at least three standard errors from zero, largest first.",
                  col_widths=[2.6, 1.3, 0.9, 5.0])
    skipped = [s for s in c.sensitivity if not s.get("fitted")]
    if skipped:
        rep.paragraph("Not fitted (fewer than five falls or five successes): " + "; ".join(
            f"{_lbl(s['controller'])} on {_surf(s['surface'])} ({s['falls']} of {s['runs']} fell)"
            for s in skipped) + ".", small=True)


def _appendix_pairs(rep: Report, c: Campaign) -> None:
    rep.section("Paired comparisons: the estimator and the robot's sensors")
    if c.estimator:
        rows = []
        for r in c.estimator:
            d = r["delay"]
            rows.append([style.label(r["controller"], capitalise=True), style.surface_label(r["surface"]),
                         "all draws" if d == "all" else f"{d} period{'s' if d != 1 else ''}", r["pairs"],
                         f"{pct(r['bare_success_rate'], 0)} at {num(r['bare_rate_hz'], 0)} Hz",
                         f"{pct(r['est_success_rate'], 0)} at {num(r['est_rate_hz'], 0)} Hz",
                         f"{r['only_bare_fell']} / {r['only_est_fell']}",
                         num(r["mcnemar_p"], spec=".2g", missing="no discordant pair")])
        rep.table(["entry", "surface", "IMU delay", "pairs", "bare: stayed up", "behind the estimator",
                   "only bare / only estimated fell", "McNemar p"], rows,
                  caption="Each controller behind the delay/offset estimator against the bare one on the same draws, "
                          "over all draws and by the draw's IMU delay (the estimator assumes one period). The bare RW "
                          "LQR runs at its own rate, its estimated entry at 50 Hz: a different loop.",
                  col_widths=[2.8, 1.2, 1.0, 0.6, 1.3, 1.3, 1.2, 1.1])
    if c.feedback:
        rows = [[style.label(r["controller"], capitalise=True), style.surface_label(r["surface"]), r["pairs"],
                 Rate(r["robot_success_rate"], r["robot_ci_low"], r["robot_ci_high"], r["pairs"]).text(),
                 Rate(r["ideal_success_rate"], r["ideal_ci_low"], r["ideal_ci_high"], r["pairs"]).text(),
                 num(100 * r["cost_success_rate"], 0, signed=True),
                 num(r["mcnemar_p"], spec=".2g", missing="no discordant pair")] for r in c.feedback]
        rep.table(["controller", "surface", "pairs", "robot's sensors: stayed up", "measured ground speed",
                   "cost (points)", "McNemar p"], rows,
                  caption="What the robot's sensor set costs: each controller with the estimated ground position and "
                          "speed (its default entry) and with the measured ones, on the same draws.",
                  col_widths=[2.8, 1.2, 0.6, 1.8, 1.8, 0.9, 1.1])


def _appendix_spreads(rep: Report, c: Campaign) -> None:
    rep.section("The spreads and their sources")
    rows = [[FACTOR_WORDS.get(s["name"], s["name"].replace("_", " ")), s["range"].replace("+-", "\u00b1"),
             _source_words(s["source"])] for s in c.campaign.get("spreads", [])]
    rep.table(["quantity", "range", "source or reason"], rows,
              caption="Uniform spreads. Relative ranges are factors on Table 1's values under the geared reading; the "
                      "motor torque and gear friction factors scale the drive's and the RW's constants together.",
              col_widths=[1.5, 1.4, 6.0])
    ss = c.campaign.get("seed_sequence", {})
    rep.paragraph(
        f"Draws: a seed sequence with root entropy {ss.get('entropy')}, draw i from its child i, the same draw for "
        "every controller and surface; a run is a pure function of its controller, surface, draw and seed, so the "
        "results do not depend on the number of workers or the order of the tasks.", small=True)


def _appendix_computation(rep: Report, c: Campaign) -> None:
    rep.section("Computation and provenance")
    s = c.session
    eng = s.get("engine") or {}
    det = s.get("details") or {}
    machine = s.get("machine") or {}
    load = machine.get("load_average_after") or []
    rep.paragraph(
        f"Dask cluster {'(local)' if eng.get('local_cluster') else 'at a given scheduler'} with "
        f"{num(eng.get('workers'), missing='an unrecorded number of')} workers: {num(det.get('runs'))} runs in "
        f"{num(det.get('tasks'))} tasks took {num(det.get('campaign_wall_s'), 1, 's', missing='a time not recorded')}"
        f" ({num(det.get('runs_per_s'), 1, 'runs/s', missing='rate not recorded')}, compilation included) on "
        f"{num(machine.get('cpu_count'), missing='an unknown number of')} cores with load average "
        f"{num(load[0] if load else None, 1, missing='not recorded')} (1 min) at the end. Wall-clock figures are of "
        "this run on a shared machine, not results; the result files hold none.", small=True)
    prov = s.get("provenance") or {}
    rep.paragraph(
        f"Provenance: commit {prov.get('git_commit', 'not recorded')}, Python {prov.get('python', 'not recorded')}"
        + "".join(f", {k} {v}" for k, v in (prov.get("versions") or {}).items() if v)
        + f". Whole session {num(s.get('wall_s'), 0, 's', missing='time not recorded')} of wall clock.", small=True)


def _appendix_reproduce(rep: Report, c: Campaign) -> None:
    rep.section("How to reproduce")
    rep.paragraph(
        "nox -s robustness runs the campaign with its default settings, writes the bundle (summary.json, "
        "sensitivity.json, estimator.json, delay.json, feedback.json, campaign.json, runs.parquet, "
        "recoverability.parquet, timings.parquet, session.json) into reports/out/robustness and renders this report "
        "from it. nox -s robustness -- --quick is the continuous-integration setting; -- --runs N and --nmpc-runs N "
        "set the draws, --spread NAME=LOW:HIGH changes one spread, --seed N the root entropy, --scheduler ADDRESS "
        "runs on an existing Dask cluster. nox -s report -- robustness renders the report again from the saved "
        "bundle without simulating. This report's settings: "
        f"{c.campaign['runs']} draws per controller and surface, {_nmpc_runs(c)} for each 50 Hz entry, "
        f"{num(c.campaign['duration_s'], 0, 's')} runs, root entropy {c.campaign.get('entropy')}. The same settings on "
        "the same machine give the same result files byte for byte; the wall clock is in session.json only.")
