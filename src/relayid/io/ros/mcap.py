"""MCAP reader.

What parses what:

* **The container -- through the ``mcap`` library.**  Its :class:`~mcap.stream_reader.StreamReader`
  (``emit_chunks=True``, ``record_size_limit=RECORD_LIMIT``) walks the records of the file (the
  magic, Header, Schema, Channel, Chunk, Statistics, DataEnd, Footer, ...), the summary section
  (found from the Footer, by offset, as the library's own ``SeekingReader.get_summary`` does) and
  the records inside a chunk.  Each Chunk record is decompressed by relayid, bounded
  (:func:`relayid.io._inflate.inflate`: its stated size within a ratio and size limit, checked
  before inflating, and never more inflated than it states), and its CRC validated as the
  library's ``get_chunk_data_stream(chunk, validate_crc=True)`` does (a CRC of 0 means "not
  computed"; the library inflates an lz4 chunk unbounded).  The library reads from
  :class:`_Source`, a file object over the memory-mapped
  file (:func:`~relayid.io._base.read_bytes`): the library copies each record it reads (a chunk's
  compressed bytes), never the whole file.  The data section CRC is not checked
  (``validate_crcs`` of the stream reader only does that in ``emit_chunks`` mode; the chunk
  CRCs cover the chunked data).
* **The library's errors, mapped onto relayid's:** ``EndOfFile`` (a record runs past the end
  of the data; :class:`_Source` raises it on a short read, where the library would hand over
  the short bytes) and the reserved opcode 0x00 (a zeroed or sparse tail, which the library
  would skip nine bytes at a time) end the walk with a ``truncated-file`` warning: the messages
  before the damage are read.  ``RecordLengthLimitExceeded``: damage (truncated) when the
  record would run past the end of the file, else a one-line :class:`ReaderError`.
  ``CRCValidationError`` or a chunk that does not decompress: ``corrupt-chunk``, the chunk left
  out; an unknown compression (or the library's ``UnsupportedCompressionError``):
  ``unreadable-chunk``.
* **Message Index records and Message records -- by relayid**, from the bytes the library reads
  (:meth:`_Records._read_record`, the one override of the stream reader): message indexes as
  raw bytes for numpy, and each Message record's 22-byte prefix (channel id, sequence, log
  time, publish time) unpacked by ``struct``.  The library's own ``MessageIndex.read`` and
  ``Message.read`` build Python objects per entry: measured on 400,000 messages (200,000 per
  topic, 25 zstd chunks, the benchmark's file) the library's record walk took 1.68 s with its
  message indexes and 0.013 s with them as raw bytes (relayid's whole read 0.27 s, mcap_ros2's
  decoding 11.7 s).  On a file of 400,000 unchunked small messages the library's walk took
  4.3 s with ``Message`` objects, 1.7-2.4 s with raw message bodies, relayid's own loop over
  the mapped bytes 0.77 s (mcap_ros2: 6.7 s): so a run of consecutive Message records after the
  first one the library hands over is taken by :func:`_message_run` (checks: opcode 0x05,
  length >= 22, within ``RECORD_LIMIT`` and the data), and the library resumes at the first
  other record.
* **Messages of a chunk located in bulk** from its Message Index records and checked against
  the records (:func:`_chunk_bulk`); a chunk without index, or whose index disagrees, is walked
  by the library (and :func:`_message_run`).  Payloads are kept as offsets into one buffer
  (:class:`~.decoding.Packed`), not as one object per message.
* Messages are decoded by :mod:`.msgdefs` (``cdr``, ``ros1``), :mod:`.jsonmsg` and
  :mod:`.protobuf`; signals named and the recording built by :mod:`.streams`.

The counts read are compared with the file's summary statistics and a shortfall is reported as
a warning.

**An MCAP on a store** (a URL) is read by range requests, as the library's ``SeekingReader``
reads by seeking (:func:`_open_ranged`, :func:`_scan_ranged`): the last 64 KiB (the footer, and
the summary when it fits; else one more request for it), the records of the data section
between the chunks through fsspec's block cache (16 KiB blocks: the Header, DataEnd, any
schema or channel outside chunks; attachments and metadata skipped by their length), then only
the chunks whose Chunk Index lists a channel of the topics read, each with its Message Index
records, one request per run of consecutive chunks (at most 64 MiB), taken by :func:`_chunk` as
in the walk of a whole file.  The other channels come from the summary, with its counts.  Where
the summary cannot say where every message of those topics lies -- no summary, CRC or chunk
index, a chunk outside the data section or overlapping another, a message, chunk or message
index outside the indexed chunks, fewer messages read than the statistics count, a chunk
without CRC where the data section has one -- the object is read whole (at most
:data:`relayid._store.MAX_WHOLE`) and walked as a local file, with the same warnings.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..._store import is_url, open_input
from ...errors import ReaderError
from ...records import Recording, Warning_, first_few
from .._base import MCAP_MAGIC, ReadOptions, SignalSummary, read_bytes
from .._inflate import InflateError, inflate
from . import decoding
from .decoding import MAX_GAPS, distinct, rows
from .streams import Scan, Stream, build_recording, build_summaries, finish_streams

__all__ = [
    "sniff",
    "read",
    "list_signals",
    "MCAP_MAGIC",
    "RECORD_LIMIT",
    "scan_mcap",
    "mcap_catalog",
]

#: the largest record (a chunk, an attachment) relayid lets the library read into memory, and
#: the largest uncompressed chunk
RECORD_LIMIT = 1 << 30

_U64 = struct.Struct("<Q")
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_MSG = struct.Struct("<HIQ")
_OP_MESSAGE, _OP_MESSAGE_INDEX = 0x05, 0x07
_FOOTER_TAIL = 1 + 8 + 8 + 8 + 4 + 8  # footer record and the closing magic


def sniff(path: str) -> bool:
    """True when ``path`` is a file starting with the MCAP magic."""
    try:
        if not is_url(path) and not os.path.isfile(path):
            return False
        with open_input(path) as f:
            return bool(f.read(8) == MCAP_MAGIC)
    except OSError:
        return False


def _load_bytes(path: str) -> bytes:
    data: bytes = read_bytes(path)  # an mmap, used as bytes
    if data[:8] != MCAP_MAGIC:
        raise ReaderError(f"{path}: not an MCAP file (no MCAP magic at the start)")
    return data


# -- the library's reader, over the mapped file ----------------------------------------------


class _Damage(Exception):
    """A record that cannot be one: the reserved opcode 0x00, a Message shorter than its
    prefix.  The walk ends there, as at the end of the data."""


class _Source:
    """A read-only file object over ``buf[pos:end]`` (an mmap, bytes) for the library: every
    read is exact or raises ``mcap.exceptions.EndOfFile`` (a record cut by the end of the
    data); ``pos`` is where the next record starts between records."""

    def __init__(self, buf: Any, pos: int = 0, end: int | None = None) -> None:
        from mcap.exceptions import EndOfFile

        self.buf = buf
        self.pos = pos
        self.end = len(buf) if end is None else end
        self._eof = EndOfFile

    def read(self, n: int = -1) -> bytes:
        p = self.pos
        if n < 0 or p + n > self.end:
            raise self._eof()
        self.pos = p + n
        return bytes(self.buf[p : p + n])


@dataclass
class _IndexRecord:
    """A Message Index record, whole (opcode, length, body) for :func:`_message_indexes`."""

    raw: bytes


_READER: Any = None


def _reader_class() -> Any:
    """The library's stream reader with relayid's one override (built on first use, so that
    importing this module does not import ``mcap``)."""
    global _READER
    if _READER is not None:
        return _READER
    from mcap.opcode import Opcode
    from mcap.stream_reader import StreamReader

    class _Records(StreamReader):
        st: _McapState
        src: _Source
        top: bool  # the file's records (not a chunk's)

        def _read_record(self, opcode: int, length: int) -> Any:
            if opcode == 0:
                raise _Damage("opcode 0x00 is reserved")
            if opcode == Opcode.MESSAGE:
                if length < 22:
                    raise _Damage("a message record shorter than its header")
                src = self.src
                if self.top:
                    self.st.loose += 1  # a message outside a chunk: no chunk CRC covers it
                self.st.message(self._stream.read(length))
                src.pos = _message_run(self.st, src.buf, src.pos, src.end)
                return None
            if opcode == Opcode.DATA_END and self.top:
                self.st.data_end_at = self.src.pos - 9  # the data section ends at its opcode
            if opcode == Opcode.MESSAGE_INDEX:
                body = self._stream.read(length)
                return _IndexRecord(bytes([_OP_MESSAGE_INDEX]) + _U64.pack(length) + body)
            return super()._read_record(opcode, length)

    _READER = _Records
    return _READER


def _records(st: _McapState, src: _Source, *, magic: bool) -> Iterator[Any]:
    """The records the library reads from ``src`` (Messages go to ``st`` and are not yielded)."""
    reader = _reader_class()(
        src,
        skip_magic=not magic,
        emit_chunks=True,
        validate_crcs=False,
        record_size_limit=RECORD_LIMIT,
    )
    reader.st, reader.src, reader.top = st, src, magic
    return iter(reader.records)


def _message_run(st: _McapState, buf: Any, pos: int, end: int) -> int:
    """Take the Message records that follow at ``buf[pos:end]``; the position after them."""
    u64 = _U64.unpack_from
    msg = _MSG.unpack_from
    channels = st.channels
    limit, op = RECORD_LIMIT, _OP_MESSAGE
    while pos + 9 <= end and buf[pos] == op:
        (ln,) = u64(buf, pos + 1)
        nxt = pos + 9 + ln
        if ln < 22 or ln > limit or nxt > end:
            break  # the library reads it (and says what is wrong)
        cid, _seq, lt = msg(buf, pos + 9)
        ch = channels.get(cid) or st.adopt(cid)
        if ch is None:
            st.orphans += 1
        else:  # as _McapState.message, inline (a third of the time of a run)
            ch.count += 1
            ch.times.append(lt)
            if ch.payloads is not None:
                ch.payloads.append(buf[pos + 31 : nxt])
            elif ch.first is None and st.keep_first:
                ch.first = bytes(buf[pos + 31 : nxt])
        pos = nxt
    return pos


def _past_end(src: _Source) -> bool:
    """After ``RecordLengthLimitExceeded`` (raised with ``src.pos`` just after the length): the
    record would run past the end of the data (damage, not a record relayid refuses)."""
    (ln,) = _U64.unpack_from(src.buf, src.pos - 8)
    return bool(src.pos + ln > src.end)


class _McapState:
    def __init__(self, keep: set[str] | None, keep_first: bool) -> None:
        self.keep = keep
        self.keep_first = keep_first
        self.schemas: dict[int, tuple[str, str, bytes]] = {}
        self.channels: dict[int, Stream] = {}
        self.chan_recs: dict[int, tuple[str, str, int]] = {}  # id -> topic, encoding, schema id
        self.stats: dict[int, int] | None = None
        self.warnings: list[Warning_] = []
        self.orphans = 0
        self.footer_end: int | None = None  # where the footer record ends
        self.summary_start = 0
        self.chunks = 0
        self.bad_chunks = 0
        #: the summary section's records (CRC-checked), used only for what the data section
        #: does not define: a channel whose record was in a chunk that is lost
        self.summary: _McapState | None = None
        self.loose = 0  # messages outside chunks
        self.unchecked_chunks = 0  # chunks without a CRC
        self.data_end_at: int | None = None  # offset of the DataEnd record
        self.data_crc = 0
        self.conflicts: list[str] = []  # channel ids defined twice, differently
        self.chunk_index: list[Any] = []  # the summary's Chunk Index records

    def message(self, body: Any) -> None:
        """One Message record's body (channel id, sequence, log time, publish time, data)."""
        cid, _seq, lt = _MSG.unpack_from(body)
        ch = self.channels.get(cid) or self.adopt(cid)
        if ch is None:
            self.orphans += 1
            return
        ch.count += 1
        ch.times.append(lt)
        if ch.payloads is not None:
            ch.payloads.append(body[22:])
        elif ch.first is None and self.keep_first:
            ch.first = bytes(body[22:])

    def _stream(self, topic: str, encoding: str, schema_id: int) -> Stream:
        sch = self.schemas.get(schema_id)
        if sch is None and self.summary is not None:
            sch = self.summary.schemas.get(schema_id)
        name, senc, data = sch or ("", "", b"")
        s = Stream(topic, name, encoding, senc, data)
        if self.keep is None or topic in self.keep:
            s.payloads = []
        return s

    def adopt(self, cid: int) -> Stream | None:
        """The stream of a channel the data section has not defined (its record was in a lost
        chunk), from the summary section's record; None when the summary has none."""
        if self.summary is None or cid not in self.summary.chan_recs:
            return None
        rec = self.summary.chan_recs[cid]
        self.chan_recs[cid] = rec
        s = self.channels[cid] = self._stream(*rec)
        return s

    def record(self, rec: Any) -> None:
        """A Schema, Channel, Statistics or DataEnd record of the library (others are
        ignored)."""
        from mcap.records import Channel, ChunkIndex, DataEnd, Schema, Statistics

        if isinstance(rec, Schema):
            self.schemas[rec.id] = (rec.name, rec.encoding, bytes(rec.data))
        elif isinstance(rec, Channel):
            new = (rec.topic, rec.message_encoding, rec.schema_id)
            if rec.id in self.channels:
                if self.chan_recs.get(rec.id, new) != new:
                    self.conflicts.append(f"channel {rec.id} defined twice ({rec.topic!r})")
                return
            self.chan_recs[rec.id] = new
            self.channels[rec.id] = self._stream(*self.chan_recs[rec.id])
        elif isinstance(rec, Statistics):
            self.stats = dict(rec.channel_message_counts)
        elif isinstance(rec, DataEnd):
            self.data_crc = rec.data_section_crc
        elif isinstance(rec, ChunkIndex):
            self.chunk_index.append(rec)


