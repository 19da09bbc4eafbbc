"""The robust design over the campaign's spread: its uncertainty model, its certificate and the runs it covers."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from twr.friction import Frictionless
from twr.interpretation import resolve
from twr.linearize import linearize
from twr.rig.sensors import SensorModel
from twr.robust.coverage import GROUNDS, coverage, start_deviation
from twr.robust.design_file import DesignFileError, read_design, stored_design, stored_gain, write_design
from twr.robust.polytope import (
    MEASURED_STATES,
    NO_SLIP_GROUP,
    NO_SLIP_PRIMITIVES,
    SLIP_PRIMITIVES,
    ice_slope_max,
    is_multi_affine,
    no_slip_model,
    no_slip_primitives,
    primitive_box,
    slip_model,
    slip_primitives,
)
from twr.robust.spread_certificate import SpreadCertificate, structure_direction, verify_spread
from twr.simulate import SimConfig, simulate
from twr.state import N_STATES, PHI, PHI_DOT, THETA, THETA_DOT, X_DOT, X
from twr.surfaces import Surface, get_surface, linear_traction_surface
from twr.tolerances import (
    COM_OFFSET_DEG,
    ICE_PEAK_SCALE,
    ICE_SHAPE_SCALE,
    PLANT_FACTORS,
    PLANT_TOLERANCES,
    TILT_BIAS_DEG,
    factor_range,
    perturbed_ice,
    perturbed_plant,
    scaled,
)

MODEL_RTOL = 1e-10
"""Our closed forms against CasADi's Jacobians: both exact, so they agree to rounding of entries up to ~1e2."""


@pytest.fixture(scope="module")
def geared():
    return resolve("geared")


@pytest.fixture(scope="module")
def box(geared):
    return primitive_box(geared)


@pytest.fixture(scope="module")
def design(geared):
    d = stored_design(geared)
    if d is None:  # the search and synthesis take many minutes: python -m twr.robust.design_file --write stores it
        pytest.skip("no stored robust_spread design (twr/data/robust_design.json) for this plant")
    return d


@pytest.fixture(scope="module")
def toy_certificate(box):
    """A certificate-shaped object that certifies nothing (coverage only reads its sets): tilt axis 4 deg."""
    c = 0.025
    K = np.zeros((2, 5))
    K[:, 0] = [100.0, 20.0]
    K[:, 1] = c * K[:, 0]
    P = np.diag([1.0 / math.radians(4.0) ** 2, 0.1, 1.0, 1.0, 1e-3])
    return SpreadCertificate(box=box, k_max=ice_slope_max(), c=c, alpha=0.0, K=K, P_slip=P, gamma=1.0,
                             H_slip=K, P_no_slip=P, H_no_slip=K)


def _factors(rng: np.random.Generator, tolerances=PLANT_TOLERANCES) -> dict[str, float]:
    return {t.name: float(rng.uniform(*factor_range(t))) for t in tolerances}


def _slip_coordinates(q) -> np.ndarray:
    """``(theta, phi, theta_dot, phi_dot, omega, p)`` from the plant state (``x`` dropped)."""
    T = np.zeros((6, N_STATES))
    for i, s in enumerate(MEASURED_STATES):
        T[i, s] = 1.0
    T[5, X_DOT], T[5, THETA_DOT] = q.m_T, q.a
    return T


@pytest.mark.parametrize("k", [0.0, 0.7, 25.0])
def test_slip_model_is_the_linearisation_of_the_perturbed_plant(geared, k: float) -> None:
    rng = np.random.default_rng(1)
    for _ in range(3):
        f = _factors(rng)
        q = perturbed_plant(geared, f)
        lin = linearize(q, linear_traction_surface(k))
        assert not lin.A[:, X].any()  # nothing depends on x: the coordinates may drop it
        T = _slip_coordinates(q)
        A6, B6 = T @ lin.A @ np.linalg.pinv(T), T @ lin.B
        A, B = slip_model(geared, slip_primitives(geared, f), k)
        assert np.allclose(A, A6, rtol=MODEL_RTOL, atol=MODEL_RTOL * np.abs(A6).max())
        assert np.allclose(B, B6, rtol=MODEL_RTOL, atol=MODEL_RTOL * np.abs(B6).max())


