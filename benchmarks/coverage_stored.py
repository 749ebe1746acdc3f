"""Monte Carlo calibration of the 95 % intervals on logs stored as historians store them.

The calibration of ``coverage_kp.py`` (scan-rate logs) extended to stored logs (issue 11):
each plant's relay test is simulated at a fine scan (307.3 scans a period, input bias 0.25 a,
20 periods, hysteresis 3 noise standard deviations, measurement noise N/S = sigma/a), then
stored as an archive would -- every 10th scan (about 31 samples a period), u on change with y
exception-reported (deadband 0.5 % of a), u on change with y swinging-door compressed
(deviation 1 % of a) -- written as Parquet with the real writer and analysed by
``relayid.analyze_file``.  Over many seeds it counts how often the 95 % interval of the
area-ratio ``Kp``, of the exact ``Ku`` and ``wu`` (``tests[].ultimate``) and of the
recommended model's parameters hold the plant's true values.  Target: 93-97 %.

Run:  python benchmarks/coverage_stored.py [--seeds 40] [--noise 0.01]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np  # noqa: E402
from _common import machine, table  # noqa: E402
from accuracy_sampling import EPOCH, PLANTS, simulate_test, true_params  # noqa: E402

from relayid.analyze import analyze_file  # noqa: E402
from relayid.errors import RelayIdError  # noqa: E402
from relayid.io.archive import store_series  # noqa: E402
from relayid.io.writers import write_parquet  # noqa: E402

#: the plants of accuracy_sampling used here (lag-dominant FOPDT, SOPDT)
PLANT_INDICES = (0, 2)


def storages(a: float) -> list[tuple[str, dict[str, str]]]:
    return [
        ("every 10", {"u": "every:10", "y": "every:10"}),
        ("exception 0.5%", {"u": "on-change", "y": f"deadband:{0.005 * a:.6g}"}),
        ("swinging door 1%", {"u": "on-change", "y": f"swinging-door:{0.01 * a:.6g}"}),
    ]


def one(args: tuple[int, int, int, float]) -> tuple[int, int, int, dict | None]:
    pi, si, seed, noise = args
    _name, plant, structure = PLANTS[pi]
    sim, a, Ku, wu = simulate_test(plant, noise, seed=seed)
    _sname, store = storages(a)[si]
    series = store_series(sim.t, {"TIC.OP": (sim.u, store["u"]), "TIC.PV": (sim.y, store["y"])})
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "log.parquet"
        write_parquet(path, series, EPOCH)
        try:
            rep = analyze_file(path, u="TIC.OP", y="TIC.PV").to_dict()
        except RelayIdError:
            return pi, si, seed, None
    tests = rep["tests"]
    t = max(tests, key=lambda x: x["periods"]["count"])
    truth = true_params(plant, structure) or {}
    kp = t["estimates"]["Kp"]
    ult = t.get("ultimate") or {}
    rec = t.get("recommended")
    out: dict[str, object] = {
        "tests": len(tests),
        "kp_err": (kp["value"] - plant.dc_gain) / abs(plant.dc_gain),
        "kp_ci": kp.get("ci95"),
        "ku_ci": ult.get("Ku_ci95"),
        "wu_ci": ult.get("wu_ci95"),
        "model": rec["structure"] if rec else None,
        "gain": plant.dc_gain,
        "Ku": Ku,
        "wu": wu,
    }
    if rec and rec["structure"] == structure:
        m = next(
            m
            for m in t["models"]
            if (m["structure"], m["method"]) == (structure, rec.get("method", "output-error"))
        )
        ci = m.get("ci95") or {}
        out["param_hits"] = [
            bool(ci.get(k) and ci[k][0] <= v <= ci[k][1]) for k, v in truth.items()
        ]
    return pi, si, seed, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=40)
    ap.add_argument("--noise", type=float, default=0.01, help="N/S = sigma/a")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    n_st = len(storages(1.0))
    jobs = [
        (pi, si, s, args.noise)
        for pi in PLANT_INDICES
        for si in range(n_st)
        for s in range(1, args.seeds + 1)
    ]
    with ProcessPoolExecutor(args.jobs) as ex:
        results = list(ex.map(one, jobs, chunksize=2))
    print(
        f"Coverage of 95 % intervals on stored logs, {args.seeds} seeds per row, "
        f"N/S = {args.noise:g}, hysteresis 3 sigma, input bias 0.25 a, 20 periods; {machine()}"
    )
    print()
    rows = []

    def cov(vals: list[bool]) -> str:
        return f"{100 * sum(vals) / len(vals):.1f} % ({len(vals)})" if vals else "-"

    for pi in PLANT_INDICES:
        name = PLANTS[pi][0]
        for si, (sname, _store) in enumerate(storages(1.0)):
            got = [r for p, s, _seed, r in results if p == pi and s == si and r is not None]
            failed = sum(1 for p, s, _seed, r in results if p == pi and s == si and r is None)
            kp_hit = [bool(r["kp_ci"] and r["kp_ci"][0] <= r["gain"] <= r["kp_ci"][1]) for r in got]
            ku_hit = [r["ku_ci"][0] <= r["Ku"] <= r["ku_ci"][1] for r in got if r["ku_ci"]]
            wu_hit = [r["wu_ci"][0] <= r["wu"] <= r["wu_ci"][1] for r in got if r["wu_ci"]]
            par = [h for r in got for h in r.get("param_hits", [])]
            errs = np.array([abs(r["kp_err"]) for r in got], float)
            widths = [
                (r["kp_ci"][1] - r["kp_ci"][0]) / 2 / abs(r["gain"]) for r in got if r["kp_ci"]
            ]
            one_test = sum(1 for r in got if r["tests"] == 1)
            rec = sum(1 for r in got if r["model"] == PLANTS[pi][2])
            rows.append(
                [
                    name,
                    sname,
                    cov(kp_hit),
                    f"{100 * float(np.median(widths)):.2g} %" if widths else "-",
                    f"{100 * float(np.median(errs)):.2g} %" if errs.size else "-",
                    cov(ku_hit),
                    cov(wu_hit),
                    cov(par),
                    f"{rec}/{len(got)}",
                    f"{one_test}/{len(got)}",
                    str(failed),
                ]
            )
    print(
        table(
            [
                "plant",
                "storage",
                "Kp coverage (n)",
                "Kp half-width (median)",
                "|Kp err| (median)",
                "Ku exact coverage",
                "wu exact coverage",
                "model parameters coverage",
                "true structure recommended",
                "one test found",
                "failed",
            ],
            rows,
        )
    )


if __name__ == "__main__":
    main()
