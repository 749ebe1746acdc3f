"""Harmonic analysis: exact Fourier integrals and exact points of the frequency response."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from helpers import recording_of

from relayid.harmonics import HarmonicOptions, fourier_linear, fourier_step, harmonics
from relayid.plant import Plant
from relayid.records import Recording, Signal
from relayid.segment import find_relay_tests
from relayid.simulate import Relay, simulate


def test_fourier_step_is_exact_for_a_held_signal_on_irregular_samples():
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0, 10, 40))
    v = rng.normal(size=40)
    a, b = 1.3, 8.7
    w = np.array([0.0, 0.7, 3.1])
    got = fourier_step(t, v, a, b, w)
    # analytic, segment by segment
    edges = np.concatenate(([a], t[(t > a) & (t < b)], [b]))
    vals = [v[np.searchsorted(t, x, side="right") - 1] for x in edges[:-1]]
    for i, wi in enumerate(w):
        ref = sum(
            vk
            * (
                (e1 - e0)
                if wi == 0
                else (np.exp(-1j * wi * (e0 - a)) - np.exp(-1j * wi * (e1 - a))) / (1j * wi)
            )
            for vk, e0, e1 in zip(vals, edges[:-1], edges[1:], strict=True)
        )
        assert abs(got[i] - ref) < 1e-12  # exact (docs/method.md); margin: float noise


def test_fourier_linear_is_exact_for_a_piecewise_linear_signal():
    from scipy.integrate import quad

    rng = np.random.default_rng(4)
    t = np.sort(rng.uniform(0, 5, 25))
    v = rng.normal(size=25)
    a, b, wi = 0.4, 4.6, 2.3
    got = fourier_linear(t, v, a, b, np.array([wi, 0.0]))
    f = lambda x: np.interp(x, t, v)  # noqa: E731
    pts = list(t[(t > a) & (t < b)])
    re = quad(lambda x: f(x) * math.cos(wi * (x - a)), a, b, points=pts, limit=200)[0]
    im = quad(lambda x: -f(x) * math.sin(wi * (x - a)), a, b, points=pts, limit=200)[0]
    # exact (docs/method.md); margin: float noise and quad's own error
    assert abs(got[0] - complex(re, im)) < 1e-9
    assert abs(got[1] - quad(f, a, b, points=pts, limit=200)[0]) < 1e-9
    # tiny w (series branch) agrees with the plain integral: not float noise, the coefficient
    # itself moves by w * int (x - a) f = 1.2e-7 at w = 1e-7 (measured; the real parts agree
    # to 1e-14): 1e-6 is a sanity bound on the series branch
    small = fourier_linear(t, v, a, b, np.array([1e-7]))[0]
    assert abs(small - got[1]) < 1e-6


@pytest.fixture(scope="module")
def biased():
    plant = Plant.sopdt(1.0, 10.0, 1.0, 2.0)
    sim = simulate(plant, Relay(1.0, 0.1), duration=120, scan_time=0.05, pre_time=10)
    rec = recording_of(sim)
    return plant, rec, find_relay_tests(rec)[0]


def test_points_are_the_plants_frequency_response(biased):
    plant, rec, test = biased
    H = harmonics(rec, test)
    assert H.n_periods == len(test.periods)
    assert H.w0 == pytest.approx(np.mean([2 * math.pi / p.length for p in test.periods]))
    assert H.used[:4] == [1, 2, 3, 4]  # a biased relay excites the even harmonics too
    for p in H.points[:4]:
        Gt = complex(plant.freqresp(p.w))
        # no numeric claim for the points: 3 standard errors (the period-to-period scatter of the
        # start-up, noise-free) + 0.5 % as a sanity bound (0.16-1.2 % off measured)
        assert abs(p.G - Gt) <= 0.005 * abs(Gt) + 3 * p.stderr, p.k
        assert p.w == pytest.approx(p.k * H.w0)
    from relayid.report.codec import harmonics_json

    d = harmonics_json(H)
    assert d["used"] == H.used and all({"k", "reason"} <= set(s) for s in d["skipped"])


def test_ideal_relay_has_no_even_harmonics():
    plant = Plant.fopdt(1.0, 10.0, 2.0)
    sim = simulate(plant, Relay(1.0, 0.0), duration=100, scan_time=0.05, pre_time=10)
    rec = recording_of(sim)
    H = harmonics(rec, find_relay_tests(rec)[0])
    assert all(k % 2 == 1 for k in H.used) and H.used[:3] == [1, 3, 5]
    even = [r for k, r in H.skipped if k % 2 == 0]
    assert even and all(r.startswith("input amplitude") for r in even)
    U1 = H.points[0].U
    # the square wave's 4h/pi; docs/method.md: u's coefficients exact per held segment (0
    # measured); margin: float noise
    assert abs(U1) == pytest.approx(4 / math.pi, rel=1e-9)


def test_noisy_points_carry_their_standard_error():
    plant = Plant.fopdt(1.0, 10.0, 2.0)
    a = 4 / (math.pi * plant.ultimate()[0])
    sig = 0.02 * a
    sim = simulate(
        plant,
        Relay(1.0, 0.05, hysteresis=3 * sig),
        duration=200,
        scan_time=0.05,
        pre_time=10,
        noise_std=sig,
        seed=2,
    )
    rec = recording_of(sim)
    H = harmonics(rec, find_relay_tests(rec)[0])
    for p in H.points[:3]:
        Gt = complex(plant.freqresp(p.w))
        assert p.stderr > 0
        # no numeric claim: 4 standard errors + 0.5 % (Monte Carlo, seeds 2-6: |G - Gt| at most
        # 1.06 standard errors): a sanity bound on the standard error's scale
        assert abs(p.G - Gt) <= 4 * p.stderr + 0.005 * abs(Gt), p.k


def test_skips_with_few_samples_per_cycle(biased):
    _, rec, test = biased
    # below the floor (coarse_samples_per_cycle) a harmonic is skipped; between it and
    # min_samples_per_cycle it is kept with the bound of its interpolation error
    H = harmonics(
        rec, test, HarmonicOptions(min_samples_per_cycle=600.0, coarse_samples_per_cycle=60.0)
    )
    assert any("samples of y per cycle" in r for _, r in H.skipped)
    assert max(H.used) * H.w0 * H.ts_y <= 2 * math.pi / 60
    for p in H.points:
        spc = 2 * math.pi / (p.k * H.w0 * H.ts_y)
        assert p.interp_error == pytest.approx((2 * math.pi / spc) ** 2 / 12, rel=1e-12)


def test_errors(biased):
    _, rec, test = biased
    with pytest.raises(ValueError, match="max_harmonic must be >= 1"):
        HarmonicOptions(max_harmonic=0)
    with pytest.raises(ValueError, match=r"min_input_ratio must lie in \(0, 1\)"):
        HarmonicOptions(min_input_ratio=1.5)
    with pytest.raises(ValueError, match="no settled period"):
        harmonics(rec, replace(test, periods=()))
    flat = Recording(
        {"u": Signal(rec.u.t, np.zeros(len(rec.u)), "u", kind="step"), "y": rec.y}, rec.source
    )
    with pytest.raises(ValueError, match="U_1 = 0"):
        harmonics(flat, replace(test, u0=0.0))


@pytest.mark.parametrize("batched", [True, False])
@pytest.mark.parametrize("grid", ["regular", "irregular", "on-change"])
def test_batched_transforms_equal_the_per_window_ones(grid, batched, monkeypatch):
    """``fourier_linear_periods`` / ``fourier_step_periods`` (all windows at once, as
    ``harmonics`` uses them) give each window's ``fourier_linear`` / ``fourier_step`` at its
    harmonics to rounding: windows inside, across and past the data, touching, empty."""
    from relayid._numerics import fourier as hm
    from relayid.harmonics import (
        fourier_linear,
        fourier_linear_periods,
        fourier_step,
        fourier_step_periods,
    )

    # (long windows go one at a time: both paths must agree)
    monkeypatch.setattr(hm, "PER_WINDOW_SAMPLES", 10**9 if batched else 0)
    rng = np.random.default_rng(7)
    if grid == "regular":
        t = np.arange(0.0, 200.0, 0.05)
    elif grid == "irregular":
        t = np.sort(rng.uniform(0.0, 200.0, 3000))
    else:  # a few samples a period (exception-reported)
        t = np.sort(rng.uniform(0.0, 200.0, 150))
    y = np.sin(0.7 * t) + 0.1 * rng.standard_normal(t.size)
    u = np.where(np.sin(0.7 * t + 0.3) > 0, 1.0, -1.0)
    a = np.r_[-3.0, 1.0, 11.3, 20.0, 50.0, 50.0, 120.7, 199.0]
    b = np.r_[1.0, 11.3, 20.0, 35.5, 50.0, 52.0, 130.0, 205.0]
    kmax = 20
    Y = fourier_linear_periods(t, y, a, b, kmax)
    U = fourier_step_periods(t, u, a, b, kmax)
    for i in range(a.size):
        w = 2 * np.pi / (b[i] - a[i]) * np.arange(kmax + 1) if b[i] > a[i] else np.zeros(1)
        want_y = fourier_linear(t, y, a[i], b[i], w)
        want_u = fourier_step(t, u, a[i], b[i], w)
        scale_y = max(float(np.max(np.abs(want_y))), 1e-300)
        scale_u = max(float(np.max(np.abs(want_u))), 1e-300)
        np.testing.assert_allclose(Y[i, : w.size], want_y, rtol=0, atol=1e-13 * scale_y)
        np.testing.assert_allclose(U[i, : w.size], want_u, rtol=0, atol=1e-13 * scale_u)
