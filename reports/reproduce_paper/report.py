"""The ``reproduce_paper`` PDF, rendered from its bundle alone, with the structure of a paper.

``render(bundle_dir)`` reads ``study.json``, ``metrics.json``, ``claims.json``, ``session.json``, ``runs/*.npz``,
``curves.npz`` and, when present, ``frontier.json``, ``envelope.json`` and ``section5/``; it imports nothing from
:mod:`study`.  The actuator envelope drawn is the envelope session's (``OUT/envelope/envelope.json``, next to
the bundle) when that is published, else the bundle's own coarse one.  Every sentence that states a result is
built from those files.

Page 1 holds the abstract (what was asked, how, the findings with their numbers, the main caveat); then
introduction, method, results, discussion (physical causes) and conclusion; the full tables (per-run metrics,
claim-by-claim identifiers and margins, the readings' choices, checks, weights, provenance, how to reproduce) are
appendices.  The renderer also attaches the main-result figure (the paper's three LQRs on the three surfaces
under the main reading) as ``main_result.png``, written beside the PDF by :meth:`Report.write`.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from reports.common.bundle import read_json, read_series, require_files
from reports.common.figures import Caption
from reports.common.pdf import Report
from reports.common.style import label, reading_label, surface_label, surface_linestyle
from reports.common.text import NOT_SETTLED, VIOLATION_TEXT, and_list, num, plain_words
from reports.envelope import add_envelope, find_envelope
from reports.reproduce_paper import figures as fg
from reports.reproduce_paper.section5 import (
    add_section5,
    add_section5_comparison,
    load_section5,
    load_section5_alternatives,
)

__all__ = ["render", "MAIN_RESULT_PNG"]

MAIN_RESULT_PNG = "main_result.png"
"""The main-result figure, written beside the PDF (about 1000 px wide)."""
MAIN_RESULT_DPI = 1000 / fg.MAIN_RESULT_WIDTH_IN

PAPER_LQRS = ("baseline", "low_friction", "reaction_wheel")
"""The paper's three controllers (Sec. 3); the claims concern these only."""
STATUS_TEXT = {"holds": "holds", "fails": "fails", "not_evaluated": "not evaluated", "calibrated": "calibrated"}
STATUS_COLOUR = {"holds": "#d8efd8", "fails": "#f6d5d5", "not_evaluated": "#e6e6e6", "calibrated": "#fff3c4"}
REC_COLOUR, FELL_COLOUR = "#d8efd8", "#f6d5d5"
INVALID_COLOUR = "#d9d9d9"  # a run outside its model's validity: greyed, never counted as a recovery
EFFECT_TEXT = {
    "valid": "the paper's model is valid here",
    "unchanged": "the paper's model is invalid here, but the outcome is the same",
    "changed": "the paper's model is invalid here, and the outcome changes",
}
VIOLATION_SHORT = {"lift_off": "lift-off", "friction": "friction beyond the floor's",
                   "wheel_speed": "wheel speed beyond the no-load speed"}
"""A validity violation in a table cell (:data:`reports.common.text.VIOLATION_TEXT` in prose)."""
FRICTION_LAWS = {"ice": ("ice-like law of Eq. 2 (Sec. 2.3)", "ice"),
                 "magic_formula": ("Magic Formula fitted to it (alternative)", "ice_magic_formula"),
                 "smooth_coulomb": ("smoothed Coulomb law, same slope and limit (alternative)", "ice_coulomb")}
"""Friction curves of ``curves.npz``: their words and the surface whose line style they take."""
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
CHOICE_LABELS = {
    "drive_gear_ratio": "drive gear ratio",
    "rw_gear_ratio": "RW gear ratio",
    "n_drive_motors": "drive motors",
    "friction_speed": "speed in the friction term",
    "wheel_values_per_wheel": "wheel values per wheel",
    "gear_friction_scale": "gear friction scale",
    "drive_friction_per_motor": "drive friction per motor",
}


# --------------------------------------------------------------------------- #
# words                                                                        #
# --------------------------------------------------------------------------- #


def rl(name: str) -> str:
    """A reading in prose: ``geared reading``."""
    return reading_label(name)


def rs(name: str) -> str:
    """A reading in a table cell: ``geared``, ``motor-side``."""
    return reading_label(name).removesuffix(" reading")


SURFACE_PROSE = {"no_slip": "no-slip ground", "ice": "ice", "frictionless": "frictionless ground"}


def on(surface: str) -> str:
    """A surface after "on" in prose: ``on ice``, ``on frictionless ground``."""
    return "on " + SURFACE_PROSE.get(surface, surface_label(surface))


def _outcome_key(key: str) -> str:
    """``"baseline/ice"`` -> ``"baseline LQR on ice-like (Eq. 2)"``."""
    c, _, s = key.partition("/")
    return f"{label(c)} on {surface_label(s)}"


_VIOLATION_AT = re.compile(r"\b(lift_off|wheel_speed|friction) at\b")


def plain(text: str, readings: Sequence[str] = ()) -> str:
    """A record's evidence in words: violations and readings named as a reader knows them, no code prefix."""
    text = text.removeprefix("not evaluated: ")
    text = _VIOLATION_AT.sub(lambda m: VIOLATION_SHORT[m.group(1)] + " at", text)
    text = text.replace("paper model's validity", "paper's model's validity")
    return plain_words(text, {n: rs(n) for n in readings})


_INTEGRAL = re.compile(r"\bint_(\w+)")
_SECOND = re.compile(r"\b([A-Za-z]+)_dd\b")
_FIRST = re.compile(r"\b([A-Za-z]+)_dot\b")


def symbols(text: str) -> str:
    """Equations and state names as printed in the report: a prime for each time derivative (``theta_dot`` ->
    ``theta'``, ``phi_dd`` -> ``phi''``), ``int_x_dot`` -> ``int(x')``."""
    text = _INTEGRAL.sub(lambda m: f"int({m.group(1)})", text)
    text = _SECOND.sub(r"\1''", text)
    return _FIRST.sub(r"\1'", text)


def _violations_cell(rec: Mapping[str, Any]) -> str:
    v = rec.get("validity_violations") or []
    return ", ".join(f"{VIOLATION_SHORT.get(x['name'], x['name'])} {1e3 * x['t_s']:.0f} ms" for x in v) or "flagged"


def _mark(rec: Mapping[str, Any]) -> str:
    """The outcome of a run; a run outside its model's validity is marked as such, never as a recovery."""
    if rec.get("physically_valid") is False:
        what = f"fell {rec['t_fall_s']:.2f} s" if rec["fell"] else ("upright" if rec["recovered"] else
                                                                      "upright, not recovered")
        return f"<i>invalid</i> ({_violations_cell(rec)}): {what}, no result"
    if rec["fell"]:
        return f"fell {rec['t_fall_s']:.2f} s"
    if not rec["recovered"]:
        return "upright, not recovered"
    ts = rec["settling_time_s"]
    return "recovered" + (f", t_s {ts:.2f} s" if ts is not None else "")


def _long_mark(rec: Mapping[str, Any]) -> str:
    """The long-horizon outcome of a record (empty without one or where it is the same)."""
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


def _outcome(rec: Mapping[str, Any] | None) -> str:
    """Over the long horizon: ``recovers``, ``falls at 0.38 s``, ``invalid`` (no result) or ``not run``."""
    if rec is None:
        return "not run"
    if rec.get("physically_valid") is False or rec.get("long_physically_valid") is False:
        return "invalid"
    fell = rec["long_fell"] if rec.get("long_fell") is not None else rec["fell"]
    if fell:
        t = rec.get("long_t_fall_s") if rec.get("long_fell") is not None else rec["t_fall_s"]
        return f"falls at {t:.2f} s"
    rec_ok = rec["long_recovered"] if rec.get("long_recovered") is not None else rec["recovered"]
    return "recovers" if rec_ok else "stays up, not recovered"


def _outcome_colour(rec: Mapping[str, Any]) -> str:
    if rec.get("physically_valid") is False:
        return INVALID_COLOUR
    return REC_COLOUR if rec["recovered"] else FELL_COLOUR


def _margin_text(c: Mapping[str, Any]) -> str:
    ms = c.get("margins") or []
    parts = []
    for m in ms:
        v, th, mg, u = m["value"], m["threshold"], m["margin"], m["unit"]
        u = f" {u}" if u else ""
        if v is None or mg is None:
            parts.append(f"{m['quantity']}: none (did not settle)")
        else:
            parts.append(f"{m['quantity']} = {v:.3g}{u} vs {m['sense']} {th:.3g}{u} (margin {mg:+.2g}{u})")
    return "; ".join(parts)


def _worst_margin(c: Mapping[str, Any]) -> Mapping[str, Any] | None:
    ms = [m for m in c.get("margins") or [] if m.get("margin") is not None]
    return min(ms, key=lambda m: m["margin"]) if ms else None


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
        frontier = read_json(bundle_dir, "frontier.json") if (self.dir / "frontier.json").is_file() else None
        # the paper's model (the map and its tables) and, beside it, the frontier under the physical constraints
        self.frontier = None if frontier is None else [r for r in frontier if not r.get("constraints")]
        self.frontier_physical = [] if frontier is None else [r for r in frontier if r.get("constraints")]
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
                "The coarse envelope of this study; the envelope study computes the fine one, which this report "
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




# --------------------------------------------------------------------------- #
# findings: numbers the abstract, the discussion and the conclusion share     #
# --------------------------------------------------------------------------- #


def _paper_reports(B: Bundle) -> dict[str, str]:
    """``"controller/surface" -> "recovers" | "falls"``: what Figs. 5-9 report (the criterion's outcome keys)."""
    per = B.study["criterion"]["readings"][B.main]["outcomes"]
    return {k: v["paper_reports"] for k, v in per.items()}


