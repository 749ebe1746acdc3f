"""CSV historian exports, read with pyarrow's CSV reader.

The dialect is sniffed from the first 64 KiB (:func:`dialect`): encoding (UTF-8 with or without
BOM, UTF-16 with BOM, else Latin-1), delimiter (``,`` ``;`` tab ``|``), decimal comma, the
header line (the first line of the biggest block -- lines x fields -- of consecutive lines with
the same number of fields; lines before it are junk) and whether there is a header at all.
Lines after the header with a different number of fields (junk after the data, a broken row)
are skipped by pyarrow's ``invalid_row_handler`` and counted.  A row of short texts under the
header (``s;%;degC``) is a units row.  The layout (wide or long, a time column or a date and a
time-of-day column) comes from the header, see :func:`relayid.io.tabular.layout.detect_layout`;
without a time column ``ReadOptions.sample_time`` numbers the rows.  Empty cells of a wide
export are "no sample" (exception-compressed exports); in a long export an empty value is a
bad sample.

Limits: the header must be within the first 400 lines (64 KiB) of the file; the junk lines
before it must not have as many fields as the header.

Warning codes: ``junk-lines-skipped``, ``bad-values-dropped``, ``bad-timestamps-dropped``,
``signals-picked``, ``sample-time-ignored``, ``timezone-assumed-utc``, ``times-sorted``,
``ambiguous-local-times``, ``nonexistent-local-times``, ``ambiguous-date-order``.
"""

from __future__ import annotations

import csv as _csv
import dataclasses
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..._store import is_url, open_input
from ..._store import version as store_version
from ...errors import ReaderError
from ...records import Recording, Warning_
from .._base import BackgroundHash, ReadOptions, SignalList
from ..roles import resolve_roles
from .assemble import (
    assemble,
    layout_times,
    long_signals,
    null_tag_warning,
    summaries,
    wide_signals,
)
from .layout import Layout, detect_layout, group_rows, tag_mask, time_unit_from_name
from .times import STYLES
from .values import STATE_BY_KEY, bool_array, good_samples

__all__ = ["sniff", "read", "list_signals", "dialect", "Dialect", "title_rows", "header_rows"]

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


#: marks the reading with bytes that are not UTF-8 replaced (see :func:`_junk_warning`)
_NOT_UTF8 = "\0not-utf8"


def _not_utf8(path: str) -> bool:
    """The file holds bytes that are not UTF-8 (read in blocks; never raises)."""
    import codecs

    dec = codecs.getincrementaldecoder("utf-8")()
    try:
        with open_input(path) as f:
            while block := f.read(1 << 22):
                dec.decode(block)
            dec.decode(b"", final=True)
    except UnicodeDecodeError:
        return True
    except OSError:
        return False
    return False


def _utf8_replacing() -> str:
    """The name of a codec that reads UTF-8 with bad bytes replaced (U+FFFD), registered once:
    pyarrow's transcoding takes a codec name and decodes strictly."""
    import codecs

    name = "relayid_utf8_replace"

    def search(n: str) -> codecs.CodecInfo | None:
        if n != name:
            return None
        u = codecs.lookup("utf-8")
        return codecs.CodecInfo(
            name=name,
            encode=u.encode,
            decode=lambda b, errors="replace": u.decode(b, "replace"),
            incrementalencoder=u.incrementalencoder,
            incrementaldecoder=lambda errors="replace": u.incrementaldecoder("replace"),
        )

    try:
        codecs.lookup(name)
    except LookupError:
        codecs.register(search)
    return name


@dataclass
class _Table:
    table: Any
    invalid: list[str]


def _read_table(
    path: str,
    d: Dialect,
    include: list[str] | None,
    types: Mapping[str, Any],
    strings: bool,
    block: int = 1 << 20,
) -> _Table:
    import pyarrow as pa
    import pyarrow.csv as pacsv

    invalid: list[str] = []

    def on_invalid(row: Any) -> str:
        invalid.append(row.text)
        return "skip"

    cols = include if include is not None else d.names
    if strings:
        types = {c: pa.string() for c in cols}
    # the names as sniffed (stripped: a header "t, u, y" names u, not " u")
    header_line = d.header and d.data_start is None
    ro = pacsv.ReadOptions(
        skip_rows=d.skip_rows + header_line if d.data_start is None else d.data_start,
        column_names=d.names,
        encoding=d.encoding,
        block_size=block,
    )
    po = pacsv.ParseOptions(delimiter=d.delimiter, invalid_row_handler=on_invalid)
    co = pacsv.ConvertOptions(
        include_columns=include,
        column_types=dict(types),
        decimal_point=d.decimal,
        null_values=[""],
        strings_can_be_null=True,
        quoted_strings_can_be_null=True,
    )
    import sys

    hook = sys.unraisablehook  # pyarrow reports a row it cannot decode for the handler there
    sys.unraisablehook = lambda _u: None
    try:
        if is_url(path):  # streamed from the store in pyarrow's blocks
            with open_input(path) as src:
                table = pacsv.read_csv(src, read_options=ro, parse_options=po, convert_options=co)
        else:
            table = pacsv.read_csv(path, read_options=ro, parse_options=po, convert_options=co)
    except pa.ArrowInvalid as err:
        msg = str(err).splitlines()[0] if str(err) else type(err).__name__
        if "straddl" in msg and block < _MAX_BLOCK:  # a line longer than the block
            return _read_table(path, d, include, types, strings, block * 8)
        if "straddl" in msg:
            msg = f"a line longer than {_MAX_BLOCK >> 20} MiB"
        elif d.encoding == "utf8" and _not_utf8(path):
            return _read_replacing(path, d, include, types, strings)
        if "conversion error" in msg.lower() and not strings:
            return _read_table(path, d, include, types, strings=True)
        raise ReaderError(f"{path}: not a readable CSV file ({msg})") from err
    except (OSError, pa.ArrowException, UnicodeError) as err:
        msg = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise ReaderError(f"{path}: not a readable CSV file ({msg})") from err
    finally:
        sys.unraisablehook = hook
    if table.num_rows == 0:
        raise ReaderError(f"{path}: no data rows (a header only)")
    if d.encoding == "utf8" and any(pa.types.is_binary(f.type) for f in table.schema):
        # a column holding bytes that are not UTF-8 past the sniffed head (a time with one
        # bad byte): read as binary, not text -- read again with them replaced
        return _read_replacing(path, d, include, types, strings)
    return _Table(table, invalid)


