"""Report building: each report is a function of a saved bundle directory alone.

A *bundle* is what a study session writes (``reports/out/NAME/``): JSON
records, NPZ time series, metadata and provenance.  A renderer reads those
files (through :mod:`reports.bundle`) and returns a :class:`reports.pdf.Report`;
it imports nothing from :mod:`study`, so every PDF can be rebuilt from saved
files (``nox -s report -- NAME``).
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    from reports.pdf import Report

__all__ = ["RENDERERS", "render"]

RENDERERS: dict[str, str] = {
    "reproduce_paper": "reports.reproduce_report:render",
    "mpc_study": "reports.mpc_report:render",
    "robust_study": "reports.robust_report:render",
    "traction_study": "reports.traction_report:render",
}
"""Report name -> ``"module:function"`` of its renderer ``render(bundle_dir) -> Report``."""


def render(name: str, bundle_dir: Path) -> Report:
    """The report ``name`` rendered from the files in ``bundle_dir``."""
    try:
        target = RENDERERS[name]
    except KeyError:
        raise KeyError(f"unknown report {name!r}; known: {sorted(RENDERERS)}") from None
    module, func = target.split(":")
    bundle_dir = Path(bundle_dir)
    if not bundle_dir.is_dir():
        raise FileNotFoundError(f"no bundle for {name!r} at {bundle_dir}: run its study session first")
    return getattr(importlib.import_module(module), func)(bundle_dir)
