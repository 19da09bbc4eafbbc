"""Traction laws ``mu(v_r)`` of the relative wheel velocity ``v_r = r phi_dot - x_dot``.

Each law is a frozen dataclass whose call works on floats, NumPy arrays and
CasADi symbols (see :mod:`twr.backend`).  All laws are odd in ``v_r`` and
positive for ``v_r > 0`` (a wheel spinning forward faster than it travels is
pushed forward by the ground).  The no-slip surface is not a friction law but
a kinematic constraint; see :mod:`twr.surfaces`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from twr import backend as bk
from twr.params import ParameterError

__all__ = [
    "FrictionLaw",
    "PaperFriction",
    "Frictionless",
    "MagicFormula",
    "SmoothCoulomb",
    "LinearTraction",
    "ICE",
]


@runtime_checkable
class FrictionLaw(Protocol):
    """A traction law: friction coefficient as a function of ``v_r``."""

    name: str

    def __call__(self, v_r: Any) -> Any:
        """Friction coefficient ``mu = F_x / F_y`` at relative velocity ``v_r`` (m/s)."""
        ...

    @property
    def slope_at_zero(self) -> float:
        """``d mu / d v_r`` at ``v_r = 0`` in s/m (the linearised traction)."""
        ...


def _require(cond: bool, message: str) -> None:
    if not cond:
        raise ParameterError(message)


def _odd(g, v_r: Any) -> Any:
    """``sign(v) g(|v|)``, written so that autodiff at ``v = 0`` gives ``g'(0)``."""
    return bk.where(v_r >= 0, g(v_r), -g(-v_r))


@dataclass(frozen=True)
class PaperFriction:
    """The paper's modified law, Eq. 2.

    ``mu = sign(v_r) [C1 (1 - exp(-A1 |v_r|)) - C2 (1 - exp(-A2 |v_r|))]``.
    The default coefficients are the ice-like surface of Sec. 2.3.
    """

    C1: float = 0.3  # Sec. 2.3
    C2: float = 0.27  # Sec. 2.3
    A1: float = 2.45  # s/m, Sec. 2.3
    A2: float = 2.0  # s/m, Sec. 2.3
    name: str = "paper_eq2"

    def __post_init__(self) -> None:
        for f in ("C1", "C2", "A1", "A2"):
            v = getattr(self, f)
            _require(
                isinstance(v, (int, float)) and math.isfinite(v) and v >= 0,
                f"PaperFriction.{f} must be >= 0, got {v!r}",
            )

    def _branch(self, v: Any) -> Any:
        return self.C1 * (1 - bk.exp(-self.A1 * v)) - self.C2 * (1 - bk.exp(-self.A2 * v))

    def __call__(self, v_r: Any) -> Any:
        return _odd(self._branch, v_r)

    @property
    def slope_at_zero(self) -> float:
        return self.C1 * self.A1 - self.C2 * self.A2

    @property
    def peak(self) -> tuple[float, float]:
        """``(v_r, mu)`` at the peak of the curve, in closed form (needs A1 > A2, C1 A1 > C2 A2)."""
        v = math.log(self.C1 * self.A1 / (self.C2 * self.A2)) / (self.A1 - self.A2)
        return v, float(self._branch(v))

    @property
    def mu_infinity(self) -> float:
        """Limit of ``mu`` as ``v_r -> inf``."""
        return self.C1 - self.C2


ICE = PaperFriction(name="ice")
"""The ice-like surface of Sec. 2.3 (Fig. 4)."""


@dataclass(frozen=True)
class Frictionless:
    """``mu = 0``: the frictionless surface of Sec. 2.3."""

    name: str = "frictionless"

    def __call__(self, v_r: Any) -> Any:
        return 0.0 * v_r

    @property
    def slope_at_zero(self) -> float:
        return 0.0


