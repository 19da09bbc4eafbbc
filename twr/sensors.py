"""A seeded sensor model for the 50 Hz experiments of Sec. 5.

The paper's robot measured tilt with an IMU whose angle "include[s] errors of
up to +-1 deg" and drifts, and its 0.4 s oscillation is blamed on "the delay
between the tilt rate measurement and the reaction wheel motor" (Sec. 5.1).
The model here has, per channel of the measurement vector
``y = [theta, theta_dot, omega, phi_dot]``:

- an additive error sequence ``e_k``, drawn once per run from a seeded
  :class:`numpy.random.Generator`: white noise on every channel, and on the
  tilt a constant bias plus a random-walk drift;
- a pure delay of ``delay_steps[j]`` control periods (a transport delay of
  the sampled value; before the first sample the sensor holds ``y(0)``).

``y_m[k, j] = y_true[k - d_j, j] + e[k, j]``.  Because both parts are linear,
the compiled closed loop (:mod:`twr.sampled`) carries the delay line in its
state and takes ``e`` as a pre-drawn input sequence; :func:`measure` is the
plain NumPy reference of the same map, used by the tests.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from twr.state import OMEGA, PHI_DOT, THETA, THETA_DOT

__all__ = ["MEASURED", "N_MEASURED", "SensorModel", "IDEAL", "true_outputs", "measure"]

MEASURED: tuple[int, ...] = (THETA, THETA_DOT, OMEGA, PHI_DOT)
"""Plant-state indices of the measured channels: IMU tilt and tilt rate, RW and wheel encoders."""
N_MEASURED = len(MEASURED)


@dataclass(frozen=True)
class SensorModel:
    """Errors and delays of the measurement ``[theta, theta_dot, omega, phi_dot]``.

    Parameters
    ----------
    tilt_bias_deg
        Constant tilt error (Sec. 5.1: "errors of up to +-1 deg").
    tilt_drift_deg_per_sqrt_s
        Random-walk density of the tilt bias (IMU drift): after ``t`` seconds
        the drift has standard deviation ``tilt_drift * sqrt(t)``.
    tilt_noise_deg, rate_noise_deg_s, rw_noise_rad_s, wheel_noise_rad_s
        Standard deviations of white noise per sample on each channel.
    delay_steps
        Transport delay of each channel in control periods.
    """

    tilt_bias_deg: float = 0.0
    tilt_drift_deg_per_sqrt_s: float = 0.0
    tilt_noise_deg: float = 0.0
    rate_noise_deg_s: float = 0.0
    rw_noise_rad_s: float = 0.0
    wheel_noise_rad_s: float = 0.0
    delay_steps: tuple[int, int, int, int] = (0, 0, 0, 0)

    def __post_init__(self) -> None:
        for name in ("tilt_bias_deg", "tilt_drift_deg_per_sqrt_s", "tilt_noise_deg", "rate_noise_deg_s",
                     "rw_noise_rad_s", "wheel_noise_rad_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ValueError(f"SensorModel.{name} must be a finite number, got {v!r}")
            if name != "tilt_bias_deg" and v < 0:
                raise ValueError(f"SensorModel.{name} must be >= 0, got {v!r}")
        d = tuple(self.delay_steps)
        if len(d) != N_MEASURED or not all(isinstance(k, int) and k >= 0 for k in d):
            raise ValueError(f"SensorModel.delay_steps must be {N_MEASURED} integers >= 0, got {self.delay_steps!r}")
        object.__setattr__(self, "delay_steps", d)

    @property
    def max_delay(self) -> int:
        """Length of the delay line (control periods)."""
        return max(self.delay_steps)

    def errors(self, n_steps: int, dt: float, seed: int) -> np.ndarray:
        """The additive error sequence ``e`` (``n_steps x 4``, SI units) for one seeded run.

        The draws are always made in the same order and number, so a seed gives
        the same sequence whatever the magnitudes (a zero magnitude zeroes its
        channel without shifting the others).  The white noise and the drift
        walk come from two independent streams,
        ``np.random.SeedSequence(seed).spawn(2)``, each drawn row by row, so a
        shorter run is a prefix of a longer one with the same seed.
        """
        white_seq, walk_seq = np.random.SeedSequence(seed).spawn(2)
        white = np.random.default_rng(white_seq).standard_normal((n_steps, N_MEASURED))
        walk = np.random.default_rng(walk_seq).standard_normal(n_steps)
        e = np.empty((n_steps, N_MEASURED))
        drift = math.radians(self.tilt_drift_deg_per_sqrt_s) * math.sqrt(dt) * np.concatenate([[0.0], np.cumsum(walk[:-1])])
        e[:, 0] = math.radians(self.tilt_bias_deg) + drift + math.radians(self.tilt_noise_deg) * white[:, 0]
        e[:, 1] = math.radians(self.rate_noise_deg_s) * white[:, 1]
        e[:, 2] = self.rw_noise_rad_s * white[:, 2]
        e[:, 3] = self.wheel_noise_rad_s * white[:, 3]
        return e

    def record(self) -> dict[str, object]:
        """Plain-data description for result metadata."""
        out: dict[str, object] = asdict(self)
        out["delay_steps"] = list(self.delay_steps)
        out["channels"] = ["theta", "theta_dot", "omega", "phi_dot"]
        return out


IDEAL = SensorModel()
"""No errors and no delay: the measurement is the sampled state."""


def true_outputs(z: np.ndarray) -> np.ndarray:
    """The measured quantities of a state trajectory ``z`` (``n x 7``) without errors: ``n x 4``."""
    return np.asarray(z)[:, list(MEASURED)]


def measure(sensor: SensorModel, z: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Reference implementation: ``y_m[k, j] = y_true[max(k - d_j, 0), j] + e[k, j]``.

    Parameters
    ----------
    sensor
        The sensor model (its delays are used; its magnitudes are already in ``e``).
    z
        Sampled plant states ``z_k`` (``n x 7``).
    e
        Error sequence of at least ``n`` rows (from :meth:`SensorModel.errors`).
    """
    y = true_outputs(z)
    n = y.shape[0]
    k = np.arange(n)
    out = np.empty_like(y)
    for j, d in enumerate(sensor.delay_steps):
        out[:, j] = y[np.maximum(k - d, 0), j] + e[:n, j]
    return out
