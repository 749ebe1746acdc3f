"""How a historian export holds its signals, detected from the column names (:func:`detect_layout`).

* **wide** -- a time column and one column per signal (``timestamp, TIC101.OP, TIC101.PV``),
  optionally a quality column per signal (``TIC101.PV Quality``, ``PV_status`` ...);
* **long** (narrow) -- one row per sample: a tag column, a time column, a value column and
  optionally a quality/status column and a unit column.

The rows of each tag of a long export: :func:`group_rows`, :func:`tag_mask`.
Heavy imports (pyarrow) happen inside the functions.
"""

from __future__ import annotations

import re
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...errors import ReaderError
from .values import arrow_numpy, string_array

__all__ = [
    "Layout",
    "detect_layout",
    "split_unit",
    "time_unit_from_name",
    "tag_strings",
    "group_rows",
    "tag_runs",
    "tag_mask",
]

_TIME_KEYS = {
    "t",
    "time",
    "times",
    "timestamp",
    "timestamps",
    "datetime",
    "date",
    "datum",
    "zeit",
    "ts",
    "timeutc",
    "utctime",
    "timestamputc",
    "datetimeutc",
    "timelocal",
    "localtime",
    "timestamplocal",
    "pitime",
    "seconds",
    "second",
    "sec",
    "secs",
    "elapsed",
    "elapsedtime",
    "elapsedseconds",
    "ms",
    "millis",
    "milliseconds",
    "timems",
    "timestampms",
    "timens",
    "timeus",
    "micros",
    "us",
    "ns",
    "tseconds",
    "timesec",
    "timestamp1",
    "timeofday",
    "datetimestamp",
    "sampletime",
    "eventtime",
    "_time",
}
_DATE_KEYS = {"date", "datum", "day", "dateutc", "datelocal"}
_CLOCK_KEYS = {"time", "zeit", "uhrzeit", "timeofday", "clock", "timeutc", "timelocal", "hora"}
_TAG_KEYS = {
    "tag",
    "tagname",
    "tags",
    "name",
    "point",
    "pointname",
    "pointtag",
    "signal",
    "signalname",
    "item",
    "itemid",
    "itemname",
    "variable",
    "channel",
    "series",
    "sensor",
    "metric",
    "topic",
    "key",
    "id",
    "nodeid",
    "attribute",
}
_VALUE_KEYS = {
    "value",
    "val",
    "values",
    "v",
    "reading",
    "measurement",
    "pointvalue",
    "numericvalue",
    "floatvalue",
    "data",
    "result",
}
_QUALITY_KEYS = {
    "quality",
    "status",
    "q",
    "qual",
    "qualitycode",
    "statuscode",
    "flag",
    "flags",
    "questionable",
    "isgood",
    "qualitydetail",
    "opcquality",
    "good",
}
_UNIT_KEYS = {"unit", "units", "eu", "engunits", "engineeringunits", "uom"}
_QUALITY_SUFFIX = re.compile(
    r"^(?P<base>.+?)[ ._\-]*[\[(]?(quality|status|qual|qualitycode|statuscode|q)[\])]?$",
    re.IGNORECASE,
)
_UNIT_SUFFIX = re.compile(
    r"^(?P<base>.*?\S)\s*(\[(?P<u1>[^\[\]]{1,20})\]|\((?P<u2>[^()]{1,20})\))$"
)


def _key(name: str) -> str:
    return re.sub(r"[^0-9a-z_]", "", name.strip().lower()).replace("_", "") or name.strip()


def split_unit(name: str) -> tuple[str, str | None]:
    """``"PV [degC]" -> ("PV", "degC")``; names without a bracketed unit come back unchanged."""
    m = _UNIT_SUFFIX.match(name.strip())
    if not m:
        return name, None
    return m.group("base"), (m.group("u1") or m.group("u2")).strip()


