"""What the Parquet readers' UTF-8 check of text columns costs (issue 32), on the 17 M-row long
export of ``bench_read_parquet.py``.

Parquet does not check that text is UTF-8 on reading, so relayid checks every text column it
reads (``relayid.io.tabular.parquet._utf8_checked``).  Measured here, in one process, best of
``--repeat``: the time inside that check during ``relayid.io.read`` of one loop (2 of 100 tags)
and ``relayid.io.list_signals`` (the whole tag column) of the benchmark's file, and over a whole
17.28 M-row plain text column (``quality``: "Good", as a historian writes it) read by pyarrow:
pyarrow's full validation of every value against the ASCII pass that relayid runs first.

    python benchmarks/bench_parquet_utf8.py [--keep DIR] [--repeat N]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine  # noqa: E402
from bench_read_parquet import U, Y, write  # noqa: E402


def _best(fn: Any, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def in_readers(path: str, repeat: int) -> list[str]:
    """The check's share of relayid's reads of ``path``: table rows."""
    import relayid.io as rio
    import relayid.io.tabular.parquet as P

    for entry in rio.FORMATS.values():
        entry.load()
    orig = P._utf8_checked
    spent = {"s": 0.0, "rows": 0}

    def timed(p: str, table: Any) -> Any:
        t0 = time.perf_counter()
        out = orig(p, table)
        spent["s"] += time.perf_counter() - t0
        spent["rows"] += table.num_rows
        return out

    P._utf8_checked = timed
    rows = []
    calls = {
        "relayid.io.read (u, y)": lambda: rio.read(path, u=U, y=Y),
        "relayid.io.list_signals": lambda: rio.list_signals(path),
    }
    try:
        for name, fn in calls.items():
            best = None
            for _ in range(repeat):
                spent.update(s=0.0, rows=0)
                t0 = time.perf_counter()
                fn()
                took = time.perf_counter() - t0
                if best is None or took < best[0]:
                    best = (took, spent["s"], spent["rows"])
            assert best is not None
            took, check, n = best
            rows.append(
                f"| {name} | {n:,} rows checked (dictionary tags) | {took:.3f} | {check:.4f} "
                f"| {100 * check / took:.2f} % |"
            )
    finally:
        P._utf8_checked = orig
    return rows


def text_column(d: str, n: int, repeat: int) -> list[str]:
    """A plain text column of ``n`` values: read, full validation, the ASCII pass."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.parquet as pq

    from relayid.io.tabular.parquet import _ascii

    path = os.path.join(d, "quality_text.parquet")
    if not os.path.exists(path):
        good = pa.DictionaryArray.from_arrays(pa.array(np.zeros(n, np.int32)), pa.array(["Good"]))
        value = pa.array(np.random.default_rng(0).standard_normal(n))
        table = pa.table({"value": value, "quality": good.cast(pa.string())})
        pq.write_table(table, path, use_dictionary=False, row_group_size=1 << 20)
    holder: dict[str, Any] = {}

    def read() -> None:
        holder["t"] = pq.read_table(path, columns=["value", "quality"])

    took = _best(read, repeat)
    col = holder["t"].column("quality")
    full = _best(lambda: col.validate(full=True), repeat)
    fast = _best(lambda: all(_ascii(c) for c in col.chunks), repeat)
    return [
        f"| pyarrow read_table (value, quality: {n:,} rows) | full validation of the text "
        f"column | {took:.3f} | {full:.4f} | {100 * full / took:.1f} % |",
        f"| the same | the ASCII pass (relayid) | {took:.3f} | {fast:.4f} "
        f"| {100 * fast / took:.1f} % |",
    ]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keep", help="write (or reuse) the files in this directory")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    n_tags, seconds = 100, 2 * 86400
    tmp = None
    d = args.keep or (tmp := tempfile.mkdtemp(prefix="bench-utf8-"))
    path = os.path.join(d, f"plant_long_{n_tags}x{seconds}.parquet")
    try:
        if not os.path.exists(path):
            write(path, n_tags, seconds)
        print(f"{machine()}; load average at the start {os.getloadavg()[0]:.1f}")
        rows = n_tags * seconds
        print(f"file: {os.path.basename(path)} ({rows:,} rows), best of {args.repeat}\n")
        print("| read | what is checked | read time [s] | check time [s] | check / read |")
        print("|---|---|---:|---:|---:|")
        for row in in_readers(path, args.repeat) + text_column(d, n_tags * seconds, args.repeat):
            print(row)
        print(f"\nload average at the end: {os.getloadavg()[0]:.1f}")
    finally:
        if tmp:
            for f in os.listdir(tmp):
                os.unlink(os.path.join(tmp, f))
            os.rmdir(tmp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
