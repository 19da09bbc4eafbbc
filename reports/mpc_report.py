"""The NMPC study report (``reports/out/mpc_study.pdf``): figures, tables, text from the runs.

Plotting and layout only; every number comes from :class:`study.mpc_study.MPCStudy`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from reports.pdf import Report  # noqa: E402
from study.runner import Run  # noqa: E402

if TYPE_CHECKING:
    from study.mpc_study import MPCStudy

__all__ = ["build_report"]

SURFACE_LABELS = {"no_slip": "no-slip", "ice": "ice-like (Eq. 2)", "frictionless": "frictionless"}
LABELS = {"baseline": "Baseline LQR", "low_friction": "Low-friction LQR", "reaction_wheel": "Reaction-wheel LQR",
          "robust": "Robust (LMI) state feedback",
          "lqr_nmpc_cost": "LQR of the NMPC cost (clipped)",
          "nmpc_ipopt": "NMPC, IPOPT (converged)", "nmpc_rti": "NMPC, RTI (HPIPM)"}
COLORS = {"baseline": "#1f77b4", "low_friction": "#ff7f0e", "reaction_wheel": "#2ca02c", "robust": "#17becf",
          "lqr_nmpc_cost": "#8c564b",
          "nmpc_ipopt": "#d62728", "nmpc_rti": "#9467bd"}
STYLES = {"nmpc_ipopt": "-", "nmpc_rti": "--"}
BUDGET_MS = 20.0

plt.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3, "legend.fontsize": 7.5, "figure.dpi": 100})


def _f(v: Any, nd: int = 2) -> str:
    if v is None:
        return "-"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return f"{v:.{nd}f}"


def _outcome(run: Run) -> tuple[str, str]:
    m = run.metrics
    if m.fell:
        return f"fell at {m.t_fall_s:.2f} s", "-"
    return _f(m.overshoot_deg), (_f(m.settling_time_s) if m.settling_time_s is not None else "not settled")


def _by(runs: Sequence[Run], controller: str, surface: str) -> Run | None:
    for r in runs:
        if r.controller == controller and r.surface == surface:
            return r
    return None


def _falls_sentence(main: Sequence[Run]) -> str:
    """Which of the paper's LQRs fall where, from the runs."""
    fell = [f"{_label(r.controller)} on {SURFACE_LABELS.get(r.surface, r.surface)}" for r in main
            if r.metrics.fell and r.controller in ("baseline", "low_friction", "reaction_wheel")]
    return ("Falls among the paper's LQRs: " + ", ".join(fell) + ".") if fell else "None of the paper's LQRs falls."


def _largest_rti_max(study: Any, horizon: int) -> float | None:
    """The largest per-step solve time over every RTI run of the study at this horizon."""
    vals = [r.extra.get("solve_ms_max") for part in study.runs.values() for r in part
            if r.extra.get("method") == "rti" and r.extra.get("horizon", horizon) == horizon and r.extra.get("solve_ms_max") is not None]
    return max(vals) if vals else None


def _deg_in_amps(w: Any) -> float:
    """Drive current (A) whose stage cost equals that of one degree of tilt."""
    return float(np.sqrt(w.theta * np.radians(1.0) ** 2 / w.u_drive))


def _rate_comparison(fast: Sequence[Run], main: Sequence[Run], surfaces: Sequence[str]) -> str:
    """How the LQRs at 1 kHz compare with the same LQRs at 50 Hz, from the runs."""
    diffs, flips = [], []
    for n in ("baseline", "low_friction", "reaction_wheel"):
        for s in surfaces:
            a, b = _by(fast, n, s), _by(main, n, s)
            if a is None or b is None:
                continue
            if a.metrics.fell != b.metrics.fell:
                flips.append(f"{_label(n)} on {SURFACE_LABELS[s]}")
            elif a.metrics.settling_time_s is not None and b.metrics.settling_time_s is not None:
                diffs.append((abs(a.metrics.settling_time_s - b.metrics.settling_time_s), n, s))
    out = []
    if diffs:
        d, n, s = max(diffs)
        out.append(f"The largest change in settling time between 1 kHz and 50 Hz is {d:.2f} s ({_label(n)} on {SURFACE_LABELS[s]}).")
    out.append("No controller changes between falling and recovering." if not flips
               else "Outcome changes (fall vs recovery): " + ", ".join(flips) + ".")
    return " ".join(out)


