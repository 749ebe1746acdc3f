"""The per-period quantities of a relay test's settled periods: the area windows of the area
ratio (one whole period each, level crossing to level crossing of ``y``), the integrals of
``y - y0`` and ``u - u0`` over them, and each period's amplitudes and offset of ``e``."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._numerics import ranges as _rg
from ..records import Recording, RelayTest
from ..segment import fundamental_amplitudes
from .transient import TRANSIENT_SCANS, transient_dy0, transient_terms


@dataclass(frozen=True)
class PeriodValues:
    """Per-period quantities of the settled periods (arrays, one entry a period)."""

    start: np.ndarray  # [s]
    length: np.ndarray  # [s]
    int_y: np.ndarray  # [y*s] int (y - y0) dt over the period's area window (NaN: none)
    int_u: np.ndarray  # [u*s] int (u - u0) dt
    half_p2p: np.ndarray  # [y] a of each period
    e_mid: np.ndarray  # [y] middle of the e oscillation (delta_a of each period)
    win_len: np.ndarray  # [s] length of each period's area window (NaN: none)
    win_mid: np.ndarray  # [s] middle of each period's area window (NaN: none)
    a_fund: np.ndarray  # [y] amplitude of the fundamental of y in each period
    #: [y*s] the unfinished transient's part of each window's int (y - y0) dt (0: none seen;
    #: :func:`~.transient.transient_terms`), and each window's share of its standard error
    #: (``se(c) dm``: the error of any set of windows' parts is their sum, all from one ``c``)
    y_transient: np.ndarray | None = None
    y_transient_se: np.ndarray | None = None
    #: [s] d y_transient / d y0 (:func:`~.transient.transient_dy0`; baseline_sensitivity)
    y_transient_dy0: np.ndarray | None = None


def area_windows(rec: Recording, test: RelayTest) -> list[tuple[float, float] | None]:
    """Integration windows of the area ratio, one whole period each (see
    :func:`_area_windows`)."""
    return _area_windows(rec, test)[0]


def _area_windows(
    rec: Recording, test: RelayTest
) -> tuple[list[tuple[float, float] | None], list[tuple[float, float] | None]]:
    """Integration windows of the area ratio, one whole period each.

    A window runs from one upward (for a reverse-acting loop) crossing of a fixed level ``L`` by
    ``y`` to the next, where ``L`` lies halfway between the extremum of ``y`` after a rising
    switch of ``u`` and the level at which ``u`` switches back.  There ``u`` has been constant for
    longer than the dead time, and ``y`` is the same at both ends, so the boundary terms of
    ``int y = Kp int u + ...`` (``tau [y]_A^B`` for a lag, ``int_{A-D}^A u - int_{B-D}^B u`` for
    the delay) vanish even when a digital relay switches at a different sub-sample phase in each
    cycle.  Windows rising-switch to rising-switch do not have this property: at a 10 ms scan the
    sampling jitter alone moves Example 1's Kp by 2 % over 15 periods.

    Returns one ``(start, end)`` per settled period, or None for a period whose closing
    crossing is not in the data (the test ended first); such a period is left out of the
    area ratio rather than integrated over a window of another kind.  Without any crossing
    (a waveform with no quiet stretch) every window is the switch-to-switch period.

    Also returns the slope of ``y`` at each window's two crossings [y/s] (None where the window
    is not crossing to crossing): the state of a plant of higher order than one is not fixed
    by ``y`` alone, and :func:`~.transient.transient_terms` takes the rest of it from the slope.
    """
    y = rec.y
    ups = np.asarray(test.switches_up)
    downs = np.asarray(test.switches_down)
    s = test.action
    if test.starts_on == "falling":  # falling-to-falling periods: mirrored
        ups, downs, s = downs, ups, -s
    # per rising switch: the extremum after it and the y level at the following falling switch
    nxt = np.searchsorted(downs, ups, side="right")
    has = nxt < downs.size
    i0, i1 = _rg.bounds(y.t, ups[has], downs[nxt[has]])
    r_of = ups[has][(i1 - i0) >= 4]
    i0, i1 = i0[(i1 - i0) >= 4], i1[(i1 - i0) >= 4]
    if not r_of.size:
        return [(p.start, p.end) for p in test.periods], [None] * len(test.periods)
    k_ext = _rg.range_argext(y.values, i0, i1, find_max=s < 0)  # the extremum of s * y
    L = float(np.median(0.5 * (y.values[k_ext] + y.values[i1 - 1])))
    # samples on each side of a crossing for its straight-line fit: 2 % of a period
    pu = float(np.median(np.diff(ups))) if ups.size > 1 else test.end - test.start
    dt = float(np.median(np.diff(y.t))) if y.t.size > 1 else pu
    half = max(2, int(round(0.02 * pu / dt)))
    cross: dict[float, tuple[float, float]] = {}
    for r, a0, b0, k in zip(r_of.tolist(), i0.tolist(), i1.tolist(), k_ext.tolist(), strict=True):
        z = s * (y.values[k:b0] - L)
        j = np.nonzero((z[:-1] < 0) & (z[1:] >= 0))[0]
        if j.size:
            cross[r] = _crossing(y.t[a0:b0], y.values[a0:b0], k - a0 + int(j[0]), L, half)
    if not cross:
        return [(p.start, p.end) for p in test.periods], [None] * len(test.periods)
    out: list[tuple[float, float] | None] = []
    slopes: list[tuple[float, float] | None] = []
    for p in test.periods:
        a, b = cross.get(p.start), cross.get(p.end)
        if a is None or b is None:
            out.append(None)
            slopes.append(None)
            continue
        out.append((a[0], b[0]))
        slopes.append((a[1], b[1]))
    return out, slopes


def _crossing(t: np.ndarray, v: np.ndarray, i: int, level: float, half: int) -> tuple[float, float]:
    """Time at which ``v`` crosses ``level`` between samples ``i`` and ``i + 1``, and the slope
    of ``v`` there.

    A straight line fitted to ``half`` samples on either side locates the crossing of the
    underlying smooth signal: measurement noise at the crossing would otherwise become a
    boundary error of the area ratio (``tau`` times the noise, for a lag ``tau``).  The fit's
    small curvature bias is the same at every crossing of a periodic waveform and cancels.
    """
    lo, hi = max(i - half + 1, 0), min(i + half + 1, t.size)
    if hi - lo >= 4:
        tt = t[lo:hi] - t[i]
        vv = v[lo:hi]
        # the least-squares line (np.polyfit's, without its overhead: thousands of crossings)
        tm, vm = float(tt.mean()), float(vv.mean())
        dtt = tt - tm
        sxx = float(dtt @ dtt)
        m = float(dtt @ (vv - vm)) / sxx if sxx > 0 else 0.0
        b = vm - m * tm
        if m != 0:
            tc = t[i] + (level - b) / m
            if t[lo] <= tc <= t[hi - 1]:
                return float(tc), _slope_at(dtt, vv - vm, float(tc - t[i] - tm), m)
    z1, z2 = v[i] - level, v[i + 1] - level
    h = float(t[i + 1] - t[i])
    return float(t[i] + (0 - z1) / (z2 - z1) * h), float((z2 - z1) / h) if h > 0 else 0.0


def _slope_at(dtt: np.ndarray, dv: np.ndarray, at: float, line: float) -> float:
    """The slope at ``at`` of the least-squares parabola through ``(dtt, dv)`` (centred times
    and values): the line's slope is that of the middle of its samples, off the crossing by up
    to half a sample, which moves with the phase of the sampling by ``y''`` times that (on a
    SOPDT at a 40 ms scan 20 times the changes of slope a transient leaves)."""
    q = dtt * dtt - float(np.mean(dtt * dtt))
    a = np.column_stack([dtt, q])
    g = a.T @ a
    det = float(g[0, 0] * g[1, 1] - g[0, 1] ** 2)
    if not det > 0:
        return line
    b = a.T @ dv
    b1 = (g[1, 1] * b[0] - g[0, 1] * b[1]) / det
    b2 = (g[0, 0] * b[1] - g[0, 1] * b[0]) / det
    return float(b1 + 2.0 * b2 * at)


def period_values(rec: Recording, test: RelayTest) -> PeriodValues:
    """Integrals (over :func:`area_windows`) and amplitudes of each settled period.

    All periods at once (:mod:`relayid._ranges`): the baselines come off the integrals, not
    the whole signals, so the cost is linear in the samples of the test, not of the recording.
    """
    u, y = rec.u, rec.y
    starts = np.array([p.start for p in test.periods], float)
    ends = np.array([p.end for p in test.periods], float)
    known = [p.a_fund for p in test.periods]
    if all(f is not None for f in known):  # the segmenter's, on these very periods
        fund = np.array(known, float)
    else:
        fund = fundamental_amplitudes(y, starts, ends)
    wins, slopes = _area_windows(rec, test)
    wa = np.array([w[0] if w is not None else math.nan for w in wins], float)
    wb = np.array([w[1] if w is not None else math.nan for w in wins], float)
    has = np.isfinite(wa)
    wl, wm = wb - wa, 0.5 * (wa + wb)
    iy = np.full(starts.shape, math.nan)
    iu = np.full(starts.shape, math.nan)
    if has.any():
        iy[has] = _rg.integrate_linear_many(y.t, y.values, wa[has], wb[has], test.y0)
        iu[has] = _rg.integrate_step_many(u.t, u.values, wa[has], wb[has], test.u0)
    dm = np.array([s[1] - s[0] if s is not None else math.nan for s in slopes], float)
    trans = np.zeros(starts.shape)
    tse = np.zeros(starts.shape)
    tdy0 = np.zeros(starts.shape)
    pu = float(np.median(ends - starts)) if starts.size else 0.0
    fine = y.t.size > 1 and _y_interval(rec, test) <= pu / TRANSIENT_SCANS
    if test.kind != "ideal" and has.any() and fine:
        L = wl[has]
        trans[has], tse[has] = transient_terms(iy[has], iu[has], dm[has], (L,))
        if np.any(trans[has]):
            tdy0[has] = transient_dy0(iu[has], dm[has], L)
    i0, i1 = _rg.bounds(y.t, starts, ends)
    ymax = _rg.range_reduce(np.maximum, y.values, i0, i1)
    ymin = _rg.range_reduce(np.minimum, y.values, i0, i1)
    ysp = _ysp_means(rec, test, starts, ends)
    return PeriodValues(
        start=starts,
        length=np.array([p.length for p in test.periods], float),
        int_y=iy,
        int_u=iu,
        half_p2p=0.5 * (ymax - ymin),
        e_mid=test.action * (ysp - 0.5 * (ymax + ymin)),
        win_len=wl,
        win_mid=wm,
        a_fund=np.asarray(fund, float),
        y_transient=trans,
        y_transient_se=tse,
        y_transient_dy0=tdy0,
    )


def _y_interval(rec: Recording, test: RelayTest) -> float:
    """The interval of ``y``'s information [s]: that of the stored log (its mean interval)
    where the test knows it, since ``y`` may come here resampled finer than it was stored (on
    a SOPDT stored every 20th scan, 15 samples a period, the slope term moved ``Kp`` from
    8.4e-5 to 2.2e-4 off)."""
    dt = float(np.median(np.diff(rec.y.t)))
    smp = test.sampling.signals.get("y") if test.sampling is not None else None
    if smp is not None and math.isfinite(smp.mean_interval_s):
        dt = max(dt, smp.mean_interval_s)
    return dt


def _ysp_means(rec: Recording, test: RelayTest, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Mean of the setpoint over each ``[a, b]`` (``y0`` without a setpoint)."""
    sp = rec.sp
    if sp is None or sp.t.size == 0:
        return np.full(a.shape, test.y0)
    if sp.t.size == 1:
        return np.full(a.shape, float(sp.values[0]))
    d = b - a
    mean = _rg.integrate_linear_many(sp.t, sp.values, a, b) / np.where(d > 0, d, 1.0)
    return np.where(d > 0, mean, float(sp.values[0]))
