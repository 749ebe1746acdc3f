"""``relayid._numerics.stats`` (``t975``, ``log_interval``) against scipy.stats.t and analytic
values: the targeted tests of ``python scripts/mutation.py stats``.

``t975`` is compared with ``scipy.stats.t.ppf`` (a different code path from
``scipy.special.stdtrit``) and with the closed forms of Student's t on 1 and 2 degrees of
freedom; ``log_interval`` with ``m exp(+-q se / m)`` written out, at its guards and its cap.
"""

from __future__ import annotations

import math

import pytest

from relayid._numerics.stats import log_interval, t975


@pytest.mark.parametrize("dof", [1, 2, 2.5, 3, 7.3, 10, 30, 120, 1e6])
def test_t975_is_scipys_student_t_quantile(dof):
    from scipy.stats import t

    assert t975(dof) == pytest.approx(float(t.ppf(0.975, dof)), rel=1e-12)
    assert type(t975(dof)) is float


def test_t975_is_the_closed_form_on_one_and_two_degrees_and_the_normal_quantile_at_infinity():
    from statistics import NormalDist

    # dof 1 (Cauchy): tan(pi (p - 1/2)); dof 2: (2p - 1) sqrt(2 / (4 p (1 - p)))
    assert t975(1) == pytest.approx(math.tan(math.pi * 0.475), rel=1e-12)  # 12.7062...
    assert t975(2.0) == pytest.approx(0.95 * math.sqrt(2 / (4 * 0.975 * 0.025)), rel=1e-12)
    assert t975(math.inf) == pytest.approx(NormalDist().inv_cdf(0.975), rel=1e-12)  # 1.95996
    assert t975(4) > t975(5) > t975(math.inf)  # wider on fewer degrees


def test_t975_called_twice_gives_the_same_float():
    a, b = t975(3.25), t975(3.25)
    assert a == b and a == pytest.approx(3.0, abs=0.2)


@pytest.mark.parametrize(
    "m, se, q",
    [(2.0, 0.1, 1.96), (0.5, 0.01, 12.706), (3.7, 2.0, 2.5), (1e-9, 1e-10, 1.0), (7.0, 1.0, 0.3)],
)
def test_log_interval_is_m_times_exp_of_plus_minus_q_se_over_m(m, se, q):
    lo, hi = log_interval(m, se, q)
    r = math.exp(q * se / m)
    assert lo == pytest.approx(m / r, rel=1e-14) and hi == pytest.approx(m * r, rel=1e-14)
    assert lo < m < hi
    assert lo * hi == pytest.approx(m * m, rel=1e-14)  # symmetric in ln m


def test_log_interval_to_first_order_is_the_symmetric_one():
    lo, hi = log_interval(10.0, 0.001, 2.0)
    assert lo == pytest.approx(10.0 - 0.002, abs=1e-6) and hi == pytest.approx(10.002, abs=1e-6)


def test_a_zero_standard_error_or_factor_gives_the_point_itself():
    assert log_interval(2.0, 0.0, 1.96) == (2.0, 2.0)
    assert log_interval(0.25, 0.1, 0.0) == (0.25, 0.25)


@pytest.mark.parametrize(
    "m, se",
    [
        (0.0, 0.1),
        (-1.0, 0.1),
        (-0.5, 0.0),
        (math.nan, 0.1),
        (2.0, math.inf),
        (2.0, -math.inf),
        (2.0, math.nan),
        (2.0, -0.1),
        (2.0, -1e-300),
    ],
)
def test_no_interval_where_m_is_not_positive_or_se_not_a_finite_nonnegative_number(m, se):
    assert log_interval(m, se, 1.96) is None


def test_small_positive_values_still_get_an_interval():
    # m under 1 and se under 1 (a guard at 1 for 0 would refuse them)
    assert log_interval(0.5, 0.5, 1.0) == pytest.approx((0.5 / math.e, 0.5 * math.e), rel=1e-14)
    assert log_interval(1e-300, 0.0, 2.0) == (1e-300, 1e-300)


def test_the_exponent_is_capped_at_300_and_the_bounds_stay_positive_floats():
    lo, hi = log_interval(1.0, 1e3, 1.0)  # q se / m = 1000: capped at 300
    assert lo == pytest.approx(math.exp(-300.0), rel=1e-14)
    assert hi == pytest.approx(math.exp(300.0), rel=1e-14)
    lo, hi = log_interval(1e-9, 1.0, 12.7)  # 1.27e10 capped
    assert lo == pytest.approx(1e-9 * math.exp(-300.0), rel=1e-14) and lo > 0
    assert hi == pytest.approx(1e-9 * math.exp(300.0), rel=1e-14) and math.isfinite(hi)
    # just under the cap: not capped
    lo, hi = log_interval(1.0, 299.5, 1.0)
    assert hi == pytest.approx(math.exp(299.5), rel=1e-14)
    assert lo == pytest.approx(math.exp(-299.5), rel=1e-14)
