"""The three LQR controllers of Sec. 3, each on the paper's state vector.

============== ============================================== ============== ==============
controller     state vector (paper)                           design model   inputs
============== ============================================== ============== ==============
baseline       [int(x_dot - v_ref), x_dot, theta, theta_dot]  no-slip        drive
low_friction   [int(phi_dot - x_dot/r), theta, theta_dot,     slip, mu = 0   drive
               phi_dot]
reaction_wheel low_friction's + omega                         slip, mu = 0   drive, RW
============== ============================================== ============== ==============

Each controller's coordinates are linear functions of the plant state
(``x_c = C z``; the integrals are ``x`` and ``phi - x/r`` from rest), so its
design model is ``A_c = C A V``, ``B_c = C B`` with ``V`` a right inverse of
``C`` on the subspace where the reduction is exact:

- the no-slip model keeps ``phi = x / r``;
- at ``mu = 0`` the horizontal momentum ``m_T x_dot + a theta_dot`` is
  conserved, and zero from rest, so ``x_dot = -a theta_dot / m_T`` ("the
  forward velocity becomes uncontrollable", Sec. 3.2);
- a RW that the controller does not use is idle: it gets no current, and
  its gear friction is left out of the design model (``omega`` set so that
  the friction torque vanishes).

The LQR itself is python-control's :func:`control.lqr`.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources

import control
import numpy as np

from twr.controller import LinearStateFeedback
from twr.linearize import linearize
from twr.params import PlantParams
from twr.state import N_STATES, OMEGA, PHI, PHI_DOT, THETA, THETA_DOT, X_DOT, X
from twr.surfaces import get_surface

__all__ = [
    "ControllerSpec",
    "LQRWeights",
    "LQRDesign",
    "CONTROLLERS",
    "PAPER_CONTROLLERS",
    "design_lqr",
    "design",
    "tuned_weights",
    "get_controller_spec",
]


@dataclass(frozen=True)
class LQRWeights:
    """Diagonal LQR weights ``Q = diag(q)``, ``R = diag(r)`` in the controller's coordinates."""

    q: tuple[float, ...]
    r: tuple[float, ...]

    def __post_init__(self) -> None:
        if not all(np.isfinite(self.q)) or min(self.q) < 0:
            raise ValueError(f"LQR state weights must be finite and >= 0, got {self.q}")
        if not all(np.isfinite(self.r)) or min(self.r) <= 0:
            raise ValueError(f"LQR input weights must be finite and > 0, got {self.r}")

    def as_dict(self) -> dict[str, list[float]]:
        return {"q": list(self.q), "r": list(self.r)}


@dataclass(frozen=True)
class ControllerSpec:
    """What a controller feeds back, which model designs it and which inputs it drives."""

    name: str
    label: str
    state_names: tuple[str, ...]
    design_surface: str
    input_names: tuple[str, ...]
    coordinates: Callable[[PlantParams], np.ndarray]  # C: (n_c, 7)
    embedding: Callable[[PlantParams], np.ndarray]  # V: (7, n_c), C V = I
    input_map: np.ndarray  # (2, n_u): plant currents from controller inputs

    @property
    def uses_rw(self) -> bool:
        return self.input_map.shape[1] == 2


def _idle_rw_row(p: PlantParams, V: np.ndarray) -> None:
    """Set ``omega`` so that an idle RW's friction torque is zero in the design model."""
    if p.friction_speed == "relative":
        V[OMEGA] = V[THETA_DOT]


def _baseline_C(p: PlantParams) -> np.ndarray:
    C = np.zeros((4, N_STATES))
    C[0, X] = 1.0  # int(x_dot - v_ref) dt with v_ref = 0, from rest
    C[1, X_DOT] = 1.0
    C[2, THETA] = 1.0
    C[3, THETA_DOT] = 1.0
    return C


def _baseline_V(p: PlantParams) -> np.ndarray:
    V = np.zeros((N_STATES, 4))
    V[X, 0] = 1.0
    V[PHI, 0] = 1.0 / p.r  # no slip: phi = x / r
    V[X_DOT, 1] = 1.0
    V[PHI_DOT, 1] = 1.0 / p.r
    V[THETA, 2] = 1.0
    V[THETA_DOT, 3] = 1.0
    _idle_rw_row(p, V)
    return V


def _slip_C(p: PlantParams, with_rw: bool) -> np.ndarray:
    C = np.zeros((5 if with_rw else 4, N_STATES))
    C[0, PHI] = 1.0  # int(phi_dot - x_dot / r) dt = phi - x / r from rest
    C[0, X] = -1.0 / p.r
    C[1, THETA] = 1.0
    C[2, THETA_DOT] = 1.0
    C[3, PHI_DOT] = 1.0
    if with_rw:
        C[4, OMEGA] = 1.0
    return C


