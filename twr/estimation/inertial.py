r"""Ground speed and position from the accelerometer, corrected by wheel odometry where the wheel grips.

**Why.**  On a slipping wheel the encoders' ``r phi_dot`` is not the ground speed, and the robot has no other
speed sensor; its IMU's accelerometer gives the horizontal acceleration, whose integral is the speed up to
the integral of the accelerometer's errors.  Where the wheel grips (the traction estimate says the ground is
stiff, and the encoder agrees with the inertial prediction), odometry is exact to the small slip of stiff
ground and bounds that integral.  This is the usual slip-aware odometry of wheeled robots (an inertial
prediction, wheel-speed updates rejected by an innovation gate while the wheel slips).

**Filter.**  State ``s = [x, v, b]``: ground position, ground speed, the accelerometer's residual bias (a slow
random walk).  One sample ``k`` with the accelerometer's velocity increment ``dv_k``
(:class:`twr.estimation.measurement.Measurement`)::

    v_k = v_{k-1} + dv_k - b dt          x_k = x_{k-1} + dt (v_{k-1} + v_k) / 2          b_k = b_{k-1}

(trapezoidal position), process noise from the accelerometer's white noise and the bias walk.  Then, if the
ground is stiff (:attr:`InertialTuning.grip_slope` and above, from the caller's traction estimate) the
wheel speed ``r phi_dot`` is a measurement of ``v`` with noise ``odometry_std``, used only if its
normalised innovation is below ``gate`` (chi-square, one degree of freedom): a wheel that starts to slip
is rejected by the innovation before the slope estimate has moved.

**Start.**  The robot starts at rest at a known position (``v = 0``, ``x = x0``) after standing still long
enough to calibrate its accelerometer (the constant part of the bias, including the gravity that the tilt
error leaks in, is then known; ``bias0_std`` is what is left).  Nothing else is assumed: on ground that
never grips, the estimate is the inertial integral alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["InertialTuning", "InertialOdometry"]


@dataclass(frozen=True)
class InertialTuning:
    """Noise levels and thresholds of :class:`InertialOdometry` (SI units).

    Parameters
    ----------
    accel_noise_mps2
        Accelerometer white noise per sample (the measurement model's).
    bias_walk_mps2_per_sqrt_s
        Random-walk density of the residual bias (the drift of the tilt error it leaks in, g times
        0.01 deg/sqrt(s) of Section 5's sensor, is 1.7e-3).
    bias0_std_mps2
        Residual bias after the calibration at rest.
    odometry_std_mps
        Noise of ``r phi_dot`` as a speed where the wheel grips: encoder noise (0.05 rad/s x 0.196 m) and
        the slip of stiff ground at moderate traction (``mu / k``: 0.2 / 12 s/m = 0.017 m/s on dry ground).
    grip_slope
        Traction slope (s/m) from which the ground counts as stiff: the geometric mean of the ice (0.195)
        and dry (12) slopes, as the switched NMPC's threshold.
    gate
        Largest normalised innovation ``nu^2 / S`` of an accepted wheel-speed update (9: three sigma).
    """

    accel_noise_mps2: float = 0.05
    bias_walk_mps2_per_sqrt_s: float = 2e-3
    bias0_std_mps2: float = 5e-3
    odometry_std_mps: float = 0.02
    grip_slope: float = math.sqrt(0.195 * 12.0)
    gate: float = 9.0

    def __post_init__(self) -> None:
        for name in ("accel_noise_mps2", "bias_walk_mps2_per_sqrt_s", "bias0_std_mps2", "odometry_std_mps",
                     "grip_slope", "gate"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise ValueError(f"InertialTuning.{name} must be a finite number > 0, got {v!r}")

    def record(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in ("accel_noise_mps2", "bias_walk_mps2_per_sqrt_s", "bias0_std_mps2",
                                              "odometry_std_mps", "grip_slope", "gate")}


@dataclass
class InertialOdometry:
    """The filter of the module docstring: :meth:`update` once per sample.

    Parameters
    ----------
    dt
        Sample period (s).
    r
        Wheel radius (m).
    x0
        Start position (m).
    tuning
        :class:`InertialTuning`.
    odometry
        Use the wheel-speed updates (``False``: the inertial integral alone).
    """

    dt: float
    r: float
    x0: float = 0.0
    tuning: InertialTuning = InertialTuning()
    odometry: bool = True
    s: np.ndarray = field(init=False, repr=False)
    P: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0 and math.isfinite(self.r) and self.r > 0):
            raise ValueError(f"InertialOdometry needs dt > 0 and r > 0, got {self.dt!r}, {self.r!r}")
        if not math.isfinite(self.x0):
            raise ValueError(f"InertialOdometry.x0 must be finite, got {self.x0!r}")
        dt = self.dt
        self._F = np.array([[1.0, dt, -0.5 * dt * dt], [0.0, 1.0, -dt], [0.0, 0.0, 1.0]])
        self._G = np.array([0.5 * dt, 1.0, 0.0])  # where the velocity increment enters
        t = self.tuning
        qa = (t.accel_noise_mps2 * dt) ** 2
        self._Q = qa * np.outer(self._G, self._G) + np.diag([0.0, 0.0, t.bias_walk_mps2_per_sqrt_s**2 * dt])
        self.reset()

    def reset(self) -> None:
        """At rest at ``x0``, the bias calibrated to ``bias0_std``."""
        self.s = np.array([self.x0, 0.0, 0.0])
        self.P = np.diag([0.0, 0.0, self.tuning.bias0_std_mps2**2])
        self.accepted = 0
        self.rejected = 0
        self.last_update = False

    @property
    def x(self) -> float:
        return float(self.s[0])

    @property
    def v(self) -> float:
        return float(self.s[1])

    @property
    def v_std(self) -> float:
        return float(math.sqrt(max(self.P[1, 1], 0.0)))

    def update(self, dv: float, wheel_speed_rad_s: float, slope: float) -> float:
        """Predict with the velocity increment ``dv``; correct with ``r phi_dot`` if the ground grips; returns ``v``.

        ``slope``: the caller's traction slope estimate (s/m) for the grip test.
        """
        self.s = self._F @ self.s + self._G * float(dv)
        self.P = self._F @ self.P @ self._F.T + self._Q
        self.last_update = False
        if self.odometry and slope >= self.tuning.grip_slope:
            nu = self.r * float(wheel_speed_rad_s) - self.s[1]
            S = self.P[1, 1] + self.tuning.odometry_std_mps**2
            if nu * nu / S <= self.tuning.gate:
                K = self.P[:, 1] / S
                self.s = self.s + K * nu
                IKH = np.eye(3)
                IKH[:, 1] -= K
                self.P = IKH @ self.P @ IKH.T + np.outer(K, K) * self.tuning.odometry_std_mps**2
                self.accepted += 1
                self.last_update = True
            else:
                self.rejected += 1
        return self.v
