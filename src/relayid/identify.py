"""Identification beyond the describing function (issue 5): harmonic analysis, the exact
ultimate point, frequency-domain and output-error model fits, model choice, replay, tuning.

:func:`identify` is called by :mod:`relayid.analyze` for every relay test; it returns the
report fields it adds (``harmonics``, ``frequency_response``, ``ultimate``, ``recommended``,
``replay``, ``tuning``), further ``models[]`` entries and warnings.

Steps:

1. **Harmonics** (:mod:`relayid.harmonics`): exact points ``G(j k w0)`` from the Fourier
   coefficients of ``u`` and ``y`` over the settled periods, with period-to-period standard
   errors.
2. **Frequency fits** (method ``"frequency"``): FOPDT and SOPDT by weighted least squares on those
   points plus ``G(0) = Kp`` (the area ratio, weighted by its own period-to-period standard
   error; left out when the relay has no net area); IPDT and FOIPDT on the points alone.
3. **Output-error fits** (method ``"output-error"``), started from the frequency fits: each model
   simulated on the logged ``u`` (exact ZOH, fractional dead time) and fitted to the logged ``y``
   over the whole test, from the steady baseline before it (start-up transient included) to its
   end.
4. **Model choice**: the lowest BIC of the output-error fits, ``N ln(max(SSR/N, (1e-3 a)^2)) +
   p ln N`` -- the residual variance is floored at a thousandth of the oscillation amplitude
   ``a``, so that noise-free fits exact to rounding do not win on rounding -- except that a model
   whose extra lag is below 2 % of the main one (``tau2 < 0.02 tau1``; FOIPDT ``tau < 0.02 D``)
   gives way to the simpler model (the paper's Example 3 argument).  An integrating model that
   wins is flagged (warning ``integrating-process``: a level loop?).  The paper's structure
   check, the atv FOPDT's calculated dead time against the observed one, is reported alongside.
5. **Ultimate point**: the phase crossover of the recommended model, corrected by the complex
   ratio measured/model at the harmonic nearest to it (the fundamental, a few per cent from
   ``wu``), found by root finding: where the model is exact the correction is 1, where it is
   approximate (a fourth-order lag fitted by a SOPDT) the measured point next to ``wu`` pins it.
   The correction is applied only when the model misses that point by more than three of its
   standard errors (and 0.2 %): otherwise the model's own crossover is the better estimate.
   (Interpolating the ratio towards the second harmonic would import the model's error there.)
   Without a usable model: interpolation between the two harmonics that bracket -180 degrees.
6. **Replay**: the relay test re-simulated on the recommended model (same relay, scan time,
   baseline) with :func:`relayid.simulate.simulate`; its period, amplitude and duty ratio (the
   fraction of the period with ``u`` high) against the measured ones.
7. **Tuning** (:mod:`relayid.tuning`) on the recommended model and on ``(Ku, 2 pi/wu)`` of the
   exact ultimate point.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from . import fit as _fit
from ._json import finite_or_none as _num
from .errors import FitError
from .harmonics import HarmonicOptions, Harmonics, harmonics
from .plant import Plant
from .records import Estimate, ModelFit, Recording, RelayTest, TestWindow, Warning_
from .results import (
    Correction,
    Oscillation,
    PaperCheck,
    Recommendation,
    Replay,
    Trust,
    TrustCheck,
    Tuning,
    UltimatePoint,
)

if TYPE_CHECKING:
    from .estimate import Estimates

__all__ = ["Identification", "IdentifyOptions", "identify", "ultimate_point", "replay"]


@dataclass(frozen=True)
class Identification:
    """The identify stage's record of one test window.

    ``harmonics``: the measured frequency response (None: none); ``recommended`` the model
    that passes relayid's own checks (None: none does, ``trust.reason`` says why), ``trust``
    every candidate's checks, ``replay`` the recommended model's re-simulation of the test,
    ``ultimate`` the ultimate point (the recommended model's exact crossover, or measured
    between harmonics), ``tuning`` the tuning table; ``models`` the fitted models (appended
    to ``tests[].models``) and ``warnings``.  ``trust`` is None only when no model choice was
    made.

    For the second analysis of a coarse log (:mod:`relayid.analyze`), not in the report:
    ``candidate`` the best-scoring output-error model, trusted or not, with the switch
    instants it fitted, ``joint_covariance`` per structure the covariance of the joint
    fits of model and instants, and ``warm_starts`` the parameters of every fit, keyed
    ``"frequency:fopdt"``, ``"output-error:sopdt"`` ... (the second analysis starts there).
    ``provisional``: the options' ``provisional`` held for ``candidate``, and the model
    choice, replay, ultimate point and tuning were left to the second analysis (None here).
    """

    harmonics: Harmonics | None = None
    recommended: Recommendation | None = None
    trust: Trust | None = None
    replay: Replay | None = None
    ultimate: UltimatePoint | None = None
    tuning: Tuning | None = None
    models: tuple[ModelFit, ...] = ()
    warnings: tuple[Warning_, ...] = ()
    candidate: ModelFit | None = None
    joint_covariance: Mapping[str, Any] | None = None
    warm_starts: Mapping[str, Mapping[str, float]] | None = None
    provisional: bool = False


@dataclass(frozen=True)
class IdentifyOptions:
    """Options of :func:`identify`.

    Parameters
    ----------
    harmonics : HarmonicOptions
    structures : tuple of str
        Structures fitted (``fopdt``, ``sopdt``, ``ipdt``, ``foipdt``).
    resolution : float
        Floor of the residual standard deviation in the information criterion, as a fraction of
        the oscillation amplitude ``a``.
    min_extra_lag : float
        A second lag below this fraction of the first does not count (parsimony).
    replay : bool
        Re-simulate the test on the recommended model.
    tuning : bool
    fit_instants : bool
        With reconstructed switch instants (a coarse log), fit every instant together with
        the FOPDT and SOPDT output-error models.
    trust_tolerance : float
        A model is recommended only when its replay of the test (period, amplitude) and its
        response at the measured fundamental are within this fraction of the measured ones.
    joint_covariance : mapping
        Per structure, the covariance of the parameters from the joint fit of model and switch
        instants (a first analysis of a coarse log).  A fit with the instants held where that
        fit put them is blind to what they leave open, and takes this covariance instead.
    warm_starts : mapping
        :attr:`Identification.warm_starts` of a first analysis of the same test: each
        frequency and output-error fit then starts from its first-analysis parameters alone
        (one fit per structure, no search over starts or switching levels), as the second
        analysis of a coarse log does -- its data differ from the first's only by the held
        instants and ``y`` between its samples.
    provisional : callable
        A first analysis's test of its best-scoring output-error model: True when a second
        analysis will follow (:mod:`relayid.analyze`), which makes its own model choice; the
        model choice, the replays of the trust checks, the ultimate point and the tuning are
        then left out (:attr:`Identification.provisional`).  They took 0.03-0.05 s of a
        20-period test (``bench_per_test.py``).
    """

    harmonics: HarmonicOptions = field(default_factory=HarmonicOptions)
    structures: tuple[str, ...] = ("fopdt", "sopdt", "ipdt", "foipdt")
    resolution: float = 1e-3
    min_extra_lag: float = 0.02
    replay: bool = True
    tuning: bool = True
    fit_instants: bool = True
    trust_tolerance: float = 0.05
    joint_covariance: Mapping[str, Any] | None = None
    warm_starts: Mapping[str, Mapping[str, float]] | None = None
    provisional: Callable[[ModelFit], bool] | None = None


def fit_start(rec: Recording, test: RelayTest) -> tuple[float, bool]:
    """Where the output-error fits start [s], and whether that is a steady baseline (the plant
    at rest at ``(u0, y0)``): the start of the pre-test baseline, else the start of the data."""
    steady = test.baseline_span is not None and "pre-test" in test.baseline_source
    start = test.baseline_span[0] if steady and test.baseline_span else float(rec.u.t[0])
    return start, steady


def _no_rest_before(test: RelayTest, steady: bool) -> bool:
    """Whether the data hold no rest of the plant before the test, so that the fits start in
    the limit cycle (:func:`periodic_lead`): no baseline at all, or a rest point read from
    elsewhere than the data before the test -- the steady state after it, an ambient signal
    -- with none before it.  A user's or a setpoint's ``y0`` keeps the fits starting at rest
    at the data's start (a log that starts with the test)."""
    if steady:
        return False
    src = test.baseline_source
    return not test.has_baseline or src.startswith(("post-test", "ambient"))


#: at most this many samples of ``u`` are prepended by :func:`periodic_lead`
LEAD_SAMPLES = 200_000


def _settling_time(freq: Mapping[str, ModelFit]) -> float:
    """Five time constants plus the dead time of the slowest frequency fit [s] (NaN: none):
    how long a model started at rest takes to forget it."""
    out = math.nan
    for m in freq.values():
        p = m.params
        lags = sum(float(p[k]) for k in ("tau", "tau1", "tau2") if k in p)
        if m.structure in _fit.INTEGRATING:
            continue
        v = 5.0 * lags + float(p.get("D", 0.0))
        out = v if not math.isfinite(out) else max(out, v)
    return out


