"""Symbolic parameter objects: the same derived quantities as the numeric plant, missing fields named."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from twr.interpretation import resolve
from twr.params import PlantParams
from twr.symbolic import assemble, symbolic_plant, values


def test_symbolic_plant_evaluates_to_the_numeric_plant():
    p = resolve("geared")
    names = ("m_P", "c_P", "I_P", "m_W", "I_W", "r")
    ps, sym = symbolic_plant(names, p)
    f = ca.Function("derived", [sym], [ca.vertcat(ps.a, ps.I_O, ps.m_T, ps.m_O)])
    np.testing.assert_allclose(np.asarray(f(values(p, names))).ravel(), [p.a, p.I_O, p.m_T, p.m_O], rtol=1e-15)
    assert ps.friction_speed == p.friction_speed and ps.k_drive == p.k_drive  # the fixed fields stay numbers


def test_assemble_names_missing_fields():
    with pytest.raises(KeyError, match="m_P"):
        assemble(PlantParams, {"friction_speed": "relative"})
