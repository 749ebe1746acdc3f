"""MCAP reader.

The container is parsed here (records, chunks, summary statistics) rather than through the
``mcap`` package, so that a truncated file still yields the messages before the damage and so that
numeric topics are decoded in bulk:

* The messages of a chunk are located from the Message Index records that follow it, in bulk,
  and checked against the records (:func:`_chunk_bulk`); a chunk without index, or whose index
  disagrees, is walked record by record.  Payloads are kept as offsets into one buffer
  (:class:`~.decoding.Packed`), not as one object per message.
* Messages are decoded by :mod:`.msgdefs` (``cdr``, ``ros1``), :mod:`.jsonmsg` and
  :mod:`.protobuf`; signals named and the recording built by :mod:`.streams`.

The counts read are compared with the file's summary statistics and a shortfall is reported as
a warning.
"""

from __future__ import annotations

import os
import struct
import zlib
from collections.abc import Mapping
from typing import Any

import numpy as np

from ...errors import ReaderError
from ...records import Recording, Warning_
from .._base import ReadOptions, SignalSummary, read_bytes
from . import decoding
from .decoding import MAX_GAPS, Malformed, Unsupported, distinct, rows
from .streams import Scan, Stream, build_recording, build_summaries, finish_streams

__all__ = ["sniff", "read", "list_signals", "MCAP_MAGIC", "scan_mcap", "mcap_catalog"]

MCAP_MAGIC = b"\x89MCAP0\r\n"


_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_MSG = struct.Struct("<HIQ")
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 1, 2, 3, 4, 5, 6
_OP_MESSAGE_INDEX, _OP_STATISTICS, _OP_DATA_END = 0x07, 0x0B, 0x0F


