"""``nox -s report -- NAME``: rebuild a report's PDF from its saved bundle, without simulating.

``python -m study.render NAME [--out DIR]`` reads ``DIR/NAME/`` (default
``reports/out``), renders ``NAME.pdf`` from those files alone
(:func:`reports.render`) and publishes bundle and PDF together as a new
version (:func:`study.io.publishing`), so a failed render leaves the old
one in place.
"""

from __future__ import annotations

import argparse
import logging
import os
import shutil
import sys
import time
from pathlib import Path

from reports import RENDERERS
from study.io import OutputError, check_output_dir, published_version, publishing, render_pdf

__all__ = ["main", "copy_bundle"]

log = logging.getLogger("study.render")

DEFAULT_OUT = Path(__file__).resolve().parents[1] / "reports" / "out"


def copy_bundle(src: Path, dst: Path, skip: str) -> None:
    """Hard-link (or copy) every file of ``src`` except ``skip`` into ``dst``."""
    for path in src.rglob("*"):
        rel = path.relative_to(src)
        if rel.as_posix() == skip:
            continue
        target = dst / rel
        if path.is_dir():
            target.mkdir(parents=True, exist_ok=True)
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.link(path, target)
        except OSError:
            shutil.copy2(path, target)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="report", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("name", choices=sorted(RENDERERS), help="which report")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output directory (default: reports/out)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    start = time.perf_counter()
    try:
        out = check_output_dir(args.out)
        src = published_version(out, args.name)
        if src is None:
            log.error("no saved bundle %s: run `nox -s %s` first", out / args.name, args.name)
            return 2
        with publishing(out, args.name) as staging:
            copy_bundle(src, staging, skip=f"{args.name}.pdf")
            render_pdf(args.name, staging)
    except OutputError as exc:
        log.error("%s", exc)
        return 1
    log.info("rebuilt %s from %s in %.1f s", out / f"{args.name}.pdf", out / args.name, time.perf_counter() - start)
    return 0


if __name__ == "__main__":
    sys.exit(main())
