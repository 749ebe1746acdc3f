"""relayid._lti.first_order_recursion (the exponential sums' ``Z_k = c_{k-1} Z_{k-1} + r_k``)
against a plain loop in extended precision, on both of its paths (the Python loop up to
LOOP_TERMS terms, LAPACK above), with decays that underflow to 0 and the edge sizes."""

import numpy as np
import pytest

from relayid import _lti


def _exact(c, r):
    z = np.zeros(r.size, np.longdouble)
    acc = np.longdouble(0.0)
    for k in range(r.size):
        acc = (np.longdouble(c[k - 1]) * acc if k else acc) + np.longdouble(r[k])
        z[k] = acc
    return z


@pytest.mark.parametrize("m", [2, 3, 100, _lti.LOOP_TERMS, _lti.LOOP_TERMS + 1, 5000])
def test_the_recursion_is_the_loop_to_rounding(m):
    rng = np.random.default_rng(m)
    gap = rng.exponential(1.0, m - 1)
    gap[::5] *= 1e4  # e^-(1e4 ...) underflows: the decay is exactly 0
    c = np.exp(-gap / 2.0)
    assert np.any(c == 0.0) or m < 6
    r = rng.choice([-2.0, 2.0, 0.3], m) * rng.uniform(0.5, 1.5, m)
    got = _lti.first_order_recursion(c, r)
    # claimed: |error| <= 1e-14 of sum|r| (decays <= 1, so |Z| <= sum|r|); measured ~2e-16
    err = float(np.max(np.abs(got - _exact(c, r))))
    assert err <= 1e-14 * float(np.abs(r).sum()), err


def test_a_zero_decay_restarts_and_unit_decays_accumulate():
    r = np.array([1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(
        _lti.first_order_recursion(np.array([1.0, 0.0, 1.0]), r), [1.0, 3.0, 3.0, 7.0]
    )


def test_edge_sizes():
    assert _lti.first_order_recursion(np.zeros(0), np.zeros(0)).size == 0
    np.testing.assert_array_equal(_lti.first_order_recursion(np.zeros(0), np.array([2.5])), [2.5])
    with pytest.raises(ValueError):
        _lti.first_order_recursion(np.ones(3), np.ones(3))


def test_the_short_path_needs_no_scipy():
    import subprocess
    import sys

    code = (
        "import sys, numpy as np\n"
        "from relayid._lti import first_order_recursion as f, LOOP_TERMS\n"
        "f(np.full(LOOP_TERMS - 1, 0.5), np.ones(LOOP_TERMS))\n"
        "print(any(k.startswith('scipy') for k in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
