"""The time parsing of historian exports (``io/tabular/times.py``) against Python's own calendar
and zone database.

Each style's strings are made from known instants with ``datetime`` (``strftime``), parsed,
and compared with the instant to the nanosecond: a UTC offset of either sign moves the
instant the right way (``08:00 +01:00`` is ``07:00Z``); naive local times are converted as
``zoneinfo`` converts them (the repeated hour by the data's order, the skipped hour with the
offset before).  Both parsers of a style are run: the regex (any column) and the fixed byte
columns (1000 values or more of one width).  These are the targeted tests of
``python scripts/mutation.py times`` (seconds per mutant).
"""

from __future__ import annotations

import datetime as dt
import random
import warnings
from decimal import Decimal
from zoneinfo import ZoneInfo

import numpy as np
import pyarrow as pa
import pytest

from relayid.errors import ReaderError
from relayid.io.tabular.layout import Layout
from relayid.io.tabular.times import (
    NS,
    Times,
    _calendar_days,
    _days_from_civil,
    _transitions,
    localize,
    parse_layout_times,
    parse_times,
    sample_zone,
)

UTC = dt.timezone.utc
EPOCH = dt.datetime(1970, 1, 1)


def _ns(d: dt.datetime) -> int:
    """Nanoseconds since 1970 of a datetime (naive: read as UTC), exactly."""
    if d.tzinfo is not None:
        d = d.astimezone(UTC).replace(tzinfo=None)
    delta = d - EPOCH
    return (delta.days * 86400 + delta.seconds) * NS + delta.microseconds * 1000


def _parse(values, **kw) -> Times:  # type: ignore[no-untyped-def]
    return parse_times(pa.array(values), path="f.csv", name="time", **kw)


def _instants(n: int, seed: int, lo: int = 1971, hi: int = 2260) -> list[dt.datetime]:
    rng = random.Random(seed)
    a, b = dt.datetime(lo, 1, 1), dt.datetime(hi, 12, 31)
    span = int((b - a).total_seconds())
    out = [a + dt.timedelta(seconds=rng.randrange(span)) for _ in range(n)]
    return [d.replace(microsecond=rng.randrange(1000) * 1000) for d in out]


# -------------------------------------------------------------------------- the calendar


def test_days_since_1970_and_whether_a_date_exists_are_the_proleptic_gregorian_calendar():
    days, exists = [], []
    ys, ms, ds = [], [], []
    for y in (1678, 1700, 1899, 1900, 1969, 1970, 1999, 2000, 2023, 2024, 2100, 2261):
        for m in range(1, 13):
            for d in (1, 28, 29, 30, 31):
                ys.append(y), ms.append(m), ds.append(d)
                try:
                    days.append((dt.date(y, m, d) - dt.date(1970, 1, 1)).days)
                    exists.append(True)
                except ValueError:
                    days.append(None)
                    exists.append(False)
    Y, M, D = (np.asarray(v, dtype=np.int64) for v in (ys, ms, ds))
    got_days, got_real = _calendar_days(Y, M, D)
    np.testing.assert_array_equal(got_real, exists)
    ok = np.asarray(exists)
    np.testing.assert_array_equal(got_days[ok], np.asarray([x for x in days if x is not None]))
    np.testing.assert_array_equal(_days_from_civil(Y[ok], M[ok], D[ok]), got_days[ok])
    # runs of equal dates share one computation: the repeat is to each row
    Y2, M2, D2 = np.repeat(Y[:5], 3), np.repeat(M[:5], 3), np.repeat(D[:5], 3)
    d2, r2 = _calendar_days(Y2, M2, D2)
    np.testing.assert_array_equal(d2, np.repeat(got_days[:5], 3))
    np.testing.assert_array_equal(r2, np.repeat(got_real[:5], 3))


# -------------------------------------------------------------------------- the styles

#: (strftime format, style label) of each historian style, zero-padded (the fixed columns)
FORMATS = (
    ("%Y-%m-%dT%H:%M:%S.%f", "ISO 8601"),
    ("%Y/%m/%d %H:%M:%S.%f", "%Y/%m/%d %H:%M:%S"),
    ("%d-%b-%Y %H:%M:%S.%f", "%d-%b-%Y %H:%M:%S"),
    ("%d.%m.%Y %H:%M:%S,%f", "%d.%m.%Y %H:%M:%S"),
    ("%d/%m/%Y %H:%M:%S.%f", "%d/%m/%Y %H:%M:%S"),
    ("%m/%d/%Y %I:%M:%S.%f %p", "%m/%d/%Y %H:%M:%S"),
    ("%d-%m-%Y %H:%M:%S.%f", "%d-%m-%Y %H:%M:%S"),
)


@pytest.mark.parametrize("n", [300, 1200], ids=["regex", "fixed"])
@pytest.mark.parametrize("fmt,label", FORMATS, ids=[f[1] for f in FORMATS])
def test_each_style_reads_the_instants_it_was_written_from(fmt, label, n):
    inst = _instants(n, seed=len(fmt) + n)
    if "%d/%m" in fmt or "%d-%m" in fmt:  # a day over 12 tells the order
        inst[0] = inst[0].replace(day=25)
    if "%m/%d" in fmt:
        inst[0] = inst[0].replace(day=25)
    strings = [d.strftime(fmt) for d in inst]
    got = _parse(strings)
    assert got.kind == "naive" and got.style == label
    assert got.valid.all()
    np.testing.assert_array_equal(got.ns, [_ns(d) for d in inst])
    assert got.notes == [] and got.bad_examples == []


def test_a_utc_offset_of_either_sign_is_taken_off_the_wall_clock():
    """``08:00 +01:00`` is 07:00Z; ``08:00 -05:30`` is 13:30Z (every spelling of an offset,
    through the regex parser: the ``GMT``/``UTC`` words are no Arrow spelling)."""
    wall = dt.datetime(2026, 3, 5, 8, 0, 0, 250000)
    cases = {  # spelling: (seconds east of UTC, the zone's name)
        "+01:00": (3600, "+01:00"),
        "-05:30": (-19800, "-05:30"),
        "+0530": (19800, "+05:30"),
        "-08": (-28800, "-08:00"),
        "+14:00": (50400, "+14:00"),
        "-0000": (0, "UTC"),
        "Z": (0, "UTC"),
        " UTC": (0, "UTC"),
        "GMT": (0, "UTC"),
    }
    for fmt in ("%Y-%m-%d %H:%M:%S.%f", "%d-%b-%Y %H:%M:%S.%f", "%Y/%m/%d %H:%M:%S.%f"):
        for tz, (off, zone) in cases.items():
            s = wall.strftime(fmt) + tz
            got = _parse([s, s.replace("08:", "09:", 1), s + "x"] + ["n/a"] * 0)
            truth = _ns(wall) - off * NS
            assert got.kind == "utc", s
            np.testing.assert_array_equal(got.valid, [True, True, False])
            assert list(got.ns) == [truth, truth + 3600 * NS, 0], s
            assert got.style.endswith("with UTC offset"), s
            assert got.zone == zone, s


