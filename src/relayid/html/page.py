"""The post-mortem page of a report: one test section per test entry, written atomically."""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import TYPE_CHECKING

from .._fs import atomic_write_text, check_target
from .._version import __version__
from .._zones import local_text
from ..errors import ConfigError
from ..report import SCHEMA, Report
from .figures import _figures_or_note
from .markup import DIGITS, _document, _records, _text, esc, fmt
from .sections import (
    _key_numbers,
    _recommendation,
    _recording_warnings,
    _source_section,
    _test_id,
    _warnings_list,
)
from .tables import _estimates_table, _models_table, _periods_section, _tuning_section

if TYPE_CHECKING:  # pragma: no cover
    from ..records import Recording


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
