"""Model fits.

Methods ``"frequency"`` and ``"output-error"`` (issue 5, below the paper's fits): weighted least
squares on the exact points of the frequency response (:mod:`relayid.harmonics`) plus the DC
gain, and the output-error fit of a model simulated on the logged ``u`` (exact zero-order hold,
fractional dead time, closed-form discretisation and ``scipy.signal.lfilter``) to
the logged ``y``.  Structures: FOPDT, SOPDT, IPDT ``Kv e^{-Ds}/s`` and FOIPDT
``Kv e^{-Ds}/(s (tau s + 1))``.

Method ``"atv"`` (autotune variation, Shen, Wu & Yu 1996, Eqs. 28-33): from the steady-state
gain ``Kp`` (area ratio) and the describing-function ultimate point ``(Ku, wu)``.

* FOPDT ``Kp e^{-Ds}/(tau s + 1)``: ``tau`` from the magnitude condition (Eq. 29), ``D`` from the
  phase condition (Eq. 30) -- the dead time is *calculated*, so comparing it with the observed one
  checks the structure.
* SOPDT ``Kp e^{-Ds}/((tau1 s + 1)(tau2 s + 1))``: ``D`` observed from the response, then
  ``tau1 >= tau2`` from Eqs. 32-33.  With ``alpha = atan(wu tau1)``, ``beta = atan(wu tau2)``
  the two conditions read ``alpha + beta = pi - wu D`` and ``cos(alpha) cos(beta) = 1/(Kp Ku)``,
  so ``cos(alpha - beta) = 2/(Kp Ku) - cos(alpha + beta)``: a closed-form solution, real when the
  right-hand side lies in ``[-1, 1]``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

# the model structures and their exact event responses (re-exported: fit.STRUCTURES ...)
from ._numerics.lti import INTEGRATING as INTEGRATING
from ._numerics.lti import LOOP_TERMS as LOOP_TERMS
from ._numerics.lti import STRUCTURES as STRUCTURES
from ._numerics.lti import EventInput as EventInput
from ._numerics.lti import _expo_sums as _expo_sums
from ._numerics.lti import _names, _step_terms
from ._numerics.lti import event_input as event_input
from ._numerics.lti import event_response as event_response
from ._numerics.lti import event_response_jac as event_response_jac
from ._numerics.lti import first_order_recursion as first_order_recursion
from ._numerics.stats import log_interval, t975
from .errors import FitError
from .plant import Plant
from .records import ModelFit

__all__ = [
    "fopdt_atv",
    "sopdt_atv",
    "STRUCTURES",
    "model_plant",
    "model_freqresp",
    "structure_units",
    "fit_frequency",
    "OutputErrorData",
    "output_error_data",
    "zoh_filter",
    "structure_filter",
    "simulate_output",
    "fit_output_error",
    "EventInput",
    "event_input",
    "event_response",
    "step_and_impulse",
]


def _units(y_per_u: str) -> dict[str, str]:
    return {"Kp": y_per_u, "tau": "s", "tau1": "s", "tau2": "s", "D": "s"}


def fopdt_atv(
    Kp: float, Ku: float, wu: float, *, D_observed: float | None = None, gain_unit: str = "y/u"
) -> ModelFit:
    """FOPDT by Eqs. 29-30.

    Parameters
    ----------
    Kp : float [y/u]
    Ku : float [u/y]
    wu : float [rad/s]
    D_observed : float or None [s]
        Reported beside the calculated dead time (the paper's structure check).

    Raises
    ------
    FitError
        ``|Kp| Ku <= 1``: no lag satisfies Eq. 29; or the phase condition needs a negative
        dead time.
    """
    g = abs(Kp) * Ku
    if not (math.isfinite(g) and wu > 0):
        raise FitError("FOPDT (atv): Kp, Ku or wu is not a finite positive number")
    if g <= 1.0:
        raise FitError(f"FOPDT (atv): |Kp| Ku = {g:.4g} <= 1, Eq. 29 has no solution")
    tau = math.sqrt(g * g - 1.0) / wu
    D = (math.pi - math.atan(tau * wu)) / wu
    u = _units(gain_unit)
    checks: dict[str, float | str | None] = {"D_calculated": D, "D_observed": D_observed}
    if D_observed is not None and math.isfinite(D_observed) and D_observed > 0:
        checks["D_ratio"] = D / D_observed
    return ModelFit(
        "fopdt",
        "atv",
        {"Kp": Kp, "tau": tau, "D": D},
        {k: u[k] for k in ("Kp", "tau", "D")},
        checks=checks,
    )


def sopdt_atv(Kp: float, Ku: float, wu: float, D: float, *, gain_unit: str = "y/u") -> ModelFit:
    """SOPDT by Eqs. 32-33 with the dead time ``D`` [s] observed from the response.

    Raises
    ------
    FitError
        No real pair of time constants satisfies both equations.
    """
    g = abs(Kp) * Ku
    if not (math.isfinite(g) and wu > 0 and math.isfinite(D) and D >= 0):
        raise FitError("SOPDT (atv): Kp, Ku, wu or the observed D is not usable")
    s = math.pi - wu * D  # alpha + beta
    if not 0 < s < math.pi:
        raise FitError(f"SOPDT (atv): wu D = {wu * D:.4g} rad leaves no phase for the lags")
    c = 2.0 / g - math.cos(s)  # cos(alpha - beta)
    if not -1.0 <= c <= 1.0:
        raise FitError(f"SOPDT (atv): Eqs. 32-33 have no real solution (cos(alpha-beta) = {c:.4g})")
    diff = math.acos(c)
    alpha, beta = 0.5 * (s + diff), 0.5 * (s - diff)
    if not (0 <= beta <= alpha < math.pi / 2):
        raise FitError("SOPDT (atv): Eqs. 32-33 give a negative or infinite time constant")
    tau1, tau2 = math.tan(alpha) / wu, math.tan(beta) / wu
    u = _units(gain_unit)
    return ModelFit(
        "sopdt",
        "atv",
        {"Kp": Kp, "tau1": tau1, "tau2": tau2, "D": D},
        {k: u[k] for k in ("Kp", "tau1", "tau2", "D")},
        checks={"D_observed": D},
    )


# ---------------------------------------------------------------------------------------------
# Fits on the whole log (issue 5): frequency-domain and output-error least squares.
# ---------------------------------------------------------------------------------------------


def structure_units(structure: str, gain_unit: str = "y/u") -> dict[str, str]:
    """Units of the parameters of ``structure`` (``Kv`` is a gain per second)."""
    units = {"Kp": gain_unit, "Kv": f"{gain_unit}/s", "tau": "s", "tau1": "s", "tau2": "s"}
    units["D"] = "s"
    return {k: units[k] for k in _names(structure)}


def model_plant(structure: str, params: Mapping[str, float]) -> Plant:
    """The :class:`~relayid.plant.Plant` of a model ``structure`` with ``params``."""
    p = {k: float(params[k]) for k in _names(structure)}
    D = max(p["D"], 0.0)
    if structure == "fopdt":
        return Plant.fopdt(p["Kp"], max(p["tau"], 0.0), D)
    if structure == "sopdt":
        return Plant.sopdt(p["Kp"], max(p["tau1"], 0.0), max(p["tau2"], 0.0), D)
    if structure == "ipdt":
        return Plant((1.0,), (1.0, 0.0), D, p["Kv"])
    return Plant((1.0,), (max(p["tau"], 0.0), 1.0, 0.0), D, p["Kv"])


def model_freqresp(structure: str, x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``G(j w)`` of ``structure`` with parameter vector ``x`` (order of :data:`STRUCTURES`)."""
    s = 1j * np.asarray(w, float)
    if structure == "fopdt":
        K, tau, D = x
        out_: np.ndarray = K * np.exp(-D * s) / (tau * s + 1)
        return out_
    if structure == "sopdt":
        K, t1, t2, D = x
        out_ = K * np.exp(-D * s) / ((t1 * s + 1) * (t2 * s + 1))
        return out_
    if structure == "ipdt":
        K, D = x
        out_ = K * np.exp(-D * s) / s
        return out_
    K, tau, D = x
    out_ = K * np.exp(-D * s) / (s * (tau * s + 1))
    return out_


def model_freqresp_jac(structure: str, x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``dG(j w)/dx`` (complex, one column per parameter of :func:`model_freqresp`):
    ``G/K`` for the gain, ``-j w G`` for the dead time, ``-j w G/(j w tau + 1)`` for a lag."""
    s = 1j * np.asarray(w, float)
    vals = [float(v) for v in x]
    K = vals[0]
    e = np.exp(-vals[-1] * s)
    lags = vals[1:-1]
    den = np.ones_like(s)
    for tau in lags:
        den = den * (tau * s + 1)
    if structure in INTEGRATING:
        den = den * s
    G = K * e / den
    cols = [e / den] + [-s * G / (tau * s + 1) for tau in lags] + [-s * G]
    return np.column_stack(cols)


@dataclass(frozen=True)
class _Uncertainty:
    """Standard errors, covariance and 95 % intervals of a fit, in canonical order."""

    stderr: dict[str, float] | None
    ci95: dict[str, tuple[float, float]] | None
    covariance: tuple[tuple[float, ...], ...] | None


#: the parameters that are positive by nature (time constants and the dead time): their
#: intervals are taken in log space (:func:`relayid.estimate.log_interval`), never reaching 0
POSITIVE_PARAMS = frozenset({"tau", "tau1", "tau2", "D"})


def param_interval(name: str, v: float, e: float, q: float) -> tuple[float, float]:
    """The interval of parameter ``name`` at ``v`` of standard error ``e`` with the quantile
    ``q``: ``v +- q e`` for a gain, ``v exp(+-q e/v)`` for a time (a dead time at its bound
    0: from 0, never below)."""
    if name in POSITIVE_PARAMS:
        got = log_interval(float(v), float(e), q)
        if got is not None:
            return got
        return (0.0, float(max(v, 0.0) + q * e))
    return (float(v - q * e), float(v + q * e))


def _canonical_order(structure: str, x: np.ndarray) -> list[int]:
    """Indices of ``x`` in canonical order: ``tau1 >= tau2`` for the SOPDT."""
    if structure == "sopdt" and x[2] > x[1]:
        return [0, 2, 1, 3]
    return list(range(len(_names(structure))))


def _uncertainty(structure: str, x: np.ndarray, cov: np.ndarray | None, dof: int) -> _Uncertainty:
    """Canonical ``stderr``, ``ci95`` (Student's t on ``dof``; times in log space,
    :func:`param_interval`) and covariance of ``x``."""
    names = _names(structure)
    k = len(names)
    if cov is None or dof <= 0 or not np.all(np.isfinite(cov[:k, :k])):
        return _Uncertainty(None, None, None)
    order = _canonical_order(structure, x)
    c = np.array(cov, float)[np.ix_(order, order)]
    x = np.array(x, float)[order]
    se = np.sqrt(np.clip(np.diag(c), 0.0, None))
    q = t975(dof)
    return _Uncertainty(
        {n: float(v) for n, v in zip(names, se, strict=True)},
        {n: param_interval(n, v, e, q) for n, v, e in zip(names, x, se, strict=True)},
        tuple(tuple(float(v) for v in row) for row in c),
    )


def with_covariance(fit: ModelFit, cov: np.ndarray, note: str | None = None) -> ModelFit:
    """``fit`` with the covariance ``cov`` of its parameters (in the order of ``params``):
    ``stderr`` and ``ci95`` (Student's t on the fit's own degrees of freedom) follow."""
    names = list(fit.params)
    x = np.array([fit.params[k] for k in names], float)
    c = np.asarray(cov, float)
    se = np.sqrt(np.clip(np.diag(c), 0.0, None))
    q_ = fit.fit_quality or {}
    dof = int(q_.get("n_samples", 0)) - int(q_.get("n_params", len(names)))
    q = t975(max(dof, 1))
    quality = dict(q_)
    if note:
        quality["covariance"] = note
    return replace(
        fit,
        stderr={n: float(e) for n, e in zip(names, se, strict=True)},
        ci95={n: param_interval(n, v, e, q) for n, v, e in zip(names, x, se, strict=True)},
        covariance=tuple(tuple(float(v) for v in row) for row in c),
        fit_quality=quality,
    )


def _fitted(
    structure: str,
    method: str,
    x: np.ndarray,
    unc: _Uncertainty,
    quality: Mapping[str, Any],
    gain_unit: str,
) -> ModelFit:
    """The ModelFit of a least-squares fit: canonical parameters with their uncertainty."""
    names = _names(structure)
    params = {n: float(x[i]) for n, i in zip(names, _canonical_order(structure, x), strict=True)}
    stderr = unc.stderr if unc.stderr is not None else {k: math.nan for k in params}
    return ModelFit(
        structure,
        method,
        params,
        structure_units(structure, gain_unit),
        stderr,
        quality,
        ci95=unc.ci95,
        covariance=unc.covariance,
    )


def _covariance(jac: np.ndarray, cost2: float, dof: int, resid: np.ndarray | None = None):  # type: ignore[no-untyped-def]
    """``s^2 (J^T J)^-1`` with ``s^2 = SSR / dof``.

    With ``resid`` (residuals in time order) the variance is inflated by ``(1 + rho)/(1 - rho)``,
    ``rho`` their lag-1 autocorrelation (at least 0): correlated residuals -- coloured noise,
    or a model a little off -- carry less information than as many white ones, and the plain
    Gauss-Newton covariance would be too small by that factor for AR(1) residuals.
    """
    s2 = cost2 / dof if dof > 0 else math.nan
    if resid is not None:
        s2 *= _lag1_inflation(resid)
    try:
        return np.linalg.pinv(jac.T @ jac) * s2
    except np.linalg.LinAlgError:  # pragma: no cover - pinv rarely fails
        return None


def _lag1_inflation(resid: np.ndarray) -> float:
    """``(1 + rho)/(1 - rho)``, ``rho`` the lag-1 autocorrelation of ``resid`` (in time order)
    clipped to ``[0, 0.99]``: the variance factor of AR(1) residuals."""
    if resid.size <= 2:
        return 1.0
    r = resid - resid.mean()
    den = float(r @ r)
    rho = float(r[1:] @ r[:-1]) / den if den > 0 else 0.0
    rho = min(max(rho, 0.0), 0.99)
    return (1.0 + rho) / (1.0 - rho)


def _unwrapped_phase(G: complex) -> float:
    """Phase of a relay cycle's response in ``(-2 pi, 0]`` [rad]."""
    ph = math.atan2(G.imag, G.real)
    return ph - 2 * math.pi if ph > 0 else ph


def _start_points(
    structure: str, w: np.ndarray, G: np.ndarray, Kp: float | None
) -> list[np.ndarray]:
    """Starting parameter vectors for the frequency fit, from the fundamental (and the DC gain)."""
    w1, G1 = float(w[0]), complex(G[0])
    m1, ph1 = abs(G1), _unwrapped_phase(G1)
    if structure in ("fopdt", "sopdt"):
        if Kp is None or not math.isfinite(Kp) or abs(Kp) <= m1:
            # two points: 1/|G|^2 = (1 + tau^2 w^2)/Kp^2 is linear in (1/Kp^2, tau^2/Kp^2)
            if len(w) >= 2:
                A = np.c_[np.ones(len(w)), np.asarray(w) ** 2]
                c = np.linalg.lstsq(A, 1 / np.abs(G) ** 2, rcond=None)[0]
                Kp = math.copysign(1 / math.sqrt(c[0]), G1.real * -1) if c[0] > 0 else None
            if Kp is None or abs(Kp) <= m1:
                Kp = -3.0 * m1 if G1.real > 0 else 3.0 * m1
        sign = 1.0 if Kp > 0 else -1.0
        ph = ph1 if sign > 0 else _unwrapped_phase(-G1)
        r = abs(Kp) / m1
        if structure == "fopdt":
            tau = math.sqrt(max(r * r - 1, 1e-12)) / w1
            D = max((-ph - math.atan(tau * w1)) / w1, 0.0)
            return [np.array([Kp, tau, D])]
        out = []
        for q in (0.05, 0.3, 1.0):
            # |G1| fixes tau1 given tau2 = q tau1: (1 + x^2)(1 + q^2 x^2) = r^2, x = w1 tau1
            qa = q * q
            x2 = (-(1 + qa) + math.sqrt((1 + qa) ** 2 - 4 * qa * (1 - r * r))) / (2 * qa)
            x = math.sqrt(max(x2, 1e-12))
            t1, t2 = x / w1, q * x / w1
            D = max((-ph - math.atan(x) - math.atan(q * x)) / w1, 0.0)
            out.append(np.array([Kp, t1, t2, D]))
        return out
    # integrating: G1 = Kv e^{-j w D} / (j w (j w tau + 1))
    sign = 1.0 if (-G1.imag if abs(ph1 + math.pi / 2) < math.pi / 2 else G1.imag) >= 0 else -1.0
    ph = ph1 if sign > 0 else _unwrapped_phase(-G1)
    if structure == "ipdt":
        Kv = sign * m1 * w1
        D = max((-ph - math.pi / 2) / w1, 0.0)
        return [np.array([Kv, D])]
    out = []
    for frac in (0.1, 0.5):
        lag = frac * max(-ph - math.pi / 2, 0.0)  # phase given to the lag
        tau = math.tan(min(lag, 1.5)) / w1
        Kv = sign * m1 * w1 * math.sqrt(1 + (tau * w1) ** 2)
        D = max((-ph - math.pi / 2 - math.atan(tau * w1)) / w1, 0.0)
        out.append(np.array([Kv, tau, D]))
    return out


def fit_frequency(
    structure: str,
    w: np.ndarray,
    G: np.ndarray,
    stderr: np.ndarray,
    *,
    Kp: float | None = None,
    Kp_stderr: float | None = None,
    rel_floor: float = 0.01,
    gain_unit: str = "y/u",
    start: Mapping[str, float] | None = None,
) -> ModelFit:
    """Weighted least squares on points of the frequency response (method ``"frequency"``).

    Minimises ``sum |G_model(j w_k) - G_k|^2 / sigma_k^2`` (real and imaginary parts), plus
    ``((G_model(0) - Kp) / sigma_0)^2`` when a finite DC gain ``Kp`` is given (the area ratio;
    ignored for the integrating structures).  ``sigma_k = sqrt(stderr_k^2 + (rel_floor
    max|G|)^2)``: the period-to-period standard error, floored at ``rel_floor`` of the largest
    ``|G_k|`` (the fundamental's) so that noise-free points do not get infinite weight; the
    errors are absolute, so the points near the crossover count most.  Started from the
    fundamental (the atv formulas with the exact point); several starts for the SOPDT; from
    ``start`` alone when it is given (a warm start).

    Parameters
    ----------
    structure : ``"fopdt"``, ``"sopdt"``, ``"ipdt"`` or ``"foipdt"``
    w : array [rad/s]
    G : complex array
    stderr : array
        Standard error of each ``G`` (complex modulus).

    Raises
    ------
    FitError
        Fewer real equations than parameters, or the optimiser fails.
    """
    names = _names(structure)
    w = np.asarray(w, float)
    G = np.asarray(G, complex)
    if w.size == 0:
        raise FitError(f"{structure.upper()} (frequency): no point of the frequency response")
    se = np.nan_to_num(np.asarray(stderr, float), nan=0.0)
    sig = np.sqrt(se**2 + (rel_floor * float(np.max(np.abs(G)))) ** 2)
    sig = np.where(sig > 0, sig, 1e-12)
    use_kp = structure not in INTEGRATING and Kp is not None and math.isfinite(Kp)
    n_eq = 2 * w.size + (1 if use_kp else 0)
    if n_eq < len(names):
        raise FitError(
            f"{structure.upper()} (frequency): {n_eq} equations for {len(names)} parameters"
        )
    dc: tuple[float, float] | None = None
    if use_kp:
        assert Kp is not None
        s0 = math.hypot(
            Kp_stderr if Kp_stderr is not None and math.isfinite(Kp_stderr) else 0.0,
            rel_floor * abs(Kp),
        )
        dc = (Kp, s0 if s0 > 0 else 1e-12)
    resid, jac = _frequency_problem(structure, w, G, sig, dc)
    starts = (
        [np.array([float(start[k]) for k in names])]
        if start is not None
        else _start_points(structure, w, G, Kp if use_kp else None)
    )
    best = _best_of_starts(structure, resid, jac, starts)
    if not np.all(np.isfinite(best.x)):
        raise FitError(f"{structure.upper()} (frequency): the optimiser did not converge")
    ssr = 2 * float(best.cost)
    dof = n_eq - len(names)
    cov = _covariance(best.jac, ssr, dof) if dof > 0 else None
    unc = _uncertainty(structure, best.x, cov, dof)
    Gm = model_freqresp(structure, best.x, w)
    quality = {
        "n_points": int(w.size),
        "uses_Kp": bool(use_kp),
        "weighted_rms": math.sqrt(ssr / n_eq),
        "max_rel_error": float(np.max(np.abs(Gm - G) / np.abs(G))),
    }
    return _fitted(structure, "frequency", best.x, unc, quality, gain_unit)


def _best_of_starts(structure: str, resid: Any, jac: Any, starts: list[np.ndarray]) -> Any:
    """The least-squares solution of least cost from each of ``starts`` (the parameters but
    the gain bounded below by 0), until one fits the points to within their standard errors
    (weighted rms at most :data:`FREQ_NOISE_RMS`): the others can only fit the noise.  (On
    ``bench_per_test.py`` the SOPDT's three starts took 0.04 s of a test.)"""
    from scipy.optimize import least_squares

    lo = np.array([-np.inf] + [0.0] * (len(_names(structure)) - 1))
    best = None
    for x0 in starts:
        if best is not None and 2.0 * float(best.cost) <= FREQ_NOISE_RMS**2 * best.fun.size:
            break
        x0 = np.clip(x0, lo + 1e-12, np.inf)
        try:
            res = least_squares(
                resid,
                x0,
                jac=jac,
                method="trf",
                bounds=(lo, np.inf),
                x_scale=np.abs(x0) + 1e-3,
                ftol=1e-12,
                xtol=1e-12,
                gtol=1e-12,
                max_nfev=2000,
            )
        except (ValueError, np.linalg.LinAlgError) as err:  # pragma: no cover - defensive
            raise FitError(f"{structure.upper()} (frequency): {err}") from None
        if best is None or res.cost < best.cost:
            best = res
    assert best is not None
    return best


#: a frequency fit whose weighted residuals have this rms (in standard errors) fits the
#: points to their noise: no further start is tried
FREQ_NOISE_RMS = 1.0


def _frequency_problem(
    structure: str,
    w: np.ndarray,
    G: np.ndarray,
    sig: np.ndarray,
    dc: tuple[float, float] | None,
) -> tuple[Any, Any]:
    """The weighted residuals of :func:`fit_frequency` (real parts, imaginary parts, and with
    ``dc = (Kp, sigma_0)`` the DC gain's row) and their Jacobian, as functions of the
    structure's parameters."""

    def resid(x: np.ndarray) -> np.ndarray:
        d = (model_freqresp(structure, x, w) - G) / sig
        r = np.concatenate([d.real, d.imag])
        if dc is not None:
            r = np.append(r, (x[0] - dc[0]) / dc[1])
        return r

    def jac(x: np.ndarray) -> np.ndarray:
        d = model_freqresp_jac(structure, x, w) / sig[:, None]
        J = np.vstack([d.real, d.imag])
        if dc is not None:
            row = np.zeros((1, x.size))
            row[0, 0] = 1.0 / dc[1]
            J = np.vstack([J, row])
        return J

    return resid, jac


@dataclass(frozen=True)
class OutputErrorData:
    """A relay-test log prepared for output-error fits.

    On a regular log whose ``u`` changes often (at one sample in :data:`EVENTS_BELOW` or more)
    ``v`` is ``u - u0`` on the uniform grid ``t0 + k Ts`` of ``u``'s own samples, and ``y``
    holds the observed ``y - y0`` at times ``ty`` inside the fit window, ``idx`` their grid
    indices.  When ``u`` changes seldom (a relay: a few times a period), is irregular (stored
    on change, or carrying reconstructed switch instants) or ``y`` is not on ``u``'s grid,
    ``events`` holds ``u - u0`` as a step signal of arbitrary instants and the model is
    simulated exactly at ``ty`` (:func:`event_response`); ``weight`` then gives each sample of
    ``y`` the time it stands for (half the interval to each neighbour, mean 1), so that the
    dense stretches of a compressed ``y`` do not outweigh the sparse ones.
    """

    Ts: float
    t0: float
    v: np.ndarray
    ty: np.ndarray
    y: np.ndarray
    idx: np.ndarray | None
    scale: float  # [y] rms of y about its mean over the fit window (normalisation)
    events: EventInput | None = None
    weight: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.y.size)


def _time_weights(t: np.ndarray) -> np.ndarray | None:
    """Half the interval to each neighbour, normalised to mean 1 (None when uniform)."""
    if t.size < 3:
        return None
    d = np.diff(t)
    w = 0.5 * (np.r_[d[0], d] + np.r_[d, d[-1]])
    m = float(np.mean(w))
    if not m > 0 or np.max(np.abs(w - m)) <= 1e-3 * m:
        return None
    out_: np.ndarray = w / m
    return out_


#: a regular log whose u changes at fewer than one sample in this many is fitted as events:
#: the same zero-order-hold model, simulated at the kept samples of y alone (time linear in
#: those and the changes, not in every sample of u) with exact Jacobians.  On Example 3 at a
#: 1 ms scan (168,000 samples, benchmarks/bench_output_error.py) identify() took 1.68 s on the
#: grid and 0.27 s as events.
EVENTS_BELOW = 8


def output_error_data(
    tu: np.ndarray,
    u: np.ndarray,
    ty: np.ndarray,
    y: np.ndarray,
    *,
    u0: float,
    y0: float,
    start: float,
    end: float,
    fit_from: float | None = None,
    max_samples: int = 6000,
    switches: EventInput | None = None,
) -> OutputErrorData:
    """Prepare the samples of ``u`` (step-hold) and ``y`` in ``[start, end]`` for
    :func:`fit_output_error`; residuals count from ``fit_from`` (default ``start``).  The plant is
    assumed at rest at ``(u0, y0)`` before ``start``.  The model is simulated on every sample of
    ``u``; of the samples of ``y``, every m-th is kept so that at most ``max_samples`` residuals
    remain (the cost of the least-squares steps grows with them, their information hardly).

    ``switches`` (:func:`relayid.switching.switch_events`): ``u`` as events whose relay
    switches were reconstructed from ``y`` and may move inside their log intervals (see
    :class:`EventInput`).

    Raises
    ------
    FitError
        Too few samples of ``u`` or ``y`` in the window.
    """
    i0, i1 = np.searchsorted(tu, [start, end], side="left")
    i1 = int(np.searchsorted(tu, end, side="right"))
    if i1 - i0 < 4 and switches is None:
        raise FitError("output-error: fewer than 4 samples of u in the fit window")
    tw = tu[i0:i1]
    dts = np.diff(tw)
    Ts = float(np.median(dts)) if dts.size else 0.0
    regular_u = dts.size >= 3 and Ts > 0 and bool(np.max(np.abs(dts - Ts)) <= 1e-3 * Ts)
    lo = start if fit_from is None else max(start, fit_from)
    k0 = int(np.searchsorted(ty, lo, side="left"))
    if regular_u and switches is None:
        grid = _grid_data(tu, u, ty, y, u0, y0, start, end, i0, i1, k0, Ts, max_samples)
        if grid is not None:
            return grid
    # irregular u, or y off u's grid: u as events, the model simulated exactly at y's times
    ev = switches if switches is not None else event_input(tu, u, u0, start, end)
    k1 = int(np.searchsorted(ty, end, side="right"))
    step = max(1, int(math.ceil((k1 - k0) / max_samples)))
    tyw, yw = ty[k0:k1:step], y[k0:k1:step] - y0
    if tyw.size < 4:
        raise FitError("output-error: fewer than 4 samples of y in the fit window")
    if ev.t.size == 0:
        raise FitError("output-error: u does not change in the fit window")
    scale = float(np.sqrt(np.mean((yw - np.mean(yw)) ** 2)))
    return OutputErrorData(
        Ts if Ts > 0 else float(end - start),
        float(start),
        np.zeros(0),
        tyw,
        yw,
        None,
        scale if scale > 0 else 1.0,
        ev,
        _time_weights(tyw),
    )


def _grid_data(
    tu: np.ndarray,
    u: np.ndarray,
    ty: np.ndarray,
    y: np.ndarray,
    u0: float,
    y0: float,
    start: float,
    end: float,
    i0: int,
    i1: int,
    k0: int,
    Ts: float,
    max_samples: int,
) -> OutputErrorData | None:
    """:func:`output_error_data` of a regular ``u`` (samples ``i0:i1``, period ``Ts``) when the
    kept samples of ``y`` (from ``k0``) fall on its grid; None when they do not."""
    t0, v = float(tu[i0]), u[i0:i1] - u0
    k1 = int(np.searchsorted(ty, min(end, t0 + Ts * (v.size - 1)), side="right"))
    step = max(1, int(math.ceil((k1 - k0) / max_samples)))
    tyw, yw = ty[k0:k1:step], y[k0:k1:step] - y0
    if tyw.size < 4:
        raise FitError("output-error: fewer than 4 samples of y in the fit window")
    pos = (tyw - t0) / Ts
    idx = np.rint(pos).astype(np.int64)
    if not (bool(np.all(np.abs(pos - idx) < 1e-6)) and idx.min() >= 0 and idx.max() < v.size):
        return None
    scale = float(np.sqrt(np.mean((yw - np.mean(yw)) ** 2)))
    # a relay's u changes a few times a period: the structures are then simulated from its
    # changes at the samples of y alone, with exact Jacobians (the grid stays for a Plant)
    few = np.count_nonzero(np.diff(v)) <= v.size // EVENTS_BELOW
    ev = event_input(tu, u, u0, start, end) if few else None
    return OutputErrorData(
        Ts,
        t0,
        np.ascontiguousarray(v, float),
        tyw,
        yw,
        idx,
        scale if scale > 0 else 1.0,
        ev if ev is not None and ev.t.size else None,
    )


# ---------------------------------------------------------------------------------------------
# Simulation of the model structures: on a zero-order hold grid here; on an input held between
# arbitrary instants (irregular and coarse logs) exactly in relayid._numerics.lti.
# ---------------------------------------------------------------------------------------------


def zoh_filter(plant: Plant, Ts: float) -> tuple[np.ndarray, np.ndarray, int]:
    """``(b, a, d)``: the plant driven by a zero-order hold at ``Ts`` and sampled at the hold
    instants, exactly, as ``y = z^{-d} b(z^-1)/a(z^-1) v`` (``scipy.signal.lfilter`` on the
    input delayed by ``d`` whole samples).  The dead time ``D = d Ts + theta`` is exact: the
    fractional part is the two-tap split of the held input (``theta`` seconds of ``v[k-d-1]``, then
    ``v[k-d]``; see :func:`relayid.simulate.discretize`).  ``y[k]`` sees the input held before
    ``t_k``.
    """
    from scipy.signal import ss2tf

    from .simulate import discretize

    Phi, Ga, Gb, C, _Dd, _g, d, frac = discretize(plant, Ts)
    n = Phi.shape[0]
    if n == 0:
        raise FitError("output-error: a static model has no dynamics to simulate")
    nb, den = ss2tf(Phi, Gb[:, None], C[None, :], np.zeros((1, 1)))
    b = np.zeros(n + 2)
    b[: n + 1] += nb[0]
    if frac:
        na, _ = ss2tf(Phi, Ga[:, None], C[None, :], np.zeros((1, 1)))
        b[1 : n + 2] += na[0]
    return b, np.asarray(den, float), int(d)


def step_and_impulse(
    structure: str, x: np.ndarray | Sequence[float], age: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The unit-step response ``S`` and its derivative ``g`` (the impulse response) of
    ``structure`` at ``age`` seconds after the input step has reached the output (the dead time
    already taken off; both are 0 for ``age < 0``)."""
    vals = [float(v) for v in x]
    a = np.asarray(age, float)
    pos = a > 0
    ap = np.where(pos, a, 0.0)
    S = np.zeros(a.shape)
    g = np.zeros(a.shape)
    for kind, c, tau in _step_terms(structure, vals):
        if kind == "1":
            S += c
        elif kind == "t":
            S += c * ap
            g += c
        elif tau > 0:
            e = np.exp(-ap / tau)
            if kind == "e":
                S += c * e
                g += -c / tau * e
            else:  # te
                S += c * ap * e
                g += c * (1.0 - ap / tau) * e
    return np.where(pos, S, 0.0), np.where(pos, g, 0.0)


def structure_filter(
    structure: str, x: np.ndarray | Sequence[float], Ts: float
) -> tuple[np.ndarray, np.ndarray, int]:
    """:func:`zoh_filter` of a model structure in closed form (no matrix exponential).

    With the unit-step response written as a sum of terms ``c f(t)``, ``f`` one of ``1``, ``t``,
    ``e^{-t/tau}``, ``t e^{-t/tau}``, the ZOH-sampled model with dead time ``D = d Ts + theta`` is
    ``z^{-d} (1 - z^{-1}) sum_n S(n Ts - theta) z^{-n}`` (the modified z-transform), a sum of
    first- and second-order rational terms in ``z^{-1}`` (:func:`structure_sections`).  Nearly
    equal SOPDT time constants (within 1e-5) use the repeated-pole form; a zero time constant
    drops its term.  Exact to rounding for every parameter value, including a vanishing
    ``tau2`` (where a matrix exponential becomes stiff and slow).
    """
    parts, d = structure_sections(structure, x, Ts)
    dens = [np.poly([pole] * order) if order else np.array([1.0]) for _, pole, order in parts]
    den = np.array([1.0])
    for dn in dens:
        den = np.convolve(den, dn)
    num = np.zeros(den.size + 2)
    for i, (nm, _, _) in enumerate(parts):
        rest = np.array([1.0])
        for j, other in enumerate(dens):
            if j != i:
                rest = np.convolve(rest, other)
        term = np.convolve(nm, rest)
        num[: term.size] += term
    return np.trim_zeros(num, "b") if np.any(num) else np.zeros(1), den, d


def structure_sections(
    structure: str, x: np.ndarray | Sequence[float], Ts: float
) -> tuple[list[tuple[np.ndarray, float, int]], int]:
    """The terms of :func:`structure_filter` apart, and the whole samples of dead time ``d``:
    ``(num, pole, order)`` for ``num(z^-1) / (1 - pole z^-1)^order`` (order 0: ``num`` alone;
    the pole is ``e^{-Ts/tau}``, or 1 for the integrator's ramp)."""
    vals = [float(v) for v in x]
    D = max(vals[-1], 0.0)
    d = int(math.floor(D / Ts + 1e-9))
    th = D - d * Ts
    if th < 1e-9 * Ts:
        th = 0.0
    parts: list[tuple[np.ndarray, float, int]] = []
    for kind, c, tau in _step_terms(structure, vals):
        if c == 0.0:
            continue
        if kind == "1":
            parts.append((np.array([0.0, c]), 0.0, 0))
        elif kind == "t":
            parts.append((c * np.array([0.0, Ts - th, th]), 1.0, 1))
        elif tau > 0:
            a = math.exp(-Ts / tau)
            q = math.exp(-(Ts - th) / tau)
            if kind == "e":
                parts.append((np.convolve([0.0, c * q], [1.0, -1.0]), a, 1))
            else:
                num = np.convolve(c * q * np.array([0.0, Ts - th, th * a]), [1.0, -1.0])
                parts.append((num, a, 2))
    return parts, d


def _sections_response(parts: list[tuple[np.ndarray, float, int]], v: np.ndarray) -> np.ndarray:
    """The sum of the sections' outputs for input ``v`` from rest: each its FIR numerator and
    then its pole's first-order recursion, once or twice (``scipy.signal.lfilter`` of one
    pole in (0, 1]: more accurate than the combined direct form, which errs by up to 1.6e-11
    of the output's scale on a double lag)."""
    from scipy.signal import lfilter

    n = v.size
    y = np.zeros(n)
    for num, pole, order in parts:
        w = lfilter(num, [1.0, -pole], v) if order else np.convolve(v, num)[:n]
        for _ in range(order - 1):
            w = lfilter([1.0], [1.0, -pole], w)
        y += w
    return y


def _delayed(v: np.ndarray, d: int) -> np.ndarray:
    """``v`` delayed by ``d`` samples from rest (zeros in front, the same length)."""
    if d <= 0:
        return v
    return np.concatenate((np.zeros(min(d, v.size)), v[: max(v.size - d, 0)]))


def simulate_output(
    model: Plant | tuple[str, np.ndarray | Sequence[float]], data: OutputErrorData
) -> np.ndarray:
    """The model's ``y - y0`` at the observation times of ``data`` (vectorised, exact ZOH).

    ``model`` is a :class:`~relayid.plant.Plant` (discretised by :func:`zoh_filter`) or a pair
    ``(structure, parameter vector)`` (discretised in closed form by :func:`structure_filter`).
    """
    from scipy.signal import lfilter

    if data.events is not None and not isinstance(model, Plant):
        return event_response(model[0], model[1], data.events.t, data.events.dv, data.ty)
    if isinstance(model, Plant) and data.v.size == 0:
        raise FitError("output-error: an irregular log is simulated for the model structures")
    v = data.v
    if isinstance(model, Plant):
        b, a, d = zoh_filter(model, data.Ts)
        yg = lfilter(b, a, _delayed(v, d))
    else:
        parts, d = structure_sections(model[0], model[1], data.Ts)
        yg = _sections_response(parts, _delayed(v, d))
    if data.idx is not None:
        out: np.ndarray = yg[data.idx]
        return out
    tg = data.t0 + data.Ts * np.arange(yg.size)
    interp: np.ndarray = np.interp(data.ty, tg, yg)
    return interp


def fit_output_error(
    structure: str,
    data: OutputErrorData,
    start: Mapping[str, float],
    *,
    gain_unit: str = "y/u",
    resolution: float = 0.0,
    max_nfev: int = 200,
    fit_offset: bool = False,
    y0_stderr: float | None = None,
    fit_instants: bool = False,
    noise_std: float = 0.0,
) -> ModelFit:
    """Output-error fit (method ``"output-error"``): simulate the model on the logged input and
    fit its output to the logged ``y`` by nonlinear least squares.

    The parameters are the structure's (with ``fit_offset``, also a constant offset of ``y``,
    ``fit_quality.y_offset``, for when the baseline ``y0`` is only a guess).  ``y0_stderr`` is
    the standard error of a measured ``y0`` (the baseline mean): its error is common to every
    residual, and its effect on the parameters is added to their covariance (without it the
    FOPDT's z-scores had a spread of 1.33 on noisy tests).  Standard errors
    come from the Jacobian at the optimum, ``s^2 (J^T J)^-1`` with ``s^2`` the residual
    variance (they assume white residuals: with model error they are optimistic).
    Residuals are weighted by ``data.weight`` when it is set.

    ``fit_instants`` (FOPDT and SOPDT, with reconstructed relay switches in ``data.events``):
    every reconstructed switch instant is fitted too, inside its log interval, see
    :func:`_fit_with_instants`; the fitted instants are in ``ModelFit.instants``.

    ``fit_quality``: ``rms`` [y], ``nrmse`` (rms of the residuals over the rms of ``y``
    about its mean), ``fit_percent`` (``100 (1 - nrmse)``), ``n_samples``, ``n_params``,
    ``aic``, ``bic`` (``N ln(max(SSR/N, resolution^2)) + k p``).

    Raises
    ------
    FitError
        The optimiser fails or the parameters are not finite.
    """
    ev = data.events
    if (
        fit_instants
        and ev is not None
        and ev.movable is not None
        and ev.movable.size
        and structure in ("fopdt", "sopdt")
    ):
        return _fit_with_instants(
            structure,
            data,
            start,
            gain_unit=gain_unit,
            resolution=resolution,
            max_nfev=max_nfev,
            fit_offset=fit_offset,
            y0_stderr=y0_stderr,
            noise_std=noise_std,
        )
    return _fit_output_error_held(
        structure,
        data,
        start,
        gain_unit=gain_unit,
        resolution=resolution,
        max_nfev=max_nfev,
        fit_offset=fit_offset,
        y0_stderr=y0_stderr,
    )


def _fit_output_error_held(
    structure: str,
    data: OutputErrorData,
    start: Mapping[str, float],
    *,
    gain_unit: str,
    resolution: float,
    max_nfev: int,
    fit_offset: bool,
    y0_stderr: float | None,
) -> ModelFit:
    """:func:`fit_output_error` with the input as logged (the switch instants held)."""
    from scipy.optimize import least_squares

    names = _names(structure)
    npar = len(names)
    ev = data.events
    x0 = np.array([float(start[k]) for k in names] + ([0.0] if fit_offset else []))
    span = data.Ts * data.v.size if ev is None else float(data.ty[-1] - data.t0)
    lo = np.array([-np.inf] + [0.0] * (npar - 1) + ([-np.inf] if fit_offset else []))
    hi = np.array([np.inf] * (npar - 1) + [span] + ([np.inf] if fit_offset else []))
    x0 = np.clip(x0, lo, hi)
    scale = data.scale
    sw = np.sqrt(data.weight) if data.weight is not None else None
    resid, jac = _output_error_problem(structure, data, fit_offset, hi)
    if fit_offset:
        # the offset that best fits the start (linear in it): a guessed y0 may be far off
        # (a log without a baseline: y0 the oscillation's centre, the model's rest far below)
        r0 = resid(x0)
        w0 = (sw if sw is not None else np.ones(r0.size)) / scale
        if np.all(np.isfinite(r0)) and float(w0 @ w0) > 0:
            x0[npar] = -float(r0 @ w0) / float(w0 @ w0)
    xs = np.abs(x0) + 1e-3 * float(np.abs(x0[:npar]).max())
    if fit_offset:
        xs[npar] = max(0.01 * scale, abs(x0[npar]))
    try:
        res = least_squares(
            resid,
            x0,
            jac=jac if ev is not None else "2-point",
            method="trf",
            bounds=(lo, hi),
            x_scale=xs,
            ftol=1e-8,
            xtol=1e-8,
            # (scipy's gtol is absolute: at 1e-8 it stopped noise-free SOPDT fits at 1.3e-11
            # of Kp, against the 1e-12 the docs claim)
            gtol=1e-12,
            max_nfev=max_nfev,
        )
    except (ValueError, np.linalg.LinAlgError) as err:
        raise FitError(f"{structure.upper()} (output-error): {err}") from None
    if not np.all(np.isfinite(res.x)):
        raise FitError(f"{structure.upper()} (output-error): the optimiser did not converge")
    n, p = data.n, x0.size
    ssr = float(np.sum(res.fun**2)) * scale**2
    J = np.asarray(res.jac) * scale
    cov = _covariance(J, ssr, n - p, res.fun)
    if cov is not None and y0_stderr and not fit_offset:
        # y0 (the baseline mean) has an error of its own, common to every residual: it moves
        # the estimate by g dy0, g = -(J^T J)^-1 J^T 1
        ones = sw if sw is not None else np.ones(n)
        g = -np.linalg.pinv(J.T @ J) @ (J.T @ ones)
        cov = cov + float(y0_stderr) ** 2 * np.outer(g, g)
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None)) if cov is not None else np.full(p, math.nan)
    quality = _oe_quality(ssr, n, p, scale, resolution, int(res.nfev), bool(res.status > 0))
    if data.weight is not None:
        quality["weighting"] = "time span of each sample of y"
    if fit_offset:
        quality["y_offset"] = float(res.x[npar])
        quality["y_offset_stderr"] = float(sd[npar])
    unc = _uncertainty(structure, res.x[:npar], cov, n - p)
    return _fitted(structure, "output-error", res.x[:npar], unc, quality, gain_unit)


def _output_error_problem(
    structure: str, data: OutputErrorData, fit_offset: bool, hi: np.ndarray
) -> tuple[Any, Any]:
    """The residuals of :func:`fit_output_error` (the model simulated on the logged input
    minus ``y``, plus the offset, weighted, over ``data.scale``) and their exact Jacobian
    (:func:`event_response_jac`, or a forward difference where it has none), as functions of
    the parameters (and the offset)."""
    npar = len(_names(structure))
    ev = data.events
    scale = data.scale
    sw = np.sqrt(data.weight) if data.weight is not None else None

    def resid(x: np.ndarray) -> np.ndarray:
        r = simulate_output((structure, x[:npar]), data) - data.y
        if fit_offset:
            r = r + x[npar]
        if sw is not None:
            r = r * sw
        out: np.ndarray = r / scale
        return out

    def jac(x: np.ndarray) -> np.ndarray:
        """Exact (:func:`event_response_jac`), or a forward difference where it has none."""
        assert ev is not None
        got = event_response_jac(structure, x[:npar], ev.t, ev.dv, data.ty)
        if got is None:
            Jm = _forward_difference(resid, x, hi)
        else:
            Jm = got[1] / scale
            if sw is not None:
                Jm = Jm * sw[:, None]
            if fit_offset:
                Jm = np.column_stack((Jm, (sw if sw is not None else np.ones(data.n)) / scale))
        return Jm

    return resid, jac


def _forward_difference(f: Any, x: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The Jacobian of ``f`` at ``x`` by forward differences (backward at an upper bound)."""
    r0 = f(x)
    cols = []
    for i in range(x.size):
        h = 1e-7 * max(abs(x[i]), 1e-3 * float(np.max(np.abs(x))), 1e-12)
        xi = x.copy()
        xi[i] += h
        if xi[i] > hi[i]:
            xi[i] = x[i] - h
            h = -h
        cols.append((f(xi) - r0) / h)
    return np.column_stack(cols)


def _oe_quality(
    ssr: float, n: int, p: int, scale: float, resolution: float, nfev: int, converged: bool
) -> dict[str, Any]:
    var = max(ssr / n, resolution**2, 1e-300)
    rms = math.sqrt(ssr / n)
    return {
        "rms": rms,
        "nrmse": rms / scale,
        "fit_percent": 100.0 * (1.0 - rms / scale),
        "n_samples": n,
        "n_params": p,
        "aic": n * math.log(var) + 2 * p,
        "bic": n * math.log(var) + p * math.log(n),
        "nfev": nfev,
        "converged": converged,
    }


@dataclass(frozen=True)
class InstantCovariance:
    """The covariance of the switch instants of a joint fit (model parameters eliminated):
    ``s2 (C^-1 + C^-1 B' Si B C^-1)`` with ``C`` the instants' block of the normal matrix,
    ``B`` the parameters' cross block and ``Si`` the inverse Schur complement; kept factored,
    so that a linear combination costs one sparse solve."""

    lu: Any  # scipy.sparse.linalg.SuperLU of C
    cib: np.ndarray  # C^-1 B'  (m x p)
    si: np.ndarray  # Si  (p x p)
    s2: float  # residual variance [y^2, in the fit's scaled units]
    #: the prior's weight of each instant, ``prior_w^2`` [y^2/s^2] (its row's in ``C``)
    prior_w2: np.ndarray | None = None
    #: each instant's direction (+1 rising, -1 falling: the sign of its change of u)
    direction: np.ndarray | None = None
    #: each instant's fitted shift from its reconstructed crossing [s]
    shift: np.ndarray | None = None
    #: the noise of ``y`` over the slope of the model's ``y`` at each instant [s]: what the
    #: noise does to a crossing's time
    noise_time: np.ndarray | None = None

    def var(self, g: np.ndarray) -> float:
        """The variance of ``g . s`` [s^2 g^2]."""
        g = np.asarray(g, float)
        w = self.cib.T @ g
        return float(self.s2 * (g @ self.lu.solve(g) + w @ self.si @ w))

    def solve(self, g: np.ndarray) -> np.ndarray:
        """``(H^-1)_ss g``: the instants' block of the inverse normal matrix applied to ``g``."""
        g = np.asarray(g, float)
        out: np.ndarray = self.lu.solve(g) + self.cib @ (self.si @ (self.cib.T @ g))
        return out

    def crossing_parts(self, g: np.ndarray) -> tuple[float, float, float]:
        """The variance of ``g . s`` [s^2 g^2] with the crossings' errors as they are, by part:
        the fit's (:meth:`var`), the crossings' scatter beyond the prior's, and their error
        common to one direction.

        The prior ties each instant to its crossing as if the crossings' errors were
        independent, of standard deviation ``sqrt(s2 / prior_w2)``.  Their errors are
        ``e_j + c_dir``: a scatter ``e_j`` (measured here by the spread of the fitted shifts
        within each direction; its part counted where it exceeds the prior's) and an error
        ``c_dir`` shared by every crossing of a direction: a part that varies from test to
        test, independent between the directions, of :data:`CROSSING_COMMON` ``[0]`` times
        that spread, and an early bias (the relay switched on a noisy ``e``) of ``[1]`` times
        the time the noise of ``y`` moves a crossing by (``noise_time``, its median over the
        direction), the same factor for both directions.  A shift of every switch alike
        moves the periods' windows with them and leaves ``Kp``: only the rising switches'
        shift against the falling ones' counts, so where the two directions' slopes are
        alike (a small input bias) the bias cancels.  The estimate moves
        with the prior's centres by ``(H^-1)_ss W``, so (the sandwich of the misspecified prior)
        ``Var = s2 g'H^-1 g + q' W (Sigma_x - s2 W^-1) W q``, ``q = (H^-1)_ss g``.
        ``(var, 0, 0)`` without the prior's weights."""
        base = self.var(g)
        if self.prior_w2 is None or self.direction is None or self.shift is None:
            return base, 0.0, 0.0
        wq = self.prior_w2 * self.solve(g)
        scatter = 0.0
        pull, v_r, nt = {}, {}, {}
        for d in (1, -1):
            sel = self.direction == d
            if not np.any(sel):
                return base, scatter, 0.0
            assumed = self.s2 / self.prior_w2[sel]  # [s^2]
            sh = self.shift[sel]
            spread = float(np.var(sh, ddof=1)) if sh.size > 2 else 0.0
            scatter += float(np.sum(wq[sel] ** 2 * (np.maximum(spread, assumed) - assumed)))
            pull[d] = float(np.sum(wq[sel]))  # what the direction's common shift moves g.s by
            v_r[d] = CROSSING_COMMON[0] ** 2 * spread
            nt[d] = 0.0 if self.noise_time is None else float(np.median(self.noise_time[sel]))
        # a shift of every switch alike moves the windows with them (Kp unchanged): only the
        # rising switches' shift against the falling ones' counts, ``(c_up - c_dn) dW / 2``
        dw = 0.5 * (pull[1] - pull[-1])
        bias = CROSSING_COMMON[1] * min(abs(nt[1] - nt[-1]), 1e150) * dw
        return base, scatter, (v_r[1] + v_r[-1]) * dw**2 + bias**2


#: the error shared by the reconstructed crossings of one direction
#: (:meth:`InstantCovariance.crossing_parts`): ``[0]`` times the spread of the fitted shifts
#: within the direction (independent between the directions), and an early bias of ``[1]``
#: times the time the noise of y moves a crossing by (one factor for both directions).
#: Measured against the simulated switches of the coverage_stored grid: each direction's mean
#: crossing error was 0.34-0.90 of the crossings' scatter early and varied by 0.2-0.6 of it;
#: the factors were set on the standardised Kp errors of the FOPDT every 10th scan at N/S 2 %
#: (bias 0.05 h and 0.25 h) and every 5th at N/S 5 % (bias 0.25 h): see docs/method.md
CROSSING_COMMON = (0.3, 1.0)


def _fit_with_instants(
    structure: str,
    data: OutputErrorData,
    start: Mapping[str, float],
    *,
    gain_unit: str,
    resolution: float,
    max_nfev: int,
    fit_offset: bool,
    y0_stderr: float | None,
    noise_std: float,
) -> ModelFit:
    """The output-error fit with every reconstructed switch instant a parameter too.

    A switch reconstructed from a coarse log is placed to within the interpolation of ``y``
    and the controller's (unknown) scan; the plant saw it where it was, and ``y`` after it
    carries that: ``y(t) = sum_j dv_j S(t - s_j - D)``, ``dy/ds_j = -dv_j g(t - s_j - D)``.
    The instants ``s_j`` are fitted together with the model, each inside its log interval and
    tied to its reconstructed value by a prior of a tenth of the interval over ``y``'s
    resolution (``max(noise_std, resolution)``): a clean ``y`` moves them to its response, a
    noisy one leaves them near the crossing.  The Jacobian is sparse (each instant acts on the
    samples after it, up to ten time constants), and the instants' block of the normal matrix
    banded (:func:`_solve_joint`).  The
    model's covariance is that of the parameters with the instants eliminated (the Schur
    complement).  The instants are not counted in ``n_params`` (the same for every
    structure).
    """
    P = _JointFit(structure, data, start, fit_offset, max(noise_std, resolution))
    npar, m, no, n, scale = P.npar, P.m, P.no, data.n, data.scale
    try:
        res = _solve_joint(P, min(max_nfev, 60))
    except (ValueError, np.linalg.LinAlgError) as err:
        raise FitError(f"{structure.upper()} (output-error): {err}") from None
    if not np.all(np.isfinite(res.x)):
        raise FitError(f"{structure.upper()} (output-error): the optimiser did not converge")
    z = res.x
    ry = res.fun[:n]  # the weighted residuals of y (the prior rows follow)
    ssr = float(np.sum(ry**2)) * scale**2
    # covariance of the model parameters (and offset) with the instants eliminated
    p = npar + no
    y0_se = y0_stderr if y0_stderr and not fit_offset else None
    cov, icov = _eliminated_covariance(res.jac, ry, ssr, scale, npar, m, no, P.sw, y0_se)
    if icov is not None:
        icov = replace(
            icov,
            prior_w2=np.broadcast_to(P.prior_w, (m,)) ** 2,
            direction=np.sign(P.dv_m),
            shift=np.array(z[npar : npar + m]),
            noise_time=_noise_time(structure, z, P, max(noise_std, resolution)),
        )
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None)) if cov is not None else np.full(p, math.nan)
    quality = _oe_quality(ssr, n, p, scale, resolution, int(res.nfev), bool(res.status > 0))
    if data.weight is not None:
        quality["weighting"] = "time span of each sample of y"
    shift = z[npar : npar + m]
    quality.update(
        instants_fitted=m,
        instants_nfev=int(res.nfev),
        instant_shift_rms_s=float(np.sqrt(np.mean(shift**2))) if m else 0.0,
        instant_shift_max_s=float(np.max(np.abs(shift))) if m else 0.0,
    )
    if fit_offset:
        quality["y_offset"] = float(z[npar + m])
        quality["y_offset_stderr"] = float(sd[npar])
    unc = _uncertainty(structure, z[:npar], cov, n - p)
    fitted = _fitted(structure, "output-error", z[:npar], unc, quality, gain_unit)
    return replace(fitted, instants=P.times(z)[P.mov], instants_cov=icov)


def _noise_time(structure: str, z: np.ndarray, P: _JointFit, sig_y: float) -> np.ndarray:
    """``sig_y / |dy/dt|`` at each movable instant of the joint fit ``P`` at ``z`` [s]: the
    model's ``y`` (driven by every change of ``u`` before it) is what the relay compared with
    its level, and a noise ``sig_y`` moves the time it crosses by this much."""
    ev, x = P.ev, z[: P.npar]
    t_all = P.times(z)
    age = t_all[P.mov][:, None] - t_all[None, :] - max(float(x[-1]), 0.0)
    _S, g = step_and_impulse(structure, x, age.ravel())
    slope = np.abs((g.reshape(age.shape) * ev.dv[None, :]).sum(axis=1))
    out: np.ndarray = sig_y / np.maximum(slope, 1e-300)
    return out


def _solve_joint(P: _JointFit, max_nfev: int) -> Any:
    """The joint least-squares problem by ``scipy.optimize.least_squares`` (trust-region
    reflective): the Jacobian sparse (the model's columns dense, each instant's a short run of
    the rows after it), the steps by LSMR on it, or with at most :data:`DENSE_JOINT` columns
    by the exact solver (an SVD each step, ``n (p + m)^2``) on its dense form."""
    from scipy.optimize import least_squares

    dense = P.npar + P.m + P.no <= DENSE_JOINT
    return least_squares(
        P.resid,
        P.z0,
        jac=(lambda z: P.jacobian(z, dense=True)) if dense else P.jacobian,
        method="trf",
        tr_solver="exact" if dense else "lsmr",
        bounds=(P.lo, P.hi),
        x_scale=P.x_scale,
        ftol=1e-9,
        xtol=1e-9,
        gtol=1e-9,
        max_nfev=max_nfev,
    )


#: a joint fit with at most this many parameters is solved on its dense Jacobian: on
#: ``bench_field_cost.py`` (2026-12-25, a load of 25 on 2 cores) a joint fit of 115 switches
#: took 0.78 s dense and one of 232 switches 0.21 s by LSMR; at 40 switches (a 20-period test,
#: ``bench_per_test.py``) the two took 0.10 / 0.07 s (FOPDT) and 0.14 / 0.16 s (SOPDT)
DENSE_JOINT = 48


class _JointFit:
    """The least-squares problem of :func:`_fit_with_instants`: the parameters ``z`` are the
    model's, the movable instants' shifts from their reconstructed values [s] (each inside its
    log interval, with a prior of a tenth of the interval over ``y``'s resolution ``sig_y``
    [y]) and, with ``fit_offset``, an offset of ``y``."""

    def __init__(
        self,
        structure: str,
        data: OutputErrorData,
        start: Mapping[str, float],
        fit_offset: bool,
        sig_y: float,
    ) -> None:
        ev = data.events
        assert ev is not None and ev.movable is not None
        assert ev.lo is not None and ev.hi is not None
        self.structure, self.data, self.ev = structure, data, ev
        names = _names(structure)
        self.npar = npar = len(names)
        self.mov = mov = ev.movable
        self.m = m = int(mov.size)
        self.no = no = 1 if fit_offset else 0
        self.fit_offset = fit_offset
        x0 = np.array([float(start[k]) for k in names])
        span = float(data.ty[-1] - data.t0)
        lo_p = np.array([-np.inf] + [0.0] * (npar - 1))
        hi_p = np.array([np.inf] * (npar - 1) + [span])
        x0 = np.clip(x0, lo_p, hi_p)
        self.base = base = ev.t[mov]
        s_lo, s_hi = _ordered_intervals(ev)
        self.lo = np.r_[lo_p, s_lo - base, [-np.inf] * no]
        self.hi = np.r_[hi_p, s_hi - base, [np.inf] * no]
        self.z0 = np.r_[x0, np.zeros(m), [0.0] * no]
        scale = data.scale
        n = data.n
        self.sw = np.sqrt(data.weight) if data.weight is not None else np.ones(n)
        sig_y = max(sig_y, 1e-12 * scale)
        sig_p = np.maximum(0.1 * (ev.hi - ev.lo), 1e-9)
        self.prior_w = sig_y / sig_p  # prior rows in units of y's resolution
        self.dv_m = ev.dv[mov]
        self.x_scale = np.r_[
            np.abs(x0) + 1e-3 * float(np.abs(x0).max()), sig_p, [0.01 * scale] * no
        ]

    def times(self, z: np.ndarray) -> np.ndarray:
        t = self.ev.t.copy()
        t[self.mov] = self.base + z[self.npar : self.npar + self.m]
        out_: np.ndarray = t
        return out_

    def y_resid(self, z: np.ndarray) -> np.ndarray:
        d, npar = self.data, self.npar
        r = event_response(self.structure, z[:npar], self.times(z), self.ev.dv, d.ty) - d.y
        if self.fit_offset:
            r = r + z[npar + self.m]
        out: np.ndarray = r * self.sw / d.scale
        return out

    def resid(self, z: np.ndarray) -> np.ndarray:
        npar, m = self.npar, self.m
        out_: np.ndarray = np.r_[
            self.y_resid(z), self.prior_w * z[npar : npar + m] / self.data.scale
        ]
        return out_

    def jacobian(self, z: np.ndarray, dense: bool = False) -> Any:
        """The Jacobian (sparse CSR, or with ``dense`` an array; columns the model's, the
        instants', the offset's): the model's (and the offset's) columns over the rows of
        ``y``, each instant's on the samples up to ten time constants after it and its own
        row of the prior."""
        from scipy import sparse

        d, npar, m, no, sw, scale = self.data, self.npar, self.m, self.no, self.sw, self.data.scale
        n = d.n
        got = event_response_jac(self.structure, z[:npar], self.times(z), self.ev.dv, d.ty)
        if got is not None:
            Jp = got[1] * (sw / scale)[:, None]
        else:
            rest = z[npar:]
            Jp = _forward_difference(
                lambda p: self.y_resid(np.r_[p, rest]), z[:npar], self.hi[:npar]
            )
        # instants: -dv_j g(t - s_j - D) on the samples up to ten time constants after
        rows, colj, g = _instant_columns(
            self.structure, z[:npar], self.base + z[npar : npar + m], d
        )
        vals = -self.dv_m[colj] * g * sw[rows] / scale
        k = np.arange(m)
        if dense:
            J = np.zeros((n + m, npar + m + no))
            J[:n, :npar] = Jp
            if no:
                J[:n, npar + m] = sw / scale
            J[rows, npar + colj] = vals
            J[n + k, npar + k] = self.prior_w / scale
            return J
        Js = sparse.csc_matrix(
            (np.r_[vals, self.prior_w / scale], (np.r_[rows, n + k], np.r_[colj, k])),
            shape=(n + m, m),
        )
        cols = [sparse.csc_matrix(np.vstack((Jp, np.zeros((m, npar))))), Js]
        if no:
            cols.append(sparse.csc_matrix(np.r_[sw / scale, np.zeros(m)][:, None]))
        return sparse.hstack(cols, format="csr")


def _ordered_intervals(ev: EventInput) -> tuple[np.ndarray, np.ndarray]:
    """The intervals ``[lo, hi]`` [s] the movable instants of ``ev`` may move in: their log
    intervals, each containing its reconstructed instant, cut where two neighbouring changes
    of ``u`` could pass each other (at the midpoint of the two, or at the one that is fixed).
    Switches that chatter lie closer than a log interval: moved past each other they would
    reorder ``u`` (and the decay between them, ``e^{-gap/tau}``, overflow)."""
    assert ev.movable is not None and ev.lo is not None and ev.hi is not None
    t = ev.t
    lo, hi = t.copy(), t.copy()  # the fixed changes stay where they are
    mov = ev.movable
    lo[mov] = np.minimum(ev.lo, t[mov])
    hi[mov] = np.maximum(ev.hi, t[mov])
    fixed = np.ones(t.size, bool)
    fixed[mov] = False
    cross = np.nonzero(hi[:-1] > lo[1:])[0]
    if cross.size:
        a, b = cross, cross + 1
        cut = np.where(fixed[a], t[a], np.where(fixed[b], t[b], 0.5 * (t[a] + t[b])))
        hi[a] = np.minimum(hi[a], cut)
        lo[b] = np.maximum(lo[b], cut)
    s_lo, s_hi = lo[mov], hi[mov]
    # (a bound pair must not be empty: an instant pinned between its neighbours keeps a
    # sliver of room, far below any decay's time scale)
    tiny = 1e-12 * np.maximum(np.abs(t[mov]), 1.0)
    s_hi = np.maximum(s_hi, s_lo + tiny)
    return s_lo, s_hi


def _instant_columns(
    structure: str, x: np.ndarray, s_j: np.ndarray, data: OutputErrorData
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The nonzero entries of the instants' columns of the Jacobian before their factor
    ``-dv_j w / scale``: the impulse response ``g(t - s_j - D)`` of model ``x`` on the
    samples of ``y`` up to ten time constants after each instant ``s_j`` [s] (rows, columns,
    values)."""
    npar = x.size
    D = max(float(x[npar - 1]), 0.0)
    taus = [v for v in x[1 : npar - 1]]
    horizon = 10.0 * max(max(taus) if taus else 0.0, 1e-9)
    s = s_j + D
    a = np.searchsorted(data.ty, s, side="right")
    b = np.searchsorted(data.ty, s + horizon, side="right")
    cnt = b - a
    # the runs a[j] .. b[j] - 1 one after another: each position minus its run's offset
    rows = np.arange(int(cnt.sum())) + np.repeat(a - (np.cumsum(cnt) - cnt), cnt)
    colj = np.repeat(np.arange(s_j.size), cnt)
    _S, g = step_and_impulse(structure, x, data.ty[rows] - s[colj])
    return rows, colj, g


def _eliminated_covariance(
    jac: Any,
    ry: np.ndarray,
    ssr: float,
    scale: float,
    npar: int,
    m: int,
    no: int,
    sw: np.ndarray,
    y0_stderr: float | None,
) -> tuple[np.ndarray | None, InstantCovariance | None]:
    """The covariance of the model parameters (and offset) of a joint fit with its ``m``
    instants eliminated (the Schur complement of their block of the normal matrix; the
    residual variance inflated for lag-1 correlation), plus the effect of the baseline's
    ``y0_stderr`` (common to every residual), and the instants' own covariance; None for
    what a singular block leaves undefined."""
    from scipy import sparse
    from scipy.sparse.linalg import splu

    n = ry.size
    J = sparse.csr_matrix(jac) * scale
    keep = np.r_[np.arange(npar), np.arange(npar + m, npar + m + no)]
    Jp = J[:, keep].toarray()
    Ji = J[:, npar : npar + m].tocsc()
    A = Jp.T @ Jp
    B = (Ji.T @ Jp).T  # p x m
    C = (Ji.T @ Ji).tocsc()
    p = npar + no
    icov = None
    try:
        lu = splu(C)
        CiBt = lu.solve(np.ascontiguousarray(B.T))
        Sch = A - B @ CiBt
        s2 = ssr / max(n - p, 1) * _lag1_inflation(ry)
        Si = np.linalg.pinv(Sch)
        cov = Si * s2
        icov = InstantCovariance(lu, CiBt, Si, s2)
        if y0_stderr:
            ones = np.r_[sw, np.zeros(m)]
            gp = Jp.T @ ones - B @ lu.solve(np.ascontiguousarray(Ji.T @ ones))
            g = -Si @ gp
            cov = cov + float(y0_stderr) ** 2 * np.outer(g, g)
    except (RuntimeError, np.linalg.LinAlgError, ValueError):
        return None, icov
    return cov, icov
