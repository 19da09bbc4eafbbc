"""The frontier over a grid and the named readings on the campaign engine (:func:`compute_frontier`), and what is
read off it: where the named readings sit on the map (:func:`named_reading_points`) and where a cross-check differs
from the frontier, with the reason (:func:`disagreements`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Sequence
from typing import Any

from study.common.frontier.bounds import CONTROLLER_ACTUATORS
from study.common.frontier.grid import FINE_GRID, FrontierGrid
from study.common.frontier.tasks import OCP_BISECTION_METHOD, OCP_METHOD, frontier_tasks, run_task
from twr.actuators import DRIVE_GEAR_FRICTION_AT_SCALE_1
from twr.interpretation import INTERPRETATIONS, get_interpretation, resolve
from twr.params import PlantParams

__all__ = ["CHOICES", "named_reading_points", "disagreements", "compute_frontier", "sort_records"]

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
        "cross-checks it at 45 N m with friction scale 1 on the fine grid, on both surfaces for both actuator sets "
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

"""Every interpretation choice of the frontier computation, with its reason (for the report)."""


def named_reading_points(
    main_interpretation: str = "motor_side", interpretations: Iterable[str] | None = None,
    grid: FrontierGrid = FINE_GRID,
) -> list[dict[str, Any]]:
    """Where each named reading sits on the map: its peak drive torque and gear-friction scale.

    ``differs_from_grid_plant`` lists the plant fields, other than the drive's
    torque constant and gear friction, in which the reading differs from the
    grid plant (the main reading with the grid point's drive), e.g. the
    ``literal`` reading's RW and friction speed; ``on_grid`` is whether the
    point lies inside ``grid``'s range.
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
                "on_grid": grid.contains(p.max_drive_torque, scale),
            }
        )
    return out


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




def sort_records(records: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Frontier records in the order of the result files: surface, actuators, controller, method, interpretation,
    torque, friction scale, constraints."""
    return sorted(
        records,
        key=lambda r: (
            r["surface"],
            r["actuators"],
            r["controller"],
            r["method"],
            r["interpretation"] or "",
            r["peak_drive_torque_Nm"],
            r["gear_friction_scale"],
            r["constraints"],
        ),
    )


def compute_frontier(
    grid: FrontierGrid | None,
    map_fn: Callable[..., Iterable[Any]] | None = None,
    *,
    main_interpretation: str = "motor_side",
    named: Sequence[str] | None = None,
    controllers: Sequence[str] = tuple(CONTROLLER_ACTUATORS),
) -> list[dict[str, Any]]:
    """Every frontier record of a grid and the named readings (see :data:`~study.common.frontier.tasks.RECORD_KEYS`).

    Parameters
    ----------
    grid
        The map (:data:`~study.common.frontier.grid.FINE_GRID` in the envelope session,
        :data:`~study.common.frontier.grid.COARSE_GRID` in the reproduction); None: the named readings only.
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
        default: all of :data:`twr.interpretation.INTERPRETATIONS`; ``()``: none.
    controllers
        Controllers whose largest recovered tilt is computed (at the named readings, and on the grid if
        ``grid.grid_controllers``).

    Returns
    -------
    list of dict
        Sorted by :func:`sort_records`.
    """
    if grid is not None and not isinstance(grid, FrontierGrid):
        raise TypeError(f"grid must be a FrontierGrid or None, got {type(grid).__name__}")
    get_interpretation(main_interpretation)
    named = sorted(INTERPRETATIONS) if named is None else list(named)
    for name in named:
        get_interpretation(name)
    for c in controllers:
        if c not in CONTROLLER_ACTUATORS:
            raise KeyError(f"unknown controller {c!r}; known: {sorted(CONTROLLER_ACTUATORS)}")
    tasks = frontier_tasks(grid, main_interpretation, named, controllers)
    if map_fn is None:  # the project's campaign engine: a local Dask cluster, one worker per core
        from study.campaign import Engine

        with Engine(progress=False) as engine:
            results = engine.map(run_task, tasks, batches_per_worker=max(1, len(tasks) // 2), name="frontier")
    else:
        results = list(map_fn(run_task, tasks))
    return sort_records(r for rows in results for r in rows)