def test_the_zone_of_one_offset_for_all_values_and_none_for_several():
    assert _parse(["2026-03-05 08:00+01:00", "2026-03-05 09:00 +01:00"]).zone == "+01:00"
    assert _parse(["05-Mar-2026 08:00 -0230", "05-Mar-2026 09:00 -0230"]).zone == "-02:30"
    several = _parse(["05-Mar-2026 08:00 +01:00", "05-Mar-2026 08:00 +02:00"])
    assert several.zone is None
    assert list(several.ns) == [_ns(dt.datetime(2026, 3, 5, 7)), _ns(dt.datetime(2026, 3, 5, 6))]
    assert sample_zone(["2026-03-05T08:00Z", "2026-03-05T09:00 UTC"]) == "UTC"
    assert sample_zone(["2026-03-05T08:00-05:30", "2026-03-05T09:00-0530"]) == "-05:30"
    assert sample_zone(["2026-03-05T08:00-05", "2026-03-05T09:00-05:00"]) == "-05:00"
    assert sample_zone(["2026-03-05T08:00+05:30", "2026-03-05T09:00-05:30"]) is None
    assert sample_zone(["2026-03-05T08:00+05:30", "2026-03-05T09:00"]) is None


def test_iso_8601_through_arrow_s_cast_keeps_the_offset_s_sign():
    inst = _instants(50, seed=7)
    for tz, off in (("+01:00", 3600), ("-07:00", -25200), ("Z", 0)):
        strings = [d.strftime("%Y-%m-%dT%H:%M:%S.%f") + tz for d in inst]
        got = _parse(strings)
        assert got.kind == "utc" and got.style == "ISO 8601 with UTC offset"
        np.testing.assert_array_equal(got.ns, [_ns(d) - off * NS for d in inst])
        assert got.zone == ("UTC" if tz == "Z" else tz)
    naive = _parse([d.isoformat(sep=" ") for d in inst])
    assert naive.kind == "naive" and naive.style == "ISO 8601" and naive.zone is None
    np.testing.assert_array_equal(naive.ns, [_ns(d) for d in inst])


def test_mixed_values_with_and_without_an_offset_are_refused():
    with pytest.raises(ReaderError, match="mix values with and without a UTC offset"):
        _parse(["2026-03-05 08:00:00+01:00", "2026-03-05 08:00:01"])
    with pytest.raises(ReaderError, match="mix values"):
        _parse(["05-Mar-2026 08:00:00", "05-Mar-2026 08:00:01 Z"])


def test_two_digit_years_month_names_and_fractions_read_as_written():
    got = _parse(
        [
            "05-Mar-26 08:00:00",
            "5-mar-69 8:00",
            "31-Dec-70 23:59:59.5",
            "01-JAN-00 00:00:00,25",
            "5 Mär 2026 08:00",
            "5-Mrz-2026 08:00",
            "5-Mai-2026 08:00",
            "5-Okt.-2026 08:00",
            "5-Dez-2026 08:00",
            "5-mei-2026 08:00",
            "5-Xyz-2026 08:00",
        ]
    )
    want = [
        dt.datetime(2026, 3, 5, 8),
        dt.datetime(2069, 3, 5, 8),
        dt.datetime(1970, 12, 31, 23, 59, 59, 500000),
        dt.datetime(2000, 1, 1, 0, 0, 0, 250000),
        dt.datetime(2026, 3, 5, 8),
        dt.datetime(2026, 3, 5, 8),
        dt.datetime(2026, 5, 5, 8),
        dt.datetime(2026, 10, 5, 8),
        dt.datetime(2026, 12, 5, 8),
        dt.datetime(2026, 5, 5, 8),
    ]
    np.testing.assert_array_equal(got.valid, [True] * 10 + [False])
    np.testing.assert_array_equal(got.ns[:10], [_ns(d) for d in want])
    assert got.bad_examples == ["5-Xyz-2026 08:00"]
    dotted = _parse(["05.03.26 08:00:00", "5.3.1999 8:00:00.000000001", "05.03.71 08:00"])
    np.testing.assert_array_equal(
        dotted.ns,
        [
            _ns(dt.datetime(2026, 3, 5, 8)),
            _ns(dt.datetime(1999, 3, 5, 8)) + 1,
            _ns(dt.datetime(1971, 3, 5, 8)),
        ],
    )


@pytest.mark.parametrize("n", [30, 1200], ids=["regex", "fixed"])
def test_every_month_name_in_fixed_and_regex_columns(n):
    names = "Jan Feb Mar Apr May Jun Jul Aug Sep Oct Nov Dec".split()
    extra = {"Mrz": 3, "Mai": 5, "Okt": 10, "Dez": 12, "Mei": 5}
    pairs = [(m, i + 1) for i, m in enumerate(names)] + list(extra.items())
    strings, want = [], []
    for k in range(n):
        name, month = pairs[k % len(pairs)]
        name = name.upper() if k % 3 == 1 else name.lower() if k % 3 == 2 else name
        day = 1 + k % 28
        strings.append(
            f"{day:02d}-{name}-2026 {k % 24:02d}:{k % 60:02d}:{(7 * k) % 60:02d}.{k % 1000:03d}"
        )
        want.append(
            _ns(dt.datetime(2026, month, day, k % 24, k % 60, (7 * k) % 60, k % 1000 * 1000))
        )
    strings[-1] = strings[-1][:3] + "Xyz" + strings[-1][6:]
    got = _parse(strings)
    assert got.style == "%d-%b-%Y %H:%M:%S"
    np.testing.assert_array_equal(got.valid, [True] * (n - 1) + [False])
    np.testing.assert_array_equal(got.ns[:-1], want[:-1])
    assert got.ns[-1] == 0 and got.bad_examples == [strings[-1]]


@pytest.mark.parametrize("n", [30, 1200], ids=["regex", "fixed"])
def test_twelve_hour_clocks_read_12_am_as_midnight_and_12_pm_as_noon(n):
    hours = [(12, "AM", 0), (1, "AM", 1), (11, "AM", 11), (12, "PM", 12), (1, "pm", 13)]
    hours += [(11, "Pm", 23), (13, "PM", None), (0, "AM", None)]
    strings, want = [], []
    for k in range(n):
        h, ap, h24 = hours[k % len(hours)]
        day = 13 + k % 15  # over 12: month/day
        strings.append(f"03/{day:02d}/2026 {h:02d}:{k % 60:02d}:05 {ap}")
        want.append(None if h24 is None else _ns(dt.datetime(2026, 3, day, h24, k % 60, 5)))
    got = _parse(strings)
    ok = np.array([w is not None for w in want])
    np.testing.assert_array_equal(got.valid, ok)
    np.testing.assert_array_equal(got.ns[ok], [w for w in want if w is not None])
    assert got.style == "%m/%d/%Y %H:%M:%S"


