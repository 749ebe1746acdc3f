"""Issue 37: the layers of the package.  pyproject.toml's import-linter contracts (the layers top
to bottom, the io wings apart, the records knowing no reader) hold on the real imports, function-
level ones and those under ``if TYPE_CHECKING:`` included, and ignore none; no import cycle
among relayid's modules; docs/architecture.md shows the layer graph of today's imports
(scripts/layer_graph.py)."""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys

import grimp
from helpers import REPO

sys.path.insert(0, str(REPO / "scripts"))
import layer_graph  # noqa: E402

LINT = (
    "import sys; from importlinter.cli import lint_imports; "
    "sys.exit(lint_imports(config_filename=sys.argv[1], no_cache=True, no_logo=True))"
)


def _lint(src, cwd) -> subprocess.CompletedProcess[str]:  # type: ignore[no-untyped-def]
    env = {**os.environ, "PYTHONPATH": str(src)}
    cmd = [sys.executable, "-c", LINT, str(REPO / "pyproject.toml")]
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)


def test_the_import_contracts_are_kept():
    run = _lint(REPO / "src", REPO)
    assert run.returncode == 0, run.stdout + run.stderr
    out = " ".join(run.stdout.split())
    for name in (
        "relayid's layers, top to bottom KEPT",
        "the io wings are independent (tables and ROS containers) KEPT",
        "the records know no reader KEPT",
    ):
        assert name in out, run.stdout


def test_a_function_level_upward_import_breaks_the_layers(tmp_path):
    """The contract sees an import inside a function: one planted in the numerics (the lowest
    layer but the utilities) breaks it, naming the import."""
    src = tmp_path / "src"
    shutil.copytree(
        REPO / "src" / "relayid", src / "relayid", ignore=shutil.ignore_patterns("__pycache__")
    )
    stats = src / "relayid" / "_numerics" / "stats.py"
    stats.write_text(stats.read_text() + "\n\ndef _planted():\n    from ..report import Report\n")
    run = _lint(src, tmp_path)
    assert run.returncode == 1, run.stdout + run.stderr
    assert "relayid._numerics is not allowed to import relayid.report" in run.stdout
    assert "relayid._numerics.stats -> relayid.report" in run.stdout


def cycles(g) -> list[list[str]]:  # type: ignore[no-untyped-def]
    """The strongly connected components of more than one module of grimp graph ``g``
    (Tarjan's algorithm, iterative), each sorted, sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found = []
    for root in sorted(g.modules):
        if root in index:
            continue
        work = [(root, iter(sorted(g.find_modules_directly_imported_by(root))))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(g.find_modules_directly_imported_by(w)))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    x = stack.pop()
                    on.discard(x)
                    comp.append(x)
                    if x == v:
                        break
                if len(comp) > 1:
                    found.append(sorted(comp))
    return sorted(found)


def test_the_contract_ignores_no_import_and_counts_type_checking_imports():
    contract = layer_graph.layers_contract()
    assert contract.get("ignored_imports", []) == []
    assert layer_graph._toml()["tool"]["importlinter"]["exclude_type_checking_imports"] is False


def test_a_type_checking_upward_import_breaks_the_layers(tmp_path):
    """An annotation's import of a later stage (as records.py had for TestAnalysis) breaks the
    contract: imports under ``if TYPE_CHECKING:`` count."""
    src = tmp_path / "src"
    shutil.copytree(
        REPO / "src" / "relayid", src / "relayid", ignore=shutil.ignore_patterns("__pycache__")
    )
    records = src / "relayid" / "records.py"
    text = records.read_text()
    assert "TYPE_CHECKING" not in text
    records.write_text(
        text + "\n\nfrom typing import TYPE_CHECKING\n\nif TYPE_CHECKING:\n"
        "    from .identify import Identification\n"
    )
    run = _lint(src, tmp_path)
    assert run.returncode == 1, run.stdout + run.stderr
    assert "relayid.records is not allowed to import relayid.identify" in run.stdout


def test_no_import_cycle_among_relayids_modules():
    """No circle of the imports that run (module-level and function-level)."""
    g = grimp.build_graph("relayid", cache_dir=None, exclude_type_checking_imports=True)
    assert cycles(g) == []


def _type_checking_lines(module: str) -> set[int]:
    """The line numbers inside the ``if TYPE_CHECKING:`` blocks of relayid module ``module``."""
    path = REPO / "src" / (module.replace(".", "/") + ".py")
    if not path.exists():
        path = path.with_suffix("") / "__init__.py"
    lines: set[int] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.If) and ast.unparse(node.test) in (
            "TYPE_CHECKING",
            "typing.TYPE_CHECKING",
        ):
            for inner in node.body:
                lines.update(range(inner.lineno, (inner.end_lineno or inner.lineno) + 1))
    return lines


#: the views over a report, which name ``Report`` and ``TestResult`` in their annotations only,
#: while the report's own methods (``estimates_frame()`` ..., ``to_frame()``, ``models()``,
#: ``_repr_html_``) call them: the one circle the annotations close (issue 37)
REPORT_VIEWS = ("relayid.models", "relayid.report.rows", "relayid.tables")


def test_no_import_cycle_counting_type_checking_imports():
    """Counting the imports under ``if TYPE_CHECKING:`` too (and function-level ones), the one
    circle is the report's with its views (their annotations naming ``Report``); with those
    annotation-only imports out, none is left."""
    g = grimp.build_graph("relayid", cache_dir=None, exclude_type_checking_imports=False)
    doc = "relayid.report.document"
    assert cycles(g) == [sorted((doc, *REPORT_VIEWS))]
    for view in REPORT_VIEWS:
        found = g.get_import_details(importer=view, imported=doc)
        assert found, view
        assert {d["line_number"] for d in found} <= _type_checking_lines(view), found
        g.remove_import(importer=view, imported=doc)
    assert cycles(g) == []


def test_the_cycle_finder_finds_a_circle():
    g = grimp.ImportGraph()
    for a, b in [("p.a", "p.b"), ("p.b", "p.c"), ("p.c", "p.a"), ("p.c", "p.d")]:
        g.add_import(importer=a, imported=b)
    g.add_import(importer="p.d", imported="p.f")
    g.add_import(importer="p.f", imported="p.d")
    assert cycles(g) == [["p.a", "p.b", "p.c"], ["p.d", "p.f"]]


def test_the_architecture_page_shows_todays_layer_graph():
    doc = (REPO / "docs" / "architecture.md").read_text()
    assert layer_graph.block() in doc, (
        "docs/architecture.md: the layer graph is stale; run "
        "PYTHONPATH=src python scripts/layer_graph.py --write"
    )


def test_every_layer_of_the_contract_has_a_paragraph_on_the_page():
    doc = (REPO / "docs" / "architecture.md").read_text()
    for _sep, elements in layer_graph.layer_elements(layer_graph.layers_contract()):
        for el in elements:
            assert f"`{el}`" in doc.split(layer_graph.END, 1)[1], el
