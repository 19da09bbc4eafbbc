"""The controllers of Sec. 5.1, designed on the test-rig model.

On the rig the drive wheels cannot move the robot, so the reaction-wheel
controller of Sec. 3.3 loses its drive states: "the state vector for the
controller is reduced to ``x_r = [theta, theta_dot, omega]``".  Because it "would
eventually fall over due to mass imbalances", "the integral of the reaction
wheel speed was introduced to the state vector".  A third design uses the
drive wheels as reaction wheels (state ``[theta, theta_dot, phi_dot]``), which
the paper found ineffective.

Each is a :class:`~twr.lqr.ControllerSpec` designed by :func:`twr.lqr.design`:
the CasADi linearisation of the rig (``surface "rig"``) reduced to the
controller's coordinates; the actuator the controller does not use is idle
(its gear friction left out of the design model, as :mod:`twr.lqr` does for
an idle RW).  The augmented controller's integral of the RW speed is
python-control's integral action (``integral_of=("omega",)``), and the
controller that runs owns it: :meth:`twr.lqr.LQRDesign.feedback` returns a
:class:`~twr.controller.LinearController` with ``xi[k+1] = xi[k] + dt y_omega[k]``
and ``u[k] = G y[k] + G_int xi[k]`` on the measured state ``y``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from twr.controller import LinearController, LinearStateFeedback
from twr.lqr import ControllerSpec, LQRDesign, LQRWeights, design
from twr.params import PlantParams
from twr.state import N_STATES, OMEGA, PHI_DOT, THETA, THETA_DOT

__all__ = ["RW_REDUCED", "RW_AUGMENTED", "DRIVE_AS_RW", "RIG_CONTROLLERS", "DEFAULT_WEIGHTS", "design_rig_controller",
           "rig_controller"]


RW_REDUCED = "rw_reduced"
RW_AUGMENTED = "rw_augmented"
DRIVE_AS_RW = "drive_as_rw"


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
    name=RW_REDUCED,
    label="Reduced RW [theta, theta_dot, omega]",
    state_names=("theta", "theta_dot", "omega"),
    design_surface="rig",
    input_names=("u_rw",),
    coordinates=lambda p: _rows(THETA, THETA_DOT, OMEGA),
    embedding=_rw_V,
    input_map=np.array([[0.0], [1.0]]),
)
_DRIVE_BASE = ControllerSpec(
    name=DRIVE_AS_RW,
    label="Drive wheels as RWs [theta, theta_dot, phi_dot]",
    state_names=("theta", "theta_dot", "phi_dot"),
    design_surface="rig",
    input_names=("u_drive",),
    coordinates=lambda p: _rows(THETA, THETA_DOT, PHI_DOT),
    embedding=_drive_V,
    input_map=np.array([[1.0], [0.0]]),
)

RIG_CONTROLLERS: dict[str, ControllerSpec] = {
    RW_REDUCED: _RW_BASE,
    RW_AUGMENTED: dataclasses.replace(_RW_BASE, name=RW_AUGMENTED,
                                      label="Augmented RW [theta, theta_dot, omega, int omega]",
                                      integral_of=("omega",)),
    DRIVE_AS_RW: _DRIVE_BASE,
}
"""The reduced controllers of Sec. 5.1 by name (their specs are passed to :func:`twr.lqr.design`)."""

# Bryson-style weights, 1/q = (acceptable excursion)^2, fixed before the Sec. 5
# runs: theta 5 deg (the initial tilt of Fig. 11), theta_dot 2 rad/s, omega /
# phi_dot 40 rad/s (the RW's Eq. 3 speed limit is 30 N m / 0.7 N m s/rad =
# 43 rad/s), int omega 20 rad, current 1 A.  With the full 5 A as the current
# scale the gains are about twice as high and the 50 Hz loop with a one-period
# tilt-rate delay is unstable (twr.rig.modes.loop_modes); with 1 A every mode of
# that loop is damped (zeta >= 0.1).  This is the only consideration that set them.
DEFAULT_WEIGHTS: dict[str, LQRWeights] = {
    RW_REDUCED: LQRWeights(q=(1 / np.radians(5.0) ** 2, 1 / 2.0**2, 1 / 40.0**2), r=(1.0,)),
    RW_AUGMENTED: LQRWeights(q=(1 / np.radians(5.0) ** 2, 1 / 2.0**2, 1 / 40.0**2, 1 / 20.0**2), r=(1.0,)),
    DRIVE_AS_RW: LQRWeights(q=(1 / np.radians(5.0) ** 2, 1 / 2.0**2, 1 / 40.0**2), r=(1.0,)),
}


def design_rig_controller(name: str, p: PlantParams, weights: LQRWeights | None = None) -> LQRDesign:
    """Design :data:`RW_REDUCED`, :data:`RW_AUGMENTED` or :data:`DRIVE_AS_RW` for plant ``p`` on the rig.

    :func:`twr.lqr.design` with :data:`DEFAULT_WEIGHTS` unless ``weights`` is
    given.  ``p`` is the *nominal* plant (its ``com_offset`` is unknown to the
    designer and should be 0).
    """
    if name not in RIG_CONTROLLERS:
        raise KeyError(f"unknown rig controller {name!r}; known: {sorted(RIG_CONTROLLERS)}")
    return design(RIG_CONTROLLERS[name], p, DEFAULT_WEIGHTS[name] if weights is None else weights)


def rig_controller(name: str, p: PlantParams, dt: float,
                   weights: LQRWeights | None = None) -> LinearStateFeedback | LinearController:
    """The controller that runs on the robot at control period ``dt`` (the augmented one integrates ``omega``)."""
    return design_rig_controller(name, p, weights).feedback(dt)
