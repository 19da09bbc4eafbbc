"""Short scenario checks of the Sec. 5 experiments (seconds, not the 10-minute runs)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from study.reproduce_paper.section5 import dominant_period, run_metrics
from twr.controller import LinearController, LinearStateFeedback
from twr.interpretation import resolve
from twr.lqr import LQRWeights
from twr.rig.config import rig_config
from twr.rig.designs import (
    DEFAULT_WEIGHTS,
    DRIVE_AS_RW,
    RW_AUGMENTED,
    RW_REDUCED,
    design_rig_controller,
    rig_controller,
)
from twr.rig.modes import loop_modes
from twr.rig.sensors import IDEAL, SECTION5_SENSOR
from twr.simulate import simulate
from twr.state import OMEGA, PHI_DOT, THETA, initial_state
from twr.surfaces import get_surface

RIG = get_surface("rig")
DT = 0.02


def _run(name, p_design, p_true, sensor, seed, duration):
    cfg = rig_config(duration)
    return simulate(p_true, RIG, rig_controller(name, p_design, cfg.dt), initial_state(5.0), cfg, sensor=sensor,
                    seed=seed)


@pytest.fixture(scope="module")
def plants():
    p = dataclasses.replace(resolve("geared"), b_rw=0.35)
    return p, dataclasses.replace(p, com_offset=-math.radians(3.0))


def test_designs_use_the_right_actuator_and_states(plants):
    p, _ = plants
    red, aug, drv = (design_rig_controller(n, p) for n in (RW_REDUCED, RW_AUGMENTED, DRIVE_AS_RW))
    assert np.all(red.plant_gain[0] == 0) and np.all(aug.plant_gain[0] == 0) and np.all(drv.plant_gain[1] == 0)
    assert red.n_integral == 0 and aug.n_integral == 1 and aug.integral_gain[1, 0] != 0  # only one integrates omega
    assert isinstance(red.feedback(DT), LinearStateFeedback) and isinstance(aug.feedback(DT), LinearController)
    assert red.plant_gain[1, PHI_DOT] == 0 and drv.plant_gain[0, OMEGA] == 0  # RW design ignores the wheels, etc.
    assert np.all(np.real(aug.poles) < 0)
    assert aug.state_names == ("theta", "theta_dot", "omega", "int_omega")
    with pytest.raises(ValueError):
        design_rig_controller(RW_REDUCED, p, LQRWeights(q=(1.0, 1.0), r=(1.0,)))


def test_one_period_delay_loop_is_stable_and_the_5A_design_is_not(plants):
    """The reason for the 1 A current scale of DEFAULT_WEIGHTS (see twr.rig.designs)."""
    p, _ = plants
    p1 = resolve("geared")
    for name in (RW_REDUCED, RW_AUGMENTED):
        assert loop_modes(p1, RIG, rig_controller(name, p1, DT), SECTION5_SENSOR.delay_steps).stable
        w = DEFAULT_WEIGHTS[name]
        hot = LQRWeights(q=w.q, r=(1 / 25.0,))
        assert not loop_modes(p1, RIG, rig_controller(name, p1, DT, hot), SECTION5_SENSOR.delay_steps).stable


def test_augmented_finds_the_true_balance_and_stops_the_rw(plants):
    p, pt = plants
    m = run_metrics(_run(RW_AUGMENTED, p, pt, IDEAL, 0, 40.0), pt)
    assert not m["fell"]
    assert m["final_tilt_deg"] == pytest.approx(3.0, abs=0.02)
    assert abs(m["final_rw_speed_rad_s"]) < 0.5


def test_reduced_balances_with_a_spinning_rw(plants):
    p, pt = plants
    d = design_rig_controller(RW_REDUCED, p)
    m = run_metrics(_run(RW_REDUCED, p, pt, IDEAL, 0, 40.0), pt)
    assert not m["fell"]
    assert m["final_tilt_deg"] == pytest.approx(3.0, abs=0.02)  # physics: no torque at equilibrium
    g = d.plant_gain[1]
    omega_eq = g[THETA] * math.radians(3.0) / (pt.b_rw / pt.k_rw - g[OMEGA])  # u = g theta + g_w omega = b omega / k
    assert m["final_rw_speed_rad_s"] == pytest.approx(omega_eq, rel=0.02)
    assert abs(omega_eq) > 20


def test_table1_rw_cannot_absorb_the_imbalance():
    """With Table 1's RW friction the 3 deg imbalance saturates the RW within seconds, for either controller."""
    p = resolve("geared")
    pt = dataclasses.replace(p, com_offset=-math.radians(3.0))
    for name in (RW_REDUCED, RW_AUGMENTED):
        run = _run(name, p, pt, SECTION5_SENSOR, 1, 10.0)
        assert run.fell and run.t_fall < 5.0
        assert np.max(np.abs(run.z[:, OMEGA])) > 0.95 * p.max_rw_torque / p.b_rw


