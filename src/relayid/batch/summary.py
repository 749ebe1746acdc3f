"""The batch summary: one row per input x loop x test (``summary.csv`` and ``summary.parquet``,
written atomically).  The fields and rows of one report are the report layer's
(:mod:`relayid.report.rows`: :func:`summarize`, :func:`summary_columns`), re-exported here;
:func:`summary_row` gives them for a found input and its loop."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from .._fs import atomic_write
from ..config import LoopSpec
from ..report.rows import SUMMARY_HEAD as SUMMARY_HEAD
from ..report.rows import SUMMARY_TAIL as SUMMARY_TAIL
from ..report.rows import recorded_at as recorded_at
from ..report.rows import report_rows
from ..report.rows import summarize as summarize
from ..report.rows import summary_columns as summary_columns

if TYPE_CHECKING:  # (plan imports this module: Found is an annotation here)
    from .plan import Found

_INT_COLUMNS = frozenset({"tests", "tests_found", "test", "periods", "warnings"})
#: numbers even when every row has none (a typed column in summary.parquet)
_FLOAT_COLUMNS = frozenset({"Kp", "Ku", "wu", "Pu", "Ku_exact", "wu_exact"})
_FLOAT_COLUMNS |= {f"{k}_exact_ci95_{e}" for k in ("Ku", "wu") for e in ("low", "high")}


def summary_row(
    f: Found,
    s: LoopSpec,
    status: str,
    error: str | None,
    fields: Mapping[str, Any],
    report: str | None,
    sha: str | None,
) -> list[dict[str, Any]]:
    """The summary rows of one input x loop: one per relay test of the recording (columns
    ``test`` and ``test_start``), or one when it has none (a failure)
    (:func:`relayid.report.rows.report_rows` with the input's ``display`` and the loop's name)."""
    return report_rows(f.display, s.name, status, error, fields, report, sha)


# ---------------------------------------------------------------------------- summaries


#: a text cell starting with one of these is a formula to a spreadsheet (CSV injection)
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def csv_cell(v: Any) -> str:
    """A CSV cell: empty for None, ``repr`` of a float, a text that a spreadsheet would take as
    a formula prefixed with ``'``."""
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str) and v.startswith(_FORMULA_START):
        return "'" + v  # shown as text, not evaluated (summary.parquet keeps the value)
    return str(v)


def write_summary(rows: Sequence[Mapping[str, Any]], out: str | os.PathLike[str]) -> None:
    """``summary.csv`` and ``summary.parquet`` in ``out`` (each atomically)."""
    for name, data in summary_files(rows).items():

        def _save(tmp: str, data: bytes = data) -> None:
            with open(tmp, "wb") as f:
                f.write(data)

        atomic_write(os.path.join(os.fspath(out), name), _save)


def summary_files(rows: Sequence[Mapping[str, Any]]) -> dict[str, bytes]:
    """The bytes of ``summary.csv`` and ``summary.parquet`` (for a folder or a store)."""
    import csv
    import io

    cols = summary_columns(rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([csv_cell(r.get(c)) for c in cols])
    csv_bytes = buf.getvalue().encode("utf-8")

    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays = {}
    for c in cols:
        vals = [r.get(c) for r in rows]
        present = [v for v in vals if v is not None]
        if c in _INT_COLUMNS and all(isinstance(v, int) for v in present):
            arrays[c] = pa.array(vals, pa.int64())
        elif present and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in present
        ):
            arrays[c] = pa.array([None if v is None else float(v) for v in vals], pa.float64())
        elif c in _FLOAT_COLUMNS or (c.startswith("model_") and not present):
            arrays[c] = pa.array([None] * len(vals), pa.float64())
        else:
            arrays[c] = pa.array([None if v is None else str(v) for v in vals], pa.string())
    sink = pa.BufferOutputStream()
    pq.write_table(pa.table(arrays), sink, write_page_checksum=True)  # page CRCs
    return {"summary.csv": csv_bytes, "summary.parquet": sink.getvalue().to_pybytes()}
