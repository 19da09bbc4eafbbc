"""Figures of the paper reproduction (Figs. 4-9 and the recoverability map), from saved bundle files.

Plotting only: every function takes data read from a bundle (:class:`RunData`, plain records) and returns a
Matplotlib figure.  Colours (one per controller), line styles (one per surface), time axes fitted to the
transient, legends outside the data and the marks of falls and of runs outside their model's validity come from
:mod:`reports.common.style` and :mod:`reports.common.figures`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter  # noqa: E402
from matplotlib.transforms import offset_copy  # noqa: E402

from reports.common import figures as cf  # noqa: E402
from reports.common.bundle import read_arrays  # noqa: E402
from reports.common.figures import Trace, coinciding_groups  # noqa: E402
from reports.common.style import REFERENCE_COLOR, color, label, look, surface_label  # noqa: E402

__all__ = [
    "RunData",
    "load_run",
    "trace",
    "invalid_note",
    "INVALID_ALPHA",
    "coinciding",
    "friction_curves",
    "tilt_panels",
    "controller_legend",
    "torques_no_slip",
    "slip_on_ice",
    "recoverability_map",
    "MAIN_RESULT_WIDTH_IN",
]

cf.apply_rc()

INVALID_ALPHA = cf.INVALID_ALPHA
"""Opacity of a run after it left its model's validity (drawn faded: it is no result)."""
MAIN_RESULT_WIDTH_IN = 6.8
"""Width of the main-result figure (inches): about 1000 px at 150 dpi."""


@dataclass(frozen=True)
class RunData:
    """One saved run: the channels the figures use and its outcome."""

    interpretation: str
    controller: str
    surface: str
    t: np.ndarray
    theta_deg: np.ndarray
    T_M: np.ndarray
    T_R: np.ndarray
    v_r: np.ndarray
    mu: np.ndarray
    fell: bool
    t_fall: float | None
    fall_angle_deg: float
    duration_s: float
    model: str = "paper"
    physically_valid: bool = True
    violations: tuple[Mapping[str, Any], ...] = field(default=())
    """``[{"name", "t_s"}]``: each violation of the model's validity and when it first happened."""


def load_run(path: str | Path) -> RunData:
    """A run from its NPZ (``SimResult.save_npz`` format: channels and a metadata block)."""
    a, meta = read_arrays(path)
    cfg = meta.get("sim_config", {})
    validity = meta.get("validity", {})
    return RunData(
        interpretation=str(meta.get("interpretation", "")),
        controller=str(meta["controller"]),
        surface=str(meta["surface"]),
        t=a["t"],
        theta_deg=np.rad2deg(a["theta"]),
        T_M=a["T_M"],
        T_R=a["T_R"],
        v_r=a["v_r"],
        mu=a["mu"],
        fell=bool(meta["fell"]),
        t_fall=meta.get("t_fall"),
        fall_angle_deg=float(cfg.get("fall_angle_deg", 45.0)),
        duration_s=float(cfg.get("duration_s", a["t"][-1])),
        model=("physical" if meta.get("contact") is not None and meta.get("drive") is not None else
               "paper" if meta.get("contact") is None and meta.get("drive") is None else "other"),
        physically_valid=bool(validity.get("physically_valid", True)),
        violations=tuple(dict(v) for v in validity.get("validity_violations", [])),
    )


def trace(run: RunData, channel: str = "theta_deg", surface: bool = False, label_text: str | None = None) -> Trace:
    """The :class:`reports.common.figures.Trace` of one run's ``channel`` (with the run's surface if ``surface``)."""
    return Trace(run.controller, run.t, getattr(run, channel), run.surface if surface else None, label_text,
                 run.fell, run.t_fall if run.t_fall is not None else (float(run.t[-1]) if run.fell else None),
                 run.physically_valid, run.violations)


def invalid_note(runs: Sequence[RunData]) -> str:
    """The caption sentence for figures with runs outside their model's validity ("" if none)."""
    return cf.Caption("").invalid([trace(r) for r in runs]).text()


def coinciding(
    runs: Sequence[RunData], channel: str = "theta_deg", tol: float = 0.05, t_max: float | None = None
) -> list[cf.Coincidence]:
    """Groups of runs whose ``channel`` agrees within ``tol`` over their common time (up to ``t_max``)."""
    return coinciding_groups([trace(r, channel) for r in runs], tol, t_max)


