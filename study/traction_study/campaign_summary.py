"""Scoring of the traction campaign: per controller, feedback and kind; and where traction awareness wins or loses.

:func:`summary_records` (``campaign_summary.json``): per controller x feedback x scenario kind, the runs, how
many completed (:mod:`study.traction_study.completion`) with the 95 % Wilson interval, how many fell or left
the model's validity, and the medians over the runs that did not fall of the speed RMS error, the drift
(``|x(T) - x_ref(T)|``), the peak drive and RW currents and the largest RW momentum ``I_R |omega|``.

:func:`feedback_records`: what the robot's sensor set costs each controller, per kind: its completion under
the robot's and the ideal feedback on the same draws, the discordant pairs and the exact McNemar p-value.

:func:`findings`: for each traction-aware controller (:data:`study.traction_study.campaign.AWARE`), kind and
metric, the best fixed controller on that metric (:data:`study.traction_study.campaign.FIXED`, robot
feedback; on completion, ties go to fewer falls, then the smaller median drift), the difference, the paired
sign test over the draws, and a verdict (``wins``/``loses`` at
p < 0.05, else ``no difference shown``), with the reason from the records where it loses on completion
(what its failed runs failed on, and where both fail, on what).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Sequence
from typing import Any

import numpy as np

from study.common.intervals import sign_test, wilson
from study.traction_study.campaign import AWARE, FIXED
from study.traction_study.completion import REASONS
from study.traction_study.controllers import IDEAL, ROBOT
from study.traction_study.scenarios import KINDS

__all__ = ["SUMMARY_KEYS", "METRICS", "ALPHA", "summary_records", "feedback_records", "findings"]

SUMMARY_KEYS: tuple[str, ...] = ("controller", "feedback", "scenario_kind", "runs", "completed", "ci_low", "ci_high",
                                 "speed_rms_error_mps", "drift_m", "falls", "invalid", "peak_drive_current_A",
                                 "peak_rw_current_A", "rw_momentum_Nms", "not_completed_because")
METRICS: dict[str, tuple[str, str]] = {
    "completed": ("completed", "higher"),
    "speed_rms_error_mps": ("speed_rms_error_mps", "lower"),
    "drift_m": ("drift_m", "lower"),
    "peak_drive_current_A": ("peak_drive_current_A", "lower"),
    "peak_rw_current_A": ("peak_rw_current_A", "lower"),
    "rw_momentum_Nms": ("rw_momentum_max_Nms", "lower"),
}
"""Summary metric -> (run record key, which way is better)."""
ALPHA = 0.05
"""Level of the paired tests of the findings."""


def _median(values: Sequence[float]) -> float | None:
    v = [x for x in values if x is not None and math.isfinite(x)]
    return float(np.median(v)) if v else None


def summary_records(records: Sequence[dict[str, Any]], confidence: float = 0.95) -> list[dict[str, Any]]:
    """One record per controller x feedback x kind (see the module docstring); keys :data:`SUMMARY_KEYS`."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in records:
        groups.setdefault((r["controller"], r["feedback"], r["kind"]), []).append(r)
    out = []
    for (c, fb, kind), rs in groups.items():
        n, done = len(rs), sum(bool(r["completed"]) for r in rs)
        lo, hi = wilson(done, n, confidence)
        up = [r for r in rs if not r["fell"]]
        why = Counter(r["not_completed_because"] for r in rs if not r["completed"])
        out.append({
            "controller": c, "feedback": fb, "scenario_kind": kind, "runs": n, "completed": done,
            "ci_low": lo, "ci_high": hi,
            "speed_rms_error_mps": _median([r["velocity_rms_error_mps"] for r in up]),
            "drift_m": _median([r["drift_m"] for r in up]),
            "falls": sum(bool(r["fell"]) for r in rs), "invalid": sum(not r["physically_valid"] for r in rs),
            "peak_drive_current_A": _median([r["peak_drive_current_A"] for r in up]),
            "peak_rw_current_A": _median([r["peak_rw_current_A"] for r in up]),
            "rw_momentum_Nms": _median([r["rw_momentum_max_Nms"] for r in up]),
            "not_completed_because": {k: why.get(k, 0) for k in REASONS},
        })
    order = {k: i for i, k in enumerate(KINDS)}
    out.sort(key=lambda r: (order.get(r["scenario_kind"], len(order)), r["feedback"] != ROBOT))
    return out


