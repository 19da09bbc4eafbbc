"""Strict JSON and staged publication of outputs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from study.io import clean_json, staged_outputs, write_json


def test_clean_json_makes_strict_json(tmp_path):
    data = {"a": np.float64(1.5), "b": float("inf"), "c": [np.int64(3), float("nan")], "d": np.arange(2), "e": 1 + 2j}
    assert clean_json(data) == {"a": 1.5, "b": None, "c": [3, None], "d": [0, 1], "e": [1.0, 2.0]}
    write_json(tmp_path / "x.json", data)
    assert json.loads((tmp_path / "x.json").read_text())["b"] is None


def test_staged_outputs_publish_on_success(tmp_path):
    with staged_outputs(tmp_path, "rep") as st:
        (st / "rep.pdf").write_text("pdf")
        (st / "data.json").write_text("{}")
    assert (tmp_path / "rep.pdf").read_text() == "pdf"
    assert (tmp_path / "rep" / "data.json").exists() and not (tmp_path / "rep" / "rep.pdf").exists()
    assert not list(tmp_path.glob(".*"))


def test_staged_outputs_leave_previous_results_on_failure(tmp_path):
    (tmp_path / "rep").mkdir()
    (tmp_path / "rep" / "data.json").write_text("old")
    with pytest.raises(ValueError, match="boom"), staged_outputs(tmp_path, "rep") as st:
        (st / "data.json").write_text("new")
        raise ValueError("boom")
    assert (tmp_path / "rep" / "data.json").read_text() == "old"
    assert not (tmp_path / "rep.pdf").exists() and not list(tmp_path.glob(".*"))
