"""The ``reproduce_paper`` PDF, rendered from its bundle alone.

``render(bundle_dir)`` reads ``study.json``, ``metrics.json``, ``claims.json``,
``session.json``, ``runs/*.npz``, ``curves.npz`` and, when present,
``frontier.json``, ``envelope.json`` and ``section5/``; it imports nothing from :mod:`study`.
The actuator envelope drawn is the envelope session's (``OUT/envelope/envelope.json``,
next to the bundle) when that is published, else the bundle's own coarse one.
Every sentence that states a result is built from those files.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from reports.common.bundle import read_json, read_series, require_files
from reports.common.pdf import Report
from reports.common.style import label, surface_label
from reports.common.text import NOT_SETTLED, and_list, num
from reports.envelope import add_envelope, envelope_sentence, find_envelope
from reports.reproduce_paper import figures as fg
from reports.reproduce_paper.section5 import (
    add_section5,
    add_section5_comparison,
    load_section5,
    load_section5_alternatives,
)

__all__ = ["render"]

STATUS_TEXT = {"holds": "holds", "fails": "fails", "not_evaluated": "not evaluated", "calibrated": "calibrated"}
STATUS_COLOUR = {"holds": "#d8efd8", "fails": "#f6d5d5", "not_evaluated": "#e6e6e6", "calibrated": "#fff3c4"}
REC_COLOUR, FELL_COLOUR, EXPECT_COLOUR = "#d8efd8", "#f6d5d5", "#eef2fa"
INVALID_COLOUR = "#d9d9d9"  # a run outside its model's validity: greyed, never counted as a recovery
EFFECT_TEXT = {
    "valid": "the paper's model is valid here",
    "unchanged": "the paper's model is invalid here, but the outcome is the same",
    "changed": "the paper's model is invalid here, and the outcome changes",
}
FIG_NO = {"no_slip": 6, "ice": 8, "frictionless": 9}
BUDGET_LABELS = {
    "max_drive_torque_Nm": "peak drive torque (N m)",
    "max_rw_torque_Nm": "peak RW torque (N m)",
    "no_slip_holding_torque_Nm": "no-slip holding torque at {tilt} (N m)",
    "frictionless_static_torque_Nm": "frictionless: a g sin({tilt}) (N m)",
    "frictionless_needed_impulse_Nms": "frictionless: impulse needed from {tilt} (N m s)",
    "frictionless_inertia_kgm2": "frictionless: effective body inertia J (kg m^2)",
    "frictionless_pole_rad_s": "frictionless: unstable pole sqrt(a g / J) (1/s)",
    "drive_impulse_capacity_Nms": "drive impulse capacity, asymptotic free wheel I k i / b (N m s)",
    "rw_impulse_capacity_Nms": "RW impulse capacity, asymptotic free wheel I k i / b (N m s)",
    "drive_weighted_capacity_Nms": "drive impulse capacity, time-weighted against the unstable mode (N m s)",
    "rw_weighted_capacity_Nms": "RW impulse capacity, time-weighted against the unstable mode (N m s)",
    "drive_weighted_margin_Nms": "frictionless impulse margin from {tilt}, drive (N m s)",
    "drive_rw_weighted_margin_Nms": "frictionless impulse margin from {tilt}, drive + RW (N m s)",
    "drive_weighted_max_tilt_deg": "largest tilt by the impulse bound, drive (deg)",
    "drive_rw_weighted_max_tilt_deg": "largest tilt by the impulse bound, drive + RW (deg)",
    "drive_static_torque_margin_Nm": "torque margin against a g sin({tilt}), drive (N m)",
    "drive_rw_static_torque_margin_Nm": "torque margin against a g sin({tilt}), drive + RW (N m)",
    "drive_static_max_tilt_deg": "largest tilt by the static torque bound, drive (deg)",
    "drive_rw_static_max_tilt_deg": "largest tilt by the static torque bound, drive + RW (deg)",
}


# --------------------------------------------------------------------------- #
# small helpers                                                                #
# --------------------------------------------------------------------------- #


def _mark(rec: Mapping[str, Any]) -> str:
    """The outcome of a run; a run outside its model's validity is marked as such, never as a recovery."""
    if rec.get("physically_valid") is False:
        what = f"fell {rec['t_fall_s']:.2f} s" if rec["fell"] else ("upright" if rec["recovered"] else
                                                                      "upright, not recovered")
        return f"<i>invalid</i> ({_violation_text(rec)}): {what}, no result"
    if rec["fell"]:
        return f"fell {rec['t_fall_s']:.2f} s"
    if not rec["recovered"]:
        return "upright, not recovered"
    ts = rec["settling_time_s"]
    return "recovered" + (f", t_s {ts:.2f} s" if ts is not None else "")


def _violation_text(rec: Mapping[str, Any]) -> str:
    v = rec.get("validity_violations") or []
    return ", ".join(f"{x['name'].replace('_', ' ')} {1e3 * x['t_s']:.0f} ms" for x in v) or "flagged"


def _long_mark(rec: Mapping[str, Any]) -> str:
    """The long-horizon outcome of a record (empty without one)."""
    if rec.get("long_fell") is None:
        return ""
    h = rec["long_horizon_s"]
    if rec.get("long_physically_valid") is False and rec.get("physically_valid") is not False:
        return f"; by {h:g} s: invalid"
    if rec["long_fell"] and not rec["fell"]:
        return f"; falls at {rec['long_t_fall_s']:.1f} s (of {h:g})"
    if not rec["fell"] and not rec["long_recovered"]:
        return f"; not recovered at {h:g} s"
    return ""


def _outcome_colour(rec: Mapping[str, Any]) -> str:
    if rec.get("physically_valid") is False:
        return INVALID_COLOUR
    return REC_COLOUR if rec["recovered"] else FELL_COLOUR


def _margin_text(c: Mapping[str, Any]) -> str:
    ms = c.get("margins") or []
    if not ms:
        return ""
    parts = []
    for m in ms:
        v, th, mg, u = m["value"], m["threshold"], m["margin"], m["unit"]
        u = f" {u}" if u else ""
        if v is None or mg is None:
            parts.append(f"{m['quantity']}: none (did not settle)")
        else:
            parts.append(f"{m['quantity']} = {v:.3g}{u} vs {m['sense']} {th:.3g}{u} (margin {mg:+.2g}{u})")
    return "; ".join(parts)


def _run_file(r: Mapping[str, Any]) -> str:
    """``runs/<reading>_<controller>_<surface>[_<model>].npz``: the paper's model has no suffix."""
    model = r.get("model", "paper")
    return f"runs/{r['interpretation']}_{r['controller']}_{r['surface']}" + (
        "" if model == "paper" else f"_{model}") + ".npz"