def _by_draw(records: Sequence[dict[str, Any]], controller: str, feedback: str, kind: str) -> dict[str, dict]:
    return {r["scenario"]: r for r in records
            if r["controller"] == controller and r["feedback"] == feedback and r["kind"] == kind}


def feedback_records(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per controller and kind: completion with the robot's and the ideal feedback on the same draws."""
    out = []
    controllers = list(dict.fromkeys(r["controller"] for r in records))
    for c in controllers:
        for kind in KINDS:
            rob, ide = _by_draw(records, c, ROBOT, kind), _by_draw(records, c, IDEAL, kind)
            common = sorted(set(rob) & set(ide))
            if not common:
                continue
            only_ideal = sum(ide[d]["completed"] and not rob[d]["completed"] for d in common)
            only_robot = sum(rob[d]["completed"] and not ide[d]["completed"] for d in common)
            rec: dict[str, Any] = {"controller": c, "scenario_kind": kind, "draws": len(common)}
            for tag, src in ((ROBOT, rob), (IDEAL, ide)):
                done = sum(bool(src[d]["completed"]) for d in common)
                lo, hi = wilson(done, len(common))
                rec[tag] = {"completed": done, "ci_low": lo, "ci_high": hi,
                            "speed_rms_error_mps": _median([src[d]["velocity_rms_error_mps"] for d in common
                                                            if not src[d]["fell"]]),
                            "drift_m": _median([src[d]["drift_m"] for d in common if not src[d]["fell"]])}
            rec.update(only_ideal_completed=only_ideal, only_robot_completed=only_robot,
                       mcnemar_p=sign_test(only_ideal, only_robot),
                       cost_completed=rec[IDEAL]["completed"] - rec[ROBOT]["completed"])
            out.append(rec)
    return out


def _value(r: dict[str, Any], key: str) -> float | None:
    """A run's value of a metric (completion as 1/0; a fallen run has no value for the others)."""
    if key == "completed":
        return 1.0 if r["completed"] else 0.0
    if r["fell"]:
        return None
    v = r.get(key)
    return None if v is None else float(v)


def _paired(a: dict[str, dict], b: dict[str, dict], key: str, better: str) -> tuple[int, int, int, float | None]:
    """Draws where ``a`` is better, where ``b`` is, the pairs compared, and the median of ``a - b``."""
    wins = losses = n = 0
    diffs = []
    for d in sorted(set(a) & set(b)):
        va, vb = _value(a[d], key), _value(b[d], key)
        if va is None or vb is None:
            continue
        n += 1
        diffs.append(va - vb)
        if va == vb:
            continue
        if (va > vb) == (better == "higher"):
            wins += 1
        else:
            losses += 1
    return wins, losses, n, (float(np.median(diffs)) if diffs else None)


def _fixed_best(summary: Sequence[dict[str, Any]], kind: str, metric: str, better: str) -> dict[str, Any] | None:
    rows = [s for s in summary if s["scenario_kind"] == kind and s["feedback"] == ROBOT and s["controller"] in FIXED
            and s.get(metric) is not None]
    if not rows:
        return None
    if metric == "completed":
        # ties broken by fewer falls, then the smaller median drift (a fixed controller that falls is not the best)
        return max(rows, key=lambda s: (s["completed"] / s["runs"], -s["falls"] / s["runs"],
                                        -(s["drift_m"] if s["drift_m"] is not None else math.inf),
                                        -FIXED.index(s["controller"])))
    sign = 1.0 if better == "lower" else -1.0
    return min(rows, key=lambda s: (sign * s[metric], FIXED.index(s["controller"])))


def _why_lost(records: Sequence[dict[str, Any]], aware: dict[str, dict], best: dict[str, dict]) -> str:
    """What the aware controller's runs failed on where the best fixed one completed (from the records)."""
    lost = [aware[d] for d in sorted(set(aware) & set(best)) if best[d]["completed"] and not aware[d]["completed"]]
    if not lost:
        both = [aware[d] for d in sorted(set(aware) & set(best)) if not aware[d]["completed"]]
        if not both:
            return "it fails no draw the best fixed controller completes"
        return (f"it fails no draw the best fixed controller completes; both fail {len(both)}, where it fails on "
                + _reasons(both))
    return f"on the {len(lost)} draws the best fixed controller completes and it does not: " + _reasons(lost)


def _reasons(lost: Sequence[dict[str, Any]]) -> str:
    """The reasons of failed runs with their medians (drift, final speed error, violations, fall time)."""
    why = Counter(r["not_completed_because"] for r in lost)
    parts = []
    for reason, n in why.most_common():
        rs = [r for r in lost if r["not_completed_because"] == reason]
        if reason == "position":
            extra = f" (median |x(T) - x_ref(T)| {np.median([r['drift_m'] for r in rs]):.2f} m)"
        elif reason == "speed":
            extra = f" (median final-second speed error {np.median([r['final_speed_error_mps'] for r in rs]):.3f} m/s)"
        elif reason == "invalid":
            names = sorted({v for r in rs for v in r["validity_violations"]})
            extra = f" ({', '.join(names)})"
        else:
            extra = f" (median time {np.median([r['t_fall_s'] for r in rs]):.1f} s)"
        parts.append(f"{n} {reason}{extra}")
    return "; ".join(parts)


def findings(records: Sequence[dict[str, Any]], summary: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The ``findings`` records (module docstring): one per aware controller, kind and metric, robot feedback."""
    out = []
    for aware in AWARE:
        for kind in KINDS:
            a_runs = _by_draw(records, aware, ROBOT, kind)
            a_sum = next((s for s in summary if s["controller"] == aware and s["feedback"] == ROBOT
                          and s["scenario_kind"] == kind), None)
            if not a_runs or a_sum is None:
                continue
            for metric, (key, better) in METRICS.items():
                best = _fixed_best(summary, kind, metric, better)
                if best is None:
                    continue
                b_runs = _by_draw(records, best["controller"], ROBOT, kind)
                wins, losses, n, diff = _paired(a_runs, b_runs, key, better)
                p = sign_test(wins, losses)
                verdict = ("wins" if wins > losses else "loses") if p is not None and p < ALPHA else \
                    "no difference shown"
                a_val = a_sum["completed"] / a_sum["runs"] if metric == "completed" else a_sum[metric]
                b_val = best["completed"] / best["runs"] if metric == "completed" else best[metric]
                rec = {"controller": aware, "scenario_kind": kind, "metric": metric, "better": better,
                       "best_fixed": best["controller"], "value": a_val, "best_fixed_value": b_val,
                       "median_paired_difference": diff, "draws_better": wins, "draws_worse": losses,
                       "pairs": n, "sign_test_p": p, "verdict": verdict}
                if metric == "completed":
                    rec.update(ci=[a_sum["ci_low"], a_sum["ci_high"]], best_fixed_ci=[best["ci_low"], best["ci_high"]],
                               why=_why_lost(records, a_runs, b_runs) if verdict != "wins" else None)
                rec["text"] = _text(rec)
                out.append(rec)
    return out


def _fmt(metric: str, v: float | None) -> str:
    if v is None:
        return "-"
    return f"{100 * v:.0f} %" if metric == "completed" else f"{v:.3g}"


def _text(r: dict[str, Any]) -> str:
    """One sentence of a finding (the report prints it)."""
    head = (f"{r['controller']} on {r['scenario_kind']} courses, {r['metric']}: {_fmt(r['metric'], r['value'])} "
            f"against {_fmt(r['metric'], r['best_fixed_value'])} for the best fixed controller ({r['best_fixed']})")
    test = (f"better on {r['draws_better']} and worse on {r['draws_worse']} of {r['pairs']} paired draws"
            + ("" if r["sign_test_p"] is None else f", sign test p = {r['sign_test_p']:.3g}"))
    tail = {"wins": "it wins", "loses": "it loses", "no difference shown": "no difference is shown"}[r["verdict"]]
    why = f"; {r['why']}" if r.get("why") else ""
    return f"{head}: {test}: {tail}{why}."
