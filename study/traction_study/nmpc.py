"""The NMPC variants of the traction study (issue 11): fixed, estimated and switched prediction models.

All three are the RTI NMPC of :mod:`mpc` with the study's traction observer, on tracking problems
(``MPCConfig(tracking=True)``): the scenario's exact plant reference (:class:`twr.reference.Reference`:
rolling without slip at the commanded speed, the quasi-static lean of the commanded acceleration, the current
that holds the speed against gear friction) over the horizon is a parameter of the problem, so they run on
every scenario (a hold is the zero reference).

``nmpc_rti[ice model]``
    Predicts with the ice law of Sec. 2.3 throughout (the fixed model).
``nmpc_rti[estimated model]``
    One problem on the ice surface, whose law's coefficients are parameters
    (:class:`mpc.problem.OCP`): every period the observer's estimate (slope
    ``k_schedule`` at zero slip, predicted peak ``mu_peak``) becomes the
    prediction's law by :func:`mpc.friction_model.estimated_law` (the ice law
    scaled in amplitude and slip speed so that its slope and peak are the
    estimate's), its slope capped at what the NMPC's RK4 resolves
    (:func:`mpc.friction_model.resolved_slope`).  The warm start is kept from
    period to period; nothing is rebuilt.  The terminal weight and the LQR gain
    (the shift's last input) are recomputed on the estimated model when its
    slope or peak has moved by more than :data:`TERMINAL_UPDATE_REL` since they
    were last computed (a DARE, about 15 ms in SciPy on this machine: too slow
    for every period, and between such changes the cost-to-go barely moves).
    In the RTI the new law enters the preparation that follows the command, so
    it acts on the next period's command.
``nmpc_rti[switched model]``
    The study's earlier version, kept as a comparison: three separately built
    problems (frictionless, ice, no-slip) selected by thresholds on the
    estimated slope (:data:`SWITCHED_MODELS`), a newly selected one starting
    cold.

Each takes ``estimated_feedback=True`` (the robot's sensor set, and the study's ``[offset]`` variants): the
NMPC's initial state is then :meth:`twr.estimation.TractionObserver.feedback` (the observer's estimate of
the ground position and speed; with the offset state also its current-time, tilt-offset-free tilt and rate;
the encoders as measured) instead of the measurement.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mpc.friction_model import estimated_law, resolved_slope
from mpc.solver import ReferenceSource
from twr.estimation import TractionObserver
from twr.friction import PaperFriction
from twr.params import PlantParams
from twr.state import X_DOT

__all__ = ["NMPC_CONTROLLERS", "NMPC_HORIZON", "SWITCHED_MODELS", "TERMINAL_UPDATE_REL", "ObservedNMPC",
           "EstimatedModelNMPC", "make_observed_nmpc"]

NMPC_CONTROLLERS: tuple[str, ...] = ("nmpc_rti[ice model]", "nmpc_rti[estimated model]", "nmpc_rti[switched model]")
NMPC_HORIZON = 25  # 0.5 s at 50 Hz
SWITCHED_MODELS: tuple[tuple[str, float], ...] = (("frictionless", 0.05), ("ice", math.sqrt(0.195 * 12.0)),
                                                  ("no_slip", math.inf))
"""Prediction model of the switched-model NMPC by estimated slope: below 0.05 s/m frictionless, below the
geometric mean of the ice and dry slopes (1.53 s/m) the ice law, above it the no-slip model."""
TERMINAL_UPDATE_REL = 0.10
"""Relative change of the model's slope or peak that triggers a new terminal LQR (estimated model)."""


@dataclass
class ObservedNMPC:
    """The NMPC with a traction observer; with several models (the switched NMPC) the estimate picks one.

    ``models`` maps a prediction-model surface to an :class:`mpc.controller.MPCController`
    (the problems share nothing but the plant parameters).  With one model it
    is the fixed-model NMPC; with :data:`SWITCHED_MODELS` the estimated slope
    ``k_schedule`` selects the model each period and a newly selected
    controller starts from a reset (cold) warm start.
    """

    name: str
    models: dict[str, Any]
    observer: TractionObserver
    estimated_feedback: bool = False
    history: list[dict[str, float]] = field(default_factory=list, repr=False)

    def reset(self) -> None:
        for c in self.models.values():
            c.reset()
        self.observer.reset()
        self._active = next(iter(self.models))
        self.history = []

    def _select(self, k: float) -> str:
        if len(self.models) == 1:
            return self._active
        return next(m for m, k_max in SWITCHED_MODELS if k < k_max)

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        est = self.observer.update(y)
        model = self._select(est.k_schedule)
        if model != self._active:
            self.models[model].reset()
            self._active = model
        ctrl = self.models[model]
        u = np.asarray(ctrl(t, _fed_back(self.observer, y, self.estimated_feedback)), float)
        self.observer.applied(u)
        self.history.append({"v_ref": _v_ref(ctrl, t), "model_index": float(list(self.models).index(model)),
                             **est.record()})
        return u

    def info(self) -> dict[str, float]:
        return dict(self.history[-1]) if self.history else {}


