"""Many recordings at once: ``relayid batch`` and ``relayid history``.

:func:`run_batch` finds the recordings under its inputs (files, folders searched recursively,
globs), pairs each with the loops of the config it belongs to, skips the pairs whose content,
config and relayid version are unchanged since the last run into the same output folder,
analyses the rest on an engine (a local process pool or a Dask cluster), and writes, under
``DIR``:

* ``reports/<loop>__<input-stem>.json`` -- one report per input x loop (atomically);
* ``summary.csv`` and ``summary.parquet`` -- one row per input x loop of this run (atomically);
* ``catalog.sqlite`` -- see :mod:`relayid.catalog`.

Workers only analyse: they return the report text and the summary fields, and the driver writes
every file and every catalog row (one writer).  A result is committed to the catalog only after
its report file is in place, so a batch killed at any point and rerun ends complete and
consistent.  One input failing never stops the others: it is a ``failed`` row with its one-line
error, and the exit status (:attr:`BatchResult.exit_code`) is 1.
"""

from __future__ import annotations

import glob as _glob
import hashlib
import json
import math
import os
import re
import shutil
import stat
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from typing import IO, Any

from ._fs import atomic_write, atomic_write_text
from ._version import __version__
from .catalog import CATALOG_NAME, Catalog, PreviousResult, catalog_path
from .config import BatchConfig, LoopSpec, default_config, load_config
from .errors import BatchError, ConfigError, MissingExtraError, RelayIdError

__all__ = [
    "BatchError",
    "BatchResult",
    "MissingExtraError",
    "Task",
    "discover",
    "history",
    "history_trend",
    "run_batch",
    "summarize",
]

#: File suffixes that are recordings (even when their content is unreadable: then the input is a
#: ``failed`` row).  Other files count only when their content is a binary recording format.
RECORDING_SUFFIXES = frozenset({".csv", ".tsv", ".txt", ".parquet", ".pq", ".mcap", ".bag"})
ENGINES = ("local", "dask")
SUMMARY_HEAD = (
    "input",
    "loop",
    "test",
    "test_start",
    "status",
    "error",
    "format",
    "tests",
    "periods",
    "Kp",
    "Ku",
    "wu",
    "Pu",
    "warnings",
    "model",
    "model_method",
    "model_reason",
)
SUMMARY_TAIL = ("report", "sha256")
_INT_COLUMNS = frozenset({"tests", "tests_found", "test", "periods", "warnings"})
_LOCK_NAME = ".relayid-batch.lock"


class _OutputFailed(Exception):
    """Writing a result into ``--out`` failed: the batch stops (see :func:`run_batch`)."""

    def __init__(self, path: str, err: BaseException) -> None:
        super().__init__(path)
        self.path = path
        self.reason = getattr(err, "strerror", None) or str(err) or type(err).__name__


# ---------------------------------------------------------------------------- discovery


@dataclass(frozen=True)
class Found:
    """A recording found under an input: ``key`` (absolute path) identifies it in the catalog,
    ``display`` is the path as found, ``relpath`` (``/``-separated) is what ``match`` sees."""

    key: str
    display: str
    relpath: str


def _is_bag_dir(p: str) -> bool:
    return os.path.isfile(os.path.join(p, "metadata.yaml"))


def _is_recording(p: str) -> bool:
    if not os.path.isfile(p):  # a FIFO or a device found in a folder is no recording
        return False
    if os.path.splitext(p)[1].lower() in RECORDING_SUFFIXES:
        return True
    from .io import detect_format

    try:
        return detect_format(p) != "csv"  # the CSV sniffer accepts any text: not enough
    except RelayIdError:
        return False


def _walk(top: str, skip: set[str]) -> Iterator[str]:
    """Recordings under folder ``top`` (sorted; hidden entries, ``skip`` and the insides of ROS 2
    bag folders are not searched)."""
    yield from sorted(_walk_unsorted(top, skip))


def _walk_unsorted(top: str, skip: set[str]) -> Iterator[str]:
    for dirpath, dirnames, filenames in os.walk(top):
        keep = []
        for d in sorted(dirnames):
            full = os.path.join(dirpath, d)
            if d.startswith(".") or os.path.realpath(full) in skip:
                continue
            if _is_bag_dir(full):
                yield full
            else:
                keep.append(d)
        dirnames[:] = keep
        for f in sorted(filenames):
            full = os.path.join(dirpath, f)
            if not f.startswith(".") and _is_recording(full):
                yield full


