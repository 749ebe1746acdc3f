"""Write recordings as historian-style CSV/Parquet exports (used by ``relayid simulate``, the
sample-log script, the tests and the benchmarks).

Every writer takes ``series``: a mapping of signal name to ``(t [s], values)``; signals may have
different timestamps.  ``epoch`` (tz-aware) makes absolute timestamps; without it times are
written as plain seconds.  Files are written atomically (temporary file, then rename).

Keyword options (all writers):

``layout``
    ``"wide"`` (a time column, one column per signal; signals on different timestamps are put
    on the union of their times with empty cells) or ``"long"`` (rows of tag, time, value and
    optionally quality).
``time_style``
    ``"arrow"`` (default with an epoch: Parquet ``timestamp[ns, UTC]``, CSV pyarrow's
    ``2026-03-05 08:00:00.000000000Z``), ``"iso"`` (``2026-03-05T08:00:00.000Z``),
    ``"iso-offset"`` (local time with its offset, ``2026-03-05T09:00:00.000+0100``),
    ``"local"`` (naive local ISO ``2026-03-05 09:00:00.000``), ``"historian"`` (naive local
    ``05-Mar-2026 09:00:00.000``), ``"us"`` (naive local ``3/5/2026 9:00:00 AM``),
    ``"epoch-s"``, ``"epoch-ms"``, ``"epoch-ns"``, ``"seconds"`` (default without an epoch), or
    ``"none"`` (no time column: a file for ``--sample-time``).  Local styles use ``timezone``
    (an IANA name; UTC when None).  Parquet also takes ``"naive"``: ``timestamp[ns]`` holding
    local wall-clock times.
``quality``
    None, ``"text"`` (``Good``/``Bad``) or ``"opc"`` (192 / 0): a quality column per signal
    (wide: ``"<name> Quality"``) or one ``quality`` column (long).
``bad``
    ``{name: {sample index: what}}`` -- inject bad samples: ``what`` is a text written instead
    of the value (a PI digital state such as ``"Bad Input"``), ``"nan"``, ``"inf"``,
    ``"-inf"``, ``"empty"`` (empty cell), or ``"quality"`` (value kept, quality flagged bad;
    needs ``quality``).
``sort``, ``names``
    Long exports: rows grouped by ``"tag"`` (default) or interleaved by ``"time"``; the column
    names (tag, time, value, quality), default ``("tag", "timestamp", "value", "quality")``.

CSV only: ``delimiter``, ``decimal`` (``","`` for a decimal comma), ``junk_before`` /
``junk_after`` lines, ``header``, ``line_end``.  Parquet only: ``row_group_size`` (rows; with
``sort="tag"`` small row groups let a reader skip other tags), ``tag_dictionary``,
``compression``.
"""

from __future__ import annotations

import datetime as _dt
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .._fs import atomic_write

__all__ = ["Series", "write_csv", "write_parquet", "BAD_QUALITY"]

Series = Mapping[str, tuple[np.ndarray, np.ndarray]]
Bad = Mapping[str, Mapping[int, str]]

#: ``bad`` entry meaning: keep the value, flag its quality bad.
BAD_QUALITY = "quality"
_SPECIAL = {"nan": float("nan"), "inf": float("inf"), "-inf": float("-inf")}
_LONG_NAMES = ("tag", "timestamp", "value", "quality")


