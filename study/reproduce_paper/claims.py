"""The claims of Secs. 3-4 and 6 of the paper, each evaluated from the saved run records.

A claim is a function of the ``metrics.json`` records of one interpretation
(one record per controller x surface, see :func:`study.reproduce_paper.runner.metrics_record`);
its verdict is computed, never written by hand.  Every verdict has a
``status``:

- ``"holds"`` / ``"fails"``: evaluated, and the claim is an independent test;
- ``"not_evaluated"``: a precondition of the claim's words fails (for example
  "the RW overshoots significantly on ice" when the RW does not recover on ice);
- ``"calibrated"``: evaluated, but the reading was chosen to make it true, so
  it is no test (the RW's 30 N m under a gear ratio taken from that 30 N m; the
  claims the main-reading criterion of :mod:`study.reproduce_paper.criterion` uses).

``holds`` is ``True``/``False`` where evaluated (also for calibrated claims) and
``None`` otherwise.  Vague words of the paper get explicit thresholds
(:data:`THRESHOLDS`, printed in the report); every threshold or comparison
verdict lists its margins (:class:`Margin`: value, threshold, and the signed
distance, positive when the condition is met).

"Stable" and "unstable" claims are tested by the closed loop's linear
stability at each surface's traction slope (record key
``linear_abscissa_per_s``, from :mod:`twr.robust.eigen`), separately from
"recovers from the initial tilt" (record key ``recovered``, the criterion of
:mod:`study.common.recovery`).

**Under each plant model.**  Every claim is evaluated on the records of one
reading under one plant model (record key ``model``: ``"paper"`` or
``"physical"``, :mod:`study.reproduce_paper.runner`); its record names the model.
A run outside its model's validity (``physically_valid`` false: lift-off,
friction beyond the floor's, wheel speed beyond the no-load speed) is no result:
a claim that needs it is ``not_evaluated`` under that model, with the violations
as evidence (eigenvalue claims do not read runs and are not affected).

**Horizon.**  Outcome claims (recovers, falls) are judged over the long horizon
of the records' ``long_*`` keys when they have them (30 s in the paper study:
long enough to show a slow instability); the verdict at the study's run length
is kept beside it (``run_length_status``, ``run_length_holds``, ``run_length_evidence``).

**Resolution.**  A difference of settling times within the metric's resolution
(:func:`settling_resolution`: two sample periods, or the change of the difference
between the 2 % and the 5 % band if larger) decides nothing: such a verdict is
``not_evaluated``, not a pass.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from study.common.records import EARLY_WINDOW_S, LINEAR_STABILITY_TOL_PER_S, SATURATION_FRACTION

__all__ = [
    "Claim",
    "CLAIMS",
    "THRESHOLDS",
    "STATUSES",
    "Margin",
    "Verdict",
    "NotEvaluated",
    "evaluate_claims",
    "calibration_reason",
    "claim_record",
    "settling_resolution",
    "OUTCOME_KEYS",
]

THRESHOLDS = {
    "significant_overshoot_pct": 10.0,  # "significant overshoot": >= 10 % of the initial tilt
    "visible_tilt_error_pct": 1.0,  # "the error in tilt angle at the completion": >= 1 % of the initial tilt
    "early_window_s": EARLY_WINDOW_S,  # "in the initial 0.02 s" (Sec. 4.1)
    "rw_torque_Nm": 30.0,  # "an additional 30 N m" (Sec. 4.1)
    "rw_torque_tolerance": 0.2,  # "about": within +-20 %
    "saturation_fraction": SATURATION_FRACTION,  # a current counts as saturated at >= 99.9 % of its limit
    "linear_stability_tol_per_s": LINEAR_STABILITY_TOL_PER_S,  # |max Re(eig)| below: marginal
}

STATUSES = ("holds", "fails", "not_evaluated", "calibrated")

PAPER_CONTROLLERS = ("baseline", "low_friction", "reaction_wheel")
NEW_CONTROLLERS = ("low_friction", "reaction_wheel")
NAMES = {"baseline": "baseline", "low_friction": "low-friction", "reaction_wheel": "RW"}
SURFACE_NAMES = {"no_slip": "no-slip", "ice": "ice", "frictionless": "frictionless"}

Record = Mapping[str, Any]
Table = Mapping[tuple[str, str], Record]  # (controller, surface) -> metrics record, one interpretation


class NotEvaluated(Exception):
    """Raised by a check whose precondition fails; the message says which."""


@dataclass(frozen=True)
class Margin:
    """One quantity of a verdict against its threshold.

    ``sense`` is the condition that makes the claim hold: ``value >= threshold``
    (``">="``) or ``value <= threshold`` (``"<="``).  :attr:`margin` is signed,
    positive when the condition is met.  ``resolution`` is what the metric can
    resolve (same unit): a finite margin within it (``|margin| <= resolution``)
    decides nothing (:attr:`decided` is false).
    """

    quantity: str
    value: float
    threshold: float
    sense: str
    unit: str = ""
    resolution: float = 0.0

    def __post_init__(self) -> None:
        if self.sense not in (">=", "<="):
            raise ValueError(f"Margin.sense must be '>=' or '<=', got {self.sense!r}")

    @property
    def margin(self) -> float:
        return self.value - self.threshold if self.sense == ">=" else self.threshold - self.value

    @property
    def met(self) -> bool:
        return self.margin >= 0

    @property
    def decided(self) -> bool:
        """Whether the margin is beyond the metric's resolution (an infinite margin always is)."""
        return math.isinf(self.margin) or abs(self.margin) > self.resolution

    def text(self) -> str:
        u = f" {self.unit}" if self.unit else ""
        res = "" if self.decided else f", within the resolution {self.resolution:.3g}{u}"
        return (
            f"{self.quantity} {_num(self.value)}{u} against {self.sense} {_num(self.threshold)}{u} "
            f"(margin {self.margin:+.3g}{u}{res})"
        )

    def record(self) -> dict[str, Any]:
        return {
            "quantity": self.quantity,
            "value": self.value,
            "threshold": self.threshold,
            "sense": self.sense,
            "unit": self.unit,
            "margin": self.margin,
            "resolution": self.resolution,
            "decided": self.decided,
        }


