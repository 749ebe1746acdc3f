"""Put a benchmark's printed output into README.md between ``<!-- NAME:start -->`` and
``<!-- NAME:end -->``, so that README tables are always what a script printed.

Usage:  python benchmarks/accuracy_fig2.py > /tmp/fig2.txt
        python scripts/readme_insert.py fig2 /tmp/fig2.txt
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def main(name: str, output: str) -> int:
    text = README.read_text()
    body = Path(output).read_text().strip()
    pat = re.compile(
        rf"(<!-- {re.escape(name)}:start -->\n).*?(<!-- {re.escape(name)}:end -->)", re.S
    )
    if not pat.search(text):
        print(f"README.md has no block {name!r}", file=sys.stderr)
        return 1
    README.write_text(pat.sub(lambda m: m.group(1) + body + "\n" + m.group(2), text))
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
