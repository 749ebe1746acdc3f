"""Silently wrong tabular data (issue 32): Parquet page checksums, damaged row-group statistics,
null tags; OPC DA quality codes; stray timestamps far from the recording."""

from __future__ import annotations

import datetime as dt
import json
import re
import struct

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import relayid.io as rio
from relayid.errors import ReaderError
from relayid.io import writers

UTC = dt.timezone.utc
EPOCH = dt.datetime(2026, 3, 5, 7, 0, 0, tzinfo=UTC)


def relay(n: int = 600, dt_s: float = 0.5) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    t = np.arange(n) * dt_s
    return {
        "LOOP7.OP": (t, np.where(np.sin(2 * np.pi * (t - 3) / 20.0) > 0, 2.0, -2.0)),
        "LOOP7.PV": (t, np.sin(2 * np.pi * t / 20.0)),
    }


def codes(rec) -> list[str]:
    return [w.code for w in rec.warnings]


def test_parquet_page_checksum_mismatch_is_one_line(tmp_path):
    s = relay()
    t = s["LOOP7.PV"][0]
    ns = np.datetime64(EPOCH.replace(tzinfo=None), "ns") + (t * 1e9).astype("timedelta64[ns]")
    table = pa.table(
        {
            "time": pa.array(ns).cast(pa.timestamp("ns", "UTC")),
            "OP": s["LOOP7.OP"][1],
            "PV": s["LOOP7.PV"][1],
        }
    )
    p = tmp_path / "crc.parquet"
    pq.write_table(table, p, compression="none", write_page_checksum=True, use_dictionary=False)
    rec = rio.read(p, u="OP", y="PV")
    np.testing.assert_array_equal(rec.y.values, s["LOOP7.PV"][1])
    data = bytearray(p.read_bytes())
    k = data.index(np.float64(s["LOOP7.PV"][1][123]).tobytes())
    data[k + 5] ^= 0x08  # one bit of one PV sample
    p.write_bytes(bytes(data))
    with pytest.raises(ReaderError, match=r"crc\.parquet: damaged Parquet file") as err:
        rio.read(p, u="OP", y="PV")
    assert "\n" not in str(err.value) and "CRC" in str(err.value).upper()


def _flip_in_a_page(p, column: str) -> None:
    """One bit flipped in the last byte of ``column``'s chunk in the first row group: the data
    of its last page (compressed), not a page header."""
    rg = pq.ParquetFile(p).metadata.row_group(0)
    [col] = [rg.column(i) for i in range(rg.num_columns) if rg.column(i).path_in_schema == column]
    start = col.data_page_offset
    if col.has_dictionary_page and col.dictionary_page_offset:
        start = min(start, col.dictionary_page_offset)
    data = bytearray(p.read_bytes())
    data[start + col.total_compressed_size - 1] ^= 0x01
    p.write_bytes(bytes(data))


def _summary_rows() -> list[dict[str, object]]:
    return [
        {"input": f"log{i}.csv", "loop": "TIC101", "test": 1, "Kp": 0.9 + i / 100, "ok": "yes"}
        for i in range(50)
    ]


@pytest.mark.parametrize("what", ["wide", "long", "summary"])
def test_relayids_own_parquet_files_carry_page_checksums(tmp_path, what):
    """What relayid writes as Parquet (``write_parquet``: exports and the sample logs, wide and
    long; a batch's ``summary.parquet``) has page CRCs: read back with verification it is the
    data written, and one flipped bit in a page is a CRC failure (without CRCs pyarrow has
    nothing to verify and reads on)."""
    from relayid.batch.summary import write_summary

    s = relay()
    if what == "summary":
        write_summary(_summary_rows(), tmp_path)
        p, column = tmp_path / "summary.parquet", "Kp"
        want = [r["Kp"] for r in _summary_rows()]
    else:
        p, column = tmp_path / f"{what}.parquet", "LOOP7.PV" if what == "wide" else "value"
        writers.write_parquet(p, s, EPOCH, layout=what)
        want = s["LOOP7.PV"][1] if what == "wide" else None
    got = pq.read_table(p, page_checksum_verification=True).column(column).to_pylist()
    if want is not None:
        np.testing.assert_array_equal(got, want)
    else:  # long: the PV rows among the OP rows
        np.testing.assert_array_equal(sorted(got), sorted([*s["LOOP7.PV"][1], *s["LOOP7.OP"][1]]))
    _flip_in_a_page(p, column)
    with pytest.raises(OSError, match="CRC checksum verification failed"):
        pq.read_table(p, page_checksum_verification=True)
    if what != "summary":  # relayid's reader verifies them: one line naming the file
        with pytest.raises(ReaderError, match=rf"{what}\.parquet: damaged Parquet file") as err:
            rio.read(p, u="LOOP7.OP", y="LOOP7.PV")
        assert "\n" not in str(err.value) and "CRC" in str(err.value).upper()