def test_the_day_month_order_of_slashed_dates():
    day_first = _parse(["13/02/2026 08:00", "01/02/2026 08:00"])
    assert day_first.style == "%d/%m/%Y %H:%M:%S" and day_first.notes == []
    assert list(day_first.ns) == [_ns(dt.datetime(2026, 2, 13, 8)), _ns(dt.datetime(2026, 2, 1, 8))]
    month_first = _parse(["02/13/2026 08:00", "02/01/2026 08:00"])
    assert month_first.style == "%m/%d/%Y %H:%M:%S" and month_first.notes == []
    assert list(month_first.ns) == [
        _ns(dt.datetime(2026, 2, 13, 8)),
        _ns(dt.datetime(2026, 2, 1, 8)),
    ]
    dashed = _parse(["02-13-2026 08:00", "02-01-2026 08:00"])
    assert dashed.style == "%m-%d-%Y %H:%M:%S"
    assert list(dashed.ns) == list(month_first.ns)
    # neither over 12: day first, month first with AM/PM times; a note says which
    amb = _parse(["01/02/2026 08:00", "03/04/2026 08:00"])
    assert amb.style == "%d/%m/%Y %H:%M:%S"
    assert [w.code for w in amb.notes] == ["ambiguous-date-order"]
    assert amb.notes[0].message == (
        "f.csv: dates in 'time' could be day/month or month/day; read as day/month"
    )
    assert list(amb.ns) == [_ns(dt.datetime(2026, 2, 1, 8)), _ns(dt.datetime(2026, 4, 3, 8))]
    ampm = _parse(["01/02/2026 08:00 PM", "03/04/2026 08:00 AM"])
    assert ampm.style == "%m/%d/%Y %H:%M:%S"
    assert ampm.notes[0].message.endswith("read as month/day (AM/PM times)")
    assert list(ampm.ns) == [_ns(dt.datetime(2026, 1, 2, 20)), _ns(dt.datetime(2026, 3, 4, 8))]
    # both go over 12 somewhere: not one order; day first (no AM/PM), no note
    both = _parse(["13/02/2026 08:00", "02/13/2026 08:00", "01/01/2026 08:00"])
    assert both.style == "%d/%m/%Y %H:%M:%S" and both.notes == []
    np.testing.assert_array_equal(both.valid, [True, False, True])
    both_pm = _parse(["13/02/2026 08:00 PM", "02/13/2026 08:00 PM", "01/01/2026 8:00 AM"])
    assert both_pm.style == "%m/%d/%Y %H:%M:%S" and both_pm.notes == []
    np.testing.assert_array_equal(both_pm.valid, [False, True, True])
    # a row that does not match is not counted for the order
    unmatched = _parse(["01/02/2026 08:00", "03/04/2026 08:00", "99/99/2026 x"])
    assert [w.code for w in unmatched.notes] == ["ambiguous-date-order"]


def test_values_out_of_range_are_invalid_and_named():
    strings = [
        "2026/03/05 08:00:00",
        "2026/13/05 08:00:00",
        "2026/00/05 08:00:00",
        "2026/02/29 08:00:00",
        "2024/02/29 08:00:00",
        "2026/04/31 08:00:00",
        "2026/04/00 08:00:00",
        "2026/03/32 08:00:00",
        "2026/03/05 24:00:00",
        "2026/03/05 23:60:00",
        "2026/03/05 23:59:60",
        "2026/03/05 23:59:61",
        "1677/12/31 23:00:00",
        "1678/01/01 00:00:00",
        "2261/12/31 23:59:59",
        "2262/01/01 00:00:00",
    ]
    got = _parse(strings)
    ok = [True, False, False, False, True, False, False, False, False, False, True, False]
    ok += [False, True, True, False]
    np.testing.assert_array_equal(got.valid, ok)
    assert got.bad_examples == strings[1:4]
    leap = _ns(dt.datetime(2026, 3, 5, 23, 59, 59)) + NS  # :60, a leap second: the next second
    assert got.ns[10] == leap
    assert got.ns[4] == _ns(dt.datetime(2024, 2, 29, 8))
    assert got.ns[13] == _ns(dt.datetime(1678, 1, 1)) and got.ns[14] == _ns(
        dt.datetime(2261, 12, 31, 23, 59, 59)
    )
    assert (got.ns[~np.asarray(ok)] == 0).all()
    iso = _parse(["2026-03-05T08:00:00", "9999-01-01T00:00:00", "1677-01-01T00:00:00"])
    np.testing.assert_array_equal(iso.valid, [True, False, False])


# -------------------------------------------------------------------------- numbers