class Bundle:
    """The files of one reproduce_paper bundle, read once."""

    def __init__(self, bundle_dir: Path) -> None:
        self.dir = Path(bundle_dir)
        self.study = read_json(bundle_dir, "study.json")
        records = read_json(bundle_dir, "metrics.json")
        claims = read_json(bundle_dir, "claims.json")
        # the paper's model (what the sections below show) and the physical one beside it
        self.metrics = [r for r in records if r.get("model", "paper") == "paper"]
        self.physical = [r for r in records if r.get("model") == "physical"]
        self.claims = [c for c in claims if c.get("model", "paper") == "paper"]
        self.claims_physical = [c for c in claims if c.get("model") == "physical"]
        self.session = read_json(bundle_dir, "session.json")
        self.frontier = read_json(bundle_dir, "frontier.json") if (self.dir / "frontier.json").is_file() else None
        self.envelope, self.envelope_source = self._envelope()
        self.curves = read_series(self.dir / "curves.npz")[0]
        require_files(self.dir, [_run_file(r) for r in records])  # every run its records name, or no report
        self.runs = [fg.load_run(self.dir / _run_file(r)) for r in self.metrics]
        self.section5 = load_section5(bundle_dir)
        self.section5_alternatives = load_section5_alternatives(bundle_dir)
        spec = self.study["spec"]
        self.spec = spec
        self.tilt = f"{abs(spec['initial_tilt_deg']):g} deg"
        self.main = self.study["main_interpretation"]
        self.interps = list(spec["interpretations"])
        self.controllers = list(spec["controllers"]) + [c for c in spec["extras"]]
        self.surfaces = list(spec["surfaces"])

    def _envelope(self) -> tuple[Mapping[str, Any] | None, str]:
        """The envelope session's envelope next to this bundle if published, else this bundle's coarse one."""
        fine = find_envelope(self.dir)
        if fine is not None:
            return read_json(fine.parent, fine.name), f"From the envelope session's bundle ({fine.parent.name}/)."
        if (self.dir / "envelope.json").is_file():
            return read_json(self.dir, "envelope.json"), (
                "The coarse envelope of this session; nox -s envelope computes the fine one, which this report "
                "then shows.")
        return None, ""

    def rec(self, interp: str, ctrl: str, surface: str, model: str = "paper") -> Mapping[str, Any] | None:
        for r in (self.metrics if model == "paper" else self.physical):
            if (r["interpretation"], r["controller"], r["surface"]) == (interp, ctrl, surface):
                return r
        return None

    def physical_run(self, interp: str, ctrl: str, surface: str) -> fg.RunData | None:
        """The physical model's run (read on demand: only the main reading's are drawn)."""
        r = self.rec(interp, ctrl, surface, "physical")
        return None if r is None else fg.load_run(self.dir / _run_file(r))

    def claim(self, cid: str, interp: str, model: str = "paper") -> Mapping[str, Any] | None:
        for c in (self.claims if model == "paper" else self.claims_physical):
            if (c["id"], c["interpretation"]) == (cid, interp):
                return c
        return None

    def run(self, interp: str, ctrl: str, surface: str) -> fg.RunData | None:
        for r in self.runs:
            if (r.interpretation, r.controller, r.surface) == (interp, ctrl, surface):
                return r
        return None

    def claims_of(self, interp: str, prefix: str = "s") -> list[Mapping[str, Any]]:
        return [
            c
            for c in self.claims
            if c["interpretation"] == interp and not c["id"].startswith("s5-") and c["id"].startswith(prefix)
        ]


def _coincide_text(runs: Sequence[fg.RunData], channel: str, tol: float, what: str, t_max: float | None = None) -> str:
    pairs = fg.coinciding(runs, channel, tol, t_max)
    if not pairs:
        return ""
    return " " + "; ".join(
        f"The {label(a)} and {label(b)} {what} coincide (within {tol:g}) over the first "
        f"{t:.2f} s, so one curve hides the other (the wider line is drawn first)."
        for a, b, t in pairs
    )


# --------------------------------------------------------------------------- #
# parts of the report                                                          #
# --------------------------------------------------------------------------- #


def _validity_sentence(B: Bundle, name: str) -> str:
    """Whether a reading's paper-model runs are physically valid, in one clause."""
    rows = {r["interpretation"]: r for r in B.study.get("validity", {}).get("paper", [])}
    r = rows.get(name)
    if r is None:
        return ""
    if r["n_physically_valid"] == r["n_runs"]:
        return (f"its runs under the paper's model are physically valid (the wheels stay on the ground, N >= "
                f"{r['min_normal_force_N']:.0f} N; the friction and the wheel speeds stay within the floor's and the "
                "motor's limits)")
    w0 = r["no_load_wheel_speed_rad_s"]
    return (f"{r['n_runs'] - r['n_physically_valid']} of its {r['n_runs']} runs under the paper's model are not "
            f"physically valid (smallest N {r['min_normal_force_N']:.0f} N, largest |F|/N on no-slip "
            f"{num(r['max_friction_utilisation_no_slip'], 2)}, largest wheel speed relative to the body "
            f"{r['max_relative_wheel_speed_rad_s']:.1f} rad/s against a no-load speed of "
            + (f"{w0:.3g} rad/s" if w0 is not None else "none") + ")")


def _abstract(rep: Report, B: Bundle) -> None:
    crit = B.study["criterion"]
    per = crit["readings"]
    main = B.main
    pm = per[main]
    n_out = len(pm["outcomes"]) or 9
    mine = B.claims_of(main)
    indep = [c for c in mine if c["status"] != "calibrated"]
    count = {s: [c for c in indep if c["status"] == s] for s in ("holds", "fails", "not_evaluated")}
    phys = [c for c in B.claims_physical if c["interpretation"] == main and not c["id"].startswith("s5-")]
    others = [n for n in B.interps if n != main]
    s1 = (
        f"We re-derive the slip-inclusive model of a two-wheeled robot with a reaction wheel (RW), simulate the "
        f"paper's three LQR controllers from rest at {B.tilt} on no-slip, ice-like and frictionless ground, and test "
        f"each claim of Secs. 3-4 and 6 under {len(B.interps)} named readings of the ambiguous actuator and friction "
        "numbers of Table 1, each under the paper's model (two-sided contact, the demanded current always delivered) "
        "and under a physical one (unilateral Coulomb contact, the reading's back-EMF)."
    )
    s2 = f"The main reading is <b>{main}</b>. {crit['why']}"
    valid = _validity_sentence(B, main)
    s2b = (f"Under {main}, {valid}; under the physical model it matches {pm['n_outcomes_physical']} of {n_out} "
           "reported outcomes." if valid else "")
    s3 = (
        (
            "Other readings (outcomes of Figs. 5-9 under both models, under the physical one): "
            + "; ".join(
                f"{n} {per[n]['n_outcomes_both']} and {per[n]['n_outcomes_physical']} of {n_out}"
                + ("" if per[n]["consistent_with_text"] else " (a sensitivity case, not a reading)")
                for n in others
            )
            + "."
        )
        if others
        else ""
    )
    s4 = (
        f"Of the {len(indep)} claims that stay independent tests under {main} and the paper's model, "
        f"{len(count['holds'])} hold, {len(count['fails'])} fail"
        + (f" ({and_list([c['id'] for c in count['fails']])})" if count["fails"] else "")
        + f" and {len(count['not_evaluated'])} cannot be evaluated (a precondition fails, a run leaves the model's "
        "validity, or a difference is within the metric's resolution)"
        + (f"; under the physical model {sum(1 for c in phys if c['status'] in ('holds', 'calibrated'))} of "
           f"{len(phys)} hold." if phys else ".")
    )
    ref = B.study.get("reference_plant")
    parts = [s1, s2, s2b, s3, s4, ref["why"] if ref and not ref["same"] else ""]
    if B.frontier:
        parts.append(_frontier_sentence(B))
    if B.envelope is not None:
        parts.append(envelope_sentence(B.envelope, B.main))
    if B.section5 is not None:
        s5 = [c for c in B.claims if c["id"].startswith("s5-")]
        n = {s: sum(1 for c in s5 if c["status"] == s) for s in STATUS_TEXT}
        parts.append(
            f"In the Section 5 replica (test rig, 50 Hz, sensor errors) {n['holds']} of {len(s5)} claim checks "
            f"hold, {n['fails']} fail and {n['not_evaluated']} are not evaluated."
        )
    rep.heading("Abstract")
    rep.paragraph(" ".join(p for p in parts if p))


def _frontier_sentence(B: Bundle) -> str:
    """The smallest grid torque at Table 1's gear friction (scale 1) from which any input recovers the start tilt."""
    tilt = abs(B.spec["initial_tilt_deg"])
    out = []
    method = fg.frontier_method(B.frontier)
    for s in ("ice", "frictionless"):
        for act in ("drive", "drive+rw"):
            pts = sorted(
                (
                    r
                    for r in B.frontier
                    if r["controller"] == "any_input"
                    and r["surface"] == s
                    and r["method"] == method
                    and r.get("interpretation") is None
                    and r["actuators"] == act
                    and r["gear_friction_scale"] == 1.0
                    and r["max_recovered_tilt_deg"] is not None
                ),
                key=lambda r: r["peak_drive_torque_Nm"],
            )
            if not pts:
                continue
            ok = [r for r in pts if r["max_recovered_tilt_deg"] >= tilt]
            out.append(
                f"{surface_label(s)}, {act}: "
                + (
                    f"from {ok[0]['peak_drive_torque_Nm']:g} N m"
                    if ok
                    else f"not up to {pts[-1]['peak_drive_torque_Nm']:g} N m"
                )
            )
    if not out:
        return ""
    return (
        f"With Table 1's gear friction, some admissible input recovers from {B.tilt} (the any-input frontier, "
        "by optimal control) at a peak drive torque " + "; ".join(out) + "."
    )


