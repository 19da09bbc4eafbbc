r"""Extended Kalman filter for the friction coefficient on the slip model.

**Why this method.**  With ``mu`` as a state, the traction force ``mu N`` is an
unknown input of the slip model (Eqs. 8-10), and the wheel equation ``I_W
phi_dd = T_M - r mu N`` makes it observable from the wheel encoder and the
known drive current within one sample; the body equation adds the tilt rate.
No friction law is assumed, so the filter tracks any surface, including a
course that changes under the wheels, and the slip model with ``mu`` as a
state is not stiff (the stiff slip mode belongs to the traction law, which
the filter does not contain), so a 50 Hz EKF with a few RK4 substeps is
accurate.  The law's parameters (slope, peak) are identified from the
filtered ``mu`` against the slip in :mod:`twr.estimation.slip_slope`.

State ``xi = [theta, theta_dot, phi_dot, omega, mu]``; ``mu`` is a random
walk.  Prediction: CasADi's RK4 integrator over one period with the applied
currents held (as the plant); ``A = d xi+/d xi`` by CasADi AD.  Measurement
``[theta, theta_dot, omega, phi_dot]`` (linear).  Joseph-form update.

**Sensor delay.**  A channel delayed by one period (the IMU of Sec. 5) is
measured against a copy of that quantity one period back, carried as four
extra states ``[theta, theta_dot, omega, phi_dot]_{k-1}`` (the standard
state augmentation for a known delay).  Unmodelled, the delay makes every
current step look like a jump of ``mu``: the body model reacts at once and
the delayed rate does not.

**Tilt offset** (``tilt_offset=True``).  A constant error ``o`` of the
measured tilt (the IMU's bias; a COM offset looks the same through the
nominal model, see :mod:`twr.estimation.delay_offset`) is one more state, a
slow random walk (:attr:`EKFTuning.offset_per_sqrt_s_deg`), added to the tilt
row of the measurement: ``y_theta = theta[k - d] + o``.  It is observable
through the dynamics: the tilt sets the gravity torque on the body, which the
tilt rate and, through the wheel equation, the encoder see, while ``mu`` is
pinned by the wheel equation.  The tilt's measurement noise is then the
sensor's white noise only (:attr:`EKFTuning.tilt_noise_deg`), no longer the
bias and noise lumped together.  With the delay states, ``xi`` is then the
current-time, offset-free estimate of tilt and tilt rate that a controller can
feed back (:meth:`twr.estimation.TractionObserver.feedback`).  Without it
(the default) the filter is exactly the one above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from twr.dynamics import slip_accelerations
from twr.motor import motor_torques
from twr.params import PlantParams

__all__ = ["FrictionEKF", "EKFTuning", "ekf_model"]

N_XI = 5
MU = 4
N_AUG = N_XI + 4  # xi and its measured quantities one period back
Y_OF_XI = (0, 1, 3, 2)  # y = [theta, theta_dot, omega, phi_dot] as entries of xi
M = np.zeros((4, N_XI))
M[0, 0] = M[1, 1] = M[2, 3] = M[3, 2] = 1.0
H = M  # measurement matrix of xi without delays


@dataclass(frozen=True)
class EKFTuning:
    """Noise densities of the filter (SI units; per sample unless ``_per_sqrt_s``)."""

    theta_dot_process: float = 0.02  # rad/s per sample: model error of the body
    phi_dot_process: float = 0.05  # rad/s per sample: model error of the wheel
    omega_process: float = 0.02  # rad/s per sample
    mu_per_sqrt_s: float = 0.5  # random walk of mu: a course transition changes it within 0.5 s
    tilt_std_deg: float = 1.0  # bias and noise of the tilt together (Sec. 5.1: errors up to +-1 deg)
    rate_std_deg_s: float = 0.3
    rw_std_rad_s: float = 0.05
    wheel_std_rad_s: float = 0.05
    mu0_std: float = 0.5
    tilt_noise_deg: float = 0.1  # with the offset state: the tilt's white noise only (Sec. 5: 0.1 deg)
    offset_per_sqrt_s_deg: float = 0.08  # random walk of the offset: 8x the drift density, 1 deg learned in ~2 s
    offset0_std_deg: float = 2.0  # prior of the offset (Sec. 5.1: errors up to +-1 deg)

    def Q(self, dt: float) -> np.ndarray:
        return np.diag([1e-10, self.theta_dot_process**2, self.phi_dot_process**2, self.omega_process**2,
                        self.mu_per_sqrt_s**2 * dt])

    def R(self, tilt_offset: bool = False) -> np.ndarray:
        """Noise of ``[theta, theta_dot, omega, phi_dot]``; the tilt's is noise only with an offset state."""
        tilt = self.tilt_noise_deg if tilt_offset else self.tilt_std_deg
        return np.diag([math.radians(tilt) ** 2, math.radians(self.rate_std_deg_s) ** 2,
                        self.rw_std_rad_s**2, self.wheel_std_rad_s**2])