def periodic_lead(rec: Recording, test: RelayTest, settle_s: float) -> tuple[Recording, float]:
    """``rec`` with ``u`` extended back before the data by the relay's own limit cycle -- the
    first settled period repeated, at ``u``'s sample interval -- for ``settle_s`` seconds (at
    least 10 periods), and the new start [s].

    A log that starts inside the oscillation (no baseline) gives no rest point to start a
    simulation from; a model driven by the periodic ``u`` for long enough is in its limit
    cycle when the data begin, and an offset of ``y`` (fitted) stands for the unknown
    ``y0``.  On the test of ``tests/test_field.py`` (FOPDT 30 e^-40s/(600s+1) logged at 1 s
    from inside its oscillation) the model at the true parameters then misses ``y`` by
    1.1e-3 of its amplitude (rms), against 1.6e-2 with copies of the first period's length."""
    u = rec.u
    p = test.periods[0]
    # the mean period, not the first one's length: on a log at the scan each period is a
    # whole number of scans, and a lead of copies of one would drift from the limit cycle
    L = float(np.mean([q.end - q.start for q in test.periods]))
    dt = float(np.median(np.diff(u.t))) if u.t.size > 1 else 0.0
    if not (L > 0 and dt > 0):
        return rec, float(u.t[0])
    lead = max(10.0 * L, settle_s if math.isfinite(settle_s) else 0.0)
    n = int(min(math.ceil(lead / dt), LEAD_SAMPLES))
    t0 = float(u.t[0])
    tl = t0 - dt * np.arange(n, 0, -1)
    phase = p.start + np.mod(tl - p.start, L)
    k = np.clip(np.searchsorted(u.t, phase, side="right") - 1, 0, u.t.size - 1)
    sig = replace(u, t=np.r_[tl, u.t], values=np.r_[u.values[k], u.values])
    return replace(rec, signals={**rec.signals, "u": sig}), float(tl[0]) if n else t0


def _kp_with_stderr(rec: Recording, test: RelayTest, pv: Any = None) -> tuple[float, float]:
    """Area-ratio ``Kp`` (Eq. 20) and its period-to-period standard error; NaN without a net
    input area (an ideal relay).  ``pv``: the test's :class:`relayid.estimate.PeriodValues`
    when the caller has them (computed here otherwise)."""
    from .estimate import period_values

    if not test.has_baseline:
        return math.nan, math.nan
    pv = pv if pv is not None else period_values(rec, test)
    ok = np.isfinite(pv.int_u) & np.isfinite(pv.int_y)
    iu, iy = pv.int_u[ok], pv.int_y[ok]
    if iu.size == 0:
        return math.nan, math.nan
    su = float(np.sum(iu))
    # no net area: the mean of u - u0 below 0.5 % of h
    if abs(su) <= 5e-3 * test.h * float(np.sum(pv.length[ok])):
        return math.nan, math.nan
    kp = float(np.sum(iy)) / su
    n = iu.size
    if n < 2:
        return kp, math.nan
    se = math.sqrt(float(np.sum((iy - kp * iu) ** 2)) / (n * (n - 1))) / abs(su / n)
    return kp, se


def identify(
    window: TestWindow,
    estimates: Estimates,
    options: IdentifyOptions | None = None,
) -> Identification:
    """The identify stage: everything the log tells beyond the paper's two Nyquist points (see
    the module doc), from the test window and the estimate (and diagnose) stages' record.

    The steps: harmonics (1), frequency fits (2), output-error fits (3), the model choice with
    relayid's own checks, the ultimate point and the replay (4-6), tuning (7).  The output-error
    fits carry the standard error of the baseline ``y0`` (``estimates.baseline.sigma_y``) into
    their covariance."""
    opts = options or IdentifyOptions()
    est: Mapping[str, Estimate] = estimates.values
    out = _Steps(window.recording, window.test, est, opts)
    H = out.harmonics()
    kp, kp_se = _kp_with_stderr(out.rec, out.test, estimates.periods)
    freq, alt = out.frequency_fits(H, kp, kp_se)
    oe = out.output_error_fits(freq, alt, estimates.baseline.sigma_y) if freq else {}
    warm = {
        **{f"frequency:{k}": dict(m.params) for k, m in freq.items()},
        **{f"output-error:{k}": dict(m.params) for k, m in oe.items() if k not in out.held},
    }
    if opts.provisional is not None:
        candidate, joint = _hand_over(_candidates(oe, freq, opts), oe)
        if candidate is not None and opts.provisional(candidate):
            return Identification(
                harmonics=H,
                models=tuple(out.models),
                warnings=tuple(out.warnings),
                candidate=candidate,
                joint_covariance=joint,
                warm_starts=warm,
                provisional=True,
            )
    rec_fit, plant, ult, candidates = out.choose(H, oe, freq)
    candidate, joint = _hand_over(candidates, oe)
    ult = out.ultimate(H, rec_fit, ult)
    tuning = out.tuning(rec_fit, plant, ult) if opts.tuning else None
    return Identification(
        harmonics=H,
        recommended=out.recommended,
        trust=out.trust,
        replay=out.replay,
        ultimate=ult,
        tuning=tuning,
        models=tuple(out.models),
        warnings=tuple(out.warnings),
        candidate=candidate,
        joint_covariance=joint,
        warm_starts=warm,
    )


