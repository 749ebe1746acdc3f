"""Truth tests of relayid.fit's parts for mutation testing (issue 33: `scripts/mutation.py fit`):
each against an independent truth -- the analytic FOPDT/SOPDT/IPDT/FOIPDT responses, a Jacobian
by central differences, the Gauss-Newton covariance written out by hand, the paper's Eqs. 29-33,
``scipy.signal.lsim`` -- and fast (a few seconds in all: every mutant runs them)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from relayid._numerics.stats import t975
from relayid.errors import FitError
from relayid.fit import (
    fit_frequency,
    fit_output_error,
    fopdt_atv,
    model_freqresp,
    model_freqresp_jac,
    model_plant,
    output_error_data,
    simulate_output,
    sopdt_atv,
    step_and_impulse,
    structure_units,
)
from relayid.fit.uncertainty import (
    _covariance,
    _lag1_inflation,
    _uncertainty,
    param_interval,
    with_covariance,
)
from relayid.plant import Plant
from relayid.records import ModelFit

W = np.array([0.05, 0.13, 0.4, 1.1, 3.0])

CASES = [
    ("fopdt", [1.7, 8.0, 2.5]),
    ("sopdt", [-0.8, 9.0, 3.0, 1.5]),
    ("ipdt", [0.3, 4.0]),
    ("foipdt", [0.3, 6.0, 2.0]),
]


def _analytic(structure, x, w):
    s = 1j * w
    if structure == "fopdt":
        K, tau, D = x
        return K * np.exp(-D * s) / (tau * s + 1)
    if structure == "sopdt":
        K, t1, t2, D = x
        return K * np.exp(-D * s) / ((t1 * s + 1) * (t2 * s + 1))
    if structure == "ipdt":
        K, D = x
        return K * np.exp(-D * s) / s
    K, tau, D = x
    return K * np.exp(-D * s) / (s * (tau * s + 1))


@pytest.mark.parametrize(("structure", "x"), CASES)
def test_model_plant_and_freqresp_are_the_analytic_responses(structure, x):
    want = _analytic(structure, x, W)
    assert np.max(np.abs(model_freqresp(structure, np.array(x), W) - want)) <= 1e-13 * np.max(
        np.abs(want)
    )
    names = {"fopdt": "Kp tau D", "sopdt": "Kp tau1 tau2 D", "ipdt": "Kv D", "foipdt": "Kv tau D"}
    params = dict(zip(names[structure].split(), x, strict=True))
    plant = model_plant(structure, params)
    got = plant.freqresp(W)
    assert np.max(np.abs(got - want) / np.abs(want)) <= 1e-12
    assert plant.delay == pytest.approx(x[-1], rel=0, abs=0)


def test_model_plant_clips_negative_times_to_zero():
    p = model_plant("fopdt", {"Kp": 2.0, "tau": -1.0, "D": -0.5})
    assert p.delay == 0.0
    assert np.allclose(p.freqresp(W), 2.0, rtol=0, atol=1e-14)
    p = model_plant("sopdt", {"Kp": 2.0, "tau1": 4.0, "tau2": -1.0, "D": 1.0})
    assert np.allclose(p.freqresp(W), _analytic("fopdt", [2.0, 4.0, 1.0], W), rtol=1e-13, atol=0)
    p = model_plant("sopdt", {"Kp": 2.0, "tau1": -4.0, "tau2": 3.0, "D": 1.0})
    assert np.allclose(p.freqresp(W), _analytic("fopdt", [2.0, 3.0, 1.0], W), rtol=1e-13, atol=0)
    p = model_plant("foipdt", {"Kv": 0.5, "tau": -2.0, "D": 1.0})
    assert np.allclose(p.freqresp(W), _analytic("ipdt", [0.5, 1.0], W), rtol=1e-13, atol=0)


@pytest.mark.parametrize(("structure", "x"), CASES)
def test_model_freqresp_jacobian_is_the_central_difference(structure, x):
    J = model_freqresp_jac(structure, np.array(x), W)
    assert J.shape == (W.size, len(x))
    for i in range(len(x)):
        h = 1e-6 * abs(x[i])
        xp, xm = np.array(x, float), np.array(x, float)
        xp[i] += h
        xm[i] -= h
        fd = (_analytic(structure, xp, W) - _analytic(structure, xm, W)) / (2 * h)
        assert np.max(np.abs(fd - J[:, i])) <= 1e-7 * np.max(np.abs(J[:, i]))


def test_structure_units_are_named_per_structure():
    assert structure_units("fopdt", "K/%") == {"Kp": "K/%", "tau": "s", "D": "s"}
    assert structure_units("sopdt") == {"Kp": "y/u", "tau1": "s", "tau2": "s", "D": "s"}
    assert structure_units("ipdt", "m/%") == {"Kv": "m/%/s", "D": "s"}
    assert structure_units("foipdt") == {"Kv": "y/u/s", "tau": "s", "D": "s"}


def test_step_and_impulse_are_the_analytic_ones():
    a = np.array([-1.0, 0.0, 0.5, 3.0, 20.0])
    ap = np.maximum(a, 0.0)
    pos = a > 0
    want = {
        "fopdt": (
            [2.0, 4.0, 1.0],
            2.0 * (1 - np.exp(-ap / 4.0)),
            2.0 / 4.0 * np.exp(-ap / 4.0),
        ),
        "sopdt": (
            [1.5, 5.0, 2.0, 1.0],
            1.5 * (1 - (5.0 * np.exp(-ap / 5.0) - 2.0 * np.exp(-ap / 2.0)) / 3.0),
            1.5 * (np.exp(-ap / 5.0) - np.exp(-ap / 2.0)) / 3.0,
        ),
        # a double lag: S = K (1 - (1 + t/tau) e^{-t/tau}), g = K t/tau^2 e^{-t/tau}
        "sopdt2": (
            [1.5, 3.0, 3.0, 1.0],
            1.5 * (1 - (1 + ap / 3.0) * np.exp(-ap / 3.0)),
            1.5 * ap / 9.0 * np.exp(-ap / 3.0),
        ),
        "ipdt": ([0.7, 1.0], 0.7 * ap, 0.7 * np.ones_like(ap)),
        "foipdt": (
            [0.7, 3.0, 1.0],
            0.7 * (ap - 3.0 * (1 - np.exp(-ap / 3.0))),
            0.7 * (1 - np.exp(-ap / 3.0)),
        ),
    }
    # no lag: a step after the dead time, no impulse response but the delta
    want["fopdt0"] = ([2.0, 0.0, 1.0], 2.0 * np.ones_like(ap), np.zeros_like(ap))
    for key, (x, S, g) in want.items():
        structure = key.rstrip("20")
        S_got, g_got = step_and_impulse(structure, x, a)
        assert np.allclose(S_got, np.where(pos, S, 0.0), rtol=1e-9, atol=1e-12), key
        assert np.allclose(g_got, np.where(pos, g, 0.0), rtol=1e-9, atol=1e-12), key


# --- the paper's closed forms (Eqs. 29-33) ---


def test_fopdt_atv_is_eqs_29_and_30():
    Kp, Ku, wu = 2.0, 1.5, 0.3  # |Kp| Ku = 3
    fit = fopdt_atv(Kp, Ku, wu, D_observed=4.0, gain_unit="K/%")
    tau = math.sqrt(8.0) / 0.3
    D = (math.pi - math.atan(math.sqrt(8.0))) / 0.3
    assert fit.structure == "fopdt" and fit.method == "atv"
    assert fit.params == {
        "Kp": 2.0,
        "tau": pytest.approx(tau, rel=1e-15),
        "D": pytest.approx(D, rel=1e-15),
    }
    assert fit.units == {"Kp": "K/%", "tau": "s", "D": "s"}
    assert fit.checks["D_calculated"] == pytest.approx(D, rel=1e-15)
    assert fit.checks["D_observed"] == 4.0
    assert fit.checks["D_ratio"] == pytest.approx(D / 4.0, rel=1e-15)
    # a negative gain: the magnitude alone enters
    neg = fopdt_atv(-2.0, Ku, wu)
    assert neg.params["tau"] == pytest.approx(tau, rel=1e-15)
    assert neg.params["Kp"] == -2.0
    assert "D_ratio" not in neg.checks and neg.checks["D_observed"] is None
    for bad in (0.0, -1.0, math.nan):
        assert "D_ratio" not in fopdt_atv(Kp, Ku, wu, D_observed=bad).checks
    assert fopdt_atv(Kp, Ku, wu, D_observed=0.5).checks["D_ratio"] == pytest.approx(D / 0.5)


@pytest.mark.parametrize(
    ("Kp", "Ku", "wu"),
    [(0.5, 2.0, 0.3), (0.4, 2.0, 0.3), (1.0, math.inf, 0.3), (1.0, 2.0, 0.0), (1.0, 2.0, -1.0)],
)
def test_fopdt_atv_refuses_what_eq_29_cannot_solve(Kp, Ku, wu):
    with pytest.raises(FitError, match="FOPDT"):
        fopdt_atv(Kp, Ku, wu)


def test_fopdt_atv_just_above_one_is_a_tiny_lag():
    fit = fopdt_atv(1.0, 1.0 + 1e-9, 1.0)
    assert 0 < fit.params["tau"] < 1e-4


def test_sopdt_atv_is_eqs_32_and_33_on_the_true_plant():
    # (the last two: a long dead time, wu D > pi - 1, alpha + beta under 1 rad)
    cases = (
        (1.0, 10.0, 4.0, 2.0),
        (-2.0, 6.0, 6.0, 1.0),
        (1.5, 30.0, 0.5, 3.0),
        (1.0, 2.0, 1.0, 10.0),
        (1.0, 3.0, 0.5, 6.0),
    )
    for K, t1, t2, D in cases:
        plant = Plant.sopdt(abs(K), t1, t2, D)
        Ku, wu = plant.ultimate()
        fit = sopdt_atv(K, Ku, wu, D, gain_unit="K/%")
        assert (fit.structure, fit.method) == ("sopdt", "atv")
        assert fit.params["Kp"] == K
        assert fit.params["tau1"] == pytest.approx(t1, rel=1e-6)
        assert fit.params["tau2"] == pytest.approx(t2, rel=1e-6)
        assert fit.params["D"] == D
        assert fit.units == {"Kp": "K/%", "tau1": "s", "tau2": "s", "D": "s"}
        assert fit.checks == {"D_observed": D}
    # one lag: tau2 = 0 is the edge beta = 0
    Ku, wu = Plant.fopdt(1.0, 5.0, 1.0).ultimate()
    fit = sopdt_atv(1.0, Ku, wu, 1.0)
    assert fit.params["tau1"] == pytest.approx(5.0, rel=1e-6)
    assert abs(fit.params["tau2"]) <= 1e-6


@pytest.mark.parametrize(
    ("Kp", "Ku", "wu", "D", "why"),
    [
        (1.0, 3.0, 0.5, 2 * math.pi, "no phase"),  # wu D > pi
        (1.0, 3.0, 0.5, 0.0, "no phase"),  # wu D = 0: alpha + beta = pi
        (1.0, 3.0, 0.5, -1.0, "not usable"),
        (1.0, 3.0, 0.5, math.nan, "not usable"),
        (1.0, 3.0, 0.0, 1.0, "not usable"),
        (1.0, 3.0, -0.5, 1.0, "not usable"),
        (math.inf, 3.0, 0.5, 1.0, "not usable"),
        (0.0, 3.0, 0.5, 1.0, "not usable"),  # no gain (was a ZeroDivisionError)
        (1.0, 0.5, 0.5, 1.0, "no real solution"),  # c = 2/g - cos(s) > 1
        (1.0, 1.0, 0.5, 6.0, "no real solution"),  # s small: c > 1
    ],
)
def test_sopdt_atv_refuses_what_eqs_32_33_cannot_solve(Kp, Ku, wu, D, why):
    with pytest.raises(FitError, match=f"SOPDT.*{why}"):
        sopdt_atv(Kp, Ku, wu, D)


def test_sopdt_atv_takes_equal_lags_at_rounding_and_refuses_past_it():
    # a double pole tau1 = tau2 = tau: alpha = beta = atan(wu tau), cos(alpha - beta) = 1 exactly
    # in theory; computed from the true plant's Ku and wu it came out 1 + 2.2e-16 (refused)
    for tau, D in ((6.0, 1.0), (2.0, 0.3), (40.0, 7.0)):
        Ku, wu = Plant.sopdt(1.0, tau, tau, D).ultimate()
        fit = sopdt_atv(1.0, Ku, wu, D)
        # the double root: tau1, tau2 split by sqrt of the rounding, about 1e-8 relative
        assert fit.params["tau1"] == pytest.approx(tau, rel=1e-6)
        assert fit.params["tau2"] == pytest.approx(tau, rel=1e-6)
    # cos(alpha - beta) 1e-9 over 1 is no rounding: refused (wu = 0.5, D = 1: s = pi - 0.5)
    s = math.pi - 0.5
    for over in (1e-9, 1e-6, 0.5):
        with pytest.raises(FitError, match="no real solution"):
            sopdt_atv(1.0, 2.0 / (1.0 + over + math.cos(s)), 0.5, 1.0)
    # exactly at the edge: alpha = beta = s / 2, tau1 = tau2 = tan(s / 2) / wu
    fit = sopdt_atv(1.0, 2.0 / (1.0 + math.cos(s)), 0.5, 1.0)
    assert fit.params["tau1"] == pytest.approx(math.tan(s / 2) / 0.5, rel=1e-6)
    assert fit.params["tau2"] == pytest.approx(math.tan(s / 2) / 0.5, rel=1e-6)


# --- the uncertainty of a least-squares fit ---


def test_param_interval_is_symmetric_for_a_gain_and_logarithmic_for_a_time():
    assert param_interval("Kp", 2.0, 0.1, 2.0) == (
        pytest.approx(1.8, abs=1e-15),
        pytest.approx(2.2, abs=1e-15),
    )
    assert param_interval("Kv", -2.0, 0.1, 2.0) == (pytest.approx(-2.2), pytest.approx(-1.8))
    for name in ("tau", "tau1", "tau2", "D"):
        lo, hi = param_interval(name, 2.0, 0.1, 2.0)
        assert lo == pytest.approx(2.0 / math.exp(0.1), rel=1e-14)
        assert hi == pytest.approx(2.0 * math.exp(0.1), rel=1e-14)
    # a dead time at its bound 0: from 0, never below
    assert param_interval("D", 0.0, 0.5, 2.0) == (0.0, 1.0)
    assert param_interval("tau", -1.0, 0.5, 2.0) == (0.0, 1.0)


def test_covariance_is_s2_times_the_inverse_normal_matrix():
    rng = np.random.default_rng(5)
    J = rng.normal(size=(40, 3))
    r = rng.normal(size=40)
    want = np.linalg.inv(J.T @ J) * (float(r @ r) / 37)
    assert np.allclose(_covariance(J, float(r @ r), 37), want, rtol=1e-12, atol=0)
    assert np.all(np.isnan(_covariance(J, 1.0, 0)))
    # lag-1 inflation written out
    e = np.cumsum(rng.normal(size=40)) * 0.1 + rng.normal(size=40)
    d = e - e.mean()
    rho = float(d[1:] @ d[:-1]) / float(d @ d)
    assert 0 < rho < 0.99
    got = _covariance(J, float(r @ r), 37, e)
    assert np.allclose(got, want * (1 + rho) / (1 - rho), rtol=1e-12, atol=0)


def test_lag1_inflation_is_clipped_to_zero_and_099():
    assert _lag1_inflation(np.array([1.0, -1.0])) == 1.0
    assert _lag1_inflation(np.array([1.0, -1.0, 1.0, -1.0, 1.0])) == 1.0  # rho < 0: 0
    assert _lag1_inflation(np.zeros(10)) == 1.0  # no variance: rho 0
    smooth = np.linspace(0.0, 1.0, 10000) ** 2
    assert _lag1_inflation(smooth) == pytest.approx(1.99 / 0.01, rel=1e-12)
    x = np.array([0.0, 1.0, 3.0, 2.0, 0.5])
    d = x - x.mean()
    rho = float(d[1:] @ d[:-1]) / float(d @ d)
    assert rho > 0
    assert _lag1_inflation(x) == pytest.approx((1 + rho) / (1 - rho), rel=1e-14)


def test_uncertainty_orders_the_sopdt_lags_and_takes_t_on_the_dof():
    x = np.array([1.2, 2.0, 7.0, 1.0])  # tau2 > tau1: swapped
    cov = np.diag([0.01, 0.04, 0.09, 0.16])
    cov[1, 2] = cov[2, 1] = 0.02
    u = _uncertainty("sopdt", x, cov, 12)
    q = t975(12)
    assert u.stderr == pytest.approx({"Kp": 0.1, "tau1": 0.3, "tau2": 0.2, "D": 0.4}, rel=1e-14)
    assert u.ci95["Kp"] == pytest.approx((1.2 - 0.1 * q, 1.2 + 0.1 * q), rel=1e-14)
    assert u.ci95["tau1"] == pytest.approx(
        (7.0 / math.exp(q * 0.3 / 7), 7.0 * math.exp(q * 0.3 / 7))
    )
    assert u.covariance[1] == pytest.approx((0.0, 0.09, 0.02, 0.0))
    assert u.covariance[2] == pytest.approx((0.0, 0.02, 0.04, 0.0))
    same = _uncertainty("sopdt", np.array([1.2, 7.0, 2.0, 1.0]), cov, 12)
    assert same.stderr["tau1"] == pytest.approx(0.2)
    for bad_cov, dof in ((cov, 0), (cov * np.nan, 5), (None, 5)):
        assert _uncertainty("sopdt", x, bad_cov, dof).stderr is None
    # a tiny negative diagonal (rounding): a zero standard error
    neg = _uncertainty("fopdt", np.array([1.0, 2.0, 3.0]), np.diag([-1e-20, 0.04, 0.09]), 3)
    assert neg.stderr["Kp"] == 0.0


def test_with_covariance_takes_t_on_the_fits_own_dof():
    fit = ModelFit(
        "fopdt",
        "output-error",
        {"Kp": 2.0, "tau": 5.0, "D": 1.0},
        structure_units("fopdt"),
        {"Kp": 0.0, "tau": 0.0, "D": 0.0},
        {"n_samples": 13, "n_params": 3},
    )
    cov = np.diag([0.04, 0.25, 0.01])
    got = with_covariance(fit, cov, note="joint")
    q = t975(10)
    assert got.stderr == pytest.approx({"Kp": 0.2, "tau": 0.5, "D": 0.1}, rel=1e-14)
    assert got.ci95["Kp"] == pytest.approx((2.0 - 0.2 * q, 2.0 + 0.2 * q), rel=1e-14)
    assert got.ci95["D"] == pytest.approx((1.0 / math.exp(0.1 * q), math.exp(0.1 * q)), rel=1e-14)
    assert got.fit_quality["covariance"] == "joint"
    assert got.covariance == ((0.04, 0.0, 0.0), (0.0, 0.25, 0.0), (0.0, 0.0, 0.01))
    plain = with_covariance(fit, cov)
    assert "covariance" not in plain.fit_quality
    one = with_covariance(ModelFit("fopdt", "x", fit.params, fit.units, fit.stderr, {}), cov)
    assert one.ci95["Kp"] == pytest.approx((2.0 - 0.2 * t975(1), 2.0 + 0.2 * t975(1)))


# --- the frequency fit ---


def _points(structure, x, n=3):
    """The exact odd harmonics of a relay test at the true ultimate frequency."""
    names = structure_units(structure)
    plant = model_plant(structure, dict(zip(names, np.abs(x), strict=True)))
    wu = plant.ultimate()[1]
    w = wu * np.arange(1, n + 1)  # a biased relay's: odd and even
    return w, _analytic(structure, x, w)


@pytest.mark.parametrize(
    ("structure", "x"), [*CASES, ("ipdt", [-0.3, 4.0]), ("foipdt", [-0.3, 6.0, 2.0])]
)
def test_frequency_fit_of_exact_points_is_the_true_plant(structure, x):
    w, G = _points(structure, x)
    kp = x[0] if structure in ("fopdt", "sopdt") else None
    for Kp in (kp, None):
        fit = fit_frequency(structure, w, G, np.zeros(w.size), Kp=Kp, gain_unit="K/%")
        got = list(fit.params.values())
        want = list(x)
        if structure == "sopdt" and want[2] > want[1]:
            want[1], want[2] = want[2], want[1]
        assert np.allclose(got, want, rtol=1e-8, atol=1e-9), (structure, Kp, got)
        assert fit.method == "frequency"
        assert fit.units == structure_units(structure, "K/%")
        assert fit.fit_quality["n_points"] == 3
        assert fit.fit_quality["uses_Kp"] is (Kp is not None)
        assert fit.fit_quality["max_rel_error"] <= 1e-8
        assert fit.fit_quality["weighted_rms"] <= 1e-6


def test_frequency_fit_covariance_is_the_hand_computed_gauss_newton_one():
    x = np.array([1.7, 8.0, 2.5])
    w, G = _points("fopdt", x, 4)
    rng = np.random.default_rng(2)
    se = np.full(w.size, 0.004)
    Gn = G + 0.004 * (rng.normal(size=w.size) + 1j * rng.normal(size=w.size))
    fit = fit_frequency("fopdt", w, Gn, se, Kp=1.75, Kp_stderr=0.02, rel_floor=0.005)
    xf = np.array([fit.params[k] for k in ("Kp", "tau", "D")])
    sig = np.sqrt(se**2 + (0.005 * np.max(np.abs(Gn))) ** 2)
    s0 = math.hypot(0.02, 0.005 * 1.75)
    d = (_analytic("fopdt", xf, w) - Gn) / sig
    r = np.r_[d.real, d.imag, (xf[0] - 1.75) / s0]
    Jc = model_freqresp_jac("fopdt", xf, w) / sig[:, None]
    J = np.vstack([Jc.real, Jc.imag, [1.0 / s0, 0.0, 0.0]])
    # the optimum: the gradient J^T r vanishes
    assert np.max(np.abs(J.T @ r)) <= 1e-7 * np.linalg.norm(r) * np.max(np.abs(J))
    dof = r.size - 3
    cov = np.linalg.inv(J.T @ J) * float(r @ r) / dof
    assert np.allclose(np.array(fit.covariance), cov, rtol=1e-6, atol=0)
    assert fit.fit_quality["weighted_rms"] == pytest.approx(
        math.sqrt(float(r @ r) / r.size), rel=1e-9
    )
    want_rel = np.max(np.abs(_analytic("fopdt", xf, w) - Gn) / np.abs(Gn))
    assert fit.fit_quality["max_rel_error"] == pytest.approx(want_rel, rel=1e-6)
    q = t975(dof)
    e = math.sqrt(cov[0, 0])
    assert fit.ci95["Kp"] == pytest.approx((xf[0] - q * e, xf[0] + q * e), rel=1e-6)


def test_frequency_fit_weights_the_dc_gain_by_its_stderr():
    x = [1.7, 8.0, 2.5]
    w, G = _points("fopdt", x, 2)
    # a Kp 10 % off: with a tight stderr it pulls the fit's gain, with a loose one it does not
    tight = fit_frequency("fopdt", w, G, np.zeros(2), Kp=1.87, Kp_stderr=1e-6)
    loose = fit_frequency("fopdt", w, G, np.zeros(2), Kp=1.87, Kp_stderr=1e3)
    assert 1.86 <= tight.params["Kp"] <= 1.87
    assert abs(loose.params["Kp"] - 1.7) <= 1e-6
    # no stderr: the DC row's sigma is the floor alone, 1 % of |Kp| (weighted rms written out)
    bare = fit_frequency("fopdt", w, G, np.zeros(2), Kp=1.87)
    xf = np.array(list(bare.params.values()))
    d = (_analytic("fopdt", xf, w) - G) / (0.01 * np.max(np.abs(G)))
    r = np.r_[d.real, d.imag, (xf[0] - 1.87) / (0.01 * 1.87)]
    assert bare.fit_quality["weighted_rms"] == pytest.approx(math.sqrt(r @ r / 5), rel=1e-9)
    assert 1.7 < bare.params["Kp"] < 1.87


def test_frequency_fit_of_exact_points_without_a_floor_is_the_true_plant():
    # rel_floor 0 and no stderr: every sigma 0, taken as 1e-12 (not a division by zero)
    x = [1.7, 8.0, 2.5]
    w, G = _points("fopdt", x)
    fit = fit_frequency("fopdt", w, G, np.zeros(3), rel_floor=0.0)
    assert list(fit.params.values()) == pytest.approx(x, rel=1e-9)


def test_frequency_fit_keeps_the_dead_time_on_its_bound_zero():
    """Points that lag less than any first-order lag (a lead-lag): the least squares over
    ``D >= 0`` end on the face ``D = 0``, whose optimum is the two-parameter lag's, fitted
    here by scipy unbounded (the unbounded FOPDT would take D = -1.57)."""
    from scipy.optimize import least_squares

    w = np.array([0.1, 0.2, 0.3])
    s = 1j * w
    G = 1.5 * (1 + 2 * s) / (1 + 8 * s)
    sig = 0.01 * np.max(np.abs(G))

    def lag(x):
        d = (x[0] / (1 + x[1] * s) - G) / sig
        return np.r_[d.real, d.imag]

    want = least_squares(lag, [1.5, 6.0], xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    for st in ({"Kp": 1.5, "tau": 6.0, "D": 0.5}, {"Kp": 1.0, "tau": 2.0, "D": 3.0}):
        fit = fit_frequency("fopdt", w, G, np.zeros(3), start=st)
        assert 0.0 <= fit.params["D"] <= 1e-9
        assert [fit.params["Kp"], fit.params["tau"]] == pytest.approx(want, rel=1e-6)


def test_frequency_fit_warm_start_and_its_refusals():
    x = [1.7, 8.0, 2.5]
    w, G = _points("fopdt", x)
    warm = fit_frequency("fopdt", w, G, np.zeros(3), start={"Kp": 1.5, "tau": 6.0, "D": 2.0})
    assert np.allclose(list(warm.params.values()), x, rtol=1e-8)
    # a warm start near the truth: odd harmonics off the crossover without Kp, from which the
    # fundamental's start finds the alias -Kp, D + pi/w1
    wo = 0.2 * np.array([1.0, 3.0, 5.0])
    Go = _analytic("fopdt", x, wo)
    alias = fit_frequency("fopdt", wo, Go, np.zeros(3))
    assert alias.params["Kp"] == pytest.approx(-1.7, rel=1e-8)
    near = fit_frequency("fopdt", wo, Go, np.zeros(3), start={"Kp": 1.6, "tau": 7.0, "D": 2.2})
    assert np.allclose(list(near.params.values()), x, rtol=1e-8)
    # no floor: weights from the standard errors alone, the DC gain's too
    nf = fit_frequency("fopdt", w, G, np.full(3, 1e-3), Kp=1.7, Kp_stderr=1e-3, rel_floor=0.0)
    assert np.allclose(list(nf.params.values()), x, rtol=1e-8)
    nf0 = fit_frequency("fopdt", w, G, np.full(3, 1e-3), Kp=1.7, rel_floor=0.0)
    assert np.allclose(list(nf0.params.values()), x, rtol=1e-8)
    with pytest.raises(FitError, match="no point"):
        fit_frequency("fopdt", w[:0], G[:0], np.zeros(0))
    # one point: 2 equations for 3 parameters (3 with the DC gain: enough)
    with pytest.raises(FitError, match="2 equations for 3"):
        fit_frequency("fopdt", w[:1], G[:1], np.zeros(1))
    with pytest.raises(FitError, match="3 equations for 4"):
        fit_frequency("sopdt", w[:1], G[:1], np.zeros(1), Kp=1.7)
    one = fit_frequency("fopdt", w[:1], G[:1], np.zeros(1), Kp=1.7)
    assert one.stderr == {"Kp": pytest.approx(math.nan, nan_ok=True)} | {
        k: pytest.approx(math.nan, nan_ok=True) for k in ("tau", "D")
    }
    assert np.allclose(list(one.params.values()), x, rtol=1e-6)


# --- simulation on a zero-order hold and the output-error fits ---


def _grid_log(n=400, Ts=0.5, seed=0):
    rng = np.random.default_rng(seed)
    t = Ts * np.arange(n)
    u = 50.0 + np.where(rng.random(n) < 0.5, 2.0, -2.0)
    u[:4] = 50.0
    return t, u


def _lsim(structure, x, t, u, u0, fine=10):
    """``y - y0`` by scipy.signal.lsim on a grid ``fine`` times finer (the held input held on
    it too), the dead time a whole number of fine steps."""
    from scipy.signal import lsim

    plant = model_plant(structure, dict(zip(structure_units(structure), x, strict=True)))
    Ts = t[1] - t[0]
    h = Ts / fine
    tf = h * np.arange(t.size * fine)
    uf = np.repeat(u - u0, fine)
    d = int(round(plant.delay / h))
    assert abs(d * h - plant.delay) < 1e-12
    uf = np.r_[np.zeros(d), uf[: uf.size - d]]
    _, yf, _ = lsim((np.array(plant.num) * plant.gain, plant.den), uf, tf, interp=False)
    return yf[::fine]


@pytest.mark.parametrize(
    ("structure", "x"),
    [
        ("fopdt", [1.7, 8.0, 2.55]),
        ("sopdt", [0.8, 9.0, 3.0, 1.05]),
        ("sopdt", [0.8, 4.0, 4.0, 1.3]),  # a double pole (t e^-t/tau), a fractional delay
        ("foipdt", [0.03, 6.0, 0.25]),
        ("fopdt", [1.7, 0.8, 1.3]),  # a lag under 1 s (and 2 samples)
        ("sopdt", [0.8, 0.9, 0.3, 0.7]),
    ],
)
def test_simulate_output_on_the_grid_is_lsim(structure, x):
    t, u = _grid_log()
    data = output_error_data(t, u, t, np.zeros(t.size), u0=50.0, y0=0.0, start=0.0, end=t[-1])
    assert data.events is None and data.Ts == 0.5 and data.idx is not None
    want = _lsim(structure, x, t, u, 50.0)
    scale = np.max(np.abs(want))
    got = simulate_output((structure, np.array(x)), data)
    assert np.max(np.abs(got - want)) <= 1e-10 * scale
    plant = model_plant(structure, dict(zip(structure_units(structure), x, strict=True)))
    got_p = simulate_output(plant, data)
    assert np.max(np.abs(got_p - want)) <= 1e-9 * scale


def test_simulate_output_at_instants_off_the_grid_interpolates_or_runs_events():
    x = [1.7, 8.0, 2.5]
    t, u = _grid_log()
    # y on a grid of its own, between u's samples: simulated exactly from u's changes
    ty = t[:-1] + 0.2
    data = output_error_data(t, u, ty, np.zeros(ty.size), u0=50.0, y0=0.0, start=0.0, end=t[-1])
    assert data.events is not None and data.weight is None  # uniform: no weights
    fine = _lsim("fopdt", x, np.arange(0, t[-1] + 0.5, 0.1), np.repeat(u, 5), 50.0, fine=1)
    want = np.interp(ty, np.arange(fine.size) * 0.1, fine)
    got = simulate_output(("fopdt", np.array(x)), data)
    assert np.max(np.abs(got - want)) <= 1e-9 * np.max(np.abs(want))
    with pytest.raises(FitError, match="irregular"):
        simulate_output(model_plant("fopdt", {"Kp": 1.0, "tau": 1.0, "D": 0.0}), data)
    # data on u's grid without indices (as a caller may build it): the grid's response
    # interpolated linearly at ty
    from relayid.fit import OutputErrorData

    grid = OutputErrorData(0.5, 0.0, u - 50.0, ty, np.zeros(ty.size), None, 1.0)
    on_grid = _lsim("fopdt", x, t, u, 50.0)
    got = simulate_output(("fopdt", np.array(x)), grid)
    assert np.max(np.abs(got - np.interp(ty, t, on_grid))) <= 1e-10 * np.max(np.abs(on_grid))


def test_four_regular_samples_of_u_are_simulated_on_their_grid():
    t = 0.5 * np.arange(4)
    u = np.array([50.0, 52.0, 52.0, 48.0])
    data = output_error_data(t, u, t, np.zeros(4), u0=50.0, y0=0.0, start=0.0, end=t[-1])
    assert data.events is None and np.array_equal(data.idx, np.arange(4))
    x = [1.7, 2.0, 0.25]
    plant = model_plant("fopdt", dict(zip(("Kp", "tau", "D"), x, strict=True)))
    want = _lsim("fopdt", x, t, u, 50.0)
    assert np.max(np.abs(simulate_output(plant, data) - want)) <= 1e-9 * np.max(np.abs(want))


def _relay_log(structure, x, Ts=0.5, n=600, u0=50.0, y0=20.0, offset=0.0):
    """A relay-like u (switching every 14-22 samples) and the model's exact y on u's grid."""
    rng = np.random.default_rng(3)
    t = Ts * np.arange(n)
    u = np.full(n, u0)
    k, s = 6, 1.0
    while k < n:
        m = int(rng.integers(14, 23))
        u[k : k + m] = u0 + 2.0 * s
        s = -s
        k += m
    y = y0 + offset + _lsim(structure, x, t, u, u0)
    return t, u, y


@pytest.mark.parametrize(
    ("structure", "x", "start"),
    [
        ("fopdt", [1.7, 8.0, 2.55], {"Kp": 1.5, "tau": 7.0, "D": 2.0}),
        ("sopdt", [0.8, 9.0, 3.0, 1.05], {"Kp": 0.9, "tau1": 8.0, "tau2": 2.0, "D": 1.5}),
    ],
)
def test_output_error_fit_of_a_noise_free_relay_log_is_the_true_plant(structure, x, start):
    t, u, y = _relay_log(structure, x)
    data = output_error_data(t, u, t, y, u0=50.0, y0=20.0, start=0.0, end=t[-1])
    assert data.events is not None  # u changes seldom: simulated from its changes
    fit = fit_output_error(structure, data, start, gain_unit="K/%", resolution=0.01)
    assert np.allclose(list(fit.params.values()), x, rtol=1e-9, atol=0), fit.params
    q = fit.fit_quality
    assert q["n_samples"] == t.size and q["n_params"] == len(x) and q["converged"] is True
    assert q["rms"] <= 1e-9 * data.scale
    # the resolution floors the information criteria's variance
    n, p = t.size, len(x)
    assert q["aic"] == pytest.approx(n * math.log(1e-4) + 2 * p, rel=1e-12)
    assert q["bic"] == pytest.approx(n * math.log(1e-4) + p * math.log(n), rel=1e-12)
    assert fit.units == structure_units(structure, "K/%")


def _fd_jac(data, xf):
    """The FOPDT's d y/d x by central differences of simulate_output."""
    J = np.empty((data.n, xf.size))
    for i in range(xf.size):
        h = 1e-6 * xf[i]
        xp, xm = xf.copy(), xf.copy()
        xp[i] += h
        xm[i] -= h
        J[:, i] = simulate_output(("fopdt", xp), data) - simulate_output(("fopdt", xm), data)
        J[:, i] /= 2 * h
    return J


