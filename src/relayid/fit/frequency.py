"""Method ``"frequency"`` (issue 5): weighted least squares on the exact points of the frequency
response (:mod:`relayid.harmonics`) plus the DC gain, started from the fundamental."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from .._numerics.lti import INTEGRATING, _names
from ..errors import FitError
from ..records import ModelFit
from .structures import model_freqresp, model_freqresp_jac
from .uncertainty import _covariance, _fitted, _uncertainty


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
    # integrating: G1 = Kv e^{-j w D} / (j w (j w tau + 1)); a relay cycle's lag is about
    # 180 deg: Re G1 < 0 for Kv > 0, as for the self-regulating structures above.  (The sign
    # was read off Im G1, which is 0 up to rounding at exactly -180 deg: a noise-free IPDT's
    # exact point gave Kv -0.19 for 0.3, D 12 for 4.)
    sign = 1.0 if G1.real <= 0 else -1.0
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
