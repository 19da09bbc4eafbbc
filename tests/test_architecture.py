"""The layers of ARCHITECTURE.md, checked on the import graph of the code itself.

- ``twr`` imports nothing of ``mpc``, ``study`` or ``reports``; ``mpc`` imports ``twr`` only;
- a study package (``study/<name>/``) imports no other study package: what two studies share lives in
  ``study/common/``, ``study/campaign/`` or ``twr``; ``common`` and ``campaign`` import no study;
- ``reports`` imports nothing of ``study`` (a report is a function of its bundle's files);
- no module imports another module's private name (``from m import _x`` or ``m._x``);
- the module graph has no circle.

Every rule is shown to be able to fail: :func:`test_the_checks_catch_a_violation` runs them on a made-up graph.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("twr", "mpc", "study", "reports")
SHARED = ("common", "campaign")
"""Packages of ``study`` that every study may import (and that import no study)."""


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _resolve(module: str, level: int, name: str | None, is_pkg: bool) -> str:
    if level == 0:
        return name or ""
    base = module.split(".") if is_pkg else module.split(".")[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def imports(paths: Iterable[Path]) -> dict[str, list[tuple[str, str | None]]]:
    """Module -> ``[(imported module, imported name or None)]`` for the project's own modules."""
    out: dict[str, list[tuple[str, str | None]]] = {}
    for path in paths:
        mod = _module_name(path)
        tree = ast.parse(path.read_text(encoding="utf-8"))
        found: list[tuple[str, str | None]] = []
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                found += [(a.name, None) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                target = _resolve(mod, node.level, node.module, path.name == "__init__.py")
                found += [(target, a.name) for a in node.names]
            elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.attr.startswith("_") \
                    and not node.attr.startswith("__"):
                found.append((f"<attr>{node.value.id}", node.attr))
        out[mod] = [(m, n) for m, n in found if m.split(".")[0] in PACKAGES or m.startswith("<attr>")]
    return out


def _aliases(path: Path) -> dict[str, str]:
    """Local names bound to a project module by ``import m as x`` / ``from pkg import mod as x``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] in PACKAGES:
                    out[a.asname or a.name.split(".")[0]] = a.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] in PACKAGES:
            for a in node.names:
                out[a.asname or a.name] = f"{node.module}.{a.name}"
    return out


def study_package(module: str) -> str | None:
    """``study.X.y`` -> ``X``; ``None`` outside ``study``."""
    parts = module.split(".")
    return parts[1] if parts[0] == "study" and len(parts) > 1 else None


def layer_violations(graph: dict[str, list[tuple[str, str | None]]]) -> list[str]:
    """Every import that breaks a layer rule of the module docstring."""
    bad = []
    for mod, deps in graph.items():
        top = mod.split(".")[0]
        for dep, _name in deps:
            if dep.startswith("<attr>"):
                continue
            dtop = dep.split(".")[0]
            if top == "twr" and dtop in ("mpc", "study", "reports"):
                bad.append(f"{mod} -> {dep} (twr imports only twr)")
            if top == "mpc" and dtop in ("study", "reports"):
                bad.append(f"{mod} -> {dep} (mpc imports only twr and mpc)")
            if top == "reports" and dtop == "study":
                bad.append(f"{mod} -> {dep} (reports never import study)")
            mine, theirs = study_package(mod), study_package(dep)
            if mine and theirs and mine != theirs and theirs not in SHARED:
                bad.append(f"{mod} -> {dep} (a study imports no other study)")
            if mine in SHARED and theirs and theirs not in SHARED:
                bad.append(f"{mod} -> {dep} (study/{mine} imports no study)")
    return bad


def private_imports(graph: dict[str, list[tuple[str, str | None]]], aliases: dict[str, dict[str, str]]) -> list[str]:
    """``from m import _x`` and ``m._x`` where ``m`` is another project module."""
    bad = []
    for mod, deps in graph.items():
        for dep, name in deps:
            if not name or not name.startswith("_") or name.startswith("__"):
                continue
            if dep.startswith("<attr>"):
                target = aliases.get(mod, {}).get(dep.removeprefix("<attr>"))
                if target is not None and target != mod:
                    bad.append(f"{mod} uses {target}.{name}")
            elif dep != mod:
                bad.append(f"{mod} imports {dep}.{name}")
    return bad


def circles(graph: dict[str, list[tuple[str, str | None]]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), over imports of known modules."""
    known = set(graph)

    def target(dep: str, name: str | None) -> str | None:
        if f"{dep}.{name}" in known:
            return f"{dep}.{name}"
        return dep if dep in known else None

    edges = {m: {t for d, n in deps if not d.startswith("<attr>") and (t := target(d, n)) and t != m}
             for m, deps in graph.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def _project_files(with_tests: bool = False) -> list[Path]:
    files = [p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")]
    if with_tests:
        files += list((ROOT / "tests").glob("*.py"))
    return files


@pytest.fixture(scope="module")
def graph() -> dict[str, list[tuple[str, str | None]]]:
    return imports(_project_files())


def test_every_layer_rule_holds(graph):
    assert layer_violations(graph) == []


def test_no_module_uses_a_private_name_of_another(graph):
    """The library, the studies and the reports use no private name of another module (imported or as
    ``module._name``); the tests import none (they may monkeypatch one to inject a fault)."""
    al = {_module_name(p): _aliases(p) for p in _project_files()}
    assert private_imports(graph, al) == []
    tests = imports(ROOT / "tests" / p for p in sorted(x.name for x in (ROOT / "tests").glob("*.py")))
    assert private_imports({m: [d for d in deps if not d[0].startswith("<attr>")] for m, deps in tests.items()},
                           {}) == []


def test_the_import_graph_has_no_circle(graph):
    assert circles(graph) == []


def test_every_study_session_has_its_package():
    """A newcomer finds a study by its session's name: ``nox -s NAME`` runs ``python -m study.NAME``."""
    noxfile = (ROOT / "noxfile.py").read_text()
    for name in ("reproduce_paper", "mpc_study", "lmi_study", "robustness", "traction_study", "bench", "tune",
                 "report", "envelope"):
        assert (ROOT / "study" / name / "__main__.py").is_file(), name
        assert f'"study.{name}"' in noxfile, name


def test_the_checks_catch_a_violation():
    g = {
        "twr.a": [("study.common.bundle", "write_json")],
        "study.mpc_study.session": [("study.reproduce_paper.runner", "Run"), ("study.common.records", "Run")],
        "study.common.x": [("study.robustness.runs", "RunSpec")],
        "reports.r": [("study.common.bundle", None)],
        "study.robustness.runs": [("twr.simulate", "_closed_loop_chunk"), ("study.robustness.spreads", "D")],
        "study.robustness.spreads": [("study.robustness.runs", "RunSpec")],
    }
    v = layer_violations(g)
    assert any("twr imports only twr" in x for x in v)
    assert any("a study imports no other study" in x for x in v)
    assert any("imports no study" in x for x in v)
    assert any("reports never import study" in x for x in v)
    assert not any("study.common.records" in x for x in v)  # the shared layer is allowed
    assert private_imports(g, {}) == ["study.robustness.runs imports twr.simulate._closed_loop_chunk"]
    assert circles(g) == [["study.robustness.runs", "study.robustness.spreads"]]
