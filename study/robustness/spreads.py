"""Parameter spreads of the robustness campaign and the seeded draws from them.

Each :class:`Spread` is a uniform range of one quantity, stated with its
source or reason.  Quantities of Table 1 are spread by a relative half-width
around the nominal value (the *geared* reading of :mod:`twr.interpretation`);
the others by an absolute range.  :func:`check_spreads` rejects an unknown
name, an empty or inverted range, and a range that leaves its quantity's
physical domain (a mass that could be negative, a delay beyond the sensor model's
line, ...) before anything is computed.

Draws are Monte Carlo: draw ``i`` uses the generator of
``SeedSequence(entropy, spawn_key=(i,))``, so it is the same whatever else the
campaign contains, and the same draw is applied to every controller and
surface (common random numbers: the comparison between controllers is paired).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from twr.tolerances import (
    COM_OFFSET_DEG,
    ICE_PEAK_SCALE,
    ICE_SHAPE_SCALE,
    PLANT_TOLERANCES,
    TILT_BIAS_DEG,
    Tolerance,
)

__all__ = ["Spread", "SpreadError", "DEFAULT_SPREADS", "SPREAD_NAMES", "check_spreads", "parse_spread", "draw", "Draw"]


class SpreadError(ValueError):
    """A spread that cannot be used; the message names the spread and the problem."""


@dataclass(frozen=True)
class Spread:
    """A uniform range of one campaign quantity.

    Parameters
    ----------
    name
        Quantity (one of :data:`SPREAD_NAMES`).
    low, high
        Range: relative half-width ``low = -high`` (``relative=True``) or absolute bounds.
    relative
        ``True``: ``value = nominal (1 + U(low, high))``.
    unit
        Unit of absolute bounds (and of the drawn value).
    source
        Where the range comes from, or why it was chosen (printed in the report).
    """

    name: str
    low: float
    high: float
    relative: bool
    unit: str
    source: str

    def describe(self) -> str:
        if self.relative:
            return f"+-{100 * self.high:g} % of nominal"
        return f"{self.low:g} to {self.high:g} {self.unit}".strip()


# Quantity -> (positive-only domain?, absolute domain (lo, hi) or None, kind).
# Plant fields are relative spreads of Table 1's values (geared reading).
_DOMAINS: dict[str, tuple[float, float]] = {
    "m_P": (0.0, math.inf),
    "I_P": (0.0, math.inf),
    "c_P": (0.0, math.inf),
    "m_W": (0.0, math.inf),
    "I_W": (0.0, math.inf),
    "r": (0.0, math.inf),
    "K_t": (0.0, math.inf),
    "K_f": (0.0, math.inf),
    "com_offset_deg": (-30.0, 30.0),
    "ice_peak_scale": (0.0, math.inf),
    "ice_shape_scale": (0.0, math.inf),
    "tilt0_deg": (-40.0, 40.0),
    "tilt_rate0_deg_s": (-200.0, 200.0),
    "tilt_bias_deg": (-10.0, 10.0),
    "imu_delay_ms": (0.0, 20.0),
    "push_impulse_Ns": (-100.0, 100.0),
    "push_time_s": (0.0, math.inf),
}
SPREAD_NAMES: tuple[str, ...] = tuple(_DOMAINS)
RELATIVE = frozenset({"m_P", "I_P", "c_P", "m_W", "I_W", "r", "K_t", "K_f"})
STRICTLY_POSITIVE = frozenset({"m_P", "I_P", "c_P", "m_W", "I_W", "r", "K_t", "ice_peak_scale", "ice_shape_scale"})


def _spread(t: Tolerance) -> Spread:
    return Spread(t.name, t.low, t.high, t.relative, t.unit, t.source)


# The robot's own tolerances (Table 1, the COM offset, the ice law, the tilt sensor) are written once in
# twr.tolerances, where the robust design is certified over them too; the start, sensor and push spreads are the
# campaign's.
DEFAULT_SPREADS: tuple[Spread, ...] = (
    *(_spread(t) for t in PLANT_TOLERANCES),
    _spread(COM_OFFSET_DEG),
    _spread(ICE_PEAK_SCALE),
    _spread(ICE_SHAPE_SCALE),
    Spread("tilt0_deg", 5.0, 15.0, False, "deg", "Initial tilt around the paper's 10 deg start (Sec. 3), +-5 deg."),
    Spread(
        "tilt_rate0_deg_s",
        -20.0,
        20.0,
        False,
        "deg/s",
        "Initial tilt rate +-20 deg/s (the paper starts at rest): a robot let go by hand.",
    ),
    _spread(TILT_BIAS_DEG),
    Spread(
        "imu_delay_ms",
        0.0,
        20.0,
        False,
        "ms",
        "Delay of the IMU channels (tilt, tilt rate) from none to one 50 Hz "
        "period, the Section 5 sensor model's 20 ms (rounded to control periods).",
    ),
    Spread(
        "push_impulse_Ns",
        -8.0,
        8.0,
        False,
        "N s",
        "One push on the body's centre of mass, a 20 ms pulse of up to 8 N s either way (400 N peak): a firm "
        "shove by hand; at 8 N s it changes the nominal robot's tilt rate by 20 deg/s on no-slip ground (14 deg/s "
        "on frictionless ground, from the impulse balance of the linearised model).",
    ),
    Spread(
        "push_time_s",
        1.0,
        4.0,
        False,
        "s",
        "Time of the push, 1 to 4 s: after the start transient has mostly decayed, and within the quick runs (5 s).",
    ),
)


def _domain_error(s: Spread, lo: float, hi: float) -> str | None:
    d_lo, d_hi = _DOMAINS[s.name]
    if s.name in STRICTLY_POSITIVE and lo <= 0:
        return f"spread {s.name!r} reaches {lo:g} (a value <= 0 is not physical)"
    if lo < d_lo or hi > d_hi:
        return f"spread {s.name!r} ({lo:g} to {hi:g}) leaves its domain [{d_lo:g}, {d_hi:g}]"
    return None


def check_spreads(spreads: tuple[Spread, ...] | list[Spread]) -> tuple[Spread, ...]:
    """Validate the spreads (see the module docstring); return them as a tuple."""
    seen: set[str] = set()
    for s in spreads:
        if s.name not in _DOMAINS:
            raise SpreadError(f"unknown spread parameter {s.name!r}; known: {', '.join(SPREAD_NAMES)}")
        if s.name in seen:
            raise SpreadError(f"spread {s.name!r} given twice")
        seen.add(s.name)
        for v in (s.low, s.high):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise SpreadError(f"spread {s.name!r}: bounds must be finite numbers, got {s.low!r}, {s.high!r}")
        if s.low > s.high:
            raise SpreadError(f"spread {s.name!r}: low {s.low:g} > high {s.high:g}")
        if s.relative != (s.name in RELATIVE):
            kind = "a relative (+-%)" if s.name in RELATIVE else "an absolute (LOW:HIGH)"
            raise SpreadError(f"spread {s.name!r} takes {kind} range")
        lo, hi = (1.0 + s.low, 1.0 + s.high) if s.relative else (s.low, s.high)
        problem = _domain_error(s, lo, hi)
        if problem:
            raise SpreadError(problem)
    if ("push_impulse_Ns" in seen) != ("push_time_s" in seen):
        raise SpreadError("push_impulse_Ns and push_time_s must be spread together")
    return tuple(spreads)


def parse_spread(text: str, base: Mapping[str, Spread] | None = None) -> Spread:
    """``NAME=PCT%`` (relative, e.g. ``m_P=10%``) or ``NAME=LOW:HIGH`` (absolute, e.g. ``com_offset_deg=-3:3``)."""
    name, sep, value = text.partition("=")
    name, value = name.strip(), value.strip()
    if not sep or not name or not value:
        raise SpreadError(f"spread {text!r}: expected NAME=PCT% or NAME=LOW:HIGH")
    if name not in _DOMAINS:
        raise SpreadError(f"unknown spread parameter {name!r}; known: {', '.join(SPREAD_NAMES)}")
    known = dict(base or {s.name: s for s in DEFAULT_SPREADS})
    template = known.get(name, Spread(name, 0.0, 0.0, name in RELATIVE, "", "given on the command line"))
    try:
        if value.endswith("%"):
            half = float(value[:-1]) / 100.0
            if half < 0:
                raise SpreadError(f"spread {name!r}: a relative half-width must be >= 0, got {value}")
            out = replace(template, low=-half, high=half, relative=True)
        else:
            lo, sep2, hi = value.partition(":")
            if not sep2:
                raise SpreadError(f"spread {text!r}: expected NAME=PCT% or NAME=LOW:HIGH")
            out = replace(template, low=float(lo), high=float(hi), relative=False)
    except ValueError as exc:
        if isinstance(exc, SpreadError):
            raise
        raise SpreadError(f"spread {text!r}: {exc}") from None
    return replace(out, source=template.source + " (range set on the command line)" if name in known else out.source)


@dataclass(frozen=True)
class Draw:
    """One parameter draw: the value of every spread quantity and the seed of the sensor noise."""

    index: int
    values: dict[str, float]
    seed: int


def draw(spreads: tuple[Spread, ...], entropy: int, index: int) -> Draw:
    """Draw ``index`` of the campaign with root ``SeedSequence(entropy)``.

    The generator draws one uniform number per quantity of :data:`SPREAD_NAMES`
    in that fixed order (quantities that are not spread still consume theirs),
    so adding or removing a spread leaves the draws of the others unchanged.
    Relative spreads give factors ``1 + U(low, high)``; absolute ones values.
    """
    seq = np.random.SeedSequence(entropy, spawn_key=(index,))
    noise_seq, value_seq = seq.spawn(2)
    u = np.random.default_rng(value_seq).random(len(SPREAD_NAMES))
    by_name = {s.name: s for s in spreads}
    values: dict[str, float] = {}
    for k, name in enumerate(SPREAD_NAMES):
        s = by_name.get(name)
        if s is None:
            continue
        x = s.low + (s.high - s.low) * float(u[k])
        values[name] = 1.0 + x if s.relative else x
    seed = int(noise_seq.generate_state(1, dtype=np.uint32)[0])
    return Draw(index=index, values=values, seed=seed)
