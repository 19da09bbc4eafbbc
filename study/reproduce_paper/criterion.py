"""The main interpretation, chosen by a stated criterion computed from the runs and the claims (criterion v2).

**Candidates.**  The readings of Table 1 consistent with the paper's text: Table 1's
numbers as printed, every factor stated in the text (gear ratios of Sec. 5.1 and
Sec. 4.1).  A reading that scales Table 1's gear friction (``gear_friction_scale != 1``)
is a sensitivity case, not a reading.

**Outcomes under both models.**  Each of the nine reported outcomes of Figs. 5-9
(:data:`EXPECTED_OUTCOMES`: every controller recovers on no-slip and on ice, only the
two new ones on frictionless ground) is *matched* under a plant model if that model's
run is physically valid and its outcome, over the long horizon (30 s; the study's run
length where there is none), is the paper's.  A recovery or a fall of a run outside
its model's validity is no outcome.  The paper's model is two-sided contact with current
demand (Secs. 2-4); the physical one adds the unilateral Coulomb contact and the
reading's back-EMF (:mod:`study.reproduce_paper.runner`).  An outcome *holds under both*
if it is matched under each.  A reading is **valid and reproducing** if all nine hold
under both models.

**Score** (lexicographic, larger first): outcomes holding under both models; outcomes
matched under the physical model; outcomes matched under the paper's; the paper's
orderings that hold under both models (:data:`ORDERING_CLAIMS`); its overshoot words
that hold under both (:data:`OVERSHOOT_CLAIMS`); then the study's order.  The main
reading is the candidate with the best score: among the valid and reproducing ones
if there are any, and **by the same score when there is none** (``no_valid_reproducing_reading``
then says so; the report's abstract states it).

Under the chosen reading the outcome claims (:data:`CRITERION_CLAIMS`) that hold are
*calibrated* (the reading was picked to make them true); every other claim stays an
independent test.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from study.common.paper_outcomes import EXPECTED_OUTCOMES  # shared with the actuator envelope

__all__ = [
    "CRITERION_CLAIMS",
    "ORDERING_CLAIMS",
    "OVERSHOOT_CLAIMS",
    "CRITERION_TEXT",
    "EXPECTED_OUTCOMES",
    "SCORE_KEYS",
    "consistent_with_text",
    "outcome",
    "choose_main",
    "mark_calibrated",
    "reference_plant",
]

CRITERION_CLAIMS = ("s4-all-recover-no-slip", "s4-all-recover-ice", "s4-only-new-frictionless")
"""The outcome claims of Figs. 5-9 (their verdicts are the outcomes the criterion counts)."""

ORDERING_CLAIMS = (
    "s3-baseline-deteriorates",
    "s4-baseline-final-error",
    "s4-lf-faster-no-slip",
    "s4-rw-fastest-no-slip",
    "s4-new-beat-baseline-ice",
    "s4-rw-fastest-ice",
    "s4-new-outperform-baseline",
)
"""The paper's orderings (settling times, final errors): the score's second part."""

OVERSHOOT_CLAIMS = ("s4-rw-overshoot-ice", "s4-new-overshoot-frictionless")
"""The paper's overshoot words ("significant overshoot"): the score's third part."""


SCORE_KEYS = ("n_outcomes_both", "n_outcomes_physical", "n_outcomes_paper", "n_orderings_both",
              "n_overshoot_both")
"""The score's parts, in the order they are compared (then the study's order)."""

CRITERION_TEXT = (
    "Among the readings of Table 1 that are consistent with the paper's text (Table 1's numbers as printed, every "
    "factor stated in the text; a reading that scales Table 1's gear friction is a sensitivity case), the main "
    "reading is the one with the best score: first the number of the nine outcomes of Figs. 5-9 (every controller "
    "recovers on no-slip and on ice, only the two new ones on frictionless ground) that hold under both plant "
    "models, the paper's (two-sided contact, the demanded current always delivered) and the physical one "
    "(unilateral Coulomb contact with mu = 1 on the no-slip floor, the reading's back-EMF); an outcome counts under "
    "a model only if that model's run is physically valid and its outcome over the long horizon is the paper's. "
    "Ties go to the outcomes matched under the physical model, then under the paper's, then to the paper's "
    "orderings (settling times, final error) and then its overshoot words that hold under both models, then to the "
    "study's order. A reading with all nine outcomes under both models is valid and reproducing; if there is none, "
    "the same score chooses, and the report says that no reading is both."
)


def consistent_with_text(choices: Mapping[str, Any]) -> tuple[bool, str]:
    """Whether a reading's choices keep Table 1 as printed, and why."""
    scale = float(choices.get("gear_friction_scale", 1.0))
    if scale != 1.0:
        return False, f"scales Table 1's gear friction by {scale:g}: a sensitivity case, not a reading of the text"
    return True, "Table 1's numbers as printed, with factors stated in the text"


