"""Scalar numerics that keep ``scipy.special`` and ``scipy.optimize`` out of an ordinary analysis.

Importing ``scipy.special`` takes about 0.3 s on this machine and ``scipy.optimize`` about
0.55 s, more than the whole warm analysis of a small log (issue 14).  This module needs only
:mod:`math`:

* :func:`t_quantile` -- Student's t quantile for real ``dof > 0`` (as ``scipy.special.stdtrit``);
* :func:`brentq` -- Brent's root finder, a port of scipy's ``brentq.c`` (as
  ``scipy.optimize.brentq``);
* :func:`minimize_bounded` -- Brent's bounded minimiser ``fminbound``, a port of scipy's
  ``_minimize_scalar_bounded`` (as ``scipy.optimize.minimize_scalar(method="bounded")``).

``tests/test_scalar.py`` checks each against scipy.
"""

from __future__ import annotations

import math
from collections.abc import Callable

__all__ = ["brentq", "minimize_bounded", "normal_quantile", "t_quantile"]

_EPS = 2.220446049250313e-16
_LN_SQRT_2PI = 0.5 * math.log(2.0 * math.pi)
#: above this many degrees of freedom the quantile is the Cornish-Fisher series in 1/dof
_DOF_SERIES = 3e3


# ---------------------------------------------------------------------------------------
# Student's t quantile
# ---------------------------------------------------------------------------------------


def normal_quantile(p: float) -> float:
    """The standard normal quantile ``Phi^-1(p)`` for ``p`` in (0, 1) (``scipy.special.ndtri``).

    Method: Abramowitz & Stegun 26.2.23 (error < 4.5e-4) as the start, then Halley steps on
    the tail ``q = min(p, 1 - p) = erfc(z / sqrt 2) / 2`` (:func:`math.erfc`), or for ``p`` in
    (0.25, 0.75) on ``|p - 1/2| = erf(z / sqrt 2) / 2`` (:func:`math.erf`), until the step is
    below ``1e-16 |z|``.  Accuracy: a few units in the last place (relative error below
    ``1e-14`` for ``p`` in [1e-300, 1 - 1e-16])."""
    if not 0.0 < p < 1.0:
        if p == 0.0:
            return -math.inf
        if p == 1.0:
            return math.inf
        raise ValueError(f"p must be in [0, 1], got {p!r}")
    if p == 0.5:
        return 0.0
    q = p if p < 0.5 else 1.0 - p  # exact for p >= 0.5 (Sterbenz)
    t = math.sqrt(-2.0 * math.log(q))
    z = t - (2.515517 + t * (0.802853 + t * 0.010328)) / (
        1.0 + t * (1.432788 + t * (0.189269 + t * 0.001308))
    )
    z = max(z, 1e-3)
    c = abs(p - 0.5)  # exact for p in [0.25, 0.75] (Sterbenz)
    for _ in range(20):
        # f(z) = P(0 < Z <= z) - c = q - P(Z > z); f' = phi(z); f''/f' = -z
        if q > 0.25:  # near the centre: erf, without the digits 0.5 - q loses
            f = 0.5 * math.erf(z / math.sqrt(2.0)) - c
        else:
            f = q - 0.5 * math.erfc(z / math.sqrt(2.0))
        phi = math.exp(-0.5 * z * z - _LN_SQRT_2PI)
        u = -f / phi  # Newton's step
        step = u / (1.0 - 0.5 * z * u)  # Halley
        z += step
        if abs(step) <= 1e-16 * abs(z):
            break
    return z if p > 0.5 else -z


def _stirling_tail(x: float) -> float:
    """``lgamma(x) - ((x - 0.5) ln x - x + ln sqrt(2 pi))`` for ``x >= 10`` (Stirling's
    series to ``x**-15``; truncation error below 1e-17 there)."""
    r = 1.0 / x
    r2 = r * r
    return r * (
        1.0 / 12.0
        + r2
        * (
            -1.0 / 360.0
            + r2
            * (
                1.0 / 1260.0
                + r2
                * (
                    -1.0 / 1680.0
                    + r2 * (1.0 / 1188.0 + r2 * (-691.0 / 360360.0 + r2 * (1.0 / 156.0)))
                )
            )
        )
    )


def _lgamma_ratio(a: float, b: float) -> float:
    """``lgamma(a + b) - lgamma(a)`` without the cancellation of two large ``lgamma``."""
    if a < 10.0:
        return math.lgamma(a + b) - math.lgamma(a)
    return (
        (a - 0.5) * math.log1p(b / a)
        + b * math.log(a + b)
        - b
        + _stirling_tail(a + b)
        - _stirling_tail(a)
    )


