"""ROS 1 bag container through ``rosbags.rosbag1``: an intact bag is opened by the library and
read exactly as the hand walk reads it; a bag the library refuses is walked by hand."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np
import pytest

from relayid import testing as rx
from relayid.io import list_signals, read
from relayid.io.ros import bag1

EPOCH = dt.datetime(2025, 11, 2, 1, 30, 0, 500, tzinfo=dt.timezone.utc)
REAL = Path(__file__).resolve().parents[2] / ".." / "shared" / "real_data" / "ros1"


def _series(n: int = 420) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    t = np.arange(n) * 0.02
    tu = np.arange(n // 3) * 0.06 + 0.001
    rng = np.random.default_rng(5)
    te = np.cumsum(rng.uniform(0.001, 0.05, 150))
    return {
        "/loop/u": (tu, np.where(np.cos(tu * 2) > 0, 2.0, -1.0)),
        "/plant/state.y": (t, np.cos(t) * 7.1 + 0.3),
        "/plant/state.sp": (t, np.full(n, 0.3)),
        "/extra": (te, rng.normal(size=te.size)),
    }


def _snapshot(p: str, **roles: str) -> tuple:  # type: ignore[type-arg]
    rec = read(p, **roles) if roles else read(p, u="/loop/u", y="/plant/state.y")
    sig = {r: (s.t, s.values) for r, s in rec.signals.items()}
    return sig, rec.epoch, rec.warnings, rec.source.details, list_signals(p)


def _assert_same(a: tuple, b: tuple) -> None:  # type: ignore[type-arg]
    sa, *rest_a = a
    sb, *rest_b = b
    assert rest_a == rest_b
    assert sa.keys() == sb.keys()
    for r in sa:
        for x, y in zip(sa[r], sb[r], strict=True):
            assert x.dtype == y.dtype
            np.testing.assert_array_equal(x, y)


def _by_library_and_by_hand(monkeypatch, p: str, **roles: str) -> None:  # type: ignore[no-untyped-def]
    opened: list[bool] = []
    orig = bag1._open_indexed

    def spy(path):  # type: ignore[no-untyped-def]
        r = orig(path)
        opened.append(r is not None)
        if r is not None:  # no IndexData tuple per message was built
            assert all(not v for v in r.indexes.values())
        return r

    monkeypatch.setattr(bag1, "_open_indexed", spy)
    lib = _snapshot(p, **roles)
    assert opened and all(opened), "the library did not open the bag"
    monkeypatch.setattr(bag1, "_open_indexed", lambda path: None)
    _assert_same(lib, _snapshot(p, **roles))


@pytest.mark.parametrize("compression", ["none", "lz4", "bz2"])
def test_an_intact_bag_is_opened_by_rosbags_and_read_as_by_the_hand_walk(
    tmp_path, monkeypatch, compression
):
    p = rx.write_rosbag1(
        tmp_path / "r.bag", _series(), EPOCH, compression=compression, chunk_threshold=3000
    )
    _by_library_and_by_hand(monkeypatch, p)
    rec = read(p, u="/loop/u", y="/plant/state.y")
    assert rec.warnings == () and rec.source.details["chunks"] > 3
    assert rec.source.details["expected_counts"]["/plant/state"] == 420


def _scan(p: str) -> list[tuple]:  # type: ignore[type-arg]
    sc = bag1.scan_rosbag1(p, None)
    rows = [
        (s.topic, s.msgtype, s.schema, s.count, s.times.tolist(), [bytes(x) for x in s.payloads])
        for s in sc.streams
    ]
    return [rows, sc.expected, sc.warnings, sc.truncated, sc.details]


@pytest.mark.skipif(not REAL.is_dir(), reason=f"real ROS 1 bags absent: {REAL}")
@pytest.mark.parametrize(
    "name", ["example.bag", "example-lz4.bag", "example-bz2.bag", "example-unsorted-chunks.bag"]
)
def test_bags_written_by_ros_are_read_by_the_library_as_by_hand(monkeypatch, name):
    """Every connection's type, definition, times and payloads, the counts of the index."""
    p = REAL / name
    if not p.is_file():
        pytest.skip(f"{p} absent")
    assert bag1._open_indexed(str(p)) is not None
    lib = _scan(str(p))
    monkeypatch.setattr(bag1, "_open_indexed", lambda path: None)
    assert lib == _scan(str(p))
    assert lib[1] and not lib[2] and not lib[3]


def test_an_unindexed_bag_is_refused_by_rosbags_and_walked_by_hand(tmp_path):
    """``index_pos`` 0 (a recording that was interrupted): rosbags refuses it ("Bag is not
    indexed"), relayid reads every message with a ``truncated-file`` warning."""
    s = _series()
    p = Path(rx.write_rosbag1(tmp_path / "r.bag", s, EPOCH, compression="lz4"))
    buf = bytearray(p.read_bytes())
    k = buf.index(b"index_pos=", 0, 4096) + len(b"index_pos=")
    buf[k : k + 8] = bytes(8)
    bad = tmp_path / "unindexed.bag"
    bad.write_bytes(bytes(buf))
    assert bag1._open_indexed(str(bad)) is None
    rec = read(bad, u="/loop/u", y="/plant/state.y")
    assert rec.warnings[0].code == "truncated-file"
    assert "not indexed" in rec.warnings[0].message
    np.testing.assert_array_equal(rec.y.values, s["/plant/state.y"][1])


def test_a_message_header_without_its_time_is_a_one_line_error(tmp_path):
    """A damaged record inside a chunk of a bag the library opened: the error of the hand walk
    (one line naming the file), not a traceback."""
    from relayid.errors import ReaderError

    p = Path(rx.write_rosbag1(tmp_path / "r.bag", _series(), EPOCH, compression="none"))
    buf = bytearray(p.read_bytes())
    k = buf.index(b"time=", buf.index(b"op=\x02"))  # in the first message record's header
    buf[k : k + 5] = b"tame="
    bad = tmp_path / "bad.bag"
    bad.write_bytes(bytes(buf))
    assert bag1._open_indexed(str(bad)) is not None
    with pytest.raises(ReaderError) as err:
        read(bad, u="/loop/u", y="/plant/state.y")
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(f"{bad}: corrupt ROS bag record")
