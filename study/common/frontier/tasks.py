"""The frontier's tasks: one grid row or one named reading on one surface, each a pure function of plain data.

:func:`frontier_tasks` lists the tasks of a grid and of the named readings; :func:`run_task` computes one of them
(the any-input frontier, with the physical constraints where asked, the cross-checks and the controllers' searches)
into records of :data:`RECORD_KEYS`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from study.common.frontier.bounds import (
    CONTROLLER_ACTUATORS,
    constant_current_deg,
    controller_recovered_tilt,
    linear_bound_deg,
)
from study.common.frontier.grid import FrontierGrid
from twr.actuators import DRIVE_GEAR_FRICTION_AT_SCALE_1, grid_plant  # the grid plant, shared with the envelope
from twr.interpretation import resolve
from twr.params import PlantParams
from twr.recoverability import (
    TILT_CAP_DEG,
    Actuators,
    Case,
    FrontierOCP,
    OCPSettings,
    applicable_constraints,
    bisect_frontier,
    frontier_ocp,
    solve_constrained,
    solve_frontier,
)
from twr.validity import ValidityLimits, limits_for

__all__ = ["FRONTIER_SURFACES", "NAMED_SURFACES", "CONSTRAINED_SCALES", "ACTUATOR_SETS", "RECORD_KEYS",
           "OCP_METHOD", "OCP_BISECTION_METHOD", "LINEAR_METHOD", "CONSTANT_METHOD", "CONTROLLER_METHOD",
           "BISECTION_TORQUES_NM", "CONTROLLER_BRACKET_DEG", "PHYSICAL_NATIVE", "limits_of", "run_task",
           "frontier_tasks"]

FRONTIER_SURFACES: tuple[str, ...] = ("ice", "frictionless")
"""The map's surfaces (the paper's low-traction ground)."""
NAMED_SURFACES: tuple[str, ...] = ("no_slip",) + FRONTIER_SURFACES
"""Where the named readings are computed: on no-slip ground the main reading only (module docstring)."""
CONSTRAINED_SCALES: tuple[float, ...] = (1.0,)
"""Gear-friction scales of the grid rows that also get the constrained frontier (Table 1's friction), besides every
named reading: the row on which the named readings lie, across every torque, shows where the wheel-speed limit
(which falls as 1/torque) starts to bind; the other rows would cost a constrained solve per point where it binds."""
ACTUATOR_SETS: tuple[Actuators, ...] = ("drive", "drive+rw")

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

_DIGITS = 3  # tilts are rounded to 1e-3 deg so that result files are byte-identical across machines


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
"""Peak drive torques at which a grid's rows in ``FrontierGrid.bisect_scales`` are cross-checked by bisection (the fine
grid: Table 1's friction)."""

CONTROLLER_BRACKET_DEG = 1.0
"""A controller's search goes up to the any-input frontier plus this (deg)."""



def frontier_tasks(
    grid: FrontierGrid | None,
    main_interpretation: str,
    named: Sequence[str],
    controllers: Sequence[str],
) -> list[dict[str, Any]]:
    """The tasks of :func:`run_task` for a grid's rows and the named readings, slowest first.

    Parameters
    ----------
    grid
        The map (one task per surface of :data:`FRONTIER_SURFACES` and gear-friction scale, every torque in it,
        warm-started along the torque axis); None: the named readings only.
    main_interpretation
        The reading whose plant and tuned weights the grid uses.
    named
        Readings computed on their own plants: on ice and frictionless ground with the bounds and ``controllers``;
        on no-slip ground (the main reading only) the any-input frontier with and without the constraints.
    controllers
        The paper controllers searched at the named readings, and on the grid if ``grid.grid_controllers``.

    Returns
    -------
    list of dict
        One task per item; the order is the cost's (the tasks solved in the CasADi VM first), so that the engine's
        workers finish together.  The result of :func:`run_task` does not depend on it.
    """
    tasks: list[dict[str, Any]] = []
    for surface in NAMED_SURFACES:
        on_map = surface in FRONTIER_SURFACES
        for scale in grid.gear_friction_scales if (on_map and grid is not None) else ():
            tasks.append(
                {
                    "surface": surface,
                    "scale": scale,
                    "torques": grid.peak_drive_torques_Nm,
                    "main": main_interpretation,
                    "interpretation": None,
                    "bisect": scale in grid.bisect_scales,
                    # the controllers' searches dominate the cost: optional on the grid
                    "controllers": tuple(controllers) if grid.grid_controllers else (),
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
