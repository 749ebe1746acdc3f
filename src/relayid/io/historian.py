"""What CSV and Parquet historian exports have in common: layouts, times, bad values.

Layouts (detected from the column names, see :func:`detect_layout`):

* **wide** -- a time column and one column per signal (``timestamp, TIC101.OP, TIC101.PV``),
  optionally a quality column per signal (``TIC101.PV Quality``, ``PV_status`` ...);
* **long** (narrow) -- one row per sample: a tag column, a time column, a value column and
  optionally a quality/status column and a unit column.

Times (:func:`parse_times`): ISO 8601 with ``Z`` or an offset, naive ISO 8601, historian styles
(``05-Mar-2026 08:00:00.000``, ``05-Mar-26 08:00:00``, ``2026/03/05 08:00:00``,
``05.03.2026 08:00:00``, ``3/5/2026 8:00:00 AM``, ``05/03/2026 08:00``), epoch
seconds/ms/us/ns (by magnitude, or by a unit in the column name), plain seconds, ``HH:MM:SS``
elapsed time.  Naive local times are converted with :func:`localize` (``--timezone``).

**Ambiguous local times** (the repeated hour when DST ends) are resolved by the order of the
data: a sample in the repeated hour is taken as the *first* pass (summer time) until the wall
clock of that signal steps back (or repeats) inside the repeated hour; from that sample on it is
the *second* pass (standard time).  When a signal's samples never step back inside the repeated
hour the order cannot tell; they are taken as the first pass and a warning says how many.
Non-existent local times (the skipped hour when DST starts) get the offset in force before the
change (like :mod:`zoneinfo` with ``fold=0``) and a warning.

Bad values (:func:`numeric_values`, :func:`quality_good`): PI digital states (``Bad Input``,
``I/O Timeout`` ... any text that is not a number), empty cells of long exports, NaN and inf,
and samples whose quality is not good are dropped and counted per signal.

Heavy imports (pyarrow, numpy's friends) happen inside the functions.
"""

from __future__ import annotations

import datetime as _dt
import re
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ReaderError
from ..records import Recording, Signal, SourceInfo, Warning_, handover
from ._base import BackgroundHash

if TYPE_CHECKING:  # pragma: no cover
    import pyarrow as pa

__all__ = [
    "PI_DIGITAL_STATES",
    "Layout",
    "Times",
    "RawSignal",
    "detect_layout",
    "split_unit",
    "parse_times",
    "localize",
    "numeric_values",
    "quality_good",
    "assemble",
    "summaries",
    "good_samples",
    "tag_strings",
    "group_rows",
    "as_indices",
    "tag_mask",
    "tag_mask_numpy",
    "BackgroundHash",
]

_NS = 1_000_000_000

#: PI "SYSTEM" digital states (and a few from other historians); any non-number is dropped,
#: these are just named in the warning.
PI_DIGITAL_STATES: tuple[str, ...] = (
    "Bad Input",
    "I/O Timeout",
    "Shutdown",
    "No Data",
    "Pt Created",
    "Comm Fail",
    "Scan Off",
    "Scan On",
    "Calc Failed",
    "Calc Timeout",
    "Calc Overflow",
    "Calc Off",
    "Over Range",
    "Under Range",
    "Bad",
    "Bad Data",
    "Bad Output",
    "Bad Quality",
    "Bad Value",
    "Configure",
    "Intf Shut",
    "Equip Fail",
    "Invalid Data",
    "Invalid Float",
    "Failed",
    "No Sample",
    "No Result",
    "Not Connect",
    "Out of Serv",
    "Out of Service",
    "Arc Off-line",
    "Wrong Type",
    "Inp OutRange",
    "Overflow_st",
    "Access Denied",
    "Manual",
    "Doubtful",
    "Set to Bad",
    "Error",
    "Snapfix",
    "Unit Down",
    "Not Converge",
    "Bad Total",
    "Under LCL",
    "Over UCL",
    "Under LSL",
    "Over USL",
    "Digital State",
    "Good",
)
_STATE_BY_KEY = {s.lower(): s for s in PI_DIGITAL_STATES}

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


def _bits(buf: Any, off: int, n: int) -> np.ndarray:
    bits = np.unpackbits(np.frombuffer(buf, np.uint8), bitorder="little")
    return bits[off : off + n].astype(bool)


def _no_nulls(arr: Any) -> Any:
    """``arr`` with its validity bitmap dropped (the values under the nulls are whatever the
    buffer holds)."""
    import pyarrow as pa

    return pa.Array.from_buffers(arr.type, len(arr), [None, arr.buffers()[1]], 0, arr.offset)


def arrow_numpy(arr: Any, fill: Any = None) -> np.ndarray:
    """A pyarrow array (or chunked array) as numpy, like ``to_numpy(zero_copy_only=False)``
    (with ``fill``: like ``fill_null(fill).to_numpy(...)``), without importing pandas when it
    can: pyarrow's ``to_numpy``, ``pa.scalar`` and ``fill_null`` import pandas (0.8 s of a small
    log's analysis).  Fixed-width numbers and booleans are read from their buffers (a view, or
    the bits unpacked; nulls set to ``fill``); anything else goes through pyarrow."""
    import pyarrow as pa

    if isinstance(arr, pa.ChunkedArray):
        arr = arr.combine_chunks() if arr.num_chunks != 1 else arr.chunk(0)
    typ = arr.type
    n, off = len(arr), arr.offset
    if (
        arr.null_count
        and fill is not None
        and (pa.types.is_boolean(typ) or pa.types.is_floating(typ) or pa.types.is_integer(typ))
    ):
        valid = _bits(arr.buffers()[0], off, n)
        vals = arrow_numpy(_no_nulls(arr))
        out = np.array(vals, copy=True)
        out[~valid] = fill
        return out
    if arr.null_count and fill is not None:
        return np.asarray(arr.fill_null(fill).to_numpy(zero_copy_only=False))
    if arr.null_count == 0:
        if pa.types.is_boolean(typ):
            buf = arr.buffers()[1]
            return np.zeros(n, bool) if buf is None else _bits(buf, off, n)
        if (
            pa.types.is_floating(typ) or pa.types.is_integer(typ) or pa.types.is_timestamp(typ)
        ) and typ.bit_width % 8 == 0:
            buf = arr.buffers()[1]
            dt = np.dtype(f"<f{typ.bit_width // 8}") if pa.types.is_floating(typ) else None
            if dt is None:
                signed = pa.types.is_signed_integer(typ) or pa.types.is_timestamp(typ)
                dt = np.dtype(f"<{'i' if signed else 'u'}{typ.bit_width // 8}")
            if buf is None:
                return np.zeros(n, dt)
            out = np.frombuffer(buf, dt, count=off + n)[off:]
            if pa.types.is_timestamp(typ):
                out = out.view(f"datetime64[{typ.unit}]")
            return out
    return np.asarray(arr.to_numpy(zero_copy_only=False))


def _key(name: str) -> str:
    return re.sub(r"[^0-9a-z_]", "", name.strip().lower()).replace("_", "") or name.strip()


def split_unit(name: str) -> tuple[str, str | None]:
    """``"PV [degC]" -> ("PV", "degC")``; names without a bracketed unit come back unchanged."""
    m = _UNIT_SUFFIX.match(name.strip())
    if not m:
        return name, None
    return m.group("base"), (m.group("u1") or m.group("u2")).strip()


# --------------------------------------------------------------------------------------------
# layout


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