def test_the_same_seed_gives_the_same_metrics(plants):
    p, pt = plants
    a = run_metrics(_run(RW_AUGMENTED, p, pt, SECTION5_SENSOR, 3, 20.0), pt)
    b = run_metrics(_run(RW_AUGMENTED, p, pt, SECTION5_SENSOR, 3, 20.0), pt)
    assert a == b and a["seed"] == 3
    assert not any("wall" in k for k in a)  # no wall-clock figure in a result record


def test_dominant_period_finds_a_known_oscillation():
    t = np.arange(0, 120, 0.02)
    rng = np.random.default_rng(0)
    y = 0.3 * np.sin(2 * np.pi * t / 0.4) + 0.05 * rng.standard_normal(t.size)
    assert dominant_period(t, y) == pytest.approx(0.4, rel=0.03)
    assert dominant_period(t, np.cumsum(rng.standard_normal(t.size))) is None  # a random walk has no resonance


def test_dominant_period_rejects_a_broad_hump():
    """Noise through a heavily damped (zeta = 0.9) 0.8 Hz second-order filter: a broad hump, no resonance."""
    from scipy.signal import bilinear, lfilter

    dt, wn, zeta = 0.02, 2 * np.pi * 0.8, 0.9
    b, a = bilinear([wn**2], [1.0, 2 * zeta * wn, wn**2], fs=1 / dt)
    t = np.arange(0, 600, dt)
    y = lfilter(b, a, np.random.default_rng(1).standard_normal(t.size))
    assert dominant_period(t, y) is None
    # the same filter lightly damped rings: a resonance near its period
    b, a = bilinear([wn**2], [1.0, 2 * 0.05 * wn, wn**2], fs=1 / dt)
    y = lfilter(b, a, np.random.default_rng(1).standard_normal(t.size))
    assert dominant_period(t, y) == pytest.approx(1.25, rel=0.05)


def test_loop_modes_lists_every_mode_family(plants):
    """The least-damped pair is one of all the complex pairs, which are sorted by period."""
    p, _ = plants
    lm = loop_modes(p, RIG, rig_controller(RW_AUGMENTED, p, DT), SECTION5_SENSOR.delay_steps)
    modes = lm.oscillatory_modes()
    assert len(modes) >= 2 and modes == sorted(modes)
    assert (lm.period_s, lm.damping) in [pytest.approx(m) for m in modes]


def test_loop_modes_linearises_the_simulated_loop(plants):
    """The linearised loop predicts the simulated one: a small tilt from rest, no errors, delays of the sensor;
    the state after 40 periods of the nonlinear run equals J^40 times the initial state, to second order."""
    import casadi as ca

    from twr.rig.modes import loop_modes as _lm  # noqa: F401  (the function under test uses closed_loop_step)
    from twr.simulate import closed_loop_step

    p, _ = plants
    ctrl = rig_controller(RW_AUGMENTED, p, DT)
    cfg = rig_config(0.8)
    delays = SECTION5_SENSOR.state_delays
    step = closed_loop_step(p, RIG, cfg, delays=delays, n_xc=1)
    n = step.size1_in(0)
    X = ca.SX.sym("X", n)
    J = np.asarray(ca.Function("J", [X], [ca.jacobian(step(X, np.zeros(7), ctrl.D, ctrl.A, ctrl.B, ctrl.C)[0], X)])(
        np.zeros(n)))
    z0 = initial_state(0.01)
    X0 = np.concatenate([z0, np.repeat(z0[[i for i, d in enumerate(delays) if d]], [d for d in delays if d]), [0.0]])
    lin = np.linalg.matrix_power(J, cfg.n_steps) @ X0
    run = simulate(p, RIG, ctrl, z0, cfg, sensor=dataclasses.replace(IDEAL, delay_steps=SECTION5_SENSOR.delay_steps))
    np.testing.assert_allclose(run.z[-1], lin[:7], atol=1e-8)
    assert np.max(np.abs(run.z[-1] - z0)) > 1e-5  # it moved


