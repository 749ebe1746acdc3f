"""``relayid batch`` (with its figures, pages and tag file) and ``relayid history``."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from typing import Any

from ..errors import ConfigError
from .analyze import _is_url
from .options import _out


def _batch(args: argparse.Namespace) -> int:
    from .._words import count
    from ..batch import run_batch

    if args.plots:  # a missing extra fails before any work
        from ..plot import require_matplotlib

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
    if args.plots and _batch_figures(args, result):
        return 1
    if args.html and _is_url(args.out):
        if _store_index(args, result):
            return 1
    elif args.html:
        from ..html import write_batch_html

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


def _batch_figures(args: argparse.Namespace, result: Any) -> bool:
    """The figures of the inputs skipped as unchanged whose figures are missing or older than
    the report (on a store: missing); True when one failed."""
    from .._words import count

    if _is_url(args.out):
        from ..batch.sink import write_store_figures

        written, errors = write_store_figures(args.out, result.rows, args.config)
    else:
        from ..plot import plot_batch

        written, errors = plot_batch(result.rows, args.out, args.config, force=False)
    for e in errors:
        print(f"relayid batch: {e}", file=sys.stderr)
    if not args.quiet:
        n = len(written) + sum(f.endswith(".png") for f in result.drawn)
        print(f"relayid batch: {count(n, 'figure')} written", file=sys.stderr)
    return bool(errors)


def _store_index(args: argparse.Namespace, result: Any) -> bool:
    """``index.html`` of a batch on a store (:func:`relayid.batch.sink.write_store_index`);
    True when a report has no page."""
    from .._words import count
    from ..batch.sink import write_store_index

    pages = write_store_index(args.out, result.rows, result.catalog, args.config)
    for e in pages.errors:
        print(f"relayid batch: {e}", file=sys.stderr)
    if not args.quiet:
        by_workers = sum(f.endswith(".html") for f in result.drawn)
        print(
            f"relayid batch: wrote {pages.index} ({count(len(pages.pages) + by_workers, 'page')}"
            " written)",
            file=sys.stderr,
        )
    return bool(pages.errors)


def _check_tags_options(args: argparse.Namespace) -> None:
    """``--tags`` and ``--tag-pattern`` checked before any work (one line each)."""
    if args.tag_pattern is not None and not args.tags:
        raise ConfigError("--tag-pattern needs --tags OUT.csv|OUT.parquet")
    if not args.tags:
        return
    from ..batch.tags import check_pattern, check_tags_target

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
    from .._words import count
    from ..batch.tags import write_batch_tags

    n, notes = write_batch_tags(
        args.tags, result.rows, args.out, config=args.config, pattern=args.tag_pattern
    )
    for note in notes:
        print(f"relayid batch: note: {note}", file=sys.stderr)
    if not args.quiet:
        print(f"relayid batch: wrote {args.tags} ({count(n, 'tag row')})", file=sys.stderr)


def _history(args: argparse.Namespace) -> int:
    import json

    from ..batch import format_history, history, history_trend

    if args.timezone is not None:
        from .._zones import zone_of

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

        from ..batch.summary import csv_cell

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
