"""What every reader shares: the options, the signal summary, the file hash, and the
:class:`Reader` protocol that each format's ``sniff``/``read``/``list_signals`` satisfy.

Nothing here imports a heavy module; the readers import from here (never from
:mod:`relayid.io` itself), so that the package and its readers form no import cycle.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

from .._store import check_object, is_url, read_all
from ..errors import ReaderError
from ..records import Recording

__all__ = [
    "ReadOptions",
    "SignalSummary",
    "SignalList",
    "OtherTopic",
    "Reader",
    "Sniff",
    "ReadFn",
    "ListSignals",
    "file_sha256",
    "BackgroundHash",
    "read_bytes",
    "check_input",
]


#: the first bytes of the binary formats: a file that does not start so is not of that format
#: (relayid.io.detect_format then does not load that format's reader)
MCAP_MAGIC = b"\x89MCAP0\r\n"
ROSBAG1_MAGIC = b"#ROSBAG V2.0\n"
SQLITE_MAGIC = b"SQLite format 3\x00"
PARQUET_MAGIC = b"PAR1"


@dataclass(frozen=True)
class ReadOptions:
    """Options that change how a file is read (the CLI's ``--sample-time`` etc.).

    Parameters
    ----------
    sample_time : float or None [s]
        For files without a time column: the sample interval.
    timezone : str or None
        IANA zone (``"Europe/Amsterdam"``) of naive local timestamps.
    time_source : ``"log"`` or ``"header"``
        MCAP/ROS: message log time, or ``header.stamp``.
    time_column, tag_column, value_column, quality_column : str or None
        Override layout detection of CSV/Parquet exports.
    defer_hash : bool
        CSV/Parquet: start the file's SHA-256 after the parse and leave it computing in a
        thread (``source.sha256`` None, ``source.resolved()`` joins it), so that it runs
        beside the single-threaded stages after the read instead of beside pyarrow's parser
        threads.  ``analyze_file`` does this; the other formats hash as they read.
    """

    sample_time: float | None = None
    timezone: str | None = None
    time_source: str = "log"
    time_column: str | None = None
    tag_column: str | None = None
    value_column: str | None = None
    quality_column: str | None = None
    defer_hash: bool = False


@dataclass(frozen=True)
class SignalSummary:
    """One signal a file offers, for ``relayid signals``."""

    name: str
    type: str  # e.g. "float64", "column", "tag"
    count: int
    first_s: float | None  # [s] from the file's epoch
    last_s: float | None
    median_interval_s: float | None
    first_time: str | None = None  # ISO 8601 UTC, where the file has absolute times

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "type": self.type,
            "count": self.count,
            "first_s": self.first_s,
            "last_s": self.last_s,
            "median_interval_s": self.median_interval_s,
            "first_time": self.first_time,
        }


@dataclass(frozen=True)
class OtherTopic:
    """A topic of a recording that offers no signal relayid can analyse, and why."""

    name: str
    type: str
    count: int | None  # messages
    reason: str

    def to_dict(self) -> dict[str, Any]:
        d = {"topic": self.name, "type": self.type, "messages": self.count}
        return {**d, "reason": self.reason}


class SignalList(list[SignalSummary]):
    """What ``list_signals`` returns: the signals (a list), with the reader's ``warnings``
    (:class:`~relayid.records.Warning_`: samples dropped, damage read past) and, for the
    message formats, the topics that offer no analysable signal (``other``; None where the
    reader does not say)."""

    def __init__(
        self,
        items: Any = (),
        warnings: Any = (),
        other: list[OtherTopic] | None = None,
    ) -> None:
        super().__init__(items)
        self.warnings: list[Any] = list(warnings)
        self.other = other


class Sniff(Protocol):
    """``sniff(path) -> bool``: never raises, leaves no file open."""

    def __call__(self, path: str, /) -> bool: ...


class ReadFn(Protocol):
    """``read(path, roles, opts) -> Recording``: ``roles`` maps ``"u"``/``"y"``/``"sp"`` to a
    signal name or None (None for ``u``/``y``: pick from the names, see :mod:`relayid.io.roles`)."""

    def __call__(
        self, path: str, roles: Mapping[str, str | None], opts: ReadOptions, /
    ) -> Recording: ...


class ListSignals(Protocol):
    """``list_signals(path, opts) -> list[SignalSummary]``."""

    def __call__(self, path: str, opts: ReadOptions, /) -> list[SignalSummary]: ...


class Reader(Protocol):
    """One format's reader: a module with these three functions (``relayid.io.tabular.csv``),
    or the entry the reader table in :mod:`relayid.io` builds from a module's functions."""

    def sniff(self, path: str, /) -> bool: ...

    def read(
        self, path: str, roles: Mapping[str, str | None], opts: ReadOptions, /
    ) -> Recording: ...

    def list_signals(self, path: str, opts: ReadOptions, /) -> list[SignalSummary]: ...


def _not_regular(mode: int) -> str:
    import stat

    return "a FIFO" if stat.S_ISFIFO(mode) else "a device or socket"


def check_input(p: str) -> None:
    """A recording is a regular file or a folder (a ROS 2 bag): a FIFO or a device would block
    the reader, or never end (``/dev/zero``).  In a folder (or beside its ``metadata.yaml``)
    every file is checked so, listed in metadata.yaml or not (the file hash reads them all),
    by ``stat`` alone: nothing is opened.

    Raises
    ------
    ReaderError
        The path does not exist, or it or a file in its folder is neither a file nor a folder.
    """
    import stat

    if is_url(p):  # an object on a store: one HEAD request (exists, not a prefix, not empty)
        check_object(p)
        return
    try:
        mode = os.stat(p).st_mode
    except FileNotFoundError:
        raise ReaderError(f"{p}: no such file or directory") from None
    except OSError as err:
        raise ReaderError(f"{p}: cannot open ({err.strerror or err})") from None
    if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        raise ReaderError(
            f"{p}: is {_not_regular(mode)}, not a recording file; relayid reads regular files"
        )
    if stat.S_ISDIR(mode):
        _check_tree(p)
    elif os.path.basename(p) == "metadata.yaml":
        _check_tree(os.path.dirname(p) or ".")


def _check_tree(folder: str) -> None:
    """Every file under ``folder`` (links followed) is a regular file."""
    import stat

    for root, _dirs, files in os.walk(folder):
        for name in files:
            fp = os.path.join(root, name)
            try:
                mode = os.stat(fp).st_mode
            except OSError:
                continue  # a dangling link: not read (a listed one is a missing-file warning)
            if not stat.S_ISREG(mode):
                raise ReaderError(
                    f"{fp}: is {_not_regular(mode)} inside the folder {folder}; relayid reads"
                    " regular files only (remove it)"
                )


def file_sha256(path: str | os.PathLike[str]) -> str:
    """SHA-256 of a file, or of a directory's files (sorted by relative path).

    Raises
    ------
    ReaderError
        A FIFO or a device (checked by ``stat`` before anything is opened).
    """
    p = os.fspath(path)
    h = hashlib.sha256()
    if os.path.isdir(p):
        for root, _dirs, files in sorted(os.walk(p)):
            for name in sorted(files):
                fp = os.path.join(root, name)
                h.update(os.path.relpath(fp, p).encode())
                _hash_file(fp, h)
    else:
        _hash_file(p, h)
    return h.hexdigest()


def read_bytes(path: str) -> Any:
    """The file's bytes, memory-mapped read-only (``mmap``: indexing, slicing and
    ``struct.unpack_from`` as on ``bytes``; only the pages a reader touches are read, so a
    10 GB file of which the records use a few MB costs a few MB).  A one-line
    :class:`ReaderError` when it cannot be opened or is empty."""
    import mmap

    if is_url(path):  # an object on a store: read once, into memory (nothing on disk)
        return read_all(path)
    try:
        with open(path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            if size == 0:
                raise ReaderError(f"{path}: the file is empty")
            return mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
    except OSError as err:
        if isinstance(err, ReaderError):
            raise
        raise ReaderError(f"{path}: cannot open ({err.strerror or err})") from err


class BackgroundHash:
    """:func:`file_sha256` of ``path`` in a thread (hashlib and file reads release the GIL),
    so the hash for :class:`~relayid.records.SourceInfo` costs little wall time next to
    parsing or decoding.  ``result()`` joins and raises a :class:`ReaderError` on failure.

    An object on a store (a URL) is not hashed: that would read every byte of a file whose
    reader fetched a few ranges of it; ``result()`` is None (the store's ETag identifies the
    version, :func:`relayid._store.object_info`)."""

    def __init__(self, path: str) -> None:
        import threading

        self.path = path
        self._value: str | None = None
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None
        if is_url(path):
            return
        self._thread = threading.Thread(target=self._run, name="relayid-sha256", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        try:
            self._value = file_sha256(self.path)
        except BaseException as err:  # re-raised in result()
            self._error = err

    def result(self) -> str | None:
        if self._thread is None:
            return None
        self._thread.join()
        if self._error is not None:
            raise ReaderError(f"{self.path}: cannot read the file ({self._error})") from self._error
        assert self._value is not None
        return self._value


def _hash_file(path: str, h: Any) -> None:
    import stat

    mode = os.stat(path).st_mode
    if not stat.S_ISREG(mode):  # stat first: a FIFO would block the open, /dev/zero never end
        raise ReaderError(f"{path}: is {_not_regular(mode)}; relayid hashes regular files only")
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
