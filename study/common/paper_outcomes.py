"""What the paper reports of its Sec. 4 simulations, as data: who recovers where, and who settles faster.

Shared by the reproduction (its criterion, :mod:`study.reproduce_paper.criterion`) and the actuator envelope
(:mod:`study.common.envelope`): both ask whether a plant reproduces these.

- :data:`EXPECTED_OUTCOMES`: Figs. 5, 6, 8 and 9, (controller, surface) -> recovers from the initial tilt;
- :data:`ORDERINGS`: the settling-time comparisons of Secs. 3.1, 4.1, 4.2 and the abstract, one pair each, with
  the claims of :mod:`study.reproduce_paper.claims` that contain it (a claim may be a conjunction of several).

A verdict is computed from run records (``recovered``, ``settling_time_s``; the keys of
:func:`study.common.records.metrics_record`).  An ordering is evaluated only between two recovered runs that
both settle, and a difference smaller than :data:`ORDERING_RESOLUTION_SAMPLES` control periods is a tie
(``"not_evaluated"``): each settling time is a sample time, known to one period, so a difference of one period
cannot order two runs.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = [
    "PAPER_CONTROLLERS",
    "PAPER_SURFACES",
    "EXPECTED_OUTCOMES",
    "Ordering",
    "ORDERINGS",
    "ORDERING_RESOLUTION_SAMPLES",
    "outcome_verdict",
    "ordering_verdicts",
    "orderings_matched",
]

PAPER_CONTROLLERS: tuple[str, ...] = ("baseline", "low_friction", "reaction_wheel")
PAPER_SURFACES: tuple[str, ...] = ("no_slip", "ice", "frictionless")

EXPECTED_OUTCOMES: dict[tuple[str, str], bool] = {
    (c, s): not (c == "baseline" and s == "frictionless") for c in PAPER_CONTROLLERS for s in PAPER_SURFACES
}
"""(controller, surface) -> recovers, as the paper reports it (Figs. 5, 6, 8, 9)."""

ORDERING_RESOLUTION_SAMPLES = 2
"""Settling times that differ by fewer control periods than this are a tie (module docstring)."""

Key = tuple[str, str]
Table = Mapping[Key, Mapping[str, Any]]


@dataclass(frozen=True)
class Ordering:
    """``faster`` settles before ``slower`` (2 % band), as the paper says; ``claims``: the claim ids containing it."""

    faster: Key
    slower: Key
    claims: tuple[str, ...]

    @property
    def name(self) -> str:
        """``"reaction_wheel/ice < baseline/ice"``: a stable key for records."""
        return f"{self.faster[0]}/{self.faster[1]} < {self.slower[0]}/{self.slower[1]}"


ORDERINGS: tuple[Ordering, ...] = (
    Ordering(("baseline", "no_slip"), ("baseline", "ice"), ("s3-baseline-deteriorates",)),
    Ordering(("low_friction", "no_slip"), ("baseline", "no_slip"),
             ("s4-lf-faster-no-slip", "s4-new-outperform-baseline")),
    Ordering(("reaction_wheel", "no_slip"), ("baseline", "no_slip"),
             ("s4-rw-fastest-no-slip", "s4-new-outperform-baseline")),
    Ordering(("reaction_wheel", "no_slip"), ("low_friction", "no_slip"), ("s4-rw-fastest-no-slip",)),
    Ordering(("low_friction", "ice"), ("baseline", "ice"), ("s4-new-beat-baseline-ice", "s4-new-outperform-baseline")),
    Ordering(("reaction_wheel", "ice"), ("baseline", "ice"),
             ("s4-new-beat-baseline-ice", "s4-rw-fastest-ice", "s4-new-outperform-baseline")),
    Ordering(("reaction_wheel", "ice"), ("low_friction", "ice"), ("s4-rw-fastest-ice",)),
)
"""Every settling-time comparison the paper states for its three LQRs (Secs. 3.1, 4.1, 4.2, abstract)."""


def outcome_verdict(table: Table) -> dict[str, Any]:
    """Which of :data:`EXPECTED_OUTCOMES` a set of runs reproduces.

    Parameters
    ----------
    table
        (controller, surface) -> a record with ``recovered``; every key of :data:`EXPECTED_OUTCOMES` must be there.

    Returns
    -------
    dict
        ``outcomes_matched`` (all of them), ``n_outcomes_matched``, ``n_outcomes`` and ``missed``
        (``"controller/surface"`` of every mismatch).
    """
    missing = [f"{c}/{s}" for (c, s) in EXPECTED_OUTCOMES if (c, s) not in table]
    if missing:
        raise KeyError(f"no run for {', '.join(missing)}")
    missed = [f"{c}/{s}" for (c, s), want in EXPECTED_OUTCOMES.items() if bool(table[c, s]["recovered"]) != want]
    return {"outcomes_matched": not missed, "n_outcomes_matched": len(EXPECTED_OUTCOMES) - len(missed),
            "n_outcomes": len(EXPECTED_OUTCOMES), "missed": missed}


def ordering_verdicts(table: Table, dt_s: float) -> dict[str, dict[str, Any]]:
    """Each ordering of :data:`ORDERINGS`: ``status`` (``holds``, ``fails``, ``not_evaluated``), margin and reason.

    ``margin_s`` is ``t_s(slower) - t_s(faster)`` (positive when the ordering holds); a tie is a margin below
    :data:`ORDERING_RESOLUTION_SAMPLES` x ``dt_s`` in size.  A pair with a run that does not recover or does not
    settle is ``not_evaluated`` (the paper compares recovered, settled responses).
    """
    if not (dt_s > 0):
        raise ValueError(f"dt_s must be > 0, got {dt_s!r}")
    tie = ORDERING_RESOLUTION_SAMPLES * dt_s
    out: dict[str, dict[str, Any]] = {}
    for o in ORDERINGS:
        fast, slow = table[o.faster], table[o.slower]
        bad = [f"{k[0]}/{k[1]}" for k, r in ((o.faster, fast), (o.slower, slow))
               if not r["recovered"] or r["settling_time_s"] is None]
        if bad:
            out[o.name] = {"status": "not_evaluated", "margin_s": None,
                           "reason": f"{' and '.join(bad)} did not recover and settle"}
            continue
        margin = float(slow["settling_time_s"]) - float(fast["settling_time_s"])
        if abs(margin) < tie - 1e-12:
            out[o.name] = {"status": "not_evaluated", "margin_s": margin,
                           "reason": f"settling times within {ORDERING_RESOLUTION_SAMPLES} control periods"}
        else:
            out[o.name] = {"status": "holds" if margin > 0 else "fails", "margin_s": margin, "reason": ""}
    return out


def orderings_matched(verdicts: Mapping[str, Mapping[str, Any]]) -> bool | None:
    """``True`` if every ordering holds, ``False`` if any fails, ``None`` otherwise (one or more not evaluated)."""
    statuses = [v["status"] for v in verdicts.values()]
    if "fails" in statuses:
        return False
    return True if all(s == "holds" for s in statuses) else None
