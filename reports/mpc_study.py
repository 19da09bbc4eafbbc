"""The NMPC study report, rendered from its bundle (``reports/out/mpc_study/``) alone.

``render(bundle_dir) -> Report`` reads ``metrics.json``, ``timings.json``,
``basin.json``, ``sensor_ablation.json``, ``session.json``, ``series.npz`` and ``timings.npz`` (written
by ``study/mpc_study.py``); it imports nothing from ``study/``.  Names and
colours come from :mod:`reports.common.style`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property, partial
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from reports.common.bundle import read_json, read_series  # noqa: E402
from reports.common.pdf import Report  # noqa: E402
from reports.common.style import color, label, linestyle, look, surface_label  # noqa: E402
from reports.common.text import num  # noqa: E402

__all__ = ["render", "TARGETS"]

SURFACES = ("no_slip", "ice", "frictionless")
TARGETS = {"feedback_median_ms": 0.3, "feedback_max_ms": 1.0, "step_median_ms": 1.0, "step_p99_ms": 3.0,
           "tilt_vs_ipopt_deg": 0.1}
"""Issue 9's targets for the RTI at N = 50 on ice (the benchmark checks them too, with repeats)."""
PAPER_LQRS = ("baseline", "low_friction", "reaction_wheel")

plt.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3, "legend.fontsize": 7.5, "figure.dpi": 100})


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

    def outcome(self) -> tuple[str, str]:
        """``(overshoot, settling)`` as text at their resolution (0.01 deg; one control period)."""
        r = self.rec
        if r["fell"]:
            return f"fell at {r['t_fall_s']:.2f} s", "-"
        ts = r["settling_time_s"]
        return _f(r["overshoot_deg"], 2), ("not settled" if ts is None else _f(ts, 2))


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


_f = partial(num, missing="-")
"""A value in a table cell: ``num`` with the dash these tables use for a missing value."""


def _cost(v: float | None) -> str:
    """A closed-loop cost to four significant figures."""
    return num(v, spec=".4g", missing="-")


def _ms(v: float | None) -> str:
    """A time in ms: to 1 us below 10 ms, to 0.1 ms above."""
    return num(v, 3 if v is not None and v < 10 else 1, missing="-")


# --------------------------------------------------------------------------- #
# Figures                                                                      #
# --------------------------------------------------------------------------- #

def _tilt_figure(runs: Sequence[RunView], t_max: float) -> plt.Figure:
    fig, axes = plt.subplots(1, len(SURFACES), figsize=(10.0, 3.2), sharey=True)
    for ax, s in zip(axes, SURFACES, strict=True):
        for r in runs:
            if r.surface != s:
                continue
            sr = r.series
            ax.plot(sr.t, sr.theta_deg, color=color(r.controller), ls=linestyle(r.controller), lw=1.3,
                    label=label(r.controller) + (" (fell)" if r.fell else ""))
            if r.fell:
                ax.plot(sr.t[-1], sr.theta_deg[-1], "x", color=color(r.controller), ms=7, mew=2)
        ax.set_xlim(0, t_max)
        ax.set_ylim(-6, 14)
        ax.set_title(surface_label(s))
        ax.set_xlabel("t (s)")
    axes[0].set_ylabel("tilt (deg)")
    axes[-1].legend(loc="upper right", fontsize=6.5)
    fig.tight_layout()
    return fig


def _zoom_figure(runs: Sequence[RunView]) -> plt.Figure:
    """RTI minus IPOPT tilt, and the clipped LQR of the same cost minus IPOPT (the curves would hide each other)."""
    fig, axes = plt.subplots(1, len(SURFACES), figsize=(10.0, 2.8), sharey=False)
    for ax, s in zip(axes, SURFACES, strict=True):
        ref = next((r for r in runs if r.controller == "nmpc_ipopt" and r.surface == s), None)
        if ref is None:
            continue
        for name in ("nmpc_rti", "lqr_nmpc_cost"):
            r = next((x for x in runs if x.controller == name and x.surface == s), None)
            if r is None:
                continue
            n = min(len(r.series.t), len(ref.series.t))
            ax.plot(r.series.t[:n], r.series.theta_deg[:n] - ref.series.theta_deg[:n], color=color(name),
                    ls=linestyle(name), lw=1.2, label=f"{label(name)} - IPOPT")
        ax.set_title(surface_label(s))
        ax.set_xlabel("t (s)")
        ax.set_xlim(0, 1.0)
    axes[0].set_ylabel("tilt difference (deg)")
    axes[-1].legend(fontsize=6.5)
    fig.tight_layout()
    return fig


def _inputs_figure(runs: Sequence[RunView], t_max: float) -> plt.Figure:
    fig, axes = plt.subplots(2, len(SURFACES), figsize=(10.0, 4.6), sharex=True)
    for j, s in enumerate(SURFACES):
        for name in ("nmpc_rti", "reaction_wheel"):
            r = next((x for x in runs if x.controller == name and x.surface == s), None)
            if r is None:
                continue
            sr, c = r.series, color(name)
            axes[0, j].step(sr.t, sr["u_drive"], where="post", color=c, lw=1.2, label=f"{label(name)} drive")
            axes[0, j].step(sr.t, sr["u_rw"], where="post", color=c, lw=1.0, ls=":", label=f"{label(name)} RW")
            axes[1, j].plot(sr.t, sr["T_M"], color=c, lw=1.2, label=f"{label(name)} $T_M$")
            axes[1, j].plot(sr.t, sr["T_R"], color=c, lw=1.0, ls=":", label=f"{label(name)} $T_R$")
        axes[0, j].set_title(surface_label(s))
        axes[1, j].set_xlabel("t (s)")
        axes[1, j].set_xlim(0, t_max)
    axes[0, 0].set_ylabel("demanded current (A)")
    axes[1, 0].set_ylabel("torque (N m)")
    axes[0, -1].legend(fontsize=6)
    axes[1, -1].legend(fontsize=6)
    fig.tight_layout()
    return fig