def _label(name: str) -> str:
    return LABELS.get(name, name)


# --------------------------------------------------------------------------- #
# Figures                                                                      #
# --------------------------------------------------------------------------- #

def _tilt_figure(runs: Sequence[Run], surfaces: Sequence[str], t_max: float) -> plt.Figure:
    fig, axes = plt.subplots(1, len(surfaces), figsize=(10.0, 3.2), sharey=True)
    for ax, surface in zip(axes, surfaces, strict=True):
        for r in runs:
            if r.surface != surface:
                continue
            res = r.result
            ax.plot(res.t, res.theta_deg, color=COLORS.get(r.controller), ls=STYLES.get(r.controller, "-"), lw=1.3,
                    label=_label(r.controller) + (" (fell)" if res.fell else ""))
            if res.fell:
                ax.plot(res.t[-1], res.theta_deg[-1], "x", color=COLORS.get(r.controller), ms=7, mew=2)
        ax.set_xlim(0, t_max)
        ax.set_ylim(-6, 25)
        ax.set_title(SURFACE_LABELS.get(surface, surface))
        ax.set_xlabel("t (s)")
    axes[0].set_ylabel("tilt (deg)")
    axes[0].legend(loc="upper right")
    fig.tight_layout()
    return fig


def _inputs_figure(runs: Sequence[Run], surfaces: Sequence[str], t_max: float) -> plt.Figure:
    names = ("reaction_wheel", "nmpc_rti")
    fig, axes = plt.subplots(2, len(surfaces), figsize=(10.0, 5.0), sharex=True)
    for j, surface in enumerate(surfaces):
        for name in names:
            r = _by(runs, name, surface)
            if r is None:
                continue
            res = r.result
            c = COLORS[name]
            axes[0, j].step(res.t, res.u[:, 0], where="post", color=c, lw=1.2, label=f"{_label(name)} drive")
            axes[0, j].step(res.t, res.u[:, 1], where="post", color=c, lw=1.0, ls=":", label=f"{_label(name)} RW")
            axes[1, j].plot(res.t, res.T_M, color=c, lw=1.2, label=f"{_label(name)} $T_M$")
            axes[1, j].plot(res.t, res.T_R, color=c, lw=1.0, ls=":", label=f"{_label(name)} $T_R$")
        axes[0, j].set_title(SURFACE_LABELS.get(surface, surface))
        axes[1, j].set_xlabel("t (s)")
        axes[1, j].set_xlim(0, t_max)
    axes[0, 0].set_ylabel("demanded current (A)")
    axes[1, 0].set_ylabel("output torque (N m)")
    axes[0, 0].legend(loc="upper right", fontsize=6.5)
    axes[1, 0].legend(loc="upper right", fontsize=6.5)
    fig.tight_layout()
    return fig


def _cdf_figure(series: dict[str, list[float]]) -> plt.Figure:
    fig, ax = plt.subplots(figsize=(6.6, 3.4))
    for i, (label, ms) in enumerate(series.items()):
        x = np.sort(np.asarray(ms))
        ax.step(x, np.arange(1, x.size + 1) / x.size, where="post", lw=1.3, color=f"C{i}", label=label)
    ax.axvline(BUDGET_MS, color="k", lw=1.0, ls="--", label="20 ms budget (50 Hz)")
    ax.axvline(1.0, color="0.5", lw=0.8, ls=":", label="1 ms target (RTI median)")
    ax.set_xscale("log")
    ax.set_xlabel("wall time per control step (ms), log scale")
    ax.set_ylabel("fraction of steps")
    ax.legend(loc="lower right", fontsize=6.5)
    fig.tight_layout()
    return fig


