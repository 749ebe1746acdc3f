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
    sign), and a shift of ``y0`` by 1e-3 turned the term off on Example 3.  The value is not
    taken from the fit with ``L``: there the transient moves the input areas and window
    lengths of the first windows as well, and ``c`` came out 15 % off (-5.73 for
    ``-tau1 tau2 = -5``)."""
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
    if not all(np.all(np.isfinite(c)) for c in (iy, iu, dm, *nuisance)):
        return zero, zero
    # the slope term's coefficient and error after the other columns are projected out
    # (Frisch-Waugh-Lovell; the input areas and window lengths may be collinear, e.g. where
    # the duty of u is the same in every window: lstsq takes the span they have)
    others = [c / n_c for c in (iu, *nuisance) if (n_c := float(np.linalg.norm(c))) > 0]
    if not others or not float(np.linalg.norm(dm)) > 0:
        return zero, zero
    Z = np.column_stack(others)
    rank = int(np.linalg.matrix_rank(Z))
    dof = n - rank - 1
    if dof < 2:
        return zero, zero
    rd = dm - Z @ np.linalg.lstsq(Z, dm, rcond=None)[0]
    ry = iy - Z @ np.linalg.lstsq(Z, iy, rcond=None)[0]
    dd = float(rd @ rd)
    if not dd > 1e-12 * float(dm @ dm):  # the slope changes with the other columns
        return zero, zero
    c = float(rd @ ry) / dd
    r = ry - c * rd
    var_c = float(r @ r) / dof / dd
    from scipy.special import stdtrit

    if not abs(c) > float(stdtrit(dof, 1 - level / 2)) * math.sqrt(var_c):
        return zero, zero
    return c * dm, math.sqrt(var_c) * dm
