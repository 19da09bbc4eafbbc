"""Benchmark of the campaign engine (issue 10): prints figures, asserts nothing.

``python -m study.bench_campaign [--runs N] [--big N]`` measures, on 10 s runs
at 1 kHz of the linear controllers through twr.simulate's compiled loop:

1. cluster start time (a LocalCluster of 2 single-threaded workers);
2. a bare loop in one process (:func:`study.robustness.runs.run_batch` on
   every run, no Dask) against the same runs on a 1-worker cluster: the
   engine's overhead;
3. the same runs on 2 workers: sustained throughput and the 1 -> 2 speed-up;
5. a campaign of ``--big`` (default 10,000) runs of the four linear
   controllers on the three surfaces, end to end.

Throughput runs (2-3) are the reaction-wheel LQR on no-slip ground, where no
run falls, so every run is a full 10 s (the campaign mix is cheaper: falls end
early).  Every figure is printed with the load average at the time; the
machine may be shared, so repeat (``--repeat``) and read the spread.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from dataclasses import replace

from study.campaign import Engine, make_batches
from study.robustness.campaign import CampaignSettings, build_specs, run_campaign
from study.robustness.runs import LQR_CONTROLLERS, RunSpec, run_batch

__all__ = ["main"]


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load {one:.2f} {five:.2f} {fifteen:.2f} on {os.cpu_count() or 0} cores"


def _specs(n: int) -> list[RunSpec]:
    s = CampaignSettings(runs=n, nmpc_runs=0, duration_s=10.0, controllers=("reaction_wheel",), surfaces=("no_slip",))
    return build_specs(s)


def _on_engine(engine: Engine, specs: list[RunSpec], batch_size: int) -> float:
    batches = make_batches(specs, key=lambda s: s.group, batch_size=batch_size)
    start = time.perf_counter()
    engine.map_batches(run_batch, specs, batches, name="bench")
    return time.perf_counter() - start


def _noop(batch: list[int]) -> list[int]:
    return batch


def _spread(xs: list[float]) -> str:
    if len(xs) == 1:
        return f"{xs[0]:.2f}"
    return f"{statistics.median(xs):.2f} (min {min(xs):.2f}, max {max(xs):.2f}, n={len(xs)})"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m study.bench_campaign", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--runs", type=int, default=400, help="runs per throughput measurement")
    ap.add_argument("--big", type=int, default=10_000, help="runs of the end-to-end campaign (0: skip)")
    ap.add_argument("--repeat", type=int, default=3, help="repetitions of each throughput figure")
    ap.add_argument("--batch", type=int, default=100, help="runs per Dask task")
    args = ap.parse_args(argv)
    specs = _specs(args.runs)
    print(
        f"campaign benchmark: {args.runs} runs of 10 s at 1 kHz (reaction-wheel LQR, no-slip), "
        f"{args.batch} runs per task; {_load()}"
    )

    # 1. bare loop in this process (after compiling / loading the loop once)
    run_batch(specs[:2])
    bare, cpu_ms = [], []
    for _ in range(args.repeat):
        t, c = time.perf_counter(), time.process_time()
        run_batch(specs)
        bare.append(args.runs / (time.perf_counter() - t))
        cpu_ms.append((time.process_time() - c) / args.runs * 1e3)
    print(
        f"bare loop, one process: {_spread(bare)} runs/s wall, {_spread(cpu_ms)} ms CPU per run "
        f"(an idle core would give {1e3 / statistics.median(cpu_ms):.0f} runs/s); {_load()}"
    )

    # 2-3. engine with 1 and 2 workers
    rates: dict[int, list[float]] = {}
    for workers in (1, 2):
        t = time.perf_counter()
        with Engine(workers=workers, progress=False) as engine:
            start_s = time.perf_counter() - t
            print(f"cluster start ({workers} worker{'s' if workers > 1 else ''}): {start_s:.2f} s; {_load()}")
            _on_engine(engine, specs[: 4 * workers], batch_size=2)  # warm-up: every worker loads the compiled loop
            rates[workers] = []
            for _ in range(args.repeat):
                rates[workers].append(args.runs / _on_engine(engine, specs, args.batch))
            print(f"engine, {workers} worker{'s' if workers > 1 else ''}: {_spread(rates[workers])} runs/s; {_load()}")
            if workers == 2:
                n_tasks = 200
                t = time.perf_counter()
                engine.map_batches(_noop, list(range(n_tasks)), [[i] for i in range(n_tasks)], name="noop")
                per_task = (time.perf_counter() - t) / n_tasks * workers * 1e3
                task_ms = args.batch * statistics.median(cpu_ms)
                print(
                    f"scheduling cost: {per_task:.1f} ms of worker time per task ({n_tasks} empty tasks on 2 workers) "
                    f"against {task_ms:.0f} ms of work in a task of {args.batch} runs: "
                    f"{100 * per_task / task_ms:.1f} % overhead; {_load()}"
                )
    overhead = 1.0 - statistics.median(rates[1]) / statistics.median(bare)
    speedup = statistics.median(rates[2]) / statistics.median(rates[1])
    print(f"overhead of the engine against the bare loop (1 worker): {100 * overhead:.1f} % (target < 10 %)")
    print(
        f"speed-up 1 -> 2 workers: {speedup:.2f}x (target >= 1.7x); "
        f"2 workers: {statistics.median(rates[2]):.1f} runs/s (target >= 100 runs/s); {_load()}"
    )

    # 5. the 10,000-run campaign of the linear controllers, end to end (cluster start included)
    if args.big:
        per_cell = -(-args.big // (len(LQR_CONTROLLERS) * 3))
        settings = replace(
            CampaignSettings(), runs=per_cell, nmpc_runs=0, controllers=LQR_CONTROLLERS, lqr_batch_runs=args.batch
        )
        t = time.perf_counter()
        with Engine(workers=2, progress=None) as engine:
            runs, _, stats = run_campaign(settings, engine)
        wall = time.perf_counter() - t
        print(
            f"campaign of {len(runs)} LQR runs (4 controllers x 3 surfaces x {per_cell} draws, 10 s each) on 2 "
            f"workers: {wall:.1f} s end to end, {stats['campaign_wall_s']:.1f} s mapping "
            f"({stats['runs_per_s']:.0f} runs/s, {stats['tasks']} tasks; target < 120 s); "
            f"{int(runs['fell'].sum())} falls; {_load()}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
