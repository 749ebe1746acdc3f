"""Writing: each result record (:mod:`relayid.results`) and each record of
:mod:`relayid.records`, :mod:`relayid.harmonics` and :mod:`relayid.sampling` as the schema's
object (``*_json``; non-finite numbers written as null)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from ..._json import finite_or_none as _num
from ...records import Estimate, ModelFit, RejectedPeriod, RejectedTest, Warning_
from ...results import (
    BaselineSensitivity,
    Drift,
    NoiseLevel,
    Oscillation,
    PaperCheck,
    Recommendation,
    Replay,
    Trust,
    TrustCheck,
    Tuning,
    TuningSetting,
    UltimatePoint,
)

if TYPE_CHECKING:
    from ...harmonics import FrequencyPoint, Harmonics
    from ...identify import Identification
    from ...quality import Diagnosis
    from ...sampling import Sampling, SignalSampling

#: the units block of ``replay``
_REPLAY_UNITS = {"period": "s", "amplitude": "y", "duty": "fraction of the period u is high"}


# -- writing ------------------------------------------------------------------------------


def oscillation_json(o: Oscillation) -> dict[str, Any]:
    return {"period": _num(o.period), "amplitude": _num(o.amplitude), "duty": _num(o.duty)}


def replay_json(r: Replay) -> dict[str, Any]:
    out: dict[str, Any] = {
        "measured": oscillation_json(r.measured),
        "replayed": oscillation_json(r.replayed),
        "rel_error": oscillation_json(r.rel_error),
        "scan_time_s": r.scan_time_s,
    }
    # (added in issue 31; absent where not known, as in a report of an older relayid)
    extra = {
        "scan_source": r.scan_source,
        "compared": r.compared,
        "n_periods": r.n_periods,
        "switch_rel_error": _num(r.switch_rel_error),
        "amplitude_rel_sd": _num(r.amplitude_rel_sd),
    }
    out.update({k: v for k, v in extra.items() if v is not None})
    out["units"] = dict(_REPLAY_UNITS)
    return out


def trust_check_json(c: TrustCheck) -> dict[str, Any]:
    rep: dict[str, Any] = {"ok": c.replay_ok}
    if c.replay_checked:
        rep["worst_rel_error"] = c.replay_worst_rel_error
    if c.replay_amplitude_tolerance is not None:
        rep["amplitude_tolerance"] = _num(c.replay_amplitude_tolerance)
    fund: dict[str, Any] = {"ok": c.fundamental_ok}
    if c.fundamental_k is not None:
        fund.update(k=c.fundamental_k, rel_error=_num(c.fundamental_rel_error))
    if c.fundamental_tolerance is not None:
        fund["tolerance"] = _num(c.fundamental_tolerance)
    out: dict[str, Any] = {
        "structure": c.structure,
        "method": c.method,
        "replay": rep,
        "fundamental": fund,
        "trusted": c.trusted,
        "reason": c.reason,
    }
    if c.gain_ok is not None:
        out["gain"] = {
            "ok": c.gain_ok,
            "rel_error": _num(c.gain_rel_error),
            "tolerance": _num(c.gain_tolerance),
        }
    return out


def trust_json(t: Trust) -> dict[str, Any]:
    out: dict[str, Any] = {
        "trusted": t.trusted,
        "criteria": t.criteria,
        "candidates": [trust_check_json(c) for c in t.candidates],
    }
    if t.reason is not None:
        out["reason"] = t.reason
    return out


def paper_check_json(p: PaperCheck) -> dict[str, Any]:
    out: dict[str, Any] = {"method": p.method}
    if p.error is not None:
        out["error"] = p.error
        return out
    out["D_calculated_s"] = _num(p.D_calculated_s)
    out["D_observed_s"] = _num(p.D_observed_s)
    if p.ratio is not None:
        out["ratio"] = _num(p.ratio)
        out["consistent"] = p.consistent
    return out


def recommendation_json(r: Recommendation) -> dict[str, Any]:
    return {
        "structure": r.structure,
        "method": r.method,
        "params": {k: _num(v) for k, v in r.params.items()},
        "units": dict(r.units),
        "reason": r.reason,
        "criterion": r.criterion,
        "scores": {k: _num(v) for k, v in r.scores.items()},
        "paper_check": paper_check_json(r.paper_check) if r.paper_check is not None else None,
    }


def ultimate_json(u: UltimatePoint) -> dict[str, Any]:
    out: dict[str, Any] = {"Ku": u.Ku, "wu": u.wu, "Pu_s": u.Pu_s, "method": u.method}
    if u.correction is not None:
        c = u.correction
        out["correction"] = {"k": c.k, "mag_ratio": c.mag_ratio, "phase_deg": c.phase_deg}
    if u.model_Ku is not None:
        out["model_Ku"] = u.model_Ku
        out["model_wu"] = u.model_wu
    if u.uncertainty is not None:
        out["uncertainty"] = u.uncertainty
        for key, se, ci in (("Ku", u.Ku_stderr, u.Ku_ci95), ("wu", u.wu_stderr, u.wu_ci95)):
            out[f"{key}_stderr"] = se
            out[f"{key}_ci95"] = list(ci) if ci is not None else None
    return out


def _setting_json(s: TuningSetting) -> dict[str, Any]:
    return {
        "rule": s.rule,
        "controller": s.controller,
        "source": s.source,
        "Kc": s.Kc,
        "Ti_s": s.Ti_s,
        "Td_s": s.Td_s,
        "gain_margin": _num(s.gain_margin),
        "phase_margin_deg": _num(s.phase_margin_deg),
        "Ms": _num(s.Ms),
        "wc_rad_s": _num(s.wc_rad_s),
        "w180_rad_s": _num(s.w180_rad_s),
        "stable": s.stable,
        "note": s.note,
        "Kc_pct": _num(s.Kc_pct) if s.Kc_pct is not None else None,
    }


def tuning_json(t: Tuning) -> dict[str, Any]:
    return {
        "model": {"structure": t.model[0], "method": t.model[1]} if t.model else None,
        "ultimate_point": t.ultimate_point,
        "form": t.form,
        "derivative_filter_N": t.derivative_filter_N,
        "form_name": t.form_name,
        "pv_range": list(t.pv_range) if t.pv_range is not None else None,
        "op_range": list(t.op_range) if t.op_range is not None else None,
        "op_range_source": t.op_range_source,
        "settings": [_setting_json(s) for s in t.settings],
    }


def harmonics_json(H: Harmonics) -> dict[str, Any]:
    """The ``harmonics`` summary (the points themselves are ``frequency_response``)."""
    return {
        "w0_rad_s": H.w0,
        "n_periods": H.n_periods,
        "used": H.used,
        "skipped": [{"k": k, "reason": r} for k, r in H.skipped],
        "method": "Fourier coefficients of u (step-hold, exact) and y (linear between "
        "samples) over each settled period; G = Y_k/U_k, stderr from the period-to-period "
        "scatter",
    }


def noise_json(n: NoiseLevel) -> dict[str, Any]:
    out: dict[str, Any] = {
        "std": _num(n.std),
        "source": n.source,
        "noise_to_signal": _num(n.noise_to_signal),
    }
    if n.rounding_std is not None:
        out["rounding_std"] = n.rounding_std
    for name in ("baseline_std", "in_test_std", "synchronous_std", "amplitude_bias"):
        v = getattr(n, name)
        if v is not None:
            out[name] = _num(v)
    return out


def drift_json(d: Drift) -> dict[str, Any]:
    out: dict[str, Any] = {
        "rate_per_s": _num(d.rate_per_s),
        "stderr_per_s": _num(d.stderr_per_s),
        "over_test": _num(d.over_test),
        "t_statistic": _num(d.t_statistic),
        "kind": d.kind,
    }
    if d.kind == "step":
        out.update(step_at_s=d.step_at_s, step=d.step)
    elif d.kind == "linear":
        out["start_s"] = d.start_s
    if d.rate_per_s_least_squares is not None:
        out["rate_per_s_least_squares"] = d.rate_per_s_least_squares
        out["stderr_per_s_least_squares"] = d.stderr_per_s_least_squares
    return out


def diagnosis_json(diag: Diagnosis) -> dict[str, Any]:
    """The keys of a ``tests[]`` entry the diagnose stage fills."""
    out: dict[str, Any] = {"noise": noise_json(diag.noise)}
    if diag.drift is not None:
        out["drift"] = drift_json(diag.drift)
    if diag.baseline_sensitivity is not None:
        out["baseline_sensitivity"] = baseline_sensitivity_json(diag.baseline_sensitivity)
    return out


def identification_json(ident: Identification) -> dict[str, Any]:
    """The keys of a ``tests[]`` entry the identify stage fills (absent where it found no
    such part; ``recommended`` null when no model passed the checks)."""
    out: dict[str, Any] = {}
    H = ident.harmonics
    if H is not None:
        out["harmonics"] = harmonics_json(H)
        out["frequency_response"] = [frequency_point_json(p) for p in H.points]
    if ident.trust is not None:
        out["recommended"] = (
            recommendation_json(ident.recommended) if ident.recommended is not None else None
        )
        if ident.recommended is not None and ident.replay is not None:
            out["replay"] = replay_json(ident.replay)
        out["trust"] = trust_json(ident.trust)
    if ident.ultimate is not None:
        out["ultimate"] = ultimate_json(ident.ultimate)
    if ident.tuning is not None:
        out["tuning"] = tuning_json(ident.tuning)
    return out


# -- the records of relayid.records, harmonics and sampling (they know no JSON: these write them)


def warning_json(x: Warning_) -> dict[str, str]:
    """A warning: its stable ``code`` and its message."""
    return {"code": x.code, "message": x.message}


def rejected_period_json(x: RejectedPeriod) -> dict[str, Any]:
    """A period left out of the estimates, and why."""
    return {
        "index": x.index,
        "start_s": x.start,
        "end_s": x.end,
        "reason": x.reason,
    }


def rejected_test_json(x: RejectedTest) -> dict[str, Any]:
    """A stretch of relay-like activity that was not analysed (``rejected_tests[]``, without
    its absolute times)."""
    return {
        "test": x.index,
        "start_s": x.start,
        "end_s": x.end,
        "transitions": x.transitions,
        "reason": x.reason,
    }


def estimate_json(x: Estimate) -> dict[str, Any]:
    """An estimate: an estimate over periods always says its interval, null where it is
    undefined (one period, an undefined formula), never made up."""
    d: dict[str, Any] = {"value": _num(x.value), "unit": x.unit, "method": x.method}
    if x.n_periods is not None:
        d["n_periods"] = x.n_periods
    # an estimate over periods always says its interval: null where it is undefined (one
    # period, an undefined formula), never made up
    if x.ci95 is not None:
        d["ci95"] = [_num(x.ci95[0]), _num(x.ci95[1])]
    elif x.n_periods is not None:
        d["ci95"] = None
    if x.stderr is not None:
        d["stderr"] = _num(x.stderr)
    elif x.n_periods is not None:
        d["stderr"] = None
    if x.switch_instants is not None:
        d["switch_instants"] = dict(x.switch_instants)
    return d


def fit_json(x: ModelFit) -> dict[str, Any]:
    """A fitted model (``tests[].models[]``; its covariance and fitted instants stay out)."""
    d: dict[str, Any] = {
        "structure": x.structure,
        "method": x.method,
        "params": {k: _num(v) for k, v in x.params.items()},
        "units": dict(x.units),
    }
    if x.stderr is not None:
        d["stderr"] = {k: _num(v) for k, v in x.stderr.items()}
    if x.ci95 is not None:
        d["ci95"] = {k: [_num(lo), _num(hi)] for k, (lo, hi) in x.ci95.items()}
    if x.fit_quality is not None:
        d["fit_quality"] = dict(x.fit_quality)
    if x.checks is not None:
        d["checks"] = {k: _num(v) if isinstance(v, float) else v for k, v in x.checks.items()}
    return d


def frequency_point_json(x: FrequencyPoint) -> dict[str, float | int | None]:
    """A measured point of the frequency response (``tests[].frequency_response[]``)."""
    return {
        "k": x.k,
        "w": _num(x.w),
        "re": _num(x.G.real),
        "im": _num(x.G.imag),
        "mag": _num(x.mag),
        "phase_deg": _num(x.phase_deg),
        "stderr": _num(x.stderr),
        **({"interpolation_error": _num(x.interp_error)} if x.interp_error else {}),
    }


def signal_sampling_json(x: SignalSampling) -> dict[str, Any]:
    """One signal's sampling (``source.sampling.u`` ...)."""
    return {
        "kind": x.kind,
        "samples": x.n,
        "interval_s": _num(x.interval_s),
        "mean_interval_s": _num(x.mean_interval_s),
        "max_interval_s": _num(x.max_interval_s),
        "grid_s": _num(x.grid_s),
    }


def sampling_json(x: Sampling) -> dict[str, Any]:
    """The sampling of the signals (``source.sampling``, ``tests[].sampling``)."""
    return {
        **{k: signal_sampling_json(v) for k, v in x.signals.items()},
        "grid_s": _num(x.grid_s),
        "scan_s": _num(x.scan_s),
        "scan_source": x.scan_source,
    }


def baseline_sensitivity_json(b: BaselineSensitivity) -> dict[str, Any]:
    return {
        "dKp_dy0": _num(b.dKp_dy0),
        "dKp_du0": _num(b.dKp_du0),
        "y0_stderr": _num(b.y0_stderr),
        "u0_stderr": _num(b.u0_stderr),
        "reference": b.reference,
    }
