"""One display name, colour and line style per controller, surface and reading, for every figure of every report.

- **A controller has one colour** in every figure of every report: the paper's three LQRs and every design
  beyond the paper have their own (:data:`CONTROLLERS`), from colour-blind-safe palettes (Okabe and Ito's, and
  Paul Tol's "muted" scheme).  A variant (``nmpc_rti[ice model]``, ``reaction_wheel[est]``: a
  :class:`twr.controller_spec.ControllerSpec`) takes its base's hue, lighter or darker by its qualifiers, and a
  marker, so two variants in one panel differ in lightness and marker, not only in hue.  An unknown name gets a
  stable colour from its name (CRC-32: the same in every process, whatever ``PYTHONHASHSEED``).
- **A surface has one line style** (:data:`SURFACES`): no-slip solid, ice dashed, frictionless dotted, a
  course dash-dotted.  Controllers are solid unless a panel mixes surfaces: pass ``surface=`` to :func:`look`.
- **Every name has words** for legends, tables and prose (:func:`label`, :func:`surface_label`,
  :func:`reading_label`): no code name reaches a page.
"""

from __future__ import annotations

import colorsys
import zlib
from dataclasses import dataclass
from typing import Any

from twr.controller_spec import ESTIMATED, OFFSET, ControllerSpec

__all__ = [
    "Style",
    "Look",
    "CONTROLLERS",
    "VARIANT_OF",
    "SURFACES",
    "SURFACE_LABELS",
    "READINGS",
    "FALLBACK_COLORS",
    "REFERENCE_COLOR",
    "label",
    "color",
    "linestyle",
    "look",
    "marker",
    "surface_label",
    "surface_linestyle",
    "reading_label",
]


@dataclass(frozen=True)
class Style:
    """How one base controller is shown: its words and its colour."""

    label: str
    color: str


# Okabe & Ito (2008), "Color Universal Design": blue, orange, bluish green, reddish purple, vermillion, sky blue;
# Paul Tol's "muted" qualitative scheme (personal.sron.nl/~pault): wine, olive, purple, indigo, and a brown.
# The curves that share panels stay apart under simulated protanopia, deuteranopia and tritanopia
# (tests/test_report_common.py).
CONTROLLERS: dict[str, Style] = {
    # the paper's three LQRs (Sec. 3)
    "baseline": Style("baseline LQR", "#0072B2"),
    "low_friction": Style("low-friction LQR", "#E69F00"),
    "reaction_wheel": Style("reaction-wheel LQR", "#009E73"),
    # beyond the paper
    "robust": Style("robust LMI gain", "#CC79A7"),
    "nmpc_rti": Style("NMPC (RTI)", "#D55E00"),
    "nmpc_ipopt": Style("NMPC (IPOPT)", "#56B4E9"),
    "lqr_nmpc_cost": Style("clipped LQR of the NMPC cost", "#999933"),
    "traction_aware": Style("traction-aware controller", "#882255"),
    # Section 5 (the test rig)
    "rw_reduced": Style("reduced RW controller (tilt, tilt rate, RW speed)", "#AA4499"),
    "rw_augmented": Style("augmented RW controller (plus the integral of the RW speed)", "#332288"),
    "drive_as_rw": Style("drive wheels used as a reaction wheel", "#661100"),
    # not controllers: the recoverability frontier and its cross-checks
    "any_input": Style("any admissible input (optimal control)", "#000000"),
    "linear_bound": Style("linear unstable-mode bound", "#555555"),
    "constant_max_current": Style("constant maximum current", "#999999"),
}
"""Base controller name -> its words and colour (add a new controller here, not in a renderer)."""

VARIANT_OF: dict[str, tuple[str, str]] = {
    "nmpc_rti_noterminal": ("nmpc_rti", "no terminal cost"),
}
"""Base names that are variants of another base: name -> (base, qualifier in words)."""

REFERENCE_COLOR = "#000000"
"""Commands, references, true values and thresholds (never a controller's colour in a panel with controllers)."""

FALLBACK_COLORS: tuple[str, ...] = ("#117733", "#CC6677", "#88CCEE", "#6699CC", "#997700", "#225555")
"""Colours of names without an entry (Tol's muted and "pale" extras), picked by the CRC-32 of the base name."""


@dataclass(frozen=True)
class _Surface:
    label: str
    linestyle: Any
    short: str = ""
    """The word for a prediction model designed on it (``ice`` -> ``ice model``); default: the label."""