_CORRUPT = (struct.error, UnicodeDecodeError, ValueError, KeyError, IndexError)


def _walk(st: _McapState, src: _Source, path: str) -> tuple[bool, bool]:
    """The library's walk over the records of a whole file; return (footer seen, truncated).
    A chunk is taken once the Message Index records that follow it have been read."""
    from mcap.exceptions import EndOfFile, McapError, RecordLengthLimitExceeded
    from mcap.records import Chunk, DataEnd, Footer

    pending: Chunk | None = None
    index: list[bytes] = []
    footer = trunc = summary = False
    try:
        for rec in _records(st, src, magic=True):
            if isinstance(rec, _IndexRecord):
                if pending is not None:
                    index.append(rec.raw)
                continue
            if pending is not None:
                _chunk(st, pending, index, path)
                pending, index = None, []
            if isinstance(rec, Chunk):
                pending = rec
            elif isinstance(rec, Footer):
                st.footer_end = src.pos
                footer = True
                break
            elif not summary:  # the summary section's records: read by offset, CRC-checked
                st.record(rec)
                summary = isinstance(rec, DataEnd)
    except (EndOfFile, _Damage):
        trunc = True
    except RecordLengthLimitExceeded as err:
        if not _past_end(src):
            raise ReaderError(
                f"{path}: {err} (relayid reads MCAP records of up to {RECORD_LIMIT} bytes)"
            ) from None
        trunc = True
    except (McapError, *_CORRUPT) as err:
        raise ReaderError(f"{path}: corrupt MCAP record ({err})") from err
    if pending is not None:  # the file ends (or is cut) after the chunk's message indexes
        _chunk(st, pending, index, path)
    return footer, trunc


