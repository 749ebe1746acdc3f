"""Excel workbooks (issue 34): the PI DataLink sample log (title rows above the header, a notes
sheet before the data) read by ``analyze``, ``signals`` and ``batch`` to the true plant; a long
export with digital states; an ``.xlsx`` that is a decompression bomb, or whose members lie
about their sizes, is refused in one line before calamine holds any of it."""

from __future__ import annotations

import datetime as dt
import io
import json
import shutil
import struct
import zipfile

import numpy as np
import pytest
from helpers import REPO, load_json

import relayid.io as rio
from relayid.analyze import analyze_file
from relayid.errors import ReaderError

pytest.importorskip("python_calamine")
openpyxl = pytest.importorskip("openpyxl")

SAMPLE = REPO / "sample_logs" / "ex4_sopdt_50ms.datalink.xlsx"
TRUTH = load_json(REPO / "sample_logs" / "expected" / "truth.json")["ex4_sopdt_50ms"]
UTC = dt.timezone.utc


def test_the_datalink_sample_is_detected_and_its_signals_picked():
    assert rio.detect_format(SAMPLE) == "excel"
    rec = rio.read(SAMPLE)  # no names given: TIC101.OP / .PV / .SP picked
    assert (rec.u.name, rec.y.name, rec.sp.name) == ("TIC101.OP", "TIC101.PV", "TIC101.SP")
    assert rec.source.details["sheet"] == "Data" and rec.source.details["header_row"] == 5
    # 30 s steady, 210 s of test, 30 s after, at 50 ms: 5400 rows from 08:00 (UTC wall clock)
    assert len(rec.u) == 5400 and rec.epoch == dt.datetime(2026, 3, 5, 8, 0, tzinfo=UTC)
    np.testing.assert_allclose(np.diff(rec.y.t), 0.05, rtol=0, atol=1e-6)
    codes = {w.code: w.message for w in rec.warnings}
    assert (
        "skipped 3 rows that are not data rows: 3 before the header" in codes["junk-lines-skipped"]
    )
    assert "timezone-assumed-utc" in codes


def test_the_datalink_sample_gives_the_true_plant():
    report = analyze_file(SAMPLE).to_dict()
    [t] = report["tests"]
    assert abs(t["ultimate"]["Ku"] / TRUTH["Ku"] - 1) < 1e-6
    assert abs(t["ultimate"]["wu"] / TRUTH["wu_rad_s"] - 1) < 1e-6
    # 50 ms: the README's Kp tolerance at that scan (as tests/test_sample_logs.py)
    assert abs(t["estimates"]["Kp"]["value"] / TRUTH["params"]["Kp"] - 1) < 1.2e-3
    r = t["recommended"]
    assert (r["structure"], r["method"]) == ("sopdt", "output-error")
    for k, v in TRUTH["params"].items():
        assert abs(r["params"][k] / v - 1) < 1e-6, (k, r["params"][k], v)
    assert report["source"]["format"] == "excel"


def test_excel_times_are_wall_clock_in_the_timezone():
    rec = rio.read(SAMPLE, timezone="Europe/Amsterdam")  # 08:00 CET is 07:00 UTC
    assert rec.epoch == dt.datetime(2026, 3, 5, 7, 0, tzinfo=UTC)
    assert rec.local_time_at(0) == "2026-03-05 08:00:00 +01:00"


def test_analyze_and_signals_on_the_command_line(run_cli, tmp_path):
    rc, out, err = run_cli("signals", SAMPLE)
    assert rc == 0, err
    assert "3 signals" in out and "TIC101.PV" in out
    rc, _, err = run_cli("analyze", SAMPLE, "-o", tmp_path / "r.json")
    assert rc == 0, err
    assert json.loads((tmp_path / "r.json").read_text())["tests"][0]["periods"]["count"] >= 10


def test_batch_reads_workbooks(tmp_path, run_cli):
    d = tmp_path / "in"
    d.mkdir()
    shutil.copy(SAMPLE, d / "loop.xlsx")
    (d / "broken.xlsx").write_bytes(b"PK\x03\x04 not a workbook")
    rc, _out, err = run_cli("batch", d, "--out", tmp_path / "o", "--jobs", 1)
    assert rc == 0, err
    last = err.strip().splitlines()[-1]
    assert "1 ok, 0 failed" in last and "(.xlsx 1)" in last  # the broken one: passed over
    [row] = [r for r in (tmp_path / "o" / "summary.csv").read_text().splitlines()[1:]]
    assert row.split(",")[0].endswith("loop.xlsx") and ",default,0," in row


