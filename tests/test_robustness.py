"""The robustness campaign's physics, draws, spreads and summaries (issue 10).

The compiled campaign kernel takes the plant parameters as inputs; it is
checked here against :func:`twr.simulate.simulate`, which builds its loop for
one numeric plant, on perturbed plants and every surface.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from study.robustness import cli
from study.robustness.analysis import sensitivity, summary_records
from study.robustness.campaign import CampaignSettings, build_specs
from study.robustness.kernel import RunInputs, Structure, param_vector, run_linear, run_linear_batch, run_loop
from study.robustness.runs import _inputs, controller, plant_for, run_batch
from study.robustness.spreads import DEFAULT_SPREADS, Spread, SpreadError, check_spreads, draw, parse_spread
from twr.disturbance import Push, period_forces
from twr.friction import PaperFriction
from twr.interpretation import resolve
from twr.lqr import design, tuned_weights
from twr.rig.sensors import SensorModel, measure
from twr.simulate import SimConfig, simulate
from twr.state import N_STATES, OMEGA, PHI_DOT, THETA, THETA_DOT, X_DOT, initial_state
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


def _structure(contact: str, delay: int = 0, rate: float = 1000.0) -> Structure:
    return Structure(contact, P0.friction_speed, rate, 4, 45.0, delay)


@pytest.mark.parametrize("contact", list(SURFACES))
@pytest.mark.parametrize("name", ["baseline", "reaction_wheel"])
def test_kernel_matches_simulate_on_a_perturbed_plant(contact, name):
    ctrl = design(name, P0, tuned_weights("geared", name)).feedback()
    z0 = initial_state(8.0)
    z0[THETA_DOT] = 0.1
    ref = simulate(PERTURBED, SURFACES[contact], ctrl, z0, SimConfig(duration_s=N / 1000.0))
    inp = RunInputs(param_vector(PERTURBED, LAW if contact == "ice" else None), z0, np.zeros((N, 4)), 0)
    st = _structure(contact, delay=3)  # a delay line that is not used must change nothing
    for tr in (run_linear(st, ctrl.gain, inp, N), run_loop(st, ctrl, inp, N)):
        assert tr.fell == ref.fell
        assert tr.z.shape == ref.z.shape
        np.testing.assert_allclose(tr.z, ref.z, rtol=0, atol=1e-10)


def test_kernel_uses_the_parameters_it_is_given():
    """The same compiled kernel with another plant gives another (the right) trajectory."""
    ctrl = design("baseline", P0, tuned_weights("geared", "baseline")).feedback()
    st = _structure("no_slip")
    z0 = initial_state(10.0)
    nominal = run_linear(st, ctrl.gain, RunInputs(param_vector(P0, None), z0, np.zeros((N, 4)), 0), N)
    heavy = run_linear(st, ctrl.gain, RunInputs(param_vector(PERTURBED, None), z0, np.zeros((N, 4)), 0), N)
    assert np.max(np.abs(nominal.z[:, THETA] - heavy.z[:, THETA])) > 1e-3
    ref = simulate(P0, get_surface("no_slip"), ctrl, z0, SimConfig(duration_s=N / 1000.0))
    np.testing.assert_allclose(nominal.z, ref.z, rtol=0, atol=1e-10)


class _Recorder:
    """A linear controller that keeps what it was shown."""

    def __init__(self, gain: np.ndarray) -> None:
        self.name = "recorder"
        self.gain = gain
        self.seen: list[np.ndarray] = []

    def reset(self) -> None:
        self.seen = []

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        self.seen.append(np.array(y))
        return self.gain @ y


SENSOR = SensorModel(
    tilt_bias_deg=0.7,
    tilt_noise_deg=0.2,
    rate_noise_deg_s=0.5,
    rw_noise_rad_s=0.05,
    wheel_noise_rad_s=0.05,
    tilt_drift_deg_per_sqrt_s=0.01,
    delay_steps=(4, 4, 0, 0),
)
SENSED = [THETA, THETA_DOT, OMEGA, PHI_DOT]


@pytest.mark.parametrize("contact", list(SURFACES))
def test_kernel_with_sensor_and_push_matches_simulate(contact):
    """Sensor errors, the IMU delay and a push: the kernel against twr.simulate's own options, perturbed plant."""
    ctrl = design("reaction_wheel", P0, tuned_weights("geared", "reaction_wheel")).feedback()
    n, seed = 1200, 123
    push = Push(t_s=0.3037, impulse_Ns=-6.0)  # starts inside a period: the force is the period mean
    ref = simulate(
        PERTURBED,
        SURFACES[contact],
        ctrl,
        initial_state(6.0),
        SimConfig(duration_s=n / 1000.0),
        sensor=SENSOR,
        seed=seed,
        pushes=[push],
    )
    e = SENSOR.errors(n, 1e-3, seed)[:, SENSED]
    forces = period_forces([push], n, 1e-3)
    inp = RunInputs(param_vector(PERTURBED, LAW if contact == "ice" else None), initial_state(6.0), e, 4, forces)
    st = _structure(contact, delay=6)
    rec = _Recorder(ctrl.gain)
    for tr in (run_linear(st, ctrl.gain, inp, n), run_loop(st, rec, inp, n)):
        assert tr.fell == ref.fell and tr.z.shape == ref.z.shape
        np.testing.assert_allclose(tr.z, ref.z, rtol=0, atol=1e-9)
    # what the controller saw is twr.rig.sensors.measure of the true states
    seen = np.array(rec.seen)
    expected = measure(SENSOR, ref.z[:-1], SENSOR.errors(n, 1e-3, seed))
    np.testing.assert_allclose(seen, expected[: len(seen)], rtol=0, atol=1e-12)
    # the errors and the push matter
    clean = run_linear(st, ctrl.gain, RunInputs(inp.par, inp.z0, np.zeros_like(e), 0), n)
    assert np.max(np.abs(clean.z[:, THETA] - ref.z[:, THETA])) > 1e-4


