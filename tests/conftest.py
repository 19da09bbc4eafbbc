"""Shared fixtures."""

from __future__ import annotations

import numpy as np
import pytest

from twr.interpretation import resolve
from twr.params import PlantParams


@pytest.fixture(params=["literal", "geared"])
def plant(request: pytest.FixtureRequest) -> PlantParams:
    """Plant parameters under each named interpretation."""
    return resolve(request.param)


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator: every test draw is reproducible."""
    return np.random.default_rng(20101201)
