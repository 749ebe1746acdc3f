"""CSV historian exports: layouts, dialects, times, bad values and every error path."""

from __future__ import annotations

import datetime as dt
from zoneinfo import ZoneInfo

import numpy as np
import pytest

import relayid.io as rio
from relayid.errors import ReaderError, SignalNotFoundError
from relayid.io import writers
from relayid.io.tabular import csv as rcsv

UTC = dt.timezone.utc
EPOCH = dt.datetime(2026, 3, 5, 7, 0, 0, tzinfo=UTC)
AMS = "Europe/Amsterdam"


def relay(n: int = 200, dt_s: float = 0.5) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """A relay-like step output and a sine measurement on the same times."""
    t = np.arange(n) * dt_s
    y = np.sin(2 * np.pi * t / 20.0) + 0.1 * np.cos(t)
    u = np.where(np.sin(2 * np.pi * (t - 3) / 20.0) > 0, 2.0, -2.0)
    return {"OP": (t, u), "PV": (t, y)}


def codes(rec) -> list[str]:
    return [w.code for w in rec.warnings]


def message(rec, code: str) -> str:
    return " | ".join(w.message for w in rec.warnings if w.code == code)


# --------------------------------------------------------------------------------------------
# wide layout


@pytest.mark.parametrize("fmt", ["csv", "parquet"])
def test_a_deferred_hash_is_the_files_sha256_once_joined(tmp_path, fmt):
    """ReadOptions(defer_hash=True) (what analyze_file uses, so that the hash runs beside the
    analysis): the same samples, ``sha256`` None until ``source.resolved()``, then the file's.
    (That analyze_file's reports carry the file's SHA-256 is test_sample_logs': every expected
    report holds it.)"""
    s = relay()
    p = tmp_path / f"wide.{fmt}"
    (writers.write_csv if fmt == "csv" else writers.write_parquet)(p, s, EPOCH)
    plain = rio.read(p, u="OP", y="PV")
    late = rio.read(p, u="OP", y="PV", defer_hash=True)
    assert late.source.sha256 is None and late.source.pending_sha256 is not None
    assert late.source.resolved().sha256 == plain.source.sha256 == rio.file_sha256(p)
    np.testing.assert_array_equal(late.y.values, plain.y.values)
    np.testing.assert_array_equal(late.u.t, plain.u.t)


def test_wide_csv_reads_back_the_written_values_and_timestamps(tmp_path):
    s = relay()
    p = tmp_path / "wide.csv"
    writers.write_csv(p, s, EPOCH)
    rec = rio.read(p, u="OP", y="PV")
    assert rec.source.format == "csv"
    assert rec.source.sha256 == rio.file_sha256(p)
    assert rec.source.names == {"u": "OP", "y": "PV"}
    assert rec.source.details["layout"] == "wide"
    assert rec.epoch == EPOCH
    np.testing.assert_array_equal(rec.u.t, s["OP"][0])
    np.testing.assert_array_equal(rec.u.values, s["OP"][1])
    np.testing.assert_array_equal(rec.y.values, s["PV"][1])
    assert rec.u.kind == "step" and rec.y.kind == "linear"
    assert rec.sp is None
    assert rec.warnings == ()


def test_wide_csv_picks_op_pv_and_setpoint_and_says_so(tmp_path):
    s = relay()
    s["SP"] = (s["PV"][0], np.zeros_like(s["PV"][0]))
    p = tmp_path / "picked.csv"
    writers.write_csv(p, s, EPOCH)
    rec = rio.read(p)
    assert rec.source.names == {"u": "OP", "y": "PV", "sp": "SP"}
    assert "signals-picked" in codes(rec)
    assert "'OP'" in message(rec, "signals-picked")
    assert rec.sp is not None and rec.sp.kind == "linear"


@pytest.mark.parametrize(
    ("delimiter", "decimal"), [(",", "."), (";", ","), ("\t", ","), ("\t", "."), ("|", ".")]
)
def test_delimiters_and_decimal_comma(tmp_path, delimiter, decimal):
    s = relay(50)
    p = tmp_path / "d.csv"
    writers.write_csv(p, s, EPOCH, delimiter=delimiter, decimal=decimal, time_style="historian")
    rec = rio.read(p, u="OP", y="PV")
    assert rec.source.details["delimiter"] == delimiter
    assert rec.source.details["decimal"] == decimal
    np.testing.assert_array_equal(rec.y.values, s["PV"][1])
    np.testing.assert_allclose(rec.y.t, s["PV"][0], atol=1e-9)


