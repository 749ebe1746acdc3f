"""Excel workbooks (``.xlsx``, ``.xls``): PI DataLink and other spreadsheet exports, read with
`python-calamine <https://pypi.org/project/python-calamine/>`_ (the Rust calamine reader that
pandas' ``engine="calamine"`` uses; ``pip install relayid[excel]``).

The sheet read is the one holding the most cells (a workbook's other sheets: notes, a chart's
data).  Its rows are read as the CSV reader reads lines (:mod:`.csv`): rows above the header
with fewer filled cells -- the title rows of a PI DataLink export (``PI DataLink export``,
``Server: PISRV01``, ``Start: ...``) -- are skipped and counted (``junk-lines-skipped``), a
row of short texts under the header is a units row, and the layout (wide or long), the times,
values, digital states and quality follow the rules of every tabular export (the Arrow table
goes through :func:`relayid.io.frame.read_table`).  Excel's date cells are naive: wall-clock
times in ``--timezone`` (UTC assumed and warned without one); a time column of numbers (a date
cell without its date format) is read as seconds.

Bounds: a workbook of more than ``MAX_FILE`` bytes is refused; an ``.xlsx`` is a zip, so before
calamine opens it every member is checked -- stored or deflated only, at most ``MAX_MEMBERS``
of them, the sizes they state within :func:`relayid.io._inflate.inflate_limit` of their
compressed sizes and ``MAX_INFLATED`` in all, and each member inflated (in blocks, nothing
kept) to check that it holds what it states and no more: a decompression bomb is refused
before any of it is held in memory.
"""

from __future__ import annotations

import datetime as _dt
import os
import zipfile
from collections.abc import Mapping
from typing import Any

from ...errors import MissingExtraError, ReaderError
from ...records import Recording, Warning_
from .._base import ReadOptions, SignalList, file_sha256

__all__ = ["sniff", "read", "list_signals", "check_zip", "sheet_rows"]

#: the first bytes of an ``.xlsx`` (a zip) and of an ``.xls`` (an OLE2 compound file)
ZIP_MAGIC = b"PK\x03\x04"
OLE_MAGIC = b"\xd0\xcf\x11\xe0\xa1\xb1\x1a\xe1"
#: the largest workbook read [bytes]
MAX_FILE = 512 << 20
#: what the members of an ``.xlsx`` may inflate to in all [bytes]
MAX_INFLATED = 1 << 30
#: the most members an ``.xlsx`` may have
MAX_MEMBERS = 10_000
_BLOCK = 1 << 20


def sniff(path: str) -> bool:
    """True for an ``.xlsx`` (a zip holding ``xl/workbook.xml``) or an ``.xls`` (an OLE2 file
    named ``.xls``); never raises."""
    try:
        with open(path, "rb") as f:
            head = f.read(8)
        if head.startswith(ZIP_MAGIC):
            with zipfile.ZipFile(path) as z:
                return "xl/workbook.xml" in z.namelist()
        return head == OLE_MAGIC and path.lower().endswith(".xls")
    except Exception:
        return False


def _calamine() -> Any:
    try:
        import python_calamine
    except ImportError as err:
        raise MissingExtraError(
            "reading Excel workbooks needs python-calamine: pip install 'relayid[excel]'"
        ) from err
    return python_calamine


def check_zip(path: str) -> None:
    """Refuse an ``.xlsx`` whose members would inflate beyond the bounds (see the module).

    Raises
    ------
    ReaderError
        One line naming the file and the member.
    """
    import zlib

    from .._inflate import inflate_limit

    try:
        with zipfile.ZipFile(path) as z:
            infos = z.infolist()
            if len(infos) > MAX_MEMBERS:
                raise ReaderError(f"{path}: {len(infos)} zip members (at most {MAX_MEMBERS})")
            total = sum(i.file_size for i in infos)
            if total > MAX_INFLATED:
                raise ReaderError(
                    f"{path}: the workbook's members state {total} bytes inflated (at most "
                    f"{MAX_INFLATED >> 20} MiB); a decompression bomb?"
                )
            with open(path, "rb") as f:
                for i in infos:
                    _check_member(path, f, i, inflate_limit(i.compress_size), zlib)
    except zipfile.BadZipFile as err:
        raise ReaderError(f"{path}: not a readable .xlsx (a damaged zip: {err})") from None
    except OSError as err:
        raise ReaderError(f"{path}: cannot open ({err.strerror or err})") from None


