"""The report helpers every renderer shares: numbers and words, styles, figure helpers, the PDF builder.

Closed forms where there is one (the settling time of an exponential), the builder's decisions checked against
ReportLab's own line breaking, and the colour palette checked under simulated colour-vision deficiencies.
"""

from __future__ import annotations

import colorsys
import itertools
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from reports.common import figures as F
from reports.common import style
from reports.common.pdf import CELL_PADDING, PAGE_WIDTH, Report, TableInfo, column_widths, rasterise
from reports.common.readability import header_problems
from reports.common.text import (
    ABBREVIATIONS,
    MISSING,
    NOT_SETTLED,
    Abbreviation,
    Glossary,
    and_list,
    header,
    num,
    pct,
    sig,
    unit_of,
    violation_text,
    with_unit,
)

# --------------------------------------------------------------------------- #
# numbers and words                                                           #
# --------------------------------------------------------------------------- #


def test_num_formats_numbers_and_never_prints_a_placeholder():
    assert num(1.23456) == "1.23"
    assert num(1.25, 1, "s") == "1.2 s"  # round half to even, as format() does
    assert num(12.5, 1, "°") == "12.5°"
    assert num(3, unit="runs") == "3 runs"
    assert num(np.int64(7)) == "7"
    assert num(True) == "yes" and num(np.bool_(False)) == "no"
    assert num(0.0123, spec=".2g") == "0.012"
    assert num(0.5, 2, signed=True) == "+0.50"
    assert num(float("inf")) == "unlimited" and num(-math.inf) == "minus unlimited"
    for missing in (None, float("nan"), np.float64("nan")):
        assert num(missing) == MISSING
        assert num(missing, 2, "°") == MISSING  # never "-°" or "nan°"
        assert num(missing, missing=NOT_SETTLED) == "not settled"
    assert sig(123456.0) == "1.23e+05" and sig(None, missing="did not fall") == "did not fall"
    assert pct(0.25) == "25.0 %" and pct(None) == MISSING


def test_units_from_record_keys():
    assert unit_of("settling_time_s") == "s"
    assert unit_of("max_relative_wheel_speed_rad_s") == "rad/s"  # the longer suffix wins
    assert unit_of("peak_rw_torque_Nm") == "N m"
    assert unit_of("frictionless_needed_impulse_Nms") == "N m s"
    assert unit_of("velocity_rms_error_mps") == "m/s"
    assert unit_of("fell") == ""
    assert with_unit({"t_fall_s": 1.234}, "t_fall_s") == "1.23 s"
    assert with_unit({}, "t_fall_s", missing="did not fall") == "did not fall"
    assert header("settling time", unit_of("settling_time_s")) == "settling time (s)" and header("fell") == "fell"


def test_and_list_and_violations_in_words():
    assert and_list([]) == "none" and and_list(["a"]) == "a" and and_list(["a", "b", "c"]) == "a, b and c"
    text = violation_text([{"name": "friction", "t_s": 0.5}, {"name": "wheel_speed", "t_s": None}])
    assert "more friction than the floor gives from 0.50 s" in text and "no-load speed" in text
    assert "_" not in violation_text(["lift_off"])


def test_glossary_defines_each_abbreviation_once_at_its_first_use():
    g = Glossary()
    first = g.define("The LQR and the RW.")
    assert first == "The linear-quadratic regulator (LQR) and the reaction wheel (RW)."
    assert g.define("Another LQR, two LMIs.") == "Another LQR, two linear matrix inequalities (LMIs)."
    assert g.defined == ["LQR", "RW", "LMI"]
    # a proper name is defined as "NAME (what it is)"
    assert g.define("solved by IPOPT.") == f"solved by IPOPT ({ABBREVIATIONS['IPOPT'].long})."


