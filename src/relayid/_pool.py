"""Setting up the worker processes of a pool (``analyze(..., jobs=N)``, ``relayid batch``).

* :func:`preload`, in the parent before the pool forks: the modules an analysis imports on
  first use, so that every worker inherits them instead of paying about a second of imports
  (and a batch's ``--timeout`` measures the analysis, not the imports).
* :func:`one_blas_thread`, in each worker: numpy and scipy ship OpenBLAS, which starts a
  thread per core for a matrix product or an SVD.  relayid's matrices are small (a few
  parameters by a few thousand samples): in a pool of one process per core, every process's
  BLAS threads then compete for the same cores.  Measured on the month's export of
  ``benchmarks/bench_long_export.py`` (four tests, 2 cores): ``jobs=2`` took 7.4-15.1 s with
  OpenBLAS's default threads and 5.2-6.4 s with ``OPENBLAS_NUM_THREADS=1`` (three runs each);
  with this function, 6.6-6.8 s against ``jobs=1``'s 9.6-10.1 s in the same minutes.  A forked
  worker inherits OpenBLAS initialised, so an environment variable set then is too late:
  threadpoolctl sets the limit through each loaded BLAS library's own call -- of the
  libraries loaded by then, hence the preload (scipy's BLAS is its own library).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Sequence
from typing import Any

#: the modules the fits import on first use (``scipy.optimize.least_squares``,
#: ``scipy.signal.lfilter``, ``scipy.special.stdtrit``, LAPACK): a worker must have scipy's
#: BLAS loaded before :func:`one_blas_thread` limits it
FIT_MODULES = ("scipy.optimize", "scipy.special", "scipy.linalg", "scipy.signal")
#: those and pyarrow's readers: what an analysis of a file imports on first use
PRELOAD = (*FIT_MODULES, "pyarrow.csv", "pyarrow.parquet")


def preload(names: Sequence[str] = PRELOAD) -> None:
    """Import ``names`` (those that are installed) in this process."""
    import importlib

    for name in names:
        try:
            importlib.import_module(name)
        except ImportError:  # pragma: no cover - a partial install fails later, per input
            pass


def one_blas_thread() -> None:
    """Limit every BLAS library loaded in this process to one thread (for pool workers): the
    limit of :func:`one_blas_thread_here`, kept for the process's life."""
    one_blas_thread_here()


def one_blas_thread_here() -> Any:
    """A context in which every BLAS library (scipy's loaded first) runs one thread, as in a
    pool's worker: an analysis in this process then does the arithmetic of ``jobs=N``, to the
    bit (scipy's least-squares solvers, converged to 1e-8, ended 1e-8 apart otherwise:
    OpenBLAS's threads sum in another order)."""
    import contextlib

    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a dependency; without it the default threads
        return contextlib.nullcontext()
    preload(FIT_MODULES)
    return threadpool_limits(limits=1, user_api="blas")


def die_with_parent(parent: int) -> None:
    """Linux: this process (a pool worker forked by ``parent``) is sent SIGTERM when its parent
    dies, so a killed ``relayid analyze --jobs N`` or ``batch`` leaves no orphans computing on
    (``prctl(PR_SET_PDEATHSIG)``); when the parent died before the call, it exits now."""
    if not sys.platform.startswith("linux"):  # pragma: no cover
        return
    try:
        import ctypes
        import signal

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - no prctl: as before
        return
    if os.getppid() != parent:  # the parent is gone already (the signal would never come)
        os._exit(1)


def worker_init(parent: int) -> None:
    """The initializer of relayid's pool workers: one BLAS thread, and death with the parent
    (``initargs=(os.getpid(),)`` in the parent)."""
    one_blas_thread()
    die_with_parent(parent)
