"""Times of historian exports: parsing the styles, and naive local times to UTC.

:func:`parse_times`: ISO 8601 with ``Z`` or an offset, naive ISO 8601, historian styles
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
"""

from __future__ import annotations

import datetime as _dt
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...errors import ReaderError
from ...records import Warning_
from .layout import Layout
from .values import NUMBER, arrow_numpy, as_string_array, decimal_strings, is_string

__all__ = [
    "NS",
    "STYLES",
    "Times",
    "parse_times",
    "parse_layout_times",
    "localize",
    "sample_zone",
]

NS = 1_000_000_000


@dataclass
class Times:
    """Parsed times of a column, one entry per row.

    ``ns`` int64 nanoseconds since 1970 (UTC when ``kind == "utc"``, wall clock when
    ``"naive"``), or ``seconds`` float64 relative seconds when ``kind == "relative"``.
    ``valid`` marks rows whose time parsed.  ``zone``: the file's own zone of times with a UTC
    offset (``+01:00``, an Arrow timestamp's zone), when one zone holds for all; else None.
    """

    kind: str  # "utc" | "naive" | "relative"
    valid: np.ndarray
    ns: np.ndarray | None = None
    seconds: np.ndarray | None = None
    style: str = ""
    notes: list[Warning_] = field(default_factory=list)
    bad_examples: list[str] = field(default_factory=list)
    zone: str | None = None

    def take(self, idx: np.ndarray | slice) -> Times:
        """The rows ``idx`` (a ``slice`` is a view, no copy)."""
        return Times(
            self.kind,
            self.valid[idx],
            None if self.ns is None else self.ns[idx],
            None if self.seconds is None else self.seconds[idx],
            self.style,
            zone=self.zone,
        )


