"""The closed-loop simulator: accuracy, fall handling, equivalence of its paths, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from twr.controller import LinearController, LinearStateFeedback
from twr.disturbance import Push
from twr.interpretation import resolve
from twr.lqr import design, tuned_weights
from twr.rig.config import rig_config
from twr.rig.designs import RW_AUGMENTED, rig_controller
from twr.rig.sensors import SensorModel
from twr.rig.voltage_motor import VoltageLimitedDrive
from twr.simulate import ControllerError, SimConfig, simulate
from twr.state import N_STATES, OMEGA, PHI_DOT, THETA, THETA_DOT, X_DOT, initial_state
from twr.surfaces import get_surface


class Wrapped:
    """A non-linear-looking controller so the simulator uses its generic Python loop."""

    def __init__(self, inner: LinearStateFeedback | LinearController) -> None:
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
    ref = simulate(geared, surf, ctrl, initial_state(10),
                   SimConfig(duration_s=0.3, control_rate_hz=50.0, integrator="cvodes"))
    errs = []
    for n in (2, 4):
        r = simulate(geared, surf, ctrl, initial_state(10),
                     SimConfig(duration_s=0.3, control_rate_hz=50.0, substeps=n, compile=False))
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


# --------------------------------------------------------------------------- #
# the one loop: options, the compiled path and the Python loop                  #
# --------------------------------------------------------------------------- #

NOISY = SensorModel(tilt_bias_deg=0.5, tilt_drift_deg_per_sqrt_s=0.02, tilt_noise_deg=0.1, rate_noise_deg_s=0.3,
                    rw_noise_rad_s=0.05, wheel_noise_rad_s=0.05, position_noise_m=0.002, speed_noise_m_s=0.01,
                    delay_steps=(1, 2, 0, 1))
TIGHT = VoltageLimitedDrive(supply_V=3.0, resistance_ohm=0.3, k_e=1.5 / 24.0, gear_ratio=24.0)  # binds at 2 rad/s


def _mixed_controller(p) -> LinearController:
    """A LinearController that drives both motors from the state and an integral of theta (any linear controller)."""
    G = _rw(p).gain
    B = np.zeros((1, N_STATES))
    B[0, THETA] = 0.02
    return LinearController("mixed", A=[[1.0]], B=B, C=[[-2.0], [-5.0]], D=G, dt=0.02)


@pytest.mark.parametrize("surface", ["ice", "rig", "no_slip"])
def test_python_loop_equals_compiled_loop_with_every_option(geared, surface):
    """Sensor delays and errors, pushes and the voltage-limited drive: the compiled path of a LinearController and
    the generic Python loop around the same controller give the same trajectory, measurement and currents."""
    cfg = SimConfig(duration_s=3.0, control_rate_hz=50.0, substeps=8)
    surf = get_surface(surface)
    pushes = (Push(0.5, 4.0), Push(1.23, -3.0, 0.05))
    kw = dict(sensor=NOISY, seed=4, drive=TIGHT, pushes=pushes)
    fast = _mixed_controller(geared)
    slow = Wrapped(_mixed_controller(geared))
    a = simulate(geared, surf, fast, initial_state(3.0), cfg, **kw)
    b = simulate(geared, surf, slow, initial_state(3.0), cfg, **kw)
    assert a.meta["loop"] == "compiled" and b.meta["loop"] == "python"
    assert slow.calls == cfg.n_steps and not a.fell
    np.testing.assert_allclose(a.z, b.z, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(a.y, b.y, rtol=1e-9, atol=1e-11)
    np.testing.assert_allclose(a.u, b.u, rtol=1e-9, atol=1e-10)
    np.testing.assert_array_equal(a.f_push, b.f_push)
    # the controller state lives in the controller: after the compiled run it holds the integral of theta measured
    assert fast.state[0] == pytest.approx(0.02 * np.sum(a.y[:-1, THETA]), rel=1e-9)
    assert slow.inner.state[0] == pytest.approx(fast.state[0], rel=1e-9)
    # every option acts: without it the run differs
    for drop in ("sensor", "drive", "pushes"):
        other = dict(kw, **{drop: None if drop != "pushes" else ()})
        c = simulate(geared, surf, fast, initial_state(3.0), cfg, **other)
        assert np.max(np.abs(c.z - a.z)) > 1e-6, drop


def test_linear_controller_output_and_state_update(geared):
    """u[k] = C xc[k] + D y[k], xc[k+1] = A xc[k] + B y[k], checked on the recorded trajectory (compiled path)."""
    ctrl = _mixed_controller(geared)
    cfg = SimConfig(duration_s=1.0, control_rate_hz=50.0, substeps=8)
    r = simulate(geared, get_surface("no_slip"), ctrl, initial_state(2.0), cfg)
    xc = np.concatenate([[0.0], np.cumsum(0.02 * r.z[:-1, THETA])])
    u = r.z @ ctrl.D.T + xc[:, None] @ ctrl.C.T
    np.testing.assert_allclose(r.u[:-1], np.clip(u[:-1], -geared.i_max_drive, geared.i_max_drive), atol=1e-10)


def test_the_rig_controller_owns_its_integral(geared):
    """The augmented rig controller is a LinearController: the simulator has no integrator of its own, and a
    second run after reset starts from xi = 0 again."""
    cfg = rig_config(2.0)
    ctrl = rig_controller(RW_AUGMENTED, geared, cfg.dt)
    assert isinstance(ctrl, LinearController) and ctrl.n_states == 1
    a = simulate(geared, get_surface("rig"), ctrl, initial_state(2.0), cfg)
    assert ctrl.state[0] == pytest.approx(cfg.dt * np.sum(a.z[:-1, OMEGA]), rel=1e-9)
    b = simulate(geared, get_surface("rig"), ctrl, initial_state(2.0), cfg)
    np.testing.assert_array_equal(a.z, b.z)


def test_controller_gets_a_copy_and_z0_is_not_mutated(geared):
    class Vandal:
        name = "vandal"

        def __init__(self, inner):
            self.inner = inner

        def reset(self):
            pass

        def __call__(self, t, y):
            u = self.inner(t, y.copy())
            y[:] = 1e3  # writes into what it was given
            return u

    z0 = initial_state(5.0)
    keep = z0.copy()
    cfg = SimConfig(duration_s=0.5)
    ref = simulate(geared, get_surface("ice"), _rw(geared), z0, cfg)
    res = simulate(geared, get_surface("ice"), Vandal(_rw(geared)), z0, cfg)
    np.testing.assert_array_equal(z0, keep)
    np.testing.assert_allclose(res.z, ref.z, rtol=1e-10, atol=1e-12)
    res = simulate(geared, get_surface("ice"), Vandal(_rw(geared)), z0, cfg, sensor=NOISY, seed=1)
    assert np.all(np.abs(res.z[:, THETA]) < 1.0)


class _Returns:
    def __init__(self, value, name="bad_ctrl"):
        self.value, self.name = value, name

    def reset(self):
        pass

    def __call__(self, t, y):
        return self.value if t >= 0.05 else np.zeros(2)


@pytest.mark.parametrize("value, error, text", [
    (np.zeros(3), ControllerError, r"shape \(3,\)"),
    (np.zeros((2, 1)), ControllerError, r"shape \(2, 1\)"),
    (np.array([1.0 + 2j, 0.0]), ControllerError, "complex"),
    (np.array([np.inf, 0.0]), FloatingPointError, "non-finite"),
    (["a", "b"], ControllerError, "non-numeric"),
])
def test_bad_controller_output_names_the_controller_and_the_time(geared, value, error, text):
    with pytest.raises(error, match=text) as exc:
        simulate(geared, get_surface("ice"), _Returns(value), initial_state(5.0), SimConfig(duration_s=0.2))
    assert "bad_ctrl" in str(exc.value) and "t=0.0500 s" in str(exc.value)


def test_bad_inputs_are_rejected_before_simulating(geared):
    ctrl = _rw(geared)
    surf = get_surface("ice")
    with pytest.raises(ValueError, match="z0"):
        simulate(geared, surf, ctrl, np.zeros(5))
    with pytest.raises(ValueError, match="z0"):
        simulate(geared, surf, ctrl, np.full(N_STATES, np.nan))
    with pytest.raises(ValueError, match="seed"):
        simulate(geared, surf, ctrl, initial_state(5.0), sensor=NOISY)
    with pytest.raises(ValueError, match="pushes"):
        simulate(geared, surf, ctrl, initial_state(5.0), SimConfig(duration_s=1.0), pushes=[Push(1.0, 1.0)])
    with pytest.raises(TypeError, match="pushes"):
        simulate(geared, surf, ctrl, initial_state(5.0), pushes=[(0.1, 1.0)])
    with pytest.raises(ValueError, match="dt"):
        simulate(geared, surf, _mixed_controller(geared), initial_state(5.0), SimConfig(duration_s=1.0))
    with pytest.raises(ValueError, match="t_s"):
        Push(-1.0, 1.0)
    with pytest.raises(ValueError, match="duration_s"):
        Push(1.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="impulse_Ns"):
        Push(1.0, float("inf"))


class _Counting:
    """A stateful Python controller with a per-step record."""

    name = "counting"

    def __init__(self, inner):
        self.inner, self.k = inner, 0

    def reset(self):
        self.k = 0

    def __call__(self, t, y):
        self.k += 1
        return self.inner(t, y)

    def info(self):
        return {"step": self.k, "even": self.k % 2 == 0, "status": "ok" if self.k % 3 else "late", "t_ms": 0.5}


def test_info_is_recorded_per_period_and_saved(geared, tmp_path):
    cfg = SimConfig(duration_s=0.1)
    res = simulate(geared, get_surface("ice"), _Counting(_rw(geared)), initial_state(5.0), cfg, sensor=NOISY, seed=2)
    assert set(res.info) == {"step", "even", "status", "t_ms"}
    np.testing.assert_array_equal(res.info["step"], np.arange(1, cfg.n_steps + 1))
    assert res.info["step"].dtype == float and res.info["status"].dtype.kind == "U"
    assert list(res.info["status"][:3]) == ["ok", "ok", "late"]
    path = tmp_path / "run.npz"
    res.save_npz(str(path))
    data = np.load(path)
    np.testing.assert_array_equal(data["info_step"], res.info["step"])
    np.testing.assert_array_equal(data["y_theta"], res.y[:, THETA])
    assert "y_theta" not in np.load(_save(simulate(geared, get_surface("ice"), _rw(geared), initial_state(5.0), cfg),
                                          tmp_path / "plain.npz"))


def _save(res, path):
    res.save_npz(str(path))
    return path


def test_the_measurement_is_the_delayed_state_plus_the_seeded_errors(geared):
    """y[k] = z[k - d] + e[k] on every channel, in the Python loop as in the compiled one."""
    from twr.rig.sensors import measure

    cfg = SimConfig(duration_s=0.5, control_rate_hz=100.0)
    for ctrl in (_rw(geared), Wrapped(_rw(geared))):
        r = simulate(geared, get_surface("ice"), ctrl, initial_state(5.0), cfg, sensor=NOISY, seed=8)
        ref = measure(NOISY, r.z, NOISY.errors(cfg.n_steps + 1, cfg.dt, 8))
        np.testing.assert_array_equal(r.y[:-1], ref[:-1])
        assert np.max(np.abs(r.y[:, X_DOT] - r.z[:, X_DOT])) > 1e-4  # the added channels have their errors
        np.testing.assert_array_equal(r.y[-1], r.y[-2])  # the last sample repeats the last period


def test_voltage_limit_binds_in_the_loop(geared):
    """With a 3 V supply the drive current is capped by the back-EMF window at the recorded wheel speed."""
    from twr.rig.voltage_motor import current_window

    cfg = SimConfig(duration_s=1.0, control_rate_hz=50.0, substeps=8)
    r = simulate(geared, get_surface("no_slip"), _rw(geared), initial_state(8.0), cfg, drive=TIGHT)
    lo, hi = current_window(TIGHT, r.z[:, PHI_DOT] - r.z[:, THETA_DOT])
    assert np.all(r.u[:, 0] <= hi + 1e-12) and np.all(r.u[:, 0] >= lo - 1e-12)
    assert np.any(np.isclose(r.u[:, 0], hi) | np.isclose(r.u[:, 0], lo))
    assert r.meta["drive"]["supply_V"] == 3.0


def test_a_stateless_linear_controller_is_the_state_feedback(geared):
    G = _rw(geared).gain
    cfg = SimConfig(duration_s=1.0)
    a = simulate(geared, get_surface("ice"), LinearStateFeedback("g", G), initial_state(5.0), cfg)
    b = simulate(geared, get_surface("ice"), LinearController("g", np.zeros((0, 0)), np.zeros((0, N_STATES)),
                                                              np.zeros((2, 0)), G, dt=cfg.dt), initial_state(5.0), cfg)
    np.testing.assert_array_equal(a.z, b.z)


@pytest.mark.parametrize("wrap", [False, True])
def test_a_run_that_starts_fallen_calls_no_controller(geared, wrap):
    ctrl = Wrapped(_rw(geared)) if wrap else _rw(geared)
    res = simulate(geared, get_surface("ice"), ctrl, initial_state(50.0), SimConfig(duration_s=0.5),
                   sensor=NOISY, seed=0)
    assert res.fell and res.t_fall == 0.0 and len(res.t) == 1
    np.testing.assert_array_equal(res.u, 0.0)
    if wrap:
        assert ctrl.calls == 0


def test_number_of_control_steps_is_bounded():
    from twr.simulate import MAX_STEPS

    with pytest.raises(ValueError, match="at least 1"):
        SimConfig(duration_s=1e-5)  # zero periods at 1 kHz
    with pytest.raises(ValueError, match="MAX_STEPS"):
        SimConfig(duration_s=MAX_STEPS / 1000.0 + 1.0)
    assert SimConfig(duration_s=600.0).n_steps == 600_000


def test_a_controller_exception_names_the_controller():
    from twr.interpretation import resolve
    from twr.state import initial_state
    from twr.surfaces import get_surface

    class Broken:
        name = "broken"

        def reset(self):
            pass

        def __call__(self, t, y):
            raise ZeroDivisionError("oops")

    with pytest.raises(ZeroDivisionError) as info:
        simulate(resolve("geared"), get_surface("ice"), Broken(), initial_state(5.0), SimConfig(duration_s=0.1))
    assert any("broken" in note for note in getattr(info.value, "__notes__", []))


def test_one_compiled_loop_serves_every_plant_of_a_structure(geared):
    """The compiled chunk takes the plant's numbers (and an Eq. 2 law's coefficients) as inputs."""
    import dataclasses
    import math

    from twr.friction import PaperFriction
    from twr.simulate import parameter_vector
    from twr.simulate.step import clear_compiled_loops, compiled_loops
    from twr.surfaces import Surface

    ctrl = design("baseline", geared, tuned_weights("geared", "baseline")).feedback()
    other = dataclasses.replace(geared, m_P=geared.m_P * 1.08, I_P=geared.I_P * 0.85, k_drive=geared.k_drive * 0.9,
                                com_offset=math.radians(2.5))
    laws = [PaperFriction(C1=0.36, C2=0.30, A1=2.1, A2=1.7, name="ice"), PaperFriction(name="ice")]
    cfg = SimConfig(duration_s=1.2)
    runs = [(p, Surface("ice", "slip", law)) for p in (geared, other) for law in laws]
    clear_compiled_loops()
    z0 = initial_state(8.0)
    results = [simulate(p, s, ctrl, z0, cfg) for p, s in runs]
    assert compiled_loops() == 1  # one structure, four plants
    assert len({tuple(parameter_vector(p, s)) for p, s in runs}) == 4
    for (p, s), res in zip(runs, results, strict=True):
        python = simulate(p, s, Wrapped(ctrl), z0, cfg)  # the Python loop builds its step for this plant
        assert res.meta["loop"] == "compiled" and python.meta["loop"] == "python"
        assert res.z.shape == python.z.shape
        np.testing.assert_allclose(res.z, python.z, rtol=0, atol=1e-11)
    # the plants differ, and so do the trajectories
    assert np.max(np.abs(results[0].z[:300, THETA] - results[2].z[:300, THETA])) > 1e-3
    assert np.max(np.abs(results[0].z[:300, THETA] - results[1].z[:300, THETA])) > 1e-6


def test_one_compiled_loop_serves_every_drive(geared):
    """A voltage-limited drive's numbers are inputs of the compiled chunk too: drives of other supply voltages and
    motor constants share one compiled function, and each run equals the Python loop (whose step has the drive's
    numbers as constants) to rounding.  The drives bind: the trajectories differ from each other."""
    import dataclasses

    from twr.rig.voltage_motor import drive_for
    from twr.simulate import parameter_vector
    from twr.simulate.step import DRIVE_FIELDS, clear_compiled_loops, compiled_loops

    ctrl = design("low_friction", geared, tuned_weights("geared", "low_friction")).feedback()
    base = drive_for("geared")  # 48 rad/s no-load wheel speed
    drives = [base, dataclasses.replace(base, supply_V=6.0), dataclasses.replace(base, supply_V=9.0, k_e=0.1)]
    surface, cfg, z0 = get_surface("frictionless"), SimConfig(duration_s=1.0), initial_state(4.0)
    clear_compiled_loops()
    results = [simulate(geared, surface, ctrl, z0, cfg, drive=d) for d in drives]
    assert compiled_loops() == 1  # one structure, three drives
    for d in drives:
        np.testing.assert_array_equal(parameter_vector(geared, surface, d)[-len(DRIVE_FIELDS):],
                                      [d.supply_V, d.resistance_ohm, d.k_e, d.gear_ratio])
    for d, res in zip(drives, results, strict=True):
        python = simulate(geared, surface, Wrapped(ctrl), z0, cfg, drive=d)
        assert res.meta["loop"] == "compiled" and python.meta["loop"] == "python"
        assert res.z.shape == python.z.shape
        np.testing.assert_allclose(res.z, python.z, rtol=0, atol=1e-11)
    # the 6 V drive's no-load speed is 4 rad/s: its wheel is capped well below the 48 rad/s drive's
    w = [float(np.max(np.abs(r.z[:, PHI_DOT] - r.z[:, THETA_DOT]))) for r in results]
    assert w[1] < drives[1].no_load_speed() * 1.05 < w[0]
    assert np.max(np.abs(results[1].z[:300, THETA] - results[2].z[:300, THETA])) > 1e-4


@pytest.mark.parametrize("surface", ["ice", "no_slip"])
def test_loads_are_computed_on_first_access_from_the_recorded_run(surface):
    """Torques, slip and contact forces are not computed by simulate; on access they equal the plant's functions
    evaluated on the recorded states and applied currents (with the push force where there is one)."""
    from twr.dynamics import contact_forces, relative_velocity
    from twr.motor import motor_torques

    p = resolve("geared")
    ctrl = design("reaction_wheel", p, tuned_weights("geared", "reaction_wheel")).feedback()
    res = simulate(p, get_surface(surface), ctrl, initial_state(10.0), SimConfig(duration_s=1.0),
                   pushes=(Push(t_s=0.3, impulse_Ns=0.5),))
    assert "values" not in res.loads.__dict__
    T_M, T_R = motor_torques(p, res.z.T, res.u[:, 0], res.u[:, 1])
    _, N, mu = contact_forces(p, get_surface(surface), res.z.T, T_M, T_R, res.f_push)
    np.testing.assert_array_equal(res.T_M, T_M)
    np.testing.assert_array_equal(res.T_R, T_R)
    np.testing.assert_array_equal(res.normal_force, N)
    np.testing.assert_array_equal(res.mu, mu)
    np.testing.assert_array_equal(res.v_r, relative_velocity(p, res.z.T))
    assert "values" in res.loads.__dict__ and res.T_M.shape == res.t.shape
    assert np.any(res.f_push != 0) and np.ptp(res.normal_force) > 0
