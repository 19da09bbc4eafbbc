"""Report building: each report is a function of a saved bundle directory alone.

A *bundle* is what a study session writes (``reports/out/NAME/``): JSON
records, NPZ time series, metadata and provenance.  A renderer reads those
files (through :mod:`reports.common.bundle`) and returns a :class:`reports.common.pdf.Report`;
it imports nothing from :mod:`study`, so every PDF can be rebuilt from saved
files (``nox -s report -- NAME``).
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    from reports.common.pdf import Report

__all__ = ["RENDERERS", "PREFIXES", "renderer_for", "render"]

RENDERERS: dict[str, str] = {
    "reproduce_paper": "reports.reproduce_paper.report:render",
    "mpc_study": "reports.mpc_study:render",
    "lmi_study": "reports.lmi_study:render",
    "robustness": "reports.robustness:render",
    "traction_study": "reports.traction_study:render",
    "envelope": "reports.envelope:render",
}
"""Report name -> ``"module:function"`` of its renderer ``render(bundle_dir) -> Report``."""


PREFIXES: dict[str, str] = {"study_": "reproduce_paper", "lmi_study_": "lmi_study"}
"""Bundles rendered by a registered report: ``study_NAME`` (a custom study file), ``lmi_study_X``."""


def renderer_for(name: str) -> str:
    """The ``"module:function"`` that renders the bundle ``name`` (a registered report or a prefixed variant)."""
    if name in RENDERERS:
        return RENDERERS[name]
    for prefix, report in PREFIXES.items():
        if name.startswith(prefix) and report in RENDERERS:
            return RENDERERS[report]
    raise KeyError(f"no renderer for {name!r}; known: {sorted(RENDERERS)} and {', '.join(p + '*' for p in PREFIXES)}")


def render(name: str, bundle_dir: Path) -> Report:
    """The report ``name`` rendered from the files in ``bundle_dir``."""
    module, func = renderer_for(name).split(":")
    bundle_dir = Path(bundle_dir)
    if not bundle_dir.is_dir():
        raise FileNotFoundError(f"no bundle for {name!r} at {bundle_dir}: run its study session first")
    return getattr(importlib.import_module(module), func)(bundle_dir)
