"""The per-test cost work of issue 35: the exact event Jacobians of the integrating
structures, and a misfit structure fitted without the joint fit of the switch instants."""

import numpy as np
import pytest

from relayid.analyze import analyze
from relayid.fit import event_response, event_response_jac
from relayid.plant import Plant
from relayid.simulate import Relay, simulate
from relayid.testing import coarse_relay_recording


@pytest.mark.parametrize(("structure", "x"), [("ipdt", [0.3, 4.2]), ("foipdt", [0.3, 7.0, 4.2])])
def test_integrating_event_jacobian_is_the_derivative_of_the_response(structure, x):
    rng = np.random.default_rng(1)
    t_ev = np.sort(rng.uniform(0, 100, 30))
    dv = rng.choice([-2.0, 2.0], 30)
    t_obs = np.linspace(0, 150, 400)
    got = event_response_jac(structure, x, t_ev, dv, t_obs)
    assert got is not None
    y, J = got
    assert np.allclose(y, event_response(structure, x, t_ev, dv, t_obs), rtol=0, atol=1e-12)
    for i in range(len(x)):
        h = 1e-6 * abs(x[i])
        xp, xm = list(x), list(x)
        xp[i] += h
        xm[i] -= h
        fd = (
            event_response(structure, xp, t_ev, dv, t_obs)
            - event_response(structure, xm, t_ev, dv, t_obs)
        ) / (2 * h)
        assert np.max(np.abs(fd - J[:, i])) <= 1e-6 * np.max(np.abs(J[:, i]))


def test_an_integrating_jacobian_at_a_zero_lag_is_left_to_differences():
    t = np.array([1.0, 2.0])
    assert event_response_jac("foipdt", [0.3, 0.0, 1.0], t, np.array([1.0, -1.0]), t) is None


def test_a_misfit_fopdt_of_a_coarse_sopdt_log_is_fitted_held_and_the_sopdt_holds_the_truth():
    # bench_per_test.py's SOPDT test: 20 periods logged at 1 s, no scan known
    rec = coarse_relay_recording(Plant.sopdt(1.5, 60.0, 15.0, 10.0), (0.5 / 1.5, 60.0))
    test = analyze(rec, jobs=1).to_dict()["tests"][0]
    assert test["recommended"]["structure"] == "sopdt"
    oe = {m["structure"]: m for m in test["models"] if m["method"] == "output-error"}
    truth = {"Kp": 1.5, "tau1": 60.0, "tau2": 15.0, "D": 10.0}
    for k, v in truth.items():
        lo, hi = oe["sopdt"]["ci95"][k]
        assert lo <= v <= hi, (k, lo, v, hi)
    assert "joint fit" in oe["sopdt"]["fit_quality"]["covariance"]
    # the FOPDT misses y by far more than the SOPDT: no joint fit of its instants was run
    assert oe["fopdt"]["fit_quality"]["rms"] > 10 * oe["sopdt"]["fit_quality"]["rms"]
    assert "joint fit" not in oe["fopdt"]["fit_quality"]["covariance"]


@pytest.mark.parametrize(
    ("structure", "x"),
    [
        ("fopdt", [1.7, 12.0, 3.1]),
        ("sopdt", [1.7, 12.0, 4.0, 3.1]),
        ("sopdt", [1.7, 4.0, 12.0, 3.1]),
        ("ipdt", [0.3, 4.2]),
        ("foipdt", [0.3, 7.0, 4.2]),
    ],
)
def test_the_event_jacobians_response_is_event_response_to_the_bit(structure, x):
    # the output-error fits take their residuals from event_response_jac and keep its
    # Jacobian for the solver's next step: their fits are those of event_response's residuals
    rng = np.random.default_rng(2)
    t_ev = np.sort(rng.uniform(0, 100, 40))
    dv = rng.choice([-2.0, 2.0], 40)
    t_obs = np.linspace(-5, 150, 700)
    got = event_response_jac(structure, x, t_ev, dv, t_obs)
    assert got is not None
    assert np.array_equal(got[0], event_response(structure, x, t_ev, dv, t_obs))


