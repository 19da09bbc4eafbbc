"""Run a study: every interpretation x controller x surface, under the paper's model and the physical one.

One harness and one metric extractor (:func:`twr.metrics.tilt_metrics`) serve
every controller, so the comparison is fair by construction.

**Two plant models** (record key ``model``, :func:`study.common.records.plant_model`):

- ``"paper"``: Secs. 2-4 as the paper simulates them: two-sided contact (no-slip
  Eqs. 4-6, slip Eqs. 7-10: the normal force may go negative, no-slip ground gives
  any friction) and current demand without back-EMF (Eq. 3);
- ``"physical"``: the same robot with the unilateral Coulomb contact of
  :mod:`twr.contact` (``Contact()``: stick while ``|F| <= mu_max N`` on the no-slip
  floor, slide otherwise, flight when ``N`` would be negative, plastic landing) and
  the reading's back-EMF (:func:`twr.rig.voltage_motor.drive_for`).

Every run is checked against the reading's limits (:func:`limits_for_reading`:
Table 1's robot, the floor's Coulomb coefficient, the reading's no-load wheel
speed), so each record carries its validity.

**Two horizons.**  Each paper controller's case is also run for
:data:`LONG_HORIZON_S` (a slow instability shows there: under ``motor_side`` the
baseline falls at 22 s on frictionless ground); only its outcome is kept, as the
``long_*`` keys of the study-length record (:func:`long_horizon_summary`).

The cases are independent: :func:`run_study` maps them with ``map_fn`` (the
campaign engine in a session, :meth:`study.campaign.Engine.map`; the built-in
``map`` by default).  Controllers are designed once, in the calling process, and
travel with their cases.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from study.common.controllers import EXTRA_CONTROLLERS, ControllerFactory
from study.common.records import Run
from study.common.recovery import run_recovered
from study.reproduce_paper.spec import StudySpec
from twr.contact import Contact
from twr.controller import Controller, LinearStateFeedback
from twr.interpretation import get_interpretation, resolve
from twr.lqr import design, tuned_weights
from twr.metrics import tilt_metrics
from twr.params import PlantParams, RobotParams
from twr.rig.voltage_motor import drive_for
from twr.robust.eigen import spectral_abscissa
from twr.robust.uncertainty import closed_loop_family
from twr.simulate import SimConfig, SimResult, simulate
from twr.state import initial_state
from twr.surfaces import get_surface
from twr.validity import MU_MAX_FLOOR, ValidityLimits

__all__ = [
    "run_study",
    "lqr_controllers",
    "controller_factories",
    "ControllerFactory",
    "EXTRA_CONTROLLERS",
    "linear_abscissae",
    "limits_for_reading",
    "model_options",
    "long_horizon_summary",
    "Case",
    "simulate_case",
    "MODELS",
    "LONG_HORIZON_S",
    "PAPER_CONTROLLERS",
]

log = logging.getLogger(__name__)

MODELS = ("paper", "physical")
"""The plant models every case runs under (module docstring)."""

LONG_HORIZON_S = 30.0
"""s: the horizon of the fall check beside the study's run length (the paper states neither)."""

PAPER_CONTROLLERS = ("baseline", "low_friction", "reaction_wheel")
"""The controllers whose outcomes the paper reports (the long horizon is run for these)."""

MapFn = Callable[[Callable[[Any], Any], Sequence[Any]], Sequence[Any]]


def linear_abscissae(p: PlantParams, ctrl: object, surfaces: Iterable[str]) -> dict[str, float | None]:
    """Spectral abscissa (1/s) of the loop ``u = G z`` linearised at each surface's traction slope.

    ``None`` for a controller that is not a :class:`LinearStateFeedback` or a
    loop whose quotient by its conserved modes is not defined
    (:func:`twr.robust.uncertainty.closed_loop_family` raises).
    """
    if not isinstance(ctrl, LinearStateFeedback):
        return {s: None for s in surfaces}
    try:
        fam = closed_loop_family(p, ctrl.gain, getattr(ctrl, "name", ""))
    except (ValueError, np.linalg.LinAlgError) as exc:
        log.warning("no linear model for %s: %s", getattr(ctrl, "name", ctrl), exc)
        return {s: None for s in surfaces}
    return {s: spectral_abscissa(fam, get_surface(s).traction_slope) for s in surfaces}