@pytest.mark.parametrize("unit,scale", [("s", 1), ("ms", 10**3), ("us", 10**6), ("ns", 10**9)])
def test_epoch_numbers_by_magnitude_and_by_the_unit_named(unit, scale):
    inst = _instants(20, seed=scale, lo=1974, hi=2230)
    whole = [_ns(d.replace(microsecond=0)) for d in inst]
    ints = [w // NS * scale for w in whole]
    for arr in (pa.array(ints, pa.int64()), pa.array([str(i) for i in ints])):
        got = parse_times(arr, path="f", name="t")
        assert got.kind == "utc" and got.style == f"epoch {unit}"
        np.testing.assert_array_equal(got.ns, whole)
        named = parse_times(arr, path="f", name="t", unit=unit)
        np.testing.assert_array_equal(named.ns, whole)
    floats = [i + 0.5 for i in ints]
    got = parse_times(pa.array(floats), path="f", name="t")  # the float's rounding: 1024 ns
    assert got.style == f"epoch {unit}"
    np.testing.assert_allclose(got.ns, [w + NS // (2 * scale) for w in whole], rtol=0, atol=2048)
    # the unit named is another: relative times in that unit
    other = {"s": "ms", "ms": "s", "us": "ns", "ns": "us"}[unit]
    rel = parse_times(pa.array(ints, pa.int64()), path="f", name="t", unit=other)
    assert rel.kind == "relative" and rel.style == (
        "seconds" if other == "s" else f"relative {other}"
    )
    f = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}[other]
    np.testing.assert_allclose(rel.seconds, np.asarray(ints, float) * f, rtol=1e-15)


def test_plain_numbers_are_relative_seconds_with_nan_and_null_invalid():
    # 10 numbers of 11: numbers (90 % of the sample)
    got = _parse(["0", "0,5", "1.25", "", "x", "2e1"] + [str(k) for k in range(3, 9)])
    assert got.kind == "relative" and got.style == "seconds"
    np.testing.assert_array_equal(got.valid, [True, True, True, False, False] + [True] * 7)
    want = [0.0, 0.5, 1.25, np.nan, np.nan, 20.0] + [float(k) for k in range(3, 9)]
    np.testing.assert_array_equal(got.seconds, want)
    assert got.bad_examples == ["", "x"]
    col = parse_times(pa.array([0.0, None, float("nan"), 2.5]), path="f", name="t")
    np.testing.assert_array_equal(col.valid, [True, False, False, True])
    np.testing.assert_array_equal(col.seconds, [0.0, np.nan, np.nan, 2.5])
    ms = parse_times(pa.array([0, 1500, None]), path="f", name="t", unit="ms")
    assert ms.style == "relative ms"
    np.testing.assert_array_equal(ms.seconds, [0.0, 1.5, np.nan])
    dec = parse_times(pa.array([Decimal("1.5"), Decimal("2.25")]), path="f", name="t")
    np.testing.assert_array_equal(dec.seconds, [1.5, 2.25])
    big = parse_times(pa.array([1e19, 2e19]), path="f", name="t")
    assert big.kind == "relative" and [w.code for w in big.notes] == ["implausible-time-unit"]
    assert "1e+19" in big.notes[0].message or "1.5e+19" in big.notes[0].message
    # the magnitude between two epoch units: relative seconds
    gap = parse_times(pa.array([5e10, 5e10 + 1]), path="f", name="t")
    assert gap.kind == "relative" and gap.notes == []


# -------------------------------------------------------------------------- Arrow types


def test_arrow_time_types_read_as_their_values():
    inst = [dt.datetime(2026, 3, 5, 8, 0, 0, 123000), dt.datetime(1999, 12, 31, 23, 59, 59)]
    for unit in ("s", "ms", "us", "ns"):
        ts = pa.array(inst + [None], pa.timestamp(unit, tz="Europe/Berlin"))
        got = parse_times(ts, path="f", name="t")
        assert got.kind == "utc" and got.zone == "Europe/Berlin"
        assert got.style == f"timestamp[{unit}]"
        want = [_ns(d) // {"s": NS, "ms": 10**6, "us": 1000, "ns": 1}[unit] for d in inst]
        want = [w * {"s": NS, "ms": 10**6, "us": 1000, "ns": 1}[unit] for w in want]
        assert list(got.ns[:2]) == want and got.ns[2] == 0
        np.testing.assert_array_equal(got.valid, [True, True, False])
        naive = parse_times(pa.array(inst, pa.timestamp(unit)), path="f", name="t")
        assert naive.kind == "naive" and naive.zone is None and list(naive.ns) == want
    chunked = pa.chunked_array(
        [pa.array(inst[:1], pa.timestamp("us")), pa.array(inst[1:], pa.timestamp("us"))]
    )
    assert list(parse_times(chunked, path="f", name="t").ns) == [_ns(d) for d in inst]
    dates = parse_times(pa.array([dt.date(2026, 3, 5), None], pa.date32()), path="f", name="t")
    assert dates.ns[0] == _ns(dt.datetime(2026, 3, 5)) and list(dates.valid) == [True, False]
    dur = parse_times(pa.array([1_500_000, None, -250], pa.duration("us")), path="f", name="t")
    assert dur.kind == "relative" and dur.style == "duration"
    np.testing.assert_array_equal(dur.seconds, [1.5, np.nan, -250e-6])
    np.testing.assert_array_equal(dur.valid, [True, False, True])
    tod = pa.array([dt.time(23, 59, 58), None, dt.time(23, 59, 59, 500000), dt.time(0, 0, 1)])
    got = parse_times(tod, path="f", name="t")
    assert got.kind == "relative" and got.style == "HH:MM:SS"
    np.testing.assert_array_equal(got.seconds, [86398.0, np.nan, 86399.5, 86401.0])
    np.testing.assert_array_equal(got.valid, [True, False, True, True])
    t32 = pa.array([3600, 7200], pa.time32("s"))
    np.testing.assert_array_equal(parse_times(t32, path="f", name="t").seconds, [3600.0, 7200.0])
    with pytest.raises(ReaderError, match=r"f: time column 't' has type bool, not a time"):
        parse_times(pa.array([True]), path="f", name="t")


def test_elapsed_times_continue_past_midnight():
    got = _parse(["23:59:58", "23:59:59,5", "bad", "00:00:01", "12:00:00", "00:00:00", "11:00:00"])
    assert got.kind == "relative" and got.style == "HH:MM:SS"
    # back from 12:00 to 00:00 is half a day, no new day; back more than half a day is one
    want = [86398.0, 86399.5, np.nan, 86401.0, 86400 + 43200.0, 86400.0, 86400 + 39600.0]
    np.testing.assert_array_equal(got.seconds, want)
    # a step back of half a day or less is no new day
    half = _parse(["12:00:00", "00:00:00", "23:00:00", "10:59:59"])
    np.testing.assert_array_equal(half.seconds, [43200.0, 0.0, 82800.0, 86400.0 + 39599.0])
    bad = _parse(["01:60:00", "01:00:61", "01:00:60", "01:02:03"])
    np.testing.assert_array_equal(bad.valid, [False, False, True, True])
    two = _parse(["23:00:00", "01:00:00"])  # two valid rows: the second on the next day
    np.testing.assert_array_equal(two.seconds, [82800.0, 90000.0])
    tod = pa.array([dt.time(23), None, dt.time(1)])
    np.testing.assert_array_equal(
        parse_times(tod, path="f", name="t").seconds, [82800.0, np.nan, 90000.0]
    )
    hours = _parse(["99:00:00", "100:00:00.25"])
    np.testing.assert_array_equal(hours.seconds, [356400.0, 360000.25])


def test_a_column_of_no_times_is_refused_with_an_example():
    with pytest.raises(ReaderError, match=r"f.csv: time column 'time' has no values"):
        _parse([None, ""])
    with pytest.raises(
        ReaderError, match=r"cannot read the times in column 'time' \(e.g. 'soon'\)"
    ):
        _parse(["soon", "later"])


def test_a_date_column_and_a_time_column_join():
    table = pa.table(
        {
            "date": pa.array(["05.03.2026", " 06.03.2026"]).dictionary_encode(),
            "clock": pa.array(["08:00:00 ", "23:59:59.5"]),
        }
    )
    got = parse_layout_times(table, Layout("wide", "clock", date="date"), path="f.csv")
    assert list(got.ns) == [
        _ns(dt.datetime(2026, 3, 5, 8)),
        _ns(dt.datetime(2026, 3, 6, 23, 59, 59, 500000)),
    ]
    one = pa.table({"t": pa.array([10, 20])})
    got = parse_layout_times(one, Layout("wide", "t", time_unit="ms"), path="f.csv")
    np.testing.assert_array_equal(got.seconds, [0.01, 0.02])


def test_take_keeps_the_rows_asked_for():
    t = Times("utc", np.array([True, False, True]), ns=np.array([5, 0, 7]), style="s", zone="UTC")
    sub = t.take(np.array([2, 0]))
    assert (sub.kind, sub.style, sub.zone, sub.seconds) == ("utc", "s", "UTC", None)
    assert list(sub.ns) == [7, 5] and list(sub.valid) == [True, True]
    r = Times("relative", np.array([True, True]), seconds=np.array([0.5, 1.5]))
    view = r.take(slice(1, None))
    assert view.ns is None and list(view.seconds) == [1.5]


# -------------------------------------------------------------------------- local times


def _zone_truth(wall: list[dt.datetime], tz: str, fold: int = 0) -> list[int]:
    z = ZoneInfo(tz)
    return [_ns(w.replace(tzinfo=z, fold=fold)) for w in wall]


def _walls(start: dt.datetime, stop: dt.datetime, step_s: int) -> list[dt.datetime]:
    out, w = [], start
    while w < stop:
        out.append(w)
        w += dt.timedelta(seconds=step_s)
    return out


@pytest.mark.parametrize("tz", ["Europe/Berlin", "America/New_York", "Australia/Lord_Howe"])
def test_naive_local_times_are_utc_as_zoneinfo_has_them(tz):
    wall = _instants(200, seed=3, lo=1990, hi=2035)
    got, notes = localize(np.asarray([_ns(w) for w in wall]), tz, path="f", name="y")
    truth = _zone_truth(wall, tz)
    # the repeated and the skipped hours: fold 0 (the first pass, the offset before)
    np.testing.assert_array_equal(got, truth)
    assert {n.code for n in notes} <= {"ambiguous-local-times", "nonexistent-local-times"}


def test_transitions_are_found_to_the_second_over_short_and_long_spans():
    z = ZoneInfo("Europe/Berlin")
    for lo, hi in ((dt.datetime(2026, 1, 1), dt.datetime(2026, 12, 31)),
                   (dt.datetime(2020, 1, 1), dt.datetime(2025, 12, 31))):  # fmt: skip
        lo_s, hi_s = _ns(lo) // NS, _ns(hi) // NS
        T, offsets = _transitions(z, lo_s, hi_s)
        want_T = []
        for y in range(lo.year, hi.year + 1):  # last Sunday of March and October, 01:00Z
            for m in (3, 10):
                d = max(dt.date(y, m, k) for k in range(25, 32) if dt.date(y, m, k).weekday() == 6)
                want_T.append(_ns(dt.datetime(d.year, d.month, d.day, 1)) // NS)
        assert T == want_T
        assert offsets == [3600, 7200] * (len(T) // 2) + [3600]
    assert _transitions(ZoneInfo("Asia/Tokyo"), 0, 10**8) == ([], [32400])
    assert _transitions(dt.timezone(dt.timedelta(hours=-5)), 0, 86400) == ([], [-18000])


def test_the_repeated_hour_is_the_first_pass_until_the_clock_steps_back():
    tz = "Europe/Berlin"  # 2026-10-25: 03:00 CEST -> 02:00 CET
    z = ZoneInfo(tz)
    utc0 = dt.datetime(2026, 10, 24, 23, 30, tzinfo=UTC)  # 01:30 CEST
    true_utc = [utc0 + dt.timedelta(minutes=10 * k) for k in range(18)]  # to 04:20 CET
    wall = [u.astimezone(z).replace(tzinfo=None) for u in true_utc]
    assert wall[3] == wall[9]  # 02:00 twice
    got, notes = localize(np.asarray([_ns(w) for w in wall]), tz, path="f.csv", name="y")
    np.testing.assert_array_equal(got, [_ns(u) for u in true_utc])
    assert notes == []
    # never stepping back inside the hour: the first pass, with a warning that says so
    once = [dt.datetime(2026, 10, 25, 2, 10), dt.datetime(2026, 10, 25, 2, 40)]
    got, notes = localize(np.asarray([_ns(w) for w in once]), tz, path="f.csv", name="y")
    np.testing.assert_array_equal(got, _zone_truth(once, tz, fold=0))
    assert [n.code for n in notes] == ["ambiguous-local-times"]
    assert notes[0].message == (
        "f.csv: 2 samples of 'y' fall in the repeated hour of Europe/Berlin (clocks went back "
        "at 2026-10-25T01:00:00+00:00) and their order does not tell which pass; read as the "
        "first pass (summer time)"
    )
    # a repeat of the same wall time is a step back too (the second pass from there)
    rep = [dt.datetime(2026, 10, 25, 2, 30)] * 2 + [dt.datetime(2026, 10, 25, 2, 45)]
    got, notes = localize(np.asarray([_ns(w) for w in rep]), tz, path="f.csv", name="y")
    np.testing.assert_array_equal(got, _zone_truth(rep[:1], tz, 0) + _zone_truth(rep[1:], tz, 1))
    assert notes == []
    # a step back across samples outside the hour does not count
    split = [dt.datetime(2026, 10, 25, 2, 50), dt.datetime(2026, 10, 25, 1, 0)]
    split += [dt.datetime(2026, 10, 25, 2, 10)]
    got, notes = localize(np.asarray([_ns(w) for w in split]), tz, path="f.csv", name="y")
    np.testing.assert_array_equal(got, _zone_truth(split, tz, 0))
    assert [n.code for n in notes] == ["ambiguous-local-times"]
    assert "2 samples" in notes[0].message


def test_the_skipped_hour_takes_the_offset_before_with_a_warning():
    tz = "America/New_York"  # 2026-03-08 02:00 EST -> 03:00 EDT
    wall = [dt.datetime(2026, 3, 8, 1, 59, 59), dt.datetime(2026, 3, 8, 2, 0)]
    wall += [dt.datetime(2026, 3, 8, 2, 59, 59), dt.datetime(2026, 3, 8, 3, 0)]
    got, notes = localize(np.asarray([_ns(w) for w in wall]), tz, path="f.csv", name="y")
    np.testing.assert_array_equal(got, _zone_truth(wall, tz, fold=0))
    assert got[1] - got[0] == NS and got[3] - got[2] == NS - 3600 * NS
    assert [n.code for n in notes] == ["nonexistent-local-times"]
    assert notes[0].message == (
        "f.csv: 2 samples of 'y' have local times that do not exist in America/New_York "
        "(clocks went forward at 2026-03-08T07:00:00+00:00); read with the offset before the "
        "change"
    )


def test_localize_of_no_times_a_fixed_offset_and_an_unknown_zone():
    empty, notes = localize(np.array([], dtype=np.int64), "Europe/Berlin", path="f", name="y")
    assert empty.size == 0 and notes == []
    w = np.array([_ns(dt.datetime(2026, 7, 1, 12))])
    got, _ = localize(w, "+05:30", path="f", name="y")
    assert got[0] == w[0] - 19800 * NS
    got, _ = localize(w, "Asia/Tokyo", path="f", name="y")
    assert got[0] == w[0] - 9 * 3600 * NS
    with pytest.raises(ReaderError, match=r"^f: "):
        localize(w, "Mars/Olympus", path="f", name="y")


@pytest.mark.parametrize("n", [30, 1200], ids=["regex", "fixed"])
@pytest.mark.parametrize("digits", [1, 3, 9, 10])
def test_fractions_of_any_width_read_to_the_nanosecond(n, digits):
    """Nine digits are nanoseconds; a tenth is below a nanosecond (cut off, or rounded where
    it rounds down: the tenth digit here is 1)."""
    strings, want = [], []
    for k in range(n):
        frac = (str(k * 7919 % 10**9).rjust(9, "0") + "1")[:digits]
        strings.append(f"05-Mar-2026 08:{k % 60:02d}:00.{frac}")
        ns = int((frac + "0" * 9)[:9])
        want.append(_ns(dt.datetime(2026, 3, 5, 8, k % 60)) + ns)
    got = _parse(strings)
    assert got.valid.all()
    np.testing.assert_array_equal(got.ns, want)


def test_the_sample_is_the_first_and_last_hundred_values():
    iso = [f"2026-03-05T08:{k // 60 % 60:02d}:{k % 60:02d}" for k in range(300)]
    want = [_ns(dt.datetime(2026, 3, 5, 8, k // 60 % 60, k % 60)) for k in range(300)]
    for strings, ok in (
        (["?"] * 100 + iso, [False] * 100 + [True] * 300),
        (iso + ["?"] * 100, [True] * 300 + [False] * 100),
        (["?"] * 99 + [""] + iso, [False] * 100 + [True] * 300),
    ):
        got = _parse(strings)  # half the sample: the style; the rest invalid
        assert got.style == "ISO 8601"
        np.testing.assert_array_equal(got.valid, ok)
        np.testing.assert_array_equal(got.ns[np.asarray(ok)], want)
    with pytest.raises(ReaderError, match="cannot read the times"):
        _parse(["?"] * 101 + iso[:99])  # 99 of the 200 sampled: no style


def test_the_thresholds_of_numbers_and_styles_hold_at_their_bounds():
    nine = _parse([str(k) for k in range(9)] + ["x"])  # 90 % numbers: numbers
    assert nine.kind == "relative" and nine.valid.sum() == 9
    half = _parse(["05-Mar-2026 08:00:00", "junk"])  # 50 % in a style: that style
    assert half.style == "%d-%b-%Y %H:%M:%S" and list(half.valid) == [True, False]
    assert half.bad_examples == ["junk"]


def test_the_epoch_units_magnitude_bounds():
    cases = {
        1e8: "epoch s",
        99_999_999.0: "seconds",
        9.2e9: "epoch s",
        1e10: "seconds",
        1e11: "epoch ms",
        1e13: "seconds",
        1e14: "epoch us",
        1e16: "seconds",
        1e17: "epoch ns",
        9e18: "epoch ns",
    }
    for mag, style in cases.items():
        got = parse_times(pa.array([mag, -mag, mag]), path="f", name="t")  # |median|
        assert got.style == style, mag
        assert got.notes == []
    at = parse_times(pa.array([1e8, 1e8]), path="f", name="t")
    assert list(at.ns) == [10**17, 10**17]
    # past int64 nanoseconds (2262-04-11): no time, in every unit, floats or integers
    for arr in (pa.array([9.2e9, 9.3e9]), pa.array([9_200_000_000, 9_300_000_000])):
        past = parse_times(arr, path="f", name="t")
        assert past.style == "epoch s" and list(past.valid) == [True, False]
        assert list(past.ns) == [9_200_000_000 * NS, 0]
    past_ms = parse_times(pa.array([9.2e12, 9.9e12]), path="f", name="t")
    assert past_ms.style == "epoch ms" and list(past_ms.valid) == [True, False]
    named = parse_times(pa.array([2e19, 2e19]), path="f", name="t", unit="s")
    assert named.kind == "relative" and named.notes == []  # the unit named: no note


def test_iso_8601_that_arrow_cannot_cast_goes_through_the_regex():
    got = _parse(["2026-3-5 8:00:00", "2026-03-05T08:00:01,5", "2026-03-05 08:00:02"])
    assert got.kind == "naive" and got.style == "ISO 8601"
    np.testing.assert_array_equal(
        got.ns,
        [
            _ns(dt.datetime(2026, 3, 5, 8)),
            _ns(dt.datetime(2026, 3, 5, 8, 0, 1, 500000)),
            _ns(dt.datetime(2026, 3, 5, 8, 0, 2)),
        ],
    )
    zoned = _parse(["2026-3-5 8:00:00+01:00", "2026-03-05 08:00:01 -01:00"])
    assert zoned.kind == "utc" and zoned.zone is None
    assert list(zoned.ns) == [
        _ns(dt.datetime(2026, 3, 5, 7)),
        _ns(dt.datetime(2026, 3, 5, 9, 0, 1)),
    ]
    dotted = _parse(["31.12.99 23:59", "01.01.00 00:00"])
    assert list(dotted.ns) == [_ns(dt.datetime(1999, 12, 31, 23, 59)), _ns(dt.datetime(2000, 1, 1))]


def test_transitions_at_the_window_s_edges_and_a_window_ending_in_another_offset():
    z = ZoneInfo("Europe/Berlin")
    spring = _ns(dt.datetime(2026, 3, 29, 1)) // NS  # 02:00 CET -> 03:00 CEST
    # the window starts half an hour before the change, ends in summer time
    assert _transitions(z, spring - 1800, spring + 100 * 86400) == ([spring], [3600, 7200])
    jan = _ns(dt.datetime(2026, 1, 1)) // NS
    assert _transitions(z, jan, jan + 200 * 86400) == ([spring], [3600, 7200])


def test_localize_across_a_zone_s_change_of_its_own_offset_and_at_the_hour_s_edges():
    # Samoa skipped 2011-12-30 (UTC-10 -> UTC+14): three offsets, no two alike around it
    apia = [
        dt.datetime(2011, 12, 29, 23, 59),
        dt.datetime(2011, 12, 30, 12),
        dt.datetime(2011, 12, 31, 0, 1),
    ]
    apia = [dt.datetime(2011, 9, 1)] + apia + [dt.datetime(2012, 5, 1)]
    got, notes = localize(np.asarray([_ns(w) for w in apia]), "Pacific/Apia", path="f", name="y")
    np.testing.assert_array_equal(got, _zone_truth(apia, "Pacific/Apia", fold=0))
    assert [n.code for n in notes] == ["nonexistent-local-times"]
    # 03:00 in Berlin on 2026-10-25 is the hour after the repeated one: no pass to choose
    tz = "Europe/Berlin"
    edge = [dt.datetime(2026, 10, 25, 2, 10), dt.datetime(2026, 10, 25, 2, 40)]
    edge += [dt.datetime(2026, 10, 25, 3, 0)]
    got, notes = localize(np.asarray([_ns(w) for w in edge]), tz, path="f", name="y")
    np.testing.assert_array_equal(got, _zone_truth(edge, tz, fold=0))
    assert got[2] == _ns(dt.datetime(2026, 10, 25, 2, tzinfo=UTC))
    assert "2 samples" in notes[0].message
    # one nanosecond forward is no step back
    ns = np.asarray([_ns(dt.datetime(2026, 10, 25, 2, 30))] * 2) + np.array([0, 1])
    got, notes = localize(ns, tz, path="f", name="y")
    assert list(got - ns) == [-7200 * NS] * 2 and [n.code for n in notes] == [
        "ambiguous-local-times"
    ]
    # a fall-back with no sample in its repeated hour, then one with a sample in it
    later = [dt.datetime(2025, 6, 1, 12), dt.datetime(2026, 10, 25, 2, 30)]
    got, notes = localize(np.asarray([_ns(w) for w in later]), tz, path="f", name="y")
    np.testing.assert_array_equal(got, _zone_truth(later, tz, fold=0))
    assert [n.code for n in notes] == ["ambiguous-local-times"]


def test_a_twelve_is_no_day_over_twelve():
    amb = _parse(["01/12/2026 08:00", "12/04/2026 08:00"])
    assert amb.style == "%d/%m/%Y %H:%M:%S" and [w.code for w in amb.notes] == [
        "ambiguous-date-order"
    ]
    assert list(amb.ns) == [_ns(dt.datetime(2026, 12, 1, 8)), _ns(dt.datetime(2026, 4, 12, 8))]


def test_the_unit_named_holds_for_numbers_written_as_strings_and_nulls_stay_invalid():
    ms = _parse(["1500", "3000"], unit="ms")
    assert ms.kind == "relative" and ms.style == "relative ms"
    np.testing.assert_array_equal(ms.seconds, [1.5, 3.0])
    frac = _parse(["1500,5", "3000"], unit="ms")
    np.testing.assert_array_equal(frac.seconds, [1.5005, 3.0])
    for arr in (
        pa.array([1.7e9, float("nan"), None, 1.7e9]),
        pa.array([17 * 10**8, None, None, 17 * 10**8]),
    ):
        got = parse_times(arr, path="f", name="t")
        assert got.style == "epoch s"
        np.testing.assert_array_equal(got.valid, [True, False, False, True])
        assert list(got.ns) == [17 * 10**17, 0, 0, 17 * 10**17]


def test_an_epoch_of_exactly_2_63_ns_is_no_time_and_epochs_are_int64_nanoseconds():
    # 2**63 ns is one past int64's largest: no time (it would wrap to 1677), in ns or in s
    for vals, style in (
        ([1.7e18, 2.0**63, 1.7e18 + 2**20], "epoch ns"),
        ([1.7e9, 2.0**63 / 1e9, 1.7e9 + 0.5], "epoch s"),
    ):
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no NumPy cast warning either
            got = parse_times(pa.array(vals), path="f", name="t")
        assert got.style == style and list(got.valid) == [True, False, True]
        assert got.ns.dtype == np.int64  # the documented int64 nanoseconds, not floats
        want = [
            1_700_000_000 * NS,
            0,
            1_700_000_000 * NS + (2**20 if style == "epoch ns" else NS // 2),
        ]
        assert list(got.ns) == want


def test_z_utc_gmt_and_plus_00_00_are_one_zone():
    same = ["2026-03-05T08:00:00Z", "2026-03-05T09:00:00+00:00", "2026-03-05T10:00:00 UTC"]
    assert sample_zone(same) == "UTC"
    assert sample_zone(["2026-03-05T08:00:00GMT", "2026-03-05T09:00:00+0000"]) == "UTC"
    assert sample_zone(["2026-03-05T08:00:00Z", "2026-03-05T09:00:00+01:00"]) is None
    got = _parse(["2026-03-05T08:00:00Z", "2026-03-05T09:00:00+00:00"])
    assert got.zone == "UTC"
    assert list(got.ns) == [_ns(dt.datetime(2026, 3, 5, 8)), _ns(dt.datetime(2026, 3, 5, 9))]


def test_a_joined_date_and_time_that_cannot_be_read_names_the_file():
    table = pa.table({"date": pa.array(["soon", "later"]), "clock": pa.array(["x", "y"])})
    with pytest.raises(
        ReaderError, match=r"^f\.csv: cannot read the times in column 'date \+ clock'"
    ):
        parse_layout_times(table, Layout("wide", "clock", date="date"), path="f.csv")


@pytest.mark.parametrize("n", [3, 1200])
def test_rows_no_style_matches_are_invalid_without_a_numpy_warning(n):
    good = [f"05-Mar-2026 08:00:{i % 60:02d}.250" for i in range(n - 1)]
    values = good[: n // 2] + ["junk"] + good[n // 2 :]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = _parse(values)
    assert got.style == "%d-%b-%Y %H:%M:%S" and int(got.valid.sum()) == n - 1
    assert not got.valid[n // 2] and got.ns[n // 2] == 0
    assert got.ns[0] == _ns(dt.datetime(2026, 3, 5, 8, 0, 0, 250000))


def test_iso_8601_s_fast_path_reads_its_sample_s_kinds_itself():
    """``_iso_times`` (Arrow's cast) answers for an all-naive or an all-zoned sample, with
    nulls invalid and the years at int64's bounds kept; a mixed sample is left to the regex."""
    from relayid.io.tabular.times import _iso_times, _sample

    naive = pa.array(["2026-03-05T08:00:00", None, "1678-01-01T00:00:00", "2261-12-31T23:59:59.5"])
    got = _iso_times(naive, _sample(naive))
    assert got is not None and (got.kind, got.style) == ("naive", "ISO 8601")
    assert list(got.valid) == [True, False, True, True]
    want = [
        dt.datetime(2026, 3, 5, 8),
        dt.datetime(1678, 1, 1),
        dt.datetime(2261, 12, 31, 23, 59, 59, 500000),
    ]
    assert [got.ns[i] for i in (0, 2, 3)] == [_ns(d) for d in want]
    zoned = pa.array(["2026-03-05T08:00:00+01:00", "2026-03-05T09:00:00+01:00"])
    got = _iso_times(zoned, _sample(zoned))
    assert got is not None and (got.kind, got.zone) == ("utc", "+01:00")
    assert list(got.ns) == [_ns(dt.datetime(2026, 3, 5, 7)), _ns(dt.datetime(2026, 3, 5, 8))]
    mixed = pa.array(["2026-03-05T08:00:00+01:00", "2026-03-05T09:00:00"])
    assert _iso_times(mixed, _sample(mixed)) is None
    # the same through parse_times: a null invalid, 1678 (int64's first whole year) valid
    got = _parse(["2026-03-05T08:00:00", None, "1678-01-01T00:00:00"])
    assert list(got.valid) == [True, False, True] and got.ns[2] == _ns(dt.datetime(1678, 1, 1))


def test_half_numbers_are_no_number_column():
    # 5 numbers of 10 (under 90 %): the style the other half is written in
    got = _parse(["12.5"] * 5 + [f"05-Mar-2026 08:00:0{k}" for k in range(5)])
    assert got.style == "%d-%b-%Y %H:%M:%S" and list(got.valid) == [False] * 5 + [True] * 5
    assert got.ns[5] == _ns(dt.datetime(2026, 3, 5, 8))


@pytest.mark.parametrize("n", [3, 1200])
def test_a_style_s_label_says_with_utc_offset_in_regex_and_fixed_columns(n):
    wall = [dt.datetime(2026, 3, 5, 8) + dt.timedelta(seconds=k) for k in range(n)]
    got = _parse([w.strftime("%d-%b-%Y %H:%M:%S +01:00") for w in wall])
    assert got.kind == "utc" and got.style == "%d-%b-%Y %H:%M:%S with UTC offset"
    assert got.zone == "+01:00"
    np.testing.assert_array_equal(got.ns, [_ns(w) - 3600 * NS for w in wall])


@pytest.mark.parametrize("n", [3, 1200])
@pytest.mark.parametrize("fmt", ["%d.%m.%Y %H:%M", "%d.%m.%Y", "%Y/%m/%d", "%d-%b-%Y %H:%M"])
def test_values_without_seconds_or_without_a_time_read_as_whole_minutes_or_midnight(n, fmt):
    wall = [dt.datetime(2026, 3, 5, 8) + dt.timedelta(minutes=k) for k in range(n)]
    if "%H" not in fmt:
        wall = [dt.datetime(2026, 1, 1) + dt.timedelta(days=k % 300) for k in range(n)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = _parse([w.strftime(fmt) for w in wall])
    assert got.kind == "naive" and got.valid.all()
    np.testing.assert_array_equal(got.ns, [_ns(w) for w in wall])


@pytest.mark.parametrize(
    "bad",
    [
        "05-Mar-2026 08x00:00.250",  # another literal
        "05-Mar-2026 08:0::00.250",  # a ':' where a digit is (one past '9')
        "05-Mar-2026 08:00:00x250",  # no decimal point before the fraction
    ],
)
def test_a_row_that_breaks_a_fixed_layout_is_invalid(bad):
    wall = [dt.datetime(2026, 3, 5, 8) + dt.timedelta(seconds=k) for k in range(1200)]
    values = [w.strftime("%d-%b-%Y %H:%M:%S") + ".250" for w in wall]
    values[600] = bad
    values[601] = values[601].replace(".250", ",250")  # a decimal comma is a decimal point
    got = _parse(values)
    assert not got.valid[600] and got.ns[600] == 0 and int(got.valid.sum()) == 1199
    keep = np.arange(1200) != 600
    np.testing.assert_array_equal(
        got.ns[keep], [_ns(w) + 250_000_000 for i, w in enumerate(wall) if i != 600]
    )


def test_am_pm_rows_that_match_no_style_or_give_hour_13_stay_invalid():
    got = _parse(
        ["2026-03-05 08:00:00 AM", "2026-03-05 09:00:00 PM", "garbage", "2026-03-05 13:00:00 PM"]
    )
    assert got.valid.tolist() == [True, True, False, False]
    want = [_ns(dt.datetime(2026, 3, 5, 8)), _ns(dt.datetime(2026, 3, 5, 21))]
    assert got.ns[:2].tolist() == want


def test_the_last_day_of_december_and_one_past_it():
    got = _parse(["12/31/2026 10:00 AM", "12/32/2026 10:00 AM", "01/31/2027 1:00 PM"])
    assert got.valid.tolist() == [True, False, True]
    assert got.ns[0] == _ns(dt.datetime(2026, 12, 31, 10))
    assert got.ns[2] == _ns(dt.datetime(2027, 1, 31, 13))


def test_a_fixed_width_column_whose_first_value_matches_no_style_reads_the_rest():
    """The fixed byte columns take their layout from the first value: a first value of the
    same width that the style's regex refuses sends the column to the regex path (no error),
    and only that row is invalid."""
    wall = [dt.datetime(2026, 3, 5, 8) + dt.timedelta(seconds=7 * k) for k in range(1200)]
    values = [w.strftime("%d-%b-%Y %H:%M:%S") + ".250" for w in wall]
    values[0] = "05-Mar-2026 08x00:00.250"  # the same width, no style
    got = _parse(values)
    assert got.style == "%d-%b-%Y %H:%M:%S"
    assert not got.valid[0] and got.ns[0] == 0 and bool(got.valid[1:].all())
    np.testing.assert_array_equal(got.ns[1:], [_ns(w) + 250_000_000 for w in wall[1:]])


@pytest.mark.parametrize("start", [4, 5])
def test_a_sliced_string_array_is_cut_into_fixed_columns_from_its_own_first_row(start):
    """A slice of an Arrow string array (its offset not 0) in the fixed byte columns: the rows
    of the slice, not those its buffers begin with."""
    from relayid.io.tabular.times import STYLES, _FixedFields, _parse_styled

    wall = [dt.datetime(2026, 3, 5, 8) + dt.timedelta(seconds=13 * k) for k in range(1300)]
    strings = pa.array([w.strftime("%d-%b-%Y %H:%M:%S") for w in wall])
    part = strings.slice(start, 1200)
    regex = dict(STYLES)["dd-Mon-yyyy"]
    fixed = _FixedFields.build(part, regex)
    assert fixed is not None  # 1200 values of one width and layout
    want = wall[start : start + 1200]
    np.testing.assert_array_equal(fixed.ints("S", 0), [w.second for w in want])
    got = _parse_styled(part, "dd-Mon-yyyy", regex, "f.csv", "time")
    assert got.valid.all()
    np.testing.assert_array_equal(got.ns, [_ns(w) for w in want])


def test_a_longer_last_value_keeps_a_column_off_the_fixed_columns():
    """Values of different widths are no fixed layout, even when only the last is longer (its
    first bytes would fit the layout of the others): its fraction is read."""
    wall = [dt.datetime(2026, 3, 5, 8) + dt.timedelta(seconds=k) for k in range(1200)]
    values = [w.strftime("%d-%b-%Y %H:%M:%S") for w in wall]
    values[-1] += ".500"
    got = _parse(values)
    assert got.valid.all()
    want = [_ns(w) for w in wall]
    want[-1] += 500_000_000
    np.testing.assert_array_equal(got.ns, want)


@pytest.mark.parametrize("n", [30, 1200], ids=["regex", "fixed"])
def test_whole_seconds_after_2116_are_exact_to_the_nanosecond(n):
    """Integer nanoseconds throughout: past 2116 a float64 of the nanoseconds of an odd
    second is off by up to 512 ns."""
    inst = _instants(n, seed=n, lo=2200, hi=2260)
    inst = [d.replace(microsecond=0, second=d.second | 1) for d in inst]
    got = _parse([d.strftime("%d-%b-%Y %H:%M:%S") for d in inst])
    assert got.valid.all() and got.ns.dtype == np.int64
    np.testing.assert_array_equal(got.ns, [_ns(d) for d in inst])


def test_a_four_digit_year_under_100_is_no_two_digit_year():
    """``0099`` is the year 99 (before int64 nanoseconds: invalid), not 1999; only a year
    written with two digits (``05-Mar-70``) is 1970-2069."""
    got = _parse(["2026/03/05 08:00:00", "0100/03/05 08:00:00", "0099/03/05 08:00:00"])
    assert got.valid.tolist() == [True, False, False]
    assert got.ns.tolist() == [_ns(dt.datetime(2026, 3, 5, 8)), 0, 0]
    got = _parse(["05-Mar-0070 08:00:00", "05-Mar-70 08:00:00", "05-Mar-0005 08:00:00"])
    assert got.valid.tolist() == [False, True, False]
    assert got.ns[1] == _ns(dt.datetime(1970, 3, 5, 8))
    assert _parse(["2026-03-05 08:00:00", "0099-03-05 08:00:00"]).valid.tolist() == [True, False]


@pytest.mark.parametrize("digits", [2, 4])
def test_the_year_s_width_decides_in_fixed_columns(digits):
    wall = [dt.datetime(2026, 3, 5, 8) + dt.timedelta(seconds=k) for k in range(1200)]
    fmt = "%d-%b-%y %H:%M:%S" if digits == 2 else "%d-%b-%Y %H:%M:%S"
    values = [w.strftime(fmt) for w in wall]
    values[600] = (
        values[600].replace("-26 ", "-99 ")
        if digits == 2
        else values[600].replace("-2026", "-0099")
    )
    got = _parse(values)
    want = [_ns(w) for w in wall]
    if digits == 2:
        want[600] = _ns(wall[600].replace(year=1999))
    else:
        want[600] = 0
    assert int(got.valid.sum()) == (1200 if digits == 2 else 1199)
    np.testing.assert_array_equal(got.ns, want)


def test_ambiguous_dates_with_a_utc_offset_keep_their_note():
    got = _parse(["03/05/2026 08:00:00 +01:00", "04/06/2026 09:00:00 +01:00"])
    assert got.kind == "utc" and [w.code for w in got.notes] == ["ambiguous-date-order"]
    want = [dt.datetime(2026, 5, 3, 7), dt.datetime(2026, 6, 4, 8)]  # day first, 1 h off
    assert got.ns.tolist() == [_ns(d) for d in want]


def test_the_sample_starts_at_the_first_value():
    """180 numbers of the 200 sampled (the first 100 and the last 100, the first value one of
    them, the 101st not): a number column at exactly 90 %; the 21 other values invalid."""
    values = [f"{k}.5" for k in range(300)]
    values[80:101] = ["05-Mar-2026 08:00:00"] * 21
    got = _parse(values)
    ok = np.ones(300, dtype=bool)
    ok[80:101] = False
    assert got.kind == "relative"
    np.testing.assert_array_equal(got.valid, ok)
    np.testing.assert_array_equal(got.seconds[ok], [k + 0.5 for k in range(300) if ok[k]])


def test_timestamps_in_ns_of_two_chunks_and_in_ms_are_exact_int64_nanoseconds():
    inst = _instants(40, seed=7, lo=2000, hi=2100)
    want = [_ns(d) for d in inst]
    two = pa.chunked_array(
        [pa.array(want[:15], pa.timestamp("ns")), pa.array(want[15:], pa.timestamp("ns"))]
    )
    got = parse_times(two, path="f", name="t")
    assert got.ns.dtype == np.int64 and got.ns.tolist() == want and got.valid.all()
    ms = parse_times(pa.array(inst, pa.timestamp("ms")), path="f", name="t")  # ms exactly
    assert ms.ns.dtype == np.int64 and ms.ns.tolist() == want


def test_four_letter_month_names_read_by_their_first_three_letters():
    got = _parse(["05-Sept-2026 08:00:00", "05-June-2026 08:00:00", "05-Juli-2026 08:00:00"])
    want = [dt.datetime(2026, m, 5, 8) for m in (9, 6, 7)]
    assert got.valid.all() and got.ns.tolist() == [_ns(d) for d in want]
