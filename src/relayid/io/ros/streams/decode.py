"""The needed topics decoded: each leaf's stamps and values (:func:`_decode_topic`), and the
warnings of messages that could not be decoded or lack a leaf."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ....errors import ReaderError
from ....records import Warning_
from .naming import _sample, _TopicInfo
from .stamps import ns_array


def _decode_topic(
    info: _TopicInfo, leaves: list[str], time_source: str, path: str
) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], int, int, str]:
    """{leaf: (t_ns int64, values)} sorted by time, messages read, undecodable, reason."""
    parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {leaf: [] for leaf in leaves}
    total = failed = mismatch = 0
    reason = ""
    for s, dec in info.decoders:
        payloads = s.payloads or []
        total += len(payloads)
        wanted = list(leaves)
        hdr = None
        if time_source == "header":
            hdr = dec.header_paths(_sample(s))
            if hdr is None:
                raise ReaderError(
                    f"{path}: topic {info.topic} ({info.msgtype}) has no header.stamp;"
                    " use the log time (--time-source log)"
                )
            wanted += [h for h in hdr if h not in wanted]
        res = dec.decode(payloads, wanted)
        failed += res.failed
        reason = reason or res.reason
        mismatch += res.mismatch
        if hdr is not None:
            hok = res.ok[hdr[0]] & res.ok[hdr[1]]
            sec = np.where(hok, res.values[hdr[0]], 0).astype(np.int64)
            t = sec * 1_000_000_000 + np.where(hok, res.values[hdr[1]], 0).astype(np.int64)
        else:
            hok = np.ones(len(payloads), dtype=bool)
            t = ns_array(s.times)
        for leaf in leaves:
            m = res.ok[leaf] & hok
            parts[leaf].append((t[m], res.values[leaf][m]))
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for leaf, lst in parts.items():
        if lst:
            t = np.concatenate([a for a, _ in lst])
            v = np.concatenate([b for _, b in lst])
        else:
            t, v = np.zeros(0, np.int64), np.zeros(0)
        if t.size > 1 and np.any(t[1:] < t[:-1]):
            order = np.argsort(t, kind="stable")
            t, v = t[order], v[order]
        out[leaf] = (t, v.astype(np.float64))
    if mismatch:
        reason = (reason + "; " if reason else "") + (
            f"{mismatch} messages are longer than the message definition in the file says, so the"
            " definition may not be the one they were written with"
        )
    return out, total, failed, reason


# role -> (topic, leaf) of the signals read
_Targets = dict[str, tuple[str, str]]
# topic -> leaf -> (stamps [ns], values)
_Decoded = dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]


def _decode_targets(
    path: str,
    loaded: Mapping[str, _TopicInfo],
    targets: _Targets,
    need: list[str],
    time_source: str,
    warns: list[Warning_],
) -> tuple[_Decoded, dict[str, int]]:
    """The needed topics' leaves decoded, and each topic's message count; warnings of
    messages that could not be decoded or lack a leaf."""
    decoded: _Decoded = {}
    counts: dict[str, int] = {}
    for topic in need:
        info = loaded.get(topic)
        if info is None or not info.decoders:
            if info is not None and info.error:
                raise ReaderError(f"{path}: {info.error}")
            raise ReaderError(f"{path}: no messages on topic {topic}")
        leaves = sorted({leaf for t, leaf in targets.values() if t == topic})
        decoded[topic], counts[topic], failed, reason = _decode_topic(
            info, leaves, time_source, path
        )
        warns += _decode_warnings(path, topic, decoded[topic], counts[topic], failed, reason)
    return decoded, counts


def _decode_warnings(
    path: str,
    topic: str,
    leaves: Mapping[str, tuple[np.ndarray, np.ndarray]],
    count: int,
    failed: int,
    reason: str,
) -> list[Warning_]:
    """The warnings of one topic's decoding: a definition that does not fit, messages that
    could not be decoded, leaves absent from some messages."""
    warns: list[Warning_] = []
    if reason and not failed:
        warns.append(Warning_("definition-mismatch", f"{path}: {topic}: {reason}"))
    if failed:
        warns.append(
            Warning_(
                "undecodable-messages",
                f"{path}: {failed} of {count} messages on {topic} could not be decoded ({reason})",
            )
        )
    for leaf, (t, _v) in leaves.items():
        got = t.size
        if got < count - failed:
            warns.append(
                Warning_(
                    "missing-values",
                    f"{path}: {topic}.{leaf} is absent from {count - failed - got}"
                    f" of {count} messages",
                )
            )
    return warns
