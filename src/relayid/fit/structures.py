"""The model structures as plants and responses: parameter units, the
:class:`~relayid.plant.Plant` of a fitted model, the frequency response and its Jacobian, the
unit-step and impulse responses."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .._numerics.lti import INTEGRATING, _names, _step_terms
from ..plant import Plant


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
        den = tau * s + 1
    elif structure == "sopdt":
        K, t1, t2, D = x
        den = (t1 * s + 1) * (t2 * s + 1)
    elif structure == "ipdt":
        K, D = x
        den = s
    else:
        K, tau, D = x
        den = s * (tau * s + 1)
    out_: np.ndarray = K * np.exp(-D * s) / den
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
