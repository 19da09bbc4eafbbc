r"""The any-input recoverability frontier by optimal control (CasADi + IPOPT).

For a plant, a surface and a set of actuators, the *frontier* is the largest
initial tilt ``theta_0`` from which some admissible input brings the robot to an
upright equilibrium.  It is the optimum of::

    max   theta_0
    s.t.  r_0 = (theta_0, x_dot_0, theta_dot_0, phi_dot_0, omega_0)   the case's start (default: from rest)
          r_{k+1} = F(r_k, u_k, f_k)   k = 0 .. N-1                 multiple shooting
          |u_k| <= i_max                                            current limits (Table 1)
          |theta_k| <= 45 deg                                       the simulator's fall threshold
          0 <= theta_0 <= 44 deg                                    the search range of study.common.recovery
          theta_N = -beta, theta_dot_N = 0                          upright (COM above the axle), at rest in tilt
          T_M(r_N, u_T) = 0, T_R(r_N, u_T) = 0, |u_T| <= i_max     an equilibrium held by admissible currents
          v_r(r_N) = 0                                              (surfaces with traction) no slip force left
          and the case's physical constraints (:data:`CONSTRAINTS`) at every RK4 substep:
          lift_off     N >= 0                                       the wheels stay on the ground
          friction     |F| <= mu_max N                              (no-slip ground) Coulomb's limit of the floor
          wheel_speed  |phi_dot - theta_dot| <= w_0                 the drive's no-load speed

on the reduced state ``r = (theta, x_dot, theta_dot, phi_dot, omega)`` (``x``
and ``phi`` enter neither the dynamics nor the constraints), on slip ground
(ice, frictionless: Eqs. 7-10) or no-slip ground (Eqs. 5-6).  ``F`` is the
project's plant, :func:`twr.dynamics.closed_form_rhs` with
:func:`twr.motor.motor_torques` (so gear friction as in Eq. 3 on the speed that
:attr:`~twr.params.PlantParams.friction_speed` names) and the push force ``f_k``
of the case (:mod:`twr.disturbance`; zero for the frontier), integrated over each
interval with the currents held by fixed-step RK4.  ``beta`` is the plant's COM
offset (0 for the frontier).  Drive alone means the RW current is 0 throughout
(the RW stays mounted, its gear friction acts, as in the simulations of the
drive-only controllers).

**The physical constraints** (issue 20).  The paper's models are two-sided
(:mod:`twr.validity`): ``N`` may go negative, no-slip ground gives any friction,
and the drive is a current source at every speed.  A :class:`Case` names which
of :data:`CONSTRAINTS` hold (the names are those of the violations of
:mod:`twr.validity` they exclude); ``N`` and ``F`` are
:func:`twr.dynamics.contact_forces` of the same model, and the limits are a
:class:`twr.validity.ValidityLimits` (``mu_max``: :data:`twr.validity.MU_MAX_FLOOR`;
``w_0``: the reading's no-load speed, :func:`twr.validity.limits_for`).  They are
imposed at the start of every RK4 substep and at every interval's end, with the
interval's current (both sides of every current step), the wheel speed at every
substep's end: between these points (12.5 ms apart) a trajectory can exceed a
limit only by what it changes within a substep.  ``friction`` applies to no-slip
ground only: on slip ground the surface's own law bounds ``|F| / N`` (ice's peak
is 0.043).  A problem has the rows of the constraints it is built with
(``physical=True``: every one that applies; by default the wheel speed's only, which
are linear in the substeps' states and cost little), and a case switches them on
through their bounds, so the constrained and unconstrained frontiers come from one
NLP.  Every constraint only removes inputs, so a constrained frontier never exceeds
the unconstrained one (up to the solver's tolerance; a local optimum could break it,
which :mod:`tests.test_frontier` checks does not happen at its points), and a
relaxation's optimum that keeps every constraint is the constrained optimum
(:func:`solve_constrained`: the unconstrained optimum, then the wheel-speed rows, then
every row, each only where the one before breaks a constraint).  The
back-EMF's current window below the no-load speed
(:mod:`twr.rig.voltage_motor`) is not a constraint here: the limit is the one
:mod:`twr.validity` checks, the speed.

Interpretation choices (each with its reason):

- *Upright equilibrium as the end condition.*  At ``N`` every acceleration is
  zero with constant currents inside their limits (gear friction cancelled by
  current, no slip force), so the robot stays upright for ever without any
  further control effort growing.  For the drive alone this includes an idle RW
  at rest relative to the body (it would otherwise drag the body); its drag
  decays within ``I_R / b_rw`` = 0.07 s, short against the horizon.
- *A finite horizon* ``N dt`` (default 2.5 s, 25 times the unstable time
  constant ``1/lambda`` ~ 0.1 s; on ice, where traction limits how fast the
  robot can be stopped, 1.5 s lost up to 0.33 deg at large tilts, 2.5 s is
  within 0.01 deg of 4 s) and *piecewise-constant currents* (default
  50 ms, four RK4 steps each): both restrict the inputs, so the optimum is a lower bound on the
  continuous-time, infinite-horizon frontier that tends to it as ``dt -> 0``
  and ``N dt -> inf``; :mod:`tests.test_frontier` checks both effects are small.
- *Maximising* ``theta_0`` directly instead of bisecting on it: one NLP per
  point.  The NLP is non-convex, so IPOPT finds a local optimum; a bisection of
  feasibility problems at fixed ``theta_0`` cross-checks it (:func:`bisect_frontier`).
- *A push is known in advance* (:class:`Case` ``push_N``): the input may prepare
  for it.  The push force is held per RK4 substep at its mean over the substep
  (:func:`push_forces`, as the simulator holds it per control period), so its
  impulse is exact and its shape resolved to the substep.

Every plant number (and, on ice, the four coefficients of Eq. 2), the limits, the
start and the push forces are parameters of the NLP, so one problem per
``(surface, actuators, friction_speed, settings)`` serves every plant and case.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import math
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from functools import lru_cache
from pathlib import Path
from typing import Any, Literal, NamedTuple

import casadi as ca
import numpy as np

from twr.codegen import cache_dir, compiler_available
from twr.disturbance import Push, period_forces
from twr.dynamics import closed_form_rhs, contact_forces, relative_velocity
from twr.friction import PaperFriction
from twr.motor import motor_torques
from twr.params import PlantParams
from twr.surfaces import Surface, get_surface
from twr.symbolic import LAW_FIELDS, parametric_law, symbolic_plant, symbolic_surface, values
from twr.validity import ValidityLimits

__all__ = [
    "Actuators",
    "OCPSettings",
    "Case",
    "FrontierSolution",
    "FrontierOCP",
    "Intervals",
    "MODEL_FIELDS",
    "CONSTRAINTS",
    "TILT_CAP_DEG",
    "FALL_DEG",
    "applicable_constraints",
    "interval_functions",
    "model_vector",
    "push_forces",
    "mirrored",
    "linear_frontier_deg",
    "balance_jacobians",
    "frontier_ocp",
    "solve_frontier",
    "feasible_at",
    "bisect_frontier",
    "keeps",
    "solve_constrained",
    "feasible_constrained",
    "CONSTRAINT_TOL",
]

log = logging.getLogger(__name__)

Actuators = Literal["drive", "drive+rw"]

TILT_CAP_DEG = 44.0
"""Upper end of the search (as :func:`study.common.recovery.largest_recovered_tilt`'s ``max_deg``)."""

FALL_DEG = 45.0
"""The simulator's default fall threshold: the trajectory must stay within it."""

MODEL_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(PlantParams) if f.name != "friction_speed")
"""The :class:`PlantParams` fields passed to the NLP as parameters (every numeric field, the COM offset included)."""

