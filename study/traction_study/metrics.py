"""The record of one traction-study run: tracking, traction estimation, currents, outcome."""

from __future__ import annotations

from typing import Any

import numpy as np

from study.traction_study.completion import RULE, CompletionRule, end_errors, judge
from study.traction_study.scenarios import Scenario
from twr.course import peak_along
from twr.metrics import saturated_fraction
from twr.params import PlantParams
from twr.state import OMEGA, PHI_DOT, THETA, X_DOT, X

__all__ = ["PEAK_TOL", "lead_time", "run_metrics"]

PEAK_TOL = 0.20  # "within 20 % of the truth"


def lead_time(t: np.ndarray, within: np.ndarray, at_peak: np.ndarray) -> float | None:
    """How long before the wheel first reaches the peak the estimate has been within tolerance (s).

    ``None`` if the wheel never reaches the peak; 0 if the estimate is not
    within tolerance when it does.
    """
    hits = np.flatnonzero(at_peak)
    if hits.size == 0:
        return None
    i = int(hits[0])
    if not within[i]:
        return 0.0
    j = i
    while j > 0 and within[j - 1]:
        j -= 1
    return float(t[i] - t[j])


def _nmpc_model_record(hist: dict[str, np.ndarray], n: int) -> dict[str, Any]:
    """The NMPC's prediction model over the run: the estimated law's slope and peak, or the switched model."""
    if "model_slope" in hist:
        k, pk = hist["model_slope"][:n], hist["model_peak"][:n]
        return {"nmpc_model": {"slope_median": float(np.median(k)), "slope_max": float(np.max(k)),
                               "peak_median": float(np.median(pk)), "peak_max": float(np.max(pk)),
                               "terminal_updates": int(hist["terminal_updates"][n - 1])}}
    if "model_index" in hist:
        idx = hist["model_index"][:n]
        return {"nmpc_model": {"switches": int(np.count_nonzero(np.diff(idx))),
                               "fraction_by_model": [float(np.mean(idx == i)) for i in range(int(idx.max()) + 1)]}}
    return {}


def _offset_record(res: Any, hist: dict[str, np.ndarray], n: int) -> dict[str, Any]:
    """The EKF's final tilt-offset estimate against the sensor's tilt error (``[offset]`` variants only).

    The sensor's tilt error at sample ``k`` is ``y_theta[k] - theta[k - d]`` (``d`` the tilt's delay); its mean
    over the last second is the bias plus drift there (the white noise averages to about 0.014 deg).
    """
    if "tilt_offset_hat" not in hist or res.y is None:
        return {}
    d = int(res.meta["sensor"]["state_delays"][THETA])
    y, z = res.y[:n, THETA], res.z[:n, THETA]
    err = y[d:] - z[:n - d] if d else y - z
    last = int(round(1.0 / (res.t[1] - res.t[0]))) if n > 1 else 1
    return {"tilt_offset_hat_final_deg": float(np.rad2deg(hist["tilt_offset_hat"][n - 1])),
            "tilt_error_final_deg": float(np.rad2deg(np.mean(err[-last:])))}


