"""Issue 17, DataFrames in and out: the same simulated relay test analysed from a file
(written by relayid's own writers) and from a pandas DataFrame or numpy arrays holding the
same samples gives the same report numbers (1e-9 relative: float noise), close to the true
plant; the result frames hold the report's numbers; the batch summary and the history read
back as DataFrames."""

from __future__ import annotations

import datetime as dt
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from helpers import REPO, example3_test, rel_err

import relayid
from relayid.batch import SUMMARY_HEAD, BatchError, run_batch
from relayid.errors import ConfigError, ReaderError, SignalNotFoundError
from relayid.io import writers
from relayid.plant import Plant
from relayid.simulate import Relay, simulate

EPOCH = dt.datetime(2026, 3, 5, 8, 0, tzinfo=dt.timezone.utc)
PLANT = Plant.fopdt(1.0, 10.0, 2.0)
#: docs/python.md: a frame and a file give the same numbers "to 1e-9 relative"
SAME_NUMBERS_TOL = 1e-9
U, Y = "TIC101.OP", "TIC101.PV"
#: column names with units, as historians export them
UC, YC = "TIC101.OP [%]", "TIC101.PV [degC]"
ZONE = "Europe/Amsterdam"


@pytest.fixture(scope="module")
def sim():
    return example3_test(PLANT)


def _ns(sim):
    """The sample times as the writers put them: epoch ns + round(t * 1e9)."""
    e = (EPOCH - dt.datetime(1970, 1, 1, tzinfo=dt.timezone.utc)) // dt.timedelta(microseconds=1)
    return e * 1000 + np.round(sim.t * 1e9).astype(np.int64)


def _utc_index(sim):
    return pd.DatetimeIndex(pd.to_datetime(_ns(sim), utc=True), name="timestamp")