CONSTRAINTS: tuple[str, ...] = ("lift_off", "friction", "wheel_speed")
"""The physical constraints a :class:`Case` can impose, named after the :mod:`twr.validity` violation each excludes:
``lift_off`` N >= 0; ``friction`` |F| <= mu_max N (no-slip ground); ``wheel_speed`` |phi_dot - theta_dot| <= w_0."""

NO_SPEED_LIMIT = 1e9
"""rad/s standing in for "no no-load speed" in the parameter vector (the row is switched off then)."""

_RED = (1, 3, 4, 5, 6)  # theta, x_dot, theta_dot, phi_dot, omega in twr.state's layout
TH, XD, THD, PHD, OM = range(5)
_I_COM = MODEL_FIELDS.index("com_offset")


def applicable_constraints(surface: str) -> tuple[str, ...]:
    """The constraints that mean something on ``surface``: all three on no-slip ground, no ``friction`` on slip ground.

    Raises
    ------
    ValueError
        For the rig (no wheel-ground contact) or an unknown surface.
    """
    model = get_surface(surface).model
    if model == "rig":
        raise ValueError("the frontier needs ground contact: the rig (Sec. 5) has none")
    return CONSTRAINTS if model == "no_slip" else ("lift_off", "wheel_speed")


@dataclass(frozen=True)
class OCPSettings:
    """Discretisation of the optimal control problem.

    Parameters
    ----------
    horizon_s
        Length of the horizon (s).
    interval_s
        Length of one shooting interval, over which the currents are held (s).
    substeps
        RK4 steps per interval.
    """

    horizon_s: float = 2.5
    interval_s: float = 0.05
    substeps: int = 4

    def __post_init__(self) -> None:
        if not (math.isfinite(self.horizon_s) and self.horizon_s > 0):
            raise ValueError(f"OCPSettings.horizon_s must be > 0, got {self.horizon_s!r}")
        if not (math.isfinite(self.interval_s) and 0 < self.interval_s <= self.horizon_s):
            raise ValueError(f"OCPSettings.interval_s must be in (0, horizon_s], got {self.interval_s!r}")
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ValueError(f"OCPSettings.substeps must be an integer >= 1, got {self.substeps!r}")

    @property
    def n_intervals(self) -> int:
        return int(round(self.horizon_s / self.interval_s))

    @property
    def substep_s(self) -> float:
        """Length of one RK4 step (s): the resolution of the path constraints and of a push."""
        return self.interval_s / self.substeps


def push_forces(pushes: Sequence[Push], settings: OCPSettings) -> tuple[float, ...]:
    """The pushes' force (N) held over each RK4 substep of the horizon: its mean there (the impulse is exact).

    :func:`twr.disturbance.period_forces` on the substeps (the simulator does the same on its control periods).
    """
    n = settings.n_intervals * settings.substeps
    return tuple(float(f) for f in period_forces(pushes, n, settings.substep_s))


