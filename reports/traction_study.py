"""Traction study report (issues 11 and 17), rendered from the ``traction_study`` bundle alone.

Reads ``metrics.json``, ``checks.json`` and ``series.npz`` (written by
``python -m study.traction_study.session``), and where present ``ideal_feedback.json``,
``campaign.json`` and ``campaign_summary.json`` (the traction campaign); computes nothing
but what it plots and the differences it prints.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from reports.common import style  # noqa: E402
from reports.common.bundle import read_json, read_series  # noqa: E402
from reports.common.pdf import Report  # noqa: E402
from reports.common.text import and_list, num  # noqa: E402

__all__ = ["render"]


OFFSET = "[offset]"  # suffix of the variants that feed back the estimator's offset-free state (the study's)


def _ls(name: str) -> str:
    """Variants share their base name's colour (reports.common.style); the line style tells them apart."""
    name = name.removesuffix(OFFSET)
    if name.endswith("[passive]") or name.endswith("[ice model]"):
        return "--"
    if name.endswith("[estimated model]"):
        return ":"
    if name.endswith("[switched model]"):
        return "-."
    return style.linestyle(name)


def _lw(name: str) -> float:
    """The ``[offset]`` variants are drawn thicker than their base controller."""
    return 2.0 if name.endswith(OFFSET) else 1.0


_fmt = partial(num, missing="-")
"""A value in a table cell: ``num`` with the dash these tables use for a missing value."""


def _outcome(r: dict[str, Any]) -> str:
    if r["fell"]:
        return f"fell at {r['t_fall_s']:.1f} s"
    return "completed" if r["completed"] else f"short ({r['distance_m']:.1f} of {r['commanded_distance_m']:.1f} m)"


def _short(r: dict[str, Any]) -> str:
    if r["fell"]:
        return f"fell {r['t_fall_s']:.1f} s"
    return "ok" if r["completed"] else f"{r['distance_m']:.1f}/{r['commanded_distance_m']:.1f} m"


def why_incomplete(r: dict[str, Any], sc: dict[str, Any], by: dict,
                   ablation: list[dict[str, Any]] | None = None) -> str:
    """The evidence in the records for a run that did not complete (rules on saved numbers only)."""
    lim = 5.0
    base = (f"{r['distance_m']:.2f} of {r['commanded_distance_m']:.2f} m, velocity RMS error "
            f"{r['velocity_rms_error_mps']:.3f} m/s, peak drive current {r['peak_drive_current_A']:.1f} A, "
            f"peak RW current {r['peak_rw_current_A']:.1f} A, RW speed up to {r['rw_speed_max_rad_s']:.1f} rad/s")
    if r["fell"]:
        return f"fell at {r['t_fall_s']:.1f} s ({base})."
    others = [c for (c, s), o in by.items() if s == r["scenario"] and o["completed"]]
    reason = r.get("not_completed_because")
    if reason == "invalid":
        return (f"{base}. The run leaves the model's validity ({', '.join(r.get('validity_violations', []))}), "
                f"so it is not counted (controllers that completed: {', '.join(others) or 'none'}).")
    if reason in ("position", "speed") and r["commanded_distance_m"] == 0:
        return (f"{base}. It stays up but does not hold its place: it ends {r['drift_m']:.2f} m from the commanded "
                f"position with an RMS speed error of {r['final_speed_error_mps']:.3f} m/s over the last second "
                f"(controllers that completed: {', '.join(others) or 'none'}).")
    if sc.get("sensor_in_loop"):
        return _why_sensor(r, base, by, others, ablation or [])
    if sc.get("pushes") and sc["surface"].startswith("course"):
        return (f"{base}. The push {sc['pushes']} lands on the frictionless strip, where the forward speed is "
                "uncontrollable (mu = 0): the momentum it takes away is only restored on the dry ground beyond, and "
                "the position lag it leaves is not made up by the end of the run (the designs weight position "
                f"lightly) (controllers that completed: {', '.join(others) or 'none'}).")
    if sc["surface"].startswith("course") and abs(r["distance_m"]) < 0.1 and sc.get("x0_m", 0.0):
        return (f"{base}. It starts on the frictionless strip, where no controller can move the robot: with mu = 0 the "
                "horizontal momentum is conserved (Sec. 3.2: the forward velocity is uncontrollable), so it stays "
                "where it is; the command is unreachable, and the run shows that it balances there on the RW "
                f"(controllers that completed: {', '.join(others) or 'none'}).")
    if r["peak_drive_current_A"] < 0.95 * lim:
        return (f"{base}. The drive current stays below its 5 A limit and the wheel "
                f"{'reaches' if r['peak_reached'] else 'never reaches'} the peak of the friction curve, so neither "
                "traction nor the motor limits it: the velocity loops of the paper's slip designs (tuned weights, "
                "which weight the wheel speed lightly) follow a step slowly "
                f"(controllers that completed: {', '.join(others) or 'none'}).")
    return (f"{base}. The drive current reaches its limit: the command asks for more than the drive gives "
            f"(controllers that completed: {', '.join(others) or 'none'}).")


_CASE_TEXT = {"bias": "the 1 deg tilt bias alone", "delay": "the one-period IMU delay alone",
              "no_bias": "the full sensor less its bias and drift"}