def _glob_root(pattern: str) -> str:
    parts = pattern.replace(os.sep, "/").split("/")
    static = []
    for part in parts:
        if _glob.has_magic(part):
            break
        static.append(part)
    root = "/".join(static)
    return root if root else "."


def _rel(path: str, root: str) -> str:
    return os.path.relpath(path, root).replace(os.sep, "/")


def discover(
    inputs: Sequence[str | os.PathLike[str]], *, exclude: Sequence[str] = ()
) -> tuple[list[Found], list[str]]:
    """The recordings named by ``inputs``, in order, without duplicates; and warnings.

    A file is taken as it is (an unreadable one becomes a ``failed`` row); a folder holding
    ``metadata.yaml`` is a ROS 2 bag; any other folder is searched recursively for files with a
    recording suffix (:data:`RECORDING_SUFFIXES`) or a binary recording format; a glob
    (``*``, ``?``, ``[...]``, ``**``) is expanded, each match taken as above.  Folders in
    ``exclude`` (the output folder) are not searched.

    Raises
    ------
    BatchError
        An input that is not a glob does not exist.
    """
    skip = {os.path.realpath(e) for e in exclude}
    found: list[Found] = []
    seen: set[str] = set()
    notes: list[str] = []

    def add(path: str, root: str, relpath: str | None = None) -> None:
        key = os.path.abspath(path)
        if key not in seen:
            seen.add(key)
            found.append(Found(key, path, relpath or _rel(path, root)))

    def take(path: str, root: str | None) -> None:
        if os.path.isdir(path) and not _is_bag_dir(path):
            for p in _walk(path, skip):
                add(p, root or path)
        else:
            base = os.path.dirname(os.path.abspath(path)) if root is None else root
            add(path, base)

    for item in inputs:
        s = os.fspath(item)
        if _glob.has_magic(s) and not os.path.exists(s):
            matches = sorted(_glob.glob(s, recursive=True))
            if not matches:
                notes.append(f"{s}: the pattern matches nothing")
            root = _glob_root(s)
            for m in matches:
                if os.path.isdir(m):
                    if os.path.realpath(m) not in skip:
                        take(m, root)
                elif not os.path.basename(m).startswith(".") and _is_recording(m):
                    take(m, root)
            continue
        if not os.path.exists(s):
            raise BatchError(f"{s}: no such file or directory")
        take(s, None)
    return found, notes


# ---------------------------------------------------------------------------- tasks


@dataclass(frozen=True)
class Task:
    """One input x loop: what a worker needs (picklable, plain data)."""

    path: str  # absolute
    loop: LoopSpec


def _one_line(msg: str) -> str:
    return " ".join(str(msg).split()) or "error"


def _work(task: Task) -> dict[str, Any]:
    """Analyse one input for one loop (in a worker).  Never raises."""
    t0 = time.perf_counter()
    try:
        from .analyze import analyze_file

        report = analyze_file(task.path, **task.loop.analyze_kwargs())
        d = report.to_dict()
        return {
            "status": "ok",
            "error": None,
            "sha256": (d.get("source") or {}).get("sha256"),  # read once, by the worker
            "report_json": report.to_json(),
            "fields": summarize(d),
            "recorded_at": _recorded_at(d),
            "duration_s": time.perf_counter() - t0,
        }
    except RelayIdError as err:
        msg = _one_line(str(err))
    except MemoryError:
        msg = f"{task.path}: out of memory"
    except Exception as err:  # a bug must not stop the other inputs
        msg = f"{task.path}: internal error: {type(err).__name__}: {_one_line(str(err))}"
    return _failed(msg, time.perf_counter() - t0)


def _failed(msg: str, duration: float | None = None) -> dict[str, Any]:
    return {"status": "failed", "error": msg, "fields": {}, "duration_s": duration}


def _worker_init() -> None:  # pragma: no cover - runs in pool workers
    """Pool workers die with the driver (Linux), so a killed batch leaves no orphans."""
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal

            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
        except Exception:
            pass


#: modules an analysis imports on first use (scipy's fits and t quantile, pyarrow's readers)
_PRELOAD = ("scipy.optimize", "scipy.special", "scipy.linalg", "pyarrow.csv", "pyarrow.parquet")


