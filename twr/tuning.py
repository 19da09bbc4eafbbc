"""Reproducible tuning of the LQR weights for the shortest tilt settling time, within physical validity.

The paper's weights were "tuned to provide the shortest tilt angle settling
time" (Sec. 3.1).  Here that is an optimisation over the logarithms of the
diagonal LQR weights, solved by SciPy's seeded differential evolution, each
candidate scored by closed-loop simulations from 10 deg on the controller's
tuning surfaces (:data:`TUNING_SURFACES`), each run checked against the
reading's physical limits (:mod:`twr.validity`: the wheels stay on the ground,
the no-slip floor supplies the friction the rolling constraint needs, the
wheels turn below the drive's no-load speed).

**Performance of a run** (``T`` = simulated duration, ``theta_0`` = initial
tilt, ``theta_f`` = the fall angle, ``dt`` = the control period)::

    P = t_s (2 % band)                            if the tilt settles,
    P = (T + tau) + T |theta(T)| / theta_f        if upright but not settled by T,
    P = 2 (T + tau) + (T - t_fall)                if the robot falls,

plus a tie-breaker ``0.01 * sum_k min(|theta_k|, theta_f) / |theta_0| dt``
that orders candidates with equal settling times; ``tau = 0.01 (T + dt)
theta_f / |theta_0|`` bounds it (0.45 s here).  A settled run scores in
``[0, T + tau)``, an upright one in ``[T + tau, 2 (T + tau))``, a fall in
``[2 (T + tau), 3 (T + tau))``, so any recovery beats any unsettled run, which
beats any fall, tie-breaker included, and a later fall beats an earlier one:
the search makes progress even where no weight set recovers.  (The earlier
score, ``T + 10 |theta(T)| / |theta_0|`` for an unsettled run and
``2 T + (T - t_fall)`` for a fall, could rank an upright run at 40 deg below
a fall and let the tie-breaker cross outcomes; the offsets order the outcomes
and bound the performance.)  The performance of a run is below
:attr:`TuningProblem.run_bound` ``= 3 (T + tau)``, so that of a design (the
sum over its ``n`` surfaces) is below ``B = n x run_bound``
(:attr:`TuningProblem.valid_bound`).

**Validity: a penalty with a feasibility-first order.**  Each run's
:attr:`~twr.simulate.SimResult.validity` is read, and its relative excess over
the limits computed (:func:`violation_excess`: the normal force below a
fraction ``m`` of the weight ``m_T g``, the friction utilisation above
``(1 - m) mu_max`` on no-slip ground, the wheel speed above ``(1 - m)`` times
the no-load speed, each relative, summed), once with ``m = 0`` (``e``, the
physical limits) and once with the safety margin ``m`` of
:attr:`TuningProblem.margin` (``e_m >= e``).  With ``s(x) = x / (1 + x)``
(increasing, below 1) and ``n`` surfaces, a run adds to its performance

- ``(n + 1) B (1 + s(e))`` if it is physically invalid (``physically_valid``
  false: the wheels leave the ground, the floor would have to supply more
  friction than it has, or a wheel outruns its motor);
- ``B s(e_m)`` if it is valid but within the margin of a limit;
- nothing if it is valid with the margin.

So

- every valid design costs less than ``B + n B = (n + 1) B`` and every design
  with an invalid run at least ``(n + 1) B``: **any valid design beats any
  invalid one**, whatever their settling times, falls included (a recovery
  that needs the wheels pulled onto the ground, more friction than the floor
  has or a wheel faster than the motor can turn is not a recovery of the
  modelled robot);
- among valid designs the margin is a soft preference: a run that keeps 5 %
  (the default) from every limit pays nothing, one that goes to the limit pays
  up to ``B s(m / (1 - m))``, about 5 % of ``B`` (seconds of settling time):
  Table 1 prints its values to one to three significant figures (``c_P`` =
  0.2 m, ``K_f`` = 1.4 N m s/rad), so a design valid only within a few per
  cent of a limit is valid for the printed numbers only, and a stored design's
  verdict is then also clear of rounding.  (The speed check is the no-load
  speed; the torque a voltage-limited drive has left falls to zero toward it,
  which the back-EMF option of the simulator models and the paper's
  current-demand model, scored here, does not);
- among invalid designs, fewer invalid runs are better, then smaller excesses:
  the search is led toward the valid region where it starts outside it (as
  under ``motor_side``, whose drive can lift the robot and whose no-load
  speed is 2 rad/s);
- a design whose LQR cannot be computed costs more than any other
  (:attr:`TuningProblem.failure_cost`).

**Bandwidth: a continuous design the loop implements.**  The paper designs
continuous-time LQRs and simulates them (in Simulink, far faster than the
robot's 50 Hz); this project runs them at 1 kHz.  Under a saturated current
demand the shortest settling time is approached by ever higher gains (bang-bang
control): searched without a limit, the tuned tilt weights of ``geared`` went
to 10^8-10^9 and the fastest closed-loop poles to 2,400 rad/s, beside the
1 kHz loop's Nyquist frequency of 3,142 rad/s, so the design then exploits the
project's sample rate rather than the paper's model (rk4 and CVODES no
longer agree on its runs, and most of the project's other uses of the designs
fail).  So the fastest pole of the continuous closed loop (the design model's
``A - B K``) must stay below ``omega_s / 20`` (:attr:`TuningProblem.pole_limit_rad_s`,
314 rad/s at 1 kHz): Franklin, Powell and Workman's rule (Digital Control of
Dynamic Systems, 3rd ed., Sec. 11.1) of sampling at least 20 times the
closed-loop bandwidth for a digital loop to follow its continuous design.  A
design beyond it is not simulated: it costs ``(2 n + 1) L + L s(e_pole)``,
``L = (n + 1) B`` and ``e_pole`` the relative excess of its fastest pole, more
than any design within the limit (valid or not: at most ``(2 n + 1) L``); a
design whose LQR cannot be computed costs ``(2 n + 2) L``.

A penalty rather than SciPy's ``constraints``: differential evolution's
constraint handling (Lampinen's rule: feasible beats infeasible, then less
infeasible beats more, then the objective) gives the same order, but evaluates
the constraint function separately from the objective, i.e. every run twice,
and in the calling process rather than through the ``workers`` map.  The
penalty orders candidates by the same rule in one simulation per run.

**The box.**  The paper gives no search range.  The weights are searched on
``log10 w in [-4, 10]`` (:data:`LOG10_BOUNDS`; the drive's ``r`` is fixed at
1: only ratios matter), and :func:`edge_weights` reports every tuned weight
within :attr:`TuningProblem.edge_tolerance_decades` of an edge, with the cost
one decade beyond it (``nox -s tune`` records both): an edge weight whose cost
falls beyond the box by more than a control period means the box, not the
objective, stopped the search there (``binding``), and is a finding, not a
design.  The box was ``[-3, 4]``, and that box decided the designs: every
tuned tilt weight sat at its upper edge, and moving it further lowered the
cost (under ``geared`` the reaction-wheel loop's frictionless settling time
fell from 0.94 to 0.20 s with its tilt weight 10^3 times larger, all runs
valid).  What limits the gains is now a stated property of the loop, the pole
limit above, not the box: the box is wide enough to hold every weight the pole
limit admits on the tilt (the tuned tilt weights lie at 10^6-10^7), and its
lower edge is far enough down that a weight there leaves its state effectively
unweighted (the cost is flat toward it).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from scipy.optimize import OptimizeResult, differential_evolution

from twr.interpretation import Interpretation
from twr.lqr import LQRWeights, design, get_controller_spec
from twr.metrics import settling_time
from twr.params import PlantParams
from twr.simulate import SimConfig, SimResult, simulate
from twr.state import initial_state
from twr.surfaces import get_surface
from twr.validity import Validity, ValidityLimits, limits_for

__all__ = [
    "TuningProblem",
    "TuningResult",
    "TUNING_SURFACES",
    "LOG10_BOUNDS",
    "RunScore",
    "Evaluation",
    "EdgeWeight",
    "tune",
    "objective",
    "evaluate",
    "run_performance",
    "violation_excess",
    "run_cost",
    "edge_weights",
    "Objective",
    "MapLike",
]

log = logging.getLogger(__name__)

LOG10_BOUNDS: tuple[float, float] = (-4.0, 10.0)
"""The search box of every ``log10`` weight (the module docstring says why it is this one)."""

TUNING_SURFACES: dict[str, tuple[str, ...]] = {
    # Sec. 3.1: "shortest tilt angle settling time on a no-slip surface".
    "baseline": ("no_slip",),
    # Sec. 3.2: "designed specifically for low-friction surfaces"; Sec. 4.3: tuned for
    # the frictionless surface.  Under the paper's readings of Table 1 (literal,
    # geared) no drive-only controller recovers from 10 deg on frictionless ground
    # (gear friction caps the drive's reaction impulse, see the report), which makes
    # a frictionless-only score flat in the weights.  So the score is summed over all
    # three surfaces: a fall on any of them dominates, and the surfaces where
    # recovery is possible decide.  The same rule serves every interpretation.
    "low_friction": ("frictionless", "ice", "no_slip"),
    # Sec. 3.3: "tuned in the same way as the low-friction controller".
    "reaction_wheel": ("frictionless", "ice", "no_slip"),
}


@dataclass(frozen=True)
class TuningProblem:
    """What is tuned and how it is scored.

    Parameters
    ----------
    controller
        A controller of :data:`twr.lqr.CONTROLLERS`.
    surfaces
        The surfaces it is scored on (one run from ``tilt_deg`` on each).
    limits
        What each run's validity is checked against; :meth:`for_interpretation`
        sets a reading's (:func:`twr.validity.limits_for`).  The default checks
        contact and the floor's friction but no motor speed (no back-EMF).
    tilt_deg
        Initial tilt of every run.
    sim
        Duration, rate and integrator of every run.
    log10_bounds
        The search box of every ``log10`` weight.
    seed, maxiter, popsize
        Differential evolution's seed, generations and population per dimension.
    updating
        SciPy's population update: ``"deferred"`` (the stored tuned weights)
        evaluates a whole generation at once, through a map (serial or the
        campaign engine: the same result for a seed on any number of workers);
        ``"immediate"`` evaluates one trial at a time (serial only, a different search).
    edge_tolerance_decades
        A tuned ``log10`` weight this close to an edge of the box is reported
        as at the edge (:func:`edge_weights`).
    margin
        The relative safety margin on each limit that the search prefers (a soft
        penalty within it; module docstring).
    bandwidth_ratio
        The sampling frequency ``omega_s = 2 pi x control rate`` over the fastest
        closed-loop pole a design may have (module docstring).
    """

    controller: str
    surfaces: tuple[str, ...]
    limits: ValidityLimits = field(default_factory=ValidityLimits)
    tilt_deg: float = 10.0
    sim: SimConfig = field(default_factory=SimConfig)
    log10_bounds: tuple[float, float] = LOG10_BOUNDS
    seed: int = 2010
    maxiter: int = 30
    popsize: int = 12
    updating: Literal["immediate", "deferred"] = "deferred"
    edge_tolerance_decades: float = 0.1
    margin: float = 0.05
    bandwidth_ratio: float = 20.0

    def __post_init__(self) -> None:
        get_controller_spec(self.controller)  # an unknown name lists the known ones
        if not self.surfaces:
            raise ValueError("TuningProblem.surfaces must name at least one surface")
        for name in self.surfaces:
            get_surface(name)
        if not isinstance(self.limits, ValidityLimits):
            raise ValueError(f"TuningProblem.limits must be a ValidityLimits, got {type(self.limits).__name__}")
        if not (math.isfinite(self.tilt_deg) and self.tilt_deg != 0.0 and abs(self.tilt_deg) < self.sim.fall_angle_deg):
            raise ValueError(f"TuningProblem.tilt_deg must be non-zero and below the fall angle "
                             f"{self.sim.fall_angle_deg:g} deg, got {self.tilt_deg!r}")
        lo, hi = self.log10_bounds
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"TuningProblem.log10_bounds must be finite with lower < upper, got {self.log10_bounds!r}")
        if self.updating not in ("immediate", "deferred"):
            raise ValueError(f"TuningProblem.updating must be 'immediate' or 'deferred', got {self.updating!r}")
        if not (math.isfinite(self.bandwidth_ratio) and self.bandwidth_ratio > 0):
            raise ValueError(f"TuningProblem.bandwidth_ratio must be > 0, got {self.bandwidth_ratio!r}")
        if not (math.isfinite(self.margin) and 0 <= self.margin < 1):
            raise ValueError(f"TuningProblem.margin must be in [0, 1), got {self.margin!r}")
        if not (math.isfinite(self.edge_tolerance_decades) and 0 <= self.edge_tolerance_decades < (hi - lo) / 2):
            raise ValueError(f"TuningProblem.edge_tolerance_decades must be in [0, half the box), "
                             f"got {self.edge_tolerance_decades!r}")

    @classmethod
    def for_interpretation(cls, controller: str, interpretation: Interpretation | str, **options: Any) -> TuningProblem:
        """The problem of ``controller`` on its :data:`TUNING_SURFACES` within the reading's limits."""
        return cls(controller, TUNING_SURFACES[controller], limits=limits_for(interpretation), **options)

    @property
    def n_q(self) -> int:
        return len(get_controller_spec(self.controller).state_names)

    @property
    def n_r(self) -> int:
        return len(get_controller_spec(self.controller).input_names)

    @property
    def dimension(self) -> int:
        return self.n_q + self.n_r - 1

    @property
    def weight_names(self) -> tuple[str, ...]:
        """The decision variables: ``q_<state>`` for each design state, ``r_<input>`` for each input but the drive's."""
        spec = get_controller_spec(self.controller)
        return tuple(f"q_{s}" for s in spec.state_names) + tuple(f"r_{u}" for u in spec.input_names[1:])

    def weights(self, v: np.ndarray) -> LQRWeights:
        """Decision vector -> weights.  ``r`` of the drive is fixed at 1 (only ratios matter)."""
        q = tuple(float(10.0**x) for x in v[: self.n_q])
        r = (1.0,) + tuple(float(10.0**x) for x in v[self.n_q :])
        return LQRWeights(q=q, r=r)

    def decision(self, weights: LQRWeights) -> np.ndarray:
        """Weights -> decision vector (the inverse of :meth:`weights`; the drive's ``r`` must be 1)."""
        if len(weights.q) != self.n_q or len(weights.r) != self.n_r or weights.r[0] != 1.0:
            raise ValueError(f"{self.controller} weights need {self.n_q} q, {self.n_r} r with r[0] = 1, got {weights}")
        return np.log10(np.array(weights.q + weights.r[1:], dtype=float))

    @property
    def tie_bound(self) -> float:
        """``tau``: the tie-breaker of a run is below it (module docstring)."""
        return 0.01 * (self.sim.duration_s + self.sim.dt) * self.sim.fall_angle_deg / abs(self.tilt_deg)

    @property
    def run_bound(self) -> float:
        """``3 (T + tau)``: a strict upper bound of :func:`run_performance` (module docstring)."""
        return 3.0 * (self.sim.duration_s + self.tie_bound)

    @property
    def valid_bound(self) -> float:
        """``B``: every valid design costs less, every invalid one at least this."""
        return len(self.surfaces) * self.run_bound

    @property
    def invalid_penalty(self) -> float:
        """``L = (n + 1) B``: what a physically invalid run adds at least (more than any valid design costs)."""
        return (len(self.surfaces) + 1) * self.valid_bound

    @property
    def pole_limit_rad_s(self) -> float:
        """``omega_s / bandwidth_ratio``: the fastest closed-loop pole a design may have (rad/s)."""
        return 2.0 * math.pi * self.sim.control_rate_hz / self.bandwidth_ratio

    @property
    def bandwidth_cost(self) -> float:
        """``(2 n + 1) L``: the cost of a design beyond the pole limit starts here, above any design within it."""
        return (2 * len(self.surfaces) + 1) * self.invalid_penalty

    @property
    def failure_cost(self) -> float:
        """``(2 n + 2) L``: the cost of a design whose LQR cannot be computed, above every other design's."""
        return (2 * len(self.surfaces) + 2) * self.invalid_penalty


