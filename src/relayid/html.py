"""Post-mortem pages: one self-contained HTML file per report, and a batch's index (issue 17).

:func:`write_page` writes a report as one HTML file that needs nothing else: no network, no
scripts, no external fonts or stylesheets (one inline ``<style>``), the post-mortem figure of
:mod:`relayid.plot` inline as SVG (without matplotlib the page says so and has no figure).  It
holds the key numbers, the recommendation and its reason (or relayid's refusal, as the report
states it), the estimates with their 95 % intervals, the periods, the models with relayid's
checks, the tuning with its margins, the warnings, and the source: the inputs' SHA-256, the
relayid version and the report schema.  It reads on a phone (tables scroll sideways in their
own box) and prints (``@media print``).

:func:`write_batch_html` writes ``index.html`` in a batch's output folder: one row per input x
loop x test of the summary (status, ``Kp``, ``Ku``, ``wu``, the recommended model, the
warnings, a link to the test on its report's page) and, per loop, a small SVG trend of ``Kp``
and ``Ku`` over the loop's history in the catalog; each report's page is written next to it
(``reports/<name>.html``).

Every number comes from the :class:`~relayid.report.Report` through its accessors (the frames
of :mod:`relayid.frames`, :meth:`~relayid.report.Report.models`), printed by :func:`fmt` (five
significant digits, as the terminal summary); every text from the report is HTML-escaped.
Files are written atomically (:mod:`relayid._fs`).  pandas and matplotlib are imported inside
the functions.
"""

from __future__ import annotations

import html as _html
import math
import numbers
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any
from urllib.parse import quote

from ._fs import atomic_write_text, check_target
from ._version import __version__
from ._words import count
from ._zones import local_text, zone_name
from .errors import ConfigError, MissingExtraError, RelayIdError
from .report import SCHEMA, Report, TestResult, read_report, read_source

if TYPE_CHECKING:  # pragma: no cover
    from .records import Recording
    from .results import TrustCheck

__all__ = [
    "DIGITS",
    "BatchPages",
    "batch_page",
    "check_page_target",
    "page_rel",
    "figure_svgs",
    "fmt",
    "index_html",
    "page_html",
    "trend_svg",
    "write_batch_html",
    "write_page",
]

#: significant digits of the numbers on a page (as ``relayid analyze``'s summary)
DIGITS = 5

_NO_MPL = "The figure is not included: matplotlib is not installed (pip install 'relayid[plot]')."

# ----------------------------------------------------------------------------- text helpers


class _Raw(str):
    """HTML that is inserted as it is (already escaped or built here)."""


def _safe(s: str) -> str:
    """Lone surrogates (a file name's undecodable bytes) as U+FFFD: the page stays UTF-8."""
    return s.encode("utf-8", "surrogateescape").decode("utf-8", "replace")


def esc(x: Any) -> _Raw:
    """``x`` as text, HTML-escaped (quotes too)."""
    if isinstance(x, _Raw):
        return x
    return _Raw(_html.escape(_safe(str(x)), quote=True))


def _missing(x: Any) -> bool:
    if x is None:
        return True
    if isinstance(x, numbers.Real) and not isinstance(x, numbers.Integral):
        return not math.isfinite(float(x))
    return type(x).__name__ in ("NAType", "NaTType")


def fmt(x: Any, digits: int = DIGITS) -> str:
    """A number as the pages print it: floats to ``digits`` significant digits
    (``f"{x:.5g}"``), integers as they are, a missing or non-finite number as an en dash."""
    if _missing(x):
        return "\u2013"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, numbers.Integral):
        return str(int(x))
    if isinstance(x, numbers.Real):
        return f"{float(x):.{digits}g}"
    return _safe(str(x))


def _num(x: Any, digits: int = DIGITS) -> _Raw:
    return esc(fmt(x, digits))


def _interval(lo: Any, hi: Any) -> _Raw:
    if _missing(lo) or _missing(hi):
        return _Raw("")
    return esc(f"[{fmt(lo)}, {fmt(hi)}]")


def _pct(x: Any) -> str:
    return "\u2013" if _missing(x) else f"{100 * float(x):.3g} %"


def _text(x: Any) -> str:
    """A text cell: missing values empty."""
    return "" if _missing(x) else _safe(str(x))


def _table(
    head: Sequence[str],
    rows: Iterable[Sequence[Any]],
    *,
    numeric: Iterable[int] = (),
    wide: Iterable[int] = (),
    cls: str = "",
    caption: str | None = None,
) -> str:
    """A table in a box that scrolls sideways on a narrow screen: cells do not wrap, except
    the ``wide`` (text) columns; ``numeric`` columns are right-aligned.  Cells are escaped
    unless they are :class:`_Raw`."""
    nums, texts = set(numeric), set(wide)
    out = ['<div class="scroll">', f'<table class="{esc(cls)}">' if cls else "<table>"]
    if caption:
        out.append(f"<caption>{esc(caption)}</caption>")
    out.append(
        "<thead><tr>"
        + "".join(f'<th scope="col"{_cl(i, nums, texts)}>{esc(h)}</th>' for i, h in enumerate(head))
        + "</tr></thead><tbody>"
    )
    for r in rows:
        out.append(
            "<tr>"
            + "".join(f"<td{_cl(i, nums, texts)}>{esc(c)}</td>" for i, c in enumerate(r))
            + "</tr>"
        )
    out.append("</tbody></table></div>")
    return "\n".join(out)


def _cl(i: int, nums: set[int], texts: set[int]) -> str:
    return ' class="n"' if i in nums else ' class="w"' if i in texts else ""


