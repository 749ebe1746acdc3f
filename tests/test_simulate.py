import numpy as np
import pytest

from relayid.plant import Plant
from relayid.simulate import Phase, Relay, simulate

#: docs/speed.md: the replay of a fitted model (`relay_loop`) gives `y` "to 1e-11 of its range"
REPLAY_TOL = 1e-11


def _step_superposition(t, u, u0, step_response, delay):
    """Analytic response of a plant to the held input u (superposed steps)."""
    du = np.diff(np.r_[u0, u])
    y = np.zeros_like(t)
    for j in np.nonzero(du)[0]:
        m = t > t[j] + delay
        y[m] += du[j] * step_response(t[m] - t[j] - delay)
    return y


@pytest.mark.parametrize("delay", [2.0, 1.234, 0.005, 0.0])
def test_fopdt_is_exact_at_the_samples_with_fractional_delay(delay):
    K, tau = 2.0, 5.0
    sim = simulate(
        Plant.fopdt(K, tau, delay),
        Relay(1.0, 0.1),
        duration=60,
        scan_time=0.01,
        u0=0.3,
        y0=4.0,
        pre_time=5,
    )
    expect = 4.0 + _step_superposition(
        sim.t, sim.u, 0.3, lambda s: K * (1 - np.exp(-s / tau)), delay
    )
    # docs/method.md: the simulator is exact at the samples to 1e-12 (here and below); margin:
    # float noise
    np.testing.assert_allclose(sim.y_true, expect, atol=1e-12)
    assert np.array_equal(sim.y, sim.y_true)  # no noise asked for


def test_sopdt_is_exact_at_the_samples():
    K, t1, t2, D = 1.5, 10.0, 1.0, 2.03

    def step(s):
        return K * (1 - (t1 * np.exp(-s / t1) - t2 * np.exp(-s / t2)) / (t1 - t2))

    sim = simulate(Plant.sopdt(K, t1, t2, D), Relay(0.5, 0.02), duration=80, scan_time=0.02)
    np.testing.assert_allclose(
        sim.y_true, _step_superposition(sim.t, sim.u, 0.0, step, D), atol=1e-12
    )


def test_relay_switches_when_e_crosses_the_biased_hysteresis_band():
    relay = Relay(h=1.0, delta_i=0.1, delta_o=0.2, hysteresis=0.03)
    sim = simulate(Plant.fopdt(1.0, 5.0, 1.0), relay, duration=60, scan_time=0.01)
    e = sim.y0 - sim.y
    u = sim.u
    assert set(np.round(np.unique(u), 12)) == {-0.8, 1.2}  # u0 + delta_o +- h
    up = np.nonzero(np.diff(u) > 0)[0] + 1
    down = np.nonzero(np.diff(u) < 0)[0] + 1
    assert len(up) > 5 and len(down) > 5
    assert np.all(e[up] > 0.13) and np.all(e[up - 1] <= 0.13)
    assert np.all(e[down] < 0.07) and np.all(e[down - 1] >= 0.07)


def test_reverse_action_for_negative_gain_plant_oscillates():
    sim = simulate(Plant.fopdt(-2.0, 5.0, 1.0), Relay(1.0), duration=60, action=-1)
    assert np.ptp(sim.y[sim.t > 20]) > 0.1
    assert np.count_nonzero(np.diff(sim.u)) > 10


def test_hammerstein_input_nonlinearity_feeds_the_linear_part():
    def f(u):
        return 2 * (1 - np.exp(-0.693 * u))

    sim = simulate(
        Plant.sopdt(1.0, 5.0, 1.0, 1.0),
        Relay(1.0),
        duration=60,
        scan_time=0.01,
        input_nonlinearity=f,
    )
    x = f(sim.u)

    def step(s):
        return 1 - (5 * np.exp(-s / 5) - np.exp(-s)) / 4

    np.testing.assert_allclose(
        sim.y_true, _step_superposition(sim.t, x, f(np.asarray(0.0)), step, 1.0), atol=1e-12
    )
    # the nonlinearity makes the oscillation of y asymmetric about y0 under an ideal relay
    late = sim.y[sim.t > 30]
    assert abs(late.max() + late.min()) > 0.05 * np.ptp(late)  # a qualitative check: no claim


def test_noise_is_seeded_and_only_on_the_measurement():
    kw = dict(duration=30, scan_time=0.01, noise_std=0.01, pre_time=10)
    a = simulate(Plant.fopdt(1.0, 5.0, 1.0), Relay(1.0, 0.05, hysteresis=0.05), seed=7, **kw)
    b = simulate(Plant.fopdt(1.0, 5.0, 1.0), Relay(1.0, 0.05, hysteresis=0.05), seed=7, **kw)
    c = simulate(Plant.fopdt(1.0, 5.0, 1.0), Relay(1.0, 0.05, hysteresis=0.05), seed=8, **kw)
    assert np.array_equal(a.y, b.y) and not np.array_equal(a.y, c.y)
    pre = a.t < 10
    # Monte Carlo: the std of 1000 samples errs by 1/sqrt(2000) = 2.2 % -> rel 0.1 is 4.5 sigma
    assert np.std(a.y[pre] - a.y_true[pre]) == pytest.approx(0.01, rel=0.1)
    assert np.all(a.y_true[pre] == a.y0)