def test_a_held_fits_kept_jacobian_is_the_one_at_the_solvers_point():
    # the held fit keeps the Jacobian of its last residuals' evaluation: asked at that point
    # it is the Jacobian evaluated afresh, asked elsewhere it is evaluated there
    from relayid import fit
    from relayid.fit.held import _output_error_problem

    sim = simulate(Plant.fopdt(2.0, 20.0, 5.0), Relay(h=1.0), duration=300.0, scan_time=0.5)
    data = fit.output_error_data(
        sim.t, sim.u, sim.t, sim.y, u0=0.0, y0=0.0, start=0.0, end=float(sim.t[-1])
    )
    assert data.events is not None
    hi = np.array([np.inf, np.inf, 300.0])
    x, x2 = np.array([1.5, 15.0, 4.0]), np.array([2.5, 25.0, 6.0])
    resid, jac = _output_error_problem("fopdt", data, False, hi)
    fresh = [_output_error_problem("fopdt", data, False, hi)[1](p) for p in (x, x2)]
    resid(x)
    assert np.array_equal(jac(x), fresh[0])
    assert np.array_equal(jac(x2), fresh[1])  # (not the kept one: evaluated at x2)
    resid(x2)
    assert np.array_equal(jac(x), fresh[0])
    assert not np.array_equal(fresh[0], fresh[1])


def test_a_sopdt_no_better_than_the_fopdt_follows_it_and_is_held_once_the_fopdt_is_down():
    from relayid.identify.fits import NESTED_RMS, _fit_order, _nested_down

    same = [(0.0040, "sopdt", 0, 0), (0.0040, "fopdt", 0, 0), (0.2, "ipdt", 0, 0)]
    assert [p[1] for p in _fit_order(same)] == ["fopdt", "sopdt", "ipdt"]
    better = [(0.2, "fopdt", 0, 0), (0.012, "sopdt", 0, 0)]
    assert [p[1] for p in _fit_order(better)] == ["sopdt", "fopdt"]
    assert _nested_down("sopdt", 0.0040, {"fopdt": 0.0040})
    assert _nested_down("sopdt", NESTED_RMS * 0.0040, {"fopdt": 0.0040})
    assert not _nested_down("sopdt", 0.99 * NESTED_RMS * 0.0040, {"fopdt": 0.0040})
    assert not _nested_down("sopdt", 0.0040, {})  # (the FOPDT not down to the noise)
    assert not _nested_down("fopdt", 0.0040, {"sopdt": 0.0040})


def test_the_sopdt_of_a_coarse_fopdt_log_keeps_intervals_that_hold_the_true_plant():
    # bench_per_test.py's FOPDT 2e^-5s/(20s+1): the SOPDT's held fits leave the FOPDT's rms,
    # it gets no joint fit of its own, and its intervals are the FOPDT's joint fit's
    rec = coarse_relay_recording(Plant.fopdt(2.0, 20.0, 5.0), (0.5 / 2.0, 20.0))
    test = analyze(rec, jobs=1).to_dict()["tests"][0]
    assert test["recommended"]["structure"] == "fopdt"
    oe = {m["structure"]: m for m in test["models"] if m["method"] == "output-error"}
    truths = {"fopdt": {"Kp": 2.0, "tau": 20.0, "D": 5.0}, "sopdt": {"Kp": 2.0, "tau1": 20.0}}
    for st, truth in truths.items():
        for k, v in truth.items():
            lo, hi = oe[st]["ci95"][k]
            assert lo <= v <= hi, (st, k, lo, v, hi)
            if k != "D":  # (not absurdly wide either: the FOPDT's are 1 % of the value)
                assert hi - lo < 0.03 * v, (st, k, lo, v, hi)
        assert "joint fit" in oe[st]["fit_quality"]["covariance"]
    assert "joint fit of the FOPDT model" in oe["sopdt"]["fit_quality"]["covariance"]
    lo, hi = oe["sopdt"]["ci95"]["D"]
    assert lo <= 5.0 <= hi and hi - lo < 2.0  # (D + tau2 = 5: tau2 near 0)
    assert oe["sopdt"]["params"]["tau2"] < 0.01
    assert abs(oe["sopdt"]["params"]["Kp"] / oe["fopdt"]["params"]["Kp"] - 1) < 1e-4
