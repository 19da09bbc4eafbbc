"""The fine recoverability frontier of the envelope session: the map the reproduction computes only coarsely.

The computation is :mod:`study.common.frontier` (shared with the reproduction, which computes every named reading
and the coarse map); this module says what the envelope session computes of it (:func:`frontier_plan`: the fine grid,
:data:`study.common.frontier.FINE_GRID`, with the bisection cross-check and the controllers at every point, on the
reference plant :data:`twr.interpretation.MAIN`; the named readings are the reproduction's) and what it saves beside
the records (:func:`frontier_summary`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from study.common.envelope.runs import TILT_DEG
from study.common.frontier import (
    CHOICES,
    CONTROLLER_ACTUATORS,
    FINE_GRID,
    QUICK_GRID,
    disagreements,
    named_reading_points,
)
from twr.interpretation import MAIN

__all__ = ["frontier_plan", "frontier_summary"]


def frontier_plan(quick: bool, main: str = MAIN) -> dict[str, Any]:
    """The arguments of :func:`study.common.frontier.compute_frontier` (and of
    :func:`study.common.frontier.frontier_tasks`) in this session: the fine grid (``--quick``: the coarse quick grid,
    without the controllers on it), no named reading."""
    return {"grid": QUICK_GRID if quick else FINE_GRID, "main_interpretation": main, "named": [],
            "controllers": tuple(CONTROLLER_ACTUATORS)}


def frontier_summary(records: Sequence[dict[str, Any]], plan: dict[str, Any], quick: bool) -> dict[str, Any]:
    """What the report needs beside the records (``frontier_study.json``): the grid, the reading whose plant it is,
    where the named readings sit on the map, the cross-checks' disagreements and the choices, with the start tilt of
    the paper's Sec. 3 that the map's bold contour marks."""
    grid, main = plan["grid"], plan["main_interpretation"]
    return {
        "quick": quick,
        "main_interpretation": main,
        "grid": grid.record(),
        "initial_tilt_deg": TILT_DEG,
        "named_readings": named_reading_points(main, grid=grid),
        "disagreements": disagreements(records),
        "choices": CHOICES,
        "n_records": len(records),
    }
