"""The model structures (FOPDT, SOPDT, IPDT, FOIPDT) and their exact responses to an input held
between arbitrary instants (irregular and coarse logs): the fits, the sampling's curve through
a coarse log and the simulated relay loop all use them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import FitError

__all__ = [
    "STRUCTURES",
    "INTEGRATING",
    "EventInput",
    "event_input",
    "first_order_recursion",
    "event_response",
    "event_response_jac",
]


#: parameter names of each model structure (python-control's naming of the structures)
STRUCTURES: dict[str, tuple[str, ...]] = {
    "fopdt": ("Kp", "tau", "D"),  # Kp e^{-Ds} / (tau s + 1)
    "sopdt": ("Kp", "tau1", "tau2", "D"),  # Kp e^{-Ds} / ((tau1 s + 1)(tau2 s + 1))
    "ipdt": ("Kv", "D"),  # Kv e^{-Ds} / s
    "foipdt": ("Kv", "tau", "D"),  # Kv e^{-Ds} / (s (tau s + 1))
}


INTEGRATING = frozenset({"ipdt", "foipdt"})


def _names(structure: str) -> tuple[str, ...]:
    try:
        return STRUCTURES[structure]
    except KeyError:
        raise FitError(
            f"unknown model structure {structure!r} (known: {', '.join(STRUCTURES)})"
        ) from None


@dataclass(frozen=True)
class EventInput:
    """``u - u0`` as a step signal of arbitrary instants: it changes by ``dv[j]`` at ``t[j]``.

    ``movable`` (indices into ``t``) are relay switches reconstructed from a coarse log; each
    lies inside its log interval ``[lo, hi]``, and an output-error fit may move it there
    (:func:`fit_output_error` with ``fit_instants``).
    """

    t: np.ndarray  # [s] sorted
    dv: np.ndarray
    movable: np.ndarray | None = None
    lo: np.ndarray | None = None
    hi: np.ndarray | None = None


def event_input(tu: np.ndarray, u: np.ndarray, u0: float, start: float, end: float) -> EventInput:
    """The changes of a step signal ``u`` over ``[start, end]`` (the value held at ``start``
    enters as a change from ``u0`` at ``start``)."""
    i0 = max(int(np.searchsorted(tu, start, side="right")) - 1, 0)
    i1 = int(np.searchsorted(tu, end, side="right"))
    tw = np.r_[start, tu[i0 + 1 : i1]]
    vw = np.r_[u[i0], u[i0 + 1 : i1]] - u0
    dv = np.diff(np.r_[0.0, vw])
    keep = dv != 0
    return EventInput(np.ascontiguousarray(tw[keep]), np.ascontiguousarray(dv[keep]))


def _expo_sums(
    s: np.ndarray, dv: np.ndarray, t: np.ndarray, tau: float, second: bool
) -> tuple[np.ndarray, np.ndarray | None]:
    """``z0(t) = sum_{s_j <= t} dv_j e^{-(t - s_j)/tau}`` and, with ``second``, ``z1(t) = sum
    dv_j (t - s_j) e^{-(t - s_j)/tau}``, exactly, in time linear in the samples and changes.

    At the changes themselves the sums obey first-order recursions,
    ``Z_k = c_k Z_{k-1} + dv_k`` and ``W_k = c_k (W_{k-1} + g_k Z_{k-1})`` with the gaps
    ``g_k = s_k - s_{k-1}`` and ``c_k = e^{-g_k/tau} <= 1``
    (:func:`first_order_recursion`); at an observation they are carried forward
    from the last change at or before it, ``z0 = e^{-a/tau} Z_k`` and
    ``z1 = e^{-a/tau} (W_k + a Z_k)`` (``a`` its age).
    Every factor is a decay, so nothing grows that rounding could amplify.  (It replaced a
    first-order filter on a uniform grid as fine as the observations: equal to 3e-13 of the
    sums' scale over 300 random cases, 2.5-4x faster.)
    """
    n_t = t.size
    z0 = np.zeros(n_t)
    z1 = np.zeros(n_t) if second else None
    if s.size == 0 or n_t == 0 or not tau > 0:
        return z0, z1
    gap = np.diff(s)
    c = np.exp(-gap / tau)
    Z = first_order_recursion(c, np.asarray(dv, float))
    k = np.searchsorted(s, t, side="right") - 1
    has = k >= 0
    kk = k[has]
    age = t[has] - s[kk]
    dec = np.exp(-age / tau)
    z0[has] = dec * Z[kk]
    if second:
        assert z1 is not None
        W = first_order_recursion(c, _after_zero(c * gap * Z[:-1]))
        z1[has] = dec * (W[kk] + age * Z[kk])
    return z0, z1


def _after_zero(v: np.ndarray) -> np.ndarray:
    """``np.r_[0.0, v]`` for a 1-d float array, at a tenth of its call's cost (``np.r_``
    parses its index each call: 2,300 calls took 0.1 s of a 20-period test's identification
    in ``bench_per_test.py``)."""
    out = np.empty(v.size + 1)
    out[0] = 0.0
    out[1:] = v
    return out


#: first-order recursions up to this many terms run as a Python loop (longer: LAPACK dtbtrs)
LOOP_TERMS = 32


def first_order_recursion(c: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``Z`` with ``Z_0 = r_0`` and ``Z_k = c_{k-1} Z_{k-1} + r_k`` (``c`` one shorter than
    ``r``): the forward substitution, one multiply-add a step (with decays ``0 <= c <= 1``
    nothing grows).  scipy has no filter with a coefficient per sample; this is the unit
    lower-bidiagonal solve by LAPACK's ``dtbtrs`` (``scipy.linalg.lapack``), but up to
    :data:`LOOP_TERMS` terms a Python loop, whose call costs less (measured on the 2-core
    benchmark machine: 0.9 against 2.2 us at 4 terms, 1.7 against 2.4 us at 16, 3.3 against
    2.7 us at 40, 48 against 8.6 us at 512)."""
    rr = np.asarray(r, float).reshape(-1)
    cc = np.asarray(c, float).reshape(-1)
    m = rr.size
    if cc.size != max(m - 1, 0):
        raise ValueError("first_order_recursion: c must be one shorter than r")
    if m <= 1:
        return np.array(rr, float)
    if m <= LOOP_TERMS:
        out = rr.tolist()
        z = out[0]
        for k, ck in enumerate(cc.tolist(), 1):
            z = ck * z + out[k]
            out[k] = z
        return np.array(out, float)
    from scipy.linalg.lapack import dtbtrs

    ab = np.zeros((2, m))
    ab[0] = 1.0
    ab[1, :-1] = -cc
    y, info = dtbtrs(ab, rr, uplo="L", diag="U")
    if info != 0:  # pragma: no cover - a unit diagonal is never singular
        raise ValueError(f"first_order_recursion: LAPACK dtbtrs failed ({info})")
    res: np.ndarray = np.asarray(y, float).reshape(m)
    return res