def _read_replacing(
    path: str, d: Dialect, include: list[str] | None, types: Mapping[str, Any], strings: bool
) -> _Table:
    """:func:`_read_table` with bytes that are not UTF-8 read as U+FFFD (a junk row from a
    serial line past the sniffed head): the row or the value holding one is bad, not the
    file."""
    d2 = dataclasses.replace(d, encoding=_utf8_replacing())
    tab = _read_table(path, d2, include, types, strings)
    tab.invalid.insert(0, _NOT_UTF8)
    return tab


def _junk_warning(path: str, d: Dialect, invalid: list[str]) -> list[Warning_]:
    out = []
    if _NOT_UTF8 in invalid:
        invalid = [r for r in invalid if r != _NOT_UTF8]
        out.append(
            Warning_(
                "not-utf8",
                f"{path}: bytes that are not UTF-8 text were read as U+FFFD (a value holding "
                "one is not a number; a row holding one may be skipped below)",
            )
        )
    if not d.junk_before and not invalid:
        return out
    parts = []
    if d.junk_before:
        parts.append(
            f"{d.junk_before} before the header" if d.header else f"{d.junk_before} before the data"
        )
    lines = sum(text.count("\n") + 1 for text in invalid)
    if invalid:
        ex = invalid[0] if len(invalid[0]) <= 40 else invalid[0][:37] + "..."
        parts.append(f"{lines} with a wrong number of fields (e.g. {ex!r})")
    n = d.junk_before + lines
    what = "lines that are not data rows" if n != 1 else "line that is not a data row"
    out.append(Warning_("junk-lines-skipped", f"{path}: skipped {n} {what}: " + ", ".join(parts)))
    return out


def _layout(path: str, d: Dialect, opts: ReadOptions) -> Layout:
    layout = detect_layout(
        path,
        d.names,
        time_column=opts.time_column,
        tag_column=opts.tag_column,
        value_column=opts.value_column,
        quality_column=opts.quality_column,
        time_like=d.time_like,
    )
    if d.units is None:
        return layout
    unit_of = {n: u for n, u in zip(d.names, d.units, strict=False) if u}
    units = dict(layout.units)
    for name, col in layout.signals.items():
        units.setdefault(name, unit_of.get(col, ""))
    time_unit = layout.time_unit
    if layout.time and layout.time in unit_of and time_unit is None:
        time_unit = time_unit_from_name(f"t [{unit_of[layout.time]}]")
    return dataclasses.replace(
        layout, units={k: v for k, v in units.items() if v}, time_unit=time_unit
    )


def _details(d: Dialect, layout: Layout, rows: int) -> dict[str, Any]:
    det: dict[str, Any] = {
        "layout": layout.kind,
        "delimiter": d.delimiter,
        "decimal": d.decimal,
        "encoding": d.encoding,
        "header_line": d.skip_rows + 1 if d.header else None,
        "units_row": d.units is not None,
        "time_column": layout.time,
        "rows": rows,
    }
    if layout.date:
        det["date_column"] = layout.date
    if layout.kind == "long":
        det.update(tag_column=layout.tag, value_column=layout.value, quality_column=layout.quality)
    return det


def _given(roles: Mapping[str, str | None], aliases: Mapping[str, str]) -> dict[str, str | None]:
    return {r: (aliases.get(n, n) if n is not None else None) for r, n in roles.items()}


