"""Study descriptions: what to run, as a validated dataclass or a TOML file.

A study file looks like ``study/studies/paper.toml``::

    [study]
    name = "paper"
    configurations = ["geared", "literal", "geared_lossless"]
    main_configuration = "geared"
    controllers = ["baseline", "low_friction", "reaction_wheel"]
    extras = ["robust"]  # beyond the paper: the LMI robust design (empty list: none)
    surfaces = ["no_slip", "ice", "frictionless"]
    initial_tilt_deg = 10.0
    duration_s = 10.0
    control_rate_hz = 1000.0

    [robot]          # optional: overrides of Table 1 (RobotParams fields)
    m_P = 43.0

Every key is checked: an unknown key, a wrong type, an unknown surface,
controller or configuration, or an invalid robot parameter raises
:class:`StudyError` naming the problem, before anything is run or written.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from study.extras import EXTRA_CONTROLLERS
from twr.interpretation import INTERPRETATIONS
from twr.lqr import CONTROLLERS
from twr.params import ParameterError, RobotParams
from twr.surfaces import SURFACES

__all__ = ["StudySpec", "StudyError", "load_study", "PAPER_STUDY"]


class StudyError(ValueError):
    """A malformed study description."""


@dataclass(frozen=True)
class StudySpec:
    """A study: configurations x controllers x surfaces from one initial tilt."""

    name: str = "paper"
    configurations: tuple[str, ...] = ("geared", "literal", "geared_lossless")
    main_configuration: str = "geared"
    controllers: tuple[str, ...] = ("baseline", "low_friction", "reaction_wheel")
    extras: tuple[str, ...] = ("robust",)
    surfaces: tuple[str, ...] = ("no_slip", "ice", "frictionless")
    initial_tilt_deg: float = 10.0
    duration_s: float = 10.0
    control_rate_hz: float = 1000.0
    robot: RobotParams = field(default_factory=RobotParams)

    def __post_init__(self) -> None:
        _check_names("configurations", self.configurations, INTERPRETATIONS)
        _check_names("controllers", self.controllers, CONTROLLERS)
        if self.extras:
            _check_names("extras", self.extras, EXTRA_CONTROLLERS)
        _check_names("surfaces", self.surfaces, SURFACES)
        if self.main_configuration not in self.configurations:
            raise StudyError(
                f"study.main_configuration {self.main_configuration!r} is not one of study.configurations {list(self.configurations)}"
            )
        for key in ("initial_tilt_deg", "duration_s", "control_rate_hz"):
            v = getattr(self, key)
            if not math.isfinite(v):
                raise StudyError(f"study.{key} must be finite, got {v!r}")
        if not 0 < abs(self.initial_tilt_deg) < 45:
            raise StudyError(f"study.initial_tilt_deg must be non-zero and within +-45 deg, got {self.initial_tilt_deg!r}")
        if self.duration_s <= 0 or self.control_rate_hz <= 0:
            raise StudyError("study.duration_s and study.control_rate_hz must be > 0")


def _check_names(key: str, values: tuple[str, ...], known: dict[str, Any]) -> None:
    if not values:
        raise StudyError(f"study.{key} must not be empty")
    for v in values:
        if v not in known:
            raise StudyError(f"unknown entry {v!r} in study.{key}; known: {sorted(known)}")
    if len(set(values)) != len(values):
        raise StudyError(f"study.{key} has duplicates: {list(values)}")


_STUDY_TYPES: dict[str, type | tuple[type, ...]] = {
    "name": str,
    "configurations": list,
    "main_configuration": str,
    "controllers": list,
    "extras": list,
    "surfaces": list,
    "initial_tilt_deg": (int, float),
    "duration_s": (int, float),
    "control_rate_hz": (int, float),
}


def load_study(path: str | Path) -> StudySpec:
    """Read and validate a study TOML file."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise StudyError(f"study file not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{path}: malformed TOML: {exc}") from None
    unknown = set(raw) - {"study", "robot"}
    if unknown:
        raise StudyError(f"{path}: unknown section(s) {sorted(unknown)}; allowed: ['robot', 'study']")
    if "study" not in raw:
        raise StudyError(f"{path}: missing [study] section")
    study = raw["study"]
    kwargs: dict[str, Any] = {}
    for key, value in study.items():
        if key not in _STUDY_TYPES:
            raise StudyError(f"{path}: unknown key study.{key}; allowed: {sorted(_STUDY_TYPES)}")
        expected = _STUDY_TYPES[key]
        if isinstance(value, bool) or not isinstance(value, expected):
            raise StudyError(f"{path}: study.{key} has the wrong type ({type(value).__name__})")
        if expected is list:
            if not all(isinstance(v, str) for v in value):
                raise StudyError(f"{path}: study.{key} must be a list of strings")
            value = tuple(value)
        elif expected == (int, float):
            value = float(value)
        kwargs[key] = value
    robot_fields = {f.name for f in dataclasses.fields(RobotParams)}
    robot = raw.get("robot", {})
    for key, value in robot.items():
        if key not in robot_fields:
            raise StudyError(f"{path}: unknown key robot.{key}; allowed: {sorted(robot_fields)}")
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise StudyError(f"{path}: robot.{key} must be a number, got {value!r}")
    try:
        kwargs["robot"] = RobotParams(**{k: float(v) for k, v in robot.items()})
        if "configurations" in kwargs and "main_configuration" not in kwargs:
            kwargs["main_configuration"] = kwargs["configurations"][0]
        return StudySpec(**kwargs)
    except ParameterError as exc:
        raise StudyError(f"{path}: {exc}") from None
    except StudyError as exc:
        raise StudyError(f"{path}: {exc}") from None


PAPER_STUDY = StudySpec()
"""The paper's study (Secs. 3-4) under every named interpretation."""