def test_no_slip_model_is_the_linearisation_of_the_perturbed_plant(geared) -> None:
    rng = np.random.default_rng(2)
    idx = list(MEASURED_STATES)
    for _ in range(3):
        f = _factors(rng)
        lin = linearize(perturbed_plant(geared, f), get_surface("no_slip"))
        assert not lin.A[np.ix_(idx, [X, X_DOT])].any()
        A, B = no_slip_model(geared, no_slip_primitives(geared, f))
        assert np.allclose(A, lin.A[np.ix_(idx, idx)], rtol=MODEL_RTOL, atol=MODEL_RTOL * np.abs(A).max())
        assert np.allclose(B, lin.B[idx], rtol=MODEL_RTOL, atol=MODEL_RTOL * np.abs(B).max())


def test_models_are_multi_affine_in_their_primitives(geared) -> None:
    f = {k: 1.0 for k in PLANT_FACTORS}
    ps, pn = slip_primitives(geared, f), no_slip_primitives(geared, f)
    for k in (0.0, 3.0):
        assert is_multi_affine(lambda pr, k=k: np.hstack(slip_model(geared, pr, k)), SLIP_PRIMITIVES, ps)
    assert is_multi_affine(lambda pr: np.hstack(no_slip_model(geared, pr)), NO_SLIP_PRIMITIVES, pn)
    # the check can fail: the no-slip model is not affine in the inertial factor of I_O through D
    def through_factor(pr):
        return np.hstack(no_slip_model(geared, no_slip_primitives(geared, {**f, "I_P": pr["I_P"]})))
    assert not is_multi_affine(through_factor, ("I_P",), {"I_P": 1.0})


def test_polytope_holds_every_sampled_plant_and_rejects_one_outside(box) -> None:
    rng = np.random.default_rng(3)
    for _ in range(2000):
        assert box.contains(_factors(rng))
    assert not box.contains({"m_P": 1.3})  # 30 % heavier than the tolerance allows: its primitives leave the box
    assert not box.contains({"I_P": 0.6})


def test_no_slip_polytope_is_needed_box_corner_is_not_a_plant(box) -> None:
    """The no-slip polytope is inside the box of its primitives: the box corner n11 n22 < n12^2 is excluded."""
    lo = {k: box.no_slip[k][0] for k in NO_SLIP_GROUP}
    hi = {k: box.no_slip[k][1] for k in NO_SLIP_GROUP}
    corner = np.array([lo["n11"], hi["n12"], lo["n22"], lo["an11"], hi["an12"]])
    H = box.n_halfspaces
    assert corner[0] * corner[2] < corner[1] ** 2
    assert np.any(H[:, :-1] @ corner > H[:, -1])


def test_ice_laws_of_the_tolerance_lie_in_the_sector() -> None:
    """``0 <= mu(v) / v <= k_max`` for the tolerated ice laws.  ``mu_{P,S}(v) = P mu(S v)``, so
    ``mu_{P,S}(v) / v = P S mu(w) / w`` at ``w = S v``: the corners bound every law of the box, and the grid in ``v``
    (up to 50 m/s, beyond any slip of the campaign) times the shape factors covers ``w`` to 65 m/s."""
    k_max = ice_slope_max()
    v = np.geomspace(1e-6, 50.0, 4000)
    for peak in factor_range(ICE_PEAK_SCALE):
        for shape in factor_range(ICE_SHAPE_SCALE):
            law = perturbed_ice(peak, shape)
            mu = np.asarray(law(v), float)
            assert np.all(mu >= 0.0)
            assert np.all(mu / v <= k_max * (1.0 + 1e-9))
    assert perturbed_ice(1.0, 1.0).slope_at_zero < k_max


