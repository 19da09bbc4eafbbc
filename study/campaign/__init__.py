"""Campaigns of many independent runs on Dask (:mod:`study.campaign.engine`).

The engine maps a pure batch function over batches of items on a Dask cluster
(a local one by default) and returns the results in item order; it knows
nothing about what a run is.  :mod:`study.robustness` is a campaign of
closed-loop robot runs built on it.
"""

from study.campaign.engine import Engine, EngineInfo, make_batches, progress_enabled

__all__ = ["Engine", "EngineInfo", "make_batches", "progress_enabled"]