@dataclass(frozen=True)
class Layout:
    """How a table holds its signals.

    ``signals`` maps a signal name (a column name without its bracketed unit, or a tag) to the
    column that holds it (wide) -- for long layouts it is empty until the tags are known.
    """

    kind: str  # "wide" | "long"
    time: str | None  # the time column (None: no time column, use sample_time)
    signals: Mapping[str, str] = field(default_factory=dict)  # wide: name -> column
    units: Mapping[str, str] = field(default_factory=dict)  # wide: name -> unit
    quality_of: Mapping[str, str] = field(default_factory=dict)  # wide: name -> quality column
    tag: str | None = None
    value: str | None = None
    quality: str | None = None
    unit: str | None = None
    time_unit: str | None = None  # unit of a numeric time column from its name ("ms", "s" ...)
    date: str | None = None  # a separate date column, joined with the time-of-day column

    def columns_for(self, names: Iterable[str]) -> list[str]:
        """The columns needed to read the signals ``names`` (wide) or any tag (long)."""
        cols: list[str] = [self.time] if self.time else []
        if self.date:
            cols.insert(0, self.date)
        if self.kind == "long":
            cols += [c for c in (self.tag, self.value, self.quality, self.unit) if c]
        else:
            for n in names:
                cols.append(self.signals[n])
                if n in self.quality_of:
                    cols.append(self.quality_of[n])
        return list(dict.fromkeys(cols))


def time_unit_from_name(name: str) -> str | None:
    base, unit = split_unit(name)
    k = _key(unit) if unit else _key(base)
    for suffix, u in (
        ("ns", "ns"),
        ("nanos", "ns"),
        ("us", "us"),
        ("micros", "us"),
        ("ms", "ms"),
        ("millis", "ms"),
        ("milliseconds", "ms"),
        ("seconds", "s"),
        ("sec", "s"),
        ("secs", "s"),
    ):
        if k == suffix or k.endswith(suffix) and len(k) > len(suffix):
            return u
    if unit and _key(unit) == "s":
        return "s"
    if re.search(r"[_ ]s$", base.strip().lower()):
        return "s"
    return None


def detect_layout(
    path: str,
    names: Sequence[str],
    *,
    time_column: str | None = None,
    tag_column: str | None = None,
    value_column: str | None = None,
    quality_column: str | None = None,
    time_like: Mapping[str, bool] | None = None,
) -> Layout:
    """Wide or long, and which column is what, from the header.

    Parameters
    ----------
    names : the column names in file order
    time_column, tag_column, value_column, quality_column : overrides (``ReadOptions``)
    time_like : optional ``{column: bool}`` -- whether a column's values look like times (for
        files whose time column has no telling name, e.g. Parquet timestamp columns)

    Raises
    ------
    ReaderError
        An override names a column the file does not have.
    """
    _check_overrides(
        path,
        names,
        (
            ("time", time_column),
            ("tag", tag_column),
            ("value", value_column),
            ("quality", quality_column),
        ),
    )
    keys = {n: _key(split_unit(n)[0]) for n in names}
    time, date = _time_columns(names, keys, time_column, time_like)
    tag = tag_column or _first(names, keys, _TAG_KEYS, [time, date])
    value = value_column or _first(names, keys, _VALUE_KEYS, [time, tag, date])
    time_unit = time_unit_from_name(time) if time and not date else None
    is_long = (
        tag is not None
        and value is not None
        and (tag_column is not None or value_column is not None or len(names) <= 12)
    )
    if is_long:
        quality = quality_column or _first(names, keys, _QUALITY_KEYS, [time, tag, value])
        unit = _first(names, keys, _UNIT_KEYS, [time, tag, value, quality])
        return Layout(
            "long",
            time,
            tag=tag,
            value=value,
            quality=quality,
            unit=unit,
            time_unit=time_unit,
            date=date,
        )
    rest = [n for n in names if n not in (time, date) and n.strip()]  # unnamed: trailing delimiters
    quality_cols = _quality_columns(rest, quality_column)
    signals, units = _signal_columns(rest, set(quality_cols.values()))
    quality_of = {name: quality_cols[col] for name, col in signals.items() if col in quality_cols}
    return Layout(
        "wide",
        time,
        signals=signals,
        units=units,
        quality_of=quality_of,
        time_unit=time_unit,
        date=date,
    )


def _check_overrides(
    path: str, names: Sequence[str], overrides: Iterable[tuple[str, str | None]]
) -> None:
    """Each ``(what, column)`` override (``--what-column``) names a column of the file."""
    for what, col in overrides:
        if col is not None and col not in names:
            raise ReaderError(
                f"{path}: no column {col!r} for the {what} column (--{what}-column, "
                f"{what}_column=); columns: {', '.join(names)}"
            )


