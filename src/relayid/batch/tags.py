"""``relayid batch --tags OUT.csv|OUT.parquet``: the results in the long (narrow) layout that
historians import -- one row per tag and time, columns ``tag``, ``time``, ``value``,
``quality``.

Each relay test of each input x loop gives the tags of :data:`TEST_TAGS` (and the recommended
model's parameters ``MODEL_<PARAM>``), named by a pattern (:data:`DEFAULT_PATTERN`,
``{loop}.RELAYID.{name}``; ``--tag-pattern`` or the config key ``tag_pattern``) and timestamped
at the test's end (UTC, ISO 8601 with its zone in the CSV; a UTC timestamp column in Parquet).
Each loop with a trend in the catalog (three tests or more) also gets ``KP_TREND`` (1: the
``Kp`` trend is significant, 0: not) and ``KP_TREND_PCT_PER_DAY`` at its latest test's end.

The quality comes from relayid's own checks: ``Bad`` for a value the report leaves null (a
``Kp`` the log cannot bound), written with an empty value; ``Uncertain`` when the test carries
a warning (``tests[].warnings``: few periods, drift, coarse sampling ...); ``Good`` otherwise.
The file is written atomically; relayid's own reader of long exports reads it back (its good
rows)."""

from __future__ import annotations

import datetime as _dt
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .._patterns import DEFAULT_PATTERN, PATTERN_FIELDS, check_pattern
from ..errors import ConfigError

if TYPE_CHECKING:
    from ..report import Report, TestResult

__all__ = [
    "DEFAULT_PATTERN",
    "PATTERN_FIELDS",
    "TEST_TAGS",
    "TagRow",
    "check_pattern",
    "check_tags_target",
    "report_tags",
    "tag_rows",
    "write_tags",
    "write_batch_tags",
]


#: the quantities of each test: tag name -> (the report's estimate, what of it)
TEST_TAGS: Mapping[str, tuple[str, str]] = {
    "KP": ("Kp", "value"),
    "KP_LO": ("Kp", "lo"),
    "KP_HI": ("Kp", "hi"),
    "KU": ("Ku", "value"),
    "KU_LO": ("Ku", "lo"),
    "KU_HI": ("Ku", "hi"),
    "WU": ("wu", "value"),
    "WU_LO": ("wu", "lo"),
    "WU_HI": ("wu", "hi"),
    "PU": ("Pu", "value"),
    "PU_LO": ("Pu", "lo"),
    "PU_HI": ("Pu", "hi"),
    "KU_EXACT": ("Ku_exact", "value"),
    "KU_EXACT_LO": ("Ku_exact", "lo"),
    "KU_EXACT_HI": ("Ku_exact", "hi"),
    "WU_EXACT": ("wu_exact", "value"),
    "WU_EXACT_LO": ("wu_exact", "lo"),
    "WU_EXACT_HI": ("wu_exact", "hi"),
}

GOOD, UNCERTAIN, BAD = "Good", "Uncertain", "Bad"


@dataclass(frozen=True)
class TagRow:
    """One row of the tag file: ``time`` is ISO 8601 in UTC with its zone (``+00:00``);
    ``value`` None (an empty cell) only with ``quality`` Bad."""

    tag: str
    time: str
    value: float | None
    quality: str


def check_tags_target(path: str) -> str:
    """The format (``"csv"`` or ``"parquet"``) of a tag file target, by its suffix.

    Raises
    ------
    ConfigError
        Another suffix, or a target relayid does not replace (a folder, a link, a device).
    """
    from .._fs import check_target

    low = path.lower()
    fmt = "csv" if low.endswith(".csv") else "parquet" if low.endswith(".parquet") else None
    if fmt is None:
        raise ConfigError(f"{path}: --tags writes OUT.csv or OUT.parquet (by the suffix)")
    check_target(path, "tag file", " such as tags.csv")
    return fmt


def _utc(iso: str | None) -> str | None:
    """An ISO 8601 time with a zone, as UTC with ``+00:00`` (None: none or naive)."""
    if not iso:
        return None
    try:
        t = _dt.datetime.fromisoformat(str(iso).replace("Z", "+00:00"))
    except ValueError:
        return None
    if t.tzinfo is None:
        return None
    return t.astimezone(_dt.timezone.utc).isoformat()


def _finite(x: Any) -> float | None:
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return None
    return float(x) if math.isfinite(x) else None


