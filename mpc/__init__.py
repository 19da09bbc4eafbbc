"""Nonlinear model predictive control of the two-wheeled robot (CasADi).

- :mod:`mpc.problem`: the multiple-shooting optimal control problem, built once
  with the measured state, the model parameters (a PaperFriction law's
  coefficients among them), the weights and, when it tracks, the reference as
  parameters, on the plant model of :mod:`twr.dynamics`;
- :mod:`mpc.friction_model`: the prediction's traction law from a friction
  estimate (the ice law scaled to the estimated slope and peak, the slope
  capped where the RK4 prediction resolves the slip mode);
- :mod:`mpc.rti`: the real-time iteration's functions, a compiled preparation
  (update, shift, linearisation, condensing) and a one-call feedback (dense QP,
  with soft output bounds);
- :mod:`mpc.rollout`: the terminal LQR's rollout, the solvers' cold start;
- :mod:`mpc.solver`: what the controller asks of a solver, implemented by
  :mod:`mpc.rti_solver` (the RTI) and :mod:`mpc.ipopt_solver` (the IPOPT reference);
- :mod:`mpc.controller`: the controller implementing :class:`twr.controller.Controller`
  (with ``info()``) around one solver: measurement checks, a two-level fallback,
  clipping, timing; :mod:`mpc.stats` its per-step records, :mod:`mpc.faults`
  its seeded fault injection;
- :mod:`mpc.estimator`: the NMPC's own offset-free, delay-compensating state estimator on
  the robot's channels (a bank of extended Kalman filters, one per candidate IMU delay);
- :mod:`mpc.robot`: the NMPC for the real robot (that estimator, the tuned RW cost);
- :mod:`mpc.build`: parallel native builds of the CasADi functions, cached on disk.
"""

from mpc.controller import MPCController, NonFiniteMeasurementError, make_nmpc
from mpc.estimator import EstimatorConfig, OffsetFreeEstimator
from mpc.faults import FaultInjection
from mpc.problem import OCP, MPCConfig, MPCWeights, build_ocp
from mpc.robot import make_robot_nmpc, robot_weights
from mpc.rti import SoftBound
from mpc.stats import StepStats

__all__ = ["MPCConfig", "MPCWeights", "OCP", "build_ocp", "MPCController", "StepStats", "make_nmpc",
           "FaultInjection", "NonFiniteMeasurementError", "SoftBound", "EstimatorConfig", "OffsetFreeEstimator",
           "make_robot_nmpc", "robot_weights"]
