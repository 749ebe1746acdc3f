"""``relayid._lsq.least_squares``, the fits' small bounded least-squares solver, against known
minima and against ``scipy.optimize.least_squares`` on the same problems."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import least_squares as scipy_least_squares

from relayid._lsq import forward_difference, least_squares


def _rosenbrock(x):
    return np.array([10 * (x[1] - x[0] ** 2), 1 - x[0]])


def _rosenbrock_jac(x):
    return np.array([[-20 * x[0], 10.0], [-1.0, 0.0]])


@pytest.mark.parametrize("jac", [_rosenbrock_jac, "2-point"])
def test_rosenbrock_reaches_its_minimum(jac):
    res = least_squares(
        _rosenbrock, np.array([-1.2, 1.0]), jac=jac, ftol=1e-15, xtol=1e-15, gtol=1e-15
    )
    assert res.status > 0
    np.testing.assert_allclose(res.x, [1.0, 1.0], rtol=1e-7)
    assert res.cost < 1e-20


def _decay_problem(tau=3.0, K=2.0, noise=0.0, seed=0):
    t = np.linspace(0, 10, 200)
    rng = np.random.default_rng(seed)
    y = K * (1 - np.exp(-t / tau)) + noise * rng.standard_normal(t.size)

    def resid(x):
        return x[0] * (1 - np.exp(-t / x[1])) - y

    def jac(x):
        e = np.exp(-t / x[1])
        return np.column_stack([1 - e, -x[0] * e * t / x[1] ** 2])

    return resid, jac


def test_a_noise_free_curve_gives_back_its_parameters():
    resid, jac = _decay_problem()
    res = least_squares(
        resid,
        np.array([1.0, 1.0]),
        jac=jac,
        bounds=([-np.inf, 0], np.inf),
        x_scale=np.array([1.0, 1.0]),
        ftol=1e-14,
        xtol=1e-14,
        gtol=1e-14,
    )
    np.testing.assert_allclose(res.x, [2.0, 3.0], rtol=1e-10)


@settings(max_examples=40, deadline=None)
@given(
    tau=st.floats(0.3, 30.0),
    K=st.floats(-5.0, 5.0).filter(lambda k: abs(k) > 0.1),
    seed=st.integers(0, 2**31),
    start=st.floats(0.3, 3.0),
)
def test_the_minimum_is_scipys(tau, K, seed, start):
    """With noise, both solvers stop at the same least cost (to 1e-9 of it) from the same
    start, within the same bounds."""
    resid, jac = _decay_problem(tau, K, noise=0.05, seed=seed)
    x0 = np.array([K * start, tau * start])
    lo, hi = np.array([-np.inf, 0.0]), np.array([np.inf, 100.0])
    kw = dict(
        jac=jac, bounds=(lo, hi), x_scale=np.abs(x0) + 1e-3, ftol=1e-12, xtol=1e-12, gtol=1e-12
    )
    ours = least_squares(resid, x0, max_nfev=2000, **kw)
    ref = scipy_least_squares(resid, x0, max_nfev=2000, **kw)
    assert ours.status > 0
    assert ours.cost == pytest.approx(ref.cost, rel=1e-9)
    # the parameters agree to far inside their standard errors
    cov = np.linalg.inv(ref.jac.T @ ref.jac) * 2 * ref.cost / (200 - 2)
    assert np.all(np.abs(ours.x - ref.x) < 1e-4 * np.sqrt(np.diag(cov)))


def test_a_minimum_on_a_bound_is_approached_from_inside():
    """The unconstrained minimum (2, -1) lies outside x1 >= 0: the solution is (2, 0+), and no
    evaluation is ever on or outside a bound."""
    seen = []

    def resid(x):
        seen.append(x.copy())
        return np.array([x[0] - 2.0, x[1] + 1.0])

    res = least_squares(
        resid, np.array([0.0, 0.0]), jac=lambda x: np.eye(2), bounds=([0, 0], [5, 5])
    )
    assert res.x[0] == pytest.approx(2.0, abs=1e-9)
    assert 0 < res.x[1] < 1e-9
    assert all(np.all(x > 0) and np.all(x < 5) for x in seen)


def test_a_variable_between_close_bounds_stays_between_them():
    res = least_squares(
        lambda x: np.array([x[0] - 1.0, x[1]]),
        np.array([0.5, 0.0]),
        jac=lambda x: np.eye(2),
        bounds=([0.0, -1e-12], [2.0, 1e-12]),
    )
    assert res.x[0] == pytest.approx(1.0, abs=1e-9)
    assert -1e-12 <= res.x[1] <= 1e-12


def test_max_nfev_stops_with_status_0():
    res = least_squares(
        _rosenbrock,
        np.array([-1.2, 1.0]),
        jac=_rosenbrock_jac,
        max_nfev=3,
        ftol=1e-15,
        xtol=1e-15,
        gtol=1e-15,
    )
    assert res.status == 0 and res.nfev == 3 and not res.success


def test_bad_bounds_and_start_are_refused_as_scipy_refuses_them():
    with pytest.raises(ValueError, match="infeasible"):
        least_squares(_rosenbrock, np.array([3.0, 0.0]), bounds=([0, 0], [1, 1]))
    with pytest.raises(ValueError, match="strictly less"):
        least_squares(_rosenbrock, np.array([1.0, 0.0]), bounds=([1, 0], [1, 1]))


def test_forward_difference_matches_the_exact_jacobian():
    resid, jac = _decay_problem()
    x = np.array([1.7, 2.5])
    J = forward_difference(resid, x, resid(x), np.array([-np.inf, 0.0]), np.array([np.inf, np.inf]))
    np.testing.assert_allclose(J, jac(x), rtol=1e-6, atol=1e-7)
    # at an upper bound the step turns back
    J = forward_difference(resid, x, resid(x), np.array([-np.inf, 0.0]), np.array([np.inf, 2.5]))
    np.testing.assert_allclose(J, jac(x), rtol=1e-6, atol=1e-7)
