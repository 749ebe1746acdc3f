"""What a batch says: the start and end lines, the empty-batch line, the non-UTF-8 names, the
progress mode."""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from typing import IO, Any

from ..._store import is_url
from ...config import LoopSpec
from ..plan import (
    Found,
)
from .result import BatchOptions, BatchResult


def _text_names(found: list[Found], stream: IO[str]) -> tuple[list[Found], list[str]]:
    """The inputs whose path is UTF-8 text, and the others (a name with a byte such as 0xff:
    its surrogates aborted the whole batch in the catalog) as escaped text, each said on
    ``stream`` as a failure (even when quiet)."""
    ok: list[Found] = []
    bad: list[str] = []
    for f in found:
        try:
            f.key.encode("utf-8")
            f.relpath.encode("utf-8")
            ok.append(f)
        except UnicodeEncodeError:
            bad.append(os.fsencode(f.display).decode("utf-8", "backslashreplace"))
            print(
                f"relayid batch: {bad[-1]}: failed: the file name is not UTF-8 text (the "
                "catalog, reports and summaries name inputs by text); rename the file",
                file=stream,
            )
    return ok, bad


def _say_catalog(say: Callable[[str], None], out: str, given: Any, path: str) -> None:
    if is_url(out) and given is None:
        say(f"relayid batch: the catalog of {out} is {path}")


def _say_empty(result: BatchResult, say: Callable[[str], None], stream: IO[str]) -> None:
    """The line of a batch that had nothing to analyse: an error (exit 1) unless
    ``allow_empty``, when it is a note (printed unless quiet)."""
    why = (
        f"the {result.ignored} recording(s) found matched no loop"
        if result.ignored
        else "no recording found under the inputs"
        + (f" ({_passed_text(result.passed_over)} not analysed)" if result.passed_over else "")
    )
    if result.allow_empty:
        say(f"relayid batch: nothing to analyse: {why} (--allow-empty: exit 0)")
    else:  # a failure: said even when quiet
        print(
            f"relayid batch: error: nothing to analyse: {why} (--allow-empty accepts that)",
            file=stream,
        )


def _passed_text(passed: Mapping[str, int]) -> str:
    """``".xlsx 3, not a recording 2"``."""
    return ", ".join(f"{k} {n}" for k, n in passed.items())


def _printer(stream: IO[str], mode: str) -> Callable[[str], None]:
    """Print a line of the batch's own (not a result's) on ``stream``, unless ``quiet``."""

    def say(m: str) -> None:
        if mode != "quiet":
            print(m, file=stream)

    return say


def _progress_mode(progress: str, stream: IO[str]) -> str:
    """``progress``, ``"auto"`` resolved: a bar on a terminal, else log lines."""
    if progress != "auto":
        return progress
    return "bar" if getattr(stream, "isatty", lambda: False)() else "log"


def _start_line(
    found: Sequence[Found],
    pairs: Sequence[tuple[Found, LoopSpec]],
    ignored: int,
    skipped: int,
    todo: Sequence[int],
    opts: BatchOptions,
    dask_client: Any,
) -> str:
    n_jobs = opts.n_jobs
    where = (
        f"{n_jobs} local worker{'s' if n_jobs > 1 else ''}"
        if opts.engine == "local"
        else f"dask at {opts.scheduler}"
        if opts.scheduler
        else (f"a dask LocalCluster of {n_jobs}" if dask_client is None else "dask")
    )
    msg = f"relayid batch: {len(found)} recording{'s' if len(found) != 1 else ''}"
    msg += f", {len(pairs)} input x loop"
    if ignored:
        msg += f" ({ignored} matched no loop, ignored)"
    msg += f"; {skipped} unchanged since the last run, skipped"
    msg += f"; processing {len(todo)}" + (f" on {where}" if todo else "")
    return msg


def _end_line(result: BatchResult, n_done: int) -> str:
    rate = result.processed / result.elapsed_s if result.elapsed_s > 0 else 0.0
    return (
        f"relayid batch: {n_done} input x loop: {result.ok} ok, {result.failed} failed, "
        + (f"{len(result.bad_names)} not named in UTF-8, " if result.bad_names else "")
        + f"{result.skipped} skipped (unchanged) in {result.elapsed_s:.1f} s"
        + (f" ({rate:.1f}/s)" if result.processed else "")
        + (f"; {result.pruned} gone since the last run, pruned" if result.pruned else "")
        + (
            f"; {result.stale} no longer among the inputs, kept (--prune drops them)"
            if result.stale
            else ""
        )
        + (
            f"; {sum(result.passed_over.values())} other file(s) not analysed "
            f"({_passed_text(result.passed_over)})"
            if result.passed_over
            else ""
        )
        + f"; summary in {result.summary_csv}"
    )