@dataclass(frozen=True)
class Case:
    """One instance of the frontier NLP: the plant, its ground's law, the physical constraints, the start, a push.

    Parameters
    ----------
    plant
        The plant (every numeric field, the COM offset included, is a parameter of the NLP).
    law
        The ice law (Eq. 2) where the surface's law is a :class:`~twr.friction.PaperFriction`; ``None``: the
        surface's own (e.g. Sec. 2.3's ice).
    constraints
        Names from :data:`CONSTRAINTS` (any order; kept in that order).
    limits
        ``mu_max`` of the no-slip floor and the no-load wheel speed (needed for ``wheel_speed``).
    start
        ``(x_dot, theta_dot, phi_dot, omega)`` at the start (m/s, rad/s); the tilt is the NLP's ``theta_0``.
    push_N
        The push force (N) over each RK4 substep of the horizon (:func:`push_forces`); empty: no push.
    """

    plant: PlantParams
    law: PaperFriction | None = None
    constraints: tuple[str, ...] = ()
    limits: ValidityLimits = field(default_factory=ValidityLimits)
    start: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    push_N: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.plant, PlantParams):
            raise TypeError(f"Case.plant must be a PlantParams, got {type(self.plant).__name__}")
        names = tuple(self.constraints)
        unknown = [c for c in names if c not in CONSTRAINTS]
        if unknown:
            raise ValueError(f"unknown constraint(s) {unknown}; known: {list(CONSTRAINTS)}")
        if len(set(names)) != len(names):
            raise ValueError(f"Case.constraints names a constraint twice: {list(names)}")
        object.__setattr__(self, "constraints", tuple(c for c in CONSTRAINTS if c in names))
        if "wheel_speed" in names and self.limits.no_load_wheel_speed_rad_s is None:
            raise ValueError("the wheel_speed constraint needs limits.no_load_wheel_speed_rad_s (the drive's "
                             "no-load speed, e.g. twr.validity.limits_for(reading))")
        start = tuple(float(v) for v in self.start)
        if len(start) != 4 or not all(math.isfinite(v) for v in start):
            raise ValueError(
                f"Case.start must be 4 finite numbers (x_dot, theta_dot, phi_dot, omega), got {self.start!r}"
            )
        object.__setattr__(self, "start", start)
        push = tuple(float(v) for v in self.push_N)
        if not all(math.isfinite(v) for v in push):
            raise ValueError("Case.push_N must be finite")
        object.__setattr__(self, "push_N", push)

    def start_wheel_speed(self) -> float:
        """``phi_dot - theta_dot`` at the start (rad/s)."""
        return self.start[2] - self.start[1]


@dataclass(frozen=True)
class FrontierSolution:
    """One solved point: the largest tilt (deg) and the optimiser's trajectory."""

    max_tilt_deg: float
    success: bool
    status: str
    w: np.ndarray  # the decision vector (warm start for the next point)
    X: np.ndarray  # (N + 1, 5) reduced states
    U: np.ndarray  # (N, n_u) currents
    at_cap: bool


def _law_of(surface: Any, law: PaperFriction | None) -> PaperFriction | None:
    """The law whose coefficients enter the parameters (``None`` for a structural law)."""
    if not parametric_law(surface):
        if law is not None:
            raise ValueError(f"surface {surface.name!r} has no Eq. 2 law to set (got {law!r})")
        return None
    if law is not None and type(law) is not PaperFriction:
        raise TypeError(f"the law of surface {surface.name!r} must be a PaperFriction, got {type(law).__name__}")
    return surface.friction if law is None else law


def model_vector(p: PlantParams, surface: str = "frictionless", law: PaperFriction | None = None) -> np.ndarray:
    """The model parameters: :data:`MODEL_FIELDS` of ``p``, then the Eq. 2 coefficients on a surface that has them.

    ``law``: the coefficients to use (default: the surface's own law).
    """
    used = _law_of(get_surface(surface), law)
    m = values(p, MODEL_FIELDS)
    return m if used is None else np.concatenate([m, values(used, LAW_FIELDS)])


def _full(r: Any) -> Any:
    """Reduced state -> the 7-state layout of :mod:`twr.state` (``x = phi = 0``: they do not matter)."""
    return ca.vertcat(0, r[TH], 0, r[XD], r[THD], r[PHD], r[OM])


class Intervals(NamedTuple):
    """The functions of one shooting interval (see :func:`interval_functions`)."""

    step: ca.Function  # (r, u, model) -> r at the interval's end, no push
    interval: ca.Function  # (r, u, model, limits, f) -> (r at the end, path constraint rows)
    torques: ca.Function  # (r, u, model) -> (T_M, T_R)
    slip: ca.Function  # (r, model) -> v_r
    path_rows: tuple[str, ...]  # the constraint each path row belongs to


def _symbolic_model(surface: str, friction_speed: str) -> tuple[Any, Surface, ca.SX]:
    """The plant and surface whose numbers are one symbol ``model``: :data:`MODEL_FIELDS`, then the friction
    law's :data:`LAW_FIELDS` if the surface has a parametric law (one compiled function serves every plant)."""
    surf = get_surface(surface)
    psym, msym = symbolic_plant(MODEL_FIELDS, {"friction_speed": friction_speed})
    if not parametric_law(surf):
        return psym, surf, msym
    lsym = ca.SX.sym("law", len(LAW_FIELDS))
    return psym, symbolic_surface(surf, lsym), ca.vertcat(msym, lsym)


