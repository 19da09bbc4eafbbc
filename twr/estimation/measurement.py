"""What the robot measures, with seeded Section 5 errors, sampled in the control loop.

Channels: the IMU's tilt and tilt rate, the RW and wheel encoders (the
Section 5 sensor model of :mod:`twr.rig.sensors`: bias, drift, white noise and
delays, drawn by :meth:`twr.rig.sensors.SensorModel.errors` from a recorded
seed; ``apply_errors=False`` when the simulator's ``sensor=`` option already
applied them to the measurement the controller gets),
and an accelerometer read as an IMU velocity increment: ``dv_k = x_dot_k -
x_dot_{k-1} + e_k`` (what an IMU's integrating accelerometer outputs over a
sample period, along the ground; white noise ``accel_noise_mps2 * dt`` and a
constant bias ``accel_bias_mps2 * dt``).  Modelling the accelerometer along
the ground rather than in the tilted body frame is an idealisation (a real
one needs the tilt to remove gravity; the tilt error then leaks in as a bias,
which ``accel_bias_mps2`` stands for).  ``tilt_leak_g_mps2 = g`` models that leak for a robot that
calibrated its accelerometer standing still before the run: the constant part of the tilt error (its bias)
is calibrated out with the accelerometer's own bias, and its drift leaks in as ``g sin(drift_k)`` (the
sensor's drift sequence of the same seed, :meth:`twr.rig.sensors.SensorModel.errors`).

The motor currents are the demanded currents after the known saturation
(current control, Eq. 3): the controller knows what it commanded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from twr.rig.sensors import SEC5_CHANNELS, SensorModel
from twr.state import THETA, X_DOT

MEASURED = SEC5_CHANNELS  # theta, theta_dot, omega, phi_dot
N_MEASURED = len(MEASURED)

__all__ = ["Measurement", "MeasurementModel"]



@dataclass(frozen=True)
class Measurement:
    """One sample: ``y = [theta, theta_dot, omega, phi_dot]`` (measured) and the velocity increment ``dv``."""

    y: np.ndarray
    dv: float


@dataclass
class MeasurementModel:
    """Turns the sampled plant state into what the sensors report (seeded, one run at a time).

    Parameters
    ----------
    sensor
        Errors and delays of the four Section 5 channels.
    dt
        Sample period (s).
    n_steps
        Length of the pre-drawn error sequence (longer runs repeat the last row's bias and drift).
    seed
        Seed of every draw (recorded by the study).
    accel_noise_mps2, accel_bias_mps2
        Accelerometer white noise (per sample) and constant bias.
    apply_errors
        Add the sensor's errors and delays to the four channels (``False``: the simulator already did).
    tilt_leak_g_mps2
        Gravity (m/s^2) that the tilt drift leaks into the horizontal acceleration (0: none; see the module
        docstring).  The drift is the sensor's whether or not this model applies the errors.
    """

    sensor: SensorModel
    dt: float
    n_steps: int
    seed: int
    accel_noise_mps2: float = 0.05
    accel_bias_mps2: float = 0.0
    apply_errors: bool = True
    tilt_leak_g_mps2: float = 0.0
    _e: np.ndarray = field(init=False, repr=False)
    _ea: np.ndarray = field(init=False, repr=False)
    _hist: list[np.ndarray] = field(init=False, repr=False)
    _k: int = field(init=False, default=0)
    _last_x_dot: float | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and self.dt > 0) or self.n_steps < 1:
            raise ValueError(f"MeasurementModel needs dt > 0 and n_steps >= 1, got {self.dt!r}, {self.n_steps!r}")
        for name in ("accel_noise_mps2", "accel_bias_mps2", "tilt_leak_g_mps2"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"MeasurementModel.{name} must be finite")
        self.reset()

    def reset(self) -> None:
        """Redraw the errors from the seed and empty the delay line."""
        e = self.sensor.errors(self.n_steps, self.dt, self.seed)[:, list(MEASURED)]
        self._e = e if self.apply_errors else np.zeros_like(e)
        self._delays = [self.sensor.state_delays[i] for i in MEASURED] if self.apply_errors else [0] * N_MEASURED
        # the accelerometer's own stream: spawn(3) are the sensor model's
        rng = np.random.default_rng(np.random.SeedSequence(self.seed).spawn(4)[3])
        self._ea = self.accel_noise_mps2 * rng.standard_normal(self.n_steps)
        if self.tilt_leak_g_mps2:
            drift_only = replace(SensorModel(), tilt_drift_deg_per_sqrt_s=self.sensor.tilt_drift_deg_per_sqrt_s)
            drift = drift_only.errors(self.n_steps, self.dt, self.seed)[:, THETA]  # same seed: the same walk
            self._ea = self._ea + self.tilt_leak_g_mps2 * np.sin(drift)
        self._hist = []
        self._k = 0
        self._last_x_dot = None

    def __call__(self, z: np.ndarray) -> Measurement:
        """The measurement at this sample from the sampled plant state ``z`` (7,)."""
        z = np.asarray(z, dtype=float)
        k = min(self._k, self.n_steps - 1)
        self._hist.append(z[list(MEASURED)].copy())
        n = len(self._hist)
        y = np.array([self._hist[max(n - 1 - d, 0)][j] for j, d in enumerate(self._delays)]) + self._e[k]
        keep = max(self._delays) + 1
        if n > keep:
            del self._hist[: n - keep]
        x_dot = float(z[X_DOT])
        dv = 0.0 if self._last_x_dot is None else x_dot - self._last_x_dot
        dv += (self._ea[k] + self.accel_bias_mps2) * self.dt
        self._last_x_dot = x_dot
        self._k += 1
        assert y.shape == (N_MEASURED,)
        return Measurement(y=y, dv=dv)

    @property
    def channel_delays(self) -> tuple[int, ...]:
        """Delays (periods) of ``[theta, theta_dot, omega, phi_dot]`` as the estimator receives them."""
        return tuple(self.sensor.state_delays[i] for i in MEASURED)

    def record(self) -> dict[str, object]:
        """Plain data for metadata (the seed included)."""
        return {"sensor": self.sensor.record(), "seed": self.seed, "applied_by_estimator": self.apply_errors,
                "accel_noise_mps2": self.accel_noise_mps2,
                "accel_bias_mps2": self.accel_bias_mps2, "tilt_leak_g_mps2": self.tilt_leak_g_mps2,
                "accelerometer": "velocity increment along the ground"}
