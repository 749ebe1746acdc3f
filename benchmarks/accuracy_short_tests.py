"""Short and aborted relay tests against the long test of the same relay (issue 12).

The FOPDT ``2 e^-20s/(120s+1)`` under PI control, a relay test of ``h = 2`` with input bias
``+-0.25 a`` and noise ``0.002 a`` stopped after 1.3-3.3 periods, ten minutes of PI operation
either side, simulated at a 0.5 s scan and stored every 2nd scan as one Parquet export; each
estimate compared with the 20-period test of the same relay (which the paper's formulas give,
not the plant's exact ultimate point: the describing function's own error is not what a short
test adds).

Usage:  python benchmarks/accuracy_short_tests.py > /tmp/short.txt
        python scripts/readme_insert.py short_tests /tmp/short.txt docs/every-test.md

``--quick``: the input bias +0.25 a, stopped after 1.3, 1.6 and 2.3 periods (the same columns;
tests/test_benchmark_tables.py checks the committed table against it).
"""

from __future__ import annotations

import datetime as dt
import math
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, table  # noqa: E402

from relayid.analyze import analyze_file  # noqa: E402
from relayid.errors import RelayIdError  # noqa: E402
from relayid.io.archive import store_series  # noqa: E402
from relayid.io.writers import write_parquet  # noqa: E402
from relayid.plant import Plant  # noqa: E402
from relayid.simulate import Relay, simulate  # noqa: E402

EPOCH = dt.datetime(2026, 3, 5, tzinfo=dt.timezone.utc)


def export(path: Path, periods: float, bias: float) -> Path:
    plant = Plant.fopdt(2.0, 120.0, 20.0)
    Ku, wu = plant.ultimate()
    a = 4 * 2.0 / (math.pi * Ku)
    sim = simulate(
        plant,
        Relay(h=2.0, delta_i=bias * a),
        duration=periods * 2 * math.pi / wu,
        scan_time=0.5,
        u0=40.0,
        y0=80.0,
        pre_time=600.0,
        post_time=600.0,
        noise_std=0.002 * a,
        normal_pi=(0.25, 120.0),
        seed=1,
    )
    series = store_series(sim.t, {"TIC.OP": (sim.u, "every:2"), "TIC.PV": (sim.y, "every:2")})
    write_parquet(path, series, EPOCH)
    return path


def rel(t: dict, ref: dict, k: str) -> str:  # type: ignore[type-arg]
    v, r = t["estimates"][k]["value"], ref["estimates"][k]["value"]
    return "null" if v is None or r is None else f"{100 * (v / r - 1):+.2f} %"


def main() -> int:
    quick = "--quick" in sys.argv[1:]
    tmp = Path(tempfile.mkdtemp(prefix="relayid-short-"))
    rows = []
    for bias in (0.25,) if quick else (0.25, -0.25):
        ref = analyze_file(
            export(tmp / f"long{bias}.parquet", 20.0, bias), u="TIC.OP", y="TIC.PV"
        ).to_dict()["tests"][0]
        for periods in (1.3, 1.6, 2.3) if quick else (1.3, 1.6, 1.8, 2.3, 2.6, 3.3):
            path = export(tmp / f"{periods}{bias}.parquet", periods, bias)
            try:
                t = analyze_file(path, u="TIC.OP", y="TIC.PV").to_dict()["tests"][0]
            except RelayIdError as err:
                msg = str(err).split(": ")[-1].split(" (")[0]  # what it found, not the path
                rows.append([f"{periods:g}", f"{bias:+g} a", "refused: " + msg, "", "", "", "", ""])
                continue

            codes = [
                w["code"] for w in t["warnings"] if w["code"] in ("not-settled", "few-periods")
            ]
            rows.append(
                [
                    f"{periods:g}",
                    f"{bias:+g} a",
                    str(t["periods"]["count"]),
                    t["periods"]["starts_on"],
                    rel(t, ref, "Ku"),
                    rel(t, ref, "Pu"),
                    rel(t, ref, "Kp"),
                    ", ".join(codes),
                ]
            )
    print(f"Short tests against the 20-period test of the same relay; {machine()}\n")
    print(
        table(
            [
                "periods",
                "input bias",
                "whole periods used",
                "starts on",
                "Ku",
                "Pu",
                "Kp",
                "warnings",
            ],
            rows,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
