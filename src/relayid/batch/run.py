"""Running a batch: :func:`run_batch` checks the options, plans (:mod:`.plan`), runs the
analyses on an engine (:mod:`.engines`), commits each result -- its report file first, then
its catalog row, so a killed batch rerun ends complete and consistent -- prunes what is gone,
and writes the summary (:mod:`.summary`)."""

from __future__ import annotations

import json
import math
import os
import stat
import sys
import time
from collections.abc import Iterator, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from typing import IO, Any

from .._fs import atomic_write_text
from .._version import __version__
from ..catalog import CATALOG_NAME, Catalog
from ..config import BatchConfig, LoopSpec, default_config, load_config
from ..errors import BatchError, ConfigError, MissingExtraError
from .engines import ENGINES, dask_session, one_blas_thread_per_worker, run_dask, run_local
from .plan import Found, Task, allocate_names, discover, input_size, inside
from .progress import Progress
from .summary import summary_row, write_summary

_LOCK_NAME = ".relayid-batch.lock"


class _OutputFailed(Exception):
    """Writing a result into ``--out`` failed: the batch stops (see :func:`run_batch`)."""

    def __init__(self, path: str, err: BaseException) -> None:
        super().__init__(path)
        self.path = path
        self.reason = getattr(err, "strerror", None) or str(err) or type(err).__name__


# ---------------------------------------------------------------------------- the run


@dataclass
class BatchResult:
    """What :func:`run_batch` did."""

    out: str
    rows: list[dict[str, Any]] = field(default_factory=list)  # the summary, one per input x loop
    processed: int = 0  # analysed in this run
    skipped: int = 0  # unchanged since the last run
    ok: int = 0
    failed: int = 0
    ignored: int = 0  # recordings that matched no loop
    hashed: int = 0  # inputs the parent read for their SHA-256 (a changed size or mtime)
    pruned: int = 0  # results of input x loop pairs gone since the last run, dropped (prune)
    stale: int = 0  # such results kept (no prune)
    elapsed_s: float = 0.0
    run_id: int = 0
    notes: list[str] = field(default_factory=list)

    @property
    def exit_code(self) -> int:
        """0 every input x loop succeeded (or was unchanged), 1 some failed."""
        return 1 if self.failed else 0

    @property
    def summary_csv(self) -> str:
        return os.path.join(self.out, "summary.csv")

    @property
    def summary_parquet(self) -> str:
        return os.path.join(self.out, "summary.parquet")


@contextmanager
def _lock(out: str) -> Iterator[None]:
    path = os.path.join(out, _LOCK_NAME)
    f = open(path, "a+")
    try:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - Windows: no lock
            yield
            return
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise BatchError(f"{out}: another relayid batch is writing here") from None
        try:
            yield
        finally:
            fcntl.flock(f.fileno(), fcntl.LOCK_UN)
    finally:
        f.close()


def _clean_tmp(*dirs: str) -> None:
    """Remove temporary files a killed run left behind (we hold the lock: none is live)."""
    for d in dirs:
        try:
            names = os.listdir(d)
        except OSError:
            continue
        for n in names:
            if n.startswith(".tmp-"):
                try:
                    os.unlink(os.path.join(d, n))
                except OSError:
                    pass


