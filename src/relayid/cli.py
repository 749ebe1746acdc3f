"""Command line: parse, call the library, print.  No analysis logic lives here.

Exit status: 0 success; 1 the input was read but holds no usable relay test (or, in a batch,
some input failed); 2 usage errors and unreadable input.  Errors are printed as one line on
stderr, never as a traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from typing import Any

from ._version import __version__
from .errors import AnalysisError, ConfigError, RelayIdError

__all__ = ["main"]


def _add_format_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("reading")
    g.add_argument("--format", help="skip detection: csv, parquet, excel, mcap, rosbag1, ros2bag")
    g.add_argument(
        "--sample-time",
        type=float,
        metavar="SECONDS",
        help="sample interval of a file without a time column",
    )
    g.add_argument(
        "--timezone",
        help="IANA zone (e.g. Europe/Amsterdam) of naive local timestamps, of --start/--end "
        "without a zone, and of the times shown (default: the file's zone, else UTC)",
    )
    g.add_argument(
        "--time-source",
        choices=("log", "header"),
        default="log",
        help="MCAP/ROS: message log time (default) or header.stamp",
    )
    for name, what in (
        ("time", "the time column"),
        ("tag", "the tag column of a long export"),
        ("value", "the value column of a long export"),
        ("quality", "the quality/status column"),
    ):
        g.add_argument(f"--{name}-column", metavar="NAME", help=f"CSV/Parquet: {what}")


def _add_read_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("signals")
    g.add_argument("--u", help="controller output: column, tag or /topic.field")
    g.add_argument("--y", help="process measurement: column, tag or /topic.field")
    g.add_argument("--sp", help="setpoint (optional)")
    g.add_argument(
        "--y0-from",
        metavar="SIGNAL",
        help="an ambient signal (a heater's room temperature): what y settles to with u = 0, "
        "the baseline y0 of Kp (u0 then 0 unless --u0)",
    )
    _add_format_options(p)


def _read_options(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    from .io import ReadOptions

    return ReadOptions(
        sample_time=args.sample_time,
        timezone=args.timezone,
        time_source=args.time_source,
        time_column=args.time_column,
        tag_column=args.tag_column,
        value_column=args.value_column,
        quality_column=args.quality_column,
    )


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="relayid",
        description="Process models from recordings of (biased-)relay feedback tests.",
    )
    p.add_argument("--version", action="version", version=f"relayid {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    _add_analyze_parser(sub)
    _add_signals_parser(sub)
    _add_simulate_parser(sub)
    _add_batch_parsers(sub)
    _add_tune_parser(sub)
    _add_tests_parser(sub)
    _add_compare_parser(sub)
    return p


def _add_analyze_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """``relayid analyze``: one recording to its JSON report."""
    a = sub.add_parser("analyze", help="analyse one recording and write its JSON report")
    a.add_argument("path", help="recording: CSV, Parquet, MCAP, ROS 1 bag or ROS 2 bag")
    _add_read_options(a)
    _add_analysis_options(a)
    _add_range_options(a.add_argument_group("tuning"))
    a.add_argument(
        "--jobs",
        type=int,
        metavar="N",
        help="analyse the recording's relay tests in up to N processes (default: the CPU "
        "count; the report is the same for any N)",
    )
    a.add_argument(
        "-o",
        "--output",
        metavar="REPORT.json",
        help="write the report here (atomically), and the summary on stderr; '-o -': the "
        "report's JSON on standard output; default: no report, the summary on standard output",
    )
    a.add_argument(
        "-q", "--quiet", action="store_true", help="no summary, progress bar or notes on stderr"
    )
    a.add_argument(
        "--plot",
        metavar="FIGURE",
        help="also draw the post-mortem figure: .png, .svg or .pdf (needs relayid[plot])",
    )
    a.add_argument(
        "--html",
        metavar="PAGE.html",
        help="also write the post-mortem page: one self-contained HTML file (atomically; the "
        "figure inline as SVG when matplotlib is installed)",
    )


def _add_analysis_options(p: argparse.ArgumentParser) -> None:
    """``relayid analyze``'s groups "analysis" (baseline, u's range, scan) and "window"."""
    g = p.add_argument_group("analysis")
    g.add_argument("--u0", type=float, help="baseline of u (default: from the data)")
    g.add_argument("--y0", type=float, help="baseline of y (default: from the data)")
    g.add_argument(
        "--u-min",
        type=float,
        help="lower limit of u, the actuator range (default: 0 for a u in %%, else none)",
    )
    g.add_argument(
        "--u-max",
        type=float,
        help="upper limit of u (default: 100 for a u in %%, else none); a relay level at or "
        "beyond a limit is warned as u-saturated",
    )
    g.add_argument(
        "--scan-time",
        type=float,
        metavar="SECONDS",
        help="the controller's scan, when known: a log of u coarser than it has its switch "
        "instants reconstructed from y (default: inferred where the timestamps tell it)",
    )
    g = p.add_argument_group("window")
    g.add_argument(
        "--start",
        metavar="WHEN",
        help="analyse from this time: ISO 8601 (without a zone: in --timezone, else in the "
        "zone of the file's times, else UTC) or seconds in the report's time base "
        "(window.start_s)",
    )
    g.add_argument("--end", metavar="WHEN", help="analyse up to this time (as --start)")
    g.add_argument(
        "--test",
        type=int,
        metavar="N",
        help="analyse only relay test N of the recording (tests[].test: 0, 1, ... in time order)",
    )


def _add_signals_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """``relayid signals``: the signals a recording offers."""
    sg = sub.add_parser("signals", help="list the signals a recording offers")
    sg.add_argument("path", help="recording: CSV, Parquet, MCAP, ROS 1 bag or ROS 2 bag")
    _add_format_options(sg)
    sg.add_argument("--json", action="store_true", help="print JSON instead of a table")


class _DefaultsFormatter(argparse.HelpFormatter):
    """Help that shows each option's default (``(default: 0.0)``), except where there is none
    (None, a flag) or the help already says it."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        d = action.default
        if d is None or d is False or d is argparse.SUPPRESS or "default" in text:
            return text
        if not action.option_strings:
            return text
        return f"{text} (default: %(default)s)" if text else "(default: %(default)s)"


