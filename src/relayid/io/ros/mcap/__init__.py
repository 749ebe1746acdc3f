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
from collections.abc import Mapping
from typing import Any

from ...._store import is_url
from ....records import Recording
from ..._base import MCAP_MAGIC as MCAP_MAGIC
from ..._base import ReadOptions, SignalSummary
from ..streams import Scan, build_recording, build_summaries
from .chunks import _chunk_bulk as _chunk_bulk
from .chunks import _message_indexes as _message_indexes
from .ranged import _Fallback as _Fallback
from .ranged import _open_ranged as _open_ranged
from .ranged import _scan_ranged as _scan_ranged
from .reader import RECORD_LIMIT as RECORD_LIMIT
from .reader import _load_bytes as _load_bytes
from .reader import sniff as sniff
from .summary import mcap_catalog as mcap_catalog
from .summary import scan_mcap as scan_mcap

__all__ = [
    "sniff",
    "read",
    "list_signals",
    "MCAP_MAGIC",
    "RECORD_LIMIT",
    "scan_mcap",
    "mcap_catalog",
]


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