def _why_sensor(r: dict[str, Any], base: str, by: dict, others: list[str], ablation: list[dict[str, Any]]) -> str:
    """Why a run with the Section 5 errors on the feedback does not complete, from the records.

    The evidence: the same command with exact feedback (the scenario it extends), the fraction of periods at a
    current limit, the sensor ablation (``checks.json``: one part of the sensor at a time), and the
    controller's ``[offset]`` variant (the EKF's current-time, offset-free tilt and rate fed back).
    """
    scenario, name = r["scenario"], r["controller"]
    twin = next((o for (c, s), o in by.items() if c == name and s != scenario and scenario.startswith(s)), None)
    twin_txt = "" if twin is None else (f"; the same command with exact feedback: {_outcome(twin)}, "
                                        f"{twin['distance_m']:.2f} m")
    sat = r.get("saturated_fraction")
    sat_txt = "" if sat is None else f"; a current is at its limit in {100 * sat:.0f} % of the periods"
    parts = [f"{_CASE_TEXT.get(a['case'], a['case'])}: {_outcome(a)}, {a['distance_m']:.2f} m, a current at its "
             f"limit in {100 * a['saturated_fraction']:.0f} % of the periods"
             for a in ablation if a["scenario"] == scenario and a["controller"] == name]
    abl_txt = (" One part of the sensor at a time on the feedback: " + "; ".join(parts) + ".") if parts else ""
    fix = by.get((name + OFFSET, scenario))
    fix_txt = ""
    if fix is not None:
        fs = fix.get("saturated_fraction")
        fix_txt = (f" Its '{OFFSET}' variant, which feeds back the EKF's current-time tilt and tilt rate less "
                   f"the estimated tilt offset (the EKF models the IMU's one-period delay and carries the offset "
                   f"as a state), {_outcome(fix)}: {fix['distance_m']:.2f} m, velocity RMS error "
                   f"{fix['velocity_rms_error_mps']:.3f} m/s"
                   + ("" if fs is None else f", a current at its limit in {100 * fs:.1f} % of the periods")
                   + ("" if fix.get("tilt_offset_hat_final_deg") is None else
                      f", offset estimate {fix['tilt_offset_hat_final_deg']:.2f} deg at the end against the "
                      f"sensor's {fix['tilt_error_final_deg']:.2f} deg (bias plus drift)") + ".")
    return (f"{base}{twin_txt}{sat_txt}. The controller feeds back the measurement itself: the tilt and tilt "
            "rate one period late (its traction EKF models that delay, but only to estimate the friction) and "
            "the tilt with its bias. A delay that destabilises the 50 Hz loop upright ends, with the current "
            "limits, in a saturated limit cycle; a constant tilt bias, without saturation, is held as a lean "
            f"the robot must accelerate under, so it drives off its command.{abl_txt}{fix_txt} "
            f"(Controllers that completed: {', '.join(others) or 'none'}.)")


def _offset_table(rep: Report, records: list[dict[str, Any]], by: dict, settings: dict[str, Any]) -> None:
    """Each controller with an ``[offset]`` variant against it, on the scenarios where the variants ran."""
    pairs = [(r, by.get((r["controller"].removesuffix(OFFSET), r["scenario"]))) for r in records
             if r["controller"].endswith(OFFSET)]
    rows = []
    for fix, bare in pairs:
        for tag, x in (("measured", bare), ("estimated", fix)):
            if x is None:
                continue
            rows.append([style.label(x["controller"]), x["scenario"], tag, _outcome(x), _fmt(x["distance_m"]),
                         _fmt(x["velocity_rms_error_mps"], 3), _fmt(x.get("saturated_fraction"), 3),
                         _fmt(x["late_tilt_max_deg"]), _fmt(x.get("tilt_offset_hat_final_deg"), 3),
                         _fmt(x.get("tilt_error_final_deg"), 3)])
    if not rows:
        return
    ov = settings.get("offset_variants", {})
    rep.table(["controller", "scenario", "tilt fed back", "outcome", "distance m", "v RMS err m/s",
               "saturated fraction", "last 1 s max tilt deg", "offset estimate deg", "sensor tilt error deg"],
              rows, col_widths=[1.7, 1.2, 0.7, 1.0, 0.6, 0.6, 0.6, 0.6, 0.6, 0.6],
              caption="With the sensor in the loop: each controller feeding back the measured tilt and rate, and "
                      f"its '{OFFSET}' variant ({ov.get('feedback', 'the estimate')}). Saturated fraction: control "
                      "periods with a current at its limit. Offset estimate: the EKF's at the end; sensor tilt "
                      "error: the sensor's tilt error (bias plus drift) averaged over the last second.")


def _course_figure(series: dict, scenario: str, controllers: list[str]) -> plt.Figure:
    fig, (ax0, ax1) = plt.subplots(2, 1, figsize=(7.5, 5.2), sharex=False)
    ref = series.get(f"traction_aware@{scenario}") or next(iter(series.values()))
    order = np.argsort(ref["x"])
    ax0.plot(ref["x"][order], ref["mu_peak_true"][order], color="k", label="peak mu of the ground")
    ax0.set_ylabel("peak mu")
    ax0b = ax0.twinx()
    ax0b.semilogy(ref["x"][order], np.maximum(ref["k_true"][order], 1e-4), color="0.5", ls=":",
                  label="slope k at zero slip")
    ax0b.set_ylabel("k (s/m)")
    ax0.set_xlabel("x (m)")
    ax0.set_title(f"course of '{scenario}'")
    ax0.legend(loc="upper center", fontsize=7)
    for c in controllers:
        s = series.get(f"{c}@{scenario}")
        if s is None:
            continue
        ax1.plot(s["t"], s["x"], color=style.color(c), ls=_ls(c), lw=_lw(c), label=style.label(c))
    ax1.set_xlabel("t (s)")
    ax1.set_ylabel("x (m)")
    ax1.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def _tilt_velocity_figure(series: dict, scenario: str, controllers: list[str]) -> plt.Figure:
    fig, (a, b) = plt.subplots(2, 1, figsize=(7.5, 5.0), sharex=True)
    v_ref = None
    for c in controllers:
        s = series.get(f"{c}@{scenario}")
        if s is None:
            continue
        a.plot(s["t"], s["theta_deg"], color=style.color(c), ls=_ls(c), lw=_lw(c), label=style.label(c))
        b.plot(s["t"], s["x_dot"], color=style.color(c), ls=_ls(c), lw=_lw(c))
        v_ref = s
    if v_ref is not None:
        b.plot(v_ref["t"], v_ref["v_ref"], color="k", lw=0.8, ls=":", label="command")
        b.legend(fontsize=7)
    a.set_ylabel("tilt (deg)")
    a.set_ylim(-20, 20)
    b.set_ylabel("x_dot (m/s)")
    b.set_xlabel("t (s)")
    a.legend(fontsize=7, ncol=3)
    a.set_title(scenario)
    fig.tight_layout()
    return fig


