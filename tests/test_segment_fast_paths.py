"""The segmenter's array paths against what they replaced: the fundamental of windows one
after another (``harmonics.fourier_linear_fundamental``) against the exact integral and the
general batched transform, and the level walk that splits a phase (``segment._LevelWalk``)
against the switch-by-switch walk it replaced."""

import math

import numpy as np
import pytest

from relayid import switching as sw
from relayid.harmonics import fourier_linear_fundamental, fourier_linear_periods
from relayid.segment.thresholds import _LevelWalk

RNG = np.random.default_rng(7)


def _windows(n: int, p: float, t0: float = 3.3) -> tuple[np.ndarray, np.ndarray]:
    e = t0 + np.cumsum(RNG.uniform(0.9 * p, 1.1 * p, n + 1))
    return e[:-1], e[1:]


@pytest.mark.parametrize("grid", ["regular", "irregular", "sparse"])
def test_fundamental_of_a_line_is_exact(grid):
    # y = c + m t, linear between any samples: int_a^b y e^{-jw(t-a)} dt = j m P^2 / (2 pi)
    n = {"regular": 50_000, "irregular": 50_000, "sparse": 400}[grid]
    if grid == "regular":
        t = np.arange(n) * 0.1
    else:
        t = np.sort(RNG.uniform(0, 5000, n))
    y = 2.0 + 0.3 * t
    a, b = _windows(60, 60.0)
    got = fourier_linear_fundamental(t, y, a, b)
    want = 1j * 0.3 * (b - a) ** 2 / (2 * math.pi)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


def _cases():
    t = np.arange(200_000) * 0.1
    y = np.sin(2 * np.pi * t / 60) + 0.01 * RNG.standard_normal(t.size)
    a, b = _windows(300, 60.0)
    t_irr = np.cumsum(RNG.uniform(0.05, 0.15, t.size))
    t_one = t.copy()
    t_one[5000] += 0.03  # one window irregular, the others regular
    return {
        "contiguous": (t, y, a, b),
        "with gaps": (t, y, a[::2], b[::2]),
        "ends on samples": (t, y, t[1000:100_000:600], t[1600:100_600:600]),
        "irregular grid": (t_irr, y, a, b),
        "one irregular window": (t_one, y, a, b),
        "empty and outside": (t, y, np.array([-50.0, -10.0, 5.0]), np.array([-10.0, 2.0, 5.05])),
        "overlapping (general path)": (t, y, a[:-1], b[1:]),
    }


@pytest.mark.parametrize("name", list(_cases()))
def test_fundamental_equals_the_general_transform(name):
    t, y, a, b = _cases()[name]
    want = fourier_linear_periods(t, y, a, b, 1)[:, 1]
    got = fourier_linear_fundamental(t, y, a, b)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * max(np.abs(want).max(), 1.0))


def _walk_reference(lo, hi, times, kinds, tol):
    """The switch-by-switch walk of relayid 2026-12-24 (segment._LevelWalk.cuts)."""
    mid = 0.5 * (lo + hi)

    def outside(q, r_lo, r_hi):
        if lo[q] > r_hi:
            return lo[q] - r_hi
        if hi[q] < r_lo:
            return hi[q] - r_lo
        return 0.0

    def level_range(r):
        ll, hh = max(lo[i] for i in r), min(hi[i] for i in r)
        if ll <= hh:
            return ll, hh
        return min(mid[i] for i in r), max(mid[i] for i in r)

    nxt, last = [-1] * kinds.size, {1: -1, -1: -1}
    for k in range(kinds.size - 1, -1, -1):
        nxt[k], last[int(kinds[k])] = last[int(kinds[k])], k
    cuts, ref = [], {1: [], -1: []}
    for k in range(times.size):
        r = ref[int(kinds[k])]
        if len(r) >= 2:
            r_lo, r_hi = level_range(r[-3:])
            dev, q = outside(k, r_lo, r_hi), nxt[k]
            if abs(dev) > tol and q >= 0:
                dq = outside(q, r_lo, r_hi)
                if abs(dq) > tol and (dq > 0) == (dev > 0):
                    cuts.append(float(times[k]))
                    ref = {1: [], -1: []}
        ref[int(kinds[k])].append(k)
    return cuts


@pytest.mark.parametrize("seed", range(12))
def test_level_walk_cuts_where_the_switch_by_switch_walk_did(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 400))
    kinds = np.where(np.arange(n) % 2 == 0, 1, -1) * (1 if seed % 2 else -1)
    if seed % 3 == 0:
        kinds[rng.integers(0, n, n // 10)] *= -1  # a missed switch here and there
    times = np.cumsum(rng.uniform(1, 3, n))
    # the level steps a few times; noise makes some brackets miss each other
    blocks = 5 if seed % 3 != 1 else max(n // 4, 1)  # (cuts close together: the restarts)
    level = np.repeat(rng.normal(0, 1, blocks), -(-n // blocks))[:n] * (seed % 4 > 0)
    e1 = level + kinds * 0.2 + rng.normal(0, 0.05 + 0.1 * (seed % 5 == 0), n)
    e2 = e1 + rng.uniform(-0.2, 0.2, n)
    br = sw.Brackets(times - 0.1, times, e1, e2, 0.01 * (seed % 2))
    w = _LevelWalk(br)
    want = _walk_reference(w.lo_a, w.hi_a, times, kinds, 0.3)
    assert w.cuts(times, kinds, 0.3) == want
    if seed % 4:
        assert want, "the case holds no cut: it tests nothing of the restarts"
