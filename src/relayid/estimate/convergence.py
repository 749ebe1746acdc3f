"""How the estimates converge with the periods: the paper's Figure 4 (the estimates over the
first ``n`` periods, in linear time) and the periods a 95 % interval of +-5 % and +-1 % needs."""

from __future__ import annotations

import bisect
import math
from typing import Any

import numpy as np

from .._numerics.stats import log_interval, t975
from ..records import Estimate, RelayTest
from .area_ratio import (
    KpErrorParts,
    kp_arrays,
    kp_defined,
    kp_error_parts,
    transient_applies,
    window_runs,
)
from .periods import PeriodValues
from .reference import KpReference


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


def _window_arrays(
    pv: PeriodValues, test: RelayTest, ref: KpReference
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Each period's window (has, length, ``y`` and ``u`` areas against ``ref``, the
    transient part's error), zeros where it has none, as in :func:`~.area_ratio.kp_arrays`."""
    has_all = np.isfinite(pv.win_len)
    Lw = np.where(has_all, pv.win_len, 0.0)
    iy_all = np.where(has_all, pv.int_y - (ref.y - test.y0) * Lw, 0.0)
    iu_all = np.where(has_all, pv.int_u - (ref.u - test.u0) * Lw, 0.0)
    tse_all = np.zeros(Lw.shape)
    tr, tse = pv.y_transient, pv.y_transient_se
    if transient_applies(pv, ref) and tr is not None and tse is not None:
        iy_all = iy_all - np.where(has_all, tr, 0.0)
        tse_all = np.where(has_all, tse, 0.0)
    return has_all, Lw, iy_all, iu_all, tse_all


def convergence(pv: PeriodValues, test: RelayTest, ref: KpReference) -> list[dict[str, Any]]:
    """The estimates over the first ``n = 1 .. N`` settled periods (the paper's Figure 4).

    Every row is what :func:`paper_estimates` gives on the first ``n`` periods, updated from
    the row before (running sums; the residual sum of the area ratio about a fixed pivot gain,
    so no cancellation): linear in the periods, where recomputing each prefix was quadratic
    (5 s of a 3,333-period test)."""
    rows: list[dict[str, Any]] = []
    has_all, Lw, iy_all, iu_all, tse_all = _window_arrays(pv, test, ref)
    su_all = float(np.sum(iu_all))
    k0 = float(np.sum(iy_all)) / su_all if su_all != 0 else 0.0  # the pivot
    starts = pv.win_mid - 0.5 * pv.win_len
    ends = pv.win_mid + 0.5 * pv.win_len
    rate = ref.noise_rate if math.isfinite(ref.noise_rate) else 0.0
    c = 0  # windows so far
    su = sy = sl = sdd = sdu = suu = st = 0.0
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
            st += float(tse_all[i])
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
                parts = KpErrorParts(su, sl, rate, v_b, runs, c, ref, st * st)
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
