r"""Velocity commands and the reference state that a regulator tracks.

The paper's controllers regulate to zero.  A velocity command ``v_ref(t)``
enters as

.. math::  u = u_{ref}(t) + G\,(y - z_{ref}(t))

with a reference state that the plant can hold while it rolls without slip
(``v_r = 0``, so ``mu = 0`` on every surface, and the reference is the same on
ice, dry ground or a frictionless strip):

- ``x_ref = int v_ref dt`` (exact for the piecewise-linear profile),
  ``x_dot_ref = v_ref``, ``phi_ref = x_ref / r``, ``phi_dot_ref = v_ref / r``;
- ``omega_ref = 0`` and ``theta_dot_ref = 0``;
- ``theta_ref`` the quasi-static lean of a commanded acceleration ``a_ref``:
  rolling without slip at ``a_ref`` needs the net wheel torque
  ``T_ref = (I_W / r + r m_T) a_ref`` (wheel inertia and the traction force
  ``m_T a_ref``), which the body reacts, and ``a a_ref`` of inertial lean, so
  ``a g sin(theta_ref) = T_ref + a a_ref`` (``cos(theta) = 1`` in the
  inertial terms); at constant speed ``theta_ref = 0``;
- ``u_ref = [(T_ref + b_drive v_ref / r) / k_drive, 0]``: the current that
  makes that net torque against gear friction (Eq. 3, gear speed
  ``phi_dot - theta_dot = v_ref / r``), so that the reference is an
  equilibrium of the plant at constant speed (tested).

Each controller's integral states are functions of ``y - z_ref`` in the same
way as of ``y``: the baseline's ``int (x_dot - v_ref) dt = x - x_ref``, the
slip integral ``phi - x / r`` is unchanged because ``phi_ref = x_ref / r``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from twr.params import PlantParams
from twr.state import N_STATES, PHI, PHI_DOT, THETA, X_DOT, X

__all__ = ["VelocityProfile", "Reference", "ReferenceTracking", "EstimatingTracking", "ProfileError"]


class ProfileError(ValueError):
    """A malformed velocity command; the message names the problem."""


@dataclass(frozen=True)
class VelocityProfile:
    """A piecewise-linear velocity command ``v_ref(t)`` through knots ``(t_i, v_i)``.

    ``v_ref`` is ``v_0`` before ``t_0`` and ``v_last`` after the last knot; a
    repeated time is a step.  Build one with :meth:`step`, :meth:`ramp` or
    :meth:`drive_then_stop`.
    """

    name: str
    times: tuple[float, ...]
    speeds: tuple[float, ...]

    def __post_init__(self) -> None:
        t, v = tuple(float(a) for a in self.times), tuple(float(a) for a in self.speeds)
        if len(t) != len(v) or not t:
            raise ProfileError(f"profile {self.name!r}: need as many speeds as times (>= 1), got {len(v)} and {len(t)}")
        if not all(math.isfinite(a) for a in (*t, *v)):
            raise ProfileError(f"profile {self.name!r}: times and speeds must be finite")
        if t[0] < 0 or any(b < a for a, b in zip(t, t[1:], strict=False)):
            raise ProfileError(f"profile {self.name!r}: times must be >= 0 and non-decreasing, got {t}")
        object.__setattr__(self, "times", t)
        object.__setattr__(self, "speeds", v)

    @classmethod
    def hold(cls, name: str = "hold") -> VelocityProfile:
        """No command: balance in place."""
        return cls(name, (0.0,), (0.0,))

    @classmethod
    def step(cls, v: float, t0: float, name: str = "step") -> VelocityProfile:
        """``0`` until ``t0``, then ``v``."""
        return cls(name, (t0, t0), (0.0, v))

    @classmethod
    def ramp(cls, v: float, t0: float, t1: float, name: str = "ramp") -> VelocityProfile:
        """``0`` until ``t0``, linear to ``v`` at ``t1``, then ``v``."""
        return cls(name, (t0, t1), (0.0, v))

    @classmethod
    def drive_then_stop(cls, v: float, t0: float, t_ramp: float, t_cruise: float,
                        name: str = "drive_stop") -> VelocityProfile:
        """Ramp to ``v`` over ``t_ramp`` from ``t0``, cruise ``t_cruise``, ramp back to rest over ``t_ramp``."""
        t1 = t0 + t_ramp
        t2 = t1 + t_cruise
        return cls(name, (t0, t1, t2, t2 + t_ramp), (0.0, v, v, 0.0))

    def velocity(self, t: float) -> float:
        """``v_ref(t)`` (m/s); at a step the value after it."""
        return float(self._eval(t)[0])

    def acceleration(self, t: float) -> float:
        """``d v_ref / dt`` (m/s^2) on the segment holding ``t`` (steps count as 0)."""
        return float(self._eval(t)[1])

    def position(self, t: float) -> float:
        """``int_0^t v_ref dt`` (m), exact."""
        return float(self._eval(t)[2])

    def _eval(self, t: float) -> tuple[float, float, float]:
        ts, vs = self.times, self.speeds
        if t < ts[0]:
            return vs[0], 0.0, vs[0] * t
        x = vs[0] * ts[0]
        for i in range(len(ts) - 1):
            t0, t1, v0, v1 = ts[i], ts[i + 1], vs[i], vs[i + 1]
            if t1 == t0:
                continue
            slope = (v1 - v0) / (t1 - t0)
            if t < t1:
                dt = t - t0
                return v0 + slope * dt, slope, x + v0 * dt + 0.5 * slope * dt * dt
            x += 0.5 * (v0 + v1) * (t1 - t0)
        return vs[-1], 0.0, x + vs[-1] * (t - ts[-1])

    @property
    def v_max(self) -> float:
        """Largest commanded speed magnitude (m/s)."""
        return max(abs(v) for v in self.speeds)

    def record(self) -> dict[str, object]:
        """Plain data for metadata."""
        return {"name": self.name, "times_s": list(self.times), "speeds_mps": list(self.speeds)}


@dataclass(frozen=True)
class Reference:
    """``z_ref(t)`` and ``u_ref(t)`` of a velocity command for plant ``p`` (see the module docstring)."""

    profile: VelocityProfile
    p: PlantParams = field(repr=False)
    feedforward: bool = True
    x0: float = 0.0  # start position (m): x_ref = x0 + int v_ref, phi_ref = x_ref / r

    def state(self, t: float) -> np.ndarray:
        """The reference plant state ``z_ref(t)`` (7,)."""
        p, pr = self.p, self.profile
        v, a, x = pr.velocity(t), pr.acceleration(t), self.x0 + pr.position(t)
        z = np.zeros(N_STATES)
        z[X], z[X_DOT], z[PHI], z[PHI_DOT] = x, v, x / p.r, v / p.r
        z[THETA] = math.asin(max(-1.0, min(1.0, (self._net_torque(a) + p.a * a) / (p.a * p.g))))
        return z

    def _net_torque(self, a: float) -> float:
        p = self.p
        return (p.I_W / p.r + p.r * p.m_T) * a

    def input(self, t: float) -> np.ndarray:
        """Feedforward currents ``u_ref(t)`` (A): the drive current that holds the reference rolling."""
        if not self.feedforward:
            return np.zeros(2)
        v, a = self.profile.velocity(t), self.profile.acceleration(t)
        return np.array([(self._net_torque(a) + self.p.b_drive * v / self.p.r) / self.p.k_drive, 0.0])


@dataclass
class ReferenceTracking:
    """``u = u_ref(t) + G (y - z_ref(t))``: a fixed-gain regulator that owns a velocity command.

    Parameters
    ----------
    name
        Controller name.
    gain
        The regulator's plant-state gain ``G`` (2 x 7), e.g. :attr:`twr.lqr.LQRDesign.plant_gain`.
    reference
        The command and its reference state.
    """

    name: str
    gain: np.ndarray
    reference: Reference
    _last: dict[str, float] = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        g = np.asarray(self.gain, dtype=float)
        if g.shape != (2, N_STATES) or not np.all(np.isfinite(g)):
            raise ValueError(f"ReferenceTracking {self.name!r}: gain must be a finite (2, {N_STATES}) array")
        self.gain = g

    def reset(self) -> None:
        """Nothing to forget but the last record."""
        self._last = {}

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        z_ref = self.reference.state(t)
        self._last = {"v_ref": float(z_ref[X_DOT]), "x_ref": float(z_ref[X]), "theta_ref": float(z_ref[THETA])}
        return self.reference.input(t) + self.gain @ (np.asarray(y, dtype=float) - z_ref)

    def info(self) -> Mapping[str, float]:
        """The reference at the last call."""
        return dict(self._last)


@dataclass
class EstimatingTracking:
    """:class:`ReferenceTracking` that also runs a traction observer and reports its estimate in :meth:`info`.

    The feedback is unchanged (the fixed gain on ``y``); the observer only
    watches.  Used to measure the estimator under each fixed controller.
    """

    inner: ReferenceTracking
    observer: object  # twr.estimation.TractionObserver (imported lazily: no cycle)
    name: str = ""

    history: list[dict[str, float]] = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        self.name = self.name or self.inner.name

    def reset(self) -> None:
        self.inner.reset()
        self.observer.reset()  # type: ignore[attr-defined]
        self.history = []

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        self.observer.update(y)  # type: ignore[attr-defined]
        u = self.inner(t, y)
        self.observer.applied(u)  # type: ignore[attr-defined]
        self.history.append(dict(self.info()))
        return u

    def info(self) -> Mapping[str, float]:
        return {**self.inner.info(), **self.observer.estimate.record()}  # type: ignore[attr-defined]
