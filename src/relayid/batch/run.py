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
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from typing import IO, Any

from .._fs import inside
from .._store import is_url
from .._store import join as _url_join
from .._version import __version__
from ..catalog import CATALOG_NAME, Catalog, PreviousResult
from ..config import BatchConfig, LoopSpec, default_config, load_config
from ..errors import BatchError, ConfigError, MissingExtraError
from .engines import ENGINES, dask_session, one_blas_thread_per_worker, run_dask, run_local
from .plan import (
    LOCK_NAME,
    OUT_FILES,
    OUT_FOLDERS,
    Found,
    Stats,
    Task,
    allocate_names,
    discover,
    input_stats,
    pair_loops,
    unchanged,
)
from .progress import Progress
from .sink import Sink, sink_for
from .summary import summary_files, summary_row

_LOCK_NAME = LOCK_NAME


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
    #: figures and pages the workers drew (plots, html), as written; the drawings that failed
    drawn: list[str] = field(default_factory=list)
    output_errors: list[str] = field(default_factory=list)
    #: inputs left out because their file name is not UTF-8 text (as found, escaped)
    bad_names: list[str] = field(default_factory=list)
    #: files found in folders or by globs that are not analysed, by reason (``".xlsx"``,
    #: ``"not a recording"``)
    passed_over: dict[str, int] = field(default_factory=dict)
    #: nothing to analyse: no recording under the inputs, or none that matched a loop
    empty: bool = False
    #: ``allow_empty``: a batch with nothing to analyse succeeds
    allow_empty: bool = False

    @property
    def exit_code(self) -> int:
        """0 every input x loop succeeded (or was unchanged), 1 some failed, or there was
        nothing to analyse (unless :attr:`allow_empty`)."""
        if self.failed or self.bad_names:
            return 1
        return 1 if self.empty and not self.allow_empty else 0

    #: the catalog file (``DIR/catalog.sqlite``, ``--catalog PATH``, or for ``--out`` on a
    #: store a file under ``~/.cache/relayid/stores/``)
    catalog: str = ""
    #: bytes the workers fetched from stores for the inputs analysed (0 for local files)
    bytes_read: int = 0

    @property
    def summary_csv(self) -> str:
        return (
            _url_join(self.out, "summary.csv")
            if is_url(self.out)
            else (os.path.join(self.out, "summary.csv"))
        )

    @property
    def summary_parquet(self) -> str:
        return (
            _url_join(self.out, "summary.parquet")
            if is_url(self.out)
            else (os.path.join(self.out, "summary.parquet"))
        )


@contextmanager
def _lock(out: str, name: str = _LOCK_NAME) -> Iterator[None]:
    path = os.path.join(out, name)
    # O_NOFOLLOW: a symlink put there since the check is not followed (ELOOP)
    flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    try:
        fd = os.open(path, flags, 0o666)
    except OSError as err:
        raise BatchError(f"{path}: cannot open the lock file ({err.strerror or err})") from None
    f = os.fdopen(fd, "a+")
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


