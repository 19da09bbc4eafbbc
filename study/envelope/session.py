"""``nox -s envelope``: which actuators reproduce the paper's Sec. 4 outcomes and orderings (issue 20, item 5).

The bundle (``reports/out/envelope/``):

- ``envelope.json``: the envelope (:func:`study.common.envelope.compute_envelope`) on
  :data:`~study.envelope.grids.FINE_GRID` (``--quick``: :data:`~study.envelope.grids.QUICK_GRID`): one record per
  grid point and per named reading, the summary, ``main_reading_inside``, the choices; and the re-tuning check
  (:mod:`study.envelope.retune`; not with ``--quick``);
- ``frontier.json``: the recoverability frontier on the fine map (:mod:`study.envelope.frontier`; the records of
  :func:`study.common.frontier.compute_frontier`, the format of the reproduction's ``frontier.json``), and
  ``frontier_study.json``: its grid, main reading, the named readings' places, the cross-checks' disagreements;
- ``session.json`` and ``session.log``: wall clock, machine, provenance (:mod:`study.common.session`).

The reproduction report (``nox -s reproduce_paper``) draws this envelope's map instead of its own coarse one when
``envelope/`` is published next to its bundle.
"""

from __future__ import annotations

from typing import Any

from study.common.bundle import write_json
from study.common.envelope import compute_envelope
from study.common.frontier import compute_frontier
from study.common.session import Context, Session, run
from study.envelope.frontier import frontier_plan, frontier_summary
from study.envelope.grids import FINE_GRID, QUICK_GRID
from study.envelope.retune import retuning_check
from twr.interpretation import MAIN

__all__ = ["EnvelopeSession", "main"]


class EnvelopeSession(Session):
    """The actuator envelope on the fine grid, the re-tuning check and the fine recoverability frontier."""

    name = "envelope"
    title = ("The actuator envelope: the drive torque, no-load speed, gear friction and RW torque under which the "
             "paper's LQRs reproduce Figs. 5-9")
    uses_engine = True
    quick_help = "the reproduction session's coarse grids and no re-tuning check (CI)"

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
        plan = frontier_plan(ctx.quick)
        with ctx.phase("recoverability frontier", unit="task"):
            # one task per batch: a few tasks of unequal cost, slowest first
            frontier = compute_frontier(map_fn=lambda fn, items: engine.map(fn, items, batches_per_worker=64,
                                                                            name="frontier"), **plan)
        return {"envelope": {**env, "quick": ctx.quick, "retuning_check": retune}, "frontier": frontier,
                "frontier_study": frontier_summary(frontier, plan, ctx.quick)}

    def write(self, ctx: Context, results: dict[str, Any]) -> None:
        write_json(ctx.bundle / "envelope.json", results["envelope"])
        write_json(ctx.bundle / "frontier.json", results["frontier"])
        write_json(ctx.bundle / "frontier_study.json", results["frontier_study"])

    def settings(self, args: Any, results: dict[str, Any]) -> dict[str, Any]:
        env = results["envelope"]
        return {"base": env["base"], "weights_from": env["weights_from"], "grid": env["grid"],
                "frontier_grid": results["frontier_study"]["grid"]}

    def summary(self, results: dict[str, Any]) -> list[str]:
        fr, env = results["frontier_study"], results["envelope"]
        s = env["summary"]
        lines = [f"{s['n_inside']} of {s['n_points']} actuator points reproduce the outcomes of Figs. 5-9 with valid "
                 f"runs ({s['n_inside_orderings_matched']} also the orderings)",
                 f"main reading {env['main_reading']}: {'inside' if env['main_reading_inside'] else 'outside'}"]
        rc = env.get("retuning_check")
        if rc is not None:
            lines.append(f"re-tuning changed the verdict at {rc['n_changed']} of {len(rc['points'])} points")
        lines.append(f"recoverability frontier on {fr['grid']['n_points']} actuator points per surface "
                     f"({fr['n_records']} records, {len(fr['disagreements'])} cross-checks off by > 5 %)")
        return lines


def main(argv: list[str] | None = None) -> int:
    """``python -m study.envelope [--quick] [--out DIR] ...``; returns the exit code."""
    return run(EnvelopeSession(), argv)
