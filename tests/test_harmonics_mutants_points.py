"""``relayid.harmonics.harmonics``: its points against the true plant and its selection of
harmonics at each of its bounds, exactly (see tests/test_harmonics_mutants.py)."""

from __future__ import annotations

import math
from dataclasses import replace
from functools import cache

import numpy as np
import pytest
from helpers import recording_of

from relayid.harmonics import HarmonicOptions, _f12, harmonics
from relayid.io import archive
from relayid.plant import Plant
from relayid.records import Recording, Signal, SourceInfo
from relayid.segment import find_relay_tests
from relayid.simulate import Relay, simulate

PLANT = Plant.fopdt(1.0, 10.0, 2.0)
#: ``_f12`` against its 30-term series below the switch to the series (docs/benchmarks.md)
SERIES_TOL = 1e-13


@cache
def _coarse():
    """A biased relay test on e^-2s/(10s+1) logged at 0.2 s: 37 samples of y a cycle of the
    fundamental, 5.5 at k = 7 (skipped below 6), the interpolation bound from k = 2 on."""
    sim = simulate(PLANT, Relay(1.0, 0.05), duration=150, scan_time=0.2, pre_time=20)
    rec = recording_of(sim)
    return rec, find_relay_tests(rec)[0]


def _spc(H, k):
    return 2 * math.pi / (k * H.w0 * H.ts_y)


def test_coarse_points_carry_their_interpolation_bound_and_hold_the_truth():
    rec, test = _coarse()
    H = harmonics(rec, test)
    assert H.n_periods == len(test.periods) >= 10
    P = np.array([p.end - p.start for p in test.periods])
    assert H.w0 == pytest.approx(float(np.mean(2 * math.pi / P)), rel=1e-15)
    assert H.ts_y == pytest.approx(0.2, rel=1e-9)
    assert H.used == [1, 2, 3, 4, 5, 6]
    assert [k for k, _ in H.skipped] == [7, 8, 9]
    for k, why in H.skipped:
        assert why == f"{_spc(H, k):.3g} samples of y per cycle"
    for p in H.points:
        assert p.w == pytest.approx(p.k * H.w0, rel=1e-15)
        assert p.G == pytest.approx(p.Y / p.U, rel=1e-14)
        spc = _spc(H, p.k)
        want = (2 * math.pi / spc) ** 2 / 12 if spc < 20 else 0.0
        assert p.interp_error == pytest.approx(want, rel=1e-12)
        # the truth within the point's own uncertainty (measured 0.12 % .. 2.3 % off)
        g = complex(PLANT.freqresp(p.w))
        assert abs(p.G - g) < 1.0 * math.hypot(p.stderr, p.interp_error * abs(g)), p.k
    assert H.points[0].interp_error == 0.0 and H.points[1].interp_error > 0.0


def test_each_bound_keeps_the_harmonic_that_sits_on_it():
    """The skip rules at their bounds, to the float: a harmonic whose input ratio, samples of
    y a cycle or relative uncertainty equals the option is kept; the next float beyond skips
    it, with its reason."""
    rec, test = _coarse()
    H = harmonics(rec, test)
    p3 = H.points[2]
    ratio = abs(p3.U) / abs(H.points[0].U)
    kept = harmonics(rec, test, HarmonicOptions(min_input_ratio=ratio))
    assert 3 in kept.used
    over = harmonics(rec, test, HarmonicOptions(min_input_ratio=float(np.nextafter(ratio, 1))))
    assert 3 not in over.used
    assert dict(over.skipped)[3] == f"input amplitude {ratio:.3g} of the fundamental's"
    # samples of y a cycle at k = 6: the coarse floor
    spc6 = _spc(H, 6)
    assert 6 in harmonics(rec, test, HarmonicOptions(coarse_samples_per_cycle=spc6)).used
    up = harmonics(rec, test, HarmonicOptions(coarse_samples_per_cycle=np.nextafter(spc6, 99)))
    assert 6 not in up.used and dict(up.skipped)[6] == f"{spc6:.3g} samples of y per cycle"
    # the interpolation bound starts below min_samples_per_cycle
    spc2 = _spc(H, 2)
    at = harmonics(rec, test, HarmonicOptions(min_samples_per_cycle=spc2))
    assert at.points[1].k == 2 and at.points[1].interp_error == 0.0
    above = harmonics(rec, test, HarmonicOptions(min_samples_per_cycle=np.nextafter(spc2, 99)))
    assert above.points[1].interp_error == pytest.approx((2 * math.pi / spc2) ** 2 / 12)
    # the relative uncertainty: the standard error and the bound in quadrature
    p = H.points[4]
    rel = math.hypot(p.stderr / abs(p.G), p.interp_error)
    assert 5 in harmonics(rec, test, HarmonicOptions(max_rel_stderr=rel)).used
    tight = harmonics(rec, test, HarmonicOptions(max_rel_stderr=float(np.nextafter(rel, 0))))
    assert 5 not in tight.used
    assert dict(tight.skipped)[5] == (f"relative standard error and interpolation bound {rel:.3g}")
    # a point without a bound: its reason names the standard error alone
    p1 = H.points[0]
    rel1 = p1.stderr / abs(p1.G)
    none = harmonics(rec, test, HarmonicOptions(max_rel_stderr=rel1 / 2))
    assert dict(none.skipped)[1] == f"relative standard error {rel1:.3g}"


