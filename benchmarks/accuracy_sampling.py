"""Accuracy on logs stored the way historians store them (issue 11).

Each plant's relay test is simulated at a fine controller scan (307.3 scans a period, input bias
0.25 a, 20 periods, a steady baseline of 5 periods before), then stored as an archive would:

* ``scan`` -- every scan (the reference);
* ``every k`` -- every k-th scan for u and y (k = 2, 5, 10, 20: up to Pu/15);
* ``u/y rates`` -- u every 10th scan, y every 4th scan starting 1 scan later;
* ``exception`` -- u on change, y exception-reported with a deadband of 0.5 % of a;
* ``swinging door d`` -- u on change, y swinging-door compressed with a deviation of d % of a;
* ``every 10, 4 digits`` -- every 10th scan, values rounded to 4 significant digits;

written as a Parquet export with the real writer and read back by ``relayid.analyze_file``.
The table gives per plant and storage the error of the area-ratio ``Kp``, of the exact
``Ku``/``wu`` (``tests[].ultimate``) and of the recommended model's parameters (largest, in %
of the true values; the fourth-order lag has no true FOPDT/SOPDT parameters), and whether a
model was recommended.  Noise-free; ``--noise`` adds measurement noise N/S = 0.01 (and a
hysteresis of 3 noise standard deviations).

Run:  python benchmarks/accuracy_sampling.py [--quick] [--noise]
"""

from __future__ import annotations

import argparse
import datetime as dt
import math
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np  # noqa: E402
from _common import machine, table  # noqa: E402

from relayid.analyze import analyze_file  # noqa: E402
from relayid.io.archive import store_series  # noqa: E402
from relayid.io.writers import write_parquet  # noqa: E402
from relayid.plant import Plant  # noqa: E402
from relayid.simulate import Relay, simulate  # noqa: E402

EPOCH = dt.datetime(2026, 3, 5, 8, tzinfo=dt.timezone.utc)

PLANTS = [
    ("FOPDT lag-dominant 2.5e^-8s/(40s+1)", Plant.fopdt(2.5, 40.0, 8.0), "fopdt"),
    ("FOPDT delay-dominant e^-10s/(5s+1)", Plant.fopdt(1.0, 5.0, 10.0), "fopdt"),
    ("SOPDT 2e^-4s/((30s+1)(5s+1))", Plant.sopdt(2.0, 30.0, 5.0, 4.0), "sopdt"),
    ("SOPDT -0.8e^-1.5s/((12s+1)(3s+1))", Plant.sopdt(-0.8, 12.0, 3.0, 1.5), "sopdt"),
    ("1.5/(5s+1)^4", Plant.lags(1.5, [5.0, 5.0, 5.0, 5.0]), None),
]


def storages(a: float) -> list[tuple[str, dict[str, str], int | None]]:
    """(name, {u: rule, y: rule}, digits) of every storage, for an oscillation amplitude a."""
    out: list[tuple[str, dict[str, str], int | None]] = [("scan", {"u": "scan", "y": "scan"}, None)]
    out += [(f"every {k}", {"u": f"every:{k}", "y": f"every:{k}"}, None) for k in (2, 5, 10, 20)]
    out.append(("u/y rates", {"u": "every:10", "y": "every:4:1"}, None))
    out.append(("exception", {"u": "on-change", "y": f"deadband:{0.005 * a:.6g}"}, None))
    out += [
        (f"swinging door {d}%", {"u": "on-change", "y": f"swinging-door:{d / 100 * a:.6g}"}, None)
        for d in (0.5, 1, 2)
    ]
    out.append(("every 10, 4 digits", {"u": "every:10", "y": "every:10"}, 4))
    return out


def true_params(plant: Plant, structure: str | None) -> dict[str, float] | None:
    if structure == "fopdt":
        return {"Kp": plant.gain, "tau": plant.den[0], "D": plant.delay}
    if structure == "sopdt":
        t1, t2 = sorted(-1 / np.roots(plant.den).real, reverse=True)
        return {"Kp": plant.gain, "tau1": t1, "tau2": t2, "D": plant.delay}
    return None


