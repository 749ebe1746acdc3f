"""The paper's estimates with their intervals (``Kp``, ``Kp_df``, ``a``, ``delta_a``, ``Ku``,
``Ku_fundamental``, ``Pu``, ``wu``) and the report's per-period rows."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._numerics.stats import log_interval, t975
from ..records import Estimate, Recording, RelayTest
from .area_ratio import _area_ratio_kp, kp_defined
from .periods import PeriodValues, period_values
from .reference import KpReference, baseline_reference


def _units(rec: Recording) -> tuple[str, str]:
    return rec.u.unit or "u", rec.y.unit or "y"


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