@dataclass(frozen=True)
class RunScore:
    """One run of an evaluation: its surface, outcome, performance, validity, excesses and cost."""

    surface: str
    fell: bool
    t_fall_s: float | None
    settling_time_s: float | None
    performance: float
    validity: Validity
    excess: float
    margin_excess: float
    cost: float

    @property
    def within_margin(self) -> bool:
        """Valid, but within the safety margin of a limit."""
        return self.validity.physically_valid and self.margin_excess > 0

    def record(self) -> dict[str, Any]:
        """Plain data (JSON)."""
        return {
            "surface": self.surface,
            "fell": self.fell,
            "t_fall_s": self.t_fall_s,
            "settling_time_s": self.settling_time_s,
            "performance": self.performance,
            "physically_valid": self.validity.physically_valid,
            "excess": self.excess,
            "margin_excess": self.margin_excess,
            "within_margin": self.within_margin,
            "cost": self.cost,
            "validity": self.validity.record(),
        }


@dataclass(frozen=True)
class Evaluation:
    """A weight set scored: its cost, its runs (none beyond the pole limit or if the LQR failed), its fastest pole.

    ``fastest_pole_rad_s`` is the largest ``|pole|`` of the continuous design (NaN if the LQR failed).
    """

    weights: LQRWeights
    cost: float
    runs: tuple[RunScore, ...]
    fastest_pole_rad_s: float
    within_bandwidth: bool
    error: str | None = None

    @property
    def physically_valid(self) -> bool:
        """Simulated (designed, within the pole limit) and every run valid."""
        return self.error is None and self.within_bandwidth and all(r.validity.physically_valid for r in self.runs)


