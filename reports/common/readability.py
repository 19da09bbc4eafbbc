"""Whether a report reads well: the rules of its text, checked on the words a reader sees.

:func:`text_problems` reads the text extracted from a PDF (one string per page) and lists what breaks the
rules: module names (``twr.dynamics``), code file paths (``.py``), issue numbers, placeholder or exception
text (``-°``, ``None``, ``nan``, ``Traceback``, ``Error:``), code names (``reduced_friction_rw``), and a page 1
without an abstract of at most about :data:`reports.common.pdf.ABSTRACT_MAX_WORDS` words.  A "How to
reproduce" appendix may name sessions and files: from its heading on, only the placeholder and exception rules
apply.  :func:`header_problems` checks the tables the builder laid out: no header word is wider than its
column, so none is split across lines.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

from reportlab.pdfbase.pdfmetrics import stringWidth

from reports.common.pdf import ABSTRACT_MAX_WORDS, CELL_PADDING, TableInfo, header_words

__all__ = ["Rule", "RULES", "text_problems", "abstract_words", "header_problems", "extract_pages"]


@dataclass(frozen=True)
class Rule:
    """A pattern that must not occur in a report's text, and what it means."""

    name: str
    pattern: re.Pattern[str]
    meaning: str
    in_reproduce_appendix: bool = False
    """Whether it applies in the "How to reproduce" appendix too."""


RULES: tuple[Rule, ...] = (
    Rule("module name", re.compile(r"\b(?:twr|study|mpc|reports)\.(?!(?:json|npz|pdf|parquet|toml|csv|log|yaml)\b)"
                                   r"[A-Za-z_]\w*"), "a module name in the text"),
    Rule("code path", re.compile(r"[\w./-]*\w\.py\b"), "a path of the code"),
    Rule("issue number", re.compile(r"\bissues?\s*#?\s*\d+", re.IGNORECASE), "an issue number"),
    Rule("placeholder unit", re.compile(r"(?<![\w)])[-\u2212\u2013]\s?(?:°|deg\b)"), "a dash where a value is missing, "
         "followed by its unit", True),
    Rule("None", re.compile(r"\bNone\b"), "Python's None", True),
    Rule("nan", re.compile(r"(?<![\w.])nan(?!\w)|[=:(]\s?NaN\b"), "a NaN printed as a number (the word NaN in "
         "a sentence is fine)", True),
    Rule("traceback", re.compile(r"Traceback"), "a traceback", True),
    Rule("exception", re.compile(r"\b\w*Error:"), "an exception message", True),
    Rule("code name", re.compile(r"\b[a-z][a-z0-9]+(?:_[a-z0-9]+)*_[a-z][a-z0-9]+\b"),
         "a code name (snake_case) instead of words"),
)
"""The rules of :func:`text_problems`."""

_REPRODUCE = re.compile(r"^\s*(?:Appendix [A-Z]:?\s*)?How to reproduce", re.MULTILINE)
_ABSTRACT = re.compile(r"^\s*Abstract\s*$", re.MULTILINE)
_FIRST_SECTION = re.compile(r"^\s*1\.?\s+[A-Z][A-Za-z]")


def abstract_words(page1: str) -> int | None:
    """Words of the abstract on page 1: from the line ``Abstract`` to the first section (``1 Introduction``).

    ``None`` if page 1 has no ``Abstract`` line or the first section does not start on page 1 (the abstract
    would then not end there).
    """
    m = _ABSTRACT.search(page1)
    if m is None:
        return None
    lines = page1[m.end():].splitlines()
    for i, line in enumerate(lines):
        if _FIRST_SECTION.match(line):
            return len(re.findall(r"[A-Za-z0-9][\w'.,%/=+-]*", "\n".join(lines[:i])))
    return None


def text_problems(pages: Sequence[str]) -> list[str]:
    """Every break of the rules in a report's text (one string per page); empty if it reads well.

    Each problem names its rule, the page and the offending words in their context.
    """
    problems = []
    if not pages:
        return ["the report has no page"]
    n = abstract_words(pages[0])
    if n is None:
        problems.append("page 1: no abstract (an 'Abstract' heading followed by the numbered sections)")
    elif n > ABSTRACT_MAX_WORDS:
        problems.append(f"page 1: the abstract has {n} words (at most about {ABSTRACT_MAX_WORDS})")
    in_appendix = False
    for p, page in enumerate(pages, start=1):
        m = None if in_appendix else _REPRODUCE.search(page)
        cut = 0 if in_appendix else (m.start() if m is not None else len(page))
        for rule in RULES:
            parts = [page[:cut], page[cut:]] if rule.in_reproduce_appendix else [page[:cut]]
            for part in parts:
                for hit in rule.pattern.finditer(part):
                    a, b = max(0, hit.start() - 30), min(len(part), hit.end() + 30)
                    context = " ".join(part[a:b].split())
                    problems.append(f"page {p}: {rule.meaning} ({rule.name}: {hit.group(0)!r} in '...{context}...')")
        in_appendix = in_appendix or m is not None
    return problems


def header_problems(tables: Sequence[TableInfo]) -> list[str]:
    """Header words wider than their column (ReportLab would split them across lines)."""
    out = []
    for t in tables:
        for cell, width in zip(t.header, t.widths, strict=True):
            room = width - 2 * CELL_PADDING
            for word in header_words(cell):
                w = stringWidth(word, t.header_font, t.header_size)
                if w > room + 1e-6:
                    out.append(f"table {t.number}: header word {word!r} ({w:.1f} pt) is wider than its column "
                               f"({room:.1f} pt): it is split across lines")
    return out


def extract_pages(pdf_path: str) -> list[str]:
    """The text of each page of a PDF (pypdf)."""
    from pypdf import PdfReader

    return [page.extract_text() or "" for page in PdfReader(pdf_path).pages]
