"""relayid._scalar against scipy (and mpmath for the exact t quantile): the tolerances are the
ones its docstrings claim."""

import math
import subprocess
import sys

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import optimize, special

from relayid import _scalar
from relayid._scalar import brentq, minimize_bounded, normal_quantile, t_quantile

GRID_DOF = [1.0, 1.5, *map(float, range(2, 31)), 47.3, 100.0, 1e3, 1e4, 1e6, math.inf]
GRID_P = [0.6, 0.9, 0.95, 0.975, 0.995, 0.9995]


def _rel(got: float, ref: float) -> float:
    return abs(got - ref) / abs(ref)


# ---------------------------------------------------------------------------------- t


def test_t_quantile_matches_stdtrit_on_the_grid():
    worst = 0.0
    for dof in GRID_DOF:
        for p in GRID_P + [1.0 - p for p in GRID_P]:
            worst = max(worst, _rel(t_quantile(p, dof), float(special.stdtrit(dof, p))))
    assert worst <= 2e-14


@settings(max_examples=400, deadline=None)
@given(
    st.floats(-1.0, 6.0),
    st.floats(-10.0, math.log10(0.45)),
    st.booleans(),
)
def test_t_quantile_matches_stdtrit_away_from_the_centre(log_dof, log_q, upper):
    """Within 2e-13 of stdtrit, or, where they differ by more (stdtrit's own error: 4.5e-13
    measured at dof 2.94, p 0.205, where ours is 4.6e-16 from the exact value), exact to the
    claimed 5e-14 by the 50-digit reference while stdtrit is not."""
    dof, q = 10.0**log_dof, 10.0**log_q
    p = 1.0 - q if upper else q
    got, ref = t_quantile(p, dof), float(special.stdtrit(dof, p))
    if _rel(got, ref) > 2e-13:
        assert _mp_rel_error(got, p, dof) <= 5e-14
        assert _mp_rel_error(ref, p, dof) > 5e-14


def _mp_rel_error(t: float, p: float, dof: float) -> float:
    """|F(t) - p| / (f(t) |t|) at 50 digits: the relative error of ``t`` as a p quantile."""
    import mpmath

    mp = mpmath.mp
    mp.dps = 50
    T, D, P = mp.mpf(t), mp.mpf(dof), mp.mpf(p)
    if math.isinf(dof):
        return float(abs(mp.ncdf(T) - P) / (mp.npdf(T) * abs(T)))
    tail = mp.betainc(D / 2, mp.mpf(1) / 2, 0, D / (D + T * T), regularized=True) / 2
    F = 1 - tail if T > 0 else tail
    pdf = (
        mp.exp(mp.loggamma((D + 1) / 2) - mp.loggamma(D / 2))
        / mp.sqrt(D * mp.pi)
        * (1 + T * T / D) ** (-(D + 1) / 2)
    )
    return float(abs(F - P) / (pdf * abs(T)))


@settings(max_examples=150, deadline=None)
@given(
    st.floats(-1.0, 6.0),
    st.one_of(
        st.floats(-10.0, math.log10(0.5)).map(lambda lq: 10.0**lq),
        st.floats(-1e-3, 1e-3).map(lambda d: 0.5 + d),
    ),
    st.booleans(),
)
def test_t_quantile_is_exact_to_5e_14(log_dof, p, flip):
    if flip:
        p = 1.0 - p
    if p == 0.5 or not 0.0 < p < 1.0:
        return
    dof = 10.0**log_dof
    assert _mp_rel_error(t_quantile(p, dof), p, dof) <= 5e-14


@pytest.mark.parametrize("dof", [1.0, 2.0, 4.0, 7.5, 1e4, 1e6, math.inf])
def test_t_quantile_keeps_full_precision_next_to_one_half(dof):
    for p in (0.5 + 1e-7, 0.5 - 1e-9, 0.5 + 3e-13):
        assert _mp_rel_error(t_quantile(p, dof), p, dof) <= 5e-14


def test_t_quantile_closed_forms_symmetry_and_domain():
    for p in (0.51, 0.7, 0.975, 0.9999, 1.0 - 1e-8):
        cauchy = 1.0 / math.tan(math.pi * (1.0 - p))  # dof = 1
        assert _rel(t_quantile(p, 1.0), cauchy) <= 5e-14
        two = (2 * p - 1) / math.sqrt(2 * p * (1 - p))  # dof = 2
        assert _rel(t_quantile(p, 2.0), two) <= 5e-14
        assert t_quantile(p, 3.3) == -t_quantile(1.0 - p, 3.3)
    assert t_quantile(0.5, 3.0) == 0.0
    assert t_quantile(0.975, math.inf) == normal_quantile(0.975)
    for bad in ((0.0, 3.0), (1.0, 3.0), (math.nan, 3.0), (0.9, 0.0), (0.9, -1.0), (0.9, math.nan)):
        with pytest.raises(ValueError):
            t_quantile(*bad)