def _missed(B: Bundle, n: str, model: str) -> list[str]:
    """The reported outcomes reading ``n`` does not reproduce under ``model``, in words, grouped by surface."""
    groups: dict[tuple[str, str, str], list[str]] = {}
    for k, v in B.study["criterion"]["readings"][n]["outcomes"].items():
        if not v[model]["matched"]:
            c, _, s = k.partition("/")
            got = v[model]["outcome"] or "none"
            groups.setdefault((s, got, v["paper_reports"]), []).append(c)
    out = []
    for (s, got, want), cs in groups.items():
        who = and_list([label(c).removesuffix(" LQR") for c in cs]) + (" LQRs" if len(cs) > 1 else " LQR")
        verb = {"falls": "fall" if len(cs) > 1 else "falls", "recovers": "recover" if len(cs) > 1 else "recovers",
                "none": "give no result"}.get(got, got)
        out.append(f"the {who} {verb} {on(s)} (the paper: {'they' if len(cs) > 1 else 'it'} {want.removesuffix('s')}"
                   + ("s" if len(cs) == 1 else "") + ")")
    return out


def _matched_if_invalid_counted(B: Bundle, n: str) -> int:
    """Reported outcomes a reading's paper-model runs give if their validity were ignored (never a result)."""
    k = 0
    for key, want in _paper_reports(B).items():
        c, _, s = key.partition("/")
        r = B.rec(n, c, s)
        if r is None:
            continue
        fell = r["long_fell"] if r.get("long_fell") is not None else r["fell"]
        ok = r["long_recovered"] if r.get("long_recovered") is not None else r["recovered"]
        k += (want == "falls" and fell) or (want == "recovers" and ok and not fell)
    return k


def _claim_counts(B: Bundle, n: str, model: str, ids: Sequence[str] | None = None) -> dict[str, int]:
    cs = [c for c in (B.claims if model == "paper" else B.claims_physical)
          if c["interpretation"] == n and not c["id"].startswith("s5-") and (ids is None or c["id"] in ids)]
    out = {s: sum(1 for c in cs if c["status"] == s) for s in STATUS_TEXT}
    out["total"] = len(cs)
    return out


def _validity_row(B: Bundle, n: str, model: str = "paper") -> Mapping[str, Any] | None:
    return next((r for r in B.study.get("validity", {}).get(model, []) if r["interpretation"] == n), None)


def _violation_words(v: Mapping[str, Any]) -> str:
    """What a reading's invalid runs do, in words, from its validity row (the extremes over its runs)."""
    words = []
    if v["min_normal_force_N"] < 0:
        words.append("lift the wheels off the ground")
    if v.get("max_friction_utilisation_no_slip") is not None and v["max_friction_utilisation_no_slip"] > 1.0:
        words.append("need more friction than the floor gives")
    if v["max_relative_wheel_speed_rad_s"] > v["no_load_wheel_speed_rad_s"]:
        words.append(f"spin the wheels at {num(v['max_relative_wheel_speed_rad_s'], 0, 'rad/s')}, past the "
                     f"motor's {num(v['no_load_wheel_speed_rad_s'], 0, 'rad/s')}")
    return and_list(words, empty="leave the model's validity")


def _best_invalid(B: Bundle) -> tuple[str, int] | None:
    """The reading whose paper-model runs give the most reported outcomes if invalid runs counted, if it beats the
    main reading that way and has invalid runs (the tempting but unphysical reading)."""
    best = None
    for n in B.interps:
        v = _validity_row(B, n)
        if n == B.main or v is None or v["n_physically_valid"] == v["n_runs"]:
            continue
        k = _matched_if_invalid_counted(B, n)
        if best is None or k > best[1]:
            best = (n, k)
    main_k = B.study["criterion"]["readings"][B.main]["n_outcomes_paper"]
    return best if best is not None and best[1] > main_k else None


def _any_input(B: Bundle, surface: str, actuators: str, n: str | None = None) -> float | None:
    """The largest tilt (deg) from which any admissible input recovers on reading ``n``'s own plant (the frontier's
    any-input record by its main method), or ``None`` without one."""
    if not B.frontier:
        return None
    method = fg.frontier_method(B.frontier)
    n = B.main if n is None else n
    for r in B.frontier:
        if (r.get("interpretation"), r["surface"], r["actuators"], r["controller"], r["method"]) == (
                n, surface, actuators, "any_input", method) and r["max_recovered_tilt_deg"] is not None:
            return float(r["max_recovered_tilt_deg"])
    return None


def _impossible(B: Bundle) -> list[tuple[str, float]]:
    """Surfaces where no input through the drive alone recovers from the start tilt under the main reading."""
    tilt = abs(float(B.spec["initial_tilt_deg"]))
    out = []
    for s in ("ice", "frictionless"):
        v = _any_input(B, s, "drive")
        if v is not None and v < tilt:
            out.append((s, v))
    return out


def _missed_short(B: Bundle, n: str, model: str) -> str:
    """The missed outcomes in one clause: ``the baseline and low-friction LQRs fall on ice, ...``."""
    groups: dict[tuple[str, str], list[str]] = {}
    wants = set()
    for k, v in B.study["criterion"]["readings"][n]["outcomes"].items():
        if not v[model]["matched"]:
            c, _, s = k.partition("/")
            groups.setdefault((s, v[model]["outcome"] or "none"), []).append(c)
            wants.add(v["paper_reports"])
    parts = []
    for (s, got), cs in groups.items():
        who = and_list([label(c).removesuffix(" LQR") for c in cs]) + (" LQRs" if len(cs) > 1 else " LQR")
        verb = {"falls": "fall" if len(cs) > 1 else "falls", "recovers": "recover" if len(cs) > 1 else "recovers",
                "none": "give no result"}.get(got, got)
        parts.append(f"the {who} {verb} {on(s)}")
    return and_list(parts) + (f", where the paper has them {wants.pop().removesuffix('s')}" if len(wants) == 1 else "")


def _drive_budget(B: Bundle, n: str) -> Mapping[str, Any]:
    return B.study["budgets"].get(n, {})


# --------------------------------------------------------------------------- #
# page 1                                                                       #
# --------------------------------------------------------------------------- #


def _abstract(rep: Report, B: Bundle) -> None:
    crit = B.study["criterion"]
    main, pm = B.main, crit["readings"][B.main]
    n_out = pm["n_outcomes"]
    orderings = crit["ordering_claims"]
    op = _claim_counts(B, main, "paper", orderings)
    oq = _claim_counts(B, main, "physical", orderings)
    v = _validity_row(B, main)
    b = _drive_budget(B, main)
    s = [
        f"Do the results of Jones and Stol (2010) follow from their own model and numbers? We re-derive the "
        f"slip-inclusive model of a two-wheeled robot with a reaction wheel (RW), simulate its three LQR controllers "
        f"from {B.tilt} on no-slip, ice-like and frictionless ground under {len(B.interps)} readings of Table 1's "
        "ambiguous actuator numbers, checking every run against contact and motor physics under the paper's model "
        "and a physical one.",
        f"A stated criterion picks the {rl(main)} "
        f"({num(b.get('max_drive_torque_Nm'), 0, 'N m')} at the wheels, "
        f"{num(b.get('max_rw_torque_Nm'), 0, 'N m')} from the RW): the most outcomes under both models"
        + (", with physically valid runs" if v and v["n_physically_valid"] == v["n_runs"] else
           f", though {v['n_runs'] - v['n_physically_valid']} of its runs are not physically valid" if v else "")
        + ".",
        (f"It reproduces {pm['n_outcomes_paper']} of the paper's {n_out} outcomes under either model"
         if pm["n_outcomes_paper"] == pm["n_outcomes_physical"] else
         f"It reproduces {pm['n_outcomes_paper']} of the paper's {n_out} outcomes under the paper's model and "
         f"{pm['n_outcomes_physical']} under the physical one")
        + (f" and {ko} of its {len(orderings)} orderings of settling times" if (ko := op["holds"] + op["calibrated"])
           == oq["holds"] + oq["calibrated"] else
           f" and {ko} and {oq['holds'] + oq['calibrated']} of its {len(orderings)} orderings of settling times")
        + (": " + _missed_short(B, main, "physical") + "." if pm["n_outcomes_physical"] < n_out else "."),
    ]
    imp = _impossible(B)
    if imp:
        s.append(f"No input through the drive alone can recover from {B.tilt} there (at most "
                 + and_list([f"{num(v, 1, 'deg')} {on(x)}" for x, v in imp]) + ", by optimal control).")
    bad = _best_invalid(B)
    if bad is not None:
        n, k = bad
        bn = _drive_budget(B, n)
        s.append(f"The {rl(n)} ({num(bn.get('max_drive_torque_Nm'), 0, 'N m')} at the wheels) gives {k} of "
                 f"{n_out} only with runs that {_violation_words(_validity_row(B, n))}.")
    if B.envelope is not None:
        s.append(_envelope_clause(B))
    s.append("Caveat: the verdicts rest on a reading of ambiguous numbers, tuned weights and a "
             f"{num(B.study.get('long_horizon_s') or B.study['sim']['duration_s'], 0, 's')} horizon.")
    rep.abstract(" ".join(s))


def _envelope_clause(B: Bundle) -> str:
    """The envelope's finding in one sentence (least torque, speed and power inside; the main reading's place)."""
    env = B.envelope
    assert env is not None
    sm = env["summary"]
    rec = next((r for r in env.get("named_readings", []) if r["interpretation"] == B.main), None)
    where = (f"need at least {num(sm['least_torque_inside_Nm'], 0, 'N m')} of drive torque and "
             f"{num(sm['least_speed_inside_rad_s'], 0, 'rad/s')} of no-load wheel speed" if sm["n_inside"]
             else "do not exist")
    return (f"Of {sm['n_points']} actuator sets, those reproducing all outcomes with valid runs {where}"
            + (f"; the {rl(B.main)} is {'inside' if rec['inside'] else 'outside'}" if rec is not None else "") + ".")


# --------------------------------------------------------------------------- #
# introduction and method                                                      #
# --------------------------------------------------------------------------- #