def test_output_error_fit_on_the_grid_and_its_quality_figures():
    x = [1.7, 8.0, 2.55]
    t, u = _grid_log(n=300)
    rng = np.random.default_rng(9)
    e = 0.01 * rng.normal(size=t.size)
    y = 20.0 + _lsim("fopdt", x, t, u, 50.0) + e
    data = output_error_data(t, u, t, y, u0=50.0, y0=20.0, start=0.0, end=t[-1])
    assert data.events is None and data.weight is None
    # (from 1.5, 7, 2 this grid fit stops after 5 evaluations at Kp 1.713, D 2.495: a start
    # near the truth, as the frequency fit gives the pipeline)
    fit = fit_output_error("fopdt", data, {"Kp": 1.68, "tau": 8.2, "D": 2.6})
    xf = np.array(list(fit.params.values()))
    r = simulate_output(("fopdt", xf), data) - data.y
    n, p = t.size, 3
    ssr = float(r @ r)
    q = fit.fit_quality
    assert q["rms"] == pytest.approx(math.sqrt(ssr / n), rel=1e-9)
    assert q["nrmse"] == pytest.approx(math.sqrt(ssr / n) / data.scale, rel=1e-9)
    assert q["fit_percent"] == pytest.approx(100 * (1 - math.sqrt(ssr / n) / data.scale), rel=1e-9)
    assert q["aic"] == pytest.approx(n * math.log(ssr / n) + 2 * p, rel=1e-9)
    assert q["bic"] == pytest.approx(n * math.log(ssr / n) + p * math.log(n), rel=1e-9)
    # the covariance: s^2 (J^T J)^-1, J by central differences, s^2 inflated for lag-1
    J = _fd_jac(data, xf)
    cov = np.linalg.inv(J.T @ J) * ssr / (n - p) * _lag1_inflation(r / data.scale)
    assert np.allclose(np.array(fit.covariance), cov, rtol=1e-3, atol=0)
    # the truth within 3 standard errors; the intervals t975(n - p) standard errors each side
    q95 = t975(n - p)
    for k, v in zip(fit.params, x, strict=True):
        assert abs(fit.params[k] - v) <= 3 * fit.stderr[k]
        lo, hi = fit.ci95[k]
        assert lo < fit.params[k] < hi
        assert hi - lo == pytest.approx(2 * q95 * fit.stderr[k], rel=1e-3)


