"""Plain-text pieces of the Section 5 results, shared by the claims
(:mod:`study.reproduce_paper.section5_claims`) and the report.

They format saved results only (dicts from ``section5.json``), so both layers can use them.
"""

from __future__ import annotations

from typing import Any

from reports.common.text import num

__all__ = ["PAPER", "PERIOD_TOLERANCE", "f", "outcome", "mode", "modes_text", "paired"]

PAPER: dict[str, float] = {
    "reduced_fall_s": 38.0,  # Sec. 5.1: "falls after about 38 seconds"
    "augmented_balance_s": 600.0,  # "over 10 minutes"
    "period_s": 0.4,  # "a period of about 0.4 seconds"
    "no_slip_fail_s": 10.0,  # Sec. 5.2: "unable to keep the robot balanced for longer than 10 seconds"
    "reduced_settle_s": 5.0,  # "reaching steady state within 5 and 15 seconds respectively"
    "augmented_settle_s": 15.0,
}
"""The paper's Section 5 numbers that the claims test and the report draws (one definition for both)."""
PERIOD_TOLERANCE = 0.25
"""'About 0.4 s': a period within +-25 % of the paper's."""


def f(x: float | None, fmt: str = ".2f", none: str = "-") -> str:
    """``x`` in the format ``fmt`` (:func:`reports.common.text.num`), ``none`` if it is missing.

    The claims' evidence (``claims.json``) is written with it, so its output stays as it was; a text that puts a
    unit after it should pass the unit to :func:`reports.common.text.num` instead (a missing value then has none).
    """
    return num(x, spec=fmt, missing=none)


def outcome(m: dict[str, Any]) -> str:
    return f"fell at {m['t_fall_s']:.2f} s" if m["fell"] else f"balanced {m['duration_s']:.0f} s"


def mode(results: dict[str, Any], variant: str, ctrl: str, delay: int, model: str = "imu") -> dict[str, Any]:
    return next(
        d
        for d in results["delay_sweep"]
        if d["variant"] == variant
        and d["controller"] == ctrl
        and d["delay_steps"] == delay
        and d.get("delay_model", "imu") == model
    )


def modes_text(modes: list[list[float]] | None) -> str:
    """All complex pairs of a linearised loop, sorted by period: 'period s / damping, ...'."""
    if not modes:
        return "-"
    return ", ".join(f"{p:.2f} s / {z:.2f}" for p, z in modes)


def paired(rig: list[list[float]], other: list[list[float]]) -> list[tuple[float, float, float, float]]:
    """Pair the rig's modes with another loop's, like with like: the i-th shortest period with the i-th shortest.

    Returns ``(rig period, rig damping, other period, other damping)`` for as many pairs as the rig has.
    """
    return [(r[0], r[1], o[0], o[1]) for r, o in zip(sorted(rig), sorted(other), strict=False)]
