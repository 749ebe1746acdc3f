"""Write ``sample_logs/``: the paper's Examples 1, 3 and 4 simulated with relayid.simulate,
in every supported format, each with its expected report under ``sample_logs/expected/``.

Run from the repository root:  python scripts/make_sample_logs.py
The recordings are deterministic (no random noise), so a fresh analysis must reproduce the
expected reports; tests/test_sample_logs.py checks that it does.
"""

from __future__ import annotations

import datetime as dt
import os
import sys
from collections.abc import Callable
from pathlib import Path

from relayid.analyze import analyze_file
from relayid.io import export
from relayid.plant import Plant
from relayid.report import write_report
from relayid.simulate import Relay, simulate

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "sample_logs"
EPOCH = dt.datetime(2026, 3, 5, 8, 0, tzinfo=dt.timezone.utc)

#: name -> (plant, delta_i, test duration [s]); h = 1 as in the paper
EXAMPLES: dict[str, tuple[Plant, float, float]] = {
    "ex1_wood_berry": (Plant.fopdt(12.8, 16.8, 1.0), 0.1, 80.0),
    "ex3_fopdt": (Plant.fopdt(1.0, 10.0, 2.0), 0.05, 150.0),
    "ex4_sopdt": (Plant.sopdt(1.0, 10.0, 1.0, 2.0), 0.05, 210.0),
}
U0, Y0 = 50.0, 20.0
NAMES = {"u": "TIC101.OP", "y": "TIC101.PV", "sp": "TIC101.SP"}

Writer = Callable[[Path, dict, dt.datetime], None]


def writers() -> dict[str, Writer]:
    """suffix -> writer, for every format the package can write."""
    return {
        ".csv": lambda p, s, e: export.write_csv(p, s, e),
        ".parquet": lambda p, s, e: export.write_parquet(p, s, e),
    }


def main() -> int:
    os.chdir(ROOT)  # report paths relative to the repository
    (OUT / "expected").mkdir(parents=True, exist_ok=True)
    for name, (plant, delta_i, duration) in EXAMPLES.items():
        sim = simulate(plant, Relay(1.0, delta_i), duration=duration, scan_time=0.01,
                       u0=U0, y0=Y0, pre_time=30.0, post_time=30.0)
        series = sim.series(NAMES)
        for suffix, write in writers().items():
            path = OUT / f"{name}{suffix}"
            write(path, series, EPOCH)
            rel = path.relative_to(ROOT)
            report = analyze_file(rel, u=NAMES["u"], y=NAMES["y"], sp=NAMES["sp"])
            write_report(report, OUT / "expected" / f"{path.name}.json")
            print(f"wrote {rel} ({path.stat().st_size // 1024} KiB) and its expected report")
    return 0


if __name__ == "__main__":
    sys.exit(main())