def _introduction(rep: Report, B: Bundle) -> None:
    rep.section("Introduction")
    rep.paragraph(
        "Jones and Stol (Australasian Conference on Robotics and Automation, ACRA 2010) derive a slip-inclusive "
        "model of a two-wheeled balancing robot, design a "
        "baseline LQR for no-slip ground and two LQRs for low traction (one acting through the drive wheels, one "
        "adding a reaction wheel), and report, from rest at an initial tilt, which controller recovers on which "
        "surface (Figs. 5-9) and how fast (Sec. 4). Their Sec. 5 tests a reaction-wheel controller on a rig. "
        f"This report asks whether those results follow from the paper's equations and numbers: it simulates the "
        f"three controllers from rest at {B.tilt}, states every reading of the paper where its numbers are "
        "ambiguous, chooses the main reading by a criterion written down before the results, and tests every "
        "claim as a computation on the saved runs."
    )
    rep.paragraph(
        "The ambiguity that matters is Table 1's actuator rows. Taken literally the drive gives 1.5 N m/A x 5 A = "
        "7.5 N m and the RW 3.75 N m, while Sec. 4.1 says the RW 'sources an additional 30 N m' and Sec. 5.1 names a "
        "drive gear ratio of 24. Each reading of these numbers (whether a gear ratio multiplies the torque "
        "constant, whether the friction row is per motor, whether the gears are lossless) is named, with its "
        "reasons, and the study runs all of them: "
        + and_list([f"the {rl(n)}" for n in B.interps]) + "."
    )


def _method(rep: Report, B: Bundle) -> None:
    st, sim = B.study, B.study["sim"]
    thr = st["thresholds"]
    rep.section("Method")
    rep.paragraph(
        "<b>Model.</b> The equations of motion come from the Lagrangian of body, wheel section and RW: no-slip with "
        "the rolling constraint x = r phi (Eqs. 4-6), slip-inclusive with the traction F = mu(v_r) N at the contact "
        "(Eqs. 7-10), and the RW's omega' = T_R / I_R (Eq. 11); a prime is a time derivative. They are checked "
        "against an independent "
        "symbolic Euler-Lagrange derivation, energy conservation without input or losses, horizontal momentum "
        "conservation on frictionless ground and the no-slip limit of very stiff traction. The printed equations "
        "have typographical errors, listed with their corrections in an appendix."
    )
    rep.paragraph(
        "<b>Controllers.</b> Each LQR acts on the paper's state vector: the baseline on the integral of the speed "
        "error, the speed, the tilt and its rate, designed on the no-slip linearisation; the low-friction "
        "controller on the integral of the slip, the tilt, its rate and the wheel speed, designed with no traction "
        "(mu = 0); the RW controller adds the RW's speed and current. Their weights come from a seeded search for "
        "the shortest simulated settling time (an appendix lists weights, gains and poles)."
        + (" Beyond the paper, " + and_list([label(e) for e in B.spec["extras"]]) + " runs in the same harness; "
           "the claims concern the paper's three only." if B.spec["extras"] else "")
    )
    lh = st.get("long_horizon_s")
    rep.paragraph(
        f"<b>Simulation.</b> The controller is sampled at {sim['control_rate_hz']:g} Hz with a zero-order hold and "
        "its currents are saturated at Table 1's limits; the plant is integrated by the classical fourth-order "
        f"Runge-Kutta method, {sim['substeps']} steps per sample. A run is a fall when the tilt exceeds "
        f"{sim['fall_angle_deg']:g} deg; it lasts {sim['duration_s']:g} s"
        + (f", and outcomes are judged over {lh:g} s, long enough to show a slow instability" if lh else "")
        + ". A run <i>recovers</i> if it does not fall and ends within 1 deg of upright. Settling time t_s: the "
        "tilt stays within 2 % (and 5 %) of the initial tilt."
    )
    rep.paragraph(
        "<b>Two plant models, one validity check.</b> The paper's model has two-sided contact (the normal force N "
        "may go negative, no-slip ground supplies any friction) and delivers every demanded current. The physical "
        "model has unilateral Coulomb contact (stick while |F| <= N on the no-slip floor, slide otherwise, flight "
        "when N would be negative) and the reading's back electromotive force (back-EMF: the voltage a turning "
        "motor generates), which caps the wheel speed relative to the body at "
        "the motor's no-load speed. Every run is checked against N > 0, |F|/N <= 1 on no-slip ground and the "
        "no-load speed; a run that leaves these limits is outside its model's validity: it is greyed in the tables, "
        "faded in the figures and never counted as a recovery, and a claim that needs it is not evaluated."
    )
    rep.paragraph(
        "<b>Claims.</b> Each claim of the paper is a function of the saved run records with a verdict: "
        "<i>holds</i> or <i>fails</i> (an independent test), <i>not evaluated</i> (a precondition fails, a run is "
        "outside its model's validity, or a difference is within the metric's resolution), or <i>calibrated</i> "
        "(true by construction: the reading was chosen to make it so). Vague words get thresholds: 'significant "
        f"overshoot' at least {thr['significant_overshoot_pct']:g} % of the initial tilt; 'about 30 N m' within "
        f"{100 * thr['rw_torque_tolerance']:g} %; a current is 'limited' at {100 * thr['saturation_fraction']:.1f} % "
        f"of its limit within the first {thr['early_window_s']:g} s. 'Stable' is tested by the closed loop's "
        "eigenvalues linearised at each surface's traction slope, apart from recovery. A difference of settling "
        "times within two samples (or within the change between the 2 % and 5 % bands, if larger) decides nothing."
    )
    rep.paragraph("<b>Choice of the main reading.</b> " + plain(st["criterion"]["criterion"], B.interps))


# --------------------------------------------------------------------------- #
# results                                                                      #
# --------------------------------------------------------------------------- #