def _same_numbers(a, b, path="tests"):
    """Recursive comparison of two report parts: the same keys, lengths, texts (with the
    sources' names replaced) and ints; floats within 1e-9 relative (float noise)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), (path, set(a) ^ set(b))
        for k in a:
            _same_numbers(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, z) in enumerate(zip(a, b, strict=True)):
            _same_numbers(x, z, f"{path}[{i}]")
    elif isinstance(a, float) and not isinstance(b, bool):
        assert isinstance(b, (int, float)), path
        assert math.isclose(a, b, rel_tol=SAME_NUMBERS_TOL, abs_tol=1e-300), (path, a, b)
    else:
        assert a == b, (path, a, b)


def _compare(file_report, mem_report):
    """The file's report and the in-memory one agree in every number of every test entry,
    the rejected stretches, the sampling model and the warnings (path names aside)."""
    a, b = file_report.to_dict(), mem_report.to_dict()
    pa_, pb = a["source"]["path"], b["source"]["path"]

    def strip(d):
        import json

        return json.loads(json.dumps(d).replace(pa_, "<src>").replace(pb, "<src>"))

    a, b = strip(a), strip(b)
    assert a["tests"] and len(a["tests"]) == len(b["tests"])
    _same_numbers(a["tests"], b["tests"])
    _same_numbers(a["rejected_tests"], b["rejected_tests"], "rejected_tests")
    _same_numbers(a["source"]["sampling"], b["source"]["sampling"], "sampling")
    assert a["source"]["epoch"] == b["source"]["epoch"]
    assert a["source"]["samples"] == b["source"]["samples"]
    assert a["source"]["signals"] == b["source"]["signals"]
    assert a["warnings"] == b["warnings"]
    assert a["tests_found"] == b["tests_found"]


def _close_to_plant(report):
    t = report.tests[0]
    # README: the area-ratio Kp within 4e-6 at a 10 ms scan; the exact ultimate point of the
    # recommended model is the true plant's (5e-13 here: noise-free)
    assert rel_err(t["estimates"]["Kp"]["value"], PLANT.dc_gain) < 4e-6
    ku, wu = PLANT.ultimate()
    assert rel_err(t["ultimate"]["Ku"], ku) < 1e-6
    assert rel_err(t["ultimate"]["wu"], wu) < 1e-6


# ---------------------------------------------------------------------------- wide frames


@pytest.fixture(scope="module")
def wide_file(sim, tmp_path_factory):
    p = tmp_path_factory.mktemp("frames") / "wide.csv"
    writers.write_csv(p, {UC: (sim.t, sim.u), YC: (sim.t, sim.y)}, EPOCH)
    return p


@pytest.fixture(scope="module")
def wide_file_report(wide_file):
    return relayid.analyze_file(wide_file, u=U, y=Y)


@pytest.fixture(scope="module")
def wide_frame_report(sim):
    df = pd.DataFrame({UC: sim.u, YC: sim.y}, index=_utc_index(sim))
    return relayid.analyze_frame(df, u=U, y=Y)


def test_wide_frame_with_a_utc_index_is_the_csv_file(wide_file_report, wide_frame_report):
    _compare(wide_file_report, wide_frame_report)
    _close_to_plant(wide_frame_report)
    src = wide_frame_report.source
    assert src["format"] == "dataframe" and src["path"] == "<DataFrame>"
    assert len(src["sha256"]) == 64 and src["details"]["index"] == "DatetimeIndex"


def test_wide_frame_in_another_zone_and_a_time_column(sim, wide_file_report):
    """The same instants in Amsterdam time, then as a time column named by ``time=``."""
    idx = _utc_index(sim).tz_convert(ZONE)
    df = pd.DataFrame({UC: sim.u, YC: sim.y}, index=idx)
    _compare(wide_file_report, relayid.analyze_frame(df, u=U, y=Y))
    df2 = df.reset_index(names="when")
    rep = relayid.analyze_frame(df2, u=U, y=Y, time="when")
    _compare(wide_file_report, rep)
    assert rep.source["details"]["time_column"] == "when"


@pytest.fixture(scope="module")
def naive_file(sim, tmp_path_factory):
    """Naive local wall-clock times (Parquet ``timestamp[ns]``, no zone)."""
    p = tmp_path_factory.mktemp("frames") / "naive.parquet"
    series = {U: (sim.t, sim.u), Y: (sim.t, sim.y)}
    writers.write_parquet(p, series, EPOCH, time_style="naive", timezone=ZONE)
    return p


def test_wide_frame_with_a_naive_index_is_the_parquet_file(sim, naive_file):
    local = _utc_index(sim).tz_convert(ZONE).tz_localize(None)
    df = pd.DataFrame({U: sim.u, Y: sim.y}, index=local)
    # with the zone: the wall clock localised; the same epoch as the tz-aware file
    a = relayid.analyze_file(naive_file, u=U, y=Y, read_options=relayid.ReadOptions(timezone=ZONE))
    b = relayid.analyze_frame(df, u=U, y=Y, timezone=ZONE)
    _compare(a, b)
    _close_to_plant(b)
    assert b.source["epoch"] == EPOCH.isoformat()
    # without: read as UTC, and warned, the same way
    a = relayid.analyze_file(naive_file, u=U, y=Y)
    b = relayid.analyze_frame(df, u=U, y=Y)
    _compare(a, b)
    codes = list(b.warnings_frame()["code"])
    assert "timezone-assumed-utc" in codes
    assert b.source["epoch"] == (EPOCH + dt.timedelta(hours=1)).isoformat()


def test_signals_on_their_own_timestamps_as_nan_gaps(sim, tmp_path):
    """u logged on change, y every scan: the CSV writer puts them on the union of their times
    with empty cells; pandas joins the two series with NaN.  NaN in a wide frame is no sample
    (as an empty cell), not a bad one."""
    ch = np.r_[0, np.flatnonzero(np.diff(sim.u)) + 1]
    p = tmp_path / "on_change.csv"
    writers.write_csv(p, {U: (sim.t[ch], sim.u[ch]), Y: (sim.t, sim.y)}, EPOCH)
    ns = _ns(sim)
    su = pd.Series(sim.u[ch], index=pd.to_datetime(ns[ch], utc=True), name=U)
    sy = pd.Series(sim.y, index=pd.to_datetime(ns, utc=True), name=Y)
    df = pd.concat([su, sy], axis=1, sort=True)
    assert df[U].isna().sum() == sim.t.size - ch.size
    a, b = relayid.analyze_file(p, u=U, y=Y), relayid.analyze_frame(df, u=U, y=Y)
    _compare(a, b)
    assert b.source["samples"] == {"u": ch.size, "y": sim.t.size} and not b.warnings


def test_historian_states_among_the_numbers(sim, tmp_path):
    """An object column of floats and texts (``Bad Input``), as a historian API returns it,
    is read as the CSV's text column: the states are dropped and counted by name."""
    bad = {i: "Bad Input" for i in _bad(sim)}
    p = tmp_path / "states.csv"
    writers.write_csv(p, {U: (sim.t, sim.u), Y: (sim.t, sim.y)}, EPOCH, bad={Y: bad})
    y = sim.y.astype(object)
    y[list(bad)] = "Bad Input"
    df = pd.DataFrame({U: sim.u, Y: y}, index=_utc_index(sim))
    a, b = relayid.analyze_file(p, u=U, y=Y), relayid.analyze_frame(df, u=U, y=Y)
    _compare(a, b)
    msg = b.warnings_frame().set_index("code").loc["bad-values-dropped", "message"]
    assert "dropped 20 of 13000 samples (Bad Input 20)" in msg


