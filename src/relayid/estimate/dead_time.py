"""The dead time seen in the response (``D_observed``), for the SOPDT fit (Eqs. 32-33) and
for checking the FOPDT structure."""

from __future__ import annotations

import math

import numpy as np

from .._numerics import ranges as _rg
from ..records import Estimate, Recording, RelayTest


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
    pa, pb = _rg.bounds(y.t, [p.start for p in test.periods], [p.end for p in test.periods])
    a = float(np.median(0.5 * _rg.range_ptp(y.values, pa, pb)))
    # only a test that starts from the steady baseline (not a later relay phase) has a first
    # response to time
    from_rest = test.baseline_span is not None and test.baseline_span[1] == test.start
    if from_rest:
        band = max(4.0 * test.noise_std, 1e-6 * a)
        t0 = test.start
        # the next switch after the step that starts the test (itself a switch where the
        # test starts at the first relay switch after a steady lead)
        nxt = [
            float(x[x > t0][0]) for x in (test.switches_up, test.switches_down) if (x > t0).any()
        ]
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
    # after a rising switch of u a positive-gain loop's y still falls: a minimum follows
    halves = [h for p in test.periods for h in p.halves()]
    ha, hb = _rg.bounds(y.t, [h[0] for h in halves], [h[1] for h in halves])
    lags = []
    for find_max in (False, True):
        sel = np.array([(test.action < 0) == h[2] for h in halves], bool) == find_max
        sel &= (hb - ha) >= 3
        at = _rg.range_argext(y.values, ha[sel], hb[sel], find_max)
        lags.append(y.t[at] - np.array([h[0] for h in halves], float)[sel])
    lag = np.concatenate(lags)
    lag = lag[np.isfinite(lag)]
    return Estimate(
        float(np.median(lag)) if lag.size else math.nan, "s", "switch-to-extremum", None
    )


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