@dataclass(frozen=True)
class LinearTraction:
    """``mu = k v_r``: the linearised (viscous) traction of slope ``k`` in s/m.

    Not a physical surface for large ``v_r``; used for the stiff-traction limit
    towards the no-slip model and for the robust analysis.
    """

    k: float
    name: str = "linear"

    def __post_init__(self) -> None:
        _require(
            isinstance(self.k, (int, float)) and math.isfinite(self.k) and self.k >= 0,
            f"LinearTraction.k must be >= 0, got {self.k!r}",
        )

    def __call__(self, v_r: Any) -> Any:
        return self.k * v_r

    @property
    def slope_at_zero(self) -> float:
        return self.k


@dataclass(frozen=True)
class MagicFormula:
    """Pacejka's Magic Formula on ``v_r`` (m/s) instead of wheel slip.

    ``mu = D sin(C atan(B v - E (B v - atan(B v))))``, odd in ``v``.
    The defaults come from :meth:`fit` to the ice curve of Eq. 2 (same slope at
    zero, same peak and same limit for large ``v_r``).
    """

    B: float = 3.04651  # s/m, fitted to ICE by MagicFormula.fit (see tests)
    C: float = 1.50257
    D: float = 0.0425988
    E: float = 0.37614
    name: str = "magic_formula"

    def __post_init__(self) -> None:
        for f in ("B", "C", "D"):
            v = getattr(self, f)
            _require(
                isinstance(v, (int, float)) and math.isfinite(v) and v > 0, f"MagicFormula.{f} must be > 0, got {v!r}"
            )
        _require(
            isinstance(self.E, (int, float)) and math.isfinite(self.E) and self.E < 1,
            f"MagicFormula.E must be < 1, got {self.E!r}",
        )

    def __call__(self, v_r: Any) -> Any:
        bv = self.B * v_r
        return self.D * bk.sin(self.C * bk.atan(bv - self.E * (bv - bk.atan(bv))))

    @property
    def slope_at_zero(self) -> float:
        return self.B * self.C * self.D

    @classmethod
    def fit(
        cls, slope: float, v_peak: float, mu_peak: float, mu_inf: float, name: str = "magic_formula"
    ) -> MagicFormula:
        """Closed-form fit to a slope at zero, a peak and a large-``v`` limit.

        ``D`` is the peak, ``sin(C pi/2) = mu_inf / D`` with ``1 < C < 2`` gives
        the fall-off, ``B = slope / (C D)``, and ``E`` places the peak at ``v_peak``.
        """
        _require(0 < mu_inf < mu_peak, "MagicFormula.fit needs 0 < mu_inf < mu_peak")
        D = mu_peak
        C = 2.0 - 2.0 * math.asin(mu_inf / D) / math.pi
        B = slope / (C * D)
        target = math.tan(math.pi / (2.0 * C))
        bv = B * v_peak
        E = (bv - target) / (bv - math.atan(bv))
        return cls(B=B, C=C, D=D, E=E, name=name)


@dataclass(frozen=True)
class SmoothCoulomb:
    """Coulomb friction smoothed by ``tanh``: ``mu = mu_k tanh(v_r / v_eps)``.

    The default ``mu_k`` is the ice curve's limit ``C1 - C2`` and ``v_eps`` gives
    it the same slope at zero (0.195 s/m).
    """

    mu_k: float = 0.03  # ICE.mu_infinity
    v_eps: float = 0.03 / 0.195  # m/s, ICE slope at zero
    name: str = "smooth_coulomb"

    def __post_init__(self) -> None:
        _require(
            isinstance(self.mu_k, (int, float)) and math.isfinite(self.mu_k) and self.mu_k >= 0,
            f"SmoothCoulomb.mu_k must be >= 0, got {self.mu_k!r}",
        )
        _require(
            isinstance(self.v_eps, (int, float)) and math.isfinite(self.v_eps) and self.v_eps > 0,
            f"SmoothCoulomb.v_eps must be > 0, got {self.v_eps!r}",
        )

    def __call__(self, v_r: Any) -> Any:
        return self.mu_k * bk.tanh(v_r / self.v_eps)

    @property
    def slope_at_zero(self) -> float:
        return self.mu_k / self.v_eps