def _cdf_figure(series: dict[str, np.ndarray], xlabel: str) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(6.5, 3.0))
    for name, ms in series.items():
        v = np.sort(np.asarray(ms))
        ax.step(v, np.arange(1, v.size + 1) / v.size, where="post", lw=1.3, label=name)
    ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("fraction of steps")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def _mismatch_figure(runs: Sequence[RunView], models: Sequence[str], t_max: float) -> plt.Figure:
    fig, axes = plt.subplots(2, len(SURFACES), figsize=(10.0, 4.8), sharex=True)
    for j, s in enumerate(SURFACES):
        for model in models:
            r = next((x for x in runs if x.controller == f"nmpc_rti[{model}]" and x.surface == s), None)
            if r is None:
                continue
            sr = r.series
            lk = look(r.controller, linewidth=1.2)  # a variant of the NMPC: its shade and marker
            lab = lk.label + (f" (fell at {sr.t[-1]:.2f} s)" if r.fell else "")
            axes[0, j].plot(sr.t, sr.theta_deg, **lk.kwargs(label=lab))
            axes[1, j].plot(sr.t, sr.omega, **lk.kwargs(label=lab))
        axes[0, j].set_title(f"surface: {surface_label(s)}")
        axes[0, j].set_ylim(-3, 12)
        axes[1, j].set_xlabel("t (s)")
        axes[1, j].set_xlim(0, t_max)
    axes[0, 0].set_ylabel("tilt (deg)")
    axes[1, 0].set_ylabel("RW speed (rad/s)")
    axes[0, -1].legend(fontsize=6.5)
    fig.tight_layout()
    return fig


def _basin_figure(basin: dict[str, Any]) -> plt.Figure:
    surfaces = sorted({s for d in basin["tilt_deg"].values() for s in d}, key=lambda s: SURFACES.index(s)
                      if s in SURFACES else 9)
    fig, axes = plt.subplots(1, len(surfaces), figsize=(3.4 * len(surfaces), 3.0), squeeze=False)
    rates = basin["rates_deg_s"]
    for ax, s in zip(axes[0], surfaces, strict=True):
        for name, by_s in basin["tilt_deg"].items():
            if s not in by_s:
                continue
            v = [np.nan if x is None else x for x in by_s[s]]
            ax.plot(rates, v, color=color(name), ls=linestyle(name), marker="o", ms=3, lw=1.2, label=label(name))
        ax.set_title(surface_label(s))
        ax.set_xlabel("initial tilt rate (deg/s)")
    axes[0, 0].set_ylabel("largest recovered tilt (deg)")
    axes[0, -1].legend(fontsize=6.5)
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------- #
# Text helpers                                                                 #
# --------------------------------------------------------------------------- #

def _gap(main: Sequence[RunView]) -> dict[str, float | None]:
    """Largest closed-loop tilt difference RTI vs IPOPT per surface (deg)."""
    out: dict[str, float | None] = {}
    for s in SURFACES:
        a = next((r for r in main if r.controller == "nmpc_rti" and r.surface == s), None)
        b = next((r for r in main if r.controller == "nmpc_ipopt" and r.surface == s), None)
        if a is None or b is None:
            out[s] = None
            continue
        n = min(len(a.series.t), len(b.series.t))
        out[s] = float(np.max(np.abs(a.series.theta_deg[:n] - b.series.theta_deg[:n])))
    return out


def _falls(b: Bundle) -> list[str]:
    return [f"{label(r.controller)} on {surface_label(r.surface)} ({r.part}, fell at {r.rec['t_fall_s']:.2f} s)"
            for r in b.runs if r.fell]


def _targets(timing: dict[str, Any], gap_ice: float | None) -> list[tuple[str, float | None, float, str]]:
    vals = {"feedback_median_ms": timing.get("feedback_ms_median"), "feedback_max_ms": timing.get("feedback_ms_max"),
            "step_median_ms": timing.get("solve_ms_median"), "step_p99_ms": timing.get("solve_ms_p99"),
            "tilt_vs_ipopt_deg": gap_ice}
    out = []
    for k, lim in TARGETS.items():
        v = vals[k]
        verdict = "not measured" if v is None else ("met" if v < lim else f"missed by {v - lim:.3g} ({v / lim:.1f}x)")
        out.append((k, v, lim, verdict))
    return out


def _rate_comparison(b: Bundle) -> str:
    diffs, flips = [], []
    for n in PAPER_LQRS:
        for s in SURFACES:
            a, c = b.get("lqr_1khz", n, s), b.get("main", n, s)
            if a is None or c is None:
                continue
            if a.fell != c.fell:
                flips.append(f"{label(n)} on {surface_label(s)}")
            elif a.rec["settling_time_s"] is not None and c.rec["settling_time_s"] is not None:
                diffs.append((abs(a.rec["settling_time_s"] - c.rec["settling_time_s"]), n, s))
    out = []
    if diffs:
        d, n, s = max(diffs)
        out.append(f"The largest change in settling time between 1 kHz and 50 Hz is {d:.2f} s ({label(n)} on "
                   f"{surface_label(s)}).")
    out.append("No LQR changes between falling and recovering." if not flips
               else "Outcome changes (fall vs recovery): " + ", ".join(flips) + ".")
    return " ".join(out)


