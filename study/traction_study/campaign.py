"""The traction campaign: randomized courses, every controller on the same ones (issue 17, item 4).

Draw ``i`` of a campaign is a scenario (:class:`study.traction_study.scenarios.Scenario` with its own
:class:`twr.course.Course`) drawn from the generator of ``numpy.random.SeedSequence(entropy, spawn_key=(i,))``;
its kind is ``KINDS[i % 4]`` (the kinds are balanced), and its sensor seed is
``SeedSequence(entropy, spawn_key=(i, 1))``'s first word.  Every controller and both feedback sets
(:data:`study.traction_study.controllers.FEEDBACKS`) run on the same draw with the same seed: the comparison
is paired.  What a draw holds (:func:`draw_scenario`, all uniform):

- every course: dry ground (:data:`twr.course.DRY`), an ice patch (Eq. 2 with its peak coefficients ``C1, C2``
  scaled by ``ice_peak_scale`` in [0.5, 1.5] and its slip speeds ``A1, A2`` by ``ice_shape_scale`` in
  [0.5, 2]: the ice of Sec. 2.3 and ground from half to one and a half times as slippery), on drive and hold
  draws followed by a frictionless strip with probability 1/2, then dry ground again (0.2 m transitions);
- ``drive``: balance 1 s, a 1 s ramp to ``v`` in [0.25, 0.5] m/s, cruise across the patch (starting in
  [0.5, 1.5] m, 0.5-1.5 m long) and the strip (0.4-0.8 m), ending 0.5 m beyond;
- ``stop``: the same ramp and a 1 s ramp down to rest, the stop point inside the patch (1-2.5 m long): braking
  on ice asks up to ``v / 1 s`` = 0.5 m/s^2, more than the ice's peak (0.043 g = 0.42 m/s^2) can give at the
  faster speeds and the weaker ice; then 3 s at rest;
- ``hold``: no command, from a tilt of 3-8 deg (either sign) in the middle of the patch (2-3 m long) or of the
  strip, 6 s;
- ``push``: no command, upright at rest in the middle of the patch (2-3 m long), a push of 4-10 N s (either
  sign) at 1-2 s, 7 s in all.

The campaign runs on the engine (:func:`specs`: one :class:`study.traction_study.runs.CourseRun` per draw,
controller and feedback); its scoring is :mod:`study.traction_study.campaign_summary`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from study.traction_study.controllers import FEEDBACKS
from study.traction_study.runs import CourseRun
from study.traction_study.scenarios import KINDS, Scenario, ScenarioError
from twr.course import DRY, Course
from twr.friction import ICE, Frictionless, PaperFriction
from twr.reference import VelocityProfile

__all__ = ["CAMPAIGN_CONTROLLERS", "FIXED", "AWARE", "DEFAULT_ENTROPY", "CampaignSettings", "draw_scenario",
           "draw_seed", "draws", "specs"]

CAMPAIGN_CONTROLLERS: tuple[str, ...] = ("baseline", "low_friction", "reaction_wheel", "robust", "traction_aware",
                                         "nmpc_rti[ice model]", "nmpc_rti[estimated model]")
"""The controllers of the campaign: the four fixed designs, the traction-aware controller, the NMPC with the
fixed ice model and the NMPC with the estimated friction."""
FIXED: tuple[str, ...] = ("baseline", "low_friction", "reaction_wheel", "robust")
"""The fixed controllers the traction-aware ones are compared with (the best of them per metric)."""
AWARE: tuple[str, ...] = ("traction_aware", "nmpc_rti[estimated model]")
"""The controllers that use the friction estimate."""
DEFAULT_ENTROPY = 20101203
"""Root entropy of the campaign's SeedSequence (recorded)."""
TRANSITION_M = 0.2


@dataclass(frozen=True)
class CampaignSettings:
    """What the campaign runs: ``per_kind`` draws of each kind, every controller, both feedback sets."""

    per_kind: int = 20
    entropy: int = DEFAULT_ENTROPY
    controllers: tuple[str, ...] = CAMPAIGN_CONTROLLERS
    feedbacks: tuple[str, ...] = FEEDBACKS

    def __post_init__(self) -> None:
        if isinstance(self.per_kind, bool) or not isinstance(self.per_kind, int) or self.per_kind < 0:
            raise ScenarioError(f"CampaignSettings.per_kind must be an integer >= 0, got {self.per_kind!r}")
        if isinstance(self.entropy, bool) or not isinstance(self.entropy, int) or self.entropy < 0:
            raise ScenarioError(f"CampaignSettings.entropy must be an integer >= 0, got {self.entropy!r}")
        unknown = [c for c in self.controllers if c not in CAMPAIGN_CONTROLLERS]
        if unknown:
            raise ScenarioError(f"unknown campaign controllers {unknown}; known: {list(CAMPAIGN_CONTROLLERS)}")
        bad = [f for f in self.feedbacks if f not in FEEDBACKS]
        if bad:
            raise ScenarioError(f"unknown feedback {bad}; known: {list(FEEDBACKS)}")

    @property
    def n_draws(self) -> int:
        return self.per_kind * len(KINDS)

    def record(self) -> dict[str, Any]:
        return {**asdict(self), "kinds": list(KINDS), "n_draws": self.n_draws,
                "seed_sequence": "draw i: SeedSequence(entropy, spawn_key=(i,)); sensor seed: first word of "
                                 "SeedSequence(entropy, spawn_key=(i, 1)); kind KINDS[i % 4]"}


