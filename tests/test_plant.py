import math

import numpy as np
import pytest

from relayid.errors import ConfigError
from relayid.plant import Plant, parse_coefficients


def test_fopdt_ultimate_point_solves_phase_and_magnitude_conditions():
    K, tau, D = 1.0, 10.0, 2.0
    Ku, wu = Plant.fopdt(K, tau, D).ultimate()
    # -pi = -atan(tau wu) - D wu and Ku = sqrt(1 + (tau wu)^2)/K; exact, margin: the root
    # solver's tolerance and float noise
    assert math.atan(tau * wu) + D * wu == pytest.approx(math.pi, abs=1e-10)
    assert Ku == pytest.approx(math.sqrt(1 + (tau * wu) ** 2) / K, rel=1e-10)
    # the paper quotes Ku = 8.502, wu = 0.8443 for Example 3's plant: half a unit of its last
    # digit
    assert Ku == pytest.approx(8.502, abs=5e-4) and wu == pytest.approx(0.8443, abs=5e-5)


def test_fourth_order_lag_ultimate_point_is_analytic():
    # 1/(s+1)^4: phase -pi at w = tan(pi/4) = 1, |G| = 1/(1+1)^2 = 1/4
    Ku, wu = Plant.lags(1.0, [1, 1, 1, 1]).ultimate()
    assert wu == pytest.approx(1.0, rel=1e-9) and Ku == pytest.approx(4.0, rel=1e-9)


def test_freqresp_of_sopdt_matches_formula():
    p = Plant.sopdt(2.0, 5.0, 1.0, 0.5)
    w = np.array([0.1, 1.0, 3.0])
    expect = 2.0 * np.exp(-0.5j * w) / ((5j * w + 1) * (1j * w + 1))
    np.testing.assert_allclose(p.freqresp(w), expect, rtol=1e-12)
    assert p.dc_gain == 2.0


def test_phase_is_unwrapped_past_minus_pi():
    p = Plant.fopdt(1.0, 1.0, 5.0)
    w = np.linspace(0.01, 3, 200)
    ph = p.phase(w)
    assert np.all(np.diff(ph) < 0) and ph[-1] < -3 * math.pi
    np.testing.assert_allclose(np.exp(1j * ph), p.freqresp(w) / np.abs(p.freqresp(w)), atol=1e-9)


def test_no_phase_crossover_is_an_error():
    with pytest.raises(ValueError, match="never reaches"):
        Plant.fopdt(1.0, 1.0, 0.0).ultimate()


@pytest.mark.parametrize(
    "text, expect",
    [("16.8 1", (16.8, 1.0)), ("[16.8, 1]", (16.8, 1.0)), ("1e1;2", (10.0, 2.0))],
)
def test_parse_coefficients_reads_numbers(text, expect):
    assert parse_coefficients(text) == expect


@pytest.mark.parametrize("text", ["__import__('os')", "1+2", "", "nan 1", "s+1"])
def test_parse_coefficients_refuses_anything_but_numbers(text):
    with pytest.raises(ConfigError):
        parse_coefficients(text)


def test_improper_plant_is_refused():
    with pytest.raises(ConfigError, match="improper"):
        Plant((1.0, 0.0, 0.0), (1.0, 1.0))
    with pytest.raises(ConfigError, match="dead time"):
        Plant((1.0,), (1.0, 1.0), -1.0)