@dataclass(frozen=True)
class TuningResult:
    """The tuned weights, their cost and the number of evaluations (and the search's wall time, for logs only)."""

    problem: TuningProblem
    weights: LQRWeights
    cost: float
    evaluations: int
    wall_s: float


def run_performance(res: SimResult, problem: TuningProblem) -> tuple[float, float | None]:
    """The performance of one run (module docstring) and its settling time (``None`` if fallen or unsettled)."""
    T = problem.sim.duration_s
    tier = T + problem.tie_bound
    fall = problem.sim.fall_angle_deg
    th = np.minimum(np.abs(res.theta_deg), fall) / abs(problem.tilt_deg)
    tie = 0.01 * float(np.sum(th) * problem.sim.dt)
    if res.fell:
        return 2.0 * tier + (T - float(res.t_fall)) + tie, None
    ts = settling_time(res.t, res.theta_deg, 0.02 * abs(problem.tilt_deg))
    if ts is None:
        return tier + T * min(abs(float(res.theta_deg[-1])), fall) / fall + tie, None
    return ts + tie, ts


def violation_excess(v: Validity, limits: ValidityLimits, weight_N: float, ground: str | None,
                     margin: float = 0.0) -> float:
    """A run's relative excess over its limits tightened by ``margin`` (0: within them; module docstring).

    The sum of ``max(0, m - N_min / (m_T g))`` on ground, ``max(0, |F/N|_max / ((1 - m) mu_max) - 1)``
    on no-slip ground, and ``max(0, w_max / ((1 - m) w_0) - 1)`` where the reading has a no-load
    speed ``w_0``: the checks of :func:`twr.validity.validity`, read from the run's record.

    Parameters
    ----------
    v, limits
        The run's validity record and the limits it was checked against.
    weight_N
        The robot's weight ``m_T g`` (N), the scale of the normal force.
    ground
        The run's contact model (``SimResult.surface_model``): ``"no_slip"``, ``"slip"`` or ``"rig"``.
    margin
        ``m`` in ``[0, 1)``.
    """
    if not (math.isfinite(weight_N) and weight_N > 0):
        raise ValueError(f"violation_excess: weight_N must be > 0, got {weight_N!r}")
    if not (math.isfinite(margin) and 0 <= margin < 1):
        raise ValueError(f"violation_excess: margin must be in [0, 1), got {margin!r}")
    excess = 0.0
    if ground in ("no_slip", "slip"):
        excess += max(0.0, margin - v.min_normal_force_N / weight_N)
    if ground == "no_slip":
        excess += max(0.0, v.max_friction_utilisation / ((1.0 - margin) * limits.mu_max_floor) - 1.0)
    w0 = v.no_load_wheel_speed_rad_s
    if w0 is not None:
        excess += max(0.0, v.max_relative_wheel_speed_rad_s / ((1.0 - margin) * w0) - 1.0)
    return excess