def run_metrics(p: PlantParams, scenario: Scenario, res: Any, hist: dict[str, np.ndarray],
                rule: CompletionRule = RULE) -> tuple[dict, dict]:
    """The metrics record and the saved series of one run (completion by ``rule``, validity from the result)."""
    law = scenario.ground().friction
    n = min(len(res.t), len(hist["mu_hat"]))
    t, z = res.t[:n], res.z[:n]
    v_ref = np.array([scenario.profile.velocity(ti) for ti in t])
    x_ref = scenario.x0_m + np.array([scenario.profile.position(ti) for ti in t])
    v_peak, mu_peak = peak_along(law, z[:, X])
    slope = np.array([law.slope_at(xi) for xi in z[:, X]]) if hasattr(law, "slope_at") else \
        np.full(n, law.slope_at_zero)
    mu_peak_hat = hist["mu_peak_hat"][:n]
    valid = mu_peak > 0.01  # peaks below 0.01 (the strip and its edges) are left out of the relative error
    rel = np.full(n, np.nan)
    rel[valid] = np.abs(mu_peak_hat[valid] - mu_peak[valid]) / mu_peak[valid]
    within = np.where(valid, rel <= PEAK_TOL, False)
    at_peak = valid & (np.abs(res.v_r[:n]) >= v_peak)
    rec = {
        "controller": res.controller, "scenario": scenario.name,
        "fell": bool(res.fell), "t_fall_s": res.t_fall,
        "max_tilt_deg": float(np.max(np.abs(np.rad2deg(res.z[:, THETA])))),
        "velocity_rms_error_mps": float(np.sqrt(np.mean((z[:, X_DOT] - v_ref) ** 2))),
        "distance_m": float(res.z[-1, X] - res.z[0, X]),
        "commanded_distance_m": float(scenario.profile.position(scenario.duration_s)),
        "peak_drive_current_A": float(np.max(np.abs(res.u[:, 0]))),
        "peak_rw_current_A": float(np.max(np.abs(res.u[:, 1]))),
        "rw_speed_max_rad_s": float(np.max(np.abs(res.z[:, OMEGA]))),
        "mu_rms_error": float(np.sqrt(np.mean((hist["mu_hat"][:n] - res.mu[:n]) ** 2))),
        "mu_peak_estimate_error_pct": float(100 * np.nanmedian(rel)) if valid.any() else None,
        "mu_peak_lead_time_s": lead_time(t, within, at_peak),
        "peak_reached": bool(at_peak.any()),
        "t_peak_reached_s": float(t[np.flatnonzero(at_peak)[0]]) if at_peak.any() else None,
    }
    val = res.validity
    pos_err, end_speed_err = end_errors(t, z[:, X], z[:, X_DOT], x_ref, v_ref, rule.final_window_s)
    reason = judge(res.fell, val.physically_valid, pos_err, end_speed_err, rec["commanded_distance_m"], rule)
    rec.update({
        "kind": scenario.kind, "physically_valid": bool(val.physically_valid),
        "validity_violations": [v.name for v in val.validity_violations],
        "min_normal_force_N": float(val.min_normal_force_N),
        "position_error_m": pos_err, "drift_m": abs(pos_err), "final_speed_error_mps": end_speed_err,
        "completed": reason is None, "not_completed_because": reason,
        "rw_momentum_max_Nms": float(p.I_R * np.max(np.abs(res.z[:, OMEGA]))),
    })
    du = np.diff(res.u[:n, 0])
    rec["drive_current_chatter_A"] = float(np.sqrt(np.mean(du**2))) if du.size else 0.0
    tilt = np.rad2deg(z[:, THETA])
    rec["tilt_rms_deg"] = float(np.sqrt(np.mean(tilt**2)))
    rec["late_tilt_max_deg"] = float(np.max(np.abs(tilt[t >= t[-1] - 1.0])))  # the last second
    rec.update(_nmpc_model_record(hist, n))
    rec["saturated_fraction"] = saturated_fraction(res.u, p, n)
    rec.update(_offset_record(res, hist, n))
    # estimation by kind of ground under the wheel (transitions left out)
    kinds = {"dry": mu_peak > 0.5, "ice": (mu_peak > 0.03) & (mu_peak < 0.06), "frictionless": mu_peak < 1e-3}
    err = hist["mu_hat"][:n] - res.mu[:n]
    rec["mu_rms_error_by_surface"] = {k: (float(np.sqrt(np.mean(err[m] ** 2))) if m.any() else None)
                                      for k, m in kinds.items()}
    rec["k_hat_median_by_surface"] = {k: (float(np.median(hist["k_hat"][:n][m])) if m.any() else None)
                                      for k, m in kinds.items()}
    series = {
        "t": t, "x": z[:, X], "theta_deg": np.rad2deg(z[:, THETA]), "x_dot": z[:, X_DOT], "v_ref": v_ref,
        "x_ref": x_ref,
        "phi_dot": z[:, PHI_DOT], "omega": z[:, OMEGA], "u_drive": res.u[:n, 0], "u_rw": res.u[:n, 1],
        "v_r": res.v_r[:n], "mu": res.mu[:n], "mu_peak_true": mu_peak, "k_true": slope,
        **{k: np.asarray(v[:n], float) for k, v in hist.items()},
    }
    return rec, series
