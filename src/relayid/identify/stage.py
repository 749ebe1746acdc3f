"""The identify stage (:func:`identify`) and its steps (:class:`_Steps`): harmonics,
frequency and output-error fits, the model choice, ultimate point, replay and tuning."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import fit as _fit
from ..errors import FitError
from ..harmonics import Harmonics, harmonics
from ..plant import Plant
from ..records import Estimate, ModelFit, Recording, RelayTest, TestWindow, Warning_
from ..results import (
    Recommendation,
    Replay,
    Trust,
    TrustCheck,
    Tuning,
    UltimatePoint,
)
from .choice import EVIDENCE_CAP, _candidates, _paper_check, _trust
from .fits import (
    MISFIT_RMS,
    NESTS,
    _fit_order,
    _fits_down_to,
    _instant_uncertainty,
    _kp_with_stderr,
    _level_starts,
    _nested_down,
    _no_rest_before,
    _rms,
    _settling_time,
    fit_start,
    periodic_lead,
)
from .options import Identification, IdentifyOptions
from .replays import replay
from .ultimate import ultimate_doubt, ultimate_point, ultimate_uncertainty

if TYPE_CHECKING:
    from ..estimate import Estimates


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
        candidate, joint = _hand_over(_candidates(oe, freq, opts), oe, out.nested)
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
    candidate, joint = _hand_over(candidates, oe, out.nested)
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
        #: structures held as fitting no better than the one they nest (``NESTED_RMS``), by
        #: that one: the second analysis gives them its joint covariance (:func:`_hand_over`)
        self.nested: dict[str, str] = {}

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
        from ..switching import switch_events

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
        given starts, and not warm-started in the second analysis (:attr:`held`).  So is a
        structure whose held fits were no better than those of the one it nests, fitted after
        it, when that one reached the noise (:data:`NESTED_RMS`: the SOPDT of an FOPDT test).

        (A SOPDT whose held fits were no better than an FOPDT's that reached the noise, its
        joint fit started from the FOPDT's parameters and fitted instants, took 27 and 35
        evaluations on ``bench_per_test.py``'s FOPDT tests against 27 and 60 from its level
        starts, and moved its own fit, the prior's centre moved: not done.)
        """
        fitted: dict[str, ModelFit] = {}
        down: dict[str, float] = {}  # the held rms of the structures fitted down to the noise
        floor = max(2.0 * self.test.noise_std, 1e-3 * data.scale)
        for level_rms, st, starts, given in _fit_order(plan):
            held = math.isfinite(level_rms) and level_rms > MISFIT_RMS * min(
                down.values(), default=math.inf
            )
            if _nested_down(st, level_rms, down):
                self.nested[st] = NESTS[st]
                held = True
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
        from ..tuning import tuning_table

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
    candidates: list[tuple[ModelFit, str]],
    oe: Mapping[str, ModelFit],
    nested: Mapping[str, str] | None = None,
) -> tuple[ModelFit | None, dict[str, Any] | None]:
    """For relayid.analyze's second analysis of a coarse log: the best-scoring output-error
    model (trusted or not: the second analysis has the last word) with its instants, and the
    covariances of the joint fits of models and instants (None: no joint fit).  A structure
    held as no better than the one it nests (``nested``: by that one) gets that one's joint
    covariance for the parameters they share, its own (held) for the rest
    (:func:`_nested_covariance`)."""
    first = next((c for c, _r in candidates if c.method == "output-error"), None)
    joint: dict[str, Any] = {
        st: m.covariance for st, m in oe.items() if m.instants is not None and m.covariance
    }
    for st, inner in (nested or {}).items():
        if st in oe and inner in joint and st not in joint and oe[st].covariance is not None:
            joint[st] = _nested_covariance(oe[st], oe[inner], joint[inner])
            joint[f"{st}:from"] = inner  # (for fit_quality.covariance's note)
    return first, joint or None


def _nested_covariance(m: ModelFit, inner: ModelFit, inner_cov: Any) -> Any:
    """The covariance of ``m`` (the SOPDT at its bound: the FOPDT ``inner``) with
    ``inner_cov`` (the joint fit's) for the parameters the two share -- the FOPDT's ``tau`` is
    the SOPDT's larger lag ``tau1``, and the offset of ``y`` where both fitted one -- and
    ``m``'s own variance for the rest (no cross terms).  (The SOPDT's own joint fits on
    ``bench_per_test.py``'s two FOPDT tests went to ``tau2`` 1.5e-5 and 9e-8 s with ``Kp``
    intervals within 1 % of the FOPDT's.)"""
    own = np.array(m.covariance, float)
    cin = np.array(inner_cov, float)
    names = [("tau1" if k == "tau" else k) for k in inner.params]
    mine = list(m.params)
    extra = own.shape[0] - len(mine)  # (the offset's row, last)
    if extra != cin.shape[0] - len(names) or not set(names) <= set(mine):
        return own
    idx = [mine.index(k) for k in names] + [len(mine) + i for i in range(extra)]
    out = np.diag(np.diag(own))
    out[np.ix_(idx, idx)] = cin
    return out.tolist()
