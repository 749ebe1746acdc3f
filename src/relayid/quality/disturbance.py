"""Drift and load steps across a relay test (:func:`drift`: a linear trend or a step of the
per-period means of ``y``, by least squares), and the drift-corrected ``Kp``
(:func:`drift_corrected_kp`) with its standard error."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from ..estimate import KpReference, PeriodValues, kp_arrays
from ..records import Estimate, Recording, RelayTest, Warning_
from ..results import Drift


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

    from ..estimate import period_values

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
    from ..estimate import t975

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

    from ..estimate import kp_error_parts, window_runs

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