_TINY = 1e-300


def _lentz(aa: float, c: float, d: float) -> tuple[float, float]:
    """One step of the modified Lentz method with the partial numerator ``aa``: the new
    ``(c, d)``, each kept off zero by :data:`_TINY` (their product is the step's factor)."""
    d = 1.0 + aa * d
    if abs(d) < _TINY:
        d = _TINY
    c = 1.0 + aa / c
    if abs(c) < _TINY:
        c = _TINY
    return c, 1.0 / d


def _betacf(a: float, b: float, x: float) -> float:
    """The continued fraction of the incomplete beta function (Numerical Recipes ``betacf``,
    modified Lentz), converged to a relative ``4e-16``."""
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c = 1.0
    d = 1.0 - qab * x / qap
    if abs(d) < _TINY:
        d = _TINY
    d = 1.0 / d
    h = d
    for m in range(1, 100000):
        m2 = 2 * m
        c, d = _lentz(m * (b - m) * x / ((qam + m2) * (a + m2)), c, d)
        h *= d * c
        c, d = _lentz(-(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)), c, d)
        de = d * c
        h *= de
        if abs(de - 1.0) <= 4e-16:
            return h
    raise RuntimeError(
        "the incomplete beta continued fraction did not converge"
    )  # pragma: no cover


def _t_tail(t: float, dof: float) -> tuple[float, bool]:
    """For ``t >= 0``: ``(P(T > t), False)`` when ``t`` is in the tail, else
    ``(P(0 < T <= t), True)``.  ``P(T > t) = I_x(dof/2, 1/2) / 2`` with ``x = dof/(dof + t**2)``
    and ``P(0 < T <= t) = I_y(1/2, dof/2) / 2`` with ``y = 1 - x``: the continued fraction on
    the side where it converges, which is also the side where no subtraction loses digits."""
    a, b = 0.5 * dof, 0.5
    t2 = t * t
    y = t2 / (dof + t2)  # 1 - x, without the subtraction
    if y == 0.0:
        return 0.0, True
    log_x = math.log1p(-y) if y < 0.5 else math.log(dof / (dof + t2))
    # ln(x^a y^b / B(a, b)); B(a, 1/2) = Gamma(a) Gamma(1/2) / Gamma(a + 1/2)
    lnpre = a * log_x + b * math.log(y) + _lgamma_ratio(a, b) - 0.5 * math.log(math.pi)
    # the fraction in x converges fast for x < (a + 1)/(a + b + 2), t**2 (dof + 2) > 3 dof; but
    # for a large dof it loses ~ dof eps / t**2 there (x = 1 - y near 1): the other side longer
    if t2 * (dof + 2.0) > (3.0 if dof < 300.0 else 4.5) * dof:
        return 0.5 * math.exp(lnpre) * _betacf(a, b, 1.0 - y) / a, False
    return 0.5 * math.exp(lnpre) * _betacf(b, a, y) / b, True


def _t_logpdf_const(dof: float) -> float:
    """``ln(Gamma((dof+1)/2) / (Gamma(dof/2) sqrt(dof pi)))``."""
    return _lgamma_ratio(0.5 * dof, 0.5) - 0.5 * math.log(dof * math.pi)


def _hill_start(q: float, dof: float) -> float:
    """G. W. Hill's (1970, CACM Algorithm 396) approximation to the upper ``q`` quantile,
    a start for the iteration (exact for dof = 1, 2; a few digits otherwise)."""
    p2 = 2.0 * q  # two-sided
    if dof == 1.0:
        return 1.0 / math.tan(0.5 * math.pi * p2)
    if dof == 2.0:
        return math.sqrt(2.0 / (p2 * (2.0 - p2)) - 2.0)
    n = dof
    a = 1.0 / (n - 0.5)
    b = 48.0 / (a * a)
    c = ((20700.0 * a / b - 98.0) * a - 16.0) * a + 96.36
    d = ((94.5 / (b + c) - 3.0) / b + 1.0) * math.sqrt(a * math.pi / 2.0) * n
    x = d * p2
    y = x ** (2.0 / n)
    if y > 0.05 + a:
        x = -normal_quantile(0.5 * p2)
        y = x * x
        if n < 5.0:
            c += 0.3 * (n - 4.5) * (x + 0.6)
        c = (((0.05 * d * x - 5.0) * x - 7.0) * x - 2.0) * x + b + c
        y = (((((0.4 * y + 6.3) * y + 36.0) * y + 94.5) / c - y - 3.0) / b + 1.0) * x
        y = math.expm1(a * y * y)
    else:
        y = ((1.0 / (((n + 6.0) / (n * y) - 0.089 * d - 0.822) * (n + 2.0) * 3.0)
              + 0.5 / (n + 4.0)) * y - 1.0) * (n + 1.0) / (n + 2.0) + 1.0 / y  # fmt: skip
    return math.sqrt(n * y) if y > 0.0 else 1.0


