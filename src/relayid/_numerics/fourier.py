"""The fundamental's Fourier coefficient of a signal linear between samples over many windows
at once (the segmentation's amplitude check; :mod:`relayid.harmonics` has the other
transforms)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Any

import numpy as np

from .integrate import interp_at
from .ranges import span

__all__ = ["fourier_linear_fundamental"]


def _f12(x: complex | np.ndarray) -> tuple[Any, Any]:
    """``f1 = (1 - e^{-x})/x`` and ``f2 = (1 - e^{-x})/x^2 - e^{-x}/x`` (series for small
    ``|x|``)."""
    if isinstance(x, complex):
        if abs(x) < 1e-3:
            return 1 - x / 2 + x * x / 6 - x**3 / 24, 0.5 - x / 3 + x * x / 8 - x**3 / 30
        em1 = -np.expm1(-x)
        return em1 / x, em1 / (x * x) - np.exp(-x) / x
    small = np.abs(x) < 1e-3
    em1 = -np.expm1(-x)
    with np.errstate(divide="ignore", invalid="ignore"):
        f1 = np.where(small, 1 - x / 2 + x * x / 6 - x**3 / 24, em1 / x)
        f2 = np.where(small, 0.5 - x / 3 + x * x / 8 - x**3 / 30, em1 / (x * x) - np.exp(-x) / x)
    return f1, f2


#: the fundamental's pass takes the windows in groups of about this many samples (its
#: temporaries then stay in the cache and are reused, not faulted in afresh for every array)
_FUND_CHUNK = 1 << 16


def fourier_linear_fundamental(
    t: np.ndarray, v: np.ndarray, a: np.ndarray, b: np.ndarray
) -> np.ndarray:
    """``fourier_linear_periods(t, v, a, b, 1)[:, 1]``: the fundamental alone, for windows
    one after another (``a_{p+1} >= b_p``, as a test's periods are), in a few passes over the
    samples and no copy of them into per-window node arrays: the same integrals and kernels
    (the inner intervals of a regular window share one kernel; the two partial end
    intervals, and the intervals of an irregular window, get their own), equal to rounding.
    3,333 periods of a 2 M-sample log: 0.21 s on the general path, 0.07 s here (CPU time,
    2026-12-25).  Other windows (overlapping, unsorted, thinly spread over the samples) take
    the general path."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    n = a.size
    if n == 0 or t.size < 2:
        return fourier_linear_periods(t, v, a, b, 1)[:, 1]
    i0 = np.searchsorted(t, a, side="right")
    i1 = np.searchsorted(t, b, side="right")
    inside = np.maximum(i1 - i0, 0)
    disjoint = bool(np.all(b > a) and np.all(a[1:] >= b[:-1]))
    if not disjoint or int(i1[-1] - i0[0]) > 2 * int(inside.sum()) + 2 * n:
        return fourier_linear_periods(t, v, a, b, 1)[:, 1]
    w1 = 2 * math.pi / (b - a)
    out = _fundamental_edges(t, v, a, b, i0, i1, w1)
    csum = np.cumsum(inside + 1)
    p0 = 0
    while p0 < n:
        base = csum[p0 - 1] if p0 else 0
        p1 = min(max(int(np.searchsorted(csum, base + _FUND_CHUNK, side="right")), p0 + 1), n)
        sl = slice(p0, p1)
        out[sl] += _fundamental_inner(t, v, a[sl], w1[sl], i0[sl], i1[sl])
        p0 = p1
    return out


def _fundamental_inner(
    t: np.ndarray, v: np.ndarray, a: np.ndarray, w1: np.ndarray, i0: np.ndarray, i1: np.ndarray
) -> np.ndarray:
    """The fundamental's integral over the inner intervals of windows one after another
    (samples ``k, k + 1`` both inside window ``p``: ``i0_p <= k <= i1_p - 2``).  The intervals
    of the samples' range that straddle two windows, or lie between them, are counted in the
    window before them with weight 0."""
    n = a.size
    lo, hi = int(i0[0]), int(i1[-1])
    m = hi - lo - 1  # intervals k = lo .. hi - 2
    if m < 1:
        return np.zeros(n, complex)
    starts = np.minimum(i0 - lo, m)
    counts = np.diff(np.r_[starts, m])
    nin = np.maximum(i1 - i0 - 1, 0)
    mask = np.repeat(np.tile([True, False], n), np.column_stack([nin, counts - nin]).ravel())
    x = t[lo : hi - 1] - np.repeat(a, counts)
    x *= np.repeat(w1, counts)
    c, s = np.cos(x), np.sin(x)
    y0 = np.where(mask, v[lo : hi - 1], 0.0)
    dy = np.where(mask, np.diff(v[lo:hi]), 0.0)
    h = np.diff(t[lo:hi])
    has = nin > 0
    st = starts[has]
    hu = np.full(n, math.nan)
    hu[has] = h[st]
    # a regular window: its inner intervals agree to 1e-9 of the first (all of them do when
    # the whole range's do: the usual case, one check)
    hin = h[mask]
    if hin.size and float(np.ptp(hin)) <= 1e-9 * float(hin.min()):
        regular = has
    else:
        hm = np.where(mask, h, math.nan)
        hmax = np.full(n, math.inf)
        hmin = np.full(n, -math.inf)
        hmax[has] = np.fmax.reduceat(hm, st)
        hmin[has] = np.fmin.reduceat(hm, st)
        regular = has & (hmax - hmin <= 1e-9 * hu)
    out = np.zeros(n, complex)

    def sums(x: np.ndarray) -> np.ndarray:
        r = np.zeros(n)
        r[has] = np.add.reduceat(x, st)
        return r

    if regular.any():
        s0 = sums(c * y0) - 1j * sums(s * y0)
        s1 = sums(c * dy) - 1j * sums(s * dy)
        reg = np.flatnonzero(regular)
        f1, f2 = _f12(1j * w1[reg] * hu[reg])
        out[reg] = hu[reg] * (f1 * s0[reg] + f2 * s1[reg])
    own = np.flatnonzero(mask & ~np.repeat(regular, counts))
    if own.size:
        qo = np.repeat(np.arange(n), counts)[own]
        ho = h[own]
        g1, g2 = _f12(1j * w1[qo] * ho)
        z = (c[own] - 1j * s[own]) * ho * (y0[own] * g1 + dy[own] * g2)
        out += np.bincount(qo, weights=z.real, minlength=n)
        out += 1j * np.bincount(qo, weights=z.imag, minlength=n)
    return out


def _fundamental_edges(
    t: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    i0: np.ndarray,
    i1: np.ndarray,
    w1: np.ndarray,
) -> np.ndarray:
    """The fundamental's integral over each window's two (partial) end intervals: ``a`` to
    its first sample and its last sample to ``b`` (``a`` to ``b`` when none lies inside)."""
    n = a.size
    ends = interp_at(np.r_[a, b], t, v)
    va, vb = ends[:n], ends[n:]
    empty = i1 <= i0
    f = np.clip(i0, 0, t.size - 1)
    g = np.clip(i1 - 1, 0, t.size - 1)
    t1, v1 = np.where(empty, b, t[f]), np.where(empty, vb, v[f])
    t2, v2 = np.where(empty, b, t[g]), np.where(empty, vb, v[g])
    out = np.zeros(n, complex)
    for ts, ys, te, ye in ((a, va, t1, v1), (t2, v2, b, vb)):
        h = te - ts
        ok = h > 0
        x = w1 * (ts - a)
        g1, g2 = _f12(1j * w1 * np.where(ok, h, 1.0))
        e = np.cos(x) - 1j * np.sin(x)
        out += np.where(ok, e * h * (ys * g1 + (ye - ys) * g2), 0.0)
    return out


def _phasors(t0: np.ndarray, w: np.ndarray) -> Iterator[np.ndarray]:
    """``e^{-j w_i t0}`` for each ``w_i``.  On a ladder of harmonics (``w_i = i w_1``, the
    case of :func:`harmonics`) by powers of ``e^{-j w_1 t0}``: one complex exponential over
    the samples instead of one per harmonic (the products' rounding grows as ``i`` times the
    unit roundoff: 1e-15 at the 20th harmonic)."""
    ladder = (
        w.size > 2 and w[0] == 0.0 and bool(np.allclose(w, np.arange(w.size) * w[1], rtol=1e-12))
    )
    if not ladder:
        for wi in w:
            yield np.exp(-1j * wi * t0)
        return
    e1 = np.exp(-1j * w[1] * t0)
    cur = np.ones(t0.shape, complex)
    for _ in range(w.size):
        yield cur
        cur = cur * e1


def fourier_step(t: np.ndarray, v: np.ndarray, a: float, b: float, w: np.ndarray) -> np.ndarray:
    """``int_a^b v(t) e^{-j w (t - a)} dt`` of a step-hold signal, exactly.

    ``v[k]`` holds on ``[t[k], t[k+1])``; before the first sample the first value is assumed.
    ``w`` is an array of angular frequencies [rad/s] (``w = 0`` gives the plain integral).
    Runs of equal samples are one step (a relay's ``u`` at a 1 ms scan: a few steps a period,
    not thousands of samples).
    """
    w = np.atleast_1d(np.asarray(w, dtype=float))
    if b <= a:
        return np.zeros(w.shape, complex)
    i0 = max(int(np.searchsorted(t, a, side="right")) - 1, 0)
    i1 = int(np.searchsorted(t, b, side="left"))
    edges = np.concatenate(([a], t[i0 + 1 : i1], [b])) - a
    vals = v[i0 : i0 + edges.size - 1]
    first = np.r_[0, np.flatnonzero(vals[1:] != vals[:-1]) + 1]  # the first sample of each run
    lo = edges[first]
    hi = np.r_[edges[first[1:]], edges[-1]]
    vals = vals[first]
    h = hi - lo
    out = np.empty(w.shape, complex)
    for i, (wi, e) in enumerate(zip(w, _phasors(lo, w), strict=True)):
        if wi == 0.0:
            out[i] = np.sum(vals * h)
        else:
            # (e^{-jw lo} - e^{-jw hi}) / (jw) = e^{-jw lo} (1 - e^{-jw h}) / (jw)
            out[i] = np.sum(vals * e * (-np.expm1(-1j * wi * h)) / (1j * wi))
    return out


def fourier_linear(t: np.ndarray, v: np.ndarray, a: float, b: float, w: np.ndarray) -> np.ndarray:
    """``int_a^b v(t) e^{-j w (t - a)} dt`` of a signal linear between samples, exactly.

    The ends are interpolated linearly (outside the samples the end values hold).  On a
    regular grid (every interval the same to 1e-9 of itself, the two partial end intervals
    aside) the kernel of each interval is one number per frequency: a sum of products over the
    samples, not a complex exponential per sample and frequency.
    """
    w = np.atleast_1d(np.asarray(w, dtype=float))
    if b <= a:
        return np.zeros(w.shape, complex)
    i0, i1 = np.searchsorted(t, [a, b], side="right")
    tt = np.concatenate(([a], t[i0:i1], [b]))
    ends = interp_at(np.array([a, b]), t, v)
    vv = np.concatenate(([ends[0]], v[i0:i1], [ends[1]]))
    keep = np.diff(tt) > 0
    t0, h = tt[:-1][keep] - a, np.diff(tt)[keep]
    y0, y1 = vv[:-1][keep], vv[1:][keep]
    dy = y1 - y0
    # the inner intervals of a regular log share one kernel; the (partial) end ones get theirs
    inner_h = h[1:-1]
    hu = float(inner_h[0]) if inner_h.size else math.nan
    regular = inner_h.size > 0 and float(np.ptp(inner_h)) <= 1e-9 * hu
    out = np.empty(w.shape, complex)
    for i, (wi, e) in enumerate(zip(w, _phasors(t0, w), strict=True)):
        if wi == 0.0:
            out[i] = np.sum(0.5 * (y0 + y1) * h)
            continue
        # int_0^h (y0 + (y1-y0) s/h) e^{-x s/h} ds = h [y0 f1(x) + (y1 - y0) f2(x)]
        if regular:
            f1, f2 = _f12(complex(1j * wi * hu))
            inner = hu * (f1 * np.dot(e[1:-1], y0[1:-1]) + f2 * np.dot(e[1:-1], dy[1:-1]))
            edge = 0j
            for j in (0, h.size - 1):  # (the two partial end intervals, as scalars)
                g1, g2 = _f12(complex(1j * wi * h[j]))
                edge += e[j] * h[j] * (y0[j] * g1 + dy[j] * g2)
            out[i] = inner + edge
        else:
            f1, f2 = _f12(1j * wi * h)
            out[i] = np.sum(e * h * (y0 * f1 + dy * f2))
    return out


#: the batched transforms handle this many samples at a time (memory: ~40 bytes a sample)
_CHUNK_SAMPLES = 1 << 20


def _chunks(i0: np.ndarray, i1: np.ndarray) -> Iterator[slice]:
    """Consecutive runs of windows holding about ``_CHUNK_SAMPLES`` samples together."""
    n = i0.size
    size = np.maximum(i1 - i0, 0) + 2
    csum = np.cumsum(size)
    lo = 0
    while lo < n:
        base = csum[lo - 1] if lo else 0
        hi = int(np.searchsorted(csum, base + _CHUNK_SAMPLES, side="right"))
        hi = min(max(hi, lo + 1), n)
        yield slice(lo, hi)
        lo = hi


def _windows(
    t: np.ndarray, v: np.ndarray, a: np.ndarray, b: np.ndarray, i0: np.ndarray, i1: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The nodes of the windows ``[a_p, b_p]`` one after another: each window's start, the
    samples ``t[i0_p:i1_p]`` inside it, its end; with the window index of each node and the
    value ``v`` there (``v`` at the samples; the caller fills the two ends)."""
    cnt = np.maximum(i1 - i0, 0)
    n_nodes = cnt + 2
    first = np.r_[0, np.cumsum(n_nodes)[:-1]]  # the start node of each window
    total = int(n_nodes.sum())
    pid = np.repeat(np.arange(a.size), n_nodes)
    pos = np.arange(total) - first[pid]  # 0 = start, 1..cnt = samples, cnt+1 = end
    src = i0[pid] + pos - 1  # the sample of an inner node
    inner = (pos > 0) & (pos <= cnt[pid])
    tt = np.where(inner, t[np.clip(src, 0, t.size - 1)], 0.0)
    vv = np.where(inner, v[np.clip(src, 0, v.size - 1)], 0.0)
    tt[first] = a
    last = first + n_nodes - 1
    tt[last] = b
    return tt, vv, pid


def fourier_linear_periods(
    t: np.ndarray, v: np.ndarray, a: np.ndarray, b: np.ndarray, kmax: int
) -> np.ndarray:
    """:func:`fourier_linear` of every window ``[a_p, b_p]`` at its harmonics
    ``w = k 2 pi / (b_p - a_p)``, ``k = 0 .. kmax``: an ``(n, kmax + 1)`` array.

    The same exact integrals of ``y`` linear between samples, in one pass over the samples
    per harmonic for all windows at once (a loop over the harmonics, not over the periods:
    3,333 periods of a 2 M-sample log took 10,000 calls).  On a window whose inner intervals
    are equal to 1e-9 the kernel of those intervals is one number per harmonic, as in
    :func:`fourier_linear`."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    out = np.zeros((a.size, kmax + 1), complex)
    if a.size == 0 or t.size == 0:
        return out
    i0 = np.searchsorted(t, a, side="right")
    i1 = np.searchsorted(t, b, side="right")
    if _long_windows(i0, i1):
        return _each_window(fourier_linear, t, v, a, b, kmax)
    for ch in _chunks(i0, i1):
        out[ch] = _fourier_linear_chunk(t, v, a[ch], b[ch], i0[ch], i1[ch], kmax)
    out[~(b > a)] = 0.0
    return out


#: windows of more samples than this on average are transformed one at a time (views of the
#: samples, a few numpy calls per harmonic); the batched path copies every sample into its
#: interval arrays, which only pays off for many short windows
PER_WINDOW_SAMPLES = 2000


def _long_windows(i0: np.ndarray, i1: np.ndarray) -> bool:
    return bool(np.mean(np.maximum(i1 - i0, 0)) > PER_WINDOW_SAMPLES)


def _each_window(
    fn: Any, t: np.ndarray, v: np.ndarray, a: np.ndarray, b: np.ndarray, kmax: int
) -> np.ndarray:
    out = np.zeros((a.size, kmax + 1), complex)
    ks = np.arange(kmax + 1)
    for i in range(a.size):
        if b[i] > a[i]:
            out[i] = fn(t, v, float(a[i]), float(b[i]), 2 * math.pi / (b[i] - a[i]) * ks)
    return out


def _fourier_linear_chunk(
    t: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    i0: np.ndarray,
    i1: np.ndarray,
    kmax: int,
) -> np.ndarray:
    n = a.size
    tt, vv, pid = _windows(t, v, a, b, i0, i1)
    n_nodes = np.maximum(i1 - i0, 0) + 2
    first = np.r_[0, np.cumsum(n_nodes)[:-1]]
    last = first + n_nodes - 1
    ends = interp_at(np.r_[a, b], t, v)
    vv[first], vv[last] = ends[:n], ends[n:]
    # intervals: node j to j + 1 inside one window, of positive length
    seg = np.ones(tt.size, bool)
    seg[last] = False
    seg[-1] = False
    j = np.flatnonzero(seg)
    h = tt[j + 1] - tt[j]
    keep = h > 0
    j, h = j[keep], h[keep]
    q = pid[j]
    t0 = tt[j] - a[q]
    y0 = vv[j]
    dy = vv[j + 1] - y0
    # the first and last kept interval of each window are its (partial) ends
    cnt = np.bincount(q, minlength=n)
    start = np.r_[0, np.cumsum(cnt)[:-1]]
    is_end = np.zeros(j.size, bool)
    has = cnt > 0
    is_end[start[has]] = True
    is_end[(start + cnt - 1)[has]] = True
    # a regular window: its inner intervals (all but the two ends) agree to 1e-9 of the first
    inner = ~is_end
    hu = np.full(n, math.nan)
    with_inner = cnt >= 3
    hu[with_inner] = h[start[with_inner] + 1]
    hmax = _segment_sums(h[inner], q[inner], n, np.maximum, -math.inf)
    hmin = _segment_sums(h[inner], q[inner], n, np.minimum, math.inf)
    regular = with_inner & (hmax - hmin <= 1e-9 * hu)
    shared = inner & regular[q]  # intervals whose kernel is their window's
    own = ~shared
    w1 = 2 * math.pi / np.where(b > a, b - a, 1.0)  # (empty windows: zeros, set below)
    out = np.zeros((n, kmax + 1), complex)
    out[:, 0] = _segment_sums(0.5 * (y0 + y0 + dy) * h, q, n)
    if kmax == 0:
        return out
    e1 = _unit_phasors(w1[q] * t0)
    # the two sets as contiguous arrays, once (intervals are in window order)
    qs, y0s, dys, e1s = q[shared], y0[shared], dy[shared], e1[shared]
    qo, ho, y0o, dyo, e1o = q[own], h[own], y0[own], dy[own], e1[own]
    es = np.ones(qs.size, complex)
    eo = np.ones(qo.size, complex)
    reg = np.flatnonzero(regular)
    for k in range(1, kmax + 1):
        wk = k * w1
        acc = np.zeros(n, complex)
        if qs.size:
            es *= e1s
            s0 = _segment_sums(es * y0s, qs, n)
            s1 = _segment_sums(es * dys, qs, n)
            f1, f2 = _f12(1j * wk[reg] * hu[reg])
            acc[reg] = hu[reg] * (f1 * s0[reg] + f2 * s1[reg])
        if qo.size:
            eo *= e1o
            g1, g2 = _f12(1j * wk[qo] * ho)
            acc += _segment_sums(eo * ho * (y0o * g1 + dyo * g2), qo, n)
        out[:, k] = acc
    return out


def _unit_phasors(x: np.ndarray) -> np.ndarray:
    """``e^{-j x}`` from a cosine and a sine (numpy's complex ``exp`` is 3x slower)."""
    out = np.empty(x.shape, complex)
    out.real = np.cos(x)
    out.imag = -np.sin(x)
    return out


def _segment_sums(
    x: np.ndarray, q: np.ndarray, n: int, op: Any = np.add, empty: float = 0.0
) -> np.ndarray:
    """``op``-reduction (sum by default) of ``x`` by window ``q`` (sorted; ``empty`` for
    windows without entries)."""
    out = np.full(n, empty, x.dtype)
    if q.size == 0:
        return out
    starts = np.flatnonzero(np.r_[True, q[1:] != q[:-1]])
    out[q[starts]] = op.reduceat(x, starts)
    return out


def fourier_step_periods(
    t: np.ndarray, v: np.ndarray, a: np.ndarray, b: np.ndarray, kmax: int
) -> np.ndarray:
    """:func:`fourier_step` of every window ``[a_p, b_p]`` at its harmonics ``k = 0 ..
    kmax``, for all windows at once (runs of equal samples are one step, as there)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    n = a.size
    out = np.zeros((n, kmax + 1), complex)
    if n == 0 or t.size == 0:
        return out
    # a step-hold signal is the same function without the samples that repeat the value
    # before them (a relay's u logged at every scan: two changes a period, not thousands)
    sl = span(t, a, b)
    t, v = t[sl], v[sl]
    if t.size > 1:
        changed = np.r_[True, v[1:] != v[:-1]]
        if not changed.all():
            t, v = t[changed], v[changed]
    i0 = np.maximum(np.searchsorted(t, a, side="right") - 1, 0)
    i1 = np.searchsorted(t, b, side="left")
    if _long_windows(i0, i1):
        return _each_window(fourier_step, t, v, a, b, kmax)
    # edges: a, t[i0+1 : i1], b; the value on [edge_m, edge_m+1) is v[i0 + m]
    tt, _vv, pid = _windows(t, v, a, b, i0 + 1, i1)
    n_nodes = np.maximum(i1 - i0 - 1, 0) + 2
    first = np.r_[0, np.cumsum(n_nodes)[:-1]]
    pos = np.arange(tt.size) - first[pid]
    vals = v[np.clip(i0[pid] + pos, 0, v.size - 1)]
    last = first + n_nodes - 1
    seg = np.ones(tt.size, bool)
    seg[last] = False
    j = np.flatnonzero(seg)  # step m of window p: [tt[j], tt[j + 1]), value vals[j]
    q = pid[j]
    vj = vals[j]
    # runs of equal values inside a window are one step
    new = np.r_[True, (q[1:] != q[:-1]) | (vj[1:] != vj[:-1])]
    rs = np.flatnonzero(new)
    re = np.r_[rs[1:], j.size] - 1  # the last step of each run
    qr = q[rs]
    lo = tt[j[rs]] - a[qr]
    hi = tt[j[re] + 1] - a[qr]
    vr = vj[rs]
    hr = hi - lo
    out[:, 0] = np.bincount(qr, weights=vr * hr, minlength=n)
    w1 = 2 * math.pi / np.where(b > a, b - a, 1.0)  # (empty windows: zeros, set below)
    e1 = _unit_phasors(w1[qr] * lo)
    e = np.ones(rs.size, complex)
    for k in range(1, kmax + 1):
        e = e * e1
        wk = k * w1[qr]
        term = vr * e * (-np.expm1(-1j * wk * hr)) / (1j * wk)
        out[:, k] = np.bincount(qr, weights=term.real, minlength=n) + 1j * np.bincount(
            qr, weights=term.imag, minlength=n
        )
    out[~(b > a)] = 0.0
    return out