def _readings_summary(rep: Report, B: Bundle) -> None:
    """One row per reading: its actuators, validity and how much of the paper it reproduces."""
    crit = B.study["criterion"]
    rows, hl = [], {}
    n_ord = len(crit["ordering_claims"])
    for i, n in enumerate(B.interps):
        r, b = crit["readings"][n], _drive_budget(B, n)
        v = _validity_row(B, n)
        w0 = v["no_load_wheel_speed_rad_s"] if v else None
        rows.append([
            f"<b>{rs(n)}</b>" + (" (main)" if n == B.main else ""),
            "yes" if r["consistent_with_text"] else "no (sensitivity case)",
            num(b.get("max_drive_torque_Nm"), 1), num(b.get("max_rw_torque_Nm"), 1), num(w0, 1),
            f"{v['n_physically_valid']} of {v['n_runs']}" if v else "n/a",
            f"{r['n_outcomes_paper']} of {r['n_outcomes']}", f"{r['n_outcomes_physical']} of {r['n_outcomes']}",
            f"{r['n_orderings_both']} of {n_ord}",
        ])
        if n == B.main:
            hl[(i, 0)] = STATUS_COLOUR["calibrated"]
        if v and v["n_physically_valid"] < v["n_runs"]:
            hl[(i, 5)] = INVALID_COLOUR
    rep.table(
        ["reading", "consistent with the text", "peak drive torque (N m)", "peak RW torque (N m)",
         "no-load wheel speed (rad/s)", "valid runs, paper's model", "outcomes, paper's model",
         "outcomes, physical model", "orderings, both models"],
        rows,
        "The readings of Table 1. Torques at the wheels and the RW; the no-load speed of the drive (back-EMF). An "
        "outcome of Figs. 5-9 counts under a model only if its run there is physically valid. Highlighted: the "
        "main reading; grey: readings with runs outside the paper's model's validity.",
        col_widths=[1.5, 1.2, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
        highlight=hl,
    )
    ref = B.study.get("reference_plant") or {}
    rep.paragraph(
        f"The criterion chooses the <b>{rl(B.main)}</b>. " + plain(crit["why"], B.interps)
        + " Its outcome claims that the criterion used are calibrated under it, not tested; the independent tests "
        "of the paper are the other claims."
        + (f" The studies beyond the paper use the {rl(ref['reference_interpretation'])}"
           + (", the same reading." if ref.get("same") else ", not the main one: their results are on another "
              "plant.") if ref.get("reference_interpretation") else "")
    )


def _main_outcomes(rep: Report, B: Bundle) -> None:
    """The main reading's outcomes: what the paper reports, the paper's model, the physical model."""
    rows, hl = [], {}
    reports = _paper_reports(B)
    for c in [c for c in B.controllers if any(B.rec(B.main, c, s) for s in B.surfaces)]:
        for s in B.surfaces:
            a, q = B.rec(B.main, c, s), B.rec(B.main, c, s, "physical")
            if a is None:
                continue
            want = reports.get(f"{c}/{s}", "not reported")
            ts = a.get("settling_time_s")
            rows.append([label(c, capitalise=True), surface_label(s), want, _outcome(a),
                         num(ts, 2, missing=NOT_SETTLED) if not a["fell"] else "fell", _outcome(q)])
            i = len(rows) - 1
            for j, r in ((3, a), (5, q)):
                if r is None:
                    continue
                o = _outcome(r)
                if o == "invalid":
                    hl[(i, j)] = INVALID_COLOUR
                elif want == "not reported":  # beyond the paper: green where it recovers
                    hl[(i, j)] = REC_COLOUR if o == "recovers" else FELL_COLOUR
                else:  # green where the outcome is the paper's
                    hl[(i, j)] = REC_COLOUR if (o == "recovers") == (want == "recovers") else FELL_COLOUR
    lh = B.study.get("long_horizon_s")
    rep.table(
        ["controller", "surface", "the paper reports", "paper's model", "settling time t_s, paper's model (s)",
         "physical model"],
        rows,
        f"Outcomes from rest at {B.tilt} under the {rl(B.main)}"
        + (f", judged over {lh:g} s" if lh else "")
        + ". Green: as the paper reports (beyond the paper: recovers); red: not; grey: outside the model's "
        "validity (no result). "
        "Settling time to 2 % of the initial tilt.",
        col_widths=[1.4, 1.3, 1.0, 1.1, 1.1, 1.1],
        highlight=hl,
    )


def _tilt_figures(rep: Report, B: Bundle) -> None:
    """The main result (paper's model) and the same cases under the physical model."""
    main = B.main
    surfaces = [s for s in ("no_slip", "ice", "frictionless") if s in B.surfaces]
    for model in ("paper", "physical"):
        get = B.run if model == "paper" else B.physical_run
        panels = [(surface_label(s), [r for r in (get(main, c, s) for c in PAPER_LQRS) if r is not None])
                  for s in surfaces]
        panels = [p for p in panels if p[1]]
        if not panels:
            continue
        fig, window = fg.tilt_panels(panels)
        runs = [r for _, rs_ in panels for r in rs_]
        traces = [fg.trace(r) for r in runs]
        cap = Caption(
            f"Tilt from rest at {B.tilt} of the paper's three LQRs on the three surfaces (paper Figs. 5, 6, 8 and "
            f"9), {rl(main)}, " + ("the paper's model." if model == "paper" else
                                    "physical model (unilateral contact, back-EMF).")
        )
        cap.see(_what_to_see(B, model))
        cap.window(window, max(float(r.t[-1]) for r in runs), len(fig.axes) > len(panels))
        for s, rs_ in panels:
            groups = fg.coinciding(rs_, "theta_deg", 0.05, window)
            cap.coinciding(groups, f"tilt responses on {s}", _coincide_reason(B, rs_), "deg")
        cap.falls(traces)
        _invalid(cap, traces)
        if model == "physical":
            cap.note(_model_difference(B, surfaces))
        if model == "paper":
            rep.attach_figure(MAIN_RESULT_PNG, fig, MAIN_RESULT_DPI)
        rep.figure(fig, cap.text(), 1.0)


def _invalid(cap: Caption, traces: Sequence[Any]) -> None:
    """The caption's note on runs outside their model's validity: each named if a few, else summarised."""
    bad = [t for t in traces if t.invalid_from is not None]
    if len(bad) <= 3:
        cap.invalid(traces)
        return
    names = sorted({v["name"] for t in bad for v in t.violations})
    times = [t.invalid_from for t in bad]
    cap.note(f"Faded after an open diamond: physically invalid, not a result ({len(bad)} of the {len(traces)} runs, "
             f"from {num(min(times), 3, 's')} to {num(max(times), 3, 's')}: "
             + and_list([VIOLATION_TEXT.get(n, n.replace('_', ' ')) for n in names]) + ").")


def _what_to_see(B: Bundle, model: str) -> str:
    per = B.study["criterion"]["readings"][B.main]
    n, total = per[f"n_outcomes_{model}"], per["n_outcomes"]
    if n == total:
        return "every outcome is the one the paper reports"
    return f"{n} of the {total} outcomes are the paper's; " + _missed_short(B, B.main, model)


def _coincide_reason(B: Bundle, runs: Sequence[fg.RunData]) -> str:
    names = {r.controller for r in runs}
    if {"baseline", "low_friction"} <= names:
        return "both saturate the drive current from the start, so the same torque acts until they fall"
    return "the same saturated torque acts on both"


def _model_difference(B: Bundle, surfaces: Sequence[str]) -> str:
    """How far the physical model's tilt departs from the paper's model's, over the shown cases."""
    worst = (0.0, "")
    for s in surfaces:
        for c in PAPER_LQRS:
            a, q = B.run(B.main, c, s), B.physical_run(B.main, c, s)
            if a is None or q is None:
                continue
            n = min(a.t.size, q.t.size)
            d = float(np.max(np.abs(a.theta_deg[:n] - q.theta_deg[:n])))
            if d > worst[0]:
                worst = (d, f"{label(c)} on {surface_label(s)}")
    if not worst[1]:
        return ""
    if worst[0] < 0.05:
        return (f"The two models give the same tilt within {num(worst[0], spec='.2g')} deg on every run: the "
                "wheels stay on the ground, the friction needed stays below the floor's and the wheel speed "
                "below the no-load speed, so contact and back-EMF limits are never reached.")
    return (f"The largest difference from the paper's model is {num(worst[0], 2)} deg ({worst[1]}), where a "
            "contact or back-EMF limit is reached.")


def _more_main_figures(rep: Report, B: Bundle) -> None:
    main = B.main
    if "no_slip" in B.surfaces:
        rs_ = [r for r in (B.run(main, c, "no_slip") for c in PAPER_LQRS) if r is not None]
        early = B.study["thresholds"]["early_window_s"]
        b = _drive_budget(B, main)
        fig, window = fg.torques_no_slip(rs_, early_s=early)
        cap = Caption(f"Drive and RW output torques on no-slip ground (paper Fig. 7), {rl(main)}, paper's model; "
                      f"left: the first 0.1 s, right: the first {window:.2g} s.")
        cap.see(f"the baseline and low-friction LQRs both start at the drive's "
                f"{num(b.get('max_drive_torque_Nm'), 0, 'N m')} limit; the RW LQR adds "
                f"{num(b.get('max_rw_torque_Nm'), 0, 'N m')} from the RW in the first {early:g} s")
        tol = 1e-6 * max(1.0, float(b.get("max_drive_torque_Nm") or 1.0))
        cap.coinciding(fg.coinciding(rs_, "T_M", tol, early), "drive torques",
                       "both demand more than the current limit, so both get the limit", "N m")
        cap.coinciding(fg.coinciding([r for r in rs_ if r.controller != "reaction_wheel"], "T_R", 1e-6),
                       "RW torques", "neither drives the RW: only its gear friction acts", "N m")
        cap.invalid([fg.trace(r) for r in rs_])
        rep.figure(fig, cap.text(), 0.95)
    if "ice" in B.surfaces:
        rs_ = [r for r in (B.run(main, c, "ice") for c in PAPER_LQRS) if r is not None]
        fr = B.study["friction"]
        fig, window = fg.slip_on_ice(rs_)
        vmax = {r.controller: float(np.max(np.abs(r.v_r))) for r in rs_}
        cap = Caption(f"Slip velocity and traction on the ice-like surface, {rl(main)}, paper's model, first "
                      f"{window:.2g} s.")
        cap.see(f"traction peaks at mu = {num(fr['ice_peak_mu'], 3)} at a slip of {num(fr['ice_peak_v_r'], 3)} "
                f"m/s and falls towards {num(fr['ice_mu_infinity'], 3)} beyond it; the runs slip at up to "
                + and_list([f"{num(v, 2)} m/s ({label(c)})" for c, v in vmax.items()]))
        cap.coinciding(fg.coinciding(rs_, "v_r", 1e-3, window), "slip velocities",
                       "the same saturated drive torque spins the wheels alike", "m/s")
        cap.falls([fg.trace(r) for r in rs_]).invalid([fg.trace(r) for r in rs_])
        rep.figure(fig, cap.text(), 0.8)


def _friction_figure(rep: Report, B: Bundle) -> None:
    fr = B.study["friction"]
    labels = {k: v[0] for k, v in FRICTION_LAWS.items()}
    styles = {k: surface_linestyle(v[1]) for k, v in FRICTION_LAWS.items()}
    rep.figure(
        fg.friction_curves(B.curves, labels, styles),
        Caption("Friction coefficient of the ice-like surface against the slip velocity (paper Fig. 4).")
        .see(f"the slope at zero is {num(fr['ice_slope_at_zero'], 3)} s/m, the peak mu = "
             f"{num(fr['ice_peak_mu'], 4)} at {num(fr['ice_peak_v_r'], 3)} m/s and the limit "
             f"{num(fr['ice_mu_infinity'], 3)}: past the peak, more slip gives less traction")
        .note("The two thin laws are alternative surfaces with the same slope and limit.").text(),
        0.75,
    )


def _claims_table(rep: Report, B: Bundle) -> None:
    """The paper's claims in its words: verdict under both models and the reason in one line (main reading)."""
    main = B.main
    rows, hl = [], {}
    for c in B.claims_of(main):
        q = B.claim(c["id"], main, "physical")
        rows.append([f"{c['text']} <i>({c['source']})</i>", _verdict(c), _verdict(q), _reason(B, c, q)])
        i = len(rows) - 1
        hl[(i, 1)] = STATUS_COLOUR[c["status"]]
        if q is not None:
            hl[(i, 2)] = STATUS_COLOUR[q["status"]]
    rep.table(
        ["the paper's claim", "paper's model", "physical model", "why"],
        rows,
        f"The paper's claims under the {rl(main)}. Green: holds; red: fails; grey: not evaluated; yellow: "
        "calibrated (the reading was chosen to make it true: no test). Identifiers, margins and the other "
        "readings' verdicts are in an appendix.",
        col_widths=[3.0, 0.9, 0.9, 3.6],
        highlight=hl,
    )


def _verdict(c: Mapping[str, Any] | None) -> str:
    if c is None:
        return "not run"
    return STATUS_TEXT[c["status"]] + (" (no test)" if c["status"] == "calibrated" else "")


_RUN_PART = re.compile(r"^(?P<who>.+? on [\w\- ().0-9]+?): (?P<what>.+)$")


def _reason(B: Bundle, c: Mapping[str, Any], q: Mapping[str, Any] | None) -> str:
    """One line: what decides the verdict, in physical terms, from the record's margins and evidence."""
    if c["status"] == "calibrated":
        why = plain(c.get("calibrated_by") or "", B.interps)
        return why[:1].upper() + why[1:] + "."
    ev = plain(c["evidence"], B.interps)
    if c["status"] == "not_evaluated":
        text = ev
    elif c["kind"] == "outcome":
        parts = [p for p in ev.split("; ") if ("fell" in p) == ("recover" in c["text"])]
        text = "; ".join(parts or ev.split("; ")[:2])
    elif c["kind"] == "linear":
        m = _worst_margin(c)
        text = ("largest real part of the closed-loop eigenvalues " + num(m["value"], 3, "1/s")
                + f" ({m['quantity'].removeprefix('max Re(eig) ')})") if m else ev
    else:
        m = _worst_margin(c)
        if m is None:
            text = ev.split("; ")[0]
        elif m["unit"] == "s" and m["quantity"].startswith("t_s("):
            text = (f"{m['quantity']} = {num(1e3 * m['value'], 0, 'ms')}"
                    + (f" (resolution {num(1e3 * m['resolution'], 0, 'ms')})" if m.get("resolution") else ""))
        else:
            text = f"{m['quantity']} = {num(m['value'], spec='.3g')}{(' ' + m['unit']) if m['unit'] else ''}, " \
                   f"needs {m['sense']} {num(m['threshold'], spec='.3g')}{(' ' + m['unit']) if m['unit'] else ''}"
    if q is not None and q["status"] != c["status"]:
        text += "; physical model: " + plain(q["evidence"], B.interps).split("; ")[0]
    cause = _cause(B, c)
    return text + (f". {cause}" if cause else "")


def _cause(B: Bundle, c: Mapping[str, Any]) -> str:
    """The physical cause behind a failed or untested claim, where the bundle's budgets give it."""
    if c["status"] not in ("fails", "not_evaluated"):
        return ""
    b = _drive_budget(B, B.main)
    text = c["text"].lower()
    if "frictionless" in text and b.get("drive_weighted_max_tilt_deg") is not None:
        return (f"Without traction only the drive's reaction on the body acts: its "
                f"{num(b['max_drive_torque_Nm'], 0, 'N m')} against a g sin({B.tilt}) = "
                f"{num(b['frictionless_static_torque_Nm'], 1, 'N m')} recovers at most "
                f"{num(b['drive_weighted_max_tilt_deg'], 1, 'deg')} by the impulse bound")
    if "ice" in text or "low-traction" in text:
        fr = B.study["friction"]
        return (f"On ice the traction saturates at mu = {num(fr['ice_peak_mu'], 3)}; the saturated drive spins "
                "the wheels past that peak")
    return ""


def _other_readings_text(rep: Report, B: Bundle) -> None:
    others = [n for n in B.interps if n != B.main]
    if not others:
        return
    parts = []
    for n in others:
        v = _validity_row(B, n)
        r = B.study["criterion"]["readings"][n]
        c = _claim_counts(B, n, "paper")
        valid = (f"all {v['n_runs']} runs valid" if v and v["n_physically_valid"] == v["n_runs"] else
                 f"{v['n_physically_valid']} of {v['n_runs']} runs valid (smallest normal force "
                 f"{num(v['min_normal_force_N'], 0, 'N')}, wheel speed up to "
                 f"{num(v['max_relative_wheel_speed_rad_s'], 1, 'rad/s')} against a no-load speed of "
                 f"{num(v['no_load_wheel_speed_rad_s'], 1, 'rad/s')})" if v else "validity not recorded")
        parts.append(f"The {rl(n)}: {valid}; {r['n_outcomes_paper']} of {r['n_outcomes']} outcomes under the "
                     f"paper's model, {r['n_outcomes_physical']} under the physical; {c['holds']} claims hold, "
                     f"{c['fails']} fail, {c['not_evaluated']} not evaluated.")
    rep.paragraph("<b>The other readings.</b> " + " ".join(parts)
                  + " Their tilt responses and per-run metrics are in the appendices.")


# --------------------------------------------------------------------------- #
# discussion and conclusion                                                    #
# --------------------------------------------------------------------------- #


def _discussion(rep: Report, B: Bundle) -> None:
    rep.section("Discussion")
    main = B.main
    b = _drive_budget(B, main)
    fr = B.study["friction"]
    reports = _paper_reports(B)
    # 1. drive torque at the wheels
    if b:
        rep.paragraph(
            f"<b>Drive torque at the wheels decides the frictionless case.</b> With no traction the wheels cannot "
            f"push the robot; only the drive's reaction torque on the body (and the RW's) can right it. Under the "
            f"{rl(main)} the drive gives {num(b.get('max_drive_torque_Nm'), 1, 'N m')}, barely above the "
            f"{num(b.get('frictionless_static_torque_Nm'), 1, 'N m')} that gravity exerts at {B.tilt} "
            f"(a g sin theta), and the impulse bound against the unstable mode (pole "
            f"{num(b.get('frictionless_pole_rad_s'), 1, '1/s')}) allows at most "
            f"{num(b.get('drive_weighted_max_tilt_deg'), 1, 'deg')} with the drive alone and "
            f"{num(b.get('drive_rw_weighted_max_tilt_deg'), 1, 'deg')} with the RW's "
            f"{num(b.get('max_rw_torque_Nm'), 0, 'N m')} added. " + _frontier_cause(B) + _motor_side_sentence(B)
        )
    # 2. ice
    falls_ice = [k for k in reports if k.endswith("/ice") and _outcome(B.rec(main, *k.split("/"))).startswith("falls")]
    if falls_ice:
        rep.paragraph(
            f"<b>Traction on ice.</b> The ice-like law peaks at mu = {num(fr['ice_peak_mu'], 3)} at a slip of "
            f"{num(fr['ice_peak_v_r'], 3)} m/s and falls beyond it. The drive-only LQRs start at the current limit "
            f"({_drive_saturation_text(B)}); on ice that torque spins the wheels past the peak ({_slip_text(B)}), so "
            "the traction falls to its limit and the wheels cannot be driven under the body: "
            + and_list([f"the {label(k.split('/')[0])} {_outcome(B.rec(main, *k.split('/')))}" for k in falls_ice])
            + ". The RW acts on the body directly, needs no traction and recovers."
        )
    # 3. orderings within ms
    _orderings_paragraph(rep, B)
    # 4. run length
    slow = [r for r in B.metrics + B.physical if r["interpretation"] == main and r.get("long_fell")
            and not r["fell"]]
    lh = B.study.get("long_horizon_s")
    changed = [c for c in B.claims_of(main) if c.get("run_length_status") not in (None, c["status"])
               and not (c["status"] == "calibrated" and c["run_length_status"] == "holds")]  # a calibrated claim holds
    if lh:
        rep.paragraph(
            f"<b>Run length.</b> The paper states no run length. Judged over {B.study['sim']['duration_s']:g} s "
            f"instead of {lh:g} s, "
            + (and_list([f"the {label(r['controller'])} on {surface_label(r['surface'])} "
                         f"({'paper' if r['model'] == 'paper' else 'physical'} model) would count as upright; it "
                         f"falls at {num(r['long_t_fall_s'], 1, 's')}" for r in slow]) + ", a slow instability; "
               if slow else "no run of the main reading changes its outcome, ")
            + ("and the verdict of " + and_list([f"'{c['text'].rstrip('.')}'" for c in changed]) + " would change "
               "(it rests on outcomes that differ between the two horizons)." if changed else
               "and no claim verdict changes.")
        )
    # 5. back-EMF and lift-off
    _validity_paragraph(rep, B)


def _drive_saturation_text(B: Bundle) -> str:
    out = []
    for c in ("baseline", "low_friction"):
        r = B.rec(B.main, c, "no_slip")
        if r is not None and r.get("drive_saturated_until_s") is not None:
            out.append(f"{label(c)} until {num(r['drive_saturated_until_s'], 2, 's')} on no-slip ground")
    return and_list(out) if out else "the drive current saturates"


def _motor_side_sentence(B: Bundle) -> str:
    bad = _best_invalid(B)
    if bad is None:
        return ""
    n, _ = bad
    bn, v = _drive_budget(B, n), _validity_row(B, n)
    return (f"The {rl(n)} has {num(bn.get('max_drive_torque_Nm'), 0, 'N m')} at the wheels, enough for any "
            f"tilt by the same bound ({num(bn.get('drive_weighted_max_tilt_deg'), 0, 'deg')}), but its no-load "
            f"wheel speed is {num(v['no_load_wheel_speed_rad_s'], 1, 'rad/s')}: its runs need "
            f"{num(v['max_relative_wheel_speed_rad_s'], 1, 'rad/s')}, and the torque lifts the wheels off the ground "
            f"(normal force down to {num(v['min_normal_force_N'], 0, 'N')}).")


def _orderings_paragraph(rep: Report, B: Bundle) -> None:
    items: dict[str, tuple[Mapping[str, Any], Mapping[str, Any]]] = {}
    for c in B.claims_of(B.main):
        if c["id"] not in B.study["criterion"]["ordering_claims"]:
            continue
        for m in c.get("margins") or []:
            if m.get("unit") == "s" and m.get("value") is not None and m["quantity"].startswith("t_s("):
                items.setdefault(m["quantity"], (m, c))
    if not items:
        return
    small = sorted(items.values(), key=lambda x: abs(x[0]["value"]))[:3]
    dt_ms = 1e3 / float(B.study["sim"]["control_rate_hz"])
    band = 0.02 * abs(float(B.spec["initial_tilt_deg"]))
    rep.paragraph(
        f"<b>Settling-time orderings are decided by little.</b> The settling time is read on the {num(dt_ms, 0, 'ms')} "
        f"sample grid and depends on where the tilt last leaves a band of +-{num(band, 2, 'deg')}, so an ordering is "
        "only as firm as its difference. The closest here: "
        + and_list([f"{m['quantity']} = {num(1e3 * m['value'], 0, 'ms')} against a resolution of "
                    f"{num(1e3 * (m.get('resolution') or 0), 0, 'ms')}" for m, _c in small])
        + ". Orderings whose runs fell are not evaluated: a fall has no settling time."
    )


def _frontier_cause(B: Bundle) -> str:
    """Whether any input could do better than the drive-only LQRs on frictionless ground (the frontier), in words."""
    v = _any_input(B, "frictionless", "drive")
    w = _any_input(B, "frictionless", "drive+rw")
    tilt = abs(float(B.spec["initial_tilt_deg"]))
    if v is None:
        return ("By that bound the low-friction LQR cannot recover from " + B.tilt + " on frictionless ground "
                "under this reading, while the RW LQR can. ")
    return (f"Optimal control over every admissible input confirms it: through the drive alone no input recovers "
            f"from more than {num(v, 1, 'deg')} on frictionless ground"
            + (f", with the RW from {num(w, 1, 'deg')}" if w is not None else "")
            + (f", so no controller of the drive alone can meet the paper's frictionless outcome from {B.tilt} "
               "under this reading. " if v < tilt else ". "))


def _slip_text(B: Bundle) -> str:
    out = []
    for c in ("baseline", "low_friction"):
        r = B.run(B.main, c, "ice")
        if r is not None:
            out.append(f"{label(c)} up to {num(float(np.max(np.abs(r.v_r))), 2, 'm/s')}")
    return "slip of the " + and_list(out) if out else "the slip grows"


def _validity_paragraph(rep: Report, B: Bundle) -> None:
    rows = [(n, _validity_row(B, n)) for n in B.interps]
    bad = [(n, v) for n, v in rows if v is not None and v["n_physically_valid"] < v["n_runs"]]
    if not bad:
        rep.paragraph("<b>Physical validity.</b> Every reading's runs under the paper's model keep the wheels on "
                      "the ground, within the floor's friction and below the motor's no-load speed.")
        return
    rep.paragraph(
        "<b>Back-EMF and lift-off.</b> A motor's torque constant at the wheel is also its back-EMF constant, so a "
        "larger torque at the same supply comes with a lower no-load speed. "
        + and_list([f"The {rl(n)} leaves the paper's model's validity in {v['n_runs'] - v['n_physically_valid']} of "
                    f"{v['n_runs']} runs (normal force down to {num(v['min_normal_force_N'], 0, 'N')}, friction "
                    f"|F|/N needed up to {num(v['max_friction_utilisation_no_slip'], spec='.3g')} on no-slip "
                    f"ground against 1, wheel speed {num(v['max_relative_wheel_speed_rad_s'], 1, 'rad/s')} against "
                    f"{num(v['no_load_wheel_speed_rad_s'], 1, 'rad/s')})" for n, v in bad])
        + ". Those runs are drawn faded and are no results; under the physical model, which enforces the limits, "
        "the same cases give the outcomes in the appendix."
    )


def _conclusion(rep: Report, B: Bundle) -> None:
    rep.section("Conclusion")
    main = B.main
    pm = B.study["criterion"]["readings"][main]
    cp, cq = _claim_counts(B, main, "paper"), _claim_counts(B, main, "physical")
    items = [
        f"The main reading, chosen by the stated criterion, is the {rl(main)}. Under it the paper's model "
        f"reproduces {pm['n_outcomes_paper']} of {pm['n_outcomes']} reported outcomes and the physical model "
        f"{pm['n_outcomes_physical']}.",
        f"Of its {cp['total']} claims, under the paper's model {cp['holds']} hold, {cp['fails']} fail, "
        f"{cp['not_evaluated']} cannot be evaluated and {cp['calibrated']} are calibrated; under the physical model "
        f"{cq['holds']}, {cq['fails']}, {cq['not_evaluated']} and {cq['calibrated']}.",
    ]
    missed = _missed(B, main, "physical")
    if missed:
        items.append("What does not reproduce: " + and_list(missed) + ".")
    bad = _best_invalid(B)
    if bad is not None:
        items.append(f"No reading reproduces more of the paper with physically valid runs; the {rl(bad[0])} "
                     "reproduces more only with runs outside its model's validity.")
    if B.envelope is not None:
        items.append(_envelope_clause(B))
    rep.bullets(items)


# --------------------------------------------------------------------------- #
# appendices                                                                   #
# --------------------------------------------------------------------------- #


def _claims_appendix(rep: Report, B: Bundle) -> None:
    ids = list(dict.fromkeys(c["id"] for c in B.claims if not c["id"].startswith("s5-")))
    by = {(c["id"], c["interpretation"]): c for c in B.claims}
    rows, hl = [], {}
    for i, cid in enumerate(ids):
        first = next(c for c in B.claims if c["id"] == cid)
        row = [f"<font size=6.5><b>{cid}</b></font><br/>{first['text']} <i>({first['source']})</i>"]
        for j, n in enumerate(B.interps):
            c = by.get((cid, n))
            if c is None:
                row.append("not run")
                continue
            detail = plain(_margin_text(c) or c["evidence"], B.interps)
            if c["status"] == "calibrated" and c.get("calibrated_by"):
                detail = f"calibrated: {plain(c['calibrated_by'], B.interps)}. " + detail
            if c.get("run_length_status") not in (None, c["status"]):
                detail += f" [over {c['run_length_s']:g} s: {STATUS_TEXT[c['run_length_status']]}]"
            q = B.claim(cid, n, "physical")
            phys = "" if q is None else f"<br/>physical: <b>{STATUS_TEXT[q['status']]}</b>"
            row.append(f"<b>{STATUS_TEXT[c['status']]}</b><br/><font size=6>{detail}</font>{phys}")
            hl[(i, j + 1)] = STATUS_COLOUR[c["status"]]
        rows.append(row)
    rep.table(
        ["claim"] + [rs(n) for n in B.interps],
        rows,
        "Every claim under every reading, paper's model: identifier, verdict and margins (signed, positive when "
        "the condition is met; a run that fell has no settling time); outcome claims over the long horizon, the "
        "run-length verdict in brackets where it differs; below, the verdict under the physical model.",
        col_widths=[2.4] + [2.0] * len(B.interps),
        highlight=hl,
    )
    changes = B.study.get("verdict_changes", [])
    if changes:
        rep.paragraph(
            "Verdicts that change from the paper's model to the physical one: "
            + "; ".join(f"{c['id']} under the {rl(c['interpretation'])} ({STATUS_TEXT[c['paper']]} to "
                        f"{STATUS_TEXT[c['physical']]})" for c in changes) + ".", small=True)


def _outcome_grid(rep: Report, B: Bundle) -> None:
    ctrls = [c for c in B.controllers if any(B.rec(n, c, s) for n in B.interps for s in B.surfaces)]
    rows: list[list[str]] = []
    hl: dict[tuple[int, int], str] = {}
    effects = {(e["interpretation"], e["controller"], e["surface"]): e for e in B.study.get("model_comparison", [])}
    reports = _paper_reports(B)
    for n in B.interps:
        for c in (c for c in ctrls if any(B.rec(n, c, s) for s in B.surfaces)):
            row = [f"<b>{rs(n)}</b>" + (" (main)" if n == B.main else ""), label(c)]
            for j, s in enumerate(B.surfaces):
                r = B.rec(n, c, s)
                if r is None:
                    row.append("not run")
                    continue
                lin = r.get("linearly_stable")
                lin_txt = "" if lin is None else ("; linear: stable" if lin else "; linear: <b>unstable</b>")
                want = reports.get(f"{c}/{s}")
                paper = "" if want is None else f" (paper: {want})"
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
        f"Outcome from rest at {B.tilt}, every controller, surface and reading, paper's model: recovered (green; "
        "settling time t_s to 2 %), fell (red) or outside the model's validity (grey, with the first time of each "
        "violation: no result)" + (f"; what happens by {lh:g} s if it differs" if lh else "")
        + "; the closed loop's linear stability at the surface's traction slope; below, the physical model. In "
        "brackets: the outcome the paper reports.",
        col_widths=[1.3, 1.2] + [2.4] * len(B.surfaces),
        highlight=hl,
    )