@dataclass(frozen=True)
class BatchOptions:
    """How a batch runs (see :func:`run_batch` for each field); :meth:`check` refuses a bad one
    before any work starts."""

    jobs: int | None = None
    engine: str = "local"
    scheduler: str | None = None
    force: bool = False
    progress: str = "auto"
    timeout_s: float | None = None
    prune: bool = False
    plots: bool = False
    html: bool = False

    def check(self) -> None:
        """Raise :class:`~relayid.errors.ConfigError` for an option that cannot work."""
        if self.engine not in ENGINES:
            raise ConfigError(f"unknown engine {self.engine!r}; choose local or dask")
        if self.jobs is not None and self.jobs < 1:
            raise ConfigError(f"--jobs must be at least 1, not {self.jobs}")
        if self.scheduler and self.engine != "dask":
            raise ConfigError("--scheduler needs --engine dask")
        t = self.timeout_s
        if t is not None and not (t > 0 and math.isfinite(t)):
            raise ConfigError(f"--timeout must be a positive number of seconds, not {t}")
        if t is not None and self.engine != "local":
            raise ConfigError(
                "--timeout works with the local engine only (a dask task cannot be stopped)"
            )
        if self.progress not in ("auto", "bar", "log", "quiet"):
            raise ConfigError(f"unknown progress mode {self.progress!r}")

    @property
    def n_jobs(self) -> int:
        return self.jobs or os.cpu_count() or 1

    @property
    def outputs(self) -> tuple[str, ...]:
        """What the workers draw besides the report (:attr:`relayid.batch.plan.Task.outputs`)."""
        return (*(("png",) if self.plots else ()), *(("page",) if self.html else ()))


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
    plots: bool = False,
    html: bool = False,
    allow_empty: bool = False,
    catalog: str | os.PathLike[str] | None = None,
) -> BatchResult:
    """Analyse many recordings into ``out``; see the package docstring.

    Parameters
    ----------
    inputs : files, folders, globs or URLs; out : the output folder (created) or URL prefix
    config : a loop configuration (path or :class:`~relayid.config.BatchConfig`); None: one loop
        ``default`` over every input, signals picked by name
    jobs : workers (default: the number of CPUs)
    engine : ``"local"`` (a process pool; ``jobs=1`` runs in this process) or ``"dask"``
    scheduler : the address of a ``dask.distributed`` scheduler; None starts a ``LocalCluster``
    force : redo every input, changed or not
    progress : ``"auto"`` (a bar on a terminal, log lines otherwise), ``"bar"``, ``"log"`` or
        ``"quiet"`` (failures only)
    stream : where progress goes (default ``sys.stderr``); dask_client : a ``Client`` to use
    timeout_s : fail an input still running after this many seconds (local engine only: a
        dask task cannot be stopped once it runs); None: no limit
    prune : drop the catalog results and the reports of input x loop pairs that this run no
        longer has (a deleted input, a removed loop); their history rows stay
    plots, html : the workers also draw each report's figures (``figures/<stem>.png``) and
        page (``reports/<name>.html``) from the recording they read; the driver writes them
        after the report (failures: :attr:`BatchResult.output_errors`)
    allow_empty : nothing to analyse exits 0 (by default 1 and a line: :attr:`BatchResult.empty`)
    catalog : the catalog file (default ``out/catalog.sqlite``; ``out`` a URL: one under
        ``~/.cache/relayid/stores/``, see :mod:`relayid.batch.sink`)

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
    opts = BatchOptions(jobs, engine, scheduler, force, progress, timeout_s, prune, plots, html)
    cfg = _prepare(opts, config, out_s, dask_client)
    state, cat_path = _state(out_s, catalog)
    found, pairs, result = _discovered(inputs, out_s, cfg, stream)
    result.allow_empty, result.catalog = allow_empty, cat_path
    say = _printer(stream, mode := _progress_mode(opts.progress, stream))
    for n in result.notes:
        say(f"relayid batch: warning: {n}")
    sink = sink_for(out_s)
    with ExitStack() as stack:
        cat = _open_catalog(stack, out_s, state, cat_path)
        previous = cat.previous()
        names, stats, rows, todo = _plan(out_s, pairs, previous, opts.force, result, sink)
        client = None
        if todo and opts.engine == "dask":  # connect before any work starts
            client = stack.enter_context(dask_session(opts.scheduler, opts.n_jobs, dask_client))
        say(_start_line(found, pairs, result.ignored, result.skipped, todo, opts, dask_client))
        _say_catalog(say, out_s, catalog, cat_path)
        result.run_id = _start_run(cat, cfg, opts, inputs, len(pairs))
        commit = _Committer(sink, cat, pairs, names, stats, rows, todo, result, opts.outputs)
        commit.prog = Progress(len(todo), stream, mode)
        _run_tasks(commit, opts, client)
        result.pruned, result.stale = _prune(sink, cat, previous, pairs, names, opts.prune)
    return _finish(result, rows, sink, t_start, say, stream)


def _open_catalog(stack: ExitStack, out: str, state: str, cat_path: str) -> Catalog:
    """Check a local ``out``'s entries and make its ``reports/``, take the lock beside the
    catalog, open the catalog, and clear what a killed run left in ``out``."""
    reports_dir = None if is_url(out) else _reports_dir(out)
    stack.enter_context(_lock(state, _lock_name(cat_path)))
    cat: Catalog = stack.enter_context(Catalog(cat_path))
    if reports_dir is not None:
        _clean_tmp(out, reports_dir)
    return cat


def _say_catalog(say: Callable[[str], None], out: str, given: Any, path: str) -> None:
    if is_url(out) and given is None:
        say(f"relayid batch: the catalog of {out} is {path}")


def _state(out: str, catalog: str | os.PathLike[str] | None) -> tuple[str, str]:
    """The local folder of the batch's lock and the catalog's path: ``out`` and
    ``out/catalog.sqlite``; ``--catalog PATH``'s folder and PATH; for ``out`` on a store (no
    ``--catalog``) ``~/.cache/relayid/stores/<name>-<hash>/catalog.sqlite``."""
    import hashlib

    from .plan import _safe

    if catalog is not None:
        path = os.path.abspath(os.fspath(catalog))
        if os.path.isdir(path):
            raise ConfigError(f"{path}: --catalog is a folder; give the catalog's file name")
    elif is_url(out):
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        digest = hashlib.sha256(out.encode()).hexdigest()[:8]
        tag = _safe(out.split("://", 1)[-1], 60) + "-" + digest
        path = os.path.join(base, "relayid", "stores", tag, CATALOG_NAME)
    else:
        return out, os.path.join(out, CATALOG_NAME)
    folder = os.path.dirname(path)
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as err:
        raise BatchError(f"{folder}: cannot make the catalog's folder ({err.strerror})") from None
    return folder, path


def _lock_name(cat_path: str) -> str:
    """The lock file beside a catalog: the usual name for ``catalog.sqlite``, else one per
    catalog file (two catalogs in one folder do not lock each other out)."""
    base = os.path.basename(cat_path)
    return _LOCK_NAME if base == CATALOG_NAME else f".{base}.lock"


def _discovered(
    inputs: Sequence[str | os.PathLike[str]], out: str, cfg: BatchConfig, stream: IO[str]
) -> tuple[list[Found], list[tuple[Found, LoopSpec]], BatchResult]:
    """The recordings under ``inputs`` (named in UTF-8), their input x loop pairs, and the
    result that starts with what discovery found (notes, the inputs that matched no loop, the
    files passed over, whether there is nothing to analyse)."""
    passed: dict[str, int] = {}
    found, notes = discover(inputs, exclude=[out], passed=passed)
    found, bad_names = _text_names(found, stream)
    pairs, ignored = pair_loops(found, cfg)
    result = BatchResult(out, ignored=ignored, notes=notes, bad_names=bad_names)
    result.passed_over = dict(sorted(passed.items(), key=lambda kv: (-kv[1], kv[0])))
    result.empty = not pairs
    return found, pairs, result


def _check_writable(out: str) -> None:
    """Create ``out`` and write a file there, before any work (a read-only ``--out`` was a
    PermissionError traceback from the lock file or ``reports/``).

    Raises
    ------
    BatchError
        One line naming the folder and the reason.
    """
    import tempfile

    try:
        os.makedirs(out, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".relayid-probe-", dir=out)
        os.close(fd)
        os.remove(probe)
    except OSError as err:
        raise BatchError(
            f"{out}: cannot write the output folder ({err.strerror or err}); give a --out "
            "relayid may write in"
        ) from None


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


def _finish(
    result: BatchResult,
    rows: list[list[dict[str, Any]] | None],
    out: Sink,
    t_start: float,
    say: Callable[[str], None],
    stream: IO[str] | None = None,
) -> BatchResult:
    """The summary rows of the pairs done, written; the time taken; the last line said."""
    pairs_done = [rs for rs in rows if rs is not None]
    result.rows = [r for rs in pairs_done for r in rs]
    _write_summary(result.rows, out)
    result.elapsed_s = time.monotonic() - t_start
    say(_end_line(result, len(pairs_done)))
    if result.empty:
        _say_empty(result, say, stream or sys.stderr)
    return result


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


def _plan(
    out: str,
    pairs: Sequence[tuple[Found, LoopSpec]],
    previous: Mapping[tuple[str, str], PreviousResult],
    force: bool,
    result: BatchResult,
    sink: Sink | None = None,
) -> tuple[list[str], Stats, list[list[dict[str, Any]] | None], list[int]]:
    """The report name of each pair (checked to be inside ``out``), the inputs' stats, the
    summary rows of the unchanged pairs and the indices of the pairs to do (``result``: how
    many inputs were hashed, how many pairs are skipped)."""
    names = allocate_names(pairs, previous)
    for n in names:
        inside(out, n)
    stats, result.hashed = input_stats(pairs, previous, force)
    exists = sink.exists if sink is not None else None
    rows, todo = unchanged(pairs, names, stats, previous, force, out, __version__, exists)
    result.skipped = len(pairs) - len(todo)
    return names, stats, rows, todo


def _write_summary(rows: list[dict[str, Any]], out: Sink) -> None:
    try:
        for name, data in summary_files(rows).items():
            out.write(name, data)
    except OSError as err:
        raise BatchError(
            f"{out.out}: cannot write the summary ({err.strerror or err}); the reports and "
            "catalog rows of this run are kept: rerun to write it"
        ) from err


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


def _start_run(
    cat: Catalog,
    cfg: BatchConfig,
    opts: BatchOptions,
    inputs: Sequence[str | os.PathLike[str]],
    n_tasks: int,
) -> int:
    """The catalog's row of this run: what ran, with which configuration, on what."""
    run_id: int = cat.start_run(
        tool_version=__version__,
        config_path=os.path.abspath(cfg.path) if cfg.path else None,
        config_sha256=cfg.sha256,
        engine=opts.engine,
        jobs=opts.n_jobs,
        inputs=json.dumps([os.fspath(i) for i in inputs]),
        n_tasks=n_tasks,
    )
    return run_id


