import math

import numpy as np
import pytest
from helpers import recording_of, rel_err

from relayid.estimate import (
    KpReference,
    area_windows,
    integrate_linear,
    integrate_step,
    kp_interval,
    observed_dead_time,
    paper_estimates,
)
from relayid.plant import Plant
from relayid.records import Recording, Signal, SourceInfo
from relayid.segment import find_relay_tests
from relayid.simulate import Relay, simulate


def test_trapezoid_integral_of_a_linear_signal_is_exact_with_interpolated_ends():
    t = np.array([0.0, 1.0, 3.0, 4.0])
    v = 2.0 * t + 1.0
    # int_0.5^3.5 (2t + 1) dt = [t^2 + t] = 15.75 - 0.75
    assert integrate_linear(t, v, 0.5, 3.5) == pytest.approx(15.0)


def test_step_integral_holds_each_value_until_the_next_sample():
    t = np.array([0.0, 1.0, 2.5, 4.0])
    v = np.array([1.0, -1.0, 3.0, 0.0])
    # [0.5,1): 1*0.5 ; [1,2.5): -1*1.5 ; [2.5,3.2): 3*0.7
    assert integrate_step(t, v, 0.5, 3.2) == pytest.approx(0.5 - 1.5 + 2.1)
    assert integrate_step(t, v, 1.0, 1.0) == 0.0


def test_irregular_timestamps_give_the_same_kp_as_a_regular_log():
    """Each signal on its own (irregular, different) timestamps: exception-compressed u."""
    sim = simulate(
        Plant.fopdt(1.0, 10.0, 2.0), Relay(1.0, 0.05), duration=120, scan_time=0.01, pre_time=20
    )
    rec = recording_of(sim)
    keep_u = np.r_[True, np.diff(sim.u) != 0]  # u only logged when it changes
    rng = np.random.default_rng(0)
    keep_y = rng.random(sim.t.size) < 0.5  # y at irregular instants
    keep_y[[0, -1]] = True
    sparse = Recording(
        {
            "u": Signal(sim.t[keep_u], sim.u[keep_u], "u", kind="step"),
            "y": Signal(sim.t[keep_y], sim.y[keep_y], "y"),
        },
        SourceInfo("sim", "simulation"),
    )
    k_full = paper_estimates(rec, find_relay_tests(rec)[0])["Kp"].value
    k_sparse = paper_estimates(sparse, find_relay_tests(sparse)[0])["Kp"].value
    # docs/method.md: Kp within 4e-6 at 10 ms (Example 3; 4.0e-8 measured); margin: float noise.
    # The sparse log has no claim: a sanity bound (1.1e-5 to 1.0e-4 over rng seeds 0-4)
    assert rel_err(k_sparse, 1.0) < 5e-3 and rel_err(k_full, 1.0) < KP_FINE_SCAN


def test_area_windows_are_whole_periods_on_equal_y_levels():
    sim = simulate(
        Plant.fopdt(12.8, 16.8, 1.0), Relay(1.0, 0.1), duration=60, scan_time=0.01, pre_time=10
    )
    rec = recording_of(sim)
    test = find_relay_tests(rec)[0]
    wins = area_windows(rec, test)
    assert wins[-1] is None  # the test ended before the last window closed
    got = [w for w in wins if w is not None]
    ya = np.interp([a for a, _ in got], sim.t, sim.y)
    yb = np.interp([b for _, b in got], sim.t, sim.y)
    # docs/method.md: each window between two crossings of y through the same level (1.0e-8
    # measured, a = 0.75); margin: the crossings' root tolerance and float noise
    np.testing.assert_allclose(ya, yb, atol=1e-6)
    for (a, b), p in zip(got, test.periods, strict=False):
        # no claim: a window is a whole period, not the switch-to-switch one (8.5e-3 s at most
        # measured, 3 scans): a sanity bound
        assert abs((b - a) - p.length) < 0.03