def test_output_error_fit_offset_and_the_baseline_error():
    x = [1.7, 8.0, 2.55]
    t, u, y = _relay_log("fopdt", x, offset=0.37)
    data = output_error_data(t, u, t, y, u0=50.0, y0=20.0, start=0.0, end=t[-1])
    start = {"Kp": 1.5, "tau": 7.0, "D": 2.0}
    fit = fit_output_error("fopdt", data, start, fit_offset=True)
    assert np.allclose(list(fit.params.values()), x, rtol=1e-8)
    assert fit.fit_quality["y_offset"] == pytest.approx(0.37, rel=1e-8)
    assert fit.fit_quality["n_params"] == 4
    # y0's own error adds g g^T s0^2, g = -(J^T J)^-1 J^T 1
    rng = np.random.default_rng(4)
    _, _, y = _relay_log("fopdt", x)
    y = y + 0.01 * rng.normal(size=y.size)
    data = output_error_data(t, u, t, y, u0=50.0, y0=20.0, start=0.0, end=t[-1])
    a = fit_output_error("fopdt", data, start)
    b = fit_output_error("fopdt", data, start, y0_stderr=0.05)
    assert a.params == b.params
    xf = np.array(list(a.params.values()))
    J = _fd_jac(data, xf)
    g = -np.linalg.solve(J.T @ J, J.T @ np.ones(t.size))
    diff = np.array(b.covariance) - np.array(a.covariance)
    assert np.allclose(diff, 0.05**2 * np.outer(g, g), rtol=1e-4, atol=0)