def _preload() -> None:
    """Import :data:`_PRELOAD` in the parent before the pool forks: every worker inherits them,
    so a fresh pool -- the first one, or the one after a timeout killed the last -- does not
    pay about a second of imports per worker, and a ``--timeout`` measures the analysis, not
    the imports."""
    import importlib

    for name in _PRELOAD:
        try:
            importlib.import_module(name)
        except ImportError:  # pragma: no cover - a partial install fails later, per input
            pass


def _recorded_at(report: Mapping[str, Any]) -> str | None:
    tests = report.get("tests") or []
    if tests:
        st = (tests[0].get("window") or {}).get("start_time")
        if st:
            return str(st)
    ep = (report.get("source") or {}).get("epoch")
    return str(ep) if ep else None


def _num(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _recommended(test: Mapping[str, Any]) -> tuple[Mapping[str, Any] | None, str | None]:
    """The recommended model of a test entry and the reason.  A report whose ``recommended``
    is null (no model passed relayid's checks) has none: the reason says why.  Reports from
    before the trust gate (no ``recommended`` key) fall back to their first FOPDT model."""
    models = [m for m in test.get("models") or [] if isinstance(m, Mapping)]
    if "recommended" in test and test["recommended"] is None:
        why = (test.get("trust") or {}).get("reason") or "no model could be fitted"
        return None, f"no trusted model: {why}"
    rec = test.get("recommended")
    if isinstance(rec, Mapping):
        for m in models:
            if m.get("structure") == rec.get("structure") and (
                rec.get("method") is None or m.get("method") == rec.get("method")
            ):
                return m, rec.get("reason")
        if isinstance(rec.get("params"), Mapping):
            return rec, rec.get("reason")
    for m in models:
        if m.get("structure") == "fopdt":
            return m, None
    return None, None


def _phase_of(entries: Sequence[Mapping[str, Any]]) -> Mapping[str, Any]:
    """The entry that stands for a test in the summary: its (last) phase with a finite ``Kp``
    (the input-biased phase of a two-step test), else its first phase."""
    with_kp = [
        t
        for t in entries
        if isinstance((t.get("estimates") or {}).get("Kp"), Mapping)
        and _num((t.get("estimates") or {})["Kp"].get("value")) is not None
    ]
    return with_kp[-1] if with_kp else entries[0]


def _test_fields(t0: Mapping[str, Any]) -> dict[str, Any]:
    """The summary fields of one test entry."""
    row: dict[str, Any] = {}
    est = t0.get("estimates") or {}
    row["periods"] = (t0.get("periods") or {}).get("count")
    for k in ("Kp", "Ku", "wu", "Pu"):
        e = est.get(k)
        row[k] = _num(e.get("value")) if isinstance(e, Mapping) else None
    kp = est.get("Kp")
    ci = kp.get("ci95") if isinstance(kp, Mapping) else None
    if ci and len(ci) == 2:
        row["Kp_ci95_low"], row["Kp_ci95_high"] = _num(ci[0]), _num(ci[1])
    model, reason = _recommended(t0)
    if model is None and reason:
        row["model_reason"] = reason
    if model is not None:
        row["model"] = model.get("structure")
        row["model_method"] = model.get("method")
        row["model_reason"] = reason
        for k, v in (model.get("params") or {}).items():
            if isinstance(v, (Mapping, list)):
                v = json.dumps(v)
            row[f"model_{k}"] = _num(v)
    return row


def summarize(report: Mapping[str, Any]) -> dict[str, Any]:
    """The summary fields of a report dict: format, number of tests, and of the first test the
    periods, ``Kp`` (and its interval), ``Ku``, ``wu``, ``Pu``, the number of warnings, and the
    recommended model (``model``, ``model_method``, ``model_reason``, ``model_<param>`` for each
    of its params); and ``per_test``: those fields for every test of the recording
    (``test``, ``test_start``), in time order.  A test stands by its phase with a ``Kp`` (the
    input-biased phase of a two-step test), else its first phase."""
    src = report.get("source") or {}
    tests = report.get("tests") or []
    row: dict[str, Any] = {"format": src.get("format"), "tests": len(tests)}
    n_warn = len(report.get("warnings") or [])
    if tests:
        groups: dict[int, list[Mapping[str, Any]]] = {}
        for t in tests:
            groups.setdefault(int(t.get("test", 0)), []).append(t)  # (older reports: one)
        per_test = []
        for k, entries in groups.items():
            t = _phase_of(entries)
            one = {
                "test": k,
                "test_start": (t.get("window") or {}).get("start_time"),
                **_test_fields(t),
                "warnings": n_warn + sum(len(e.get("warnings") or []) for e in entries),
            }
            per_test.append(one)
        row.update({k: v for k, v in per_test[0].items() if k not in ("test", "test_start")})
        row["per_test"] = per_test
        if report.get("tests_found") is not None:
            row["tests_found"] = report["tests_found"]
        return row
    row["warnings"] = n_warn
    return row


# ---------------------------------------------------------------------------- names


def _safe(s: str, limit: int = 100) -> str:
    out = re.sub(r"[^A-Za-z0-9._-]+", "_", s).strip("._-") or "_"
    if len(out) > limit:
        out = out[: limit - 9] + "-" + hashlib.sha256(s.encode()).hexdigest()[:8]
    return out


def _stem_and_ext(relpath: str) -> tuple[str, str]:
    base, ext = os.path.splitext(relpath.rstrip("/"))
    return base, ext


def _allocate_names(
    tasks: Sequence[tuple[Found, LoopSpec]], previous: Mapping[tuple[str, str], PreviousResult]
) -> list[str]:
    """``reports/<loop>__<stem>.json`` for each task, relative to DIR: the name it had in the
    catalog, else the safe stem; where stems collide (``a.csv`` and ``a.parquet``), the suffix
    is kept (``<loop>__a.csv.json``), and a hash of the path if that still collides."""
    names: list[str | None] = [None] * len(tasks)
    mine = {(f.key, s.name) for f, s in tasks}
    taken = {p.report for k, p in previous.items() if p.report and k not in mine}
    for i, (f, s) in enumerate(tasks):
        prev = previous.get((f.key, s.name))
        if prev is not None and prev.report:
            names[i] = prev.report
            taken.add(prev.report)
    groups: dict[str, list[int]] = defaultdict(list)
    for i, (f, s) in enumerate(tasks):
        if names[i] is None:
            stem, _ext = _stem_and_ext(f.relpath)
            groups[f"reports/{_safe(s.name)}__{_safe(stem)}.json"].append(i)
    for base, idx in groups.items():
        if len(idx) == 1 and base not in taken:
            names[idx[0]] = base
            taken.add(base)
            continue
        for i in idx:
            f, s = tasks[i]
            stem, ext = _stem_and_ext(f.relpath)
            cand = f"reports/{_safe(s.name)}__{_safe(stem + ext)}.json"
            if cand in taken:  # (loops TIC_101 and TIC/101 share a safe name: the hash
                # is of the input and the loop's own name)
                h = hashlib.sha256(f"{f.key}\0{s.name}".encode()).hexdigest()[:8]
                cand = f"reports/{_safe(s.name)}__{_safe(stem + ext)}-{h}.json"
            names[i] = cand
            taken.add(cand)
    return [n for n in names if n is not None]


def _inside(out: str, rel: str) -> str:
    """``out/rel``, refusing anything that would land outside ``out``."""
    full = os.path.abspath(os.path.join(out, rel))
    base = os.path.abspath(out)
    if os.path.commonpath([full, base]) != base or full == base:
        raise BatchError(f"{rel}: a report path outside {out}")
    return full


# ---------------------------------------------------------------------------- progress


class Progress:
    """A progress bar on a terminal (counts, rate, ETA), else one log line per result;
    ``quiet`` prints only failures."""

    def __init__(self, total: int, stream: IO[str], mode: str) -> None:
        self.total, self.stream, self.mode = total, stream, mode
        self.done = self.failed = 0
        self.t0 = time.monotonic()
        self._last_draw = 0.0
        if mode == "bar" and total:
            self._draw(force=True)

    def line(self, text: str) -> None:
        if self.mode == "bar":
            self.stream.write("\r\x1b[K")
        self.stream.write(text + "\n")
        if self.mode == "bar":
            self._draw(force=True)
        self.stream.flush()

    def update(self, status: str, loop: str, display: str, error: str | None) -> None:
        self.done += 1
        if status == "failed":
            self.failed += 1
        n = f"[{self.done}/{self.total}]"
        if status == "failed":
            self.line(f"relayid batch: {n} failed {loop} {display}: {error}")
        elif self.mode == "log":
            self.line(f"relayid batch: {n} ok {loop} {display}")
        elif self.mode == "bar":
            self._draw()

    def _draw(self, force: bool = False) -> None:
        t = time.monotonic()
        if not force and t - self._last_draw < 0.1 and self.done < self.total:
            return
        self._last_draw = t
        el = t - self.t0
        rate = self.done / el if el > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else None
        width = max(10, min(40, shutil.get_terminal_size((80, 20)).columns - 60))
        fill = int(width * self.done / self.total) if self.total else width
        bar = "#" * fill + "-" * (width - fill)
        eta_s = _clock(eta) if eta is not None else "--:--"
        fail = f"  {self.failed} failed" if self.failed else ""
        self.stream.write(
            f"\r\x1b[Krelayid batch [{bar}] {self.done}/{self.total} "
            f"{100 * self.done / max(self.total, 1):3.0f}%  {rate:.1f}/s  ETA {eta_s}{fail}"
        )
        self.stream.flush()

    def close(self) -> None:
        if self.mode == "bar" and self.total:
            self._draw(force=True)
            self.stream.write("\n")
            self.stream.flush()


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:d}:{s:02d}"


