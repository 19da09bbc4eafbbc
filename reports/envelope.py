"""The actuator-envelope report (``reports/out/envelope.pdf``), and the envelope part of the reproduction report.

Reads ``envelope.json`` (written by ``nox -s envelope``, or the coarse one of ``nox -s reproduce_paper``) and
``session.json``; computes nothing a sentence states beyond counting and selecting records of that file.

- :func:`render`: the envelope bundle's PDF;
- :func:`add_envelope`: the envelope's text, maps and tables into any report (the reproduction's uses it);
- :func:`find_envelope`: the envelope bundle published next to another bundle (``OUT/envelope/envelope.json``);
- :func:`envelope_maps`: the maps (no-load wheel speed x peak drive torque, one panel per gear friction scale
  or RW torque), with the iso-power lines ``T w_0 = n V i_max`` and the named readings.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Patch, Rectangle  # noqa: E402

from reports.common.bundle import BundleError, read_json  # noqa: E402
from reports.common.pdf import Report  # noqa: E402
from reports.common.style import label, reading_label, surface_label  # noqa: E402
from reports.common.text import plain_words  # noqa: E402

__all__ = ["render", "add_envelope", "envelope_sentence", "find_envelope", "envelope_maps", "map_panels",
           "CATEGORY_STYLE", "category", "run_label", "ordering_label"]

ENVELOPE_FILE = "envelope.json"

CATEGORY_STYLE: dict[str, tuple[str, str, str]] = {
    # category -> (face colour, hatch, legend text)
    "orderings": ("#1a7f37", "", "outcomes and orderings reproduced, runs valid"),
    "inside": ("#8fd19e", "", "outcomes reproduced, runs valid (some ordering fails or ties)"),
    "invalid_match": ("#c8c8c8", "xxx", "outcomes reproduced only by invalid runs (not counted)"),
    "outside": ("#f6d5d5", "", "outcomes not reproduced, runs valid"),
    "outside_invalid": ("#eeeeee", "///", "outcomes not reproduced, some run invalid"),
}
"""How each kind of point is drawn; a point inside only with the modelled contact gets dots on top."""

PLANT_FIELDS = {"b_rw": "RW gear friction", "b_drive": "drive gear friction", "k_rw": "RW torque constant",
                "k_drive": "drive torque constant", "friction_speed": "speed in the friction term",
                "i_max_rw": "RW current limit", "i_max_drive": "drive current limit"}
"""Plant fields a named reading may differ in from the grid's plant, in words."""
_NAMED_MARKERS = {"literal": "v", "geared": "o", "geared_lossless": "s", "motor_side": "D"}
_PAPER_RW_NM = 30.0  # Sec. 4.1: "an additional 30 N m"
_TABLE1_SCALE = 1.0


def run_label(key: str) -> str:
    """``"reaction_wheel/ice"`` -> ``"Reaction-wheel on ice-like (Eq. 2)"``."""
    c, _, s = key.partition("/")
    return f"{label(c)} on {surface_label(s)}"


def ordering_label(name: str) -> str:
    """``"reaction_wheel/ice < baseline/ice"`` -> ``"Reaction-wheel settles before Baseline on ice-like (Eq. 2)"``."""
    fast, _, slow = name.partition(" < ")
    (cf, _, sf), (cs, _, ss) = fast.partition("/"), slow.partition("/")
    if sf == ss:
        return f"{label(cf)} settles before {label(cs)} on {surface_label(sf)}"
    return f"{run_label(fast)} settles before {run_label(slow)}"


def _rn(name: str) -> str:
    """A reading in a table cell or a map label: ``motor-side``."""
    return reading_label(name).removesuffix(" reading")


def _plain(env: Mapping[str, Any], text: str) -> str:
    """A text of the envelope file in words: its readings named, no code names."""
    names = [r["interpretation"] for r in env.get("named_readings", [])]
    names += [env.get("base", ""), env.get("main_reading", "")]
    return plain_words(str(text), {n: _rn(n) for n in names if n})