def _rw_growing(r: RunView) -> bool:
    om = np.abs(r.series.omega)
    k = int(0.6 * (om.size - 1))
    return bool(om[-1] > 10.0 and om[-1] > 1.05 * om[k])


# --------------------------------------------------------------------------- #
# The report                                                                   #
# --------------------------------------------------------------------------- #

def _saturated(r: RunView, b: Bundle) -> float:
    """Share of control periods with either applied current at its Table 1 limit (5 A)."""
    lim = b.ablation.get("current_limits_a") or (5.0, 5.0)  # Table 1 (bundles before the ablation lack the key)
    u = np.column_stack([r.series["u_drive"], r.series["u_rw"]])[:-1]
    if u.shape[0] == 0:
        return 0.0
    return float(np.mean(np.any(np.abs(u) >= np.asarray(lim, float) * (1 - 1e-9), axis=1)))


_CASE_LABEL = {"ideal": "ideal", "noise": "noise only", "bias": "1 deg bias only", "delay": "delay only",
               "full": "full sensor"}


def _cell(r: dict[str, Any]) -> str:
    if r["fell"]:
        return f"fell {r['t_fall_s']:.2f} s"
    return f"up, {100 * r['saturated_fraction']:.0f} %"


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
        rows.append([label(c + ("[est]" if est else "")), surface_label(s)]
                    + [_cell(cells[k]) if k in cells else "-" for k in cases])
    rep.paragraph("<b>Why the loop fails with this sensor: an ablation.</b> Each error of Section 5's sensor alone, "
                  f"same seed ({ab['seed']}), {ab['duration_s']:g} s from {ab['initial_tilt_deg']:g} deg; 'up, X %': "
                  "stayed up with X % of the control periods at a current limit (the 10 deg start alone saturates a "
                  "few).")
    rep.table(["controller", "surface"] + [_CASE_LABEL.get(k, k) for k in cases], rows,
              caption="Sensor ablation (sensor_ablation.json). Noise: white noise of every channel; bias: the "
                      "constant 1 deg tilt error; delay: one control period on tilt and tilt rate; full: all of "
                      "them and the drift. [est]: behind the delay/offset estimator built for that case's sensor.")
    rad = ab.get("spectral_radius", {})
    rrows = []
    for s, by in rad.items():
        for g, v in by.items():
            rrows.append([label(g), surface_label(s), f"{v['ideal']:.4f}", f"{v['delay']:.3f}",
                          f"{v['delay_estimator']:.4f}", f"{v['estimator_error']:.3f}"])
    if rrows:
        rep.table(["gain", "surface", "no delay", "IMU delay", "delay + estimator", "estimator error"], rrows,
                  caption="Spectral radius of the linear 50 Hz loop upright (no current limit): the NMPC is "
                          "represented by its terminal LQR (the NMPC near upright with no constraint active). Constant "
                          "modes (positions without feedback, conserved momentum) are left out: a delay does not "
                          "change them. 'estimator error': radius of the estimator's error dynamics.")
    sentences = []
    bare = [r for r in runs if not r["estimator"]]
    comp = [r for r in runs if r["estimator"]]

    def by(rs: list[dict[str, Any]], case: str) -> list[dict[str, Any]]:
        return [r for r in rs if r["case"] == case]

    def sat(rs: list[dict[str, Any]]) -> str:
        v = [100 * r["saturated_fraction"] for r in rs]
        return f"{min(v):.0f}-{max(v):.0f} %" if v else "-"

    def falls(rs: list[dict[str, Any]]) -> str:
        f = [f"{label(r['controller'])} on {surface_label(r['surface'])}" for r in rs if r["fell"]]
        return ", ".join(f) if f else "none"

    sentences.append(f"White noise alone changes nothing that matters: falls {falls(by(bare, 'noise'))}, at a "
                     f"current limit {sat(by(bare, 'noise'))} of the periods against {sat(by(bare, 'ideal'))} "
                     "with the ideal sensor.")
    if rad:
        d = [v["delay"] for by_s in rad.values() for v in by_s.values()]
        i = [v["ideal"] for by_s in rad.values() for v in by_s.values()]
        e = [v["delay_estimator"] for by_s in rad.values() for v in by_s.values()]
        sentences.append(f"The one-period delay alone makes the linear loop unstable (radius {min(d):.2f}-"
                         f"{max(d):.2f} against at most {max(i):.4f} without it, for both gains; {max(e):.4f} with the "
                         "estimator); the current limits turn the "
                         f"growing oscillation into a saturated limit cycle: at a current limit "
                         f"{sat(by(bare, 'delay'))} of the periods, falls {falls(by(bare, 'delay'))}. Where the "
                         "reaction-wheel LQR 'balances' under Section 5's sensor, it is in this limit cycle.")
    sentences.append(f"The 1 deg bias alone: falls {falls(by(bare, 'bias'))}. The NMPC has no offset-free action "
                     "and its small wheel-speed weights give a tilt offset (bias, or a COM offset) a steady state at "
                     "wheel and RW speeds and a drive current beyond the limits, so it drifts towards them"
                     + _heading(by(bare, "bias")) + ".")
    sentences.append(f"Together (full sensor): falls {falls(by(bare, 'full'))}. Behind the estimator: falls "
                     f"{falls(comp)} over all cases; at a current limit {sat(by(comp, 'full'))} of the periods with "
                     f"the full sensor (ideal sensor, bare: {sat(by(bare, 'ideal'))}).")
    rep.bullets(sentences)


