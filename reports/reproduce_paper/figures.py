"""Figures of the paper reproduction (Figs. 4-9 and the recoverability map), from saved bundle files.

Plotting only: every function takes data read from a bundle (:class:`RunData`,
plain records) and returns a Matplotlib figure.  Colours, line styles and
display names come from :mod:`reports.common.style`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter  # noqa: E402
from matplotlib.transforms import offset_copy  # noqa: E402

from reports.common.bundle import read_arrays  # noqa: E402
from reports.common.figures import Trace, coinciding_pairs  # noqa: E402
from reports.common.style import color, label, linestyle, surface_label, surface_linestyle  # noqa: E402

__all__ = [
    "RunData",
    "load_run",
    "invalid_note",
    "INVALID_ALPHA",
    "model_comparison_figure",
    "coinciding",
    "friction_curves",
    "tilt_comparison",
    "torques_no_slip",
    "tilt_grid",
    "slip_on_ice",
    "recoverability_map",
]

plt.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3, "legend.fontsize": 8, "figure.dpi": 100})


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
    violations: tuple[str, ...] = ()


def load_run(path: str | Path) -> RunData:
    """A run from its NPZ (``SimResult.save_npz`` format: channels and a metadata block)."""
    a, meta = read_arrays(path)
    cfg = meta.get("sim_config", {})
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
        physically_valid=bool(meta.get("validity", {}).get("physically_valid", True)),
        violations=tuple(v["name"] for v in meta.get("validity", {}).get("validity_violations", [])),
    )


INVALID_ALPHA = 0.35
"""Opacity of a run outside its model's validity (drawn faded, its label marked: it is no result)."""


def invalid_note(runs: Sequence[RunData]) -> str:
    """The caption sentence for figures with runs outside their model's validity ("" if none)."""
    bad = [r for r in runs if not r.physically_valid]
    if not bad:
        return ""
    return (f" Faded, label marked 'invalid': {len(bad)} of the {len(runs)} runs leave the model's validity "
            "(lift-off, friction beyond the floor's or wheel speed beyond the no-load speed); they are not results.")


def coinciding(
    runs: Sequence[RunData], channel: str = "theta_deg", tol: float = 0.05, t_max: float | None = None
) -> list[tuple[str, str, float]]:
    """Pairs of runs whose ``channel`` agrees within ``tol`` over their common time (up to ``t_max``).

    Returns ``(controller a, controller b, common duration s)`` for each pair
    (:func:`reports.common.figures.coinciding_pairs`); the report's captions say
    which curves lie on top of each other.
    """
    traces = [Trace(r.controller, r.t, getattr(r, channel)) for r in runs]
    return [(c.names[0], c.names[1], c.over_s) for c in coinciding_pairs(traces, tol, t_max)]


def friction_curves(curves: Mapping[str, Mapping[str, np.ndarray]], labels: Mapping[str, str]) -> plt.Figure:
    """Fig. 4: friction coefficient against relative wheel velocity (first curve bold, the others dashed)."""
    fig, ax = plt.subplots(figsize=(6.4, 3.4))
    for i, (name, c) in enumerate(curves.items()):
        ax.plot(c["v_r"], c["mu"], lw=2.0 if i == 0 else 1.2, ls="-" if i == 0 else "--", label=labels.get(name, name))
    ax.axhline(0, color="k", lw=0.5)
    ax.axvline(0, color="k", lw=0.5)
    ax.set_xlabel("relative wheel velocity $v_r = r\\dot\\phi - \\dot x$ (m/s)")
    ax.set_ylabel("friction coefficient $\\mu$ (-)")
    ax.legend(loc="lower right")
    fig.tight_layout()
    return fig


def _plot_tilt(ax: plt.Axes, run: RunData, c: str, name: str, ls: str = "-", lw: float = 1.4) -> None:
    alpha = 1.0 if run.physically_valid else INVALID_ALPHA
    tag = "" if run.physically_valid else " [invalid]"
    ax.plot(
        run.t, run.theta_deg, color=c, lw=lw, ls=ls, alpha=alpha,
        label=name + (f" (fell at {run.t[-1]:.2f} s)" if run.fell else "") + tag,
    )
    if run.fell:
        ax.plot(run.t[-1], run.theta_deg[-1], "x", color=c, ms=8, mew=2, alpha=alpha)


