"""The harmonics of a compressed or exception-reported ``y`` against the true plant, harmonic by
harmonic: the bound each carries (``interp_error``, from the archived points:
``relayid.harmonics.compression_bounds``) holds the error of the point, is not far wider than
it, grows with the compression, and a harmonic whose bound is too wide is not used.

The fixed bound of 2 % these replace held the fundamental (0.6-2.5 % off on swinging-door logs
of 0.5-2 % of the amplitude) but not harmonics 2-9, which erred 1.1-230 %."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

from relayid.harmonics import COMPRESSION_SAFETY, HarmonicOptions, harmonics
from relayid.io import archive
from relayid.plant import Plant
from relayid.records import Recording, Signal, SourceInfo
from relayid.segment import find_relay_tests
from relayid.simulate import Relay, simulate

PLANTS = {
    "fopdt-lag": Plant.fopdt(2.5, 40.0, 8.0),
    "fopdt-delay": Plant.fopdt(1.0, 5.0, 10.0),
    "sopdt": Plant.sopdt(2.0, 30.0, 5.0, 4.0),
    "sopdt-fast": Plant.sopdt(0.8, 12.0, 3.0, 1.5),
}
#: (storage, deviation in units of the amplitude a)
STORAGES = [("swinging-door", 0.005), ("swinging-door", 0.01), ("swinging-door", 0.02)]
STORAGES += [("deadband", 0.01)]

#: the median error / bound over the harmonics used is at least this (measured 0.33 on
#: 283 harmonics of five plants x five storages x 3 seeds; 0.38 on these cases): the bound is
#: a bound, not a multiple of it
MIN_MEDIAN_RATIO = 0.2


@cache
def _case(plant: str, storage: str, dev: float, seed: int = 0):
    """A biased relay test (h = 1, delta_i 0.1-0.4 a by seed, 250-400 scans a period, 20
    periods), u on change, y stored by ``storage`` with ``dev`` of a; its harmonics."""
    pl = PLANTS[plant]
    Ku, wu = pl.ultimate()
    pu = 2 * math.pi / wu
    a = 4 / (math.pi * Ku)
    rng = np.random.default_rng(seed)
    bias, scans = rng.uniform(0.1, 0.4) * a, rng.uniform(250, 400)
    sim = simulate(
        pl, Relay(1.0, bias), duration=20 * pu, scan_time=pu / scans, pre_time=5 * pu, y0=20.0
    )
    u = Signal(*archive.on_change(sim.t, sim.u), "u", kind="step")
    store = archive.swinging_door if storage == "swinging-door" else archive.exception_report
    y = Signal(*store(sim.t, sim.y, dev * a), "y")
    rec = Recording({"u": u, "y": y}, SourceInfo("x", "simulation"))
    test = max(find_relay_tests(rec), key=lambda t: len(t.periods))
    return pl, rec, test, harmonics(rec, test)


def _errors(plant, H):
    """(k, |G - G_true| / |G_true|, the point's half-width: 1.96 stderr and the bound)."""
    out = []
    for p in H.points:
        g = complex(plant.freqresp(p.w))
        half = math.hypot(1.96 * p.stderr / abs(p.G), p.interp_error)
        out.append((p.k, abs(p.G - g) / abs(g), half))
    return out


@pytest.mark.parametrize("plant", list(PLANTS))
@pytest.mark.parametrize(("storage", "dev"), STORAGES, ids=[f"{s}-{d}" for s, d in STORAGES])
def test_no_harmonic_used_is_far_from_the_true_plant(plant, storage, dev):
    """Every harmonic used within twice its half-width of the plant (the pooled coverage of
    the half-width itself is the next test's)."""
    pl, _rec, test, H = _case(plant, storage, dev)
    if test.sampling.signals["y"].kind == "regular":
        # (a deadband finer than y moves in a scan keeps every sample: a regular log)
        assert all(p.interp_error == 0.0 for p in H.points)
        pytest.skip("the archive kept every scan")
    errs = _errors(pl, H)
    assert errs and errs[0][0] == 1 and all(p.interp_error > 0 for p in H.points)
    for k, e, half in errs:
        assert e <= 2 * half, f"k = {k}: {100 * e:.3g} % off, bound {100 * half:.3g} %"


def test_the_bounds_hold_the_plant_and_are_not_far_wider_than_the_errors():
    """Pooled over the cases: at least 95 % of the harmonics used within their half-width of
    the plant (measured 99.6 % of 283 over 3 seeds; here 65 of 67, the worst a 0.18 % error
    at k = 2 against 0.13 %), and the median error at least ``MIN_MEDIAN_RATIO`` of it."""
    ratios = [
        e / half
        for plant in PLANTS
        for storage, dev in STORAGES
        for _k, e, half in _errors(*_case(plant, storage, dev)[::3])
        if half > 0
    ]
    assert len(ratios) > 60
    assert float(np.mean(np.array(ratios) <= 1.0)) >= 0.95
    assert float(np.median(ratios)) >= MIN_MEDIAN_RATIO, np.median(ratios)


@pytest.mark.parametrize("plant", ["fopdt-lag", "sopdt"])
def test_the_fundamental_bound_follows_the_deviation(plant):
    """Twice the deviation, about twice the bound at k = 1 (the error of the straight lines
    scales with the deviation: 1.2 % and 2.4 % off at 1 and 2 %); at each, between 1.3 and 6
    times the fundamental's true error (two-sided)."""
    b = {}
    for dev in (0.01, 0.02):
        pl, _rec, _test, H = _case(plant, "swinging-door", dev)
        (k, e, _half), p1 = _errors(pl, H)[0], H.points[0]
        assert k == 1 and 1.3 * e <= p1.interp_error <= 6 * e, (e, p1.interp_error)
        b[dev] = p1.interp_error
    assert 1.4 <= b[0.02] / b[0.01] <= 2.8


def test_a_harmonic_whose_bound_is_too_wide_is_skipped_with_its_reason():
    """SOPDT, swinging door 2 %: harmonics 5-9 err 45-230 % (the plant's |G| falls as 1/k^2
    and the straight lines' error does not); their bounds exceed 25 % and they are skipped,
    saying so; with the limit raised they are used, each with a bound over 25 % and of the
    order of its error."""
    pl, rec, test, H = _case("sopdt", "swinging-door", 0.02)
    assert 1 in H.used and not {5, 7, 9} & set(H.used)
    why = dict(H.skipped)
    for k in (5, 7, 9):
        assert "interpolation bound" in why[k]
    wide = harmonics(rec, test, HarmonicOptions(max_rel_stderr=10.0))
    got = {p.k: p for p in wide.points}
    for k in (5, 7, 9):
        p = got[k]
        e = abs(p.G - complex(pl.freqresp(p.w))) / abs(complex(pl.freqresp(p.w)))
        assert 0.25 < p.interp_error and 0.1 < e / p.interp_error < 2, (k, e, p.interp_error)


def test_the_bound_grows_with_k_as_the_plant_rolls_off():
    """At least ``COMPRESSION_SAFETY`` times the fundamental's relative error scaled by
    ``|G_1| / |G_k|`` (the same absolute error of G at every harmonic), so every harmonic's
    bound on a lag-dominant FOPDT exceeds the fundamental's."""
    _pl, _rec, _test, H = _case("fopdt-lag", "swinging-door", 0.01)
    p1 = H.points[0]
    own1 = p1.interp_error / COMPRESSION_SAFETY
    for p in H.points[1:]:
        assert p.interp_error >= COMPRESSION_SAFETY * own1 * abs(p1.G) / abs(p.G) * (1 - 1e-12)
        assert p.interp_error > p1.interp_error


def test_noise_on_a_compressed_log_keeps_the_bounds_holding():
    """N/S = 1 %, hysteresis 3 sigma, swinging door 1 %: every harmonic used holds the plant."""
    pl = PLANTS["sopdt"]
    Ku, wu = pl.ultimate()
    pu, a = 2 * math.pi / wu, 4 / (math.pi * Ku)
    sim = simulate(
        pl,
        Relay(1.0, 0.25 * a, hysteresis=0.03 * a),
        duration=20 * pu,
        scan_time=pu / 307.3,
        pre_time=5 * pu,
        noise_std=0.01 * a,
        seed=3,
    )
    u = Signal(*archive.on_change(sim.t, sim.u), "u", kind="step")
    y = Signal(*archive.swinging_door(sim.t, sim.y, 0.01 * a), "y")
    rec = Recording({"u": u, "y": y}, SourceInfo("x", "simulation"))
    test = max(find_relay_tests(rec), key=lambda t: len(t.periods))
    assert test.sampling.signals["y"].kind != "regular"
    H = harmonics(rec, test)
    assert len(H.points) >= 3
    for k, e, half in _errors(pl, H):
        assert e <= half, (k, e, half)


# --- the chord error estimate itself, against curves whose chord error is known exactly ---


def _chord_truth(t, cs, a, b, K, steps=400):
    """The Fourier integrals over ``[a, b]`` of ``-(cs_j / 2) (t - t_j)(t_{j+1} - t)`` on each
    segment ``j``, the parabolas sampled ``steps`` times a segment (``fourier_linear_periods``
    is exact for the lines between those samples)."""
    from relayid._numerics.fourier import fourier_linear_periods

    h = np.diff(t)
    x = np.arange(steps) / steps
    tt = np.r_[(t[:-1, None] + h[:, None] * x).ravel(), t[-1]]
    ee = np.r_[(-0.5 * cs[:, None] * h[:, None] ** 2 * x * (1 - x)).ravel(), 0.0]
    return fourier_linear_periods(tt, ee, a, b, K)


def _chords(n):
    """What ``_CHORD_STEPS`` chords a segment integrate of ``x (1 - x)``, as a share of the
    exact integral 1/6 (the trapezoid rule's error on a parabola: ``1 - 1/n^2``)."""
    return 1.0 - 1.0 / n**2


def test_the_chord_error_of_a_parabola_is_its_interpolation_error_on_any_grid():
    """``y = c t^2 / 2 - 2 t`` on an irregular grid: the divided differences give ``y'' = c``
    at every inner sample, so the estimate is the exact chord error ``y - line`` on every
    segment but the two end ones (no curvature at an end sample)."""
    from relayid.harmonics import _CHORD_STEPS, _chord_error_periods

    rng = np.random.default_rng(4)
    t = np.r_[0.0, np.cumsum(rng.uniform(0.5, 1.5, 59))]
    c = 0.3
    v = 0.5 * c * t**2 - 2.0 * t + 7.0
    # periods of whole segments (the chords' share below is a whole segment's); the last ends
    # on the last sample
    a, b = t[[3, 23, 44]], t[[23, 43, 59]]
    cs = np.full(t.size - 1, c)
    cs[0] = cs[-1] = 0.0
    K = 3
    got = _chord_error_periods(t, v, a, b, K)
    want = _chord_truth(t, cs, a, b, K)
    assert got.shape == (3, K + 1)
    # the mean: the chords' share exactly; each harmonic within that share's 1.6 %
    share = _chords(_CHORD_STEPS) / _chords(400)
    assert got[:, 0].real == pytest.approx(want[:, 0].real * share, rel=1e-9)
    assert np.all(want[:, 0].real < 0)  # a convex y lies below its chords
    assert np.all(np.abs(got - want) <= 0.02 * np.abs(want[:, :1]))
    # four samples: the middle segment alone (h = 1.5) has both ends inner
    t4 = np.array([0.0, 1.0, 2.5, 3.0])
    got4 = _chord_error_periods(t4, 0.5 * c * t4**2, np.array([0.0]), np.array([3.0]), 1)
    assert got4[0, 0].real == pytest.approx(-c / 2 * 1.5**3 / 6 * _chords(_CHORD_STEPS), rel=1e-12)
    # two samples: no curvature anywhere
    z = _chord_error_periods(t4[:2], t4[:2], np.array([0.0, 0.5]), np.array([0.5, 1.0]), 2)
    assert z.shape == (2, 3) and not np.any(z)


def test_a_repeated_timestamp_gives_its_neighbouring_segments_no_curvature():
    from relayid.harmonics import _chord_error_periods

    t = np.arange(20.0)
    t = np.r_[t[:9], t[8], t[9:]]  # sample 8 twice
    c = 0.3
    v = 0.5 * c * t**2
    cs = np.full(t.size - 1, c)
    cs[[0, 7, 8, 9, -1]] = 0.0  # the ends; the segments that touch the repeated sample
    a, b = np.array([0.0]), np.array([19.0])
    got = _chord_error_periods(t, v, a, b, 2)
    want = _chord_truth(t, cs, a, b, 2)
    assert np.all(np.isfinite(got))
    assert got[0, 0].real == pytest.approx(want[0, 0].real * (1 - 1 / 64) / (1 - 1 / 400**2))


@pytest.mark.parametrize("n", [5, 12])
def test_a_kink_between_two_samples_gets_the_chords_mean_error(n):
    """``y`` two straight lines (slopes -0.5 and 1.5) meeting at 0.3 of a segment: the chord
    misses the kink by a triangle of area ``(q - p) f (1 - f) h^2 / 2``; the estimate is the
    parabola of that mean error, on that segment alone."""
    from relayid.harmonics import _CHORD_STEPS, _chord_error_periods

    t = np.arange(float(n))
    j = n // 2 - 1  # the segment [t_j, t_j+1] holds the kink (two or more samples each side)
    tk, p, q, f = t[j] + 0.3, -0.5, 1.5, 0.3
    v = np.where(t < tk, p * (t - tk), q * (t - tk))
    got = _chord_error_periods(t, v, np.array([0.0, 0.0]), np.array([t[-1], t[j]]), 1)
    area = 0.5 * (q - p) * f * (1 - f)
    assert got[0, 0].real == pytest.approx(-area * _chords(_CHORD_STEPS), rel=1e-12)
    # the fundamental of a window 10-11 segments long: the same parabola within 3 %
    cs = np.zeros(n - 1)
    cs[j] = 12 * area
    want = _chord_truth(t, cs, np.array([0.0]), np.array([t[-1]]), 1)
    assert abs(got[0, 1] - want[0, 1]) <= 0.03 * abs(want[0, 1])
    assert got[1, 0] == 0.0  # the straight samples before it: no error


def test_compression_bounds_are_the_safety_times_the_larger_relative_error():
    from relayid.harmonics import _chord_error_periods, compression_bounds

    t = np.r_[0.0, np.cumsum(np.random.default_rng(2).uniform(0.2, 0.8, 80))]
    v = 0.5 * 0.3 * t**2 + np.sin(t)
    a, b = t[[2, 40]], t[[40, 78]]
    # U_2 = 0 (a symmetric relay's); a large U_3: the fundamental's error is the larger there
    Uk = np.array([[0, 1.0, 0.0, 30j], [0, 1.1, 0.0, 25j]])
    Yk = np.array([[0, -0.5 + 0.2j, 0.01, 0.02], [0, -0.45 + 0.2j, 0.01, 0.025]])
    got = compression_bounds(t, v, a, b, Uk, Yk)
    E = np.abs(np.mean(_chord_error_periods(t, v, a, b, 3) * (2 / (b - a))[:, None], axis=0))
    Y, U = np.abs(np.mean(Yk, axis=0)), np.abs(np.mean(Uk, axis=0))
    own1, G1 = E[1] / Y[1], Y[1] / U[1]
    assert got[1] == pytest.approx(COMPRESSION_SAFETY * own1, rel=1e-12)
    assert got[2] == math.inf  # no input at k = 2: no bound from the fundamental's
    near3 = own1 * G1 / (Y[3] / U[3])
    assert near3 > E[3] / Y[3]
    assert got[3] == pytest.approx(COMPRESSION_SAFETY * near3, rel=1e-12)
