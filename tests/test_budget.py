"""Budgets: the time-weighted capacity against an independent integration, and the kept keys."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from study.reproduce_paper.budget import BUDGET_KEYS, bound_comparison, budget, weighted_capacity
from twr.interpretation import resolve


def _weighted_impulse(k, inertia, b, lam, u_of_t, t_end=3.0):
    """int e^{-lambda t} T dt for I w_dot = T = k u(t) - b w, by SciPy's adaptive RK45."""

    def rhs(t, y):
        T = k * u_of_t(t) - b * y[0]
        return [T / inertia, math.exp(-lam * t) * T]

    sol = solve_ivp(rhs, (0.0, t_end), [0.0, 0.0], rtol=1e-10, atol=1e-12, max_step=0.005)
    return sol.y[1, -1]


@pytest.mark.parametrize("b", [0.0, 0.7, 2.8])
def test_weighted_capacity_is_the_spin_up_integral_at_constant_current(b):
    k, i, inertia, lam = 3.0, 5.0, 0.178, 10.56
    assert weighted_capacity(k, i, inertia, b, lam) == pytest.approx(
        _weighted_impulse(k, inertia, b, lam, lambda t: i), rel=1e-6
    )


def test_no_admissible_current_beats_the_weighted_capacity():
    k, i, inertia, b, lam = 3.0, 5.0, 0.178, 2.8, 10.56
    cap = weighted_capacity(k, i, inertia, b, lam)
    rng = np.random.default_rng(12)  # seeded: random piecewise-constant currents within +-i
    for _ in range(5):
        levels = rng.uniform(-i, i, 40)
        val = _weighted_impulse(k, inertia, b, lam, lambda t, lv=levels: lv[min(int(t / 0.05), 39)])
        assert val <= cap + 1e-9


def test_budget_numbers_for_the_geared_reading():
    p = resolve("geared")
    bud = budget(p)
    assert set(bud) == set(BUDGET_KEYS)
    lam, J = bud["frictionless_pole_rad_s"], bud["frictionless_inertia_kgm2"]
    assert bud["drive_impulse_capacity_Nms"] == pytest.approx(0.178 * 15 / 2.8)  # the kept asymptotic key
    assert bud["drive_weighted_capacity_Nms"] == pytest.approx(15 * 0.178 / (lam * 0.178 + 2.8))
    assert bud["drive_impulse_capacity_Nms"] / bud["drive_weighted_capacity_Nms"] == pytest.approx(
        1 + lam * 0.178 / 2.8
    )
    assert bud["frictionless_needed_impulse_Nms"] == pytest.approx(J * lam * math.radians(10))
    assert (
        bud["drive_weighted_margin_Nms"] < 0 < bud["drive_rw_weighted_margin_Nms"]
    )  # drive alone cannot return from 10 deg
    assert bud["drive_static_torque_margin_Nm"] == pytest.approx(15 - 43 * 0.2 * 9.81 * math.sin(math.radians(10)))
    assert bud["drive_static_max_tilt_deg"] == pytest.approx(math.degrees(math.asin(15 / (8.6 * 9.81))))


def test_lossless_capacity_is_torque_over_pole():
    p = resolve("geared_lossless")
    bud = budget(p)
    assert bud["drive_weighted_capacity_Nms"] == pytest.approx(15 / bud["frictionless_pole_rad_s"])
    assert math.isinf(bud["drive_impulse_capacity_Nms"])


def test_bad_tilt_is_refused():
    with pytest.raises(ValueError, match="tilt_deg"):
        budget(resolve("geared"), float("nan"))


@pytest.mark.slow
def test_bounds_bracket_the_simulated_limits_for_the_geared_reading():
    rows = {r["actuators"]: r["max_tilt_deg"] for r in bound_comparison("geared", "frictionless")}
    for act, v in rows.items():
        # controllers at most the any-input frontier; the static torque bound is an upper ceiling
        for name in ("baseline", "low_friction", "reaction_wheel"):
            if name in v and v[name] is not None:
                assert v[name] <= v["any_input"] + 0.1, (act, name)
        assert v["any_input"] <= v["static_torque"]
        # the time-weighted closed form and the exact linear limit agree to within the body-rate coupling
        assert v["time_weighted"] == pytest.approx(v["linear"], rel=0.1)
    assert rows["drive"]["any_input"] < 10 < rows["drive+rw"]["any_input"]
