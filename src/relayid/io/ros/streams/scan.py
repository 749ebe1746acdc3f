"""The raw messages of one channel/connection/topic (:class:`Stream`), merged into one buffer
(:func:`finish_streams`), and what a container pass found (:class:`Scan`)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ....records import Warning_
from ..decoding import Packed
from .stamps import ns_array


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
