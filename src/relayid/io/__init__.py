"""Readers: every supported file becomes the same :class:`~relayid.records.Recording`.

Formats are detected by content, in a fixed order (ObsPy-style sniffing): a directory holding
``metadata.yaml`` (ROS 2 bag), the MCAP magic, ``#ROSBAG V2.0``, ``PAR1`` (Parquet), an Excel
workbook (a zip holding ``xl/workbook.xml``, or an OLE2 ``.xls``), then CSV.
``format=`` skips detection.  Each format lives in its own module with

* ``sniff(path) -> bool`` -- never raises, leaves no file open;
* ``read(path, roles, options) -> Recording`` -- ``roles`` maps ``"u"``/``"y"``/``"sp"`` to a
  signal name or None (None for ``u``/``y`` means: pick from the names, see :mod:`.roles`);
* ``list_signals(path, options) -> list[SignalSummary]``.

Heavy or optional imports happen inside the reader that needs them, never at package import.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from .._store import is_url, open_input, url_of
from ..errors import ReaderError, UnknownFormatError
from ..records import Recording
from ._base import (
    MCAP_MAGIC,
    PARQUET_MAGIC,
    ROSBAG1_MAGIC,
    SQLITE_MAGIC,
    BackgroundHash,
    Reader,
    ReadOptions,
    SignalSummary,
    check_input,
    file_sha256,
    read_bytes,
)

__all__ = [
    "FORMATS",
    "Format",
    "Reader",
    "ReadOptions",
    "SignalSummary",
    "detect_format",
    "read",
    "list_signals",
    "file_sha256",
    "BackgroundHash",
    "read_bytes",
]


@dataclass(frozen=True)
class Format:
    """One row of the reader table: the format's name, the module its reader lives in,
    ``load()``, which imports that module (only then) and returns its :class:`Reader`, and
    ``could_be(path, head)``: False when a file whose first 16 bytes are ``head`` cannot be
    of this format (its sniffer checks the same and more; a False spares loading the reader,
    and the ROS libraries, to ask it)."""

    name: str
    module: str
    load: Callable[[], Reader]
    could_be: Callable[[str, bytes], bool] = lambda _path, _head: True


def _starts_with(magic: bytes) -> Callable[[str, bytes], bool]:
    return lambda _path, head: head.startswith(magic)


def _ros2bag_file(path: str, head: bytes) -> bool:
    """A file of a ROS 2 bag: its ``metadata.yaml`` or an SQLite storage file."""
    return os.path.basename(path) == "metadata.yaml" or head.startswith(SQLITE_MAGIC)


def _workbook(path: str, head: bytes) -> bool:
    """An ``.xlsx`` (a zip) or an ``.xls`` (an OLE2 file)."""
    return head.startswith(b"PK\x03\x04") or head.startswith(b"\xd0\xcf\x11\xe0\xa1\xb1\x1a\xe1")


# One loader per format, each with a literal import, so that the table is visible to static
# tools and a reader's heavy imports happen only when that format is sniffed or read.


def _ros2bag() -> Reader:
    from .ros import bag2

    return bag2


def _mcap() -> Reader:
    from .ros import mcap

    return mcap


def _rosbag1() -> Reader:
    from .ros import bag1

    return bag1


def _parquet() -> Reader:
    from .tabular import parquet

    return parquet


def _excel() -> Reader:
    from .tabular import excel

    return excel


def _csv() -> Reader:
    from .tabular import csv

    return csv


#: format name -> :class:`Format`, in detection order.
FORMATS: dict[str, Format] = {
    f.name: f
    for f in (
        Format("ros2bag", "relayid.io.ros.bag2", _ros2bag, _ros2bag_file),
        Format("mcap", "relayid.io.ros.mcap", _mcap, _starts_with(MCAP_MAGIC)),
        Format("rosbag1", "relayid.io.ros.bag1", _rosbag1, _starts_with(ROSBAG1_MAGIC)),
        Format("parquet", "relayid.io.tabular.parquet", _parquet, _starts_with(PARQUET_MAGIC)),
        Format("excel", "relayid.io.tabular.excel", _excel, _workbook),
        Format("csv", "relayid.io.tabular.csv", _csv),
    )
}


def _reader(fmt: str) -> Reader:
    try:
        entry = FORMATS[fmt]
    except KeyError:
        raise UnknownFormatError(
            f"unknown format {fmt!r}; choose one of {', '.join(FORMATS)}"
        ) from None
    return entry.load()


def _candidates(p: str) -> list[str]:
    """The formats whose sniffer could recognise ``p`` (:attr:`Format.could_be`), in
    detection order; every format for a directory or a file that cannot be opened (the
    sniffers say no; the reader then says why)."""
    names = [n for n in FORMATS if n in URL_FORMATS] if is_url(p) else list(FORMATS)
    if not is_url(p) and os.path.isdir(p):
        return names
    try:
        with open_input(p) as f:
            head = f.read(16)
    except OSError:
        return names
    if is_url(p) and _ros2bag_file(p, head):
        raise ReaderError(
            f"{p}: a ROS 2 bag (SQLite .db3, metadata.yaml) is read from a local path only: copy"
            " its folder down first (from a URL relayid reads MCAP, ROS 1 bags, Parquet, CSV)"
        )
    return [name for name in names if FORMATS[name].could_be(p, head)]


#: the formats read from a URL (``s3://...``): one object each, read through fsspec (a ROS 2
#: bag -- a folder, SQLite files the library opens by path -- is read from a local path)
URL_FORMATS = ("mcap", "rosbag1", "parquet", "csv")


def _path(path: Any) -> str:
    """The text of a path or a URL, or the URL of an open fsspec file
    (:func:`relayid._store.url_of`)."""
    if not isinstance(path, (str, os.PathLike)):
        url = url_of(path)
        if url is not None:
            return url
    return str(os.fspath(path))


def _check_url_format(p: str, fmt: str) -> None:
    if is_url(p) and fmt not in URL_FORMATS:
        raise ReaderError(
            f"{p}: relayid reads {fmt} recordings from local paths only (from a URL: "
            f"{', '.join(URL_FORMATS)}); copy it down first"
        )


def detect_format(path: str | os.PathLike[str]) -> str:
    """The format of ``path`` by its content (not its name).

    Raises
    ------
    ReaderError
        The path does not exist, or is an empty file.
    UnknownFormatError
        No reader recognises the content.
    """
    p = _path(path)
    check_input(p)
    if not is_url(p) and os.path.isfile(p) and os.path.getsize(p) == 0:
        raise ReaderError(f"{p}: the file is empty")
    for fmt in _candidates(p):
        sniff = _reader(fmt).sniff
        try:
            if sniff(p):
                return fmt
        except Exception:  # a sniffer must never raise; treat as "not mine"
            continue
    raise UnknownFormatError(
        f"{p}: not a recording relayid can read (CSV, Parquet, Excel, MCAP, ROS bag)"
    )


def read(
    path: str | os.PathLike[str] | Any,
    *,
    u: str | None = None,
    y: str | None = None,
    sp: str | None = None,
    format: str | None = None,
    options: ReadOptions | None = None,
    y0_from: str | None = None,
    **option_kwargs: Any,
) -> Recording:
    """Read the relay-test signals of one recording.

    Parameters
    ----------
    path : file, ROS 2 bag directory, URL or open fsspec file
        A URL (``s3://bucket/x.parquet``, any fsspec protocol) is read through fsspec: Parquet
        by range requests, CSV streamed, MCAP by range requests (its chunk index), a ROS 1 bag read
        once into memory (:mod:`relayid._store`).
    u, y, sp : str or None
        Names of the controller output, the measurement and (optional) the setpoint: a column, a
        tag of a long export, or ``/topic.field``.  With ``u``/``y`` None the names are picked
        when unambiguous (``u``/``y``, ``OP``/``PV``, ``MV``/``CV`` ...); otherwise the error lists
        the candidates.
    y0_from : str or None
        An ambient signal (role ``ambient``): what ``y`` settles to with no input (a heater's
        room temperature), the baseline ``y0`` of a test with ``u0 = 0``.
    format : str or None
        One of :data:`FORMATS`; None detects it from the content.
    options, **option_kwargs
        :class:`ReadOptions`, or its fields as keywords.

    Raises
    ------
    ReaderError, UnknownFormatError, SignalNotFoundError
    """
    p = _path(path)
    if format is not None:  # (detect_format checks the input first)
        check_input(p)
    opts = options or ReadOptions(**option_kwargs)
    check_timezone(opts.timezone, p)
    fmt = format or detect_format(p)
    _check_url_format(p, fmt)
    roles: dict[str, str | None] = {"u": u, "y": y, "sp": sp}
    if y0_from is not None:
        roles["ambient"] = y0_from
    rec = _reader(fmt).read(p, roles, opts)
    if opts.timezone is not None and rec.zone != opts.timezone:
        # the zone asked for is the zone shown, also for times the file gives with a zone
        import dataclasses

        rec = dataclasses.replace(rec, zone=opts.timezone)
    return rec


def check_timezone(zone: str | None, path: str) -> None:
    """Refuse an unknown ``--timezone`` (with one line naming the file), also for a file
    whose times carry their own zone.

    Raises
    ------
    ReaderError
    """
    if zone is None:
        return
    from .._zones import zone_of

    try:
        zone_of(zone)
    except ValueError as err:
        raise ReaderError(f"{path}: {err} (--timezone)") from None


def list_signals(
    path: str | os.PathLike[str], *, format: str | None = None, options: ReadOptions | None = None
) -> list[SignalSummary]:
    """Every signal the file offers, with sample count, first/last time and median interval."""
    p = _path(path)
    check_input(p)
    opts = options or ReadOptions()
    check_timezone(opts.timezone, p)
    fmt = format or detect_format(p)
    _check_url_format(p, fmt)
    return _reader(fmt).list_signals(p, opts)