def _introduction(rep: Report, B: Bundle) -> None:
    rep.heading("1 Introduction")
    rep.paragraph(
        "Jones and Stol (ACRA 2010) derive a slip-inclusive model of a two-wheeled robot, design a baseline LQR for "
        "no-slip ground and two LQRs for low traction (one using the drive wheels, one adding a reaction wheel), and "
        "report, from rest at an initial tilt, who recovers on which surface (Figs. 5-9) and how fast. Sec. 5 tests a "
        f"reaction-wheel controller on a rig and on the floor. This report simulates them from rest at {B.tilt} from "
        "the equations, states every reading of the paper where its numbers are ambiguous, chooses the main reading by "
        "a criterion written below, and tests every claim as a computation on the saved runs"
        + (
            ", and maps the limit that no controller can pass: the largest tilt from which any admissible input brings "
            "the robot back"
            if B.frontier
            else ""
        )
        + (". Sec. 5 is replicated in simulation as its own part." if B.section5 is not None else ".")
    )
    rep.paragraph(
        "The ambiguity that matters is Table 1's actuator rows: taken literally the drive gives 1.5 N m/A x 5 A = "
        "7.5 N m and the RW 3.75 N m, while Sec. 4.1 says the RW 'sources an additional 30 N m' and Sec. 5.1 names a "
        "drive gear ratio of 24. Each reading of these numbers is a named interpretation with its reasons "
        "(twr.interpretation); the study runs all of them."
    )


def _method(rep: Report, B: Bundle) -> None:
    st, sim = B.study, B.study["sim"]
    thr = st["thresholds"]
    rep.heading("2 Method")
    rep.paragraph(
        "<b>Models.</b> The equations of motion are derived from the Lagrangian of body, wheel section and RW "
        "(module twr.dynamics): no-slip with the rolling constraint x = r phi (Eqs. 4-6), slip-inclusive with "
        "the traction F = mu(v_r) N at the contact (Eqs. 7-10), and omega_dot = T_R / I_R (Eq. 11). The tests check "
        "them against an independent SymPy Euler-Lagrange derivation, energy conservation without input or losses, "
        "the power balance, conservation of horizontal momentum on frictionless ground, the no-slip limit of very "
        "stiff traction, and dimensional scaling."
    )
    rep.paragraph(
        "<b>Controllers.</b> Each LQR (python-control) acts on the paper's state vector: the baseline on "
        "[int(x_dot - v_ref), x_dot, theta, theta_dot] designed on the no-slip linearisation (v_ref = 0); the "
        "low-friction controller on [int(phi_dot - x_dot/r), theta, theta_dot, phi_dot] designed at mu = 0; the RW "
        "controller adds omega and the RW current. The integrals are exact functions of the plant state from rest, so "
        "each controller is a constant gain on the plant state. Weights come from a seeded search for the shortest "
        "simulated settling time (Appendix D)."
        + (
            " Beyond the paper: " + and_list([label(e) for e in B.spec["extras"]]) + ", run in the same harness; the "
            "claims concern the paper's three only."
            if B.spec["extras"]
            else ""
        )
    )
    samp = st["sampling_check"]
    rep.paragraph(
        f"<b>Simulation.</b> The controller is sampled at {sim['control_rate_hz']:g} Hz with a zero-order hold; "
        "demanded currents are saturated at Table 1's limits. The plant is integrated by CasADi's RK4 with "
        f"{sim['substeps']} steps per sample (step {1e3 * sim['dt_s'] / sim['substeps']:.3g} ms). A run stops as a "
        "fall "
        f"when |theta| exceeds {sim['fall_angle_deg']:g} deg; runs last {sim['duration_s']:g} s. A run <i>recovers</i> "
        "if it does not fall and ends within 1 deg of upright. Metrics: overshoot (largest excursion past zero, % of "
        "the initial tilt), settling time (2 % and 5 % of the initial tilt), final tilt, peak output torques."
        + (
            f" Sampled {samp[0]['rate_hz'] / sim['control_rate_hz']:g} times faster, the main reading's tilt responses "
            f"change by at most {max(c['max_abs_tilt_diff_deg'] for c in samp):.2g} deg"
            + ("" if all(c["same_outcome"] for c in samp) else " and some outcomes change")
            + "."
            if samp
            else ""
        )
    )
    lh = st.get("long_horizon_s")
    rep.paragraph(
        "<b>Two plant models.</b> Every case runs under the paper's model (two-sided contact: the normal force N may "
        "go negative and no-slip ground supplies any friction; the demanded current is always delivered) and under a "
        "physical one (the unilateral Coulomb contact of twr.contact: stick while |F| <= mu_max N with mu_max = 1 on "
        "the no-slip floor, slide otherwise, flight when N would be negative, plastic landing; and the reading's "
        "back-EMF, which caps the wheel speed relative to the body at its no-load speed). Every run is checked "
        "against the reading's limits: N > 0, |F|/N <= 1 on no-slip ground, wheel speed within the no-load speed. "
        "A run that leaves them is outside its model's validity: it is marked (grey in the tables, faded in the "
        "figures) and never counted as a recovery; a claim that needs it is not evaluated under that model."
        + (f" Outcomes (recovers, falls) are judged over {lh:g} s, long enough to show a slow instability; the "
           f"{sim['duration_s']:g} s verdict is kept beside it." if lh else "")
    )
    rep.paragraph(
        "<b>Claims.</b> Each claim of the paper is a function of the saved run records with a status: "
        "<i>holds</i> or <i>fails</i> (an independent test), <i>not evaluated</i> (a precondition of the claim's words "
        "fails, e.g. an overshoot is asked of a run that fell), or <i>calibrated</i> (true by construction: the "
        "reading "
        "was chosen to make it so). 'Stable' and 'unstable' are tested by the closed loop's eigenvalues linearised at "
        "each surface's traction slope (twr.robust.eigen), separately from recovery from the initial tilt. Vague "
        f"words get thresholds: 'significant overshoot' at least {thr['significant_overshoot_pct']:g} % of the initial "
        f"tilt; 'about 30 N m' within {100 * thr['rw_torque_tolerance']:g} %; a current is 'limited' at "
        f"{100 * thr['saturation_fraction']:.1f} % of its limit within the first {thr['early_window_s']:g} s, and the "
        "limit must be released while the robot recovers; the baseline's 'error in tilt angle at the completion' must "
        f"exceed the others' by {thr.get('visible_tilt_error_pct', 1.0):g} % of the initial tilt and decay over the "
        f"long horizon; a loop is stable if max Re(eig) < -{thr['linear_stability_tol_per_s']:g} 1/s. A difference "
        "of settling times within the metric's resolution (two samples, or the change of the difference between "
        "the 2 % and 5 % bands if larger) is not evaluated, not a pass. Every threshold or comparison verdict shows "
        "its margin."
    )
    rep.paragraph("<b>Choice of the main reading.</b> " + st["criterion"]["criterion"])


ROBOT_LABELS = {
    "m_P": "m_P (kg)",
    "I_P": "I_P (kg m^2)",
    "c_P": "c_P (m)",
    "m_W": "m_W (kg)",
    "I_W": "I_W (kg m^2)",
    "r": "r (m)",
    "K_tM": "K_t,M (N m/A)",
    "K_fM": "K_f,M (N m s/rad)",
    "i_max_M": "drive current limit (A)",
    "I_R": "I_R (kg m^2)",
    "K_tR": "K_t,R (N m/A)",
    "K_fR": "K_f,R (N m s/rad)",
    "i_max_R": "RW current limit (A)",
    "g": "g (m/s^2, not in Table 1)",
}


def _robot_table(rep: Report, B: Bundle) -> None:
    """The study's robot (Table 1 unless the study overrides it; overrides marked)."""
    robot = B.spec["robot"]
    table1 = B.study.get("table1", robot)
    items = [(ROBOT_LABELS.get(k, k), v, v != table1.get(k)) for k, v in robot.items()]
    rows = []
    for i in range(0, len(items), 2):
        row: list[str] = []
        for lab, v, changed in items[i : i + 2]:
            row += [lab, f"<b>{v:g}</b><super>a</super>" if changed else f"{v:g}"]
        rows.append(row + [""] * (4 - len(row)))
    overrides = [k for k, v in robot.items() if v != table1.get(k)]
    rep.table(
        ["symbol", "value", "symbol", "value"],
        rows,
        "The robot of this study: Table 1 of the paper"
        + (f", with <super>a</super> the study's overrides ({and_list(overrides)})." if overrides else ", as printed."),
        col_widths=[1.6, 1.0, 1.6, 1.0],
    )


