"""A batch's pages: ``index.html`` in its output folder and a page per report next to it."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any
from urllib.parse import quote

from .._fs import atomic_write_text
from ..errors import ConfigError, MissingExtraError, RelayIdError
from ..report import Report, read_report, read_source
from .figures import _NO_MPL, _figures_or_note
from .index import index_html
from .markup import _records
from .page import page_html, write_page
from .trends import _trends

if TYPE_CHECKING:  # pragma: no cover
    from ..records import Recording


@dataclass
class BatchPages:
    """What :func:`write_batch_html` wrote."""

    index: str
    pages: list[str] = field(default_factory=list)  # written in this call
    kept: list[str] = field(default_factory=list)  # newer than their report: kept
    errors: list[str] = field(default_factory=list)  # one line per report without a page


def _loop_reader(config: str | os.PathLike[str] | None) -> Any:
    """``read(report_dict, loop) -> Recording``: the report's recording read again with the
    loop's read options (as ``--plots`` reads it)."""
    from ..config import default_config, load_config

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
        from .._fs import inside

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
        from ..plot import require_matplotlib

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
    from ..frames import read_summary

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