def friction_curves(curves: Mapping[str, Mapping[str, np.ndarray]], labels: Mapping[str, str],
                    styles: Mapping[str, Any] | None = None) -> plt.Figure:
    """Fig. 4: friction coefficient against relative wheel velocity (the paper's law bold, alternatives thin)."""
    fig, ax = plt.subplots(figsize=(6.0, 3.2), layout="constrained")
    for i, (name, c) in enumerate(curves.items()):
        ls = (styles or {}).get(name, "-" if i == 0 else "--")
        ax.plot(c["v_r"], c["mu"], color="k" if i == 0 else "0.45", lw=2.0 if i == 0 else 1.1, ls=ls,
                label=labels.get(name, name.replace("_", " ")))
    ax.axhline(0, color=REFERENCE_COLOR, lw=0.5)
    ax.axvline(0, color=REFERENCE_COLOR, lw=0.5)
    ax.set_xlabel("relative wheel velocity $v_r = r\\dot\\phi - \\dot x$ (m/s)")
    ax.set_ylabel("friction coefficient $\\mu$")
    cf.legend_below(fig, [ax])
    return fig


def _shared_window(traces: Sequence[Trace], minimum: float = 0.5) -> float:
    """End of a time axis fitted to the transient: every curve within 2 % of its largest swing plus 2 % of the
    largest starting value of its final value (a run that fell: its fall), plus a quarter."""
    y0 = max(abs(float(t.y[0])) for t in traces)
    return cf.transient_end(traces, band=0.02, atol=max(0.05, 0.02 * y0), margin=0.25, minimum=minimum)


FAST_RATIO = 10.0
"""A time axis is fitted to the fast part of the transient when the full settling takes this many times longer."""
TAIL_MATTERS = 0.1
"""A tail panel is drawn when some curve moves by more than this fraction of the largest starting value after the
fitted window (a slow drift or instability the window would hide)."""


def _tail_matters(traces: Sequence[Trace], window: float) -> bool:
    y0 = max(abs(float(t.y[0])) for t in traces) or 1.0
    for t in traces:
        after = t.y[t.t > window]
        if after.size and float(np.ptp(after)) > TAIL_MATTERS * y0:
            return True
    return False


def tilt_panels(panels: Sequence[tuple[str, Sequence[RunData]]], title: str | None = None, *,
                width_in: float = MAIN_RESULT_WIDTH_IN, height_in: float = 2.9, minimum_s: float = 0.5,
                tail: bool | None = None) -> tuple[plt.Figure, float]:
    """Tilt responses, one panel per ``(panel title, runs)``, on one time axis fitted to the transient.

    Each controller has its colour; a fall is a cross; a run's part after it left its model's validity is faded
    after an open diamond.  A lower row shows the whole runs where something happens after the window
    (``tail=None``: decided by :data:`TAIL_MATTERS`).  Returns the figure and the end of the time axis (s).
    """
    traces = [[trace(r) for r in runs] for _, runs in panels]
    every = [t for ts in traces for t in ts]
    if not every:
        raise ValueError("tilt_panels of no run")
    window = _shared_window(every, minimum_s)
    # a fast transient drawn on an axis made long by one slow swing: fit the axis to the fast part, the tail below
    y0 = max(abs(float(t.y[0])) for t in every)
    fast = cf.transient_end(every, band=0.02, atol=0.25 * y0, margin=0.5, minimum=0.0)
    if window > FAST_RATIO * fast:
        window = fast
    tail = tail if tail is not None else _tail_matters(every, window)
    rows = 2 if tail else 1
    fig, axes = plt.subplots(rows, len(panels), figsize=(width_in, height_in * (1.45 if tail else 1.0)),
                             sharey="row", squeeze=False, layout="constrained",
                             gridspec_kw={"height_ratios": [2.2, 1]} if tail else None)
    lo = min(-5.0, min(float(np.min(t.y[t.t <= window + 1e-12])) for t in every) - 1.0)
    fall = max(abs(r.fall_angle_deg) for _, runs in panels for r in runs)
    for j, ((name, _), ts) in enumerate(zip(panels, traces, strict=True)):
        ax = axes[0, j]
        cf.draw_traces(ax, ts, t_end=window)
        ax.axhline(0.0, color=REFERENCE_COLOR, lw=0.5)
        ax.set_xlim(0.0, window)
        ax.set_ylim(lo, min(fall, 50.0) + 2.0)
        ax.set_title(name, fontsize=8.5)
        ax.set_xlabel("time (s)")
        if tail:
            az = axes[1, j]
            cf.draw_traces(az, ts)
            t_end = max(float(t.t[-1]) for t in ts)
            az.axvspan(0.0, window, color="0.92", lw=0, zorder=0)
            az.axhline(0.0, color=REFERENCE_COLOR, lw=0.5)
            az.set_xlim(0.0, t_end)
            az.set_xlabel("time (s), whole run")
    axes[0, 0].set_ylabel("tilt $\\theta$ (deg)")
    if tail:
        axes[1, 0].set_ylabel("tilt (deg)")
    if title:
        fig.suptitle(title, fontsize=9)
    controller_legend(fig, every)
    return fig, window


