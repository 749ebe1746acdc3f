"""``relayid history``: every test of a loop over time from the catalog, with the change between
consecutive tests and the trend over the history."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

from .._words import count
from ..catalog import Catalog, catalog_path
from ..errors import BatchError

# ---------------------------------------------------------------------------- history


def history(loop: str, catalog: str | os.PathLike[str] = ".") -> list[dict[str, Any]]:
    """Every processing of ``loop`` recorded in the catalog at ``catalog`` (an output folder or
    the ``catalog.sqlite`` file), oldest recording first: ``recorded_at``, ``processed_at``,
    ``input``, ``status``, ``error``, ``Kp``, ``Ku``, ``wu``, ``Pu``, ``periods``, ``report``,
    and the exact ultimate point ``Ku_exact``, ``wu_exact`` with ``Ku_exact_ci95``,
    ``wu_exact_ci95`` (None where the report has none: ``Ku``, ``wu`` are the describing
    function's).

    Raises
    ------
    CatalogError
        No catalog there.
    BatchError
        The catalog has no such loop.
    """
    with Catalog(catalog_path(catalog), create=False) as cat:
        rows = cat.history(loop)
        if not rows:
            known = cat.loops()
            raise BatchError(
                f"{cat.path}: no loop {loop!r} in the catalog"
                + (f" (loops: {', '.join(known)})" if known else " (it is empty)")
            )
    keys: tuple[str, ...] = ("recorded_at", "processed_at", "input", "display", "test")
    keys += ("status", "error", "Kp", "Ku", "wu", "Pu", "periods", "report", "sha256", "run_id")
    out = []
    prev: dict[str, Any] | None = None
    for r in rows:
        row = {k: r.get(k) for k in keys}
        try:
            extra = json.loads(r.get("summary") or "{}")
        except ValueError:
            extra = {}
        lo, hi = extra.get("Kp_ci95_low"), extra.get("Kp_ci95_high")
        row["Kp_ci95"] = [lo, hi] if lo is not None and hi is not None else None
        row["model"] = extra.get("model")
        row["timezone"] = extra.get("timezone")
        row.update(_exact_of(extra))
        row["Kp_change_pct"] = row["Kp_change_significant"] = None
        if row["status"] == "ok" and isinstance(row["Kp"], float):
            if prev is not None and prev["Kp"]:
                row["Kp_change_pct"] = 100.0 * (row["Kp"] - prev["Kp"]) / abs(prev["Kp"])
                row["Kp_change_significant"] = _significant(prev, row)
            prev = row
        out.append(row)
    return out


def _exact_of(extra: Mapping[str, Any]) -> dict[str, Any]:
    """``Ku_exact``, ``wu_exact`` and their intervals (``*_ci95``, None: not given) of a
    history row's summary (None: no exact ultimate point, or a row of an older relayid)."""
    out: dict[str, Any] = {}
    for k in ("Ku_exact", "wu_exact"):
        out[k] = extra.get(k)
        lo, hi = extra.get(f"{k}_ci95_low"), extra.get(f"{k}_ci95_high")
        out[f"{k}_ci95"] = [lo, hi] if lo is not None and hi is not None else None
    return out


def _significant(a: Mapping[str, Any], b: Mapping[str, Any], key: str = "Kp") -> bool | None:
    """Whether ``key`` (``Kp``) changed between two history rows by more than their 95 %
    intervals allow: ``|Kp_b - Kp_a| > sqrt(h_a^2 + h_b^2)``, ``h`` the half-widths (None: an
    interval is missing)."""
    ca, cb = a.get(f"{key}_ci95"), b.get(f"{key}_ci95")
    if not ca or not cb:
        return None
    ha = 0.5 * (ca[1] - ca[0])
    hb = 0.5 * (cb[1] - cb[0])
    return bool(abs(b[key] - a[key]) > math.hypot(ha, hb))


def history_trend(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any] | None:
    """The trend of ``Kp`` over a loop's history (its ok rows with a test time; at least three):
    the change since the first test and whether it exceeds both tests' intervals
    (``since_first_significant``), and the weighted least-squares slope against time, in % of
    the first ``Kp`` per day, with its standard error and whether it is significant at 95 %.
    ``Ku_exact`` and ``wu_exact``: the same trend of the exact ultimate point over the tests that
    have one (keys without the ``Kp_`` prefix; None: fewer than three).

    Each test weighs by its own interval (``se = half-width / 1.96``); when the tests scatter
    about the line more than their intervals say (reduced chi-square above 1) the standard error
    grows by its square root and Student's t on ``n - 2`` replaces the normal quantile.  Without
    intervals: ordinary least squares and Student's t."""
    kp = _trend(rows, "Kp")
    if kp is None:
        return None
    out = {(f"Kp_{k}" if k in _PREFIXED else k): v for k, v in kp.items()}
    for key in ("Ku_exact", "wu_exact"):
        out[key] = _trend(rows, key)
    return out


#: the keys of a trend named after its quantity in the ``Kp`` trend (``Kp_since_first_pct``)
_PREFIXED = ("since_first_pct", "slope_pct_per_day", "slope_stderr_pct_per_day", "change_pct")


def _trend(rows: Sequence[Mapping[str, Any]], key: str) -> dict[str, Any] | None:
    """The trend of one quantity of the history rows (``key``, its interval ``key_ci95``)."""
    import datetime as _dt

    import numpy as np

    pts = []
    for r in rows:
        v = r.get(key)
        if r.get("status") != "ok" or not isinstance(v, float) or not r.get("recorded_at"):
            continue
        try:
            when = _dt.datetime.fromisoformat(str(r["recorded_at"]))
        except ValueError:
            continue
        ci = r.get(f"{key}_ci95")
        se_i = 0.5 * (ci[1] - ci[0]) / 1.96 if ci and ci[1] > ci[0] else math.nan
        pts.append((when.timestamp() / 86400.0, float(v), se_i))
    if len(pts) < 3:
        return None
    x, y, se_i = (np.array(v, float) for v in zip(*pts, strict=True))
    if np.ptp(x) <= 0 or y[0] == 0:
        return None
    n = x.size
    known = bool(np.all(np.isfinite(se_i)) and np.all(se_i > 0))
    w = 1.0 / se_i**2 if known else np.ones(n)
    xm, ym = float(np.sum(w * x) / np.sum(w)), float(np.sum(w * y) / np.sum(w))
    sxx = float(np.sum(w * (x - xm) ** 2))
    slope = float(np.sum(w * (x - xm) * (y - ym)) / sxx)
    resid = y - ym - slope * (x - xm)
    chi2 = float(np.sum(w * resid**2)) / (n - 2)
    from ..estimate import t975

    if known and chi2 <= 1.0:
        se, q = math.sqrt(1.0 / sxx), 1.96
    else:
        se, q = math.sqrt(chi2 / sxx), t975(n - 2)
    first = {key: float(y[0]), f"{key}_ci95": [y[0] - 1.96 * se_i[0], y[0] + 1.96 * se_i[0]]}
    last = {key: float(y[-1]), f"{key}_ci95": [y[-1] - 1.96 * se_i[-1], y[-1] + 1.96 * se_i[-1]]}
    return {
        "tests": n,
        "span_days": float(np.ptp(x)),
        "since_first_pct": 100.0 * (y[-1] - y[0]) / abs(y[0]),
        "since_first_significant": _significant(first, last, key) if known else None,
        "slope_pct_per_day": 100.0 * slope / abs(y[0]),
        "slope_stderr_pct_per_day": 100.0 * se / abs(y[0]),
        "change_pct": 100.0 * slope * float(np.ptp(x)) / abs(y[0]),
        "weights": f"the tests' {key} intervals" if known else "equal (no intervals)",
        "significant": bool(abs(slope) > q * se) if se > 0 else bool(slope != 0),
    }


def format_history(
    loop: str, rows: Sequence[Mapping[str, Any]], timezone: str | None = None
) -> str:
    """A table of :func:`history` rows, with the change of ``Kp``, ``Ku``, ``wu`` against the
    first successful row; the test's time in ``timezone`` (None: the zone of its report,
    else UTC) and the processing's in UTC, each with its zone."""
    from .._zones import local_text

    def g(x: Any) -> str:
        return "-" if x is None else f"{x:.5g}" if isinstance(x, float) else str(x)

    ok = [r for r in rows if r["status"] == "ok"]
    first = ok[0] if ok else None
    head: tuple[str, ...] = ("test at", "processed", "test", "status", "Kp", "change", "Ku")
    head += ("wu", "Pu", "Ku exact", "wu exact", "periods", "input")
    table: list[tuple[str, ...]] = [head]
    for r in rows:
        ch = r.get("Kp_change_pct")
        change = (
            "-" if ch is None else f"{ch:+.1f} %" + (" *" if r.get("Kp_change_significant") else "")
        )
        table.append(
            (
                local_text(r["recorded_at"], timezone or r.get("timezone")) or "-",
                local_text(r["processed_at"], timezone) or "-",
                g(r.get("test")),
                r["status"],
                g(r["Kp"]),
                change,
                g(r["Ku"]),
                g(r["wu"]),
                g(r["Pu"]),
                g(r.get("Ku_exact")),
                g(r.get("wu_exact")),
                g(r["periods"]),
                r["display"] + (f"  ({r['error']})" if r["error"] else ""),
            )
        )
    widths = [max(len(t[i]) for t in table) for i in range(len(head) - 1)]
    lines = [f"loop {loop}: {len(rows)} test(s) processed, {len(ok)} ok"]
    for t in table:
        lines.append(
            "  ".join(c.ljust(w) for c, w in zip(t[:-1], widths, strict=True)) + "  " + t[-1]
        )
    if first is not None and len(ok) > 1:
        last = ok[-1]
        drift = []
        for k in ("Kp", "Ku", "wu", "Ku_exact", "wu_exact"):
            a, b = first.get(k), last.get(k)
            if isinstance(a, float) and isinstance(b, float) and a != 0:
                drift.append(f"{k} {100 * (b - a) / abs(a):+.1f} %")
        if drift:
            lines.append("change, first to last ok: " + ", ".join(drift))
    if any(r.get("Kp_change_significant") for r in rows):
        lines.append("* Kp changed from the previous test by more than their 95 % intervals allow")
    trend = history_trend(rows)
    if trend is not None:
        since = trend["since_first_significant"]
        lines.append(
            f"Kp {trend['Kp_since_first_pct']:+.1f} % since the first test"
            + (
                ", beyond both intervals: the process has changed"
                if since
                else ", within the intervals"
                if since is not None
                else ""
            )
            + f"; trend over {trend['tests']} tests and "
            + count(trend["span_days"], "day", fmt=".3g")
            + " "
            f"{trend['Kp_slope_pct_per_day']:+.3g} +- {trend['Kp_slope_stderr_pct_per_day']:.2g}"
            " % a day, " + ("significant" if trend["significant"] else "not significant")
        )
        lines += _exact_trend_lines(trend)
    if ok and all(r.get("Ku_exact") is None for r in ok):
        lines.append(
            "no test has an exact ultimate point (Ku, wu are the describing function's, "
            "10-20 % low on typical plants)"
        )
    return "\n".join(lines)


def _exact_trend_lines(trend: Mapping[str, Any]) -> list[str]:
    """The trend lines of the exact ultimate point (``Ku_exact``, ``wu_exact``) of
    :func:`history_trend`."""
    lines = []
    for key in ("Ku_exact", "wu_exact"):
        tr = trend.get(key)
        if not tr:
            continue
        lines.append(
            f"{key} {tr['since_first_pct']:+.1f} % since the first test with one; trend over "
            f"{tr['tests']} tests {tr['slope_pct_per_day']:+.3g} +- "
            f"{tr['slope_stderr_pct_per_day']:.2g} % a day, "
            + ("significant" if tr["significant"] else "not significant")
        )
    return lines
