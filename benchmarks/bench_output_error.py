"""Timing of the output-error fit on one core.

A 20-period input-biased relay test of Example 3 (e^{-2s}/(10s+1), h = 1, delta_i = 0.05,
20 s of baseline) at scan times of 10 ms and 1 ms; the FOPDT and SOPDT output-error fits are
started from the frequency-domain fits, as relayid.identify does, and timed (best of 5, BLAS
limited to one thread).  Also the whole identify() step (harmonics, four frequency fits, four
output-error fits, replay, tuning).

Run:  python benchmarks/bench_output_error.py [--quick]
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np  # noqa: E402
from _common import machine, table  # noqa: E402

from relayid import fit  # noqa: E402
from relayid.estimate import estimate  # noqa: E402
from relayid.harmonics import harmonics  # noqa: E402
from relayid.identify import identify  # noqa: E402
from relayid.plant import Plant  # noqa: E402
from relayid.records import Recording, Signal, SourceInfo, TestWindow  # noqa: E402
from relayid.segment import find_relay_tests  # noqa: E402
from relayid.simulate import Relay, simulate  # noqa: E402


def best_of(f, n: int) -> float:
    best = math.inf
    for _ in range(n):
        t = time.perf_counter()
        f()
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the 10 ms scan only, best of 2")
    args = ap.parse_args()
    try:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    except (AttributeError, OSError):
        pass
    plant = Plant.fopdt(1.0, 10.0, 2.0)
    Ku, wu = plant.ultimate()
    pu = 2 * math.pi / 0.853  # the biased relay's period
    reps = 2 if args.quick else 5
    print(f"Output-error fit of a 20-period relay test (Example 3), one core; {machine()}\n")
    rows = []
    for ts in (0.01,) if args.quick else (0.01, 0.001):
        sim = simulate(plant, Relay(1.0, 0.05), duration=20 * pu + 1, scan_time=ts, pre_time=20)
        rec = Recording(
            {"u": Signal(sim.t, sim.u, "u", kind="step"), "y": Signal(sim.t, sim.y, "y")},
            SourceInfo("bench", "simulation"),
        )
        test = find_relay_tests(rec)[0]
        window = TestWindow(rec, test)
        est = estimate(window)
        H = harmonics(rec, test)
        w = np.array([p.w for p in H.points])
        G = np.array([p.G for p in H.points])
        se = np.array([p.stderr for p in H.points])
        data = fit.output_error_data(
            rec.u.t,
            rec.u.values,
            rec.y.t,
            rec.y.values,
            u0=test.u0,
            y0=test.y0,
            start=float(rec.u.t[0]),
            end=test.end,
        )
        for st in ("fopdt", "sopdt"):
            fm = fit.fit_frequency(st, w, G, se, Kp=est["Kp"].value)
            box: dict = {}

            def go(st=st, fm=fm, box=box, data=data) -> None:
                box["m"] = fit.fit_output_error(st, data, fm.params, resolution=1e-3 * 0.18)

            dt = best_of(go, reps)
            m = box["m"]
            rows.append(
                [
                    f"{ts * 1e3:g} ms",
                    len(test.periods),
                    len(rec.u),
                    st,
                    dt,
                    m.fit_quality["nfev"],
                    m.params.get("tau", m.params.get("tau1")),
                ]
            )
        dt = best_of(lambda window=window, est=est: identify(window, est), reps)
        rows.append(
            [f"{ts * 1e3:g} ms", len(test.periods), len(rec.u), "identify() total", dt, "-", "-"]
        )
    print(table(["scan", "periods", "samples", "fit", "time [s]", "evaluations", "tau [s]"], rows))


if __name__ == "__main__":
    main()
