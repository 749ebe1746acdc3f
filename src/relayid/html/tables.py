"""The tables of a test on a post-mortem page: the models with relayid's checks, the estimates,
the periods and the tuning with its margins."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from ..report import TestResult
from .markup import _interval, _missing, _num, _pct, _Raw, _records, _table, _text, esc, fmt
from .sections import _params

if TYPE_CHECKING:  # pragma: no cover
    from ..results import TrustCheck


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
    from ..results import unstable_note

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


def _form_said(form: str, name: str) -> str:
    """The report's ``form`` text with its misnamed "parallel" given as the form's name."""
    if name == "ideal":
        return form.replace(", parallel,", ", ideal (ISA standard) form,")
    return form