def controller_legend(fig: plt.Figure, traces: Sequence[Trace], ncol: int | None = None) -> Any:
    """One legend entry per controller (falls and invalid runs explained once, by their marks), below the axes."""
    from matplotlib.lines import Line2D

    names = list(dict.fromkeys(t.name for t in traces))
    handles = [Line2D([], [], **look(n, None, 1.6, label(n, capitalise=True)).kwargs()) for n in names]
    if any(t.fell for t in traces):
        handles.append(Line2D([], [], ls="", marker="x", color="0.3", ms=7, mew=2, label="fall"))
    if any(t.invalid_from is not None for t in traces):
        handles.append(Line2D([], [], color="0.3", alpha=INVALID_ALPHA, marker="D", mfc="white", mec="0.3", ms=5,
                              label="faded after the diamond: physically invalid, no result"))
    return fig.legend(handles=handles, loc="outside lower center", ncol=ncol or min(len(handles), 4))


def torques_no_slip(runs: Sequence[RunData], early_s: float = 0.02, zoom_s: float = 0.1) -> tuple[plt.Figure, float]:
    """Fig. 7: drive and RW output torques on no-slip: the first ``zoom_s`` and the transient.

    Returns the figure and the end of the right-hand time axis (s).
    """
    tilt = [trace(r) for r in runs]
    window = _shared_window(tilt, 0.5)
    fig, axes = plt.subplots(2, 2, figsize=(6.8, 4.4), sharey="row", layout="constrained")
    for row, channel in enumerate(("T_M", "T_R")):
        ts = [trace(r, channel) for r in runs]
        for col, t_end in enumerate((zoom_s, window)):
            ax = axes[row, col]
            cf.draw_traces(ax, ts, t_end=t_end, mark_falls=False)
            ax.set_xlim(0.0, t_end)
            ax.axvline(early_s, color="k", ls=":", lw=0.8)
            ax.axhline(0.0, color=REFERENCE_COLOR, lw=0.5)
            if row == 1:
                ax.set_xlabel("time (s)")
    axes[0, 0].set_title(f"first {zoom_s:g} s (dotted: {early_s:g} s)", fontsize=8.5)
    axes[0, 1].set_title(f"first {window:.2g} s", fontsize=8.5)
    axes[0, 0].set_ylabel("drive torque $T_M$ (N m)")
    axes[1, 0].set_ylabel("RW torque $T_R$ (N m)")
    controller_legend(fig, [trace(r) for r in runs])
    return fig, window


def slip_on_ice(runs: Sequence[RunData]) -> tuple[plt.Figure, float]:
    """Relative wheel velocity and traction coefficient on the ice-like surface, over the transient."""
    window = _shared_window([trace(r) for r in runs], 0.5)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.4, 3.8), sharex=True, layout="constrained")
    cf.draw_traces(a1, [trace(r, "v_r") for r in runs], t_end=window)
    cf.draw_traces(a2, [trace(r, "mu") for r in runs], t_end=window)
    for a in (a1, a2):
        a.axhline(0.0, color=REFERENCE_COLOR, lw=0.5)
        a.set_xlim(0.0, window)
    a1.set_ylabel("slip velocity $v_r$ (m/s)")
    a2.set_ylabel("traction $\\mu$")
    a2.set_xlabel("time (s)")
    controller_legend(fig, [trace(r) for r in runs])
    return fig, window


