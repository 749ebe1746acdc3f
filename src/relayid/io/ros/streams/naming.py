"""Signal names: the topics of a scan with their decoders and numeric leaves
(:func:`_topics`), the names and aliases of the signals, and a requested name looked up."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from ....errors import ReaderError, SignalNotFoundError
from ..decoding import Decoder, Unsupported
from .decoders import make_decoder
from .scan import Stream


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