def _metrics_table(rep: Report, B: Bundle, interp: str) -> None:
    rows, hl = [], {}
    notes = False
    for i, r in enumerate(x for x in B.metrics if x["interpretation"] == interp):
        rw_note = r["controller"] not in ("reaction_wheel", "robust") and r["peak_rw_torque_Nm"] > 0
        notes |= rw_note
        rows.append([
            label(r["controller"]), surface_label(r["surface"]), _mark(r), num(r["overshoot_pct"], 1),
            num(r["settling_time_s"], missing=NOT_SETTLED), num(r["settling_time_5pct_s"], missing=NOT_SETTLED),
            num(r["final_tilt_deg"], 3), num(r["peak_drive_torque_Nm"], 1),
            num(r["peak_rw_torque_Nm"], 2) + ("<super>b</super>" if rw_note else ""),
            num(r.get("linear_abscissa_per_s"), 3),
        ])
        hl[(i, 2)] = _outcome_colour(r)
    invalid = any(r.get("physically_valid") is False for r in B.metrics if r["interpretation"] == interp)
    rep.table(
        ["controller", "surface", "outcome", "overshoot (%)", "t_s 2 % (s)", "t_s 5 % (s)", "final tilt (deg)",
         "peak drive torque (N m)", "peak RW torque (N m)", "max Re(eig)<super>a</super> (1/s)"],
        rows,
        f"Tilt response from {B.tilt}, {rl(interp)}, paper's model. <super>a</super> Largest real part of the "
        "closed-loop eigenvalues linearised at the surface's traction slope (negative: stable)."
        + (" Grey: the run leaves the model's validity (first time of each violation): its numbers are no result."
           if invalid else "")
        + (" <super>b</super> Controllers that do not use the RW still see its gear-friction torque (the RW "
           "spins with the body), so their RW torque is small but not zero." if notes else ""),
        col_widths=[1.2, 1.1, 1.4, 0.8, 0.7, 0.7, 0.8, 0.8, 0.8, 0.9],
        highlight=hl,
    )


