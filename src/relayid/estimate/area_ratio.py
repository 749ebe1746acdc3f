"""``Kp`` by the area ratio (Shen, Wu & Yu 1996, Eq. 20) and its interval: the error of the
numerator by source (noise, the end terms, the reference point), the residual check, the
contiguous stretches of windows."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._numerics.stats import t975
from ..records import Estimate, RelayTest
from .periods import PeriodValues
from .reference import KpReference


def kp_interval(
    int_y: np.ndarray,
    int_u: np.ndarray,
    length: np.ndarray,
    ref: KpReference,
    runs: int = 1,
    transient_var: float = 0.0,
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
    * reference point: ``sum(L)^2 (sigma_y^2 + Kp^2 sigma_u^2)``, common to all periods;
    * an unfinished transient taken out of the areas (:func:`~.transient.transient_terms`):
      ``transient_var``, the variance of its estimate, with the end terms.

    The interval is ``Kp +- t(nu) se``, ``nu`` the Welch-Satterthwaite degrees of freedom of
    the three parts (:meth:`KpErrorParts.dof`): ``n - 1`` for the end terms, whose spread is
    estimated from ``n`` residuals (for independent Gaussian end terms the exact quantile of
    that pivot is 2-5 % below t's at n = 3-10, so the interval is slightly conservative
    there), and those of the baseline's batch means for the noise and the reference.
    ``n = 1`` gives no interval.
    """
    kp, parts = kp_error_parts(int_y, int_u, length, ref, runs, transient_var)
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
    transient_var: float = 0.0  # [(y*s)^2] of the transient's part taken out of the areas

    def parts(self, kp: float) -> tuple[float, float, float]:
        """Variances of the numerator from the noise, the end terms and the reference."""
        ref = self.ref.sigma_y**2 + kp * kp * self.ref.sigma_u**2
        return (
            self.noise_rate * self.total_length,
            2.0 * self.runs * self.v_b + self.transient_var,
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
    int_y: np.ndarray,
    int_u: np.ndarray,
    length: np.ndarray,
    ref: KpReference,
    runs: int = 1,
    transient_var: float = 0.0,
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
    return kp, KpErrorParts(su, float(np.sum(length)), rate, v_b, runs, n, ref, transient_var)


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


def transient_applies(pv: PeriodValues, ref: KpReference) -> bool:
    """Whether ``pv``'s transient part applies against ``ref``: it was fitted against the
    baseline ``(u0, y0)``, which is not the operating point of a phase measured against the
    previous phase's (a two-step test on a Hammerstein plant: the interval missed the true
    chord by 3.7e-4 of it)."""
    return pv.y_transient is not None and ref.source != "previous-phase"


def kp_arrays(
    pv: PeriodValues, test: RelayTest, ref: KpReference
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The periods with an area window (a mask over ``pv``) and, for those, the areas of ``y``
    and ``u`` against the reference point [y*s], [u*s] and the window lengths [s]."""
    has = np.isfinite(pv.win_len)
    L = pv.win_len[has]
    iy = pv.int_y[has] - (ref.y - test.y0) * L
    tr = pv.y_transient if transient_applies(pv, ref) else None
    if tr is not None:  # an unfinished transient's part (transient.transient_terms)
        iy = iy - tr[has]
    iu = pv.int_u[has] - (ref.u - test.u0) * L
    return has, iy, iu, L


def _area_ratio_kp(pv: PeriodValues, test: RelayTest, ref: KpReference, unit: str) -> Estimate:
    """``Kp`` by the area ratio (Eq. 20) with the interval of :func:`kp_interval`; NaN under an
    ideal relay."""
    has, iy, iu, L = kp_arrays(pv, test, ref)
    tse = pv.y_transient_se if transient_applies(pv, ref) else None
    tvar = float(np.sum(tse[has])) ** 2 if tse is not None else 0.0
    kp, kp_se, kp_ci = kp_interval(iy, iu, L, ref, window_runs(pv, has), tvar)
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