def test_claims_are_computed_from_data():
    """Flip one number in a tiny results dict and the claim flips."""
    from study.reproduce_paper.section5 import run_section5
    from study.reproduce_paper.section5_claims import section5_claims

    res = run_section5(quick=True, interpretation="geared")
    assert "benchmark" not in res and "wall_total_s" not in res  # wall-clock figures belong to study/bench.py
    assert not any("wall" in k for m in res["runs"].values() for k in m)
    claims = {(c["id"], c["interpretation"]): c for c in section5_claims(res)}
    statuses = ("holds", "fails", "not_evaluated")
    assert all(c["id"].startswith("s5-") and c["status"] in statuses for c in claims.values())
    assert all((c["holds"] is None) == (c["status"] == "not_evaluated") for c in claims.values())
    assert "s5-10min-run-seconds" not in {c["id"] for c in claims.values()}  # wall clock: the benchmark prints it
    assert len(claims) == len(section5_claims(res))  # (id, interpretation) pairs are unique
    # quick runs are 60 s: the 10-minute claims are not evaluated (section5_claims decides, for PDF and claims.json)
    for cid in ("s5-augmented-balances-10min", "s5-augmented-outlasts-reduced"):
        c = claims[(cid, "geared/rw_friction_0.35")]
        assert c["holds"] is None and c["status"] == "not_evaluated" and c["evidence"].startswith("not evaluated in "
            "--quick")
    # Table 1's RW: the augmented controller falls on the rig, so Sec. 5.2 is not evaluated, and the reduced
    # controller's fall is no evidence (both fall equally fast)
    assert res["sec52"]["table1/rig"]["fell"]
    for cid in ("s5-no-slip-fails-10s", "s5-no-slip-locked-fails-10s", "s5-tire-slip-no-change",
                "s5-no-slip-period-longer"):
        c = claims[(cid, "geared/table1_rw")]
        assert c["status"] == "not_evaluated" and c["holds"] is None and "does not balance on the rig" in c["evidence"]
    assert claims[("s5-no-slip-locked-fails-10s", "geared/rw_friction_0.35")]["status"] != "not_evaluated"
    assert not claims[("s5-reduced-falls-60s", "geared/table1_rw")]["holds"]
    res["runs"]["reduced_friction_rw/rw_augmented"]["final_tilt_deg"] += 1.0
    flipped = {(c["id"], c["interpretation"]): c for c in section5_claims(res)}
    assert claims[("s5-augmented-true-balance", "geared/rw_friction_0.35")]["holds"] != \
        flipped[("s5-augmented-true-balance", "geared/rw_friction_0.35")]["holds"]


