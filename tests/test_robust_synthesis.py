"""The robust controller: certificate over [0, inf], saturation-free tilt, simulated recovery."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twr.controller import LinearStateFeedback
from twr.interpretation import resolve
from twr.robust.ellipsoid import certified_tilt, no_saturation_ellipsoid
from twr.robust.quadratic import quadratic_stability
from twr.robust.synthesis import robust_controller_factory, robust_design
from twr.robust.uncertainty import closed_loop_family
from twr.simulate import SimConfig, simulate
from twr.state import initial_state
from twr.surfaces import PAPER_SURFACES, get_surface


@pytest.fixture(scope="module")
def geared():
    return resolve("geared")


@pytest.fixture(scope="module")
def robust_family(geared):
    return closed_loop_family(geared, robust_design(geared, "geared").gain, "robust")


def test_factory_is_a_controller(geared) -> None:
    c = robust_controller_factory("geared", geared)
    assert isinstance(c, LinearStateFeedback) and c.name == "robust"


def test_certificate_covers_frictionless_and_no_slip(robust_family) -> None:
    c = quadratic_stability(robust_family, 0.0, math.inf)
    assert c.ok and c.k_min == 0.0 and math.isinf(c.k_max)
    assert c.checks["no_slip_k_verified"] >= 1e12


def test_saturation_free_tilt_is_certified_and_holds_in_simulation(geared, robust_family) -> None:
    e = no_saturation_ellipsoid(robust_family, 0.0, math.inf)
    assert e.ok and e.value > 5.0
    assert certified_tilt(robust_family, e.matrices["P"], 0.0, math.inf) == pytest.approx(math.radians(e.value))
    ctrl = robust_design(geared, "geared").feedback()
    for surface in PAPER_SURFACES:
        r = simulate(geared, get_surface(surface), ctrl, initial_state(0.9 * e.value), SimConfig(duration_s=4.0))
        demanded = np.abs(r.z @ ctrl.gain.T).max(axis=0)
        assert not r.fell
        assert np.all(demanded < [geared.i_max_drive, geared.i_max_rw]), (surface, demanded)


@pytest.mark.parametrize("surface", PAPER_SURFACES)
def test_recovers_from_ten_degrees(geared, surface: str) -> None:
    ctrl = robust_design(geared, "geared").feedback()
    r = simulate(geared, get_surface(surface), ctrl, initial_state(10.0), SimConfig(duration_s=10.0))
    assert not r.fell
    assert abs(r.theta_deg[-1]) < 0.5