def _estimate_figure(series: dict, key: str) -> plt.Figure:
    s = series[key]
    fig, axs = plt.subplots(3, 1, figsize=(7.5, 6.5), sharex=True)
    axs[0].plot(s["t"], s["mu"], color="k", lw=1, label="true mu")
    axs[0].plot(s["t"], s["mu_hat"], color="tab:red", lw=0.8, label="EKF mu_hat")
    axs[0].set_ylabel("mu")
    axs[0].legend(fontsize=7)
    axs[1].semilogy(s["t"], np.maximum(s["k_true"], 1e-3), color="k", lw=1, label="true slope at x")
    axs[1].semilogy(s["t"], np.maximum(s["k_hat"], 1e-3), color="tab:red", lw=0.8, label="k_hat (near zero slip)")
    if "k_secant_hat" in s:
        axs[1].semilogy(s["t"], np.maximum(s["k_secant_hat"], 1e-3), color="tab:blue", lw=0.6, ls="--",
                        label="secant fit (all slip)")
    axs[1].set_ylabel("k (s/m)")
    axs[1].legend(fontsize=7)
    axs[2].plot(s["t"], s["mu_peak_true"], color="k", lw=1, label="true peak at x")
    axs[2].plot(s["t"], s["mu_peak_hat"], color="tab:red", lw=0.8, label="predicted peak")
    axs[2].fill_between(s["t"], 0.8 * s["mu_peak_true"], 1.2 * s["mu_peak_true"], color="0.85", label="+-20 %")
    axs[2].set_ylabel("peak mu")
    axs[2].set_xlabel("t (s)")
    axs[2].legend(fontsize=7)
    axs[0].set_title(key)
    fig.tight_layout()
    return fig


def _nmpc_model_figure(series: dict, keys: list[str]) -> plt.Figure:
    """The estimated-model NMPC's prediction law (slope and peak) against the truth under the wheel."""
    fig, axs = plt.subplots(len(keys), 2, figsize=(7.5, 2.2 * len(keys)), squeeze=False)
    for row, key in zip(axs, keys, strict=True):
        s = series[key]
        row[0].semilogy(s["t"], np.maximum(s["k_true"], 1e-3), color="k", lw=1, label="true slope at x")
        row[0].semilogy(s["t"], np.maximum(s["k_hat"], 1e-3), color="tab:red", lw=0.6, label="k_hat")
        row[0].semilogy(s["t"], np.maximum(s["model_slope"], 1e-3), color="tab:blue", lw=1, ls="--",
                        label="model slope")
        row[0].set_ylabel("k (s/m)")
        row[0].set_title(key.split("@")[1], fontsize=8)
        row[1].plot(s["t"], s["mu_peak_true"], color="k", lw=1, label="true peak at x")
        row[1].plot(s["t"], s["model_peak"], color="tab:blue", lw=1, ls="--", label="model peak")
        row[1].set_ylabel("peak mu")
    axs[0, 0].legend(fontsize=6)
    axs[0, 1].legend(fontsize=6)
    axs[-1, 0].set_xlabel("t (s)")
    axs[-1, 1].set_xlabel("t (s)")
    fig.tight_layout()
    return fig


