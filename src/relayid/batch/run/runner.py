""":func:`run_batch` and its steps: check the options, discover and plan, run, write the summary."""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from contextlib import ExitStack
from typing import IO, Any

from ..._fs import inside
from ..._store import is_url
from ..._version import __version__
from ...catalog import Catalog, PreviousResult
from ...config import BatchConfig, LoopSpec, default_config, load_config
from ...errors import BatchError, MissingExtraError
from ..engines import dask_session, one_blas_thread_per_worker
from ..plan import (
    Found,
    Stats,
    allocate_names,
    discover,
    input_stats,
    pair_loops,
    unchanged,
)
from ..progress import Progress
from ..sink import Sink, sink_for
from ..summary import summary_files
from .commit import _Committer, _prune, _run_tasks
from .folder import _check_store_writable, _check_writable, _open_catalog, _state
from .messages import (
    _end_line,
    _printer,
    _progress_mode,
    _say_catalog,
    _say_empty,
    _start_line,
    _text_names,
)
from .result import BatchOptions, BatchResult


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