def simulate_test(plant: Plant, noise: float, seed: int = 1):  # type: ignore[no-untyped-def]
    """The scan-rate relay test of ``plant`` and its DF amplitude a."""
    pos = Plant(plant.num, plant.den, plant.delay, abs(plant.gain))
    Ku, wu = pos.ultimate()
    pu = 2 * math.pi / wu
    a = 4 / (math.pi * Ku)
    sigma = noise * a
    relay = Relay(h=1.0, delta_i=0.25 * a, hysteresis=3 * sigma)
    sim = simulate(
        plant,
        relay,
        duration=20 * pu,
        scan_time=pu / 307.3,
        u0=50.0,
        y0=20.0,
        pre_time=5 * pu,
        noise_std=sigma,
        seed=seed,
        action=1 if plant.gain > 0 else -1,
    )
    return sim, a, Ku, wu


def run_case(
    plant: Plant,
    structure: str | None,
    store: dict[str, str],
    digits: int | None,
    noise: float,
    folder: Path,
    name: str,
) -> dict[str, object]:
    sim, a, Ku, wu = simulate_test(plant, noise)
    series = store_series(
        sim.t, {"TIC.OP": (sim.u, store["u"]), "TIC.PV": (sim.y, store["y"])}, digits=digits
    )
    path = folder / f"{name}.parquet"
    write_parquet(path, series, EPOCH)
    try:
        rep = analyze_file(path, u="TIC.OP", y="TIC.PV").to_dict()
    except Exception as err:  # noqa: BLE001 - the benchmark reports the failure
        return {"error": str(err)}
    tests = rep["tests"]
    t = max(tests, key=lambda x: x["periods"]["count"])
    kp = t["estimates"]["Kp"]["value"]
    ult = t.get("ultimate") or {}
    rec = t.get("recommended")
    truth = true_params(plant, structure)
    perr = None
    if rec and truth and rec["structure"] == structure:
        perr = max(abs(rec["params"][k] - v) / abs(v) for k, v in truth.items())

    def pct(x: float | None, ref: float) -> float | None:
        return None if x is None else 100 * (x - ref) / abs(ref)

    return {
        "tests": len(tests),
        "kp": pct(kp, plant.dc_gain),
        "ku": pct(ult.get("Ku"), Ku),
        "wu": pct(ult.get("wu"), wu),
        "model": rec["structure"] if rec else "none",
        "perr": None if perr is None else 100 * perr,
        "warnings": sorted({w["code"] for w in t["warnings"]}),
        "samples_y": rep["source"]["samples"]["y"],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two plants, five storages")
    ap.add_argument("--noise", action="store_true", help="N/S = 0.01 instead of noise-free")
    ap.add_argument("--plants", help="comma-separated indices of PLANTS to run")
    args = ap.parse_args()
    noise = 0.01 if args.noise else 0.0
    plants = PLANTS
    if args.plants:
        plants = [PLANTS[int(i)] for i in args.plants.split(",")]
    elif args.quick:
        plants = [PLANTS[0], PLANTS[2]]
    print(
        "Accuracy on stored logs (relay h = 1, input bias 0.25 a, 307.3 scans a period, 20 "
        f"periods, N/S = {noise:g}; errors in % of the plant's true values); {machine()}"
    )
    print()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for pname, plant, structure in plants:
            _sim, a, _Ku, _wu = simulate_test(plant, noise)
            sts = storages(a)
            if args.quick:
                sts = [sts[0], sts[3], sts[4], sts[6], sts[9]]
            for i, (sname, store, digits) in enumerate(sts):
                r = run_case(plant, structure, store, digits, noise, Path(tmp), f"c{i}")
                if "error" in r:
                    rows.append(
                        [pname, sname, "-", "-", "-", "-", "error: " + str(r["error"])[:60], "-"]
                    )
                else:
                    rows.append(
                        [
                            pname,
                            sname,
                            r["samples_y"],
                            r["tests"],
                            r["kp"],
                            r["ku"],
                            r["wu"],
                            r["model"],
                            r["perr"],
                            ", ".join(r["warnings"]) or "-",
                        ]
                    )
                print(
                    "  ".join(str(c) if not isinstance(c, float) else f"{c:.3g}" for c in rows[-1]),
                    file=sys.stderr,
                )
    print(
        table(
            [
                "plant",
                "storage",
                "samples of y",
                "tests",
                "Kp",
                "Ku exact",
                "wu exact",
                "recommended",
                "max param err",
                "warnings",
            ],
            rows,
        )
    )


if __name__ == "__main__":
    main()