def _message_indexes(buf: Any, pos: int, end: int) -> tuple[dict[int, list[np.ndarray]], int]:
    """The Message Index records at ``buf[pos:end]`` (they follow their chunk): channel id ->
    (log_time, offset) uint64 pairs, and the position after the last complete one."""
    out: dict[int, list[np.ndarray]] = {}
    u64 = _U64.unpack_from
    while pos + 9 <= end and buf[pos] == _OP_MESSAGE_INDEX:
        (ln,) = u64(buf, pos + 1)
        body = pos + 9
        if body + ln > end or ln < 6:
            break
        (cid,) = _U16.unpack_from(buf, body)
        (rl,) = _U32.unpack_from(buf, body + 2)
        if 6 + rl <= ln:
            k = rl // 16
            arr = np.frombuffer(buf, dtype="<u8", count=2 * k, offset=body + 6).reshape(k, 2)
            out.setdefault(cid, []).append(arr)
        pos = body + ln
    return out, pos


def _chunk_bulk(st: _McapState, data: Any, index: dict[int, list[np.ndarray]]) -> bool:
    """The messages of one decompressed chunk located from its Message Index records, without a
    Python step per message.  False (nothing recorded) unless the index accounts for every
    message of the chunk, so that the result is the one of walking the records one by one.

    Layout: a Message record is opcode ``0x05`` (1 byte), record length (uint64), channel id
    (uint16), sequence (uint32), log time (uint64), publish time (uint64), then the payload; the
    index offsets point at the opcode.  Checked for every indexed message: opcode, channel id
    equal to the index's, record inside the chunk, records not overlapping; the stretches between
    them may only hold schema/channel records.  Times are the records' log times."""
    if not index:
        return False
    arr = np.frombuffer(data, dtype=np.uint8)
    n = arr.size
    cids = []
    offs = []
    for cid, parts in index.items():
        ent = parts[0] if len(parts) == 1 else np.concatenate(parts)
        if ent.size:
            cids.append(np.full(ent.shape[0], cid, dtype=np.int64))
            offs.append(ent[:, 1])
    if not offs:
        return False
    off_u = np.concatenate(offs)
    if int(off_u.max()) + 31 > n:
        return False
    off = off_u.astype(np.int64)
    cid_of = np.concatenate(cids)
    order = np.argsort(off, kind="stable")
    off, cid_of = off[order], cid_of[order]
    head = rows(arr, off, 31)
    ln = np.ascontiguousarray(head[:, 1:9]).view("<u8").reshape(-1)
    if not ((head[:, 0] == _OP_MESSAGE).all() and (ln >= 22).all()):
        return False
    if int(ln.max()) > n:
        return False
    ends = off + 9 + ln.astype(np.int64)
    if int(ends[-1]) > n or (ends[:-1] > off[1:]).any():
        return False
    gaps = np.flatnonzero(ends[:-1] < off[1:])
    if gaps.size > MAX_GAPS:
        return False
    stretches = [(0, int(off[0]))] + [(int(ends[g]), int(off[g + 1])) for g in gaps]
    stretches.append((int(ends[-1]), n))
    if not all(_walk_gap(st, data, a, b) for a, b in stretches if a < b):
        return False
    rec_cid = np.ascontiguousarray(head[:, 9:11]).view("<u2").reshape(-1)
    chans = distinct(cid_of)
    if (rec_cid != cid_of).any() or any(
        c not in st.channels and st.adopt(c) is None for c in chans
    ):
        return False
    times = np.ascontiguousarray(head[:, 15:23]).view("<u8").reshape(-1).astype(np.int64)
    for c in chans:
        sel = np.flatnonzero(cid_of == c)
        ch = st.channels[c]
        ps, pl = off[sel] + 31, ln[sel].astype(np.int64) - 22
        if ch.payloads is None and ch.first is None and st.keep_first:
            ch.first = arr[ps[0] : ps[0] + pl[0]].tobytes()
        ch.add_block(times[sel], data, ps, pl)
    return True