def test_glossary_respects_what_the_author_wrote_and_the_markup():
    g = Glossary()
    text = "a nonlinear model predictive control (NMPC) loop; <font size=6>NMPC</font>"
    assert g.define(text) == text  # written out by the author: counted, not repeated
    assert g.define("<b>EKF</b> again EKF") == "<b>extended Kalman filter (EKF)</b> again EKF"
    # a bracketed abbreviation that is not a definition is still defined, inside its brackets
    assert Glossary().define("the RW, NMPC (RTI) on ice") == \
        "the reaction wheel (RW), nonlinear model predictive control (NMPC) (real-time iteration, RTI) on ice"
    # whole words only, never inside a code-like token or a longer word
    assert Glossary().define("RWA, x_RW, RW2, /RW, LQRs.") == "RWA, x_RW, RW2, /RW, linear-quadratic regulators (LQRs)."
    assert Glossary({"QP": Abbreviation("QP", "quadratic program")}).define("a QP") == "a quadratic program (QP)"


# --------------------------------------------------------------------------- #
# styles                                                                      #
# --------------------------------------------------------------------------- #

STUDY_NAMES = (
    "baseline", "low_friction", "reaction_wheel", "robust", "lqr_nmpc_cost", "nmpc_ipopt", "nmpc_ipopt[N=10]",
    "nmpc_ipopt[N=25]", "nmpc_ipopt[max_iter=0]", "nmpc_rti", "nmpc_rti[N=10]", "nmpc_rti[N=25]", "nmpc_rti[N=50]",
    "nmpc_rti[est]", "nmpc_rti[faults]", "nmpc_rti[frictionless]", "nmpc_rti[ice]", "nmpc_rti[ice_coulomb]",
    "nmpc_rti[omega<=20,slip<=0.1]", "nmpc_rti[omega<=20]", "nmpc_rti_noterminal[N=10]", "reaction_wheel[est]",
    "traction_aware", "traction_aware[passive]", "nmpc_rti[ice model]", "nmpc_rti[estimated model]",
    "nmpc_rti[switched model]", "nmpc_rti[ice model][offset]", "nmpc_rti[estimated model][offset]",
    "nmpc_rti[switched model][offset]", "traction_aware[offset]", "rw_reduced", "rw_augmented", "drive_as_rw",
)
"""Controller names that appear in the studies' bundles (grepped from the five quick bundles)."""


def test_every_controller_name_has_words_and_a_colour():
    for name in STUDY_NAMES:
        text = style.label(name)
        assert "_" not in text and "[" not in text and "<=" not in text, (name, text)
        assert style.color(name).startswith("#") and len(style.color(name)) == 7
    assert style.label("reaction_wheel[est]") == "reaction-wheel LQR behind the delay/offset estimator"
    assert style.label("nmpc_rti[ice]") == "NMPC (RTI), ice model" == style.label("nmpc_rti[ice model]")
    assert style.label("baseline", capitalise=True) == "Baseline LQR"
    assert style.label("my_new_design[x=3]") == "my new design, x = 3"  # unknown names still in words


def test_base_controllers_have_distinct_colours_and_variants_their_base_hue():
    bases = [n for n in style.CONTROLLERS]
    assert len({style.color(n) for n in bases}) == len(bases)
    for name in STUDY_NAMES:
        spec_base = name.split("[", 1)[0]
        base = style.VARIANT_OF.get(spec_base, (spec_base, ""))[0]
        if name == base:
            assert style.marker(name) is None
            continue
        h_v = colorsys.rgb_to_hls(*_rgb(style.color(name)))[0]
        h_b = colorsys.rgb_to_hls(*_rgb(style.color(base)))[0]
        assert min(abs(h_v - h_b), 1 - abs(h_v - h_b)) < 0.02, name  # the base's hue
        assert style.color(name) != style.color(base) and style.marker(name) is not None, name
    # variants drawn together differ from each other (lightness and marker)
    for group in (["nmpc_rti", "nmpc_rti[ice]", "nmpc_rti[frictionless]", "nmpc_rti[ice_coulomb]"],
                  ["nmpc_rti[ice model]", "nmpc_rti[estimated model]", "nmpc_rti[switched model]"],
                  ["nmpc_rti[ice model][offset]", "nmpc_rti[estimated model][offset]",
                   "nmpc_rti[switched model][offset]", "nmpc_rti[ice model]"],
                  ["traction_aware", "traction_aware[passive]", "traction_aware[offset]"],
                  ["nmpc_rti", "nmpc_rti[est]"]):
        assert len({(style.color(n), style.marker(n)) for n in group}) == len(group), group


