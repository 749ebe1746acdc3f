"""A month's export with four relay tests: relayid analyze vs a bare pyarrow read (issue 12).

The recording: 30 days of one loop at 1 s (2.59 M samples a tag) under normal operation (u
held by a PI controller: a slow random walk of 0.05 % around 40 %, y its noisy response around
80), with four relay tests on days 3, 10, 17 and 24, each of 12 periods simulated by
``relayid.testing.coarse_relay_test`` on ``2 e^-20s/(120s+1)`` with PI operation an hour
before and after (process gains 2.0, 2.2, 2.4, 2.6 as an exchanger fouls).  It is written twice:

* a wide CSV (ISO 8601 timestamps, ``TIC.OP``, ``TIC.PV``);
* a plant-wide long Parquet of 100 tags (``tag``, ``time``, ``value``): the loop's two tags at
  1 s and 98 others at 60 s (9.4 M rows).

Both contenders run in fresh child processes with their imports done before the clock starts
(peak RSS is the process's high-water mark, VmHWM): the bare read is ``pyarrow.csv.read_csv``
/ ``pyarrow.parquet.read_table`` of the whole file, relayid is ``relayid.analyze.analyze_file``
of the loop (reading, finding the four tests, analysing each), in this process (``jobs=1``,
the library's default) and with the tests in a pool of one process per CPU (``relayid
analyze``'s default; the peak RSS is then the main process's, and the workers' largest is
given beside it: they are forked after the read and share its pages).  Goals (issue 35): read
and find the tests within 1.5x the bare read, the whole analysis within 4x (issue 12's 1.3x
in time and peak memory is retired; the memory ratio is still printed).  Each contender's CPU
time (all its threads) is given beside its wall time: on a shared machine the ratios of CPU
times move less than those of wall times.

    python benchmarks/bench_long_export.py [--repeat N] [--quick] [--keep DIR]
"""

from __future__ import annotations

import argparse
import datetime as dt
import math
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, measure_in_child, run_child  # noqa: E402

U, Y = "TIC.OP", "TIC.PV"
DAYS = 30
EPOCH = dt.datetime(2026, 3, 1, tzinfo=dt.timezone.utc)
TEST_DAYS = (3, 10, 17, 24)
GAINS = (2.0, 2.2, 2.4, 2.6)


def _loop_signals():  # type: ignore[no-untyped-def]
    """Times [s] and u, y of the month (1 s)."""
    import numpy as np

    from relayid.plant import Plant
    from relayid.testing import coarse_relay_test

    n = DAYS * 86400
    t = np.arange(n, dtype=np.float64)
    rng = np.random.default_rng(0)
    # normal operation: PI holds u near 40 (a slow random walk), y noisy around 80
    walk = np.cumsum(rng.standard_normal(n)) * 2e-4
    c = np.cumsum(np.r_[0.0, walk])  # minus its hour-long moving mean: no drift over hours
    lo, hi = np.clip(np.arange(n) - 1800, 0, n), np.clip(np.arange(n) + 1801, 0, n)
    walk -= (c[hi] - c[lo]) / (hi - lo)
    u = 40.0 + walk
    y = 80.0 + 0.002 * rng.standard_normal(n)
    for day, gain in zip(TEST_DAYS, GAINS, strict=True):
        plant = Plant.fopdt(gain, 120.0, 20.0)
        sim = coarse_relay_test(plant, (0.5 / gain, 120.0), periods=12, seed=day)
        i0 = day * 86400
        k = min(sim.t.size, n - i0)
        u[i0 : i0 + k] = sim.u[:k]
        y[i0 : i0 + k] = sim.y[:k]
    return t, u, y