def _chunk(st: _McapState, chunk: Any, index: list[bytes], path: str) -> None:
    """One Chunk record: decompressed (bounded) and CRC-checked, its messages located in
    bulk from ``index`` (the raw Message Index records that follow it) or walked."""
    st.chunks += 1
    if chunk.uncompressed_crc == 0:
        st.unchecked_chunks += 1
    comp, usize = chunk.compression, chunk.uncompressed_size
    if comp not in ("", "zstd", "lz4"):  # the library would take the bytes as uncompressed
        st.bad_chunks += 1
        st.warnings.append(
            Warning_("unreadable-chunk", f"{path}: chunk compression {comp!r} is not supported")
        )
        return
    what = None
    if usize > RECORD_LIMIT:
        what = f"it says {usize} bytes uncompressed, over the {RECORD_LIMIT}-byte limit"
    elif comp:  # inflated bounded (a ratio and size limit, streaming), then CRC-checked
        try:
            data = inflate(comp, chunk.data, usize)
        except ImportError as err:  # zstandard or lz4 absent
            st.bad_chunks += 1
            st.warnings.append(
                Warning_("unreadable-chunk", f"{path}: a {comp} chunk needs {err.name or err}")
            )
            return
        except InflateError as err:
            st.bad_chunks += 1
            st.warnings.append(Warning_("corrupt-chunk", f"{path}: a {comp} chunk {err}"))
            return
    else:
        data = chunk.data
        if len(data) != usize:
            what = f"{len(data)} bytes where the chunk says {usize}"
    if what is None and chunk.uncompressed_crc != 0 and zlib.crc32(data) != chunk.uncompressed_crc:
        what = "its CRC does not match its records"
    if what is not None:
        # what the mcap library refuses: a chunk whose records are not the ones written
        st.bad_chunks += 1
        st.warnings.append(
            Warning_("corrupt-chunk", f"{path}: a chunk was left out: {what} (damaged data)")
        )
        return
    if index and decoding.BULK:
        raw = b"".join(index)
        found, _after = _message_indexes(raw, 0, len(raw))
        if found and _chunk_bulk(st, data, found):
            return
    if not _walk_chunk(st, data):
        st.warnings.append(Warning_("corrupt-chunk", f"{path}: a chunk ends inside a record"))


