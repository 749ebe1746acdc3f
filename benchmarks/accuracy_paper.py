"""relayid against the numbers Shen, Wu & Yu (1996) print for their Examples 1, 3 and 4.

Each example's input-biased relay test (h = 1, the paper's delta_i) is simulated at a 1 ms scan
(the paper's results are continuous-time), written to CSV and analysed with
``relayid.analyze_file``; the table lists the paper's printed value, relayid's, and their
relative difference.  The paper prints 3-4 digits, so differences of a few 1e-4 are its rounding
and its own simulation.  ``tests/test_paper_examples.py`` holds the same comparisons at the
tolerance the README states from this table.

    python benchmarks/accuracy_paper.py > /tmp/paper.txt
    python scripts/readme_insert.py paper /tmp/paper.txt

``--quick``: Example 3's rows alone (the same columns; tests/test_benchmark_tables.py checks the
committed table against it).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine, table  # noqa: E402

from relayid.analyze import analyze_file  # noqa: E402
from relayid.io.writers import write_csv  # noqa: E402
from relayid.plant import Plant  # noqa: E402
from relayid.simulate import Relay, simulate  # noqa: E402

#: (plant, delta_i, test duration [s], {quantity: printed value}); "atv FOPDT tau" etc. are
#: the paper's Eqs. 28-33 fits
EXAMPLES = {
    "Example 1": (
        Plant.fopdt(12.8, 16.8, 1.0),
        0.1,
        60.0,
        {"Kp": 12.79, "Kp_df": 18.87, "a": 0.7397, "delta_a": 0.0942, "Ku": 1.72, "wu": 1.616},
    ),
    "Example 3": (
        Plant.fopdt(1.0, 10.0, 2.0),
        0.05,
        100.0,
        {
            "Kp": 0.999,
            "Ku": 7.023,
            "wu": 0.855,
            "atv FOPDT tau": 8.118,
            "atv FOPDT D": 2.005,
            "atv SOPDT tau1": 8.118,
            "atv SOPDT tau2": 0.0035,
        },
    ),
    "Example 4": (
        Plant.sopdt(1.0, 10.0, 1.0, 2.0),
        0.05,
        130.0,
        {
            "Kp": 0.998,
            "Ku": 6.553,
            "wu": 0.597,
            "atv FOPDT tau": 10.82,
            "atv FOPDT D (Eq. 30)": 2.89,
            "atv SOPDT tau1": 9.14,
            "atv SOPDT tau2": 1.044,
        },
    ),
}


def relayid_values(test: dict) -> dict[str, float]:  # type: ignore[type-arg]
    e = test["estimates"]
    out = {k: e[k]["value"] for k in ("Kp", "Kp_df", "a", "delta_a", "Ku", "wu")}
    atv = {m["structure"]: m["params"] for m in test["models"] if m["method"] == "atv"}
    out["atv FOPDT tau"] = atv["fopdt"]["tau"]
    out["atv FOPDT D"] = out["atv FOPDT D (Eq. 30)"] = atv["fopdt"]["D"]
    out["atv SOPDT tau1"] = atv["sopdt"]["tau1"]
    out["atv SOPDT tau2"] = atv["sopdt"]["tau2"]
    return out


def main() -> int:
    quick = "--quick" in sys.argv[1:]
    rows = []
    with tempfile.TemporaryDirectory() as d:
        for name, (plant, delta_i, duration, printed) in EXAMPLES.items():
            if quick and name != "Example 3":
                continue
            sim = simulate(
                plant, Relay(1.0, delta_i), duration=duration, scan_time=0.001, pre_time=20.0
            )
            path = Path(d) / "example.csv"
            write_csv(path, sim.series())
            got = relayid_values(analyze_file(path).to_dict()["tests"][0])
            for key, pub in printed.items():
                rows.append([name, key, f"{pub:g}", f"{got[key]:.5g}", (got[key] - pub) / pub])
    print(f"The paper's printed values against relayid's at a 1 ms scan; {machine()}\n")
    print(table(["example", "quantity", "paper", "relayid", "relative difference"], rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
