"""The area-ratio Kp (Eq. 20) against the controller's scan: the paper's Examples 1, 3 and 4.

Each example's input-biased relay test (h = 1, the paper's delta_i, 20 periods after 10 s at
rest; noise-free) is simulated at scans from 5 to 200 ms and analysed as logged at the scan;
the table gives the relative error of Kp against the plant's true gain, and the scans a period.
The README's statement of Kp's precision comes from this table.

    python benchmarks/accuracy_kp_scan.py > /tmp/kp_scan.txt
    python scripts/readme_insert.py kp_scan /tmp/kp_scan.txt

``--quick``: Example 3's row alone (the same columns; tests/test_benchmark_tables.py checks the
committed table against it).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, table  # noqa: E402

from relayid.estimate import paper_estimates  # noqa: E402
from relayid.plant import Plant  # noqa: E402
from relayid.records import Recording, Signal, SourceInfo  # noqa: E402
from relayid.segment import find_relay_tests  # noqa: E402
from relayid.simulate import Relay, simulate  # noqa: E402

EXAMPLES = {  # the paper's Examples 1, 3, 4 (plant, delta_i)
    "Example 1: 12.8e^-s/(16.8s+1)": (Plant.fopdt(12.8, 16.8, 1.0), 0.1),
    "Example 3: e^-2s/(10s+1)": (Plant.fopdt(1.0, 10.0, 2.0), 0.05),
    "Example 4: e^-2s/((10s+1)(s+1))": (Plant.sopdt(1.0, 10.0, 1.0, 2.0), 0.05),
}
SCANS = (0.005, 0.01, 0.02, 0.05, 0.1, 0.2)


def kp_error(plant: Plant, delta_i: float, scan: float) -> float:
    pu = 2 * math.pi / plant.ultimate()[1]
    sim = simulate(plant, Relay(1.0, delta_i), duration=20 * pu, scan_time=scan, pre_time=10)
    rec = Recording(
        {"u": Signal(sim.t, sim.u, "u", kind="step"), "y": Signal(sim.t, sim.y, "y")},
        SourceInfo("kp-scan", "simulation"),
    )
    kp = paper_estimates(rec, find_relay_tests(rec)[0])["Kp"].value
    return (kp - plant.gain) / plant.gain


def main() -> int:
    quick = "--quick" in sys.argv[1:]
    rows = []
    for name, (plant, delta_i) in EXAMPLES.items():
        if quick and not name.startswith("Example 3"):
            continue
        pu = 2 * math.pi / plant.ultimate()[1]
        errs = [kp_error(plant, delta_i, s) for s in SCANS]
        rows.append([name, f"{pu / SCANS[0]:.0f}-{pu / SCANS[-1]:.0f}", *errs])
    print(
        "Area-ratio Kp, relative error against the true gain, 20 periods, noise-free, logged at "
        "the scan; "
        f"{machine()}\n"
    )
    print(table(["plant", "scans a period", *(f"{1000 * s:g} ms" for s in SCANS)], rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
