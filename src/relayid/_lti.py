"""Linear time-invariant helpers that keep ``scipy.signal`` out of an ordinary analysis.

Importing ``scipy.signal`` takes about 0.85 s on this machine (it imports ``scipy.stats``),
more than the whole warm analysis of a small log.  The fits need three of its functions:

* :func:`lfilter` -- ``y = b(z^-1)/a(z^-1) x`` from rest, for a general filter (a
  :class:`~relayid.plant.Plant`'s ZOH discretisation).  Up to :data:`DIRECT_SAMPLES` samples
  it is the FIR part ``b * x`` and then the recursion ``a * y = w`` as a banded
  lower-triangular Toeplitz solve by LAPACK's ``dtbtrs``; longer inputs go to
  ``scipy.signal.lfilter``.  The fits' model structures do not come here up to
  :data:`DIRECT_SAMPLES` samples (see :func:`pole_recursion`).
* :func:`pole_recursion` -- ``y_k = a y_{k-1} + w_k`` with one constant pole, in numpy
  blocks: the fits simulate a model structure as a sum of such sections
  (``relayid.fit.structure_sections``) up to :data:`DIRECT_SAMPLES` samples, with no import.
* :func:`first_order_recursion` -- ``Z_k = c_k Z_{k-1} + r_k`` with variable decays (the
  exponential sums of ``relayid.fit``): up to :data:`LOOP_TERMS` terms a Python loop (the
  forward substitution itself, no import; 1.9x ``dtbtrs``'s time at 100 terms, 6.7x at
  1,000), longer by ``dtbtrs``.  (A numpy doubling scan of the ``(c, r)`` pairs was as
  accurate but 9.8x, 5.9x and 3.4x ``dtbtrs``'s time at 100, 1e4 and 1e6 terms.)
* :func:`tf2ss` -- the controllable canonical form (as ``scipy.signal.tf2ss``);
* :func:`ss2tf` -- numerator and denominator of a single-input single-output state-space
  system, ``poly(A - B C) - poly(A) + D poly(A)`` (as ``scipy.signal.ss2tf``).

``tests/test_simulate.py`` checks each against ``scipy.signal``.
"""

from __future__ import annotations

import numpy as np

#: inputs up to this many samples are filtered by the LAPACK solve (longer: scipy.signal)
DIRECT_SAMPLES = 65536


def lfilter(b: np.ndarray | list[float], a: np.ndarray | list[float], x: np.ndarray) -> np.ndarray:
    """The output of the filter ``b/a`` (coefficients of ``z^-1``, ``a[0] != 0``) for input
    ``x`` from zero initial state."""
    x = np.asarray(x, float)
    if x.size > DIRECT_SAMPLES:  # (by size only: a result must not depend on other imports)
        from scipy.signal import lfilter as _lfilter

        out: np.ndarray = _lfilter(b, a, x)
        return out
    bb = np.atleast_1d(np.asarray(b, float))
    aa = np.atleast_1d(np.trim_zeros(np.asarray(a, float), "b"))
    if aa.size == 0 or aa[0] == 0:
        raise ValueError("lfilter: a[0] must be non-zero")
    bb, aa = bb / aa[0], aa / aa[0]
    n = x.size
    if n == 0:
        return np.zeros(0)
    w = np.convolve(x, bb)[:n] if bb.size > 1 else bb[0] * x
    kd = min(aa.size - 1, n - 1)
    if kd <= 0:
        return np.array(w, float)
    ab = np.empty((kd + 1, n))
    ab[:] = aa[: kd + 1, None]  # ab[i, j] = A[j + i, j]; the tail of each row is not read
    return _unit_lower_solve(ab, w, "lfilter")


#: first-order recursions up to this many terms run as a Python loop (longer: LAPACK dtbtrs)
LOOP_TERMS = 512


