"""Monte Carlo calibration of the 95 % intervals on logs stored as historians store them.

The calibration of ``coverage_kp.py`` (scan-rate logs) extended to stored logs (issues 11, 31).

The grid (the default): two plants -- FOPDT 1/(10s+1) e^-2s at a 0.05 s controller scan (149
scans a period) and SOPDT 2.5 e^-8s/((40s+1)(8s+1)) at 0.34 s (the same 149 scans a period) --
x measurement noise N/S = sigma/a 1, 2, 5 % x stored every 1st, 5th, 10th, 20th scan (u and y,
written as Parquet with the real writer and read back by ``relayid.analyze_file``) x relay input
bias delta_i/h 0.05 and 0.25; 20 periods after a steady baseline of 5 periods, relay hysteresis
3 noise standard deviations.  A cell counts over its seeds how often the 95 % interval of the
headline area-ratio ``Kp`` (``tests[].estimates.Kp``) holds the plant's true gain, with the
Monte Carlo standard error of that count (binomial, sqrt(p (1 - p) / n)), the median
half-width of the interval and the spread of the errors, and the coverage of the exact ``Ku``
and ``wu`` (``tests[].ultimate``, where given).  Target: 93-97 %.

``--kinds``: the earlier table of storage kinds (every 10th, exception-reported,
swinging-door) at N/S 1 % and input bias 0.25 a.

Run:  python benchmarks/coverage_stored.py [--seeds 200] [--jobs 2] [--cache DIR]
      python benchmarks/coverage_stored.py --kinds [--seeds 40] [--noise 0.01]

``--cache DIR`` keeps each cell's results by seed in DIR/v-<code version> (seeds already there
are not run again), so that the grid can be run in bursts and topped up; the version is a
digest of relayid's source and the simulation, so results of other code are never mixed in;
``--cells`` runs only some cells (``fo:2:10:0.05``: plant, N/S in %, storage step, bias;
comma-separated, ``*`` for any part);
``--cell-seeds fo:2:10:0.05=200`` gives some cells another number of seeds.
"""

from __future__ import annotations

import argparse
import fnmatch
import hashlib
import inspect
import json
import math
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
from relayid.plant import Plant  # noqa: E402
from relayid.simulate import Relay, simulate  # noqa: E402

# ---------------------------------------------------------------------------------------------
# the grid (issue 31)

#: name: (plant, controller scan [s])
GRID_PLANTS = {
    "fo": ("FOPDT 1/(10s+1) e^-2s", Plant.fopdt(1.0, 10.0, 2.0), 0.05),
    "so": ("SOPDT 2.5 e^-8s/((40s+1)(8s+1))", Plant.sopdt(2.5, 40.0, 8.0, 8.0), 0.34),
}
NOISES = (1, 2, 5)  # N/S [%]
STEPS = (1, 5, 10, 20)  # stored every k-th scan
BIASES = (0.05, 0.25)  # delta_i / h
PERIODS, BASELINE_PERIODS = 20, 5


def cell_key(plant: str, noise: int, step: int, bias: float) -> str:
    return f"{plant}:{noise}:{step}:{bias:g}"


def grid_log(plant: str, noise: int, step: int, bias: float, seed: int):  # type: ignore[no-untyped-def]
    """The stored log of one seed of a cell: ``{name: (t, v)}``, the true gain, Ku and wu."""
    _name, p, scan = GRID_PLANTS[plant]
    Ku, wu = p.ultimate()
    pu = 2 * math.pi / wu
    a = 4 / (math.pi * Ku)
    sigma = noise / 100 * a
    sim = simulate(
        p,
        Relay(h=1.0, delta_i=bias, hysteresis=3 * sigma),
        duration=PERIODS * pu,
        scan_time=scan,
        u0=50.0,
        y0=20.0,
        pre_time=BASELINE_PERIODS * pu,
        noise_std=sigma,
        seed=seed,
    )
    rule = "scan" if step == 1 else f"every:{step}"
    series = store_series(sim.t, {"TIC.OP": (sim.u, rule), "TIC.PV": (sim.y, rule)})
    return series, p.dc_gain, Ku, wu


