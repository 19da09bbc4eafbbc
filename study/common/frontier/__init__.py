r"""The recoverability frontier: the largest tilt from which any input, and each controller, recovers.

Over a grid of drive actuators (peak drive torque at the wheels x gear-friction
scale), on ice and frictionless ground, for the drive alone and drive + RW:

- ``any_input``: the largest initial tilt (from rest) from which some
  admissible input (current limits, gear friction, the project's nonlinear
  model) reaches an upright equilibrium: the optimum of the optimal control
  problem of :mod:`twr.recoverability` (``method = "ocp_max_tilt"``);
- ``linear_bound``: the same question for the model linearised upright, in
  closed form (:func:`linear_bound_deg`);
- ``constant_max_current``: the largest tilt from which the maximal currents,
  held from rest, bring the tilt to zero before a fall (:func:`constant_current_deg`);
- each paper controller (``baseline``, ``low_friction``: drive; ``reaction_wheel``:
  drive + RW): :func:`study.common.recovery.largest_recovered_tilt`, the shared
  bisection (not fallen, within 1 deg of upright after 10 s at 1 kHz).

**The grid plant.**  Everything but the drive is the main reading's plant (RW
30 N m and 0.7 N m s/rad for ``geared`` and ``motor_side``; friction on the
relative speed); the drive has ``k_drive = T_peak / i_max`` and gear friction
``b_drive = scale x 2.8 N m s/rad`` (two drive trains of Table 1's
``K_f,M = 1.4``).  The controllers on a grid plant are the LQRs of
:mod:`twr.lqr` designed for that plant with the main reading's tuned weights
(the weights are in the controllers' own coordinates; the gains follow the plant).

**Why the bounds differ from the frontier** (each is exact for something else):

- The linear bound is exact for the linearised model (see
  :func:`linear_bound_deg`); the nonlinear frontier differs by ``sin theta``
  against ``theta`` (gravity's torque grows more slowly than linearly, so the
  nonlinear frontier can be larger), the tilt-dependent inertia, and on ice by
  the saturation of traction at ``mu_peak ~ 0.043`` (the linear model's traction
  grows without bound with slip, so there the linear bound is optimistic).
- Constant maximum current only asks that the tilt reach zero, not that the
  robot stop there; for the linear model it gives the linear bound exactly
  (the unstable mode changes sign); for the nonlinear model it agreed with the
  frontier to within 0.011 deg at every point of the fine grid (stopping costs
  almost nothing: once the rotor spins, the braking torque ``k i + b w``
  exceeds the accelerating one ``k i - b w``).
- A controller uses less than every admissible input, so it can only be lower;
  ``tests/test_frontier.py`` checks that on a small grid.

**Two sessions, one computation.**  The reproduction (``nox -s reproduce_paper``) computes every named reading
(which its claims and page 1 need: could any input meet the paper's claim under this reading?) and the coarse map
(:data:`~study.common.frontier.grid.COARSE_GRID`), into ``reports/out/reproduce_paper/frontier.json``; the envelope
session (``nox -s envelope``) the fine map (:data:`~study.common.frontier.grid.FINE_GRID`: the bisection cross-check
and the controllers at every point), into ``reports/out/envelope/frontier.json``, in the same record format::

    records = compute_frontier(COARSE_GRID, engine, main_interpretation=main)   # list of dicts, RECORD_KEYS
    marks = named_reading_points(main, grid=COARSE_GRID)   # where each named reading sits on the map
    notes = disagreements(records)            # bounds that differ from the frontier by > 5 %, with the reason

Modules: :mod:`~study.common.frontier.grid` (the grids), :mod:`~study.common.frontier.bounds` (the cross-checks and
the controllers' search), :mod:`~study.common.frontier.tasks` (one task, and a grid's task list),
:mod:`~study.common.frontier.compute` (the whole computation and what is read off it).

Record fields: ``peak_drive_torque_Nm``, ``gear_friction_scale``,
``drive_gear_friction_Nms`` (``= scale x 2.8``), ``surface`` (``"ice"`` or
``"frictionless"``), ``actuators`` (``"drive"`` or ``"drive+rw"``),
``controller`` (``"any_input"``, ``"linear_bound"``, ``"constant_max_current"``
or a controller name), ``max_recovered_tilt_deg`` (None: the computation
failed), ``method`` (:data:`OCP_METHOD`, :data:`OCP_BISECTION_METHOD`,
:data:`LINEAR_METHOD`, :data:`CONSTANT_METHOD`, :data:`CONTROLLER_METHOD`),
``interpretation`` (the named reading computed on its own plant, or None for a
grid point), ``at_cap``, ``constraints`` and ``limits``.  On a grid without ``grid_controllers`` the controllers are
searched at the named readings only.

**With physics** (issue 20).  Beside each any-input record of the paper's model
(``constraints == []``) the named readings, on no-slip ground too, and the grid's row
at Table 1's gear friction (:data:`CONSTRAINED_SCALES`) have a second record with
the physical constraints of :mod:`twr.recoverability` that apply on the surface
(``constraints``: ``lift_off`` and ``wheel_speed``; on no-slip ground also
``friction``) and their numbers in ``limits`` (:func:`limits_of`: a reading's own
no-load speed; on the grid the main reading's drive scaled to the grid point's
torque).  The constrained optimum comes through relaxations
(:func:`twr.recoverability.solve_constrained`): the unconstrained optimum where it
keeps the constraints, else the compiled problem with its wheel-speed rows, else the
problem with every row in the CasADi VM.  Why not every grid point: a point where a
limit binds costs a constrained solve, and the Table-1 row already shows where the
wheel-speed limit (which falls as 1 / torque) starts to bind.  No-slip ground is
computed at the main reading only (:data:`NAMED_SURFACES`), in the VM: there the
floor's friction (mu_max = 1) binds under no named reading (a lean the friction cone
allows reaches the 44 deg cap; ``tests/test_frontier.py`` shows it bind at mu_max = 0.3)
and the wheel speed binds as on ice, so each further reading would cost two VM solves
for nothing new.
"""

from study.common.frontier.bounds import (
    CONTROLLER_ACTUATORS,
    constant_current_deg,
    controller_recovered_tilt,
    linear_bound_deg,
    reduced_linear_model,
)
from study.common.frontier.compute import CHOICES, compute_frontier, disagreements, named_reading_points, sort_records
from study.common.frontier.grid import COARSE_GRID, FINE_GRID, QUICK_GRID, FrontierGrid
from study.common.frontier.tasks import (
    CONSTRAINED_SCALES,
    FRONTIER_SURFACES,
    NAMED_SURFACES,
    RECORD_KEYS,
    frontier_tasks,
    limits_of,
    run_task,
)
from twr.actuators import DRIVE_GEAR_FRICTION_AT_SCALE_1, grid_plant

__all__ = [
    "CHOICES",
    "COARSE_GRID",
    "CONSTRAINED_SCALES",
    "CONTROLLER_ACTUATORS",
    "DRIVE_GEAR_FRICTION_AT_SCALE_1",
    "FINE_GRID",
    "FRONTIER_SURFACES",
    "FrontierGrid",
    "NAMED_SURFACES",
    "QUICK_GRID",
    "RECORD_KEYS",
    "compute_frontier",
    "constant_current_deg",
    "controller_recovered_tilt",
    "disagreements",
    "frontier_tasks",
    "grid_plant",
    "limits_of",
    "linear_bound_deg",
    "named_reading_points",
    "reduced_linear_model",
    "run_task",
    "sort_records",
]
