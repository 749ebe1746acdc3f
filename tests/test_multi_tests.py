"""Every relay test in a recording (issue 12): a long export with several tests among normal PI
operation, stored as a historian does (every 2nd scan of a 0.5 s controller), each test checked
against its own plant."""

from __future__ import annotations

import datetime as dt
import json
import math

import numpy as np
import pytest

from relayid.analyze import analyze_file
from relayid.errors import InsufficientPeriodsError, NoRelayTestError
from relayid.io.archive import store_series
from relayid.io.writers import write_parquet
from relayid.plant import Plant
from relayid.records import Recording, Signal, SourceInfo
from relayid.segment import segment
from relayid.simulate import Relay, simulate

EPOCH = dt.datetime(2026, 3, 5, 0, tzinfo=dt.timezone.utc)

# The short tests' claims (docs/method.md, docs/every-test.md), asserted at their printed
# precision on the recordings they are measured on (seed 1 of _block, deterministic):
#: 2.3 periods, the recording at the scan: Ku "0.12 %" (-0.1249 % measured 2026-12-25), Pu "0.0 %"
SHORT_KU_TOL, SHORT_PU_TOL = 0.00125, 0.0005
#: 1.6 and 1.8 periods stored every 2nd scan: Ku "within 0.07 %" (-0.042, -0.050 %), Pu "within
#: 0.02 %" (+0.021, +0.010 %)
ONE_PERIOD_KU_TOL, ONE_PERIOD_PU_TOL = 0.0012, 0.00025
#: 2.6 periods, the relay starting falling, stored every 2nd scan: "within 0.06 % / 0.01 %"
#: (+0.033 %, -0.0084 % measured 2026-12-25)
FALLING_KU_TOL, FALLING_PU_TOL = 0.0006, 0.00015


def _block(
    gain: float, seed: int, periods: float = 12.0, pi_time: float = 3600.0, bias: float = 0.25
):  # type: ignore[no-untyped-def]
    """PI operation, a relay test of ``periods`` periods on 2 e^-20s/(120s+1) scaled to ``gain``,
    PI operation again; and the plant's true ultimate point.  ``bias``: the relay's input bias
    in units of the amplitude (its sign decides whether the relay's first switch rises or falls)."""
    plant = Plant.fopdt(gain, 120.0, 20.0)
    Ku, wu = plant.ultimate()
    a = 4 * 2.0 / (math.pi * Ku)
    sim = simulate(
        plant,
        Relay(h=2.0, delta_i=bias * a),
        duration=periods * 2 * math.pi / wu,
        scan_time=0.5,
        u0=40.0,
        y0=80.0,
        pre_time=pi_time,
        post_time=pi_time,
        noise_std=0.002 * a,
        normal_pi=(0.5 / gain, 120.0),
        seed=seed,
    )
    return sim, Ku, wu


def _export(tmp_path, blocks):  # type: ignore[no-untyped-def]
    """The blocks one after the other, stored every 2nd scan, as one Parquet export."""
    ts, us, ys = [], [], []
    off = 0.0
    for sim, _Ku, _wu in blocks:
        ts.append(sim.t + off)
        us.append(sim.u)
        ys.append(sim.y)
        off = float(ts[-1][-1]) + 0.5
    t, u, y = np.concatenate(ts), np.concatenate(us), np.concatenate(ys)
    series = store_series(t, {"TIC.OP": (u, "every:2"), "TIC.PV": (y, "every:2")})
    path = tmp_path / "month.parquet"
    write_parquet(path, series, EPOCH)
    return path


@pytest.fixture(scope="module")
def fouling(tmp_path_factory):  # type: ignore[no-untyped-def]
    """Three weekly-style tests as the exchanger fouls (gain 2.0, 2.3, 2.6), and between the
    second and the third a test the operator aborted after 1.3 periods."""
    gains = (2.0, 2.3, 2.6)
    blocks = [_block(2.0, 1), _block(2.3, 2), _block(2.3, 4, periods=1.3), _block(2.6, 3)]
    path = _export(tmp_path_factory.mktemp("fouling"), blocks)
    return path, gains, blocks


@pytest.fixture(scope="module")
def fouling_report(fouling):  # type: ignore[no-untyped-def]
    return analyze_file(fouling[0], u="TIC.OP", y="TIC.PV").to_dict()


