"""Strict JSON, NPZ series and publication of bundles that cannot corrupt each other."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import reports
import study.common.bundle as sio
from reports.common.bundle import read_json, read_series
from reports.common.pdf import Report
from study.common.bundle import (
    OutputError,
    check_name,
    check_output_dir,
    clean_json,
    publishing,
    write_json,
    write_series,
)
from study.report import session as render_cli

ROOT = Path(__file__).resolve().parents[1]


def render_toy(bundle_dir: Path) -> Report:
    """A renderer for the tests: one paragraph from the bundle's data.json."""
    rep = Report("toy")
    rep.paragraph(f"value {read_json(bundle_dir, 'data.json')['value']}")
    return rep


def _publish(out: Path, value: str, pdf: str | None = None) -> None:
    with publishing(out, "rep") as st:
        write_json(st / "data.json", {"value": value})
        if pdf is not None:
            (st / "rep.pdf").write_text(pdf)


def test_clean_json_makes_strict_json(tmp_path):
    data = {"a": np.float64(1.5), "b": float("inf"), "c": [np.int64(3), float("nan")], "d": np.arange(2), "e": 1 + 2j}
    assert clean_json(data) == {"a": 1.5, "b": None, "c": [3, None], "d": [0, 1], "e": [1.0, 2.0]}
    write_json(tmp_path / "x.json", data)
    assert json.loads((tmp_path / "x.json").read_text())["b"] is None


def test_series_round_trip(tmp_path):
    series = {"run_a": {"t": np.arange(3.0), "theta": np.array([1.0, 0.5, 0.0])}, "run_b": {"t": np.arange(2.0)}}
    write_series(tmp_path / "s.npz", series, {"seed": 7, "x": float("nan")})
    back, meta = read_series(tmp_path / "s.npz")
    assert meta == {"seed": 7, "x": None}
    assert set(back) == {"run_a", "run_b"}
    np.testing.assert_array_equal(back["run_a"]["theta"], series["run_a"]["theta"])
    with pytest.raises(ValueError, match="must not contain"):
        write_series(tmp_path / "bad.npz", {"a|b": {"t": np.zeros(1)}})


def test_publish_makes_data_and_pdf_one_version(tmp_path):
    _publish(tmp_path, "one", pdf="pdf one")
    assert (tmp_path / "rep").is_symlink() and (tmp_path / "rep.pdf").is_symlink()
    assert read_json(tmp_path / "rep", "data.json")["value"] == "one"
    assert (tmp_path / "rep.pdf").read_text() == "pdf one"
    _publish(tmp_path, "two", pdf="pdf two")
    assert read_json(tmp_path / "rep", "data.json")["value"] == "two"
    assert (tmp_path / "rep.pdf").read_text() == "pdf two"
    # the old version is gone: only the published one is kept
    assert [p.resolve() for p in (tmp_path / ".rep.versions").iterdir()] == [(tmp_path / "rep").resolve()]


def test_failure_in_the_block_publishes_nothing(tmp_path):
    _publish(tmp_path, "old", pdf="pdf old")
    with pytest.raises(ValueError, match="boom"), publishing(tmp_path, "rep") as st:
        write_json(st / "data.json", {"value": "new"})
        (st / "rep.pdf").write_text("pdf new")
        raise ValueError("boom")
    assert read_json(tmp_path / "rep", "data.json")["value"] == "old"
    assert (tmp_path / "rep.pdf").read_text() == "pdf old"
    assert len(list((tmp_path / ".rep.versions").iterdir())) == 1


@pytest.mark.parametrize("step", ["pdf_link", "data_link"])
def test_failure_at_each_publication_step_leaves_the_old_set(tmp_path, monkeypatch, step):
    """Publication is link-then-swap: a failure at either step leaves data and PDF of the old version together."""
    _publish(tmp_path, "old", pdf="pdf old")
    (tmp_path / "rep.pdf").unlink()  # so that the PDF link is (re)made by the next publication
    os.symlink("rep/rep.pdf", tmp_path / "rep.pdf")
    real = sio._replace_with_link

    def failing(target: str, link: Path) -> None:
        if (step == "pdf_link" and link.name == "rep.pdf") or (step == "data_link" and link.name == "rep"):
            raise OSError("disk full")
        real(target, link)

    monkeypatch.setattr(sio, "_replace_with_link", failing)
    monkeypatch.setattr(Path, "is_symlink", lambda self: False if self.name == "rep.pdf" else os.path.islink(self))
    with pytest.raises(OSError, match="disk full"):
        _publish(tmp_path, "new", pdf="pdf new")
    monkeypatch.undo()
    assert read_json(tmp_path / "rep", "data.json")["value"] == "old"
    assert (tmp_path / "rep.pdf").read_text() == "pdf old"
    assert not [p for p in tmp_path.iterdir() if ".link-" in p.name]


def test_older_plain_directory_layout_is_taken_over(tmp_path):
    (tmp_path / "rep").mkdir()
    (tmp_path / "rep" / "data.json").write_text('{"value": "legacy"}')
    (tmp_path / "rep.pdf").write_text("legacy pdf")
    _publish(tmp_path, "new", pdf="pdf new")
    assert read_json(tmp_path / "rep", "data.json")["value"] == "new"
    assert (tmp_path / "rep.pdf").read_text() == "pdf new"