def test_push_changes_the_tilt_rate_by_the_impulse_balance():
    """A short push on the upright robot at rest: the jump in tilt rate of the linearised impulse balance."""
    st = _structure("no_slip")
    zero = np.zeros((2, N_STATES))
    n, J = 40, 8.0
    forces = period_forces([Push(t_s=0.0, impulse_Ns=J, duration_s=0.002)], n, 1e-3)
    tr = run_linear(st, zero, RunInputs(param_vector(P0, None), np.zeros(N_STATES), np.zeros((n, 4)), 0, forces), n)
    M = np.array([[P0.m_O, P0.a], [P0.a, P0.I_O]])
    dx, dth = np.linalg.solve(M, [J, P0.c_P * J])
    assert tr.z[2, THETA_DOT] == pytest.approx(dth, rel=0.02)  # 2 ms pulse: gravity adds well under 2 %
    assert tr.z[2, X_DOT] == pytest.approx(dx, rel=0.02)


def test_batched_compiled_call_equals_one_run_per_call():
    ctrl = design("low_friction", P0, tuned_weights("geared", "low_friction")).feedback()
    st = _structure("ice", delay=2)
    rng = np.random.default_rng(5)
    inputs = [
        RunInputs(param_vector(PERTURBED, LAW), initial_state(float(t)), 1e-3 * rng.standard_normal((N, 4)), d)
        for t, d in [(5, 0), (9, 1), (14, 2)]
    ]
    one = run_linear_batch(st, [ctrl.gain] * 3, inputs, N, batch=1)
    many = run_linear_batch(st, [ctrl.gain] * 3, inputs, N, batch=2)  # 2 + 1 padded
    for a, b in zip(one, many, strict=True):
        assert a.fell == b.fell
        np.testing.assert_array_equal(a.z, b.z)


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

    monkeypatch.setattr(cli, "Engine", Boom)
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
    again = _inputs(specs[3])
    assert np.array_equal(again.errors, _inputs(specs[3]).errors)


def test_nmpc_run_is_deterministic_and_reports_solver_counts():
    settings = CampaignSettings(runs=1, nmpc_runs=1, duration_s=1.0, controllers=("nmpc_rti",), surfaces=("ice",))
    spec = build_specs(settings)[0]
    a, b = run_batch([spec])[0], run_batch([spec])[0]
    fixed = {k: v for k, v in a.items() if not k.startswith("timing_")}
    assert fixed == {k: v for k, v in b.items() if not k.startswith("timing_")}
    assert a["nmpc_steps"] == 50 or a["fell"]
    assert "timing_solve_ms_median" in a
    assert controller("nmpc_rti", "ice", 50.0).ocp.cfg.model_surface == "ice"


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
    assert rec["fitted"]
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
    by = {c["parameter"]: c for c in rec["coefficients"]}
    assert rec["coefficients"][0]["parameter"] == "|com_offset_deg|"
    assert by["|com_offset_deg|"]["coef"] == pytest.approx(3.0, abs=4 * by["|com_offset_deg|"]["se"])
    assert abs(by["com_offset_deg"]["z"]) < 3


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
        "campaign.json",
        "session.json",
        "robustness.pdf",
    ):
        assert (bundle / name).is_file(), name
    assert (tmp_path / "robustness.pdf").is_file()
    runs = pd.read_parquet(bundle / "runs.parquet")
    assert len(runs) == 4 * 3 * 3 + 1 * 3 and runs["run_id"].is_unique
    assert not any(c.startswith("timing_") for c in runs.columns)
    import json

    summary = json.loads((bundle / "summary.json").read_text())
    assert len(summary) == 15
    for rec in summary:
        assert {"controller", "surface", "runs", "falls", "success_rate", "ci_low", "ci_high"} <= set(rec)
        assert rec["ci_low"] <= rec["success_rate"] <= rec["ci_high"]
    campaign = json.loads((bundle / "campaign.json").read_text())
    assert campaign["seed_sequence"]["entropy"] == cli.DEFAULT_ENTROPY
    assert {s["name"] for s in campaign["spreads"]} == {s.name for s in DEFAULT_SPREADS}
    # the report is a function of the files alone
    from reports import render

    assert render("robustness", bundle).title == "Robustness campaign"