def _quantities(t: TestResult) -> dict[str, tuple[float | None, tuple[Any, Any] | None]]:
    """The report's value and 95 % interval of each quantity of :data:`TEST_TAGS`."""
    out: dict[str, tuple[float | None, tuple[Any, Any] | None]] = {}
    for k in ("Kp", "Ku", "wu", "Pu"):
        e = t.estimates.get(k)
        out[k] = (None, None) if e is None else (_finite(e.value), e.ci95)
    ult = t.ultimate
    if ult is not None:
        out["Ku_exact"] = (_finite(ult.Ku), ult.Ku_ci95)
        out["wu_exact"] = (_finite(ult.wu), ult.wu_ci95)
    return out


def _model_values(t: TestResult) -> dict[str, float | None]:
    """``MODEL_<PARAM>`` (and ``_LO``/``_HI`` where the fit gives an interval) of the
    recommended model; ``MODEL_TRUSTED`` 1 with one, 0 when relayid trusted none."""
    rec = t.recommended
    if rec is None or t.refused:
        return {"MODEL_TRUSTED": 0.0}
    out: dict[str, float | None] = {"MODEL_TRUSTED": 1.0}
    fit = next((m for m in t.fits if (m.structure, m.method) == (rec.structure, rec.method)), None)
    ci = (fit.ci95 if fit is not None else None) or {}
    for p, v in rec.params.items():
        key = "MODEL_" + p.upper()
        out[key] = _finite(v)
        if p in ci and ci[p] is not None:
            out[key + "_LO"], out[key + "_HI"] = _finite(ci[p][0]), _finite(ci[p][1])
    return out


def _test_values(t: TestResult) -> dict[str, float | None]:
    """Every tag value of one test entry (None: the report has none)."""
    q = _quantities(t)
    vals: dict[str, float | None] = {}
    for tag, (key, what) in TEST_TAGS.items():
        if key not in q:
            continue
        v, ci = q[key]
        if what == "value":
            vals[tag] = v
        else:
            vals[tag] = None if ci is None else _finite(ci[0] if what == "lo" else ci[1])
    vals["PERIODS"] = float(t.periods.count)
    vals.update(_model_values(t))
    return vals


def report_tags(
    report: Report, loop: str, pattern: str = DEFAULT_PATTERN, input_stem: str = ""
) -> tuple[list[TagRow], list[int]]:
    """The tag rows of one report (one loop) and the tests left out for want of an absolute
    end time (a recording with relative times only)."""
    from ..report.rows import phase_of

    rows: list[TagRow] = []
    no_time: list[int] = []
    for k, entries in report.by_test().items():
        t = phase_of(entries)
        ends = [u for u in (_utc(e.span.end_time) for e in entries) if u is not None]
        if not ends:
            no_time.append(k)
            continue
        when = max(ends, key=lambda s: _dt.datetime.fromisoformat(s))
        warned = any(e.warnings for e in entries)
        for name, v in _test_values(t).items():
            quality = BAD if v is None else UNCERTAIN if warned else GOOD
            if name == "MODEL_TRUSTED":
                quality = GOOD  # the flag itself is sure
            tag = pattern.format(loop=loop, name=name, input=input_stem, test=k)
            rows.append(TagRow(tag, when, v, quality))
    return rows, no_time


def trend_tags(loop: str, catalog: str, when: str, pattern: str) -> list[TagRow]:
    """``KP_TREND`` (1 significant, 0 not) and ``KP_TREND_PCT_PER_DAY`` of ``loop``'s history
    in the catalog at ``catalog``, at ``when`` (none: fewer than three tests)."""
    from .history import history, history_trend

    try:
        tr = history_trend(history(loop, catalog))
    except Exception:  # noqa: BLE001 - no catalog, no loop: no trend
        return []
    if tr is None:
        return []
    out = [
        TagRow(
            pattern.format(loop=loop, name="KP_TREND", input="", test=""),
            when,
            1.0 if tr["significant"] else 0.0,
            GOOD,
        )
    ]
    slope = _finite(tr.get("Kp_slope_pct_per_day"))
    name = pattern.format(loop=loop, name="KP_TREND_PCT_PER_DAY", input="", test="")
    out.append(TagRow(name, when, slope, GOOD if slope is not None else BAD))
    return out