def test_unknown_names_get_a_stable_colour_in_any_process():
    code = "from reports.common.style import color; print(color('some_new_controller'), color('x[y]'))"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    outs = {subprocess.run([sys.executable, "-c", code], env={**env, "PYTHONHASHSEED": seed}, capture_output=True,
                           text=True, check=True).stdout for seed in ("1", "2")}
    assert len(outs) == 1
    assert outs.pop().split()[0] == style.color("some_new_controller")


def test_surfaces_by_line_style_controllers_solid():
    assert style.surface_linestyle("no_slip") == "-"
    assert style.surface_linestyle("ice") == "--"
    assert style.surface_linestyle("frictionless") == ":"
    assert style.surface_linestyle("course_new_one") == "-."  # a course without an entry: dash-dotted
    assert style.surface_linestyle("course_ice_patch") != style.surface_linestyle("course_ice_strip")
    assert style.linestyle("low_friction") == "-"
    assert style.look("baseline", "ice").linestyle == "--"
    assert style.look("baseline", "ice").label == "Baseline LQR, ice-like (Eq. 2)"
    assert "_" not in style.surface_label("course_ice_patch") + style.surface_label("course_new_one")
    assert style.reading_label("motor_side") == "motor-side reading" and style.reading_label("x_y") == "x y reading"


# Machado, Oliveira & Fernandes (2009), "A physiologically-based model for simulation of color vision
# deficiency", IEEE TVCG 15(6), severity 1.0 (linear RGB).
_CVD = {
    "protanopia": np.array([[0.152286, 1.052583, -0.204868], [0.114503, 0.786281, 0.099216],
                            [-0.003882, -0.048116, 1.051998]]),
    "deuteranopia": np.array([[0.367322, 0.860646, -0.227968], [0.280085, 0.672501, 0.047413],
                              [-0.011820, 0.042940, 0.968881]]),
    "tritanopia": np.array([[1.255528, -0.076749, -0.178779], [-0.078411, 0.930809, 0.147602],
                            [0.004733, 0.691367, 0.303900]]),
}


def _rgb(h: str) -> tuple[float, float, float]:
    return tuple(int(h[i:i + 2], 16) / 255 for i in (1, 3, 5))  # type: ignore[return-value]


def _lab(rgb_linear: np.ndarray) -> np.ndarray:
    """CIELAB (D65) of a linear sRGB colour."""
    xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]) @ rgb_linear
    xyz = xyz / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def _delta_e(a: str, b: str, matrix: np.ndarray | None) -> float:
    def lin(c: tuple[float, ...]) -> np.ndarray:
        c = np.asarray(c)
        return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)

    ca, cb = lin(_rgb(a)), lin(_rgb(b))
    if matrix is not None:
        ca, cb = np.clip(matrix @ ca, 0, 1), np.clip(matrix @ cb, 0, 1)
    return float(np.linalg.norm(_lab(ca) - _lab(cb)))


PANEL_GROUPS = {
    "beyond the paper": ["baseline", "low_friction", "reaction_wheel", "robust", "nmpc_rti", "nmpc_ipopt",
                         "lqr_nmpc_cost", "traction_aware"],
    "Section 5": ["reaction_wheel", "rw_reduced", "rw_augmented", "drive_as_rw"],
}
MIN_DELTA_E = 12.0
"""CIE76 colour difference two curves of one panel keep under every simulated deficiency (2.3 is one just
noticeable difference; lines need several)."""


@pytest.mark.parametrize("deficiency", [None, *_CVD])
def test_palette_stays_distinguishable_under_colour_vision_deficiencies(deficiency):
    matrix = None if deficiency is None else _CVD[deficiency]
    for group, names in PANEL_GROUPS.items():
        for a, b in itertools.combinations(names, 2):
            d = _delta_e(style.color(a), style.color(b), matrix)
            assert d >= MIN_DELTA_E, f"{group}: {a} and {b} differ by dE {d:.1f} under {deficiency or 'normal vision'}"


