"""Data-quality diagnostics of a relay test: noise, drift and load steps, baseline
sensitivity, clipping, quantisation, asymmetry, settling.

Each check returns report fields and :class:`~relayid.records.Warning_` records with stable
codes; none of them changes the estimates except the drift-corrected ``Kp``, which is reported
beside the uncorrected one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from ._words import count as _count
from .estimate import Estimates, KpReference, PeriodValues, kp_arrays
from .records import Estimate, Recording, RelayTest, TestWindow, Warning_
from .results import BaselineSensitivity, Drift, NoiseLevel
from .sampling import value_step

__all__ = [
    "Diagnosis",
    "MIN_GOOD_PERIODS",
    "diagnose",
    "noise_level",
    "drift",
]

#: fewer settled periods than this gives a ``few-periods`` warning
MIN_GOOD_PERIODS = 5


@dataclass(frozen=True)
class Diagnosis:
    """The diagnose stage's record: the noise of y, the drift of a disturbance (None: fewer
    than 5 periods) and the sensitivity of ``Kp`` to the baseline (None: no ``Kp``), the
    estimates it adds (``Kp_drift_corrected`` [y/u]) and its warnings."""

    noise: NoiseLevel
    drift: Drift | None = None
    baseline_sensitivity: BaselineSensitivity | None = None
    estimates: dict[str, Estimate] = field(default_factory=dict)
    warnings: tuple[Warning_, ...] = ()


def noise_level(rec: Recording, test: RelayTest, a: float) -> NoiseLevel:
    """Measurement noise of ``y`` and the noise-to-signal ratio ``N/S = sigma / a``, from the
    baseline and from inside the test, and the bias of the peak-to-peak ``a`` it causes.

    The baseline's (``relay.noise_std``: the spread of sample-to-sample differences; 0 on a
    noise-free baseline) is kept when the test agrees with it.  Inside the test
    (:func:`~relayid.estimate.test_noise_std`: the residual around a locally smooth waveform,
    which does not read the steps of a coarse log, compression or rounding as noise) is taken
    when there is no baseline, or the two disagree by more than a factor of 2 -- a silent
    baseline (a log that holds y at 0 before the test) says nothing of the noise inside it.
    Rounding: when ``y`` moves in steps of ``q`` (``quantised-y``), its variance ``q^2/12``
    is reported apart, as ``rounding_std``, and taken out of the in-test estimate; an in-test
    residual below ``0.8 q`` is the rounding's alone (0: noise under about one step is not
    resolved).  ``synchronous_std``: the residual about the period-synchronous
    mean waveform (noise of any colour plus the loop's period-to-period variation; None on a
    log of fewer than 100 samples a period, where the alignment of the samples is not exact).
    ``amplitude_bias``: see :func:`_amplitude_bias`.
    """
    from .estimate import test_noise_std

    seg = rec.y_logged.window(test.periods[0].start, test.periods[-1].end)
    samp = test.sampling.signals.get("y") if test.sampling is not None else None
    regular = samp is None or samp.kind == "regular"
    q = value_step(seg.values) if seg.values.size > 20 and regular else None
    has_base = test.baseline_span is not None and test.noise_source.startswith("baseline")
    base = test.noise_std if has_base else None
    if not regular:  # compressed: no noise within the archive's deviation (as the baseline's)
        sigma, source = test_noise_std(rec, test, test.periods[0].start, test.periods[-1].end)
        return NoiseLevel(sigma, source, sigma / a if a > 0 else None, None, baseline_std=base)
    inside, _ = test_noise_std(rec, test, test.periods[0].start, test.periods[-1].end)
    if q is not None:
        # the MAD of differences of a rounded y moves in steps of about q/2: a residual below
        # 0.8 q is the rounding's (clean logs gave up to 0.61 q), not noise
        inside = 0.0 if inside < 0.8 * q else _less_rounding(inside, q)
    sync = _synchronous(seg.t, seg.values, test)
    pu = float(np.median([p.length for p in test.periods]))
    dt = float(np.median(np.diff(seg.t))) if seg.t.size > 1 else math.inf
    coarse = pu / dt < 100
    if base is not None and test.noise_source == "baseline" and _agree(base, inside, a, coarse):
        sigma, source = base, "baseline"
    else:
        sigma, source = inside, "residual"
    bias = None
    if sync is not None:
        b = _amplitude_bias(sync.waves, sigma, sync.m)
        bias = b / (a - b) if a > b else None
    return NoiseLevel(
        std=sigma,
        source=source,
        noise_to_signal=sigma / a if a > 0 else None,
        rounding_std=q / math.sqrt(12.0) if q is not None else None,
        baseline_std=base,
        in_test_std=inside,
        synchronous_std=sync.std if sync is not None and sync.exact else None,
        amplitude_bias=bias,
    )


def _less_rounding(sigma: float, q: float) -> float:
    """A residual's noise with the rounding's ``q^2/12`` taken out [y]."""
    return math.sqrt(max(sigma * sigma - q * q / 12.0, 0.0))


def _agree(base: float, inside: float, a: float, coarse: bool) -> bool:
    """The baseline's noise and the in-test one agree within a factor of 2.  Below a floor
    they are none: 0.1 % of ``a``, 1 % on a ``coarse`` log (fewer than 100 samples a period),
    whose waveform leaves 0.3-0.4 % of ``a`` in the in-test estimate (the higher differences of
    clean SOPDT and FOPDT tests stored at every 20th scan in tests/test_sampling.py)."""
    floor = (1e-2 if coarse else 1e-3) * a
    return max(inside, floor) <= 2.0 * max(base, floor) and max(base, floor) <= 2.0 * max(
        inside, floor
    )


class _Synchronous(NamedTuple):
    """The period-synchronous mean waveform of y: the robust sd of the residuals about it [y]
    (corrected for each sample's own share of the mean), the mean waveform of each half-cycle
    kind (after a rising, after a falling switch; [y], one value a sample interval), the fewest
    half-cycles of a kind (``m``) and whether the alignment is exact (100 or more samples a
    period)."""

    std: float
    waves: tuple[np.ndarray, ...]
    m: int
    exact: bool


def _synchronous(t: np.ndarray, v: np.ndarray, test: RelayTest) -> _Synchronous | None:
    """:class:`_Synchronous` of the samples ``(t, v)`` of the settled periods (None: fewer than
    two half-cycles of a kind, or fewer than 8 samples a half-cycle).

    Each half-cycle (switch to switch) is aligned on its switches: a sample in its first half
    at its time since the switch that opened it, one in its second half at its time to the
    switch that closes it (on the median half-cycle), so that the response to either switch
    lines up exactly whatever the half-cycle's length; the mean of each sample interval's bin
    is interpolated at each sample."""
    groups: dict[bool, list[tuple[np.ndarray, np.ndarray, float, float]]] = {}
    for p in test.periods:
        mid = p.switch_down if p.rising_first else p.switch_up
        assert mid is not None
        for rising, t0, t1 in ((p.rising_first, p.start, mid), (not p.rising_first, mid, p.end)):
            i0, i1 = np.searchsorted(t, [t0, t1])
            groups.setdefault(rising, []).append((t[i0:i1], v[i0:i1], t0, t1))
    if len(t) < 2 or any(len(h) < 2 for h in groups.values()):
        return None
    dt = float(np.median(np.diff(t)))
    res, waves, counts = [], [], []
    for hs in groups.values():
        lm = float(np.median([t1 - t0 for _, _, t0, t1 in hs]))
        nb = int(round(lm / dt)) if dt > 0 else 0
        if nb < 8:
            return None
        x = np.concatenate(
            [np.where(tt - t0 < 0.5 * (t1 - t0), tt - t0, lm - (t1 - tt)) for tt, _, t0, t1 in hs]
        )
        x = np.clip(x / lm, 0.0, 1.0 - 1e-12)
        vals = np.concatenate([h[1] for h in hs])
        b = (x * nb).astype(int)
        cnt = np.bincount(b, minlength=nb)
        tot = np.bincount(b, vals, minlength=nb)
        ok = cnt > 0
        c = (np.arange(nb) + 0.5) / nb
        mean = np.interp(c, c[ok], tot[ok] / cnt[ok])
        m = len(hs)
        res.append((vals - np.interp(x, c, mean)) * math.sqrt(m / (m - 1.0)))
        waves.append(mean)
        counts.append(m)
    r = np.concatenate(res)
    std = float(1.4826 * np.median(np.abs(r - np.median(r))))
    pu = float(np.median([p.length for p in test.periods]))
    return _Synchronous(std, tuple(waves), min(counts), pu / dt >= 100)


def _amplitude_bias(waves: tuple[np.ndarray, ...], sigma: float, m: int, draws: int = 256) -> float:
    """The upward bias [y] of the half peak-to-peak ``a`` that white noise of sd ``sigma``
    [y] causes on the mean waveforms ``waves`` (one value a sample interval): half the sum of
    how far the largest and the smallest noisy sample of a cycle overshoot its extremes,
    averaged over ``draws`` seeded noise draws (deterministic).  A mean of ``m`` cycles keeps
    noise of sd ``sigma/sqrt(m)``, which lifts its own extremes: that share is added back."""
    if not sigma > 0:
        return 0.0
    w = np.concatenate(waves)
    rng = np.random.default_rng(0)

    def extreme(x: np.ndarray, s: float) -> float:
        """The mean over the draws of the largest of ``x`` plus noise (draws in batches of
        at most 10^6 numbers)."""
        per = max(1, min(draws, 1_000_000 // x.size))
        tops = [
            np.max(x + s * rng.standard_normal((min(per, draws - k), x.size)), axis=1)
            for k in range(0, draws, per)
        ]
        return float(np.concatenate(tops).mean())

    def overshoot(s: float) -> float:
        up = extreme(w[w >= w.max() - 6.0 * s], s) - float(w.max())
        down = extreme(-w[w <= w.min() + 6.0 * s], s) + float(w.min())
        return 0.5 * (up + down)

    return overshoot(sigma) + overshoot(sigma / math.sqrt(m))


def drift(
    pv: PeriodValues, test: RelayTest, ref: KpReference
) -> tuple[Drift | None, list[Warning_]]:
    """A trend or a step of a disturbance of ``y`` across the settled periods.

    The loop fights a load change (the relay's duty cycle moves), so the disturbance shows in
    the balance of the periods rather than in the mean of ``y``: with a disturbance ``d`` on
    the output, ``int_y_i = Kp int_u_i + int_{w_i} d`` over each period's window.  Three models
    of ``d`` are fitted to the periods by least squares: none; a ramp ``beta (t - t_start)``
    starting with the test (the baseline was measured before it); a step at the best period.
    A ramp whose slope lies more than three standard errors from zero and moves ``y`` by more
    than 2 % of the oscillation amplitude over the test is a ``drift`` (corrected by
    :func:`drift_corrected_kp`).  A significant step that halves the residual of the ramp is a
    ``load-step``; then no correction is offered.

    Returns the drift's description (None for fewer than 5 periods; ``kind`` is ``"linear"``,
    ``"step"`` or None) and the warnings.
    """
    has = np.isfinite(pv.win_len)
    n = int(has.sum())
    if n < 5:
        return None, []
    _, iy, iu, L = kp_arrays(pv, test, ref)
    c = pv.win_mid[has]
    ramp = L * (c - test.start)
    c0, sse0, _ = _ols([iu], iy)
    (_kp1, beta), sse1, cov1 = _ols([iu, ramp], iy)
    se_b = math.sqrt(max(cov1[1, 1], 0.0))
    span = float(c[-1] - test.start)
    a = float(np.mean(pv.half_p2p))
    tstat = abs(beta) / se_b if se_b > 0 else math.inf
    info = Drift(float(beta), se_b, float(beta) * span, tstat)
    best_sse, best_k, best_t, best_s = _best_step(iy, iu, L, float(c0[0]), sse0)
    if best_t > 3 and abs(best_s) > 0.02 * a and best_sse < 0.5 * sse1:
        return (
            replace(info, kind="step", step_at_s=float(c[best_k]), step=best_s),
            [
                Warning_(
                    "load-step",
                    f"a load change of about {best_s:.3g} near t = {c[best_k]:.4g} s "
                    "shifts the balance of the periods: the area ratio assumes none, Kp is not "
                    "corrected",
                )
            ],
        )
    if not (tstat > 3 and abs(beta * span) > 0.02 * a):
        return info, []
    return (
        replace(info, kind="linear", start_s=float(test.start)),
        [
            Warning_(
                "drift",
                f"a disturbance drifts y by {beta:.3g} per s ({beta * span:.3g} over the "
                f"test, {100 * abs(beta * span) / a if a > 0 else math.inf:.2g} % of a); "
                "Kp_drift_corrected fits it out",
            )
        ],
    )


def _ols(cols: list[np.ndarray], iy: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """Least squares of the areas ``iy`` on the columns ``cols``: coefficients, residual sum of
    squares and the coefficients' covariance."""
    n = iy.size
    X = np.vstack(cols).T
    coef, *_ = np.linalg.lstsq(X, iy, rcond=None)
    res = iy - X @ coef
    sse = float(res @ res)
    dof = max(n - X.shape[1], 1)
    cov = sse / dof * np.linalg.pinv(X.T @ X)
    return coef, sse, cov


def _suffix(x: np.ndarray) -> np.ndarray:
    """Suffix sums: ``out[k] = sum(x[k:])``."""
    return np.cumsum(x[::-1])[::-1]


def _best_step(
    iy: np.ndarray, iu: np.ndarray, L: np.ndarray, kp0: float, sse0: float
) -> tuple[float, int, float, float]:
    """The best load step of the periods: its model's residual sum of squares, the period it
    starts at, its t statistic and its size (``inf, 0, 0, 0`` for too few periods)."""
    n = iy.size
    # the step at each period k = 2 .. n-2 at once: with iu regressed out first
    # (Frisch-Waugh), a step's reduction of the residual is (r . s_k)^2 / |s_k - proj s_k|^2,
    # from suffix sums of residual-sized terms (no cancellation against the total sum of squares)
    r0 = iy - kp0 * iu
    suu = float(iu @ iu)
    k_all = np.arange(2, n - 1)
    rk = _suffix(r0 * L)[k_all]
    dk = (
        _suffix(L * L)[k_all] - _suffix(iu * L)[k_all] ** 2 / suu
        if suu > 0
        else _suffix(L * L)[k_all]
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        sse_steps = np.where(dk > 0, sse0 - rk * rk / dk, sse0)
    best_sse, best_k, best_t, best_s = math.inf, 0, 0.0, 0.0
    if k_all.size:
        best_k = int(k_all[int(np.argmin(sse_steps))])
        (_kk, s_k), best_sse, cov_k = _ols([iu, np.where(np.arange(n) >= best_k, L, 0.0)], iy)
        se_s = math.sqrt(max(cov_k[1, 1], 0.0))
        best_s = float(s_k)
        best_t = abs(s_k) / se_s if se_s > 0 else math.inf
    return best_sse, best_k, best_t, best_s


class _Detrended(NamedTuple):
    """The areas of the periods with a ramp taken out of ``y`` before the windows are placed."""

    pv: PeriodValues
    has: np.ndarray  # the periods with an area window
    iy: np.ndarray  # [y*s]
    iu: np.ndarray  # [u*s]
    L: np.ndarray  # [s] window lengths
    ramp: np.ndarray  # [s^2] int (t - t_start) dt over each window
    h: int  # periods in the first half


def _detrended(
    rec: Recording, test: RelayTest, ref: KpReference, ramp_t: np.ndarray, b: float
) -> _Detrended:
    """:class:`_Detrended` for the slope ``b`` [y/s] (``ramp_t``: ``t - t_start`` of y, >= 0)."""
    from dataclasses import replace

    from .estimate import period_values

    y = rec.y
    flat = replace(y, values=y.values - b * ramp_t)
    pv = period_values(replace(rec, signals={**rec.signals, "y": flat}), test)
    has, iy, iu, L = kp_arrays(pv, test, ref)
    ramp = L * (pv.win_mid[has] - test.start)  # int (t - t_start) dt over each window
    h = iy.size // 2
    return _Detrended(pv, has, iy, iu, L, ramp, h)


def drift_corrected_kp(
    rec: Recording, test: RelayTest, ref: KpReference, beta: float, unit: str = ""
) -> tuple[Estimate, float, float]:
    """``Kp`` with a linear drift ``beta (t - t_start)`` of ``y`` taken out, the refined slope
    and its standard error.

    The least-squares ramp model of :func:`drift` removes the drift's own area, but the windows
    sit at crossings of the measured ``y``, so the plant's share of ``y`` at the window ends
    moves with the drift and leaves about ``tau beta L`` per period for a lag ``tau``; and
    under noise its slope is biased as well, because the relay's switching -- and so each
    period's input area, a regressor -- moves with the same noise as the period's end terms.
    Here the ramp is taken out of ``y`` before the windows are placed (which puts them back on
    equal plant levels), and the slope is the one for which the two halves of the test give
    the same area ratio: each half is a telescoping sum with two end terms, whatever the
    switching did inside it.  Windows and slope are refined in turn until the slope settles
    (:func:`_refined_slope`); the errors are :func:`_drift_errors`'.
    """
    from .estimate import t975

    ramp_t = np.maximum(rec.y.t - test.start, 0.0)
    beta = _refined_slope(rec, test, ref, ramp_t, beta)
    d = _detrended(rec, test, ref, ramp_t, beta)
    n = int(d.iy.size)
    su = float(np.sum(d.iu))
    # (no net input area once the drift is out: a small bias on a coarse, noisy log)
    kp = float(np.sum(d.iy)) / su if su else math.nan
    se = None
    se_b = math.nan
    if d.h >= 2 and su:
        se, se_b = _drift_errors(rec, test, ref, ramp_t, beta, d, kp)
    ci = None
    if se is not None and n >= 3:
        hw = t975(n - 2) * se
        ci = (kp - hw, kp + hw)
    est = Estimate(
        kp,
        unit,
        "area-ratio of y with a linear drift taken out before the windows are placed, the "
        "slope equalising the two halves' ratios",
        n,
        ci,
        se,
    )
    return est, beta, se_b


def _refined_slope(
    rec: Recording, test: RelayTest, ref: KpReference, ramp_t: np.ndarray, beta: float
) -> float:
    """The slope [y/s] for which the two halves of the test give the same area ratio, the
    windows placed anew on ``y`` with the ramp taken out at each step (Newton, at most ten)."""
    for _ in range(10):
        _pv, _has, iy, iu, _L, ramp, h = _detrended(rec, test, ref, ramp_t, beta)
        if h < 2:
            break
        A, B = slice(0, h), slice(h, iy.size)
        ia, ib = float(np.sum(iu[A])), float(np.sum(iu[B]))
        D = float(np.sum(ramp[A])) / ia - float(np.sum(ramp[B])) / ib
        if D == 0:
            break
        step = (float(np.sum(iy[A])) / ia - float(np.sum(iy[B])) / ib) / D
        beta += step
        if abs(step) <= 1e-6 * abs(beta):
            break
    return beta


def _drift_errors(
    rec: Recording,
    test: RelayTest,
    ref: KpReference,
    ramp_t: np.ndarray,
    beta: float,
    d: _Detrended,
    kp: float,
) -> tuple[float | None, float]:
    """The standard errors of the drift-corrected ``Kp`` and of its slope (None, nan: not
    propagated).

    The error is propagated linearly: with ``N_A``, ``N_B`` the numerator errors of the halves
    (noise and end terms, as in :func:`~relayid.estimate.kp_interval`, sharing the end term
    between them, so ``cov = -V_B``), the slope errs by ``(N_A/U_A - N_B/U_B) / D`` and ``Kp``
    by ``(N_A + N_B)/U + K' e_beta``, where ``D`` and ``K'`` are the derivatives of the halves'
    difference and of the whole ratio with respect to the slope, windows moving with it
    (taken numerically: the window placement is part of ``K'``).  Plus the reference point's
    error; Student's t on ``n - 2`` degrees of freedom.
    """
    from dataclasses import replace

    from .estimate import kp_error_parts, window_runs

    iy, iu, L, n = d.iy, d.iu, d.L, int(d.iy.size)
    su = float(np.sum(iu))
    A, B = slice(0, d.h), slice(d.h, n)
    ia, ib = float(np.sum(iu[A])), float(np.sum(iu[B]))
    # derivatives with the windows moving with the slope
    db = max(abs(beta) * 0.01, 1e-12)
    diff, whole = [], []
    for b_ in (beta - db, beta + db):
        _pv, _h, iy_, iu_, _L, _r, _ = _detrended(rec, test, ref, ramp_t, b_)
        whole.append(float(np.sum(iy_)) / float(np.sum(iu_)))
        if iy_.size == n:
            diff.append(float(np.sum(iy_[A]) / np.sum(iu_[A]) - np.sum(iy_[B]) / np.sum(iu_[B])))
    k1 = (whole[1] - whole[0]) / (2 * db)
    bare = replace(ref, sigma_u=0.0, sigma_y=0.0)
    _k, parts = kp_error_parts(iy, iu, L, bare, window_runs(d.pv, d.has))
    if not (len(diff) == 2 and diff[1] != diff[0] and parts is not None):
        return None, math.nan
    Deff = -(diff[1] - diff[0]) / (2 * db)
    vA = parts.noise_rate * float(np.sum(L[A])) + 2.0 * parts.v_b
    vB = parts.noise_rate * float(np.sum(L[B])) + 2.0 * parts.v_b
    cAB = -parts.v_b
    var_b = (vA / ia**2 + vB / ib**2 - 2 * cAB / (ia * ib)) / Deff**2
    aA = 1.0 / su + k1 / (Deff * ia)
    aB = 1.0 / su - k1 / (Deff * ib)
    var = aA * aA * vA + aB * aB * vB + 2 * aA * aB * cAB
    var += (float(np.sum(L)) / su) ** 2 * (ref.sigma_y**2 + kp * kp * ref.sigma_u**2)
    return math.sqrt(max(var, 0.0)), math.sqrt(max(var_b, 0.0))


PERCENT_UNITS = ("%", "percent", "pct", "% open")


def u_limits(
    rec: Recording, given: tuple[float | None, float | None]
) -> tuple[float | None, float | None]:
    """The range of ``u``: the user's, else 0-100 for a ``u`` in percent, else unknown."""
    if given != (None, None):
        return given
    unit = (rec.u.unit or "").strip().lower()
    return (0.0, 100.0) if unit in PERCENT_UNITS else (None, None)


def saturation(
    test: RelayTest, limits: tuple[float | None, float | None], unit: str | None
) -> list[Warning_]:
    """``u-saturated``: a relay level at or beyond a limit of ``u``.

    At the limit the actuator is pinned there (a valve fully open or shut): the plant may be
    saturated inside as well, and a level that the relay asked to go beyond is clipped, so the
    relay is not the one planned (``h``, ``delta_o`` are those of the recorded levels).  Beyond
    the limit the recorded ``u`` is a command the actuator cannot follow: the plant sees less
    than the log says and ``Kp``, ``Ku`` are biased.
    """
    out: list[Warning_] = []
    tol = 1e-3 * abs(test.u_high - test.u_low)
    u = f" {unit}" if unit else ""
    for name, level in (("high", test.u_high), ("low", test.u_low)):
        for side, lim in (("lower", limits[0]), ("upper", limits[1])):
            if lim is None:
                continue
            beyond = level < lim - tol if side == "lower" else level > lim + tol
            at = abs(level - lim) <= tol
            if beyond:
                out.append(
                    Warning_(
                        "u-saturated",
                        f"the {name} relay level {level:.6g}{u} is beyond the {side} limit of u "
                        f"({lim:.6g}{u}): the actuator cannot follow it, so the plant sees less "
                        "than the recorded u and Kp and Ku are biased",
                    )
                )
            elif at:
                out.append(
                    Warning_(
                        "u-saturated",
                        f"the {name} relay level {level:.6g}{u} sits at the {side} limit of u: "
                        "the actuator is pinned there (a relay step beyond it is clipped) and "
                        "the plant may saturate; move u0 or reduce h",
                    )
                )
    return out


def sampling_warnings(test: RelayTest) -> list[Warning_]:
    """``coarse-sampling``: a signal logged at more than a twentieth of the period;
    ``compressed-signal``: ``y`` exception-reported or compressed (linear between archived
    points only to within the archive's deviation)."""
    samp = test.sampling
    if samp is None or not test.periods:
        return []
    out: list[Warning_] = []
    pu = float(np.median([p.length for p in test.periods]))
    for role, sig in samp.signals.items():
        if sig.kind == "regular" and math.isfinite(sig.interval_s) and sig.interval_s > pu / 20:
            how = (
                "its switch instants were reconstructed from y"
                if role == "u" and test.switch_source == "reconstructed"
                else "y between its samples follows the identified model"
                if role == "y"
                else "its logged switches are taken as the instants"
            )
            out.append(
                Warning_(
                    "coarse-sampling",
                    f"{role} is logged every {sig.interval_s:.4g} s, {pu / sig.interval_s:.3g} "
                    f"samples a period (more than Pu/20): {how}",
                )
            )
    sy = samp.signals.get("y")
    if sy is not None and sy.kind in ("compressed", "mixed"):
        out.append(
            Warning_(
                "compressed-signal",
                f"y is {sy.kind} ({sy.n} archived points, mean interval {sy.mean_interval_s:.3g}"
                " s): read as linear between them, its noise within the archive's deviation "
                "is not in the log",
            )
        )
    return out


def diagnose(window: TestWindow, estimates: Estimates) -> Diagnosis:
    """The diagnose stage: all checks of one relay test window (its ``u_limits``: the range
    of ``u`` the user gave) with the estimate stage's record."""
    rec, test, limits = window.recording, window.test, window.u_limits
    pv, est, ref = estimates.periods, estimates.values, estimates.reference
    warnings: list[Warning_] = saturation(test, u_limits(rec, limits), rec.u.unit)
    extra: dict[str, Estimate] = {}
    a = est["a"].value
    n = len(test.periods)
    warnings.extend(sampling_warnings(test))
    noise = noise_level(rec, test, a)
    kf = est.get("Ku_fundamental")
    noisy = _noisy_amplitude(noise, kf.value if kf is not None else None)
    if noisy is not None:
        warnings.append(noisy)
    if n < MIN_GOOD_PERIODS:
        warnings.append(
            Warning_(
                "few-periods",
                f"only {n} settled periods; intervals rest on {n - 1} degrees of freedom",
            )
        )
    warnings.extend(_settling_warnings(pv, n))
    gaps = [r for r in test.rejected if r.reason.startswith("gap")]
    if gaps:
        warnings.append(
            Warning_("gap", f"{_count(len(gaps), 'period')} rejected for gaps in the data")
        )
    # drift and baseline sensitivity
    info, w = drift(pv, test, ref)
    warnings.extend(w)
    if info is not None and info.kind == "linear":
        extra["Kp_drift_corrected"], info = _correct_drift(rec, test, ref, info, est["Kp"].unit)
    sensitivity = _baseline_sensitivity(pv, test, ref, est["Kp"].value)
    warnings.extend(_y_shape_warnings(rec, test, a))
    # asymmetry under an ideal relay: a nonlinear process (the paper's Example 2)
    if test.kind == "ideal" and a > 0 and abs(est["delta_a"].value) > 0.05 * a:
        warnings.append(
            Warning_(
                "asymmetric-oscillation",
                f"an ideal relay gives an asymmetric oscillation "
                f"(delta_a/a = {est['delta_a'].value / a:.3g}): the process is nonlinear; use an "
                "output bias until y is symmetric, then the input bias (two-step procedure)",
            )
        )
    return Diagnosis(noise, info, sensitivity, extra, tuple(warnings))


def _noisy_amplitude(noise: NoiseLevel, ku_fundamental: float | None) -> Warning_ | None:
    """``noisy-amplitude``: the noise biases the peak-to-peak ``a`` by 1 % or more (by
    :func:`_amplitude_bias`; where that is not measured, a noise-to-signal ratio over 1 %),
    with how much, and ``Ku_fundamental`` (value ``ku_fundamental``) as the better figure.
    None: not."""
    ns, bias = noise.noise_to_signal, noise.amplitude_bias
    if not (bias >= 0.01 if bias is not None else ns is not None and ns > 0.01):
        return None
    where = "from the baseline" if noise.source == "baseline" else "inside the test"
    if noise.source != "baseline" and noise.baseline_std is not None:
        where += (
            "; the baseline before it is silent"
            if noise.baseline_std == 0
            else f"; the baseline's {noise.baseline_std:.3g} disagrees"
        )
    how = (
        f"biased up by about {100 * bias:.2g} % (Ku = 4h/(pi a) about "
        f"{100 * bias / (1 + bias):.2g} % low)"
        if bias is not None
        else "biased up"
    )
    kf = f" = {ku_fundamental:.4g}" if ku_fundamental is not None else ""
    return Warning_(
        "noisy-amplitude",
        f"noise sd {noise.std:.3g} ({where}; noise-to-signal {ns:.3g}): the peak-to-peak a is "
        f"{how}; Ku_fundamental{kf}, from the amplitude of the fundamental that the noise "
        "averages out of, and the exact identification's ultimate point are the better figures",
    )


def _settling_warnings(pv: PeriodValues, n: int) -> list[Warning_]:
    """``not-settled``: a trend of the amplitude or period across the ``n`` settled periods."""
    out: list[Warning_] = []
    if n < 4:
        return out
    i = np.arange(n)
    for name, vals in (("amplitude", pv.half_p2p), ("period", pv.length)):
        slope = float(np.polyfit(i, vals, 1)[0])
        spread = float(np.std(vals, ddof=1))
        if abs(slope * (n - 1)) > max(4 * spread / math.sqrt(n), 0.01 * abs(np.mean(vals))):
            out.append(
                Warning_(
                    "not-settled",
                    f"the {name} still changes across the settled periods "
                    f"({slope * (n - 1):+.3g} from first to last)",
                )
            )
    return out


def _correct_drift(
    rec: Recording, test: RelayTest, ref: KpReference, info: Drift, unit: str
) -> tuple[Estimate, Drift]:
    """The drift-corrected ``Kp``, and the drift with the refined slope and the least-squares
    one beside it."""
    kp_c, beta, se_b = drift_corrected_kp(rec, test, ref, info.rate_per_s, unit)
    return kp_c, replace(
        info,
        rate_per_s_least_squares=info.rate_per_s,
        stderr_per_s_least_squares=info.stderr_per_s,
        over_test=info.over_test * beta / info.rate_per_s,
        rate_per_s=beta,
        stderr_per_s=se_b,
    )


def _baseline_sensitivity(
    pv: PeriodValues, test: RelayTest, ref: KpReference, kp: float
) -> BaselineSensitivity | None:
    """How ``Kp`` moves with the baseline ``(u0, y0)`` (None: no input area or no ``Kp``)."""
    _, _, iu, L = kp_arrays(pv, test, ref)
    su = float(np.sum(iu))
    if not (su and math.isfinite(kp)):
        return None
    return BaselineSensitivity(
        dKp_dy0=-float(np.sum(L)) / su,
        dKp_du0=kp * float(np.sum(L)) / su,
        y0_stderr=ref.sigma_y,
        u0_stderr=ref.sigma_u,
        reference=ref.source,
    )


def _y_shape_warnings(rec: Recording, test: RelayTest, a: float) -> list[Warning_]:
    """``y-clipped`` and ``quantised-y``: clipping and quantisation of y over the settled
    periods (amplitude ``a``)."""
    # clipping and quantisation of y
    y = rec.y_logged
    regular_y = test.sampling is None or test.sampling.signals["y"].kind == "regular"
    out: list[Warning_] = []
    seg = y.window(test.periods[0].start, test.periods[-1].end).values
    if seg.size <= 20:
        return out
    span = float(np.ptp(seg))
    for side, v in (("top", float(np.max(seg))), ("bottom", float(np.min(seg)))):
        flat = np.abs(seg - v) <= 1e-9 * max(span, 1e-300)
        if flat.mean() > 0.02 and _longest_run(flat) >= 3:
            out.append(
                Warning_(
                    "y-clipped",
                    f"y sits at its {side} value {v:.6g} for {100 * flat.mean():.2g} "
                    "% of the test: saturation or clipping flattens the oscillation",
                )
            )
    q = value_step(seg) if regular_y else None  # compression steps are not rounding
    if q is not None and a > 0 and q > 1e-3 * a:
        out.append(
            Warning_(
                "quantised-y",
                f"y moves in steps of {q:.3g} ({a / q:.3g} steps per amplitude a): "
                "ADC or export rounding",
            )
        )
    return out


def _longest_run(mask: np.ndarray) -> int:
    best = cur = 0
    for v in mask:
        cur = cur + 1 if v else 0
        best = max(best, cur)
    return best
