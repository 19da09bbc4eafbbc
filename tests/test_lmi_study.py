"""The robust study's bundle: records, matrices that re-verify from the files alone, a renderer that reads only them."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

from reports.common.bundle import read_series
from study.common.bundle import clean_json, write_series
from study.lmi_study.session import analyse_controller, certificate_records, main
from twr.interpretation import resolve
from twr.lqr import design, tuned_weights
from twr.robust import verify
from twr.robust.popov import verify_popov
from twr.simulate import SimConfig


def test_records_schema() -> None:
    p = resolve("geared")
    G = design("reaction_wheel", p, tuned_weights("geared", "reaction_wheel")).plant_gain
    res = analyse_controller("reaction_wheel", p, G, quick=True, sim_cfg=SimConfig(duration_s=2.0))
    timings: dict = {}
    recs, mats = certificate_records(res, timings)
    recs = clean_json(recs)
    analyses = {r["analysis"] for r in recs}
    assert {
        "quadratic",
        "popov",
        "pdlf",
        "decay",
        "ellipsoid_no_saturation",
        "saturation_aware",
        "simulated_max_tilt",
    } <= analyses
    for r in recs:
        assert {"id", "controller", "analysis", "k_min", "k_max", "max_tilt_deg", "verified"} <= set(r)
        assert "solve_time_s" not in r  # wall clock lives in session.json, not in the results
        assert r["k_max"] is None or math.isfinite(r["k_max"])
    assert len({r["id"] for r in recs}) == len(recs)
    assert "reaction_wheel.quadratic" in timings and "family.reaction_wheel" in mats
    # the study's own Popov certificate (plant units, |b| |c| != 1 here) re-verifies through the public check
    pop = res.certificates["popov"]
    assert abs(np.linalg.norm(res.family.b) * np.linalg.norm(res.family.c) - 1.0) > 0.1
    assert pop.ok and pop.k_min < pop.k_max
    assert verify_popov(
        res.family, pop.k_min, pop.k_max, pop.matrices["P"], float(pop.matrices["q"]), float(pop.matrices["tau"])
    )[0]
    q = next(r for r in recs if r["analysis"] == "quadratic")
    assert q["verified"] is True and q["k_max"] is None  # certified up to the no-slip limit


@pytest.fixture(scope="module")
def bundle(tmp_path_factory):
    out = tmp_path_factory.mktemp("robust_out")
    assert main(["--quick", "--out", str(out)]) == 0
    return out / "lmi_study"


@pytest.mark.slow
def test_bundle_has_pdf_and_every_certificate_reverifies(bundle, capsys):
    assert (bundle / "lmi_study.pdf").read_bytes().startswith(b"%PDF")
    assert (bundle.parent / "lmi_study.pdf").resolve() == (bundle / "lmi_study.pdf").resolve()
    results = verify.verify_bundle(bundle)
    kinds = {r.analysis for r in results}
    assert {"quadratic", "popov", "pdlf", "decay", "ellipsoid_no_saturation", "saturation_aware"} <= kinds
    assert all(r.ok for r in results), [r for r in results if not r.ok]
    assert verify.main([str(bundle)]) == 0
    out = capsys.readouterr().out
    assert out.count("\nOK") + out.startswith("OK") == len(results)


def _copy(bundle, tmp_path):
    dst = tmp_path / "lmi_study"
    shutil.copytree(bundle, dst)
    return dst


@pytest.mark.slow
def test_a_perturbed_matrix_is_rejected(bundle, tmp_path):
    dst = _copy(bundle, tmp_path)
    mats, meta = read_series(dst / "certificates.npz")
    P = mats["robust.quadratic"]["P"]
    w, V = np.linalg.eigh(P)
    w[0] = -abs(w[0])  # no longer positive definite
    mats["robust.quadratic"]["P"] = V @ np.diag(w) @ V.T
    write_series(dst / "certificates.npz", mats, meta)
    results = {r.id: r for r in verify.verify_bundle(dst)}
    assert not results["robust.quadratic"].ok
    assert sum(not r.ok for r in results.values()) == 1
    assert verify.main([str(dst)]) == 1


@pytest.mark.parametrize("field, change", [("k_min", 0.0), ("value", 1.5)])
@pytest.mark.slow
def test_a_tampered_record_is_rejected(bundle, tmp_path, field, change):
    """Widening a certified interval to where the baseline is unstable, or inflating a certified tilt, must fail."""
    dst = _copy(bundle, tmp_path)
    doc = json.loads((dst / "certificates.json").read_text())
    target = "baseline.quadratic" if field == "k_min" else "robust.ellipsoid_no_saturation"
    rec = next(r for r in doc["records"] if r["id"] == target)
    rec[field] = change if field == "k_min" else rec[field] * change
    (dst / "certificates.json").write_text(json.dumps(doc))
    results = {r.id: r for r in verify.verify_bundle(dst)}
    assert not results[target].ok
    assert verify.main([str(dst)]) == 1


def test_unreadable_bundle_exits_2(tmp_path):
    assert verify.main([str(tmp_path)]) == 2


@pytest.mark.parametrize("name", ["certificates.npz", "certificates.json"])
@pytest.mark.slow
def test_a_truncated_certificate_file_exits_2_naming_it(bundle, tmp_path, capsys, name):
    dst = _copy(bundle, tmp_path)
    data = (dst / name).read_bytes()
    (dst / name).write_bytes(data[: len(data) // 2])
    assert verify.main([str(dst)]) == 2
    err = capsys.readouterr().err
    assert name in err and "Traceback" not in err


@pytest.mark.slow
def test_a_tampered_family_is_rejected(bundle, tmp_path):
    """Shifting a saved closed loop (A0 - 0.5 I) keeps the certificates self-consistent: the plant must catch it."""
    dst = _copy(bundle, tmp_path)
    mats, meta = read_series(dst / "certificates.npz")
    mats["family.robust"]["A0"] = mats["family.robust"]["A0"] - 0.5 * np.eye(mats["family.robust"]["A0"].shape[0])
    write_series(dst / "certificates.npz", mats, meta)
    results = verify.verify_bundle(dst)
    robust = [r for r in results if r.id.startswith("robust.")]
    assert robust and not any(r.ok for r in robust)
    assert all(r.ok for r in results if not r.id.startswith("robust."))


@pytest.mark.parametrize("tamper", ["unknown_analysis", "decay_without_rate", "popov_without_multipliers"])
@pytest.mark.slow
def test_records_that_cannot_be_rechecked_fail(bundle, tmp_path, tamper):
    dst = _copy(bundle, tmp_path)
    doc = json.loads((dst / "certificates.json").read_text())
    mats, meta = read_series(dst / "certificates.npz")
    if tamper == "unknown_analysis":
        target = "robust.quadratic"
        next(r for r in doc["records"] if r["id"] == target)["analysis"] = "quadratic "
    elif tamper == "decay_without_rate":
        target = "robust.decay"
        next(r for r in doc["records"] if r["id"] == target)["value"] = None
    else:
        target = "robust.popov"
        mats[target] = {"P": mats[target]["P"]}
        write_series(dst / "certificates.npz", mats, meta)
    (dst / "certificates.json").write_text(json.dumps(doc))
    results = {r.id: r for r in verify.verify_bundle(dst)}
    assert not results[target].ok


@pytest.mark.slow
def test_hurwitz_intervals_are_rechecked(bundle, tmp_path):
    """An eigenvalue record widened past the baseline's Hopf crossing (down to frictionless ground) fails."""
    dst = _copy(bundle, tmp_path)
    doc = json.loads((dst / "certificates.json").read_text())
    rec = next(r for r in doc["records"] if r["id"].startswith("baseline.eigenvalues"))
    assert rec["k_min"] > 0
    rec["k_min"] = 0.0
    (dst / "certificates.json").write_text(json.dumps(doc))
    assert not {r.id: r for r in verify.verify_bundle(dst)}[rec["id"]].ok