def _slip_V(p: PlantParams, with_rw: bool) -> np.ndarray:
    V = np.zeros((N_STATES, 5 if with_rw else 4))
    V[PHI, 0] = 1.0
    V[THETA, 1] = 1.0
    V[THETA_DOT, 2] = 1.0
    V[X_DOT, 2] = -p.a / p.m_T  # zero horizontal momentum (conserved at mu = 0)
    V[PHI_DOT, 3] = 1.0
    if with_rw:
        V[OMEGA, 4] = 1.0
    else:
        _idle_rw_row(p, V)
    return V


CONTROLLERS: dict[str, ControllerSpec] = {
    "baseline": ControllerSpec(
        name="baseline",
        label="Baseline",
        state_names=("int_x_dot", "x_dot", "theta", "theta_dot"),
        design_surface="no_slip",
        input_names=("u_drive",),
        coordinates=_baseline_C,
        embedding=_baseline_V,
        input_map=np.array([[1.0], [0.0]]),
    ),
    "low_friction": ControllerSpec(
        name="low_friction",
        label="Low-friction",
        state_names=("int_slip", "theta", "theta_dot", "phi_dot"),
        design_surface="frictionless",
        input_names=("u_drive",),
        coordinates=lambda p: _slip_C(p, False),
        embedding=lambda p: _slip_V(p, False),
        input_map=np.array([[1.0], [0.0]]),
    ),
    "reaction_wheel": ControllerSpec(
        name="reaction_wheel",
        label="Reaction-wheel",
        state_names=("int_slip", "theta", "theta_dot", "phi_dot", "omega"),
        design_surface="frictionless",
        input_names=("u_drive", "u_rw"),
        coordinates=lambda p: _slip_C(p, True),
        embedding=lambda p: _slip_V(p, True),
        input_map=np.eye(2),
    ),
}

PAPER_CONTROLLERS: tuple[str, ...] = ("baseline", "low_friction", "reaction_wheel")


def get_controller_spec(name: str) -> ControllerSpec:
    """Look up a controller; an unknown name lists the known ones."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise KeyError(f"unknown controller {name!r}; known: {sorted(CONTROLLERS)}") from None


@dataclass(frozen=True)
class LQRDesign:
    """An LQR design in the controller's coordinates and its plant-state feedback."""

    spec: ControllerSpec
    weights: LQRWeights
    A: np.ndarray
    B: np.ndarray
    K: np.ndarray
    S: np.ndarray
    poles: np.ndarray
    C: np.ndarray

    @property
    def plant_gain(self) -> np.ndarray:
        """``G`` with ``u = G z`` on the plant state (2 x 7)."""
        return -self.spec.input_map @ self.K @ self.C

    def feedback(self) -> LinearStateFeedback:
        """The controller as the simulator runs it."""
        return LinearStateFeedback(self.spec.name, self.plant_gain)


def design_lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Continuous-time LQR by :func:`control.lqr`: returns ``(K, S, closed-loop poles)``."""
    K, S, E = control.lqr(A, B, Q, R)
    return np.asarray(K), np.asarray(S), np.asarray(E)


def design_model(spec: ControllerSpec, p: PlantParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(A_c, B_c, C)``: the linear design model in the controller's coordinates."""
    lin = linearize(p, get_surface(spec.design_surface))
    C, V = spec.coordinates(p), spec.embedding(p)
    return C @ lin.A @ V, C @ lin.B @ spec.input_map, C


def design(name: str, p: PlantParams, weights: LQRWeights) -> LQRDesign:
    """Design one of :data:`CONTROLLERS` for plant ``p`` with the given weights."""
    spec = get_controller_spec(name)
    A, B, C = design_model(spec, p)
    if len(weights.q) != A.shape[0] or len(weights.r) != B.shape[1]:
        raise ValueError(
            f"{name} needs {A.shape[0]} state weights and {B.shape[1]} input weights, "
            f"got {len(weights.q)} and {len(weights.r)}"
        )
    K, S, E = design_lqr(A, B, np.diag(weights.q), np.diag(weights.r))
    return LQRDesign(spec=spec, weights=weights, A=A, B=B, K=K, S=S, poles=E, C=C)


def tuned_weights(configuration: str, controller: str) -> LQRWeights:
    """The tuned weights stored in ``twr/data/tuned_weights.json`` (written by ``nox -s tune``)."""
    data = json.loads(resources.files("twr").joinpath("data/tuned_weights.json").read_text())
    try:
        entry = data["weights"][configuration][controller]
    except KeyError:
        raise KeyError(f"no tuned weights for controller {controller!r} under configuration {configuration!r}") from None
    return LQRWeights(q=tuple(entry["q"]), r=tuple(entry["r"]))