def _num(x: float) -> str:
    return "inf" if math.isinf(x) else f"{x:.3g}"


@dataclass(frozen=True)
class Verdict:
    """The outcome of one check: ``holds`` and its evidence (text and margins).

    ``resolved`` is false when no margin fails beyond its resolution but some lies within it: the metric
    cannot tell, and the claim is ``not_evaluated``.
    """

    holds: bool
    evidence: str
    margins: tuple[Margin, ...] = ()
    resolved: bool = True


@dataclass(frozen=True)
class Claim:
    """A claim of the paper and how to check it.

    ``kind`` is ``"outcome"`` (recovers or falls from the initial tilt),
    ``"linear"`` (closed-loop eigenvalues), ``"comparison"`` (settling times,
    final errors) or ``"threshold"`` (a number against a stated threshold).
    """

    id: str
    text: str
    source: str
    kind: str
    check: Callable[[Table], Verdict] = field(repr=False)


# --------------------------------------------------------------------------- #
# helpers on records                                                           #
# --------------------------------------------------------------------------- #


def _ts(r: Record, key: str = "settling_time_s") -> float:
    """Settling time (2 %, or the band of ``key``); +inf if the run fell or never settled."""
    return math.inf if r["fell"] or r.get(key) is None else float(r[key])


def settling_resolution(fast: Record, slow: Record) -> float:
    """What a settling-time difference ``t_s(slow) - t_s(fast)`` can resolve (s).

    Two sample periods (each settling time is a sample time), or, if larger, how
    much the difference changes between the 2 % and the 5 % band: an ordering that
    the choice of band can change is not the paper's.  Zero when either run never
    settles (an infinite difference is decided).
    """
    d2 = _ts(slow) - _ts(fast)
    if math.isinf(d2):
        return 0.0
    dt = 1.0 / float(fast.get("control_rate_hz") or slow.get("control_rate_hz") or 1000.0)
    d5 = _ts(slow, "settling_time_5pct_s") - _ts(fast, "settling_time_5pct_s")
    return max(2.0 * dt, abs(d2 - d5) if math.isfinite(d5) else math.inf)


def _ok(r: Record) -> bool:
    """Recovered from the initial tilt (study.common.recovery: not fallen, within 1 deg at the end)."""
    return bool(r["recovered"])


def _outcome(r: Record) -> str:
    if r["fell"]:
        return f"fell at {r['t_fall_s']:.2f} s"
    if not r["recovered"]:
        return f"upright, not recovered (final tilt {r['final_tilt_deg']:.2f} deg)"
    if r["settling_time_s"] is None:
        return "recovered, not settled within 2 %"
    return f"recovered, t_s = {r['settling_time_s']:.2f} s, overshoot {r['overshoot_pct']:.1f} %"