def test_junk_lines_before_the_header_and_after_the_data_are_counted(tmp_path):
    s = relay(30)
    p = tmp_path / "junk.csv"
    writers.write_csv(
        p,
        s,
        EPOCH,
        delimiter=";",
        decimal=",",
        junk_before=["PI DataLink export", "Server: PI01; Archive: piarch.042", "", "Tags: 2"],
        junk_after=["", "End of report", "Rows: 30"],
    )
    rec = rio.read(p, u="OP", y="PV")
    assert codes(rec) == ["junk-lines-skipped"]
    msg = message(rec, "junk-lines-skipped")
    assert "skipped 5 lines" in msg and "3 before the header" in msg and "2 with a wrong" in msg
    assert len(rec.y) == 30
    np.testing.assert_array_equal(rec.y.values, s["PV"][1])


def test_windows_line_ends_and_utf8_bom(tmp_path):
    s = relay(20)
    p = tmp_path / "crlf.csv"
    writers.write_csv(p, s, EPOCH, line_end="\r\n")
    raw = p.read_bytes()
    p.write_bytes(b"\xef\xbb\xbf" + raw)
    rec = rio.read(p, u="OP", y="PV")
    np.testing.assert_array_equal(rec.y.values, s["PV"][1])


def test_latin1_header_with_units_in_brackets(tmp_path):
    p = tmp_path / "latin1.csv"
    p.write_bytes(
        "Zeit;Stellgröße [%];Temperatur [°C]\n0;1,5;20,25\n1;-1,5;20,5\n".encode("latin-1")
    )
    rec = rio.read(p, u="Stellgröße", y="Temperatur [°C]")
    assert rec.u.unit == "%" and rec.y.unit == "°C"
    assert rec.y.name == "Temperatur"
    np.testing.assert_array_equal(rec.y.values, [20.25, 20.5])
    assert rec.epoch is None
    assert rec.source.details["encoding"] == "latin-1"


def test_utf16_tab_separated_excel_export(tmp_path):
    p = tmp_path / "utf16.txt"
    p.write_bytes("time\tu\ty\n0\t1\t0,5\n1\t-1\t0,75\n".encode("utf-16"))
    rec = rio.read(p)
    np.testing.assert_array_equal(rec.y.values, [0.5, 0.75])


def test_wide_export_with_empty_cells_keeps_each_signal_on_its_own_times(tmp_path):
    t_u = np.arange(0, 10, 1.0)
    t_y = np.arange(0, 10, 0.25)
    s = {"OP": (t_u, np.sign(np.sin(t_u)) + 0.5), "PV": (t_y, np.cos(t_y))}
    p = tmp_path / "union.csv"
    writers.write_csv(p, s, EPOCH)
    rec = rio.read(p)
    np.testing.assert_array_equal(rec.u.t, t_u)
    np.testing.assert_array_equal(rec.y.t, t_y)
    np.testing.assert_array_equal(rec.y.values, s["PV"][1])
    assert "bad-values-dropped" not in codes(rec)


def test_wide_quality_column_per_signal(tmp_path):
    s = relay(40)
    p = tmp_path / "q.csv"
    bad = {"PV": {3: writers.BAD_QUALITY, 7: writers.BAD_QUALITY, 9: "Bad Input"}}
    writers.write_csv(p, s, EPOCH, quality="text", bad=bad)
    rec = rio.read(p, u="OP", y="PV")
    assert len(rec.y) == 37 and len(rec.u) == 40
    assert "dropped 3 of 40 samples (bad quality 2, Bad Input 1)" in message(
        rec, "bad-values-dropped"
    )
    assert not np.isin(rec.y.t, s["PV"][0][[3, 7, 9]]).any()


def test_pi_digital_states_nan_and_inf_are_dropped_and_counted_per_signal(tmp_path):
    s = relay(100)
    bad = {
        "PV": {1: "Bad Input", 2: "Bad Input", 5: "I/O Timeout", 8: "Shutdown", 13: "nan"},
        "OP": {4: "No Data", 6: "inf", 7: "-inf", 9: "Pt Created", 10: "Comm Fail"},
    }
    p = tmp_path / "states.csv"
    writers.write_csv(p, s, EPOCH, bad=bad)
    rec = rio.read(p, u="OP", y="PV")
    assert len(rec.y) == 95 and len(rec.u) == 95
    m = message(rec, "bad-values-dropped")
    assert "y 'PV': dropped 5 of 100 samples (Bad Input 2, I/O Timeout 1, NaN 1, Shutdown 1)" in m
    assert "u 'OP': dropped 5 of 100 samples" in m and "inf 2" in m and "Comm Fail 1" in m
    keep = np.setdiff1d(np.arange(100), list(bad["PV"]))
    np.testing.assert_array_equal(rec.y.values, s["PV"][1][keep])
    np.testing.assert_array_equal(rec.y.t, s["PV"][0][keep])