def test_the_palette_check_can_fail():
    # red and green are the classic pair a deuteranope cannot tell apart
    assert _delta_e("#D00000", "#00A000", None) > 50
    assert _delta_e("#D00000", "#8A8A00", _CVD["deuteranopia"]) < MIN_DELTA_E


# --------------------------------------------------------------------------- #
# figure helpers                                                              #
# --------------------------------------------------------------------------- #

def test_settle_time_of_an_exponential_against_its_closed_form():
    tau, dt = 0.1, 1e-3
    t = np.arange(0.0, 10.0 + dt / 2, dt)
    y = 10.0 * np.exp(-t / tau)
    # within 2 % of the largest deviation (10) from the final value (~0): exp(-t/tau) <= 0.02
    assert F.settle_time(t, y, 0.02) == pytest.approx(tau * math.log(50.0), abs=2 * dt)
    assert F.settle_time(t, np.full_like(t, 3.0)) == 0.0  # constant: settled at once
    assert F.settle_time(t, np.where(t < 5, 0.0, np.nan)) == t[-1]  # a signal ending in NaN never settles
    with pytest.raises(ValueError, match="band"):
        F.settle_time(t, y, band=1.5)


def test_transient_window_fits_the_transient_and_reaches_a_fall():
    t = np.linspace(0, 10, 10001)
    fast = F.Trace("baseline", t, np.exp(-t / 0.05))
    assert F.transient_end([fast], margin=0.3) == pytest.approx(1.3 * 0.05 * math.log(50), abs=3e-3)
    slow = F.Trace("robust", t, np.exp(-t / 1.0))
    assert F.transient_end([fast, slow], margin=0.0) == pytest.approx(math.log(50), abs=3e-3)
    fell = F.Trace("low_friction", t[:2001], np.linspace(10, 45, 2001), fell=True, t_fall=2.0)
    assert F.transient_end([fast, fell], margin=0.25) == pytest.approx(2.5)
    assert F.transient_end([fast], margin=0.0, minimum=1.0) == pytest.approx(1.0)


def test_split_keeps_panels_small_and_even():
    assert F.split(list(range(7))) == [[0, 1, 2, 3], [4, 5, 6]]
    assert [len(p) for p in F.split(list(range(11)))] == [4, 4, 3]
    assert F.split(list(range(5))) == [list(range(5))]
    assert F.split([]) == []


def test_coinciding_groups_are_cliques_within_the_tolerance():
    t = np.linspace(0, 1, 101)
    a = F.Trace("a", t, np.sin(t))
    b = F.Trace("b", t, np.sin(t) + 0.03)
    c = F.Trace("c", t, np.sin(t) + 0.06)  # within 0.05 of b, not of a
    d = F.Trace("d", t, np.cos(t))
    groups = F.coinciding_groups([a, b, c, d], tol=0.05)
    assert [g.names for g in groups] == [("a", "b")]
    assert groups[0].max_diff == pytest.approx(0.03) and groups[0].over_s == pytest.approx(1.0)
    pairs = F.coinciding_pairs([a, b, c, d], tol=0.05)
    assert {p.names for p in pairs} == {("a", "b"), ("b", "c")}
    # another sampling of the same curve coincides too (interpolated)
    t2 = np.linspace(0, 1, 37)
    assert F.coinciding_pairs([a, F.Trace("e", t2, np.sin(t2))], tol=1e-3)


def test_caption_names_falls_and_invalid_runs_only_when_there_are_some():
    t = np.linspace(0, 2, 201)
    ok = F.Trace("baseline", t, np.exp(-t))
    assert "Crosses" not in F.Caption("Tilt.").falls([ok]).invalid([ok]).text()
    fell = F.Trace("low_friction", t, t, fell=True, t_fall=2.0)
    bad = F.Trace("reaction_wheel", t, np.exp(-t), valid=False, violations=({"name": "friction", "t_s": 0.4},))
    text = (F.Caption("Tilt from 10 deg").see("the baseline settles").falls([ok, fell]).invalid([ok, bad])
            .coinciding([F.Coincidence(("baseline", "robust"), 0.01, 1.5)], "tilt responses", "the same gain", "deg")
            .window(0.5, 10.0, tail=True).text())
    assert "Crosses: falls (low-friction LQR at 2.00 s)." in text
    assert "reaction-wheel LQR: it needs more friction than the floor gives from 0.40 s" in text
    assert "coincide (within 0.01 deg over 1.50 s): the same gain" in text
    assert "the first 0.50 s of the 10 s run" in text and text.startswith("Tilt from 10 deg. What to see:")
    assert bad.legend().endswith("(physically invalid from 0.40 s)") and fell.legend().endswith("(fell at 2.00 s)")


