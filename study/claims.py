"""The claims of Secs. 3-4 of the paper, each evaluated from the simulated data.

Every claim is a function of the runs of one configuration; PASS or FAIL is
computed, never written by hand.  Vague words of the paper are given explicit
thresholds, listed in :data:`THRESHOLDS` and printed in the report.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from study.runner import Run

__all__ = ["Claim", "CLAIMS", "THRESHOLDS", "evaluate_claims"]

THRESHOLDS = {
    "significant_overshoot_pct": 10.0,  # "significant overshoot": >= 10 % of the initial tilt
    "early_window_s": 0.02,  # "in the initial 0.02 s" (Sec. 4.1)
    "rw_torque_Nm": 30.0,  # "an additional 30 N m" (Sec. 4.1)
    "rw_torque_tolerance": 0.2,  # "about": within +-20 %
    "saturation_fraction": 0.999,  # a current counts as saturated at >= 99.9 % of its limit
}

Runs = Mapping[tuple[str, str], Run]  # (controller, surface) -> run, one configuration


@dataclass(frozen=True)
class Claim:
    """A claim of the paper and how to check it."""

    id: str
    text: str
    source: str
    check: Callable[[Runs], tuple[bool, str]]


def _ts(run: Run) -> float:
    """Settling time, +inf if it fell or never settled (a fall never settles)."""
    m = run.metrics
    return np.inf if m.fell or m.settling_time_s is None else m.settling_time_s


def _outcome(run: Run) -> str:
    m = run.metrics
    if m.fell:
        return f"fell at {m.t_fall_s:.2f} s"
    if m.settling_time_s is None:
        return "upright, not settled"
    return f"t_s = {m.settling_time_s:.2f} s, overshoot {m.overshoot_pct:.1f} %"


def _ok(run: Run) -> bool:
    return not run.metrics.fell


def _c_baseline_unstable_frictionless(r: Runs) -> tuple[bool, str]:
    b = r["baseline", "frictionless"]
    return b.metrics.fell, f"baseline on frictionless: {_outcome(b)}"


def _c_baseline_deteriorates(r: Runs) -> tuple[bool, str]:
    ns, ice, fr = (r["baseline", s] for s in ("no_slip", "ice", "frictionless"))
    holds = _ok(ns) and _ts(ns) < _ts(ice) and (fr.metrics.fell or _ts(ice) <= _ts(fr))
    return holds, f"no-slip: {_outcome(ns)}; ice: {_outcome(ice)}; frictionless: {_outcome(fr)}"


def _c_all_recover_no_slip(r: Runs) -> tuple[bool, str]:
    runs = [r[c, "no_slip"] for c in ("baseline", "low_friction", "reaction_wheel")]
    return all(_ok(x) and _ts(x) < np.inf for x in runs), "; ".join(f"{x.controller}: {_outcome(x)}" for x in runs)


def _c_lf_faster_no_slip(r: Runs) -> tuple[bool, str]:
    b, lf = r["baseline", "no_slip"], r["low_friction", "no_slip"]
    return _ts(lf) < _ts(b), f"low-friction {_outcome(lf)}; baseline {_outcome(b)}"


def _c_rw_fastest(surface: str) -> Callable[[Runs], tuple[bool, str]]:
    def check(r: Runs) -> tuple[bool, str]:
        rw, b, lf = r["reaction_wheel", surface], r["baseline", surface], r["low_friction", surface]
        return _ts(rw) < min(_ts(b), _ts(lf)), f"RW {_outcome(rw)}; baseline {_outcome(b)}; low-friction {_outcome(lf)}"

    return check


def _c_baseline_final_error(r: Runs) -> tuple[bool, str]:
    runs = {c: r[c, "no_slip"] for c in ("baseline", "low_friction", "reaction_wheel")}
    if not all(_ok(x) for x in runs.values()):
        return False, "not every controller recovered on no-slip"
    err = {c: abs(x.metrics.final_tilt_deg) for c, x in runs.items()}
    holds = err["baseline"] > max(err["low_friction"], err["reaction_wheel"])
    return holds, "final |tilt| at the end of the run: " + ", ".join(f"{c} {e:.3g} deg" for c, e in err.items())


def _saturated_early(run: Run, input_index: int, limit: float) -> bool:
    w = run.result.t <= THRESHOLDS["early_window_s"] + 1e-12
    return bool(np.any(np.abs(run.result.u[w, input_index]) >= THRESHOLDS["saturation_fraction"] * limit))


def _c_drive_saturates_early(r: Runs) -> tuple[bool, str]:
    b, lf = r["baseline", "no_slip"], r["low_friction", "no_slip"]
    limit = float(b.result.meta["plant"]["i_max_drive"])
    sb, slf = _saturated_early(b, 0, limit), _saturated_early(lf, 0, limit)
    return sb and slf, f"drive current at its limit within 0.02 s: baseline {sb}, low-friction {slf}"


def _c_rw_adds_30(r: Runs) -> tuple[bool, str]:
    rw = r["reaction_wheel", "no_slip"]
    w = rw.result.t <= THRESHOLDS["early_window_s"] + 1e-12
    peak = float(np.max(np.abs(rw.result.T_R[w])))
    target, tol = THRESHOLDS["rw_torque_Nm"], THRESHOLDS["rw_torque_tolerance"]
    return abs(peak - target) <= tol * target, f"peak RW torque in the first 0.02 s on no-slip: {peak:.1f} N m"


def _c_new_beat_baseline_ice(r: Runs) -> tuple[bool, str]:
    b, lf, rw = (r[c, "ice"] for c in ("baseline", "low_friction", "reaction_wheel"))
    holds = _ok(lf) and _ok(rw) and max(_ts(lf), _ts(rw)) < _ts(b)
    return holds, f"baseline {_outcome(b)}; low-friction {_outcome(lf)}; RW {_outcome(rw)}"


def _c_rw_overshoot_ice(r: Runs) -> tuple[bool, str]:
    rw = r["reaction_wheel", "ice"]
    if not _ok(rw):
        return False, f"RW on ice: {_outcome(rw)}"
    th = THRESHOLDS["significant_overshoot_pct"]
    return rw.metrics.overshoot_pct >= th, f"RW overshoot on ice {rw.metrics.overshoot_pct:.1f} % (threshold {th:g} %)"


def _c_only_new_frictionless(r: Runs) -> tuple[bool, str]:
    b, lf, rw = (r[c, "frictionless"] for c in ("baseline", "low_friction", "reaction_wheel"))
    return b.metrics.fell and _ok(lf) and _ok(rw), f"baseline {_outcome(b)}; low-friction {_outcome(lf)}; RW {_outcome(rw)}"


def _c_new_overshoot_frictionless(r: Runs) -> tuple[bool, str]:
    lf, rw = r["low_friction", "frictionless"], r["reaction_wheel", "frictionless"]
    if not (_ok(lf) and _ok(rw)):
        return False, f"low-friction {_outcome(lf)}; RW {_outcome(rw)}"
    th = THRESHOLDS["significant_overshoot_pct"]
    holds = min(lf.metrics.overshoot_pct, rw.metrics.overshoot_pct) >= th
    return holds, f"overshoot low-friction {lf.metrics.overshoot_pct:.1f} %, RW {rw.metrics.overshoot_pct:.1f} % (threshold {th:g} %)"


def _c_new_outperform_everywhere(r: Runs) -> tuple[bool, str]:
    parts, holds = [], True
    for s in ("no_slip", "ice"):
        b = _ts(r["baseline", s])
        for c in ("low_friction", "reaction_wheel"):
            better = _ts(r[c, s]) < b
            holds &= better
            parts.append(f"{c} on {s}: {'faster' if better else 'not faster'}")
    return holds, "; ".join(parts)


CLAIMS: tuple[Claim, ...] = (
    Claim("s4-baseline-unstable-frictionless", "The baseline controller is unstable on the frictionless surface.", "Sec. 3.1, 4.3", _c_baseline_unstable_frictionless),
    Claim("s4-baseline-deteriorates", "The baseline response deteriorates with decreasing friction (no-slip, ice, frictionless).", "Sec. 3.1", _c_baseline_deteriorates),
    Claim("s4-all-recover-no-slip", "All three controllers recover from 10 deg on the no-slip surface.", "Sec. 4.1", _c_all_recover_no_slip),
    Claim("s4-baseline-final-error", "On no-slip the baseline ends with a larger tilt error than the other two (small gain on the reference speed).", "Sec. 4.1", _c_baseline_final_error),
    Claim("s4-lf-faster-no-slip", "The low-friction controller settles faster than the baseline on no-slip.", "Sec. 4.1", _c_lf_faster_no_slip),
    Claim("s4-rw-fastest-no-slip", "The reaction-wheel controller settles faster than both others on no-slip.", "Sec. 4.1", _c_rw_fastest("no_slip")),
    Claim("s4-drive-saturates-early", "In the first 0.02 s both the baseline and the low-friction controllers are limited by the drive torque limits (no-slip).", "Sec. 4.1", _c_drive_saturates_early),
    Claim("s4-rw-adds-30Nm", "The reaction-wheel controller sources an additional 30 N m from the RW in the first 0.02 s (no-slip).", "Sec. 4.1", _c_rw_adds_30),
    Claim("s4-new-beat-baseline-ice", "On the low-traction (ice) surface the two new controllers settle faster than the baseline.", "Sec. 4.2", _c_new_beat_baseline_ice),
    Claim("s4-rw-fastest-ice", "The reaction-wheel controller settles fastest on the low-traction surface.", "Sec. 4.2", _c_rw_fastest("ice")),
    Claim("s4-rw-overshoot-ice", "The reaction-wheel controller shows a significant tilt overshoot on the low-traction surface.", "Sec. 4.2", _c_rw_overshoot_ice),
    Claim("s4-only-new-frictionless", "On the frictionless surface the baseline fails while the low-friction and RW controllers keep the robot stable.", "Sec. 4.3, abstract", _c_only_new_frictionless),
    Claim("s4-new-overshoot-frictionless", "The low-friction and RW controllers succeed on frictionless ground with significant overshoot.", "Sec. 4.3", _c_new_overshoot_frictionless),
    Claim("s4-new-outperform-baseline", "Both new controllers outperform the baseline on the other surfaces (no-slip and ice).", "Abstract, Sec. 6", _c_new_outperform_everywhere),
)


def evaluate_claims(runs: list[Run], configurations: list[str]) -> list[dict[str, object]]:
    """``claims.json`` records: one per claim and configuration (``id``, ``text``, ``configuration``, ``holds``, ...)."""
    out: list[dict[str, object]] = []
    for conf in configurations:
        table = {(r.controller, r.surface): r for r in runs if r.configuration == conf}
        for claim in CLAIMS:
            try:
                holds, evidence = claim.check(table)
            except KeyError as exc:
                holds, evidence = False, f"not evaluated: the study has no run {exc.args[0]}"
                out.append({"id": claim.id, "text": claim.text, "source": claim.source, "configuration": conf,
                            "holds": False, "evaluated": False, "evidence": evidence})
                continue
            out.append({"id": claim.id, "text": claim.text, "source": claim.source, "configuration": conf,
                        "holds": bool(holds), "evaluated": True, "evidence": evidence})
    return out
