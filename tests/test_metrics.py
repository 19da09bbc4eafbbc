"""Tilt metrics on signals with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from twr.metrics import settling_time, tilt_metrics
from twr.simulate import Loads, SimConfig, SimResult
from twr.state import N_STATES, THETA


def _result(t, theta_deg, fell=False):
    n = len(t)
    z = np.zeros((n, N_STATES))
    z[:, THETA] = np.deg2rad(theta_deg)
    zeros = np.zeros(n)
    return SimResult(t=t, z=z, u=np.column_stack([np.full(n, 5.0), -2 * np.ones(n)]), fell=fell,
                     loads=Loads.given(T_M=np.linspace(0, 3, n), T_R=-np.linspace(0, 7, n), v_r=zeros, mu=zeros,
                                       normal_force=zeros),
                     t_fall=float(t[-1]) if fell else None, controller="c", surface="s", config=SimConfig())


def test_damped_oscillation():
    t = np.linspace(0, 10, 10001)
    zeta, wn = 0.3, 4.0
    wd = wn * np.sqrt(1 - zeta**2)
    phi = np.arccos(zeta)
    theta = 10 * np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / np.sin(phi)
    m = tilt_metrics(_result(t, theta))
    os_expected = 100 * np.exp(-zeta * np.pi / np.sqrt(1 - zeta**2))  # classical percent overshoot
    assert m.overshoot_pct == pytest.approx(os_expected, rel=1e-3)
    assert m.overshoot_deg == pytest.approx(os_expected / 10, rel=1e-3)
    env = lambda band: -np.log(band * np.sin(phi)) / (zeta * wn)  # noqa: E731 - envelope bound
    assert m.settling_time_s <= env(0.02) + 1e-3
    assert m.settling_time_5pct_s < m.settling_time_s
    assert m.peak_drive_torque_Nm == pytest.approx(3.0) and m.peak_rw_torque_Nm == pytest.approx(7.0)
    assert m.peak_rw_current_A == pytest.approx(2.0)


def test_monotone_decay_has_no_overshoot_and_exact_settling():
    t = np.linspace(0, 5, 5001)
    theta = 10 * np.exp(-2 * t)
    m = tilt_metrics(_result(t, theta))
    assert m.overshoot_deg == 0.0
    assert m.settling_time_s == pytest.approx(np.log(50) / 2, abs=1e-3)
    assert m.settling_time_5pct_s == pytest.approx(np.log(20) / 2, abs=1e-3)
    assert m.final_tilt_deg == pytest.approx(10 * np.exp(-10))


def test_negative_initial_tilt_overshoot_is_positive_excursion():
    t = np.linspace(0, 1, 101)
    theta = -10 + 12 * t  # ends at +2
    m = tilt_metrics(_result(t, theta))
    assert m.overshoot_deg == pytest.approx(2.0)
    assert m.settling_time_s is None  # never back in the band


def test_fall_has_no_response_metrics():
    t = np.linspace(0, 0.3, 31)
    m = tilt_metrics(_result(t, 10 + 200 * t**2, fell=True))
    assert m.fell and m.t_fall_s == pytest.approx(0.3)
    assert m.overshoot_deg is None and m.settling_time_s is None and m.final_tilt_deg is None


def test_settling_time_edge_cases():
    t = np.arange(5.0)
    assert settling_time(t, np.array([0.0, 0, 0, 0, 0]), 0.1) == 0.0
    assert settling_time(t, np.array([1.0, 0, 1, 0, 0]), 0.1) == 3.0
    assert settling_time(t, np.array([0.0, 0, 0, 0, 1]), 0.1) is None
