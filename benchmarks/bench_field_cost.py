"""Cost of an analysis of a fast noisy relay loop with reconstructed switch instants (issue 30).

A relay on e^{-0.002s}/(0.005s+1) (Pu 7 ms) at a 0.2 ms scan, input bias 0.07, noise 0.02
(N/S about 0.06), logged at the scan with no scan known: 35 samples a period, so u is taken as
coarser than the relay acted and every switch instant is fitted jointly with the model.  Per
test length: the samples and switches of the test, the CPU seconds of analyze() (warm, one
BLAS thread) and per 1,000 samples, and of one joint fit of model and instants and per switch
(the fits analyze() ran, timed again alone).  Then a recording of 41 short tests (0.22 s each
at a 0.1 ms scan, 132,200 samples) analysed whole, as the issue's field recording was.

Run:  python benchmarks/bench_field_cost.py [--quick]
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np  # noqa: E402
from _common import machine, table  # noqa: E402

from relayid.analyze import analyze  # noqa: E402
from relayid.fit import output_error as _oe  # noqa: E402
from relayid.plant import Plant  # noqa: E402
from relayid.records import Recording, Signal, SourceInfo  # noqa: E402
from relayid.simulate import Phase, Relay, simulate  # noqa: E402

PLANT = Plant.fopdt(1.0, 5e-3, 2e-3)


def recording(n_tests: int, test_s: float, scan_s: float, seed: int = 0) -> Recording:
    """``n_tests`` relay tests of ``test_s`` seconds, 0.1 s apart (u at u0 between them)."""
    phases: list[Phase] = []
    for _ in range(n_tests):
        phases += [Phase(Relay(1.0, 0.07), test_s), Phase(Relay(0.0), 0.1)]
    sim = simulate(PLANT, phases, scan_time=scan_s, pre_time=0.1, noise_std=0.02, seed=seed)
    return Recording(
        {"u": Signal(sim.t, sim.u, "u", kind="step"), "y": Signal(sim.t, sim.y, "y")},
        SourceInfo("sim", "simulation"),
    )


def cpu(f: Any) -> float:
    c0 = time.process_time()
    f()
    return time.process_time() - c0


def one_test(test_s: float) -> list[object]:
    """The row of a single test of ``test_s`` seconds at a 0.2 ms scan."""
    rec = recording(1, test_s, 2e-4)
    caught: list[tuple[Any, ...]] = []
    orig = _oe._fit_with_instants  # (patched where fit_output_error reads it)

    def spy(structure: str, data: Any, start: Any, **kw: Any) -> Any:
        caught.append((structure, data, dict(start), kw))
        return orig(structure, data, start, **kw)

    _oe._fit_with_instants = spy  # type: ignore[assignment]
    try:
        sec = cpu(lambda: analyze(rec, jobs=1))
    finally:
        _oe._fit_with_instants = orig  # type: ignore[assignment]
    samples = int(round(test_s / 2e-4))
    switches = int(np.count_nonzero(np.diff(rec.u.values)))
    joint = [cpu(lambda c=c: orig(c[0], c[1], c[2], **c[3])) for c in caught]
    m = int(caught[0][1].events.movable.size) if caught else 0
    per_fit = float(np.mean(joint)) if joint else None
    return [
        f"{test_s:g} s",
        samples,
        switches,
        sec,
        1000.0 * sec / samples,
        len(joint),
        per_fit,
        1000.0 * per_fit / m if per_fit is not None and m else None,
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the single tests only")
    args = ap.parse_args()
    print(f"Analysis of a fast noisy relay loop, one BLAS thread; {machine()}\n")
    analyze(recording(1, 0.1, 2e-4), jobs=1)  # (warm: imports)
    rows = [one_test(s) for s in (0.1, 0.2, 0.4, 0.8, 1.6)]
    print(
        table(
            [
                "test",
                "samples",
                "switches",
                "analyze CPU [s]",
                "per 1,000 samples [s]",
                "joint fits",
                "CPU a joint fit [s]",
                "per switch [ms]",
            ],
            rows,
        )
    )
    if args.quick:
        return
    rec = recording(41, 0.22, 1e-4)
    t0 = time.perf_counter()
    c = cpu(lambda: analyze(rec, jobs=1))
    wall = time.perf_counter() - t0
    print(
        f"\n41 tests, {rec.u.t.size:,} samples, --jobs 1: {c:.1f} s CPU "
        f"({wall:.1f} s wall on this shared machine)"
    )


if __name__ == "__main__":
    main()
