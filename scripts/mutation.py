"""Mutation testing of relayid's numerical core with mutmut 3 (the ``dev`` extra).

    python scripts/mutation.py tuning harmonics      # one scratch copy and one run per module
    python scripts/mutation.py --list                 # the modules and their targeted tests
    python scripts/mutation.py --sample 500 harmonics # a seeded uniform sample of 500 mutants

Each module is mutated in a scratch copy (``.mutation/MODULE``, ignored by git) whose
pyproject.toml's ``[tool.mutmut]`` names that module alone and its targeted tests (seconds per
mutant), so the runs neither collide nor touch the worktree. At the end a row per module is
printed (mutants, killed, survived, timeouts, killed %, with date and machine) for
docs/benchmarks.md, and the surviving mutants' names, to read with
``cd .mutation/MODULE && mutmut show NAME``.

``--sample N`` runs (and, with ``--report-only``, reports) the same uniform sample of ``N`` of a
module's mutants every time (``--seed``, default 0); its killed % carries the binomial 95 %
interval of the whole module's, with the finite-population correction.  ``--resume`` keeps a
run's results and reruns what changed tests cover (a new test file in the selection changes
the config, and everything reruns: add tests to the files already listed).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: module -> (the file mutated, the targeted tests: pytest arguments, relative to the root)
MODULES: dict[str, tuple[str, list[str]]] = {
    "tuning": ("src/relayid/tuning.py", ["tests/test_tuning.py", "tests/test_tuning_rules.py"]),
    "harmonics": (
        "src/relayid/harmonics.py",
        [
            "tests/test_harmonics.py",
            "tests/test_harmonics_kernels.py",
            "tests/test_harmonics_mutants.py",
            "tests/test_harmonics_mutants_points.py",
            "tests/test_harmonics_mutants_more.py",
            "tests/test_compressed_harmonics.py",
        ],
    ),
    "estimate": (
        "src/relayid/estimate/*",
        [
            "tests/test_estimate.py",
            "tests/test_estimate_mutants.py",
            # the two-step Kp against the true gain (kp_arrays' reference shift)
            "tests/test_noise_and_phases.py::test_two_step_kp_against_an_output_biased_phase_is_the_true_gain",
        ],
    ),
    # the harmonics' transforms over windows, moved out of harmonics.py (issue 37)
    "fourier": (
        "src/relayid/_numerics/fourier.py",
        [
            "tests/test_harmonics.py",
            "tests/test_harmonics_kernels.py",
            "tests/test_harmonics_mutants.py",
            "tests/test_harmonics_mutants_points.py",
            "tests/test_harmonics_mutants_more.py",
        ],
    ),
    # the integrals the area-ratio Kp takes (issue 37: moved out of estimate.py)
    "integrals": (
        "src/relayid/_numerics/integrate.py",
        ["tests/test_estimate.py", "tests/test_estimate_mutants.py"],
    ),
    "ultimate": (
        "src/relayid/identify/ultimate.py",
        [
            "tests/test_ultimate.py",
            "tests/test_identify.py::test_exact_ultimate_standard_errors_are_the_analytic_delta_method",
            "tests/test_intervals.py::test_an_extrapolated_or_wide_exact_point_is_withheld_with_the_harmonics_that_would_settle_it",
        ],
    ),
    "times": (
        "src/relayid/io/tabular/times/*",
        ["tests/io/test_times_mutants.py", "tests/io/test_historian.py", "tests/io/test_csv.py"],
    ),
    "times-parse": (
        "src/relayid/io/tabular/times/*",
        ["tests/io/test_times_mutants.py", "tests/io/test_historian.py", "tests/io/test_csv.py"],
    ),
    "protobuf": (
        "src/relayid/io/ros/protobuf.py",
        ["tests/io/test_protobuf_mutants.py", "tests/io/test_protobuf_crosscheck.py"],
    ),
    # Student's t quantile and the log-scale interval (issue 37: moved out of estimate)
    "stats": ("src/relayid/_numerics/stats.py", ["tests/test_stats_mutants.py"]),
    # the fits on scipy's solvers (fit/ but its joint fit of the instants: FUNCTIONS), against
    # tests/test_fit_mutants.py's truths (test_fit.py's correlated-residual check, 7 s, left out)
    "fit": (
        "src/relayid/fit/*",
        [
            "tests/test_fit_mutants.py",
            "tests/test_fit.py",
            "--deselect",
            "tests/test_fit.py::test_covariance_counts_correlated_residuals",
        ],
    ),
    # the joint fit of the model and the switch instants (fit/instants.py), run on coarse logs
    "fit-instants": (
        "src/relayid/fit/*",
        [
            "tests/test_sampling.py::test_a_model_held_at_fitted_instants_keeps_their_uncertainty",
            "tests/test_field_cost.py::test_the_joint_fit_of_many_instants_keeps_its_accuracy_on_a_coarse_log",
            "tests/test_per_test_cost.py::test_a_misfit_fopdt_of_a_coarse_sopdt_log_is_fitted_held_and_the_sopdt_holds_the_truth",
        ],
    ),
    # tests/test_batch.py runs whole batches (35 s): each mutant would cost minutes
    "rerun": ("src/relayid/batch/plan.py", ["tests/test_rerun_mutants.py"]),
}

#: module -> the mutants run (fnmatch patterns of mutmut's names), where only part of a file is
#: the module: the ultimate point and its uncertainty are five functions of identify/ultimate.py
FUNCTIONS: dict[str, list[str]] = {
    "ultimate": [
        f"relayid.identify.ultimate.x_{f}__mutmut_*"
        for f in (
            "ultimate_point",
            "_model_crossover",
            "_measured_crossover",
            "ultimate_uncertainty",
            "ultimate_doubt",
        )
    ],
    # the area-ratio Kp and its interval: the integrals, the reference, the error parts (issue
    # 37: in the estimate package's parts)
    "estimate": [
        f"relayid.estimate.{part}.x{f}__mutmut_*"
        for part, names in (
            ("reference", ("_phase_reference",)),
            (
                "area_ratio",
                (
                    "_kp_interval",
                    "_kp_error_parts",
                    "ǁKpErrorPartsǁparts",
                    "ǁKpErrorPartsǁse",
                    "ǁKpErrorPartsǁdof",
                    "_window_runs",
                    "_kp_arrays",
                    "__area_ratio_kp",
                ),
            ),
            ("paper", ("__mean_interval", "__positive_interval", "__kp_df", "__inverse")),
        )
        for f in names
    ],
    # the string parsing of times/, in a scratch of its own beside a whole-file `times` run
    # (``--combine times times-parse``: one row, the second run filling in what the first has
    # not reached)
    "times-parse": [
        f"relayid.io.tabular.times.*.x{f}__mutmut_*"
        for f in (
            "__parse_styled",
            "ǁ_FixedFieldsǁbuild",
            "__numeric_times",
            "ǁ_RegexFieldsǁtz",
            "__iso_times",
            "__calendar_days",
            "ǁ_RegexFieldsǁmonth",
        )
    ],
    "fit": [
        f"relayid.fit.{part}.x*__mutmut_*"
        for part in (
            "atv",
            "structures",
            "uncertainty",
            "frequency",
            "oe_data",
            "simulation",
            "held",
            "output_error",
        )
    ],
    "fit-instants": ["relayid.fit.instants.x*__mutmut_*"],
    "rerun": [
        f"relayid.batch.plan.x_{f}__mutmut_*"
        for f in ("input_size", "pair_loops", "input_stats", "unchanged")
    ],
}


def _config(module: str) -> str:
    path, tests = MODULES[module]
    return (
        "[tool.mutmut]\n"
        'source_paths = ["src"]\n'
        f"only_mutate = [{json.dumps(path)}]\n"
        f"pytest_add_cli_args_test_selection = {json.dumps(tests)}\n"
        'pytest_add_cli_args = ["-p", "no:cacheprovider", "-q"]\n'
        "timeout_multiplier = 15.0\n"
        'disable_mutation_types = ["string"]\n'
    )


def _scratch(module: str, resume: bool = False) -> Path:
    """A copy of src/, tests/ and pyproject.toml with ``[tool.mutmut]`` for ``module``.

    ``resume``: keep the scratch and mutmut's results, copying tests/ over again: mutmut 3 then
    runs the mutants not run yet, and again the survivors of the functions that edited or new
    tests cover (a new test *file* in the selection changes the config: everything reruns)."""
    work = ROOT / ".mutation" / module
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    if resume and work.exists():
        shutil.copytree(ROOT / "tests", work / "tests", ignore=ignore, dirs_exist_ok=True)
        return work
    if work.exists():
        shutil.rmtree(work)
    work.mkdir(parents=True)
    for d in ("src", "tests"):
        shutil.copytree(ROOT / d, work / d, ignore=ignore)
    text = (ROOT / "pyproject.toml").read_text()
    text = re.sub(r"\[tool\.mutmut\]\n(?:[^\[\n][^\n]*\n|\n)*", _config(module) + "\n", text)
    (work / "pyproject.toml").write_text(text)
    return work


def _statuses(work: Path, module: str) -> dict[str, str]:
    from fnmatch import fnmatch

    from mutmut.stats import status_by_exit_code  # mutmut's own reading of its exit codes

    pats = FUNCTIONS.get(module, ["*"])
    out: dict[str, str] = {}
    for meta in (work / "mutants").rglob("*.meta"):
        for _ in range(20):  # mutmut may be rewriting it (a run under way)
            try:
                data = json.loads(meta.read_text())
                break
            except json.JSONDecodeError:
                time.sleep(0.1)
        for name, code in data["exit_code_by_key"].items():
            if any(fnmatch(name, p) for p in pats):
                out[name] = status_by_exit_code[code]
    return out


def sample(names: list[str], n: int, seed: int) -> list[str]:
    """``n`` of the mutants' ``names``, drawn uniformly without replacement (seeded)."""
    import random

    names = sorted(names)
    return sorted(random.Random(seed).sample(names, min(n, len(names))))


