"""Parquet historian exports, wide or long, read with pyarrow.

Only the needed columns are read.  For long exports only the row groups that can hold the
wanted tags are read (their tag-column statistics are checked first, so a plant-wide export
sorted by tag costs little more than the loop's own rows), one row group at a time, keeping
only the wanted tags' rows -- peak memory stays near one row group plus the result.

Warning codes as for CSV (see :mod:`relayid.io.tabular.csv`), without the junk lines.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..._store import is_url, open_input
from ...errors import ReaderError, TruncatedFileError
from ...records import Recording, Warning_, first_few
from .._base import PARQUET_MAGIC, BackgroundHash, ReadOptions, SignalList
from ..roles import resolve_roles
from .assemble import (
    RawSignal,
    assemble,
    layout_times,
    long_signals,
    null_tag_warning,
    summaries,
    wide_signals,
)
from .layout import Layout, detect_layout, group_rows, tag_mask, tag_runs, tag_strings
from .values import bool_array, good_samples

__all__ = ["sniff", "read", "list_signals"]


def sniff(path: str) -> bool:
    """True when the file starts with the Parquet magic ``PAR1`` (never raises)."""
    try:
        with open_input(path) as f:
            return bool(f.read(4) == PARQUET_MAGIC)
    except OSError:
        return False


def _first_line(err: BaseException) -> str:
    s = str(err).strip()
    return s.splitlines()[0] if s else type(err).__name__


def _open(path: str, tag: str | None = None) -> Any:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        # page CRCs (written by pyarrow with ``write_page_checksum``, by Spark, ...) verified:
        # a flipped bit in a value page is an error, not a different sample
        # a URL: pyarrow reads the fsspec file by range requests (the footer, then the column
        # chunks of the row groups it is asked for)
        return pq.ParquetFile(
            open_input(path) if is_url(path) else path,
            read_dictionary=[tag] if tag else None,
            page_checksum_verification=True,
        )
    except (pa.ArrowException, OSError, ValueError) as err:
        try:
            with open_input(path) as f:
                start = f.read(4)
                f.seek(0, 2)
                size = f.tell()
                f.seek(max(0, size - 4))
                end = f.read(4)
        except OSError:
            start = end = b""
        if start == b"PAR1" and end != b"PAR1":
            raise TruncatedFileError(
                f"{path}: truncated Parquet file (no footer; the file ends after {size} bytes)"
            ) from err
        raise ReaderError(f"{path}: not a readable Parquet file ({_first_line(err)})") from err


def _guard(path: str, fn: Any, *args: Any, **kwargs: Any) -> Any:
    """Call a pyarrow reading function; its errors become one-line ReaderErrors."""
    import pyarrow as pa

    try:
        out = fn(*args, **kwargs)
    except (pa.ArrowException, OSError, ValueError) as err:
        raise ReaderError(f"{path}: damaged Parquet file ({_first_line(err)})") from err
    return _utf8_checked(path, out) if isinstance(out, pa.Table) else out


def _utf8_checked(path: str, table: Any) -> Any:
    """``table``, its text columns checked to be UTF-8 (Parquet does not check it on reading:
    a flipped bit in a tag or a text value raised UnicodeDecodeError or ArrowInvalid later).

    pyarrow's full validation checks each value (0.20 s for 17 M values of a plain text
    column, 13 % of reading it); a chunk whose data bytes are all ASCII is valid UTF-8 whatever
    its value boundaries, which one vectorised pass tells (0.03 s, 2 %), so only a chunk with
    a byte >= 0x80 is validated value by value.  Dictionary columns (the tags: read as
    dictionaries) are validated fully: their text is the dictionary, a few values."""
    import pyarrow as pa

    for name, col in zip(table.column_names, table.columns, strict=True):
        t = col.type.value_type if pa.types.is_dictionary(col.type) else col.type
        if pa.types.is_string(t) or pa.types.is_large_string(t):
            try:
                for chunk in col.chunks:
                    if pa.types.is_dictionary(chunk.type) or not _ascii(chunk):
                        chunk.validate(full=True)
            except pa.ArrowInvalid as err:
                raise ReaderError(f"{path}: column {name!r} holds text that is not UTF-8") from err
    return table


def _ascii(chunk: Any) -> bool:
    """Every byte of a (large) string array's data buffer is below 0x80 (its structure
    checked first, cheaply)."""
    import numpy as np

    chunk.validate()
    data = chunk.buffers()[2]
    return data is None or data.size == 0 or int(np.frombuffer(data, np.uint8).max()) < 0x80


def schema_layout(path: str, schema: Any, opts: ReadOptions) -> Layout:
    """:func:`~.layout.detect_layout` of an Arrow schema (a Parquet file's or a DataFrame's):
    its timestamp and date columns are time-like whatever their names, and a long layout's
    tag column must hold text (or integer tags)."""
    import pyarrow as pa

    names = list(schema.names)
    if len(set(names)) != len(names):  # (pyarrow: KeyError 'Field "y" exists 2 times')
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ReaderError(f"{path}: duplicate column names: {', '.join(map(repr, dup))}")
    time_like = {
        f.name: bool(pa.types.is_timestamp(f.type) or pa.types.is_date(f.type)) for f in schema
    }
    layout = detect_layout(
        path,
        schema.names,
        time_column=opts.time_column,
        tag_column=opts.tag_column,
        value_column=opts.value_column,
        quality_column=opts.quality_column,
        time_like=time_like,
    )
    if layout.kind == "long":
        assert layout.tag is not None
        ttype = schema.field(layout.tag).type
        if pa.types.is_dictionary(ttype):
            ttype = ttype.value_type
        if not (
            pa.types.is_string(ttype)
            or pa.types.is_large_string(ttype)
            or pa.types.is_integer(ttype)
        ):
            raise ReaderError(f"{path}: tag column {layout.tag!r} has type {ttype}, not text")
    return layout


def _layout(path: str, pf: Any, opts: ReadOptions) -> Layout:
    return schema_layout(path, pf.schema_arrow, opts)


def _rg_tag_range(pf: Any, rg: int, col_idx: int) -> tuple[Any, Any] | None:
    """The (min, max) tag of a row group from its statistics, None when they cannot be used:
    absent, numeric tags, or not consistent (:func:`_stats_damage`)."""
    try:
        meta = pf.metadata.row_group(rg)
        st = meta.column(col_idx).statistics
        if st is None or not st.has_min_max:
            return None
        lo, hi = st.min, st.max
    except (UnicodeDecodeError, ValueError):  # min/max bytes that are not UTF-8 text
        return None
    if isinstance(lo, bytes):
        lo, hi = lo.decode("utf-8", "replace"), hi.decode("utf-8", "replace")
    if not isinstance(lo, str) or not isinstance(hi, str):
        return None  # numeric tags: compared as text below, so no pruning by their statistics
    if _stats_damage(meta, st, lo, hi):
        return None
    return lo, hi


def _stats_damage(meta: Any, st: Any, lo: str, hi: str) -> str | None:
    """What is wrong with a row group's tag statistics: min above max, or value and null counts
    that do not add up to the row group's rows (a flipped bit in the footer)."""
    if lo > hi:
        return f"min {lo!r} > max {hi!r}"
    if st.has_null_count and st.num_values + st.null_count != meta.num_rows:
        return f"{st.num_values} values + {st.null_count} nulls in {meta.num_rows} rows"
    return None


