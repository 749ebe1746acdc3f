"""The part of the area ratio's window areas that an unfinished transient leaves in them (issue
33): the windows run crossing to crossing of one level of ``y``, which fixes all of the state
of a first-order lag but not the slope of a second-order one."""

from __future__ import annotations

import math

import numpy as np

#: the two-sided level at which the slope term of :func:`transient_terms` must be significant
TRANSIENT_LEVEL = 1e-3
#: the samples of ``y`` a period needs for the slopes at the crossings (a parabola over 2 % of
#: a period each side): on Example 1 at 20 samples a period the slopes' errors, which follow
#: the sampling's phase as the crossings' do, passed for a transient and moved ``Kp`` by 52 %
TRANSIENT_SCANS = 100


def transient_terms(
    iy: np.ndarray, iu: np.ndarray, dm: np.ndarray, nuisance: tuple[np.ndarray, ...] = ()
) -> tuple[np.ndarray, np.ndarray]:
    """The part of each window's ``int (y - y0) dt`` that an unfinished transient leaves in it,
    and each part's share of the standard error (zeros where none is seen).

    The slope term is taken where it is significant at :data:`TRANSIENT_LEVEL` with the
    ``nuisance`` columns fitted too (``period_values`` gives the window lengths ``L``: an
    operating point other than the baseline's, so that the decision does not depend on
    ``y0``), its value and error from the fit against the baseline ``(u0, y0)`` alone.  With
    the baseline's fit deciding, a drift, whose crossings move along the waveform and change
    the slope by the same amount in every window, passed for a transient (on
    ``e^{-2s}/(10s+1)`` with ``y`` drifting by 2e-4/s: ``c`` -2.5e3, ``Kp`` of the wrong
    sign), so did a second phase's offset from ``y0`` (a two-step test on a Hammerstein plant:
    the interval missed the true chord by 3.7e-4 of it), and a shift of ``y0`` by 1e-3 turned
    the term off on Example 3.  The value is not taken from the fit with ``L``: there the
    transient moves the input areas and window lengths of the first windows as well, and
    ``c`` came out 15 % off (-5.73 for ``-tau1 tau2 = -5``)."""
    if nuisance and not np.any(_fit(iy, iu, dm, nuisance)[0]):
        return np.zeros(iy.size), np.zeros(iy.size)
    return _fit(iy, iu, dm, level=1.0 if nuisance else TRANSIENT_LEVEL)


def transient_dy0(iu: np.ndarray, dm: np.ndarray, length: np.ndarray) -> np.ndarray:
    """How each window's transient part moves with ``y0`` [s]: ``y0 + d`` takes ``d L`` off the
    areas, and the slope coefficient of :func:`_fit` by ``d`` times that of ``L`` regressed on
    the same columns (so that ``Kp``'s sensitivity to ``y0`` stays exact)."""
    X = np.column_stack([iu, dm])
    coef = np.linalg.lstsq(X, length, rcond=None)[0]
    out: np.ndarray = -float(coef[1]) * dm
    return out


def _fit(
    iy: np.ndarray,
    iu: np.ndarray,
    dm: np.ndarray,
    nuisance: tuple[np.ndarray, ...] = (),
    level: float = TRANSIENT_LEVEL,
) -> tuple[np.ndarray, np.ndarray]:
    """The slope term of the windows' areas and each window's share of its standard error
    (zeros where it is not significant).

    For a linear plant ``int y = Kp int u - [c . x]`` over a window, ``x`` the plant's state at
    the window's ends.  Crossing to crossing of one level fixes ``y`` at both ends, which is
    all of the state of a first-order lag; for a higher order the rest of the state (the slope
    of ``y``, for a second order all of it) differs from the first crossing to the last until
    the oscillation has settled, and the sum of the windows keeps ``c_1 (m_last - m_first)``:
    on a noise-free SOPDT ``1/((10s+1)(4s+1)) e^{-2s}`` under an output-biased relay, its six
    windows from the first period that met the settling tolerance gave ``Kp`` 9.7e-4 high
    against an interval of 2.3e-4 to 1.7e-3 (the residuals do not show a transient
    that decays the same way in every window: fitting ``Kp`` takes it up).  The windows'
    areas are regressed on their input areas and their changes of slope ``dm``,
    ``iy = Kp iu + c dm`` (plus the ``nuisance`` columns, if any); where ``c`` is significant at
    :data:`TRANSIENT_LEVEL` (a transient seen, not noise) ``c dm`` is the transient's part
    (``c`` came out at ``-tau1 tau2 = -40``, ``Kp`` within 2e-6), and ``se(c) dm`` its
    error, summed over the windows of a ``Kp``: ``se(c)^2 (sum dm)^2`` the variance it adds
    to the area ratio's numerator.  Two residual degrees of freedom at least."""
    n = int(iy.size)
    zero = np.zeros(n)
    cols = [iu, dm, *nuisance]
    p = len(cols)
    if n < p + 2 or not all(np.all(np.isfinite(c)) for c in (iy, *cols)):
        return zero, zero
    norms = [float(np.linalg.norm(c)) for c in cols]
    if norms[0] == 0 or norms[1] == 0:
        return zero, zero
    X = np.column_stack([c / (s if s > 0 else 1.0) for c, s in zip(cols, norms, strict=True)])
    xtx = X.T @ X
    if np.linalg.cond(xtx) > 1e12:  # the slope changes with the other columns: no slope term
        return zero, zero
    coef = np.linalg.solve(xtx, X.T @ iy)
    r = iy - X @ coef
    s2 = float(r @ r) / (n - p)
    var_c = s2 * float(np.linalg.inv(xtx)[1, 1])
    from scipy.special import stdtrit

    if not abs(coef[1]) > float(stdtrit(n - p, 1 - level / 2)) * math.sqrt(var_c):
        return zero, zero
    sd = norms[1]
    c = float(coef[1]) / sd
    return c * dm, math.sqrt(var_c) / sd * dm