def outcome(rec: Mapping[str, Any]) -> tuple[bool | None, str]:
    """A record's outcome for the criterion: ``True`` recovered, ``False`` fell or not recovered, ``None`` invalid.

    Over the long horizon if the record has one (``long_*`` keys), else over the run; the second element says
    which (``"long"`` or ``"run"``).
    """
    if rec.get("long_recovered") is not None:
        valid, ok, which = rec.get("long_physically_valid"), rec["long_recovered"], "long"
    else:
        valid, ok, which = rec.get("physically_valid", True), rec["recovered"], "run"
    return (None if valid is False else bool(ok)), which


def _held(claims: Sequence[Mapping[str, Any]], name: str, model: str, ids: Sequence[str]) -> list[str]:
    return [c["id"] for c in claims if c["interpretation"] == name and c.get("model", "paper") == model
            and c["id"] in ids and c["holds"] is True]


def choose_main(
    claims: Sequence[Mapping[str, Any]],
    records: Sequence[Mapping[str, Any]],
    readings: Mapping[str, Mapping[str, Any]],
    order: Sequence[str],
) -> dict[str, Any]:
    """Apply the criterion; return its outcome (``main_interpretation``, per-reading scores, the text).

    Parameters
    ----------
    claims
        ``claims.json`` records (``id``, ``interpretation``, ``model``, ``holds``).
    records
        ``metrics.json`` records (``interpretation``, ``controller``, ``surface``, ``model``, ``recovered``,
        ``physically_valid`` and the ``long_*`` keys).
    readings
        Per interpretation: ``{"choices": ...}``.
    order
        The study's interpretations in order (the last tie-break).
    """
    per: dict[str, dict[str, Any]] = {}
    for name in order:
        ok, why = consistent_with_text(readings[name]["choices"])
        by_model = {
            m: {(r["controller"], r["surface"]): r for r in records
                if r["interpretation"] == name and r.get("model", "paper") == m}
            for m in ("paper", "physical")
        }
        cases: dict[str, dict[str, Any]] = {}
        for (c, s), want in EXPECTED_OUTCOMES.items():
            entry: dict[str, Any] = {"paper_reports": "recovers" if want else "falls"}
            for m, table in by_model.items():
                if (c, s) not in table:
                    entry[m] = None
                    continue
                got, which = outcome(table[c, s])
                entry[m] = {"outcome": None if got is None else ("recovers" if got else "falls"),
                            "matched": got is not None and got == want, "horizon": which}
            if entry["paper"] is not None or entry["physical"] is not None:
                cases[f"{c}/{s}"] = entry
        matched = {m: [k for k, e in cases.items() if e[m] is not None and e[m]["matched"]]
                   for m in ("paper", "physical")}
        both = [k for k in cases if k in matched["paper"] and k in matched["physical"]]
        orderings = [i for i in _held(claims, name, "paper", ORDERING_CLAIMS)
                     if i in _held(claims, name, "physical", ORDERING_CLAIMS)]
        overshoot = [i for i in _held(claims, name, "paper", OVERSHOOT_CLAIMS)
                     if i in _held(claims, name, "physical", OVERSHOOT_CLAIMS)]
        crit_held = _held(claims, name, "paper", CRITERION_CLAIMS)
        per[name] = {
            "consistent_with_text": ok,
            "consistency": why,
            "outcomes": cases,
            "n_outcomes": len(cases),
            "outcomes_both": both,
            "n_outcomes_both": len(both),
            "outcomes_physical": matched["physical"],
            "n_outcomes_physical": len(matched["physical"]),
            "outcomes_paper": matched["paper"],
            "n_outcomes_paper": len(matched["paper"]),
            "orderings_both": orderings,
            "n_orderings_both": len(orderings),
            "overshoot_both": overshoot,
            "n_overshoot_both": len(overshoot),
            "valid_and_reproducing": len(both) == len(EXPECTED_OUTCOMES),
            # the paper-model criterion claims that hold (kept for the claims table's calibration marks)
            "criterion_claims_held": crit_held,
            "n_criterion_claims_held": len(crit_held),
        }
    candidates = [n for n in order if per[n]["consistent_with_text"]]
    fallback = not candidates
    pool = candidates or list(order)
    best = max(pool, key=lambda n: (*(per[n][k] for k in SCORE_KEYS), -order.index(n)))
    valid = [n for n in candidates if per[n]["valid_and_reproducing"]]
    return {
        "criterion": CRITERION_TEXT,
        "criterion_claims": list(CRITERION_CLAIMS),
        "ordering_claims": list(ORDERING_CLAIMS),
        "overshoot_claims": list(OVERSHOOT_CLAIMS),
        "score_keys": list(SCORE_KEYS),
        "main_interpretation": best,
        "readings": per,
        "candidates": candidates,
        "valid_reproducing_readings": valid,
        "no_valid_reproducing_reading": not valid,
        "reproduces_all": per[best]["valid_and_reproducing"],
        "no_consistent_reading": fallback,
        "why": _why(best, per, candidates, valid),
    }


