"""The historian styles of time strings (:data:`STYLES`: ``05-Mar-2026 08:00:00.000``,
``2026/03/05 08:00:00``, ``05.03.2026 08:00:00``, ``3/5/2026 8:00:00 AM``, ...) parsed column
at once: fixed byte columns when every value has the same layout, else a vectorised regex
extraction; day/month order, UTC offsets, the calendar."""

from __future__ import annotations

import re
from typing import Any

import numpy as np

from ....errors import ReaderError
from ....records import Warning_
from ..values import arrow_numpy
from .columns import _past_midnight
from .record import NS, Times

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

    def width(self, g: str) -> np.ndarray:
        """The number of characters of group ``g`` in each value (0 where it is absent)."""
        import pyarrow.compute as pc

        return np.asarray(arrow_numpy(pc.utf8_length(self.text(g))), dtype=np.int64)

    def frac_ns(self) -> np.ndarray:
        import pyarrow as pa
        import pyarrow.compute as pc

        fs = pc.replace_substring(self.text("f"), ",", ".")
        fs = pc.binary_join_element_wise(pa.scalar("0"), fs, "")
        frac = np.asarray(arrow_numpy(pc.cast(fs, pa.float64())))
        out: np.ndarray = np.round(frac * NS).astype(np.int64)
        return out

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

    def width(self, g: str) -> np.ndarray:
        a, b = self.spans.get(g, (0, 0))
        return np.full(self.n, b - a, dtype=np.int64)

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
    two = F.width("Y") == 2  # ``05-Mar-26``; a four-digit ``0099`` is the year 99
    Y = np.where(two, np.where(Y < 70, 2000 + Y, 1900 + Y), Y)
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
    from ...._zones import offset_name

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


#: the whole years int64 nanoseconds since 1970 hold (1677-09-21 to 2262-04-11)
_Y_MIN, _Y_MAX = 1678, 2261