#: the paper's Examples 1, 3, 4 (plant, delta_i), as benchmarks/accuracy_kp_scan.py runs them
#: README, docs/method.md, docs/benchmarks.md (the kp_scan table): noise-free at 5-10 ms scans,
#: the area-ratio Kp within 4e-6 of the true gain (Examples 1, 3, 4)
KP_FINE_SCAN = 4e-6
#: docs/method.md: "up to 1.8e-3 for Example 1 at 200 ms" and 2.6e-4 for Example 4 at 200 ms, at
#: their printed precision (measured 1.82e-3 and 2.62e-4; Example 4 at 100 ms: 5.92e-3 before
#: the slope term of a settling phase, 1.17e-5 with it)
KP_COARSE_EX1, KP_COARSE_EX4 = 1.85e-3, 2.65e-4
KP_EXAMPLES = {
    "ex1": (Plant.fopdt(12.8, 16.8, 1.0), 0.1),
    "ex3": (Plant.fopdt(1.0, 10.0, 2.0), 0.05),
    "ex4": (Plant.sopdt(1.0, 10.0, 1.0, 2.0), 0.05),
}


def _kp_of(key: str, scan: float) -> float:
    plant, delta_i = KP_EXAMPLES[key]
    pu = 2 * math.pi / plant.ultimate()[1]
    sim = simulate(plant, Relay(1.0, delta_i), duration=20 * pu, scan_time=scan, pre_time=10)
    rec = recording_of(sim)
    return paper_estimates(rec, find_relay_tests(rec)[0])["Kp"].value


@pytest.mark.parametrize("scan", [0.005, 0.01])
@pytest.mark.parametrize("key", list(KP_EXAMPLES))
def test_area_ratio_kp_is_exact_at_fine_scans(key, scan):
    """README: noise-free at 5-10 ms scans, Kp within 4e-6 of the true gain in Examples 1, 3
    and 4 (Example 1 at 10 ms: ~0.03 u*s of net area per period against 0.02 per scan shift,
    the case the alignment of the windows on equal y is for)."""
    assert rel_err(_kp_of(key, scan), KP_EXAMPLES[key][0].gain) < KP_FINE_SCAN


@pytest.mark.parametrize(
    ("key", "scan", "bound"), [("ex1", 0.2, KP_COARSE_EX1), ("ex4", 0.2, KP_COARSE_EX4)]
)
def test_area_ratio_kp_at_coarse_scans_within_the_readme_bounds(key, scan, bound):
    """README: up to 1.8e-3 (Example 1, 200 ms) and 2.6e-4 (Example 4, 200 ms); the bounds
    are deterministic (noise-free), 5 % over the README's rounded figure for float noise."""
    assert rel_err(_kp_of(key, scan), KP_EXAMPLES[key][0].gain) < bound


def test_negative_gain_plant_gives_negative_kp():
    sim = simulate(
        Plant.fopdt(-2.0, 10.0, 2.0),
        Relay(1.0, 0.05),
        duration=150,
        pre_time=10,
        action=-1,
        scan_time=0.01,
    )
    rec = recording_of(sim)
    est = paper_estimates(rec, find_relay_tests(rec)[0])
    # docs/method.md: Kp within 4e-6 at 5-10 ms (Example 3, here with gain -2: 2.0e-7
    # measured); margin: float noise
    assert rel_err(est["Kp"].value, -2.0) < 4e-6
    assert rel_err(est["Kp_df"].value, -2.0) < 0.5  # Eq. 18 keeps the sign


def test_units_follow_the_signals():
    sim = simulate(Plant.fopdt(1.0, 10.0, 2.0), Relay(1.0, 0.05), duration=100, pre_time=10)
    rec = Recording(
        {"u": Signal(sim.t, sim.u, "OP", "%", "step"), "y": Signal(sim.t, sim.y, "PV", "degC")},
        SourceInfo("s", "simulation"),
    )
    est = paper_estimates(rec, find_relay_tests(rec)[0])
    assert est["Kp"].unit == "degC/%" and est["Ku"].unit == "%/degC"
    assert est["wu"].unit == "rad/s" and est["Pu"].unit == "s"


