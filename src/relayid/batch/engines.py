"""Where the analyses run: a local process pool (with per-input timeouts, and a retry alone
for the inputs a dying worker took with it) or a Dask cluster.  Workers only analyse: they
return the report text and the summary fields; the driver writes (:mod:`.run`)."""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

from ..errors import BatchError, MissingExtraError, RelayIdError
from .plan import Task
from .summary import recorded_at, summarize

if TYPE_CHECKING:
    from ..report import Report

ENGINES = ("local", "dask")


def _one_line(msg: str) -> str:
    return " ".join(str(msg).split()) or "error"


def _work(task: Task) -> dict[str, Any]:
    """Analyse one input for one loop (in a worker).  Never raises."""
    t0 = time.perf_counter()
    from .._store import bytes_read

    b0 = bytes_read()
    try:
        from ..analyze import read_and_analyze

        rec, report = read_and_analyze(task.path, **task.loop.analyze_kwargs())
        return {
            "bytes_read": bytes_read() - b0,  # fetched from a store (0 for a local file)
            "status": "ok",
            "error": None,
            "sha256": report.source_info.sha256,  # read once, by the worker
            "report_json": report.to_json(),
            "fields": summarize(report),
            "recorded_at": recorded_at(report),
            "duration_s": time.perf_counter() - t0,
            **_drawn(task, report, rec),
        }
    except RelayIdError as err:
        msg = _one_line(str(err))
    except MemoryError:
        msg = f"{task.path}: out of memory"
    except Exception as err:  # a bug must not stop the other inputs
        msg = f"{task.path}: internal error: {type(err).__name__}: {_one_line(str(err))}"
    return _failed(msg, time.perf_counter() - t0)


def _drawn(task: Task, report: Report, rec: Any) -> dict[str, Any]:
    """The figures (PNG bytes) and the page (HTML text) of ``task.outputs``, drawn from the
    recording the worker read; a drawing that fails is an ``output_error`` (the analysis
    stands)."""
    out: dict[str, Any] = {}
    loop = task.loop.name
    try:
        if "png" in task.outputs:
            from ..plot import figure_labels, figure_pngs

            out["pngs"] = figure_pngs(report, rec, loop=loop)
            out["png_labels"] = figure_labels(report)
        if "page" in task.outputs:
            from ..html import batch_page

            out["page_html"] = batch_page(report, rec, loop)
    except (RelayIdError, KeyError, TypeError, ValueError, IndexError, ArithmeticError) as err:
        out["output_error"] = f"{task.path} ({loop}): drawing failed: {_one_line(str(err))}"
    return out


def _failed(msg: str, duration: float | None = None) -> dict[str, Any]:
    return {"status": "failed", "error": msg, "fields": {}, "duration_s": duration}


def _worker_init(parent: int) -> None:  # pragma: no cover - runs in pool workers
    """Pool workers die with the driver (Linux), so a killed batch leaves no orphans; each
    uses one BLAS thread (:func:`relayid._pool.worker_init`)."""
    from .._pool import worker_init

    worker_init(parent)


# ---------------------------------------------------------------------------- engines

OnResult = Callable[[int, dict[str, Any]], None]


def run_local(
    tasks: Sequence[Task], jobs: int, on_result: OnResult, timeout_s: float | None = None
) -> None:
    """Run ``tasks`` on a pool of ``jobs`` processes (in this process for one job and no
    timeout), calling ``on_result(index, result)`` as each finishes.

    With ``timeout_s`` an input still running after that many seconds is failed as timed out:
    at most ``jobs`` tasks are in flight, each started when submitted, and an overdue one is
    stopped by killing the pool's workers; the other inputs that were in flight are run again
    in a fresh pool (they have lost nothing but time).
    """
    if timeout_s is None and (jobs == 1 or len(tasks) <= 1):
        for i, t in enumerate(tasks):
            on_result(i, _work(t))
        return
    from .. import analyze as _analyze  # noqa: F401 - imported once here, inherited by forks
    from .._pool import preload

    # a fresh pool (the first, or the one after a timeout killed the last) does not pay about
    # a second of imports per worker, and a --timeout measures the analysis, not the imports
    preload()

    workers = max(1, min(jobs, len(tasks)))
    queue = list(range(len(tasks)))[::-1]  # pop() from the end: in order
    broken: list[int] = []
    while queue:
        if not _pool_round(tasks, workers, queue, broken, on_result, timeout_s):
            break
    # A worker died (crash, out of memory): rerun those inputs one by one, each in a fresh
    # process, so that only the one that kills its worker fails.
    for i in sorted(broken):
        on_result(i, _work_alone(tasks[i], timeout_s))


# future -> (task index, time submitted)
_Running = dict[Any, tuple[int, float]]


def _pool_round(
    tasks: Sequence[Task],
    workers: int,
    queue: list[int],
    broken: list[int],
    on_result: OnResult,
    timeout_s: float | None,
) -> bool:
    """Run the ``queue`` (task indices, popped from the end) on one fresh pool; True when the
    pool broke or was killed (for an overdue input) with inputs left in ``queue`` for the next
    one.  The inputs in flight when a worker died go to ``broken``."""
    from concurrent.futures import ProcessPoolExecutor

    ex = ProcessPoolExecutor(max_workers=workers, initializer=_worker_init, initargs=(os.getpid(),))
    running: _Running = {}
    restart = False
    # Without a timeout, a second task per worker waits in the pool's queue: a worker that
    # finishes starts the next at once, while this process commits the result (the report
    # file and the catalog row, each fsync'ed: 10-20 ms, during which a worker with nothing
    # queued sat idle -- 2 workers gave 1.5-1.8x of one on 200 small recordings). With a
    # timeout, a task's clock starts when it is submitted, so only as many as there are
    # workers are in flight.
    depth = workers if timeout_s is not None else 2 * workers
    try:
        while (queue or running) and not restart:
            restart = _submit(ex, tasks, queue, running, depth)
            if not restart:
                restart = _collect(ex, tasks, queue, running, broken, on_result, timeout_s)
    finally:
        # a dead worker broke the pool: which input killed it is unknown, so every one in
        # flight is retried alone
        broken.extend(i for i, _t0 in running.values())
        ex.shutdown(wait=True, cancel_futures=True)
    return restart


