"""The precision claims of the prose and the test constants that assert them (issue 33).

    python scripts/claims.py            # print the table
    python scripts/claims.py --write    # put it into docs/claims.md (<!-- claims:start -->)

Each precision claim of the prose in SCOPE ("within 1e-10 %", "to 1e-8", ...) is a row of
CLAIMS (the test file and the module-level constant that asserts it, read here from the test's
source, and the claimed bound as a fraction) or of OTHERS (why no test asserts it: a threshold
of the code, a dated one-off measurement, a benchmark table's figure). tests/test_claims.py
fails when a phrase of the prose has no row, a row's quote is no longer in its file, a test's
constant is looser than its claim, or the table in docs/claims.md is not this script's output.
"""

from __future__ import annotations

import ast
import re
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: the pages whose precision phrases must each have a row: README and every page of docs/
SCOPE = ["README.md", *sorted(f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md"))]

#: a precision phrase: "within 0.4 %", "within 1e-10 %", "to 1e-8", "within 4e-6", and in
#: scientific notation only (a plain "at most 10 %" or "by 3 %" is a threshold of the code or
#: an error narrated, not a precision claimed): "at most 4e-10 %", "up to 1.8e-3",
#: "by 5e-15", "by up to 1.6e-11", "by about 1e-8"
PHRASE = re.compile(
    r"\bwithin (?:about )?\d[\d.]*(?:e-\d+)? ?%?|\bto \d[\d.]*e-\d+\b"
    r"|\b(?:at most|up to|by(?: up to| about| at most)?) (?:about )?\d[\d.]*e-\d+\b(?: ?%)?"
)


@dataclass(frozen=True)
class Claim:
    file: str
    quote: str  # a part of the line that makes the claim, word for word
    bound: float  # the claim as a relative bound (a fraction: 0.4 % -> 0.004)
    test: str  # the test file holding the constant
    constant: str  # its module-level name
    what: str  # what is claimed, in a few words


@dataclass(frozen=True)
class Other:
    file: str
    quote: str
    why: str


CLAIMS = [
    Claim(
        "README.md",
        "and model within 1e-10 % on",
        1e-12,
        "tests/test_identify.py",
        "CLAIMED",
        "noise-free exact Ku, wu and model (FOPDT, SOPDT of distinct lags)",
    ),
    Claim(
        "docs/benchmarks.md",
        "(the 30-term series, to 1e-13 below the switch)",
        1e-13,
        "tests/test_harmonics_mutants_points.py",
        "SERIES_TOL",
        "the kernels of the exact Fourier integral of a linear piece (mutation testing)",
    ),
    Claim(
        "docs/benchmarks.md",
        "the model noise-free within 1e-10 % on the FOPDT plants",
        1e-12,
        "tests/test_identify.py",
        "CLAIMED",
        "the same, beside the `exact` table",
    ),
    Claim(
        "docs/benchmarks.md",
        "every printed value within 0.4 %",
        0.004,
        "tests/test_paper_examples.py",
        "PAPER",
        "the paper's printed values of Examples 1, 3, 4",
    ),
    Claim(
        "docs/benchmarks.md",
        "(within 4e-6 at 5-10 ms;",
        4e-6,
        "tests/test_estimate.py",
        "KP_FINE_SCAN",
        "noise-free area-ratio Kp at 5-10 ms scans",
    ),
    Claim(
        "docs/method.md",
        "`Kp` is then within 4e-6 of the true gain",
        4e-6,
        "tests/test_estimate.py",
        "KP_FINE_SCAN",
        "the same",
    ),
    Claim(
        "docs/method.md",
        "up to 1.8e-3 for Example 1 at 200 ms",
        1.85e-3,
        "tests/test_estimate.py",
        "KP_COARSE_EX1",
        "noise-free Kp of Example 1 at a 200 ms scan (printed precision)",
    ),
    Claim(
        "docs/benchmarks.md",
        "up to 1.8e-3 and 2.6e-4 at the coarsest scans",
        2.65e-4,
        "tests/test_estimate.py",
        "KP_COARSE_EX4",
        "noise-free Kp of Example 4 at a 200 ms scan (printed precision)",
    ),
    Claim(
        "docs/formats.md",
        "`Ku`, `wu` within 1e-12 of each other",
        1e-12,
        "tests/test_formats.py",
        "SAME_FORMAT_TOL",
        "every format and layout against the reference CSV",
    ),
    Claim(
        "docs/formats.md",
        "rows of `y` are dropped) and `Kp` within 1e-8",
        1e-8,
        "tests/test_formats.py",
        "BAD_ROWS_TOL",
        "the layouts that drop 25 bad rows",
    ),
    Claim(
        "docs/formats.md",
        "rows of `y` are dropped) and `Kp` within 1e-8",
        1e-8,
        "tests/test_formats.py",
        "KP_TRUTH_TOL",
        "Kp against the true gain, every format",
    ),
    Claim(
        "docs/method.md",
        "`Ku` and `Pu` come within 0.12 % and 0.0 %",
        0.00125,
        "tests/test_multi_tests.py",
        "SHORT_KU_TOL",
        "Ku of a test stopped after 2.3 periods",
    ),
    Claim(
        "docs/method.md",
        "`Ku` and `Pu` come within 0.12 % and 0.0 %",
        0.0005,
        "tests/test_multi_tests.py",
        "SHORT_PU_TOL",
        "Pu of the same",
    ),
    Claim(
        "docs/every-test.md",
        "`Ku` 0.12 % and `Pu` 0.0 % off",
        0.00125,
        "tests/test_multi_tests.py",
        "SHORT_KU_TOL",
        "the same (every-test.md)",
    ),
    Claim(
        "docs/method.md",
        "gives `Ku` within 0.12 % and `Pu` within 0.02 %",
        0.0012,
        "tests/test_multi_tests.py",
        "ONE_PERIOD_KU_TOL",
        "Ku of tests of one whole period (1.6, 1.8 periods)",
    ),
    Claim(
        "docs/method.md",
        "gives `Ku` within 0.12 % and `Pu` within 0.02 %",
        0.00025,
        "tests/test_multi_tests.py",
        "ONE_PERIOD_PU_TOL",
        "Pu of the same",
    ),
    Claim(
        "docs/method.md",
        "and `Ku`, `Pu` within 0.06 % / 0.01 % of the long test",
        0.0006,
        "tests/test_multi_tests.py",
        "FALLING_KU_TOL",
        "Ku of the 2.6-period test that starts falling",
    ),
    Claim(
        "docs/method.md",
        "and `Ku`, `Pu` within 0.06 % / 0.01 % of the long test",
        0.00015,
        "tests/test_multi_tests.py",
        "FALLING_PU_TOL",
        "Pu of the same",
    ),
    Claim(
        "docs/benchmarks.md",
        "`Kp` within 1 %, exact `Ku`, `wu` within 2 %",
        0.01,
        "tests/test_sampling.py",
        "KP_GOAL",
        "stored logs up to Pu/15: Kp",
    ),
    Claim(
        "docs/benchmarks.md",
        "`Kp` within 1 %, exact `Ku`, `wu` within 2 %",
        0.02,
        "tests/test_sampling.py",
        "ULTIMATE_GOAL",
        "stored logs: the exact Ku, wu",
    ),
    Claim(
        "docs/benchmarks.md",
        "recommended model within 5 % (FOPDT) / 10 % (SOPDT)",
        0.05,
        "tests/test_sampling.py",
        "FOPDT_GOAL",
        "stored logs: the FOPDT's parameters",
    ),
    Claim(
        "docs/benchmarks.md",
        "recommended model within 5 % (FOPDT) / 10 % (SOPDT)",
        0.10,
        "tests/test_sampling.py",
        "SOPDT_GOAL",
        "stored logs: the SOPDT's parameters",
    ),
    Claim(
        "docs/controller-forms.md",
        "has the ideal form's frequency response to 1e-12",
        1e-12,
        "tests/test_forms.py",
        "FORM_RESPONSE_TOL",
        "each controller form's own equation against the ideal form's response",
    ),
    Claim(
        "docs/controller-forms.md",
        "phase margin and `Ms` to 1e-9",
        1e-9,
        "tests/test_forms.py",
        "FORM_MARGIN_TOL",
        "each form converted back: the same margins and Ms",
    ),
    Claim(
        "docs/hostile-input.md",
        "the clean file's epoch and its Kp to 1e-5",
        1e-5,
        "tests/test_hostile.py",
        "CRC_KP_TOL",
        "an MCAP chunk whose CRC fails left out: Kp against the clean file's",
    ),
    Claim(
        "docs/hostile-input.md",
        "its Kp (to 1e-4) are the clean",
        1e-4,
        "tests/test_hostile.py",
        "FIRST_CHUNK_KP_TOL",
        "a damaged first MCAP chunk: Kp against the clean file's",
    ),
    Claim(
        "docs/hostile-input.md",
        "with the wild samples dropped Kp is within 1e-4 of the true",
        1e-4,
        "tests/test_hostile.py",
        "WILD_KP_TOL",
        "wild samples dropped: Kp against the true gain, the interval holds it",
    ),
    Claim(
        "docs/html.md",
        "the page's five digits within 5e-5",
        5e-5,
        "tests/test_html.py",
        "PAGE_DIGITS_TOL",
        "the page's printed Ku against the true Ku",
    ),
    Claim(
        "docs/python.md",
        "checks this to 1e-9 relative on every number of the report",
        1e-9,
        "tests/test_frames.py",
        "SAME_NUMBERS_TOL",
        "a frame and a file of the same samples: every number of the report",
    ),
    Claim(
        "docs/python.md",
        "within 1e-9 and lies within the Pad",
        1e-9,
        "tests/test_models_out.py",
        "NYQUIST_TOL",
        "the python-control model's gain at wu against 1/Ku",
    ),
    Claim(
        "docs/python.md",
        "the exact-delay response give `-1/Ku` within 1e-9",
        1e-9,
        "tests/test_models_out.py",
        "NYQUIST_TOL",
        "freqresp and the exact-delay response at wu against -1/Ku",
    ),
    Claim(
        "docs/speed.md",
        "`y` to 1e-11 of its range",
        1e-11,
        "tests/test_simulate.py",
        "REPLAY_TOL",
        "relay_loop's replay of a fitted model against simulate",
    ),
    Claim(
        "docs/method.md",
        "gives `Kp` within 1e-6 of the true gain at 10-50 ms",
        1e-6,
        "tests/test_kp_transient.py",
        "KP_TRANSIENT_TOL",
        "noise-free output-biased phase (SOPDT, FOPDT), the transient's part taken out",
    ),
    Claim(
        "docs/method.md",
        "its interval within 2e-7 of it",
        2e-7,
        "tests/test_kp_transient.py",
        "CI_TRANSIENT_TOL",
        "the same: the interval's distance from the true gain",
    ),
]

_ONE_OFF = "a dated one-off measurement of a narrative (docs/claims.md's audit row)"
_RULE = "a threshold of the code (a definition, not a measurement)"
_SPEED = (
    "a dated one-off check of a speed change (against code since replaced: no test can rerun it)"
)
OTHERS = [
    Other("docs/method.md", "with it (within 15 %, or 3 half-widths", _RULE),
    Other("docs/method.md", "errs by up to 1.6e-11 of the output's scale", _ONE_OFF),
    Other("docs/benchmarks.md", "at 1 s within 0.3 s of one core", "a speed goal"),
    Other("README.md", "within 1000 times their compressed size", _RULE),
    Other(
        "docs/benchmarks.md",
        "coverage within 0.90-0.99 and",
        "a coverage band asserted by tests/test_kp_coverage_stored.py (not a tolerance)",
    ),
    Other("docs/benchmarks.md", "finding the tests within 1.5x the bare read", "a speed goal"),
    Other("docs/benchmarks.md", "within 4x, for both files", "a speed goal"),
    Other("README.md", "within 10^6 times the magnitude", "a limit of the readers: a definition"),
    Other("README.md", "the exact ultimate point (to 3e-8 rad)", "a code example's comment"),
    Other(
        "docs/benchmarks.md",
        "relayid's area ratio is within 4e-5 of them",
        "the `paper` table's Kp rows (tests/test_benchmark_tables.py)",
    ),
    Other(
        "docs/benchmarks.md",
        "`Kp` is within 1e-5 % (at most 7.9e-6 %)",
        "the `fig2` table (C) (the table is its script's output)",
    ),
    Other("docs/benchmarks.md", "the 41 tests within 30 s", "a speed figure (benchmarks only)"),
    Other("docs/benchmarks.md", "within 1.05 % of the truth).", "the 2026-12-16 table's rows"),
    Other("docs/benchmarks.md", "the same root to 3e-12", "a mutation-testing argument"),
    Other("docs/benchmarks.md", "crossings lie within 10^3 of", "a mutation-testing argument"),
    Other("docs/benchmarks.md", "both branches agree to 2e-13", "a mutation-testing argument"),
    Other("docs/every-test.md", "Peak memory is now within 1.35x", "a speed/memory figure"),
    Other("docs/every-test.md", "A whole analysis within 1.3x", "a speed figure"),
    Other("docs/every-test.md", "the recommended model's parameters to 1e-6", _ONE_OFF),
    Other("docs/method.md", "Pu is within 0.08 % (1 s) and 0.31 % (3 s", _ONE_OFF),
    Other("docs/method.md", "`Ku` of the fundamental within 0.41 % and 0.89 %", _ONE_OFF),
    Other("docs/method.md", "peak-to-peak `Ku` within 2.2 % at 1 s", _ONE_OFF),
    Other("docs/method.md", "gives one) within 0.81 %", _ONE_OFF),
    Other("docs/method.md", "the exact ultimate point is within 1 % of the", _ONE_OFF),
    Other("docs/method.md", "from the rest point (heater off first) it is exact to 1e-6", _ONE_OFF),
    Other("docs/method.md", "whose steps lie within 50 % of their", _RULE),
    Other("docs/method.md", "98.9 % within 1.5-4.5 s", _ONE_OFF),
    Other("docs/method.md", "tests: within 0.02 + 30 % of the true bias", _ONE_OFF),
    Other("docs/method.md", "`Ku_fundamental` within 0.8 % of", _ONE_OFF),
    Other("docs/method.md", "within 0.4 % of the true `Ku` at N/S 0.05", _ONE_OFF),
    Other("docs/method.md", "Pu stays within 3.3 % of the FFT peak", _ONE_OFF),
    Other("docs/method.md", "The refined correction gives `Kp` within 1e-6", _ONE_OFF),
    Other("docs/method.md", "to 1e-8 (-0.370 and 7e-9 on the valve test", _ONE_OFF),
    Other(
        "docs/method.md",
        "the test asserts null with `kp-sign`, and within 1e-8",
        "asserted by tests/test_noise_and_phases.py with a literal 1e-8 (not yet a constant)",
    ),
    Other("docs/method.md", "the exact `Ku` within 4.2 %", _ONE_OFF),
    Other("docs/method.md", "the interpolated crossing is within 0.55 %", _ONE_OFF),
    Other("docs/method.md", "the inflated one within 25 % of it", _ONE_OFF),
    Other("docs/method.md", "(period and amplitude within 5 %", _RULE),
    Other("docs/method.md", "`|G_measured/G_model - 1|` within 5 %", _RULE),
    Other("docs/method.md", "within 3.9 %, `D` 0.2 %", _ONE_OFF),
    Other("docs/method.md", "`consistent` within 20 %", _RULE),
    Other("docs/method.md", "(replayed 3.1 % short, within 5 %)", _RULE),
    Other("docs/method.md", "period, within 5 %)", _RULE),
    Other("docs/method.md", "against analytic step responses to 1e-12", _ONE_OFF),
    Other(
        "docs/batch.md",
        "it stars `Kp` (+15 % within 5 %",
        "the test's tolerance on a change of 15 %, asserted by tests/test_multi_tests.py "
        "(a judging rule)",
    ),
    Other(
        "docs/benchmarks.md",
        "(at most 8.1e-12 % with scipy's",
        "the `exact` table's dated rerun (asserted at 1e-10 % by `CLAIMED`)",
    ),
    Other("docs/benchmarks.md", "t's quantile differs by 1e-12", "a mutation-testing argument"),
    Other(
        "docs/claims.md",
        '("within 0.4 %", "to 1e-8", "at',
        "the detector's examples of the phrase forms",
    ),
    Other(
        "docs/claims.md",
        "none (errors up to 5.1e-8",
        "a planted bug's measured effect (the planted-bugs table)",
    ),
    Other(
        "docs/claims.md",
        'most 4e-10 %", "by 5e-15")',
        "the detector's examples of the phrase forms",
    ),
    Other(
        "docs/method.md",
        "the point at most 2.7e-7 off, the truth outside the interval by 9e-8",
        "the measured figures beside tests/test_kp_transient.py's constants",
    ),
    Other(
        "docs/benchmarks.md",
        "0.0439 % to 4e-6 %",
        "the sampling table's cells before and after the slope term (the table prints them)",
    ),
    Other(
        "docs/benchmarks.md",
        "-0.00026 % to 4e-8 %",
        "the sampling table's cells before and after the slope term (the table prints them)",
    ),
    Other(
        "docs/benchmarks.md",
        "-0.022 % to 2e-5 %",
        "the sampling table's cells before and after the slope term (the table prints them)",
    ),
    Other("docs/historian-logs.md", "replay within 5 % (period, amplitude)", _RULE),
    Other("docs/historian-logs.md", "the model within 5 % of the measured fundamental", _RULE),
    Other("docs/hostile-input.md", "with no other within 50 samples either side", _RULE),
    Other("docs/hostile-input.md", "with no other within 50 samples: a corrupted", _RULE),
    Other(
        "docs/hostile-input.md",
        "within 20 s, in a child process",
        "a time limit of the fuzzing harness",
    ),
    Other("docs/report.md", "amplitude within 5 %; a short test", _RULE),
    Other("docs/report.md", "measured fundamental (within 5 %, or within its 95 % radius", _RULE),
    Other("docs/report.md", "`|Kp_model/Kp - 1|` within 15 %", _RULE),
    Other("docs/speed.md", "per-sample evaluation to 1e-13", _SPEED),
    Other("docs/speed.md", "(at most 4e-10 %", _SPEED),
    Other("docs/speed.md", "equal to the old form to 1e-13", _SPEED),
    Other(
        "docs/speed.md",
        "central differences to 1e-9 relative",
        "a dated check of the exact Jacobians (the tests assert 1e-6: tests/test_fit.py, "
        "tests/test_per_test_cost.py)",
    ),
    Other("docs/speed.md", "by at most 1.1e-4 relative", _SPEED),
    Other(
        "docs/speed.md",
        "equal to 3e-13 of the sums' scale",
        "a dated check against the replaced filter (tests/test_fit.py asserts the sums "
        "written out at 1e-12)",
    ),
    Other("docs/speed.md", "to 1e-15 but took 223 us", _SPEED),
    Other("docs/speed.md", "first and second order, equal to 1e-15", _SPEED),
    Other("docs/speed.md", "empty windows): equal to 1e-9", _SPEED),
    Other("docs/speed.md", "integrals err by 5e-15, the per-window ones by 1.7e-14", _SPEED),
    Other("docs/speed.md", "drift t-statistic by 1e-7", _SPEED),
    Other("docs/speed.md", "to 3e-6, one optimiser's evaluation count", _SPEED),
    Other("docs/speed.md", "on to 1e-25)", "a solver setting (ftol), a definition"),
    Other("docs/speed.md", "at most 7.4e-12 %, the double lag", _SPEED),
    Other("docs/speed.md", "moved by about 1e-8 of", _SPEED),
    Other("docs/speed.md", "equal to 1e-13. Then `sampling.value_step`", _SPEED),
    Other("docs/speed.md", "FOIPDT's BIC by 2.7e-7", _SPEED),
    Other("docs/speed.md", "`scipy.signal.lfilter` to 1e-14 on ordinary", _SPEED),
    Other("docs/speed.md", "differed by 1e-3 (the direct form", _SPEED),
]


def constants(test: str) -> dict[str, object]:
    """The module-level constants of a test file (``A = 1e-8``, ``A, B = 1, 2``), read from
    its source without importing it."""
    out: dict[str, object] = {}
    for node in ast.parse((ROOT / test).read_text(encoding="utf-8")).body:
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.value:
            node = ast.Assign([node.target], node.value)
        if not isinstance(node, ast.Assign) or len(node.targets) != 1:
            continue
        target = node.targets[0]
        try:
            value = ast.literal_eval(node.value)
        except ValueError:
            continue
        if isinstance(target, ast.Name):
            out[target.id] = value
        elif isinstance(target, ast.Tuple) and isinstance(value, tuple):
            for t, v in zip(target.elts, value, strict=True):
                if isinstance(t, ast.Name):
                    out[t.id] = v
    return out


def _prose(file: str) -> list[str]:
    """The lines of ``file`` with the benchmark blocks blanked (scripts' output, not prose)."""
    text = (ROOT / file).read_text(encoding="utf-8")
    text = re.sub(
        r"<!-- (\w+):start -->.*?<!-- \1:end -->",
        lambda m: "\n" * m.group(0).count("\n"),
        text,
        flags=re.S,
    )
    return text.splitlines()


def unclaimed() -> list[str]:
    """``file:line: text`` of each precision phrase in SCOPE with no row."""
    rows = [(c.file, c.quote) for c in CLAIMS] + [(o.file, o.quote) for o in OTHERS]
    out = []
    for file in SCOPE:
        for i, line in enumerate(_prose(file), 1):
            for m in PHRASE.finditer(line):
                if not any(f == file and q in line for f, q in rows):
                    out.append(f"{file}:{i}: {m.group(0)!r} in {line.strip()!r}")
    return out


def where(file: str, quote: str) -> int | None:
    for i, line in enumerate((ROOT / file).read_text(encoding="utf-8").splitlines(), 1):
        if quote in line:
            return i
    return None


def render() -> str:
    lines = [
        "| claim (page) | claimed | what | asserted by | tolerance | tolerance / claim |",
        "|---|---:|---|---|---:|---:|",
    ]
    for c in CLAIMS:
        tol = constants(c.test).get(c.constant)
        ok = isinstance(tol, float | int)
        lines.append(
            f'| "{c.quote}" (`{c.file}`) | {c.bound:.3g} | {c.what} | `{c.test}` `{c.constant}` | '
            + (f"{tol:.3g} | {tol / c.bound:.3g} |" if ok else "missing | missing |")
        )
    lines += ["", "Precision phrases of those pages that no test asserts, and why:", ""]
    lines += ["| phrase (page) | why no test asserts it |", "|---|---|"]
    lines += [f'| "{o.quote}" (`{o.file}`) | {o.why} |' for o in OTHERS]
    return "\n".join(lines) + "\n"


BLOCK = re.compile(r"(<!-- claims:start -->\n)(.*?)(<!-- claims:end -->)", re.S)


def main() -> int:
    table = render()
    if "--write" not in sys.argv[1:]:
        print(table, end="")
        return 0
    path = ROOT / "docs" / "claims.md"
    text = path.read_text(encoding="utf-8")
    if not BLOCK.search(text):
        print(f"{path}: no <!-- claims:start --> block", file=sys.stderr)
        return 1
    path.write_text(BLOCK.sub(lambda m: m.group(1) + table + m.group(3), text), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