def test_pre_and_post_segments_hold_u0_and_the_plant_settles_back():
    sim = simulate(
        Plant.fopdt(1.0, 2.0, 0.5),
        Relay(1.0, 0.05),
        duration=30,
        scan_time=0.01,
        u0=50.0,
        y0=20.0,
        pre_time=10,
        post_time=40,
    )
    assert sim.test_start == pytest.approx(10) and sim.test_end == pytest.approx(40)
    assert np.all(sim.u[sim.t < 10] == 50.0) and np.all(sim.u[sim.t >= 40] == 50.0)
    # 40 s after the test is 20 time constants: e^-20 ~ 2e-9 of the swing left; 1e-6: that
    # plus float noise
    assert sim.y[-1] == pytest.approx(20.0, abs=1e-6)


def test_phases_run_in_order_with_their_own_settings():
    phases = [Phase(Relay(1.0), 30.0), Phase(Relay(1.0, delta_o=0.3), 30.0)]
    sim = simulate(Plant.fopdt(1.0, 5.0, 1.0), phases, scan_time=0.01)
    first = np.unique(np.round(sim.u[sim.t < 30], 9))
    second = np.unique(np.round(sim.u[sim.t >= 30], 9))
    assert set(first) == {-1.0, 1.0} and set(second) == {-0.7, 1.3}


def test_normal_operation_under_pi_keeps_y_at_the_setpoint():
    sim = simulate(
        Plant.fopdt(1.0, 10.0, 2.0),
        Relay(1.0, 0.05),
        duration=60,
        scan_time=0.01,
        y0=3.0,
        u0=1.0,
        pre_time=600,
        noise_std=0.01,
        test_noise_std=0.0,
        normal_pi=(1.0, 10.0),
    )
    pre = sim.t < 600
    # no claim: a sanity bound (0.3 sigma of the 0.01 noise) on the PI loop's mean
    assert np.mean(sim.y[pre]) == pytest.approx(3.0, abs=0.003)
    assert 0 < np.std(sim.u[pre]) < 0.05  # u moves, but far less than the relay's 2h
    test = sim.t >= 600
    assert np.std(sim.y[test] - sim.y_true[test]) == 0.0


def test_record_every_decimates_the_log():
    sim = simulate(
        Plant.fopdt(1.0, 5.0, 1.0), Relay(1.0), duration=10, scan_time=0.01, record_every=10
    )
    assert len(sim.t) == 100 and np.allclose(np.diff(sim.t), 0.1)


def test_output_disturbance_is_added_to_the_plant_output_and_seen_by_the_relay():
    def d(t):
        return np.where(t >= 5.0, 0.3, 0.0)

    sim = simulate(
        Plant.fopdt(1.0, 5.0, 1.0),
        Relay(1.0),
        duration=0.0,
        scan_time=0.01,
        pre_time=10,
        output_disturbance=d,
        y0=1.0,
    )
    np.testing.assert_allclose(sim.y_true, 1.0 + d(sim.t))


def test_signal_copies_what_it_is_given_but_takes_a_handed_over_array_as_it_is():
    from relayid.records import Signal, handover

    t = np.arange(5.0)
    v = np.ones(5)
    s = Signal(t, v, "x")
    v[0] = 7.0  # the caller's array changes; the record does not
    assert s.values[0] == 1.0 and not s.values.flags.writeable
    h = handover(np.arange(5.0))
    assert Signal(h, h, "y").t is h


@pytest.mark.parametrize(
    "structure, x, relay, action",
    [
        ("fopdt", [2.0, 12.0, 3.0], Relay(1.0, 0.1), 1),
        ("sopdt", [1.5, 10.0, 3.0, 2.0], Relay(2.0, -0.05, 0.3, 0.02), 1),
        ("sopdt", [1.0, 5.0, 5.0, 1.0], Relay(1.0, 0.1), 1),  # repeated lag
        ("sopdt", [-1.5, 10.0, 0.0, 2.0], Relay(2.0, 0.05), -1),  # direct acting, one lag
        ("ipdt", [0.05, 2.0], Relay(1.0, 0.0, 0.1, 0.01), 1),
        ("foipdt", [0.05, 4.0, 2.0], Relay(1.0, 0.02), 1),
    ],
)
def test_the_half_cycle_relay_loop_is_the_scan_by_scan_simulation(structure, x, relay, action):
    """relay_loop (the replay of a fitted model) switches on exactly the scans ``simulate``
    does, and its y is the same to rounding (both are exact ZOH responses)."""
    from relayid.fit import STRUCTURES, model_plant
    from relayid.simulate import relay_loop

    plant = model_plant(structure, dict(zip(STRUCTURES[structure], x, strict=True)))
    kw = {"duration": 300.0, "scan_time": 0.05, "u0": 3.0, "y0": 7.0, "action": action}
    sim = simulate(plant, relay, **kw)
    t, u, y = relay_loop(structure, x, relay, **kw)
    np.testing.assert_array_equal(t, sim.t)
    np.testing.assert_array_equal(u, sim.u)
    assert np.count_nonzero(np.diff(u)) >= 20  # it oscillates
    np.testing.assert_allclose(y, sim.y, rtol=0, atol=REPLAY_TOL * float(np.ptp(sim.y)))
