"""An MCAP on a store, read by range requests: the footer and summary from the tail, the
records between chunks through a block cache, then only the chunks holding the topics read
(:func:`_open_ranged`, :func:`_scan_ranged`); :class:`_Fallback` where it cannot."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ....errors import ReaderError
from ..._base import MCAP_MAGIC
from ..streams import Scan, finish_streams
from .chunks import _chunk, _walk_gap
from .reader import (
    _CORRUPT,
    _FOOTER_TAIL,
    _OP_MESSAGE,
    _OP_MESSAGE_INDEX,
    _U32,
    _U64,
    RECORD_LIMIT,
    _Damage,
    _IndexRecord,
    _McapState,
    _records,
    _Source,
)
from .summary import _summary, _summary_mismatch, _summary_scan

# -- an MCAP on a store: range requests -------------------------------------------------------

#: the tail first read of an MCAP on a store: the footer, and the summary when it fits
_TAIL = 1 << 16
#: fsspec's block size for the records between chunks (the Header, DataEnd, any schema,
#: channel, attachment or metadata record outside chunks): one request per block
_GAP_BLOCK = 1 << 14
#: the most one request asks for (a run of consecutive chunks holding the topics read)
_RUN = 1 << 26
_OP_SCHEMA, _OP_CHANNEL, _OP_CHUNK, _OP_DATA_END = 0x03, 0x04, 0x06, 0x0F


class _Fallback(Exception):
    """The summary cannot say where every message of the topics read lies (a message outside
    the chunks, a chunk the index does not list, an index that disagrees with the chunks, a chunk
    without a CRC beside a data section CRC): the object is read whole instead, as a local file
    is, so that the result and its warnings are those of a local read."""


@dataclass
class _Ranged:
    """An MCAP object on a store, opened for range requests: its summary (CRC-checked) and the
    file the chunks are read through (one exact request per run of chunks)."""

    url: str
    f: Any
    size: int
    tail: bytes  # the file from ``base`` to its end (the summary, the footer)
    base: int
    summary: _McapState

    def get(self, f: Any, a: int, b: int) -> bytes:
        """``[a, b)`` of the file: from the tail already read where it lies there, else one
        range request through ``f``."""
        from ...._store import read_range

        if a >= self.base:
            return self.tail[a - self.base : b - self.base]
        if b > self.base:
            return read_range(f, self.url, a, self.base) + self.tail[: b - self.base]
        return read_range(f, self.url, a, b)

    def catalog(self) -> Scan | None:
        """The summary's channels and counts (None: a JSON channel needs a sample message)."""
        st, _bad = _summary(self.tail, set(), False, self.url, self.base)
        got = _summary_scan(st)
        if got is None or any(s.encoding == "json" for s in got.streams):
            return None
        return got


def _summary_start(tail: bytes) -> int | None:
    """The summary's offset from the Footer record that ends ``tail`` (None: no footer)."""
    at = len(tail) - _FOOTER_TAIL
    if (
        at < 0
        or tail[-8:] != MCAP_MAGIC
        or tail[at] != 0x02
        or _U64.unpack_from(tail, at + 1)[0] != 20
    ):
        return None
    (start,) = _U64.unpack_from(tail, at + 9)
    return int(start) or None


def _open_ranged(url: str) -> _Ranged | None:
    """The footer and summary of the MCAP at ``url`` by range requests; None when the file has
    no usable summary with chunk indexes (then it is read whole)."""
    from ...._store import open_input, read_range, size_of

    size = size_of(url)
    f = open_input(url)
    try:
        base = max(0, size - _TAIL)
        tail = read_range(f, url, base, size)
        start = _summary_start(tail)
        if start is None or not 8 <= start < size - _FOOTER_TAIL or size - start > RECORD_LIMIT:
            raise _Fallback
        if start < base:
            tail, base = read_range(f, url, start, base) + tail, start
        summ, bad = _summary(tail, set(), False, url, base)
        if bad is not None or summ is None or not summ.chunk_index or summ.stats is None:
            raise _Fallback
        if summ.conflicts or any(
            sid != 0 and sid not in summ.schemas for _t, _e, sid in summ.chan_recs.values()
        ):
            raise _Fallback
    except _Fallback:
        f.close()
        return None
    except BaseException:
        f.close()
        raise
    return _Ranged(url, f, size, tail, base, summ)


def _regions(summ: _McapState) -> list[tuple[int, int, Any]]:
    """``(start, end, chunk index)`` of each chunk with the Message Index records after it, in
    file order; a :class:`_Fallback` when they overlap or leave the data section."""
    out = sorted(
        (
            (
                ci.chunk_start_offset,
                ci.chunk_start_offset + ci.chunk_length + ci.message_index_length,
                ci,
            )
            for ci in summ.chunk_index
        ),
        key=lambda r: (r[0], r[1]),
    )
    prev = 8
    for a, b, ci in out:
        if a < prev or b > summ.summary_start or ci.chunk_length < 9:
            raise _Fallback
        offs = ci.message_index_offsets
        if offs and (min(offs.values()) != a + ci.chunk_length or max(offs.values()) >= b):
            raise _Fallback
        prev = b
    return out