def _nmpc_section(rep: Report, nmpc: list[dict[str, Any]], settings: dict[str, Any], series: dict) -> None:
    """The NMPC variants: what each predicts with, the runs, and the fixed against the estimated model."""
    rep.heading("NMPC with a fixed, an estimated and a switched prediction model")
    nm = settings["nmpc"]
    text = (f"RTI NMPC, horizon {nm['horizon']} at {settings['control_rate_hz']:g} Hz; runs on: {nm['runs_on']}: "
            "the stage cost is on the outputs' and the currents' deviations from the reference, the terminal cost "
            "on the state's. '[ice model]' predicts with the ice law throughout (the fixed model). ")
    em = nm.get("estimated_model")
    if em:
        at, dry = em["slip_mode_at_cap"], em["slip_mode_dry"]
        text += (
            "'[estimated model]' has the friction estimate in its model: one problem on the ice law whose "
            "coefficients C1, C2, A1, A2 are parameters, set every period to the ice law scaled in amplitude s and "
            f"slip speed a, {em['law']}, so that the model's slope at zero slip is the estimated one "
            f"({em['slope']}) and its peak the predicted peak; a zero slope gives mu = 0 at every slip (the "
            f"frictionless model). The warm start is kept and nothing is rebuilt; the terminal LQR is recomputed on "
            f"the model when its slope or peak has moved by more than {100 * em['terminal_update_rel']:.0f} %. "
            f"The model's slope is capped at {em['max_slope']:.2f} s/m: the NMPC integrates with "
            f"{em['rk4_substeps']} RK4 steps per {1e3 / settings['control_rate_hz']:.0f} ms interval, and at the cap "
            f"the slip mode (eigenvalue {at['lambda']:.0f} 1/s) decays by {at['discrete']:.3f} per interval in the "
            f"problem's discrete model against {at['exact']:.3f} exactly ({100 * at['rel_error']:.0f} % error in the "
            f"decay); on the dry law (eigenvalue {dry['lambda']:.0f} 1/s) the discrete mode would grow by a factor "
            f"{dry['discrete']:.1e} per interval. Above the cap the slip decays within one interval in the model "
            "as on the ground, so the capped model is a nearly no-slip model the integrator resolves. ")
    if "nmpc_rti[switched model]" in nm.get("variants", []):
        names = ", ".join(f"{m} below {k:g} s/m" if k is not None else f"{m} above"  # inf is saved as null
                          for m, k in nm["switched_models_by_slope"])
        text += ("'[switched model]' is the earlier version kept for comparison: three separately built problems "
                 f"selected by the estimated slope ({names}), each switch starting the chosen problem cold.")
    rep.paragraph(text)
    rows = []
    for r in nmpc:
        m = r.get("nmpc_model", {})
        model = (f"k {m['slope_median']:.2f} (max {m['slope_max']:.2f}), peak {m['peak_median']:.3f}, "
                 f"{m['terminal_updates']} LQR updates" if "slope_median" in m
                 else f"{m['switches']} switches" if m.get("switches") else "ice law")
        rows.append([style.label(r["controller"]), r["scenario"], _outcome(r), _fmt(r["tilt_rms_deg"], 3),
                     _fmt(r["late_tilt_max_deg"], 3), _fmt(r["distance_m"], 3), _fmt(r["peak_drive_current_A"]),
                     _fmt(r["drive_current_chatter_A"], 3), _fmt(r["rw_speed_max_rad_s"], 1), model])
    rep.table(["controller", "scenario", "outcome", "tilt RMS deg", "last 1 s max tilt deg", "distance m",
               "peak drive A", "drive chatter A", "RW speed rad/s", "prediction model (median)"], rows,
              col_widths=[1.5, 0.9, 0.8, 0.6, 0.7, 0.5, 0.6, 0.6, 0.6, 1.9],
              caption="NMPC runs. Distance: travelled (on a hold, the drift). Model: the estimated "
                      "model's slope (s/m) and peak, or the number of model switches.")
    by = {(r["controller"], r["scenario"]): r for r in nmpc}
    items = []
    for (c, sc), r in by.items():
        f = by.get(("nmpc_rti[ice model]", sc))
        if c != "nmpc_rti[estimated model]" or f is None:
            continue
        items.append(
            f"<b>{sc}</b>: tilt RMS {r['tilt_rms_deg']:.3f} deg with the estimated model against "
            f"{f['tilt_rms_deg']:.3f} with the fixed one, velocity RMS error {r['velocity_rms_error_mps']:.3f} against "
            f"{f['velocity_rms_error_mps']:.3f} m/s, distance {r['distance_m']:.2f} against {f['distance_m']:.2f} m "
            f"({_short(r)} / {_short(f)}), "
            f"peak drive current {r['peak_drive_current_A']:.2f} against {f['peak_drive_current_A']:.2f} A, drive "
            f"chatter {r['drive_current_chatter_A']:.3f} against {f['drive_current_chatter_A']:.3f} A; the model's "
            f"median slope {r['nmpc_model']['slope_median']:.2f} s/m (truth under the wheel: see the figure).")
    if items:
        rep.paragraph("The estimated against the fixed model, scenario by scenario (from the records):")
        rep.bullets(items)
    keys = [k for k in series if k.startswith("nmpc_rti[estimated model]@") and "model_slope" in series[k]]
    for i in range(0, len(keys), 4):  # four scenarios a figure
        rep.figure(_nmpc_model_figure(series, keys[i:i + 4]),
                   "The estimated-model NMPC's prediction law against the truth under the wheel (slope at zero slip, "
                   "peak). Where the estimate is zero the model is frictionless.")


def _schedule_figure(series: dict, keys: list[str]) -> plt.Figure:
    fig, axs = plt.subplots(len(keys), 1, figsize=(7.5, 2.4 * len(keys)), squeeze=False)
    for ax, key in zip(axs[:, 0], keys, strict=True):
        s = series[key]
        ax.plot(s["x"], s["lambda"], color=style.color("traction_aware"), label="lambda (1 = drive design)")
        ax.plot(s["x"], np.clip(s["mu_peak_true"] / 0.85, 0, 1), color="k", lw=0.8, ls=":",
                label="true peak mu / 0.85")
        ax.set_ylim(-0.05, 1.1)
        ax.set_ylabel("lambda")
        ax.set_title(key, fontsize=9)
        ax.legend(fontsize=7, loc="lower left")
    axs[-1, 0].set_xlabel("x (m)")
    fig.tight_layout()
    return fig


