"""The ultimate point and its uncertainty (identify.ultimate_point, ultimate_uncertainty)
against analytic values: the crossover interpolated between harmonics, the model's crossover
kept or corrected by the measured harmonic, and the delta-method standard errors with the
harmonic's own error added.  Fast unit tests: the mutation testing of these functions
(scripts/mutation.py ultimate) runs them for every mutant."""

from __future__ import annotations

import cmath
import math

import numpy as np
import pytest
from test_identify import _fopdt_crossover_gradient

from relayid.identify import ultimate_point, ultimate_uncertainty
from relayid.plant import Plant
from relayid.records import ModelFit

# ---------------------------------------------------------- the crossover between harmonics
# (mutation testing, issue 33): where no model is given, the ultimate point is interpolated in
# log w between the harmonics that bracket -180 degrees.  On a response whose phase and log
# magnitude are linear in log w the interpolation is exact: the analytic crossover.


def _loglinear_points(ks, w0=0.1, c=0.8, n=1.3, phase_at=(0.2, -2.9), slope=1.48):
    from relayid.harmonics import FrequencyPoint

    w1, ph1 = phase_at
    a = -ph1 - slope * math.log(w1)  # phase(w) = -(a + slope ln w)

    def G(w):
        return c * w**-n * cmath.exp(-1j * (a + slope * math.log(w)))

    pts = [FrequencyPoint(k, k * w0, G(k * w0), 0.0, 1 + 0j, G(k * w0)) for k in ks]
    wu = math.exp((math.pi - a) / slope)
    return pts, 1 / (c * wu**-n), wu


def _harm(pts, w0=0.1):
    from relayid.harmonics import Harmonics

    return Harmonics(w0, 5, tuple(pts), (), 0.0, 0.0, 0.01)


def test_the_measured_crossover_is_exact_on_a_log_linear_response():
    pts, Ku, wu = _loglinear_points([1, 2, 3, 4])
    assert pts[1].w < wu < pts[2].w  # bracketed by k = 2 and 3
    ult = ultimate_point(_harm(pts), None)
    assert ult is not None
    assert ult.Ku == pytest.approx(Ku, rel=1e-12) and ult.wu == pytest.approx(wu, rel=1e-12)
    assert ult.method == "interpolated in log w between harmonics 2 and 3"
    assert ult.model_Ku is None and ult.Ku_stderr is None
    # bracketed by the first two: the same formula from i = 0
    pts, Ku, wu = _loglinear_points([1, 2, 3], phase_at=(0.1, -2.9))
    ult = ultimate_point(_harm(pts), None)
    assert ult.method == "interpolated in log w between harmonics 1 and 2"
    assert (ult.Ku, ult.wu) == (pytest.approx(Ku, rel=1e-12), pytest.approx(wu, rel=1e-12))
    # exactly at -180 degrees at a harmonic: that harmonic is the point
    pts, Ku, wu = _loglinear_points([1, 2, 3], phase_at=(0.2, -math.pi))
    ult = ultimate_point(_harm(pts), None)
    assert ult.method == "interpolated in log w between harmonics 2 and 3"
    assert (ult.Ku, ult.wu) == (pytest.approx(Ku, rel=1e-12), pytest.approx(0.2, rel=1e-12))


def test_no_measured_crossover_without_a_bracket():
    pts, _Ku, _wu = _loglinear_points([1, 2, 3, 4], phase_at=(0.4, -3.0))  # all above -180
    assert ultimate_point(_harm(pts), None) is None
    pts, _Ku, _wu = _loglinear_points([2, 3], phase_at=(0.1, -3.3))  # all below -180
    assert ultimate_point(_harm(pts), None) is None
    pts, _Ku, _wu = _loglinear_points([1, 2, 3], phase_at=(0.2, -2.9))
    assert ultimate_point(_harm(pts[:1]), None) is None  # one harmonic brackets nothing
    assert ultimate_point(None, None) is None


def _points_of(plant, ks, w0, ratio=1.0 + 0j, stderr=0.0):
    from relayid.harmonics import FrequencyPoint

    G = [ratio * complex(plant.freqresp(k * w0)) for k in ks]
    return [FrequencyPoint(k, k * w0, g, stderr, 1 + 0j, g) for k, g in zip(ks, G, strict=True)]


