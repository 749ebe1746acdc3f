"""The records of a ROS 1 bag, walked by hand: record headers, connection and chunk-info
records, chunks (decompressed, their messages located in bulk from the Index Data rows and
checked against the records, or walked record by record), the message record headers."""

from __future__ import annotations

import struct
from typing import Any

import numpy as np

from ....errors import ReaderError
from ....records import Warning_
from ..._inflate import InflateError, inflate
from .. import decoding
from ..decoding import MAX_GAPS, distinct, rows, u32_at
from ..streams import Stream

_U32 = struct.Struct("<I")
_OP_MSG, _OP_BAGHDR, _OP_INDEX, _OP_CHUNK, _OP_CHUNKINFO, _OP_CONN = 2, 3, 4, 5, 6, 7
#: bytes of Index Data a message of an indexed bag has in the file (uint32 sec, nsec, offset):
#: no count of an index can exceed the file's size over it
_INDEX_ENTRY = 12


class _Cut(Exception):
    """A record runs past the end of the data."""


def _fields(buf: Any, pos: int, end: int) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    u32 = _U32.unpack_from
    while pos + 4 <= end:
        (n,) = u32(buf, pos)
        pos += 4
        if pos + n > end:
            raise _Cut
        f = bytes(buf[pos : pos + n])
        pos += n
        k, sep, v = f.partition(b"=")
        if sep:
            out[k.decode("ascii", "replace")] = v
    return out


def _ros2_name(msgtype: str) -> str:
    """``pkg/Type`` -> ``pkg/msg/Type`` (rosbags' type names)."""
    parts = msgtype.split("/")
    return f"{parts[0]}/msg/{parts[-1]}" if len(parts) == 2 else msgtype