def _s(x: float) -> float:
    return x / (1.0 + x)


def run_cost(res: SimResult, problem: TuningProblem, weight_N: float) -> RunScore:
    """One run scored: its performance plus the validity penalty of the module docstring.

    ``weight_N`` is the robot's weight ``m_T g``, the scale of the normal force.
    """
    perf, ts = run_performance(res, problem)
    v = res.validity
    e = violation_excess(v, problem.limits, weight_N, res.surface_model)
    e_m = violation_excess(v, problem.limits, weight_N, res.surface_model, problem.margin)
    if not v.physically_valid:
        cost = perf + problem.invalid_penalty * (1.0 + _s(e))
    elif e_m > 0:
        cost = perf + problem.valid_bound * _s(e_m)
    else:
        cost = perf
    return RunScore(res.surface, bool(res.fell), None if res.t_fall is None else float(res.t_fall), ts, perf, v,
                    e, e_m, cost)


def evaluate(p: PlantParams, problem: TuningProblem, weights: LQRWeights) -> Evaluation:
    """Design the LQR for ``weights``, check its fastest pole, run it on every tuning surface and score it.

    The module docstring gives the cost; a design beyond the pole limit is not simulated.
    """
    try:
        lqr = design(problem.controller, p, weights)
    except Exception as exc:  # noqa: BLE001 - a Riccati failure for extreme weights: the worst score
        return Evaluation(weights, problem.failure_cost, (), math.nan, False, error=f"{type(exc).__name__}: {exc}")
    pole = float(np.max(np.abs(lqr.poles)))
    if pole > problem.pole_limit_rad_s:
        cost = problem.bandwidth_cost + problem.invalid_penalty * _s(pole / problem.pole_limit_rad_s - 1.0)
        return Evaluation(weights, cost, (), pole, False)
    ctrl = lqr.feedback()
    runs = []
    for name in problem.surfaces:
        res = simulate(p, get_surface(name), ctrl, initial_state(problem.tilt_deg), problem.sim, limits=problem.limits)
        runs.append(run_cost(res, problem, p.m_T * p.g))
    return Evaluation(weights, float(sum(r.cost for r in runs)), tuple(runs), pole, True)


