"""``relayid analyze`` (one recording to its report, summary, figure and page; its targets
checked before any work) and ``relayid tests`` (a recording's relay tests, segmentation only)."""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

from ..errors import ConfigError
from .options import _analysis_options, _out, _read_kwargs


def _analyze(args: argparse.Namespace) -> int:
    from ..analyze import read_and_analyze
    from ..report import format_summary, write_report

    to_file = args.output not in (None, "-")
    _check_analyze_targets(args, to_file)
    from .._stages import SILENT, stages_bar

    bar = SILENT if args.quiet else stages_bar(sys.stderr, f"relayid {args.path}")
    try:
        rec, report = read_and_analyze(  # the recording too: figures from the same read
            args.path,
            **_read_kwargs(args),
            options=_analysis_options(args, pv_range=args.pv_range, op_range=args.op_range),
            jobs=args.jobs if args.jobs is not None else (os.cpu_count() or 1),
            stages=bar,
        )
    finally:
        bar.close()
    figures: list[str] = []
    if args.plot:
        from ..plot import plot_report

        figures = plot_report(report, rec, args.plot)
    if to_file:
        try:
            _write_report(report, args.output, write_report)
        except OSError as err:
            raise ConfigError(
                f"{args.output}: cannot write the report ({err.strerror or err})"
            ) from None
    elif args.output == "-":
        _out(report.to_json(), "the report", end="")
    if args.html:
        from ..html import write_page

        write_page(report, args.html, recording=rec)
    summary = format_summary(report.to_dict())
    if args.output is None:  # the summary is the output: -o writes (or, -o -, prints) the JSON
        _out(summary, "the summary")
    elif not args.quiet:
        print(summary, file=sys.stderr)
    if not args.quiet:
        for f in figures:
            print(f"relayid: wrote the figure {f}", file=sys.stderr)
        if args.html:
            print(f"relayid: wrote the page {args.html}", file=sys.stderr)
        if args.output is None:
            print(
                "relayid: no report written (-o REPORT.json writes it; -o - prints the JSON)",
                file=sys.stderr,
            )
    return 0


def _check_analyze_targets(args: argparse.Namespace, to_file: bool) -> None:
    """The report, figure and page targets of ``analyze``, checked before any work."""
    from .._fs import check_not_input

    if to_file:  # an unusable target fails before any work
        _check_output_file(args.output)
        check_not_input(args.output, args.path, "report")
    if args.plot:  # a bad suffix or a missing extra fails before any work
        from ..plot import figure_format, require_matplotlib

        figure_format(args.plot)
        require_matplotlib()
    if args.html:  # an unusable page target fails before any work
        from ..html import check_page_target

        check_page_target(args.html)
        check_not_input(args.html, args.path, "page")
    if args.plot:
        check_not_input(args.plot, args.path, "figure")


def _is_url(p: str) -> bool:
    from .._store import is_url

    return is_url(p)


def _write_report(report: Any, target: str, write_report: Any) -> None:
    """The report at ``target``: a file (atomically), or an object at a URL (one PUT)."""
    from .._store import is_url, write_bytes

    if is_url(target):
        write_bytes(target, report.to_json().encode("utf-8"))
    else:
        write_report(report, target)


def _check_output_file(path: str) -> None:
    """Refuse a report target that relayid must not replace: a folder, a symlink, a device or
    a FIFO (the report is renamed into place, which would replace the link or device itself).

    Raises
    ------
    ConfigError
        One line naming the path and the reason.
    """
    from .._fs import check_target

    check_target(path, "report", "")


def _tests(args: argparse.Namespace) -> int:
    import json

    from ..survey import format_survey, survey_file

    doc = survey_file(args.path, **_read_kwargs(args), options=_analysis_options(args))
    if args.json:
        from .._json import finite_tree

        _out(json.dumps(finite_tree(doc), indent=2, allow_nan=False), "the tests")
    else:
        _out(format_survey(doc), "the tests")
    return 0
