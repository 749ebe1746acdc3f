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

import bisect
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._numerics import ranges as _rg
from ._numerics.integrate import integrate_linear as integrate_linear
from ._numerics.integrate import integrate_step as integrate_step
from ._numerics.stats import log_interval as log_interval
from ._numerics.stats import t975 as t975
from .records import Estimate, Recording, RelayTest, TestWindow
from .segment import fundamental_amplitudes, post_test_y0

__all__ = [
    "area_windows",
    "integrate_linear",
    "kp_arrays",
    "integrate_step",
    "PeriodValues",
    "period_values",
    "paper_estimates",
    "observed_dead_time",
    "Estimates",
    "estimate",
]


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
        return [(p.start, p.end) for p in test.periods]
    k_ext = _rg.range_argext(y.values, i0, i1, find_max=s < 0)  # the extremum of s * y
    L = float(np.median(0.5 * (y.values[k_ext] + y.values[i1 - 1])))
    # samples on each side of a crossing for its straight-line fit: 2 % of a period
    pu = float(np.median(np.diff(ups))) if ups.size > 1 else test.end - test.start
    dt = float(np.median(np.diff(y.t))) if y.t.size > 1 else pu
    half = max(2, int(round(0.02 * pu / dt)))
    cross: dict[float, float] = {}
    for r, a0, b0, k in zip(r_of.tolist(), i0.tolist(), i1.tolist(), k_ext.tolist(), strict=True):
        z = s * (y.values[k:b0] - L)
        j = np.nonzero((z[:-1] < 0) & (z[1:] >= 0))[0]
        if j.size:
            cross[r] = _crossing(y.t[a0:b0], y.values[a0:b0], k - a0 + int(j[0]), L, half)
    if not cross:
        return [(p.start, p.end) for p in test.periods]
    out: list[tuple[float, float] | None] = []
    for p in test.periods:
        a, b = cross.get(p.start), cross.get(p.end)
        out.append((a, b) if a is not None and b is not None else None)
    return out


