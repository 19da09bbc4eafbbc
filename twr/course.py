r"""Courses: ground whose traction law changes with the robot's position ``x``.

A :class:`Course` is a sequence of segments, each with its own traction law
``mu_i(v_r)`` (:mod:`twr.friction`), starting at increasing positions
``x_1 < x_2 < ...``.  The law at ``x`` is the blend

.. math::

    \mu(v_r, x) = \sum_i w_i(x) \mu_i(v_r), \qquad
    w_0 = 1 - s_1,\ w_i = s_i - s_{i+1},\ w_{n-1} = s_{n-1},\qquad
    s_j(x) = \frac{1}{1 + e^{-(x - x_j)/\ell}}

of logistic steps at the segment boundaries.  The weights are a partition of
unity (they telescope to 1) and are non-negative (``s_j >= s_{j+1}`` since
``x_j < x_{j+1}``), so between two segments the law is a convex combination of
theirs: it stays odd in ``v_r``, and ``mu = 0`` at ``v_r = 0`` everywhere.
``ell = L / (2 ln 9)`` for the stated transition length ``L``: the weight of
the next segment rises from 10 % to 90 % over ``L`` metres around the boundary.
Every weight is smooth (analytic) in ``x``, so CasADi's RK4 sees no kink; the
tests check the integrator error across a transition against a 4x finer step.

:func:`traction` in :mod:`twr.dynamics` evaluates a course at the state's ``x``
(``Course.at_position``); constant laws are evaluated as before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from twr import backend as bk
from twr.friction import FrictionLaw, Frictionless, PaperFriction
from twr.params import ParameterError

__all__ = ["Course", "DRY", "COURSES", "PAPER_COURSE_LAWS", "logistic", "peak_along"]


def logistic(x: Any) -> Any:
    """``1 / (1 + exp(-x))`` written with ``tanh`` (no overflow for large ``|x|``)."""
    return 0.5 * (1.0 + bk.tanh(0.5 * x))


DRY = PaperFriction(C1=1.2, C2=0.4, A1=12.0, A2=6.0, name="dry")
"""Dry ground: Eq. 2 with stiff coefficients (slope 12 s/m at zero, peak 0.83 at 0.30 m/s, limit 0.8).

