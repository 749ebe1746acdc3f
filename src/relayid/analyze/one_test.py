"""One relay test's analysis (:func:`_analysed`): a pass of the stages over its window --
estimate, diagnose, the paper's models, identify (:func:`_test_result`) -- and, on a coarse or
compressed log, the second pass with the first's fitted switch instants or the model's curve
between the samples of ``y``; the ``scan-time-would-help`` warning (:func:`_scan_time_hint`)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np

from .. import estimate as _est
from .. import fit as _fit
from .. import identify as _identify
from .. import quality as _quality
from .. import sampling as _sampling
from .. import screen as _screen
from .. import switching as _switching
from .._json import finite_or_none
from ..analysis import TestAnalysis
from ..errors import FitError
from ..records import ModelFit, Recording, RelayTest, TestWindow, Warning_
from ..results import NoiseLevel
from ..segment import with_instants
from .kp import _kp_instants, _kp_needs_baseline, _kp_sign
from .options import AnalysisOptions

#: ``scan-time-would-help`` when the exact Ku's 95 % interval is wider than this (+-, relative)
SCAN_HINT_WIDTH = 0.01


def _scan_time_hint(result: TestAnalysis, opts: AnalysisOptions) -> TestAnalysis:
    """The warning ``scan-time-would-help``: no ``--scan-time`` was given and none is known, u
    is logged coarser than the relay acted (the switch instants are reconstructed inside
    their log intervals), and the exact ``Ku``'s interval is wider than
    :data:`SCAN_HINT_WIDTH` -- the scan would pin the instants (on a 10x decimated log of
    ``e^{-2s}/(10s+1)``: +-3.7 % without it, +-0.001 % with it)."""
    t = result.window.test
    ult = result.identification.ultimate
    sampling = t.sampling
    if opts.scan_time is not None or t.switch_source != "reconstructed" or ult is None:
        return result
    if getattr(sampling, "scan_s", None) is not None or ult.Ku_ci95 is None or not ult.Ku > 0:
        return result
    half = 0.5 * (ult.Ku_ci95[1] - ult.Ku_ci95[0]) / ult.Ku
    if not half > SCAN_HINT_WIDTH:
        return result
    u_dt = getattr(getattr(sampling, "signals", {}).get("u"), "interval_s", None)
    logged = f"u is logged every {u_dt:.3g} s" if u_dt else "u is logged"
    msg = (
        f"the exact Ku's 95 % interval is +-{100 * half:.2g} %: {logged} at an unknown scan, "
        "so the switch instants are only known inside their log intervals; if the "
        "controller's scan time is known, --scan-time SECONDS (AnalysisOptions.scan_time, the "
        "batch key scan_time) "
        "pins them and can narrow it many times"
    )
    return replace(result, warnings=(*result.warnings, Warning_("scan-time-would-help", msg)))


def _analysed(
    rec: Recording,
    t: RelayTest,
    prev: tuple[RelayTest, _est.PeriodValues] | None,
    opts: AnalysisOptions,
) -> tuple[TestAnalysis, _est.PeriodValues, ModelFit | None]:
    """The analysis of test ``t`` (its window's test: ``t`` as analysed), its period values and
    the best-scoring output-error model (:attr:`relayid.identify.Identification.candidate`).

    On a coarse or compressed log the test is analysed a second time with what the first
    analysis's recommended output-error model tells about the log:

    * reconstructed switch instants are where the fit located them from ``y``'s response;
    * between its samples ``y`` follows the model's curve through them
      (:func:`relayid.sampling.between_samples`), when the model fits the samples to within
      their noise: the areas, peaks and harmonics are then those of the plant's ``y``, not of
      straight lines between samples.
    """

    refs: list[_est.KpReference] = []

    def reference(rt: Recording, t: RelayTest) -> tuple[_est.KpReference, _est.KpReference]:
        """The reference point of Kp, and the baseline's."""
        base = ref = _est.baseline_reference(rt, t)
        if prev is not None and _same_levels(prev[0], t) and prev[0].kind != t.kind:
            # two-step procedure: the input bias is measured against the oscillation before it
            ref = _est.phase_reference(prev[1], prev[0], base.noise_rate, base.rate_dof)
        return ref, base

    def one(
        t: RelayTest, fit_instants: bool, r: Recording = rec, *more: Any
    ) -> tuple[TestAnalysis, _est.PeriodValues]:
        # u with the switch instants the segmenter found (reconstructed on a coarse log)
        rt = _switching.relay_u(r, t)
        pv = _est.period_values(rt, t)
        ref, base = reference(rt, t)
        refs.append(ref)
        window = TestWindow(rt, t, (opts.u_min, opts.u_max))
        return _test_result(window, pv, ref, base, fit_instants, *more), pv

    def kp_at(t: RelayTest, r: Recording) -> tuple[float, float]:
        """The output and input areas of the area-ratio Kp of ``t`` (its instants as they
        are) on ``r``."""
        rt = _switching.relay_u(r, t)
        pv = _est.period_values(rt, t)
        _has, iy, iu, _L = _est.kp_arrays(pv, t, reference(rt, t)[0])
        return float(np.sum(iy)), float(np.sum(iu))

    reconstructed = t.switch_source == "reconstructed"
    coarse = _sampling.coarse_y(t)
    result, pv = one(t, reconstructed, rec, None, None, _second_follows(rec, t, coarse))
    joint, cand = result.identification.joint_covariance, result.identification.candidate
    if not (reconstructed or coarse) or cand is None:
        if reconstructed:
            result = _kp_instants(result, None, rec, kp_at, pv, refs[-1])
        return _signed(result), pv, cand
    fits = _fits_to_noise(cand, result.diagnosis.noise)
    t, inst = _held_instants(rec, t, cand, fits) if reconstructed else (t, None)
    r2 = rec
    if coarse and fits:
        start, _steady = _identify.fit_start(rec, t)
        r2 = _sampling.between_samples(
            _switching.relay_u(rec, t), t, cand.structure, cand.params, start
        )
    if r2 is rec and inst is None and result.identification.provisional:
        refs.pop()  # (_second_follows was wrong: y kept between its samples after all)
        result, pv = one(t, reconstructed)
    if not (r2 is rec and inst is None):
        # the model's uncertainty is the joint fit's: the instants are held where it put them;
        # each fit starts where the first analysis's ended (one fit per structure)
        warm = result.identification.warm_starts
        result, pv = one(t, False, r2, joint if inst is not None else None, warm)
        if r2 is not rec:
            what = f"the {cand.structure} output-error model's curve through the samples"
            result = replace(result, y_between_samples=what)
    if reconstructed:
        fitted = cand if inst is not None else None
        result = _kp_instants(result, fitted, r2, kp_at, pv, refs[-1])
    return _signed(result), pv, result.identification.candidate


def _second_follows(
    rec: Recording, t: RelayTest, coarse: bool
) -> Callable[[ModelFit, NoiseLevel], bool] | None:
    """Whether a second analysis of test ``t`` follows the first, given its best-scoring
    output-error model and the diagnosed noise (None: never, neither its instants
    reconstructed nor ``y`` coarse): the model's fitted instants are held, or ``y`` follows
    it between its samples (:func:`_analysed`).  The first analysis then leaves its model
    choice, replay and tuning out (``IdentifyOptions.provisional``)."""
    reconstructed = t.switch_source == "reconstructed"
    if not (reconstructed or coarse):
        return None

    def follows(cand: ModelFit, noise: NoiseLevel) -> bool:
        fits = _fits_to_noise(cand, noise)
        held = reconstructed and _held_instants(rec, t, cand, fits)[1] is not None
        return held or (coarse and fits)

    return follows


def _signed(result: TestAnalysis) -> TestAnalysis:
    """``result`` with :func:`_kp_sign` applied to a test of reconstructed switch instants
    (after their widening of Kp's interval)."""
    t = result.window.test
    got = _kp_sign(result.estimates["Kp"], t) if t.switch_source != "logged" else None
    if got is None:
        return result
    est = replace(result.estimates, values={**result.estimates.values, "Kp": got[0]})
    return replace(result, estimates=est, warnings=(*result.warnings, got[1]))


def _held_instants(
    rec: Recording, t: RelayTest, cand: ModelFit, fits: bool
) -> tuple[RelayTest, np.ndarray | None]:
    """Test ``t`` with the switch instants the first analysis's best output-error model
    (``cand``) fitted, and those instants; or, when they are not consistent with the log's
    brackets or the model misses ``y`` by more than its noise (``fits`` False: its instants
    absorb its misfit), ``t`` with the reason in ``switch_info`` and None."""
    if cand.instants is None:
        return t, None
    inst = np.asarray(cand.instants)
    n_up, n_sw = t.switches_up.size, t.switches_up.size + t.switches_down.size
    verdict = _switching.instants_consistent(rec, t, inst[:n_up], inst[n_up:n_sw])
    if verdict["consistent"] and not fits:
        q = cand.fit_quality or {}
        verdict = {
            "consistent": False,
            "fit_nrmse": q.get("nrmse"),
            "reason": f"the {cand.structure} model misses y by more than its noise "
            f"(nrmse {q.get('nrmse', math.nan):.3g}): the instants it fitted absorb its "
            "misfit, so the reconstructed crossings are kept",
        }
    if not verdict["consistent"]:
        return replace(t, switch_info={**t.switch_info, "fitted_instants_rejected": verdict}), None
    info: dict[str, object] = {
        "instants_fitted_by": f"the {cand.structure} output-error fit (y's response "
        "to each switch, inside its log interval)"
    }
    entry_step = float(inst[n_sw]) if inst.size > n_sw else None
    return with_instants(t, inst[:n_up], inst[n_up:n_sw], info, start=entry_step), inst


def _fits_to_noise(cand: ModelFit, nz: NoiseLevel) -> bool:
    """The model fits the samples of y to within their noise (rms residual below 1 % of y's
    rms, or twice the noise and rounding): its curve may stand for y between the samples, and
    the switch instants it fitted for the relay's."""
    if cand.structure not in ("fopdt", "sopdt"):
        return False
    q = cand.fit_quality or {}
    rms, nrmse = q.get("rms"), q.get("nrmse")
    if rms is None or not nrmse:
        return False
    scale = rms / nrmse
    # rounding of the stored y is noise to a fit (a noise that is not finite counts as none)
    noise = math.hypot(finite_or_none(nz.std) or 0.0, finite_or_none(nz.rounding_std) or 0.0)
    return bool(rms <= max(0.01 * scale, 2.0 * noise))


def _same_levels(a: RelayTest, b: RelayTest) -> bool:
    tol = 0.02 * (a.u_high - a.u_low)
    return abs(a.u_high - b.u_high) <= tol and abs(a.u_low - b.u_low) <= tol


def _test_result(
    window: TestWindow,
    pv: _est.PeriodValues,
    ref: _est.KpReference,
    base: _est.KpReference,
    fit_instants: bool = True,
    joint_covariance: Any = None,
    warm_starts: Any = None,
    redo: Callable[[ModelFit, NoiseLevel], bool] | None = None,
) -> TestAnalysis:
    """One pass of the stages over a test window: estimate, diagnose, the paper's models,
    identify (each entered once, with the window).  ``redo``: whether a second analysis
    follows a best-scoring model (with the diagnosed noise; identify's ``provisional``)."""
    test = window.test
    est = _est.estimate(window, pv, ref, base)
    diag = _quality.diagnose(window, est)
    values = dict(est.values)
    values.update(diag.estimates)
    est = replace(est, values=values)
    warnings = list(test.warnings) + list(diag.warnings)
    unit_warning = _screen.period_unit_warning(values["Pu"].value)
    if unit_warning is not None:
        warnings.append(unit_warning)
    # (reconstructed instants widen Kp's interval first: checked after that, in _analysed)
    sign = _kp_sign(values["Kp"], test) if test.switch_source == "logged" else None
    if sign is not None:
        values["Kp"], warn = sign
        warnings.append(warn)
        est = replace(est, values=values)
    if not test.has_baseline:
        warnings.append(_kp_needs_baseline(window))
    kp, ku, wu = values["Kp"].value, values["Ku"].value, values["wu"].value
    d_obs = values["D_observed"].value
    gain_unit = values["Kp"].unit
    models: list[ModelFit] = []
    builders: tuple[Callable[[], ModelFit], ...] = (
        lambda: _fit.fopdt_atv(kp, ku, wu, D_observed=d_obs, gain_unit=gain_unit),
        lambda: _fit.sopdt_atv(kp, ku, wu, d_obs, gain_unit=gain_unit),
    )
    # the paper's models (Eqs. 28-33) need Kp: without one they are not built (said by the
    # warning that tells why Kp is null)
    for build in builders if math.isfinite(kp) or test.kind == "ideal" else ():
        try:
            models.append(build())
        except FitError as err:
            warnings.append(Warning_("fit-failed", str(err)))
    if not math.isfinite(values["Kp_df"].value) and test.has_baseline:
        warnings.append(Warning_("kp-df-undefined", "Eq. 18 is undefined for this test"))
    ident = _identify.identify(
        window,
        est,
        _identify.IdentifyOptions(
            fit_instants=fit_instants,
            joint_covariance=joint_covariance,
            warm_starts=warm_starts,
            provisional=(lambda c: redo(c, diag.noise)) if redo is not None else None,
        ),
    )
    models.extend(ident.models)
    warnings.extend(ident.warnings)
    needed = _est.periods_needed(values, test, ref, pv)
    return TestAnalysis(window, est, diag, ident, tuple(models), tuple(warnings), needed)
