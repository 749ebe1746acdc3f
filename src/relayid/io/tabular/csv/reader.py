"""The CSV reader's ``read`` and ``list_signals``: the layout, the signals and the file's
time zone."""

from __future__ import annotations

import dataclasses
import os
import re
from collections.abc import Mapping
from typing import Any

from ....errors import ReaderError
from ....records import Recording, Warning_
from ..._base import BackgroundHash, ReadOptions, SignalList
from ...roles import resolve_roles
from ..assemble import (
    assemble,
    layout_times,
    long_signals,
    null_tag_warning,
    summaries,
    wide_signals,
)
from ..layout import Layout, detect_layout, group_rows, tag_mask, time_unit_from_name
from ..times import STYLES
from ..values import bool_array, good_samples
from .sniffing import _HEAD, Dialect, _fields, dialect
from .table import _junk_warning, _read_table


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
    from ..times import sample_zone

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
