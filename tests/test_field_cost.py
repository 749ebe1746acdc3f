"""Issue 30, what real recordings showed besides the answers: a test's window ends where the
test ends, ``--start/--end`` cut only what they cut, one warning entry per code, no Python
warning on stderr, and the joint fit of the switch instants keeps its accuracy on a coarse log
(its cost is measured in ``benchmarks/bench_field_cost.py``, not here)."""

from __future__ import annotations

import csv
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from helpers import REPO, SHARED, recording_of

from relayid.analyze import AnalysisOptions, analyze, analyze_file
from relayid.errors import AnalysisError
from relayid.io.archive import store_series
from relayid.io.writers import write_parquet
from relayid.plant import Plant
from relayid.records import Recording, Signal, SourceInfo
from relayid.simulate import Phase, Relay, simulate

FAST = Plant.fopdt(1.0, 5e-3, 2e-3)  # a high-bandwidth loop: Pu 7 ms


def _on_off_tests(n: int = 3, seed: int = 2):  # type: ignore[no-untyped-def]
    """``n`` short on/off relay tests (u 0 or 1, switching at y = 0.5 - a/4, the heater left
    off 0.1 s between them) on the fast plant at a 0.1 ms scan, each 0.2 s, and the true
    ultimate point."""
    Ku, wu = FAST.ultimate()
    a = 4 * 0.5 / (math.pi * Ku)
    phases: list[Phase] = []
    for _ in range(n):
        relay = Relay(0.5, -0.5 + 0.25 * a, delta_o=0.5, hysteresis=0.02 * a)
        phases += [Phase(relay, 0.2), Phase(Relay(0.0), 0.1)]
    sim = simulate(FAST, phases, scan_time=1e-4, pre_time=0.1, noise_std=0.005 * a, seed=seed)
    return sim, Ku, wu


def _fast_noisy(n: int, seed: int = 0):  # type: ignore[no-untyped-def]
    """``n`` short tests of a symmetric relay about u0 on the fast plant at a 0.2 ms scan with
    heavy noise (N/S about 0.1), logged at the scan (35 samples a period, no scan known)."""
    phases: list[Phase] = []
    for _ in range(n):
        phases += [Phase(Relay(1.0, 0.0), 0.2), Phase(Relay(0.0), 0.1)]
    return simulate(FAST, phases, scan_time=2e-4, pre_time=0.1, noise_std=0.05, seed=seed)


@pytest.fixture(scope="module")
def on_off():  # type: ignore[no-untyped-def]
    sim, Ku, wu = _on_off_tests()
    rep = analyze(recording_of(sim), AnalysisOptions(u0=0.0, y0=0.0)).to_dict()
    return sim, Ku, wu, rep


def test_a_tests_window_ends_where_the_test_ends(on_off):
    """The relay stops at one of its levels (the heater left off): each test ends within 1.5
    of its longest holds after its last switch, before the next test, not at the end of the
    recording (it ran to 0.9999 s for all three); its Pu and Ku still hold the plant's."""
    sim, Ku, wu, rep = on_off
    tests = rep["tests"]
    assert len(tests) == 3
    true_ends = [0.1 + 0.3 * k + 0.2 for k in range(3)]
    for k, t in enumerate(tests):
        sw = np.r_[t["periods"]["switches_up_s"], t["periods"]["switches_down_s"]]
        end = t["window"]["end_s"]
        # the relay's last switch, and 1.5 of its longest hold (less than a period) after it
        du = np.diff(sim.u)
        last = float(sim.t[1:][(du != 0) & (sim.t[1:] < true_ends[k] + 1e-9)][-1])
        pu = t["estimates"]["Pu"]["value"]
        assert sw.max() <= last < end <= last + 1.5 * pu, (k, end, last)
        assert end < true_ends[k] + 0.05 < sim.t[-1]  # the next test starts 0.1 s later
        # the describing function of a biased relay with hysteresis: near the plant's
        assert abs(t["estimates"]["Pu"]["value"] * wu / (2 * math.pi) - 1) < 0.05
        assert abs(t["estimates"]["Ku"]["value"] / Ku - 1) < 0.25


