"""Times shown in their zone (issue 34): the terminal summary, ``tests``, ``compare``,
``history``, the page and the figure's labels carry the zone of the times (``--timezone``, else
the file's, else UTC said as such); ``--start``/``--end`` without a zone are in that zone; an
error about the window names the recording's span; an unknown ``--timezone`` is one line."""

from __future__ import annotations

import datetime as dt
import json

import pytest

from relayid._zones import local_text, parse_local, span_text, zone_name, zone_of
from relayid.io.writers import write_csv
from relayid.plant import Plant
from relayid.simulate import Relay, simulate

UTC = dt.timezone.utc
#: 00:58 UTC on the day Amsterdam's clocks go forward (01:00 UTC: 02:00 CET -> 03:00 CEST)
EPOCH_DST = dt.datetime(2026, 3, 29, 0, 58, tzinfo=UTC)
AMS = "Europe/Amsterdam"


@pytest.fixture(scope="module")
def sim():
    """Example 3 at a 50 ms scan: 30 s steady, 150 s of relay test, 30 s after (210 s)."""
    return simulate(
        Plant.fopdt(1.0, 10.0, 2.0),
        Relay(1.0, 0.05),
        duration=150.0,
        scan_time=0.05,
        u0=50.0,
        y0=20.0,
        pre_time=30.0,
        post_time=30.0,
    )


@pytest.fixture(scope="module")
def across_dst(tmp_path_factory, sim):
    """Naive Amsterdam wall-clock times across the change: 01:58 CET to 03:01:30 CEST."""
    p = tmp_path_factory.mktemp("dst") / "ams.csv"
    write_csv(p, sim.series(), EPOCH_DST, time_style="local", timezone=AMS)
    return p


# -- the helpers ---------------------------------------------------------------------------------


def test_local_text_carries_the_zone_and_follows_dst():
    assert local_text("2026-03-29T00:59:00+00:00", AMS) == "2026-03-29 01:59:00 +01:00"
    assert local_text("2026-03-29T01:00:00+00:00", AMS) == "2026-03-29 03:00:00 +02:00"
    assert local_text("2026-03-29T01:00:00+00:00", None) == "2026-03-29 01:00:00 UTC"
    assert local_text("2026-03-29T01:00:00Z", "+05:30") == "2026-03-29 06:30:00 +05:30"
    # the autumn change: the same wall clock twice, told apart by the offset
    a = local_text("2026-10-25T00:30:00+00:00", AMS)
    b = local_text("2026-10-25T01:30:00+00:00", AMS)
    assert (a, b) == ("2026-10-25 02:30:00 +02:00", "2026-10-25 02:30:00 +01:00")
    assert local_text(None, AMS) is None


def test_parse_local_reads_a_naive_time_in_the_zone():
    assert parse_local("2026-03-29 03:00", AMS) == dt.datetime(2026, 3, 29, 1, 0, tzinfo=UTC)
    assert parse_local("2026-03-29 01:59", AMS) == dt.datetime(2026, 3, 29, 0, 59, tzinfo=UTC)
    assert parse_local("2026-03-29 03:00", None) == dt.datetime(2026, 3, 29, 3, 0, tzinfo=UTC)
    # a time with its own offset or Z (or "UTC", as relayid prints it) keeps it
    assert parse_local("2026-03-29T03:00+01:00", AMS) == dt.datetime(2026, 3, 29, 2, tzinfo=UTC)
    assert parse_local("2026-03-29 03:00:00 UTC", AMS) == dt.datetime(2026, 3, 29, 3, tzinfo=UTC)
    # the repeated autumn hour: the first pass (summer time), as zoneinfo's fold=0
    assert parse_local("2026-10-25 02:30", AMS) == dt.datetime(2026, 10, 25, 0, 30, tzinfo=UTC)


def test_zone_names_and_unknown_zones():
    assert zone_name(None) == zone_name("UTC") == zone_name("+00:00") == "UTC"
    assert zone_name(AMS) == AMS and zone_name("+01:00") == "+01:00"
    assert zone_of("-0500").utcoffset(None) == dt.timedelta(hours=-5)
    for bad in ("Mars/Olympus", "+25:00", "", "../etc/passwd"):
        with pytest.raises(ValueError, match="unknown time zone"):
            zone_of(bad)
    assert span_text(None, None, AMS, 0.0, 9.5) == "the recording runs 0-9.5 s"


