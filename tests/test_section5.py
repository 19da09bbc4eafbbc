"""Short scenario checks of the Sec. 5 experiments (seconds, not the 10-minute runs)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from study.section5 import SENSOR, _dominant_period, run_metrics
from twr.interpretation import resolve
from twr.lqr import LQRWeights
from twr.reduced_rw import DEFAULT_WEIGHTS, DRIVE_AS_RW, RW_AUGMENTED, RW_REDUCED, design_rig_controller
from twr.sampled import LoopConfig, loop_modes, simulate_sampled
from twr.sensors import IDEAL
from twr.state import OMEGA, initial_state
from twr.surfaces import get_surface

RIG = get_surface("rig")


@pytest.fixture(scope="module")
def plants():
    p = dataclasses.replace(resolve("geared"), b_rw=0.35)
    return p, dataclasses.replace(p, com_offset=-math.radians(3.0))


def test_designs_use_the_right_actuator_and_states(plants):
    p, _ = plants
    red, aug, drv = (design_rig_controller(n, p) for n in (RW_REDUCED, RW_AUGMENTED, DRIVE_AS_RW))
    assert np.all(red.gain[0] == 0) and np.all(aug.gain[0] == 0) and np.all(drv.gain[1] == 0)
    assert red.gain[1, 4] == 0 and aug.gain[1, 4] != 0  # only the augmented one integrates omega
    assert not red.integral and aug.integral
    assert red.gain[1, 3] == 0 and drv.gain[0, 2] == 0  # RW design ignores the wheels; drive design the RW
    assert np.all(np.real(aug.poles) < 0)
    with pytest.raises(ValueError):
        design_rig_controller(RW_REDUCED, p, LQRWeights(q=(1.0, 1.0), r=(1.0,)))


def test_one_period_delay_loop_is_stable_and_the_5A_design_is_not(plants):
    """The reason for the 1 A current scale of DEFAULT_WEIGHTS (see twr.reduced_rw)."""
    p, _ = plants
    p1 = resolve("geared")
    for name in (RW_REDUCED, RW_AUGMENTED):
        assert loop_modes(p1, RIG, design_rig_controller(name, p1).gain, SENSOR.delay_steps).stable
        w = DEFAULT_WEIGHTS[name]
        hot = LQRWeights(q=w.q, r=(1 / 25.0,))
        assert not loop_modes(p1, RIG, design_rig_controller(name, p1, hot).gain, SENSOR.delay_steps).stable


def test_augmented_finds_the_true_balance_and_stops_the_rw(plants):
    p, pt = plants
    d = design_rig_controller(RW_AUGMENTED, p)
    run = simulate_sampled(pt, RIG, d.gain, initial_state(5.0), IDEAL, 0, LoopConfig(duration_s=40.0))
    m = run_metrics(run, pt)
    assert not m["fell"]
    assert m["final_tilt_deg"] == pytest.approx(3.0, abs=0.02)
    assert abs(m["final_rw_speed_rad_s"]) < 0.5


def test_reduced_balances_with_a_spinning_rw(plants):
    p, pt = plants
    d = design_rig_controller(RW_REDUCED, p)
    run = simulate_sampled(pt, RIG, d.gain, initial_state(5.0), IDEAL, 0, LoopConfig(duration_s=40.0))
    m = run_metrics(run, pt)
    assert not m["fell"]
    assert m["final_tilt_deg"] == pytest.approx(3.0, abs=0.02)  # physics: no torque at equilibrium
    g = d.gain[1]
    omega_eq = g[0] * math.radians(3.0) / (pt.b_rw / pt.k_rw - g[2])  # u = g theta + g_w omega = b omega / k
    assert m["final_rw_speed_rad_s"] == pytest.approx(omega_eq, rel=0.02)
    assert abs(omega_eq) > 20


def test_table1_rw_cannot_absorb_the_imbalance():
    """With Table 1's RW friction the 3 deg imbalance saturates the RW within seconds, for either controller."""
    p = resolve("geared")
    pt = dataclasses.replace(p, com_offset=-math.radians(3.0))
    for name in (RW_REDUCED, RW_AUGMENTED):
        run = simulate_sampled(pt, RIG, design_rig_controller(name, p).gain, initial_state(5.0), SENSOR, 1,
                               LoopConfig(duration_s=10.0))
        assert run.result.fell and run.result.t_fall < 5.0
        assert np.max(np.abs(run.result.z[:, OMEGA])) > 0.95 * p.max_rw_torque / p.b_rw


def test_the_same_seed_gives_the_same_metrics(plants):
    p, pt = plants
    d = design_rig_controller(RW_AUGMENTED, p)
    cfg = LoopConfig(duration_s=20.0)
    a = run_metrics(simulate_sampled(pt, RIG, d.gain, initial_state(5.0), SENSOR, 3, cfg), pt)
    b = run_metrics(simulate_sampled(pt, RIG, d.gain, initial_state(5.0), SENSOR, 3, cfg), pt)
    a.pop("wall_s"), b.pop("wall_s")
    assert a == b


