"""The controller interface that the simulator drives.

A controller maps the sampled measurement ``y`` to demanded currents
``[u_drive, u_rw]`` in A.  ``y`` is the full plant state of
:mod:`twr.state` (the paper's Sec. 2.4 assumes full state feedback), exact
or through a sensor model (:mod:`twr.rig.sensors`); the controller gets its
own copy each period.  The simulator owns the loop, the zero-order hold, the
saturation and the fall detection; controllers compute, and own their
internal states (integrators, warm starts, estimates), which :meth:`reset`
clears before a run.

A controller may report per-step information (solver times, iterations,
status) through an optional ``info()`` method, which the simulator calls right
after each ``__call__`` and stores in :attr:`twr.simulate.SimResult.info`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from twr.state import N_STATES

__all__ = ["Controller", "InfoController", "LinearStateFeedback", "LinearController"]


@runtime_checkable
class Controller(Protocol):
    """Anything the simulator can drive (``info()`` is optional and not part of the runtime check)."""

    name: str

    def reset(self) -> None:
        """Forget internal state before a new run."""
        ...

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        """Demanded currents ``[u_drive, u_rw]`` (A), shape ``(2,)``, at time ``t`` for measurement ``y`` (7,)."""
        ...


class InfoController(Controller, Protocol):
    """A controller with a per-step record (the optional part of the protocol)."""

    def info(self) -> Mapping[str, float | int | bool | str]:
        """What the last ``__call__`` did (numbers, booleans or strings)."""
        ...


def _matrix(owner: str, name: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    m = np.array(value, dtype=float, copy=True)
    if m.size == 0 and 0 in shape:
        m = m.reshape(shape)
    if m.shape != shape:
        raise ValueError(f"{owner}.{name} must have shape {shape}, got {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError(f"{owner}.{name} contains NaN or inf")
    m.setflags(write=False)
    return m


@dataclass(frozen=True)
class LinearStateFeedback:
    """``u = G y``: a static gain on the measured state.

    The paper's integral states are exact functions of the plant state (for
    example ``int (phi_dot - x_dot / r) dt = phi - x / r`` from rest), so
    every LQR of Sec. 3 is a constant ``2 x 7`` matrix ``G`` here.  The
    simulator recognises this class and runs the whole closed loop in compiled
    code.
    """

    name: str
    gain: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "gain", _matrix("LinearStateFeedback", "gain", self.gain, (2, N_STATES)))

    def reset(self) -> None:
        """Stateless: nothing to reset."""

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        return self.gain @ y


class LinearController:
    """A discrete-time linear controller on the measurement, with its own state ``x_c``.

    One control period ``k`` (period :attr:`dt`)::

        u[k]      = C x_c[k] + D y[k]
        x_c[k+1]  = A x_c[k] + B y[k]

    from ``x_c[0] = x0`` after :meth:`reset`.  The rig controller's integral
    of the RW speed, ``xi[k+1] = xi[k] + dt y_omega[k]``, is one
    (``A = 1``, ``B = dt e_omega``).  The simulator recognises this class and
    runs the closed loop, controller state included, in compiled code; it
    checks that :attr:`dt` is its control period.

    Parameters
    ----------
    name
        Display name.
    A, B, C, D
        ``(n, n)``, ``(n, 7)``, ``(2, n)`` and ``(2, 7)`` matrices.
    dt
        The control period (s) the matrices are discretised for.
    x0
        Initial controller state (default zeros).
    state_names
        Names of the controller states (for records).
    """

    def __init__(self, name: str, A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, dt: float,
                 x0: np.ndarray | None = None, state_names: tuple[str, ...] | None = None) -> None:
        if not (isinstance(dt, (int, float)) and np.isfinite(dt) and dt > 0):
            raise ValueError(f"LinearController.dt must be > 0, got {dt!r}")
        n = np.asarray(A).shape[0] if np.ndim(A) == 2 else 0
        self.name = name
        self.A = _matrix("LinearController", "A", A, (n, n))
        self.B = _matrix("LinearController", "B", B, (n, N_STATES))
        self.C = _matrix("LinearController", "C", C, (2, n))
        self.D = _matrix("LinearController", "D", D, (2, N_STATES))
        self.dt = float(dt)
        self.x0 = _matrix("LinearController", "x0", np.zeros(n) if x0 is None else x0, (n,))
        names = tuple(state_names) if state_names is not None else tuple(f"xc{i}" for i in range(n))
        if len(names) != n:
            raise ValueError(f"LinearController.state_names must have {n} names, got {len(names)}")
        self.state_names = names
        self.state = self.x0.copy()

    @property
    def n_states(self) -> int:
        """Number of controller states."""
        return self.A.shape[0]

    def reset(self) -> None:
        """Back to ``x_c = x0``."""
        self.state = self.x0.copy()

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        u = self.C @ self.state + self.D @ y
        self.state = self.A @ self.state + self.B @ y
        return u

    def __repr__(self) -> str:
        return f"LinearController({self.name!r}, n_states={self.n_states}, dt={self.dt})"