def objective(p: PlantParams, problem: TuningProblem, weights: LQRWeights) -> float:
    """The tuning cost of one weight set (:func:`evaluate`'s cost)."""
    return evaluate(p, problem, weights).cost


@dataclass(frozen=True)
class Objective:
    """The tuning cost of a decision vector (picklable, so a map can send it to other processes)."""

    p: PlantParams
    problem: TuningProblem

    def __call__(self, v: np.ndarray) -> float:
        return objective(self.p, self.problem, self.problem.weights(np.asarray(v)))


@dataclass(frozen=True)
class EdgeWeight:
    """A tuned weight at an edge of the box, and the cost with it one decade beyond that edge (others kept).

    ``resolution`` is the smallest cost difference that counts: one control period,
    the resolution of a settling time (smaller differences come from the tie-breaker).
    """

    name: str
    edge: Literal["lower", "upper"]
    value: float
    log10: float
    cost: float
    cost_beyond: float
    resolution: float

    @property
    def binding(self) -> bool:
        """The cost falls by more than ``resolution`` beyond the edge: the box, not the objective, stopped it."""
        return bool(self.cost - self.cost_beyond > self.resolution)

    def record(self) -> dict[str, Any]:
        """Plain data (JSON)."""
        return {"name": self.name, "edge": self.edge, "value": self.value, "log10": self.log10,
                "cost_beyond_edge": None if math.isnan(self.cost_beyond) else self.cost_beyond,
                "binding": self.binding}


