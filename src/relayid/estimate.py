"""The paper's estimators over the settled whole periods of a relay test.

* ``Kp`` by the area ratio (Shen, Wu & Yu 1996, Eq. 20): ``int (y - y0) dt / int (u - u0) dt``
  over whole periods, each signal integrated on its own timestamps -- ``y`` by the trapezoid rule
  (a measurement, linear between samples), ``u`` exactly as a step-hold signal (a controller
  output holds its value until the next sample).
* ``Kp_df`` by the describing-function formula (Eq. 18), for comparison.
* ``a`` (half peak-to-peak of ``y``), ``delta_a`` (bias of the oscillation of ``e``),
  ``Ku = 4h/(pi a)`` (Eq. 1), ``Pu`` and ``wu = 2 pi / Pu`` (Eq. 2, with the paper's typo
  corrected).
* ``D_observed``: the dead time seen in the response, for the SOPDT fit (Eqs. 32-33) and for
  checking the FOPDT structure (calculated against observed ``D``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .records import Estimate, Recording, RelayTest, Signal

__all__ = [
    "area_windows",
    "integrate_linear",
    "integrate_step",
    "PeriodValues",
    "period_values",
    "paper_estimates",
    "observed_dead_time",
]


def integrate_linear(t: np.ndarray, v: np.ndarray, a: float, b: float) -> float:
    """``int_a^b v dt`` of a signal linear between samples (trapezoid, interpolated ends)."""
    if b <= a:
        return 0.0
    i0, i1 = np.searchsorted(t, [a, b], side="right")
    tt = np.concatenate(([a], t[i0:i1], [b]))
    vv = np.concatenate(([np.interp(a, t, v)], v[i0:i1], [np.interp(b, t, v)]))
    return float(np.sum(0.5 * (vv[1:] + vv[:-1]) * np.diff(tt)))


def integrate_step(t: np.ndarray, v: np.ndarray, a: float, b: float) -> float:
    """``int_a^b v dt`` of a step-hold signal: ``v[k]`` holds on ``[t[k], t[k+1])``.

    Before the first sample the first value is assumed.
    """
    if b <= a:
        return 0.0
    i0 = max(int(np.searchsorted(t, a, side="right")) - 1, 0)
    i1 = int(np.searchsorted(t, b, side="left"))
    edges = np.concatenate(([a], t[i0 + 1 : i1], [b]))
    vals = v[i0 : i0 + edges.size - 1]
    return float(np.sum(vals * np.diff(edges)))


@dataclass(frozen=True)
class PeriodValues:
    """Per-period quantities of the settled periods (arrays, one entry a period)."""

    start: np.ndarray  # [s]
    length: np.ndarray  # [s]
    int_y: np.ndarray  # [y*s] int (y - y0) dt over the period's area window (NaN: none)
    int_u: np.ndarray  # [u*s] int (u - u0) dt
    half_p2p: np.ndarray  # [y] a of each period
    e_mid: np.ndarray  # [y] middle of the e oscillation (delta_a of each period)


def area_windows(rec: Recording, test: RelayTest) -> list[tuple[float, float] | None]:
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
    """
    y = rec.y
    s = test.action
    ups = np.asarray(test.switches_up)
    downs = np.asarray(test.switches_down)
    # per rising switch: the extremum after it and the y level at the following falling switch
    cyc = []
    for r in ups:
        nxt = downs[downs > r]
        if not nxt.size:
            continue
        f = float(nxt[0])
        seg = y.window(r, f)
        if seg.t.size < 4:
            continue
        k = int(np.argmin(s * seg.values))
        cyc.append((float(r), f, seg, k))
    if not cyc:
        return [(p.start, p.end) for p in test.periods]
    L = float(np.median([0.5 * (seg.values[k] + seg.values[-1]) for _, _, seg, k in cyc]))
    cross: dict[float, float] = {}
    for r, _f, seg, k in cyc:
        z = s * (seg.values[k:] - L)
        j = np.nonzero((z[:-1] < 0) & (z[1:] >= 0))[0]
        if j.size:
            i = k + int(j[0])
            t1, t2, z1, z2 = seg.t[i], seg.t[i + 1], z[j[0]], z[j[0] + 1]
            cross[r] = float(t1 + (0 - z1) / (z2 - z1) * (t2 - t1))
    if not cross:
        return [(p.start, p.end) for p in test.periods]
    out: list[tuple[float, float] | None] = []
    for p in test.periods:
        a, b = cross.get(p.start), cross.get(p.end)
        out.append((a, b) if a is not None and b is not None else None)
    return out


