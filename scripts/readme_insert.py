"""Put a benchmark's printed output between ``<!-- NAME:start -->`` and ``<!-- NAME:end -->``
in the documentation, so that every table there is what a script printed, never typed.

Usage:  python benchmarks/accuracy_fig2.py > /tmp/fig2.txt
        python scripts/readme_insert.py fig2 /tmp/fig2.txt [docs/benchmarks.md]

The block is looked up by name in README.md and every ``docs/*.md``; it must exist in exactly
one of them (the benchmark tables live in ``docs/benchmarks.md``). The optional third argument
names the markdown file of the repository to write instead of searching.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def block_pattern(name: str) -> re.Pattern[str]:
    return re.compile(
        rf"(<!-- {re.escape(name)}:start -->\n).*?(<!-- {re.escape(name)}:end -->)", re.S
    )


def candidates() -> list[Path]:
    """README.md, then docs/*.md in name order: the files a block may live in."""
    return [README, *sorted((ROOT / "docs").glob("*.md"))]


def find_block(name: str) -> list[Path]:
    """Every candidate file that holds the block ``name``."""
    pat = block_pattern(name)
    return [doc for doc in candidates() if pat.search(doc.read_text())]


def main(name: str, output: str, target: str | None = None) -> int:
    pat = block_pattern(name)
    if target is not None:
        doc = ROOT / target
        if not doc.is_file():
            print(f"{target}: no such file", file=sys.stderr)
            return 1
        if not pat.search(doc.read_text()):
            print(f"{target} has no block {name!r}", file=sys.stderr)
            return 1
    else:
        found = find_block(name)
        if not found:
            print(f"no block {name!r} in README.md or docs/*.md", file=sys.stderr)
            return 1
        if len(found) > 1:
            where = ", ".join(str(p.relative_to(ROOT)) for p in found)
            print(
                f"block {name!r} is in more than one file ({where}): name the target",
                file=sys.stderr,
            )
            return 1
        doc = found[0]
    text = doc.read_text()
    body = Path(output).read_text().strip()
    doc.write_text(pat.sub(lambda m: m.group(1) + body + "\n" + m.group(2), text))
    print(f"{name}: written into {doc.relative_to(ROOT)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    if len(sys.argv) not in (3, 4):
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    sys.exit(main(*sys.argv[1:4]))