@pytest.mark.parametrize(
    "plant",
    [Plant.fopdt(1.0, 10.0, 2.0), Plant.sopdt(1.0, 10.0, 1.0, 2.0), Plant.fopdt(1.0, 5.0, 0.37)],
)
def test_observed_dead_time_from_the_first_response(plant):
    sim = simulate(plant, Relay(1.0, 0.05), duration=100, scan_time=0.01, pre_time=10)
    rec = recording_of(sim)
    d = observed_dead_time(rec, find_relay_tests(rec)[0])
    assert d.method == "first-response"
    # no numeric claim (docs/method.md describes the method): one 10 ms scan + 10 % as a
    # sanity bound (at most 3.9e-4 s measured, the SOPDT)
    assert d.value == pytest.approx(plant.delay, abs=0.011)


def test_observed_dead_time_without_a_steady_start_is_an_upper_bound():
    plant = Plant.sopdt(1.0, 10.0, 1.0, 2.0)
    sim = simulate(plant, Relay(1.0, 0.05), duration=100, scan_time=0.01)
    rec = recording_of(sim, with_sp=True)
    d = observed_dead_time(rec, find_relay_tests(rec)[0])
    assert d.method == "switch-to-extremum"
    # docs/method.md: an upper bound; the 1.5 s above it is a sanity bound (no claim)
    assert plant.delay < d.value < plant.delay + 1.5


def test_ku_is_eq1_of_the_mean_half_peak_to_peak_and_wu_is_two_pi_over_pu():
    sim = simulate(Plant.fopdt(1.0, 10.0, 2.0), Relay(2.0), duration=100, pre_time=10)
    rec = recording_of(sim)
    test = find_relay_tests(rec)[0]
    est = paper_estimates(rec, test)
    a = np.mean([np.ptp(sim.y[(sim.t >= p.start) & (sim.t <= p.end)]) / 2 for p in test.periods])
    assert est["a"].value == pytest.approx(a)
    assert est["Ku"].value == pytest.approx(4 * 2.0 / (math.pi * a))
    assert est["wu"].value == pytest.approx(2 * math.pi / est["Pu"].value)
    assert est["Pu"].value == pytest.approx(np.mean([p.length for p in test.periods]))


def _synthetic_windows(rng, n, gap_after=None, v_b=1e-4, rate=2e-6, sigma_y=2e-4):
    """Per-window integrals of a linear plant (gain 2): int_y = K int_u + B_i - B_(i-1) + noise,
    the end terms B independent, a common error of the reference y0."""
    K, L = 2.0, np.full(n, 10.0)
    iu = rng.normal(-0.4, 0.01, n)
    ends = rng.normal(0.0, math.sqrt(v_b), n + 1)
    dB = np.diff(ends)
    if gap_after is not None:  # a dropped period: the next stretch has ends of its own
        dB[gap_after] = ends[gap_after + 1] - rng.normal(0.0, math.sqrt(v_b))
    noise = rng.normal(0.0, np.sqrt(rate * L))
    y0_err = rng.normal(0.0, sigma_y)
    iy = K * iu + dB + noise - y0_err * L
    return iy, iu, L, KpReference(0.0, 0.0, 0.0, sigma_y, "baseline", rate)


@pytest.mark.parametrize("n", [5, 10, 20])
def test_kp_interval_covers_95_percent_of_synthetic_tests(n):
    rng = np.random.default_rng(n)
    hits = 0
    for _ in range(4000):
        iy, iu, L, ref = _synthetic_windows(rng, n)
        _, se, (lo, hi) = kp_interval(iy, iu, L, ref)
        hits += lo <= 2.0 <= hi
    assert 0.94 <= hits / 4000 <= 0.965