def _prepare(
    opts: BatchOptions,
    config: str | os.PathLike[str] | BatchConfig | None,
    out: str,
    dask_client: Any,
) -> BatchConfig:
    """Every check that can fail before any work starts; the loop configuration."""
    opts.check()
    if opts.engine == "local" and opts.n_jobs > 1:
        one_blas_thread_per_worker()
    if isinstance(config, BatchConfig):
        cfg = config
    else:
        cfg = load_config(config) if config is not None else default_config()
    if opts.engine == "dask" and dask_client is None:
        try:
            import dask.distributed  # noqa: F401
        except ImportError as err:
            raise MissingExtraError(
                "the dask engine needs dask.distributed: pip install 'relayid[dask]'"
            ) from err
    if is_url(out):
        _check_store_writable(out)
    elif os.path.exists(out) and not os.path.isdir(out):
        raise BatchError(f"{out}: the output must be a folder")
    else:
        _check_writable(out)
    return cfg


def _check_store_writable(out: str) -> None:
    """Put and delete a probe object under ``out`` before any work (a missing bucket, no
    access, no s3fs: one line).

    Raises
    ------
    BatchError, MissingExtraError
    """
    from .._store import remove, write_bytes

    probe = _url_join(out, f".relayid-probe-{os.getpid()}")
    try:
        write_bytes(probe, b"")
    except OSError as err:
        raise BatchError(f"{err}; give a --out relayid may write in") from None
    remove(probe)