def _other_readings_figures(rep: Report, B: Bundle) -> None:
    surfaces = [s for s in ("no_slip", "ice", "frictionless") if s in B.surfaces]
    for n in [n for n in B.interps if n != B.main]:
        panels = [(surface_label(s), [r for r in (B.run(n, c, s) for c in B.controllers) if r is not None])
                  for s in surfaces]
        panels = [p for p in panels if p[1]]
        if not panels:
            continue
        fig, window = fg.tilt_panels(panels, height_in=2.7)
        runs = [r for _, x in panels for r in x]
        traces = [fg.trace(r) for r in runs]
        cap = Caption(f"Tilt from rest at {B.tilt} of every controller on the three surfaces, {rl(n)}, paper's "
                      "model.").see(_see_reading(B, n))
        cap.window(window, max(float(r.t[-1]) for r in runs), len(fig.axes) > len(panels))
        for s, x in panels:
            cap.coinciding(fg.coinciding(x, "theta_deg", 0.05, window), f"tilt responses on {s}",
                           "the same saturated torque acts on both", "deg")
        cap.falls(traces)
        _invalid(cap, traces)
        rep.figure(fig, cap.text(), 1.0)
        _metrics_table(rep, B, n)


def _see_reading(B: Bundle, n: str) -> str:
    v = _validity_row(B, n)
    r = B.study["criterion"]["readings"][n]
    if v is not None and v["n_physically_valid"] == 0:
        return f"every run leaves the model's validity at once, so none of its {v['n_runs']} runs is a result"
    return f"{r['n_outcomes_paper']} of the {r['n_outcomes']} reported outcomes hold with valid runs"


