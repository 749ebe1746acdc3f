"""The sections of a post-mortem page that are not tables of a test: the key numbers, the
recommendation (or the refusal), the warnings and the source."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from .._words import count
from .._zones import local_text, zone_name
from ..report import Report, TestResult
from .markup import _missing, _num, _Raw, _records, _table, _text, esc, fmt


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