def _step_terms(structure: str, vals: Sequence[float]) -> list[tuple[str, float, float]]:
    """The unit-step response of ``structure`` (dead time left out) as a sum of terms
    ``(kind, c, tau)``: ``c``, ``c t``, ``c e^{-t/tau}`` or ``c t e^{-t/tau}`` for the kinds
    ``"1"``, ``"t"``, ``"e"``, ``"te"``."""
    terms: list[tuple[str, float, float]] = []
    if structure == "fopdt":
        K, tau = vals[0], max(vals[1], 0.0)
        terms = [("1", K, 0.0), ("e", -K, tau)]
    elif structure == "sopdt":
        K, t1, t2 = vals[0], max(vals[1], 0.0), max(vals[2], 0.0)
        t1, t2 = max(t1, t2), min(t1, t2)
        if t1 == 0.0:
            terms = [("1", K, 0.0)]
        elif t1 - t2 <= 1e-5 * t1:
            tau = 0.5 * (t1 + t2)
            terms = [("1", K, 0.0), ("e", -K, tau), ("te", -K / tau, tau)]
        else:
            terms = [("1", K, 0.0), ("e", -K * t1 / (t1 - t2), t1), ("e", K * t2 / (t1 - t2), t2)]
    elif structure == "ipdt":
        terms = [("t", vals[0], 0.0)]
    elif structure == "foipdt":
        K, tau = vals[0], max(vals[1], 0.0)
        terms = [("t", K, 0.0), ("1", -K * tau, 0.0), ("e", K * tau, tau)]
    else:
        _names(structure)
    return terms


def event_response(
    structure: str,
    x: np.ndarray | Sequence[float],
    t_ev: np.ndarray,
    dv: np.ndarray,
    t_obs: np.ndarray,
) -> np.ndarray:
    """The output (``y - y0``) of ``structure`` with parameters ``x`` at ``t_obs`` for an input
    held between the instants ``t_ev`` (changes ``dv``), from rest: exact, by superposition of
    the model's step responses ``y(t) = sum_j dv_j S(t - t_j - D)`` (:func:`_step_terms`)."""
    vals = [float(v) for v in x]
    D = max(vals[-1], 0.0)
    ref = float(t_obs[0]) if t_obs.size else 0.0
    s = np.asarray(t_ev, float) + D - ref
    tt = np.asarray(t_obs, float) - ref
    out = np.zeros(tt.size)
    if s.size == 0:
        return out
    idx = np.searchsorted(s, tt, side="right")
    c0 = _after_zero(np.cumsum(dv))
    for kind, c, tau in _step_terms(structure, vals):
        if c == 0.0:
            continue
        if kind == "1":
            out += c * c0[idx]
        elif kind == "t":
            c1 = _after_zero(np.cumsum(dv * s))
            out += c * (tt * c0[idx] - c1[idx])
        elif tau > 0:
            z0, z1 = _expo_sums(s, dv, tt, tau, kind == "te")
            out += c * (z1 if kind == "te" and z1 is not None else z0)
    return out