def _epoch_ns(epoch: _dt.datetime) -> int:
    if epoch.tzinfo is None:
        raise ValueError("epoch must be timezone-aware")
    since = epoch - _dt.datetime(1970, 1, 1, tzinfo=_dt.timezone.utc)
    return (since // _dt.timedelta(microseconds=1)) * 1000


def _time_array(
    t: np.ndarray, epoch: _dt.datetime | None, style: str, timezone: str | None, fmt: str
) -> Any:
    """The time column for samples at ``t`` [s] in ``style``; None for ``"none"``."""
    import pyarrow as pa
    import pyarrow.compute as pc

    t = np.asarray(t, dtype=np.float64)
    if style == "none":
        return None
    if style == "seconds":
        return pa.array(t)
    if epoch is None:
        raise ValueError(f"time_style {style!r} needs an epoch")
    ns = _epoch_ns(epoch) + np.round(t * 1e9).astype(np.int64)
    if style == "epoch-ns":
        return pa.array(ns)
    if style == "epoch-ms":
        return pa.array(np.round(ns / 1e6).astype(np.int64))
    if style == "epoch-s":
        return pa.array(ns / 1e9)
    utc = pa.array(ns, type=pa.timestamp("ns", tz="UTC"))
    if style == "arrow":
        return utc
    zone = timezone or "UTC"
    # the text styles keep milliseconds, as historians do: rounded to the nearest one
    utc_ms = pa.array(np.floor_divide(ns + 500_000, 1_000_000), type=pa.timestamp("ms", tz="UTC"))
    utc = pc.cast(utc_ms, pa.timestamp("ns", tz="UTC"))
    local = pc.cast(utc_ms, pa.timestamp("ms", tz=zone))
    if style == "naive":
        if fmt != "parquet":
            raise ValueError("time_style 'naive' is for Parquet; use 'local' for CSV")
        return pc.cast(pc.local_timestamp(local), pa.timestamp("ns"))
    if style == "iso":
        return pc.strftime(pc.cast(utc, pa.timestamp("ms", tz="UTC")), format="%Y-%m-%dT%H:%M:%SZ")
    if style == "iso-offset":
        return pc.strftime(local, format="%Y-%m-%dT%H:%M:%S%z")
    if style == "local":
        return pc.strftime(local, format="%Y-%m-%d %H:%M:%S")
    if style == "historian":
        return pc.strftime(local, format="%d-%b-%Y %H:%M:%S")
    if style == "us":
        naive = pc.local_timestamp(local)
        secs = pc.strftime(naive, format="%M:%S %p")
        mon = pc.cast(pc.month(naive), pa.string())
        day = pc.cast(pc.day(naive), pa.string())
        year = pc.cast(pc.year(naive), pa.string())
        h12 = pc.cast(_hour12(pc.hour(naive)), pa.string())
        return pc.binary_join_element_wise(mon, "/", day, "/", year, " ", h12, ":", secs, "")
    raise ValueError(f"unknown time_style {style!r}")


def _hour12(hour: Any) -> Any:
    import pyarrow as pa

    h = np.asarray(hour.to_numpy(zero_copy_only=False), dtype=np.int64)
    return pa.array((h + 11) % 12 + 1)


def _values(name: str, v: np.ndarray, bad: Mapping[int, str], fmt: str, decimal: str) -> Any:
    """The value column of one signal with the injected bad samples."""
    import pyarrow as pa
    import pyarrow.compute as pc

    v = np.array(v, dtype=np.float64, copy=True)
    texts: dict[int, str | None] = {}
    for i, what in bad.items():
        if not 0 <= i < v.size:
            raise ValueError(f"bad sample {i} of {name!r} is out of range (0..{v.size - 1})")
        key = what.lower()
        if what == BAD_QUALITY:
            continue
        if key in _SPECIAL:
            v[i] = _SPECIAL[key]
        elif key == "empty":
            texts[i] = None
        else:
            texts[i] = what
    if not texts and (decimal == "." or fmt == "parquet"):
        return pa.array(v)
    if fmt == "parquet" and all(t is None for t in texts.values()):
        mask = np.zeros(v.size, dtype=bool)
        mask[list(texts)] = True
        return pa.array(v, mask=mask)
    s = pc.cast(pa.array(v), pa.string())
    if decimal != ".":
        s = pc.replace_substring(s, ".", decimal)
    out = s.to_pylist()
    for i, text in texts.items():
        out[i] = text
    return pa.array(out, type=pa.string())


def _quality(n: int, bad: Mapping[int, str], quality: str) -> Any:
    import pyarrow as pa

    good = np.ones(n, dtype=bool)
    for i, what in bad.items():
        if what == BAD_QUALITY:
            good[i] = False
    if quality == "text":
        return pa.array(np.where(good, "Good", "Bad"))
    if quality == "opc":
        return pa.array(np.where(good, 192, 0).astype(np.int64))
    raise ValueError(f"unknown quality {quality!r}; use 'text' or 'opc'")


def _check_bad(series: Series, bad: Bad | None, quality: str | None) -> Bad:
    bad = bad or {}
    for name, b in bad.items():
        if name not in series:
            raise ValueError(f"bad samples for unknown signal {name!r}")
        if quality is None and any(w == BAD_QUALITY for w in b.values()):
            raise ValueError("bad 'quality' samples need quality='text' or 'opc'")
    return bad


def _table(
    series: Series,
    epoch: _dt.datetime | None,
    *,
    fmt: str,
    layout: str,
    time_style: str | None,
    timezone: str | None,
    quality: str | None,
    bad: Bad | None,
    decimal: str,
    sort: str,
    names: Sequence[str],
    tag_dictionary: bool,
) -> Any:
    import pyarrow as pa

    style = time_style or ("seconds" if epoch is None else "arrow")
    bad = _check_bad(series, bad, quality)
    if layout == "wide":
        times = [np.asarray(t, float) for t, _ in series.values()]
        same = all(t.shape == times[0].shape and np.array_equal(t, times[0]) for t in times)
        union = times[0] if same else np.unique(np.concatenate(times))
        cols: dict[str, Any] = {}
        tarr = _time_array(union, epoch, style, timezone, fmt)
        if tarr is not None:
            tname = "time_s" if style == "seconds" else "timestamp"
            cols[tname] = tarr
        elif not same:
            raise ValueError("time_style 'none' needs all signals on the same timestamps")
        for name, (t, v) in series.items():
            b = bad.get(name, {})
            varr = _values(name, np.asarray(v, float), b, fmt, decimal)
            qarr = _quality(len(varr), b, quality) if quality else None
            if not same:
                pos = np.searchsorted(union, np.asarray(t, float))
                varr = _scatter(varr, pos, union.size)
                qarr = _scatter(qarr, pos, union.size) if qarr is not None else None
            cols[name] = varr
            if qarr is not None:
                cols[f"{name} Quality"] = qarr
        return pa.table(cols)
    if layout != "long":
        raise ValueError(f"unknown layout {layout!r}; use 'wide' or 'long'")
    tag_n, time_n, value_n, qual_n = (list(names) + list(_LONG_NAMES)[len(names) :])[:4]
    parts: list[dict[str, Any]] = []
    for name, (t, v) in series.items():
        t = np.asarray(t, float)
        b = bad.get(name, {})
        varr = _values(name, np.asarray(v, float), b, fmt, decimal)
        part = {
            "tag": pa.repeat(pa.scalar(name, pa.string()), t.size),
            "t": t,
            "time": _time_array(t, epoch, style, timezone, fmt),
            "value": varr,
        }
        if quality:
            part["quality"] = _quality(t.size, b, quality)
        parts.append(part)
    if any(p["time"] is None for p in parts):
        raise ValueError("a long export needs a time column (time_style 'none' is wide only)")
    vtype = pa.string() if any(pa.types.is_string(p["value"].type) for p in parts) else None
    cols = {
        tag_n: pa.concat_arrays([p["tag"] for p in parts]),
        time_n: pa.concat_arrays([p["time"] for p in parts]),
        value_n: pa.concat_arrays([p["value"].cast(vtype) if vtype else p["value"] for p in parts]),
    }
    if quality:
        cols[qual_n] = pa.concat_arrays([p["quality"] for p in parts])
    table = pa.table(cols)
    if sort == "time":
        t_all = np.concatenate([p["t"] for p in parts])
        table = table.take(pa.array(np.argsort(t_all, kind="stable")))
    elif sort != "tag":
        raise ValueError(f"unknown sort {sort!r}; use 'tag' or 'time'")
    if tag_dictionary and fmt == "parquet":
        table = table.set_column(0, tag_n, table.column(0).dictionary_encode())
    return table


def _scatter(arr: Any, pos: np.ndarray, n: int) -> Any:
    import pyarrow as pa

    idx = np.full(n, -1, dtype=np.int64)
    idx[pos] = np.arange(pos.size)
    return arr.take(pa.array(idx, mask=idx < 0))


def write_csv(
    path: str | os.PathLike[str],
    series: Series,
    epoch: _dt.datetime | None = None,
    *,
    layout: str = "wide",
    delimiter: str = ",",
    decimal: str = ".",
    time_style: str | None = None,
    timezone: str | None = None,
    quality: str | None = None,
    bad: Bad | None = None,
    junk_before: Sequence[str] = (),
    junk_after: Sequence[str] = (),
    sort: str = "tag",
    names: Sequence[str] = _LONG_NAMES,
    header: bool = True,
    line_end: str = "\n",
) -> None:
    """CSV export (wide: a ``time_s`` or ``timestamp`` column, then one column a signal).

    See the module docstring for the options.  ``junk_before``/``junk_after`` are lines
    written before the header and after the data (a historian's preamble and footer).
    """
    import pyarrow as pa
    import pyarrow.csv as pacsv

    if decimal not in (".", ","):
        raise ValueError("decimal must be '.' or ','")
    if decimal == delimiter:
        raise ValueError("the decimal mark and the delimiter must differ")
    table = _table(
        series,
        epoch,
        fmt="csv",
        layout=layout,
        time_style=time_style,
        timezone=timezone,
        quality=quality,
        bad=bad,
        decimal=decimal,
        sort=sort,
        names=names,
        tag_dictionary=False,
    )
    needs_quotes = any(
        pa.types.is_string(c.type)
        and c.null_count < len(c)
        and any(delimiter in (x or "") or '"' in (x or "") for x in c.to_pylist()[:1000])
        for c in table.columns
    )
    wo = pacsv.WriteOptions(
        include_header=header and needs_quotes,
        delimiter=delimiter,
        quoting_style="needed" if needs_quotes else "none",
    )
    head = delimiter.join(table.column_names) + line_end if header and not needs_quotes else ""

    def write(tmp: str) -> None:
        buf = pa.BufferOutputStream()
        pacsv.write_csv(table, buf, write_options=wo)
        body = buf.getvalue().to_pybytes()
        if line_end != "\n":
            body = body.replace(b"\n", line_end.encode())
        with open(tmp, "wb") as f:
            for ln in junk_before:
                f.write((ln + line_end).encode())
            f.write(head.encode())
            f.write(body)
            for ln in junk_after:
                f.write((ln + line_end).encode())

    atomic_write(path, write)


def write_parquet(
    path: str | os.PathLike[str],
    series: Series,
    epoch: _dt.datetime | None = None,
    *,
    layout: str = "wide",
    time_style: str | None = None,
    timezone: str | None = None,
    quality: str | None = None,
    bad: Bad | None = None,
    sort: str = "tag",
    names: Sequence[str] = _LONG_NAMES,
    row_group_size: int | None = None,
    tag_dictionary: bool = True,
    compression: str = "snappy",
) -> None:
    """Parquet export, same columns as :func:`write_csv` (times as ``timestamp[ns, UTC]``).

    ``row_group_size`` [rows]: smaller row groups of a long export sorted by tag let a reader
    skip the tags it does not need by the row-group statistics.
    """
    import pyarrow.parquet as pq

    table = _table(
        series,
        epoch,
        fmt="parquet",
        layout=layout,
        time_style=time_style,
        timezone=timezone,
        quality=quality,
        bad=bad,
        decimal=".",
        sort=sort,
        names=names,
        tag_dictionary=tag_dictionary,
    )
    atomic_write(
        path,
        lambda tmp: pq.write_table(
            table,
            tmp,
            row_group_size=row_group_size,
            compression=compression,
            write_page_checksum=True,  # page CRCs: a reader verifying them catches a flipped bit
        ),
    )


def write_log(
    path: str | os.PathLike[str], series: Series, epoch: _dt.datetime | None = None
) -> None:
    """Write ``series`` as :func:`write_csv` or :func:`write_parquet`, by the suffix of
    ``path`` (``.csv``, ``.parquet``; atomically, as they do).

    Raises
    ------
    ValueError
        Another suffix.
    """
    name = os.fspath(path).lower()
    if name.endswith(".parquet"):
        write_parquet(path, series, epoch)
    elif name.endswith(".csv"):
        write_csv(path, series, epoch)
    else:
        raise ValueError(f"{os.fspath(path)}: the output must end in .csv or .parquet")
