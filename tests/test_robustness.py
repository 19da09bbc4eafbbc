"""The robustness campaign's physics, draws, spreads and summaries (issue 10).

Every run goes through :func:`twr.simulate.simulate`, whose compiled loop takes
the plant's numbers as inputs: a campaign run is checked here against a plain
simulate run built independently, on perturbed plants and every surface.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

import study.campaign
from study.robustness import session as cli
from study.robustness.analysis import sensitivity, summary_records
from study.robustness.campaign import CampaignSettings, build_specs
from study.robustness.runs import (
    CONTROLLERS,
    FIFTY_HZ_CONTROLLERS,
    IDEAL_CONTROLLERS,
    LQR_CONTROLLERS,
    ROBOT_NMPC_CONTROLLERS,
    RunSpec,
    controller,
    plant_for,
    run_batch,
    simulate_run,
)
from study.robustness.spreads import DEFAULT_SPREADS, Draw, Spread, SpreadError, check_spreads, draw, parse_spread
from twr.controller import LinearStateFeedback
from twr.disturbance import Push
from twr.friction import PaperFriction
from twr.interpretation import resolve
from twr.lqr import design, tuned_weights
from twr.rig.sensors import SensorModel
from twr.simulate import SimConfig, simulate
from twr.state import N_STATES, THETA, THETA_DOT, X_DOT, initial_state
from twr.surfaces import Surface, get_surface

P0 = resolve("geared")
PERTURBED = dataclasses.replace(
    P0,
    m_P=P0.m_P * 1.08,
    I_P=P0.I_P * 0.85,
    c_P=P0.c_P * 1.05,
    I_W=P0.I_W * 1.1,
    k_drive=P0.k_drive * 0.93,
    b_rw=P0.b_rw * 1.2,
    com_offset=math.radians(2.5),
)
LAW = PaperFriction(C1=0.36, C2=0.30, A1=2.1, A2=1.7, name="ice")
SURFACES = {
    "no_slip": get_surface("no_slip"),
    "ice": Surface("ice", "slip", LAW),
    "frictionless": get_surface("frictionless"),
}
N = 1500  # 1.5 s at 1 kHz


RUN_VALUES = {
    "m_P": 1.08, "I_P": 0.85, "K_t": 0.93, "K_f": 1.2, "com_offset_deg": 2.5, "ice_peak_scale": 1.2,
    "ice_shape_scale": 0.85, "tilt0_deg": 6.0, "tilt_rate0_deg_s": 10.0, "tilt_bias_deg": 0.7, "imu_delay_ms": 4.0,
    "push_impulse_Ns": -6.0, "push_time_s": 0.1037,
}


def _spec(name: str, surface: str, values: dict, rate: float = 1000.0, duration: float = 1.2) -> RunSpec:
    return RunSpec(0, name, surface, Draw(0, dict(values), 123), duration, rate)


@pytest.mark.parametrize("contact", list(SURFACES))
@pytest.mark.parametrize("name", ["baseline", "reaction_wheel", "baseline[ideal]"])
def test_a_campaign_run_is_a_plain_simulate_run(contact, name):
    """The campaign's record of a perturbed run (sensor errors, IMU delay, push) is that of twr.simulate's own run.

    The default entry is the design behind the robot's ground-speed filter (designed on the nominal plant and
    surface); the ``[ideal]`` entry is the bare design on the measured state.
    """
    from study.robustness.runs import nominal_sensor
    from twr.estimation.ground_speed import ground_speed_filter, robot_feedback

    spec = _spec(name, contact, RUN_VALUES)
    base = name.removesuffix("[ideal]")
    ctrl = design(base, P0, tuned_weights("geared", base)).feedback()
    if base == name:
        nominal = {"no_slip": get_surface("no_slip"), "ice": get_surface("ice"),
                   "frictionless": get_surface("frictionless")}[contact]
        est = ground_speed_filter(P0, nominal, nominal_sensor(1000.0), SimConfig(control_rate_hz=1000.0))
        ctrl = robot_feedback(ctrl, est, name)
    v = RUN_VALUES
    plant = dataclasses.replace(
        P0, m_P=P0.m_P * 1.08, I_P=P0.I_P * 0.85, k_drive=P0.k_drive * 0.93, k_rw=P0.k_rw * 0.93,
        b_drive=P0.b_drive * 1.2, b_rw=P0.b_rw * 1.2, com_offset=math.radians(2.5),
    )
    law = PaperFriction(C1=0.3 * 1.2, C2=0.27 * 1.2, A1=2.45 * 0.85, A2=2.0 * 0.85, name="ice")
    surface = {"no_slip": get_surface("no_slip"), "ice": Surface("ice", "slip", law),
               "frictionless": get_surface("frictionless")}[contact]
    scale = math.sqrt(1000.0 / 50.0)
    sensor = SensorModel(tilt_bias_deg=0.7, tilt_drift_deg_per_sqrt_s=0.01, tilt_noise_deg=0.1 * scale,
                         rate_noise_deg_s=0.3 * scale, rw_noise_rad_s=0.05 * scale, wheel_noise_rad_s=0.05 * scale,
                         delay_steps=(4, 4, 0, 0))
    z0 = initial_state(6.0)
    z0[THETA_DOT] = math.radians(10.0)
    push = Push(t_s=0.1037, impulse_Ns=-6.0, duration_s=0.02)
    ref = simulate(plant, surface, ctrl, z0, SimConfig(duration_s=1.2), sensor=sensor, seed=123, pushes=[push])
    res, p = simulate_run(spec)
    assert p.m_P == pytest.approx(plant.m_P, rel=1e-15) and p.com_offset == pytest.approx(plant.com_offset)
    assert res.fell == ref.fell and res.z.shape == ref.z.shape
    np.testing.assert_allclose(res.z, ref.z, rtol=0, atol=1e-12)
    assert res.meta["loop"] == "compiled" and res.meta["sensor"] == ref.meta["sensor"]
    rec = run_batch([spec])[0]
    assert rec["fell"] == ref.fell
    # its validity is that of the same run checked against the draw's limits (K_t 0.93: no-load speed 48 / 0.93)
    from study.robustness.runs import limits_for_draw
    limits = limits_for_draw(v)
    assert limits.no_load_wheel_speed_rad_s == pytest.approx(48.0 / 0.93, rel=1e-12)
    checked = simulate(plant, surface, ctrl, z0, SimConfig(duration_s=1.2), sensor=sensor, seed=123, pushes=[push],
                       limits=limits).validity
    assert rec["physically_valid"] == checked.physically_valid
    assert rec["min_normal_force_N"] == pytest.approx(checked.min_normal_force_N, rel=1e-9)
    assert rec["validity_violations"] == ",".join(x.name for x in checked.validity_violations)
    assert rec["max_tilt_deg"] == pytest.approx(float(np.max(np.abs(ref.theta_deg))), rel=1e-12)
    assert rec["peak_rw_current_A"] == pytest.approx(float(np.max(np.abs(ref.u[:, 1]))), rel=1e-12)
    # the push matters (from 0.1037 s on)
    quiet = simulate_run(_spec(name, contact, {k: x for k, x in v.items() if not k.startswith("push")}))[0]
    m = min(len(quiet.z), len(res.z))
    assert m > 130 and np.max(np.abs(quiet.z[:m, THETA] - res.z[:m, THETA])) > 1e-4


@pytest.mark.parametrize("surface", ["no_slip", "ice", "frictionless"])
@pytest.mark.parametrize("name", ["baseline", "robust", "nmpc_rti", "reaction_wheel[est]"])
def test_the_default_entries_feed_back_no_measured_x_or_x_dot(surface, name):
    """The robot's sensor set: the campaign's default controllers never read the measurement's x and x_dot.

    A linear design is one LinearController whose matrices have exactly zero columns on x and x_dot; any other
    controller returns the same currents whatever the measurement holds there (NaN included), while its
    ``[ideal]`` twin's currents change with them (so the check can fail).
    """
    from twr.controller import LinearController
    from twr.state import X

    rate = 1000.0 if name in ("baseline", "robust") else 50.0
    ctrl = controller(name, surface, rate)
    if isinstance(ctrl, LinearController):
        for m in (ctrl.B, ctrl.D):
            assert np.all(m[:, [X, X_DOT]] == 0.0)
        assert np.any(controller(f"{name}[ideal]", surface, rate).gain[:, [X, X_DOT]] != 0.0)
        return
    rng = np.random.default_rng(7)
    ys = [np.concatenate([[0.0], rng.normal(0, 0.05, 6)]) for _ in range(5)]

    def currents(c, poison):
        c.reset()
        out = []
        for k, y in enumerate(ys):
            y = y.copy()
            if poison:
                y[X], y[X_DOT] = np.nan, 3.0
            out.append(np.asarray(c(0.02 * k, y), float))
        return np.array(out)

    clean, poisoned = currents(ctrl, False), currents(ctrl, True)
    assert np.all(np.isfinite(poisoned))
    np.testing.assert_array_equal(clean, poisoned)  # x, x_dot never enter: the same arithmetic, bit for bit
    ideal = controller(str(name).replace("[est]", "[ideal][est]") if "[est]" in name else f"{name}[ideal]",
                       surface, rate)
    ideal.reset()
    y0, y1 = ys[0].copy(), ys[0].copy()
    y1[X], y1[X_DOT] = 1.0, 3.0
    u0 = np.asarray(ideal(0.0, y0), float)
    ideal.reset()
    assert np.max(np.abs(np.asarray(ideal(0.0, y1), float) - u0)) > 1e-3


def test_the_robot_nmpc_reads_no_measured_x_or_x_dot_and_has_no_filter_in_front():
    """``nmpc_rti[offset-free]`` is its own estimator on the robot's channels: NaN in x and a 3 m/s x_dot change
    no current, bit for bit; a measurement it does read (the tilt) does, so the check can fail."""
    from mpc.controller import MPCController
    from twr.state import X

    ctrl = controller("nmpc_rti[offset-free]", "ice", 50.0)
    assert isinstance(ctrl, MPCController)  # not wrapped by the ground-speed filter
    assert "nmpc_rti[offset-free][ideal]" not in CONTROLLERS
    rng = np.random.default_rng(11)
    ys = [np.concatenate([[0.0], rng.normal(0, 0.02, 6)]) for _ in range(4)]

    def currents(change):
        ctrl.reset()
        out = []
        for k, y in enumerate(ys):
            y = y.copy()
            change(y)
            out.append(np.asarray(ctrl(0.02 * k, y), float))
        return np.array(out)

    def poison(y):
        y[X], y[X_DOT] = np.nan, 3.0

    def tilt(y):
        y[THETA] += 0.05

    clean = currents(lambda y: None)
    np.testing.assert_array_equal(currents(poison), clean)
    assert np.max(np.abs(currents(tilt) - clean)) > 1e-3


def test_every_perturbed_plant_shares_one_compiled_loop():
    """Runs of one structure (controller, surface, IMU delay) compile once, whatever their plants."""
    from twr.simulate.step import clear_compiled_loops, compiled_loops

    clear_compiled_loops()
    values = [dict(RUN_VALUES, m_P=1 + 0.05 * k, ice_peak_scale=1 + 0.1 * k, tilt0_deg=4.0 + k) for k in range(3)]
    recs = run_batch([_spec("low_friction", "ice", v, duration=0.5) for v in values])
    assert compiled_loops() == 1
    assert len({r["max_tilt_deg"] for r in recs}) == 3


def test_push_changes_the_tilt_rate_by_the_impulse_balance():
    """A short push on the upright robot at rest: the jump in tilt rate of the linearised impulse balance."""
    n, J = 40, 8.0
    zero = LinearStateFeedback("zero", np.zeros((2, N_STATES)))
    push = Push(t_s=0.0, impulse_Ns=J, duration_s=0.002)
    res = simulate(P0, get_surface("no_slip"), zero, np.zeros(N_STATES), SimConfig(duration_s=n / 1000.0),
                   pushes=[push])
    M = np.array([[P0.m_O, P0.a], [P0.a, P0.I_O]])
    dx, dth = np.linalg.solve(M, [J, P0.c_P * J])
    assert res.z[2, THETA_DOT] == pytest.approx(dth, rel=0.02)  # 2 ms pulse: gravity adds well under 2 %
    assert res.z[2, X_DOT] == pytest.approx(dx, rel=0.02)


def test_nominal_draw_is_the_nominal_plant():
    p, law = plant_for({})
    assert p == P0
    assert (law.C1, law.C2, law.A1, law.A2) == (0.3, 0.27, 2.45, 2.0)
    p, law = plant_for(
        {"m_P": 1.1, "K_t": 0.9, "K_f": 1.2, "com_offset_deg": 3.0, "ice_peak_scale": 1.2, "ice_shape_scale": 0.8}
    )
    assert p.m_P == pytest.approx(P0.m_P * 1.1) and p.k_drive == pytest.approx(P0.k_drive * 0.9)
    assert p.k_rw == pytest.approx(P0.k_rw * 0.9) and p.b_drive == pytest.approx(P0.b_drive * 1.2)
    assert p.com_offset == pytest.approx(math.radians(3.0))
    assert law.C1 == pytest.approx(0.36) and law.A2 == pytest.approx(1.6)
    assert law.peak[1] == pytest.approx(1.2 * PaperFriction().peak[1])  # the peak mu scales with C1, C2


# -- spreads ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, message",
    [
        ("m_P=150%", "not physical"),
        ("mass=10%", "unknown spread parameter 'mass'"),
        ("com_offset_deg=3:-3", "low 3 > high -3"),
        ("m_P=-5:5", "relative"),
        ("imu_delay_ms=0:50", "leaves its domain"),
        ("tilt0_deg=abc", "expected NAME=PCT% or NAME=LOW:HIGH"),
    ],
)
def test_bad_spreads_are_rejected_with_a_clear_message(text, message):
    with pytest.raises(SpreadError, match=message):
        _with(text)


def _with(text: str) -> tuple[Spread, ...]:
    spreads = {s.name: s for s in DEFAULT_SPREADS}
    s = parse_spread(text, spreads)
    spreads[s.name] = s
    return check_spreads(tuple(spreads.values()))


def test_a_bad_spread_stops_the_session_before_any_work(monkeypatch, tmp_path, capsys):
    class Boom:
        def __init__(self, *a, **k):
            raise AssertionError("the engine must not start for a bad spread")

    monkeypatch.setattr(study.campaign, "Engine", Boom)
    assert cli.main(["--quick", "--spread", "I_W=-10:20", "--out", str(tmp_path)]) == 2
    assert "relative" in capsys.readouterr().err
    assert cli.main(["--quick", "--spread", "m_W=120%", "--out", str(tmp_path)]) == 2
    assert "not physical" in capsys.readouterr().err
    assert not (tmp_path / "robustness").exists()


def test_draws_are_seeded_reproducible_and_independent_of_the_campaign_size():
    a = draw(DEFAULT_SPREADS, 7, 12)
    assert a == draw(DEFAULT_SPREADS, 7, 12)
    assert a != draw(DEFAULT_SPREADS, 8, 12)
    small = build_specs(CampaignSettings(runs=3, nmpc_runs=0, controllers=("baseline",), entropy=7))
    big = build_specs(CampaignSettings(runs=20, nmpc_runs=0, controllers=("baseline",), entropy=7))
    assert [s.draw for s in small[:3]] == [s.draw for s in big[:3]]
    # a spread that is left out does not shift the others' values
    fewer = tuple(s for s in DEFAULT_SPREADS if s.name != "I_P")
    b = draw(fewer, 7, 12)
    assert "I_P" not in b.values and all(b.values[k] == a.values[k] for k in b.values)
    # every value lies in its range
    for s in DEFAULT_SPREADS:
        lo, hi = (1 + s.low, 1 + s.high) if s.relative else (s.low, s.high)
        assert lo <= a.values[s.name] <= hi


def test_a_run_is_a_pure_function_of_its_spec():
    """The same record from the spec alone, alone or inside a mixed batch, in any order."""
    settings = CampaignSettings(runs=2, nmpc_runs=0, duration_s=1.0, controllers=("baseline", "robust"))
    specs = build_specs(settings)
    together = run_batch(specs)
    alone = [run_batch([s])[0] for s in reversed(specs)][::-1]
    assert pd.DataFrame(together).equals(pd.DataFrame(alone))
    again = simulate_run(specs[3])[0]
    assert np.array_equal(again.y, simulate_run(specs[3])[0].y)


def test_nmpc_run_is_deterministic_and_reports_solver_counts():
    settings = CampaignSettings(runs=1, nmpc_runs=1, duration_s=1.0, controllers=("nmpc_rti",), surfaces=("ice",))
    spec = build_specs(settings)[0]
    a, b = run_batch([spec])[0], run_batch([spec])[0]
    fixed = {k: v for k, v in a.items() if not k.startswith("timing_")}
    assert fixed == {k: v for k, v in b.items() if not k.startswith("timing_")}
    assert a["nmpc_steps"] == 50 or a["fell"]
    assert "timing_solve_ms_median" in a
    assert controller("nmpc_rti", "ice", 50.0).inner.ocp.cfg.model_surface == "ice"  # behind the ground-speed filter


def _fixed(rec: dict) -> dict:
    return {k: v for k, v in rec.items() if not k.startswith("timing_")}


def test_estimator_entries_run_on_the_nmpc_draws_deterministically():
    """nmpc_rti[est] meets exactly the draws and seeds of nmpc_rti at 50 Hz, and its record is a function of its spec
    (alone, twice, or after other runs in the same process: the cached wrapper is reset by every run)."""
    settings = CampaignSettings(runs=3, nmpc_runs=2, duration_s=1.0, surfaces=("no_slip", "ice"),
                                controllers=("reaction_wheel", "nmpc_rti", "nmpc_rti[est]", "reaction_wheel[est]"))
    specs = build_specs(settings)
    by = {}
    for sp in specs:
        by.setdefault(sp.controller, []).append(sp)
    assert [len(by[c]) for c in settings.controllers] == [6, 4, 4, 4]
    assert {sp.control_rate_hz for c in ("nmpc_rti", "nmpc_rti[est]", "reaction_wheel[est]") for sp in by[c]} == {50.0}
    assert {sp.control_rate_hz for sp in by["reaction_wheel"]} == {1000.0}
    for c in ("nmpc_rti[est]", "reaction_wheel[est]"):
        assert [(sp.surface, sp.draw) for sp in by[c]] == [(sp.surface, sp.draw) for sp in by["nmpc_rti"]]
    est = by["nmpc_rti[est]"]
    alone = [_fixed(run_batch([sp])[0]) for sp in est]
    mixed = run_batch(by["nmpc_rti"][::-1] + est[::-1] + by["reaction_wheel[est]"])
    again = [_fixed(r) for r in mixed if r["controller"] == "nmpc_rti[est]"][::-1]
    assert again == alone
    bare = [r for r in mixed if r["controller"] == "nmpc_rti"][::-1]
    for a, b in zip(alone, bare, strict=True):
        assert {k: v for k, v in a.items() if k.startswith("p_")} == {k: v for k, v in b.items() if k.startswith("p_")}
        assert (a["seed"], a["draw"], a["surface"], a["imu_delay_steps"]) == (b["seed"], b["draw"], b["surface"],
                                                                              b["imu_delay_steps"])
        assert "est_offset_hat_final_deg" in a and "est_offset_hat_final_deg" not in b
        assert a["nmpc_steps"] > 0  # the inner NMPC's solver record comes through the wrapper
    assert {r["imu_delay_steps"] for r in alone} <= {0, 1}


def test_robot_nmpc_entries_run_on_the_nmpc_draws_with_their_delay_assumption():
    """nmpc_rti[offset-free] and its [delay=D] variants: the robot NMPC (mpc.robot) designed on the nominal plant
    and surface, paired with nmpc_rti's draws and seeds at 50 Hz; the record carries the offset estimate and, for
    the identifying entry, the identified delay; a run is a function of its spec."""
    from mpc import MPCController, robot_weights
    from twr.interpretation import MAIN

    settings = CampaignSettings(runs=1, nmpc_runs=1, duration_s=1.0, surfaces=("ice",),
                                controllers=("nmpc_rti", *ROBOT_NMPC_CONTROLLERS))
    specs = build_specs(settings)
    assert all(sp.control_rate_hz == 50.0 for sp in specs)
    assert all((sp.surface, sp.draw) == (specs[0].surface, specs[0].draw) for sp in specs)
    recs = {r["controller"]: r for r in run_batch(specs)}
    assert _fixed(run_batch([specs[1]])[0]) == _fixed(recs[specs[1].controller])
    expected = {"nmpc_rti[offset-free]": (0, 1), "nmpc_rti[offset-free][delay=1]": (1,),
                "nmpc_rti[offset-free][delay=0]": (0,)}
    for name, delays in expected.items():
        c = controller(name, "ice", 50.0)
        assert isinstance(c, MPCController) and c.name == name
        assert c.state_estimator.delays == delays
        assert c.weights == robot_weights(resolve(MAIN)) and c.ocp.cfg.model_surface == "ice"
        assert "est_offset_hat_final_deg" in recs[name] and recs[name]["nmpc_steps"] > 0
        assert ("est_imu_delay_hat_final" in recs[name]) == (len(delays) > 1)
    assert "est_offset_hat_final_deg" not in recs["nmpc_rti"]


def test_delay_records_split_every_controller_by_the_draws_delay_at_fifty_hz():
    """The split is the draw's delay in 50 Hz periods for every controller (a 1 kHz one on the same draws)."""
    from study.robustness.analysis import delay_records

    rows = [{"controller": c, "surface": "ice", "fell": f, "p_imu_delay_ms": ms, "control_rate_hz": r}
            for c, r in (("a", 50.0), ("lqr", 1000.0)) for ms, f in ((3.0, True), (9.9, False), (10.1, False),
                                                                      (19.0, False))]
    recs = delay_records(pd.DataFrame(rows))
    by = {(r["controller"], r["delay"]): r for r in recs}
    assert set(by) == {("a", 0), ("a", 1), ("lqr", 0), ("lqr", 1)}
    assert (by["a", 0]["runs"], by["a", 0]["falls"], by["a", 0]["success_rate"]) == (2, 1, 0.5)
    assert (by["lqr", 1]["runs"], by["lqr", 1]["falls"], by["lqr", 1]["control_rate_hz"]) == (2, 0, 1000.0)
    assert by["a", 0]["ci_low"] < 0.5 < by["a", 0]["ci_high"]
    assert delay_records(pd.DataFrame(rows).drop(columns="p_imu_delay_ms")) == []


