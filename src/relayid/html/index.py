"""The batch index's markup: per loop its trends and one row per input x test of the summary."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any
from urllib.parse import quote

from .._version import __version__
from .._words import count
from ..report import Report
from .markup import _document, _int, _num, _records, _text, esc, fmt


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
        from ..batch.progress import without_path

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