def _readings_table(rep: Report, B: Bundle) -> None:
    st = B.study
    keys = [
        "drive_gear_ratio",
        "rw_gear_ratio",
        "n_drive_motors",
        "friction_speed",
        "wheel_values_per_wheel",
        "gear_friction_scale",
        "drive_friction_per_motor",
    ]
    rows = []
    for k in keys:
        row = [k.replace("_", " ")]
        for n in B.interps:
            r = st["readings"][n]
            row.append(f"<b>{r['choices'][k]}</b>: {r['rationale'].get(k, '')}")
        rows.append(row)
    budgets = st["budgets"]
    bkeys = list(dict.fromkeys(k for n in B.interps for k in budgets[n]))
    for k in bkeys:
        lab = BUDGET_LABELS.get(k, k.replace("_", " ")).format(tilt=B.tilt)
        rows.append([lab] + [num(budgets[n].get(k), 3 if k.endswith("Nms") else 2) for n in B.interps])
    per = st["criterion"]["readings"]
    rows.append(
        ["consistent with the text<super>a</super>"]
        + [("yes" if per[n]["consistent_with_text"] else "no") + f": {per[n]['consistency']}" for n in B.interps]
    )
    rep.table(
        ["choice"] + B.interps,
        rows,
        "Named readings of Table 1's actuator numbers, their reasons and the torque and impulse budgets they give "
        "(necessary conditions from the linearised physics). <super>a</super> The criterion's first "
        "condition (Sec. 2).",
        col_widths=[1.6] + [2.4] * len(B.interps),
    )


