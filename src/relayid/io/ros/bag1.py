"""ROS bag readers: ROS 1 ``.bag`` files and ROS 2 bags (directories or single storage files).

The registry maps both ``"ros2bag"`` and ``"rosbag1"`` to this module.

* ROS 1 (``#ROSBAG V2.0``): the records are parsed here (uncompressed, ``lz4`` and ``bz2``
  chunks), so that a truncated or unindexed bag still yields the messages before the damage; the
  expected counts come from the chunk-info records of the index.  Message definitions come from
  the connection records (custom types included).  The messages of a chunk are located in bulk
  from the Index Data records that follow it, checked against the records
  (:meth:`_Bag1.chunk_bulk`); a chunk whose index disagrees is walked record by record.
* ROS 2: a directory with ``metadata.yaml`` (split files, ``sqlite3`` and ``mcap`` storage,
  zstd file or message compression), or a single ``.db3``/``.mcap`` storage file.  The storage
  files are opened directly -- not through ``rosbags``' ``AnyReader``, which can yield 0 of the
  messages of a bag directory when its QoS matching disagrees with what rosbag2 wrote -- and the
  counts read are compared with ``metadata.yaml``.  Types without an embedded definition are
  taken from the standard ROS 2 definitions.  SQLite storage is read from the database pages
  with numpy (:func:`_sqlite_pages`), else with one ``group_concat`` query per range of message
  ids (:func:`_sqlite_bulk`), never a Python object per message.

Decoding (bulk, from the message definitions) is shared with :mod:`relayid.io.mcap`.
"""

from __future__ import annotations

import bz2
import os
import struct
import tempfile
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import ReaderError
from ..records import Recording, Warning_
from . import mcap as _mcap
from . import read_bytes
from .mcap import (
    _MAX_GAPS,
    MCAP_MAGIC,
    Scan,
    Stream,
    _distinct,
    _rows,
    _u32_at,
    build_recording,
    build_summaries,
    finish_streams,
    mcap_catalog,
    scan_mcap,
)

__all__ = [
    "sniff_ros2bag",
    "sniff_rosbag1",
    "read_ros2bag",
    "read_rosbag1",
    "list_signals_ros2bag",
    "list_signals_rosbag1",
    "sniff",
    "read",
    "list_signals",
]

ROSBAG1_MAGIC = b"#ROSBAG V2.0\n"
SQLITE_MAGIC = b"SQLite format 3\x00"

# ---------------------------------------------------------------------------------------------
# ROS 1
# ---------------------------------------------------------------------------------------------

_U32 = struct.Struct("<I")
_OP_MSG, _OP_BAGHDR, _OP_INDEX, _OP_CHUNK, _OP_CHUNKINFO, _OP_CONN = 2, 3, 4, 5, 6, 7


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
                if op == _OP_CHUNK and hdr.get("compression") == b"none":
                    self.chunks += 1
                    # the complete records of a cut chunk
                    self.records(buf, ds, end, top=False, inside=True)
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
                index = None
                if not inside:  # the index data records that follow the chunk
                    index, after = self.index_data(buf, de, end)
                self.chunk(hdr, buf, ds, de, index)
                if index is not None:
                    de = after
            elif op == _OP_CONN:
                self.conn(hdr, buf[ds:de])
            elif op == _OP_CHUNKINFO and top:
                self.chunkinfo(buf, ds, de)
            pos = de
        return False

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
        cids, offs = [], []
        for cid, parts in index.items():
            ent = parts[0] if len(parts) == 1 else np.concatenate(parts)
            if ent.size:
                cids.append(np.full(ent.shape[0], cid, dtype=np.int64))
                offs.append(ent[:, 2].astype(np.int64))
        if not offs:
            return False
        off = np.concatenate(offs)
        cid_of = np.concatenate(cids)
        order = np.argsort(off, kind="stable")
        off, cid_of = off[order], cid_of[order]
        if int(off[-1]) + 8 > n:
            return False
        hlen = _u32_at(arr, off)
        if int(hlen.max()) > n:
            return False
        rec_conn = np.zeros(off.size, dtype=np.int64)
        times = np.zeros(off.size, dtype=np.int64)
        lengths = _distinct(hlen)
        if len(lengths) > 8:
            return False
        for h in lengths:
            sel = np.flatnonzero(hlen == h)
            if int(off[sel].max()) + 8 + h > n:
                return False
            head = _rows(arr, off[sel] + 4, h)
            spans = _header_spans(head[0].tobytes())
            if spans is None:
                return False
            (cp, tp) = spans
            const = np.ones(h, dtype=bool)
            const[cp : cp + 4] = False
            const[tp : tp + 8] = False
            if not (head[:, const] == head[0, const]).all():
                return False
            rec_conn[sel] = np.ascontiguousarray(head[:, cp : cp + 4]).view("<u4").reshape(-1)
            st = np.ascontiguousarray(head[:, tp : tp + 8]).view("<u4").reshape(-1, 2)
            times[sel] = st[:, 0].astype(np.int64) * 1_000_000_000 + st[:, 1]
        ds = off + 8 + hlen
        dlen = _u32_at(arr, ds - 4)
        ends = ds + dlen
        if int(ends[-1]) > n or (ends[:-1] > off[1:]).any():
            return False
        gaps = np.flatnonzero(ends[:-1] < off[1:])
        if gaps.size > _MAX_GAPS:
            return False
        stretches = [(0, int(off[0]))] + [(int(ends[g]), int(off[g + 1])) for g in gaps]
        stretches.append((int(ends[-1]), n))
        if not all(self.gap(data, a, b) for a, b in stretches if a < b):
            return False
        conns = _distinct(cid_of)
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
        try:
            if comp == "none":
                data = raw
            elif comp == "bz2":
                data = bz2.decompress(raw)
            elif comp == "lz4":
                import lz4.frame

                data = lz4.frame.decompress(raw)
            else:
                self.warnings.append(
                    Warning_("unreadable-chunk", f"{self.path}: chunk compression {comp!r}")
                )
                return
        except Exception as err:
            self.warnings.append(
                Warning_(
                    "corrupt-chunk",
                    f"{self.path}: a {comp} chunk could not be decompressed ({err})",
                )
            )
            return
        if index and _mcap.BULK and self.chunk_bulk(data, index):
            return
        if self.records(data, 0, len(data), top=False, inside=True):
            self.warnings.append(Warning_("corrupt-chunk", f"{self.path}: a chunk is cut short"))

    def chunkinfo(self, buf: Any, ds: int, de: int) -> None:
        for p in range(ds, de - 7, 8):
            cid, n = struct.unpack_from("<II", buf, p)
            self.expected[cid] = self.expected.get(cid, 0) + n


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
    data = read_bytes(path)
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


