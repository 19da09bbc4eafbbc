"""Metrics of the tilt response (Sec. 3: overshoot and settling time from 10 deg).

One extractor serves every controller, so comparisons are fair by construction.

Definitions
-----------
overshoot
    The largest excursion past zero, ``max_t(-sign(theta_0) theta(t))``
    clipped at 0, in degrees and in % of ``|theta_0|``.
settling time (2 %, 5 %)
    The first time after which ``|theta(t)| <= band |theta_0|`` for the rest of
    the run (``None`` if the last sample is outside the band).
final tilt
    ``theta`` at the end of the run.
peak torques
    ``max |T_M|`` and ``max |T_R|`` of the output torques (Eq. 3).

A run that fell has no overshoot, settling time or final tilt (``None``);
its fall time is reported instead.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from twr.params import PlantParams
from twr.simulate import SimResult

__all__ = ["TiltMetrics", "tilt_metrics", "settling_time", "saturated_fraction"]


@dataclass(frozen=True)
class TiltMetrics:
    """Metrics of one run; ``None`` where a quantity is undefined (fell, never settled)."""

    fell: bool
    t_fall_s: float | None
    overshoot_deg: float | None
    overshoot_pct: float | None
    settling_time_s: float | None
    settling_time_5pct_s: float | None
    final_tilt_deg: float | None
    peak_drive_torque_Nm: float
    peak_rw_torque_Nm: float
    peak_drive_current_A: float
    peak_rw_current_A: float

    def as_dict(self) -> dict[str, float | bool | None]:
        return asdict(self)


def settling_time(t: np.ndarray, y: np.ndarray, band: float) -> float | None:
    """First time after which ``|y| <= band`` until the end; ``None`` if never."""
    outside = np.flatnonzero(np.abs(y) > band)
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    if last == len(t) - 1:
        return None
    return float(t[last + 1])


def tilt_metrics(result: SimResult) -> TiltMetrics:
    """Metrics of the tilt response of ``result`` (initial tilt = first sample)."""
    theta = result.theta_deg
    theta0 = float(theta[0])
    if theta0 == 0.0:
        raise ValueError("tilt metrics need a non-zero initial tilt")
    peaks = dict(
        peak_drive_torque_Nm=float(np.max(np.abs(result.T_M))),
        peak_rw_torque_Nm=float(np.max(np.abs(result.T_R))),
        peak_drive_current_A=float(np.max(np.abs(result.u[:, 0]))),
        peak_rw_current_A=float(np.max(np.abs(result.u[:, 1]))),
    )
    if result.fell:
        return TiltMetrics(True, result.t_fall, None, None, None, None, None, **peaks)
    over = max(0.0, float(np.max(-np.sign(theta0) * theta)))
    return TiltMetrics(
        fell=False,
        t_fall_s=None,
        overshoot_deg=over,
        overshoot_pct=100.0 * over / abs(theta0),
        settling_time_s=settling_time(result.t, theta, 0.02 * abs(theta0)),
        settling_time_5pct_s=settling_time(result.t, theta, 0.05 * abs(theta0)),
        final_tilt_deg=float(theta[-1]),
        **peaks,
    )


def saturated_fraction(u: np.ndarray, p: PlantParams, n_samples: int | None = None) -> float:
    """Fraction of control periods with either applied current at its Table 1 limit.

    ``u`` are a run's applied currents per sample (:attr:`twr.simulate.SimResult.u`); the periods are the first
    ``n_samples - 1`` samples (default: all samples; the last sample repeats the last period).
    """
    m = len(u) if n_samples is None else n_samples
    lim = np.array([p.i_max_drive, p.i_max_rw]) * (1 - 1e-9)
    return float(np.mean(np.any(np.abs(u[:max(m - 1, 1)]) >= lim, axis=1)))
