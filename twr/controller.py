"""The controller interface that the simulator drives.

A controller maps the sampled measurement (here the full plant state, as the
paper's Sec. 2.4 assumes) to demanded currents ``[u_drive, u_rw]`` in A.  The
simulator owns the loop, the zero-order hold, the saturation and the fall
detection; controllers only compute.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from twr.state import N_STATES

__all__ = ["Controller", "LinearStateFeedback"]


@runtime_checkable
class Controller(Protocol):
    """Anything the simulator can drive."""

    name: str

    def reset(self) -> None:
        """Forget internal state before a new run."""
        ...

    def __call__(self, t: float, z: np.ndarray) -> np.ndarray:
        """Demanded currents ``[u_drive, u_rw]`` (A) at time ``t`` for measurement ``z``."""
        ...


@dataclass(frozen=True)
class LinearStateFeedback:
    """``u = G z``: a static gain on the plant state.

    The paper's integral states are exact functions of the plant state (for
    example ``int (phi_dot - x_dot / r) dt = phi - x / r`` from rest), so
    every LQR of Sec. 3 is a constant ``2 x 7`` matrix ``G`` here.  The
    simulator recognises this class and runs the whole closed loop in compiled
    code.
    """

    name: str
    gain: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        g = np.asarray(self.gain, dtype=float)
        if g.shape != (2, N_STATES):
            raise ValueError(f"LinearStateFeedback.gain must have shape (2, {N_STATES}), got {g.shape}")
        if not np.all(np.isfinite(g)):
            raise ValueError("LinearStateFeedback.gain contains NaN or inf")
        object.__setattr__(self, "gain", g)

    def reset(self) -> None:
        """Stateless: nothing to reset."""

    def __call__(self, t: float, z: np.ndarray) -> np.ndarray:
        return self.gain @ z