def _readings_appendix(rep: Report, B: Bundle) -> None:
    st = B.study
    rows = []
    for k in CHOICE_LABELS:
        row = [CHOICE_LABELS[k]]
        for n in B.interps:
            r = st["readings"][n]
            row.append(f"<b>{r['choices'][k]}</b>: {plain(r['rationale'].get(k, ''), B.interps)}")
        rows.append(row)
    budgets = st["budgets"]
    for k in dict.fromkeys(k for n in B.interps for k in budgets[n]):
        lab = BUDGET_LABELS.get(k, k.replace("_", " ")).format(tilt=B.tilt)
        rows.append([lab] + [num(budgets[n].get(k), 3 if k.endswith("Nms") else 2) for n in B.interps])
    per = st["criterion"]["readings"]
    rows.append(["consistent with the text"]
                + [("yes" if per[n]["consistent_with_text"] else "no") + f": {plain(per[n]['consistency'])}"
                   for n in B.interps])
    rep.table(
        ["choice"] + [rs(n) for n in B.interps],
        rows,
        "The readings of Table 1's actuator numbers, their reasons and the torque and impulse budgets they give "
        "(necessary conditions from the linearised physics).",
        col_widths=[1.6] + [2.4] * len(B.interps),
    )
    _validity_table(rep, B)


def _validity_table(rep: Report, B: Bundle) -> None:
    """Per reading: what its runs need of the ground and motor (paper's model), and the outcomes under the physical."""
    per = B.study["criterion"]["readings"]
    rows, hl = [], {}
    for n in B.interps:
        v = _validity_row(B, n)
        if v is None:
            continue
        w0 = v["no_load_wheel_speed_rad_s"]
        flights = [r for r in B.physical if r["interpretation"] == n and (r.get("flight_time_s") or 0) > 0]
        rows.append([
            f"<b>{rs(n)}</b>" + (" (main)" if n == B.main else ""), f"{v['min_normal_force_N']:.0f}",
            num(v["max_friction_utilisation_no_slip"], 2),
            f"{v['max_relative_wheel_speed_rad_s']:.1f} / " + num(w0, 1, missing="unlimited"),
            f"{v['n_physically_valid']} of {v['n_runs']}", f"{per[n]['n_outcomes_physical']} of {per[n]['n_outcomes']}",
            str(len(flights)),
        ])
        if v["n_physically_valid"] < v["n_runs"]:
            hl[(len(rows) - 1, 4)] = INVALID_COLOUR
    if rows:
        rep.table(
            ["reading", "smallest N (N)", "largest |F|/N needed on no-slip", "largest wheel speed relative to the "
             "body / no-load speed (rad/s)", "physically valid runs (paper's model)", "outcomes under the physical "
             "model", "physical runs with flight"],
            rows,
            "What each reading's runs need of the ground and the motor under the paper's model, against N > 0, "
            "|F|/N <= 1 on the no-slip floor and the back-EMF no-load speed; and what the physical model, which "
            "enforces them, makes of the reported outcomes.",
            col_widths=[1.5, 0.9, 1.1, 1.5, 1.1, 1.1, 0.9],
            highlight=hl,
        )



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
            act_words = "with the drive alone" if act == "drive" else "with the RW"
            out.append(
                (f"from {ok[0]['peak_drive_torque_Nm']:g} N m" if ok
                 else f"not up to {pts[-1]['peak_drive_torque_Nm']:g} N m") + f" {on(s)} {act_words}"
            )
    if not out:
        return ""
    return (
        f"With Table 1's gear friction, some admissible input recovers from {B.tilt} (the any-input frontier, by "
        "optimal control) at these peak drive torques: " + "; ".join(out) + "."
    )


FRONTIER_METHODS = {
    "ocp_max_tilt": "optimal control",
    "linear_unstable_mode_impulse": "linear unstable-mode impulse bound",
    "constant_max_current_rk4": "constant maximum current",
    "recovery_bisection_sim": "bisection on the simulated recovery",
}
"""The frontier's methods in words (an unknown one: its name in words)."""


def _method_words(method: str) -> str:
    return FRONTIER_METHODS.get(method, plain_words(method))


def _frontier_part(rep: Report, B: Bundle) -> None:
    if not B.frontier:
        return
    K_fM = float(B.spec["robot"]["K_fM"])
    readings = {}
    for n in B.interps:
        pl = B.study["readings"][n]["plant"]
        readings[rs(n)] = (float(pl["k_drive"]) * float(pl["i_max_drive"]), float(pl["b_drive"]) / (2 * K_fM))
    methods = sorted({r["method"] for r in B.frontier})
    rep.figure(
        fg.recoverability_map(B.frontier, readings, abs(B.spec["initial_tilt_deg"])),
        f"Recoverability map. Shading: the largest tilt from rest from which some admissible input recovers "
        f"(the any-input frontier); red line: {B.tilt}. Stars: the named readings at their peak drive torque and "
        "drive gear friction (as a multiple of two drive trains of Table 1's K_f,M). Markers: where each "
        f"controller recovers from {B.tilt} (filled) or not (open). Methods: "
        + and_list([_method_words(m) for m in methods]) + ".",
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
    _frontier_physics_table(rep, B)


def _frontier_physics_table(rep: Report, B: Bundle) -> None:
    """The any-input frontier with the physical constraints beside the paper's model (frontier.json)."""
    if not B.frontier_physical:
        return
    key = ("surface", "actuators", "interpretation", "peak_drive_torque_Nm", "gear_friction_scale")
    free = {tuple(r[k] for k in key): r["max_recovered_tilt_deg"] for r in B.frontier
            if r["controller"] == "any_input" and r["method"] == "ocp_max_tilt"}
    rows, lower = [], []
    for r in sorted(B.frontier_physical, key=lambda r: (r.get("interpretation") or "", r["surface"], r["actuators"])):
        f, c = free.get(tuple(r[k] for k in key)), r["max_recovered_tilt_deg"]
        w0 = (r.get("limits") or {}).get("no_load_wheel_speed_rad_s")
        if r.get("interpretation") is None:
            if f is not None and c is not None and c < f - 0.05:
                lower.append(r)
            continue
        rows.append([reading_label(r["interpretation"]), surface_label(r["surface"]), r["actuators"], num(f, 2),
                     num(c, 2),
                     ", ".join(x.replace("_", " ") for x in r["constraints"]), num(w0, 1, missing="none")])
    if rows:
        rep.table(
            ["reading", "surface", "actuators", "paper's model (deg)", "with physics (deg)", "constraints",
             "no-load wheel speed (rad/s)"],
            rows,
            "Largest recoverable tilt from rest by any admissible input on each named reading's plant, under the "
            "paper's model and with the physical constraints (frontier.json records with constraints): the wheels "
            "keep contact (lift off), on no-slip ground the friction stays within the floor's coefficient of 1 "
            "(friction), and the wheel speed relative to the body within the reading's no-load speed (wheel speed). "
            "A constraint only removes inputs, so the second value cannot exceed the first.",
            col_widths=[1.2, 1.1, 0.9, 1.1, 1.1, 2.2, 1.1],
        )
    grid = [r for r in B.frontier_physical if r.get("interpretation") is None]
    if grid:
        first: dict[tuple[str, str], float] = {}
        for r in lower:
            k = (r["surface"], r["actuators"])
            first[k] = min(first.get(k, r["peak_drive_torque_Nm"]), r["peak_drive_torque_Nm"])
        where = [f"{surface_label(s_)} {act} from {t:g} N m" for (s_, act), t in sorted(first.items())]
        rep.paragraph(
            f"On the grid (Table 1's gear friction, {len(grid)} points), where the drive keeps the main reading's "
            "supply and current limit so that its no-load speed falls as 1 / peak torque, the constraints lower the "
            f"frontier by more than 0.05 deg at {len(lower)} points" + (": " + and_list(where) if where else "") + "."
        )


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
            ["surface", "actuators", "peak drive torque (N m)"] + [_method_words(m) for m in methods],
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
            [rs(n), surface_label(s_), act] + [num(cell.get((n, s_, act, c, m)), 2, missing="-") for c, m in cols]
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
                rs(d["interpretation"]) if d.get("interpretation") else "grid",
                f"{d['peak_drive_torque_Nm']:g}",
                f"{d['gear_friction_scale']:g}",
                d["controller"].replace("_", " "),
                num(d["value_deg"], 2),
                num(d["any_input_deg"], 2),
                plain(d["reason"], B.interps),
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
                "why they differ",
            ],
            rows,
            f"Where a cross-check or the bisection differs from the optimal-control frontier by more than 5 % "
            f"({len(dis)} points).",
            col_widths=[1.0, 0.8, 0.9, 0.6, 0.6, 1.1, 0.7, 0.7, 3.2],
        )