@pytest.mark.slow
def test_report_section_builds(tmp_path, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    import matplotlib

    matplotlib.use("Agg")
    from reports.common.pdf import Report
    from reports.reproduce_paper.section5 import add_section5, load_section5
    from study.reproduce_paper.section5 import run_section5
    from study.reproduce_paper.section5_claims import section5_claims

    res = run_section5(quick=True, out_dir=tmp_path / "section5")
    claims = section5_claims(res)
    saved = load_section5(tmp_path)  # the JSON/NPZ round trip feeds the report
    rep = Report("s5")
    add_section5(rep, saved, claims)
    assert len(claims) > 10
    assert rep.write(tmp_path / "s5.pdf").stat().st_size > 10_000


def test_write_and_load_round_trip(tmp_path):
    """section5.json (strict JSON) and series.npz are written; load gives back the same records and series."""
    import json

    from study.reproduce_paper.section5 import load, write

    res = {"quick": True, "base_seed": 1, "runs": {"a": {"t_fall_s": None, "x": 1.5, "big": float("inf")}},
           "series": {"a/b": {"t": np.arange(3.0), "theta_deg": np.ones(3)}}}
    write(res, tmp_path)
    json.loads((tmp_path / "section5.json").read_text())  # strict: inf became null
    back = load(tmp_path)
    assert back["runs"]["a"] == {"t_fall_s": None, "x": 1.5, "big": None}
    np.testing.assert_array_equal(back["series"]["a/b"]["t"], np.arange(3.0))
    assert set(back["series"]) == {"a/b"}


def test_the_same_study_writes_the_same_bytes(tmp_path):
    """No wall clock or timestamp in the results: two --quick runs write byte-identical section5.json and
    series.npz (provenance and wall time go to the CLI's session.json)."""
    from study.reproduce_paper.section5 import load, run_section5

    run_section5(quick=True, out_dir=tmp_path / "a")
    run_section5(quick=True, out_dir=tmp_path / "b")
    for name in ("section5.json", "series.npz"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    assert "provenance" not in load(tmp_path / "a")


@pytest.fixture(scope="module")
def two_readings():
    from study.reproduce_paper.section5 import run_section5

    return tuple(run_section5(quick=True, interpretation=n) for n in ("motor_side", "geared"))


def test_two_readings_give_different_drive_as_rw_no_load_speeds(two_readings):
    """The drive-as-RW runs follow the reading: the back-EMF caps the wheels at 72 V / (k_e N) of that reading."""
    main, alt = two_readings
    assert main["interpretation"] == "motor_side" and alt["interpretation"] == "geared"
    w_main = main["runs"]["drive/eq3+backemf"]["no_load_wheel_speed_rad_s"]
    w_alt = alt["runs"]["drive/eq3+backemf"]["no_load_wheel_speed_rad_s"]
    assert (w_main, w_alt) == pytest.approx((2.0, 48.0))
    assert main["voltage_drive"]["k_e"] == pytest.approx(1.5) and alt["voltage_drive"]["k_e"] == pytest.approx(0.0625)
    # the simulated wheels never exceed the reading's no-load speed (a few per cent of integration overshoot)
    for res, w0 in ((main, w_main), (alt, w_alt)):
        assert res["runs"]["drive/lossless+backemf"]["max_wheel_rel_speed_rad_s"] <= 1.02 * w0
    # motor_side's back-EMF braking is too stiff for the rig's RK4 step: those runs use CVODES
    assert main["runs"]["drive/eq3+backemf"]["integrator"] == "cvodes"
    assert alt["runs"]["drive/eq3+backemf"]["integrator"] == "rk4"


def test_report_renders_both_readings_from_a_bundle(tmp_path, two_readings):
    """section5/ (main) and section5_geared/ (alternative) of a bundle: the report reads both and builds."""
    import matplotlib

    matplotlib.use("Agg")
    from reports.common.pdf import Report
    from reports.reproduce_paper.section5 import (
        add_section5,
        add_section5_comparison,
        load_section5,
        load_section5_alternatives,
    )
    from study.reproduce_paper.section5 import write
    from study.reproduce_paper.section5_claims import section5_claims

    main, alt = two_readings
    write(main, tmp_path / "section5")
    write(alt, tmp_path / "section5_geared")
    saved, alts = load_section5(tmp_path), load_section5_alternatives(tmp_path)
    assert saved["interpretation"] == "motor_side" and [a["interpretation"] for a in alts] == ["geared"]
    rep = Report("s5")
    add_section5(rep, saved, section5_claims(saved))
    from study.reproduce_paper.section5_claims import with_alternative

    claims = with_alternative(section5_claims(saved), section5_claims(alts[0]))
    assert all(c["interpretation"].startswith("motor_side/") for c in claims)
    assert all(c["alternative"]["interpretation"] == "geared/" + c["interpretation"].split("/", 1)[1] for c in claims)
    # Eq. 3 alone: the 360 N m drive balances as a RW under motor_side, the 15 N m one falls under geared
    saturate = next(c for c in claims if c["id"] == "s5-drive-wheels-saturate")
    assert saturate["holds"] is False and saturate["alternative"]["holds"] is True
    tables = rep._tables
    add_section5_comparison(rep, saved, alts, claims)
    assert rep._tables == tables + 1  # the comparison table
    assert rep.write(tmp_path / "s5.pdf").stat().st_size > 10_000