def interval_functions(
    surface: str,
    nu: int,
    friction_speed: str,
    interval_s: float,
    substeps: int,
    linear: tuple[np.ndarray, np.ndarray] | None = None,
    physical: bool = False,
    push: bool = False,
    rows: Sequence[str] | None = None,
) -> Intervals:
    """One interval (RK4, currents held), with its path constraints, the torques and the slip.

    ``nu = 1``: the drive alone (RW current 0).  ``model``: :func:`model_vector`'s
    layout; ``limits = (mu_max, w_0)``; ``f``: the push force over each substep
    (used with ``push``; without, the interval has no push term at all).
    ``physical``: the interval has the path rows below (without: none, and the
    interval is the plain model, as cheap as before the constraints existed);
    ``rows``: only the rows of these constraints (e.g. ``("wheel_speed",)``: linear
    in the substeps' states, they add little to the problem), in place of ``physical``.
    ``linear = (A, B)``: the linear model ``r_dot = A r + B u`` in place of the
    nonlinear one, without pushes or path constraints (torques and slip stay the
    nonlinear model's, which are linear in ``r`` and ``u`` anyway).

    Path rows (all >= 0 when satisfied), per interval: at each of the ``substeps + 1``
    points (substep starts, then the end; the interval's current throughout)
    ``N / (m_T g)`` (``lift_off``) and, on no-slip ground, ``(mu_max N -+ F) / (m_T g)``
    (``friction``); at each substep's end ``1 -+ (phi_dot - theta_dot) / w_0``
    (``wheel_speed``).
    """
    psym, surf, model = _symbolic_model(surface, friction_speed)
    r = ca.SX.sym("r", 5)
    u = ca.SX.sym("u", nu)
    lim = ca.SX.sym("limits", 2)
    fp = ca.SX.sym("f", substeps)
    u_rw = u[1] if nu == 2 else 0
    h = interval_s / substeps

    def torques_at(x: Any) -> tuple[Any, Any]:
        return motor_torques(psym, _full(x), u[0], u_rw)

    def rhs(x: Any, f_push: Any) -> Any:
        if linear is not None:
            A, B = linear
            return ca.DM(A) @ x + ca.DM(B[:, :nu]) @ u
        T_M, T_R = torques_at(x)
        return closed_form_rhs(psym, surf, _full(x), T_M, T_R, f_push)[list(_RED)]

    def rk4(x: Any, f_push: Any) -> Any:
        k1 = rhs(x, f_push)
        k2 = rhs(x + h / 2 * k1, f_push)
        k3 = rhs(x + h / 2 * k2, f_push)
        k4 = rhs(x + h * k3, f_push)
        return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    if linear is not None and (physical or push or rows):
        raise ValueError("the linear model has neither path constraints nor pushes")
    avail = applicable_constraints(surface) if physical else ()
    if rows is not None:
        unknown = [c for c in rows if c not in applicable_constraints(surface)]
        if unknown:
            raise ValueError(f"constraint rows {unknown} do not apply on {surface!r}")
        avail = tuple(c for c in CONSTRAINTS if c in rows)
    weight = psym.m_T * psym.g
    contact_rows: list[Any] = []
    speed_rows: list[Any] = []
    names: list[str] = []
    xs = [r]
    for j in range(substeps):
        xs.append(rk4(xs[-1], fp[j] if push else None))
    for j, x in enumerate(xs):
        f_here = fp[min(j, substeps - 1)] if push else None
        if "lift_off" in avail or "friction" in avail:
            T_M, T_R = torques_at(x)
            F, N, _ = contact_forces(psym, surf, _full(x), T_M, T_R, f_here)
            if "lift_off" in avail:
                contact_rows.append(N / weight)
                names.append("lift_off")
            if "friction" in avail:
                contact_rows += [(lim[0] * N - F) / weight, (lim[0] * N + F) / weight]
                names += ["friction", "friction"]
    for x in xs[1:]:
        if "wheel_speed" in avail:
            w = x[PHD] - x[THD]
            speed_rows += [1 - w / lim[1], 1 + w / lim[1]]
    names += ["wheel_speed"] * len(speed_rows)
    path = ca.vertcat(*contact_rows, *speed_rows) if names else ca.SX(0, 1)
    end = xs[-1]
    if names:  # the rows share the RK4 stages' subexpressions (CasADi's common-subexpression elimination)
        both = ca.cse(ca.vertcat(end, path))
        end, path = both[:5], both[5:]
    interval = ca.Function("frontier_interval", [r, u, model, lim, fp], [end, path])
    if push:
        x_plain = r
        for _ in range(substeps):
            x_plain = rk4(x_plain, None)
    else:
        x_plain = xs[-1]
    step = ca.Function("frontier_step", [r, u, model], [x_plain])
    torques = ca.Function("torques", [r, u, model], [ca.vertcat(*torques_at(r))])
    slip = ca.Function("slip", [r, model], [relative_velocity(psym, _full(r))])
    return Intervals(step, interval, torques, slip, tuple(names))