def test_estimator_entry_is_designed_for_the_nominal_sensor_not_the_draw():
    """The wrapper's delays are Section 5's one period whatever the draw's delay; its noise tuning is Section 5's."""
    from study.robustness.runs import NOMINAL_IMU_DELAY_MS, nominal_sensor, sensor_for
    from twr.estimation.delay_offset import DelayOffsetCompensated, DelayOffsetTuning
    from twr.rig.sensors import SECTION5_SENSOR

    outer = controller("nmpc_rti[est]", "ice", 50.0)  # the robot's ground-speed filter first, then the estimator
    c = outer.inner
    assert isinstance(c, DelayOffsetCompensated) and outer.name == c.name == "nmpc_rti[est]"
    assert c.inner is not controller("nmpc_rti", "ice", 50.0).inner  # its own NMPC, not the cached bare one
    assert c.inner.ocp.cfg.model_surface == "ice"
    assert NOMINAL_IMU_DELAY_MS == 1e3 / 50.0
    assert c.estimator.delays == SECTION5_SENSOR.state_delays == nominal_sensor(50.0).state_delays
    assert c.estimator.tuning == DelayOffsetTuning.for_sensor(SECTION5_SENSOR)
    for delay_ms in (0.0, 20.0):
        spec = _spec("nmpc_rti[est]", "ice", {"imu_delay_ms": delay_ms}, rate=50.0)
        assert sensor_for(spec).state_delays[THETA] == (0 if delay_ms == 0 else 1)
        assert controller(spec.controller, spec.surface, spec.control_rate_hz).inner.estimator.delays[THETA] == 1
    rw = controller("reaction_wheel[est]", "frictionless", 50.0).inner
    assert rw.estimator.delays == SECTION5_SENSOR.state_delays and rw.inner.name == "reaction_wheel"


