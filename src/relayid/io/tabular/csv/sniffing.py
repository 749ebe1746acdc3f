"""The CSV dialect: encoding, delimiter, decimal mark, header and title rows, sniffed from
the head of the file (:func:`dialect`), and :func:`sniff`."""

from __future__ import annotations

import csv as _csv
import os
import re
from dataclasses import dataclass, field

from ...._store import is_url, open_input
from ...._store import version as store_version
from ....errors import ReaderError
from ..times import STYLES
from ..values import STATE_BY_KEY

_HEAD = 1 << 16
_MAX_HEAD = 1 << 26  # a header line may be read up to this long
_MAX_BLOCK = 1 << 28  # pyarrow's block: a line (a junk line of 2 MB) must fit in one
_MAX_LINES = 400  # lines of the head looked at; a longer run of equal lines is the data
_DELIMS = (",", ";", "\t", "|")
_COMMA_NUM = re.compile(r"^[+-]?\d+,\d+([eE][+-]?\d+)?$")
_DOT_NUM = re.compile(r"^[+-]?\d*\.\d+([eE][+-]?\d+)?$")
_ANY_NUM = re.compile(r"^[+-]?(\d+([.,]\d*)?|[.,]\d+)([eE][+-]?\d+)?$")


@dataclass
class Dialect:
    """What :func:`dialect` found out about a CSV file."""

    encoding: str
    delimiter: str
    decimal: str
    skip_rows: int  # physical lines before the header (or before the first data row)
    junk_before: int  # non-blank lines among them
    header: bool
    names: list[str]
    time_like: dict[str, bool] = field(default_factory=dict)
    units: list[str] | None = None  # a units row under the header ("s", "%", "degC" ...)
    data_start: int | None = None  # physical lines before the first data row, with a units row


def _decode(head: bytes, complete: bool) -> tuple[str, str]:
    if head.startswith((b"\xff\xfe\x00\x00", b"\x00\x00\xfe\xff")):  # (before UTF-16's)
        if not complete:
            head = head[: len(head) - len(head) % 4]
        return "utf-32", head.decode("utf-32", errors="replace")
    if head.startswith((b"\xff\xfe", b"\xfe\xff")):
        if not complete:
            head = head[: len(head) - len(head) % 2]
        return "utf-16", head.decode("utf-16", errors="replace")
    if b"\x00" in head:
        raise UnicodeError("binary")
    body = head[3:] if head.startswith(b"\xef\xbb\xbf") else head
    try:
        return "utf8", body.decode("utf-8")
    except UnicodeDecodeError as err:
        if not complete and err.start >= len(body) - 4:
            return "utf8", body[: err.start].decode("utf-8")
        return "latin-1", body.decode("latin-1")


def _fields(line: str, delim: str) -> list[str]:
    try:
        return next(_csv.reader([line], delimiter=delim))
    except (StopIteration, _csv.Error):
        return [line]


_CACHE: dict[tuple[str, int, int | str], Dialect] = {}


def dialect(path: str, *, strict: bool = True) -> Dialect:
    """Sniff the encoding, delimiter, decimal mark and header line of a CSV file (cached by
    path, size and modification time, so sniffing then reading costs one sniff).

    Raises
    ------
    ReaderError
        Unreadable, not text, empty, or no line with two or more fields.
    """
    try:
        if is_url(path):  # its size and ETag as the store said at the start of this read
            key: tuple[str, int, int | str] | None = store_version(path)
        else:
            st = os.stat(path)
            key = (os.path.abspath(path), st.st_size, st.st_mtime_ns)
    except OSError:
        key = None
    d = _CACHE.get(key) if key is not None else None
    if d is None:
        d = _dialect(path)
        if key is not None:
            if len(_CACHE) > 32:
                _CACHE.clear()
            _CACHE[key] = d
    named = [n for n in d.names if n]
    if strict and d.header and len(set(named)) != len(named):
        dup = sorted({n for n in named if named.count(n) > 1})
        raise ReaderError(f"{path}: duplicate column names in the header: {', '.join(dup)}")
    return d


