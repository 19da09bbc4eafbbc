"""How long a report takes to render from its bundle: ``python -m reports.bench NAME BUNDLE_DIR [--repeat N]``.

Prints, per repeat, the CPU and wall time of the renderer (reading the bundle, building the figures and
tables), of drawing and embedding the figures (:attr:`reports.common.pdf.Report.timings`) and of writing the PDF,
with the machine's load average; the PDF goes to a temporary directory.  A speed target is checked here, by a
person, never by a timed assertion in a test (the machine is shared).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Render ``NAME`` from ``BUNDLE_DIR`` ``--repeat`` times and print the times; exit 2 on bad input."""
    ap = argparse.ArgumentParser(prog="python -m reports.bench", description=__doc__.splitlines()[0])
    ap.add_argument("name", help="report name (reproduce_paper, lmi_study, mpc_study, robustness, traction_study)")
    ap.add_argument("bundle", type=Path, help="the bundle directory the report renders from")
    ap.add_argument("--repeat", type=int, default=1, help="renders to time (default 1)")
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import reports

    try:
        reports.renderer_for(args.name)
    except KeyError as exc:
        print(f"reports.bench: {exc.args[0]}", file=sys.stderr)
        return 2
    if not args.bundle.is_dir() or args.repeat < 1:
        print(f"reports.bench: need an existing bundle directory and --repeat >= 1, got {args.bundle} and "
              f"{args.repeat}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):
            c0, w0 = time.process_time(), time.perf_counter()
            rep = reports.render(args.name, args.bundle)
            c1, w1 = time.process_time(), time.perf_counter()
            pdf = rep.write(Path(tmp) / f"{args.name}.pdf")
            c2, w2 = time.process_time(), time.perf_counter()
            t = rep.timings
            print(f"{args.name} #{i + 1}: CPU {c2 - c0:.2f} s (renderer {c1 - c0:.2f} s, of which figures "
                  f"{t['figures_cpu_s']:.2f} s; PDF {c2 - c1:.2f} s); wall {w2 - w0:.2f} s (PDF {w2 - w1:.2f} s); "
                  f"{pdf.stat().st_size / 1e6:.2f} MB; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