def test_a_long_export_with_digital_states(tmp_path):
    wb = openpyxl.Workbook()
    ws = wb.active
    ws.append(["PI DataLink export"])
    ws.append(["Tag", "Timestamp", "Value"])
    t0 = dt.datetime(2026, 3, 5, 8, 0)
    for tag, f in (("U1/OUT.PV", lambda k: 50 + k % 2), ("U1/PV.PV", lambda k: 20 + k / 8)):
        for k in range(40):
            v = "Bad Input" if (tag == "U1/PV.PV" and k == 7) else float(f(k))
            ws.append([tag, t0 + dt.timedelta(seconds=k), v])
    p = tmp_path / "long.xlsx"
    wb.save(p)
    rec = rio.read(p)
    assert (rec.u.name, rec.y.name) == ("U1/OUT.PV", "U1/PV.PV")
    assert len(rec.u) == 40 and len(rec.y) == 39 and 7.0 not in rec.y.t.tolist()
    np.testing.assert_allclose(rec.y.values, [20 + k / 8 for k in range(40) if k != 7])
    assert any(w.code == "bad-values-dropped" for w in rec.warnings)


# -- bounds --------------------------------------------------------------------------------------


def _workbook_zip(members: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("xl/workbook.xml", b"<workbook/>")
        for name, data in members.items():
            z.writestr(name, data)
    return buf.getvalue()


def _state_size(data: bytes, member: str, size: int) -> bytes:
    """The zip with ``member``'s uncompressed size stated as ``size`` (its local header and its
    central directory entry)."""
    b = bytearray(data)
    name = member.encode()
    for sig, off in ((b"PK\x03\x04", 22), (b"PK\x01\x02", 24)):
        name_at = 26 if sig == b"PK\x03\x04" else 28
        start = 30 if sig == b"PK\x03\x04" else 46
        i = b.find(sig)
        while i >= 0:
            n = struct.unpack_from("<H", b, i + name_at)[0]
            if bytes(b[i + start : i + start + n]) == name:
                struct.pack_into("<I", b, i + off, size)
            i = b.find(sig, i + 4)
    return bytes(b)


def test_a_member_inflating_beyond_what_it_states_is_refused(tmp_path):
    """The sheet states 1 KB and inflates to 64 MB (a lying header read by a reader that trusts
    the deflate stream)."""
    data = _workbook_zip({"xl/worksheets/sheet1.xml": b"\0" * (64 << 20)})
    p = tmp_path / "bomb.xlsx"
    p.write_bytes(_state_size(data, "xl/worksheets/sheet1.xml", 1024))
    assert rio.detect_format(p) == "excel"
    with pytest.raises(ReaderError, match=r"bomb\.xlsx: zip member 'xl/worksheets/sheet1\.xml' "):
        rio.read(p)


def test_members_stating_more_than_the_bound_are_refused(tmp_path):
    data = _workbook_zip({"xl/worksheets/sheet1.xml": b"<x/>" * 1000})
    p = tmp_path / "big.xlsx"
    p.write_bytes(_state_size(data, "xl/worksheets/sheet1.xml", 3 << 30))
    with pytest.raises(ReaderError, match=r"big\.xlsx: the workbook's members state \d+ bytes"):
        rio.read(p)


def test_a_ratio_beyond_the_limit_is_refused(tmp_path):
    """70 MB of zeros deflate about 1000-fold: above the 64 MiB any input may inflate to, it is
    the ratio that refuses it."""
    from relayid.io._inflate import inflate_limit

    data = _workbook_zip({"xl/worksheets/sheet1.xml": b"\0" * (70 << 20)})
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        info = z.getinfo("xl/worksheets/sheet1.xml")
    p = tmp_path / "ratio.xlsx"
    p.write_bytes(data)
    if info.file_size <= inflate_limit(info.compress_size):
        pytest.skip("this zlib deflates zeros less than 1000-fold")
    with pytest.raises(ReaderError, match="a decompression bomb"):
        rio.read(p)


@pytest.mark.parametrize("command", ["analyze", "signals"])
def test_damaged_workbooks_are_one_line(tmp_path, run_cli, command):
    p = tmp_path / "old.xls"
    p.write_bytes(b"\xd0\xcf\x11\xe0\xa1\xb1\x1a\xe1" + b"\0" * 600)
    rc, out, err = run_cli(command, p)
    assert rc == 2 and out == ""
    [line] = err.splitlines()
    assert "old.xls: not a readable Excel workbook" in line
    q = tmp_path / "half.xlsx"
    q.write_bytes(SAMPLE.read_bytes()[: SAMPLE.stat().st_size // 2])
    rc, out, err = run_cli(command, q)
    assert rc == 2 and len(err.splitlines()) == 1 and "half.xlsx" in err