def _first_per_key(rows: Iterable[TagRow]) -> list[TagRow]:
    """One row per (tag, time), the first given, sorted by tag then time (the same test read
    from two inputs -- a CSV and its Parquet copy -- would be two values at one instant)."""
    seen: dict[tuple[str, str], TagRow] = {}
    for r in rows:
        seen.setdefault((r.tag, r.time), r)
    return sorted(seen.values(), key=lambda r: (r.tag, _dt.datetime.fromisoformat(r.time)))


def tag_rows(
    summary: Sequence[Mapping[str, Any]],
    out: str,
    patterns: Mapping[str, str] | None = None,
    default_pattern: str = DEFAULT_PATTERN,
) -> tuple[list[TagRow], list[str]]:
    """The tag rows of a batch's summary rows (``BatchResult.rows``; their reports under
    ``out``) and notes on what was left out.  ``patterns``: a loop's own naming pattern."""
    from ..report import read_report

    patterns = patterns or {}
    rows: list[TagRow] = []
    notes: list[str] = []
    done: set[tuple[str, str]] = set()
    last: dict[str, str] = {}
    for r in summary:
        loop, rep = str(r.get("loop")), r.get("report")
        if r.get("status") not in ("ok", "skipped") or not rep or (loop, rep) in done:
            continue
        done.add((loop, rep))
        try:
            report, _ = read_report(os.path.join(out, rep))
        except Exception as err:  # noqa: BLE001 - one unreadable report: a note, not a stop
            notes.append(f"{rep}: no tags ({err})")
            continue
        stem = os.path.splitext(os.path.basename(str(r.get("input") or "")))[0]
        pat = patterns.get(loop, default_pattern)
        these, no_time = report_tags(report, loop, pat, stem)
        if no_time:
            notes.append(f"{r.get('input')}: no tags for test(s) {no_time} (no absolute time)")
        rows += these
        for t in these:
            if loop not in last or _dt.datetime.fromisoformat(t.time) > _dt.datetime.fromisoformat(
                last[loop]
            ):
                last[loop] = t.time
    for loop, when in last.items():
        rows += trend_tags(loop, out, when, patterns.get(loop, default_pattern))
    return _first_per_key(rows), notes


def write_tags(path: str, rows: Sequence[TagRow]) -> None:
    """The tag file at ``path`` (``.csv`` or ``.parquet`` by its suffix), atomically."""
    from .._fs import atomic_write, atomic_write_text

    fmt = check_tags_target(path)
    if fmt == "csv":
        import csv
        import io

        from .summary import csv_cell

        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["tag", "time", "value", "quality"])
        for r in rows:
            w.writerow([csv_cell(r.tag), r.time, csv_cell(r.value), r.quality])
        atomic_write_text(path, buf.getvalue())
        return
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table(
        {
            "tag": pa.array([r.tag for r in rows], pa.string()),
            "time": pa.array(
                [_dt.datetime.fromisoformat(r.time) for r in rows], pa.timestamp("us", tz="UTC")
            ),
            "value": pa.array([r.value for r in rows], pa.float64()),
            "quality": pa.array([r.quality for r in rows], pa.string()),
        }
    )
    atomic_write(path, lambda tmp: pq.write_table(table, tmp))


def write_batch_tags(
    path: str,
    summary: Sequence[Mapping[str, Any]],
    out: str,
    config: Any = None,
    pattern: str | None = None,
) -> tuple[int, list[str]]:
    """The tag file of a batch: ``summary`` (``BatchResult.rows``) and the reports and catalog
    in ``out``; each loop named by ``pattern`` when given, else its config key
    ``tag_pattern``, else :data:`DEFAULT_PATTERN`.  Returns the rows written and notes.

    Raises
    ------
    ConfigError
        A bad pattern or target.
    """
    from ..config import BatchConfig, default_config, load_config

    if pattern is not None:
        msg = check_pattern(pattern)
        if msg:
            raise ConfigError(msg)
    cfg = config if isinstance(config, BatchConfig) else None
    if cfg is None:
        cfg = load_config(config) if config is not None else default_config()
    patterns = {}
    for spec in cfg.loops:
        own = getattr(spec, "tag_pattern", None)
        if own and spec.name not in patterns:
            patterns[spec.name] = own
    if pattern is not None:
        patterns = {}
    rows, notes = tag_rows(summary, out, patterns, pattern or DEFAULT_PATTERN)
    try:
        write_tags(path, rows)
    except OSError as err:
        raise ConfigError(f"{path}: cannot write the tag file ({err.strerror or err})") from None
    return len(rows), notes
