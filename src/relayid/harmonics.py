"""Harmonic analysis of a relay test: exact points of the frequency response.

Over the settled whole periods of a relay test the limit cycle is periodic, with fundamental
``w0 = 2 pi / Pu``.  The Fourier coefficients of ``u`` and ``y`` at ``k w0`` give points of the
plant's frequency response that owe nothing to the describing-function approximation::

    G(j k w0) = Y_k / U_k,     X_k = (2/P) int_period (x(t) - x0) e^{-j k w0 (t - t_start)} dt

Each signal is integrated on its own timestamps, exactly for what it is:

* ``u`` is a step-hold signal (a controller output holds its value until the next sample): its
  Fourier integral is a closed-form sum over the held segments -- no quadrature error at all;
* ``y`` is a measurement, linear between samples: the integral of each linear piece against
  ``e^{-j w t}`` is closed form too.  Linear interpolation attenuates a harmonic by
  ``sinc^2(w Ts / 2)``, but the aliased higher harmonics of a relay cycle add back what it takes:
  for a plant of relative degree one (``y`` kinked at the switches: FOPDT) the two cancel exactly,
  for a smoother ``y`` the error is at most ``(k w0 Ts)^2 / 12`` -- 0.8 % at 20 samples per
  cycle.  No correction is applied; below 20 samples a cycle the bound is carried.

Every settled period gives its own coefficients (with its own length, so the basis is orthogonal
over it); the point estimate is the ratio of the summed coefficients at the mean frequency, and
its standard error is the period-to-period scatter of the per-period ratios over ``sqrt(n)``.

Which harmonics carry information is decided by the evidence at each one, never by the
baseline options (the coefficients ``k >= 1`` over whole periods do not see a constant offset
of ``u`` or ``y``): an ideal relay's square wave has only odd harmonics, ``|U_k| = 4h/(k pi)``;
a biased relay's unequal half periods also excite the even ones (``A_n``, n even, of the
paper's Eq. 23).  A harmonic is used when its input amplitude is at least ``min_input_ratio``
of the fundamental's, it has at least ``coarse_samples_per_cycle`` samples of the *logged*
``y`` a cycle (a model's curve between coarse samples is the model, not evidence), and its
relative uncertainty -- the period-to-period standard error and, below
``min_samples_per_cycle`` samples a cycle, the interpolation bound in quadrature -- is at most
``max_rel_stderr``; every skipped harmonic keeps its reason.  So the harmonic where the phase
crosses -180 degrees is kept at 12 samples a cycle when its interval is usable (a fixed rule
of 20 dropped it, and the report then said there was no crossover).  A compressed or
exception-reported ``y`` has no samples-a-cycle floor and carries, at each harmonic, the bound
of the error of the straight lines between its archived points that those points themselves
give (:func:`compression_bounds`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# the transforms over windows (re-exported: harmonics.fourier_linear ...)
from ._numerics.fourier import PER_WINDOW_SAMPLES as PER_WINDOW_SAMPLES
from ._numerics.fourier import _f12 as _f12
from ._numerics.fourier import fourier_linear as fourier_linear
from ._numerics.fourier import fourier_linear_fundamental as fourier_linear_fundamental
from ._numerics.fourier import fourier_linear_periods as fourier_linear_periods
from ._numerics.fourier import fourier_step as fourier_step
from ._numerics.fourier import fourier_step_periods as fourier_step_periods
from ._numerics.ranges import span
from .records import Recording, RelayTest
from .results import ComplexPoint

#: the bound of a compressed y's harmonic is this many times the estimate of the error of the
#: straight lines between its archived points (see :func:`compression_bounds`): on swinging-door
#: (0.5, 1, 2 % of the amplitude) and deadband (0.5, 1 %) logs of five FOPDT and SOPDT plants,
#: 3 seeds each, noise-free, 99.6 % of the 283 harmonics used held the true plant inside their
#: half-width (1.96 standard errors and the bound in quadrature; the median error 0.33 of it);
#: at N/S 1 % 100 % of 389 (median 0.20).  (Without the kink rule the deadband logs of a
#: delay-dominant FOPDT erred 0.9-1.02 times their bound, with it a median 0.5 of it)
COMPRESSION_SAFETY = 3.5

#: a segment both of whose ends are this many times as curved as the samples beyond them holds
#: a kink of y (a switch of the relay seen through the dead time) between its samples
KINK_RATIO = 3.0

#: sub-intervals of each archived segment on which the estimated error curve is integrated
_CHORD_STEPS = 8

__all__ = [
    "HarmonicOptions",
    "FrequencyPoint",
    "Harmonics",
    "fourier_step",
    "fourier_linear",
    "fourier_step_periods",
    "fourier_linear_periods",
    "fourier_linear_fundamental",
    "harmonics",
    "compression_bounds",
]


@dataclass(frozen=True)
class HarmonicOptions:
    """Options of the harmonic analysis.

    Parameters
    ----------
    max_harmonic : int
        Highest harmonic ``k`` examined.
    min_input_ratio : float
        Skip a harmonic whose input amplitude ``|U_k|`` is below this fraction of ``|U_1|``.
    min_samples_per_cycle : float
        A harmonic with fewer samples of ``y`` per cycle carries the bound of its linear
        interpolation error (``interp_error``, ``(2 pi / N)^2 / 12``), which counts in its
        uncertainty and which the fits and the checks add to it.
    coarse_samples_per_cycle : float
        Skip a harmonic with fewer samples of the logged ``y`` per cycle (the interpolant
        aliases).
    max_rel_stderr : float
        Skip a harmonic whose standard error and interpolation bound (in quadrature) exceed
        this fraction of ``|G|``.
    """

    max_harmonic: int = 9
    min_input_ratio: float = 0.05
    min_samples_per_cycle: float = 20.0
    max_rel_stderr: float = 0.25
    coarse_samples_per_cycle: float = 6.0

    def __post_init__(self) -> None:
        if self.max_harmonic < 1:
            raise ValueError(f"max_harmonic must be >= 1, got {self.max_harmonic}")
        if not 0 < self.min_input_ratio < 1:
            raise ValueError(f"min_input_ratio must lie in (0, 1), got {self.min_input_ratio}")


@dataclass(frozen=True)
class FrequencyPoint(ComplexPoint):
    """One point of the frequency response: ``G(j w)`` at the harmonic ``k`` of the cycle."""

    k: int
    w: float  # [rad/s]
    G: complex
    stderr: float  # standard error of G (complex modulus), same units as G
    U: complex  # input coefficient (mean over periods)
    Y: complex
    # relative bound of the error of a linear interpolant between coarse samples of y,
    # (2 pi / N)^2 / 12 for N samples a cycle (0: fine enough to neglect)
    interp_error: float = 0.0


@dataclass(frozen=True)
class Harmonics:
    """The result of :func:`harmonics`."""

    w0: float  # [rad/s] fundamental of the settled cycle (mean over periods)
    n_periods: int
    points: tuple[FrequencyPoint, ...]  # the harmonics used, increasing k
    skipped: tuple[tuple[int, str], ...]  # (k, reason)
    U0: float  # mean of u - u0 over the periods
    Y0: float  # mean of y - y0 over the periods
    ts_y: float  # [s] median sample interval of y

    @property
    def used(self) -> list[int]:
        return [p.k for p in self.points]


def harmonics(rec: Recording, test: RelayTest, options: HarmonicOptions | None = None) -> Harmonics:
    """Fourier analysis of the settled periods of ``test``: points ``G(j k w0)``.

    Raises
    ------
    ValueError
        The test has no settled period, or ``u`` does not oscillate in them (``U_1 = 0``).
    """
    opts = options or HarmonicOptions()
    periods = test.periods
    if not periods:
        raise ValueError("harmonics: the relay test has no settled period")
    # y as logged: the measurement, never a model's curve between its samples (the second
    # analysis of a coarse log draws one, and a model fitted with other baseline options
    # would then move the harmonics)
    u, y = rec.u, rec.y_logged
    ks = np.arange(0, opts.max_harmonic + 1)
    n = len(periods)
    a = np.array([p.start for p in periods])
    b = np.array([p.end for p in periods])
    # the samples of the periods (and their neighbours), not the whole recording
    su, sy = span(u.t, a, b), span(y.t, a, b)
    ut, uv = u.t[su], u.values[su] - test.u0
    yt, yv = y.t[sy], y.values[sy] - test.y0
    P = b - a
    Uk = fourier_step_periods(ut, uv, a, b, opts.max_harmonic) * (2 / P)[:, None]
    Yk = fourier_linear_periods(yt, yv, a, b, opts.max_harmonic) * (2 / P)[:, None]
    wi = 2 * math.pi / P
    w0 = float(np.mean(wi))
    ts_y = float(np.median(np.diff(y.t))) if y.t.size > 1 else math.inf
    # the information density of y: its mean interval over the periods (a compressed y is
    # dense where it turns and sparse where it runs straight)
    seg = y.window(periods[0].start, periods[-1].end)
    if seg.t.size > 1:
        ts_y = max(ts_y, float(seg.t[-1] - seg.t[0]) / (seg.t.size - 1))
    U1 = abs(np.mean(Uk[:, 1]))
    if not U1 > 0:
        raise ValueError("harmonics: u does not oscillate over the settled periods (U_1 = 0)")
    samp = test.sampling.signals.get("y") if test.sampling is not None else None
    # compressed or exception-reported: the straight lines between the archived points
    # follow y to within the archive's deviation, however few they are, and their error at
    # each harmonic is estimated from the archived points themselves
    compressed = samp is not None and samp.kind != "regular"
    bounds = None
    if compressed:  # (a sample more each side: the curvature of the segments at the ends)
        wide = slice(max(sy.start - 1, 0), min(sy.stop + 1, y.t.size))
        bounds = compression_bounds(y.t[wide], y.values[wide] - test.y0, a, b, Uk, Yk)
    pts, skipped = _select(Uk, Yk, ks, w0, ts_y, U1, n, opts, bounds)
    return Harmonics(
        w0=w0,
        n_periods=n,
        points=tuple(pts),
        skipped=tuple(skipped),
        U0=float(np.mean(Uk[:, 0]).real / 2),
        Y0=float(np.mean(Yk[:, 0]).real / 2),
        ts_y=ts_y,
    )


def _select(
    Uk: np.ndarray,
    Yk: np.ndarray,
    ks: np.ndarray,
    w0: float,
    ts_y: float,
    U1: float,
    n: int,
    opts: HarmonicOptions,
    bounds: np.ndarray | None = None,
) -> tuple[list[FrequencyPoint], list[tuple[int, str]]]:
    """The harmonics the evidence supports, each on its own: an input amplitude of at least
    ``min_input_ratio`` of the fundamental's, at least ``coarse_samples_per_cycle`` samples of y
    a cycle (below that the linear interpolant aliases), and a relative uncertainty -- the
    period-to-period standard error and the interpolation bound in quadrature -- of at most
    ``max_rel_stderr``.  ``bounds``: the relative interpolation error at each ``k`` (a
    compressed log: :func:`compression_bounds`), else ``(2 pi / N)^2 / 12`` below
    ``min_samples_per_cycle`` samples a cycle (0 above).  Nothing depends on the baseline:
    the coefficients ``k >= 1`` over whole periods do not see a constant offset of u or y."""
    pts: list[FrequencyPoint] = []
    skipped: list[tuple[int, str]] = []
    floor = 0.0 if bounds is not None else opts.coarse_samples_per_cycle
    for k in ks[1:]:
        Um, Ym = np.mean(Uk[:, k]), np.mean(Yk[:, k])
        ratio = abs(Um) / U1
        spc = 2 * math.pi / (k * w0 * ts_y) if ts_y > 0 else math.inf
        if ratio < opts.min_input_ratio:
            skipped.append((int(k), f"input amplitude {ratio:.3g} of the fundamental's"))
            continue
        if spc < floor:
            skipped.append((int(k), f"{spc:.3g} samples of y per cycle"))
            continue
        G = complex(Ym / Um)
        if n >= 2:
            Gi = Yk[:, k] / Uk[:, k]
            se = float(np.sqrt(np.var(Gi.real, ddof=1) + np.var(Gi.imag, ddof=1)) / math.sqrt(n))
        else:
            se = math.nan
        bound = (2 * math.pi / spc) ** 2 / 12 if spc < opts.min_samples_per_cycle else 0.0
        if bounds is not None:
            bound = float(bounds[k])
        rel = math.hypot(se / abs(G), bound) if math.isfinite(se) and abs(G) > 0 else bound
        if rel > opts.max_rel_stderr:
            what = "standard error and interpolation bound" if bound else "standard error"
            skipped.append((int(k), f"relative {what} {rel:.3g}"))
            continue
        pts.append(FrequencyPoint(int(k), float(k * w0), G, se, complex(Um), complex(Ym), bound))
    return pts, skipped


def compression_bounds(
    t: np.ndarray, v: np.ndarray, a: np.ndarray, b: np.ndarray, Uk: np.ndarray, Yk: np.ndarray
) -> np.ndarray:
    """The relative bound of the error of the straight lines between the archived points of a
    compressed (swinging-door, deadband) or exception-reported ``y`` at each harmonic ``k``
    (index ``k`` of the result, 0 .. ``Yk.shape[1] - 1``).

    The archive keeps values of ``y`` itself, and the straight line between two of them misses
    the curve by ``-(y''/2) (t - t_i)(t_{i+1} - t)`` -- within the archive's deviation, but
    with the sign of the curvature over whole stretches, so it does not average out over a
    period.  The curvature of each archived segment is estimated from the slopes of it and its
    neighbours (the smaller of the two at its ends, 0 where they differ in sign: a kink of y,
    which a swinging door marks with a point, is not a curvature of the segments beside it;
    a segment both of whose ends are ``KINK_RATIO`` times as curved as the samples beyond
    holds a kink, as a deadband leaves it, and gets the chord error of that kink), and
    the Fourier coefficients of that error curve over the periods give its estimate ``E_k``.
    The same error near a harmonic falls as ``|U_k|`` does while ``|Y_k|`` falls faster (the
    plant's roll-off), so the estimate is also taken as the fundamental's absolute error of
    ``G`` at every ``k``: the bound is ``COMPRESSION_SAFETY`` times the larger of
    ``|E_k| / |Y_k|`` and ``|E_1| / |Y_1| |G_1| / |G_k|``."""
    K = Yk.shape[1] - 1
    E = _chord_error_periods(t, v, a, b, K) * (2 / (b - a))[:, None]
    Em, Ym, Um = (np.abs(np.mean(x, axis=0)) for x in (E, Yk, Uk))
    with np.errstate(divide="ignore", invalid="ignore"):
        own = np.where(Ym > 0, Em / Ym, np.inf)
        G = np.where(Um > 0, Ym / Um, 0.0)
        near = np.where(G > 0, own[1] * G[1] / G, np.inf) if K >= 1 else own
    out: np.ndarray = COMPRESSION_SAFETY * np.maximum(own, near)
    return out


def _chord_error_periods(
    t: np.ndarray, v: np.ndarray, a: np.ndarray, b: np.ndarray, K: int
) -> np.ndarray:
    """The (unscaled) Fourier integrals over each period of the estimated error of the
    straight lines between the samples ``(t, v)`` (see :func:`compression_bounds`)."""
    if t.size < 3:
        return np.zeros((a.size, K + 1), complex)
    h = np.diff(t)
    c = np.zeros(t.size)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.diff(v) / h
        c[1:-1] = 2 * (s[1:] - s[:-1]) / (h[1:] + h[:-1])  # the curvature at the inner samples
    c[~np.isfinite(c)] = 0.0  # (a repeated timestamp)
    c0, c1 = c[:-1], c[1:]
    cs = np.where(c0 * c1 > 0, np.sign(c0) * np.minimum(np.abs(c0), np.abs(c1)), 0.0)
    # a kink of y inside a segment (both its ends far more curved than the samples beyond):
    # the chord misses it by (s_i - s_{i-1})(s_{i+1} - s_i) h / (2 (s_{i+1} - s_{i-1})) on
    # average, the mean error of a parabola of curvature 6 (..)/(h (s_{i+1} - s_{i-1}))
    if t.size >= 5:
        outer = np.zeros(h.size)
        outer[1:-1] = np.maximum(np.abs(c[:-3]), np.abs(c[3:]))
        kink = np.zeros(h.size, bool)
        kink[1:-1] = (c0[1:-1] * c1[1:-1] > 0) & (np.abs(cs[1:-1]) > KINK_RATIO * outer[1:-1])
        i = np.flatnonzero(kink)
        d0, d1 = s[i] - s[i - 1], s[i + 1] - s[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            ck = 6 * d0 * d1 / (h[i] * (d0 + d1))
        cs[i] = np.where(np.isfinite(ck), ck, cs[i])
    x = np.arange(_CHORD_STEPS) / _CHORD_STEPS
    tt = np.r_[(t[:-1, None] + h[:, None] * x).ravel(), t[-1]]
    ee = np.r_[(-0.5 * cs[:, None] * h[:, None] ** 2 * x * (1 - x)).ravel(), 0.0]
    return fourier_linear_periods(tt, ee, a, b, K)