def test_rows_with_unreadable_times_are_dropped_with_a_warning(tmp_path):
    p = tmp_path / "badtime.csv"
    p.write_text(
        "timestamp,OP,PV\n"
        "2026-03-05T08:00:00Z,1,2\n"
        "2026-03-05T08:00:01Z,1,3\n"
        "garbage,1,4\n"
        "2026-03-05T08:00:03Z,-1,5\n"
    )
    rec = rio.read(p)
    np.testing.assert_array_equal(rec.y.t, [0.0, 1.0, 3.0])
    assert "dropped 1 of 4 samples whose time cannot be read (e.g. 'garbage')" in message(
        rec, "bad-timestamps-dropped"
    )


def test_unsorted_times_are_sorted_with_a_warning(tmp_path):
    p = tmp_path / "unsorted.csv"
    p.write_text("t,u,y\n0,1,10\n2,1,12\n1,-1,11\n3,-1,13\n")
    rec = rio.read(p)
    np.testing.assert_array_equal(rec.y.t, [0, 1, 2, 3])
    np.testing.assert_array_equal(rec.y.values, [10, 11, 12, 13])
    assert "times-sorted" in codes(rec)


# --------------------------------------------------------------------------------------------
# time styles


@pytest.mark.parametrize(
    "style",
    ["arrow", "iso", "iso-offset", "local", "historian", "us", "epoch-s", "epoch-ms", "epoch-ns"],
)
def test_time_styles_give_the_same_utc_times(tmp_path, style):
    s = relay(40, dt_s=0.25)
    p = tmp_path / f"{style}.csv"
    writers.write_csv(p, s, EPOCH, time_style=style, timezone=AMS)
    rec = rio.read(p, u="OP", y="PV", timezone=AMS)
    assert rec.epoch == EPOCH
    np.testing.assert_allclose(rec.y.t, s["PV"][0], atol=1e-6)
    np.testing.assert_array_equal(rec.y.values, s["PV"][1])


def test_plain_seconds_give_relative_times(tmp_path):
    s = relay(20)
    p = tmp_path / "sec.csv"
    writers.write_csv(p, s)
    rec = rio.read(p, u="OP", y="PV")
    assert rec.epoch is None
    np.testing.assert_array_equal(rec.u.t, s["OP"][0])
    assert rec.source.details["time_style"] == "seconds"


def test_arduino_millis_column_is_relative_milliseconds(tmp_path):
    p = tmp_path / "arduino.csv"
    p.write_text("millis,u,y\n0,255,20.5\n100,255,20.7\n200,0,20.9\n")
    rec = rio.read(p)
    assert rec.epoch is None
    np.testing.assert_allclose(rec.y.t, [0.0, 0.1, 0.2])


def test_no_time_column_uses_sample_time(tmp_path):
    s = relay(10)
    p = tmp_path / "notime.csv"
    writers.write_csv(p, s, time_style="none")
    rec = rio.read(p, u="OP", y="PV", sample_time=0.1)
    assert rec.epoch is None
    np.testing.assert_allclose(rec.u.t, np.arange(10) * 0.1)
    np.testing.assert_array_equal(rec.u.values, s["OP"][1])
    with pytest.raises(ReaderError, match=r"notime\.csv: no time column .*--sample-time"):
        rio.read(p, u="OP", y="PV")
    with pytest.raises(ReaderError, match="--sample-time must be positive"):
        rio.read(p, u="OP", y="PV", sample_time=-1.0)


def test_headerless_log_with_sample_time(tmp_path):
    p = tmp_path / "headerless.csv"
    p.write_text("1.0,20.0\n1.0,20.5\n-1.0,21.0\n")
    rec = rio.read(p, u="1", y="2", sample_time=0.5)
    np.testing.assert_array_equal(rec.y.values, [20.0, 20.5, 21.0])
    np.testing.assert_array_equal(rec.y.t, [0.0, 0.5, 1.0])


def test_sample_time_with_a_time_column_is_ignored_with_a_warning(tmp_path):
    p = tmp_path / "both.csv"
    writers.write_csv(p, relay(5))
    rec = rio.read(p, u="OP", y="PV", sample_time=3.0)
    assert "sample-time-ignored" in codes(rec)
    np.testing.assert_array_equal(rec.u.t, relay(5)["OP"][0])