def test_kp_interval_counts_the_ends_of_each_contiguous_stretch():
    rng = np.random.default_rng(7)
    hit = {1: 0, 2: 0}
    for _ in range(4000):
        iy, iu, L, ref = _synthetic_windows(rng, 12, gap_after=5, rate=0.0, sigma_y=0.0)
        for runs in hit:
            _, _, (lo, hi) = kp_interval(iy, iu, L, ref, runs=runs)
            hit[runs] += lo <= 2.0 <= hi
    assert 0.94 <= hit[2] / 4000 <= 0.965  # two stretches, four ends
    assert hit[1] / 4000 < 0.9  # counting two ends only is overconfident


def test_convergence_rows_are_the_estimates_of_each_prefix():
    """Row n of ``convergence`` (running sums, linear in the periods) is what
    ``paper_estimates`` gives on the first n periods alone, interval for interval -- with noise,
    and with one window missing in the middle (two stretches: its end terms count twice)."""
    from dataclasses import fields, replace

    from relayid.estimate import baseline_reference, convergence, period_values

    sim = simulate(
        Plant.fopdt(1.0, 10.0, 2.0),
        Relay(1.0, 0.05, hysteresis=0.015),
        duration=120,
        scan_time=0.02,
        pre_time=20,
        noise_std=0.005,
        seed=4,
    )
    rec = recording_of(sim)
    test = find_relay_tests(rec)[0]
    ref = baseline_reference(rec, test)
    pv = period_values(rec, test)
    assert pv.length.size >= 10
    hole = pv.win_len.copy()
    hole[4] = np.nan  # (a window lost: the windows form two stretches from here on)
    for p in (pv, replace(pv, win_len=hole)):
        rows = convergence(p, test, ref)
        for n, row in enumerate(rows, start=1):
            prefix = replace(p, **{f.name: getattr(p, f.name)[:n] for f in fields(p)})
            e = paper_estimates(rec, test, prefix, ref)
            for key in ("Kp", "Ku", "Ku_fundamental", "wu"):
                assert row[key] == pytest.approx(e[key].value, rel=1e-12, nan_ok=True), (n, key)
                want = e[key].ci95
                got = row[f"{key}_ci95"]
                assert (got is None) == (want is None), (n, key)
                if want is not None:
                    assert got == pytest.approx(list(want), rel=1e-9), (n, key)


# ------------------------------------------------------------- the integrals and references
# (mutation testing, issue 33: these pin the edge cases at the exact values)


def test_an_empty_or_reversed_window_integrates_to_zero():
    t = np.array([0.0, 1.0, 2.0])
    v = np.array([5.0, 5.0, 5.0])
    for integ in (integrate_linear, integrate_step):
        assert integ(t, v, 1.5, 1.5) == 0.0
        assert integ(t, v, 1.7, 0.2) == 0.0


def test_step_integral_just_after_a_change_holds_the_new_value():
    # a window opening between the samples of a change: the value held is the new one only
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    v = np.array([7.0, -3.0, 2.0, 2.0, 2.0])
    assert integrate_step(t, v, 2.25, 3.5) == 2.0 * 1.25
    assert integrate_step(t, v, 1.5, 2.5) == -3.0 * 0.5 + 2.0 * 0.5
    # at a sample instant the sample's own value holds from there
    assert integrate_step(t, v, 1.0, 2.0) == -3.0
    assert integrate_step(t, v, -1.0, 0.5) == 7.0 * 1.5  # the first value before the first sample


def test_linear_integral_at_sample_instants_is_the_trapezoid():
    t = np.array([0.0, 1.0, 2.0, 4.0])
    v = np.array([0.0, 2.0, -2.0, 6.0])
    assert integrate_linear(t, v, 1.0, 2.0) == 0.0
    assert integrate_linear(t, v, 0.0, 4.0) == pytest.approx(1.0 + 0.0 + 4.0, abs=1e-15)
    # int_0.5^3 of the piecewise line: 0.75 + 0 + (-2 + 2)/2 * 1 = 0.75
    assert integrate_linear(t, v, 0.5, 3.0) == pytest.approx(0.75, abs=1e-15)


