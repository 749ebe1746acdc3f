"""Monte Carlo calibration of the 95 % intervals of Kp, Ku, wu.

Noisy simulated biased-relay tests (measurement noise N/S = sigma/a = 0.02 as in the paper's
Figure 4; relay without hysteresis, so it chatters and relayid merges the chatter, and on two
plants also with a hysteresis of 3 noise standard deviations) on several plants, many seeds
each.  For n = 3, 5, 10, 20 settled periods (taken in order from the first,
as ``tests[].convergence`` does) it counts how often the 95 % interval holds the true Kp of the
plant, and how often the intervals of Ku (from the peaks), Ku_fundamental and wu hold the
values of the same estimators on the noise-free twin (their target: the describing-function
values, not the plant's true ultimate point, which the describing function misses by 10-20 %).
Target: 93-97 % at n >= 5.  Over all periods it also counts how often the intervals of the
exact ultimate point and of the recommended model's parameters hold the plant's true values.

Run:  python benchmarks/coverage_kp.py [--seeds 200] [--quick] [--plants 2,3]

``--plants``: the indices of the plants run (of PLANTS, in order), without the drifting test;
tests/test_benchmark_tables.py runs ``--seeds 20 --plants 2`` and checks the committed table's
cells of that plant within their Monte Carlo error.
"""

from __future__ import annotations

import argparse
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np  # noqa: E402
from _common import machine, table  # noqa: E402

from relayid.analyze import analyze  # noqa: E402
from relayid.errors import AnalysisError  # noqa: E402
from relayid.plant import Plant  # noqa: E402
from relayid.records import Recording, Signal, SourceInfo  # noqa: E402
from relayid.simulate import Relay, simulate  # noqa: E402

NS = (3, 5, 10, 20)
_FO = Plant.fopdt(1.0, 10.0, 2.0)
_SO = Plant.sopdt(1.0, 10.0, 1.0, 2.0)
# name: (plant, delta_i, hysteresis in units of the noise's standard deviation)
PLANTS = {
    "Wood-Berry, delta_i=0.1": (Plant.fopdt(12.8, 16.8, 1.0), 0.1, 0.0),
    "Wood-Berry, delta_i=0.3": (Plant.fopdt(12.8, 16.8, 1.0), 0.3, 0.0),
    "FOPDT 1/(10s+1) e^-2s, delta_i=0.05": (_FO, 0.05, 0.0),
    "SOPDT 1/((10s+1)(s+1)) e^-2s, delta_i=0.05": (_SO, 0.05, 0.0),
    "FOPDT as above, hysteresis 3 sigma": (_FO, 0.05, 3.0),
    "SOPDT as above, hysteresis 3 sigma": (_SO, 0.05, 3.0),
}


def _run(
    plant: Plant, delta_i: float, noise: float, seed: int, pu: float, hyst: float = 0.0
) -> dict | None:
    sim = simulate(
        plant,
        Relay(1.0, delta_i, hysteresis=hyst),
        duration=26 * pu,
        scan_time=0.01,
        pre_time=10 * pu,
        noise_std=noise,
        seed=seed,
    )
    return _first_test(sim, seed)


def _first_test(sim, seed: int) -> dict | None:  # type: ignore[no-untyped-def]
    """The first test of the analysis of a simulation (None: no usable test)."""
    rec = Recording(
        {"u": Signal(sim.t, sim.u, "u", kind="step"), "y": Signal(sim.t, sim.y, "y")},
        SourceInfo(f"seed{seed}", "simulation"),
    )
    try:
        return analyze(rec).to_dict()["tests"][0]
    except AnalysisError:
        return None


def one(args: tuple[str, int]) -> tuple[str, int, dict | None]:
    name, seed = args
    if name == DRIFT:
        return name, seed, _drifting(seed)
    plant, di, k = PLANTS[name]
    clean = _clean(name)
    noise = 0.02 * clean["a0"]
    return name, seed, _run(plant, di, noise, seed, clean["Pu"], k * noise)


