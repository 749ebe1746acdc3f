"""ROS 1 bag reader (``#ROSBAG V2.0``).

What parses what:

* **An intact, indexed bag -- its container through ``rosbags.rosbag1``.**  The library's
  ``Reader.open`` parses the bag header, the connection records (topic, type normalised to
  ``pkg/msg/Type``, message definition), the chunk-info records (the per-connection counts
  that the read is checked against) and the chunk headers (position, size, compression), by
  offset in the file.  Its one override, :meth:`_Index.read_index_data`, keeps each Index Data
  record as raw bytes for numpy instead of one ``IndexData`` tuple per message.  relayid then
  reads each chunk by offset, decompresses it and locates its messages in bulk from those
  index rows, checked against the records (:meth:`_Bag1.chunk_bulk`); a chunk whose index
  disagrees is walked record by record (:meth:`_Bag1.records`).
* **Why the messages are not read through the library:** its ``Reader.messages`` yields one
  tuple per message after parsing each record header into a dict, and ``Reader.open`` builds
  one ``IndexData`` per message.  Measured on the benchmark's bag (400,000 messages, 200,000
  per topic, lz4 chunks): ``Reader.open`` 2.27 s and ``messages()`` 4.52 s, where the whole
  relayid read took 0.29 s and rosbags' read with ``deserialize_ros1`` 5.80 s -- through the
  library the >= 5x floor (issue 15) could not be kept (open alone: 2.5x at best).
  ``Reader.open`` with the override above costs a few ms.
* **A damaged bag -- by hand.**  The library refuses a bag that is not indexed (a recording
  that was interrupted), cut short or whose index is damaged (``rosbags.rosbag1.ReaderError``
  and the errors of its parsers); then the records are walked here from the start (uncompressed,
  ``lz4`` and ``bz2`` chunks), so that the messages before the damage are read, with a
  ``truncated-file`` warning.  A bag without chunks (no messages) takes this path too (the
  library then reads no connection).

Decoding (bulk, from the message definitions) is shared with the other containers of
:mod:`relayid.io.ros`.
"""

from __future__ import annotations

import os
import struct
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..._store import is_url, open_input
from ...errors import ReaderError
from ...records import Recording, Warning_
from .._base import ROSBAG1_MAGIC, ReadOptions, SignalSummary, read_bytes
from .._inflate import InflateError, inflate
from . import decoding
from .decoding import MAX_GAPS, distinct, rows, u32_at
from .streams import (
    Scan,
    Stream,
    build_recording,
    build_summaries,
    fill_firsts,
    finish_streams,
)

__all__ = ["sniff", "read", "list_signals", "scan_rosbag1", "ROSBAG1_MAGIC"]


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


def _bag1_bytes(path: str) -> bytes:
    data: bytes = read_bytes(path)  # an mmap, used as bytes
    if data[:13] != ROSBAG1_MAGIC:
        if data[:10] == b"#ROSBAG V1":
            raise ReaderError(f"{path}: ROS bag format 1.x is not supported (only V2.0)")
        raise ReaderError(f"{path}: not a ROS 1 bag (no '#ROSBAG V2.0' at the start)")
    return data


def _index_pos(data: bytes, path: str) -> int:
    try:
        (hlen,) = _U32.unpack_from(data, 13)
        hdr = _fields(data, 17, 17 + hlen)
        if hdr.get("op", b"\xff")[0] != _OP_BAGHDR:
            raise ReaderError(f"{path}: the ROS bag header record is missing")
        return int(struct.unpack("<Q", hdr["index_pos"])[0])
    except (struct.error, KeyError, IndexError, _Cut) as err:
        raise ReaderError(f"{path}: the ROS bag header is damaged or cut short") from err


class _Clamped:
    """A binary file of ``size`` bytes whose ``read(n)`` asks for at most the bytes left: a
    length of 4 GiB stated in a small file would otherwise be allocated whole by ``read``
    before the library checks how many bytes it got."""

    def __init__(self, f: Any, size: int) -> None:
        self._f, self._size = f, size

    def read(self, n: int | None = -1) -> bytes:
        if n is None or n < 0:
            return bytes(self._f.read())
        return bytes(self._f.read(min(n, max(0, self._size - self._f.tell()))))

    def __getattr__(self, name: str) -> Any:
        return getattr(self._f, name)


