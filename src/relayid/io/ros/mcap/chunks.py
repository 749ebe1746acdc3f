"""The walk over the records of a whole MCAP file and the decoding of its chunks: messages
located in bulk from the Message Index records (:func:`_chunk_bulk`), else walked by the
library."""

from __future__ import annotations

import zlib
from typing import Any

import numpy as np

from ....errors import ReaderError
from ....records import Warning_
from ..._inflate import InflateError, inflate
from .. import decoding
from ..decoding import MAX_GAPS, distinct, rows
from .reader import (
    _CORRUPT,
    _OP_MESSAGE,
    _OP_MESSAGE_INDEX,
    _U16,
    _U32,
    _U64,
    RECORD_LIMIT,
    _Damage,
    _IndexRecord,
    _McapState,
    _past_end,
    _records,
    _Source,
)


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
