"""The whole periods of a phase (step 5 of :mod:`relayid.segment`): from switch to switch of
one direction with one of the other between, those with a gap in ``y`` rejected, and what the
settling test compares of each (length, half peak-to-peak amplitude, fundamental amplitude)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .._numerics import ranges as _rg
from ..errors import InsufficientPeriodsError
from ..records import Period, Recording, RejectedPeriod, Signal
from .levels import _Phase
from .options import SegmentOptions
from .switches import _Mode


def _max_gaps(t: np.ndarray, cands: Sequence[tuple[int, float, float, float]]) -> list[float]:
    """The longest sample interval of ``t`` over each candidate period ``(i, a, b, mid)``,
    the intervals into and out of it included (inf without one)."""
    if not cands:
        return []
    i0 = np.searchsorted(t, [c[1] for c in cands])
    i1 = np.searchsorted(t, [c[2] for c in cands])
    s0, s1 = np.maximum(i0 - 1, 0), np.minimum(i1 + 1, t.size)
    lo, hi = int(s0.min()), int(s1.max())
    gaps = np.diff(t[lo:hi])
    out_: list[float] = _rg.range_reduce(
        np.maximum, gaps, s0 - lo, s1 - 1 - lo, empty=np.inf
    ).tolist()
    return out_


_Cand = tuple[int, float, float, float]  # a candidate period: (index, start, end, mid switch)


def _candidate_periods(
    up: np.ndarray, down: np.ndarray, ph: _Phase, opts: SegmentOptions, path: str
) -> tuple[list[_Cand], list[RejectedPeriod], bool]:
    """The candidate whole periods, the stretches that are not, and whether they start on
    rising switches."""
    # rising switch to rising switch; a short test with more whole periods from falling switch
    # to falling switch (one that starts and ends falling) is taken that way instead
    rising = _whole_periods(up, down, ph.start, ph.end, "rising", "falling")
    falling = _whole_periods(down, up, ph.start, ph.end, "falling", "rising")
    if len(rising[0]) >= opts.min_settled_periods + 2 or len(rising[0]) >= len(falling[0]):
        cands, rejected = rising
        starts_rising = True
    else:
        cands, rejected = falling
        starts_rising = False
    if not cands and max(up.size, down.size) < 2:
        raise InsufficientPeriodsError(f"{path}: the relay test has no whole period")
    return cands, rejected, starts_rising


def _gap_free_periods(
    rec: Recording,
    ph: _Phase,
    cands: list[_Cand],
    rejected: list[RejectedPeriod],
    opts: SegmentOptions,
    mode: _Mode,
) -> tuple[list[_Cand], float, float]:
    """The candidate periods without a gap in y (the others go to ``rejected``), and the
    median sample intervals [s] of u and y in the phase."""
    u, y = rec.u, rec.y
    # gaps: missing data, not compression (a compressed y is linear between its archived
    # points; only an interval that spans a turn of the oscillation cannot be)
    # (the intervals in the phase: a long export's elsewhere are not this test's)
    ty, tu = y.window(ph.start, ph.end).t, u.window(ph.start, ph.end).t
    ty, tu = (ty if ty.size > 1 else y.t), (tu if tu.size > 1 else u.t)
    dt_y = float(np.median(np.diff(ty))) if ty.size > 1 else np.inf
    dt_u = float(np.median(np.diff(tu))) if tu.size > 1 else np.inf
    gap_limit = opts.gap_factor * dt_y
    if not mode.regular_y:
        gap_limit = max(gap_limit, 0.5 * mode.pu)
    kept: list[_Cand] = []
    for (i, a, b, mid), gy in zip(cands, _max_gaps(y.t, cands), strict=True):
        if gy > gap_limit:
            rejected.append(
                RejectedPeriod(i, a, b, f"gap of {gy:.3g} s in y (median interval {dt_y:.3g} s)")
            )
            continue
        kept.append((i, a, b, mid))
    if not kept:
        raise InsufficientPeriodsError(
            f"{rec.source.path}: no whole period of the relay test is usable"
        )
    return kept, dt_u, dt_y


@dataclass(frozen=True)
class _Measures:
    """What the settling test compares, per kept period."""

    P: np.ndarray  # [s] length
    A: np.ndarray  # [y] half peak-to-peak amplitude of y
    F: np.ndarray  # [y] amplitude of the fundamental of y
    step: float  # [y] median of each period's largest sample-to-sample step of y


def _period_measures(y: Signal, kept: list[_Cand]) -> _Measures:
    """Length, amplitude and fundamental amplitude of every kept period (all at once)."""
    P = np.array([b - a for _, a, b, _ in kept])
    ka, kb = _rg.bounds(y.t, [a for _, a, _, _ in kept], [b for _, _, b, _ in kept])
    A = 0.5 * _rg.range_ptp(y.values, ka, kb)
    F = fundamental_amplitudes(
        y, np.array([a for _, a, _, _ in kept]), np.array([b for _, _, b, _ in kept])
    )
    # a sampled peak misses the true one by up to one sample step of y
    # the largest sample-to-sample step of each period: steps k .. k+1 inside its samples
    lo, hi = int(ka.min()), int(kb.max())
    dy = np.abs(np.diff(y.values[lo:hi]))
    step = float(np.median(_rg.range_reduce(np.maximum, dy, ka - lo, kb - 1 - lo, empty=0.0)))
    return _Measures(P, A, F, step)


def _period(starts_rising: bool, i: int, a: float, b: float, mid: float, f: float) -> Period:
    """The Period ``i`` from ``a`` to ``b`` [s], its switch of the other direction at ``mid``."""
    if starts_rising:
        return Period(i, a, b, mid, a_fund=f)
    return Period(i, a, b, a, switch_up=mid, a_fund=f)


def _whole_periods(
    starts: np.ndarray, mids: np.ndarray, t_first: float, t_end: float, one: str, other: str
) -> tuple[list[tuple[int, float, float, float]], list[RejectedPeriod]]:
    """Candidate whole periods from each switch in ``starts`` to the next, with the one switch
    of the other direction inside (``(index, start, end, that switch)``), and the stretches that
    are not whole periods, with why."""
    rejected: list[RejectedPeriod] = []
    if starts.size and starts[0] > t_first:
        rejected.append(
            RejectedPeriod(-1, t_first, float(starts[0]), f"lead-in before the first {one} switch")
        )
    cands: list[tuple[int, float, float, float]] = []
    # the switches of the other direction strictly inside each period, by bisection (a mask
    # over all of them per period cost 0.1 s for the 3,333 periods of a 2 M-sample log)
    ms = np.sort(np.asarray(mids, float))
    lo = np.searchsorted(ms, starts[:-1], side="right")
    count = np.searchsorted(ms, starts[1:], side="left") - lo
    for i in range(starts.size - 1):
        a, b = float(starts[i]), float(starts[i + 1])
        if count[i] != 1:
            n_in = max(int(count[i]), 0)
            rejected.append(RejectedPeriod(i, a, b, f"{n_in} {other} switches in the period"))
            continue
        cands.append((i, a, b, float(ms[lo[i]])))
    if starts.size and t_end > starts[-1]:
        rejected.append(
            RejectedPeriod(starts.size - 1, float(starts[-1]), t_end, "partial trailing period")
        )
    return cands, rejected


def fundamental_amplitude(y: Signal, a: float, b: float) -> float:
    """``|Y_1|``: amplitude of the first harmonic of ``y`` over one period ``[a, b]``.

    Noise averages out of this Fourier integral, while it adds to the peaks of ``y``: the
    robust alternative to the half peak-to-peak ``a`` of Eq. 1, and the settling test's
    measure of a start-up transient.  The integral is exact for ``y`` linear between its
    samples (:func:`relayid.harmonics.fourier_linear_periods`; a trapezoid rule on
    ``y e^{-iwt}`` would err by several % on a compressed ``y`` with a few points a period).
    """
    return float(fundamental_amplitudes(y, np.array([a]), np.array([b]))[0])


def fundamental_amplitudes(y: Signal, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """:func:`fundamental_amplitude` of every period ``[a_i, b_i]`` at once
    (:func:`relayid.harmonics.fourier_linear_fundamental`: a few passes over the samples, not
    a call per period)."""
    from .._numerics.fourier import fourier_linear_fundamental

    a = np.asarray(a, float)
    b = np.asarray(b, float)
    if a.size == 0:
        return np.zeros(0)
    c = fourier_linear_fundamental(y.t, y.values, a, b)
    out: np.ndarray = np.abs(c * 2.0 / np.where(b > a, b - a, np.nan))
    return out