def _who(c: str, s: str | None = None) -> str:
    return NAMES.get(c, c) + ("" if s is None else f" on {SURFACE_NAMES.get(s, s)}")


def _require_recovered(table: Table, pairs: Sequence[tuple[str, str]], why: str) -> None:
    bad = [(c, s) for c, s in pairs if not _ok(table[c, s])]
    if bad:
        raise NotEvaluated(f"{why}: " + "; ".join(f"{_who(c, s)} {_outcome(table[c, s])}" for c, s in bad))


def _faster(table: Table, fast: tuple[str, str], slow: tuple[str, str]) -> Margin:
    """``t_s(slow) - t_s(fast) >= 0``: the margin is the settling-time gain (s), with its resolution."""
    f, sl = table[fast], table[slow]
    return Margin(f"t_s({_who(*slow)}) - t_s({_who(*fast)})", _ts(sl) - _ts(f), 0.0, ">=", "s",
                  resolution=settling_resolution(f, sl))


def _verdict(margins: Sequence[Margin], evidence: str) -> Verdict:
    failed = any(not m.met and m.decided for m in margins)
    undecided = any(not m.decided for m in margins)
    return Verdict(
        not failed and not undecided,
        evidence + ("; " if evidence else "") + "; ".join(m.text() for m in margins),
        tuple(margins),
        resolved=failed or not undecided,
    )


def _recovery_verdict(table: Table, expected: Mapping[tuple[str, str], bool]) -> Verdict:
    parts = [f"{_who(c, s)}: {_outcome(table[c, s])}" for c, s in expected]
    return Verdict(all(_ok(table[k]) == want for k, want in expected.items()), "; ".join(parts))


def _linear(table: Table, pairs: Sequence[tuple[str, str]], stable: bool) -> Verdict:
    tol = THRESHOLDS["linear_stability_tol_per_s"]
    margins = []
    for c, s in pairs:
        a = table[c, s]["linear_abscissa_per_s"]
        if a is None:
            raise NotEvaluated(f"no linear model for {_who(c, s)}")
        q = f"max Re(eig) {_who(c, s)}"
        margins.append(Margin(q, float(a), -tol, "<=", "1/s") if stable else Margin(q, float(a), tol, ">=", "1/s"))
    return _verdict(margins, "closed loop linearised at the surface's traction slope")


# --------------------------------------------------------------------------- #
# the checks                                                                   #
# --------------------------------------------------------------------------- #


def _c_baseline_unstable_frictionless(t: Table) -> Verdict:
    return _linear(t, [("baseline", "frictionless")], stable=False)


def _c_baseline_falls_frictionless(t: Table) -> Verdict:
    return _recovery_verdict(t, {("baseline", "frictionless"): False})


def _c_baseline_deteriorates(t: Table) -> Verdict:
    # "deteriorates with decreasing friction and on frictionless terrain the system is unstable": the baseline
    # still recovers on no-slip and on ice, and settles more slowly on ice.
    ns, ice = t["baseline", "no_slip"], t["baseline", "ice"]
    rec = _recovery_verdict(t, {("baseline", "no_slip"): True, ("baseline", "ice"): True})
    if not rec.holds:
        return Verdict(False, "the baseline must still recover on no-slip and ice: " + rec.evidence)
    m = Margin("t_s(baseline on ice) - t_s(baseline on no-slip)", _ts(ice) - _ts(ns), 0.0, ">=", "s",
               resolution=settling_resolution(ns, ice))
    return _verdict([m], rec.evidence)


def _c_all_recover(surface: str) -> Callable[[Table], Verdict]:
    def check(t: Table) -> Verdict:
        return _recovery_verdict(t, {(c, surface): True for c in PAPER_CONTROLLERS})

    return check