def test_a_window_that_holds_a_test_gives_the_same_result(on_off):
    """``--start/--end`` cut only what they cut: a window from before a test to 50 ms after
    its end gives that test the result the whole recording gives it (an --end 50 ms after a
    test's end had turned 21 periods into 9 and doubled Kp)."""
    sim, _Ku, _wu, rep = on_off
    rec = recording_of(sim)
    for k in (0, 1):
        want = rep["tests"][k]
        lo, hi = want["window"]["start_s"], want["window"]["end_s"]
        got = analyze(
            rec, AnalysisOptions(u0=0.0, y0=0.0, start=max(lo - 0.01, 0.0), end=hi + 0.05)
        )
        [g] = got.to_dict()["tests"]
        assert g["test"] == want["test"]
        assert g["window"]["end_s"] == pytest.approx(hi, abs=1e-12)
        # (the bounds are the switch instants the joint fit placed: an iterative solver's
        # result, equal to far below the 0.2 ms scan -- 1.6e-8 s apart with scipy's trf as
        # first measured, 2.2e-6 s (1.1 % of the scan, every bound alike) with scipy 1.17.1
        # and numpy 2.4.6: 2.5 % of the scan)
        gb, wb = np.asarray(g["periods"]["bounds_s"]), np.asarray(want["periods"]["bounds_s"])
        assert gb.shape == wb.shape and np.max(np.abs(gb - wb)) <= 0.025 * 2e-4
        for key in ("Pu", "Ku", "Kp", "a"):
            w, v = want["estimates"][key]["value"], g["estimates"][key]["value"]
            # (2e-5: the fitted instants behind them are the trf/LSMR solver's, converged to
            # its tolerance; they differed by 6e-8 of Pu as first measured, by 6.0e-6 of Kp
            # with scipy 1.17.1 / numpy 2.4.6; the test's noise leaves 1e-3 open)
            assert v == pytest.approx(w, rel=2e-5, abs=1e-12), (k, key, v, w)


def test_one_warning_entry_per_code_names_what_it_covers():
    """A noisy symmetric relay logged every second scan, 18 samples a period: both paper
    models fail, and u and y are both coarse -- one entry each for fit-failed and
    coarse-sampling, whose message names every model and signal it covers."""
    sim = _fast_noisy(1)
    every2 = {
        "u": Signal(sim.t[::2], sim.u[::2], "u", kind="step"),
        "y": Signal(sim.t[::2], sim.y[::2], "y"),
    }
    rec = Recording(every2, SourceInfo("every second scan", "simulation"))
    [t] = analyze(rec).to_dict()["tests"]
    codes = [w["code"] for w in t["warnings"]]
    assert len(codes) == len(set(codes)), codes
    msg = {w["code"]: w["message"] for w in t["warnings"]}
    assert "FOPDT (atv)" in msg["fit-failed"] and "SOPDT (atv)" in msg["fit-failed"]
    assert (
        msg["coarse-sampling"].startswith("u is logged")
        and "; y is logged" in msg["coarse-sampling"]
    )


def _field_recordings(tmp_path: Path) -> list[tuple[Path, dict[str, object]]]:
    """The incubator's raw recordings (where present), heater_on as 0/1, with t1 as y."""
    out = []
    for src in sorted((SHARED / "field_data" / "incubator").glob("*/*.csv")):
        if src.name == "events.csv":
            continue
        dst = tmp_path / src.name
        with src.open() as f, dst.open("w", newline="") as g:
            w = csv.writer(g)
            for row in csv.reader(f):
                w.writerow([{"True": "1", "False": "0"}.get(x, x) for x in row])
        out.append((dst, {"u": "heater_on", "y": "t1", "u0": 0.0, "y0": 22.0}))
    return out


