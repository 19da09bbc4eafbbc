"""The traction observer a controller owns: measurement, EKF, slip slope and peak, once per sample."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from twr.estimation.ekf import EKFTuning, FrictionEKF
from twr.estimation.inertial import InertialOdometry, InertialTuning
from twr.estimation.measurement import MeasurementModel
from twr.estimation.slip_slope import PeakMap, RecentMax, SlipSlopeRLS
from twr.params import PlantParams
from twr.state import THETA, THETA_DOT, X_DOT, X

__all__ = ["TractionEstimate", "TractionObserver"]


@dataclass(frozen=True)
class TractionEstimate:
    """The traction state at one sample."""

    mu: float  # friction coefficient now
    mu_std: float
    k: float  # slope of mu(v_r) near zero slip (s/m)
    mu_peak: float  # predicted peak coefficient
    v_r: float  # estimated slip r phi_dot - x_dot (m/s)
    x_dot: float  # estimated forward speed (m/s)
    k_secant: float = 0.0  # the same fit over every slip (no linear-range weight): mu / v_r at the slip in use
    tilt_offset: float | None = None  # estimated tilt offset (rad); None without the offset state
    x: float = 0.0  # estimated ground position (m)
    odometry: bool = False  # whether this sample's wheel speed corrected the ground speed

    @property
    def k_schedule(self) -> float:
        """``min(k, k_secant)``: the traction a scheduler may count on (large slip on low grip lowers it)."""
        return min(self.k, self.k_secant)

    def record(self) -> dict[str, float]:
        rec = {"mu_hat": self.mu, "mu_std": self.mu_std, "k_hat": self.k, "k_secant_hat": self.k_secant,
               "mu_peak_hat": self.mu_peak, "v_r_hat": self.v_r, "x_dot_hat": self.x_dot, "x_hat": self.x,
               "odometry_update": float(self.odometry)}
        if self.tilt_offset is not None:
            rec["tilt_offset_hat"] = self.tilt_offset
        return rec


@dataclass
class TractionObserver:
    """Runs every control period on the measurements only (the true state enters only through the sensors).

    ``x_dot`` and ``x`` come from the accelerometer's velocity increments from
    rest at ``x0_m`` (the runs start at rest), corrected by the wheel speed where
    the ground grips (:class:`twr.estimation.inertial.InertialOdometry`, its grip
    test on the estimated slope ``k_schedule`` of the previous sample;
    ``odometry=False``: the inertial integral alone);
    ``v_r = r phi_dot_hat - x_dot_hat``.  Two
    slope fits run side by side: ``slope`` near zero slip (for the peak
    prediction) and ``secant`` over every slip (for a scheduler: a wheel that
    spins without traction is evidence of low traction even far from zero slip).

    ``tilt_offset=True`` gives the EKF a tilt-offset state
    (:mod:`twr.estimation.ekf`); :meth:`feedback` then turns the loop's
    measurement into the current-time, offset-free state a controller feeds
    back.  That needs the observer to read the loop's own measurement
    (``measurement.apply_errors=False``: the simulator applied the sensor
    errors, so the estimate and the feedback come from the same samples).

    ``feed_ground_speed=True`` (the robot's sensor set): :meth:`feedback` also
    replaces ``x`` and ``x_dot`` by the estimates, which a robot has and the
    true ground speed it does not.
    """

    p: PlantParams
    measurement: MeasurementModel
    tuning: EKFTuning = EKFTuning()
    slope: SlipSlopeRLS | None = None
    secant: SlipSlopeRLS | None = None
    peak_map: PeakMap = PeakMap()
    peak_memory_s: float = 1.0
    tilt_offset: bool = False
    feed_ground_speed: bool = False
    x0_m: float = 0.0
    odometry: bool = True
    inertial_tuning: InertialTuning = InertialTuning()
    ekf: FrictionEKF = field(init=False)
    estimate: TractionEstimate = field(init=False)

    def __post_init__(self) -> None:
        dt = self.measurement.dt
        delays = self.measurement.channel_delays
        self.ekf = FrictionEKF(self.p, dt, self.tuning, delays=delays,  # type: ignore[arg-type]
                               tilt_offset=self.tilt_offset)
        if self.slope is None:
            self.slope = SlipSlopeRLS(dt)
        if self.secant is None:
            self.secant = SlipSlopeRLS(dt, v_lin=math.inf)
        self._recent = RecentMax(int(round(self.peak_memory_s / dt)))
        self.ground = InertialOdometry(dt, self.p.r, self.x0_m, self.inertial_tuning, self.odometry)
        self.reset()

    def reset(self) -> None:
        self.measurement.reset()
        self.ekf.reset()
        assert self.slope is not None and self.secant is not None
        self.slope.reset()
        self.secant.reset()
        self._recent.reset()
        self.ground.reset()
        self._u = np.zeros(2)
        self.estimate = TractionEstimate(0.0, self.ekf.mu_std, self.slope.k, self.peak_map(self.slope.k), 0.0, 0.0,
                                         self.secant.k, x=self.ground.x)

    def update(self, z_sampled: np.ndarray) -> TractionEstimate:
        """Measure the plant, update the estimate with the currents applied over the last period."""
        assert self.slope is not None and self.secant is not None
        m = self.measurement(z_sampled)
        xi = self.ekf.step(self._u, m.y)
        x_dot = self.ground.update(m.dv, m.y[3], self.estimate.k_schedule)  # y[3]: the wheel encoder's phi_dot
        v_r = self.p.r * float(xi[2]) - x_dot
        k = self.slope.update(v_r, self.ekf.mu)
        k_sec = self.secant.update(v_r, self.ekf.mu)
        peak = max(self.peak_map(k), self._recent.update(self.ekf.mu))
        self.estimate = TractionEstimate(self.ekf.mu, self.ekf.mu_std, k, peak, v_r, x_dot, k_sec,
                                         self.ekf.offset if self.tilt_offset else None, x=self.ground.x,
                                         odometry=self.ground.last_update)
        return self.estimate

    def feedback(self, y: np.ndarray) -> np.ndarray:
        """The loop's measured state ``y`` (7,) with what this observer estimates in place of the measurement.

        Call after :meth:`update` with the same sample.  With ``feed_ground_speed``: ``x`` and ``x_dot``
        are the estimates (:class:`twr.estimation.inertial.InertialOdometry`), whatever ``y`` holds there.
        With ``tilt_offset``: ``theta`` and ``theta_dot`` are the EKF's, at the current time (the IMU's
        delay is in its model) with the estimated tilt offset removed.  The other channels of ``y``
        (encoders) are undelayed and unbiased in Section 5's sensor and are passed through.

        Raises
        ------
        ValueError
            With neither option; with the offset state, if the observer adds the sensor errors itself
            (then ``y`` is not what it measured), or if the wheel channels are delayed (``phi`` would be
            too, and the EKF does not carry it).
        """
        if not (self.tilt_offset or self.feed_ground_speed):
            raise ValueError("TractionObserver.feedback needs tilt_offset=True or feed_ground_speed=True")
        z = np.array(y, dtype=float)
        if self.feed_ground_speed:
            z[X], z[X_DOT] = self.estimate.x, self.estimate.x_dot
        if not self.tilt_offset:
            return z
        if self.measurement.apply_errors:
            raise ValueError("TractionObserver.feedback needs the loop's measurement (apply_errors=False): "
                             "this observer adds its own sensor errors, so its estimate is not of y")
        theta_d, rate_d, omega_d, wheel_d = self.measurement.channel_delays
        if omega_d or wheel_d:
            raise ValueError(f"TractionObserver.feedback: encoder delays {omega_d, wheel_d} are not compensated")
        z[THETA], z[THETA_DOT] = self.ekf.xi[0], self.ekf.xi[1]
        return z

    def applied(self, u: np.ndarray) -> None:
        """Tell the observer the currents that go to the motors this period (after the limits)."""
        p = self.p
        self._u = np.clip(np.asarray(u, float), [-p.i_max_drive, -p.i_max_rw], [p.i_max_drive, p.i_max_rw])
