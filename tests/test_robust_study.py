"""The study's records: JSON schema on one controller, atomic writing."""

from __future__ import annotations

import json
import math

import numpy as np

from study.io import clean_json, write_json
from study.robust_study import analyse_controller, certificate_records
from twr.interpretation import resolve
from twr.lqr import design, tuned_weights
from twr.robust.popov import verify_popov
from twr.simulate import SimConfig


def test_records_schema(tmp_path) -> None:
    p = resolve("geared")
    G = design("reaction_wheel", p, tuned_weights("geared", "reaction_wheel")).plant_gain
    res = analyse_controller("reaction_wheel", p, G, quick=True, sim_cfg=SimConfig(duration_s=2.0))
    recs = clean_json(certificate_records(res))
    analyses = {r["analysis"] for r in recs}
    assert {"quadratic", "popov", "pdlf", "decay", "ellipsoid_no_saturation", "saturation_aware", "simulated_max_tilt"} <= analyses
    for r in recs:
        assert {"controller", "analysis", "k_min", "k_max", "max_tilt_deg", "verified", "solve_time_s"} <= set(r)
        assert r["k_max"] is None or math.isfinite(r["k_max"])
    # the study's own Popov certificate (plant units, |b| |c| != 1 here) re-verifies through the public check
    pop = res.certificates["popov"]
    assert abs(np.linalg.norm(res.family.b) * np.linalg.norm(res.family.c) - 1.0) > 0.1
    assert pop.ok and pop.k_min < pop.k_max
    assert verify_popov(res.family, pop.k_min, pop.k_max, pop.matrices["P"], float(pop.matrices["q"]),
                        float(pop.matrices["tau"]))[0]
    q = next(r for r in recs if r["analysis"] == "quadratic")
    assert q["verified"] is True and q["k_max"] is None  # certified up to the no-slip limit
    path = tmp_path / "c.json"
    write_json(path, {"records": recs})
    assert json.loads(path.read_text())["records"] == recs