@settings(max_examples=300, deadline=None)
@given(st.one_of(st.floats(1e-300, 0.5), st.floats(0.5, 1.0 - 1e-16)))
def test_normal_quantile_matches_ndtri(p):
    if not 0.0 < p < 1.0 or p == 0.5:
        return
    assert _rel(normal_quantile(p), float(special.ndtri(p))) <= 1e-14


def test_the_module_imports_no_scipy():
    code = "import sys, relayid._scalar; print(sorted(m for m in sys.modules if 'scipy' in m))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    source = open(_scalar.__file__).read()
    assert "import scipy" not in source and "from scipy" not in source


# ------------------------------------------------------------------------------ brentq

FUNCS = {
    "cubic": lambda x: x**3 - 2 * x - 5,
    "cos": lambda x: math.cos(x) - x,
    "exp": lambda x: math.exp(x) - 1e3,
    "steep": lambda x: math.tanh(50 * (x - 0.3)),
    "flat": lambda x: (x - 1.0) ** 5,
    "log": lambda x: math.log(x) + 2.0,
    "step": lambda x: -1.0 if x < 0.7 else 1.0,
}
BRACKETS = {
    "cubic": (2.0, 3.0),
    "cos": (0.0, 1.0),
    "exp": (0.0, 10.0),
    "steep": (-1.0, 1.0),
    "flat": (0.0, 2.3),
    "log": (1e-6, 5.0),
    "step": (0.0, 1.0),
}


def _tol(x: float, xtol: float, rtol: float) -> float:
    return xtol + rtol * abs(x)


@pytest.mark.parametrize("name", sorted(FUNCS))
@pytest.mark.parametrize("xtol", [2e-12, 1e-6, 1e-14])
@pytest.mark.parametrize("flip", [False, True])
def test_brentq_agrees_with_scipy(name, xtol, flip):
    f, (a, b) = FUNCS[name], BRACKETS[name]
    if flip:
        a, b = b, a
    rtol = 8.881784197001252e-16
    try:
        want = optimize.brentq(f, a, b, xtol=xtol, rtol=rtol)
    except RuntimeError:  # (x - 1)**5: no convergence in 100 iterations, in scipy too
        with pytest.raises(RuntimeError):
            brentq(f, a, b, xtol=xtol, rtol=rtol)
        want = optimize.brentq(f, a, b, xtol=xtol, rtol=rtol, maxiter=500)
        assert abs(brentq(f, a, b, xtol=xtol, rtol=rtol, maxiter=500) - want) <= _tol(
            want, xtol, rtol
        )
        return
    got = brentq(f, a, b, xtol=xtol, rtol=rtol)
    assert abs(got - want) <= _tol(want, xtol, rtol)


def test_brentq_roots_at_the_bracket_ends_and_in_tiny_brackets():
    f = lambda x: x * x - 2.25  # noqa: E731
    for a, b in ((1.5, 3.0), (0.0, 1.5), (-1.5, 0.0), (-7.0, -1.5)):
        assert brentq(f, a, b) == optimize.brentq(f, a, b) == math.copysign(1.5, a + b)
    assert brentq(lambda x: x - 2.0, 2.0, 3.0) == 2.0
    assert brentq(lambda x: x - 3.0, 2.0, 3.0) == 3.0
    assert brentq(lambda x: x, -0.0, 1.0) == -0.0
    for a in (1.0, 1e-300, 12345.678, -7.0):
        b = math.nextafter(a, math.inf)
        g = lambda x, a=a: -1.0 if x <= a else 1.0  # noqa: E731
        assert brentq(g, a, b) == optimize.brentq(g, a, b)
        c = a + 1e-9 * max(abs(a), 1.0)
        h = lambda x, a=a, c=c: x - 0.5 * (a + c)  # noqa: E731
        got, want = brentq(h, a, c, xtol=1e-20), optimize.brentq(h, a, c, xtol=1e-20)
        assert abs(got - want) <= _tol(want, 1e-20, 8.881784197001252e-16)