Not from the paper (which has no dry slip law); chosen so that the peak and
the large-slip limit are those of rubber on dry concrete and the slope is 60x
the ice slope, stiff enough that the drive-only controller designed without
slip (``baseline``) balances on it."""


@dataclass(frozen=True)
class Course:
    """A traction law of ``(v_r, x)``: segments with smooth logistic transitions.

    Parameters
    ----------
    name
        Identifier.
    laws
        Traction law of each segment, in order of increasing ``x``.
    starts
        Position (m) where each segment after the first begins (``len(laws) - 1``
        increasing values).
    transition_m
        10 %-90 % length ``L`` of each transition (m).
    """

    name: str
    laws: tuple[FrictionLaw, ...]
    starts: tuple[float, ...]
    transition_m: float = 0.2

    def __post_init__(self) -> None:
        laws, starts = tuple(self.laws), tuple(float(s) for s in self.starts)
        if len(laws) < 1:
            raise ParameterError(f"Course {self.name!r} needs at least one segment")
        if len(starts) != len(laws) - 1:
            raise ParameterError(
                f"Course {self.name!r}: {len(laws)} segments need {len(laws) - 1} starts, got {len(starts)}")
        if not all(math.isfinite(s) for s in starts) or any(b <= a for a, b in zip(starts, starts[1:], strict=False)):
            raise ParameterError(f"Course {self.name!r}: segment starts must be finite and increasing, got {starts}")
        if not (math.isfinite(self.transition_m) and self.transition_m > 0):
            raise ParameterError(f"Course {self.name!r}: transition_m must be > 0, got {self.transition_m!r}")
        gaps = [b - a for a, b in zip(starts, starts[1:], strict=False)]
        if gaps and min(gaps) < 2 * self.transition_m:
            raise ParameterError(
                f"Course {self.name!r}: segments shorter than two transition lengths ({min(gaps):g} m)")
        object.__setattr__(self, "laws", laws)
        object.__setattr__(self, "starts", starts)

    @property
    def scale_m(self) -> float:
        """``ell = L / (2 ln 9)``: the logistic's length scale (m)."""
        return self.transition_m / (2.0 * math.log(9.0))

    def weights(self, x: Any) -> list[Any]:
        """Weight ``w_i(x)`` of each segment (a partition of unity)."""
        s = [logistic((x - xs) / self.scale_m) for xs in self.starts]
        if not s:
            return [1.0 + 0.0 * x]
        return [1.0 - s[0]] + [s[i] - s[i + 1] for i in range(len(s) - 1)] + [s[-1]]

    def at_position(self, v_r: Any, x: Any) -> Any:
        """Friction coefficient at relative velocity ``v_r`` (m/s) and position ``x`` (m)."""
        out = 0.0
        for w, law in zip(self.weights(x), self.laws, strict=True):
            if isinstance(law, Frictionless):
                continue  # contributes exactly zero
            out = out + w * law(v_r)
        return out + 0.0 * v_r

    def __call__(self, v_r: Any) -> Any:
        """Not defined without a position: a course needs ``at_position(v_r, x)``."""
        raise TypeError(f"course {self.name!r} depends on position: call at_position(v_r, x) (twr.dynamics.traction)")

    def slope_at(self, x: float) -> float:
        """``d mu / d v_r`` at ``v_r = 0`` and position ``x`` (s/m)."""
        pairs = zip(self.weights(float(x)), self.laws, strict=True)
        return float(sum(float(w) * law.slope_at_zero for w, law in pairs))

    @property
    def slope_at_zero(self) -> float:
        """The slope at the course's origin ``x = 0`` (where runs start); see :meth:`slope_at`."""
        return self.slope_at(0.0)

    def segment(self, x: float) -> int:
        """Index of the segment that holds ``x`` (boundaries at the logistic midpoints)."""
        return sum(1 for s in self.starts if x >= s)

    def bounds(self) -> list[tuple[float, float]]:
        """``(start, end)`` of each segment (``-inf``/``inf`` at the ends)."""
        edges = [-math.inf, *self.starts, math.inf]
        return list(zip(edges[:-1], edges[1:], strict=True))


PAPER_COURSE_LAWS: dict[str, FrictionLaw] = {
    "dry": DRY,
    "ice": PaperFriction(name="ice"),
    "frictionless": Frictionless(),
}
"""Segment laws by name: dry (:data:`DRY`), the paper's ice (Eq. 2, Sec. 2.3), frictionless."""


def _course(name: str, kinds: tuple[str, ...], starts: tuple[float, ...], transition_m: float = 0.2) -> Course:
    return Course(name, tuple(PAPER_COURSE_LAWS[k] for k in kinds), starts, transition_m)


COURSES: dict[str, Course] = {
    c.name: c
    for c in (
        # the course: dry, an ice patch of Eq. 2, a frictionless strip, dry again
        _course("course_ice_strip", ("dry", "ice", "frictionless", "dry"), (1.0, 3.0, 4.0)),
        # dry then ice: the patch that begins under a moving robot
        _course("course_ice_patch", ("dry", "ice", "dry"), (1.0, 4.0)),
        # a single dry segment (the course machinery with no transition)
        _course("course_dry", ("dry",), ()),
    )
}
"""Registered courses; :mod:`twr.surfaces` registers each as a slip surface of the same name."""


def peak_along(law: FrictionLaw, x: Any, v_max: float = 3.0, n: int = 601) -> tuple[Any, Any]:
    """``(v_peak, mu_peak)`` of the law at positions ``x`` (numerical maximum over ``0 <= v_r <= v_max``).

    For a constant law ``x`` only sets the shape of the output.  A law without a
    peak below ``v_max`` (frictionless: 0) returns its largest value on the grid.
    """
    xs = np.atleast_1d(np.asarray(x, dtype=float))
    v = np.linspace(0.0, v_max, n)
    at = getattr(law, "at_position", None)
    if at is not None:
        mu = np.array([at(v, xi) for xi in xs])
    else:
        mu = np.tile(np.asarray(law(v), float) + 0 * v, (len(xs), 1))
    i = np.argmax(mu, axis=1)
    return v[i], mu[np.arange(len(xs)), i]
