"""Samples stamped far outside a recording (a corrupted timestamp): the readers drop them as
they read, :func:`relayid.screen.screen` from a recording made in memory."""

from __future__ import annotations

import numpy as np

__all__ = ["stray_masks", "stray_limits_sorted"]


def stray_masks(times: list[np.ndarray]) -> list[np.ndarray]:
    """Per array of times [s], the mask of the samples that belong to the recording.

    The core of the recording is all its samples but the few (3, or 0.1 %) at each end; a
    sample farther outside the core than ten times its span (and an hour) is stray: a log
    time of 0 or of 2262, a row stamped in another century.  A sparse stretch of real data (a
    compressed flat baseline, a setpoint published once) lies within that distance."""
    arrs = [np.asarray(t, float) for t in times]
    if all(a.size < 2 or bool(np.all(a[1:] >= a[:-1])) for a in arrs):  # (no NaN either)
        lim = stray_limits_sorted(arrs, sum(a.size for a in arrs))
    else:
        allt = np.concatenate(arrs)
        allt = allt[np.isfinite(allt)]
        lim = _stray_limits(allt, allt, allt.size)
    if lim is None:
        return [np.ones(a.size, bool) for a in arrs]
    return [(a >= lim[0]) & (a <= lim[1]) for a in arrs]


def stray_limits_sorted(arrs: list[np.ndarray], n: int) -> tuple[float, float] | None:
    """The times [s] outside which a sample is stray (:func:`stray_masks`) when every array
    is sorted and ``n`` samples long together; None: none is.  Only the first and last
    ``k + 1`` samples of each are read (sliceable: a caller may pass a lazy view of times
    held in other units, converted on slicing)."""
    k = max(3, n // 1000)
    # sorted arrays: the k-th smallest of them all is among the k + 1 first of each
    head = np.concatenate([np.asarray(a[: k + 1], float) for a in arrs]) if arrs else np.zeros(0)
    tail = np.concatenate([np.asarray(a[-(k + 1) :], float) for a in arrs]) if arrs else np.zeros(0)
    return _stray_limits(head, tail, n)


def _stray_limits(head: np.ndarray, tail: np.ndarray, n: int) -> tuple[float, float] | None:
    k = max(3, n // 1000)
    if n <= 2 * k + 2:
        return None
    # the two order statistics only (partitions, linear; a month at 1 s is 7.8 M stamps)
    core_lo = np.partition(head, k)[k]
    core_hi = np.partition(tail, tail.size - 1 - k)[tail.size - 1 - k]
    reach = max(STRAY_SPANS * float(core_hi - core_lo), STRAY_MIN_S)
    return core_lo - reach, core_hi + reach


#: a stamp farther than ten times the span of the recording's core (and this many seconds)
#: outside it is stray (a corrupted timestamp), not data
STRAY_SPANS = 10.0


STRAY_MIN_S = 3600.0
