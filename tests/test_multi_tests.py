"""Every relay test in a recording (issue 12): a long export with several tests among normal PI
operation, stored as a historian does (every 2nd scan of a 0.5 s controller), each test checked
against its own plant."""

from __future__ import annotations

import datetime as dt
import math

import numpy as np
import pytest

from relayid.analyze import analyze_file
from relayid.errors import NoRelayTestError
from relayid.io.archive import store_series
from relayid.io.export import write_parquet
from relayid.plant import Plant
from relayid.records import Recording, Signal, SourceInfo
from relayid.segment import segment
from relayid.simulate import Relay, simulate

EPOCH = dt.datetime(2026, 3, 5, 0, tzinfo=dt.timezone.utc)


def _block(gain: float, seed: int, periods: float = 12.0, pi_time: float = 3600.0):  # type: ignore[no-untyped-def]
    """PI operation, a relay test of ``periods`` periods on 2 e^-20s/(120s+1) scaled to ``gain``,
    PI operation again; and the plant's true ultimate point."""
    plant = Plant.fopdt(gain, 120.0, 20.0)
    Ku, wu = plant.ultimate()
    a = 4 * 2.0 / (math.pi * Ku)
    sim = simulate(
        plant,
        Relay(h=2.0, delta_i=0.25 * a),
        duration=periods * 2 * math.pi / wu,
        scan_time=0.5,
        u0=40.0,
        y0=80.0,
        pre_time=pi_time,
        post_time=pi_time,
        noise_std=0.002 * a,
        normal_pi=(0.5 / gain, 120.0),
        seed=seed,
    )
    return sim, Ku, wu


def _export(tmp_path, blocks):  # type: ignore[no-untyped-def]
    """The blocks one after the other, stored every 2nd scan, as one Parquet export."""
    ts, us, ys = [], [], []
    off = 0.0
    for sim, _Ku, _wu in blocks:
        ts.append(sim.t + off)
        us.append(sim.u)
        ys.append(sim.y)
        off = float(ts[-1][-1]) + 0.5
    t, u, y = np.concatenate(ts), np.concatenate(us), np.concatenate(ys)
    series = store_series(t, {"TIC.OP": (u, "every:2"), "TIC.PV": (y, "every:2")})
    path = tmp_path / "month.parquet"
    write_parquet(path, series, EPOCH)
    return path


@pytest.fixture(scope="module")
def fouling(tmp_path_factory):  # type: ignore[no-untyped-def]
    """Three weekly-style tests as the exchanger fouls (gain 2.0, 2.3, 2.6), and between the
    second and the third a test the operator aborted after 1.3 periods."""
    gains = (2.0, 2.3, 2.6)
    blocks = [_block(2.0, 1), _block(2.3, 2), _block(2.3, 4, periods=1.3), _block(2.6, 3)]
    path = _export(tmp_path_factory.mktemp("fouling"), blocks)
    return path, gains, blocks


def test_every_test_of_a_long_export_is_found_and_checked_against_its_plant(fouling):
    path, gains, blocks = fouling
    rep = analyze_file(path, u="TIC.OP", y="TIC.PV").to_dict()
    assert rep["tests_found"] == 4
    assert rep["tests_analysed"] == 3
    tests = rep["tests"]
    assert [t["test"] for t in tests] == [0, 1, 3]
    assert [t["phase"] for t in tests] == [0, 0, 0]
    starts = [t["window"]["start_s"] for t in tests]
    assert starts == sorted(starts)
    for t, g, (_sim, Ku, _wu) in zip(tests, gains, [blocks[0], blocks[1], blocks[3]], strict=True):
        assert abs(t["estimates"]["Kp"]["value"] / g - 1) <= 0.05, (g, t["estimates"]["Kp"])
        assert abs(t["ultimate"]["Ku"] / Ku - 1) <= 0.03, (Ku, t["ultimate"])
        assert t["window"]["start_time"].startswith("2026-03-05T")
        # the baseline is the PI operation before this test, not the oscillation of the last
        lo, hi = t["relay"]["baseline_span_s"]
        assert hi <= t["window"]["start_s"] and (t is tests[0] or lo > starts[0] + 1000)
    # the aborted test is not dropped silently
    (rej,) = rep["rejected_tests"]
    assert rej["test"] == 2
    assert starts[1] < rej["start_s"] < starts[2]
    assert "switches only" in rej["reason"] or "period" in rej["reason"], rej
    assert rej["start_time"].startswith("2026-03-05T")


def test_a_single_back_and_forth_is_named_for_what_it_is():
    # u steps 0 -> 1 and back once: not "u never switches"
    t = np.arange(0.0, 100.0, 0.1)
    u = np.where((t > 30) & (t < 60), 1.0, 0.0)
    y = np.convolve(u, np.full(50, 1 / 50))[: t.size]
    rec = Recording(
        {"u": Signal(t, u, "u", kind="step"), "y": Signal(t, y, "y")}, SourceInfo("x.csv", "csv")
    )
    with pytest.raises(NoRelayTestError) as err:
        segment(rec)
    msg = str(err.value)
    assert "never changes" not in msg and "changes 2 time(s)" in msg, msg
