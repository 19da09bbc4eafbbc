"""The closed loop: a sampled controller, sensors, pushes, saturation and fall detection.

:func:`simulate` is the one closed-loop simulator of the library.  One control
period ``k`` (zero-order hold, period ``dt``)::

    y[k]    = z[k - d] + e[k]                 (sensor: delay line + errors; exact copy of z without one)
    u[k]    = controller(t_k, y[k])           (demanded currents, A)
    z[k+1]  = F(z[k], u[k], f[k])             (plant over [t_k, t_k+1), currents and push force held)

The plant is integrated by CasADi over each period; its right-hand side is
:func:`twr.dynamics.state_derivative` (Table 1's current limits, Eq. 3),
with the supply-voltage window of a :class:`~twr.rig.voltage_motor.VoltageLimitedDrive`
if one is given, and the pushes of :mod:`twr.disturbance` as a force held over
each period (its mean there, so each push's impulse is exact).  The sensor
(:class:`~twr.rig.sensors.SensorModel`) delays each channel of the state by a
whole number of periods and adds a pre-drawn, seeded error sequence.

Two integrators are offered:

- ``"rk4"`` (default): CasADi's fixed-step ``rk`` integrator with ``substeps``
  classical Runge-Kutta steps per control period.  For a
  :class:`~twr.controller.LinearStateFeedback` or a
  :class:`~twr.controller.LinearController`, the whole closed loop (delay line,
  errors, controller state, pushes and drive included) runs in compiled code
  (:mod:`twr.codegen`): a 10 s run at 1 kHz, or a 10-minute run at 50 Hz, takes
  a fraction of a second.  Every other controller runs in a Python loop with
  the same step function and the same measurement, push and drive semantics.
- ``"cvodes"``: SUNDIALS CVODES (BDF, adaptive) with tolerances ``rtol``/``atol``,
  the reference against which ``rk4`` is checked (``tests/test_simulate.py``);
  always the Python loop.

A run stops when ``|theta|`` exceeds ``fall_angle_deg``; it is reported as a
fall with its time, never as NaN.

**Contact.**  ``contact=None`` (default) integrates the paper's two-sided models
(no-slip Eqs. 4-6, slip Eqs. 7-10) unchanged.  ``contact=Contact(...)`` integrates
the unilateral frictional contact of :mod:`twr.contact` instead (stick, slide,
flight; ``rk4`` only): the plant state grows by the axle height and its rate,
the period is :func:`twr.contact.period_function` (compiled).  A
:class:`~twr.controller.LinearStateFeedback` on the exact state without pushes runs
in compiled code (:func:`~twr.simulate.step.contact_loop_chunk`, the plant's and the
drive's numbers inputs: one compiled function per structure); any other controller
runs in the Python loop on the 7 states.  The result's :attr:`SimResult.contact` holds
the height and the mode per sample, and its loads are the hybrid model's.

**Validity.**  Every result has a :attr:`SimResult.validity`
(:mod:`twr.validity`: lift-off, friction, motor speed), computed on first access
against ``limits`` (default :class:`~twr.validity.ValidityLimits`: the floor's
Coulomb coefficient, no motor-speed limit).
"""

from twr.simulate.loop import simulate
from twr.simulate.result import MAX_STEPS, ControllerError, Loads, SimConfig, SimResult
from twr.simulate.step import (
    LAW_FIELDS,
    PLANT_FIELDS,
    closed_loop_chunk,
    closed_loop_step,
    parameter_vector,
    plant_step,
)

__all__ = ["SimConfig", "SimResult", "Loads", "simulate", "plant_step", "closed_loop_step", "closed_loop_chunk",
           "ControllerError", "MAX_STEPS", "parameter_vector", "PLANT_FIELDS", "LAW_FIELDS"]
