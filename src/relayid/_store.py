"""Inputs and outputs by URL (``s3://``, ``gs://``, ``az://``/``abfs://``, ``file://``, any
fsspec protocol), through :mod:`fsspec` and the store's own package (``s3fs``, ``gcsfs``,
``adlfs``: the extras ``relayid[s3]``, ``[gcs]``, ``[azure]``).

What the readers see is a seekable file: Parquet is read by range requests (pyarrow asks for the
footer, then for the column chunks of the row groups it needs), CSV is streamed in blocks, MCAP
by range requests too (:func:`read_range`: the footer and summary, then only the chunks that
hold the topics read; the small records between chunks through fsspec's block cache,
:func:`open_input` with ``blocks``), falling back to one sequential read into memory
(:func:`read_all`) where the file's summary cannot say where the messages are.  Nothing is
written to local disk.  Credentials come from the store package's standard chain (environment,
profile, instance role) and fsspec's configuration (``FSSPEC_S3_ENDPOINT_URL``, ``~/.config/
fsspec``): relayid never holds, prints or pickles them -- a task carries the URL alone.

Writing (:func:`write_bytes`) is atomic on the store: an object store's PUT is (a reader sees the
old object or the new one, never part of one), and on other filesystems the bytes go to a
temporary name that is then moved over the final one.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from .errors import MissingExtraError, ReaderError

__all__ = [
    "ObjectInfo",
    "bytes_read",
    "check_object",
    "filesystem",
    "glob_objects",
    "is_url",
    "join",
    "list_objects",
    "object_info",
    "open_input",
    "read_all",
    "read_range",
    "size_of",
    "remove",
    "url_of",
    "write_bytes",
]

_URL = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]+://")
#: protocols whose PUT is atomic (no temporary key and move needed)
_OBJECT_STORES = frozenset({"s3", "s3a", "gs", "gcs", "az", "abfs", "abfss", "adl"})
#: the package each protocol needs, for the one-line error when it is missing
_EXTRA = {"s3": "s3", "s3a": "s3", "gs": "gcs", "gcs": "gcs", "az": "azure", "abfs": "azure"}
_PACKAGE = {"s3": "s3fs", "gcs": "gcsfs", "azure": "adlfs"}
#: the largest object read into memory whole (an MCAP without index, a ROS 1 bag)
MAX_WHOLE = 1 << 31

#: filesystems of the fsspec files handed to :func:`relayid.read` (their options, such as an
#: endpoint, carry over to the URL's later opens in this process)
_GIVEN: dict[str, Any] = {}
#: what the store said of each object when last asked (:func:`object_info`, at the start of
#: every read): the read's opens take it (size, ETag) instead of asking again
_DETAILS: dict[str, dict[str, Any]] = {}
#: the bytes fetched from stores by this process (:func:`bytes_read`)
_FETCHED = [0]


def is_url(p: object) -> bool:
    """True for ``scheme://...`` text (a Windows drive letter ``C:\\`` is not a URL)."""
    return isinstance(p, str) and bool(_URL.match(p))


def url_of(f: Any) -> str | None:
    """The URL of an fsspec file (an ``AbstractBufferedFile`` or an ``OpenFile``), None for
    anything else; its filesystem is kept for later opens of that URL."""
    fs, path = getattr(f, "fs", None), getattr(f, "path", None)
    if fs is None or not isinstance(path, str) or not hasattr(fs, "unstrip_protocol"):
        return None
    url = str(fs.unstrip_protocol(path))
    _GIVEN[url] = fs
    return url


def _protocol(url: str) -> str:
    return url.split("://", 1)[0].lower()


def filesystem(url: str) -> tuple[Any, str]:
    """``(fsspec filesystem, path on it)`` of ``url``.

    Raises
    ------
    MissingExtraError
        fsspec or the protocol's package is not installed (the message names the extra).
    ReaderError
        An unknown protocol.
    """
    try:
        import fsspec
        from fsspec.core import url_to_fs
    except ImportError as err:
        raise MissingExtraError(
            f"{url}: reading URLs needs fsspec: pip install 'relayid[s3]' (or [gcs], [azure])"
        ) from err
    if url in _GIVEN:
        fs = _GIVEN[url]
        return fs, fs._strip_protocol(url)
    proto = _protocol(url)
    try:
        fs, path = url_to_fs(url)
    except ImportError as err:
        extra = _EXTRA.get(proto)
        pkg = _PACKAGE.get(extra or "", "its fsspec package")
        hint = f"pip install 'relayid[{extra}]'" if extra else f"install {pkg}"
        raise MissingExtraError(f"{url}: {proto}:// needs {pkg}: {hint}") from err
    except ValueError as err:
        known = ", ".join(sorted(p for p in fsspec.available_protocols() if len(p) < 6)[:12])
        raise ReaderError(f"{url}: unknown protocol {proto!r} (fsspec knows {known}, ...)") from err
    return fs, path


