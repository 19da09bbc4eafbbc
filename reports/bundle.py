"""Reading a bundle: the only way reports get their data.

The writer is :mod:`study.io`; the format is plain files: ``*.json`` records
(strict JSON) and ``*.npz`` series whose keys are ``"run|channel"`` (or plain
channel names for a single run) next to a JSON ``metadata`` block.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["read_json", "read_series", "read_arrays"]


def read_json(bundle_dir: str | Path, filename: str) -> Any:
    """The JSON file ``filename`` of the bundle; a missing file names the bundle and the file."""
    path = Path(bundle_dir) / filename
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"bundle {bundle_dir} has no {filename}: was it written by this version?") from None


def read_arrays(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Every array of an NPZ file by key, and its metadata block (``{}`` if it has none)."""
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k != "metadata"}
        meta = json.loads(str(z["metadata"])) if "metadata" in z.files else {}
    return arrays, meta


def read_series(path: str | Path) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, Any]]:
    """``({run: {channel: array}}, metadata)`` from an NPZ written by :func:`study.io.write_series`."""
    arrays, meta = read_arrays(path)
    series: dict[str, dict[str, np.ndarray]] = {}
    for key, arr in arrays.items():
        run, _, channel = key.partition("|")
        series.setdefault(run, {})[channel] = arr
    return series, meta