class _Steps:
    """The steps of :func:`identify` on one test, collecting the recommendation, the checks,
    the models and the warnings as they go."""

    def __init__(
        self, rec: Recording, test: RelayTest, est: Mapping[str, Estimate], opts: IdentifyOptions
    ) -> None:
        self.rec, self.test, self.est, self.opts = rec, test, est, opts
        self.warnings: list[Warning_] = []
        self.models: list[ModelFit] = []
        self.recommended: Recommendation | None = None
        self.trust: Trust | None = None
        self.replay: Replay | None = None
        self.gain_unit = est["Kp"].unit if "Kp" in est else "y/u"
        #: structures fitted with the instants held, as unable to win (_fit_in_turn): the
        #: second analysis fits them afresh
        self.held: set[str] = set()

    def harmonics(self) -> Harmonics | None:
        """1. The harmonics of the settled periods (None: none; warned)."""
        try:
            H = harmonics(self.rec, self.test, self.opts.harmonics)
        except ValueError as err:
            self.warnings.append(Warning_("harmonics-failed", str(err)))
            return None
        return H

    def frequency_fits(
        self, H: Harmonics | None, kp: float, kp_se: float
    ) -> tuple[dict[str, ModelFit], dict[str, ModelFit]]:
        """2. Each structure fitted to the harmonics (with the area-ratio ``Kp`` as the DC
        point when it is sound), and on a coarse log the second starts from the harmonics
        alone; a SOPDT start from the FOPDT's when too few harmonics fit one."""
        test, opts = self.test, self.opts
        freq: dict[str, ModelFit] = {}
        alt: dict[str, ModelFit] = {}  # second starts (coarse logs)
        warm = opts.warm_starts or {}
        if H is not None and H.points:
            w = np.array([p.w for p in H.points])
            G = np.array([p.G for p in H.points])
            # a coarse log's harmonics carry the error of interpolating y between its samples
            se = np.array([math.hypot(p.stderr, p.interp_error * abs(p.G)) for p in H.points])
            use_kp = math.isfinite(kp) and abs(kp) > abs(G[0]) and not kp_se > 0.5 * abs(kp)
            for st in opts.structures:
                try:
                    m = _fit.fit_frequency(
                        st,
                        w,
                        G,
                        se,
                        Kp=kp if use_kp else None,
                        Kp_stderr=kp_se if use_kp else None,
                        gain_unit=self.gain_unit,
                        start=warm.get(f"frequency:{st}"),
                    )
                except FitError as err:
                    self.warnings.append(Warning_("fit-failed", str(err)))
                    continue
                freq[st] = m
                if st not in _fit.INTEGRATING:
                    self.models.append(m)
                reconstructed = test.switch_source == "reconstructed"
                if use_kp and reconstructed and st in ("fopdt", "sopdt") and not warm:
                    # on a coarse log the area ratio still rests on reconstructed instants:
                    # the harmonics alone give a second start for the output-error fit
                    try:
                        alt[st] = _fit.fit_frequency(st, w, G, se, gain_unit=self.gain_unit)
                    except FitError:
                        pass

        # too few harmonics for a SOPDT of its own (a coarse log): start it from the FOPDT's
        # lag, a second lag a fifth of the first taken out of the dead time
        if "fopdt" in freq and "sopdt" not in freq and "sopdt" in opts.structures:
            pf = (alt.get("fopdt") or freq["fopdt"]).params
            t2 = min(0.2 * pf["tau"], 0.5 * pf["D"]) if pf["D"] > 0 else 0.2 * pf["tau"]
            guess = {"Kp": pf["Kp"], "tau1": pf["tau"], "tau2": t2, "D": max(pf["D"] - t2, 0.0)}
            freq["sopdt"] = replace(freq["fopdt"], structure="sopdt", params=guess)
        return freq, alt

    def output_error_fits(
        self, freq: Mapping[str, ModelFit], alt: Mapping[str, ModelFit], y0_stderr: float
    ) -> dict[str, ModelFit]:
        """3. Each structure's output-error fit, from its frequency fit (and on a coarse log
        from the best switching levels and the harmonics-only start first); the best start
        by rms."""
        rec, test, opts = self.rec, self.test, self.opts
        start, steady = fit_start(rec, test)
        fit_from = start if steady else test.periods[0].start
        if _no_rest_before(test, steady):
            # no rest point before the data: the model starts in its limit cycle instead
            rec, start = periodic_lead(rec, test, _settling_time(freq))
        from .switching import switch_events

        try:
            data = _fit.output_error_data(
                rec.u.t,
                rec.u.values,
                rec.y_logged.t,
                rec.y_logged.values,
                u0=test.u0,
                y0=test.y0,
                start=start,
                end=test.end,
                fit_from=fit_from,
                switches=switch_events(rec, test, start, test.end),
            )
        except FitError as err:
            self.warnings.append(Warning_("fit-failed", str(err)))
            return {}
        a = self.est["a"].value if "a" in self.est else math.nan
        res = opts.resolution * a if math.isfinite(a) else 0.0
        level_events: dict[Any, Any] = {}  # the same for every structure
        plan: list[tuple[float, str, list[Any], list[Any]]] = []
        for st, fm in freq.items():
            # on a coarse log the area ratio rests on instants not yet fitted: the harmonics
            # alone start first
            starts = [*([(alt[st].params, data)] if st in alt else []), (fm.params, data)]
            warm = (opts.warm_starts or {}).get(f"output-error:{st}")
            level_rms = math.inf
            given = starts
            if warm is not None:
                starts = [(warm, data)]  # (the first analysis searched the starts)
            elif (
                data.events is not None
                and data.events.movable is not None
                and opts.fit_instants
                and st in ("fopdt", "sopdt")
            ):
                starts, level_rms = _level_starts(
                    rec, test, st, data, starts, res, steady, level_events
                )
            plan.append((level_rms, st, starts, given))
        fitted = self._fit_in_turn(plan, data, res, steady, y0_stderr)
        oe = {st: fitted[st] for st in freq if st in fitted}  # (in the structures' order)
        self.models.extend(m for st, m in oe.items() if st not in _fit.INTEGRATING)
        return oe

    def _fit_in_turn(
        self,
        plan: list[tuple[float, str, list[Any], list[Any]]],
        data: _fit.OutputErrorData,
        res: float,
        steady: bool,
        y0_stderr: float,
    ) -> dict[str, ModelFit]:
        """The output-error fit of each structure of ``plan`` (``(level_rms, structure,
        starts, given starts)``, ``level_rms`` the least rms of its held fits at the
        switching levels, inf without a level search), the one whose held fits came closest
        first.  A misfit -- its held fits leave :data:`MISFIT_RMS` times the rms of those of a
        structure that the joint fit of model and instants brought down to the noise --
        cannot win the information criterion: it is fitted with the instants held, from its
        given starts, and not warm-started in the second analysis (:attr:`held`).

        (A SOPDT whose held fits were no better than an FOPDT's that reached the noise, its
        joint fit started from the FOPDT's parameters and fitted instants, took 27 and 35
        evaluations on ``bench_per_test.py``'s FOPDT tests against 27 and 60 from its level
        starts, and moved its own fit, the prior's centre moved: not done.)
        """
        fitted: dict[str, ModelFit] = {}
        down: dict[str, float] = {}  # the held rms of the structures fitted down to the noise
        floor = max(2.0 * self.test.noise_std, 1e-3 * data.scale)
        for level_rms, st, starts, given in sorted(plan, key=lambda p: p[0]):
            held = math.isfinite(level_rms) and level_rms > MISFIT_RMS * min(
                down.values(), default=math.inf
            )
            if held:
                self.held.add(st)
                starts = given
            m = self._best_start(st, starts, data, res, steady, y0_stderr, not held)
            if m is None:
                continue
            fitted[st] = m
            if _rms(m) <= floor and not held:
                down[st] = level_rms
        return fitted

    def _best_start(
        self,
        st: str,
        starts: list[tuple[Mapping[str, float], _fit.OutputErrorData]],
        data: _fit.OutputErrorData,
        res: float,
        steady: bool,
        y0_stderr: float,
        fit_instants: bool = True,
    ) -> ModelFit | None:
        """The output-error fit of ``st`` from each start in turn (until one reaches the
        noise; the switch instants fitted too with ``fit_instants`` and the options'), the
        one of least rms with what reconstructed instants leave open; None (and the first
        error warned) when every start fails."""
        test, opts = self.test, self.opts
        fits: list[ModelFit] = []
        errs: list[str] = []
        floor = max(2.0 * test.noise_std, 1e-3 * data.scale)
        for params0, data_k in starts:
            if fits and _fits_down_to(fits, floor):
                break  # a start reached the noise: the others cannot do better
            try:
                fits.append(
                    _fit.fit_output_error(
                        st,
                        data_k,
                        params0,
                        gain_unit=self.gain_unit,
                        resolution=res,
                        fit_offset=not steady,
                        y0_stderr=y0_stderr if steady else None,
                        max_nfev=60 if st in _fit.INTEGRATING else 200,
                        fit_instants=opts.fit_instants and fit_instants,
                        noise_std=test.noise_std,
                    )
                )
            except FitError as err:
                errs.append(str(err))
        if not fits:
            self.warnings.extend(Warning_("fit-failed", e) for e in errs[:1])
            return None
        m = min(fits, key=_rms)
        return _instant_uncertainty(m, test, opts)

    def choose(
        self, H: Harmonics | None, oe: Mapping[str, ModelFit], freq: Mapping[str, ModelFit]
    ) -> tuple[
        ModelFit | None,
        Plant | None,
        UltimatePoint | None,
        list[tuple[ModelFit, str]],
    ]:
        """4.-6. The model choice, ultimate point and replay: the best model that passes the
        checks (recommended, with its plant and exact ultimate point), and the candidates in
        the order they were offered."""
        rec, test, opts = self.rec, self.test, self.opts
        atv_check = _paper_check(self.est)
        tried: list[TrustCheck] = []
        candidates = _candidates(oe, freq, opts)
        chosen: tuple[ModelFit | None, Plant | None, UltimatePoint | None] = (None, None, None)
        for n_cand, (cand, reason) in enumerate(candidates):
            cplant = _fit.model_plant(cand.structure, cand.params)
            cult = ultimate_point(H, cplant, cand)
            rp: Replay | None = None
            rp_err: str | None = None
            if opts.replay:
                try:
                    rp = replay(rec, test, self.est, cplant, cand, tolerance=opts.trust_tolerance)
                except (ValueError, FitError) as err:
                    rp_err = str(err)
            check = _trust(cand, cplant, H, rp, rp_err, opts, self.est.get("Kp"))
            tried.append(check)
            if n_cand == 0:
                self._warn_replay(cand, check, rp_err)
            if not check.trusted:
                continue
            chosen = (cand, cplant, cult)
            if n_cand:
                reason = f"{reason}; the better-scoring models failed the checks (see trust)"
            self.recommended = Recommendation(
                structure=cand.structure,
                method=cand.method,
                params=dict(cand.params),
                units=dict(cand.units),
                reason=reason,
                criterion="BIC",
                scores={
                    k: float(m.fit_quality["bic"])
                    for k, m in oe.items()
                    if m.fit_quality is not None
                },
                paper_check=atv_check,
            )
            self.replay = rp
            break
        self._trust_fields(chosen[0], tried)
        return (*chosen, candidates)

    def _warn_replay(self, cand: ModelFit, check: TrustCheck, rp_err: str | None) -> None:
        """The first candidate's replay failed or missed: warned whatever is chosen."""
        if rp_err is not None:
            self.warnings.append(
                Warning_("replay-failed", f"replay of the relay test failed: {rp_err}")
            )
        elif check.replay_worst_rel_error is not None and not check.replay_ok:
            worst = check.replay_worst_rel_error
            self.warnings.append(
                Warning_(
                    "replay-mismatch",
                    f"the {cand.structure} ({cand.method}) model replays the relay test "
                    f"with a period or amplitude off by {100 * worst:.3g} %",
                )
            )

    def _trust_fields(self, rec_fit: ModelFit | None, tried: list[TrustCheck]) -> None:
        """The trust record; no recommendation (and why) when no candidate passed; the
        integrating model warned when one is recommended."""
        tol = self.opts.trust_tolerance
        criteria = (
            f"the model replays the test (period and amplitude within {100 * tol:g} %, the "
            "amplitude within what the test's noise leaves open where that is wider; a test "
            "too short to settle in the replay: its logged periods and switch instants) and "
            f"agrees with the measured fundamental (within {100 * tol:g} %, or its 95 % "
            f"radius where that is wider, up to {100 * EVIDENCE_CAP * tol:g} %), and its gain "
            f"the area-ratio Kp where the test gives one (within {100 * EVIDENCE_CAP * tol:g} %, "
            "or 3 half-widths of its interval where that is wider)"
        )
        self.trust = Trust(rec_fit is not None, criteria, tuple(tried))
        if rec_fit is None:
            self.recommended = None
            why = (
                "; ".join(f"{c.structure} ({c.method}): {c.reason}" for c in tried)
                if tried
                else "no model could be fitted"
            )
            self.trust = replace(self.trust, reason=why)
            self.warnings.append(
                Warning_(
                    "no-trusted-model",
                    f"no model is recommended: none passes relayid's own checks ({why}); the "
                    "report gives no model-based tuning",
                )
            )
        elif rec_fit.structure in _fit.INTEGRATING:
            self.models.append(rec_fit)
            self.warnings.append(
                Warning_(
                    "integrating-process",
                    f"an integrating model ({rec_fit.structure}) fits the test better than the "
                    "self-regulating ones: a level loop?",
                )
            )

    def ultimate(
        self, H: Harmonics | None, rec_fit: ModelFit | None, ult: UltimatePoint | None
    ) -> UltimatePoint | None:
        """The ultimate point: the recommended model's exact ultimate point with its
        uncertainty, or without a recommendation the measured one (between the bracketing
        harmonics); warned when there is none, and None (warned ``ultimate-uncertain``) when
        the model's point is too uncertain or extrapolated (:func:`ultimate_doubt`)."""
        if ult is None and rec_fit is None:
            ult = ultimate_point(H, None, None)  # measured: between the bracketing harmonics
        if ult is None:
            self.warnings.append(
                Warning_("ultimate-undefined", "no phase crossover of -180 degrees was found")
            )
            return None
        if rec_fit is not None and ult.from_model:
            ult = ultimate_uncertainty(rec_fit, ult, H)
        doubt = ultimate_doubt(ult, H) if ult.from_model else None
        if doubt is not None:
            ci = ult.Ku_ci95
            at = f" [{ci[0]:.4g}, {ci[1]:.4g}]" if ci is not None else ""
            self.warnings.append(
                Warning_(
                    "ultimate-uncertain",
                    f"the exact ultimate point (Ku {ult.Ku:.4g}{at}, wu {ult.wu:.4g} rad/s) is "
                    f"not given and no tuning is built from it: {doubt}",
                )
            )
            return None
        return ult

    def tuning(
        self, rec_fit: ModelFit | None, plant: Plant | None, ult: UltimatePoint | None
    ) -> Tuning | None:
        """7. The tuning table: from the recommended model and its exact ultimate point, from
        the measured ultimate point without one, or from the describing function's when there
        is no trusted point at all."""
        from .tuning import tuning_table

        Ku = ult.Ku if ult is not None else None
        Pu = 2 * math.pi / ult.wu if ult is not None and ult.wu else None
        ult_source = (
            "the measured ultimate point (" + ult.method + ")"
            if ult is not None and not ult.from_model
            else "the exact ultimate point of the recommended model"
        )
        if Ku is None or Pu is None:
            df_ku, df_wu = self.est.get("Ku"), self.est.get("wu")
            if df_ku is not None and df_wu is not None and df_wu.value > 0:
                Ku, Pu = float(df_ku.value), 2 * math.pi / float(df_wu.value)
                ult_source = "the describing-function ultimate point (Eqs. 1-2; no trusted one)"
        try:
            rows = tuning_table(
                plant,
                rec_fit.structure if rec_fit is not None else None,
                rec_fit.params if rec_fit is not None else None,
                Ku=Ku,
                Pu=Pu,
                sign=float(self.test.action),
            )
        except ValueError as err:
            self.warnings.append(Warning_("tuning-failed", str(err)))
            return None
        if not rows:
            return None
        return Tuning(
            model=(rec_fit.structure, rec_fit.method) if rec_fit is not None else None,
            ultimate_point=ult_source if Ku is not None else None,
            settings=tuple(rows),
        )


