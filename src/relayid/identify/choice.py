"""The model choice and relayid's trust gate: the candidates by BIC (parsimony), the checks
of each (its replay, the measured fundamental, the area-ratio gain) and the paper's structure
check."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from .. import fit as _fit
from .._json import finite_or_none as _num
from ..errors import FitError
from ..harmonics import Harmonics
from ..plant import Plant
from ..records import Estimate, ModelFit
from ..results import (
    PaperCheck,
    Replay,
    TrustCheck,
)
from .options import IdentifyOptions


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