SURFACES: dict[str, _Surface] = {
    "no_slip": _Surface("no-slip", "-"),
    "ice": _Surface("ice-like (Eq. 2)", "--", "ice"),
    "frictionless": _Surface("frictionless", ":"),
    "ice_magic_formula": _Surface("ice, Magic Formula fit", (0, (6, 1.5, 1, 1.5)), "Magic Formula ice"),
    "ice_coulomb": _Surface("ice, smoothed Coulomb", (0, (3, 1, 1, 1, 1, 1)), "smoothed-Coulomb ice"),
    "linear_ice": _Surface("linearised ice (mu = 0.195 v_r)", (0, (1, 1)), "linearised ice"),
    "dry": _Surface("dry ground", "-"),
    "rig": _Surface("test rig (axle on bearings)", "-"),
    "course": _Surface("course", "-."),
    "course_ice_strip": _Surface("course: dry, ice, a frictionless strip, dry", "-."),
    "course_ice_patch": _Surface("course: dry, an ice patch, dry", (0, (5, 1.5, 1, 1.5, 1, 1.5))),
}
"""Surface name -> its words and line style.  Names starting ``course`` (the traction study's) are courses."""

SURFACE_LABELS: dict[str, str] = {k: v.label for k, v in SURFACES.items()}
"""Surface name -> display name (the words of :data:`SURFACES`)."""

READINGS: dict[str, str] = {
    "literal": "literal reading",
    "geared": "geared reading",
    "geared_lossless": "lossless-gear reading",
    "motor_side": "motor-side reading",
    "geared_absolute": "geared reading with friction on the absolute wheel speed",
    "geared_kf_once": "geared reading with the drive's friction counted once",
    "geared_absolute_kf_once": "geared reading with both friction changes",
}
"""Reading of Table 1 (:mod:`twr.interpretation`) -> its words."""

_QUALIFIERS: dict[str, str] = {
    "passive": "without the probing current",
    "faults": "with injected solver faults",
    "max_iter=0": "with no solver iteration (its fallback every step)",
    "estimated": "estimated friction",
    "switched": "switched friction models",
}
"""Option qualifiers in words (the others: ``N=25`` -> ``horizon N = 25``, bounds, surfaces)."""

_BOUNDS = {"omega": ("RW speed", "rad/s"), "slip": ("slip", "m/s"), "v_r": ("slip", "m/s")}

_VARIANT_STEP: dict[str, int] = {
    "[est]": 1, "[offset]": 1, "[ice model]": 2, "[estimated model]": 3, "[switched model]": 4, "[passive]": 2,
    "[N=10]": 2, "[N=25]": 3, "[N=50]": 1, "[faults]": 4, "[max_iter=0]": 4, "[omega<=20]": 2,
    "[omega<=20,slip<=0.1]": 3, "[no_slip]": 1, "[ice]": 2, "[frictionless]": 3, "[ice_coulomb]": 4,
    "[ice model][offset]": 5, "[estimated model][offset]": 6, "[switched model][offset]": 1,
}
"""Qualifiers -> shade step of :data:`_SHADES`; chosen so that the variants a study draws together differ."""

_SHADES: tuple[tuple[float, str], ...] = (
    (0.0, ""), (0.22, "o"), (-0.22, "s"), (0.36, "^"), (-0.34, "D"), (0.12, "v"), (-0.12, "P"),
)
"""(lightness shift, marker) per step: step 0 is the base itself (no marker)."""


@dataclass(frozen=True)
class Look:
    """How one curve is drawn: pass :meth:`kwargs` to ``Axes.plot``."""

    color: str
    linestyle: Any = "-"
    linewidth: float = 1.4
    marker: str | None = None
    label: str = ""

    def kwargs(self, markevery: Any = 0.1, **extra: Any) -> dict[str, Any]:
        """Keyword arguments for ``Axes.plot`` (a variant's marker every ``markevery`` of the curve)."""
        kw: dict[str, Any] = {"color": self.color, "ls": self.linestyle, "lw": self.linewidth, "label": self.label}
        if self.marker:
            kw.update(marker=self.marker, markevery=markevery, ms=3.5, mfc="white", mew=0.9)
        kw.update(extra)
        return kw


def _spec(name: str) -> ControllerSpec | None:
    try:
        return ControllerSpec.parse(name)
    except ValueError:
        return None


def _base_and_qualifiers(name: str) -> tuple[str, str, ControllerSpec | None]:
    """``(base, qualifier string, spec)``; a base of :data:`VARIANT_OF` resolves to its own base."""
    spec = _spec(name)
    if spec is None:
        return name, "", None
    quals = str(spec)[len(spec.base):]
    if spec.base in VARIANT_OF:
        base, _ = VARIANT_OF[spec.base]
        return base, f"[{spec.base}]{quals}", spec
    return spec.base, quals, spec


def _words(name: str) -> str:
    """A name without an entry in words: ``my_new_design`` -> ``my new design``."""
    return name.replace("_", " ").strip() or "unnamed"


def _model_words(model: str) -> str:
    """A prediction model in words: ``ice model``, ``estimated friction model``."""
    if model in ("estimated", "switched"):
        return _QUALIFIERS[model] + (" model" if model == "estimated" else "")
    s = SURFACES.get(model)
    return f"{(s.short or s.label) if s is not None else _words(model)} model"


