"""Per-period quantities of a signal for all periods at once.

A test of thousands of periods asks the same questions of each (its extremes, its integral
over a window, its held level).  Asked one period at a time, through ``Signal.window``, the
Python overhead of each call (30-100 us) outweighs the arithmetic: 3,333 periods times a dozen
questions took seconds.  Here the window bounds come from one ``searchsorted`` for all periods,
and reductions from one ``ufunc.reduceat``; integrals from one cumulative sum over the span of
the windows (linear in the samples of the test, not of the recording).

Conventions follow :meth:`relayid.records.Signal.window` (samples with ``a <= t <= b``) and the
scalar integrals of :mod:`relayid._numerics.integrate` (``integrate_linear``,
``integrate_step``), which these reproduce to rounding.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from .integrate import interp_at

__all__ = [
    "bounds",
    "span",
    "range_reduce",
    "range_ptp",
    "range_median",
    "range_argext",
    "integrate_linear_many",
    "integrate_step_many",
]


def bounds(t: np.ndarray, a: ArrayLike, b: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Index ranges ``[i0, i1)`` of the samples with ``a <= t <= b`` (``Signal.window``)."""
    i0 = np.searchsorted(t, np.asarray(a, float), side="left")
    i1 = np.searchsorted(t, np.asarray(b, float), side="right")
    return i0, np.maximum(i1, i0)


def range_reduce(
    ufunc: np.ufunc, x: np.ndarray, i0: np.ndarray, i1: np.ndarray, empty: float = np.nan
) -> np.ndarray:
    """``ufunc.reduce(x[i0[k]:i1[k]])`` for every ``k`` (ranges may overlap; ``empty`` where a
    range holds no sample)."""
    i0 = np.asarray(i0, np.intp)
    i1 = np.asarray(i1, np.intp)
    out = np.full(i0.shape, empty, dtype=float)
    if x.size == 0 or i0.size == 0:
        return out
    # reduceat over the interleaved starts and ends: entry 2k reduces x[i0[k]:i1[k]] (the odd
    # entries, between an end and the next start, are not used), on the span of the ranges
    # and the sample after it (a view: a copy of x with a sentinel cost 5 ms a call on a month
    # at 1 s); a range that ends at the last sample is reduced to the one before it, and the
    # last sample joined after
    has = i1 > i0
    if not has.any():
        return out
    lo = int(np.clip(i0[has], 0, x.size).min())
    hi = min(int(i1[has].max()) + 1, x.size)
    xs = x[lo:hi]
    last = xs.size - 1
    idx = np.empty(2 * i0.size, np.intp)
    idx[0::2] = np.clip(i0 - lo, 0, last)
    idx[1::2] = np.clip(i1 - lo, 0, last)
    red = ufunc.reduceat(xs, idx)[0::2]
    tail = has & (i1 - lo > last)  # (ends at x's last sample)
    if tail.any():
        one = tail & (i0 - lo >= last)  # that sample alone
        red[tail & ~one] = ufunc(red[tail & ~one], xs[last])
        red[one] = xs[last]
    out[has] = red[has]
    return out


def range_ptp(x: np.ndarray, i0: np.ndarray, i1: np.ndarray) -> np.ndarray:
    """Peak-to-peak of each range (NaN for an empty one)."""
    out_: np.ndarray = range_reduce(np.maximum, x, i0, i1) - range_reduce(np.minimum, x, i0, i1)
    return out_


def range_median(x: np.ndarray, i0: np.ndarray, i1: np.ndarray) -> np.ndarray:
    """Median of each range (NaN for an empty one).

    A relay's held level is constant over most holds: those are read from the extremes at
    once, and only the ranges that vary take a median of their own."""
    hi = range_reduce(np.maximum, x, i0, i1)
    lo = range_reduce(np.minimum, x, i0, i1)
    out = hi.copy()
    for k in np.nonzero(hi != lo)[0]:  # NaN != NaN: empty ranges stay NaN
        if i1[k] > i0[k]:
            out[k] = float(np.median(x[i0[k] : i1[k]]))
    out_: np.ndarray = out
    return out_