def test_falls_are_crossed_and_invalid_runs_faded_from_their_first_violation():
    import matplotlib.pyplot as plt

    t = np.linspace(0, 2, 201)
    fell = F.Trace("low_friction", t, 10 + 20 * t, fell=True, t_fall=2.0)
    bad = F.Trace("reaction_wheel", t, np.exp(-t), valid=False, violations=({"name": "wheel_speed", "t_s": 0.5},))
    fig, ax = plt.subplots()
    F.draw_traces(ax, [fell, bad])
    crosses = [ln for ln in ax.lines if ln.get_marker() == "x"]
    assert len(crosses) == 1 and tuple(crosses[0].get_xydata()[0]) == (2.0, 50.0)
    faded = [ln for ln in ax.lines if ln.get_alpha() == F.INVALID_ALPHA]
    assert len(faded) == 1 and faded[0].get_xdata()[0] == pytest.approx(0.5)
    assert [ln.get_marker() for ln in ax.lines].count("D") == 1
    labels = [ln.get_label() for ln in ax.lines if not ln.get_label().startswith("_")]
    assert labels == ["Low-friction LQR (fell at 2.00 s)", "Reaction-wheel LQR (physically invalid from 0.50 s)"]
    bars = ax.bar([0], [1])
    F.mark_invalid_patch(bars[0])
    assert bars[0].get_hatch() == "////"
    plt.close(fig)


def _overlaps(a, b) -> bool:
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_time_series_figure_fits_its_axis_and_keeps_the_legend_off_the_data():
    t = np.linspace(0, 10, 5001)
    traces = [F.Trace(n, t, 10 * np.exp(-t / tau) * np.cos(8 * t)) for n, tau in
              (("baseline", 0.05), ("low_friction", 0.08), ("reaction_wheel", 0.1))]
    fig, window = F.time_series_figure(traces, "tilt (deg)")
    assert window == pytest.approx(F.transient_end(traces))
    assert window < 1.0  # a 0.1 s transient is not drawn on a 10 s axis
    assert len(fig.axes) == 2 and fig.axes[1].get_xlim()[1] == pytest.approx(10.0)  # the tail panel
    fig.canvas.draw()
    legend = fig.legends[0].get_window_extent()
    for ax in fig.axes:
        assert not _overlaps(legend, ax.get_window_extent()), "the legend covers an axis"
    fig.legends.clear()
    beside = F.legend_beside(fig, fig.axes[:1])
    fig.canvas.draw()
    assert not any(_overlaps(beside.get_window_extent(), ax.get_window_extent()) for ax in fig.axes)
    # the check can fail: a legend inside the axes overlaps it
    inside = fig.axes[0].legend(loc="upper right")
    fig.canvas.draw()
    assert _overlaps(inside.get_window_extent(), fig.axes[0].get_window_extent())
    with pytest.raises(ValueError, match="split"):
        F.time_series_figure(traces * 2, "tilt (deg)")


# --------------------------------------------------------------------------- #
# the PDF builder                                                             #
# --------------------------------------------------------------------------- #

