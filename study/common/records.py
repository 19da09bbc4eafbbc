"""The record of one closed-loop run: what every study's ``metrics.json`` holds per run.

One metric extractor (:func:`twr.metrics.tilt_metrics`) and one record format serve every controller, so a
comparison is fair by construction.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from study.common.recovery import run_recovered
from twr.metrics import TiltMetrics
from twr.simulate import SimResult

__all__ = ["Run", "metrics_record", "plant_model", "VALIDITY_KEYS", "MODELS", "EARLY_WINDOW_S",
           "LINEAR_STABILITY_TOL_PER_S", "SATURATION_FRACTION"]

EARLY_WINDOW_S = 0.02
"""Sec. 4.1's "initial 0.02 s": the window of the ``early_*`` keys."""

SATURATION_FRACTION = 0.999
"""A drive current counts as at its limit at this fraction of Table 1's +-5 A (key ``drive_saturated_until_s``)."""

LINEAR_STABILITY_TOL_PER_S = 1e-6
"""``|max Re(eig)|`` below this (1/s): marginal, neither stable nor unstable."""

VALIDITY_KEYS: tuple[str, ...] = ("min_normal_force_N", "max_friction_utilisation", "max_relative_wheel_speed_rad_s",
                                  "no_load_wheel_speed_rad_s", "physically_valid", "validity_violations")
"""The validity keys of every record (:meth:`twr.validity.Validity.record`)."""

MODELS: dict[tuple[str, str], str] = {
    ("two_sided", "current_demand"): "paper",
    ("unilateral", "back_emf"): "physical",
}
"""``model`` of a record from its ``(contact_model, drive_model)``: the paper's Secs. 2-4 (two-sided contact, the
demanded current always delivered) or the physical one (unilateral Coulomb contact, the reading's back-EMF).  Any
other pair is named ``"<contact_model>+<drive_model>"``."""


def plant_model(res: SimResult) -> dict[str, str]:
    """Which plant model a run's numbers are from: ``model``, ``contact_model`` and ``drive_model``.

    ``contact_model`` is ``"two_sided"`` (the paper's Eqs. 4-10: ``N`` may be negative, no-slip ground gives any
    friction) or ``"unilateral"`` (:mod:`twr.contact`: stick, slide, flight); ``drive_model`` is
    ``"current_demand"`` (Eq. 3: the demanded current flows) or ``"back_emf"`` (the supply-voltage window of
    :mod:`twr.rig.voltage_motor`).  This names the simulated plant, not a controller's internal model.
    """
    contact = "unilateral" if res.contact is not None else "two_sided"
    drive = "back_emf" if isinstance(res.meta, dict) and res.meta.get("drive") is not None else "current_demand"
    return {"model": MODELS.get((contact, drive), f"{contact}+{drive}"), "contact_model": contact,
            "drive_model": drive}


@dataclass(frozen=True)
class Run:
    """One simulated run and its metrics.

    ``linear_abscissa`` is the spectral abscissa (1/s) of the closed loop
    linearised at the surface's traction slope (``None`` if the controller is
    not a static linear feedback).  ``wall_s`` is wall-clock time: it goes to
    ``session.json``, never to ``metrics.json``.
    """

    interpretation: str
    controller: str
    surface: str
    result: SimResult
    metrics: TiltMetrics
    wall_s: float
    extra: dict[str, Any] = field(default_factory=dict)
    linear_abscissa: float | None = None

    @property
    def model(self) -> str:
        """The plant model of the run (:func:`plant_model`): ``"paper"``, ``"physical"`` or another pair."""
        return plant_model(self.result)["model"]


def _early_window(res: SimResult) -> np.ndarray:
    return res.t <= EARLY_WINDOW_S + 1e-12


def metrics_record(run: Run) -> dict[str, Any]:
    """The ``metrics.json`` record of one run (shared by every study's ``metrics.json``).

    Deterministic: no wall-clock figure.  ``recovered`` is the criterion of
    :mod:`study.common.recovery`; ``early_*`` are the first :data:`EARLY_WINDOW_S`
    of the run (Sec. 4.1's 0.02 s); ``drive_saturated_until_s`` the last sample with the drive current at
    :data:`SATURATION_FRACTION` of its limit (``None``: never).  Every record carries the run's validity
    (:data:`VALIDITY_KEYS`, plus ``flight_time_s``, ``max_height_m`` and ``slide_time_s`` for a run with the
    unilateral contact), the limits it was checked against (``validity_limits``) and the plant model its numbers
    are from (:func:`plant_model`).  ``recovered`` is the kinematic rule alone; a run that is not
    ``physically_valid`` is outside its model's assumptions and is no result, whatever ``recovered`` says.
    """
    m = run.metrics
    res = run.result
    plant = res.meta.get("plant") if isinstance(res.meta, dict) else None
    w = _early_window(res)
    early_frac = None
    if plant is not None and np.any(w):
        early_frac = float(np.max(np.abs(res.u[w, 0]))) / float(plant["i_max_drive"])
    saturated_until = None
    if plant is not None:
        at_limit = np.flatnonzero(np.abs(res.u[:, 0]) >= SATURATION_FRACTION * float(plant["i_max_drive"]))
        saturated_until = float(res.t[at_limit[-1]]) if at_limit.size else None
    a = run.linear_abscissa
    tol = LINEAR_STABILITY_TOL_PER_S
    rec: dict[str, Any] = {
        "controller": run.controller,
        "surface": run.surface,
        "interpretation": run.interpretation,
        "recovered": run_recovered(res),
        "fell": m.fell,
        "t_fall_s": m.t_fall_s,
        "overshoot_deg": m.overshoot_deg,
        "overshoot_pct": m.overshoot_pct,
        "settling_time_s": m.settling_time_s,
        "settling_time_5pct_s": m.settling_time_5pct_s,
        "final_tilt_deg": m.final_tilt_deg,
        "peak_drive_torque_Nm": m.peak_drive_torque_Nm,
        "peak_rw_torque_Nm": m.peak_rw_torque_Nm,
        "peak_drive_current_A": m.peak_drive_current_A,
        "peak_rw_current_A": m.peak_rw_current_A,
        "early_peak_drive_current_fraction": early_frac,
        "early_peak_rw_torque_Nm": float(np.max(np.abs(res.T_R[w]))) if np.any(w) else None,
        "drive_saturated_until_s": saturated_until,
        "linear_abscissa_per_s": a,
        "linearly_stable": None if a is None else bool(a < -tol),
        "initial_tilt_deg": float(res.theta_deg[0]),
        "duration_s": res.config.duration_s,
        "control_rate_hz": res.config.control_rate_hz,
        **plant_model(res),
        **res.validity.record(),
        "validity_limits": res.limits.record(),
    }
    rec.update(run.extra)
    return rec