def test_leftovers_of_a_killed_run_are_removed(tmp_path):
    _publish(tmp_path, "one")
    stale = tmp_path / ".rep.versions" / "20200101T000000-1-dead"
    stale.mkdir()
    (stale / "data.json").write_text("{}")
    _publish(tmp_path, "two")
    assert not stale.exists()


def test_second_concurrent_run_is_refused_and_first_output_intact(tmp_path):
    """Two processes publish into one place: the second stops at once; the first publishes untouched."""
    script = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(ROOT)!r})
        from study.common.bundle import publishing, write_json
        with publishing({str(tmp_path)!r}, "rep") as st:
            write_json(st / "data.json", {{"value": "first"}})
            (st / "rep.pdf").write_text("first pdf")
            open({str(tmp_path / "started")!r}, "w").close()
            time.sleep(3)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script])
    try:
        deadline = time.monotonic() + 60
        while not (tmp_path / "started").exists():
            assert proc.poll() is None and time.monotonic() < deadline, "first run did not start"
            time.sleep(0.05)
        t0 = time.monotonic()
        with pytest.raises(OutputError, match="another run"), publishing(tmp_path, "rep") as st:
            write_json(st / "data.json", {"value": "second"})
        assert time.monotonic() - t0 < 1.0  # refused at once, not after waiting
    finally:
        assert proc.wait(timeout=60) == 0
    assert read_json(tmp_path / "rep", "data.json")["value"] == "first"
    assert (tmp_path / "rep.pdf").read_text() == "first pdf"


def test_output_checks_before_computing(tmp_path):
    f = tmp_path / "a_file"
    f.write_text("x")
    with pytest.raises(OutputError, match="not a directory"):
        check_output_dir(f)
    with pytest.raises(OutputError, match="cannot create"):
        check_output_dir(f / "sub")
    assert check_output_dir(tmp_path / "new" / "dir").is_dir()
    for bad in ("a/b", "../x", "", ".hidden", "x" * 65, "a b"):
        with pytest.raises(OutputError, match="safe identifier"):
            check_name(bad)
    assert check_name("study_my-robot_2") == "study_my-robot_2"


def test_render_cli_rebuilds_pdf_from_the_saved_bundle(tmp_path, monkeypatch):
    monkeypatch.setitem(reports.RENDERERS, "rep", "test_io:render_toy")
    assert render_cli.main(["rep", "--out", str(tmp_path)]) == 2  # nothing saved yet
    _publish(tmp_path, "saved", pdf="not a real pdf")
    assert render_cli.main(["rep", "--out", str(tmp_path)]) == 0
    pdf = (tmp_path / "rep.pdf").read_bytes()
    assert pdf.startswith(b"%PDF")
    assert read_json(tmp_path / "rep", "data.json")["value"] == "saved"


def test_render_cli_refuses_while_a_run_writes(tmp_path, monkeypatch):
    monkeypatch.setitem(reports.RENDERERS, "rep", "test_io:render_toy")
    _publish(tmp_path, "saved", pdf="old")
    with pytest.raises(KeyboardInterrupt), publishing(tmp_path, "rep"):
        assert render_cli.main(["rep", "--out", str(tmp_path)]) == 3  # locked
        assert (tmp_path / "rep.pdf").read_text() == "old"
        raise KeyboardInterrupt  # the holder is interrupted: nothing of it is published
    assert (tmp_path / "rep.pdf").read_text() == "old"


def test_interrupt_right_after_the_swap_keeps_the_new_bundle(tmp_path, monkeypatch):
    _publish(tmp_path, "old", pdf="pdf old")
    real = sio._publish

    def publish_then_interrupt(out, name, version):
        real(out, name, version)
        raise KeyboardInterrupt

    monkeypatch.setattr(sio, "_publish", publish_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        _publish(tmp_path, "new", pdf="pdf new")
    assert read_json(tmp_path / "rep", "data.json")["value"] == "new"
    assert (tmp_path / "rep.pdf").read_text() == "pdf new"


def test_an_interrupted_adoption_of_the_old_layout_loses_nothing(tmp_path):
    """Killed between moving the old directory and linking it: the next run relinks it, and never prunes it."""
    legacy = tmp_path / ".rep.versions" / "legacy-0000"
    legacy.mkdir(parents=True)
    (legacy / "data.json").write_text('{"value": "legacy"}')
    with pytest.raises(ValueError, match="boom"), publishing(tmp_path, "rep"):
        raise ValueError("boom")
    assert read_json(tmp_path / "rep", "data.json")["value"] == "legacy"



def test_every_registered_renderer_exists():
    import importlib

    for name in reports.RENDERERS:
        module, func = reports.renderer_for(name).split(":")
        assert callable(getattr(importlib.import_module(module), func)), name
    assert reports.renderer_for("study_my_robot") == reports.RENDERERS["reproduce_paper"]
    with pytest.raises(KeyError, match="no renderer"):
        reports.renderer_for("nonsense")