# ---------------------------------------------------------------------------- engines

OnResult = Callable[[int, dict[str, Any]], None]


def _run_local(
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
    from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    from . import analyze as _analyze  # noqa: F401 - imported once here, inherited by forks

    _preload()

    workers = max(1, min(jobs, len(tasks)))
    queue = list(range(len(tasks)))[::-1]  # pop() from the end: in order
    broken: list[int] = []
    while queue:
        ex = ProcessPoolExecutor(max_workers=workers, initializer=_worker_init)
        running: dict[Future[dict[str, Any]], tuple[int, float]] = {}
        restart = False
        try:
            while (queue or running) and not restart:
                while queue and len(running) < workers:
                    i = queue.pop()
                    try:
                        running[ex.submit(_work, tasks[i])] = (i, time.monotonic())
                    except BrokenProcessPool:
                        queue.append(i)
                        restart = True
                        break
                if restart:
                    break
                wait_s = None
                if timeout_s is not None:
                    first = min(t0 for _i, t0 in running.values())
                    wait_s = max(0.0, first + timeout_s - time.monotonic())
                done, _ = wait(set(running), timeout=wait_s, return_when=FIRST_COMPLETED)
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
                    continue
                now = time.monotonic()
                late = [f for f, (_i, t0) in running.items() if now - t0 >= timeout_s]
                if not late:
                    continue
                for fut in late:
                    i, _t0 = running.pop(fut)
                    on_result(i, _failed(f"{tasks[i].path}: timed out after {timeout_s:g} s"))
                # the others in flight lost only time: back to the queue, for a fresh pool
                queue.extend(i for i, _t0 in sorted(running.values(), reverse=True))
                running.clear()
                _kill_workers(ex)
                restart = True
        finally:
            # a dead worker broke the pool: which input killed it is unknown, so every one in
            # flight is retried alone below
            broken.extend(i for i, _t0 in running.values())
            ex.shutdown(wait=True, cancel_futures=True)
        if not restart:
            break
    # A worker died (crash, out of memory): rerun those inputs one by one, each in a fresh
    # process, so that only the one that kills its worker fails.
    for i in sorted(broken):
        one = ProcessPoolExecutor(max_workers=1, initializer=_worker_init)
        try:
            fut = one.submit(_work, tasks[i])
            res = fut.result(timeout=timeout_s)
        except BrokenProcessPool:
            res = _failed(f"{tasks[i].path}: the worker process died (crash or out of memory)")
        except TimeoutError:
            _kill_workers(one)
            res = _failed(f"{tasks[i].path}: timed out after {timeout_s:g} s")
        finally:
            one.shutdown(wait=True, cancel_futures=True)
        on_result(i, res)


def _kill_workers(ex: Any) -> None:
    """SIGKILL the worker processes of a ProcessPoolExecutor (its only way to stop a task)."""
    import signal

    for proc in list(getattr(ex, "_processes", {}).values()):
        try:
            os.kill(proc.pid, signal.SIGKILL)
        except (OSError, AttributeError):
            pass


@contextmanager
def _dask_client(scheduler: str | None, jobs: int, client: Any) -> Iterator[Any]:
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


def _run_dask(tasks: Sequence[Task], client: Any, on_result: OnResult) -> None:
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
        _one_blas_thread_per_worker()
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
        names = _allocate_names(pairs, previous)
        for n in names:
            _inside(out_s, n)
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
                    from .io import file_sha256

                    st = os.stat(f.key)
                    if not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)):
                        raise OSError("not a regular file")  # a FIFO would block the hash
                    size, mtime = _size(f.key, st), st.st_mtime_ns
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
                rows[i] = _row(f, s, "skipped", None, prev.summary, names[i], sha)
            else:
                todo.append(i)
        result.skipped = len(pairs) - len(todo)
        client = None
        if todo and engine == "dask":  # connect before any work starts
            client = stack.enter_context(_dask_client(scheduler, n_jobs, dask_client))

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
                    atomic_write_text(_inside(out_s, rel), res["report_json"])
                except OSError as err:  # a full disk, a read-only or vanished --out
                    raise _OutputFailed(os.path.join(out_s, rel), err) from err
            else:  # a stale report of older content (or of a killed run) goes with the failure
                try:
                    os.unlink(_inside(out_s, rel))  # the name is this input x loop's alone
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
            rows[i] = _row(
                f, s, status, error, res.get("fields") or {}, rel if status == "ok" else None, sha
            )
            result.processed += 1
            prog.update(status, s.name, f.display, error)

        stopped: _OutputFailed | None = None
        try:
            if tasks and engine == "local":
                _run_local(tasks, n_jobs, on_result, timeout_s)
            elif tasks:
                _run_dask(tasks, client, on_result)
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
                    os.unlink(_inside(out_s, rep))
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


