"""A report's rows of a batch summary (issue 37: the report layer, so that the batch's
summary, :func:`relayid.frames.summary_frame` and ``Report.to_frame()`` share one row function
and the report needs nothing above it): :func:`summarize`, the summary fields of one report,
:func:`report_rows`, its rows (one per relay test), :func:`summary_columns`, their columns
in the order of ``summary.csv``, and :func:`phase_of`, the entry that stands for a test (the
batch's tags and ``relayid compare`` take it too)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from ..records import Estimate
    from .document import Report, TestResult

SUMMARY_HEAD = (
    "input",
    "loop",
    "test",
    "test_start",
    "status",
    "error",
    "format",
    "tests",
    "periods",
    "Kp",
    "Ku",
    "wu",
    "Pu",
    "Ku_exact",
    "wu_exact",
    "warnings",
    "model",
    "model_method",
    "model_reason",
)


SUMMARY_TAIL = ("report", "sha256")


def recorded_at(report: Report) -> str | None:
    """When the recording was made: its first test's start, else the recording's epoch
    (None: relative times only)."""
    results = report.results()
    if results:
        st = results[0].span.start_time
        if st:
            return str(st)
    ep = report.source_info.epoch
    return str(ep) if ep else None


def _num(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


#: a model as the summary shows it: structure, method, parameters
_Chosen = tuple[str, str, Mapping[str, float | None]]


def _recommended(test: TestResult) -> tuple[_Chosen | None, str | None]:
    """The recommended model of a test entry and the reason.  A report whose ``recommended``
    is null (no model passed relayid's checks) has none: the reason says why.  Reports from
    before the trust gate (no ``recommended`` key) fall back to their first FOPDT model."""
    fits, rec = test.fits, test.recommended
    if test.refused:
        trust = test.trust
        why = (trust.reason if trust is not None else None) or "no model could be fitted"
        return None, f"no trusted model: {why}"
    if rec is not None:
        for m in fits:
            if (m.structure, m.method) == (rec.structure, rec.method):
                return (m.structure, m.method, m.params), rec.reason
        return (rec.structure, rec.method, rec.params), rec.reason
    for m in fits:
        if m.structure == "fopdt":
            return (m.structure, m.method, m.params), None
    return None, None


def phase_of(entries: Sequence[TestResult]) -> TestResult:
    """The entry that stands for a test in the summary: its (last) phase with a finite ``Kp``
    (the input-biased phase of a two-step test), else its first phase."""
    with_kp = [t for t in entries if _num(_value(t.estimates.get("Kp"))) is not None]
    return with_kp[-1] if with_kp else entries[0]


def _value(e: Estimate | None) -> float | None:
    return e.value if e is not None else None


def _test_fields(t0: TestResult) -> dict[str, Any]:
    """The summary fields of one test entry."""
    row: dict[str, Any] = {}
    est = t0.estimates
    row["periods"] = t0.periods.count
    for k in ("Kp", "Ku", "wu", "Pu"):
        row[k] = _num(_value(est.get(k)))
    kp = est.get("Kp")
    ci = kp.ci95 if kp is not None else None
    if ci is not None:
        row["Kp_ci95_low"], row["Kp_ci95_high"] = _num(ci[0]), _num(ci[1])
    row.update(_exact_fields(t0))
    row.update(_unstable_tuning(t0))
    model, reason = _recommended(t0)
    if model is None and reason:
        row["model_reason"] = reason
    if model is not None:
        row["model"], row["model_method"], params = model
        row["model_reason"] = reason
        for k, v in params.items():
            row[f"model_{k}"] = _num(v)
    return row


def _exact_fields(t0: TestResult) -> dict[str, Any]:
    """``Ku_exact``, ``wu_exact`` (the report's ``ultimate`` point: the trusted model's phase
    crossover, or the crossing of -180 deg between measured harmonics) with their 95 %
    intervals (``*_ci95_low``, ``*_ci95_high``) and ``ultimate_source`` ("model" or
    "harmonics"); all None when the report gives no exact ultimate point."""
    ult = t0.ultimate
    row: dict[str, Any] = {"Ku_exact": None, "wu_exact": None}
    if ult is None:
        return row
    row["Ku_exact"], row["wu_exact"] = _num(ult.Ku), _num(ult.wu)
    for k, ci in (("Ku", ult.Ku_ci95), ("wu", ult.wu_ci95)):
        lo, hi = (ci[0], ci[1]) if ci is not None else (None, None)
        row[f"{k}_exact_ci95_low"], row[f"{k}_exact_ci95_high"] = _num(lo), _num(hi)
    row["ultimate_source"] = "model" if ult.from_model else "harmonics"
    return row


def _unstable_tuning(t0: TestResult) -> dict[str, Any]:
    """``tuning_unstable``: the tuning rows unstable on the recommended model, each with its
    margins (absent when none is); the summary gives no settings, but never lets them pass
    unsaid."""
    from ..results import unstable_note
    from .codec import _setting_json

    tun = t0.tuning
    said = []
    for st in tun.settings if tun is not None else ():
        note = unstable_note(_setting_json(st))
        if note is not None:
            said.append(f"{st.rule} {st.controller}: {note}")
    return {"tuning_unstable": "; ".join(said)} if said else {}


def summarize(report: Report) -> dict[str, Any]:
    """The summary fields of a report: format, number of tests, and of the first test the
    periods, ``Kp`` (and its interval), ``Ku``, ``wu``, ``Pu`` (the describing function's), the
    exact ultimate point ``Ku_exact``, ``wu_exact`` with their intervals (:func:`_exact_fields`),
    the number of warnings, and the
    recommended model (``model``, ``model_method``, ``model_reason``, ``model_<param>`` for each
    of its params); and ``per_test``: those fields for every test of the recording
    (``test``, ``test_start``), in time order.  A test stands by its phase with a ``Kp`` (the
    input-biased phase of a two-step test), else its first phase."""
    results = report.results()
    row: dict[str, Any] = {"format": report.source_info.format, "tests": len(results)}
    n_warn = len(report.warnings)
    if results:
        per_test = []
        for k, entries in report.by_test().items():
            t = phase_of(entries)
            one = {
                "test": k,
                "test_start": t.span.start_time,
                "timezone": report.source_info.timezone,
                **_test_fields(t),
                "warnings": n_warn + sum(len(e.warnings) for e in entries),
            }
            per_test.append(one)
        row.update(
            {k: v for k, v in per_test[0].items() if k not in ("test", "test_start", "timezone")}
        )
        row["per_test"] = per_test
        if report.tests_found is not None:
            row["tests_found"] = report.tests_found
        return row
    row["warnings"] = n_warn
    return row


def report_rows(
    display: str,
    loop: str,
    status: str,
    error: str | None,
    fields: Mapping[str, Any],
    report: str | None,
    sha: str | None,
) -> list[dict[str, Any]]:
    """The summary rows of one input x loop: one per relay test of the recording (columns
    ``test`` and ``test_start``), or one when it has none (a failure); ``display`` is the
    input as the summary shows it, ``loop`` the loop's name."""
    base: dict[str, Any] = {"input": display, "loop": loop, "status": status, "error": error}
    per_test = fields.get("per_test") or [{}]
    rows = []
    for one in per_test:
        row = dict(base)
        row.update({k: v for k, v in fields.items() if k not in row and k != "per_test"})
        row.update({k: v for k, v in one.items() if k not in base})
        row["report"] = report
        row["sha256"] = sha
        rows.append(row)
    return rows


def summary_columns(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    cols = list(SUMMARY_HEAD)
    for r in rows:
        for k in r:
            if k not in cols and k not in SUMMARY_TAIL:
                cols.append(k)
    return cols + list(SUMMARY_TAIL)