# -- analyze, tests, compare across the DST change ----------------------------------------------


def test_summary_times_are_in_the_timezone_across_the_dst_change(run_cli, across_dst, tmp_path):
    out = tmp_path / "r.json"
    rc, _, err = run_cli("analyze", across_dst, "--timezone", AMS, "-o", out)
    assert rc == 0, err
    # the test: 30-180 s after 01:58 CET, i.e. 01:58:30 CET to 03:01:00 CEST
    assert "(2026-03-29 01:58:30 +01:00 to 2026-03-29 03:01:00 +02:00)" in err
    doc = json.loads(out.read_text())
    assert doc["source"]["timezone"] == AMS
    assert doc["source"]["epoch"] == "2026-03-29T00:58:00+00:00"  # the report keeps UTC
    [t] = doc["tests"]
    assert t["window"]["start_time"] == "2026-03-29T00:58:30+00:00"
    rc, got, err = run_cli("tests", across_dst, "--timezone", AMS)
    assert rc == 0, err
    assert "2026-03-29 01:58:30 +01:00" in got
    # compare: each side in its report's zone (B read without --timezone: UTC, said as such)
    other = tmp_path / "utc.json"
    assert run_cli("analyze", across_dst, "-o", other, "-q")[0] == 0
    rc, got, err = run_cli("compare", out, other)
    assert rc == 0, err
    a, b = got.splitlines()[:2]
    assert a.endswith("2026-03-29 01:58:30 +01:00") and b.endswith("2026-03-29 01:58:30 UTC")


def test_a_naive_start_is_in_the_timezone(run_cli, across_dst, tmp_path):
    """03:00 CEST is 01:00 UTC, 120 s after the epoch; read as UTC it fell after the data."""
    out = tmp_path / "r.json"
    rc, _, err = run_cli(
        "analyze", across_dst, "--timezone", AMS, "--start", "2026-03-29 03:00", "-o", out
    )
    assert rc == 0, err
    [t] = json.loads(out.read_text())["tests"]
    # the test now starts at the first whole period after 120 s (periods of 7.37 s)
    assert 120.0 <= t["window"]["start_s"] < 120.0 + 2 * 7.37
    assert t["window"]["end_s"] == pytest.approx(180.0, abs=7.37)


def test_a_window_past_the_data_names_the_recordings_span(run_cli, across_dst):
    rc, out, err = run_cli("analyze", across_dst, "--timezone", AMS, "--start", "2026-03-29 04:00")
    assert rc == 1 and out == ""
    [line] = err.splitlines()
    assert "ams.csv: the window 3720.0-inf s (2026-03-29 04:00:00 +02:00 to the end)" in line
    assert "holds 0 samples of u" in line
    assert line.endswith(
        "the recording runs from 2026-03-29 01:58:00 +01:00 to 2026-03-29 03:01:29 +02:00 "
        "(0-209.95 s)"
    )


def test_an_inverted_window_names_both_ends_and_the_span(run_cli, across_dst):
    rc, _, err = run_cli("analyze", across_dst, "--start", "100", "--end", "50")
    assert rc == 2
    [line] = err.splitlines()
    # without --timezone the naive times are UTC, said as such (and warned)
    assert "(100 s, 2026-03-29 01:59:40 UTC) is not before its end (50 s, " in line
    assert "the recording runs from 2026-03-29 01:58:00 UTC" in line


# -- the file's own zone; an unknown --timezone ------------------------------------------------


@pytest.fixture(scope="module")
def with_offsets(tmp_path_factory, sim):
    """ISO 8601 times with the +05:30 offset of Asia/Kolkata (no DST)."""
    p = tmp_path_factory.mktemp("off") / "kolkata.csv"
    write_csv(p, sim.series(), EPOCH_DST, time_style="iso-offset", timezone="Asia/Kolkata")
    return p