def test_every_test_of_a_long_export_is_found_and_checked_against_its_plant(
    fouling, fouling_report
):
    path, gains, blocks = fouling
    rep = fouling_report
    assert rep["tests_found"] == 4
    assert rep["tests_analysed"] == 3
    tests = rep["tests"]
    assert [t["test"] for t in tests] == [0, 1, 3]
    assert [t["phase"] for t in tests] == [0, 0, 0]
    starts = [t["window"]["start_s"] for t in tests]
    assert starts == sorted(starts)
    for t, g, (_sim, Ku, _wu) in zip(tests, gains, [blocks[0], blocks[1], blocks[3]], strict=True):
        # no claim for tests in PI operation at N/S 0.002: 5 % / 3 % are sanity bounds
        assert abs(t["estimates"]["Kp"]["value"] / g - 1) <= 0.05, (g, t["estimates"]["Kp"])
        assert abs(t["ultimate"]["Ku"] / Ku - 1) <= 0.03, (Ku, t["ultimate"])
        assert t["window"]["start_time"].startswith("2026-03-05T")
        # the baseline is the PI operation before this test, not the oscillation of the last
        lo, hi = t["relay"]["baseline_span_s"]
        assert hi <= t["window"]["start_s"] and (t is tests[0] or lo > starts[0] + 1000)
    # the aborted test is not dropped silently
    (rej,) = rep["rejected_tests"]
    assert rej["test"] == 2
    assert starts[1] < rej["start_s"] < starts[2]
    assert "switches only" in rej["reason"] or "period" in rej["reason"], rej
    assert rej["start_time"].startswith("2026-03-05T")


def test_the_tests_analysed_in_two_processes_give_the_same_report(fouling, fouling_report):
    """``jobs=2`` analyses the export's tests in a pool: the report is the one of ``jobs=1``,
    byte for byte (the same code on the same windows)."""
    rep2 = analyze_file(fouling[0], u="TIC.OP", y="TIC.PV", jobs=2).to_dict()
    assert json.dumps(rep2, sort_keys=True) == json.dumps(fouling_report, sort_keys=True)


def test_analyze_jobs_2_writes_the_report_of_jobs_1(fouling, fouling_report, run_cli, tmp_path):
    out = tmp_path / "r.json"
    rc, _o, err = run_cli(
        "analyze", fouling[0], "--u", "TIC.OP", "--y", "TIC.PV", "--jobs", 2, "-o", out
    )
    assert rc == 0, err
    assert json.loads(out.read_text())["tests"] == fouling_report["tests"]


@pytest.mark.parametrize("jobs", [0, -1, 1.5, True])
def test_jobs_must_be_a_number_of_processes(fouling, jobs):  # type: ignore[no-untyped-def]
    from relayid.errors import ConfigError

    with pytest.raises(ConfigError, match="jobs must be a number of processes"):
        analyze_file(fouling[0], u="TIC.OP", y="TIC.PV", jobs=jobs)


def test_a_single_back_and_forth_is_named_for_what_it_is():
    # u steps 0 -> 1 and back once: not "u never switches"
    t = np.arange(0.0, 100.0, 0.1)
    u = np.where((t > 30) & (t < 60), 1.0, 0.0)
    y = np.convolve(u, np.full(50, 1 / 50))[: t.size]
    rec = Recording(
        {"u": Signal(t, u, "u", kind="step"), "y": Signal(t, y, "y")}, SourceInfo("x.csv", "csv")
    )
    with pytest.raises(NoRelayTestError) as err:
        segment(rec)
    msg = str(err.value)
    assert "never changes" not in msg and "changes 2 time(s)" in msg, msg


def test_a_window_or_a_test_number_picks_one_test_and_keeps_its_number(
    fouling, fouling_report, run_cli, tmp_path
):
    path, gains, _blocks = fouling
    full = fouling_report["tests"]
    out = tmp_path / "t3.json"
    rc, _o, err = run_cli("analyze", path, "--u", "TIC.OP", "--y", "TIC.PV", "--test", 3, "-o", out)
    assert rc == 0, err
    (t,) = json.loads(out.read_text())["tests"]
    assert t["test"] == 3
    assert t["estimates"]["Kp"]["value"] == pytest.approx(full[2]["estimates"]["Kp"]["value"])
    # a window by absolute time: the test keeps the recording's number
    start = full[1]["window"]["start_time"][:16]  # minutes: just before the test's first switch
    rc, _o, err = run_cli(
        "analyze", path, "--u", "TIC.OP", "--y", "TIC.PV", "--start", start,
        "--end", full[2]["window"]["start_s"] - 600, "-o", out,
    )  # fmt: skip
    assert rc == 0, err
    rep = json.loads(out.read_text())
    assert [t["test"] for t in rep["tests"]] == [1]
    assert abs(rep["tests"][0]["estimates"]["Kp"]["value"] / gains[1] - 1) <= 0.05  # sanity bound
    assert {"step": "window", "start": start, "end": str(full[2]["window"]["start_s"] - 600),
            "test": None} in rep["processing"]  # fmt: skip