def _t_series(z: float, dof: float) -> float:
    """The Cornish-Fisher expansion of the t quantile in ``1/dof`` to ``dof**-4``
    (Abramowitz & Stegun 26.7.5) from the normal quantile ``z``."""
    z2 = z * z
    g1 = (z2 + 1.0) * z / 4.0
    g2 = ((5.0 * z2 + 16.0) * z2 + 3.0) * z / 96.0
    g3 = (((3.0 * z2 + 19.0) * z2 + 17.0) * z2 - 15.0) * z / 384.0
    g4 = ((((79.0 * z2 + 776.0) * z2 + 1482.0) * z2 - 1920.0) * z2 - 945.0) * z / 92160.0
    r = 1.0 / dof
    return z + r * (g1 + r * (g2 + r * (g3 + r * g4)))


def _t_solve(q: float, c: float, dof: float) -> float:
    """The ``t > 0`` with ``P(T > t) = q`` and ``P(0 < T <= t) = c`` (``q + c = 1/2``), for
    ``dof <= 3000``: :func:`t_quantile`'s iteration."""
    cpdf = _t_logpdf_const(dof)
    if dof >= 1.0:
        t = _hill_start(q, dof)
    else:  # the power tail P(T > t) ~ (dof/t**2)**(dof/2) / (dof B(dof/2, 1/2))
        ln_b = -_lgamma_ratio(0.5 * dof, 0.5) + 0.5 * math.log(math.pi)
        t = math.sqrt(dof) * math.exp(-(math.log(q * dof) + ln_b) / dof)
    if not (math.isfinite(t) and t > 0.0):
        t = 1.0
    lo, hi = 0.0, math.inf  # the root is in (lo, hi)
    for _ in range(200):
        v, central = _t_tail(t, dof)
        f = v - c if central else q - v  # increasing in t
        if f == 0.0:
            break
        if f < 0.0:
            lo = t
        else:
            hi = t
        t2 = t * t
        pdf = math.exp(cpdf - 0.5 * (dof + 1.0) * math.log1p(t2 / dof))
        if central:  # Halley on P(0 < T <= t) = c, unless it would flip Newton's step
            u = -f / pdf
            den = 1.0 - 0.5 * u * (dof + 1.0) * t / (dof + t2)
            new = t + (u / den if den > 0.5 else u)
        elif v > 0.0:  # Newton on ln P(T > exp(s)) = ln q: nearly linear in s on a power tail
            ds = math.log(v / q) * v / (t * pdf)
            new = t * math.exp(min(ds, 50.0))
        else:
            new = math.nan
        if not lo < new < hi:  # keep to the bracket: bisect (or grow when unbounded)
            new = 4.0 * lo if math.isinf(hi) else 0.5 * (lo + hi)
            if new == 0.0:
                new = 0.5 * hi
        if abs(new - t) <= 4e-16 * new:
            t = new
            break
        t = new
    return t