def _hand_over(
    candidates: list[tuple[ModelFit, str]], oe: Mapping[str, ModelFit]
) -> tuple[ModelFit | None, dict[str, Any] | None]:
    """For relayid.analyze's second analysis of a coarse log: the best-scoring output-error
    model (trusted or not: the second analysis has the last word) with its instants, and the
    covariances of the joint fits of models and instants (None: no joint fit)."""
    first = next((c for c, _r in candidates if c.method == "output-error"), None)
    joint = {st: m.covariance for st, m in oe.items() if m.instants is not None and m.covariance}
    return first, joint or None


def _level_starts(
    rec: Recording,
    test: RelayTest,
    structure: str,
    data: _fit.OutputErrorData,
    starts: list[tuple[Mapping[str, float], _fit.OutputErrorData]],
    resolution: float,
    steady: bool,
    cache: dict[Any, Any] | None = None,
) -> tuple[list[tuple[Mapping[str, float], _fit.OutputErrorData]], float]:
    """The starts of the joint fit of model and switch instants on a coarse log: for each of
    the switching levels the brackets allow (:func:`relayid.switching.level_candidates`) the
    output-error fit from the first of ``starts`` with the instants held; the ``LEVEL_STARTS``
    that leave the smallest residual come first, then ``starts`` -- the duty cycle is found by
    search, not left to a local descent; and the least rms of those fits.  ``cache`` keeps
    the events at each pair of levels for the next structure (they do not depend on the
    model).  (Searching the next structure
    only at the first one's best levels saved a third of these fits but moved the median Kp
    error of an SOPDT logged every 10th scan from 2.0 % to 3.1 % in
    ``benchmarks/coverage_stored.py``: every structure searches every level.)"""
    from .switching import events_at_levels, level_candidates

    params0 = starts[0][0]
    found: list[tuple[float, Mapping[str, float], _fit.OutputErrorData]] = []
    cache = {} if cache is None else cache
    for lu, ld in level_candidates(test):
        key = (float(lu), float(ld))
        if key not in cache:  # (the switch instants at these levels: a bisection per switch)
            cache[key] = events_at_levels(rec, test, data.events, lu, ld)
        d_k = replace(data, events=cache[key])
        try:
            m = _fit.fit_output_error(
                structure, d_k, params0, resolution=resolution, fit_offset=not steady, max_nfev=40
            )
        except FitError:
            continue
        found.append((float((m.fit_quality or {}).get("rms", math.inf)), m.params, d_k))
    found.sort(key=lambda f: f[0])
    # the joint fit is tried from the best few, and from the given starts after them
    best = found[0][0] if found else math.inf
    return [(p, d) for _r, p, d in found[:LEVEL_STARTS]] + starts, best


#: joint fits of model and instants tried from this many of the best switching levels
LEVEL_STARTS = 3


#: a structure whose output-error fits at the best switching levels (the instants held)
#: leave an rms this many times that of another structure's, which the joint fit of model and
#: instants brought down to the noise, cannot win the information criterion: it is fitted
#: with the instants held, from its frequency fits, and the second analysis of the log fits
#: it afresh (no warm start; :meth:`_Steps._fit_in_turn`).  On ``bench_per_test.py``'s SOPDT
#: test the FOPDT's held fits left 0.23 against the SOPDT's 0.012 (which its joint fit took
#: to the noise, 0.0020); the
#: FOPDT's five joint fits took 0.59 s of the test's 1.16 s to reach 0.030, still 15 times
#: the SOPDT's.  (Against the joint fit's rms instead of the held one: a test with 20 samples
#: a period left the right FOPDT's held fits 44 times its joint fit's.)
MISFIT_RMS = 10.0


def _rms(f: ModelFit) -> float:
    """The rms residual of a fit [y] (inf: none)."""
    return float((f.fit_quality or {}).get("rms", math.inf))


def _fits_down_to(fits: list[ModelFit], floor: float) -> bool:
    """Some fit leaves residuals no larger than ``floor`` [y] (rms)."""
    return any(_rms(f) <= floor for f in fits)