@pytest.mark.parametrize("name", ["ex3_fopdt.parquet", "ex4_sopdt_50ms.long.parquet"])
def test_the_committed_parquet_sample_logs_carry_page_checksums(tmp_path, name):
    import shutil

    from helpers import REPO

    p = tmp_path / name
    shutil.copy(REPO / "sample_logs" / name, p)
    column = "value" if ".long." in name else "TIC101.PV"
    pq.read_table(p, page_checksum_verification=True)
    _flip_in_a_page(p, column)
    with pytest.raises(OSError, match="CRC checksum verification failed"):
        pq.read_table(p, page_checksum_verification=True)


def _text_column(values: list[bytes]) -> pa.Array:
    """A string array of these bytes as they are (pyarrow checks nothing when built so)."""
    offsets = np.concatenate([[0], np.cumsum([len(v) for v in values])]).astype(np.int32)
    return pa.Array.from_buffers(
        pa.string(), len(values), [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(values))]
    )


@pytest.mark.parametrize("damage", [None, "byte", "split"])
def test_text_values_that_are_not_utf8_are_caught_ascii_or_not(tmp_path, damage):
    """PV stored as text: all ASCII (read, the check one pass over the bytes), one byte 0xff,
    or an "é" split across two values (the column's bytes are valid UTF-8 as a whole, its
    values are not): one line naming the column."""
    s = relay()
    t = s["LOOP7.PV"][0]
    vals = [f"{v:.17g}".encode() for v in s["LOOP7.PV"][1]]
    if damage == "byte":
        vals[300] = vals[300][:3] + b"\xff" + vals[300][3:]
    elif damage == "split":
        vals[300], vals[301] = vals[300] + b"\xc3", b"\xa9" + vals[301]
        b"".join(vals).decode("utf-8")  # valid as a whole
    p = tmp_path / "text.parquet"
    pq.write_table(pa.table({"time_s": t, "OP": s["LOOP7.OP"][1], "PV": _text_column(vals)}), p)
    if damage is None:
        rec = rio.read(p, u="OP", y="PV")
        np.testing.assert_array_equal(rec.y.values, s["LOOP7.PV"][1])
        return
    with pytest.raises(ReaderError, match=r"text\.parquet: column 'PV' holds text that is not"):
        rio.read(p, u="OP", y="PV")


def _long(tmp_path, name="long.parquet"):
    s = relay()
    p = tmp_path / name
    writers.write_parquet(p, s, EPOCH, layout="long", row_group_size=200)
    return s, p


def test_row_group_with_min_above_max_is_read_and_warned(tmp_path):
    s, p = _long(tmp_path)
    data = bytearray(p.read_bytes())
    (flen,) = struct.unpack_from("<I", data, len(data) - 8)
    start = len(data) - 8 - flen
    # the tag statistics (max, min) of the row groups of LOOP7.PV: 3, 4, 5
    occ = [m.start() + start for m in re.finditer(rb"LOOP7\.PV", bytes(data[start:]))]
    assert len(occ) == 6
    data[occ[2] + 7] ^= 0x10  # row group 4's max "LOOP7.PV" -> "LOOP7.PF", below its min
    p.write_bytes(bytes(data))
    rec = rio.read(p, u="LOOP7.OP", y="LOOP7.PV")
    np.testing.assert_array_equal(rec.y.values, s["LOOP7.PV"][1])
    assert len(rec.y) == 600
    w = [x for x in rec.warnings if x.code == "corrupt-statistics"]
    assert w and "long.parquet" in w[0].message and "row group 4" in w[0].message


def test_null_tags_in_long_parquet_are_counted_and_warned(tmp_path):
    s, p = _long(tmp_path)
    t = pq.read_table(p)
    tags = t.column("tag").to_pylist()
    for i in (5, 250, 410):
        tags[i] = None
    t = t.set_column(0, "tag", pa.array(tags, pa.string()))
    pq.write_table(t, p)
    rec = rio.read(p, u="LOOP7.OP", y="LOOP7.PV")
    w = [x for x in rec.warnings if x.code == "null-tags"]
    assert w and "3 row(s) with no tag" in w[0].message and "long.parquet" in w[0].message
    assert len(rec.u) + len(rec.y) == 1200 - 3
    sigs = rio.list_signals(p)
    assert sum(x.count for x in sigs) == 1200 - 3
    assert "null-tags" in [x.code for x in sigs.warnings]


def _long_csv(path, s, quality):
    """A long CSV (tag, timestamp, value, quality) of ``s``, quality per row of each tag."""
    lines = ["tag,timestamp,value,quality"]
    for name, (t, v) in s.items():
        q = quality(name, len(t))
        for ti, vi, qi in zip(t, v, q, strict=True):
            stamp = (EPOCH + dt.timedelta(seconds=float(ti))).strftime("%Y-%m-%dT%H:%M:%S.%fZ")
            lines.append(f"{name},{stamp},{float(vi)!r},{qi}")
    path.write_text("\n".join(lines) + "\n")
    return path