def test_times_with_an_offset_are_shown_in_it_and_a_naive_start_too(
    run_cli, with_offsets, tmp_path
):
    assert "+0530" in with_offsets.read_text().splitlines()[1]
    out = tmp_path / "r.json"
    rc, _, err = run_cli("analyze", with_offsets, "--start", "2026-03-29 06:30", "-o", out)
    assert rc == 0, err
    doc = json.loads(out.read_text())
    assert doc["source"]["timezone"] == "+05:30"
    # 06:30 at +05:30 is 01:00 UTC: 120 s after the epoch
    assert 120.0 <= doc["tests"][0]["window"]["start_s"] < 120.0 + 2 * 7.37
    assert "+05:30 to 2026-03-29 " in err
    # --timezone shows them in another zone
    rc, _, err = run_cli("analyze", with_offsets, "--timezone", AMS, "-o", out)
    assert rc == 0 and "(2026-03-29 01:58:30 +01:00 to 2026-03-29 03:01:00 +02:00)" in err


@pytest.mark.parametrize("command", ["analyze", "signals", "tests"])
def test_an_unknown_timezone_is_refused_also_when_the_times_carry_a_zone(
    run_cli, with_offsets, command
):
    rc, out, err = run_cli(command, with_offsets, "--timezone", "Europe/Amstredam")
    assert rc == 2 and out == ""
    [line] = err.splitlines()
    assert line.startswith("relayid: error: ") and "kolkata.csv: unknown time zone" in line
    assert "'Europe/Amstredam'" in line


def test_utc_is_said_as_such(run_cli, tmp_path, sim):
    p = tmp_path / "z.csv"
    write_csv(p, sim.series(), EPOCH_DST, time_style="iso")
    rc, _, err = run_cli("analyze", p, "-o", tmp_path / "r.json")
    assert rc == 0 and "(2026-03-29 00:58:30 UTC to 2026-03-29 01:01:00 UTC)" in err


# -- the page, the figure's axis, history ------------------------------------------------------


def test_the_page_shows_local_times(across_dst, tmp_path):
    from relayid.analyze import read_and_analyze
    from relayid.html import write_page
    from relayid.io import ReadOptions

    rec, report = read_and_analyze(across_dst, read_options=ReadOptions(timezone=AMS))
    page = tmp_path / "p.html"
    write_page(report, page, recording=None)
    text = page.read_text()
    assert "2026-03-29 01:58:00 +01:00" in text  # time zero
    assert "2026-03-29 01:58:30 +01:00 to 2026-03-29 03:01:00 +02:00" in text
    assert "2026-03-29T00:58" not in text.split("<script")[0].replace('"epoch"', "")
    assert rec.zone == AMS


def test_the_figures_time_axis_names_its_start_in_the_zone(across_dst):
    from relayid.io import read
    from relayid.plot import _time_label

    rec = read(across_dst, timezone=AMS)
    assert _time_label(rec) == "time [s] after 2026-03-29 01:58:00 +01:00"


def test_history_shows_each_tests_time_in_its_reports_zone():
    from relayid.batch.history import format_history

    row = {
        "recorded_at": "2026-03-29T01:00:30+00:00",
        "processed_at": "2026-12-25T06:00:00.000001+00:00",
        "test": 0,
        "status": "ok",
        "Kp": 1.0,
        "Ku": 8.0,
        "wu": 0.8,
        "Pu": 7.4,
        "periods": 19,
        "display": "ams.csv",
        "error": None,
        "timezone": AMS,
    }
    text = format_history("default", [row])
    assert "2026-03-29 03:00:30 +02:00" in text and "2026-12-25 06:00:00 UTC" in text
    text = format_history("default", [row], "UTC")
    assert "2026-03-29 01:00:30 UTC" in text


def test_a_dataframe_keeps_its_zone():
    import pandas as pd

    from relayid.io.frame import recording_from_frame

    idx = pd.date_range("2026-03-29 01:58", periods=200, freq="s", tz=AMS)
    k = pd.Series(range(200), index=idx)
    df = pd.DataFrame({"u": 50 + (k % 20 < 10), "y": 20 + k / 100}, index=idx)
    rec = recording_from_frame(df)
    assert rec.zone == AMS and rec.epoch == dt.datetime(2026, 3, 29, 0, 58, tzinfo=UTC)
    assert rec.local_time_at(120) == "2026-03-29 03:00:00 +02:00"
    assert recording_from_frame(df, timezone="UTC").local_time_at(0) == "2026-03-29 00:58:00 UTC"
