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
  frontier to within 0.011 deg at every point of the full grid (stopping costs
  almost nothing: once the rotor spins, the braking torque ``k i + b w``
  exceeds the accelerating one ``k i - b w``).
- A controller uses less than every admissible input, so it can only be lower;
  ``tests/test_frontier.py`` checks that on the quick grid.

:func:`compute_frontier` returns one record per point; the paper helper's
session writes them to ``reports/out/reproduce_paper/frontier.json``::

    records = compute_frontier(quick=args.quick, main_interpretation=main)   # list of dicts, RECORD_KEYS
    marks = named_reading_points(main)        # where each named reading sits on the map
    notes = disagreements(records)            # bounds that differ from the frontier by > 5 %, with the reason

Record fields: ``peak_drive_torque_Nm``, ``gear_friction_scale``,
``drive_gear_friction_Nms`` (``= scale x 2.8``), ``surface`` (``"ice"`` or
``"frictionless"``), ``actuators`` (``"drive"`` or ``"drive+rw"``),
``controller`` (``"any_input"``, ``"linear_bound"``, ``"constant_max_current"``
or a controller name), ``max_recovered_tilt_deg`` (None: the computation
failed), ``method`` (:data:`OCP_METHOD`, :data:`OCP_BISECTION_METHOD`,
:data:`LINEAR_METHOD`, :data:`CONSTANT_METHOD`, :data:`CONTROLLER_METHOD`),
``interpretation`` (the named reading computed on its own plant, or None for a
grid point), ``at_cap``, ``constraints`` and ``limits``.  ``--quick`` computes the any-input frontier and the
bounds on the coarse grid and the controllers at the named readings only.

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

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Sequence
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from study.common.recovery import largest_recovered_tilt
from twr.actuators import DRIVE_GEAR_FRICTION_AT_SCALE_1, grid_plant  # the grid plant, shared with the envelope
from twr.interpretation import INTERPRETATIONS, get_interpretation, resolve
from twr.linearize import linearize
from twr.lqr import design, tuned_weights
from twr.params import PlantParams
from twr.recoverability import (
    FALL_DEG,
    TILT_CAP_DEG,
    Actuators,
    Case,
    FrontierOCP,
    OCPSettings,
    applicable_constraints,
    bisect_frontier,
    frontier_ocp,
    interval_functions,
    linear_frontier_deg,
    model_vector,
    solve_constrained,
    solve_frontier,
)
from twr.simulate import SimConfig
from twr.surfaces import get_surface
from twr.validity import ValidityLimits, limits_for

__all__ = [
    "PEAK_DRIVE_TORQUES_NM",
    "GEAR_FRICTION_SCALES",
    "QUICK_PEAK_DRIVE_TORQUES_NM",
    "QUICK_GEAR_FRICTION_SCALES",
    "FRONTIER_SURFACES",
    "NAMED_SURFACES",
    "CONSTRAINED_SCALES",
    "DRIVE_GEAR_FRICTION_AT_SCALE_1",
    "CONTROLLER_ACTUATORS",
    "RECORD_KEYS",
    "CHOICES",
    "grid_plant",
    "limits_of",
    "linear_bound_deg",
    "constant_current_deg",
    "controller_recovered_tilt",
    "named_reading_points",
    "disagreements",
    "compute_frontier",
]

