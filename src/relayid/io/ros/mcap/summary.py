"""The summary section of an MCAP file (Footer, statistics, chunk indexes, CRCs), its checks
against the records read, and the scans of a local file (:func:`scan_mcap`,
:func:`mcap_catalog`)."""

from __future__ import annotations

from typing import Any

from ....errors import ReaderError
from ....records import Warning_, first_few
from ..._base import MCAP_MAGIC
from ..streams import Scan, finish_streams
from .chunks import _walk
from .reader import _CORRUPT, _FOOTER_TAIL, _Damage, _load_bytes, _McapState, _records, _Source

# -- the summary section ----------------------------------------------------------------------


def _summary(
    data: Any, keep: set[str] | None, keep_first: bool, path: str = "", base: int = 0
) -> tuple[_McapState | None, Warning_ | None]:
    """The summary section's records (schemas, channels, statistics, chunk indexes) when the
    file ends in an intact footer; None without one or when the summary is damaged.  Read by
    offset, as the library's ``SeekingReader.get_summary`` does, and checked against the
    footer's summary CRC (which the library does not check; the TypeScript reader does): a
    summary whose CRC does not match is ignored, with the warning returned beside.  ``data``:
    the file from offset ``base`` to its end (the whole file, or its tail read from a store)."""
    from mcap.exceptions import McapError
    from mcap.records import Footer

    end = len(data)  # offsets in ``data``; the file's own are ``base`` more
    if end < 8 + _FOOTER_TAIL or data[end - 8 :] != MCAP_MAGIC:
        return None, None
    st = _McapState(keep, keep_first)
    try:
        footer = next(_records(st, _Source(data, end - _FOOTER_TAIL), magic=False))
        if not isinstance(footer, Footer):
            return None, None
        start = footer.summary_start - base
        if footer.summary_start == 0 or start < 0 or start >= end - _FOOTER_TAIL:
            return None, None
        if footer.summary_crc != 0 and _crc(data, start, end - 12) != footer.summary_crc:
            return None, Warning_(
                "summary-crc",
                f"{path}: the MCAP summary section does not match its CRC (damaged); it was "
                "ignored and the data section read alone (no message counts to check against)",
            )
        for rec in _records(st, _Source(data, start, end - 8), magic=False):
            if isinstance(rec, Footer):
                break
            st.record(rec)
    except (_Damage, McapError, StopIteration, *_CORRUPT):
        return None, None
    st.summary_start = start + base
    return st, None


def _crc(data: Any, start: int, stop: int) -> int:
    """CRC-32 of ``data[start:stop]`` (an mmap: read in place, not copied)."""
    import zlib

    with memoryview(data) as mv, mv[start:stop] as part:
        return zlib.crc32(part)


def _check_data_crc(st: _McapState, data: Any, path: str) -> None:
    """The data section's CRC (DataEnd), where messages lie outside chunks or in chunks without
    a CRC of their own (elsewhere the chunk CRCs cover every message).  The library checks it
    in its record walk when asked (``validate_crcs``), from the start of the file to the DataEnd
    record, as here.

    Raises
    ------
    ReaderError
        The CRC does not match: some byte of the data section is damaged and nothing says
        which message holds it.
    """
    if st.data_end_at is None or st.data_crc == 0 or not (st.loose or st.unchecked_chunks):
        return
    if _crc(data, 0, st.data_end_at) != st.data_crc:
        raise ReaderError(
            f"{path}: the MCAP data section does not match its CRC (the file is damaged; "
            "relayid cannot tell which messages are wrong)"
        )


def _summary_mismatch(st: _McapState, summ: _McapState, path: str) -> list[Warning_]:
    """Where the summary section defines a schema or channel otherwise than the data section
    (whose records were used); summary-only channels of a topic the data section does not
    have are added (no messages read)."""
    diffs = list(summ.conflicts)
    for sid, sch in summ.schemas.items():
        if sid in st.schemas and st.schemas[sid] != sch:
            diffs.append(f"schema {sid} ({st.schemas[sid][0]!r}, {sch[0]!r} in the summary)")
    topics = {r[0] for r in st.chan_recs.values()}
    for cid, rec in summ.chan_recs.items():
        mine = st.chan_recs.get(cid)
        if mine is None:
            if rec[0] in topics:
                diffs.append(f"channel {cid} (none, topic {rec[0]!r} in the summary)")
            else:
                st.chan_recs[cid] = rec
                st.channels[cid] = st._stream(*rec)
        elif mine != rec:
            diffs.append(f"channel {cid} (topic {mine[0]!r}, {rec[0]!r} in the summary)")
    if not diffs:
        return []
    return [
        Warning_(
            "summary-mismatch",
            f"{path}: the MCAP summary section disagrees with the data section: "
            f"{first_few(diffs)}; the data section's records were used",
        )
    ]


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
    # the summary's schemas and channels stand in for those of the data section that are lost
    # (a damaged chunk that held a channel's record then loses its own messages only, not
    # every later message of that channel); the data section's own records come first
    st.summary, bad_summary = _summary(data, keep, keep_first, path)
    footer, trunc = _walk(st, _Source(data), path)
    warns = [bad_summary] if bad_summary is not None else []
    if st.summary is not None:
        warns += _summary_mismatch(st, st.summary, path)
        st.stats = st.summary.stats
    if not trunc:
        _check_data_crc(st, data, path)
    finish_streams(st.channels.values())
    warns += st.warnings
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


def mcap_summary(path: str, data: bytes | None = None) -> Scan | None:
    """Channels and statistics from the summary section, or None when it has no channels."""
    if data is None:
        data = _load_bytes(path)
    st, _bad = _summary(data, set(), False, path)
    return _summary_scan(st)


def _summary_scan(st: _McapState | None) -> Scan | None:
    """The :class:`Scan` of a summary section's records (:func:`mcap_summary`)."""
    if st is None or not st.channels or st.stats is None:
        return None
    if any(sid != 0 and sid not in st.schemas for _t, _e, sid in st.chan_recs.values()):
        return None  # a summary that repeats channels but not schemas (a Writer option)
    if st.conflicts or any(c and cid not in st.channels for cid, c in st.stats.items()):
        return None  # a summary that does not hold together: the data section says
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
