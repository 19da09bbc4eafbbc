"""The reports read well: the rules of a report's words, checked on the text a reader gets from the PDF.

Each quick report is rendered from its bundle, its text extracted (pypdf) and checked by
:func:`reports.common.readability.text_problems` (no module names, code paths, issue numbers, code names,
placeholders or exception text; page 1 holds an abstract of at most about 250 words) and its tables by
:func:`reports.common.readability.header_problems` (no header word split across lines).  The bundles are built
here with each study's ``--quick`` session, or read from ``$TWR_REPORT_BUNDLES`` (a directory of quick bundles,
e.g. ``reports/out`` after ``nox -s reports_quick``).

The reports not yet rewritten break the rules: their checks are expected failures (strict, so the rewrite of each
report must flip its own, by adding it to ``REWRITTEN``).  The checker itself is tested on synthetic texts and
documents, good and bad.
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


REWRITTEN = ("reproduce_paper", "lmi_study", "mpc_study")
"""The reports already rewritten to read well; the others' checks are strict expected failures until theirs is."""


@pytest.mark.slow
@pytest.mark.parametrize("name", [
    name if name in REWRITTEN else
    pytest.param(name, marks=pytest.mark.xfail(strict=True, reason="report rewrite pending (issue 16)"))
    for name in REPORTS
])
def test_quick_report_reads_well(name, quick_bundle, tmp_path):
    problems = report_problems(name, quick_bundle(name), tmp_path)
    assert not problems, f"{name}: {len(problems)} problems:\n" + "\n".join(problems[:40])


# --------------------------------------------------------------------------- #
# page 1 states the comparisons as the bundle has them                        #
# --------------------------------------------------------------------------- #

def _page1(name: str, bundle: Path, tmp_path: Path) -> str:
    from reports import render

    return " ".join(extract_pages(str(render(name, bundle).write(tmp_path / f"{name}.pdf")))[0].split())


def _copy(bundle: Path, tmp_path: Path) -> Path:
    import shutil

    dst = tmp_path / bundle.name
    shutil.copytree(bundle, dst)
    return dst


@pytest.mark.slow
def test_lmi_page_one_says_where_the_robust_gain_loses_and_flips_with_the_data(quick_bundle, tmp_path):
    """The abstract's robust-vs-RW-LQR sentence follows the saved simulated tilts, whichever way they go."""
    bundle = quick_bundle("lmi_study")
    analyses = json.loads((bundle / "analysis.json").read_text(encoding="utf-8"))
    tilt = {a["controller"]: a["sim_tilt_deg"] for a in analyses}
    surfaces = ("no_slip", "ice", "frictionless")
    text = _page1("lmi_study", bundle, tmp_path)
    assert "geared reading" in text  # the reference plant is named on page 1
    if all(tilt["robust"][s] <= tilt["reaction_wheel"][s] for s in surfaces):
        assert "recovers from no larger a tilt than the reaction-wheel LQR" in text
    for s in surfaces:  # the numbers of both controllers are on page 1, as saved (0.1 deg)
        assert f"{tilt['robust'][s]:.1f}" in text and f"{tilt['reaction_wheel'][s]:.1f}" in text
    # a bundle in which the robust gain recovers from larger tilts everywhere must not be reported as "no larger"
    copy = _copy(bundle, tmp_path / "tampered")
    for a in analyses:
        if a["controller"] == "robust":
            a["sim_tilt_deg"] = {s: v + 3.0 for s, v in tilt["reaction_wheel"].items()}
    (copy / "analysis.json").write_text(json.dumps(analyses), encoding="utf-8")
    flipped = _page1("lmi_study", copy, tmp_path / "tampered")
    assert "no larger a tilt" not in flipped
    assert "recovers from larger tilts than the reaction-wheel LQR" in flipped


@pytest.mark.slow
def test_mpc_page_one_compares_with_the_rw_lqr_at_1khz_as_saved(quick_bundle, tmp_path):
    """The abstract says the 1 kHz RW LQR beats the NMPC on ice exactly when the saved costs say so."""
    bundle = quick_bundle("mpc_study")
    records = json.loads((bundle / "metrics.json").read_text(encoding="utf-8"))
    cost = {(r["part"], r["controller"], r["surface"]): r["closed_loop_cost"] for r in records}
    rti, rw1k = cost[("main", "nmpc_rti", "ice")], cost[("lqr_1khz", "reaction_wheel", "ice")]
    claim = "LQR at 1 kHz does better than the NMPC"
    text = _page1("mpc_study", bundle, tmp_path)
    assert "geared reading" in text
    assert (claim in text) == (rw1k < rti)
    copy = _copy(bundle, tmp_path / "tampered")
    for r in records:  # swap the order of the two costs
        if (r["part"], r["controller"], r["surface"]) == ("lqr_1khz", "reaction_wheel", "ice"):
            r["closed_loop_cost"] = rti * (1.2 if rw1k < rti else 0.8)
    (copy / "metrics.json").write_text(json.dumps(records), encoding="utf-8")
    assert (claim in _page1("mpc_study", copy, tmp_path / "tampered")) == (not rw1k < rti)


@pytest.mark.slow
def test_reproduce_page_one_states_the_main_reading_and_the_frontier_as_saved(quick_bundle, tmp_path):
    """The abstract names the main reading and its outcome count as saved, and says that no drive-only input can
    recover exactly when the saved any-input frontier of the main reading is below the start tilt (flipped on a
    tampered copy)."""
    from reports.common.style import reading_label

    bundle = quick_bundle("reproduce_paper")
    study = json.loads((bundle / "study.json").read_text(encoding="utf-8"))
    main = study["main_interpretation"]
    pm = study["criterion"]["readings"][main]
    tilt = abs(float(study["spec"]["initial_tilt_deg"]))
    text = _page1("reproduce_paper", bundle, tmp_path)
    assert f"picks the {reading_label(main)}" in text
    assert f"It reproduces {pm['n_outcomes_paper']} of the paper's {pm['n_outcomes']} outcomes" in text
    frontier = json.loads((bundle / "frontier.json").read_text(encoding="utf-8"))

    def drive_only(records):
        return [r for r in records if r.get("interpretation") == main and r["controller"] == "any_input"
                and r["actuators"] == "drive" and r["surface"] in ("ice", "frictionless")
                and r["method"].startswith("ocp") and r["max_recovered_tilt_deg"] is not None]

    below = any(r["max_recovered_tilt_deg"] < tilt for r in drive_only(frontier))
    sentence = "No input through the drive alone can recover"
    assert (sentence in text) == below
    copy = _copy(bundle, tmp_path / "tampered")
    for r in drive_only(frontier):
        r["max_recovered_tilt_deg"] = tilt + 5.0 if below else tilt - 5.0
    (copy / "frontier.json").write_text(json.dumps(frontier), encoding="utf-8")
    assert (sentence in _page1("reproduce_paper", copy, tmp_path / "tampered")) == (not below)
