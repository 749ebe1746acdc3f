"""Parquet historian exports: wide and long layouts, tag pruning, times, bad values, errors."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import relayid.io as rio
from relayid.errors import ReaderError, SignalNotFoundError, TruncatedFileError
from relayid.io import writers
from relayid.io.tabular import parquet as rpq

UTC = dt.timezone.utc
EPOCH = dt.datetime(2026, 3, 5, 7, 0, 0, tzinfo=UTC)


def relay(n: int = 200, dt_s: float = 0.5) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    t = np.arange(n) * dt_s
    return {
        "OP": (t, np.where(np.sin(2 * np.pi * (t - 3) / 20.0) > 0, 2.0, -2.0)),
        "PV": (t, np.sin(2 * np.pi * t / 20.0)),
    }


def plant(n_tags: int = 30, n: int = 400) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """A plant-wide export: many tags, each on its own rate, plus the loop's OP/PV."""
    rng = np.random.default_rng(1)
    s = {}
    for k in range(n_tags):
        t = np.arange(n) * (1.0 + k % 3)
        s[f"AREA{k // 10}.TAG{k:03d}.PV"] = (t, rng.normal(size=n))
    t = np.arange(n) * 0.5
    s["LOOP7.OP"] = (t, np.where(np.sin(t / 4) > 0, 55.0, 45.0))
    s["LOOP7.PV"] = (t, 50 + np.sin(t / 4 - 0.5))
    return s


def message(rec, code: str) -> str:
    return " | ".join(w.message for w in rec.warnings if w.code == code)


def test_wide_parquet_reads_back_values_and_timestamps(tmp_path):
    s = relay()
    p = tmp_path / "wide.parquet"
    writers.write_parquet(p, s, EPOCH)
    assert rio.detect_format(p) == "parquet"
    rec = rio.read(p, u="OP", y="PV")
    assert rec.source.format == "parquet" and rec.source.details["layout"] == "wide"
    assert rec.source.sha256 == rio.file_sha256(p)
    assert rec.epoch == EPOCH
    np.testing.assert_array_equal(rec.u.t, s["OP"][0])
    np.testing.assert_array_equal(rec.u.values, s["OP"][1])
    np.testing.assert_array_equal(rec.y.values, s["PV"][1])
    assert rec.u.kind == "step" and rec.y.kind == "linear"
    assert rec.warnings == ()


@pytest.mark.parametrize(
    "style", ["arrow", "naive", "epoch-ns", "epoch-ms", "epoch-s", "iso", "historian"]
)
@pytest.mark.parametrize("layout", ["wide", "long"])
def test_time_styles_and_layouts_agree(tmp_path, style, layout):
    s = relay(50, 0.25)
    p = tmp_path / "x.parquet"
    writers.write_parquet(p, s, EPOCH, layout=layout, time_style=style, timezone="Europe/Amsterdam")
    rec = rio.read(p, u="OP", y="PV", timezone="Europe/Amsterdam")
    assert rec.epoch == EPOCH
    np.testing.assert_allclose(rec.y.t, s["PV"][0], atol=1e-6)
    np.testing.assert_array_equal(rec.y.values, s["PV"][1])


def test_relative_seconds_parquet(tmp_path):
    s = relay(20)
    p = tmp_path / "rel.parquet"
    writers.write_parquet(p, s)
    rec = rio.read(p)
    assert rec.epoch is None
    np.testing.assert_array_equal(rec.y.t, s["PV"][0])


