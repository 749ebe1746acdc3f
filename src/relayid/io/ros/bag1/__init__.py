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

Parts: this module (the pass over a bag, :func:`scan_rosbag1`, and the reader's API),
:mod:`.records` (the records walked by hand, chunks located in bulk) and :mod:`.library`
(the ``rosbags.rosbag1`` reader opened on an indexed bag).
"""

from __future__ import annotations

import os
import struct
from collections.abc import Mapping
from typing import Any

from ...._store import is_url, open_input
from ....errors import ReaderError
from ....records import Recording, Warning_
from ..._base import ROSBAG1_MAGIC, ReadOptions, SignalSummary, read_bytes
from ..streams import (
    Scan,
    Stream,
    build_recording,
    build_summaries,
    fill_firsts,
    finish_streams,
)
from .library import _decompressors, _open_indexed
from .records import _OP_BAGHDR, _U32, _Bag1, _Cut, _fields, _record_header

__all__ = ["sniff", "read", "list_signals", "scan_rosbag1", "ROSBAG1_MAGIC"]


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


# (kept here: it reads _open_indexed from this namespace, which tests monkeypatch)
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