def run(
    module: str, children: int, resume: bool = False, n_sample: int = 0, seed: int = 0
) -> dict[str, str]:
    """Run ``module``'s mutants; ``n_sample``: a uniform sample of that many of them alone
    (the mutants are generated first if the scratch has none)."""
    work = _scratch(module, resume or n_sample > 0)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    mutmut = [sys.executable, "-m", "mutmut", "run", "--max-children", str(children)]
    names = FUNCTIONS.get(module, [])
    if n_sample:
        if not _statuses(work, module):  # generate them (the pattern matches no mutant)
            subprocess.run(mutmut + ["none.__nothing__"], cwd=work, env=env, check=False)
        names = sample(list(_statuses(work, module)), n_sample, seed)
    subprocess.run(mutmut + names, cwd=work, env=env, check=False)
    st = _statuses(work, module)
    return {k: st[k] for k in names} if n_sample else st


def row(module: str, st: dict[str, str], of: int = 0) -> str:
    """The table's row; ``of``: the number of mutants ``st`` is a uniform sample of (its
    killed % then carries the binomial 95 % interval of the whole module's)."""
    n = len(st)
    k = sum(v == "killed" for v in st.values())
    s = sum(v == "survived" for v in st.values())
    t = sum(v == "timeout" for v in st.values())
    nt = sum(v == "no tests" for v in st.values())
    other = n - k - s - t - nt
    pct = 100.0 * (k + t) / n if n else float("nan")  # a timeout is a kill (an endless loop)
    extra = f" ({other} other)" if other else ""
    if of:
        extra += f" of {of} (a sample)"
        hw = 196.0 * math.sqrt(pct / 100 * (1 - pct / 100) / n * (1 - n / of)) if n else 0.0
        return f"| {module} | {n}{extra} | {k} | {s} | {nt} | {t} | {pct:.1f} +- {hw:.1f} |"
    return f"| {module} | {n}{extra} | {k} | {s} | {nt} | {t} | {pct:.1f} |"