def _walk_gaps(st: _McapState, r: _Ranged, regions: list[tuple[int, int, Any]]) -> int:
    """The records of the data section between the chunks (through fsspec's block cache, their
    bodies skipped but for schemas, channels and DataEnd); the data section's CRC."""
    from ...._store import open_input

    ends = [8] + [b for _a, b, _ci in regions]
    gaps = list(zip(ends, [a for a, _b, _ci in regions] + [r.summary.summary_start], strict=True))
    crc = 0
    with open_input(r.url, blocks=_GAP_BLOCK) as f:
        if r.get(f, 0, 8) != MCAP_MAGIC:
            raise _Fallback  # (the whole read says what it is not)
        for a, b in gaps:
            p = a
            while p < b:
                head = r.get(f, p, min(p + 9, b))
                if len(head) < 9:
                    raise _Fallback
                op, (ln,) = head[0], _U64.unpack_from(head, 1)
                nxt = p + 9 + ln
                if (
                    nxt > b
                    or ln > RECORD_LIMIT
                    or op in (0, _OP_MESSAGE, _OP_CHUNK, _OP_MESSAGE_INDEX)
                ):
                    raise _Fallback  # a message outside chunks, a chunk outside the index, damage
                if op in (_OP_SCHEMA, _OP_CHANNEL):
                    raw = head + r.get(f, p + 9, nxt)
                    if not _walk_gap(st, raw, 0, len(raw)):
                        raise _Fallback
                elif op == _OP_DATA_END and ln >= 4:
                    (crc,) = _U32.unpack_from(r.get(f, p + 9, p + 13))
                p = nxt
    return crc


def _take_region(st: _McapState, buf: bytes, a: int, b: int, path: str) -> None:
    """The Chunk record and its Message Index records at ``buf[a:b]``."""
    from mcap.exceptions import EndOfFile, McapError
    from mcap.records import Chunk

    src = _Source(buf, a, b)
    probe = _McapState(set(), False)  # a Message record here would be an orphan of the probe
    chunk, index = None, []
    try:
        for rec in _records(probe, src, magic=False):
            if chunk is None and isinstance(rec, Chunk):
                chunk = rec
            elif chunk is not None and isinstance(rec, _IndexRecord):
                index.append(rec.raw)
            else:
                raise _Fallback
    except EndOfFile:
        if src.pos != b:
            raise _Fallback from None
    except (_Damage, McapError, *_CORRUPT):
        raise _Fallback from None
    if chunk is None or probe.orphans:
        raise _Fallback
    _chunk(st, chunk, index, path)


def _scan_ranged(r: _Ranged, keep: set[str]) -> Scan:
    """:func:`scan_mcap` of the ``keep`` topics from the chunks that hold them alone (range
    requests); the other channels from the summary, with its counts."""
    from ...._store import MAX_WHOLE

    summ = r.summary
    stats = summ.stats
    assert stats is not None  # (_open_ranged refuses a summary without statistics)
    st = _McapState(keep, False)
    st.summary = summ
    regions = _regions(summ)
    data_crc = _walk_gaps(st, r, regions)
    want = {cid for cid, rec in summ.chan_recs.items() if rec[0] in keep}
    chosen = [
        x
        for x in regions
        if not x[2].message_index_offsets or want & x[2].message_index_offsets.keys()
    ]
    if sum(b - a for a, b, _ci in chosen) > MAX_WHOLE:
        raise ReaderError(
            f"{r.url}: the chunks of {', '.join(sorted(keep))} are over the {MAX_WHOLE >> 30} GiB"
            " relayid reads of an MCAP object into memory"
        )
    runs: list[list[tuple[int, int, Any]]] = []
    for x in chosen:
        if runs and runs[-1][-1][1] == x[0] and x[1] - runs[-1][0][0] <= _RUN:
            runs[-1].append(x)
        else:
            runs.append([x])
    for run in runs:
        a0 = run[0][0]
        buf = r.get(r.f, a0, run[-1][1])
        for a, b, _ci in run:
            _take_region(st, buf, a - a0, b - a0, r.url)
    if st.unchecked_chunks and data_crc:
        raise _Fallback  # the data section's CRC covers these chunks: checked on the whole file
    if any(st.channels[c].count != n for c, n in stats.items() if c in want and c in st.channels):
        raise _Fallback  # the index missed some message of a topic read
    for cid in summ.chan_recs:  # the channels of the chunks not read
        if cid not in st.channels:
            st.adopt(cid)
    warns = _summary_mismatch(st, summ, r.url) + st.warnings
    finish_streams(st.channels.values())
    expected: dict[str, int] = {}
    for cid, c in stats.items():
        topic = st.channels[cid].topic if cid in st.channels else f"<channel {cid}>"
        expected[topic] = expected.get(topic, 0) + c
    return Scan(list(st.channels.values()), expected, warns, False, {"chunks": len(regions)})
