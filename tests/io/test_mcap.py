"""MCAP reader: round trips through the real writers, time sources, truncation, every error."""

from __future__ import annotations

import datetime as dt
import subprocess
import sys

import numpy as np
import pytest

from relayid import testing as rx
from relayid.errors import ReaderError, SignalNotFoundError, TruncatedFileError
from relayid.io import ReadOptions, detect_format, list_signals, read
from relayid.io.ros import decoding, msgdefs
from relayid.io.ros import mcap as rmcap
from relayid.io.ros.msgdefs import decoder as msgdefs_decoder

EPOCH = dt.datetime(2026, 3, 5, 8, 0, 0, 250000, tzinfo=dt.timezone.utc)


def _series(n: int = 400) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    t = np.arange(n) * 0.01
    tu = np.arange(n // 2) * 0.02 + 0.003  # u on its own, slower clock
    rng = np.random.default_rng(3)
    return {
        "/loop/u": (tu, np.where(np.sin(tu * 3) > 0, 1.5, -0.5)),
        "/plant/state.y": (t, np.sin(t) * 3.3 + rng.normal(0, 1e-3, n)),
        "/plant/state.sp": (t, np.full(n, 0.5)),
    }


def _ns(t: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(t) * 1e9).astype(np.int64)


def _abs_ns(rec_epoch: dt.datetime, t: np.ndarray) -> np.ndarray:
    off = round((rec_epoch - EPOCH).total_seconds() * 1e6) * 1000
    return _ns(t) + off


WRITERS = {
    "ros2-zstd": lambda p, s, **kw: rx.write_mcap_ros2(p, s, EPOCH, **kw),
    "ros2-lz4": lambda p, s, **kw: rx.write_mcap_ros2(p, s, EPOCH, compression="lz4", **kw),
    "ros2-none": lambda p, s, **kw: rx.write_mcap_ros2(p, s, EPOCH, compression="none", **kw),
    "json": lambda p, s, **kw: rx.write_mcap_json(p, s, EPOCH, **kw),
    "protobuf": lambda p, s, **kw: rx.write_mcap_protobuf(p, s, EPOCH, **kw),
}


@pytest.mark.parametrize("kind", list(WRITERS))
def test_mcap_round_trip_values_and_times_exact(tmp_path, kind):
    s = _series()
    p = WRITERS[kind](tmp_path / "rec.mcap", s)
    assert detect_format(p) == "mcap"
    rec = read(p, u="/loop/u", y="/plant/state.y", sp="/plant/state.sp")
    for role, name in (("u", "/loop/u"), ("y", "/plant/state.y"), ("sp", "/plant/state.sp")):
        sig = rec.signals[role]
        assert sig.name == name
        np.testing.assert_array_equal(sig.values, s[name][1])
        np.testing.assert_array_equal(_abs_ns(rec.epoch, sig.t), _ns(s[name][0]))
    assert rec.u.kind == "step" and rec.y.kind == "linear"
    assert rec.epoch == EPOCH  # earliest message used: y at t = 0
    assert rec.source.format == "mcap" and len(rec.source.sha256 or "") == 64
    assert rec.source.names == {"u": "/loop/u", "y": "/plant/state.y", "sp": "/plant/state.sp"}
    assert rec.source.details["message_counts"] == {"/loop/u": 200, "/plant/state": 400}
    assert rec.source.details["expected_counts"] == {"/loop/u": 200, "/plant/state": 400}
    assert rec.warnings == ()


@pytest.mark.parametrize("kind", list(WRITERS))
def test_mcap_header_time_source_uses_stamp_not_log_time(tmp_path, kind):
    s = _series()
    p = WRITERS[kind](tmp_path / "rec.mcap", s, log_delay=0.25)
    log = read(p, u="/plant/state.sp", y="/plant/state.y")
    hdr = read(p, u="/plant/state.sp", y="/plant/state.y", time_source="header")
    np.testing.assert_array_equal(_abs_ns(hdr.epoch, hdr.y.t), _ns(s["/plant/state.y"][0]))
    np.testing.assert_array_equal(
        _abs_ns(log.epoch, log.y.t), _ns(s["/plant/state.y"][0]) + 250_000_000
    )
    assert hdr.source.details["time_source"] == "header"


def test_mcap_header_time_source_without_header_is_refused(tmp_path):
    p = rx.write_mcap_ros2(tmp_path / "rec.mcap", _series(), EPOCH)
    with pytest.raises(ReaderError, match=r"rec\.mcap: topic /loop/u .*has no header\.stamp"):
        read(p, u="/loop/u", y="/plant/state.y", time_source="header")


def test_mcap_bad_time_source_is_refused(tmp_path):
    p = rx.write_mcap_ros2(tmp_path / "rec.mcap", _series(), EPOCH)
    with pytest.raises(ReaderError, match="time source must be 'log' or 'header'"):
        read(p, u="/loop/u", y="/plant/state.y", time_source="gps")


def test_mcap_single_field_topic_is_named_by_topic_and_data_alias_works(tmp_path):
    p = rx.write_mcap_ros2(tmp_path / "rec.mcap", _series(), EPOCH)
    rec = read(p, u="/loop/u.data", y="/plant/state.y")
    assert rec.u.name == "/loop/u"
    names = [x.name for x in list_signals(p)]
    assert "/loop/u" in names and "/loop/u.data" not in names


def test_mcap_roles_picked_from_conventional_names(tmp_path):
    t = np.arange(50) * 0.1
    p = rx.write_mcap_ros2(tmp_path / "rec.mcap", {"/pid/op": (t, t), "/pid/pv": (t, -t)}, EPOCH)
    rec = read(p)
    assert (rec.u.name, rec.y.name) == ("/pid/op", "/pid/pv")
    assert [w.code for w in rec.warnings] == ["signals-picked"]


def test_mcap_list_signals_counts_times_and_types(tmp_path):
    p = rx.write_mcap_ros2(tmp_path / "rec.mcap", _series(), EPOCH)
    by = {x.name: x for x in list_signals(p)}
    assert by["/loop/u"].count == 200 and by["/loop/u"].type == "float64"
    assert by["/plant/state.y"].count == 400
    assert by["/plant/state.count"].type == "int32"
    assert by["/plant/state.header.stamp.sec"].type == "int32"
    assert by["/loop/u"].first_s == pytest.approx(0.003)
    assert by["/plant/state.y"].median_interval_s == pytest.approx(0.01)
    assert by["/plant/state.y"].first_time == EPOCH.isoformat()


def test_mcap_many_layouts_fall_back_to_message_by_message(tmp_path, monkeypatch):
    """Strings of varying length before the numbers: one layout each; beyond the bulk limit the
    rest are decoded one by one, with the same result."""
    s = _series()
    p = rx.write_mcap_ros2(tmp_path / "rec.mcap", s, EPOCH)
    bulk = read(p, u="/plant/state.sp", y="/plant/state.y")
    monkeypatch.setattr(msgdefs_decoder, "_MAX_LAYOUTS", 1)
    slow = read(p, u="/plant/state.sp", y="/plant/state.y")
    np.testing.assert_array_equal(bulk.y.values, slow.y.values)
    np.testing.assert_array_equal(slow.y.values, s["/plant/state.y"][1])


def test_mcap_truncated_in_half_gives_messages_before_damage(tmp_path):
    s = _series(4000)
    p = rx.write_mcap_ros2(tmp_path / "rec.mcap", s, EPOCH, chunk_size=4096)
    data = (tmp_path / "rec.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    rec = read(cut, u="/loop/u", y="/plant/state.y")
    assert rec.warnings[0].code == "truncated-file"
    assert "truncated" in rec.warnings[0].message
    n = len(rec.y)
    assert 0 < n < 4000
    np.testing.assert_array_equal(rec.y.values, s["/plant/state.y"][1][:n])
    assert len(list_signals(cut)) > 0
    del p


def test_mcap_without_summary_reads_all_but_warns(tmp_path):
    """Cut after the data section: every message is there, but the counts cannot be checked."""
    p = rx.write_mcap_ros2(tmp_path / "rec.mcap", _series(), EPOCH)
    data = (tmp_path / "rec.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    rec = read(cut, u="/loop/u", y="/plant/state.y")
    assert len(rec.y) == 400
    assert [w.code for w in rec.warnings] == ["truncated-file"]
    assert "expected_counts" not in rec.source.details
    del p


def test_mcap_truncated_before_first_message_is_a_clear_error(tmp_path):
    p = rx.write_mcap_ros2(tmp_path / "rec.mcap", _series(), EPOCH)
    data = (tmp_path / "rec.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 5])  # inside the one zstd chunk: nothing complete
    with pytest.raises(TruncatedFileError, match=r"cut\.mcap: the file is truncated"):
        read(cut, u="/loop/u", y="/plant/state.y")
    cut.write_bytes(data[:12])
    with pytest.raises(ReaderError, match=r"cut\.mcap: "):
        read(cut, u="/loop/u", y="/plant/state.y")
    del p


def test_mcap_empty_and_foreign_files_are_refused(tmp_path):
    empty = tmp_path / "e.mcap"
    empty.write_bytes(b"")
    with pytest.raises(ReaderError, match=r"e\.mcap: the file is empty"):
        read(empty, format="mcap")
    other = tmp_path / "o.mcap"
    other.write_bytes(b"time,u,y\n0,1,2\n")
    with pytest.raises(ReaderError, match=r"o\.mcap: not an MCAP file"):
        read(other, format="mcap")
    with pytest.raises(ReaderError, match=r"o\.mcap: not an MCAP file"):
        list_signals(other, format="mcap")
    assert not rmcap.sniff(str(other)) and not rmcap.sniff(str(tmp_path / "missing"))


def test_mcap_missing_signal_lists_candidates(tmp_path):
    p = rx.write_mcap_ros2(tmp_path / "rec.mcap", _series(), EPOCH)
    with pytest.raises(
        SignalNotFoundError,
        match=r"rec\.mcap: no signal '/loop/x'; it has: .*/plant/state\.y, .*/loop/u",
    ):
        read(p, u="/loop/x", y="/plant/state.y")


def _raw_mcap(path, encoding, schema_name, schema_enc, schema, payloads):
    from mcap.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema(schema_name, schema_enc, schema)
        cid = w.register_channel("/x", encoding, sid)
        for i, pl in enumerate(payloads):
            w.add_message(cid, 1000 + i, pl, 1000 + i)
        w.finish()
    return path


def test_mcap_unknown_message_encoding_is_refused_in_one_line(tmp_path):
    p = _raw_mcap(tmp_path / "w.mcap", "flatbuffer", "T", "flatbuffer", b"", [b"\x00" * 8])
    with pytest.raises(
        ReaderError, match=r"w\.mcap: topic /x \(T\): message encoding 'flatbuffer'"
    ):
        read(p)
    with pytest.raises(ReaderError, match="cannot be decoded") as err:
        read(p, u="/x.a", y="/x.b")
    assert "\n" not in str(err.value)


def test_mcap_string_topic_has_no_numeric_field(tmp_path):
    p = _raw_mcap(
        tmp_path / "s.mcap", "cdr", "std_msgs/msg/String", "ros2msg", b"string data\n",
        [b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00"],
    )  # fmt: skip
    with pytest.raises(
        SignalNotFoundError, match=r"topic /x \(std_msgs/msg/String\) has no numeric"
    ):
        read(p, u="/x", y="/x")
    with pytest.raises(SignalNotFoundError, match="no topic has a numeric field"):
        read(p)


def test_mcap_undecodable_payloads_are_counted_in_a_warning(tmp_path):
    good = b"\x00\x01\x00\x00" + np.float64(2.5).tobytes()
    p = _raw_mcap(
        tmp_path / "b.mcap", "cdr", "std_msgs/msg/Float64", "ros2msg", b"float64 data\n",
        [good, b"\x00\x01", good, b"\x00\x01\x00\x00\x01"],
    )  # fmt: skip
    rec = read(p, u="/x", y="/x")
    assert list(rec.y.values) == [2.5, 2.5]
    w = [x for x in rec.warnings if x.code == "undecodable-messages"]
    assert w and "2 of 4 messages on /x could not be decoded" in w[0].message


def test_mcap_bad_definition_is_refused(tmp_path):
    p = _raw_mcap(
        tmp_path / "d.mcap", "cdr", "a/msg/B", "ros2msg", b"int32 a\nfloat64[abc] b\n", [b""]
    )
    with pytest.raises(ReaderError, match=r"d\.mcap: topic /x \(a/msg/B\): cannot parse"):
        read(p)


def test_mcap_protobuf_bad_schema_is_refused(tmp_path):
    p = _raw_mcap(tmp_path / "p.mcap", "protobuf", "a.B", "protobuf", b"\xff\xff\xff", [b""])
    with pytest.raises(ReaderError, match="not a valid FileDescriptorSet"):
        read(p)


def test_mcap_json_numeric_leaves_become_fields(tmp_path):
    msgs = [b'{"a": {"b": 1.5, "c": [1, 2, 3]}, "ok": true, "s": "x"}', b"not json"]
    p = _raw_mcap(tmp_path / "j.mcap", "json", "", "", b"", msgs)
    names = {x.name for x in list_signals(p)}
    assert names == {"/x.a.b", "/x.a.c[0]", "/x.a.c[1]", "/x.a.c[2]", "/x.ok"}
    rec = read(p, u="/x.a.c[2]", y="/x.ok")
    assert list(rec.u.values) == [3.0] and list(rec.y.values) == [1.0]
    assert any(w.code == "undecodable-messages" for w in rec.warnings)


def test_import_relayid_io_does_not_load_mcap_or_rosbags():
    code = (
        "import sys, relayid.io; "
        "bad = [m for m in sys.modules if m.split('.')[0] in ('mcap', 'mcap_ros2', 'rosbags')]; "
        "print(bad)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_read_options_object_is_accepted(tmp_path):
    p = rx.write_mcap_ros2(tmp_path / "rec.mcap", _series(), EPOCH, log_delay=0.5)
    rec = read(
        p, u="/plant/state.sp", y="/plant/state.y", options=ReadOptions(time_source="header")
    )
    assert rec.epoch == EPOCH


# -- bulk paths (Message Index records, vector walk) against the plain record walk -------------


def _bulk_series() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    s = _series(600)
    rng = np.random.default_rng(11)
    te = np.cumsum(rng.uniform(0.001, 0.03, 230))  # an irregular topic that is not read
    s["/extra"] = (te, rng.normal(size=te.size))
    return s


def _snapshot(p, **kw):
    rec = read(p, u="/loop/u", y="/plant/state.y", sp="/plant/state.sp", **kw)
    return rec, {r: (s.t, s.values) for r, s in rec.signals.items()}


def _same(a, b):
    (ra, sa), (rb, sb) = a, b
    assert ra.epoch == rb.epoch and ra.warnings == rb.warnings
    assert ra.source.details == rb.source.details
    for r in sa:
        for x, y in zip(sa[r], sb[r], strict=True):
            assert x.dtype == y.dtype
            np.testing.assert_array_equal(x, y)  # bit-identical


BULK_CASES = [(k, {}) for k in WRITERS] + [
    (k, {"chunk_size": 3000}) for k in WRITERS if k.startswith("ros2")
]


@pytest.mark.parametrize(("kind", "kw"), BULK_CASES)
def test_bulk_chunk_index_gives_the_plain_walks_values_and_times(tmp_path, monkeypatch, kind, kw):
    p = WRITERS[kind](tmp_path / "rec.mcap", _bulk_series(), log_delay=0.03125, **kw)
    taken: list[bool] = []
    orig = rmcap._chunk_bulk

    def spy(*a):
        taken.append(orig(*a))
        return taken[-1]

    monkeypatch.setattr(rmcap.chunks, "_chunk_bulk", spy)
    bulk = _snapshot(p)
    assert taken and all(taken), "the bulk path was not taken"
    with monkeypatch.context() as m:
        m.setattr(decoding, "BULK", False)
        plain = _snapshot(p)
        plain_list = list_signals(p)
        plain_hdr = (
            read(p, u="/plant/state.sp", y="/plant/state.y", time_source="header")
            if kind.startswith("ros2")
            else None
        )
    _same(bulk, plain)
    assert list_signals(p) == plain_list
    if plain_hdr is not None:
        hdr = read(p, u="/plant/state.sp", y="/plant/state.y", time_source="header")
        for r in ("u", "y"):
            np.testing.assert_array_equal(hdr.signals[r].t, plain_hdr.signals[r].t)
            np.testing.assert_array_equal(hdr.signals[r].values, plain_hdr.signals[r].values)


@pytest.mark.parametrize("damage", ["drop", "shift"])
def test_bulk_chunk_index_that_disagrees_falls_back_to_the_record_walk(
    tmp_path, monkeypatch, damage
):
    p = WRITERS["ros2-lz4"](tmp_path / "rec.mcap", _bulk_series(), chunk_size=5000)
    with monkeypatch.context() as m:
        m.setattr(decoding, "BULK", False)
        plain = _snapshot(p)
    orig = rmcap._message_indexes
    results: list[bool] = []
    orig_bulk = rmcap._chunk_bulk

    def bad_index(buf, pos, end):
        out, after = orig(buf, pos, end)
        for parts in out.values():
            rows = np.concatenate(parts).copy()
            if damage == "drop":
                rows = rows[:-1]
            else:
                rows[len(rows) // 2, 1] += 3
            parts[:] = [rows]
        return out, after

    def bulk(*a):
        results.append(orig_bulk(*a))
        return results[-1]

    monkeypatch.setattr(rmcap.chunks, "_message_indexes", bad_index)
    monkeypatch.setattr(rmcap.chunks, "_chunk_bulk", bulk)
    _same(_snapshot(p), plain)
    assert results and not any(results)


def test_vector_walk_matches_the_layout_walk_on_cut_and_odd_payloads():
    """Payloads cut short, longer than the type, and of another CDR representation are decoded
    (or refused) the same way by the vector walk and by the layout-by-layout path."""
    p_types = msgdefs.parse_definitions(
        "t/msg/M",
        "ros2msg",
        "string a\nfloat64 x\nint32[] v\nuint8 b\nfloat32 z\n",
    )
    dec = msgdefs.RosDecoder("t/msg/M", p_types, ros1=False)

    def cdr(a: bytes, x: float, v: list[int], b: int, z: float, big: bool = False) -> bytes:
        import struct

        e = ">" if big else "<"
        out = bytearray(b"\x00\x00\x00\x00" if big else b"\x00\x01\x00\x00")
        body = bytearray()
        body += struct.pack(e + "I", len(a) + 1) + a + b"\x00"
        while len(body) % 8:
            body += b"\x00"
        body += struct.pack(e + "d", x)
        body += struct.pack(e + "I", len(v)) + b"".join(struct.pack(e + "i", k) for k in v)
        body += bytes([b])
        while len(body) % 4:
            body += b"\x00"
        body += struct.pack(e + "f", z)
        return bytes(out + body)

    good = [cdr(b"x" * (i % 5), i * 0.5, list(range(i % 4)), i % 7, i / 3) for i in range(40)]
    odd = [
        good[3][:-2],  # cut short
        good[5][:9],
        good[6] + bytes(16),  # longer than the type
        cdr(b"abc", 2.5, [1, 2], 3, 4.5, big=True),
        b"\x00",
    ]
    payloads = good[:20] + odd + good[20:]
    wanted = ["x", "v[1]", "b", "z"]
    got = dec.decode(payloads, wanted)
    with pytest.MonkeyPatch.context() as m:
        m.setattr(decoding, "BULK", False)
        ref = dec.decode(payloads, wanted)
    assert (got.failed, got.mismatch) == (ref.failed, ref.mismatch) == (3, 1)
    assert got.ok["x"].sum() == 42 and got.ok["v[1]"].sum() == 22
    for w in wanted:
        np.testing.assert_array_equal(got.ok[w], ref.ok[w])
        np.testing.assert_array_equal(got.values[w], ref.values[w])
