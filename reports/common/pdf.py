"""The PDF builder (ReportLab) of every study report: the structure of a paper, tables and figures.

A :class:`Report` holds a title, an abstract on page 1 (:meth:`Report.abstract`, at most about
:data:`ABSTRACT_MAX_WORDS` words), numbered sections (:meth:`Report.section`, :meth:`Report.subsection`) and,
after :meth:`Report.appendices`, lettered appendices; :meth:`Report.heading` adds an unnumbered heading (the
renderers written before the numbered sections use it).  Every paragraph, bullet, caption and table cell
passes through a :class:`reports.common.text.Glossary`, so each abbreviation is defined at its first use in
running text (table cells and headings stay short: they are not where a reader meets a word first).

Tables: column widths are measured from the header words (:func:`column_widths`): a header wraps at spaces
only, never inside a word (its font shrinks a little if a table has too many columns).  Figures: a Matplotlib
figure is drawn once, at :data:`FIGURE_DPI`, cropped to its ink from that same drawing (:func:`rasterise`), and
embedded as raw pixels compressed once (no PNG encoding and decoding, no ASCII85), where
``savefig(dpi=200, bbox_inches="tight")`` drew it twice into a PNG that ReportLab then decoded and re-encoded.

:meth:`Report.write` renders into a temporary file and renames it into place, so a failed run never leaves a
half-written PDF.
"""

from __future__ import annotations

import html
import logging
import os
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from reportlab import rl_config
from reportlab.lib import colors
from reportlab.lib.pagesizes import A4
from reportlab.lib.styles import ParagraphStyle, getSampleStyleSheet
from reportlab.lib.units import cm
from reportlab.lib.utils import ImageReader
from reportlab.pdfbase.pdfmetrics import stringWidth
from reportlab.platypus import (
    Flowable,
    KeepTogether,
    PageBreak,
    Paragraph,
    Preformatted,
    SimpleDocTemplate,
    Spacer,
    Table,
    TableStyle,
)

from reports.common.text import Glossary

__all__ = ["Report", "TableInfo", "column_widths", "header_words", "breakable_header", "rasterise", "PAGE_WIDTH",
           "FIGURE_DPI", "ABSTRACT_MAX_WORDS", "CELL_PADDING"]

log = logging.getLogger(__name__)

_STYLES = getSampleStyleSheet()
_BODY = ParagraphStyle("body", parent=_STYLES["BodyText"], fontSize=9.5, leading=12.5, spaceAfter=5)
_ABSTRACT = ParagraphStyle("abstract", parent=_BODY, leftIndent=0.6 * cm, rightIndent=0.6 * cm, alignment=4)
_SMALL = ParagraphStyle("small", parent=_BODY, fontSize=7.5, leading=9.5)
_CAPTION = ParagraphStyle("caption", parent=_BODY, fontSize=8.5, leading=10.5, textColor=colors.HexColor("#333333"))
_CELL = ParagraphStyle("cell", parent=_BODY, fontSize=7.5, leading=9, spaceAfter=0)
_CELL_HEAD = ParagraphStyle("cellhead", parent=_CELL, fontName="Helvetica-Bold", splitLongWords=0)
_CODE = ParagraphStyle("code", parent=_STYLES["Code"], fontSize=7.5, leading=9)
# headings stay with what follows them: none is left alone at the foot of a page
_H1 = ParagraphStyle("h1", parent=_STYLES["Heading2"], keepWithNext=1)
_H2 = ParagraphStyle("h2", parent=_STYLES["Heading3"], keepWithNext=1)
_HEADINGS = (_H1.name, _H2.name)

