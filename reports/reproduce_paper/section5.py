"""The "Section 5 replica" part of the reproduce_paper report, rendered from saved data.

:func:`load_section5` reads the Section 5 data of a bundle (``section5/section5.json``
and ``section5/series.npz``, written by the study); :func:`add_section5` adds
text, figures like Figs. 11 and 12 and the tables to a
:class:`reports.common.pdf.Report`.  The Sec. 5 claims are evaluated by the study
(``study/section5_claims.py``) and saved in ``claims.json``; this module only
prints them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from reports.common.bundle import read_json, read_series
from reports.common.style import READINGS, color, reading_label
from reports.common.text import NOT_SETTLED, num, plain_words
from reports.reproduce_paper.section5_text import PAPER, PERIOD_TOLERANCE
from reports.reproduce_paper.section5_text import mode as _mode
from reports.reproduce_paper.section5_text import modes_text as _modes_text
from reports.reproduce_paper.section5_text import outcome as _outcome
from reports.reproduce_paper.section5_text import paired as _paired

__all__ = ["add_section5", "add_section5_comparison", "load_section5", "load_section5_alternatives", "PAPER"]

VARIANTS = {
    "table1": "Table 1 RW (K_f,R = 0.7 N m s/rad)",
    "reduced_friction_rw": "RW friction halved (0.35 N m s/rad)",
}
CTRL = {"rw_reduced": "reduced [θ, dθ/dt, ω]", "rw_augmented": "augmented [+∫ω]"}


STATUS_TEXT = {"holds": "holds", "fails": "fails", "not_evaluated": "not evaluated", "calibrated": "calibrated"}
STATUS_COLOUR = {"holds": "#c8e6c9", "fails": "#ffcdd2", "not_evaluated": "#e0e0e0", "calibrated": "#fff3c4"}


_READINGS = tuple(READINGS)
"""The readings named in words by :mod:`reports.common.style` (any other name: its words from the name)."""


def _subsection(report: Any, title: str) -> None:
    """A numbered subsection inside the report's Section 5 section, or an unnumbered heading in a bare report."""
    try:
        report.subsection(title)
    except ValueError:
        report.heading(title, level=2)


def _variant(v: str) -> str:
    """A rig variant in words (``reduced_friction_rw`` -> ``RW friction halved``)."""
    return VARIANTS.get(v, plain_words(v)).split(" (")[0]


def _case(key: str) -> str:
    """A claim's case ``reading/variant`` in words: ``geared, Table 1 RW``."""
    reading, _, variant = key.partition("/")
    return reading_label(reading).removesuffix(" reading") + (f", {_variant(variant)}" if variant else "")


def _words(text: str) -> str:
    """A text the study wrote (evidence, choices) in a reader's words: readings and variants named."""
    names = {k: _variant(k) for k in VARIANTS}
    return plain_words(text, names | {n: reading_label(n).removesuffix(" reading") for n in _READINGS})


def load_section5(bundle_dir: str | Path) -> dict[str, Any] | None:
    """The Section 5 data of a bundle (``None`` if the bundle has none): JSON plus the figure series."""
    path = Path(bundle_dir) / "section5"
    if not (path / "section5.json").is_file():
        return None
    results = read_json(path, "section5.json")
    results["series"] = read_series(path / "series.npz")[0]
    return results


def load_section5_alternatives(bundle_dir: str | Path) -> list[dict[str, Any]]:
    """The Section 5 data under the alternative readings (``section5_<reading>/``), in name order (no series)."""
    out = []
    for path in sorted(Path(bundle_dir).glob("section5_*")):
        if (path / "section5.json").is_file():
            out.append(read_json(path, "section5.json"))
    return out


COMPARISON_RUNS = (
    ("table1/rw_reduced", "reduced RW controller, Table 1 RW"),
    ("table1/rw_augmented", "augmented RW controller, Table 1 RW"),
    ("reduced_friction_rw/rw_reduced", "reduced RW controller, K_f,R halved"),
    ("reduced_friction_rw/rw_augmented", "augmented RW controller, K_f,R halved"),
    ("drive/eq3", "drive as RW: Eq. 3 only"),
    ("drive/eq3+backemf", "drive as RW: + back-EMF"),
    ("drive/lossless+backemf", "drive as RW: lossless gears + back-EMF"),
    ("drive/lossless+backemf/no_imbalance", "drive as RW: lossless + back-EMF, no imbalance"),
)
"""The key outcomes compared across readings (run key, row label)."""