def _option_words(option: str) -> str:
    if option in _QUALIFIERS:
        return _QUALIFIERS[option]
    if option in SURFACES:
        return _model_words(option)
    if option.startswith("N="):
        return f"horizon N = {option[2:]}"
    bounds = [b.split("<=", 1) for b in option.split(",")]
    if all(len(b) == 2 for b in bounds):
        parts = []
        for q, v in bounds:
            what, unit = _BOUNDS.get(q.strip(), (_words(q.strip()), ""))
            parts.append(f"{what} bound {v.strip()}" + (f" {unit}" if unit else ""))
        return " and ".join(parts)
    return _words(option.replace("=", " = "))


def label(name: str, capitalise: bool = False) -> str:
    """A controller in words: ``NMPC (RTI), ice model``, ``reaction-wheel LQR behind the delay/offset estimator``.

    Parameters
    ----------
    name
        A controller name (``base[qualifier]...``, :class:`twr.controller_spec.ControllerSpec`).
    capitalise
        Capitalise the first letter (a legend entry or a table cell that starts a sentence).
    """
    spec = _spec(name)
    if spec is None:
        text = _words(name)
    else:
        base = spec.base
        parts: list[str] = []
        if base in VARIANT_OF:
            base, words = VARIANT_OF[base]
            parts.append(words)
        s = CONTROLLERS.get(base)
        text = s.label if s is not None else _words(base)
        if spec.model is not None:
            parts.append(_model_words(spec.model))
        parts += [_option_words(o) for o in spec.options]
        if spec.estimator == OFFSET:
            parts.append("offset-free state from the traction EKF")
        if parts:
            text += ", " + ", ".join(parts)
        if spec.estimator == ESTIMATED:
            text += " behind the delay/offset estimator"
    return text[:1].upper() + text[1:] if capitalise else text


def _shade(hex_color: str, shift: float) -> str:
    r, g, b = (int(hex_color[i:i + 2], 16) / 255 for i in (1, 3, 5))
    h, lum, s = colorsys.rgb_to_hls(r, g, b)
    lum = min(0.72, max(0.12, lum + shift * (1 - lum) if shift > 0 else lum * (1 + shift)))
    r, g, b = colorsys.hls_to_rgb(h, lum, s)
    return "#{:02X}{:02X}{:02X}".format(*(round(255 * c) for c in (r, g, b)))


def _variant_step(qualifiers: str) -> int:
    if not qualifiers:
        return 0
    if qualifiers in _VARIANT_STEP:
        return _VARIANT_STEP[qualifiers]
    return 1 + zlib.crc32(qualifiers.encode()) % (len(_SHADES) - 1)


def _base_color(base: str) -> str:
    s = CONTROLLERS.get(base)
    return s.color if s is not None else FALLBACK_COLORS[zlib.crc32(base.encode()) % len(FALLBACK_COLORS)]


def color(name: str) -> str:
    """Colour of a controller: its base's, shaded for a variant; a stable fallback for an unknown name."""
    base, quals, _ = _base_and_qualifiers(name)
    shift, _m = _SHADES[_variant_step(quals)]
    c = _base_color(base)
    return c if shift == 0 else _shade(c, shift)


def marker(name: str) -> str | None:
    """The marker of a variant (``None`` for a base controller)."""
    _, quals, _ = _base_and_qualifiers(name)
    return _SHADES[_variant_step(quals)][1] or None


def surface_linestyle(surface: str) -> Any:
    """Line style of a surface (a course: dash-dotted; unknown: solid)."""
    if surface in SURFACES:
        return SURFACES[surface].linestyle
    if surface.startswith("course"):
        return SURFACES["course"].linestyle
    return "-"


def linestyle(name: str, surface: str | None = None) -> Any:
    """Line style of a controller's curve: its surface's if the panel mixes surfaces, else solid."""
    return "-" if surface is None else surface_linestyle(surface)


def look(controller: str, surface: str | None = None, linewidth: float = 1.4,
         label_text: str | None = None) -> Look:
    """Colour, line style, width, marker and label of one curve.

    Parameters
    ----------
    controller
        The controller's name.
    surface
        Give it when the panel mixes surfaces (the line style tells them apart); ``None``: solid.
    linewidth
        Line width (draw the widest first where curves coincide).
    label_text
        Legend text (default: :func:`label`, with the surface if given).
    """
    text = label_text if label_text is not None else (
        label(controller, capitalise=True) + ("" if surface is None else f", {surface_label(surface)}"))
    return Look(color(controller), linestyle(controller, surface), linewidth, marker(controller), text)


def surface_label(name: str) -> str:
    """Display name of a surface (a course ``course_x``: ``course x``)."""
    if name in SURFACES:
        return SURFACES[name].label
    return _words(name)


def reading_label(name: str) -> str:
    """Display name of a reading of Table 1."""
    return READINGS.get(name, _words(name) + " reading")