def _str(buf: Any, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    if pos + n > len(buf):
        raise Malformed
    return bytes(buf[pos : pos + n]).decode("utf-8", "replace"), pos + n


def sniff(path: str) -> bool:
    """True when ``path`` is a file starting with the MCAP magic."""
    try:
        if not os.path.isfile(path):
            return False
        with open(path, "rb") as f:
            return f.read(8) == MCAP_MAGIC
    except OSError:
        return False


def _load_bytes(path: str) -> bytes:
    data: bytes = read_bytes(path)  # an mmap, used as bytes
    if data[:8] != MCAP_MAGIC:
        raise ReaderError(f"{path}: not an MCAP file (no MCAP magic at the start)")
    return data


class _McapState:
    def __init__(self, keep: set[str] | None, keep_first: bool) -> None:
        self.keep = keep
        self.keep_first = keep_first
        self.schemas: dict[int, tuple[str, str, bytes]] = {}
        self.channels: dict[int, Stream] = {}
        self.stats: dict[int, int] | None = None
        self.warnings: list[Warning_] = []
        self.orphans = 0
        self.footer_end: int | None = None  # where the footer record ends
        self.chunks = 0
        self.bad_chunks = 0

    def schema(self, buf: Any, pos: int) -> None:
        (sid,) = _U16.unpack_from(buf, pos)
        name, pos = _str(buf, pos + 2)
        enc, pos = _str(buf, pos)
        (n,) = _U32.unpack_from(buf, pos)
        self.schemas[sid] = (name, enc, bytes(buf[pos + 4 : pos + 4 + n]))

    def channel(self, buf: Any, pos: int) -> None:
        cid, sid = struct.unpack_from("<HH", buf, pos)
        topic, pos = _str(buf, pos + 4)
        enc, pos = _str(buf, pos)
        if cid in self.channels:
            return
        name, senc, data = self.schemas.get(sid, ("", "", b""))
        s = Stream(topic, name, enc, senc, data)
        if self.keep is None or topic in self.keep:
            s.payloads = []
        self.channels[cid] = s

    def statistics(self, buf: Any, pos: int) -> None:
        (n,) = _U32.unpack_from(buf, pos + 42)
        p = pos + 46
        counts: dict[int, int] = {}
        for _ in range(n // 10):
            cid, c = struct.unpack_from("<HQ", buf, p)
            counts[cid] = c
            p += 10
        self.stats = counts


def _scan_records(
    st: _McapState, buf: Any, pos: int, end: int, *, top: bool, path: str
) -> tuple[bool, bool]:
    """Walk records in ``buf[pos:end]``; return (footer seen, truncated)."""
    channels = st.channels
    u64 = _U64.unpack_from
    msg = _MSG.unpack_from
    while pos < end:
        if pos + 9 > end:
            return False, True
        op = buf[pos]
        if op == 0:
            # opcode 0x00 is reserved: not a record but damage (a file's zeroed or sparse
            # tail would otherwise be walked nine bytes at a time, 10 GB for hours)
            return False, True
        (ln,) = u64(buf, pos + 1)
        body = pos + 9
        nxt = body + ln
        if nxt > end:
            return False, True
        if op == _OP_MESSAGE:
            cid, _seq, lt = msg(buf, body)
            ch = channels.get(cid)
            if ch is None:
                st.orphans += 1
            else:
                ch.count += 1
                ch.times.append(lt)
                if ch.payloads is not None:
                    ch.payloads.append(buf[body + 22 : nxt])
                elif ch.first is None and st.keep_first:
                    ch.first = bytes(buf[body + 22 : nxt])
        elif op == _OP_CHUNK:
            index = None
            if top:  # the message indexes that follow the chunk
                index, after = _message_indexes(buf, nxt, end)
            _chunk(st, buf, body, nxt, path, index)
            if index is not None:
                nxt = after
        elif op == _OP_SCHEMA:
            st.schema(buf, body)
        elif op == _OP_CHANNEL:
            st.channel(buf, body)
        elif op == _OP_STATISTICS and top:
            st.statistics(buf, body)
        elif op == _OP_FOOTER and top:
            st.footer_end = nxt
            return True, False
        pos = nxt
    return False, False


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


def _walk_gap(st: _McapState, buf: Any, pos: int, end: int) -> bool:
    """Walk the records of a stretch of a chunk between indexed messages: schema and channel
    records are taken; False when a record does not fit or is a message (the index missed it)."""
    while pos < end:
        if pos + 9 > end:
            return False
        op = buf[pos]
        nxt = pos + 9 + _U64.unpack_from(buf, pos + 1)[0]
        if nxt > end or op in (_OP_MESSAGE, _OP_CHUNK):
            return False
        if op == _OP_SCHEMA:
            st.schema(buf, pos + 9)
        elif op == _OP_CHANNEL:
            st.channel(buf, pos + 9)
        pos = nxt
    return True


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
    if (rec_cid != cid_of).any() or any(c not in st.channels for c in chans):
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


def _chunk(
    st: _McapState,
    buf: Any,
    pos: int,
    end: int,
    path: str,
    index: dict[int, list[np.ndarray]] | None = None,
) -> None:
    st.chunks += 1
    usize = _U64.unpack_from(buf, pos + 16)[0]
    comp, p = _str(buf, pos + 28)
    (rlen,) = _U64.unpack_from(buf, p)
    raw = buf[p + 8 : min(p + 8 + rlen, end)]
    try:
        if comp == "":
            data = raw
        elif comp == "zstd":
            import zstandard

            data = zstandard.ZstdDecompressor().decompress(raw, max_output_size=usize)
        elif comp == "lz4":
            import lz4.frame

            data = lz4.frame.decompress(raw)
        else:
            raise Unsupported(f"chunk compression {comp!r} is not supported")
    except Unsupported as err:
        st.bad_chunks += 1
        st.warnings.append(Warning_("unreadable-chunk", f"{path}: {err}"))
        return
    except Exception as err:  # corrupt compressed data
        st.bad_chunks += 1
        st.warnings.append(
            Warning_("corrupt-chunk", f"{path}: a {comp} chunk could not be decompressed ({err})")
        )
        return
    (crc,) = _U32.unpack_from(buf, pos + 24)
    if len(data) != usize or (crc and zlib.crc32(data) != crc):
        # what the mcap library refuses: a chunk whose records are not the ones written
        st.bad_chunks += 1
        what = (
            f"{len(data)} bytes where the chunk says {usize}"
            if len(data) != usize
            else "its CRC does not match its records"
        )
        st.warnings.append(
            Warning_("corrupt-chunk", f"{path}: a chunk was left out: {what} (damaged data)")
        )
        return
    if index and decoding.BULK and _chunk_bulk(st, data, index):
        return
    _footer, trunc = _scan_records(st, data, 0, len(data), top=False, path=path)
    if trunc:
        st.warnings.append(Warning_("corrupt-chunk", f"{path}: a chunk ends inside a record"))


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
    _summary_channels(st, data, path)
    try:
        footer, trunc = _scan_records(st, data, 8, len(data), top=True, path=path)
    except (struct.error, Malformed, IndexError) as err:
        raise ReaderError(f"{path}: corrupt MCAP record ({err})") from err
    finish_streams(st.channels.values())
    warns = list(st.warnings)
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


def _summary_span(data: Any) -> tuple[int, int] | None:
    """``(start, end)`` of the summary section when the file ends in an intact footer."""
    end = len(data)
    if end < 8 + 8 + 37 or data[end - 8 :] != MCAP_MAGIC or data[end - 37] != _OP_FOOTER:
        return None
    sstart = _U64.unpack_from(data, end - 28)[0]
    if sstart == 0 or sstart >= end - 37:
        return None
    return int(sstart), end - 37


def _summary_channels(st: _McapState, data: Any, path: str) -> None:
    """Register the schemas and channels of the summary section (when the file has an intact
    footer) before the data section is walked: a damaged chunk that held a channel's record
    then loses its own messages only, not every later message of that channel."""
    span = _summary_span(data)
    if span is None:
        return
    pre = _McapState(st.keep, st.keep_first)
    try:
        _scan_records(pre, data, *span, top=True, path=path)
    except (struct.error, Malformed, IndexError):
        return  # a damaged summary: the data section's own records are used
    st.schemas.update(pre.schemas)
    st.channels.update(pre.channels)


def mcap_summary(path: str, data: bytes | None = None) -> Scan | None:
    """Channels and statistics from the summary section, or None when it has no channels."""
    if data is None:
        data = _load_bytes(path)
    span = _summary_span(data)
    if span is None:
        return None
    st = _McapState(set(), False)
    try:
        _scan_records(st, data, *span, top=True, path=path)
    except (struct.error, Malformed, IndexError):
        return None
    if not st.channels or st.stats is None:
        return None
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
    data = _load_bytes(path)

    def catalog() -> Scan:
        return mcap_catalog(path, data)

    def load(need: set[str]) -> Scan:
        return scan_mcap(path, need, data=data)

    return build_recording(path, "mcap", roles, opts, catalog, load)


def list_signals(path: str, opts: ReadOptions) -> list[SignalSummary]:
    """Every numeric signal of an MCAP file, with count, first/last time and median interval."""
    path = os.fspath(path)
    header = (opts.time_source or "log") == "header"
    scan = scan_mcap(path, None if header else set(), keep_first=True)
    for s in scan.streams:
        if s.first is None and s.payloads:
            s.first = bytes(s.payloads[0])
    return build_summaries(path, opts, scan)
