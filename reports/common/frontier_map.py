"""The recoverability map, drawn from frontier records (``frontier.json``) by the reproduction and envelope reports.

Both sessions write the records of ``study.common.frontier`` (the reproduction on its coarse map beside the named
readings, the envelope session on the fine map); this module only plots them.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter  # noqa: E402
from matplotlib.transforms import offset_copy  # noqa: E402

from reports.common import figures as cf  # noqa: E402
from reports.common.style import color, label, surface_label  # noqa: E402

__all__ = ["BOUNDS", "is_controller", "frontier_method", "recoverability_map"]

cf.apply_rc()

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


def recovery_torques(
    records: Sequence[Mapping[str, Any]], tilt_deg: float, scale: float = 1.0
) -> list[tuple[str, str, float | None, float]]:
    """Per surface and actuator set on the grid's row at gear-friction ``scale``: ``(surface, actuators, T, T_max)``,
    ``T`` the smallest peak drive torque (N m) from which some admissible input recovers from ``tilt_deg`` (the
    any-input records of :func:`frontier_method`), None if none up to ``T_max``, the row's largest torque.
    Ice first, the drive alone first; a surface and actuator set without such records is left out."""
    method = frontier_method(records)
    out = []
    for s in ("ice", "frictionless"):
        for act in ("drive", "drive+rw"):
            pts = sorted(
                (r for r in records
                 if r["controller"] == "any_input" and r["surface"] == s and r["method"] == method
                 and r.get("interpretation") is None and r["actuators"] == act and not r.get("constraints")
                 and r["gear_friction_scale"] == scale and r["max_recovered_tilt_deg"] is not None),
                key=lambda r: r["peak_drive_torque_Nm"],
            )
            if not pts:
                continue
            ok = [r for r in pts if r["max_recovered_tilt_deg"] >= tilt_deg]
            out.append((s, act, ok[0]["peak_drive_torque_Nm"] if ok else None, pts[-1]["peak_drive_torque_Nm"]))
    return out
