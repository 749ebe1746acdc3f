"""The command line's parser: ``relayid`` and its subcommands with their options and help."""

from __future__ import annotations

import argparse

from .._version import __version__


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