class _ClampedPath:
    """What ``rosbags``' reader opens (``self.path.open('rb')``): the file, reads clamped."""

    def __init__(self, path: Any, size: int) -> None:
        self._path, self._size = path, size

    def open(self, mode: str = "rb") -> _Clamped:
        return _Clamped(self._path.open(mode), self._size)

    def __str__(self) -> str:
        return str(self._path)


def _open_indexed(path: str) -> Any:
    """``rosbags.rosbag1``'s reader opened on ``path`` (header, connections, chunk infos, chunk
    headers), its Index Data records read by the library but kept as the file span after
    their chunk (``spans[chunk_pos] = (start, end)``); None when the library refuses the bag
    (not indexed, cut short, damaged index, no chunks ...) or a chunk's stated size runs
    past the file's end.  Every read of the library asks for at most the bytes left
    in the file (:class:`_Clamped`), so no stated length is allocated before it is checked."""
    from rosbags.rosbag1 import Reader
    from rosbags.rosbag1.reader import Header, RecordType, read_bytes, read_uint32

    if is_url(path):  # (the library opens a local path; the bytes in memory are walked by hand)
        return None
    size = os.stat(path).st_size

    class _Index(Reader):
        spans: dict[int, tuple[int, int]]

        def open(self) -> None:
            real = self.path
            self.path = _ClampedPath(real, size)  # type: ignore[assignment]
            try:
                super().open()
            finally:
                self.path = real

        def read_index_data(self, pos: int, indexes: Any) -> None:
            """One Index Data record, parsed and checked by the library (its header, its
            data's length); its file span kept instead of one tuple per message."""
            assert self.bio is not None
            start = self.bio.tell()
            Header.read(self.bio, RecordType.IDXDATA)
            read_bytes(self.bio, read_uint32(self.bio))
            a, _b = self.spans.get(pos, (start, start))
            self.spans[pos] = (a, self.bio.tell())

    try:
        r = _Index(path)
        r.spans = {}
        r.open()
    except Exception:  # noqa: BLE001 - rosbags' ReaderError, and its parsers' errors
        return None
    if (
        not r.chunk_infos
        or r.bio is None
        or any(c.datapos + c.datasize > size for c in r.chunks.values())
    ):
        r.close()
        return None
    return r


def _scan_indexed(
    path: str, data: Any, keep: set[str] | None, keep_first: bool, index_only: bool
) -> Scan | None:
    """The pass of :func:`scan_rosbag1` over a bag the library opens (see the module
    docstring; ``data`` its bytes); None when it does not."""
    r = _open_indexed(path)
    if r is None:
        return None
    bag = _Bag1(path, keep, keep_first)
    try:
        for c in r.connections:
            s = Stream(c.topic, c.msgtype, "ros1", "ros1msg", c.msgdef.data.encode("utf-8"))
            if keep is None or c.topic in keep:
                s.payloads = []
            bag.conns.setdefault(c.id, s)
        for info in r.chunk_infos:
            for cid, n in info.connection_counts.items():
                bag.expected[cid] = bag.expected.get(cid, 0) + n
        if not index_only:
            names = {id(v): k for k, v in _decompressors().items()}
            for info in sorted(r.chunk_infos, key=lambda i: i.pos):
                ch = r.chunks[info.pos]
                end = r.spans.get(info.pos, (0, ch.datapos + ch.datasize))[1]
                r.bio.seek(ch.datapos)
                buf = r.bio.read(end - ch.datapos)  # the chunk's data and its index records
                index, _after = bag.index_data(buf, ch.datasize, len(buf))
                comp = names.get(id(ch.decompressor), "none").encode()
                # the uncompressed size the chunk's header states: inflated to exactly that
                declared = _record_header(data, info.pos).get("size", b"")
                bag.chunk({"compression": comp, "size": declared}, buf, 0, ch.datasize, index)
    except (struct.error, KeyError, IndexError, _Cut) as err:  # as in the hand walk
        why = str(err) or "a record's header runs past its end"
        raise ReaderError(f"{path}: corrupt ROS bag record ({why})") from err
    finally:
        r.close()
    finish_streams(bag.conns.values())
    expected = bag.expected_counts(index_only)
    return Scan(
        list(bag.conns.values()), expected, list(bag.warnings), False, {"chunks": bag.chunks}
    )


def _record_header(data: Any, pos: int) -> dict[str, bytes]:
    """The header fields of the record at ``data[pos]`` ({} when they do not fit the file)."""
    try:
        (hlen,) = _U32.unpack_from(data, pos)
        return _fields(data, pos + 4, min(pos + 4 + hlen, len(data)))
    except (struct.error, _Cut):
        return {}