def _one_blas_thread_per_worker() -> None:
    """Workers of a pool run one BLAS thread each (as Dask's do), unless the environment says
    otherwise: N workers x N BLAS threads oversubscribe the cores.  Effective only before numpy
    is first imported -- which ``import relayid`` already does, so from the command line it
    changes nothing today (forked workers inherit the parent's BLAS threads); kept for callers
    that set up the pool before importing numpy."""
    if "numpy" not in sys.modules:
        for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
            os.environ.setdefault(var, "1")


def _size(path: str, st: os.stat_result) -> int:
    if os.path.isdir(path):
        return sum(
            os.path.getsize(os.path.join(r, f)) for r, _d, files in os.walk(path) for f in files
        )
    return st.st_size


def _row(
    f: Found,
    s: LoopSpec,
    status: str,
    error: str | None,
    fields: Mapping[str, Any],
    report: str | None,
    sha: str | None,
) -> list[dict[str, Any]]:
    """The summary rows of one input x loop: one per relay test of the recording (columns
    ``test`` and ``test_start``), or one when it has none (a failure)."""
    base: dict[str, Any] = {"input": f.display, "loop": s.name, "status": status, "error": error}
    per_test = fields.get("per_test") or [{}]
    rows = []
    for one in per_test:
        row = dict(base)
        row.update({k: v for k, v in fields.items() if k not in row and k != "per_test"})
        row.update({k: v for k, v in one.items() if k not in base})
        row["report"] = report
        row["sha256"] = sha
        rows.append(row)
    return rows