def edge_weights(problem: TuningProblem, x: np.ndarray, cost: float,
                 score: Callable[[np.ndarray], float] | None = None,
                 map: MapLike = map) -> list[EdgeWeight]:  # noqa: A002
    """The weights of the decision vector ``x`` (cost ``cost``) within the edge tolerance of the box.

    Parameters
    ----------
    problem
        What was tuned (box, edge tolerance, weight names).
    x, cost
        The tuned decision vector (``log10`` weights) and its cost.
    score
        A decision vector's cost (e.g. an :class:`Objective`), evaluated for each edge
        weight with that weight one decade beyond its edge; ``None``: not probed
        (``cost_beyond`` is NaN, never ``binding``).
    map
        How the probes are evaluated (the campaign engine, or the built-in ``map``).
    """
    x = np.asarray(x, dtype=float)
    if x.shape != (problem.dimension,):
        raise ValueError(f"edge_weights: {problem.controller} has {problem.dimension} weights, got shape {x.shape}")
    lo, hi = problem.log10_bounds
    tol = problem.edge_tolerance_decades
    found: list[tuple[int, Literal["lower", "upper"]]] = []
    for i in range(problem.dimension):
        if x[i] <= lo + tol:
            found.append((i, "lower"))
        elif x[i] >= hi - tol:
            found.append((i, "upper"))
    probes = []
    for i, edge in found:
        y = x.copy()
        y[i] = lo - 1.0 if edge == "lower" else hi + 1.0
        probes.append(y)
    beyond = [float(c) for c in map(score, probes)] if score is not None else [float("nan")] * len(found)
    names = problem.weight_names
    return [EdgeWeight(names[i], edge, float(10.0 ** x[i]), float(x[i]), float(cost), b, problem.sim.dt)
            for (i, edge), b in zip(found, beyond, strict=True)]