def _walk_chunk(st: _McapState, data: bytes) -> bool:
    """The records of a decompressed chunk, through the library; False when one is cut or
    damaged (the complete records before it are taken)."""
    from mcap.exceptions import EndOfFile, McapError

    src = _Source(data)
    try:
        for rec in _records(st, src, magic=False):
            st.record(rec)  # schemas and channels (a chunk holds no other records)
    except EndOfFile:
        return src.pos == src.end  # the end of the chunk between two records
    except (_Damage, McapError, *_CORRUPT):
        return False
    return True


def _walk_gap(st: _McapState, data: Any, pos: int, end: int) -> bool:
    """The records of a stretch of a chunk between indexed messages, through the library:
    schema and channel records are taken; False when a record does not fit or is a message
    (the index missed it)."""
    from mcap.exceptions import EndOfFile, McapError
    from mcap.records import Channel, Schema

    src = _Source(data, pos, end)
    seen: list[Any] = []
    probe = _McapState(set(), False)  # a message here lands in the probe, not in ``st``
    try:
        for rec in _records(probe, src, magic=False):
            seen.append(rec)
    except EndOfFile:
        if src.pos != src.end:
            return False
    except (_Damage, McapError, *_CORRUPT):
        return False
    if probe.orphans or any(not isinstance(r, (Schema, Channel)) for r in seen):
        return False
    for r in seen:
        st.record(r)
    return True