# ---------------------------------------------------------------------------- summaries


def _columns(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    cols = list(SUMMARY_HEAD)
    for r in rows:
        for k in r:
            if k not in cols and k not in SUMMARY_TAIL:
                cols.append(k)
    return cols + list(SUMMARY_TAIL)


#: a text cell starting with one of these is a formula to a spreadsheet (CSV injection)
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def _csv_value(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, str) and v.startswith(_FORMULA_START):
        return "'" + v  # shown as text, not evaluated (summary.parquet keeps the value)
    return str(v)


def write_summary(rows: Sequence[Mapping[str, Any]], out: str | os.PathLike[str]) -> None:
    """``summary.csv`` and ``summary.parquet`` in ``out`` (each atomically)."""
    import csv
    import io

    cols = _columns(rows)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for r in rows:
        w.writerow([_csv_value(r.get(c)) for c in cols])
    atomic_write_text(os.path.join(os.fspath(out), "summary.csv"), buf.getvalue())

    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays = {}
    for c in cols:
        vals = [r.get(c) for r in rows]
        present = [v for v in vals if v is not None]
        if c in _INT_COLUMNS and all(isinstance(v, int) for v in present):
            arrays[c] = pa.array(vals, pa.int64())
        elif present and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in present
        ):
            arrays[c] = pa.array([None if v is None else float(v) for v in vals], pa.float64())
        elif c in ("Kp", "Ku", "wu", "Pu") or (c.startswith("model_") and not present):
            arrays[c] = pa.array([None] * len(vals), pa.float64())
        else:
            arrays[c] = pa.array([None if v is None else str(v) for v in vals], pa.string())
    table = pa.table(arrays)
    atomic_write(
        os.path.join(os.fspath(out), "summary.parquet"), lambda tmp: pq.write_table(table, tmp)
    )


