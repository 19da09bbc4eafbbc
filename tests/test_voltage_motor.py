"""The back-EMF-limited drive of :mod:`twr.rig.voltage_motor`."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from twr.dynamics import state_derivative
from twr.interpretation import resolve
from twr.rig.voltage_motor import (
    SEGWAY_CLASS_DRIVE,
    VoltageLimitedDrive,
    current_window,
    limited_currents,
    limited_state_derivative,
)
from twr.state import N_STATES, PHI_DOT, THETA_DOT
from twr.surfaces import get_surface

DRIVE = VoltageLimitedDrive(supply_V=24.0, resistance_ohm=0.5, k_e=0.0625, gear_ratio=24.0)


def test_window_at_rest_and_at_no_load_speed():
    lo, hi = current_window(DRIVE, 0.0)
    assert (lo, hi) == pytest.approx((-48.0, 48.0))
    w0 = DRIVE.no_load_speed()
    assert w0 == pytest.approx(24.0 / 1.5)
    lo, hi = current_window(DRIVE, w0)
    assert hi == pytest.approx(0.0, abs=1e-12)  # back-EMF equals the supply: no forward current
    assert lo == pytest.approx(-96.0)  # braking is still possible
    assert DRIVE.full_current_speed(5.0) == pytest.approx((24.0 - 2.5) / 1.5)


def test_segway_values():
    assert SEGWAY_CLASS_DRIVE.k_e_wheel == pytest.approx(1.5)  # equals Table 1's K_t,M at the wheel
    assert SEGWAY_CLASS_DRIVE.no_load_speed() == pytest.approx(48.0)


@pytest.mark.parametrize("name, k_e, k_e_wheel, w0", [("geared", 1.5 / 24, 1.5, 48.0), ("literal", 1.5 / 24, 1.5, 48.0),
                                                     ("motor_side", 1.5, 36.0, 2.0)])
def test_drive_constants_follow_the_reading(name, k_e, k_e_wheel, w0):
    """k_e N equals one motor's torque constant at the wheel under the reading (SI: k_e = k_t); 72 V / k_e N."""
    from twr.interpretation import get_interpretation
    from twr.params import TABLE_1
    from twr.rig.voltage_motor import drive_for

    interp = get_interpretation(name)
    d = drive_for(interp)
    p = resolve(interp)
    assert d.gear_ratio == 24.0 and d.supply_V == 72.0
    assert d.k_e_wheel == pytest.approx(p.k_drive / interp.n_drive_motors)  # the reading's per-motor wheel constant
    assert d.k_e_wheel == pytest.approx(TABLE_1.K_tM * interp.drive_gear_ratio)
    assert (d.k_e, d.k_e_wheel, d.no_load_speed()) == pytest.approx((k_e, k_e_wheel, w0))
    assert set(d.reasons) == {"supply_V", "resistance_ohm", "k_e", "gear_ratio"}
    assert drive_for(name) == d


def test_currents_are_limited_by_speed_only_for_the_drive():
    p = resolve("geared")
    z = np.zeros(N_STATES)
    z[PHI_DOT] = 15.0  # relative wheel speed 15 rad/s: back-EMF 22.5 V of 24 V
    u_d, u_r = limited_currents(p, DRIVE, z, [5.0, 5.0])
    assert float(u_d) == pytest.approx((24.0 - 22.5) / 0.5)  # 3 A < 5 A demanded
    assert float(u_r) == 5.0
    u_d, _ = limited_currents(p, DRIVE, z, [-5.0, 0.0])
    assert float(u_d) == -5.0  # against the motion the full current flows
    z[THETA_DOT] = 15.0  # body turning with the wheel: no relative speed, no back-EMF
    u_d, _ = limited_currents(p, DRIVE, z, [5.0, 0.0])
    assert float(u_d) == 5.0


def test_no_drive_is_the_plain_plant(rng):
    p = resolve("geared")
    for surf in ("rig", "no_slip", "ice"):
        z, u = rng.normal(size=N_STATES), rng.uniform(-8, 8, size=2)
        np.testing.assert_array_equal(limited_state_derivative(p, get_surface(surf), z, u, None),
                                      state_derivative(p, get_surface(surf), z, u))


def test_free_wheel_stops_accelerating_at_the_no_load_speed():
    """On the rig with lossless gears and +5 A demanded, the wheel speed saturates just below
    V_s / (k_e N): the back-EMF limit of Sec. 5.1 (the body is held upright for this check)."""
    import casadi as ca

    p = dataclasses.replace(resolve("geared"), b_drive=0.0)
    z = ca.SX.sym("z", N_STATES)
    f = ca.Function("f", [z], [limited_state_derivative(p, get_surface("rig"), z, ca.DM([5.0, 0.0]), DRIVE)])
    y = np.zeros(N_STATES)
    dt = 1e-3
    for _ in range(4000):  # 4 s, explicit Euler is enough for this check; the body is held upright
        d = np.asarray(f(y)).ravel()
        d[1] = d[4] = 0.0
        y = y + dt * d
    assert y[PHI_DOT] == pytest.approx(DRIVE.no_load_speed(), rel=0.02)
    assert y[PHI_DOT] < DRIVE.no_load_speed()