def first_order_recursion(c: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``Z`` with ``Z_0 = r_0`` and ``Z_k = c_{k-1} Z_{k-1} + r_k`` (``c`` one shorter than
    ``r``): the forward substitution, so every step is one multiply-add; with decays
    ``0 <= c <= 1`` nothing grows.  By size only (a result must not depend on other imports):
    up to :data:`LOOP_TERMS` terms a Python loop, longer a unit lower-bidiagonal ``dtbtrs``."""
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
    ab = np.zeros((2, m))
    ab[0] = 1.0
    ab[1, :-1] = -cc
    return _unit_lower_solve(ab, rr, "first_order_recursion")


def _unit_lower_solve(ab: np.ndarray, w: np.ndarray, who: str) -> np.ndarray:
    """The unit lower-banded triangular system of band ``ab`` (LAPACK's storage) solved for
    ``w`` by ``dtbtrs``: forward substitution in compiled code."""
    from scipy.linalg.lapack import dtbtrs

    y, info = dtbtrs(ab, w, uplo="L", diag="U")
    if info != 0:  # pragma: no cover - a unit diagonal is never singular
        raise ValueError(f"{who}: LAPACK dtbtrs failed ({info})")
    res: np.ndarray = np.asarray(y, float).reshape(w.size)
    return res


#: the block length of :func:`pole_recursion`
BLOCK = 64
_LAG = np.arange(BLOCK)[:, None] - np.arange(BLOCK)[None, :]
_LOWER = _LAG >= 0
_LAG_IDX = np.where(_LOWER, _LAG, 0)
_POWERS = np.arange(BLOCK)


def pole_recursion(a: float, w: np.ndarray) -> np.ndarray:
    """``y_k = a y_{k-1} + w_k`` from ``y_{-1} = 0``, for a constant pole ``|a| <= 1`` (the
    fits' ``e^{-Ts/tau}``, or 1), in numpy alone and in time linear in the samples.

    In blocks of :data:`BLOCK` samples: within a block ``y`` is the block's own response, one
    product with the lower-triangular Toeplitz matrix of ``a^(j-i)``, plus ``a^(j+1)`` times
    ``y`` at the end of the block before; those ends obey the same recursion with the pole
    ``a^BLOCK`` (solved the same way, so the depth is ``log_64 n``).  Every factor is a power
    of ``a``: nothing grows that rounding could amplify, and each output is a sum of at most
    64 rounded terms per level: at most 4e-15 of the output's scale (2.8e-15 measured against
    ``scipy.signal.lfilter`` at poles 0.5, 0.999 and 1; ``tests/test_recursions.py``)."""
    ww = np.asarray(w, float).reshape(-1)
    n = ww.size
    if n <= 1:
        return np.array(ww, float)
    nb = -(-n // BLOCK)
    flat = np.zeros(nb * BLOCK)
    flat[:n] = ww
    W = flat.reshape(nb, BLOCK)
    P = float(a) ** _POWERS
    T = np.where(_LOWER, P[_LAG_IDX], 0.0)  # T[j, i] = a^(j - i)
    y = W @ T.T
    if nb > 1:
        ends = pole_recursion(float(a) ** BLOCK, y[:, -1])  # y at each block's end
        y[1:] += np.outer(ends[:-1], float(a) * P)
    out: np.ndarray = y.reshape(-1)[:n]
    return out


def tf2ss(
    num: np.ndarray | list[float] | tuple[float, ...],
    den: np.ndarray | list[float] | tuple[float, ...],
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C, D)`` of ``num(s)/den(s)`` (highest power first) in controllable canonical
    form."""
    nu = np.trim_zeros(np.atleast_1d(np.asarray(num, float)), "f")
    de = np.trim_zeros(np.atleast_1d(np.asarray(den, float)), "f")
    if de.size == 0:
        raise ValueError("tf2ss: the denominator is zero")
    if nu.size > de.size:
        raise ValueError("tf2ss: improper transfer function (numerator of higher order)")
    nu, de = nu / de[0], de / de[0]
    n = de.size - 1
    nu = np.r_[np.zeros(de.size - nu.size), nu]
    D = np.array([[nu[0]]])
    if n == 0:  # a static gain: one zero state, as scipy.signal.tf2ss gives it
        z = np.zeros((1, 1))
        return z, z.copy(), z.copy(), D
    A = np.zeros((n, n))
    A[0, :] = -de[1:]
    A[1:, :-1] = np.eye(n - 1)
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    C = (nu[1:] - nu[0] * de[1:]).reshape(1, n)
    return A, B, C, D


def ss2tf(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(num, den)`` of a single-input single-output state-space system; ``num`` as a
    ``(1, n + 1)`` array."""
    A = np.atleast_2d(np.asarray(A, float))
    d = float(np.asarray(D, float).reshape(-1)[0]) if np.size(D) else 0.0
    if A.size == 0:
        return np.array([[d]]), np.ones(1)
    Bc = np.asarray(B, float).reshape(-1, 1)
    Cr = np.asarray(C, float).reshape(1, -1)
    den = np.poly(A)
    num = np.poly(A - Bc @ Cr) - den + d * den
    return num.reshape(1, -1), den