def _check_out_entries(out: str) -> None:
    """Refuse a symlink (or a FIFO, a device) where the batch writes inside ``out``: the
    catalog, the lock file, ``figures/`` pointing elsewhere would be written through."""
    for name in OUT_FILES + OUT_FOLDERS:
        p = os.path.join(out, name)
        if os.path.islink(p):
            raise BatchError(
                f"{p}: is a symlink to {os.readlink(p)}; relayid writes only inside --out"
                " (remove it)"
            )
        if not os.path.lexists(p):
            continue
        mode = os.lstat(p).st_mode
        ok = stat.S_ISDIR(mode) if name in OUT_FOLDERS else stat.S_ISREG(mode)
        if not ok:
            what = "not a folder" if name in OUT_FOLDERS else "not a regular file"
            raise BatchError(f"{p}: is {what}; relayid writes only its own files here (remove it)")


def _reports_dir(out: str) -> str:
    """``out/reports``, created; refused when it is a symlink or not a folder (as is any other
    symlink where the batch writes, :func:`_check_out_entries`)."""
    _check_out_entries(out)
    reports_dir = os.path.join(out, "reports")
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
    return reports_dir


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
        from ..plot import figure_targets

        stem = os.path.splitext(os.path.basename(rel))[0]
        first = "figures/" + stem + ".png"
        targets = figure_targets(first, len(res["pngs"]), res.get("png_labels"))
        for data, target in zip(res["pngs"], targets, strict=True):
            written.append(sink.write(target.replace(os.sep, "/"), data))
    if res.get("page_html"):
        from ..html import page_rel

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