class FrontierOCP:
    """The NLP of the module docstring for one surface, actuator set and discretisation.

    Its parameter vector (:meth:`parameters`) is ``[model, mu_max, w_0, start (4), push (N x substeps)]``.
    """

    def __init__(
        self,
        surface: str,
        actuators: Actuators,
        friction_speed: str,
        settings: OCPSettings,
        linear: tuple[np.ndarray, np.ndarray] | None = None,
        compile_native: bool = True,
        physical: bool = False,
        pushes: bool = False,
        speed_rows: bool = True,
    ) -> None:
        if actuators not in ("drive", "drive+rw"):
            raise ValueError(f"actuators must be 'drive' or 'drive+rw', got {actuators!r}")
        self.surface = get_surface(surface)
        if linear is not None:
            rows: tuple[str, ...] = ()
        elif physical:
            rows = applicable_constraints(surface)
        else:
            rows = ("wheel_speed",) if speed_rows else ()
        self.available = rows
        self.pushes = pushes
        self.actuators, self.settings = actuators, settings
        nu = 2 if actuators == "drive+rw" else 1
        self.nu = nu
        fns = interval_functions(surface, nu, friction_speed, settings.interval_s, settings.substeps, linear,
                                 push=pushes, rows=None if linear is not None else rows)
        self.step = fns.step
        self.n_model = fns.step.size1_in(2)

        N, S = settings.n_intervals, settings.substeps
        self.N = N
        # The NLP in MX with the interval map called N times (map): building it takes milliseconds,
        # where inlining every interval into one SX graph took seconds per problem.
        mm = ca.MX.sym("model", self.n_model)
        lim = ca.MX.sym("limits", 2)
        start = ca.MX.sym("start", 4)
        push = ca.MX.sym("push", S * N)
        th0 = ca.MX.sym("theta0")
        X = ca.MX.sym("X", 5, N)  # r_1 .. r_N
        U = ca.MX.sym("U", nu, N)
        uT = ca.MX.sym("uT", nu)
        w = ca.vertcat(th0, ca.vec(X), ca.vec(U), uT)
        params = ca.vertcat(mm, lim, start, push)
        self.nw, self.n_params = w.numel(), params.numel()
        r0 = ca.vertcat(th0, start)
        prev = ca.horzcat(r0, X[:, : N - 1])
        ends, path = fns.interval.map(N)(
            prev, U, ca.repmat(mm, 1, N), ca.repmat(lim, 1, N), ca.reshape(push, S, N)
        )
        gaps = ends - X
        rN = X[:, N - 1]
        # upright: the COM above the axle (theta = -com_offset); both output torques zero (drive alone: T_R is the idle
        # RW's friction torque, with no current)
        term = [rN[TH] + mm[_I_COM], rN[THD], fns.torques(rN, uT, mm)]
        if self.surface.model == "slip" and self.surface.traction_slope > 0:
            term.append(fns.slip(rN, mm))
        gvec = ca.vertcat(ca.vec(gaps), *term, ca.vec(path))
        self.ng = gvec.numel()
        self.n_eq = self.ng - path.numel()
        self._path_kind = np.array(fns.path_rows * N, dtype=object)
        scale = 180.0 / math.pi
        self.nlp = {"x": w, "p": params, "f": -th0 * scale, "g": gvec}
        # every physical row, in the CasADi VM, for the margins of any solution (also of a problem without the rows)
        if linear is None:
            phys = fns if rows == applicable_constraints(surface) else interval_functions(
                surface, nu, friction_speed, settings.interval_s, settings.substeps, physical=True, push=pushes)
            _, rows = phys.interval.map(N)(prev, U, ca.repmat(mm, 1, N), ca.repmat(lim, 1, N), ca.reshape(push, S, N))
            self._rows = ca.Function("frontier_rows", [w, params], [ca.vec(rows)])
            self._row_kind = np.array(phys.path_rows * N, dtype=object)
            self._margin_names = applicable_constraints(surface)
        else:
            self._rows, self._row_kind, self._margin_names = None, np.zeros(0, dtype=object), ()
        self._tilt_rows = np.array([1 + 5 * k + TH for k in range(N)])
        self._u_rows = 1 + 5 * N + np.arange(nu * N)
        self._uT_rows = 1 + 5 * N + nu * N + np.arange(nu)
        self.solver, self._source = _solver(self.nlp, compile_native)
        # feasibility solves (bisection) stop earlier: near the frontier an infeasible problem otherwise runs
        # to the iteration limit; a feasible one converges in tens of iterations
        self.feasibility_solver = ca.nlpsol("frontier_feasibility", "ipopt", self._source,
                                            dict(IPOPT_OPTIONS, **{"ipopt.max_iter": FEASIBILITY_MAX_ITER}))

    def case(self, p: PlantParams | Case) -> Case:
        """``p`` as a :class:`Case` (a bare plant: from rest, no push, no constraint), checked against this problem."""
        c = p if isinstance(p, Case) else Case(p)
        missing = [n for n in c.constraints if n not in self.available]
        if missing:
            if not self.available or set(self.available) < set(applicable_constraints(self.surface.name)):
                why = (" (this problem has only the rows of its available constraints; physical=True builds "
                       "every row)")
            elif missing == ["friction"]:
                why = " (on slip ground the surface's own law bounds |F|/N)"
            else:
                why = ""
            raise ValueError(f"constraint(s) {missing} do not apply to this problem on {self.surface.name!r}; "
                             f"available: {list(self.available)}{why}")
        if c.push_N and not self.pushes and any(c.push_N):
            raise ValueError("Case.push_N is set but this problem was built without pushes (pushes=True)")
        if c.push_N and len(c.push_N) != self.N * self.settings.substeps:
            raise ValueError(f"Case.push_N has {len(c.push_N)} entries; this problem has "
                             f"{self.N * self.settings.substeps} substeps (twr.recoverability.push_forces)")
        return c

    def parameters(self, case: PlantParams | Case) -> np.ndarray:
        """The NLP's parameter vector for ``case``."""
        c = self.case(case)
        w0 = c.limits.no_load_wheel_speed_rad_s
        push = np.asarray(c.push_N, float) if c.push_N else np.zeros(self.N * self.settings.substeps)
        return np.concatenate([
            model_vector(c.plant, self.surface.name, c.law),
            [c.limits.mu_max_floor, NO_SPEED_LIMIT if w0 is None else w0],
            c.start,
            push,
        ])

    def g_bounds(self, constraints: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """Constraint bounds: the equalities, and the path rows of ``constraints`` >= 0 (the others free)."""
        lbg, ubg = np.zeros(self.ng), np.zeros(self.ng)
        on = np.isin(self._path_kind, list(constraints)) if len(self._path_kind) else np.zeros(0, bool)
        lbg[self.n_eq:] = np.where(on, 0.0, -np.inf)
        ubg[self.n_eq:] = np.inf
        return lbg, ubg

    def margins(self, w: np.ndarray, case: PlantParams | Case) -> dict[str, float]:
        """Smallest path row of each constraint of the surface at the decision vector ``w`` (0: active; < 0: violated).

        Computed whether or not the problem imposes them (so a solution of the problem without constraints can be
        checked against them).  The rows are normalised: ``N`` and the friction reserve by the weight ``m_T g``, the
        wheel speed by ``w_0`` (the case's limits; without a no-load speed the wheel-speed margin is about 1).
        """
        if self._rows is None:
            return {}
        c = self.case(case) if not isinstance(case, Case) else case
        g = np.asarray(self._rows(w, self.parameters(dataclasses.replace(c, constraints=())))).ravel()
        return {name: float(np.min(g[self._row_kind == name])) for name in self._margin_names}

    def bounds(self, p: PlantParams, theta0_deg: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Variable bounds: current limits, the fall threshold, and ``theta_0`` (fixed if given)."""
        lb, ub = np.full(self.nw, -np.inf), np.full(self.nw, np.inf)
        lb[0], ub[0] = 0.0, math.radians(TILT_CAP_DEG)
        if theta0_deg is not None:
            lb[0] = ub[0] = math.radians(theta0_deg)
        lb[self._tilt_rows], ub[self._tilt_rows] = -math.radians(FALL_DEG), math.radians(FALL_DEG)
        lim = np.array([p.i_max_drive, p.i_max_rw])[: self.nu]
        lb[self._u_rows], ub[self._u_rows] = -np.tile(lim, self.N), np.tile(lim, self.N)
        lb[self._uT_rows], ub[self._uT_rows] = -lim, lim
        return lb, ub

    def initial_guess(self, p: PlantParams, theta0_deg: float) -> np.ndarray:
        """A guess: the tilt decays linearly to zero, maximal current first, then none."""
        w = np.zeros(self.nw)
        w[0] = math.radians(theta0_deg)
        frac = 1.0 - np.arange(1, self.N + 1) / self.N
        w[self._tilt_rows] = w[0] * frac
        U = np.zeros((self.N, self.nu))
        U[: max(1, self.N // 6), 0] = math.copysign(p.i_max_drive, theta0_deg)
        if self.nu == 2:
            U[: max(1, self.N // 6), 1] = math.copysign(p.i_max_rw, theta0_deg)
        w[self._u_rows] = U.ravel()
        return w

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        X = np.vstack([[w[0], 0, 0, 0, 0], np.asarray(w[1 : 1 + 5 * self.N]).reshape(self.N, 5)])
        U = np.asarray(w[self._u_rows]).reshape(self.N, self.nu)
        return X, U


IPOPT_OPTIONS: dict[str, Any] = {
    "ipopt.print_level": 0,
    "print_time": False,
    "ipopt.sb": "yes",
    "ipopt.max_iter": 500,
    "ipopt.tol": 1e-8,
    "ipopt.acceptable_tol": 1e-6,
}
FEASIBILITY_MAX_ITER = 300
"""IPOPT iteration limit of a feasibility solve (a problem not solved within it counts as infeasible)."""
NATIVE_FLAGS: tuple[str, ...] = ("-O1",)
"""Compiler flags of the NLP's generated C (compiled once per machine, cached by source hash)."""


def _problem_key(nlp: dict[str, Any]) -> str:
    """Hash of the NLP itself (CasADi's serialisation of its objective and constraints), the flags and options."""
    graph = ca.Function("frontier_key", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]]).serialize()
    text = graph + " ".join(NATIVE_FLAGS) + repr(sorted(IPOPT_OPTIONS.items())) + ca.__version__
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _solver(nlp: dict[str, Any], compile_native: bool) -> tuple[ca.Function, Any]:
    """IPOPT on ``nlp``; its functions natively compiled when a C compiler exists.

    In the CasADi VM one solve takes 0.2-1 s, compiled 10-50 ms.  The library is
    cached on disk (:func:`twr.codegen.cache_dir`) under a hash of the NLP's
    serialised expression graph, so a warm machine neither generates nor
    compiles code (generating it alone takes 0.5 s per problem).
    """
    plain = ca.nlpsol("frontier", "ipopt", nlp, IPOPT_OPTIONS)
    cc = compiler_available()
    if not compile_native or cc is None:
        return plain, nlp
    target = cache_dir() / f"frontier_nlp_{_problem_key(nlp)}.so"
    if not target.exists():
        with tempfile.TemporaryDirectory() as tmp:
            cwd = os.getcwd()
            try:
                os.chdir(tmp)
                plain.generate_dependencies("frontier_nlp.c", {"with_header": False})
            finally:
                os.chdir(cwd)
            partial = Path(tmp, "lib.so")
            proc = subprocess.run(
                [cc, "-shared", "-fPIC", *NATIVE_FLAGS, "-o", str(partial), str(Path(tmp, "frontier_nlp.c")), "-lm"],
                capture_output=True,
                text=True,
            )
            if proc.returncode != 0:
                log.warning("compiling the frontier NLP failed (%s); using the CasADi VM", proc.stderr.strip()[:300])
                return plain, nlp
            tmp_target = target.with_suffix(f".{os.getpid()}.tmp")
            shutil.copyfile(partial, tmp_target)
            os.replace(tmp_target, target)  # atomic: concurrent processes never load half a library
    return ca.nlpsol("frontier", "ipopt", str(target), IPOPT_OPTIONS), str(target)