def test_output_error_data_windows_decimates_and_weights():
    t, u = _grid_log(n=400)
    y = np.arange(t.size, dtype=float)
    data = output_error_data(
        t, u, t, y, u0=50.0, y0=1.0, start=10.0, end=150.0, fit_from=20.0, max_samples=50
    )
    assert data.t0 == 10.0 and data.Ts == 0.5
    assert data.v.size == 281 and np.array_equal(data.v, u[20:301] - 50.0)
    step = math.ceil((300 - 40 + 1) / 50)
    assert np.array_equal(data.ty, t[40:301:step])
    assert np.array_equal(data.y, y[40:301:step] - 1.0)
    assert data.n == data.y.size <= 50
    assert np.array_equal(data.idx, np.arange(20, 281, step))
    assert data.scale == pytest.approx(float(np.std(data.y)), rel=1e-14)
    # an irregular y: weighted by the time each sample stands for (mean 1)
    ty = np.sort(np.r_[np.linspace(0, 100, 30), np.linspace(100.5, 199, 200)])
    ev = output_error_data(t, u, ty, np.sin(ty), u0=50.0, y0=0.0, start=0.0, end=199.0)
    d = np.diff(ev.ty)
    w = 0.5 * (np.r_[d[0], d] + np.r_[d, d[-1]])
    assert np.allclose(ev.weight, w / w.mean(), rtol=1e-14, atol=0)
    assert ev.events is not None and ev.v.size == 0
    from relayid.fit.oe_data import _time_weights

    assert np.allclose(_time_weights(np.array([0.0, 1.0, 3.0])), [2 / 3, 1.0, 4 / 3])
    assert _time_weights(np.array([0.0, 1.0])) is None
    assert np.array_equal(ev.events.t, t[np.flatnonzero(np.diff(np.r_[50.0, u[:399]]))])
    # refusals
    with pytest.raises(FitError, match="u in the fit window"):
        output_error_data(t, u, t, y, u0=50.0, y0=0.0, start=10.0, end=11.0)
    with pytest.raises(FitError, match="y in the fit window"):
        output_error_data(t, u, t[:3], y[:3], u0=50.0, y0=0.0, start=0.0, end=100.0)
    flat = np.full(t.size, 50.0)
    with pytest.raises(FitError, match="does not change"):
        output_error_data(t, flat, ty, np.sin(ty), u0=50.0, y0=0.0, start=0.0, end=199.0)