def t_quantile(p: float, dof: float) -> float:
    """Student's t quantile: the ``t`` with ``P(T <= t) = p`` on ``dof`` degrees of freedom
    (as ``scipy.special.stdtrit(dof, p)``; ``dof`` is real and may be ``inf``).

    Method: for ``dof <= 3000``, Hill's (1970, CACM Algorithm 396) approximation as the start
    (for ``dof < 1`` the power tail's), then iteration to full precision, safeguarded by
    bisection: Halley on ``P(0 < T <= t) = |p - 1/2|`` near the centre, Newton on
    ``ln P(T > t) = ln min(p, 1 - p)`` in ``ln t`` in the tail.  The probabilities are the
    regularized incomplete beta function, ``P(T > t) = I_x(dof/2, 1/2) / 2`` with
    ``x = dof/(dof + t**2)``, by the continued fraction of Numerical Recipes' ``betacf``
    (modified Lentz) on whichever side converges, with ``x`` and ``1 - x`` formed without a
    subtraction and the prefactor's ``lgamma(a + 1/2) - lgamma(a)`` from Stirling's series.
    For ``3000 < dof < inf``, the Cornish-Fisher series in ``1/dof`` to ``dof**-4``
    (Abramowitz & Stegun 26.7.5) on the normal quantile; for ``dof = inf``, the normal
    quantile (:func:`normal_quantile`).

    Accuracy (``tests/test_scalar.py``), relative: against the exact quantile (mpmath, 50
    digits) below ``5e-14`` for ``dof`` in [0.1, 1e6] and ``p`` in [1e-10, 1 - 1e-10]
    (measured: 2.2e-14); against ``scipy.special.stdtrit`` below ``2e-14`` on the grid ``dof``
    in {1, 1.5, 2, ..., 30, 47.3, 100, 1e3, 1e4, 1e6, inf}, ``p`` in {0.6, 0.9, 0.95, 0.975,
    0.995, 0.9995} and their ``1 - p`` (measured: 8.1e-15), and below ``2e-13`` for ``p`` at
    least 0.05 from 1/2 elsewhere in that range (stdtrit's own error reaches 9e-14 there, and
    1e-10 within 1e-7 of 1/2, where this function keeps full precision)."""
    if not 0.0 < p < 1.0:
        raise ValueError(f"p must be in (0, 1), got {p!r}")
    if not dof > 0.0:
        raise ValueError(f"dof must be positive, got {dof!r}")
    if p == 0.5:
        return 0.0
    q = p if p < 0.5 else 1.0 - p  # the upper tail of |t|; exact for p >= 0.5
    c = abs(p - 0.5)  # the central part; exact for p in [0.25, 0.75] (Sterbenz)
    sign = -1.0 if p < 0.5 else 1.0
    if math.isinf(dof):
        return sign * -normal_quantile(q)
    if dof > _DOF_SERIES:
        return sign * _t_series(-normal_quantile(q), dof)
    return sign * _t_solve(q, c, dof)


# ---------------------------------------------------------------------------------------
# Brent's root finder
# ---------------------------------------------------------------------------------------


def _value(f: Callable[[float], float], x: float) -> float:
    v = float(f(x))
    if math.isnan(v):
        raise ValueError(f"The function value at x={x:f} is NaN; solver cannot continue.")
    return v


