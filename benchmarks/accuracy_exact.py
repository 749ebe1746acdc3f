"""Accuracy of the exact identification (issue 5) against the describing function.

For each plant of a benchmark grid -- FOPDT with D/tau = 0.01 ... 1, SOPDT with tau2/tau1 =
0.1 ... 1, the fourth-order lag 1/(s+1)^4 without dead time -- a relay test is simulated (input
bias 0.25 a, 20 periods, about 120 scans a period, 3 periods of steady baseline) noise-free and
with measurement noise N/S = 0.02 (noise standard deviation over a, the half peak-to-peak
amplitude of y, here 4h/(pi Ku); relay hysteresis of 3 noise standard deviations so that the
relay does not chatter; 30 periods and bias 0.4 a).  The whole pipeline (relayid.analyze) runs on
it; the table gives, per plant, the error of the describing-function Ku = 4h/(pi a), wu = 2 pi/Pu
(estimates.Ku/wu) and of the exact ones (ultimate.Ku/wu) against the plant's true ultimate
point, the recommended model and the largest error of its parameters.

Run:  python benchmarks/accuracy_exact.py [--quick]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np  # noqa: E402
from _common import machine, table  # noqa: E402

from relayid.analyze import analyze  # noqa: E402
from relayid.plant import Plant  # noqa: E402
from relayid.records import Recording, Signal, SourceInfo  # noqa: E402
from relayid.simulate import Relay, simulate  # noqa: E402

FULL = [
    ("FOPDT D/tau=0.01", Plant.fopdt(1.0, 10.0, 0.1), "fopdt"),
    ("FOPDT D/tau=0.05", Plant.fopdt(1.0, 10.0, 0.5), "fopdt"),
    ("FOPDT D/tau=0.1", Plant.fopdt(1.0, 10.0, 1.0), "fopdt"),
    ("FOPDT D/tau=0.2", Plant.fopdt(1.0, 10.0, 2.0), "fopdt"),
    ("FOPDT D/tau=0.5", Plant.fopdt(1.0, 10.0, 5.0), "fopdt"),
    ("FOPDT D/tau=1", Plant.fopdt(1.0, 10.0, 10.0), "fopdt"),
    ("SOPDT tau2/tau1=0.1", Plant.sopdt(1.0, 10.0, 1.0, 1.0), "sopdt"),
    ("SOPDT tau2/tau1=0.2", Plant.sopdt(1.0, 10.0, 2.0, 1.0), "sopdt"),
    ("SOPDT tau2/tau1=0.5", Plant.sopdt(1.0, 10.0, 5.0, 1.0), "sopdt"),
    ("SOPDT tau2/tau1=1", Plant.sopdt(1.0, 10.0, 10.0, 1.0), "sopdt"),
    ("1/(s+1)^4", Plant.lags(1.0, [1.0, 1.0, 1.0, 1.0]), None),
]
QUICK = [FULL[0], FULL[3], FULL[5], FULL[6], FULL[9], FULL[10]]


def true_params(plant: Plant, structure: str) -> dict[str, float]:
    if structure == "fopdt":
        return {"Kp": plant.gain, "tau": plant.den[0], "D": plant.delay}
    t1, t2 = sorted(-1 / np.roots(plant.den).real, reverse=True)
    return {"Kp": plant.gain, "tau1": t1, "tau2": t2, "D": plant.delay}


def run(plant: Plant, ns: float) -> dict:
    Ku, wu = plant.ultimate()
    pu = 2 * math.pi / wu
    a = 4 / (math.pi * Ku)
    sigma = ns * a
    bias, periods = (0.4, 30) if ns else (0.25, 20)
    lags = [abs(1 / r.real) for r in np.roots(plant.den) if r.real != 0]
    sim = simulate(
        plant,
        Relay(1.0, bias * a, hysteresis=3 * sigma),
        duration=max(periods * pu, 4 * max(lags)),
        scan_time=pu / 120,
        pre_time=3 * pu,
        noise_std=sigma,
        seed=1,
    )
    rec = Recording(
        {"u": Signal(sim.t, sim.u, "u", kind="step"), "y": Signal(sim.t, sim.y, "y")},
        SourceInfo("bench", "simulation"),
    )
    return analyze(rec).to_dict()["tests"][0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="six plants instead of eleven")
    args = ap.parse_args()
    plants = QUICK if args.quick else FULL
    print(
        "Exact identification against the describing function (relay h = 1, input bias; "
        f"errors in % of the plant's true values); {machine()}\n"
    )
    header = [
        "plant",
        "N/S",
        "DF Ku",
        "DF wu",
        "exact Ku",
        "exact wu",
        "recommended",
        "max param err",
    ]
    rows = []
    for name, plant, structure in plants:
        Ku, wu = plant.ultimate()
        for ns in (0.0, 0.02):
            t = run(plant, ns)
            e, u, r = t["estimates"], t["ultimate"], t["recommended"]
            perr: object = "-"
            if structure and r["structure"] == structure:
                perr = max(
                    100 * abs(r["params"][k] - v) / abs(v)
                    for k, v in true_params(plant, structure).items()
                )
            elif structure:
                perr = f"wrong structure ({r['structure']})"
            rows.append(
                [
                    name,
                    f"{ns:g}",
                    100 * (e["Ku"]["value"] / Ku - 1),
                    100 * (e["wu"]["value"] / wu - 1),
                    100 * (u["Ku"] / Ku - 1),
                    100 * (u["wu"] / wu - 1),
                    r["structure"],
                    perr,
                ]
            )
    print(table(header, rows))


if __name__ == "__main__":
    main()