def test_no_python_warning_on_the_corpus(tmp_path):
    """Sample logs, the simulations of the fast noisy loop (several short tests, a chattering
    relay, an on/off heater) and the incubator's recordings: no RuntimeWarning (overflow in
    exp in the joint fit of chattering switches, in a Gauss-Newton step's norm) and no other
    Python warning."""
    sims = [
        (recording_of(_fast_noisy(3, seed=1)), None),
        (recording_of(_on_off_tests(2, seed=5)[0]), AnalysisOptions(u0=0.0, y0=0.0)),
        (recording_of(
            simulate(FAST, Relay(1.0, 0.07), duration=0.22, scan_time=1e-4, pre_time=0.1,
                     noise_std=0.02, seed=3)
        ), None),
    ]  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for rec, opts in sims:
            analyze(rec, opts, jobs=1)
        for name in ("ex3_fopdt.csv", "ex4_sopdt_50ms.long.parquet"):
            analyze_file(REPO / "sample_logs" / name, jobs=1)
        for path, kw in _field_recordings(tmp_path):
            u, y = str(kw.pop("u")), str(kw.pop("y"))
            try:
                analyze_file(path, u=u, y=y, options=AnalysisOptions(**kw), jobs=1)  # type: ignore[arg-type]
            except AnalysisError:
                pass  # a refusal is a message, not a Python warning


def test_the_joint_fit_of_many_instants_keeps_its_accuracy_on_a_coarse_log(tmp_path):
    """A noise-free FOPDT relay test of 40 periods (160 switches) logged every 10th scan: the
    joint fit of the model and every switch instant (the instants' block eliminated, banded)
    puts each instant within a scan of the true switch and the model on the plant."""
    plant = Plant.fopdt(2.5, 40.0, 8.0)
    Ku, wu = plant.ultimate()
    pu = 2 * math.pi / wu
    a = 4 / (math.pi * Ku)
    scan = pu / 307.3
    sim = simulate(plant, Relay(h=1.0, delta_i=0.25 * a), duration=40 * pu, scan_time=scan,
                   u0=50.0, y0=20.0, pre_time=5 * pu)  # fmt: skip
    series = store_series(sim.t, {"OP": (sim.u, "every:10"), "PV": (sim.y, "every:10")})
    path = tmp_path / "coarse.parquet"
    import datetime as dt

    write_parquet(path, series, dt.datetime(2026, 3, 5, tzinfo=dt.timezone.utc))
    [t] = analyze_file(path, u="OP", y="PV").to_dict()["tests"]
    assert t["sampling"]["switch_instants"]["instants"] == "reconstructed"
    assert "fopdt output-error fit" in t["sampling"]["switch_instants"]["instants_fitted_by"]
    du = np.diff(sim.u)
    for got, true in (
        (t["periods"]["switches_up_s"], sim.t[1:][du > 0]),
        (t["periods"]["switches_down_s"], sim.t[1:][du < 0]),
    ):
        got = np.asarray(got)
        j = np.clip(np.searchsorted(true, got), 1, true.size - 1)
        near = np.minimum(np.abs(true[j] - got), np.abs(true[j - 1] - got))
        assert np.max(near) <= 1.05 * scan
    r = t["recommended"]
    assert r["structure"] == "fopdt"
    assert abs(r["params"]["Kp"] / 2.5 - 1) < 1e-4 and abs(r["params"]["tau"] / 40 - 1) < 1e-4
    # the relay acted up to a scan after its crossing, at a scan the log does not tell: D
    # carries that lag (0.4 scan here; the same to 1e-12 with the dense solver it replaced)
    assert abs(r["params"]["D"] - 8.0) < scan, r["params"]
    assert abs(t["ultimate"]["Ku"] / Ku - 1) < 0.01
    assert abs(t["ultimate"]["wu"] / wu - 1) < 0.01