# ---------------------------------------------------------------------------- long frames


def _bad(sim, n=20, seed=5):
    """Samples of y to flag bad (quality) or replace by a historian's digital state."""
    rng = np.random.default_rng(seed)
    idx = rng.choice(np.arange(10, sim.t.size - 10), n, replace=False)
    return {int(i): ("quality" if k % 2 else "Bad Input") for k, i in enumerate(idx)}


def test_long_frame_from_a_parquet_export_with_quality(sim, tmp_path):
    """A long export with a quality column and bad samples, read back by pandas (tag as a
    categorical, values as text where the historian wrote a state): the file's numbers."""
    p = tmp_path / "long.parquet"
    series = {U: (sim.t, sim.u), Y: (sim.t, sim.y)}
    writers.write_parquet(p, series, EPOCH, layout="long", quality="text", bad={Y: _bad(sim)})
    df = pd.read_parquet(p)
    assert list(df.columns) == ["tag", "timestamp", "value", "quality"]
    assert isinstance(df["tag"].dtype, pd.CategoricalDtype)
    a = relayid.analyze_file(p, u=U, y=Y)
    b = relayid.analyze_frame(df, u=U, y=Y)
    _compare(a, b)
    _close_to_plant(b)
    w = b.warnings_frame()
    bad = w[w["code"] == "bad-values-dropped"]
    assert len(bad) == 1 and "dropped 20 of 13000" in bad["message"].iloc[0]
    assert b.source["details"]["layout"] == "long"
    assert b.source["samples"] == {"u": 13000, "y": 12980}


def test_long_frame_built_by_hand_is_the_long_csv(sim, tmp_path):
    """Rows of tag, time (tz-aware), value (float), quality (Good/Bad) made in pandas."""
    bad = {i: "quality" for i in _bad(sim)}
    p = tmp_path / "long.csv"
    series = {U: (sim.t, sim.u), Y: (sim.t, sim.y)}
    writers.write_csv(p, series, EPOCH, layout="long", quality="text", bad={Y: bad})
    n = sim.t.size
    q = np.array(["Good"] * n, dtype=object)
    q[list(bad)] = "Bad"
    times = pd.to_datetime(_ns(sim), utc=True)
    df = pd.DataFrame(
        {
            "tag": [U] * n + [Y] * n,
            "time": np.concatenate([times, times]),
            "value": np.concatenate([sim.u, sim.y]),
            "quality": np.concatenate([np.array(["Good"] * n, dtype=object), q]),
        }
    )
    _compare(relayid.analyze_file(p, u=U, y=Y), relayid.analyze_frame(df, u=U, y=Y))


# ---------------------------------------------------------------------------- arrays


def test_arrays_in_seconds_are_the_csv_in_seconds(sim, tmp_path):
    p = tmp_path / "seconds.csv"
    writers.write_csv(p, {"u": (sim.t, sim.u), "y": (sim.t, sim.y)})
    a = relayid.analyze_file(p, u="u", y="y")
    b = relayid.analyze_arrays(sim.t, sim.u, sim.y)
    _compare(a, b)
    _close_to_plant(b)
    assert b.source["epoch"] is None and b.source["format"] == "arrays"
    # names and units, and a recording alone
    rec = relayid.recording_from_arrays(
        sim.t, sim.u, sim.y, names={"u": U, "y": Y}, units={"u": "%", "y": "degC"}
    )
    assert (rec.u.name, rec.u.unit, rec.y.unit) == (U, "%", "degC")
    np.testing.assert_array_equal(rec.y.values, sim.y)


