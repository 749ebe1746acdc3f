"""The diagnose stage (:func:`diagnose`): every check of one relay test window with the
estimate stage's record, gathered into its record (:class:`Diagnosis`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .._words import count as _count
from ..estimate import Estimates, KpReference, PeriodValues, kp_arrays, transient_applies
from ..records import Estimate, Recording, RelayTest, TestWindow, Warning_
from ..results import BaselineSensitivity, Drift, NoiseLevel
from .checks import _settling_warnings, _y_shape_warnings, sampling_warnings, saturation, u_limits
from .disturbance import drift, drift_corrected_kp
from .noise import _noisy_amplitude, noise_level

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
    has, _, iu, L = kp_arrays(pv, test, ref)
    su = float(np.sum(iu))
    if not (su and math.isfinite(kp)):
        return None
    # an unfinished transient's part moves with y0 too (estimate.transient.transient_dy0)
    dy0 = pv.y_transient_dy0
    tdy0 = float(np.sum(dy0[has])) if dy0 is not None and transient_applies(pv, ref) else 0.0
    return BaselineSensitivity(
        dKp_dy0=-(float(np.sum(L)) + tdy0) / su,
        dKp_du0=kp * float(np.sum(L)) / su,
        y0_stderr=ref.sigma_y,
        u0_stderr=ref.sigma_u,
        reference=ref.source,
    )