def test_long_parquet_reads_only_the_row_groups_of_the_wanted_tags(tmp_path):
    s = plant()
    p = tmp_path / "plant.parquet"
    writers.write_parquet(p, s, EPOCH, layout="long", row_group_size=400)
    rec = rio.read(p, u="LOOP7.OP", y="LOOP7.PV")
    d = rec.source.details
    assert d["layout"] == "long"
    assert d["rows_in_file"] == sum(len(t) for t, _ in s.values())
    assert d["rows_read"] == 800
    assert d["row_groups_read"] <= 3 < d["row_groups"]
    assert rec.u.t is rec.y.t  # logged together: one time base, as in a wide export
    for role, name in (("u", "LOOP7.OP"), ("y", "LOOP7.PV")):
        np.testing.assert_array_equal(rec.signals[role].t, s[name][0])
        np.testing.assert_array_equal(rec.signals[role].values, s[name][1])


def test_long_parquet_sorted_by_time_still_gives_each_tag_its_own_times(tmp_path):
    s = plant(6, 100)
    p = tmp_path / "bytime.parquet"
    writers.write_parquet(p, s, EPOCH, layout="long", sort="time", row_group_size=128)
    rec = rio.read(p, u="LOOP7.OP", y="AREA0.TAG002.PV")
    assert rec.u.t is not rec.y.t
    np.testing.assert_array_equal(rec.u.t, s["LOOP7.OP"][0])
    np.testing.assert_array_equal(rec.y.t, s["AREA0.TAG002.PV"][0])
    np.testing.assert_array_equal(rec.y.values, s["AREA0.TAG002.PV"][1])


def test_long_parquet_in_blocks_of_tags_reads_each_tag_whole(tmp_path):
    """Rows in blocks of a few tags (a historian writing one buffer per tag in turn): the
    wanted rows lie in a few runs of each row group, read as views of it, in order."""
    s = relay(120)
    rows = []
    for b in range(12):  # blocks of 10 samples: OP, PV, then an other tag
        for name in ("OP", "PV", "OTHER"):
            t, v = s["PV" if name == "OTHER" else name]
            rows += [
                (name, EPOCH + dt.timedelta(seconds=float(t[i])), float(v[i]))
                for i in range(b * 10, b * 10 + 10)
            ]
    table = pa.table(
        {
            "tag": pa.array([r[0] for r in rows]),
            "time": pa.array([r[1] for r in rows], pa.timestamp("us", "UTC")),
            "value": pa.array([r[2] for r in rows]),
        }
    )
    p = tmp_path / "blocks.parquet"
    pq.write_table(table, p, row_group_size=100)
    rec = rio.read(p, u="OP", y="PV")
    assert rec.source.details["rows_read"] == 240
    for role, name in (("u", "OP"), ("y", "PV")):
        np.testing.assert_allclose(rec.signals[role].t, s[name][0], atol=1e-6)
        np.testing.assert_array_equal(rec.signals[role].values, s[name][1])


def test_long_parquet_picks_names_from_the_tags(tmp_path):
    s = {"TIC1.OUT": relay()["OP"], "TIC1.PV": relay()["PV"], "FI9.FLOW": relay()["PV"]}
    p = tmp_path / "pick.parquet"
    writers.write_parquet(p, s, EPOCH, layout="long", row_group_size=200)
    rec = rio.read(p)
    assert rec.source.names == {"u": "TIC1.OUT", "y": "TIC1.PV"}
    assert rec.source.details["row_groups_read"] == 2
    assert "signals-picked" in [w.code for w in rec.warnings]


def test_long_parquet_unknown_tag_lists_the_tags(tmp_path):
    s = plant(3, 10)
    p = tmp_path / "missing.parquet"
    writers.write_parquet(p, s, EPOCH, layout="long", row_group_size=10)
    with pytest.raises(
        SignalNotFoundError, match=r"missing\.parquet: no signal 'LOOP7.XX' for y; it has: "
    ):
        rio.read(p, u="LOOP7.OP", y="LOOP7.XX")