def _violation_label(text: str) -> str:
    key, _, rest = text.partition(": ")
    return f"{run_label(key)}: {rest.replace('_', ' ')}"


def category(rec: Mapping[str, Any]) -> str:
    """The kind of point a record is (a key of :data:`CATEGORY_STYLE`)."""
    if rec["inside"]:
        return "orderings" if rec["orderings_matched"] else "inside"
    if rec["outcomes_matched"]:
        return "invalid_match"
    return "outside" if rec["physically_valid"] else "outside_invalid"


# --------------------------------------------------------------------------- #
# finding and reading                                                          #
# --------------------------------------------------------------------------- #


def find_envelope(bundle_dir: str | Path) -> Path | None:
    """``OUT/envelope/envelope.json`` for a bundle published at ``OUT/NAME`` (or being staged for it), or None.

    A bundle is rendered from its staging directory ``OUT/.NAME.versions/STAMP`` and republished at ``OUT/NAME``:
    both are looked at.
    """
    d = Path(bundle_dir)
    roots = [d.parent]
    if d.parent.name.startswith(".") and d.parent.name.endswith(".versions"):
        roots.insert(0, d.parent.parent)
    for root in roots:
        path = root / "envelope" / ENVELOPE_FILE
        if path.is_file():
            return path
    return None


def _provenance(path: Path) -> dict[str, Any] | None:
    session = path.parent / "session.json"
    if not session.is_file():
        return None
    try:
        return read_json(path.parent, "session.json").get("provenance")
    except BundleError:
        return None


# --------------------------------------------------------------------------- #
# the maps                                                                     #
# --------------------------------------------------------------------------- #


def _edges(values: Sequence[float]) -> np.ndarray:
    """Cell edges on a log axis: geometric midpoints, the outer cells as wide as their neighbours."""
    v = np.asarray(values, float)
    if v.size == 1:
        return np.array([v[0] / 1.25, v[0] * 1.25])
    mid = np.sqrt(v[:-1] * v[1:])
    return np.concatenate([[v[0] ** 2 / mid[0]], mid, [v[-1] ** 2 / mid[-1]]])


def map_panels(env: Mapping[str, Any]) -> list[tuple[str, list[tuple[float, float]]]]:
    """The maps to draw: ``(title, [(gear friction scale, RW torque), ...])`` (one panel per pair).

    First every friction scale at the paper's 30 N m RW (or the grid's largest RW torque); then, if the grid has
    several RW torques, every RW torque at Table 1's friction (or the grid's largest scale).
    """
    g = env["grid"]
    scales, rws = g["gear_friction_scales"], g["peak_rw_torques_Nm"]
    rw = _PAPER_RW_NM if _PAPER_RW_NM in rws else max(rws)
    out = [(f"by gear friction, RW {rw:g} N m", [(s, rw) for s in scales])]
    if len(rws) > 1:
        s1 = _TABLE1_SCALE if _TABLE1_SCALE in scales else max(scales)
        out.append((f"by RW torque, gear friction x {s1:g}", [(s1, r) for r in rws]))
    return out


def _home_panel(rec: Mapping[str, Any], panels: Sequence[tuple[float, float]]) -> tuple[float, float]:
    """The panel a named reading is drawn in: the nearest RW torque among the maps' panels, then the nearest
    friction scale (a tie to the larger)."""
    return min(panels, key=lambda p: (abs(np.log(p[1] / rec["peak_rw_torque_Nm"])),
                                      abs(p[0] - rec["gear_friction_scale"]), -p[0]))