def test_header_words_fit_their_columns_and_the_check_matches_reportlab():
    from reportlab.lib.styles import ParagraphStyle
    from reportlab.platypus import Paragraph

    header = ["controller", "surface", "frictionless scale", "settling time 2 % (s)", "Baseline"] + ["x"] * 8
    widths, size, fits = column_widths(header, [], [3, 1, 1, 1, 1] + [1] * 8)
    assert fits and sum(widths) == pytest.approx(PAGE_WIDTH)
    info = TableInfo(1, tuple(header), tuple(widths), "Helvetica-Bold", size)
    assert header_problems([info]) == []
    head = ParagraphStyle("h", fontName="Helvetica-Bold", fontSize=size, leading=size + 1.5)
    for cell, w in zip(header, widths, strict=True):
        p = Paragraph(cell, head)
        p.wrap(w - 2 * CELL_PADDING, 1e4)
        printed = [word for line in p.blPara.lines for word in line[1]]
        assert printed == cell.split(), cell  # ReportLab broke the lines at spaces only
    # the check can fail, and then ReportLab does split the word
    narrow = TableInfo(1, ("frictionless",), (30.0,), "Helvetica-Bold", 7.5)
    assert "frictionless" in header_problems([narrow])[0]
    p = Paragraph("frictionless", ParagraphStyle("h2", fontName="Helvetica-Bold", fontSize=7.5))
    p.wrap(30.0 - 2 * CELL_PADDING, 1e4)
    assert len(p.blPara.lines) > 1


def test_column_widths_shrink_the_header_font_before_splitting_and_say_when_they_cannot():
    many = ["characteristic"] * 10  # 9.1 of them fit the page at 7.5 pt, 10.4 at 6.5 pt
    widths, size, fits = column_widths(many, [])
    assert fits and size == 6.5
    assert header_problems([TableInfo(1, tuple(many), tuple(widths), "Helvetica-Bold", size)]) == []
    impossible = ["supercalifragilisticexpialidocious"] * 14
    widths, size, fits = column_widths(impossible, [])
    assert not fits
    rep = Report("t")
    rep.table(impossible, [["a"] * 14])
    assert rep.problems and "wider than the page" in rep.problems[0]
    with pytest.raises(ValueError, match="column widths"):
        column_widths(["a", "b"], [], [1.0])


def test_rasterise_crops_to_the_ink_like_savefig_and_cuts_nothing_off(tmp_path):
    import matplotlib.pyplot as plt
    from PIL import Image

    fig, ax = plt.subplots(figsize=(6.0, 3.0))
    ax.plot([0, 1], [0, 1])
    ax.set_xlabel("time (s)")
    fig.tight_layout()
    px = rasterise(fig, dpi=100)
    fig.savefig(tmp_path / "ref.png", dpi=100, bbox_inches="tight", pad_inches=0.04)
    ref = np.asarray(Image.open(tmp_path / "ref.png").convert("RGB"))
    # the same box as savefig's tight one, to within the text boxes' blank ascent and descent (8 px)
    assert px.shape[0] == pytest.approx(ref.shape[0], abs=8) and px.shape[1] == pytest.approx(ref.shape[1], abs=8)
    assert px.shape[1] < 600  # the white margin is cut
    ink = np.any(px < 250, axis=2)
    rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
    pad = 4  # 0.04 in at 100 dpi around the ink: the one-drawing path
    assert (rows[0], cols[0], px.shape[0] - 1 - rows[-1], px.shape[1] - 1 - cols[-1]) == (pad, pad, pad, pad)
    # an x label cut off at the canvas edge (no layout): savefig's tight box, which holds it
    fig, ax = plt.subplots(figsize=(6.0, 3.0))
    ax.set_xlabel("time (s)")
    ax.figure.subplots_adjust(bottom=0.02)
    assert rasterise(fig, dpi=100).shape[0] > 300  # the canvas grew below to hold the tick labels and the label
    # a legend outside the canvas: savefig's tight box instead, which grows the canvas to hold it
    ax.plot([0, 1], [1, 0], label="a curve")
    ax.legend(loc="center left", bbox_to_anchor=(1.3, 0.5))
    assert rasterise(fig, dpi=100).shape[1] > 600
    plt.close("all")
    # a blank figure is returned whole
    fig = plt.figure(figsize=(2, 1))
    assert rasterise(fig, dpi=100).shape == (100, 200, 3)
    plt.close(fig)


