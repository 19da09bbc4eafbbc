"""Nonlinear model predictive control of the two-wheeled robot (CasADi).

- :mod:`mpc.problem`: the multiple-shooting optimal control problem, built once
  with the measured state, the model parameters and the terminal weight as
  parameters, on the plant model of :mod:`twr.dynamics`;
- :mod:`mpc.controller`: controllers implementing :class:`twr.controller.Controller`
  that re-solve it every sample: the IPOPT reference and the real-time
  iteration (one Gauss-Newton SQP step, structured QP by HPIPM), with per-step
  statistics and a fallback.
"""

from mpc.controller import MPCController, StepStats, make_nmpc
from mpc.problem import OCP, MPCConfig, MPCWeights, build_ocp

__all__ = ["MPCConfig", "MPCWeights", "OCP", "build_ocp", "MPCController", "StepStats", "make_nmpc"]
