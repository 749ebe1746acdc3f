"""MCAP integrity and conformance (issue 32): summary CRC, the data section's records before the
summary's, the data-section CRC of unchunked files, ``signals`` on every topic (decodable or
not) with the reader's warnings, and the official conformance inputs
(``../shared/mcap_conformance``)."""

from __future__ import annotations

import collections
import contextlib
import io
import json
import struct
from pathlib import Path

import numpy as np
import pytest

from relayid import cli
from relayid.errors import ReaderError
from relayid.io import list_signals, read

CONFORMANCE = Path(__file__).resolve().parents[2] / ".." / "shared" / "mcap_conformance"
F64 = b"float64 data\n"
N = 60


def _cdr(x: float) -> bytes:
    return b"\x00\x01\x00\x00" + np.float64(x).tobytes()


def _u(i: int) -> float:
    return 1.0 if (i // 5) % 2 else -1.0


def _y(i: int) -> float:
    return 0.25 * i + 100.0


def _write(path: Path, *, topics=("/u", "/y"), encoding="cdr", **kw) -> Path:
    """Two Float64 topics of N messages each (u: +-1 square wave, y: a ramp)."""
    from mcap.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f, **kw)
        w.start()
        sid = w.register_schema("std_msgs/msg/Float64", "ros2msg", F64)
        ids = [w.register_channel(t, encoding, sid) for t in topics]
        for i in range(N):
            t = (i + 1) * 10**8
            w.add_message(ids[0], t, _cdr(_u(i)), t)
            if len(ids) > 1:
                w.add_message(ids[1], t, _cdr(_y(i)), t)
        w.finish()
    return path


def _summary_start(data: bytes) -> int:
    (start,) = struct.unpack_from("<Q", data, len(data) - 8 - 4 - 8 - 8)
    return start


def _signals(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main(["signals", *argv])
    return rc, out.getvalue(), err.getvalue()


def test_summary_that_repeats_channels_but_not_schemas_is_read(tmp_path):
    p = _write(tmp_path / "rch.mcap", repeat_channels=True, repeat_schemas=False)
    rc, out, err = _signals("--json", str(p))
    assert rc == 0, err
    doc = json.loads(out)
    assert {s["name"]: s["count"] for s in doc["signals"]} == {"/u": N, "/y": N}
    rec = read(p, u="/u", y="/y")
    np.testing.assert_array_equal(rec.y.values, [_y(i) for i in range(N)])


def test_summary_crc_mismatch_is_warned_and_the_summary_ignored(tmp_path):
    p = _write(tmp_path / "s.mcap")
    data = bytearray(p.read_bytes())
    k = data.index(b"/y", _summary_start(bytes(data)))
    data[k + 1] ^= 0x01  # "/y" -> "/x" in the summary's channel record
    p.write_bytes(bytes(data))
    rec = read(p, u="/u", y="/y")
    codes = [w.code for w in rec.warnings]
    assert "summary-crc" in codes
    assert "s.mcap" in next(w.message for w in rec.warnings if w.code == "summary-crc")
    np.testing.assert_array_equal(rec.y.values, [_y(i) for i in range(N)])
    sigs = list_signals(p)
    assert {s.name: s.count for s in sigs} == {"/u": N, "/y": N}
    assert "summary-crc" in [w.code for w in sigs.warnings]


def test_summary_channels_never_override_the_data_sections(tmp_path):
    """A summary (without CRC) whose channel records name the topics the other way round: the
    data section's records decide which messages are u and which y."""
    p = _write(tmp_path / "swap.mcap", enable_crcs=False)
    data = bytearray(p.read_bytes())
    start = _summary_start(bytes(data))
    ku, ky = data.index(b"/u", start), data.index(b"/y", start)
    data[ku : ku + 2], data[ky : ky + 2] = b"/y", b"/u"
    p.write_bytes(bytes(data))
    rec = read(p, u="/u", y="/y")
    np.testing.assert_array_equal(rec.u.values, [_u(i) for i in range(N)])
    np.testing.assert_array_equal(rec.y.values, [_y(i) for i in range(N)])
    w = [x for x in rec.warnings if x.code == "summary-mismatch"]
    assert w and "swap.mcap" in w[0].message and "channel 1" in w[0].message


def test_summary_schema_never_overrides_the_chunks(tmp_path):
    p = _write(tmp_path / "sch.mcap", enable_crcs=False)
    data = bytearray(p.read_bytes())
    k = data.index(F64, _summary_start(bytes(data)))
    data[k : k + len(F64)] = b"float32 data\n"
    p.write_bytes(bytes(data))
    rec = read(p, u="/u", y="/y")
    np.testing.assert_array_equal(rec.y.values, [_y(i) for i in range(N)])
    assert "summary-mismatch" in [w.code for w in rec.warnings]


def test_flipped_summary_channel_id_does_not_merge_or_add_topics(tmp_path):
    p = _write(tmp_path / "id.mcap", enable_crcs=False)
    data = bytearray(p.read_bytes())
    start = _summary_start(bytes(data))
    # a Channel record (opcode 0x04, length, id uint16): the second one is /y's (id 2)
    k = data.index(b"\x04", data.index(b"\x04", start) + 1)
    assert struct.unpack_from("<H", data, k + 9)[0] == 2
    data[k + 9] ^= 0x03  # id 2 -> 1, the id of /u
    p.write_bytes(bytes(data))
    sigs = list_signals(p)
    assert {s.name: s.count for s in sigs} == {"/u": N, "/y": N}
    assert "summary-mismatch" in [w.code for w in sigs.warnings]
    rec = read(p, u="/u", y="/y")
    np.testing.assert_array_equal(rec.u.values, [_u(i) for i in range(N)])


def test_unchunked_data_section_crc_mismatch_is_one_line(tmp_path):
    p = _write(tmp_path / "flat.mcap", use_chunking=False, enable_data_crcs=True)
    data = bytearray(p.read_bytes())
    k = data.index(np.float64(_y(30)).tobytes())
    data[k + 6] ^= 0x10  # one bit of one y sample
    p.write_bytes(bytes(data))
    with pytest.raises(ReaderError, match=r"flat\.mcap: the MCAP data section does not match"):
        read(p, u="/u", y="/y")
    rc, out, err = _signals(str(p))
    assert rc != 0 and err.count("\n") == 1 and "flat.mcap" in err and "CRC" in err


def test_unchunked_file_with_intact_crc_reads(tmp_path):
    p = _write(tmp_path / "flat.mcap", use_chunking=False, enable_data_crcs=True)
    rec = read(p, u="/u", y="/y")
    np.testing.assert_array_equal(rec.y.values, [_y(i) for i in range(N)])
    assert not [w for w in rec.warnings if "crc" in w.code or "summary" in w.code]


def test_signals_lists_an_undecodable_topic_with_its_count(tmp_path):
    p = _write(tmp_path / "fb.mcap", topics=("/only",), encoding="flatbuffer")
    rc, out, err = _signals("--json", str(p))
    assert rc == 0, err
    doc = json.loads(out)
    assert doc["signals"] == []
    (o,) = doc["not_analysable"]
    assert (o["topic"], o["messages"]) == ("/only", N)
    assert "flatbuffer" in o["reason"]
    rc, out, err = _signals(str(p))
    assert rc == 0 and "/only" in out and f"{N} messages" in out and "flatbuffer" in out


def test_signals_shows_reader_warnings_in_text_and_json(tmp_path):
    p = _write(tmp_path / "cut.mcap", chunk_size=256)
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])
    rc, out, err = _signals("--json", str(p))
    assert rc == 0, err
    doc = json.loads(out)
    assert "truncated-file" in [w["code"] for w in doc["warnings"]]
    rc, out, err = _signals(str(p))
    assert rc == 0 and "warning [truncated-file]" in out and "cut.mcap" in out