def stats_warnings(path: str, pf: Any, tag: str) -> list[Warning_]:
    """A ``corrupt-statistics`` warning naming the row groups whose tag statistics do not hold
    together (they are read whole instead of being skipped by their statistics)."""
    j = _leaf_index(pf, tag)
    if j < 0:
        return []
    bad = []
    for rg in range(pf.metadata.num_row_groups):
        try:
            meta = pf.metadata.row_group(rg)
            st = meta.column(j).statistics
            if st is None or not st.has_min_max:
                continue
            lo, hi = st.min, st.max
        except (UnicodeDecodeError, ValueError):
            bad.append(f"row group {rg}: min/max not text")
            continue
        if isinstance(lo, bytes):
            lo, hi = lo.decode("utf-8", "replace"), hi.decode("utf-8", "replace")
        why = _stats_damage(meta, st, str(lo), str(hi)) if isinstance(lo, str) else None
        if why:
            bad.append(f"row group {rg}: {why}")
    if not bad:
        return []
    return [
        Warning_(
            "corrupt-statistics",
            f"{path}: the Parquet footer's statistics of tag column {tag!r} are damaged "
            f"({first_few(bad, '; ')}); those row groups were read whole",
        )
    ]


def _leaf_index(pf: Any, name: str) -> int:
    md = pf.metadata
    for j in range(md.num_columns):
        if md.row_group(0).column(j).path_in_schema == name if md.num_row_groups else False:
            return j
    return -1


