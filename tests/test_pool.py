"""Pool workers (``analyze(..., jobs=N)``, ``relayid batch``) run with one BLAS thread each:
numpy's and scipy's OpenBLAS both (relayid._pool)."""

from __future__ import annotations

import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor

import pytest

threadpoolctl = pytest.importorskip("threadpoolctl")


def _blas_threads() -> list[tuple[str, int]]:
    return [(i["filepath"], i["num_threads"]) for i in threadpoolctl.threadpool_info()
            if i["user_api"] == "blas"]  # fmt: skip


@pytest.mark.skipif("fork" not in mp.get_all_start_methods(), reason="needs fork")
def test_a_pool_worker_has_one_blas_thread_in_numpy_and_scipy():
    from relayid._pool import one_blas_thread, preload

    preload()
    here = _blas_threads()
    assert len(here) >= 2, here  # numpy's and scipy's libraries are both loaded
    ctx = mp.get_context("fork")
    with ProcessPoolExecutor(1, mp_context=ctx, initializer=one_blas_thread) as ex:
        there = ex.submit(_blas_threads).result()
    assert {p for p, _n in there} == {p for p, _n in here}
    assert all(n == 1 for _p, n in there), there
    if (os.cpu_count() or 1) > 1:  # the limit is the worker's only: this process keeps its own
        assert any(n > 1 for _p, n in _blas_threads())