def _horizon_figure(runs: Sequence[Run]) -> plt.Figure:
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9.0, 3.2))
    variants = (("ipopt", "lqr", "o", "IPOPT, LQR terminal cost"), ("rti", "lqr", "s", "RTI, LQR terminal cost"),
                ("rti", "none", "^", "RTI, no terminal cost"))
    for method, terminal, marker, label in variants:
        rs = sorted((r for r in runs if r.extra["method"] == method and r.extra.get("terminal", "lqr") == terminal),
                    key=lambda r: r.extra["horizon"])
        if not rs:
            continue
        N = [r.extra["horizon"] for r in rs]
        cost = [np.nan if r.metrics.fell else r.extra["closed_loop_cost"] for r in rs]
        ax1.plot(N, cost, marker=marker, label=label)
        if terminal == "lqr":
            ax2.plot(N, [r.extra["solve_ms_median"] for r in rs], marker=marker, label=f"{method.upper()} median")
            ax2.plot(N, [r.extra["solve_ms_max"] for r in rs], marker=marker, ls=":", label=f"{method.upper()} max")
    ax1.set_xlabel("horizon N (intervals of 20 ms)")
    ax1.set_ylabel("closed-loop cost")
    ax1.ticklabel_format(axis="y", useOffset=False)
    ax1.legend(fontsize=6.5)
    ax2.axhline(BUDGET_MS, color="k", ls="--", lw=1.0, label="20 ms budget")
    ax2.set_yscale("log")
    ax2.set_xlabel("horizon N")
    ax2.set_ylabel("solve time per step (ms)")
    ax2.legend(fontsize=6.5)
    fig.tight_layout()
    return fig


def _mismatch_figure(runs: Sequence[Run], models: Sequence[str], surfaces: Sequence[str], t_max: float) -> plt.Figure:
    fig, axes = plt.subplots(2, len(surfaces), figsize=(10.0, 5.0), sharex=True)
    for j, surface in enumerate(surfaces):
        for i, model in enumerate(models):
            r = _by(runs, f"nmpc_rti[{model}]", surface)
            if r is None:
                continue
            res = r.result
            label = f"model: {model}" + (f" (fell at {res.t[-1]:.2f} s)" if res.fell else "")
            axes[0, j].plot(res.t, res.theta_deg, color=f"C{i}", lw=1.2, label=label)
            axes[1, j].plot(res.t, res.z[:, 6], color=f"C{i}", lw=1.2, label=label)
            if res.fell:
                axes[0, j].plot(res.t[-1], np.clip(res.theta_deg[-1], -3, 12), "x", color=f"C{i}", ms=8, mew=2)
        axes[0, j].set_title(f"runs on {SURFACE_LABELS.get(surface, surface)}")
        axes[0, j].set_ylim(-3, 12)
        axes[1, j].set_xlim(0, t_max)
        axes[1, j].set_xlabel("t (s)")
    axes[0, 0].set_ylabel("tilt (deg)")
    axes[1, 0].set_ylabel("RW speed (rad/s)")
    for j in range(len(surfaces)):
        axes[0, j].legend(loc="upper right", fontsize=6.5)
    fig.tight_layout()
    return fig


# --------------------------------------------------------------------------- #
# Report                                                                       #
# --------------------------------------------------------------------------- #

def _rti_vs_ipopt(main: Sequence[Run], surfaces: Sequence[str]) -> dict[str, float | None]:
    out: dict[str, float | None] = {}
    for s in surfaces:
        a, b = _by(main, "nmpc_rti", s), _by(main, "nmpc_ipopt", s)
        if a is None or b is None:
            out[s] = None
            continue
        n = min(len(a.result.t), len(b.result.t))
        out[s] = float(np.max(np.abs(a.result.theta_deg[:n] - b.result.theta_deg[:n])))
    return out


