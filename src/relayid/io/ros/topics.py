"""The topics of a bag or MCAP file, numeric or not, from the format's own library.

``relayid signals`` lists the numeric fields relayid can analyse; a user also needs to see what
else the file holds (a ``std_msgs/String`` topic, images, diagnostics).  The containers' own
libraries say it without decoding a message: ``mcap``'s summary section (channels, schemas and
the message counts of its statistics), ``rosbags.rosbag1`` and ``rosbags.rosbag2`` (the
connections of the bag, with their message counts).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

__all__ = ["Topic", "list_topics"]


@dataclass(frozen=True)
class Topic:
    """One topic of a bag or MCAP file."""

    name: str
    type: str  # the message type (schema name), e.g. "std_msgs/msg/String"
    count: int | None  # messages (None: the file does not say without a full read)

    def to_dict(self) -> dict[str, Any]:
        return {"topic": self.name, "type": self.type, "messages": self.count}


def list_topics(path: str | os.PathLike[str], fmt: str) -> list[Topic] | None:
    """The topics of a ``mcap``, ``rosbag1`` or ``ros2bag`` file, in name order, or None for
    other formats or when the library cannot say (the signal listing stands on its own)."""
    p = os.fspath(path)
    try:
        if fmt == "mcap":
            return _mcap(p)
        if fmt == "rosbag1":
            from rosbags.rosbag1 import Reader as Reader1

            with Reader1(p) as r1:
                return _merge((c.topic, c.msgtype, c.msgcount) for c in r1.connections)
        if fmt == "ros2bag":
            from rosbags.rosbag2 import Reader as Reader2

            with Reader2(p) as r2:
                return _merge((c.topic, c.msgtype, c.msgcount) for c in r2.connections)
    except Exception:  # noqa: BLE001 - damaged files are the readers' to report
        return None
    return None


def _mcap(path: str) -> list[Topic] | None:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    if summary is None:
        return None
    counts = summary.statistics.channel_message_counts if summary.statistics else None
    rows = []
    for ch in summary.channels.values():
        schema = summary.schemas.get(ch.schema_id)
        n = None if counts is None else int(counts.get(ch.id, 0))
        rows.append((ch.topic, schema.name if schema is not None else "", n))
    return _merge(rows)


def _merge(rows: Any) -> list[Topic]:
    """One Topic per name (a ROS 1 bag has a connection per publisher)."""
    by: dict[str, tuple[str, int | None]] = {}
    for topic, typ, n in rows:
        old = by.get(topic)
        if old is None:
            by[topic] = (str(typ), None if n is None else int(n))
        else:
            total = None if old[1] is None or n is None else old[1] + int(n)
            by[topic] = (old[0], total)
    return [Topic(k, t, n) for k, (t, n) in sorted(by.items())]