def test_stored_design_verifies_and_is_the_robust_controller(geared, design) -> None:
    assert design.verified
    chk = verify_spread(design.certificate)
    assert chk.ok and chk.vertices > 0, chk.failures
    assert np.array_equal(stored_gain(geared), design.gain)  # what a campaign worker loads
    from study.common.controllers import EXTRA_CONTROLLERS

    ctrl = EXTRA_CONTROLLERS["robust_spread"]("geared", geared)
    assert np.array_equal(ctrl.gain, design.gain)
    assert not ctrl.gain[:, [X, X_DOT]].any()  # it feeds back no ground position or speed
    K = design.certificate.K
    assert np.abs(K @ structure_direction(design.certificate.c)).max() <= 1e-12 * np.abs(K).max()


@pytest.mark.parametrize("tamper", ["gain", "P_slip", "P_no_slip", "H_no_slip", "k_max", "box"])
def test_a_tampered_certificate_is_rejected(geared, design, tamper: str) -> None:
    cert = design.certificate
    if tamper == "gain":
        K = cert.K.copy()
        K[0, 2] *= 1.5  # the tilt-rate gain of the drive
        bad = dataclasses.replace(cert, K=K)
    elif tamper in ("P_slip", "P_no_slip"):
        P = getattr(cert, tamper).copy()
        P[0, 2] = P[2, 0] = P[0, 2] + 0.9 * math.sqrt(P[0, 0] * P[2, 2]) * (1 if P[0, 2] <= 0 else -1)
        bad = dataclasses.replace(cert, **{tamper: P})
    elif tamper == "H_no_slip":
        bad = dataclasses.replace(cert, H_no_slip=3.0 * cert.H_no_slip)
    elif tamper == "k_max":
        bad = dataclasses.replace(cert, k_max=50.0 * cert.k_max)
    else:  # a wider plant family than the one certified (twice its rho, or the full spread if rho > 1/2)
        wide = scaled(min(1.0, 2.0 * cert.rho))
        if cert.rho > 0.5:
            wide = tuple(dataclasses.replace(t, low=2 * t.low, high=2 * t.high) for t in PLANT_TOLERANCES)
        bad = dataclasses.replace(cert, box=primitive_box(geared, wide))
    assert not verify_spread(bad).ok


def test_spread_certificate_round_trips_through_arrays(design) -> None:
    cert = design.certificate
    again = SpreadCertificate.from_arrays(cert.arrays(), cert.box)
    assert verify_spread(again).ok
    for name in ("K", "P_slip", "P_no_slip", "H_slip", "H_no_slip"):
        assert np.array_equal(getattr(again, name), getattr(cert, name))


def test_coverage_of_a_start(toy_certificate) -> None:
    cert = toy_certificate
    t = math.radians(0.5 * cert.tilt_deg("no_slip"))
    inside = coverage(cert, "no_slip", {"tilt0_deg": math.degrees(t)})
    assert inside.covered and inside.level == pytest.approx(0.25, rel=1e-9)
    assert not coverage(cert, "no_slip", {"tilt0_deg": 3 * cert.tilt_deg("no_slip")}).covered
    assert not coverage(cert, "ice", {"tilt0_deg": 0.1, "ice_peak_scale": 3.0}).ground_inside
    assert not coverage(cert, "frictionless", {"tilt0_deg": 0.1, "m_P": 1.5}).plant_inside
    with pytest.raises(KeyError, match="unknown surface"):
        coverage(cert, "sand", {})
    # the deviation is measured from the offset's steady state: a robot at its balance tilt with its wheel
    # parked at (beta - b) / c is at the origin
    beta, b = math.radians(2.0), math.radians(-0.5)
    e = start_deviation(cert, -beta, 0.0, beta, b)
    assert e[0] == pytest.approx(0.0, abs=1e-15) and e[1] == pytest.approx(-(beta - b) / cert.c, rel=1e-12)