def _dialect(path: str) -> Dialect:
    """Sniff the encoding, delimiter, decimal mark and header line of a CSV file.

    Raises
    ------
    ReaderError
        Unreadable, not text, empty, or no line with two or more fields.
    """
    encoding, lines = _head_lines(path)
    nonblank = [i for i, ln in enumerate(lines) if ln.strip()]
    if not nonblank:
        raise ReaderError(f"{path}: the file has no data (only blank lines)")
    best = _biggest_block(lines, nonblank)
    if best is None:
        raise ReaderError(
            f"{path}: no line with two or more fields separated by , ; tab or |; not a CSV export"
        )
    cells, ncols, neg_i, delim = best
    hi, block = _data_block(lines, nonblank, -neg_i, delim, ncols, cells // ncols)
    has_header, names, data, units, data_start = header_rows(block, nonblank, hi, ncols)
    return Dialect(
        encoding=encoding,
        delimiter=delim,
        decimal=_decimal_mark(delim, data),
        skip_rows=hi,
        junk_before=sum(1 for i in nonblank if i < hi),
        header=has_header,
        names=names,
        time_like=_time_like(names, data),
        units=units,
        data_start=data_start,
    )


def _head_lines(path: str) -> tuple[str, list[str]]:
    """The encoding and the complete lines of the file's first ``_HEAD`` bytes (at most
    ``_MAX_LINES``, no trailing empty line)."""
    size = _HEAD
    try:
        with open_input(path) as f:
            head = f.read(size + 1)
            # a header longer than the head (12,000 columns): read on until two lines end in
            # it (a cut header gave a false "duplicate column names")
            while len(head) > size and head.count(b"\n", 0, size) < 2 and size < _MAX_HEAD:
                head += f.read(size)
                size *= 2
    except OSError as err:
        raise ReaderError(f"{path}: cannot open ({err.strerror or err})") from err
    complete = len(head) <= size
    head = head[:size]
    try:
        encoding, text = _decode(head, complete)
    except UnicodeError as err:
        raise ReaderError(f"{path}: not a text (CSV) file") from err
    lines = re.split(r"\r\n|\n|\r", text)
    if not complete and len(lines) > 1:
        lines = lines[:-1]  # a partial last line
    if lines and lines[-1] == "":
        lines = lines[:-1]
    return encoding, lines[:_MAX_LINES]


def _biggest_block(lines: list[str], nonblank: list[int]) -> tuple[int, int, int, str] | None:
    """``(cells, nfields, -index, delimiter)`` of the biggest block (lines x fields) of
    consecutive non-blank lines with the same number (2 or more) of fields, over the
    delimiters; the first such block on a tie; ``None`` if no line has two fields."""
    best: tuple[int, int, int, str] | None = None  # (cells, nfields, -index, delim)
    for delim in _DELIMS:
        counts = {i: len(_fields(lines[i], delim)) if delim in lines[i] else 1 for i in nonblank}
        run_from: dict[int, int] = {}
        nxt_count, nxt_run = -1, 0
        for i in reversed(nonblank):
            c = counts[i]
            run = 1 + nxt_run if c == nxt_count else 1
            run_from[i] = run
            nxt_count, nxt_run = c, run
        for i in nonblank:
            c = counts[i]
            if c < 2:
                continue
            cand = (run_from[i] * c, c, -i, delim)  # the biggest block of equal rows: the data
            if best is None or cand[:3] > best[:3]:
                best = cand
    return best


def _data_block(
    lines: list[str], nonblank: list[int], hi: int, delim: str, ncols: int, run: int
) -> tuple[int, list[list[str]]]:
    """The index of the block's first line (the header, if any) and the block's rows split
    into fields (title rows at its top left out, :func:`title_rows`)."""
    block = [_fields(lines[i], delim) for i in nonblank if i >= hi][:run]
    titles = title_rows(block)
    if titles:
        hi = [i for i in nonblank if i >= hi][titles]
        block = block[titles:]
    if len(block) > 1 and _like(_kinds(block[0]), _kinds(block[1])):
        # the block starts with data: a junk row (a wrong number of fields) cut the data in
        # the head; the data and the header go on above it
        hi = _data_top(lines, nonblank, hi, delim, ncols, _kinds(block[1]))
        block = [_fields(lines[i], delim) for i in nonblank if i >= hi]
        block = [r for r in block if len(r) == ncols]
    return hi, block


def title_rows(block: list[list[str]]) -> int:
    """How many rows at the top of a block are titles above the header, not the header: a
    title (``PI DataLink export;;``, ``Server: PISRV01;;``) has text in its first field, fewer
    non-empty fields than the rows below it and only empty ones after its last text; the
    header under the titles holds text.  (A header with an unnamed first column,
    ``;TIC101.OP;TIC101.PV``, is not a title.)"""

    def filled(row: list[str]) -> int:
        return sum(1 for f in row if f.strip())

    k = 0
    while k + 2 < len(block):
        row = block[k]
        below = max(filled(r) for r in block[k + 1 : k + 6])
        n = filled(row)
        packed = all(f.strip() for f in row[:n]) and n >= 1
        text = "x" in _kinds(row)
        if not (packed and text and n < below):
            break
        k += 1
    if k and "x" not in _kinds(block[k]):
        return 0  # no header under them: the first row stays the header, as before
    return k


def header_rows(
    block: list[list[str]], nonblank: list[int], hi: int, ncols: int
) -> tuple[bool, list[str], list[list[str]], list[str] | None, int | None]:
    """``(has_header, names, data rows, units, data_start)`` of a block: a first row not all
    numbers (or empty) is the header, and a row of units may follow it (``data_start``: the
    line the data then starts on)."""
    header_fields = [f.strip() for f in block[0]]
    has_header = not all(_ANY_NUM.match(f.strip()) or not f.strip() for f in header_fields)
    if not has_header:
        return False, [str(k + 1) for k in range(ncols)], block, None, None
    names = [f.strip() for f in block[0]]
    data = block[1:]
    if len(data) >= 2 and _is_units_row(data[0]) and not _is_units_row(data[1]):
        units = [f.strip().strip("[]()").strip() for f in data[0]]
        data_start = [i for i in nonblank if i >= hi][1] + 1
        return True, names, data[1:], units, data_start
    return True, names, data, None, None


def _decimal_mark(delim: str, data: list[list[str]]) -> str:
    """``,`` if the fields of the data have decimal commas and no decimal points (not with a
    ``,`` delimiter), else ``.``."""
    if delim != ",":
        comma = sum(1 for row in data for f in row if _COMMA_NUM.match(f.strip()))
        dot = sum(1 for row in data for f in row if _DOT_NUM.match(f.strip()))
        if comma and not dot:
            return ","
    return "."


def _time_like(names: list[str], data: list[list[str]]) -> dict[str, bool]:
    """Of the first three columns, whether the first 50 non-empty values all look like times
    (a time column without a telling name comes first)."""
    time_like: dict[str, bool] = {}
    for k, n in enumerate(names[:3]):
        vals = [row[k].strip() for row in data[:50] if k < len(row) and row[k].strip()]
        time_like[n] = bool(vals) and all(
            any(re.match(rx, v) for _, rx in STYLES[:-1]) for v in vals
        )
    return time_like


def _kinds(row: list[str]) -> tuple[str, ...]:
    """Per field: ``e`` empty, ``n`` a number, ``t`` a time, ``x`` other text."""

    def kind(f: str) -> str:
        f = f.strip()
        if not f:
            return "e"
        if _ANY_NUM.match(f):
            return "n"
        if any(re.match(rx, f) for _, rx in STYLES[:-1]):
            return "t"
        return "x"

    return tuple(kind(f) for f in row)


def _like(a: tuple[str, ...], b: tuple[str, ...]) -> bool:
    """Two rows of the same shape (an empty field is like any)."""
    return len(a) == len(b) and all(x == y or "e" in (x, y) for x, y in zip(a, b, strict=True))


def _data_top(
    lines: list[str], nonblank: list[int], hi: int, delim: str, ncols: int, data: tuple[str, ...]
) -> int:
    """The first line of the data block that ends below ``hi`` (its header, if it has one):
    rows of ``ncols`` fields like the data continue it, rows of another count are junk inside
    it (skipped by the reader with a warning), and the first row of ``ncols`` fields unlike the
    data is its header."""
    top = hi
    for i in reversed([i for i in nonblank if i < hi]):
        row = _fields(lines[i], delim) if delim in lines[i] else [lines[i]]
        if len(row) != ncols:
            continue
        top = i
        if not _like(_kinds(row), data):
            break
    return top


def _is_units_row(row: list[str]) -> bool:
    """A row of short texts and no numbers or times: the units under a header."""
    cells = [f.strip() for f in row if f.strip()]
    return bool(cells) and all(
        len(c) <= 16
        and not _ANY_NUM.match(c)
        and c.lower() not in STATE_BY_KEY
        and not any(re.match(rx, c) for _, rx in STYLES)
        for c in cells
    )


def sniff(path: str) -> bool:
    """True when the file looks like a delimited text table (never raises)."""
    try:
        dialect(path, strict=False)
        return True
    except Exception:
        return False
