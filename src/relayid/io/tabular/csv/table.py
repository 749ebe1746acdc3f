"""Reading a CSV export's table with pyarrow's CSV reader: bytes that are not UTF-8, the
rows skipped (junk lines, broken rows) and their warning."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ...._store import is_url, open_input
from ....errors import ReaderError
from ....records import Warning_
from .sniffing import _MAX_BLOCK, Dialect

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
