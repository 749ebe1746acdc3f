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
:func:`models_frame`, :func:`tuning_frame`, :func:`warnings_frame`; :func:`summary_frame`
(the batch summary's rows, ``report.to_frame()``); :func:`read_summary` and
:func:`history_frame` for a batch's output; :func:`report_html` (``_repr_html_``).

pandas is imported inside the functions (``import relayid`` stays light).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import fields, replace
from typing import Any

from .analyze import AnalysisOptions, analyze
from .errors import ConfigError, ReaderError
from .io import ReadOptions
from .report import Report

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


def _entries(report: Report, test: int | None) -> Iterator[tuple[int, int, Mapping[str, Any]]]:
    """``(test number, phase, entry)`` of the selected entries of ``report.tests``."""
    tests = list(report.tests)
    if test is not None:
        if isinstance(test, bool) or not -len(tests) <= test < len(tests):
            raise IndexError(
                f"test={test!r}: the report has {len(tests)} test entr"
                + ("y" if len(tests) == 1 else "ies")
            )
        picked = [tests[test]]
    else:
        picked = tests
    for i, t in enumerate(picked):
        yield int(t.get("test", i)), int(t.get("phase", 0)), t


def _ci(v: Any) -> tuple[Any, Any]:
    if isinstance(v, (list, tuple)) and len(v) == 2:
        return v[0], v[1]
    return None, None


def _frame(rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> Any:
    """A DataFrame of ``rows`` with ``columns`` first (then any other key, in order seen);
    ``None`` numbers become NaN."""
    import pandas as pd

    cols = list(columns)
    for r in rows:
        cols += [k for k in r if k not in cols]
    df = pd.DataFrame(list(rows), columns=cols)
    for c in df.columns:
        if df[c].dtype == object:
            present = df[c].dropna()
            if len(present) and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in present
            ):
                df[c] = pd.to_numeric(df[c])
    return df


_EST_COLS = (
    "test",
    "phase",
    "estimate",
    "value",
    "ci95_low",
    "ci95_high",
    "stderr",
    "unit",
    "method",
    "n_periods",
)


def estimates_frame(report: Report, test: int | None = None) -> Any:
    """One row per estimate of each test entry (``estimate``: ``Kp``, ``Kp_df``, ``Ku``,
    ``Ku_fundamental``, ``wu``, ``Pu``, ``a``, ``delta_a``, ``D_observed`` ...; then
    ``Ku_exact`` and ``wu_exact``, the exact ultimate point, where the report has one):
    ``value``, ``ci95_low``, ``ci95_high``, ``stderr``, ``unit``, ``method``, ``n_periods``."""
    rows: list[dict[str, Any]] = []
    for k, ph, t in _entries(report, test):
        for name, e in (t.get("estimates") or {}).items():
            if not isinstance(e, Mapping):
                continue
            lo, hi = _ci(e.get("ci95"))
            rows.append(
                {
                    "test": k,
                    "phase": ph,
                    "estimate": name,
                    "value": e.get("value"),
                    "ci95_low": lo,
                    "ci95_high": hi,
                    "stderr": e.get("stderr"),
                    "unit": e.get("unit"),
                    "method": e.get("method"),
                    "n_periods": e.get("n_periods"),
                }
            )
        ult = t.get("ultimate") or {}
        if ult.get("Ku") is not None:
            ku_unit = ((t.get("estimates") or {}).get("Ku") or {}).get("unit")
            for name, unit in (("Ku", ku_unit), ("wu", "rad/s")):
                lo, hi = _ci(ult.get(f"{name}_ci95"))
                rows.append(
                    {
                        "test": k,
                        "phase": ph,
                        "estimate": f"{name}_exact",
                        "value": ult.get(name),
                        "ci95_low": lo,
                        "ci95_high": hi,
                        "stderr": ult.get(f"{name}_stderr"),
                        "unit": unit,
                        "method": ult.get("method"),
                        "n_periods": None,
                    }
                )
    df = _frame(rows, _EST_COLS)
    df["n_periods"] = df["n_periods"].astype("Int64")
    return df


def periods_frame(report: Report, test: int | None = None) -> Any:
    """One row per period of each test entry: the settled periods the estimates use
    (``used`` True: ``start_s``, ``end_s``, ``Pu``, ``wu``, ``a``, ``Ku``, ``Kp`` of that
    period alone) and the periods left out (``used`` False, with the ``reason``)."""
    rows: list[dict[str, Any]] = []
    for k, ph, t in _entries(report, test):
        for p in t.get("per_period") or []:
            rows.append({"test": k, "phase": ph, **p, "used": True, "reason": None})
        for r in (t.get("periods") or {}).get("rejected") or []:
            rows.append({"test": k, "phase": ph, **r, "used": False})
    cols = ("test", "phase", "index", "start_s", "end_s", "used", "Pu", "wu", "a", "Ku", "Kp")
    df = _frame(rows, (*cols, "reason"))
    if len(df):
        df = df.sort_values(["test", "phase", "start_s"], kind="stable").reset_index(drop=True)
    return df


def convergence_frame(report: Report, test: int | None = None) -> Any:
    """The estimates over the first ``periods`` settled periods, one row per count (how the
    estimates and their intervals settle: ``Kp``, ``Kp_ci95_low``, ``Kp_ci95_high``, ``Ku``,
    ``Ku_fundamental``, ``wu`` ... with their intervals)."""
    rows: list[dict[str, Any]] = []
    for k, ph, t in _entries(report, test):
        for c in t.get("convergence") or []:
            row: dict[str, Any] = {"test": k, "phase": ph}
            for key, v in c.items():
                if key.endswith("_ci95"):
                    row[f"{key}_low"], row[f"{key}_high"] = _ci(v)
                else:
                    row[key] = v
            rows.append(row)
    return _frame(rows, ("test", "phase", "periods"))


def _is_recommended(t: Mapping[str, Any], m: Mapping[str, Any]) -> bool:
    rec = t.get("recommended")
    return isinstance(rec, Mapping) and (rec.get("structure"), rec.get("method")) == (
        m.get("structure"),
        m.get("method"),
    )


def models_frame(report: Report, test: int | None = None) -> Any:
    """The fitted models, one row per model parameter (tidy: ``structure``, ``method``,
    ``recommended``, ``param``, ``value``, ``stderr``, ``ci95_low``, ``ci95_high``, ``unit``,
    and the model's ``fit_percent``, ``nrmse``, ``bic`` where the fit gives them).  One row
    per model: ``.pivot_table(index=["structure", "method"], columns="param",
    values="value")``."""
    rows: list[dict[str, Any]] = []
    for k, ph, t in _entries(report, test):
        for m in t.get("models") or []:
            q = m.get("fit_quality") or {}
            std = m.get("stderr") or {}
            ci = m.get("ci95") or {}
            units = m.get("units") or {}
            for p, v in (m.get("params") or {}).items():
                lo, hi = _ci(ci.get(p))
                rows.append(
                    {
                        "test": k,
                        "phase": ph,
                        "structure": m.get("structure"),
                        "method": m.get("method"),
                        "recommended": _is_recommended(t, m),
                        "param": p,
                        "value": v,
                        "stderr": std.get(p),
                        "ci95_low": lo,
                        "ci95_high": hi,
                        "unit": units.get(p),
                        "fit_percent": q.get("fit_percent"),
                        "nrmse": q.get("nrmse"),
                        "bic": q.get("bic"),
                    }
                )
    cols = ("test", "phase", "structure", "method", "recommended", "param", "value", "stderr")
    return _frame(rows, (*cols, "ci95_low", "ci95_high", "unit", "fit_percent", "nrmse", "bic"))


def tuning_frame(report: Report, test: int | None = None) -> Any:
    """The suggested controller settings, one row per rule: ``rule``, ``controller``,
    ``source``, ``Kc``, ``Ti_s``, ``Td_s``, the margins (``gain_margin``,
    ``phase_margin_deg``, ``Ms``, ``wc_rad_s``, ``w180_rad_s``, ``stable``), ``note``, and the
    model they rest on (``model_structure``, ``model_method``)."""
    rows: list[dict[str, Any]] = []
    for k, ph, t in _entries(report, test):
        tun = t.get("tuning") or {}
        model = tun.get("model") or {}
        for s in tun.get("settings") or []:
            rows.append(
                {
                    "test": k,
                    "phase": ph,
                    **s,
                    "model_structure": model.get("structure"),
                    "model_method": model.get("method"),
                }
            )
    cols = ("test", "phase", "rule", "controller", "source", "Kc", "Ti_s", "Td_s")
    return _frame(rows, (*cols, "gain_margin", "phase_margin_deg", "Ms"))


def warnings_frame(report: Report, test: int | None = None) -> Any:
    """Every warning: ``scope`` (``"recording"`` for the report's own, with ``test`` and
    ``phase`` empty; ``"test"`` for a test entry's), ``test``, ``phase``, ``code``,
    ``message``.  With ``test`` given: that entry's warnings only."""
    rows: list[dict[str, Any]] = []
    if test is None:
        for w in report.warnings:
            d = w.to_dict()
            rows.append({"scope": "recording", "test": None, "phase": None, **d})
    for k, ph, t in _entries(report, test):
        for w in t.get("warnings") or []:
            rows.append({"scope": "test", "test": k, "phase": ph, **w})
    df = _frame(rows, ("scope", "test", "phase", "code", "message"))
    df["test"] = df["test"].astype("Int64")
    df["phase"] = df["phase"].astype("Int64")
    return df


def summary_frame(report: Report, *, loop: str | None = None) -> Any:
    """The report's rows of a batch summary (``summary.csv``): one per relay test of the
    recording, built by the batch's own row function (:func:`relayid.batch.summarize` and
    :func:`relayid.batch.summary_row`), with ``input`` the report's ``source.path``,
    ``loop`` as given (default empty) and ``report`` empty (no report file)."""
    from .batch import Found, summarize, summary_columns, summary_row
    from .config import LoopSpec

    d = report.to_dict()
    src = d.get("source") or {}
    path = str(src.get("path"))
    found = Found(path, path, path)
    fields = summarize(d)
    rows = summary_row(found, LoopSpec(loop or ""), "ok", None, fields, None, src.get("sha256"))
    return _frame(rows, summary_columns(rows))


def read_summary(out_dir: str | os.PathLike[str]) -> Any:
    """A batch's ``summary.parquet`` (its types kept; else ``summary.csv``) as a DataFrame:
    ``out_dir`` is the batch's ``--out`` folder or the summary file itself.

    Raises
    ------
    ReaderError
        No summary there.
    """
    import pandas as pd

    p = os.fspath(out_dir)
    if os.path.isfile(p):
        return pd.read_parquet(p) if p.endswith(".parquet") else _read_summary_csv(p)
    pq_path, csv_path = os.path.join(p, "summary.parquet"), os.path.join(p, "summary.csv")
    if os.path.isfile(pq_path):
        return pd.read_parquet(pq_path)
    if os.path.isfile(csv_path):
        return _read_summary_csv(csv_path)
    raise ReaderError(
        f"{p}: no summary.parquet or summary.csv (not the output folder of a relayid batch)"
    )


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
    ``Kp_ci95_low``/``Kp_ci95_high`` (see :func:`relayid.batch.history`).

    Raises
    ------
    CatalogError
        No catalog there.
    BatchError
        The catalog has no such loop (the message lists the loops).
    """
    import pandas as pd

    from .batch import history

    rows = []
    for r in history(loop, catalog):
        row = dict(r)
        row["Kp_ci95_low"], row["Kp_ci95_high"] = _ci(row.pop("Kp_ci95", None))
        rows.append(row)
    cols = ("recorded_at", "processed_at", "input", "display", "test", "status", "error")
    df = _frame(rows, (*cols, "Kp", "Kp_ci95_low", "Kp_ci95_high", "Ku", "wu", "Pu"))
    for c in ("recorded_at", "processed_at"):
        df[c] = pd.to_datetime(df[c], utc=True, format="ISO8601")
    df["test"] = df["test"].astype("Int64")
    df["periods"] = df["periods"].astype("Int64")
    return df


# ---------------------------------------------------------------------------- HTML


def _num(x: Any, digits: int = 5) -> str:
    import html

    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "&ndash;"
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    return html.escape(str(x))


def _html_test(t: Mapping[str, Any]) -> list[str]:
    import html

    est = t.get("estimates") or {}
    ult = t.get("ultimate") or {}
    relay = t.get("relay") or {}
    head = (
        f"test {t.get('test', 0)}, phase {t.get('phase', 0)}: "
        f"{html.escape(str(relay.get('kind')))} relay, "
        f"{(t.get('periods') or {}).get('count')} settled periods"
    )
    out = [f"<p style='margin:0.4em 0 0.2em'><b>{head}</b></p>", "<table>"]
    out.append("<tr><th>estimate</th><th>value</th><th>95 % interval</th><th>unit</th></tr>")
    items = [(k, est[k]) for k in ("Kp", "Ku", "wu", "Pu") if isinstance(est.get(k), Mapping)]
    if ult.get("Ku") is not None:
        ku_unit = (est.get("Ku") or {}).get("unit")
        items.append(
            ("Ku exact", {"value": ult["Ku"], "ci95": ult.get("Ku_ci95"), "unit": ku_unit})
        )
        items.append(
            ("wu exact", {"value": ult.get("wu"), "ci95": ult.get("wu_ci95"), "unit": "rad/s"})
        )
    for k, e in items:
        lo, hi = _ci(e.get("ci95"))
        ci = f"[{_num(lo)}, {_num(hi)}]" if lo is not None and hi is not None else ""
        out.append(
            f"<tr><td>{html.escape(k)}</td><td style='text-align:right'>{_num(e.get('value'))}"
            f"</td><td>{ci}</td><td>{html.escape(str(e.get('unit') or ''))}</td></tr>"
        )
    out.append("</table>")
    best = t.get("recommended")
    if isinstance(best, Mapping):
        ps = ", ".join(
            f"{html.escape(k)}={_num(v, 4)}" for k, v in (best.get("params") or {}).items()
        )
        out.append(
            f"<p style='margin:0.2em 0'>recommended: {html.escape(str(best.get('structure')))} "
            f"({html.escape(str(best.get('method')))}) {ps}</p>"
        )
    elif "recommended" in t:
        out.append("<p style='margin:0.2em 0'>no model is recommended</p>")
    for w in t.get("warnings") or []:
        out.append(
            f"<p style='margin:0'>&#9888; [{html.escape(str(w.get('code')))}] "
            f"{html.escape(str(w.get('message')))}</p>"
        )
    return out


def report_html(report: Report, test: int | None = None) -> str:
    """A compact HTML view of a report (Jupyter's ``_repr_html_``): the source, the
    recording's warnings, and per test entry the main estimates with their 95 % intervals, the
    exact ultimate point, the recommended model and the test's warnings.  No pandas."""
    import html

    from ._version import __version__

    src = report.source
    out = [
        "<div class='relayid-report'>",
        f"<p style='margin:0 0 0.3em'><b>relayid {html.escape(__version__)}</b>: "
        f"{html.escape(str(src.get('path')))} ({html.escape(str(src.get('format')))})</p>",
    ]
    if test is None:
        for w in report.warnings:
            d = w.to_dict()
            out.append(
                f"<p style='margin:0'>&#9888; [{html.escape(d['code'])}] "
                f"{html.escape(d['message'])}</p>"
            )
    for _k, _ph, t in _entries(report, test):
        out += _html_test(t)
    out.append("</div>")
    return "\n".join(out)