def _expected(path: Path) -> dict[str, int]:
    """Topic -> message count from upstream's expected-records JSON beside the file."""
    doc = json.loads(path.with_suffix(".json").read_text())
    topics: dict[str, str] = {}
    counts: collections.Counter[str] = collections.Counter()
    for r in doc["records"]:
        f = dict(r["fields"])
        if r["type"] == "Channel":
            topics[f["id"]] = f["topic"]
        elif r["type"] == "Message":
            counts[topics[f["channel_id"]]] += 1
    return {t: counts.get(t, 0) for t in topics.values()}


@pytest.mark.skipif(
    not CONFORMANCE.is_dir(),
    reason=f"MCAP conformance inputs not found at {CONFORMANCE} (shared/ beside the repo)",
)
def test_every_official_conformance_input_lists_its_topics_and_counts():
    files = sorted(CONFORMANCE.glob("*/*.mcap"))
    assert len(files) == 416
    wrong = []
    for p in files:
        rc, out, err = _signals("--json", str(p))
        if rc != 0:
            wrong.append(f"{p.name}: exit {rc}: {err.strip()}")
            continue
        doc = json.loads(out)
        got = {o["topic"]: o["messages"] for o in doc["not_analysable"]}
        if got != _expected(p) or doc["signals"] or doc["warnings"]:
            wrong.append(f"{p.name}: {got} {doc['signals']} {doc['warnings']}")
    assert not wrong, f"{len(wrong)} of {len(files)}:\n" + "\n".join(wrong[:20])


def _writer_options() -> list[dict]:
    """Every combination of the python ``mcap`` Writer's options that change the file's
    layout (chunking and compression, indexes, repeated schemas/channels, statistics, summary
    offsets, CRCs)."""
    import itertools

    from mcap.writer import CompressionType, IndexType

    out = []
    layouts = [dict(use_chunking=False)] + [
        dict(use_chunking=True, compression=c, chunk_size=s)
        for c in (CompressionType.NONE, CompressionType.ZSTD, CompressionType.LZ4)
        for s in (256, 1 << 20)
    ]
    for lay, idx, rs, rc, stats, offs, crc in itertools.product(
        layouts,
        (IndexType.ALL, IndexType.NONE),
        (True, False),
        (True, False),
        (True, False),
        (True, False),
        (True, False),
    ):
        out.append(
            dict(
                **lay,
                index_types=idx,
                repeat_schemas=rs,
                repeat_channels=rc,
                use_statistics=stats,
                use_summary_offsets=offs,
                enable_crcs=crc,
                enable_data_crcs=crc,
            )
        )
    return out


def test_every_python_writer_option_combination_lists_the_topics_and_counts(tmp_path):
    wrong = []
    options = _writer_options()
    for k, kw in enumerate(options):
        p = _write(tmp_path / f"w{k}.mcap", **kw)
        sigs = list_signals(p)
        got = {s.name: s.count for s in sigs}
        if got != {"/u": N, "/y": N} or sigs.warnings or sigs.other:
            wrong.append(f"{kw}: {got} {sigs.warnings} {sigs.other}")
        rec = read(p, u="/u", y="/y")
        if list(rec.y.values) != [_y(i) for i in range(N)] or rec.warnings:
            wrong.append(f"{kw}: read {rec.warnings}")
        p.unlink()
    assert len(options) == 448
    assert not wrong, f"{len(wrong)} of {len(options)}:\n" + "\n".join(wrong[:10])