def _fall_line(ax: plt.Axes, runs: Sequence[RunData], with_label: bool = True) -> None:
    fall = runs[0].fall_angle_deg
    ax.axhline(fall, color="#b00000", lw=0.8, ls=":", label=f"fall threshold ({fall:g} deg)" if with_label else None)


def tilt_comparison(
    runs: Sequence[RunData], title: str, ylim: tuple[float, float] = (-15.0, 50.0), key: str = "controller"
) -> plt.Figure:
    """Tilt responses of several runs on one axis (Figs. 5, 6, 8, 9), with a zoom on the settling band.

    Runs are drawn widest first, so a curve that lies on top of another stays visible.
    """
    fig, (ax, az) = plt.subplots(2, 1, figsize=(6.4, 5.0), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    t_max = max(r.duration_s for r in runs)
    n = len(runs)
    for i, run in enumerate(runs):
        name = getattr(run, key)
        if key == "controller":
            c, lab, ls = color(name), label(name), linestyle(name)
        else:  # one controller on several surfaces: its colour, each surface's line style
            c, lab, ls = color(run.controller), surface_label(name), surface_linestyle(name)
        lw = 1.2 + 1.2 * (n - 1 - i) / max(n - 1, 1)
        _plot_tilt(ax, run, c, lab, ls, lw)
        az.plot(run.t, run.theta_deg, color=c, lw=lw - 0.2, ls=ls, alpha=1.0 if run.physically_valid else INVALID_ALPHA)
    theta0 = abs(runs[0].theta_deg[0])
    for a in (ax, az):
        a.axhline(0, color="k", lw=0.5)
    for band, alpha in ((0.02, 0.12), (0.05, 0.06)):
        az.axhspan(-band * theta0, band * theta0, color="0.5", alpha=alpha, lw=0)
    az.set_ylim(-1.0, 1.0)
    az.set_ylabel("tilt (deg), zoom")
    az.text(0.99, 0.95, "shaded: 2 % and 5 % bands", transform=az.transAxes, ha="right", va="top", fontsize=7)
    ax.set_ylim(*ylim)
    _fall_line(ax, runs)
    ax.set_xlim(0, t_max)
    ax.set_ylabel("tilt angle $\\theta$ (deg)")
    az.set_xlabel("time (s)")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="upper right")
    fig.tight_layout()
    return fig


def torques_no_slip(runs: Sequence[RunData], zoom_s: float = 0.1, early_s: float = 0.02) -> plt.Figure:
    """Fig. 7: drive and RW output torques on no-slip, first 2 s and the first ``zoom_s`` (widest line first)."""
    fig, axes = plt.subplots(2, 2, figsize=(6.8, 4.8), sharey="row")
    n = len(runs)
    for i, run in enumerate(runs):
        c, ls = color(run.controller), linestyle(run.controller)
        lw = 1.1 + 1.4 * (n - 1 - i) / max(n - 1, 1)
        alpha = 1.0 if run.physically_valid else INVALID_ALPHA
        lab = label(run.controller) + ("" if run.physically_valid else " [invalid]")
        for col, t_end in enumerate((min(2.0, run.t[-1]), zoom_s)):
            w = run.t <= t_end + 1e-12
            axes[0, col].step(run.t[w], run.T_M[w], where="post", color=c, lw=lw, ls=ls, label=lab, alpha=alpha)
            axes[1, col].step(run.t[w], run.T_R[w], where="post", color=c, lw=lw, ls=ls, alpha=alpha)
    for col, title in enumerate(("first 2 s", f"zoom: first {zoom_s:g} s")):
        axes[0, col].set_title(title, fontsize=9)
        axes[1, col].set_xlabel("time (s)")
        for r in (0, 1):
            axes[r, col].axvline(early_s, color="k", ls=":", lw=0.8)
    axes[0, 0].set_ylabel("drive torque $T_M$ (N m)")
    axes[1, 0].set_ylabel("RW torque $T_R$ (N m)")
    axes[0, 0].legend(loc="upper right")
    fig.tight_layout()
    return fig


