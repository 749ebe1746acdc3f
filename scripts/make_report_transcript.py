"""Make docs/report.md's terminal transcript: ``relayid analyze sample_logs/ex3_fopdt.csv -o
ex3_report.json`` run from the repository's root (the report into a temporary folder), its
summary put between ``<!-- report-transcript:start -->`` and ``<!-- report-transcript:end -->``
(scripts/readme_insert.py), so that the transcript is what relayid prints, never typed.
tests/test_rough_edges_plant.py checks that it is.

Usage:  python scripts/make_report_transcript.py [--check]
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LOG = "sample_logs/ex3_fopdt.csv"
COMMAND = f"relayid analyze {LOG} -o ex3_report.json"


def transcript() -> str:
    """The block: the command and the summary it prints on stderr."""
    with tempfile.TemporaryDirectory() as d:
        env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
        out = Path(d) / "ex3_report.json"
        run = subprocess.run(
            [sys.executable, "-m", "relayid", "analyze", LOG, "-o", str(out)],
            cwd=ROOT,
            env=env,
            capture_output=True,
            text=True,
            check=True,
        )
    return f"```\n$ {COMMAND}\n{run.stderr.rstrip()}\n```"


def main(argv: list[str]) -> int:
    sys.path.insert(0, str(ROOT / "scripts"))
    from readme_insert import block_pattern

    doc = ROOT / "docs" / "report.md"
    text = doc.read_text()
    pat = block_pattern("report-transcript")
    block = transcript()
    new = pat.sub(lambda m: m.group(1) + block + "\n" + m.group(2), text)
    if "--check" in argv:
        if new != text:
            print(f"{doc.relative_to(ROOT)}: the transcript is out of date", file=sys.stderr)
            return 1
        return 0
    doc.write_text(new)
    print(f"report-transcript: written into {doc.relative_to(ROOT)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
