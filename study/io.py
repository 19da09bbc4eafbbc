"""Writing results: strict JSON and atomic publication of output files."""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["clean_json", "write_json", "staged_outputs"]


def clean_json(o: Any) -> Any:
    """A JSON-ready copy: NumPy scalars and arrays to Python, non-finite floats to ``None``, complex to ``[re, im]``."""
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        o = o.item()
    if isinstance(o, float):
        return o if np.isfinite(o) else None
    if isinstance(o, complex):
        return [clean_json(o.real), clean_json(o.imag)]
    if isinstance(o, np.ndarray):
        return clean_json(o.tolist())
    if isinstance(o, dict):
        return {k: clean_json(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [clean_json(v) for v in o]
    return o


def write_json(path: str | Path, data: Any) -> None:
    """Write strict JSON (no NaN or Infinity); unknown objects are written as their ``str``."""
    Path(path).write_text(json.dumps(clean_json(data), indent=2, allow_nan=False, default=str) + "\n")


@contextmanager
def staged_outputs(out_dir: str | Path, name: str) -> Iterator[Path]:
    """Stage a report and its data, then publish both by rename, or nothing at all.

    Yields a staging directory.  Whatever the block writes there becomes
    ``out_dir/name/``; a ``name.pdf`` inside it becomes ``out_dir/name.pdf``.
    If the block raises, the staging directory is removed and the previous
    outputs stay as they were.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    staging = out_dir / f".{name}.staging"
    old = out_dir / f".{name}.old"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    try:
        yield staging
        pdf_staged = staging / f"{name}.pdf"
        pdf_tmp = out_dir / f".{name}.pdf.tmp"
        if pdf_staged.exists():
            pdf_staged.replace(pdf_tmp)
        final = out_dir / name
        shutil.rmtree(old, ignore_errors=True)
        if final.exists():
            final.rename(old)
        staging.rename(final)
        if pdf_tmp.exists():
            pdf_tmp.replace(out_dir / f"{name}.pdf")
        shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        (out_dir / f".{name}.pdf.tmp").unlink(missing_ok=True)
        raise