def _check_member(path: str, f: Any, info: zipfile.ZipInfo, limit: int, zlib: Any) -> None:
    """Inflate one member block by block (nothing kept): it must hold the bytes it states."""
    name = info.filename
    if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
        raise ReaderError(f"{path}: zip member {name!r} uses compression {info.compress_type}")
    if info.file_size > limit:
        raise ReaderError(
            f"{path}: zip member {name!r} states {info.file_size} bytes from "
            f"{info.compress_size} compressed (more than {limit}); a decompression bomb?"
        )
    f.seek(info.header_offset)
    local = f.read(30)
    if len(local) < 30 or local[:4] != ZIP_MAGIC:
        raise ReaderError(f"{path}: zip member {name!r} has no local header")
    start = info.header_offset + 30 + int.from_bytes(local[26:28], "little")
    start += int.from_bytes(local[28:30], "little")
    f.seek(start)
    left, out = info.compress_size, 0
    d = zlib.decompressobj(-15) if info.compress_type == zipfile.ZIP_DEFLATED else None
    while left > 0:
        block = f.read(min(_BLOCK, left))
        if not block:
            break
        left -= len(block)
        if d is None:
            out += len(block)
            continue
        try:
            while block:
                part = d.decompress(block, _BLOCK)
                out += len(part)
                if out > info.file_size:
                    raise ReaderError(
                        f"{path}: zip member {name!r} inflates beyond the {info.file_size} "
                        "bytes it states; a decompression bomb?"
                    )
                block = d.unconsumed_tail
        except zlib.error as err:
            raise ReaderError(f"{path}: zip member {name!r} is damaged ({err})") from None
    if out != info.file_size:
        raise ReaderError(
            f"{path}: zip member {name!r} holds {out} bytes, not the {info.file_size} it states"
        )


def _open(path: str) -> Any:
    """The calamine workbook of ``path``, after the bounds are checked."""
    try:
        size = os.path.getsize(path)
    except OSError as err:
        raise ReaderError(f"{path}: cannot open ({err.strerror or err})") from None
    if size > MAX_FILE:
        raise ReaderError(f"{path}: a workbook of {size} bytes (at most {MAX_FILE >> 20} MiB)")
    with open(path, "rb") as f:
        zipped = f.read(4) == ZIP_MAGIC
    if zipped:
        check_zip(path)
    cal = _calamine()
    try:
        return cal.CalamineWorkbook.from_path(path)
    except Exception as err:  # calamine's own errors (CalamineError, XmlError, ...)
        msg = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ReaderError(f"{path}: not a readable Excel workbook ({msg})") from None


def sheet_rows(path: str) -> tuple[str, list[list[Any]]]:
    """The name and the rows (Python values: float, int, bool, str, datetime, date, time,
    timedelta; ``""`` for an empty cell) of the workbook's sheet with the most cells.

    Raises
    ------
    ReaderError
        Unreadable, bomb, no sheet with data.
    MissingExtraError
        python-calamine is not installed.
    """
    wb = _open(path)
    best: tuple[int, str, list[list[Any]]] | None = None
    for name in wb.sheet_names:
        try:
            rows = wb.get_sheet_by_name(name).to_python(skip_empty_area=True)
        except Exception as err:
            msg = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
            raise ReaderError(f"{path}: sheet {name!r} is not readable ({msg})") from None
        cells = sum(1 for r in rows for c in r if c != "")
        if best is None or cells > best[0]:
            best = (cells, name, rows)
    if best is None or best[0] == 0:
        raise ReaderError(f"{path}: the workbook has no sheet with data")
    return best[1], best[2]


def _text(cell: Any) -> str:
    """A cell as the CSV reader would see it (for the header and title-row rules)."""
    if isinstance(cell, bool):
        return "1" if cell else "0"
    if isinstance(cell, float):
        return repr(cell)
    if isinstance(cell, _dt.datetime):
        return cell.isoformat(sep=" ")
    if isinstance(cell, (_dt.date, _dt.time)):
        return cell.isoformat()
    return str(cell).strip()