_CSS = """
:root { color-scheme: light; --ink: #1b1b1b; --muted: #5b5b5b; --line: #dcdcdc;
  --ok: #17692b; --bad: #a4161a; --okbg: #eef7f0; --badbg: #fbeeee; --warnbg: #fff7e0; }
* { box-sizing: border-box; }
html { -webkit-text-size-adjust: 100%; text-size-adjust: 100%; }
body { margin: 0; color: var(--ink); background: #fff; overflow-wrap: anywhere;
  font: 15px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif; }
main { max-width: 75rem; margin: 0 auto; padding: 1rem 1.25rem 2rem; }
h1 { font-size: 1.45rem; margin: 0.2rem 0 0.3rem; }
h2 { font-size: 1.2rem; margin: 1.8rem 0 0.5rem; padding-bottom: 0.2rem;
  border-bottom: 2px solid var(--line); }
h3 { font-size: 1rem; margin: 1.2rem 0 0.4rem; }
p { margin: 0.35rem 0; }
.muted, caption { color: var(--muted); }
caption { text-align: left; font-size: 0.9em; padding: 0.2rem 0; }
code, .mono { font-family: ui-monospace, "DejaVu Sans Mono", Menlo, Consolas, monospace;
  font-size: 0.92em; word-break: break-all; }
.scroll { overflow-x: auto; max-width: 100%; margin: 0.3rem 0 0.6rem; }
table { border-collapse: collapse; font-variant-numeric: tabular-nums; }
th, td { padding: 0.25rem 0.55rem; border-bottom: 1px solid var(--line); text-align: left;
  vertical-align: top; overflow-wrap: normal; white-space: nowrap; }
td.w { white-space: normal; min-width: 15rem; overflow-wrap: anywhere; }
th { font-weight: 600; background: #f6f6f6; white-space: nowrap; }
td.n, th.n { text-align: right; white-space: nowrap; }
table.kv th { background: none; }
dl.key { display: flex; flex-wrap: wrap; gap: 0.5rem; margin: 0.6rem 0; }
dl.key div { border: 1px solid var(--line); border-radius: 6px; padding: 0.35rem 0.7rem;
  min-width: 8.5rem; }
dl.key dt { font-size: 0.85em; color: var(--muted); }
dl.key dd { margin: 0; font-size: 1.25rem; font-variant-numeric: tabular-nums; }
.box { border-left: 4px solid; padding: 0.45rem 0.8rem; margin: 0.6rem 0; border-radius: 2px; }
.box.ok { border-color: var(--ok); background: var(--okbg); }
.box.refused { border-color: var(--bad); background: var(--badbg); }
.box.note { border-color: #b58a00; background: var(--warnbg); }
.pass { color: var(--ok); font-weight: 600; }
.fail { color: var(--bad); font-weight: 600; }
ul.warnings { padding-left: 1.2rem; margin: 0.3rem 0; }
ul.warnings li { margin: 0.2rem 0; }
figure { margin: 0.6rem 0; }
figure svg { display: block; width: 100%; height: auto; max-width: 68rem; }
figure svg * { stroke-linejoin: round; stroke-linecap: butt; }
svg.trend { display: inline-block; vertical-align: middle; }
footer { margin-top: 2rem; font-size: 0.85em; color: var(--muted); }
a { color: #0b57a4; }
@media (max-width: 40rem) {
  body { font-size: 14px; }
  main { padding: 0.6rem 0.7rem 1.5rem; }
  dl.key div { min-width: 45%; }
  figure { overflow-x: auto; }
  figure svg { min-width: 46rem; }
}
@media print {
  body { font-size: 9.5pt; }
  main { max-width: none; padding: 0; }
  .scroll { overflow: visible; }
  a { color: inherit; text-decoration: none; }
  section.test + section.test { break-before: page; }
  figure, dl.key, .box, tr { break-inside: avoid; }
  h2, h3 { break-after: avoid; }
  th { background: none; }
}
"""


def _document(title: str, body: Sequence[str]) -> str:
    return "\n".join(
        [
            "<!DOCTYPE html>",
            '<html lang="en">',
            "<head>",
            '<meta charset="utf-8">',
            '<meta name="viewport" content="width=device-width, initial-scale=1">',
            f'<meta name="generator" content="relayid {esc(__version__)}">',
            f"<title>{esc(title)}</title>",
            f"<style>{_CSS}</style>",
            "</head>",
            "<body>",
            "<main>",
            *body,
            "</main>",
            "</body>",
            "</html>",
            "",
        ]
    )


# ----------------------------------------------------------------------------- the figure

_PROLOG = re.compile(r"\A.*?(?=<svg\b)", re.S)
_METADATA = re.compile(r"<metadata>.*?</metadata>\s*", re.S)
_SIZE = re.compile(r'\s(?:width|height)="[^"]*"')
_SVG_STYLE = re.compile(r"<style[^>]*>.*?</style>\s*", re.S)


def _inline_svg(svg: str, label: str) -> str:
    """matplotlib's SVG document as an element of the page: no XML prolog or DOCTYPE, no RDF
    metadata, scaled by CSS (width/height off the root, its viewBox kept), and no ``<style>``
    of its own (in HTML a style sheet applies to the whole page: the page's CSS has its rule,
    ``* {stroke-linejoin: round; stroke-linecap: butt}``, for the figure only)."""
    svg = _METADATA.sub("", _PROLOG.sub("", svg, count=1), count=1)
    svg = _SVG_STYLE.sub("", svg)
    head_end = svg.index(">")
    root = _SIZE.sub("", svg[:head_end])
    return f'{root} role="img" aria-label="{esc(label)}"{svg[head_end:]}'


