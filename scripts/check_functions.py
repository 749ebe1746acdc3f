"""List the functions of a package that break issue 16's size rules; exit 1 if any.

Two rules: ruff's mccabe complexity (C901) at most 15, and at most 80 lines per function
(``end_lineno - lineno + 1`` of the ``def``, its decorators not counted, its docstring counted).

    python scripts/check_functions.py                # src/relayid
    python scripts/check_functions.py src/relayid/io --max-lines 80 --max-complexity 15

The complexity comes from ``ruff`` (on PATH, or ``python -m ruff``), so that this script and
``ruff check --select C901`` always agree; the lengths from :mod:`ast`.
"""

from __future__ import annotations

import argparse
import ast
import json
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
Long = tuple[str, int, str, int]  # path, line, qualified name, lines


def long_functions(root: Path, max_lines: int) -> list[Long]:
    """(path, line, qualified name, lines) of every function longer than ``max_lines``."""
    found: list[Long] = []
    for path in [root] if root.is_file() else sorted(root.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        found.extend(_walk(tree, path, "", max_lines))
    return found


def _walk(node: ast.AST, path: Path, prefix: str, max_lines: int) -> list[Long]:
    found: list[Long] = []
    for child in ast.iter_child_nodes(node):
        name = prefix
        if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            name = f"{prefix}{child.name}"
            if not isinstance(child, ast.ClassDef):
                n = (child.end_lineno or child.lineno) - child.lineno + 1
                if n > max_lines:
                    found.append((str(path), child.lineno, name, n))
            name += "."
        found.extend(_walk(child, path, name, max_lines))
    return found


def complex_functions(root: Path, max_complexity: int) -> list[tuple[str, int, str]]:
    """(path, line, ruff's message) of every function over ``max_complexity``."""
    ruff = shutil.which("ruff")
    cmd = [ruff] if ruff else [sys.executable, "-m", "ruff"]
    cmd += [
        "check",
        "--select",
        "C901",
        "--config",
        f"lint.mccabe.max-complexity={max_complexity}",
        "--output-format",
        "json",
        "--no-cache",
        "--exit-zero",
        str(root),
    ]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    rows = [(d["filename"], d["location"]["row"], d["message"]) for d in json.loads(out or "[]")]
    return sorted(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", nargs="?", default=str(ROOT / "src" / "relayid"))
    ap.add_argument("--max-lines", type=int, default=80)
    ap.add_argument("--max-complexity", type=int, default=15)
    args = ap.parse_args(argv)
    root = Path(args.root)
    here = Path.cwd()

    def rel(p: str) -> str:
        try:
            return str(Path(p).resolve().relative_to(here))
        except ValueError:
            return p

    cx = complex_functions(root, args.max_complexity)
    ln = long_functions(root, args.max_lines)
    for path, row, msg in cx:
        print(f"{rel(path)}:{row}: C901 {msg}")
    for path, row, name, n in ln:
        print(f"{rel(path)}:{row}: LEN `{name}` is {n} lines (> {args.max_lines})")
    print(
        f"{len(cx)} function(s) over complexity {args.max_complexity}, "
        f"{len(ln)} over {args.max_lines} lines"
    )
    return 1 if cx or ln else 0


if __name__ == "__main__":
    sys.exit(main())