# --- the frequency fit's starts, the closed-form filter and the forward differences ---


def test_the_starts_are_the_atv_formulas_on_the_exact_fundamental():
    from relayid.fit.frequency import _start_points

    w = np.array([0.2, 0.4, 0.6])
    for x in ([1.7, 8.0, 2.5], [-1.7, 8.0, 2.5]):
        G = _analytic("fopdt", x, 2 * w)  # a lag of 130 deg at 0.4 rad/s
        for kp in (x[0], None, 0.25 * x[0]):  # given; from two points; under |G1|: two points
            (got,) = _start_points("fopdt", 2 * w, G, kp)
            assert np.allclose(got, x, rtol=1e-12, atol=0), (x, kp, got)
    # one point and no usable Kp: three times the fundamental's modulus, of the sign that
    # a lag of about 180 deg gives
    for x in ([1.7, 8.0, 2.5], [-1.7, 8.0, 2.5]):
        G = _analytic("fopdt", x, w[:1] * 4)
        (got,) = _start_points("fopdt", w[:1] * 4, G, None)
        assert got[0] == pytest.approx(math.copysign(3.0 * abs(G[0]), x[0]), rel=1e-14)
        r = 3.0
        tau = math.sqrt(r * r - 1) / 0.8
        ph = math.atan2((G[0] * np.sign(x[0])).imag, (G[0] * np.sign(x[0])).real)
        ph = ph - 2 * math.pi if ph > 0 else ph
        assert got[1] == pytest.approx(tau, rel=1e-14)
        assert got[2] == pytest.approx(max((-ph - math.atan(tau * 0.8)) / 0.8, 0.0), abs=1e-14)
    # the SOPDT: three ratios tau2/tau1; the true one (0.3) is its start exactly
    for K in (1.2, -1.2):
        x = [K, 10.0, 3.0, 1.5]
        starts = _start_points("sopdt", w, _analytic("sopdt", x, w), K)
        assert len(starts) == 3
        assert np.allclose(starts[1], x, rtol=1e-10, atol=0)
        for q, s in zip((0.05, 0.3, 1.0), starts, strict=True):
            assert s[0] == K and s[2] == pytest.approx(q * s[1], rel=1e-14)
            assert abs(_analytic("sopdt", s, w[:1])[0]) == pytest.approx(
                abs(K) / abs(K / _analytic("sopdt", x, w[:1])[0]), rel=1e-10
            )
    # the integrating: Kv and D exact; the FOIPDT's second start gives half the lag's phase
    # to the lag (atan(w tau) = w D: exact)
    for Kv in (0.3, -0.3):
        (got,) = _start_points("ipdt", w, _analytic("ipdt", [Kv, 4.0], w), None)
        assert np.allclose(got, [Kv, 4.0], rtol=1e-12, atol=0)
        tau = math.tan(0.2 * 2.0) / 0.2
        x = [Kv, tau, 2.0]
        starts = _start_points("foipdt", w, _analytic("foipdt", x, w), None)
        assert len(starts) == 2
        assert np.allclose(starts[1], x, rtol=1e-12, atol=0)
        t0 = math.tan(0.1 * (0.2 * 2.0 + math.atan(0.2 * tau))) / 0.2
        assert starts[0][1] == pytest.approx(t0, rel=1e-12)