def test_dominant_period_finds_a_known_oscillation():
    t = np.arange(0, 120, 0.02)
    rng = np.random.default_rng(0)
    y = 0.3 * np.sin(2 * np.pi * t / 0.4) + 0.05 * rng.standard_normal(t.size)
    assert _dominant_period(t, y) == pytest.approx(0.4, rel=0.03)
    assert _dominant_period(t, np.cumsum(rng.standard_normal(t.size))) is None  # a random walk has no resonance


def test_dominant_period_rejects_a_broad_hump():
    """Noise through a heavily damped (zeta = 0.9) 0.8 Hz second-order filter: a broad hump, no resonance."""
    from scipy.signal import bilinear, lfilter

    dt, wn, zeta = 0.02, 2 * np.pi * 0.8, 0.9
    b, a = bilinear([wn**2], [1.0, 2 * zeta * wn, wn**2], fs=1 / dt)
    t = np.arange(0, 600, dt)
    y = lfilter(b, a, np.random.default_rng(1).standard_normal(t.size))
    assert _dominant_period(t, y) is None
    # the same filter lightly damped rings: a resonance near its period
    b, a = bilinear([wn**2], [1.0, 2 * 0.05 * wn, wn**2], fs=1 / dt)
    y = lfilter(b, a, np.random.default_rng(1).standard_normal(t.size))
    assert _dominant_period(t, y) == pytest.approx(1.25, rel=0.05)


def test_loop_modes_lists_every_mode_family(plants):
    """The least-damped pair is one of all the complex pairs, which are sorted by period."""
    p, _ = plants
    lm = loop_modes(p, RIG, design_rig_controller(RW_AUGMENTED, p).gain, SENSOR.delay_steps)
    modes = lm.oscillatory_modes()
    assert len(modes) >= 2 and modes == sorted(modes)
    assert (lm.period_s, lm.damping) in [pytest.approx(m) for m in modes]


def test_claims_are_computed_from_data():
    """Flip one number in a tiny results dict and the claim flips."""
    from study.section5 import run_section5
    from study.section5_claims import section5_claims

    res = run_section5(quick=True)
    claims = {(c["id"], c["configuration"]): c for c in section5_claims(res)}
    assert all(c["id"].startswith("s5-") and c["status"] in ("holds", "fails", "not_evaluated") for c in claims.values())
    assert all((c["holds"] is None) == (c["status"] == "not_evaluated") for c in claims.values())
    assert "s5-10min-run-seconds" not in {c["id"] for c in claims.values()}  # wall clock: the benchmark prints it
    assert len(claims) == len(section5_claims(res))  # (id, configuration) pairs are unique
    # quick runs are 60 s: the 10-minute claims are not evaluated (section5_claims decides, for PDF and claims.json)
    for cid in ("s5-augmented-balances-10min", "s5-augmented-outlasts-reduced"):
        c = claims[(cid, "geared/rw_friction_0.35")]
        assert c["holds"] is None and c["status"] == "not_evaluated" and c["evidence"].startswith("not evaluated in --quick")
    # Table 1's RW: the augmented controller falls on the rig, so Sec. 5.2 is not evaluated, and the reduced
    # controller's fall is no evidence (both fall equally fast)
    assert res["sec52"]["table1/rig"]["fell"]
    for cid in ("s5-no-slip-fails-10s", "s5-no-slip-locked-fails-10s", "s5-tire-slip-no-change", "s5-no-slip-period-longer"):
        c = claims[(cid, "geared/table1_rw")]
        assert c["status"] == "not_evaluated" and c["holds"] is None and "does not balance on the rig" in c["evidence"]
    assert claims[("s5-no-slip-locked-fails-10s", "geared/rw_friction_0.35")]["status"] != "not_evaluated"
    assert not claims[("s5-reduced-falls-60s", "geared/table1_rw")]["holds"]
    res["runs"]["reduced_friction_rw/rw_augmented"]["final_tilt_deg"] += 1.0
    flipped = {(c["id"], c["configuration"]): c for c in section5_claims(res)}
    assert claims[("s5-augmented-true-balance", "geared/rw_friction_0.35")]["holds"] != \
        flipped[("s5-augmented-true-balance", "geared/rw_friction_0.35")]["holds"]


def test_report_section_builds(tmp_path, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    import matplotlib

    matplotlib.use("Agg")
    from reports.pdf import Report
    from reports.section5_report import add_section5, load_section5
    from study.section5 import run_section5
    from study.section5_claims import section5_claims

    res = run_section5(quick=True, out_dir=tmp_path / "section5")
    claims = section5_claims(res)
    saved = load_section5(tmp_path)  # the JSON/NPZ round trip feeds the report
    rep = Report("s5")
    add_section5(rep, saved, claims)
    assert len(claims) > 10
    assert rep.write(tmp_path / "s5.pdf").stat().st_size > 10_000