@lru_cache(maxsize=16)
def ekf_model(p: PlantParams, dt: float, substeps: int = 4) -> ca.Function:
    """``(xi, u) -> (xi_next, A)``: RK4 over one period of the slip model with ``mu`` a state, and its Jacobian."""
    xi = ca.SX.sym("xi", N_XI)
    u = ca.SX.sym("u", 2)
    theta, theta_dot, phi_dot, omega, mu = (xi[i] for i in range(N_XI))
    z = ca.vertcat(0, theta, 0, 0, theta_dot, phi_dot, omega)  # motor model reads the speeds only
    T_M, T_R = motor_torques(p, z, u[0], u[1])
    _, theta_dd, phi_dd, _ = slip_accelerations(p, mu, theta, theta_dot, T_M, T_R)
    ode = ca.vertcat(theta_dot, theta_dd, phi_dd, T_R / p.I_R, 0)
    F = ca.integrator("ekf_rk4", "rk", {"x": xi, "u": u, "ode": ode}, 0.0, dt,
                      {"number_of_finite_elements": substeps, "simplify": True, "expand": True})
    xm, um = ca.MX.sym("xi", N_XI), ca.MX.sym("u", 2)
    nxt = F(x0=xm, u=um)["xf"]
    return ca.Function("ekf_model", [xm, um], [nxt, ca.jacobian(nxt, xm)], ["xi", "u"], ["xi_next", "A"]).expand()