def test_datetime64_arrays_are_the_naive_parquet(sim, tmp_path):
    p = tmp_path / "naive_utc.parquet"
    writers.write_parquet(p, {"u": (sim.t, sim.u), "y": (sim.t, sim.y)}, EPOCH, time_style="naive")
    t64 = _ns(sim).astype("datetime64[ns]")
    a = relayid.analyze_file(p, u="u", y="y")
    b = relayid.analyze_arrays(t64, sim.u, sim.y)
    _compare(a, b)
    assert b.source["epoch"] == EPOCH.isoformat()


def test_recording_from_frame_reads_only(sim):
    df = pd.DataFrame({UC: sim.u, YC: sim.y}, index=_utc_index(sim))
    rec = relayid.recording_from_frame(df, u=U, y=Y)
    assert rec.epoch == EPOCH and (rec.u.unit, rec.y.unit) == ("%", "degC")
    np.testing.assert_array_equal(rec.y.values, sim.y)
    np.testing.assert_allclose(rec.u.t, sim.t, rtol=0, atol=1e-9)
    numbered = pd.DataFrame({0: sim.u, 1: sim.y}, index=_utc_index(sim))  # names as text
    by_number = relayid.recording_from_frame(numbered, u=0, y=1)
    assert (by_number.u.name, by_number.y.name) == ("0", "1")
    np.testing.assert_array_equal(by_number.y.values, sim.y)
    same = relayid.recording_from_frame(df, u=U, y=Y, timezone=ZONE)  # (ignored: tz-aware)
    assert same.source == rec.source and same.epoch == rec.epoch
    for role in ("u", "y"):
        np.testing.assert_array_equal(same.signals[role].t, rec.signals[role].t)


def test_analysis_options_pass_through(sim):
    df = pd.DataFrame({U: sim.u, Y: sim.y}, index=_utc_index(sim))
    rep = relayid.analyze_frame(df, u=U, y=Y, start=5.0, end=90.0, u_min=0.0, u_max=100.0)
    win = rep.tests[0]["window"]
    assert win["start_s"] >= 5.0 and win["end_s"] <= 90.0
    step = next(p for p in rep.processing if p["step"] == "window")
    assert (step["start"], step["end"]) == (5.0, 90.0)
    opts = relayid.AnalysisOptions(start=5.0, end=90.0)
    again = relayid.analyze_frame(df, u=U, y=Y, options=opts, u_min=0.0, u_max=100.0)
    _same_numbers(rep.to_dict()["tests"], again.to_dict()["tests"])


# ---------------------------------------------------------------------------- bad input


def test_bad_frames_raise_relayid_errors(sim):
    df = pd.DataFrame({U: sim.u, Y: sim.y}, index=_utc_index(sim))
    with pytest.raises(ReaderError, match="expected a pandas DataFrame, got dict"):
        relayid.analyze_frame({U: sim.u}, u=U, y=Y)
    with pytest.raises(SignalNotFoundError, match=r"no signal 'TIC102.PV' .* TIC101.OP"):
        relayid.analyze_frame(df, u=U, y="TIC102.PV")
    with pytest.raises(ReaderError, match="no time column .* DatetimeIndex"):
        relayid.analyze_frame(df.reset_index(drop=True), u=U, y=Y)
    with pytest.raises(ReaderError, match="no column or index 'clock' for time="):
        relayid.analyze_frame(df, u=U, y=Y, time="clock")
    with pytest.raises(ConfigError, match="unknown option.*timezon\\b"):
        relayid.analyze_frame(df, u=U, y=Y, timezon="UTC")
    with pytest.raises(ConfigError, match="u_min"):
        relayid.analyze_frame(df, u=U, y=Y, u_min=10.0, u_max=5.0)
    empty = df.iloc[:0]
    with pytest.raises(ReaderError, match="no rows"):
        relayid.analyze_frame(empty, u=U, y=Y)
    nan = df.assign(**{Y: np.nan})
    with pytest.raises(ReaderError, match="y 'TIC101.PV' has no valid sample"):
        relayid.analyze_frame(nan, u=U, y=Y)
    long = pd.DataFrame({"tag": [U, Y], "time": [0.0, 0.0], "value": [1.0, 2.0]})
    with pytest.raises(SignalNotFoundError, match="no signal 'TIC101.SP'"):
        relayid.analyze_frame(long, u=U, y=Y, sp="TIC101.SP")
    dicts = df.assign(**{U: [{"OP": 1.0}] * len(df)})
    with pytest.raises(ReaderError, match="the values of 'TIC101.OP' have type struct"):
        relayid.analyze_frame(dicts, u=U, y=Y)
    cols = pd.MultiIndex.from_tuples([("a", U), ("a", Y)])
    with pytest.raises(ReaderError, match="MultiIndex"):
        relayid.analyze_frame(pd.DataFrame(np.zeros((3, 2)), columns=cols))


