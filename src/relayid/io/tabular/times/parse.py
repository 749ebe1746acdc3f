"""The entry points: a time column of any Arrow type (:func:`parse_times`), and the times of a
table by its layout (:func:`parse_layout_times`: one column, or a date and a time joined)."""

from __future__ import annotations

from typing import Any

from ....errors import ReaderError
from ..layout import Layout
from ..values import as_string_array, is_string
from .columns import _duration_times, _number_column_times, _time_of_day_times, _timestamp_times
from .record import Times
from .strings import _string_times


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

    if pa.types.is_timestamp(arr.type):  # (its chunks converted into one array there)
        return _timestamp_times(arr)
    if isinstance(arr, pa.ChunkedArray):
        arr = arr.combine_chunks() if arr.num_chunks != 1 else arr.chunk(0)
    t = arr.type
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