def mirrored(case: Case) -> Case:
    """The mirror image of ``case`` (tilt, rates, COM offset and push reversed): the model is symmetric under it.

    A case that starts leaning backwards is solved as its mirror image, whose tilt is positive
    (the maximisation searches ``theta_0 >= 0``).
    """
    return dataclasses.replace(
        case,
        plant=dataclasses.replace(case.plant, com_offset=-case.plant.com_offset),
        start=tuple(-v for v in case.start),
        push_N=tuple(-f for f in case.push_N),
    )


@lru_cache(maxsize=16)
def balance_jacobians(surface: str, friction_speed: str) -> ca.Function:
    """``model -> (A, B, E)``: the reduced model's Jacobians at the balance (``theta = -beta``, at rest, no current).

    CasADi's Jacobians of the plant the NLP integrates (:func:`twr.dynamics.closed_form_rhs` with
    :func:`twr.motor.motor_torques`), as :func:`twr.linearize.linearize` takes them of the same model, with the
    plant's numbers as an input (one function for every plant) and ``E`` the column of a push force.
    """
    psym, surf, model = _symbolic_model(surface, friction_speed)
    r, u, f = ca.SX.sym("r", 5), ca.SX.sym("u", 2), ca.SX.sym("f")
    z = _full(r)
    T_M, T_R = motor_torques(psym, z, u[0], u[1])
    rhs = closed_form_rhs(psym, surf, z, T_M, T_R, f)[list(_RED)]
    at = {"r": ca.vertcat(-psym.com_offset, 0, 0, 0, 0), "u": ca.DM.zeros(2), "f": 0}
    jac = [ca.substitute(ca.jacobian(rhs, v), ca.vertcat(r, u, f), ca.vertcat(at["r"], at["u"], at["f"]))
           for v in (r, u, f)]
    return ca.Function("balance_jacobians", [model], jac)