def test_bad_arrays_raise_relayid_errors(sim):
    with pytest.raises(ReaderError, match="y has 99 values and t 13000"):
        relayid.analyze_arrays(sim.t, sim.u, sim.y[:99])
    with pytest.raises(ReaderError, match="u must be a 1-D array"):
        relayid.analyze_arrays(sim.t, np.c_[sim.u, sim.u], sim.y)
    with pytest.raises(ReaderError, match="u holds values that are not numbers"):
        relayid.analyze_arrays(sim.t[:2], ["a", "b"], [1.0, 2.0])
    with pytest.raises(ReaderError, match="t must hold seconds"):
        relayid.analyze_arrays(np.array(["x", "y"]), [1.0, 2.0], [1.0, 2.0])
    with pytest.raises(ReaderError, match="t must be a 1-D array of times"):
        relayid.analyze_arrays([], [], [])
    with pytest.raises(ReaderError, match="u holds complex numbers"):
        relayid.analyze_arrays(sim.t, sim.u + 1j, sim.y)


def test_times_as_python_datetimes_and_pandas_series(sim):
    """t as Python datetimes (naive: UTC assumed; aware: absolute) or a pandas Series of
    tz-aware times is read as the same times as datetime64 / a DatetimeIndex."""
    n = 500
    ns = _ns(sim)[:n]
    ref = relayid.recording_from_arrays(ns.astype("datetime64[ns]"), sim.u[:n], sim.y[:n])
    aware = pd.to_datetime(ns, utc=True)
    for t in (list(aware.tz_localize(None).to_pydatetime()), list(aware.to_pydatetime())):
        rec = relayid.recording_from_arrays(t, sim.u[:n], sim.y[:n])
        assert rec.epoch == ref.epoch == EPOCH
        np.testing.assert_array_equal(rec.u.t, ref.u.t)
    rec = relayid.recording_from_arrays(pd.Series(aware.tz_convert(ZONE)), sim.u[:n], sim.y[:n])
    assert rec.epoch == EPOCH and not rec.warnings
    np.testing.assert_array_equal(rec.y.t, ref.y.t)


# ---------------------------------------------------------------------------- frames out