@pytest.mark.parametrize(
    ("args", "says"),
    [
        (["--test", "9"], "relay test 9 does not exist: the recording has 4 relay tests, 0 to 3"),
        (["--test", "2"], "relay test 2 was not analysed"),
        (["--start", "yesterday"], "'yesterday' is neither a number of seconds nor an ISO 8601"),
        (["--start", "5000", "--end", "100"], "is not before its end"),
        (["--start", "3000", "--end", "5000", "--test", "1"], "is outside the window"),
        (["--jobs", "0"], "jobs must be a number of processes (1, 2, ...), not 0"),
    ],
)
def test_a_window_that_holds_no_test_is_a_one_line_error(fouling, run_cli, tmp_path, args, says):
    path, _g, _b = fouling
    out = tmp_path / "r.json"
    rc, _o, err = run_cli("analyze", path, "--u", "TIC.OP", "--y", "TIC.PV", *args, "-o", out)
    assert rc != 0
    assert says in err and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_batch_writes_a_row_per_test_and_history_flags_the_change(fouling, run_cli, tmp_path):
    path, gains, _blocks = fouling
    out = tmp_path / "out"
    rc, _o, err = run_cli("batch", path, "--out", out, "--jobs", "1")
    assert rc == 0, err
    import csv

    with open(out / "summary.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["test"] for r in rows] == ["0", "1", "3"]
    assert all(r["status"] == "ok" and r["tests_found"] == "4" for r in rows)
    assert len({r["report"] for r in rows}) == 1  # one report holds the three tests
    for r, g in zip(rows, gains, strict=True):
        assert abs(float(r["Kp"]) / g - 1) <= 0.05  # sanity bound (no claim)
        assert float(r["Kp_ci95_low"]) <= float(r["Kp"]) <= float(r["Kp_ci95_high"])
        assert r["test_start"].startswith("2026-03-05T")
    rc, text, err = run_cli("history", "default", "--catalog", out)
    assert rc == 0, err
    assert "3 test(s) processed, 3 ok" in text
    assert text.count(" *") == 2  # 2.0 -> 2.3 -> 2.6: each change beyond the intervals
    assert "beyond both intervals: the process has changed" in text
    rc, js, _e = run_cli("history", "default", "--catalog", out, "--format", "json")
    doc = json.loads(js)
    assert [h["test"] for h in doc["history"]] == [0, 1, 3]
    assert doc["trend"]["since_first_significant"]
    # the true change is 30 % (2.0 -> 2.6; docs/every-test.md: +30.5 % printed): 3 points is a
    # sanity bound (the noisy PI-operation tests, no claim)
    assert doc["trend"]["Kp_since_first_pct"] == pytest.approx(30, abs=3)
    rc, csv_text, _e = run_cli("history", "default", "--catalog", out, "--format", "csv")
    assert csv_text.splitlines()[0].startswith("recorded_at,") and len(csv_text.splitlines()) == 4


def test_an_aborted_test_of_2_3_periods_gives_provisional_ku_and_pu():
    """A test stopped after 2.3 periods (the first one start-up), between stretches of PI
    operation: Ku and Pu from what it has,
    within 0.12 % / 0.0 % of the long test of the same relay (the claim of docs/method.md), said
    to be provisional, with no interval made up from one period."""
    from helpers import recording_of

    from relayid.analyze import analyze

    def run(periods: float):  # type: ignore[no-untyped-def]
        sim, _Ku, _wu = _block(2.0, 1, periods=periods, pi_time=600.0)
        return analyze(recording_of(sim)).to_dict()["tests"][0]

    long, short = run(20.0), run(2.3)
    assert long["periods"]["count"] >= 15 and short["periods"]["count"] == 1
    # other seeds (1-6 of _block): Ku -0.35 to +0.09 %, Pu 0.0 in every seed (the switches on
    # the 0.5 s scan); the claim is seed 1's
    for k, tol in (("Ku", SHORT_KU_TOL), ("Pu", SHORT_PU_TOL)):
        ref = long["estimates"][k]["value"]
        assert abs(short["estimates"][k]["value"] / ref - 1) <= tol, (k, short["estimates"][k])
        assert short["estimates"][k]["ci95"] is None  # one period: no spread to build one on
    codes = {w["code"] for w in short["warnings"]}
    assert {"not-settled", "few-periods"} <= codes
    msg = next(w["message"] for w in short["warnings"] if w["code"] == "not-settled")
    assert msg.startswith("provisional")


@pytest.mark.parametrize("periods", [1.6, 1.8])
def test_a_test_of_one_whole_period_is_analysed_not_refused(tmp_path, periods):
    """A test stopped after 1.6-1.8 periods has one whole period (rising switch to rising switch,
    after the step into the test) and was refused as "too few switches": now Ku and Pu come from
    it, provisional, within 0.12 % / 0.02 % of the long test of the same relay, stored every 2nd
    scan as a historian keeps it, and its FOPDT is recommended with the exact Ku within 2 % of
    the plant's; and 1.3 periods, no whole one, are still refused with what u did."""

    def run(p: float, name: str):  # type: ignore[no-untyped-def]
        path = _export(tmp_path / name, [_block(2.0, 1, periods=p, pi_time=600.0)])
        return analyze_file(path, u="TIC.OP", y="TIC.PV").to_dict()["tests"]

    for d in ("long", "short", "none"):
        (tmp_path / d).mkdir()
    (long,) = run(20.0, "long")
    (short,) = run(periods, "short")
    assert short["periods"]["count"] == 1 and short["periods"]["starts_on"] == "rising"
    # seed 1, the claim's (Ku -0.10 % with scipy's solver); over seeds 1-4 (old solver): Ku
    # -0.19 to -0.05 %, Pu -0.008 to +0.032 %
    for k, tol in (("Ku", ONE_PERIOD_KU_TOL), ("Pu", ONE_PERIOD_PU_TOL)):
        ref = long["estimates"][k]["value"]
        assert abs(short["estimates"][k]["value"] / ref - 1) <= tol, (k, short["estimates"][k])
        assert short["estimates"][k]["ci95"] is None
    codes = {w["code"] for w in short["warnings"]}
    assert {"not-settled", "few-periods"} <= codes
    # the model is judged on the evidence (issue 31): its replay from the step into the test
    # matches the logged period and switch instants, so it is recommended.  Measured (seeds
    # 1-4, 1.6 and 1.8 periods): Kp, tau within 1 %, D +0.9..+1.0 % (the lag of the relay's
    # unknown scan), exact Ku -0.85..-0.99 % of the plant's -> 2 %, its interval covering it
    _sim, Ku, _wu = _block(2.0, 1, periods=periods, pi_time=600.0)
    assert short["recommended"]["structure"] == "fopdt"
    assert short["replay"]["compared"] == "logged periods"
    ult = short["ultimate"]
    assert abs(ult["Ku"] / Ku - 1) <= 0.02
    assert ult["Ku_ci95"][0] < Ku < ult["Ku_ci95"][1]
    with pytest.raises(
        InsufficientPeriodsError, match="only 4 times .* less than one whole period"
    ):
        run(1.3, "none")


def test_a_short_test_that_starts_and_ends_falling_takes_its_periods_falling_to_falling(tmp_path):
    """A relay whose first switch falls, stopped after 2.6 periods, has two whole periods from
    falling switch to falling switch but one from rising to rising: both are used, the report
    says so (``starts_on``), and Ku and Pu are within 0.06 % / 0.01 % of the long test's, stored
    every 2nd scan."""

    def run(p: float, name: str):  # type: ignore[no-untyped-def]
        (tmp_path / name).mkdir()
        blk = _block(2.0, 1, periods=p, pi_time=600.0, bias=-0.25)
        return analyze_file(_export(tmp_path / name, [blk]), u="TIC.OP", y="TIC.PV").to_dict()

    long, short = run(20.0, "long")["tests"][0], run(2.6, "short")["tests"][0]
    per = short["periods"]
    assert per["count"] == 2 and per["starts_on"] == "falling", per
    downs = np.array(per["switches_down_s"])
    for a, b in per["bounds_s"]:
        assert np.min(np.abs(downs - a)) < 1e-9 and np.min(np.abs(downs - b)) < 1e-9
    assert long["periods"]["starts_on"] == "rising"
    # seed 1: Ku +0.033 %, Pu -0.008 % (seeds 1-4: -0.05 to +0.02 %, -0.009 to +0.005 %)
    for k, tol in (("Ku", FALLING_KU_TOL), ("Pu", FALLING_PU_TOL)):
        ref = long["estimates"][k]["value"]
        assert abs(short["estimates"][k]["value"] / ref - 1) <= tol, (k, short["estimates"][k])
    assert "not-settled" not in {w["code"] for w in short["warnings"]}


def test_a_loop_table_takes_a_window_and_a_test_number(tmp_path):
    # the analysis of a window and a test is the CLI test's above; here the loop table
    from relayid.config import load_config
    from relayid.errors import ConfigError

    cfg = tmp_path / "loops.toml"
    cfg.write_text(
        '[[loop]]\nname = "TIC"\nu = "TIC.OP"\ny = "TIC.PV"\n'
        'start = "2026-03-05T04:00:00Z"\nend = 30000\ntest = 3\n'
    )
    opts = load_config(cfg).loops[0].analyze_kwargs()["options"]
    assert (opts.start, opts.end, opts.test) == ("2026-03-05T04:00:00Z", 30000, 3)
    cfg.write_text('[[loop]]\nname = "TIC"\ntest = -1\n')
    with pytest.raises(ConfigError, match="test must be a test index"):
        load_config(cfg)


@pytest.mark.parametrize(
    "store_u, store_y",
    [("scan", "scan"), ("every:2", "every:2"), ("on-change", "swinging-door:0.003")],
)
def test_a_test_that_is_a_sliver_of_a_quiet_export_is_found_not_dropped_as_wild(
    tmp_path, store_u, store_y
):
    """Twelve days of quiet operation at 1 s around one relay test: the test is under 0.1 % of
    the samples, far outside the robust range of the export; it must be analysed, not screened
    out as wild samples (it once was: "no relay test found" on a month's export)."""
    n = 12 * 86400
    rng = np.random.default_rng(5)
    t = np.arange(n, dtype=float)
    u = 40.0 + 1e-3 * rng.standard_normal(n)
    y = 80.0 + 2e-3 * rng.standard_normal(n)
    sim, Ku, _wu = _block(2.0, 1, pi_time=300.0)
    keep = slice(None, None, 2)  # the block at the export's 1 s
    i0 = 6 * 86400
    k = sim.t[keep].size
    u[i0 : i0 + k], y[i0 : i0 + k] = sim.u[keep], sim.y[keep]
    series = store_series(t, {"TIC.OP": (u, store_u), "TIC.PV": (y, store_y)})
    path = tmp_path / "quiet.parquet"
    write_parquet(path, series, EPOCH)
    rep = analyze_file(path, u="TIC.OP", y="TIC.PV").to_dict()
    assert "wild-samples" not in {w["code"] for w in rep["warnings"]}
    (test,) = rep["tests"]
    # no claim for a stored month's export: 3 % / 5 % are sanity bounds
    assert abs(test["ultimate"]["Ku"] / Ku - 1) <= 0.03, (Ku, test["ultimate"])
    kp = test["estimates"]["Kp"]
    if store_y.startswith("swinging"):
        # the compressed quiet baseline leaves y0, and so Kp, loose: the interval must say so
        assert kp["ci95"][0] <= 2.0 <= kp["ci95"][1], kp
    else:
        assert abs(kp["value"] / 2.0 - 1) <= 0.05, kp


def test_a_worker_that_dies_is_a_one_line_error(fouling, monkeypatch):
    """A process of the pool killed (out of memory, a signal) is an AnalysisError naming the
    file and the way out, not a traceback."""
    import multiprocessing
    import os

    import relayid.analyze as an
    from relayid.errors import AnalysisError

    if "fork" not in multiprocessing.get_all_start_methods():
        pytest.skip("the patched analysis reaches the workers only through fork")
    real = an._analysed  # (called in the forked worker, which has this module's state)

    def dying(rt, t, prev, opts):  # type: ignore[no-untyped-def]
        if t.test_index == 1:
            os._exit(9)
        return real(rt, t, prev, opts)

    monkeypatch.setattr(an, "_analysed", dying)
    with pytest.raises(
        AnalysisError, match=r"month\.parquet: a process analysing its relay tests died"
    ):
        analyze_file(fouling[0], u="TIC.OP", y="TIC.PV", jobs=2)


def test_summary_and_history_carry_the_exact_ultimate_point(fouling, run_cli, tmp_path):
    """Beside the describing function's Ku (10-20 % low): Ku_exact, wu_exact with their
    intervals in summary.csv and in the history with its trend (issue 31), against each block's
    plant (sanity bound 3 %, as the report's own test above)."""
    import csv

    path, _gains, blocks = fouling
    out = tmp_path / "out"
    rc, _o, err = run_cli("batch", path, "--out", out, "--jobs", "1")
    assert rc == 0, err
    with open(out / "summary.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    truth = [blocks[0], blocks[1], blocks[3]]
    for r, (_sim, Ku, wu) in zip(rows, truth, strict=True):
        assert abs(float(r["Ku_exact"]) / Ku - 1) <= 0.03, (Ku, r["Ku_exact"])
        assert abs(float(r["wu_exact"]) / wu - 1) <= 0.03, (wu, r["wu_exact"])
        lo, hi = float(r["Ku_exact_ci95_low"]), float(r["Ku_exact_ci95_high"])
        assert 0 < lo <= float(r["Ku_exact"]) <= hi
        assert r["ultimate_source"] == "model"
        assert float(r["Ku"]) < float(r["Ku_exact"])  # the describing function's, beside it
    rc, js, _e = run_cli("history", "default", "--catalog", out, "--format", "json")
    doc = json.loads(js)
    for h, r in zip(doc["history"], rows, strict=True):
        assert h["Ku_exact"] == pytest.approx(float(r["Ku_exact"]), rel=1e-12)
        assert h["Ku_exact_ci95"][0] <= h["Ku_exact"] <= h["Ku_exact_ci95"][1]
    tr = doc["trend"]["Ku_exact"]
    # Ku falls as the gain rises: 2.0 -> 2.6 is -23.1 % on the plants
    true_change = 100.0 * (truth[2][1] / truth[0][1] - 1)
    assert tr["tests"] == 3 and tr["since_first_pct"] == pytest.approx(true_change, abs=3)
    rc, text, _e = run_cli("history", "default", "--catalog", out)
    assert "Ku exact" in text.splitlines()[1] and "Ku_exact " in text


def test_relayid_tests_lists_the_exports_tests_as_the_report_has_them(
    fouling, fouling_report, run_cli
):
    """``relayid tests``: the four stretches, three analysable at the report's windows, the
    aborted one with the report's reason; no estimates.  (u is logged every 2nd scan, 1 s:
    the switch instants are reconstructed, and the analysis refines them with its fit, so the
    start and the mean period are the report's to within that log interval, and 0.01 %.)"""
    rc, out, err = run_cli("tests", fouling[0], "--u", "TIC.OP", "--y", "TIC.PV", "--json")
    assert rc == 0, err
    doc = json.loads(out)
    rep = fouling_report
    assert doc["tests_found"] == 4
    assert [p["test"] for p in doc["phases"]] == [0, 1, 3]
    for p, t in zip(doc["phases"], rep["tests"], strict=True):
        assert p["switch_source"] == "reconstructed"
        assert p["start_s"] == pytest.approx(t["window"]["start_s"], abs=1.0)
        assert p["end_s"] == t["window"]["end_s"]
        ps, ts = (dt.datetime.fromisoformat(x["start_time"]) for x in (p, t["window"]))
        assert abs((ps - ts).total_seconds() - (p["start_s"] - t["window"]["start_s"])) < 1e-3
        assert p["periods"] == t["periods"]["count"]
        assert p["Pu_s"] == pytest.approx(t["estimates"]["Pu"]["value"], rel=1e-4)
    (rej,) = doc["rejected"]
    assert (rej["test"], rej["reason"]) == (2, rep["rejected_tests"][0]["reason"])
    rc, text, err = run_cli("tests", fouling[0], "--u", "TIC.OP", "--y", "TIC.PV", "--test", 3)
    assert rc == 0, err
    assert "4 relay tests found, 1 analysable" in text.splitlines()[0]


def test_compare_two_tests_of_the_export_finds_the_fouling(fouling_report, run_cli, tmp_path):
    """Tests 0 and 1 (gains 2.0 and 2.3): Kp rises by the true 15 % within the 5 % the tests
    in PI operation allow, and the change is starred, beyond both intervals."""
    p = tmp_path / "month.json"
    p.write_text(json.dumps(fouling_report))
    rc, out, err = run_cli("compare", f"{p}#0", f"{p}#1", "--json")
    assert rc == 0, err
    q = {r["name"]: r for r in json.loads(out)["quantities"]}
    assert q["Kp"]["change_pct"] == pytest.approx(15.0, abs=5.0)
    assert q["Kp"]["significant"] is True
    assert q["Ku_exact"]["change_pct"] == pytest.approx(100 * (2.0 / 2.3 - 1), abs=3.0)