def test_day_first_dates_are_recognised_by_a_day_above_12(tmp_path):
    p = tmp_path / "dmy.csv"
    p.write_text("Time,OP,PV\n12/03/2026 23:59:59,1,2\n13/03/2026 00:00:01,1,3\n")
    rec = rio.read(p, timezone="UTC")
    assert rec.epoch == dt.datetime(2026, 3, 12, 23, 59, 59, tzinfo=UTC)
    np.testing.assert_array_equal(rec.y.t, [0.0, 2.0])
    assert "ambiguous-date-order" not in codes(rec)


def test_naive_times_without_timezone_are_read_as_utc_with_a_warning(tmp_path):
    p = tmp_path / "naive.csv"
    writers.write_csv(p, relay(5), EPOCH, time_style="local")
    rec = rio.read(p)
    assert rec.epoch == EPOCH
    assert "timezone-assumed-utc" in codes(rec)


def _dst_file(path, utc: list[dt.datetime], zone: str) -> None:
    """A wide CSV with naive local times, formatted by zoneinfo (independent of the writer)."""
    z = ZoneInfo(zone)
    lines = ["Timestamp;OP;PV"]
    for k, t in enumerate(utc):
        local = t.astimezone(z).replace(tzinfo=None)
        lines.append(f"{local:%d-%b-%Y %H:%M:%S}.000;{k % 2};{k},5")
    path.write_text("\n".join(lines) + "\n")


def test_autumn_dst_change_repeated_hour_maps_to_increasing_utc(tmp_path):
    start = dt.datetime(2026, 10, 24, 23, 0, tzinfo=UTC)  # 01:00 CEST
    utc = [start + dt.timedelta(minutes=5 * k) for k in range(60)]  # to 04:00 CET
    p = tmp_path / "autumn.csv"
    _dst_file(p, utc, AMS)
    rec = rio.read(p, u="OP", y="PV", timezone=AMS)
    assert rec.epoch == start
    want = np.array([(t - start).total_seconds() for t in utc])
    np.testing.assert_array_equal(rec.y.t, want)
    assert np.all(np.diff(rec.y.t) > 0)
    assert not {"ambiguous-local-times", "times-sorted"} & set(codes(rec))
    # the repeated hour is really there twice in the file
    text = p.read_text()
    assert text.count("25-Oct-2026 02:30:00") == 2


def test_autumn_dst_change_in_a_long_export_sorted_by_tag(tmp_path):
    start = dt.datetime(2026, 10, 24, 23, 30, tzinfo=UTC)
    z = ZoneInfo(AMS)
    rows = ["tag,time,value"]
    for tag, step in (("OP", 7), ("PV", 3)):
        for k in range(0, 150, step):
            t = start + dt.timedelta(minutes=k)
            rows.append(f"{tag},{t.astimezone(z).replace(tzinfo=None):%Y-%m-%d %H:%M:%S},{k}")
    p = tmp_path / "long_dst.csv"
    p.write_text("\n".join(rows) + "\n")
    rec = rio.read(p, timezone=AMS)
    np.testing.assert_array_equal(rec.u.t, np.arange(0, 150, 7) * 60.0)
    np.testing.assert_array_equal(rec.y.t, np.arange(0, 150, 3) * 60.0)
    np.testing.assert_array_equal(rec.y.values, np.arange(0, 150, 3))


def test_repeated_hour_seen_once_is_read_as_summer_time_with_a_warning(tmp_path):
    p = tmp_path / "once.csv"
    p.write_text("time,OP,PV\n2026-10-25 01:30:00,1,1\n2026-10-25 02:30:00,1,2\n")
    rec = rio.read(p, timezone=AMS)
    assert rec.epoch == dt.datetime(2026, 10, 24, 23, 30, tzinfo=UTC)
    np.testing.assert_array_equal(rec.y.t, [0.0, 3600.0])
    assert "ambiguous-local-times" in codes(rec)


def test_spring_dst_gap_times_get_the_offset_before_the_change(tmp_path):
    p = tmp_path / "spring.csv"
    p.write_text(
        "time,OP,PV\n2026-03-29 01:30:00,1,1\n2026-03-29 02:30:00,1,2\n2026-03-29 03:30:00,1,3\n"
    )
    rec = rio.read(p, timezone=AMS)
    # 01:30 CET = 00:30Z; 02:30 does not exist, read as CET = 01:30Z; 03:30 CEST = 01:30Z
    np.testing.assert_array_equal(rec.y.t, [0.0, 3600.0, 3600.0])
    assert "nonexistent-local-times" in codes(rec)


