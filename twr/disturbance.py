"""Pushes: horizontal force pulses on the body at its centre of mass.

A :class:`Push` is a rectangular force pulse of ``impulse_Ns / duration_s``
newtons on ``[t_s, t_s + duration_s)``, horizontal, positive forward, applied
at the centre of mass of the body (the IB).  :mod:`twr.dynamics` turns it into
the generalised forces ``Q_x = F``, ``Q_theta = c_P cos(theta + beta) F``.

The simulator (:func:`twr.simulate.simulate`) holds the force constant over
each control period, like the currents: :func:`period_forces` gives, for each
period ``[k dt, (k + 1) dt)``, the mean force of all pushes over that period.
The impulse of every push is therefore applied exactly, whatever its timing;
its shape is resolved to the control period (a 20 ms pulse is one period at
50 Hz, twenty at 1 kHz).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["Push", "period_forces", "check_pushes"]


@dataclass(frozen=True)
class Push:
    """A horizontal force pulse on the body at its centre of mass.

    Parameters
    ----------
    t_s
        Start (s), ``>= 0``.
    impulse_Ns
        Impulse (N s), positive forward.
    duration_s
        Length of the pulse (s), ``> 0``.
    """

    t_s: float
    impulse_Ns: float
    duration_s: float = 0.02

    def __post_init__(self) -> None:
        for name in ("t_s", "impulse_Ns", "duration_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"Push.{name} must be a finite number, got {v!r}")
        if self.t_s < 0:
            raise ValueError(f"Push.t_s must be >= 0, got {self.t_s!r}")
        if self.duration_s <= 0:
            raise ValueError(f"Push.duration_s must be > 0, got {self.duration_s!r}")

    @property
    def force_N(self) -> float:
        """The force during the pulse (N)."""
        return self.impulse_Ns / self.duration_s

    def record(self) -> dict[str, float]:
        """Plain data for result metadata."""
        return asdict(self)


def check_pushes(pushes: Sequence[Push], duration_s: float) -> tuple[Push, ...]:
    """The pushes as a tuple, after checking that each is a :class:`Push` that starts within the run."""
    out = tuple(pushes)
    for i, push in enumerate(out):
        if not isinstance(push, Push):
            raise TypeError(f"pushes[{i}] must be a twr.disturbance.Push, got {type(push).__name__}")
        if push.t_s >= duration_s:
            raise ValueError(f"pushes[{i}] starts at {push.t_s} s, at or after the end of the {duration_s} s run")
    return out


def period_forces(pushes: Sequence[Push], n_periods: int, dt: float) -> np.ndarray:
    """Mean push force (N) over each control period ``[k dt, (k + 1) dt)``, ``k = 0 .. n_periods - 1``.

    ``sum(period_forces(...)) * dt`` is the total impulse of the pushes that
    end within the run (a pulse running past the end is cut there).
    """
    f = np.zeros(n_periods)
    start = np.arange(n_periods) * dt
    for push in pushes:
        overlap = np.clip(np.minimum(start + dt, push.t_s + push.duration_s) - np.maximum(start, push.t_s), 0.0, None)
        f += push.force_N * overlap / dt
    return f
