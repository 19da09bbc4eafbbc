"""Controllers beyond the paper's three that a study can add (its ``extras``).

Each entry is a :data:`ControllerFactory`: ``(interpretation, plant) -> controller``.
Heavy dependencies are imported only when a factory is called.
"""

from __future__ import annotations

from collections.abc import Callable

from twr.controller import Controller
from twr.params import PlantParams

__all__ = ["ControllerFactory", "EXTRA_CONTROLLERS"]

ControllerFactory = Callable[[str, PlantParams], Controller]
"""``(interpretation, plant) -> controller``: how a controller enters a study."""


def _robust(interpretation: str, plant: PlantParams) -> Controller:
    from twr.robust.synthesis import robust_controller_factory  # cvxpy only when used

    return robust_controller_factory(interpretation, plant)


def _robust_spread(interpretation: str, plant: PlantParams) -> Controller:
    from twr.robust.design_file import robust_controller_factory

    return robust_controller_factory(interpretation, plant)


EXTRA_CONTROLLERS: dict[str, ControllerFactory] = {"robust": _robust, "robust_spread": _robust_spread}
"""``robust``: the LMI design certified over the traction slope of the reading's own plant (:mod:`twr.robust.synthesis`,
milliseconds for any reading); ``robust_spread``: the design certified over the polytope of the campaign's plant
spreads scaled by its rho, the traction sector and any COM offset and tilt bias (:mod:`twr.robust.design_file`: the
stored gain, for the main reading only; it never runs the synthesis)."""