@pytest.mark.slow
def test_certificates_json_holds_no_wall_clock(bundle):
    def keys(o):
        if isinstance(o, dict):
            for k, v in o.items():
                yield k
                yield from keys(v)
        elif isinstance(o, list):
            for v in o:
                yield from keys(v)

    found = {k for k in keys(json.loads((bundle / "certificates.json").read_text())) if "time" in k or "wall" in k
             or "created" in k}
    assert not found


SPREAD_ID = "robust_spread.spread_invariant"


@pytest.mark.parametrize("tamper", ["gain", "P_no_slip", "no_slip_vertices", "factor_ranges", "record_tolerances",
                                    "record_tilt"])
@pytest.mark.slow
def test_a_tampered_spread_certificate_is_rejected(bundle, tmp_path, tamper):
    """The certificate over the spread: a changed matrix, polytope, tolerance box or claim fails its re-check alone."""
    dst = _copy(bundle, tmp_path)
    mats, meta = read_series(dst / "certificates.npz")
    doc = json.loads((dst / "certificates.json").read_text())
    rec = next((r for r in doc["records"] if r["id"] == SPREAD_ID), None)
    if rec is None:  # the study analyses only a stored design (twr/data/robust_design.json)
        pytest.skip("no stored robust_spread design: the bundle has no spread certificate")
    assert rec["verified"] and rec["controller"] == "robust_spread"
    m = mats[SPREAD_ID]
    if tamper == "gain":
        m["K"] = m["K"] * np.array([[1.0, 1.0, 1.3, 1.0, 1.0], [1.0, 1.0, 1.0, 1.0, 1.0]])
    elif tamper == "P_no_slip":
        P = m["P_no_slip"].copy()  # the tilt / tilt-rate coupling turned over: still positive definite
        P[0, 2] = P[2, 0] = P[0, 2] + 0.9 * np.sqrt(P[0, 0] * P[2, 2]) * (1 if P[0, 2] <= 0 else -1)
        m["P_no_slip"] = P
    elif tamper == "no_slip_vertices":
        m["no_slip_vertices"] = 0.9 * m["no_slip_vertices"]  # a smaller polytope than the plant's
    elif tamper == "factor_ranges":
        m["factor_ranges"] = np.column_stack([1.0 - 0.5 * (1.0 - m["factor_ranges"][:, 0]),
                                              1.0 + 0.5 * (m["factor_ranges"][:, 1] - 1.0)])  # half the tolerances
    elif tamper == "record_tolerances":
        rec["tolerance_factors"]["m_P"] = [0.5, 1.5]
    else:
        rec["tilt_deg"]["no_slip"] *= 1.5
    write_series(dst / "certificates.npz", mats, meta)
    (dst / "certificates.json").write_text(json.dumps(doc))
    results = {r.id: r for r in verify.verify_bundle(dst)}
    assert not results[SPREAD_ID].ok, results[SPREAD_ID]
    assert all(r.ok for i, r in results.items() if i != SPREAD_ID)
    assert verify.main([str(dst)]) == 1