def test_result_frames_hold_the_reports_numbers(wide_frame_report):
    rep = wide_frame_report
    t = rep.tests[0]
    est = rep.estimates_frame()
    assert list(est.columns) == [
        "test",
        "phase",
        "estimate",
        "value",
        "ci95_low",
        "ci95_high",
        "stderr",
        "unit",
        "method",
        "n_periods",
    ]
    assert list(est["estimate"]) == [*t["estimates"], "Ku_exact", "wu_exact"]
    kp = est.set_index("estimate").loc["Kp"]
    e = t["estimates"]["Kp"]
    assert kp["value"] == e["value"] and kp["stderr"] == e["stderr"]
    assert (kp["ci95_low"], kp["ci95_high"]) == tuple(e["ci95"])
    assert kp["n_periods"] == e["n_periods"] and kp["method"] == e["method"]
    units = dict(zip(est["estimate"], est["unit"], strict=True))
    assert (units["Kp"], units["Ku"], units["Ku_exact"]) == ("degC/%", "%/degC", "%/degC")
    assert (units["wu"], units["wu_exact"], units["Pu"], units["a"]) == ("rad/s",) * 2 + (
        "s",
        "degC",
    )
    assert est.set_index("estimate").loc["Ku_exact", "value"] == t["ultimate"]["Ku"]

    per = rep.periods_frame()
    assert per["used"].sum() == t["periods"]["count"] == len(t["per_period"])
    assert (~per["used"]).sum() == len(t["periods"]["rejected"])
    assert per["start_s"].is_monotonic_increasing
    assert {"index", "start_s", "end_s", "Pu", "wu", "a", "Ku", "Kp", "reason"} <= set(per)
    used = per[per["used"]]
    assert list(used["Pu"]) == [p["Pu"] for p in t["per_period"]]

    conv = rep.convergence_frame()
    assert len(conv) == len(t["convergence"]) and list(conv["periods"])[0] == 1
    last = t["convergence"][-1]
    assert conv["Kp_ci95_high"].iloc[-1] == last["Kp_ci95"][1]
    assert conv["Ku"].iloc[-1] == last["Ku"]


def test_models_tuning_warnings_and_summary_frames(wide_frame_report):
    rep = wide_frame_report
    t = rep.tests[0]
    mf = rep.models_frame()
    assert len(mf) == sum(len(m["params"]) for m in t["models"])
    wide = mf.pivot_table(index=["structure", "method"], columns="param", values="value")
    assert len(wide) == len(t["models"])
    best = mf[mf["recommended"]]
    rec = t["recommended"]
    assert set(best["structure"]) == {rec["structure"]} and set(best["method"]) == {rec["method"]}
    assert dict(zip(best["param"], best["value"], strict=True)) == rec["params"]
    assert dict(zip(best["param"], best["unit"], strict=True)) == {
        "Kp": "degC/%",
        "tau": "s",
        "D": "s",
    }

    tun = rep.tuning_frame()
    assert len(tun) == len(t["tuning"]["settings"])
    assert list(tun["Kc"]) == [s["Kc"] for s in t["tuning"]["settings"]]
    assert set(tun["model_structure"]) == {t["tuning"]["model"]["structure"]}

    assert len(rep.warnings_frame()) == len(rep.warnings) + len(t["warnings"])

    row = rep.to_frame()
    assert len(row) == 1 and list(row.columns[: len(SUMMARY_HEAD)]) == list(SUMMARY_HEAD)
    r = row.iloc[0]
    assert (r["input"], r["status"], r["format"]) == ("<DataFrame>", "ok", "dataframe")
    assert r["Kp"] == t["estimates"]["Kp"]["value"] and r["model"] == rec["structure"]
    assert r["model_tau"] == rec["params"]["tau"] and r["sha256"] == rep.source["sha256"]


def test_per_test_views_and_html(wide_frame_report):
    rep = wide_frame_report
    one = rep.test(0)
    pd.testing.assert_frame_equal(one.estimates_frame(), rep.estimates_frame(0))
    pd.testing.assert_frame_equal(one.models_frame(), rep.models_frame())
    assert one.entry is rep.tests[0]
    with pytest.raises(IndexError):
        rep.test(1)
    with pytest.raises(IndexError, match="has 1 test entry"):
        rep.periods_frame(3)
    page = rep._repr_html_()
    kp = rep.tests[0]["estimates"]["Kp"]["value"]
    assert page.startswith("<div class='relayid-report'>") and "<table>" in page
    assert f"{kp:.5g}" in page and "Ku exact" in page and "recommended: fopdt" in page
    assert "&lt;DataFrame&gt;" in page  # escaped
    assert one._repr_html_().count("<table>") == 1


# ---------------------------------------------------------------------------- batch output


@pytest.fixture(scope="module")
def batch_out(tmp_path_factory):
    """``relayid batch`` on two sample logs (one loop, two formats) with their config."""
    root = tmp_path_factory.mktemp("batch")
    logs = root / "logs"
    logs.mkdir()
    for name in ("ex3_fopdt.csv", "ex3_fopdt.parquet"):
        shutil.copy(REPO / "sample_logs" / name, logs / name)
    out = root / "out"
    result = run_batch(
        [logs], out, config=REPO / "sample_logs" / "loops.toml", jobs=1, progress="quiet"
    )
    assert result.ok == 2 and result.failed == 0
    return out, result