def test_the_highest_harmonic_is_max_harmonic():
    rec, test = _coarse()
    H = harmonics(rec, test, HarmonicOptions(max_harmonic=2))
    assert H.used == [1, 2] and H.skipped == ()
    H = harmonics(rec, test, HarmonicOptions(max_harmonic=8))
    assert [k for k, _ in H.skipped] == [7, 8]


def test_one_period_has_no_standard_error_and_is_judged_by_its_bound():
    rec, test = _coarse()
    one = replace(test, periods=test.periods[3:4])
    H = harmonics(rec, one)
    assert H.n_periods == 1 and H.used == [1, 2, 3, 4, 5, 6]
    assert all(math.isnan(p.stderr) for p in H.points)
    # relative uncertainty = the bound alone: k = 6's (0.08) skipped at a 0.05 limit
    tight = harmonics(rec, one, HarmonicOptions(max_rel_stderr=0.05))
    assert tight.used == [1, 2, 3, 4]
    assert dict(tight.skipped)[5].startswith("relative standard error and interpolation bound")
    # the truth within 2.5 % (the period's own coefficients, measured 0.1 .. 2.3 % off)
    for p in H.points:
        g = complex(PLANT.freqresp(p.w))
        assert abs(p.G - g) < 0.025 * abs(g), p.k


def test_no_period_or_no_oscillating_u_is_an_error():
    rec, test = _coarse()
    with pytest.raises(ValueError, match="no settled period"):
        harmonics(rec, replace(test, periods=()))
    flat = Signal(rec.u.t, np.full(rec.u.t.size, test.u0), "u", kind="step")
    rec2 = Recording({"u": flat, "y": rec.y}, rec.source)
    with pytest.raises(ValueError, match="U_1 = 0"):
        harmonics(rec2, test)


@cache
def _fine():
    return simulate(PLANT, Relay(1.0, 0.05), duration=150, scan_time=0.01, pre_time=20)


@cache
def _compressed(dense_outside: bool):
    """The test at a 10 ms scan, u on change and y swinging-door compressed (0.0005: 0.4 % of
    the amplitude); ``dense_outside``: y kept at every scan outside the periods (its median
    interval 10 ms, the periods' mean interval 0.7 s)."""
    sim = _fine()
    u = Signal(*archive.on_change(sim.t, sim.u), "u", kind="step")
    ty, vy = archive.swinging_door(sim.t, sim.y, 0.0005)
    rec = Recording({"u": u, "y": Signal(ty, vy, "y")}, SourceInfo("x", "simulation"))
    test = find_relay_tests(rec)[0]
    if dense_outside:
        a, b = test.periods[0].start, test.periods[-1].end
        out = (sim.t < a - 1) | (sim.t > b + 1)
        keep = np.unique(np.r_[ty[(ty >= a - 1) & (ty <= b + 1)], sim.t[out]])
        vy = np.interp(keep, sim.t, sim.y)
        rec = Recording({"u": u, "y": Signal(keep, vy, "y")}, SourceInfo("x", "simulation"))
    return rec, test