@pytest.mark.parametrize("gain", [2.0, 0.5, -1.0])
def test_the_model_crossover_is_the_models_where_the_harmonic_agrees(gain):
    plant = Plant.sopdt(gain, 10.0, 1.0, 2.0)
    Ku, wu = Plant.sopdt(abs(gain), 10.0, 1.0, 2.0).ultimate()
    w0 = 0.97 * wu  # the fundamental near the crossover, as in a relay test
    pts = _points_of(plant, [1, 3, 5], w0, ratio=1.0015)  # within the 0.2 % floor
    ult = ultimate_point(_harm(pts, w0), plant)
    assert (ult.Ku, ult.wu) == (pytest.approx(Ku, rel=1e-12), pytest.approx(wu, rel=1e-12))
    assert (ult.model_Ku, ult.model_wu) == (ult.Ku, ult.wu) and ult.correction is None
    assert "agrees with the measured harmonic k = 1 within 0.2 %" in ult.method


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_the_model_crossover_is_corrected_by_the_measured_ratio_at_the_nearest_harmonic(sign):
    """The measured harmonic differs from the model by r: the crossover is where the model's
    phase plus arg r is -180 degrees, its gain |G| |r| there (the analytic root)."""
    from scipy.optimize import brentq

    pos = Plant.sopdt(2.0, 10.0, 1.0, 2.0)
    plant = Plant.sopdt(sign * 2.0, 10.0, 1.0, 2.0)
    Ku_m, wu_m = pos.ultimate()
    r = 1.04 * cmath.exp(-0.03j)
    w0 = 0.3 * wu_m  # k = 3 is the nearest harmonic to the crossover
    pts = _points_of(plant, [1, 3, 5], w0, ratio=r, stderr=0.001)
    ult = ultimate_point(_harm(pts, w0), plant)
    wu = brentq(lambda x: float(pos.phase(x)) - 0.03 + math.pi, wu_m / 1.5, wu_m * 1.5, xtol=1e-15)
    Ku = 1 / (abs(complex(pos.freqresp(wu))) * 1.04)
    assert ult.wu == pytest.approx(wu, rel=1e-10) and ult.Ku == pytest.approx(Ku, rel=1e-10)
    assert (ult.model_Ku, ult.model_wu) == (pytest.approx(Ku_m), pytest.approx(wu_m))
    c = ult.correction
    assert c.k == 3 and c.mag_ratio == pytest.approx(1.04, rel=1e-12)
    assert c.phase_deg == pytest.approx(math.degrees(-0.03), rel=1e-10)
    assert "corrected by the measured/model ratio at the nearest harmonic (k = 3)" in ult.method
    # a large correction moves the crossing out of [wu/1.5, 1.5 wu]: no corrected point, and
    # with no measured bracket either, the model's own
    for turn in (-1.2, 1.0):  # lagging: no sign change below; leading: none up to 1.5 wu
        far = _points_of(plant, [1, 3, 5], w0, ratio=cmath.exp(1j * turn), stderr=0.001)
        ult = ultimate_point(_harm(far, w0), plant)
        assert (ult.Ku, ult.wu) == (pytest.approx(Ku_m, rel=1e-12), pytest.approx(wu_m, rel=1e-12))
        assert (ult.model_Ku, ult.model_wu) == (ult.Ku, ult.wu)
        assert ult.method == "phase crossover of the recommended model"
    # no harmonics: the model's own
    ult = ultimate_point(None, plant)
    assert (ult.Ku, ult.wu, ult.model_Ku, ult.model_wu) == (Ku_m, wu_m, Ku_m, wu_m)


def test_the_agreement_tolerance_is_three_standard_errors_or_the_interpolation_bound():
    from dataclasses import replace

    plant = Plant.sopdt(2.0, 10.0, 1.0, 2.0)
    Ku, wu = plant.ultimate()
    w0 = 0.97 * wu
    pts = _points_of(plant, [1, 3], w0, ratio=1.01, stderr=0.0)
    G1 = abs(pts[0].G)
    # 1 % off: outside 3 stderr of 0.3 %, inside 3 stderr of 0.4 %, inside 2 x an interpolation
    # bound of 0.6 %
    cases = [
        (0.001, 0.0, False),
        (0.003, 0.0, False),  # 0.9 % < 1 %
        (0.0034, 0.0, True),
        (0.0, 0.004, False),  # 2 x 0.4 % < 1 %
        (0.0, 0.006, True),
    ]
    for stderr, interp, agrees in cases:
        near = replace(pts[0], stderr=stderr * G1, interp_error=interp)
        ult = ultimate_point(_harm([near, pts[1]], w0), plant)
        assert (ult.correction is None) == agrees, (stderr, interp)
    # the tolerance is named in the method: 3 x 0.32 %
    half = _points_of(plant, [1, 3], w0, ratio=1.005)
    near = replace(half[0], stderr=0.0032 * abs(half[0].G))
    ult = ultimate_point(_harm([near, half[1]], w0), plant)
    assert "agrees with the measured harmonic k = 1 within 0.96 %" in ult.method
    # a negative stderr (none known): the 0.2 % floor alone
    near = replace(pts[0], stderr=-1.0)
    assert ultimate_point(_harm([near, pts[1]], w0), plant).correction is not None