def test_spring_dst_change_gives_continuous_utc(tmp_path):
    start = dt.datetime(2026, 3, 28, 23, 0, tzinfo=UTC)
    utc = [start + dt.timedelta(minutes=10 * k) for k in range(40)]
    p = tmp_path / "spring2.csv"
    _dst_file(p, utc, AMS)
    rec = rio.read(p, u="OP", y="PV", timezone=AMS)
    np.testing.assert_array_equal(rec.y.t, np.arange(40) * 600.0)


# --------------------------------------------------------------------------------------------
# long layout


def test_long_csv_with_text_quality_and_injected_bad_rows(tmp_path):
    t_u = np.arange(0, 60, 1.0)
    t_y = np.arange(0, 60, 0.5)
    s = {
        "TIC101.OP": (t_u, np.where(np.sin(t_u / 3) > 0, 60.0, 40.0)),
        "TIC101.PV": (t_y, 50 + np.sin(t_y / 3)),
        "FIC200.PV": (t_y, np.cos(t_y)),
    }
    bad = {
        "TIC101.PV": {
            0: writers.BAD_QUALITY,
            10: "Bad Input",
            11: "empty",
            50: "I/O Timeout",
            51: writers.BAD_QUALITY,
            52: writers.BAD_QUALITY,
        },
        "TIC101.OP": {5: "Scan Off"},
    }
    p = tmp_path / "long.csv"
    writers.write_csv(
        p,
        s,
        EPOCH,
        layout="long",
        quality="text",
        bad=bad,
        sort="time",
        names=("Tag Name", "Time Stamp", "Value", "Quality"),
    )
    rec = rio.read(p, u="TIC101.OP", y="TIC101.PV")
    d = rec.source.details
    assert d["layout"] == "long" and d["tag_column"] == "Tag Name"
    assert d["quality_column"] == "Quality"
    assert len(rec.y) == t_y.size - 6 and len(rec.u) == t_u.size - 1
    m = message(rec, "bad-values-dropped")
    assert (
        "y 'TIC101.PV': dropped 6 of 120 samples (bad quality 3, Bad Input 1, I/O Timeout 1, "
        "empty 1)" in m
    )
    assert "u 'TIC101.OP': dropped 1 of 60 samples (Scan Off 1)" in m
    keep = np.setdiff1d(np.arange(t_y.size), list(bad["TIC101.PV"]))
    np.testing.assert_array_equal(rec.y.t, t_y[keep])
    np.testing.assert_array_equal(rec.y.values, s["TIC101.PV"][1][keep])


def test_long_csv_with_numeric_opc_quality(tmp_path):
    t = np.arange(20.0)
    s = {"OP": (t, np.ones(20)), "PV": (t, t * 2)}
    p = tmp_path / "opc.csv"
    writers.write_csv(
        p,
        s,
        EPOCH,
        layout="long",
        quality="opc",
        bad={"PV": {2: writers.BAD_QUALITY, 3: writers.BAD_QUALITY}},
    )
    rec = rio.read(p)
    assert len(rec.y) == 18
    assert "OPC DA" in rec.source.details["quality_convention"]["y"]


def test_long_csv_with_opc_ua_status_codes(tmp_path):
    p = tmp_path / "ua.csv"
    p.write_text(
        "tag;timestamp;value;statuscode\n"
        "OP;2026-03-05T08:00:00Z;1;0\nPV;2026-03-05T08:00:00Z;5;0\n"
        "OP;2026-03-05T08:00:01Z;1;0\nPV;2026-03-05T08:00:01Z;6;2147483648\n"
        "OP;2026-03-05T08:00:02Z;1;0\nPV;2026-03-05T08:00:02Z;7;1073741824\n"
        "PV;2026-03-05T08:00:03Z;8;0\n"
    )
    rec = rio.read(p)
    np.testing.assert_array_equal(rec.y.values, [5, 8])
    assert "bad quality 2" in message(rec, "bad-values-dropped")


