"""Many recordings at once: ``relayid batch`` and ``relayid history``.

:func:`run_batch` finds the recordings under its inputs (files, folders searched recursively,
globs), pairs each with the loops of the config it belongs to, skips the pairs whose content,
config and relayid version are unchanged since the last run into the same output folder,
analyses the rest on an engine (a local process pool or a Dask cluster), and writes, under
``DIR``:

* ``reports/<loop>__<input-stem>.json`` -- one report per input x loop (atomically);
* ``summary.csv`` and ``summary.parquet`` -- one row per input x loop of this run (atomically);
* ``catalog.sqlite`` -- see :mod:`relayid.catalog`.

Workers only analyse: they return the report text and the summary fields, and the driver writes
every file and every catalog row (one writer).  A result is committed to the catalog only after
its report file is in place, so a batch killed at any point and rerun ends complete and
consistent.  One input failing never stops the others: it is a ``failed`` row with its one-line
error, and the exit status (:attr:`BatchResult.exit_code`) is 1.

The parts, one module each: :mod:`.plan` (what to do: discovery, pairing, names, what is
unchanged; pure), :mod:`.engines` (where: the local pool, Dask), :mod:`.run` (committing each
result, pruning, the run itself), :mod:`.summary` (the summary rows and files),
:mod:`.history` (a loop's tests over time), :mod:`.progress` (the bar and the log lines).
"""

from __future__ import annotations

from ..errors import BatchError, MissingExtraError
from .engines import ENGINES
from .history import format_history, history, history_trend
from .plan import RECORDING_SUFFIXES, Found, Task, discover
from .run import BatchResult, run_batch
from .summary import (
    SUMMARY_HEAD,
    SUMMARY_TAIL,
    summarize,
    summary_columns,
    summary_row,
    write_summary,
)

__all__ = [
    "BatchError",
    "BatchResult",
    "ENGINES",
    "Found",
    "MissingExtraError",
    "RECORDING_SUFFIXES",
    "SUMMARY_HEAD",
    "SUMMARY_TAIL",
    "Task",
    "discover",
    "format_history",
    "history",
    "history_trend",
    "run_batch",
    "summarize",
    "summary_columns",
    "summary_row",
    "write_summary",
]
