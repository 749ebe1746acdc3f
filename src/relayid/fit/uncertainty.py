"""What a least-squares fit reports: the parameters in canonical order, their covariance (the
Gauss-Newton ``s^2 (J^T J)^-1``, inflated for lag-1 correlated residuals), standard errors and
95 % intervals (times in log space), as a :class:`~relayid.records.ModelFit`."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .._numerics.lti import _names
from .._numerics.stats import log_interval, t975
from ..records import ModelFit
from .structures import structure_units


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
