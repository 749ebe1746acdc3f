"""The committed accuracy tables stay true (issue 33): each benchmark's ``--quick`` mode (fewer
plants or seeds, the same columns) is run from this tree's code and its rows compared with the
committed table's: noise-free rows equal at the printed precision, Monte Carlo cells within
their Monte Carlo error.  A change that moves a table without regenerating it fails here.

These run the benchmark scripts as a user would (a child process each, about 50 s of CPU in
all); they are marked ``benchmark_table`` (``-m "not benchmark_table"`` leaves them out of a
quick local run; CI's suite runs them)."""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.benchmark_table

#: Monte Carlo cells agree within this many standard errors of their difference
MC_SIGMAS = 4.0


def committed(name: str) -> str:
    """The block ``<!-- name:start -->`` ... ``<!-- name:end -->`` of README.md or docs/."""
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = path.read_text(encoding="utf-8")
        m = re.search(rf"<!-- {name}:start -->\n(.*?)<!-- {name}:end -->", text, re.S)
        if m:
            return m.group(1)
    raise AssertionError(f"no block {name!r} in README.md or docs/")


def tables(text: str) -> list[list[list[str]]]:
    """The markdown tables of ``text``: rows of cells, the header first, no separator."""
    out: list[list[list[str]]] = []
    cur: list[list[str]] = []
    for line in text.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if not all(re.fullmatch(r":?-+:?", c) for c in cells):
                cur.append(cells)
        elif cur:
            out.append(cur)
            cur = []
    if cur:
        out.append(cur)
    return out


def fresh(script: str, *args: str) -> str:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / script), *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def assert_rows_equal(name: str, script: str, args: tuple[str, ...], keys: int) -> int:
    """Every row of the quick run is in the committed table, cell for cell; returns the
    number of rows compared."""
    old, new = tables(committed(name)), tables(fresh(script, *args))
    assert len(new) == len(old), (len(new), len(old))
    n = 0
    for t_old, t_new in zip(old, new, strict=True):
        assert t_new[0] == t_old[0], "the columns changed"
        by_key = {tuple(r[:keys]): r for r in t_old[1:]}
        for row in t_new[1:]:
            key = tuple(row[:keys])
            assert key in by_key, f"{name}: no committed row {key}"
            assert row == by_key[key], f"{name} {key}: committed {by_key[key]}, now {row}"
            n += 1
    return n


@pytest.mark.parametrize(
    ("name", "script", "args", "keys", "rows"),
    [
        ("kp_scan", "accuracy_kp_scan.py", ("--quick",), 1, 1),
        ("paper", "accuracy_paper.py", ("--quick",), 2, 7),
        ("short_tests", "accuracy_short_tests.py", ("--quick",), 2, 3),
        ("sampling", "accuracy_sampling.py", ("--quick", "--plants", "0"), 2, 5),
    ],
)
def test_a_noise_free_table_is_what_its_script_prints_now(name, script, args, keys, rows):
    assert assert_rows_equal(name, script, args, keys) == rows


# ------------------------------------------------------------------------ Monte Carlo


def mc_agree(x1: float, n1: int, x2: float, n2: int) -> bool:
    """Two observed proportions of hits x/n within MC_SIGMAS standard errors of their
    difference (the pooled proportion, shrunk off 0 and 1 by one pseudo-count each side)."""
    p = (x1 * n1 + x2 * n2 + 1) / (n1 + n2 + 2)
    se = math.sqrt(p * (1 - p) * (1 / n1 + 1 / n2))
    # the printed rounding of the committed cell (0.1 % or 1 %) adds to the difference
    return abs(x1 - x2) <= MC_SIGMAS * se + 0.005


#: the median half-width of the Kp interval over 20 seeds: within 25 % of the committed
#: (200 seeds) one.  Its spread, measured 2026-12-25 on this plant: half-widths over seeds
#: have a relative standard deviation of about 25 %, so the median of 20 about 7 %
HALF_WIDTH_REL = 0.25
COV_PLANT = "FOPDT 1/(10s+1) e^-2s, delta_i=0.05"
COV_SEEDS = 20


def _pcts(cell: str) -> list[float]:
    """The proportions of a cell: "95.0 % (±2.1 %)" -> [0.95]; "95 / 94 / 96 % (3 left out)"
    -> [0.95, 0.94, 0.96]."""
    return [float(x) / 100 for x in re.findall(r"\d+(?:\.\d+)?", cell.split("(")[0])]


def _compare_cell(head: str, c_old: str, c_new: str, n_old: int) -> int:
    if head == "tests failed" or c_old == "-":
        return 0
    if head.startswith("recommended"):  # "fopdt 200/200": recommended = the true structure
        (s1, f1), (s2, f2) = c_old.split(), c_new.split()
        (k1, m1), (k2, m2) = map(int, f1.split("/")), map(int, f2.split("/"))
        assert s1 == s2 and mc_agree(k1 / m1, m1, k2 / m2, m2), (head, c_old, c_new)
        return 1
    p_old, p_new = _pcts(c_old), _pcts(c_new)
    assert len(p_old) == len(p_new) > 0, (c_old, c_new)
    for p1, p2 in zip(p_old, p_new, strict=True):
        assert mc_agree(p1, n_old, p2, COV_SEEDS), (head, c_old, c_new)
    w_old, w_new = re.search(r"±([\d.e-]+) %", c_old), re.search(r"±([\d.e-]+) %", c_new)
    if w_old:
        assert w_new is not None, c_new
        ratio = float(w_new.group(1)) / float(w_old.group(1))
        assert abs(ratio - 1) <= HALF_WIDTH_REL, (head, c_old, c_new)
    return len(p_old)


def test_the_coverage_table_is_within_its_monte_carlo_error_of_a_fresh_run():
    old_text = committed("coverage")
    m = re.search(r"(\d+) seeds per plant", old_text)
    assert m is not None
    out = fresh("coverage_kp.py", "--seeds", str(COV_SEEDS), "--plants", "2", "--jobs", "1")
    old, new = tables(old_text), tables(out)
    assert len(old) == len(new)
    compared = 0
    for t_old, t_new in zip(old, new, strict=True):
        assert t_new[0] == t_old[0], "the columns changed"
        rows_old = {r[0]: r for r in t_old[1:]}
        rows_new = {r[0]: r for r in t_new[1:]}
        if COV_PLANT not in rows_new:
            continue  # the drifting test's table: not run by --plants
        for head, c_old, c_new in zip(
            t_old[0][1:], rows_old[COV_PLANT][1:], rows_new[COV_PLANT][1:], strict=True
        ):
            compared += _compare_cell(head, c_old, c_new, int(m.group(1)))
    # Kp at n = 3-20 (4), Ku / Ku_fundamental / wu at n = 3-20 (12), exact Ku, wu, model, structure
    assert compared == 4 + 12 + 4, compared