def _time_unit_from_name(name: str) -> str | None:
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
    for what, col in (
        ("time", time_column),
        ("tag", tag_column),
        ("value", value_column),
        ("quality", quality_column),
    ):
        if col is not None and col not in names:
            raise ReaderError(
                f"{path}: no column {col!r} for --{what}-column; columns: {', '.join(names)}"
            )
    keys = {n: _key(split_unit(n)[0]) for n in names}

    def first(cands: set[str], exclude: Iterable[str | None] = ()) -> str | None:
        ex = set(exclude)
        for n in names:
            if n not in ex and keys[n] in cands:
                return n
        return None

    time = time_column
    date = None
    if time is None:  # separate date and time-of-day columns (data loggers, WinCC, Excel)
        date = first(_DATE_KEYS)
        clock = first(_CLOCK_KEYS, [date])
        if date is not None and clock is not None:
            time = clock
        else:
            date = None
    if time is None:
        time = first(_TIME_KEYS)
    if time is None and time_like:
        time = next((n for n in names if time_like.get(n)), None)
    if time is None:
        time = next((n for n in names if re.search(r"time|date|stamp", keys[n])), None)
    tag = tag_column or first(_TAG_KEYS, [time, date])
    value = value_column or first(_VALUE_KEYS, [time, tag, date])
    is_long = (
        tag is not None
        and value is not None
        and (tag_column is not None or value_column is not None or len(names) <= 12)
    )
    if is_long:
        quality = quality_column or first(_QUALITY_KEYS, [time, tag, value])
        unit = first(_UNIT_KEYS, [time, tag, value, quality])
        return Layout(
            "long",
            time,
            tag=tag,
            value=value,
            quality=quality,
            unit=unit,
            time_unit=_time_unit_from_name(time) if time and not date else None,
            date=date,
        )
    # wide
    rest = [n for n in names if n not in (time, date) and n.strip()]  # unnamed: trailing delimiters
    quality_cols: dict[str, str] = {}  # value column -> its quality column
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
    if quality_column is not None:
        quality_cols = {n: quality_column for n in rest if n != quality_column}
    qset = set(quality_cols.values())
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
    quality_of = {name: quality_cols[col] for name, col in signals.items() if col in quality_cols}
    return Layout(
        "wide",
        time,
        signals=signals,
        units=units,
        quality_of=quality_of,
        time_unit=_time_unit_from_name(time) if time and not date else None,
        date=date,
    )


# --------------------------------------------------------------------------------------------
# times


@dataclass
class Times:
    """Parsed times of a column, one entry per row.

    ``ns`` int64 nanoseconds since 1970 (UTC when ``kind == "utc"``, wall clock when
    ``"naive"``), or ``seconds`` float64 relative seconds when ``kind == "relative"``.
    ``valid`` marks rows whose time parsed.
    """

    kind: str  # "utc" | "naive" | "relative"
    valid: np.ndarray
    ns: np.ndarray | None = None
    seconds: np.ndarray | None = None
    style: str = ""
    notes: list[Warning_] = field(default_factory=list)
    bad_examples: list[str] = field(default_factory=list)

    def take(self, idx: np.ndarray | slice) -> Times:
        """The rows ``idx`` (a ``slice`` is a view, no copy)."""
        return Times(
            self.kind,
            self.valid[idx],
            None if self.ns is None else self.ns[idx],
            None if self.seconds is None else self.seconds[idx],
            self.style,
        )


_MONTHS = ("jan", "feb", "mar", "apr", "may", "jun", "jul", "aug", "sep", "oct", "nov", "dec")
_MONTHS_EXTRA = {"mrz": 3, "mär": 3, "mai": 5, "okt": 10, "dez": 12, "mei": 5, "okt.": 10}
_TZ = r"(?:\s*(?P<tz>Z|UTC|GMT|[+-]\d{2}(?::?\d{2})?))?"
_HMS = r"(?P<H>\d{1,2}):(?P<M>\d{2})(?::(?P<S>\d{2})(?P<f>[.,]\d+)?)?(?:\s*(?P<ampm>[AaPp][Mm]))?"
#: (style name, regex with named groups); ``a``/``b`` are day/month in an order decided later.
_STYLES: tuple[tuple[str, str], ...] = (
    ("iso8601", r"^(?P<Y>\d{4})-(?P<m>\d{1,2})-(?P<d>\d{1,2})(?:[T ]+" + _HMS + r")?" + _TZ + "$"),
    (
        "ymd-slash",
        r"^(?P<Y>\d{4})/(?P<m>\d{1,2})/(?P<d>\d{1,2})(?:[T ]+" + _HMS + r")?" + _TZ + "$",
    ),
    (
        "dd-Mon-yyyy",
        r"^(?P<d>\d{1,2})[- ](?P<mon>[A-Za-zä]{3,4})\.?[- ](?P<Y>\d{4}|\d{2})(?:[ T:]+"
        + _HMS
        + r")?"
        + _TZ
        + "$",
    ),
    (
        "dd.mm.yyyy",
        r"^(?P<d>\d{1,2})\.(?P<m>\d{1,2})\.(?P<Y>\d{4}|\d{2})(?:[ T]+" + _HMS + r")?" + _TZ + "$",
    ),
    (
        "a/b/yyyy",
        r"^(?P<a>\d{1,2})/(?P<b>\d{1,2})/(?P<Y>\d{4}|\d{2})(?:[ T]+" + _HMS + r")?" + _TZ + "$",
    ),
    ("a-b-yyyy", r"^(?P<a>\d{1,2})-(?P<b>\d{1,2})-(?P<Y>\d{4})(?:[ T]+" + _HMS + r")?" + _TZ + "$"),
    ("elapsed", r"^(?P<H>\d{1,3}):(?P<M>\d{2}):(?P<S>\d{2})(?P<f>[.,]\d+)?$"),
)
_NUMBER = re.compile(r"^\s*[+-]?(\d+([.,]\d*)?|[.,]\d+)([eE][+-]?\d+)?\s*$")


def _is_string(t: pa.DataType) -> bool:
    import pyarrow as pa

    return bool(
        pa.types.is_string(t)
        or pa.types.is_large_string(t)
        or pa.types.is_dictionary(t)
        or pa.types.is_string_view(t)
    )


def _as_string_array(arr: Any) -> Any:
    import pyarrow as pa
    import pyarrow.compute as pc

    if isinstance(arr, pa.ChunkedArray):
        arr = arr.combine_chunks() if arr.num_chunks != 1 else arr.chunk(0)
    if pa.types.is_dictionary(arr.type):
        arr = arr.cast(arr.type.value_type)
    if not (pa.types.is_string(arr.type) or pa.types.is_large_string(arr.type)):
        arr = pc.cast(arr, pa.string())
    return pc.utf8_trim_whitespace(arr)