@pytest.mark.parametrize("name", ["nmpc_rti[bogus]", "robust[est]", "nmpc"])
def test_an_unknown_controller_is_rejected_clearly(name):
    with pytest.raises(KeyError, match=r"unknown campaign controller .*known: baseline"):
        run_batch([_spec(name, "ice", {}, rate=50.0, duration=0.1)])
    with pytest.raises(ValueError, match="unknown campaign controller"):
        CampaignSettings(controllers=(name,))


def test_estimator_records_pair_the_draws_and_split_by_delay():
    rows = []
    for d in range(8):
        delay = d % 2
        rows.append({"controller": "c", "surface": "ice", "draw": d, "fell": d < 6, "imu_delay_steps": delay,
                     "control_rate_hz": 50.0})
        rows.append({"controller": "c[est]", "surface": "ice", "draw": d, "fell": d in (1, 7),
                     "imu_delay_steps": delay, "control_rate_hz": 50.0})
    rows.append({"controller": "c", "surface": "ice", "draw": 9, "fell": True, "imu_delay_steps": 0,
                 "control_rate_hz": 50.0})  # no partner: not counted
    from study.robustness.analysis import estimator_records

    recs = {r["delay"]: r for r in estimator_records(pd.DataFrame(rows))}
    assert set(recs) == {"all", 0, 1}
    a = recs["all"]
    assert (a["pairs"], a["bare_falls"], a["est_falls"]) == (8, 6, 2)
    assert (a["both_fell"], a["only_bare_fell"], a["only_est_fell"]) == (1, 5, 1)
    assert a["mcnemar_p"] == pytest.approx(0.21875)  # two-sided binomial, 5 of 6 discordant
    assert a["est_ci_low"] < a["est_success_rate"] == 0.75 < a["est_ci_high"]
    assert (recs[0]["pairs"], recs[0]["bare_falls"], recs[0]["est_falls"]) == (4, 3, 0)
    assert (recs[1]["pairs"], recs[1]["bare_falls"], recs[1]["est_falls"]) == (4, 3, 2)
    assert recs[0]["mcnemar_p"] == pytest.approx(0.25)