def run_batch(
    inputs: Sequence[str | os.PathLike[str]],
    out: str | os.PathLike[str],
    *,
    config: str | os.PathLike[str] | BatchConfig | None = None,
    jobs: int | None = None,
    engine: str = "local",
    scheduler: str | None = None,
    force: bool = False,
    progress: str = "auto",
    stream: IO[str] | None = None,
    dask_client: Any = None,
    timeout_s: float | None = None,
    prune: bool = False,
) -> BatchResult:
    """Analyse many recordings into ``out``; see the module docstring.

    Parameters
    ----------
    inputs : files, folders or globs
    out : the output folder (created)
    config : a loop configuration (path or :class:`~relayid.config.BatchConfig`); None: one loop
        ``default`` over every input, signals picked by name
    jobs : workers (default: the number of CPUs)
    engine : ``"local"`` (a process pool; ``jobs=1`` runs in this process) or ``"dask"``
    scheduler : the address of a ``dask.distributed`` scheduler; None starts a ``LocalCluster``
    force : redo every input, changed or not
    progress : ``"auto"`` (a bar on a terminal, log lines otherwise), ``"bar"``, ``"log"`` or
        ``"quiet"`` (failures only)
    stream : where progress goes (default ``sys.stderr``)
    dask_client : an existing ``dask.distributed.Client`` to use (``engine="dask"``)
    timeout_s : fail an input still running after this many seconds (local engine only: a
        dask task cannot be stopped once it runs); None: no limit
    prune : drop the catalog results and the reports of input x loop pairs that this run no
        longer has (a deleted input, a removed loop); their history rows stay

    Raises
    ------
    ConfigError
        Invalid config, engine or jobs (before any work starts).
    BatchError
        An input does not exist, the output folder is in use, the scheduler is unreachable.
    MissingExtraError
        ``engine="dask"`` without dask installed.
    """
    t_start = time.monotonic()
    stream = stream or sys.stderr
    out_s = os.fspath(out)
    if engine not in ENGINES:
        raise ConfigError(f"unknown engine {engine!r}; choose local or dask")
    if jobs is not None and jobs < 1:
        raise ConfigError(f"--jobs must be at least 1, not {jobs}")
    if scheduler and engine != "dask":
        raise ConfigError("--scheduler needs --engine dask")
    if timeout_s is not None and not (timeout_s > 0 and math.isfinite(timeout_s)):
        raise ConfigError(f"--timeout must be a positive number of seconds, not {timeout_s}")
    if timeout_s is not None and engine != "local":
        raise ConfigError(
            "--timeout works with the local engine only (a dask task cannot be stopped)"
        )
    if progress not in ("auto", "bar", "log", "quiet"):
        raise ConfigError(f"unknown progress mode {progress!r}")
    n_jobs = jobs or os.cpu_count() or 1
    if engine == "local" and n_jobs > 1:
        one_blas_thread_per_worker()
    if isinstance(config, BatchConfig):
        cfg = config
    elif config is not None:
        cfg = load_config(config)
    else:
        cfg = default_config()
    if engine == "dask" and dask_client is None:
        try:
            import dask.distributed  # noqa: F401
        except ImportError as err:
            raise MissingExtraError(
                "the dask engine needs dask.distributed: pip install 'relayid[dask]'"
            ) from err
    if os.path.exists(out_s) and not os.path.isdir(out_s):
        raise BatchError(f"{out_s}: the output must be a folder")

    found, notes = discover(inputs, exclude=[out_s])
    pairs: list[tuple[Found, LoopSpec]] = []
    ignored = 0
    for f in found:
        specs = cfg.loops_for(f.relpath)
        if not specs:
            ignored += 1
        pairs.extend((f, s) for s in specs)

    if progress == "auto":
        progress = "bar" if getattr(stream, "isatty", lambda: False)() else "log"
    say = (lambda m: None) if progress == "quiet" else (lambda m: print(m, file=stream))
    for n in notes:
        say(f"relayid batch: warning: {n}")

    reports_dir = os.path.join(out_s, "reports")
    if os.path.islink(reports_dir) or (
        os.path.lexists(reports_dir) and not os.path.isdir(reports_dir)
    ):
        what = (
            f"a symlink to {os.readlink(reports_dir)}"
            if os.path.islink(reports_dir)
            else ("not a folder")
        )
        raise BatchError(f"{reports_dir}: is {what}; relayid writes only inside --out (remove it)")
    os.makedirs(reports_dir, exist_ok=True)
    result = BatchResult(out_s, ignored=ignored, notes=notes)
    with ExitStack() as stack:
        stack.enter_context(_lock(out_s))
        cat = stack.enter_context(Catalog(os.path.join(out_s, CATALOG_NAME)))
        _clean_tmp(out_s, reports_dir)
        previous = cat.previous()
        names = allocate_names(pairs, previous)
        for n in names:
            inside(out_s, n)
        stats: dict[str, tuple[int | None, int | None, str | None]] = {}
        # an input whose size and modification time are those of the last run keeps its
        # SHA-256 (as git's index and rsync do): a scheduled rerun over large exports reads
        # only what changed.  An input the catalog has never seen (and every input under
        # --force) is analysed whatever its hash, so the parent does not read it: the
        # worker's report carries the SHA-256 of the bytes it analysed.
        known: dict[str, tuple[int | None, int | None, str | None]] = {}
        for p in previous.values():
            if p.sha256 is not None and p.size is not None and p.mtime_ns is not None:
                known[p.input] = (p.size, p.mtime_ns, p.sha256)
        hashed = 0
        for f, _s in pairs:
            if f.key not in stats:
                try:
                    from ..io import file_sha256

                    st = os.stat(f.key)
                    if not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)):
                        raise OSError("not a regular file")  # a FIFO would block the hash
                    size, mtime = input_size(f.key, st), st.st_mtime_ns
                    old = known.get(f.key)
                    if not force and old is not None and old[:2] == (size, mtime):
                        stats[f.key] = old
                    elif force or old is None:
                        stats[f.key] = (size, mtime, None)  # the worker's hash, below
                    else:
                        stats[f.key] = (size, mtime, file_sha256(f.key))
                        hashed += 1
                except OSError:
                    stats[f.key] = (None, None, None)  # the worker reports why
        result.hashed = hashed
        rows: list[list[dict[str, Any]] | None] = [None] * len(pairs)
        todo: list[int] = []
        for i, (f, s) in enumerate(pairs):
            prev = previous.get((f.key, s.name))
            sha = stats[f.key][2]
            if (
                not force
                and prev is not None
                and prev.status == "ok"
                and sha is not None
                and prev.sha256 == sha
                and prev.config_hash == s.config_hash
                and prev.tool_version == __version__
                and prev.report == names[i]
                and os.path.isfile(os.path.join(out_s, names[i]))
            ):
                rows[i] = summary_row(f, s, "skipped", None, prev.summary, names[i], sha)
            else:
                todo.append(i)
        result.skipped = len(pairs) - len(todo)
        client = None
        if todo and engine == "dask":  # connect before any work starts
            client = stack.enter_context(dask_session(scheduler, n_jobs, dask_client))

        where = (
            f"{n_jobs} local worker{'s' if n_jobs > 1 else ''}"
            if engine == "local"
            else f"dask at {scheduler}"
            if scheduler
            else (f"a dask LocalCluster of {n_jobs}" if dask_client is None else "dask")
        )
        msg = f"relayid batch: {len(found)} recording{'s' if len(found) != 1 else ''}"
        msg += f", {len(pairs)} input x loop"
        if ignored:
            msg += f" ({ignored} matched no loop, ignored)"
        msg += f"; {result.skipped} unchanged since the last run, skipped"
        msg += f"; processing {len(todo)}" + (f" on {where}" if todo else "")
        say(msg)

        run_id = cat.start_run(
            tool_version=__version__,
            config_path=os.path.abspath(cfg.path) if cfg.path else None,
            config_sha256=cfg.sha256,
            engine=engine,
            jobs=n_jobs,
            inputs=json.dumps([os.fspath(i) for i in inputs]),
            n_tasks=len(pairs),
        )
        result.run_id = run_id
        prog = Progress(len(todo), stream, progress)
        tasks = [Task(pairs[i][0].key, pairs[i][1]) for i in todo]

        def _record(**row: Any) -> None:
            import sqlite3

            try:
                cat.record(**row)
            except (OSError, sqlite3.Error) as err:  # "database or disk is full"
                raise _OutputFailed(cat.path, err) from err

        def on_result(j: int, res: dict[str, Any]) -> None:
            i = todo[j]
            f, s = pairs[i]
            size, mtime, sha = stats[f.key]
            if sha is None and res.get("sha256"):
                sha = str(res["sha256"])
                stats[f.key] = (size, mtime, sha)  # (the input's other loops)
            rel = names[i]
            status, error = res["status"], res.get("error")
            # The file first, then the row: a committed ``ok`` row always has its report.
            if status == "ok":
                try:
                    atomic_write_text(inside(out_s, rel), res["report_json"])
                except OSError as err:  # a full disk, a read-only or vanished --out
                    raise _OutputFailed(os.path.join(out_s, rel), err) from err
            else:  # a stale report of older content (or of a killed run) goes with the failure
                try:
                    os.unlink(inside(out_s, rel))  # the name is this input x loop's alone
                except OSError:
                    pass
            _record(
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
                run_id=run_id,
                duration_s=res.get("duration_s"),
                summary=res.get("fields") or {},
                recorded_at=res.get("recorded_at"),
            )
            rows[i] = summary_row(
                f, s, status, error, res.get("fields") or {}, rel if status == "ok" else None, sha
            )
            result.processed += 1
            prog.update(status, s.name, f.display, error)

        stopped: _OutputFailed | None = None
        try:
            if tasks and engine == "local":
                run_local(tasks, n_jobs, on_result, timeout_s)
            elif tasks:
                run_dask(tasks, client, on_result)
        except _OutputFailed as err:
            stopped = err
        finally:
            prog.close()
            done_rows = [rs[0] for rs in rows if rs is not None]
            result.ok = sum(r["status"] == "ok" for r in done_rows)
            result.failed = sum(r["status"] == "failed" for r in done_rows)
            try:
                cat.finish_run(
                    run_id, n_ok=result.ok, n_failed=result.failed, n_skipped=result.skipped
                )
            except Exception:  # (the disk that stopped the batch may refuse this too)
                if stopped is None:
                    raise
        if stopped is not None:
            raise BatchError(
                f"{stopped.path}: cannot write ({stopped.reason}): the batch stopped after "
                f"{result.processed} of {len(todo)} input x loop; what it finished is kept in "
                f"{out_s} (reports and catalog rows); free the space and rerun to do the rest"
            )
        current = {(f.key, s.name) for f, s in pairs}
        gone = sorted(k for k in previous if k not in current)
        in_use = set(names)
        for key in gone if prune else ():
            rep = previous[key].report
            if rep and rep not in in_use:  # (a name handed on to a current pair stays)
                try:
                    os.unlink(inside(out_s, rep))
                except OSError:
                    pass
            cat.forget(*key)
        result.pruned = len(gone) if prune else 0
        result.stale = 0 if prune else len(gone)
    pairs_done = [rs for rs in rows if rs is not None]
    result.rows = [r for rs in pairs_done for r in rs]
    try:
        write_summary(result.rows, out_s)
    except OSError as err:
        raise BatchError(
            f"{out_s}: cannot write the summary ({err.strerror or err}); the reports and "
            "catalog rows of this run are kept: rerun to write it"
        ) from err
    result.elapsed_s = time.monotonic() - t_start
    rate = result.processed / result.elapsed_s if result.elapsed_s > 0 else 0.0
    say(
        f"relayid batch: {len(pairs_done)} input x loop: {result.ok} ok, {result.failed} failed, "
        f"{result.skipped} skipped (unchanged) in {result.elapsed_s:.1f} s"
        + (f" ({rate:.1f}/s)" if result.processed else "")
        + (f"; {result.pruned} gone since the last run, pruned" if result.pruned else "")
        + (
            f"; {result.stale} no longer among the inputs, kept (--prune drops them)"
            if result.stale
            else ""
        )
        + f"; summary in {result.summary_csv}"
    )
    return result