def _why(err: BaseException) -> str:
    """One line of a store error (never its credentials: botocore's messages hold none)."""
    if isinstance(err, FileNotFoundError):
        return "no such object"
    if isinstance(err, PermissionError):
        return "access denied"
    s = " ".join(str(err).split())
    return s[:200] if s else type(err).__name__


@dataclass(frozen=True)
class ObjectInfo:
    """What the store says of an object without reading it: its URL, size and version
    (the ETag, generation or modification time, whichever the store has)."""

    url: str
    size: int
    etag: str | None
    directory: bool = False


def _info(url: str, d: dict[str, Any]) -> ObjectInfo:
    tag = d.get("ETag") or d.get("etag") or d.get("generation") or d.get("version_id")
    if tag is None:
        mt = d.get("LastModified") or d.get("mtime") or d.get("last_modified") or d.get("created")
        tag = f"mtime:{mt}" if mt is not None else None
    kind = d.get("type")
    return ObjectInfo(
        url,
        int(d.get("size") or 0),
        None if tag is None else str(tag).strip('"'),
        directory=kind == "directory",
    )


def object_info(url: str) -> ObjectInfo:
    """The object's size and version (one HEAD request).

    Raises
    ------
    ReaderError
        No such object, no access, the store cannot be reached (one line naming the URL).
    """
    fs, path = filesystem(url)
    try:
        fs.invalidate_cache(path)  # a long-lived worker's listing cache may be of an old object
        details = fs.info(path)
    except Exception as err:
        raise ReaderError(f"{url}: cannot open ({_why(err)})") from None
    if len(_DETAILS) > 1024:
        _DETAILS.clear()
    _DETAILS[url] = dict(details)
    return _info(url, details)


def check_object(url: str) -> ObjectInfo:
    """:func:`object_info` of an input, refused when it is a prefix (a folder) or empty."""
    info = object_info(url)
    if info.directory:
        raise ReaderError(
            f"{url}: is a prefix (a folder), not an object; relayid batch reads every recording"
            " under it"
        )
    if info.size == 0:
        raise ReaderError(f"{url}: the file is empty")
    return info


def list_objects(prefix: str) -> Iterator[ObjectInfo]:
    """Every object under ``prefix`` (recursively, sorted by URL; hidden names, those starting
    with ``.``, left out), each with its size and version from the listing itself (no request
    per object)."""
    fs, path = filesystem(prefix)
    proto = _protocol(prefix)
    try:
        fs.invalidate_cache(path)
        found = fs.find(path, detail=True)
    except Exception as err:
        raise ReaderError(f"{prefix}: cannot list ({_why(err)})") from None
    base = path.rstrip("/")
    for p in sorted(found):
        rel = p[len(base) :].lstrip("/") if p.startswith(base) else p
        if any(part.startswith(".") for part in rel.split("/")):
            continue
        d = found[p]
        if d.get("type") == "directory":
            continue
        yield _info(f"{proto}://{p}" if proto != "file" else f"file://{p}", d)


def glob_objects(pattern: str) -> list[ObjectInfo]:
    """The objects and prefixes whose names match the fsspec glob ``pattern`` (``*``, ``?``,
    ``[...]``, ``**``), sorted by URL, hidden names (starting with ``.``) left out, each with its
    size and version from the listing."""
    fs, path = filesystem(pattern)
    proto = _protocol(pattern)
    try:
        fs.invalidate_cache()
        found = fs.glob(path, detail=True)
    except Exception as err:
        raise ReaderError(f"{pattern}: cannot list ({_why(err)})") from None
    out = []
    for p in sorted(found):
        if p.rstrip("/").rsplit("/", 1)[-1].startswith("."):
            continue
        out.append(_info(f"{proto}://{p}", found[p]))
    return out


def open_input(path: str, *, blocks: int | None = None) -> Any:
    """A binary file for reading: the local file, or the object at a URL as a seekable fsspec
    file whose every read is one range request of its own size, with no read-ahead: the
    sniffers ask for a few bytes, the CSV head for 64 KiB, pyarrow for whole column chunks
    (Parquet) or 1 MiB blocks (CSV).  With ``blocks``: through fsspec's block cache of blocks of
    that size instead (many small reads near each other: one request per block, kept).

    Raises
    ------
    OSError (``ReaderError``)
        The object cannot be opened (one line naming the URL).
    """
    if not is_url(path):
        return open(path, "rb")
    fs, p = filesystem(path)
    details = _DETAILS.get(path)
    extra = {"size": int(details["size"])} if details and "size" in details else {}
    try:
        if blocks:
            extra["block_size"] = blocks
        f = fs.open(p, "rb", cache_type=_cache(bool(blocks)), **extra)
        if extra:  # (s3fs asks for them at the first read: its reads are pinned to the ETag)
            f.details = details
    except Exception as err:
        raise ReaderError(f"{path}: cannot open ({_why(err)})") from None
    return f


