"""The screen's two kernels on long signals against their definitions: the robust ends are the
order statistics ``np.partition`` gives (the candidate search must not change a value), and
the wild-sample mask marks exactly the absurd samples and the short isolated far runs."""

from __future__ import annotations

import numpy as np
import pytest

from relayid.screen import ABSURD, WILD_ISOLATION, WILD_RANGES, WILD_RUN, _robust_ends, _wild


def _signals():
    rng = np.random.default_rng(35)
    n = 250_000
    yield rng.standard_normal(n)  # distinct values
    yield np.round(rng.standard_normal(n), 1)  # many ties (a rounded historian export)
    yield np.repeat(rng.integers(0, 5, n // 50), 50).astype(float)  # a few levels, long runs
    ramp = np.linspace(0.0, 1.0, 400_000)
    ramp[::9973] = 1e4  # spikes at both ends of the order
    ramp[5::7919] = -1e4
    yield ramp
    month = 20.0 + 0.01 * rng.standard_normal(2_000_000)
    month[1_000_000:1_001_500] += 5.0 * np.sign(np.sin(np.arange(1500) / 30.0))  # a test
    yield month
    yield np.full(150_000, 3.25)  # constant


@pytest.mark.parametrize("v", list(_signals()), ids=lambda v: f"n{v.size}")
def test_the_robust_ends_are_the_order_statistics_of_the_whole_signal(v):
    for k in (3, v.size // 1000, v.size // 100):
        lo, hi = _robust_ends(v, k)
        ref = np.partition(v, (k, v.size - 1 - k))
        assert lo == ref[k] and hi == ref[v.size - 1 - k], k


def test_the_robust_ends_of_a_signal_with_nan_or_inf_are_the_partitions():
    v = np.random.default_rng(1).standard_normal(200_000)
    v[10] = np.nan
    v[20] = np.inf
    lo, hi = _robust_ends(v, 200)
    ref = np.partition(v, (200, v.size - 201))
    assert lo == ref[200] and (hi == ref[v.size - 201] or (np.isnan(hi) and np.isnan(ref[-201])))


def _wild_by_definition(v: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """The module doc's rule, sample by sample (slow, plain)."""
    rng = hi - lo
    big = ABSURD * max(abs(lo), abs(hi), 1.0)
    absurd = np.array([not (abs(x) <= big) for x in v])
    far = absurd | np.array([x < lo - WILD_RANGES * rng or x > hi + WILD_RANGES * rng for x in v])
    out = absurd.copy()
    i = 0
    n = v.size
    while i < n:
        if not far[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and far[j + 1]:
            j += 1
        # (more than WILD_ISOLATION samples that are not far between it and the next)
        before = far[max(0, i - WILD_ISOLATION - 1) : i].any()
        after = far[j + 1 : j + 2 + WILD_ISOLATION].any()
        if j - i + 1 <= WILD_RUN and not before and not after:
            out[i : j + 1] = True
        i = j + 1
    return out


@pytest.mark.parametrize("spikes", [3, 40, 300])
def test_the_wild_mask_is_the_rule_of_the_module_doc(spikes):
    rng = np.random.default_rng(spikes)
    v = rng.standard_normal(60_000)
    at = rng.choice(28_000, spikes, replace=False)  # (clear of the runs placed below)
    for a in at:
        v[a : a + rng.integers(1, 8)] = rng.choice([50.0, -80.0, 1e300, np.nan, np.inf])
    v[30_000:30_040] = 60.0  # a long far run: kept
    v[40_000:40_600:60] = -70.0  # short far runs close together... 60 apart: isolated
    v[50_000:50_400:20] = 90.0  # ... and 20 apart: not isolated, kept
    lo, hi = -3.0, 3.0  # (the robust range of the standard normal samples)
    got = _wild(v, lo, hi)
    want = _wild_by_definition(v, lo, hi)
    assert np.array_equal(got, want)
    assert not got[30_000:30_040].any() and not got[50_000:50_400].any()
    assert got[40_060:40_540:60].all() and got[np.flatnonzero(np.isnan(v))].all()


def test_the_wild_mask_of_many_short_runs_is_the_rule_too():
    # over 4096 isolated short runs: the mask by run counts, not run by run
    v = np.random.default_rng(7).standard_normal(320_000)
    v[100::61] = 75.0
    v[130::3001] = -1e300
    lo, hi = -3.0, 3.0
    got = _wild(v, lo, hi)
    assert np.count_nonzero(got[100::61]) > 4096
    assert np.array_equal(got, _wild_by_definition(v, lo, hi))