class _Bag1:
    def __init__(self, path: str, keep: set[str] | None, keep_first: bool) -> None:
        self.path = path
        self.keep = keep
        self.keep_first = keep_first
        self.conns: dict[int, Stream] = {}
        self.expected: dict[int, int] = {}
        self.warnings: list[Warning_] = []
        self.orphans = 0
        self.chunks = 0
        self.expected_total = 0

    def conn(self, hdr: dict[str, bytes], data: Any) -> None:
        cid = _U32.unpack_from(hdr["conn"])[0]
        if cid in self.conns:
            return
        ch = _fields(data, 0, len(data))
        topic = (ch.get("topic") or hdr.get("topic") or b"").decode("utf-8", "replace")
        mtype = _ros2_name(ch.get("type", b"").decode("utf-8", "replace"))
        msgdef = ch.get("message_definition", b"")
        s = Stream(topic, mtype, "ros1", "ros1msg", msgdef)
        if self.keep is None or topic in self.keep:
            s.payloads = []
        self.conns[cid] = s

    def records(self, buf: Any, pos: int, end: int, *, top: bool, inside: bool = False) -> bool:
        """Walk records of ``buf[pos:end]`` (``inside``: the records of a chunk); True when cut
        short."""
        u32 = _U32.unpack_from
        conns = self.conns
        while pos < end:
            if pos + 4 > end:
                return True
            (hlen,) = u32(buf, pos)
            hs = pos + 4
            he = hs + hlen
            if he + 4 > end:
                return True
            (dlen,) = u32(buf, he)
            ds = he + 4
            de = ds + dlen
            try:
                hdr = _fields(buf, hs, he)
            except _Cut:
                return True
            op = hdr.get("op", b"\xff")[0]
            if de > end:
                self.cut_record(op, hdr, buf, ds, end)
                return True
            if op == _OP_MSG:
                cid = u32(hdr["conn"])[0]
                s = conns.get(cid)
                if s is None:
                    self.orphans += 1
                else:
                    sec, nsec = struct.unpack("<II", hdr["time"])
                    s.count += 1
                    s.times.append(sec * 1_000_000_000 + nsec)
                    if s.payloads is not None:
                        s.payloads.append(buf[ds:de])
                    elif s.first is None and self.keep_first:
                        s.first = bytes(buf[ds:de])
            elif op == _OP_CHUNK:
                de = self.chunk_record(hdr, buf, ds, de, end, inside)
            elif op == _OP_CONN:
                self.conn(hdr, buf[ds:de])
            elif op == _OP_CHUNKINFO and top:
                self.chunkinfo(hdr, buf, ds, de)
            pos = de
        return False

    def cut_record(self, op: int, hdr: dict[str, bytes], buf: Any, ds: int, end: int) -> None:
        """A record whose data runs past ``end``: the complete records of an uncompressed
        chunk are read."""
        if op == _OP_CHUNK and hdr.get("compression") == b"none":
            self.chunks += 1
            self.records(buf, ds, end, top=False, inside=True)

    def chunk_record(
        self, hdr: dict[str, bytes], buf: Any, ds: int, de: int, end: int, inside: bool
    ) -> int:
        """Read a chunk record at ``buf[ds:de]`` and, at the top level, the Index Data records
        that follow it; the position after them."""
        if inside:
            self.chunk(hdr, buf, ds, de, None)
            return de
        index, after = self.index_data(buf, de, end)
        self.chunk(hdr, buf, ds, de, index)
        return after

    def index_data(self, buf: Any, pos: int, end: int) -> tuple[dict[int, list[Any]], int]:
        """The Index Data records at ``buf[pos:end]`` (version 1; they follow their chunk):
        connection id -> (sec, nsec, offset) uint32 rows, and the position after the last one."""
        out: dict[int, list[Any]] = {}
        u32 = _U32.unpack_from
        while pos + 4 <= end:
            (hlen,) = u32(buf, pos)
            he = pos + 4 + hlen
            if he + 4 > end:
                break
            ds = he + 4
            de = ds + u32(buf, he)[0]
            if de > end:
                break
            try:
                hdr = _fields(buf, pos + 4, he)
                if hdr.get("op", b"\xff")[:1] != bytes([_OP_INDEX]):
                    break
                ver, cid, count = (u32(hdr[k])[0] for k in ("ver", "conn", "count"))
            except (_Cut, KeyError, struct.error):
                break
            if ver == 1 and 12 * count <= de - ds:
                rows = np.frombuffer(buf, dtype="<u4", count=3 * count, offset=ds)
                out.setdefault(cid, []).append(rows.reshape(count, 3))
            pos = de
        return out, pos

    def gap(self, buf: Any, pos: int, end: int) -> bool:
        """Walk a stretch of a chunk between indexed messages: connection records are taken;
        False when a record does not fit or is a message (the index missed it)."""
        u32 = _U32.unpack_from
        try:
            while pos < end:
                if pos + 4 > end:
                    return False
                he = pos + 4 + u32(buf, pos)[0]
                if he + 4 > end:
                    return False
                de = he + 4 + u32(buf, he)[0]
                if de > end:
                    return False
                hdr = _fields(buf, pos + 4, he)
                op = hdr.get("op", b"\xff")[0]
                if op in (_OP_MSG, _OP_CHUNK):
                    return False
                if op == _OP_CONN:
                    self.conn(hdr, buf[he + 4 : de])
                pos = de
        except (_Cut, KeyError, IndexError, struct.error):
            return False
        return True

    def chunk_bulk(self, data: Any, index: dict[int, list[Any]]) -> bool:
        """The messages of one decompressed chunk located from its Index Data records, without a
        Python step per message.  False (nothing recorded) unless the index accounts for every
        message of the chunk, so that the result is the one of walking the records one by one.

        Layout: a record is header length (uint32), header fields (each a uint32 length and
        ``name=value``), data length (uint32), data; the index offsets point at the header
        length.  A message record's header holds ``op`` (1 byte, 0x02), ``conn`` (uint32) and
        ``time`` (uint32 sec, uint32 nsec).  The records of one header length are checked to
        share every header byte with the first one except the ``conn`` and ``time`` values;
        ``conn`` must equal the index's connection, records lie inside the chunk and do not
        overlap, and the stretches between them may only hold connection records.  Times are
        the headers' ``time`` values."""
        arr = np.frombuffer(data, dtype=np.uint8)
        n = arr.size
        located = _index_offsets(index)
        if located is None:
            return False
        off, cid_of = located
        if int(off[-1]) + 8 > n:
            return False
        hlen = u32_at(arr, off)
        # records do not overlap: their headers fit the chunk together, which bounds what
        # _message_headers gathers (one row of hlen bytes a record) by the chunk's size
        if int(hlen.max()) > n or int(hlen.sum()) + 8 * off.size > n:
            return False
        headers = _message_headers(arr, off, hlen)
        if headers is None:
            return False
        rec_conn, times = headers
        ds = off + 8 + hlen
        dlen = u32_at(arr, ds - 4)
        ends = ds + dlen
        if int(ends[-1]) > n or (ends[:-1] > off[1:]).any():
            return False
        if not self.gaps(data, n, off, ends):
            return False
        conns = distinct(cid_of)
        if (rec_conn != cid_of).any() or any(c not in self.conns for c in conns):
            return False
        for c in conns:
            sel = np.flatnonzero(cid_of == c)
            s = self.conns[c]
            ps, pl = ds[sel], dlen[sel]
            if s.payloads is None and s.first is None and self.keep_first:
                s.first = arr[ps[0] : ps[0] + pl[0]].tobytes()
            s.add_block(times[sel], data, ps, pl)
        return True

    def gaps(self, data: Any, n: int, off: np.ndarray, ends: np.ndarray) -> bool:
        """The stretches of a chunk (``n`` bytes) before, between and after the records at
        ``off:ends`` (sorted, not overlapping) hold only connection records (at most
        ``MAX_GAPS`` between)."""
        gaps = np.flatnonzero(ends[:-1] < off[1:])
        if gaps.size > MAX_GAPS:
            return False
        stretches = [(0, int(off[0]))] + [(int(ends[g]), int(off[g + 1])) for g in gaps]
        stretches.append((int(ends[-1]), n))
        return all(self.gap(data, a, b) for a, b in stretches if a < b)

    def chunk(
        self,
        hdr: dict[str, bytes],
        buf: Any,
        ds: int,
        de: int,
        index: dict[int, list[Any]] | None = None,
    ) -> None:
        self.chunks += 1
        comp = hdr.get("compression", b"none").decode("ascii", "replace")
        raw = buf[ds:de]
        size = hdr.get("size")  # the uncompressed size (the hand walk has the chunk header)
        declared = _U32.unpack(size)[0] if isinstance(size, bytes) and len(size) == 4 else None
        if comp == "none":
            data = raw
        elif comp in ("bz2", "lz4"):
            try:  # bounded: a ratio and size limit, and the size the header states
                data = inflate(comp, raw, declared)
            except (InflateError, ImportError) as err:
                why = f"needs {err.name}" if isinstance(err, ImportError) else str(err)
                self.warnings.append(
                    Warning_("corrupt-chunk", f"{self.path}: a {comp} chunk {why}")
                )
                return
        else:
            self.warnings.append(
                Warning_("unreadable-chunk", f"{self.path}: chunk compression {comp!r}")
            )
            return
        if index and decoding.BULK and self.chunk_bulk(data, index):
            return
        if self.records(data, 0, len(data), top=False, inside=True):
            self.warnings.append(Warning_("corrupt-chunk", f"{self.path}: a chunk is cut short"))

    def expected_counts(self, index_only: bool) -> dict[str, int]:
        """Topic -> message count of the chunk infos (``index_only``: also as the streams'
        counts, no message having been read)."""
        expected: dict[str, int] = {}
        for cid, n in self.expected.items():
            topic = self.conns[cid].topic if cid in self.conns else f"<connection {cid}>"
            expected[topic] = expected.get(topic, 0) + n
        if index_only:
            for cid, s in self.conns.items():
                s.count = self.expected.get(cid, 0)
        return expected

    def chunkinfo(self, hdr: dict[str, bytes], buf: Any, ds: int, de: int) -> None:
        """The per-connection message counts of a Chunk Info record at ``buf[ds:de]`` (``buf``
        the whole file), each bounded before it is used: the ``count`` of (connection id,
        message count) pairs must fill the record's data exactly, and no count, nor their sum
        over the bag, may exceed the Index Data entries the file has room for (12 bytes a
        message).  A damaged or hostile index is one line (:class:`ReaderError`)."""
        stated = hdr.get("count")
        if isinstance(stated, bytes) and len(stated) == 4:
            (pairs,) = _U32.unpack(stated)
            if 8 * pairs != de - ds:
                raise ReaderError(
                    f"{self.path}: damaged ROS bag index: a chunk info record states {pairs}"
                    f" connections in {de - ds} bytes (8 bytes a connection)"
                )
        most = len(buf) // _INDEX_ENTRY
        for p in range(ds, de - 7, 8):
            cid, n = struct.unpack_from("<II", buf, p)
            self.expected_total += n
            if self.expected_total > most:
                raise ReaderError(
                    f"{self.path}: damaged ROS bag index: its chunk info records state"
                    f" {self.expected_total if n <= most else n} messages (connection {cid}:"
                    f" {n}), more than a bag of {len(buf)} bytes can hold"
                    f" ({_INDEX_ENTRY} bytes of index a message)"
                )
            self.expected[cid] = self.expected.get(cid, 0) + n