# -- the summary section ----------------------------------------------------------------------


def _summary(
    data: Any, keep: set[str] | None, keep_first: bool, path: str = "", base: int = 0
) -> tuple[_McapState | None, Warning_ | None]:
    """The summary section's records (schemas, channels, statistics, chunk indexes) when the
    file ends in an intact footer; None without one or when the summary is damaged.  Read by
    offset, as the library's ``SeekingReader.get_summary`` does, and checked against the
    footer's summary CRC (which the library does not check; the TypeScript reader does): a
    summary whose CRC does not match is ignored, with the warning returned beside.  ``data``:
    the file from offset ``base`` to its end (the whole file, or its tail read from a store)."""
    from mcap.exceptions import McapError
    from mcap.records import Footer

    end = len(data)  # offsets in ``data``; the file's own are ``base`` more
    if end < 8 + _FOOTER_TAIL or data[end - 8 :] != MCAP_MAGIC:
        return None, None
    st = _McapState(keep, keep_first)
    try:
        footer = next(_records(st, _Source(data, end - _FOOTER_TAIL), magic=False))
        if not isinstance(footer, Footer):
            return None, None
        start = footer.summary_start - base
        if footer.summary_start == 0 or start < 0 or start >= end - _FOOTER_TAIL:
            return None, None
        if footer.summary_crc != 0 and _crc(data, start, end - 12) != footer.summary_crc:
            return None, Warning_(
                "summary-crc",
                f"{path}: the MCAP summary section does not match its CRC (damaged); it was "
                "ignored and the data section read alone (no message counts to check against)",
            )
        for rec in _records(st, _Source(data, start, end - 8), magic=False):
            if isinstance(rec, Footer):
                break
            st.record(rec)
    except (_Damage, McapError, StopIteration, *_CORRUPT):
        return None, None
    st.summary_start = start + base
    return st, None


def _crc(data: Any, start: int, stop: int) -> int:
    """CRC-32 of ``data[start:stop]`` (an mmap: read in place, not copied)."""
    import zlib

    with memoryview(data) as mv, mv[start:stop] as part:
        return zlib.crc32(part)


