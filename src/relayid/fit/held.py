"""The output-error fit with the input as logged (the switch instants held): the model simulated
on the logged ``u`` and fitted to the logged ``y`` by nonlinear least squares, with exact
Jacobians on events; its quality figures."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from .._numerics.lti import _names, event_response_jac
from ..errors import FitError
from ..records import ModelFit
from .oe_data import OutputErrorData
from .simulation import simulate_output
from .uncertainty import _covariance, _fitted, _uncertainty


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
    # the model's Jacobian at the last residuals' parameters: on events both come from one
    # evaluation (event_response_jac's y is event_response's to the bit), and the solver asks
    # for the Jacobian where it evaluated the residuals last (0.44 of 0.93 ms an iteration of
    # an FOPDT's held fit on bench_per_test.py's tests)
    last: dict[str, Any] = {}

    def model_y(x: np.ndarray) -> np.ndarray:
        got = None if ev is None else event_response_jac(structure, x[:npar], ev.t, ev.dv, data.ty)
        if got is None:
            last.clear()
            return simulate_output((structure, x[:npar]), data)
        last["x"], last["J"] = np.array(x[:npar]), got[1]
        return got[0]

    def resid(x: np.ndarray) -> np.ndarray:
        r = model_y(x) - data.y
        if fit_offset:
            r = r + x[npar]
        if sw is not None:
            r = r * sw
        out: np.ndarray = r / scale
        return out

    def jac(x: np.ndarray) -> np.ndarray:
        """Exact (:func:`event_response_jac`), or a forward difference where it has none."""
        assert ev is not None
        if "x" in last and np.array_equal(last["x"], x[:npar]):
            got: Any = (None, last["J"])
        else:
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
