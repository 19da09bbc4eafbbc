r"""Ground position and speed from the robot's own sensors: a steady-state Kalman filter on the nominal model.

**Why.**  A balancing robot measures its tilt and tilt rate (IMU), its wheel angle and speed (the
wheel encoders, read against the body and made absolute with the IMU tilt) and its RW speed (the
RW encoder).  It does not measure where its axle is, ``x``, or how fast it moves over the ground,
``x_dot``: on a wheel that slips, ``r phi`` and ``r phi_dot`` are not ``x`` and ``x_dot``.  Every
LQR of the paper feeds back ``x`` (the slip integral ``phi - x / r``, or the position integral) and
the no-slip and robust designs ``x_dot`` too.  This module estimates both for a controller that is
linear, so that the estimate and the controller together stay one
:class:`twr.controller.LinearController` (the compiled loop of :func:`twr.simulate.simulate`).

**Model.**  The nominal plant on the nominal surface the designer expects (the one the run's ground is
named after, as the NMPC's model), linearised upright at rest by CasADi's Jacobians of
:func:`twr.simulate.plant_step` (the simulated discretisation: ``z+ = A z + B u``).  Measured:
``theta, phi, theta_dot, phi_dot, omega`` (:data:`MEASURED`, with the sensor's white noise); not
measured: ``x`` and ``x_dot`` (:data:`ESTIMATED`).

**What the model makes observable.**  On ice-like ground the traction force ``mu'(0) N v_r`` acts on the
wheel and the body, so the slip ``v_r = r phi_dot - x_dot``, hence ``x_dot``, is observable from the
encoders and the IMU.  Two facts of the model are not seen by the measured channels and are given to the
filter as exact pseudo-measurements (value zero, a small noise :data:`INVARIANT_STD`):

- the model's input-free invariants (left eigenvectors of ``A`` at 1 with ``w^T B = 0``) that the
  measured channels do not contain, all zero for a start at rest having rolled to its position
  (:func:`invariants`): on no-slip ground the rolling constraint ``x - r phi = 0``,
  ``x_dot - r phi_dot = 0`` (the estimate is then wheel odometry); on frictionless ground the
  horizontal momentum ``m_T x_dot + a theta_dot`` (the motors' torques are internal; a push or a
  start with a tilt rate changes it, and the filter does not know);
- the position ``x``, which no other state depends on (ground that does not change with ``x``), is
  unobservable on every slip surface: it is not filtered but integrated from the estimated speed
  (its row of ``A``), so its error is the integral of the speed error.

**Filter.**  A constant gain ``M = P C^T (C P C^T + R)^{-1}`` (``P`` from the discrete algebraic Riccati
equation, :func:`scipy.linalg.solve_discrete_are`) on the model without ``x``; one period::

    z_k|k   = z_k|k-1 + M (y_k - C z_k|k-1)                    (update with the measured channels)
    f_k     = y_k with x, x_dot replaced by those of z_k|k       (what the controller feeds back)
    u_k     = G f_k
    z_k+1|k = A z_k|k + B u_k                                    (predict with the demand)

The measured channels are fed back as measured (the controller's loop on them is unchanged); only ``x``
and ``x_dot`` come from the filter.  Composed with a static gain ``G``
(:meth:`GroundSpeedFilter.linear_controller`) this is a :class:`~twr.controller.LinearController` whose
matrices have zero columns on ``x`` and ``x_dot``: the controller does not read them.  In that form the
prediction uses the demanded current, not the saturated one (a linear controller cannot clip); in the
wrapper :class:`GroundSpeedFeedback` (any other controller) it uses the demand clipped to the current
limits, as the plant does.

**Tuning** (:class:`GroundSpeedTuning`): the process noise per 50 Hz period of
:mod:`twr.estimation.delay_offset` (model error; scaled by ``sqrt(dt / 0.02)`` at another period, the same
density), the measurement noise the sensor's white noise floored as there; the filter trusts the model
in the speeds it does not measure only as much as this process noise allows.

**Not modelled.**  The IMU delay (the filter takes the delayed tilt as current: at 1 kHz the delay spans up
to 20 periods); the tilt bias and the COM offset; the perturbed plant (the filter is designed on the
nominal one); saturation in the linear form; an accelerometer (a linear controller gets the state's
channels only; :mod:`twr.estimation.inertial` uses one).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np
import scipy.linalg

from twr.controller import Controller, LinearController, LinearStateFeedback
from twr.params import PlantParams
from twr.rig.sensors import SensorModel
from twr.simulate import SimConfig, plant_step
from twr.state import N_STATES, OMEGA, PHI, PHI_DOT, STATE_NAMES, THETA, THETA_DOT, X_DOT, X
from twr.surfaces import Surface

__all__ = ["MEASURED", "ESTIMATED", "INVARIANT_STD", "GroundSpeedTuning", "GroundSpeedFilter",
           "GroundSpeedFeedback", "ground_speed_filter", "invariants", "unobservable_subspace", "robot_feedback"]

MEASURED: tuple[int, ...] = (THETA, PHI, THETA_DOT, PHI_DOT, OMEGA)
"""The channels a robot measures (IMU: tilt and rate; wheel encoders: angle and speed; RW encoder)."""
ESTIMATED: tuple[int, ...] = (X, X_DOT)
"""The channels it does not measure: ground position and ground speed."""
INVARIANT_STD = 1e-4
"""Noise of a pseudo-measurement of an exact invariant of the model (unit-norm row; SI units)."""
_PROCESS_50HZ = (1e-4, 1e-4, 1e-4, 2e-3, 2e-2, 2e-2, 5e-2)
"""Model error per 50 Hz period in state order (twr.estimation.delay_offset's default)."""
INPUT_STD_A: tuple[float, float] = (2.0, 2.0)
"""Default uncertainty of the delivered currents (A): 40 % of Table 1's 5 A limits (see GroundSpeedTuning)."""
_FLOOR = {THETA: math.radians(0.05), PHI: 1e-3, THETA_DOT: math.radians(0.1), PHI_DOT: 0.01, OMEGA: 0.01}
"""Smallest measurement standard deviation per measured channel (an exact channel keeps a finite weight)."""


@dataclass(frozen=True)
class GroundSpeedTuning:
    """Noise standard deviations of the filter (SI units, per control period).

    Parameters
    ----------
    process_std
        Model error of each state per period (7, state order).
    measurement_std
        White noise of each channel of :data:`MEASURED` (5), > 0.
    input_std_A
        Uncertainty of the currents the motors deliver (A, drive and RW): it enters the process noise as
        ``B diag(input_std^2) B^T``.  The linear form predicts with the demand, which a saturated current
        differs from by up to the demand less the limit; gear friction and the back-EMF window add to it.
    """

    process_std: tuple[float, ...]
    measurement_std: tuple[float, ...]
    input_std_A: tuple[float, float] = INPUT_STD_A

    def __post_init__(self) -> None:
        for name, n, strict in (("process_std", N_STATES, False), ("measurement_std", len(MEASURED), True),
                                ("input_std_A", 2, False)):
            v = tuple(float(x) for x in getattr(self, name))
            if len(v) != n or not all(math.isfinite(x) and (x > 0 if strict else x >= 0) for x in v):
                raise ValueError(f"GroundSpeedTuning.{name} must be {n} finite numbers "
                                 f"{'> 0' if strict else '>= 0'}, got {getattr(self, name)!r}")
            object.__setattr__(self, name, v)

    @classmethod
    def for_sensor(cls, sensor: SensorModel, dt: float) -> GroundSpeedTuning:
        """Measurement noise from ``sensor`` (floored), process noise of the 50 Hz default at the density of ``dt``."""
        raw = {THETA: math.radians(sensor.tilt_noise_deg), PHI: sensor.wheel_angle_noise_rad,
               THETA_DOT: math.radians(sensor.rate_noise_deg_s), PHI_DOT: sensor.wheel_noise_rad_s,
               OMEGA: sensor.rw_noise_rad_s}
        scale = math.sqrt(dt / 0.02)
        return cls(tuple(s * scale for s in _PROCESS_50HZ), tuple(max(raw[j], _FLOOR[j]) for j in MEASURED))

    def record(self) -> dict[str, object]:
        return {"process_std": list(self.process_std), "measurement_std": list(self.measurement_std),
                "input_std_A": list(self.input_std_A), "measured": [STATE_NAMES[j] for j in MEASURED]}


def _null(M: np.ndarray, tol: float) -> np.ndarray:
    """Orthonormal basis of the kernel of ``M``: right singular vectors of singular values ``<= tol`` (absolute)."""
    if M.shape[0] == 0:
        return np.eye(M.shape[1])
    _, sv, vt = np.linalg.svd(M)
    rank = int(np.sum(sv > tol))
    return vt[rank:].T


def unobservable_subspace(A: np.ndarray, C: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Orthonormal basis (columns) of the largest ``A``-invariant subspace in the kernel of ``C``.

    ``N_0 = ker C``, ``N_{i+1} = {v in N_i : A v in N_i}`` until it stops shrinking (at most ``n`` steps),
    each step an SVD of a well-scaled matrix (no powers of ``A``); ``tol`` is absolute, relative to the
    norms of ``A`` and ``C`` (pass them scaled to order one).
    """
    n = A.shape[0]
    scale = max(1.0, float(np.linalg.norm(A)), float(np.linalg.norm(C)))
    N = _null(C, tol * scale)
    for _ in range(n):
        if N.shape[1] == 0:
            break
        proj = np.eye(n) - N @ N.T  # component outside span(N)
        K = _null(proj @ A @ N, tol * scale)
        if K.shape[1] == N.shape[1]:
            break
        N = scipy.linalg.orth(N @ K) if K.shape[1] else np.zeros((n, 0))
    return N


def invariants(A: np.ndarray, B: np.ndarray, C: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Rows ``w`` with ``w A = w`` and ``w B = 0`` (input-free invariants) that the rows of ``C`` do not contain.

    The rows are combinations of the invariants themselves (not projected: ``x_dot - r phi_dot`` stays that,
    however much of it ``phi_dot`` measures), one per dimension they add to the row space of ``C``, scaled to
    unit norm.
    """
    n = A.shape[0]
    W = _null(np.hstack([A - np.eye(n), B]).T, tol * max(1.0, float(np.linalg.norm(A)))).T  # w [A - I, B] = 0
    if W.shape[0] == 0:
        return np.zeros((0, n))
    Qc = scipy.linalg.orth(C.T)
    outside = W - (W @ Qc) @ Qc.T  # what each invariant adds to the measured rows
    U, sv, _ = np.linalg.svd(outside, full_matrices=False)
    keep = sv > tol * max(1.0, float(np.linalg.norm(W)))
    rows = U[:, keep].T @ W  # combinations of the invariants, independent of C
    return rows / np.linalg.norm(rows, axis=1, keepdims=True)


class GroundSpeedFilter:
    """The filter of the module docstring on a linear model ``z+ = A z + B u``.

    Parameters
    ----------
    A, B
        The nominal one-period model (7 x 7, 7 x 2).
    dt
        The control period (s).
    tuning
        Noise levels (:class:`GroundSpeedTuning`).
    u_min, u_max
        Current limits (the wrapper clips the demand to them for the prediction).
    z0
        The initial estimate (default zeros: at rest, upright, at the origin); the first update corrects
        the measured channels.

    Attributes
    ----------
    M
        Constant filter gain (7 x (5 + number of invariants)) on the stacked measurement.
    C
        The stacked measurement rows: :data:`MEASURED`, then the invariants.
    invariant_rows
        The invariants used as pseudo-measurements (rows, unit norm).
    integrated_position
        Whether ``x`` is integrated rather than filtered (it is unobservable with the invariants).
    error_radius
        Spectral radius of the filtered part's error dynamics ``(I - M C) A`` (< 1).

    Raises
    ------
    ValueError
        A model with an unobservable direction other than ``x`` (after the invariants), or no Riccati solution.
    """

    def __init__(self, A: np.ndarray, B: np.ndarray, dt: float, tuning: GroundSpeedTuning,
                 u_min: np.ndarray, u_max: np.ndarray, z0: np.ndarray | None = None) -> None:
        A, B = np.asarray(A, float), np.asarray(B, float)
        if A.shape != (N_STATES, N_STATES) or B.shape != (N_STATES, 2):
            raise ValueError(f"GroundSpeedFilter needs A (7, 7) and B (7, 2), got {A.shape}, {B.shape}")
        self.A, self.B, self.dt, self.tuning = A, B, float(dt), tuning
        self.u_min, self.u_max = np.asarray(u_min, float), np.asarray(u_max, float)
        Cm = np.eye(N_STATES)[list(MEASURED)]
        W = invariants(A, B, Cm)
        self.invariant_rows = W
        C = np.vstack([Cm, W])
        self.C = C
        left = unobservable_subspace(A, C)
        self.integrated_position = left.shape[1] > 0
        if self.integrated_position and not (left.shape[1] == 1 and abs(abs(left[X, 0]) - 1.0) < 1e-9):
            raise ValueError("GroundSpeedFilter: the model leaves unobservable directions other than x: "
                             + np.array2string(left.T, precision=3))
        if self.integrated_position and np.any(np.abs(np.delete(A[:, X], X)) > 1e-12):
            raise ValueError("GroundSpeedFilter: x is unobservable but other states depend on it")
        keep = [i for i in range(N_STATES) if not (self.integrated_position and i == X)]
        Ar, Cr = A[np.ix_(keep, keep)], C[:, keep]
        Bu = B @ np.diag(tuning.input_std_A)
        Q = np.diag(np.square(tuning.process_std)) + Bu @ Bu.T
        Q = Q[np.ix_(keep, keep)]
        R = np.diag(np.concatenate([np.square(tuning.measurement_std), np.full(W.shape[0], INVARIANT_STD**2)]))
        try:
            P = scipy.linalg.solve_discrete_are(Ar.T, Cr.T, Q, R)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ValueError(f"GroundSpeedFilter: no Riccati solution ({exc})") from None
        Mr = P @ Cr.T @ np.linalg.inv(Cr @ P @ Cr.T + R)
        self.error_radius = float(np.max(np.abs(np.linalg.eigvals((np.eye(len(keep)) - Mr @ Cr) @ Ar))))
        if not self.error_radius < 1.0:
            raise ValueError(f"GroundSpeedFilter: error dynamics not stable (radius {self.error_radius:.4f})")
        M = np.zeros((N_STATES, C.shape[0]))
        M[keep] = Mr
        self.M = M
        self.z0 = np.zeros(N_STATES) if z0 is None else np.asarray(z0, float).copy()
        # y (7) -> stacked measurement (5 + invariants): the invariants are measured as zero
        self.S = np.vstack([Cm, np.zeros((W.shape[0], N_STATES))])
        self.reset()

    # -- the running filter (for any controller) -------------------------------------------
    def reset(self) -> None:
        """Back to the prior estimate ``z0`` (the prediction for the first sample)."""
        self.z_pred = self.z0.copy()
        self.z = self.z0.copy()

    def update(self, y: np.ndarray) -> np.ndarray:
        """Correct the prediction with the measured channels of ``y`` (7,); returns the filtered state."""
        y = np.asarray(y, float)
        ym = np.concatenate([y[list(MEASURED)], np.zeros(self.invariant_rows.shape[0])])  # x, x_dot never read
        self.z = self.z_pred + self.M @ (ym - self.C @ self.z_pred)
        return self.z

    def feedback(self, y: np.ndarray) -> np.ndarray:
        """``y`` with ``x`` and ``x_dot`` replaced by the filtered estimate (call after :meth:`update`)."""
        f = np.array(y, dtype=float)
        f[list(ESTIMATED)] = self.z[list(ESTIMATED)]
        return f

    def applied(self, u: np.ndarray) -> None:
        """Predict the next sample with the demand ``u`` clipped to the current limits."""
        u = np.clip(np.asarray(u, float), self.u_min, self.u_max)
        self.z_pred = self.A @ self.z + self.B @ u

    # -- composed with a static gain -------------------------------------------------------
    def linear_controller(self, gain: np.ndarray, name: str) -> LinearController:
        """``u = G f`` with this filter, as one :class:`~twr.controller.LinearController` (state: the prediction).

        Its ``B`` and ``D`` have zero columns on ``x`` and ``x_dot``: the measurement's ``x`` and ``x_dot`` are
        never read.  The prediction uses the demand, not the clipped current (see the module docstring).
        """
        G = np.asarray(gain, float)
        if G.shape != (2, N_STATES):
            raise ValueError(f"gain must be (2, {N_STATES}), got {G.shape}")
        n = N_STATES
        Pe = np.zeros((n, n))
        Pe[list(ESTIMATED), list(ESTIMATED)] = 1.0
        Pm = np.eye(n) - Pe
        IMC = np.eye(n) - self.M @ self.C
        MS = self.M @ self.S
        # z_k|k = IMC x_c + MS y ; f = Pm y + Pe z_k|k ; u = G f ; x_c+ = A z_k|k + B u
        Cc = G @ Pe @ IMC
        Dc = G @ (Pm + Pe @ MS)
        Ac = self.A @ IMC + self.B @ Cc
        Bc = self.A @ MS + self.B @ Dc
        return LinearController(name, Ac, Bc, Cc, Dc, self.dt, x0=self.z0,
                                state_names=tuple(f"{s}_pred" for s in STATE_NAMES))

    def record(self) -> dict[str, object]:
        return {"measured": [STATE_NAMES[j] for j in MEASURED], "estimated": [STATE_NAMES[j] for j in ESTIMATED],
                "invariants": self.invariant_rows.tolist(), "position_integrated": self.integrated_position,
                "error_radius": self.error_radius, "tuning": self.tuning.record(), "dt": self.dt}


class GroundSpeedFeedback:
    """Any controller fed ``y`` with ``x`` and ``x_dot`` from a :class:`GroundSpeedFilter` (the prediction clipped).

    ``info()`` is the inner controller's record (if any) plus ``x_hat`` and ``x_dot_hat``.
    """

    def __init__(self, inner: Controller, estimator: GroundSpeedFilter, name: str | None = None) -> None:
        self.inner, self.estimator = inner, estimator
        self.name = name or inner.name
        info = getattr(inner, "info", None)
        self._inner_info = info if callable(info) else None

    def reset(self) -> None:
        self.inner.reset()
        self.estimator.reset()

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        self.estimator.update(y)
        u = np.asarray(self.inner(t, self.estimator.feedback(y)), dtype=float)
        self.estimator.applied(u)
        return u

    def info(self) -> Mapping[str, float | int | bool | str]:
        rec: dict[str, float | int | bool | str] = dict(self._inner_info()) if self._inner_info else {}
        rec["x_hat"], rec["x_dot_hat"] = float(self.estimator.z[X]), float(self.estimator.z[X_DOT])
        return rec


@lru_cache(maxsize=32)
def _model(p: PlantParams, surface: Surface, cfg: SimConfig) -> tuple[np.ndarray, np.ndarray]:
    step = plant_step(p, surface, cfg)
    z, u = ca.MX.sym("z", N_STATES), ca.MX.sym("u", 2)
    out = step(z, u)
    jac = ca.Function("ground_speed_jac", [z, u], [ca.jacobian(out, z), ca.jacobian(out, u)])
    A, B = (np.asarray(m, float) for m in jac(np.zeros(N_STATES), np.zeros(2)))
    return A, B


def ground_speed_filter(p: PlantParams, surface: Surface, sensor: SensorModel, cfg: SimConfig,
                        tuning: GroundSpeedTuning | None = None) -> GroundSpeedFilter:
    """The filter on the nominal model ``(p, surface)`` at ``cfg``'s period and integrator, for ``sensor``'s noise."""
    A, B = _model(p, surface, cfg)
    lim = np.array([p.i_max_drive, p.i_max_rw])
    return GroundSpeedFilter(A, B, cfg.dt, tuning or GroundSpeedTuning.for_sensor(sensor, cfg.dt), -lim, lim)


def robot_feedback(inner: Controller, estimator: GroundSpeedFilter, name: str | None = None
                   ) -> LinearController | GroundSpeedFeedback:
    """``inner`` on the robot's measurements: a static gain becomes one linear controller, anything else is wrapped."""
    if type(inner) is LinearStateFeedback:
        return estimator.linear_controller(inner.gain, name or inner.name)
    return GroundSpeedFeedback(inner, estimator, name)