def _sample(strings: Any, k: int = 200) -> list[str]:
    import pyarrow.compute as pc

    nn = pc.drop_null(strings)
    n = len(nn)
    if n <= k:
        vals = nn.to_pylist()
    else:
        vals = nn.slice(0, k // 2).to_pylist() + nn.slice(n - k // 2).to_pylist()
    return [v for v in vals if v]


def _days_from_civil(y: np.ndarray, m: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Days since 1970-01-01 of proleptic Gregorian dates (vectorised, H. Hinnant's algorithm)."""
    y = y - (m <= 2)
    era = np.floor_divide(y, 400)
    yoe = y - era * 400
    mp = (m + 9) % 12
    doy = (153 * mp + 2) // 5 + d - 1
    doe = yoe * 365 + yoe // 4 - yoe // 100 + doy
    return era * 146097 + doe - 719468


class _RegexFields:
    """The named groups of a style's regex, extracted by pyarrow (any widths)."""

    def __init__(self, strings: Any, regex: str) -> None:
        import pyarrow.compute as pc

        self.st = pc.extract_regex(strings, regex)
        self.ok = self.st.is_valid()
        self.matched = np.asarray(arrow_numpy(self.ok), dtype=bool)
        self.n = len(strings)

    def text(self, g: str) -> Any:
        import pyarrow as pa
        import pyarrow.compute as pc

        return pc.if_else(self.ok, self.st.field(g), pa.scalar("", pa.string()))

    def ints(self, g: str, default: int) -> np.ndarray:
        import pyarrow as pa
        import pyarrow.compute as pc

        arr = self.text(g)
        arr = pc.if_else(pc.equal(arr, ""), pa.scalar(None, pa.string()), arr)
        v = pc.cast(arr, pa.int64(), safe=False).fill_null(default)
        return np.asarray(arrow_numpy(v), dtype=np.int64)

    def frac_ns(self) -> np.ndarray:
        import pyarrow as pa
        import pyarrow.compute as pc

        fs = pc.replace_substring(self.text("f"), ",", ".")
        fs = pc.binary_join_element_wise(pa.scalar("0"), fs, "")
        frac = np.asarray(arrow_numpy(pc.cast(fs, pa.float64())))
        return np.round(frac * _NS).astype(np.int64)

    def ampm(self) -> tuple[np.ndarray, np.ndarray]:
        import pyarrow.compute as pc

        ap = pc.utf8_lower(self.text("ampm"))
        pm = np.asarray(arrow_numpy(pc.equal(ap, "pm")), dtype=bool)
        has = np.asarray(arrow_numpy(pc.not_equal(ap, "")), dtype=bool)
        return has, pm

    def month(self) -> np.ndarray:
        import pyarrow as pa
        import pyarrow.compute as pc

        mon = pc.utf8_lower(pc.utf8_slice_codeunits(self.text("mon"), 0, 3))
        names = list(_MONTHS) + list(_MONTHS_EXTRA)
        nums = list(range(1, 13)) + list(_MONTHS_EXTRA.values())
        idx = pc.index_in(mon, value_set=pa.array(names))
        idxn = np.asarray(arrow_numpy(idx, fill=-1), dtype=np.int64)
        return np.where(idxn >= 0, np.asarray(nums + [0])[idxn], 0)

    def tz(self) -> tuple[np.ndarray, np.ndarray]:
        import pyarrow as pa
        import pyarrow.compute as pc

        tzs = self.text("tz")
        has_tz = np.asarray(arrow_numpy(pc.not_equal(tzs, "")), dtype=bool)
        z = pc.replace_substring(
            pc.replace_substring(pc.replace_substring(tzs, "UTC", "Z"), "GMT", "Z"), ":", ""
        )
        sign = np.where(np.asarray(arrow_numpy(pc.starts_with(z, "-"))), -1, 1)

        def part(a: int, b: int) -> np.ndarray:
            x = pc.utf8_slice_codeunits(z, a, b)
            x = pc.if_else(pc.equal(x, ""), "0", x)
            return np.asarray(arrow_numpy(pc.cast(x, pa.int64(), safe=False)))

        return has_tz, sign * (part(1, 3) * 3600 + part(3, 5) * 60)


class _FixedFields:
    """The same groups cut from fixed columns of the raw bytes, when every value has the width
    and the literal characters of the first (``05-Mar-2026 08:00:00.000`` exports): no regex,
    a few numpy operations on an ``(n, width)`` byte matrix."""

    def __init__(self, mat: np.ndarray, spans: dict[str, tuple[int, int]]) -> None:
        self.mat = mat
        self.spans = spans
        self.n = mat.shape[0]
        self.matched = np.ones(self.n, dtype=bool)

    @staticmethod
    def build(strings: Any, regex: str) -> _FixedFields | None:
        import pyarrow as pa
        import pyarrow.compute as pc

        n = len(strings)
        if n < 1000 or strings.null_count or not pa.types.is_string(strings.type):
            return None  # small or irregular columns: the regex path is fine
        lo, hi = pc.min_max(pc.binary_length(strings)).values()
        if lo.as_py() != hi.as_py() or not lo.as_py():
            return None
        w = int(lo.as_py())
        first = strings[0].as_py()
        m = re.match(regex, first)
        if m is None or m.groupdict().get("tz") or not first.isascii():
            return None  # (spans are in characters; the byte matrix needs ASCII)
        offs = np.frombuffer(
            strings.buffers()[1], dtype=np.int32, count=n + 1, offset=strings.offset * 4
        )
        start = int(offs[0])
        data = np.frombuffer(strings.buffers()[2], dtype=np.uint8)
        if len(first.encode()) != w or data.size < start + n * w:
            return None
        mat = data[start : start + n * w].reshape(n, w)
        spans = {g: m.span(g) for g, v in m.groupdict().items() if v}
        lit = np.ones(w, dtype=bool)
        for a, b in spans.values():
            lit[a:b] = False
        ref = np.frombuffer(first.encode(), dtype=np.uint8)
        for lc in np.flatnonzero(lit):  # literal characters equal in every row
            if not (mat[:, lc] == ref[lc]).all():
                return None
        for g, (a, b) in spans.items():
            for c in range(a, b):
                col = mat[:, c]
                if g in ("mon", "ampm"):
                    ok = ((col | 0x20) - ord("a")) < 26
                elif g == "f" and c == a:
                    ok = (col == ord(".")) | (col == ord(","))
                else:
                    ok = (col - 48) < 10  # uint8 wraps below '0'
                if not ok.all():
                    return None
        return _FixedFields(mat, spans)

    def ints(self, g: str, default: int) -> np.ndarray:
        if g not in self.spans:
            return np.full(self.n, default, dtype=np.int64)
        a, b = self.spans[g]
        out = self.mat[:, a].astype(np.int32) - 48
        for c in range(a + 1, b):
            out *= 10
            out += self.mat[:, c]
            out -= 48
        return out.astype(np.int64)

    def frac_ns(self) -> np.ndarray:
        a, b = self.spans["f"]
        digits = b - a - 1
        out = np.zeros(self.n, dtype=np.int64)
        for c in range(a + 1, min(b, a + 10)):
            out = out * 10 + (self.mat[:, c].astype(np.int64) - 48)
        return out * 10 ** max(0, 9 - digits)

    def ampm(self) -> tuple[np.ndarray, np.ndarray]:
        a, _ = self.spans["ampm"]
        pm = (self.mat[:, a] | 0x20) == ord("p")
        return np.ones(self.n, dtype=bool), pm

    def month(self) -> np.ndarray:
        a, _ = self.spans["mon"]
        m = self.mat
        code = (
            ((m[:, a] | 0x20).astype(np.uint32) << 16)
            | ((m[:, a + 1] | 0x20).astype(np.uint32) << 8)
            | (m[:, a + 2] | 0x20).astype(np.uint32)
        )
        table: dict[int, int] = {}
        for nm, num in zip(
            list(_MONTHS) + list(_MONTHS_EXTRA),
            list(range(1, 13)) + list(_MONTHS_EXTRA.values()),
            strict=True,
        ):
            b = nm.encode("latin-1", "replace")[:3]
            if len(b) == 3:
                table[(b[0] << 16) | (b[1] << 8) | b[2]] = num
        keys = np.array(sorted(table), dtype=np.uint32)
        nums = np.array([table[int(k)] for k in keys], dtype=np.int64)
        pos = np.clip(np.searchsorted(keys, code), 0, keys.size - 1)
        return np.where(keys[pos] == code, nums[pos], 0)

    def tz(self) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(self.n, dtype=bool), np.zeros(self.n, dtype=np.int64)


def _parse_styled(strings: Any, style: str, regex: str, path: str, name: str) -> Times:
    """Parse strings of one style: fixed byte columns when every value has the same layout,
    else a vectorised regex extraction."""
    groups = re.findall(r"\?P<(\w+)>", regex)
    fixed = _FixedFields.build(strings, regex)
    F: _RegexFields | _FixedFields
    if fixed is None:
        F = _RegexFields(strings, regex)
    else:
        F = fixed
        groups = [g for g in groups if g in fixed.spans]
    matched = F.matched.copy()
    n = len(strings)
    notes: list[Warning_] = []

    def fld(g: str, default: int = 0) -> np.ndarray:
        if g not in groups:
            return np.full(n, default, dtype=np.int64)
        return F.ints(g, default)

    H, M, S = fld("H"), fld("M"), fld("S")
    frac_ns = F.frac_ns() if "f" in groups else np.zeros(n, dtype=np.int64)
    has_ampm = False
    if "ampm" in groups:
        has, pm = F.ampm()
        has_ampm = bool(has.any())
        bad_h = has & ((H < 1) | (H > 12))
        H = np.where(has, H % 12 + np.where(pm, 12, 0), H)
        matched &= ~bad_h
    if style == "elapsed":
        valid = matched & (M < 60) & (S < 61)
        sec = (H * 3600 + M * 60 + S).astype(np.float64) + frac_ns / _NS
        # a time of day that wraps past midnight continues on the next day
        ok = np.flatnonzero(valid)
        if ok.size > 1:
            wraps = np.zeros(n, dtype=np.float64)
            back = np.diff(sec[ok]) < -43200
            wraps[ok[1:]] = np.cumsum(back) * 86400.0
            sec = sec + wraps
        return Times("relative", valid, seconds=np.where(valid, sec, np.nan), style="HH:MM:SS")
    Y = fld("Y")
    Y = np.where((Y < 100) & (Y >= 0), np.where(Y < 70, 2000 + Y, 1900 + Y), Y)
    if "mon" in groups:
        mo = F.month()
        d = fld("d")
        label = "%d-%b-%Y %H:%M:%S"
    elif "a" in groups:
        a, b = fld("a"), fld("b")
        am = matched & (a > 12)
        bm = matched & (b > 12)
        if am.any() and not bm.any():
            day_first = True
        elif bm.any() and not am.any():
            day_first = False
        else:
            day_first = not has_ampm
            if not am.any() and not bm.any():
                order = "day/month" if day_first else "month/day"
                notes.append(
                    Warning_(
                        "ambiguous-date-order",
                        f"{path}: dates in {name!r} could be day/month or month/day; "
                        f"read as {order}" + (" (AM/PM times)" if has_ampm else ""),
                    )
                )
        d, mo = (a, b) if day_first else (b, a)
        sep = style[1]
        label = f"%d{sep}%m{sep}%Y %H:%M:%S" if day_first else f"%m{sep}%d{sep}%Y %H:%M:%S"
    else:
        d, mo = fld("d"), fld("m")
        label = {
            "iso8601": "ISO 8601",
            "ymd-slash": "%Y/%m/%d %H:%M:%S",
            "dd.mm.yyyy": "%d.%m.%Y %H:%M:%S",
        }[style]
    valid = matched & (mo >= 1) & (mo <= 12) & (d >= 1) & (d <= 31) & (H < 24) & (M < 60) & (S < 61)
    # the calendar arithmetic once per run of equal dates (a recording has few dates)
    ymd = Y * 10000 + mo * 100 + d
    starts = np.flatnonzero(np.concatenate(([True], ymd[1:] != ymd[:-1])))
    ry, rm, rd = Y[starts], np.clip(mo[starts], 1, 12), np.clip(d[starts], 1, 31)
    rdays = _days_from_civil(ry, rm, rd)
    # reject 31 April etc.: the day must not overflow into the next month
    nxt = _days_from_civil(
        np.where(rm == 12, ry + 1, ry), np.where(rm == 12, 1, rm + 1), np.ones_like(rd)
    )
    lengths = np.diff(np.append(starts, ymd.size))
    days = np.repeat(rdays, lengths)
    valid &= np.repeat(rdays < nxt, lengths)
    ns = ((days * 86400 + H * 3600 + M * 60 + S) * _NS + frac_ns).astype(np.int64)
    kind = "naive"
    if "tz" in groups:
        has_tz, offset_s = F.tz()
        if has_tz[valid].any():
            if not has_tz[valid].all():
                raise ReaderError(
                    f"{path}: times in {name!r} mix values with and without a UTC offset"
                )
            kind = "utc"
            ns = ns - offset_s * _NS
            label += " with UTC offset"
    return Times(kind, valid, ns=np.where(valid, ns, 0), style=label, notes=notes)


def _numeric_times(values: np.ndarray, valid: np.ndarray, unit: str | None) -> Times:
    """Epoch seconds/ms/us/ns (by magnitude) or relative seconds (in ``unit``)."""
    finite = valid & np.isfinite(values)
    mag = float(np.nanmedian(np.abs(values[finite]))) if finite.any() else 0.0
    scale = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
    epoch_unit = None
    for u, lo, hi in (("s", 1e8, 1e10), ("ms", 1e11, 1e13), ("us", 1e14, 1e16), ("ns", 1e17, 1e19)):
        if lo <= mag < hi:
            epoch_unit = u
    if epoch_unit is not None and (unit is None or unit == epoch_unit):
        if values.dtype.kind in "iu":
            ns = values.astype(np.int64) * int(round(1e9 * scale[epoch_unit]))
        else:
            ns = np.round(np.where(finite, values, 0) * (1e9 * scale[epoch_unit])).astype(np.int64)
        return Times("utc", finite, ns=np.where(finite, ns, 0), style=f"epoch {epoch_unit}")
    u = unit or "s"
    sec = values.astype(np.float64) * scale[u]
    notes = []
    if unit is None and mag >= 1e19:
        notes.append(
            Warning_(
                "implausible-time-unit",
                f"numeric times of {mag:.3g} are no epoch in s, ms, us or ns (picoseconds?): "
                "read as relative seconds; give the unit in the column name ([ps] is not read)",
            )
        )
    return Times(
        "relative",
        finite,
        seconds=np.where(finite, sec, np.nan),
        style="seconds" if u == "s" else f"relative {u}",
        notes=notes,
    )


def parse_times(arr: Any, *, path: str, name: str, unit: str | None = None) -> Times:
    """Parse a time column (any pyarrow type) into nanoseconds or relative seconds.

    Parameters
    ----------
    arr : pyarrow Array or ChunkedArray
    unit : ``"s"``, ``"ms"``, ``"us"``, ``"ns"`` or None
        Unit of a numeric column, from its name; None: seconds, or the epoch unit that fits
        the magnitude.

    Raises
    ------
    ReaderError
        No value of the column is a time in a known style.
    """
    import pyarrow as pa
    import pyarrow.compute as pc

    if isinstance(arr, pa.ChunkedArray):
        arr = arr.combine_chunks() if arr.num_chunks != 1 else arr.chunk(0)
    t = arr.type
    if pa.types.is_timestamp(t):
        valid = np.asarray(arrow_numpy(arr.is_valid()), dtype=bool)
        as_ns = arr if t.unit == "ns" else pc.cast(arr, pa.timestamp("ns", tz=t.tz))
        ints = as_ns.cast(pa.int64())
        if ints.null_count:
            ints = ints.fill_null(0)
        ns = np.asarray(arrow_numpy(ints), dtype=np.int64)
        return Times("utc" if t.tz else "naive", valid, ns=ns, style=f"timestamp[{t.unit}]")
    if pa.types.is_date(t):
        ts = pc.cast(pc.cast(arr, pa.date32()), pa.timestamp("s"))
        return parse_times(ts, path=path, name=name)
    if pa.types.is_duration(t):
        valid = np.asarray(arrow_numpy(arr.is_valid()), dtype=bool)
        ns = np.asarray(
            arrow_numpy(pc.cast(arr, pa.duration("ns")).cast(pa.int64()).fill_null(0)),
            dtype=np.int64,
        )
        return Times("relative", valid, seconds=np.where(valid, ns / _NS, np.nan), style="duration")
    if pa.types.is_time(t):  # a time of day: seconds since midnight, continuing past midnight
        valid = np.asarray(arrow_numpy(arr.is_valid()), dtype=bool)
        ns = np.asarray(
            arrow_numpy(pc.cast(arr, pa.time64("ns")).cast(pa.int64()).fill_null(0)),
            dtype=np.int64,
        )
        sec = ns / _NS
        ok = np.flatnonzero(valid)
        if ok.size > 1:
            wraps = np.zeros(sec.size)
            wraps[ok[1:]] = np.cumsum(np.diff(sec[ok]) < -43200) * 86400.0
            sec = sec + wraps
        return Times("relative", valid, seconds=np.where(valid, sec, np.nan), style="HH:MM:SS")
    if pa.types.is_integer(t) or pa.types.is_floating(t) or pa.types.is_decimal(t):
        valid = np.asarray(arrow_numpy(arr.is_valid()), dtype=bool)
        if pa.types.is_integer(t):
            vals = np.asarray(arrow_numpy(arr.cast(pa.int64()), fill=0))
        else:
            vals = np.asarray(
                arrow_numpy(arr.cast(pa.float64()), fill=np.nan),
                dtype=np.float64,
            )
        return _numeric_times(vals, valid, unit)
    if not _is_string(t):
        raise ReaderError(f"{path}: time column {name!r} has type {t}, not a time")
    s = _as_string_array(arr)
    sample = _sample(s)
    if not sample:
        raise ReaderError(f"{path}: time column {name!r} has no values")
    nums = sum(1 for v in sample if _NUMBER.match(v))
    if nums >= 0.9 * len(sample):
        s2 = pc.replace_substring(s, ",", ".")
        ok = pc.match_substring_regex(s2, r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
        okn = np.asarray(arrow_numpy(ok, fill=False), dtype=bool)
        vals = np.asarray(
            arrow_numpy(
                pc.cast(pc.if_else(ok, s2, pa.nulls(len(s2), pa.string())), pa.float64()),
                fill=np.nan,
            ),
            dtype=np.float64,
        )
        if all(re.fullmatch(r"[+-]?\d+", v) for v in sample) and okn.any():
            ints = pc.cast(
                pc.if_else(pc.match_substring_regex(s2, r"^[+-]?\d+$"), s2, "0"), pa.int64()
            )
            vals_i = np.asarray(arrow_numpy(ints), dtype=np.int64)
            out = _numeric_times(vals_i, okn, unit)
        else:
            out = _numeric_times(vals, okn, unit)
        out.bad_examples = _bad_examples(s, out.valid)
        return out
    # fast path: ISO 8601 understood by Arrow's own cast
    iso_re = _STYLES[0][1]
    if all(re.match(iso_re, v) for v in sample):
        zoned = [bool(re.search(r"(Z|UTC|GMT|[+-]\d{2}(:?\d{2})?)$", v)) for v in sample]
        tz = "UTC" if all(zoned) else None
        if all(zoned) or not any(zoned):
            try:
                arr_ns = pc.cast(s, pa.timestamp("ns", tz=tz))
                valid = np.asarray(arrow_numpy(arr_ns.is_valid()), dtype=bool)
                ns = np.asarray(
                    arrow_numpy(arr_ns.cast(pa.int64()), fill=0),
                    dtype=np.int64,
                )
                return Times(
                    "utc" if tz else "naive",
                    valid,
                    ns=ns,
                    style="ISO 8601" + (" with UTC offset" if tz else ""),
                )
            except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
                pass  # some bad values or an unusual spelling: the regex parser below
    for style, regex in _STYLES:
        hits = sum(1 for v in sample if re.match(regex, v))
        if hits >= 0.5 * len(sample):
            out = _parse_styled(s, style, regex, path, name)
            out.bad_examples = _bad_examples(s, out.valid)
            return out
    raise ReaderError(
        f"{path}: cannot read the times in column {name!r} (e.g. {sample[0]!r}); "
        "expected ISO 8601, a historian style like '05-Mar-2026 08:00:00.000', epoch or seconds"
    )


def parse_layout_times(table: Any, layout: Layout, *, path: str) -> Times:
    """The times of a table by its layout: one time column, or a date and a time-of-day column
    joined (``05.03.2026`` + ``08:00:00``)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    assert layout.time is not None
    if layout.date is None:
        return parse_times(
            table.column(layout.time), path=path, name=layout.time, unit=layout.time_unit
        )
    parts = []
    for col in (layout.date, layout.time):
        arr = table.column(col)
        if pa.types.is_dictionary(arr.type):
            arr = arr.cast(arr.type.value_type)
        parts.append(pc.utf8_trim_whitespace(pc.cast(arr, pa.string())))
    joined = pc.binary_join_element_wise(parts[0], parts[1], " ")
    return parse_times(joined, path=path, name=f"{layout.date} + {layout.time}")


def _bad_examples(strings: Any, valid: np.ndarray, k: int = 3) -> list[str]:
    bad = np.flatnonzero(~valid)[:k]
    return [str(strings[int(i)].as_py()) for i in bad]


def _zone(tz: str, path: str) -> Any:
    from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

    try:
        return ZoneInfo(tz)
    except (ZoneInfoNotFoundError, ValueError) as err:
        raise ReaderError(
            f"{path}: unknown time zone {tz!r} (use an IANA name such as 'Europe/Amsterdam')"
        ) from err


def _transitions(zone: Any, lo_s: int, hi_s: int) -> tuple[list[int], list[int]]:
    """UTC instants [s] of offset changes in ``[lo_s, hi_s]`` and the offsets [s] around them.

    Returns ``(T, offsets)``, ``len(offsets) == len(T) + 1``: ``offsets[j]`` is in force before
    ``T[j]``.
    """
    utc = _dt.timezone.utc

    def off(s: int) -> int:
        o = _dt.datetime.fromtimestamp(s, tz=utc).astimezone(zone).utcoffset()
        return int(o.total_seconds()) if o is not None else 0

    step = 3600 if hi_s - lo_s < 3 * 366 * 86400 else 86400
    grid = list(range(lo_s, hi_s + step, step))
    offs = [off(s) for s in grid]
    T: list[int] = []
    offsets: list[int] = [offs[0]]
    for i in range(1, len(grid)):
        if offs[i] != offs[i - 1]:
            a, b = grid[i - 1], grid[i]  # off(a) != off(b): bisect to the second
            while b - a > 1:
                mid = (a + b) // 2
                if off(mid) == offs[i - 1]:
                    a = mid
                else:
                    b = mid
            T.append(b)
            offsets.append(offs[i])
    return T, offsets


def localize(
    wall_ns: np.ndarray, tz: str, *, path: str, name: str
) -> tuple[np.ndarray, list[Warning_]]:
    """Naive local wall-clock times [ns] of one signal, in data order -> UTC [ns].

    Ambiguous times (the repeated hour) are resolved by the data order, see the module
    docstring; non-existent times get the offset in force before the change.
    """
    zone = _zone(tz, path)
    notes: list[Warning_] = []
    if wall_ns.size == 0:
        return wall_ns.copy(), notes
    lo = int(wall_ns.min() // _NS) - 2 * 86400
    hi = int(wall_ns.max() // _NS) + 2 * 86400
    T, offsets = _transitions(zone, lo, hi)
    o = np.asarray(offsets, dtype=np.int64) * _NS
    if not T:
        return wall_ns - o[0], notes
    t = np.asarray(T, dtype=np.int64) * _NS
    local_start = t + o[1:]  # local wall time at which segment j (after T[j-1]) starts
    seg = np.searchsorted(local_start, wall_ns, side="right")  # 0 .. len(T)
    utc = wall_ns - o[seg]
    for j in range(len(T)):
        a, b = o[j], o[j + 1]  # offset before and after T[j]
        if b > a:  # spring forward: wall times in [T+a, T+b) do not exist
            gap = (wall_ns >= t[j] + a) & (wall_ns < t[j] + b)
            if gap.any():
                utc[gap] = wall_ns[gap] - a
                when = _dt.datetime.fromtimestamp(int(t[j] // _NS), tz=_dt.timezone.utc)
                notes.append(
                    Warning_(
                        "nonexistent-local-times",
                        f"{path}: {int(gap.sum())} samples of {name!r} have local times that "
                        "do not "
                        f"exist in {tz} (clocks went forward at {when.isoformat()}); read with the "
                        "offset before the change",
                    )
                )
        elif b < a:  # fall back: wall times in [T+b, T+a) happen twice
            amb = np.flatnonzero((wall_ns >= t[j] + b) & (wall_ns < t[j] + a))
            if amb.size == 0:
                continue
            early = wall_ns[amb] - a
            late = wall_ns[amb] - b
            prev_amb = np.concatenate(([False], np.diff(amb) == 1))
            steps = np.flatnonzero(prev_amb & (np.diff(wall_ns[amb], prepend=wall_ns[amb][0]) <= 0))
            if steps.size:
                s0 = steps[0]
                choice = np.where(np.arange(amb.size) < s0, early, late)
            else:
                choice = early
                when = _dt.datetime.fromtimestamp(int(t[j] // _NS), tz=_dt.timezone.utc)
                notes.append(
                    Warning_(
                        "ambiguous-local-times",
                        f"{path}: {amb.size} samples of {name!r} fall in the repeated hour of {tz} "
                        f"(clocks went back at {when.isoformat()}) and their order does not tell "
                        "which pass; read as the first pass (summer time)",
                    )
                )
            utc[amb] = choice
    return utc, notes


# --------------------------------------------------------------------------------------------
# values and quality


def numeric_values(
    arr: Any, *, empty_is_bad: bool, lazy: bool = False
) -> tuple[Any, np.ndarray, Counter[str]]:
    """``(values float64, keep mask, reasons)`` for a value column of any type.

    Text values are trimmed; numbers with a decimal comma are accepted; any other text (PI
    digital states such as ``Bad Input``) is dropped and counted under its own name.  NaN and
    inf are dropped; empty cells are dropped and counted when ``empty_is_bad``.

    With ``lazy``, a float64 column whose every value is finite comes back as a view of its
    buffer (no copy).
    """
    import pyarrow as pa
    import pyarrow.compute as pc

    if (
        lazy
        and arr.type == pa.float64()
        and arr.null_count == 0
        and pc.all(pc.is_finite(arr)).as_py() is not False
    ):
        return arrow_numpy(arr), np.ones(len(arr), dtype=bool), Counter()
    if isinstance(arr, pa.ChunkedArray):
        arr = arr.combine_chunks() if arr.num_chunks != 1 else arr.chunk(0)
    reasons: Counter[str] = Counter()
    t = arr.type
    if pa.types.is_null(t):
        n = len(arr)
        if empty_is_bad and n:
            reasons["empty"] = n
        return np.full(n, np.nan), np.zeros(n, dtype=bool), reasons
    if _is_string(t):
        s = _as_string_array(arr)
        s2 = pc.replace_substring(s, ",", ".")
        ok = pc.match_substring_regex(
            s2, r"^[+-]?((\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|(?i:nan|inf|infinity))$"
        )
        okn = np.asarray(arrow_numpy(ok, fill=False), dtype=bool)
        vals = np.asarray(
            arrow_numpy(
                pc.cast(pc.if_else(ok, s2, pa.nulls(len(s2), pa.string())), pa.float64()),
                fill=np.nan,
            ),
            dtype=np.float64,
        )
        null = np.asarray(arrow_numpy(s.is_null()), dtype=bool)
        empty = null | (arrow_numpy(pc.utf8_length(s), fill=-1) == 0)  # (no "" scalar)
        text = ~okn & ~empty
        if text.any():
            vc = pc.value_counts(s.filter(bool_array(text)))
            for item in vc.to_pylist():
                label = _STATE_BY_KEY.get(str(item["values"]).lower())
                reasons[label or "non-numeric"] += int(item["counts"])
        keep = okn.copy()
    else:
        if pa.types.is_boolean(t):
            arr = arr.cast(pa.int8())
        f64 = arr.cast(pa.float64()) if arr.type != pa.float64() else arr
        if arr.null_count == 0:  # zero-copy, and done when every value is finite
            vals = np.asarray(arrow_numpy(f64), dtype=np.float64)
            finite = np.isfinite(vals)
            if finite.all():
                return vals, finite, reasons
            empty = np.zeros(vals.size, dtype=bool)
        else:
            vals = np.asarray(arrow_numpy(f64, fill=np.nan), np.float64)
            empty = np.asarray(arrow_numpy(arr.is_null()), dtype=bool)
        keep = ~empty
    nan = keep & np.isnan(vals)
    inf = keep & np.isinf(vals)
    if nan.any():
        reasons["NaN"] += int(nan.sum())
    if inf.any():
        reasons["inf"] += int(inf.sum())
    keep &= ~(nan | inf)
    if empty_is_bad and empty.any():
        reasons["empty"] += int(empty.sum())
    return vals, keep, reasons


_GOOD_TEXT = {
    "good",
    "ok",
    "valid",
    "g",
    "true",
    "yes",
    "substituted",
    "annotated",
    "normal",
    "goodlocaloverride",
}


def quality_good(arr: Any) -> tuple[np.ndarray, str]:
    """``(good mask, convention)`` of a quality/status column.

    Text: ``Good...``, ``OK``, ``Valid`` (and PI's ``Substituted``/``Annotated``) are good;
    ``Bad...``, ``Uncertain...``, ``Questionable`` and any other text are not; empty is good.
    Numbers: with any value > 255 an OPC UA StatusCode (good when the two top bits are 0);
    else, when some value has the OPC DA good bits (``q & 0xC0 == 0xC0``, 192 = good), OPC DA
    quality; else a status where 0 is good.  Booleans: True is good.
    """
    import pyarrow as pa
    import pyarrow.compute as pc

    if isinstance(arr, pa.ChunkedArray):
        arr = arr.combine_chunks() if arr.num_chunks != 1 else arr.chunk(0)
    t = arr.type
    n = len(arr)
    if pa.types.is_boolean(t):
        return np.asarray(arrow_numpy(arr, fill=True), dtype=bool), "bool"
    if pa.types.is_integer(t) or pa.types.is_floating(t):
        q = np.asarray(arrow_numpy(arr.cast(pa.float64()), fill=np.nan))
        empty = np.isnan(q)
        return _numeric_quality(np.where(empty, 0, q).astype(np.int64), empty)
    s = pc.utf8_lower(_as_string_array(arr))
    isnum = np.asarray(
        arrow_numpy(pc.match_substring_regex(s, r"^(0x[0-9a-f]+|\d+)$"), fill=False),
        dtype=bool,
    )
    empty = arrow_numpy(pc.utf8_length(s), fill=0) == 0  # (null counts as empty)
    if isnum.any() and (isnum | empty).all():
        vals = [int(v, 0) if v else 0 for v in s.to_pylist()]
        return _numeric_quality(np.asarray(vals, dtype=np.int64), empty)
    key = pc.replace_substring_regex(s, r"[^a-z]", "")
    good = pc.or_(
        pc.is_in(key, value_set=string_array(sorted(_GOOD_TEXT))), pc.starts_with(key, "good")
    )
    g = np.asarray(arrow_numpy(good, fill=False), dtype=bool)
    if n and isnum.any():
        g |= (
            isnum
            & _numeric_quality(
                np.asarray(
                    [int(v, 0) if isnum[i] else 0 for i, v in enumerate(s.to_pylist())],
                    dtype=np.int64,
                ),
                ~isnum,
            )[0]
        )
    return g | empty, "text"


def _numeric_quality(q: np.ndarray, empty: np.ndarray) -> tuple[np.ndarray, str]:
    real = q[~empty]
    if real.size and (real > 255).any():
        return ((q & 0xC0000000) == 0) | empty, "OPC UA status code (good: top bits 00)"
    if real.size and ((real & 0xC0) == 0xC0).any():
        return ((q & 0xC0) == 0xC0) | empty, "OPC DA quality (good: q & 0xC0 == 0xC0)"
    return (q == 0) | empty, "status (0 = good)"


# --------------------------------------------------------------------------------------------
# long layouts


def tag_strings(arr: Any) -> Any:
    """A tag column chunk as strings (dictionary-decoded)."""
    import pyarrow as pa

    if pa.types.is_dictionary(arr.type):
        arr = arr.dictionary_decode()
    if not (pa.types.is_string(arr.type) or pa.types.is_large_string(arr.type)):
        arr = arr.cast(pa.string())
    return arr


def group_rows(tags: Any) -> tuple[list[str], list[Any]]:
    """Tag names (in order of first appearance) and the rows of each: a ``slice`` when the
    tag's rows are one contiguous run (exports sorted by tag), else an index array."""
    import pyarrow as pa
    import pyarrow.compute as pc

    col = tags.combine_chunks() if isinstance(tags, pa.ChunkedArray) else tags
    if not pa.types.is_dictionary(col.type):
        col = pc.dictionary_encode(tag_strings(col))
    ind = col.indices if col.indices.null_count == 0 else col.indices.fill_null(-1)
    codes = np.asarray(arrow_numpy(ind), dtype=np.int64)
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


def as_indices(rows: Any) -> np.ndarray:
    """A :func:`group_rows` entry as an index array."""
    return np.arange(rows.start, rows.stop) if isinstance(rows, slice) else rows


def string_array(values: Sequence[str]) -> Any:
    """A pyarrow string array of ``values`` from its buffers: ``pa.array`` and ``pa.scalar``
    import pandas (0.8 s) to check their argument."""
    import pyarrow as pa

    enc = [str(v).encode() for v in values]
    offsets = np.r_[0, np.cumsum([len(e) for e in enc], dtype=np.int64)].astype(np.int32)
    return pa.StringArray.from_buffers(
        len(enc), pa.py_buffer(offsets.tobytes()), pa.py_buffer(b"".join(enc))
    )


def bool_array(mask: np.ndarray) -> Any:
    """A pyarrow boolean array of a numpy one, from its bits (``pa.array`` imports pandas)."""
    import pyarrow as pa

    m = np.asarray(mask, bool)
    bits = np.packbits(m, bitorder="little")
    return pa.Array.from_buffers(pa.bool_(), m.size, [None, pa.py_buffer(bits)])


def _false_for_null(mask: Any) -> Any:
    """``fill_null(mask, False)`` without a pyarrow scalar (which imports pandas)."""
    import pyarrow.compute as pc

    return pc.and_kleene(mask, pc.is_valid(mask)) if mask.null_count else mask


def tag_mask(col: Any, wanted: Sequence[str]) -> Any:
    """Boolean mask of the rows of ``col`` (ChunkedArray) whose tag is in ``wanted``."""
    import pyarrow as pa
    import pyarrow.compute as pc

    value_set = string_array(wanted)
    chunks = []
    for ch in col.chunks:
        if pa.types.is_dictionary(ch.type):
            dmask = pc.is_in(tag_strings(ch.dictionary), value_set=value_set)
            chunks.append(_false_for_null(dmask.take(ch.indices)))
        else:
            chunks.append(_false_for_null(pc.is_in(tag_strings(ch), value_set=value_set)))
    return pa.chunked_array(chunks, type=pa.bool_())


def tag_mask_numpy(col: Any, wanted: Sequence[str]) -> np.ndarray:
    """:func:`tag_mask` as a numpy array, dictionary chunks looked up by their codes in numpy
    (pyarrow's ``take`` of a boolean array by the codes is several times slower)."""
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
    return np.concatenate(out) if len(out) != 1 else out[0]


# --------------------------------------------------------------------------------------------
# file hash, computed while pyarrow parses


def layout_times(
    path: str, table: Any, layout: Layout, sample_time: float | None, warnings: list[Warning_]
) -> Times:
    """The times of a table: its time column(s), or row numbers times ``--sample-time``."""
    if layout.time is not None:
        if sample_time:
            warnings.append(
                Warning_(
                    "sample-time-ignored",
                    f"{path}: --sample-time ignored: the file has a time column {layout.time!r}",
                )
            )
        return parse_layout_times(table, layout, path=path)
    if not sample_time:
        raise ReaderError(
            f"{path}: no time column (time, timestamp, t, ...); give --sample-time SECONDS "
            "or --time-column"
        )
    if sample_time <= 0:
        raise ReaderError(f"{path}: --sample-time must be positive, not {sample_time}")
    n = table.num_rows
    return Times(
        "relative",
        np.ones(n, dtype=bool),
        seconds=np.arange(n, dtype=np.float64) * float(sample_time),
        style=f"sample time {sample_time} s",
    )


# --------------------------------------------------------------------------------------------
# assembling the Recording


@dataclass
class RawSignal:
    """One signal as read, before bad samples are dropped."""

    role: str
    name: str
    times: Times
    values: Any  # pyarrow array
    quality: Any = None  # pyarrow array or None
    unit: str | None = None
    empty_is_bad: bool = False


def long_signals(
    path: str,
    table: Any,
    layout: Layout,
    chosen: Mapping[str, str],
    sample_time: float | None,
    warnings: list[Warning_],
) -> list[RawSignal]:
    """The chosen tags of a long export (rows of tag, time, value[, quality][, unit]) as raw
    signals, each on its own rows' times; the times are parsed once for all tags."""
    import pyarrow as pa

    times_all = layout_times(path, table, layout, sample_time, warnings) if layout.time else None
    names, groups = group_rows(table.column(layout.tag))
    rows_of = dict(zip(names, groups, strict=True))
    raws = []
    for role, name in chosen.items():
        idx = rows_of.get(name, np.zeros(0, dtype=np.int64))
        if isinstance(idx, slice):  # an export sorted by tag: a view of the table, no copy
            sub = table.slice(idx.start, idx.stop - idx.start)
        else:
            ia = pa.Array.from_buffers(
                pa.int64(), idx.size, [None, pa.py_buffer(np.ascontiguousarray(idx, np.int64))]
            )  # (pa.array would import pandas to check its argument)
            sub = table.take(ia)
        if times_all is not None:
            times = times_all.take(idx)
            if role == "u":
                times.notes = times_all.notes
        else:
            times = layout_times(path, sub, layout, sample_time, warnings)
        unit = None
        if layout.unit:
            units = [u for u in sub.column(layout.unit).unique().to_pylist() if u]
            unit = str(units[0]) if units else None
        raws.append(
            RawSignal(
                role,
                name,
                times,
                sub.column(layout.value),
                sub.column(layout.quality) if layout.quality else None,
                unit,
                empty_is_bad=True,
            )
        )
    return raws


def _fmt_reasons(reasons: Counter[str]) -> str:
    return ", ".join(f"{k} {v}" for k, v in sorted(reasons.items(), key=lambda kv: (-kv[1], kv[0])))


def assemble(
    path: str,
    fmt: str,
    raws: Sequence[RawSignal],
    *,
    timezone: str | None,
    details: dict[str, Any],
    warnings: list[Warning_],
    sha256: str | BackgroundHash,
    defer: bool = False,
) -> Recording:
    """Drop bad samples, convert times, sort, and build the :class:`Recording` (``defer``: a
    :class:`BackgroundHash` is left running in ``source.pending_sha256``).

    Raises
    ------
    ReaderError
        A signal has no valid sample left, or the signals mix absolute and relative times.
    """
    kinds = {r.times.kind for r in raws}
    if "relative" in kinds and len(kinds) > 1:
        raise ReaderError(f"{path}: the signals mix absolute and relative times")
    prepared: list[tuple[RawSignal, np.ndarray, np.ndarray]] = []
    localized: dict[int, np.ndarray] = {}
    tz_used = None
    bad_q: dict[str, str] = {}
    for r in raws:
        warnings.extend(r.times.notes)
        times, values, quality = r.times, r.values, r.quality
        n_rows = len(times.valid)
        if not times.valid.all():
            # a row whose time cannot be read is reported once, as a bad time
            ex = ", ".join(repr(e) for e in times.bad_examples[:2])
            warnings.append(
                Warning_(
                    "bad-timestamps-dropped",
                    f"{path}: {r.role} {r.name!r}: dropped {int((~times.valid).sum())} of {n_rows} "
                    f"samples whose time cannot be read" + (f" (e.g. {ex})" if ex else ""),
                )
            )
            ok = np.flatnonzero(times.valid)
            times = times.take(ok)
            values = values.take(ok)
            quality = None if quality is None else quality.take(ok)
        vals, keep, reasons = numeric_values(values, empty_is_bad=r.empty_is_bad, lazy=True)
        if quality is not None:
            good, conv = quality_good(quality)
            badq = keep & ~good
            bad_q[r.role] = conv
            if badq.any():
                reasons["bad quality"] += int(badq.sum())
            keep &= good
        if reasons:
            ndrop = sum(reasons.values())
            warnings.append(
                Warning_(
                    "bad-values-dropped",
                    f"{path}: {r.role} {r.name!r}: dropped {ndrop} of {n_rows} samples "
                    f"({_fmt_reasons(reasons)})",
                )
            )
        sel: Any = slice(None) if keep.all() else np.flatnonzero(keep)
        if not isinstance(vals, np.ndarray) and not isinstance(sel, slice):
            vals = np.asarray(vals, dtype=np.float64)  # a lazy pyarrow column, now filtered
        if times.kind == "relative":
            assert times.seconds is not None
            tt = times.seconds[sel]
        else:
            assert times.ns is not None
            tt = times.ns[sel]
            if times.kind == "naive":
                if timezone:
                    full = isinstance(sel, slice)
                    if full and id(times) in localized:  # a shared time column, once
                        tt = localized[id(times)]
                    else:
                        tt, notes = localize(tt, timezone, path=path, name=r.name)
                        warnings.extend(notes)
                        if full:
                            localized[id(times)] = tt
                    tz_used = timezone
                else:
                    tz_used = tz_used or "UTC (assumed)"
        if tt.size == 0:
            raise ReaderError(f"{path}: {r.role} {r.name!r} has no valid sample")
        prepared.append((r, tt, vals[sel]))
    if any(r.times.kind == "naive" for r in raws) and not timezone:
        warnings.append(
            Warning_(
                "timezone-assumed-utc",
                f"{path}: the times have no UTC offset; read as UTC "
                "(give --timezone for local times)",
            )
        )
    if bad_q:
        details["quality_convention"] = dict(bad_q)
    epoch = None
    epoch_ns = 0
    absolute = "relative" not in kinds
    if absolute:
        mins: dict[int, int] = {}
        for r, tt, _ in prepared:
            k = id(r.times) if tt.size == len(r.times.valid) else id(tt)
            if k not in mins:
                mins[k] = int(tt.min())
        first = min(mins.values())
        epoch_ns = (first // _NS) * _NS
        epoch = _dt.datetime.fromtimestamp(epoch_ns // _NS, tz=_dt.timezone.utc)
    signals: dict[str, Signal] = {}
    # signals on the same time column and without dropped samples share one converted array
    converted: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    for r, tt, vv in prepared:
        key = id(r.times) if tt.size == len(r.times.valid) else None
        if key is not None and key not in converted:
            # the tags of a long export logged together (one scan) have equal times: one array
            # for them, so that later stages see one time base
            same = [k for k, (raw, _, _) in converted.items() if raw.size == tt.size]
            for k in same:
                if np.array_equal(converted[k][0], tt):
                    converted[key] = converted[k]
                    break
        if key is not None and key in converted:
            _, ts, back = converted[key]
        else:
            if absolute:
                ts = np.subtract(tt, epoch_ns).astype(np.float64)
                np.divide(ts, _NS, out=ts)
            else:
                ts = np.asarray(tt, np.float64)
            back = ts[1:] < ts[:-1]
            if key is not None:
                converted[key] = (tt, ts, back)
        if back.any():
            n_back = int(back.sum())
            order = np.argsort(ts, kind="stable")
            ts, vv = ts[order], np.asarray(vv, dtype=np.float64)[order]
            hint = (
                "; local times across a DST change? give --timezone"
                if tz_used == "UTC (assumed)"
                else ""
            )
            warnings.append(
                Warning_(
                    "times-sorted",
                    f"{path}: {r.role} {r.name!r}: the times go back {n_back} times; "
                    "samples sorted "
                    f"by time{hint}",
                )
            )
        signals[r.role] = Signal(
            handover(ts), handover(vv), r.name, r.unit, "step" if r.role == "u" else "linear"
        )
    if tz_used:
        details["timezone"] = tz_used
    details["time_style"] = raws[0].times.style if raws else None
    pending = None
    if isinstance(sha256, BackgroundHash):
        if defer:
            sha256, pending = None, sha256  # type: ignore[assignment]
        else:
            sha256 = sha256.result()
    src = SourceInfo(
        path, fmt, sha256, {r.role: r.name for r in raws}, details, pending_sha256=pending
    )
    return Recording(signals, src, epoch, tuple(dict.fromkeys(warnings)))


def good_samples(values: Any, quality: Any = None) -> np.ndarray:
    """Mask of the rows whose value is a finite number with good (or no) quality."""
    _vals, keep, _ = numeric_values(values, empty_is_bad=False)
    if quality is not None:
        keep &= quality_good(quality)[0]
    return np.asarray(keep, dtype=bool)


def summaries(
    items: Iterable[tuple[str, str, Times, np.ndarray]], *, timezone: str | None, path: str
) -> list[Any]:
    """``SignalSummary`` of each ``(name, type, times, good)`` (``good``: :func:`good_samples`
    of the signal's rows)."""
    from ._base import SignalSummary

    rows: list[tuple[str, str, np.ndarray, str]] = []
    for name, typ, times, good in items:
        idx = np.flatnonzero(good & times.valid)
        if times.kind == "relative":
            assert times.seconds is not None
            tt = np.sort(times.seconds[idx])
        else:
            assert times.ns is not None
            tt = times.ns[idx]
            if times.kind == "naive" and timezone:
                tt, _ = localize(tt, timezone, path=path, name=name)
            tt = np.sort(tt)
        rows.append((name, typ, tt, times.kind))
    absolute = all(k != "relative" for *_, k in rows)
    firsts = [int(tt[0]) for _, _, tt, _ in rows if tt.size]
    epoch_ns = (min(firsts) // _NS) * _NS if absolute and firsts else 0
    out = []
    for name, typ, tt, kind in rows:
        if kind == "relative":
            ts = tt.astype(np.float64)
        else:
            ts = (tt - epoch_ns).astype(np.float64) / _NS
        first_time = None
        if kind != "relative" and tt.size:
            first_time = (
                _dt.datetime.fromtimestamp(int(tt[0]) // _NS, tz=_dt.timezone.utc)
                + _dt.timedelta(microseconds=(int(tt[0]) % _NS) // 1000)
            ).isoformat()
        out.append(
            SignalSummary(
                name,
                typ,
                int(ts.size),
                float(ts[0]) if ts.size else None,
                float(ts[-1]) if ts.size else None,
                float(np.median(np.diff(ts))) if ts.size > 1 else None,
                first_time,
            )
        )
    return out