@pytest.mark.parametrize("dense_outside", [False, True], ids=["compressed", "dense-outside"])
def test_a_compressed_y_carries_its_bound_at_any_density(dense_outside):
    """A compressed y: every harmonic at 2 to 10 samples a cycle is used (no floor: the
    archive's straight lines follow y to its deviation), each with the bound its archived
    points give (``compression_bounds``: 1.25 % at k = 1 up to 19 % at k = 8, where the fixed
    2 % of before was exceeded by the errors of k = 4, 6, 7, 8: 2.2-4.5 %), the same whether
    y is dense outside the periods or not; ``ts_y`` is the mean interval over the periods
    where that exceeds the median one; every point within its bound of the truth (the
    fundamental 0.4 % off)."""
    rec, test = _compressed(dense_outside)
    assert test.sampling.signals["y"].kind != "regular"
    H = harmonics(rec, test)
    y = rec.y_logged
    seg = y.window(test.periods[0].start, test.periods[-1].end)
    mean_dt = float(seg.t[-1] - seg.t[0]) / (seg.t.size - 1)
    assert H.ts_y == max(float(np.median(np.diff(y.t))), mean_dt)
    if dense_outside:
        assert float(np.median(np.diff(y.t))) < 0.02 < 0.5 < mean_dt
    assert _spc(H, 1) < 12 and _spc(H, 8) < 2
    assert H.used[:8] == list(range(1, 9))
    b = [p.interp_error for p in H.points]
    assert 0.008 < b[0] < 0.02 and b[7] > 0.1 and b[0] == min(b)
    assert b == [p.interp_error for p in harmonics(*_compressed(not dense_outside)).points]
    for p in H.points:
        g = complex(PLANT.freqresp(p.w))
        assert abs(p.G - g) < math.hypot(p.interp_error, 1.96 * p.stderr / abs(g)) * abs(g)
    g = complex(PLANT.freqresp(H.w0))
    assert abs(H.points[0].G - g) < 0.005 * abs(g)


def _f12_series(x, terms=30):
    """``f1 = int_0^1 e^{-x s} ds``, ``f2 = int_0^1 s e^{-x s} ds`` by their Taylor series."""
    f1 = f2 = 0j
    term = 1 + 0j  # (-x)^n / n!
    for n in range(terms):
        f1 += term / (n + 1)
        f2 += term / (n + 2)
        term *= -x / (n + 1)
    return f1, f2


@pytest.mark.parametrize("r", [1e-7, 3e-4, 9.99e-4, 1.001e-3, 3e-3, 0.05, 0.5])
def test_f12_is_its_series_on_both_branches_scalar_and_array(r):
    """Both kernels against their 30-term series, on the imaginary axis (``x = j w h``) and
    off it, as a complex scalar and in an array; to 1e-13 on the series branch (|x| < 1e-3)
    and to the cancellation of the closed form, 4e-16 / |x|^2, above."""
    xs = [r * 1j, r * (0.6 - 0.8j), -r * 1j]
    tol = SERIES_TOL if r < 1e-3 else max(SERIES_TOL, 4e-16 / r**2)
    arr1, arr2 = _f12(np.array(xs))
    for i, x in enumerate(xs):
        want1, want2 = _f12_series(x)
        g1, g2 = _f12(complex(x))
        assert abs(g1 - want1) < tol * abs(want1) and abs(g2 - want2) < tol * abs(want2)
        assert abs(arr1[i] - want1) < tol * abs(want1)
        assert abs(arr2[i] - want2) < tol * abs(want2)


# --- the survivors of the full run of 2026-12-25 (docs/benchmarks.md, mutation_he) ---


@cache
def _offset():
    """A biased relay test about u0 = 50, y0 = 20, of amplitude 0.3 (U_1 = 0.38 < 1)."""
    sim = simulate(
        PLANT, Relay(0.3, 0.015), duration=150, scan_time=0.05, pre_time=20, u0=50.0, y0=20.0
    )
    rec = recording_of(sim)
    return rec, find_relay_tests(rec)[0]