def test_one_opc_ua_sized_code_does_not_flip_an_opc_da_column(tmp_path):
    s = relay()
    bad_rows = np.arange(100, 130)  # 30 rows of OPC DA quality 0 (bad) on PV

    def quality(name, n):
        q = np.full(n, 192)
        if name == "LOOP7.PV":
            q[bad_rows] = 0
            q[400] = 256  # one code outside OPC DA, inside OPC UA's range
        return q

    p = _long_csv(tmp_path / "da.csv", s, quality)
    rec = rio.read(p, u="LOOP7.OP", y="LOOP7.PV")
    assert rec.source.details["quality_convention"]["y"].startswith("OPC DA")
    keep = np.ones(600, bool)
    keep[bad_rows] = False
    keep[400] = False
    np.testing.assert_array_equal(rec.y.values, s["LOOP7.PV"][1][keep])
    w = [x for x in rec.warnings if x.code == "bad-values-dropped"]
    assert w and "dropped 31 of 600" in w[0].message and "da.csv" in w[0].message


def test_opc_ua_column_stays_opc_ua(tmp_path):
    s = relay()

    def quality(name, n):
        q = np.zeros(n, dtype=np.int64)  # Good
        q[::50] = 0x80000000  # Bad
        return q

    p = _long_csv(tmp_path / "ua.csv", s, quality)
    rec = rio.read(p, u="LOOP7.OP", y="LOOP7.PV")
    assert rec.source.details["quality_convention"]["y"].startswith("OPC UA")
    assert len(rec.y) == 600 - 12


def _wide_csv(path, s, year_at=None):
    t = s["LOOP7.PV"][0]
    lines = ["timestamp,OP,PV"]
    for i, ti in enumerate(t):
        stamp = (EPOCH + dt.timedelta(seconds=float(ti))).strftime("%Y-%m-%d %H:%M:%S.%fZ")
        if year_at is not None and i == year_at[0]:
            stamp = year_at[1] + stamp[4:]
        op, pv = float(s["LOOP7.OP"][1][i]), float(s["LOOP7.PV"][1][i])
        lines.append(f"{stamp},{op!r},{pv!r}")
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("year", ["1716", "9999"])
def test_one_row_stamped_centuries_away_moves_neither_epoch_nor_times(tmp_path, year):
    s = relay()
    p = _wide_csv(tmp_path / f"y{year}.csv", s, (250, year))
    rec = rio.read(p, u="OP", y="PV")
    assert rec.epoch == EPOCH
    near = rec.y.t > -1e6  # the 1716 row is left to the screen, far before the epoch
    keep = np.ones(600, bool)
    keep[250] = False
    np.testing.assert_array_equal(rec.y.t[near], s["LOOP7.PV"][0][keep])
    np.testing.assert_array_equal(rec.y.values[near], s["LOOP7.PV"][1][keep])
    from relayid.analyze import analyze_file

    d = analyze_file(p, u="OP", y="PV").to_dict()
    assert d["source"]["epoch"] == "2026-03-05T07:00:00+00:00"
    stamps = set(re.findall(r'"(\d{4}-\d\d-\d\dT[^"]*)"', json.dumps(d)))
    assert stamps == {"2026-03-05T07:00:00+00:00", "2026-03-05T07:04:59.500000+00:00"}
    assert {"implausible-times", "bad-timestamps-dropped"} & {w["code"] for w in d["warnings"]}
    sigs = rio.list_signals(p)
    assert all(x.last_s == 299.5 for x in sigs)  # [s] from the 2026 epoch
    if year == "9999":  # not a time at all (it wrapped to 1815 in int64 ns)
        assert all(x.first_time.startswith("2026-03-05T07:00:00") for x in sigs)


def test_empty_tags_in_long_csv_are_counted_and_warned(tmp_path):
    s = relay()

    def quality(name, n):
        return np.full(n, 192)

    p = _long_csv(tmp_path / "t.csv", s, quality)
    lines = p.read_text().splitlines()
    for i in (10, 700):
        lines[i] = lines[i].split(",", 1)[1].join([",", ""])
    p.write_text("\n".join(lines) + "\n")
    rec = rio.read(p, u="LOOP7.OP", y="LOOP7.PV")
    assert len(rec.u) + len(rec.y) == 1200 - 2
    w = [x for x in rec.warnings if x.code == "null-tags"]
    assert w and "2 row(s) with no tag" in w[0].message and "t.csv" in w[0].message
    assert "null-tags" in [x.code for x in rio.list_signals(p).warnings]
