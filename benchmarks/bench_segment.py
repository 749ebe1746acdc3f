"""The segmenter's cost per million samples (issue 35: at most 0.2 s), against a bare pyarrow
read of the same file in the same run.

The files:

* the readers' 2 M-row wide CSV (``bench_read_csv.py``'s ``plant.csv`` with 5 extra tags: a
  square-wave relay through the whole file, 3,333 periods), its loop ``OP``/``PV``/``SP``;
* the month's wide CSV of ``bench_long_export.py`` (2.59 M samples at 1 s, four relay tests among
  PI operation).

Each repetition runs in a fresh child process (the first pass over fresh memory included, as a
user's ``relayid analyze`` pays it): the file is read and screened before the clock (the read is
``bench_long_export.py``'s and ``bench_read_*.py``'s subject), then ``relayid.sampling.describe``
and ``relayid.segment.segment`` are timed, wall and CPU; the bare read is ``pyarrow.csv.read_csv``
of the whole file in its own child.  Best of ``--repeat``, interleaved.

    python benchmarks/bench_segment.py [--repeat N] [--quick] [--keep DIR]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, measure_in_child, run_child  # noqa: E402

GOAL_S_PER_M = 0.2
ROLES = {
    "plant.csv": {"u": "OP", "y": "PV", "sp": "SP"},
    "month_wide.csv": {"u": "TIC.OP", "y": "TIC.PV"},
}
NAMES = {
    "plant.csv": "2 M-row wide CSV, relay through the file",
    "month_wide.csv": "a month at 1 s, four tests",
}


def child(mode: str, path: str) -> None:
    import pyarrow.csv as pacsv

    import relayid.analyze as an
    from relayid import io, sampling, screen, segment

    if mode == "bare":
        measure_in_child(lambda: int(pacsv.read_csv(path).num_rows))
        return
    rec = screen.screen(io.read(path, **ROLES[os.path.basename(path)]))  # (not timed)
    opts = an.AnalysisOptions().segment_options()

    def work() -> int:
        seg = segment.segment(rec, opts, sampling.describe(rec))
        return sum(len(t.periods) for t in seg.tests) * 1000 + len(seg.tests)

    measure_in_child(work)


def files(d: str) -> list[str]:
    """The two files in ``d`` (written when missing)."""
    import bench_long_export
    import bench_read_csv

    plant = os.path.join(d, "plant.csv")
    if not os.path.exists(plant):
        bench_read_csv.write(plant, 2_000_000, 5, False)
    month = os.path.join(d, "month_wide.csv")
    if not os.path.exists(month):
        bench_long_export.write(d)
    return [plant, month]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="one repetition")
    ap.add_argument("--keep", help="write (or reuse) the files in this directory")
    ap.add_argument("--child", nargs=2, metavar=("MODE", "PATH"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(*args.child)
        return 0
    repeat = 1 if args.quick else args.repeat
    tmp = None
    d = args.keep or (tmp := tempfile.mkdtemp(prefix="bench-segment-"))
    try:
        t0 = time.perf_counter()
        paths = files(d)
        print(f"files ready in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        load0 = os.getloadavg()[0]
        rows = []
        for path in paths:
            res: dict[str, list[dict[str, float]]] = {"bare": [], "segment": []}
            for _ in range(repeat):
                for mode in res:
                    res[mode].append(run_child(__file__, mode, path))
            rows.append((path, res))
        load1 = os.getloadavg()[0]
        print(
            f"The segmenter (sampling.describe + segment.segment) per million samples; {machine()}"
            f"\n\n(best of {repeat} fresh processes, interleaved; load average {load0:.1f} before, "
            f"{load1:.1f} after)\n"
        )
        print(
            "| file | samples | tests, periods | bare read [s] | segment [s] | segment CPU [s] "
            "| per M samples [s] | CPU per M samples [s] | goal |"
        )
        print("|---|---|---|---|---|---|---|---|---|")
        for path, res in rows:
            import pyarrow.csv as pacsv

            name = os.path.basename(path)
            n = pacsv.read_csv(path, convert_options=pacsv.ConvertOptions(include_columns=[]))
            m = n.num_rows / 1e6
            seg = min(r["seconds"] for r in res["segment"])
            cpu = min(r["cpu"] for r in res["segment"])
            bare = min(r["seconds"] for r in res["bare"])
            found = int(res["segment"][0]["rows"])
            ok = seg / m <= GOAL_S_PER_M
            ok_cpu = cpu / m <= GOAL_S_PER_M
            print(
                f"| {NAMES[name]} ({name}) | {n.num_rows:,} | {found % 1000}, {found // 1000:,} | "
                f"{bare:.3f} | {seg:.3f} | {cpu:.3f} | {seg / m:.3f} | {cpu / m:.3f} | "
                f"<= {GOAL_S_PER_M}: {'met' if ok else 'NOT met'} "
                f"(CPU time: {'met' if ok_cpu else 'NOT met'}) |"
            )
    finally:
        if tmp:
            for f in os.listdir(tmp):
                os.unlink(os.path.join(tmp, f))
            os.rmdir(tmp)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
