"""Reading: the records back from a parsed report of any ``relayid.report/`` version
(``*_of``; a null read back is None, or NaN for a record's missing number; unknown keys are
ignored, absent optional ones are None)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from ...records import Estimate, ModelFit, RejectedTest, Warning_
from ...results import (
    BaselineSensitivity,
    Correction,
    Drift,
    NoiseLevel,
    Oscillation,
    PaperCheck,
    PeriodBounds,
    Recommendation,
    RelaySettings,
    Replay,
    ReportSource,
    ResponsePoint,
    TestSpan,
    Trust,
    TrustCheck,
    Tuning,
    TuningSetting,
    UltimatePoint,
)

Json = Mapping[str, Any]


def _pair(v: Any) -> tuple[float, float] | None:
    """A two-number list as a tuple, a null end as NaN (None: absent or null)."""
    if not isinstance(v, Sequence) or isinstance(v, str) or len(v) != 2:
        return None
    return _number(v[0]), _number(v[1])


def _float(v: Any) -> float | None:
    return None if v is None else float(v)


def _number(v: Any) -> float:
    """A number of the report as a float, a null as NaN (the record's missing number)."""
    return float("nan") if v is None else float(v)


# -- reading ------------------------------------------------------------------------------


def span_of(d: Json) -> TestSpan:
    return TestSpan(float(d["start_s"]), float(d["end_s"]), d.get("start_time"), d.get("end_time"))


def relay_of(d: Json) -> RelaySettings:
    span = _pair(d.get("baseline_span_s"))
    return RelaySettings(
        kind=str(d.get("kind")),
        h=float(d["h"]),
        u0=float(d["u0"]),
        y0=float(d["y0"]),
        u_high=float(d["u_high"]),
        u_low=float(d["u_low"]),
        action=str(d.get("action", "reverse")),
        delta_i=float(d.get("delta_i") or 0.0),
        delta_o=float(d.get("delta_o") or 0.0),
        hysteresis=float(d.get("hysteresis") or 0.0),
        baseline_source=d.get("baseline_source"),
        baseline_span_s=span,
        noise_std=_float(d.get("noise_std")),
    )


def periods_of(d: Json) -> PeriodBounds:
    bounds = tuple((float(a), float(b)) for a, b in d.get("bounds_s") or [])
    return PeriodBounds(
        count=int(d.get("count", len(bounds))),
        bounds_s=bounds,
        indices=tuple(int(i) for i in d.get("indices") or []),
        starts_on=d.get("starts_on"),
        rejected=tuple(
            (int(r["index"]), float(r["start_s"]), float(r["end_s"]), str(r["reason"]))
            for r in d.get("rejected") or []
        ),
        switches_up_s=tuple(float(x) for x in d.get("switches_up_s") or []),
        switches_down_s=tuple(float(x) for x in d.get("switches_down_s") or []),
    )


def estimate_of(d: Json) -> Estimate:
    """An estimate (its value NaN where the report has null)."""
    v = d.get("value")
    return Estimate(
        value=_number(v),
        unit=str(d.get("unit", "")),
        method=str(d.get("method", "")),
        n_periods=d.get("n_periods"),
        ci95=_pair(d.get("ci95")),
        stderr=_float(d.get("stderr")),
    )


def fit_of(d: Json) -> ModelFit:
    """A fitted model of ``tests[].models`` (its covariance is not in the report)."""
    ci = d.get("ci95")
    return ModelFit(
        structure=str(d["structure"]),
        method=str(d["method"]),
        params={k: _number(v) for k, v in (d.get("params") or {}).items()},
        units=dict(d.get("units") or {}),
        stderr={k: _number(v) for k, v in d["stderr"].items()}
        if d.get("stderr") is not None
        else None,
        fit_quality=dict(d["fit_quality"]) if d.get("fit_quality") is not None else None,
        checks=dict(d["checks"]) if d.get("checks") is not None else None,
        ci95={k: p for k, v in ci.items() if (p := _pair(v)) is not None}
        if ci is not None
        else None,
    )


def response_point_of(d: Json) -> ResponsePoint:
    return ResponsePoint(
        k=int(d["k"]),
        w=float(d["w"]),
        G=complex(float(d["re"]), float(d["im"])),
        stderr=_float(d.get("stderr")),
        interpolation_error=float(d.get("interpolation_error") or 0.0),
    )


def source_of(d: Json) -> ReportSource:
    return ReportSource(
        path=d.get("path"),
        format=d.get("format"),
        sha256=d.get("sha256"),
        signals={str(k): v for k, v in (d.get("signals") or {}).items()},
        epoch=d.get("epoch"),
        samples={str(k): int(v) for k, v in (d.get("samples") or {}).items()},
        timezone=d.get("timezone"),
    )


def rejected_test_of(d: Json) -> RejectedTest:
    return RejectedTest(
        index=int(d.get("test", -1)),
        start=float(d["start_s"]),
        end=float(d["end_s"]),
        transitions=int(d.get("transitions") or 0),
        reason=str(d.get("reason", "")),
        start_time=d.get("start_time"),
    )


def warning_of(d: Json) -> Warning_:
    return Warning_(str(d.get("code")), str(d.get("message")))


def _oscillation_of(d: Json | None) -> Oscillation:
    d = d or {}
    return Oscillation(_float(d.get("period")), _float(d.get("amplitude")), _float(d.get("duty")))


def replay_of(d: Json) -> Replay:
    return Replay(
        measured=_oscillation_of(d.get("measured")),
        replayed=_oscillation_of(d.get("replayed")),
        rel_error=_oscillation_of(d.get("rel_error")),
        scan_time_s=float(d.get("scan_time_s") or 0.0),
        scan_source=d.get("scan_source"),
        compared=d.get("compared"),
        n_periods=d.get("n_periods"),
        switch_rel_error=_float(d.get("switch_rel_error")),
        amplitude_rel_sd=_float(d.get("amplitude_rel_sd")),
    )


def _trust_check_of(d: Json) -> TrustCheck:
    rep, fund = d.get("replay") or {}, d.get("fundamental") or {}
    gain = d.get("gain")
    return TrustCheck(
        structure=str(d.get("structure")),
        method=str(d.get("method")),
        trusted=bool(d.get("trusted")),
        reason=str(d.get("reason", "")),
        replay_ok=bool(rep.get("ok")),
        replay_worst_rel_error=_float(rep.get("worst_rel_error")),
        replay_checked="worst_rel_error" in rep,
        fundamental_ok=bool(fund.get("ok")),
        fundamental_k=fund.get("k"),
        fundamental_rel_error=_float(fund.get("rel_error")),
        fundamental_tolerance=_float(fund.get("tolerance")),
        replay_amplitude_tolerance=_float(rep.get("amplitude_tolerance")),
        gain_ok=None if gain is None else bool(gain.get("ok")),
        gain_rel_error=None if gain is None else _float(gain.get("rel_error")),
        gain_tolerance=None if gain is None else _float(gain.get("tolerance")),
    )


def trust_of(d: Json) -> Trust:
    return Trust(
        trusted=bool(d.get("trusted")),
        criteria=str(d.get("criteria", "")),
        candidates=tuple(_trust_check_of(c) for c in d.get("candidates") or []),
        reason=d.get("reason"),
    )


def _paper_check_of(d: Json | None) -> PaperCheck | None:
    if d is None:
        return None
    return PaperCheck(
        method=str(d.get("method", "")),
        D_calculated_s=_float(d.get("D_calculated_s")),
        D_observed_s=_float(d.get("D_observed_s")),
        ratio=_float(d.get("ratio")),
        consistent=d.get("consistent"),
        error=d.get("error"),
    )


def recommendation_of(d: Json) -> Recommendation:
    return Recommendation(
        structure=str(d["structure"]),
        method=str(d["method"]),
        params={k: _float(v) for k, v in (d.get("params") or {}).items()},
        units=dict(d.get("units") or {}),
        reason=str(d.get("reason", "")),
        criterion=str(d.get("criterion", "BIC")),
        scores={k: _float(v) for k, v in (d.get("scores") or {}).items()},
        paper_check=_paper_check_of(d.get("paper_check")),
    )


def ultimate_of(d: Json) -> UltimatePoint | None:
    """The ultimate point (None: the report has null ``Ku`` or ``wu``)."""
    if d.get("Ku") is None or d.get("wu") is None:
        return None
    c = d.get("correction")
    return UltimatePoint(
        Ku=float(d["Ku"]),
        wu=float(d["wu"]),
        method=str(d.get("method", "")),
        model_Ku=_float(d.get("model_Ku")),
        model_wu=_float(d.get("model_wu")),
        correction=Correction(int(c["k"]), float(c["mag_ratio"]), float(c["phase_deg"]))
        if c
        else None,
        uncertainty=d.get("uncertainty"),
        Ku_stderr=_float(d.get("Ku_stderr")),
        Ku_ci95=_pair(d.get("Ku_ci95")),
        wu_stderr=_float(d.get("wu_stderr")),
        wu_ci95=_pair(d.get("wu_ci95")),
    )


def _setting_of(d: Json) -> TuningSetting:
    return TuningSetting(
        rule=str(d["rule"]),
        controller=str(d["controller"]),
        source=str(d.get("source", "")),
        Kc=_number(d.get("Kc")),
        Ti_s=_float(d.get("Ti_s")),
        Td_s=_float(d.get("Td_s")),
        gain_margin=_float(d.get("gain_margin")),
        phase_margin_deg=_float(d.get("phase_margin_deg")),
        Ms=_float(d.get("Ms")),
        wc_rad_s=_float(d.get("wc_rad_s")),
        w180_rad_s=_float(d.get("w180_rad_s")),
        stable=d.get("stable"),
        note=str(d.get("note", "")),
        Kc_pct=_float(d.get("Kc_pct")),
    )


def _range_of(r: Any) -> tuple[float, float] | None:
    return (float(r[0]), float(r[1])) if isinstance(r, list) and len(r) == 2 else None


def tuning_of(d: Json) -> Tuning:
    m = d.get("model")
    return Tuning(
        model=(str(m["structure"]), str(m["method"])) if m else None,
        ultimate_point=d.get("ultimate_point"),
        settings=tuple(_setting_of(s) for s in d.get("settings") or []),
        form=str(d.get("form", Tuning.form)),
        derivative_filter_N=float(d.get("derivative_filter_N") or 10.0),
        form_name=str(d.get("form_name") or "ideal"),
        pv_range=_range_of(d.get("pv_range")),
        op_range=_range_of(d.get("op_range")),
        op_range_source=d.get("op_range_source"),
    )


def noise_of(d: Json) -> NoiseLevel:
    return NoiseLevel(
        std=_number(d.get("std")),
        source=str(d.get("source", "")),
        noise_to_signal=_float(d.get("noise_to_signal")),
        rounding_std=_float(d.get("rounding_std")),
        baseline_std=_float(d.get("baseline_std")),
        in_test_std=_float(d.get("in_test_std")),
        synchronous_std=_float(d.get("synchronous_std")),
        amplitude_bias=_float(d.get("amplitude_bias")),
    )


def drift_of(d: Json) -> Drift:
    return Drift(
        rate_per_s=_number(d.get("rate_per_s")),
        stderr_per_s=_number(d.get("stderr_per_s")),
        over_test=_number(d.get("over_test")),
        t_statistic=_number(d.get("t_statistic")),
        kind=d.get("kind"),
        step_at_s=_float(d.get("step_at_s")),
        step=_float(d.get("step")),
        start_s=_float(d.get("start_s")),
        rate_per_s_least_squares=_float(d.get("rate_per_s_least_squares")),
        stderr_per_s_least_squares=_float(d.get("stderr_per_s_least_squares")),
    )


def baseline_sensitivity_of(d: Json) -> BaselineSensitivity:
    return BaselineSensitivity(
        dKp_dy0=_number(d.get("dKp_dy0")),
        dKp_du0=_number(d.get("dKp_du0")),
        y0_stderr=_number(d.get("y0_stderr")),
        u0_stderr=_number(d.get("u0_stderr")),
        reference=str(d.get("reference", "")),
    )