def _errata(rep: Report, B: Bundle) -> None:
    st = B.study
    rep.section("Typographical errors in the printed equations")
    rows = []
    for e in st["errata"]:
        check = "-"
        if e.get("checked"):
            check = (
                f"printed form off by up to {100 * e['max_relative_discrepancy']:.0f} %; dimensionally consistent: "
                f"printed {'yes' if e['printed_dimensionally_consistent'] else 'no'}, corrected "
                f"{'yes' if e['corrected_dimensionally_consistent'] else 'no'}"
            )
        rows.append([f"<b>{symbols(e['location'])}</b>", symbols(e["printed"]), symbols(e["corrected"]),
                     symbols(e["reason"]), check])
    rep.table(
        ["where", "printed", "corrected", "why", "numerical check"],
        rows,
        "Errata. Each printed form is coded as printed and compared with the derived model at "
        "random states; the dimensional check scales mass, length and time.",
        col_widths=[1.1, 2.0, 2.0, 2.2, 1.4],
    )


def _checks(rep: Report, B: Bundle) -> None:
    st = B.study
    rep.section("Numerical checks")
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
                "yes" if c["same_outcome"] else "no",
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
            f"RK4 with {ic[0]['substeps']} steps per sample against the same method with "
            f"{ic[0]['reference_substeps']} (the reference), {rl(B.main)}; the observed order is "
            "log2 of the ratio of the errors at 1x and 2x the steps (4 expected above round-off)."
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
                "yes" if c["same_outcome"] else "no",
            ]
            for c in sc
        ]
        rep.table(
            ["controller", "surface", "fast rate (Hz)", "max |d theta| (deg)", "same outcome"],
            rows,
            f"The {rl(B.main)}'s runs with the controller sampled {sc[0]['rate_hz'] / st['sim']['control_rate_hz']:g} "
            f"times faster than the study's {st['sim']['control_rate_hz']:g} Hz.",
            col_widths=[1.4, 1.4, 1.0, 1.2, 1.0],
        )

def _weights(rep: Report, B: Bundle) -> None:
    st = B.study
    rep.section("Tuned weights and gains")
    rows = []
    for n in B.interps:
        for name, d in st["designs"][n].items():
            t = st["tuning"].get(n, {}).get(name, {})
            rows.append(
                [
                    rs(n),
                    label(name),
                    symbols(", ".join(d["state_names"])),
                    "q = "
                    + ", ".join(f"{v:.3g}" for v in d["q"])
                    + "<br/>r = "
                    + ", ".join(f"{v:.3g}" for v in d["r"]),
                    "<br/>".join("[" + ", ".join(f"{v:.3g}" for v in row) + "]" for row in d["K"]),
                    ", ".join(_pole(v) for v in d["poles"]),
                    ", ".join(surface_label(x) for x in t.get("surfaces", []))
                    + f"<br/>J = {num(t.get('cost'), 3)}{_tuning_validity(t)}",
                ]
            )
    rep.table(
        ["reading", "controller", "state", "weights", "LQR gain K (u = -K x)", "design poles", "tuned on"],
        rows,
        "LQR weights (from the seeded weight search), gains and poles of the design model. 'tuned on': the surfaces "
        "of the weight search, its cost, whether the tuned loop is physically valid on each (contact, the floor's "
        "friction, the motor's no-load speed) and the weights at an edge of the search box (binding: the cost "
        "falls beyond it, so the box, not the objective, set that weight).",
        col_widths=[1.2, 1.25, 1.3, 1.4, 1.9, 1.7, 1.0],
    )


def _tuning_validity(t: Mapping[str, Any]) -> str:
    """The tuning record's validity and box edges, as lines of the 'tuned on' cell (an older record says so)."""
    if "valid_on" not in t:
        lo, hi = t.get("log10_bounds", (None, None))
        return (f"<br/>earlier search (box log10 w in [{num(lo, 0)}, {num(hi, 0)}], validity not scored, "
                "not re-tuned)")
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
        "closes the paper's 4-state vector (x' = -a theta' / m_T).",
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
        "<b>Friction laws.</b> Eq. 2 is applied as sign(v) g(|v|), which differentiates correctly at v_r = 0.",
    ]
    for s in st["skipped"]:
        out.append(
            f"<b>{label(s['controller'], capitalise=True)}</b> is not available under the {rl(s['interpretation'])}: "
            f"its design failed ({_design_failure(s['reason'])})."
        )
    return out



def _design_failure(reason: str) -> str:
    """A design failure in words (the record keeps the exception; a page never shows it)."""
    if "Singular" in reason or "LinAlg" in reason:
        return "a singular matrix: the design problem has no solution on this plant"
    return reason.split(":", 1)[-1].strip() or "no solution"


def _provenance(rep: Report, B: Bundle) -> None:
    rep.section("Provenance")
    prov = B.session["provenance"]
    sp = B.spec
    vers = ", ".join(f"{k} {v}" for k, v in prov["versions"].items() if v)
    rep.paragraph(
        f"Computed at commit {prov['git_commit'][:12]} on {prov['created_utc']} (UTC) with Python "
        f"{prov['python']} on {prov['platform']}; {vers}. The study: {len(sp['interpretations'])} readings, "
        f"{len(sp['controllers']) + len(sp['extras'])} controllers, {len(sp['surfaces'])} surfaces, from "
        f"{B.tilt}" + (" (quick build: shortened checks and Section 5 runs)" if B.study["quick"] else "")
        + f"; it took {B.session['wall_s']:.0f} s of wall time. The bundle holds the run records, the claims, "
        "the study's choices and checks, every run's time series"
        + (", the Section 5 replica" if B.section5 is not None else "")
        + (", the recoverability frontier" if B.frontier else "")
        + "; this report is a function of those files alone.",
        small=True,
    )


def _how_to_reproduce(rep: Report, B: Bundle) -> None:
    rep.section("How to reproduce")
    name = B.spec["output_name"]
    rep.code(
        "nox -s reproduce_paper            # this study: runs, claims, frontier, Section 5, this PDF\n"
        "nox -s reproduce_paper -- --quick # the quick build that CI runs\n"
        "nox -s envelope                   # the fine actuator envelope (this report shows it when published)\n"
        f"nox -s report -- {name:<16} # re-render this PDF from its saved bundle, without simulating\n"
        f"bundle: reports/out/{name}/ (metrics.json, claims.json, study.json, runs/*.npz, curves.npz)"
    )


# --------------------------------------------------------------------------- #
# the report                                                                   #
# --------------------------------------------------------------------------- #


def render(bundle_dir: str | Path) -> Report:
    """The reproduce_paper report of the bundle in ``bundle_dir`` (files only)."""
    B = Bundle(Path(bundle_dir))
    prov = B.session["provenance"]
    title = "Balancing on low traction: a reproduction of Jones and Stol (ACRA 2010)"
    if B.spec["name"] != "paper":
        title = f"Study '{B.spec['name']}': " + title
    rep = Report(
        title,
        f"Reproduction study, commit {prov['git_commit'][:12]}, {prov['created_utc']}"
        + (" (quick build: shortened checks and Section 5 runs)" if B.study["quick"] else ""),
    )
    _abstract(rep, B)
    _introduction(rep, B)
    _method(rep, B)
    rep.section("Results")
    rep.subsection("The readings of Table 1 and the main one")
    _readings_summary(rep, B)
    rep.subsection(f"The main result: who recovers where ({rl(B.main)})")
    _main_outcomes(rep, B)
    _tilt_figures(rep, B)
    _more_main_figures(rep, B)
    rep.subsection("The paper's claims")
    _claims_table(rep, B)
    _other_readings_text(rep, B)
    if B.frontier:
        rep.subsection("What any controller could do: the recoverability frontier")
        sentence = _frontier_sentence(B)
        if sentence:
            rep.paragraph(sentence)
        _frontier_part(rep, B)
    if B.envelope is not None:  # the actuator envelope (reports.envelope draws it for both reports)
        rep.subsection("Which actuators reproduce Figs. 5-9: the envelope")
        add_envelope(rep, B.envelope, B.envelope_source, B.main)
    if B.section5 is not None:
        rep.subsection("Section 5 on the rig")
        _section5_summary(rep, B)
    _discussion(rep, B)
    _conclusion(rep, B)
    rep.appendices()
    rep.section("Claims by reading: identifiers, verdicts and margins")
    _claims_appendix(rep, B)
    rep.section("Outcomes and metrics of every run")
    _outcome_grid(rep, B)
    _metrics_table(rep, B, B.main)
    if len(B.interps) > 1:
        rep.section("The other readings")
        _other_readings_figures(rep, B)
    rep.section("The readings of Table 1: choices, reasons, budgets")
    _robot_table(rep, B)
    _readings_appendix(rep, B)
    rep.section("Friction law")
    _friction_figure(rep, B)
    _errata(rep, B)
    _checks(rep, B)
    rep.section("Modelling choices and deviations from the paper")
    rep.bullets(_deviations(B))
    _weights(rep, B)
    if B.section5 is not None:
        rep.section("Section 5 replica: the test rig, 50 Hz control and sensor errors")
        s5 = [c for c in B.claims if c["id"].startswith("s5-")]
        add_section5(rep, B.section5, s5)
        add_section5_comparison(rep, B.section5, B.section5_alternatives, s5)
    _provenance(rep, B)
    _how_to_reproduce(rep, B)
    return rep


def _section5_summary(rep: Report, B: Bundle) -> None:
    """Section 5's verdicts in one paragraph; the replica itself is an appendix."""
    s5 = [c for c in B.claims if c["id"].startswith("s5-")]
    n = {st: [c for c in s5 if c["status"] == st] for st in STATUS_TEXT}
    rep.paragraph(
        f"Sec. 5 of the paper tests a reaction-wheel controller on a rig (the robot held on its axle, 50 Hz control, "
        f"sensor errors) and on no-slip ground. Its replica (an appendix) evaluates {len(s5)} claims under the "
        f"{rl(B.study.get('section5_interpretation') or B.main)}: {len(n['holds'])} hold, {len(n['fails'])} fail "
        f"and {len(n['not_evaluated'])} cannot be evaluated"
        + (" (in the quick build the 10-minute runs are shortened, so the claims about them are not evaluated)"
           if B.section5.get("quick") else "")
        + ". " + ("Failing: " + "; ".join(f"'{t.rstrip('.')}'" for t in dict.fromkeys(c["text"] for c in n["fails"]))
                  + "." if n["fails"] else "")
    )