def lqr_controllers(names: Iterable[str]) -> dict[str, ControllerFactory]:
    """Factories for the paper's LQR controllers with the stored tuned weights."""

    def factory(name: str) -> ControllerFactory:
        return lambda interp, p: design(name, p, tuned_weights(interp, name)).feedback()

    return {n: factory(n) for n in names}


def controller_factories(spec: StudySpec) -> dict[str, ControllerFactory]:
    """The study's paper controllers (tuned LQRs) followed by its extras."""
    factories = lqr_controllers(spec.controllers)
    factories.update({name: EXTRA_CONTROLLERS[name] for name in spec.extras})
    return factories


def limits_for_reading(interpretation: str, robot: RobotParams) -> ValidityLimits:
    """What every run of a reading is checked against: the floor's Coulomb coefficient and the no-load speed.

    :func:`twr.validity.limits_for` for the study's robot (its ``K_t,M`` sets the back-EMF).
    """
    return ValidityLimits(mu_max_floor=MU_MAX_FLOOR,
                          no_load_wheel_speed_rad_s=float(drive_for(interpretation, robot).no_load_speed()))


def model_options(interpretation: str, model: str, robot: RobotParams) -> dict[str, Any]:
    """The :func:`twr.simulate.simulate` options of a plant model (``"paper"`` or ``"physical"``)."""
    if model not in MODELS:
        raise ValueError(f"unknown plant model {model!r}; known: {list(MODELS)}")
    opts: dict[str, Any] = {"limits": limits_for_reading(interpretation, robot)}
    if model == "physical":
        opts.update(contact=Contact(mu_max=MU_MAX_FLOOR), drive=drive_for(interpretation, robot))
    return opts


@dataclass(frozen=True)
class Case:
    """One run of the study: a reading, a controller (designed), a surface, a plant model and a horizon.

    ``summary`` asks for the outcome only (:func:`long_horizon_summary`), not the run's series.
    """

    interpretation: str
    controller: str
    surface: str
    model: str
    feedback: Controller
    sim: SimConfig
    initial_tilt_deg: float
    robot: RobotParams
    summary: bool = False

    @property
    def key(self) -> tuple[str, str, str, str]:
        return self.interpretation, self.controller, self.surface, self.model


def long_horizon_summary(res: SimResult) -> dict[str, Any]:
    """The ``long_*`` keys of a record from its long-horizon run: the outcome and the validity over that horizon."""
    v = res.validity
    return {
        "long_horizon_s": res.config.duration_s,
        "long_fell": bool(res.fell),
        "long_t_fall_s": res.t_fall,
        "long_recovered": run_recovered(res),
        "long_final_tilt_deg": float(res.theta_deg[-1]),
        "long_physically_valid": v.physically_valid,
        "long_validity_violations": [x.record() for x in v.validity_violations],
    }


def simulate_case(case: Case) -> tuple[SimResult | dict[str, Any], float]:
    """Simulate one case; returns the result (or its long-horizon summary) and the wall time (s)."""
    p = resolve(get_interpretation(case.interpretation), case.robot)
    start = time.perf_counter()
    res = simulate(
        p,
        get_surface(case.surface),
        case.feedback,
        initial_state(case.initial_tilt_deg),
        case.sim,
        meta={
            "interpretation": case.interpretation,
            "plant": p.as_dict(),
            "choices": get_interpretation(case.interpretation).choices(),
        },
        **model_options(case.interpretation, case.model, case.robot),
    )
    wall = time.perf_counter() - start
    return (long_horizon_summary(res) if case.summary else res), wall


def _simulate_cases(cases: Sequence[Case]) -> list[tuple[SimResult | dict[str, Any], float]]:
    return [simulate_case(c) for c in cases]