def _add_simulate_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """``relayid simulate``: a relay test on a known plant, written as a recording."""
    s = sub.add_parser(
        "simulate",
        help="simulate a relay test on a known plant, write a recording",
        description="The plant K num(s)/den(s) e^(-D s) under a relay of height h with biases "
        "delta_i (on e) and delta_o (on u); --delta-i 0 and --delta-o 0 (the defaults) are an "
        "unbiased ideal relay.",
        formatter_class=_DefaultsFormatter,
    )
    s.add_argument("output", help="OUT.csv or OUT.parquet")
    s.add_argument("--num", default="1", help="numerator coefficients, highest power first")
    s.add_argument("--den", required=True, help='denominator coefficients, e.g. "10 1"')
    s.add_argument("--gain", type=float, default=1.0, help="K, the static gain [y/u]")
    s.add_argument("--delay", type=float, default=0.0, help="dead time D [s]")
    s.add_argument("--h", type=float, default=1.0, help="relay height [u units]")
    s.add_argument("--delta-i", type=float, default=0.0, help="input bias [y units]; 0: none")
    s.add_argument("--delta-o", type=float, default=0.0, help="output bias [u units]; 0: none")
    s.add_argument("--hysteresis", type=float, default=0.0, help="hysteresis half-width [y]")
    s.add_argument("--duration", type=float, required=True, help="length of the relay test [s]")
    s.add_argument("--scan-time", type=float, default=0.01, help="controller scan time [s]")
    s.add_argument(
        "--u0", type=float, default=0.0, help="u at rest; the relay gives u0 + delta_o +- h [u]"
    )
    s.add_argument(
        "--y0", type=float, default=0.0, help="y at rest (u = u0), the setpoint of the test [y]"
    )
    s.add_argument("--pre", type=float, default=0.0, help="steady time before the test [s]")
    s.add_argument("--post", type=float, default=0.0, help="time after the test [s]")
    s.add_argument("--noise-std", type=float, default=0.0, help="measurement noise std [y units]")
    s.add_argument("--seed", type=int, default=0, help="seed of the measurement noise")
    s.add_argument("--record-every", type=int, default=1, help="log every n-th scan")
    s.add_argument("--start-time", help="ISO 8601 time of t = 0 (absolute timestamps)")
    s.add_argument("--names", default="u,y,sp", help="column names for u,y,sp")
    s.add_argument("--no-sp", action="store_true", help="do not write the setpoint column")