def period_values(rec: Recording, test: RelayTest) -> PeriodValues:
    """Integrals (over :func:`area_windows`) and amplitudes of each settled period."""
    u, y = rec.u, rec.y
    rows = []
    for p, w in zip(test.periods, area_windows(rec, test), strict=True):
        if w is None:
            iy = iu = math.nan
        else:
            iy = integrate_linear(y.t, y.values - test.y0, w[0], w[1])
            iu = integrate_step(u.t, u.values - test.u0, w[0], w[1])
        seg = y.window(p.start, p.end).values
        ymax, ymin = float(np.max(seg)), float(np.min(seg))
        ysp = _ysp_mean(rec, test, p.start, p.end)
        rows.append(
            (
                p.start,
                p.length,
                iy,
                iu,
                0.5 * (ymax - ymin),
                test.action * (ysp - 0.5 * (ymax + ymin)),
            )
        )
    arr = np.array(rows, dtype=float).reshape(-1, 6)
    return PeriodValues(*(arr[:, i].copy() for i in range(6)))


def _ysp_mean(rec: Recording, test: RelayTest, a: float, b: float) -> float:
    sp = rec.sp
    if sp is None or sp.t.size == 0:
        return test.y0
    if sp.t.size == 1 or b <= a:
        return float(sp.values[0])
    return integrate_linear(sp.t, sp.values, a, b) / (b - a)


def _units(rec: Recording) -> tuple[str, str]:
    return rec.u.unit or "u", rec.y.unit or "y"


def paper_estimates(
    rec: Recording, test: RelayTest, pv: PeriodValues | None = None
) -> dict[str, Estimate]:
    """``Kp`` (Eq. 20), ``Kp_df`` (Eq. 18), ``a``, ``delta_a``, ``Ku`` (Eq. 1), ``Pu``, ``wu``.

    Returns
    -------
    dict of Estimate
        Keys ``Kp, Kp_df, Ku, wu, Pu, a, delta_a``.  ``Kp_df`` is NaN when Eq. 18 is undefined
        (``|delta_i - delta_a| > a``, or no bias at all).
    """
    pv = pv or period_values(rec, test)
    uu, yu = _units(rec)
    n = int(pv.length.size)
    has = np.isfinite(pv.int_u)
    su, sy = float(np.sum(pv.int_u[has])), float(np.sum(pv.int_y[has]))
    kp = sy / su if su != 0 else math.nan
    a = float(np.mean(pv.half_p2p))
    da = float(np.mean(pv.e_mid))
    pu = float(np.mean(pv.length))
    arg = (test.delta_i - da) / a if a > 0 else math.nan
    denom = (2 * test.h / math.pi) * math.asin(arg) if abs(arg) <= 1 else math.nan
    kp_df = test.action * da / denom if denom not in (0.0,) and math.isfinite(denom) else math.nan
    ku = 4 * test.h / (math.pi * a) if a > 0 else math.nan
    return {
        "Kp": Estimate(kp, f"{yu}/{uu}", "area-ratio (Eq. 20)", int(np.count_nonzero(has))),
        "Kp_df": Estimate(kp_df, f"{yu}/{uu}", "describing function (Eq. 18)", n),
        "Ku": Estimate(ku, f"{uu}/{yu}", "describing function 4h/(pi a) (Eq. 1)", n),
        "wu": Estimate(2 * math.pi / pu, "rad/s", "2 pi / Pu (Eq. 2)", n),
        "Pu": Estimate(pu, "s", "mean period, rising switch to rising switch", n),
        "a": Estimate(a, yu, "mean half peak-to-peak of y", n),
        "delta_a": Estimate(da, yu, "mean offset of the e oscillation", n),
    }