def add_section5_comparison(report: Any, main: dict[str, Any], alternatives: list[dict[str, Any]],
                            claims: list[dict[str, Any]] | None = None) -> None:
    """A table of the key Section 5 outcomes under the main reading and each alternative (saved data only).

    ``claims``: the main reading's Section 5 claims; those whose ``alternative`` status differs are listed.
    """
    if not alternatives:
        return
    results = [main, *alternatives]
    names = [reading_label(r["interpretation"]) for r in results]
    _subsection(report, "Section 5 under the alternative reading")

    def cell(r: dict[str, Any], key: str) -> str:
        m = r["runs"].get(key)
        if m is None:
            return "-"
        text = _outcome(m)
        if key.startswith("drive/"):
            text += f"; max wheel {m['max_wheel_rel_speed_rad_s']:.1f} rad/s"
        return text

    rows = [[label, *(cell(r, key) for r in results)] for key, label in COMPARISON_RUNS]
    vd = [r["voltage_drive"] for r in results]
    rows.append(["drive back-EMF k_e (motor) / k_e N (wheel)",
                 *(f"{d['k_e']:.4g} / {d['k_e'] * d['gear_ratio']:.4g} V s/rad" for d in vd)])
    rows.append(["no-load wheel speed V_s / (k_e N)", *(f"{d['no_load_wheel_speed_rad_s']:.3g} rad/s" for d in vd)])
    rows.append(["drive peak torque at the wheels",
                 *(f"{r['plants']['table1']['k_drive'] * r['plants']['table1']['i_max_drive']:.0f} N m"
                   for r in results)])
    report.table(["run", *(f"{n.removesuffix(' reading')} (main)" if i == 0 else n.removesuffix(" reading")
                           for i, n in enumerate(names))], rows,
                 caption="Key Section 5 outcomes under each reading (first seed; the same runs, seeds and sensor "
                         "model). The RW runs are the same in every reading (the drive is idle and its gear friction "
                         "is read alike); the drive-as-RW runs follow the reading's torque and back-EMF constants.")
    m, a = main["runs"], alternatives[0]["runs"]
    same = all(m[k]["fell"] == a[k]["fell"] and m[k]["t_fall_s"] == a[k]["t_fall_s"]
               for k, _ in COMPARISON_RUNS if not k.startswith("drive/") and k in m and k in a)
    report.paragraph(
        "Each reading's back-EMF constant follows its torque constant (SI: k_e N = one motor's K_t at the wheel). "
        f"Under the {names[0]} (k_e N = {vd[0]['k_e'] * vd[0]['gear_ratio']:.4g} V s/rad, so the drive runs out of "
        f"voltage at {vd[0]['no_load_wheel_speed_rad_s']:.3g} rad/s); under the {names[1]} it is "
        f"{vd[1]['k_e'] * vd[1]['gear_ratio']:.4g} V s/rad ({vd[1]['no_load_wheel_speed_rad_s']:.3g} rad/s). "
        f"Drive as RW with the back-EMF: {_outcome(m['drive/eq3+backemf'])} under the {names[0]}, "
        f"{_outcome(a['drive/eq3+backemf'])} under the {names[1]}. The RW controllers' outcomes are "
        + ("identical under both readings." if same else "different between the readings (see the table).")
    )
    differ = [c for c in claims or () if c.get("alternative") and c["alternative"]["status"] != c["status"]]
    if claims:
        report.paragraph(
            "The Section 5 claims are evaluated under the main reading. "
            + ("Claims whose verdict differs under the alternative: "
               + "; ".join(f"{c['id']} ({_case(c['interpretation'])}): {STATUS_TEXT[c['status']]} under the "
                           f"{names[0]}, {STATUS_TEXT[c['alternative']['status']]} under the {names[1]}"
                           for c in differ) + "."
               if differ else "Every claim has the same verdict under the alternative.")
        )


def _nl_outcome(d: dict[str, Any]) -> str:
    if "nonlinear_fell" not in d:
        return "not run"
    if d["nonlinear_fell"]:
        return f"falls at {d['nonlinear_t_fall_s']:.2f} s"
    peak = d.get("nonlinear_oscillation_period_s")
    return f"balances {d['nonlinear_duration_s']:.0f} s, " + (
        f"tilt spectrum resonance at {peak:.2f} s" if peak is not None else "no tilt spectrum resonance"
    )


# --------------------------------------------------------------------------- #
# figures                                                                      #
# --------------------------------------------------------------------------- #


def _fig11(results: dict[str, Any], window_s: float = 30.0):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(9.0, 5.4), sharex=True)
    for j, v in enumerate(VARIANTS):
        for ctrl, colour in ((c, color(c)) for c in ("rw_reduced", "rw_augmented")):
            s = results["series"][f"{v}/{ctrl}"]
            k = s["t"] <= window_s
            ax[0, j].plot(s["t"][k], s["theta_meas_deg"][k], color=colour, lw=0.7, label=f"{CTRL[ctrl]} (measured)")
            ax[0, j].plot(s["t"][k], s["theta_deg"][k], color=colour, lw=0.7, ls=":", label=f"{CTRL[ctrl]} (true)")
            ax[1, j].plot(s["t"][k], s["omega"][k], color=colour, lw=0.8, label=CTRL[ctrl])
        ax[0, j].axhline(results["balance_tilt_deg"], color="k", lw=0.5, ls="--")
        ax[0, j].set_title(VARIANTS[v], fontsize=9)
        ax[0, j].set_ylim(-10, 12)
        ax[1, j].set_xlabel("t (s)")
    ax[0, 0].set_ylabel("tilt (deg)")
    ax[1, 0].set_ylabel("RW speed ω (rad/s)")
    ax[0, 0].legend(fontsize=6, loc="lower right")
    fig.tight_layout()
    return fig


