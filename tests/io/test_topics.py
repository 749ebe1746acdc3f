"""``relayid signals`` shows every topic of a file, the non-numeric ones too."""

from __future__ import annotations

import json

from relayid.io.ros.topics import list_topics


def _mcap_with_a_string_topic(path):  # type: ignore[no-untyped-def]
    from mcap_ros2.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f)
        num = w.register_msgdef("std_msgs/msg/Float64", "float64 data\n")
        txt = w.register_msgdef("std_msgs/msg/String", "string data\n")
        for k in range(50):
            ns = 1_700_000_000_000_000_000 + k * 100_000_000
            w.write_message("/tic/pv", num, {"data": float(k)}, log_time=ns, publish_time=ns)
            if k % 10 == 0:
                w.write_message("/operator/note", txt, {"data": "hi"}, log_time=ns, publish_time=ns)
        w.finish()
    return path


def test_a_string_topic_is_listed_as_not_analysable(tmp_path, run_cli):
    path = _mcap_with_a_string_topic(tmp_path / "rec.mcap")
    topics = {t.name: t for t in list_topics(path, "mcap") or []}
    assert topics["/tic/pv"].count == 50 and topics["/operator/note"].count == 5
    assert topics["/operator/note"].type == "std_msgs/msg/String"
    rc, out, err = run_cli("signals", path, "--json")
    assert rc == 0, err
    doc = json.loads(out)
    assert [s["name"] for s in doc["signals"]] == ["/tic/pv"]
    assert doc["not_analysable"] == [
        {
            "topic": "/operator/note",
            "type": "std_msgs/msg/String",
            "messages": 5,
            "reason": "no numeric field relayid reads",
        }
    ]


def test_formats_without_topics_have_none(tmp_path):
    p = tmp_path / "a.csv"
    p.write_text("t,u,y\n0,1,2\n")
    assert list_topics(p, "csv") is None
    assert list_topics(tmp_path / "missing.mcap", "mcap") is None
