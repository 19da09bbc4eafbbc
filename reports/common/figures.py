"""Figure helpers every renderer shares: time axes fitted to the transient, legends outside the data, panels of
at most five curves, coinciding curves found and named, and marks for falls and physically invalid runs.

A curve is a :class:`Trace` (a controller's signal over time and what its run record says: fell, physically
valid).  :func:`time_series_figure` draws traces on a time axis that ends where the last transient has settled
(:func:`transient_end`: the signal stays within a band of its final value), with a second panel for the whole
run where the run is much longer than that; :func:`legend_below` puts the legend under the axes;
:func:`split` keeps a panel to :data:`MAX_CURVES` curves.  :class:`Caption` builds the caption's words: what
to see, which curves coincide and why (:func:`coinciding_groups`), which runs fell, which runs left the model's
validity (never counted as a success).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from reports.common import style  # noqa: E402
from reports.common.text import and_list, num, violation_text  # noqa: E402

__all__ = [
    "RC",
    "MAX_CURVES",
    "Trace",
    "Coincidence",
    "Caption",
    "apply_rc",
    "settle_time",
    "transient_end",
    "split",
    "coinciding_pairs",
    "coinciding_groups",
    "draw_traces",
    "legend_below",
    "legend_beside",
    "mark_invalid_patch",
    "time_series_figure",
]

RC: dict[str, Any] = {"font.size": 8.5, "axes.grid": True, "grid.alpha": 0.3, "legend.fontsize": 7.5,
                      "legend.frameon": False, "figure.dpi": 100, "axes.spines.top": False,
                      "axes.spines.right": False}
"""Matplotlib settings of every report figure (:func:`apply_rc`)."""

MAX_CURVES = 5
"""At most about this many curves a panel (:func:`split`)."""

INVALID_ALPHA = 0.35
"""Opacity of a curve after its run left the model's validity."""

T = TypeVar("T")


def apply_rc() -> None:
    """Apply :data:`RC` to Matplotlib (each renderer calls it once)."""
    plt.rcParams.update(RC)


@dataclass(frozen=True)
class Trace:
    """One curve: a controller's signal over time and the outcome of its run.

    Parameters
    ----------
    name
        The controller's name (its colour and words come from :mod:`reports.common.style`).
    t, y
        Time (s) and the signal, of equal length.
    surface
        The run's surface; give it when a panel mixes surfaces (line style).
    label
        Legend text (default: the controller's words, and the surface's if given).
    fell, t_fall
        Whether and when the run fell (the record's ``fell`` and ``t_fall_s``).
    valid
        The record's ``physically_valid`` (``None``: not recorded).
    violations
        The record's ``validity_violations`` (``[{"name", "t_s"}]``).
    """

    name: str
    t: np.ndarray
    y: np.ndarray
    surface: str | None = None
    label: str | None = None
    fell: bool = False
    t_fall: float | None = None
    valid: bool | None = None
    violations: tuple[Mapping[str, Any], ...] = field(default=())

    def __post_init__(self) -> None:
        t, y = np.asarray(self.t, float), np.asarray(self.y, float)
        if t.ndim != 1 or y.shape != t.shape:
            raise ValueError(f"trace {self.name!r}: t and y must be 1-D of equal length, got {t.shape} and {y.shape}")
        if t.size == 0:
            raise ValueError(f"trace {self.name!r} has no samples")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "violations", tuple(self.violations))

    @classmethod
    def from_record(cls, name: str, t: Any, y: Any, record: Mapping[str, Any], surface: str | None = None,
                    label: str | None = None) -> Trace:
        """A trace with the outcome its run record gives (``fell``, ``t_fall_s``, ``physically_valid``, ...)."""
        return cls(name, np.asarray(t), np.asarray(y), surface, label, bool(record.get("fell", False)),
                   record.get("t_fall_s"), record.get("physically_valid"),
                   tuple(record.get("validity_violations") or ()))

    @property
    def invalid_from(self) -> float | None:
        """When the run first left the model's validity (``None``: valid, or not recorded)."""
        if self.valid is not False:
            return None
        times = [v.get("t_s") for v in self.violations if v.get("t_s") is not None]
        return min(times) if times else float(self.t[0])

    def legend(self) -> str:
        """Legend text with the outcome: ``(fell at 1.23 s)``, ``(physically invalid from 0.40 s)``."""
        text = self.label if self.label is not None else (
            style.label(self.name, capitalise=True) + ("" if self.surface is None else
                                                       f", {style.surface_label(self.surface)}"))
        notes = []
        if self.fell:
            notes.append(f"fell at {num(self.t_fall if self.t_fall is not None else self.t[-1], 2, 's')}")
        if self.invalid_from is not None:
            notes.append(f"physically invalid from {num(self.invalid_from, 2, 's')}")
        return text + (f" ({'; '.join(notes)})" if notes else "")


