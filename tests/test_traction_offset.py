"""The traction EKF's tilt-offset state and the study's ``[offset]`` variants on the sensor-in-the-loop scenario."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from study.traction_study import controllers as tc
from study.traction_study import metrics as tm
from study.traction_study import scenarios as tsc
from study.traction_study.session import BASE_SEED
from twr.estimation import MeasurementModel, TractionObserver
from twr.estimation.ekf import FrictionEKF
from twr.interpretation import MAIN, resolve
from twr.lqr import design, tuned_weights
from twr.reference import EstimatingTracking, Reference, ReferenceTracking, VelocityProfile
from twr.rig.sensors import SECTION5_SENSOR, SensorModel
from twr.simulate import SimConfig, simulate
from twr.state import N_STATES, THETA, X
from twr.surfaces import get_surface

P = resolve(MAIN)
SENSOR_SCENARIO = next(s for s in tsc.SCENARIOS if s.sensor_in_loop)


def _z0(sc: tsc.Scenario) -> np.ndarray:
    return sc.initial_state(P)


@pytest.mark.parametrize("surface, delays", [("ice", (0, 0, 0, 0)), ("frictionless", (1, 1, 0, 0)),
                                             ("course_dry", (1, 1, 0, 0))])
def test_offset_state_learns_a_known_tilt_bias(surface, delays):
    """A 1.3 deg bias (not the filter's prior, 0) under exact feedback: learned within 2 s, and it stays."""
    cfg = SimConfig(duration_s=5.0, control_rate_hz=tc.CONTROL_RATE_HZ, substeps=tc.SUBSTEPS)
    sensor = replace(SensorModel(), tilt_bias_deg=1.3, rate_noise_deg_s=0.3, delay_steps=delays)
    obs = TractionObserver(P, MeasurementModel(sensor, cfg.dt, cfg.n_steps + 1, seed=5), tilt_offset=True)
    G = design("reaction_wheel", P, tuned_weights(MAIN, "reaction_wheel")).plant_gain
    ref = Reference(VelocityProfile.hold(), P)
    ctrl = EstimatingTracking(ReferenceTracking("reaction_wheel", G, ref), obs)
    z0 = np.zeros(N_STATES)
    z0[THETA] = math.radians(2.0)
    res = simulate(P, get_surface(surface), ctrl, z0, cfg)
    assert not res.fell
    off = np.rad2deg([h["tilt_offset_hat"] for h in ctrl.history])
    after = off[int(2.0 / cfg.dt):]
    assert np.max(np.abs(after - 1.3)) < 0.05
    assert math.degrees(obs.ekf.offset_std) < 0.2


def test_without_the_offset_state_the_filter_is_the_old_one():
    ekf = FrictionEKF(P, 0.02, delays=(1, 1, 0, 0))
    assert ekf.xa.shape == (9,) and ekf.offset == 0.0 and ekf.offset_std == 0.0
    assert FrictionEKF(P, 0.02, delays=(1, 1, 0, 0), tilt_offset=True).xa.shape == (10,)


def test_no_sensor_run_is_unchanged():
    """traction_aware on a short no-sensor course run: the numbers of the code without the offset state.

    Golden values of a long computation, so compared with a tolerance (tests/conftest.py): another machine's BLAS
    and SIMD kernels change the last bits (seen: 1.2424380611385533 against ...546).  A change of the filter's
    arithmetic moves them by far more than 1e-9.  Recorded again for issue 17 (the ground speed from the inertial
    odometry filter with the tilt drift's leak, fed back by default: before it, 3.0997336216224904 and
    1.2424380611385546).
    """
    sc = tsc.Scenario("short_strip", "course_ice_strip", VelocityProfile.ramp(0.3, 0.2, 1.0), 3.0, x0_m=2.5)
    ctrl = tc.make_controller("traction_aware", P, sc, 7, {})
    res = simulate(P, get_surface(sc.surface), ctrl, _z0(sc), tc.sim_config(sc.duration_s))
    mu = np.array([h["mu_hat"] for h in ctrl.history])
    assert float(res.z[-1, X]) == pytest.approx(3.0998016990885375, rel=1e-9, abs=0.0)
    assert float(mu.sum()) == pytest.approx(1.2423401106669434, rel=1e-9, abs=0.0)
    assert "tilt_offset_hat" not in ctrl.history[0]


def test_offset_variants_run_only_with_the_sensor_in_the_loop():
    exact = next(s for s in tsc.SCENARIOS if not s.sensor_in_loop)
    for c in tc.OFFSET_CONTROLLERS:
        assert tc.runs_on(c, SENSOR_SCENARIO) and not tc.runs_on(c, exact)
    assert all(tc.runs_on(c, exact) for c in tc.CONTROLLERS if c not in tc.OFFSET_CONTROLLERS)
    with pytest.raises(tsc.ScenarioError, match="exact feedback"):
        tc.make_controller("traction_aware[offset]", P, exact, 1, {})
    obs = tc.observer(P, tc.sim_config(1.0), 1, errors_applied=False, tilt_offset=True)
    with pytest.raises(ValueError, match="apply_errors=False"):
        obs.feedback(np.zeros(N_STATES))


def _run(name: str) -> dict:
    sc = SENSOR_SCENARIO
    seed = BASE_SEED + list(tsc.SCENARIOS).index(sc)
    ctrl = tc.make_controller(name, P, sc, seed, {})
    res = simulate(P, get_surface(sc.surface), ctrl, _z0(sc), tc.sim_config(sc.duration_s),
                   sensor=SECTION5_SENSOR, seed=seed)
    hist = {k: np.array([h[k] for h in ctrl.history]) for k in ctrl.history[0]}
    return tm.run_metrics(P, sc, res, hist)[0]


def test_traction_aware_offset_variant_completes_the_sensor_scenario():
    """The bare controller is in a saturated limit cycle there; the variant completes without saturating."""
    bare, fix = _run("traction_aware"), _run("traction_aware[offset]")
    assert not bare["completed"] and bare["saturated_fraction"] > 0.3
    assert fix["completed"] and not fix["fell"]
    assert fix["saturated_fraction"] < 0.02
    assert fix["velocity_rms_error_mps"] < 0.1
    assert abs(fix["tilt_offset_hat_final_deg"] - fix["tilt_error_final_deg"]) < 0.1


def test_nmpc_offset_variant_balances_where_the_bare_one_falls():
    bare, fix = _run("nmpc_rti[ice model]"), _run("nmpc_rti[ice model][offset]")
    assert bare["fell"]
    assert fix["completed"] and fix["saturated_fraction"] < 0.05


def test_report_explains_the_sensor_run_from_the_records():
    from reports.traction_study import why_incomplete

    def rec(c: str, s: str, **kw: object) -> dict:
        r = {"controller": c, "scenario": s, "fell": False, "t_fall_s": None, "completed": False, "distance_m": -2.0,
             "commanded_distance_m": 4.0, "velocity_rms_error_mps": 0.5, "peak_drive_current_A": 5.0,
             "peak_rw_current_A": 5.0, "rw_speed_max_rad_s": 60.0, "saturated_fraction": 0.6}
        return r | kw

    s = SENSOR_SCENARIO.name
    by = {("traction_aware", s): rec("traction_aware", s),
          ("traction_aware[offset]", s): rec("traction_aware[offset]", s, completed=True, distance_m=4.2,
                                             saturated_fraction=0.005, tilt_offset_hat_final_deg=1.06,
                                             tilt_error_final_deg=1.05)}
    abl = [{"scenario": s, "controller": "traction_aware", "case": "delay", "fell": True, "t_fall_s": 5.0,
            "completed": False, "distance_m": 1.5, "commanded_distance_m": 4.0, "saturated_fraction": 0.65}]
    text = why_incomplete(by[("traction_aware", s)], SENSOR_SCENARIO.record(), by, abl)
    assert "60 % of the periods" in text and "the one-period IMU delay alone: fell at 5.0 s" in text
    assert "'[offset]' variant" in text and "completed: 4.20 m" in text and "1.06 deg" in text
