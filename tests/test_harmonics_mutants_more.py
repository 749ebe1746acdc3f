"""``relayid.harmonics``'s batched transforms on the signals that take their other branches:
a log regular in part, windows of one or two samples, a held signal of repeated values; each
against the closed-form integrals of tests/test_harmonics_mutants.py."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_harmonics_mutants import _check, ref_linear, ref_step

import relayid._numerics.fourier as fourier
from relayid.harmonics import (
    fourier_linear_fundamental,
    fourier_linear_periods,
    fourier_step_periods,
)


def _half_regular(n=300, seed=11, regular_first=True):
    """Regular at 0.04 s for one half, irregular for the other."""
    rng = np.random.default_rng(seed)
    if regular_first:
        t1 = np.arange(n // 2) * 0.04
        t2 = t1[-1] + np.cumsum(rng.uniform(0.01, 0.07, n - n // 2))
    else:
        t1 = np.cumsum(rng.uniform(0.01, 0.07, n // 2))
        t2 = t1[-1] + np.arange(1, n - n // 2 + 1) * 0.04
    t = np.r_[t1, t2]
    v = np.cos(0.9 * t) + 0.3 * rng.normal(size=n)
    return t, v


def _all(t, v, a, b, kmax):
    return (
        fourier_linear_periods(t, v, a, b, kmax),
        fourier_step_periods(t, v, a, b, kmax),
        fourier_linear_fundamental(t, v, a, b),
    )


def _against_closed_forms(t, v, a, b, kmax, got):
    lin, st, fund = got
    for i in range(a.size):
        w = np.arange(kmax + 1) * 2 * math.pi / (b[i] - a[i])
        want_l = ref_linear(t, v, a[i], b[i], w)
        _check(lin[i], want_l, ("linear", i))
        _check(fund[i], want_l[1], ("fundamental", i))
        _check(st[i], ref_step(t, v, a[i], b[i], w), ("step", i))


@pytest.mark.parametrize("first", [True, False], ids=["regular-first", "irregular-first"])
@pytest.mark.parametrize("each", [False, True], ids=["batched", "one-at-a-time"])
def test_windows_regular_and_irregular_in_one_log(each, first, monkeypatch):
    """Windows on the regular half and on the irregular half of one log (a regular window's
    inner intervals share one kernel, an irregular one's get their own), and a window across
    the change."""
    if each:
        monkeypatch.setattr(fourier, "PER_WINDOW_SAMPLES", 5)
    t, v = _half_regular(regular_first=first)
    edges = np.linspace(t[0] + 0.011, t[-1] - 0.013, 7)
    a, b = edges[:-1], edges[1:]
    _against_closed_forms(t, v, a, b, 3, _all(t, v, a, b, 3))


def test_windows_of_one_or_two_samples_and_a_held_signal_of_repeats():
    """Windows holding no, one, two and three samples (no inner interval to share a kernel),
    and a step-hold signal of two levels logged at every scan (runs of equal samples are one
    step)."""
    t = np.arange(40) * 0.1
    v = np.sin(t) + 0.05 * t**2
    h = 0.1
    starts = np.array([0.32, 0.93, 1.55, 2.12, 2.71])
    lens = np.array([0.05, 0.13, 0.24, 0.31, 0.9]) + 1e-3
    a, b = starts, starts + lens
    assert [int(np.sum((t > x) & (t < y))) for x, y in zip(a, b, strict=True)] == [0, 1, 2, 3, 9]
    _against_closed_forms(t, v, a, b, 2, _all(t, v, a, b, 2))
    # two levels, switched every 7 and 5 scans: runs of equal values
    u = np.where((np.arange(120) % 12) < 7, 1.05, -0.95)
    tu = np.arange(120) * h
    a2 = np.array([0.0, 1.2, 2.4, 3.6]) + 0.03
    b2 = a2 + 1.2
    st = fourier_step_periods(tu, u, a2, b2, 3)
    for i in range(a2.size):
        w = np.arange(4) * 2 * math.pi / (b2[i] - a2[i])
        _check(st[i], ref_step(tu, u, a2[i], b2[i], w), ("held", i))
    # the square wave's own harmonics: 0.7 s of the 1.2 s period at +1.05, 0.5 s at -0.95 (a
    # window starting at a switch: U_k = (1.05 + 0.95) (1 - e^{-j k w 0.7}) / (j k w))
    a3 = np.array([0.0, 1.2])
    st = fourier_step_periods(tu, u, a3, a3 + 1.2, 3)
    w1 = 2 * math.pi / 1.2
    for k in (1, 2, 3):
        want = 2.0 * (1 - np.exp(-1j * k * w1 * 0.7)) / (1j * k * w1)
        assert abs(st[0, k] - want) < 1e-12 and abs(st[1, k] - want) < 1e-12
    assert st[0, 0] == pytest.approx(1.05 * 0.7 - 0.95 * 0.5, abs=1e-12)


def test_two_periods_have_the_standard_error_of_their_two_ratios():
    """With two periods the standard error is the scatter of the two per-period ratios
    ``G_p = Y_p / U_p`` over sqrt(2) (ddof 1), recomputed here with the scalar transforms."""
    from dataclasses import replace

    from helpers import recording_of

    from relayid.harmonics import fourier_linear, fourier_step, harmonics
    from relayid.plant import Plant
    from relayid.segment import find_relay_tests
    from relayid.simulate import Relay, simulate

    sim = simulate(Plant.fopdt(1.0, 10.0, 2.0), Relay(1.0, 0.05), duration=60, scan_time=0.05)
    rec = recording_of(sim)
    test = find_relay_tests(rec)[0]
    two = replace(test, periods=test.periods[1:3])
    H = harmonics(rec, two)
    assert H.n_periods == 2 and len(H.points) >= 3
    for p in H.points:
        G = []
        for q in two.periods:
            P = q.end - q.start
            w = np.array([p.k * 2 * math.pi / P])
            U = fourier_step(rec.u.t, rec.u.values - two.u0, q.start, q.end, w)[0]
            Y = fourier_linear(rec.y.t, rec.y.values - two.y0, q.start, q.end, w)[0]
            G.append(Y / U)
        G = np.array(G)
        se = math.sqrt(np.var(G.real, ddof=1) + np.var(G.imag, ddof=1)) / math.sqrt(2)
        assert p.stderr == pytest.approx(se, rel=1e-9) and se > 0


def test_the_fundamental_of_two_samples_one_sample_or_no_window():
    """The fundamental's own path at its smallest: one window holding just two samples (one
    inner interval), a signal of one sample (a constant: 0 over a whole period), no window."""
    t = np.array([0.0, 0.4, 0.9, 1.5])
    v = np.array([0.3, -1.2, 2.0, 0.7])
    a, b = np.array([0.2]), np.array([1.1])
    w1 = 2 * math.pi / 0.9
    _check(fourier_linear_fundamental(t, v, a, b), ref_linear(t, v, 0.2, 1.1, [w1]), "two")
    one = fourier_linear_fundamental(t[:1], v[:1], a, b)
    assert one.shape == (1,) and abs(one[0]) < 1e-15
    assert fourier_linear_fundamental(t, v, a[:0], b[:0]).shape == (0,)


def test_a_window_before_the_first_sample_and_an_empty_last_window():
    """A window that starts before the first sample (the value held back to it) and, last, a
    window of zero length (no interval: zeros) after windows one after another (the
    fundamental's own path takes the first three alone: a zero-length window sends all to the
    general one)."""
    t = np.arange(1, 60) * 0.05
    v = np.cos(2.1 * t) + 0.2 * t
    a = np.array([0.01, 0.83, 1.71, 2.4])
    b = np.array([0.83, 1.71, 2.4, 2.4])
    lin, st, fund = _all(t, v, a, b, 2)
    _against_closed_forms(t, v, a[:3], b[:3], 2, (lin[:3], st[:3], fund[:3]))
    assert not np.any(lin[3]) and not np.any(st[3]) and fund[3] == 0
    own = fourier_linear_fundamental(t, v, a[:3], b[:3])
    for i in range(3):
        w1 = 2 * math.pi / (b[i] - a[i])
        _check(own[i], ref_linear(t, v, a[i], b[i], [w1])[0], ("own path", i))


def test_windows_between_two_samples_hold_no_sample_and_are_the_line_s_integrals():
    """Windows one after another that each fall inside one sampling interval (no sample in
    any: the fundamental's own path, all of it from the two partial ends), against the closed
    forms; a line ``c0 + c1 t`` over a whole period gives ``j c1 L^2 / (2 pi)``."""
    t = np.arange(10) * 1.0
    v = np.array([0.3, -1.2, 2.0, 0.7, 0.0, 1.5, -0.4, 0.9, 2.2, -1.0])
    a = np.array([0.1, 0.5, 2.2, 2.8])
    b = np.array([0.4, 0.9, 2.7, 2.95])
    lin, st, fund = _all(t, v, a, b, 2)
    _against_closed_forms(t, v, a, b, 2, (lin, st, fund))
    for i in range(a.size):
        k = int(a[i])
        slope, L = v[k + 1] - v[k], b[i] - a[i]
        assert fund[i] == pytest.approx(1j * slope * L * L / (2 * math.pi), rel=1e-9, abs=1e-12)
    # all of them inside one step (no sample between the first window's start and the last's end)
    a, b = a[:2], b[:2]
    lin, st, fund = _all(t, v, a, b, 2)
    _against_closed_forms(t, v, a, b, 2, (lin, st, fund))


def test_the_fundamental_of_a_last_window_longer_than_a_chunk():
    """Two short windows, then one of 70,000 samples (more than the fundamental's chunk of
    2^16): the chunks' bounds past the first, against the closed forms of each window."""
    t = np.arange(70_100) * 0.001
    v = np.cos(2.3 * t) + 0.05 * t
    a = np.array([0.0005, 0.0105, 0.0205])
    b = np.array([0.0105, 0.0205, 70.0205])
    fund = fourier_linear_fundamental(t, v, a, b)
    for i in range(a.size):
        w1 = 2 * math.pi / (b[i] - a[i])
        _check(fund[i], ref_linear(t, v, a[i], b[i], [w1])[0], ("window", i))


def test_overlapping_windows_take_the_general_path_and_are_each_window_s_integral():
    """Windows that overlap (a period's window over the next: the fundamental's own path,
    which takes windows one after another, must not take them), the third overlapping the
    second but not the first, against the closed forms."""
    t = np.arange(1, 80) * 0.04
    v = np.sin(1.7 * t) + 0.3 * t
    a = np.array([0.1, 1.0, 1.5])
    b = np.array([1.0, 2.0, 2.5])
    got = fourier_linear_fundamental(t, v, a, b)
    for i in range(a.size):
        w1 = 2 * math.pi / (b[i] - a[i])
        _check(got[i], ref_linear(t, v, a[i], b[i], [w1])[0], ("overlapping", i))
    a, b = np.array([0.1, 0.5]), np.array([1.2, 1.6])
    got = fourier_linear_fundamental(t, v, a, b)
    for i in range(a.size):
        w1 = 2 * math.pi / (b[i] - a[i])
        _check(got[i], ref_linear(t, v, a[i], b[i], [w1])[0], ("overlapping", i))


@pytest.mark.parametrize("each", [False, True], ids=["batched", "one-at-a-time"])
def test_a_zero_length_window_is_complex_zeros_without_a_division_by_zero(each, monkeypatch):
    """A window of zero length (``a == b``) on every path gives complex zeros, and no path
    divides by its zero length (numpy's warnings raised as errors)."""
    import warnings

    if each:
        monkeypatch.setattr(fourier, "PER_WINDOW_SAMPLES", 5)
    t = np.arange(1, 60) * 0.05
    v = np.cos(2.1 * t) + 0.2 * t
    a = np.array([0.3, 1.0, 1.4])
    b = np.array([1.0, 1.0, 2.6])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        lin, st, fund = _all(t, v, a, b, 2)
        one_l = fourier.fourier_linear(t, v, 1.0, 1.0, np.array([0.0, 1.0]))
        one_s = fourier.fourier_step(t, v, 1.0, 1.0, np.array([0.0, 1.0]))
    for x in (lin, st, fund, one_l, one_s):
        assert x.dtype == complex
    assert not np.any(lin[1]) and not np.any(st[1]) and fund[1] == 0
    assert not np.any(one_l) and not np.any(one_s) and one_l.shape == one_s.shape == (2,)
    _against_closed_forms(t, v, a[[0, 2]], b[[0, 2]], 2, (lin[[0, 2]], st[[0, 2]], fund[[0, 2]]))


def _jittered_windows():
    """A log of 0.01 s steps: exact in its first window, jittered by 5e-9 s in the second (not
    regular: 1e-9 of a step is 1e-11 s), by up to 20 % in the third and fourth; five windows
    one after another, the last inside one step (no inner interval)."""
    rng = np.random.default_rng(5)
    h = 0.01
    k = np.arange(400)
    jitter = np.where(k < 100, 0.0, np.where(k < 202, 5e-9, 0.2 * h))
    t = k * h + jitter * rng.uniform(-1.0, 1.0, k.size)
    v = np.cos(3.1 * t) + 0.4 * np.sin(11.0 * t) + 0.3 * rng.normal(size=k.size)
    a = np.array([0.0005, 1.0005, 2.0005, 3.0005, 3.9852])
    b = np.array([1.0005, 2.0005, 3.0005, 3.9852, 3.9858])
    return t, v, a, b


@pytest.mark.parametrize("tiny_only", [False, True], ids=["mixed", "5e-9-jitter-only"])
def test_a_step_jittered_by_5e_9_s_or_more_is_not_a_regular_log(tiny_only):
    """Windows exactly regular, jittered by 5e-9 s on 0.01 s steps (5e-7 of a step: more than
    the 1e-9 that makes intervals one kernel, and enough to move the result by ~1e-8), jittered
    by 20 %, and inside one step; then the 5e-9-jittered window alone: each against the closed
    forms at 1e-10."""
    t, v, a, b = _jittered_windows()
    if tiny_only:
        keep = (t > 0.9) & (t < 2.1)
        t, v, a, b = t[keep], v[keep], a[1:2], b[1:2]
    _against_closed_forms(t, v, a, b, 3, _all(t, v, a, b, 3))
    for i in range(a.size):
        w = np.arange(4) * 2 * math.pi / (b[i] - a[i])
        _check(fourier.fourier_linear(t, v, a[i], b[i], w), ref_linear(t, v, a[i], b[i], w), i)


def test_windows_holding_only_the_first_or_the_last_sample_or_past_the_last():
    """Windows one after another from before the first sample to past the last: one holding
    the first sample alone, one the last alone, one beyond every sample (the end value held):
    each against the closed forms, on the fundamental's own path and the batched ones."""
    t = np.arange(10) * 1.0
    v = np.array([0.3, -1.2, 2.0, 0.7, 0.0, 1.5, -0.4, 0.9, 2.2, -1.0])
    a = np.array([-0.5, 0.6, 2.5, 8.4, 9.6])
    b = np.array([0.6, 2.5, 8.4, 9.6, 10.5])
    _against_closed_forms(t, v, a, b, 2, _all(t, v, a, b, 2))


@pytest.mark.parametrize("n", [2, 3, 4])
def test_one_window_a_chunk_for_an_even_or_odd_count_of_windows(n, monkeypatch):
    """The batched transforms' chunks of one window each (``_CHUNK_SAMPLES = 1``), for two,
    three and four windows: every window, the last too, against the closed forms."""
    monkeypatch.setattr(fourier, "_CHUNK_SAMPLES", 1)
    monkeypatch.setattr(fourier, "_FUND_CHUNK", 1)
    t, v, a, b = _jittered_windows()
    _against_closed_forms(t, v, a[:n], b[:n], 2, _all(t, v, a[:n], b[:n], 2))


def test_a_regular_log_but_its_last_inner_interval_is_not_regular():
    """A 0.1 s log whose last inner interval of the window is 0.13 s (a sample late by
    0.03 s): not one kernel for all of them, against the closed forms."""
    t = np.arange(41) * 0.1
    t[39] += 0.03
    v = np.cos(1.3 * t) + 0.5 * np.sin(4.0 * t)
    a, b = 0.05, 3.95
    w = np.arange(4) * 2 * math.pi / (b - a)
    _check(fourier.fourier_linear(t, v, a, b, w), ref_linear(t, v, a, b, w), "last inner")
    aa, bb = np.array([a]), np.array([b])
    _against_closed_forms(t, v, aa, bb, 3, _all(t, v, aa, bb, 3))
