"""Physical validity of a run (twr.validity): lift-off, friction and the motor's no-load speed.

The expected first times are found here from the run's own samples, independently of
:func:`twr.validity.validity`; each check is paired with a run that must not be flagged.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from high_gain_weights import HIGH_GAIN

from twr.contact import Contact
from twr.interpretation import MOTOR_SIDE, resolve
from twr.lqr import design, tuned_weights
from twr.simulate import SimConfig, simulate
from twr.state import PHI_DOT, THETA_DOT, initial_state
from twr.surfaces import get_surface
from twr.validity import MU_MAX_FLOOR, ValidityLimits, limits_for, validity

KEYS = {"min_normal_force_N", "max_friction_utilisation", "max_relative_wheel_speed_rad_s",
        "no_load_wheel_speed_rad_s", "physically_valid", "validity_violations"}
CONTACT_KEYS = {"flight_time_s", "max_height_m", "slide_time_s"}


def _run(reading: str, controller: str, surface: str, duration: float = 2.0, weights=None, **kw):
    """A run of the stored design, or of ``weights`` (the high-gain ones for runs that must leave validity)."""
    p = resolve(reading)
    ctrl = design(controller, p, weights or tuned_weights(reading, controller)).feedback()
    return simulate(p, get_surface(surface), ctrl, initial_state(10.0), SimConfig(duration_s=duration), **kw)


def _first_time(res, flags) -> float:
    return float(res.t[np.flatnonzero(flags)[0]])


def test_limits_for_takes_the_no_load_speed_of_the_reading():
    """72 V over k_e N: 36 V s/rad under motor_side (2 rad/s), 1.5 V s/rad under geared (48 rad/s)."""
    assert limits_for("motor_side").no_load_wheel_speed_rad_s == pytest.approx(72.0 / 36.0, rel=1e-12)
    assert limits_for(MOTOR_SIDE).no_load_wheel_speed_rad_s == pytest.approx(2.0, rel=1e-12)
    assert limits_for("geared").no_load_wheel_speed_rad_s == pytest.approx(72.0 / 1.5, rel=1e-12)
    assert limits_for("geared").mu_max_floor == MU_MAX_FLOOR == ValidityLimits().mu_max_floor
    assert ValidityLimits().no_load_wheel_speed_rad_s is None
    with pytest.raises(ValueError, match="mu_max_floor"):
        ValidityLimits(mu_max_floor=0.0)
    with pytest.raises(ValueError, match="no_load"):
        ValidityLimits(no_load_wheel_speed_rad_s=-1.0)


def test_a_run_that_lifts_off_and_needs_friction_is_flagged():
    """motor_side baseline on no-slip ground (two-sided): N goes negative and |F|/N exceeds 1 before it."""
    res = _run("motor_side", "baseline", "no_slip", weights=HIGH_GAIN["baseline"])
    v = res.validity
    N, mu = res.normal_force, np.abs(res.mu)
    assert not v.physically_valid
    assert v.violated("lift_off").t_s == _first_time(res, N <= 0)
    assert v.violated("friction").t_s == _first_time(res, (N > 0) & (mu > MU_MAX_FLOOR))
    assert v.violated("friction").t_s < v.violated("lift_off").t_s  # it slides before it lifts off
    assert v.violated("wheel_speed") is None  # default limits: no back-EMF
    assert v.min_normal_force_N == pytest.approx(np.min(N), rel=1e-12) and v.min_normal_force_N < -250
    assert v.max_friction_utilisation == pytest.approx(np.max(mu[N > 0]), rel=1e-12)
    rec = v.record()
    assert set(rec) == KEYS and [x["name"] for x in rec["validity_violations"]] == ["lift_off", "friction"]
    json.dumps(rec)  # JSON-ready


def test_a_run_that_needs_more_friction_than_the_floor_has_is_flagged():
    """geared baseline on no-slip ground needs |F|/N up to 0.12 with N > 400 N: valid at mu = 1, not at 0.1."""
    res = _run("geared", "baseline", "no_slip")
    assert res.validity.physically_valid
    tight = validity(res, ValidityLimits(mu_max_floor=0.1))
    mu = np.abs(res.mu)
    assert [x.name for x in tight.validity_violations] == ["friction"]
    assert tight.violated("friction").t_s == _first_time(res, mu > 0.1)
    assert 0.1 < tight.max_friction_utilisation < 0.13 and tight.min_normal_force_N > 400


def test_a_run_within_every_limit_is_valid():
    """geared RW LQR on no-slip ground, with the reading's motor limit (48 rad/s)."""
    res = _run("geared", "reaction_wheel", "no_slip", limits=limits_for("geared"))
    v = res.validity
    assert v.physically_valid and v.validity_violations == ()
    assert v.min_normal_force_N > 400 and v.max_friction_utilisation < 0.1
    assert 1.0 < v.max_relative_wheel_speed_rad_s < 48.0 and v.no_load_wheel_speed_rad_s == pytest.approx(48.0)


