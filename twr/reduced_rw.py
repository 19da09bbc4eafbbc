"""The controllers of Sec. 5.1, designed on the test-rig model.

On the rig the drive wheels cannot move the robot, so the reaction-wheel
controller of Sec. 3.3 loses its drive states: "the state vector for the
controller is reduced to ``x_r = [theta, theta_dot, omega]``".  Because it "would
eventually fall over due to mass imbalances", "the integral of the reaction
wheel speed was introduced to the state vector".  A third design uses the
drive wheels as reaction wheels (state ``[theta, theta_dot, phi_dot]``), which
the paper found ineffective.

Each design model is the CasADi linearisation of the rig (``surface "rig"``)
reduced to the controller's coordinates with :func:`twr.lqr.design_model`;
the actuator the controller does not use is idle (its gear friction left out
of the design model, as :mod:`twr.lqr` does for an idle RW).  The integral
state ``int omega dt`` is a controller state, appended to the design model as
``d/dt int omega = omega``.  The LQR is :func:`twr.lqr.design_lqr`
(python-control).

The controllers act on the measurement ``y = [theta, theta_dot, omega,
phi_dot]`` of :mod:`twr.sensors` and the integrator state ``xi``; their gain
is a ``2 x 5`` matrix ``G`` with ``u = G [y; xi]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from twr.lqr import ControllerSpec, LQRWeights, design_lqr, design_model
from twr.params import PlantParams
from twr.sensors import N_MEASURED
from twr.state import N_STATES, OMEGA, PHI_DOT, THETA, THETA_DOT

__all__ = ["RW_REDUCED", "RW_AUGMENTED", "DRIVE_AS_RW", "DEFAULT_WEIGHTS", "RigDesign", "design_rig_controller", "SPECS"]


def _rows(*idx: int) -> np.ndarray:
    C = np.zeros((len(idx), N_STATES))
    for i, j in enumerate(idx):
        C[i, j] = 1.0
    return C


def _rw_V(p: PlantParams) -> np.ndarray:
    V = _rows(THETA, THETA_DOT, OMEGA).T.copy()
    if p.friction_speed == "relative":
        V[PHI_DOT, 1] = 1.0  # idle drive: wheels turning with the body, no gear-friction torque
    return V


def _drive_V(p: PlantParams) -> np.ndarray:
    V = _rows(THETA, THETA_DOT, PHI_DOT).T.copy()
    if p.friction_speed == "relative":
        V[OMEGA, 1] = 1.0  # idle RW
    return V


_RW_BASE = ControllerSpec(
    name="rw_reduced",
    label="Reduced RW [theta, theta_dot, omega]",
    state_names=("theta", "theta_dot", "omega"),
    design_surface="rig",
    input_names=("u_rw",),
    coordinates=lambda p: _rows(THETA, THETA_DOT, OMEGA),
    embedding=_rw_V,
    input_map=np.array([[0.0], [1.0]]),
)
_DRIVE_BASE = ControllerSpec(
    name="drive_as_rw",
    label="Drive wheels as RWs [theta, theta_dot, phi_dot]",
    state_names=("theta", "theta_dot", "phi_dot"),
    design_surface="rig",
    input_names=("u_drive",),
    coordinates=lambda p: _rows(THETA, THETA_DOT, PHI_DOT),
    embedding=_drive_V,
    input_map=np.array([[1.0], [0.0]]),
)

RW_REDUCED = "rw_reduced"
RW_AUGMENTED = "rw_augmented"
DRIVE_AS_RW = "drive_as_rw"

SPECS: dict[str, tuple[ControllerSpec, bool, str]] = {
    RW_REDUCED: (_RW_BASE, False, "Reduced RW [theta, theta_dot, omega]"),
    RW_AUGMENTED: (_RW_BASE, True, "Augmented RW [theta, theta_dot, omega, int omega]"),
    DRIVE_AS_RW: (_DRIVE_BASE, False, "Drive wheels as RWs [theta, theta_dot, phi_dot]"),
}
"""name -> (base spec, with the integral of omega, label)."""

# Bryson-style weights, 1/q = (acceptable excursion)^2, fixed before the Sec. 5
# runs: theta 5 deg (the initial tilt of Fig. 11), theta_dot 2 rad/s, omega /
# phi_dot 40 rad/s (the RW's Eq. 3 speed limit is 30 N m / 0.7 N m s/rad =
# 43 rad/s), int omega 20 rad, current 1 A.  With the full 5 A as the current
# scale the gains are about twice as high and the 50 Hz loop with a one-period
# tilt-rate delay is unstable (twr.sampled.loop_modes); with 1 A every mode of
# that loop is damped (zeta >= 0.1).  This is the only consideration that set them.
DEFAULT_WEIGHTS: dict[str, LQRWeights] = {
    RW_REDUCED: LQRWeights(q=(1 / np.radians(5.0) ** 2, 1 / 2.0**2, 1 / 40.0**2), r=(1.0,)),
    RW_AUGMENTED: LQRWeights(q=(1 / np.radians(5.0) ** 2, 1 / 2.0**2, 1 / 40.0**2, 1 / 20.0**2), r=(1.0,)),
    DRIVE_AS_RW: LQRWeights(q=(1 / np.radians(5.0) ** 2, 1 / 2.0**2, 1 / 40.0**2), r=(1.0,)),
}


@dataclass(frozen=True)
class RigDesign:
    """An LQR on the rig model and its gain on the measurement and integrator."""

    name: str
    label: str
    state_names: tuple[str, ...]
    weights: LQRWeights
    A: np.ndarray
    B: np.ndarray
    K: np.ndarray
    poles: np.ndarray
    gain: np.ndarray  # (2, N_MEASURED + 1): u = gain @ [y; xi]

    @property
    def integral(self) -> bool:
        """Whether the controller integrates the measured RW speed."""
        return bool(np.any(self.gain[:, N_MEASURED] != 0.0))

    def record(self) -> dict[str, object]:
        return {
            "name": self.name, "label": self.label, "state": list(self.state_names), "weights": self.weights.as_dict(),
            "K": self.K.tolist(), "continuous_poles": [complex(e).__repr__() for e in self.poles],
            "gain_on_[theta,theta_dot,omega,phi_dot,int_omega]": self.gain.tolist(),
        }


def design_rig_controller(name: str, p: PlantParams, weights: LQRWeights | None = None) -> RigDesign:
    """Design :data:`RW_REDUCED`, :data:`RW_AUGMENTED` or :data:`DRIVE_AS_RW` for plant ``p`` on the rig.

    ``p`` is the *nominal* plant (its ``com_offset`` is unknown to the designer
    and should be 0).
    """
    try:
        spec, integral, label = SPECS[name]
    except KeyError:
        raise KeyError(f"unknown rig controller {name!r}; known: {sorted(SPECS)}") from None
    w = DEFAULT_WEIGHTS[name] if weights is None else weights
    A, B, C = design_model(spec, p)
    names = spec.state_names
    if integral:
        n = A.shape[0]
        A = np.block([[A, np.zeros((n, 1))], [np.eye(n)[[names.index("omega")]], np.zeros((1, 1))]])
        B = np.vstack([B, np.zeros((1, B.shape[1]))])
        names = names + ("int_omega",)
    if len(w.q) != A.shape[0] or len(w.r) != B.shape[1]:
        raise ValueError(f"{name} needs {A.shape[0]} state and {B.shape[1]} input weights")
    K, _, E = design_lqr(A, B, np.diag(w.q), np.diag(w.r))
    # Map K (on the controller's coordinates) to the measurement [theta, theta_dot, omega, phi_dot] and xi.
    col = {"theta": 0, "theta_dot": 1, "omega": 2, "phi_dot": 3, "int_omega": N_MEASURED}
    M = np.zeros((len(names), N_MEASURED + 1))
    for i, s in enumerate(names):
        M[i, col[s]] = 1.0
    gain = -spec.input_map @ K @ M
    return RigDesign(name=name, label=label, state_names=names, weights=w, A=A, B=B, K=K, poles=E, gain=gain)