_MARKERS = ("o", "s", "^", "D", "v", "P", "X")

BOUNDS = ("any_input", "linear_bound", "constant_max_current")
"""``controller`` values of frontier records that are bounds or cross-checks, not controllers."""


def is_controller(record: Mapping[str, Any]) -> bool:
    """A frontier record of a controller's own largest recovered tilt (not the frontier or a cross-check)."""
    return record["controller"] not in BOUNDS


def frontier_method(records: Sequence[Mapping[str, Any]]) -> str | None:
    """The any-input method the map contours: optimal control (``ocp...``) if present, else the most common one."""
    methods = [r["method"] for r in records if r["controller"] == "any_input"]
    if not methods:
        return None
    ocp = sorted({m for m in methods if m.startswith("ocp")})
    if ocp:
        return max(ocp, key=methods.count)
    return max(sorted(set(methods)), key=methods.count)


def recoverability_map(
    records: Sequence[Mapping[str, Any]], readings: Mapping[str, tuple[float, float]], tilt_deg: float = 10.0
) -> plt.Figure:
    """The recoverability map: any-input frontier contours over (peak drive torque, gear-friction scale).

    One panel per (surface, actuators).  Filled contours: the largest tilt
    (deg) from which some admissible input recovers (``controller ==
    "any_input"``); bold line: the ``tilt_deg`` contour.  Each named reading
    is marked at its (peak drive torque, gear-friction scale); a controller's
    marker where it recovers from ``tilt_deg`` (filled) or not (open).
    The friction axis is symmetric-logarithmic (0 is on it).
    """
    named_ctrl = [
        r
        for r in records
        if r.get("interpretation") is not None and is_controller(r) and r["max_recovered_tilt_deg"] is not None
    ]
    records = [r for r in records if r.get("interpretation") is None]  # the grid (named-reading points are extra)
    all_ctrls = sorted({r["controller"] for r in records + named_ctrl if is_controller(r)})
    keys = sorted({(r["surface"], r["actuators"]) for r in records}, key=lambda k: (k[0] != "ice", k[1] != "drive"))
    fig, axes = plt.subplots(
        len({k[0] for k in keys}) or 1,
        len({k[1] for k in keys}) or 1,
        figsize=(7.4, 6.8),
        squeeze=False,
        sharex=True,
        sharey=True,
    )
    method = frontier_method(records)
    surfaces = sorted({k[0] for k in keys}, key=lambda s: s != "ice")
    acts = sorted({k[1] for k in keys}, key=lambda a: a != "drive")
    levels = [0, 2, 4, 6, 8, 10, 15, 20, 30, 45]
    cs = None
    for i, s in enumerate(surfaces):
        for j, act in enumerate(acts):
            ax = axes[i, j]
            pts = [r for r in records if r["surface"] == s and r["actuators"] == act]
            anyin = [
                r
                for r in pts
                if r["controller"] == "any_input" and r["max_recovered_tilt_deg"] is not None and r["method"] == method
            ]
            T = sorted({r["peak_drive_torque_Nm"] for r in anyin})
            F = sorted({r["gear_friction_scale"] for r in anyin})
            if len(T) >= 2 and len(F) >= 2:
                Z = np.full((len(F), len(T)), np.nan)
                for r in anyin:
                    Z[F.index(r["gear_friction_scale"]), T.index(r["peak_drive_torque_Nm"])] = r[
                        "max_recovered_tilt_deg"
                    ]
                X, Y = np.meshgrid(T, F)
                cs = ax.contourf(X, Y, Z, levels=levels, cmap="Blues", extend="max")
                if np.nanmin(Z) < tilt_deg < np.nanmax(Z):
                    ax.contour(X, Y, Z, levels=[tilt_deg], colors="#b00000", linewidths=1.8)
            ctrls = sorted({r["controller"] for r in pts if is_controller(r)})
            for c in ctrls:
                k = all_ctrls.index(c)
                rs = [r for r in pts if r["controller"] == c and r["max_recovered_tilt_deg"] is not None]
                ok = [r for r in rs if r["max_recovered_tilt_deg"] >= tilt_deg]
                bad = [r for r in rs if r["max_recovered_tilt_deg"] < tilt_deg]
                m = _MARKERS[k % len(_MARKERS)]
                if ok:
                    ax.scatter(
                        [r["peak_drive_torque_Nm"] for r in ok],
                        [r["gear_friction_scale"] for r in ok],
                        marker=m,
                        s=22,
                        color=color(c),
                        edgecolor="k",
                        lw=0.4,
                        zorder=4,
                        label=f"{label(c, capitalise=True)} recovers from {tilt_deg:g} deg",
                    )
                if bad:
                    ax.scatter(
                        [r["peak_drive_torque_Nm"] for r in bad],
                        [r["gear_friction_scale"] for r in bad],
                        marker=m,
                        s=22,
                        facecolor="none",
                        edgecolor=color(c),
                        lw=0.8,
                        zorder=4,
                        label=f"{label(c, capitalise=True)} does not",
                    )
            # each controller's own result at each named reading: a marker beside the star (filled: recovers)
            here = [r for r in named_ctrl if r["surface"] == s and r["actuators"] == act]
            for r in here:
                k = all_ctrls.index(r["controller"])
                off = offset_copy(ax.transData, fig=fig, x=7 + 6 * k, y=6, units="points")
                ok = r["max_recovered_tilt_deg"] >= tilt_deg
                ax.plot(
                    [r["peak_drive_torque_Nm"]],
                    [r["gear_friction_scale"]],
                    _MARKERS[k % len(_MARKERS)],
                    transform=off,
                    ms=4.5,
                    mec=color(r["controller"]),
                    mew=0.8,
                    mfc=color(r["controller"]) if ok else "none",
                    zorder=6,
                    label=f"{label(r['controller'], capitalise=True)} recovers from {tilt_deg:g} deg"
                    if ok
                    else f"{label(r['controller'], capitalise=True)} does not",
                )
            t_right = max((t for t, _ in readings.values()), default=0.0)
            for k, (name, (torque, scale)) in enumerate(readings.items()):
                ax.scatter([torque], [scale], marker="*", s=120, color="#ffd700", edgecolor="k", lw=0.7, zorder=5)
                right = torque == t_right and len(readings) > 1  # the rightmost label reads leftwards: on the map
                ax.annotate(
                    name,
                    (torque, scale),
                    textcoords="offset points",
                    xytext=(-4 if right else 4, -9 - 7 * (k % 2)),
                    ha="right" if right else "left",
                    fontsize=6,
                    zorder=6,
                )
            ax.set_xscale("log")
            ticks = sorted({r["peak_drive_torque_Nm"] for r in pts} | {t for t, _ in readings.values()})
            ax.xaxis.set_major_locator(FixedLocator(ticks))
            ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.tick_params(axis="x", labelsize=6, labelrotation=60)
            ax.set_yscale("symlog", linthresh=0.01)
            ax.set_ylim(-0.002, 3.0)  # room above scale 1 (Table 1's friction) for the markers
            if ticks:
                ax.set_xlim(min(ticks) / 1.4, max(ticks) * 1.8)
            ax.set_title(f"{surface_label(s)}, {act}", fontsize=9)
            if i == len(surfaces) - 1:
                ax.set_xlabel("peak drive torque at the wheels (N m)")
    handles, labels_ = [], []
    for ax in axes.ravel():
        h, lab = ax.get_legend_handles_labels()
        for hh, ll in zip(h, lab, strict=True):
            if ll not in labels_:
                handles.append(hh)
                labels_.append(ll)
    from matplotlib.lines import Line2D

    handles += [
        Line2D([], [], color="#b00000", lw=1.8),
        Line2D([], [], marker="*", ls="", color="#ffd700", markeredgecolor="k", ms=10),
    ]
    labels_ += [f"any input recovers from {tilt_deg:g} deg (frontier)", "named reading"]
    fig.legend(handles, labels_, loc="lower center", ncol=3, fontsize=6.5, frameon=False)
    fig.subplots_adjust(left=0.11, right=0.83, bottom=0.19, top=0.95, hspace=0.28, wspace=0.08)
    fig.supylabel("drive gear-friction scale (x 2.8 N m s/rad)", fontsize=8)
    if cs is not None:
        cb = fig.colorbar(cs, cax=fig.add_axes((0.87, 0.3, 0.02, 0.6)))
        cb.set_label("largest recoverable tilt, any input (deg)")
    return fig
