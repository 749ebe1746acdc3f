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

The parts: :mod:`.periods` (the area windows and per-period quantities), :mod:`.reference` (the
operating point ``Kp`` is taken against), :mod:`.area_ratio` (``Kp`` and its interval),
:mod:`.paper` (the paper's estimates and the per-period rows), :mod:`.convergence` (the
estimates over the first ``n`` periods, the periods needed) and :mod:`.dead_time`; this module
is the stage (:func:`estimate`) and re-exports the names the rest of relayid imports (private
ones the tests import too).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .._numerics.integrate import integrate_linear as integrate_linear
from .._numerics.integrate import integrate_step as integrate_step
from .._numerics.stats import log_interval as log_interval
from .._numerics.stats import t975 as t975
from ..records import Estimate, TestWindow
from .area_ratio import KpErrorParts as KpErrorParts
from .area_ratio import kp_arrays as kp_arrays
from .area_ratio import kp_defined as kp_defined
from .area_ratio import kp_error_parts as kp_error_parts
from .area_ratio import kp_interval as kp_interval
from .area_ratio import kp_residual_se as kp_residual_se
from .area_ratio import transient_applies as transient_applies
from .area_ratio import window_runs as window_runs
from .convergence import convergence as convergence
from .convergence import periods_needed as periods_needed
from .dead_time import observed_dead_time as observed_dead_time
from .paper import _inverse as _inverse
from .paper import _kp_df as _kp_df
from .paper import _mean_interval as _mean_interval
from .paper import _positive_interval as _positive_interval
from .paper import paper_estimates as paper_estimates
from .paper import per_period as per_period
from .periods import PeriodValues as PeriodValues
from .periods import area_windows as area_windows
from .periods import period_values as period_values
from .reference import KpReference as KpReference
from .reference import baseline_reference as baseline_reference
from .reference import phase_reference as phase_reference
from .reference import test_noise_std as test_noise_std

__all__ = [
    "area_windows",
    "integrate_linear",
    "kp_arrays",
    "transient_applies",
    "integrate_step",
    "PeriodValues",
    "period_values",
    "paper_estimates",
    "observed_dead_time",
    "Estimates",
    "estimate",
]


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