def run_study(
    spec: StudySpec,
    *,
    sim: SimConfig | None = None,
    controllers: dict[str, ControllerFactory] | None = None,
    skipped: list[dict[str, str]] | None = None,
    on_run: Callable[[Run], None] | None = None,
    models: Sequence[str] = ("paper",),
    long_horizon_s: float | None = None,
    map_fn: MapFn | None = None,
) -> list[Run]:
    """Simulate every interpretation x controller x surface of ``spec`` under each plant model of ``models``.

    Parameters
    ----------
    spec
        The study.
    sim
        Simulation settings; by default ``spec``'s duration and sample rate with
        the default integrator.
    controllers
        Controller factories by name; default: ``spec.controllers`` as tuned LQRs
        and ``spec.extras``.
    skipped
        If given, receives ``{interpretation, controller, reason}`` for each extra
        controller whose design failed under an interpretation (it is then skipped).
    on_run
        Called after each run (a progress bar's update); every run is also logged at INFO.
    models
        Plant models (:data:`MODELS`), in order.
    long_horizon_s
        If given, each paper controller's case also runs this long and its record
        gets the ``long_*`` keys (:func:`long_horizon_summary`).
    map_fn
        ``map``-like ``(fn, items) -> results`` that runs the batches of cases
        (the campaign engine in a session); default: in this process.

    Returns
    -------
    list of Run
        Ordered by interpretation, controller, surface and then model (the order of ``spec`` and ``models``):
        each case's runs side by side.
    """
    for m in models:
        if m not in MODELS:
            raise ValueError(f"unknown plant model {m!r}; known: {list(MODELS)}")
    sim = sim or SimConfig(duration_s=spec.duration_s, control_rate_hz=spec.control_rate_hz)
    factories = controllers if controllers is not None else controller_factories(spec)
    designed: list[tuple[str, str, Controller, dict[str, float | None]]] = []
    for conf in spec.interpretations:
        p = resolve(get_interpretation(conf), spec.robot)
        for ctrl_name, factory in factories.items():
            try:
                ctrl = factory(conf, p)
            except Exception as exc:  # an extra design may be infeasible under some interpretation
                if ctrl_name not in spec.extras:
                    raise
                log.warning("extra controller %r is not available under %s: %s", ctrl_name, conf, exc)
                if skipped is not None:
                    skipped.append({"interpretation": conf, "controller": ctrl_name,
                                    "reason": f"{type(exc).__name__}: {exc}"})
                continue
            designed.append((conf, ctrl_name, ctrl, linear_abscissae(p, ctrl, spec.surfaces)))
    cases = [Case(conf, ctrl_name, s, m, ctrl, sim, spec.initial_tilt_deg, spec.robot)
             for conf, ctrl_name, ctrl, _ in designed for s in spec.surfaces for m in models]
    long_sim = None
    if long_horizon_s is not None:
        if not (math.isfinite(long_horizon_s) and long_horizon_s > sim.duration_s):
            raise ValueError(f"long_horizon_s must be longer than the study's {sim.duration_s:g} s, "
                             f"got {long_horizon_s!r}")
        long_sim = SimConfig(duration_s=long_horizon_s, control_rate_hz=sim.control_rate_hz,
                             integrator=sim.integrator, substeps=sim.substeps, fall_angle_deg=sim.fall_angle_deg)
    # each case next to its long-horizon twin: any contiguous batch of the list mixes cheap and costly runs
    everything: list[Case] = []
    for c in cases:
        everything.append(c)
        if long_sim is not None and c.controller in PAPER_CONTROLLERS:
            everything.append(Case(c.interpretation, c.controller, c.surface, c.model, c.feedback, long_sim,
                                   c.initial_tilt_deg, c.robot, summary=True))
    out = _simulate_cases(everything) if map_fn is None else list(map_fn(simulate_case, everything))
    results = {(c.key, c.summary): r for c, r in zip(everything, out, strict=True)}
    summaries = {key: res for (key, summary), (res, _) in results.items() if summary}
    abscissae = {(conf, ctrl_name): a for conf, ctrl_name, _, a in designed}
    runs: list[Run] = []
    for case in cases:
        res, wall = results[case.key, False]
        assert isinstance(res, SimResult)
        extra = dict(summaries.get(case.key, {}))
        run = Run(case.interpretation, case.controller, case.surface, res, tilt_metrics(res), wall, extra=extra,
                  linear_abscissa=abscissae[case.interpretation, case.controller][case.surface])
        runs.append(run)
        if on_run is not None:
            on_run(run)
        m = run.metrics
        outcome = (f"fell at {m.t_fall_s:.2f} s" if m.fell else
                   (f"t_s = {m.settling_time_s:.2f} s" if m.settling_time_s is not None else "not settled"))
        log.info("[%d/%d] %-8s %-8s %-15s %-13s %s%s (%.0f ms)", len(runs), len(cases), case.model,
                 case.interpretation, case.controller, case.surface, outcome,
                 "" if res.validity.physically_valid else " [outside the model's validity]", 1e3 * wall)
    return runs
