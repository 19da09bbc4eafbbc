"""Friction laws: shape, symmetry, NumPy/CasADi agreement, derivatives at zero."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from twr.friction import ICE, Frictionless, LinearTraction, MagicFormula, PaperFriction, SmoothCoulomb
from twr.params import ParameterError
from twr.surfaces import PAPER_SURFACES, SURFACES, UnknownSurfaceError, get_surface

LAWS = [ICE, MagicFormula(), SmoothCoulomb(), LinearTraction(0.5), Frictionless()]


def test_ice_coefficients_and_shape():
    v_peak, mu_peak = ICE.peak
    assert ICE.slope_at_zero == pytest.approx(0.195)
    assert v_peak == pytest.approx(0.685, abs=1e-3)
    assert mu_peak == pytest.approx(0.0426, abs=1e-4)
    assert ICE.mu_infinity == pytest.approx(0.03)
    v = np.linspace(0, 20, 20001)
    mu = ICE(v)
    assert v[np.argmax(mu)] == pytest.approx(v_peak, abs=2e-3)
    assert mu[-1] == pytest.approx(0.03, abs=1e-6)


@pytest.mark.parametrize("law", LAWS, ids=lambda l: l.name)
def test_odd_and_numpy_matches_casadi(law):
    v = np.linspace(-3, 3, 61)
    np.testing.assert_allclose(law(-v), -law(v), atol=1e-15)
    x = ca.SX.sym("v")
    f = ca.Function("f", [x], [law(x)])
    np.testing.assert_allclose([float(f(vi)) for vi in v], law(v), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("law", LAWS, ids=lambda l: l.name)
def test_autodiff_slope_at_zero(law):
    """The Jacobian at exactly v_r = 0 equals the analytic slope (the odd extension differentiates correctly)."""
    x = ca.SX.sym("v")
    d = ca.Function("d", [x], [ca.jacobian(law(x), x)])
    assert float(d(0.0)) == pytest.approx(law.slope_at_zero, rel=1e-12, abs=1e-15)
    h = 1e-7
    assert float(d(0.0)) == pytest.approx((law(h) - law(-h)) / (2 * h), rel=1e-5, abs=1e-12)


def test_magic_formula_defaults_are_the_fit_to_ice():
    v_peak, mu_peak = ICE.peak
    fit = MagicFormula.fit(ICE.slope_at_zero, v_peak, mu_peak, ICE.mu_infinity)
    d = MagicFormula()
    for f in ("B", "C", "D", "E"):
        assert getattr(d, f) == pytest.approx(getattr(fit, f), rel=1e-4)
    v = np.linspace(0, 10, 100001)
    mu = fit(v)
    assert v[np.argmax(mu)] == pytest.approx(v_peak, abs=1e-3)
    assert mu.max() == pytest.approx(mu_peak, rel=1e-6)
    assert fit.slope_at_zero == pytest.approx(ICE.slope_at_zero)


def test_smooth_coulomb_matches_ice_slope_and_limit():
    s = SmoothCoulomb()
    assert s.slope_at_zero == pytest.approx(ICE.slope_at_zero)
    assert s(100.0) == pytest.approx(ICE.mu_infinity)


def test_invalid_friction_parameters():
    with pytest.raises(ParameterError, match="C1"):
        PaperFriction(C1=-0.1)
    with pytest.raises(ParameterError, match="v_eps"):
        SmoothCoulomb(v_eps=0.0)
    with pytest.raises(ParameterError, match="E"):
        MagicFormula(E=1.5)


def test_surfaces_registry():
    assert set(PAPER_SURFACES) <= set(SURFACES)
    assert get_surface("no_slip").traction_slope == float("inf")
    assert get_surface("frictionless").traction_slope == 0.0
    with pytest.raises(UnknownSurfaceError, match="unknown surface 'sand'"):
        get_surface("sand")
