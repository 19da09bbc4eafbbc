r"""The slope of ``mu(v_r)`` near zero slip, and the peak predicted from it (slip-slope method).

**Slope.**  Both ``v_r_hat`` (dead-reckoned speed: drift; encoder noise) and
``mu_hat`` are noisy, so ordinary least squares is biased either way (on dry
ground the slip is below the speed noise, and ``mu`` on ``v_r`` would call it
frictionless; on a frictionless strip ``v_r`` on ``mu`` would call it
no-slip).  The fit is the errors-in-variables (Deming) line through the origin
with the noise ratio ``delta = (sigma_mu / sigma_v)^2``, on sums with
exponential forgetting (memory ``memory_s``) of high-passed data (a first-order
high-pass of ``highpass_s`` removes the drift of the dead-reckoned speed):
``k = (S_mm - delta S_vv + sqrt((S_mm - delta S_vv)^2 + 4 delta S_vm^2)) / (2 |S_vm|)``,
clipped to ``k_max``.  ``w = exp(-(v_r / v_lin)^2)`` discounts large slip
(``v_lin = 0.3`` m/s, half the ice peak slip of 0.69 m/s: towards the peak the
secant ``mu / v_r`` is below the slope, so what large slip leaks in biases
``k`` low, towards the RW design; and a wheel spinning on a frictionless strip
must still count as evidence).  The first ``settle_s`` of a run (the EKF's
start-up transient) are skipped.  Until the data stand out of the noise (the sums exceed
twice what noise alone gives) the previous slope (initially ``k0``) holds.

**Peak prediction.**  The slip-slope idea (Gustafsson, 1997; the paper's
refs.): the initial slope of a tyre/ground curve differs between surfaces and
correlates with the peak, so a slope measured at small slip predicts the peak
before the wheel reaches it.  :class:`PeakMap` is that correlation, a power
law ``mu_peak = a k^b`` through the ``(slope, peak)`` of reference surfaces (by
default the ice law of Eq. 2 and :data:`twr.course.DRY`), with ``mu_peak = 0``
at ``k = 0`` and the stiffest reference's peak beyond its slope (no
extrapolation).  It is a prior: for a surface off the map the prediction is
off by as much.  Once the wheel has used more traction than predicted, the
prediction is raised to the largest ``|mu_hat|`` seen in the last
``memory_s`` (the peak is at least that).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from twr.course import DRY
from twr.friction import ICE, PaperFriction

__all__ = ["SlipSlopeRLS", "PeakMap", "RecentMax", "peak_of"]


def peak_of(law: PaperFriction) -> float:
    """Peak coefficient of an Eq. 2 law (closed form)."""
    return law.peak[1]


@dataclass(frozen=True)
class PeakMap:
    """``mu_peak = a k^b`` through reference ``(slope, peak)`` points (log-log least squares)."""

    slopes: tuple[float, ...] = (ICE.slope_at_zero, DRY.slope_at_zero)
    peaks: tuple[float, ...] = (peak_of(ICE), peak_of(DRY))

    def __post_init__(self) -> None:
        if len(self.slopes) != len(self.peaks) or len(self.slopes) < 2 or min(self.slopes) <= 0 or min(self.peaks) <= 0:
            raise ValueError("PeakMap needs >= 2 positive (slope, peak) pairs")

    @property
    def coefficients(self) -> tuple[float, float]:
        """``(a, b)`` of ``mu_peak = a k^b``."""
        b, loga = np.polyfit(np.log(self.slopes), np.log(self.peaks), 1)
        return float(math.exp(loga)), float(b)

    def __call__(self, k: float) -> float:
        """Predicted peak; beyond the stiffest reference surface the map is not extrapolated (its peak holds)."""
        if k <= 0:
            return 0.0
        if k >= max(self.slopes):
            return float(self.peaks[int(np.argmax(self.slopes))])
        a, b = self.coefficients
        return a * k**b


@dataclass
class SlipSlopeRLS:
    """Recursive errors-in-variables fit of ``mu = k v_r`` near zero slip (see the module docstring)."""

    dt: float
    memory_s: float = 1.0
    v_lin: float = 0.3
    settle_s: float = 0.5
    sigma_v: float = 0.01
    sigma_mu: float = 0.005
    s_min: float = 5e-4
    k0: float = 0.0
    k_max: float = 100.0
    highpass_s: float | None = 1.0
    k: float = field(init=False, default=0.0)

    def __post_init__(self) -> None:
        if not (self.dt > 0 and self.memory_s > self.dt and self.v_lin > 0 and self.sigma_v > 0 and self.sigma_mu > 0):
            raise ValueError("SlipSlopeRLS needs dt > 0, memory_s > dt and positive v_lin, sigma_v, sigma_mu")
        self.reset()

    @property
    def forgetting(self) -> float:
        return 1.0 - self.dt / self.memory_s

    def reset(self) -> None:
        self._Svv = self._Smm = self._Svm = 0.0
        self._v_avg: float | None = None
        self._mu_avg = 0.0
        self._n = 0
        self.k = self.k0

    def update(self, v_r: float, mu: float) -> float:
        """Add one ``(v_r, mu)`` pair; returns the slope estimate (s/m)."""
        lam = self.forgetting
        self._n += 1
        if self._n * self.dt <= self.settle_s:  # the filter's start-up transient is not data
            return self.k
        w = 1.0 if math.isinf(self.v_lin) else math.exp(-((v_r / self.v_lin) ** 2))  # the linear range
        if self.highpass_s is not None:
            # remove the slow drift of the dead-reckoned speed (and the matching part of mu) before the fit
            if self._v_avg is None:
                self._v_avg, self._mu_avg = v_r, mu
            a = self.dt / self.highpass_s
            self._v_avg += a * (v_r - self._v_avg)
            self._mu_avg += a * (mu - self._mu_avg)
            v_r, mu = v_r - self._v_avg, mu - self._mu_avg
        self._Svv = lam * self._Svv + w * v_r * v_r
        self._Smm = lam * self._Smm + w * mu * mu
        self._Svm = lam * self._Svm + w * v_r * mu
        delta = (self.sigma_mu / self.sigma_v) ** 2
        # excitation: the data must stand out of the noise in one variable at least
        n_eff = 1.0 / (1.0 - lam)
        if self._Svv / self.sigma_v**2 + self._Smm / self.sigma_mu**2 < 2.0 * n_eff * (1.0 + self.s_min / 5e-4):
            return self.k
        d = self._Smm - delta * self._Svv
        num = d + math.sqrt(d * d + 4.0 * delta * self._Svm**2)
        den = 2.0 * abs(self._Svm)
        self.k = self.k_max if num >= self.k_max * den else num / den
        return self.k


@dataclass
class RecentMax:
    """Largest ``|value|`` over the last ``n`` samples."""

    n: int
    _buf: deque = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._buf = deque(maxlen=max(1, self.n))

    def reset(self) -> None:
        self._buf.clear()

    def update(self, value: float) -> float:
        self._buf.append(abs(value))
        return max(self._buf)