def _c_baseline_final_error(t: Table) -> Verdict:
    # "The error in tilt angle at the completion of the simulation for the baseline controller is due to the
    # relatively small gain on reference speed; after sufficient time the tilt angle reaches 0": the baseline's final
    # error exceeds the others' by a visible amount, and (with a longer run) it decays.
    _require_recovered(t, [(c, "no_slip") for c in PAPER_CONTROLLERS], "the claim compares recovered runs")
    recs = {c: t[c, "no_slip"] for c in PAPER_CONTROLLERS}
    err = {c: abs(float(r["final_tilt_deg"])) for c, r in recs.items()}
    tilt = abs(float(recs["baseline"]["initial_tilt_deg"]))
    visible = THRESHOLDS["visible_tilt_error_pct"] / 100.0 * tilt
    other = max(err["low_friction"], err["reaction_wheel"])
    margins = [Margin("final |tilt| baseline - max(others)", err["baseline"] - other, visible, ">=", "deg")]
    base = recs["baseline"]
    if base.get("long_final_tilt_deg") is not None:
        if base.get("long_physically_valid") is False:
            raise NotEvaluated(f"the baseline's {base['long_horizon_s']:g} s run on no-slip leaves the model's "
                               "validity")
        if base.get("long_fell"):
            return Verdict(False, f"the baseline falls on no-slip at {base['long_t_fall_s']:.2f} s: its error does "
                                  "not decay")
        margins.append(Margin(f"baseline |tilt| at the end minus at {base['long_horizon_s']:g} s", err["baseline"]
                              - abs(float(base["long_final_tilt_deg"])), 0.0, ">=", "deg"))
    return _verdict(
        margins, "final |tilt| at the end of the run: " + ", ".join(f"{NAMES[c]} {e:.3g} deg" for c, e in err.items())
    )


def _c_lf_faster_no_slip(t: Table) -> Verdict:
    _require_recovered(t, [("baseline", "no_slip"), ("low_friction", "no_slip")], "the claim compares recovered runs")
    return _verdict([_faster(t, ("low_friction", "no_slip"), ("baseline", "no_slip"))], "")


def _c_rw_fastest(surface: str) -> Callable[[Table], Verdict]:
    def check(t: Table) -> Verdict:
        _require_recovered(t, [(c, surface) for c in PAPER_CONTROLLERS], "the claim ranks recovered runs")
        rw = ("reaction_wheel", surface)
        return _verdict([_faster(t, rw, (c, surface)) for c in ("baseline", "low_friction")], "")

    return check


def _c_drive_saturates_early(t: Table) -> Verdict:
    # "In the initial 0.02 s both the baseline and low-friction controllers are limited by the main drive wheel
    # torque limits": at the limit within the window, and the limit released afterwards (it ends while the robot
    # recovers: a saturation that lasts until a fall is not an initial one).
    frac, window = THRESHOLDS["saturation_fraction"], THRESHOLDS["early_window_s"]
    margins, parts = [], []
    for c in ("baseline", "low_friction"):
        r = t[c, "no_slip"]
        margins.append(Margin(f"peak |i_drive| / i_max in the first {window:g} s, {_who(c)}",
                              float(r["early_peak_drive_current_fraction"]), frac, ">="))
        until = r.get("drive_saturated_until_s")
        end = float(r["duration_s"]) - 1.0 / float(r["control_rate_hz"])
        if not _ok(r):
            parts.append(f"{_who(c)} {_outcome(r)}: the saturation ends only with the run")
            margins.append(Margin(f"last sample at the limit, {_who(c)}", math.inf, end, "<=", "s"))
        elif until is not None:
            parts.append(f"{_who(c)} at the limit until {until:.3f} s ({until / window:.2g} x the {window:g} s)")
            margins.append(Margin(f"last sample at the limit, {_who(c)}", until, end, "<=", "s"))
    return _verdict(margins, "no-slip; " + "; ".join(parts))


def _c_rw_adds_30(t: Table) -> Verdict:
    peak = float(t["reaction_wheel", "no_slip"]["early_peak_rw_torque_Nm"])
    target, tol = THRESHOLDS["rw_torque_Nm"], THRESHOLDS["rw_torque_tolerance"]
    q = f"peak |T_R| in the first {THRESHOLDS['early_window_s']:g} s on no-slip"
    return _verdict(
        [Margin(q, peak, (1 - tol) * target, ">=", "N m"), Margin(q, peak, (1 + tol) * target, "<=", "N m")], ""
    )


def _c_new_beat_baseline_ice(t: Table) -> Verdict:
    # "the advantage of the newer controllers over the baseline is apparent; the tilt angle settling time is
    # significantly improved": a comparison with a baseline that settles on ice (Fig. 8).
    _require_recovered(t, [("baseline", "ice")], "the claim compares settling times with a recovering baseline")
    for c in NEW_CONTROLLERS:
        if not _ok(t[c, "ice"]):
            return Verdict(False, f"{_who(c, 'ice')} {_outcome(t[c, 'ice'])}")
    return _verdict([_faster(t, (c, "ice"), ("baseline", "ice")) for c in NEW_CONTROLLERS], "")


