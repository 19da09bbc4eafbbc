"""The reports read well: the rules of a report's words, checked on the text a reader gets from the PDF.

Each quick report is rendered from its bundle, its text extracted (pypdf) and checked by
:func:`reports.common.readability.text_problems` (no module names, code paths, issue numbers, code names,
placeholders or exception text; page 1 holds an abstract of at most about 250 words) and its tables by
:func:`reports.common.readability.header_problems` (no header word split across lines).  The bundles are built
here with each study's ``--quick`` session, or read from ``$TWR_REPORT_BUNDLES`` (a directory of quick bundles,
e.g. ``reports/out`` after ``nox -s reports_quick``).

Today's reports break the rules: their checks are expected failures (strict, so the rewrite of each report must
flip its own).  The checker itself is tested on synthetic texts and documents, good and bad.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from reports.common.pdf import Report
from reports.common.readability import RULES, abstract_words, extract_pages, header_problems, text_problems

pytest.importorskip("pypdf", reason="the report text test needs pypdf (the 'test' extra)")

REPORTS = ("reproduce_paper", "lmi_study", "mpc_study", "robustness", "traction_study")
BUNDLES_ENV = "TWR_REPORT_BUNDLES"
ROOT = Path(__file__).resolve().parents[1]

GOOD_PAGE1 = (
    "A study of balancing on ice\n"
    "Abstract\n"
    "We ask whether a robot balances on ice. Three controllers were simulated from 10 deg; the reaction-wheel "
    "controller recovers in 0.52 s, the others fall. The model holds while the wheels stay on the ground.\n"
    "1 Introduction\n"
    "The paper designs three controllers.\n"
)


# --------------------------------------------------------------------------- #
# the checker                                                                 #
# --------------------------------------------------------------------------- #

def test_a_good_text_passes():
    assert text_problems([GOOD_PAGE1, "2 Method\nThe tilt rate theta dot and v_r, x_dot, K_f,M and T_M."]) == []
    assert abstract_words(GOOD_PAGE1) == 35  # counted by hand


@pytest.mark.parametrize(("bad", "rule"), [
    ("the model of twr.dynamics", "module name"),
    ("see study.claims for it", "module name"),
    ("in reports.common.pdf", "module name"),
    ("tested in tests/test_dynamics.py", "code path"),
    ("as asked in issue 11", "issue number"),
    ("see Issue #16", "issue number"),
    ("final true tilt -° (measured -°)", "placeholder unit"),
    ("tilt - deg", "placeholder unit"),
    ("settling time None s", "None"),
    ("overshoot nan %", "nan"),
    ("final tilt: NaN", "nan"),
    ("Traceback (most recent call last):", "traceback"),
    ("LinAlgError: Singular matrix", "exception"),
    ("Error: no such file", "exception"),
    ("reduced_friction_rw, all channels", "code name"),
    ("relative to motor_side, the outcomes", "code name"),
])
def test_each_rule_catches_its_break(bad, rule):
    problems = text_problems([GOOD_PAGE1, "2 Results\n" + bad])
    assert any(f"({rule}:" in p and "page 2" in p for p in problems), problems
    assert {r.name for r in RULES} >= {rule}


def test_words_that_look_like_a_break_but_are_not():
    fine = ("none of the runs fell; a nano-second; -5° is a tilt; a study. Then; the paper's Fig. 5; "
            "error: small; CasADi's RK4; 12.5 deg; v_r = 0; K_f,R; x_dot; a measurement with NaN entries; "
            "the bundle's study.json and metrics.json")
    assert text_problems([GOOD_PAGE1, fine]) == []


def test_page_one_must_hold_a_short_abstract():
    assert any("no abstract" in p for p in text_problems(["A title\nSummary\nsome bullets\n1 Introduction\n"]))
    runs_over = "A title\nAbstract\n" + "word " * 300 + "\nmore words\n"  # no section starts on page 1
    assert any("no abstract" in p for p in text_problems([runs_over, "1 Introduction"]))
    long = "A title\nAbstract\n" + "word " * 251 + "\n1 Introduction\n"
    assert any("251 words" in p for p in text_problems([long]))
    assert text_problems([]) == ["the report has no page"]


def test_the_reproduce_appendix_may_name_sessions_but_not_print_placeholders():
    appendix = ("Appendix D: How to reproduce\npython -m study.reproduce_paper --quick writes "
                "reports/out/reproduce_paper.pdf (study/reproduce_paper/session.py)")
    assert text_problems([GOOD_PAGE1, appendix]) == []
    assert any("(None:" in p for p in text_problems([GOOD_PAGE1, appendix + "\nsettling None"]))
    # the rules apply again before the appendix, on the same page
    assert any("(module name:" in p for p in text_problems([GOOD_PAGE1, "twr.x\n" + appendix]))


def _document(tmp_path: Path, bad: bool) -> tuple[Report, list[str]]:
    rep = Report("A title", "what was run")
    rep.abstract("We ask whether the LQR balances on ice. It does, from 10 deg, in 0.52 s.")
    rep.section("Introduction")
    rep.paragraph("The reaction-wheel LQR and the RW." + (" Module twr.dynamics; final tilt -°; None." if bad else ""))
    rep.table(["controller", "frictionless scale", "settling time (s)"],
              [["baseline LQR", "1", "0.52"], ["low-friction LQR", "2", "not settled"]], caption="Outcomes.")
    path = rep.write(tmp_path / ("bad.pdf" if bad else "good.pdf"))
    return rep, extract_pages(str(path))


def test_the_checks_pass_a_good_document_and_fail_a_bad_one(tmp_path):
    rep, pages = _document(tmp_path, bad=False)
    assert text_problems(pages) == [] and header_problems(rep.tables) == [] and rep.problems == []
    rep, pages = _document(tmp_path, bad=True)
    found = " ".join(text_problems(pages))
    for rule in ("module name", "placeholder unit", "None"):
        assert f"({rule}:" in found


# --------------------------------------------------------------------------- #
# the five quick reports                                                      #
# --------------------------------------------------------------------------- #

@pytest.fixture(scope="module")
def quick_bundle(tmp_path_factory):
    """``name -> bundle directory``: built once per module by ``python -m study.NAME --quick`` (or read)."""
    cache: dict[str, Path] = {}
    given = os.environ.get(BUNDLES_ENV)

    def get(name: str) -> Path:
        if name in cache:
            return cache[name]
        if given:
            bundle = Path(given) / name
            session = json.loads((bundle / "session.json").read_text(encoding="utf-8"))
            assert session.get("quick"), f"${BUNDLES_ENV}/{name} is not a --quick bundle"
        else:
            out = tmp_path_factory.mktemp(f"quick_{name}")
            env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONHASHSEED": "0",
                   "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
            subprocess.run([sys.executable, "-m", f"study.{name}", "--quick", "--out", str(out), "--no-progress"],
                           check=True, env=env, cwd=ROOT, stdout=subprocess.DEVNULL)
            bundle = out / name
        cache[name] = bundle
        return bundle

    return get


def report_problems(name: str, bundle: Path, tmp_path: Path) -> list[str]:
    """Every break of the rules in the report ``name`` rendered from ``bundle``."""
    from reports import render

    rep = render(name, bundle)
    pages = extract_pages(str(rep.write(tmp_path / f"{name}.pdf")))
    return text_problems(pages) + header_problems(rep.tables) + rep.problems


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="report rewrite pending (issue 16)")
@pytest.mark.parametrize("name", REPORTS)
def test_quick_report_reads_well(name, quick_bundle, tmp_path):
    problems = report_problems(name, quick_bundle(name), tmp_path)
    assert not problems, f"{name}: {len(problems)} problems:\n" + "\n".join(problems[:40])
