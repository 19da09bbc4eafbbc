"""The Dask campaign engine: results independent of workers, scheduler and worker deaths (issue 10).

Small campaigns of real robot runs (1 s, 1 kHz) so that each test stays within
seconds; clusters are local (127.0.0.1), started and stopped by the tests.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import cloudpickle
import pandas as pd
import pytest

from study.campaign import Engine, make_batches
from study.robustness.campaign import CampaignSettings, build_specs, run_campaign
from study.robustness.runs import run_batch

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = CampaignSettings(
    runs=4,
    nmpc_runs=1,
    duration_s=1.0,
    controllers=("baseline", "reaction_wheel", "nmpc_rti[est]"),
    lqr_batch_runs=2,
    nmpc_batch_runs=1,
)
"""12 LQR tasks of 2 runs and 3 tasks of one run of the NMPC behind the delay/offset estimator (a cached wrapper with
state: it must be reset by every run for the records to be the same on any worker)."""


def _records(records: list[dict]) -> pd.DataFrame:
    """The run table without the wall-clock columns (``timing_*``, as run_campaign leaves them out)."""
    df = pd.DataFrame.from_records(records)
    return df.drop(columns=[c for c in df.columns if c.startswith("timing_")]).sort_values("run_id").reset_index(
        drop=True
    )

cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers need not import this test module


@pytest.fixture(scope="module")
def reference() -> pd.DataFrame:
    """The campaign computed serially in this process, without Dask."""
    return _records(run_batch(build_specs(SETTINGS)))


def test_make_batches_keeps_groups_together_and_covers_every_item():
    items = ["a", "b", "a", "c", "a", "b", "a"]
    batches = make_batches(items, key=lambda x: x, batch_size=2)
    assert sorted(i for b in batches for i in b) == list(range(len(items)))
    assert all(len({items[i] for i in b}) == 1 and len(b) <= 2 for b in batches)
    assert make_batches(items, key=lambda x: x, batch_size=2) == batches  # deterministic
    with pytest.raises(ValueError, match="batch_size"):
        make_batches(items, key=lambda x: x, batch_size=0)


@pytest.mark.parametrize("workers", [1, 2])
@pytest.mark.slow
def test_same_results_for_one_and_two_workers(workers, reference):
    with Engine(workers=workers, progress=False) as engine:
        assert engine.info.workers == workers
        runs, _, stats = run_campaign(SETTINGS, engine)
    assert stats["tasks"] == 15
    assert set(runs["controller"]) == {"baseline", "reaction_wheel", "nmpc_rti[est]"}
    pd.testing.assert_frame_equal(runs, reference)


def _wait_for(path: Path, timeout: float) -> None:
    end = time.monotonic() + timeout
    while not path.exists():
        if time.monotonic() > end:
            raise TimeoutError(f"{path} did not appear within {timeout} s")
        time.sleep(0.1)


@pytest.mark.slow
def test_same_results_on_a_separately_started_scheduler(tmp_path, reference):
    """`dask scheduler` and `dask worker` as subprocesses on 127.0.0.1; the campaign connects by address.

    The workers are started with the campaign's worker configuration as README says (``DASK_CONFIG``), and have
    its settings."""
    from study.campaign import WORKER_CONFIG_FILE

    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    env.pop("MALLOC_TRIM_THRESHOLD_", None)
    worker_env = dict(env, DASK_CONFIG=str(WORKER_CONFIG_FILE))
    sched_file = tmp_path / "scheduler.json"
    procs: list[subprocess.Popen] = []
    try:
        procs.append(
            subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "distributed.cli.dask_scheduler",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    "0",
                    "--no-dashboard",
                    "--scheduler-file",
                    str(sched_file),
                ],
                env=env,
                cwd=tmp_path,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        _wait_for(sched_file, 60)
        procs.append(
            subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "distributed.cli.dask_worker",
                    "--scheduler-file",
                    str(sched_file),
                    "--nworkers",
                    "2",
                    "--nthreads",
                    "1",
                    "--host",
                    "127.0.0.1",
                    "--no-dashboard",
                ],
                env=worker_env,
                cwd=tmp_path,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        )
        import json

        address = json.loads(sched_file.read_text())["address"]
        with Engine(scheduler=address, progress=False) as engine:
            engine.client.wait_for_workers(2, timeout=60)
            assert not engine.info.local
            assert all(v == (None, False) for v in engine.client.run(_worker_settings).values())
            runs, _, _ = run_campaign(SETTINGS, engine)
        pd.testing.assert_frame_equal(runs, reference)
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in reversed(procs):
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)


class _Slow:
    """The campaign's batch function, slowed down so that a worker can be killed while it holds tasks."""

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds

    def __call__(self, batch):
        time.sleep(self.seconds)
        return run_batch(batch)


