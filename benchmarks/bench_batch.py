"""relayid batch throughput: N small recordings with --jobs 1 and --jobs 2, the unchanged rerun,
and a rerun after one file changed.

The recordings: a relay test on ``e^{-2s}/(10s+1)`` (h = 1, delta_i = 0.05, 20 s steady
baseline, 100 s of test, 20 ms scan: 6000 samples of u, y, sp), with a different noise seed in
every file, written as wide Parquet (default) or CSV.  Each run is ``python -m relayid batch DIR
--out OUT --jobs N -q`` in a child process, timed from start to exit (interpreter start-up and
imports included, as a scheduler sees it).

Targets (issue 6): --jobs 2 faster than --jobs 1 on a 2-core machine; an unchanged rerun
several times faster than the first run (it hashes every input and skips them).

    python benchmarks/bench_batch.py [--n 500] [--format parquet|csv] [--dask] [--keep DIR]
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import shutil
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import machine, table  # noqa: E402


def make_inputs(folder: str, n: int, fmt: str) -> None:
    from relayid.io.writers import write_csv, write_parquet
    from relayid.plant import Plant
    from relayid.simulate import Relay, simulate

    os.makedirs(folder, exist_ok=True)
    epoch = dt.datetime(2026, 3, 1, tzinfo=dt.timezone.utc)
    names = {"u": "TIC101.OP", "y": "TIC101.PV", "sp": "TIC101.SP"}
    write = write_parquet if fmt == "parquet" else write_csv
    for i in range(n):
        path = os.path.join(folder, f"test{i:04d}.{fmt}")
        if os.path.exists(path):
            continue
        sim = simulate(
            Plant.fopdt(1.0, 10.0, 2.0),
            Relay(1.0, 0.05),
            duration=100,
            scan_time=0.02,
            pre_time=20,
            noise_std=0.002,
            seed=i,
        )
        write(path, sim.series(names), epoch + dt.timedelta(hours=i))


def run(args: list[str]) -> tuple[float, int]:
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "relayid", "batch", *args, "-q"], check=False)
    return time.perf_counter() - t0, p.returncode


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=500)
    ap.add_argument("--format", choices=("parquet", "csv"), default="parquet")
    ap.add_argument("--dask", action="store_true", help="also --engine dask (LocalCluster of 2)")
    ap.add_argument("--keep", help="write (or reuse) the recordings in this directory")
    a = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="bench_batch-")
    src = a.keep or os.path.join(tmp, "in")
    try:
        t0 = time.perf_counter()
        make_inputs(src, a.n, a.format)
        print(f"{a.n} recordings ({a.format}) in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        rows = []
        configs = [("local", 1), ("local", 2)] + ([("dask", 2)] if a.dask else [])
        for k, (engine, jobs) in enumerate(configs):
            out = os.path.join(tmp, f"out-{engine}-{jobs}")
            base = [src, "--out", out, "--jobs", str(jobs), "--engine", engine]
            first, rc1 = run(base)
            again, rc2 = run(base)
            # change one file's content: the next run redoes only it
            victim = os.path.join(src, f"test0000.{a.format}")
            shutil.copy(os.path.join(src, f"test{k + 1:04d}.{a.format}"), victim + ".new")
            os.replace(victim + ".new", victim)
            one, rc3 = run(base)
            assert (rc1, rc2, rc3) == (0, 0, 0), (rc1, rc2, rc3)
            rows.append(
                (
                    f"{engine}, --jobs {jobs}",
                    first,
                    a.n / first,
                    again,
                    first / again,
                    one,
                )
            )
            shutil.rmtree(out)
        print(f"relayid batch, {a.n} small {a.format} recordings; {machine()}\n")
        print(
            table(
                (
                    "engine",
                    "first run [s]",
                    "recordings/s",
                    "unchanged rerun [s]",
                    "speed-up",
                    "one changed [s]",
                ),
                rows,
            )
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