def write(d: str) -> tuple[str, str]:
    """The wide CSV and the long Parquet of the month in ``d``."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    t, u, y = _loop_signals()
    ns = np.datetime64(EPOCH.replace(tzinfo=None), "ns") + (t * 1e9).astype("timedelta64[ns]")
    csv_path = os.path.join(d, "month_wide.csv")
    wide = pa.table(
        {
            "timestamp": pa.array(np.datetime_as_string(ns, unit="s", timezone="UTC")),
            U: pa.array(np.round(u, 5)),
            Y: pa.array(np.round(y, 5)),
        }
    )
    pacsv.write_csv(wide, csv_path)
    # long: the loop at 1 s, 98 other tags at 60 s, sorted by tag, in row groups
    rng = np.random.default_rng(1)
    tags, times, values = [U, Y], [ns, ns], [u, y]
    slow = ns[::60]
    for k in range(98):
        tags.append(f"AREA{k // 10}.TAG{k:03d}")
        times.append(slow)
        values.append(
            50 + np.sin(np.arange(slow.size) / 500.0 + k) + 0.01 * rng.standard_normal(slow.size)
        )
    order = np.argsort(tags, kind="stable")
    tag_col = np.concatenate([np.full(times[i].size, tags[i], dtype=object) for i in order])
    long = pa.table(
        {
            "tag": pa.array(tag_col).dictionary_encode(),
            "time": pa.array(np.concatenate([times[i] for i in order]), pa.timestamp("ns", "UTC")),
            "value": pa.array(np.concatenate([values[i] for i in order])),
        }
    )
    pq_path = os.path.join(d, "plant_long_100tags.parquet")
    pq.write_table(long, pq_path, row_group_size=1 << 20)
    return csv_path, pq_path


def child(mode: str, path: str) -> None:
    import pandas  # noqa: F401  (pyarrow imports it at its first pa.array(); not measured)
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq
    import scipy.optimize  # noqa: F401
    import scipy.signal  # noqa: F401

    import relayid.analyze as an
    import relayid.io.tabular.csv  # noqa: F401
    import relayid.io.tabular.parquet  # noqa: F401

    def work() -> int:
        if mode == "bare":
            if path.endswith(".csv"):
                return int(pacsv.read_csv(path).num_rows)
            return int(pq.read_table(path).num_rows)
        if mode == "read":  # relayid's reading alone, with the SHA-256 every report carries
            from relayid import io

            rec = io.read(path, u=U, y=Y, defer_hash=True)
            assert rec.source.resolved().sha256 is not None
            return int(rec.y.t.size)
        if mode == "find":  # reading, the sampling model and the segmenter: what the month costs
            from relayid import io, sampling, segment

            # as analyze_file reads: the SHA-256 joined after the segmenter, and counted
            rec = io.read(path, u=U, y=Y, defer_hash=True)
            found = segment.segment(
                rec, an.AnalysisOptions().segment_options(), sampling.describe(rec)
            )
            assert rec.source.resolved().sha256 is not None
            return len(found.tests)
        jobs = (os.cpu_count() or 1) if mode == "jobs" else 1  # jobs: as `relayid analyze`
        rep = an.analyze_file(path, u=U, y=Y, jobs=jobs).to_dict()
        return int(sum(t["periods"]["count"] for t in rep["tests"]))

    measure_in_child(work)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="one run of each, no jobs=N run")
    ap.add_argument("--keep", help="write (or reuse) the files in this directory")
    ap.add_argument("--child", nargs=2, metavar=("MODE", "PATH"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(*args.child)
        return 0
    tmp = None
    d = args.keep or (tmp := tempfile.mkdtemp(prefix="bench-long-"))
    paths = [os.path.join(d, "month_wide.csv"), os.path.join(d, "plant_long_100tags.parquet")]
    try:
        if not all(os.path.exists(p) for p in paths):
            t0 = time.perf_counter()
            paths = list(write(d))
            print(f"wrote the month in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        repeat = 1 if args.quick else args.repeat
        load0 = os.getloadavg()[0]
        rows, ratios = [], []
        for path in paths:
            res: dict[str, list[dict[str, float]]] = {
                "bare": [],
                "read": [],
                "find": [],
                "relayid": [],
            }
            if not args.quick:
                res["jobs"] = []
            for _ in range(repeat):  # interleaved, so drifts hit both alike
                for mode in res:
                    res[mode].append(run_child(__file__, mode, path))
            best = {m: min(r["seconds"] for r in rs) for m, rs in res.items()}
            cpu = {m: min(r["cpu"] for r in rs) for m, rs in res.items()}
            mem = {m: min(r["peak_mib"] - r["base_mib"] for r in rs) for m, rs in res.items()}
            size = os.path.getsize(path) / 2**20
            name = os.path.basename(path)
            bare = "pyarrow read_csv" if path.endswith(".csv") else "pyarrow read_table"
            what = {
                "bare": f"{bare} (whole file)",
                "read": "relayid read (with the SHA-256)",
                "find": "relayid read + find the tests",
                "relayid": "relayid analyze_file",
                "jobs": f"relayid analyze_file, jobs={os.cpu_count()} (`relayid analyze`'s "
                "default)",
            }
            for m in res:
                got = res[m][0]["rows"]
                result = {
                    "bare": f"{got:,.0f} rows",
                    "read": f"{got:,.0f} samples of y",
                    "find": f"{got:.0f} tests",
                }.get(m, f"{got:.0f} settled periods")
                extra = ""
                if m == "jobs":
                    kids = max(r["children_peak_mib"] for r in res["jobs"])
                    extra = f" (+ workers' peak RSS {kids:.0f}, pages shared with it)"
                rows.append(
                    f"| {name} | {size:.0f} | {what[m]} | {result} | {best[m]:.2f} | {cpu[m]:.2f} "
                    f"| {mem[m]:.0f}{extra} |"
                )
            for m in res:
                if m != "bare":
                    ratios.append(
                        (
                            name,
                            m,
                            best[m] / best["bare"],
                            cpu[m] / cpu["bare"],
                            mem[m] / max(mem["bare"], 1e-9),
                        )
                    )
            ratios.append((name, "per test", (best["relayid"] - best["find"]) / 4, math.nan, 0.0))
            n_m = res["read"][0]["rows"] / 1e6
            seg = (cpu["find"] - cpu["read"]) / n_m  # the sampling model and the segmenter
            ratios.append((name, "segment", seg, math.nan, 0.0))
        load1 = os.getloadavg()[0]
        print(
            f"A month at 1 s with four relay tests among PI operation; {machine()}\n\n"
            f"(best of {repeat} fresh processes each, interleaved; load average {load0:.1f} "
            f"before, {load1:.1f} after)\n\n"
            "| file | size [MiB] | contender | result | best time [s] | best CPU time [s] "
            "| peak RSS increase [MiB] |\n|---|---|---|---|---|---|---|"
        )
        print("\n".join(rows))
        print()
        # what the analysis found (untimed, in this process): each test's area-ratio Kp
        from relayid.analyze import analyze_file

        for path in paths:
            kps = [
                t["estimates"]["Kp"]["value"]
                for t in analyze_file(path, u=U, y=Y).to_dict()["tests"]
            ]
            print(
                f"{os.path.basename(path)}: Kp of the tests found "
                + ", ".join(f"{k:.4g}" for k in kps)
                + f" (process gains {', '.join(f'{g:g}' for g in GAINS)})"
            )
        # the SHA-256 every report carries, alone (hashlib over the file, in this process)
        from relayid.io import file_sha256

        for path in paths:
            t0 = time.perf_counter()
            file_sha256(path)
            print(f"{os.path.basename(path)}: its SHA-256 alone: {time.perf_counter() - t0:.2f} s")
        goals = {"read": 1.5, "find": 1.5, "relayid": 4.0, "jobs": 4.0}
        for name, m, rt, rc, rm in ratios:
            if m == "per test":
                print(f"{name}: the analysis of one test (estimates, fits, replay): {rt:.2f} s")
                continue
            if m == "segment":
                ok = rt <= 0.2
                print(
                    f"{name}: finding the tests after the read (CPU, find - read): {rt:.3f} s "
                    f"per million samples (goal: <= 0.2: {'met' if ok else 'NOT met'})"
                )
                continue
            what = {
                "read": "read (with the SHA-256)",
                "find": "read + find the tests",
                "relayid": "analyze_file",
                "jobs": f"analyze_file (jobs={os.cpu_count()})",
            }[m]
            ok = rt <= goals[m]
            print(
                f"{name}: relayid {what} / bare read: time {rt:.2f} (CPU time {rc:.2f}), peak "
                f"memory {rm:.2f} (goal: time <= {goals[m]:g}: {'met' if ok else 'NOT met'})"
            )
    finally:
        if tmp:
            for f in os.listdir(tmp):
                os.unlink(os.path.join(tmp, f))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
