"""MCAP container through the ``mcap`` library: its errors mapped onto relayid's warnings and
one-line errors, and the official conformance inputs read record for record."""

from __future__ import annotations

import datetime as dt
import json
import struct
from pathlib import Path

import numpy as np
import pytest

from relayid import testing as rx
from relayid.errors import ReaderError
from relayid.io import read
from relayid.io.ros import mcap as rmcap

EPOCH = dt.datetime(2026, 3, 5, 8, 0, 0, tzinfo=dt.timezone.utc)
CONFORMANCE = Path(__file__).resolve().parents[2] / ".." / "shared" / "mcap_conformance"


def _series(n: int = 2000) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    t = np.arange(n) * 0.01
    return {
        "/loop/u": (t, np.where(np.sin(t * 3) > 0, 1.5, -0.5)),
        "/plant/state.y": (t, np.sin(t) * 3.3),
        "/plant/state.sp": (t, np.full(n, 0.5)),
    }


def _records(buf: bytes, pos: int, end: int):  # type: ignore[no-untyped-def]
    """(opcode, record start, body start, body end) of the MCAP records in ``buf[pos:end]``."""
    while pos + 9 <= end:
        op, ln = buf[pos], struct.unpack_from("<Q", buf, pos + 1)[0]
        yield op, pos, pos + 9, pos + 9 + ln
        pos += 9 + ln


def _chunks(buf: bytes) -> list[tuple[int, int, int]]:
    return [(r, b, e) for op, r, b, e in _records(buf, 8, len(buf)) if op == 0x06]


def test_a_zstd_chunk_whose_crc_is_wrong_is_left_out_by_the_library_check(tmp_path):
    """The chunk decompresses, but the CRC it carries is not its records' (the library's
    ``CRCValidationError``): ``corrupt-chunk``, the other chunks read."""
    p = rx.write_mcap_ros2(tmp_path / "rec.mcap", _series(), EPOCH, chunk_size=4096)
    buf = bytearray(Path(p).read_bytes())
    chunks = _chunks(bytes(buf))
    assert len(chunks) > 4
    _r, b, _e = chunks[2]
    (crc,) = struct.unpack_from("<I", buf, b + 24)
    assert crc != 0  # the writer computes chunk CRCs
    struct.pack_into("<I", buf, b + 24, crc ^ 0x5A5A)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(buf))
    rec = read(bad, u="/loop/u", y="/plant/state.y")
    codes = [w.code for w in rec.warnings]
    assert "corrupt-chunk" in codes
    w = next(w for w in rec.warnings if w.code == "corrupt-chunk")
    assert "CRC does not match" in w.message and str(bad) in w.message
    assert 0 < len(rec.y) < 2000
    # a CRC of 0 means "not computed": the same chunk is read
    struct.pack_into("<I", buf, b + 24, 0)
    bad.write_bytes(bytes(buf))
    rec = read(bad, u="/loop/u", y="/plant/state.y")
    assert "corrupt-chunk" not in [w.code for w in rec.warnings] and len(rec.y) == 2000


def test_a_record_over_the_size_limit_is_refused_in_one_line(tmp_path, monkeypatch):
    p = rx.write_mcap_ros2(tmp_path / "rec.mcap", _series(), EPOCH, chunk_size=4096)
    for part in (rmcap.reader, rmcap.chunks, rmcap.ranged):  # the parts that read the limit
        monkeypatch.setattr(part, "RECORD_LIMIT", 1000)
    with pytest.raises(ReaderError) as err:
        read(p, u="/loop/u", y="/plant/state.y")
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(f"{p}: ") and "CHUNK record has length" in msg
    assert "up to 1000 bytes" in msg


