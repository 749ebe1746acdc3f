"""Issue 16's size rule for the package: no function over 80 lines (its docstring counted).
The complexity rule (mccabe, at most 15) is ruff's, configured in pyproject.toml."""

from __future__ import annotations

import sys

from helpers import REPO

sys.path.insert(0, str(REPO / "scripts"))
from check_functions import long_functions  # noqa: E402


def test_no_function_of_the_package_is_over_80_lines():
    found = long_functions(REPO / "src" / "relayid", 80)
    assert found == [], "\n".join(f"{p}:{line}: {name} is {n} lines" for p, line, name, n in found)


#: keys of a report's ``tests[]`` entries and top level that are no table's column
ENTRY_KEYS = {
    "estimates", "recommended", "trust", "ultimate", "replay", "tuning", "frequency_response",
    "harmonics", "per_period", "convergence", "kp_reference", "periods_needed",
    "rejected_tests", "tests_analysed", "baseline_sensitivity", "drift", "noise", "models",
    "relay", "window", "sampling", "switch_instants", "processing", "schema", "relayid_version",
}  # fmt: skip


def _key_reads(path):
    import ast

    for node in ast.walk(ast.parse(path.read_text())):
        key = None
        if isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Constant):
            key = node.slice.value
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr == "get"
            and node.args
            and isinstance(node.args[0], ast.Constant)
        ):
            key = node.args[0].value
        if key in ENTRY_KEYS:
            yield node.lineno, key


def test_only_the_report_package_reads_a_reports_keys():
    """Issue 16: the report package (``relayid/report/``) is the one place that knows the
    schema's keys; everyone else reads a report through its typed accessors."""
    src = REPO / "src" / "relayid"
    found = [
        f"{p.relative_to(src)}:{line}: [{key!r}]"
        for p in sorted(src.rglob("*.py"))
        if "report" not in p.relative_to(src).parts
        for line, key in _key_reads(p)
    ]
    assert found == [], "\n".join(found)


def test_the_key_check_sees_a_key_read(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text('def f(entry):\n    return entry["recommended"], entry.get("trust")\n')
    assert list(_key_reads(bad)) == [(2, "recommended"), (2, "trust")]
