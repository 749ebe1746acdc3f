"""relayid batch throughput: N small recordings with --jobs 1 and --jobs 2, the unchanged rerun,
and a rerun after one file changed.

The recordings: a relay test on ``e^{-2s}/(10s+1)`` (h = 1, delta_i = 0.05, 20 s steady
baseline, 100 s of test, 20 ms scan: 6000 samples of u, y, sp), with a different noise seed in
every file, written as wide Parquet (default) or CSV.  Each run is ``python -m relayid batch DIR
--out OUT --jobs N -q`` in a child process, timed from start to exit (interpreter start-up and
imports included, as a scheduler sees it).

Targets: --jobs 2 at least 1.8x the tests per second of --jobs 1 on a 2-core machine (issue
35; the first runs, best of ``--repeat``, interleaved so that a drift of the machine hits both);
an unchanged rerun several times faster than the first run (it hashes every input and skips
them; issue 6).  Also each config's tests per second per core and CPU time a test (the batch
process and its workers, from the children's resource usage).

    python benchmarks/bench_batch.py [--n 200] [--repeat 3] [--quick] [--format parquet|csv]
                                     [--dask] [--keep DIR]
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


def run(args: list[str]) -> tuple[float, float, int]:
    """``relayid batch ARGS -q`` in a child: wall time, CPU time (it and its pool's workers),
    exit status."""
    import resource

    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "relayid", "batch", *args, "-q"], check=False)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return wall, cpu, p.returncode


def count_tests(out: str) -> int:
    """The relay tests the batch analysed (the rows of its summary with a test)."""
    import csv

    with open(os.path.join(out, "summary.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    return sum(1 for r in rows if r.get("status") == "ok")


def throughput(src: str, tmp: str, configs: list[tuple[str, int]], repeat: int) -> list[tuple]:
    """Best first run of each config (``repeat`` times, interleaved), and its tests."""
    best: dict[tuple[str, int], tuple[float, float]] = {}
    tests: dict[tuple[str, int], int] = {}
    for _ in range(repeat):
        for engine, jobs in configs:
            out = os.path.join(tmp, f"tp-{engine}-{jobs}")
            wall, cpu, rc = run([src, "--out", out, "--jobs", str(jobs), "--engine", engine])
            assert rc == 0, rc
            tests[(engine, jobs)] = count_tests(out)
            if (engine, jobs) not in best or wall < best[(engine, jobs)][0]:
                best[(engine, jobs)] = (wall, cpu)
            shutil.rmtree(out)
    return [(c, tests[c], *best[c]) for c in configs]


def reruns(src: str, tmp: str, fmt: str, configs: list[tuple[str, int]]) -> dict:
    """Per config: the unchanged rerun and the rerun after one file changed [s]."""
    out_ = {}
    for k, (engine, jobs) in enumerate(configs):
        out = os.path.join(tmp, f"out-{engine}-{jobs}")
        base = [src, "--out", out, "--jobs", str(jobs), "--engine", engine]
        first = run(base)
        again = run(base)
        # change one file's content: the next run redoes only it
        victim = os.path.join(src, f"test0000.{fmt}")
        shutil.copy(os.path.join(src, f"test{k + 1:04d}.{fmt}"), victim + ".new")
        os.replace(victim + ".new", victim)
        one = run(base)
        assert (first[2], again[2], one[2]) == (0, 0, 0)
        out_[(engine, jobs)] = (again[0], one[0])
        shutil.rmtree(out)
    return out_


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--format", choices=("parquet", "csv"), default="parquet")
    ap.add_argument("--dask", action="store_true", help="also --engine dask (LocalCluster of 2)")
    ap.add_argument("--repeat", type=int, default=3, help="first runs per config (best of)")
    ap.add_argument("--quick", action="store_true", help="one first run per config, no reruns")
    ap.add_argument("--keep", help="write (or reuse) the recordings in this directory")
    a = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="bench_batch-")
    src = a.keep or os.path.join(tmp, "in")
    try:
        t0 = time.perf_counter()
        make_inputs(src, a.n, a.format)
        print(f"{a.n} recordings ({a.format}) in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        configs = [("local", 1), ("local", 2)] + ([("dask", 2)] if a.dask else [])
        load0 = os.getloadavg()[0]
        tp = throughput(src, tmp, configs, 1 if a.quick else a.repeat)
        again = {} if a.quick else reruns(src, tmp, a.format, configs)
        load1 = os.getloadavg()[0]
        one = next(w for (c, _n, w, _cpu) in tp if c == ("local", 1))
        rows = []
        for (engine, jobs), n_tests, wall, cpu in tp:
            rerun, changed = again.get((engine, jobs), (None, None))
            rows.append(
                (
                    f"{engine}, --jobs {jobs}",
                    n_tests,
                    wall,
                    n_tests / wall,
                    n_tests / wall / jobs,
                    one / wall,
                    cpu / n_tests,
                    rerun,
                    changed,
                )
            )
        best_of = 1 if a.quick else a.repeat
        print(f"relayid batch, {a.n} small {a.format} recordings; {machine()}\n")
        print(
            f"(first runs: best of {best_of}, interleaved; load average {load0:.1f} before, "
            f"{load1:.1f} after; CPU: the batch process and its workers)\n"
        )
        print(
            table(
                (
                    "engine",
                    "tests",
                    "first run [s]",
                    "tests/s",
                    "tests/s per core",
                    "speed-up on --jobs 1",
                    "CPU a test [s]",
                    "unchanged rerun [s]",
                    "one changed [s]",
                ),
                rows,
            )
        )
        two = next((r for r in rows if r[0] == "local, --jobs 2"), None)
        if two is not None:
            ok = two[5] >= 1.8
            print(
                f"\n--jobs 2 / --jobs 1: {two[5]:.2f}x the tests per second "
                f"(goal >= 1.8: {'met' if ok else 'NOT met'})"
            )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
