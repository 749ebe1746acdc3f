"""Plant issue 33's seven one-line bugs one at a time and check that the tests named for each
fail (and pass without it): the table "planted bug -> test that catches it" of docs/claims.md.

Each bug is applied to a copy of ``src/`` in a temporary directory (the worktree is never
touched), and pytest runs the named tests with that copy first on the path.  A bug whose
line is no longer in the source is reported as ``moved`` (update the table), not skipped.

Run from the repository root:  python scripts/planted_bugs.py [--jobs 2] [NUMBER ...]
Takes about 3 minutes on 2 cores; exit status 1 if a planted bug passes its tests.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: number -> (file under src/relayid, the line as it is, the line with the bug, the tests)
BUGS: dict[int, tuple[str, str, str, list[str]]] = {
    1: (
        "io/tabular/times/styles.py",
        "ns = ns - offset_s * NS",
        "ns = ns + offset_s * NS",
        [
            "tests/io/test_historian.py::test_every_style_applies_its_utc_offset_as_the_instant_written",
            "tests/io/test_historian.py::test_an_offset_east_of_utc_is_earlier_in_utc",
        ],
    ),
    2: (
        "estimate/area_ratio.py",
        "iy = pv.int_y[has] - (ref.y - test.y0) * L",
        "iy = pv.int_y[has] + (ref.y - test.y0) * L",
        [
            "tests/test_noise_and_phases.py::test_two_step_kp_against_an_output_biased_phase_is_the_true_gain"
        ],
    ),
    3: (
        "identify/ultimate.py",
        "se_k, se_w = math.sqrt(max(var_k, 0.0)), math.sqrt(max(var_w, 0.0))",
        "se_k, se_w = 2 * math.sqrt(max(var_k, 0.0)), math.sqrt(max(var_w, 0.0))",
        [
            "tests/test_identify.py::test_exact_ultimate_standard_errors_are_the_analytic_delta_method",
            "tests/test_identify.py::test_exact_intervals_are_calibrated_under_noise",
        ],
    ),
    4: (
        "io/ros/protobuf.py",
        "if ftype in (3, 5, 14) and x >= 1 << (bits - 1):",
        "if ftype in (3, 14) and x >= 1 << (bits - 1):",
        ["tests/io/test_protobuf_crosscheck.py::test_protobuf_library_mcap_reads_in_relayid"],
    ),
    5: (
        "fit/structures.py",
        "out_: np.ndarray = K * np.exp(-D * s) / den",
        "out_: np.ndarray = K * np.exp(D * s) / den",
        [
            "tests/test_fit.py::test_model_frequency_responses_are_the_analytic_ones",
            "tests/test_identify.py::test_example3_fopdt_tau_and_dead_time",
        ],
    ),
    6: (
        "fit/held.py",
        "ftol=1e-8,\n            xtol=1e-8,\n            # (scipy's gtol",
        "ftol=1e-4,\n            xtol=1e-4,\n            # (scipy's gtol",
        [
            "tests/test_identify.py::test_exact_ultimate_point_noise_free",
            "tests/test_identify.py::test_recommended_model_recovers_the_plant_noise_free",
        ],
    ),
    7: (
        "report/codec/reading.py",
        "ci95={k: p for k, v in ci.items() if (p := _pair(v)) is not None}",
        "ci95={k: p[::-1] for k, v in ci.items() if (p := _pair(v)) is not None}",
        ["tests/test_results_codec.py::test_model_intervals_are_written_and_read_lower_then_upper"],
    ),
}


def _pytest(src: Path, tests: list[str], jobs: int) -> tuple[int, str]:
    env = {**os.environ, "PYTHONPATH": str(src), "COLUMNS": "200"}
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *tests]
    cmd += ["-n", str(jobs)] if jobs > 1 else ["-p", "no:xdist"]
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=1800)
    tail = [ln for ln in (r.stdout + r.stderr).splitlines() if " in " in ln and "passed" in ln]
    tail = tail or [ln for ln in (r.stdout + r.stderr).splitlines() if "failed" in ln]
    return r.returncode, (tail[-1] if tail else "").strip("= ")


def check(number: int, jobs: int) -> bool:
    """Whether bug ``number`` fails its tests, which pass without it."""
    rel, good, bad, tests = BUGS[number]
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "src"
        shutil.copytree(ROOT / "src", src, ignore=shutil.ignore_patterns("__pycache__"))
        path = src / "relayid" / rel
        text = path.read_text()
        if text.count(good) != 1:
            print(f"bug {number}: moved ({good!r} found {text.count(good)} times in {rel})")
            return False
        rc_clean, clean = _pytest(src, tests, jobs)
        path.write_text(text.replace(good, bad))
        rc_bug, planted = _pytest(src, tests, jobs)
    ok = rc_clean == 0 and rc_bug == 1
    verdict = "caught" if ok else "NOT CAUGHT" if rc_bug == 0 else "check"
    print(f"bug {number} ({rel}): {verdict}; without it: {clean}; planted: {planted}")
    return ok


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("numbers", nargs="*", type=int, default=sorted(BUGS))
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    results = [check(n, args.jobs) for n in args.numbers]
    return 0 if all(results) else 1


if __name__ == "__main__":
    sys.exit(main())