def _first(
    names: Sequence[str],
    keys: Mapping[str, str],
    cands: set[str],
    exclude: Iterable[str | None] = (),
) -> str | None:
    """The first column, not in ``exclude``, whose key is one of ``cands``."""
    ex = set(exclude)
    for n in names:
        if n not in ex and keys[n] in cands:
            return n
    return None


def _time_columns(
    names: Sequence[str],
    keys: Mapping[str, str],
    time_column: str | None,
    time_like: Mapping[str, bool] | None,
) -> tuple[str | None, str | None]:
    """The time column and a separate date column (``None``: none), the override first."""
    if time_column is not None:
        return time_column, None
    # separate date and time-of-day columns (data loggers, WinCC, Excel)
    date = _first(names, keys, _DATE_KEYS)
    clock = _first(names, keys, _CLOCK_KEYS, [date])
    if date is not None and clock is not None:
        return clock, date
    time = _first(names, keys, _TIME_KEYS)
    if time is None and time_like:
        time = next((n for n in names if time_like.get(n)), None)
    if time is None:
        time = next((n for n in names if re.search(r"time|date|stamp", keys[n])), None)
    return time, None


def _quality_columns(rest: Sequence[str], quality_column: str | None) -> dict[str, str]:
    """Value column -> its quality column (``TIC101.PV Quality``, ``PV_status`` ...), or every
    column -> the ``--quality-column``."""
    if quality_column is not None:
        return {n: quality_column for n in rest if n != quality_column}
    quality_cols: dict[str, str] = {}
    plain = set(rest)
    by_base = {split_unit(n)[0]: n for n in rest}
    for n in rest:
        m = _QUALITY_SUFFIX.match(n.strip())
        if not m or m.group("base") == n:
            continue
        base = m.group("base")
        col = base if base in plain else by_base.get(base)
        if col is not None and col != n:
            quality_cols[col] = n
    return quality_cols


def _signal_columns(rest: Sequence[str], qset: set[str]) -> tuple[dict[str, str], dict[str, str]]:
    """Signal name -> column and signal name -> unit of a wide table's value columns (a
    column's name without its bracketed unit, where that is unambiguous)."""
    plain = set(rest)
    signals: dict[str, str] = {}
    units: dict[str, str] = {}
    stripped = [split_unit(n) for n in rest if n not in qset]
    counts = Counter(b for b, _ in stripped)
    for n in rest:
        if n in qset:
            continue
        base, unit = split_unit(n)
        name = base if counts[base] == 1 and base not in plain - {n} else n
        signals[name] = n
        if unit:
            units[name] = unit
    return signals, units


def tag_strings(arr: Any) -> Any:
    """A tag column chunk as strings (dictionary-decoded)."""
    import pyarrow as pa

    if pa.types.is_dictionary(arr.type):
        arr = arr.dictionary_decode()
    if not (pa.types.is_string(arr.type) or pa.types.is_large_string(arr.type)):
        arr = arr.cast(pa.string())
    return arr


def tag_runs(tags: Any) -> list[tuple[int, int, str]] | None:
    """The runs ``(start, stop, tag)`` of a dictionary-encoded tag column (a ChunkedArray),
    found chunk by chunk: a chunk of one code is one run (its codes' least and greatest, no
    array written), others are split where the code changes; runs of one tag that meet are
    joined.  None (no runs: the caller's general way) when a chunk is not dictionary-encoded,
    holds nulls, or its dictionary holds a null or a tag twice.

    A plant-wide export sorted by tag is mostly chunks of one tag: this spares the mask or the
    combined codes of every row read (21 MB of fresh pages for a month of two tags at 1 s)."""
    import pyarrow as pa

    chunks = tags.chunks if isinstance(tags, pa.ChunkedArray) else [tags]
    runs: list[tuple[int, int, str]] = []
    off = 0
    for ch in chunks:
        n = len(ch)
        if not pa.types.is_dictionary(ch.type) or ch.null_count:
            return None
        if n == 0:
            continue
        names = tag_strings(ch.dictionary).to_pylist()
        if None in names or len(set(names)) != len(names):
            return None
        codes = arrow_numpy(ch.indices)
        lo, hi = int(codes.min()), int(codes.max())
        if lo == hi:
            parts = [(off, off + n, str(names[lo]))]
        else:
            starts = np.flatnonzero(np.concatenate(([True], codes[1:] != codes[:-1])))
            stops = np.append(starts[1:], n)
            parts = [
                (off + a, off + b, str(names[c]))
                for a, b, c in zip(
                    starts.tolist(), stops.tolist(), codes[starts].tolist(), strict=True
                )
            ]
        for a, b, name in parts:
            if runs and runs[-1][2] == name and runs[-1][1] == a:
                runs[-1] = (runs[-1][0], b, name)
            else:
                runs.append((a, b, name))
        off += n
    return runs


