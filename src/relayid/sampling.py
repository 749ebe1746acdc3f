"""How each signal of a recording was stored: its sampling model.

A controller scans every ``Ts`` seconds; what reaches relayid is what an archive kept of it:

* ``regular`` -- a sample every ``interval_s`` (the scan itself, or every n-th scan);
* ``on-change`` -- a step signal (a controller output) stored only when it changes: a value
  holds until the next one, and the timestamp of each change is exact;
* ``compressed`` -- a measurement stored on exception or by swinging-door compression: linear
  between the archived points (a long flat stretch held by two points is data, not a gap);
* ``mixed`` -- regular over most of the window but with longer steps elsewhere (exception
  reporting on a noisy signal, or a logger that drops samples).

:func:`signal_sampling` infers the model of one signal from its timestamps and values,
:func:`describe` that of every signal of a recording (or of a window of it), with the time grid
all the timestamps sit on and, where it can be told, the controller's scan:

* given by the user (``--scan-time``);
* the grid of the timestamps of an on-change or compressed signal: the archive timestamps each
  kept value with the scan that produced it, and many kept values at unrelated phases sit on
  the scan's grid and no coarser one;
* otherwise unknown: a regular log at one interval cannot tell the scan from a multiple of it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .records import Recording, Signal

__all__ = [
    "value_step",
    "SignalSampling",
    "Sampling",
    "signal_sampling",
    "describe",
    "time_grid",
    "coarse_y",
    "between_samples",
]

#: a regular signal has at least this fraction of its intervals within 1 % of the median
REGULAR_FRACTION = 0.95

#: a log on no time grid whose steps lie within ``JITTER_NEAR`` of their median (at least
#: ``JITTER_NEAR_SHARE`` of them) and within ``JITTER_FRACTION`` (all but
#: ``1 - REGULAR_FRACTION``) is regular with a jittering clock.  The incubator of
#: ``shared/field_data``: 94.4-100 % of its 3 s steps within 20 %, 98.9-100 % within 50 %, on
#: no grid; swinging-door archives of the sampling matrix (tests/test_sampling.py) hold at
#: most 73 % of their steps within 20 % of the median
JITTER_FRACTION = 0.5
JITTER_NEAR = 0.2
JITTER_NEAR_SHARE = 0.9

#: fewer samples a period than this is a coarse log: a straight line between samples of y
#: misses its turns, and at an unknown scan u is taken as coarser than the relay acted
COARSE_SAMPLES_PER_PERIOD = 100.0


@dataclass(frozen=True)
class SignalSampling:
    """The sampling model of one signal over a window."""

    kind: str  # "regular" | "on-change" | "compressed" | "mixed"
    n: int
    interval_s: float  # regular: the interval; otherwise the median interval
    mean_interval_s: float  # [s] span / (n - 1): the density of the information
    max_interval_s: float
    grid_s: float | None  # [s] the time grid its timestamps sit on, or None

    @property
    def regular(self) -> bool:
        return self.kind == "regular"


@dataclass(frozen=True)
class Sampling:
    """The sampling of the signals of a recording (or of one test window).

    ``scan_s`` is the controller's scan when it is known (``scan_source`` says how), else None.
    """

    signals: Mapping[str, SignalSampling]
    grid_s: float | None  # the grid all timestamps sit on
    scan_s: float | None
    scan_source: str


def value_step(values: np.ndarray) -> float | None:
    """The step ``q`` a signal's stored values move in (ADC or export rounding), or None.

    The values then sit on a grid ``v0 + k q``.  The candidates are the smallest changes
    between samples (an ADC's step) and the decimal steps ``1, 2, 5 x 10^k`` (rounding to
    digits); ``q`` is the largest that at least 99 % of the values sit on, to 2 % of it.
    Steps finer than 1e-9 of the values (float resolution) or than 1e-6 of their range are
    not rounding."""
    v = np.asarray(values, float)
    vmax, vmin = (float(np.max(v)), float(np.min(v))) if v.size else (0.0, 0.0)
    if not (math.isfinite(vmax) and math.isfinite(vmin)):  # (NaN or inf: drop them)
        v = v[np.isfinite(v)]
        vmax, vmin = (float(np.max(v)), float(np.min(v))) if v.size else (0.0, 0.0)
    if v.size < 20:
        return None
    d = np.abs(np.diff(v))
    moved = np.flatnonzero(d > 0)
    d = d[moved]
    if d.size < 20:
        return None
    floor = max(1e-9 * max(abs(vmax), abs(vmin)), 1e-6 * (vmax - vmin), 1e-300)
    # the typical and the small changes from an even subsample of them (quantiles of
    # 20,000 changes; the smallest from all)
    ds = d[:: max(1, d.size // 20000)]
    top = float(np.median(ds))
    cands = {float(np.min(d)), float(np.percentile(ds, 5))}
    for k in range(math.floor(math.log10(floor)), math.ceil(math.log10(top)) + 1):
        cands.update(m * 10.0**k for m in (1.0, 2.0, 5.0))
    v0 = v[0]
    # a candidate is tried on an even subsample first (20,000 values tell a fraction to
    # +-0.2 %): only one within reach of 99 % is tried on every value (linear, not a pass
    # over a million samples per candidate)
    sub = v[:: max(1, v.size // 20000)] - v0
    # a held signal (a relay's u, a step-hold log) is checked once per run of equal values,
    # each weighted by its length
    weight: np.ndarray | None = None
    held = v
    if moved.size < v.size // 4:
        first = np.r_[0, moved + 1]
        weight = np.diff(np.r_[first, v.size])
        held = v[first]
    for q in sorted((c for c in cands if floor <= c <= top), reverse=True):
        r = sub / q
        if sub.size < v.size and np.mean(np.abs(r - np.round(r)) < 0.02) < 0.97:
            continue
        if _on_grid(held, v0, q, weight) / v.size >= 0.99:
            return q
    return None


def _on_grid(v: np.ndarray, v0: float, q: float, weight: np.ndarray | None) -> float:
    """How many of ``v`` (each counted ``weight`` times) lie within 2 % of ``q`` of the grid
    ``v0 + k q``: in blocks of 64 k values through two buffers (a 2 M-sample phase then costs
    no fresh arrays of its size: 0.3 s of its segmentation with them)."""
    block = 1 << 16
    r = np.empty(min(block, v.size))
    k = np.empty_like(r)
    total = 0.0
    for i in range(0, v.size, block):
        j = min(i + block, v.size)
        rb, kb = r[: j - i], k[: j - i]
        np.subtract(v[i:j], v0, out=rb)
        np.divide(rb, q, out=rb)
        np.round(rb, out=kb)
        np.subtract(rb, kb, out=rb)
        np.abs(rb, out=rb)
        on = rb < 0.02
        total += float(np.count_nonzero(on)) if weight is None else float(weight[i:j] @ on)
    return total


def time_grid(t: np.ndarray, tol: float = 1e-3) -> float | None:
    """The coarsest step ``g`` with every timestamp on ``t0 + k g`` (to ``tol g``), or None.

    Differences of timestamps are integer multiples of the grid; the smallest difference is a
    candidate, refined by the greatest common divisor of the differences (so that two
    decimated signals at different phases give their common grid).
    """
    t = np.asarray(t, float)
    if t.size < 3:
        return None
    d = np.diff(t)
    if np.any(d < 0):  # (a recording's times are sorted: no sort then)
        d = np.diff(np.sort(t))
    return _grid_of_steps(d[d > 0], tol)


def _grid_of_steps(d: np.ndarray, tol: float = 1e-3) -> float | None:
    """:func:`time_grid` from the positive differences ``d`` of sorted timestamps."""
    if d.size < 2:
        return None
    g = float(np.min(d))
    if float(np.max(d)) - g <= tol * g:  # every step the same: a regular log's grid
        return g
    g_min = g / 50.0  # a grid much finer than the closest samples explains nothing
    for _ in range(6):
        if g < g_min:
            return None
        r = d / g
        off = np.abs(r - np.round(r))
        # (the square root only where the offset could be too large: off > tol)
        near = off > tol
        bad = np.zeros(d.size, bool)
        bad[near] = off[near] > tol * np.sqrt(np.maximum(r[near], 1.0))
        if not np.any(bad):
            return g
        # a remainder of the division is a finer common step
        rem = (r[bad] - np.floor(r[bad])) * g
        rem = np.minimum(rem, g - rem)
        cand = float(np.min(rem[rem > tol * g])) if np.any(rem > tol * g) else 0.0
        if not cand > 0 or cand < 1e-9 * g:
            return None
        g = cand
    return None


def signal_sampling(
    sig: Signal,
    start: float | None = None,
    end: float | None = None,
    period: float | None = None,
) -> SignalSampling:
    """The sampling model of ``sig`` over ``[start, end]`` (the whole signal by default).

    With the oscillation ``period`` [s], a signal regular but for long steps about as often as
    the oscillation turns (an exception report that skips the flat tops of ``y``) is ``mixed``:
    a logger that loses data does so far more rarely.
    """
    if start is not None or end is not None:
        lo = -math.inf if start is None else start
        hi = math.inf if end is None else end
        sig = sig.window(lo, hi)
    t, v = sig.t, sig.values
    n = int(t.size)
    if n < 3:
        return SignalSampling("regular", n, math.nan, math.nan, math.nan, None)
    d = np.diff(t)
    mn = float(np.min(d))
    if not mn > 0:
        d = d[d > 0]
        if d.size == 0:
            return SignalSampling("regular", n, math.nan, math.nan, math.nan, None)
        mn = float(np.min(d))
    mx = float(np.max(d))
    mean = float(t[-1] - t[0]) / (n - 1)
    if mx - mn <= 1e-9 * mx:
        # a regular log's steps agree to float noise: their middle is the median, every step
        # is near it, none is long, and the grid is the step (four passes over a month, not 12)
        return SignalSampling("regular", n, 0.5 * (mn + mx), mean, mx, mn)
    med = float(np.median(d))
    near = np.abs(d - med) <= max(0.01 * med, 1.1e-3)  # (timestamps kept to the ms)
    frac = float(np.mean(near))
    grid = _grid_of_steps(d)
    held = sig.kind == "step" and float(np.mean(v[1:] != v[:-1])) >= 0.5
    if frac < REGULAR_FRACTION and grid is None and not held:
        # a logger's clock jitters (a 3 s loop on a PC: steps of 2.9-3.1 s, now and then a
        # late sample and an early one): on no grid, its steps scatter about the median
        # rather than fall on multiples of a scan as an archive's do (not a signal stored
        # on change: its steps are the relay's holds, alike too)
        dev = np.abs(d - med)
        if float(np.mean(dev <= JITTER_NEAR * med)) >= JITTER_NEAR_SHARE:
            frac = float(np.mean(dev <= JITTER_FRACTION * med))
    n_long = int(np.count_nonzero(d > 3.0 * med))
    turns = (float(t[-1] - t[0]) / period) if period and period > 0 else math.inf
    if frac >= REGULAR_FRACTION and n_long < turns:  # (a rare gap leaves it regular)
        return SignalSampling("regular", n, med, mean, mx, grid)
    if frac >= REGULAR_FRACTION and sig.kind != "step":
        return SignalSampling("mixed", n, med, mean, mx, grid)
    if sig.kind == "step":
        changes = float(np.mean(v[1:] != v[:-1]))
        kind = "on-change" if changes >= 0.9 else "mixed"
    else:
        # a measurement stored on exception or compressed: long steps where it moves
        # straight, short ones where it turns
        kind = "mixed" if frac >= 0.5 else "compressed"
    return SignalSampling(kind, n, med, mean, mx, grid)


def describe(
    rec: Recording,
    start: float | None = None,
    end: float | None = None,
    *,
    scan_time: float | None = None,
    period: float | None = None,
) -> Sampling:
    """The sampling of every signal of ``rec`` over ``[start, end]`` and the controller scan
    where it can be told (``scan_time`` [s]: the user's; ``period`` [s]: of the oscillation,
    see :func:`signal_sampling`)."""
    sigs: dict[str, SignalSampling] = {}
    # signals on one time array (a wide export) share its model: a regular one always, else
    # those of one kind (only a step signal's irregular model reads its values)
    by_time: dict[tuple[int, bool], SignalSampling] = {}
    for r, s in rec.signals.items():
        key = (id(s.t), s.kind == "step")
        hit = by_time.get(key)
        other = by_time.get((id(s.t), s.kind != "step"))
        if hit is None and other is not None and other.regular:
            hit = other
        if hit is None:
            hit = by_time[key] = signal_sampling(s, start, end, period)
        sigs[r] = hit
    times = []
    for s in rec.signals.values():
        w = (
            s
            if start is None and end is None
            else s.window(-math.inf if start is None else start, math.inf if end is None else end)
        )
        times.append(w.t)
    if times and all(w.size == times[0].size and np.array_equal(w, times[0]) for w in times[1:]):
        grid = next(iter(sigs.values())).grid_s  # one time column for all (a wide export)
    else:
        grid = time_grid(np.unique(np.concatenate(times)) if times else np.zeros(0))
    if scan_time is not None:
        return Sampling(sigs, grid, float(scan_time), "user (--scan-time)")
    irregular = [r for r, s in sigs.items() if s.kind in ("on-change", "compressed") and s.n >= 10]
    if irregular and grid is not None:
        return Sampling(
            sigs,
            grid,
            grid,
            f"the time grid of the {', '.join(irregular)} timestamps (an archive stamps each "
            "kept value with the scan that produced it)",
        )
    return Sampling(
        sigs,
        grid,
        None,
        "unknown: a regular log cannot tell the controller's scan from a multiple of it",
    )


def coarse_y(test: Any) -> bool:
    """True when ``y`` in the test is too coarse for a straight line between its samples: a
    regular log with fewer than 100 samples a period, or a compressed or exception-reported
    ``y`` (linear between its archived points only to within their deviation)."""
    samp = getattr(test, "sampling", None)
    if samp is None or "y" not in samp.signals or not test.periods:
        return False
    sy = samp.signals["y"]
    pu = float(np.median([p.length for p in test.periods]))
    dt = sy.interval_s if sy.kind == "regular" else sy.mean_interval_s
    return sy.kind != "regular" or (math.isfinite(dt) and dt > pu / COARSE_SAMPLES_PER_PERIOD)


def between_samples(
    rec: Recording,
    test: Any,
    structure: str,
    params: Mapping[str, float],
    start: float,
    max_points: int = 2_000_000,
) -> Recording:
    """``rec`` with ``y`` over the test following the identified model's curve between its
    logged samples, which it still passes through exactly.

    A coarse or compressed log keeps ``y`` only at its samples; a straight line between them
    cuts every turn of the oscillation (the area, the peaks and the harmonics of ``y`` all
    err with it).  When a model replays the log, its output ``m(t)`` has the right shape
    between the samples: ``y(t) = y_lin(t) + m(t) - m_lin(t)``, with ``y_lin`` and ``m_lin``
    the straight lines between the samples.  The curve is sampled at a tenth of ``y``'s mean
    interval (at most 500 points a period, ``max_points`` in all); the logged samples stay in
    the recording as ``y_logged``, which the fits and the noise and quantisation checks use.
    """
    from ._numerics.lti import STRUCTURES, event_input, event_response

    y = rec.y_logged
    a, b = float(test.start), float(test.end)
    seg = y.window(a, b)
    if seg.t.size < 4:
        return rec
    pu = float(np.median([p.length for p in test.periods]))
    mean_dt = float(seg.t[-1] - seg.t[0]) / (seg.t.size - 1)
    step = max((b - a) / max_points, min(pu / 500.0, mean_dt / 10.0))
    grid = np.unique(np.r_[a + step * np.arange(int((b - a) / step) + 1), seg.t])
    x = np.array([float(params[k]) for k in STRUCTURES[structure]])
    ev = event_input(rec.u.t, rec.u.values, test.u0, start, b)
    m_grid = event_response(structure, x, ev.t, ev.dv, grid) + test.y0
    m_samp = event_response(structure, x, ev.t, ev.dv, seg.t) + test.y0
    dense = np.interp(grid, seg.t, seg.values) + m_grid - np.interp(grid, seg.t, m_samp)
    before = y.t < a
    after = y.t > b
    t_all = np.r_[y.t[before], grid, y.t[after]]
    v_all = np.r_[y.values[before], dense, y.values[after]]
    curve = Signal(t_all, v_all, y.name, y.unit, y.kind)
    return replace(rec, signals={**rec.signals, "y": curve, "y_logged": y})
