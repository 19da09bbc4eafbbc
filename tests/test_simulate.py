"""The closed-loop simulator: accuracy, fall handling, equivalence of its paths, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from twr.controller import LinearStateFeedback
from twr.interpretation import resolve
from twr.lqr import design, tuned_weights
from twr.simulate import SimConfig, simulate
from twr.state import N_STATES, THETA, initial_state
from twr.surfaces import get_surface


class Wrapped:
    """A non-linear-looking controller so the simulator uses its generic Python loop."""

    def __init__(self, inner: LinearStateFeedback) -> None:
        self.inner, self.name, self.calls = inner, inner.name, 0

    def reset(self) -> None:
        self.calls = 0

    def __call__(self, t: float, z: np.ndarray) -> np.ndarray:
        self.calls += 1
        return self.inner(t, z)


@pytest.fixture(scope="module")
def geared():
    return resolve("geared")


def _rw(p):
    return design("reaction_wheel", p, tuned_weights("geared", "reaction_wheel")).feedback()


@pytest.mark.parametrize("surface", ["no_slip", "ice", "frictionless"])
def test_rk4_matches_cvodes(geared, surface):
    ctrl = _rw(geared)
    a = simulate(geared, get_surface(surface), ctrl, initial_state(10), SimConfig(duration_s=1.0))
    b = simulate(geared, get_surface(surface), ctrl, initial_state(10), SimConfig(duration_s=1.0, integrator="cvodes"))
    assert np.max(np.abs(a.theta_deg - b.theta_deg)) < 1e-5
    assert np.max(np.abs(a.z - b.z)) < 1e-4


def test_rk4_converges_at_fourth_order(geared):
    """Halving the step divides the error by about 16 (against a CVODES reference)."""
    ctrl = _rw(geared)
    surf = get_surface("ice")
    ref = simulate(geared, surf, ctrl, initial_state(10), SimConfig(duration_s=0.3, control_rate_hz=50.0, integrator="cvodes"))
    errs = []
    for n in (2, 4):
        r = simulate(geared, surf, ctrl, initial_state(10), SimConfig(duration_s=0.3, control_rate_hz=50.0, substeps=n, compile=False))
        errs.append(np.max(np.abs(r.z - ref.z)))
    assert 10 < errs[0] / errs[1] < 24


def test_compiled_linear_path_equals_python_loop(geared):
    ctrl = _rw(geared)
    cfg = SimConfig(duration_s=0.6)
    wrapped = Wrapped(ctrl)
    a = simulate(geared, get_surface("ice"), ctrl, initial_state(10), cfg)
    b = simulate(geared, get_surface("ice"), wrapped, initial_state(10), cfg)
    assert wrapped.calls == cfg.n_steps  # once per control period, no replay
    np.testing.assert_allclose(a.z, b.z, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(a.u, b.u, rtol=1e-10, atol=1e-12)


def test_fall_is_detected_and_reported_without_nan():
    p = resolve("literal")  # 7.5 N m cannot hold 10 deg
    ctrl = design("baseline", p, tuned_weights("literal", "baseline")).feedback()
    cfg = SimConfig(duration_s=5.0)
    res = simulate(p, get_surface("no_slip"), ctrl, initial_state(10), cfg)
    assert res.fell
    assert res.t_fall == pytest.approx(res.t[-1])
    assert res.t_fall < 5.0
    assert abs(res.theta_deg[-1]) > cfg.fall_angle_deg
    assert np.all(np.abs(res.theta_deg[:-1]) <= cfg.fall_angle_deg)
    assert np.all(np.isfinite(res.z)) and np.all(np.isfinite(res.T_M))


def test_currents_are_saturated(geared):
    ctrl = LinearStateFeedback("hot", np.full((2, N_STATES), -1e3))
    res = simulate(geared, get_surface("no_slip"), ctrl, initial_state(10), SimConfig(duration_s=0.2))
    assert np.max(np.abs(res.u[:, 0])) == pytest.approx(geared.i_max_drive)
    assert np.max(np.abs(res.u[:, 1])) == pytest.approx(geared.i_max_rw)


def test_zero_order_hold(geared):
    """The current is held between samples: a 50 Hz run differs from a 1 kHz run."""
    ctrl = _rw(geared)
    a = simulate(geared, get_surface("ice"), ctrl, initial_state(10), SimConfig(duration_s=1.0, control_rate_hz=1000.0))
    b = simulate(geared, get_surface("ice"), ctrl, initial_state(10), SimConfig(duration_s=1.0, control_rate_hz=50.0))
    assert len(b.t) == 51
    assert abs(a.theta_deg[-1] - b.theta_deg[-1]) > 1e-4 or np.max(np.abs(a.theta_deg[::20] - b.theta_deg)) > 1e-3


def test_deterministic(geared):
    ctrl = _rw(geared)
    a = simulate(geared, get_surface("ice"), ctrl, initial_state(10), SimConfig(duration_s=2.0))
    b = simulate(geared, get_surface("ice"), ctrl, initial_state(10), SimConfig(duration_s=2.0))
    assert np.array_equal(a.z, b.z)


def test_upright_equilibrium_stays(geared):
    ctrl = _rw(geared)
    res = simulate(geared, get_surface("ice"), ctrl, np.zeros(N_STATES), SimConfig(duration_s=1.0))
    assert np.max(np.abs(res.z[:, THETA])) == 0.0


def test_bad_configs():
    with pytest.raises(ValueError, match="duration_s"):
        SimConfig(duration_s=-1)
    with pytest.raises(ValueError, match="integrator"):
        SimConfig(integrator="euler")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="gain"):
        LinearStateFeedback("bad", np.zeros((2, 3)))


def test_controller_returning_nan_raises(geared):
    class Broken:
        name = "broken"

        def reset(self):
            pass

        def __call__(self, t, z):
            return np.array([np.nan, 0.0])

    with pytest.raises(FloatingPointError, match="broken"):
        simulate(geared, get_surface("ice"), Broken(), initial_state(10), SimConfig(duration_s=0.1))


def test_npz_roundtrip(geared, tmp_path):
    import json

    res = simulate(geared, get_surface("ice"), _rw(geared), initial_state(10), SimConfig(duration_s=0.2), meta={"k": 1})
    path = tmp_path / "run.npz"
    res.save_npz(str(path))
    data = np.load(path)
    meta = json.loads(str(data["metadata"]))
    assert meta["k"] == 1 and meta["integrator"]["substeps"] == 4
    np.testing.assert_array_equal(data["theta"], res.z[:, THETA])