def _header_of(path: str, rows: list[list[Any]]) -> tuple[int, list[str], list[str] | None, int]:
    """``(header row, names, units, first data row)`` of a sheet's rows: rows at the top with
    fewer than two filled cells and title rows (:func:`relayid.io.tabular.csv.title_rows`)
    are skipped (blank rows are not looked at); the next row is the header unless it holds
    numbers and times only."""
    from .csv import header_rows, title_rows

    texts = [[_text(c) for c in r] for r in rows]
    width = max((len(r) for r in texts), default=0)
    texts = [r + [""] * (width - len(r)) for r in texts]
    nonblank = [i for i, r in enumerate(texts) if any(r)]
    first = next((k for k, i in enumerate(nonblank) if sum(1 for c in texts[i] if c) >= 2), None)
    if first is None:
        raise ReaderError(f"{path}: no row with two or more filled cells; not a data export")
    first += title_rows([texts[i] for i in nonblank[first:]])
    top = nonblank[first]
    block = [texts[i] for i in nonblank[first:]]
    has_header, names, _data, units, data_start = header_rows(block, nonblank, top, width)
    if not has_header:
        return top, [f"column {k + 1}" for k in range(width)], None, top
    named = [n or f"column {k + 1}" for k, n in enumerate(names)]
    dup = sorted({n for n in named if named.count(n) > 1})
    if dup:
        raise ReaderError(f"{path}: duplicate column names in the header: {', '.join(dup)}")
    return top, named, units, data_start if data_start is not None else top + 1


def _column(cells: list[Any]) -> Any:
    """One column's cells as an Arrow array: timestamps (naive) for date cells, float64 for
    numbers, else text (numbers as text beside digital states such as ``Bad Input``)."""
    import pyarrow as pa

    filled = [c for c in cells if c != "" and c is not None]
    if filled and all(isinstance(c, _dt.datetime) for c in filled):
        return pa.array(
            [c if isinstance(c, _dt.datetime) else None for c in cells], pa.timestamp("us")
        )
    if filled and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in filled):
        return pa.array(
            [float(c) if isinstance(c, (int, float)) else None for c in cells], pa.float64()
        )
    if filled and all(isinstance(c, bool) for c in filled):
        return pa.array([c if isinstance(c, bool) else None for c in cells], pa.bool_())
    return pa.array([None if c == "" or c is None else _text(c) for c in cells], pa.string())


def _table(path: str) -> tuple[Any, dict[str, Any], int]:
    """The sheet as an Arrow table (units folded into the names: ``PV [degC]``), the
    reader's details and the rows skipped above the header."""
    import pyarrow as pa

    sheet, rows = sheet_rows(path)
    hrow, names, units, start = _header_of(path, rows)
    data = rows[start:]
    if not data:
        raise ReaderError(f"{path}: no data rows under the header (sheet {sheet!r})")
    cols = {}
    for k, name in enumerate(names):
        label = f"{name} [{units[k]}]" if units and k < len(units) and units[k] else name
        cols[label] = _column([r[k] if k < len(r) else "" for r in data])
    skipped = sum(1 for r in rows[:hrow] if any(c != "" for c in r))
    details = {
        "sheet": sheet,
        "header_row": hrow + 1 if start > hrow else None,
        "units_row": units is not None,
    }
    return pa.table(cols), details, skipped


def read(path: str, roles: Mapping[str, str | None], opts: ReadOptions) -> Recording:
    """Read the ``u``/``y``/``sp`` signals of an Excel workbook (see the module).

    Raises
    ------
    ReaderError, SignalNotFoundError, MissingExtraError
    """
    from dataclasses import replace

    from ..frame import read_table

    table, details, skipped = _table(path)
    rec = read_table(table, roles, opts, name=path, fmt="excel", details=details)
    warnings = list(rec.warnings)
    if skipped:
        what = "rows that are not data rows" if skipped != 1 else "row that is not a data row"
        warnings.insert(
            0,
            Warning_(
                "junk-lines-skipped",
                f"{path}: skipped {skipped} {what}: {skipped} before the header "
                f"(sheet {details['sheet']!r})",
            ),
        )
    return replace(
        rec,
        source=replace(rec.source, sha256=file_sha256(path)),
        warnings=tuple(warnings),
    )


def list_signals(path: str, opts: ReadOptions) -> SignalList:
    """Every column (wide) or tag (long) of the workbook's data sheet, with count, first/last
    time and median interval of its valid samples."""
    from .assemble import layout_times, null_tag_warning, summaries
    from .layout import group_rows
    from .parquet import schema_layout
    from .values import good_samples

    table, _details, _skipped = _table(path)
    layout = schema_layout(path, table.schema, opts)
    warns: list[Warning_] = []
    times = layout_times(path, table, layout, opts.sample_time, warns)
    if layout.kind == "wide":
        items = []
        for name, col in layout.signals.items():
            q = layout.quality_of.get(name)
            good = good_samples(
                table.column(col), table.column(q) if q else None, f"{path}: column {col!r}"
            )
            items.append((name, "column", times, good))
    else:
        assert layout.tag is not None and layout.value is not None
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
