"""Put a benchmark's printed output into README.md between ``<!-- NAME:start -->`` and
``<!-- NAME:end -->``, so that README tables are always what a script printed.

Usage:  python benchmarks/accuracy_fig2.py > /tmp/fig2.txt
        python scripts/readme_insert.py fig2 /tmp/fig2.txt [docs/every-test.md]

The optional third argument names another markdown file of the repository (docs tables).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def main(name: str, output: str, target: str | None = None) -> int:
    doc = README if target is None else README.parent / target
    text = doc.read_text()
    body = Path(output).read_text().strip()
    pat = re.compile(
        rf"(<!-- {re.escape(name)}:start -->\n).*?(<!-- {re.escape(name)}:end -->)", re.S
    )
    if not pat.search(text):
        print(f"{doc.name} has no block {name!r}", file=sys.stderr)
        return 1
    doc.write_text(pat.sub(lambda m: m.group(1) + body + "\n" + m.group(2), text))
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:4]))