# -- summaries -------------------------------------------------------------------------------------


def test_wilson_interval_and_counts():
    df = pd.DataFrame(
        {
            "controller": ["a"] * 100 + ["b"] * 10,
            "surface": "ice",
            "fell": [True] * 10 + [False] * 90 + [False] * 10,
            "recovered": False,
            "max_tilt_deg": 1.0,
            "settling_time_s": 1.0,
            "settling_time_5pct_s": 1.0,
            "overshoot_deg": 0.0,
            "peak_drive_current_A": 1.0,
            "peak_rw_current_A": 0.0,
        }
    )
    recs = {r["controller"]: r for r in summary_records(df)}
    assert recs["a"]["runs"] == 100 and recs["a"]["falls"] == 10 and recs["a"]["success_rate"] == 0.9
    # Wilson 95 % for 90/100 (closed form)
    z, n, p = 1.959963984540054, 100, 0.9
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    assert recs["a"]["ci_low"] == pytest.approx(c - h, abs=1e-9)
    assert recs["a"]["ci_high"] == pytest.approx(c + h, abs=1e-9)
    assert recs["b"]["success_rate"] == 1.0 and recs["b"]["ci_high"] == pytest.approx(1.0)
    assert recs["b"]["ci_low"] < 1.0


def test_logistic_sensitivity_finds_the_parameter_that_drives_the_falls():
    rng = np.random.default_rng(3)
    n = 2000
    x = rng.uniform(0.9, 1.1, n)  # a factor spread +-10 %
    w = rng.uniform(-3, 3, n)  # an irrelevant quantity
    eta = -1.0 + 4.0 * (x - 1.0) / 0.1  # log-odds: +4 per half-range of x
    fell = rng.random(n) < 1 / (1 + np.exp(-eta))
    df = pd.DataFrame({"controller": "c", "surface": "s", "fell": fell, "p_m_P": x, "p_com_offset_deg": w})
    rec = sensitivity(df, {"p_m_P": (0.9, 1.1), "p_com_offset_deg": (-3.0, 3.0)})[0]
    assert rec["fitted"] and rec["converged"]
    top, *others = rec["coefficients"]
    assert top["parameter"] == "m_P" and top["coef"] == pytest.approx(4.0, abs=4 * top["se"])
    assert {c["parameter"] for c in others} == {"com_offset_deg", "|com_offset_deg|"}
    assert all(abs(c["z"]) < 3.5 for c in others)
    assert rec["intercept"] == pytest.approx(-1.0, abs=0.3)


