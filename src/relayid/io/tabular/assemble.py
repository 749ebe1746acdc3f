"""Raw signals of a historian export -> :class:`~relayid.records.Recording`.

:func:`layout_times` (a table's times, or row numbers times ``--sample-time``),
:func:`long_signals` (the wanted tags of a long export as :class:`RawSignal`),
:func:`assemble` (drop bad samples, convert times, sort, build the ``Recording``) and
:func:`summaries` (``SignalSummary`` rows for ``relayid signals``).
"""

from __future__ import annotations

import datetime as _dt
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import ReaderError
from ...records import Recording, Signal, SourceInfo, Warning_, handover
from .._base import BackgroundHash, SignalSummary
from .layout import Layout, group_rows
from .times import NS, Times, localize, parse_layout_times
from .values import numeric_values, quality_good

__all__ = [
    "RawSignal",
    "layout_times",
    "long_signals",
    "assemble",
    "summaries",
]


def wide_signals(
    path: str,
    table: Any,
    layout: Layout,
    chosen: Mapping[str, str],
    sample_time: float | None,
    warnings: list[Warning_],
) -> list[RawSignal]:
    """The chosen signals (role -> name) of a wide table, on the table's one time base."""
    times = layout_times(path, table, layout, sample_time, warnings)
    raws = []
    for role, name in chosen.items():
        q = layout.quality_of.get(name)
        raws.append(
            RawSignal(
                role,
                name,
                times,
                table.column(layout.signals[name]),
                table.column(q) if q else None,
                layout.units.get(name),
            )
        )
    return raws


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
    grouped: tuple[list[str], list[Any]] | None = None,
) -> list[RawSignal]:
    """The chosen tags of a long export (rows of tag, time, value[, quality][, unit]) as raw
    signals, each on its own rows' times; the times are parsed once for all tags.
    ``grouped``: :func:`~.layout.group_rows` of the table's tag column, when the caller has
    it."""
    import pyarrow as pa

    times_all = layout_times(path, table, layout, sample_time, warnings) if layout.time else None
    names, groups = grouped if grouped is not None else group_rows(table.column(layout.tag))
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


def null_tag_warning(path: str, n: int, tag: str) -> list[Warning_]:
    """A ``null-tags`` warning for ``n`` rows of a long export without a tag (left out)."""
    if not n:
        return []
    return [
        Warning_(
            "null-tags",
            f"{path}: {n} row(s) with no tag (null in column {tag!r}) were left out",
        )
    ]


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
    naive = any(r.times.kind == "naive" for r in raws)
    tz_used = (timezone or "UTC (assumed)") if naive else None
    prepared: list[_Prepared] = []
    localized: dict[int, np.ndarray] = {}
    bad_q: dict[str, str] = {}
    for r in raws:
        warnings.extend(r.times.notes)
        times, values, quality = _drop_unreadable_times(path, r, warnings)
        vals, sel = _good_values(path, r, len(r.times.valid), values, quality, bad_q, warnings)
        tt = _selected_times(path, r.name, times, sel, timezone, localized, warnings)
        if tt.size == 0:
            raise ReaderError(f"{path}: {r.role} {r.name!r} has no valid sample")
        prepared.append((r, tt, vals[sel]))
    if naive and not timezone:
        warnings.append(
            Warning_(
                "timezone-assumed-utc",
                f"{path}: the times have no UTC offset; read as UTC "
                "(give --timezone for local times)",
            )
        )
    if bad_q:
        details["quality_convention"] = dict(bad_q)
    absolute = "relative" not in kinds
    epoch, epoch_ns = _epoch(prepared) if absolute else (None, 0)
    signals = _signals(path, prepared, absolute, epoch_ns, tz_used, warnings)
    if tz_used:
        details["timezone"] = tz_used
    details["time_style"] = raws[0].times.style if raws else None
    digest, pending = _digest(sha256, defer)
    src = SourceInfo(
        path, fmt, digest, {r.role: r.name for r in raws}, details, pending_sha256=pending
    )
    zones = {r.times.zone for r in raws}
    zone = timezone if naive else (zones.pop() if len(zones) == 1 else None)
    return Recording(signals, src, epoch, tuple(dict.fromkeys(warnings)), zone=zone)


# a signal after its bad samples are dropped: the raw signal, its times (ns or s), its values
_Prepared = tuple[RawSignal, np.ndarray, np.ndarray]


def _drop_unreadable_times(
    path: str, r: RawSignal, warnings: list[Warning_]
) -> tuple[Times, Any, Any]:
    """The signal's times, values and quality without the rows whose time cannot be read
    (reported once, as bad times)."""
    times, values, quality = r.times, r.values, r.quality
    if times.valid.all():
        return times, values, quality
    n_rows = len(times.valid)
    ex = ", ".join(repr(e) for e in times.bad_examples[:2])
    warnings.append(
        Warning_(
            "bad-timestamps-dropped",
            f"{path}: {r.role} {r.name!r}: dropped {int((~times.valid).sum())} of {n_rows} "
            f"samples whose time cannot be read" + (f" (e.g. {ex})" if ex else ""),
        )
    )
    ok = np.flatnonzero(times.valid)
    return times.take(ok), values.take(ok), None if quality is None else quality.take(ok)


