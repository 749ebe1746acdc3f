"""rosbag2 SQLite storage files (``.db3``): topics, definitions and messages.

The database is opened read-only and immutable (nothing is written beside the user's bag);
one with a non-empty ``-wal`` (committed messages not yet checkpointed) is copied with it to a
temporary folder and read from there.
The messages are read from the database pages with numpy (:func:`_sqlite_pages`, in
:mod:`.pages`), else with one ``group_concat`` query per range of message ids
(:func:`_sqlite_bulk`), never a Python object per message; with ``decoding.BULK`` off, row by
row.  The column types each table must have are checked in :mod:`.schema`.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from ....errors import ReaderError
from ....records import Warning_
from ..._base import SQLITE_MAGIC
from .. import decoding
from ..streams import Scan, Stream, finish_streams
from .pages import _sqlite_pages
from .schema import _DEFINITION_TYPES, _MESSAGE_TYPES, _TOPIC_TYPES, _check_types

__all__ = ["SQLITE_MAGIC", "scan_sqlite"]


def _sqlite_connect(path: str, name: str | None = None) -> Any:
    """A read-only connection; ``name`` (the user's file) in errors when ``path`` is a copy."""
    import sqlite3

    # immutable: opened read-only, a WAL-mode database would still get -shm/-wal files beside
    # the user's bag (inputs are never modified, nothing is written beside them); a finished
    # recording does not change under the reader.  A copy (see _wal_copy) is opened read-only
    # without immutable, so that SQLite reads the committed transactions of its -wal.
    uri = f"file:{path}?mode=ro" + ("" if name else "&immutable=1")
    try:
        con = sqlite3.connect(uri, uri=True)
        con.execute("SELECT name FROM sqlite_master").fetchall()
        return con
    except sqlite3.Error as err:
        raise ReaderError(f"{name or path}: not a readable SQLite database ({err})") from err


def _wal_copy(path: str) -> str | None:
    """A temporary folder holding a copy of ``path`` and of its ``-wal`` when the WAL is not
    empty (transactions committed there but not yet checkpointed into the file: a recorder
    killed before closing the bag), else None.  An immutable open would not see them, and an
    ordinary one would write the ``-shm`` beside the user's bag."""
    import shutil
    import tempfile

    wal = path + "-wal"
    try:
        if not os.path.isfile(wal) or os.path.getsize(wal) == 0:
            return None
    except OSError:
        return None
    tmp = tempfile.mkdtemp(prefix="relayid-wal-")
    try:
        shutil.copyfile(path, os.path.join(tmp, "storage.db3"))
        shutil.copyfile(wal, os.path.join(tmp, "storage.db3-wal"))
    except OSError as err:
        shutil.rmtree(tmp, ignore_errors=True)
        raise ReaderError(
            f"{path}: its -wal holds committed messages and the pair cannot be copied to a "
            f"temporary folder to read them ({err.strerror or err})"
        ) from None
    return tmp


def scan_sqlite(path: str, keep: set[str] | None, *, keep_first: bool, counts_only: bool) -> Scan:
    """The topics of one rosbag2 SQLite file, with their messages (``keep`` topics).

    ``counts_only`` (the catalog before a read): the topics alone, without counting messages
    (a pass over the table that the read repeats anyway).  Listing (``keep_first``): counts and
    times of every topic.  Reading: the kept topics in bulk, see :func:`_sqlite_bulk`.  Messages
    whose topic id names no topic are counted (``orphan-messages``)."""
    import shutil
    import sqlite3

    tmp = _wal_copy(path)
    tally: dict[str, int] = {}  # "orphans", where the pass over the messages counted them
    con = _sqlite_connect(os.path.join(tmp, "storage.db3"), path) if tmp else _sqlite_connect(path)
    warns = []
    try:
        streams = _sqlite_streams(path, con, keep)
        listing = keep is None or keep_first
        _sqlite_messages(
            path, con, streams, listing, tally, keep_first=keep_first, counts_only=counts_only
        )
        if not counts_only:
            warns = _orphans(path, con, tally.get("orphans"))
    except sqlite3.Error as err:
        raise ReaderError(f"{path}: the SQLite storage is damaged or cut short ({err})") from err
    finally:
        con.close()
        if tmp:
            shutil.rmtree(tmp, ignore_errors=True)
    expected = {s.topic: s.count for s in streams.values()}
    return Scan(list(streams.values()), expected, warns)


def _orphans(path: str, con: Any, n: int | None) -> list[Warning_]:
    """An ``orphan-messages`` warning for the messages whose topic id names no topic: ``n``
    counted by the pass over the messages, else (None) by one query."""
    if n is None:
        (n,) = con.execute(
            "SELECT count(*) FROM messages WHERE topic_id NOT IN (SELECT id FROM topics)"
        ).fetchone()
    if not n:
        return []
    return [
        Warning_(
            "orphan-messages",
            f"{path}: {n} message(s) whose topic id names no topic of the file were left out",
        )
    ]


def _sqlite_streams(path: str, con: Any, keep: set[str] | None) -> dict[int, Stream]:
    """Topic id -> stream of each topic, with its message definition when the file has them
    (``payloads`` set to a list for the ``keep`` topics)."""
    tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    if not {"topics", "messages"} <= tables:
        raise ReaderError(f"{path}: not a rosbag2 SQLite storage file (no topics/messages)")
    _check_types(path, con, "topics", "id", _TOPIC_TYPES)
    defs: dict[str, tuple[str, bytes]] = {}
    if "message_definitions" in tables:
        _check_types(path, con, "message_definitions", "topic_type", _DEFINITION_TYPES)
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
    return streams


def _sqlite_messages(
    path: str,
    con: Any,
    streams: dict[int, Stream],
    listing: bool,
    tally: dict[str, int],
    *,
    keep_first: bool,
    counts_only: bool,
) -> None:
    """The counts, times and payloads of the streams (``listing``: of every topic; see
    :func:`scan_sqlite`)."""
    paged = False
    if listing and not counts_only and decoding.BULK:  # times (and firsts) of every topic
        paged = _sqlite_pages(path, con, streams, list(streams), tally, keep_first=keep_first)
        if paged:
            finish_streams(streams.values())
    if listing and not paged and not counts_only:  # (the page reader checks the types itself)
        _check_types(path, con, "messages", "id", _MESSAGE_TYPES)
    if listing and not paged:  # (reading: the counts are those of the bulk read)
        orphans = 0
        for tid, n in con.execute("SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id"):
            if tid in streams:
                streams[tid].count = n
            else:
                orphans += n
        tally["orphans"] = orphans
    if paged or counts_only:
        return  # done, or the catalog: topics only
    kept = [tid for tid, s in streams.items() if s.payloads is not None]
    if not listing and decoding.BULK:  # reading: the kept topics in bulk
        if kept and not _sqlite_pages(path, con, streams, kept, tally):
            _check_types(path, con, "messages", "id", _MESSAGE_TYPES)
            _sqlite_bulk(con, streams, kept)
        finish_streams(streams.values())
    else:
        if not listing:
            _check_types(path, con, "messages", "id", _MESSAGE_TYPES)
        _sqlite_rows(con, streams, kept, keep_first=keep_first)


def _sqlite_rows(
    con: Any, streams: dict[int, Stream], kept: list[int], *, keep_first: bool
) -> None:
    """Row by row: the times (and first message) of every topic when listing, the times and
    payloads of the ``kept`` topics."""
    for tid, s in streams.items():
        if s.payloads is None and keep_first:  # listing: times of every topic
            s.times = [
                r[0]
                for r in con.execute(
                    "SELECT timestamp FROM messages WHERE topic_id=? ORDER BY timestamp",
                    (tid,),
                )
            ]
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


_SQLITE_BATCH = 1 << 18  # message ids per bulk query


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