PAGE_WIDTH = A4[0] - 3.6 * cm
"""Width of the text block (pt)."""
FIGURE_DPI = 150
"""Resolution of the embedded figures (a figure is drawn about page-wide: ~150 dpi on paper)."""
ABSTRACT_MAX_WORDS = 250
"""At most about this many words in an abstract (a longer one is logged; the report text test fails on it)."""
CELL_PADDING = 3.0
"""Left and right padding of a table cell (pt)."""
_HEADER_SIZES = (7.5, 7.0, 6.5, 6.0)
"""Header font sizes tried, largest first, until the header words fit the page."""
_BODY_WORD_CAP = 0.3
"""A body cell's longest word widens its column up to this fraction of the page (longer ones may wrap)."""
_LONG_HEADER_WORD = 0.12
"""A header word wider than this fraction of the page may break after its slashes (:func:`breakable_header`)."""
_TIGHT_PAD_IN = 0.04
"""White margin kept around a figure's tight bounding box (inches)."""


@dataclass(frozen=True)
class TableInfo:
    """What the builder decided for one table (the report text test checks the header words against it)."""

    number: int
    header: tuple[str, ...]
    widths: tuple[float, ...]
    header_font: str
    header_size: float


def header_words(cell: str) -> list[str]:
    """The words of a header cell as printed (markup removed, ``<br/>`` a break, entities decoded)."""
    text = re.sub(r"<br\s*/?>", " ", str(cell))
    text = html.unescape(re.sub(r"<[^>]*>", "", text))
    return text.split()


def breakable_header(cell: str, font: str = "Helvetica-Bold", size: float = 7.5,
                     longest: float = _LONG_HEADER_WORD * PAGE_WIDTH) -> str:
    """A header cell whose overlong slash-joined words (``a/b/c``, wider than ``longest``) may break after a slash.

    A space after each slash is the only break a standard PDF font allows (it has no zero-width space).
    """
    def split(m: re.Match[str]) -> str:
        word = m.group(0)
        return word.replace("/", "/ ") if "/" in word and stringWidth(word, font, size) > longest else word

    return re.sub(r"(?<![<\w])[^\s<>]+", split, str(cell)) if "/" in str(cell) else str(cell)


def _word_width(cell: str, font: str, size: float) -> float:
    return max((stringWidth(w, font, size) for w in header_words(cell)), default=0.0)


def _fit(minimum: Sequence[float], wanted: Sequence[float], total: float) -> list[float] | None:
    """Widths summing to ``total``: each at least its minimum, the rest shared in proportion to ``wanted``."""
    if sum(minimum) > total + 1e-6:
        return None
    fixed: dict[int, float] = {}
    while True:
        free = [i for i in range(len(wanted)) if i not in fixed]
        room = total - sum(fixed.values())
        share = sum(wanted[i] for i in free)
        widths = {i: room * wanted[i] / share if share > 0 else room / max(len(free), 1) for i in free}
        short = [i for i in free if widths[i] < minimum[i]]
        if not short:
            widths.update(fixed)
            return [widths[i] for i in range(len(wanted))]
        for i in short:
            fixed[i] = minimum[i]