def _c_overshoot(pairs: Sequence[tuple[str, str]]) -> Callable[[Table], Verdict]:
    def check(t: Table) -> Verdict:
        _require_recovered(t, pairs, "overshoot is asked of a recovering run")
        th = THRESHOLDS["significant_overshoot_pct"]
        return _verdict(
            [Margin(f"overshoot {_who(c, s)}", float(t[c, s]["overshoot_pct"]), th, ">=", "%") for c, s in pairs], ""
        )

    return check


def _c_new_outperform_everywhere(t: Table) -> Verdict:
    # "both outperform the baseline controller on other surfaces": each new controller recovers on no-slip and
    # ice and settles faster than the baseline there (a baseline fall never settles).
    margins, parts = [], []
    for s in ("no_slip", "ice"):
        for c in NEW_CONTROLLERS:
            if not _ok(t[c, s]):
                parts.append(f"{_who(c, s)} {_outcome(t[c, s])}")
                margins.append(Margin(f"t_s({_who('baseline', s)}) - t_s({_who(c, s)})", -math.inf, 0.0, ">=", "s"))
            else:
                margins.append(_faster(t, (c, s), ("baseline", s)))
    return _verdict(margins, "; ".join(parts))


def _c_new_stable_everywhere(t: Table) -> Verdict:
    surfaces = [s for s in ("no_slip", "ice", "frictionless") if ("low_friction", s) in t]
    return _linear(t, [(c, s) for c in NEW_CONTROLLERS for s in surfaces], stable=True)


CLAIMS: tuple[Claim, ...] = (
    Claim(
        "s3-baseline-unstable-frictionless",
        "On frictionless terrain the baseline closed loop is unstable "
        "(linearised, eigenvalue in the right half plane).",
        "Sec. 3.1, Sec. 6",
        "linear",
        _c_baseline_unstable_frictionless,
    ),
    Claim(
        "s3-baseline-falls-frictionless",
        "From the initial tilt, the baseline falls on frictionless ground.",
        "Sec. 3.1, Fig. 5",
        "outcome",
        _c_baseline_falls_frictionless,
    ),
    Claim(
        "s3-baseline-deteriorates",
        "The baseline response deteriorates with decreasing friction: it still "
        "recovers on no-slip and on ice, and settles more slowly on ice.",
        "Sec. 3.1, Fig. 5",
        "comparison",
        _c_baseline_deteriorates,
    ),
    Claim(
        "s4-all-recover-no-slip",
        "All three controllers recover from the initial tilt on the no-slip surface.",
        "Sec. 4.1, Fig. 6",
        "outcome",
        _c_all_recover("no_slip"),
    ),
    Claim(
        "s4-baseline-final-error",
        "On no-slip the baseline ends with a larger tilt error than the other two (small gain on the reference speed).",
        "Sec. 4.1",
        "comparison",
        _c_baseline_final_error,
    ),
    Claim(
        "s4-lf-faster-no-slip",
        "The low-friction controller settles faster than the baseline on no-slip.",
        "Sec. 4.1",
        "comparison",
        _c_lf_faster_no_slip,
    ),
    Claim(
        "s4-rw-fastest-no-slip",
        "The reaction-wheel controller settles faster than both others on no-slip.",
        "Sec. 4.1",
        "comparison",
        _c_rw_fastest("no_slip"),
    ),
    Claim(
        "s4-drive-saturates-early",
        "In the first 0.02 s both the baseline and the low-friction controllers are "
        "limited by the drive torque limits (no-slip).",
        "Sec. 4.1, Fig. 7",
        "threshold",
        _c_drive_saturates_early,
    ),
    Claim(
        "s4-rw-adds-30Nm",
        "The reaction-wheel controller sources an additional 30 N m from the RW in the first 0.02 s (no-slip).",
        "Sec. 4.1, Fig. 7",
        "threshold",
        _c_rw_adds_30,
    ),
    Claim(
        "s4-all-recover-ice",
        "All three controllers recover from the initial tilt on the low-traction (ice) surface.",
        "Sec. 4.2, Fig. 8",
        "outcome",
        _c_all_recover("ice"),
    ),
    Claim(
        "s4-new-beat-baseline-ice",
        "On the low-traction (ice) surface the two new controllers settle faster than the baseline.",
        "Sec. 4.2",
        "comparison",
        _c_new_beat_baseline_ice,
    ),
    Claim(
        "s4-rw-fastest-ice",
        "The reaction-wheel controller settles fastest on the low-traction surface.",
        "Sec. 4.2",
        "comparison",
        _c_rw_fastest("ice"),
    ),
    Claim(
        "s4-rw-overshoot-ice",
        "The reaction-wheel controller shows a significant tilt overshoot on the low-traction surface.",
        "Sec. 4.2",
        "threshold",
        _c_overshoot([("reaction_wheel", "ice")]),
    ),
    Claim(
        "s4-only-new-frictionless",
        "On the frictionless surface the baseline fails while the low-friction and RW controllers recover.",
        "Sec. 4.3, Fig. 9, abstract",
        "outcome",
        lambda t: _recovery_verdict(
            t,
            {
                ("baseline", "frictionless"): False,
                ("low_friction", "frictionless"): True,
                ("reaction_wheel", "frictionless"): True,
            },
        ),
    ),
    Claim(
        "s4-new-overshoot-frictionless",
        "The low-friction and RW controllers succeed on frictionless ground with significant overshoot.",
        "Sec. 4.3",
        "threshold",
        _c_overshoot([("low_friction", "frictionless"), ("reaction_wheel", "frictionless")]),
    ),
    Claim(
        "s4-new-outperform-baseline",
        "Both new controllers outperform the baseline on the other surfaces (no-slip and ice).",
        "Abstract, Sec. 6",
        "comparison",
        _c_new_outperform_everywhere,
    ),
    Claim(
        "s6-new-stable-linear",
        "The new controllers achieve stability: their closed loops are stable on every "
        "surface (linearised at each traction slope).",
        "Sec. 6, Sec. 5.2",
        "linear",
        _c_new_stable_everywhere,
    ),
)


