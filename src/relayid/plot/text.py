"""The text of a figure: its title, the estimates with their intervals, the recommendation and
the warnings printed under the panels."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

from ..report import Report, TestResult
from .shared import _g, _relay, _window

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from ..records import Estimate, Recording


def _local(when: str | None, zone: str | None) -> str:
    """An ISO 8601 time of the report in its zone, with the zone."""
    from .._zones import local_text

    return local_text(when, zone) or "-"


def _time_label(rec: Recording) -> str:
    """The time axis: seconds, and after what time (in the recording's zone) when known."""
    t0 = rec.local_time_at(0.0)
    return f"time [s] after {t0}" if t0 else "time [s]"


def _title(
    fig: Figure,
    report: Report,
    test: TestResult,
    i: int,
    n: int,
    rec: Recording,
    loop: str | None,
) -> None:
    src = report.source_info
    head = str(src.path or rec.source.path)
    head += f"  —  loop {loop}" if loop else ""
    u_name, y_name = src.signals.get("u"), src.signals.get("y")
    head += f"  (u = {u_name or rec.u.name}, y = {y_name or rec.y.name})"
    if n == 0:
        fig.suptitle(head + "\nno relay test in the report", fontsize=12, y=0.985)
        return
    r, w = _relay(test), _window(test)
    count = test.periods.count
    sub = (
        f"relay test {i + 1} of {n}: {r.kind if r else '?'} relay, h = {_g(r.h if r else None)}, "
        f"delta_i = {_g(r.delta_i if r else None)}, delta_o = {_g(r.delta_o if r else None)}, "
        f"window {_g(w.start_s if w else None)}–{_g(w.end_s if w else None)} s"
        + (f" (from {_local(w.start_time, src.timezone)})" if w and w.start_time else "")
        + f", {count} settled periods"
    )
    if n > 1:
        sub += f"  (one figure per test; {'the others are' if n > 2 else 'the other is'} grey)"
    fig.suptitle(head, fontsize=12, y=0.987, fontweight="bold")
    fig.text(0.5, 0.948, sub, ha="center", va="center", fontsize=9.5)


def _ci(e: Estimate) -> str:
    if e.ci95 is not None:
        return f" [{_g(e.ci95[0], 5)}, {_g(e.ci95[1], 5)}]"
    return ""


def _estimate_lines(test: TestResult) -> list[tuple[str, str]]:
    """The footer's lines of the estimates (95 % intervals) and the exact ultimate point."""
    lines: list[tuple[str, str]] = []
    est = test.estimates
    ult = test.ultimate
    rows: tuple[tuple[str, ...], ...] = (("Kp", "Ku", "wu"), ("Pu", "a", "D_observed"))
    for keys in rows:
        parts = []
        for k in keys:
            e = est.get(k)
            if e is not None and not math.isnan(e.value):
                parts.append(f"{k} = {_g(e.value, 5)}{_ci(e)} {e.unit}".rstrip())
        if keys[0] == "Pu" and ult is not None:
            parts.append(f"exact ultimate point Ku = {_g(ult.Ku, 5)}, wu = {_g(ult.wu, 5)} rad/s")
        if parts:
            head = "estimates, 95 % intervals: " if keys[0] == "Kp" else "    "
            lines.append((head + ";  ".join(parts), "k"))
    return lines


def _recommendation_line(test: TestResult) -> list[tuple[str, str]]:
    """The footer's line of the recommended model (and the paper's check), or the refusal."""
    best = test.recommended
    if best is not None:
        ps = ", ".join(f"{k} = {_g(v)}" for k, v in best.params.items())
        txt = f"recommended: {best.structure.upper()} ({best.method}) {ps}"
        chk = best.paper_check
        if chk is not None and chk.ratio is not None:
            txt += (
                f";  paper check D_calculated/D_observed = {_g(chk.ratio, 3)}"
                f" ({'consistent' if chk.consistent else 'the FOPDT structure is wrong'})"
            )
        return [(txt, "k")]
    if test.refused:
        trust = test.trust
        why = (trust.reason if trust is not None else None) or "no model could be fitted"
        return [(f"no model is recommended (none passes relayid's checks): {why}", "#8b0000")]
    return []


def _footer(fig: Figure, report: Report, test: TestResult, notes: Sequence[str]) -> None:
    lines = _estimate_lines(test) + _recommendation_line(test)
    rej = [
        f"R{k + 1} {_g(s)}–{_g(e)} s {reason}"
        for k, (_index, s, e, reason) in enumerate(test.periods.rejected)
    ]
    lines = [(piece, c) for text, c in lines for piece in _wrapped(text)]
    lines += _rejected_lines(rej, room=max(_FOOTER_LINES - 1 - len(lines), 1))
    warns = [*report.warnings, *test.warnings]
    msgs = [f"warning [{w.code}]: {w.message}" for w in warns]
    msgs += [f"note: {m}" for m in notes]
    room = max(_FOOTER_LINES - len(lines), 1)
    if len(msgs) > room:
        msgs = msgs[: room - 1] + [f"... and {len(msgs) - room + 1} more (see the report)"]
    lines += [(m if len(m) <= _WIDTH else m[: _WIDTH - 1] + "…", "#8b0000") for m in msgs]
    if not warns and not notes:
        lines.append(("no warnings", "0.35"))
    y = 0.122
    for text, color in lines:
        fig.text(0.012, y, text, fontsize=8, color=color, ha="left", va="top")
        y -= 0.0148


#: the footer's lines (below panel 4) and the characters a line holds at 8 pt
_FOOTER_LINES, _WIDTH = 8, 190


def _wrapped(text: str, indent: str = "    ") -> list[str]:
    """``text`` in lines of at most :data:`_WIDTH` characters, broken at spaces."""
    import textwrap

    return textwrap.wrap(text, _WIDTH, subsequent_indent=indent, break_long_words=True) or [""]


def _rejected_lines(rej: Sequence[str], room: int) -> list[tuple[str, str]]:
    """The rejected stretches, whole, wrapped in up to ``room`` lines (it was one line cut
    at 190 characters with an ellipsis); beyond that the first ones and how many more."""
    if not rej:
        return []
    for shown in range(len(rej), 0, -1):
        more = len(rej) - shown
        text = "rejected: " + ";  ".join(rej[:shown])
        if more:
            text += f";  and {more} more (see the report's periods.rejected)"
        pieces = _wrapped(text)
        if len(pieces) <= room:
            return [(p, "#8b0000") for p in pieces]
    return [(f"rejected: {len(rej)} stretches (see the report's periods.rejected)", "#8b0000")]
