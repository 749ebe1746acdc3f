"""The walk of a recording through ``analyze`` (issue 16): after segmentation every stage --
estimate, diagnose, identify -- is entered once per analysis pass, with the test's
:class:`~relayid.records.TestWindow`, never the recording; the window holds the test's samples,
not the recording's; the report's numbers come out as the stage records hold them."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from helpers import recording_of, rel_err

import relayid.estimate as est_mod
import relayid.identify as ident_mod
import relayid.quality as quality_mod
from relayid.analyze import analyze
from relayid.estimate import Estimates
from relayid.io.archive import store_series
from relayid.plant import Plant
from relayid.records import Recording, Signal, SourceInfo, TestWindow
from relayid.simulate import Relay, simulate

PLANT = Plant.fopdt(2.0, 10.0, 2.0)


def _spy(monkeypatch: pytest.MonkeyPatch, module: Any, name: str, calls: list) -> None:
    """Record the arguments of ``module.name`` and call the real function."""
    real: Callable[..., Any] = getattr(module, name)

    def spy(*args: Any, **kwargs: Any) -> Any:
        calls.append((name, args))
        return real(*args, **kwargs)

    monkeypatch.setattr(module, name, spy)


def _walk(monkeypatch: pytest.MonkeyPatch, rec: Recording) -> tuple[list, dict]:
    calls: list = []
    _spy(monkeypatch, est_mod, "estimate", calls)
    _spy(monkeypatch, quality_mod, "diagnose", calls)
    _spy(monkeypatch, ident_mod, "identify", calls)
    return calls, analyze(rec).to_dict()


def _long_recording() -> tuple[Recording, float, float]:
    """A 12-period test with a long steady stretch after it (the window is a part of it)."""
    Ku, wu = PLANT.ultimate()
    sim = simulate(
        PLANT,
        Relay(1.0, 0.05),
        duration=12 * 2 * math.pi / wu,
        scan_time=0.05,
        pre_time=40.0,
        post_time=600.0,
    )
    return recording_of(sim), Ku, wu


def test_each_stage_is_entered_once_with_the_test_window(monkeypatch):
    rec, Ku, wu = _long_recording()
    calls, rep = _walk(monkeypatch, rec)
    assert [name for name, _a in calls] == ["estimate", "diagnose", "identify"]
    for name, args in calls:
        assert isinstance(args[0], TestWindow), name
        assert not any(isinstance(a, Recording) for a in args), name
    window = calls[0][1][0]
    assert all(args[0] is window for _n, args in calls)  # one window, handed on
    # the window holds the test (and its baseline), not the 600 s after it
    assert len(window.recording.u) < 0.8 * len(rec.u)
    assert window.recording.u.t[-1] < rec.u.t[-1] - 300
    (t,) = rep["tests"]
    assert window.recording.u.t[0] <= t["relay"]["baseline_span_s"][0]
    # diagnose and identify get the estimate stage's record
    assert isinstance(calls[1][1][1], Estimates) and isinstance(calls[2][1][1], Estimates)
    assert rel_err(t["ultimate"]["Ku"], Ku) < 1e-3 and rel_err(t["ultimate"]["wu"], wu) < 1e-3


def test_a_coarse_log_is_walked_twice_each_pass_through_every_stage_once(monkeypatch):
    """Every 10th scan: the second analysis (fitted switch instants, the model's curve between
    samples) is a second pass of the three stages, again with a window."""
    Ku, wu = PLANT.ultimate()
    sim = simulate(
        PLANT, Relay(1.0, 0.05), duration=12 * 2 * math.pi / wu, scan_time=0.02, pre_time=40.0
    )
    series = store_series(sim.t, {"u": (sim.u, "every:10"), "y": (sim.y, "every:10")})
    (tu, u), (ty, y) = series["u"], series["y"]
    rec = Recording(
        {"u": Signal(tu, u, "u", kind="step"), "y": Signal(ty, y, "y")},
        SourceInfo("every10", "simulation"),
    )
    calls, rep = _walk(monkeypatch, rec)
    names = [name for name, _a in calls]
    assert names == ["estimate", "diagnose", "identify"] * 2
    assert all(isinstance(args[0], TestWindow) for _n, args in calls)
    (t,) = rep["tests"]
    assert rel_err(t["estimates"]["Kp"]["value"], 2.0) < 0.02
    assert rel_err(t["ultimate"]["Ku"], Ku) < 0.03


def test_the_estimate_record_is_what_the_report_prints():
    rec, _Ku, _wu = _long_recording()
    from relayid.analyze import test_window
    from relayid.segment import find_relay_tests

    test = find_relay_tests(rec)[0]
    est = est_mod.estimate(TestWindow(test_window(rec, test), test))
    (t,) = analyze(rec).to_dict()["tests"]
    for key in ("Kp", "Ku", "wu", "Pu", "a", "D_observed"):
        assert t["estimates"][key]["value"] == pytest.approx(est[key].value, rel=1e-12), key
    assert len(t["per_period"]) == len(est.per_period) == est.periods.length.size
    assert np.isfinite(est.reference.sigma_y)