_CACHES: list[str] = []


def _cache(blocks: bool = False) -> str:
    """The name of the fsspec cache of an input file, registered on first use: fsspec's
    pass-through cache (or, ``blocks``, its block cache), counting the bytes it fetches into
    :func:`bytes_read` (fsspec's own counters go with the file when it is closed)."""
    if not _CACHES:
        from fsspec.caching import BaseCache, BlockCache, register_cache

        def counted(fetcher: Any) -> Any:
            def fetch(start: int, end: int) -> bytes:
                out: bytes = fetcher(start, end)
                _FETCHED[0] += len(out)
                return out

            return fetch

        class _Exact(BaseCache):  # type: ignore[misc]
            name = "relayid-exact"

            def __init__(self, blocksize: int, fetcher: Any, size: int) -> None:
                super().__init__(blocksize, counted(fetcher), size)

        class _Blocks(BlockCache):  # type: ignore[misc]
            name = "relayid-blocks"

            def __init__(self, blocksize: int, fetcher: Any, size: int, maxblocks: int = 32):
                super().__init__(blocksize, counted(fetcher), size, maxblocks)

        register_cache(_Exact, clobber=True)
        register_cache(_Blocks, clobber=True)
        _CACHES.extend([_Exact.name, _Blocks.name])
    return _CACHES[1 if blocks else 0]


def size_of(url: str) -> int:
    """The object's size as the store said at the start of this read (asked if not yet)."""
    d = _DETAILS.get(url)
    if d and "size" in d:
        return int(d["size"])
    return check_object(url).size


def read_range(f: Any, url: str, start: int, end: int) -> bytes:
    """``[start, end)`` of ``url`` opened as ``f`` by :func:`open_input` (one range request of
    that size without ``blocks``), exactly, or a :class:`ReaderError` naming the URL."""
    try:
        f.seek(start)
        data = bytes(f.read(end - start))
    except Exception as err:
        raise ReaderError(f"{url}: cannot read ({_why(err)})") from None
    if len(data) != end - start:
        raise ReaderError(f"{url}: cannot read (the object is shorter than it was)")
    return data


def version(url: str) -> tuple[str, int, str] | None:
    """``(url, size, ETag)`` as the store said at the start of this read, None if not asked
    (a cache key that changes when the object is replaced)."""
    d = _DETAILS.get(url)
    if not d:
        return None
    return url, int(d.get("size") or 0), str(d.get("ETag") or d.get("etag") or "")


def bytes_read() -> int:
    """The bytes this process has fetched from stores (by URL) so far."""
    return _FETCHED[0]


def read_all(url: str, limit: int = MAX_WHOLE) -> bytes:
    """The whole object at ``url`` in memory (one sequential read; nothing on disk).

    Raises
    ------
    ReaderError
        Cannot be read, empty, or larger than ``limit`` (:data:`MAX_WHOLE`: an MCAP object).
    """
    info = check_object(url)
    if info.size > limit:
        what = f"{limit >> 30} GiB" if limit == MAX_WHOLE else f"{limit} bytes"
        raise ReaderError(
            f"{url}: {info.size} bytes, over the {what} relayid reads whole into memory"
        )
    fs, p = filesystem(url)
    try:
        data = bytes(fs.cat_file(p))
    except Exception as err:
        raise ReaderError(f"{url}: cannot read ({_why(err)})") from None
    _FETCHED[0] += len(data)
    return data


def join(base: str, rel: str) -> str:
    """``base/rel`` for a URL prefix (``rel``: ``/``-separated, never ``..``)."""
    if ".." in rel.split("/"):
        raise ValueError(f"{rel}: a path outside {base}")
    return base.rstrip("/") + "/" + rel.lstrip("/")


def write_bytes(url: str, data: bytes) -> None:
    """Put ``data`` at ``url`` atomically: one PUT on an object store; a temporary name moved
    over the final one elsewhere (``file://``, ``memory://``, ...).

    Raises
    ------
    OSError
        The store refused it (the message names the URL).
    """
    fs, p = filesystem(url)
    try:
        if _protocol(url) in _OBJECT_STORES:
            fs.pipe_file(p, data)
            return
        parent = p.rsplit("/", 1)[0] if "/" in p else ""
        tmp = (parent + "/" if parent else "") + f".tmp-{os.getpid()}-{os.urandom(4).hex()}"
        if parent:
            fs.makedirs(parent, exist_ok=True)
        fs.pipe_file(tmp, data)
        fs.mv(tmp, p)
    except Exception as err:
        raise OSError(f"{url}: cannot write ({_why(err)})") from None


def remove(url: str) -> None:
    """Delete the object at ``url`` if it is there (never raises)."""
    try:
        fs, p = filesystem(url)
        fs.rm_file(p)
    except Exception:
        pass
