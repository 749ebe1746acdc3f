"""The shared ``list_signals`` (:func:`build_summaries`): the signals of a scan with their
counts, spans and intervals, and the topics that offer none."""

from __future__ import annotations

import numpy as np

from ..._base import OtherTopic, ReadOptions, SignalList, SignalSummary
from .decode import _decode_topic
from .naming import _sample, _topics
from .recording import _dedupe
from .scan import Scan
from .stamps import _epoch_ns, _to_datetime, ns_array, plausible_stamps


def build_summaries(path: str, opts: ReadOptions, scan: Scan) -> SignalList:
    """Shared ``list_signals`` from a scan that kept the first payload of every stream (and all
    payloads when ``opts.time_source == "header"``): the signals, with the scan's warnings and
    the topics that offer none (an encoding relayid cannot decode, no numeric field) with their
    message counts."""

    time_source = opts.time_source or "log"
    topics = _topics(scan.streams)
    times: dict[str, np.ndarray] = {}
    other: list[OtherTopic] = []
    for topic, info in topics.items():
        if not info.leaves:
            n = sum(s.count for s in scan.streams if s.topic == topic)
            why = info.error.split("): ", 1)[-1] if info.error else "no numeric field relayid reads"
            other.append(OtherTopic(topic, info.msgtype, n, why))
            continue
        if time_source == "header":
            if not any(d.header_paths(_sample(s)) for s, d in info.decoders):
                n = sum(s.count for s in scan.streams if s.topic == topic)
                other.append(OtherTopic(topic, info.msgtype, n, "no header.stamp"))
                continue
            leaf = next(iter(info.leaves))
            dec, _n, _f, _r = _decode_topic(info, [leaf], "header", path)
            times[topic] = dec[leaf][0]
        else:
            arrs = [ns_array(s.times) for s, _d in info.decoders]
            t = np.concatenate(arrs) if arrs else np.zeros(0, np.int64)
            times[topic] = np.sort(t, kind="stable")
    masks, stray = plausible_stamps(times, path)
    times = {k: t[masks[k]] for k, t in times.items()}
    starts = [int(t[0]) for t in times.values() if t.size]
    epoch = _epoch_ns(min(starts)) if starts else 0
    out = []
    for topic, info in topics.items():
        if topic not in times:
            continue
        t = times[topic]
        ts = (t - epoch) / 1e9
        med = float(np.median(np.diff(ts))) if ts.size > 1 else None
        for leaf, typ in info.leaves.items():
            out.append(
                SignalSummary(
                    name=info.name(leaf),
                    type=typ,
                    count=int(t.size),
                    first_s=float(ts[0]) if ts.size else None,
                    last_s=float(ts[-1]) if ts.size else None,
                    median_interval_s=med,
                    first_time=_to_datetime(int(t[0])).isoformat() if t.size else None,
                )
            )
    return SignalList(out, _dedupe([*scan.warnings, *stray]), sorted(other, key=lambda o: o.name))