def observed_dead_time(rec: Recording, test: RelayTest) -> Estimate:
    """The dead time seen in the response [s].

    Preferred (method ``"first-response"``): when the test starts from a steady baseline, the
    time from the first relay step until ``y`` leaves its baseline band, ``|y - y0| > max(4
    sigma, 1e-6 a)`` with ``sigma`` the baseline noise, the crossing interpolated between
    samples.  A lag plant starts to move exactly one dead time after the step, so this is the
    dead time up to the noise band.  Without a steady start (method ``"switch-to-extremum"``):
    the median time from a switch to the next extremum of ``y`` -- an upper bound, since lags add
    to it.
    """
    y = rec.y
    a = float(np.median([0.5 * (np.ptp(y.window(p.start, p.end).values)) for p in test.periods]))
    if test.baseline_span is not None:
        band = max(4.0 * test.noise_std, 1e-6 * a)
        t0 = test.start
        nxt = [float(x[0]) for x in (test.switches_up, test.switches_down) if x.size]
        stop = min(nxt) if nxt else test.end
        seg = y.window(t0, stop)
        sgn = 1.0 if np.mean(seg.values[-3:]) >= test.y0 else -1.0
        dev = sgn * (seg.values - test.y0)
        out = np.nonzero(dev > band)[0]
        if out.size:
            k = int(out[0])
            if k > 0:
                t1, t2, d1, d2 = seg.t[k - 1], seg.t[k], dev[k - 1], dev[k]
                tc = t1 + (band - d1) / (d2 - d1) * (t2 - t1) if d2 > d1 else t2
            else:
                tc = seg.t[0]
            if test.noise_std > 0:
                tc = min(tc, _extrapolated_onset(seg.t, dev, band, k))
            return Estimate(float(tc - t0), "s", "first-response", None)
    # fall back: switch to the next extremum of y
    lags = []
    for p in test.periods:
        # after a rising switch of u a positive-gain loop's y still falls: a minimum follows
        lags.append(_to_extremum(y, p.start, p.switch_down, find_max=test.action < 0))
        lags.append(_to_extremum(y, p.switch_down, p.end, find_max=test.action > 0))
    lags = [v for v in lags if math.isfinite(v)]
    return Estimate(float(np.median(lags)) if lags else math.nan, "s", "switch-to-extremum", None)


def _extrapolated_onset(t: np.ndarray, dev: np.ndarray, band: float, k: int) -> float:
    """Back-extrapolate the start of a noisy first response.

    Above the noise band the response of a lag plant starts like ``c (t - D)^p`` (``p = 1`` for
    one lag, 2 for two); regress ``dev^(1/p)`` on ``t`` over the first part of the response (up
    to 3 bands or 10 % of the excursion) and keep the ``p`` that fits better.
    """
    top = max(3.0 * band, 0.1 * float(np.max(dev)))
    end = np.nonzero(dev[k:] > top)[0]
    j = k + (int(end[0]) if end.size else dev.size - k)
    tt, dd = t[k:j], dev[k:j]
    best = (math.inf, math.inf)
    if tt.size < 4:
        return math.inf
    for p in (1.0, 2.0):
        z = np.sign(dd) * np.abs(dd) ** (1.0 / p)
        m, b = np.polyfit(tt, z, 1)
        if m <= 0:
            continue
        res = float(np.sum((z - (m * tt + b)) ** 2) / np.sum((z - z.mean()) ** 2))
        if res < best[0]:
            best = (res, -b / m)
    return best[1]


def _to_extremum(y: Signal, a: float, b: float, find_max: bool) -> float:
    """Time from a switch at ``a`` to the maximum (or minimum) of ``y`` before ``b`` [s]."""
    seg = y.window(a, b)
    if seg.t.size < 3:
        return math.nan
    k = int(np.argmax(seg.values) if find_max else np.argmin(seg.values))
    return float(seg.t[k] - a)