def range_argext(x: np.ndarray, i0: np.ndarray, i1: np.ndarray, find_max: bool) -> np.ndarray:
    """Index (into ``x``) of the first maximum (or minimum) of each range; -1 for an empty one."""
    arg: Callable[[np.ndarray], np.intp] = np.argmax if find_max else np.argmin
    out = np.full(np.shape(i0), -1, np.intp)
    for k, (a, b) in enumerate(zip(np.asarray(i0).tolist(), np.asarray(i1).tolist(), strict=True)):
        if b > a:
            out[k] = a + int(arg(x[a:b]))
    return out


def span(t: np.ndarray, a: np.ndarray, b: np.ndarray) -> slice:
    """The samples that the windows ``[a, b]`` and the interpolation at their ends touch."""
    lo = max(int(np.searchsorted(t, np.min(a), side="right")) - 1, 0)
    hi = min(int(np.searchsorted(t, np.max(b), side="right")) + 1, t.size)
    return slice(lo, hi)


def _prologue(
    t: np.ndarray, v: np.ndarray, a: ArrayLike, b: ArrayLike, ref: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The zero result, the mask of non-empty windows (all False without samples), their ends,
    and the samples of their span less ``ref``."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    out = np.zeros(a.shape)
    ok = (b > a) & (t.size > 0)
    if not ok.any():
        return out, ok, a, b, t[:0], v[:0]
    a, b = a[ok], b[ok]
    sl = span(t, a, b)
    return out, ok, a, b, t[sl], v[sl] - ref


def integrate_linear_many(
    t: np.ndarray, v: np.ndarray, a: np.ndarray, b: np.ndarray, ref: float = 0.0
) -> np.ndarray:
    """``int_a^b (v - ref) dt`` for each window, ``v`` linear between samples (trapezoid with
    interpolated ends, as :func:`relayid.estimate.integrate_linear`); 0 where ``b <= a``."""
    out, ok, a, b, tt, vv = _prologue(t, v, a, b, ref)
    if not ok.any():
        return out
    if tt.size < 2:
        out[ok] = (float(vv[0]) if vv.size else 0.0) * (b - a)
        return out
    va, vb = interp_at(a, tt, vv), interp_at(b, tt, vv)
    T = np.concatenate(([0.0], np.cumsum(0.5 * (vv[1:] + vv[:-1]) * np.diff(tt))))
    i0 = np.searchsorted(tt, a, side="right")  # first sample after a
    i1 = np.searchsorted(tt, b, side="right")  # one past the last sample at or before b
    inner = i1 > i0
    j0 = np.minimum(i0, tt.size - 1)
    j1 = np.maximum(i1 - 1, 0)
    full = 0.5 * (va + vv[j0]) * (tt[j0] - a) + (T[j1] - T[j0]) + 0.5 * (vv[j1] + vb) * (b - tt[j1])
    out[ok] = np.where(inner, full, 0.5 * (va + vb) * (b - a))
    return out


def integrate_step_many(
    t: np.ndarray, v: np.ndarray, a: np.ndarray, b: np.ndarray, ref: float = 0.0
) -> np.ndarray:
    """``int_a^b (v - ref) dt`` for each window of a step-hold ``v`` (``v[k]`` on
    ``[t[k], t[k+1])``, the first value before the first sample), as
    :func:`relayid.estimate.integrate_step`; 0 where ``b <= a``."""
    out, ok, a, b, tt, vv = _prologue(t, v, a, b, ref)
    if not ok.any():
        return out
    S = np.concatenate(([0.0], np.cumsum(vv[:-1] * np.diff(tt))))  # int from tt[0] to tt[k]
    i0 = np.maximum(np.searchsorted(tt, a, side="right") - 1, 0)  # the sample held at a
    i1 = np.searchsorted(tt, b, side="left")  # samples i0+1 .. i1-1 switch inside (a, b)
    multi = i1 > i0 + 1
    n = tt.size
    k1 = np.minimum(i0 + 1, n - 1)
    kl = np.clip(i1 - 1, 0, n - 1)
    full = vv[i0] * (tt[k1] - a) + (S[kl] - S[k1]) + vv[kl] * (b - tt[kl])
    out[ok] = np.where(multi, full, vv[i0] * (b - a))
    return out