DRIFT = "Wood-Berry, delta_i=0.3, drifting by 40 % of a"
_WB = ("fopdt", {"Kp": 12.8, "tau": 16.8, "D": 1.0})
TRUE_MODELS = {
    "Wood-Berry, delta_i=0.1": _WB,
    "Wood-Berry, delta_i=0.3": _WB,
    "FOPDT 1/(10s+1) e^-2s, delta_i=0.05": ("fopdt", {"Kp": 1.0, "tau": 10.0, "D": 2.0}),
    "SOPDT 1/((10s+1)(s+1)) e^-2s, delta_i=0.05": (
        "sopdt",
        {"Kp": 1.0, "tau1": 10.0, "tau2": 1.0, "D": 2.0},
    ),
}
TRUE_MODELS["FOPDT as above, hysteresis 3 sigma"] = TRUE_MODELS[
    "FOPDT 1/(10s+1) e^-2s, delta_i=0.05"
]
TRUE_MODELS["SOPDT as above, hysteresis 3 sigma"] = TRUE_MODELS[
    "SOPDT 1/((10s+1)(s+1)) e^-2s, delta_i=0.05"
]


def _drifting(seed: int) -> dict | None:
    """Example 1 with an output ramp from the first relay step: 40 % of a over 110 s."""
    a = _clean("Wood-Berry, delta_i=0.3")["a0"]
    rate = 0.4 * a / 110.0
    sim = simulate(
        Plant.fopdt(12.8, 16.8, 1.0),
        Relay(1.0, 0.3),
        duration=110,
        scan_time=0.01,
        pre_time=40,
        noise_std=0.02 * a,
        seed=seed,
        output_disturbance=lambda t: np.where(t > 40, rate * (t - 40), 0.0),
    )
    return _first_test(sim, seed)


_CLEAN: dict[str, dict[str, float]] = {}


