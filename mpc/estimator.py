r"""The NMPC's state and disturbance estimator: offset-free, delay-compensating, on the robot's channels.

**What it feeds back.**  The NMPC (:class:`~mpc.controller.MPCController` with ``estimator=``) solves from
this filter's estimate of the *current* plant state, with the tilt measured from the balance point, never
from the raw measurement.  The filter reads only the channels a robot has (:data:`ROBOT_CHANNELS`): the
IMU's tilt and tilt rate, the wheel encoders (angle and speed) and the RW encoder.  The measured ``x`` and
``x_dot`` are ignored (odometry of a slipping wheel is not ground speed): the estimator predicts them with
the model, and on ice corrects them through the traction the wheel and the body feel.

**Model.**  The state of the filter is

``xa = [z_k, (z_j[k-1], ..., z_j[k-d]) for the delayed channels j, o]``

- ``z_k``: the plant state now, its tilt measured from the balance point (``theta + com_offset``);
- a delay line per measured channel with an assumed delay ``d`` (tilt and tilt rate, ``imu_delay``
  periods: the IMU of Sec. 5 is one 50 Hz period late; the encoders are on time);
- ``o``: the *tilt offset*, what the tilt sensor reads at the balance point, a slow random walk.

Prediction: ``z_{k+1} = F(z_k, u_k)``, ``F`` the NMPC's own prediction model over one period
(:attr:`mpc.problem.OCP.step` at the NMPC's model parameters: the reference plant, the nominal surface), with
the applied input ``u_k`` (the NMPC's command, clipped to the current limits as the plant clips it).
Measurement of channel ``j``: ``y_j = z_j[k - d_j] (+ o on the tilt) + v_j``, white ``v``.

**Why one offset state for two disturbances.**  A COM offset ``c`` (``twr.params.PlantParams.com_offset``)
and a tilt-sensor bias ``b`` both shift the measured tilt from the balance point.  In :mod:`twr.dynamics`
the tilt enters the equations of motion only through ``theta + com_offset`` (the direction of the centre of
mass; the gear friction reads the tilt *rate*), so the plant with offset ``c`` in its tilt ``theta`` is
exactly the nominal plant (``c = 0``) in ``theta' = theta + c``, and the IMU reads ``theta + b = theta' +
(b - c)``.  The measurements therefore see ``o = b - c`` and nothing else of ``(b, c)``: the two are not
separately observable from these channels (exactly, at any tilt, not only linearised; checked in
``tests/test_mpc_estimator.py``), and a controller that balances ``theta'`` at 0 balances the true body at
``theta = -c`` whatever the split.  Modelled with both states the filter would carry one unobservable
direction the closed loop cannot depend on; it carries their one observable combination.

**Offset-free.**  At the estimator's fixed point with a constant input the innovation is zero on every
channel; a steady state of the loop at rest then has ``theta' = 0``: the true balance point, with no
steady offset from ``c`` or ``b``.  At rest the currents that hold the robot are zero (no gravity torque at
the balance point, no gear friction at zero speed), so no input disturbance needs integral action for the
regulator; a steady state at a nonzero speed would (the holding current against gear friction, which is
known to the model only nominally), and this filter does not estimate one.

**Timing.**  :meth:`OffsetFreeEstimator.predict` runs after the command is out (in the NMPC's preparation):
it propagates the mean with the applied input (the prediction over the IMU delay happens here: the delay
lines and the current state advance one period) and the covariance with the model's Jacobian by CasADi AD,
and computes the Kalman gain of the next measurement.  :meth:`OffsetFreeEstimator.correct` at the
measurement is one matrix-vector product: the feedback then solves from the current state.

**Filter.**  An extended Kalman filter (time-varying gain, Joseph-form covariance update): the first
seconds, when the offset is still unknown, get a large gain from the prior, later ones the slow tracking of
the random walk.  The process noise is a constant floor per state plus the model parameters' tolerances
(:data:`PARAMETER_TOLERANCES`, what a designer knows before building the robot) propagated through the
prediction's sensitivity to them (``dF/dparameters`` by AD, at the current estimate and input): the filter
trusts the model less where its errors are large (full currents, high wheel and RW speeds), instead of
explaining a torque-constant or gear-friction error by a jump of the offset.  Directions the measured
channels cannot see (``x`` always; ``x_dot`` on the no-slip and frictionless models, where it enters
nothing the sensors read) keep their prediction; their variance grows without harming the rest.

**Delay.**  The IMU's delay is a discrete unknown: :class:`OffsetFreeEstimator` runs one filter per
candidate delay and weighs them by their innovations' likelihood (a multiple-model filter), so that the
delay is identified from the data; with one candidate it is assumed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import casadi as ca
import numpy as np

from mpc.problem import MODEL_FIELDS, OCP
from twr.simulate.step import buffered
from twr.state import N_STATES, OMEGA, PHI, PHI_DOT, STATE_NAMES, THETA, THETA_DOT
from twr.symbolic import LAW_FIELDS

__all__ = ["ROBOT_CHANNELS", "IMU_CHANNELS", "PARAMETER_TOLERANCES", "MODEL_PROBABILITY_FLOOR", "EstimatorConfig",
           "DelayFilter", "OffsetFreeEstimator"]

ROBOT_CHANNELS: tuple[int, ...] = (THETA, PHI, THETA_DOT, PHI_DOT, OMEGA)
"""What a robot measures, in state order: IMU tilt, wheel angle, IMU tilt rate, wheel speed, RW speed."""
IMU_CHANNELS: tuple[int, ...] = (THETA, THETA_DOT)
"""The channels that arrive late (the IMU's)."""


PARAMETER_TOLERANCES: dict[str, float] = {
    "m_P": 0.10, "I_P": 0.20, "c_P": 0.10, "m_W": 0.10, "I_W": 0.20, "r": 0.02,
    "k_drive": 0.10, "k_rw": 0.10, "b_drive": 0.30, "b_rw": 0.30,
    "C1": 0.30, "C2": 0.30, "A1": 0.30, "A2": 0.30,
}
"""What the designer knows of the model's parameters: relative half-widths of uniform tolerances.

Masses +-10 % (payload, battery), inertias +-20 % (computed, not measured), COM height +-10 %, wheel radius
+-2 % (tyre), torque constants +-10 % (datasheet), gear friction +-30 % (temperature, lubrication), the ice
law's coefficients +-30 % (the paper's curve is one fit): the tolerances of
:data:`study.robustness.spreads.DEFAULT_SPREADS` and their sources, as a designer would state them before
building the robot.  ``I_R`` (a machined disc) and ``g`` are taken as known.
"""


MODEL_PROBABILITY_FLOOR = 1e-4
"""Smallest probability of a delay hypothesis of the multiple-model filter (none locks out)."""


def _positive(owner: str, name: str, v: Any, n: int | None = None, *, zero: bool = False) -> Any:
    vals = (v,) if n is None else tuple(v)
    if n is not None and len(vals) != n:
        raise ValueError(f"{owner}.{name} must have {n} entries (one per state), got {len(vals)}")
    for x in vals:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or x < 0 or (
                x == 0 and not zero):
            raise ValueError(f"{owner}.{name} must be finite and {'>=' if zero else '>'} 0, got {v!r}")
    return v if n is None else tuple(float(x) for x in vals)


@dataclass(frozen=True)
class EstimatorConfig:
    """What the estimator assumes (SI units; state order ``x, theta, phi, x_dot, theta_dot, phi_dot, omega``).

    Parameters
    ----------
    imu_delay
        The IMU delay of tilt and tilt rate in control periods: one assumed value (Sec. 5's datasheet: 1 at
        50 Hz), or several candidates (a tuple; the default ``(0, 1)``: none to one 50 Hz period, the range
        of the campaign's spread): one filter per candidate, weighted by their likelihood
        (:class:`OffsetFreeEstimator`), so that the delay is identified rather than assumed.
    offset
        Estimate the tilt offset (``False``: a delay-compensating filter only, for the ablation).
    measured
        The channels read (default :data:`ROBOT_CHANNELS`; ``x`` and ``x_dot`` only for a comparison with
        an ideal ground-speed sensor).
    process_std
        Model error of each state per period: small on the angles (they integrate the rates), larger on the
        rates, largest on the RW and wheel speeds (gear friction and the traction law are the least known
        parts of the model, +-30 % in the campaign's spreads).
    measurement_std
        White noise of each channel per sample (Sec. 5's sensor: 0.1 deg, 0.3 deg/s, 0.05 rad/s; a small
        floor on the encoder angle); only the measured channels' entries are used.
    initial_std
        Prior spread of the unmeasured states at the first sample (the robot is let go at rest).
    offset_std_deg
        Prior spread of the tilt offset: Sec. 5.1's COM offset (about 3 deg) and tilt error (1 deg)
        combined, ``sqrt(3^2 + 1^2)``.
    offset_walk_deg_per_sqrt_s
        Random-walk density of the offset (the IMU's drift is 0.01 deg/sqrt(s); the walk is larger, so that
        model error does not freeze it).
    parameter_tolerance
        Relative half-widths of the model parameters' uniform tolerances (default
        :data:`PARAMETER_TOLERANCES`); their effect on each period's prediction is process noise
        (:class:`OffsetFreeEstimator`).  Empty: the constant ``process_std`` only.
    """

    imu_delay: int | tuple[int, ...] = (0, 1)
    offset: bool = True
    measured: tuple[int, ...] = ROBOT_CHANNELS
    process_std: tuple[float, ...] = (1e-4, 1e-4, 1e-4, 2e-3, 2e-2, 2e-2, 5e-2)
    measurement_std: tuple[float, ...] = (1e-3, math.radians(0.1), 1e-3, 1e-3, math.radians(0.3), 0.05, 0.05)
    initial_std: tuple[float, ...] = (1e-3, math.radians(0.1), 1e-3, 0.05, math.radians(0.3), 0.05, 0.05)
    offset_std_deg: float = math.sqrt(10.0)
    offset_walk_deg_per_sqrt_s: float = 0.08
    parameter_tolerance: tuple[tuple[str, float], ...] = tuple(PARAMETER_TOLERANCES.items())

    def __post_init__(self) -> None:
        o = "EstimatorConfig"
        ds = self.imu_delay if isinstance(self.imu_delay, (tuple, list)) else (self.imu_delay,)
        if not ds or len(set(ds)) != len(ds) or any(
                isinstance(d, bool) or not isinstance(d, (int, np.integer)) or not 0 <= d <= 50 for d in ds):
            raise ValueError(f"{o}.imu_delay must be an integer number of control periods in [0, 50] or a tuple of "
                             f"distinct ones, got {self.imu_delay!r}")
        object.__setattr__(self, "imu_delay", int(ds[0]) if not isinstance(self.imu_delay, (tuple, list))
                           else tuple(int(d) for d in ds))
        if not isinstance(self.offset, bool):
            raise ValueError(f"{o}.offset must be True or False, got {self.offset!r}")
        m = tuple(self.measured)
        if not m or any(isinstance(j, bool) or not isinstance(j, (int, np.integer)) or not 0 <= j < N_STATES
                        for j in m) or len(set(m)) != len(m):
            raise ValueError(f"{o}.measured must be distinct state indices in [0, {N_STATES}), got {self.measured!r}")
        if self.offset and THETA not in m:
            raise ValueError(f"{o}: the tilt offset needs the tilt channel among the measured ones")
        object.__setattr__(self, "measured", tuple(sorted(int(j) for j in m)))
        for name in ("process_std", "initial_std"):
            object.__setattr__(self, name, _positive(o, name, getattr(self, name), N_STATES, zero=True))
        object.__setattr__(self, "measurement_std", _positive(o, "measurement_std", self.measurement_std, N_STATES))
        _positive(o, "offset_std_deg", self.offset_std_deg)
        _positive(o, "offset_walk_deg_per_sqrt_s", self.offset_walk_deg_per_sqrt_s, zero=True)
        tol = dict(self.parameter_tolerance)
        known = set(MODEL_FIELDS) | set(LAW_FIELDS)
        if len(tol) != len(self.parameter_tolerance) or not set(tol) <= known - {"com_offset"}:
            raise ValueError(f"{o}.parameter_tolerance must name distinct model parameters of "
                             f"{sorted(known - {'com_offset'})}, got {self.parameter_tolerance!r}")
        for k, v in tol.items():
            _positive(o, f"parameter_tolerance[{k!r}]", v, zero=True)

    @property
    def delays(self) -> tuple[int, ...]:
        """The candidate IMU delays (periods), one filter each."""
        return self.imu_delay if isinstance(self.imu_delay, tuple) else (self.imu_delay,)

    def as_dict(self) -> dict[str, Any]:
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["measured"] = [STATE_NAMES[j] for j in self.measured]
        return d


def _layout(cfg: EstimatorConfig, delay: int) -> tuple[dict[int, np.ndarray], int | None, int]:
    """The delay lines of the measured IMU channels (``delay`` periods each), the offset's index, the size."""
    lines: dict[int, np.ndarray] = {}
    start = N_STATES
    for j in cfg.measured:
        if j in IMU_CHANNELS and delay > 0:
            lines[j] = np.arange(start, start + delay)
            start += delay
    i_offset = start if cfg.offset else None
    return lines, i_offset, start + (1 if cfg.offset else 0)


_PREDICT: dict[tuple[Any, ...], ca.Function] = {}


def _predict_function(ocp: OCP, C: np.ndarray, shift: np.ndarray, compile: bool) -> ca.Function:
    """One period of the filter as one CasADi function (natively compiled; once per problem and layout).

    ``(xa, P, u, model, par_std, q, r) -> (prior, L, P_next, S)``: the mean through the problem's interval map
    ``F`` (``prior``), the covariance through its Jacobian (CasADi AD) plus ``diag(q)`` and the parameters'
    spread ``(dF/dmodel diag(par_std))(...)'``, the innovation covariance ``S = C P^- C' + diag(r)``, the Kalman
    gain ``L = P^- C' S^-1`` and the covariance after the next correction (Joseph form), which does not
    depend on the measurement.
    """
    key = (id(ocp), C.tobytes(), shift.tobytes(), C.shape, compile)
    if key in _PREDICT:
        return _PREDICT[key]
    n, nu, nm = ocp.nx, ocp.nu, ocp.n_model
    na, ny = shift.shape[0], C.shape[0]
    xa, P = ca.SX.sym("xa", na), ca.SX.sym("P", na, na)
    u, m, ps = ca.SX.sym("u", nu), ca.SX.sym("model", nm), ca.SX.sym("par_std", nm)
    q, r = ca.SX.sym("q", na), ca.SX.sym("r", ny)
    z = xa[:n]
    f = ocp.step(z, u, m)
    A, Jm = ca.jacobian(f, z), ca.jacobian(f, m)
    S_ = ca.DM(shift)
    prior = ca.vertcat(f, ca.mtimes(S_[n:, :], xa))
    Aa = ca.SX(S_)
    Aa[:n, :n] = A
    G = ca.mtimes(Jm, ca.diag(ps))
    Pm = ca.mtimes([Aa, P, Aa.T]) + ca.diag(q)
    Pm[:n, :n] = Pm[:n, :n] + ca.mtimes(G, G.T)
    Cd = ca.DM(C)
    Rm = ca.diag(r)
    S = ca.mtimes([Cd, Pm, Cd.T]) + Rm
    L = ca.solve(S, ca.mtimes(Cd, Pm)).T
    IKC = ca.DM.eye(na) - ca.mtimes(L, Cd)
    Pn = ca.mtimes([IKC, Pm, IKC.T]) + ca.mtimes([L, Rm, L.T])
    fn = ca.Function(f"mpc_estimator_predict_{na}_{ny}", [xa, P, u, m, ps, q, r],
                     [prior, L, 0.5 * (Pn + Pn.T), 0.5 * (S + S.T)],
                     ["xa", "P", "u", "model", "par_std", "q", "r"], ["prior", "L", "P_next", "S"])
    if compile:
        from mpc.build import compiled_many

        fn = compiled_many([fn])[0]
    _PREDICT[key] = fn
    return fn


class DelayFilter:
    """One hypothesis of the IMU's delay: the extended Kalman filter of the module docstring.

    Parameters
    ----------
    ocp, config
        The NMPC's problem (its interval map is the model) and what the filter assumes.
    delay
        The IMU delay of this filter (control periods).
    compile
        Natively compile the prediction (:func:`mpc.build.compiled_many`; ``False``: the CasADi VM).

    Attributes
    ----------
    C
        ``y_measured = C xa`` (rows: the measured channels in state order).
    na
        The size of ``xa``.
    lines, i_offset
        The delay lines (indices into ``xa`` per delayed channel) and the offset's index.
    """

    def __init__(self, ocp: OCP, config: EstimatorConfig, delay: int, compile: bool = True) -> None:
        self.config, self.delay, n = config, int(delay), N_STATES
        self.n = n
        self.measured = np.array(config.measured)
        self.lines, self.i_offset, self.na = _layout(config, self.delay)
        C = np.zeros((len(config.measured), self.na))
        for row, j in enumerate(config.measured):
            C[row, self.lines[j][-1] if j in self.lines else j] = 1.0
            if j == THETA and self.i_offset is not None:
                C[row, self.i_offset] = 1.0
        self.C = C
        self.r = np.square(np.array(config.measurement_std)[self.measured])
        q = np.zeros(self.na)
        q[:n] = np.square(config.process_std)
        if self.i_offset is not None:
            q[self.i_offset] = math.radians(config.offset_walk_deg_per_sqrt_s) ** 2 * ocp.cfg.dt
        self.q = q
        shift = np.zeros((self.na, self.na))  # the delay lines and the offset in the augmented transition
        for j, idx in self.lines.items():
            shift[idx[0], j] = 1.0
            for a, b in zip(idx[1:], idx[:-1], strict=True):
                shift[a, b] = 1.0
        if self.i_offset is not None:
            shift[self.i_offset, self.i_offset] = 1.0
        self._fn = _predict_function(ocp, C, shift, compile)
        self._buf = buffered(self._fn)  # called on preallocated arrays: no DM conversions per period
        self.reset()

    def reset(self) -> None:
        """Forget the estimate."""
        self.xa: np.ndarray | None = None  # the estimate after the last correction
        self.P: np.ndarray | None = None  # its covariance (after predict: the one after the next correction)
        self._prior: np.ndarray | None = None  # the prediction for the next measurement
        self._gain: np.ndarray | None = None
        self._S: np.ndarray | None = None

    def start(self, y: np.ndarray) -> None:
        """The estimate and covariance at the first measurement (the sensor holds ``y(0)`` in its delay lines).

        Measured channels start at their measurement, the others at zero (the robot is let go at rest);
        the errors are a linear map of independent unknowns (per state its noise or prior, and the offset).
        """
        cfg, n = self.config, self.n
        xa = np.zeros(self.na)
        xa[self.measured] = y[self.measured]
        for j, idx in self.lines.items():
            xa[idx] = y[j]
        G = np.zeros((self.na, n + 1))
        sd = np.where(np.isin(np.arange(n), self.measured), cfg.measurement_std, cfg.initial_std)
        for j in range(n):
            G[j, j] = sd[j]
            if j in self.lines:
                G[self.lines[j], j] = sd[j]
        if self.i_offset is not None:
            so = math.radians(cfg.offset_std_deg)
            G[self.i_offset, n] = so
            G[THETA, n] = -so  # theta' = y_theta - o
            if THETA in self.lines:
                G[self.lines[THETA], n] = -so
        self.xa, self.P, self._prior = xa, G @ G.T, None

    @property
    def started(self) -> bool:
        return self.xa is not None

    @property
    def prior(self) -> np.ndarray | None:
        """The prediction of ``xa`` for the next measurement (after :meth:`predict`)."""
        return self._prior

    @property
    def finite(self) -> bool:
        """Whether the prediction is in the model's domain (after :meth:`predict`): it and its covariance finite,
        the predicted tilts (now and in the delay lines) within 90 deg of upright (beyond, the body would lie on
        the ground, which the model does not describe)."""
        prior, P, S = self._prior, self.P, self._S
        if prior is None or P is None or S is None:
            return False
        if not (np.all(np.isfinite(prior)) and np.all(np.isfinite(P)) and np.all(np.isfinite(S))):
            return False
        tilts = [prior[THETA], *(prior[self.lines[THETA]] if THETA in self.lines else ())]
        return bool(np.all(np.abs(tilts) < 0.5 * math.pi))

    @property
    def gain(self) -> np.ndarray | None:
        """The Kalman gain of the next correction (after :meth:`predict`)."""
        return self._gain

    def innovation(self, y: np.ndarray) -> np.ndarray:
        """``y_measured - C prior`` (after :meth:`predict`)."""
        assert self._prior is not None
        return y[self.measured] - self.C @ self._prior

    def log_likelihood(self, nu: np.ndarray) -> float:
        """Gaussian log-density of the innovation ``nu`` (up to the constant shared by every hypothesis)."""
        assert self._S is not None
        _, logdet = np.linalg.slogdet(self._S)
        return float(-0.5 * (nu @ np.linalg.solve(self._S, nu) + logdet))

    def correct(self, nu: np.ndarray) -> np.ndarray:
        """The measurement update with innovation ``nu``; returns ``xa``."""
        assert self._prior is not None and self._gain is not None
        self.xa = self._prior + self._gain @ nu
        self._prior = None
        return self.xa

    def predict(self, u: np.ndarray, model: np.ndarray, par_std: np.ndarray) -> None:
        """One period ahead with the applied input ``u``; the gain and covariance of the next correction."""
        assert self.xa is not None and self.P is not None
        args, res = self._buf.args, self._buf.res
        for a, v in zip(args, (self.xa, self.P, u, model, par_std, self.q, self.r), strict=True):
            a[...] = np.reshape(v, a.shape, order="F")
        self._buf()
        self._prior = res[0][:, 0].copy()
        self._gain, self.P, self._S = res[1].copy(), res[2].copy(), res[3].copy()


class OffsetFreeEstimator:
    """The NMPC's estimator: one :class:`DelayFilter` per candidate IMU delay, weighted by their likelihood.

    With one candidate (``EstimatorConfig.imu_delay`` an integer) it is that filter.  With several (a tuple)
    it is a multiple-model filter (Magill's bank): each filter runs on every sample, each sample's innovation
    likelihood updates the probability of its delay (Bayes' rule, with a floor so that no hypothesis locks
    out), and the estimate fed back is the probability-weighted mean.  The delay is then identified from the
    data (on time, the encoders see a current step at once and the gyro a period later if the IMU is late),
    not assumed.

    ``correct(y) -> z_hat`` at the measurement (matrix-vector products only), ``predict(u)`` after the
    command (the compiled filter functions).

    Parameters
    ----------
    ocp
        The NMPC's problem: its interval map :attr:`~mpc.problem.OCP.step` is the prediction model.
    model
        The values of the problem's model parameters (:meth:`mpc.problem.OCP.model_vector`).
    limits
        The current limits ``(2,)``: the applied input is the command clipped to them.
    config
        What the filter assumes (:class:`EstimatorConfig`).
    compile
        Natively compile the filters' predictions.
    """

    def __init__(self, ocp: OCP, model: np.ndarray, limits: np.ndarray, config: EstimatorConfig | None = None,
                 *, compile: bool = True) -> None:
        self.config = cfg = config or EstimatorConfig()
        self.ocp = ocp
        self.limits = np.asarray(limits, dtype=float).ravel()
        if self.limits.shape != (ocp.nu,) or not np.all(self.limits > 0):
            raise ValueError(f"limits must be {ocp.nu} positive currents, got {limits!r}")
        self.n = N_STATES
        self.measured = np.array(cfg.measured)
        self.filters = [DelayFilter(ocp, cfg, d, compile) for d in cfg.delays]
        names = MODEL_FIELDS + tuple(ocp.law_fields)
        tol = dict(cfg.parameter_tolerance)
        self._rel_std = np.array([tol.get(k, 0.0) / math.sqrt(3.0) for k in names])  # uniform +-h: h / sqrt(3)
        self.set_model(model)
        self.reset()

    def set_model(self, model: np.ndarray) -> None:
        """Predict with the model parameters ``model`` (:meth:`mpc.problem.OCP.model_vector`) from now on."""
        m = np.asarray(model, dtype=float).ravel()
        if m.shape != (self.ocp.n_model,) or not np.all(np.isfinite(m)):
            raise ValueError(f"model must be the problem's {self.ocp.n_model} finite model parameters, got {m.shape}")
        self.model = m
        self._par_std = self._rel_std * np.abs(m)

    def reset(self) -> None:
        """Forget the estimate: the next :meth:`correct` starts from its measurement."""
        for f in self.filters:
            f.reset()
        self.weights = np.full(len(self.filters), 1.0 / len(self.filters))
        self.restarts = 0
        """Filters restarted from a measurement in this run because their prediction was not finite."""
        self._z: np.ndarray | None = None
        self._offset = 0.0

    @property
    def delays(self) -> tuple[int, ...]:
        """The candidate IMU delays, one filter each (periods)."""
        return tuple(f.delay for f in self.filters)

    @property
    def parameter_std(self) -> np.ndarray:
        """Standard deviation of each model parameter (absolute, in the model vector's order): the
        tolerances of :attr:`EstimatorConfig.parameter_tolerance` at the model's values."""
        return self._par_std.copy()

    @property
    def offset(self) -> float:
        """The estimated tilt offset (rad; 0 before the first measurement or without an offset state)."""
        return self._offset

    @property
    def state(self) -> np.ndarray | None:
        """The current-time plant estimate (7,), tilt from the balance point (``None`` before a measurement)."""
        return None if self._z is None else self._z.copy()

    @property
    def delay_estimate(self) -> float:
        """The probability-weighted IMU delay (periods)."""
        return float(self.weights @ np.array(self.delays, dtype=float))

    def _mix(self, vectors: list[np.ndarray]) -> np.ndarray:
        return sum((w * v for w, v in zip(self.weights, vectors, strict=True)), np.zeros(self.n))

    def correct(self, y: np.ndarray) -> np.ndarray:
        """The measurement update: the current-time state (7,), tilt from the balance point.

        ``y`` is the sampled measurement in state order (7,); only the measured channels are read.
        """
        y = np.asarray(y, dtype=float).ravel()
        if y.shape != (self.n,) or not np.all(np.isfinite(y[self.measured])):
            raise ValueError(f"the measurement must be {self.n} numbers, finite on the measured channels; got {y}")
        if not self.filters[0].started:
            for f in self.filters:
                f.start(y)
        elif self.filters[0].prior is None:
            raise RuntimeError("correct() again without predict(): the filter needs the applied input in between")
        else:
            # a filter whose prediction left the model's domain (DelayFilter.finite: a body tumbling past
            # 90 deg, far outside what the plant can do) starts again from this measurement, keeping its weight
            lost = [not f.finite for f in self.filters]
            kept = [f for f, bad in zip(self.filters, lost, strict=True) if not bad]
            nus = [f.innovation(y) for f in kept]
            if len(kept) > 1:  # Bayes' rule among the filters that predicted, their total probability kept
                ll = np.array([f.log_likelihood(nu) for f, nu in zip(kept, nus, strict=True)])
                idx = [i for i, bad in enumerate(lost) if not bad]
                w = self.weights.copy()
                post = w[idx] * np.exp(ll - ll.max())
                w[idx] = w[idx].sum() * post / post.sum()
                w = np.maximum(w, MODEL_PROBABILITY_FLOOR)
                self.weights = w / w.sum()
            for f, nu in zip(kept, nus, strict=True):
                f.correct(nu)
            for f, bad in zip(self.filters, lost, strict=True):
                if bad:
                    f.start(y)
                    self.restarts += 1
        xs = [f.xa for f in self.filters]
        self._z = self._mix([x[: self.n] for x in xs])  # type: ignore[index]
        self._offset = float(sum(w * (x[f.i_offset] if f.i_offset is not None else 0.0)  # type: ignore[index]
                                 for w, x, f in zip(self.weights, xs, self.filters, strict=True)))
        return self._z.copy()

    def predict(self, u: np.ndarray) -> None:
        """After the command ``u``: every filter's prediction one period ahead with the applied (clipped) input,
        its covariance and the gain of the next measurement."""
        if not self.filters[0].started:
            raise RuntimeError("predict() before the first correct(): there is no estimate to propagate")
        u = np.clip(np.asarray(u, dtype=float).ravel(), -self.limits, self.limits)
        for f in self.filters:
            f.predict(u, self.model, self._par_std)

    def info(self) -> dict[str, float]:
        """The estimated tilt offset (rad), the filters restarted so far, and with several delay hypotheses the
        weighted delay (periods)."""
        out = {"offset_hat": self.offset, "estimator_restarts": float(self.restarts)}
        if len(self.filters) > 1:
            out["imu_delay_hat"] = self.delay_estimate
        return out
