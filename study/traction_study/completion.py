"""When a traction-study run counts as completed, per scenario kind (one rule for the scenarios and the campaign).

A run is *completed* if it did not fall, stayed within the model's validity (:mod:`twr.validity`: wheels on
the ground, the motor below its no-load speed), and at the end

- its position is within :attr:`CompletionRule.position_tol` of the commanded position
  (``x0 + int v_ref``): ``position_abs_m`` plus ``position_rel`` of the commanded distance;
- its speed follows the command: the RMS speed error over the last ``final_window_s`` is at most
  ``final_speed_mps``.

The same two tests serve every kind (:data:`study.traction_study.scenarios.KINDS`); what changes with the kind
is the commanded position (``x0`` for a hold, the stop point for a stop, the moving reference for a drive, the
command's own for a pushed run).  A hold or a pushed run therefore cannot pass by staying up while drifting:
a robot that creeps away at 0.2 m/s fails the speed test, one that has been carried off fails the position
test.  The earlier rule (at least 90 % of the commanded distance, less 5 cm) passed a hold whatever the
drift, since the commanded distance of a hold is zero.

The tolerances are set from the robot, not from the results: 0.25 m is a little more than the wheel radius
(0.196 m: the robot ends within about a wheel of where it was told to be), 10 % of the distance allows the
lag of a velocity loop, and 0.1 m/s is a fifth of the largest commanded speed of the campaign.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["CompletionRule", "RULE", "REASONS", "judge", "end_errors"]

REASONS: tuple[str, ...] = ("fell", "invalid", "position", "speed")
"""Why a run is not completed, in the order the tests are applied (the first that fails is reported)."""


@dataclass(frozen=True)
class CompletionRule:
    """The tolerances of the module docstring (SI units)."""

    position_abs_m: float = 0.25
    position_rel: float = 0.10
    final_speed_mps: float = 0.10
    final_window_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ("position_abs_m", "position_rel", "final_speed_mps", "final_window_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0):
                raise ValueError(f"CompletionRule.{name} must be a finite number >= 0, got {v!r}")
        if self.final_window_s == 0:
            raise ValueError("CompletionRule.final_window_s must be > 0")

    def position_tol(self, commanded_distance_m: float) -> float:
        """Largest accepted ``|x(T) - x_ref(T)|`` (m)."""
        return self.position_abs_m + self.position_rel * abs(commanded_distance_m)

    def record(self) -> dict[str, Any]:
        return {"position_abs_m": self.position_abs_m, "position_rel": self.position_rel,
                "final_speed_mps": self.final_speed_mps, "final_window_s": self.final_window_s,
                "text": f"not fallen, physically valid, |x(T) - x_ref(T)| <= {self.position_abs_m:g} m + "
                        f"{100 * self.position_rel:g} % of the commanded distance, and RMS speed error over the "
                        f"last {self.final_window_s:g} s <= {self.final_speed_mps:g} m/s"}


RULE = CompletionRule()
"""The study's rule."""


def end_errors(t: np.ndarray, x: np.ndarray, x_dot: np.ndarray, x_ref: np.ndarray, v_ref: np.ndarray,
               window_s: float) -> tuple[float, float]:
    """``(x(T) - x_ref(T), RMS of x_dot - v_ref over the last window_s)`` of a run's samples."""
    t, x, x_dot, x_ref, v_ref = (np.asarray(a, float) for a in (t, x, x_dot, x_ref, v_ref))
    if t.size == 0:
        raise ValueError("end_errors needs at least one sample")
    last = t >= t[-1] - window_s
    return float(x[-1] - x_ref[-1]), float(np.sqrt(np.mean((x_dot[last] - v_ref[last]) ** 2)))


def judge(fell: bool, valid: bool, position_error_m: float, final_speed_error_mps: float,
          commanded_distance_m: float, rule: CompletionRule = RULE) -> str | None:
    """``None`` if completed, else the first reason of :data:`REASONS` that fails."""
    if fell:
        return "fell"
    if not valid:
        return "invalid"
    if not abs(position_error_m) <= rule.position_tol(commanded_distance_m):
        return "position"
    if not final_speed_error_mps <= rule.final_speed_mps:
        return "speed"
    return None