def _add_batch_parsers(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    b = sub.add_parser(
        "batch",
        help="analyse many recordings into reports, summaries and a catalog (incremental)",
        description="Exit status: 0 every input x loop succeeded, 1 some failed (the rest "
        "done) or there was nothing to analyse (no recording under the inputs, none matching a "
        "loop; see --allow-empty), 2 usage or config errors.",
    )
    b.add_argument("inputs", nargs="+", metavar="INPUT", help="files, folders, globs or URLs")
    b.add_argument("--out", required=True, metavar="DIR", help="output folder or URL prefix")
    b.add_argument("--catalog", metavar="PATH", help="catalog file (default DIR/catalog.sqlite)")
    b.add_argument("--config", metavar="LOOPS.toml", help="loop configuration ([[loop]] tables)")
    b.add_argument("--jobs", type=int, metavar="N", help="workers (default: the CPU count)")
    b.add_argument(
        "--engine",
        choices=("local", "dask"),
        default="local",
        help="where the inputs are analysed: local, a process pool of --jobs workers (default); "
        "dask, a dask.distributed scheduler (--scheduler, or a LocalCluster; needs relayid[dask])",
    )
    b.add_argument("--scheduler", metavar="ADDRESS", help="dask scheduler (default: LocalCluster)")
    b.add_argument("--force", action="store_true", help="redo every input, changed or not")
    b.add_argument(
        "--timeout",
        type=float,
        metavar="SECONDS",
        help="fail an input still running after SECONDS (local engine; default: no limit)",
    )
    b.add_argument(
        "--prune",
        action="store_true",
        help="drop the reports and catalog results of inputs (or loops) gone since the last run",
    )
    b.add_argument("-q", "--quiet", action="store_true", help="print only failures")
    b.add_argument(
        "--plots",
        action="store_true",
        help="also draw DIR/figures/<report-stem>.png for each report (needs relayid[plot])",
    )
    b.add_argument(
        "--html",
        action="store_true",
        help="also write DIR/index.html (every test, with trends per loop) and a post-mortem "
        "page per report, DIR/reports/<name>.html",
    )
    b.add_argument(
        "--allow-empty",
        action="store_true",
        help="exit 0 when there is nothing to analyse (a glob that matches nothing, an empty "
        "folder); default: exit 1, so that a cron job notices an unmounted share",
    )
    b.add_argument(
        "--tags",
        metavar="OUT.csv|OUT.parquet",
        help="also write the results as historian tags: one row per tag and test end, columns "
        "tag, time (UTC), value, quality (Good/Uncertain/Bad), atomically",
    )
    b.add_argument(
        "--tag-pattern",
        metavar="PATTERN",
        help="how --tags names a tag: {loop}, {name} (KP, KU ...), {input}, {test} (default: "
        "the loop's config key tag_pattern, else '{loop}.RELAYID.{name}')",
    )
    _add_history_parser(sub)


def _add_history_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    h = sub.add_parser("history", help="a loop's estimates over time, from a batch catalog")
    h.add_argument(
        "loop",
        metavar="LOOP",
        help="the loop's name: a [[loop]] name of the batch's config ('default' for a batch "
        "without one)",
    )
    h.add_argument("--catalog", default=".", metavar="DIR", help="batch output folder or file")
    h.add_argument("--json", action="store_true", help="print JSON instead of a table")
    h.add_argument(
        "--timezone",
        help="show the times in this zone, e.g. Europe/Amsterdam (default: each test's in the "
        "zone of its report, the processing's in UTC)",
    )
    h.add_argument(
        "--format",
        choices=("table", "json", "csv"),
        default="table",
        dest="history_format",
        help="table (default), json (the rows and the trend) or csv (one row per test)",
    )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``relayid`` command; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    if getattr(args, "u", None) is not None and args.u == getattr(args, "y", None):
        print(
            f"relayid: error: --u and --y both name {args.u!r}: u (the controller output) and "
            "y (the process measurement) must be two signals",
            file=sys.stderr,
        )
        return 2
    try:
        if args.command == "analyze":
            return _analyze(args)
        if args.command == "simulate":
            return _simulate(args)
        if args.command == "signals":
            return _signals(args)
        if args.command == "batch":
            return _batch(args)
        if args.command == "history":
            return _history(args)
        if args.command == "tune":
            return _tune(args)
        if args.command == "tests":
            return _tests(args)
        if args.command == "compare":
            return _compare(args)
    except AnalysisError as err:
        print(f"relayid: error: {err}", file=sys.stderr)
        return 1
    except RelayIdError as err:
        print(f"relayid: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("relayid: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `relayid signals big.bag | head`
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    parser.error(f"unknown command {args.command}")
    return 2


def _analyze(args: argparse.Namespace) -> int:
    from .analyze import read_and_analyze
    from .report import format_summary, write_report

    to_file = args.output not in (None, "-")
    _check_analyze_targets(args, to_file)
    from ._stages import SILENT, stages_bar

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
        from .plot import plot_report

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
        from .html import write_page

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
    from ._fs import check_not_input

    if to_file:  # an unusable target fails before any work
        _check_output_file(args.output)
        check_not_input(args.output, args.path, "report")
    if args.plot:  # a bad suffix or a missing extra fails before any work
        from .plot import figure_format, require_matplotlib

        figure_format(args.plot)
        require_matplotlib()
    if args.html:  # an unusable page target fails before any work
        from .html import check_page_target

        check_page_target(args.html)
        check_not_input(args.html, args.path, "page")
    if args.plot:
        check_not_input(args.plot, args.path, "figure")


def _is_url(p: str) -> bool:
    from ._store import is_url

    return is_url(p)


def _write_report(report: Any, target: str, write_report: Any) -> None:
    """The report at ``target``: a file (atomically), or an object at a URL (one PUT)."""
    from ._store import is_url, write_bytes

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
    from ._fs import check_target

    check_target(path, "report", "")


def _signals(args: argparse.Namespace) -> int:
    import json

    from ._words import count
    from ._zones import local_text
    from .io import detect_format, list_signals
    from .io.ros.topics import list_topics
    from .report.codec import warning_json

    fmt = args.format or detect_format(args.path)
    sigs = list_signals(args.path, format=fmt, options=_read_options(args))
    warns = list(getattr(sigs, "warnings", []))
    other = getattr(sigs, "other", None)
    if other is None:
        names = {s.name for s in sigs}
        # topics without a numeric field relayid reads (a String, an image): not analysable
        other = [
            {**t.to_dict(), "reason": "no numeric field relayid reads"}
            for t in list_topics(args.path, fmt) or []
            if t.name not in names and not any(n.startswith(t.name + ".") for n in names)
        ]
    else:
        other = [o.to_dict() for o in other]
    if args.json:
        doc = {
            "path": args.path,
            "format": fmt,
            "signals": [s.to_dict() for s in sigs],
            "not_analysable": other,
            "warnings": [warning_json(w) for w in warns],
        }
        _out(json.dumps(doc, indent=2), "the signals")
        return 0
    rows = [("signal", "type", "samples", "first [s]", "last [s]", "median dt [s]", "first time")]
    for s in sigs:
        rows.append(
            (
                s.name,
                s.type,
                str(s.count),
                _g(s.first_s),
                _g(s.last_s),
                _g(s.median_interval_s),
                local_text(s.first_time, args.timezone) or "-",
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = [f"{args.path} ({fmt}): {len(sigs)} signals"]
    for r in rows:
        lines.append(
            "  ".join(
                c.ljust(w) if i in (0, 1, 6) else c.rjust(w)
                for i, (c, w) in enumerate(zip(r, widths, strict=True))
            ).rstrip()
        )
    if other:
        lines.append(
            f"{count(len(other), 'topic')} without a signal relayid can analyse (not analysable):"
        )
        tw = max(len(t["topic"]) for t in other)
        yw = max(len(t["type"]) for t in other)
        for t in other:
            n = "? messages" if t["messages"] is None else count(t["messages"], "message")
            lines.append(f"  {t['topic'].ljust(tw)}  {t['type'].ljust(yw)}  {n}: {t['reason']}")
    for w in warns:
        lines.append(f"warning [{w.code}]: {w.message}")
    _out("\n".join(lines), "the signals")
    return 0


def _out(text: str, what: str, end: str = "\n") -> None:
    """Write ``text`` to standard output; a failed write (a full disk, ``> /dev/full``) is one
    line, not a traceback (and not a second one when Python flushes stdout at exit)."""
    try:
        sys.stdout.write(text + end)
        sys.stdout.flush()
    except BrokenPipeError:
        raise
    except OSError as err:
        try:  # what is still buffered would fail again at exit
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        why = err.strerror or err
        raise ConfigError(f"cannot write {what} to standard output ({why})") from None


def _g(x: float | None) -> str:
    return "-" if x is None else f"{x:.6g}"


def _batch(args: argparse.Namespace) -> int:
    from ._words import count
    from .batch import run_batch

    if args.plots:  # a missing extra fails before any work
        from .plot import require_matplotlib

        require_matplotlib()
    _check_tags_options(args)
    result = run_batch(
        args.inputs,
        args.out,
        config=args.config,
        jobs=args.jobs,
        engine=args.engine,
        scheduler=args.scheduler,
        force=args.force,
        progress="quiet" if args.quiet else "auto",
        timeout_s=args.timeout,
        prune=args.prune,
        plots=bool(args.plots),
        html=bool(args.html),
        catalog=args.catalog,
        allow_empty=bool(args.allow_empty),
    )
    for e in result.output_errors:  # figures and pages the workers drew
        print(f"relayid batch: {e}", file=sys.stderr)
    if args.plots:
        # the inputs skipped as unchanged whose figures are missing or older than the report
        from .plot import plot_batch

        written, errors = plot_batch(result.rows, args.out, args.config, force=False)
        for e in errors:
            print(f"relayid batch: {e}", file=sys.stderr)
        if not args.quiet:
            n = len(written) + sum(f.endswith(".png") for f in result.drawn)
            print(f"relayid batch: {count(n, 'figure')} written", file=sys.stderr)
        if errors:
            return 1
    if args.html and _is_url(args.out):
        if not args.quiet:
            print(
                f"relayid batch: the pages are in {args.out}/reports/; index.html is written"
                " for a local --out only",
                file=sys.stderr,
            )
    elif args.html:
        from .html import write_batch_html

        pages = write_batch_html(args.out, config=args.config, force=False)
        for e in pages.errors:
            print(f"relayid batch: {e}", file=sys.stderr)
        if not args.quiet:
            by_workers = sum(f.endswith(".html") for f in result.drawn)
            print(
                f"relayid batch: wrote {pages.index} "
                f"({count(len(pages.pages) + by_workers, 'page')} written, "
                f"{len(pages.kept) - by_workers} unchanged)",
                file=sys.stderr,
            )
        if pages.errors:
            return 1
    if args.tags:
        _write_tags(args, result)
    if result.output_errors:
        return 1
    return result.exit_code


def _check_tags_options(args: argparse.Namespace) -> None:
    """``--tags`` and ``--tag-pattern`` checked before any work (one line each)."""
    if args.tag_pattern is not None and not args.tags:
        raise ConfigError("--tag-pattern needs --tags OUT.csv|OUT.parquet")
    if not args.tags:
        return
    from .batch.tags import check_pattern, check_tags_target

    check_tags_target(args.tags)
    _tags_not_among_inputs(args.tags, args.inputs, args.out)
    if args.tag_pattern is not None:
        msg = check_pattern(args.tag_pattern)
        if msg:
            raise ConfigError(msg)


def _tags_not_among_inputs(tags: str, inputs: Sequence[str], out: str) -> None:
    """Refuse a tag file inside an input folder (outside ``--out``, which discovery skips):
    the next batch would take it for a recording."""

    def under(path: str, folder: str) -> bool:
        f = os.path.realpath(folder)
        return path == f or path.startswith(f.rstrip(os.sep) + os.sep)

    t = os.path.realpath(tags)
    if under(t, out):
        return
    for inp in inputs:
        if os.path.isdir(inp) and under(t, inp):
            raise ConfigError(
                f"{tags}: is inside the input folder {inp}; the next batch would read the tag "
                "file as a recording (write it into --out or elsewhere)"
            )


def _write_tags(args: argparse.Namespace, result: Any) -> None:
    from ._words import count
    from .batch.tags import write_batch_tags

    n, notes = write_batch_tags(
        args.tags, result.rows, args.out, config=args.config, pattern=args.tag_pattern
    )
    for note in notes:
        print(f"relayid batch: note: {note}", file=sys.stderr)
    if not args.quiet:
        print(f"relayid batch: wrote {args.tags} ({count(n, 'tag row')})", file=sys.stderr)


def _history(args: argparse.Namespace) -> int:
    import json

    from .batch import format_history, history, history_trend

    if args.timezone is not None:
        from ._zones import zone_of

        try:
            zone_of(args.timezone)
        except ValueError as err:
            raise ConfigError(f"--timezone: {err}") from None
    rows = history(args.loop, args.catalog)
    fmt = "json" if args.json else args.history_format
    if fmt == "json":
        doc = {"loop": args.loop, "history": rows, "trend": history_trend(rows)}
        _out(json.dumps(doc, indent=2), "the history")
    elif fmt == "csv":
        import csv
        import io

        from .batch.summary import csv_cell

        cols = [k for k in rows[0] if k != "Kp_ci95"] + ["Kp_ci95_low", "Kp_ci95_high"]
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow([csv_cell(c) for c in cols])
        for r in rows:
            ci = r.get("Kp_ci95") or [None, None]
            vals = {**r, "Kp_ci95_low": ci[0], "Kp_ci95_high": ci[1]}
            # formulas neutralised as in summary.csv (a loop or input named =HYPERLINK(...))
            w.writerow([csv_cell(vals.get(c)) for c in cols])
        _out(buf.getvalue(), "the history", end="")
    else:
        _out(format_history(args.loop, rows, args.timezone), "the history")
    return 0


def _add_tune_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """``relayid tune``: a saved report's tuning in a controller's form and units."""
    t = sub.add_parser(
        "tune",
        help="print a report's tuning in a controller's form and units (no reanalysis)",
        description="The tuning rows of a saved report in the ideal (ISA standard), series "
        "(interacting) or parallel (independent gains) form or a vendor block's parameters, "
        "Kc in u/y and (with the PV and OP ranges) in %/%, Ti and Td in s and min, the "
        "integral in repeats/min.",
    )
    t.add_argument("report", metavar="REPORT.json", help="a report of relayid analyze or batch")
    t.add_argument(
        "--form",
        default="all",
        help="ideal (isa, standard), series (interacting), parallel (independent), a vendor "
        "preset (siemens-pid-compact) or all: the three generic forms (default)",
    )
    _add_range_options(t)
    t.add_argument("--test", type=int, metavar="N", help="only test N (tests[].test)")
    t.add_argument("--json", action="store_true", help="print JSON instead of tables")


def _add_range_options(p: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """``--pv-range`` and ``--op-range``: the spans that make Kc %/%."""
    p.add_argument(
        "--pv-range",
        nargs=2,
        type=float,
        metavar=("LO", "HI"),
        help="the PV's (y's) range in its engineering units, e.g. the transmitter's 0 150",
    )
    p.add_argument(
        "--op-range",
        nargs=2,
        type=float,
        metavar=("LO", "HI"),
        help="the OP's (u's) range (default: 0 100 when u is in %%)",
    )


def _tune(args: argparse.Namespace) -> int:
    import json

    from .errors import ConfigError
    from .forms import format_forms, resolve_form
    from .report import read_report
    from .report.tune import tune_tests

    try:
        form = resolve_form(args.form)
    except ValueError as err:
        raise ConfigError(f"--form: {err}") from None
    _report, d = read_report(args.report)
    try:
        tests = tune_tests(d, args.test, args.pv_range, args.op_range)
    except ValueError as err:
        raise ConfigError(f"{args.report}: {err}") from None
    if not tests:
        what = "no analysed test" if args.test is None else f"no test {args.test}"
        raise ConfigError(f"{args.report}: {what} in the report")
    lines: list[str] = []
    for doc, head in tests:
        lines += ([""] if lines else []) + [head]
        if doc["rows"]:
            pct = doc["pv_range"] is not None and doc["op_range"] is not None
            lines.append(format_forms(doc["rows"], form, pct=pct, N=doc["N"]))
    if args.json:
        out = {"report": args.report, "form": form, "tests": [doc for doc, _ in tests]}
        _out(json.dumps(out, indent=2), "the tuning")
    else:
        _out("\n".join(lines), "the tuning")
    return 0


def _add_tests_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """``relayid tests``: the relay tests of a recording, segmentation only."""
    t = sub.add_parser(
        "tests",
        help="list the relay tests of a recording (times, periods, relay) without analysing them",
        description="The relay tests the analysis would find (its read, screen and segment "
        "steps, no estimates or fits): one line per phase of constant relay settings, then the "
        "stretches it would not analyse.  Exit status: 0 tests listed, 1 no relay test, 2 "
        "usage errors and unreadable input.",
    )
    t.add_argument("path", help="recording: CSV, Parquet, MCAP, ROS 1 bag or ROS 2 bag")
    _add_read_options(t)
    _add_analysis_options(t)
    t.add_argument("--json", action="store_true", help="print JSON instead of a table")


def _read_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The reading options of ``analyze`` and ``tests``: signals, format and reader options."""
    return {
        "u": args.u,
        "y": args.y,
        "sp": args.sp,
        "y0_from": args.y0_from,
        "format": args.format,
        "read_options": _read_options(args),
    }


def _analysis_options(args: argparse.Namespace, **extra: Any) -> Any:
    """The :class:`relayid.analyze.AnalysisOptions` of ``analyze`` and ``tests``."""
    from .analyze import AnalysisOptions

    return AnalysisOptions(
        u0=args.u0,
        y0=args.y0,
        u_min=args.u_min,
        u_max=args.u_max,
        scan_time=args.scan_time,
        start=args.start,
        end=args.end,
        test=args.test,
        **extra,
    )


def _tests(args: argparse.Namespace) -> int:
    import json

    from .survey import format_survey, survey_file

    doc = survey_file(args.path, **_read_kwargs(args), options=_analysis_options(args))
    if args.json:
        from ._json import finite_tree

        _out(json.dumps(finite_tree(doc), indent=2, allow_nan=False), "the tests")
    else:
        _out(format_survey(doc), "the tests")
    return 0


def _add_compare_parser(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """``relayid compare``: the change of each estimate between two reports' tests."""
    c = sub.add_parser(
        "compare",
        help="the change of each estimate between two reports (or two tests of one)",
        description="The change of each estimate from test A to test B with its significance, "
        "as `relayid history` judges it: starred (significant) when |B - A| exceeds "
        "sqrt(hA^2 + hB^2), hA and hB the half-widths of the two 95 % intervals.  A report "
        "names its test as REPORT.json#N (tests[].test; default: its first test).  Exit "
        "status: 0 compared, 2 usage errors and unreadable reports.",
    )
    c.add_argument("a", metavar="A.json[#N]", help="the first report (the reference)")
    c.add_argument(
        "b",
        metavar="B.json[#N]",
        nargs="?",
        help="the second report (default: A again, with --tests)",
    )
    c.add_argument(
        "--tests",
        nargs=2,
        type=int,
        metavar=("N", "M"),
        help="compare test N of A with test M of B (or of A, without B)",
    )
    c.add_argument("--json", action="store_true", help="print JSON instead of a table")


def _compare(args: argparse.Namespace) -> int:
    import json

    from ._json import finite_tree
    from .compare import compare_reports, format_comparison

    doc = compare_reports(args.a, args.b, tests=args.tests)
    if args.json:
        _out(json.dumps(finite_tree(doc), indent=2, allow_nan=False), "the comparison")
    else:
        _out(format_comparison(doc), "the comparison")
    return 0


def _simulate(args: argparse.Namespace) -> int:
    from .errors import ConfigError
    from .io.writers import write_log
    from .plant import Plant, parse_coefficients
    from .records import parse_iso_time
    from .simulate import Relay, simulate

    plant = Plant(
        parse_coefficients(args.num, "--num"),
        parse_coefficients(args.den, "--den"),
        args.delay,
        args.gain,
    )
    names = [n.strip() for n in args.names.split(",")]
    if len(names) != 3 or not all(names):
        raise ConfigError("--names takes three comma-separated names: u,y,sp")
    try:
        epoch = parse_iso_time(args.start_time) if args.start_time else None
    except ValueError:
        raise ConfigError(f"--start-time: {args.start_time!r} is not ISO 8601") from None
    try:
        sim = simulate(
            plant,
            Relay(args.h, args.delta_i, args.delta_o, args.hysteresis),
            duration=args.duration,
            scan_time=args.scan_time,
            u0=args.u0,
            y0=args.y0,
            pre_time=args.pre,
            post_time=args.post,
            noise_std=args.noise_std,
            seed=args.seed,
            record_every=args.record_every,
        )
    except ValueError as err:
        raise ConfigError(f"simulate: {err}") from err
    series = sim.series(dict(zip(("u", "y", "sp"), names, strict=True)), with_sp=not args.no_sp)
    out = args.output
    try:
        write_log(out, series, epoch)
    except ValueError as err:
        raise ConfigError(str(err)) from None
    print(f"relayid: wrote {len(sim.t)} samples to {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
