"""relayid from Python: data in from DataFrames and arrays, results out as DataFrames.

Data in (the same :class:`~relayid.report.Report` as :func:`relayid.analyze_file`)::

    analyze_frame(df, u=..., y=..., sp=None, time=None, **options)   -> Report
    analyze_arrays(t, u, y, sp=None, **options)                      -> Report

``options``: the fields of :class:`~relayid.io.ReadOptions` (``timezone``, ``sample_time``,
``tag_column`` ...) and of :class:`~relayid.analyze.AnalysisOptions` (``start``, ``end``,
``test``, ``u_min`` ...) as keywords, or ``read_options=``/``options=`` objects as
``analyze_file`` takes them.  The reading step alone: :func:`relayid.io.frame.recording_from_frame`.

Results out (each a pandas DataFrame; ``test=None``: every entry of ``report.tests``, with the
columns ``test`` and ``phase``; an int: that entry of ``report.tests`` only):
:func:`estimates_frame`, :func:`periods_frame`, :func:`convergence_frame`,
:func:`models_frame`, :func:`tuning_frame`, :func:`warnings_frame` and :func:`report_html`
(``_repr_html_``) and :func:`summary_frame` (the batch summary's rows,
``report.to_frame()``), from :mod:`relayid.tables`; :func:`read_summary` and
:func:`history_frame` for a batch's output.

pandas is imported inside the functions (``import relayid`` stays light).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import fields, replace
from typing import Any

from .analyze import AnalysisOptions, analyze
from .errors import ConfigError, ReaderError
from .io import ReadOptions
from .report import Report
from .tables import (
    _ci,
    _frame,
    convergence_frame,
    estimates_frame,
    models_frame,
    periods_frame,
    report_html,
    summary_frame,
    tuning_frame,
    warnings_frame,
)

__all__ = [
    "analyze_frame",
    "analyze_arrays",
    "split_options",
    "estimates_frame",
    "periods_frame",
    "convergence_frame",
    "models_frame",
    "tuning_frame",
    "warnings_frame",
    "summary_frame",
    "read_summary",
    "history_frame",
    "report_html",
]

# ---------------------------------------------------------------------------- data in


def split_options(
    read_options: ReadOptions | None,
    options: AnalysisOptions | None,
    kwargs: Mapping[str, Any],
) -> tuple[ReadOptions, AnalysisOptions]:
    """The read and analysis options of ``kwargs`` (fields of either) over the objects given.

    Raises
    ------
    ConfigError
        A keyword that is a field of neither, or a value the options refuse.
    """
    read_f = {f.name for f in fields(ReadOptions)}
    ana_f = {f.name for f in fields(AnalysisOptions)}
    unknown = sorted(set(kwargs) - read_f - ana_f)
    if unknown:
        raise ConfigError(
            f"unknown option(s) {', '.join(unknown)}; read options: {', '.join(sorted(read_f))}; "
            f"analysis options: {', '.join(sorted(ana_f))}"
        )
    try:
        ropts = replace(
            read_options or ReadOptions(), **{k: v for k, v in kwargs.items() if k in read_f}
        )
        aopts = replace(
            options or AnalysisOptions(), **{k: v for k, v in kwargs.items() if k in ana_f}
        )
    except TypeError as err:  # a value of the wrong type met by a check in __post_init__
        raise ConfigError(f"invalid option value: {err}") from None
    return ropts, aopts


def analyze_frame(
    df: Any,
    u: str | None = None,
    y: str | None = None,
    sp: str | None = None,
    time: str | None = None,
    *,
    read_options: ReadOptions | None = None,
    options: AnalysisOptions | None = None,
    name: str = "<DataFrame>",
    jobs: int = 1,
    **kwargs: Any,
) -> Report:
    """Analyse a pandas DataFrame, wide or long, as :func:`relayid.analyze_file` analyses a
    CSV/Parquet export of the same data (the same reader code: see
    :func:`relayid.io.frame.recording_from_frame` for the layouts and the time rules).
    ``jobs``: the recording's relay tests analysed in up to this many processes
    (:func:`relayid.analyze.analyze`).

    Raises
    ------
    ReaderError, SignalNotFoundError
        The frame cannot be read as a recording (the message names the problem).
    ConfigError
        An unknown or invalid option.
    NoRelayTestError, InsufficientPeriodsError, AnalysisError
        As :func:`relayid.analyze.analyze`.
    """
    from .io.frame import recording_from_frame

    ropts, aopts = split_options(read_options, options, kwargs)
    rec = recording_from_frame(df, u, y, sp, time, options=ropts, name=name)
    return analyze(rec, aopts, jobs=jobs)


def analyze_arrays(
    t: Any,
    u: Any,
    y: Any,
    sp: Any = None,
    *,
    names: Mapping[str, str] | None = None,
    units: Mapping[str, str] | None = None,
    read_options: ReadOptions | None = None,
    options: AnalysisOptions | None = None,
    name: str = "<arrays>",
    jobs: int = 1,
    **kwargs: Any,
) -> Report:
    """Analyse arrays of sample times and values (``t`` in seconds, ``datetime64`` or a
    tz-aware ``DatetimeIndex``; see :func:`relayid.io.frame.recording_from_arrays`).

    Raises
    ------
    ReaderError
        Arrays of different lengths, not 1-D, empty, or not numbers.
    ConfigError, AnalysisError
        As :func:`analyze_frame`.
    """
    from .io.frame import recording_from_arrays

    ropts, aopts = split_options(read_options, options, kwargs)
    rec = recording_from_arrays(t, u, y, sp, names=names, units=units, options=ropts, name=name)
    return analyze(rec, aopts, jobs=jobs)


# ---------------------------------------------------------------------------- results out


def read_summary(out_dir: str | os.PathLike[str]) -> Any:
    """A batch's ``summary.parquet`` (its types kept; else ``summary.csv``) as a DataFrame:
    ``out_dir`` is the batch's ``--out`` folder or the summary file itself.

    Raises
    ------
    ReaderError
        No summary there.
    """

    p = os.fspath(out_dir)
    if os.path.isfile(p):
        return _read_summary_parquet(p) if p.endswith(".parquet") else _read_summary_csv(p)
    pq_path, csv_path = os.path.join(p, "summary.parquet"), os.path.join(p, "summary.csv")
    if os.path.isfile(pq_path):
        return _read_summary_parquet(pq_path)
    if os.path.isfile(csv_path):
        return _read_summary_csv(csv_path)
    raise ReaderError(
        f"{p}: no summary.parquet or summary.csv (not the output folder of a relayid batch)"
    )


def _read_summary_parquet(path: str) -> Any:
    """``summary.parquet`` with its page CRCs verified (relayid writes them): a damaged page
    is one line naming the file, not a silently wrong summary."""
    import pandas as pd

    try:
        return pd.read_parquet(path, page_checksum_verification=True)
    except (OSError, ValueError) as err:
        raise ReaderError(f"{path}: not a readable summary ({err})") from None


def _read_summary_csv(path: str) -> Any:
    import pandas as pd

    df = pd.read_csv(path, keep_default_na=False, na_values=[""])
    for c in df.columns:  # the CSV quotes text cells that look like formulas with a '
        if df[c].dtype == object:
            df[c] = df[c].map(lambda v: v[1:] if isinstance(v, str) and v[:2] in _QUOTED else v)
    return df


_QUOTED = frozenset("'" + c for c in ("=", "+", "-", "@", "\t", "\r"))


def history_frame(catalog: str | os.PathLike[str], loop: str) -> Any:
    """``relayid history LOOP`` as a DataFrame: every processing of ``loop`` in the catalog
    (a batch's output folder or its ``catalog.sqlite``), oldest recording first, with
    ``recorded_at``/``processed_at`` as UTC datetimes and the ``Kp`` interval as
    ``Kp_ci95_low``/``Kp_ci95_high``, the exact ultimate point ``Ku_exact``, ``wu_exact`` and
    their intervals ``*_ci95_low``/``*_ci95_high`` (NaN: none; see
    :func:`relayid.batch.history`).

    Raises
    ------
    CatalogError
        No catalog there.
    BatchError
        The catalog has no such loop (the message lists the loops).
    """
    import pandas as pd

    from .batch.history import history

    rows = []
    for r in history(loop, catalog):
        row = dict(r)
        row["Kp_ci95_low"], row["Kp_ci95_high"] = _ci(row.pop("Kp_ci95", None))
        for k in ("Ku_exact", "wu_exact"):
            row[f"{k}_ci95_low"], row[f"{k}_ci95_high"] = _ci(row.pop(f"{k}_ci95", None))
        rows.append(row)
    cols = ("recorded_at", "processed_at", "input", "display", "test", "status", "error")
    exact: tuple[str, ...] = ("Ku_exact", "Ku_exact_ci95_low", "Ku_exact_ci95_high")
    exact += ("wu_exact", "wu_exact_ci95_low", "wu_exact_ci95_high")
    df = _frame(rows, (*cols, "Kp", "Kp_ci95_low", "Kp_ci95_high", "Ku", "wu", "Pu", *exact))
    for c in exact:
        df[c] = pd.to_numeric(df[c])
    for c in ("recorded_at", "processed_at"):
        df[c] = pd.to_datetime(df[c], utc=True, format="ISO8601")
    df["test"] = df["test"].astype("Int64")
    df["periods"] = df["periods"].astype("Int64")
    return df