# --------------------------------------------------------------------------- #
# time axes fitted to the transient                                           #
# --------------------------------------------------------------------------- #

def settle_time(t: np.ndarray, y: np.ndarray, band: float = 0.02, atol: float = 0.0,
                final: float | None = None) -> float:
    """The time after which ``y`` stays within a band of its final value.

    The band is ``band`` times the largest deviation from the final value, plus ``atol`` (so a signal that is
    constant settles at once, and noise below ``atol`` is not a transient).

    Parameters
    ----------
    t, y
        The samples.
    band
        Relative half-width of the band (0.02: 2 % of the largest deviation).
    atol
        Absolute half-width added to it (in the signal's unit).
    final
        The final value (default: the last sample).
    """
    t, y = np.asarray(t, float), np.asarray(y, float)
    if t.size == 0:
        raise ValueError("settle_time of an empty signal")
    if not 0 <= band < 1 or atol < 0:
        raise ValueError(f"band must be in [0, 1) and atol >= 0, got band={band}, atol={atol}")
    ok = np.isfinite(y)
    if not ok.all():  # a signal that ends in NaN or inf never settles
        return float(t[-1])
    y_end = float(y[-1]) if final is None else float(final)
    dev = np.abs(y - y_end)
    width = band * float(np.max(dev)) + atol
    outside = np.flatnonzero(dev > width)
    if outside.size == 0:
        return float(t[0])
    i = int(outside[-1])
    return float(t[min(i + 1, t.size - 1)])


def transient_end(traces: Sequence[Trace], band: float = 0.02, atol: float = 0.0, margin: float = 0.3,
                  minimum: float = 0.0) -> float:
    """Where a time axis showing ``traces`` should end: the last settling (or fall), plus ``margin`` of it.

    A run that fell is shown to its fall.  The result is at least ``minimum`` and at most the longest trace.
    """
    if not traces:
        raise ValueError("transient_end of no trace")
    ends = []
    for tr in traces:
        if tr.fell:
            ends.append(float(tr.t_fall if tr.t_fall is not None else tr.t[-1]))
        else:
            ends.append(settle_time(tr.t, tr.y, band, atol))
    t0 = min(float(tr.t[0]) for tr in traces)
    t_max = max(float(tr.t[-1]) for tr in traces)
    end = t0 + (max(ends) - t0) * (1.0 + margin)
    return float(min(t_max, max(end, t0 + minimum, t0 + 1e-9)))


def split(items: Sequence[T], max_per_panel: int = MAX_CURVES) -> list[list[T]]:
    """``items`` in as few panels as hold at most ``max_per_panel`` each, as evenly filled as possible."""
    if max_per_panel < 1:
        raise ValueError(f"max_per_panel must be >= 1, got {max_per_panel}")
    items = list(items)
    if not items:
        return []
    n = math.ceil(len(items) / max_per_panel)
    size, extra = divmod(len(items), n)
    out, i = [], 0
    for k in range(n):
        j = i + size + (1 if k < extra else 0)
        out.append(items[i:j])
        i = j
    return out


# --------------------------------------------------------------------------- #
# coinciding curves                                                           #
# --------------------------------------------------------------------------- #