def figure_svgs(report: Report, recording: Recording, *, loop: str | None = None) -> list[str]:
    """The post-mortem figures of ``report`` (one per test entry, drawn by
    :func:`relayid.plot.make_figures`) as inline ``<svg>`` elements (text as text).

    Raises
    ------
    MissingExtraError
        matplotlib is not installed.
    """
    import io

    from .plot import make_figures, require_matplotlib

    mpl = require_matplotlib()
    figs = make_figures(report, recording, loop=loop)
    out = []
    for i, f in enumerate(figs):
        buf = io.StringIO()
        with mpl.rc_context({"svg.fonttype": "none", "svg.hashsalt": f"relayid-{i}"}):
            f.savefig(buf, format="svg", metadata={"Creator": "relayid", "Date": None})
        out.append(_inline_svg(buf.getvalue(), f"post-mortem figure of test entry {i}"))
    return out


# ----------------------------------------------------------------------------- the page


def _records(df: Any) -> list[dict[str, Any]]:
    """A DataFrame's rows as dicts (pandas' missing values as None)."""
    rows: list[dict[str, Any]] = df.to_dict("records")
    return [{k: (None if _missing(v) else v) for k, v in r.items()} for r in rows]


def _source_section(report: Report, version: str, schema: str) -> list[str]:
    src = report.source_info
    rows: list[tuple[str, Any]] = [
        ("file", _Raw(f"<code>{esc(src.path)}</code>")),
        ("format", _text(src.format)),
    ]
    for role, what in (("u", "controller output"), ("y", "measurement"), ("sp", "setpoint")):
        name = src.signals.get(role)
        if name is not None:
            n = src.samples.get(role)
            extra = f" ({fmt(n)} samples)" if n is not None else ""
            rows.append((f"{role}, {what}", _Raw(f"<code>{esc(name)}</code>{esc(extra)}")))
    if src.epoch:
        rows.append(("time zero", _text(local_text(src.epoch, src.timezone))))
        rows.append(("times shown in", _text(zone_name(src.timezone))))
    rows.append(("input SHA-256", _Raw(f"<code>{esc(src.sha256 or 'none')}</code>")))
    rows.append(("relayid version", version))
    rows.append(("report schema", _Raw(f"<code>{esc(schema)}</code>")))
    rows.append(
        (
            "relay tests",
            f"{report.n_found} found, {report.n_analysed} analysed "
            f"({count(len(report.tests), 'entry', 'entries')})",
        )
    )
    body = "\n".join(f'<tr><th scope="row">{esc(k)}</th><td>{esc(v)}</td></tr>' for k, v in rows)
    out = [
        '<section id="source">',
        "<h2>Source</h2>",
        f'<div class="scroll"><table class="kv"><tbody>\n{body}\n</tbody></table></div>',
    ]
    rejected = report.rejected()
    if rejected:
        out.append(
            _table(
                ("test", "start [s]", "end [s]", "start time", "why it was not analysed"),
                (
                    (
                        fmt(r.index),
                        fmt(r.start),
                        fmt(r.end),
                        _text(local_text(r.start_time, src.timezone)),
                        _text(r.reason),
                    )
                    for r in rejected
                ),
                numeric=(0, 1, 2),
                wide=(4,),
                caption="Relay-like stretches that were not analysed",
            )
        )
    out.append("</section>")
    return out


def _recording_warnings(report: Report) -> list[str]:
    rows = [w for w in _records(report.warnings_frame()) if w["scope"] == "recording"]
    if not rows:
        return []
    return [
        '<section id="recording-warnings">',
        "<h2>Warnings about the recording</h2>",
        _warnings_list(rows),
        "</section>",
    ]


def _warnings_list(rows: Sequence[Mapping[str, Any]]) -> str:
    if not rows:
        return '<p class="muted">None.</p>'
    items = "\n".join(
        f"<li><code>{esc(w.get('code'))}</code>: {esc(w.get('message'))}</li>" for w in rows
    )
    return f'<ul class="warnings">\n{items}\n</ul>'