def _instant_uncertainty(m: ModelFit, test: RelayTest, opts: IdentifyOptions) -> ModelFit:
    """The covariance of an output-error model ``m`` with what reconstructed switch instants
    leave open.

    * Held at the instants a joint fit placed (the second analysis of a coarse log), the
      model takes that joint fit's covariance (``opts.joint_covariance``).
    * At an unknown controller scan the relay acted up to one scan after ``e`` crossed its
      level, and the scan may be as long as the log interval of ``u``: every instant then
      shares an unknown lag, which only the dead time absorbs (``D`` and a common shift of the
      instants are one and the same to ``y``).  ``D``'s variance gets that of a lag uniform over
      the log interval, ``dt_u^2 / 12``; ``--scan-time`` removes it.  The other parameters'
      intervals stay conditional on the relay having acted at the fitted instants, and the
      note says so: on the noise-free 1 s log of issue 31 without a scan, ``Kp`` and ``tau``
      erred by +0.009 % against intervals of +-0.005 % (the relay's sampling of ``e`` at the
      unknown scan, which no covariance of a noise-free fit holds).
    """
    geo = test.switch_geometry
    if test.switch_source != "reconstructed" or geo is None or m.covariance is None:
        return m
    cov = np.array(m.covariance, float)
    note = None
    joint = (opts.joint_covariance or {}).get(m.structure)
    if m.instants is None and joint is not None and np.shape(joint) == cov.shape:
        cov = np.array(joint, float)
        note = "the joint fit of the model and the switch instants"
    names = list(m.params)
    if geo.scan is None and "D" in names and geo.up.t_hi.size:
        dt_u = float(np.median(geo.up.t_hi - geo.up.t_lo))
        k = names.index("D")
        cov[k, k] += dt_u * dt_u / 12.0
        note = (note + "; " if note else "") + (
            f"D with an unknown relay lag of up to the log interval ({dt_u:.3g} s); the "
            "other parameters' intervals are conditional on the relay having acted at the "
            "fitted instants (its sampling of e at an unknown scan is not modelled: "
            "--scan-time removes this)"
        )
    if note is None:
        return m
    return _fit.with_covariance(m, cov, note)


def _candidates(
    oe: Mapping[str, ModelFit], freq: Mapping[str, ModelFit], opts: IdentifyOptions
) -> list[tuple[ModelFit, str]]:
    """The models in the order they are offered for recommendation: the model choice of
    :func:`_recommend` first, then the other output-error fits by BIC."""
    first, reason = _recommend(oe, freq, opts)
    if first is None:
        return []
    out = [(first, reason)]
    rest = sorted(
        (m for m in oe.values() if m is not first),
        key=lambda m: float((m.fit_quality or {}).get("bic", math.inf)),
    )
    out += [(m, f"next lowest BIC of the output-error fits ({m.structure})") for m in rest]
    return out


def _trust(
    model: ModelFit,
    plant: Plant,
    H: Harmonics | None,
    rp: Replay | None,
    rp_err: str | None,
    opts: IdentifyOptions,
    kp: Any = None,
) -> TrustCheck:
    """relayid's own checks of a model: it replays the relay test (period and amplitude within
    ``trust_tolerance``; the amplitude within what the test's noise leaves of it, see
    :meth:`~relayid.results.Replay.amplitude_tolerance`) and its response at the measured
    fundamental agrees with the measured point (``|G_measured / G_model - 1|`` within
    ``trust_tolerance``, or within the measured point's 95 % radius when that is wider, up to
    ``EVIDENCE_CAP`` tolerances: magnitude and phase) -- however few the periods."""
    tol = opts.trust_tolerance
    reasons = []
    worst: float | None = None
    replay_ok = False
    if rp is None:
        reasons.append(f"the replay failed ({rp_err})" if rp_err else "no replay")
    else:
        worst = rp.worst_rel_error()
        replay_ok = rp.passes(tol, EVIDENCE_CAP)
        if worst is None:
            reasons.append("the replay has no period or amplitude to compare")
        elif not replay_ok:
            what = (
                "the period, amplitude or switch instants of the logged periods"
                if rp.compared == "logged periods"
                else "the period or amplitude"
            )
            reasons.append(f"its replay misses {what} by {100 * worst:.3g} %")
    fund = _fundamental_check(plant, H, tol)
    if fund[3] is not None:
        reasons.append(fund[3])
    fund_k, rel, fund_tol = fund[0], fund[1], fund[2]
    fund_ok = rel is not None and fund_tol is not None and rel <= fund_tol
    gain = _gain_check(model, kp, tol)
    if gain is not None and not gain[0]:
        reasons.append(
            f"its gain {model.params['Kp']:.4g} misses the area-ratio Kp {kp.value:.4g} "
            f"by {100 * gain[1]:.3g} %"
        )
    return TrustCheck(
        structure=model.structure,
        method=model.method,
        trusted=bool(replay_ok and fund_ok and (gain is None or gain[0])),
        gain_ok=None if gain is None else gain[0],
        gain_rel_error=None if gain is None else _num(gain[1]),
        gain_tolerance=None if gain is None else _num(gain[2]),
        reason="; ".join(reasons) if reasons else "passes",
        replay_ok=replay_ok,
        replay_worst_rel_error=worst,
        replay_checked=rp is not None,
        fundamental_ok=fund_ok,
        fundamental_k=fund_k,
        fundamental_rel_error=_num(rel),
        fundamental_tolerance=_num(fund_tol) if fund_tol is not None and fund_tol > tol else None,
        replay_amplitude_tolerance=(
            _num(rp.amplitude_tolerance(tol, EVIDENCE_CAP))
            if rp is not None and rp.amplitude_tolerance(tol, EVIDENCE_CAP) > tol
            else None
        ),
    )


def _gain_check(model: ModelFit, kp: Any, tol: float) -> tuple[bool, float, float] | None:
    """The model's steady-state gain against the area-ratio ``Kp`` (Eq. 20), the biased
    relay's second point of the Nyquist curve: ``(ok, |Kp_model / Kp - 1|, tolerance)``, or
    None where there is nothing to compare (no measured Kp with an interval: an ideal relay, no
    baseline, undetermined instants; an integrating model).  The tolerance is
    ``EVIDENCE_CAP * tol`` (15 %) or 3 times the interval's relative half-width when wider: the
    check is for a gross disagreement (on the inverse-response plant of tests/test_sampling.py
    logged every 8th scan a FOPDT with Kp 2.10 against a measured 0.955 [0.912, 1.002] passed
    the replay and the fundamental), not to refuse a right model over the area ratio's own
    error on a noisy stored log (up to 4 of its standard errors, docs/benchmarks.md)."""
    km = (model.params or {}).get("Kp")
    if km is None or "ipdt" in model.structure or kp is None:
        return None
    value, ci = getattr(kp, "value", None), getattr(kp, "ci95", None)
    if value is None or ci is None or not math.isfinite(value) or value == 0:
        return None
    if not all(math.isfinite(c) for c in ci):
        return None
    half = 0.5 * abs(ci[1] - ci[0]) / abs(value)
    gtol = max(EVIDENCE_CAP * tol, 3 * half)
    rel = abs(float(km) / value - 1)
    return rel <= gtol, rel, gtol


#: the evidence widens a check's tolerance (noise on a short test) up to this many times
#: ``trust_tolerance`` (15 % at 5 %): wider, the test cannot tell a right model from a wrong one
EVIDENCE_CAP = 3.0


def _fundamental_check(
    plant: Plant, H: Harmonics | None, tol: float
) -> tuple[int | None, float | None, float | None, str | None]:
    """The model against the measured fundamental: ``(k, |G_measured / G_model - 1|, the
    tolerance, why it fails or None)``.  The tolerance is ``tol``, or the measured point's 95 %
    radius (1.96 of its standard error with the interpolation bound of a coarse log, relative to
    the model's response) when wider, at most ``EVIDENCE_CAP * tol``."""
    pts = list(H.points) if H is not None else []
    if not pts:
        return None, None, None, "no measured harmonic to check it against"
    p1 = min(pts, key=lambda p: p.k)
    gm = complex(plant.freqresp(p1.w))
    r = p1.G / gm
    rel = abs(r - 1)
    se = math.hypot(float(p1.stderr), float(p1.interp_error) * abs(p1.G))
    r95 = 1.96 * se / abs(gm) if math.isfinite(se) and abs(gm) > 0 else 0.0
    # (and a coarse log's point is itself uncertain by its interpolation bound)
    ftol = max(tol, 2 * float(p1.interp_error), min(EVIDENCE_CAP * tol, r95))
    why = None
    if rel > ftol:
        dph = math.degrees(math.atan2(r.imag, r.real))
        within = f" (its 95 % radius {100 * r95:.3g} %)" if r95 > tol else ""
        why = (
            f"it misses the measured harmonic k = {p1.k} by {100 * rel:.3g} %{within} "
            f"(magnitude ratio {abs(r):.4g}, phase {dph:.3g} deg)"
        )
    return p1.k, rel, ftol, why