def _two_step_pv():
    from relayid.estimate import period_values

    sim = simulate(
        Plant.fopdt(1.0, 10.0, 2.0),
        Relay(1.0, 0.05),
        duration=150,
        scan_time=0.01,
        pre_time=20,
        noise_std=0.01,
        seed=4,
    )
    rec = recording_of(sim)
    test = find_relay_tests(rec)[0]
    return period_values(rec, test), test


@pytest.mark.parametrize("n", [1, 2, 3, None])
def test_phase_reference_is_the_weighted_mean_with_its_standard_error_and_dof(n):
    """The two-step test's reference (the previous phase's means of u and y) against its
    formulas: window-length-weighted means, the period-to-period standard error of the
    means (ddof 1, / sqrt n; 0 for one period), n - 1 degrees of freedom (at least 1)."""
    import dataclasses

    from relayid.estimate import phase_reference

    pv, test = _two_step_pv()
    has = np.flatnonzero(np.isfinite(pv.win_len))
    keep = has if n is None else has[:n]
    arrays = {
        f.name: getattr(pv, f.name)[keep]
        for f in dataclasses.fields(pv)
        if isinstance(getattr(pv, f.name), np.ndarray)
        and getattr(pv, f.name).shape == pv.win_len.shape
    }
    sub = dataclasses.replace(pv, **arrays)
    ref = phase_reference(sub, test, 0.125, rate_dof=7.0)
    L = pv.win_len[keep]
    mu = test.u0 + pv.int_u[keep] / L
    my = test.y0 + pv.int_y[keep] / L
    k = keep.size
    assert ref.u == pytest.approx(np.dot(mu, L) / L.sum(), rel=1e-14)
    assert ref.y == pytest.approx(np.dot(my, L) / L.sum(), rel=1e-14)
    se_u = np.std(mu, ddof=1) / math.sqrt(k) if k > 1 else 0.0
    se_y = np.std(my, ddof=1) / math.sqrt(k) if k > 1 else 0.0
    assert ref.sigma_u == pytest.approx(se_u, rel=1e-12, abs=0.0)
    assert ref.sigma_y == pytest.approx(se_y, rel=1e-12, abs=0.0)
    if k > 1:
        assert ref.sigma_y > 0
    assert ref.dof == max(k - 1.0, 1.0)
    assert (ref.source, ref.noise_rate, ref.rate_dof) == ("previous-phase", 0.125, 7.0)


def _kp_formula(iy, iu, L, ref, runs):
    """kp_interval's decomposition written out (its docstring): Kp, se, Welch dof."""
    from scipy.stats import t as student

    n = iy.size
    kp = iy.sum() / iu.sum()
    r = iy - kp * iu
    runs = max(1, min(runs, n))
    v_b = max(0.0, (np.sum(r**2) - (n - 1) * ref.noise_rate * L.mean()) / (2 * (n - runs / n)))
    noise = ref.noise_rate * L.sum()
    ends = 2 * runs * v_b
    refv = L.sum() ** 2 * (ref.sigma_y**2 + kp**2 * ref.sigma_u**2)
    se = math.sqrt(noise + ends + refv) / abs(iu.sum())
    if ref.source == "baseline":
        comps = [(noise + refv, ref.dof), (ends, n - 1.0)]
    else:
        comps = [(noise, ref.rate_dof), (refv, ref.dof), (ends, n - 1.0)]
    den = sum(v * v / d for v, d in comps if v > 0 and math.isfinite(d))
    tot = sum(v for v, _ in comps)
    dof = 1e6 if den <= 0 else max(min(tot * tot / den, 1e6), 1.0)
    return kp, se, dof, float(student.ppf(0.975, dof))


