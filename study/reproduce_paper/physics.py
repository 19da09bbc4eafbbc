"""The paper's plant model beside the physical one, case by case and claim by claim.

A run of the paper's model (two-sided contact, current demand) that leaves its
validity (:mod:`twr.validity`) is no result; the physical model (unilateral
Coulomb contact, the reading's back-EMF) says what that violation does.  A flag is
not enough: a violation that changes nothing and one that changes the outcome read
differently.  :func:`model_comparison` gives each case one of :data:`EFFECTS`:

- ``"valid"``: the paper's run is physically valid (over its run and the long horizon);
- ``"unchanged"``: it is not, and the physical model has the same outcome (the
  violation changes the transient, not the outcome);
- ``"changed"``: it is not, and the physical model's outcome differs.

:func:`verdict_changes` lists the claims whose verdict differs between the models.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["EFFECTS", "model_comparison", "verdict_changes", "validity_table"]

EFFECTS = ("valid", "unchanged", "changed")
"""What the paper-model run's validity means for its outcome (module docstring)."""


def _outcome(rec: Mapping[str, Any], long: bool) -> str:
    fell, ok = (rec["long_fell"], rec["long_recovered"]) if long else (rec["fell"], rec["recovered"])
    return "recovers" if ok else ("falls" if fell else "upright, not recovered")


def _has_long(rec: Mapping[str, Any]) -> bool:
    return rec.get("long_recovered") is not None


def model_comparison(records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """One entry per interpretation x controller x surface that ran under both models (records' order).

    Outcomes are over the long horizon where both records have one, else over the run; validity of the paper's
    run is over both its run and its long horizon.
    """
    physical = {(r["interpretation"], r["controller"], r["surface"]): r for r in records
                if r.get("model") == "physical"}
    out = []
    for p in records:
        if p.get("model", "paper") != "paper":
            continue
        key = (p["interpretation"], p["controller"], p["surface"])
        q = physical.get(key)
        if q is None:
            continue
        long = _has_long(p) and _has_long(q)
        valid = bool(p["physically_valid"]) and (not long or p["long_physically_valid"] is not False)
        paper_out, phys_out = _outcome(p, long), _outcome(q, long)
        effect = "valid" if valid else ("unchanged" if paper_out == phys_out else "changed")
        out.append({
            "interpretation": key[0],
            "controller": key[1],
            "surface": key[2],
            "horizon_s": p["long_horizon_s"] if long else p["duration_s"],
            "paper_outcome": paper_out,
            "paper_outcome_run_length": _outcome(p, False),
            "paper_physically_valid": valid,
            "paper_violations": list(p["validity_violations"]) + (
                [dict(v, horizon="long") for v in p.get("long_validity_violations") or []
                 if v["name"] not in {x["name"] for x in p["validity_violations"]}] if long else []),
            "physical_outcome": phys_out,
            "physical_outcome_run_length": _outcome(q, False),
            "physical_physically_valid": bool(q["physically_valid"]) and (
                not long or q["long_physically_valid"] is not False),
            "physical_flight_time_s": q.get("flight_time_s"),
            "physical_slide_time_s": q.get("slide_time_s"),
            "effect": effect,
        })
    return out


def validity_table(records: Sequence[Mapping[str, Any]], model: str = "paper") -> list[dict[str, Any]]:
    """Per interpretation, over its runs of ``model``: the smallest ``N``, the largest ``|F|/N`` and wheel speed.

    ``max_friction_utilisation`` is over no-slip runs only (a slip surface's law stays within its own peak);
    ``no_load_wheel_speed_rad_s`` is the reading's (the same in every run of it).
    """
    out = []
    names = list(dict.fromkeys(r["interpretation"] for r in records if r.get("model", "paper") == model))
    for name in names:
        rs = [r for r in records if r["interpretation"] == name and r.get("model", "paper") == model]
        floor = [r for r in rs if r["surface"] == "no_slip"]
        out.append({
            "interpretation": name,
            "model": model,
            "min_normal_force_N": min(r["min_normal_force_N"] for r in rs),
            "max_friction_utilisation_no_slip": max((r["max_friction_utilisation"] for r in floor), default=None),
            "max_relative_wheel_speed_rad_s": max(r["max_relative_wheel_speed_rad_s"] for r in rs),
            "no_load_wheel_speed_rad_s": rs[0]["no_load_wheel_speed_rad_s"],
            "n_runs": len(rs),
            "n_physically_valid": sum(1 for r in rs if r["physically_valid"]),
        })
    return out


def verdict_changes(claims: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Claims (id, interpretation) whose status differs between the paper's and the physical model."""
    by = {(c["id"], c["interpretation"], c.get("model", "paper")): c for c in claims}
    out = []
    for (cid, name, model), c in by.items():
        if model != "paper":
            continue
        q = by.get((cid, name, "physical"))
        if q is not None and q["status"] != c["status"]:
            out.append({"id": cid, "interpretation": name, "paper": c["status"], "physical": q["status"],
                        "paper_evidence": c["evidence"], "physical_evidence": q["evidence"]})
    return out
