"""Times of typed columns: Arrow timestamps (UTC with a zone, else naive), durations, times of
day (continuing past midnight), and numbers (epoch seconds/ms/us/ns by magnitude, else relative
seconds in the column's unit)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ....records import Warning_
from ..values import arrow_numpy
from .record import NS, Times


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


def _timestamp_times(arr: Any) -> Times:
    """An Arrow timestamp column (an array or a chunked array): UTC if it has a time zone, else
    naive."""
    import pyarrow as pa
    import pyarrow.compute as pc

    t = arr.type
    fast = _timestamp_ns(arr)
    if fast is not None:
        valid, ns = fast
    else:
        if isinstance(arr, pa.ChunkedArray):
            arr = arr.combine_chunks() if arr.num_chunks != 1 else arr.chunk(0)
        valid = (
            np.ones(len(arr), dtype=bool)
            if arr.null_count == 0
            else np.asarray(arrow_numpy(arr.is_valid()), dtype=bool)
        )
        as_ns = arr if t.unit == "ns" else pc.cast(arr, pa.timestamp("ns", tz=t.tz))
        ints = as_ns.cast(pa.int64())
        if ints.null_count:
            ints = ints.fill_null(0)
        ns = np.asarray(arrow_numpy(ints), dtype=np.int64)
    return Times(
        "utc" if t.tz else "naive", valid, ns=ns, style=f"timestamp[{t.unit}]", zone=t.tz or None
    )


#: nanoseconds a unit of an Arrow timestamp
_UNIT_NS = {"s": NS, "ms": 1_000_000, "us": 1_000, "ns": 1}


def _timestamp_ns(arr: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """``(valid, ns)`` of a timestamp column in s, ms or us without nulls: its chunks' int64
    stamps scaled into one numpy array (one array of fresh pages, where the general way, the
    chunks combined and then cast to ns by pyarrow, writes two: 41 MB of a month at 1 s);
    None (the general way) for ns, nulls or a stamp past int64 nanoseconds (pyarrow's cast
    raises on it)."""
    import pyarrow as pa

    if arr.null_count or arr.type.unit == "ns":
        return None  # (ns: the general way is a view, or the chunks combined: no more)
    chunks = arr.chunks if isinstance(arr, pa.ChunkedArray) else [arr]
    scale = _UNIT_NS[arr.type.unit]
    views = [arrow_numpy(ch.cast(pa.int64())) for ch in chunks]
    lim = (2**63 - 1) // scale
    if any(v.size and (int(v.min()) < -lim or int(v.max()) > lim) for v in views):
        return None
    ns = np.empty(len(arr), np.int64)
    k = 0
    for v in views:
        np.multiply(v, scale, out=ns[k : k + v.size])
        k += v.size
    return np.ones(ns.size, dtype=bool), ns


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
