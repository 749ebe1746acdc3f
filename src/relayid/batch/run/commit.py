"""Committing each result (its report file, then its catalog row), running the tasks on the engine,
and pruning the results gone since the last run."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

from ..._version import __version__
from ...catalog import Catalog, PreviousResult
from ...config import LoopSpec
from ...errors import BatchError
from ..engines import run_dask, run_local
from ..plan import (
    Found,
    Task,
)
from ..progress import Progress
from ..sink import Sink
from ..summary import summary_row
from .result import BatchOptions, BatchResult, _OutputFailed


class _Committer:
    """Commits each result as it comes: the report file first, then the catalog row (a
    committed ``ok`` row always has its report), then the summary rows."""

    def __init__(
        self,
        sink: Sink,
        cat: Catalog,
        pairs: Sequence[tuple[Found, LoopSpec]],
        names: Sequence[str],
        stats: dict[str, tuple[int | None, int | None, str | None]],
        rows: list[list[dict[str, Any]] | None],
        todo: Sequence[int],
        result: BatchResult,
        outputs: tuple[str, ...] = (),
    ) -> None:
        self.sink, self.out, self.cat, self.pairs, self.names = sink, sink.out, cat, pairs, names
        self.stats, self.rows, self.todo, self.result = stats, rows, todo, result
        self.prog: Progress | None = None
        self.tasks = [Task(pairs[i][0].key, pairs[i][1], outputs) for i in todo]

    def _record(self, **row: Any) -> None:
        import sqlite3

        try:
            self.cat.record(**row)
        except (OSError, sqlite3.Error) as err:  # "database or disk is full"
            raise _OutputFailed(self.cat.path, err) from err

    def _drawings(self, rel: str, res: Mapping[str, Any]) -> None:
        if res.get("output_error"):
            self.result.output_errors.append(str(res["output_error"]))
        try:
            self.result.drawn += _write_drawings(self.sink, rel, res)
        except OSError as err:  # the report stands; the figure is said to have failed
            self.result.output_errors.append(f"{rel}: cannot write its figure or page ({err})")

    def __call__(self, j: int, res: dict[str, Any]) -> None:
        i = self.todo[j]
        f, s = self.pairs[i]
        size, mtime, sha = self.stats[f.key]
        if sha is None and res.get("sha256"):
            sha = str(res["sha256"])
            self.stats[f.key] = (size, mtime, sha)  # (the input's other loops)
        rel = self.names[i]
        status, error = res["status"], res.get("error")
        if status == "ok":
            try:
                self.sink.write(rel, res["report_json"].encode("utf-8"))
            except OSError as err:  # a full disk, a read-only or vanished --out
                raise _OutputFailed(self.sink.where(rel), err) from err
            self._drawings(rel, res)
        else:  # a stale report of older content (or of a killed run) goes with the failure
            self.sink.remove(rel)  # the name is this input x loop's alone
        self._record(
            input=f.key,
            loop=s.name,
            display=f.display,
            size=size,
            mtime_ns=mtime,
            sha256=sha,
            config_hash=s.config_hash,
            status=status,
            error=error,
            report=rel if status == "ok" else None,
            tool_version=__version__,
            run_id=self.result.run_id,
            duration_s=res.get("duration_s"),
            summary=res.get("fields") or {},
            recorded_at=res.get("recorded_at"),
        )
        self.rows[i] = summary_row(
            f, s, status, error, res.get("fields") or {}, rel if status == "ok" else None, sha
        )
        self.result.processed += 1
        self.result.bytes_read += int(res.get("bytes_read") or 0)
        if self.prog is not None:
            self.prog.update(status, s.name, f.display, error)


def _write_drawings(sink: Sink, rel: str, res: Mapping[str, Any]) -> list[str]:
    """Write the figures and the page a worker drew for the report ``rel`` (after it, so
    that they are newer than it); returns the files written."""
    written: list[str] = []
    if res.get("pngs"):
        from ...plot import figure_targets

        stem = os.path.splitext(os.path.basename(rel))[0]
        first = "figures/" + stem + ".png"
        targets = figure_targets(first, len(res["pngs"]), res.get("png_labels"))
        for data, target in zip(res["pngs"], targets, strict=True):
            written.append(sink.write(target.replace(os.sep, "/"), data))
    if res.get("page_html"):
        from ...html import page_rel

        written.append(sink.write(page_rel(rel), res["page_html"].encode("utf-8")))
    return written


def _run_tasks(commit: _Committer, opts: BatchOptions, client: Any) -> None:
    """Run the tasks on the engine, committing each result; a result that cannot be written
    stops the batch with what it finished kept."""
    result = commit.result
    stopped: _OutputFailed | None = None
    try:
        if commit.tasks and opts.engine == "local":
            run_local(commit.tasks, opts.n_jobs, commit, opts.timeout_s)
        elif commit.tasks:
            run_dask(commit.tasks, client, commit)
    except _OutputFailed as err:
        stopped = err
    finally:
        if commit.prog is not None:
            commit.prog.close()
        done_rows = [rs[0] for rs in commit.rows if rs is not None]
        result.ok = sum(r["status"] == "ok" for r in done_rows)
        result.failed = sum(r["status"] == "failed" for r in done_rows)
        try:
            commit.cat.finish_run(
                result.run_id, n_ok=result.ok, n_failed=result.failed, n_skipped=result.skipped
            )
        except Exception:  # (the disk that stopped the batch may refuse this too)
            if stopped is None:
                raise
    if stopped is not None:
        raise BatchError(
            f"{stopped.path}: cannot write ({stopped.reason}): the batch stopped after "
            f"{result.processed} of {len(commit.todo)} input x loop; what it finished is kept "
            f"in {commit.out} (reports and catalog rows); free the space and rerun to do the rest"
        )


def _prune(
    sink: Sink,
    cat: Catalog,
    previous: Mapping[tuple[str, str], PreviousResult],
    pairs: Sequence[tuple[Found, LoopSpec]],
    names: Sequence[str],
    prune: bool,
) -> tuple[int, int]:
    """Results of input x loop pairs gone since the last run: dropped with their reports
    (``prune``) or kept; returns (pruned, stale)."""
    current = {(f.key, s.name) for f, s in pairs}
    gone = sorted(k for k in previous if k not in current)
    if not prune:
        return 0, len(gone)
    in_use = set(names)
    for key in gone:
        rep = previous[key].report
        if rep and rep not in in_use:  # (a name handed on to a current pair stays)
            sink.remove(rep)
        cat.forget(*key)
    return len(gone), 0