def _fig_sweeps(results: dict[str, Any]):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(9.0, 3.2))
    dur = results["duration_s"]
    for ctrl, colour in ((c, color(c)) for c in ("rw_reduced", "rw_augmented")):
        rows = [m for m in results["friction_sweep"] if m["controller"] == ctrl]
        b = [m["b_rw"] for m in rows]
        t = [m["t_fall_s"] if m["fell"] else dur for m in rows]
        ax[0].semilogy(b, t, "o-", color=colour, label=CTRL[ctrl])
    ax[0].axhline(
        PAPER["reduced_fall_s"], color=color("rw_reduced"), ls=":", lw=0.8, label="paper: reduced falls at 38 s"
    )
    ax[0].set_xlabel("RW gear friction K_f,R (N m s/rad)")
    ax[0].set_ylabel(f"time to fall (s; {dur:.0f} = balanced)")
    ax[0].legend(fontsize=7)
    for v, ls in (("table1", "-"), ("reduced_friction_rw", "--")):
        for ctrl, colour in ((c, color(c)) for c in ("rw_reduced", "rw_augmented")):
            rows = [
                d
                for d in results["delay_sweep"]
                if d["variant"] == v
                and d["controller"] == ctrl
                and d["delay_steps"] > 0
                and d.get("delay_model", "imu") == "imu"
            ]
            uni = [
                d
                for d in results["delay_sweep"]
                if d["variant"] == v and d["controller"] == ctrl and d.get("delay_model") == "uniform"
            ]
            if uni and v == "reduced_friction_rw":
                ax[1].plot(
                    [d["delay_ms"] for d in uni],
                    [d["period_s"] for d in uni],
                    ":",
                    color=colour,
                    marker="s",
                    label=f"{CTRL[ctrl]}, {_variant(v)}, delay on all channels",
                )
            ax[1].plot(
                [d["delay_ms"] for d in rows],
                [d["period_s"] for d in rows],
                ls,
                color=colour,
                marker="o",
                label=f"{CTRL[ctrl]}, {_variant(v)}",
            )
            for d in rows:
                if not d["stable"]:
                    ax[1].plot(d["delay_ms"], d["period_s"], "x", color="k")
    ax[1].axhline(PAPER["period_s"], color="k", ls=":", lw=0.8, label="paper: 0.4 s")
    ax[1].set_xlabel("delay (ms); x = linear loop unstable")
    ax[1].set_ylabel("least-damped mode period (s)")
    ax[1].legend(fontsize=6)
    fig.tight_layout()
    return fig


def _fig_drive(results: dict[str, Any]):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(9.0, 3.0))
    for key, colour in (
        ("drive/eq3", "tab:green"),
        ("drive/eq3+backemf", "tab:olive"),
        ("drive/lossless+backemf", "tab:purple"),
    ):
        s = results["series"][key]
        k = s["t"] <= 5.0
        ax[0].plot(s["t"][k], s["theta_deg"][k], color=colour, lw=0.8, label=key.split("/", 1)[1])
        ax[1].plot(s["t"][k], s["phi_dot"][k] - s["theta_dot"][k], color=colour, lw=0.8)
    m = results["runs"]["drive/eq3"]
    for sign in (1, -1):
        ax[1].axhline(
            sign * m["friction_wheel_speed_limit_rad_s"],
            color="tab:green",
            ls=":",
            lw=0.8,
            label="±friction limit (Table 1)" if sign > 0 else None,
        )
        ax[1].axhline(
            sign * results["voltage_drive"]["no_load_wheel_speed_rad_s"],
            color="tab:purple",
            ls=":",
            lw=0.8,
            label="±back-EMF limit (72 V)" if sign > 0 else None,
        )
    ax[0].set_ylabel("true tilt (deg)")
    ax[0].set_ylim(-50, 50)
    ax[1].set_ylabel("wheel speed rel. body (rad/s)")
    for a in ax:
        a.set_xlabel("t (s)")
    ax[0].legend(fontsize=7)
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    return fig


def _fig12(results: dict[str, Any], window_s: float = 20.0):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(9.0, 5.0), sharex=True)
    for j, v in enumerate(VARIANTS):
        for key, colour, label in (
            ("no_slip", "tab:blue", "no-slip, wheels rolling"),
            ("no_slip_locked_drive", "tab:orange", "no-slip, wheels tied to body"),
        ):
            s = results["series"][f"sec52/{v}/{key}"]
            k = s["t"] <= window_s
            ax[0, j].plot(s["t"][k], s["theta_meas_deg"][k], color=colour, lw=0.7, label=label)
            ax[1, j].plot(s["t"][k], s["omega"][k], color=colour, lw=0.7)
        ax[0, j].set_title(VARIANTS[v], fontsize=9)
        ax[0, j].set_ylim(-50, 50)
        ax[1, j].set_xlabel("t (s)")
    ax[0, 0].set_ylabel("measured tilt (deg)")
    ax[1, 0].set_ylabel("RW speed ω (rad/s)")
    ax[0, 0].legend(fontsize=7)
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------- #
# the section                                                                  #
# --------------------------------------------------------------------------- #