def _surface(name: str, rng: np.random.Generator) -> Surface:
    if name == "no_slip":
        return get_surface("no_slip")
    if name == "frictionless":
        return Surface("frictionless", "slip", Frictionless())
    law = perturbed_ice(rng.uniform(*factor_range(ICE_PEAK_SCALE)), rng.uniform(*factor_range(ICE_SHAPE_SCALE)))
    return Surface("ice", "slip", law)


LEVEL_SLACK = 0.05
"""The level may rise along a run by this much over the start's: the certificate is of the linearised loop, the run
of the nonlinear plant at 1 kHz (sin/cos terms of a few degrees change the model by well under 1 %, and the set's
decay margin alpha covers the hold)."""


@pytest.mark.parametrize("surface", list(GROUNDS))
def test_no_draw_inside_the_certified_set_falls(geared, design, surface: str) -> None:
    """Plants in the polytope, starts inside the set, COM offset and tilt bias within the campaign's spreads: no fall,
    and the level stays in the set (a failure here is a bug in the certificate)."""
    cert = design.certificate
    ctrl = design.feedback()
    rng = np.random.default_rng({"no_slip": 11, "ice": 12, "frictionless": 13}[surface])
    ground = GROUNDS[surface]
    P = cert.P_slip if ground == "slip" else cert.P_no_slip
    L = np.linalg.cholesky(np.linalg.inv(P))  # e = L u, |u| <= 1 is the set
    for _ in range(4):
        f = _factors(rng, scaled(cert.rho))  # plants of the certified share of the spread
        beta = math.radians(rng.uniform(COM_OFFSET_DEG.low, COM_OFFSET_DEG.high))
        b = math.radians(rng.uniform(TILT_BIAS_DEG.low, TILT_BIAS_DEG.high))
        q = perturbed_plant(geared, f, math.degrees(beta))
        assert cert.box.contains(f)
        u = rng.normal(size=5)
        level = 0.9 if ground == "no_slip" else 0.9 * (1.0 - 1e-3)
        e = L @ (math.sqrt(level) * u / np.linalg.norm(u))
        d = beta - b
        z0 = np.zeros(N_STATES)
        z0[THETA] = e[0] - beta
        z0[PHI] = e[1] + d / cert.c
        z0[THETA_DOT], z0[PHI_DOT], z0[6] = e[2], e[3], e[4]
        if ground == "slip":
            z0[X_DOT] = -q.a * e[2] / q.m_T  # zero momentum: the start is on the set's p = 0 slice
        else:
            z0[X], z0[X_DOT] = q.r * z0[PHI], q.r * e[3]
        r = simulate(q, _surface(surface, rng), ctrl, z0, SimConfig(duration_s=8.0),
                     sensor=SensorModel(tilt_bias_deg=math.degrees(b)))
        assert not r.fell, (surface, f, math.degrees(beta), math.degrees(b), e)
        y = r.z[:, list(MEASURED_STATES)].copy()
        y[:, 0] += b  # what the controller measures
        p = q.m_T * r.z[:, X_DOT] + q.a * r.z[:, THETA_DOT]
        dev = y - (d / cert.c) * structure_direction(cert.c)
        lv = np.einsum("ti,ij,tj->t", dev, P, dev) + (cert.gamma * p**2 if ground == "slip" else 0.0)
        assert lv.max() <= level + LEVEL_SLACK, (surface, lv.max())