@pytest.mark.parametrize("source", ["baseline", "previous-phase"])
@pytest.mark.parametrize("runs", [1, 2, 9])
def test_kp_interval_is_its_documented_decomposition(source, runs):
    """The noise, end-term and reference parts, the Welch-Satterthwaite dof and Student's t,
    against the formulas of kp_interval's docstring written out here."""
    rng = np.random.default_rng(11)
    n = 6
    L = 10.0 + rng.random(n)
    iu = 3.0 * L + rng.normal(0, 0.1, n)
    iy = 1.7 * iu + rng.normal(0, 0.05, n)
    ref = KpReference(0.2, 0.3, 0.004, 0.003, source, 2e-5, 9.0, 4.0)
    kp, se, ci = kp_interval(iy, iu, L, ref, runs=runs)
    k0, se0, dof0, t0 = _kp_formula(iy, iu, L, ref, runs)
    assert kp == pytest.approx(k0, rel=1e-14)
    assert se == pytest.approx(se0, rel=1e-12)
    assert ci == pytest.approx((k0 - t0 * se0, k0 + t0 * se0), rel=1e-12)
    assert 1.0 <= dof0 < 1e6
    from relayid.estimate import kp_error_parts

    _k, parts = kp_error_parts(iy, iu, L, ref, runs)
    assert parts.dof(kp) == pytest.approx(dof0, rel=1e-12)
    assert (parts.n, parts.runs, parts.sum_u) == (n, min(runs, n), pytest.approx(iu.sum()))


def test_kp_interval_edge_cases():
    ref = KpReference(0.0, 0.0, 0.0, 0.0, "baseline", 0.0, math.inf, math.inf)
    one = np.array([2.0])
    assert kp_interval(one * 3, one, one, ref) == (3.0, None, None)  # one period: no interval
    kp, se, ci = kp_interval(np.array([]), np.array([]), np.array([]), ref)
    assert math.isnan(kp) and se is None and ci is None
    kp, se, ci = kp_interval(np.array([1.0, 1.0]), np.array([1.0, -1.0]), np.ones(2), ref)
    assert math.isnan(kp) and se is None  # no net input area: no Kp
    # exact data, exact reference: a zero-width interval on Kp (the dof is capped at 1e6)
    L = np.array([1.0, 2.0, 3.0])
    kp, se, ci = kp_interval(2.5 * L, L, L, ref)
    assert (kp, se) == (2.5, 0.0) and ci == (2.5, 2.5)
    # an infinite noise rate (no baseline to measure it) counts as none
    inf = KpReference(0.0, 0.0, 0.0, 0.0, "baseline", math.inf, math.inf, math.inf)
    assert kp_interval(2.5 * L, L, L, inf)[1] == 0.0


def test_window_runs_counts_the_contiguous_stretches():
    import dataclasses

    from relayid.estimate import window_runs

    pv, _test = _two_step_pv()
    has = np.isfinite(pv.win_len)
    n = int(has.sum())
    assert n >= 5
    assert window_runs(pv, has) == 1  # each window starts where the one before ends
    mask = has.copy()
    mask[np.flatnonzero(has)[2]] = False  # one period left out: two stretches
    assert window_runs(pv, mask) == 2
    one = np.zeros_like(has)
    one[np.flatnonzero(has)[0]] = True
    assert window_runs(pv, one) == 1 and window_runs(pv, np.zeros_like(has)) == 0
    # a gap of 1e-5 of a window is a new stretch; 1e-7 is rounding
    for gap, want in ((1e-5, 2), (1e-7, 1)):
        mid = pv.win_mid.copy()
        i = np.flatnonzero(has)[3]
        mid[i:] += gap * np.median(pv.win_len[has])
        assert window_runs(dataclasses.replace(pv, win_mid=mid), has) == want


