"""ROS 1 and ROS 2 bag readers: round trips through rosbags' writers, truncation, metadata
counts, every error."""

from __future__ import annotations

import datetime as dt
import os

import numpy as np
import pytest

from relayid import testing as rx
from relayid.errors import ReaderError, SignalNotFoundError, TruncatedFileError
from relayid.io import ReadOptions, detect_format, list_signals, read
from relayid.io.ros import bag1, bag2, db3, decoding
from relayid.io.ros import mcap as rmcap

EPOCH = dt.datetime(2025, 11, 2, 1, 30, 0, 500, tzinfo=dt.timezone.utc)


def _series(n: int = 300) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    t = np.arange(n) * 0.02
    tu = np.arange(n // 3) * 0.06 + 0.001
    return {
        "/loop/u": (tu, np.where(np.cos(tu * 2) > 0, 2.0, -1.0)),
        "/plant/state.y": (t, np.cos(t) * 7.1 + 0.3),
        "/plant/state.sp": (t, np.full(n, 0.3)),
    }


def _ns(t):
    return np.round(np.asarray(t) * 1e9).astype(np.int64)


def _abs_ns(epoch, t):
    return _ns(t) + round((epoch - EPOCH).total_seconds() * 1e6) * 1000


WRITERS = {
    "bag1-none": lambda p, s, **kw: rx.write_rosbag1(p / "r.bag", s, EPOCH, **kw),
    "bag1-lz4": lambda p, s, **kw: rx.write_rosbag1(p / "r.bag", s, EPOCH, compression="lz4", **kw),
    "bag1-bz2": lambda p, s, **kw: rx.write_rosbag1(
        p / "r.bag", s, EPOCH, compression="bz2", chunk_threshold=2000, **kw
    ),
    "bag2-sqlite3": lambda p, s, **kw: rx.write_rosbag2(p / "bag", s, EPOCH, **kw),
    "bag2-mcap": lambda p, s, **kw: rx.write_rosbag2(p / "bag", s, EPOCH, storage="mcap", **kw),
    "bag2-file-zstd": lambda p, s, **kw: rx.write_rosbag2(
        p / "bag", s, EPOCH, storage="mcap", compression="file", **kw
    ),
    "bag2-message-zstd": lambda p, s, **kw: rx.write_rosbag2(
        p / "bag", s, EPOCH, compression="message", **kw
    ),
}


@pytest.mark.parametrize("kind", list(WRITERS))
def test_bag_round_trip_values_and_times_exact(tmp_path, kind):
    s = _series()
    p = WRITERS[kind](tmp_path, s)
    fmt = "rosbag1" if kind.startswith("bag1") else "ros2bag"
    assert detect_format(p) == fmt
    rec = read(p, u="/loop/u", y="/plant/state.y", sp="/plant/state.sp")
    for role, name in (("u", "/loop/u"), ("y", "/plant/state.y"), ("sp", "/plant/state.sp")):
        np.testing.assert_array_equal(rec.signals[role].values, s[name][1])
        np.testing.assert_array_equal(_abs_ns(rec.epoch, rec.signals[role].t), _ns(s[name][0]))
    assert rec.epoch == EPOCH
    assert rec.source.format == fmt
    assert rec.source.details["message_counts"] == {"/loop/u": 100, "/plant/state": 300}
    assert rec.source.details["expected_counts"] == {"/loop/u": 100, "/plant/state": 300}
    assert rec.warnings == ()
    by = {x.name: x for x in list_signals(p)}
    assert by["/plant/state.y"].count == 300 and by["/loop/u"].count == 100


@pytest.mark.parametrize("kind", ["bag1-lz4", "bag2-sqlite3", "bag2-mcap"])
def test_bag_header_time_source(tmp_path, kind):
    s = _series()
    p = WRITERS[kind](tmp_path, s, log_delay=0.125)
    rec = read(p, u="/plant/state.sp", y="/plant/state.y", time_source="header")
    np.testing.assert_array_equal(_abs_ns(rec.epoch, rec.y.t), _ns(s["/plant/state.y"][0]))
    log = read(p, u="/plant/state.sp", y="/plant/state.y")
    assert (log.epoch - rec.epoch).total_seconds() == pytest.approx(0.125)
    with pytest.raises(ReaderError, match=r"topic /loop/u \(std_msgs/msg/Float64\) has no header"):
        read(p, u="/loop/u", y="/plant/state.y", time_source="header")


def test_ros2_single_storage_files_and_metadata_path(tmp_path):
    s = _series()
    d = rx.write_rosbag2(tmp_path / "a", s, EPOCH)
    db3 = next(f for f in os.listdir(d) if f.endswith(".db3"))
    for p in (os.path.join(d, db3), os.path.join(d, "metadata.yaml")):
        assert detect_format(p) == "ros2bag"
        rec = read(p, u="/loop/u", y="/plant/state.y")
        np.testing.assert_array_equal(rec.y.values, s["/plant/state.y"][1])
    m = rx.write_rosbag2(tmp_path / "b", s, EPOCH, storage="mcap")
    mf = next(f for f in os.listdir(m) if f.endswith(".mcap"))
    assert detect_format(os.path.join(m, mf)) == "mcap"
    rec = read(os.path.join(m, mf), u="/loop/u", y="/plant/state.y", format="ros2bag")
    np.testing.assert_array_equal(rec.u.values, s["/loop/u"][1])


def test_ros2_metadata_counting_more_messages_gives_a_warning(tmp_path):
    d = rx.write_rosbag2(tmp_path / "bag", _series(), EPOCH)
    meta = os.path.join(d, "metadata.yaml")
    text = open(meta).read()
    assert "message_count: 300" in text
    with open(meta, "w") as f:
        f.write(text.replace("message_count: 300", "message_count: 310"))
    rec = read(d, u="/loop/u", y="/plant/state.y")
    w = [x for x in rec.warnings if x.code == "missing-messages"]
    assert w and "read 300 of the 310 messages on /plant/state" in w[0].message


def test_ros2_missing_storage_file_is_reported(tmp_path):
    d = rx.write_rosbag2(tmp_path / "bag", _series(), EPOCH)
    meta = os.path.join(d, "metadata.yaml")
    text = open(meta).read()
    with open(meta, "w") as f:
        f.write(text.replace("- bag.db3", "- bag.db3\n  - bag_1.db3", 1))
    rec = read(d, u="/loop/u", y="/plant/state.y")
    assert "missing-file" in [x.code for x in rec.warnings]


def test_ros2_dir_without_metadata_reads_storage_files_with_warning(tmp_path):
    d = rx.write_rosbag2(tmp_path / "bag", _series(), EPOCH)
    os.remove(os.path.join(d, "metadata.yaml"))
    assert detect_format(d) == "ros2bag"
    rec = read(d, u="/loop/u", y="/plant/state.y")
    assert len(rec.y) == 300 and [w.code for w in rec.warnings] == ["no-metadata"]


def test_ros2_bad_metadata_is_refused(tmp_path):
    d = tmp_path / "bag"
    d.mkdir()
    (d / "metadata.yaml").write_text("just: [a, list\n")
    with pytest.raises(ReaderError, match=r"metadata\.yaml: not a rosbag2 metadata\.yaml"):
        read(d)


def test_ros2_truncated_sqlite_is_a_clear_error(tmp_path):
    d = rx.write_rosbag2(tmp_path / "bag", _series(3000), EPOCH)
    db3 = os.path.join(d, "bag.db3")
    data = open(db3, "rb").read()
    with open(db3, "wb") as f:
        f.write(data[: len(data) // 2])
    # README: a truncated bag gives a clear error (or the data before the damage with
    # truncated-file); SQLite refuses a database cut short, so here it is the error
    with pytest.raises(ReaderError) as err:
        read(d, u="/loop/u", y="/plant/state.y")
    msg = str(err.value)
    assert msg.startswith(db3) and "not a readable SQLite database" in msg and "\n" not in msg


def test_ros1_truncated_in_half_gives_messages_before_damage(tmp_path):
    s = _series(3000)
    p = rx.write_rosbag1(tmp_path / "r.bag", s, EPOCH, chunk_threshold=4096)
    data = open(p, "rb").read()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: len(data) // 2])
    rec = read(cut, u="/loop/u", y="/plant/state.y")
    assert rec.warnings[0].code == "truncated-file"
    n = len(rec.y)
    assert 0 < n < 3000
    np.testing.assert_array_equal(rec.y.values, s["/plant/state.y"][1][:n])
    assert list_signals(cut)


def test_ros1_cut_inside_an_uncompressed_chunk_keeps_its_complete_records(tmp_path):
    s = _series(3000)
    p = rx.write_rosbag1(tmp_path / "r.bag", s, EPOCH)  # one big uncompressed chunk
    data = open(p, "rb").read()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[: len(data) // 2])
    rec = read(cut, u="/loop/u", y="/plant/state.y")
    assert 0 < len(rec.y) < 3000
    np.testing.assert_array_equal(rec.y.values, s["/plant/state.y"][1][: len(rec.y)])


def test_ros1_cut_before_any_message_is_a_clear_error(tmp_path):
    p = rx.write_rosbag1(tmp_path / "r.bag", _series(), EPOCH, compression="lz4")
    data = open(p, "rb").read()
    cut = tmp_path / "cut.bag"
    cut.write_bytes(data[:5000])
    with pytest.raises(TruncatedFileError, match=r"cut\.bag: the file is truncated"):
        read(cut, u="/loop/u", y="/plant/state.y")
    cut.write_bytes(data[:20])
    with pytest.raises(ReaderError, match=r"cut\.bag: the ROS bag header is damaged"):
        read(cut, u="/loop/u", y="/plant/state.y")


def test_ros1_errors(tmp_path):
    empty = tmp_path / "e.bag"
    empty.write_bytes(b"")
    with pytest.raises(ReaderError, match=r"e\.bag: the file is empty"):
        read(empty, format="rosbag1")
    other = tmp_path / "o.bag"
    other.write_bytes(b"#ROSBAG V1.2\n....")
    with pytest.raises(ReaderError, match=r"o\.bag: ROS bag format 1\.x is not supported"):
        read(other, format="rosbag1")
    other.write_bytes(b"hello")
    with pytest.raises(ReaderError, match=r"o\.bag: not a ROS 1 bag"):
        list_signals(other, format="rosbag1")
    p = rx.write_rosbag1(tmp_path / "r.bag", _series(), EPOCH)
    with pytest.raises(SignalNotFoundError, match=r"r\.bag: no signal '/nope'; it has: "):
        read(p, u="/nope", y="/loop/u")


def test_ros2_errors(tmp_path):
    with pytest.raises(ReaderError, match=r"nothing: no such file or directory"):
        read(tmp_path / "nothing", format="ros2bag")
    f = tmp_path / "x.db3"
    f.write_bytes(b"not a database at all, not at all")
    with pytest.raises(ReaderError, match=r"x\.db3: not a rosbag2 storage file"):
        read(f, format="ros2bag")


def test_sniffers_never_raise(tmp_path):
    p = rx.write_rosbag1(tmp_path / "r.bag", _series(), EPOCH)
    d = rx.write_rosbag2(tmp_path / "bag", _series(), EPOCH)
    assert bag1.sniff(p) and not bag1.sniff(d)
    assert bag2.sniff(d) and not bag2.sniff(p)
    assert not bag2.sniff(str(tmp_path / "missing"))
    assert len(bag1.read(p, {"u": "/loop/u", "y": "/plant/state.y"}, ReadOptions()).y) == 300
    assert bag2.list_signals(d, ReadOptions())


# -- bulk paths (chunk indexes, sqlite group_concat, vector walk) against the plain walk --------


def _bulk_series() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(7)
    s = _series(420)
    te = np.cumsum(rng.uniform(0.001, 0.05, 150))  # a topic that is not read, irregular
    s["/extra"] = (te, rng.normal(size=te.size))
    return s


def _snapshot(p, **kw):
    rec = read(p, u="/loop/u", y="/plant/state.y", sp="/plant/state.sp", **kw)
    sig = {r: (s.t, s.values) for r, s in rec.signals.items()}
    return sig, rec.epoch, rec.warnings, rec.source.details


def _assert_same(a, b):
    sa, ea, wa, da = a
    sb, eb, wb, db = b
    assert ea == eb and wa == wb and da == db
    assert sa.keys() == sb.keys()
    for r in sa:
        for x, y in zip(sa[r], sb[r], strict=True):
            assert x.dtype == y.dtype
            np.testing.assert_array_equal(x, y)  # bit-identical (no tolerance)


def _plain(monkeypatch, fn):
    with monkeypatch.context() as m:
        m.setattr(decoding, "BULK", False)
        return fn()


BULK_KINDS = ["bag1-none", "bag1-lz4", "bag1-bz2", "bag2-sqlite3", "bag2-mcap"]


@pytest.mark.parametrize("kind", BULK_KINDS)
def test_bulk_paths_give_the_plain_walks_values_and_times(tmp_path, monkeypatch, kind):
    taken: list[bool] = []

    def spy(fn):
        def wrapped(*a, **k):
            r = fn(*a, **k)
            taken.append(r is None or bool(r))
            return r

        return wrapped

    monkeypatch.setattr(bag1._Bag1, "chunk_bulk", spy(bag1._Bag1.chunk_bulk))
    monkeypatch.setattr(rmcap.chunks, "_chunk_bulk", spy(rmcap._chunk_bulk))
    monkeypatch.setattr(db3, "_sqlite_pages", spy(db3._sqlite_pages))
    p = WRITERS[kind](tmp_path, _bulk_series(), log_delay=0.0625)
    for kw in ({}, {"time_source": "header"}):
        if kw:
            args = {"u": "/plant/state.sp", "y": "/plant/state.y"}
            got = read(p, **args, **kw)
            ref = _plain(monkeypatch, lambda a=args, k=kw: read(p, **a, **k))
            for r in ("u", "y"):
                np.testing.assert_array_equal(got.signals[r].t, ref.signals[r].t)
                np.testing.assert_array_equal(got.signals[r].values, ref.signals[r].values)
            continue
        taken.clear()
        bulk = _snapshot(p)
        assert taken and all(taken), "the bulk path was not taken"
        _assert_same(bulk, _plain(monkeypatch, lambda: _snapshot(p)))
    assert list_signals(p) == _plain(monkeypatch, lambda: list_signals(p))


def test_bulk_ros1_index_missing_a_message_falls_back_to_the_record_walk(tmp_path, monkeypatch):
    p = WRITERS["bag1-lz4"](tmp_path, _bulk_series())
    ref = _plain(monkeypatch, lambda: _snapshot(p))
    orig = bag1._Bag1.index_data
    results: list[bool] = []

    def drop_last(self, buf, pos, end):
        out, after = orig(self, buf, pos, end)
        return {c: [rows[:-1] for rows in parts] for c, parts in out.items()}, after

    orig_bulk = bag1._Bag1.chunk_bulk

    def bulk(self, data, index):
        results.append(orig_bulk(self, data, index))
        return results[-1]

    monkeypatch.setattr(bag1._Bag1, "index_data", drop_last)
    monkeypatch.setattr(bag1._Bag1, "chunk_bulk", bulk)
    _assert_same(_snapshot(p), ref)
    assert results and not any(results)


def test_bulk_ros1_index_pointing_off_a_record_falls_back(tmp_path, monkeypatch):
    p = WRITERS["bag1-none"](tmp_path, _bulk_series())
    ref = _plain(monkeypatch, lambda: _snapshot(p))
    orig = bag1._Bag1.index_data

    def shift(self, buf, pos, end):
        out, after = orig(self, buf, pos, end)
        bad = {}
        for c, parts in out.items():
            rows = np.concatenate(parts).copy()
            rows[len(rows) // 2, 2] += 1
            bad[c] = [rows]
        return bad, after

    orig_bulk = bag1._Bag1.chunk_bulk
    results: list[bool] = []

    def bulk(self, data, index):
        results.append(orig_bulk(self, data, index))
        return results[-1]

    monkeypatch.setattr(bag1._Bag1, "index_data", shift)
    monkeypatch.setattr(bag1._Bag1, "chunk_bulk", bulk)
    _assert_same(_snapshot(p), ref)
    assert results and not all(results)  # the bulk walk declined the bad chunk: the fallback ran


def test_bulk_sqlite_group_concat_in_many_id_ranges(tmp_path, monkeypatch):
    p = WRITERS["bag2-sqlite3"](tmp_path, _bulk_series())
    ref = _plain(monkeypatch, lambda: _snapshot(p))
    calls = []
    orig = db3._sqlite_bulk
    monkeypatch.setattr(db3, "_sqlite_pages", lambda *a: False)  # the SQLite query path
    monkeypatch.setattr(db3, "_sqlite_bulk", lambda *a: calls.append(1) or orig(*a))
    monkeypatch.setattr(db3, "_SQLITE_BATCH", 7)
    _assert_same(_snapshot(p), ref)
    assert calls


def _messages_db(path, rows):
    import sqlite3

    con = sqlite3.connect(path)
    con.execute(
        "CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL,"
        " timestamp INTEGER NOT NULL, data BLOB NOT NULL)"
    )
    con.executemany("INSERT INTO messages (topic_id, timestamp, data) VALUES (?,?,?)", rows)
    con.commit()
    con.close()


def _pages(path, kept):
    from relayid.io.ros.streams import Stream, finish_streams

    streams = {t: Stream(f"/t{t}", "x", "cdr", "", b"") for t in kept}
    for st in streams.values():
        st.payloads = []
    con = db3._sqlite_connect(str(path))
    try:
        ok = db3._sqlite_pages(str(path), con, streams, kept)
    finally:
        con.close()
    finish_streams(streams.values())
    return ok, streams


@pytest.mark.parametrize("block", [7, 1 << 14])
def test_sqlite_pages_reader_matches_sqlite(tmp_path, monkeypatch, block):
    """Every integer serial type (0, 1, 8/9 constants, 1-8 bytes, negative), empty and
    multi-byte-length blobs, rowids past the one- and two-byte varints, several b-tree levels,
    cells decoded in blocks of several sizes."""
    import sqlite3

    monkeypatch.setattr(db3.pages, "_CELL_BLOCK", block)  # read by pages._all_cells

    rng = np.random.default_rng(5)
    stamps = [0, 1, -1, 127, -300, 70_000, -(2**23), 2**40, -(2**47) - 3, 2**62, -(2**63)]
    rows = []
    for i in range(20_000):
        t = stamps[i % len(stamps)] if i % 3 else 1_767_225_600_000_000_000 + i * 1000
        data = rng.integers(0, 256, size=int(rng.integers(0, 300)), dtype=np.uint8).tobytes()
        rows.append(((0, 1, 2, 300, 70_000)[i % 5], t, data))
    db = tmp_path / "m.db3"
    _messages_db(db, rows)
    con = sqlite3.connect(db)  # a rowid of 9 varint bytes: a cell header past the narrow read
    con.execute("INSERT INTO messages VALUES (?, 1, 5, ?)", (2**62, b"\x01\x02"))
    con.commit()
    con.close()
    kept = [0, 1, 300, 70_000]
    ok, streams = _pages(db, kept)
    assert ok
    con = sqlite3.connect(db)
    for t in kept:
        ref = con.execute(
            "SELECT timestamp, data FROM messages WHERE topic_id=? ORDER BY id", (t,)
        ).fetchall()
        assert streams[t].count == len(ref)
        np.testing.assert_array_equal(streams[t].times, [r[0] for r in ref])
        assert list(streams[t].payloads) == [r[1] for r in ref]
    con.close()


def test_sqlite_pages_reader_declines_overflow_pages_and_wal(tmp_path):
    db = tmp_path / "m.db3"
    _messages_db(db, [(1, i, bytes(20)) for i in range(50)] + [(1, 99, bytes(9000))])
    assert _pages(db, [1])[0] is False  # a payload on overflow pages: SQLite reads it
    db2 = tmp_path / "n.db3"
    _messages_db(db2, [(1, i, bytes(20)) for i in range(50)])
    assert _pages(db2, [1])[0] is True
    (tmp_path / "n.db3-wal").write_bytes(b"x" * 100)
    assert _pages(db2, [1])[0] is False


def test_a_wal_mode_sqlite_bag_is_read_without_writing_beside_it(tmp_path, run_cli):
    """Inputs are sacred: opened read-only, a WAL-mode database would still get -shm and -wal
    files beside it; relayid opens it immutable."""
    import sqlite3

    bag = rx.write_rosbag2(tmp_path / "bag", _series(), EPOCH)
    (db,) = [p for p in os.listdir(bag) if p.endswith(".db3")]
    con = sqlite3.connect(os.path.join(bag, db))
    assert con.execute("PRAGMA journal_mode=WAL").fetchone()[0] == "wal"
    con.close()
    before = sorted(os.listdir(bag))
    assert not any(n.endswith(("-shm", "-wal")) for n in before)
    rec = read(bag, u="/loop/u", y="/plant/state.y")
    assert len(rec.u) == 100 and len(rec.y) == 300
    rc, _out, err = run_cli("signals", bag)
    assert rc == 0, err
    assert sorted(os.listdir(bag)) == before