def column_widths(header: Sequence[str], rows: Sequence[Sequence[Any]], weights: Sequence[float] | None = None,
                  total: float = PAGE_WIDTH, font: str = "Helvetica-Bold",
                  body_font: str = "Helvetica", body_size: float = 7.5) -> tuple[list[float], float, bool]:
    """Column widths in which no header word is split, and the header font size that allows it.

    Each column is at least as wide as its longest header word (plus the cell padding) and, as far as the page
    allows, its longest body word (up to :data:`_BODY_WORD_CAP` of the page; where not all fit, every body word
    is capped at the same, largest feasible width); the rest of the width is shared in proportion to
    ``weights`` (equal if ``None``).  If the header words do not fit at 7.5 pt, 7, 6.5 and 6 pt
    are tried.

    Returns
    -------
    widths, header_size, fits
        ``fits`` is False if even 6 pt headers do not fit (then the widths are ``weights`` scaled to the page).
    """
    n = len(header)
    wanted = list(weights) if weights is not None else [1.0] * n
    if len(wanted) != n:
        raise ValueError(f"a table with {n} columns was given {len(wanted)} column widths")
    pad = 2 * CELL_PADDING + 1.0
    body = [0.0] * n
    for row in rows:
        for j, c in enumerate(list(row)[:n]):
            if c is not None:
                body[j] = max(body[j], min(_word_width(str(c), body_font, body_size) + pad, _BODY_WORD_CAP * total))
    for size in _HEADER_SIZES:
        head = [_word_width(h, font, size) + pad for h in header]
        if _fit(head, wanted, total) is None:
            continue
        # the body words as far as the page allows: the largest cap on them that still fits (bisection)
        lo, hi = 0.0, max(body, default=0.0)
        for _ in range(30):
            cap = 0.5 * (lo + hi)
            if _fit([max(h, min(b, cap)) for h, b in zip(head, body, strict=True)], wanted, total) is None:
                hi = cap
            else:
                lo = cap
        widths = _fit([max(h, min(b, lo)) for h, b in zip(head, body, strict=True)], wanted, total)
        assert widths is not None  # lo = 0 is the header minimum, which fits
        return widths, size, True
    scale = total / sum(wanted)
    return [w * scale for w in wanted], _HEADER_SIZES[-1], False


class _Raster(Flowable):
    """An RGB pixel array drawn at a given size (ReportLab compresses it once, losslessly)."""

    def __init__(self, pixels: np.ndarray, width: float, height: float) -> None:
        super().__init__()
        from PIL import Image as PILImage

        self._image = ImageReader(PILImage.fromarray(np.ascontiguousarray(pixels)))
        self.width, self.height = width, height

    def wrap(self, availWidth: float, availHeight: float) -> tuple[float, float]:
        return self.width, self.height

    def draw(self) -> None:
        self.canv.drawImage(self._image, 0, 0, self.width, self.height)


def _outside(fig: Any, renderer: Any) -> bool:
    """Whether a legend or a figure text lies (partly) outside the canvas (cheap: a few extents)."""
    w, h = fig.canvas.get_width_height()
    artists = [*fig.legends, *fig.texts, *(a.get_legend() for a in fig.axes), *(a.title for a in fig.axes)]
    for artist in artists:
        if artist is None or not artist.get_visible() or (hasattr(artist, "get_text") and not artist.get_text()):
            continue
        box = artist.get_window_extent(renderer)
        if box.x0 < -0.5 or box.y0 < -0.5 or box.x1 > w + 0.5 or box.y1 > h + 0.5:
            return True
    return False


def rasterise(fig: Any, dpi: float = FIGURE_DPI) -> np.ndarray:
    """The figure's pixels (RGB, ``dpi``), cropped to what is drawn plus a small margin, from one drawing.

    The crop is found in the pixels (the box of everything that is not white), so the figure is drawn once.
    Where something would be cut off (ink at the canvas edge, a legend or text outside the canvas), the figure
    is saved with ``bbox_inches="tight"`` instead (two drawings), which grows the canvas to hold it.
    """
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig.set_dpi(dpi)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    rgb = np.asarray(canvas.buffer_rgba())[:, :, :3]
    ink = np.any(rgb < 250, axis=2)
    rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
    if rows.size == 0:
        return rgb.copy()
    h_px, w_px = ink.shape
    if rows[0] == 0 or cols[0] == 0 or rows[-1] == h_px - 1 or cols[-1] == w_px - 1 or \
            _outside(fig, canvas.get_renderer()):
        from PIL import Image as PILImage

        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight", pad_inches=_TIGHT_PAD_IN)
        buf.seek(0)
        return np.asarray(PILImage.open(buf).convert("RGB"))
    pad = int(round(_TIGHT_PAD_IN * dpi))
    y0, y1 = max(0, rows[0] - pad), min(h_px, rows[-1] + 1 + pad)
    x0, x1 = max(0, cols[0] - pad), min(w_px, cols[-1] + 1 + pad)
    return rgb[y0:y1, x0:x1].copy()