MapLike = Callable[[Callable[[Any], Any], Iterable[Any]], Iterable[Any]]
"""``map(func, iterable)``: how SciPy's ``workers`` argument evaluates a population (e.g. a Dask engine)."""


def tune(p: PlantParams, problem: TuningProblem, map: MapLike | None = None) -> TuningResult:  # noqa: A002
    """Minimise :func:`objective` over log-weights by seeded differential evolution.

    Parameters
    ----------
    p, problem
        The plant and what is tuned (the reading's limits in ``problem.limits``).
    map
        A map-like callable that evaluates each generation's population
        (:class:`study.campaign.Engine` runs it on a Dask cluster).  It needs
        ``problem.updating == "deferred"``; the result is the same as with
        ``map=None`` (SciPy's serial evaluation of each generation) for the same
        seed, since the evaluations are pure.  With ``"immediate"`` updating
        the search is serial and a different one.
    """
    if map is not None and problem.updating != "deferred":
        raise ValueError("a parallel map evaluates whole generations: use TuningProblem(updating='deferred') "
                         "('immediate' evaluates one trial at a time, serially)")
    count = 0
    start = time.perf_counter()
    fn = Objective(p, problem)

    def cost(v: np.ndarray) -> float:
        nonlocal count
        count += 1
        return fn(v)

    def counted_map(func: Callable[[Any], Any], items: Iterable[Any]) -> list[Any]:
        nonlocal count
        items = list(items)
        count += len(items)
        return list(map(func, items))  # type: ignore[misc]

    lo, hi = problem.log10_bounds
    generation = 0

    def progress(intermediate_result: OptimizeResult) -> None:
        nonlocal generation
        generation += 1
        log.info("%s on %s: generation %d, best J = %.4f after %d evaluations", problem.controller,
                 "+".join(problem.surfaces), generation, intermediate_result.fun, count)

    out = differential_evolution(
        fn if map is not None else cost,
        bounds=[(lo, hi)] * problem.dimension,
        seed=problem.seed,
        maxiter=problem.maxiter,
        popsize=problem.popsize,
        tol=0.0,
        atol=0.0,
        polish=False,
        updating=problem.updating,
        init="sobol",
        callback=progress,
        workers=counted_map if map is not None else 1,
    )
    w = problem.weights(out.x)
    return TuningResult(problem, w, float(out.fun), count, time.perf_counter() - start)
