"""Per-test cost of the identification: a 20-period relay test logged at 1 s (issue 35).

The tests: 20 periods of an input-biased relay (``delta_i`` a quarter of the amplitude), logged
at 1 s with no scan known, noise 0.002, an hour of PI operation before and after (as each test
of ``bench_long_export.py``'s month), on

* ``2 e^-20s/(120s+1)`` (the month's plant: Pu 75 s, 75 samples a period, so the switch
  instants are reconstructed from ``y`` and fitted jointly with the model, and the test is
  analysed twice -- the second time with the instants held where the joint fit put them and
  ``y`` following the model between its samples);
* ``1.5 e^-10s/((60s+1)(15s+1))`` (an SOPDT, Pu about 110 s, the same path);
* ``2 e^-5s/(20s+1)`` (Pu about 20 s: 20 samples a period).

Per test: the CPU seconds (``time.process_time``, one BLAS thread) of ``relayid.analyze.analyze``
of the recording in a warm process (imports done, one analysis before the clock), the best and
the median of ``--repeat`` runs, and the number of model fits it ran (frequency,
output-error, joint).  With
``--baseline SRC`` the same in a child process on another relayid source tree (``SRC`` holding
``relayid/``), interleaved run by run, so that the two share the machine's load; the ratio is
taken within the run.  The recordings are made once, by this tree's
``relayid.testing.coarse_relay_recording``, and handed to every child as arrays (a baseline
may predate that function).  The machine's load average is printed before and after.

    python benchmarks/bench_per_test.py [--repeat N] [--baseline SRC]
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse  # noqa: E402
import json  # noqa: E402
import shutil  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

CASES = {
    "FOPDT 2e^-20s/(120s+1)": ("fopdt", (2.0, 120.0, 20.0)),
    "SOPDT 1.5e^-10s/((60s+1)(15s+1))": ("sopdt", (1.5, 60.0, 15.0, 10.0)),
    "FOPDT 2e^-5s/(20s+1)": ("fopdt", (2.0, 20.0, 5.0)),
}


def recording(name: str) -> Any:
    """The 20-period test of case ``name``, logged at 1 s
    (:func:`relayid.testing.coarse_relay_recording`)."""
    from relayid.plant import Plant
    from relayid.testing import coarse_relay_recording

    kind, p = CASES[name]
    plant = Plant.fopdt(*p) if kind == "fopdt" else Plant.sopdt(*p)
    return coarse_relay_recording(plant, (0.5 / p[0], p[1]))


def _save(name: str, path: str) -> None:
    """The recording of case ``name`` in ``path`` (``.npz``: t, u, y), for the children."""
    import numpy as np

    rec = recording(name)
    np.savez(path, t=rec.u.t, u=rec.u.values, ty=rec.y.t, y=rec.y.values)


def _load(path: str) -> Any:
    """The recording saved by :func:`_save` (with any relayid: a baseline may predate
    ``relayid.testing.coarse_relay_recording``)."""
    import numpy as np

    from relayid.records import Recording, Signal, SourceInfo

    d = np.load(path)
    return Recording(
        {"u": Signal(d["t"], d["u"], "u", kind="step"), "y": Signal(d["ty"], d["y"], "y")},
        SourceInfo("sim", "simulation"),
    )


def measure(name: str, repeat: int, data: str | None = None) -> dict[str, Any]:
    """CPU seconds of ``repeat`` warm analyses of case ``name`` (its recording read from
    ``data`` when given) and the fits one ran."""
    import importlib

    from relayid import fit
    from relayid.analyze import analyze

    try:  # the package relayid.fit (since 280849a); a baseline may hold the one module fit.py
        output_error: Any = importlib.import_module("relayid.fit.output_error")
    except ModuleNotFoundError:
        output_error = fit

    rec = _load(data) if data else recording(name)
    analyze(rec, jobs=1)  # (warm: imports, caches)
    calls = [0]
    # each fit patched where its caller reads it (identify: fit.fit_frequency; fit_output_error:
    # the held and the joint fit in relayid.fit.output_error)
    owner = {"fit_frequency": fit, "_fit_output_error_held": output_error}
    owner["_fit_with_instants"] = output_error
    names = tuple(owner)
    orig = {n: getattr(owner[n], n) for n in names}

    def counted(f: Any) -> Any:
        def g(*a: Any, **k: Any) -> Any:
            calls[0] += 1
            return f(*a, **k)

        return g

    for n in names:
        setattr(owner[n], n, counted(orig[n]))
    try:
        analyze(rec, jobs=1)
    finally:
        for n in names:
            setattr(owner[n], n, orig[n])
    cpu = []
    for _ in range(repeat):
        c0 = time.process_time()
        rep = analyze(rec, jobs=1)
        cpu.append(time.process_time() - c0)
    tests = rep.to_dict()["tests"]
    rec_m = tests[0].get("recommended") if tests else None
    return {"cpu": cpu, "fits": calls[0], "recommended": rec_m["structure"] if rec_m else "none"}


def _child(name: str, repeat: int, src: str, data: str) -> dict[str, Any]:
    env = {**os.environ, "PYTHONPATH": src}
    out = subprocess.run(
        [sys.executable, __file__, "--child", name, "--repeat", str(repeat), "--data", data],
        check=True,
        capture_output=True,
        text=True,
        env=env,
    ).stdout
    result: dict[str, Any] = json.loads(out.strip().splitlines()[-1])
    return result


def main() -> None:
    from _common import machine, table

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--baseline", help="another relayid source tree (holding relayid/)")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--data", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(measure(args.child, args.repeat, args.data)))
        return
    src = str(Path(__file__).resolve().parent.parent / "src")
    sys.path.insert(0, src)  # (the recordings made by this tree's relayid.testing)
    tmp = tempfile.mkdtemp(prefix="per_test_")
    data = {}
    for k, name in enumerate(CASES):
        data[name] = os.path.join(tmp, f"case{k}.npz")
        _save(name, data[name])
    load0 = os.getloadavg()
    rows = []
    for name in CASES:
        new: list[float] = []
        base: list[float] = []
        fits = base_fits = 0
        recm = ""
        for _ in range(args.repeat):  # interleaved: one run of each in turn
            got = _child(name, 1, src, data[name])
            new += got["cpu"]
            fits, recm = got["fits"], got["recommended"]
            if args.baseline:
                old = _child(name, 1, args.baseline, data[name])
                base += old["cpu"]
                base_fits = old["fits"]
        row: list[object] = [name, recm, fits, min(new), statistics.median(new)]
        if args.baseline:
            row += [base_fits, min(base), statistics.median(base), min(new) / min(base)]
        rows.append(row)
    load1 = os.getloadavg()
    print(f"Per-test cost of a 20-period test logged at 1 s, one BLAS thread; {machine()}")
    print(
        f"(load average {load0[0]:.1f} before, {load1[0]:.1f} after, on {os.cpu_count()} "
        f"cores; best and median of {args.repeat} warm runs, each in a fresh child process)\n"
    )
    head = ["test", "recommended", "fits", "CPU best [s]", "CPU median [s]"]
    if args.baseline:
        head += ["baseline fits", "baseline best [s]", "baseline median [s]", "ratio (best)"]
    print(table(head, rows))
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