@dataclass(frozen=True)
class Coincidence:
    """Curves that lie on top of each other: their names, the largest difference and over how long."""

    names: tuple[str, ...]
    max_diff: float
    over_s: float


def _difference(a: Trace, b: Trace, t_max: float | None) -> tuple[float, float] | None:
    """Largest |a - b| over their common time (to ``t_max``) and that time's length; ``None`` if too short."""
    lo, hi = max(a.t[0], b.t[0]), min(a.t[-1], b.t[-1])
    if t_max is not None:
        hi = min(hi, t_max)
    w = (a.t >= lo) & (a.t <= hi + 1e-12)
    if np.count_nonzero(w) < 2:
        return None
    ta = a.t[w]
    yb = b.y[w] if (b.t.shape == a.t.shape and np.array_equal(b.t, a.t)) else np.interp(ta, b.t, b.y)
    return float(np.max(np.abs(a.y[w] - yb))), float(ta[-1] - ta[0])


def coinciding_pairs(traces: Sequence[Trace], tol: float, t_max: float | None = None) -> list[Coincidence]:
    """Every pair of traces that agree within ``tol`` over their common time (up to ``t_max``)."""
    out = []
    for i, a in enumerate(traces):
        for b in traces[i + 1:]:
            d = _difference(a, b, t_max)
            if d is not None and d[0] <= tol:
                out.append(Coincidence((a.name, b.name), d[0], d[1]))
    return out


def coinciding_groups(traces: Sequence[Trace], tol: float, t_max: float | None = None) -> list[Coincidence]:
    """Groups of two or more traces that agree pairwise within ``tol`` (each trace in one group at most).

    A trace joins the first group all of whose members it agrees with, so every pair in a group is within
    ``tol`` (agreement is not transitive: a group is never joined through a chain).
    """
    pairs = {(c.names[0], c.names[1]): c for c in coinciding_pairs(traces, tol, t_max)}

    def close(a: str, b: str) -> Coincidence | None:
        return pairs.get((a, b)) or pairs.get((b, a))

    groups: list[list[str]] = []
    for tr in traces:
        for g in groups:
            if all(close(tr.name, m) for m in g):
                g.append(tr.name)
                break
        else:
            groups.append([tr.name])
    out = []
    for g in groups:
        if len(g) < 2:
            continue
        links = [close(a, b) for i, a in enumerate(g) for b in g[i + 1:]]
        out.append(Coincidence(tuple(g), max(c.max_diff for c in links if c), min(c.over_s for c in links if c)))
    return out


# --------------------------------------------------------------------------- #
# drawing                                                                     #
# --------------------------------------------------------------------------- #

def draw_traces(ax: plt.Axes, traces: Sequence[Trace], t_end: float | None = None, widest_first: bool = True,
                mark_falls: bool = True, mark_invalid: bool = True) -> None:
    """Draw ``traces`` on ``ax`` in their controller's look.

    Where curves may coincide, the first is drawn widest (``widest_first``) so that one on top of another stays
    visible.  A fall is a cross at the last sample; the part of a run after it left the model's validity is
    drawn faded, with an open diamond where it left.
    """
    n = len(traces)
    for i, tr in enumerate(traces):
        lw = 1.1 + 1.3 * (n - 1 - i) / max(n - 1, 1) if widest_first else 1.4
        lk = style.look(tr.name, tr.surface, lw, tr.legend())
        w = np.ones(tr.t.size, bool) if t_end is None else tr.t <= t_end + 1e-12
        if not w.any():
            continue
        t, y = tr.t[w], tr.y[w]
        t_bad = tr.invalid_from if mark_invalid else None
        if t_bad is None or t_bad > t[-1]:
            ax.plot(t, y, **lk.kwargs())
        else:
            good = t <= t_bad
            ax.plot(t[good], y[good], **lk.kwargs())
            bad = t >= t_bad
            ax.plot(t[bad], y[bad], **lk.kwargs(label=None, alpha=INVALID_ALPHA))
            ax.plot([t_bad], [np.interp(t_bad, tr.t, tr.y)], "D", mfc="white", mec=lk.color, ms=5, mew=1.0)
        if mark_falls and tr.fell and (t_end is None or tr.t[-1] <= t_end + 1e-12):
            ax.plot(tr.t[-1], tr.y[-1], "x", color=lk.color, ms=7, mew=2)


