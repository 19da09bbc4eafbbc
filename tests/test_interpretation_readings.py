"""The readings of Eq. 3's friction term: absolute wheel speed, and Table 1's K_f,M counted once."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from twr.dynamics import state_derivative
from twr.interpretation import INTERPRETATIONS, Interpretation, get_interpretation, resolve
from twr.motor import motor_torques
from twr.params import TABLE_1, ParameterError
from twr.rig.voltage_motor import drive_for
from twr.state import OMEGA, PHI_DOT, THETA, THETA_DOT, X_DOT
from twr.surfaces import get_surface

FRICTION_READINGS = ("geared_absolute", "geared_kf_once", "geared_absolute_kf_once")


def test_each_friction_reading_resolves_to_geared_but_for_its_friction_term():
    g = resolve("geared")
    expect = {
        "geared_absolute": dict(friction_speed="absolute"),
        "geared_kf_once": dict(b_drive=TABLE_1.K_fM),
        "geared_absolute_kf_once": dict(friction_speed="absolute", b_drive=TABLE_1.K_fM),
    }
    for name, changes in expect.items():
        p = resolve(name)
        assert p == dataclasses.replace(g, **changes), name
        assert p.max_drive_torque == pytest.approx(15.0) and p.max_rw_torque == pytest.approx(30.0)
    assert g.b_drive == pytest.approx(2 * TABLE_1.K_fM)  # per gear train: doubled
    assert resolve("geared_kf_once").b_drive == pytest.approx(1.4)  # counted once


def test_every_reading_has_a_distinct_plant_and_a_reason_for_every_choice():
    plants = {n: resolve(n) for n in INTERPRETATIONS}
    for a, b in itertools.combinations(plants, 2):
        assert plants[a] != plants[b], (a, b)
    for it in INTERPRETATIONS.values():
        assert set(it.rationale) == set(it.choices()), it.name
        assert all(isinstance(v, str) and len(v) > 20 for v in it.rationale.values()), it.name
    assert set(FRICTION_READINGS) <= set(INTERPRETATIONS)


def test_the_friction_readings_are_distinguishable_in_the_dynamics():
    """At a state where the body turns and the wheels spin, the four readings give four different accelerations.

    Independent of :func:`twr.motor.gear_speeds`: the gear-friction torques are computed here from Eq. 3 by hand.
    """
    z = np.zeros(7)
    z[THETA], z[THETA_DOT], z[PHI_DOT], z[OMEGA], z[X_DOT] = 0.1, 0.8, 2.5, -3.0, 0.4
    u = np.array([1.0, -0.5])
    ice = get_surface("ice")
    derivs = {}
    for name in ("geared",) + FRICTION_READINGS:
        p = resolve(name)
        T_M, T_R = motor_torques(p, z, u[0], u[1])
        rel = p.friction_speed == "relative"
        w_m = z[PHI_DOT] - z[THETA_DOT] if rel else z[PHI_DOT]
        w_r = z[OMEGA] - z[THETA_DOT] if rel else z[OMEGA]
        b_m = (2 if get_interpretation(name).drive_friction_per_motor else 1) * TABLE_1.K_fM
        assert T_M == pytest.approx(2 * TABLE_1.K_tM * u[0] - b_m * w_m, rel=1e-12)
        assert T_R == pytest.approx(8 * TABLE_1.K_tR * u[1] - TABLE_1.K_fR * w_r, rel=1e-12)
        derivs[name] = np.asarray(state_derivative(p, ice, z, u), dtype=float).ravel()
    for a, b in itertools.combinations(derivs, 2):
        # the drive torques differ by K_f,M x 0.8 rad/s or more: far above round-off
        assert np.max(np.abs(derivs[a] - derivs[b])) > 1e-2, (a, b)


def test_the_friction_readings_share_geared_back_emf():
    """The friction term does not touch the drive's torque constant, so the no-load speed stays 48 rad/s."""
    for name in FRICTION_READINGS:
        assert drive_for(name).no_load_speed() == pytest.approx(drive_for("geared").no_load_speed())
    assert drive_for("geared").no_load_speed() == pytest.approx(72.0 / 1.5)


def test_drive_friction_per_motor_is_checked():
    with pytest.raises(ParameterError, match="drive_friction_per_motor"):
        Interpretation("x", 1.0, 1.0, 2, "relative", False, drive_friction_per_motor=1)  # type: ignore[arg-type]