def _fed_back(observer: TractionObserver, y: np.ndarray, estimated: bool) -> np.ndarray:
    """What the NMPC starts its prediction from: ``y``, or the observer's estimate (after its update)."""
    return observer.feedback(y) if estimated else y


def _v_ref(ctrl: Any, t: float) -> float:
    """The commanded speed the controller tracks at ``t`` (0 without a reference)."""
    return 0.0 if ctrl.reference is None else float(ctrl.reference.state(t)[X_DOT])


def _peak(law: PaperFriction) -> float:
    """The law's peak coefficient; 0 for the zero law (``s = 0`` or ``a = 0``)."""
    return 0.0 if law.C1 == 0 or law.A1 == 0 else law.peak[1]


@dataclass
class EstimatedModelNMPC:
    """The NMPC whose prediction has the estimated friction (see the module docstring).

    Parameters
    ----------
    name
        Controller name in results.
    controller
        An :class:`mpc.controller.MPCController` on a problem whose law's coefficients are parameters.
    observer
        The traction observer (runs on the measurements).
    max_slope
        The cap of the model's slope (s/m).
    estimated_feedback
        Start the prediction from the observer's estimate (:meth:`TractionObserver.feedback`), not from ``y``.
    """

    name: str
    controller: Any
    observer: TractionObserver
    max_slope: float
    estimated_feedback: bool = False
    history: list[dict[str, float]] = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        if not self.controller.ocp.law_fields:
            raise ValueError("the estimated-model NMPC needs a problem whose law's coefficients are parameters")

    def reset(self) -> None:
        self.controller.reset()
        self.observer.reset()
        self._terminal_at: tuple[float, float] | None = None
        self.terminal_updates = 0
        self.history = []

    def _law(self, k: float, peak: float) -> PaperFriction:
        return estimated_law(k, peak, max_slope=self.max_slope)

    def _terminal_due(self, law: PaperFriction) -> bool:
        now = (law.slope_at_zero, _peak(law))
        last = self._terminal_at
        if last is not None and all(abs(a - b) <= TERMINAL_UPDATE_REL * abs(b) and (a == 0) == (b == 0)
                                    for a, b in zip(now, last, strict=True)):
            return False
        self._terminal_at = now
        self.terminal_updates += 1
        return True

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        est = self.observer.update(y)
        law = self._law(est.k_schedule, est.mu_peak)
        self.controller.set_friction(law, terminal=self._terminal_due(law))
        u = np.asarray(self.controller(t, _fed_back(self.observer, y, self.estimated_feedback)), float)
        self.observer.applied(u)
        self.history.append({"v_ref": _v_ref(self.controller, t), "model_slope": law.slope_at_zero,
                             "model_peak": _peak(law),
                             "terminal_updates": float(self.terminal_updates), **est.record()})
        return u

    def info(self) -> dict[str, float]:
        return dict(self.history[-1]) if self.history else {}


def make_observed_nmpc(name: str, p: PlantParams, observer: TractionObserver, control_rate_hz: float,
                       reference: ReferenceSource | None = None, estimated_feedback: bool = False) -> Any:
    """The NMPC variant ``name`` (one of :data:`NMPC_CONTROLLERS`) with its observer, tracking ``reference``.

    ``estimated_feedback``: the prediction starts from the observer's estimate (see the module docstring).
    """
    from mpc.controller import make_nmpc
    from mpc.problem import MPCConfig

    def cfg(surface: str) -> MPCConfig:
        return MPCConfig(horizon=NMPC_HORIZON, dt=1.0 / control_rate_hz, model_surface=surface, tracking=True)

    def one(surface: str) -> Any:
        return make_nmpc(name, cfg(surface), p, "rti", reference=reference)

    if name == "nmpc_rti[ice model]":
        return ObservedNMPC(name, {"ice": one("ice")}, observer, estimated_feedback)
    if name == "nmpc_rti[switched model]":
        return ObservedNMPC(name, {s: one(s) for s, _ in SWITCHED_MODELS}, observer, estimated_feedback)
    if name == "nmpc_rti[estimated model]":
        ctrl = one("ice")
        return EstimatedModelNMPC(name, ctrl, observer, resolved_slope(ctrl.ocp, p), estimated_feedback)
    raise ValueError(f"unknown NMPC variant {name!r}; known: {list(NMPC_CONTROLLERS)}")