def _params(params: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={fmt(v)}" for k, v in params.items())


def _test_id(tr: TestResult) -> str:
    return f"test-{tr.test_id}-phase-{tr.phase}"


def _key_numbers(est: Mapping[str, Mapping[str, Any]]) -> str:
    items: list[tuple[str, str, Mapping[str, Any]]] = []
    if "Kp" in est:
        items.append(("Kp", "steady-state gain Kp", est["Kp"]))
    method = ""
    for name in ("Ku", "wu"):
        if f"{name}_exact" in est and not _missing(est[f"{name}_exact"].get("value")):
            items.append((name, f"{name}, ultimate point", est[f"{name}_exact"]))
            method = _text(est[f"{name}_exact"].get("method"))
        elif name in est:
            items.append((name, f"{name}, describing function", est[name]))
    cells = []
    for key, label, e in items:
        unit = _text(e.get("unit"))
        cells.append(
            f"<div><dt>{esc(label)}</dt>"
            f'<dd><span data-key="{esc(key)}">{_num(e.get("value"))}</span>'
            + (f' <span class="muted">{esc(unit)}</span>' if unit else "")
            + "</dd></div>"
        )
    if not cells:
        return ""
    how = (
        f'<p class="muted">The ultimate point: {esc(method)}.</p>'
        if method
        else '<p class="muted" data-key="no-exact-ultimate">No trusted exact ultimate point: '
        "Ku and wu are the describing function's (the paper's approximation, 10-20 % low "
        "on typical plants).</p>"
        if "Ku" in est
        else ""
    )
    return '<dl class="key">' + "".join(cells) + "</dl>" + how


def _recommendation(tr: TestResult, model: Any) -> str:
    """What the report says: the recommended model and the reason, or the refusal."""
    rec = tr.recommended
    if rec is not None:
        name = f"{rec.structure} ({rec.method})"
        params = model.params if model is not None else rec.params
        return (
            '<div class="box ok"><p><b>Recommended model:</b> '
            f'<span data-key="recommended">{esc(name)}</span>, {esc(_params(params))}</p>'
            + (f"<p>Why: {esc(rec.reason)}</p>" if rec.reason else "")
            + "</div>"
        )
    if not tr.refused:
        return '<p class="box note">This report has no recommendation field.</p>'
    trust = tr.trust
    why = (trust.reason if trust is not None else None) or "no model could be fitted"
    return (
        '<div class="box refused"><p><b>No model is recommended</b>: none passes '
        "relayid's own checks, and the report gives no model-based tuning.</p>"
        f"<p>Why: {esc(why)}</p></div>"
    )


def _checks(tr: TestResult) -> dict[tuple[str, str], TrustCheck]:
    trust = tr.trust
    return {(c.structure, c.method): c for c in (trust.candidates if trust is not None else ())}


def _check_cell(c: TrustCheck | None) -> _Raw:
    if c is None:
        return _Raw('<span class="muted">not checked</span>')
    parts = []
    for label, ok, err in (
        ("replay", c.replay_ok, c.replay_worst_rel_error),
        ("fundamental", c.fundamental_ok, c.fundamental_rel_error),
    ):
        parts.append(
            f'{label} <span class="{"pass" if ok else "fail"}">{"pass" if ok else "fail"}'
            f"</span>" + (f" ({esc(_pct(err))})" if not _missing(err) else "")
        )
    verdict = "" if c.trusted else f"<br>{esc(c.reason)}"
    return _Raw("; ".join(parts) + verdict)


def _models_table(tr: TestResult) -> str:
    models = tr.models()
    if not models:
        return '<p class="muted">No model was fitted.</p>'
    checks = _checks(tr)
    rows = []
    for m in models:
        q = m.fit_quality or {}
        rows.append(
            (
                _Raw(f"<b>{esc(m.structure)}</b>") if m.recommended else m.structure,
                m.method,
                "recommended" if m.recommended else "",
                _params(m.params),
                fmt(q.get("fit_percent"), 4) if q.get("fit_percent") is not None else "",
                _check_cell(checks.get((m.structure, m.method))),
            )
        )
    return _table(
        ("structure", "method", "", "parameters", "fit [%]", "relayid's checks"),
        rows,
        numeric=(4,),
        wide=(5,),
        caption="Fits: atv and frequency (the paper's and the exact frequency points), "
        "output-error (simulated on the logged u). Checks: the replay of the relay test "
        "(period and amplitude) and the measured fundamental, for the candidates relayid "
        "tried in its order of preference.",
    )


def _estimates_table(est_rows: Sequence[Mapping[str, Any]]) -> str:
    return _table(
        ("estimate", "value", "95 % interval", "unit", "method", "periods"),
        (
            (
                r["estimate"],
                _num(r["value"]),
                _interval(r["ci95_low"], r["ci95_high"]),
                _text(r["unit"]),
                _text(r["method"]),
                fmt(r["n_periods"]) if r["n_periods"] is not None else "",
            )
            for r in est_rows
        ),
        numeric=(1, 5),
        wide=(4,),
    )


def _periods_section(tr: TestResult) -> list[str]:
    per = tr.periods
    rows = _records(tr.periods_frame())
    used = [r for r in rows if r["used"]]
    left = [r for r in rows if not r["used"]]
    out = [
        f"<p>{fmt(per.count)} settled periods used (each from a "
        f"{esc(_text(per.starts_on) or '?')} switch to the next), {len(left)} "
        "stretch(es) left out.</p>"
    ]
    need = tr.periods_needed
    if need:
        out.append(
            _table(
                ("estimate", "periods for \u00b15 %", "periods for \u00b11 %"),
                (
                    (k, fmt(v.get("pm5pct")), fmt(v.get("pm1pct")))
                    for k, v in need.items()
                    if isinstance(v, Mapping)
                ),
                numeric=(1, 2),
                caption="Periods needed for a 95 % interval of \u00b15 % and \u00b11 %",
            )
        )
    if rows:
        out.append(
            _table(
                ("period", "start [s]", "end [s]", "used", "Pu [s]", "Ku", "Kp", "reason"),
                (
                    (
                        fmt(r["index"]),
                        fmt(r["start_s"]),
                        fmt(r["end_s"]),
                        "yes" if r["used"] else "no",
                        fmt(r.get("Pu")),
                        fmt(r.get("Ku")),
                        fmt(r.get("Kp")),
                        _text(r.get("reason")),
                    )
                    for r in used + left
                ),
                numeric=(0, 1, 2, 4, 5, 6),
                wide=(7,),
                caption="Each period alone (Ku, Kp of that period), and what was left out",
            )
        )
    return out


def _tuning_section(tr: TestResult) -> list[str]:
    rows = _records(tr.tuning_frame())
    if not rows:
        return []
    tun = tr.tuning
    out = ["<h3>Tuning</h3>"]
    point = _text(tun.ultimate_point) if tun is not None else ""
    if point.startswith("the describing"):
        out.append(
            '<p class="box note">The ultimate-point rules use the describing-function '
            "ultimate point (no trusted exact one): the paper's approximation, 10-20 % off Ku "
            "on typical plants.</p>"
        )
    elif point:
        out.append(f'<p class="muted">The ultimate-point rules use {esc(point)}.</p>')
    if tun is not None and tun.form:
        out.append(
            f'<p class="muted">Controller form: {esc(_form_said(tun.form, tun.form_name))}; '
            "the series and parallel forms and Kc in %/%: <code>relayid tune</code>.</p>"
        )
    from .results import unstable_note

    notes = [unstable_note(r) for r in rows]
    bad = [
        f"{_text(r.get('rule'))} {_text(r.get('controller'))}"
        for r, n in zip(rows, notes, strict=True)
        if n
    ]
    if bad:
        out.append(
            '<p class="box refused">Unstable on the recommended model, do not use: '
            f"{esc(', '.join(bad))} (marked in the table).</p>"
        )
    out.append(
        _table(
            (
                "rule",
                "controller",
                "from",
                "Kc",
                "Ti [s]",
                "Td [s]",
                "GM",
                "PM [deg]",
                "Ms",
                "stable",
                "note",
            ),
            (
                (
                    _text(r.get("rule")),
                    _text(r.get("controller")),
                    _text(r.get("source")),
                    fmt(r.get("Kc"), 4),
                    fmt(r.get("Ti_s"), 4),
                    fmt(r.get("Td_s"), 4),
                    fmt(r.get("gain_margin"), 3),
                    fmt(r.get("phase_margin_deg"), 3),
                    fmt(r.get("Ms"), 3),
                    fmt(r.get("stable")),
                    "; ".join(x for x in (n, _text(r.get("note"))) if x),
                )
                for r, n in zip(rows, notes, strict=True)
            ),
            numeric=(3, 4, 5, 6, 7, 8),
            wide=(10,),
            caption="Margins of each setting on the model it rests on (GM gain margin, PM "
            "phase margin, Ms peak sensitivity)",
        )
    )
    return out


def _test_section(report: Report, i: int, figure: str | None, figure_note: str | None) -> list[str]:
    tr = report.test(i)
    k, ph = tr.test_id, tr.phase
    first_of_test = all(r.test_id != k for r in report.results()[:i])
    anchor = f'<span id="test-{k}"></span>' if first_of_test else ""
    relay, win = tr.relay, tr.span
    zone = report.source_info.timezone
    est_rows = _records(tr.estimates_frame())
    est = {str(r["estimate"]): r for r in est_rows}
    model = tr.recommended_model()
    out = [
        f'<section class="test" id="{_test_id(tr)}">{anchor}',
        f"<h2>Test {k}, phase {ph}</h2>",
        f"<p>{esc(_text(relay.kind))} relay, h = {fmt(relay.h)}, "
        f"\u03b4<sub>i</sub> = {fmt(relay.delta_i)}, "
        f"\u03b4<sub>o</sub> = {fmt(relay.delta_o)}; baseline u0 = "
        f"{fmt(relay.u0)}, y0 = {fmt(relay.y0)} "
        f"({esc(_text(relay.baseline_source))}); window {fmt(win.start_s)} to "
        f"{fmt(win.end_s)} s"
        + (
            f" ({esc(_text(local_text(win.start_time, zone)))} to "
            f"{esc(_text(local_text(win.end_time, zone)))})"
            if win.start_time
            else ""
        )
        + ".</p>",
        _key_numbers(est),
        _recommendation(tr, model),
    ]
    if figure is not None:
        out.append(f"<figure>{figure}</figure>")
    elif figure_note:
        out.append(f'<p class="box note">{esc(figure_note)}</p>')
    out += ["<h3>Estimates</h3>", _estimates_table(est_rows)]
    out += ["<h3>Periods</h3>", *_periods_section(tr)]
    out += ["<h3>Models</h3>", _models_table(tr)]
    out += _tuning_section(tr)
    out += ["<h3>Warnings</h3>", _warnings_list(_records(tr.warnings_frame()))]
    out.append("</section>")
    return out


def page_html(
    report: Report,
    *,
    figures: Sequence[str] | None = None,
    figure_note: str | None = None,
    relayid_version: str | None = None,
    schema: str | None = None,
    back: tuple[str, str] | None = None,
) -> str:
    """The post-mortem page of ``report`` as one HTML document (see the module doc).

    Parameters
    ----------
    figures : inline ``<svg>`` elements, one per test entry (:func:`figure_svgs`); None: no
        figure, and ``figure_note`` says why
    relayid_version, schema : of the report (default: this relayid's; a report read back from
        a file passes its own)
    back : ``(href, text)`` of a link back (the batch index)
    """
    d_version = relayid_version or __version__
    d_schema = schema or SCHEMA
    path = _text(report.source_info.path)
    body = [
        "<header>",
        f'<p class="muted"><a href="{esc(back[0])}">{esc(back[1])}</a></p>' if back else "",
        "<h1>Relay test post-mortem</h1>",
        f"<p><code>{esc(path)}</code> \u00b7 relayid {esc(d_version)}</p>",
        "</header>",
    ]
    body += _recording_warnings(report)
    results = report.results()
    if not results:
        body.append('<p class="box refused">The report holds no analysed relay test.</p>')
    for i in range(len(results)):
        fig = figures[i] if figures is not None and i < len(figures) else None
        body += _test_section(report, i, fig, None if fig is not None else figure_note)
    body += _source_section(report, d_version, d_schema)
    body.append(
        f"<footer>Made by relayid {esc(__version__)} from a report of relayid "
        f"{esc(d_version)} (schema <code>{esc(d_schema)}</code>). Numbers to "
        f"{DIGITS} significant digits; the JSON report holds them in full.</footer>"
    )
    return _document(f"relayid post-mortem: {path}", [b for b in body if b])


def check_page_target(path: str | os.PathLike[str]) -> None:
    """Refuse a page target relayid must not replace: a folder, a symlink, a device or a FIFO.

    Raises
    ------
    ConfigError
        One line naming the path and the reason.
    """
    check_target(path, "page", " (e.g. report.html)")


def _figures_or_note(
    report: Report, recording: Recording | None, loop: str | None
) -> tuple[list[str] | None, str | None]:
    if recording is None:
        return None, "The figure is not included: the recording was not given."
    try:
        return figure_svgs(report, recording, loop=loop), None
    except MissingExtraError:
        return None, _NO_MPL
    except (KeyError, TypeError, ValueError, IndexError, ArithmeticError, RelayIdError) as err:
        return None, f"The figure could not be drawn: {' '.join(str(err).split())}"


def write_page(
    report: Report,
    path: str | os.PathLike[str],
    *,
    recording: Recording | None = None,
    loop: str | None = None,
    relayid_version: str | None = None,
    schema: str | None = None,
    back: tuple[str, str] | None = None,
    no_figure: str | None = None,
) -> str:
    """Write the post-mortem page of ``report`` to ``path`` (atomically: the page is rendered
    in full, written to a temporary file in the same folder and renamed over ``path``).  The
    figure is drawn from ``recording`` when matplotlib is installed; otherwise the page says
    why there is none (``no_figure``: what it says when ``recording`` is None).  Returns the
    path.

    Raises
    ------
    ConfigError
        ``path`` is a folder, a symlink or not a regular file, or cannot be written.
    """
    p = os.fspath(path)
    check_page_target(p)
    figures: list[str] | None = None
    note: str | None = no_figure
    if recording is not None or no_figure is None:
        figures, note = _figures_or_note(report, recording, loop)
    text = page_html(
        report,
        figures=figures,
        figure_note=note,
        relayid_version=relayid_version,
        schema=schema,
        back=back,
    )
    try:
        atomic_write_text(p, text)
    except OSError as err:
        raise ConfigError(f"{p}: cannot write the page ({err.strerror or err})") from None
    return p


# ----------------------------------------------------------------------------- the batch index


#: a trend's scale spans at least this fraction of its values' size: a 0.1 % change is a
#: small step, not a cliff from the bottom of the box to its top
TREND_MIN_SPAN = 0.02


def _trend_scale(lo: float, hi: float) -> tuple[float, float]:
    """The bottom and top of a trend's scale: the values' range, widened about its middle to
    :data:`TREND_MIN_SPAN` of their size when narrower (``(-1, 1)`` for values all 0)."""
    need = TREND_MIN_SPAN * max(abs(lo), abs(hi))
    if hi - lo < need:
        mid = 0.5 * (lo + hi)
        lo, hi = mid - 0.5 * need, mid + 0.5 * need
    if hi == lo:
        lo, hi = lo - 1.0, hi + 1.0
    return lo, hi


def trend_svg(values: Sequence[Any], label: str, *, width: int = 210, height: int = 40) -> str:
    """A small inline SVG line of ``values`` (oldest first; missing ones skipped) with a value
    axis: the bottom and top of its scale written at the left, the scale at least
    :data:`TREND_MIN_SPAN` of the values' size (so that 1.000 to 1.001 shows as the 0.1 % it
    is); an empty string when there is no finite value."""
    pts = [(i, float(v)) for i, v in enumerate(values) if not _missing(v)]
    if not pts:
        return ""
    lo = min(v for _i, v in pts)
    hi = max(v for _i, v in pts)
    bottom, top = _trend_scale(lo, hi)
    n = max(len(values) - 1, 1)
    pad, left = 5.0, 50.0  # the axis labels take the left 50 px

    def xy(i: int, v: float) -> tuple[float, float]:
        x = left + 4 + (width - left - 4 - pad) * (i / n if len(values) > 1 else 0.5)
        y = pad + (height - 2 * pad) * (top - v) / (top - bottom)
        return x, y

    coords = [xy(i, v) for i, v in pts]
    line = " ".join(f"{x:.1f},{y:.1f}" for x, y in coords)
    dots = "".join(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="2"/>' for x, y in coords)
    desc = (
        f"{label} over {count(len(pts), 'test')}: first {fmt(pts[0][1])}, last "
        f"{fmt(pts[-1][1])}, range {fmt(lo)} to {fmt(hi)}; the axis from {fmt(bottom)} to "
        f"{fmt(top)}"
    )
    axis = (
        f'<line x1="{left:.0f}" y1="{pad:.0f}" x2="{left:.0f}" y2="{height - pad:.0f}" '
        'stroke="#8a8a8a"/>'
        f'<g font-size="9" fill="#5b5b5b" text-anchor="end">'
        f'<text x="{left - 3:.0f}" y="{pad + 6:.0f}">{esc(fmt(top))}</text>'
        f'<text x="{left - 3:.0f}" y="{height - pad:.0f}">{esc(fmt(bottom))}</text></g>'
    )
    return (
        f'<svg class="trend" viewBox="0 0 {width} {height}" width="{width}" height="{height}" '
        f'role="img" aria-label="{esc(desc)}"><title>{esc(desc)}</title>'
        f'<rect x="{left:.0f}.5" y="0.5" width="{width - left - 1:.0f}" height="{height - 1}" '
        'fill="none" stroke="#dcdcdc"/>'
        f"{axis}"
        f'<polyline points="{line}" fill="none" stroke="#0b57a4" stroke-width="1.5"/>'
        f'<g fill="#0b57a4">{dots}</g></svg>'
    )


@dataclass
class BatchPages:
    """What :func:`write_batch_html` wrote."""

    index: str
    pages: list[str] = field(default_factory=list)  # written in this call
    kept: list[str] = field(default_factory=list)  # newer than their report: kept
    errors: list[str] = field(default_factory=list)  # one line per report without a page


def _int(x: Any) -> int | None:
    return None if _missing(x) else int(x)


def _loop_reader(config: str | os.PathLike[str] | None) -> Any:
    """``read(report_dict, loop) -> Recording``: the report's recording read again with the
    loop's read options (as ``--plots`` reads it)."""
    from .config import default_config, load_config

    cfg = load_config(config) if config is not None else default_config()
    specs = {s.name: s for s in cfg.loops}

    def _read(d: Mapping[str, Any], loop: str) -> Recording:
        spec = specs.get(loop)
        kwargs = spec.analyze_kwargs() if spec is not None else {}
        return read_source(d, kwargs.get("read_options"))

    return _read


def batch_page(report: Report, recording: Recording | None, loop: str | None) -> str:
    """The page of one report of a batch (``reports/<name>.html``, its link back to
    ``index.html``), its figure drawn from ``recording`` (None, or no matplotlib: the page
    says why there is none); what a batch's workers return to the driver."""
    note: str | None = _NO_MPL
    figures: list[str] | None = None
    if recording is not None:
        figures, note = _figures_or_note(report, recording, loop)
    return page_html(
        report, figures=figures, figure_note=note, back=("../index.html", "\u2190 batch index")
    )


def page_rel(report_rel: str) -> str:
    """The page of the report ``report_rel`` (``reports/<name>.json``): its ``.html`` beside it."""
    stem = report_rel[:-5] if report_rel.endswith(".json") else report_rel
    return stem + ".html"


@dataclass
class _BatchPager:
    """Writes the page of each report of a batch's summary rows (one per report)."""

    base: str
    config: str | os.PathLike[str] | None
    force: bool
    figures: bool
    result: BatchPages
    #: report path (as in the summary) -> the report and its JSON (None: unreadable)
    reports: dict[str, tuple[Report, dict[str, Any]] | None] = field(default_factory=dict)
    #: report path -> its page, relative to ``base``
    pages: dict[str, str] = field(default_factory=dict)
    _reader: Any = None

    def add(self, row: Mapping[str, Any]) -> None:
        """The page of ``row``'s report, unless done, failed, or newer than the report."""
        from ._fs import inside

        rel = row.get("report")
        if not rel or row.get("status") not in ("ok", "skipped") or str(rel) in self.reports:
            return
        rel = str(rel)
        self.reports[rel] = None
        try:
            rpath, prel = inside(self.base, rel), page_rel(rel)
            ppath = inside(self.base, prel)
            rep, d = read_report(rpath)
            self.reports[rel] = (rep, d)
            if (
                not self.force
                and os.path.isfile(ppath)
                and not os.path.islink(ppath)
                and os.path.getmtime(ppath) >= os.path.getmtime(rpath)
            ):
                self.result.kept.append(ppath)
            else:
                loop = str(row.get("loop") or "")
                rec, note = self._recording(d, loop)
                index_href = os.path.relpath(self.result.index, os.path.dirname(ppath))
                write_page(
                    rep,
                    ppath,
                    recording=rec,
                    loop=loop or None,
                    relayid_version=rep.written_by,
                    schema=rep.written_schema,
                    back=(quote(index_href.replace(os.sep, "/")), "\u2190 batch index"),
                    no_figure=note,
                )
                self.result.pages.append(ppath)
            self.pages[rel] = prel
        except (OSError, ValueError, KeyError, RelayIdError) as err:
            msg = " ".join(str(err).split())
            self.result.errors.append(f"{row.get('input')} ({row.get('loop')}): page failed: {msg}")

    def _recording(self, d: Mapping[str, Any], loop: str) -> tuple[Recording | None, str | None]:
        """The report's recording for the figure, or None and why there is no figure."""
        if not self.figures:
            return None, _NO_MPL
        from .plot import require_matplotlib

        try:
            require_matplotlib()
        except MissingExtraError:
            return None, _NO_MPL
        if self._reader is None:
            self._reader = _loop_reader(self.config)
        try:
            return self._reader(d, loop), None
        except (OSError, ValueError, KeyError, RelayIdError) as err:
            why = " ".join(str(err).split())
            return None, f"The figure is not included: the recording could not be read ({why})."


def write_batch_html(
    out: str | os.PathLike[str],
    *,
    config: str | os.PathLike[str] | None = None,
    force: bool = False,
    figures: bool = True,
) -> BatchPages:
    """``index.html`` in a batch's output folder ``out`` and a page per report next to it.

    The rows are the batch summary's (:func:`relayid.read_summary`), the trends the catalog's
    history of each loop (:func:`relayid.history_frame`).  A report's page
    (``reports/<name>.html``) is written when it is older than the report (or ``force``), with
    the figure when matplotlib is installed and ``figures`` (the recording read again with the
    loop's read options from ``config``).  A report that cannot be read or drawn is a line in
    :attr:`BatchPages.errors` and a row without a link; a failed input is a failed row with its
    error.  Nothing is written outside ``out``.

    Raises
    ------
    ReaderError
        ``out`` holds no batch summary.
    ConfigError
        The index cannot be written.
    """
    from .frames import read_summary

    base = os.fspath(out)
    summary = _records(read_summary(base))
    result = BatchPages(os.path.join(base, "index.html"))
    pager = _BatchPager(base, config, force, figures, result)
    for row in summary:
        pager.add(row)
    text = index_html(summary, pager.reports, pager.pages, _trends(base, summary))
    try:
        atomic_write_text(result.index, text)
    except OSError as err:
        raise ConfigError(
            f"{result.index}: cannot write the index ({err.strerror or err})"
        ) from None
    return result


def _trends(base: str, summary: Sequence[Mapping[str, Any]]) -> dict[str, str]:
    """Per loop: its history in the catalog as a small table of SVG trends of Kp and Ku."""
    from .errors import BatchError, CatalogError
    from .frames import history_frame

    out: dict[str, str] = {}
    for loop in dict.fromkeys(str(r.get("loop")) for r in summary):
        try:
            h = _records(history_frame(base, loop))
        except (BatchError, CatalogError):
            continue
        ok = [r for r in h if r.get("status") == "ok"]
        rows = []
        for key in ("Kp", "Ku", "Ku_exact"):
            vals = [r.get(key) for r in ok]
            finite = [float(v) for v in vals if v is not None and not _missing(v)]
            if not finite:
                continue
            change = (
                f"{100.0 * (finite[-1] - finite[0]) / abs(finite[0]):+.3g} %"
                if finite[0] != 0
                else ""
            )
            rows.append(
                (
                    key,
                    _Raw(trend_svg(vals, f"{key} of loop {loop}")),
                    fmt(finite[0]),
                    fmt(finite[-1]),
                    change,
                    f"{fmt(min(finite))} to {fmt(max(finite))}",
                )
            )
        if rows:
            out[loop] = _table(
                ("", "trend", "first", "last", "change", "range"),
                rows,
                numeric=(2, 3, 4),
                caption=f"History of the loop in the catalog: {count(len(ok), 'test')}, oldest "
                f"recording first (relayid history {loop}); each trend's axis spans at least "
                f"{100 * TREND_MIN_SPAN:g} % of its values",
            )
    return out


def _row_codes(rep: Report | None, test: int | None) -> list[str]:
    """The warning codes of one test of a report (the recording's and its entries')."""
    if rep is None:
        return []
    codes = []
    for w in _records(rep.warnings_frame()):
        if w["scope"] == "recording" or (test is not None and _int(w["test"]) == test):
            codes.append(str(w["code"]))
    return codes


def _href(page: str, test: int | None) -> str:
    url = quote(page.replace(os.sep, "/"))
    return url + (f"#test-{test}" if test is not None else "")


def _index_row(
    r: Mapping[str, Any],
    reports: Mapping[str, tuple[Report, Mapping[str, Any]] | None],
    pages: Mapping[str, str],
) -> str:
    """One ``<tr>`` of the index: a summary row, or a failed one with its error."""
    rel = r.get("report")
    got = reports.get(str(rel)) if rel else None
    test = _int(r.get("test"))
    status = _text(r.get("status"))
    st_cls = {"failed": "fail", "ok": "pass"}.get(status, "muted")
    href = pages.get(str(rel)) if rel else None
    url = esc(_href(href, test)) if href else None
    name = f"<code>{esc(r.get('input'))}</code>"
    head = (
        f'<td><span class="{st_cls}">{esc(status)}</span></td>'
        + (f'<td><a href="{url}">page</a></td>' if url else "<td></td>")
        + (f'<td><a class="input" href="{url}">{name}</a></td>' if url else f"<td>{name}</td>")
        + f'<td class="n">{fmt(test)}</td>'
    )
    if status == "failed":
        from .batch.progress import without_path

        why = without_path(_text(r.get("error")), str(r.get("input") or ""))
        return f'<tr>{head}<td colspan="8" class="w error">{esc(why)}</td></tr>'
    model = _text(r.get("model"))
    if model:
        model_cell = f"<td>{esc(model)} ({esc(_text(r.get('model_method')))})</td>"
    else:
        model_cell = f'<td class="w">{esc(_text(r.get("model_reason")) or "none")}</td>'
    codes = _row_codes(got[0] if got else None, test)
    n_warn = _int(r.get("warnings"))
    warn = "" if n_warn is None else str(n_warn)
    if codes:
        warn += ": " + ", ".join(f"<code>{esc(c)}</code>" for c in dict.fromkeys(codes))
    return (
        f"<tr>{head}"
        f'<td class="n" data-key="Kp">{_num(r.get("Kp"))}</td>'
        f'<td class="n" data-key="Ku">{_num(r.get("Ku"))}</td>'
        f'<td class="n" data-key="wu">{_num(r.get("wu"))}</td>'
        f'<td class="n" data-key="Ku_exact">{_num(r.get("Ku_exact"))}</td>'
        f'<td class="n" data-key="wu_exact">{_num(r.get("wu_exact"))}</td>'
        f'<td class="n">{fmt(r.get("periods"))}</td>'
        f"{model_cell}<td>{warn}</td></tr>"
    )


_INDEX_HEAD = (
    "status",
    "page",
    "input",
    "test",
    "Kp",
    "Ku",
    "wu",
    "Ku exact",
    "wu exact",
    "periods",
    "recommended model",
)


def index_html(
    summary: Sequence[Mapping[str, Any]],
    reports: Mapping[str, tuple[Report, Mapping[str, Any]] | None],
    pages: Mapping[str, str],
    trends: Mapping[str, str],
) -> str:
    """The batch index: per loop its trends and one row per input x test of the summary.

    ``summary``: the summary rows; ``reports``: report path (as in the rows) -> the report
    and its JSON (None: unreadable); ``pages``: report path -> its page, relative to the
    index; ``trends``: loop -> the HTML of its history (:func:`trend_svg`)."""
    loops: dict[str, list[Mapping[str, Any]]] = {}
    for r in summary:
        loops.setdefault(str(r.get("loop")), []).append(r)
    n_failed = sum(1 for r in summary if r.get("status") == "failed")
    body = [
        "<header>",
        "<h1>relayid batch</h1>",
        f"<p>{count(len(summary), 'row')} (input \u00d7 loop \u00d7 relay test) in "
        f"{count(len(loops), 'loop')}; {n_failed} failed. Kp is the area-ratio gain, Ku and wu "
        "the describing function's, Ku exact and wu exact the exact ultimate point (blank: none "
        "trusted), as in <code>summary.csv</code>; everything else is on each test's page (the "
        "input's name and <em>page</em> link to it).</p>",
        "</header>",
    ]
    nums = {"test", "Kp", "Ku", "wu", "Ku exact", "wu exact", "periods"}
    n_cls = ' class="n"'
    head = "".join(
        f'<th scope="col"{n_cls if h in nums else ""}>{esc(h)}</th>'
        for h in (*_INDEX_HEAD, "warnings")
    )
    for loop, rows in loops.items():
        body += [
            f'<section class="loop" id="loop-{esc(quote(loop, safe=""))}">',
            f"<h2>Loop <code>{esc(loop)}</code></h2>",
            trends.get(loop, ""),
            f'<div class="scroll"><table class="index"><thead><tr>{head}</tr></thead><tbody>',
            *(_index_row(r, reports, pages) for r in rows),
            "</tbody></table></div>",
            "</section>",
        ]
    body.append(f"<footer>Made by relayid {esc(__version__)}.</footer>")
    return _document("relayid batch index", [b for b in body if b])


def _form_said(form: str, name: str) -> str:
    """The report's ``form`` text with its misnamed "parallel" given as the form's name."""
    if name == "ideal":
        return form.replace(", parallel,", ", ideal (ISA standard) form,")
    return form