def group_rows(tags: Any) -> tuple[list[str], list[Any]]:
    """Tag names (in order of first appearance) and the rows of each: a ``slice`` when the
    tag's rows are one contiguous run (exports sorted by tag), else an index array."""
    import pyarrow as pa
    import pyarrow.compute as pc

    runs = tag_runs(tags)
    if runs is not None and len({name for *_, name in runs}) == len(runs):
        return [name for *_, name in runs], [slice(a, b) for a, b, _ in runs]
    col = tags.combine_chunks() if isinstance(tags, pa.ChunkedArray) else tags
    if not pa.types.is_dictionary(col.type):
        col = pc.dictionary_encode(tag_strings(col))
    ind = col.indices if col.indices.null_count == 0 else col.indices.fill_null(-1)
    # (the codes as Arrow holds them, a view: a copy to int64 of a month's two tags at 1 s
    # was 41 MB of fresh pages)
    codes = arrow_numpy(ind)
    names = tag_strings(col.dictionary).to_pylist()
    if codes.size == 0:
        return [], []
    starts = np.flatnonzero(np.concatenate(([True], codes[1:] != codes[:-1])))
    run_codes = codes[starts]
    out: list[tuple[int, str, Any]] = []
    if np.unique(run_codes).size == run_codes.size:  # one run per tag: slices, no copies
        stops = np.append(starts[1:], codes.size)
        for a, b, c in zip(starts.tolist(), stops.tolist(), run_codes.tolist(), strict=True):
            if c >= 0:
                out.append((a, str(names[c]), slice(a, b)))
    else:
        order = np.argsort(codes, kind="stable")
        sc = codes[order]
        cuts = np.flatnonzero(sc[1:] != sc[:-1]) + 1
        for g in np.split(order, cuts):
            c = int(codes[g[0]])
            if c >= 0:
                out.append((int(g[0]), str(names[c]), g))  # stable: g[0] is the first row
    out.sort(key=lambda item: item[0])
    return [n for _, n, _ in out], [g for _, _, g in out]


def _false_for_null(mask: Any) -> Any:
    """``fill_null(mask, False)`` without a pyarrow scalar (which imports pandas)."""
    import pyarrow.compute as pc

    return pc.and_kleene(mask, pc.is_valid(mask)) if mask.null_count else mask


def tag_mask(col: Any, wanted: Sequence[str]) -> np.ndarray:
    """Boolean mask (numpy) of the rows of ``col`` (ChunkedArray) whose tag is in ``wanted``;
    dictionary chunks are looked up by their codes in numpy (pyarrow's ``take`` of a boolean
    array by the codes is several times slower)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    value_set = string_array(wanted)
    out = []
    for ch in col.chunks:
        if pa.types.is_dictionary(ch.type):
            dm = arrow_numpy(pc.is_in(tag_strings(ch.dictionary), value_set=value_set), False)
            ind = ch.indices
            codes = arrow_numpy(ind, -1) if ind.null_count else arrow_numpy(ind)
            out.append(np.append(dm, False)[codes])  # a null code (-1) is not wanted
        else:
            out.append(arrow_numpy(_false_for_null(pc.is_in(tag_strings(ch), value_set=value_set))))
    if not out:
        return np.zeros(0, bool)
    return np.concatenate(out) if len(out) != 1 else out[0]
