"""Files written by ROS 1 / ROS 2 tools (``../shared/real_data``): read completely, or refused
with a clear one-line error."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from relayid.errors import ReaderError, SignalNotFoundError
from relayid.io import list_signals, read
from relayid.io.ros import bag1, bag2

REAL = Path(__file__).resolve().parents[2] / ".." / "shared" / "real_data"
pytestmark = pytest.mark.skipif(
    not REAL.is_dir(),
    reason=f"real recordings not found at {REAL} (the shared folder beside the repo)",
)

ROS2 = ["mcap_talker", "sqlite3_talker", "mcap_wbag", "sqlite3_wbag", "mcap_cdr_test",
        "sqlite3_cdr_test", "empty_bag"]  # fmt: skip
ROS1 = ["example.bag", "example-lz4.bag", "example-bz2.bag", "example-unsorted-chunks.bag",
        "no-messages.bag"]  # fmt: skip
ROS1_COUNTS = {
    "example": {"/turtle1/pose": 1344, "/turtle1/cmd_vel": 357, "/turtle2/cmd_vel": 208},
    "example-unsorted-chunks": {"foo": 3},
    "no-messages": {},
}


def _metadata_counts(bagdir: Path) -> dict[str, int]:
    from ruamel.yaml import YAML

    info = YAML(typ="safe", pure=True).load((bagdir / "metadata.yaml").read_text())
    info = info["rosbag2_bagfile_information"]
    out: dict[str, int] = {}
    for e in info["topics_with_message_count"]:
        t = e["topic_metadata"]["name"]
        out[t] = out.get(t, 0) + int(e["message_count"])
    assert sum(out.values()) == info["message_count"]
    return out


def _one_line(err: BaseException, path: Path) -> None:
    msg = str(err)
    assert "\n" not in msg and msg.startswith(str(path)), msg


@pytest.mark.parametrize("name", ROS2)
def test_ros2_bag_is_read_completely(name):
    d = REAL / "ros2" / name
    expected = _metadata_counts(d)
    scan = bag2.scan_ros2bag(str(d), None)
    got: dict[str, int] = {}
    for s in scan.streams:
        got[s.topic] = got.get(s.topic, 0) + len(s.payloads or [])
    assert {t: got.get(t, 0) for t in expected} == expected
    assert not scan.truncated
    # every numeric signal listed with the full count of its topic ...
    for s in list_signals(d):
        topic = next(t for t in expected if s.name == t or s.name.startswith(t + "."))
        assert s.count == expected[topic], s.name
    # ... and read in full, without a warning
    for topic, n in expected.items():
        sigs = [
            s.name for s in list_signals(d) if s.name.startswith(topic + ".") or s.name == topic
        ]
        if n and sigs:
            rec = read(d, u=sigs[0], y=sigs[-1])
            assert len(rec.u) == n and len(rec.y) == n
            assert rec.source.details["message_counts"] == {topic: n}
            assert [w for w in rec.warnings if w.code != "definition-mismatch"] == []


@pytest.mark.parametrize("storage", ["mcap_cdr_test", "sqlite3_cdr_test"])
def test_cdr_test_basic_types_float64_value_has_three_samples(storage):
    d = REAL / "ros2" / storage
    rec = read(d, u="/test_topic.float64_value", y="/test_topic.int32_value")
    assert len(rec.u) == 3 and len(rec.y) == 3
    assert list(rec.y.values) == [123.0, 123.0, 123.0]
    assert rec.source.details["expected_counts"] == {"/test_topic": 3}
    arr = read(d, u="/array_topic.float64_values_default[0]", y="/array_topic.alignment_check")
    assert len(arr.u) == 4 and list(arr.u.values) == [3.1415] * 4


def test_cdr_test_arrays_decoded_like_rosbags():
    """Bulk decoding of every numeric leaf of test_msgs/Arrays equals rosbags' deserializer."""
    from rosbags.typesys import Stores, get_typestore

    from relayid.io.ros import mcap as rm
    from relayid.io.ros import streams

    scan = rm.scan_mcap(str(REAL / "ros2" / "mcap_cdr_test" / "cdr_test_0.mcap"), None)
    for s in scan.streams:
        dec = streams.make_decoder(s.encoding, s.msgtype, s.schema_encoding, s.schema)
        payloads = [bytes(p) for p in s.payloads or []]
        leaves = list(dec.leaves(payloads[0]))
        res = dec.decode(payloads, leaves)
        ts = get_typestore(Stores.EMPTY)
        ts.register(dec.types)  # type: ignore[attr-defined]
        for i, raw in enumerate(payloads):
            msg = ts.deserialize_cdr(raw, s.msgtype)
            for leaf in leaves:
                obj = msg
                for part in re.findall(r"[^.\[\]]+|\[\d+\]", leaf):
                    obj = obj[int(part[1:-1])] if part[0] == "[" else getattr(obj, part)
                if "byte_values" in leaf:  # rosbags reads ROS 2 byte as int8, it is uint8
                    obj = int(obj) & 0xFF
                assert res.ok[leaf][i] and res.values[leaf][i] == float(obj), leaf