def main() -> None:
    global ARGS
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("modules", nargs="*", help=" ".join(MODULES))
    ap.add_argument("--list", action="store_true")
    ap.add_argument("-j", "--children", type=int, default=2)
    ap.add_argument("--report-only", action="store_true", help="read the last run's results")
    ap.add_argument(
        "--resume", action="store_true", help="keep the last run's results, run what is left"
    )
    ap.add_argument("--table-only", action="store_true", help="print the table alone")
    ap.add_argument(
        "--combine",
        action="store_true",
        help="one row for the modules given (runs of one file): a mutant the first has not "
        "run takes the status of the next run that has",
    )
    ap.add_argument(
        "--sample",
        type=int,
        default=0,
        help="run (or report) a uniform sample of this many of each module's mutants",
    )
    ap.add_argument("--seed", type=int, default=0, help="of --sample")
    ARGS = ap.parse_args()
    ARGS.combine_name = ARGS.modules[0] if ARGS.modules else ""
    if ARGS.list or not ARGS.modules:
        for m, (path, tests) in MODULES.items():
            only = f" (only {' '.join(FUNCTIONS[m])})" if m in FUNCTIONS else ""
            print(f"{m}: {path}{only} against {' '.join(tests)}")
        return
    rows = []
    if ARGS.combine:
        from fnmatch import fnmatch

        merged: dict[str, str] = {}
        for m in ARGS.modules:
            st = _statuses(ROOT / ".mutation" / m, m)
            pats = FUNCTIONS.get(m, ["*"])
            done = {n for n, v in st.items() if v != "not checked"}
            # a function the later run has finished is that run's (its source may be newer)
            funcs = {re.sub(r"__mutmut_\d+$", "", n) for n in st}
            finished = {f for f in funcs if all(n in done for n in st if n.startswith(f + "__"))}
            merged = {
                n: v
                for n, v in merged.items()
                if not (
                    any(fnmatch(n, p) for p in pats) and re.sub(r"__mutmut_\d+$", "", n) in finished
                )
            }
            for name, v in st.items():
                if merged.get(name, "not checked") == "not checked":
                    merged[name] = v
        ARGS.modules = []
        rows.append(row(ARGS.combine_name, merged))
    for m in ARGS.modules:
        if ARGS.report_only:
            st = _statuses(ROOT / ".mutation" / m, m)
            if ARGS.sample:
                st = {k: st[k] for k in sample(list(st), ARGS.sample, ARGS.seed)}
        else:
            st = run(m, ARGS.children, ARGS.resume, ARGS.sample, ARGS.seed)
        rows.append(row(m, st, len(_statuses(ROOT / ".mutation" / m, m)) if ARGS.sample else 0))
        for name, v in sorted(st.items()):
            if v != "killed" and not ARGS.table_only:
                print(f"  {v}: {name}")
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import mutmut
    from _common import machine

    how = "" if ARGS.report_only else f", {ARGS.children} children a module"
    print(f"mutmut {mutmut.__version__}{how}; {machine()}")
    print()
    print("| module | mutants | killed | survived | no tests | timeouts | killed % |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    print("\n".join(rows))


ARGS: argparse.Namespace
if __name__ == "__main__":
    main()