def linear_frontier_deg(case: PlantParams | Case, surface: str, actuators: Actuators,
                        settings: OCPSettings = OCPSettings()) -> float:
    r"""The largest initial tilt (deg) from which the model linearised at the balance can be brought back.

    The exact answer for the linear model (the cross-check and surrogate of the nonlinear frontier).  Linearised
    at the balance ``theta = -beta`` (at rest, no current), ``r_dot = A r + B u + E f`` has one unstable
    eigenvalue ``lambda`` with left eigenvector ``l``; the mode ``m = l r`` obeys
    ``m_dot = lambda m + l B u + l E f``, so the trajectory can stay bounded only if

        | m_0 + int_0^inf e^{-lambda s} l E f(s) ds | <= sum_j |l B_j| i_j / lambda,

    with ``m_0 = l_theta (theta_0 + beta) + l_rest . start`` (the case's start) and the push known in advance
    (held per substep as in the NLP: ``int e^{-lambda s} ds`` over each substep exactly).  The other modes are
    stable or marginal, so the condition is also sufficient (null controllability with bounded inputs).  The
    set of admissible ``theta_0`` is an interval; this returns its upper end (``inf`` without an unstable mode).
    Without start, push and COM offset it is :func:`study.reproduce_paper.frontier.linear_bound_deg`.
    """
    c = case if isinstance(case, Case) else Case(case)
    p = c.plant
    A, B, e = (np.asarray(m, float) for m in balance_jacobians(surface, p.friction_speed)(
        model_vector(p, surface, c.law)))
    ev, left = np.linalg.eig(A.T)
    k = int(np.argmax(ev.real))
    lam = float(ev[k].real)
    if lam <= 0:
        return math.inf
    ell = np.real(left[:, k])
    n = 2 if actuators == "drive+rw" else 1
    cap = float(np.sum(np.abs(ell @ B[:, :n]) * np.array([p.i_max_drive, p.i_max_rw])[:n])) / lam
    m_rest = float(ell[1:] @ np.asarray(c.start))
    if c.push_N and any(c.push_N):
        h = settings.substep_s
        t = np.arange(len(c.push_N)) * h
        weights = (np.exp(-lam * t) - np.exp(-lam * (t + h))) / lam
        m_rest += float(ell @ e.ravel()) * float(np.dot(weights, c.push_N))
    # |ell_theta (theta_0 + beta) + m_rest| <= cap: the upper end of the interval of theta_0
    hi = (cap - m_rest) / ell[0] if ell[0] > 0 else (-cap - m_rest) / ell[0]
    return math.degrees(hi - p.com_offset)


@lru_cache(maxsize=32)
def frontier_ocp(
    surface: str,
    actuators: Actuators,
    friction_speed: str = "relative",
    settings: OCPSettings = OCPSettings(),
    compile_native: bool = True,
    physical: bool = False,
    pushes: bool = False,
    speed_rows: bool = True,
) -> FrontierOCP:
    """The (cached) NLP for a surface, actuator set, friction-speed convention and discretisation.

    ``physical``: with the rows of every constraint of :data:`CONSTRAINTS` that applies (a :class:`Case`
    switches them on); otherwise with the ``wheel_speed`` rows only (``speed_rows``; they are linear in the
    substeps' states, so the problem costs about what the plain model's does) or none.  ``pushes``: with the push
    force as a parameter.
    """
    return FrontierOCP(surface, actuators, friction_speed, settings, compile_native=compile_native,
                       physical=physical, pushes=pushes, speed_rows=speed_rows)


def _solve(ocp: FrontierOCP, case: Case, w0: np.ndarray, theta0_deg: float | None) -> tuple[np.ndarray, bool, str]:
    lb, ub = ocp.bounds(case.plant, theta0_deg)
    lbg, ubg = ocp.g_bounds(case.constraints)
    if "wheel_speed" in case.constraints and abs(case.start_wheel_speed()) > case.limits.no_load_wheel_speed_rad_s:
        return np.clip(w0, lb, ub), False, "start_violates_wheel_speed"
    args: dict[str, Any] = dict(x0=np.clip(w0, lb, ub), p=ocp.parameters(case), lbx=lb, ubx=ub, lbg=lbg, ubg=ubg)
    solver = ocp.solver if theta0_deg is None else ocp.feasibility_solver
    sol = solver(**args)
    stats = solver.stats()
    w = np.asarray(sol["x"]).ravel()
    ok = bool(stats["success"]) or stats["return_status"] in ("Solved_To_Acceptable_Level",)
    return w, ok, str(stats["return_status"])