def scan_rosbag1(
    path: str, keep: set[str] | None, *, keep_first: bool = False, index_only: bool = False
) -> Scan:
    """One pass over a ROS 1 bag: connections, log times, payloads of the ``keep`` topics and
    the per-connection counts of the index."""
    data = _bag1_bytes(path)
    size = len(data)
    index_pos = _index_pos(data, path)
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
    expected: dict[str, int] | None = None
    if indexed:
        expected = {}
        for cid, n in bag.expected.items():
            topic = bag.conns[cid].topic if cid in bag.conns else f"<connection {cid}>"
            expected[topic] = expected.get(topic, 0) + n
        if index_only:
            for cid, s in bag.conns.items():
                s.count = bag.expected.get(cid, 0)
    return Scan(list(bag.conns.values()), expected, warns, truncated, {"chunks": bag.chunks})


def sniff_rosbag1(path: str) -> bool:
    """True when ``path`` is a file starting with ``#ROSBAG V2.0``."""
    try:
        if not os.path.isfile(path):
            return False
        with open(path, "rb") as f:
            return f.read(13) == ROSBAG1_MAGIC
    except OSError:
        return False


def read_rosbag1(path: str, roles: Mapping[str, str | None], opts: Any) -> Recording:
    """Read the ``u``/``y``/``sp`` signals of a ROS 1 bag.

    Raises
    ------
    ReaderError, TruncatedFileError, SignalNotFoundError
    """
    path = os.fspath(path)

    def catalog() -> Scan:
        scan = scan_rosbag1(path, set(), index_only=True)
        if scan.truncated:  # no usable index: scan the data for the connections
            scan = scan_rosbag1(path, set(), keep_first=True)
        return scan

    def load(need: set[str]) -> Scan:
        return scan_rosbag1(path, need)

    return build_recording(path, "rosbag1", roles, opts, catalog, load)


def list_signals_rosbag1(path: str, opts: Any) -> list[Any]:
    """Every numeric signal of a ROS 1 bag, with count, first/last time and median interval."""
    path = os.fspath(path)
    header = (getattr(opts, "time_source", "log") or "log") == "header"
    scan = scan_rosbag1(path, None if header else set(), keep_first=True)
    _firsts(scan)
    return build_summaries(path, opts, scan)


def _firsts(scan: Scan) -> None:
    for s in scan.streams:
        if s.first is None and s.payloads:
            s.first = bytes(s.payloads[0])


# ---------------------------------------------------------------------------------------------
# ROS 2
# ---------------------------------------------------------------------------------------------


def _bag_dir(path: str) -> str | None:
    """The bag directory of ``path`` (a directory, or its metadata.yaml), else None."""
    if os.path.isdir(path):
        return path
    if os.path.basename(path) == "metadata.yaml" and os.path.isfile(path):
        return os.path.dirname(path) or "."
    return None


def _magic(path: str, n: int = 16) -> bytes:
    with open(path, "rb") as f:
        return f.read(n)