def test_logistic_sensitivity_sees_an_offset_of_either_sign():
    """Falls driven by |COM offset| (both signs fall) show up on the magnitude term, not the signed one."""
    rng = np.random.default_rng(4)
    n = 2000
    w = rng.uniform(-3, 3, n)
    eta = -1.0 + 3.0 * (2 * np.abs(w) / 3 - 1)
    fell = rng.random(n) < 1 / (1 + np.exp(-eta))
    df = pd.DataFrame({"controller": "c", "surface": "s", "fell": fell, "p_com_offset_deg": w})
    rec = sensitivity(df, {"p_com_offset_deg": (-3.0, 3.0)})[0]
    assert rec["converged"]
    by = {c["parameter"]: c for c in rec["coefficients"]}
    assert rec["coefficients"][0]["parameter"] == "|com_offset_deg|"
    assert by["|com_offset_deg|"]["coef"] == pytest.approx(3.0, abs=4 * by["|com_offset_deg|"]["se"])
    assert abs(by["com_offset_deg"]["z"]) < 3


@pytest.mark.slow
def test_session_writes_the_bundle_and_the_report(tmp_path):
    """A tiny campaign through `python -m study.robustness`: bundle files, one row per run, summary keys, PDF."""
    assert (
        cli.main(
            [
                "--runs",
                "3",
                "--nmpc-runs",
                "1",
                "--duration",
                "1",
                "--workers",
                "1",
                "--no-progress",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    bundle = tmp_path / "robustness"
    for name in (
        "runs.parquet",
        "timings.parquet",
        "summary.json",
        "sensitivity.json",
        "estimator.json",
        "feedback.json",
        "delay.json",
        "campaign.json",
        "session.json",
        "recoverability.parquet",
        "certified.json",
        "robustness.pdf",
    ):
        assert (bundle / name).is_file(), name
    assert (tmp_path / "robustness.pdf").is_file()
    runs = pd.read_parquet(bundle / "runs.parquet")
    # the linear designs x 3 surfaces x 3 draws; the fifty-hertz entries and the [ideal] twins x 1 draw x 3 surfaces
    n_runs = len(LQR_CONTROLLERS) * 3 * 3 + (len(FIFTY_HZ_CONTROLLERS) + len(IDEAL_CONTROLLERS)) * 1 * 3
    assert len(runs) == n_runs and runs["run_id"].is_unique
    assert not any(c.startswith("timing_") for c in runs.columns)
    import json

    summary = json.loads((bundle / "summary.json").read_text())
    assert len(summary) == len(CONTROLLERS) * 3
    cert = json.loads((bundle / "certified.json").read_text())
    assert 0 < cert["rho"] <= 1 and cert["draws"] == 3 * 3 and cert["replay"]["falls"] == 0
    for rec in summary:  # the certified set's share and the success on covered draws, beside every controller's
        if rec["controller"] in ("robust_spread", "reaction_wheel"):
            assert {"certified_rho", "certified_share", "covered_runs", "covered_success_rate"} <= set(rec)
    assert {r["controller"] for r in summary} >= {"nmpc_rti", "nmpc_rti[est]", "reaction_wheel[est]",
                                                  "reaction_wheel[ideal]", "nmpc_rti[ideal][est]",
                                                  *ROBOT_NMPC_CONTROLLERS}
    for rec in summary:
        assert {"controller", "surface", "runs", "falls", "success_rate", "ci_low", "ci_high"} <= set(rec)
        assert rec["ci_low"] <= rec["success_rate"] <= rec["ci_high"]
        assert {"recoverable_runs", "recoverable_falls", "recoverable_success_rate", "recoverable_ci_low",
                "recoverable_ci_high", "recoverability_method"} <= set(rec)
        assert rec["recoverable_runs"] + rec["unrecoverable_runs"] + rec["unclassified_runs"] == rec["runs"]
    # every run carries its draw's verdict on its surface (3 draws: all exact)
    assert {"recoverable", "recoverability_method"} <= set(runs.columns)
    assert set(runs["recoverability_method"]) <= {"ocp", "ocp_failed"}
    classes = pd.read_parquet(bundle / "recoverability.parquet")
    assert len(classes) == 3 * 3 and not classes.duplicated(["draw", "surface"]).any()
    est = json.loads((bundle / "estimator.json").read_text())
    assert {(r["controller"], r["surface"]) for r in est if r["delay"] == "all"} == {
        (c, s) for c in ("nmpc_rti[est]", "reaction_wheel[est]", "nmpc_rti[ideal][est]", "reaction_wheel[ideal][est]")
        for s in ("no_slip", "ice", "frictionless")
    }  # each estimator entry against its bare design, with either feedback
    fb = json.loads((bundle / "feedback.json").read_text())
    assert {(r["controller"], r["surface"]) for r in fb} == {
        (c, s) for c in ("baseline", "low_friction", "reaction_wheel", "robust", "nmpc_rti", "nmpc_rti[est]",
                         "reaction_wheel[est]") for s in ("no_slip", "ice", "frictionless")}
    assert all(r["pairs"] == 1 and r["ideal"] == r["controller"].replace("[est]", "") + "[ideal]"
               + ("[est]" if r["controller"].endswith("[est]") else "") for r in fb)
    campaign = json.loads((bundle / "campaign.json").read_text())
    assert campaign["seed_sequence"]["entropy"] == cli.DEFAULT_ENTROPY
    assert {s["name"] for s in campaign["spreads"]} == {s.name for s in DEFAULT_SPREADS}
    # the report is a function of the files alone
    from reports import render

    rep = render("robustness", bundle)
    assert rep.title.startswith("How robust are the balancing controllers") and rep.abstract_words is not None


def test_a_run_outside_the_models_validity_is_a_failure_in_every_rate():
    """A run that stayed up but left the model's validity (lift-off, friction, wheel speed) is no success: the
    summary counts it as invalid beside the falls and out of the success rate and its interval; a table without
    the column (an older campaign) counts the falls only."""
    df = pd.DataFrame({
        "controller": ["rw"] * 4, "surface": ["ice"] * 4, "fell": [False, False, True, False],
        "physically_valid": [True, False, True, False], "recovered": [True, True, False, True],
        "max_tilt_deg": 1.0, "settling_time_s": 0.2, "settling_time_5pct_s": 0.1, "overshoot_deg": 0.0,
        "peak_drive_current_A": 1.0, "peak_rw_current_A": 1.0,
    })
    rec = summary_records(df)[0]
    assert (rec["runs"], rec["falls"], rec["invalid"]) == (4, 1, 2)
    assert rec["success_rate"] == pytest.approx(0.25)
    assert rec["ci_high"] < 0.8  # the interval of 1 in 4, not of 3 in 4
    old = summary_records(df.drop(columns="physically_valid"))[0]
    assert (old["invalid"], old["success_rate"]) == (0, pytest.approx(0.75))
