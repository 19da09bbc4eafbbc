"""The traction-scheduled controller (twr.scheduled): its ends, its schedule, its certificate."""

from __future__ import annotations

import numpy as np
import pytest

from twr.estimation import MeasurementModel, TractionObserver
from twr.friction import ICE
from twr.interpretation import resolve
from twr.lqr import design, tuned_weights
from twr.reference import Reference, ReferenceTracking, VelocityProfile
from twr.rig.sensors import IDEAL
from twr.scheduled import Schedule, TractionScheduled, certify_schedule, default_schedule, frozen_eigenvalues
from twr.simulate import SimConfig, simulate
from twr.surfaces import get_surface

P = resolve("geared")
CFG = SimConfig(duration_s=6.0, control_rate_hz=50.0, substeps=20)
PROFILE = VelocityProfile.drive_then_stop(0.3, 0.5, 1.5, 2.0)


def _scheduled(lam=None, schedule=None):
    sch = schedule or default_schedule(P)
    obs = TractionObserver(P, MeasurementModel(IDEAL, CFG.dt, CFG.n_steps + 1, seed=0))
    return TractionScheduled("traction_aware", sch, Reference(PROFILE, P), obs, lambda_fixed=lam)


def test_schedule_ends_are_the_fixed_designs():
    sch = default_schedule(P)
    G_rw = design("reaction_wheel", P, tuned_weights("geared", "reaction_wheel")).plant_gain
    G_lf = design("low_friction", P, tuned_weights("geared", "low_friction")).plant_gain
    assert np.array_equal(sch.gain(0.0), G_rw) and np.array_equal(sch.gain(1.0), G_lf)
    assert sch.weight(0.0) == 0.0 and sch.weight(sch.k_lo) == 0.0
    assert sch.weight(sch.k_hi) == pytest.approx(1.0) and sch.weight(100.0) == 1.0
    ks = np.geomspace(1e-3, 10.0, 50)
    assert np.all(np.diff([sch.weight(k) for k in ks]) >= 0)


@pytest.mark.parametrize("lam, name", [(0.0, "reaction_wheel"), (1.0, "low_friction")])
def test_scheduled_controller_at_an_end_runs_like_the_fixed_design(lam, name):
    G = design(name, P, tuned_weights("geared", name)).plant_gain
    surface = get_surface("course_ice_strip")
    a = simulate(P, surface, _scheduled(lam), np.zeros(7), CFG)
    b = simulate(P, surface, ReferenceTracking(name, G, Reference(PROFILE, P)), np.zeros(7), CFG)
    assert np.allclose(a.z, b.z, rtol=0, atol=1e-12) and np.allclose(a.u, b.u, rtol=0, atol=1e-12)


def test_schedule_moves_with_the_estimated_traction_and_is_rate_limited():
    ctrl = _scheduled()
    simulate(P, get_surface("course_dry"), ctrl, np.zeros(7), CFG)
    lam = np.array([h["lambda"] for h in ctrl.history])
    k = np.array([h["k_hat"] for h in ctrl.history])
    assert np.all((lam >= 0) & (lam <= 1))
    assert np.max(np.abs(np.diff(lam))) <= ctrl.schedule.rate_per_s * CFG.dt * (1 + 1e-12)
    assert lam[-1] == 1.0 and k[-1] > ctrl.schedule.k_hi  # dry ground: the drive design


def test_malformed_schedule_is_rejected():
    sch = default_schedule(P)
    with pytest.raises(ValueError, match="k_lo < k_hi"):
        Schedule(sch.G_rw, sch.G_drive, k_lo=0.2, k_hi=0.1)
    with pytest.raises(ValueError, match="G_rw"):
        Schedule(np.zeros((2, 6)), sch.G_drive)
    with pytest.raises(ValueError, match="lambda_fixed"):
        _scheduled(1.5)


@pytest.mark.parametrize("k", [0.0, ICE.slope_at_zero, 12.0])
def test_common_lyapunov_function_over_the_schedule_is_verified(k):
    cert = certify_schedule(P, default_schedule(P), k)
    assert cert.feasible and cert.verified
    assert all(v > 0 for v in cert.checks.values())


def test_certificate_fails_for_a_schedule_that_is_not_stable():
    """A drive end with the tilt feedback reversed is unstable: no certificate (the test can fail)."""
    sch = default_schedule(P)
    bad = Schedule(sch.G_rw, -sch.G_drive)
    cert = certify_schedule(P, bad, ICE.slope_at_zero)
    assert not cert.verified
    assert frozen_eigenvalues(P, bad, np.array([ICE.slope_at_zero]), np.array([1.0]))[0, 0] > 0
