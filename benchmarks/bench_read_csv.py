"""relayid.io.read of a 2 M-row wide CSV vs a bare ``pyarrow.csv.read_csv`` of it.

Files (written with relayid's own writer): ``timestamp, OP, PV, SP`` at 0.1 s (the loop alone:
relayid has to parse everything a bare read parses), the same plus 16 other tags (relayid
reads only the loop's columns), and a PI-style export (``;``, decimal comma,
``05-Mar-2026 08:00:00.000`` local times, junk lines; informational, no target).  Each
contender runs in fresh child processes (pyarrow, pandas -- which pyarrow loads at its first
``pa.array`` -- and relayid's readers are imported before the clock starts); best time and
smallest peak-RSS increase are shown.

The last column is the ratio of CPU time (user + system, all threads): less sensitive to other
load on the machine than wall time.

Target (issue 3): at most 1.5x the time of a bare ``pyarrow.csv.read_csv``.  (relayid's time
includes sniffing the dialect and the SHA-256 of the file for the report's ``source``; it runs
in a thread while pyarrow parses, and the last column shows what it costs alone.)

    python benchmarks/bench_read_csv.py [--quick] [--repeat N]
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, measure_in_child, run_child  # noqa: E402


def write(path: str, rows: int, extra: int, pi_style: bool) -> None:
    import numpy as np

    from relayid.io import writers

    t = np.arange(rows) * 0.1
    rng = np.random.default_rng(0)
    s = {
        "OP": (t, np.where(np.sin(2 * np.pi * t / 60) > 0, 60.0, 40.0)),
        "PV": (
            t,
            np.round(50 + np.sin(2 * np.pi * t / 60 - 0.7) + 0.01 * rng.standard_normal(rows), 4),
        ),
        "SP": (t, np.full(rows, 50.0)),
    }
    for k in range(extra):
        s[f"TAG{k:02d}"] = (t, np.round(rng.standard_normal(rows), 4))
    epoch = dt.datetime(2026, 3, 5, 7, tzinfo=dt.timezone.utc)
    if pi_style:
        writers.write_csv(
            path,
            s,
            epoch,
            delimiter=";",
            decimal=",",
            time_style="historian",
            timezone="Europe/Amsterdam",
            junk_before=["PI DataLink export", ""],
            junk_after=["End of data"],
        )
    else:
        writers.write_csv(path, s, epoch)


def child(mode: str, path: str) -> None:
    import pandas  # noqa: F401  (pyarrow imports it at its first pa.array(); not measured)
    import pyarrow.compute  # noqa: F401
    import pyarrow.csv as pacsv

    import relayid.io
    import relayid.io.tabular.csv  # noqa: F401

    for entry in relayid.io.FORMATS.values():  # detect_format imports every reader
        entry.load()

    def work() -> int:
        if mode == "sha256":
            rows = len(relayid.io.file_sha256(path))
        elif mode == "bare":
            if "pi" in os.path.basename(path):
                ro = pacsv.ReadOptions(skip_rows=2)
                po = pacsv.ParseOptions(delimiter=";", invalid_row_handler=lambda r: "skip")
                co = pacsv.ConvertOptions(decimal_point=",")
                rows = pacsv.read_csv(
                    path, read_options=ro, parse_options=po, convert_options=co
                ).num_rows
            else:
                rows = pacsv.read_csv(path).num_rows
        else:
            tz = "Europe/Amsterdam" if "pi" in os.path.basename(path) else None
            rec = relayid.io.read(path, u="OP", y="PV", sp="SP", timezone=tz)
            rows = len(rec.u)
        return rows

    measure_in_child(work)


def run(mode: str, path: str) -> dict[str, float]:
    return run_child(__file__, mode, path)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="200 k rows instead of 2 M")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--child", nargs=2, metavar=("MODE", "PATH"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(*args.child)
        return 0
    rows = 200_000 if args.quick else 2_000_000
    tmp = tempfile.mkdtemp(prefix="bench-csv-")
    cases = [
        ("loop.csv", 0, False, 1.5),
        ("plant.csv", 16, False, 1.5),
        ("pi_style.csv", 0, True, None),
    ]
    try:
        print(machine())
        print(f"{rows:,} rows per file\n")
        print(
            "| file | MiB | bare time [s] | relayid time [s] | time ratio | bare peak [MiB] "
            "| relayid peak [MiB] | target | sha256 alone [s] | CPU ratio |"
        )
        print("|---|---|---|---|---|---|---|---|---|---|")
        for name, extra, pi, target in cases:
            path = os.path.join(tmp, name)
            write(path, rows, extra, pi)
            res: dict[str, list[dict[str, float]]] = {"bare": [], "relayid": [], "sha256": []}
            for _ in range(args.repeat):
                for mode in res:
                    res[mode].append(run(mode, path))
            best = {m: min(r["seconds"] for r in rs) for m, rs in res.items()}
            cpu = {m: min(r["cpu"] for r in rs) for m, rs in res.items()}
            mem = {m: min(r["peak_mib"] - r["base_mib"] for r in rs) for m, rs in res.items()}
            ratio = best["relayid"] / best["bare"]
            verdict = (
                "-"
                if target is None
                else (f"<= {target}: {'met' if ratio <= target else 'NOT met'}")
            )
            print(
                f"| {name} | {os.path.getsize(path) / 2**20:.0f} | {best['bare']:.3f} | "
                f"{best['relayid']:.3f} | {ratio:.2f} | {mem['bare']:.0f} | "
                f"{mem['relayid']:.0f} | {verdict} | {best['sha256']:.3f} | "
                f"{cpu['relayid'] / cpu['bare']:.2f} |"
            )
            os.unlink(path)
    finally:
        for f in os.listdir(tmp):
            os.unlink(os.path.join(tmp, f))
        os.rmdir(tmp)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
