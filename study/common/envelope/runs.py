"""One controller of the paper at one actuator point, on the paper's surfaces: the envelope's unit of work.

A :class:`RunTask` is plain, picklable data; :func:`run_task` is pure (the campaign engine runs it on any
worker).  Each run is the paper's Sec. 4 experiment (10 deg from rest, 10 s at 1 kHz, RK4) through the one
simulator, :func:`twr.simulate.simulate`, with

- the point's plant (:func:`twr.actuators.point_plant` on the base reading's plant) or a named reading's own;
- the LQR designed for that plant with stored tuned weights (the base reading's unless given): the weights are
  in the controller's own coordinates, the gains follow the plant;
- the point's back-EMF (:func:`twr.actuators.point_drive`) and validity limits (:func:`twr.actuators.point_limits`);
- the paper's two-sided contact, or the unilateral contact of :mod:`twr.contact` (``contact=True``; over the
  transient, then the two-sided model once the contact has settled: :mod:`study.common.envelope.contact_run`).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from study.common.envelope.contact_run import contact_result
from study.common.recovery import run_recovered
from twr.actuators import ActuatorPoint, point_drive, point_limits, point_plant
from twr.contact import Contact
from twr.interpretation import get_interpretation, resolve
from twr.lqr import LQRWeights, design, tuned_weights
from twr.metrics import tilt_metrics
from twr.params import PlantParams
from twr.rig.voltage_motor import VoltageLimitedDrive, drive_for
from twr.simulate import SimConfig, SimResult, simulate
from twr.state import initial_state
from twr.surfaces import get_surface
from twr.validity import MU_MAX_FLOOR, Validity, ValidityLimits, limits_for

__all__ = ["RunTask", "run_task", "run_summary", "TILT_DEG", "SIM", "CONTACT_SIM", "CONTACT_VIOLATIONS"]

TILT_DEG = 10.0
"""Sec. 3: "starting at rest with an initial tilt angle of 10 deg"."""

SIM = SimConfig()
"""The study's runs: 10 s at 1 kHz, RK4 with 4 steps per period, fall at 45 deg."""

CONTACT_SIM = dataclasses.replace(SIM, compile=False)
"""The unilateral-contact runs: the same, with CasADi's virtual machine instead of compiled code.  The contact
period is specialised to its plant, and a map's plants are new each time: compiling one costs more than running
it in the virtual machine (same equations, results equal to rounding)."""

CONTACT_VIOLATIONS = ("lift_off", "friction")
"""Violations of the two-sided contact models, which the unilateral contact model removes by modelling them."""


@dataclass(frozen=True)
class RunTask:
    """One controller at one actuator point (or a named reading), on some surfaces.

    Parameters
    ----------
    controller
        ``baseline``, ``low_friction`` or ``reaction_wheel``.
    point
        The actuator set (its plant is :func:`~twr.actuators.point_plant` on ``base``'s plant); ignored for the
        plant when ``interpretation`` is set (it is then that reading's :func:`~twr.actuators.point_of`, for
        records).
    surfaces
        The surfaces to run on.
    base
        The reading whose plant the point modifies, and whose drive-motor count sets the supply voltage.
    weights_from
        The reading whose tuned weights (``twr/data/tuned_weights.json``) design the LQR.
    interpretation
        A named reading run on its own plant, back-EMF (:func:`~twr.rig.voltage_motor.drive_for`) and limits
        (:func:`~twr.validity.limits_for`) instead of the point's.
    contact
        The unilateral contact (stick, slide, flight) instead of the paper's two-sided models.
    weights
        Explicit LQR weights (a re-tuning check) instead of the stored ones.
    mu_max_floor
        Coulomb coefficient of the no-slip floor (validity and the contact model).
    """

    controller: str
    point: ActuatorPoint
    surfaces: tuple[str, ...]
    base: str
    weights_from: str
    interpretation: str | None = None
    contact: bool = False
    weights: LQRWeights | None = None
    mu_max_floor: float = MU_MAX_FLOOR

    def setup(self) -> tuple[PlantParams, VoltageLimitedDrive, ValidityLimits]:
        """The plant, the drive and the validity limits of this task."""
        if self.interpretation is not None:
            it = get_interpretation(self.interpretation)
            return resolve(it), drive_for(it), limits_for(it, self.mu_max_floor)
        n = get_interpretation(self.base).n_drive_motors
        p = point_plant(self.point, resolve(self.base))
        return p, point_drive(self.point, n, p.i_max_drive), point_limits(self.point, self.mu_max_floor)

    def lqr_weights(self) -> LQRWeights:
        """The weights that design the controller."""
        return self.weights if self.weights is not None else tuned_weights(self.weights_from, self.controller)