def _fopdt_model(K, tau, D, seed=7):
    names = ("Kp", "tau", "D")
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(3, 3)) * np.array([0.01 * abs(K), 0.05, 0.02])
    C = A.T @ A
    model = ModelFit(
        "fopdt",
        "output-error",
        dict(zip(names, (K, tau, D), strict=True)),
        {},
        covariance=tuple(tuple(float(c) for c in row) for row in C),
    )
    return model, C


@pytest.mark.parametrize("K", [1.0, -1.5])
def test_a_corrected_crossover_adds_the_harmonics_own_error(K):
    """Corrected by harmonic k, the standard errors are the model's delta method plus that
    harmonic's relative error: on the magnitude for Ku, through the model's phase slope for
    wu (analytic for a FOPDT: -tau/(1 + w^2 tau^2) - D)."""
    tau, D = 10.0, 2.0
    model, C = _fopdt_model(K, tau, D)
    plant = Plant.fopdt(K, tau, D)
    Ku_m, wu_m = Plant.fopdt(abs(K), tau, D).ultimate()
    w0 = 0.3 * wu_m
    pts = _points_of(plant, [1, 3, 5], w0, ratio=1.04 * cmath.exp(-0.03j))
    rel = 0.01  # 3 stderr = 3 % < |r - 1| = 5 %: corrected
    pts[1] = type(pts[1])(3, pts[1].w, pts[1].G, rel * abs(pts[1].G), pts[1].U, pts[1].Y)
    H = _harm(pts, w0)
    ult = ultimate_point(H, plant, model)
    assert ult.correction is not None and ult.correction.k == 3
    assert "recommended fopdt (output-error) model, corrected by the measured" in ult.method
    got = ultimate_uncertainty(model, ult, H)
    _Ku, _wu, J = _fopdt_crossover_gradient(abs(K), tau, D)
    J[0, 0] *= math.copysign(1.0, K)
    J[1, 0] = 0.0
    V = J @ C @ J.T
    slope = -tau / (1 + (ult.wu * tau) ** 2) - D
    se_k = math.sqrt(V[0, 0] + (rel * ult.Ku) ** 2)
    se_w = math.sqrt(V[1, 1] + (rel / slope) ** 2)
    assert got.Ku_stderr == pytest.approx(se_k, rel=1e-6)
    # the code's slope divides the phase difference over [w/1.001, 1.001 w] by 0.002 w, not by
    # the 0.001999 w between them: 5e-4 relative in the slope, 1.1e-4 measured in se_w here
    assert got.wu_stderr == pytest.approx(se_w, rel=3e-4)
    # the correction is larger than the errors (one of the two is off): the interval spans
    # the corrected point's log interval and the model's own crossover's
    own_k = math.sqrt(V[0, 0])
    lo = min(ult.Ku * math.exp(-1.96 * se_k / ult.Ku), Ku_m * math.exp(-1.96 * own_k / Ku_m))
    hi = max(ult.Ku * math.exp(1.96 * se_k / ult.Ku), Ku_m * math.exp(1.96 * own_k / Ku_m))
    assert ult.model_Ku == pytest.approx(Ku_m, rel=1e-9)
    assert got.Ku_ci95 == pytest.approx((lo, hi), rel=1e-6)
    assert "spanning the model's own crossover too" in got.uncertainty
    assert (got.Ku, got.wu, got.correction) == (ult.Ku, ult.wu, ult.correction)
    assert got.uncertainty.startswith("delta method on the parameter covariance")
    # without the harmonics (or with an unknown error) the model's delta method alone
    alone = ultimate_uncertainty(model, ult, None)
    assert alone.Ku_stderr == pytest.approx(math.sqrt(V[0, 0]), rel=1e-6)
    assert alone.wu_stderr == pytest.approx(math.sqrt(V[1, 1]), rel=1e-6)
    pts[1] = type(pts[1])(3, pts[1].w, pts[1].G, 0.0, pts[1].U, pts[1].Y)
    none = ultimate_uncertainty(model, ult, _harm(pts, w0))
    assert none.Ku_stderr == pytest.approx(math.sqrt(V[0, 0]), rel=1e-6)


def test_a_model_without_covariance_leaves_the_point_as_it_is():
    model = ModelFit("fopdt", "atv", {"Kp": 1.0, "tau": 10.0, "D": 2.0}, {})
    ult = ultimate_point(None, Plant.fopdt(1.0, 10.0, 2.0))
    assert ultimate_uncertainty(model, ult, None) is ult


