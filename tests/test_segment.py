import numpy as np
import pytest
from helpers import recording_of

from relayid.errors import InsufficientPeriodsError, NoRelayTestError
from relayid.plant import Plant
from relayid.records import Recording, Signal, SourceInfo
from relayid.segment import SegmentOptions, find_relay_tests, relay_kind
from relayid.simulate import Relay, simulate

SOPDT = Plant.sopdt(1.0, 10.0, 1.0, 2.0)


def test_window_levels_and_baseline_of_a_biased_relay_test():
    sim = simulate(
        Plant.fopdt(2.0, 10.0, 2.0),
        Relay(h=5.0, delta_i=0.2, delta_o=1.5),
        duration=150,
        scan_time=0.01,
        u0=30.0,
        y0=70.0,
        pre_time=100,
        post_time=50,
    )
    [t] = find_relay_tests(recording_of(sim))
    assert t.start == pytest.approx(100.0) and t.end == pytest.approx(250.0)
    assert (t.u0, t.y0) == (pytest.approx(30.0), pytest.approx(70.0))
    assert t.u_high == pytest.approx(36.5) and t.u_low == pytest.approx(26.5)
    assert t.h == pytest.approx(5.0) and t.delta_o == pytest.approx(1.5)
    # docs/method.md: delta_i from the intersection of the switches' brackets (no numeric
    # claim; -2.6e-4 measured): a sanity bound
    assert t.delta_i == pytest.approx(0.2, abs=2e-3)
    assert t.kind == "input-and-output-biased"
    assert t.baseline_source == "pre-test" and t.action == 1


def test_hysteresis_is_inferred_from_e_at_the_switches():
    sim = simulate(
        Plant.fopdt(1.0, 10.0, 2.0),
        Relay(1.0, delta_i=0.05, hysteresis=0.02),
        duration=150,
        scan_time=0.01,
        pre_time=10,
    )
    [t] = find_relay_tests(recording_of(sim))
    # docs/method.md: from the intersection of the switches' brackets (no numeric claim;
    # -9.6e-5 and 1.8e-4 measured): sanity bounds
    assert t.hysteresis == pytest.approx(0.02, abs=1e-3)
    assert t.delta_i == pytest.approx(0.05, abs=1e-3)


def test_switches_alternate_and_periods_run_rising_to_rising():
    sim = simulate(SOPDT, Relay(1.0, 0.05), duration=120, scan_time=0.01, pre_time=10)
    [t] = find_relay_tests(recording_of(sim))
    u = sim.u
    rising = sim.t[np.nonzero(np.diff(u) > 0)[0] + 1]
    np.testing.assert_allclose(t.switches_up, rising)
    for p in t.periods:
        assert p.start in t.switches_up and p.end in t.switches_up
        assert p.start < p.switch_down < p.end


def test_startup_and_partial_trailing_periods_are_rejected_with_reasons():
    sim = simulate(SOPDT, Relay(1.0, 0.05), duration=125, scan_time=0.01, pre_time=10)
    [t] = find_relay_tests(recording_of(sim))
    reasons = {r.index: r.reason for r in t.rejected}
    assert reasons[-1].startswith("lead-in")
    assert "start-up" in reasons[0]
    last = max(reasons)
    assert reasons[last] == "partial trailing period"
    assert all(p.index not in reasons for p in t.periods)
    # the settled periods agree with each other to the tolerance
    lengths = np.array([p.length for p in t.periods])
    # segment/options.py: settle_tolerance 0.5 % of the period (~0.03 s here), a setting;
    # noise-free 1.4e-14 s measured
    assert np.ptp(lengths) < 0.03


def test_a_disturbed_period_in_the_middle_is_rejected():
    sim = simulate(
        Plant.fopdt(1.0, 10.0, 2.0), Relay(1.0, 0.05), duration=150, scan_time=0.01, pre_time=10
    )
    y = sim.y.copy()
    hit = (sim.t > 80) & (sim.t < 82)
    y[hit] += 0.05  # a load disturbance pulse
    rec = Recording(
        {"u": Signal(sim.t, sim.u, "u", kind="step"), "y": Signal(sim.t, y, "y")},
        SourceInfo("sim", "simulation"),
    )
    [t] = find_relay_tests(rec)
    bad = [r for r in t.rejected if r.start <= 81 <= r.end]
    assert bad and "disturbed" in bad[0].reason
    assert all(not (p.start <= 81 <= p.end) for p in t.periods)


def test_gap_in_y_invalidates_the_period():
    sim = simulate(
        Plant.fopdt(1.0, 10.0, 2.0), Relay(1.0, 0.05), duration=150, scan_time=0.01, pre_time=10
    )
    keep = ~((sim.t > 70) & (sim.t < 71))
    rec = Recording(
        {"u": Signal(sim.t, sim.u, "u", kind="step"), "y": Signal(sim.t[keep], sim.y[keep], "y")},
        SourceInfo("sim", "simulation"),
    )
    [t] = find_relay_tests(rec)
    gap = [r for r in t.rejected if r.start <= 70.5 <= r.end]
    assert gap and gap[0].reason.startswith("gap of 1 s in y")