def _index_offsets(index: dict[int, list[Any]]) -> tuple[np.ndarray, np.ndarray] | None:
    """The record offsets of a chunk's Index Data rows, sorted, and the connection of each;
    None when the index is empty."""
    cids, offs = [], []
    for cid, parts in index.items():
        ent = parts[0] if len(parts) == 1 else np.concatenate(parts)
        if ent.size:
            cids.append(np.full(ent.shape[0], cid, dtype=np.int64))
            offs.append(ent[:, 2].astype(np.int64))
    if not offs:
        return None
    off = np.concatenate(offs)
    cid_of = np.concatenate(cids)
    order = np.argsort(off, kind="stable")
    return off[order], cid_of[order]


def _message_headers(
    arr: np.ndarray, off: np.ndarray, hlen: np.ndarray
) -> tuple[np.ndarray, np.ndarray] | None:
    """The ``conn`` and ``time`` (ns) values of the message record headers at ``off`` (of
    lengths ``hlen``), in bulk per header length; None unless the records of one length share
    every other header byte with the first one, which is a message header (at most 8 header
    lengths)."""
    n = arr.size
    rec_conn = np.zeros(off.size, dtype=np.int64)
    times = np.zeros(off.size, dtype=np.int64)
    lengths = distinct(hlen)
    if len(lengths) > 8:
        return None
    for h in lengths:
        sel = np.flatnonzero(hlen == h)
        if int(off[sel].max()) + 8 + h > n:
            return None
        head = rows(arr, off[sel] + 4, h)
        spans = _header_spans(head[0].tobytes())
        if spans is None:
            return None
        (cp, tp) = spans
        const = np.ones(h, dtype=bool)
        const[cp : cp + 4] = False
        const[tp : tp + 8] = False
        if not (head[:, const] == head[0, const]).all():
            return None
        rec_conn[sel] = np.ascontiguousarray(head[:, cp : cp + 4]).view("<u4").reshape(-1)
        st = np.ascontiguousarray(head[:, tp : tp + 8]).view("<u4").reshape(-1, 2)
        times[sel] = st[:, 0].astype(np.int64) * 1_000_000_000 + st[:, 1]
    return rec_conn, times