def _point(k, w, G):
    from relayid.harmonics import FrequencyPoint

    return FrequencyPoint(k, w, G, 0.0, 1 + 0j, G)


def test_two_harmonics_that_bracket_give_the_crossover():
    pts, Ku, wu = _loglinear_points([2, 3])
    ult = ultimate_point(_harm(pts), None)
    assert ult is not None and ult.method == "interpolated in log w between harmonics 2 and 3"
    assert (ult.Ku, ult.wu) == (pytest.approx(Ku, rel=1e-12), pytest.approx(wu, rel=1e-12))


def test_a_harmonic_exactly_at_minus_180_degrees_is_the_point():
    # atan2(-0.0, -0.5) is exactly -pi: the crossing is at k = 2, from the pair (2, 3)
    pts = [
        _point(1, 0.1, 0.8 * cmath.exp(-2.5j)),
        _point(2, 0.2, complex(-0.5, -0.0)),
        _point(3, 0.3, 0.3 * cmath.exp(-3.6j)),
    ]
    ult = ultimate_point(_harm(pts), None)
    assert ult.method == "interpolated in log w between harmonics 2 and 3"
    assert (ult.Ku, ult.wu) == (2.0, pytest.approx(0.2, rel=1e-15))


def test_a_first_harmonic_past_minus_360_degrees_is_not_taken_for_a_lead():
    """A lag of 343 degrees at k = 1 reads +17 degrees from atan2: the phases are taken a
    turn lower (below -180 degrees from the start), so nothing brackets -180 degrees; read as
    a lead, the unwrapped phases would cross it between k = 3 and 4 (a wrong point)."""
    pts, _Ku, _wu = _loglinear_points([1, 2, 3, 4], phase_at=(0.1, -(2 * math.pi - 0.3)), slope=3.0)
    read = np.unwrap([math.atan2(p.G.imag, p.G.real) for p in pts])
    assert read[0] == pytest.approx(0.3) and read[2] > -math.pi > read[3]  # a lead would cross
    assert ultimate_point(_harm(pts), None) is None


def _doubt_point(Ku, wu, se=None):
    from relayid.results import UltimatePoint

    return UltimatePoint(Ku, wu, "m", Ku, wu, Ku_stderr=se)


def test_ultimate_doubt_at_its_bounds():
    from relayid.identify import ultimate_doubt

    H = _harm([_point(1, 0.5, -0.5 + 0j)], w0=0.5)
    assert ultimate_doubt(_doubt_point(1.96, 0.55, 0.5), H) is None  # exactly +-50 %: kept
    why = ultimate_doubt(_doubt_point(1.96, 0.55, 0.5001), H)
    assert why is not None and "its Ku is uncertain by +-50 % (95 %)" in why
    why = ultimate_doubt(_doubt_point(0.5, 0.55, 0.2), H)  # a Ku below 1 is judged too
    assert why is not None and "its Ku is uncertain by +-78.4 %" in why
    assert ultimate_doubt(_doubt_point(0.0, 0.55, 0.2), H) is None  # no relative width of 0
    # the crossing exactly 0.25 w0 beyond the top harmonic: not yet extrapolated
    assert ultimate_doubt(_doubt_point(2.0, 0.625), H) is None
    why = ultimate_doubt(_doubt_point(2.0, 0.6251), H)
    assert why is not None and "beyond the highest harmonic used (k = 1, 0.5 rad/s)" in why
    # no harmonics (a model alone): only the interval can make it doubtful
    assert ultimate_doubt(_doubt_point(2.0, 9.0), None) is None
    assert ultimate_doubt(_doubt_point(2.0, 9.0), _harm([], w0=0.5)) is None
    why = ultimate_doubt(_doubt_point(2.0, 9.0, 1.0), None)
    assert why is not None and why.startswith("its Ku is uncertain by +-98 % (95 %)")


def test_a_plant_with_no_crossover_leaves_the_measured_one():
    """A first-order lag without dead time never reaches -180 degrees: the point comes from
    the harmonics (here log-linear: exact)."""
    lag = Plant.fopdt(1.0, 10.0, 0.0)
    with pytest.raises(ValueError):
        lag.ultimate()
    pts, Ku, wu = _loglinear_points([1, 2, 3, 4])
    ult = ultimate_point(_harm(pts), lag)
    assert ult.method == "interpolated in log w between harmonics 2 and 3"
    assert (ult.Ku, ult.wu) == (pytest.approx(Ku, rel=1e-12), pytest.approx(wu, rel=1e-12))
