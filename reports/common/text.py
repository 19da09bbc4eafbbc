"""Words and numbers of the reports, written once: number formatting, units, abbreviations, placeholders.

Every renderer formats numbers with :func:`num` (and :func:`pct`, :func:`sig`), so that a value that is
missing never reaches a page as ``None``, ``nan`` or a unit after a dash (``-°``): a missing value is a word
(:data:`MISSING`, or the reason the caller gives: ``"not settled"``, ``"did not fall"``), and its unit is left
off.  :func:`unit_of` reads the unit of a record key from its suffix (``settling_time_s`` -> ``s``), so a table
header and a value carry the same unit.

:class:`Glossary` defines each abbreviation of :data:`ABBREVIATIONS` at its first use in a report
(``linear matrix inequality (LMI)``) and leaves the later uses short; :class:`reports.common.pdf.Report` runs
every paragraph, caption and table cell through one, in the order they appear in the document.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from numbers import Integral, Real
from typing import Any

import numpy as np

__all__ = [
    "MISSING",
    "NOT_SETTLED",
    "DID_NOT_FALL",
    "NOT_RUN",
    "num",
    "sig",
    "pct",
    "na",
    "and_list",
    "UNITS",
    "unit_of",
    "with_unit",
    "header",
    "Abbreviation",
    "ABBREVIATIONS",
    "Glossary",
    "VIOLATION_TEXT",
    "violation_text",
    "plain_words",
]

MISSING = "n/a"
"""What a missing value reads as when the caller gives no reason."""
NOT_SETTLED = "not settled"
"""A settling time of a run that never entered its band."""
DID_NOT_FALL = "did not fall"
"""A fall time of a run that stayed up."""
NOT_RUN = "not run"
"""A cell of a run that the study did not make."""


def _missing(value: Any) -> bool:
    """``None`` or a float NaN (NumPy scalars included)."""
    if value is None:
        return True
    try:
        return isinstance(value, Real) and not isinstance(value, Integral) and math.isnan(float(value))
    except (TypeError, ValueError):
        return False


def _attach(text: str, unit: str) -> str:
    """``text`` and its unit: a space between them except before ``°`` (``12.5°``, ``3.2 s``, ``4 %``)."""
    if not unit:
        return text
    return text + unit if unit.startswith("°") else f"{text} {unit}"


def num(
    value: Any,
    digits: int = 2,
    unit: str = "",
    *,
    spec: str | None = None,
    missing: str = MISSING,
    infinite: str = "unlimited",
    signed: bool = False,
) -> str:
    """A number as text, with its unit; a missing value as words.

    Parameters
    ----------
    value
        A float, an int, a bool, ``None`` (or NaN): anything else is written with ``str``.
    digits
        Decimals of a float (fixed point); ignored if ``spec`` is given.
    unit
        Appended after a space (directly after ``°``), never after a missing value or a word.
    spec
        A format specification (``".3g"``, ``".1e"``) instead of ``digits``; applied to ints too.
    missing
        The text of ``None`` and NaN: the reason the value is missing (``"not settled"``), or :data:`MISSING`.
    infinite
        The text of ``+inf`` (``-inf`` reads ``"minus " + infinite``); no unit follows it.
    signed
        Always write the sign (``+0.12``).

    Returns
    -------
    str
        ``"yes"``/``"no"`` for a bool; an int as an int (unless ``spec``); a float in fixed point.

    Examples
    --------
    >>> num(1.2345), num(None), num(None, missing="not settled"), num(0.5, 1, "s"), num(3, unit="runs")
    ('1.23', 'n/a', 'not settled', '0.5 s', '3 runs')
    """
    if _missing(value):
        return missing
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, Integral):
        text = format(int(value), ("+" if signed else "") + (spec or "d"))
        return _attach(text, unit)
    if isinstance(value, Real):
        v = float(value)
        if math.isinf(v):
            return infinite if v > 0 else f"minus {infinite}"
        text = format(v, ("+" if signed else "") + (spec or f".{digits}f"))
        return _attach(text, unit)
    return str(value)


def sig(value: Any, figures: int = 3, unit: str = "", *, missing: str = MISSING, infinite: str = "unlimited") -> str:
    """``value`` to ``figures`` significant figures (``.3g``), with its unit; a missing value as words."""
    return num(value, unit=unit, spec=f".{figures}g", missing=missing, infinite=infinite)


def pct(fraction: Any, digits: int = 1, *, missing: str = MISSING) -> str:
    """A fraction (0.25) as a percentage (``25.0 %``); a missing value as words."""
    if _missing(fraction):
        return missing
    return num(100.0 * float(fraction), digits, "%")


def na(reason: str) -> str:
    """``n/a (reason)``: a value that does not exist, with why (``na("the run fell")``)."""
    return f"{MISSING} ({reason})"


def and_list(items: Iterable[str], empty: str = "none") -> str:
    """``a``, ``a and b``, ``a, b and c``; ``empty`` for no item."""
    items = list(items)
    if not items:
        return empty
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


# --------------------------------------------------------------------------- #
# units                                                                       #
# --------------------------------------------------------------------------- #

UNITS: dict[str, str] = {
    "_rad_s": "rad/s",
    "_per_s": "1/s",
    "_deg_s": "deg/s",
    "_mps": "m/s",
    "_Nms": "N m s",
    "_Nm": "N m",
    "_kgm2": "kg m^2",
    "_ms": "ms",
    "_hz": "Hz",
    "_pct": "%",
    "_deg": "deg",
    "_rad": "rad",
    "_A": "A",
    "_V": "V",
    "_N": "N",
    "_m": "m",
    "_s": "s",
}
"""Suffix of a record key -> its unit (the records name SI units in their keys: ``t_fall_s``, ``peak_rw_torque_Nm``).