def _recommend(
    oe: Mapping[str, ModelFit], freq: Mapping[str, ModelFit], opts: IdentifyOptions
) -> tuple[ModelFit | None, str]:
    if not oe:
        for st in ("fopdt", "sopdt"):
            if st in freq:
                return freq[st], "no output-error fit succeeded: the frequency-domain fit"
        return None, ""

    def bic(m: ModelFit) -> float:
        q = m.fit_quality or {}
        return float(q.get("bic", math.inf))

    order = sorted(oe, key=lambda k: bic(oe[k]))
    best = order[0]
    scores = ", ".join(f"{k} {bic(oe[k]):.6g}" for k in order)
    reason = f"lowest BIC of the output-error fits ({scores})"
    p = oe[best].params
    simpler = {"sopdt": "fopdt", "foipdt": "ipdt"}.get(best, "")
    if simpler in oe:
        if best == "sopdt" and p["tau2"] < opts.min_extra_lag * p["tau1"]:
            reason += (
                f"; tau2 = {p['tau2']:.3g} s is below {100 * opts.min_extra_lag:g} % of "
                f"tau1 = {p['tau1']:.4g} s: effectively first order, the FOPDT"
            )
            best = simpler
        elif best == "foipdt" and p["tau"] < opts.min_extra_lag * max(p["D"], 1e-300):
            reason += f"; the lag {p['tau']:.3g} s is negligible: the IPDT"
            best = simpler
    return oe[best], reason


def _paper_check(estimates: Mapping[str, Estimate]) -> PaperCheck:
    """The atv FOPDT's calculated dead time (Eq. 30) against the observed one."""
    method = "atv FOPDT dead time (Eq. 30) against the observed one"
    try:
        d_obs = estimates["D_observed"].value if "D_observed" in estimates else None
        m = _fit.fopdt_atv(
            estimates["Kp"].value, estimates["Ku"].value, estimates["wu"].value, D_observed=d_obs
        )
    except (FitError, KeyError) as err:
        return PaperCheck(method, error=str(err))
    dc = float(m.params["D"])
    if d_obs is not None and math.isfinite(d_obs) and d_obs > 0:
        ratio = dc / d_obs
        return PaperCheck(method, dc, d_obs, ratio, bool(abs(ratio - 1) <= 0.2))
    return PaperCheck(method, _num(dc), _num(d_obs))


def ultimate_point(
    H: Harmonics | None, plant: Plant | None, model: ModelFit | None = None
) -> UltimatePoint | None:
    """The phase crossover of the identified response (see the module doc).

    Returns None when neither the model nor the harmonics cross -180 degrees.
    """
    pts = list(H.points) if H is not None else []
    if plant is not None and plant.gain < 0:  # a direct-acting loop: work with -G
        from dataclasses import replace

        plant = Plant(plant.num, plant.den, plant.delay, -plant.gain)
        pts = [replace(p, G=-p.G, Y=-p.Y) for p in pts]
    if plant is not None:
        try:
            Ku_m, wu_m = plant.ultimate()
        except ValueError:
            wu_m = math.nan
        if math.isfinite(wu_m):
            got = _model_crossover(plant, model, pts, Ku_m, wu_m) if pts else None
            return got or UltimatePoint(
                Ku_m, wu_m, "phase crossover of the recommended model", Ku_m, wu_m
            )
    return _measured_crossover(pts)


def _model_crossover(
    plant: Plant, model: ModelFit | None, pts: list[Any], Ku_m: float, wu_m: float
) -> UltimatePoint | None:
    """The model's crossover checked against the harmonic nearest to it (in log w: the
    fundamental): the model's own when they agree, else the model's phase corrected by the
    measured/model ratio there; None when the corrected phase does not cross near ``wu_m``."""
    from scipy.optimize import brentq

    near = min(pts, key=lambda p: abs(math.log(p.w / wu_m)))
    r = near.G / complex(plant.freqresp(near.w))
    tol = max(3 * near.stderr / abs(near.G), 0.002) if near.stderr >= 0 else 0.002
    tol = max(tol, 2 * near.interp_error)
    if abs(r - 1) <= tol:  # the model agrees with the point: keep the model's own
        return UltimatePoint(
            Ku_m,
            wu_m,
            "phase crossover of the recommended model (it agrees with "
            f"the measured harmonic k = {near.k} within {100 * tol:.2g} %)",
            Ku_m,
            wu_m,
        )
    dph = math.atan2(r.imag, r.real)

    def f(x: float) -> float:
        return float(plant.phase(x)) + dph + math.pi

    lo, hi = wu_m / 1.5, wu_m * 1.5
    if not f(lo) > 0 > f(hi):
        return None
    wu = brentq(f, lo, hi, xtol=1e-12 * wu_m)
    g = abs(complex(plant.freqresp(wu))) * abs(r)
    desc = f"{model.structure} ({model.method})" if model else "model"
    return UltimatePoint(
        1.0 / g,
        wu,
        f"phase crossover of the recommended {desc} model, corrected "
        f"by the measured/model ratio at the nearest harmonic (k = {near.k})",
        Ku_m,
        wu_m,
        correction=Correction(near.k, abs(r), math.degrees(dph)),
    )


def _measured_crossover(pts: list[Any]) -> UltimatePoint | None:
    """Interpolation between the harmonics that bracket -180 degrees (phase unwrapped along
    k); None when none do."""
    if len(pts) < 2:
        return None
    ph = np.unwrap([math.atan2(p.G.imag, p.G.real) for p in pts])
    ph = ph - 2 * math.pi * math.ceil(ph[0] / (2 * math.pi)) if ph[0] > 0 else ph
    for i in range(len(pts) - 1):
        if ph[i] >= -math.pi > ph[i + 1]:
            x0, x1 = math.log(pts[i].w), math.log(pts[i + 1].w)
            s = (-math.pi - ph[i]) / (ph[i + 1] - ph[i])
            lw = x0 + s * (x1 - x0)
            lm = math.log(pts[i].mag) + s * (math.log(pts[i + 1].mag) - math.log(pts[i].mag))
            wu = math.exp(lw)
            return UltimatePoint(
                math.exp(-lm),
                wu,
                f"interpolated in log w between harmonics {pts[i].k} and {pts[i + 1].k}",
            )
    return None


def ultimate_uncertainty(model: ModelFit, ult: UltimatePoint, H: Harmonics | None) -> UltimatePoint:
    """``ult`` with the standard errors and 95 % intervals of the exact ``Ku`` and ``wu``
    (``ult`` as it is when the model has no covariance).

    The delta method on the model's parameter covariance: the gradient of the model's phase
    crossover with respect to its parameters, by central differences.  When the crossover was
    corrected by the measured harmonic, that harmonic's own relative error is added (on the
    magnitude for ``Ku``; as a phase error, through the model's phase slope, for ``wu``).
    Normal quantiles: the fits rest on thousands of samples.
    """
    if model.covariance is None:
        return ult
    names = list(model.params)
    x = np.array([model.params[k] for k in names], float)
    C = np.array(model.covariance, float)

    def crossover(v: np.ndarray) -> tuple[float, float]:
        pl = _fit.model_plant(model.structure, dict(zip(names, v, strict=True)))
        if pl.gain < 0:
            pl = Plant(pl.num, pl.den, pl.delay, -pl.gain)
        return pl.ultimate()

    try:
        J = np.zeros((2, x.size))
        for i in range(x.size):
            h = 1e-6 * max(abs(x[i]), 1e-3 * float(np.max(np.abs(x))))
            up, dn = x.copy(), x.copy()
            up[i] += h
            dn[i] -= h
            J[:, i] = (np.array(crossover(up)) - np.array(crossover(dn))) / (2 * h)
    except ValueError:
        return ult
    V = J @ C @ J.T
    var_k, var_w = float(V[0, 0]), float(V[1, 1])
    corr = ult.correction
    if corr is not None and H is not None:
        near = next((p for p in H.points if p.k == corr.k), None)
        if near is not None and near.stderr > 0 and abs(near.G) > 0:
            rel = near.stderr / abs(near.G)
            var_k += (rel * ult.Ku) ** 2
            pl = _fit.model_plant(model.structure, model.params)
            w = ult.wu
            slope = (float(pl.phase(w * 1.001)) - float(pl.phase(w / 1.001))) / (w * 0.002)
            if slope != 0:
                var_w += (rel / slope) ** 2
    se_k, se_w = math.sqrt(max(var_k, 0.0)), math.sqrt(max(var_w, 0.0))
    from .estimate import log_interval

    how = "delta method on the parameter covariance of the model, the intervals in log space "
    how += "(Ku and wu are positive)"
    ku_ci = log_interval(ult.Ku, se_k, 1.96)
    wu_ci = log_interval(ult.wu, se_w, 1.96)
    if corr is not None and ult.model_Ku and ult.model_wu:
        # the model and the measured harmonic disagree by more than their errors (else no
        # correction): one of them is wrong and the data do not say which, so the interval
        # spans the model's own crossover with its interval too (on the 2.3-period test of
        # issue 31 the harmonic of the unsettled periods was 1 % off: the corrected Ku's
        # interval of +-0.35 % held the plant's in 2 of 10 seeds, the model's own point 0.1 %)
        own = (math.sqrt(max(V[0, 0], 0.0)), math.sqrt(max(V[1, 1], 0.0)))
        ku_ci = _union(ku_ci, log_interval(ult.model_Ku, own[0], 1.96))
        wu_ci = _union(wu_ci, log_interval(ult.model_wu, own[1], 1.96))
        how += "; spanning the model's own crossover too (the correction by the measured "
        how += "harmonic is larger than their errors: one of them is off)"
    return replace(
        ult,
        uncertainty=how,
        Ku_stderr=se_k,
        Ku_ci95=ku_ci,
        wu_stderr=se_w,
        wu_ci95=wu_ci,
    )