def test_unwrapped_phase_lies_in_minus_two_pi_to_zero():
    from relayid.fit.frequency import _unwrapped_phase

    assert _unwrapped_phase(complex(1.0, 0.0)) == 0.0
    assert _unwrapped_phase(complex(0.0, 1.0)) == pytest.approx(-1.5 * math.pi, rel=1e-15)
    assert _unwrapped_phase(complex(0.0, -1.0)) == pytest.approx(-0.5 * math.pi, rel=1e-15)
    assert _unwrapped_phase(complex(-1.0, 1e-300)) == pytest.approx(-math.pi, rel=1e-15)
    # a small positive angle (0.5 rad) is a lag of 2 pi - 0.5
    z = complex(math.cos(0.5), math.sin(0.5))
    assert _unwrapped_phase(z) == pytest.approx(0.5 - 2 * math.pi, rel=1e-15)


@pytest.mark.parametrize(
    ("structure", "x"),
    [
        ("fopdt", [1.7, 8.0, 2.55]),
        ("fopdt", [1.7, 8.0, 2.5]),
        ("sopdt", [0.8, 9.0, 3.0, 1.05]),
        ("sopdt", [0.8, 4.0, 4.0, 0.0]),
        ("sopdt", [0.8, 4.0, 4.0, 1.3]),
        ("ipdt", [0.03, 1.25]),
        ("foipdt", [0.03, 6.0, 0.25]),
        ("fopdt", [1.7, 0.0, 0.3]),
    ],
)
def test_the_closed_form_filter_is_lsim_and_the_zoh_filter(structure, x):
    from scipy.signal import lfilter

    from relayid.fit import structure_filter, zoh_filter
    from relayid.fit.simulation import _delayed

    t, u = _grid_log()
    want = _lsim(structure, x, t, u, 50.0)
    b, a, d = structure_filter(structure, x, 0.5)
    assert d == int(math.floor(x[-1] / 0.5 + 1e-9))
    got = lfilter(b, a, _delayed(u - 50.0, d))
    assert np.max(np.abs(got - want)) <= 1e-9 * max(np.max(np.abs(want)), 1.0)
    if x[1] > 0:
        plant = model_plant(structure, dict(zip(structure_units(structure), x, strict=True)))
        bz, az, dz = zoh_filter(plant, 0.5)
        assert dz == d
        got_z = lfilter(bz, az, _delayed(u - 50.0, dz))
        assert np.max(np.abs(got_z - want)) <= 1e-9 * np.max(np.abs(want))