def test_long_parquet_quality_and_digital_states(tmp_path):
    t = np.arange(100.0)
    s = {"OP": (t, np.ones(100)), "PV": (t, np.sin(t)), "OTHER": (t, t)}
    bad = {
        "PV": {1: "Bad Input", 2: "Calc Failed", 3: writers.BAD_QUALITY, 4: "nan", 5: "empty"},
        "OP": {10: writers.BAD_QUALITY},
    }
    p = tmp_path / "q.parquet"
    writers.write_parquet(p, s, EPOCH, layout="long", quality="opc", bad=bad)
    rec = rio.read(p, u="OP", y="PV")
    m = message(rec, "bad-values-dropped")
    assert (
        "y 'PV': dropped 5 of 100 samples (Bad Input 1, Calc Failed 1, NaN 1, bad quality 1, "
        "empty 1)" in m
    )
    assert "u 'OP': dropped 1 of 100 samples (bad quality 1)" in m
    keep = np.setdiff1d(np.arange(100), list(bad["PV"]))
    np.testing.assert_array_equal(rec.y.values, s["PV"][1][keep])


def test_wide_parquet_quality_columns(tmp_path):
    s = relay(30)
    p = tmp_path / "wq.parquet"
    writers.write_parquet(p, s, EPOCH, quality="text", bad={"OP": {0: writers.BAD_QUALITY}})
    rec = rio.read(p, u="OP", y="PV")
    assert len(rec.u) == 29 and len(rec.y) == 30
    assert [x.name for x in rio.list_signals(p)] == ["OP", "PV"]


def test_list_signals_of_a_long_parquet(tmp_path):
    t1, t2 = np.arange(0, 10, 1.0), np.arange(0, 10, 0.25)
    s = {"A": (t1, t1), "B": (t2 + 5, t2)}
    p = tmp_path / "ls.parquet"
    writers.write_parquet(p, s, EPOCH, layout="long", bad={"B": {0: "Bad Input"}})
    sig = {x.name: x for x in rio.list_signals(p)}
    assert sig["A"].count == 10 and sig["B"].count == 39
    assert sig["A"].first_s == 0.0 and sig["B"].first_s == 5.25 and sig["B"].last_s == 14.75
    assert sig["B"].median_interval_s == 0.25
    assert sig["B"].first_time == "2026-03-05T07:00:05.250000+00:00"


def test_hand_written_long_parquet_with_other_column_names(tmp_path):
    ts = pa.array([0, 1, 2, 0, 1, 2], pa.timestamp("s", tz="UTC"))
    table = pa.table(
        {
            "TagName": ["u", "u", "u", "y", "y", "y"],
            "DateTime": ts,
            "Value": pa.array(["1", "1", "-1", "2,5", "Bad Input", "3.5"]),
            "Status": ["Good", "Good", "Good", "Good", "Bad", "Uncertain"],
        }
    )
    p = tmp_path / "hand.parquet"
    pq.write_table(table, p)
    rec = rio.read(p)
    np.testing.assert_array_equal(rec.y.values, [2.5])
    np.testing.assert_array_equal(rec.u.values, [1, 1, -1])
    assert rec.epoch == dt.datetime(1970, 1, 1, tzinfo=UTC)


def test_truncated_parquet_is_a_clear_error(tmp_path):
    p = tmp_path / "cut.parquet"
    writers.write_parquet(p, relay(), EPOCH)
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])
    with pytest.raises(TruncatedFileError, match=r"cut\.parquet: truncated Parquet file"):
        rio.read(p)
    with pytest.raises(TruncatedFileError, match="truncated"):
        rio.list_signals(p)


def test_damaged_parquet_footer_is_a_reader_error(tmp_path):
    p = tmp_path / "bad.parquet"
    writers.write_parquet(p, relay(), EPOCH)
    data = bytearray(p.read_bytes())
    n = int.from_bytes(data[-8:-4], "little")
    data[-8 - n : -8] = b"\xff" * n
    p.write_bytes(bytes(data))
    with pytest.raises(ReaderError, match=r"bad\.parquet: not a readable Parquet file"):
        rio.read(p)