def _union(
    a: tuple[float, float] | None, b: tuple[float, float] | None
) -> tuple[float, float] | None:
    """The smallest interval holding both (None when either is undefined)."""
    if a is None or b is None:
        return None
    return (min(a[0], b[0]), max(a[1], b[1]))


#: an exact ultimate point whose 95 % interval is wider than this fraction either way is not
#: given as the ultimate point (warning ``ultimate-uncertain``)
ULTIMATE_MAX_REL_HALF_WIDTH = 0.5
#: ... and so is a crossing more than this fraction of the fundamental beyond the highest
#: harmonic used: the model extrapolated past the measured response (a crossing at 1.04 w0
#: with only k = 1 measured, on a log of y too coarse for k = 3, is 0.4 % from the truth; the
#: field case of issue 31 lay past its highest harmonic with a 95 % interval of [-56, 73])
ULTIMATE_EXTRAPOLATION = 0.25


def ultimate_doubt(ult: UltimatePoint, H: Harmonics | None) -> str | None:
    """Why ``ult`` cannot be given as the ultimate point, and which harmonics would settle
    it; None when it can.  Doubtful: a 95 % interval of ``Ku`` or ``wu`` wider than
    +-``ULTIMATE_MAX_REL_HALF_WIDTH`` (``1.96 stderr`` against the value), or a crossing more
    than ``ULTIMATE_EXTRAPOLATION w0`` beyond the highest harmonic used (the model extrapolated
    past the measured response)."""
    why = []
    for key, v, se in (("Ku", ult.Ku, ult.Ku_stderr), ("wu", ult.wu, ult.wu_stderr)):
        if se is not None and v > 0 and 1.96 * se > ULTIMATE_MAX_REL_HALF_WIDTH * v:
            why.append(f"its {key} is uncertain by +-{100 * 1.96 * se / v:.3g} % (95 %)")
    pts = list(H.points) if H is not None else []
    top = max(pts, key=lambda p: p.w) if pts else None
    w0 = H.w0 if H is not None else math.nan
    beyond = top is not None and ult.wu > top.w + ULTIMATE_EXTRAPOLATION * w0
    if beyond and top is not None:
        why.append(
            f"the crossing (wu {ult.wu:.4g} rad/s) lies beyond the highest harmonic used "
            f"(k = {top.k}, {top.w:.4g} rad/s): extrapolated"
        )
    if not why:
        return None
    return "; ".join(why) + "; " + _settling_harmonics(ult, H)


def _settling_harmonics(ult: UltimatePoint, H: Harmonics | None) -> str:
    """Which harmonics would settle the crossing: the two that bracket ``wu``, with what kept
    them out (and what would bring them in)."""
    if H is None or not H.w0 > 0:
        return "the harmonics next to the crossing would settle it (none were measured)"
    r = ult.wu / H.w0
    lo, hi = max(1, math.floor(r)), max(1, math.ceil(r))
    if hi == lo:
        hi = lo + 1
    skipped = dict(H.skipped)
    said = []
    for k in (lo, hi):
        why = skipped.get(k)
        if why is None:
            state = "used" if k in H.used else "not examined"
            said.append(f"k = {k} ({state})")
            continue
        cure = "more periods or less noise"
        if "input amplitude" in why:
            cure = "a biased relay (input or output bias) excites it"
        elif "samples of y" in why:
            cure = "a faster log of y"
        elif "interpolation" in why:
            cure = "a faster log of y, or more periods"
        said.append(f"k = {k} (skipped: {why}; {cure})")
    return (
        f"the crossing lies at {r:.3g} times the fundamental: the harmonics that bracket it, "
        + " and ".join(said)
        + ", measured with tight intervals would settle it"
    )


def _cycle_stats(
    t: np.ndarray, u: np.ndarray, y: np.ndarray, mid: float, noise: _LoggedNoise | None = None
) -> dict[str, float]:
    """Period, half peak-to-peak amplitude of y (as a log with ``noise`` would show it) and
    duty ratio of the last half of a test."""
    du = np.diff(u)
    up = t[1:][du > 0]
    dn = t[1:][du < 0]
    up = up[up >= mid]
    if up.size < 3:
        raise ValueError("the replayed loop does not oscillate")
    P, A, S, duty = [], [], [], []
    for a, b in zip(up[:-1], up[1:], strict=True):
        d = dn[(dn > a) & (dn < b)]
        if d.size != 1:
            continue
        seg = y[(t >= a) & (t <= b)]
        P.append(b - a)
        amp, sd = noise.half_ptp(seg) if noise is not None else (0.5 * float(np.ptp(seg)), 0.0)
        A.append(amp)
        S.append(sd)
        duty.append((d[0] - a) / (b - a))
    if not P:
        raise ValueError("the replayed loop has no clean period")
    return {
        "period": float(np.mean(P)),
        "amplitude": float(np.mean(A)),
        "duty": float(np.mean(duty)),
        "amplitude_sd": float(np.sqrt(np.mean(np.square(S)))),
    }


@dataclass(frozen=True)
class _LoggedNoise:
    """The log's view of a replayed ``y``: sampled every ``every``-th scan of the replay with
    Gaussian noise of ``std`` [y] (the test's).  The half peak-to-peak of a noisy log is
    biased upward (by 5-7 % at a noise-to-signal ratio of 4 % and 200 samples a period);
    compared with the noise-free replay it made right models miss the amplitude."""

    std: float
    every: int = 1
    draws: int = 64

    def half_ptp(self, seg: np.ndarray) -> tuple[float, float]:
        """The expected half peak-to-peak of ``seg`` as logged and its standard deviation
        from period to period (a fixed seed: reproducible)."""
        seg = seg[:: max(1, self.every)]
        if not self.std > 0 or seg.size < 2:
            return (0.5 * float(np.ptp(seg)) if seg.size else math.nan), 0.0
        rng = np.random.default_rng(0)
        noisy = seg + self.std * rng.standard_normal((self.draws, seg.size))
        half = 0.5 * np.ptp(noisy, axis=1)
        return float(np.mean(half)), float(np.std(half))


def _logged_noise(rec: Recording, test: RelayTest, ts: float) -> _LoggedNoise:
    """How the log samples the replay: the test's noise and the log's interval of ``y`` (a
    compressed or on-change ``y``: as replayed, its amplitude read between its kept values)."""
    samp = test.sampling
    sy = samp.signals.get("y") if samp is not None else None
    if sy is not None and not sy.regular:
        return _LoggedNoise(0.0)
    ty = rec.y.window(test.start, test.end).t
    dt = float(np.median(np.diff(ty))) if ty.size > 1 else ts
    return _LoggedNoise(float(test.noise_std or 0.0), max(1, int(round(dt / ts))))


def _replay_scans(rec: Recording, test: RelayTest, pu: float) -> list[tuple[float, str]]:
    """The scans [s] the replay may act at, with how each was found.  ``--scan-time``: that
    scan alone ("given").  A scan the log shows -- an archive's grid, or the interval of ``u``
    logged at the scan -- is the relay's or a multiple of it (a log of every n-th scan): it,
    its half and quarter, and 500 actions a period ("grid", "log interval", "... / n",
    "fine").  Unknown (a coarse or on-change log of ``u``): 500 actions a period ("unknown"),
    and the log interval of a regular ``u``.  A scan of more than a tenth of the period is no
    relay's that gives a usable test."""
    if not pu > 0:
        raise ValueError("no time base to replay on")
    samp = test.sampling
    scan = samp.scan_s if samp is not None else None
    if scan is not None and str(samp.scan_source).startswith("user") and scan <= pu / 10:
        return [(float(scan), "given")]
    u_regular = samp is None or samp.signals["u"].regular
    dt_u = float(np.median(np.diff(rec.u.t))) if rec.u.t.size > 1 else math.nan
    out: list[tuple[float, str]] = []
    if scan is not None and scan > 0:
        out += [(scan / n, "grid" + (f" / {n}" if n > 1 else "")) for n in (1, 2, 4)]
        out.append((pu / 500, "fine"))
    elif test.switch_source == "logged" and u_regular and dt_u > 0:
        out += [(dt_u / n, "log interval" + (f" / {n}" if n > 1 else "")) for n in (1, 2, 4)]
        out.append((pu / 500, "fine"))
    else:
        out.append((pu / 500, "unknown"))
        if u_regular and dt_u > 0:
            out.append((dt_u, "log interval"))
    kept = [
        (ts * max(1, math.floor(pu / (MAX_REPLAY_SCANS * ts))), src)
        for ts, src in out
        if 0 < ts <= pu / 10
    ]
    return kept or [(pu / 500, "unknown")]