PEAK_DRIVE_TORQUES_NM: tuple[float, ...] = (7.5, 15.0, 30.0, 45.0, 60.0, 90.0, 180.0)
GEAR_FRICTION_SCALES: tuple[float, ...] = (0.0, 0.01, 0.03, 0.1, 0.3, 1.0)
QUICK_PEAK_DRIVE_TORQUES_NM: tuple[float, ...] = (15.0, 60.0, 180.0)
QUICK_GEAR_FRICTION_SCALES: tuple[float, ...] = (0.0, 1.0)
FRONTIER_SURFACES: tuple[str, ...] = ("ice", "frictionless")
"""The map's surfaces (the paper's low-traction ground)."""
NAMED_SURFACES: tuple[str, ...] = ("no_slip",) + FRONTIER_SURFACES
"""Where the named readings are computed: on no-slip ground the main reading only (module docstring)."""
CONSTRAINED_SCALES: tuple[float, ...] = (1.0,)
"""Gear-friction scales of the grid rows that also get the constrained frontier (Table 1's friction), besides every
named reading: the row on which the named readings lie, across every torque, shows where the wheel-speed limit
(which falls as 1/torque) starts to bind; the other rows would cost a constrained solve per point where it binds."""
ACTUATOR_SETS: tuple[Actuators, ...] = ("drive", "drive+rw")

CONTROLLER_ACTUATORS: dict[str, Actuators] = {
    "baseline": "drive",
    "low_friction": "drive",
    "reaction_wheel": "drive+rw",
}

RECORD_KEYS: tuple[str, ...] = (
    "peak_drive_torque_Nm",
    "gear_friction_scale",
    "drive_gear_friction_Nms",
    "surface",
    "actuators",
    "controller",
    "max_recovered_tilt_deg",
    "method",
    "interpretation",
    "at_cap",
    "constraints",
    "limits",
)
"""Keys of every record of :func:`compute_frontier` (``interpretation``: the named reading, or None on the grid;
``at_cap``: the value is the search cap of 44 deg, so the true limit is at least that; ``constraints``: the
physical constraints of :data:`twr.recoverability.CONSTRAINTS` the any-input frontier was computed under, empty for
the paper's model and for every bound and controller; ``limits``: their numbers, ``mu_max_floor`` and
``no_load_wheel_speed_rad_s`` (:func:`limits_of`), None without constraints)."""

CHOICES: dict[str, str] = {
    "end_condition": (
        "Recovered means brought to an upright equilibrium: tilt and tilt rate zero, both output torques zero with "
        "currents inside their limits (gear friction cancelled by current) and, on ice, no slip, so the robot stays "
        "upright with constant currents. For the drive alone the idle RW must be at rest relative to the body (its "
        "drag would tilt it again; it decays within I_R/b_R = 0.07 s)."
    ),
    "horizon": (
        "2.5 s (25 unstable time constants) in 50 intervals of 50 ms with the currents held, 4 RK4 steps each: "
        "25 ms intervals and a 4 s horizon change the frontier by < 0.02 deg (tested at the hardest point, ice with "
        "a lossless 45 N m drive, where a 1.5 s horizon lost 0.33 deg: traction limits how fast the robot stops); "
        "at the frontier the currents sit at their limits until the unstable mode is cancelled."
    ),
    "search_range": (
        "0 to 44 deg, the range of the recovery search; every trajectory stays within the 45 deg fall threshold."
    ),
    "maximisation": (
        "The initial tilt is a decision variable that IPOPT maximises (one NLP per point, warm-started along the "
        "torque axis); bisection on feasibility problems at fixed tilt (bracket -0.8/+1 deg, both ends checked) "
        "cross-checks it at 45 N m with friction scale 1 on the full grid, on both surfaces for both actuator sets "
        "(agreement within 0.013 deg at 15, 45 and 90 N m, and within 0.04 deg on a whole-row check)."
    ),
    "grid_plant": (
        "The main reading's plant with the grid point's drive: k_drive = T_peak / 5 A, b_drive = scale x 2.8 N m s/rad "
        "(two trains of Table 1's 1.4); the RW as in the main reading (30 N m, 0.7 N m s/rad), friction on the "
        "relative speed."
    ),
    "grid_controllers": (
        "On a grid plant each controller is the LQR of twr.lqr designed for that plant with the main reading's "
        "tuned weights: the weights live in the controller's own coordinates, the gains follow the plant."
    ),
    "named_readings": (
        "Each named reading is also computed on its own plant with its own tuned weights (interpretation set)."
    ),
    "controller_search": (
        "the shared recovery search (not fallen, within 1 deg after 10 s at 1 kHz, 0.1 deg bisection), "
        "searched up to the any-input frontier + 1 deg: a controller recovering there would show it exceeds the "
        "frontier."
    ),
    "constant_current": (
        "Maximal currents held from rest (RK4, 5 ms, 2 s); counted as reaching upright when the tilt reaches zero "
        "before 45 deg; it ignores stopping there."
    ),
    "linear_bound": (
        "The exact limit of the model linearised upright (left eigenvector of the unstable mode, maximal currents): "
        "it includes the rotor spin-up through gear friction and, on ice, the traction slope at zero slip."
    ),
    "rounding": "Tilts are rounded to 1e-3 deg so that result files are byte-identical across machines.",
    "constraints": (
        "With physics, the wheels keep contact (N >= 0), on no-slip ground the friction stays within the floor's "
        "mu_max = 1 (twr.validity.MU_MAX_FLOOR) and the wheel speed relative to the body within the drive's no-load "
        "speed (twr.validity.limits_for), imposed at every 12.5 ms RK4 substep with the interval's current; the "
        "back-EMF's current window below the no-load speed is not imposed (the limit is the one twr.validity checks)."
    ),
    "grid_limits": (
        "A grid point's drive keeps the main reading's 72 V supply and 5 A limit, so its no-load speed is the main "
        "reading's times its peak torque over the grid point's (720 W / T_peak rad/s for two motors)."
    ),
    "constrained_points": (
        "The constrained frontier at every named reading (also on no-slip ground) and on the grid row at Table 1's "
        "gear friction; where the unconstrained optimum keeps the constraints it is the constrained optimum too."
    ),
}
"""Every interpretation choice of the frontier computation, with its reason (for the report)."""