def test_list_signals_of_wide_and_long_exports(tmp_path):
    t_u = np.arange(0, 10, 1.0)
    t_y = np.arange(0, 10, 0.5)
    s = {"OP": (t_u, np.ones(10)), "PV": (t_y, np.zeros(20))}
    p = tmp_path / "long.csv"
    writers.write_csv(p, s, EPOCH, layout="long", bad={"PV": {3: "Bad Input"}})
    sig = {x.name: x for x in rio.list_signals(p)}
    assert set(sig) == {"OP", "PV"}
    assert sig["OP"].count == 10 and sig["PV"].count == 19
    assert sig["OP"].median_interval_s == 1.0 and sig["PV"].median_interval_s == 0.5
    assert sig["PV"].first_s == 0.0 and sig["PV"].last_s == 9.5
    assert sig["PV"].first_time == "2026-03-05T07:00:00+00:00"
    assert sig["OP"].type == "tag"
    pw = tmp_path / "wide.csv"
    writers.write_csv(pw, relay(10), EPOCH, quality="opc")
    names = [x.name for x in rio.list_signals(pw)]
    assert names == ["OP", "PV"]  # the quality columns are not signals


# --------------------------------------------------------------------------------------------
# errors


def test_unknown_signal_lists_the_candidates(tmp_path):
    p = tmp_path / "w.csv"
    writers.write_csv(p, relay(5), EPOCH)
    with pytest.raises(
        SignalNotFoundError, match=r"w\.csv: no signal 'nope' for y; it has: OP, PV"
    ):
        rio.read(p, u="OP", y="nope")


def test_unknown_tag_in_long_export_lists_the_tags(tmp_path):
    p = tmp_path / "l.csv"
    writers.write_csv(p, relay(5), EPOCH, layout="long")
    with pytest.raises(SignalNotFoundError, match=r"no signal 'X' for u; it has: OP, PV"):
        rio.read(p, u="X", y="PV")


def test_ambiguous_names_cannot_be_picked(tmp_path):
    p = tmp_path / "amb.csv"
    t = np.arange(5.0)
    writers.write_csv(p, {"a": (t, t), "b": (t, t)}, EPOCH)
    with pytest.raises(SignalNotFoundError, match=r"cannot pick u/y .*candidates: a, b"):
        rio.read(p)


def test_a_single_column_is_not_a_csv_export(tmp_path):
    p = tmp_path / "one.csv"
    p.write_text("value\n1\n2\n")
    with pytest.raises(ReaderError, match=r"one\.csv: no line with two or more fields"):
        rcsv.read(str(p), {"u": None, "y": None, "sp": None}, rio.ReadOptions())
    assert not rcsv.sniff(str(p))


def test_binary_file_is_not_csv(tmp_path):
    p = tmp_path / "bin.csv"
    p.write_bytes(b"\x00\x01\x02,\x03\n" * 10)
    with pytest.raises(ReaderError, match=r"bin\.csv: not a text \(CSV\) file"):
        rcsv.read(str(p), {"u": None, "y": None, "sp": None}, rio.ReadOptions())


def test_missing_and_blank_files(tmp_path):
    with pytest.raises(ReaderError, match=r"missing\.csv: cannot open"):
        rcsv.read(str(tmp_path / "missing.csv"), {"u": None, "y": None}, rio.ReadOptions())
    p = tmp_path / "blank.csv"
    p.write_text("\n\n  \n")
    with pytest.raises(ReaderError, match=r"blank\.csv: the file has no data"):
        rcsv.read(str(p), {"u": None, "y": None}, rio.ReadOptions())