def read(path: str, roles: Mapping[str, str | None], opts: ReadOptions) -> Recording:
    """Read the ``u``/``y``/``sp`` signals of a CSV export.

    Raises
    ------
    ReaderError
        Unreadable or unrecognisable file, no time column (and no ``sample_time``), a time
        column in no known style, a signal with no valid sample.
    SignalNotFoundError
        A named signal is absent, or ``u``/``y`` cannot be picked.
    """
    import pyarrow as pa
    import pyarrow.compute as pc

    d = dialect(path)
    # deferred: started after the parse, beside the stages that follow it
    digest = None if opts.defer_hash else BackgroundHash(path)
    layout = _layout(path, d, opts)
    warnings: list[Warning_] = []
    if layout.kind == "wide":
        aliases = {col: name for name, col in layout.signals.items()}
        chosen, notes = resolve_roles(list(layout.signals), _given(roles, aliases), path=path)
        include = layout.columns_for(chosen.values())
        types = {layout.signals[n]: pa.float64() for n in chosen.values()}
        tab = _read_table(path, d, include, types, strings=False)
        warnings += _junk_warning(path, d, tab.invalid)
        raws = wide_signals(path, tab.table, layout, chosen, opts.sample_time, warnings)
    else:
        assert layout.tag is not None and layout.value is not None
        include = layout.columns_for(())
        types = {layout.tag: pa.dictionary(pa.int32(), pa.string()), layout.value: pa.float64()}
        tab = _read_table(path, d, include, types, strings=False)
        warnings += _junk_warning(path, d, tab.invalid)
        table = tab.table
        tags = [str(t) for t in pc.unique(table.column(layout.tag)).to_pylist() if t is not None]
        chosen, notes = resolve_roles(tags, roles, path=path)
        if layout.time is None and not opts.sample_time:
            raise ReaderError(f"{path}: no time column in the long export; give --time-column")
        warnings += null_tag_warning(path, table.column(layout.tag).null_count, layout.tag)
        table = table.filter(bool_array(tag_mask(table.column(layout.tag), list(chosen.values()))))
        raws = long_signals(path, table, layout, chosen, opts.sample_time, warnings)
    warnings += [Warning_("signals-picked", f"{path}: {n}") for n in notes]
    _file_zone(path, d, layout, raws)
    return assemble(
        path,
        "csv",
        raws,
        timezone=opts.timezone,
        details=_details(d, layout, tab.table.num_rows),
        warnings=warnings,
        sha256=digest if digest is not None else BackgroundHash(path),
        defer=opts.defer_hash,
    )


def _file_zone(path: str, d: Dialect, layout: Layout, raws: list[Any]) -> None:
    """The zone of times pyarrow's parser read with a UTC offset (it keeps none): the one
    offset of the first and last rows' times (``+01:00``), else none (UTC; a file whose offset
    changes, at a DST change, has no one zone), set on the raw signals' times."""
    from .times import sample_zone

    utc = [r for r in raws if r.times.kind == "utc" and r.times.style.startswith("timestamp")]
    if not utc or layout.time is None or layout.date is not None or layout.time not in d.names:
        return
    k = d.names.index(layout.time)
    texts: list[str] = []
    try:
        with open(path, "rb") as f:
            head = f.read(_HEAD)
            f.seek(max(0, os.path.getsize(path) - _HEAD))
            tail = f.read(_HEAD)
    except OSError:
        return
    for chunk, rows in ((head, slice(1, 21)), (tail, slice(-20, -1))):
        lines = re.split(r"\r\n|\n|\r", chunk.decode(d.encoding, errors="replace"))
        for line in lines[rows]:
            fields = _fields(line, d.delimiter)
            if len(fields) == len(d.names) and re.match(STYLES[0][1], fields[k].strip()):
                texts.append(fields[k].strip())
    zone = sample_zone(texts) if texts else None
    for r in utc:
        r.times.zone = zone


def list_signals(path: str, opts: ReadOptions) -> SignalList:
    """Every column (wide) or tag (long) of a CSV export, with count, first/last time and
    median interval of its valid samples."""
    import pyarrow as pa

    d = dialect(path)
    layout = _layout(path, d, opts)
    warns: list[Warning_] = []
    if layout.kind == "wide":
        types = {col: pa.float64() for col in layout.signals.values()}
        tab = _read_table(path, d, None, types, strings=False)
        times = layout_times(path, tab.table, layout, opts.sample_time, warns)
        items = []
        for name, col in layout.signals.items():
            q = layout.quality_of.get(name)
            good = good_samples(
                tab.table.column(col), tab.table.column(q) if q else None, f"{path}: column {col!r}"
            )
            items.append((name, "column", times, good))
    else:
        assert layout.tag is not None and layout.value is not None
        types = {layout.tag: pa.dictionary(pa.int32(), pa.string()), layout.value: pa.float64()}
        tab = _read_table(path, d, layout.columns_for(()), types, strings=False)
        table = tab.table
        times = layout_times(path, table, layout, opts.sample_time, warns)
        warns += null_tag_warning(path, table.column(layout.tag).null_count, layout.tag)
        names, groups = group_rows(table.column(layout.tag))
        good = good_samples(
            table.column(layout.value),
            table.column(layout.quality) if layout.quality else None,
            f"{path}: value column {layout.value!r}",
        )
        items = [
            (tag, "tag", times.take(idx), good[idx]) for tag, idx in zip(names, groups, strict=True)
        ]
    return SignalList(summaries(items, timezone=opts.timezone, path=path), warns)