def test_delayed_and_a_zero_model():
    from relayid.fit import structure_filter
    from relayid.fit.simulation import _delayed

    v = np.arange(1.0, 6.0)
    assert np.array_equal(_delayed(v, 0), v)
    assert np.array_equal(_delayed(v, 2), [0.0, 0.0, 1.0, 2.0, 3.0])
    assert np.array_equal(_delayed(v, 7), np.zeros(5))
    b, a, d = structure_filter("fopdt", [0.0, 5.0, 1.0], 0.5)
    assert np.array_equal(b, [0.0]) and d == 2


def test_forward_difference_is_the_derivative_and_backward_at_the_bound():
    from relayid.fit.held import _forward_difference

    A = np.array([[1.0, 2.0], [3.0, -1.0], [0.5, 0.0]])

    def f(x):
        return A @ x + 0.5 * x[0] ** 2

    x = np.array([2.0, 3.0])
    J = _forward_difference(f, x, np.array([np.inf, np.inf]))
    want = A.copy()
    want[:, 0] += x[0]
    assert np.allclose(J, want, rtol=1e-6, atol=1e-6)
    # at its upper bound a parameter steps back: the curvature's sign shows the side
    Jb = _forward_difference(f, x, np.array([2.0, 3.0]))
    h = 1e-7 * 3.0
    assert np.allclose(Jb[:, 0], A[:, 0] + x[0] - 0.5 * 1e-7 * 2.0, rtol=0, atol=1e-6)
    assert np.allclose(Jb[:, 1], A[:, 1], rtol=0, atol=1e-6)
    fw = (f(x + [h * 2 / 3, 0.0]) - f(x))[0] / (h * 2 / 3)
    assert Jb[0, 0] < fw
    # a zero parameter: the step is 1e-3 of the largest (not 1e-12)
    J0 = _forward_difference(
        lambda z: np.array([z[0] ** 2, z[1]]), np.array([0.0, 4.0]), np.full(2, np.inf)
    )
    assert J0[0, 0] == pytest.approx(1e-7 * 4e-3, rel=1e-6)


# --- the output-error fits' other paths ---


def _coarse_relay(x=(1.7, 8.0, 2.55)):
    """A relay switching off the 0.5 s log grid (at 10 ms instants), y exact by lsim at 10 ms
    and logged at 0.5 s; the switches as reconstructed: the middle of their log interval."""
    from scipy.signal import lsim

    from relayid._numerics.lti import EventInput

    h, n = 0.01, 12000
    rng = np.random.default_rng(1)
    s, k = [], 613
    while k < n - 100:
        s.append(k)
        k += int(rng.integers(700, 1100))
    s = np.array(s)
    v = np.zeros(n)
    for j, kk in enumerate(s):
        v[kk:] = 2.0 if j % 2 == 0 else -2.0
    plant = model_plant("fopdt", dict(zip(("Kp", "tau", "D"), x, strict=True)))
    d = int(round(x[2] / h))
    tf = h * np.arange(n)
    _, yf, _ = lsim(
        (np.array(plant.num) * plant.gain, plant.den),
        np.r_[np.zeros(d), v[: n - d]],
        tf,
        interp=False,
    )
    ty, ts = tf[::50], s * h
    lo = np.floor(ts / 0.5) * 0.5
    dv = np.diff(np.r_[0.0, v[s]])
    sw = EventInput(lo + 0.25, dv, np.arange(ts.size), lo, lo + 0.5)
    return ty, 50.0 + v[::50], 20.0 + yf[::50], sw, ts


def test_the_joint_fit_of_the_instants_moves_them_to_the_response():
    """Noise-free: the model exact and every instant on its switch but for one shift common
    to all, which is the dead time's (D + shift = the true D); held at the reconstructed
    instants the fit is 2 % off.  Asked for, the joint fit is the FOPDT's and SOPDT's only."""
    from dataclasses import replace

    ty, u, y, sw, ts = _coarse_relay()
    data = output_error_data(ty, u, ty, y, u0=50.0, y0=20.0, start=0.0, end=ty[-1], switches=sw)
    start = {"Kp": 1.6, "tau": 7.5, "D": 2.4}
    fit = fit_output_error(
        "fopdt", data, start, fit_instants=True, resolution=1e-6, gain_unit="K/%"
    )
    assert fit.params["Kp"] == pytest.approx(1.7, rel=1e-8)
    assert fit.params["tau"] == pytest.approx(8.0, rel=1e-8)
    shift = fit.instants - ts
    assert np.ptp(shift) <= 1e-7 and abs(shift[0]) < 0.25
    assert fit.params["D"] + shift[0] == pytest.approx(2.55, abs=1e-7)
    q = fit.fit_quality
    assert q["instants_fitted"] == ts.size and q["n_params"] == 3
    assert fit.units == structure_units("fopdt", "K/%")
    held = fit_output_error("fopdt", data, start)
    assert held.instants is None and abs(held.params["Kp"] / 1.7 - 1) > 0.01
    # not asked for, without movable switches, or an integrating structure: held
    assert fit_output_error("fopdt", data, start, fit_instants=False).params == held.params
    fixed = replace(data, events=replace(sw, movable=None))
    assert fit_output_error("fopdt", fixed, start, fit_instants=True).instants is None
    ip = fit_output_error("ipdt", data, {"Kv": 0.2, "D": 2.0}, fit_instants=True)
    assert ip.instants is None and "instants_fitted" not in ip.fit_quality
    off = fit_output_error(
        "fopdt", data, start, fit_instants=True, fit_offset=True, resolution=1e-6
    )
    assert abs(off.fit_quality["y_offset"]) <= 1e-6