def _score_text(r: Mapping[str, Any]) -> str:
    n = len(EXPECTED_OUTCOMES)
    return (f"{r['n_outcomes_both']} of the {n} outcomes (physical model alone: {r['n_outcomes_physical']}, the "
            f"paper's alone: {r['n_outcomes_paper']}), {r['n_orderings_both']} of the {len(ORDERING_CLAIMS)} orderings "
            f"and {r['n_overshoot_both']} of the {len(OVERSHOOT_CLAIMS)} overshoot words hold under both models")


SCORE_WORDS = {
    "n_outcomes_both": "outcomes under both models",
    "n_outcomes_physical": "outcomes under the physical model",
    "n_outcomes_paper": "outcomes under the paper's",
    "n_orderings_both": "orderings",
    "n_overshoot_both": "overshoot words",
}


def _decided_by(a: Mapping[str, Any], b: Mapping[str, Any]) -> str:
    """Which part of the score separates ``a`` from ``b`` (the first that differs)."""
    for k in SCORE_KEYS:
        if a[k] != b[k]:
            return f"the {SCORE_WORDS[k]} decide ({a[k]} against {b[k]})"
    return "the two tie on every part of the score, so the study's order decides"


def _why(best: str, per: Mapping[str, Mapping[str, Any]], candidates: Sequence[str], valid: Sequence[str]) -> str:
    """Why the criterion chose ``best`` (one or two sentences)."""
    if valid:
        return (f"{best} is physically valid and reproduces the paper's outcomes: {_score_text(per[best])}; of the "
                f"valid and reproducing readings ({', '.join(valid)}) it has the best score.")
    others = [c for c in candidates if c != best]
    runner_up = max(others, key=lambda c: tuple(per[c][k] for k in SCORE_KEYS)) if others else None
    tail = ""
    if runner_up is not None:
        r = per[runner_up]
        tail = (f" The next best, {runner_up}, has {r['n_outcomes_both']} under both models "
                f"({r['n_outcomes_physical']} physical, {r['n_outcomes_paper']} paper); {_decided_by(per[best], r)}.")
    return (f"No reading consistent with the text is both physically valid and reproducing the paper's outcomes; by "
            f"the stated score {best} is the best: {_score_text(per[best])}.{tail}")


def mark_calibrated(claims: list[dict[str, Any]], chosen: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Mark the criterion's claims as calibrated under the chosen reading (in place; returned for chaining).

    Under every plant model: the reading was chosen for its outcomes under both.
    """
    main = chosen["main_interpretation"]
    for c in claims:
        c["used_by_criterion"] = c["id"] in CRITERION_CLAIMS
        # a criterion claim that fails even under the chosen reading stays "fails": the choice could not make it true
        if c["interpretation"] == main and c["id"] in CRITERION_CLAIMS and c["holds"]:
            c["status"] = "calibrated"
            c["calibrated_by"] = "the main reading was chosen by the criterion to reproduce this outcome"
    return claims


def reference_plant(chosen: Mapping[str, Any], reference: str) -> dict[str, Any]:
    """The plant of the studies beyond the paper (``reference``, :data:`twr.interpretation.MAIN`) beside the choice.

    ``why`` is one sentence every report can print: that the other studies use the chosen reading, or why they
    keep ``reference`` (its score and validity against the chosen one's, from the criterion's own numbers).
    """
    main = chosen["main_interpretation"]
    per = chosen["readings"]
    n = len(EXPECTED_OUTCOMES)
    out: dict[str, Any] = {"reference_interpretation": reference, "main_interpretation": main,
                           "same": reference == main}
    if reference == main:
        out["why"] = (f"The other studies use {reference} (twr.interpretation.MAIN), the reading this criterion "
                      "chooses.")
        return out
    if reference not in per:
        out["why"] = (f"The other studies keep {reference} (twr.interpretation.MAIN, fixed in code): this study did "
                      f"not run it, so the criterion could not compare it with {main}.")
        return out
    r, m = per[reference], per[main]
    out["why"] = (
        f"The other studies keep {reference} (twr.interpretation.MAIN, fixed in code, not written at run time), "
        f"which has {r['n_outcomes_both']} of {n} outcomes under both models ({r['n_outcomes_physical']} physical) "
        f"against {m['n_outcomes_both']} ({m['n_outcomes_physical']}) for {main}: moving them to {main} means "
        "re-tuning and re-certifying each study, a change of its own."
    )
    return out