def test_the_no_load_speed_is_flagged_under_motor_side():
    """motor_side RW LQR on ice keeps its wheels down but spins them past the 2 rad/s of its back-EMF."""
    res = _run("motor_side", "reaction_wheel", "ice", weights=HIGH_GAIN["reaction_wheel"],
               limits=limits_for("motor_side"))
    w = np.abs(res.z[:, PHI_DOT] - res.z[:, THETA_DOT])
    v = res.validity
    assert [x.name for x in v.validity_violations] == ["wheel_speed"]
    assert v.violated("wheel_speed").t_s == _first_time(res, w > 2.0)
    assert v.max_relative_wheel_speed_rad_s == pytest.approx(np.max(w), rel=1e-12) and v.min_normal_force_N > 100
    assert validity(res, ValidityLimits()).physically_valid  # without a back-EMF limit the run is valid


def test_slip_ground_is_not_checked_against_the_floor():
    """The ice law's own mu stays under its peak; a floor coefficient below it does not flag the run."""
    res = _run("geared", "reaction_wheel", "ice")
    assert validity(res, ValidityLimits(mu_max_floor=0.01)).physically_valid
    utilisation = res.validity.max_friction_utilisation
    assert utilisation == pytest.approx(np.max(np.abs(res.mu)), rel=1e-12) and utilisation > 0.01


def test_a_contact_run_reports_flight_and_slide_instead_of_lift_off():
    """The unilateral contact keeps N >= 0: no lift_off, but flight and slide times and the height are reported."""
    res = _run("motor_side", "baseline", "no_slip", duration=1.0, weights=HIGH_GAIN["baseline"],
               contact=Contact(mu_max=1.0))
    v = res.validity
    rec = v.record()
    assert set(rec) == KEYS | CONTACT_KEYS and v.physically_valid
    assert v.min_normal_force_N == 0.0 and v.max_friction_utilisation == pytest.approx(1.0, rel=1e-9)
    flight = np.count_nonzero(res.contact.mode[:-1] == 2) * 1e-3
    assert rec["flight_time_s"] == pytest.approx(flight, abs=1e-12) and 0.015 < flight < 0.035
    assert 0.0 < rec["slide_time_s"] < 0.2 and rec["max_height_m"] == pytest.approx(res.contact.h.max())
    on_ice = _run("motor_side", "baseline", "ice", duration=0.5, weights=HIGH_GAIN["baseline"], contact=Contact())
    assert on_ice.validity.record()["slide_time_s"] is None
    json.dumps(rec)


def test_validity_is_computed_on_first_access_and_saved(tmp_path):
    res = _run("geared", "reaction_wheel", "no_slip", duration=0.5, limits=limits_for("geared"))
    assert "validity" not in res.__dict__
    first = res.validity
    assert "validity" in res.__dict__ and res.validity is first
    res.save_npz(str(tmp_path / "run.npz"))
    meta = json.loads(str(np.load(tmp_path / "run.npz")["metadata"]))
    assert meta["validity"] == first.record() and meta["validity_limits"]["no_load_wheel_speed_rad_s"] == 48.0


def test_an_invalid_run_is_no_recovery_whatever_its_tilt_does():
    """The study's recovery rule (study.common.recovery): the high-gain baseline under motor_side recovers its tilt
    on no-slip ground, but lifts off on the way; checked against the reading's limits it is no recovery, and the
    bisection for the largest recovered tilt does not count it (while the unchecked rule does)."""
    from study.common.recovery import largest_recovered_tilt, run_recovered, valid_recovery

    limits = limits_for("motor_side")
    res = _run("motor_side", "baseline", "no_slip", weights=HIGH_GAIN["baseline"], limits=limits)
    assert run_recovered(res) and not res.validity.physically_valid
    assert not valid_recovery(res)
    valid = _run("geared", "reaction_wheel", "no_slip", limits=limits_for("geared"))
    assert valid_recovery(valid)
    p = resolve("motor_side")
    ctrl = design("baseline", p, HIGH_GAIN["baseline"]).feedback()
    cfg = SimConfig(duration_s=2.0)
    unchecked = largest_recovered_tilt(p, get_surface("no_slip"), ctrl, cfg, tol_deg=1.0, max_deg=20.0)
    checked = largest_recovered_tilt(p, get_surface("no_slip"), ctrl, cfg, tol_deg=1.0, max_deg=20.0, limits=limits)
    assert unchecked == 20.0 and checked < 10.0