def _clean(name: str) -> dict[str, float]:
    """The noise-free twin: its a, Pu, Ku, wu, Ku_fundamental (with the same hysteresis as the
    noisy tests, whose noise is 0.02 a0, a0 the amplitude without hysteresis)."""
    if name not in _CLEAN:
        plant, di, k = PLANTS[name]
        Ku, wu = plant.ultimate()
        t0 = _run(plant, di, 0.0, 0, 2 * math.pi / wu)
        assert t0 is not None
        a0 = t0["estimates"]["a"]["value"]
        t = _run(plant, di, 0.0, 0, 2 * math.pi / wu, k * 0.02 * a0) if k else t0
        assert t is not None
        e = t["estimates"]
        _CLEAN[name] = {
            "a0": a0,
            "a": e["a"]["value"],
            "Pu": e["Pu"]["value"],
            "Ku": e["Ku"]["value"],
            "Ku1": e["Ku_fundamental"]["value"],
            "wu": e["wu"]["value"],
        }
    return _CLEAN[name]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=200)
    ap.add_argument("--quick", action="store_true", help="40 seeds")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--plants", help="comma-separated indices of PLANTS (no drifting test)")
    args = ap.parse_args()
    seeds = 40 if args.quick else args.seeds
    if args.plants:
        keep = [list(PLANTS)[int(i)] for i in args.plants.split(",")]
        for name in list(PLANTS):
            if name not in keep:
                del PLANTS[name]
    names = (*PLANTS, DRIFT) if not args.plants else tuple(PLANTS)
    jobs = [(name, s) for name in names for s in range(1, seeds + 1)]
    with ProcessPoolExecutor(args.jobs) as ex:
        results = list(ex.map(one, jobs, chunksize=4))
    print(
        f"Coverage of 95 % intervals, {seeds} seeds per plant, N/S = 0.02, relay without "
        f"hysteresis unless the row says so; {machine()}\n"
    )
    rows_kp, rows_w = [], []
    for name, (plant, _di, _k) in PLANTS.items():
        clean = _clean(name)
        got = [t for nm, _s, t in results if nm == name and t is not None]
        failed = seeds - len(got)
        row_kp: list[object] = [name]
        row_w: list[object] = [name]
        for n in NS:
            hit = tot = hit_ku = hit_k1 = hit_wu = tot2 = 0
            width = []
            for t in got:
                conv = t["convergence"]
                if len(conv) < n:
                    continue
                r = conv[n - 1]
                tot2 += 1
                if r["Ku_ci95"] and r["Ku_ci95"][0] <= clean["Ku"] <= r["Ku_ci95"][1]:
                    hit_ku += 1
                k1 = r["Ku_fundamental_ci95"]
                if k1 and k1[0] <= clean["Ku1"] <= k1[1]:
                    hit_k1 += 1
                if r["wu_ci95"] and r["wu_ci95"][0] <= clean["wu"] <= r["wu_ci95"][1]:
                    hit_wu += 1
                ci = r["Kp_ci95"]
                tot += 1
                if ci and ci[0] <= plant.gain <= ci[1]:
                    hit += 1
                if ci:
                    width.append((ci[1] - ci[0]) / 2 / plant.gain)
            w = sorted(width)[len(width) // 2] if width else None
            short = len(got) - tot  # tests with fewer than n settled periods: not in this cell
            note = f"; {short} with < {n} periods left out" if short else ""
            row_kp.append(f"{100 * hit / tot:.1f} % (±{100 * w:.2g} %{note})" if tot and w else "-")
            cells = (hit_ku, hit_k1, hit_wu)
            row_w.append(
                " / ".join(f"{100 * h / tot2:.0f}" for h in cells)
                + " %"
                + (f" ({short} left out)" if short else "")
                if tot2
                else "-"
            )
        row_kp.append(str(failed))
        rows_kp.append(row_kp)
        rows_w.append(row_w)
    print("Kp: coverage of the true gain (median half-width of the interval)\n")
    print(table(["plant"] + [f"n={n}" for n in NS] + ["tests failed"], rows_kp))
    # the exact identification: the ultimate point and the recommended model's parameters
    rows_x = []
    for name, (plant, _di, _k) in PLANTS.items():
        Ku, wu = plant.ultimate()
        structure, truth = TRUE_MODELS[name]
        got = [t for nm, _s, t in results if nm == name and t is not None]
        cells = []
        for key, val in (("Ku", Ku), ("wu", wu)):
            ok = [
                t["ultimate"][f"{key}_ci95"][0] <= val <= t["ultimate"][f"{key}_ci95"][1]
                for t in got
                if (t.get("ultimate") or {}).get(f"{key}_ci95")
            ]
            cells.append(f"{100 * sum(ok) / len(ok):.1f} %" if ok else "-")
        same = [t for t in got if (t.get("recommended") or {}).get("structure") == structure]
        ok = []
        for t in same:
            m = next(
                m
                for m in t["models"]
                if (m["structure"], m["method"]) == (structure, "output-error")
            )
            ok += [m["ci95"][k][0] <= v <= m["ci95"][k][1] for k, v in truth.items()]
        cells.append(f"{100 * sum(ok) / len(ok):.1f} %" if ok else "-")
        cells.append(f"{structure} {len(same)}/{len(got)}")
        rows_x.append([name, *cells])
    print("\nExact identification (all periods): coverage of the plant's true values\n")
    print(
        table(
            ["plant", "Ku exact", "wu exact", "model parameters", "recommended = true structure"],
            rows_x,
        )
    )
    drift = [t for nm, _s, t in results if nm == DRIFT and t is not None]
    rows_d = []
    for key in ("Kp", "Kp_drift_corrected"):
        hit = tot = 0
        for t in drift:
            e = t["estimates"].get(key)
            if e is None or e.get("ci95") is None:
                continue
            tot += 1
            hit += e["ci95"][0] <= 12.8 <= e["ci95"][1]
        rows_d.append([key, f"{100 * hit / tot:.1f} %" if tot else "-", str(tot)])
    print("\nWood-Berry, delta_i = 0.3, y drifting by 40 % of a over the test (all periods)\n")
    print(table(["estimate", "coverage of 12.8", "tests with an interval"], rows_d))
    print(
        "\nKu (peaks) / Ku_fundamental / wu: coverage of the noise-free twin's values of the "
        "same estimators\n"
    )
    print(table(["plant"] + [f"n={n}" for n in NS], rows_w))


if __name__ == "__main__":
    main()