def _time_varying_section(rep: Report, sc: dict[str, Any]) -> None:
    """Interval and rate-bounded certificates (twr.scheduled_certificate), the course rates, what is certified."""
    if "intervals" not in sc:
        return
    rate = sc["rate"]
    nu = rate["value"] if rate["verified"] else None
    rows = [[f"[{_fmt(c['k_min'], 3)}, {_fmt(c['k_max'], 3)}]", "any" if c["verified"] else "none (infeasible)",
             _fmt(c["verified"])] for c in sc["intervals"]]
    rows.append([f"[{_fmt(rate['k_min'], 3)}, {_fmt(rate['k_max'], 3)}] ({rate['n_intervals']} log-spaced pieces)",
                 _fmt(nu, 4) if nu is not None else "none", _fmt(rate["verified"])])
    rep.table(["k(t) in (s/m)", "certified |dk/dt| (s/m per s)", "verified"], rows,
              caption="Time-varying slope: one quadratic Lyapunov function per interval (any rate of k and lambda), "
                      "and a continuous piecewise-affine P(k) with a rate bound (largest verified rate found by "
                      "bisection; tried: " + ", ".join(f"{t[0]:.3g}{'' if t[1] else ' (fails)'}" for t in rate["tried"])
                      + ").")
    cr = sc["course_rates"]
    rows = [[r["scenario"], r["course"], _fmt(r["v_max_mps"]), _fmt(r["max_dk_dx_per_m"], 1),
             _fmt(r["max_dk_dt_per_s"], 2)] for r in cr]
    rep.table(["scenario", "course", "v max m/s", "max |dk/dx| (s/m per m)", "max |dk/dt| (s/m per s)"], rows,
              caption="Rate of change of the traction slope on the courses' logistic transitions at the commanded "
                      "top speed (dk/dt = dk/dx x_dot; the steepest transitions are those to or from dry "
                      "ground, a change of about 12 s/m over 0.2 m).")
    worst = max((r["max_dk_dt_per_s"] for r in cr), default=0.0)
    covered = sc["course_covered"]
    rep.paragraph(
        "Coordinates: the quotient by the translation, on the subspace where the frozen loop conserves q = momentum "
        "less friction impulse, in a basis that does not move with k (y = M z with M b = 0); there "
        "dy/dt = F(k, lambda) y + g q exactly, F multi-affine in (k, lambda), and dq/dt = (dk/dt) h^T y. "
        "Intervals: a common quadratic Lyapunov function fails on every interval of the table that is not a point "
        "(Clarabel reports infeasibility; in a probe outside the study, ratios k2/k1 above about 1.09 failed from the "
        "ice slope up and ratios down to 1.011 failed at k1 = 0.001, 0.01, 0.05 s/m), so arbitrarily fast changes "
        "of the slope are not certified on any interval of the partition. "
        f"Rate bound: on k in [{_fmt(rate['k_min'], 3)}, {_fmt(rate['k_max'], 3)}] s/m only, "
        + (f"|dk/dt| <= {nu:.3g} s/m per s is certified (vertex LMIs with a slack for the term quadratic in k, "
           "re-checked in NumPy at the vertices with a relative margin and on a dense (k, lambda) grid). "
           if nu is not None else "no rate is certified. ")
        + f"The courses impose up to {worst:.3g} s/m per s where dry ground begins or ends: the certificate "
        + ("covers" if covered else "does NOT cover") + " the courses (neither the rate nor the range: dry ground is "
        "12 s/m). "
        "What is certified: exponential stability of dy/dt = F(k(t), lambda(t)) y for every lambda(t) in [0, 1] "
        "(any estimator error, any rate of lambda) and every k(t) in the stated range with the stated rate, "
        "with k the true slope of the linearised friction (the sector mu(v_r)/v_r would need the interval "
        "certificate: its rate is set by the slip dynamics, not by the course). What is not: the conserved "
        "quantity q (zero from rest, changed only while k changes with a nonzero slip integral; y is only "
        "input-to-state stable with respect to it, and the full loop has a zero eigenvalue at every frozen point), "
        "slopes outside the range and faster changes, the 50 Hz sampling and the sensor delay (continuous-time "
        "analysis), current saturation, large tilts (linearisation), the velocity reference (a moving equilibrium), "
        "the dither, and the rate limit of lambda (not needed: any lambda(t) is covered).")


def _optional(bundle_dir: Path, name: str) -> Any:
    """A bundle file the older bundles lack (``None`` then)."""
    return read_json(bundle_dir, name) if (bundle_dir / name).is_file() else None


def _rate(done: int, n: int) -> str:
    return f"{done}/{n}" if n else "-"


def _ci(lo: float | None, hi: float | None) -> str:
    if lo is None or hi is None:
        return "-"
    return f"{100 * lo:.0f}-{100 * hi:.0f} %"


def headline(findings: list[dict[str, Any]]) -> str:
    """Whether traction awareness beats the best fixed controller on completion, kind by kind (from the findings)."""
    done = [f for f in findings if f["metric"] == "completed"]
    if not done:
        return "The traction campaign was not run."
    parts = []
    for c in dict.fromkeys(f["controller"] for f in done):
        fs = [f for f in done if f["controller"] == c]
        wins = [f for f in fs if f["verdict"] == "wins"]
        loses = [f for f in fs if f["verdict"] == "loses"]
        same = [f for f in fs if f["verdict"] not in ("wins", "loses")]

        def by(f: dict[str, Any]) -> str:
            return (f"{f['scenario_kind']} ({100 * f['value']:.0f} % against {100 * f['best_fixed_value']:.0f} % "
                    f"for {style.label(f['best_fixed'])}, {100 * (f['value'] - f['best_fixed_value']):+.0f} points)")
        txt = f"{style.label(c)} beats the best fixed controller's completion on " + (
            ", ".join(by(f) for f in wins) if wins else "no kind")
        if loses:
            txt += "; it loses on " + ", ".join(by(f) for f in loses)
        if same:
            txt += "; no difference is shown on " + ", ".join(by(f) for f in same)
        parts.append(txt + ".")
    return " ".join(parts)


def _metric_verdicts(findings: list[dict[str, Any]], controller: str) -> str:
    """On which kinds ``controller`` wins or loses against the best fixed controller on speed error and drift."""
    parts = []
    for metric, what in (("speed_rms_error_mps", "speed error"), ("drift_m", "drift")):
        fs = [f for f in findings if f["controller"] == controller and f["metric"] == metric]
        wins = [f["scenario_kind"] for f in fs if f["verdict"] == "wins"]
        loses = [f["scenario_kind"] for f in fs if f["verdict"] == "loses"]
        if fs:
            parts.append(f"on {what} it wins on {and_list(wins)} and loses on {and_list(loses)}")
    return "; ".join(parts)


def _compact(findings: list[dict[str, Any]]) -> str:
    """Per aware controller: the kinds where it wins, loses, or shows no difference on completion (points)."""
    done = [f for f in findings if f["metric"] == "completed"]
    if not done:
        return "the campaign has no findings."
    parts = []
    for c in dict.fromkeys(f["controller"] for f in done):
        fs = [f for f in done if f["controller"] == c]

        def kinds(verdicts: tuple[str, ...], fs: list[dict[str, Any]] = fs) -> str:
            return and_list([f"{f['scenario_kind']} ({100 * (f['value'] - f['best_fixed_value']):+.0f} points)"
                             for f in fs if f["verdict"] in verdicts])
        parts.append(f"{style.label(c)} wins on {kinds(('wins',))}, loses on {kinds(('loses',))}, "
                     f"no difference shown on {kinds(('no difference shown',))}")
    return "; ".join(parts) + "."