def envelope_maps(env: Mapping[str, Any]) -> list[tuple[plt.Figure, str]]:
    """One figure per :func:`map_panels` entry, with its caption's first sentence."""
    g = env["grid"]
    T_axis, W_axis = g["peak_drive_torques_Nm"], g["no_load_wheel_speeds_rad_s"]
    recs = {(r["peak_drive_torque_Nm"], r["no_load_wheel_speed_rad_s"], r["gear_friction_scale"],
             r["peak_rw_torque_Nm"]): r for r in env["records"]}
    Te, We = _edges(T_axis), _edges(W_axis)
    named = env.get("named_readings", [])
    # the axes reach every named reading, on the grid or not
    t_lo = min([Te[0]] + [r["peak_drive_torque_Nm"] / 1.3 for r in named])
    t_hi = max([Te[-1]] + [r["peak_drive_torque_Nm"] * 1.3 for r in named])
    w_lo = min([We[0]] + [r["no_load_wheel_speed_rad_s"] / 1.3 for r in named])
    w_hi = max([We[-1]] + [r["no_load_wheel_speed_rad_s"] * 1.3 for r in named])
    powers = [p for p in (360.0, 720.0, 1440.0, 2880.0, 5760.0, 11520.0)]
    every_panel = [p for _, ps in map_panels(env) for p in ps]
    homes = {r["interpretation"]: _home_panel(r, every_panel) for r in named}
    out = []
    for title, panels in map_panels(env):
        n = len(panels)
        cols = 2 if n > 1 else 1
        rows = -(-n // cols)
        fig, axes = plt.subplots(rows, cols, figsize=(7.4, 3.3 * rows + 0.9), squeeze=False, sharex=True,
                                 sharey=True)
        for k, (s, rw) in enumerate(panels):
            ax = axes[k // cols, k % cols]
            for i, T in enumerate(T_axis):
                for j, w0 in enumerate(W_axis):
                    r = recs.get((T, w0, s, rw))
                    if r is None:
                        continue
                    face, hatch, _ = CATEGORY_STYLE[category(r)]
                    ax.add_patch(Rectangle((We[j], Te[i]), We[j + 1] - We[j], Te[i + 1] - Te[i], facecolor=face,
                                           hatch=hatch, edgecolor="#777777", lw=0.3))
                    if r["inside"] and r["contact_model_runs"]:
                        ax.add_patch(Rectangle((We[j], Te[i]), We[j + 1] - We[j], Te[i + 1] - Te[i],
                                               facecolor="none", hatch="...", edgecolor="#235", lw=0))
                    ax.text(np.sqrt(We[j] * We[j + 1]), np.sqrt(Te[i] * Te[i + 1]), str(r["n_outcomes_matched"]),
                            ha="center", va="center", fontsize=5.5 if len(T_axis) > 6 else 7, color="#222222")
            w = np.geomspace(w_lo, w_hi, 80)
            for P in powers:
                T = P / w
                ok = (T >= t_lo) & (T <= t_hi)
                if np.any(ok):
                    ax.plot(w[ok], T[ok], color="#333333", lw=0.8 if P != 720.0 else 1.5,
                            ls="--" if P != 720.0 else "-", zorder=3)
                    jj = np.flatnonzero(ok)[0]  # where the line enters at the top
                    ax.text(w[jj] * 1.05, T[jj] / 1.08, f"{P:g} W", fontsize=5.5, ha="left", va="top",
                            color="#333333", zorder=4,
                            bbox={"boxstyle": "square,pad=0.1", "facecolor": "white", "edgecolor": "none",
                                  "alpha": 0.7})
            for rec in named:
                if homes[rec["interpretation"]] != (s, rw):
                    continue
                name = rec["interpretation"]
                ax.scatter([rec["no_load_wheel_speed_rad_s"]], [rec["peak_drive_torque_Nm"]],
                           marker=_NAMED_MARKERS.get(name, "*"), s=46, zorder=5, lw=1.2, edgecolor="k",
                           facecolor="#ffd700" if rec["inside"] else "white",
                           )
                ax.annotate(_rn(name), (rec["no_load_wheel_speed_rad_s"], rec["peak_drive_torque_Nm"]), fontsize=6,
                            xytext=(4, 4), textcoords="offset points", zorder=6)
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlim(w_lo, w_hi)
            ax.set_ylim(t_lo, t_hi)
            ax.set_title(f"gear friction x {s:g}, RW {rw:g} N m", fontsize=8)
            xt = sorted(set(W_axis) | {r["no_load_wheel_speed_rad_s"] for r in named})
            yt = sorted(set(T_axis) | {r["peak_drive_torque_Nm"] for r in named})
            ax.set_xticks(xt)
            ax.set_xticklabels([f"{v:.3g}" for v in xt], fontsize=6)
            ax.set_yticks(yt)
            ax.set_yticklabels([f"{v:.3g}" for v in yt], fontsize=6)
            ax.minorticks_off()
            if k % cols == 0:
                ax.set_ylabel("peak drive torque (N m)", fontsize=7)
            if k // cols == rows - 1:
                ax.set_xlabel("no-load wheel speed (rad/s)", fontsize=7)
        for k in range(n, rows * cols):
            axes[k // cols, k % cols].set_visible(False)
        handles = [Patch(facecolor=f, hatch=h, edgecolor="#777777", label=t) for f, h, t in CATEGORY_STYLE.values()]
        handles.append(Patch(facecolor="#8fd19e", hatch="...", edgecolor="#235",
                             label="inside only with the modelled contact (wheels slide or hop)"))
        fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=6, frameon=False,
                   bbox_to_anchor=(0.5, -0.01))
        fig.tight_layout(rect=(0, 0.1, 1, 1))
        out.append((fig, title))
    return out


# --------------------------------------------------------------------------- #
# text                                                                         #
# --------------------------------------------------------------------------- #


def _fmt(v: float | None, unit: str = "", nd: int = 3) -> str:
    return "-" if v is None else f"{v:.{nd}g}{(' ' + unit) if unit else ''}"


def _list(values: Sequence[float], unit: str) -> str:
    vals = [f"{v:g}" for v in values]
    if not vals:
        return "none"
    return (", ".join(vals[:-1]) + " and " + vals[-1] if len(vals) > 1 else vals[0]) + (f" {unit}" if unit else "")


def _words(env: Mapping[str, Any]) -> list[str]:
    """The findings, one paragraph each (built from the file's summary and records)."""
    s = env["summary"]
    grid = env["records"]
    paras = []
    paras.append(
        f"Of the {s['n_points']} actuator points of the grid, <b>{s['n_inside']}</b> reproduce all nine outcomes of "
        f"Figs. 5-9 from 10 deg with every run physically valid"
        + (f" ({s['n_inside_with_contact_model']} of them only with the modelled contact: a run of the paper's "
           "two-sided model there loses contact or needs more friction than the floor has, and with the unilateral "
           f"contact the wheels slide for up to {s['max_slide_time_inside_s']:.3g} s and leave the ground for up to "
           f"{1e3 * s['max_flight_time_inside_s']:.0f} ms, and the run still recovers)"
           if s["n_inside_with_contact_model"] else "")
        + f"; {s['n_outcomes_matched_invalid']} more reproduce them only through runs outside the model's validity, "
        "which are not counted."
    )
    if s["n_inside"]:
        paras.append(
            f"Inside the envelope the peak drive torque is at least {_fmt(s['least_torque_inside_Nm'], 'N m')}, the "
            f"drive's no-load wheel speed at least {_fmt(s['least_speed_inside_rad_s'], 'rad/s')}, and the product, "
            f"the drive's electrical power at the current limit (T w_0 = n V i_max), at least "
            f"{_fmt(s['least_power_inside_W'], 'W')}; gear friction up to {s['largest_friction_scale_inside']:g} x "
            f"Table 1's, RW torque from {_fmt(s['least_rw_torque_inside_Nm'], 'N m')}."
        )
        pf = s.get("at_paper_friction_and_rw")
        if pf and pf["n_inside"]:
            paras.append(
                f"With gear friction x {pf['gear_friction_scale']:g} and a {pf['peak_rw_torque_Nm']:g} N m RW "
                "(Table 1's friction and Sec. 4.1's RW torque), the model reproduces the paper's outcomes only with a "
                f"peak drive torque of at least {_fmt(pf['least_torque_inside_Nm'], 'N m')} and a no-load wheel speed "
                f"of at least {_fmt(pf['least_speed_inside_rad_s'], 'rad/s')}, and both together: an electrical power "
                f"of at least {_fmt(pf['least_power_inside_W'], 'W')} on the grid. That is what the paper's robot "
                "must have had, if the rest of Table 1 holds."
            )
        line = s.get("on_base_power") or []
        ins = [r for r in line if r["inside"]]
        if line:
            paras.append(
                f"On the base reading's iso-power line ({s['base_power_W']:g} W: the same supply and current limit, "
                "another torque constant) the outcomes hold at "
                + (", ".join(sorted({f"{r['peak_drive_torque_Nm']:g} N m / {r['no_load_wheel_speed_rad_s']:g} rad/s"
                                     for r in ins}, key=lambda t: float(t.split()[0])))
                   if ins else "no point")
                + f" (of {len({(r['peak_drive_torque_Nm'], r['no_load_wheel_speed_rad_s']) for r in line})} "
                "torque-speed pairs on it)."
            )
        parts = []
        for row in s["slices"]:
            if row["inside_torques_Nm"]:
                parts.append(f"friction x {row['gear_friction_scale']:g}, RW {row['peak_rw_torque_Nm']:g} N m, "
                             f"{row['no_load_wheel_speed_rad_s']:g} rad/s: {_list(row['inside_torques_Nm'], 'N m')}")
        if parts:
            paras.append("Torques inside, by friction scale, RW torque and no-load speed: " + "; ".join(parts) + ".")
    else:
        paras.append("No point of the grid reproduces the outcomes with valid runs.")
    n_ord = s["n_inside_orderings_matched"]
    inside = [r for r in grid if r["inside"]]
    if inside:
        fails = {k: v for k, v in s["orderings_failing_inside"].items() if v}
        ties = {k: v for k, v in s["orderings_tied_inside"].items() if v}
        worst = sorted(fails.items(), key=lambda kv: (-kv[1], kv[0]))
        paras.append(
            f"The paper's {inside[0]['n_orderings']} settling-time orderings all hold at <b>{n_ord}</b> of the "
            f"{len(inside)} points inside. "
            + ("Failing most often there: " + "; ".join(f"{ordering_label(name)} (fails at {k})"
                                                         for name, k in worst[:4]) + ". " if worst else "")
            + ("Ties within the sampling resolution: " + "; ".join(f"{ordering_label(name)} ({k})"
                                                                  for name, k in sorted(ties.items()))
               + "." if ties else "")
        )
    return paras


def _named_table(rep: Report, env: Mapping[str, Any]) -> None:
    rows, hl = [], {}
    for k, r in enumerate(env.get("named_readings", [])):
        rows.append([
            _rn(r["interpretation"]), f"{r['peak_drive_torque_Nm']:g}", f"{r['no_load_wheel_speed_rad_s']:.3g}",
            f"{r['supply_voltage_V']:.3g}", f"{r['electrical_power_W']:.4g}", f"{r['gear_friction_scale']:g}",
            f"{r['peak_rw_torque_Nm']:g}", f"{r['n_outcomes_matched']} of 9",
            "yes" if r["physically_valid"] else "no: " + "; ".join(_violation_label(v) for v in r["violations"][:3]),
            "inside" if r["inside"] else "outside",
            {True: "all hold", False: "some fail", None: "not evaluated"}[r["orderings_matched"]],
            ", ".join(PLANT_FIELDS.get(x, plain_words(x)) for x in r.get("differs_from_grid_plant") or []) or "none",
        ])
        hl[(k, 9)] = "#d8efd8" if r["inside"] else "#f6d5d5"
        if not r["physically_valid"]:
            hl[(k, 8)] = "#dddddd"
    rep.table(["reading", "T (N m)", "w_0 (rad/s)", "V", "P (W)", "friction", "RW (N m)", "outcomes", "valid",
               "envelope", "orderings", "differs from the grid plant"], rows,
              "The named readings, each on its own plant, back-EMF and tuned weights. P = T w_0 is the drive's "
              "electrical power at the current limit (n V i_max). 'differs from the grid plant': fields in which the "
              "reading is not exactly a point of the map.", col_widths=[1.4, 0.8, 0.8, 0.6, 0.7, 0.7, 0.7, 0.8, 2.2,
                                                                         0.9, 0.9, 1.4], highlight=hl)


def _retune_table(rep: Report, rc: Mapping[str, Any]) -> None:
    rows, hl = [], {}
    for k, r in enumerate(rc["points"]):
        st, rt = r["stored"], r["retuned"]
        costs = "; ".join(f"{label(s['controller'])}: {s['stored_cost']:.3g} -> {s['cost']:.3g}, {s['used']} used"
                          + (f" (at the box edge: {', '.join(s['at_box_edge'])})" if s["at_box_edge"] else "")
                          for s in r["searches"])
        rows.append([f"{r['peak_drive_torque_Nm']:g} N m, {r['no_load_wheel_speed_rad_s']:g} rad/s, "
                     f"friction x {r['gear_friction_scale']:g}, RW {r['peak_rw_torque_Nm']:g} N m", r["why"],
                     f"{'inside' if st['inside'] else 'outside'} ({st['n_outcomes_matched']}/9)",
                     f"{'inside' if rt['inside'] else 'outside'} ({rt['n_outcomes_matched']}/9)",
                     ("yes" if r["verdict_changed"] else "no")
                     + ("; orderings changed" if r["orderings_changed"] else ""), costs])
        hl[(k, 4)] = "#f6d5d5" if r["verdict_changed"] else "#d8efd8"
    rep.table(["point", "why", "stored weights", "re-tuned", "changed", "tuning cost, stored -> re-tuned"], rows,
              f"Re-tuning check ({rc['method']}).", col_widths=[1.8, 1.6, 1.0, 1.0, 0.6, 3.4], highlight=hl)


def _named(env: Mapping[str, Any], name: str) -> Mapping[str, Any] | None:
    return next((r for r in env.get("named_readings", []) if r["interpretation"] == name), None)


def envelope_sentence(env: Mapping[str, Any], main: str | None = None) -> str:
    """One sentence for an abstract: how many points are inside, their least torque, speed and power, the orderings,
    and whether ``main`` (default: the file's main reading) is inside."""
    s = env["summary"]
    main = env["main_reading"] if main is None else main
    rec = _named(env, main)
    where = (f"peak drive torque from {_fmt(s['least_torque_inside_Nm'], 'N m')}, no-load wheel speed from "
             f"{_fmt(s['least_speed_inside_rad_s'], 'rad/s')} and electrical power from "
             f"{_fmt(s['least_power_inside_W'], 'W')}" if s["n_inside"] else "none")
    return (f"Over {s['n_points']} actuator sets (drive torque, its no-load speed, gear friction, RW torque) the "
            f"paper's three LQRs reproduce all nine outcomes of Figs. 5-9 with physically valid runs at "
            f"{s['n_inside']} ({where}); the paper's settling-time orderings all hold at "
            f"{s['n_inside_orderings_matched']} of them"
            + (f"; the main reading, the {reading_label(main)}, is {'inside' if rec['inside'] else 'outside'}"
               if rec is not None else "")
            + ".")


def add_envelope(rep: Report, env: Mapping[str, Any], source: str, main: str | None = None) -> None:
    """The envelope's findings, maps and tables into ``rep`` (``source``: where the file came from, one sentence;
    ``main``: the reading whose place is stated, default the file's main reading)."""
    rep.paragraph(
        "<b>The physical argument.</b> A direct-current (DC) motor with torque constant k at the wheel (in SI units "
        "equal to its back electromotive force (back-EMF) constant), current limit i_max and supply V has the stall "
        "torque T = k i_max and the no-load speed "
        "w_0 = V / k, so T w_0 = V i_max: the product is its electrical power at the current limit, and a gearbox "
        "trades one for the other without changing it. For the robot's n drive motors T w_0 = n V i_max. Table 1's "
        "5 A with the Segway's 72 V on two motors is 720 W, the bold line on the maps: the geared reading (15 N m, "
        "48 rad/s) and the motor-side reading (360 N m, 2 rad/s) both lie on it, one with a 24 times larger torque "
        "constant at the wheel than "
        "the other. Along an iso-power line only the torque constant (or the gear ratio) changes; across it the "
        "supply or the current limit does. The envelope is therefore a statement about torque, speed and electrical "
        "power at once; the dashed lines are other powers."
    )
    for p in _words(env):
        rep.paragraph(p)
    main = env["main_reading"] if main is None else main
    main_rec = _named(env, main)
    if main_rec is not None:
        rep.paragraph(
            f"The main reading, the {reading_label(main)}, is "
            f"<b>{'inside' if main_rec['inside'] else 'outside'}</b> the "
            f"envelope ({main_rec['n_outcomes_matched']} of 9 outcomes"
            + (f"; missed: {', '.join(run_label(k) for k in main_rec['outcomes_missed'])}"
               if main_rec["outcomes_missed"] else "")
            + ("" if main_rec["physically_valid"] else
               "; some runs invalid: " + "; ".join(_violation_label(v) for v in main_rec["violations"][:3]))
            + ")."
        )
    for fig, title in envelope_maps(env):
        rep.figure(
            fig,
            f"The actuator envelope, {title}: each cell one grid point, its number the outcomes of Figs. 5-9 "
            "reproduced (of 9), its colour whether they are reproduced with valid runs (green; dark green: the "
            "orderings too), only with invalid runs (grey, crossed: not counted), or not (red; hatched where some "
            "run is invalid); dots: inside only with the modelled contact. Lines: the drive's electrical power "
            "T w_0 (bold: Table 1's 720 W). Markers: the named readings on their own plants (filled: inside). "
            + source,
            0.98,
        )
    _named_table(rep, env)
    rc = env.get("retuning_check")
    if rc:
        _retune_table(rep, rc)
    elif rc is None and "retuning_check" in env:
        rep.paragraph("The re-tuning check was not computed in this build (quick).", small=True)
    rep.paragraph("<b>How the envelope is computed.</b>", small=True)
    rep.bullets([f"<i>{plain_words(k)}</i>: {_plain(env, v)}" for k, v in env["choices"].items() if k != "question"])
    rep.paragraph(
        f"Grid: peak drive torques {_list(env['grid']['peak_drive_torques_Nm'], 'N m')}; no-load wheel speeds "
        f"{_list(env['grid']['no_load_wheel_speeds_rad_s'], 'rad/s')}; gear friction x "
        f"{_list(env['grid']['gear_friction_scales'], '')}; RW torques "
        f"{_list(env['grid']['peak_rw_torques_Nm'], 'N m')}"
        f" ({env['grid']['n_points']} points, {env['n_runs']} runs with the two-sided models and "
        f"{env['n_contact_runs']} with the unilateral contact). Base plant: the {reading_label(env['base'])}; "
        f"weights: those tuned for the {reading_label(env['weights_from'])}.",
        small=True,
    )


# --------------------------------------------------------------------------- #
# the envelope report                                                          #
# --------------------------------------------------------------------------- #


def _abstract(env: Mapping[str, Any]) -> str:
    """The envelope report's abstract: the question, the method, the findings with their numbers, the caveat."""
    s = env["summary"]
    main = env["main_reading"]
    rec = _named(env, main)
    n_out = len(env.get("expected_outcomes") or {}) or 9
    parts = [
        "Which actuators must the robot of Jones and Stol (2010) have had for the paper's three LQR controllers to "
        "reproduce the outcomes of its Figs. 5-9 from 10 deg? We vary the peak drive torque, the drive's no-load "
        "wheel speed, the gear friction and the RW torque over a grid, run the three controllers on the three "
        "surfaces at each point, and count a point only if every run stays physically valid (wheels on the ground, "
        "friction within the floor's, wheel speed below the no-load speed).",
        f"Of {s['n_points']} points, {s['n_inside']} reproduce all {n_out} outcomes"
        + (f": all have at least {_fmt(s['least_torque_inside_Nm'], 'N m')} of drive torque, a no-load speed of at "
           f"least {_fmt(s['least_speed_inside_rad_s'], 'rad/s')} and so an electrical power at the current limit "
           f"of at least {_fmt(s['least_power_inside_W'], 'W')}" if s["n_inside"] else "")
        + f"; the paper's settling-time orderings all hold at {s['n_inside_orderings_matched']} of them.",
    ]
    if rec is not None:
        parts.append(f"The main reading, the {reading_label(main)}, is {'inside' if rec['inside'] else 'outside'} "
                     f"({rec['n_outcomes_matched']} of {n_out} outcomes).")
    parts.append("Caveat: the weights are those tuned for the " + reading_label(env["weights_from"])
                 + ", not re-tuned at each point" + ("; this is the coarse grid of the quick build." if env.get("quick")
                                                    else "."))
    return " ".join(parts)


def render(bundle_dir: str | Path) -> Report:
    """The envelope report of the bundle in ``bundle_dir`` (files only)."""
    env = read_json(bundle_dir, ENVELOPE_FILE)
    session = read_json(bundle_dir, "session.json")
    prov = session["provenance"]
    quick = bool(env.get("quick"))
    rep = Report("Which actuators reproduce Jones and Stol (ACRA 2010)? The actuator envelope of Figs. 5-9",
                 f"Envelope study, commit {prov['git_commit'][:12]}, {prov['created_utc']}"
                 + (" (quick build: the coarse grid, no re-tuning check)" if quick else ""))
    rep.abstract(_abstract(env))
    rep.section("Introduction")
    rep.paragraph(_plain(env, env["choices"]["question"]))
    rep.paragraph(
        f"Every point of the map is the reference plant of the studies beyond the paper, the "
        f"<b>{reading_label(env['base'])}</b>, with the point's actuators; its LQRs have the weights tuned for the "
        f"{reading_label(env['weights_from'])}."
    )
    rep.section("Results")
    add_envelope(rep, env, "")
    rep.appendices()
    rep.section("Provenance")
    wall = session.get("wall_s")
    load = session.get("machine", {}).get("load_average_before")
    rep.paragraph(
        f"Computed by the envelope session at commit {prov['git_commit'][:12]} on {prov['created_utc']}"
        + (f" in {wall:.0f} s" if isinstance(wall, (int, float)) else "")
        + (f" (load average {load[0]:.1f} before)" if load else "")
        + "; phases: " + ", ".join(f"{k} {v:.1f} s" for k, v in session.get("timings_s", {}).items()) + ".",
        small=True,
    )
    rep.section("How to reproduce")
    rep.code("nox -s envelope              # the fine grid and the re-tuning check, this PDF\n"
             "nox -s envelope -- --quick   # the coarse grid that CI runs\n"
             "nox -s report -- envelope    # re-render this PDF from its saved bundle")
    return rep
