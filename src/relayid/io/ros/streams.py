"""The container-independent part of the ROS/MCAP wing: streams of raw messages -> signals.

A container reader (:mod:`.mcap`, :mod:`.bag1`, :mod:`.bag2`) finds the messages of every
channel/connection/topic as a :class:`Stream` (log times and payloads, kept in one buffer as a
:class:`~.decoding.Packed`) and returns a :class:`Scan`; :func:`build_recording` and
:func:`build_summaries` name the signals, look up the requested ones, decode them
(:func:`make_decoder`) and build the :class:`~relayid.records.Recording` or the signal listing.

A signal is ``/topic.field.sub`` (``/topic.field[3]`` for an array element), or ``/topic`` when
the message has exactly one numeric field.  Times come from the message log time, or from
``header.stamp`` with ``time_source="header"``.  The counts read are compared with the file's
own counts and a shortfall is reported as a warning.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...errors import ReaderError, SignalNotFoundError, TruncatedFileError
from ...records import Recording, Signal, SourceInfo, Warning_, handover
from .._base import BackgroundHash, OtherTopic, ReadOptions, SignalList, SignalSummary
from .decoding import Decoder, Packed, Unsupported
from .jsonmsg import JsonDecoder
from .msgdefs import RosDecoder, parse_definitions
from .protobuf import ProtobufDecoder

__all__ = [
    "Stream",
    "Scan",
    "finish_streams",
    "fill_firsts",
    "make_decoder",
    "build_recording",
    "build_summaries",
    "ns_array",
    "plausible_stamps",
]

_DECODER_CACHE: dict[tuple[str, str, str, bytes], Decoder] = {}


#: the largest ROS message definition parsed [bytes] (with all its dependencies a large one is
#: tens of KB)
DEFINITION_LIMIT = 256 << 10


def make_decoder(encoding: str, msgtype: str, schema_encoding: str, schema: bytes) -> Decoder:
    """The decoder of one channel/connection.

    Raises
    ------
    Unsupported
        With the reason (unknown encoding, missing definition ...).
    """
    key = (encoding, msgtype, schema_encoding, bytes(schema))
    dec = _DECODER_CACHE.get(key)
    if dec is not None:
        return dec
    if encoding in ("cdr", "ros1"):
        if len(schema) > DEFINITION_LIMIT:  # rosbags' parser: ~20 us a byte (3 MB: a minute)
            raise Unsupported(
                f"the message definition of {msgtype} is {len(schema)} bytes, over relayid's"
                f" limit of {DEFINITION_LIMIT}"
            )
        try:
            text = bytes(schema).decode("utf-8")
        except UnicodeDecodeError:
            raise Unsupported("the message definition is not UTF-8 text") from None
        try:
            types = parse_definitions(msgtype, schema_encoding, text)
        except Exception as err:  # rosbags' parser errors
            msg = str(err).splitlines()[0] if str(err) else type(err).__name__
            raise Unsupported(f"cannot parse the message definition of {msgtype} ({msg})") from err
        dec = RosDecoder(msgtype, types, ros1=encoding == "ros1")
    elif encoding == "json":
        dec = JsonDecoder()
    elif encoding == "protobuf":
        dec = ProtobufDecoder(msgtype, bytes(schema))
    else:
        raise Unsupported(
            f"message encoding {encoding!r} cannot be decoded (relayid reads cdr, ros1, json and"
            " protobuf)"
        )
    _DECODER_CACHE[key] = dec
    return dec


# ---------------------------------------------------------------------------------------------
# container-independent part: streams of raw messages -> signals, summaries
# ---------------------------------------------------------------------------------------------


@dataclass
class _Block:
    """Messages of one stream found in bulk in one buffer (a chunk): log times, and when the
    payloads are kept, their offsets and lengths in ``blob``."""

    times: np.ndarray  # int64 [ns]
    blob: Any = None
    starts: np.ndarray | None = None
    lens: np.ndarray | None = None


@dataclass
class Stream:
    """The raw messages of one channel (MCAP), connection (ROS 1) or topic of one storage file.

    While a container is scanned, messages are either appended one by one to ``times`` and
    ``payloads`` (lists) or added in bulk with :meth:`add_block`; :func:`finish_streams` then
    turns a stream with blocks into an int64 ``times`` array and a :class:`~.decoding.Packed`
    ``payloads``, in file order."""

    topic: str
    msgtype: str
    encoding: str
    schema_encoding: str
    schema: bytes
    times: Any = field(default_factory=list)  # log time [ns]: list[int], or int64 array
    payloads: Any = None  # list of bytes-like, Packed, or None when not kept
    first: bytes | None = None
    count: int = 0  # messages seen (also when payloads are not kept)
    blocks: list[_Block] = field(default_factory=list)

    def add_block(self, times: np.ndarray, blob: Any, starts: np.ndarray, lens: np.ndarray) -> None:
        """Messages found in bulk in ``blob`` (kept only when the stream keeps payloads)."""
        self._flush()
        if self.payloads is not None:
            self.blocks.append(_Block(times, blob, starts, lens))
        else:
            self.blocks.append(_Block(times))
        self.count += int(times.size)

    def _flush(self) -> None:
        """Messages appended one by one so far become a block (keeps the file order)."""
        if not len(self.times):
            return
        t = ns_array(self.times)
        if self.payloads is not None:
            p = list(self.payloads)
            lens = np.fromiter(map(len, p), dtype=np.int64, count=len(p))
            starts = np.zeros(len(p), dtype=np.int64)
            np.cumsum(lens[:-1], out=starts[1:])
            self.blocks.append(_Block(t, b"".join(p), starts, lens))
            self.payloads = []
        else:
            self.blocks.append(_Block(t))
        self.times = []


def finish_streams(streams: Iterable[Stream]) -> None:
    """Merge the blocks of every stream that has some (see :class:`Stream`).  The buffers that
    hold kept payloads are joined once for all streams (no copy when there is only one)."""
    streams = [s for s in streams if s.blocks]
    for s in streams:
        s._flush()
    blobs: dict[int, Any] = {}
    for s in streams:
        for b in s.blocks:
            if b.blob is not None:
                blobs.setdefault(id(b.blob), b.blob)
    base: dict[int, int] = {}
    pos = 0
    for k, b in blobs.items():
        base[k] = pos
        pos += len(b)
    if len(blobs) == 1:
        joined = next(iter(blobs.values()))
    else:
        joined = b"".join(blobs.values())
    buf = np.frombuffer(joined, dtype=np.uint8) if blobs else np.zeros(0, np.uint8)
    for s in streams:
        blocks, s.blocks = s.blocks, []
        s.times = np.concatenate([b.times for b in blocks]).astype(np.int64, copy=False)
        if s.payloads is not None:
            starts = [b.starts + base[id(b.blob)] for b in blocks if b.starts is not None]
            lens = [b.lens for b in blocks if b.lens is not None]
            s.payloads = Packed(
                buf,
                np.concatenate(starts).astype(np.int64, copy=False),
                np.concatenate(lens).astype(np.int64, copy=False),
            )


@dataclass
class Scan:
    """What a container pass found."""

    streams: list[Stream]
    expected: dict[str, int] | None  # topic -> message count from the file's metadata
    warnings: list[Warning_] = field(default_factory=list)
    truncated: bool = False
    details: dict[str, Any] = field(default_factory=dict)


def fill_firsts(scan: Scan) -> None:
    """The first payload of every stream that kept payloads, as its ``first`` (for listing)."""
    for s in scan.streams:
        if s.first is None and s.payloads:
            s.first = bytes(s.payloads[0])


@dataclass
class _TopicInfo:
    topic: str
    msgtype: str
    decoders: list[tuple[Stream, Decoder]]
    leaves: dict[str, str]  # path -> type
    single: bool
    error: str | None = None

    def name(self, leaf: str) -> str:
        return self.topic if self.single else f"{self.topic}.{leaf}"


def _sample(s: Stream) -> bytes | None:
    if s.first is not None:
        return s.first
    return bytes(s.payloads[0]) if s.payloads else None


def _topics(streams: list[Stream]) -> dict[str, _TopicInfo]:
    out: dict[str, _TopicInfo] = {}
    for s in streams:
        info = out.get(s.topic)
        if info is None:
            info = out[s.topic] = _TopicInfo(s.topic, s.msgtype, [], {}, False)
        try:
            dec = make_decoder(s.encoding, s.msgtype, s.schema_encoding, s.schema)
        except Unsupported as err:
            if not info.decoders:
                info.error = info.error or f"topic {s.topic} ({s.msgtype}): {err}"
            continue
        first = not info.decoders
        info.decoders.append((s, dec))
        info.error = None
        for k, v in dec.leaves(_sample(s)).items():
            info.leaves.setdefault(k, v)
        if first:
            info.single = dec.single()
    for info in out.values():
        if info.single and len(info.leaves) != 1:
            info.single = False
    return out


def _name_map(topics: Mapping[str, _TopicInfo]) -> tuple[dict[str, tuple[str, str]], list[str]]:
    """{signal name or alias: (topic, leaf)} and the canonical names in file order."""
    names: dict[str, tuple[str, str]] = {}
    canonical: list[str] = []
    for info in topics.values():
        for leaf in info.leaves:
            n = info.name(leaf)
            names[n] = (info.topic, leaf)
            canonical.append(n)
            names.setdefault(f"{info.topic}.{leaf}", (info.topic, leaf))
    return names, canonical


def _lookup(
    name: str, names: Mapping[str, tuple[str, str]], topics: Mapping[str, _TopicInfo], path: str
) -> tuple[str, str]:
    if name in names:
        return names[name]
    # a topic with an unreadable encoding, or a topic without numeric field
    best = max((t for t in topics if name == t or name.startswith(t + ".")), key=len, default=None)
    if best is not None:
        info = topics[best]
        if info.error:
            raise ReaderError(f"{path}: {info.error}")
        if name != best and "[" in name:  # sequence element not in the first message
            return best, name[len(best) + 1 :]
        if not info.leaves:
            raise SignalNotFoundError(
                f"{path}: topic {best} ({info.msgtype}) has no numeric field; numeric signals:"
                f" {_short([n for n in names if n in _canon(topics)])}"
            )
    raise SignalNotFoundError(f"{path}: no signal {name!r}; it has: {_short(list(_canon(topics)))}")


def _canon(topics: Mapping[str, _TopicInfo]) -> list[str]:
    return [info.name(leaf) for info in topics.values() for leaf in info.leaves]


def _short(names: list[str], limit: int = 20) -> str:
    if not names:
        return "none"
    s = ", ".join(names[:limit])
    return s + (f", ... ({len(names)} in all)" if len(names) > limit else "")


def _no_signals_error(path: str, topics: Mapping[str, _TopicInfo]) -> ReaderError | None:
    """The error to raise when the file offers no numeric signal at all."""
    if any(info.leaves for info in topics.values()):
        return None
    errs = [info.error for info in topics.values() if info.error]
    if errs:
        more = f" (and {len(errs) - 1} more topics)" if len(errs) > 1 else ""
        return ReaderError(f"{path}: {errs[0]}{more}")
    if not topics:
        return ReaderError(f"{path}: the recording has no topics")
    listing = ", ".join(f"{t} ({i.msgtype})" for t, i in topics.items())
    return SignalNotFoundError(f"{path}: no topic has a numeric field ({listing})")


def ns_array(times: Any) -> np.ndarray:
    """Log times [ns] as int64.  A uint64 time beyond int64 (a damaged record) becomes -1,
    which :func:`plausible_stamps` drops."""
    if isinstance(times, np.ndarray) and times.dtype == np.int64:
        return times
    try:
        return np.asarray(times, dtype=np.int64)
    except OverflowError:
        a = np.asarray(times, dtype=np.uint64)
        out = a.astype(np.int64)
        out[a > np.uint64(np.iinfo(np.int64).max)] = -1
        return out


def plausible_stamps(
    times: Mapping[str, np.ndarray], path: str
) -> tuple[dict[str, np.ndarray], list[Warning_]]:
    """Per signal, the mask of the stamps [ns] that belong to the recording, and a warning for
    each signal that had others: negative stamps, and stamps far outside the recording
    (:func:`relayid.screen.stray_masks`: a log time of 0 or of 2262, a flipped bit), which
    would move the epoch and stretch the time base by years."""
    from ..._numerics.stray import stray_masks

    keys = list(times)
    arrs = [np.asarray(times[k]) for k in keys]
    ok = [a >= 0 for a in arrs]
    ref = min((float(np.min(a[m])) for a, m in zip(arrs, ok, strict=True) if m.any()), default=0)
    secs = [
        np.where(m, (a.astype(np.float64) - ref) / 1e9, np.nan)
        for a, m in zip(arrs, ok, strict=True)
    ]
    masks = {k: m & s for k, m, s in zip(keys, ok, stray_masks(secs), strict=True)}
    warns = []
    for k, a in zip(keys, arrs, strict=True):
        bad = a[~masks[k]]
        if bad.size:
            ex = ", ".join(_stamp_text(int(x)) for x in bad[:3])
            warns.append(
                Warning_(
                    "implausible-times",
                    f"{path}: {k}: dropped {bad.size} of {a.size} message(s) stamped far "
                    f"outside the recording ({ex}{', ...' if bad.size > 3 else ''}); they "
                    "would have moved its start",
                )
            )
    return masks, warns


def _stamp_text(ns: int) -> str:
    try:
        return _to_datetime(ns).isoformat()
    except (OverflowError, ValueError):
        return f"{ns} ns"


def _epoch_ns(t0: int) -> int:
    return t0 - t0 % 1000  # microseconds, so that the datetime epoch is exact


def _to_datetime(ns: int) -> _dt.datetime:
    return _dt.datetime(1970, 1, 1, tzinfo=_dt.timezone.utc) + _dt.timedelta(
        microseconds=ns // 1000
    )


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


def _completeness(
    scan: Scan, topics: Iterable[str], counts: Mapping[str, int], path: str
) -> list[Warning_]:
    warns: list[Warning_] = []
    for topic in topics:
        n = counts.get(topic, 0)
        exp = scan.expected.get(topic) if scan.expected is not None else None
        if exp is not None and n < exp:
            warns.append(
                Warning_(
                    "missing-messages",
                    f"{path}: read {n} of the {exp} messages on {topic} that the file's metadata"
                    " counts",
                )
            )
    return warns


def build_recording(
    path: str,
    fmt: str,
    roles: Mapping[str, str | None],
    opts: ReadOptions,
    catalog: Callable[[], Scan],
    load: Callable[[set[str]], Scan],
) -> Recording:
    """Shared ``read``: names from ``catalog()``, payloads of the needed topics from ``load``."""
    time_source = opts.time_source or "log"
    if time_source not in ("log", "header"):
        raise ReaderError(f"{path}: time source must be 'log' or 'header', not {time_source!r}")
    sha = BackgroundHash(path)  # hashed while the container is read
    cat = catalog()
    topics = _topics(cat.streams)
    cut = f"{path}: the file is truncated and holds no complete message of %s before the damage"
    targets, notes = _role_targets(path, roles, cat, topics, cut)
    need = {t for t, _ in targets.values()}
    scan = load(need)
    loaded = _topics([s for s in scan.streams if s.topic in need])
    warns = list(scan.warnings)
    warns += [Warning_("signals-picked", n) for n in notes]
    decoded, counts = _decode_targets(path, loaded, targets, sorted(need), time_source, warns)
    warns += _completeness(scan, sorted(need), counts, path)
    _drop_bad_samples(path, targets, decoded, warns)
    missing = sum(w.code == "missing-file" for w in scan.warnings)
    cut_or_missing = (scan.truncated, cut, missing)
    epoch = _epoch_ns(min(_first_stamps(path, targets, decoded, topics, *cut_or_missing)))
    signals: dict[str, Signal] = {}
    for role in ("u", "y", "sp", "ambient"):
        if role not in targets:
            continue
        topic, leaf = targets[role]
        t, v = decoded[topic][leaf]
        signals[role] = Signal(
            handover((t - epoch) / 1e9),
            handover(v),
            topics[topic].name(leaf),
            None,
            "step" if role == "u" else "linear",
        )
    details = dict(scan.details)
    details["message_counts"] = counts
    if scan.expected is not None:
        details["expected_counts"] = {t: scan.expected.get(t) for t in sorted(need)}
    details["time_source"] = time_source
    source = SourceInfo(
        path=path,
        format=fmt,
        sha256=sha.result(),
        names={r: s.name for r, s in signals.items()},
        details=details,
    )
    return Recording(signals, source, _to_datetime(epoch), tuple(_dedupe(warns)))


# role -> (topic, leaf) of the signals read
_Targets = dict[str, tuple[str, str]]
# topic -> leaf -> (stamps [ns], values)
_Decoded = dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]


def _role_targets(
    path: str,
    roles: Mapping[str, str | None],
    cat: Scan,
    topics: Mapping[str, _TopicInfo],
    cut: str,
) -> tuple[_Targets, list[str]]:
    """The topic and leaf of each role: the given names looked up, the others picked by
    :func:`~relayid.io.roles.resolve_roles` (and its notes of what it picked); a name not
    found in a truncated file is a :class:`TruncatedFileError`."""
    from ..roles import resolve_roles

    names, canonical = _name_map(topics)
    given = {r: n for r, n in roles.items() if n is not None}
    if roles.get("u") is None or roles.get("y") is None:
        err = _no_signals_error(path, topics)
        if err is not None:
            if cat.truncated:
                raise TruncatedFileError(cut % "any numeric signal") from err
            raise err
    targets: _Targets = {}
    for role, name in given.items():
        try:
            targets[role] = _lookup(name, names, topics, path)
        except SignalNotFoundError as err:
            if cat.truncated:
                raise TruncatedFileError(cut % repr(name)) from err
            raise
    canon_roles = {
        r: (topics[targets[r][0]].name(targets[r][1]) if r in targets else None) for r in roles
    }
    avail = list(canonical) + [
        topics[t].name(leaf) for t, leaf in targets.values() if topics[t].name(leaf) not in names
    ]
    picked, notes = resolve_roles(avail, canon_roles, path=path)
    for role, name in picked.items():
        if role not in targets:
            targets[role] = names[name]
    return targets, notes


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


def _drop_bad_samples(
    path: str, targets: _Targets, decoded: _Decoded, warns: list[Warning_]
) -> None:
    """Drop, in ``decoded``, the samples of implausible stamps (:func:`plausible_stamps`) and
    the values that are not finite (a damaged payload decodes to NaN or inf)."""
    keys = {role: f"{topic}.{leaf}" if leaf else topic for role, (topic, leaf) in targets.items()}
    masks, stamp_warns = plausible_stamps(
        {keys[r]: decoded[tp][lf][0] for r, (tp, lf) in targets.items()}, path
    )
    warns += stamp_warns
    for role, (topic, leaf) in targets.items():
        t, v = decoded[topic][leaf]
        m = masks[keys[role]]
        finite = np.isfinite(v)
        if not finite.all():  # a damaged payload decodes to NaN or inf
            n_bad = int(np.count_nonzero(~finite & m))
            warns.append(
                Warning_(
                    "bad-values-dropped",
                    f"{path}: {keys[role]}: dropped {n_bad} of {v.size} values that are not "
                    "finite numbers (NaN or inf)",
                )
            )
            m = m & finite
        if not m.all():
            decoded[topic][leaf] = (t[m], v[m])


def _first_stamps(
    path: str,
    targets: _Targets,
    decoded: _Decoded,
    topics: Mapping[str, _TopicInfo],
    truncated: bool,
    cut: str,
    missing: int = 0,
) -> list[int]:
    """The first stamp (ns) of each signal; a signal without samples is an error (naming the
    ``missing`` storage files of a bag that may have held them)."""
    firsts = []
    for topic, leaf in targets.values():
        t, _v = decoded[topic][leaf]
        if t.size == 0:
            if truncated:
                raise TruncatedFileError(cut % repr(topics[topic].name(leaf)))
            raise ReaderError(
                f"{path}: signal {topics[topic].name(leaf)} has no samples"
                + (
                    f" ({missing} storage file(s) listed in metadata.yaml are missing)"
                    if missing
                    else ""
                )
            )
        firsts.append(int(t[0]))
    return firsts


def _dedupe(warns: list[Warning_]) -> list[Warning_]:
    return list(dict.fromkeys(warns))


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
