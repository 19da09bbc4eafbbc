"""Eigenvalue sweep and exact stability boundaries on known cases."""

from __future__ import annotations

import numpy as np
import pytest

from twr.interpretation import resolve
from twr.lqr import design, tuned_weights
from twr.robust.eigen import eigen_sweep, stability_boundaries, stable_intervals
from twr.robust.uncertainty import TractionFamily, closed_loop_family


def hopf_family() -> TractionFamily:
    """A(k) = [[0, 1], [-1, 1 - k]]: trace 1 - k, det 1: a Hopf crossing at k = 1, w = 1."""
    return TractionFamily.from_matrices([[0.0, 1.0], [-1.0, 1.0]], [0.0, -1.0], [0.0, 1.0], "hopf")


def test_known_hopf_crossing() -> None:
    cr = stability_boundaries(hopf_family())
    assert len(cr) == 1
    assert cr[0].k == pytest.approx(1.0, rel=1e-10)
    assert cr[0].omega == pytest.approx(1.0, rel=1e-8)
    assert cr[0].kind == "hopf" and cr[0].direction == "stabilising"
    assert stable_intervals(hopf_family(), cr) == [(cr[0].k, np.inf)]


def test_real_crossing() -> None:
    # A(k) = diag(1 - k, -1): a real eigenvalue crosses at k = 1
    fam = TractionFamily.from_matrices([[1.0, 0.0], [0.0, -1.0]], [-1.0, 0.0], [1.0, 0.0], "real")
    cr = stability_boundaries(fam)
    assert len(cr) == 1 and cr[0].kind == "real" and cr[0].k == pytest.approx(1.0, rel=1e-10)


def test_always_stable_has_no_crossing() -> None:
    fam = TractionFamily.from_matrices(-np.eye(2), [0.0, -1.0], [0.0, 1.0], "stable")
    assert stability_boundaries(fam) == []
    assert stable_intervals(fam) == [(0.0, np.inf)]


def test_baseline_is_unstable_without_friction() -> None:
    p = resolve("geared")
    G = design("baseline", p, tuned_weights("geared", "baseline")).plant_gain
    fam = closed_loop_family(p, G, "baseline")
    sw = eigen_sweep(fam)
    assert sw.abscissa[0] > 0.1  # k = 0: momentum is conserved, the baseline cannot hold the robot
    iv = stable_intervals(fam, list(sw.crossings))
    assert iv[-1][1] == np.inf and iv[0][0] > 0
    k_cross = iv[0][0]
    # the boundary is exact: just below unstable, just above stable
    assert np.max(fam.eigenvalues(k_cross * (1 - 1e-6)).real) > 0
    assert np.max(fam.eigenvalues(k_cross * (1 + 1e-6)).real) < 0