def sniff_ros2bag(path: str) -> bool:
    """True for a ROS 2 bag directory (``metadata.yaml``, or storage files), its
    ``metadata.yaml``, or a rosbag2 SQLite storage file (``.db3``)."""
    try:
        d = _bag_dir(path)
        if d is not None:
            if os.path.isfile(os.path.join(d, "metadata.yaml")):
                return True
            names = os.listdir(d)
            return any(n.endswith((".db3", ".mcap")) for n in names)
        if os.path.isfile(path) and _magic(path) == SQLITE_MAGIC:
            import sqlite3

            # immutable: a WAL-mode database opened read-only would still get -shm/-wal files
            # beside the user's bag; a finished recording does not change under the reader
            con = sqlite3.connect(f"file:{path}?mode=ro&immutable=1", uri=True)
            try:
                tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master")}
            finally:
                con.close()
            return {"topics", "messages"} <= tables
        return False
    except Exception:
        return False


_META_CACHE: dict[tuple[str, int, int], dict[str, Any]] = {}


def _metadata(bagdir: str) -> dict[str, Any] | None:
    """``rosbag2_bagfile_information`` of ``metadata.yaml`` (parsed once per file version: a read
    looks at it for the catalog and again for the messages)."""
    mpath = os.path.join(bagdir, "metadata.yaml")
    try:
        st = os.stat(mpath)
    except OSError:
        return None
    if not os.path.isfile(mpath):
        return None
    key = (os.path.abspath(mpath), st.st_mtime_ns, st.st_size)
    if key not in _META_CACHE:
        if len(_META_CACHE) > 64:
            _META_CACHE.clear()
        _META_CACHE[key] = _parse_metadata(mpath)
    return _META_CACHE[key]


def _parse_metadata(mpath: str) -> dict[str, Any]:
    from ruamel.yaml import YAML

    try:
        with open(mpath, encoding="utf-8") as f:
            doc = YAML(typ="safe", pure=True).load(f)
        info = doc["rosbag2_bagfile_information"]
        if not isinstance(info, dict):
            raise TypeError("not a mapping")
        return info
    except Exception as err:
        line = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ReaderError(f"{mpath}: not a rosbag2 metadata.yaml ({line})") from err


def _sqlite_connect(path: str) -> Any:
    import sqlite3

    # immutable: opened read-only, a WAL-mode database would still get -shm/-wal files beside
    # the user's bag (inputs are never modified, nothing is written beside them); a finished
    # recording does not change under the reader
    try:
        con = sqlite3.connect(f"file:{path}?mode=ro&immutable=1", uri=True)
        con.execute("SELECT name FROM sqlite_master").fetchall()
        return con
    except sqlite3.Error as err:
        raise ReaderError(f"{path}: not a readable SQLite database ({err})") from err


def scan_sqlite(path: str, keep: set[str] | None, *, keep_first: bool, counts_only: bool) -> Scan:
    """The topics of one rosbag2 SQLite file, with their messages (``keep`` topics).

    ``counts_only`` (the catalog before a read): the topics alone, without counting messages
    (a pass over the table that the read repeats anyway).  Listing (``keep_first``): counts and
    times of every topic.  Reading: the kept topics in bulk, see :func:`_sqlite_bulk`."""
    import sqlite3

    con = _sqlite_connect(path)
    try:
        tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if not {"topics", "messages"} <= tables:
            raise ReaderError(f"{path}: not a rosbag2 SQLite storage file (no topics/messages)")
        defs: dict[str, tuple[str, bytes]] = {}
        if "message_definitions" in tables:
            for t, enc, text in con.execute(
                "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions"
            ):
                defs[t] = (enc, (text or "").encode())
        streams: dict[int, Stream] = {}
        for tid, name, mtype, ser in con.execute(
            "SELECT id, name, type, serialization_format FROM topics"
        ):
            enc, text = defs.get(mtype, ("", b""))
            s = Stream(name, mtype, ser, enc if enc in ("ros2msg", "ros2idl") else "", text)
            if keep is None or name in keep:
                s.payloads = []
            streams[tid] = s
        listing = keep is None or keep_first
        paged = False
        if listing and not counts_only and _mcap.BULK:  # times (and firsts) of every topic
            paged = _sqlite_pages(path, con, streams, list(streams), keep_first=keep_first)
            if paged:
                finish_streams(streams.values())
        if listing and not paged:  # (reading: the counts are those of the bulk read)
            for tid, n in con.execute("SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id"):
                if tid in streams:
                    streams[tid].count = n
        if paged or counts_only:
            pass  # done, or the catalog: topics only
        elif not listing and _mcap.BULK:  # reading: the kept topics in bulk
            kept = [tid for tid, s in streams.items() if s.payloads is not None]
            if kept and not _sqlite_pages(path, con, streams, kept):
                _sqlite_bulk(con, streams, kept)
            finish_streams(streams.values())
        else:  # row by row
            kept = [tid for tid, s in streams.items() if s.payloads is not None]
            for tid, s in streams.items():
                if s.payloads is None and keep_first:  # listing: times of every topic
                    s.times = [
                        r[0]
                        for r in con.execute(
                            "SELECT timestamp FROM messages WHERE topic_id=? ORDER BY timestamp",
                            (tid,),
                        )
                    ]
                    if keep_first:
                        row = con.execute(
                            "SELECT data FROM messages WHERE topic_id=? LIMIT 1", (tid,)
                        ).fetchone()
                        s.first = bytes(row[0]) if row else None
            for tid in kept:
                rows = con.execute(
                    "SELECT timestamp, data FROM messages WHERE topic_id=? ORDER BY timestamp",
                    (tid,),
                ).fetchall()
                streams[tid].times = [r[0] for r in rows]
                streams[tid].payloads = [r[1] for r in rows]
                streams[tid].first = bytes(rows[0][1]) if rows else None
                streams[tid].count = len(rows)
    except sqlite3.Error as err:
        raise ReaderError(f"{path}: the SQLite storage is damaged or cut short ({err})") from err
    finally:
        con.close()
    expected = {s.topic: s.count for s in streams.values()}
    return Scan(list(streams.values()), expected)