def _heading(runs: list[dict[str, Any]]) -> str:
    """Where the bias-only runs on no-slip ground end (wheel and RW speed, drive current over the last second)."""
    rows = [r for r in runs if r["surface"] == "no_slip" and "final_phi_dot_rad_s" in r]
    if not rows:
        return ""
    parts = [f"{label(r['controller'])}: {'fell, ' if r['fell'] else ''}wheel "
             f"{r['final_phi_dot_rad_s']:.1f} rad/s, RW {r['final_omega_rad_s']:.1f} rad/s, drive current "
             f"{r['drive_current_last_s_A']:.2f} A" for r in rows]
    return " (on no-slip ground at the end of the run: " + "; ".join(parts) + ")"


def render(bundle_dir: Path) -> Report:
    """The NMPC study report from the bundle in ``bundle_dir``."""
    b = Bundle(Path(bundle_dir))
    ses = b.session
    st = ses["settings"]
    mpc = st["mpc"]
    w = mpc["weights"]
    quick = st["quick"]
    main = b.part("main")
    gap = _gap(main)
    prov = ses.get("provenance", {})
    machine = ses["machine"]
    load = machine["load_average_after"]
    load_txt = ", ".join(f"{v:.1f}" for v in load)
    rti_ice = b.get("main", "nmpc_rti", "ice")
    ipopt_ice = b.get("main", "nmpc_ipopt", "ice")

    rep = Report("Nonlinear MPC at 50 Hz on low-traction ground",
                 f"Two-wheeled robot with reaction wheel, geared interpretation; "
                 f"{'QUICK run (CI): short runs, coarse basin' if quick else 'full run'}; "
                 f"commit {prov.get('git_commit', 'unknown')}")

    # -- summary ---------------------------------------------------------------------------
    rep.heading("Summary")
    bullets = []
    rti = [r for r in main if r.controller == "nmpc_rti"]
    if rti:
        falls = [surface_label(r.surface) for r in rti if r.fell]
        bullets.append("The NMPC (real-time iteration) " + ("balances on all three surfaces" if not falls else
                       f"falls on {', '.join(falls)}") + f" at 50 Hz from {st['initial_tilt_deg']:g} deg within the "
                       "current limits.")
    costs = {r.controller: r.rec["closed_loop_cost"] for r in main if r.surface == "ice" and not r.fell}
    if "nmpc_rti" in costs:
        others = sorted((v, k) for k, v in costs.items() if k != "nmpc_rti")
        bullets.append("Closed-loop cost on ice (the NMPC's stage cost along the run; lower is better): NMPC (RTI) "
                       f"{_cost(costs['nmpc_rti'])}; " + ", ".join(f"{label(k)} {_cost(v)}" for v, k in others) + ".")
    fl = _falls(b)
    bullets.append("Falls in this study: " + ("; ".join(fl) if fl else "none") + ".")
    if any(v is not None for v in gap.values()):
        bullets.append("RTI against converged IPOPT in closed loop, largest tilt difference: "
                       + ", ".join(f"{surface_label(s)} {v:.1e} deg" for s, v in gap.items() if v is not None)
                       + " (target 0.1 deg).")
    if rti_ice is not None and rti_ice.timing.get("feedback_ms_median") is not None:
        t = rti_ice.timing
        bullets.append(f"RTI on ice, N = {mpc['horizon']}, this run (load average {load_txt} on "
                       f"{machine['cpu_count']} cores): feedback (measurement to command) median "
                       f"{_ms(t['feedback_ms_median'])} ms, max {_ms(t['feedback_ms_max'])} ms; full step median "
                       f"{_ms(t['solve_ms_median'])} ms, p99 {_ms(t['solve_ms_p99'])} ms. Targets: "
                       + "; ".join(f"{k} {v}" for k, _, _, v in _targets(t, gap.get("ice")))
                       + ". The benchmark (nox -s bench_mpc) measures these with repeats and spread.")
    fail = b.part("failures")
    inj = [r for r in fail if r.rec.get("faults")]
    if inj:
        bullets.append("Injected faults (10 % failures, 10 % late, seeded): " + "; ".join(
            f"{label(r.controller)}: {r.rec['injected_failures']} failures and {r.rec['injected_late']} late "
            f"solutions, {r.rec['fallback_shift_steps']} shifted-plan and {r.rec['fallback_lqr_steps']} LQR steps, "
            + ("fell" if r.fell else "balanced") for r in inj) + ".")
    rep.bullets(bullets)

    # -- introduction -------------------------------------------------------------------------
    rep.heading("1. Introduction")
    rep.paragraph(
        "The paper balances a two-wheeled robot with a reaction wheel by LQR designs on three surfaces (no slip, an "
        "ice-like "
        "friction curve, frictionless). This study asks whether one optimisation-based controller, a nonlinear model "
        "predictive controller (NMPC) running at the robot's 50 Hz, does as well or better, what it costs in "
        "computation, "
        "and where it wins: with the current limits active (large initial tilts and tilt rates), under faults of the "
        "solver, with model error and with the sensor errors of Section 5.")

    # -- method -------------------------------------------------------------------------------
    rep.heading("2. Method")
    rep.paragraph(
        "<b>Problem.</b> Multiple shooting over N intervals of the 20 ms control period on the plant model of the "
        "study "
        "(slip-inclusive with the friction law of the design surface; the no-slip model on the no-slip surface), "
        f"integrated by CasADi's fixed-step RK4 ({mpc['substeps']} steps per interval) with the currents held. The "
        "measured state, the model's parameters and the weights are parameters of one symbolic problem.")
    rep.code(
        "min   sum_k dt (y_k' W y_k + u_k' R u_k) + x_N' P x_N,   y = [theta, theta_dot, phi_dot, omega, v_r]\n"
        "s.t.  x_0 = z(t),  x_{k+1} = F_RK4(x_k, u_k; model),  |u_drive| <= 5 A,  |u_rw| <= 5 A   (hard bounds)\n"
        "P:    discrete-time LQR cost-to-go of the same stage cost on the model linearised upright")
    rep.table(["weight", "theta", "theta_dot", "phi_dot", "omega", "v_r (slip)", "u_drive", "u_rw", "N", "dt"],
              [["value", f"{w['theta']:g}", f"{w['theta_dot']:g}", f"{w['phi_dot']:g}", f"{w['omega']:g}",
                f"{w['slip']:g}", f"{w['u_drive']:g}", f"{w['u_rw']:g}", str(mpc["horizon"]), f"{mpc['dt']:g} s"]],
              caption="Stage weights (per rad^2, (rad/s)^2, (m/s)^2, A^2; the stage cost is multiplied by dt).")
    rep.paragraph(
        "<b>Solvers.</b> (a) IPOPT to convergence (exact Hessian, tol 1e-8, warm-started with the shifted primal and "
        "dual "
        "solution): the reference. (b) The real-time iteration (one Gauss-Newton SQP step per sample), split into a "
        "<i>feedback</i>, from the measurement to the command, and a <i>preparation</i>, after the command: the "
        "preparation is one natively compiled CasADi function that updates the iterate with the last QP step, shifts "
        "it "
        "one stage (the new last input is the clipped terminal LQR), linearises the dynamics along it and condenses "
        "the QP "
        "onto the inputs (the positions x and phi enter neither dynamics nor cost, so the condensing runs on the other "
        "five states); the feedback is one call: the condensed dense QP (N nu = 100 variables at N = 50, box "
        "constraints) "
        "with the measured initial state, solved by DAQP through CasADi's QP interface. The first step prepares at the "
        "measurement from a rollout of the terminal LQR; that time counts as feedback. Every step's preparation and "
        "feedback times are recorded.")
    rep.paragraph(
        "<b>Fallback and faults.</b> A failed solve (solver status, non-finite result, exception) or a late solution "
        "never reaches the motors: the controller flies the rest of its last good plan (shifted), then the terminal "
        "LQR; "
        "every command is clipped to the limits. To exercise both levels, the failure runs inject seeded solver "
        "failures "
        "and late solutions (10 % of steps each, seed in session.json). A measurement with NaN or infinite entries "
        "raises "
        "an error naming the controller before anything is computed.")
    rep.paragraph(
        "<b>Basin of attraction.</b> For each initial tilt rate, the largest initial tilt from which a controller "
        "recovers (not fallen, within "
        f"{st['basin']['recovered_within_deg']:g} deg of upright after {st['basin']['duration_s']:g} s), by "
        "bisection to "
        f"{st['basin']['tol_deg']:g} deg (assumes recovery is monotone in the tilt).")

    # -- results ------------------------------------------------------------------------------
    rep.heading("3. Results")
    rep.heading("3.1 NMPC against the LQR designs (50 Hz, from rest)", level=2)
    rows, hl = [], {}
    for name in ("baseline", "low_friction", "reaction_wheel", "robust", "lqr_nmpc_cost", "nmpc_ipopt", "nmpc_rti"):
        for s in SURFACES:
            r = b.get("main", name, s)
            if r is None:
                continue
            over, ts = r.outcome()
            rows.append([label(name), surface_label(s), r.rec.get("model_surface") or "-", over, ts,
                         "-" if r.fell else _cost(r.rec["closed_loop_cost"]),
                         _f(r.rec.get("peak_rw_current_A"), 2), _f(r.rec.get("solver_failures")) if r.rec.get("steps")
                         else "-"])
            if r.fell:
                hl[(len(rows) - 1, 3)] = "#f4cccc"
    rep.table(["controller", "surface", "model", "overshoot (deg)", "t_s 2 % (s)", "closed-loop cost",
               "peak RW current (A)", "failed solves"], rows, highlight=hl,
              col_widths=[2.6, 1.7, 1.3, 1.4, 1.1, 1.3, 1.3, 1.0],
              caption=f"Controller x surface, {st['duration_s']:g} s at 50 Hz from rest at "
                      f"{st['initial_tilt_deg']:g} deg. "
                      "Settling time at the 50 Hz resolution (0.02 s). Closed-loop cost: the NMPC's stage cost summed "
                      "over the run (same weights for every controller).")
    t_show = min(3.0, st["duration_s"])
    rep.figure(_tilt_figure(main, t_show), "Tilt from 10 deg: the paper's LQRs, the robust design, the clipped LQR "
                                           "of the "
               "NMPC's cost and the two NMPC variants.")
    rep.figure(_zoom_figure(main), "Tilt difference to the converged IPOPT NMPC (the curves of Fig. 1 lie on top of "
               "each other): the RTI, and the clipped LQR of the same cost.")
    rep.figure(_inputs_figure(main, min(1.0, t_show)),
               "Demanded currents (top) and output torques (bottom) of the NMPC (RTI) and the reaction-wheel LQR.")

    # timings
    rep.heading("3.2 Computation time", level=2)
    rows = []
    for r in b.runs:
        t = r.timing
        if t.get("feedback_ms_median") is None or r.rec.get("method") not in ("rti", "ipopt"):
            continue
        if r.part not in ("main", "horizon"):
            continue
        rows.append([r.part, label(r.controller), surface_label(r.surface), _ms(t["feedback_ms_median"]),
                     _ms(t["feedback_ms_max"]), _ms(t["preparation_ms_median"]), _ms(t["solve_ms_median"]),
                     _ms(t["solve_ms_p99"]), _ms(t["solve_ms_max"]), _ms(t["solve_ms_first"])])
    rep.table(["part", "controller", "surface", "feedback median", "feedback max", "prep. median", "step median",
               "step p99", "step max", "first step"], rows,
              col_widths=[1.1, 2.6, 1.5, 1.1, 1.1, 1.0, 1.0, 0.9, 0.9, 0.9],
              caption=f"Wall time per control step (ms) in this run, one run each, in the simulation's process, on "
                      f"{machine['cpu_count']} cores with load average {load_txt}. IPOPT: feedback = the solve, "
                      "preparation = the shift of its warm start. The tails measure the machine's other jobs as much "
                      "as "
                      "the solver; the benchmark repeats the measurement and reports the spread.")
    if rti_ice is not None and rti_ice.timing.get("feedback_ms_median") is not None:
        rows = [[k, "-" if v is None else f"{v:.3g}", f"{lim:g}", verdict]
                for k, v, lim, verdict in _targets(rti_ice.timing, gap.get("ice"))]
        rep.table(["target (RTI, ice, N = 50)", "this run", "limit", "verdict"], rows,
                  caption="Issue 9's targets, computed from this run (one run; see the benchmark for >= 5 runs).")
    series = {}
    for name, r in (("RTI feedback", rti_ice), ("RTI full step", rti_ice), ("IPOPT", ipopt_ice)):
        if r is None or r.rec["run"] not in b.step_times:
            continue
        key = "info_feedback_ms" if name == "RTI feedback" else "info_solve_ms"
        series[name + ", ice, N = 50"] = b.step_times[r.rec["run"]][key]
    if series:
        rep.figure(_cdf_figure(series, "wall time per step (ms)"), "Distribution of the wall time per control step, "
                   "ice, N = 50, this run.")

    # horizon
    hor = b.part("horizon")
    if hor:
        rep.heading("3.3 Horizon", level=2)
        rows = []
        for r in sorted(hor, key=lambda r: (r.rec["method"], r.rec.get("terminal", "lqr"), r.rec["horizon"])):
            over, ts = r.outcome()
            rows.append([r.rec["method"].upper(), r.rec.get("terminal", "lqr"), str(r.rec["horizon"]), over, ts,
                         "-" if r.fell else _cost(r.rec["closed_loop_cost"]), _ms(r.timing.get("feedback_ms_median")),
                         _ms(r.timing.get("solve_ms_median"))])
        rep.table(["method", "terminal cost", "N", "overshoot (deg)", "t_s (s)", "closed-loop cost",
                   "feedback median (ms)", "step median (ms)"], rows,
                  caption="Horizon sweep on ice (times: this run, wall clock).")
        costs = [r.rec["closed_loop_cost"] for r in hor if not r.fell]
        if costs:
            spread = 100.0 * (max(costs) - min(costs)) / min(costs)
            rep.paragraph(f"Across the sweep the closed-loop cost varies by {spread:.3g} % "
                          f"({sum(r.fell for r in hor)} runs fell).")

    # mismatch
    mism = b.part("mismatch")
    if mism:
        rep.heading("3.4 Model error", level=2)
        models = []
        for r in mism:
            if r.rec["model_surface"] not in models:
                models.append(r.rec["model_surface"])
        rows, hl = [], {}
        for m in models:
            for s in SURFACES:
                r = b.get("mismatch", f"nmpc_rti[{m}]", s)
                if r is None:
                    continue
                over, ts = r.outcome()
                sr = r.series
                rows.append([m, surface_label(s), over, ts, "-" if r.fell else _cost(r.rec["closed_loop_cost"]),
                             _f(float(sr.omega[-1]), 1), _f(float(sr["x_dot"][-1]), 2),
                             "yes" if (not r.fell and _rw_growing(r)) else "no"])
                if r.fell:
                    hl[(len(rows) - 1, 2)] = "#f4cccc"
        rep.table(["model in the NMPC", "surface", "overshoot (deg)", "t_s (s)", "closed-loop cost",
                   "final RW speed (rad/s)", "final x_dot (m/s)", "RW still growing"], rows, highlight=hl,
                  caption="NMPC (RTI) designed with one friction model, run on each surface. ice_coulomb: smoothed "
                          "Coulomb friction at the ice curve's sliding level, never more traction than the ice curve "
                          "beyond its peak.")
        rep.figure(_mismatch_figure(mism, models, st["duration_s"]), "Tilt and RW speed under model mismatch.")

    # failures
    if fail:
        rep.heading("3.5 Solver failures and late solutions", level=2)
        rows = []
        for r in fail:
            e = r.rec
            over, ts = r.outcome()
            rows.append([label(r.controller), over, ts, str(e["steps"]), str(e["solver_failures"]),
                         str(e["late_discards"]), str(e["injected_failures"]), str(e["injected_late"]),
                         str(e["fallback_shift_steps"]), str(e["fallback_lqr_steps"])])
        rep.table(["controller", "overshoot (deg)", "t_s (s)", "steps", "failed", "late", "injected failures",
                   "injected late", "shifted-plan steps", "LQR steps"], rows,
                  col_widths=[2.8, 1.3, 1.0, 0.7, 0.8, 0.7, 1.1, 1.0, 1.2, 0.9],
                  caption="Ice. max_iter=0: IPOPT never converges, every step is the terminal LQR. [faults]: 10 % of "
                          "steps fail and 10 % are late (seeded; the solver runs, its result is discarded).")
        genuine = [r for r in b.runs if r.rec.get("steps") and r.part != "failures"]
        rep.paragraph(f"In the other {len(genuine)} NMPC runs {sum(r.rec['solver_failures'] for r in genuine)} solves "
                      f"failed and {sum(r.rec['fallback_steps'] for r in genuine)} steps used a fallback.")

    # constraints
    cons = b.part("constraints")
    if cons:
        rep.heading("3.6 Constraints an LQR cannot respect", level=2)
        rows = []
        for r in [b.get("main", n, "ice") for n in ("reaction_wheel", "lqr_nmpc_cost", "nmpc_rti")] + cons:
            if r is None:
                continue
            sr = r.series
            bounds = r.rec.get("soft_bounds") or {}
            rows.append([label(r.controller), ", ".join(f"{k} <= {v['limit']:g}" for k, v in bounds.items()) or "-",
                         _f(float(np.max(np.abs(sr.omega))), 2), _f(float(np.max(np.abs(sr["v_r"]))), 3),
                         r.outcome()[1], "-" if r.fell else _cost(r.rec["closed_loop_cost"]),
                         _ms(r.timing.get("feedback_ms_median"))])
        rep.table(["controller", "soft bounds", "max |RW speed| (rad/s)", "max |slip| (m/s)", "t_s (s)",
                   "closed-loop cost", "feedback median (ms)"], rows,
                  caption="Ice, 10 deg. Soft bounds on the predicted RW speed (rad/s) and slip velocity (m/s) over the "
                          "horizon, one slack per bound (exact L1 + L2 penalty on the largest violation); maxima over "
                          "the simulated run at the 50 Hz samples.")
        verdicts = []
        for r in cons:
            sr = r.series
            for k, v in (r.rec.get("soft_bounds") or {}).items():
                peak = float(np.max(np.abs(sr.omega if k == "omega" else sr["v_r"])))
                slack = float(np.max(sr["info_slack"])) if "info_slack" in sr.ch else None
                holds = peak <= 1.001 * v["limit"]
                verdicts.append(f"{label(r.controller)}: the {k} bound {v['limit']:g} "
                                + ("holds" if holds else f"is exceeded (peak {peak:.3g})")
                                + ("" if slack is None else f", largest slack {slack:.2g}"))
        rep.paragraph(
            "On the simulated plant, at every sample: " + "; ".join(verdicts) + ". An LQR cannot respect such a bound "
            "except by retuning its weights for one initial condition. Where a slip bound is exceeded, the reason is "
            "structural: the slip of the first interval is set by the first move, and with one slack for the whole "
            "horizon (the largest violation) the QP has no reason to bring the later slip below that first violation; "
            "a slack per stage would, at the price of a QP twice as large. The dense QP with these 2 N per bound "
            "general "
            "constraints is also slower than the box-constrained one (feedback column).")

    # sensor
    sens = b.part("sensor")
    if sens:
        rep.heading("3.7 Section 5's sensor model", level=2)
        rows = []
        for r in sens:
            over, ts = r.outcome()
            rows.append([label(r.controller), surface_label(r.surface), over, ts,
                         "-" if r.fell else _cost(r.rec["closed_loop_cost"]), _f(r.rec["final_tilt_deg"], 2),
                         _f(float(np.max(np.abs(r.series.omega))), 1), f"{100 * _saturated(r, b):.0f}"])
        rep.table(["controller", "surface", "overshoot (deg)", "t_s (s)", "closed-loop cost", "final tilt (deg)",
                   "max |RW speed| (rad/s)", "at a current limit (%)"], rows,
                  caption="50 Hz with Section 5's sensor model (tilt bias, drift, white noise, one-period IMU delay; "
                          f"seed {st.get('sensor_seed')}). The controllers see the measurement, not the state; "
                          "[est]: behind the delay/offset estimator (twr.estimation.delay_offset) on the model of the "
                          "surface the NMPC is designed with. Without it the settling band is not reached with a "
                          "1 deg tilt bias, so the final (true) tilt is shown; the last column is the share of control "
                          "periods with either current at its 5 A limit.")
        _sensor_cause(rep, b)

        for r in sens:
            st_arr = r.series.ch.get("info_status")
            if st_arr is None:
                continue
            bad = [str(x) for x in st_arr if str(x) != "ok"]
            if bad:
                kinds = sorted(set(bad))
                rep.paragraph(
                    f"{label(r.controller)} on {surface_label(r.surface)}: {len(bad)} of {len(st_arr)} steps did not "
                    f"give a usable solution ({', '.join(kinds)}) and used the fallback"
                    + (f"; the robot fell at {r.rec['t_fall_s']:.2f} s" if r.fell else "") + ". Where the status is "
                    "a non-finite solution, the prepared iterate had diverged (inspected by hand for the frictionless "
                    "model with this seed, stages 40-50 reaching 1e3 to 1e204): the full Gauss-Newton step from a "
                    "measurement "
                    "far from the prediction (bias and delay) gives a linearised prediction with saturated inputs that "
                    "grows without bound along the horizon, and the next linearisation along it overflows; the "
                    "controller then restarts from an LQR rollout at the next measurement. These restarts are "
                    "consequences, not the cause: the cause is the delay and the offset (the ablation above).")

    # basin
    if b.basin.get("tilt_deg"):
        rep.heading("3.8 Basin of attraction", level=2)
        rates = b.basin["rates_deg_s"]
        nd = 1 if b.basin["tol_deg"] >= 0.1 else 2
        rows = []
        for name, by_s in b.basin["tilt_deg"].items():
            for s, vals in by_s.items():
                rows.append([label(name), surface_label(s)] + ["-" if v is None else f"{v:.{nd}f}" for v in vals])
        rep.table(["controller", "surface"] + [f"{r:g} deg/s" for r in rates], rows,
                  caption=f"Largest recovered initial tilt (deg) per initial tilt rate; bisection resolution "
                          f"{b.basin['tol_deg']:g} deg; '-': not even 0 deg recovered.")
        rep.figure(_basin_figure(b.basin), "Basin of attraction: largest recovered tilt against the initial tilt rate.")
        bt = b.basin["tilt_deg"]
        if "nmpc_rti" in bt and "lqr_nmpc_cost" in bt:
            d = []
            for s, vals in bt["nmpc_rti"].items():
                for v, u, r in zip(vals, bt["lqr_nmpc_cost"].get(s, []), rates, strict=False):
                    if v is not None and u is not None:
                        d.append((v - u, s, r))
            if d:
                best = max(d)
                rep.paragraph("The largest margin of the RTI over the clipped LQR of the same cost is "
                              f"{best[0]:.{nd}f} deg "
                              f"({surface_label(best[1])}, {best[2]:g} deg/s), at the resolution "
                              f"{b.basin['tol_deg']:g} deg; a difference at or below it is no difference.")

    fast = b.part("lqr_1khz")
    if fast:
        rep.paragraph("<b>Sample rate of the LQRs.</b> " + _rate_comparison(b))

    # -- conclusions --------------------------------------------------------------------------
    rep.heading("4. Conclusions")
    concl = []
    if rti:
        concl.append("At 50 Hz the NMPC " + ("balances on every surface" if not any(r.fell for r in rti)
                     else "does not balance on every surface") + " from 10 deg; its closed loop matches the converged "
                     "IPOPT solution to " + ", ".join(f"{v:.0e} deg" for v in gap.values() if v is not None) + ".")
    if "nmpc_rti" in costs and "lqr_nmpc_cost" in costs:
        rel = 100 * (costs["lqr_nmpc_cost"] - costs["nmpc_rti"]) / costs["lqr_nmpc_cost"]
        concl.append(f"On ice the optimisation lowers the closed-loop cost by {rel:.2g} % against the clipped LQR of "
                     "the same cost; the paper's LQRs, designed for other costs, are further away.")
    sens_runs = b.part("sensor")
    if sens_runs:
        by = {}
        for r in sens_runs:
            by.setdefault(r.controller, []).append(surface_label(r.surface) + (" (fell)" if r.fell else ""))
        concl.append("With Section 5's sensor errors at 50 Hz: " + "; ".join(f"{label(k)}: {', '.join(v)}"
                                                                          for k, v in by.items())
                     + ". The one-period IMU delay makes the 50 Hz loop of both the NMPC and the reaction-wheel LQR "
                       "unstable near upright (a saturated limit cycle where they stay up); the tilt offset adds a "
                       "steady state the NMPC cannot reach. The delay/offset estimator removes both.")
    bt = b.basin.get("tilt_deg", {})
    if "nmpc_rti" in bt and "lqr_nmpc_cost" in bt:
        margins = [v - u for s_, vals in bt["nmpc_rti"].items()
                   for v, u in zip(vals, bt["lqr_nmpc_cost"].get(s_, []), strict=False)
                   if v is not None and u is not None]
        if margins:
            concl.append(f"Basin of attraction: the RTI recovers at most {max(margins):.2f} deg more (and at least "
                         f"{min(margins):.2f} deg) than the clipped LQR of its own cost over the tilt rates and "
                         f"surfaces mapped (bisection resolution {b.basin['tol_deg']:g} deg): the current limits, "
                         "not the "
                         "controller, set the recoverable tilt.")
    for r in b.part("constraints"):
        for k, v in (r.rec.get("soft_bounds") or {}).items():
            peak = float(np.max(np.abs(r.series.omega if k == "omega" else r.series["v_r"])))
            concl.append(f"{label(r.controller)}: peak {k} {peak:.3g} against the soft bound {v['limit']:g} "
                         + ("(held)." if peak <= 1.001 * v["limit"] else "(exceeded)."))
    concl.append("Falls: " + ("; ".join(fl) if fl else "none") + ".")
    concl.append("Timing figures of this report come from one run on a shared machine; the benchmark gives the "
                 "repeated measurement.")
    rep.bullets(concl)

    # -- provenance ---------------------------------------------------------------------------
    rep.heading("5. Provenance")
    rep.bullets([
        f"Commit {prov.get('git_commit', 'unknown')}; " + ", ".join(f"{k} {v}" for k, v in prov.items()
                                                                   if k != "git_commit" and isinstance(v, str))[:400],
        f"Machine: {machine['cpu_count']} cores, load average "
        f"{', '.join(f'{v:.2f}' for v in machine['load_average_before'])} "
        f"(start), {load_txt} (end); study wall time {ses['wall_s']:.0f} s; finished "
        f"{prov.get('created_utc', '?')}.",
        f"Seeds: faults {st['faults']['seed']}, sensor {st.get('sensor_seed')}.",
        "Files: metrics.json (deterministic; its solve-time keys are null, the values are in timings.json), "
        "timings.json, series.npz, timings.npz, basin.json, session.json.",
    ])
    return rep
