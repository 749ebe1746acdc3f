"""Issue 34, ``relayid analyze``: the report on standard output only with ``-o -`` (without
``-o`` the summary, not 1,700 lines of JSON), the progress bar of a long analysis (on a
terminal only), and the hint ``scan-time-would-help``."""

from __future__ import annotations

import io
import json
import math

import pytest

from relayid._stages import SILENT, Stages, stages_bar

SAMPLE = "sample_logs/ex3_fopdt.csv"


@pytest.fixture
def ex3():
    from helpers import REPO

    return str(REPO / SAMPLE)


def test_without_o_the_summary_is_the_output_and_no_json(run_cli, ex3):
    rc, out, err = run_cli("analyze", ex3)
    assert rc == 0
    assert out.startswith("relayid ") and "ultimate point: Ku 8.5024" in out
    assert "{" not in out.splitlines()[0] and '"schema"' not in out
    assert len(out.splitlines()) < 60  # the summary (the JSON is 1,700 lines)
    assert "no report written (-o REPORT.json writes it; -o - prints the JSON)" in err
    assert "ultimate point" not in err  # the summary once, on stdout


def test_o_dash_prints_the_json_and_the_summary_on_stderr(run_cli, ex3):
    rc, out, err = run_cli("analyze", ex3, "-o", "-")
    assert rc == 0
    doc = json.loads(out)
    assert doc["schema"] == "relayid.report/1"
    assert "ultimate point: Ku 8.5024" in err and "no report written" not in err
    rc, out, err = run_cli("analyze", ex3, "-o", "-", "-q")
    assert rc == 0 and json.loads(out)["schema"] == "relayid.report/1" and err == ""


def test_o_file_writes_it_and_prints_nothing_on_stdout(run_cli, ex3, tmp_path):
    rc, out, err = run_cli("analyze", ex3, "-o", tmp_path / "r.json")
    assert rc == 0 and out == "" and "ultimate point" in err
    assert json.loads((tmp_path / "r.json").read_text())["schema"] == "relayid.report/1"


def test_no_bar_is_ever_written_into_a_captured_stderr(run_cli, ex3):
    rc, _out, err = run_cli("analyze", ex3, "-o", "-")
    assert rc == 0 and "\r" not in err and "tests [" not in err


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_the_bar_is_drawn_on_a_terminal_only_and_cleared_at_the_end():
    assert stages_bar(io.StringIO(), "relayid x") is SILENT  # no terminal: no bar
    tty = _Tty()
    bar = stages_bar(tty, "relayid x", delay=0.0)
    import time

    for _ in range(100):  # the bar appears after its delay (a timer thread)
        if tty.getvalue():
            break
        time.sleep(0.01)
    bar.stage("segmenting")
    bar.tests(3)
    bar.test_done()
    shown = tty.getvalue()
    assert "relayid x: analysing 1/3 tests" in shown
    bar.close()
    assert tty.getvalue().endswith("\r")  # cleared: the summary follows on a clean line


def test_a_short_analysis_draws_no_bar_at_all():
    tty = _Tty()
    bar = stages_bar(tty, "relayid x")  # the default delay: a long file's
    bar.stage("segmenting")
    bar.tests(1)
    bar.test_done()
    bar.close()
    assert tty.getvalue() == ""


class _Told(Stages):
    def __init__(self) -> None:
        self.said: list[str] = []

    def stage(self, name: str) -> None:
        self.said.append(name)

    def tests(self, n: int) -> None:
        self.said.append(f"tests {n}")

    def test_done(self) -> None:
        self.said.append("done")


@pytest.mark.parametrize("jobs", [1, 2])
def test_the_analysis_tells_its_stages_and_each_test(tmp_path, jobs):
    import numpy as np

    from relayid.analyze import read_and_analyze
    from relayid.io.writers import write_csv
    from relayid.plant import Plant
    from relayid.simulate import Relay, simulate

    sim = simulate(
        Plant.fopdt(1.0, 10.0, 2.0), Relay(1.0, 0.05), duration=80, scan_time=0.05,
        pre_time=30, post_time=30,
    )  # fmt: skip
    t = np.concatenate([sim.t, sim.t + sim.t[-1] + 0.05])  # two tests, one after the other
    u, y = np.concatenate([sim.u, sim.u]), np.concatenate([sim.y, sim.y])
    write_csv(tmp_path / "two.csv", {"OP": (t, u), "PV": (t, y)})
    told = _Told()
    _rec, rep = read_and_analyze(tmp_path / "two.csv", u="OP", y="PV", jobs=jobs, stages=told)
    n = rep.n_analysed
    assert n == 2
    assert told.said[:3] == ["reading", "segmenting", f"tests {n}"]
    assert told.said.count("done") >= n


def _fopdt_ku(K: float, tau: float, D: float) -> float:
    from scipy.optimize import brentq

    wu = brentq(lambda w: math.atan(w * tau) + w * D - math.pi, 1e-6, math.pi / D)
    return math.hypot(1.0, wu * tau) / K


@pytest.fixture(scope="module")
def decimated(tmp_path_factory):
    """``e^{-2s}/(10s+1)`` under a biased relay acting at a 0.01 s scan, logged every 10th."""
    from relayid.io.writers import write_csv
    from relayid.plant import Plant
    from relayid.simulate import Relay, simulate

    sim = simulate(
        Plant.fopdt(1.0, 10.0, 2.0), Relay(1.0, 0.05), duration=150, scan_time=0.01,
        pre_time=30, record_every=10,
    )  # fmt: skip
    p = tmp_path_factory.mktemp("dec") / "dec10.csv"
    write_csv(p, {"u": (sim.t, sim.u), "y": (sim.t, sim.y)})
    return p


def test_a_coarse_log_without_scan_time_gets_the_hint_and_with_it_none(decimated):
    from relayid import analyze_file
    from relayid.analyze import SCAN_HINT_WIDTH, AnalysisOptions

    truth = _fopdt_ku(1.0, 10.0, 2.0)
    rep = analyze_file(decimated, u="u", y="y")
    t = rep.test(0)
    (hint,) = [w for w in t.warnings if w.code == "scan-time-would-help"]
    lo, hi = t.ultimate.Ku_ci95
    half = 0.5 * (hi - lo) / t.ultimate.Ku
    # measured: +-3.7 %; the hint gives it, and the interval holds the plant's Ku
    assert half > SCAN_HINT_WIDTH and lo < truth < hi
    assert f"+-{100 * half:.2g} %" in hint.message and "--scan-time" in hint.message
    assert "every 0.1 s" in hint.message
    with_scan = analyze_file(decimated, u="u", y="y", options=AnalysisOptions(scan_time=0.01))
    t2 = with_scan.test(0)
    assert not [w for w in t2.warnings if w.code == "scan-time-would-help"]
    # with the scan the switch instants are known: the exact Ku within 1e-5 (2e-6 measured)
    assert t2.ultimate.Ku == pytest.approx(truth, rel=1e-5)
    lo2, hi2 = t2.ultimate.Ku_ci95
    assert 0.5 * (hi2 - lo2) / t2.ultimate.Ku < SCAN_HINT_WIDTH / 100


def test_a_log_at_the_scan_gets_no_hint(run_cli, ex3):
    rc, out, _err = run_cli("analyze", ex3, "-o", "-", "-q")
    assert rc == 0 and "scan-time-would-help" not in out