#: the replay acts at the controller's scan up to this many scans a period (then at a
#: multiple of it: a switch comes late by at most 0.05 % of a period)
MAX_REPLAY_SCANS = 2000


def _replay_relay(rec: Recording, test: RelayTest, model: ModelFit | None) -> Any:
    """The test's relay as the simulator takes it (setpoint ``y0``): the switching level moved
    by the setpoint's offset and by a fitted offset of ``y``."""
    from .simulate import Relay

    sp_off = 0.0
    if rec.sp is not None and rec.sp.t.size:
        sp_off = float(np.median(rec.sp.window(test.start, test.end).values)) - test.y0
    if model is not None:
        # a fit with an offset of y (no steady baseline: y0 a guess) replays about its own
        # rest point: its curve is y0 + offset + G (u - u0), so the levels of e move by it
        sp_off -= float((model.fit_quality or {}).get("y_offset") or 0.0)
    return Relay(
        h=test.h,
        delta_i=test.delta_i - test.action * sp_off,
        delta_o=test.delta_o,
        hysteresis=max(test.hysteresis, 0.0),  # a coarse log can leave it a little below 0
    )


def _logged_switches(test: RelayTest) -> tuple[np.ndarray, bool]:
    """The switch instants after the step into the test, in time order, and whether ``u``
    went high at that step."""
    eps = 1e-9 * max(1.0, abs(test.start))
    up = np.asarray(test.switches_up, float)
    dn = np.asarray(test.switches_down, float)
    up, dn = up[up > test.start + eps], dn[dn > test.start + eps]
    first_high = bool(dn.size and (not up.size or dn[0] < up[0]))
    return np.sort(np.r_[up, dn]), first_high


def _against_log(
    test: RelayTest,
    t: np.ndarray,
    u: np.ndarray,
    y: np.ndarray,
    logged: np.ndarray,
    noise: _LoggedNoise,
) -> tuple[dict[str, float], dict[str, float], float, int]:
    """A short test's replay from the step into it (``t`` from 0 at ``test.start``) against
    the log: the means over the logged periods of the replay's period length, duty and half
    peak-to-peak of ``y`` (the same periods by switch count), the log's length and duty, the
    largest distance of a replayed switch from the logged one [fraction of the mean period] up
    to the last period's end, and the number of periods compared."""
    du = np.diff(u)
    rs = t[1:][du != 0] + test.start
    got: dict[str, list[float]] = {"period": [], "amplitude": [], "duty": [], "amplitude_sd": []}
    last = 0
    for p in test.periods:
        i0 = int(np.argmin(np.abs(logged - p.start)))
        if i0 + 2 >= rs.size or i0 + 2 >= logged.size:
            raise ValueError(
                f"the replayed loop stops switching after {rs.size} of the log's "
                f"{logged.size} switches"
            )
        a, m, b = rs[i0 : i0 + 3]
        got["period"].append(b - a)
        got["duty"].append(((m - a) if p.rising_first else (b - m)) / (b - a))
        seg = y[(t + test.start >= a) & (t + test.start <= b)]
        amp, sd = noise.half_ptp(seg)
        got["amplitude"].append(amp)
        got["amplitude_sd"].append(sd)
        last = max(last, i0 + 2)
    pm = float(np.mean([p.length for p in test.periods]))
    worst = float(np.max(np.abs(rs[: last + 1] - logged[: last + 1]))) / pm
    meas = {"period": pm, "duty": float(np.mean([p.duty for p in test.periods]))}
    out = {k: float(np.mean(v)) for k, v in got.items()}
    out["amplitude_sd"] = float(np.sqrt(np.mean(np.square(got["amplitude_sd"]))))
    return out, meas, worst, len(test.periods)


def _loop(
    plant: Plant,
    model: ModelFit | None,
    relay: Any,
    test: RelayTest,
    dur: float,
    ts: float,
    first_high: bool | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t, u, y)`` of the relay loop on the model (a half-cycle at a time) or the plant."""
    from .simulate import relay_loop, simulate

    kw: dict[str, Any] = {
        "duration": dur,
        "scan_time": ts,
        "u0": test.u0,
        "y0": test.y0,
        "action": test.action,
    }
    if model is not None and model.structure in _fit.STRUCTURES:
        x = [float(model.params[k]) for k in _fit.STRUCTURES[model.structure]]
        return relay_loop(model.structure, x, relay, first_high=first_high, **kw)
    sim = simulate(plant, relay, **kw)
    return sim.t, sim.u, sim.y


def replay(
    rec: Recording,
    test: RelayTest,
    estimates: Mapping[str, Estimate],
    plant: Plant,
    model: ModelFit | None = None,
    *,
    tolerance: float = 0.05,
) -> Replay:
    """Re-simulate the relay test on ``plant`` and compare it with the measured one.

    Returns the measured and replayed :class:`~relayid.results.Oscillation` (``period`` [s],
    ``amplitude`` [y], ``duty``: fraction of the period with ``u`` high), their relative
    errors and ``scan_time_s``, the scan the relay acted at: the one given, else the first of
    the scans the log allows (:func:`_replay_scans`: the log's own first) at which the replay
    passes within ``tolerance`` (:meth:`~relayid.results.Replay.passes`), or the closest
    (``scan_source`` says which); a multiple of it beyond 2000 scans a period.
    ``compared``: "settled cycle" -- the last half of a replay over the test's length (at most
    30 periods) when it holds three rising switches -- or, for a test too short for that,
    "logged periods": the replay from the step into the test, at the log's first level, over
    the test's length, against the log's own periods (their length, duty and amplitude) and
    switch instants (``switch_rel_error``).  The replayed amplitude is as the log would show
    it: sampled at the log's interval, with the test's noise.  ``model``: the fit ``plant`` is
    made of, whose structure is replayed a half-cycle at a time
    (:func:`relayid.simulate.relay_loop`, the same scans and switches as ``simulate``).
    """
    pu = float(np.mean([p.length for p in test.periods]))
    best: Replay | None = None
    first_err: ValueError | None = None
    for ts, source in _replay_scans(rec, test, pu):
        try:
            rp = _replay_at(rec, test, estimates, plant, model, ts, source)
        except ValueError as err:
            first_err = first_err or err
            continue
        if rp.passes(tolerance, EVIDENCE_CAP):
            return rp  # the first scan the log allows that the model replays at
        w, wb = rp.worst_rel_error(), best.worst_rel_error() if best is not None else None
        if best is None or (w is not None and (wb is None or w < wb)):
            best = rp
    if best is None:
        raise first_err or ValueError("no time base to replay on")
    return best


def _replay_at(
    rec: Recording,
    test: RelayTest,
    estimates: Mapping[str, Estimate],
    plant: Plant,
    model: ModelFit | None,
    ts: float,
    scan_source: str,
) -> Replay:
    """The replay of :func:`replay` at the scan ``ts`` [s]."""
    ps = test.periods
    pu = float(np.mean([p.length for p in ps]))
    length = test.end - test.start
    dur = min(length, 30 * pu)
    relay = _replay_relay(rec, test, model)
    meas = {
        "period": pu,
        "amplitude": float(estimates["a"].value) if "a" in estimates else math.nan,
        "duty": float(np.mean([p.duty for p in ps])),
    }
    noise = _logged_noise(rec, test, ts)
    t_r, u_r, y_r = _loop(plant, model, relay, test, dur, ts)
    compared, n_cmp, sw = "settled cycle", None, None
    try:
        got = _cycle_stats(t_r, u_r, y_r, 0.5 * dur, noise)
    except ValueError:
        # (from rest: the log's first periods are a replay's only with its baseline)
        if not test.has_baseline or model is None or model.structure not in _fit.STRUCTURES:
            raise
        logged, first_high = _logged_switches(test)
        t_r, u_r, y_r = _loop(plant, model, relay, test, length + ts, ts, first_high)
        got, m2, sw, n_cmp = _against_log(test, t_r, u_r, y_r, logged, noise)
        meas.update(m2)
        compared = "logged periods"
    rel = {k: _num((got[k] - meas[k]) / meas[k]) if meas[k] else None for k in meas}
    # the measured amplitude is a mean over the test's periods, each with the noise's spread
    amp_sd = got["amplitude_sd"] / math.sqrt(len(ps)) / got["amplitude"] if got["amplitude"] else 0
    return Replay(
        measured=Oscillation(*(_num(meas[k]) for k in ("period", "amplitude", "duty"))),
        replayed=Oscillation(*(_num(got[k]) for k in ("period", "amplitude", "duty"))),
        rel_error=Oscillation(rel["period"], rel["amplitude"], rel["duty"]),
        scan_time_s=ts,
        scan_source=scan_source,
        compared=compared,
        n_periods=n_cmp,
        switch_rel_error=_num(sw),
        amplitude_rel_sd=_num(amp_sd) or None,
    )
