"""The figures of a report as files and figure objects: :func:`plot_report`, the batch's
:func:`plot_batch`, the files a batch writes (:func:`figure_targets`, :func:`figure_pngs`) and
:func:`make_figures`."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from ..errors import RelayIdError
from ..report import Report, TestResult, read_source
from .figure import _figure
from .shared import figure_format, require_matplotlib

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from ..records import Recording


def plot_report(
    report: Report | Mapping[str, Any],
    recording: Recording | None,
    path: str | os.PathLike[str],
    *,
    true_values: Mapping[str, float] | None = None,
    loop: str | None = None,
    dpi: float = 100,
) -> list[str]:
    """Draw the post-mortem figure(s) of ``report`` and write them to ``path``.

    Parameters
    ----------
    report : the :class:`~relayid.report.Report` (or its dict: ``Report.to_dict()`` or the
        parsed JSON)
    recording : the :class:`~relayid.records.Recording` the report was made from; None reads it
        again from the report's ``source`` (path, format and signal names)
    path : ``.png``, ``.svg`` or ``.pdf``.  A PDF holds one page per relay test; for PNG and SVG
        the first test goes to ``path`` and each other to ``<stem>-test<N><suffix>``, ``N`` its
        number in the report (``tests[].test``; ``-test<N>-phase<P>`` for a phase of a test
        with several), see :func:`figure_targets`.
    true_values : ``{"Kp": .., "Ku": .., "wu": ..}`` of a known plant, drawn in the convergence
        panel (any subset)
    loop : a loop name for the title (batch)
    dpi : resolution of PNG output (1200 x 950 px at 100)

    Returns
    -------
    list of str : the files written (each atomically).

    Raises
    ------
    MissingExtraError
        matplotlib is not installed.
    ConfigError
        The suffix is not .png, .svg or .pdf, or ``report`` is not a relayid report.
    """
    from .._fs import atomic_write

    fmt = figure_format(path)
    require_matplotlib()
    if recording is None:
        recording = read_source(report)
    figs = make_figures(report, recording, true_values=true_values, loop=loop)
    p = os.fspath(path)
    written: list[str] = []
    if fmt == "pdf":
        from matplotlib.backends.backend_pdf import PdfPages

        def _pdf(tmp: str) -> None:
            with PdfPages(tmp, metadata={"Creator": "relayid"}) as pdf:
                for f in figs:
                    pdf.savefig(f)

        atomic_write(p, _pdf)
        return [p]
    labels = figure_labels(report)
    for f, target in zip(figs, figure_targets(p, len(figs), labels), strict=True):

        def _save(tmp: str, f: Figure = f) -> None:
            f.savefig(tmp, format=fmt, dpi=dpi, metadata=_metadata(fmt))

        atomic_write(target, _save)
        written.append(target)
    return written


def figure_labels(report: Report | Mapping[str, Any]) -> list[tuple[int, int]]:
    """``(test, phase)`` of each figure of ``report`` (one per entry of ``tests[]``, as the
    report numbers them)."""
    tests = report.tests if isinstance(report, Report) else report.get("tests") or []
    return [(int(t.get("test", i)), int(t.get("phase", 0))) for i, t in enumerate(tests)]


def figure_targets(
    path: str | os.PathLike[str], n: int, labels: Sequence[tuple[int, int]] | None = None
) -> list[str]:
    """The files of ``n`` figures drawn to ``path`` (PNG, SVG): ``path`` for the first,
    ``<stem>-test<N><suffix>`` for each other, ``N`` the test's number in the report
    (``labels``: the :func:`figure_labels`; None: the figures' indices, from 0), and
    ``<stem>-test<N>-phase<P><suffix>`` for a phase of a test with several."""
    p = os.fspath(path)
    stem, suffix = os.path.splitext(p)
    lab = list(labels) if labels is not None and len(labels) == n else [(i, 0) for i in range(n)]
    phases: dict[int, int] = {}
    for t, _ph in lab:
        phases[t] = phases.get(t, 0) + 1
    out = []
    for i, (t, ph) in enumerate(lab):
        tail = f"-test{t}" + (f"-phase{ph}" if phases[t] > 1 else "")
        out.append(p if i == 0 else f"{stem}{tail}{suffix}")
    return out


def figure_pngs(
    report: Report | Mapping[str, Any],
    recording: Recording,
    *,
    loop: str | None = None,
    dpi: float = 100,
) -> list[bytes]:
    """The post-mortem figures of ``report`` as PNG files in memory (what :func:`plot_report`
    writes to a ``.png``; a batch's workers return them to the driver, which writes them)."""
    import io

    require_matplotlib()
    out = []
    for f in make_figures(report, recording, loop=loop):
        buf = io.BytesIO()
        f.savefig(buf, format="png", dpi=dpi, metadata=_metadata("png"))
        out.append(buf.getvalue())
    return out


def make_figures(
    report: Report | Mapping[str, Any],
    recording: Recording,
    *,
    true_values: Mapping[str, float] | None = None,
    loop: str | None = None,
) -> list[Figure]:
    """One :class:`matplotlib.figure.Figure` per relay test of ``report`` (a
    :class:`~relayid.report.Report` or its dict; see the module doc).  A report without tests
    gives one figure with the recording and a note."""
    require_matplotlib()
    rep = report if isinstance(report, Report) else Report.from_dict(report)
    tests = rep.results()
    if not tests:
        empty = TestResult(Report(source={}, tests=[{}]), 0)  # (every part absent)
        return [_figure(rep, empty, 0, 0, recording, true_values, loop)]
    return [
        _figure(rep, t, i, len(tests), recording, true_values, loop) for i, t in enumerate(tests)
    ]


def plot_batch(
    rows: Sequence[Mapping[str, Any]],
    out: str | os.PathLike[str],
    config: str | os.PathLike[str] | None = None,
    *,
    force: bool = False,
) -> tuple[list[str], list[str]]:
    """Figures of a batch run: ``DIR/figures/<report-stem>.png`` for each summary row (of
    :attr:`relayid.batch.BatchResult.rows`) that has a report.  A figure newer than its report
    is kept (unless ``force``).  The recording is read again from the report's source with the
    loop's read options from ``config``.

    Returns ``(written, errors)``: the figures written and one line per input that failed.
    """
    from ..config import default_config, load_config
    from ..report import read_report

    require_matplotlib()
    cfg = load_config(config) if config is not None else default_config()
    specs = {s.name: s for s in cfg.loops}
    base = os.fspath(out)
    written: list[str] = []
    errors: list[str] = []
    seen: set[str] = set()
    for row in rows:
        rel = row.get("report")
        if not rel or row.get("status") not in ("ok", "skipped") or rel in seen:
            continue  # (a report with several tests has a summary row for each)
        seen.add(rel)
        rpath = os.path.join(base, rel)
        stem = os.path.splitext(os.path.basename(rel))[0]
        fpath = os.path.join(base, "figures", stem + ".png")
        try:
            if (
                not force
                and os.path.isfile(fpath)
                and os.path.getmtime(fpath) >= os.path.getmtime(rpath)
            ):
                continue
            report, d = read_report(rpath)
            spec = specs.get(str(row.get("loop")))
            kwargs = spec.analyze_kwargs() if spec is not None else {}
            rec = read_source(d, kwargs.get("read_options"))
            written += plot_report(report, rec, fpath, loop=str(row.get("loop") or "") or None)
        except (OSError, ValueError, KeyError, RelayIdError) as err:
            msg = " ".join(str(err).split())
            errors.append(f"{row.get('input')} ({row.get('loop')}): figure failed: {msg}")
    return written, errors


def _metadata(fmt: str) -> dict[str, str | None]:
    if fmt == "png":
        return {"Software": "relayid"}
    if fmt == "svg":
        return {"Creator": "relayid", "Date": None}  # no date: reproducible files
    return {"Creator": "relayid"}