def brentq(
    f: Callable[[float], float],
    a: float,
    b: float,
    *,
    xtol: float = 2e-12,
    rtol: float = 8.881784197001252e-16,
    maxiter: int = 100,
) -> float:
    """A root of ``f`` in the bracket ``[a, b]`` (``f(a)`` and ``f(b)`` of opposite signs), as
    ``scipy.optimize.brentq``.

    Method: a line-by-line port of scipy's ``scipy/optimize/Zeros/brentq.c`` (Brent 1973:
    inverse quadratic extrapolation / secant steps, bisection when they are not short enough),
    so the iterates are scipy's own.  It returns when ``f`` is exactly 0 or the bracket is
    within ``xtol + rtol |x|``; the root is then within that of the true one (for a
    continuous ``f``).  Agreement with scipy: within ``xtol + rtol |x|`` (tested); measured
    bit-identical on x86-64 (1242 cases: 14 brackets at 4 tolerances and random cubics).

    Raises
    ------
    ValueError
        ``f(a)`` and ``f(b)`` have the same sign, ``f`` returned NaN, ``xtol <= 0`` or
        ``rtol < 4 eps`` (as scipy).
    RuntimeError
        No convergence after ``maxiter`` iterations (as scipy with ``disp=True``).
    """
    if xtol <= 0:
        raise ValueError(f"xtol too small ({xtol:g} <= 0)")
    if rtol < 4 * _EPS:
        raise ValueError(f"rtol too small ({rtol:g} < {4 * _EPS:g})")
    xpre, xcur = float(a), float(b)
    xblk = fblk = spre = scur = 0.0
    fpre = _value(f, xpre)
    fcur = _value(f, xcur)
    if fpre == 0:
        return xpre
    if fcur == 0:
        return xcur
    if math.copysign(1.0, fpre) == math.copysign(1.0, fcur):
        raise ValueError("f(a) and f(b) must have different signs")
    for _ in range(maxiter):
        if fpre != 0 and fcur != 0 and math.copysign(1.0, fpre) != math.copysign(1.0, fcur):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (xtol + rtol * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0 or abs(sbis) < delta:
            return xcur
        if abs(spre) > delta and abs(fcur) < abs(fpre):
            if xpre == xblk:  # interpolate
                stry = -fcur * (xcur - xpre) / (fcur - fpre)
            else:  # extrapolate
                dpre = (fpre - fcur) / (xpre - xcur)
                dblk = (fblk - fcur) / (xblk - xcur)
                stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
            if 2 * abs(stry) < min(abs(spre), 3 * abs(sbis) - delta):  # good short step
                spre, scur = scur, stry
            else:  # bisect
                spre = scur = sbis
        else:  # bisect
            spre = scur = sbis
        xpre, fpre = xcur, fcur
        if abs(scur) > delta:
            xcur += scur
        else:
            xcur += delta if sbis > 0 else -delta
        fcur = _value(f, xcur)
    raise RuntimeError(f"Failed to converge after {maxiter} iterations, value is {xcur:f}.")


# ---------------------------------------------------------------------------------------
# Brent's bounded minimiser
# ---------------------------------------------------------------------------------------


def _sign1(v: float) -> float:
    """``np.sign(v) + (v == 0)``: the sign, 1 at 0."""
    return -1.0 if v < 0 else 1.0


def _fminbound_step(
    a: float,
    b: float,
    xf: float,
    fx: float,
    nfc: float,
    fnfc: float,
    fulc: float,
    ffulc: float,
    e: float,
    rat: float,
    tol1: float,
) -> tuple[float, float]:
    """``(rat, e)`` of one step of :func:`minimize_bounded`: the parabola through the three
    best points if it is acceptable, else a golden-section step (scipy's order of operations)."""
    golden_mean = 0.5 * (3.0 - math.sqrt(5.0))
    xm = 0.5 * (a + b)
    tol2 = 2.0 * tol1
    if abs(e) > tol1:  # a parabolic fit
        r = (xf - nfc) * (fx - ffulc)
        q = (xf - fulc) * (fx - fnfc)
        p = (xf - fulc) * q - (xf - nfc) * r
        q = 2.0 * (q - r)
        if q > 0.0:
            p = -p
        q = abs(q)
        r = e
        e = rat
        if abs(p) < abs(0.5 * q * r) and q * (a - xf) < p < q * (b - xf):
            rat = (p + 0.0) / q  # the parabola is acceptable
            x = xf + rat
            if (x - a) < tol2 or (b - x) < tol2:
                rat = tol1 * _sign1(xm - xf)
            return rat, e
    e = a - xf if xf >= xm else b - xf  # a golden-section step
    return golden_mean * e, e


def minimize_bounded(
    f: Callable[[float], float],
    a: float,
    b: float,
    *,
    xatol: float = 1e-5,
    maxiter: int = 500,
) -> tuple[float, float]:
    """A local minimum ``(x, f(x))`` of ``f`` on ``[a, b]``, as
    ``scipy.optimize.minimize_scalar(f, bounds=(a, b), method="bounded",
    options={"xatol": xatol, "maxiter": maxiter})``.

    Method: a line-by-line port of scipy's ``_minimize_scalar_bounded`` (Brent's
    ``fminbound``: golden section with parabolic steps), so the iterates are scipy's own.  It
    stops when the bracket about ``x`` is within ``2 (sqrt(2.2e-16) |x| + xatol/3)``, or
    after ``maxiter`` evaluations of ``f`` (like scipy, without an error: scipy's result then
    has ``success=False``).  For a unimodal ``f`` the minimiser is then within about
    ``xatol`` of the true one.  Agreement with scipy: ``x`` within ``xatol`` (tested);
    measured bit-identical ``(x, f(x))`` on x86-64 (3018 cases: 6 unimodal functions at 3
    tolerances and random bowls).

    Raises
    ------
    ValueError
        A bound is not finite or ``a > b`` (as scipy).
    """
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ValueError("Optimization bounds must be finite scalars.")
    if a > b:
        raise ValueError("The lower bound exceeds the upper bound.")
    sqrt_eps = math.sqrt(2.2e-16)
    golden_mean = 0.5 * (3.0 - math.sqrt(5.0))
    a, b = float(a), float(b)
    fulc = a + golden_mean * (b - a)
    nfc, xf = fulc, fulc
    rat = e = 0.0
    fx = float(f(xf))
    num = 1
    ffulc = fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = sqrt_eps * abs(xf) + xatol / 3.0
    tol2 = 2.0 * tol1
    while abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        rat, e = _fminbound_step(a, b, xf, fx, nfc, fnfc, fulc, ffulc, e, rat, tol1)
        x = xf + _sign1(rat) * max(abs(rat), tol1)
        fu = float(f(x))
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if fu <= fnfc or nfc == xf:
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif fu <= ffulc or fulc == xf or fulc == nfc:
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * abs(xf) + xatol / 3.0
        tol2 = 2.0 * tol1
        if num >= maxiter:
            break
    return xf, fx