Longer suffixes are tried first (``_rad_s`` before ``_s``)."""

_SUFFIXES = sorted(UNITS, key=len, reverse=True)


def unit_of(key: str) -> str:
    """The unit a record key names by its suffix (``""`` if none): ``unit_of("settling_time_s") == "s"``."""
    for suffix in _SUFFIXES:
        if key.endswith(suffix):
            return UNITS[suffix]
    return ""


def with_unit(record: Mapping[str, Any], key: str, digits: int = 2, *, missing: str = MISSING) -> str:
    """``record[key]`` formatted with the unit its key names (a missing key or value as ``missing``)."""
    return num(record.get(key), digits, unit_of(key), missing=missing)


def header(name: str, unit: str = "") -> str:
    """A column header: ``"settling time (s)"``; no brackets without a unit."""
    return f"{name} ({unit})" if unit else name


# --------------------------------------------------------------------------- #
# abbreviations                                                               #
# --------------------------------------------------------------------------- #


@dataclass(frozen=True)
class Abbreviation:
    """An abbreviation and how it is defined at its first use.

    Parameters
    ----------
    short
        As written (``"LMI"``); matched as a whole word, case-sensitively, with an optional plural ``s``.
    long
        What it stands for (``"linear matrix inequality"``).
    plural
        The plural of ``long`` (default ``long + "s"``).
    name
        A proper name (a solver): defined as ``short (long)`` instead of ``long (short)``.
    """

    short: str
    long: str
    plural: str | None = None
    name: bool = False

    def defined(self, plural: bool = False) -> str:
        """The first-use form: ``linear matrix inequalities (LMIs)``, or ``IPOPT (an interior-point solver)``."""
        short = self.short + ("s" if plural else "")
        if self.name:
            return f"{short} ({self.long})"
        long = (self.plural or self.long + "s") if plural else self.long
        return f"{long} ({short})"


def _abbreviations(*items: Abbreviation) -> dict[str, Abbreviation]:
    return {a.short: a for a in items}


ABBREVIATIONS: dict[str, Abbreviation] = _abbreviations(
    Abbreviation("LQR", "linear-quadratic regulator"),
    Abbreviation("LMI", "linear matrix inequality", "linear matrix inequalities"),
    Abbreviation("CQLF", "common quadratic Lyapunov function"),
    Abbreviation("NMPC", "nonlinear model predictive control"),
    Abbreviation("MPC", "model predictive control"),
    Abbreviation("RTI", "real-time iteration"),
    Abbreviation("OCP", "optimal control problem"),
    Abbreviation("QP", "quadratic program"),
    Abbreviation("SQP", "sequential quadratic programming"),
    Abbreviation("SDP", "semidefinite program"),
    Abbreviation("EKF", "extended Kalman filter"),
    Abbreviation("IMU", "inertial measurement unit"),
    Abbreviation("COM", "centre of mass", "centres of mass"),
    Abbreviation("RW", "reaction wheel"),
    Abbreviation("RK4", "the classical fourth-order Runge-Kutta method", name=True),
    Abbreviation("RMS", "root mean square"),
    Abbreviation("AD", "algorithmic differentiation"),
    Abbreviation("ODE", "ordinary differential equation"),
    Abbreviation("CVODES", "the SUNDIALS integrator for stiff ODEs with sensitivities", name=True),
    Abbreviation("IPOPT", "an interior-point solver for nonlinear programs", name=True),
    Abbreviation("DAQP", "a dual active-set QP solver", name=True),
)
"""Every abbreviation the reports use, by its short form (add new ones here, not in a renderer)."""

_TAG = re.compile(r"<[^>]*>")


class Glossary:
    """Defines each abbreviation at its first use in a document, in the order texts are passed to :meth:`define`.

    A use already written out (``... inequality (LMI)``: the abbreviation in brackets) counts as the definition.
    Markup tags (``<b>``, ``<font size=6>``) are left untouched.

    Parameters
    ----------
    abbreviations
        The registry (default :data:`ABBREVIATIONS`).
    """

    def __init__(self, abbreviations: Mapping[str, Abbreviation] | None = None) -> None:
        self.abbreviations = dict(ABBREVIATIONS if abbreviations is None else abbreviations)
        self.defined: list[str] = []
        """Short forms defined so far, in order."""
        names = sorted(self.abbreviations, key=len, reverse=True)
        self._pattern = re.compile(r"(?<![\w/.-])(" + "|".join(map(re.escape, names)) + r")(s?)(?![\w-])") \
            if names else None

    def define(self, text: str) -> str:
        """``text`` with the first use of each not yet defined abbreviation written out."""
        if self._pattern is None or not text:
            return text
        out, pos = [], 0
        for tag in [*_TAG.finditer(text), None]:
            end = tag.start() if tag is not None else len(text)
            out.append(self._define_plain(text[pos:end], text, pos))
            if tag is not None:
                out.append(tag.group(0))
                pos = tag.end()
        return "".join(out)

    def _define_plain(self, chunk: str, whole: str, offset: int) -> str:
        assert self._pattern is not None

        def repl(m: re.Match[str]) -> str:
            short, plural = m.group(1), m.group(2)
            if short in self.defined:
                return m.group(0)
            self.defined.append(short)
            start, end = offset + m.start(), offset + m.end()
            if self._written_out(short, whole, start, end):
                return m.group(0)
            a = self.abbreviations[short]
            if whole[start - 1:start] == "(" and whole[end:end + 1] == ")" and not a.name:
                long = (a.plural or a.long + "s") if plural else a.long
                return f"{long}, {short}{plural}"  # "NMPC (RTI)" -> "NMPC (real-time iteration, RTI)"
            return a.defined(bool(plural))

        return self._pattern.sub(repl, chunk)

    def _written_out(self, short: str, whole: str, start: int, end: int) -> bool:
        """Whether the author defined this use already: ``linear matrix inequality (LMI)``, ``IPOPT (an ...)``."""
        a = self.abbreviations[short]
        before = _TAG.sub("", whole[:start]).rstrip().lower()
        after = _TAG.sub("", whole[end:]).lower()
        longs = [a.long.lower(), (a.plural or a.long + "s").lower()]
        if before.endswith("(") and any(before[:-1].rstrip().endswith(x) for x in longs):
            return True
        return any(after.startswith(f" ({x}") for x in longs)


# --------------------------------------------------------------------------- #
# physical validity in words                                                  #
# --------------------------------------------------------------------------- #

VIOLATION_TEXT: dict[str, str] = {
    "lift_off": "the wheels would leave the ground (normal force below zero)",
    "friction": "it needs more friction than the floor gives",
    "wheel_speed": "the wheel turns faster than the drive motor's no-load speed",
}
"""A validity violation (:data:`twr.validity.VIOLATIONS`) in words."""


def violation_text(violations: Sequence[Mapping[str, Any]] | Sequence[str]) -> str:
    """The violations of a run record (``[{"name", "t_s"}]`` or names) in words, first time included."""
    parts = []
    for v in violations:
        name, t = (v, None) if isinstance(v, str) else (v["name"], v.get("t_s"))
        words = VIOLATION_TEXT.get(name, str(name).replace("_", " "))
        parts.append(words + ("" if t is None else f" from {num(t, 2, 's')}"))
    return and_list(parts, empty="none")


# --------------------------------------------------------------------------- #
# a study's own words made readable                                            #
# --------------------------------------------------------------------------- #

_CODE_REF = re.compile(r"\s*\((?:twr|study|mpc|reports|tests)[./][^)]*\)")
_MODULE = re.compile(r"\b(?:twr|study|mpc|reports)\.[A-Za-z_][\w.]*\w")
_DASH_UNIT = re.compile(r"(?<![\w)])[-\u2212]\s?(?=°|deg\b|rad/s\b|s\b)(?:°|deg|rad/s|s)")
_SNAKE = re.compile(r"\b[a-z][a-z0-9]+(?:_[a-z0-9]+)*_[a-z][a-z0-9]+\b")
_SNAKE_WORDS = {"mu_peak": "peak mu", "mu_max": "largest mu", "no_slip": "no-slip", "lift_off": "lift-off",
                "wheel_speed": "wheel speed", "table1_rw": "Table 1's RW"}


def _snake(m: re.Match[str]) -> str:
    w = m.group(0)
    if w in _SNAKE_WORDS:
        return _SNAKE_WORDS[w]
    if w.endswith("_dd"):
        return w[:-3].replace("_", " ") + "''"
    if w.endswith("_dot"):
        return w[:-4].replace("_", " ") + "'"
    return w.replace("_", " ")


def plain_words(text: str, names: Mapping[str, str] | None = None) -> str:
    """A text a study wrote into its records (evidence, reasons, choices), in a reader's words.

    References to the code in brackets are dropped (``(twr.validity)``, ``(tests/test_rig.py)``), a remaining module
    name reads "the code", a value missing before its unit reads :data:`MISSING` (``-°`` -> ``n/a``), each name of
    ``names`` (a code name -> its words, e.g. the readings) is replaced as a whole word, and any other code name is
    written in words (``rw_friction_sweep`` -> ``rw friction sweep``, ``theta_dot`` -> ``theta'``).
    """
    text = _CODE_REF.sub("", text)
    text = _MODULE.sub("the code", text)
    text = _DASH_UNIT.sub(MISSING, text)
    for code in sorted(names or {}, key=len, reverse=True):
        text = re.sub(rf"(?<![\w]){re.escape(code)}(?![\w])", (names or {})[code], text)
    return _SNAKE.sub(_snake, text)
