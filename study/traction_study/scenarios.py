"""The traction study's scenarios: a course (or a constant surface), a velocity command, pushes, a start."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from twr.course import Course
from twr.params import PlantParams
from twr.reference import VelocityProfile
from twr.state import N_STATES, PHI, THETA, X
from twr.surfaces import Surface, UnknownSurfaceError, get_surface

__all__ = ["Scenario", "ScenarioError", "SCENARIOS", "KINDS", "check_scenarios"]

KINDS: tuple[str, ...] = ("drive", "stop", "hold", "push")
"""Scenario kinds, each scored by its own completion rule (:mod:`study.traction_study.completion`): a speed
command that ends moving (``drive``), one that ends at rest away from the start (``stop``), no command
(``hold``), and any scenario with a push (``push``)."""


class ScenarioError(ValueError):
    """A malformed scenario; the message names it and the problem."""


@dataclass(frozen=True)
class Scenario:
    """One course run: a surface, a velocity command, pushes, a start tilt and a duration."""

    name: str
    surface: str
    profile: VelocityProfile
    duration_s: float
    pushes: tuple[tuple[float, float], ...] = ()  # (t_s, impulse_Ns)
    tilt0_deg: float = 0.0
    x0_m: float = 0.0
    sensor_in_loop: bool = False  # Section 5 errors on the feedback too (simulate's sensor=), not only the estimator
    description: str = ""
    course: Course | None = None  # a course built for this scenario (the campaign's); None: the registered surface

    @property
    def kind(self) -> str:
        """One of :data:`KINDS`: ``push`` if pushed, else ``hold`` (no command), ``stop`` (the command ends at
        rest) or ``drive``."""
        if self.pushes:
            return "push"
        if self.profile.v_max == 0:
            return "hold"
        return "stop" if self.profile.velocity(self.duration_s) == 0 else "drive"

    def ground(self) -> Surface:
        """The surface under the wheels: the scenario's own course, or the registered surface ``surface``."""
        if self.course is not None:
            return Surface(self.surface, "slip", self.course, f"course {self.surface}")
        return get_surface(self.surface)

    def check(self) -> None:
        """Raise :class:`ScenarioError` naming the problem (before any run)."""
        where = f"scenario {self.name!r}"
        if self.course is not None and not isinstance(self.course, Course):
            raise ScenarioError(f"{where}: course must be a twr.course.Course, got {type(self.course).__name__}")
        try:
            self.ground()
        except UnknownSurfaceError as exc:
            raise ScenarioError(f"{where}: {exc}") from None
        if not (isinstance(self.duration_s, (int, float)) and math.isfinite(self.duration_s) and self.duration_s > 0):
            raise ScenarioError(f"{where}: duration_s must be > 0, got {self.duration_s!r}")
        if not isinstance(self.profile, VelocityProfile):
            raise ScenarioError(f"{where}: profile must be a VelocityProfile, got {type(self.profile).__name__}")
        if self.profile.v_max > 1.0:
            raise ScenarioError(f"{where}: commanded speed {self.profile.v_max:g} m/s exceeds 1 m/s, which needs more "
                                "than the 5 A drive limit against gear friction (b_drive v / r / k_drive)")
        for push in self.pushes:
            if len(push) != 2 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in push):
                raise ScenarioError(f"{where}: a push is (t_s, impulse_Ns), got {push!r}")
            if not 0 <= push[0] < self.duration_s:
                raise ScenarioError(f"{where}: push at t={push[0]!r} s is outside the run (0, {self.duration_s:g})")
        if not (isinstance(self.x0_m, (int, float)) and math.isfinite(self.x0_m)):
            raise ScenarioError(f"{where}: x0_m must be a finite position, got {self.x0_m!r}")
        if not (math.isfinite(self.tilt0_deg) and abs(self.tilt0_deg) < 30):
            raise ScenarioError(f"{where}: tilt0_deg must be a finite angle below 30 deg, got {self.tilt0_deg!r}")

    def initial_state(self, p: PlantParams) -> np.ndarray:
        """The start: at rest at ``x0_m`` (rolled there: the slip integral ``phi - x / r`` is zero), tilted."""
        z0 = np.zeros(N_STATES)
        z0[THETA] = math.radians(self.tilt0_deg)
        z0[X], z0[PHI] = self.x0_m, self.x0_m / p.r
        return z0

    def record(self) -> dict[str, Any]:
        return {"name": self.name, "surface": self.surface, "profile": self.profile.record(),
                "duration_s": self.duration_s, "pushes": [list(p) for p in self.pushes], "tilt0_deg": self.tilt0_deg,
                "x0_m": self.x0_m,
                "sensor_in_loop": self.sensor_in_loop, "kind": self.kind,
                "course": None if self.course is None else _course_record(self.course),
                "description": self.description}


