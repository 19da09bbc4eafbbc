"""The bisection for the largest recovered tilt, and its guided start (study.common.recovery).

A monotone stand-in for the closed loop (recovers below a threshold) makes the search's logic checkable exactly:
the guided search returns what the bisection returns, with two runs when the guess is the boundary, and falls back
to the full bisection when the guess is wrong or off the bisection's grid.
"""

from __future__ import annotations

import pytest

import study.common.recovery as rec


@pytest.fixture
def threshold(monkeypatch):
    """``set(x)``: the stand-in loop recovers from tilts up to ``x``; ``calls`` counts its runs."""
    state = {"x": 0.0, "calls": 0}

    def recovers(p, surface, ctrl, tilt_deg, sim, rate_deg_s=0.0, limits=None):
        state["calls"] += 1
        return tilt_deg <= state["x"]

    monkeypatch.setattr(rec, "recovers", recovers)
    return state


def search(**kw):
    return rec.largest_recovered_tilt(None, None, None, None, tol_deg=0.1, max_deg=44.0, min_deg=0.0, **kw)


@pytest.mark.parametrize("x", [0.05, 3.3, 17.31, 27.5, 43.95])
def test_a_right_guess_gives_the_bisection_result_in_two_runs(threshold, x):
    threshold["x"] = x
    full = search()
    bisection_runs = threshold["calls"]
    threshold["calls"] = 0
    assert search(guess=full) == full
    assert threshold["calls"] == 2 < bisection_runs
    w = rec.bisection_width(0.0, 44.0, 0.1)
    assert full <= x < full + w  # the bisection brackets the threshold within its final width


def test_a_wrong_or_off_grid_guess_falls_back_to_the_bisection(threshold):
    threshold["x"] = 17.31
    full = search()
    w = rec.bisection_width(0.0, 44.0, 0.1)
    for guess in (full - w, full + w, full + 0.3 * w, 30.0):
        threshold["calls"] = 0
        assert search(guess=guess) == full, guess
        assert threshold["calls"] > 2


def test_no_guess_where_nothing_or_everything_is_recovered(threshold):
    threshold["x"] = -1.0  # not even upright
    assert search(guess=5.0) is None
    threshold["x"] = 50.0
    assert search(guess=5.0) == 44.0


def test_the_final_width_is_at_most_the_tolerance_and_more_than_half_of_it():
    for lo, hi, tol in ((0.0, 44.0, 0.1), (0.5, 20.0, 1.0), (0.0, 1.0, 0.3)):
        w = rec.bisection_width(lo, hi, tol)
        assert tol / 2 < w <= tol
