"""ROS 2 bag reader: a directory with ``metadata.yaml`` (split files, ``sqlite3`` and ``mcap``
storage, zstd file or message compression), or a single ``.db3``/``.mcap`` storage file.

The storage files are opened directly -- not through ``rosbags``' ``AnyReader``, which can yield
0 of the messages of a bag directory when its QoS matching disagrees with what rosbag2 wrote --
and the counts read are compared with ``metadata.yaml``.  Types without an embedded definition
are taken from the standard ROS 2 definitions.  SQLite storage is read by :mod:`.db3`, MCAP
storage by :mod:`.mcap`.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from typing import Any

from ...errors import ReaderError
from ...records import Recording, Warning_
from .._base import ReadOptions, SignalSummary, check_input
from .._inflate import InflateError, inflate, inflate_limit, inflate_stream
from .db3 import SQLITE_MAGIC, scan_sqlite
from .mcap import MCAP_MAGIC, mcap_catalog, scan_mcap
from .streams import Scan, Stream, build_recording, build_summaries, fill_firsts

__all__ = ["sniff", "read", "list_signals", "scan_ros2bag"]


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


def sniff(path: str) -> bool:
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


#: the largest metadata.yaml read [bytes] (rosbag2 writes a few KB, 1 MB for thousands of files)
META_LIMIT = 16 << 20


def _parse_metadata(mpath: str) -> dict[str, Any]:
    """Parsed without YAML aliases (rosbag2 writes none; an alias bomb of 1.5 KB expands to
    gigabytes), and only up to :data:`META_LIMIT` bytes."""
    from ruamel.yaml import YAML
    from ruamel.yaml.events import AliasEvent

    try:
        size = os.stat(mpath).st_size
        if size > META_LIMIT:
            raise ReaderError(
                f"{mpath}: metadata.yaml is {size} bytes, over relayid's limit of {META_LIMIT}"
            )
        with open(mpath, encoding="utf-8") as f:
            text = f.read(META_LIMIT + 1)
        yaml = YAML(typ="safe", pure=True)
        for ev in yaml.parse(text):  # the events first: an alias is refused before it expands
            if isinstance(ev, AliasEvent):
                raise ReaderError(
                    f"{mpath}: metadata.yaml uses a YAML alias (*{ev.anchor}); relayid reads"
                    " metadata without aliases (rosbag2 writes none)"
                )
        doc = yaml.load(text)
        info = doc["rosbag2_bagfile_information"]
        if not isinstance(info, dict):
            raise TypeError("not a mapping")
        return info
    except ReaderError:
        raise
    except Exception as err:
        line = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ReaderError(f"{mpath}: not a rosbag2 metadata.yaml ({line})") from err


def _decompress_zstd(data: bytes, path: str, limit: int) -> bytes:
    try:
        return inflate("zstd", data, limit=limit)
    except (InflateError, ImportError) as err:
        raise ReaderError(f"{path}: a zstd-compressed message {err}") from err


def _inflate_storage(fpath: str, tmp: str) -> tuple[str, bytes | None]:
    """A zstd-compressed storage file inflated, bounded (:mod:`.._inflate`): (the path of the
    SQLite file written in ``tmp``, None), or (``fpath``, the MCAP bytes)."""
    size = os.stat(fpath).st_size
    tpath = os.path.join(tmp, "storage.db3")
    head = bytearray()
    parts: list[bytes] = []
    out: Any = None

    def sink(block: bytes) -> None:
        nonlocal out
        if out is None and len(head) < 8:
            head.extend(block[: 8 - len(head)])
        if out is None and len(head) >= 8 and bytes(head) != MCAP_MAGIC:
            out = open(tpath, "wb")  # SQLite: a file for sqlite3, written as it inflates
            for p in parts:
                out.write(p)
            parts.clear()
        if out is None:
            parts.append(block)
        else:
            out.write(block)

    try:
        with open(fpath, "rb") as f:
            inflate_stream(f, size, sink)
    except (InflateError, ImportError) as err:
        raise ReaderError(f"{fpath}: the zstd storage file {err}") from err
    finally:
        if out is not None:
            out.close()
    if out is None and bytes(head) == MCAP_MAGIC:
        return fpath, b"".join(parts)
    if out is None:  # under 8 bytes: not a storage file
        with open(tpath, "wb") as dst:
            dst.write(b"".join(parts))
    return tpath, None


def _scan_storage(fpath: str, keep: set[str] | None, *, keep_first: bool, catalog: bool) -> Scan:
    """One storage file of a ROS 2 bag (``.db3``, ``.mcap``, or either compressed ``.zstd``)."""
    try:
        head = _magic(fpath)
    except OSError as err:
        raise ReaderError(f"{fpath}: cannot open ({err.strerror or err})") from err
    if head[:4] == b"\x28\xb5\x2f\xfd":  # zstd file compression
        with tempfile.TemporaryDirectory() as tmp:
            tpath, data = _inflate_storage(fpath, tmp)
            if data is not None:
                if catalog:
                    return mcap_catalog(fpath, data)
                return scan_mcap(fpath, keep, keep_first=keep_first, data=data)
            try:  # the messages name the input, not the temporary file
                scan = scan_sqlite(tpath, keep, keep_first=keep_first, counts_only=catalog)
            except ReaderError as err:
                raise ReaderError(str(err).replace(tpath, fpath)) from err
            scan.warnings = [
                Warning_(w.code, w.message.replace(tpath, fpath)) for w in scan.warnings
            ]
            return scan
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
    rel = _storage_names(bagdir, meta, warns)
    streams: list[Stream] = []
    file_expected: dict[str, int] = {}
    truncated = False
    paths = _storage_paths(bagdir, rel, warns)
    if rel and not paths:  # ("signal u has no samples" before)
        raise ReaderError(
            f"{bagdir}: the storage file{'s' if len(rel) > 1 else ''} listed in metadata.yaml "
            f"{'are' if len(rel) > 1 else 'is'} missing: {', '.join(rel[:3])}"
            + (", ..." if len(rel) > 3 else "")
        )
    for fpath in paths:
        scan = _scan_storage(fpath, keep, keep_first=keep_first, catalog=catalog)
        streams += scan.streams
        warns += scan.warnings
        truncated = truncated or scan.truncated
        for t, n in (scan.expected or {}).items():
            file_expected[t] = file_expected.get(t, 0) + n
    if str((meta or {}).get("compression_mode") or "").lower() == "message":
        _decompress_messages(streams, path)
    expected = dict(file_expected)
    if meta is not None:
        _merge_metadata_topics(meta, bagdir, streams, expected, warns)
    details = {
        "storage_files": len({os.path.normpath(r) for r in rel}),
        "storage": str((meta or {}).get("storage_identifier") or ""),
    }
    return Scan(streams, expected, warns, truncated, details)


def _storage_names(bagdir: str, meta: Mapping[str, Any] | None, warns: list[Warning_]) -> list[str]:
    """The storage files of a bag directory, as metadata.yaml lists them, else the ``.db3``,
    ``.mcap`` and ``.zstd`` files in it (with a ``no-metadata`` warning)."""
    if meta is not None:
        rel = [str(p) for p in _meta_list(meta, "relative_file_paths", warns, bagdir, str)]
        if not rel:
            rel = [str(f.get("path")) for f in _meta_list(meta, "files", warns, bagdir, dict)]
        return rel
    rel = sorted(n for n in os.listdir(bagdir) if n.endswith((".db3", ".mcap", ".zstd")))
    warns.append(
        Warning_(
            "no-metadata",
            f"{bagdir}: no metadata.yaml; read the storage files {', '.join(rel) or '(none)'}"
            " without counts to compare with",
        )
    )
    if not rel:
        raise ReaderError(f"{bagdir}: no metadata.yaml and no storage files")
    return rel


def _storage_paths(bagdir: str, rel: list[str], warns: list[Warning_]) -> list[str]:
    """The paths of the storage files that exist (``NAME.zstd`` for a compressed ``NAME``); a
    ``missing-file`` warning for each of the others, a ``duplicate-file`` warning for a file
    listed twice (read once).

    Raises
    ------
    ReaderError
        A name outside the bag folder (absolute, or through ``..``): nothing is read there.
    """
    paths: list[str] = []
    seen: set[str] = set()
    for name in rel:
        norm = os.path.normpath(name)
        if os.path.isabs(name) or norm == ".." or norm.startswith(".." + os.sep):
            raise ReaderError(
                f"{os.path.join(bagdir, 'metadata.yaml')}: storage file {name} is outside the"
                " bag folder; relayid reads only the files inside it"
            )
        if norm in seen:
            warns.append(
                Warning_(
                    "duplicate-file",
                    f"{bagdir}: storage file {name} is listed more than once in metadata.yaml;"
                    " read once",
                )
            )
            continue
        seen.add(norm)
        fpath = os.path.join(bagdir, norm)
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
        check_input(fpath)  # a FIFO or a device: refused before it is opened
        paths.append(fpath)
    return paths


def _decompress_messages(streams: list[Stream], path: str) -> None:
    """The payloads (and first messages) of a bag compressed per message, decompressed, within
    one budget for them all (:func:`~relayid.io._inflate.inflate_limit` of their total size:
    a thousand messages may not each inflate to the floor of 64 MiB)."""
    total = sum(len(p) for s in streams for p in (s.payloads or ()))
    total += sum(len(s.first) for s in streams if s.first is not None)
    budget = inflate_limit(total)

    def one(p: Any) -> bytes:
        nonlocal budget
        out = _decompress_zstd(bytes(p), path, budget)
        budget -= len(out)
        return out

    for s in streams:
        if s.payloads:
            s.payloads = [one(p) for p in s.payloads]
        if s.first is not None:
            s.first = one(s.first)


def _merge_metadata_topics(
    meta: Mapping[str, Any],
    bagdir: str,
    streams: list[Stream],
    expected: dict[str, int],
    warns: list[Warning_],
) -> None:
    """metadata.yaml's message counts into ``expected`` (the larger of it and the storage
    files'), and a stream without messages for each topic only metadata.yaml knows about."""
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


def read(path: str, roles: Mapping[str, str | None], opts: ReadOptions) -> Recording:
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


def list_signals(path: str, opts: ReadOptions) -> list[SignalSummary]:
    """Every numeric signal of a ROS 2 bag, with count, first/last time and median interval."""
    path = os.fspath(path)
    header = (opts.time_source or "log") == "header"
    scan = scan_ros2bag(path, None if header else set(), keep_first=True)
    fill_firsts(scan)
    return build_summaries(path, opts, scan)
