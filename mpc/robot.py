"""The NMPC for the real robot: offset-free, delay-compensating, on the robot's sensors, with the tuned RW cost.

:func:`make_robot_nmpc` builds the real-time iteration (:class:`~mpc.controller.MPCController`, RTI, 50 Hz,
N = 50) that a robot built to Table 1 would run:

- its prediction model is the plant it is designed for (the study's reference plant,
  :data:`twr.interpretation.MAIN`, on the nominal surface it runs on);
- it solves from the estimate of its own :class:`~mpc.estimator.OffsetFreeEstimator`
  (:class:`~mpc.estimator.EstimatorConfig`, by default: the tilt offset that a COM offset and a tilt bias
  produce, the IMU delay identified among 0 and 1 period, the robot's channels only), never from the raw
  measurement;
- its stage cost is the reaction-wheel LQR's tuned cost (:func:`robot_weights`).

**Why not the MPC study's weights.**  :class:`mpc.problem.MPCWeights`' defaults (tilt 3e4, RW speed 5e-5,
inputs 0.01) make an NMPC that drives the currents to their limits until the robot is nearly upright and
lets the RW and wheel speeds wander: the best recovery of the nominal plant, and a loop that falls once the
plant differs from the model.  With the gear friction 30 % below nominal the RW and the wheels reach speeds
where the model's friction torque is far from the plant's, the offset estimate absorbs the difference and
the robot balances about a wrong point, accelerating, until the drive saturates (measured on 30 development
draws of the campaign's spreads, root entropy 777, not the campaign's: with these estimators the study's
weights let 7, 14 and 21 of 30 fall on no-slip, ice and frictionless ground, this cost 0, 3 and 9, as many as
the 1 kHz RW LQR).  The tuned RW LQR's cost weighs the RW and wheel speeds about 10^4 times more relative to
the tilt and keeps the loop where the model is good.
"""

from __future__ import annotations

from typing import Any

from mpc.controller import MPCController, make_nmpc
from mpc.estimator import EstimatorConfig
from mpc.problem import MPCConfig, MPCWeights
from twr.interpretation import MAIN
from twr.lqr import tuned_weights
from twr.params import PlantParams

__all__ = ["ROBOT_HORIZON", "robot_weights", "robot_config", "make_robot_nmpc"]

ROBOT_HORIZON = 50
"""Shooting intervals of the robot NMPC: 1 s at 50 Hz (the MPC study's horizon)."""


def robot_weights(p: PlantParams, interpretation: str = MAIN) -> MPCWeights:
    """The stage cost of the tuned reaction-wheel LQR (``twr/data/tuned_weights.json``) as NMPC weights.

    The LQR's continuous-time weights on ``theta``, ``theta_dot``, ``phi_dot`` and ``omega`` and on the two
    currents are the NMPC's (the NMPC's stage cost is the same continuous density, ``dt (y' W y + u' R u)``).
    The LQR also weighs the integral of the slip, a state the regulator NMPC does not have (positions do not
    enter its cost); its slip ``v_r = r phi_dot - x_dot`` gets the LQR's wheel-speed weight expressed for the
    rim speed, ``q_phi_dot / r^2``.
    """
    lqr = tuned_weights(interpretation, "reaction_wheel")  # q on (int_slip, theta, theta_dot, phi_dot, omega)
    q, r = lqr.q, lqr.r
    return MPCWeights(theta=q[1], theta_dot=q[2], phi_dot=q[3], omega=q[4], slip=q[3] / p.r**2,
                      u_drive=r[0], u_rw=r[1])


def robot_config(p: PlantParams, surface: str, control_rate_hz: float = 50.0,
                 horizon: int = ROBOT_HORIZON) -> MPCConfig:
    """The robot NMPC's problem: ``horizon`` intervals of the control period on the nominal ``surface``."""
    return MPCConfig(horizon=horizon, dt=1.0 / control_rate_hz, model_surface=surface, weights=robot_weights(p))


def make_robot_nmpc(name: str, p: PlantParams, surface: str, control_rate_hz: float = 50.0,
                    estimator: EstimatorConfig | None = None, *, horizon: int = ROBOT_HORIZON,
                    **kwargs: Any) -> MPCController:
    """The robot NMPC (module docstring) on the plant ``p`` (its model) for the nominal ``surface``.

    ``estimator`` (default :class:`~mpc.estimator.EstimatorConfig`) sets what the estimator assumes, e.g.
    ``EstimatorConfig(imu_delay=1)`` for the datasheet delay instead of the identified one; ``kwargs`` go to
    :class:`~mpc.controller.MPCController`.
    """
    return make_nmpc(name, robot_config(p, surface, control_rate_hz, horizon), p, "rti",
                     estimator=estimator or EstimatorConfig(), **kwargs)