# ---------------------------------------------------------------------------- history


def history(loop: str, catalog: str | os.PathLike[str] = ".") -> list[dict[str, Any]]:
    """Every processing of ``loop`` recorded in the catalog at ``catalog`` (an output folder or
    the ``catalog.sqlite`` file), oldest recording first: ``recorded_at``, ``processed_at``,
    ``input``, ``status``, ``error``, ``Kp``, ``Ku``, ``wu``, ``Pu``, ``periods``, ``report``.

    Raises
    ------
    CatalogError
        No catalog there.
    BatchError
        The catalog has no such loop.
    """
    with Catalog(catalog_path(catalog), create=False) as cat:
        rows = cat.history(loop)
        if not rows:
            known = cat.loops()
            raise BatchError(
                f"{cat.path}: no loop {loop!r} in the catalog"
                + (f" (loops: {', '.join(known)})" if known else " (it is empty)")
            )
    keys: tuple[str, ...] = ("recorded_at", "processed_at", "input", "display", "test")
    keys += ("status", "error", "Kp", "Ku", "wu", "Pu", "periods", "report", "sha256", "run_id")
    out = []
    prev: dict[str, Any] | None = None
    for r in rows:
        row = {k: r.get(k) for k in keys}
        try:
            extra = json.loads(r.get("summary") or "{}")
        except ValueError:
            extra = {}
        lo, hi = extra.get("Kp_ci95_low"), extra.get("Kp_ci95_high")
        row["Kp_ci95"] = [lo, hi] if lo is not None and hi is not None else None
        row["model"] = extra.get("model")
        row["Kp_change_pct"] = row["Kp_change_significant"] = None
        if row["status"] == "ok" and isinstance(row["Kp"], float):
            if prev is not None and prev["Kp"]:
                row["Kp_change_pct"] = 100.0 * (row["Kp"] - prev["Kp"]) / abs(prev["Kp"])
                row["Kp_change_significant"] = _significant(prev, row)
            prev = row
        out.append(row)
    return out


