"""Shared historian helpers: time parsing (hypothesis), CSV shapes (hypothesis), DST, quality."""

from __future__ import annotations

import datetime as dt
import re
import string
from zoneinfo import ZoneInfo

import numpy as np
import pyarrow as pa
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import relayid.io as rio
from relayid.errors import ReaderError
from relayid.io import writers
from relayid.io.tabular.layout import detect_layout, group_rows
from relayid.io.tabular.times import STYLES as TIME_STYLES
from relayid.io.tabular.times import Times, _FixedFields, localize, parse_times
from relayid.io.tabular.values import numeric_values, quality_good

UTC = dt.timezone.utc
FAST = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)

instants = st.datetimes(min_value=dt.datetime(1990, 1, 1), max_value=dt.datetime(2090, 12, 31)).map(
    lambda d: d.replace(microsecond=(d.microsecond // 1000) * 1000)
)


def ns_of(d: dt.datetime) -> int:
    """Nanoseconds since 1970 of a naive datetime read as UTC (ms resolution)."""
    return int((d - dt.datetime(1970, 1, 1)) // dt.timedelta(milliseconds=1)) * 1_000_000


def parse(values: list[str]) -> Times:
    return parse_times(pa.array(values), path="f.csv", name="time")


# --------------------------------------------------------------------------------------------
# timestamp parsing


STYLES = {
    "iso-z": lambda d: d.strftime("%Y-%m-%dT%H:%M:%S.") + f"{d.microsecond // 1000:03d}Z",
    "iso-space-naive": lambda d: d.strftime("%Y-%m-%d %H:%M:%S.") + f"{d.microsecond // 1000:03d}",
    "pi": lambda d: d.strftime("%d-%b-%Y %H:%M:%S.") + f"{d.microsecond // 1000:03d}",
    "pi-2digit-year": lambda d: d.strftime("%d-%b-%y %H:%M:%S.") + f"{d.microsecond // 1000:03d}",
    "ymd-slash": lambda d: d.strftime("%Y/%m/%d %H:%M:%S.") + f"{d.microsecond // 1000:03d}",
    "german": lambda d: d.strftime("%d.%m.%Y %H:%M:%S,") + f"{d.microsecond // 1000:03d}",
}


@FAST
@given(ds=st.lists(instants, min_size=1, max_size=20), style=st.sampled_from(sorted(STYLES)))
def test_timestamp_styles_parse_to_the_written_instant(ds, style):
    if style == "pi-2digit-year":
        ds = [d for d in ds if 1970 <= d.year <= 2069] or [dt.datetime(2026, 3, 5)]
    times = parse([STYLES[style](d) for d in ds])
    assert times.valid.all()
    assert times.kind == ("utc" if style == "iso-z" else "naive")
    assert times.ns is not None
    assert times.ns.tolist() == [ns_of(d) for d in ds]


@FAST
@given(d=instants, minutes=st.integers(-14 * 60, 14 * 60))
def test_iso_8601_with_offsets_is_utc(d, minutes):
    sign = "+" if minutes >= 0 else "-"
    off = f"{sign}{abs(minutes) // 60:02d}:{abs(minutes) % 60:02d}"
    values = [d.strftime("%Y-%m-%dT%H:%M:%S") + off, d.strftime("%Y-%m-%d %H:%M:%S") + off]
    times = parse(values)
    want = ns_of(d.replace(microsecond=0)) - minutes * 60 * 1_000_000_000
    assert times.kind == "utc"
    assert times.ns is not None and times.ns.tolist() == [want, want]


#: every style of :data:`relayid.io.tabular.times.STYLES` that takes a UTC offset, as written
#: by a historian (``None``: the anchor value that fixes a day/month order, same offset)
OFFSET_STYLES = {
    # ISO 8601 by the regex (a junk value keeps it off Arrow's cast, which is tested above)
    "iso8601": ("%Y-%m-%dT%H:%M:%S", "junk"),
    "ymd-slash": ("%Y/%m/%d %H:%M:%S", None),
    "dd-Mon-yyyy": ("%d-%b-%Y %H:%M:%S", None),
    "dd.mm.yyyy": ("%d.%m.%Y %H:%M:%S", None),
    "a/b/yyyy": ("%m/%d/%Y %H:%M:%S", "12/31/2020 11:59:59"),
    "a-b-yyyy": ("%d-%m-%Y %H:%M:%S", "31-12-2020 11:59:59"),
}


def _offset_text(minutes: int, spelling: str) -> str:
    sign = "+" if minutes >= 0 else "-"
    hh, mm = divmod(abs(minutes), 60)
    if minutes == 0 and spelling == "Z":
        return "Z"
    return {"+HH:MM": f"{sign}{hh:02d}:{mm:02d}", "+HHMM": f"{sign}{hh:02d}{mm:02d}"}.get(
        spelling, f"{sign}{hh:02d}:{mm:02d}"
    )


@FAST
@given(
    d=instants,
    minutes=st.integers(-14 * 60, 14 * 60) | st.sampled_from([60, -60, 330, 0]),
    style=st.sampled_from(sorted(OFFSET_STYLES)),
    spelling=st.sampled_from(["+HH:MM", "+HHMM", "Z"]),
    space=st.booleans(),
)
def test_every_style_applies_its_utc_offset_as_the_instant_written(
    d, minutes, style, spelling, space
):
    """08:00 +01:00 is 07:00Z in every style that takes an offset: the parsed instant against
    Python's own ``datetime`` with that ``timezone`` (issue 33: the offset's sign in the regex
    styles was untested, the ISO test above goes through Arrow's cast)."""
    fmt, anchor = OFFSET_STYLES[style]
    d = d.replace(microsecond=0)
    off = (" " if space else "") + _offset_text(minutes, spelling)
    values = [d.strftime(fmt) + off]
    if anchor is not None:
        values.append(anchor if anchor == "junk" else anchor + off)
    times = parse(values)
    zone = dt.timezone(dt.timedelta(minutes=minutes))
    want = int(d.replace(tzinfo=zone).timestamp()) * 10**9
    assert times.kind == "utc" and times.valid[0]
    assert times.ns is not None and int(times.ns[0]) == want, (values, times.style)


def test_an_offset_east_of_utc_is_earlier_in_utc():
    """The example of issue 33, every style: 08:00 at +01:00 is 07:00Z, not 09:00Z."""
    d = dt.datetime(2026, 3, 5, 8, 0)
    want = int(dt.datetime(2026, 3, 5, 7, 0, tzinfo=UTC).timestamp()) * 10**9
    for style, (fmt, anchor) in OFFSET_STYLES.items():
        values = [d.strftime(fmt) + " +01:00"]
        if anchor is not None:
            values.append(anchor if anchor == "junk" else anchor + " +01:00")
        times = parse(values)
        assert times.ns is not None and int(times.ns[0]) == want, style


@pytest.mark.parametrize("zone", ["+01:00", "-05:30", "Europe/Amsterdam", "America/New_York"])
@pytest.mark.parametrize("unit", ["s", "ms", "us", "ns"])
def test_a_zoned_arrow_timestamp_column_is_its_utc_instant(zone, unit):
    """A Parquet/Arrow timestamp column with a time zone holds UTC instants: 08:00 local is
    read as the instant Python's zoneinfo gives (winter and summer), in every unit."""
    if "/" in zone:
        tz: dt.tzinfo = ZoneInfo(zone)
    else:
        minutes = int(zone[1:3]) * 60 + int(zone[4:])
        tz = dt.timezone(dt.timedelta(minutes=-minutes if zone[0] == "-" else minutes))
    local = [
        dt.datetime(2026, 1, 15, 8, 0, tzinfo=tz),
        dt.datetime(2026, 7, 15, 8, 0, 30, tzinfo=tz),
    ]
    times = parse_times(pa.array(local, pa.timestamp(unit, tz=zone)), path="f", name="t")
    assert times.kind == "utc" and times.ns is not None
    assert times.ns.tolist() == [int(d.timestamp()) * 10**9 for d in local]


@FAST
@given(d=instants, unit=st.sampled_from(["s", "ms", "ns"]))
def test_epoch_numbers_by_magnitude(d, unit):
    ns = ns_of(d)
    if d.year < 1974:  # below 1e8 s an epoch in seconds cannot be told from relative seconds
        return
    value = {"s": ns // 10**9, "ms": ns // 10**6, "ns": ns}[unit]
    times = parse_times(pa.array([value, value + 1]), path="f", name="t")
    assert times.kind == "utc"
    step = {"s": 10**9, "ms": 10**6, "ns": 1}[unit]
    assert times.ns is not None
    assert times.ns.tolist() == [value * step, (value + 1) * step]
    as_text = parse([str(value), str(value + 1)])
    assert as_text.ns is not None and as_text.ns.tolist() == times.ns.tolist()


@FAST
@given(x=st.lists(st.floats(0, 1e7, allow_nan=False), min_size=1, max_size=10))
def test_plain_seconds_are_relative(x):
    times = parse_times(pa.array(x, pa.float64()), path="f", name="t")
    assert times.kind == "relative"
    assert times.seconds is not None and times.seconds.tolist() == x


@FAST
@given(d=instants)
def test_us_style_with_am_pm(d):
    h12 = (d.hour + 11) % 12 + 1
    s = f"{d.month}/{d.day}/{d.year} {h12}:{d:%M:%S} {'PM' if d.hour >= 12 else 'AM'}"
    times = parse([s, "12/31/2020 11:59:59 PM"])  # a day > 12 fixes the order: month/day
    assert times.ns is not None and times.ns[0] == ns_of(d.replace(microsecond=0))


def test_elapsed_hh_mm_ss_continues_past_midnight():
    times = parse(["23:59:58.5", "23:59:59.5", "00:00:00.5"])
    assert times.kind == "relative"
    assert times.seconds is not None
    np.testing.assert_allclose(times.seconds - times.seconds[0], [0, 1, 2])


def test_impossible_dates_are_invalid_rows():
    times = parse(["2026-02-28 10:00:00", "2026-02-30 10:00:00", "2026-02-28 25:00:00"])
    assert times.valid.tolist() == [True, False, False]


def test_unknown_time_text_raises():
    with pytest.raises(ReaderError, match=r"f\.csv: cannot read the times in column 'time'"):
        parse(["soon", "later"])
    with pytest.raises(ReaderError, match="has no values"):
        parse(["", ""])
    with pytest.raises(ReaderError, match="has type bool, not a time"):
        parse_times(pa.array([True]), path="f", name="time")


# --------------------------------------------------------------------------------------------
# DST


@FAST
@given(
    year=st.integers(2000, 2037),
    zone=st.sampled_from(
        ["Europe/Amsterdam", "America/New_York", "Australia/Sydney", "Australia/Lord_Howe"]
    ),
    step_min=st.sampled_from([1, 7, 10, 29]),  # < the repeated span: the order resolves it
    offset_min=st.integers(0, 59),
)
def test_localize_inverts_zoneinfo_across_both_dst_changes(year, zone, step_min, offset_min):
    z = ZoneInfo(zone)

    def off(t: dt.datetime) -> dt.timedelta | None:
        return t.astimezone(z).utcoffset()

    # the changes of that year, found by zoneinfo alone (daily scan, then hourly)
    day = dt.datetime(year, 1, 1, tzinfo=UTC)
    changes = []
    for k in range(366):
        a, b = day + dt.timedelta(days=k), day + dt.timedelta(days=k + 1)
        if off(a) != off(b):
            changes.append(
                next(
                    a + dt.timedelta(hours=h)
                    for h in range(25)
                    if off(a + dt.timedelta(hours=h)) != off(a)
                )
            )
    assert len(changes) == 2
    for change in changes:
        start = change - dt.timedelta(hours=3, minutes=offset_min)
        utc = [start + dt.timedelta(minutes=step_min * k) for k in range(6 * 60 // step_min)]
        wall = np.array([ns_of(t.astimezone(z).replace(tzinfo=None)) for t in utc])
        got, notes = localize(wall, zone, path="f", name="x")
        want = np.array([ns_of(t.replace(tzinfo=None)) for t in utc])
        assert got.tolist() == want.tolist()
        assert not [n for n in notes if n.code == "ambiguous-local-times"]


def test_localize_without_changes_and_with_an_unknown_zone():
    wall = np.array([0, 10**9])
    got, notes = localize(wall, "Asia/Kolkata", path="f", name="x")
    assert got.tolist() == [-19800 * 10**9, -19799 * 10**9] and notes == []
    with pytest.raises(ReaderError, match="unknown time zone 'No/Where'"):
        localize(wall, "No/Where", path="f", name="x")


# --------------------------------------------------------------------------------------------
# CSV shapes

junk_text = st.text(
    alphabet=string.ascii_letters + string.digits + " :#-=./", min_size=1, max_size=30
).filter(lambda s: s.strip() != "")
#: a junk line: one text, or two joined by the file's delimiter (fewer fields than the data)
junk_line = st.lists(junk_text, min_size=1, max_size=2)
finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False, width=64)


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    shape=st.sampled_from([(",", "."), (";", "."), (";", ","), ("\t", "."), ("\t", ",")]),
    before=st.lists(junk_line, max_size=4),
    after=st.lists(junk_line, max_size=3),
    ys=st.lists(finite, min_size=2, max_size=30),
    style=st.sampled_from(["arrow", "historian", "epoch-ms", "seconds", "local"]),
    layout=st.sampled_from(["wide", "long"]),
)
def test_csv_shapes_read_back_exactly(tmp_path_factory, shape, before, after, ys, style, layout):
    delimiter, decimal = shape
    n = len(ys)
    t = np.arange(n) * 0.5
    s = {"OP": (t, np.where(np.arange(n) % 4 < 2, 1.0, -1.0)), "PV": (t, np.array(ys))}
    epoch = None if style == "seconds" else dt.datetime(2026, 3, 5, 7, tzinfo=UTC)
    before = [delimiter.join(parts) for parts in before]
    after = [delimiter.join(parts) for parts in after]
    p = tmp_path_factory.mktemp("shape") / "s.csv"
    writers.write_csv(
        p,
        s,
        epoch,
        layout=layout,
        delimiter=delimiter,
        decimal=decimal,
        time_style=style,
        junk_before=before,
        junk_after=after,
    )
    rec = rio.read(p, u="OP", y="PV")
    np.testing.assert_array_equal(rec.y.values, ys)
    np.testing.assert_allclose(rec.y.t, t, atol=1e-9)
    assert rec.source.details["delimiter"] == delimiter
    assert rec.source.details["layout"] == layout
    junk = [w.message for w in rec.warnings if w.code == "junk-lines-skipped"]
    if before or after:
        assert len(junk) == 1
        assert f"skipped {len(before) + len(after)} line" in junk[0]
    else:
        assert junk == []


# --------------------------------------------------------------------------------------------
# layouts, values, quality


def test_detect_layout_wide_long_and_quality_columns():
    w = detect_layout("f", ["Date Time", "FIC1.PV [m3/h]", "FIC1.PV [m3/h] Quality", "FIC1.OP"])
    assert w.kind == "wide" and w.time == "Date Time"
    assert dict(w.signals) == {"FIC1.PV": "FIC1.PV [m3/h]", "FIC1.OP": "FIC1.OP"}
    assert dict(w.quality_of) == {"FIC1.PV": "FIC1.PV [m3/h] Quality"}
    assert dict(w.units) == {"FIC1.PV": "m3/h"}
    lg = detect_layout("f", ["TagName", "TimeStamp", "Value", "Quality", "Units"])
    assert (lg.kind, lg.tag, lg.time, lg.value, lg.quality, lg.unit) == (
        "long",
        "TagName",
        "TimeStamp",
        "Value",
        "Quality",
        "Units",
    )
    assert detect_layout("f", ["time_ms", "u", "y"]).time_unit == "ms"
    assert detect_layout("f", ["Zeit [s]", "u", "y"]).time_unit == "s"
    with pytest.raises(
        ReaderError, match=r"f: no column 'x' for the tag column \(--tag-column, tag_column=\)"
    ):
        detect_layout("f", ["a", "b"], tag_column="x")


def test_numeric_values_from_text():
    vals, keep, reasons = numeric_values(
        pa.array(
            [
                " 1,5",
                "2.5e3",
                "Bad Input",
                "bad input",
                "I/O Timeout",
                "NaN",
                "-inf",
                "",
                None,
                "xyz",
            ]
        ),
        empty_is_bad=True,
    )
    assert keep.tolist() == [True, True] + [False] * 8
    assert vals[:2].tolist() == [1.5, 2500.0]
    assert reasons == {
        "Bad Input": 2,
        "I/O Timeout": 1,
        "NaN": 1,
        "inf": 1,
        "empty": 2,
        "non-numeric": 1,
    }


@pytest.mark.parametrize(
    ("values", "good", "convention"),
    [
        ([192, 0, 216, 64, 193], [True, False, True, False, True], "OPC DA"),
        ([0, 2147483648, 1073741824, 0x00A80000], [True, False, False, True], "OPC UA"),
        ([0, 1, 0], [True, False, True], "0 = good"),
        (
            ["Good", "Bad", "GOOD", "Uncertain", "Questionable", "", "Substituted", "192", "0"],
            [True, False, True, False, False, True, True, True, False],
            "text",
        ),
        (["192", "0", "216"], [True, False, True], "OPC DA"),
        ([True, False], [True, False], "bool"),
    ],
)
def test_quality_conventions(values, good, convention):
    g, conv = quality_good(pa.array(values))
    assert g.tolist() == good
    assert convention in conv


@pytest.mark.parametrize(
    "fmt",
    [
        "%d-%b-%Y %H:%M:%S",
        "%d.%m.%Y %H:%M:%S",
        "%Y/%m/%d %H:%M:%S",
        "%m/%d/%Y %I:%M:%S %p",
        "%d-%b-%y %H:%M:%S",
        "%d/%m/%Y %H:%M:%S",
    ],
)
def test_fixed_width_columns_take_the_byte_path_and_parse_exactly(fmt):
    import pyarrow.compute as pc

    # 1500 samples every 173.25 s across the end of February of a leap year
    start_ms = ns_of(dt.datetime(2028, 2, 27, 21, 0)) // 10**6
    ms = start_ms + np.arange(1500, dtype=np.int64) * 173_250
    strings = pc.strftime(pa.array(ms, pa.timestamp("ms")), format=fmt)
    style = next(rx for name, rx in TIME_STYLES if re.match(rx, strings[0].as_py()))
    assert _FixedFields.build(strings, style) is not None
    times = parse_times(strings, path="f", name="t")
    assert times.valid.all()
    assert times.ns is not None and times.ns.tolist() == (ms * 10**6).tolist()
    # one junk value of the same width: the regex path, the junk row alone is invalid
    junk = strings.to_pylist()
    junk[700] = "x" * len(junk[700])
    with_junk = pa.array(junk)
    assert _FixedFields.build(with_junk, style) is None
    times = parse_times(with_junk, path="f", name="t")
    assert np.flatnonzero(~times.valid).tolist() == [700]
    assert times.ns is not None
    assert times.ns[times.valid].tolist() == np.delete(ms * 10**6, 700).tolist()


def test_group_rows_gives_slices_for_runs_and_indices_for_interleaved_tags():
    names, groups = group_rows(pa.chunked_array([["b", "b"], ["a", "a", "c"]]))
    assert names == ["b", "a", "c"]
    assert groups == [slice(0, 2), slice(2, 4), slice(4, 5)]
    names, groups = group_rows(pa.array(["x", "y", "x", None, "y"]).dictionary_encode())
    assert names == ["x", "y"]
    assert [g.tolist() for g in groups] == [[0, 2], [1, 4]]