def test_unreadable_time_column(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("time,OP,PV\nmonday,1,2\ntuesday,1,2\n")
    with pytest.raises(ReaderError, match=r"t\.csv: cannot read the times in column 'time'"):
        rio.read(p)


def test_unknown_timezone(tmp_path):
    p = tmp_path / "tz.csv"
    writers.write_csv(p, relay(5), EPOCH, time_style="local")
    with pytest.raises(ReaderError, match=r"tz\.csv: unknown time zone 'Mars/Olympus'"):
        rio.read(p, timezone="Mars/Olympus")


def test_signal_with_only_bad_values(tmp_path):
    p = tmp_path / "allbad.csv"
    p.write_text("t,OP,PV\n0,1,Bad Input\n1,1,Shutdown\n")
    with pytest.raises(ReaderError, match=r"allbad\.csv: y 'PV' has no valid sample"):
        rio.read(p)


def test_duplicate_column_names(tmp_path):
    p = tmp_path / "dup.csv"
    p.write_text("t,PV,PV\n0,1,2\n1,1,2\n")
    with pytest.raises(ReaderError, match=r"dup\.csv: duplicate column names in the header: PV"):
        rio.read(p)


def test_override_names_a_missing_column(tmp_path):
    p = tmp_path / "o.csv"
    writers.write_csv(p, relay(5), EPOCH)
    with pytest.raises(
        ReaderError,
        match=r"o\.csv: no column 'when' for the time column \(--time-column, time_column=\)",
    ):
        rio.read(p, time_column="when")


def test_time_column_override_and_mixed_offsets(tmp_path):
    p = tmp_path / "mix.csv"
    p.write_text(
        "when,OP,PV\n2026-03-05 08:00:00+01:00,1,2\n05-Mar-2026 08:00:01,1,2\n"
        "05-Mar-2026 08:00:02 +01:00,1,2\n"
    )
    with pytest.raises(
        ReaderError,
        match=r"mix\.csv: times in 'when' mix values with and "
        "without a UTC offset",
    ):
        rio.read(p, time_column="when")


def test_mixed_absolute_and_relative_times_are_refused():
    import pyarrow as pa

    from relayid.io.tabular.assemble import RawSignal, assemble
    from relayid.io.tabular.times import Times

    rel = Times("relative", np.ones(2, bool), seconds=np.array([0.0, 1.0]))
    utc = Times("utc", np.ones(2, bool), ns=np.array([0, 10**9]))
    raws = [
        RawSignal("u", "OP", rel, pa.array([1.0, 2.0])),
        RawSignal("y", "PV", utc, pa.array([1.0, 2.0])),
    ]
    with pytest.raises(ReaderError, match=r"rel\.csv: the signals mix absolute and relative"):
        assemble("rel.csv", "csv", raws, timezone=None, details={}, warnings=[], sha256="")


def test_unterminated_quote_drops_the_rows_it_swallows_with_a_warning(tmp_path):
    p = tmp_path / "quote.csv"
    p.write_text('t,OP,PV\n0,1,2\n1,"1,2\n2,1,2\n')
    rec = rio.read(p)
    np.testing.assert_array_equal(rec.y.t, [0.0])
    assert "skipped 2 lines that are not data rows" in message(rec, "junk-lines-skipped")


def test_writer_refuses_inconsistent_options(tmp_path):
    with pytest.raises(ValueError, match="decimal mark and the delimiter must differ"):
        writers.write_csv(tmp_path / "x.csv", relay(3), EPOCH, decimal=",")
    with pytest.raises(ValueError, match="need quality"):
        writers.write_csv(tmp_path / "x.csv", relay(3), EPOCH, bad={"PV": {0: "quality"}})
    with pytest.raises(ValueError, match="out of range"):
        writers.write_csv(tmp_path / "x.csv", relay(3), EPOCH, bad={"PV": {9: "nan"}})
    with pytest.raises(ValueError, match="needs an epoch"):
        writers.write_csv(tmp_path / "x.csv", relay(3), time_style="iso")


def test_trailing_delimiters_make_no_signals(tmp_path):
    p = tmp_path / "trail.csv"
    p.write_text("t;OP;PV;;\n0;1;2;;\n1;1;3;;\n")
    rec = rio.read(p)
    np.testing.assert_array_equal(rec.y.values, [2, 3])
    assert [s.name for s in rio.list_signals(p)] == ["OP", "PV"]


def test_long_layout_with_many_extra_columns(tmp_path):
    p = tmp_path / "wide_long.csv"
    rows = ["Tag,Timestamp,Value,Quality,Units,Description,Area,Plant,Server,Source,Extra"]
    for k in range(4):
        for tag in ("OP", "PV"):
            rows.append(f"{tag},2026-03-05T08:00:0{k}Z,{k},Good,%,loop 7,A1,P,pi01,scan,x")
    p.write_text("\n".join(rows) + "\n")
    rec = rio.read(p)
    assert rec.source.details["layout"] == "long"
    assert rec.y.unit == "%"
    np.testing.assert_array_equal(rec.y.t, [0, 1, 2, 3])


def test_units_row_under_the_header(tmp_path):
    p = tmp_path / "units.csv"
    p.write_text("Zeit;OP;PV\nms;%;[degC]\n0;10;20,5\n500;10;20,6\n1000;-10;20,7\n")
    rec = rio.read(p)
    assert rec.u.unit == "%" and rec.y.unit == "degC"
    np.testing.assert_array_equal(rec.y.t, [0.0, 0.5, 1.0])
    np.testing.assert_array_equal(rec.y.values, [20.5, 20.6, 20.7])
    assert rec.source.details["units_row"] is True
    assert rec.warnings[0].code == "signals-picked" and len(rec.warnings) == 1


def test_digital_states_in_the_first_row_are_not_a_units_row(tmp_path):
    p = tmp_path / "states_first.csv"
    p.write_text("OP,PV\nShutdown,Shutdown\n1,2\n1,3\n")
    rec = rio.read(p, sample_time=1.0)
    np.testing.assert_array_equal(rec.y.t, [1.0, 2.0])
    assert "Shutdown 1" in message(rec, "bad-values-dropped")


def test_value_column_turning_text_after_the_first_block_is_still_read(tmp_path):
    n = 60_000  # > 1 MiB: pyarrow infers the types from the first block only
    t = np.arange(n) * 1.0
    s = {"OP": (t, np.ones(n)), "PV": (t, np.sin(t))}
    p = tmp_path / "late.csv"
    writers.write_csv(p, s, EPOCH, bad={"PV": {n - 5: "Bad Input", n - 3: "Calc Failed"}})
    rec = rio.read(p)
    assert len(rec.y) == n - 2
    assert "Bad Input 1, Calc Failed 1" in message(rec, "bad-values-dropped")


def test_separate_date_and_time_columns(tmp_path):
    p = tmp_path / "datetime.csv"
    p.write_text(
        "Datum;Uhrzeit;OP;PV\n25.10.2026;02:59:00;1;1\n25.10.2026;02:00:00;1;2\n"
        "25.10.2026;03:00:00;-1;3\n"
    )
    rec = rio.read(p, timezone=AMS)
    assert rec.source.details["date_column"] == "Datum"
    assert rec.epoch == dt.datetime(2026, 10, 25, 0, 59, tzinfo=UTC)
    np.testing.assert_array_equal(rec.y.t, [0.0, 60.0, 3660.0])


def test_header_without_data_rows(tmp_path):
    p = tmp_path / "h.csv"
    p.write_text("t,OP,PV\n")
    with pytest.raises(ReaderError, match=r"h\.csv: no data rows \(a header only\)"):
        rio.read(p)


def test_invalid_utf8_after_the_sniffed_head_is_a_bad_value_not_a_bad_file(tmp_path):
    # (it was refused whole; the same value in ASCII was dropped with a warning: issue 13)
    p = tmp_path / "mixed.csv"
    good = "".join(f"{k},1.0,2.0\n" for k in range(8000)).encode()
    p.write_bytes(b"t,OP,PV\n" + good + b"8000,1.0,\xff\xfe\n")
    rec = rio.read(p)
    assert rec.u.t.size == 8001 and rec.y.t.size == 8000
    codes = {w.code for w in rec.warnings}
    assert {"not-utf8", "bad-values-dropped"} <= codes


def test_long_export_without_time_column(tmp_path):
    p = tmp_path / "notime_long.csv"
    p.write_text("tag,value\nOP,1\nPV,2\nOP,1\nPV,3\n")
    with pytest.raises(ReaderError, match=r"notime_long\.csv: no time column in the long export"):
        rio.read(p)
    rec = rio.read(p, sample_time=2.0)
    np.testing.assert_array_equal(rec.y.t, [0.0, 2.0])
    np.testing.assert_array_equal(rec.y.values, [2.0, 3.0])


def test_hash_of_a_vanished_file_is_a_reader_error(tmp_path):
    from relayid.io import BackgroundHash

    with pytest.raises(ReaderError, match=r"gone\.csv: cannot read the file"):
        BackgroundHash(str(tmp_path / "gone.csv")).result()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"layout": "diagonal"}, "unknown layout 'diagonal'"),
        ({"time_style": "sundial"}, "unknown time_style 'sundial'"),
        ({"quality": "stars"}, "unknown quality 'stars'"),
        ({"layout": "long", "sort": "random"}, "unknown sort 'random'"),
        ({"decimal": ";"}, "decimal must be"),
        ({"time_style": "naive"}, "'naive' is for Parquet"),
        ({"layout": "long", "time_style": "none"}, "a long export needs a time column"),
        ({"bad": {"XX": {0: "nan"}}}, "unknown signal 'XX'"),
    ],
)
def test_writer_option_errors(tmp_path, kwargs, match):
    with pytest.raises(ValueError, match=match):
        writers.write_csv(tmp_path / "x.csv", relay(3), EPOCH, **kwargs)
    assert not (tmp_path / "x.csv").exists()


def test_writer_needs_an_aware_epoch_and_shared_times_without_time_column(tmp_path):
    with pytest.raises(ValueError, match="epoch must be timezone-aware"):
        writers.write_csv(tmp_path / "x.csv", relay(3), dt.datetime(2026, 1, 1))
    s = {"OP": (np.arange(3.0), np.ones(3)), "PV": (np.arange(4.0), np.ones(4))}
    with pytest.raises(ValueError, match="'none' needs all signals on the same timestamps"):
        writers.write_csv(tmp_path / "x.csv", s, time_style="none")