def _all_tags(path: str, pf: Any, layout: Layout) -> list[str]:
    """Every tag of a long export: from the row-group statistics when each row group holds one
    tag, else by reading the tag column alone."""
    import pyarrow.compute as pc

    assert layout.tag is not None
    j = _leaf_index(pf, layout.tag)
    ranges = [
        _rg_tag_range(pf, rg, j) if j >= 0 else None for rg in range(pf.metadata.num_row_groups)
    ]
    if ranges and all(r is not None and r[0] == r[1] for r in ranges):
        return list(dict.fromkeys(str(r[0]) for r in ranges if r is not None))
    tags: dict[str, None] = {}
    for rg in range(pf.metadata.num_row_groups):
        col = _guard(path, pf.read_row_group, rg, columns=[layout.tag]).column(0)
        for ch in col.chunks:
            for t in pc.unique(tag_strings(ch)).to_pylist():
                if t is not None:
                    tags.setdefault(str(t), None)
    return list(tags)


#: row groups decoded together (pyarrow decodes them in parallel) while their undecoded size
#: stays under this many bytes: most of the speed of a whole read, a bounded share of its memory
_BATCH_BYTES = 96 << 20


def _wanted_part(t: Any, tag: str, wanted: Sequence[str]) -> Any:
    """The rows of ``t`` whose tag is in ``wanted``: views of ``t`` when they lie in a few runs
    (an export sorted by tag), else a filtered copy."""
    import pyarrow as pa

    runs = tag_runs(t.column(tag)) if t.num_rows else None
    if runs is not None:  # (the runs from the chunks' codes: no mask of every row)
        keep = set(wanted)
        spans: list[list[int]] = []
        for a, b, name in runs:
            if name not in keep:
                continue
            if spans and spans[-1][1] == a:
                spans[-1][1] = b
            else:
                spans.append([a, b])
        if len(spans) == 1 and spans[0] == [0, t.num_rows]:
            return t
        if len(spans) <= 64:
            return (
                pa.concat_tables([t.slice(a, b - a) for a, b in spans]) if spans else t.slice(0, 0)
            )
    m = tag_mask(t.column(tag), wanted)
    if m.all():
        return t
    edges = np.flatnonzero(m[1:] != m[:-1]) + 1
    starts = edges[~m[edges - 1]] if edges.size else edges
    if m[0]:
        starts = np.r_[0, starts]
    stops = edges[m[edges - 1]] if edges.size else edges
    if m[-1]:
        stops = np.r_[stops, m.size]
    if starts.size <= 64:
        return (
            pa.concat_tables(
                [t.slice(int(a), int(b - a)) for a, b in zip(starts, stops, strict=True)]
            )
            if starts.size
            else t.slice(0, 0)
        )
    return t.filter(bool_array(m))


def _read_long(path: str, pf: Any, layout: Layout, wanted: Sequence[str]) -> tuple[Any, int, int]:
    """The rows of the ``wanted`` tags, reading only the row groups that can hold them.

    Returns ``(table, row groups read, rows without a tag in them)``.
    """
    import pyarrow as pa

    assert layout.tag is not None
    cols = layout.columns_for(())
    j = _leaf_index(pf, layout.tag)
    md = pf.metadata
    picked = []
    for rg in range(md.num_row_groups):
        rng = _rg_tag_range(pf, rg, j) if j >= 0 else None
        if rng is None or any(rng[0] <= w <= rng[1] for w in wanted):
            picked.append(rg)
    if not picked:
        return pf.schema_arrow.empty_table().select(cols), 0, 0
    batches: list[list[int]] = [[]]
    size = 0
    for rg in picked:
        b = md.row_group(rg).total_byte_size
        if batches[-1] and size + b > _BATCH_BYTES:
            batches.append([])
            size = 0
        batches[-1].append(rg)
        size += b
    parts = []
    nulls = 0
    for rgs in batches:
        t = _guard(path, pf.read_row_groups, rgs, columns=cols)
        nulls += t.column(layout.tag).null_count
        parts.append(_wanted_part(t, layout.tag, wanted))
    table = pa.concat_tables(parts, promote_options="permissive") if len(parts) > 1 else parts[0]
    return table, len(picked), nulls