def test_damaged_parquet_data_pages_never_escape_as_pyarrow_errors(tmp_path):
    p = tmp_path / "pages.parquet"
    writers.write_parquet(p, relay(2000), EPOCH)
    data = bytearray(p.read_bytes())
    data[100:4000] = b"\x07" * 3900
    p.write_bytes(bytes(data))
    with pytest.raises(ReaderError, match=r"pages\.parquet: damaged Parquet file"):
        rpq.read(str(p), {"u": "OP", "y": "PV"}, rio.ReadOptions())


def test_parquet_without_time_column_needs_sample_time(tmp_path):
    p = tmp_path / "nt.parquet"
    writers.write_parquet(p, relay(10), time_style="none")
    with pytest.raises(ReaderError, match=r"nt\.parquet: no time column .*give --sample-time"):
        rio.read(p)
    rec = rio.read(p, sample_time=0.2)
    np.testing.assert_allclose(rec.y.t, np.arange(10) * 0.2)


def test_parquet_tag_column_that_is_not_text(tmp_path):
    p = tmp_path / "tagtype.parquet"
    pq.write_table(pa.table({"tag": [1.5, 2.5], "time": [0.0, 1.0], "value": [1.0, 2.0]}), p)
    with pytest.raises(ReaderError, match=r"tag column 'tag' has type double, not text"):
        rio.read(p)


def test_not_parquet_despite_the_magic(tmp_path):
    p = tmp_path / "fake.parquet"
    p.write_bytes(b"PAR1" + b"\x00" * 100 + b"PAR1")
    with pytest.raises(ReaderError, match=r"fake\.parquet: not a readable Parquet file"):
        rio.read(p)


def test_dotted_column_names_and_units(tmp_path):
    t = pa.array(np.arange(5.0))
    p = tmp_path / "dot.parquet"
    pq.write_table(pa.table({"time_s": t, "TIC101.OP": t, "TIC101.PV [degC]": t}), p)
    rec = rio.read(p, u="TIC101.OP", y="TIC101.PV")
    assert rec.y.unit == "degC"
    np.testing.assert_array_equal(rec.y.values, np.arange(5.0))


def test_integer_tag_ids(tmp_path):
    p = tmp_path / "ids.parquet"
    table = pa.table(
        {"tag": [1, 1, 2, 2, 3], "time": [0.0, 1, 0, 1, 0], "value": [1.0, 2, 3, 4, 5]}
    )
    pq.write_table(table, p, row_group_size=2)
    rec = rio.read(p, u="1", y="2")
    np.testing.assert_array_equal(rec.u.values, [1, 2])
    np.testing.assert_array_equal(rec.y.values, [3, 4])
    assert [s.name for s in rio.list_signals(p)] == ["1", "2", "3"]


def test_parquet_with_date32_and_time32_columns(tmp_path):
    p = tmp_path / "dt.parquet"
    table = pa.table(
        {
            "date": pa.array([dt.date(2026, 3, 5)] * 3, pa.date32()),
            "time": pa.array(
                [dt.time(8, 0, 0), dt.time(8, 0, 1), dt.time(8, 0, 2, 500000)], pa.time64("us")
            ),
            "OP": [1.0, 1.0, -1.0],
            "PV": [2.0, 3.0, 4.0],
        }
    )
    pq.write_table(table, p)
    rec = rio.read(p, timezone="UTC")
    assert rec.epoch == dt.datetime(2026, 3, 5, 8, tzinfo=UTC)
    np.testing.assert_allclose(rec.y.t, [0.0, 1.0, 2.5])


def test_parquet_without_rows(tmp_path):
    p = tmp_path / "empty.parquet"
    f64 = pa.array([], pa.float64())
    pq.write_table(pa.table({"time_s": f64, "OP": f64, "PV": f64}), p)
    with pytest.raises(ReaderError, match=r"empty\.parquet: the Parquet file has no rows"):
        rio.read(p)
    assert rio.list_signals(p) == []