def add_section5(report: Any, results: dict[str, Any], claims: list[dict[str, Any]]) -> None:
    """Add the "Section 5 replica" to ``report`` (a :class:`reports.common.pdf.Report`).

    Parameters
    ----------
    report
        The report being built.
    results
        The saved Section 5 data (:func:`load_section5`).
    claims
        The ``s5-`` records of ``claims.json`` (computed by the study).
    """
    dur = results["duration_s"]
    runs, s52, inertia = results["runs"], results["sec52"], results["inertia"]
    if results["quick"]:
        report.paragraph(
            f"<b>Quick build:</b> the 10-minute runs of this section were shortened to {dur:.0f} s and "
            f"{results['n_seeds']} seeds; the claims about 10-minute runs are marked not evaluated (here and in "
            "the saved claims alike)."
        )
    report.paragraph(
        "Sec. 5 reports experiments on the real robot. They are rerun here in simulation. The plant is the "
        "<i>rig</i>: bearings on the drive axles carry the robot, the axle is fixed and the drive wheels and the RW "
        "spin freely (I_O d²θ/dt² = a g sin(θ+β) − T_M − T_R, I_W d²φ/dt² = T_M, I_R dω/dt = T_R). It is checked "
        "against an "
        "independent SymPy derivation, by energy conservation and the power balance. β is a "
        "COM offset (a parameter of every plant model, 0 unless set) that gives the 3° imbalance. "
        "The controllers run at 50 Hz with a zero-order hold and see a seeded sensor model (bias, drift, noise, "
        "delay line) in the one compiled closed loop of all studies. The controllers are the reduced [θ, dθ/dt, ω] and "
        "the augmented [θ, dθ/dt, ω, ∫ω] LQR, designed with python-control on the CasADi linearisation of the rig. "
        f"Under the {reading_label(results['interpretation'])}; seeds {results['base_seed']} to "
        f"{results['base_seed'] + results['n_seeds'] - 1}, all recorded in the bundle."
    )
    report.paragraph("<b>Modelling choices</b> (each is a guess where the paper gives no value):")
    report.bullets([f"<b>{plain_words(k)}</b>: {_words(v)}" for k, v in results["choices"].items()])

    # -- Sec. 5.1 -----------------------------------------------------------
    _subsection(report, "The frictionless rig (paper Sec. 5.1): reduced and augmented RW controllers")
    seed = results["base_seed"]
    report.figure(
        _fig11(results),
        "As the paper's Fig. 11: measured (solid) and true (dotted) tilt and RW speed after a 5° "
        f"initial tilt, first 30 s of the {dur:.0f} s runs (seed {seed}). Dashed: the true balance tilt, 3°. "
        "Left: Table 1's RW friction; right: the friction halved.",
    )
    rows = []
    for v in VARIANTS:
        for ctrl in CTRL:
            for suffix, label in (
                ("", "3° imbalance"),
                ("/balance_-3deg", "−3° imbalance"),
                ("/ideal", "ideal sensors, no imbalance"),
            ):
                m = runs[f"{v}/{ctrl}{suffix}"]
                mode = _mode(results, v, ctrl, results["sensor"]["delay_steps"][1] if suffix != "/ideal" else 0)
                rows.append(
                    [
                        VARIANTS[v].split(" (")[0],
                        CTRL[ctrl],
                        label,
                        _outcome(m),
                        num(m["settling_time_s"], missing=NOT_SETTLED),
                        num(m["oscillation_period_s"], missing="none"),
                        _modes_text(mode.get("modes"))
                        if "modes" in mode
                        else f"{num(mode['period_s'])} / {num(mode['damping'])}",
                        num(m["final_tilt_deg"]),
                        num(m["final_measured_tilt_deg"]),
                        num(m["final_rw_speed_rad_s"], 1),
                        f"{m['max_rw_speed_fraction']:.0%}",
                    ]
                )
    report.table(
        [
            "RW",
            "controller",
            "case",
            "outcome",
            "settling (s)",
            "tilt spectrum resonance (s)",
            "loop modes: period / damping",
            "final tilt (°)",
            "final measured (°)",
            "final ω (rad/s)",
            "max RW speed / limit",
        ],
        rows,
        caption=f"Sec. 5.1 runs ({dur:.0f} s; ideal runs 120 s or shorter). Paper: the reduced controller "
        "settles in about 5 s and falls after about 38 s, the augmented one settles in about 15 s and balances "
        "for over 10 minutes; oscillation period about 0.4 s. 'Loop modes' are all complex pairs of "
        "the linearised 50 Hz loop with the modelled delay (none for the ideal case), sorted by period. "
        f"'Tilt spectrum resonance': a Welch peak whose prominence is at least {results['peak_prominence']:g} times "
        "the running median of the spectrum, else 'none'.",
        col_widths=[1.2, 1.3, 1.4, 1.2, 0.8, 0.9, 1.1, 0.7, 0.8, 0.8, 0.8],
    )
    seed_rows = []
    for key, ms in results["seed_sweep"].items():
        v, ctrl = key.split("/")
        seed_rows.append([VARIANTS[v].split(" (")[0], CTRL[ctrl]] + [_outcome(m) for m in ms])
    report.table(
        ["RW", "controller"] + [f"seed {results['base_seed'] + i}" for i in range(results["n_seeds"])],
        seed_rows,
        caption="Outcome over the seeds of the sensor errors.",
    )
    report.figure(
        _fig_sweeps(results),
        "Left: time to fall against the RW gear friction (which sets the RW speed limit "
        f"30 N m / K_f,R), seed {seed}, both controllers redesigned for each friction. Right: period of the "
        "least-damped mode of the linearised 50 Hz loop against the delay, on the IMU channels only "
        "(solid, dashed) and, with the friction halved, on every channel (dotted, squares); x: the linear "
        "loop is unstable there. The least-damped pair is not always the same mode family.",
    )
    t1 = runs["table1/rw_augmented"]
    t1r = runs["table1/rw_reduced"]
    v2r, v2a = runs["reduced_friction_rw/rw_reduced"], runs["reduced_friction_rw/rw_augmented"]
    pl1, pl2 = results["plants"]["table1"], results["plants"]["reduced_friction_rw"]
    w1 = pl1["k_rw"] * pl1["i_max_rw"] / pl1["b_rw"]
    w2 = pl2["k_rw"] * pl2["i_max_rw"] / pl2["b_rw"]
    h1 = pl1["I_R"] * w1
    tau_imb = pl1["a"] * pl1["g"] * np.sin(np.radians(results["balance_tilt_deg"]))
    ordered = [
        (r["b_rw"], r["t_fall_s"])
        for r in results["friction_sweep"]
        if r["controller"] == "rw_reduced"
        for a in results["friction_sweep"]
        if a["controller"] == "rw_augmented" and a["b_rw"] == r["b_rw"] and r["fell"] and not a["fell"]
    ]
    ordered_text = (
        (
            "for K_f,R = "
            + ", ".join(f"{b:g} (reduced falls at {t:.1f} s)" for b, t in ordered)
            + " N m s/rad, where the reduced controller falls within seconds, not after 38 s"
        )
        if ordered
        else "for none of the tested frictions"
    )
    report.paragraph(
        "<b>Why the figures differ from the paper's.</b> With Table 1's RW friction "
        f"({pl1['b_rw']:g} N m s/rad), Eq. 3 caps the RW at {pl1['k_rw'] * pl1['i_max_rw']:.0f} N m / "
        f"{pl1['b_rw']:g} = "
        f"{w1:.0f} rad/s relative to the body: {h1:.1f} N m s of angular momentum. The "
        f"{results['balance_tilt_deg']:g}° imbalance needs a g sin {results['balance_tilt_deg']:g}° = {tau_imb:.1f} "
        "N m "
        f"until the body leans over to its balance point, and drains that in about {h1 / tau_imb:.1f} s. Result "
        f"with Table 1's RW: reduced {_outcome(t1r)}, augmented {_outcome(t1)}. Without the imbalance and "
        f"sensor errors: reduced {_outcome(runs['table1/rw_reduced/ideal'])}, augmented "
        f"{_outcome(runs['table1/rw_augmented/ideal'])}, with up to "
        f"{runs['table1/rw_augmented/ideal']['max_rw_speed_fraction']:.0%} of the RW speed range. With "
        f"the friction halved ({w2:.0f} rad/s): reduced {_outcome(v2r)}, augmented {_outcome(v2a)}. "
        f"The reduced controller ends with the RW at {num(v2r['final_rw_speed_rad_s'], 0, 'rad/s')} "
        f"({abs(v2r['final_rw_speed_rad_s'] or 0.0) / v2r['rw_friction_speed_limit_rad_s']:.0%} of its limit). "
        "With friction in the RW, a reduced controller under a constant imbalance has an equilibrium: true tilt at "
        "the balance point, RW torque zero, RW speed proportional to the measured tilt offset. So it only falls if "
        "that speed, plus the transient, goes beyond the limit. The augmented one drives the RW back to "
        f"{num(v2a['final_rw_speed_rad_s'], 1, 'rad/s')} and settles at {num(v2a['final_tilt_deg'], 2, '°')} true "
        f"(measured {num(v2a['final_measured_tilt_deg'], 2, '°')}: imbalance plus the +1° bias and the drift). "
        "The paper gives the same reason, the missing integral. The friction sweep shows the paper's ordering (the "
        f"reduced controller falls, the augmented one balances) {ordered_text}. A fall after tens of seconds "
        "needs a slow process, such as IMU drift or noise, that carries the RW speed across the limit. The seed "
        "sweep at the threshold (table below; frictions placed at the threshold of the sweep, not fitted to 38 s) "
        "shows this: the reduced controller runs close to its RW speed limit, and when it falls is a matter of the "
        "noise realisation, while the augmented one keeps the RW near rest."
    )
    if results.get("threshold_sweep"):
        trows = []
        for row in results["threshold_sweep"]:
            falls = [t for t in row["t_fall_s"] if t is not None]
            trows.append(
                [
                    f"{row['b_rw']:g}",
                    CTRL[row["controller"]],
                    f"{len(falls)} of {len(row['t_fall_s'])}",
                    ", ".join(f"{t:.0f}" for t in sorted(falls)) or "-",
                    num(float(np.median(falls)) if falls else None, 0, missing="no fall"),
                ]
            )
        report.table(
            ["K_f,R (N m s/rad)", "controller", "fell", "fall times (s)", "median (s)"],
            trows,
            caption=f"Seed sweep at the fall threshold ({results['threshold_sweep'][0]['duration_s']:.0f} s runs, "
            f"seeds {results['base_seed']}…{results['base_seed'] + len(results['threshold_sweep'][0]['seeds']) - 1}). "
            "Paper: the reduced controller fell after about 38 s.",
        )
    delay = results["sensor"]["delay_steps"][1]
    d1 = _mode(results, "reduced_friction_rw", "rw_augmented", delay)
    sweep_aug = [
        d
        for d in results["delay_sweep"]
        if d["variant"] == "reduced_friction_rw" and d["controller"] == "rw_augmented" and d["delay_steps"] > 0
    ]

    def near_0p4(model: str) -> str:
        """Delays of one model with a complex loop mode within 25 % of 0.4 s, with the nonlinear run."""
        out = []
        for d in (x for x in sweep_aug if x.get("delay_model", "imu") == model):
            modes = d.get("modes") or ([[d["period_s"], d["damping"]]] if d["period_s"] is not None else [])
            hit = [m for m in modes if abs(m[0] - PAPER["period_s"]) <= PERIOD_TOLERANCE * PAPER["period_s"]]
            if hit:
                out.append(
                    f"{d['delay_ms']:.0f} ms ({', '.join(f'{p:.2f} s / damping {z:.2f}' for p, z in hit)}; "
                    f"linear loop {'stable' if d['stable'] else 'unstable'}; nonlinear run {_nl_outcome(d)})"
                )
        return "; ".join(out) if out else "no delay of the sweep"

    near_text = near_0p4("imu")
    near_uniform = near_0p4("uniform")

    def sweep_rows(model: str) -> str:
        return "; ".join(
            f"{d['delay_ms']:.0f} ms: linear loop {'stable' if d['stable'] else 'unstable'}, nonlinear "
            f"run {_nl_outcome(d)}"
            for d in sweep_aug
            if d.get("delay_model", "imu") == model
        )

    peak = v2a["oscillation_period_s"]
    report.paragraph(
        f"<b>The 0.4 s oscillation.</b> With the a-priori delay of {delay} period(s) ({20 * delay} ms) on the IMU "
        f"channels, the complex modes of the linearised loop (friction halved, augmented) are "
        f"{_modes_text(d1.get('modes'))} (period / damping). The noise-driven tilt of the {dur:.0f} s run "
        + (
            f"has a resonant spectral peak at {peak:.2f} s."
            if peak is not None
            else "has no resonant spectral peak (no Welch peak stands out of its surroundings by the prominence "
            "criterion; the spectrum is a broad hump)."
        )
        + f" A complex mode within 25 % of 0.4 s appears with the IMU-only delay at {near_text}. The nonlinear "
        f"runs ({results['initial_tilt_deg']:g}° initial tilt, imbalance, sensor model, one seed, "
        f"{results['base_seed']}) "
        f"with that delay model: {sweep_rows('imu') or 'not run'}. The paper's explanation is a delay between the "
        "tilt-rate measurement and the motor; such a delay (computation, motor command) delays every channel alike, "
        "so the sweep also applies it to all four channels (the uniform model). There a mode within 25 % of 0.4 s "
        f"appears at {near_uniform}; nonlinear runs: {sweep_rows('uniform') or 'not run'}. The main runs keep the "
        "IMU-only one-period delay."
    )

    # -- drive wheels --------------------------------------------------------
    _subsection(report, "The drive wheels as reaction wheels (paper Sec. 5.1)")
    report.figure(
        _fig_drive(results),
        "Drive wheels as reaction wheels on the rig (controller [θ, dθ/dt, dφ/dt], RW idle, "
        "3° imbalance, sensor model): true tilt and wheel speed relative to the body, with Table 1's gear "
        "friction (Eq. 3), plus the back-EMF limit of a 72 V Segway-class drive, and with lossless gears "
        "and the back-EMF limit.",
    )
    drows = []
    for key in ("drive/eq3", "drive/eq3+backemf", "drive/lossless+backemf", "drive/lossless+backemf/no_imbalance"):
        m = runs[key]
        drows.append(
            [
                dict(COMPARISON_RUNS)[key].removeprefix("drive as RW: ")
                + (" (CVODES)" if m.get("integrator") == "cvodes" else ""),
                _outcome(m),
                f"{m['max_wheel_rel_speed_rad_s']:.1f}",
                num(m["friction_wheel_speed_limit_rad_s"], 1, missing="none"),
                num(m["no_load_wheel_speed_rad_s"], 1, missing="none (no back-EMF)"),
            ]
        )
    report.table(
        [
            "drive model",
            "outcome",
            "max wheel speed (rad/s)",
            "friction limit T_max / K_f (rad/s)",
            "back-EMF limit V_s / (k_e N) (rad/s)",
        ],
        drows,
        caption="Drive wheels as reaction wheels.",
    )
    e3, eb = runs["drive/eq3"], runs["drive/eq3+backemf"]
    lb, nb = runs["drive/lossless+backemf"], runs["drive/lossless+backemf/no_imbalance"]
    vd = results["voltage_drive"]
    w0, wf = vd["no_load_wheel_speed_rad_s"], e3["friction_wheel_speed_limit_rad_s"]
    binds = "the back-EMF limit binds first" if w0 < wf else "the gear friction binds first"
    report.paragraph(
        f"Under the {reading_label(results['interpretation'])} the drive gives "
        f"{pl1['k_drive'] * pl1['i_max_drive']:.0f} N m at the wheels; with Table 1's gear friction "
        f"({pl1['b_drive']:g} N m s/rad for the two motors) the full torque is "
        f"gone at a relative wheel speed of {wf:.1f} rad/s, and the back-EMF of the {vd['gear_ratio']:g}:1 drive "
        f"(k_e = {vd['k_e']:.4g} V s/rad at the motor, k_e N = {vd['k_e'] * vd['gear_ratio']:.4g} V s/rad at the "
        f"wheel, from the reading's torque constant; SI: k_e = k_t) leaves no current at {w0:.3g} rad/s with "
        f"{vd['supply_V']:g} V: {binds}. Eq. 3 alone: the wheels reach {e3['max_wheel_rel_speed_rad_s']:.1f} rad/s "
        f"and the robot {_outcome(e3)}. With the back-EMF limit: {eb['max_wheel_rel_speed_rad_s']:.1f} rad/s, "
        f"{_outcome(eb)}. With lossless gears and the back-EMF limit: {lb['max_wheel_rel_speed_rad_s']:.1f} rad/s, "
        f"{_outcome(lb)}; without any imbalance, with the full sensor model (bias, drift, noise, delay): "
        f"{_outcome(nb)}. The paper found the drive wheels ineffective as reaction wheels and blamed the back-EMF "
        "(because of the gear ratio of 24)."
        + (" Runs marked CVODES used the stiff integrator: the back-EMF braking (time constant below the "
           "RK4 step) is too stiff for the rig's RK4." if any(runs[k].get("integrator") == "cvodes"
                                                                 for k in runs if k.startswith("drive/")) else "")
    )

    # -- Sec. 5.2 -----------------------------------------------------------
    _subsection(report, "The augmented controller on the no-slip surface (paper Sec. 5.2)")
    report.figure(
        _fig12(results),
        "Like Fig. 12: the augmented controller, designed on the rig and not retuned, on "
        "the no-slip surface with the same sensor model and imbalance. Blue: wheels free to roll (drive "
        "idle, Table 1 gear friction). Orange: wheels tied to the body (gear friction 30 N m s/rad), so "
        "the robot pivots about the contact point.",
    )
    srows = []
    for v in VARIANTS:
        for key, label in (
            ("rig", "rig"),
            ("no_slip", "no-slip, rolling"),
            ("tire_k3", "tire slip μ = 3 v_r"),
            ("ice", "ice law (Eq. 2)"),
            ("no_slip_locked_drive", "no-slip, wheels tied to body"),
        ):
            m = s52[f"{v}/{key}"]
            srows.append(
                [
                    VARIANTS[v].split(" (")[0],
                    label,
                    _outcome(m),
                    "fell at {:.2f} s".format(m["ideal_t_fall_s"]) if m["ideal_fell"] else "balanced",
                    _modes_text(m["linear_modes"])
                    if "linear_modes" in m
                    else f"{num(m['linear_period_s'], 3)} / {num(m['linear_damping'])}",
                    "yes" if m["linear_stable"] else "no",
                    f"{m['max_rw_speed_fraction']:.0%}",
                ]
            )
    report.table(
        [
            "RW",
            "contact",
            "outcome",
            "ideal sensors, no imbalance",
            "loop modes: period / damping",
            "linear loop stable",
            "max RW speed / limit",
        ],
        srows,
        caption=f"Sec. 5.2 ({dur:.0f} s runs). Paper: fails within about 10 s, with a longer oscillation "
        "period than on the rig.",
    )
    ns = s52["reduced_friction_rw/no_slip"]
    lk = s52["reduced_friction_rw/no_slip_locked_drive"]
    rg = s52["reduced_friction_rw/rig"]
    lk_ideal = f"it fell at {lk['ideal_t_fall_s']:.2f} s" if lk["ideal_fell"] else "it balanced"
    ns_state = (
        f"stays up (a bounded oscillation: tilt std {num(ns['tilt_std_deg'], 2, '°')} over the last part of the run)"
        if not ns["fell"] and not ns["linear_stable"]
        else ("falls" if ns["fell"] else "settles")
    )

    def family_text(other: dict[str, Any]) -> str:
        pairs = _paired(rg.get("linear_modes") or [], other.get("linear_modes") or [])
        if not pairs:
            return "modes not recorded"
        return "; ".join(
            f"{r:.2f} s on the rig -> {o:.2f} s ({'longer' if o > r else 'shorter'}, damping {zo:.2f})"
            for r, _, o, zo in pairs
        )

    report.paragraph(
        "<b>What the model predicts.</b> The inertia the RW torque has to turn depends on what the wheels do: "
        f"{inertia['I_O_axle']:.2f} kg m² about the fixed axle (rig), {inertia['I_free_rolling']:.2f} kg m² if "
        f"the wheels roll freely, {inertia['I_contact_locked']:.2f} kg m² if they are tied to the body and the robot "
        "pivots about the contact point (the paper's explanation). Wheels rolling (RW friction halved): "
        "the rig-tuned loop's complex modes, each paired with the rig's mode of the same family (sorted by "
        f"period): {family_text(ns)}. The linear loop is {'stable' if ns['linear_stable'] else 'unstable'}, "
        f"and the nonlinear model {ns_state} ({_outcome(ns)}; RW up to {ns['max_rw_speed_fraction']:.0%} of its "
        f"limit). Wheels tied to the body: {family_text(lk)}; linear loop "
        f"{'stable' if lk['linear_stable'] else 'unstable'}; {_outcome(lk)}; with ideal sensors {lk_ideal}. "
        "So the tied-wheel case "
        + ("fails early, as " if lk["fell"] and lk["t_fall_s"] <= PAPER["no_slip_fail_s"]
           else "does not fail early, unlike ")
        + "the paper's Sec. 5.2 robot. A simple tire "
        "effect, a finite slip stiffness (μ = 3 v_r) or the ice law, changes the outcome "
        f"{'little' if s52['reduced_friction_rw/tire_k3']['fell'] == ns['fell'] else 'qualitatively'} (table above). "
        "A contact patch that moves the pivot was not modelled."
    )

    _subsection(report, "Section 5 claims")
    report.table(
        ["id", "claim", "case", "status", "evidence"],
        [
            [
                f"<font size=5.5>{c['id']}</font>",
                c["text"],
                f"<font size=6>{_case(c['interpretation'])}</font>",
                STATUS_TEXT[c["status"]],
                _words(c["evidence"]),
            ]
            for c in claims
        ],
        caption="Claims of Sec. 5, evaluated by the study from the data of this section.",
        col_widths=[1.8, 2.3, 1.3, 0.9, 2.8],
        highlight={(i, 3): STATUS_COLOUR[c["status"]] for i, c in enumerate(claims)},
    )
    r1 = results["seed_sweep"]["table1/rw_reduced"]
    r2 = results["seed_sweep"]["reduced_friction_rw/rw_reduced"]

    def span(ms: list[dict[str, Any]]) -> str:
        falls = [m["t_fall_s"] for m in ms if m["fell"]]
        if not falls:
            return f"no fall in {dur:.0f} s"
        rng = f"{min(falls):.2f}" if min(falls) == max(falls) else f"{min(falls):.2f}-{max(falls):.2f}"
        return f"falls at {rng} s" + ("" if len(falls) == len(ms) else f" in {len(falls)} of {len(ms)} seeds")

    report.paragraph(
        "<b>Closing note: the figures next to the paper's.</b> Reduced controller: paper falls after about 38 s; "
        f"model {span(r1)} with Table 1's RW, {span(r2)} with the friction halved"
        + (f" (falls at {ordered[0][1]:.1f} s at K_f,R = {ordered[0][0]:g})" if ordered else "")
        + "".join(
            f"; at K_f,R = {r['b_rw']:g}, {sum(t is not None for t in r['t_fall_s'])} of {len(r['t_fall_s'])} "
            "seeds fall"
            + (
                f", median {np.median([t for t in r['t_fall_s'] if t is not None]):.0f} s"
                if any(t is not None for t in r["t_fall_s"])
                else ""
            )
            for r in results.get("threshold_sweep", [])
            if r["controller"] == "rw_reduced"
        )
        + ". Augmented controller: paper balances over 10 min; model "
        f"{span(results['seed_sweep']['reduced_friction_rw/rw_augmented'])} with the friction halved, "
        f"{span(results['seed_sweep']['table1/rw_augmented'])} with Table 1's RW. Oscillation period: paper 0.4 s; "
        f"model: loop modes {_modes_text(d1.get('modes'))} at the {20 * delay} ms IMU delay; a mode near 0.4 s with "
        f"the IMU-only delay at {near_text}; with the delay on every channel at {near_uniform}. "
        f"No-slip: paper fails within 10 s; model {_outcome(ns)} with the wheels rolling, {_outcome(lk)} with the "
        f"wheels tied to the body (friction halved)"
        + (f"; this report used the quick build's runs of {dur:.0f} s." if results["quick"] else ".")
    )