def test_a_weighted_fit_of_an_irregular_y_and_its_guards():
    x = [1.7, 8.0, 2.55]
    t, u, y = _relay_log("fopdt", x)
    # dense, then every 5th, 0.1 s after u's samples (y exact there: lsim at 0.05 s)
    keep = np.r_[np.arange(0, 200), np.arange(200, t.size - 1, 5)]
    fine = 20.0 + _lsim("fopdt", x, 0.05 * np.arange(6000), np.repeat(u, 10), 50.0, fine=1)
    ty = t[keep] + 0.1
    y = fine[np.rint(ty / 0.05).astype(int)]
    data = output_error_data(t, u, ty, y, u0=50.0, y0=20.0, start=0.0, end=t[-1])
    assert data.weight is not None and data.events is not None
    start = {"Kp": 1.5, "tau": 7.0, "D": 2.0}
    fit = fit_output_error("fopdt", data, start)
    assert np.allclose(list(fit.params.values()), x, rtol=1e-9, atol=0)
    assert fit.fit_quality["weighting"] == "time span of each sample of y"
    assert isinstance(fit.fit_quality["nfev"], int) and fit.fit_quality["nfev"] >= 1
    # noisy: the covariance of the weighted problem, the Jacobian exact
    rng = np.random.default_rng(7)
    yn = y + 0.01 * rng.normal(size=keep.size)
    data = output_error_data(t, u, ty, yn, u0=50.0, y0=20.0, start=0.0, end=t[-1])
    fit = fit_output_error("fopdt", data, start)
    from relayid.fit import event_response_jac

    xf = np.array(list(fit.params.values()))
    ym, J = event_response_jac("fopdt", xf, data.events.t, data.events.dv, data.ty)
    sw = np.sqrt(data.weight)
    r = (ym - data.y) * sw
    Jw = J * sw[:, None]
    assert np.max(np.abs(Jw.T @ r)) <= 1e-6 * np.linalg.norm(r) * np.max(np.abs(Jw))
    n = data.n
    cov = np.linalg.inv(Jw.T @ Jw) * float(r @ r) / (n - 3) * _lag1_inflation(r / data.scale)
    assert np.allclose(np.array(fit.covariance), cov, rtol=1e-6, atol=0)
    # a start outside the bounds is clipped in; a short time constant and dead time reached
    x2 = [1.7, 0.4, 0.3]
    t, u, y = _relay_log("fopdt", x2)
    data = output_error_data(t, u, t, y, u0=50.0, y0=20.0, start=0.0, end=t[-1])
    fit = fit_output_error("fopdt", data, {"Kp": 1.5, "tau": 1.0, "D": -0.5})
    assert np.allclose(list(fit.params.values()), x2, rtol=1e-9, atol=0)
    # the evaluations run out: not converged
    few = fit_output_error("fopdt", data, {"Kp": 1.0, "tau": 3.0, "D": 1.0}, max_nfev=2)
    assert few.fit_quality["converged"] is False and few.fit_quality["nfev"] <= 3


def test_the_offsets_standard_error_is_its_covariance_entry():
    x = [1.7, 8.0, 2.55]
    t, u, y = _relay_log("fopdt", x, offset=0.37)
    rng = np.random.default_rng(8)
    y = y + 0.01 * rng.normal(size=y.size)
    data = output_error_data(t, u, t, y, u0=50.0, y0=20.0, start=0.0, end=t[-1])
    fit = fit_output_error("fopdt", data, {"Kp": 1.5, "tau": 7.0, "D": 2.0}, fit_offset=True)
    from relayid.fit import event_response_jac

    xf = np.array(list(fit.params.values()))
    c = fit.fit_quality["y_offset"]
    ym, J = event_response_jac("fopdt", xf, data.events.t, data.events.dv, data.ty)
    r = ym + c - data.y
    Ja = np.column_stack((J, np.ones(data.n)))
    cov = np.linalg.inv(Ja.T @ Ja) * float(r @ r) / (data.n - 4) * _lag1_inflation(r / data.scale)
    assert fit.fit_quality["y_offset_stderr"] == pytest.approx(math.sqrt(cov[3, 3]), rel=1e-6)
    assert abs(c - 0.37) <= 3 * fit.fit_quality["y_offset_stderr"]


def test_switches_need_no_grid_of_u_and_an_off_grid_y_is_decimated_as_events():
    ty, u, y, sw, _ = _coarse_relay()
    # u logged once (its first sample): the reconstructed switches carry the input
    data = output_error_data(
        ty[:1], u[:1], ty, y, u0=50.0, y0=20.0, start=0.0, end=ty[-1], switches=sw
    )
    assert data.events is sw and data.v.size == 0 and data.idx is None
    assert np.array_equal(data.ty, ty) and np.array_equal(data.y, y - 20.0)
    sub = output_error_data(
        ty[:1], u[:1], ty, y, u0=50.0, y0=20.0, start=0.0, end=ty[-1], switches=sw, max_samples=50
    )
    step = math.ceil(ty.size / 50)
    assert step == 5 and np.array_equal(sub.ty, ty[::step])
    assert np.array_equal(sub.y, y[::step] - 20.0)


def test_a_held_fit_takes_t_on_its_own_degrees_of_freedom():
    """10 noisy samples, 3 parameters: the 95 % intervals take Student's t on 7 degrees of
    freedom (2.365; on 13 it would be 2.160)."""
    ty, u, y, sw, _ = _coarse_relay()
    yn = y + 0.02 * np.random.default_rng(5).normal(size=y.size)
    data = output_error_data(
        ty, u, ty, yn, u0=50.0, y0=20.0, start=0.0, end=ty[-1], switches=sw, max_samples=10
    )
    start = {"Kp": 1.5, "tau": 7.0, "D": 2.0}
    fit = fit_output_error("fopdt", data, start, fit_instants=False)
    n, p = data.n, 3
    assert n == 10 and fit.fit_quality["n_samples"] == n
    q = t975(n - p)
    assert q == pytest.approx(2.3646, abs=1e-4)
    for k, v in fit.params.items():
        assert 0 < fit.stderr[k] < math.inf
        assert fit.ci95[k] == pytest.approx(param_interval(k, v, fit.stderr[k], q), rel=1e-12)


def test_a_held_fit_started_past_its_bounds_and_at_a_double_pole():
    """A start with D past the log's span is clipped into the bounds; an SOPDT started at
    tau1 = tau2 (no exact Jacobian there: forward differences) still finds the true
    double-pole plant."""
    x = [1.7, 8.0, 2.55]
    t, u, y = _relay_log("fopdt", x)
    data = output_error_data(t, u, t, y, u0=50.0, y0=20.0, start=0.0, end=t[-1])
    far = fit_output_error("fopdt", data, {"Kp": 1.5, "tau": 7.0, "D": 1e4})
    assert far.params["D"] <= t[-1]  # (stuck there, on its bound: no gradient that far out)
    xd = [0.8, 4.0, 4.0, 1.05]
    t, u, y = _relay_log("sopdt", xd)
    data = output_error_data(t, u, t, y, u0=50.0, y0=20.0, start=0.0, end=t[-1])
    start = {"Kp": 0.9, "tau1": 3.5, "tau2": 3.5, "D": 1.5}
    fit = fit_output_error("sopdt", data, start)
    assert list(fit.params.values()) == pytest.approx(xd, rel=1e-5)