def _handles(axes: Iterable[plt.Axes]) -> tuple[list[Any], list[str]]:
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab and not lab.startswith("_") and lab not in labels:
                handles.append(h)
                labels.append(lab)
    return handles, labels


def legend_below(fig: plt.Figure, axes: Iterable[plt.Axes] | None = None, ncol: int | None = None,
                 **kwargs: Any) -> Any:
    """One legend for the figure, under its axes (never over the data); needs the constrained layout."""
    handles, labels = _handles(fig.axes if axes is None else axes)
    if not handles:
        return None
    if ncol is None:
        longest = max(len(x) for x in labels)
        ncol = max(1, min(len(labels), 3 if longest < 28 else 2 if longest < 48 else 1))
    return fig.legend(handles, labels, loc="outside lower center", ncol=ncol, **kwargs)


def legend_beside(fig: plt.Figure, axes: Iterable[plt.Axes] | None = None, **kwargs: Any) -> Any:
    """One legend for the figure, to the right of its axes; needs the constrained layout."""
    handles, labels = _handles(fig.axes if axes is None else axes)
    if not handles:
        return None
    return fig.legend(handles, labels, loc="outside right upper", ncol=1, **kwargs)


def mark_invalid_patch(patch: Any) -> None:
    """Hatch and grey a bar or box of physically invalid runs (never shown as a success)."""
    patch.set_hatch("////")
    patch.set_alpha(INVALID_ALPHA + 0.2)
    patch.set_edgecolor("0.35")


def time_series_figure(traces: Sequence[Trace], ylabel: str, *, title: str | None = None, band: float = 0.02,
                       atol: float = 0.0, margin: float = 0.3, minimum: float = 0.0, tail: bool | None = None,
                       tail_ratio: float = 3.0, reference: float | None = 0.0, ylim: tuple[float, float] | None = None,
                       figsize: tuple[float, float] = (6.4, 3.6), decorate: Callable[[plt.Axes], None] | None = None,
                       ) -> tuple[plt.Figure, float]:
    """A time-series figure whose time axis is fitted to the transient, with the legend below.

    Parameters
    ----------
    traces
        At most :data:`MAX_CURVES` curves (use :func:`split` for more).
    ylabel
        The signal's axis label with its unit.
    title
        Panel title.
    band, atol, margin, minimum
        Of :func:`transient_end`.
    tail
        A second, lower panel with the whole run; ``None``: if the run is more than ``tail_ratio`` times
        longer than the fitted window.
    reference
        A thin black line at this value (``None``: none).
    ylim
        Limits of the signal axis.
    figsize
        Size (inches) of the whole figure.
    decorate
        Called with each axis after the curves (thresholds, bands).

    Returns
    -------
    fig, window
        The figure and the end of the fitted time axis (s), for the caption.
    """
    if not traces:
        raise ValueError("time_series_figure of no trace")
    if len(traces) > MAX_CURVES:
        raise ValueError(f"{len(traces)} curves in one panel (at most {MAX_CURVES}): split them with split()")
    window = transient_end(traces, band, atol, margin, minimum)
    t_max = max(float(tr.t[-1]) for tr in traces)
    t0 = min(float(tr.t[0]) for tr in traces)
    show_tail = (t_max - t0 > tail_ratio * (window - t0)) if tail is None else tail
    fig = plt.figure(figsize=figsize, layout="constrained")
    if show_tail:
        ax, az = fig.subplots(2, 1, gridspec_kw={"height_ratios": [2.2, 1]})
    else:
        ax, az = fig.subplots(1, 1), None
    draw_traces(ax, traces, t_end=window)
    ax.set_xlim(t0, window)
    ax.set_ylabel(ylabel)
    ax.set_xlabel("time (s)")
    if title:
        ax.set_title(title, fontsize=9)
    panels = [ax]
    if az is not None:
        draw_traces(az, traces)
        for a in az.get_lines():
            a.set_label("_tail")
        az.set_xlim(t0, t_max)
        az.axvspan(t0, window, color="0.92", lw=0, zorder=0)
        az.set_xlabel("time (s), whole run (shaded: the window above)")
        az.set_ylabel(ylabel)
        panels.append(az)
    for a in panels:
        if reference is not None:
            a.axhline(reference, color=style.REFERENCE_COLOR, lw=0.5)
        if ylim is not None:
            a.set_ylim(*ylim)
        if decorate is not None:
            decorate(a)
    legend_below(fig, [ax])
    return fig, window


