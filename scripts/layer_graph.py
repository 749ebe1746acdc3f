"""Print relayid's layer graph from its real imports (issue 37).

The layers are the layers contract of ``[tool.importlinter]`` in pyproject.toml, top to bottom;
the imports are grimp's graph of the package (module-level and function-level imports, and
those under ``if TYPE_CHECKING:``, as the contract counts them: issue 37).  For each element of
each layer it prints the elements it imports directly, so the page shows what the code does,
not what it should do; an import the contract ignores is marked ``(ignored)``.

    PYTHONPATH=src python scripts/layer_graph.py            # print the graph
    PYTHONPATH=src python scripts/layer_graph.py --write    # and put it in docs/architecture.md

docs/architecture.md holds the output between the markers ``<!-- layer-graph -->`` and
``<!-- /layer-graph -->``; tests/test_layers.py checks that it is the script's output today.
"""

from __future__ import annotations

import re
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "architecture.md"
BEGIN, END = "<!-- layer-graph -->", "<!-- /layer-graph -->"


def _toml() -> dict:
    try:
        import tomllib
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        import tomli as tomllib
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def layers_contract() -> dict:
    """The layers contract of pyproject.toml's ``[tool.importlinter]``."""
    cfg = _toml()["tool"]["importlinter"]
    return next(c for c in cfg["contracts"] if c["type"] == "layers")


def layer_elements(contract: dict) -> list[tuple[str, list[str]]]:
    """``(delimiter, elements)`` of each layer, top to bottom (``"|"``: independent)."""
    out = []
    for raw in contract["layers"]:
        sep = ":" if ":" in raw else "|"
        out.append((sep, [e.strip() for e in raw.split(sep)]))
    return out


def graph():  # type: ignore[no-untyped-def]
    """grimp's graph of relayid, with the imports under ``if TYPE_CHECKING:`` counted or not
    as ``[tool.importlinter]`` counts them (``exclude_type_checking_imports``)."""
    import grimp

    exclude = bool(_toml()["tool"]["importlinter"].get("exclude_type_checking_imports", False))
    return grimp.build_graph("relayid", cache_dir=None, exclude_type_checking_imports=exclude)


def _owner(module: str, elements: list[str]) -> str | None:
    """The element ``module`` belongs to (the longest element that is it or its ancestor)."""
    best = None
    for e in elements:
        full = "relayid." + e
        if (module == full or module.startswith(full + ".")) and (
            best is None or len(e) > len(best)
        ):
            best = e
    return best


def edges(g, elements: list[str]) -> dict[tuple[str, str], int]:  # type: ignore[no-untyped-def]
    """How many module imports run from each element to each other element."""
    out: dict[tuple[str, str], int] = {}
    for m in g.modules:
        a = _owner(m, elements)
        if a is None:
            continue
        for n in g.find_modules_directly_imported_by(m):
            b = _owner(n, elements)
            if b is not None and b != a:
                out[(a, b)] = out.get((a, b), 0) + 1
    return out


def render() -> str:
    contract = layers_contract()
    layers = layer_elements(contract)
    elements = [e for _sep, els in layers for e in els]
    ignored = {
        tuple(x.replace("relayid.", "", 1).strip() for x in imp.split("->"))
        for imp in contract.get("ignored_imports", [])
    }
    e = edges(graph(), elements)
    width = max(len(x) for x in elements)
    lines = [
        "layer  element" + " " * (width - 5) + "imports (directly; * ignored by the contract)",
    ]
    for i, (sep, els) in enumerate(layers, 1):
        for j, el in enumerate(els):
            targets = sorted((b for (a, b) in e if a == el), key=lambda b: (elements.index(b), b))
            shown = [b + ("*" if (el, b) in ignored else "") for b in targets]
            num = f"{i:>3}" if j == 0 else "   "
            mark = "  " if j == 0 else sep + " "
            head = f"{num}  {mark}{el:<{width}}  "
            body = textwrap.wrap(", ".join(shown) or "-", 96 - len(head), break_on_hyphens=False)
            lines.append(head + body[0])
            lines.extend(" " * len(head) + rest for rest in body[1:])
    return "\n".join(lines) + "\n"


def block() -> str:
    """The text between the markers of docs/architecture.md."""
    return f"{BEGIN}\n```text\n{render()}```\n{END}"


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    text = render()
    sys.stdout.write(text)
    if "--write" in args:
        doc = DOC.read_text()
        pat = re.compile(re.escape(BEGIN) + ".*?" + re.escape(END), re.S)
        if not pat.search(doc):
            print(f"{DOC}: no {BEGIN} ... {END} markers", file=sys.stderr)
            return 1
        DOC.write_text(pat.sub(lambda _m: block(), doc))
    return 0


if __name__ == "__main__":
    sys.exit(main())