def test_hours_of_normal_operation_around_the_test_do_not_confuse_it():
    sim = simulate(
        Plant.fopdt(1.0, 10.0, 2.0),
        Relay(1.0, 0.05),
        duration=100,
        scan_time=0.05,
        pre_time=7200,
        post_time=7200,
        noise_std=0.01,
        test_noise_std=0.0,
        normal_pi=(0.5, 10.0),
        u0=20,
        y0=50,
    )
    [t] = find_relay_tests(recording_of(sim))
    # one 50 ms scan + 20 % (0.0 measured); the noise level has no claim: a sanity bound (+2.4 %
    # measured)
    assert t.start == pytest.approx(7200, abs=0.06) and t.end == pytest.approx(7300, abs=0.06)
    assert t.noise_std == pytest.approx(0.01, rel=0.1)


def test_user_baseline_overrides_the_data():
    sim = simulate(Plant.fopdt(1.0, 10.0, 2.0), Relay(1.0, 0.05), duration=100, pre_time=10)
    [t] = find_relay_tests(recording_of(sim), SegmentOptions(u0=0.5, y0=0.25))
    assert (t.u0, t.y0, t.baseline_source) == (0.5, 0.25, "user")
    assert t.delta_o == pytest.approx(-0.5)


def test_without_pre_test_data_the_setpoint_and_relay_centre_are_used():
    sim = simulate(Plant.fopdt(1.0, 10.0, 2.0), Relay(1.0, 0.05), duration=100, y0=3.0)
    [t] = find_relay_tests(recording_of(sim, with_sp=True))
    assert t.baseline_source == "setpoint"
    assert t.y0 == pytest.approx(3.0) and t.u0 == pytest.approx(0.0)
    assert "baseline-assumed" in {w.code for w in t.warnings}


def test_reverse_acting_loop_is_recognised():
    sim = simulate(
        Plant.fopdt(-1.0, 10.0, 2.0), Relay(1.0, 0.05), duration=100, pre_time=10, action=-1
    )
    [t] = find_relay_tests(recording_of(sim))
    # no numeric claim for delta_i (-2.2e-5 measured): a sanity bound
    assert t.action == -1 and t.delta_i == pytest.approx(0.05, abs=2e-3)


def test_no_oscillation_is_no_relay_test():
    t = np.arange(0, 1000, 0.1)
    rng = np.random.default_rng(1)
    rec = Recording(
        {
            "u": Signal(t, 50 + 0.01 * np.cumsum(rng.normal(size=t.size)), "u", kind="step"),
            "y": Signal(t, rng.normal(size=t.size), "y"),
        },
        SourceInfo("x.csv", "csv"),
    )
    with pytest.raises(NoRelayTestError, match="x.csv: no relay test"):
        find_relay_tests(rec)


def test_constant_u_is_no_relay_test():
    t = np.arange(0, 100, 0.1)
    rec = Recording(
        {"u": Signal(t, np.ones_like(t), "u", kind="step"), "y": Signal(t, np.zeros_like(t), "y")},
        SourceInfo("c.csv", "csv"),
    )
    with pytest.raises(NoRelayTestError, match="c.csv: u never changes"):
        find_relay_tests(rec)


def test_a_test_too_short_to_settle_is_analysed_provisionally():
    # one whole period: analysed (a post-mortem needs its Ku and Pu), and said to be provisional
    sim = simulate(SOPDT, Relay(1.0, 0.05), duration=24, scan_time=0.01, pre_time=10)
    (t,) = find_relay_tests(recording_of(sim))
    assert len(t.periods) == 1
    (w,) = [w for w in t.warnings if w.code == "not-settled"]
    assert w.message.startswith("provisional: the test has 1 whole period(s)")


def test_less_than_a_whole_period_is_a_clear_error():
    sim = simulate(SOPDT, Relay(1.0, 0.05), duration=9, scan_time=0.01, pre_time=10)
    with pytest.raises((InsufficientPeriodsError, NoRelayTestError), match="sim: "):
        find_relay_tests(recording_of(sim))


@pytest.mark.parametrize(
    "di, do, kind",
    [
        (0, 0, "ideal"),
        (0.1, 0, "input-biased"),
        (0, 0.2, "output-biased"),
        (0.1, 0.2, "input-and-output-biased"),
    ],
)
def test_relay_kind(di, do, kind):
    assert relay_kind(di, do, a=1.0, h=1.0) == kind


def test_a_relay_test_on_a_noisy_valve_position_is_still_a_test():
    # u logged as the valve's position: the relay's two levels with a little noise on them
    sim = simulate(SOPDT, Relay(1.0, 0.05), duration=80, scan_time=0.01, pre_time=10)
    u = sim.u + 0.005 * np.random.default_rng(2).standard_normal(sim.u.size)
    rec = Recording(
        {"u": Signal(sim.t, u, "u", kind="step"), "y": Signal(sim.t, sim.y, "y")},
        SourceInfo("sim", "simulation"),
    )
    (t,) = find_relay_tests(rec)
    # no claim: h under 0.5 % noise on u, a sanity bound (rng seeds 2-4: at most 7.7e-5 off)
    assert len(t.periods) >= 3 and abs(t.h - 1.0) < 0.01