# --------------------------------------------------------------------------- #
# calibration by a reading                                                     #
# --------------------------------------------------------------------------- #


def calibration_reason(claim_id: str, reading: Mapping[str, Any]) -> str | None:
    """Why a reading's choices make ``claim_id`` true by construction, or ``None``.

    ``reading`` holds the interpretation's ``choices`` and its resolved ``plant``
    (``k_rw``, ``i_max_rw``) and Table 1's ``K_tR``.  The RW's 30 N m is
    calibrated when the reading's RW gear ratio is 30 N m / (K_t,R i_max,R),
    the ratio that Sec. 4.1's 30 N m itself gives.
    """
    if claim_id != "s4-rw-adds-30Nm":
        return None
    ratio = float(reading["choices"]["rw_gear_ratio"])
    plant = reading["plant"]
    from_claim = THRESHOLDS["rw_torque_Nm"] / (float(reading["K_tR"]) * float(plant["i_max_rw"]))
    if ratio != 1.0 and math.isclose(ratio, from_claim, rel_tol=1e-9):
        return (
            f"the reading's RW gear ratio {ratio:g} is 30 N m / (K_t,R x i_max,R) = {from_claim:g}, taken from "
            "this claim"
        )
    return None


# --------------------------------------------------------------------------- #
# evaluation                                                                   #
# --------------------------------------------------------------------------- #


OUTCOME_KEYS = {
    "fell": "long_fell",
    "t_fall_s": "long_t_fall_s",
    "recovered": "long_recovered",
    "final_tilt_deg": "long_final_tilt_deg",
    "physically_valid": "long_physically_valid",
    "validity_violations": "long_validity_violations",
}
"""A record's outcome keys and their long-horizon counterparts (``runner.long_horizon_summary``)."""


def _violations(r: Record) -> str:
    v = r.get("validity_violations") or []
    return ", ".join(f"{x['name']} at {x['t_s']:.3f} s" for x in v) or "flagged"


class _Valid(Mapping):
    """A claim's view of its table: a run outside its model's validity raises :class:`NotEvaluated` when read."""

    def __init__(self, table: Table, model: str) -> None:
        self.table, self.model = table, model

    def __getitem__(self, key: tuple[str, str]) -> Record:
        r = self.table[key]
        if r.get("physically_valid") is False:
            raise NotEvaluated(f"{_who(*key)} leaves the {self.model} model's validity ({_violations(r)}): it is no "
                               "result")
        return r

    def __iter__(self):  # type: ignore[no-untyped-def]
        return iter(self.table)

    def __len__(self) -> int:
        return len(self.table)


