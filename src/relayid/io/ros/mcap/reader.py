"""The ``mcap`` library's stream reader over the mapped file, with relayid's reading of
Message Index and Message records (:func:`_message_run`), and the state of a walk
(:class:`_McapState`)."""

from __future__ import annotations

import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from ...._store import is_url, open_input
from ....errors import ReaderError
from ....records import Warning_
from ..._base import MCAP_MAGIC, read_bytes
from ..streams import Stream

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
    out: Iterator[Any] = iter(reader.records)
    return out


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
