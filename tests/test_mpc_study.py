"""The NMPC study's record format and helpers (short runs; the study itself is ``nox -s mpc_study``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mpc import MPCConfig, make_nmpc
from study.mpc_study import MPCStudy, StudySettings, _run, closed_loop_cost
from twr.interpretation import resolve
from twr.lqr import design, tuned_weights
from twr.simulate import SimConfig, simulate
from twr.state import initial_state
from twr.surfaces import get_surface

P = resolve("geared")
# reproduce_paper's metrics.json keys (issue 2) plus the solver fields (issue 3)
KEYS = {"controller", "surface", "configuration", "fell", "overshoot_deg", "overshoot_pct", "settling_time_s",
        "settling_time_5pct_s", "final_tilt_deg", "peak_drive_torque_Nm", "peak_rw_torque_Nm",
        "solve_ms_median", "solve_ms_p95", "solve_ms_max", "solver_failures"}


def test_records_have_the_shared_format_plus_solver_fields() -> None:
    st = StudySettings(quick=True)
    study = MPCStudy(st, P)
    lqr = design("reaction_wheel", P, tuned_weights("geared", "reaction_wheel")).feedback()
    a = _run("main", "reaction_wheel", lqr, P, "ice", st, {"method": "lqr"}, study, 2)
    b = _run("main", "nmpc_rti", make_nmpc("nmpc_rti", MPCConfig(), P, "rti"), P, "ice", st, {"method": "rti"}, study, 2)
    recs = study.records()
    assert len(recs) == 2
    for rec, run in zip(recs, (a, b), strict=True):
        assert KEYS <= set(rec)
        assert rec["controller"] == run.controller and rec["fell"] == run.metrics.fell
    assert recs[0]["solve_ms_median"] is None and recs[0]["solver_failures"] == 0
    assert recs[1]["solve_ms_median"] > 0 and recs[1]["solver_failures"] == 0
    assert recs[1]["steps"] == st.sim.n_steps
    json.dumps(recs, allow_nan=False)  # strict JSON


def test_closed_loop_cost_is_the_stage_cost_along_the_run() -> None:
    cfg = MPCConfig()
    sim = SimConfig(duration_s=0.2, control_rate_hz=50.0)
    lqr = design("reaction_wheel", P, tuned_weights("geared", "reaction_wheel")).feedback()
    res = simulate(P, get_surface("ice"), lqr, initial_state(2.0), sim)
    w = cfg.weights
    manual = 0.0
    for z, u in zip(res.z[:-1], res.u[:-1], strict=True):  # one term per control period
        v_r = P.r * z[5] - z[3]
        manual += sim.dt * (w.theta * z[1] ** 2 + w.theta_dot * z[4] ** 2 + w.phi_dot * z[5] ** 2 + w.omega * z[6] ** 2
                            + w.slip * v_r**2 + w.u_drive * u[0] ** 2 + w.u_rw * u[1] ** 2)
    assert closed_loop_cost(res, cfg, P) == pytest.approx(manual, rel=1e-12)
    upright = simulate(P, get_surface("ice"), lqr, np.zeros(7), sim)
    assert closed_loop_cost(upright, cfg, P) == 0.0