_SQLITE_BATCH = 1 << 18  # message ids per bulk query
_PAGES_MAX_BYTES = 1 << 30  # database files read whole by _sqlite_pages
_SQLITE_INT_SIZE = {0: 0, 1: 1, 2: 2, 3: 3, 4: 4, 5: 6, 6: 8, 8: 0, 9: 0}  # serial type -> bytes
#: bytes of a leaf cell read at once (varints of size, rowid and the record header); the wider
#: one when a cell's header does not fit the narrow one
_CELL_HEAD, _CELL_HEAD_WIDE = 16, 48


class _NoPages(Exception):
    """The database is not laid out as :func:`_sqlite_pages` expects."""


class _Wide(_NoPages):
    """A cell header runs past the bytes read for it."""


def _be(rows: np.ndarray) -> np.ndarray:
    """Big-endian unsigned integers of the rows of a uint8 array, as int64."""
    v = np.zeros(rows.shape[0], dtype=np.int64)
    for j in range(rows.shape[1]):
        v = (v << 8) | rows[:, j]
    return v


def _varints(head: np.ndarray, col: Any) -> tuple[np.ndarray, Any]:
    """SQLite varints starting at column ``col`` (an int, or one per row) of each row of
    ``head``: (values, lengths); a length is a plain int when it is the same for every row."""
    n, width = head.shape
    if isinstance(col, int):
        if col >= width:
            raise _Wide
        b = head[:, col]
        at = None
    else:
        if int(col.max(initial=0)) >= width:
            raise _Wide
        at = np.arange(0, n * width, width, dtype=np.int64) + col
        b = head.reshape(-1)[at]
    more = np.flatnonzero(b & 0x80)  # rows whose varint goes on
    if more.size == 0:  # one byte each (the usual case)
        return b.astype(np.int64), 1
    if at is None:
        at = np.arange(0, n * width, width, dtype=np.int64) + col
    flat = head.reshape(-1)
    val = (b & 0x7F).astype(np.int64)
    length = np.ones(n, dtype=np.int64)
    cols = np.broadcast_to(np.asarray(col, dtype=np.int64), (n,))
    for i in range(1, 9):
        if int(cols[more].max(initial=0)) + i >= width:
            raise _Wide
        b = flat[at[more] + i].astype(np.int64)
        if i < 8:
            val[more] = (val[more] << 7) | (b & 0x7F)
        else:
            val[more] = (val[more] << 8) | b
        length[more] += 1
        if i < 8:
            more = more[(b & 0x80) != 0]
        if more.size == 0:
            break
    if (length == length[0]).all():
        return val, int(length[0])
    return val, length


def _sqlite_ints(buf: np.ndarray, pos: np.ndarray, serial: np.ndarray) -> np.ndarray:
    """Integer column values of SQLite records: big-endian two's complement of the serial
    type's size at ``pos`` (types 8 and 9 are the constants 0 and 1)."""
    out = np.zeros(pos.size, dtype=np.int64)
    kinds = _distinct(serial)
    for st in kinds:
        sel = slice(None) if len(kinds) == 1 else np.flatnonzero(serial == st)
        size = _SQLITE_INT_SIZE[st]
        if st in (8, 9):
            out[sel] = st - 8
            continue
        raw = _rows(buf, pos[sel], size)
        if size in (1, 2, 4, 8):
            out[sel] = raw.view(f">i{size}").reshape(-1)
        else:  # 3 and 6 bytes
            v = _be(raw)
            out[sel] = np.where(v >= 1 << (8 * size - 1), v - (1 << (8 * size)), v)
    return out