def event_response_jac(
    structure: str,
    x: np.ndarray | Sequence[float],
    t_ev: np.ndarray,
    dv: np.ndarray,
    t_obs: np.ndarray,
) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`event_response` (the same floating-point sums: equal to the last bit, so that a
    fit may take its residuals from here and keep the Jacobian for the step) and its Jacobian
    with respect to the parameters ``x`` (columns
    in :data:`STRUCTURES` order), exactly, from the same exponential sums: with
    ``z0(tau) = sum dv_j e^{-age_j/tau}`` and ``z1(tau) = sum dv_j age_j e^{-age_j/tau}``
    (``age_j = t - t_j - D``), ``d z0/d tau = z1/tau^2`` and ``d z0/d D = z0/tau``.  One
    evaluation instead of the ``1 + p`` of a finite difference.  FOPDT, SOPDT with distinct
    time constants, IPDT and FOIPDT (:func:`_integrating_jac`); None for the repeated-pole
    SOPDT (the caller differences it) and at a bound where a parameter is clipped (``tau <=
    0``, ``D < 0``)."""
    vals = [float(v) for v in x]
    if structure not in STRUCTURES or vals[-1] < 0 or min(vals[1:-1], default=1.0) <= 0:
        return None
    if structure in INTEGRATING:
        return _integrating_jac(structure, vals, t_ev, dv, t_obs)
    D = vals[-1]
    ref = float(t_obs[0]) if t_obs.size else 0.0
    s = np.asarray(t_ev, float) + D - ref
    tt = np.asarray(t_obs, float) - ref
    n = tt.size
    J = np.zeros((n, len(vals)))
    if s.size == 0:
        return np.zeros(n), J
    c0 = _after_zero(np.cumsum(dv))[np.searchsorted(s, tt, side="right")]
    K = vals[0]
    if structure == "fopdt":
        tau = vals[1]
        z0, z1 = _expo_sums(s, dv, tt, tau, True)
        assert z1 is not None
        J[:, 0] = c0 - z0
        J[:, 1] = -K * z1 / (tau * tau)
        J[:, 2] = -K * z0 / tau
        return K * c0 + (-K) * z0, J  # (event_response's sum, term by term: the same bits)
    t1, t2 = vals[1], vals[2]
    swap = t1 < t2
    if swap:
        t1, t2 = t2, t1
    d = t1 - t2
    if d <= 1e-5 * t1:
        return None  # the repeated-pole form: differenced
    za, za1 = _expo_sums(s, dv, tt, t1, True)
    zb, zb1 = _expo_sums(s, dv, tt, t2, True)
    assert za1 is not None and zb1 is not None
    A, B = -K * t1 / d, K * t2 / d  # y = K c0 + A za + B zb
    y = K * c0 + A * za + B * zb
    J[:, 0] = y / K if K != 0 else c0 - t1 / d * za + t2 / d * zb
    dd = d * d
    j1 = K * t2 / dd * za + A * za1 / (t1 * t1) - K * t2 / dd * zb  # d/d t1 (larger)
    j2 = -K * t1 / dd * za + K * t1 / dd * zb + B * zb1 / (t2 * t2)  # d/d t2 (smaller)
    J[:, 1], J[:, 2] = (j2, j1) if swap else (j1, j2)
    J[:, 3] = A * za / t1 + B * zb / t2
    return y, J


def _integrating_jac(
    structure: str, vals: list[float], t_ev: np.ndarray, dv: np.ndarray, t_obs: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`event_response_jac` of the IPDT ``(Kv, D)`` and the FOIPDT ``(Kv, tau, D)``:
    ``y = Kv (r - tau c0 + tau z0)`` with the ramp ``r = sum dv_j age_j`` and ``c0 = sum
    dv_j`` over the changes before ``t`` (``tau = 0``: the IPDT), so ``dy/dtau = Kv (z0 - c0
    + z1/tau)`` and ``dy/dD = Kv (z0 - c0)``.  (Against the forward difference these fits had
    before: their iterations cost one simulation instead of three or four; on
    ``bench_per_test.py`` the four integrating fits of a test took 0.03-0.06 s.)"""
    K, D = vals[0], vals[-1]
    ref = float(t_obs[0]) if t_obs.size else 0.0
    s = np.asarray(t_ev, float) + D - ref
    tt = np.asarray(t_obs, float) - ref
    J = np.zeros((tt.size, len(vals)))
    if s.size == 0:
        return np.zeros(tt.size), J
    idx = np.searchsorted(s, tt, side="right")
    c0 = _after_zero(np.cumsum(dv))[idx]
    ramp = tt * c0 - _after_zero(np.cumsum(dv * s))[idx]
    if structure == "ipdt":
        J[:, 0] = ramp
        J[:, 1] = -K * c0
        return K * ramp, J
    tau = vals[1]
    z0, z1 = _expo_sums(s, dv, tt, tau, True)
    assert z1 is not None
    J[:, 0] = ramp + tau * (z0 - c0)
    J[:, 1] = K * (z0 - c0 + z1 / tau)
    J[:, 2] = K * (z0 - c0)
    return K * ramp + (-K * tau) * c0 + (K * tau) * z0, J  # (event_response's terms' bits)
