"""CSV historian exports (minimal wide-layout reader; the full reader replaces this)."""

from __future__ import annotations

import datetime as _dt
from collections.abc import Mapping

import numpy as np

from ..errors import ReaderError
from ..records import Recording, Signal, SourceInfo
from . import ReadOptions, SignalSummary, file_sha256
from .roles import resolve_roles

TIME_NAMES = ("t", "time", "timestamp", "time_s", "seconds")


def sniff(path: str) -> bool:
    try:
        with open(path, "rb") as f:
            head = f.read(4096)
        head.decode("utf-8")
        return b"\x00" not in head and (b"," in head or b";" in head or b"\t" in head)
    except (OSError, UnicodeDecodeError):
        return False


def _table(path: str):  # type: ignore[no-untyped-def]
    import pyarrow as pa
    import pyarrow.csv as pacsv

    try:
        return pacsv.read_csv(path)
    except (pa.ArrowInvalid, OSError) as err:
        raise ReaderError(f"{path}: not a readable CSV file ({str(err).splitlines()[0]})") from err


def _time(path: str, table, opts: ReadOptions):  # type: ignore[no-untyped-def]
    import pyarrow as pa
    import pyarrow.compute as pc

    names = [c.lower() for c in table.column_names]
    for cand in TIME_NAMES:
        if cand in names:
            col = table.column(names.index(cand))
            name = table.column_names[names.index(cand)]
            if pa.types.is_timestamp(col.type):
                col = pc.cast(col, pa.timestamp("ns", tz="UTC")) if col.type.tz is None else col
                ns = col.cast(pa.int64()).to_numpy(zero_copy_only=False)
                epoch = _dt.datetime.fromtimestamp(int(ns[0]) // 10**9, tz=_dt.timezone.utc)
                return name, (ns - (int(ns[0]) // 10**9) * 10**9) / 1e9, epoch
            return name, col.to_numpy(zero_copy_only=False).astype(float), None
    if opts.sample_time:
        return None, np.arange(table.num_rows) * float(opts.sample_time), None
    raise ReaderError(f"{path}: no time column (t, time, timestamp); give --sample-time")


def read(path: str, roles: Mapping[str, str | None], opts: ReadOptions) -> Recording:
    table = _table(path)
    tname, t, epoch = _time(path, table, opts)
    avail = [c for c in table.column_names if c != tname]
    chosen, notes = resolve_roles(avail, roles, path=path)
    signals = {}
    for role, name in chosen.items():
        v = table.column(name).to_numpy(zero_copy_only=False).astype(float)
        ok = np.isfinite(v) & np.isfinite(t)
        signals[role] = Signal(t[ok], v[ok], name, None, "step" if role == "u" else "linear")
    src = SourceInfo(path, "csv", file_sha256(path), dict(chosen))
    from ..records import Warning_

    return Recording(signals, src, epoch, tuple(Warning_("signals-picked", n) for n in notes))


def list_signals(path: str, opts: ReadOptions) -> list[SignalSummary]:
    table = _table(path)
    tname, t, _ = _time(path, table, opts)
    out = []
    for c in table.column_names:
        if c == tname:
            continue
        dt = float(np.median(np.diff(t))) if t.size > 1 else None
        out.append(SignalSummary(c, str(table.column(c).type), table.num_rows,
                                 float(t[0]) if t.size else None,
                                 float(t[-1]) if t.size else None, dt))
    return out