def abstract_text(campaign: dict[str, Any], summary: list[dict[str, Any]]) -> str:
    """The abstract: the campaign, whether traction awareness beats the best fixed controller (on which kinds, by
    how much), and what the robot's sensor set costs (all from the saved findings and feedback records)."""
    st = campaign["settings"]
    findings = campaign.get("findings", [])
    text = (f"Every controller runs on the same {st['n_draws']} randomized low-traction courses "
            f"({st['per_kind']} per kind: {and_list(st['kinds'])}) in the robot's 50 Hz loop, feeding back only what "
            "the robot measures (x and x_dot estimated). A run completes if it stays up and physically valid and ends "
            "near the commanded position at the commanded speed: a hold cannot pass by drifting. Completion against "
            "the best fixed controller per kind (paired sign test, p < 0.05): " + _compact(findings))
    extra = [f"{style.label(c)}: {v}" for c in dict.fromkeys(f["controller"] for f in findings)
             if (v := _metric_verdicts(findings, c))]
    if extra:
        text += " Paired sign tests (p < 0.05) against the best fixed controller per metric: " + "; ".join(extra) + "."
    cost: dict[str, int] = {}
    for r in campaign.get("feedback", []):
        cost[r["controller"]] = cost.get(r["controller"], 0) + r["cost_completed"]
    if cost:
        text += (" The robot's sensor set against the true x and x_dot costs (completed runs lost, all kinds): "
                 + ", ".join(f"{style.label(c)} {n:+d}" for c, n in cost.items()) + ".")
    return text


def _campaign_section(rep: Report, campaign: dict[str, Any], summary: list[dict[str, Any]]) -> None:
    """The traction campaign: its draws, the summary per controller x kind x feedback, the findings."""
    st, rule = campaign["settings"], campaign["rule"]
    rep.heading("The traction campaign: randomized courses")
    kinds = st["kinds"]
    rep.paragraph(
        f"{st['n_draws']} randomized courses ({st['per_kind']} of each kind: {', '.join(kinds)}), drawn from "
        f"SeedSequence({st['entropy']}) ({st['seed_sequence']}); every controller and both feedback sets on the "
        "same courses with the same sensor seeds (paired draws). Each course is dry ground, an ice patch whose "
        "peak and slip speed are scaled at random, on drive and hold courses a frictionless strip after it with "
        "probability 1/2, then dry ground. Completed: " + rule["text"] + ". Medians are over the runs that did not "
        "fall; drift is |x(T) - x_ref(T)|; RW momentum the largest I_R |omega|.")
    ctrls = list(dict.fromkeys(r["controller"] for r in summary))
    for fb in ("robot", "ideal"):
        rows = []
        for c in ctrls:
            for k in kinds:
                r = next((x for x in summary if x["controller"] == c and x["scenario_kind"] == k
                          and x["feedback"] == fb), None)
                if r is None:
                    continue
                why = ", ".join(f"{n} {w}" for w, n in r["not_completed_because"].items() if n)
                rows.append([style.label(c), k, _rate(r["completed"], r["runs"]), _ci(r["ci_low"], r["ci_high"]),
                             _fmt(r["speed_rms_error_mps"], 3), _fmt(r["drift_m"], 2), str(r["falls"]),
                             str(r["invalid"]), _fmt(r["peak_drive_current_A"], 1), _fmt(r["peak_rw_current_A"], 1),
                             _fmt(r["rw_momentum_Nms"], 2), why or "-"])
        if not rows:
            continue
        rep.table(["controller", "kind", "completed", "95 % interval", "speed RMS err m/s", "drift m", "falls",
                   "invalid", "peak drive A", "peak RW A", "RW momentum N m s", "not completed because"], rows,
                  col_widths=[1.5, 0.5, 0.6, 0.7, 0.6, 0.5, 0.4, 0.45, 0.55, 0.5, 0.6, 1.6],
                  caption=("With the robot's sensor set (x and x_dot estimated)." if fb == "robot" else
                           "With the ideal feedback (true x and x_dot), the comparison.")
                  + " Wilson 95 % intervals of the completion rate.")
    rep.heading("Where traction awareness wins and where it loses", level=2)
    rep.paragraph(headline(campaign.get("findings", [])) + " Each finding compares the controller with the best "
                  "fixed controller on that metric and kind (robot feedback), over the same draws: the draws on "
                  "which it does better and worse, and the exact two-sided sign test (McNemar's for completion); "
                  "a verdict needs p < 0.05.")
    rep.bullets([f["text"] for f in campaign.get("findings", [])])
    fb = campaign.get("feedback", [])
    if fb:
        rows = [[style.label(r["controller"]), r["scenario_kind"], str(r["draws"]),
                 _rate(r["robot"]["completed"], r["draws"]), _rate(r["ideal"]["completed"], r["draws"]),
                 f"{r['cost_completed']:+d}", _fmt(r["mcnemar_p"], 3), _fmt(r["robot"]["speed_rms_error_mps"], 3),
                 _fmt(r["ideal"]["speed_rms_error_mps"], 3), _fmt(r["robot"]["drift_m"], 2),
                 _fmt(r["ideal"]["drift_m"], 2)] for r in fb]
        rep.table(["controller", "kind", "draws", "completed robot", "completed ideal", "cost (runs)", "McNemar p",
                   "speed err robot", "speed err ideal", "drift robot", "drift ideal"], rows,
                  col_widths=[1.5, 0.5, 0.45, 0.7, 0.7, 0.55, 0.6, 0.6, 0.6, 0.55, 0.55],
                  caption="What the robot's sensor set costs each controller on the campaign: completion with the "
                          "estimated and with the true x and x_dot on the same draws (cost: completed with the "
                          "ideal feedback less with the robot's); medians of the speed RMS error (m/s) and drift (m).")


