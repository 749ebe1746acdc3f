"""relayid.fit.first_order_recursion (the exponential sums' ``Z_k = c_{k-1} Z_{k-1} + r_k``)
against a plain loop in extended precision, on both of its paths (the Python loop up to
LOOP_TERMS terms, LAPACK above), with decays that underflow to 0 and the edge sizes; and the
model structures' sections that the output-error fits simulate (scipy.signal.lfilter of each
pole) against the same sections in extended precision."""

import numpy as np
import pytest

from relayid import fit


def _exact(c, r):
    z = np.zeros(r.size, np.longdouble)
    acc = np.longdouble(0.0)
    for k in range(r.size):
        acc = (np.longdouble(c[k - 1]) * acc if k else acc) + np.longdouble(r[k])
        z[k] = acc
    return z


@pytest.mark.parametrize("m", [2, 3, 100, fit.LOOP_TERMS, fit.LOOP_TERMS + 1, 5000])
def test_the_recursion_is_the_loop_to_rounding(m):
    rng = np.random.default_rng(m)
    gap = rng.exponential(1.0, m - 1)
    gap[::5] *= 1e4  # e^-(1e4 ...) underflows: the decay is exactly 0
    c = np.exp(-gap / 2.0)
    assert np.any(c == 0.0) or m < 6
    r = rng.choice([-2.0, 2.0, 0.3], m) * rng.uniform(0.5, 1.5, m)
    got = fit.first_order_recursion(c, r)
    # claimed: |error| <= 1e-14 of sum|r| (decays <= 1, so |Z| <= sum|r|); measured ~2e-16
    err = float(np.max(np.abs(got - _exact(c, r))))
    assert err <= 1e-14 * float(np.abs(r).sum()), err


def test_a_zero_decay_restarts_and_unit_decays_accumulate():
    r = np.array([1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(
        fit.first_order_recursion(np.array([1.0, 0.0, 1.0]), r), [1.0, 3.0, 3.0, 7.0]
    )


def test_edge_sizes():
    assert fit.first_order_recursion(np.zeros(0), np.zeros(0)).size == 0
    np.testing.assert_array_equal(fit.first_order_recursion(np.zeros(0), np.array([2.5])), [2.5])
    with pytest.raises(ValueError):
        fit.first_order_recursion(np.ones(3), np.ones(3))


def _pole_loop(a, w):
    """``y_k = a y_{k-1} + w_k`` in extended precision."""
    y = np.zeros(w.size, np.longdouble)
    acc = np.longdouble(0.0)
    for k in range(w.size):
        acc = np.longdouble(a) * acc + np.longdouble(w[k])
        y[k] = acc
    return y


def test_the_sections_are_the_structure_filter():
    """Each model structure simulated as its sections is the combined filter of
    ``structure_filter`` (scipy.signal.lfilter of it agrees to 1e-10 of the output's scale),
    and is exact to 1e-14 of the scale against the sections in extended precision, where the
    direct form errs by up to 1.6e-11 (measured: the sections 3e-16 to 2.5e-15): FOPDT, SOPDT
    (apart, nearly equal, a vanishing tau2), IPDT and FOIPDT, whole and fractional dead
    times, on a relay-like input with noise."""
    from scipy.signal import lfilter

    from relayid.fit import _sections_response, structure_filter, structure_sections

    rng = np.random.default_rng(3)
    v = np.where(np.sin(np.arange(3000) / 40.0) > 0, 1.0, -0.6) + 0.01 * rng.standard_normal(3000)
    cases = [
        ("fopdt", [1.3, 10.0, 2.0]),
        ("fopdt", [-0.7, 0.05, 0.013]),
        ("sopdt", [1.0, 10.0, 3.0, 1.05]),
        ("sopdt", [2.0, 5.0, 5.0 * (1 - 1e-7), 0.5]),
        ("sopdt", [1.0, 8.0, 1e-9, 0.0]),
        ("ipdt", [0.02, 0.73]),
        ("foipdt", [0.05, 4.0, 1.5]),
    ]
    for structure, x in cases:
        b, a, d = structure_filter(structure, x, 0.1)
        parts, d2 = structure_sections(structure, x, 0.1)
        assert d2 == d
        w = np.concatenate((np.zeros(d), v[: v.size - d]))
        exact = np.zeros(w.size, np.longdouble)
        for num, pole, order in parts:
            z = np.convolve(w.astype(np.longdouble), num.astype(np.longdouble))[: w.size]
            for _ in range(order):
                z = _pole_loop(pole, z)
            exact += z
        scale = float(np.max(np.abs(exact)))
        got = _sections_response(parts, w)
        assert float(np.max(np.abs(got - exact))) <= 1e-14 * scale, (structure, x)
        assert float(np.max(np.abs(lfilter(b, a, w) - exact))) <= 1e-10 * scale, (structure, x)
