"""A point's verdict from its nine runs: outcomes, physical validity, orderings; and which runs need the contact model.

The rule for contact (the two-sided models are the paper's; :mod:`twr.contact` is the physics they assume away):

- a two-sided run that keeps its wheels on the ground (``N > 0``) and within the floor's friction
  (``|F| / N <= mu_max`` on no-slip ground) is what the unilateral contact would give too (it sticks or follows
  the slip law throughout), so it stands;
- a run that does not (``lift_off``, ``friction``: :data:`~study.common.envelope.runs.CONTACT_VIOLATIONS`) is run
  again with the unilateral contact, and that run, where the wheels may slide or leave the ground, replaces it:
  its outcome is the physical one, and it is valid if its wheel speed stays within the drive's no-load speed;
- a rerun is needed only where it can change the verdict: a point that already has a standing run with the
  wrong outcome, or a standing run that exceeds the no-load speed, is outside whatever its other runs do.

A point is *inside* the envelope when all nine outcomes of Figs. 5-9 are reproduced by physically valid runs.
Its orderings (:data:`~study.common.paper_outcomes.ORDERINGS`) are evaluated on the same runs, and only where
they are all valid.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from study.common.envelope.runs import CONTACT_VIOLATIONS
from study.common.paper_outcomes import (
    EXPECTED_OUTCOMES,
    ORDERINGS,
    ordering_verdicts,
    orderings_matched,
    outcome_verdict,
)

__all__ = ["needs_contact", "disqualifies", "runs_to_rerun", "point_verdict"]

Key = tuple[str, str]
Runs = Mapping[Key, Mapping[str, Any]]


def _names(run: Mapping[str, Any]) -> set[str]:
    return {v["name"] for v in run["validity_violations"]}


def needs_contact(run: Mapping[str, Any]) -> bool:
    """A two-sided run that leaves the assumptions of its contact model (lift-off, or friction beyond the floor's)."""
    return run["model"] == "two_sided" and bool(_names(run) & set(CONTACT_VIOLATIONS))


def disqualifies(run: Mapping[str, Any], key: Key) -> bool:
    """A standing run (no contact rerun can change it) that puts its point outside: wrong outcome, or invalid."""
    if needs_contact(run):
        return False
    return bool(run["recovered"]) != EXPECTED_OUTCOMES[key] or not run["physically_valid"]


def runs_to_rerun(runs: Runs) -> list[Key]:
    """The (controller, surface) runs of one point to run again with the unilateral contact (module docstring)."""
    if any(disqualifies(runs[k], k) for k in EXPECTED_OUTCOMES):
        return []
    return [k for k in EXPECTED_OUTCOMES if needs_contact(runs[k])]


def point_verdict(runs: Runs, dt_s: float) -> dict[str, Any]:
    """The verdict of one point from its final runs (two-sided, or their contact reruns).

    Keys: ``outcomes_matched``, ``n_outcomes_matched``, ``outcomes_missed``, ``physically_valid`` (every run),
    ``paper_model_valid`` (no run needed the contact model), ``inside``, ``orderings_matched`` (``None`` where
    the runs are not all valid, or an ordering is not evaluated), ``n_orderings_held``, ``orderings`` (per
    ordering: status and margin), ``contact_model_runs``, ``max_flight_time_s``, ``max_slide_time_s``,
    ``violations`` (``"controller/surface: name at t s"``), ``runs`` (per run: outcome, settling time,
    validity and model).
    """
    keys = list(EXPECTED_OUTCOMES)
    oc = outcome_verdict(runs)
    valid = all(bool(runs[k]["physically_valid"]) for k in keys)
    still_two_sided_invalid = [k for k in keys if needs_contact(runs[k])]
    contact_runs = [k for k in keys if runs[k]["model"] == "contact"]
    ords = ordering_verdicts(runs, dt_s)
    violations = [f"{c}/{s}: {v['name']} at {v['t_s']:.3f} s" for (c, s) in keys
                  for v in runs[c, s]["validity_violations"]]
    flights = [runs[k]["flight_time_s"] for k in contact_runs if runs[k]["flight_time_s"] is not None]
    slides = [runs[k]["slide_time_s"] for k in contact_runs if runs[k]["slide_time_s"] is not None]
    return {
        "outcomes_matched": oc["outcomes_matched"],
        "n_outcomes_matched": oc["n_outcomes_matched"],
        "outcomes_missed": oc["missed"],
        "physically_valid": valid,
        "paper_model_valid": valid and not contact_runs and not still_two_sided_invalid,
        "inside": bool(oc["outcomes_matched"] and valid),
        "orderings_matched": orderings_matched(ords) if valid else None,
        "n_orderings_held": sum(1 for o in ords.values() if o["status"] == "holds") if valid else None,
        "n_orderings": len(ORDERINGS),
        "orderings": {name: {"status": o["status"], "margin_s": o["margin_s"]} for name, o in ords.items()},
        "contact_model_runs": [f"{c}/{s}" for (c, s) in contact_runs],
        "max_flight_time_s": max(flights) if flights else None,
        "max_slide_time_s": max(slides) if slides else None,
        "violations": violations,
        "runs": {f"{c}/{s}": {"recovered": runs[c, s]["recovered"], "settling_time_s": runs[c, s]["settling_time_s"],
                              "t_fall_s": runs[c, s]["t_fall_s"], "physically_valid": runs[c, s]["physically_valid"],
                              "model": runs[c, s]["model"],
                              "max_relative_wheel_speed_rad_s": runs[c, s]["max_relative_wheel_speed_rad_s"],
                              "min_normal_force_N": runs[c, s]["min_normal_force_N"],
                              "max_friction_utilisation": runs[c, s]["max_friction_utilisation"]}
                 for (c, s) in keys},
    }
