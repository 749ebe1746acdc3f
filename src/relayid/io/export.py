"""Write recordings as historian-style CSV/Parquet exports (used by ``relayid simulate``, the
sample-log script and the tests).

Every writer takes ``series``: a mapping of signal name to ``(t [s], values)``; signals may have
different timestamps.  ``epoch`` (tz-aware) makes absolute timestamps; without it times are
written as plain seconds.  Files are written atomically (temporary file, then rename).
"""

from __future__ import annotations

import datetime as _dt
import os
import tempfile
from collections.abc import Callable, Mapping

import numpy as np

__all__ = ["Series", "atomic_path", "write_csv", "write_parquet"]

Series = Mapping[str, tuple[np.ndarray, np.ndarray]]


def atomic_path(path: str | os.PathLike[str], write: Callable[[str], None]) -> None:
    """Call ``write(tmp)`` with a temporary path beside ``path``, then rename it over ``path``."""
    p = os.fspath(path)
    d = os.path.dirname(os.path.abspath(p))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=os.path.basename(p), dir=d)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _wide_columns(series: Series, epoch: _dt.datetime | None):  # type: ignore[no-untyped-def]
    import pyarrow as pa

    times = [np.asarray(t, float) for t, _ in series.values()]
    t0 = times[0]
    if not all(t.shape == t0.shape and np.array_equal(t, t0) for t in times):
        raise ValueError("a wide export needs all signals on the same timestamps")
    cols: dict[str, pa.Array] = {}
    if epoch is None:
        cols["time_s"] = pa.array(t0)
    else:
        ns = int(epoch.timestamp()) * 10**9 + np.round(t0 * 1e9).astype(np.int64)
        cols["timestamp"] = pa.array(ns, type=pa.timestamp("ns", tz="UTC"))
    for name, (_t, v) in series.items():
        cols[name] = pa.array(np.asarray(v, float))
    return pa.table(cols)


def write_csv(path: str | os.PathLike[str], series: Series, epoch: _dt.datetime | None = None) -> None:
    """Wide CSV: a time column (``time_s`` or ISO 8601 ``timestamp``), then one column a signal."""
    import pyarrow.csv as pacsv

    table = _wide_columns(series, epoch)
    atomic_path(path, lambda tmp: pacsv.write_csv(table, tmp))


def write_parquet(
    path: str | os.PathLike[str], series: Series, epoch: _dt.datetime | None = None
) -> None:
    """Wide Parquet, same columns as :func:`write_csv`."""
    import pyarrow.parquet as pq

    table = _wide_columns(series, epoch)
    atomic_path(path, lambda tmp: pq.write_table(table, tmp))