def _crossing(t: np.ndarray, v: np.ndarray, i: int, level: float, half: int) -> float:
    """Time at which ``v`` crosses ``level`` between samples ``i`` and ``i + 1``.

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
                return float(tc)
    z1, z2 = v[i] - level, v[i + 1] - level
    return float(t[i] + (0 - z1) / (z2 - z1) * (t[i + 1] - t[i]))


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
    wins = area_windows(rec, test)
    wa = np.array([w[0] if w is not None else math.nan for w in wins], float)
    wb = np.array([w[1] if w is not None else math.nan for w in wins], float)
    has = np.isfinite(wa)
    wl, wm = wb - wa, 0.5 * (wa + wb)
    iy = np.full(starts.shape, math.nan)
    iu = np.full(starts.shape, math.nan)
    if has.any():
        iy[has] = _rg.integrate_linear_many(y.t, y.values, wa[has], wb[has], test.y0)
        iu[has] = _rg.integrate_step_many(u.t, u.values, wa[has], wb[has], test.u0)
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
    )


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


def _units(rec: Recording) -> tuple[str, str]:
    return rec.u.unit or "u", rec.y.unit or "y"


@dataclass(frozen=True)
class KpReference:
    """The operating point the area ratio is taken against, with its standard errors.

    ``source`` is ``"baseline"`` (the steady data before the test, or the user's ``u0/y0``) or
    ``"previous-phase"`` (the settled oscillation of the phase before, with the same relay
    levels: the paper's two-step procedure measures the input bias against the symmetric
    output-biased oscillation, which holds the nonlinear process at its operating point).
    """

    u: float
    y: float
    sigma_u: float
    sigma_y: float
    source: str
    noise_rate: float = 0.0  # [y^2 s] variance of the time integral of the noise of y, per s
    dof: float = math.inf  # degrees of freedom of sigma_u, sigma_y (inf: exact)
    rate_dof: float = math.inf  # of noise_rate


def baseline_reference(rec: Recording, test: RelayTest, blocks: int = 10) -> KpReference:
    """``(u0, y0)`` of ``test`` with their standard errors, and the noise rate of ``y``.

    The standard errors come from batch means of the baseline segment (cut into ``blocks``
    pieces), which keeps them honest when the baseline noise is correlated (a PI loop in
    normal operation); the same batch means give the long-run variance of the noise, i.e. the
    variance of ``int noise dt`` per second (``sigma^2 dt`` for white noise).  Without a
    baseline segment the standard errors are 0 and the noise rate is ``sigma^2 dt`` from the
    residual noise of the test (white noise assumed).  A user's ``u0/y0`` are taken as exact.
    """
    su = sy = 0.0
    rate = math.nan
    dof = rate_dof = math.inf
    if test.baseline_span is not None:
        a, b = test.baseline_span
        b = float(np.nextafter(b, -np.inf))  # b is the first relay step
        for sig, attr in ((rec.y, "y"), (rec.u, "u")):
            w = sig.window(a, b)
            seg = w.values
            if seg.size >= 2 * blocks:
                parts = np.array_split(np.arange(seg.size), blocks)
                m = np.array([seg[p].mean() for p in parts])
                se = float(np.std(m, ddof=1) / math.sqrt(blocks))
                if attr == "y":
                    dur = float(w.t[-1] - w.t[0]) / blocks
                    rate = float(np.var(m, ddof=1)) * dur
                    dof = rate_dof = blocks - 1.0
            elif seg.size >= 2:
                se = float(np.std(seg, ddof=1) / math.sqrt(seg.size))
                if attr == "y":
                    dof = seg.size - 1.0
            else:
                se = 0.0
            if attr == "y":
                sy = se
            else:
                su = se
        if test.baseline_source.startswith("post-test"):
            # the steady state after the test may still carry the end of a decay: the mean of
            # its last tenth (y0) against that of the whole stretch read is a systematic error
            tail = rec.y.window(a, test.baseline_span[1]).values
            if tail.size >= 3:
                sy = math.hypot(sy, float(np.mean(tail)) - post_test_y0(tail))
        if "user" in test.baseline_source:
            su, sy = 0.0, 0.0
    if not math.isfinite(rate):
        ys = rec.y_logged.window(test.start, test.end)
        sigma, _src = test_noise_std(rec, test, test.start, test.end)
        dt = float(ys.t[-1] - ys.t[0]) / (ys.t.size - 1) if ys.t.size > 1 else 0.0
        rate = sigma * sigma * dt
        rate_dof = math.inf  # from thousands of samples of the test
    return KpReference(test.u0, test.y0, su, sy, "baseline", rate, dof, rate_dof)


def test_noise_std(rec: Recording, test: RelayTest, a: float, b: float) -> tuple[float, str]:
    """The measurement noise of ``y`` from the test itself over ``[a, b]`` [y], and how.

    A smooth oscillation sampled fast has second differences far below the noise:
    ``1.4826 MAD(d2 y) / sqrt(6)``.  A coarse log (fewer than 100 samples a period) has
    second differences of the waveform itself; higher differences of a smooth waveform shrink
    with their order while those of white noise grow as ``sqrt(C(2k, k))``, so the smallest of
    the estimates of orders 2 to 4 is taken -- the sampling's steps are not noise.  A
    compressed or exception-reported ``y`` holds no noise within its deviation: its noise is
    the baseline's (0 when the archive did not keep it).
    """
    from math import comb

    seg = rec.y_logged.window(a, b)
    v = seg.values
    samp = test.sampling.signals.get("y") if test.sampling is not None else None
    if samp is not None and samp.kind not in ("regular",):
        return test.noise_std, f"{test.noise_source} (y is {samp.kind}: no noise in the test)"
    pu = float(np.median([p.length for p in test.periods])) if test.periods else math.inf
    dt = float(np.median(np.diff(seg.t))) if seg.t.size > 1 else 0.0
    orders = (2, 3, 4) if dt > pu / 100 else (2,)
    best = math.inf
    for k in orders:
        dk = np.diff(v, k)
        if dk.size:
            est = float(1.4826 * np.median(np.abs(dk - np.median(dk))) / math.sqrt(comb(2 * k, k)))
            best = min(best, est)
    return (best if math.isfinite(best) else 0.0), "residual"


def phase_reference(
    pv: PeriodValues, test: RelayTest, noise_rate: float, rate_dof: float = math.inf
) -> KpReference:
    """The mean ``u`` and ``y`` of a settled phase, for the phase after it (two-step test)."""
    has = np.isfinite(pv.win_len)
    L = pv.win_len[has]
    mu = test.u0 + pv.int_u[has] / L
    my = test.y0 + pv.int_y[has] / L
    n = int(has.sum())

    def se(x: np.ndarray) -> float:
        return float(np.std(x, ddof=1) / math.sqrt(n)) if n > 1 else 0.0

    return KpReference(
        float(np.sum(mu * L) / L.sum()),
        float(np.sum(my * L) / L.sum()),
        se(mu),
        se(my),
        "previous-phase",
        noise_rate,
        max(n - 1.0, 1.0),
        rate_dof,
    )


def kp_interval(
    int_y: np.ndarray,
    int_u: np.ndarray,
    length: np.ndarray,
    ref: KpReference,
    runs: int = 1,
) -> tuple[float, float | None, tuple[float, float] | None]:
    """Area-ratio ``Kp = sum(int_y)/sum(int_u)`` over ``n`` periods, its standard error and
    95 % interval.

    ``Kp`` is a ratio of sums, but its two sums are not alike: ``u`` is the relay's own
    command, known exactly, so the denominator has no error and all of the uncertainty sits in
    the numerator.  For a linear plant ``int y = Kp int u + B(end) - B(start) + int noise``
    over any window, ``B`` being the boundary terms (the state at the window's ends and the
    jitter of the level crossing that places them).  The window of one period ends where the
    next begins, so the interior ``B`` cancel in the sum and only those at the two ends of the
    whole stretch remain -- which is why the naive period-to-period spread (and a delta-method,
    Fieller or jackknife interval built on it) overstates the error of a long test, and
    intervals from it cover 100 % at 10 periods in our Monte Carlo benchmark.  Instead the
    error of the numerator is decomposed:

    * noise: ``noise_rate * sum(L)``, with the long-run noise rate from the baseline;
    * ends: ``2 V_B``.  The residuals ``r_i = int_y_i - Kp int_u_i`` are ``B_i - B_(i-1) +
      noise``: with end terms independent from one window boundary to the next (the Monte
      Carlo benchmark measures their lag-1 correlation in ``r`` at -0.49 to -0.51, as that
      implies) ``E sum r_i^2 = (n - 1) noise_rate mean(L) + 2 (n - 1/n) V_B``, since fitting
      ``Kp`` removes the mean of ``r``; ``V_B`` follows (at least 0).  A period rejected as
      disturbed splits the windows into ``runs`` contiguous stretches, each with two ends of
      its own: ``2 runs V_B`` (and ``n - runs/n`` above);
    * reference point: ``sum(L)^2 (sigma_y^2 + Kp^2 sigma_u^2)``, common to all periods.

    The interval is ``Kp +- t(nu) se``, ``nu`` the Welch-Satterthwaite degrees of freedom of
    the three parts (:meth:`KpErrorParts.dof`): ``n - 1`` for the end terms, whose spread is
    estimated from ``n`` residuals (for independent Gaussian end terms the exact quantile of
    that pivot is 2-5 % below t's at n = 3-10, so the interval is slightly conservative
    there), and those of the baseline's batch means for the noise and the reference.
    ``n = 1`` gives no interval.
    """
    kp, parts = kp_error_parts(int_y, int_u, length, ref, runs)
    if parts is None:
        return kp, None, None
    se = parts.se(kp)
    hw = t975(parts.dof(kp)) * se
    return kp, se, (kp - hw, kp + hw)


@dataclass(frozen=True)
class KpErrorParts:
    """The variance of the area ratio's numerator, by source (see :func:`kp_interval`)."""

    sum_u: float  # [u*s] sum of int (u - u0) dt
    total_length: float  # [s] sum of the window lengths
    noise_rate: float  # [y^2 s] per s of window
    v_b: float  # [(y*s)^2] variance of one end term
    runs: int  # contiguous stretches of windows (each has two uncancelled ends)
    n: int  # periods
    ref: KpReference  # the reference point (its standard errors and degrees of freedom)

    def parts(self, kp: float) -> tuple[float, float, float]:
        """Variances of the numerator from the noise, the end terms and the reference."""
        ref = self.ref.sigma_y**2 + kp * kp * self.ref.sigma_u**2
        return (
            self.noise_rate * self.total_length,
            2.0 * self.runs * self.v_b,
            self.total_length**2 * ref,
        )

    def se(self, kp: float) -> float:
        return math.sqrt(sum(self.parts(kp))) / abs(self.sum_u)

    def dof(self, kp: float) -> float:
        """Welch-Satterthwaite degrees of freedom of the variance.

        The end terms' part is estimated from ``n`` residuals (``n - 1`` degrees of freedom);
        the noise rate and the reference's standard errors from the baseline's batch means
        (``blocks - 1``; one estimate, so one part when both come from the baseline) or are
        exact.  Student's t on ``n - 1`` alone would treat the known parts as estimated from
        the ``n`` periods and over-cover when they dominate (99 % at n = 5 on synthetic tests
        whose noise and reference error are exact).
        """
        noise, ends, ref = self.parts(kp)
        if self.ref.source == "baseline":
            comps = [(noise + ref, self.ref.dof), (ends, self.n - 1.0)]
        else:
            comps = [(noise, self.ref.rate_dof), (ref, self.ref.dof), (ends, self.n - 1.0)]
        total = sum(v for v, _ in comps)
        den = sum(v * v / d for v, d in comps if v > 0 and math.isfinite(d))
        if den <= 0:
            return 1e6
        return max(min(total * total / den, 1e6), 1.0)


def kp_error_parts(
    int_y: np.ndarray, int_u: np.ndarray, length: np.ndarray, ref: KpReference, runs: int = 1
) -> tuple[float, KpErrorParts | None]:
    """``Kp`` and the parts of its error (None for fewer than two periods)."""
    n = int(int_y.size)
    su, sy = float(np.sum(int_u)), float(np.sum(int_y))
    if n == 0 or su == 0:
        return math.nan, None
    kp = sy / su
    if n < 2:
        return kp, None
    r = int_y - kp * int_u
    Lbar = float(np.mean(length))
    rate = ref.noise_rate if math.isfinite(ref.noise_rate) else 0.0
    # E sum r^2 = (n - 1) rate mean(L) + 2 (n - runs/n) V_B: each of the ``runs`` contiguous
    # stretches telescopes to its own two end terms, and fitting Kp removes the mean of r
    runs = max(1, min(runs, n))
    v_b = max(0.0, (float(np.sum(r * r)) - (n - 1) * rate * Lbar) / (2.0 * (n - runs / n)))
    return kp, KpErrorParts(su, float(np.sum(length)), rate, v_b, runs, n, ref)


def kp_residual_se(
    int_y: np.ndarray, int_u: np.ndarray, length: np.ndarray, ref: KpReference, runs: int = 1
) -> tuple[float, float] | None:
    """The standard error of the area-ratio ``Kp`` from its period residuals alone, with
    every error that does not telescope counted, and its degrees of freedom (None for fewer
    than three periods).

    :func:`kp_interval` takes the part of the residuals ``r_i = int_y_i - Kp int_u_i`` that
    does not cancel from one window to the next to be the noise of ``y`` (its rate from the
    baseline) and puts all the rest into end terms, which telescope.  Reconstructed switch
    instants add an error of their own to each period's input area (``2 h`` times each
    instant's error) that does not telescope either: there ``r`` is an MA(1) series
    ``B_i - B_(i-1) + w_i``, whose lag-1 covariance ``-V_B`` separates the two:
    ``E sum r_i^2 = (n - 1) V_w + 2 (n - runs/n) V_B`` and ``E sum r_i r_(i+1) = -(pairs) V_B``
    (pairs of adjacent windows).  The numerator's variance is then ``n V_w + 2 runs V_B`` plus
    the reference point's, ``V_w`` at least the noise's.  A check on the instants' part of
    the interval (the joint fit's covariance, or the corners): the residuals see the
    instants' independent errors, whatever that part assumed of them, but not a shift
    common to all switches of a direction, which every period's input area carries alike
    (on the FOPDT logged every 10th scan at N/S 5 %, where the covariance gave 0.6 of the
    errors' spread, that common shift was the missing part, and this check stayed below
    it).  Degrees of freedom ``n - 2``: two variances from ``n`` residuals.
    """
    n = int(int_y.size)
    su = float(np.sum(int_u))
    if n < 3 or su == 0:
        return None
    kp = float(np.sum(int_y)) / su
    r = int_y - kp * int_u
    runs = max(1, min(runs, n))
    pairs = n - runs
    s0 = float(np.sum(r * r))
    s1 = float(np.sum(r[1:] * r[:-1]))  # (across a gap too: a broken run adds no bias worth it)
    v_b = max(0.0, -s1 / pairs) if pairs > 0 else 0.0
    rate = ref.noise_rate if math.isfinite(ref.noise_rate) else 0.0
    lbar = float(np.mean(length))
    v_w = max(rate * lbar, (s0 - 2.0 * (n - runs / n) * v_b) / (n - 1))
    ref_v = float(np.sum(length)) ** 2 * (ref.sigma_y**2 + kp * kp * ref.sigma_u**2)
    var = n * v_w + 2.0 * runs * v_b + ref_v
    return math.sqrt(var) / abs(su), max(n - 2.0, 1.0)


def window_runs(pv: PeriodValues, mask: np.ndarray) -> int:
    """How many contiguous stretches the area windows selected by ``mask`` form."""
    start = (pv.win_mid - 0.5 * pv.win_len)[mask]
    end = (pv.win_mid + 0.5 * pv.win_len)[mask]
    if start.size < 2:
        return int(start.size)
    tol = 1e-6 * float(np.median(pv.win_len[mask]))
    return 1 + int(np.count_nonzero(np.abs(start[1:] - end[:-1]) > tol))


def _mean_interval(x: np.ndarray) -> tuple[float, float | None, tuple[float, float] | None]:
    n = int(x.size)
    m = float(np.mean(x)) if n else math.nan
    if n < 2:
        return m, None, None
    se = float(np.std(x, ddof=1) / math.sqrt(n))
    hw = t975(n - 1) * se
    return m, se, (m - hw, m + hw)


def _positive_interval(x: np.ndarray) -> tuple[float, float | None, tuple[float, float] | None]:
    """:func:`_mean_interval` of a positive quantity: the interval in log space
    (:func:`log_interval`, Student's t on ``n - 1``)."""
    m, se, _ci = _mean_interval(x)
    if se is None:
        return m, None, None
    return m, se, log_interval(m, se, t975(x.size - 1))


def kp_arrays(
    pv: PeriodValues, test: RelayTest, ref: KpReference
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The periods with an area window (a mask over ``pv``) and, for those, the areas of ``y``
    and ``u`` against the reference point [y*s], [u*s] and the window lengths [s]."""
    has = np.isfinite(pv.win_len)
    L = pv.win_len[has]
    iy = pv.int_y[has] - (ref.y - test.y0) * L
    iu = pv.int_u[has] - (ref.u - test.u0) * L
    return has, iy, iu, L


def paper_estimates(
    rec: Recording,
    test: RelayTest,
    pv: PeriodValues | None = None,
    reference: KpReference | None = None,
) -> dict[str, Estimate]:
    """``Kp`` (Eq. 20), ``Kp_df`` (Eq. 18), ``a``, ``delta_a``, ``Ku`` (Eq. 1), ``Pu``, ``wu``,
    and ``Ku_fundamental``, each with ``stderr`` and ``ci95`` from the period-to-period spread.

    Intervals use Student's t on ``n - 1`` degrees of freedom (``n`` settled periods): the mean
    half peak-to-peak ``a`` and the mean period ``Pu`` get the t interval of a mean in log
    space (:func:`log_interval`: positive quantities, never reaching 0), mapped through
    ``Ku = 4h/(pi a)`` and ``wu = 2 pi/Pu`` (monotone maps, so the interval keeps its
    coverage); ``Kp``, a ratio of sums with an exact denominator, gets the interval of
    :func:`kp_interval`.  Under an ideal
    relay there is no net input area and ``Kp`` is undefined (NaN): the paper's input bias is
    what makes it observable.

    ``Ku_fundamental`` replaces the peak-based ``a`` by the amplitude of the fundamental of
    ``y``: measurement noise biases peaks upwards but averages out of a Fourier integral.
    """
    pv = pv or period_values(rec, test)
    ref = reference or baseline_reference(rec, test)
    uu, yu = _units(rec)
    n = int(pv.length.size)
    # amplitudes and the period are positive: their intervals (and those of Ku and wu, their
    # inverses) in log space, never reaching 0
    a, a_se, a_ci = _positive_interval(pv.half_p2p)
    a1, a1_se, a1_ci = _positive_interval(pv.a_fund)
    da, da_se, da_ci = _mean_interval(pv.e_mid)
    pu, pu_se, pu_ci = _positive_interval(pv.length)
    k = 4 * test.h / math.pi
    ku, ku_se, ku_ci = _inverse(k, a, a_se, a_ci)
    kf, kf_se, kf_ci = _inverse(k, a1, a1_se, a1_ci)
    wu, wu_se, wu_ci = _inverse(2 * math.pi, pu, pu_se, pu_ci)
    return {
        "Kp": _area_ratio_kp(pv, test, ref, f"{yu}/{uu}"),
        "Kp_df": Estimate(_kp_df(test, a, da), f"{yu}/{uu}", "describing function (Eq. 18)", n),
        "Ku": Estimate(
            ku,
            f"{uu}/{yu}",
            "describing function 4h/(pi a) (Eq. 1), a = mean half peak-to-peak of y",
            n,
            ku_ci,
            ku_se,
        ),
        "Ku_fundamental": Estimate(
            kf,
            f"{uu}/{yu}",
            "4h/(pi a1), a1 = amplitude of the fundamental of y (robust to noise)",
            n,
            kf_ci,
            kf_se,
        ),
        "wu": Estimate(wu, "rad/s", "2 pi / Pu (Eq. 2)", n, wu_ci, wu_se),
        "Pu": Estimate(
            pu,
            "s",
            f"mean period, {test.starts_on} switch to {test.starts_on} switch",
            n,
            pu_ci,
            pu_se,
        ),
        "a": Estimate(a, yu, "mean half peak-to-peak of y", n, a_ci, a_se),
        "delta_a": Estimate(da, yu, "mean offset of the e oscillation", n, da_ci, da_se),
    }


def _area_ratio_kp(pv: PeriodValues, test: RelayTest, ref: KpReference, unit: str) -> Estimate:
    """``Kp`` by the area ratio (Eq. 20) with the interval of :func:`kp_interval`; NaN under an
    ideal relay."""
    has, iy, iu, L = kp_arrays(pv, test, ref)
    kp, kp_se, kp_ci = kp_interval(iy, iu, L, ref, window_runs(pv, has))
    kp_method = "area-ratio (Eq. 20)" + (
        " against the previous phase's operating point" if ref.source == "previous-phase" else ""
    )
    if test.kind == "ideal":
        kp, kp_se, kp_ci = math.nan, None, None
        kp_method = "undefined under an ideal relay (no net input area; Eq. 20 needs a bias)"
    elif not test.has_baseline:
        kp, kp_se, kp_ci = math.nan, None, None
        kp_method = (
            "not computed: no baseline (Eq. 20 takes y against the plant's rest point y0; "
            "see the kp-needs-baseline warning)"
        )
    return Estimate(kp, unit, kp_method, int(np.count_nonzero(has)), kp_ci, kp_se)


def kp_defined(test: RelayTest) -> bool:
    """Whether the area ratio ``Kp`` (Eq. 20) can be taken: a net input area (a biased
    relay) against a baseline (the plant's rest point ``(u0, y0)``)."""
    return test.kind != "ideal" and test.has_baseline


def _kp_df(test: RelayTest, a: float, da: float) -> float:
    """``Kp`` by the describing function (Eq. 18) from the mean amplitude ``a`` and offset
    ``da`` of the oscillation (NaN where the arcsine is undefined, and without a baseline:
    ``da`` is then not the offset from the rest point)."""
    if not test.has_baseline:
        return math.nan
    arg = (test.delta_i - da) / a if a > 0 else math.nan
    # the mean of u - u0 (Eq. 17), with the output bias delta_o of a relay whose levels are
    # not centred on u0 (an off/on heater: delta_o = h); Eq. 18 is the case delta_o = 0
    u_mean = test.delta_o - (2 * test.h / math.pi) * math.asin(arg) if abs(arg) <= 1 else math.nan
    return -test.action * da / u_mean if u_mean != 0.0 and math.isfinite(u_mean) else math.nan


def _inverse(
    c: float, x: float, xs: float | None, xci: tuple[float, float] | None
) -> tuple[float, float | None, tuple[float, float] | None]:
    """Estimate parts of c/x from those of x."""
    v = c / x if x > 0 else math.nan
    se = v * xs / x if xs is not None and x > 0 else None
    ci = (c / xci[1], c / xci[0]) if xci is not None and xci[0] > 0 else None
    return v, se, ci


def per_period(pv: PeriodValues, test: RelayTest, ref: KpReference) -> list[dict[str, Any]]:
    """One row per settled period: ``index, start_s, end_s, Pu, wu, a, Ku, Kp``."""
    has = np.isfinite(pv.win_len)
    rows = []
    for i, p in enumerate(test.periods):
        kp = math.nan
        if has[i] and kp_defined(test):
            L = pv.win_len[i]
            iu = pv.int_u[i] - (ref.u - test.u0) * L
            iy = pv.int_y[i] - (ref.y - test.y0) * L
            kp = iy / iu if iu != 0 else math.nan
        a = pv.half_p2p[i]
        rows.append(
            {
                "index": p.index,
                "start_s": p.start,
                "end_s": p.end,
                "Pu": p.length,
                "wu": 2 * math.pi / p.length,
                "a": a,
                "Ku": 4 * test.h / (math.pi * a) if a > 0 else math.nan,
                "Kp": kp,
            }
        )
    return rows


class _Running:
    """Mean and Student-t interval of a growing sample, one value at a time (Welford):
    :func:`_mean_interval` of every prefix in linear time."""

    def __init__(self) -> None:
        self.n = 0
        self.mean = 0.0
        self.m2 = 0.0

    def add(self, x: float, positive: bool = False) -> tuple[float, tuple[float, float] | None]:
        """The mean and interval so far (``positive``: in log space, :func:`log_interval`)."""
        self.n += 1
        d = x - self.mean
        self.mean += d / self.n
        self.m2 += d * (x - self.mean)
        if self.n < 2:
            return self.mean, None
        se = math.sqrt(max(self.m2, 0.0) / (self.n - 1)) / math.sqrt(self.n)
        if positive:
            return self.mean, log_interval(self.mean, se, t975(self.n - 1))
        hw = t975(self.n - 1) * se
        return self.mean, (self.mean - hw, self.mean + hw)


def _over(k: float, a: float) -> float:
    """``k / a``, NaN where ``a`` is not positive (a first period whose ``y`` did not move at
    the log's resolution has an amplitude of 0: no Ku from it, not a ZeroDivisionError)."""
    return k / a if a > 0 else math.nan


def convergence(pv: PeriodValues, test: RelayTest, ref: KpReference) -> list[dict[str, Any]]:
    """The estimates over the first ``n = 1 .. N`` settled periods (the paper's Figure 4).

    Every row is what :func:`paper_estimates` gives on the first ``n`` periods, updated from
    the row before (running sums; the residual sum of the area ratio about a fixed pivot gain,
    so no cancellation): linear in the periods, where recomputing each prefix was quadratic
    (5 s of a 3,333-period test)."""
    rows: list[dict[str, Any]] = []
    has_all = np.isfinite(pv.win_len)
    Lw = np.where(has_all, pv.win_len, 0.0)
    iy_all = np.where(has_all, pv.int_y - (ref.y - test.y0) * Lw, 0.0)
    iu_all = np.where(has_all, pv.int_u - (ref.u - test.u0) * Lw, 0.0)
    su_all = float(np.sum(iu_all))
    k0 = float(np.sum(iy_all)) / su_all if su_all != 0 else 0.0  # the pivot
    starts = pv.win_mid - 0.5 * pv.win_len
    ends = pv.win_mid + 0.5 * pv.win_len
    rate = ref.noise_rate if math.isfinite(ref.noise_rate) else 0.0
    c = 0  # windows so far
    su = sy = sl = sdd = sdu = suu = 0.0
    lens: list[float] = []  # sorted window lengths (their median sets window_runs' tolerance)
    gaps: list[float] = []  # sorted gaps between consecutive windows
    last_end = math.nan
    a_run, a1_run, pu_run = _Running(), _Running(), _Running()
    k = 4 * test.h / math.pi
    for n in range(1, pv.length.size + 1):
        i = n - 1
        if has_all[i]:
            if c:
                bisect.insort(gaps, abs(float(starts[i]) - last_end))
            last_end = float(ends[i])
            bisect.insort(lens, float(pv.win_len[i]))
            c += 1
            x_u, x_y, x_l = float(iu_all[i]), float(iy_all[i]), float(Lw[i])
            d = x_y - k0 * x_u
            su, sy, sl = su + x_u, sy + x_y, sl + x_l
            sdd, sdu, suu = sdd + d * d, sdu + d * x_u, suu + x_u * x_u
        kp: float = math.nan
        kp_ci: tuple[float, float] | None = None
        if c and su != 0:
            kp = sy / su
            if c >= 2:
                m = len(lens)
                med = lens[m // 2] if m % 2 else 0.5 * (lens[m // 2 - 1] + lens[m // 2])
                tol = 1e-6 * med
                runs = 1 + (len(gaps) - bisect.bisect_right(gaps, tol))
                runs = max(1, min(runs, c))
                dk = kp - k0
                ssr = sdd - 2.0 * dk * sdu + dk * dk * suu  # sum (iy - kp iu)^2
                v_b = max(0.0, (ssr - (c - 1) * rate * (sl / c)) / (2.0 * (c - runs / c)))
                parts = KpErrorParts(su, sl, rate, v_b, runs, c, ref)
                se = parts.se(kp)
                hw = t975(parts.dof(kp)) * se
                kp_ci = (kp - hw, kp + hw)
        if not kp_defined(test):
            kp, kp_ci = math.nan, None
        a, a_ci = a_run.add(float(pv.half_p2p[i]), positive=True)
        a1, a1_ci = a1_run.add(float(pv.a_fund[i]), positive=True)
        pu, pu_ci = pu_run.add(float(pv.length[i]), positive=True)
        rows.append(
            {
                "periods": n,
                "Kp": kp,
                "Kp_ci95": list(kp_ci) if kp_ci else None,
                "Ku": _over(k, a),
                "Ku_ci95": [k / a_ci[1], k / a_ci[0]] if a_ci and a_ci[0] > 0 else None,
                "Ku_fundamental": _over(k, a1),
                "Ku_fundamental_ci95": [k / a1_ci[1], k / a1_ci[0]]
                if a1_ci and a1_ci[0] > 0
                else None,
                "wu": _over(2 * math.pi, pu),
                "wu_ci95": [2 * math.pi / pu_ci[1], 2 * math.pi / pu_ci[0]]
                if pu_ci and pu_ci[0] > 0
                else None,
            }
        )
    return rows


def periods_needed(
    est: dict[str, Estimate], test: RelayTest, ref: KpReference, pv: PeriodValues
) -> dict[str, dict[str, int | None]]:
    """For ``Kp``, ``Ku``, ``wu``: how many periods give a 95 % interval of +-5 % and +-1 %.

    ``Ku`` and ``wu`` are means of per-period values: their per-period spread (``stderr *
    sqrt(n)``) is taken as observed and the standard error falls as ``1/sqrt(m)``.  ``Kp``'s
    error has the parts of :func:`kp_interval`, taken as observed and extrapolated to ``m``
    periods of the mean window: the noise integral (falls as ``1/sqrt(m)``), the two end terms
    (fall as ``1/m``) and the reference point (does not fall), so a target the reference alone
    exceeds is unreachable (None: a longer baseline is needed, not a longer test).
    """
    out: dict[str, dict[str, int | None]] = {}
    n = int(pv.length.size)
    for key in ("Kp", "Ku", "wu"):
        e = est[key]
        res: dict[str, int | None] = {"pm5pct": None, "pm1pct": None}
        out[key] = res
        if e.stderr is None or not math.isfinite(e.value) or e.value == 0 or n < 2:
            continue
        if key == "Kp":
            has, iy, iu, L = kp_arrays(pv, test, ref)
            _kp, parts = kp_error_parts(iy, iu, L, ref, window_runs(pv, has))
            if parts is None:
                continue
            ub, lb = abs(float(np.mean(iu))), float(np.mean(L))
            floor = lb * math.hypot(ref.sigma_y, e.value * ref.sigma_u) / ub
            # per m periods: noise rate * m * lb and the two end terms, over (m * ub)^2
            grow, fixed, scale = parts.noise_rate * lb, 2.0 * parts.v_b, ub
        else:
            floor = 0.0
            # a mean of per-period values: per-period variance over m
            grow, fixed, scale = e.stderr**2 * e.n_periods_or(n), 0.0, 1.0

        def se_at(m: int, grow: float = grow, fixed: float = fixed, scale: float = scale) -> float:
            return math.sqrt((grow * m + fixed) / (m * scale) ** 2)

        for name, target in (("pm5pct", 0.05), ("pm1pct", 0.01)):
            goal = target * abs(e.value)
            if 1.96 * floor >= goal:
                continue  # the reference point alone is too uncertain
            m = 2
            while t975(m - 1) * math.hypot(se_at(m), floor) > goal and m < 1_000_000:
                m += max(1, m // 20)
            res[name] = m if m < 1_000_000 else None
    return out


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


@dataclass(frozen=True)
class Estimates:
    """The estimate stage's record of one :class:`relayid.records.TestWindow`.

    ``values``: the paper's estimates (:func:`paper_estimates`: ``Kp`` [y/u], ``Kp_df`` [y/u],
    ``Ku``, ``Ku_fundamental`` [u/y], ``wu`` [rad/s], ``Pu`` [s], ``a``, ``delta_a`` [y]),
    ``D_observed`` [s] (:func:`observed_dead_time`) and, after the diagnose stage, its own
    (``Kp_drift_corrected`` ...); ``periods`` the per-period quantities they rest on;
    ``reference`` the operating point ``Kp`` is taken against and ``baseline`` the steady
    baseline's (its ``sigma_y`` [y] is the baseline mean's standard error); ``per_period`` and
    ``convergence`` the report's rows of :func:`per_period` and :func:`convergence`."""

    values: Mapping[str, Estimate]
    periods: PeriodValues
    reference: KpReference
    baseline: KpReference
    per_period: tuple[Mapping[str, Any], ...]
    convergence: tuple[Mapping[str, Any], ...]

    def __getitem__(self, key: str) -> Estimate:
        return self.values[key]

    def __contains__(self, key: object) -> bool:
        return key in self.values


def estimate(
    window: TestWindow,
    periods: PeriodValues | None = None,
    reference: KpReference | None = None,
    baseline: KpReference | None = None,
) -> Estimates:
    """The estimate stage: the paper's estimates of ``window``'s test with their intervals,
    the observed dead time, and the per-period and convergence rows.  ``periods``,
    ``reference``, ``baseline``: when the caller has them (default: from the window; the
    reference is the baseline's)."""
    rec, test = window.recording, window.test
    pv = periods if periods is not None else period_values(rec, test)
    base = baseline if baseline is not None else baseline_reference(rec, test)
    ref = reference if reference is not None else base
    values = dict(paper_estimates(rec, test, pv, ref))
    values["D_observed"] = observed_dead_time(rec, test)
    return Estimates(
        values,
        pv,
        ref,
        base,
        tuple(per_period(pv, test, ref)),
        tuple(convergence(pv, test, ref)),
    )