def read(path: str, roles: Mapping[str, str | None], opts: ReadOptions) -> Recording:
    """Read the ``u``/``y``/``sp`` signals of a Parquet export.

    Raises
    ------
    TruncatedFileError
        The file has no footer (cut short).
    ReaderError
        Not Parquet, damaged, no usable time column, a signal with no valid sample.
    SignalNotFoundError
        A named signal is absent, or ``u``/``y`` cannot be picked.
    """

    pf = _open(path)
    if pf.metadata.num_rows == 0:
        raise ReaderError(f"{path}: the Parquet file has no rows")
    # deferred: started after the parse, beside the stages that follow it
    digest = None if opts.defer_hash else BackgroundHash(path)
    layout = _layout(path, pf, opts)
    warnings: list[Warning_] = []
    details: dict[str, Any] = {
        "layout": layout.kind,
        "time_column": layout.time,
        "row_groups": pf.metadata.num_row_groups,
        "rows_in_file": pf.metadata.num_rows,
    }
    if layout.date:
        details["date_column"] = layout.date
    raws: list[RawSignal] = []
    if layout.kind == "wide":
        aliases = {col: name for name, col in layout.signals.items()}
        given = {r: (aliases.get(n, n) if n else None) for r, n in roles.items()}
        chosen, notes = resolve_roles(list(layout.signals), given, path=path)
        table = _guard(path, pf.read, columns=layout.columns_for(chosen.values()))
        raws = wide_signals(path, table, layout, chosen, opts.sample_time, warnings)
    else:
        assert layout.tag is not None and layout.value is not None
        pf = _open(path, layout.tag)
        wanted = [n for n in roles.values() if n]
        chosen = {}
        notes = []
        table = None
        grouped = None  # (the rows of each tag of the table read: once, for long_signals too)
        warnings += stats_warnings(path, pf, layout.tag)
        if roles.get("u") and roles.get("y"):
            table, n_rg, nulls = _read_long(path, pf, layout, wanted)
            grouped = group_rows(table.column(layout.tag))
            if set(wanted) <= set(grouped[0]):
                chosen, notes = resolve_roles(grouped[0], roles, path=path)
        if not chosen:  # pick names, or explain which are missing
            chosen, notes = resolve_roles(_all_tags(path, pf, layout), roles, path=path)
            table, n_rg, nulls = _read_long(path, pf, layout, list(chosen.values()))
            grouped = None
        assert table is not None
        warnings += null_tag_warning(path, nulls, layout.tag)
        details.update(
            tag_column=layout.tag,
            value_column=layout.value,
            quality_column=layout.quality,
            row_groups_read=n_rg,
            rows_read=table.num_rows,
        )
        raws = long_signals(path, table, layout, chosen, opts.sample_time, warnings, grouped)
    warnings += [Warning_("signals-picked", f"{path}: {n}") for n in notes]
    return assemble(
        path,
        "parquet",
        raws,
        timezone=opts.timezone,
        details=details,
        warnings=warnings,
        sha256=digest if digest is not None else BackgroundHash(path),
        defer=opts.defer_hash,
    )


def list_signals(path: str, opts: ReadOptions) -> SignalList:
    """Every column (wide) or tag (long) with count, first/last time and median interval, and
    the warnings of the read (rows without a tag, times dropped)."""

    pf = _open(path)
    if pf.metadata.num_rows == 0:
        return SignalList()
    layout = _layout(path, pf, opts)
    items = []
    warns: list[Warning_] = []
    if layout.kind == "wide":
        cols = layout.columns_for(layout.signals)
        table = _guard(path, pf.read, columns=cols)
        times = layout_times(path, table, layout, opts.sample_time, warns)
        for name, col in layout.signals.items():
            q = layout.quality_of.get(name)
            good = good_samples(
                table.column(col), table.column(q) if q else None, f"{path}: column {col!r}"
            )
            items.append((name, "column", times, good))
    else:
        assert layout.tag is not None and layout.value is not None
        pf = _open(path, layout.tag)
        table = _guard(path, pf.read, columns=layout.columns_for(()))
        times = layout_times(path, table, layout, opts.sample_time, warns)
        warns += null_tag_warning(path, table.column(layout.tag).null_count, layout.tag)
        names, groups = group_rows(table.column(layout.tag))
        good = good_samples(
            table.column(layout.value),
            table.column(layout.quality) if layout.quality else None,
            f"{path}: value column {layout.value!r}",
        )
        items = [
            (name, "tag", times.take(idx), good[idx])
            for name, idx in zip(names, groups, strict=True)
        ]
    return SignalList(summaries(items, timezone=opts.timezone, path=path), warns)