def _check_data_crc(st: _McapState, data: Any, path: str) -> None:
    """The data section's CRC (DataEnd), where messages lie outside chunks or in chunks without
    a CRC of their own (elsewhere the chunk CRCs cover every message).  The library checks it
    in its record walk when asked (``validate_crcs``), from the start of the file to the DataEnd
    record, as here.

    Raises
    ------
    ReaderError
        The CRC does not match: some byte of the data section is damaged and nothing says
        which message holds it.
    """
    if st.data_end_at is None or st.data_crc == 0 or not (st.loose or st.unchecked_chunks):
        return
    if _crc(data, 0, st.data_end_at) != st.data_crc:
        raise ReaderError(
            f"{path}: the MCAP data section does not match its CRC (the file is damaged; "
            "relayid cannot tell which messages are wrong)"
        )


def _summary_mismatch(st: _McapState, summ: _McapState, path: str) -> list[Warning_]:
    """Where the summary section defines a schema or channel otherwise than the data section
    (whose records were used); summary-only channels of a topic the data section does not
    have are added (no messages read)."""
    diffs = list(summ.conflicts)
    for sid, sch in summ.schemas.items():
        if sid in st.schemas and st.schemas[sid] != sch:
            diffs.append(f"schema {sid} ({st.schemas[sid][0]!r}, {sch[0]!r} in the summary)")
    topics = {r[0] for r in st.chan_recs.values()}
    for cid, rec in summ.chan_recs.items():
        mine = st.chan_recs.get(cid)
        if mine is None:
            if rec[0] in topics:
                diffs.append(f"channel {cid} (none, topic {rec[0]!r} in the summary)")
            else:
                st.chan_recs[cid] = rec
                st.channels[cid] = st._stream(*rec)
        elif mine != rec:
            diffs.append(f"channel {cid} (topic {mine[0]!r}, {rec[0]!r} in the summary)")
    if not diffs:
        return []
    return [
        Warning_(
            "summary-mismatch",
            f"{path}: the MCAP summary section disagrees with the data section: "
            f"{first_few(diffs)}; the data section's records were used",
        )
    ]


def scan_mcap(
    path: str,
    keep: set[str] | None,
    *,
    keep_first: bool = False,
    data: bytes | None = None,
) -> Scan:
    """One pass over an MCAP file: every channel with its log times, payloads of ``keep`` topics
    (all with None), and the summary statistics."""
    if data is None:
        data = _load_bytes(path)
    st = _McapState(keep, keep_first)
    # the summary's schemas and channels stand in for those of the data section that are lost
    # (a damaged chunk that held a channel's record then loses its own messages only, not
    # every later message of that channel); the data section's own records come first
    st.summary, bad_summary = _summary(data, keep, keep_first, path)
    footer, trunc = _walk(st, _Source(data), path)
    warns = [bad_summary] if bad_summary is not None else []
    if st.summary is not None:
        warns += _summary_mismatch(st, st.summary, path)
        st.stats = st.summary.stats
    if not trunc:
        _check_data_crc(st, data, path)
    finish_streams(st.channels.values())
    warns += st.warnings
    if not footer:
        trunc = True
    elif st.footer_end is not None and len(data) > st.footer_end + 8:
        warns.append(
            Warning_(
                "trailing-bytes",
                f"{path}: {len(data) - st.footer_end - 8} bytes after the MCAP footer and its "
                "magic were ignored (the file was padded or appended to)",
            )
        )
    if trunc:
        n = sum(c.count for c in st.channels.values())
        warns.insert(
            0,
            Warning_(
                "truncated-file",
                f"{path}: the file is truncated (no MCAP footer); read the {n} messages before"
                " the damage",
            ),
        )
    expected: dict[str, int] | None = None
    if st.stats is not None:
        expected = {}
        for cid, c in st.stats.items():
            topic = st.channels[cid].topic if cid in st.channels else f"<channel {cid}>"
            expected[topic] = expected.get(topic, 0) + c
    details = {"chunks": st.chunks}
    return Scan(list(st.channels.values()), expected, warns, trunc, details)