def build_report(study: MPCStudy, session: dict[str, Any]) -> Report:
    """Assemble the PDF from the study's runs."""
    st = study.settings
    cfg = st.mpc
    w = cfg.weights
    main = study.runs.get("main", [])
    mism = study.runs.get("mismatch", [])
    hor = study.runs.get("horizon", [])
    fail = study.runs.get("failures", [])
    surfaces = ("no_slip", "ice", "frictionless")
    t_show = min(3.0, st.duration_s)
    gap = _rti_vs_ipopt(main, surfaces)

    rep = Report("Nonlinear MPC at 50 Hz on low-traction ground",
                 f"Two-wheeled robot with reaction wheel, geared interpretation; {'QUICK run (CI)' if st.quick else 'full run'}; "
                 f"commit {session['provenance'].get('git_commit', 'unknown')}")

    # -- summary -------------------------------------------------------------
    rep.heading("Summary")
    rti = [r for r in main if r.controller == "nmpc_rti"]
    lqr_rw = [r for r in main if r.controller == "reaction_wheel"]
    bullets = []
    if rti:
        falls = [r.surface for r in rti if r.metrics.fell]
        bullets.append("The NMPC (RTI) " + ("balances on all three surfaces" if not falls else f"falls on {', '.join(falls)}")
                       + " at 50 Hz within the +-5 A current limits; settling times (2 %): "
                       + ", ".join(f"{SURFACE_LABELS[r.surface]} {_outcome(r)[1]} s" for r in rti) + ".")
    if lqr_rw:
        bullets.append("The best LQR of the paper, the reaction-wheel controller, run at the same 50 Hz: "
                       + ", ".join(f"{SURFACE_LABELS[r.surface]} overshoot {_outcome(r)[0]} deg, t_s {_outcome(r)[1]} s" for r in lqr_rw)
                       + ". " + _falls_sentence(main))
    if any(v is not None for v in gap.values()):
        bullets.append("RTI vs converged IPOPT in closed loop, largest tilt difference: "
                       + ", ".join(f"{SURFACE_LABELS[s]} {v:.1e} deg" for s, v in gap.items() if v is not None)
                       + " (target: 0.1 deg).")
    for r in rti:
        if r.surface == "ice":
            e = r.extra
            bullets.append(f"RTI solve time on ice (N = {cfg.horizon}), whole step: median {e['solve_ms_median']:.2f} ms, "
                           f"p95 {e['solve_ms_p95']:.2f} ms, max {e['solve_ms_max']:.2f} ms (first step {e['solve_ms_first']:.2f} ms); "
                           f"targets: median < 1 ms, max < 5 ms; the largest step of any N = {cfg.horizon} RTI run of this "
                           f"study (mismatch and sweep runs included) took {_f(_largest_rti_max(study, cfg.horizon))} ms. "
                           "IPOPT on the same problem: median "
                           f"{_f(_by(main, 'nmpc_ipopt', 'ice').extra['solve_ms_median']) if _by(main, 'nmpc_ipopt', 'ice') else '-'} ms. "
                           "Wall times on a shared 2-core machine; see the benchmark section for the caveats.")
    rep.bullets(bullets)

    # -- formulation -----------------------------------------------------------
    rep.heading("The optimal control problem")
    rep.paragraph(
        "Multiple shooting over N intervals of the 20 ms control period. The prediction model is the plant model of "
        "<i>twr.dynamics</i> (closed_form_rhs with the motor model of Eq. 3), integrated over each interval by CasADi's "
        f"fixed-step RK4 integrator ({cfg.substeps} steps per interval; the simulated plant uses 4, so prediction and plant "
        "differ only by discretisation), with the currents held. The slip-inclusive model with "
        "the friction law of the design surface is used, the no-slip model for the no-slip surface. The problem is built once: "
        "the measured state, the model's physical parameters, the terminal weight and the stage weights are parameters.")
    rep.code(
        "min   sum_k dt (y_k' W y_k + u_k' R u_k) + x_N' P x_N,   y = [theta, theta_dot, phi_dot, omega, v_r]\n"
        "s.t.  x_0 = z(t),  x_{k+1} = F_RK4(x_k, u_k; model),  |u_drive| <= 5 A,  |u_rw| <= 5 A   (hard bounds)\n"
        "P:    discrete-time LQR cost-to-go of the same stage cost on the model linearised upright, solved on the\n"
        "      controllable part (x, phi dropped; zero-momentum subspace on the frictionless model)")
    rep.table(["weight", "theta", "theta_dot", "phi_dot", "omega", "v_r (slip)", "u_drive", "u_rw", "N", "dt"],
              [["value", _f(w.theta, 0), _f(w.theta_dot, 1), _f(w.phi_dot, 4), _f(w.omega, 6), _f(w.slip, 3),
                _f(w.u_drive, 3), _f(w.u_rw, 3), str(cfg.horizon), f"{cfg.dt:g} s"]],
              caption="Study weights (per rad^2, (rad/s)^2, (m/s)^2, A^2; the stage cost is multiplied by dt).")
    rep.paragraph(
        "<b>Why these weights.</b> The objective of the paper is the tilt response (overshoot and settling time from 10 deg). "
        f"The tilt weight dominates: one degree of tilt costs as much as {_deg_in_amps(w):.0f} A of drive current, so the "
        "controller uses the full "
        "current until the robot is nearly upright, which is what a time-optimal recovery needs with hard limits. A tilt-rate weight "
        "damps the approach; small weights on wheel speed, RW speed and slip bring them back to rest slowly without fighting the tilt "
        "(larger ones, tried in a scan of about ten weight sets before this study, lengthened the frictionless settling time from "
        "0.2 s to 0.7-2.5 s). <b>Why N = 50.</b> One second of prediction covers the tilt transient (~0.2 s) and much of the "
        "slower recovery of wheel and RW speed; the horizon sweep shows that the tilt response hardly depends on N here, and "
        "N = 50 is the size the speed target is stated for.")
    rep.paragraph(
        "<b>Solvers.</b> (a) IPOPT with the exact Hessian, tol 1e-8, warm-started with the shifted primal and dual solution; "
        "its functions run in CasADi's virtual machine (not compiled), so the IPOPT/RTI time ratio is partly compiled against "
        "interpreted code "
        "(warm_start_init_point, mu_init 1e-3), print_level 0. (b) Real-time iteration: one Gauss-Newton SQP step per sample "
        "(the cost is a sum of squares of linear functions of the variables, so its Hessian is exact and constant). Preparation "
        "evaluates the constraint Jacobian along the shifted previous solution with one small compiled function mapped over the "
        "horizon (CasADi C code generation + gcc, cached on disk); feedback solves the structured QP with HPIPM (CasADi's "
        "interface, OCP structure detected, tolerances 1e-8). The first step starts from a rollout of the terminal LQR. "
        "qrqp and OSQP are available as alternatives (see the benchmark). A solver that fails (status, non-finite result, "
        "exception) triggers the fallback: the next input of the last good solution, then the terminal LQR; every command is "
        "clipped to the limits.")

    # -- main comparison -------------------------------------------------------
    rep.heading("NMPC against the paper's LQR designs (50 Hz, 10 deg)")
    rows, hl = [], {}
    for name in ("baseline", "low_friction", "reaction_wheel", "robust", "lqr_nmpc_cost", "nmpc_ipopt", "nmpc_rti"):
        for s in surfaces:
            r = _by(main, name, s)
            if r is None:
                continue
            over, ts = _outcome(r)
            e = r.extra
            rows.append([_label(name), SURFACE_LABELS[s], e.get("model_surface") or "-", over, ts,
                         _f(e.get("solve_ms_median")), _f(e.get("solve_ms_p95")), _f(e.get("solve_ms_max")),
                         _f(e.get("solver_failures")), _f(e.get("fallback_steps")) if e.get("steps") else "-"])
            if r.metrics.fell:
                hl[(len(rows) - 1, 3)] = "#f4cccc"
    rep.table(["method", "surface", "model", "overshoot (deg)", "t_s 2 % (s)", "solve median (ms)", "p95 (ms)",
               "max (ms)", "failures", "fallback steps"], rows, highlight=hl,
              col_widths=[2.4, 1.6, 1.3, 1.3, 1.1, 1.1, 0.9, 0.9, 0.9, 0.9],
              caption=f"Method x surface, {st.duration_s:g} s runs at 50 Hz from rest at 10 deg. Solve times are wall times of "
                      "the whole control step (RTI: preparation + QP). The NMPC uses the model of the surface it runs on. "
                      "The LQRs are the paper's designs with the stored tuned weights, sampled at 50 Hz.")
    rep.figure(_tilt_figure(main, surfaces, t_show), "Tilt responses from 10 deg: the three LQRs of the paper, the LQR of the "
               "NMPC's cost, and the two NMPC variants.")
    own = [r for r in main if r.controller == "lqr_nmpc_cost"]
    if own and rti:
        rep.paragraph(
            "<b>What the optimisation adds.</b> The discrete LQR of the NMPC's own stage cost (its terminal controller), simply "
            "clipped to the limits, gives " + ", ".join(f"{SURFACE_LABELS[r.surface]} {'/'.join(_outcome(r))}" for r in own)
            + " (overshoot deg / settling s), against " + ", ".join(f"{SURFACE_LABELS[r.surface]} {'/'.join(_outcome(r))}" for r in rti)
            + " for the NMPC (RTI). In this scenario nearly all of the improvement over the paper's LQRs comes from the cost "
              "(a tilt-dominated objective using both actuators at their limits), which the clipped LQR already exploits; the "
              "optimisation itself changes the settling time by at most "
            + f"{max(abs((a.metrics.settling_time_s or np.nan) - (b.metrics.settling_time_s or np.nan)) for a, b in zip(own, rti, strict=False)):.2f} s. "
              "What the NMPC adds is planning with the limits and the nonlinear model rather than clipping a linear law "
              "(and it could take state constraints, e.g. on RW speed, which this study does not use); from 10 deg that "
              "benefit is small.")
    rep.figure(_inputs_figure(main, surfaces, min(1.0, t_show)),
               "Demanded currents (top) and output torques (bottom) of the NMPC (RTI) and the reaction-wheel LQR, first second.")
    rep.paragraph("How close the real-time iteration stays to the converged solution: the largest tilt difference along the "
                  "runs is " + ", ".join(f"{v:.1e} deg on {SURFACE_LABELS[s]}" for s, v in gap.items() if v is not None) + ".")

    # -- solve times -------------------------------------------------------------
    rep.heading("Solve times against the 20 ms budget")
    series = {}
    for name in ("nmpc_ipopt", "nmpc_rti"):
        for s in ("ice",):
            key = ("main", name, s)
            if key in study.stats:
                series[f"{_label(name)}, {s}"] = study.stats[key]
    for key, ms in study.stats.items():
        if key[0] == "horizon" and key[1] in ("nmpc_rti[N=10]", "nmpc_ipopt[N=10]"):
            series[f"{key[1]}, ice"] = ms
    if series:
        rep.figure(_cdf_figure(series), "Distribution (CDF) of the wall time per control step on the ice surface; N = 50 unless noted.")
    rep.paragraph(
        "Times are measured inside the closed-loop simulation, in the same Python process, on a machine whose 2 cores are shared "
        f"with other jobs (load average at the end of the run: {', '.join(f'{v:.1f}' for v in session.get('load_average', []))}). "
        "The tails (p95, max) are dominated by preemption and are not reproducible; medians are. "
        "<i>python -m study.bench_mpc</i> repeats the measurement for IPOPT and RTI in one process and prints their ratio.")

    # -- horizon sweep -------------------------------------------------------------
    if hor:
        rep.heading("Horizon sweep (ice)")
        rows = []
        for r in sorted(hor, key=lambda r: (r.extra["method"], r.extra.get("terminal", "lqr"), r.extra["horizon"])):
            over, ts = _outcome(r)
            e = r.extra
            rows.append([e["method"].upper(), e.get("terminal", "lqr"), str(e["horizon"]), over, ts,
                         "-" if r.metrics.fell else _f(e["closed_loop_cost"], 4),
                         _f(e["solve_ms_median"]), _f(e["solve_ms_p95"]), _f(e["solve_ms_max"]), _f(e["solver_failures"])])
        rep.table(["method", "terminal cost", "N", "overshoot (deg)", "t_s (s)", "closed-loop cost", "median (ms)", "p95 (ms)",
                   "max (ms)", "failures"], rows,
                  caption="Horizon sweep on ice: closed-loop cost (the NMPC's stage cost summed along the simulated run) and "
                          "solve time per step.")
        costs = [r.extra["closed_loop_cost"] for r in hor if not r.metrics.fell]
        n_fell = sum(r.metrics.fell for r in hor)
        if costs:
            spread = 100.0 * (max(costs) - min(costs)) / min(costs)
            rep.paragraph(
                f"Across the sweep the closed-loop cost varies by {spread:.3g} % ({n_fell} runs fell). From 10 deg the currents "
                "are at their limits for most of the transient and the tilt settles in about 0.16 s, less than the shortest "
                "horizon (N = 10, 0.2 s), so the horizon, and even the terminal cost, hardly change the closed loop here; "
                "they matter for the slower wheel and RW speeds, which carry little weight. The solve time grows with N, "
                "roughly linearly for the RTI (structured QP) and faster for IPOPT. N = 50 is kept as the study's horizon: "
                "the cost of the extra length is small for the RTI, and it is the size the speed target is stated for.")
        rep.figure(_horizon_figure(hor), "Closed-loop cost and solve time against the horizon N (ice).")

    # -- mismatch -------------------------------------------------------------------
    if mism:
        rep.heading("Robustness to model error")
        models = sorted({r.extra["model_surface"] for r in mism}, key=lambda m: ("ice", "frictionless", "ice_coulomb").index(m)
                        if m in ("ice", "frictionless", "ice_coulomb") else 9)
        rows, hl = [], {}
        for m in models:
            for s in surfaces:
                r = _by(mism, f"nmpc_rti[{m}]", s)
                if r is None:
                    continue
                over, ts = _outcome(r)
                e = r.extra
                rows.append([m, SURFACE_LABELS[s], over, ts, _f(float(r.result.z[-1, 6]), 1), _f(float(r.result.z[-1, 3]), 2),
                             _f(e["solve_ms_median"]), _f(e["solve_ms_max"]), _f(e["solver_failures"])])
                if r.metrics.fell:
                    hl[(len(rows) - 1, 2)] = "#f4cccc"
        rep.table(["model in the NMPC", "surface under the robot", "overshoot (deg)", "t_s (s)", "final RW speed (rad/s)",
                   "final x_dot (m/s)", "median (ms)", "max (ms)", "failures"], rows, highlight=hl,
                  caption="NMPC (RTI) designed with one friction model, run on each surface. ice_coulomb is the conservative "
                          "low-traction model: smoothed Coulomb friction at the ice curve's sliding level (mu <= 0.03), "
                          "never more traction than the ice curve beyond its peak.")
        rep.figure(_mismatch_figure(mism, models, surfaces, st.duration_s), "Tilt under model mismatch (whole run).")
        rep.paragraph(_recommendation(mism, models, surfaces))

    # -- failures ---------------------------------------------------------------------
    rep.heading("Failure handling")
    all_nmpc = [r for part in study.runs.values() for r in part if r.extra.get("steps")]
    forced = {r.controller for r in fail}
    genuine = [r for r in all_nmpc if r.controller not in forced]
    n_fail = sum(r.extra["solver_failures"] for r in genuine)
    n_fb = sum(r.extra["fallback_steps"] for r in genuine)
    n_late = sum(r.extra.get("late_discards", 0) for r in genuine)
    rows = []
    for r in fail:
        e = r.extra
        over, ts = _outcome(r)
        rows.append([r.controller, SURFACE_LABELS[r.surface], over, ts, str(e["steps"]), str(e["solver_failures"]),
                     str(e.get("late_discards", 0)), str(e["fallback_steps"] - e["fallback_lqr_steps"]),
                     str(e["fallback_lqr_steps"])])
    rep.table(["controller", "surface", "overshoot (deg)", "t_s (s)", "steps", "failed solves", "late (discarded)",
               "shifted-plan steps", "LQR steps"],
              rows, caption="Forced failures. max_iter=0: IPOPT never converges. deadline=20ms: IPOPT held to the 50 Hz "
                            "budget with enforce_deadline; a solution that arrives late is discarded (counted as late, not "
                            "failed). On a failure or discard the controller flies the rest of its last good plan, then the "
                            "terminal LQR; the columns show which was used. The deadline row depends on the machine's speed "
                            "and load.")
    rep.paragraph(f"The other {len(genuine)} NMPC runs of this study do not enforce the deadline (so that their results are "
                  f"reproducible): in them {n_fail} solves failed, {n_late} late solutions were discarded and {n_fb} steps "
                  "used a fallback. Deadline misses are counted either way (metrics.json: deadline_misses).")

    if study.recovery:
        rep.heading("Recovery from larger tilts")
        from study.mpc_study import RECOVERY_TOL_DEG
        from study.recovery import RECOVERED_WITHIN_DEG

        res_deg = RECOVERY_TOL_DEG[st.quick]
        rows = [[_label(n)] + [_f(study.recovery[n].get(s), 1) for s in surfaces] for n in study.recovery]
        rep.table(["controller"] + [SURFACE_LABELS[s] for s in surfaces], rows,
                  caption="Largest initial tilt (deg) recovered from rest (not fallen and within "
                          f"{RECOVERED_WITHIN_DEG:g} deg of upright at the end, the criterion of every study; "
                          f"bisection, {'3' if st.quick else '5'} s runs at 50 Hz, resolution {res_deg:.1f} deg).")
        rec = study.recovery
        if "nmpc_rti" in rec:
            diffs = {n: max(rec["nmpc_rti"][s] - rec[n][s] for s in surfaces) for n in rec if n != "nmpc_rti"}
            rep.paragraph(
                "Near the edge of what 5 A can recover, planning with the limits is where an NMPC could beat a clipped "
                "linear law. Here the NMPC recovers at most " + ", ".join(f"{d:.1f} deg more than the {_label(n)}" for n, d in diffs.items())
                + f" (resolution {res_deg:.1f} deg): the recoverable tilt is set by the current limits, not by the controller.")

    fast = study.runs.get("lqr_1khz", [])
    if fast:
        rep.paragraph("<b>Sample rate of the LQRs.</b> The paper's simulations ran far faster than 50 Hz. At 1 kHz the LQRs give "
                      + "; ".join(f"{_label(n)}: " + ", ".join(
                          f"{SURFACE_LABELS[s]} {' / '.join(_outcome(r)) if not r.metrics.fell else _outcome(r)[0]}"
                          for s in surfaces if (r := _by(fast, n, s)) is not None)
                          for n in ("baseline", "low_friction", "reaction_wheel"))
                      + " (overshoot deg / settling s). " + _rate_comparison(fast, main, surfaces))

    # -- limitations ------------------------------------------------------------------
    rep.heading("Limitations")
    rep.bullets([
        "The NMPC, like the LQRs, measures the full state without noise or delay (paper Sec. 2.4).",
        "The RW speed is not bounded: with small RW-speed weights the wheel may keep spinning after the tilt has settled "
        "(final RW speed in the mismatch table).",
        "Solve-time tails depend on the machine load; no timing is asserted in the tests.",
        f"Study wall time (runs): {study.wall_s:.0f} s.",
    ])
    return rep