def test_report_structure_numbers_sections_and_letters_appendices(tmp_path):
    from reports.common.readability import abstract_words, extract_pages

    pypdf = pytest.importorskip("pypdf")
    del pypdf
    rep = Report("A title", "a subtitle")
    rep.abstract("We ask a question. The LQR answers it. " * 5)
    assert rep.section("Introduction") == "1"
    rep.paragraph("The LQR again, and an RW.")
    assert rep.subsection("Scope") == "1.1"
    assert rep.section("Method") == "2"
    rep.appendices()
    assert rep.section("Tables") == "Appendix A"
    assert rep.subsection("All runs") == "A.1"
    with pytest.raises(ValueError, match="one abstract"):
        rep.abstract("again")
    with pytest.raises(ValueError, match="twice"):
        rep.appendices()
    rep.table(["controller", "EKF"], [["the EKF", "1"]], caption="Cells stay short.")
    path = rep.write(tmp_path / "r.pdf")
    pages = extract_pages(str(path))
    assert "extended Kalman filter" not in "\n".join(pages) and "EKF" not in rep.glossary.defined
    assert abstract_words(pages[0]) == rep.abstract_words == 42  # 40 words, "LQR" written out at its first use
    text = "\n".join(pages)
    assert "linear-quadratic regulator (LQR) answers" in text and "The LQR again, and an reaction wheel (RW)." in text
    assert "Appendix A: Tables" in text and "A.1 All runs" in text
    late = Report("t")
    late.section("Introduction")
    with pytest.raises(ValueError, match="before every section"):
        late.abstract("too late")
    long = Report("t")
    long.abstract("word " * 300)
    assert long.abstract_words == 300 and "300 words" in long.problems[0]


def test_the_render_benchmark_refuses_bad_input(tmp_path, capsys):
    from reports.bench import main

    assert main(["no_such_report", str(tmp_path)]) == 2
    assert "no renderer for 'no_such_report'" in capsys.readouterr().err
    assert main(["robustness", str(tmp_path / "missing")]) == 2
    assert main(["robustness", str(tmp_path), "--repeat", "0"]) == 2


def test_an_attached_figure_is_written_beside_the_pdf_as_the_same_png_bytes(tmp_path):
    """attach_figure keeps a PNG of the given width that write() puts next to the PDF (in the same directory, so a
    bundle publishes both together); the same figure gives the same bytes; a path or a second use is an error."""
    import matplotlib.pyplot as plt

    def fig():
        f, ax = plt.subplots(figsize=(5.0, 2.0))
        ax.plot([0, 1], [0, 1])
        return f

    rep = Report("A title")
    f = fig()
    rep.attach_figure("main.png", f, dpi=200)
    rep.figure(f, "A line.")
    with pytest.raises(ValueError, match="twice"):
        rep.attach_figure("main.png", fig(), dpi=200)
    for bad in ("sub/main.png", "main.pdf"):
        with pytest.raises(ValueError, match="plain file name"):
            rep.attach_figure(bad, fig(), dpi=200)
    rep.write(tmp_path / "r.pdf")
    png = (tmp_path / "main.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert int.from_bytes(png[16:20], "big") == 1000  # 5 in at 200 dpi
    again = Report("A title")
    again.attach_figure("main.png", fig(), dpi=200)
    (tmp_path / "b").mkdir()
    again.write(tmp_path / "b" / "r.pdf")
    assert (tmp_path / "b" / "main.png").read_bytes() == png  # same machine, same test: bitwise
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    plt.close("all")


def test_plain_words_names_a_studys_words_for_readers():
    from reports.common.readability import text_problems
    from reports.common.text import plain_words

    raw = ("final true tilt -° (measured -°), RW - rad/s; below the no-load speed (twr.validity); checked "
           "(tests/test_rig.py); twr.rig.voltage_motor.drive_for documents it; motor_side/table1_rw; theta_dot 2 rad/s")
    out = plain_words(raw, {"motor_side": "motor-side"})
    assert out == ("final true tilt n/a (measured n/a), RW n/a; below the no-load speed; checked; the code "
                   "documents it; motor-side/Table 1's RW; theta' 2 rad/s")
    page = "A title\nAbstract\nWe ask.\n1 Introduction\n"
    assert text_problems([page, raw]) and text_problems([page, out]) == []
    assert plain_words("-3° and 12.5 deg stay") == "-3° and 12.5 deg stay"