def _good_values(
    path: str,
    r: RawSignal,
    n_rows: int,
    values: Any,
    quality: Any,
    bad_q: dict[str, str],
    warnings: list[Warning_],
) -> tuple[Any, Any]:
    """The values (numpy, or a lazy pyarrow column when all are kept) and the selection of the
    good ones (``slice(None)`` or indices); the dropped ones are counted by reason in a warning
    and the quality convention used goes into ``bad_q``."""
    where = f"{path}: {r.role} {r.name!r}"
    vals, keep, reasons = numeric_values(
        values, empty_is_bad=r.empty_is_bad, lazy=True, where=where
    )
    if quality is not None:
        good, conv = quality_good(quality, f"{where}: its quality column")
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
    return vals, sel


def _selected_times(
    path: str,
    name: str,
    times: Times,
    sel: Any,
    timezone: str | None,
    localized: dict[int, np.ndarray],
    warnings: list[Warning_],
) -> np.ndarray:
    """The selected times: seconds (relative), or UTC nanoseconds (naive times localized in
    ``timezone`` if given, a time column shared by several signals once, in ``localized``)."""
    if times.kind == "relative":
        assert times.seconds is not None
        seconds: np.ndarray = times.seconds[sel]
        return seconds
    assert times.ns is not None
    tt: np.ndarray = times.ns[sel]
    if times.kind != "naive" or not timezone:
        return tt
    full = isinstance(sel, slice)
    if full and id(times) in localized:  # a shared time column, once
        return localized[id(times)]
    tt, notes = localize(tt, timezone, path=path, name=name)
    warnings.extend(notes)
    if full:
        localized[id(times)] = tt
    return tt


