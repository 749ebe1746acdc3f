"""``relayid.harmonics`` against the truth: the analytic harmonics of known signals and the
true plant's frequency response; the tests that mutation testing (``python scripts/mutation.py
harmonics``, docs/benchmarks.md) called for.

The reference integrals here are written out segment by segment in closed form (no series, no
shared kernel, no batching): ``int (p + q t) e^{c t} dt = e^{c t} ((p + q t)/c - q/c^2)`` and
``int v e^{c t} dt = v e^{c t}/c``, ``c = -j w``, good to 1e-12 of the result at the steps and
frequencies used (``|c h| >= 1e-3``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import relayid._numerics.fourier as fourier
from relayid.harmonics import (
    fourier_linear,
    fourier_linear_fundamental,
    fourier_linear_periods,
    fourier_step,
    fourier_step_periods,
)


def ref_linear(t, v, a, b, w):
    """``int_a^b v(t) e^{-j w (t - a)} dt`` of ``v`` linear between samples (ends held)."""
    x = np.concatenate(([a], t[(t > a) & (t < b)], [b]))
    vals = np.interp(x, t, v)
    x0, x1, v0, v1 = x[:-1] - a, x[1:] - a, vals[:-1], vals[1:]
    ok = x1 > x0
    x0, x1, v0, v1 = x0[ok], x1[ok], v0[ok], v1[ok]
    q = (v1 - v0) / (x1 - x0)
    p = v0 - q * x0
    out = []
    for wi in np.atleast_1d(w):
        if wi == 0:
            out.append(np.sum(p * (x1 - x0) + q * (x1**2 - x0**2) / 2))
            continue
        c = -1j * wi
        prim1 = np.exp(c * x1) * ((p + q * x1) / c - q / c**2)
        prim0 = np.exp(c * x0) * ((p + q * x0) / c - q / c**2)
        out.append(np.sum(prim1 - prim0))
    return np.array(out)


def ref_step(t, v, a, b, w):
    """``int_a^b v(t) e^{-j w (t - a)} dt`` of ``v`` held from each sample to the next."""
    x = np.concatenate(([a], t[(t > a) & (t < b)], [b]))
    vals = v[np.maximum(np.searchsorted(t, x[:-1], side="right") - 1, 0)]
    x0, x1 = x[:-1] - a, x[1:] - a
    out = []
    for wi in np.atleast_1d(w):
        if wi == 0:
            out.append(np.sum(vals * (x1 - x0)))
        else:
            c = -1j * wi
            out.append(np.sum(vals * (np.exp(c * x1) - np.exp(c * x0)) / c))
    return np.array(out)


def _windows_of(t, n, gap=0.0):
    """``n`` windows one after another over ``t``'s span, of unequal lengths, ``gap`` apart,
    with ends off the samples."""
    lo, hi = t[0] + 0.013, t[-1] - 0.017
    w = np.linspace(1.0, 1.6, n)
    edges = lo + np.concatenate(([0.0], np.cumsum(w))) * (hi - lo - gap * n) / w.sum()
    a = edges[:-1] + gap * np.arange(n)
    b = edges[1:] + gap * np.arange(n)
    return a, b


def _signal(kind, n=400, seed=7):
    rng = np.random.default_rng(seed)
    if kind == "regular":
        t = np.arange(n) * 0.045
    else:
        t = np.cumsum(rng.uniform(0.01, 0.08, n))
    v = np.sin(1.3 * t) + 0.4 * np.sign(np.sin(3.1 * t)) + 0.1 * rng.normal(size=n)
    return t, v


def _check(got, want, what):
    scale = max(1.0, float(np.max(np.abs(want))))
    err = float(np.max(np.abs(got - want)))
    assert err < 1e-10 * scale, (what, err)


@pytest.mark.parametrize("kind", ["regular", "irregular"])
@pytest.mark.parametrize("chunk", [None, 1, "each"])
@pytest.mark.parametrize("gap", [0.0, 0.3])
def test_batched_transforms_are_the_integrals_of_each_window(kind, chunk, gap, monkeypatch):
    """The batched transforms of windows one after another (touching or apart; the chunks of
    the batched paths down to one window at a time; the path of long windows, one at a time)
    are the closed-form integrals of each
    window at its own harmonics ``k 2 pi / (b - a)``, ``k = 0..4``, to 1e-10."""
    if chunk == "each":  # windows "long" from 5 samples on: transformed one at a time
        monkeypatch.setattr(fourier, "PER_WINDOW_SAMPLES", 5)
    elif chunk is not None:
        monkeypatch.setattr(fourier, "_CHUNK_SAMPLES", chunk)
        monkeypatch.setattr(fourier, "_FUND_CHUNK", chunk)
    t, v = _signal(kind)
    a, b = _windows_of(t, 7, gap)
    kmax = 4
    lin = fourier_linear_periods(t, v, a, b, kmax)
    st = fourier_step_periods(t, v, a, b, kmax)
    fund = fourier_linear_fundamental(t, v, a, b)
    assert lin.shape == st.shape == (7, kmax + 1) and fund.shape == (7,)
    for i in range(a.size):
        w = np.arange(kmax + 1) * 2 * math.pi / (b[i] - a[i])
        want_l = ref_linear(t, v, a[i], b[i], w)
        _check(lin[i], want_l, ("linear", i))
        _check(fund[i], want_l[1], ("fundamental", i))
        _check(st[i], ref_step(t, v, a[i], b[i], w), ("step", i))
        _check(fourier_linear(t, v, a[i], b[i], w), want_l, ("scalar linear", i))
        _check(fourier_step(t, v, a[i], b[i], w), ref_step(t, v, a[i], b[i], w), ("scalar", i))


@pytest.mark.parametrize("kind", ["regular", "irregular"])
def test_overlapping_empty_and_reversed_windows(kind):
    """Windows that overlap (the fundamental's general path), one between two samples (no
    sample inside), one of zero length and one reversed (zeros): each the closed form."""
    t, v = _signal(kind, 200)
    h = float(np.min(np.diff(t)))
    a = np.array([t[5] + 0.1 * h, t[20] + 0.2 * h, t[30] + 0.5 * h, t[40], t[60], t[90]])
    b = np.array([t[30] + 0.3 * h, t[50] + 0.7 * h, t[30] + 0.6 * h, t[40], t[50], t[150]])
    kmax = 3
    lin = fourier_linear_periods(t, v, a, b, kmax)
    st = fourier_step_periods(t, v, a, b, kmax)
    fund = fourier_linear_fundamental(t, v, a, b)
    for i in range(a.size):
        if not b[i] > a[i]:
            assert np.all(lin[i] == 0) and np.all(st[i] == 0) and fund[i] == 0
            continue
        w = np.arange(kmax + 1) * 2 * math.pi / (b[i] - a[i])
        want_l = ref_linear(t, v, a[i], b[i], w)
        _check(lin[i], want_l, ("linear", i))
        _check(fund[i], want_l[1], ("fundamental", i))
        _check(st[i], ref_step(t, v, a[i], b[i], w), ("step", i))
    # disjoint windows thinly spread over the samples: the general path, the same integrals
    a2, b2 = a[[0, 5]], b[[0, 5]]
    f2 = fourier_linear_fundamental(t, v, a2, b2)
    for i in range(2):
        w1 = 2 * math.pi / (b2[i] - a2[i])
        _check(f2[i], ref_linear(t, v, a2[i], b2[i], w1)[0], ("thin", i))
    # no window, no sample
    assert fourier_linear_periods(t, v, a[:0], b[:0], 2).shape == (0, 3)
    assert fourier_step_periods(t[:0], v[:0], a, b, 2).shape == (6, 3)
    assert not np.any(fourier_step_periods(t[:0], v[:0], a, b, 2))
    assert not np.any(fourier_linear_periods(t[:0], v[:0], a, b, 2))
