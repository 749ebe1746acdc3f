"""Simulation of the model structures for the output-error fits: on a zero-order hold grid here
(the exact ZOH filter of a plant, and of a structure in closed form); on an input held between
arbitrary instants (irregular and coarse logs) exactly in :mod:`relayid._numerics.lti`."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .._numerics.lti import _step_terms, event_response
from ..errors import FitError
from ..plant import Plant
from .oe_data import OutputErrorData


def zoh_filter(plant: Plant, Ts: float) -> tuple[np.ndarray, np.ndarray, int]:
    """``(b, a, d)``: the plant driven by a zero-order hold at ``Ts`` and sampled at the hold
    instants, exactly, as ``y = z^{-d} b(z^-1)/a(z^-1) v`` (``scipy.signal.lfilter`` on the
    input delayed by ``d`` whole samples).  The dead time ``D = d Ts + theta`` is exact: the
    fractional part is the two-tap split of the held input (``theta`` seconds of ``v[k-d-1]``, then
    ``v[k-d]``; see :func:`relayid.simulate.discretize`).  ``y[k]`` sees the input held before
    ``t_k``.
    """
    from scipy.signal import ss2tf

    from ..simulate import discretize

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