@dataclass
class FrictionEKF:
    """The filter; :meth:`step` takes the currents applied over the last period and the new measurement."""

    p: PlantParams
    dt: float
    tuning: EKFTuning = EKFTuning()
    mu0: float = 0.0
    delays: tuple[int, int, int, int] = (0, 0, 0, 0)  # periods of delay of [theta, theta_dot, omega, phi_dot]
    tilt_offset: bool = False  # estimate a constant tilt offset (module docstring)
    xi: np.ndarray = field(init=False)
    P: np.ndarray = field(init=False)
    _model: ca.Function = field(init=False, repr=False)

    def __post_init__(self) -> None:
        d = tuple(int(v) for v in self.delays)
        if len(d) != 4 or any(v not in (0, 1) for v in d):
            raise ValueError(f"FrictionEKF models channel delays of 0 or 1 period, got {self.delays!r}")
        self.delays = d  # type: ignore[assignment]
        self._model = ekf_model(self.p, self.dt)
        self._n = N_AUG + (1 if self.tilt_offset else 0)  # the offset, if any, is the last entry
        q = self.tuning.Q(self.dt)
        self._Q = np.zeros((self._n, self._n))
        self._Q[:N_XI, :N_XI] = q
        self._Q[N_XI:N_AUG, N_XI:N_AUG] = 1e-12 * np.eye(4)  # the lagged copies are exact
        self._R = self.tuning.R(self.tilt_offset)
        self._H = np.zeros((4, self._n))
        for j, dj in enumerate(d):
            if dj == 0:
                self._H[j, Y_OF_XI[j]] = 1.0
            else:
                self._H[j, N_XI + j] = 1.0
        if self.tilt_offset:
            self._Q[N_AUG, N_AUG] = math.radians(self.tuning.offset_per_sqrt_s_deg) ** 2 * self.dt
            self._H[0, N_AUG] = 1.0  # y_theta = theta[k - d] + o
        self.reset()

    def reset(self, y0: np.ndarray | None = None) -> None:
        """Start at rest (or at the first measurement ``y0``) with ``mu = mu0``."""
        self.xa = np.zeros(self._n)
        self.xa[MU] = self.mu0
        if y0 is not None:
            y0 = np.asarray(y0, float)
            self.xa[list(Y_OF_XI)] = y0
            self.xa[N_XI:N_AUG] = y0
        r = np.diag(self._R)
        if self.tilt_offset:  # the first tilt is the tilt plus an unknown offset: its prior spread on both
            r = r.copy()
            r[0] += math.radians(self.tuning.offset0_std_deg) ** 2
        p0 = [r[0], r[1], r[3], r[2], self.tuning.mu0_std**2, *r]
        if self.tilt_offset:
            p0.append(math.radians(self.tuning.offset0_std_deg) ** 2)
        self.P = np.diag(p0)
        if self.tilt_offset and y0 is not None:  # theta and the offset share the first tilt: anti-correlated
            c = -math.radians(self.tuning.offset0_std_deg) ** 2
            for i in (0, N_XI):
                self.P[i, N_AUG] = self.P[N_AUG, i] = c
            self.P[0, N_XI] = self.P[N_XI, 0] = r[0]
        self._started = y0 is not None
        self.xi = self.xa[:N_XI]

    def step(self, u_applied: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Predict over the last period with ``u_applied`` (A, saturated), update with ``y``; returns ``xi``."""
        y = np.asarray(y, float)
        if not self._started:
            self.reset(y)
            return self.xi
        xi0 = self.xa[:N_XI]
        nxt, A = self._model(xi0, np.asarray(u_applied, float))
        Aa = np.zeros((self._n, self._n))
        Aa[:N_XI, :N_XI] = np.asarray(A, float)
        Aa[N_XI:N_AUG, :N_XI] = M  # the lagged copies take this period's measured quantities
        xa = np.concatenate([np.asarray(nxt, float).ravel(), M @ xi0])
        if self.tilt_offset:
            Aa[N_AUG, N_AUG] = 1.0  # the offset is kept
            xa = np.append(xa, self.xa[N_AUG])
        P = Aa @ self.P @ Aa.T + self._Q
        H_ = self._H
        S = H_ @ P @ H_.T + self._R
        K = np.linalg.solve(S, H_ @ P).T
        xa = xa + K @ (y - H_ @ xa)
        IKH = np.eye(self._n) - K @ H_
        self.P = IKH @ P @ IKH.T + K @ self._R @ K.T
        self.xa = xa
        self.xi = xa[:N_XI]
        return self.xi

    @property
    def mu(self) -> float:
        """Estimated friction coefficient now."""
        return float(self.xi[MU])

    @property
    def offset(self) -> float:
        """Estimated tilt offset (rad; 0 without the offset state)."""
        return float(self.xa[N_AUG]) if self.tilt_offset else 0.0

    @property
    def offset_std(self) -> float:
        """Its standard deviation from the filter covariance (0 without the offset state)."""
        return float(math.sqrt(max(self.P[N_AUG, N_AUG], 0.0))) if self.tilt_offset else 0.0

    @property
    def mu_std(self) -> float:
        """Its standard deviation from the filter covariance."""
        return float(math.sqrt(max(self.P[MU, MU], 0.0)))