def grid_one(args: tuple[str, int, int, float, int]) -> tuple[str, int, dict | None]:
    """One seed of a cell: what its report says of Kp and the exact ultimate point."""
    plant, noise, step, bias, seed = args
    key = cell_key(plant, noise, step, bias)
    series, gain, Ku, wu = grid_log(plant, noise, step, bias, seed)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "log.parquet"
        write_parquet(path, series, EPOCH)
        try:
            rep = analyze_file(path, u="TIC.OP", y="TIC.PV").to_dict()
        except RelayIdError:
            return key, seed, None
    t = max(rep["tests"], key=lambda x: x["periods"]["count"])
    kp = t["estimates"]["Kp"]
    ult = t.get("ultimate") or {}
    rec = t.get("recommended") or {}
    return (
        key,
        seed,
        {
            "gain": gain,
            "Ku": Ku,
            "wu": wu,
            "kp": kp["value"],
            "kp_ci": kp.get("ci95"),
            "kp_se": kp.get("stderr"),
            "instants": (kp.get("switch_instants") or {}).get("method"),
            # the parts of the interval (the instants' by source, the periods'), to see which
            # one a cell's coverage rests on
            "kp_parts": {
                k: v
                for k, v in (kp.get("switch_instants") or {}).items()
                if k in ("stderr", "stderr_parts", "period_stderr", "residual_stderr")
            },
            "ku_ci": ult.get("Ku_ci95"),
            "wu_ci": ult.get("wu_ci95"),
            "model_kp": (rec.get("params") or {}).get("Kp"),
            "warnings": sorted({w["code"] for w in t["warnings"]}),
        },
    )


def _cov(hits: list[bool]) -> str:
    """Coverage in % with its binomial Monte Carlo standard error and the count."""
    if not hits:
        return "-"
    n = len(hits)
    p = sum(hits) / n
    return f"{100 * p:.1f} ± {100 * math.sqrt(p * (1 - p) / n):.1f} % ({n})"


def _robust_sd(x: np.ndarray) -> float:
    """1.4826 MAD: the spread of the errors without the few tests whose net input area is
    near 0 (a Kp of 18 for 1 in one of them)."""
    return float(1.4826 * np.median(np.abs(x - np.median(x))))


def cell_row(name: str, noise: int, step: int, bias: float, got: list[dict | None]) -> list[str]:
    ok = [r for r in got if r is not None]
    # a Kp left null (undetermined: the instants the log allows put the net input area on
    # both sides of 0) claims nothing: the coverage is of the intervals given
    kp_hit = [r["kp_ci"][0] <= r["gain"] <= r["kp_ci"][1] for r in ok if r["kp_ci"]]
    # an exact point is given or withheld (ultimate-uncertain): coverage of those given
    ku_hit = [r["ku_ci"][0] <= r["Ku"] <= r["ku_ci"][1] for r in ok if r["ku_ci"]]
    wu_hit = [r["wu_ci"][0] <= r["wu"] <= r["wu_ci"][1] for r in ok if r["wu_ci"]]
    errs = np.array([(r["kp"] - r["gain"]) / r["gain"] for r in ok if r["kp"] is not None])
    hw = [(r["kp_ci"][1] - r["kp_ci"][0]) / 2 / r["gain"] for r in ok if r["kp_ci"]]
    no_ci = sum(1 for r in ok if not r["kp_ci"])
    return [
        name,
        f"{noise} %",
        "scan" if step == 1 else f"every {step}",
        f"{bias:g}",
        _cov(kp_hit),
        f"{100 * float(np.median(hw)):.2g} %" if hw else "-",
        f"{100 * _robust_sd(errs):.2g} % / {100 * float(np.median(errs)):+.2g} %"
        if errs.size
        else "-",
        _cov(ku_hit),
        _cov(wu_hit),
        f"{no_ci} / {len(got) - len(ok)}",
    ]


GRID_HEADER = [
    "plant",
    "N/S",
    "stored",
    "bias δi/h",
    "Kp coverage ± MC se (n given)",
    "Kp half-width (median)",
    "Kp error robust sd / median",
    "Ku exact coverage (n given)",
    "wu exact coverage (n given)",
    "Kp null or no interval / failed",
]


def code_version() -> str:
    """A digest of what a seed's result depends on: every source file of relayid, the
    simulation of accuracy_sampling.py and this grid's log and reading code.  The cache keeps
    each version's results in its own folder, so that results of other code are never mixed
    in (a change anywhere in the package starts a new folder)."""
    import accuracy_sampling

    import relayid

    h = hashlib.sha256()
    root = Path(relayid.__file__).resolve().parent
    for f in sorted(root.rglob("*.py")):
        h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    h.update(Path(accuracy_sampling.__file__).read_bytes())
    for fn in (grid_log, grid_one):
        h.update(inspect.getsource(fn).encode())
    h.update(repr((GRID_PLANTS, PERIODS, BASELINE_PERIODS)).encode())
    return h.hexdigest()[:16]


def cells(select: str | None) -> list[tuple[str, int, int, float]]:
    out = [(p, n, k, b) for p in GRID_PLANTS for n in NOISES for k in STEPS for b in BIASES]
    if select:
        pats = select.split(",")
        out = [c for c in out if any(fnmatch.fnmatch(cell_key(*c), pat) for pat in pats)]
    return out


