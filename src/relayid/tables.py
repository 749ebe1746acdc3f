"""A report's results as tables: pandas DataFrames of its estimates, periods, convergence,
models, tuning and warnings, its rows of a batch summary (:func:`summary_frame`,
``Report.to_frame()``), and its HTML summary for notebooks (``Report._repr_html_``).

Each reads a :class:`~relayid.report.Report` through its typed accessors (``test=None``: every
entry of ``report.tests``, with the columns ``test`` and ``phase``; an int: that entry only).
:mod:`relayid.frames` re-exports them beside the DataFrames in and the batch's tables; the
``Report`` methods (``estimates_frame()`` ...) call them.  pandas is imported inside the
functions (``import relayid`` stays light).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import fields, replace
from typing import TYPE_CHECKING, Any

from .report.codec import warning_json

if TYPE_CHECKING:
    from .records import ModelFit
    from .report.document import Report, TestResult

__all__ = [
    "estimates_frame",
    "periods_frame",
    "convergence_frame",
    "models_frame",
    "tuning_frame",
    "warnings_frame",
    "summary_frame",
    "report_html",
]


def _entries(report: Report, test: int | None) -> Iterator[tuple[int, int, TestResult]]:
    """``(test number, phase, entry)`` of the selected entries of ``report.tests``."""
    results = report.results()
    if test is not None:
        if isinstance(test, bool) or not -len(results) <= test < len(results):
            raise IndexError(
                f"test={test!r}: the report has {len(results)} test entr"
                + ("y" if len(results) == 1 else "ies")
            )
        picked = [results[test]]
    else:
        picked = list(results)
    for t in picked:
        yield t.test_id, t.phase, t


def _ci(v: Any) -> tuple[Any, Any]:
    if isinstance(v, (list, tuple)) and len(v) == 2:
        return v[0], v[1]
    return None, None


def _none_if_nan(v: float | None) -> float | None:
    """A number read back from a report, None where the report has null (read as NaN)."""
    return None if v is None or math.isnan(v) else v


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
        estimates = t.estimates
        for name, e in estimates.items():
            lo, hi = _ci(e.ci95)
            rows.append(
                {
                    "test": k,
                    "phase": ph,
                    "estimate": name,
                    "value": _none_if_nan(e.value),
                    "ci95_low": lo,
                    "ci95_high": hi,
                    "stderr": e.stderr,
                    "unit": e.unit,
                    "method": e.method,
                    "n_periods": e.n_periods,
                }
            )
        ult = t.ultimate
        if ult is not None:
            ku = estimates.get("Ku")
            for name, unit, value, stderr, ci in (
                ("Ku", ku.unit if ku is not None else None, ult.Ku, ult.Ku_stderr, ult.Ku_ci95),
                ("wu", "rad/s", ult.wu, ult.wu_stderr, ult.wu_ci95),
            ):
                lo, hi = _ci(ci)
                rows.append(
                    {
                        "test": k,
                        "phase": ph,
                        "estimate": f"{name}_exact",
                        "value": value,
                        "ci95_low": lo,
                        "ci95_high": hi,
                        "stderr": stderr,
                        "unit": unit,
                        "method": ult.method,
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
        for p in t.per_period:
            rows.append({"test": k, "phase": ph, **p, "used": True, "reason": None})
        for index, start, end, reason in t.periods.rejected:
            rows.append(
                {
                    "test": k,
                    "phase": ph,
                    "index": index,
                    "start_s": start,
                    "end_s": end,
                    "reason": reason,
                    "used": False,
                }
            )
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
        for c in t.convergence:
            row: dict[str, Any] = {"test": k, "phase": ph}
            for key, v in c.items():
                if key.endswith("_ci95"):
                    row[f"{key}_low"], row[f"{key}_high"] = _ci(v)
                else:
                    row[key] = v
            rows.append(row)
    return _frame(rows, ("test", "phase", "periods"))


def _is_recommended(t: TestResult, m: ModelFit) -> bool:
    rec = t.recommended
    return rec is not None and (rec.structure, rec.method) == (m.structure, m.method)


def models_frame(report: Report, test: int | None = None) -> Any:
    """The fitted models, one row per model parameter (tidy: ``structure``, ``method``,
    ``recommended``, ``param``, ``value``, ``stderr``, ``ci95_low``, ``ci95_high``, ``unit``,
    and the model's ``fit_percent``, ``nrmse``, ``bic`` where the fit gives them).  One row
    per model: ``.pivot_table(index=["structure", "method"], columns="param",
    values="value")``."""
    rows: list[dict[str, Any]] = []
    for k, ph, t in _entries(report, test):
        for m in t.fits:
            q = m.fit_quality or {}
            std = m.stderr or {}
            ci = m.ci95 or {}
            units = m.units
            for p, v in m.params.items():
                lo, hi = _ci(ci.get(p))
                rows.append(
                    {
                        "test": k,
                        "phase": ph,
                        "structure": m.structure,
                        "method": m.method,
                        "recommended": _is_recommended(t, m),
                        "param": p,
                        "value": _none_if_nan(v),
                        "stderr": _none_if_nan(std.get(p)),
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
    ``phase_margin_deg``, ``Ms``, ``wc_rad_s``, ``w180_rad_s``, ``stable``), ``note``,
    ``Kc_pct`` [%/%] (None without the PV and OP ranges), and the model they rest on
    (``model_structure``, ``model_method``)."""
    rows: list[dict[str, Any]] = []
    for k, ph, t in _entries(report, test):
        tun = t.tuning
        if tun is None:
            continue
        model = tun.model or (None, None)
        for s in tun.settings:
            setting = {f.name: getattr(s, f.name) for f in fields(s)}
            setting["Kc"] = _none_if_nan(s.Kc)
            rows.append(
                {
                    "test": k,
                    "phase": ph,
                    **setting,
                    "model_structure": model[0],
                    "model_method": model[1],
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
            d = warning_json(w)
            rows.append({"scope": "recording", "test": None, "phase": None, **d})
    for k, ph, t in _entries(report, test):
        for w in t.warnings:
            rows.append({"scope": "test", "test": k, "phase": ph, **warning_json(w)})
    df = _frame(rows, ("scope", "test", "phase", "code", "message"))
    df["test"] = df["test"].astype("Int64")
    df["phase"] = df["phase"].astype("Int64")
    return df


def summary_frame(report: Report, *, loop: str | None = None) -> Any:
    """The report's rows of a batch summary (``summary.csv``): one per relay test of the
    recording, built by the batch's own row function (:func:`relayid.report.rows.summarize`
    and :func:`relayid.report.rows.report_rows`, which :func:`relayid.batch.summary_row`
    calls), with ``input`` the report's ``source.path``, ``loop`` as given (default empty)
    and ``report`` empty (no report file); ``report.to_frame()``."""
    from .report.rows import report_rows, summarize, summary_columns

    src = report.source_info
    path = str(src.path)
    if report.tests_found is None:  # counted as the report's JSON counts it
        report = replace(report, tests_found=report.n_found)
    fields = summarize(report)
    rows = report_rows(path, loop or "", "ok", None, fields, None, src.sha256)
    return _frame(rows, summary_columns(rows))


# ---------------------------------------------------------------------------- HTML


def _num(x: Any, digits: int = 5) -> str:
    import html

    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "&ndash;"
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    return html.escape(str(x))


def _html_test(t: TestResult) -> list[str]:
    import html

    est = t.estimates
    head = (
        f"test {t.test_id}, phase {t.phase}: {html.escape(t.relay.kind)} relay, "
        f"{t.periods.count} settled periods"
    )
    out = [f"<p style='margin:0.4em 0 0.2em'><b>{head}</b></p>", "<table>"]
    out.append("<tr><th>estimate</th><th>value</th><th>95 % interval</th><th>unit</th></tr>")
    items: list[tuple[str, float, tuple[float, float] | None, str | None]] = [
        (k, e.value, e.ci95, e.unit)
        for k in ("Kp", "Ku", "wu", "Pu")
        if (e := est.get(k)) is not None
    ]
    ult = t.ultimate
    if ult is not None:
        ku_unit = est["Ku"].unit if "Ku" in est else None
        items.append(("Ku exact", ult.Ku, ult.Ku_ci95, ku_unit))
        items.append(("wu exact", ult.wu, ult.wu_ci95, "rad/s"))
    for k, value, interval, unit in items:
        lo, hi = _ci(interval)
        ci = f"[{_num(lo)}, {_num(hi)}]" if lo is not None and hi is not None else ""
        out.append(
            f"<tr><td>{html.escape(k)}</td><td style='text-align:right'>{_num(value)}"
            f"</td><td>{ci}</td><td>{html.escape(str(unit or ''))}</td></tr>"
        )
    out.append("</table>")
    best = t.recommended
    if best is not None:
        ps = ", ".join(f"{html.escape(k)}={_num(v, 4)}" for k, v in best.params.items())
        out.append(
            f"<p style='margin:0.2em 0'>recommended: {html.escape(best.structure)} "
            f"({html.escape(best.method)}) {ps}</p>"
        )
    elif t.refused:
        out.append("<p style='margin:0.2em 0'>no model is recommended</p>")
    for w in t.warnings:
        out.append(
            f"<p style='margin:0'>&#9888; [{html.escape(w.code)}] {html.escape(w.message)}</p>"
        )
    return out


def report_html(report: Report, test: int | None = None) -> str:
    """A compact HTML view of a report (Jupyter's ``_repr_html_``): the source, the
    recording's warnings, and per test entry the main estimates with their 95 % intervals, the
    exact ultimate point, the recommended model and the test's warnings.  No pandas."""
    import html

    from ._version import __version__

    src = report.source_info
    out = [
        "<div class='relayid-report'>",
        f"<p style='margin:0 0 0.3em'><b>relayid {html.escape(__version__)}</b>: "
        f"{html.escape(str(src.path))} ({html.escape(str(src.format))})</p>",
    ]
    if test is None:
        for w in report.warnings:
            d = warning_json(w)
            out.append(
                f"<p style='margin:0'>&#9888; [{html.escape(d['code'])}] "
                f"{html.escape(d['message'])}</p>"
            )
    for _k, _ph, t in _entries(report, test):
        out += _html_test(t)
    out.append("</div>")
    return "\n".join(out)