def test_the_means_over_the_periods_are_u_and_y_about_their_baseline():
    """``U0``, ``Y0``: the means of ``u - u0`` (held) and ``y - y0`` (linear) over the
    periods, from the closed-form integrals; the points of a relay of amplitude 0.3 (its
    fundamental under 1) are the plant's."""
    from test_harmonics_mutants import ref_linear, ref_step

    rec, test = _offset()
    assert abs(test.u0 - 50.0) < 1e-9 and abs(test.y0 - 20.0) < 1e-3
    H = harmonics(rec, test)
    zero = np.zeros(1)
    U0 = np.mean(
        [
            ref_step(rec.u.t, rec.u.values - test.u0, p.start, p.end, zero)[0].real
            / (p.end - p.start)
            for p in test.periods
        ]
    )
    y = rec.y_logged
    Y0 = np.mean(
        [
            ref_linear(y.t, y.values - test.y0, p.start, p.end, zero)[0].real / (p.end - p.start)
            for p in test.periods
        ]
    )
    assert H.U0 == pytest.approx(U0, rel=1e-10, abs=1e-12)
    assert H.Y0 == pytest.approx(Y0, rel=1e-10, abs=1e-12)
    assert 0 < abs(np.mean(H.points[0].U)) < 1
    for p in H.points[:3]:
        g = complex(PLANT.freqresp(p.w))
        assert abs(p.G - g) < 0.01 * abs(g), p.k


def test_a_test_without_sampling_facts_is_taken_as_regular():
    rec, test = _offset()
    H = harmonics(rec, replace(test, sampling=None))
    assert [p.G for p in H.points] == [p.G for p in harmonics(rec, test).points]
    # the regular rule: (2 pi / N)^2 / 12 below min_samples_per_cycle samples a cycle, else 0
    opts = HarmonicOptions()
    for p in H.points:
        spc = 2 * math.pi / (p.w * H.ts_y)
        want = (2 * math.pi / spc) ** 2 / 12 if spc < opts.min_samples_per_cycle else 0.0
        assert p.interp_error == pytest.approx(want, rel=1e-12, abs=0.0), p.k


def _coefficients(n=4):
    """Periods' coefficients: k = 1 and 3 exact, k = 2 scattered (relative error 0.29)."""
    Uk = np.zeros((n, 4), complex)
    Yk = np.zeros((n, 4), complex)
    Uk[:, 1], Uk[:, 2], Uk[:, 3] = 1.0, 0.5, 0.3
    Yk[:, 1], Yk[:, 3] = -0.5, 0.09j
    Yk[:, 2] = 0.2 + 0.1 * np.array([1.0, -1.0, 1.0, -1.0])
    return Uk, Yk


def test_a_harmonic_too_uncertain_skips_itself_alone():
    from relayid.harmonics import _select

    Uk, Yk = _coefficients()
    pts, skipped = _select(Uk, Yk, np.arange(4), 1.0, 0.01, 1.0, 4, HarmonicOptions())
    assert [p.k for p in pts] == [1, 3]
    assert pts[1].G == pytest.approx(0.3j)
    assert [k for k, _ in skipped] == [2]
    assert skipped[0][1].startswith("relative standard error")


def test_a_compressed_y_keeps_a_harmonic_under_one_sample_a_cycle():
    from relayid.harmonics import _select

    Uk, Yk = _coefficients()
    Yk[:, 2] = 0.2
    # w0 = 1, ts_y = 2 pi / 1.6: 1.6 samples a cycle at k = 1, 0.8 at k = 2, 0.53 at k = 3
    args = (Uk, Yk, np.arange(4), 1.0, 2 * math.pi / 1.6, 1.0, 4, HarmonicOptions())
    bounds = np.array([0.0, 0.02, 0.03, 0.04])  # (compression_bounds' relative bound a k)
    pts, _ = _select(*args, bounds)
    assert [p.k for p in pts] == [1, 2, 3]
    assert [p.interp_error for p in pts] == [0.02, 0.03, 0.04]
    assert _select(*args)[0] == []  # a regular y: below the 6 samples a cycle
