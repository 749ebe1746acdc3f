"""In-memory data -> :class:`~relayid.records.Recording`: pandas DataFrames (wide or long) and
numpy arrays, read by the same code as the CSV/Parquet readers.

A DataFrame is handed over as a pyarrow Table (``pa.Table.from_pandas``) and read like a
Parquet export (:mod:`relayid.io.tabular`): the same layout detection (wide: a time column and
one column per signal, ``"PV [degC]"`` giving the unit, ``"PV Quality"`` a quality column;
long: ``tag``, ``time``, ``value`` [, ``quality``] [, ``unit``]), the same time rules
(tz-aware times as they are; naive times are wall-clock times in ``timezone``, UTC assumed
and warned when none is given; numbers are seconds, or epoch seconds/ms/us/ns by magnitude;
text in the historian styles of the CSV reader), the same bad values, quality conventions
and warnings.  A ``DatetimeIndex`` or ``TimedeltaIndex`` is the time column unless ``time=``
names another; any other named index is offered as a column.

Arrays go through the same assembly (:func:`recording_from_arrays`).  There is no file: the
report's ``source.path`` is ``name`` (``"<DataFrame>"``, ``"<arrays>"``), ``source.format``
``"dataframe"`` or ``"arrays"``, and ``source.sha256`` the SHA-256 of the signals as read
(role, name, times and values as float64), so two reports of the same data carry the same one.

pandas and pyarrow are imported inside the functions.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from ..errors import ReaderError
from ..records import Recording
from ._base import ReadOptions
from .roles import resolve_roles

__all__ = ["recording_from_frame", "recording_from_arrays", "read_table", "signals_sha256"]

_ROLES = ("u", "y", "sp")


def signals_sha256(rec: Recording) -> str:
    """SHA-256 of a recording's signals: per role (sorted) its name, times and values
    (float64 bytes), and the epoch."""
    h = hashlib.sha256()
    for role in sorted(rec.signals):
        s = rec.signals[role]
        h.update(f"{role}\0{s.name}\0".encode())
        h.update(np.ascontiguousarray(s.t, np.float64).tobytes())
        h.update(np.ascontiguousarray(s.values, np.float64).tobytes())
    h.update((rec.epoch.isoformat() if rec.epoch is not None else "").encode())
    return h.hexdigest()


def read_table(
    table: Any,
    roles: Mapping[str, str | None],
    opts: ReadOptions,
    *,
    name: str,
    fmt: str,
    details: Mapping[str, Any] | None = None,
    layout: Any = None,
) -> Recording:
    """Read the ``u``/``y``/``sp`` signals of an in-memory pyarrow Table as the Parquet reader
    reads a file's (``layout``: a :class:`~relayid.io.tabular.layout.Layout` to use instead of
    detecting one from the column names).

    Raises
    ------
    ReaderError
        No time column and no ``sample_time``, a signal with no valid sample, a tag column
        that is not text.
    SignalNotFoundError
        A named signal is absent, or ``u``/``y`` cannot be picked.
    """
    from ..records import Warning_
    from .tabular.assemble import assemble, long_signals, wide_signals

    if table.num_rows == 0:
        raise ReaderError(f"{name}: no rows")
    if opts.timezone is not None:  # refused also when the times carry their own zone
        from .._zones import zone_of

        try:
            zone_of(opts.timezone)
        except ValueError as err:
            raise ReaderError(f"{name}: {err} (timezone=)") from None
    if layout is None:
        layout = _layout(name, table, opts)
    if layout.time is None and not opts.sample_time:
        raise ReaderError(
            f"{name}: no time column (time, timestamp, t, ...) and no DatetimeIndex; give "
            f"time='column', a DatetimeIndex, or sample_time=SECONDS (columns: "
            f"{', '.join(table.column_names)})"
        )
    warnings: list[Warning_] = []
    info: dict[str, Any] = {"layout": layout.kind, "time_column": layout.time}
    info.update(details or {})
    info["rows"] = table.num_rows
    raws: list[Any] = []
    if layout.kind == "wide":
        aliases = {col: n for n, col in layout.signals.items()}
        given = {r: (aliases.get(n, n) if n else None) for r, n in roles.items()}
        chosen, notes = resolve_roles(list(layout.signals), given, path=name)
        raws = wide_signals(name, table, layout, chosen, opts.sample_time, warnings)
    else:
        from .tabular.layout import group_rows

        found, _ = group_rows(table.column(layout.tag))
        chosen, notes = resolve_roles(found, roles, path=name)
        info.update(tag_column=layout.tag, value_column=layout.value, quality_column=layout.quality)
        raws = long_signals(name, table, layout, chosen, opts.sample_time, warnings)
    for r in raws:
        _check_type(name, r.name, r.values.type, "values")
        if r.quality is not None:
            _check_type(name, r.name, r.quality.type, "quality")
    warnings += [Warning_("signals-picked", f"{name}: {n}") for n in notes]
    # the digest is of the signals as read: set once they are (below)
    rec = assemble(
        name, fmt, raws, timezone=opts.timezone, details=info, warnings=warnings, sha256=""
    )
    # the zone asked for is the zone shown (relayid.io.read does the same for files)
    zone = opts.timezone if opts.timezone is not None else rec.zone
    return replace(rec, source=replace(rec.source, sha256=signals_sha256(rec)), zone=zone)


def _check_type(name: str, signal: str, typ: Any, what: str) -> None:
    """The values (or quality) of a signal are numbers, booleans or text (a frame may hold
    anything: a column of dicts arrives as a struct)."""
    import pyarrow as pa

    t = typ.value_type if pa.types.is_dictionary(typ) else typ
    if not (
        pa.types.is_integer(t)
        or pa.types.is_floating(t)
        or pa.types.is_boolean(t)
        or pa.types.is_decimal(t)
        or pa.types.is_string(t)
        or pa.types.is_large_string(t)
        or pa.types.is_null(t)
    ):
        raise ReaderError(f"{name}: the {what} of {signal!r} have type {typ}, not numbers")


def _layout(name: str, table: Any, opts: ReadOptions) -> Any:
    from .tabular.parquet import schema_layout

    return schema_layout(name, table.schema, opts)


def _options(options: ReadOptions | None, kwargs: Mapping[str, Any]) -> ReadOptions:
    from dataclasses import fields

    from ..errors import ConfigError

    known = {f.name for f in fields(ReadOptions)}
    bad = sorted(set(kwargs) - known)
    if bad:
        raise ConfigError(
            f"unknown read option(s) {', '.join(bad)}; the read options are: "
            + ", ".join(sorted(known))
        )
    return replace(options or ReadOptions(), **kwargs)


def recording_from_frame(
    df: Any,
    u: str | None = None,
    y: str | None = None,
    sp: str | None = None,
    time: str | None = None,
    *,
    options: ReadOptions | None = None,
    name: str = "<DataFrame>",
    **option_kwargs: Any,
) -> Recording:
    """The relay-test signals of a pandas DataFrame, read as a CSV/Parquet export is read.

    Parameters
    ----------
    df : pandas.DataFrame
        Wide (a time column or a ``DatetimeIndex``, one column per signal) or long (``tag``,
        ``time``, ``value`` [, ``quality``] columns); see the module docstring for the rules.
    u, y, sp : str or None
        The signals: column names (wide; ``"PV"`` for a column ``"PV [degC]"``) or tags
        (long).  ``u``/``y`` None: picked from the names when unambiguous.
    time : str or None
        The time column (or the index's name); None: the ``DatetimeIndex``/``TimedeltaIndex``,
        else detected from the column names (``time``, ``timestamp``, ``t`` ...).
    options, **option_kwargs
        :class:`~relayid.io.ReadOptions` or its fields as keywords (``timezone`` for naive
        times, ``sample_time`` for a frame without times, ``tag_column`` ...).
    name : str
        What the report calls the data (``source.path``) and what error messages start with.

    Raises
    ------
    ReaderError
        Not a DataFrame, no rows, no time, a column pyarrow cannot convert, a signal with no
        valid sample.
    SignalNotFoundError
        A named signal is not a column (wide) or tag (long).
    ConfigError
        An unknown option.
    """
    opts = _options(options, option_kwargs)
    # column names are read as text (a frame's may be numbers): so are the names asked for
    u, y, sp = (None if n is None else str(n) for n in (u, y, sp))
    table, index_time = _frame_table(df, name, time)
    if time is None and index_time is not None and opts.time_column is None:
        time = index_time
    if time is not None:
        if time not in table.column_names:
            raise ReaderError(
                f"{name}: no column or index {time!r} for time=; columns: "
                + ", ".join(table.column_names)
            )
        opts = replace(opts, time_column=time)
    details = {"source": "pandas.DataFrame", "index": type(df.index).__name__}
    return read_table(
        table, {"u": u, "y": y, "sp": sp}, opts, name=name, fmt="dataframe", details=details
    )


def _frame_table(df: Any, name: str, time: str | None) -> tuple[Any, str | None]:
    """``(pyarrow Table, the index's column name when the index is the time)``: the frame's
    columns (names as text), with its index as a column when it is a time index or named."""
    import pandas as pd

    if not isinstance(df, pd.DataFrame):
        raise ReaderError(f"{name}: expected a pandas DataFrame, got {type(df).__name__}")
    if isinstance(df.columns, pd.MultiIndex):
        raise ReaderError(
            f"{name}: the columns are a MultiIndex; flatten them to one name per column first"
        )
    if isinstance(df.index, pd.MultiIndex):
        raise ReaderError(f"{name}: the index is a MultiIndex; reset_index() it first")
    cols = [str(c) for c in df.columns]
    if len(set(cols)) != len(cols):
        dup = sorted({c for c in cols if cols.count(c) > 1})
        raise ReaderError(f"{name}: duplicate column name(s) {', '.join(dup)}")
    frame = df.set_axis(cols, axis=1)
    index_time = None
    idx = df.index
    is_time_index = isinstance(idx, (pd.DatetimeIndex, pd.TimedeltaIndex))
    named = idx.name is not None and not isinstance(idx, pd.RangeIndex)
    if is_time_index or named or (time is not None and time == idx.name):
        col = str(idx.name) if idx.name is not None else "time"
        if col in cols:
            if is_time_index and idx.name is None:
                col = "index"
            if col in cols:
                raise ReaderError(f"{name}: the index and a column are both named {col!r}")
        frame = frame.reset_index(names=col)
        if is_time_index:
            index_time = col
    return _to_arrow(frame, name), index_time


def _to_arrow(frame: Any, name: str) -> Any:
    """``pa.Table.from_pandas``; a column pyarrow cannot convert as a whole (numbers mixed with
    text, as historians put ``Bad Input`` among the values) becomes text, as in a CSV file."""
    import pandas as pd
    import pyarrow as pa

    try:
        return pa.Table.from_pandas(frame, preserve_index=False)
    except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError, ValueError):
        pass
    arrays = []
    for col in frame.columns:
        s = frame[col]
        try:
            arrays.append(pa.array(s, from_pandas=True))
            continue
        except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError, ValueError):
            if s.dtype != object:
                raise ReaderError(
                    f"{name}: column {col!r} (dtype {s.dtype}) cannot be read"
                ) from None
        text = [None if v is None or (not isinstance(v, str) and pd.isna(v)) else str(v) for v in s]
        arrays.append(pa.array(text, pa.string()))
    return pa.Table.from_arrays(arrays, names=list(frame.columns))


def recording_from_arrays(
    t: Any,
    u: Any,
    y: Any,
    sp: Any = None,
    *,
    names: Mapping[str, str] | None = None,
    units: Mapping[str, str] | None = None,
    options: ReadOptions | None = None,
    name: str = "<arrays>",
    **option_kwargs: Any,
) -> Recording:
    """A recording of sample times and the values of ``u``, ``y`` (and ``sp``) on them.

    Parameters
    ----------
    t : array of float [s], numpy ``datetime64``/``timedelta64``, or a pandas ``DatetimeIndex``
        Seconds are relative times (as a CSV column ``time [s]``: values of 1e8-1e10 are
        epoch seconds); ``datetime64`` is naive (UTC, or wall clock in ``timezone=``); a
        tz-aware ``DatetimeIndex`` is absolute.
    u, y, sp : 1-D arrays of numbers, as long as ``t``
        NaN and inf samples are dropped with a ``bad-values-dropped`` warning.
    names : ``{role: name}``, optional
        The signals' names in the report (default ``u``, ``y``, ``sp``).
    units : ``{role: unit}``, optional
    options, **option_kwargs
        :class:`~relayid.io.ReadOptions` or its fields (``timezone``).

    Raises
    ------
    ReaderError
        Arrays that are not 1-D, of different lengths, empty or not numeric; times that are
        neither numbers nor datetimes.
    """
    import pyarrow as pa

    from .tabular.layout import Layout

    opts = _options(options, option_kwargs)
    tcol = _time_arrow(t, name)
    n = len(tcol)
    label = {r: r for r in _ROLES}
    label.update(names or {})
    cols: dict[str, Any] = {"time [s]" if pa.types.is_floating(tcol.type) else "time": tcol}
    for role, v in (("u", u), ("y", y), ("sp", sp)):
        if v is None:
            continue
        cols[label[role]] = _values_arrow(v, n, name, role)
    if len(set(cols)) != len(cols):
        raise ReaderError(f"{name}: names= gives two signals the same name")
    time_col = next(iter(cols))
    layout = Layout(
        "wide",
        time_col,
        signals={label[r]: label[r] for r in _ROLES if label[r] in cols},
        time_unit="s" if time_col == "time [s]" else None,
    )
    table = pa.Table.from_arrays(list(cols.values()), names=list(cols))
    roles = {r: (label[r] if label[r] in cols else None) for r in _ROLES}
    rec = read_table(table, roles, opts, name=name, fmt="arrays", layout=layout)
    if units:
        sigs = {r: replace(s, unit=units.get(r, s.unit)) for r, s in rec.signals.items()}
        rec = replace(rec, signals=sigs)
    return rec


def _f64_arrow(a: np.ndarray) -> Any:
    """A float64 pyarrow array of a numpy one, from its buffer (``pa.array`` imports pandas)."""
    import pyarrow as pa

    a = np.ascontiguousarray(a, np.float64)
    return pa.Array.from_buffers(pa.float64(), a.size, [None, pa.py_buffer(a)])


def _time_arrow(t: Any, name: str) -> Any:
    import pyarrow as pa

    if type(t).__module__.split(".")[0] == "pandas":  # a DatetimeIndex, a Series of times
        try:
            arr = pa.array(t)
        except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError):
            arr = None
        if arr is not None and (pa.types.is_timestamp(arr.type) or pa.types.is_duration(arr.type)):
            return arr
    a = np.asarray(t)
    if a.ndim != 1 or a.size == 0:
        raise ReaderError(f"{name}: t must be a 1-D array of times, not of shape {a.shape}")
    if a.dtype.kind in "Mm":
        ns = np.ascontiguousarray(
            a.astype("datetime64[ns]" if a.dtype.kind == "M" else "timedelta64[ns]")
        )
        valid = ~np.isnat(ns)
        ints = np.where(valid, ns.view(np.int64), 0)
        mask = None if valid.all() else pa.py_buffer(np.packbits(valid, bitorder="little"))
        typ = pa.timestamp("ns") if a.dtype.kind == "M" else pa.duration("ns")
        return pa.Array.from_buffers(typ, a.size, [mask, pa.py_buffer(ints)])
    if a.dtype.kind == "O":  # Python datetimes (naive, or aware: absolute)
        try:
            arr = pa.array(list(a))
        except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError):
            arr = None
        if arr is not None and (pa.types.is_timestamp(arr.type) or pa.types.is_duration(arr.type)):
            return arr
    if a.dtype.kind not in "fiub":
        raise ReaderError(
            f"{name}: t must hold seconds (numbers) or datetime64 values, not {a.dtype}"
        )
    return _f64_arrow(a)


def _values_arrow(v: Any, n: int, name: str, role: str) -> Any:
    a = np.asarray(v)
    if a.ndim != 1:
        raise ReaderError(f"{name}: {role} must be a 1-D array, not of shape {a.shape}")
    if a.size != n:
        raise ReaderError(f"{name}: {role} has {a.size} values and t {n}; they must be as long")
    if a.dtype.kind == "c":
        raise ReaderError(f"{name}: {role} holds complex numbers; give their real part")
    if a.dtype.kind not in "fiub":
        try:
            a = a.astype(np.float64)
        except (TypeError, ValueError):
            raise ReaderError(
                f"{name}: {role} holds values that are not numbers ({a.dtype})"
            ) from None
    return _f64_arrow(a)
