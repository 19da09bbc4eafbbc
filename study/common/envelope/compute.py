"""The actuator envelope: every point of a grid run, judged, and summarised (the inverse problem of issue 20).

:func:`compute_envelope` runs, for every point of an :class:`~study.common.envelope.grid.EnvelopeGrid` and for
each named reading, the paper's three LQRs on its three surfaces (:mod:`study.common.envelope.runs`), in two
rounds on a map-like function (the campaign engine):

1. every run with the paper's two-sided models (the drive-only controllers once per drive, shared by every RW
   torque: they neither command nor model the RW's torque);
2. the runs that left their contact model's assumptions, again with the unilateral contact, where that can
   change the point's verdict (:mod:`study.common.envelope.verdict`).

It returns plain data: one record per grid point (:data:`RECORD_KEYS`), one per named reading (on its own plant,
drive and tuned weights), the summary the report states, and the choices made, each with its reason
(:data:`CHOICES`).  No wall-clock figure: the same grid gives the same result on the same machine.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any

from study.common.envelope.grid import EnvelopeGrid
from study.common.envelope.runs import SIM, RunTask, run_task
from study.common.envelope.verdict import point_verdict, runs_to_rerun
from study.common.paper_outcomes import (
    EXPECTED_OUTCOMES,
    ORDERING_RESOLUTION_SAMPLES,
    ORDERINGS,
    PAPER_CONTROLLERS,
    PAPER_SURFACES,
)
from twr.actuators import RESISTIVE_FRACTION, ActuatorPoint, differs_from_point_plant, point_of
from twr.interpretation import INTERPRETATIONS, MAIN, get_interpretation, resolve
from twr.lqr import LQRWeights
from twr.validity import MU_MAX_FLOOR

__all__ = ["compute_envelope", "evaluate_point", "RECORD_KEYS", "CHOICES", "DRIVE_ONLY", "MapLike", "envelope_tasks",
           "summarise"]

DRIVE_ONLY: tuple[str, ...] = ("baseline", "low_friction")
"""The controllers that use the drive alone (their runs do not depend on the RW torque)."""

RECORD_KEYS: tuple[str, ...] = (
    "peak_drive_torque_Nm", "no_load_wheel_speed_rad_s", "gear_friction_scale", "peak_rw_torque_Nm",
    "supply_voltage_V", "electrical_power_W", "interpretation", "weights_from",
    "outcomes_matched", "n_outcomes_matched", "outcomes_missed", "physically_valid", "paper_model_valid", "inside",
    "orderings_matched", "n_orderings_held", "n_orderings", "orderings", "contact_model_runs", "max_flight_time_s",
    "max_slide_time_s", "violations", "runs",
)
"""Keys of every record (a named reading's record adds ``differs_from_grid_plant``)."""

MapLike = Callable[[Callable[[Any], Any], Iterable[Any]], Iterable[Any]]

CHOICES: dict[str, str] = {
    "question": (
        "For which actuators (peak drive torque, the drive's no-load wheel speed, gear friction, RW torque) do the "
        "paper's three LQRs, tuned as the paper says, reproduce the outcomes of Figs. 5-9 from 10 deg (every "
        "controller recovers on no-slip and ice; on frictionless ground the low-friction and RW controllers recover "
        "and the baseline does not) with every run physically valid; and, as a second layer, the paper's "
        "settling-time orderings?"
    ),
    "grid_plant": (
        "The base reading's plant (body, wheels, RW inertia, current limits, gear friction on the relative speed) "
        "with the point's drive (k_drive = T / 5 A, b_drive = scale x 2.8 N m s/rad) and RW (k_rw = T_R / 5 A, "
        "b_rw = scale x 0.7 N m s/rad): at a named reading's point it is that reading's plant (tested)."
    ),
    "drive": (
        "Every run has the back-EMF of its point: the Segway-class voltage-limited drive (72 V, 0.3 ohm, k_e = k_t) "
        "scaled so that its no-load wheel speed is the point's and its resistive drop at 5 A is the same "
        f"{100 * RESISTIVE_FRACTION:.2f} % of the supply; at 72 V it is the named readings' own drive. The supply "
        "voltage follows: V = T w_0 / (n i_max) with the base reading's n = 2 motors. The RW has no back-EMF model."
    ),
    "power": (
        "A DC motor's stall torque k i_max times its no-load speed V / k is V i_max, its electrical power at the "
        "current limit, whatever the torque constant or gear ratio: so T w_0 = n V i_max, and along an iso-power "
        "line only the torque constant (or gear ratio) changes. Table 1's 5 A and the Segway's 72 V on two motors "
        "is 720 W: geared (15 N m, 48 rad/s) and motor_side (360 N m, 2 rad/s) are both on it."
    ),
    "weights": (
        "Re-tuning per point is too expensive: each point's LQRs are designed for its plant with the weights tuned "
        "for the base reading (the weights live in the controllers' own coordinates; the gains follow the plant), "
        "as the recoverability frontier does. The envelope session checks on a few points whether a short re-tuning "
        "changes the verdict."
    ),
    "validity": (
        "A run is valid if the wheels keep contact (N > 0), the no-slip floor supplies the friction the rolling "
        f"constraint needs (|F| / N <= {MU_MAX_FLOOR:g}) and the wheel speed relative to the body stays below the "
        "drive's no-load speed (twr.validity). A point counts only if all nine runs are valid; an expected fall "
        "counts only if valid too."
    ),
    "contact": (
        "A two-sided run that keeps contact and friction is what the unilateral contact gives too, so it stands. A "
        "run that loses contact or needs more friction than the floor has is run again with the unilateral contact "
        "(stick, slide, flight; plastic landing) and that run replaces it, wherever it can change the point's "
        "verdict; such points are marked (inside with modelled contact), so a brief hop that changes nothing reads "
        "differently from a point whose outcome only the two-sided model gives."
    ),
    "orderings": (
        f"The {len(ORDERINGS)} settling-time comparisons the paper states (2 % band), each between two recovered, "
        f"settled runs; a difference below {ORDERING_RESOLUTION_SAMPLES} control periods is a tie, not a verdict. "
        "A point's orderings match when all hold; they are evaluated only where all nine runs are valid."
    ),
    "runs": (
        "10 deg from rest, 10 s at 1 kHz (RK4, 4 steps per period), fall at 45 deg, recovered = not fallen and "
        "within 1 deg of upright at the end: the reproduction's runs, with the point's back-EMF added."
    ),
    "named_readings": (
        "Each named reading is also run on its own plant, drive and tuned weights (a record with 'interpretation'); "
        "where it differs from the grid plant at its point, the record says in which fields."
    ),
}
"""Every interpretation choice of the envelope, with its reason (for the report)."""


def _cpu(results: list[list[dict[str, Any]]]) -> float:
    """The CPU seconds of the runs, taken out of their summaries (a measurement, not a result)."""
    return float(sum(run.pop("cpu_s", 0.0) for rows in results for run in rows))


def _task(controller: str, point: ActuatorPoint, base: str, weights_from: str, mu: float,
          interpretation: str | None = None, surfaces: tuple[str, ...] = PAPER_SURFACES,
          contact: bool = False) -> RunTask:
    return RunTask(controller, point, surfaces, base, weights_from, interpretation=interpretation, contact=contact,
                   mu_max_floor=mu)


def envelope_tasks(grid: EnvelopeGrid, base: str, weights_from: str, named: Sequence[str], mu: float
                   ) -> tuple[list[RunTask], list[tuple[str, Any]]]:
    """The first round's tasks, and for each the key its runs belong to (``("drive", (T, w0, s))``,
    ``("rw", point)`` or ``("named", name)``)."""
    tasks: list[RunTask] = []
    keys: list[tuple[str, Any]] = []
    rw0 = grid.peak_rw_torques_Nm[0]
    for T, w0, s in grid.drive_points():
        for c in DRIVE_ONLY:
            tasks.append(_task(c, ActuatorPoint(T, w0, s, rw0), base, weights_from, mu))
            keys.append(("drive", (T, w0, s)))
    for pt in grid.points():
        tasks.append(_task("reaction_wheel", pt, base, weights_from, mu))
        keys.append(("rw", pt))
    for name in named:
        for c in PAPER_CONTROLLERS:
            tasks.append(_task(c, point_of(name), base, name, mu, interpretation=name))
            keys.append(("named", name))
    return tasks, keys


def _power_record(point: ActuatorPoint, n_motors: int, i_max: float) -> dict[str, float]:
    return {**point.record(), "supply_voltage_V": point.supply_V(n_motors, i_max),
            "electrical_power_W": point.electrical_power_W}


def summarise(records: Sequence[dict[str, Any]], grid: EnvelopeGrid, base_power_W: float) -> dict[str, Any]:
    """What the report states of the grid: counts; the least torque, speed and power inside; the points inside on
    the base reading's iso-power line (``base_power_W``); the contact the points inside needed; per (friction
    scale, RW torque, no-load speed) the torques inside and where the orderings hold."""
    grid_recs = [r for r in records if r["interpretation"] is None]
    inside = [r for r in grid_recs if r["inside"]]
    rows = []
    for s in grid.gear_friction_scales:
        for rw in grid.peak_rw_torques_Nm:
            for w0 in grid.no_load_wheel_speeds_rad_s:
                sel = [r for r in grid_recs if (r["gear_friction_scale"], r["peak_rw_torque_Nm"],
                                                 r["no_load_wheel_speed_rad_s"]) == (s, rw, w0)]
                ins = [r["peak_drive_torque_Nm"] for r in sel if r["inside"]]
                ordered = [r["peak_drive_torque_Nm"] for r in sel if r["inside"] and r["orderings_matched"]]
                rows.append({
                    "gear_friction_scale": s, "peak_rw_torque_Nm": rw, "no_load_wheel_speed_rad_s": w0,
                    "inside_torques_Nm": ins, "orderings_torques_Nm": ordered,
                    "outcomes_only_invalid_torques_Nm": [r["peak_drive_torque_Nm"] for r in sel
                                                         if r["outcomes_matched"] and not r["physically_valid"]],
                    "contact_model_inside_torques_Nm": [r["peak_drive_torque_Nm"] for r in sel
                                                        if r["inside"] and r["contact_model_runs"]],
                })
    powers = [r["electrical_power_W"] for r in inside]
    contact = [r for r in inside if r["contact_model_runs"]]
    # Table 1's gear friction and Sec. 4.1's 30 N m RW (or the grid's nearest): what the paper's robot needed
    s1 = min(grid.gear_friction_scales, key=lambda v: (abs(v - 1.0), -v))
    rw1 = min(grid.peak_rw_torques_Nm, key=lambda v: (abs(v - 30.0), -v))
    paper = [r for r in inside if (r["gear_friction_scale"], r["peak_rw_torque_Nm"]) == (s1, rw1)]
    on_line = [r for r in grid_recs if abs(r["electrical_power_W"] - base_power_W) <= 1e-9 * base_power_W]
    return {
        "n_points": len(grid_recs),
        "n_inside": len(inside),
        "n_outcomes_matched": sum(1 for r in grid_recs if r["outcomes_matched"]),
        "n_outcomes_matched_invalid": sum(1 for r in grid_recs if r["outcomes_matched"] and not r["physically_valid"]),
        "n_inside_with_contact_model": sum(1 for r in inside if r["contact_model_runs"]),
        "n_inside_orderings_matched": sum(1 for r in inside if r["orderings_matched"]),
        "least_power_inside_W": min(powers) if powers else None,
        "least_torque_inside_Nm": min((r["peak_drive_torque_Nm"] for r in inside), default=None),
        "least_speed_inside_rad_s": min((r["no_load_wheel_speed_rad_s"] for r in inside), default=None),
        "largest_friction_scale_inside": max((r["gear_friction_scale"] for r in inside), default=None),
        "least_rw_torque_inside_Nm": min((r["peak_rw_torque_Nm"] for r in inside), default=None),
        "at_paper_friction_and_rw": {
            "gear_friction_scale": s1, "peak_rw_torque_Nm": rw1, "n_inside": len(paper),
            "least_torque_inside_Nm": min((r["peak_drive_torque_Nm"] for r in paper), default=None),
            "least_speed_inside_rad_s": min((r["no_load_wheel_speed_rad_s"] for r in paper), default=None),
            "least_power_inside_W": min((r["electrical_power_W"] for r in paper), default=None),
        },
        "base_power_W": base_power_W,
        "on_base_power": [{k: r[k] for k in ("peak_drive_torque_Nm", "no_load_wheel_speed_rad_s",
                                             "gear_friction_scale", "peak_rw_torque_Nm", "inside",
                                             "n_outcomes_matched")} for r in on_line],
        "max_slide_time_inside_s": max((r["max_slide_time_s"] or 0.0 for r in contact), default=None),
        "max_flight_time_inside_s": max((r["max_flight_time_s"] or 0.0 for r in contact), default=None),
        "orderings_failing_inside": {o.name: sum(1 for r in inside if r["orderings"][o.name]["status"] == "fails")
                                     for o in ORDERINGS},
        "orderings_tied_inside": {o.name: sum(1 for r in inside
                                              if r["orderings"][o.name]["status"] == "not_evaluated")
                                  for o in ORDERINGS},
        "slices": rows,
    }


def compute_envelope(
    grid: EnvelopeGrid,
    map_fn: MapLike | None = None,
    *,
    base: str = MAIN,
    weights_from: str | None = None,
    named: Sequence[str] | None = None,
    main_reading: str = MAIN,
    mu_max_floor: float = MU_MAX_FLOOR,
) -> dict[str, Any]:
    """Every record of the envelope on ``grid`` (see the module docstring).

    Parameters
    ----------
    grid
        The actuator points.
    map_fn
        ``map``-like function over the independent tasks (the campaign engine: ``ctx.engine()``); default the
        built-in ``map`` (one process).  The result does not depend on it: every task is pure.
    base
        The reading whose plant the points modify (default :data:`twr.interpretation.MAIN`).
    weights_from
        The reading whose tuned weights design every point's LQRs (default ``base``).
    named
        Named readings also run on their own plants (default: all of :data:`twr.interpretation.INTERPRETATIONS`).
    main_reading
        The reading ``main_reading_inside`` is about (one of ``named``).
    mu_max_floor
        Coulomb coefficient of the no-slip floor.

    Returns
    -------
    dict
        ``records`` (grid points, :data:`RECORD_KEYS`), ``named_readings``, ``summary``, ``main_reading``,
        ``main_reading_inside``, ``grid``, ``base``, ``weights_from``, ``expected_outcomes``, ``orderings``,
        ``choices``, ``n_runs`` and ``n_contact_runs``; and ``cpu_s``, the CPU seconds of the runs (a measurement
        for ``session.json``, not a result: take it out before writing the result file).
    """
    weights_from = base if weights_from is None else weights_from
    named = list(INTERPRETATIONS) if named is None else list(named)
    for name in (base, weights_from, main_reading, *named):
        get_interpretation(name)
    if main_reading not in named:
        raise ValueError(f"main_reading {main_reading!r} must be one of the named readings {named}")
    mapper: MapLike = map if map_fn is None else map_fn
    tasks, keys = envelope_tasks(grid, base, weights_from, named, mu_max_floor)
    results = list(mapper(run_task, tasks))
    cpu_two_sided = _cpu(results)
    # the runs of every point, by (controller, surface)
    drive_runs: dict[tuple[float, float, float], dict[tuple[str, str], dict[str, Any]]] = {}
    rw_runs: dict[ActuatorPoint, dict[tuple[str, str], dict[str, Any]]] = {}
    named_runs: dict[str, dict[tuple[str, str], dict[str, Any]]] = {}
    for (kind, key), summaries in zip(keys, results, strict=True):
        store = {"drive": drive_runs, "rw": rw_runs, "named": named_runs}[kind]
        for run in summaries:
            store.setdefault(key, {})[run["controller"], run["surface"]] = run

    def point_runs(pt: ActuatorPoint) -> dict[tuple[str, str], dict[str, Any]]:
        return {**drive_runs[pt.peak_drive_torque_Nm, pt.no_load_wheel_speed_rad_s, pt.gear_friction_scale],
                **rw_runs[pt]}

    # round 2: the unilateral contact where the two-sided runs left their assumptions and it can matter
    again: dict[tuple[str, Any, str, str], RunTask] = {}
    rw0 = grid.peak_rw_torques_Nm[0]
    for pt in grid.points():
        for c, s in runs_to_rerun(point_runs(pt)):
            if c in DRIVE_ONLY:
                dkey = (pt.peak_drive_torque_Nm, pt.no_load_wheel_speed_rad_s, pt.gear_friction_scale)
                again[("drive", dkey, c, s)] = _task(c, ActuatorPoint(*dkey, rw0), base, weights_from, mu_max_floor,
                                                     surfaces=(s,), contact=True)
            else:
                again[("rw", pt, c, s)] = _task(c, pt, base, weights_from, mu_max_floor, surfaces=(s,), contact=True)
    for name in named:
        for c, s in runs_to_rerun(named_runs[name]):
            again[("named", name, c, s)] = _task(c, point_of(name), base, name, mu_max_floor, interpretation=name,
                                                 surfaces=(s,), contact=True)
    order = list(again)
    second = list(mapper(run_task, [again[k] for k in order]))
    cpu_contact = _cpu(second)
    for k, summaries in zip(order, second, strict=True):
        kind, key, c, s = k
        store = {"drive": drive_runs, "rw": rw_runs, "named": named_runs}[kind]
        store[key][c, s] = {**summaries[0], "two_sided": store[key][c, s]}

    n_motors = get_interpretation(base).n_drive_motors
    i_max = resolve(base).i_max_drive
    records = []
    for pt in grid.points():
        records.append({**_power_record(pt, n_motors, i_max), "interpretation": None, "weights_from": weights_from,
                        **point_verdict(point_runs(pt), SIM.dt)})
    base_plant = resolve(base)
    named_records = []
    for name in named:
        it = get_interpretation(name)
        rec = {**_power_record(point_of(name), it.n_drive_motors, resolve(it).i_max_drive), "interpretation": name,
               "weights_from": name, **point_verdict(named_runs[name], SIM.dt),
               "differs_from_grid_plant": differs_from_point_plant(name, base_plant)}
        named_records.append(rec)
    main_rec = next(r for r in named_records if r["interpretation"] == main_reading)
    n_runs = sum(len(r) for r in results)
    return {
        "records": records,
        "named_readings": named_records,
        "summary": summarise(records, grid, point_of(base).electrical_power_W),
        "main_reading": main_reading,
        "main_reading_inside": bool(main_rec["inside"]),
        "grid": grid.record(),
        "base": base,
        "weights_from": weights_from,
        "mu_max_floor": mu_max_floor,
        "expected_outcomes": [{"controller": c, "surface": s, "recovers": want}
                              for (c, s), want in EXPECTED_OUTCOMES.items()],
        "orderings": [{"name": o.name, "faster": list(o.faster), "slower": list(o.slower), "claims": list(o.claims)}
                      for o in ORDERINGS],
        "ordering_resolution_s": ORDERING_RESOLUTION_SAMPLES * SIM.dt,
        "choices": CHOICES,
        "n_runs": n_runs,
        "n_contact_runs": len(order),
        "cpu_s": {"two_sided_runs": cpu_two_sided, "contact_runs": cpu_contact},
    }


def evaluate_point(
    point: ActuatorPoint,
    map_fn: MapLike | None = None,
    *,
    base: str = MAIN,
    weights_from: str | None = None,
    weights: dict[str, LQRWeights] | None = None,
    mu_max_floor: float = MU_MAX_FLOOR,
) -> dict[str, Any]:
    """One grid point's record, its nine runs computed on their own (e.g. with re-tuned ``weights`` per controller).

    The same runs, contact rule and verdict as :func:`compute_envelope`; with the stored weights it gives that
    point's record of the grid.
    """
    weights_from = base if weights_from is None else weights_from
    mapper: MapLike = map if map_fn is None else map_fn
    ws = weights or {}
    tasks = [RunTask(c, point, PAPER_SURFACES, base, weights_from, weights=ws.get(c), mu_max_floor=mu_max_floor)
             for c in PAPER_CONTROLLERS]
    first = list(mapper(run_task, tasks))
    _cpu(first)
    runs = {(r["controller"], r["surface"]): r for rows in first for r in rows}
    again = runs_to_rerun(runs)
    redo = [RunTask(c, point, (s,), base, weights_from, contact=True, weights=ws.get(c), mu_max_floor=mu_max_floor)
            for c, s in again]
    second = list(mapper(run_task, redo))
    _cpu(second)
    for (c, s), rows in zip(again, second, strict=True):
        runs[c, s] = {**rows[0], "two_sided": runs[c, s]}
    n_motors = get_interpretation(base).n_drive_motors
    return {**_power_record(point, n_motors, resolve(base).i_max_drive), "interpretation": None,
            "weights_from": weights_from if weights is None else "given", **point_verdict(runs, SIM.dt)}