def _ideal_table(rep: Report, records: list[dict[str, Any]], ideal: list[dict[str, Any]], by: dict) -> None:
    """The scenarios with the true x and x_dot against the default (robot) feedback, run by run."""
    rows = []
    for r in ideal:
        rob = by.get((r["controller"], r["scenario"]))
        if rob is None:
            continue
        rows.append([style.label(r["controller"]), r["scenario"], _short(rob), _short(r),
                     _fmt(rob["velocity_rms_error_mps"], 3), _fmt(r["velocity_rms_error_mps"], 3),
                     _fmt(rob["drift_m"], 2), _fmt(r["drift_m"], 2)])
    if not rows:
        return
    diff = sum(1 for r in ideal if (c := by.get((r["controller"], r["scenario"]))) is not None
               and c["completed"] != r["completed"])
    rep.heading("What the robot's sensor set costs on the scenarios", level=2)
    rep.paragraph(f"Every scenario run above feeds back the robot's estimate of x and x_dot. The same runs with the "
                  f"true x and x_dot (same seeds): the outcome differs in {diff} of {len(rows)} runs.")
    rep.table(["controller", "scenario", "robot", "ideal", "v RMS err robot", "ideal", "drift robot m", "ideal"],
              rows, col_widths=[1.6, 1.3, 0.8, 0.8, 0.7, 0.6, 0.7, 0.6],
              caption="Outcome (ok: completed), velocity RMS error (m/s) and final position error (m) with each "
                      "feedback.")