class Report:
    """Accumulate a paper's parts (abstract, sections, paragraphs, tables, figures); write them as one PDF.

    Parameters
    ----------
    title
        The title (page 1 and every page's footer).
    subtitle
        A line under the title (authors' line: what was run, the build).
    glossary
        Defines abbreviations at their first use (default: a new :class:`reports.common.text.Glossary`);
        pass ``Glossary({})`` to define none.
    """

    def __init__(self, title: str, subtitle: str = "", glossary: Glossary | None = None) -> None:
        self.title = title
        self.glossary = glossary if glossary is not None else Glossary()
        self._story: list[Any] = [Paragraph(title, _STYLES["Title"])]
        if subtitle:
            self._story.append(Paragraph(subtitle, ParagraphStyle("sub", parent=_BODY, alignment=1)))
        self._figures = 0
        self._tables = 0
        self._section: list[int] = []
        self._appendix = False
        self.abstract_words: int | None = None
        """Words in the abstract (``None``: the report has no :meth:`abstract`)."""
        self.tables: list[TableInfo] = []
        """Every table's header and column widths, in order."""
        self.problems: list[str] = []
        """What the builder noticed but could not fix (an abstract too long, header words wider than the page)."""
        self.attachments: dict[str, bytes] = {}
        """Files written beside the PDF by :meth:`write` (name -> bytes), e.g. a README's figure as PNG."""
        self.timings: dict[str, float] = {"figures_cpu_s": 0.0, "figures_wall_s": 0.0}
        """CPU and wall time of drawing the figures and of :meth:`write` (for the benchmark; never in a PDF)."""

    # -- structure ------------------------------------------------------------
    def abstract(self, text: str) -> None:
        """The abstract: one paragraph under the title, on page 1 (at most about :data:`ABSTRACT_MAX_WORDS`)."""
        if self.abstract_words is not None:
            raise ValueError("a report has one abstract")
        if self._section or self._figures or self._tables:
            raise ValueError("the abstract comes before every section, table and figure (page 1)")
        text = self.glossary.define(text)
        words = len(re.sub(r"<[^>]*>", " ", text).split())  # as printed: abbreviations written out
        self.abstract_words = words
        if words > ABSTRACT_MAX_WORDS:
            self.problems.append(f"the abstract has {words} words (at most about {ABSTRACT_MAX_WORDS})")
            log.warning("%s: %s", self.title, self.problems[-1])
        self._story.append(Paragraph("Abstract", _H1))
        self._story.append(Paragraph(text, _ABSTRACT))

    def section(self, title: str) -> str:
        """A numbered section (``2 Method``; after :meth:`appendices`, ``Appendix B: ...``); returns its number."""
        n = (self._section[0] if self._section else 0) + 1
        self._section = [n]
        number = f"Appendix {chr(ord('A') + n - 1)}" if self._appendix else str(n)
        self._story.append(Paragraph(f"{number}{':' if self._appendix else ''} {title}", _H1))
        return number

    def subsection(self, title: str) -> str:
        """A numbered subsection of the current section (``2.3``, ``B.1``); returns its number."""
        if not self._section:
            raise ValueError(f"subsection {title!r} before any section")
        self._section = [self._section[0], (self._section[1] if len(self._section) > 1 else 0) + 1]
        top = chr(ord("A") + self._section[0] - 1) if self._appendix else str(self._section[0])
        number = f"{top}.{self._section[1]}"
        self._story.append(Paragraph(f"{number} {title}", _H2))
        return number

    def appendices(self) -> None:
        """From here on, sections are appendices (A, B, ...), after a page break."""
        if self._appendix:
            raise ValueError("appendices() was called twice")
        self._appendix = True
        self._section = []
        self._story.append(PageBreak())

    # -- content ------------------------------------------------------------
    def heading(self, text: str, level: int = 1) -> None:
        """An unnumbered heading (level 1 or 2); a numbered one is :meth:`section` / :meth:`subsection`."""
        self._story.append(Paragraph(text, _H1 if level == 1 else _H2))

    def paragraph(self, text: str, small: bool = False) -> None:
        """A paragraph; ReportLab's mini-markup (<b>, <i>, <sub>, <super>) is allowed."""
        self._story.append(Paragraph(self.glossary.define(text), _SMALL if small else _BODY))

    def bullets(self, items: Sequence[str]) -> None:
        """A bulleted list."""
        for item in items:
            self._story.append(Paragraph(self.glossary.define(item), _BODY, bulletText="\u2022"))

    def code(self, text: str) -> None:
        """Preformatted text (equations in ASCII, settings)."""
        self._story.append(Preformatted(text, _CODE))

    def table(self, header: Sequence[str], rows: Sequence[Sequence[Any]], caption: str = "",
              col_widths: Sequence[float] | None = None, highlight: dict[tuple[int, int], str] | None = None) -> None:
        """A table with a header row; ``highlight`` maps (row, col) of body cells to a colour.

        ``col_widths`` are relative weights; every column is widened to its longest header word (and, where
        the page allows, its longest body word), so a header never splits inside a word.
        """
        self._tables += 1
        caption_text = self.glossary.define(caption) if caption else ""
        body = [["" if c is None else str(c) for c in row] for row in rows]  # cells stay short
        header = [breakable_header(h, _CELL_HEAD.fontName, _CELL_HEAD.fontSize) for h in header]
        widths, size, fits = column_widths(header, body, col_widths, PAGE_WIDTH, _CELL_HEAD.fontName)
        if not fits:
            self.problems.append(f"table {self._tables}: its header words are wider than the page at "
                                 f"{_HEADER_SIZES[-1]:g} pt ({len(header)} columns)")
            log.warning("%s: %s", self.title, self.problems[-1])
        head = ParagraphStyle(f"cellhead{size:g}", parent=_CELL_HEAD, fontSize=size, leading=size + 1.5)
        self.tables.append(TableInfo(self._tables, tuple(str(h) for h in header), tuple(widths), head.fontName, size))
        data = [[Paragraph(str(h), head) for h in header]]
        data += [[Paragraph(c, _CELL) for c in row] for row in body]
        t = Table(data, colWidths=widths, repeatRows=1)
        style = [
            ("GRID", (0, 0), (-1, -1), 0.25, colors.HexColor("#999999")),
            ("BACKGROUND", (0, 0), (-1, 0), colors.HexColor("#e8e8e8")),
            ("VALIGN", (0, 0), (-1, -1), "TOP"),
            ("LEFTPADDING", (0, 0), (-1, -1), CELL_PADDING),
            ("RIGHTPADDING", (0, 0), (-1, -1), CELL_PADDING),
        ]
        for (r, c), colour in (highlight or {}).items():
            style.append(("BACKGROUND", (c, r + 1), (c, r + 1), colors.HexColor(colour)))
        t.setStyle(TableStyle(style))
        block: list[Any] = [t]
        if caption:
            block.insert(0, Paragraph(f"<b>Table {self._tables}.</b> {caption_text}", _CAPTION))
        # Small tables stay on one page; long ones may split (the header row repeats).
        self._story.extend([KeepTogether(self._take_headings() + block)] if len(rows) <= 12 else block)
        self._story.append(Spacer(1, 6))

    def figure(self, fig: Any, caption: str, width_fraction: float = 1.0) -> None:
        """Embed a Matplotlib figure (closed afterwards) with a numbered caption.

        The figure is drawn once at :data:`FIGURE_DPI` and cropped to its ink (:func:`rasterise`);
        it is shown ``width_fraction`` of the text width wide.
        """
        import matplotlib.pyplot as plt

        self._figures += 1
        c0, w0 = time.process_time(), time.perf_counter()
        try:
            pixels = rasterise(fig)
        finally:
            plt.close(fig)
        self.timings["figures_cpu_s"] += time.process_time() - c0
        self.timings["figures_wall_s"] += time.perf_counter() - w0
        width = PAGE_WIDTH * width_fraction
        img = _Raster(pixels, width, width * pixels.shape[0] / pixels.shape[1])
        text = self.glossary.define(caption)
        self._story.append(KeepTogether(self._take_headings()
                                        + [img, Paragraph(f"<b>Figure {self._figures}.</b> {text}", _CAPTION)]))
        self._story.append(Spacer(1, 8))

    def attach_figure(self, name: str, fig: Any, dpi: float) -> None:
        """Keep a Matplotlib figure as a PNG file ``name``, written beside the PDF by :meth:`write`.

        Call it before :meth:`figure` (which closes the figure).  ``name`` is a plain file name ending ``.png``.
        """
        import io

        if Path(name).name != name or not name.endswith(".png"):
            raise ValueError(f"an attachment is a plain file name ending in .png, got {name!r}")
        if name in self.attachments:
            raise ValueError(f"attachment {name!r} is attached twice")
        buf = io.BytesIO()
        # no date or software version in the file: the same figure gives the same bytes
        fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
        self.attachments[name] = buf.getvalue()

    def _take_headings(self) -> list[Any]:
        """Headings that end the story, removed from it, to go into the next block's KeepTogether.

        ReportLab's keepWithNext does not reach into a KeepTogether (a figure or a
        table), so a heading right before one would be left alone at a page foot.
        """
        taken: list[Any] = []
        while len(self._story) > 1 and isinstance(self._story[-1], Paragraph) and \
                self._story[-1].style.name in _HEADINGS:
            taken.insert(0, self._story.pop())
        return taken

    def page_break(self) -> None:
        self._story.append(PageBreak())

    # -- output -------------------------------------------------------------
    def write(self, path: str | os.PathLike[str]) -> Path:
        """Render to ``path`` atomically (temporary file, then rename), and each attachment beside it.

        The directory must exist: a report is written into its bundle's staging
        directory, and a vanished directory is an error, not something to recreate.
        Attachments (:meth:`attach_figure`) are written the same way, so the staging
        directory is published with the PDF and its figures together.
        """
        path = Path(path)
        if not path.parent.is_dir():
            raise FileNotFoundError(f"cannot write {path.name}: directory {path.parent} does not exist")
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        title = self.title

        def footer(canvas: Any, doc: Any) -> None:
            canvas.saveState()
            canvas.setFont("Helvetica", 7)
            canvas.drawString(1.8 * cm, 1.0 * cm, title)
            canvas.drawRightString(A4[0] - 1.8 * cm, 1.0 * cm, f"page {doc.page}")
            canvas.restoreState()

        c0, w0 = time.process_time(), time.perf_counter()
        a85 = rl_config.useA85
        try:
            rl_config.useA85 = 0  # binary image streams: ASCII85 makes them a quarter larger and slower to write
            doc = SimpleDocTemplate(str(tmp), pagesize=A4, leftMargin=1.8 * cm, rightMargin=1.8 * cm,
                                    topMargin=1.6 * cm, bottomMargin=1.6 * cm, title=title)
            doc.build(list(self._story), onFirstPage=footer, onLaterPages=footer)
            for name, data in self.attachments.items():
                part = path.with_name(f".{name}.{os.getpid()}.tmp")
                try:
                    part.write_bytes(data)
                    os.replace(part, path.with_name(name))
                finally:
                    if part.exists():
                        part.unlink()
            os.replace(tmp, path)
        finally:
            rl_config.useA85 = a85
            if tmp.exists():
                tmp.unlink()
        self.timings["write_cpu_s"] = time.process_time() - c0
        self.timings["write_wall_s"] = time.perf_counter() - w0
        return path
