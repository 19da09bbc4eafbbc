"""The ``reproduce_paper`` PDF: Secs. 1-4 of Jones and Stol (2010), claim by claim."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from reports import figures as fg
from reports.pdf import Report
from study.claims import THRESHOLDS
from study.config import StudySpec
from study.runner import Run
from twr.friction import ICE, MagicFormula, SmoothCoulomb
from twr.interpretation import get_interpretation
from twr.params import TABLE_1

__all__ = ["ReproductionContext", "build_report"]


@dataclass
class ReproductionContext:
    """Everything the report shows; computed by :mod:`study.reproduce_paper`."""

    spec: StudySpec
    runs: list[Run]
    claims: list[dict[str, Any]]
    errata: list[dict[str, Any]]
    integrator_check: list[dict[str, Any]]
    sampling_check: list[dict[str, Any]]
    budgets: dict[str, dict[str, float]]
    tuning: dict[str, Any]
    designs: dict[str, dict[str, Any]]
    provenance: dict[str, Any]
    quick: bool
    wall_s: float = 0.0
    skipped: list[dict[str, str]] = field(default_factory=list)
    extra_sections: list[Callable[[Report], None]] = field(default_factory=list)


def _fmt(v: float | None, nd: int = 2, unit: str = "") -> str:
    if v is None:
        return "-"
    if v == float("inf"):
        return "unlimited"
    return f"{v:.{nd}f}{unit}"


def _outcome(run: Run) -> str:
    m = run.metrics
    if m.fell:
        return f"<font color='#b00000'>fell at {m.t_fall_s:.2f} s</font>"
    return "recovered" if m.settling_time_s is not None else "upright, not settled"


def _metrics_table(report: Report, runs: Sequence[Run], conf: str, caption: str) -> None:
    rows, hl = [], {}
    for i, r in enumerate(x for x in runs if x.configuration == conf):
        m = r.metrics
        rows.append([
            fg.LABELS.get(r.controller, r.controller), fg.SURFACE_LABELS.get(r.surface, r.surface), _outcome(r),
            _fmt(m.overshoot_deg), _fmt(m.overshoot_pct, 1), _fmt(m.settling_time_s), _fmt(m.settling_time_5pct_s),
            _fmt(m.final_tilt_deg, 3), _fmt(m.peak_drive_torque_Nm, 1), _fmt(m.peak_rw_torque_Nm, 1),
        ])
        if m.fell:
            hl[(i, 2)] = "#f6d5d5"
    report.table(
        ["controller", "surface", "outcome", "overshoot (deg)", "overshoot (%)", "t_s 2 % (s)", "t_s 5 % (s)",
         "final tilt (deg)", "peak |T_M| (N m)", "peak |T_R| (N m)"],
        rows, caption, col_widths=[1.3, 1.2, 1.3, 0.9, 0.9, 0.8, 0.8, 0.9, 0.9, 0.9], highlight=hl,
    )


def _claims_table(report: Report, claims: Sequence[dict[str, Any]], configurations: Sequence[str]) -> None:
    by_id: dict[str, dict[str, dict[str, Any]]] = {}
    for c in claims:
        by_id.setdefault(c["id"], {})[c["configuration"]] = c
    rows, hl = [], {}
    for i, (cid, per_conf) in enumerate(by_id.items()):
        first = next(iter(per_conf.values()))
        row = [f"<b>{cid}</b><br/>{first['text']} <i>({first['source']})</i>"]
        for j, conf in enumerate(configurations):
            c = per_conf.get(conf)
            if c is None:
                row.append("-")
                continue
            verdict = "PASS" if c["holds"] else "FAIL"
            row.append(f"<b>{verdict}</b><br/>{c['evidence']}")
            hl[(i, j + 1)] = "#d8efd8" if c["holds"] else "#f6d5d5"
        rows.append(row)
    report.table(["claim"] + [f"{c}" for c in configurations], rows,
                 "Claims of Secs. 3-4, evaluated from the simulations of each configuration (computed, not hand-written).",
                 col_widths=[2.4] + [2.0] * len(configurations), highlight=hl)


def build_report(ctx: ReproductionContext) -> Report:
    """Assemble the PDF content."""
    spec, runs = ctx.spec, ctx.runs
    main = spec.main_configuration
    main_runs = [r for r in runs if r.configuration == main]
    table = {(r.controller, r.surface): r for r in main_runs}
    rep = Report(
        "Two-wheeled robots on low-traction ground: reproducing Jones and Stol (ACRA 2010), Secs. 1-4",
        f"twr-lowtraction, commit {ctx.provenance['git_commit'][:12]}, {ctx.provenance['created_utc']}"
        + (" - QUICK BUILD (CI): integrator cross-check shortened" if ctx.quick else ""),
    )

    # -- summary ---------------------------------------------------------------
    rep.heading("Summary")
    n_pass = {c: sum(1 for x in ctx.claims if x["configuration"] == c and x["holds"] and x["id"].startswith("s4-")) for c in spec.configurations}
    n_all = {c: sum(1 for x in ctx.claims if x["configuration"] == c and x["id"].startswith("s4-")) for c in spec.configurations}
    rep.paragraph(
        "This report re-derives the slip-inclusive model of a two-wheeled robot with a reaction wheel (RW), simulates the "
        "three surfaces of the paper (no-slip, ice-like, frictionless) and compares the three LQR controllers (baseline, "
        "low-friction, reaction-wheel) by the overshoot and settling time of the tilt response from "
        f"{spec.initial_tilt_deg:g} deg. The paper's actuator numbers are ambiguous, so the study runs under named "
        f"interpretations; the main figures use <b>{main}</b>. Claims of Secs. 3-4 that hold: "
        + ", ".join(f"<b>{n_pass[c]} of {n_all[c]}</b> under {c}" for c in spec.configurations) + "."
    )
    rep.bullets(_summary_bullets(ctx))

    # -- method ----------------------------------------------------------------
    rep.heading("Method")
    rep.paragraph(
        "<b>Models.</b> The equations of motion are derived from the Lagrangian of body, wheel section and RW "
        "(module <i>twr.dynamics</i>): no-slip with the rolling constraint x = r phi (Eqs. 4-6), slip-inclusive with "
        "the traction F = mu(v_r) N at the contact (Eqs. 7-10), and omega_dot = T_R / I_R (Eq. 11). The tests check "
        "them against an independent SymPy Euler-Lagrange derivation, energy conservation without input or losses, the "
        "power balance dE/dt = T_M(phi_dot - theta_dot) + T_R(omega - theta_dot) - F v_r, conservation of horizontal "
        "momentum on frictionless ground, the no-slip limit of very stiff traction, and dimensional scaling; changing "
        "any term of the equations fails them. One generic implementation serves NumPy and CasADi, so simulation, "
        "linearisation (CasADi automatic differentiation) and the MPC share it."
    )
    rep.paragraph(
        "<b>Controllers.</b> Each LQR (python-control) acts on the paper's state vector: the baseline on "
        "[int(x_dot - v_ref), x_dot, theta, theta_dot] designed on the no-slip linearisation (v_ref = 0); the low-friction "
        "controller on [int(phi_dot - x_dot/r), theta, theta_dot, phi_dot] designed at mu = 0; the RW controller adds "
        "omega and the RW current. The integrals are exact functions of the plant state from rest (x and phi - x/r), so "
        "each controller is a constant gain on the plant state. The weights were tuned by a seeded differential-evolution "
        "search for the shortest simulated settling time (objective in the Deviations section, weights in the appendix; "
        "<i>nox -s tune</i> repeats it)."
    )
    if spec.extras:
        rep.paragraph(
            "<b>Beyond the paper.</b> Extra controllers (" + ", ".join(fg.LABELS.get(e, e) for e in spec.extras) + ") are run "
            "in the same harness and shown in the figures and tables; the claims concern the paper's three only. The "
            "robust controller is an LMI state-feedback design whose quadratic-stability certificate covers every "
            "traction slope from frictionless to no-slip (see the robust_study report)."
        )
    cfg = main_runs[0].result.config
    rep.paragraph(
        f"<b>Simulation.</b> The controller is sampled at {cfg.control_rate_hz:g} Hz with a zero-order hold (the paper's "
        "Fig. 7 resolves the torque within 0.02 s, so its Simulink model ran far faster than the robot's 50 Hz). Sampled "
        f"{ctx.sampling_check[0]['rate_hz'] / cfg.control_rate_hz:g} times faster, the main configuration's tilt responses "
        f"change by at most {max(c['max_abs_tilt_diff_deg'] for c in ctx.sampling_check):.2g} deg"
        f"{'' if all(c['same_outcome'] for c in ctx.sampling_check) else ' (and some outcomes change)'}, so 1 kHz is close "
        "to continuous-time control. Demanded currents are "
        f"saturated at the limits of Table 1. The plant is integrated by CasADi's RK4 with {cfg.substeps} steps per "
        f"sample (step {1e3 * cfg.dt / cfg.substeps:.3g} ms), checked against CVODES (rtol {cfg.rtol:g}) below. A run "
        f"stops as a fall when |theta| exceeds {cfg.fall_angle_deg:g} deg. Runs last {cfg.duration_s:g} s. "
        "Metrics: overshoot = largest excursion past zero (deg and % of the initial tilt); settling time = first time "
        "after which |theta| stays within 2 % (and 5 %) of the initial tilt; final tilt at the end; peak output torques."
    )

    # -- parameters and interpretations ------------------------------------------
    rep.heading("Parameters and interpretations")
    rep.table(["symbol", "value", "symbol", "value"], _param_rows(), "Table 1 of the paper (SI units), as used.",
              col_widths=[1.4, 1.2, 1.4, 1.2])
    interp_rows = []
    keys = ["drive_gear_ratio", "rw_gear_ratio", "n_drive_motors", "friction_speed", "wheel_values_per_wheel"]
    for k in keys:
        row = [k]
        for conf in spec.configurations:
            it = get_interpretation(conf)
            row.append(f"<b>{it.choices()[k]}</b>: {it.rationale.get(k, '')}")
        interp_rows.append(row)
    for label, key, nd in (("peak drive torque (N m)", "max_drive_torque_Nm", 2), ("peak RW torque (N m)", "max_rw_torque_Nm", 2),
                           ("no-slip holding torque at 10 deg (N m)", "no_slip_holding_torque_Nm", 2),
                           ("frictionless: a g sin(10 deg) (N m)", "frictionless_static_torque_Nm", 2),
                           ("frictionless: impulse needed from 10 deg (N m s)", "frictionless_needed_impulse_Nms", 3),
                           ("drive impulse capacity I_W k i / b (N m s)", "drive_impulse_capacity_Nms", 3),
                           ("RW impulse capacity I_R k i / b (N m s)", "rw_impulse_capacity_Nms", 3)):
        interp_rows.append([label] + [_fmt(ctx.budgets[c][key], nd) for c in spec.configurations])
    rep.table(["choice"] + list(spec.configurations), interp_rows,
              f"Named interpretations of the actuator numbers and the resulting torque and impulse budgets. The main "
              f"figures use '{main}': it is the reading under which the torque statements of Sec. 4.1 (drive limited in "
              "the first 0.02 s, 'an additional 30 N m' from the RW) are consistent with Table 1 as printed, and the only "
              "such reading in which a controller can recover on every surface ('geared_lossless' drops Table 1's gear "
              "friction: a sensitivity case, not a reading). The budgets are necessary conditions from the linearised "
              "physics (module study.budget).",
              col_widths=[1.6] + [2.4] * len(spec.configurations))

    # -- corrections of the printed equations -------------------------------------
    rep.heading("Typographical errors in the printed equations")
    rows = []
    for e in ctx.errata:
        check = "-"
        if e.get("checked"):
            check = (f"printed form off by up to {100 * e['max_relative_discrepancy']:.0f} %; dimensionally consistent: "
                     f"printed {'yes' if e['printed_dimensionally_consistent'] else 'NO'}, corrected "
                     f"{'yes' if e['corrected_dimensionally_consistent'] else 'NO'}")
        rows.append([f"<b>{e['location']}</b>", e["printed"], e["corrected"], e["reason"], check])
    rep.table(["where", "printed", "corrected", "why", "numerical check"], rows,
              "Errata. Each printed form is coded as printed (study.errata) and compared with the derived model at random "
              "states; the dimensional check scales mass, length and time and tests whether the expression scales as its unit.",
              col_widths=[1.1, 2.0, 2.0, 2.2, 1.4])

    # -- figures ------------------------------------------------------------------
    rep.page_break()
    rep.heading(f"Simulation results ({main} configuration)")
    rep.figure(fg.friction_curves({"ice, Eq. 2 (Sec. 2.3: C1=0.3, C2=0.27, A1=2.45, A2=2)": ICE,
                                   "Magic Formula fitted to it (alternative)": MagicFormula(),
                                   "smoothed Coulomb with the same slope and limit (alternative)": SmoothCoulomb()}),
               f"(paper Fig. 4) Friction curve of the ice-like surface. Slope at zero {ICE.slope_at_zero:.3f} s/m, peak "
               f"mu = {ICE.peak[1]:.4f} at v_r = {ICE.peak[0]:.3f} m/s, limit {ICE.mu_infinity:.3f}. The dashed laws can be "
               "selected as surfaces 'ice_magic_formula' and 'ice_coulomb'.", 0.85)
    surfaces = [s for s in ("no_slip", "ice", "frictionless") if s in spec.surfaces]
    controllers = list(spec.controllers) + list(spec.extras)
    if all(("baseline", s) in table for s in surfaces):
        rep.figure(fg.tilt_comparison([table["baseline", s] for s in surfaces], "Baseline controller on three surfaces",
                                      key="surface"),
                   "(paper Fig. 5) Baseline tilt response from 10 deg on each surface.", 0.85)
    fig_no = {"no_slip": 6, "ice": 8, "frictionless": 9}
    for s in surfaces:
        runs_s = [table[c, s] for c in controllers if (c, s) in table]
        rep.figure(fg.tilt_comparison(runs_s, f"Controllers on the {fg.SURFACE_LABELS.get(s, s)} surface"),
                   f"(paper Fig. {fig_no.get(s, '-')}) Tilt responses of the controllers on the {fg.SURFACE_LABELS.get(s, s)} "
                   "surface; lower panel: zoom with the 2 % and 5 % settling bands.", 0.85)
        if s == "no_slip":
            rep.figure(fg.torques_no_slip(runs_s),
                       "(paper Fig. 7) Drive and RW output torques (Eq. 3, gear friction included) on no-slip; right: the "
                       "first 0.1 s, dotted line at 0.02 s.", 0.9)
    if "ice" in surfaces:
        rep.figure(fg.slip_on_ice([table[c, "ice"] for c in controllers if (c, "ice") in table]),
                   "Relative wheel velocity and traction coefficient on the ice-like surface (first 3 s).", 0.8)

    rep.heading("Overshoot and settling time")
    _metrics_table(rep, runs, main, f"Tilt response from {spec.initial_tilt_deg:g} deg, {main} configuration. Settling "
                   "bands: 2 % and 5 % of the initial tilt.")
    for conf in spec.configurations:
        if conf == main:
            continue
        rep.figure(fg.tilt_grid([r for r in runs if r.configuration == conf], controllers, surfaces,
                                f"{conf} configuration"), f"Tilt responses under the {conf} configuration.", 0.95)
        _metrics_table(rep, runs, conf, f"Tilt response from {spec.initial_tilt_deg:g} deg, {conf} configuration.")

    # -- claims ----------------------------------------------------------------
    rep.heading("Claims checklist")
    rep.paragraph(
        "Each claim of Secs. 3-4 is a function of the simulated runs (module study.claims). Vague words get explicit "
        f"thresholds: 'significant overshoot' is at least {THRESHOLDS['significant_overshoot_pct']:g} % of the initial "
        f"tilt; 'about 30 N m' is within {100 * THRESHOLDS['rw_torque_tolerance']:g} %; a current is 'limited' when it "
        f"reaches {100 * THRESHOLDS['saturation_fraction']:.1f} % of its limit within the first "
        f"{THRESHOLDS['early_window_s']:g} s; a fall never settles."
    )
    _claims_table(rep, [c for c in ctx.claims if c["id"].startswith("s4-")], spec.configurations)

    for section in ctx.extra_sections:
        section(rep)

    # -- deviations -------------------------------------------------------------
    rep.heading("Deviations from the paper and interpretations")
    rep.bullets(_deviations(ctx))

    rep.heading("Integrator accuracy")
    rows = [[fg.LABELS.get(c["controller"], c["controller"]), fg.SURFACE_LABELS.get(c["surface"], c["surface"]),
             _fmt(c["duration_s"], 1), f"{c['max_abs_tilt_diff_deg']:.2e}", f"{c['max_abs_state_diff']:.2e}",
             "yes" if c["same_outcome"] else "NO"] for c in ctx.integrator_check]
    rep.table(["controller", "surface", "compared over (s)", "max |d theta| (deg)", "max |d z| (SI)", "same outcome"], rows,
              f"RK4 ({cfg.substeps} steps per {1e3 * cfg.dt:g} ms sample) against CVODES (BDF, rtol {cfg.rtol:g}, atol "
              f"{cfg.atol:g}) with the same sampled controller, {main} configuration."
              + (" Quick build: compared over a shortened horizon." if ctx.quick else ""),
              col_widths=[1.3, 1.3, 1, 1.2, 1.2, 1])

    rep.heading("Appendix: tuned weights and gains")
    rows = []
    for conf in spec.configurations:
        for name, d in ctx.designs[conf].items():
            t = ctx.tuning.get(conf, {}).get(name, {})
            rows.append([conf, fg.LABELS.get(name, name), ", ".join(d["state_names"]),
                         "q = " + ", ".join(f"{v:.3g}" for v in d["q"]) + "<br/>r = " + ", ".join(f"{v:.3g}" for v in d["r"]),
                         "<br/>".join("[" + ", ".join(f"{v:.3g}" for v in row) + "]" for row in d["K"]),
                         ", ".join(f"{v.real:.3g}{'' if abs(v.imag) < 1e-9 else f'{v.imag:+.3g}j'}" for v in d["poles"]),
                         f"{'+'.join(t.get('surfaces', []))}<br/>J = {t.get('cost', float('nan')):.3f}, {t.get('evaluations', '-')} eval."])
    rep.table(["config.", "controller", "state", "weights", "LQR gain K (u = -K x)", "design closed-loop poles", "tuned on"],
              rows, "LQR weights from twr/data/tuned_weights.json, gains and poles of the design model.",
              col_widths=[0.8, 1.0, 1.4, 1.5, 2.0, 1.8, 1.2])

    rep.heading("Provenance")
    prov = ctx.provenance
    rep.code("\n".join([
        f"git commit      {prov['git_commit']}",
        f"created (UTC)   {prov['created_utc']}",
        f"python          {prov['python']} on {prov['platform']}",
        "versions        " + ", ".join(f"{k} {v}" for k, v in prov["versions"].items() if v),
        f"study           {spec.name}: configurations {list(spec.configurations)}, controllers {list(spec.controllers)} + extras {list(spec.extras)}, "
        f"surfaces {list(spec.surfaces)}",
        f"session wall    {ctx.wall_s:.1f} s" + (" (quick)" if ctx.quick else ""),
        "data            reports/out/reproduce_paper/: metrics.json, claims.json, runs/*.npz (time series + metadata)",
    ]))
    return rep


def _param_rows() -> list[list[str]]:
    p = TABLE_1
    items = [("m_P (kg)", p.m_P), ("I_P (kg m^2)", p.I_P), ("c_P (m)", p.c_P), ("m_W (kg)", p.m_W), ("I_W (kg m^2)", p.I_W),
             ("r (m)", p.r), ("K_t,M (N m/A)", p.K_tM), ("K_f,M (N m s/rad)", p.K_fM), ("drive current limit (A)", p.i_max_M),
             ("I_R (kg m^2)", p.I_R), ("K_t,R (N m/A)", p.K_tR), ("K_f,R (N m s/rad)", p.K_fR),
             ("RW current limit (A)", p.i_max_R), ("g (m/s^2, not in Table 1)", p.g)]
    rows = []
    for i in range(0, len(items), 2):
        a, b = items[i], items[i + 1] if i + 1 < len(items) else ("", "")
        rows.append([a[0], f"{a[1]:g}", b[0], f"{b[1]:g}" if b[0] else ""])
    return rows


def _summary_bullets(ctx: ReproductionContext) -> list[str]:
    main = ctx.spec.main_configuration
    out = []
    for conf in ctx.spec.configurations:
        runs = [r for r in ctx.runs if r.configuration == conf]
        rec = [f"{fg.LABELS.get(r.controller, r.controller)} on {fg.SURFACE_LABELS.get(r.surface, r.surface)}" for r in runs if not r.metrics.fell]
        fell = [f"{fg.LABELS.get(r.controller, r.controller)} on {fg.SURFACE_LABELS.get(r.surface, r.surface)}" for r in runs if r.metrics.fell]
        out.append(f"<b>{conf}</b>{' (main)' if conf == main else ''}: recovers - {', '.join(rec) or 'none'}; "
                   f"falls - {', '.join(fell) or 'none'}.")
    b = ctx.budgets.get(main)
    if b:
        out.append(
            f"<b>Why the drive alone fails on slippery ground ({main}):</b> from 10 deg on frictionless ground the body needs a "
            f"torque impulse of at least {b['frictionless_needed_impulse_Nms']:.2f} N m s; a wheel spinning freely against its "
            f"gear friction can deliver about {_fmt(b['drive_impulse_capacity_Nms'])} N m s, the RW {_fmt(b['rw_impulse_capacity_Nms'])} "
            f"N m s. The ice-like surface (peak mu {ICE.peak[1]:.3f}) adds little traction. So only the controllers using the RW "
            "recover there; without gear friction (geared_lossless) every controller does."
        )
    s5 = [c for c in ctx.claims if c["id"].startswith("s5-")]
    if s5:
        held = sum(1 for c in s5 if c["holds"])
        skipped = sum(1 for c in s5 if not c.get("evaluated", True))
        out.append(f"<b>Section 5 replica:</b> {held} of {len(s5)} claim checks hold"
                   + (f" ({skipped} not evaluated in this quick build)" if skipped else "") + "; see that section.")
    for s in ctx.skipped:
        out.append(f"<b>{fg.LABELS.get(s['controller'], s['controller'])}</b> is not available under {s['configuration']}: "
                   f"its design failed ({s['reason']}).")
    failed = [c for c in ctx.claims if c["configuration"] == main and not c["holds"] and c["id"].startswith("s4-")]
    if failed:
        out.append(f"Claims that do <b>not</b> hold under {main}: " + "; ".join(f"{c['id']} ({c['evidence']})" for c in failed) + ".")
    return out


def _deviations(ctx: ReproductionContext) -> list[str]:
    b = ctx.budgets.get(ctx.spec.main_configuration, {})
    n_min = min(float(np.min(r.result.normal_force)) for r in ctx.runs)
    return [
        "<b>Actuator numbers.</b> Table 1 taken literally cannot hold 10 deg on any surface (7.5 N m drive against 8.1 N m "
        "needed on no-slip). The study therefore runs under named interpretations (table above), each a frozen "
        "dataclass in twr.interpretation; a user can add more.",
        "<b>Lossless sensitivity case.</b> 'geared_lossless' is 'geared' with the gear friction removed. It is not a "
        "reading of the paper but a test of which results hinge on Table 1's large K_f: gear friction caps the speed, "
        "and so the reaction impulse, of a wheel that spins freely on slippery ground.",
        "<b>Gear friction at the output.</b> K_f is applied to the output speed (Eq. 3 multiplies it by the wheel speed), so a "
        "gear ratio scales only the torque constant. Rotor inertias reflected through the gears are not modelled (not given).",
        "<b>Idle RW in the design model.</b> The baseline and low-friction controllers do not use the RW; in their design "
        "models its friction torque on the body is left out (omega chosen so that it vanishes). The simulation keeps the RW "
        "and its friction.",
        "<b>Low-friction design model.</b> At mu = 0 the horizontal momentum is conserved; from rest it is zero, which closes "
        "the paper's 4-state vector (x_dot = -a theta_dot / m_T). This is exact on frictionless ground from rest.",
        "<b>Tuning objective.</b> The paper tunes for 'the shortest tilt angle settling time'. Here: the 2 % settling time; "
        "T + 10 |theta(T)|/|theta_0| if upright but unsettled at T = 10 s; 2T + (T - t_fall) for a fall (any recovery beats "
        "any fall, a later fall beats an earlier one), plus 0.01 int |theta|/|theta_0| dt as a tie-breaker, minimised over "
        "log10 weights in [-3, 4] (drive R fixed at 1) by seeded differential evolution. The baseline is tuned on no-slip "
        "(Sec. 3.1). The paper tunes the new controllers for frictionless ground; under the paper's readings of Table 1 "
        "no drive-only controller can recover there (drive impulse capacity "
        f"{_fmt(b.get('drive_impulse_capacity_Nms'))} N m s against {_fmt(b.get('frictionless_needed_impulse_Nms'))} N m s "
        f"needed under {ctx.spec.main_configuration}), which makes that score flat, so the low-friction and RW controllers "
        "are tuned on the sum over all three surfaces, under every configuration.",
        "<b>Sampling.</b> 1 kHz zero-order hold; the paper's simulation rate is not stated (Sec. 5 uses 50 Hz on the robot).",
        "<b>Falls.</b> A run stops when |theta| exceeds 45 deg; metrics of a fallen run are undefined and shown as '-'.",
        "<b>Ideal sensing, ideal current loop.</b> As in Sec. 2.4 and 2.1: full state measured without noise or delay; the "
        "current loop has no delay.",
        "<b>Contact.</b> Single contact point, no rolling resistance, wheels stay on the ground: the normal force is "
        f"recorded, and its smallest value over all runs of this study is {n_min:.0f} N (lift-off would need N < 0). The "
        "RW's mass is part of the body; its inertia about its own axis is I_R.",
        "<b>Friction laws.</b> Eq. 2 is coded as sign(v) g(|v|) with an if-else that differentiates correctly at v_r = 0; the "
        "Magic Formula and smoothed-Coulomb alternatives are fitted to the same slope, peak and limit.",
    ]