@settings(max_examples=300, deadline=None)
@given(
    st.floats(-10, 10),
    st.floats(-10, 10),
    st.floats(-10, 10),
    st.floats(-5, 5),
    st.floats(0.01, 20),
    st.sampled_from([2e-12, 1e-8, 1e-3, 1e-15]),
)
def test_brentq_agrees_with_scipy_on_random_cubics(c2, c1, c0, a, width, xtol):
    f = lambda x: ((x + c2) * x + c1) * x + c0  # noqa: E731
    b = a + width
    try:
        want = optimize.brentq(f, a, b, xtol=xtol)
    except (ValueError, RuntimeError) as err:  # no sign change, or (x**3 about 0) no
        with pytest.raises(type(err)):  # convergence in 100 iterations: scipy's error
            brentq(f, a, b, xtol=xtol)
        return
    got = brentq(f, a, b, xtol=xtol)
    assert abs(got - want) <= _tol(want, xtol, 8.881784197001252e-16)


def test_brentq_errors_as_scipy():
    with pytest.raises(ValueError, match="different signs"):
        brentq(lambda x: x * x + 1, -1.0, 1.0)
    with pytest.raises(ValueError, match="NaN"):
        brentq(lambda x: math.nan if x > 0.1 else x - 0.5, 0.0, 1.0)
    with pytest.raises(ValueError):
        brentq(lambda x: x, -1.0, 1.0, xtol=0.0)
    with pytest.raises(ValueError):
        brentq(lambda x: x, -1.0, 1.0, rtol=1e-16)
    f = FUNCS["flat"]
    with pytest.raises(RuntimeError):
        optimize.brentq(f, 0.0, 2.3, maxiter=3)
    with pytest.raises(RuntimeError, match="3 iterations"):
        brentq(f, 0.0, 2.3, maxiter=3)


# ---------------------------------------------------------------------- minimize_bounded

UNIMODAL = {
    "parabola": (lambda x: (x - 0.3) ** 2 + 1.0, (-2.0, 3.0)),
    "quartic": (lambda x: (x - 1.5) ** 4, (0.0, 4.0)),
    "cosh": (lambda x: math.cosh(3 * (x + 0.7)), (-5.0, 5.0)),
    "abs": (lambda x: abs(x - math.pi), (0.0, 10.0)),
    "edge": (lambda x: x, (1.0, 2.0)),
    "peak": (lambda x: -1.0 / abs(1 + complex(2.0 / (1j * math.exp(x) + 0.4) ** 3)), (-1.0, 1.0)),
}


@pytest.mark.parametrize("name", sorted(UNIMODAL))
@pytest.mark.parametrize("xatol", [1e-5, 1e-10, 1e-3])
def test_minimize_bounded_agrees_with_scipy(name, xatol):
    f, (a, b) = UNIMODAL[name]
    want = optimize.minimize_scalar(f, bounds=(a, b), method="bounded", options={"xatol": xatol})
    x, fx = minimize_bounded(f, a, b, xatol=xatol)
    assert abs(x - float(want.x)) <= xatol
    assert fx == f(x)


@settings(max_examples=200, deadline=None)
@given(st.floats(-5, 5), st.floats(0.1, 10), st.floats(-3, 3), st.floats(0.1, 5))
def test_minimize_bounded_agrees_with_scipy_on_random_bowls(a, width, centre, k):
    f = lambda x: math.cosh(k * (x - centre)) + 0.1 * x  # noqa: E731
    b = a + width
    want = optimize.minimize_scalar(f, bounds=(a, b), method="bounded", options={"xatol": 1e-8})
    x, fx = minimize_bounded(f, a, b, xatol=1e-8)
    assert abs(x - float(want.x)) <= 1e-8


def test_minimize_bounded_stops_at_maxiter_and_checks_bounds():
    f = UNIMODAL["cosh"][0]
    want = optimize.minimize_scalar(
        f, bounds=(-5.0, 5.0), method="bounded", options={"xatol": 1e-12, "maxiter": 5}
    )
    assert want.nfev == 5
    x, fx = minimize_bounded(f, -5.0, 5.0, xatol=1e-12, maxiter=5)
    assert x == pytest.approx(want.x, rel=1e-12) and fx == pytest.approx(want.fun, rel=1e-12)
    with pytest.raises(ValueError):
        minimize_bounded(f, 1.0, 0.0)
    with pytest.raises(ValueError):
        minimize_bounded(f, 0.0, math.inf)