def test_read_summary_of_a_real_batch(batch_out):
    out, result = batch_out
    df = relayid.read_summary(out)
    header = (Path(out) / "summary.csv").read_text().splitlines()[0].split(",")
    assert list(df.columns) == header and len(df) == len(result.rows) == 2
    assert df["Kp"].dtype == np.float64 and df["periods"].dtype == np.int64
    assert list(df["Kp"]) == [r["Kp"] for r in result.rows]
    assert list(df["loop"]) == ["ex3_fopdt"] * 2
    from_csv = relayid.read_summary(Path(out) / "summary.csv")
    assert list(from_csv.columns) == header
    np.testing.assert_array_equal(from_csv["Kp"].to_numpy(), df["Kp"].to_numpy())
    # the summary row of one input is the report's own to_frame()
    csv_row = df[df["input"].str.endswith("ex3_fopdt.csv")].iloc[0]
    rep = relayid.analyze_file(REPO / "sample_logs" / "ex3_fopdt.csv", u=U, y=Y, sp="TIC101.SP")
    mine = rep.to_frame(loop="ex3_fopdt").iloc[0]
    for c in ("test", "status", "format", "tests", "periods", "Kp", "Ku", "wu", "Pu", "model"):
        assert mine[c] == csv_row[c], c
    assert mine["model_tau"] == csv_row["model_tau"] and mine["sha256"] == csv_row["sha256"]


def test_history_frame_of_a_real_batch(batch_out):
    out, result = batch_out
    h = relayid.history_frame(out, "ex3_fopdt")
    assert len(h) == 2 and set(h["status"]) == {"ok"}
    assert str(h["recorded_at"].dtype).startswith("datetime64") and h["recorded_at"].dt.tz
    assert {"Kp_ci95_low", "Kp_ci95_high", "Kp_change_pct"} <= set(h.columns)
    assert sorted(h["Kp"]) == sorted(r["Kp"] for r in result.rows)
    assert (h["Kp_ci95_low"] < h["Kp"]).all() and (h["Kp"] < h["Kp_ci95_high"]).all()
    h2 = relayid.history_frame(Path(out) / "catalog.sqlite", "ex3_fopdt")
    pd.testing.assert_frame_equal(h, h2)


def test_batch_output_errors(batch_out, tmp_path):
    out, _ = batch_out
    with pytest.raises(ReaderError, match="no summary.parquet or summary.csv"):
        relayid.read_summary(tmp_path)
    with pytest.raises(BatchError, match="no loop 'TIC999' in the catalog.*ex3_fopdt"):
        relayid.history_frame(out, "TIC999")


def test_frames_of_a_two_phase_test():
    """The two-step procedure (an ideal relay, then a biased one): two entries of the same
    test, phases 0 and 1, in every frame; one summary row for the one test."""
    from relayid.simulate import Phase

    sim = simulate(
        PLANT,
        [Phase(Relay(1.0, 0.0), 60), Phase(Relay(1.0, 0.05), 80)],
        scan_time=0.01,
        u0=50.0,
        y0=20.0,
        pre_time=20.0,
        post_time=10.0,
    )
    rep = relayid.analyze_arrays(sim.t, sim.u, sim.y)
    assert [(t["test"], t["phase"]) for t in rep.tests] == [(0, 0), (0, 1)]
    for frame in (rep.estimates_frame(), rep.periods_frame(), rep.models_frame()):
        assert sorted(set(frame["phase"])) == [0, 1] and set(frame["test"]) == {0}
    per = rep.periods_frame()
    for i, t in enumerate(rep.tests):
        assert per[(per["phase"] == i) & per["used"]].shape[0] == t["periods"]["count"]
        assert rep.estimates_frame(i)["phase"].eq(i).all()
        best = rep.recommended_model(i)
        assert best is not None and best.phase == i and best.structure == "fopdt"
    assert len(rep.to_frame()) == 1
    assert rep._repr_html_().count("<table>") == 2