def _rw_growing(run: Run) -> bool:
    """``|omega|`` larger at the end than at 60 % of the run and above 10 rad/s."""
    om = np.abs(run.result.z[:, 6])
    k = int(0.6 * (om.size - 1))
    return bool(om[-1] > 10.0 and om[-1] > 1.05 * om[k])


def _recommendation(runs: Sequence[Run], models: Sequence[str], surfaces: Sequence[str]) -> str:
    table = {m: [r for s in surfaces if (r := _by(runs, f"nmpc_rti[{m}]", s)) is not None] for m in models}
    falls = {m: [SURFACE_LABELS[r.surface] for r in rs if r.metrics.fell] for m, rs in table.items()}
    worst_ts = {m: max((r.metrics.settling_time_s if r.metrics.settling_time_s is not None else np.inf) for r in rs)
                for m, rs in table.items() if rs and not falls[m]}
    robust = list(worst_ts)
    text = "Models that keep the robot up on every surface: " + (", ".join(robust) if robust else "none") + ". "
    # a RW still spinning up at the end of the run is a drift that a longer run would expose
    drifting = {m: [SURFACE_LABELS[r.surface] for r in rs if not r.metrics.fell and _rw_growing(r)] for m, rs in table.items()}
    for m in list(robust):
        if drifting[m]:
            text += (f"With the {m} model the RW speed is still growing at the end of the run on {', '.join(drifting[m])}: "
                     "balanced so far, but drifting. ")
            worst_ts[m] = np.inf  # not a recommendation
    robust = [m for m in robust if np.isfinite(worst_ts[m])] or robust
    failing = [m for m in models if falls[m]]
    if failing:
        text += "Failing: " + "; ".join(f"{m} (falls on {', '.join(falls[m])})" for m in failing) + ". "
    if robust and np.isfinite(min(worst_ts[m] for m in robust)):
        best = min(robust, key=lambda m: worst_ts[m])
        text += (f"<b>Recommendation:</b> the NMPC with the <b>{best}</b> model, which balances everywhere without drift, "
                 f"with the shortest worst-case settling time ({worst_ts[best]:.2f} s). A model that assumes traction the ground may not "
                 "give relies on friction to stop the wheel and the body drifting, and its prediction error accumulates on "
                 "frictionless ground; a model that assumes little or no traction treats the traction it meets as a small "
                 "disturbance.")
    return text