def _header_spans(head: bytes) -> tuple[int, int] | None:
    """Positions of the ``conn`` and ``time`` values in a message record header, or None when
    it is not one (``op`` 0x02, a 4-byte ``conn``, an 8-byte ``time``, no repeated field)."""
    spans: dict[bytes, tuple[int, int]] = {}
    pos = 0
    while pos + 4 <= len(head):
        (n,) = _U32.unpack_from(head, pos)
        pos += 4
        if pos + n > len(head):
            return None
        name, sep, _v = head[pos : pos + n].partition(b"=")
        if sep:
            if name in spans:
                return None
            spans[name] = (pos + len(name) + 1, n - len(name) - 1)
        pos += n
    if pos != len(head):
        return None
    op, conn, time = spans.get(b"op"), spans.get(b"conn"), spans.get(b"time")
    if op is None or op[1] != 1 or head[op[0]] != _OP_MSG:
        return None
    if conn is None or conn[1] != 4 or time is None or time[1] != 8:
        return None
    return conn[0], time[0]


def _record_header(data: Any, pos: int) -> dict[str, bytes]:
    """The header fields of the record at ``data[pos]`` ({} when they do not fit the file)."""
    try:
        (hlen,) = _U32.unpack_from(data, pos)
        return _fields(data, pos + 4, min(pos + 4 + hlen, len(data)))
    except (struct.error, _Cut):
        return {}
