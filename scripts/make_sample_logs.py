"""Write ``sample_logs/``: the paper's Examples 1, 3 and 4 simulated with relayid.simulate,
in every supported format, each with its expected report under ``sample_logs/expected/``.

Run from the repository root:  python scripts/make_sample_logs.py
With ``--only SUFFIX`` (``.datalink.xlsx``) only the logs of that format are written, with
their expected reports.  With ``--reports-only`` the committed logs are kept and only their
expected reports are rewritten (after a change of the analysis's numerics;
tests/test_sample_logs.py then checks the new reports against the true plant).
The recordings are deterministic (no random noise), so a fresh analysis must reproduce the
expected reports; tests/test_sample_logs.py checks that it does.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import shutil
import sys
from collections.abc import Callable
from pathlib import Path

from relayid.analyze import analyze_file
from relayid.io.writers import write_csv, write_parquet
from relayid.plant import Plant
from relayid.report import write_report
from relayid.simulate import Relay, simulate

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "sample_logs"
EPOCH = dt.datetime(2026, 3, 5, 8, 0, tzinfo=dt.timezone.utc)

#: name -> (plant, delta_i, test duration [s], scan time [s]); h = 1 as in the paper
EXAMPLES: dict[str, tuple[Plant, float, float, float]] = {
    "ex1_wood_berry": (Plant.fopdt(12.8, 16.8, 1.0), 0.1, 80.0, 0.01),
    "ex3_fopdt": (Plant.fopdt(1.0, 10.0, 2.0), 0.05, 150.0, 0.01),
    "ex4_sopdt": (Plant.sopdt(1.0, 10.0, 1.0, 2.0), 0.05, 210.0, 0.01),
    # the same plant logged at 50 ms, in every other format and layout (smaller files)
    "ex4_sopdt_50ms": (Plant.sopdt(1.0, 10.0, 1.0, 2.0), 0.05, 210.0, 0.05),
}
U0, Y0 = 50.0, 20.0
NAMES = {"u": "TIC101.OP", "y": "TIC101.PV", "sp": "TIC101.SP"}

Writer = Callable[[Path, dict, dt.datetime], object]
TOPICS = {"u": "/tic101/op", "y": "/tic101/pv", "sp": "/tic101/sp"}


def _bad_rows(n: int, count: int = 40) -> dict[int, str]:
    """Spoil ``count`` samples of the PV: PI digital states, NaN and bad-quality flags."""
    import numpy as np

    states = ["Bad Input", "I/O Timeout", "Comm Fail", "Scan Off", "nan", "quality"]
    idx = np.random.default_rng(5).choice(np.arange(10, n - 10), count, replace=False)
    return {int(i): states[k % len(states)] for k, i in enumerate(sorted(idx))}


def writers(n: int) -> dict[str, tuple[dict[str, str], Writer]]:
    """file name suffix -> (signal names, writer): every format and layout relayid reads."""
    from relayid import testing

    bad = {NAMES["y"]: _bad_rows(n)}
    return {
        ".csv": (NAMES, lambda p, s, e: write_csv(p, s, e)),
        ".parquet": (NAMES, lambda p, s, e: write_parquet(p, s, e)),
        ".long.csv": (
            NAMES,
            lambda p, s, e: write_csv(p, s, e, layout="long", quality="text", bad=bad),
        ),
        ".long.parquet": (
            NAMES,
            lambda p, s, e: write_parquet(p, s, e, layout="long", quality="opc", bad=bad),
        ),
        ".mcap": (TOPICS, lambda p, s, e: testing.write_mcap_ros2(p, s, e)),
        ".json.mcap": (TOPICS, lambda p, s, e: testing.write_mcap_json(p, s, e)),
        ".bag": (TOPICS, lambda p, s, e: testing.write_rosbag1(p, s, e, compression="lz4")),
        ".ros2": (TOPICS, lambda p, s, e: testing.write_rosbag2(p, s, e, storage="sqlite3")),
        # a PI DataLink export in Excel: title rows above the header, a notes sheet first
        ".datalink.xlsx": (NAMES, lambda p, s, e: testing.write_datalink_xlsx(p, s, e)),
    }


#: which examples go out in which formats (all three in the wide tables; one in the rest)
FORMATS_OF = {
    "ex1_wood_berry": (".csv", ".parquet"),
    "ex3_fopdt": (".csv", ".parquet"),
    "ex4_sopdt": (".csv", ".parquet"),
    "ex4_sopdt_50ms": (
        ".long.csv",
        ".long.parquet",
        ".mcap",
        ".json.mcap",
        ".bag",
        ".ros2",
        ".datalink.xlsx",
    ),
}


def write_truth() -> Path:
    """``sample_logs/expected/truth.json``: the true plant of every sample log beside its
    expected report (structure, parameters, exact ultimate point, scan), for
    tests/test_sample_logs.py to check the reports against the truth, not only against the
    previous run."""
    import numpy as np

    truth = {}
    for name, (plant, delta_i, duration, scan) in EXAMPLES.items():
        Ku, wu = plant.ultimate()
        lags = sorted((-1.0 / r.real for r in np.roots(plant.den)), reverse=True)
        if len(lags) == 1:
            structure, params = "fopdt", {"Kp": plant.gain, "tau": lags[0], "D": plant.delay}
        else:
            structure = "sopdt"
            params = {"Kp": plant.gain, "tau1": lags[0], "tau2": lags[1], "D": plant.delay}
        truth[name] = {
            "structure": structure,
            "params": params,
            "Ku": Ku,
            "wu_rad_s": wu,
            "scan_s": scan,
            "relay": {"h": 1.0, "delta_i": delta_i},
            "test_duration_s": duration,
            "files": [f"{name}{suffix}" for suffix in FORMATS_OF[name]],
        }
    path = OUT / "expected" / "truth.json"
    path.write_text(json.dumps(truth, indent=2) + "\n")
    return path


def rewrite_reports() -> int:
    """Analyse the committed logs again and rewrite their expected reports."""
    os.chdir(ROOT)
    for name in EXAMPLES:
        for suffix in FORMATS_OF[name]:
            expected = OUT / "expected" / f"{name}{suffix}.json"
            source = json.loads(expected.read_text())["source"]
            s = source["signals"]
            report = analyze_file(source["path"], u=s["u"], y=s["y"], sp=s["sp"])
            write_report(report, expected)
            print(f"rewrote {expected.relative_to(ROOT)}")
    return 0


def main() -> int:
    if sys.argv[1:] == ["--reports-only"]:
        return rewrite_reports()
    only = sys.argv[2] if sys.argv[1:2] == ["--only"] and len(sys.argv) == 3 else None
    os.chdir(ROOT)  # report paths relative to the repository
    (OUT / "expected").mkdir(parents=True, exist_ok=True)
    write_truth()
    for name, (plant, delta_i, duration, scan) in EXAMPLES.items():
        sim = simulate(
            plant,
            Relay(1.0, delta_i),
            duration=duration,
            scan_time=scan,
            u0=U0,
            y0=Y0,
            pre_time=30.0,
            post_time=30.0,
        )
        for suffix in FORMATS_OF[name]:
            if only is not None and suffix != only:
                continue
            names, write = writers(sim.t.size)[suffix]
            path = OUT / f"{name}{suffix}"
            if path.is_dir():
                shutil.rmtree(path)
            write(path, sim.series(names), EPOCH)
            rel = path.relative_to(ROOT)
            report = analyze_file(rel, u=names["u"], y=names["y"], sp=names["sp"])
            write_report(report, OUT / "expected" / f"{path.name}.json")
            size = (
                sum(f.stat().st_size for f in path.rglob("*"))
                if path.is_dir()
                else (path.stat().st_size)
            )
            print(f"wrote {rel} ({size // 1024} KiB) and its expected report")
    return 0


if __name__ == "__main__":
    sys.exit(main())