def _decompressors() -> dict[str, Any]:
    from rosbags.rosbag1.reader import decompressors

    return dict(decompressors)


def _check_index(path: str, data: Any, index_pos: int) -> None:
    """The index section's chunk info counts bounded by the file (:meth:`_Bag1.chunkinfo`: a
    one-line :class:`ReaderError`) before the library or the hand walk reads it; a record that
    is merely damaged or cut is left to them."""
    if 0 < index_pos <= len(data):
        try:
            _Bag1(path, set(), False).records(data, index_pos, len(data), top=True)
        except (struct.error, KeyError, IndexError, _Cut):
            pass


def scan_rosbag1(
    path: str,
    keep: set[str] | None,
    *,
    keep_first: bool = False,
    index_only: bool = False,
    data: Any = None,
) -> Scan:
    """One pass over a ROS 1 bag: connections, log times, payloads of the ``keep`` topics and
    the per-connection counts of the index.  ``data``: its bytes, if already read (a bag on a
    store is read once, into memory, bounded by :data:`relayid._store.MAX_WHOLE`, and walked
    by hand: the library opens local paths)."""
    if data is None:
        data = _bag1_bytes(path)
    size = len(data)
    index_pos = _index_pos(data, path)
    _check_index(path, data, index_pos)
    scan = _scan_indexed(path, data, keep, keep_first, index_only)
    if scan is not None:
        return scan
    bag = _Bag1(path, keep, keep_first)
    indexed = 0 < index_pos <= size
    try:
        if indexed:  # connections and chunk infos first, so that every message finds its topic
            cut_index = bag.records(data, index_pos, size, top=True)
            if cut_index:
                indexed = False
        if index_only and indexed:
            cut = False
        else:
            start = 13 + 4 + _U32.unpack_from(data, 13)[0]
            start += 4 + _U32.unpack_from(data, start)[0]  # the padded bag header data
            cut = bag.records(data, start, index_pos if indexed else size, top=False)
    except (struct.error, KeyError, IndexError, _Cut) as err:
        why = str(err) or "a record's header runs past its end"
        raise ReaderError(f"{path}: corrupt ROS bag record ({why})") from err
    finish_streams(bag.conns.values())
    warns = list(bag.warnings)
    truncated = cut or not indexed
    if truncated:
        n = sum(s.count for s in bag.conns.values())
        why = (
            "cut short"
            if index_pos > size or cut
            else "not indexed (the recording was interrupted?)"
        )
        warns.insert(
            0,
            Warning_(
                "truncated-file",
                f"{path}: the bag is {why}; read the {n} messages before the damage",
            ),
        )
    expected = bag.expected_counts(index_only) if indexed else None
    return Scan(list(bag.conns.values()), expected, warns, truncated, {"chunks": bag.chunks})


def sniff(path: str) -> bool:
    """True when ``path`` is a file starting with ``#ROSBAG V2.0``."""
    try:
        if not is_url(path) and not os.path.isfile(path):
            return False
        with open_input(path) as f:
            return bool(f.read(13) == ROSBAG1_MAGIC)
    except OSError:
        return False


def read(path: str, roles: Mapping[str, str | None], opts: ReadOptions) -> Recording:
    """Read the ``u``/``y``/``sp`` signals of a ROS 1 bag.

    Raises
    ------
    ReaderError, TruncatedFileError, SignalNotFoundError
    """
    path = os.fspath(path)
    data = _bag1_bytes(path) if is_url(path) else None  # (a store's object: read once)

    def catalog() -> Scan:
        scan = scan_rosbag1(path, set(), index_only=True, data=data)
        if scan.truncated:  # no usable index: scan the data for the connections
            scan = scan_rosbag1(path, set(), keep_first=True, data=data)
        return scan

    def load(need: set[str]) -> Scan:
        return scan_rosbag1(path, need, data=data)

    return build_recording(path, "rosbag1", roles, opts, catalog, load)


def list_signals(path: str, opts: ReadOptions) -> list[SignalSummary]:
    """Every numeric signal of a ROS 1 bag, with count, first/last time and median interval."""
    path = os.fspath(path)
    header = (opts.time_source or "log") == "header"
    scan = scan_rosbag1(path, None if header else set(), keep_first=True)
    fill_firsts(scan)
    return build_summaries(path, opts, scan)