def model_comparison_figure(pairs: Sequence[tuple[RunData, RunData]], title: str, t_max: float = 1.5
                            ) -> plt.Figure:
    """Tilt of each (paper, physical) pair of runs, one panel per pair: the paper's model solid, the physical dashed."""
    n = len(pairs)
    cols = min(3, n)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(7.2, 2.2 * rows), sharey=True, squeeze=False)
    for k, (a, b) in enumerate(pairs):
        ax = axes[k // cols][k % cols]
        for run, ls, what in ((a, "-", "paper's model"), (b, "--", "physical model")):
            w = run.t <= t_max + 1e-12
            alpha = 1.0 if run.physically_valid else INVALID_ALPHA
            ax.plot(run.t[w], run.theta_deg[w], color=color(run.controller), ls=ls, lw=1.3, alpha=alpha,
                    label=what + (f", fell {run.t[-1]:.2f} s" if run.fell and run.t[-1] <= t_max else "")
                    + ("" if run.physically_valid else " [invalid]"))
            if run.fell and run.t[-1] <= t_max:
                ax.plot(run.t[-1], run.theta_deg[-1], "x", color=color(run.controller), ms=6, alpha=alpha)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_title(f"{label(a.controller)}, {surface_label(a.surface)}", fontsize=8)
        ax.set_ylim(-15, 50)
        ax.legend(loc="upper right", fontsize=5.5)
        if k % cols == 0:
            ax.set_ylabel("tilt (deg)")
        if k // cols == rows - 1:
            ax.set_xlabel("time (s)")
    for k in range(n, rows * cols):
        axes[k // cols][k % cols].set_visible(False)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig


def tilt_grid(runs: Sequence[RunData], controllers: Sequence[str], surfaces: Sequence[str], title: str) -> plt.Figure:
    """Tilt of every controller on every surface, one panel per surface (a compact overview)."""
    fig, axes = plt.subplots(1, len(surfaces), figsize=(7.2, 2.8), sharey=True)
    axes = np.atleast_1d(axes)
    table = {(r.controller, r.surface): r for r in runs}
    for j, s in enumerate(surfaces):
        ax = axes[j]
        present = [c for c in controllers if (c, s) in table]
        for i, c in enumerate(present):
            lw = 1.0 + 1.2 * (len(present) - 1 - i) / max(len(present) - 1, 1)
            _plot_tilt(ax, table[c, s], color(c), label(c), linestyle(c), lw)
        if present:
            _fall_line(ax, [table[present[0], s]], with_label=(j == 0))
        ax.set_title(surface_label(s), fontsize=9)
        ax.set_xlabel("time (s)")
        ax.set_ylim(-15, 50)
        ax.axhline(0, color="k", lw=0.5)
        ax.legend(loc="upper right", fontsize=5.5)
    axes[0].set_ylabel("tilt (deg)")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig


def slip_on_ice(runs: Sequence[RunData], t_max: float = 3.0) -> plt.Figure:
    """Relative wheel velocity and traction used on the ice-like surface."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.4, 4.0), sharex=True)
    n = len(runs)
    for i, run in enumerate(runs):
        c, ls = color(run.controller), linestyle(run.controller)
        lw = 1.0 + 1.2 * (n - 1 - i) / max(n - 1, 1)
        w = run.t <= t_max
        alpha = 1.0 if run.physically_valid else INVALID_ALPHA
        a1.plot(run.t[w], run.v_r[w], color=c, lw=lw, ls=ls, alpha=alpha,
                label=label(run.controller) + ("" if run.physically_valid else " [invalid]"))
        a2.plot(run.t[w], run.mu[w], color=c, lw=lw, ls=ls, alpha=alpha)
    a1.set_ylabel("$v_r$ (m/s)")
    a2.set_ylabel("$\\mu$ (-)")
    a2.set_xlabel("time (s)")
    a1.legend(loc="upper right")
    fig.tight_layout()
    return fig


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
            for k, (name, (torque, scale)) in enumerate(readings.items()):
                ax.scatter([torque], [scale], marker="*", s=120, color="#ffd700", edgecolor="k", lw=0.7, zorder=5)
                ax.annotate(
                    name,
                    (torque, scale),
                    textcoords="offset points",
                    xytext=(4, -9 - 7 * (k % 2)),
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
    fig.subplots_adjust(left=0.11, right=0.85, bottom=0.19, top=0.95, hspace=0.28, wspace=0.08)
    fig.supylabel("drive gear-friction scale (x 2.8 N m s/rad)", fontsize=8)
    if cs is not None:
        cb = fig.colorbar(cs, cax=fig.add_axes((0.875, 0.3, 0.02, 0.6)))
        cb.set_label("largest recoverable tilt, any input (deg)")
    return fig
