"""The estimates of ``relayid.estimate`` against their formulas and the true plant: the tests
that mutation testing (``python scripts/mutation.py estimate``, docs/benchmarks.md) called for."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import recording_of

from relayid.analyze import analyze
from relayid.estimate import _inverse, paper_estimates, period_values
from relayid.plant import Plant
from relayid.segment import find_relay_tests
from relayid.simulate import Phase, Relay, simulate


@pytest.mark.parametrize("x", [0.25, 1.0, 4.0])
def test_inverse_is_c_over_x_with_the_delta_method_error_for_any_positive_x(x):
    """``c / x`` with the standard error ``c xs / x^2`` (the delta method) and the interval of
    ``x`` mapped end for end, for an ``x`` below, at and above 1."""
    c, xs = 3.0, 0.01
    v, se, ci = _inverse(c, x, xs, (0.9 * x, 1.1 * x))
    assert v == pytest.approx(c / x, rel=1e-15)
    assert se == pytest.approx(c * xs / x**2, rel=1e-15)
    assert ci == pytest.approx((c / (1.1 * x), c / (0.9 * x)), rel=1e-15)
    v, se, ci = _inverse(c, -x, xs, (-1.1 * x, -0.9 * x))
    assert math.isnan(v) and se is None and ci is None


def _paper(relay, pre_time):
    sim = simulate(
        Plant.sopdt(1.0, 5.0, 1.0, 1.0),
        relay,
        duration=100,
        scan_time=0.01,
        pre_time=pre_time,
        u0=50,
        y0=20,
    )
    rec = recording_of(sim)
    test = find_relay_tests(rec)[0]
    return rec, test, paper_estimates(rec, test)


def test_area_ratio_kp_says_how_it_was_taken_or_why_not():
    """The area-ratio Kp's method, period count and interval: against the baseline of a biased
    test (the true gain 1 inside its interval, measured 1.6e-5 off), undefined under an ideal
    relay, not computed without a baseline (NaN, no interval, no standard error)."""
    rec, test, est = _paper(Relay(1.0, 0.1), 20)
    kp = est["Kp"]
    assert kp.method == "area-ratio (Eq. 20)"
    # the periods with an area window (12 of the 13 settled ones)
    windows = int(np.count_nonzero(np.isfinite(period_values(rec, test).win_len)))
    assert kp.n_periods == windows >= 10
    assert abs(kp.value - 1.0) < 1e-3 and kp.ci95[0] < 1.0 < kp.ci95[1]
    assert 0 < kp.stderr < 1e-3 and kp.unit == "y/u"
    rec, test, est = _paper(Relay(1.0), 20)
    kp = est["Kp"]
    assert test.kind == "ideal" and math.isnan(kp.value)
    assert kp.method == "undefined under an ideal relay (no net input area; Eq. 20 needs a bias)"
    assert kp.ci95 is None and kp.stderr is None
    assert kp.n_periods == int(np.count_nonzero(np.isfinite(period_values(rec, test).win_len)))
    rec, test, est = _paper(Relay(1.0, 0.1), 0)
    kp = est["Kp"]
    assert not test.has_baseline and math.isnan(kp.value)
    assert kp.method.startswith("not computed: no baseline (Eq. 20 takes y against")
    assert kp.ci95 is None and kp.stderr is None


def test_two_step_kp_away_from_zero_is_the_true_gain_against_the_previous_phase():
    """The two-step Kp (an output-biased phase, then the input bias on top) of a linear plant
    logged at u0 = 50, y0 = 20 (not 0: the reference's shift ``ref.u - u0`` is then not
    ``ref.u + u0``): the true gain 1 within 1e-3 (2.9e-4 measured) and inside its interval, its
    method naming the previous phase."""
    d = 0.5
    phases = [Phase(Relay(1.0, delta_o=d), 70.0), Phase(Relay(1.0, 0.1, delta_o=d), 90.0)]
    sim = simulate(
        Plant.sopdt(1.0, 5.0, 1.0, 1.0), phases, scan_time=0.01, pre_time=30, u0=50, y0=20
    )
    tests = analyze(recording_of(sim)).to_dict()["tests"]
    kp = tests[1]["estimates"]["Kp"]
    assert tests[1]["kp_reference"]["source"] == "previous-phase"
    assert kp["method"] == "area-ratio (Eq. 20) against the previous phase's operating point"
    assert abs(kp["value"] - 1.0) < 1e-3
    assert kp["ci95"][0] <= 1.0 <= kp["ci95"][1] and kp["ci95"][1] - kp["ci95"][0] < 0.01


def test_two_periods_with_an_exact_reference_take_t_on_one_degree_of_freedom():
    """Two windows, an exact reference and no noise: the end terms alone, estimated from two
    residuals (one degree of freedom): the half-width is t(0.975, 1) = 12.706 standard errors
    (Welch-Satterthwaite gives exactly 1; its floor is 1, not more)."""
    from relayid.estimate import KpReference, kp_error_parts, kp_interval

    ref = KpReference(0.0, 0.0, 0.0, 0.0, "baseline")
    iy, iu, L = np.array([2.1, 1.9]), np.array([1.0, 1.0]), np.array([5.0, 5.0])
    kp, se, ci = kp_interval(iy, iu, L, ref)
    assert kp == pytest.approx(2.0, rel=1e-15)
    # V_B = sum r^2 / (2 (n - 1/n)) = 0.02 / 3; se = sqrt(2 V_B) / sum(u) = sqrt(0.04 / 3) / 2
    assert se == pytest.approx(math.sqrt(0.04 / 3) / 2, rel=1e-12)
    assert kp_error_parts(iy, iu, L, ref)[1].dof(kp) == 1.0
    assert ci[1] - kp == pytest.approx(12.706204736174698 * se, rel=1e-12)
    assert kp - ci[0] == pytest.approx(12.706204736174698 * se, rel=1e-12)


# ------------------------------------------------- the integrals and interpolation (issue 33)
# (``python scripts/mutation.py integrals``: _numerics/integrate.py against references
# computed apart: numpy's interp, a loop over the samples, closed forms)


def _irregular(seed: int, n: int = 40) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.05, 1.5, n)) - 3.0
    return t, rng.normal(0.0, 2.0, n)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_interp_at_is_numpys_interp_inside_outside_and_at_the_samples(seed):
    from relayid._numerics.integrate import interp_at

    t, v = _irregular(seed)
    rng = np.random.default_rng(100 + seed)
    q = np.r_[rng.uniform(t[0] - 2.0, t[-1] + 2.0, 200), t, t[0] - 1.0, t[-1] + 1.0, t[0], t[-1]]
    got = interp_at(q, t, v)
    assert got.shape == q.shape
    np.testing.assert_allclose(got, np.interp(q, t, v), rtol=1e-13, atol=1e-13)
    # a scalar and a list of queries, as np.interp takes them
    assert float(interp_at(np.float64(t[3] + 0.25 * (t[4] - t[3])), t, v)) == pytest.approx(
        v[3] + 0.25 * (v[4] - v[3]), rel=1e-13, abs=1e-13
    )


def test_interp_at_of_one_sample_holds_it_of_none_is_nan_and_a_repeated_instant_jumps():
    from relayid._numerics.integrate import interp_at

    q = np.array([-1.0, 0.0, 5.0])
    np.testing.assert_array_equal(interp_at(q, np.array([2.0]), np.array([7.5])), [7.5] * 3)
    assert np.isnan(interp_at(q, np.array([]), np.array([]))).all()
    assert interp_at(q, np.array([]), np.array([])).shape == (3,)
    # two samples at one instant (a jump): before it the left line, at and after it the right
    t = np.array([0.0, 1.0, 1.0, 2.0])
    v = np.array([0.0, 2.0, 6.0, 8.0])
    got = interp_at(np.array([0.5, 1.0, 1.5, 2.0, 3.0]), t, v)
    np.testing.assert_allclose(got, [1.0, 6.0, 7.0, 8.0, 8.0], rtol=0, atol=1e-15)
    # a repeated last or first instant (a jump at the end or the start): numpy's answer,
    # the value after the last jump from its instant on, the first value before the first
    q = np.array([-1.0, 0.0, 0.5, 1.5, 2.0, 3.0])
    for t, v in [
        (np.array([0.0, 1.0, 2.0, 2.0]), np.array([0.0, 1.0, 3.0, 5.0])),
        (np.array([0.0, 0.0, 1.0, 2.0]), np.array([4.0, 0.0, 1.0, 3.0])),
    ]:
        np.testing.assert_allclose(interp_at(q, t, v), np.interp(q, t, v), rtol=0, atol=1e-15)
    # two samples only, the ends held beyond them
    got = interp_at(np.array([-1.0, 0.25, 3.0]), np.array([0.0, 2.0]), np.array([1.0, 5.0]))
    np.testing.assert_allclose(got, [1.0, 1.5, 5.0], rtol=0, atol=1e-15)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_linear_integral_is_the_exact_integral_of_numpys_interpolant(seed):
    """Against the trapezoid of ``np.interp`` over every sample inside and the two ends (the
    integral of a piecewise line, exact), windows inside, across and beyond the samples."""
    from relayid._numerics.integrate import integrate_linear

    t, v = _irregular(seed)
    rng = np.random.default_rng(200 + seed)
    for a, b in [
        (t[0] - 2.0, t[-1] + 3.0),
        (t[2], t[9]),
        *rng.uniform(t[0] - 1, t[-1] + 1, (20, 2)),
    ]:
        a, b = float(min(a, b)), float(max(a, b))
        grid = np.r_[a, t[(t > a) & (t < b)], b]
        want = float(
            np.sum(0.5 * (np.interp(grid[1:], t, v) + np.interp(grid[:-1], t, v)) * np.diff(grid))
        )
        assert integrate_linear(t, v, a, b) == pytest.approx(want, rel=1e-12, abs=1e-12)
        assert integrate_linear(t, v, b, a) == 0.0
    # a line integrates to its closed form wherever the window lies inside the samples
    tl = np.sort(rng.uniform(0.0, 10.0, 30))
    a, b = float(tl[3] + 0.1), float(tl[-4] - 0.2)
    got = integrate_linear(tl, 3.0 * tl - 2.0, a, b)
    assert got == pytest.approx(1.5 * (b * b - a * a) - 2.0 * (b - a), rel=1e-13)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_step_integral_is_a_loop_over_the_held_values(seed):
    """Against a loop holding ``v[k]`` on ``[t[k], t[k+1])`` (the first value before the first
    sample, the last after the last), for windows opening and closing at and between samples."""
    from relayid._numerics.integrate import integrate_step

    t, v = _irregular(seed)
    rng = np.random.default_rng(300 + seed)

    def held(a: float, b: float) -> float:
        edges = np.r_[-np.inf, t[1:], np.inf]  # v[k] holds on [edges[k], edges[k+1])
        total = 0.0
        for k in range(t.size):
            lo, hi = max(a, edges[k]), min(b, edges[k + 1])
            if hi > lo:
                total += v[k] * (hi - lo)
        return total

    pairs = [(t[0] - 2.0, t[-1] + 3.0), (t[2], t[9]), (t[5], t[5] + 1e-3), (t[-1] + 1, t[-1] + 2)]
    for a, b in [*pairs, *rng.uniform(t[0] - 1, t[-1] + 1, (20, 2))]:
        a, b = float(min(a, b)), float(max(a, b))
        assert integrate_step(t, v, a, b) == pytest.approx(held(a, b), rel=1e-12, abs=1e-12)


def test_interp_at_before_a_repeated_first_instant_holds_the_first_value_without_warnings():
    """Two samples at the first instant: before it the first value (np.interp's), no division
    by the zero-length interval (numpy's warnings raised as errors)."""
    import warnings

    from relayid._numerics.integrate import interp_at

    t = np.array([0.0, 0.0, 1.0, 2.0])
    v = np.array([4.0, -1.0, 3.0, 5.0])
    q = np.array([-2.0, -0.5, 0.5, 1.5])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        got = interp_at(q, t, v)
    np.testing.assert_allclose(got, np.interp(q, t, v), rtol=0, atol=1e-15)
    assert got[0] == 4.0