def _long(table: Table) -> Table | None:
    """The table with each record's outcome over the long horizon where it has one, or ``None`` if none has.

    (In the study every paper controller has one; an extra controller, which no claim reads, has none.)
    """
    if not any(r.get("long_fell") is not None for r in table.values()):
        return None
    return {k: ({**r, **{key: r[lk] for key, lk in OUTCOME_KEYS.items()}} if r.get("long_fell") is not None else r)
            for k, r in table.items()}


def _evaluate(claim: Claim, table: Table, model: str) -> dict[str, Any]:
    """``status``, ``holds``, ``evidence`` and ``margins`` of one claim on one table."""
    view = table if claim.kind == "linear" else _Valid(table, model)
    try:
        v = claim.check(view)
    except NotEvaluated as exc:
        return {"status": "not_evaluated", "holds": None, "evidence": f"not evaluated: {exc}", "margins": []}
    except KeyError as exc:
        return {"status": "not_evaluated", "holds": None, "margins": [],
                "evidence": f"not evaluated: the study has no run {exc.args[0]}"}
    margins = [m.record() for m in v.margins]
    if not v.resolved:
        return {"status": "not_evaluated", "holds": None, "margins": margins,
                "evidence": f"not evaluated: a difference within the metric's resolution decides it; {v.evidence}"}
    return {"status": "holds" if v.holds else "fails", "holds": bool(v.holds), "evidence": v.evidence,
            "margins": margins}


def claim_record(
    claim: Claim, interpretation: str, table: Table, reading: Mapping[str, Any] | None = None, model: str = "paper"
) -> dict[str, Any]:
    """The ``claims.json`` record of one claim under one interpretation and plant model."""
    rec: dict[str, Any] = {
        "id": claim.id,
        "text": claim.text,
        "source": claim.source,
        "kind": claim.kind,
        "interpretation": interpretation,
        "model": model,
        "calibrated_by": None,
    }
    long = _long(table) if claim.kind == "outcome" else None
    first = next(iter(table.values()), {})
    with_long = next((r for r in table.values() if r.get("long_horizon_s") is not None), first)
    rec["horizon_s"] = with_long.get("long_horizon_s") if long is not None else first.get("duration_s")
    rec.update(_evaluate(claim, long if long is not None else table, model))
    if long is not None:
        short = _evaluate(claim, table, model)
        rec.update(run_length_status=short["status"], run_length_holds=short["holds"],
                   run_length_evidence=short["evidence"], run_length_s=first.get("duration_s"))
    # calibrated only where it holds: a reading that supplies the premise (30 N m available) does not make a
    # controller that uses less of it pass
    reason = calibration_reason(claim.id, reading) if reading is not None and rec["holds"] else None
    if reason is not None:
        rec.update(status="calibrated", calibrated_by=reason)
    return rec


def evaluate_claims(
    records: Sequence[Record],
    interpretations: Sequence[str],
    readings: Mapping[str, Mapping[str, Any]] | None = None,
    models: Sequence[str] | None = None,
) -> list[dict[str, Any]]:
    """``claims.json`` records: one per claim, interpretation and plant model.

    Parameters
    ----------
    records
        ``metrics.json`` records (keys ``interpretation``, ``controller``,
        ``surface``, ``model`` (default ``"paper"``), ``fell``, ``recovered``, ``settling_time_s``, ...).
    interpretations
        The interpretations to evaluate, in order.
    readings
        Per interpretation: ``{"choices": ..., "plant": ..., "K_tR": ...}`` for
        :func:`calibration_reason`; without it no claim is marked calibrated here.
    models
        The plant models, in order; default: those of ``records`` (``"paper"`` first).
    """
    if models is None:
        seen = list(dict.fromkeys(r.get("model", "paper") for r in records))
        models = sorted(seen, key=lambda m: (m != "paper", m != "physical", seen.index(m)))
    out: list[dict[str, Any]] = []
    for model in models:
        for name in interpretations:
            table = {(r["controller"], r["surface"]): r for r in records
                     if r["interpretation"] == name and r.get("model", "paper") == model}
            if not table:
                continue
            reading = None if readings is None else readings.get(name)
            out.extend(claim_record(c, name, table, reading, model) for c in CLAIMS)
    return out
