"""relayid.io.read of one loop from a plant-wide long Parquet export vs a bare read_table.

The file: 100 tags x 2 days at 1 s (17.28 M rows: tag as dictionary, timestamp[ns, UTC],
float64 value), sorted by tag, written with relayid's own writer in row groups of half a tag,
so that the row-group statistics let a reader skip the other tags.  Both contenders run in
fresh child processes (pyarrow, pandas -- which pyarrow loads at its first ``pa.array`` -- and
relayid's readers are imported before the clock starts; peak RSS, VmHWM, is a per-process
high-water mark), several times; the table shows the best time and the smallest peak-RSS
increase over the process's RSS after the imports.

Target (issue 3): relayid.io.read of the loop's two tags takes no more time and peak memory
than ``pyarrow.parquet.read_table`` of the whole file.  (relayid's time includes the SHA-256
of the whole file for the report's ``source``.)

    python benchmarks/bench_read_parquet.py [--quick] [--repeat N] [--keep DIR]
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, measure_in_child, run_child  # noqa: E402

U, Y = "AREA4.TAG042", "AREA4.TAG043"


def write(path: str, n_tags: int, seconds: int) -> None:
    import numpy as np

    from relayid.io import writers

    t = np.arange(seconds, dtype=np.float64)
    rng = np.random.default_rng(0)
    series = {}
    for k in range(n_tags):
        name = f"AREA{k // 10}.TAG{k:03d}"
        if name == U:
            v = np.where(np.sin(2 * np.pi * t / 120) > 0, 60.0, 40.0)
        else:
            v = 50 + np.sin(2 * np.pi * t / 120 - 0.7) + 0.01 * rng.standard_normal(seconds)
        series[name] = (t, v)
    epoch = dt.datetime(2026, 3, 1, tzinfo=dt.timezone.utc)
    writers.write_parquet(path, series, epoch, layout="long", row_group_size=max(seconds // 2, 1))


def child(mode: str, path: str) -> None:
    """Run one contender and print JSON: seconds, peak RSS and RSS after the imports [MiB]."""
    import pandas  # noqa: F401  (pyarrow imports it at its first pa.array(); not measured)
    import pyarrow.compute  # noqa: F401
    import pyarrow.parquet as pq

    import relayid.io
    import relayid.io.tabular.parquet  # noqa: F401  (imports are not part of the measurement)

    for entry in relayid.io.FORMATS.values():  # detect_format imports every reader
        entry.load()

    def work() -> int:
        if mode == "bare":
            rows = pq.read_table(path).num_rows
        else:
            rec = relayid.io.read(path, u=U, y=Y)
            rows = len(rec.u) + len(rec.y)
        return rows

    measure_in_child(work)


def run(mode: str, path: str) -> dict[str, float]:
    return run_child(__file__, mode, path)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="100 tags x 2 h instead of 2 days")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--keep", help="write (or reuse) the file in this directory")
    ap.add_argument("--child", nargs=2, metavar=("MODE", "PATH"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(*args.child)
        return 0
    n_tags, seconds = 100, (2 * 3600 if args.quick else 2 * 86400)
    tmp = None
    d = args.keep or (tmp := tempfile.mkdtemp(prefix="bench-parquet-"))
    path = os.path.join(d, f"plant_long_{n_tags}x{seconds}.parquet")
    try:
        if not os.path.exists(path):
            t0 = time.perf_counter()
            write(path, n_tags, seconds)
            print(f"wrote {path} in {time.perf_counter() - t0:.1f} s")
        import pyarrow.parquet as pq

        md = pq.ParquetFile(path).metadata
        print(machine())
        print(
            f"file: {md.num_rows:,} rows, {md.num_row_groups} row groups, "
            f"{os.path.getsize(path) / 2**20:.0f} MiB; loop tags {U}, {Y}\n"
        )
        res: dict[str, list[dict[str, float]]] = {"bare": [], "relayid": []}
        for _ in range(args.repeat):  # interleaved, so drifts hit both alike
            for mode in res:
                res[mode].append(run(mode, path))
        best = {m: min(r["seconds"] for r in rs) for m, rs in res.items()}
        cpu = {m: min(r["cpu"] for r in rs) for m, rs in res.items()}
        mem = {m: min(r["peak_mib"] - r["base_mib"] for r in rs) for m, rs in res.items()}
        rows = {m: rs[0]["rows"] for m, rs in res.items()}
        print(
            "| contender | rows returned | best time [s] | best CPU time [s] "
            "| peak RSS increase [MiB] |"
        )
        print("|---|---|---|---|---|")
        print(
            f"| pyarrow.parquet.read_table (whole file) | {rows['bare']:,} | "
            f"{best['bare']:.3f} | {cpu['bare']:.3f} | {mem['bare']:.0f} |"
        )
        print(
            f"| relayid.io.read (u, y) | {rows['relayid']:,} | {best['relayid']:.3f} | "
            f"{cpu['relayid']:.3f} | {mem['relayid']:.0f} |"
        )
        rt = best["relayid"] / best["bare"]
        rm = mem["relayid"] / mem["bare"]
        ok = rt <= 1.0 and rm <= 1.0
        print(
            f"\nratio relayid / bare: time {rt:.2f}, peak memory {rm:.2f} "
            f"(target <= 1: {'met' if ok else 'NOT met'})"
        )
    finally:
        if tmp:
            for f in os.listdir(tmp):
                os.unlink(os.path.join(tmp, f))
            os.rmdir(tmp)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
