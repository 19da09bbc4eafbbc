"""Faults and bad input end cleanly: the exit codes of README's table, one line instead of a traceback, no orphaned
processes, no report drawn from part of its data."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from study.common.session import EXIT_BAD_INPUT, EXIT_INTERRUPTED, EXIT_OK

ROOT = Path(__file__).resolve().parents[1]
SMALL = ("[study]\nname = 'small'\ninterpretations = ['geared']\nextras = []\nsurfaces = ['no_slip', 'ice']\n"
         "duration_s = 1.0\n")
"""A study of six short runs that starts no cluster: its bundle is made in seconds."""


def _env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg")


def _descendants(pid: int) -> list[int]:
    parents: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                parents[int(d.name)] = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        kids = [c for c, pp in parents.items() if pp == p]
        out += kids
        todo += kids
    return out


def _alive(pids: list[int]) -> list[int]:
    alive = []
    for p in pids:
        try:
            state = (Path(f"/proc/{p}") / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.append(p)
    return alive


@pytest.fixture(scope="module")
def small_bundle(tmp_path_factory) -> Path:
    from study.reproduce_paper.session import main

    out = tmp_path_factory.mktemp("small")
    spec = out / "small.toml"
    spec.write_text(SMALL)
    assert main(["--quick", "--study", str(spec), "--out", str(out)]) == EXIT_OK
    return out


def _copy_bundle(src_out: Path, dst_out: Path) -> Path:
    """A published copy of the small bundle in ``dst_out`` (through the renderer's own publication)."""
    import shutil

    shutil.copytree((src_out / "study_small").resolve(), dst_out / "v", symlinks=False)
    (dst_out / "study_small").symlink_to("v")
    return dst_out / "study_small"


def test_render_refuses_a_bundle_that_lacks_a_run_and_publishes_nothing(small_bundle, tmp_path, capsys):
    from study.report.session import main

    bundle = _copy_bundle(small_bundle, tmp_path)
    victim = sorted((bundle / "runs").glob("*.npz"))[0]
    victim.unlink()
    before = (tmp_path / "study_small").resolve()
    assert main(["study_small", "--out", str(tmp_path)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert victim.name in err and "Traceback" not in err
    assert (tmp_path / "study_small").resolve() == before  # nothing published


@pytest.mark.parametrize("name", ["metrics.json", "curves.npz"])
def test_render_refuses_a_truncated_bundle_file(small_bundle, tmp_path, capsys, name):
    from study.report.session import main

    bundle = _copy_bundle(small_bundle, tmp_path)
    path = bundle / name
    data = path.read_bytes()
    path.unlink()  # a new file: the source bundle's hard links stay intact
    path.write_bytes(data[: len(data) // 2])
    assert main(["study_small", "--out", str(tmp_path)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert name in err and "Traceback" not in err and err.count("\n") == 1


def test_render_does_not_create_a_missing_output_directory(tmp_path, capsys):
    from study.report.session import main

    missing = tmp_path / "nowhere"
    assert main(["reproduce_paper", "--out", str(missing)]) == EXIT_BAD_INPUT
    assert not missing.exists()
    assert "does not exist" in capsys.readouterr().err


@pytest.mark.parametrize("module", ["reproduce_paper", "mpc_study", "lmi_study", "robustness", "traction_study"])
def test_every_session_refuses_an_output_path_that_is_a_file(module, tmp_path, capsys, monkeypatch):
    import importlib

    monkeypatch.setattr("study.common.session.publishing", lambda *a: pytest.fail("started before the checks"))
    mod = importlib.import_module(f"study.{module}.session")
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert mod.main(["--quick", "--out", str(blocker)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "not a directory" in err and err.count("\n") == 1


@pytest.mark.parametrize("address, match", [("nonsense", "not a Dask scheduler address"),
                                            ("tcp://127.0.0.1:1", "no Dask scheduler answers at tcp://127.0.0.1:1")])
def test_a_bad_scheduler_address_is_bad_input_named_within_seconds(address, match, tmp_path, capsys):
    from study.robustness.session import main

    t0 = time.perf_counter()
    assert main(["--quick", "--scheduler", address, "--out", str(tmp_path)]) == EXIT_BAD_INPUT
    assert time.perf_counter() - t0 < 12.0
    err = capsys.readouterr().err
    assert match in err and "Traceback" not in err
    assert not (tmp_path / "robustness").exists()


def _start_paper(out: Path) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "study.reproduce_paper", "--quick", "--out", str(out)],
                            env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    t0 = time.time()
    while time.time() - t0 < 90 and len(_descendants(proc.pid)) < 2:  # the cluster's worker processes
        time.sleep(0.3)
    time.sleep(3.0)  # into the runs
    return proc


@pytest.mark.slow
def test_a_killed_session_leaves_no_process_behind(tmp_path):
    proc = _start_paper(tmp_path)
    kids = _descendants(proc.pid)
    assert len(kids) >= 2, "the session started no worker processes"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(30)
    deadline = time.time() + 20
    while time.time() < deadline and _alive(kids):
        time.sleep(0.5)
    assert _alive(kids) == [], "processes outlived their session"
    assert not (tmp_path / "reproduce_paper").exists()


@pytest.mark.slow
def test_ctrl_c_ends_with_one_line_exit_130_and_nothing_published(tmp_path):
    proc = _start_paper(tmp_path)
    kids = _descendants(proc.pid)
    os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C reaches the whole process group
    rc = proc.wait(60)
    err = proc.stderr.read().decode()
    assert rc == EXIT_INTERRUPTED, err
    assert "Traceback" not in err and "Error" not in err, err
    assert err.strip().splitlines()[-1].startswith("reproduce_paper: interrupted; nothing published")
    deadline = time.time() + 20
    while time.time() < deadline and _alive(kids):
        time.sleep(0.5)
    assert _alive(kids) == []
    assert not (tmp_path / "reproduce_paper").exists()
