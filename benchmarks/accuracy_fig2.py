"""Reproduce the study of Figure 2 of Shen, Wu & Yu (1996).

FOPDT plants ``Kp e^{-Ds}/(tau s + 1)`` with ``Kp = 1``, ``tau = 10``, ``D/tau = 0.01 ... 1``,
under an output-biased relay whose bias is tuned (by bisection) until the oscillation of ``y``
has the bias ratio ``delta_a/a`` of each column (0 = ideal relay ... 0.6).  Prints the percent
error of the describing-function ``Ku`` (Eq. 1) and ``wu`` (Eq. 2) against the plant's true
ultimate point, and the area-ratio ``Kp`` (Eq. 20; undefined for the ideal relay, which has no
net area).

Run:  python benchmarks/accuracy_fig2.py [--quick]
"""

from __future__ import annotations

import argparse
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

TAU = 10.0


def run(plant: Plant, delta_o: float) -> dict[str, float]:
    Ku, wu = plant.ultimate()
    pu = 2 * math.pi / wu
    ts = min(0.01, pu / 2000)
    sim = simulate(
        plant, Relay(1.0, 0.0, delta_o), duration=14 * pu / (1 - delta_o), scan_time=ts, pre_time=pu
    )
    rec = Recording(
        {"u": Signal(sim.t, sim.u, "u", kind="step"), "y": Signal(sim.t, sim.y, "y")},
        SourceInfo("fig2", "simulation"),
    )
    test = find_relay_tests(rec)[0]
    e = paper_estimates(rec, test)
    return {
        "ratio": abs(e["delta_a"].value) / e["a"].value,
        "Ku": e["Ku"].value,
        "wu": e["wu"].value,
        "Kp": e["Kp"].value,
        "Ku_true": Ku,
        "wu_true": wu,
    }


def for_ratio(plant: Plant, target: float) -> dict[str, float]:
    if target == 0:
        return run(plant, 0.0)
    lo, hi = 0.0, 0.85
    res: dict[str, float] = {}
    for _ in range(12):
        mid = 0.5 * (lo + hi)
        res = run(plant, mid)
        if abs(res["ratio"] - target) < 0.004:
            break
        lo, hi = (mid, hi) if res["ratio"] < target else (lo, mid)
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer plants and ratios")
    args = ap.parse_args()
    d_over_tau = [0.01, 0.1, 1.0] if args.quick else [0.01, 0.05, 0.1, 0.2, 0.5, 1.0]
    ratios = [0.0, 0.3, 0.6] if args.quick else [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    results = {
        (r, q): for_ratio(Plant.fopdt(1.0, TAU, r * TAU), q) for r in d_over_tau for q in ratios
    }
    print(f"Figure 2 study (FOPDT, Kp = 1, tau = 10, output-biased relay h = 1); {machine()}\n")
    head = ["D/tau"] + [f"da/a={q:g}" for q in ratios]
    for _key, title, f in [
        (
            "Ku",
            "(A) error of Ku = 4h/(pi a) against the true Ku, %",
            lambda x: 100 * (x["Ku"] / x["Ku_true"] - 1),
        ),
        (
            "wu",
            "(B) error of wu = 2 pi/Pu against the true wu, %",
            lambda x: 100 * (x["wu"] / x["wu_true"] - 1),
        ),
        (
            "Kp",
            "(C) error of the area-ratio Kp against the true Kp = 1, % "
            "(the ideal relay has no net area)",
            lambda x: 100 * (x["Kp"] - 1) if x["ratio"] > 0.02 else None,
        ),
    ]:
        rows = [[f"{r:g}"] + [f(results[(r, q)]) for q in ratios] for r in d_over_tau]
        print(title + "\n\n" + table(head, rows) + "\n")
    worst = max(abs(results[k]["ratio"] - k[1]) for k in results)
    print(f"largest miss of the target delta_a/a: {worst:.3f}")


if __name__ == "__main__":
    main()