def _course_record(course: Course) -> dict[str, Any]:
    """The segments of a course as plain data (law names and coefficients, starts, transition length)."""
    laws = [{"name": law.name, **({k: getattr(law, k) for k in ("C1", "C2", "A1", "A2")}
                                  if hasattr(law, "C1") else {})} for law in course.laws]
    return {"name": course.name, "laws": laws, "starts_m": list(course.starts), "transition_m": course.transition_m}


def _scenarios() -> tuple[Scenario, ...]:
    dts = VelocityProfile.drive_then_stop
    return (
        Scenario("strip_drive_stop", "course_ice_strip", dts(0.4, 1.0, 2.0, 8.0, name="drive_stop"), 16.0,
                 description="dry, ice (1-3 m), frictionless strip (3-4 m), dry; drive at 0.4 m/s, stop on the strip"),
        Scenario("strip_drive_stop_sensors", "course_ice_strip", dts(0.4, 1.0, 2.0, 8.0, name="drive_stop"), 16.0,
                 sensor_in_loop=True,
                 description="strip_drive_stop with the Section 5 sensor errors (1 deg tilt bias, drift, noise, "
                             "IMU delay) on the feedback as well"),
        Scenario("strip_cruise", "course_ice_strip", VelocityProfile.ramp(0.3, 1.0, 4.0, name="ramp_cruise"), 20.0,
                 description="ramp to 0.3 m/s and cruise across the whole course"),
        Scenario("patch_step", "course_ice_patch", VelocityProfile.step(0.3, 1.0, name="step"), 16.0,
                 description="dry, ice patch (1-4 m), dry; a 0.3 m/s step command"),
        Scenario("ice_hard_start", "ice", VelocityProfile.step(0.5, 0.5, name="step"), 8.0,
                 description="constant ice; a 0.5 m/s step spins the wheel past the peak of the curve"),
        Scenario("strip_push", "course_ice_strip", VelocityProfile.ramp(0.3, 1.0, 3.0, name="ramp_cruise"), 20.0,
                 pushes=((13.5, -8.0),),
                 description="cruise at 0.3 m/s; an 8 N s backward push on the frictionless strip (x = 3.5 m)"),
        Scenario("strip_start", "course_ice_strip", VelocityProfile.ramp(0.3, 1.0, 3.0, name="ramp_cruise"), 10.0,
                 tilt0_deg=5.0, x0_m=3.4,
                 description="start at rest with a 5 deg tilt on the frictionless strip, then drive onto dry ground"),
        Scenario("strip_hold", "course_ice_strip", VelocityProfile.hold(), 6.0, tilt0_deg=5.0, x0_m=3.4,
                 description="balance from a 5 deg tilt on the frictionless strip (no command)"),
        Scenario("patch_hold", "course_ice_patch", VelocityProfile.hold(), 6.0, tilt0_deg=8.0, x0_m=2.5,
                 description="balance from an 8 deg tilt on the ice patch (no command)"),
        Scenario("ice_brake", "ice", VelocityProfile("drive_brake", (0.5, 2.5, 5.0, 5.0), (0.0, 0.5, 0.5, 0.0)), 9.0,
                 description="constant ice; ramp to 0.5 m/s, then a stop command at once (braking slip)"),
        Scenario("ice_overdrive", "ice", VelocityProfile.ramp(1.0, 3.0, 3.5, name="overdrive"), 6.0,
                 description="constant ice; after 3 s of balancing, a 2 m/s^2 ramp to 1 m/s: five times what the "
                             "ice's peak (0.043 g) can give, so the wheel reaches the peak of the curve"),
        Scenario("ice_push", "ice", VelocityProfile.hold(), 6.0, pushes=((2.0, 10.0),),
                 description="balance on ice; a 10 N s forward push"),
    )


SCENARIOS: tuple[Scenario, ...] = _scenarios()


def check_scenarios(scenarios: Sequence[Scenario]) -> None:
    """Every scenario checked before any run (:meth:`Scenario.check`, unique names)."""
    names = [s.name for s in scenarios]
    if len(set(names)) != len(names):
        raise ScenarioError(f"duplicate scenario names: {names}")
    for s in scenarios:
        if not isinstance(s, Scenario):
            raise ScenarioError(f"not a Scenario: {s!r}")
        s.check()
