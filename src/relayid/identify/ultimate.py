"""The exact ultimate point: the model's phase crossover corrected by the measured harmonic
next to it (or measured between the bracketing harmonics), its uncertainty, and when it is
withheld as too uncertain or extrapolated."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from .. import fit as _fit
from ..harmonics import Harmonics
from ..plant import Plant
from ..records import ModelFit
from ..results import (
    Correction,
    UltimatePoint,
)


def ultimate_point(
    H: Harmonics | None, plant: Plant | None, model: ModelFit | None = None
) -> UltimatePoint | None:
    """The phase crossover of the identified response (see the module doc).

    Returns None when neither the model nor the harmonics cross -180 degrees.
    """
    pts = list(H.points) if H is not None else []
    if plant is not None and plant.gain < 0:  # a direct-acting loop: work with -G
        from dataclasses import replace

        plant = Plant(plant.num, plant.den, plant.delay, -plant.gain)
        pts = [replace(p, G=-p.G, Y=-p.Y) for p in pts]
    if plant is not None:
        try:
            Ku_m, wu_m = plant.ultimate()
        except ValueError:
            wu_m = math.nan
        if math.isfinite(wu_m):
            got = _model_crossover(plant, model, pts, Ku_m, wu_m) if pts else None
            return got or UltimatePoint(
                Ku_m, wu_m, "phase crossover of the recommended model", Ku_m, wu_m
            )
    return _measured_crossover(pts)


def _model_crossover(
    plant: Plant, model: ModelFit | None, pts: list[Any], Ku_m: float, wu_m: float
) -> UltimatePoint | None:
    """The model's crossover checked against the harmonic nearest to it (in log w: the
    fundamental): the model's own when they agree, else the model's phase corrected by the
    measured/model ratio there; None when the corrected phase does not cross near ``wu_m``."""
    from scipy.optimize import brentq

    near = min(pts, key=lambda p: abs(math.log(p.w / wu_m)))
    r = near.G / complex(plant.freqresp(near.w))
    tol = max(3 * near.stderr / abs(near.G), 0.002) if near.stderr >= 0 else 0.002
    tol = max(tol, 2 * near.interp_error)
    if abs(r - 1) <= tol:  # the model agrees with the point: keep the model's own
        return UltimatePoint(
            Ku_m,
            wu_m,
            "phase crossover of the recommended model (it agrees with "
            f"the measured harmonic k = {near.k} within {100 * tol:.2g} %)",
            Ku_m,
            wu_m,
        )
    dph = math.atan2(r.imag, r.real)

    def f(x: float) -> float:
        return float(plant.phase(x)) + dph + math.pi

    lo, hi = wu_m / 1.5, wu_m * 1.5
    if not f(lo) > 0 > f(hi):
        return None
    wu = brentq(f, lo, hi, xtol=1e-12 * wu_m)
    g = abs(complex(plant.freqresp(wu))) * abs(r)
    desc = f"{model.structure} ({model.method})" if model else "model"
    return UltimatePoint(
        1.0 / g,
        wu,
        f"phase crossover of the recommended {desc} model, corrected "
        f"by the measured/model ratio at the nearest harmonic (k = {near.k})",
        Ku_m,
        wu_m,
        correction=Correction(near.k, abs(r), math.degrees(dph)),
    )


def _measured_crossover(pts: list[Any]) -> UltimatePoint | None:
    """Interpolation between the harmonics that bracket -180 degrees (phase unwrapped along
    k); None when none do."""
    if len(pts) < 2:
        return None
    ph = np.unwrap([math.atan2(p.G.imag, p.G.real) for p in pts])
    ph = ph - 2 * math.pi * math.ceil(ph[0] / (2 * math.pi)) if ph[0] > 0 else ph
    for i in range(len(pts) - 1):
        if ph[i] >= -math.pi > ph[i + 1]:
            x0, x1 = math.log(pts[i].w), math.log(pts[i + 1].w)
            s = (-math.pi - ph[i]) / (ph[i + 1] - ph[i])
            lw = x0 + s * (x1 - x0)
            lm = math.log(pts[i].mag) + s * (math.log(pts[i + 1].mag) - math.log(pts[i].mag))
            wu = math.exp(lw)
            return UltimatePoint(
                math.exp(-lm),
                wu,
                f"interpolated in log w between harmonics {pts[i].k} and {pts[i + 1].k}",
            )
    return None


def ultimate_uncertainty(model: ModelFit, ult: UltimatePoint, H: Harmonics | None) -> UltimatePoint:
    """``ult`` with the standard errors and 95 % intervals of the exact ``Ku`` and ``wu``
    (``ult`` as it is when the model has no covariance).

    The delta method on the model's parameter covariance: the gradient of the model's phase
    crossover with respect to its parameters, by central differences.  When the crossover was
    corrected by the measured harmonic, that harmonic's own relative error is added (on the
    magnitude for ``Ku``; as a phase error, through the model's phase slope, for ``wu``).
    Normal quantiles: the fits rest on thousands of samples.
    """
    if model.covariance is None:
        return ult
    names = list(model.params)
    x = np.array([model.params[k] for k in names], float)
    C = np.array(model.covariance, float)

    def crossover(v: np.ndarray) -> tuple[float, float]:
        pl = _fit.model_plant(model.structure, dict(zip(names, v, strict=True)))
        if pl.gain < 0:
            pl = Plant(pl.num, pl.den, pl.delay, -pl.gain)
        return pl.ultimate()

    try:
        J = np.zeros((2, x.size))
        for i in range(x.size):
            h = 1e-6 * max(abs(x[i]), 1e-3 * float(np.max(np.abs(x))))
            up, dn = x.copy(), x.copy()
            up[i] += h
            dn[i] -= h
            J[:, i] = (np.array(crossover(up)) - np.array(crossover(dn))) / (2 * h)
    except ValueError:
        return ult
    V = J @ C @ J.T
    var_k, var_w = float(V[0, 0]), float(V[1, 1])
    corr = ult.correction
    if corr is not None and H is not None:
        near = next((p for p in H.points if p.k == corr.k), None)
        if near is not None and near.stderr > 0 and abs(near.G) > 0:
            rel = near.stderr / abs(near.G)
            var_k += (rel * ult.Ku) ** 2
            pl = _fit.model_plant(model.structure, model.params)
            w = ult.wu
            slope = (float(pl.phase(w * 1.001)) - float(pl.phase(w / 1.001))) / (w * 0.002)
            if slope != 0:
                var_w += (rel / slope) ** 2
    se_k, se_w = math.sqrt(max(var_k, 0.0)), math.sqrt(max(var_w, 0.0))
    from ..estimate import log_interval

    how = "delta method on the parameter covariance of the model, the intervals in log space "
    how += "(Ku and wu are positive)"
    ku_ci = log_interval(ult.Ku, se_k, 1.96)
    wu_ci = log_interval(ult.wu, se_w, 1.96)
    if corr is not None and ult.model_Ku and ult.model_wu:
        # the model and the measured harmonic disagree by more than their errors (else no
        # correction): one of them is wrong and the data do not say which, so the interval
        # spans the model's own crossover with its interval too (on the 2.3-period test of
        # issue 31 the harmonic of the unsettled periods was 1 % off: the corrected Ku's
        # interval of +-0.35 % held the plant's in 2 of 10 seeds, the model's own point 0.1 %)
        own = (math.sqrt(max(V[0, 0], 0.0)), math.sqrt(max(V[1, 1], 0.0)))
        ku_ci = _union(ku_ci, log_interval(ult.model_Ku, own[0], 1.96))
        wu_ci = _union(wu_ci, log_interval(ult.model_wu, own[1], 1.96))
        how += "; spanning the model's own crossover too (the correction by the measured "
        how += "harmonic is larger than their errors: one of them is off)"
    return replace(
        ult,
        uncertainty=how,
        Ku_stderr=se_k,
        Ku_ci95=ku_ci,
        wu_stderr=se_w,
        wu_ci95=wu_ci,
    )


def _union(
    a: tuple[float, float] | None, b: tuple[float, float] | None
) -> tuple[float, float] | None:
    """The smallest interval holding both (None when either is undefined)."""
    if a is None or b is None:
        return None
    return (min(a[0], b[0]), max(a[1], b[1]))


#: an exact ultimate point whose 95 % interval is wider than this fraction either way is not
#: given as the ultimate point (warning ``ultimate-uncertain``)
ULTIMATE_MAX_REL_HALF_WIDTH = 0.5


#: ... and so is a crossing more than this fraction of the fundamental beyond the highest
#: harmonic used: the model extrapolated past the measured response (a crossing at 1.04 w0
#: with only k = 1 measured, on a log of y too coarse for k = 3, is 0.4 % from the truth; the
#: field case of issue 31 lay past its highest harmonic with a 95 % interval of [-56, 73])
ULTIMATE_EXTRAPOLATION = 0.25


def ultimate_doubt(ult: UltimatePoint, H: Harmonics | None) -> str | None:
    """Why ``ult`` cannot be given as the ultimate point, and which harmonics would settle
    it; None when it can.  Doubtful: a 95 % interval of ``Ku`` or ``wu`` wider than
    +-``ULTIMATE_MAX_REL_HALF_WIDTH`` (``1.96 stderr`` against the value), or a crossing more
    than ``ULTIMATE_EXTRAPOLATION w0`` beyond the highest harmonic used (the model extrapolated
    past the measured response)."""
    why = []
    for key, v, se in (("Ku", ult.Ku, ult.Ku_stderr), ("wu", ult.wu, ult.wu_stderr)):
        if se is not None and v > 0 and 1.96 * se > ULTIMATE_MAX_REL_HALF_WIDTH * v:
            why.append(f"its {key} is uncertain by +-{100 * 1.96 * se / v:.3g} % (95 %)")
    pts = list(H.points) if H is not None else []
    top = max(pts, key=lambda p: p.w) if pts else None
    w0 = H.w0 if H is not None else math.nan
    beyond = top is not None and ult.wu > top.w + ULTIMATE_EXTRAPOLATION * w0
    if beyond and top is not None:
        why.append(
            f"the crossing (wu {ult.wu:.4g} rad/s) lies beyond the highest harmonic used "
            f"(k = {top.k}, {top.w:.4g} rad/s): extrapolated"
        )
    if not why:
        return None
    return "; ".join(why) + "; " + _settling_harmonics(ult, H)


def _settling_harmonics(ult: UltimatePoint, H: Harmonics | None) -> str:
    """Which harmonics would settle the crossing: the two that bracket ``wu``, with what kept
    them out (and what would bring them in)."""
    if H is None or not H.w0 > 0:
        return "the harmonics next to the crossing would settle it (none were measured)"
    r = ult.wu / H.w0
    lo, hi = max(1, math.floor(r)), max(1, math.ceil(r))
    if hi == lo:
        hi = lo + 1
    skipped = dict(H.skipped)
    said = []
    for k in (lo, hi):
        why = skipped.get(k)
        if why is None:
            state = "used" if k in H.used else "not examined"
            said.append(f"k = {k} ({state})")
            continue
        cure = "more periods or less noise"
        if "input amplitude" in why:
            cure = "a biased relay (input or output bias) excites it"
        elif "samples of y" in why:
            cure = "a faster log of y"
        elif "interpolation" in why:
            cure = "a faster log of y, or more periods"
        said.append(f"k = {k} (skipped: {why}; {cure})")
    return (
        f"the crossing lies at {r:.3g} times the fundamental: the harmonics that bracket it, "
        + " and ".join(said)
        + ", measured with tight intervals would settle it"
    )