def solve_frontier(
    ocp: FrontierOCP, p: PlantParams | Case, w0: np.ndarray | None = None, guess_deg: float = 5.0
) -> FrontierSolution:
    """Maximise ``theta_0`` for plant or case ``p`` (from ``w0``, e.g. the neighbouring grid point's solution)."""
    case = ocp.case(p)
    tries = [w0] if w0 is not None else []
    tries += [ocp.initial_guess(case.plant, guess_deg), ocp.initial_guess(case.plant, 1.0)]
    best: FrontierSolution | None = None
    for start in tries:
        w, ok, status = _solve(ocp, case, start, None)
        if ok:
            X, U = ocp.unpack(w)
            th = math.degrees(w[0])
            sol = FrontierSolution(th, True, status, w, X, U, th >= TILT_CAP_DEG - 1e-6)
            if best is None or sol.max_tilt_deg > best.max_tilt_deg:
                best = sol
            break
    if best is None:
        X, U = ocp.unpack(w)
        return FrontierSolution(0.0, False, status, w, X, U, False)
    return best


CONSTRAINT_TOL = 1e-6
"""A normalised constraint row above ``-CONSTRAINT_TOL`` counts as kept (IPOPT's tolerance is 1e-8)."""


def keeps(ocp: FrontierOCP, w: np.ndarray, case: Case) -> bool:
    """Whether the decision vector ``w`` keeps every constraint of ``case`` (:meth:`FrontierOCP.margins`)."""
    m = ocp.margins(w, case)
    return all(m[c] >= -CONSTRAINT_TOL for c in case.constraints)


def _with_rows(ocp: FrontierOCP, case: Case) -> Case | None:
    """``case`` restricted to the constraints ``ocp`` has rows for (``None`` if none of them)."""
    inner = tuple(c for c in case.constraints if c in ocp.available)
    return dataclasses.replace(case, constraints=inner) if inner else None


def solve_constrained(
    ocp: FrontierOCP, physical: Callable[[], FrontierOCP], case: Case, relaxed: FrontierSolution
) -> FrontierSolution:
    """The frontier under ``case.constraints``, through relaxations: each solved only where the previous fails.

    Every constraint only removes inputs, so a relaxation's optimum that keeps all of ``case``'s constraints is
    the constrained optimum too.  In turn: ``relaxed`` (the optimum without constraints); ``ocp`` with the rows it
    has (e.g. the wheel speed's), warm-started from it; ``physical()`` (every row, built on demand), warm-started
    from the best of those.
    """
    if relaxed.success and keeps(ocp, relaxed.w, case):
        return relaxed
    best = relaxed
    inner = _with_rows(ocp, case)
    if inner is not None:
        sol = solve_frontier(ocp, inner, relaxed.w if relaxed.success else None)
        if sol.success and keeps(ocp, sol.w, case):
            return sol
        if sol.success:
            best = sol
    return solve_frontier(physical(), case, best.w if best.success else None)


def feasible_constrained(
    ocp: FrontierOCP, physical: Callable[[], FrontierOCP], case: Case, theta0_deg: float, w0: np.ndarray | None
) -> bool:
    """Whether ``case`` is feasible from ``theta0_deg`` under its constraints, through the same relaxations.

    A feasible point of a relaxation that keeps every constraint is a feasible point of the problem; the problem
    with every row (``physical()``) decides the rest.
    """
    bare = dataclasses.replace(case, constraints=())
    ok, w = feasible_at(ocp, bare, theta0_deg, w0)
    if ok and keeps(ocp, w, case):
        return True
    inner = _with_rows(ocp, case)
    if inner is not None:
        ok2, w2 = feasible_at(ocp, inner, theta0_deg, w if ok else w0)
        if ok2 and keeps(ocp, w2, case):
            return True
        if ok2:
            w, ok = w2, True
    return feasible_at(physical(), case, theta0_deg, w if ok else w0)[0]


def feasible_at(
    ocp: FrontierOCP, p: PlantParams | Case, theta0_deg: float, w0: np.ndarray | None = None
) -> tuple[bool, np.ndarray]:
    """Whether the end condition is reachable from ``theta0_deg`` (a feasibility NLP at fixed ``theta_0``).

    Started from ``w0`` if given (e.g. a neighbouring solution) and, if that fails, from
    :meth:`FrontierOCP.initial_guess` (a feasible problem can fail to converge from one start).
    """
    case = ocp.case(p)
    starts = ([w0] if w0 is not None else []) + [ocp.initial_guess(case.plant, theta0_deg)]
    for start in starts:
        s = np.array(start, float)
        s[0] = math.radians(theta0_deg)
        w, ok, _ = _solve(ocp, case, s, theta0_deg)
        if ok:
            return True, w
    return False, w


def bisect_frontier(
    ocp: FrontierOCP,
    p: PlantParams | Case,
    *,
    tol_deg: float = 0.1,
    lo_deg: float = 0.0,
    hi_deg: float = TILT_CAP_DEG,
    w0: np.ndarray | None = None,
) -> float:
    """The frontier by bisection on ``theta_0`` with feasibility NLPs (the cross-check of :func:`solve_frontier`).

    ``[lo_deg, hi_deg]`` is the bracket; both ends are checked, so a bracket that
    does not hold the frontier is widened to ``[0, lo_deg]`` or returns ``hi_deg``
    (a feasible upper end: the frontier is at least there).  ``w0`` warm-starts
    the feasibility solves (e.g. the maximised solution).
    """
    ok, _ = feasible_at(ocp, p, hi_deg, w0)
    if ok:
        return hi_deg
    w_ref = w0
    if lo_deg > 0:
        ok, w = feasible_at(ocp, p, lo_deg, w0)
        if ok:
            w_ref = w
        else:
            lo_deg, hi_deg = 0.0, lo_deg
    while hi_deg - lo_deg > tol_deg:
        mid = 0.5 * (lo_deg + hi_deg)
        ok, w = feasible_at(ocp, p, mid, w_ref)
        if ok:
            lo_deg, w_ref = mid, w
        else:
            hi_deg = mid
    return lo_deg