_MONTHS = ("jan", "feb", "mar", "apr", "may", "jun", "jul", "aug", "sep", "oct", "nov", "dec")
_MONTHS_EXTRA = {"mrz": 3, "mär": 3, "mai": 5, "okt": 10, "dez": 12, "mei": 5, "okt.": 10}
_TZ = r"(?:\s*(?P<tz>Z|UTC|GMT|[+-]\d{2}(?::?\d{2})?))?"
_HMS = r"(?P<H>\d{1,2}):(?P<M>\d{2})(?::(?P<S>\d{2})(?P<f>[.,]\d+)?)?(?:\s*(?P<ampm>[AaPp][Mm]))?"
#: (style name, regex with named groups); ``a``/``b`` are day/month in an order decided later.
STYLES: tuple[tuple[str, str], ...] = (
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
    days: np.ndarray = era * 146097 + doe - 719468
    return days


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
        return np.round(frac * NS).astype(np.int64)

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
        ns: np.ndarray = out * 10 ** max(0, 9 - digits)
        return ns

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
        sec = (H * 3600 + M * 60 + S).astype(np.float64) + frac_ns / NS
        sec = _past_midnight(sec, valid)
        return Times("relative", valid, seconds=np.where(valid, sec, np.nan), style="HH:MM:SS")
    Y = fld("Y")
    Y = np.where((Y < 100) & (Y >= 0), np.where(Y < 70, 2000 + Y, 1900 + Y), Y)
    if "mon" in groups:
        mo, d, label = F.month(), fld("d"), "%d-%b-%Y %H:%M:%S"
    elif "a" in groups:
        d, mo, label = _day_month(fld("a"), fld("b"), matched, has_ampm, style, notes, path, name)
    else:
        d, mo = fld("d"), fld("m")
        label = {
            "iso8601": "ISO 8601",
            "ymd-slash": "%Y/%m/%d %H:%M:%S",
            "dd.mm.yyyy": "%d.%m.%Y %H:%M:%S",
        }[style]
    valid = matched & (mo >= 1) & (mo <= 12) & (d >= 1) & (d <= 31) & (H < 24) & (M < 60) & (S < 61)
    valid &= (Y >= _Y_MIN) & (Y <= _Y_MAX)  # int64 nanoseconds (a 9999 would wrap)
    days, real = _calendar_days(Y, mo, d)
    valid &= real
    ns = ((days * 86400 + H * 3600 + M * 60 + S) * NS + frac_ns).astype(np.int64)
    kind = "naive"
    if "tz" in groups:
        has_tz, offset_s = F.tz()
        if has_tz[valid].any():
            if not has_tz[valid].all():
                raise ReaderError(
                    f"{path}: times in {name!r} mix values with and without a UTC offset"
                )
            kind = "utc"
            ns = ns - offset_s * NS
            label += " with UTC offset"
            offsets = np.unique(offset_s[valid])
            zone = _offset_zone(int(offsets[0])) if offsets.size == 1 else None
            ns = np.where(valid, ns, 0)
            return Times(kind, valid, ns=ns, style=label, notes=notes, zone=zone)
    return Times(kind, valid, ns=np.where(valid, ns, 0), style=label, notes=notes)


def _offset_zone(seconds: int) -> str:
    from ..._zones import offset_name

    return offset_name(seconds)


def sample_zone(sample: list[str]) -> str | None:
    """The one UTC offset of a sample of ISO 8601 times (``Z``: UTC), None if they differ."""
    offs = set()
    for v in sample:
        m = re.search(r"(Z|UTC|GMT|([+-])(\d{2}):?(\d{2})?)$", v.strip())
        if m is None:
            return None
        if m.group(2) is None:
            offs.add(0)
        else:
            sec = int(m.group(3)) * 3600 + int(m.group(4) or 0) * 60
            offs.add(-sec if m.group(2) == "-" else sec)
    return _offset_zone(offs.pop()) if len(offs) == 1 else None


def _day_month(
    a: np.ndarray,
    b: np.ndarray,
    matched: np.ndarray,
    has_ampm: bool,
    style: str,
    notes: list[Warning_],
    path: str,
    name: str,
) -> tuple[np.ndarray, np.ndarray, str]:
    """Day, month and the style's label of dates ``a/b/yyyy``: day first if only ``a`` goes
    over 12, month first if only ``b`` does, else day first unless AM/PM times (a note says
    so when neither goes over 12)."""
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
    sep = style[1]
    if day_first:
        return a, b, f"%d{sep}%m{sep}%Y %H:%M:%S"
    return b, a, f"%m{sep}%d{sep}%Y %H:%M:%S"


def _calendar_days(Y: np.ndarray, mo: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Days since 1970-01-01 of each date, and whether the date exists (not 31 April); the
    calendar arithmetic once per run of equal dates (a recording has few dates)."""
    ymd = Y * 10000 + mo * 100 + d
    starts = np.flatnonzero(np.concatenate(([True], ymd[1:] != ymd[:-1])))
    ry, rm, rd = Y[starts], np.clip(mo[starts], 1, 12), np.clip(d[starts], 1, 31)
    rdays = _days_from_civil(ry, rm, rd)
    # reject 31 April etc.: the day must not overflow into the next month
    nxt = _days_from_civil(
        np.where(rm == 12, ry + 1, ry), np.where(rm == 12, 1, rm + 1), np.ones_like(rd)
    )
    lengths = np.diff(np.append(starts, ymd.size))
    return np.repeat(rdays, lengths), np.repeat(rdays < nxt, lengths)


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
        # an epoch past int64 nanoseconds (9.3e9 s, 2262) is no time (it wrapped before)
        finite &= np.abs(np.where(finite, values, 0).astype(np.float64)) < 2**63 / (
            1e9 * scale[epoch_unit]
        )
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
        return _timestamp_times(arr)
    if pa.types.is_date(t):
        ts = pc.cast(pc.cast(arr, pa.date32()), pa.timestamp("s"))
        return parse_times(ts, path=path, name=name)
    if pa.types.is_duration(t):
        return _duration_times(arr)
    if pa.types.is_time(t):
        return _time_of_day_times(arr)
    if pa.types.is_integer(t) or pa.types.is_floating(t) or pa.types.is_decimal(t):
        return _number_column_times(arr, unit)
    if not is_string(t):
        raise ReaderError(f"{path}: time column {name!r} has type {t}, not a time")
    return _string_times(as_string_array(arr), path=path, name=name, unit=unit)


def _timestamp_times(arr: Any) -> Times:
    """An Arrow timestamp column: UTC if it has a time zone, else naive."""
    import pyarrow as pa
    import pyarrow.compute as pc

    t = arr.type
    valid = np.asarray(arrow_numpy(arr.is_valid()), dtype=bool)
    as_ns = arr if t.unit == "ns" else pc.cast(arr, pa.timestamp("ns", tz=t.tz))
    ints = as_ns.cast(pa.int64())
    if ints.null_count:
        ints = ints.fill_null(0)
    ns = np.asarray(arrow_numpy(ints), dtype=np.int64)
    return Times(
        "utc" if t.tz else "naive", valid, ns=ns, style=f"timestamp[{t.unit}]", zone=t.tz or None
    )


def _duration_times(arr: Any) -> Times:
    """An Arrow duration column: relative seconds."""
    import pyarrow as pa
    import pyarrow.compute as pc

    valid = np.asarray(arrow_numpy(arr.is_valid()), dtype=bool)
    ns = np.asarray(
        arrow_numpy(pc.cast(arr, pa.duration("ns")).cast(pa.int64()).fill_null(0)),
        dtype=np.int64,
    )
    return Times("relative", valid, seconds=np.where(valid, ns / NS, np.nan), style="duration")


def _time_of_day_times(arr: Any) -> Times:
    """An Arrow time-of-day column: seconds since midnight, continuing past midnight."""
    import pyarrow as pa
    import pyarrow.compute as pc

    valid = np.asarray(arrow_numpy(arr.is_valid()), dtype=bool)
    ns = np.asarray(
        arrow_numpy(pc.cast(arr, pa.time64("ns")).cast(pa.int64()).fill_null(0)),
        dtype=np.int64,
    )
    sec = _past_midnight(ns / NS, valid)
    return Times("relative", valid, seconds=np.where(valid, sec, np.nan), style="HH:MM:SS")


def _past_midnight(sec: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Times of day (s) of the valid rows, a time that wraps past midnight continuing on the
    next day."""
    ok = np.flatnonzero(valid)
    if ok.size > 1:
        wraps = np.zeros(sec.size, dtype=np.float64)
        wraps[ok[1:]] = np.cumsum(np.diff(sec[ok]) < -43200) * 86400.0
        sec = sec + wraps
    return sec


def _number_column_times(arr: Any, unit: str | None) -> Times:
    """An Arrow integer, floating-point or decimal column: epoch or relative times."""
    import pyarrow as pa

    valid = np.asarray(arrow_numpy(arr.is_valid()), dtype=bool)
    if pa.types.is_integer(arr.type):
        vals = np.asarray(arrow_numpy(arr.cast(pa.int64()), fill=0))
    else:
        vals = np.asarray(
            arrow_numpy(arr.cast(pa.float64()), fill=np.nan),
            dtype=np.float64,
        )
    return _numeric_times(vals, valid, unit)


def _string_times(s: Any, *, path: str, name: str, unit: str | None) -> Times:
    """A string time column: numbers, ISO 8601 (Arrow's cast), or the first style of
    :data:`STYLES` that half of a sample of the values match."""
    sample = _sample(s)
    if not sample:
        raise ReaderError(f"{path}: time column {name!r} has no values")
    nums = sum(1 for v in sample if _NUMBER.match(v))
    if nums >= 0.9 * len(sample):
        return _number_string_times(s, sample, unit)
    iso = _iso_times(s, sample)
    if iso is not None:
        return iso
    for style, regex in STYLES:
        hits = sum(1 for v in sample if re.match(regex, v))
        if hits >= 0.5 * len(sample):
            out = _parse_styled(s, style, regex, path, name)
            out.bad_examples = _bad_examples(s, out.valid)
            return out
    raise ReaderError(
        f"{path}: cannot read the times in column {name!r} (e.g. {sample[0]!r}); "
        "expected ISO 8601, a historian style like '05-Mar-2026 08:00:00.000', epoch or seconds"
    )


def _number_string_times(s: Any, sample: list[str], unit: str | None) -> Times:
    """Numbers written as strings (a decimal comma allowed): epoch or relative times; integers
    exactly if the sample is all integers."""
    import pyarrow as pa
    import pyarrow.compute as pc

    s2, okn, vals = decimal_strings(s, NUMBER)
    if all(re.fullmatch(r"[+-]?\d+", v) for v in sample) and okn.any():
        ints = pc.cast(pc.if_else(pc.match_substring_regex(s2, r"^[+-]?\d+$"), s2, "0"), pa.int64())
        vals_i = np.asarray(arrow_numpy(ints), dtype=np.int64)
        out = _numeric_times(vals_i, okn, unit)
    else:
        out = _numeric_times(vals, okn, unit)
    out.bad_examples = _bad_examples(s, out.valid)
    return out


#: the whole years int64 nanoseconds since 1970 hold (1677-09-21 to 2262-04-11)
_Y_MIN, _Y_MAX = 1678, 2261


def _iso_times(s: Any, sample: list[str]) -> Times | None:
    """The fast path: ISO 8601 times read by Arrow's own cast, if the sample is all ISO 8601,
    all or none with a UTC offset, and the cast reads every value; else ``None``."""
    import pyarrow as pa
    import pyarrow.compute as pc

    iso_re = STYLES[0][1]
    if not all(re.match(iso_re, v) for v in sample):
        return None
    zoned = [bool(re.search(r"(Z|UTC|GMT|[+-]\d{2}(:?\d{2})?)$", v)) for v in sample]
    tz = "UTC" if all(zoned) else None
    if not (all(zoned) or not any(zoned)):
        return None
    try:
        arr_ns = pc.cast(s, pa.timestamp("ns", tz=tz))
        valid = np.asarray(arrow_numpy(arr_ns.is_valid()), dtype=bool)
        # Arrow's cast wraps a year outside int64 nanoseconds (9999 -> 1815): not a time
        year = np.asarray(
            arrow_numpy(pc.cast(pc.utf8_slice_codeunits(s, 0, 4), pa.int64()), fill=_Y_MIN)
        )
        valid &= (year >= _Y_MIN) & (year <= _Y_MAX)
        ns = np.asarray(
            arrow_numpy(arr_ns.cast(pa.int64()), fill=0),
            dtype=np.int64,
        )
        return Times(
            "utc" if tz else "naive",
            valid,
            ns=ns,
            style="ISO 8601" + (" with UTC offset" if tz else ""),
            zone=sample_zone(sample) if tz else None,
        )
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        return None  # some bad values or an unusual spelling: the regex parser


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
    from ..._zones import zone_of

    try:
        return zone_of(tz)
    except ValueError as err:
        raise ReaderError(f"{path}: {err}") from None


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
    lo = int(wall_ns.min() // NS) - 2 * 86400
    hi = int(wall_ns.max() // NS) + 2 * 86400
    T, offsets = _transitions(zone, lo, hi)
    o = np.asarray(offsets, dtype=np.int64) * NS
    if not T:
        return wall_ns - o[0], notes
    t = np.asarray(T, dtype=np.int64) * NS
    local_start = t + o[1:]  # local wall time at which segment j (after T[j-1]) starts
    seg = np.searchsorted(local_start, wall_ns, side="right")  # 0 .. len(T)
    utc = wall_ns - o[seg]
    for j in range(len(T)):
        a, b = o[j], o[j + 1]  # offset before and after T[j]
        if b > a:  # spring forward: wall times in [T+a, T+b) do not exist
            gap = (wall_ns >= t[j] + a) & (wall_ns < t[j] + b)
            if gap.any():
                utc[gap] = wall_ns[gap] - a
                when = _dt.datetime.fromtimestamp(int(t[j] // NS), tz=_dt.timezone.utc)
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
                when = _dt.datetime.fromtimestamp(int(t[j] // NS), tz=_dt.timezone.utc)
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
