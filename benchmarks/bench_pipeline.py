"""Whole-pipeline speed (issue 14): relayid analyze against a bare pyarrow read, whole process,
and where the time of one analysis goes, stage by stage.

Cases:

* the small log ``sample_logs/ex3_fopdt.csv``: ``python -m relayid analyze FILE -o OUT -q``
  against ``python -c "import numpy, pyarrow.csv; pyarrow.csv.read_csv(FILE)"``;
* a relay test at a 1 ms scan (``e^-2s/(10s+1)``, input-biased relay, noise 1 % of the
  amplitude) of 1 M, 4 M and 10 M samples, as a Parquet file (``t``, ``u``, ``y``): the CLI
  against ``python -c "import pyarrow.parquet; pyarrow.parquet.read_table(FILE)"``; and
  t(4 M)/t(1 M), t(10 M)/t(1 M) (``--no-10m`` leaves the 10 M test out);
* the readers' benchmark files: a 2 M-row, 8-column wide CSV of one loop
  (``bench_read_csv.py``'s ``plant.csv`` with 5 extra tags) and a 17.3 M-row plant-wide long
  Parquet of 100 tags, 2 of them the loop (``bench_read_parquet.py``'s), each analysed for its
  loop (``--u``/``--y``, and the operating point: their square-wave relay has no baseline).

Every contender runs in a fresh process (interpreter start-up and imports included, as a user
sees them); the best of ``--repeat`` runs, interleaved.  relayid's modules are compiled to
bytecode first, as ``pip install`` does (pyarrow's and numpy's come so from their wheels).
The stage table times one analysis in a child process by wrapping the pipeline's stage
functions (import, read, screen + segment, estimates, diagnosis, identification, report): the
stages are those of ``relayid.analyze.analyze``; "other" is what lies between them.

Goals (issue 14; the small log's 3.5x retired by issue 35): a 4 M-sample test <= 8x the bare read,
t(4 M)/t(1 M) <= 4.4; the 2 M-row CSV <= 1.3x; the 17.3 M-row Parquet <= 0.6x.

    python benchmarks/bench_pipeline.py [--repeat N] [--quick] [--no-readers] [--no-10m]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import machine  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SMALL = ROOT / "sample_logs" / "ex3_fopdt.csv"


def write_test(path: str, n: int) -> None:
    """A relay test of ``n`` samples at a 1 ms scan, as Parquet (t [s], u, y)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from relayid.plant import Plant
    from relayid.simulate import Relay, simulate

    plant = Plant.fopdt(1.0, 10.0, 2.0)
    Ku, _wu = plant.ultimate()
    a = 4 / (math.pi * Ku)
    sim = simulate(
        plant,
        Relay(h=1.0, delta_i=0.25 * a),
        duration=n * 1e-3 - 20.0,
        scan_time=1e-3,
        pre_time=20.0,
        noise_std=0.01 * a,
        seed=1,
    )
    pq.write_table(pa.table({"t": sim.t, "u": sim.u, "y": sim.y}), path, row_group_size=1 << 20)


def _compile_relayid() -> int:
    """Compile relayid's modules to bytecode (what ``pip install`` does for a wheel; an
    editable install leaves it to the first import, which PYTHONDONTWRITEBYTECODE or a
    read-only checkout forbids): the number of modules."""
    import compileall

    import relayid

    pkg = Path(relayid.__file__).resolve().parent
    compileall.compile_dir(str(pkg), quiet=1)
    return sum(1 for _ in pkg.rglob("*.py"))


def _run(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True)
    return time.perf_counter() - t0


def _bare(path: str) -> list[str]:
    if path.endswith(".csv"):
        code = f"import numpy, pyarrow.csv; pyarrow.csv.read_csv({path!r})"
    else:
        code = f"import numpy, pyarrow.parquet; pyarrow.parquet.read_table({path!r})"
    return [sys.executable, "-c", code]


def _relayid(path: str, out: str, args: list[str] | None = None) -> list[str]:
    return [sys.executable, "-m", "relayid", "analyze", path, "-o", out, "-q", *(args or [])]