def test_mcap_wrong_rmw_is_refused():
    d = REAL / "ros2" / "mcap_wrong_rmw_test"
    calls = (
        lambda: read(d),
        lambda: read(d, u="/test_topic.float64_value", y="/test_topic.int32_value"),
    )
    for call in calls:
        with pytest.raises(
            ReaderError, match="message encoding 'wrong_format' cannot be decoded"
        ) as e:
            call()
        _one_line(e.value, d)
    # the listing names the topic, with its count and why it is not analysable (issue 32)
    sigs = list_signals(d)
    assert list(sigs) == [] and sigs.other is not None
    assert [(o.name, o.count) for o in sigs.other] == [("/array_topic", 4), ("/test_topic", 3)]
    assert all("encoding 'wrong_format' cannot be decoded" in o.reason for o in sigs.other)


def test_string_topic_has_no_numeric_field():
    for d in (REAL / "ros2" / "mcap_talker", REAL / "ros2" / "sqlite3_talker"):
        no_num = r"topic /topic \(std_msgs/msg/String\) has no numeric field"
        with pytest.raises(SignalNotFoundError, match=no_num) as e:
            read(d, u="/topic", y="/topic")
        _one_line(e.value, d)
    bag = REAL / "ros1" / "example-unsorted-chunks.bag"
    with pytest.raises(SignalNotFoundError, match="no topic has a numeric field") as e:
        read(bag)
    _one_line(e.value, bag)


def test_empty_ros1_file_is_refused():
    p = REAL / "ros1" / "empty-file.bag"
    for kw in ({}, {"format": "rosbag1"}):
        with pytest.raises(ReaderError, match="the file is empty") as e:
            read(p, **kw)  # type: ignore[arg-type]
        _one_line(e.value, p)


@pytest.mark.parametrize("name", ROS1)
def test_ros1_bag_is_read_completely(name):
    from rosbags.rosbag1 import Reader

    p = REAL / "ros1" / name
    with Reader(p) as ref:  # the index's counts, read by another implementation
        expected: dict[str, int] = {}
        for c in ref.connections:
            expected[c.topic] = expected.get(c.topic, 0) + c.msgcount
    scan = bag1.scan_rosbag1(str(p), None)
    got: dict[str, int] = {}
    for s in scan.streams:
        got[s.topic] = got.get(s.topic, 0) + len(s.payloads or [])
    assert got == expected and scan.expected == expected and not scan.truncated
    for topic, n in ROS1_COUNTS[name.split(".")[0].replace("-lz4", "").replace("-bz2", "")].items():
        assert expected[topic] == n
    if name == "example-unsorted-chunks.bag":
        assert sum(expected.values()) == 3


@pytest.mark.parametrize("name", ["example.bag", "example-lz4.bag", "example-bz2.bag"])
def test_example_bag_lists_turtle_pose_x_with_1344_samples(name):
    by = {s.name: s for s in list_signals(REAL / "ros1" / name)}
    assert by["/turtle1/pose.x"].count == 1344
    assert by["/turtle1/pose.x"].type == "float32"
    assert by["/turtle1/cmd_vel.linear.x"].count == 357


def test_example_bag_variants_give_the_same_signals_as_rosbags():
    from rosbags.rosbag1 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    ref_t, ref_x = [], []
    with Reader(REAL / "ros1" / "example.bag") as r:
        conns = [c for c in r.connections if c.topic == "/turtle1/pose"]
        ts.register(get_types_from_msg(conns[0].msgdef.data, conns[0].msgtype))
        for _c, t, raw in r.messages(connections=conns):
            ref_t.append(t)
            ref_x.append(float(np.float32(ts.deserialize_ros1(raw, "turtlesim/msg/Pose").x)))
    for name in ("example.bag", "example-lz4.bag", "example-bz2.bag"):
        rec = read(REAL / "ros1" / name, u="/turtle1/cmd_vel.linear.x", y="/turtle1/pose.x")
        assert len(rec.u) == 357 and len(rec.y) == 1344
        np.testing.assert_array_equal(rec.y.values, ref_x)
        ep = int(rec.epoch.timestamp() * 1e6) * 1000
        np.testing.assert_array_equal(np.round(rec.y.t * 1e9).astype(np.int64) + ep, ref_t)
        assert rec.warnings == ()


def test_no_messages_bag_reads_zero_messages():
    p = REAL / "ros1" / "no-messages.bag"
    scan = bag1.scan_rosbag1(str(p), None)
    assert sum(s.count for s in scan.streams) == 0 and not scan.truncated
    assert all(s.count == 0 for s in list_signals(p))


@pytest.mark.parametrize(
    ("name", "topic", "msgtype", "count"),
    [
        ("ros2/mcap_talker", "/topic", "std_msgs/msg/String", 10),
        ("ros2/sqlite3_talker", "/topic", "std_msgs/msg/String", 10),
        ("ros2/mcap_talker/talker.mcap", "/topic", "std_msgs/msg/String", 10),
    ],
)
def test_signals_lists_the_topics_it_cannot_analyse(run_cli, name, topic, msgtype, count):
    import json

    rc, out, err = run_cli("signals", REAL / name, "--json")
    assert rc == 0, err
    other = {t["topic"]: t for t in json.loads(out)["not_analysable"]}
    assert other[topic]["type"] == msgtype and other[topic]["messages"] == count
    rc, text, _e = run_cli("signals", REAL / name)
    assert re.search(rf"{re.escape(topic)}\s+{re.escape(msgtype)}\s+{count} messages", text)