def _epoch(prepared: Sequence[_Prepared]) -> tuple[_dt.datetime, int]:
    """The recording's epoch: the whole second at or before the first sample (UTC ns) that
    belongs to the recording (a row stamped in 1716 among 2026 stamps, dropped later as
    implausible, must not move it)."""
    arrays: dict[int, np.ndarray] = {}
    for r, tt, _ in prepared:
        k = id(r.times) if tt.size == len(r.times.valid) else id(tt)
        arrays.setdefault(k, tt)
    first = first_plausible(list(arrays.values()))
    epoch_ns = (first // NS) * NS
    return _dt.datetime.fromtimestamp(epoch_ns // NS, tz=_dt.timezone.utc), epoch_ns


def first_plausible(arrays: Sequence[np.ndarray]) -> int:
    """The first time [UTC ns] of ``arrays`` that is not stray (:func:`relayid.screen.stray_masks`,
    the rule by which the screen drops samples stamped far outside the recording)."""
    from ..._numerics.stray import stray_masks

    arrs = [a for a in arrays if a.size]
    if all(a.size < 2 or bool(np.all(a[1:] >= a[:-1])) for a in arrs):
        return _first_plausible_sorted(arrs)
    ref = min(int(a.min()) for a in arrs)
    secs = [(a.astype(np.float64) - float(ref)) / NS for a in arrs]
    masks = stray_masks(secs)
    firsts = [int(a[m].min()) for a, m in zip(arrs, masks, strict=True) if m.any()]
    return min(firsts) if firsts else ref


class _Seconds:
    """Sorted UTC ns as seconds since ``ref`` where sliced or indexed (as
    :func:`first_plausible` converts them: float64, less ``ref``, over 1e9)."""

    def __init__(self, a: np.ndarray, ref: int) -> None:
        self.a, self.ref = a, float(ref)

    def __getitem__(self, k: Any) -> Any:
        return (np.asarray(self.a[k]).astype(np.float64) - self.ref) / NS


def _first_plausible_sorted(arrs: list[np.ndarray]) -> int:
    """:func:`first_plausible` of sorted arrays: the stray limits from their ends, then a
    bisection for each array's first sample inside them (the general rule converted every
    stamp to seconds and masked them: 0.2 s of a month's read at 1 s)."""
    from ..._numerics.stray import stray_limits_sorted

    ref = min(int(a[0]) for a in arrs)
    secs = [_Seconds(a, ref) for a in arrs]
    lim = stray_limits_sorted(secs, sum(a.size for a in arrs))  # type: ignore[arg-type]
    if lim is None:
        return ref
    firsts = []
    for a, s in zip(arrs, secs, strict=True):
        lo, hi = 0, a.size  # the first sample at or above the lower limit
        while lo < hi:
            mid = (lo + hi) // 2
            if s[mid] >= lim[0]:
                hi = mid
            else:
                lo = mid + 1
        if lo < a.size and s[lo] <= lim[1]:
            firsts.append(int(a[lo]))
    return min(firsts) if firsts else ref


def seconds_since(tt: np.ndarray, epoch_ns: int) -> np.ndarray:
    """``(tt - epoch_ns) / 1e9`` [s] as float64, without the int64 overflow of a stamp more than
    292 years from the epoch (those, strays, are split into whole seconds and the rest)."""
    # the int64 difference cast into the float64 result as numpy's ufunc buffers go: one array
    # of fresh pages, not two (``np.subtract(...).astype(...)``; the same values)
    ts: np.ndarray = np.empty(tt.shape, np.float64)
    np.subtract(tt, epoch_ns, out=ts, dtype=np.int64, casting="unsafe")
    np.divide(ts, NS, out=ts)
    lim = 1 << 62
    lo, hi = max(epoch_ns - lim, -(1 << 63)), min(epoch_ns + lim, (1 << 63) - 1)
    if tt.size == 0 or (int(tt.min()) >= lo and int(tt.max()) <= hi):
        return ts  # (two reductions, no masks: the usual case)
    far = (tt < lo) | (tt > hi)
    if far.any():
        f = tt[far]
        whole = (f // NS - epoch_ns // NS).astype(np.float64)
        ts[far] = whole + (f % NS - epoch_ns % NS).astype(np.float64) / NS
    return ts


def _signals(
    path: str,
    prepared: Sequence[_Prepared],
    absolute: bool,
    epoch_ns: int,
    tz_used: str | None,
    warnings: list[Warning_],
) -> dict[str, Signal]:
    """The signals, by role, their times in seconds since the epoch, sorted by time."""
    signals: dict[str, Signal] = {}
    # signals on the same time column and without dropped samples share one converted array
    converted: dict[int, tuple[np.ndarray, np.ndarray, bool]] = {}
    for r, tt, vv in prepared:
        key = id(r.times) if tt.size == len(r.times.valid) else None
        if key is not None and key not in converted:
            _share_equal_times(converted, key, tt)
        if key is not None and key in converted:
            _, ts, back = converted[key]
        else:
            if absolute:
                ts = seconds_since(tt, epoch_ns)
            else:
                ts = np.asarray(tt, np.float64)
            back = _goes_back(ts)
            if key is not None:
                converted[key] = (tt, ts, back)
        if back:
            ts, vv = _sort_by_time(path, r, ts, vv, ts[1:] < ts[:-1], tz_used, warnings)
        signals[r.role] = Signal(
            handover(ts), handover(vv), r.name, r.unit, "step" if r.role == "u" else "linear"
        )
    return signals


def _goes_back(ts: np.ndarray, block: int = 1 << 16) -> bool:
    """``(ts[1:] < ts[:-1]).any()``, block by block (no mask of the whole array: 2.6 MB of
    fresh pages for a month at 1 s)."""
    for a in range(0, ts.size - 1, block):
        b = min(a + block, ts.size - 1)
        if (ts[a + 1 : b + 1] < ts[a:b]).any():
            return True
    return False


def _share_equal_times(
    converted: dict[int, tuple[np.ndarray, np.ndarray, bool]], key: int, tt: np.ndarray
) -> None:
    """The tags of a long export logged together (one scan) have equal times: one array for
    them, so that later stages see one time base."""
    same = [k for k, (raw, _, _) in converted.items() if raw.size == tt.size]
    for k in same:
        if np.array_equal(converted[k][0], tt):
            converted[key] = converted[k]
            break


def _sort_by_time(
    path: str,
    r: RawSignal,
    ts: np.ndarray,
    vv: np.ndarray,
    back: np.ndarray,
    tz_used: str | None,
    warnings: list[Warning_],
) -> tuple[np.ndarray, np.ndarray]:
    """Times and values sorted by time (stable), with a warning of how often the times go
    back."""
    n_back = int(back.sum())
    order = np.argsort(ts, kind="stable")
    hint = (
        "; local times across a DST change? give --timezone" if tz_used == "UTC (assumed)" else ""
    )
    warnings.append(
        Warning_(
            "times-sorted",
            f"{path}: {r.role} {r.name!r}: the times go back {n_back} times; "
            "samples sorted "
            f"by time{hint}",
        )
    )
    return ts[order], np.asarray(vv, dtype=np.float64)[order]


def _digest(sha256: str | BackgroundHash, defer: bool) -> tuple[str | None, BackgroundHash | None]:
    """The file's SHA-256 now, or (``defer``) ``None`` and the hash left running."""
    if not isinstance(sha256, BackgroundHash):
        return sha256, None
    if defer:
        return None, sha256
    return sha256.result(), None


def summaries(
    items: Iterable[tuple[str, str, Times, np.ndarray]], *, timezone: str | None, path: str
) -> list[SignalSummary]:
    """``SignalSummary`` of each ``(name, type, times, good)`` (``good``:
    :func:`.values.good_samples` of the signal's rows)."""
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
    firsts = [tt for _, _, tt, _ in rows if tt.size]
    epoch_ns = (first_plausible(firsts) // NS) * NS if absolute and firsts else 0
    out = []
    for name, typ, tt, kind in rows:
        if kind == "relative":
            ts = tt.astype(np.float64)
        else:
            ts = seconds_since(tt, epoch_ns)
        first_time = None
        if kind != "relative" and tt.size:
            first_time = (
                _dt.datetime.fromtimestamp(int(tt[0]) // NS, tz=_dt.timezone.utc)
                + _dt.timedelta(microseconds=(int(tt[0]) % NS) // 1000)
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