def test_mean_and_positive_intervals_are_student_t_and_log_space():
    from scipy.stats import t as student

    from relayid.estimate import _mean_interval, _positive_interval, log_interval

    x = np.array([2.0, 2.5, 1.5, 2.2, 1.9])
    m, se, ci = _mean_interval(x)
    se0 = np.std(x, ddof=1) / math.sqrt(5)
    q = student.ppf(0.975, 4)
    assert (m, se) == (pytest.approx(2.02, rel=1e-15), pytest.approx(se0, rel=1e-14))
    assert ci == pytest.approx((2.02 - q * se0, 2.02 + q * se0), rel=1e-12)
    m, se, ci = _positive_interval(x)
    assert ci == pytest.approx((2.02 * math.exp(-q * se0 / 2.02), 2.02 * math.exp(q * se0 / 2.02)))
    assert _mean_interval(np.array([3.0])) == (3.0, None, None)
    assert _positive_interval(np.array([3.0])) == (3.0, None, None)
    m, se, ci = _mean_interval(np.array([]))
    assert math.isnan(m) and se is None and ci is None
    assert log_interval(2.0, 0.1, 1.96) == pytest.approx(
        (2.0 * math.exp(-0.098), 2.0 * math.exp(0.098)), rel=1e-15
    )
    assert log_interval(2.0, 0.0, 1.96) == (2.0, 2.0)
    assert log_interval(0.0, 0.1, 1.96) is None and log_interval(-1.0, 0.1, 1.96) is None
    assert log_interval(2.0, math.inf, 1.96) is None and log_interval(2.0, -0.1, 1.96) is None
    lo, hi = log_interval(1.0, 1e3, 1.0)  # capped: stays a positive float
    assert lo == pytest.approx(math.exp(-300.0), rel=1e-15) and hi == math.exp(300.0)


def test_kp_df_is_eq_18_with_the_output_bias():
    import dataclasses

    from relayid.estimate import _kp_df

    _pv, test = _two_step_pv()
    t = dataclasses.replace(test, h=1.5, delta_i=0.2, delta_o=0.1, action=1)
    a, da = 0.8, 0.05
    want = -da / (0.1 - (2 * 1.5 / math.pi) * math.asin((0.2 - da) / a))
    assert _kp_df(t, a, da) == pytest.approx(want, rel=1e-15)
    assert _kp_df(dataclasses.replace(t, action=-1), a, da) == pytest.approx(-want, rel=1e-15)
    assert math.isnan(_kp_df(t, 0.1, da))  # |arg| > 1: the arcsine is undefined
    assert math.isnan(_kp_df(t, 0.0, da)) and math.isnan(_kp_df(t, -1.0, da))
    from relayid.records import NO_BASELINE

    assert math.isnan(_kp_df(dataclasses.replace(t, baseline_source=NO_BASELINE), a, da))
    # the arcsine's argument exactly 1 is defined; a mean input of exactly 0 is not
    te = dataclasses.replace(t, delta_i=0.75)  # (0.75 - 0.25) / 0.5 = 1 exactly
    edge = -0.25 / (0.1 - (2 * 1.5 / math.pi) * math.asin(1.0))
    assert _kp_df(te, 0.5, 0.25) == pytest.approx(edge, rel=1e-15)
    assert math.isnan(_kp_df(dataclasses.replace(t, delta_o=0.0, delta_i=da), a, da))


def test_inverse_maps_the_estimate_of_x_to_c_over_x():
    from relayid.estimate import _inverse

    v, se, ci = _inverse(4.0, 2.0, 0.1, (1.8, 2.2))
    assert (v, se) == (2.0, pytest.approx(0.1, rel=1e-15)) and ci == (4.0 / 2.2, 4.0 / 1.8)
    assert _inverse(4.0, 2.0, None, None)[1:] == (None, None)
    v, se, ci = _inverse(4.0, 0.0, 0.1, (-0.1, 0.1))
    assert math.isnan(v) and se is None and ci is None
    assert _inverse(4.0, 2.0, 0.1, (0.0, 4.0))[2] is None  # an interval reaching 0