STAGES = (
    ("read", "relayid.analyze", "_read"),
    ("screen", "relayid.screen", "screen"),
    ("segment", "relayid.analyze", "segment"),
    ("estimates", "relayid.estimate", "paper_estimates"),
    ("period values", "relayid.estimate", "period_values"),
    ("diagnosis", "relayid.quality", "diagnose"),
    ("identification", "relayid.identify", "identify"),
    ("report", "relayid.report", "Report.to_json"),
)


def _kwargs(args: list[str]) -> dict[str, object]:
    """``analyze_file`` keywords of the CLI options ``--u``, ``--y``, ``--sp``, ``--u0``,
    ``--y0`` in ``args`` (the baselines as ``AnalysisOptions``)."""
    from relayid.analyze import AnalysisOptions

    kw: dict[str, object] = {}
    base: dict[str, float] = {}
    for flag, value in zip(args[::2], args[1::2], strict=True):
        key = flag.lstrip("-")
        if key in ("u0", "y0"):
            base[key] = float(value)
        else:
            kw[key] = value
    if base:
        kw["options"] = AnalysisOptions(**base)
    return kw


def stage_child(path: str, roles: list[str] | None = None) -> None:
    """Time the stages of one analysis of ``path`` (this process is fresh) with the CLI
    options ``roles``; print JSON."""
    import importlib

    t0 = time.perf_counter()
    import relayid.analyze as an

    t_import = time.perf_counter() - t0
    spent: dict[str, float] = {}
    depth = [0]

    def wrap(name: str, f):  # type: ignore[no-untyped-def]
        def g(*a, **k):  # type: ignore[no-untyped-def]
            if depth[0]:  # (a stage inside another counts for the outer one)
                return f(*a, **k)
            depth[0] += 1
            s = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                spent[name] = spent.get(name, 0.0) + time.perf_counter() - s
                depth[0] -= 1

        return g

    for name, mod, attr in STAGES:
        m = importlib.import_module(mod)
        if "." in attr:
            cls, meth = attr.split(".")
            c = getattr(m, cls)
            setattr(c, meth, wrap(name, getattr(c, meth)))
        else:
            # (analyze() reaches the others through their modules, which this patches)
            setattr(m, attr, wrap(name, getattr(m, attr)))
    with tempfile.TemporaryDirectory() as d:
        s = time.perf_counter()
        rep = an.analyze_file(path, **_kwargs(roles or []))  # type: ignore[arg-type]
        Path(d, "r.json").write_text(rep.to_json())
        total = time.perf_counter() - s
    print(json.dumps({"import": t_import, "total": total, **spent}))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="1 M only, one run")
    ap.add_argument("--no-readers", action="store_true", help="leave out the two reader files")
    ap.add_argument("--no-10m", action="store_true", help="leave out the 10 M-sample test")
    ap.add_argument("--stage-child", help=argparse.SUPPRESS)
    ap.add_argument("--roles", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.stage_child:
        stage_child(args.stage_child, json.loads(args.roles) if args.roles else None)
        return 0
    repeat = 1 if args.quick else args.repeat
    compiled = _compile_relayid()
    sizes = (1_000_000,) if args.quick else (1_000_000, 4_000_000, 10_000_000)
    if args.no_10m:
        sizes = sizes[:2]
    with tempfile.TemporaryDirectory(prefix="bench-pipeline-") as d:
        files = {"small log (ex3_fopdt.csv)": str(SMALL)}
        roles: dict[str, list[str]] = {}
        for n in sizes:
            p = os.path.join(d, f"test_{n // 1_000_000}M.parquet")
            write_test(p, n)
            files[f"{n / 1e6:.0f} M-sample test, 1 ms scan (Parquet)"] = p
        if not (args.quick or args.no_readers):
            import bench_read_csv
            import bench_read_parquet

            p = os.path.join(d, "plant.csv")
            bench_read_csv.write(p, 2_000_000, 5, False)
            files["2 M-row wide CSV, 8 columns, one loop"] = p
            # (a square-wave relay on a sine: no steady baseline, the setpoint column is y0)
            roles["2 M-row wide CSV, 8 columns, one loop"] = [
                "--u",
                "OP",
                "--y",
                "PV",
                "--sp",
                "SP",
            ]
            p = os.path.join(d, "plant_long.parquet")
            bench_read_parquet.write(p, 100, 2 * 86400)
            files["17.3 M-row long Parquet, 2 of 100 tags"] = p
            roles["17.3 M-row long Parquet, 2 of 100 tags"] = [
                *("--u", bench_read_parquet.U, "--y", bench_read_parquet.Y),
                *("--u0", "50", "--y0", "50"),  # (no baseline, no setpoint tag)
            ]
        out = os.path.join(d, "out.json")
        best: dict[str, dict[str, float]] = {}
        periods: dict[str, int] = {}
        for name, p in files.items():
            runs: dict[str, list[float]] = {"bare": [], "relayid": []}
            for _ in range(repeat):
                runs["bare"].append(_run(_bare(p)))
                runs["relayid"].append(_run(_relayid(p, out, roles.get(name))))
            best[name] = {k: min(v) for k, v in runs.items()}
            with open(out) as fh:  # the report of the last run: how much the test holds
                periods[name] = sum(t["periods"]["count"] for t in json.load(fh)["tests"])
        stages = {}
        for name, p in files.items():
            if not name.startswith(("1 M", "10 M")) or len(files) == 2:
                res = subprocess.run(
                    [
                        *(sys.executable, __file__, "--stage-child", p),
                        *("--roles", json.dumps(roles.get(name, []))),
                    ],
                    check=True,
                    capture_output=True,
                    text=True,
                ).stdout
                stages[name] = json.loads(res.strip().splitlines()[-1])
    print(f"relayid analyze, whole process, against a bare pyarrow read; {machine()}\n")
    print(
        f"(relayid's bytecode compiled first, as `pip install` does: {compiled} modules; "
        "without it, an interpreter that may not write __pycache__ -- PYTHONDONTWRITEBYTECODE, "
        "a read-only checkout -- compiles relayid's source on every start)\n"
    )
    print("| input | periods | bare read [s] | relayid analyze [s] | ratio | goal |")
    print("|---|---|---|---|---|---|")
    for name, b in best.items():
        # (the small log's start-up goal, 3.5x, is retired: issue 35 -- the fits import scipy)
        goal = {"4 M": "<= 8", "2 M": "<= 1.3", "17.3": "<= 0.6"}.get(
            next((k for k in ("4 M", "2 M", "17.3") if name.startswith(k)), ""), ""
        )
        print(
            f"| {name} | {periods[name]:,} | {b['bare']:.2f} | {b['relayid']:.2f} | "
            f"{b['relayid'] / b['bare']:.1f}x | {goal} |"
        )
    big = [b["relayid"] for n, b in best.items() if "M-sample test" in n]
    if len(big) >= 2:
        print(f"\nt(4 M) / t(1 M) = {big[1] / big[0]:.2f} (goal <= 4.4: linear)")
    if len(big) == 3:
        print(f"t(10 M) / t(1 M) = {big[2] / big[0]:.2f} (linear: <= 11)")
    names = ["import"] + [s[0] for s in STAGES] + ["other"]
    print("\nWhere one analysis spends its time [s] (one run, in process after the interpreter):\n")
    print("| stage | " + " | ".join(stages) + " |")
    print("|---|" + "---|" * len(stages))
    for st in names:
        cells = []
        for r in stages.values():
            if st == "other":
                v = r["total"] - sum(r.get(s[0], 0.0) for s in STAGES)
            else:
                v = r.get(st, 0.0)
            cells.append(f"{v:.3f}")
        print(f"| {st} | " + " | ".join(cells) + " |")
    print(
        "| total (without import) | "
        + " | ".join(f"{r['total']:.3f}" for r in stages.values())
        + " |"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