SIM = SimConfig()  # the study's runs: 10 s at 1 kHz, RK4, fall at 45 deg
_DIGITS = 3  # tilts are rounded to 1e-3 deg so that result files are byte-identical across machines


def reduced_linear_model(p: PlantParams, surface: str) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` upright on ``(theta, x_dot, theta_dot, phi_dot, omega)`` (``x``, ``phi`` do not enter)."""
    lin = linearize(p, get_surface(surface))
    idx = [1, 3, 4, 5, 6]
    return lin.A[np.ix_(idx, idx)], lin.B[idx]


def linear_bound_deg(p: PlantParams, surface: str, actuators: Actuators) -> float:
    r"""The exact frontier of the model linearised upright (deg; may exceed the nonlinear range).

    Derivation.  Linearised, ``r_dot = A r + B u`` has one unstable eigenvalue
    ``lambda`` (the body falling); let ``l`` be its left eigenvector
    (``l A = lambda l``).  The mode ``m = l r`` obeys ``m_dot = lambda m + l B u``,
    so ``m(t) e^{-lambda t} = m_0 + int_0^t e^{-lambda s} l B u(s) ds``.  The
    trajectory stays bounded (and so can reach upright) only if the integral
    reaches ``-m_0``; with ``|u_j| <= i_j`` it is at most
    ``sum_j |l B_j| i_j / lambda`` in size, attained by constant maximal currents.
    From rest at ``theta_0``, ``m_0 = l_theta theta_0``, so::

        theta_max = sum_j |l B_j| i_j / (lambda |l_theta|).

    The other modes are stable or marginal (momentum, a lossless wheel's speed),
    so the condition is also sufficient (null controllability with bounded
    inputs).  ``l`` carries everything the linear model knows: the wheel's
    spin-up through gear friction, the friction's coupling to the body rate and,
    on ice, the traction slope.  For the frictionless body with one actuator of
    torque constant ``k``, gear friction ``b`` and rotor inertia ``I``, neglecting
    the body rate in the friction speed, it reduces to the time-weighted
    capacity of :func:`study.reproduce_paper.budget.budget`: ``theta_max = k i I / ((b + lambda I) J lambda)``.
    """
    return linear_frontier_deg(p, surface, actuators)  # the one implementation (start, push and COM offset zero)


@lru_cache(maxsize=16)
def _rollout(
    surface: str, actuators: Actuators, friction_speed: str, step_s: float = 0.005, duration_s: float = 2.0
) -> ca.Function:
    """``theta`` at every step of the plant under constant currents: ``(r0, u, model) -> (1, n)``."""
    step = interval_functions(surface, 2 if actuators == "drive+rw" else 1, friction_speed, step_s, 1).step
    acc = step.mapaccum("cc_roll", int(round(duration_s / step_s)))
    r0, u, m = ca.MX.sym("r0", 5), ca.MX.sym("u", step.size1_in(1)), ca.MX.sym("m", step.size1_in(2))
    return ca.Function("cc_tilt", [r0, u, m], [acc(r0, u, m)[0, :]])


def constant_current_deg(p: PlantParams, surface: str, actuators: Actuators, *, tol_deg: float = 0.01) -> float:
    """Largest tilt (deg, up to the cap) from which the maximal currents held from rest bring the tilt to zero.

    RK4 with 5 ms steps over 2 s; "reaches zero" means ``theta <= 0`` at a step
    before ``|theta|`` exceeds 45 deg.  Bisection on the tilt (the outcome is
    monotone in it: a larger tilt only adds gravity torque).
    """
    roll = _rollout(surface, actuators, p.friction_speed)
    m = model_vector(p, surface)
    u = np.array([p.i_max_drive, p.i_max_rw])[: 2 if actuators == "drive+rw" else 1]
    fall = math.radians(FALL_DEG)

    def reaches(th_deg: float) -> bool:
        r0 = np.array([math.radians(th_deg), 0, 0, 0, 0])
        th = np.asarray(roll(r0, u, m)).ravel()
        down = np.flatnonzero(th <= 0.0)
        if down.size == 0:
            return False
        return bool(np.all(np.abs(th[: down[0]]) < fall))

    if reaches(TILT_CAP_DEG):
        return TILT_CAP_DEG
    lo, hi = 0.0, TILT_CAP_DEG
    while hi - lo > tol_deg:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if reaches(mid) else (lo, mid)
    return lo


def controller_recovered_tilt(
    p: PlantParams, surface: str, controller: str, weights_from: str, max_deg: float = TILT_CAP_DEG
) -> float | None:
    """:func:`study.common.recovery.largest_recovered_tilt` of an LQR designed for ``p`` with stored weights.

    None if no LQR exists for the plant.
    """
    try:
        ctrl = design(controller, p, tuned_weights(weights_from, controller)).feedback()
    except (ValueError, np.linalg.LinAlgError, ArithmeticError) as exc:  # no stabilising Riccati solution
        del exc
        return None
    return largest_recovered_tilt(p, get_surface(surface), ctrl, SIM, max_deg=max_deg)


def named_reading_points(
    main_interpretation: str = "motor_side", interpretations: Iterable[str] | None = None
) -> list[dict[str, Any]]:
    """Where each named reading sits on the map: its peak drive torque and gear-friction scale.

    ``differs_from_grid_plant`` lists the plant fields, other than the drive's
    torque constant and gear friction, in which the reading differs from the
    grid plant (the main reading with the grid point's drive), e.g. the
    ``literal`` reading's RW and friction speed; ``on_grid`` is whether the
    point lies inside the grid's range.
    """
    main = resolve(main_interpretation)
    out = []
    for name in interpretations if interpretations is not None else sorted(INTERPRETATIONS):
        p = resolve(get_interpretation(name))
        scale = p.b_drive / DRIVE_GEAR_FRICTION_AT_SCALE_1
        differs = [
            f.name
            for f in dataclasses.fields(PlantParams)
            if f.name not in ("k_drive", "b_drive") and getattr(p, f.name) != getattr(main, f.name)
        ]
        out.append(
            {
                "interpretation": name,
                "peak_drive_torque_Nm": p.max_drive_torque,
                "gear_friction_scale": scale,
                "drive_gear_friction_Nms": p.b_drive,
                "rw_peak_torque_Nm": p.max_rw_torque,
                "friction_speed": p.friction_speed,
                "differs_from_grid_plant": differs,
                "on_grid": bool(
                    min(PEAK_DRIVE_TORQUES_NM) <= p.max_drive_torque <= max(PEAK_DRIVE_TORQUES_NM)
                    and min(GEAR_FRICTION_SCALES) <= scale <= max(GEAR_FRICTION_SCALES)
                ),
            }
        )
    return out


# ---------------------------------------------------------------------------- tasks (one per map_fn item)
Task = tuple[str, ...]


def _record(
    p: PlantParams,
    surface: str,
    actuators: str,
    controller: str,
    value: float | None,
    method: str,
    interpretation: str | None,
    constraints: Sequence[str] = (),
    limits: ValidityLimits | None = None,
) -> dict[str, Any]:
    tilt = None if value is None else round(float(value), _DIGITS)
    return {
        "peak_drive_torque_Nm": round(p.max_drive_torque, 9),
        "gear_friction_scale": round(p.b_drive / DRIVE_GEAR_FRICTION_AT_SCALE_1, 9),
        "drive_gear_friction_Nms": round(p.b_drive, 9),
        "surface": surface,
        "actuators": actuators,
        "controller": controller,
        "max_recovered_tilt_deg": tilt,
        "method": method,
        "interpretation": interpretation,
        "at_cap": bool(tilt is not None and tilt >= TILT_CAP_DEG - 1e-6),
        "constraints": list(constraints),
        "limits": None if not constraints or limits is None else {
            k: (None if v is None else round(float(v), 9)) for k, v in limits.record().items()
        },
    }


OCP_METHOD = "ocp_max_tilt"
OCP_BISECTION_METHOD = "ocp_bisection"
LINEAR_METHOD = "linear_unstable_mode_impulse"
CONSTANT_METHOD = "constant_max_current_rk4"
CONTROLLER_METHOD = "recovery_bisection_sim"


def _plants(task: dict[str, Any]) -> list[tuple[PlantParams, str | None]]:
    if task["interpretation"] is not None:
        return [(resolve(task["interpretation"]), task["interpretation"])]
    main = resolve(task["main"])
    return [(grid_plant(main, T, task["scale"]), None) for T in task["torques"]]


def limits_of(p: PlantParams, conf: str | None, main: str) -> ValidityLimits:
    """The physical limits of a frontier plant: a named reading's own (:func:`twr.validity.limits_for`); on the grid,
    the main reading's drive scaled to the grid point's torque.

    The grid's drive keeps the main reading's supply and current limit, so its back-EMF constant (equal to the torque
    constant in SI units) scales with the peak torque and the no-load speed falls as ``1 / T_peak``:
    ``w_0 = w_0,main x T_peak,main / T_peak`` (72 V, two motors, 5 A: ``w_0 T_peak = 720 W`` in both the ``geared``
    and ``motor_side`` readings; a motor's stall torque times its no-load speed is fixed by its supply and its
    current limit).
    """
    if conf is not None:
        return limits_for(conf)
    ref = limits_for(main)
    w0 = ref.no_load_wheel_speed_rad_s
    scaled = None if w0 is None else w0 * resolve(main).max_drive_torque / p.max_drive_torque
    return ValidityLimits(mu_max_floor=ref.mu_max_floor, no_load_wheel_speed_rad_s=scaled)


def run_task(task: dict[str, Any]) -> list[dict[str, Any]]:
    """One row of the grid (increasing torque, warm-started) or one named reading, on one surface.

    For each plant: the any-input frontier and both bounds for each actuator set
    (with ``task["constrained"]`` also the frontier under the surface's physical
    constraints, :func:`twr.recoverability.solve_constrained`; without ``task["bounds"]`` no bounds),
    then each controller's largest recovered tilt, searched up to the frontier of
    its actuators plus :data:`CONTROLLER_BRACKET_DEG` (so a controller above the
    frontier would be found, and the search is shorter).  Pure and deterministic.
    """
    surface = task["surface"]
    out: list[dict[str, Any]] = []
    plants = _plants(task)
    # the grid's problems are compiled (many solves); a named reading with another friction speed, no-slip ground
    # (named readings only) and the constraint rows (a few solves each) are solved in the VM
    native = surface in FRONTIER_SURFACES and (
        task["interpretation"] is None or plants[0][0].friction_speed == resolve(task["main"]).friction_speed
    )
    constrained = bool(task.get("constrained", False))
    with_bounds = bool(task.get("bounds", True))
    names = applicable_constraints(surface)
    frontier: dict[tuple[int, str], float] = {}
    for actuators in ACTUATOR_SETS:
        fs = plants[0][0].friction_speed
        ocp = frontier_ocp(surface, actuators, fs, OCPSettings(), native)

        def physical(actuators: Actuators = actuators, fs: str = fs) -> FrontierOCP:
            return frontier_ocp(surface, actuators, fs, OCPSettings(), PHYSICAL_NATIVE, physical=True)

        w = None
        for i, (p, conf) in enumerate(plants):
            sol = solve_frontier(ocp, p, w)
            if sol.success:
                w = sol.w
                frontier[i, actuators] = sol.max_tilt_deg
            out.append(
                _record(p, surface, actuators, "any_input", sol.max_tilt_deg if sol.success else None, OCP_METHOD, conf)
            )
            if constrained:
                case = Case(p, constraints=names, limits=limits_of(p, conf, task["main"]))
                con = solve_constrained(ocp, physical, case, sol)
                out.append(_record(p, surface, actuators, "any_input", con.max_tilt_deg if con.success else None,
                                   OCP_METHOD, conf, names, case.limits))
            if not with_bounds:
                continue
            if task["bisect"] and p.max_drive_torque in BISECTION_TORQUES_NM and sol.success:
                # a bracket around the maximised tilt, off-centre so that no midpoint is the maximised value itself;
                # both ends are checked (see bisect_frontier)
                lo, hi = max(0.0, sol.max_tilt_deg - 0.8), min(TILT_CAP_DEG, sol.max_tilt_deg + 1.0)
                value = bisect_frontier(ocp, p, tol_deg=0.05, lo_deg=lo, hi_deg=hi, w0=sol.w)
                out.append(_record(p, surface, actuators, "any_input", value, OCP_BISECTION_METHOD, conf))
            out.append(
                _record(
                    p, surface, actuators, "linear_bound", linear_bound_deg(p, surface, actuators), LINEAR_METHOD, conf
                )
            )
            out.append(
                _record(
                    p,
                    surface,
                    actuators,
                    "constant_max_current",
                    constant_current_deg(p, surface, actuators),
                    CONSTANT_METHOD,
                    conf,
                )
            )
    weights_from = task["interpretation"] or task["main"]
    for name in task["controllers"]:
        act = CONTROLLER_ACTUATORS[name]
        for i, (p, conf) in enumerate(plants):
            top = min(TILT_CAP_DEG, frontier.get((i, act), TILT_CAP_DEG) + CONTROLLER_BRACKET_DEG)
            out.append(
                _record(
                    p,
                    surface,
                    act,
                    name,
                    controller_recovered_tilt(p, surface, name, weights_from, top),
                    CONTROLLER_METHOD,
                    conf,
                )
            )
    return out


PHYSICAL_NATIVE = False
"""Whether the problems with the constraint rows are compiled: not by default, since the session solves a few dozen
of them (each 0.2-1 s in the CasADi VM), against several tens of seconds per problem to compile."""

BISECTION_TORQUES_NM: tuple[float, ...] = (45.0,)
"""Peak drive torques at which the full grid's friction-scale-1 row is cross-checked by bisection."""

CONTROLLER_BRACKET_DEG = 1.0
"""A controller's search goes up to the any-input frontier plus this (deg)."""


def _tasks(
    quick: bool,
    main_interpretation: str,
    named: Sequence[str],
    controllers: Sequence[str],
    bisect_scales: Sequence[float],
    grid_controllers: bool,
) -> list[dict[str, Any]]:
    torques = QUICK_PEAK_DRIVE_TORQUES_NM if quick else PEAK_DRIVE_TORQUES_NM
    scales = QUICK_GEAR_FRICTION_SCALES if quick else GEAR_FRICTION_SCALES
    tasks: list[dict[str, Any]] = []
    for surface in NAMED_SURFACES:
        on_map = surface in FRONTIER_SURFACES
        for scale in scales if on_map else ():
            tasks.append(
                {
                    "surface": surface,
                    "scale": scale,
                    "torques": torques,
                    "main": main_interpretation,
                    "interpretation": None,
                    "bisect": scale in bisect_scales,
                    # the controllers' searches dominate the cost: optional on the grid
                    "controllers": tuple(controllers) if grid_controllers else (),
                    "constrained": scale in CONSTRAINED_SCALES,
                    "bounds": True,
                }
            )
        for conf in named if on_map else [n for n in named if n == main_interpretation]:
            tasks.append(
                {
                    "surface": surface,
                    "scale": None,
                    "torques": (),
                    "main": main_interpretation,
                    "interpretation": conf,
                    "bisect": False,
                    # no-slip ground: the any-input frontier with and without the constraints only (the paper's
                    # controllers on no-slip ground are the reproduction's Sec. 3 runs)
                    "controllers": tuple(controllers) if on_map else (),
                    "constrained": True,
                    "bounds": on_map,
                }
            )
    # slowest first (so that a pool's workers finish together): the tasks solved in the CasADi VM (a named reading
    # whose friction speed differs from the main one, no-slip ground); then ice before frictionless
    main_speed = resolve(main_interpretation).friction_speed
    tasks.sort(
        key=lambda t: (
            t["surface"] in FRONTIER_SURFACES
            and (t["interpretation"] is None or resolve(t["interpretation"]).friction_speed == main_speed),
            t["surface"] != "ice",
        )
    )
    return tasks


def disagreements(records: Sequence[dict[str, Any]], rel_tol: float = 0.05) -> list[dict[str, Any]]:
    """Where a bound or the bisection differs from the any-input frontier by more than ``rel_tol``, and why.

    One entry per such point with both values and a reason chosen from what
    differs between the two computations (see the module docstring): the search
    cap, ice's saturating traction, the nonlinear gravity torque, the extra cost
    of stopping, or (bisection) a local optimum of the maximisation.
    """
    key = ("surface", "actuators", "interpretation", "peak_drive_torque_Nm", "gear_friction_scale")
    frontier = {
        tuple(r[k] for k in key): r
        for r in records
        if r["controller"] == "any_input" and r["method"] == OCP_METHOD and not r.get("constraints")
    }
    out = []
    for r in records:
        if r["controller"] not in ("linear_bound", "constant_max_current") and r["method"] != OCP_BISECTION_METHOD:
            continue
        if r.get("constraints"):
            continue
        ref = frontier.get(tuple(r[k] for k in key))
        if ref is None or ref["max_recovered_tilt_deg"] is None or r["max_recovered_tilt_deg"] is None:
            continue
        f, v = ref["max_recovered_tilt_deg"], r["max_recovered_tilt_deg"]
        if abs(v - f) <= rel_tol * max(f, 1e-9):
            continue
        if r["method"] == OCP_BISECTION_METHOD:
            why = (
                "the maximisation stopped at a local optimum below a feasible tilt"
                if v > f
                else "a feasibility solve failed to converge below the maximised tilt"
            )
        elif ref["at_cap"] and v > f:
            why = "the frontier is at the 44 deg search cap; the bound has no cap"
        elif r["controller"] == "linear_bound" and r["surface"] != "frictionless" and v > f:
            why = (
                "the linear model's traction grows without bound with slip; Eq. 2's saturates "
                "(mu_peak 0.043 on ice), so the linear limit is optimistic"
            )
        elif r["controller"] == "linear_bound" and v < f:
            why = (
                "gravity's torque a g sin(theta) grows more slowly than the linear a g theta, so large tilts are easier"
            )
        elif r["controller"] == "linear_bound":
            why = "the nonlinear model's tilt-dependent inertia and rate terms make large tilts harder than linearised"
        elif v > f:
            why = "constant current only has to bring the tilt to zero; stopping the robot there costs the difference"
        else:
            why = "a varying input does better than a constant one (e.g. the drive and the RW timed apart)"
        out.append(
            {
                **{k: r[k] for k in key},
                "controller": r["controller"],
                "method": r["method"],
                "value_deg": v,
                "any_input_deg": f,
                "reason": why,
            }
        )
    return out


def compute_frontier(
    quick: bool = False,
    map_fn: Callable[..., Iterable[Any]] | None = None,
    *,
    main_interpretation: str = "motor_side",
    named: Sequence[str] | None = None,
    controllers: Sequence[str] = tuple(CONTROLLER_ACTUATORS),
    grid_controllers: bool | None = None,
) -> list[dict[str, Any]]:
    """Every frontier record of the grid and the named readings (see :data:`RECORD_KEYS`).

    Parameters
    ----------
    quick
        The coarse grid (peak torques 15, 60, 180 N m x friction scales 0, 1) instead of the full one.
    map_fn
        ``map``-like function that runs the independent tasks; the default is the
        project's campaign engine (:class:`study.campaign.Engine`, a local Dask
        cluster with one worker per core; pass an engine on an existing cluster to
        use that).  The result does not depend on it: each task is deterministic and
        warm-starts only within itself.
    main_interpretation
        The reading whose plant (RW, friction speed, body) and tuned weights the grid uses.
    named
        Named readings computed on their own plants (``interpretation`` in the records);
        default: all of :data:`twr.interpretation.INTERPRETATIONS`.
    controllers
        Controllers whose largest recovered tilt is computed.
    grid_controllers
        Whether the controllers are also searched on the grid (not only at the named
        readings); default: on the full grid, not with ``quick``.  They take about
        85 % of the full grid's time.

    Returns
    -------
    list of dict
        Sorted by surface, actuators, controller, method, interpretation, torque, friction scale.
    """
    get_interpretation(main_interpretation)
    named = sorted(INTERPRETATIONS) if named is None else list(named)
    for name in named:
        get_interpretation(name)
    for c in controllers:
        if c not in CONTROLLER_ACTUATORS:
            raise KeyError(f"unknown controller {c!r}; known: {sorted(CONTROLLER_ACTUATORS)}")
    if grid_controllers is None:
        grid_controllers = not quick
    tasks = _tasks(
        quick,
        main_interpretation,
        named,
        controllers,
        bisect_scales=() if quick else (1.0,),
        grid_controllers=grid_controllers,
    )
    if map_fn is None:  # the project's campaign engine: a local Dask cluster, one worker per core
        from study.campaign import Engine

        with Engine(progress=False) as engine:
            results = engine.map(run_task, tasks, batches_per_worker=max(1, len(tasks) // 2), name="frontier")
    else:
        results = list(map_fn(run_task, tasks))
    records = [r for rows in results for r in rows]
    records.sort(
        key=lambda r: (
            r["surface"],
            r["actuators"],
            r["controller"],
            r["method"],
            r["interpretation"] or "",
            r["peak_drive_torque_Nm"],
            r["gear_friction_scale"],
            r["constraints"],
        )
    )
    return records
