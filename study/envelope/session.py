"""``nox -s envelope``: which actuators reproduce the paper's Sec. 4 outcomes and orderings (issue 20, item 5).

The bundle (``reports/out/envelope/``):

- ``envelope.json``: the envelope (:func:`study.common.envelope.compute_envelope`) on
  :data:`~study.envelope.grids.FINE_GRID` (``--quick``: :data:`~study.envelope.grids.QUICK_GRID`): one record per
  grid point and per named reading, the summary, ``main_reading_inside``, the choices; and the re-tuning check
  (:mod:`study.envelope.retune`; not with ``--quick``);
- ``session.json`` and ``session.log``: wall clock, machine, provenance (:mod:`study.common.session`).

The reproduction report (``nox -s reproduce_paper``) draws this envelope's map instead of its own coarse one when
``envelope/`` is published next to its bundle.
"""

from __future__ import annotations

from typing import Any

from study.common.bundle import write_json
from study.common.envelope import compute_envelope
from study.common.session import Context, Session, run
from study.envelope.grids import FINE_GRID, QUICK_GRID
from study.envelope.retune import retuning_check
from twr.interpretation import MAIN

__all__ = ["EnvelopeSession", "main"]


class EnvelopeSession(Session):
    """The actuator envelope on the fine grid and the re-tuning check."""

    name = "envelope"
    title = ("The actuator envelope: the drive torque, no-load speed, gear friction and RW torque under which the "
             "paper's LQRs reproduce Figs. 5-9")
    uses_engine = True
    quick_help = "the reproduction session's coarse grid and no re-tuning check (CI)"

    def compute(self, ctx: Context) -> dict[str, Any]:
        grid = QUICK_GRID if ctx.quick else FINE_GRID
        engine = ctx.engine()
        with ctx.phase("the envelope grid", unit="point"):
            env = compute_envelope(grid, engine, base=MAIN, main_reading=MAIN)
        self.details["grid_points"] = len(grid)
        self.details["runs"] = env["n_runs"]
        self.details["contact_runs"] = env["n_contact_runs"]
        self.details["cpu_s_of_the_runs"] = env.pop("cpu_s")  # a measurement: session.json, not envelope.json
        retune = None
        if not ctx.quick:
            with ctx.phase("re-tuning check", unit="point"):
                retune = retuning_check(env, engine, base=MAIN)
        return {**env, "quick": ctx.quick, "retuning_check": retune}

    def write(self, ctx: Context, results: dict[str, Any]) -> None:
        write_json(ctx.bundle / "envelope.json", results)

    def settings(self, args: Any, results: dict[str, Any]) -> dict[str, Any]:
        return {"base": results["base"], "weights_from": results["weights_from"], "grid": results["grid"]}

    def summary(self, results: dict[str, Any]) -> list[str]:
        s = results["summary"]
        lines = [f"{s['n_inside']} of {s['n_points']} actuator points reproduce the outcomes of Figs. 5-9 with valid "
                 f"runs ({s['n_inside_orderings_matched']} also the orderings)",
                 f"main reading {results['main_reading']}: {'inside' if results['main_reading_inside'] else 'outside'}"]
        rc = results.get("retuning_check")
        if rc is not None:
            lines.append(f"re-tuning changed the verdict at {rc['n_changed']} of {len(rc['points'])} points")
        return lines


def main(argv: list[str] | None = None) -> int:
    """``python -m study.envelope [--quick] [--out DIR] ...``; returns the exit code."""
    return run(EnvelopeSession(), argv)