def test_a_length_past_the_end_is_damage_not_a_refused_record(tmp_path):
    """A garbage record length larger than the limit but running past the end of the file is
    where the damage starts: the messages before it are read, with ``truncated-file``."""
    p = rx.write_mcap_ros2(tmp_path / "rec.mcap", _series(), EPOCH, chunk_size=4096)
    buf = bytearray(Path(p).read_bytes())
    r, _b, _e = _chunks(bytes(buf))[3]
    struct.pack_into("<Q", buf, r + 1, 1 << 40)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(buf))
    rec = read(bad, u="/loop/u", y="/plant/state.y")
    assert rec.warnings[0].code == "truncated-file"
    n = len(rec.y)
    assert 0 < n < 2000
    np.testing.assert_array_equal(rec.y.values, _series()["/plant/state.y"][1][:n])


def _unchunked(path: Path, n: int) -> Path:
    from mcap.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f, use_chunking=False)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("std_msgs/msg/Float64", "ros2msg", b"float64 data\n")
        cu = w.register_channel("/u", "cdr", sid)
        cy = w.register_channel("/y", "cdr", sid)
        for i in range(n):
            t = 1_000_000_000 + i * 10_000_000
            w.add_message(cu, t, b"\x00\x01\x00\x00" + struct.pack("<d", i % 2), t)
            w.add_message(cy, t + 1, b"\x00\x01\x00\x00" + struct.pack("<d", i * 0.5), t + 1)
        w.finish()
    return path


def test_unchunked_messages_cut_in_a_record_give_the_messages_before(tmp_path):
    p = _unchunked(tmp_path / "flat.mcap", 500)
    full = read(p, u="/u", y="/y")
    assert len(full.y) == 500 and full.warnings == ()
    np.testing.assert_array_equal(full.y.values, np.arange(500) * 0.5)
    data = p.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2 + 5])  # inside a message record
    rec = read(cut, u="/u", y="/y")
    assert rec.warnings[0].code == "truncated-file"
    n = len(rec.y)
    assert 200 < n < 300
    np.testing.assert_array_equal(rec.y.values, np.arange(n) * 0.5)


def test_a_message_record_shorter_than_its_header_is_damage(tmp_path):
    """The library would read ``length - 22`` bytes, a negative count (the rest of the file):
    relayid stops there, with the messages before."""
    p = _unchunked(tmp_path / "flat.mcap", 100)
    buf = bytearray(p.read_bytes())
    msgs = [r for op, r, _b, _e in _records(bytes(buf), 8, len(buf)) if op == 0x05]
    struct.pack_into("<Q", buf, msgs[41] + 1, 10)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(buf))
    rec = read(bad, u="/u", y="/y")
    assert rec.warnings[0].code == "truncated-file"
    assert len(rec.u) == 21 and len(rec.y) == 20


def _expected_messages(jpath: Path) -> list[tuple[int, int, bytes]]:
    recs = json.loads(jpath.read_text())["records"]
    out = []
    for r in recs:
        if r["type"] == "Message":
            f = dict(r["fields"])
            out.append((int(f["channel_id"]), int(f["log_time"]), bytes(map(int, f["data"]))))
    return out


@pytest.mark.skipif(
    not CONFORMANCE.is_dir(), reason=f"MCAP conformance inputs absent: {CONFORMANCE}"
)
def test_the_conformance_inputs_are_read_message_for_message():
    """Every variant of the official conformance inputs (chunked or not, with or without
    indexes, padding, summary ...): the messages of topic ``example`` with the log times and
    bytes of upstream's expected records, no warning."""
    files = sorted(CONFORMANCE.glob("*/*.mcap"))
    assert len(files) >= 400
    for p in files:
        want = _expected_messages(p.with_suffix(".json"))
        scan = rmcap.scan_mcap(str(p), None)
        assert scan.warnings == [], p.name
        got = [(s.times, s.payloads) for s in scan.streams if s.count]
        if not want:
            assert got == [], p.name
            continue
        ((times, payloads),) = got
        assert list(times) == [t for _c, t, _d in want], p.name
        assert [bytes(x) for x in payloads] == [d for _c, _t, d in want], p.name
        assert scan.expected in (None, {"example": len(want)}), p.name
