"""The estimates of ``relayid.estimate`` against their formulas and the true plant: the tests
that mutation testing (``python scripts/mutation.py estimate``, docs/benchmarks.md) called for."""

from __future__ import annotations

import math

import pytest

from relayid.estimate import _inverse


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
