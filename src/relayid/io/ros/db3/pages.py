"""The page reader of rosbag2 SQLite storage files: the ``messages`` table read straight from
the database file's b-tree pages with numpy (https://sqlite.org/fileformat.html), no SQLite value
per message; :func:`_sqlite_pages` says False when the file is not laid out as it expects."""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from ..._base import SQLITE_MAGIC
from ..decoding import distinct, rows
from ..streams import Stream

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
    kinds = distinct(serial)
    for st in kinds:
        sel = slice(None) if len(kinds) == 1 else np.flatnonzero(serial == st)
        size = _SQLITE_INT_SIZE[st]
        if st in (8, 9):
            out[sel] = st - 8
            continue
        raw = rows(buf, pos[sel], size)
        if size in (1, 2, 4, 8):
            out[sel] = raw.view(f">i{size}").reshape(-1)
        else:  # 3 and 6 bytes
            v = _be(raw)
            out[sel] = np.where(v >= 1 << (8 * size - 1), v - (1 << (8 * size)), v)
    return out


def _sqlite_pages(
    path: str,
    con: Any,
    streams: dict[int, Stream],
    kept: list[int],
    tally: dict[str, int] | None = None,
    *,
    keep_first: bool = False,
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
    if tally is not None:
        known = np.fromiter(streams, dtype=np.int64, count=len(streams))
        tally["orphans"] = int(topic.size - np.isin(topic, known).sum())
    _take_cells(streams, kept, raw, (topic, ts, dpos, dlen), keep_first)
    return True


def _take_cells(
    streams: dict[int, Stream], kept: list[int], raw: Any, cells: Any, keep_first: bool
) -> None:
    """The cells (topic id, timestamp, data offset, data length) of the ``kept`` topics into
    their streams."""
    topic, ts, dpos, dlen = cells
    for tid in kept:
        sel = np.flatnonzero(topic == tid)
        if sel.size:
            s = streams[tid]
            if keep_first and s.payloads is None and s.first is None:
                s.first = bytes(raw[dpos[sel[0]] : dpos[sel[0]] + dlen[sel[0]]])
            s.add_block(ts[sel], raw, dpos[sel], dlen[sel])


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
        kids = _be(rows(buf, base + ptrs, 4))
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
    head = rows(buf, off, width)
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