def _submit(
    ex: Any, tasks: Sequence[Task], queue: list[int], running: _Running, workers: int
) -> bool:
    """Submit from ``queue`` until ``workers`` tasks are in flight (submitted, not finished);
    True when the pool is broken (the task goes back to the queue)."""
    from concurrent.futures.process import BrokenProcessPool

    while queue and len(running) < workers:
        i = queue.pop()
        try:
            running[ex.submit(_work, tasks[i])] = (i, time.monotonic())
        except BrokenProcessPool:
            queue.append(i)
            return True
    return False


def _collect(
    ex: Any,
    tasks: Sequence[Task],
    queue: list[int],
    running: _Running,
    broken: list[int],
    on_result: OnResult,
    timeout_s: float | None,
) -> bool:
    """Wait for the first result (at most until the oldest task is overdue), hand on what
    finished, fail what is overdue; True when the pool must be replaced."""
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    wait_s = None
    if timeout_s is not None:
        first = min(t0 for _i, t0 in running.values())
        wait_s = max(0.0, first + timeout_s - time.monotonic())
    done, _ = wait(set(running), timeout=wait_s, return_when=FIRST_COMPLETED)
    restart = False
    for fut in done:
        i, _t0 = running.pop(fut)
        try:
            res = fut.result()
        except BrokenProcessPool:
            broken.append(i)
            restart = True
            continue
        on_result(i, res)
    if restart or timeout_s is None or done:
        return restart
    return _stop_overdue(ex, tasks, queue, running, on_result, timeout_s)


def _stop_overdue(
    ex: Any,
    tasks: Sequence[Task],
    queue: list[int],
    running: _Running,
    on_result: OnResult,
    timeout_s: float,
) -> bool:
    """Fail the tasks running for ``timeout_s`` or more and kill the pool's workers (its only
    way to stop a task); the others in flight go back to ``queue``.  True if any was
    overdue."""
    now = time.monotonic()
    late = [f for f, (_i, t0) in running.items() if now - t0 >= timeout_s]
    if not late:
        return False
    for fut in late:
        i, _t0 = running.pop(fut)
        on_result(i, _failed(f"{tasks[i].path}: timed out after {timeout_s:g} s"))
    # the others in flight lost only time: back to the queue, for a fresh pool
    queue.extend(i for i, _t0 in sorted(running.values(), reverse=True))
    running.clear()
    _kill_workers(ex)
    return True


def _work_alone(task: Task, timeout_s: float | None) -> dict[str, Any]:
    """One task in a fresh process of its own: its result, or why it failed (the worker died,
    or it timed out)."""
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    one = ProcessPoolExecutor(max_workers=1, initializer=_worker_init, initargs=(os.getpid(),))
    try:
        fut = one.submit(_work, task)
        res: dict[str, Any] = fut.result(timeout=timeout_s)
    except BrokenProcessPool:
        res = _failed(f"{task.path}: the worker process died (crash or out of memory)")
    except TimeoutError:
        _kill_workers(one)
        res = _failed(f"{task.path}: timed out after {timeout_s:g} s")
    finally:
        one.shutdown(wait=True, cancel_futures=True)
    return res


def _kill_workers(ex: Any) -> None:
    """SIGKILL the worker processes of a ProcessPoolExecutor (its only way to stop a task)."""
    import signal

    for proc in list(getattr(ex, "_processes", {}).values()):
        try:
            os.kill(proc.pid, signal.SIGKILL)
        except (OSError, AttributeError):
            pass


@contextmanager
def dask_session(scheduler: str | None, jobs: int, client: Any) -> Iterator[Any]:
    if client is not None:
        yield client
        return
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as err:
        raise MissingExtraError(
            "the dask engine needs dask.distributed: pip install 'relayid[dask]'"
        ) from err
    if scheduler:
        try:
            c = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as err:
            raise BatchError(
                f"cannot reach the dask scheduler at {scheduler}: {_one_line(str(err))}"
            ) from err
        try:
            yield c
        finally:
            c.close()
        return
    cluster = LocalCluster(
        n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=None
    )
    c = Client(cluster)
    try:
        yield c
    finally:
        c.close()
        cluster.close()


def run_dask(tasks: Sequence[Task], client: Any, on_result: OnResult) -> None:
    from dask.distributed import as_completed

    futs = client.map(_work, list(tasks), pure=False)
    index = {f.key: i for i, f in enumerate(futs)}
    for fut in as_completed(futs):
        i = index[fut.key]
        try:
            res = fut.result()
        except Exception as err:  # KilledWorker, a lost worker, ...
            res = _failed(f"{tasks[i].path}: dask: {type(err).__name__}: {_one_line(str(err))}")
        on_result(i, res)
        fut.release()


def one_blas_thread_per_worker() -> None:
    """Workers of a pool run one BLAS thread each (as Dask's do), unless the environment says
    otherwise: N workers x N BLAS threads oversubscribe the cores.  Effective only before numpy
    is first imported -- which ``import relayid`` already does; the local pool's workers are
    limited after the fork instead (:func:`_worker_init`, :func:`relayid._pool.one_blas_thread`).
    Kept for callers that set up a pool (Dask's) before importing numpy."""
    if "numpy" not in sys.modules:
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(var, "1")