def test_certified_records_count_the_covered_draws(toy_certificate) -> None:
    """Two draws per surface, one inside the set and one far outside; the share and rates follow."""
    import pandas as pd

    from study.robustness.certified import certified_records, draw_coverage, summary_columns

    cert = toy_certificate
    small = 0.3 * min(cert.tilt_deg("slip"), cert.tilt_deg("no_slip"))
    rows = []
    for surface in GROUNDS:
        for draw, tilt in ((0, small), (1, 40.0)):
            for ctrl, fell in (("robust_spread", draw == 1), ("reaction_wheel", False)):
                rows.append({"controller": ctrl, "surface": surface, "draw": draw, "fell": fell, "p_tilt0_deg": tilt,
                             "p_m_P": 1.05, "p_push_time_s": 9.0, "p_push_impulse_Ns": 2.0})
    df = pd.DataFrame(rows)
    out = certified_records(df, duration_s=5.0, cov=draw_coverage(df, cert), cert=cert)
    assert [s["covered"] for s in out["shares"]] == [1, 1, 1]
    assert out["covered_share"] == pytest.approx(0.5, abs=1e-12) and out["rho"] == cert.rho
    assert all(s["covered_share"] == pytest.approx(0.5, abs=1e-12) for s in out["shares"])
    rob = [r for r in out["controllers"] if r["controller"] == "robust_spread"]
    assert all(r["covered_runs"] == 1 and r["covered_falls"] == 0 and r["success_rate"] == 0.5 for r in rob)
    cols = summary_columns(out)
    assert cols[("reaction_wheel", "ice")]["covered_success_rate"] == 1.0
    assert cols[("robust_spread", "ice")]["certified_share"] == pytest.approx(0.5, abs=1e-12)


def test_scaled_tolerances() -> None:
    full = scaled(1.0)
    assert full == PLANT_TOLERANCES
    half = scaled(0.5)
    for t, h in zip(PLANT_TOLERANCES, half, strict=True):
        assert h.name == t.name and h.low == pytest.approx(0.5 * t.low, rel=1e-15)
        assert h.high == pytest.approx(0.5 * t.high, rel=1e-15)
    one = {t.name: t for t in scaled(0.8, only="K_f", rest=0.1)}
    assert one["K_f"].high == pytest.approx(0.8 * 0.3, rel=1e-15) and one["m_P"].high == pytest.approx(0.01, rel=1e-12)
    for bad in (0.0, 1.5, float("nan")):
        with pytest.raises(ValueError, match="spread scale rho"):
            scaled(bad)
    with pytest.raises(ValueError, match="unknown plant factor"):
        scaled(0.5, only="mass")
    with pytest.raises(ValueError, match="not relative"):
        scaled(0.5, (COM_OFFSET_DEG,))


def _replay_frame(fell: bool):
    import pandas as pd

    return pd.DataFrame([{"surface": "ice", "draw": 3, "fell": fell, "physically_valid": True},
                         {"surface": "no_slip", "draw": 5, "fell": False, "physically_valid": True}])


def test_a_fall_in_a_replay_is_a_certificate_bug() -> None:
    from study.robustness.certified import CertificateBug, check_replays

    ok = check_replays(_replay_frame(False))
    assert ok["replayed_draws"] == 2 and ok["falls"] == 0 and ok["outside_validity"] == 0
    with pytest.raises(CertificateBug, match="CERTIFICATE BUG: 1 of 2 .*ice draw 3"):
        check_replays(_replay_frame(True))


def test_replays_are_the_covered_draws_without_noise_delay_or_push(toy_certificate) -> None:
    """Only covered draws are replayed, and a replay's sensor has the draw's bias and nothing else, with no push."""
    import pandas as pd

    from study.robustness.certified import draw_coverage, replay_specs
    from study.robustness.runs import push_for, sensor_for, simulate_run

    cert = toy_certificate
    small = 0.3 * min(cert.tilt_deg("slip"), cert.tilt_deg("no_slip"))
    rows = [{"controller": "robust_spread", "surface": "no_slip", "draw": d, "seed": 7 + d, "fell": False,
             "p_tilt0_deg": tilt, "p_tilt_bias_deg": 0.4, "p_imu_delay_ms": 20.0, "p_push_time_s": 1.0,
             "p_push_impulse_Ns": 30.0} for d, tilt in ((0, small), (1, 40.0))]
    df = pd.DataFrame(rows)
    specs = replay_specs(df, draw_coverage(df, cert), duration_s=2.0)
    assert [s.draw.index for s in specs] == [0] and specs[0].replay and specs[0].draw.seed == 7
    sensor = sensor_for(specs[0])
    assert sensor.tilt_bias_deg == pytest.approx(0.4, rel=1e-15) and sensor.tilt_noise_deg == 0.0
    assert not any(sensor.delay_steps)
    assert push_for(specs[0].draw.values, 2.0)  # the draw has a push; the replay does not apply it
    ordinary = dataclasses.replace(specs[0], replay=False)
    assert any(sensor_for(ordinary).delay_steps) and sensor_for(ordinary).tilt_noise_deg > 0
    del simulate_run  # run by the session on the engine (the campaign test covers the loop)


