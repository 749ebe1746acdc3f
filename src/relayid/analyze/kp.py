"""The area-ratio ``Kp``'s assembly after the estimate stage: its interval widened by what
reconstructed switch instants leave open (:func:`_kp_instants`: from a fit's covariance of the
instants or the corners of the switching levels, checked against the period residuals; null
when the net input area may be zero), and the warnings of a ``Kp`` of the wrong sign
(:func:`_kp_sign`) or without a baseline (:func:`_kp_needs_baseline`)."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from .. import estimate as _est
from .. import switching as _switching
from ..analysis import TestAnalysis
from ..records import ModelFit, Recording, RelayTest, TestWindow, Warning_
from ..segment import with_instants

#: a Kp whose switch instants leave it uncertain by more than this fraction is flagged
KP_INSTANTS_WARN = 0.05


def _kp_instants(
    result: TestAnalysis,
    fitted: ModelFit | None,
    r: Recording,
    kp_at: Any,
    pv: _est.PeriodValues,
    ref: _est.KpReference,
) -> TestAnalysis:
    """Widen the area-ratio ``Kp``'s interval by what the reconstructed switch instants leave
    open (a coarse log does not say when the relay switched; the small net input area of a
    biased relay moves by ``2h`` per second a switch moves).

    * Instants fitted with a model that fits ``y`` to its noise: the standard error of the
      input area from the fit's covariance of the instants (model parameters eliminated).
    * Crossings of the switching levels: the levels are known only to the intersection of
      the brackets (widened by ``y``'s rounding); ``Kp`` at the four corners of that range
      bounds what the instants leave open.

    The half-width goes into ``ci95`` in quadrature with the period-to-period part;
    ``estimates.Kp.switch_instants`` says how, and ``kp-instants-uncertain`` warns when it
    exceeds 5 % of ``Kp``.

    When the instants the log allows put the net input area on both sides of zero (the area
    of a small bias is less than what the brackets leave open: a relay period locked to the
    log interval never samples another phase), ``Kp = int y / int u`` is not bounded at all:
    its value and interval are null, ``switch_instants.undetermined`` is true and the warning
    says so (the corners of ``Kp`` itself would bound nothing: it passes through infinity).
    """
    t = result.window.test
    kpe = result.estimates.values.get("Kp")
    kp = kpe.value if kpe is not None else math.nan
    if kpe is None or not math.isfinite(kp) or kp == 0:
        return result
    has, iy, iu, L = _est.kp_arrays(pv, t, ref)
    su = float(np.sum(iu))
    if not su:
        return result
    got: _KpRange | None
    if fitted is not None and fitted.instants_cov is not None:
        got = _kp_range_fitted(t, fitted, kp, su)
    else:
        got = _kp_range_corners(t, r, kp_at, kp)
    if got is None:
        return result
    info, (r_lo, r_hi), (su_lo, su_hi) = got
    if not (su_lo > 0 or su_hi < 0):
        return _kp_undetermined(result, info, su_lo, su_hi)
    info["undetermined"] = False
    ci, se = kpe.ci95, kpe.stderr
    info["period_stderr"] = se
    if ci is not None and all(math.isfinite(x) for x in ci):
        ci = (kp - math.hypot(kp - ci[0], r_lo), kp + math.hypot(ci[1] - kp, r_hi))
    if se is not None and math.isfinite(se):
        se = math.hypot(se, 0.5 * (r_lo + r_hi) / 1.96)
    got_r = _est.kp_residual_se(iy, iu, L, ref, _est.window_runs(pv, has))
    ci, se = _residual_check(kp, ci, se, got_r, info)
    rel = max(r_lo, r_hi) / abs(kp)
    info["relative_half_width"] = rel
    warn: tuple[Warning_, ...] = ()
    if rel > KP_INSTANTS_WARN:
        warn = (
            Warning_(
                "kp-instants-uncertain",
                f"the area-ratio Kp rests on switch instants the log does not pin: they "
                f"leave it uncertain by +-{100 * rel:.2g} % (u logged coarser than the relay "
                "acted; a log of u at the controller's scan, or on change, removes this)",
            ),
        )
    est = result.estimates
    kp_new = replace(kpe, ci95=ci, stderr=se, switch_instants=info)
    est = replace(est, values={**est.values, "Kp": kp_new})
    return replace(result, estimates=est, warnings=result.warnings + warn)


def _residual_check(
    kp: float,
    ci: tuple[float, float] | None,
    se: float | None,
    got: tuple[float, float] | None,
    info: dict[str, Any],
) -> tuple[tuple[float, float] | None, float | None]:
    """``Kp``'s interval and standard error, from the period residuals
    (:func:`relayid.estimate.kp_residual_se`: ``got``, the standard error and its degrees of
    freedom) where they show more of the instants' errors than the instants' part did."""
    if got is None or ci is None or se is None or not math.isfinite(se):
        return ci, se
    se_r, dof_r = got
    info["residual_stderr"] = se_r
    if se_r <= se:
        info["stderr_from"] = "instants' covariance or corners"
        return ci, se
    info["stderr_from"] = "period residuals"
    hw_r = _est.t975(dof_r) * se_r
    return (kp - max(kp - ci[0], hw_r), kp + max(ci[1] - kp, hw_r)), se_r


def _kp_undetermined(
    result: TestAnalysis, info: dict[str, Any], su_lo: float, su_hi: float
) -> TestAnalysis:
    """The net input area may be zero or of the other sign (``su_lo`` to ``su_hi`` [u*s]):
    ``Kp`` is not bounded, its value, interval and per-period values are null, and warned."""
    info["range"] = None
    info["input_area_range"] = [su_lo, su_hi]
    info["undetermined"] = True
    est = result.estimates
    kpe = replace(est["Kp"], value=math.nan, ci95=None, stderr=None, switch_instants=info)
    est = replace(
        est,
        values={**est.values, "Kp": kpe},
        # (each rests on the same instants)
        convergence=tuple({**row, "Kp": None, "Kp_ci95": None} for row in est.convergence),
        per_period=tuple({**row, "Kp": None} for row in est.per_period),
    )
    warn = Warning_(
        "kp-instants-uncertain",
        "the area-ratio Kp is undetermined: the switch instants the log allows put "
        f"the net input area anywhere from {su_lo:.3g} to {su_hi:.3g} (u*s), zero "
        "included, so int y / int u is not bounded (u logged coarser than the relay "
        "acted, at a relay period the log interval does not sample at other phases; "
        "a log of u at the controller's scan, or on change, removes this)",
    )
    return replace(result, estimates=est, warnings=(*result.warnings, warn))


_KpRange = tuple[dict[str, Any], tuple[float, float], tuple[float, float]]


def _kp_range_fitted(t: RelayTest, fitted: ModelFit, kp: float, su: float) -> _KpRange:
    """What fitted switch instants leave open of ``Kp``: its ``switch_instants`` info, the
    95 % half-widths below and above ``kp`` [y/u], and the range of the net input area [u*s]
    (from the fit's covariance of the instants, model parameters eliminated)."""
    lo_s, hi_s = t.periods[0].start, t.periods[-1].end
    inst = np.asarray(fitted.instants, float)
    n_up, n_dn = t.switches_up.size, t.switches_down.size
    dv = np.r_[np.full(n_up, 2.0 * t.h), np.full(n_dn, -2.0 * t.h)]
    g = np.zeros(inst.size)
    inside = (inst[: n_up + n_dn] > lo_s) & (inst[: n_up + n_dn] < hi_s)
    g[: n_up + n_dn] = np.where(inside, -dv, 0.0)  # d(int u)/d(instant)
    # the fit's covariance, the crossings' scatter beyond its prior's, their common error
    parts = fitted.instants_cov.crossing_parts(g)
    su_se = math.sqrt(max(sum(parts), 0.0))  # of the input area
    se = abs(kp) * su_se / abs(su)
    info = {
        "method": "the output-error fit's covariance of the switch instants",
        "stderr": se,
        "stderr_parts": {
            k: abs(kp) * math.sqrt(max(v, 0.0)) / abs(su)
            for k, v in zip(("fit", "crossing_scatter", "crossing_common"), parts, strict=True)
        },
    }
    su_lo, su_hi = su - 1.96 * su_se, su + 1.96 * su_se
    # the instants' error sits in the denominator of ``Kp = int y / int u``: the true gain is
    # ``kp su / su_true``, so its range is ``kp su / [su_hi, su_lo]`` (Fieller's, for an exact
    # numerator), wider on the side of a smaller input area; only where the area's range
    # keeps its sign (else undetermined, by the caller)
    if su_lo * su_hi > 0:
        lo, hi = sorted((kp * su / su_lo, kp * su / su_hi))
        rng = (kp - lo, hi - kp)
    else:
        rng = (1.96 * se, 1.96 * se)
    return info, rng, (su_lo, su_hi)


def _kp_range_corners(t: RelayTest, r: Recording, kp_at: Any, kp: float) -> _KpRange | None:
    """As :func:`_kp_range_fitted` for reconstructed crossings: ``Kp`` at the four corners
    of the switching levels the brackets allow, each widened by two noise standard
    deviations of ``y`` (the relay switched on a noisy ``e``: the brackets of noisy samples
    can exclude its level, and their intersection was empty on 14 of 30 SOPDT tests logged
    every 10th scan at N/S 5 %, which left ``Kp``'s interval without the instants' part);
    an intersection that is still empty spans the conflicting brackets.  None when the
    test has no switch geometry."""
    geo = t.switch_geometry
    if geo is None:
        return None
    areas = []
    sigma = float(t.noise_std) if math.isfinite(t.noise_std) else 0.0

    def widened(rng: tuple[float, float]) -> tuple[float, float]:
        lo, hi = sorted(rng)  # (an empty intersection: the span of the conflict)
        return lo - 2.0 * sigma, hi + 2.0 * sigma

    up_r, dn_r = widened(geo.up.level_range(True)), widened(geo.down.level_range(False))
    for lu in up_r:
        for ld in dn_r:
            up = _switching.reconstruct(
                r, geo.up, lu, 1, geo.y0, geo.action, cubic=geo.cubic, scan=geo.scan
            )
            dn = _switching.reconstruct(
                r, geo.down, ld, -1, geo.y0, geo.action, cubic=geo.cubic, scan=geo.scan
            )
            try:
                areas.append(kp_at(with_instants(t, up, dn), r))
            except (ValueError, IndexError):
                continue
    areas = [(iy, iu) for iy, iu in areas if math.isfinite(iy) and math.isfinite(iu)]
    if not areas:
        return None
    kps = [iy / iu for iy, iu in areas if iu]
    info = {
        "method": "Kp at the corners of the switching levels the brackets allow",
        "range": [min(kps), max(kps)] if kps else None,
    }
    r_lo = max(0.0, kp - min(kps)) if kps else math.inf
    r_hi = max(0.0, max(kps) - kp) if kps else math.inf
    return info, (r_lo, r_hi), (min(a[1] for a in areas), max(a[1] for a in areas))


def _kp_needs_baseline(window: TestWindow) -> Warning_:
    """``kp-needs-baseline``: the test has no baseline, so ``Kp`` is null; what would give it."""
    t = window.test
    return Warning_(
        "kp-needs-baseline",
        "Kp is null: the area ratio (Eq. 20) and the paper's models (Eqs. 28-33) need the "
        "plant's rest point (u0, y0), and the log has no steady stretch before the test, no "
        "setpoint that is one, and no --y0. Ku, Pu, a, the harmonics and the exact ultimate "
        "point need none and are given. To get Kp: --y0 VALUE (with --u0, default "
        f"{t.u0:g}), --y0-from COLUMN (an ambient signal: what y settles to with u = 0, a "
        "heater's room temperature), or a log with a steady stretch before or after the test",
    )


def _kp_sign(kp: Any, test: RelayTest) -> tuple[Any, Warning_] | None:
    """``Kp`` made null with a ``kp-sign`` warning when its interval lies wholly on the side
    the relay's action rules out (``y`` rises when ``u`` rises: a positive gain, and the
    reverse); None when it agrees (or is null).  A gain of the wrong sign is a wrong baseline
    (a setpoint or an assumed ``u0`` that is not the plant's rest point), never the plant."""
    v = kp.value
    if not math.isfinite(v) or v * test.action >= 0:
        return None
    ci = kp.ci95
    if ci is not None and all(math.isfinite(c) for c in ci) and ci[0] <= 0 <= ci[1]:
        return None
    want = "positive" if test.action > 0 else "negative"
    moves = "rises" if test.action > 0 else "falls"
    warn = Warning_(
        "kp-sign",
        f"the area-ratio Kp came out {v:.4g}, but y {moves} when u rises (the relay's action), "
        f"so the gain is {want}: the baseline (u0 {test.u0:g}, y0 {test.y0:g}, from "
        f"{test.baseline_source}) is not the plant's rest point; Kp is left null (give --u0 "
        "and --y0, or --y0-from an ambient signal)",
    )
    method = f"not given: the area ratio {v:.4g} has the sign the relay's action rules out"
    return replace(kp, value=math.nan, ci95=None, stderr=None, method=method), warn