# --------------------------------------------------------------------------- #
# captions                                                                    #
# --------------------------------------------------------------------------- #

class Caption:
    """The words of a figure caption: what it shows, what to see, and the notes a reader needs.

    Examples
    --------
    >>> Caption("Tilt from 10 deg on ice.").see("the reaction-wheel LQR settles first").text()
    'Tilt from 10 deg on ice. What to see: the reaction-wheel LQR settles first.'
    """

    def __init__(self, what: str) -> None:
        self._parts = [_sentence(what)]

    def see(self, text: str) -> Caption:
        """What the reader should see in it."""
        self._parts.append(_sentence("What to see: " + text))
        return self

    def note(self, text: str) -> Caption:
        """Any further sentence."""
        self._parts.append(_sentence(text))
        return self

    def window(self, window_s: float, duration_s: float, tail: bool) -> Caption:
        """The time axis: the first ``window_s`` of ``duration_s`` (and the lower panel with the whole run)."""
        if window_s < duration_s - 1e-9:
            self._parts.append(f"Time axis: the first {num(window_s, _digits(window_s), 's')} of the "
                               f"{num(duration_s, _digits(duration_s), 's')} run, where the transient is"
                               + ("; lower panel: the whole run." if tail else "."))
        return self

    def coinciding(self, groups: Sequence[Coincidence], what: str, reason: str | Mapping[tuple[str, ...], str],
                   unit: str = "") -> Caption:
        """Name the curves that lie on top of each other, and why (``reason``: one for all, or per group)."""
        for g in groups:
            why = reason if isinstance(reason, str) else reason.get(g.names, "")
            names = and_list([style.label(n) for n in g.names])
            self._parts.append(
                f"The {what} of the {names} coincide (within {num(g.max_diff, spec='.2g')}"
                + (f" {unit}" if unit else "") + f" over {num(g.over_s, 2, 's')})"
                + (f": {why}" if why else "") + ", so one curve hides the other (the wider is drawn first).")
        return self

    def falls(self, traces: Sequence[Trace]) -> Caption:
        """Say which runs fell (crosses), only if one did."""
        fell = [tr for tr in traces if tr.fell]
        if fell:
            self._parts.append("Crosses: falls (" + and_list(
                [f"{style.label(tr.name)} at {num(tr.t_fall if tr.t_fall is not None else tr.t[-1], 2, 's')}"
                 for tr in fell]) + ").")
        return self

    def invalid(self, traces: Sequence[Trace]) -> Caption:
        """Say which runs left the model's validity (faded after the open diamond), only if one did."""
        bad = [tr for tr in traces if tr.invalid_from is not None]
        if bad:
            self._parts.append(
                "Faded after an open diamond: physically invalid, not a result ("
                + "; ".join(f"{style.label(tr.name)}: {violation_text(tr.violations)}" for tr in bad) + ").")
        return self

    def text(self) -> str:
        """The caption."""
        return " ".join(p for p in self._parts if p)


def _sentence(text: str) -> str:
    text = text.strip()
    return text if not text or text[-1] in ".!?" else text + "."


def _digits(seconds: float) -> int:
    return 0 if seconds >= 10 else 1 if seconds >= 1 else 2
