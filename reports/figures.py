"""Figures of the paper reproduction (Figs. 4-9), from study runs.

Plotting only: every function takes results and returns a Matplotlib figure.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from study.runner import Run  # noqa: E402
from twr.friction import FrictionLaw  # noqa: E402

__all__ = ["COLORS", "LABELS", "friction_curves", "tilt_comparison", "torques_no_slip", "tilt_grid", "SURFACE_LABELS"]

COLORS = {"baseline": "#1f77b4", "low_friction": "#ff7f0e", "reaction_wheel": "#2ca02c", "robust": "#9467bd"}
LABELS = {"baseline": "Baseline", "low_friction": "Low-friction", "reaction_wheel": "Reaction-wheel", "robust": "Robust (LMI)"}
STYLES = {"baseline": "-", "low_friction": "--", "reaction_wheel": "-.", "robust": ":"}
SURFACE_LABELS = {"no_slip": "no-slip", "ice": "ice-like (Eq. 2)", "frictionless": "frictionless"}

plt.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3, "legend.fontsize": 8, "figure.dpi": 100})


def _label(name: str) -> str:
    return LABELS.get(name, name)


def _color(name: str, i: int) -> str:
    return COLORS.get(name, f"C{(i + 4) % 10}")


def friction_curves(laws: Mapping[str, FrictionLaw], v_max: float = 4.0) -> plt.Figure:
    """Fig. 4: friction coefficient against relative wheel velocity."""
    v = np.linspace(-v_max, v_max, 801)
    fig, ax = plt.subplots(figsize=(6.4, 3.4))
    for i, (label, law) in enumerate(laws.items()):
        ax.plot(v, np.asarray(law(v), dtype=float), lw=2.0 if i == 0 else 1.2, ls="-" if i == 0 else "--", label=label)
    ax.axhline(0, color="k", lw=0.5)
    ax.axvline(0, color="k", lw=0.5)
    ax.set_xlabel("relative wheel velocity $v_r = r\\dot\\phi - \\dot x$ (m/s)")
    ax.set_ylabel("friction coefficient $\\mu$ (-)")
    ax.legend(loc="lower right")
    fig.tight_layout()
    return fig


def _plot_tilt(ax: plt.Axes, run: Run, color: str, label: str, t_max: float, ls: str = "-") -> None:
    res = run.result
    ax.plot(res.t, res.theta_deg, color=color, lw=1.4, ls=ls, label=label + (f" (fell at {res.t[-1]:.2f} s)" if res.fell else ""))
    if res.fell:
        ax.plot(res.t[-1], res.theta_deg[-1], "x", color=color, ms=8, mew=2)


def tilt_comparison(runs: Sequence[Run], title: str, t_max: float | None = None, ylim: tuple[float, float] = (-15.0, 47.0),
                    key: str = "controller") -> plt.Figure:
    """Tilt responses of several runs on one axis (Figs. 5, 6, 8, 9), with a zoom on the settling band."""
    fig, (ax, az) = plt.subplots(2, 1, figsize=(6.4, 5.0), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    t_max = t_max or max(r.result.config.duration_s for r in runs)
    for i, run in enumerate(runs):
        name = getattr(run, key)
        color = _color(name, i) if key == "controller" else f"C{i}"
        label = _label(name) if key == "controller" else SURFACE_LABELS.get(name, name)
        ls = STYLES.get(name, "-") if key == "controller" else "-"
        _plot_tilt(ax, run, color, label, t_max, ls)
        az.plot(run.result.t, run.result.theta_deg, color=color, lw=1.2, ls=ls)
    theta0 = abs(runs[0].result.theta_deg[0])
    for a in (ax, az):
        a.axhline(0, color="k", lw=0.5)
    for band, alpha in ((0.02, 0.12), (0.05, 0.06)):
        az.axhspan(-band * theta0, band * theta0, color="0.5", alpha=alpha, lw=0)
    az.set_ylim(-1.0, 1.0)
    az.set_ylabel("tilt (deg), zoom")
    az.text(0.99, 0.95, "shaded: 2 % and 5 % bands", transform=az.transAxes, ha="right", va="top", fontsize=7)
    ax.set_ylim(*ylim)
    ax.axhline(runs[0].result.config.fall_angle_deg, color="#b00000", lw=0.6, ls=":")
    ax.set_xlim(0, t_max)
    ax.set_ylabel("tilt angle $\\theta$ (deg)")
    az.set_xlabel("time (s)")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="upper right")
    fig.tight_layout()
    return fig


def torques_no_slip(runs: Sequence[Run], zoom_s: float = 0.1) -> plt.Figure:
    """Fig. 7: drive and RW output torques on no-slip, full run and the first ``zoom_s``."""
    fig, axes = plt.subplots(2, 2, figsize=(6.8, 4.8), sharey="row")
    for i, run in enumerate(runs):
        c = _color(run.controller, i)
        res = run.result
        for col, t_end in enumerate((min(2.0, res.t[-1]), zoom_s)):
            w = res.t <= t_end + 1e-12
            ls = STYLES.get(run.controller, "-")
            lw = 2.2 if i == 0 else 1.3
            axes[0, col].step(res.t[w], res.T_M[w], where="post", color=c, lw=lw, ls=ls, label=_label(run.controller))
            axes[1, col].step(res.t[w], res.T_R[w], where="post", color=c, lw=lw, ls=ls)
    for col, title in enumerate(("first 2 s", f"zoom: first {zoom_s:g} s")):
        axes[0, col].set_title(title, fontsize=9)
        axes[1, col].set_xlabel("time (s)")
        axes[0, col].axvline(0.02, color="k", ls=":", lw=0.8)
        axes[1, col].axvline(0.02, color="k", ls=":", lw=0.8)
    axes[0, 0].set_ylabel("drive torque $T_M$ (N m)")
    axes[1, 0].set_ylabel("RW torque $T_R$ (N m)")
    axes[0, 0].legend(loc="upper right")
    fig.tight_layout()
    return fig


def tilt_grid(runs: Sequence[Run], controllers: Sequence[str], surfaces: Sequence[str], title: str) -> plt.Figure:
    """Tilt of every controller on every surface, one panel per surface (a compact overview)."""
    fig, axes = plt.subplots(1, len(surfaces), figsize=(7.2, 2.6), sharey=True)
    axes = np.atleast_1d(axes)
    table = {(r.controller, r.surface): r for r in runs}
    for j, s in enumerate(surfaces):
        ax = axes[j]
        for i, c in enumerate(controllers):
            if (c, s) in table:
                _plot_tilt(ax, table[c, s], _color(c, i), _label(c), table[c, s].result.config.duration_s, STYLES.get(c, "-"))
        ax.set_title(SURFACE_LABELS.get(s, s), fontsize=9)
        ax.set_xlabel("time (s)")
        ax.set_ylim(-15, 50)
        ax.axhline(0, color="k", lw=0.5)
    axes[0].set_ylabel("tilt (deg)")
    for ax in axes:
        ax.legend(loc="upper right", fontsize=6)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig


def slip_on_ice(runs: Sequence[Run], t_max: float = 3.0) -> plt.Figure:
    """Relative wheel velocity and traction used on the ice-like surface."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.4, 4.0), sharex=True)
    for i, run in enumerate(runs):
        c = _color(run.controller, i)
        w = run.result.t <= t_max
        ls = STYLES.get(run.controller, "-")
        a1.plot(run.result.t[w], run.result.v_r[w], color=c, lw=1.2, ls=ls, label=_label(run.controller))
        a2.plot(run.result.t[w], run.result.mu[w], color=c, lw=1.2, ls=ls)
    a1.set_ylabel("$v_r$ (m/s)")
    a2.set_ylabel("$\\mu$ (-)")
    a2.set_xlabel("time (s)")
    a1.legend(loc="upper right")
    fig.tight_layout()
    return fig