def run_summary(res: SimResult, controller: str, surface: str, model: str, validity: Validity | None = None,
                method: str | None = None) -> dict[str, Any]:
    """What the envelope keeps of one run: outcome, tilt metrics and validity (``res.validity`` unless given)."""
    m = tilt_metrics(res)
    v = res.validity if validity is None else validity
    out: dict[str, Any] = {
        "controller": controller,
        "surface": surface,
        "model": model,
        "method": method,
        "recovered": run_recovered(res),
        "fell": m.fell,
        "t_fall_s": m.t_fall_s,
        "settling_time_s": m.settling_time_s,
        "overshoot_pct": m.overshoot_pct,
        "final_tilt_deg": m.final_tilt_deg,
        "min_normal_force_N": v.min_normal_force_N,
        "max_friction_utilisation": v.max_friction_utilisation,
        "max_relative_wheel_speed_rad_s": v.max_relative_wheel_speed_rad_s,
        "no_load_wheel_speed_rad_s": v.no_load_wheel_speed_rad_s,
        "physically_valid": v.physically_valid,
        "validity_violations": [x.record() for x in v.validity_violations],
        "flight_time_s": v.flight_time_s,
        "slide_time_s": v.slide_time_s,
        "design_error": None,
    }
    return out


def _no_design(controller: str, surface: str, model: str, error: str) -> dict[str, Any]:
    """A controller that cannot be designed for the plant: it recovers nowhere (and nothing ran, so nothing is
    invalid)."""
    return {"controller": controller, "surface": surface, "model": model, "method": None, "recovered": False,
            "fell": None,
            "t_fall_s": None, "settling_time_s": None, "overshoot_pct": None, "final_tilt_deg": None,
            "min_normal_force_N": None, "max_friction_utilisation": None, "max_relative_wheel_speed_rad_s": None,
            "no_load_wheel_speed_rad_s": None, "physically_valid": True, "validity_violations": [],
            "flight_time_s": None, "slide_time_s": None, "design_error": error}


def run_task(task: RunTask) -> list[dict[str, Any]]:
    """One :func:`run_summary` per surface of ``task`` (pure and deterministic but for ``cpu_s``, the CPU time of
    the run, which :func:`~study.common.envelope.compute.compute_envelope` takes out of the results)."""
    plant, drive, limits = task.setup()
    model = "contact" if task.contact else "two_sided"
    try:
        ctrl = design(task.controller, plant, task.lqr_weights()).feedback()
    except (ValueError, np.linalg.LinAlgError, ArithmeticError) as exc:  # no stabilising Riccati solution
        return [_no_design(task.controller, s, model, f"{type(exc).__name__}: {exc}") for s in task.surfaces]
    contact = Contact(mu_max=limits.mu_max_floor) if task.contact else None
    out = []
    for s in task.surfaces:
        start = time.process_time()
        surface, z0 = get_surface(s), initial_state(TILT_DEG)
        if contact is None:
            rec = run_summary(simulate(plant, surface, ctrl, z0, SIM, drive=drive, limits=limits), task.controller, s,
                              model)
        else:
            res, v, method = contact_result(plant, surface, ctrl, z0, CONTACT_SIM, contact, drive, limits)
            rec = run_summary(res, task.controller, s, model, v, method)
        out.append({**rec, "cpu_s": time.process_time() - start})
    return out