def _significant(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool | None:
    """Whether ``Kp`` changed between two history rows by more than their 95 % intervals
    allow: ``|Kp_b - Kp_a| > sqrt(h_a^2 + h_b^2)``, ``h`` the half-widths (None: an interval
    is missing)."""
    if not a.get("Kp_ci95") or not b.get("Kp_ci95"):
        return None
    ha = 0.5 * (a["Kp_ci95"][1] - a["Kp_ci95"][0])
    hb = 0.5 * (b["Kp_ci95"][1] - b["Kp_ci95"][0])
    return bool(abs(b["Kp"] - a["Kp"]) > math.hypot(ha, hb))


def history_trend(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any] | None:
    """The trend of ``Kp`` over a loop's history (its ok rows with a test time; at least three):
    the change since the first test and whether it exceeds both tests' intervals
    (``since_first_significant``), and the weighted least-squares slope against time, in % of
    the first ``Kp`` per day, with its standard error and whether it is significant at 95 %.

    Each test weighs by its own interval (``se = half-width / 1.96``); when the tests scatter
    about the line more than their intervals say (reduced chi-square above 1) the standard error
    grows by its square root and Student's t on ``n - 2`` replaces the normal quantile.  Without
    intervals: ordinary least squares and Student's t."""
    import datetime as _dt

    import numpy as np

    pts = []
    for r in rows:
        kp = r.get("Kp")
        if r.get("status") != "ok" or not isinstance(kp, float) or not r.get("recorded_at"):
            continue
        try:
            when = _dt.datetime.fromisoformat(str(r["recorded_at"]))
        except ValueError:
            continue
        ci = r.get("Kp_ci95")
        se_i = 0.5 * (ci[1] - ci[0]) / 1.96 if ci and ci[1] > ci[0] else math.nan
        pts.append((when.timestamp() / 86400.0, float(kp), se_i))
    if len(pts) < 3:
        return None
    x, y, se_i = (np.array(v, float) for v in zip(*pts, strict=True))
    if np.ptp(x) <= 0 or y[0] == 0:
        return None
    n = x.size
    known = bool(np.all(np.isfinite(se_i)) and np.all(se_i > 0))
    w = 1.0 / se_i**2 if known else np.ones(n)
    xm, ym = float(np.sum(w * x) / np.sum(w)), float(np.sum(w * y) / np.sum(w))
    sxx = float(np.sum(w * (x - xm) ** 2))
    slope = float(np.sum(w * (x - xm) * (y - ym)) / sxx)
    resid = y - ym - slope * (x - xm)
    chi2 = float(np.sum(w * resid**2)) / (n - 2)
    from .estimate import t975

    if known and chi2 <= 1.0:
        se, q = math.sqrt(1.0 / sxx), 1.96
    else:
        se, q = math.sqrt(chi2 / sxx), t975(n - 2)
    first = {"Kp": float(y[0]), "Kp_ci95": [y[0] - 1.96 * se_i[0], y[0] + 1.96 * se_i[0]]}
    last = {"Kp": float(y[-1]), "Kp_ci95": [y[-1] - 1.96 * se_i[-1], y[-1] + 1.96 * se_i[-1]]}
    return {
        "tests": n,
        "span_days": float(np.ptp(x)),
        "Kp_since_first_pct": 100.0 * (y[-1] - y[0]) / abs(y[0]),
        "since_first_significant": _significant(first, last) if known else None,
        "Kp_slope_pct_per_day": 100.0 * slope / abs(y[0]),
        "Kp_slope_stderr_pct_per_day": 100.0 * se / abs(y[0]),
        "Kp_change_pct": 100.0 * slope * float(np.ptp(x)) / abs(y[0]),
        "weights": "the tests' Kp intervals" if known else "equal (no intervals)",
        "significant": bool(abs(slope) > q * se) if se > 0 else bool(slope != 0),
    }


def format_history(loop: str, rows: Sequence[Mapping[str, Any]]) -> str:
    """A table of :func:`history` rows, with the change of ``Kp``, ``Ku``, ``wu`` against the
    first successful row."""

    def g(x: Any) -> str:
        return "-" if x is None else f"{x:.5g}" if isinstance(x, float) else str(x)

    ok = [r for r in rows if r["status"] == "ok"]
    first = ok[0] if ok else None
    head: tuple[str, ...] = ("test at", "processed", "test", "status", "Kp", "change", "Ku")
    head += ("wu", "Pu", "periods", "input")
    table: list[tuple[str, ...]] = [head]
    for r in rows:
        ch = r.get("Kp_change_pct")
        change = (
            "-" if ch is None else f"{ch:+.1f} %" + (" *" if r.get("Kp_change_significant") else "")
        )
        table.append(
            (
                (r["recorded_at"] or "-")[:19],
                (r["processed_at"] or "-")[:19],
                g(r.get("test")),
                r["status"],
                g(r["Kp"]),
                change,
                g(r["Ku"]),
                g(r["wu"]),
                g(r["Pu"]),
                g(r["periods"]),
                r["display"] + (f"  ({r['error']})" if r["error"] else ""),
            )
        )
    widths = [max(len(t[i]) for t in table) for i in range(len(head) - 1)]
    lines = [f"loop {loop}: {len(rows)} test(s) processed, {len(ok)} ok"]
    for t in table:
        lines.append(
            "  ".join(c.ljust(w) for c, w in zip(t[:-1], widths, strict=True)) + "  " + t[-1]
        )
    if first is not None and len(ok) > 1:
        last = ok[-1]
        drift = []
        for k in ("Kp", "Ku", "wu"):
            a, b = first[k], last[k]
            if isinstance(a, float) and isinstance(b, float) and a != 0:
                drift.append(f"{k} {100 * (b - a) / abs(a):+.1f} %")
        if drift:
            lines.append("change, first to last ok: " + ", ".join(drift))
    if any(r.get("Kp_change_significant") for r in rows):
        lines.append("* Kp changed from the previous test by more than their 95 % intervals allow")
    trend = history_trend(rows)
    if trend is not None:
        since = trend["since_first_significant"]
        lines.append(
            f"Kp {trend['Kp_since_first_pct']:+.1f} % since the first test"
            + (
                ", beyond both intervals: the process has changed"
                if since
                else ", within the intervals"
                if since is not None
                else ""
            )
            + f"; trend over {trend['tests']} tests and {trend['span_days']:.3g} days "
            f"{trend['Kp_slope_pct_per_day']:+.3g} +- {trend['Kp_slope_stderr_pct_per_day']:.2g}"
            " % a day, " + ("significant" if trend["significant"] else "not significant")
        )
    return "\n".join(lines)