def _criterion_table(rep: Report, B: Bundle) -> None:
    crit = B.study["criterion"]
    rows, hl = [], {}
    for i, n in enumerate(B.interps):
        r = crit["readings"][n]
        tot = r["n_outcomes"]
        rows.append(
            [
                f"<b>{n}</b>" + (" (main)" if n == B.main else ""),
                "yes" if r["consistent_with_text"] else "no",
                f"{r['n_outcomes_both']} of {tot}",
                f"{r['n_outcomes_physical']} of {tot}",
                f"{r['n_outcomes_paper']} of {tot}",
                f"{r['n_orderings_both']} of {len(crit['ordering_claims'])}",
                f"{r['n_overshoot_both']} of {len(crit['overshoot_claims'])}",
                "yes" if r["valid_and_reproducing"] else "no",
            ]
        )
        if n == B.main:
            hl[(i, 0)] = STATUS_COLOUR["calibrated"]
    rep.table(
        ["reading", "consistent with the text", "outcomes under both models", "under the physical model",
         "under the paper's (valid runs)", "orderings under both", "overshoot words under both",
         "valid and reproducing"],
        rows,
        "The criterion (Sec. 2), evaluated on the runs and the claims grid: the score's parts in the order they are "
        "compared. An outcome counts under a model only if its run there is physically valid. The chosen reading is "
        "highlighted; its outcome claims are marked calibrated in the claims table.",
        col_widths=[1.5, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
        highlight=hl,
    )
    rep.paragraph(
        f"The criterion chooses <b>{B.main}</b>"
        + (
            " among the readings consistent with the text (" + and_list(crit["candidates"]) + ")"
            if crit["candidates"]
            else " although no reading is consistent with the text"
        )
        + ". "
        + crit["why"]
        + (" " if crit["valid_reproducing_readings"] else
           " No textual reading is both physically valid and reproducing, so the stated score decides. ")
        + "Its outcome claims are calibrated under it, not tested; the independent tests of the paper are the "
        "remaining claims: " + and_list([c["id"] for c in B.claims_of(B.main) if c["status"] != "calibrated"]) + "."
    )
    ref = B.study.get("reference_plant")
    if ref:
        rep.paragraph("<b>The other studies' plant.</b> " + ref["why"])


def _outcome_grid(rep: Report, B: Bundle) -> None:
    ctrls = [c for c in B.controllers if any(B.rec(n, c, s) for n in B.interps for s in B.surfaces)]
    rows: list[list[str]] = []
    hl: dict[tuple[int, int], str] = {}
    expected = {("baseline", "frictionless"): False}
    effects = {(e["interpretation"], e["controller"], e["surface"]): e for e in B.study.get("model_comparison", [])}
    for n in B.interps:
        for c in (c for c in ctrls if any(B.rec(n, c, s) for s in B.surfaces)):
            row = [f"<b>{n}</b>" + (" (main)" if n == B.main else ""), label(c)]
            for j, s in enumerate(B.surfaces):
                r = B.rec(n, c, s)
                if r is None:
                    row.append("-")
                    continue
                lin = r.get("linearly_stable")
                lin_txt = "" if lin is None else ("; linear: stable" if lin else "; linear: <b>unstable</b>")
                paper = (
                    ""
                    if c not in ("baseline", "low_friction", "reaction_wheel") or s not in FIG_NO
                    else (" (paper: " + ("falls" if expected.get((c, s), True) is False else "recovers") + ")")
                )
                q = B.rec(n, c, s, "physical")
                e = effects.get((n, c, s))
                phys = ""
                if q is not None:
                    phys = "<br/><font size=6>physical: " + _mark(q) + _long_mark(q)
                    if q.get("flight_time_s"):
                        phys += f"; airborne {1e3 * q['flight_time_s']:.0f} ms"
                    phys += (f" ({EFFECT_TEXT[e['effect']]})" if e is not None and e["effect"] != "valid" else "")
                    phys += "</font>"
                row.append(_mark(r) + _long_mark(r) + lin_txt + f"<font size=6>{paper}</font>" + phys)
                hl[(len(rows), j + 2)] = _outcome_colour(r)
            rows.append(row)
    lh = B.study.get("long_horizon_s")
    rep.table(
        ["reading", "controller"] + [surface_label(s) for s in B.surfaces],
        rows,
        f"Outcome from rest at {B.tilt}, for every controller, surface and reading, under the paper's model: "
        "recovered (green; settling time t_s to 2 %), fell (red; time of the fall) or outside the model's validity "
        "(grey: lift-off, friction beyond the floor's or wheel speed beyond the no-load speed, with the first time "
        "of each; not a result, whatever the tilt does)"
        + (f", and what happens by {lh:g} s if it differs" if lh else "")
        + "; the closed loop's linear stability at the surface's traction slope; below, the same case under the "
        "physical model (unilateral contact, back-EMF) and whether a violation of the paper's model changes the "
        "outcome. In brackets: the outcome the paper reports (Figs. 5-9).",
        col_widths=[1.3, 1.2] + [2.4] * len(B.surfaces),
        highlight=hl,
    )


def _validity_table(rep: Report, B: Bundle) -> None:
    """Per reading: what its runs need of the ground and motor (paper's model), and the outcomes under the physical."""
    val = {r["interpretation"]: r for r in B.study.get("validity", {}).get("paper", [])}
    if not val:
        return
    per = B.study["criterion"]["readings"]
    rows, hl = [], {}
    for n in B.interps:
        v = val.get(n)
        if v is None:
            continue
        w0 = v["no_load_wheel_speed_rad_s"]
        flights = [r for r in B.physical if r["interpretation"] == n and (r.get("flight_time_s") or 0) > 0]
        rows.append([
            f"<b>{n}</b>" + (" (main)" if n == B.main else ""),
            f"{v['min_normal_force_N']:.0f}",
            num(v["max_friction_utilisation_no_slip"], 2),
            f"{v['max_relative_wheel_speed_rad_s']:.1f} / " + (f"{w0:.3g}" if w0 is not None else "-"),
            f"{v['n_physically_valid']} of {v['n_runs']}",
            f"{per[n]['n_outcomes_physical']} of {per[n]['n_outcomes']}",
            str(len(flights)),
        ])
        if v["n_physically_valid"] < v["n_runs"]:
            hl[(len(rows) - 1, 4)] = INVALID_COLOUR
    rep.table(
        ["reading", "smallest N (N)", "largest |F|/N needed on no-slip", "largest wheel speed relative to the body / "
         "no-load speed (rad/s)", "physically valid runs (paper's model)", "Fig. 5-9 outcomes under the physical "
         "model", "physical runs with flight"],
        rows,
        "What each reading's runs need of the ground and the motor under the paper's model (study.json 'validity'), "
        "against N > 0, |F|/N <= 1 on the no-slip floor and the reading's back-EMF no-load speed; and what the "
        "physical model, which enforces them, makes of the reported outcomes.",
        col_widths=[1.5, 0.9, 1.1, 1.5, 1.1, 1.1, 0.9],
        highlight=hl,
    )


def _claims_table(rep: Report, B: Bundle) -> None:
    ids = list(dict.fromkeys(c["id"] for c in B.claims if not c["id"].startswith("s5-")))
    by = {(c["id"], c["interpretation"]): c for c in B.claims}
    rows, hl = [], {}
    for i, cid in enumerate(ids):
        first = next(c for c in B.claims if c["id"] == cid)
        row = [f"<font size=6.5><b>{cid}</b></font><br/>{first['text']} <i>({first['source']})</i>"]
        for j, n in enumerate(B.interps):
            c = by.get((cid, n))
            if c is None:
                row.append("-")
                continue
            detail = _margin_text(c) or c["evidence"]
            if c["status"] == "calibrated" and c.get("calibrated_by"):
                detail = f"calibrated: {c['calibrated_by']}. " + detail
            if c.get("run_length_status") not in (None, c["status"]):
                detail += f" [over {c['run_length_s']:g} s: {STATUS_TEXT[c['run_length_status']]}]"
            q = B.claim(cid, n, "physical")
            phys = "" if q is None else f"<br/>physical: <b>{STATUS_TEXT[q['status']]}</b>"
            row.append(f"<b>{STATUS_TEXT[c['status']]}</b><br/><font size=6>{detail}</font>{phys}")
            hl[(i, j + 1)] = STATUS_COLOUR[c["status"]]
        rows.append(row)
    rep.table(
        ["claim"] + B.interps,
        rows,
        "Claims of Secs. 3-4 and 6 under each reading (claims.json), under the paper's model: status and margins "
        "(signed, positive when the condition is met; a run that fell has no settling time); outcome claims over the "
        "long horizon, the run-length verdict in brackets where it differs; below, the status under the physical "
        "model. Yellow: calibrated, not a test.",
        col_widths=[2.6] + [2.0] * len(B.interps),
        highlight=hl,
    )


def _main_figures(rep: Report, B: Bundle) -> None:
    main = B.main
    surfaces = [s for s in ("no_slip", "ice", "frictionless") if s in B.surfaces]
    labels = {
        "ice": "ice, Eq. 2 (Sec. 2.3)",
        "magic_formula": "Magic Formula fitted to it (alternative)",
        "smooth_coulomb": "smoothed Coulomb with the same slope and limit (alternative)",
    }
    fr = B.study["friction"]
    rep.figure(
        fg.friction_curves(B.curves, labels),
        f"(paper Fig. 4) Friction curve of the ice-like surface. Slope at zero {fr['ice_slope_at_zero']:.3f} s/m, "
        f"peak mu = {fr['ice_peak_mu']:.4f} at v_r = {fr['ice_peak_v_r']:.3f} m/s, limit {fr['ice_mu_infinity']:.3f}. "
        "The dashed laws are selectable surfaces ('ice_magic_formula', 'ice_coulomb').",
        0.8,
    )
    base = [B.run(main, "baseline", s) for s in surfaces]
    if all(base):
        rep.figure(
            fg.tilt_comparison(base, f"Baseline on three surfaces ({main})", key="surface"),
            f"(paper Fig. 5) Baseline tilt response from {B.tilt} on each surface, {main} reading, paper's model; x: a "
            "fall." + fg.invalid_note(base),
            0.8,
        )
    for s in surfaces:
        rs = [r for r in (B.run(main, c, s) for c in B.controllers) if r is not None]
        if not rs:
            continue
        rep.figure(
            fg.tilt_comparison(rs, f"Controllers on the {surface_label(s)} surface ({main})"),
            f"(paper Fig. {FIG_NO.get(s, '-')}) Tilt responses from {B.tilt} on the {surface_label(s)} surface, "
            f"{main} reading, paper's model; lower panel: zoom with the 2 % and 5 % settling bands; x: a fall."
            + fg.invalid_note(rs)
            + _coincide_text(rs, "theta_deg", 0.05, "tilt responses"),
            0.8,
        )
        if s == "no_slip":
            early = B.study["thresholds"]["early_window_s"]
            limit = B.study["readings"][main]["plant"]
            tol = 1e-6 * float(limit["k_drive"]) * float(limit["i_max_drive"])
            rep.figure(
                fg.torques_no_slip(rs, early_s=early),
                f"(paper Fig. 7) Drive and RW output torques (Eq. 3, gear friction included) on no-slip, {main}; "
                f"right: the first 0.1 s, dotted line at {early:g} s." + fg.invalid_note(rs)
                + _coincide_text(rs, "T_M", tol, "drive torques (both at the current limit)", t_max=early)
                + _coincide_text(
                    [r for r in rs if r.controller != "reaction_wheel"],
                    "T_R",
                    1e-6,
                    "RW torques (gear friction only: they do not drive the RW)",
                ),
                0.85,
            )
    if "ice" in surfaces:
        rs = [r for r in (B.run(main, c, "ice") for c in B.controllers) if r is not None]
        rep.figure(
            fg.slip_on_ice(rs),
            f"Relative wheel velocity and traction coefficient on the ice-like surface "
            f"(first 3 s), {main}." + fg.invalid_note(rs) + _coincide_text(rs, "v_r", 1e-3, "slip velocities"),
            0.75,
        )
    pairs = []
    for s in surfaces:
        for c in ("baseline", "low_friction", "reaction_wheel"):
            a, b = B.run(main, c, s), B.physical_run(main, c, s)
            if a is not None and b is not None:
                pairs.append((a, b))
    if pairs:
        effects = [e for e in B.study.get("model_comparison", []) if e["interpretation"] == main]
        n = {k: sum(1 for e in effects if e["effect"] == k) for k in ("valid", "unchanged", "changed")}
        changed = [f"{label(e['controller'])} on {surface_label(e['surface'])} ({e['paper_outcome']} under the "
                   f"paper's model, {e['physical_outcome']} under the physical one)"
                   for e in effects if e["effect"] == "changed"]
        rep.figure(
            fg.model_comparison_figure(pairs, f"The paper's model and the physical one ({main}), first 1.5 s"),
            f"The {main} reading's runs under the paper's model (solid) and the physical one (dashed: unilateral "
            f"Coulomb contact, back-EMF). Of its {len(effects)} cases, {n['valid']} are valid under the paper's "
            f"model, {n['unchanged']} leave its validity without changing the outcome and {n['changed']} leave it "
            "and change the outcome" + (": " + and_list(changed) if changed else "") + "." + fg.invalid_note(
                [a for a, _ in pairs]),
            0.95,
        )


def _metrics_table(rep: Report, B: Bundle, interp: str) -> None:
    rows, hl = [], {}
    notes = False
    for i, r in enumerate(x for x in B.metrics if x["interpretation"] == interp):
        rw_note = r["controller"] not in ("reaction_wheel", "robust") and r["peak_rw_torque_Nm"] > 0
        notes |= rw_note
        rows.append(
            [
                label(r["controller"]),
                surface_label(r["surface"]),
                _mark(r),
                num(r["overshoot_pct"], 1),
                num(r["settling_time_s"], missing=NOT_SETTLED),
                num(r["settling_time_5pct_s"], missing=NOT_SETTLED),
                num(r["final_tilt_deg"], 3),
                num(r["peak_drive_torque_Nm"], 1),
                num(r["peak_rw_torque_Nm"], 2) + ("<super>b</super>" if rw_note else ""),
                num(r.get("linear_abscissa_per_s"), 3),
            ]
        )
        hl[(i, 2)] = _outcome_colour(r)
    invalid = any(r.get("physically_valid") is False for r in B.metrics if r["interpretation"] == interp)
    rep.table(
        [
            "controller",
            "surface",
            "outcome",
            "overshoot (%)",
            "t_s 2 % (s)",
            "t_s 5 % (s)",
            "final tilt (deg)",
            "peak |T_M| (N m)",
            "peak |T_R| (N m)",
            "max Re(eig)<super>a</super> (1/s)",
        ],
        rows,
        f"Tilt response from {B.tilt}, {interp} reading, paper's model. <super>a</super> Spectral abscissa of the "
        "closed loop linearised at the surface's traction slope (negative: stable)."
        + (" Grey: the run leaves the model's validity (first time of each violation): its numbers are no result."
           if invalid else "")
        + (
            " <super>b</super> Controllers that do not use the RW still see its gear-friction torque (the RW "
            "spins with the body), so their |T_R| is small but not zero."
            if notes
            else ""
        ),
        col_widths=[1.2, 1.1, 1.4, 0.8, 0.7, 0.7, 0.8, 0.8, 0.8, 0.9],
        highlight=hl,
    )


def _frontier_part(rep: Report, B: Bundle) -> None:
    if not B.frontier:
        return
    K_fM = float(B.spec["robot"]["K_fM"])
    readings = {}
    for n in B.interps:
        pl = B.study["readings"][n]["plant"]
        readings[n] = (float(pl["k_drive"]) * float(pl["i_max_drive"]), float(pl["b_drive"]) / (2 * K_fM))
    methods = sorted({r["method"] for r in B.frontier})
    rep.figure(
        fg.recoverability_map(B.frontier, readings, abs(B.spec["initial_tilt_deg"])),
        f"Recoverability map. Shading: the largest tilt from rest from which some admissible input recovers "
        f"(the any-input frontier); red line: {B.tilt}. Stars: the named readings at their peak drive torque and "
        "drive gear friction (as a multiple of two drive trains of Table 1's K_f,M). Markers: where each "
        f"controller recovers from {B.tilt} (filled) or not (open). Methods in frontier.json: {and_list(methods)}.",
        1.0,
    )
    method = fg.frontier_method(B.frontier)
    grid = [r for r in B.frontier if r.get("interpretation") is None]
    above = [r for r in grid if fg.is_controller(r) and r["max_recovered_tilt_deg"] is not None]
    anyin = {
        (r["peak_drive_torque_Nm"], r["gear_friction_scale"], r["surface"], r["actuators"]): r
        for r in grid
        if r["controller"] == "any_input" and r["method"] == method
    }
    worst = None
    for r in above:
        a = anyin.get((r["peak_drive_torque_Nm"], r["gear_friction_scale"], r["surface"], r["actuators"]))
        if a is not None and a["max_recovered_tilt_deg"] is not None:
            d = r["max_recovered_tilt_deg"] - a["max_recovered_tilt_deg"]
            worst = d if worst is None else max(worst, d)
    if worst is not None:
        rep.paragraph(
            f"Over the {len(above)} controller points of the map, the largest excess of a controller's "
            f"recovered tilt over the any-input frontier at the same point is {worst:+.2f} deg "
            "(a controller cannot exceed the frontier; a positive value is within the bisection tolerance "
            "or a frontier that is too low)."
        )
    _frontier_methods_table(rep, B)


def _frontier_methods_table(rep: Report, B: Bundle) -> None:
    """Any-input frontier by method at Table 1's gear friction (scale 1), and each named reading's own points."""
    rows = []
    methods = sorted({r["method"] for r in B.frontier if not fg.is_controller(r)})
    keys = sorted(
        {
            (r["surface"], r["actuators"], r["peak_drive_torque_Nm"])
            for r in B.frontier
            if not fg.is_controller(r) and r.get("interpretation") is None and r["gear_friction_scale"] == 1
        }
    )
    val = {
        (r["surface"], r["actuators"], r["peak_drive_torque_Nm"], r["method"]): r["max_recovered_tilt_deg"]
        for r in B.frontier
        if not fg.is_controller(r) and r.get("interpretation") is None and r["gear_friction_scale"] == 1
    }
    for s, act, T in keys:
        rows.append([surface_label(s), act, f"{T:g}"] + [num(val.get((s, act, T, m)), 2, missing="-") for m in methods])
    if rows:
        rep.table(
            ["surface", "actuators", "peak drive torque (N m)"] + [m.replace("_", " ") for m in methods],
            rows,
            "Largest recoverable tilt (deg) by any admissible input at Table 1's gear friction (scale 1), by "
            "method (frontier.json): optimal control on the model, the linear unstable-mode impulse bound, and "
            "constant maximum current. '-': not computed at that point.",
            col_widths=[1.2, 1.0, 1.2] + [1.4] * len(methods),
        )
    _frontier_ordering(rep, B)
    named = [r for r in B.frontier if r.get("interpretation") is not None]
    if named:
        cols = sorted(
            {(r["controller"], r["method"]) for r in named}, key=lambda k: (fg.is_controller({"controller": k[0]}), k)
        )
        cell = {
            (r["interpretation"], r["surface"], r["actuators"], r["controller"], r["method"]): r[
                "max_recovered_tilt_deg"
            ]
            for r in named
        }
        keys = sorted({(r["interpretation"], r["surface"], r["actuators"]) for r in named})
        rows = [
            [n, surface_label(s_), act] + [num(cell.get((n, s_, act, c, m)), 2, missing="-") for c, m in cols]
            for n, s_, act in keys
        ]
        heads = [(label(c) if fg.is_controller({"controller": c}) else c.replace("_", " ")) for c, _m in cols]
        rep.table(
            ["reading", "surface", "actuators"] + heads,
            rows,
            "Largest recovered tilt (deg) of each named reading on its own plant (frontier.json records with a "
            "interpretation): the any-input frontier and its cross-checks, and each controller. '-': not computed.",
            col_widths=[1.2, 1.1, 0.9] + [1.0] * len(cols),
        )


def _frontier_ordering(rep: Report, B: Bundle) -> None:
    """How the two cross-checks compare with the optimal-control frontier, and why they differ (study's reasons)."""
    val: dict[tuple, dict[str, float]] = {}
    for r in B.frontier:
        if r.get("interpretation") is None and not fg.is_controller(r) and r["max_recovered_tilt_deg"] is not None:
            key = (r["surface"], r["actuators"], r["peak_drive_torque_Nm"], r["gear_friction_scale"])
            val.setdefault(key, {})[r["controller"]] = r["max_recovered_tilt_deg"]
    full = {k: v for k, v in val.items() if {"any_input", "linear_bound", "constant_max_current"} <= set(v)}
    if full:
        tol = 0.05
        n_cc = sum(1 for v in full.values() if v["constant_max_current"] > v["any_input"] + tol)
        n_lb = sum(1 for v in full.values() if v["linear_bound"] < v["any_input"] - tol)
        rep.paragraph(
            f"<b>Cross-checks.</b> Over the {len(full)} grid points with all three values (tolerance {tol:g} deg), "
            f"constant maximum current exceeds the optimal-control frontier at {n_cc} and the linear unstable-mode "
            f"bound lies below it at {n_lb}. The three do not answer the same question (constant current need not "
            "stop the robot; the linear bound uses the linearised body and traction), so they are cross-checks, not "
            "bounds; the table below gives the study's reason at each point where they differ by more than 5 %."
        )
    dis = B.study.get("frontier_disagreements") or []
    if dis:
        rows = [
            [
                surface_label(d["surface"]),
                d["actuators"],
                d.get("interpretation") or "grid",
                f"{d['peak_drive_torque_Nm']:g}",
                f"{d['gear_friction_scale']:g}",
                d["controller"].replace("_", " "),
                num(d["value_deg"], 2),
                num(d["any_input_deg"], 2),
                d["reason"],
            ]
            for d in dis
        ]
        rep.table(
            [
                "surface",
                "actuators",
                "reading",
                "T (N m)",
                "friction scale",
                "check",
                "value (deg)",
                "frontier (deg)",
                "why they differ (study.reproduce_paper.frontier.disagreements)",
            ],
            rows,
            f"Where a cross-check or the bisection differs from the optimal-control frontier by more than 5 % "
            f"({len(dis)} points).",
            col_widths=[1.0, 0.8, 0.9, 0.6, 0.6, 1.1, 0.7, 0.7, 3.2],
        )


def _discussion(rep: Report, B: Bundle) -> None:
    rep.heading("4 Discussion")
    main = B.main
    mine = B.claims_of(main)
    fails = [c for c in mine if c["status"] == "fails"]
    ne = [c for c in mine if c["status"] == "not_evaluated"]
    if fails:
        rep.paragraph(
            f"<b>What fails under {main}.</b> "
            + " ".join(f"{c['id']}: {_margin_text(c) or c['evidence']}." for c in fails)
        )
    stable_falls = [
        r for r in B.metrics
        if r["interpretation"] == main and r.get("linearly_stable") and not r["recovered"]
        and r.get("physically_valid") is not False
    ]
    if stable_falls:
        tilt = abs(B.spec["initial_tilt_deg"])

        def why(r: Mapping[str, Any]) -> str:
            act = "drive+rw" if r["controller"] in ("reaction_wheel", "robust") else "drive"
            f = [
                x
                for x in (B.frontier or [])
                if x.get("interpretation") == main
                and x["surface"] == r["surface"]
                and x["actuators"] == act
                and x["controller"] == "any_input"
                and x["max_recovered_tilt_deg"] is not None
            ]
            if not f:
                return ""
            v = f[0]["max_recovered_tilt_deg"]
            return (
                f"; no admissible input recovers either (any-input frontier {v:.2f} deg)"
                if v < tilt
                else f"; some admissible input does (any-input frontier {v:.2f} deg), so the controller is the limit"
            )

        rep.paragraph(
            f"<b>Stable, yet it falls ({main}).</b> "
            + and_list(
                [
                    f"{label(r['controller'])} on {surface_label(r['surface'])} (max Re(eig) "
                    f"{r['linear_abscissa_per_s']:.3g} 1/s, {_mark(r)}{why(r)})"
                    for r in stable_falls
                ]
            )
            + f": linear stability at the surface's traction slope does not imply recovery from {B.tilt}."
        )
    if ne:
        rep.paragraph(
            f"<b>What cannot be tested under {main}.</b> "
            + " ".join(f"{c['id']}: {c['evidence'].removeprefix('not evaluated: ')}." for c in ne)
        )
    per = B.study["criterion"]["readings"]
    sens = [n for n in B.interps if not per[n]["consistent_with_text"]]
    for n in sens:
        changed = []
        for c in B.controllers:
            for s in B.surfaces:
                a, b = B.rec(main, c, s), B.rec(n, c, s)
                if a is not None and b is not None and a["recovered"] != b["recovered"]:
                    changed.append(f"{label(c)} on {surface_label(s)} ({'recovers' if b['recovered'] else 'falls'})")
        choices = B.study["readings"][n]["choices"]
        rep.paragraph(
            f"<b>Sensitivity case {n}</b> (gear-friction scale {choices['gear_friction_scale']:g}): relative "
            f"to {main}, the outcomes that change are {and_list(changed)}."
        )
    b = B.study["budgets"].get(main, {})
    if "frictionless_static_torque_Nm" in b and "max_drive_torque_Nm" in b:
        rep.paragraph(
            f"<b>Torque margin on frictionless ground ({main}).</b> The drive's peak "
            f"{b['max_drive_torque_Nm']:.1f} N m against a g sin({B.tilt}) = "
            f"{b['frictionless_static_torque_Nm']:.1f} N m: a margin of "
            f"{b['max_drive_torque_Nm'] - b['frictionless_static_torque_Nm']:+.1f} N m."
        )


def _conclusions(rep: Report, B: Bundle) -> None:
    rep.heading("5 Conclusions")
    crit = B.study["criterion"]
    main = B.main
    mine = B.claims_of(main)
    held = [c["id"] for c in mine if c["status"] == "holds"]
    failed = [c["id"] for c in mine if c["status"] == "fails"]
    pm = crit["readings"][main]
    items = [
        f"The main reading, computed by the criterion, is <b>{main}</b>. {crit['why']}",
        f"Independent claims that hold under {main} (paper's model): {and_list(held)}.",
        f"Independent claims that fail under {main} (paper's model): {and_list(failed)}.",
        f"Under the physical model {main} matches {pm['n_outcomes_physical']} of {pm['n_outcomes']} reported "
        "outcomes.",
    ]
    changes = [c for c in B.study.get("verdict_changes", []) if c["interpretation"] == main]
    if changes:
        items.append(f"Claims whose verdict under {main} changes from the paper's model to the physical one: "
                     + and_list([f"{c['id']} ({STATUS_TEXT[c['paper']]} to {STATUS_TEXT[c['physical']]})"
                             for c in changes]) + ".")
    for n in B.interps:
        if n != main:
            items.append(
                f"Under {n}: "
                + ", ".join(
                    f"{sum(1 for c in B.claims_of(n) if c['status'] == s)} {STATUS_TEXT[s]}" for s in STATUS_TEXT
                )
                + "."
            )
    rep.bullets(items)


def _appendix(rep: Report, B: Bundle) -> None:
    st = B.study
    rep.heading("Appendix A: typographical errors in the printed equations")
    rows = []
    for e in st["errata"]:
        check = "-"
        if e.get("checked"):
            check = (
                f"printed form off by up to {100 * e['max_relative_discrepancy']:.0f} %; dimensionally consistent: "
                f"printed {'yes' if e['printed_dimensionally_consistent'] else 'NO'}, corrected "
                f"{'yes' if e['corrected_dimensionally_consistent'] else 'NO'}"
            )
        rows.append([f"<b>{e['location']}</b>", e["printed"], e["corrected"], e["reason"], check])
    rep.table(
        ["where", "printed", "corrected", "why", "numerical check"],
        rows,
        "Errata. Each printed form is coded as printed and compared with the derived model at "
        "random states; the dimensional check scales mass, length and time.",
        col_widths=[1.1, 2.0, 2.0, 2.2, 1.4],
    )

    rep.heading("Appendix B: numerical checks")
    ic = st["integrator_check"]
    if ic:
        rows = [
            [
                label(c["controller"]),
                surface_label(c["surface"]),
                num(c["compared_over_s"], 1),
                f"{c['max_abs_tilt_diff_deg']:.1e}",
                f"{c['max_abs_state_diff']:.1e}",
                f"{c['max_abs_state_diff_2x']:.1e}",
                num(c["observed_order"], 1, missing="n/a (at round-off)"),
                "yes" if c["same_outcome"] else "NO",
            ]
            for c in ic
        ]
        rep.table(
            [
                "controller",
                "surface",
                "compared over (s)",
                "max |d theta| (deg)",
                "max |d z| (SI)",
                "max |d z|, 2x steps",
                "observed order",
                "same outcome",
            ],
            rows,
            f"RK4 with {ic[0]['substeps']} steps per sample against the same RK4 with "
            f"{ic[0]['reference_substeps']} (the reference), {B.main} reading; the observed order is "
            "log2 of the ratio of the errors at 1x and 2x the steps (4 expected for RK4 above round-off)."
            + (" Quick build: shortened horizon." if st["quick"] else ""),
            col_widths=[1.2, 1.2, 0.9, 1.0, 1.0, 1.0, 0.8, 0.8],
        )
    sc = st["sampling_check"]
    if sc:
        rows = [
            [
                label(c["controller"]),
                surface_label(c["surface"]),
                f"{c['rate_hz']:g}",
                f"{c['max_abs_tilt_diff_deg']:.2g}",
                "yes" if c["same_outcome"] else "NO",
            ]
            for c in sc
        ]
        rep.table(
            ["controller", "surface", "fast rate (Hz)", "max |d theta| (deg)", "same outcome"],
            rows,
            f"The {B.main} runs with the controller sampled {sc[0]['rate_hz'] / st['sim']['control_rate_hz']:g} "
            f"times faster than the study's {st['sim']['control_rate_hz']:g} Hz.",
            col_widths=[1.4, 1.4, 1.0, 1.2, 1.0],
        )
    rep.heading("Appendix C: modelling choices and deviations from the paper")
    rep.bullets(_deviations(B))

    rep.heading("Appendix D: tuned weights and gains")
    rows = []
    for n in B.interps:
        for name, d in st["designs"][n].items():
            t = st["tuning"].get(n, {}).get(name, {})
            rows.append(
                [
                    n,
                    label(name),
                    ", ".join(d["state_names"]),
                    "q = "
                    + ", ".join(f"{v:.3g}" for v in d["q"])
                    + "<br/>r = "
                    + ", ".join(f"{v:.3g}" for v in d["r"]),
                    "<br/>".join("[" + ", ".join(f"{v:.3g}" for v in row) + "]" for row in d["K"]),
                    ", ".join(_pole(v) for v in d["poles"]),
                    f"{'+'.join(t.get('surfaces', []))}<br/>J = {num(t.get('cost'), 3)}{_tuning_validity(t)}",
                ]
            )
    rep.table(
        ["reading", "controller", "state", "weights", "LQR gain K (u = -K x)", "design poles", "tuned on"],
        rows,
        "LQR weights (twr/data/tuned_weights.json), gains and poles of the design model. 'tuned on': the surfaces "
        "of the weight search, its cost, whether the tuned loop is physically valid on each (contact, the floor's "
        "friction, the motor's no-load speed) and the weights at an edge of the search box (binding: the cost "
        "falls beyond it, so the box, not the objective, set that weight).",
        col_widths=[1.2, 1.25, 1.3, 1.4, 1.9, 1.7, 1.0],
    )


def _tuning_validity(t: Mapping[str, Any]) -> str:
    """The tuning record's validity and box edges, as lines of the 'tuned on' cell (nothing for an older record)."""
    if "valid_on" not in t:
        return ""
    bad = [surface_label(s) for s, ok in t["valid_on"].items() if not ok]
    out = "<br/>valid on every surface" if not bad else "<br/>INVALID on " + ", ".join(bad)
    edges = t.get("edges", [])
    if edges:
        out += "<br/>at box edge: " + ", ".join(
            f"{e['name']} ({e['edge']}{', binding' if e['binding'] else ''})" for e in edges)
    return out


def _pole(v: Any) -> str:
    if isinstance(v, list):
        re, im = v
        return f"{re:.3g}{'' if abs(im) < 1e-9 else f'{im:+.3g}j'}"
    return f"{float(v):.3g}"


def _deviations(B: Bundle) -> list[str]:
    st = B.study
    out = [
        "<b>Gear friction at the output.</b> K_f is applied to the output speed (Eq. 3 multiplies it by the wheel "
        "speed), so a gear ratio scales only the torque constant. Rotor inertias reflected through the gears are not "
        "modelled (not given).",
        "<b>Idle RW in the design model.</b> The baseline and low-friction controllers do not use the RW; in their "
        "design models its friction torque on the body is left out. The simulation keeps the RW and its friction.",
        "<b>Low-friction design model.</b> At mu = 0 the horizontal momentum is conserved; from rest it is zero, which "
        "closes the paper's 4-state vector (x_dot = -a theta_dot / m_T).",
        "<b>Ideal sensing, ideal current loop.</b> As in Secs. 2.1 and 2.4: full state measured without noise or "
        "delay; no current-loop delay.",
        "<b>Contact.</b> Single contact point, no rolling resistance. The paper's models are two-sided: the smallest "
        f"normal force over this study's runs of the paper's model is {st['min_normal_force_N']:.0f} N"
        + (" (negative: those runs lift off and are outside the model's validity)" if st["min_normal_force_N"] <= 0
           else " (the wheels stay on the ground)")
        + ". Every case also runs with the unilateral Coulomb contact and the reading's back-EMF (the physical "
        "model), where N >= 0 by construction"
        + (f" (smallest {st['min_normal_force_N_physical']:.0f} N)" if st.get("min_normal_force_N_physical")
           is not None else "") + ".",
        "<b>Horizon.</b> The paper states no run length; the runs last "
        f"{st['sim']['duration_s']:g} s and outcomes are judged over "
        f"{st.get('long_horizon_s') or st['sim']['duration_s']:g} s, so a slow instability counts as a fall.",
        "<b>Friction laws.</b> Eq. 2 is coded as sign(v) g(|v|), which differentiates correctly at v_r = 0.",
    ]
    for s in st["skipped"]:
        out.append(
            f"<b>{label(s['controller'])}</b> is not available under {s['interpretation']}: its design failed "
            f"({s['reason']})."
        )
    return out


def _provenance(rep: Report, B: Bundle) -> None:
    rep.heading("Provenance")
    prov = B.session["provenance"]
    sp = B.spec
    tm = B.session["timings_s"]
    lines = [
        f"git commit  {prov['git_commit']}",
        f"created     {prov['created_utc']} (UTC)",
        f"python      {prov['python']}",
        f"platform    {prov['platform']}",
    ]
    vers = [f"{k} {v}" for k, v in prov["versions"].items() if v]
    lines += ["versions    " + ", ".join(vers[i : i + 4]) for i in range(0, len(vers), 4)]
    lines += [
        f"study       {sp['name']}: {len(sp['interpretations'])} readings, "
        f"{len(sp['controllers']) + len(sp['extras'])} controllers, {len(sp['surfaces'])} surfaces",
        f"readings    {', '.join(sp['interpretations'])}",
        f"compute     {B.session['wall_s']:.1f} s wall" + (" (quick)" if st_quick(B) else ""),
    ]
    parts = [f"{k} {v:.1f} s" for k, v in tm.items()]
    lines += [("phases      " if i == 0 else " " * 12) + ", ".join(parts[i : i + 4]) for i in range(0, len(parts), 4)]
    lines += [
        f"data        {sp['output_name']}/: metrics.json, claims.json, study.json, session.json,",
        "            runs/*.npz, curves.npz"
        + (", section5/" if B.section5 is not None else "")
        + (", frontier.json" if B.frontier else ""),
    ]
    rep.code("\n".join(lines))


def st_quick(B: Bundle) -> bool:
    return bool(B.study["quick"])


# --------------------------------------------------------------------------- #
# the report                                                                   #
# --------------------------------------------------------------------------- #


def render(bundle_dir: str | Path) -> Report:
    """The reproduce_paper report of the bundle in ``bundle_dir`` (files only)."""
    B = Bundle(Path(bundle_dir))
    prov = B.session["provenance"]
    title = (
        "Jones and Stol (ACRA 2010) reproduced: readings of Table 1"
        + (", recoverability frontier" if B.frontier else "")
        + (", Section 5 rig" if B.section5 is not None else "")
    )
    if B.spec["name"] != "paper":
        title = f"Study '{B.spec['name']}': " + title
    rep = Report(
        title,
        f"twr-lowtraction, commit {prov['git_commit'][:12]}, {prov['created_utc']}"
        + (" - QUICK BUILD (CI): shortened checks and Section 5 runs" if st_quick(B) else ""),
    )
    _abstract(rep, B)
    _introduction(rep, B)
    _method(rep, B)
    rep.heading("3 Results")
    rep.heading("3.1 Readings of Table 1 and the choice of the main one", level=2)
    _robot_table(rep, B)
    _readings_table(rep, B)
    _criterion_table(rep, B)
    rep.heading("3.2 Who recovers where", level=2)
    _validity_table(rep, B)
    _outcome_grid(rep, B)
    if B.frontier:
        rep.heading("3.3 What any controller could do: the recoverability frontier", level=2)
        _frontier_part(rep, B)
    rep.heading(f"3.{4 if B.frontier else 3} The main reading ({B.main}), figure by figure", level=2)
    _main_figures(rep, B)
    _metrics_table(rep, B, B.main)
    rep.heading(f"3.{5 if B.frontier else 4} The claims", level=2)
    _claims_table(rep, B)
    others = [n for n in B.interps if n != B.main]
    if others:
        rep.heading(f"3.{6 if B.frontier else 5} The other readings", level=2)
        surfaces = [s for s in ("no_slip", "ice", "frictionless") if s in B.surfaces]
        for n in others:
            rep.figure(
                fg.tilt_grid([r for r in B.runs if r.interpretation == n], B.controllers, surfaces, f"{n} reading"),
                f"Tilt responses from {B.tilt} under the {n} reading, paper's model; x: a fall."
                + fg.invalid_note([r for r in B.runs if r.interpretation == n]),
                0.95,
            )
            _metrics_table(rep, B, n)
    if B.envelope is not None:  # the actuator envelope (reports.envelope draws it for both reports)
        rep.heading(f"3.{5 + bool(B.frontier) + bool(others)} Which actuators reproduce Figs. 5-9: the envelope",
                    level=2)
        add_envelope(rep, B.envelope, B.envelope_source, B.main)
    _discussion(rep, B)
    _conclusions(rep, B)
    if B.section5 is not None:
        rep.page_break()
        rep.heading("6 Section 5 replica: the test rig, 50 Hz control and sensor errors")
        add_section5(rep, B.section5, [c for c in B.claims if c["id"].startswith("s5-")])
        add_section5_comparison(rep, B.section5, B.section5_alternatives,
                                [c for c in B.claims if c["id"].startswith("s5-")])
    _appendix(rep, B)
    _provenance(rep, B)
    return rep