def render(bundle_dir: Path) -> Report:
    """The report from ``bundle_dir`` (``metrics.json``, ``checks.json``, ``series.npz``)."""
    bundle_dir = Path(bundle_dir)
    records = read_json(bundle_dir, "metrics.json")
    checks = read_json(bundle_dir, "checks.json")
    series, _meta = read_series(bundle_dir / "series.npz")
    settings = checks["settings"]
    controllers = list(dict.fromkeys(r["controller"] for r in records))
    scenarios = list(dict.fromkeys(r["scenario"] for r in records))
    by = {(r["controller"], r["scenario"]): r for r in records}
    rep = Report("Traction-aware balancing on a changing surface",
                 f"issues 11 and 17; interpretation '{settings['interpretation']}', "
                 f"{settings['control_rate_hz']:g} Hz loop"
                 + (" (quick build)" if settings["quick"] else ""))

    campaign = _optional(bundle_dir, "campaign.json")
    camp_summary = _optional(bundle_dir, "campaign_summary.json")
    ideal = _optional(bundle_dir, "ideal_feedback.json") or []
    if campaign is not None and camp_summary is not None:
        rep.abstract(abstract_text(campaign, camp_summary))
    rep.heading("Summary")
    ta = [by.get(("traction_aware", s)) for s in scenarios]
    done = [s for s, r in zip(scenarios, ta, strict=True) if r and r["completed"]]
    comp = settings.get("completion", {}).get("text", "not fallen and at least 90 % of the commanded distance")
    fbk = settings.get("feedback")
    rep.paragraph(
        f"{len(controllers)} controllers on {len(scenarios)} scenarios, every run in the robot's "
        f"{settings['control_rate_hz']:g} Hz loop with a friction estimator on the Section 5 sensor errors"
        + (f", and every controller fed back the robot's own estimate of x and x_dot ({fbk['robot']})" if fbk
           else "") + ". "
        f"The traction-aware controller completes {len(done)} of {len(scenarios)} scenarios "
        f"({', '.join(done) or 'none'}); 'completed' means {comp}."
        + (f" The '{OFFSET}' variants ({', '.join(settings['offset_variants']['controllers'])}) run only where "
           f"the sensor is in the loop ({', '.join(settings['offset_variants']['runs_on'])}): they feed back "
           f"{settings['offset_variants']['feedback']}." if settings.get("offset_variants", {}).get("controllers")
           else ""))
    if checks.get("skipped"):
        rep.paragraph("Not run: " + "; ".join(f"{s['scenario']} ({s['reason']})" for s in checks["skipped"]) + ".")
    rows = [[s] + [_short(by[(c, s)]) if (c, s) in by else "-" for c in controllers] for s in scenarios]
    hl = {(i, j + 1): ("#f4cccc" if by[(c, s)]["fell"] else "#d9ead3" if by[(c, s)]["completed"] else "#fff2cc")
          for i, s in enumerate(scenarios) for j, c in enumerate(controllers) if (c, s) in by}
    rep.table(["scenario", *[style.label(c) for c in controllers]], rows, highlight=hl,
              col_widths=[1.6] + [1.0] * len(controllers),
              caption="Outcome of every run: ok (completed), fell (time), or the distance covered of the commanded; "
                      "'-': not run.")

    rep.heading("Where the traction-aware controller does not complete a scenario, and why")
    scen = {sc["name"]: sc for sc in checks["scenarios"]}
    items = []
    for s in scenarios:
        r = by.get(("traction_aware", s))
        if r is None or r["completed"]:
            continue
        items.append(f"<b>{s}</b>: {why_incomplete(r, scen[s], by, checks.get('sensor_ablation'))}")
    rep.bullets(items or ["It completes every scenario that was run."])
    _offset_table(rep, records, by, settings)
    _ideal_table(rep, records, ideal, by)
    if campaign is not None and camp_summary is not None:
        _campaign_section(rep, campaign, camp_summary)

    rep.heading("The course")
    rep.bullets([f"<b>{sc['name']}</b>: {sc['description']} (surface {sc['surface']}, {sc['duration_s']:g} s"
                 + (f", pushes {sc['pushes']}" if sc["pushes"] else "") + ")" for sc in checks["scenarios"]])
    ic = checks["integrator"]
    rep.paragraph(
        f"Transitions are logistic blends of the segment laws over {ic['transition_m']:g} m (10-90 %). "
        f"RK4 with a {ic['step_s'] * 1e3:g} ms step against a {ic['fine_step_s'] * 1e3:g} ms step, driving across "
        f"the dry-to-ice transition ({ic['x_start_m']:.1f} to {ic['x_end_m']:.1f} m): largest state difference "
        f"{ic['max_abs_error']['all_states']:.1e} (x {ic['max_abs_error']['x_m']:.1e} m, tilt "
        f"{ic['max_abs_error']['theta_rad']:.1e} rad, wheel speed {ic['max_abs_error']['phi_dot_rad_s']:.1e} rad/s).")
    main = "strip_drive_stop" if "strip_drive_stop" in scenarios else scenarios[0]
    rep.figure(_course_figure(series, "strip_cruise" if "strip_cruise" in scenarios else main, controllers),
               "Top: the course (peak coefficient and slope at zero slip along x). Bottom: position of every robot.")

    rep.heading("Tilt and velocity")
    for s in scenarios:
        rep.figure(_tilt_velocity_figure(series, s, controllers), f"Tilt and forward speed, scenario {s}.")

    rep.heading("Friction estimation")
    rep.paragraph(
        "EKF on the slip model with the friction coefficient as a random-walk state (CasADi RK4 prediction, AD "
        "Jacobians) on tilt, tilt rate, RW and wheel encoders with the Section 5 errors; forward speed dead-reckoned "
        "from an accelerometer's velocity increments; the slope at zero slip by a forgetting errors-in-variables fit "
        "of high-passed (v_r, mu); the peak predicted by the slip-slope map "
        f"mu_peak = {checks['schedule']['peak_map']['a']:.3f} k^{checks['schedule']['peak_map']['b']:.3f} through "
        "the ice and dry laws. The traction-aware controller adds a "
        f"{settings['dither']['amplitude_A']:g} A, {settings['dither']['frequency_hz']:g} Hz probing current to the "
        "drive ('[passive]': without it).")
    for key in ("traction_aware@strip_cruise", "traction_aware[passive]@strip_cruise", "traction_aware@ice_hard_start"):
        if key in series:
            rep.figure(_estimate_figure(series, key), f"Estimate against the truth, {key}.")
    rows = []
    for r in records:
        e, k = r["mu_rms_error_by_surface"], r["k_hat_median_by_surface"]
        rows.append([style.label(r["controller"]), r["scenario"], _fmt(e["dry"], 3), _fmt(e["ice"], 3),
                     _fmt(e["frictionless"], 3), _fmt(k["dry"]), _fmt(k["ice"]), _fmt(k["frictionless"]),
                     _fmt(r["mu_peak_estimate_error_pct"], 0), _fmt(r["mu_peak_lead_time_s"])])
    rep.table(["controller", "scenario", "mu RMS err dry", "ice", "frictionless", "k_hat dry", "ice", "frictionless",
               "peak err %", "lead s"], rows,
              caption="Estimation error on each kind of ground (true slopes 12, 0.195 and 0 s/m); median relative "
                      "error of the predicted peak; how long before the wheel first reaches the peak the prediction "
                      "has been within 20 % ('-': the wheel never reached the peak; 0: not within 20 % when it did); "
                      "ground whose peak is below 0.01 (the strip and its edges) is left out of both.")

    rep.heading("Scheduling")
    sch = checks["schedule"]["schedule"]
    keys = [k for k in ("traction_aware@strip_cruise", "traction_aware@strip_drive_stop") if k in series]
    if keys:
        rep.figure(_schedule_figure(series, keys),
                   f"Scheduling variable lambda along the course (0: {sch['rw_design']} design, "
                   f"1: {sch['drive_design']}"
                   f" design; k_lo = {sch['k_lo']:g}, k_hi = {sch['k_hi']:g} s/m, rate limit {sch['rate_per_s']:g}/s).")
    certs = checks["schedule"]["certificates"]
    rows = [[_fmt(c["k_min"], 3), _fmt(c["verified"]), _fmt(c["checks"].get("P_pd"), 2),
             _fmt(min(v for kk, v in c["checks"].items() if kk.startswith("lyapunov")) if c["verified"] else None, 2),
             _fmt(min(v for kk, v in c["checks"].items() if kk.startswith("hurwitz")), 3)] for c in certs]
    rep.table(["slope k (s/m)", "CQLF over lambda in [0,1] verified", "P > 0 margin", "Lyapunov margin",
               "decay of the slower end (1/s)"], rows, caption="Stability certificates of the schedule.")
    fr = checks["schedule"]["frozen"]
    rep.paragraph(
        f"Certified (NumPy re-check of Clarabel's solution): at each slope of the table, one quadratic Lyapunov "
        f"function for every time-varying lambda(t) in [0, 1], on the subspace a start from rest keeps "
        f"(momentum less friction impulse zero, translation removed), so the certificate holds whatever the estimator "
        f"and the rate limit do. Frozen check on {len(fr['k'])} x {len(fr['lambda'])} (k, lambda) points in "
        f"[{fr['k'][0]:g}, {fr['k'][-1]:g}] x [0, 1]: largest real eigenvalue {fr['worst']:.3f} 1/s "
        f"({'all stable' if fr['all_stable'] else 'NOT all stable'}).")
    _time_varying_section(rep, checks["schedule"])

    nmpc = [r for r in records if r["controller"].startswith("nmpc")]
    if nmpc:
        _nmpc_section(rep, nmpc, settings, series)

    rep.heading("All metrics")
    keys = ["max_tilt_deg", "velocity_rms_error_mps", "distance_m", "peak_drive_current_A", "peak_rw_current_A",
            "rw_speed_max_rad_s", "drive_current_chatter_A"]
    rows = [[style.label(r["controller"]), r["scenario"], _fmt(r["fell"])] + [_fmt(r[k]) for k in keys]
            for r in records]
    rep.table(["controller", "scenario", "fell", "max tilt deg", "v RMS err m/s", "distance m", "peak drive A",
               "peak RW A", "RW speed rad/s", "drive chatter A"], rows,
              caption="Every run ('drive chatter': RMS of the sample-to-sample change of the drive current).")
    return rep
