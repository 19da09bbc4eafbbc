"""NMPC controllers: the IPOPT reference and the real-time iteration (RTI).

Both re-solve the one :class:`~mpc.problem.OCP` every sample from a shifted
warm start and implement :class:`twr.controller.Controller` (with ``info()``).
:class:`MPCController` holds one :class:`~mpc.solver.Solver`:

``method="ipopt"``
    :class:`~mpc.ipopt_solver.IpoptSolver`: the NLP to convergence (IPOPT,
    exact Hessian, ``tol`` 1e-8), optionally natively compiled: the reference.
``method="rti"``
    :class:`~mpc.rti_solver.RTISolver`: real-time iteration (Diehl's scheme),
    one Gauss-Newton SQP step per sample split into a one-call *feedback*
    (measurement to command: the condensed dense QP, DAQP by default) and a
    compiled *preparation* after the command (:mod:`mpc.rti`).

What the two share is here.  Every step records its preparation and feedback
wall times, iterations, success, status and fallback
(:class:`~mpc.stats.StepStats`, :meth:`MPCController.info`).  A failed solve
(solver status, non-finite result, exception, a fault injected by
:class:`~mpc.faults.FaultInjection`, or a time budget exceeded when
``enforce_deadline``) never reaches the motors: the controller applies the next
input of the last good plan (``"shift"``), and once that is used up the
terminal LQR (``"lqr"``).  Every command is clipped to the current limits.

A measurement with a NaN or an infinite entry raises
:class:`NonFiniteMeasurementError` (naming the controller and the states)
before anything is computed: no command is better than a guessed one, and the
caller (the simulator, or a rig's safety layer) decides what the motors do.

With ``estimator=`` (an :class:`~mpc.estimator.EstimatorConfig`) the controller
owns an :class:`~mpc.estimator.OffsetFreeEstimator` on its own prediction model:
the measurement update is part of the feedback (one matrix-vector product before
the QP), the prediction with the applied command part of the preparation, and the
solver always starts from the estimated current state, its tilt measured from the
balance point.  Only the estimator's channels are checked and read.
:func:`mpc.robot.make_robot_nmpc` builds it for the robot (offset-free and
delay-compensating by default); :func:`make_nmpc` builds the bare NMPC unless given ``estimator=``.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Mapping
from typing import Any, Literal

import numpy as np

from mpc.estimator import EstimatorConfig, OffsetFreeEstimator
from mpc.faults import FaultInjection
from mpc.ipopt_solver import IpoptSolver
from mpc.problem import OCP, MPCConfig, MPCWeights, build_ocp, terminal_lqr
from mpc.rti import DenseQPSolver, SoftBound
from mpc.rti_solver import RTISolver
from mpc.solver import ReferenceSource, Solver
from mpc.stats import LATE, StepStats, summarize_stats
from twr.friction import PaperFriction
from twr.params import PlantParams
from twr.state import STATE_NAMES

__all__ = ["MPCController", "make_nmpc", "shared_ocp", "built_problems", "NonFiniteMeasurementError"]

log = logging.getLogger(__name__)

Method = Literal["ipopt", "rti"]

_OCP_CACHE: dict[tuple[MPCConfig, str], OCP] = {}


def built_problems() -> int:
    """How many optimal control problems :func:`shared_ocp` has built in this process (one per structure)."""
    return len(_OCP_CACHE)


class NonFiniteMeasurementError(ValueError):
    """A controller was given a measured state with NaN or infinite entries."""


def _check_measurement(name: str, t: float, z: np.ndarray, nx: int,
                       channels: np.ndarray | None = None) -> np.ndarray:
    """``z`` as a float vector of ``nx`` entries, finite on ``channels`` (default: all)."""
    z = np.asarray(z, dtype=float).ravel()
    if z.shape != (nx,):
        raise ValueError(f"controller {name!r}: measured state must have {nx} entries, got shape {z.shape}")
    bad = ~np.isfinite(z)
    if channels is not None:
        bad &= np.isin(np.arange(nx), channels)
    if bad.any():
        which = ", ".join(f"{STATE_NAMES[i]}={z[i]}" for i in np.flatnonzero(bad))
        raise NonFiniteMeasurementError(
            f"controller {name!r}: non-finite measurement at t={t:.4f} s ({which}); no command computed")
    return z


class MPCController:
    """A nonlinear MPC on :class:`~mpc.problem.OCP` (see the module docstring).

    Parameters
    ----------
    name
        Controller name in results (e.g. ``"nmpc_rti"``).
    ocp
        The problem (built once; may be shared between controllers).
    model
        The prediction model's parameters (values of the problem's parameters).
    method
        ``"ipopt"`` or ``"rti"``.
    qpsol
        Dense QP solver of the RTI's feedback (a CasADi plugin: ``"daqp"``, ``"qpoases"``, ``"qrqp"``).
    split
        RTI: prepare the next step after the command (``True``) or at the measurement (``False``).
    deadline_ms
        Time budget of the feedback; with ``enforce_deadline`` a later solution
        is discarded and the fallback applied (off by default: wall times on a
        shared machine would make the runs non-deterministic; use
        :class:`~mpc.faults.FaultInjection` for reproducible late solutions).  Misses are
        counted either way.
    ipopt_options
        Extra IPOPT options (e.g. ``{"max_iter": 0}`` to force failures).
    weights
        Stage and terminal weights (default: ``ocp.cfg.weights``); parameters of the problem.
    faults
        Seeded solver failures and late solutions (:class:`~mpc.faults.FaultInjection`).
    compile
        Natively compile the RTI's functions and the first-step rollout (``False``: the CasADi VM).
    soft_bounds
        RTI: soft bounds on outputs over the prediction, ``{"omega": SoftBound(150.0), "slip": SoftBound(0.5)}``
        (:class:`~mpc.rti.SoftBound`).
    compile_nlp
        IPOPT: evaluate the NLP's functions natively compiled (:func:`mpc.build.compiled_nlpsol`, the
        mapped formulation :attr:`~mpc.problem.OCP.nlp_mapped`) instead of the inlined SX NLP in the
        CasADi VM.  Off by default: at N = 50 the generated derivatives take a minute or more to compile
        (once per machine: cached), which the benchmark pays and CI should not.
    friction
        The prediction's traction law (default: the model surface's); only where the law's coefficients are
        parameters of the problem (``ocp.law_fields``).  :meth:`set_friction` changes it between steps.
    reference
        RTI on a tracking problem (``MPCConfig.tracking``): the reference to track, any object with
        ``state(t) -> z_ref`` and ``input(t) -> u_ref`` (:class:`twr.reference.Reference`); its stages
        ``t, t + dt, ..., t + N dt`` become the problem's reference parameters every step, and the fallback
        LQR is ``u_ref - K (z - z_ref)``.  ``None``: regulate to zero.
    estimator
        Solve from the estimate of an :class:`~mpc.estimator.OffsetFreeEstimator` with this configuration,
        built on the problem's own prediction model at ``model`` (and ``friction``), instead of from the
        measurement (``None``: the measurement is the state, the bare NMPC).

    Attributes
    ----------
    solver
        The :class:`~mpc.solver.Solver` of ``method``.
    state_estimator
        The :class:`~mpc.estimator.OffsetFreeEstimator` (``None`` without ``estimator``).
    """

    def __init__(
        self,
        name: str,
        ocp: OCP,
        model: PlantParams,
        method: Method = "rti",
        *,
        qpsol: DenseQPSolver = "daqp",
        split: bool = True,
        deadline_ms: float = 20.0,
        enforce_deadline: bool = False,
        ipopt_options: dict[str, Any] | None = None,
        weights: MPCWeights | None = None,
        faults: FaultInjection | None = None,
        compile: bool = True,
        compile_nlp: bool = False,
        soft_bounds: Mapping[str, SoftBound] | None = None,
        friction: PaperFriction | None = None,
        reference: ReferenceSource | None = None,
        estimator: EstimatorConfig | None = None,
    ) -> None:
        if method not in ("ipopt", "rti"):
            raise ValueError(f"method must be 'ipopt' or 'rti', got {method!r}")
        soft_bounds = dict(soft_bounds or {})
        if soft_bounds and method != "rti":
            raise ValueError("soft_bounds are implemented for the RTI only")
        if model.friction_speed != ocp.friction_speed:
            raise ValueError("the model's friction_speed differs from the one the problem was built with")
        if reference is not None and not (ocp.tracking and method == "rti"):
            raise ValueError("a reference needs the RTI on a tracking problem (MPCConfig(tracking=True))")
        self.reference = reference
        self.name = name
        self.ocp = ocp
        self.model = model
        self.method = method
        self.qpsol = qpsol
        self.split = bool(split)
        self.deadline_ms = float(deadline_ms)
        self.enforce_deadline = enforce_deadline
        self.faults = faults
        self.soft_bounds = soft_bounds
        self.weights = weights or ocp.cfg.weights
        self.friction = friction
        self.P, self.K = self._terminal(friction)
        self.limits = np.array([model.i_max_drive, model.i_max_rw])
        self.lbw, self.ubw = ocp.input_bounds(model)
        tail = ocp.parameters(np.zeros(ocp.nx), model, self.P, self.weights, friction)[ocp.nx:]
        self.solver: Solver
        if method == "ipopt":  # the one place the method matters: which solver
            self.solver = IpoptSolver(name, ocp, limits=self.limits, bounds=(self.lbw, self.ubw), tail=tail, K=self.K,
                                      options=ipopt_options, compile=compile, compile_nlp=compile_nlp)
        else:
            self.solver = RTISolver(ocp, limits=self.limits, tail=tail, K=self.K, qpsol=qpsol, split=self.split,
                                    compile=compile, soft_bounds=soft_bounds, reference=reference)
        self.state_estimator = (None if estimator is None else
                                OffsetFreeEstimator(ocp, ocp.model_vector(model, friction), self.limits, estimator))
        self.stats: list[StepStats] = []
        # allocate solver memory now, not in the first control step (errors here are bugs: not caught)
        self.reset()
        self(0.0, np.zeros(ocp.nx))
        self.reset()

    def _terminal(self, friction: PaperFriction | None) -> tuple[np.ndarray, np.ndarray]:
        P, K = terminal_lqr(self.ocp, self.model, self.weights, friction)
        return (np.zeros_like(P) if self.weights.terminal == "none" else P), K

    def set_friction(self, friction: PaperFriction, *, terminal: bool = True) -> None:
        """Predict with the traction law ``friction`` from the next preparation on; nothing is rebuilt.

        The law's coefficients are parameters of the problem (``ocp.law_fields``): the compiled functions
        and the warm start are kept.  The RTI's feedback uses the QP prepared after the previous command, so
        a new law acts on the command one period later (the preparation runs after the command is out).

        Parameters
        ----------
        friction
            A :class:`~twr.friction.PaperFriction` law.
        terminal
            Also recompute the terminal weight ``P`` and the LQR gain ``K`` (the shift's last input and the
            fallback) on the new model; ``False`` keeps them.

        Raises
        ------
        ValueError
            If the problem's law is structural (:meth:`mpc.problem.OCP.model_vector`).
        """
        ocp = self.ocp
        tail = self.solver.parameter_tail.copy()
        tail[: ocp.n_model] = ocp.model_vector(self.model, friction)
        if terminal:
            self.P, self.K = self._terminal(friction)
            tail[ocp.n_model: ocp.n_model + ocp.nx * ocp.nx] = self.P.ravel(order="F")
        self.friction = friction
        self.solver.set_parameters(tail, self.K)
        if self.state_estimator is not None:  # the estimator predicts with the solver's model
            self.state_estimator.set_model(tail[: ocp.n_model])

    def parameters(self, z: np.ndarray) -> np.ndarray:
        """The problem's parameter vector at the measured state ``z`` with the solver's current values.

        The model, ``P`` and the weights, and on a tracking problem the reference stages of the RTI's last
        preparation (:meth:`mpc.problem.OCP.parameters` gives the layout).
        """
        return np.concatenate([np.asarray(z, dtype=float).ravel(), self.solver.parameter_tail])

    # -- Controller protocol -------------------------------------------------
    def reset(self) -> None:
        """Start a new run: forget the warm start, the plan, the statistics and the fault generator."""
        self.solver.reset()
        self._age = 0  # steps since the last accepted plan
        self._last_U: np.ndarray | None = None  # the last accepted plan's inputs (N, 2), clipped when first needed
        self._t = 0.0
        self._new_run = True
        self.stats = []
        self._rng = self.faults.generator() if self.faults else None
        if self.state_estimator is not None:
            self.state_estimator.reset()

    def __call__(self, t: float, z: np.ndarray) -> np.ndarray:
        est = self.state_estimator
        z = _check_measurement(self.name, t, z, self.ocp.nx, None if est is None else est.measured)
        if self._new_run:
            self.stats = []
            self._step_index = 0
            self._new_run = False
        u = self._step(float(t), z)
        self._step_index += 1
        return u

    def info(self) -> dict[str, float | int | bool | str]:
        """The last step's record (:class:`~mpc.stats.StepStats` without ``t``), for ``SimResult.info``."""
        if not self.stats:
            return {}
        d = self.stats[-1].as_dict()
        d.pop("t")
        if self.state_estimator is not None:
            d.update(self.state_estimator.info())
        return d

    # -- one step --------------------------------------------------------------
    def _draw_fault(self) -> str:
        return "none" if self.faults is None else self.faults.draw(self._step_index, self._rng)

    def _step(self, t: float, z: np.ndarray) -> np.ndarray:
        self._t = t
        fault = self._draw_fault()
        start = time.perf_counter()
        est = self.state_estimator
        if est is not None:  # the measurement update: the current-time state the solver starts from
            z = est.correct(z)
        try:
            u, iters, ok, status, slack = self.solver.solve(t, z)
            if ok and not np.all(np.isfinite(u)):
                ok, status = False, "non-finite solution"
        except Exception as exc:  # a solver exception must not stop the motors
            u, iters, ok, status, slack = np.zeros(2), 0, False, f"exception: {exc}"[:200], 0.0
        elapsed = 1e3 * (time.perf_counter() - start)
        late = ok and ((self.enforce_deadline and elapsed > self.deadline_ms) or fault == "late")
        if ok and fault == "failure":
            ok, status = False, "injected failure"
        elif late:
            ok, status = False, f"{LATE} ({'injected' if fault == 'late' else f'{elapsed:.1f} ms'})"
        fallback = "none"
        if ok:
            self._age = 0
            self._last_U = None  # the solver keeps the new plan (prepare_next)
        else:
            u, fallback = self._fallback(z)
            log.debug("%s: step at t=%.2f s failed (%s); fallback %s", self.name, t, status, fallback)
        u = np.clip(u, -self.limits, self.limits)
        fb_ms = 1e3 * (time.perf_counter() - start)
        # --- the command is out; prepare the next step ---
        p0 = time.perf_counter()
        if est is not None:  # the prediction over the next period with the applied command
            est.predict(u)
        self.solver.prepare_next(ok, late)
        prep_ms = 1e3 * (time.perf_counter() - p0)
        self.stats.append(StepStats(t, fb_ms + prep_ms, prep_ms, fb_ms, int(iters), bool(ok), fallback, status,
                                    fault, slack if ok else 0.0))
        return u

    def _fallback(self, z: np.ndarray) -> tuple[np.ndarray, str]:
        """Next input of the last good plan while there is one, else the terminal LQR."""
        self._age += 1
        plan = self._plan()
        if plan is not None and self._age < plan.shape[0]:
            return plan[self._age].copy(), "shift"
        if self.reference is not None:
            return self.reference.input(self._t) - self.K @ (z - self.reference.state(self._t)), "lqr"
        return -self.K @ z, "lqr"

    def _plan(self) -> np.ndarray | None:
        """The last good plan's inputs ``(N, 2)``, clipped (converted from the solver's when first needed)."""
        if self._last_U is None:
            U = self.solver.plan()
            if U is not None:
                self._last_U = np.clip(U, -self.limits, self.limits)
        return self._last_U

    def last_plan(self, *, clipped: bool = True) -> np.ndarray | None:
        """The inputs ``(N, 2)`` of the last accepted solution (``clipped=False``: as the optimiser returned them)."""
        return self._plan() if clipped else self.solver.plan()

    def guess(self) -> np.ndarray | None:
        """RTI: the prepared iterate ``w_bar`` the next feedback linearises about (``None`` before a first step).

        Raises
        ------
        ValueError
            With ``method="ipopt"``.
        """
        return self.solver.guess()

    def summary(self) -> dict[str, Any]:
        """:func:`~mpc.stats.summarize_stats` of this run, with the feedback budget ``deadline_ms``."""
        return summarize_stats(self.stats, self.deadline_ms)


def make_nmpc(
    name: str,
    cfg: MPCConfig,
    model: PlantParams,
    method: Method = "rti",
    **kwargs: Any,
) -> MPCController:
    """An NMPC controller with ``cfg.weights``.

    Problems are built once per structure (horizon, interval, integrator,
    prediction model, ``friction_speed``) and shared: weights and model
    parameters are parameters of the problem.
    """
    return MPCController(name, shared_ocp(cfg, model), model, method, weights=cfg.weights, **kwargs)


def shared_ocp(cfg: MPCConfig, model: PlantParams) -> OCP:
    """The problem of this structure, built once per process (weights and model values are parameters)."""
    structure = dataclasses.replace(cfg, weights=MPCWeights())
    key = (structure, model.friction_speed)
    if key not in _OCP_CACHE:
        _OCP_CACHE[key] = build_ocp(structure, model)
    return _OCP_CACHE[key]