@pytest.mark.slow
def test_a_killed_worker_changes_nothing(reference):
    specs = build_specs(SETTINGS)
    batches = make_batches(specs, key=lambda s: s.group, batch_size=2)
    with Engine(workers=2, progress=False) as engine:
        pids = engine.client.run(os.getpid)
        victim = sorted(pids.values())[0]
        killed = threading.Event()

        def kill() -> None:
            os.kill(victim, signal.SIGKILL)
            killed.set()

        timer = threading.Timer(1.0, kill)  # 15 tasks of >= 0.4 s on 2 workers: the campaign is mid-way
        start = time.perf_counter()
        timer.start()
        try:
            records = engine.map_batches(_Slow(0.4), specs, batches, name="killed")
        finally:
            timer.cancel()
        wall = time.perf_counter() - start
        assert killed.is_set() and wall > 1.0, "the worker was not killed during the campaign"
        assert victim not in engine.client.run(os.getpid).values()
    pd.testing.assert_frame_equal(_records(records), reference)


def _worker_settings() -> tuple[str | None, bool]:
    import dask

    return os.environ.get("MALLOC_TRIM_THRESHOLD_"), bool(dask.config.get("distributed.worker.profile.enabled"))


def test_map_hook_is_an_ordered_map_and_workers_have_the_engine_settings(monkeypatch):
    """The ordered map, and the local workers' settings: no malloc trim threshold (which would switch glibc's
    dynamic mmap threshold off), no statistical profiler (study.campaign.engine's docstring says why)."""
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    with Engine(workers=2, progress=False) as engine:
        assert engine(abs, range(-7, 5)) == [abs(x) for x in range(-7, 5)]
        assert engine.map(str, []) == []
        settings = engine.client.run(_worker_settings)
    assert len(settings) == 2
    assert all(s == (None, False) for s in settings.values()), settings
    assert "MALLOC_TRIM_THRESHOLD_" not in os.environ  # the nanny sets its pre-spawn variables in this process too


@pytest.mark.slow
def test_weight_search_through_the_engine_gives_the_serial_result():
    """differential_evolution evaluating its generations on 2 Dask workers = the same search with the built-in map."""
    from twr.interpretation import resolve
    from twr.simulate import SimConfig
    from twr.tuning import TuningProblem, tune

    p = resolve("geared")
    prob = TuningProblem(
        "low_friction", ("ice",), sim=SimConfig(duration_s=1.0), maxiter=2, popsize=3, seed=11, updating="deferred"
    )
    serial = tune(p, prob, map=map)
    with Engine(workers=2, progress=False) as engine:
        parallel = tune(p, prob, map=engine)
    assert parallel.weights == serial.weights and parallel.cost == serial.cost
    assert parallel.evaluations == serial.evaluations
    with pytest.raises(ValueError, match="deferred"):
        tune(p, TuningProblem("baseline", ("no_slip",), maxiter=1, popsize=2, updating="immediate"), map=map)


def test_progress_bar_is_off_in_ci_and_off_a_terminal(monkeypatch):
    from study.common.progress import progress_enabled

    monkeypatch.setenv("CI", "true")
    assert progress_enabled() is False
    monkeypatch.delenv("CI")
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False)
    assert progress_enabled() is False
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert progress_enabled() is True
    assert progress_enabled(False) is False