def run_grid(args: argparse.Namespace) -> None:
    todo = cells(args.cells)
    version = code_version()
    cache = Path(args.cache) / f"v-{version}" if args.cache else None
    results: dict[str, list[dict | None]] = {}
    extra = dict(kv.split("=") for kv in args.cell_seeds.split(",")) if args.cell_seeds else {}
    extra = {k: int(v) for k, v in extra.items()}
    with ProcessPoolExecutor(args.jobs) as ex:
        for c in todo:
            key = cell_key(*c)
            f = cache / f"{key.replace(':', '_')}.json" if cache else None
            done: dict[str, dict | None] = json.loads(f.read_text()) if f and f.is_file() else {}
            n_seeds = extra.get(key, args.seeds)
            if args.cached_only:  # the seeds 1..n the cache holds for this code, none run
                n_seeds = min(n_seeds, next(s for s in range(1, 10**6) if str(s) not in done) - 1)
                if not n_seeds:
                    continue
            seeds = [s for s in range(1, n_seeds + 1) if str(s) not in done]
            for _k, s, r in ex.map(grid_one, [(*c, s) for s in seeds], chunksize=2):
                done[str(s)] = r
            if f is not None and seeds:  # each cell as it is done: the grid runs in bursts
                f.parent.mkdir(parents=True, exist_ok=True)
                f.write_text(json.dumps(done))
            results[key] = [done[str(s)] for s in range(1, n_seeds + 1)]
    counts = sorted({len(v) for v in results.values()})
    seeds = f"{args.seeds} seeds a cell" if not args.cached_only else "seeds a cell as cached"
    print(
        f"Coverage of the 95 % intervals on stored logs, {seeds}"
        + "".join(f" ({k}: {v})" for k, v in extra.items())
        + (f" (n = {', '.join(map(str, counts))}; the seed count is in each row)" if counts else "")
        + ", relay h = 1 "
        f"with hysteresis 3 sigma, {PERIODS} periods after a {BASELINE_PERIODS}-period baseline, "
        f"149 scans a period; code {version}; {machine()}"
    )
    print()
    rows = [
        cell_row(GRID_PLANTS[c[0]][0], *c[1:], results[cell_key(*c)])
        for c in todo
        if cell_key(*c) in results
    ]
    print(table(GRID_HEADER, rows))


# ---------------------------------------------------------------------------------------------
# the storage kinds (issue 11)

#: the plants of accuracy_sampling used by --kinds (lag-dominant FOPDT, SOPDT)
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


def run_kinds(args: argparse.Namespace) -> None:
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
    for pi in PLANT_INDICES:
        for si, (sname, _store) in enumerate(storages(1.0)):
            got = [r for p, s, _seed, r in results if p == pi and s == si]
            rows.append(_kinds_row(PLANTS[pi], sname, got))
    print(
        table(
            [
                "plant",
                "storage",
                "Kp coverage ± MC se (n)",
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


def _kinds_row(plant: tuple, sname: str, got: list[dict | None]) -> list[str]:
    name, _p, structure = plant
    ok = [r for r in got if r is not None]
    kp_hit = [bool(r["kp_ci"] and r["kp_ci"][0] <= r["gain"] <= r["kp_ci"][1]) for r in ok]
    ku_hit = [r["ku_ci"][0] <= r["Ku"] <= r["ku_ci"][1] for r in ok if r["ku_ci"]]
    wu_hit = [r["wu_ci"][0] <= r["wu"] <= r["wu_ci"][1] for r in ok if r["wu_ci"]]
    par = [h for r in ok for h in r.get("param_hits", [])]
    errs = np.array([abs(r["kp_err"]) for r in ok], float)
    widths = [(r["kp_ci"][1] - r["kp_ci"][0]) / 2 / abs(r["gain"]) for r in ok if r["kp_ci"]]
    return [
        name,
        sname,
        _cov(kp_hit),
        f"{100 * float(np.median(widths)):.2g} %" if widths else "-",
        f"{100 * float(np.median(errs)):.2g} %" if errs.size else "-",
        _cov(ku_hit),
        _cov(wu_hit),
        _cov(par),
        f"{sum(1 for r in ok if r['model'] == structure)}/{len(ok)}",
        f"{sum(1 for r in ok if r['tests'] == 1)}/{len(ok)}",
        str(len(got) - len(ok)),
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kinds", action="store_true", help="the table of storage kinds")
    ap.add_argument("--seeds", type=int, default=None, help="200 (grid), 40 (--kinds)")
    ap.add_argument("--noise", type=float, default=0.01, help="N/S = sigma/a (--kinds)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--cache", help="a folder keeping each cell's results (grid)")
    ap.add_argument("--cells", help="only these cells (grid): plant:noise:step:bias patterns")
    ap.add_argument("--cell-seeds", help="CELL=N,...: other seed counts for some cells (grid)")
    ap.add_argument(
        "--cached-only",
        action="store_true",
        help="run nothing: the table of the seeds the cache holds for this code (grid; the "
        "seeds 1..n without a gap, up to --seeds or --cell-seeds; cells with none left out)",
    )
    args = ap.parse_args()
    if args.kinds:
        args.seeds = args.seeds or 40
        run_kinds(args)
    else:
        args.seeds = args.seeds or 200
        run_grid(args)


if __name__ == "__main__":
    main()