def _tampered_file(design, tmp_path, how: str):
    import json

    from twr.robust.design_file import design_path

    doc = json.loads(design_path().read_text(encoding="utf-8"))
    if how == "gain":
        doc["matrices"]["K"][0][2] *= 1.5
    elif how == "P_no_slip":
        P = np.array(doc["matrices"]["P_no_slip"])
        P[0, 2] = P[2, 0] = P[0, 2] + 0.9 * math.sqrt(P[0, 0] * P[2, 2]) * (1 if P[0, 2] <= 0 else -1)
        doc["matrices"]["P_no_slip"] = P.tolist()
    elif how == "rho":
        doc["rho"] = min(1.0, 1.5 * doc["rho"])  # a wider spread than the tolerances recorded
        if doc["rho"] == design.rho:
            doc["rho"] = 0.5 * design.rho
    elif how == "tolerances":
        doc["tolerances"]["m_P"] = [0.5, 1.5]
    elif how == "polytope":
        doc["polytope"]["no_slip_vertices"] = (0.9 * np.array(doc["polytope"]["no_slip_vertices"])).tolist()
    elif how == "tilt":
        doc["tilt_deg"]["no_slip"] *= 1.5
    path = tmp_path / f"design_{how}.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    return path


@pytest.mark.parametrize("how", ["gain", "P_no_slip", "rho", "tolerances", "polytope", "tilt"])
def test_a_tampered_design_file_is_rejected_with_exit_2(design, tmp_path, how: str, capsys) -> None:
    from twr.robust import verify

    path = _tampered_file(design, tmp_path, how)
    with pytest.raises(DesignFileError):
        read_design(path)
    if how != "polytope":  # the campaign's read (no rebuild) still checks every vertex inequality and the claims
        with pytest.raises(DesignFileError):
            read_design(path, rebuild=False)
    assert verify.main(["--design", str(path)]) == 2
    assert "stored robust design" in capsys.readouterr().err


def test_the_stored_design_file_verifies_with_exit_0(design, tmp_path, capsys) -> None:
    from twr.robust import verify

    assert verify.main([]) == 0
    assert "OK" in capsys.readouterr().out
    # written again from what was read, it reads back to the same certificate
    path = tmp_path / "again.json"
    write_design(design, path, {"git_commit": "test"})
    again = read_design(path)
    assert np.array_equal(again.certificate.K, design.certificate.K) and again.rho == design.rho


def test_an_unreadable_design_file_is_exit_2(tmp_path, capsys) -> None:
    from twr.robust import verify

    bad = tmp_path / "garbage.json"
    bad.write_text("{not json", encoding="utf-8")
    assert verify.main(["--design", str(bad)]) == 2
    assert "cannot read" in capsys.readouterr().err
    missing = tmp_path / "missing.json"
    assert verify.main(["--design", str(missing)]) == 2
    assert "no stored robust design" in capsys.readouterr().err
    partial = tmp_path / "partial.json"
    partial.write_text('{"rho": 0.5}', encoding="utf-8")
    with pytest.raises(DesignFileError, match="lacks"):
        read_design(partial)