def mcap_summary(path: str, data: bytes | None = None) -> Scan | None:
    """Channels and statistics from the summary section, or None when it has no channels."""
    if data is None:
        data = _load_bytes(path)
    st, _bad = _summary(data, set(), False, path)
    return _summary_scan(st)


def _summary_scan(st: _McapState | None) -> Scan | None:
    """The :class:`Scan` of a summary section's records (:func:`mcap_summary`)."""
    if st is None or not st.channels or st.stats is None:
        return None
    if any(sid != 0 and sid not in st.schemas for _t, _e, sid in st.chan_recs.values()):
        return None  # a summary that repeats channels but not schemas (a Writer option)
    if st.conflicts or any(c and cid not in st.channels for cid, c in st.stats.items()):
        return None  # a summary that does not hold together: the data section says
    expected: dict[str, int] = {}
    streams = list(st.channels.values())
    for cid, c in st.stats.items():
        if cid in st.channels:
            t = st.channels[cid].topic
            expected[t] = expected.get(t, 0) + c
            st.channels[cid].count = c
    return Scan(streams, expected)


def mcap_catalog(path: str, data: bytes | None = None) -> Scan:
    """Channels and expected counts: the summary section when it has them and no channel needs a
    sample message to know its fields (JSON), else a pass over the data."""
    if data is None:
        data = _load_bytes(path)
    summ = mcap_summary(path, data)
    if summ is not None and not any(s.encoding == "json" for s in summ.streams):
        return summ
    return scan_mcap(path, set(), keep_first=True, data=data)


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
        from ..._store import read_range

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
    from ..._store import open_input, read_range, size_of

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
    from ..._store import open_input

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
    from ..._store import MAX_WHOLE

    summ = r.summary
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
    if any(
        st.channels[c].count != n for c, n in summ.stats.items() if c in want and c in st.channels
    ):
        raise _Fallback  # the index missed some message of a topic read
    for cid in summ.chan_recs:  # the channels of the chunks not read
        if cid not in st.channels:
            st.adopt(cid)
    warns = _summary_mismatch(st, summ, r.url) + st.warnings
    finish_streams(st.channels.values())
    expected: dict[str, int] = {}
    for cid, c in summ.stats.items():
        topic = st.channels[cid].topic if cid in st.channels else f"<channel {cid}>"
        expected[topic] = expected.get(topic, 0) + c
    return Scan(list(st.channels.values()), expected, warns, False, {"chunks": len(regions)})


def read(path: str, roles: Mapping[str, str | None], opts: ReadOptions) -> Recording:
    """Read the ``u``/``y``/``sp`` signals of an MCAP file.

    Parameters
    ----------
    path : str
    roles : {"u": name or None, "y": name or None, "sp": name or None}
    opts : ReadOptions
        ``time_source``: ``"log"`` (message log time) or ``"header"`` (``header.stamp``).

    Raises
    ------
    ReaderError
        Unreadable, empty or corrupt file; an encoding that cannot be decoded.
    TruncatedFileError
        The file is cut before the first message of a requested signal.
    SignalNotFoundError
        A named signal is absent or has no numeric field; ``u``/``y`` cannot be picked.
    """
    path = os.fspath(path)
    ranged = _open_ranged(path) if is_url(path) else None
    whole: list[Any] = []

    def data() -> Any:  # the whole file: mapped (local), or read once (a store's fallback)
        if not whole:
            whole.append(_load_bytes(path))
        return whole[0]

    def catalog() -> Scan:
        got = ranged.catalog() if ranged is not None else None
        return got if got is not None else mcap_catalog(path, data())

    def load(need: set[str]) -> Scan:
        if ranged is not None:
            try:
                return _scan_ranged(ranged, need)
            except _Fallback:
                pass
        return scan_mcap(path, need, data=data())

    try:
        return build_recording(path, "mcap", roles, opts, catalog, load)
    finally:
        if ranged is not None:
            ranged.f.close()


def list_signals(path: str, opts: ReadOptions) -> list[SignalSummary]:
    """Every numeric signal of an MCAP file, with count, first/last time and median interval."""
    path = os.fspath(path)
    header = (opts.time_source or "log") == "header"
    scan = scan_mcap(path, None if header else set(), keep_first=True)
    for s in scan.streams:
        if s.first is None and s.payloads:
            s.first = bytes(s.payloads[0])
    return build_summaries(path, opts, scan)