def _ice(rng: np.random.Generator) -> tuple[PaperFriction, float, float]:
    peak, shape = float(rng.uniform(0.5, 1.5)), float(rng.uniform(0.5, 2.0))
    law = PaperFriction(C1=ICE.C1 * peak, C2=ICE.C2 * peak, A1=ICE.A1 * shape, A2=ICE.A2 * shape, name="ice")
    return law, peak, shape


def draw_seed(entropy: int, index: int) -> int:
    """The sensor seed of draw ``index`` (shared by every controller and feedback on it)."""
    return int(np.random.SeedSequence(entropy, spawn_key=(index, 1)).generate_state(1)[0])


def draw_scenario(entropy: int, index: int) -> Scenario:
    """Draw ``index`` of the campaign (see the module docstring)."""
    if isinstance(index, bool) or not isinstance(index, int) or index < 0:
        raise ScenarioError(f"draw index must be an integer >= 0, got {index!r}")
    kind = KINDS[index % len(KINDS)]
    rng = np.random.default_rng(np.random.SeedSequence(entropy, spawn_key=(index,)))
    ice, peak, shape = _ice(rng)
    strip = kind in ("drive", "hold") and bool(rng.random() < 0.5)
    if kind == "drive":
        start, length = float(rng.uniform(0.5, 1.5)), float(rng.uniform(0.5, 1.5))
    elif kind == "stop":
        start, length = float(rng.uniform(0.5, 1.5)), float(rng.uniform(1.0, 2.5))
    else:
        start, length = float(rng.uniform(0.5, 1.5)), float(rng.uniform(2.0, 3.0))
    strip_len = float(rng.uniform(0.4, 0.8)) if strip else 0.0
    laws: list[Any] = [DRY, ice] + ([Frictionless()] if strip else []) + [DRY]
    starts = [start, start + length] + ([start + length + strip_len] if strip else [])
    name = f"{kind}_{index:03d}"
    course = Course(f"campaign_{index:03d}", tuple(laws), tuple(starts), TRANSITION_M)
    end_low = starts[-1]
    where = (f"ice patch x = {start:.2f}-{start + length:.2f} m (peak x{peak:.2f}, slip speed x{shape:.2f})"
             + (f", frictionless strip to {end_low:.2f} m" if strip else ""))
    pushes: tuple[tuple[float, float], ...] = ()
    tilt0, x0 = 0.0, 0.0
    if kind == "drive":
        v = float(rng.uniform(0.25, 0.5))
        profile = VelocityProfile.ramp(v, 1.0, 2.0, name="ramp_cruise")
        duration = 1.5 + (end_low + 0.5) / v
        text = f"cruise at {v:.2f} m/s across the {where}"
    elif kind == "stop":
        v = float(rng.uniform(0.25, 0.5))
        x_stop = float(rng.uniform(start + 0.3, start + length - 0.2))
        cruise = max(0.0, x_stop / v - 1.0)  # ramps of 1 s: distance v (1 + cruise)
        profile = VelocityProfile.drive_then_stop(v, 1.0, 1.0, cruise, name="drive_stop")
        duration = 1.0 + 2.0 + cruise + 3.0
        text = f"drive at {v:.2f} m/s and stop at x = {v * (1.0 + cruise):.2f} m on the {where}"
    elif kind == "hold":
        tilt0 = float(rng.uniform(3.0, 8.0) * rng.choice([-1.0, 1.0]))
        x0 = start + length + strip_len / 2 if strip else start + length / 2
        profile = VelocityProfile.hold()
        duration = 6.0
        text = f"balance from {tilt0:.1f} deg at x = {x0:.2f} m on the {'strip' if strip else 'patch'} ({where})"
    else:
        x0 = start + length / 2
        t_push = float(rng.uniform(1.0, 2.0))
        impulse = float(rng.uniform(4.0, 10.0) * rng.choice([-1.0, 1.0]))
        pushes = ((t_push, impulse),)
        profile = VelocityProfile.hold()
        duration = 7.0
        text = f"balance at x = {x0:.2f} m on the patch ({where}), a {impulse:+.1f} N s push at {t_push:.2f} s"
    sc = Scenario(name, course.name, profile, float(duration), pushes=pushes, tilt0_deg=tilt0, x0_m=float(x0),
                  description=text, course=course)
    sc.check()
    if sc.kind != kind:
        raise AssertionError(f"draw {index}: built a {sc.kind!r} scenario for kind {kind!r}")
    return sc


def draws(settings: CampaignSettings) -> list[tuple[Scenario, int]]:
    """Every draw of the campaign with its sensor seed, in index order."""
    return [(draw_scenario(settings.entropy, i), draw_seed(settings.entropy, i)) for i in range(settings.n_draws)]


def specs(settings: CampaignSettings) -> list[CourseRun]:
    """One run per draw, controller and feedback (draw-major), no series."""
    return [CourseRun(sc, c, fb, seed, series=False) for sc, seed in draws(settings)
            for c in settings.controllers for fb in settings.feedbacks]