def _sqlite_pages(
    path: str, con: Any, streams: dict[int, Stream], kept: list[int], *, keep_first: bool = False
) -> bool:
    """The messages of the ``kept`` topics read from the database file's pages (times only, and
    with ``keep_first`` the first payload, for streams that keep no payloads), without SQLite
    making a value per message; False (nothing recorded) when the file is not laid out as
    expected, and the caller asks SQLite (:func:`_sqlite_bulk`).

    Layout (https://sqlite.org/fileformat.html): ``messages`` is a rowid table whose b-tree is
    walked from its root page; every leaf cell is a payload size and rowid (varints) and a record
    whose header holds exactly the serial types of ``id`` (NULL: the rowid), ``topic_id`` and
    ``timestamp`` (integers) and ``data`` (a blob), followed by the values.  Required: no WAL or
    rollback journal next to the file, no payload spilling onto overflow pages, rowids strictly
    increasing (so the order is the one of ``ORDER BY id``), the payload sizes matching the
    records, and as many cells as ``count(*)``.  The file is read whole (up to
    ``_PAGES_MAX_BYTES``) and the payloads stay in that buffer."""
    for side in ("-wal", "-journal"):
        if os.path.exists(path + side) and os.path.getsize(path + side) > 0:
            return False
    if os.path.getsize(path) > _PAGES_MAX_BYTES:  # held in memory: SQLite streams bigger ones
        return False
    row = con.execute(
        "SELECT rootpage, sql FROM sqlite_master WHERE type='table' AND name='messages'"
    ).fetchone()
    if row is None or not row[0]:
        return False
    cols = [r[1] for r in con.execute("PRAGMA table_info(messages)")]
    if cols != ["id", "topic_id", "timestamp", "data"] or "WITHOUT ROWID" in str(row[1]).upper():
        return False
    (count,) = con.execute("SELECT count(*) FROM messages").fetchone()
    try:
        size = os.path.getsize(path)
        raw = bytearray(size + _CELL_HEAD_WIDE)  # zero padding: cell heads read near the end
        with open(path, "rb") as f:
            if f.readinto(memoryview(raw)[:size]) != size:
                return False
    except OSError:
        return False
    buf = np.frombuffer(raw, dtype=np.uint8)
    if size < 100 or bytes(raw[:16]) != SQLITE_MAGIC:
        return False
    psize = (int(buf[16]) << 8) | int(buf[17])
    psize = 65536 if psize == 1 else psize
    usable = psize - int(buf[20])
    if psize < 512 or size % psize or buf[56:60].tolist() not in ([0, 0, 0, 1], [0, 0, 0, 0]):
        return False
    try:
        leaves = _leaf_pages(buf, int(row[0]), psize, size // psize)
        off, rowid, topic, ts, dpos, dlen = _all_cells(buf, leaves, psize, usable)
    except (_NoPages, IndexError, RecursionError):
        return False
    if off.size != count or (off.size > 1 and (np.diff(rowid) <= 0).any()):
        return False
    for tid in kept:
        sel = np.flatnonzero(topic == tid)
        if sel.size:
            s = streams[tid]
            if keep_first and s.payloads is None and s.first is None:
                s.first = bytes(raw[dpos[sel[0]] : dpos[sel[0]] + dlen[sel[0]]])
            s.add_block(ts[sel], raw, dpos[sel], dlen[sel])
    return True


def _leaf_pages(buf: np.ndarray, root: int, psize: int, npages: int) -> np.ndarray:
    """Leaf page numbers of the table b-tree at ``root``, in key order."""
    out: list[Any] = []
    seen = 0

    def visit(pg: int) -> None:
        nonlocal seen
        seen += 1
        if not 1 < pg <= npages or seen > npages:
            raise _NoPages
        base = (pg - 1) * psize
        kind = int(buf[base])
        if kind == 0x0D:
            out.append(np.array([pg], dtype=np.int64))
            return
        if kind != 0x05:
            raise _NoPages
        n = (int(buf[base + 3]) << 8) | int(buf[base + 4])
        right = int(_be(buf[base + 8 : base + 12][None, :])[0])
        ptrs = _be(buf[base + 12 : base + 12 + 2 * n].reshape(n, 2))
        kids = _be(_rows(buf, base + ptrs, 4))
        kids = np.append(kids, right)
        if ((kids < 2) | (kids > npages)).any():
            raise _NoPages
        if (buf[(kids - 1) * psize] == 0x0D).all():  # the level above the leaves
            seen += kids.size
            out.append(kids)
            return
        for k in kids.tolist():
            visit(k)

    visit(root)
    return np.concatenate(out) if out else np.zeros(0, np.int64)


_CELL_BLOCK = 1 << 14  # cells decoded together (temporaries stay in cache)


def _all_cells(buf: np.ndarray, leaves: np.ndarray, psize: int, usable: int) -> list[np.ndarray]:
    """:func:`_leaf_cells` of every leaf page, a block of pages at a time."""
    base = (leaves - 1) * psize
    ncell = (buf[base + 3].astype(np.int64) << 8) | buf[base + 4]
    ends = np.cumsum(ncell)
    parts = []
    lo = 0
    while lo < leaves.size:
        done = int(ends[lo - 1]) if lo else 0
        hi = max(lo + 1, int(np.searchsorted(ends, done + _CELL_BLOCK, side="right")))
        try:
            parts.append(_leaf_cells(buf, leaves[lo:hi], psize, usable, _CELL_HEAD))
        except _Wide:
            parts.append(_leaf_cells(buf, leaves[lo:hi], psize, usable, _CELL_HEAD_WIDE))
        lo = hi
    if not parts:
        parts.append(_leaf_cells(buf, leaves, psize, usable, _CELL_HEAD))
    return [np.concatenate(cols) for cols in zip(*parts, strict=True)]


def _leaf_cells(
    buf: np.ndarray, leaves: np.ndarray, psize: int, usable: int, width: int
) -> tuple[np.ndarray, ...]:
    """Cells of the ``messages`` leaf pages: (cell offset, rowid, topic_id, timestamp, data
    offset, data length), all int64 and in key order."""
    if leaves.size == 0:
        z = np.zeros(0, np.int64)
        return z, z, z, z, z, z
    base = (leaves - 1) * psize
    ncell = (buf[base + 3].astype(np.int64) << 8) | buf[base + 4]
    total = int(ncell.sum())
    first = np.zeros(leaves.size, dtype=np.int64)
    np.cumsum(ncell[:-1], out=first[1:])
    page_base = np.repeat(base, ncell)
    pp = np.repeat(base + 8 - 2 * first, ncell) + 2 * np.arange(total, dtype=np.int64)
    ptr = (buf[pp].astype(np.int64) << 8) | buf[pp + 1]
    if total and (int(ptr.min()) < 8 or int(ptr.max()) >= usable):
        raise _NoPages
    off = page_base + ptr
    head = _rows(buf, off, width)
    plen, l1 = _varints(head, 0)
    rowid, l2 = _varints(head, l1)
    rec = l1 + l2
    hsize, l3 = _varints(head, rec)
    c = rec + l3
    st = []
    for _ in range(4):
        v, ln = _varints(head, c)
        st.append(v)
        c = c + ln
    s_id, s_topic, s_ts, s_data = st
    if total and int(plen.max()) > usable - 35:  # no overflow pages
        raise _NoPages
    if (c != rec + hsize).any() or s_id.any():  # 4 columns, the first the rowid
        raise _NoPages
    for sv in (s_topic, s_ts):  # integers: serial types 1-6, 8, 9
        if total and (int(sv.min()) < 1 or int(sv.max()) > 9 or (sv == 7).any()):
            raise _NoPages
    if total and (int(s_data.min()) < 12 or (s_data & 1).any()):  # blobs
        raise _NoPages
    size_of = np.zeros(10, dtype=np.int64)
    for st_code, nbytes in _SQLITE_INT_SIZE.items():
        size_of[st_code] = nbytes
    body = off + rec + hsize
    tpos = body + size_of[s_topic]
    dpos = tpos + size_of[s_ts]
    dlen = (s_data - 12) >> 1
    if (dpos + dlen != off + rec + plen).any():  # the record fills the payload
        raise _NoPages
    if ((off + rec + plen) > page_base + usable).any():
        raise _NoPages
    topic = _sqlite_ints(buf, body, s_topic)
    ts = _sqlite_ints(buf, tpos, s_ts)
    return off, rowid, topic, ts, dpos, dlen


def _sqlite_bulk(con: Any, streams: dict[int, Stream], kept: list[int]) -> None:
    """The messages of the ``kept`` topics, a range of message ids at a time, each range in one
    row: ``group_concat`` of the payload lengths with the topic ids (``length * k + topic_id``)
    and of the timestamps (decimal text, parsed by numpy), and of the payloads themselves (one
    byte string), so that no Python object is made per message.  Messages come in id
    (insertion) order; the decoders sort by time, stably, which gives the order of
    ``ORDER BY timestamp`` (its index breaks ties by id).  A range whose
    pieces disagree (a NULL payload ...) or that is too big for one SQLite string is fetched
    row by row or split."""
    lo, hi = con.execute("SELECT min(id), max(id) FROM messages").fetchone()
    if lo is None:
        return
    marks = ",".join("?" * len(kept))
    k = max(kept) + 1  # length and topic id in one number: length * k + topic id
    if min(kept) < 0 or k > 1 << 24:  # (would not fit an int64 for long payloads)
        for tid, t, data in con.execute(
            f"SELECT topic_id, timestamp, data FROM messages WHERE topic_id IN ({marks})"
            " ORDER BY id",
            kept,
        ):
            streams[tid].times.append(t)
            streams[tid].payloads.append(data)
            streams[tid].count += 1
        return
    query = (
        f"SELECT count(*), group_concat(length(CAST(data AS BLOB)) * {k} + topic_id),"
        " group_concat(timestamp), group_concat(CAST(data AS BLOB), '')"
        f" FROM messages WHERE id BETWEEN ? AND ? AND topic_id IN ({marks})"
    )
    rows_q = (
        "SELECT topic_id, timestamp, data FROM messages"
        f" WHERE id BETWEEN ? AND ? AND topic_id IN ({marks}) ORDER BY id"
    )
    import sqlite3

    factory = con.text_factory
    (count,) = con.execute("SELECT count(*) FROM messages").fetchone()
    if hi - lo + 1 <= 4 * count + _SQLITE_BATCH:
        todo = [(a, min(a + _SQLITE_BATCH - 1, hi)) for a in range(lo, hi + 1, _SQLITE_BATCH)]
    else:  # sparse ids (a damaged row id of 2^40): ranges from the ids there are
        ids = np.fromiter(
            (r[0] for r in con.execute("SELECT id FROM messages ORDER BY id")), np.int64, count
        )
        todo = [
            (int(ids[i]), int(ids[min(i + _SQLITE_BATCH, ids.size) - 1]))
            for i in range(0, ids.size, _SQLITE_BATCH)
        ]
    todo.reverse()
    while todo:
        a, b = todo.pop()
        con.text_factory = bytes
        try:
            n, lens_tids, ts, blob = con.execute(query, (a, b, *kept)).fetchone()
        except (sqlite3.DataError, sqlite3.OperationalError) as err:
            if "too big" not in str(err) or a == b:
                raise
            mid = (a + b) // 2
            todo += [(mid + 1, b), (a, mid)]
            continue
        finally:
            con.text_factory = factory
        if not n:
            continue
        lt_a = np.fromstring(lens_tids or b"", dtype=np.int64, sep=",")
        ts_a = np.fromstring(ts or b"", dtype=np.int64, sep=",")
        len_a, tid_a = np.divmod(lt_a, k)
        whole = ts_a.size == len_a.size == n
        if not (whole and int(len_a.sum()) == len(blob or b"")):
            rows = con.execute(rows_q, (a, b, *kept)).fetchall()
            for tid, t, data in rows:
                streams[tid].times.append(t)
                streams[tid].payloads.append(data)
                streams[tid].count += 1
            continue
        starts = np.zeros(n, dtype=np.int64)
        np.cumsum(len_a[:-1], out=starts[1:])
        for tid in kept:
            sel = np.flatnonzero(tid_a == tid)
            if sel.size:
                streams[tid].add_block(ts_a[sel], blob, starts[sel], len_a[sel])


def _decompress_zstd(data: bytes, path: str) -> bytes:
    try:
        import zstandard

        return zstandard.ZstdDecompressor().decompressobj().decompress(data)
    except Exception as err:
        raise ReaderError(f"{path}: cannot decompress the zstd storage file ({err})") from err


def _scan_storage(fpath: str, keep: set[str] | None, *, keep_first: bool, catalog: bool) -> Scan:
    """One storage file of a ROS 2 bag (``.db3``, ``.mcap``, or either compressed ``.zstd``)."""
    try:
        head = _magic(fpath)
    except OSError as err:
        raise ReaderError(f"{fpath}: cannot open ({err.strerror or err})") from err
    if head[:4] == b"\x28\xb5\x2f\xfd":  # zstd file compression
        with open(fpath, "rb") as f:
            data = _decompress_zstd(f.read(), fpath)
        if data[:8] == MCAP_MAGIC:
            if catalog:
                return mcap_catalog(fpath, data)
            return scan_mcap(fpath, keep, keep_first=keep_first, data=data)
        with tempfile.TemporaryDirectory() as tmp:
            tpath = os.path.join(tmp, "storage.db3")
            with open(tpath, "wb") as f:
                f.write(data)
            return scan_sqlite(tpath, keep, keep_first=keep_first, counts_only=catalog)
    if head[:8] == MCAP_MAGIC:
        if catalog:
            return mcap_catalog(fpath)
        return scan_mcap(fpath, keep, keep_first=keep_first)
    if head == SQLITE_MAGIC:
        return scan_sqlite(fpath, keep, keep_first=keep_first, counts_only=catalog)
    if not head:
        raise ReaderError(f"{fpath}: the storage file is empty")
    raise ReaderError(f"{fpath}: not a rosbag2 storage file (neither SQLite nor MCAP)")


def scan_ros2bag(
    path: str, keep: set[str] | None, *, keep_first: bool = False, catalog: bool = False
) -> Scan:
    """All storage files of a ROS 2 bag (directory) or one storage file, merged."""
    bagdir = _bag_dir(path)
    if bagdir is None:
        if not os.path.exists(path):
            raise ReaderError(f"{path}: no such file or directory")
        scan = _scan_storage(path, keep, keep_first=keep_first, catalog=catalog)
        scan.details.setdefault("storage_files", 1)
        return scan
    meta = _metadata(bagdir)
    warns: list[Warning_] = []
    if meta is not None:
        rel = [str(p) for p in _meta_list(meta, "relative_file_paths", warns, bagdir, str)]
        if not rel:
            rel = [str(f.get("path")) for f in _meta_list(meta, "files", warns, bagdir, dict)]
    else:
        rel = sorted(n for n in os.listdir(bagdir) if n.endswith((".db3", ".mcap", ".zstd")))
        warns.append(
            Warning_(
                "no-metadata",
                f"{bagdir}: no metadata.yaml; read the storage files {', '.join(rel) or '(none)'}"
                " without counts to compare with",
            )
        )
    if not rel and meta is None:
        raise ReaderError(f"{bagdir}: no metadata.yaml and no storage files")
    comp_mode = str((meta or {}).get("compression_mode") or "").lower()
    streams: list[Stream] = []
    file_expected: dict[str, int] = {}
    truncated = False
    for name in rel:
        fpath = os.path.join(bagdir, name)
        if not os.path.exists(fpath) and os.path.exists(fpath + ".zstd"):
            fpath += ".zstd"
        if not os.path.exists(fpath):
            warns.append(
                Warning_(
                    "missing-file",
                    f"{bagdir}: storage file {name} listed in metadata.yaml is missing",
                )
            )
            continue
        scan = _scan_storage(fpath, keep, keep_first=keep_first, catalog=catalog)
        streams += scan.streams
        warns += scan.warnings
        truncated = truncated or scan.truncated
        for t, n in (scan.expected or {}).items():
            file_expected[t] = file_expected.get(t, 0) + n
    if comp_mode == "message":
        for s in streams:
            if s.payloads:
                s.payloads = [_decompress_zstd(bytes(p), path) for p in s.payloads]
            if s.first is not None:
                s.first = _decompress_zstd(s.first, path)
    expected = dict(file_expected)
    if meta is not None:
        meta_counts: dict[str, int] = {}
        types: dict[str, tuple[str, str]] = {}
        for entry in _meta_list(meta, "topics_with_message_count", warns, bagdir, dict):
            tm = entry.get("topic_metadata")
            count = entry.get("message_count") or 0
            if not isinstance(tm, dict) or not isinstance(tm.get("name"), str):
                warns.append(_bad_meta(bagdir, "a topic entry without a topic_metadata name"))
                continue
            if isinstance(count, bool) or not isinstance(count, int) or count < 0:
                warns.append(_bad_meta(bagdir, f"topic {tm['name']}: message_count {count!r}"))
                count = 0
            t = str(tm["name"])
            meta_counts[t] = meta_counts.get(t, 0) + count
            types[t] = (str(tm.get("type", "")), str(tm.get("serialization_format", "cdr")))
        for t, n in meta_counts.items():
            expected[t] = max(n, expected.get(t, 0))
        known = {s.topic for s in streams}
        for t, (mtype, ser) in types.items():  # topics only metadata.yaml knows about
            if t not in known:
                streams.append(Stream(t, mtype, ser, "", b""))
    details = {
        "storage_files": len(rel),
        "storage": str((meta or {}).get("storage_identifier") or ""),
    }
    return Scan(streams, expected, warns, truncated, details)


def _bad_meta(bagdir: str, what: str) -> Warning_:
    return Warning_("bad-metadata", f"{bagdir}: metadata.yaml: {what}; ignored")


def _meta_list(
    meta: Mapping[str, Any], key: str, warns: list[Warning_], bagdir: str, kind: type
) -> list[Any]:
    """``meta[key]`` as a list of ``kind`` (a hand-edited or damaged metadata.yaml holds
    anything: what is not is warned and left out)."""
    v = meta.get(key)
    if v is None:
        return []
    if not isinstance(v, list):
        warns.append(_bad_meta(bagdir, f"{key} is not a list"))
        return []
    good = [x for x in v if isinstance(x, kind)]
    if len(good) < len(v):
        warns.append(
            _bad_meta(bagdir, f"{len(v) - len(good)} entr(y/ies) of {key} not a {kind.__name__}")
        )
    return good


def read_ros2bag(path: str, roles: Mapping[str, str | None], opts: Any) -> Recording:
    """Read the ``u``/``y``/``sp`` signals of a ROS 2 bag directory or storage file.

    Raises
    ------
    ReaderError, TruncatedFileError, SignalNotFoundError
    """
    path = os.fspath(path)

    def catalog() -> Scan:
        return scan_ros2bag(path, set(), catalog=True)

    def load(need: set[str]) -> Scan:
        return scan_ros2bag(path, need)

    return build_recording(path, "ros2bag", roles, opts, catalog, load)


def list_signals_ros2bag(path: str, opts: Any) -> list[Any]:
    """Every numeric signal of a ROS 2 bag, with count, first/last time and median interval."""
    path = os.fspath(path)
    header = (getattr(opts, "time_source", "log") or "log") == "header"
    scan = scan_ros2bag(path, None if header else set(), keep_first=True)
    _firsts(scan)
    return build_summaries(path, opts, scan)


# plain names, for callers that use the module directly
def sniff(path: str) -> bool:
    """Either kind of ROS bag."""
    return sniff_ros2bag(path) or sniff_rosbag1(path)


def read(path: str, roles: Mapping[str, str | None], opts: Any) -> Recording:
    """Either kind of ROS bag, by content."""
    return (read_rosbag1 if sniff_rosbag1(path) else read_ros2bag)(path, roles, opts)


def list_signals(path: str, opts: Any) -> list[Any]:
    """Either kind of ROS bag, by content."""
    return (list_signals_rosbag1 if sniff_rosbag1(path) else list_signals_ros2bag)(path, opts)
