"""Historian-grade recordings (issue 11): a relay test simulated at a fine controller scan,
then stored the way archives store it -- every n-th scan, on change, exception-reported,
swinging-door compressed, rounded, u and y at other rates and phases -- written with the real
CSV (wide, with blank cells between events; long) and Parquet writers, and analysed from the
file.  Every case asserts the goal's bounds against the true plant: one relay test; area-ratio
Kp within 1 %; exact Ku, wu within 2 %; the recommended model's parameters within 5 % (FOPDT)
or 10 % (SOPDT); no noise read from the sampling."""

from __future__ import annotations

import datetime as dt
import math

import numpy as np
import pytest

from relayid.analyze import analyze, analyze_file
from relayid.io import archive, read
from relayid.io.writers import write_csv, write_parquet
from relayid.plant import Plant
from relayid.records import Recording, Signal, SourceInfo
from relayid.sampling import describe, signal_sampling, time_grid, value_step
from relayid.simulate import Relay, simulate

EPOCH = dt.datetime(2026, 3, 5, 8, tzinfo=dt.timezone.utc)
#: docs/benchmarks.md (sampling), the goal for noise-free logs up to Pu/15: Kp within 1 %, the
#: exact Ku, wu within 2 %, the recommended model within 5 % (FOPDT) / 10 % (SOPDT)
KP_GOAL, ULTIMATE_GOAL, FOPDT_GOAL, SOPDT_GOAL = 0.01, 0.02, 0.05, 0.10

PLANTS = {
    "fopdt-lag": (Plant.fopdt(2.5, 40.0, 8.0), "fopdt"),
    "fopdt-delay": (Plant.fopdt(1.0, 5.0, 10.0), "fopdt"),
    "sopdt": (Plant.sopdt(2.0, 30.0, 5.0, 4.0), "sopdt"),
    "negative": (Plant.sopdt(-0.8, 12.0, 3.0, 1.5), "sopdt"),
    "lag4": (Plant.lags(1.5, [5.0, 5.0, 5.0, 5.0]), None),
}
_SIMS: dict[tuple[str, float], tuple] = {}


def _test_of(name: str, h: float = 1.0):  # type: ignore[no-untyped-def]
    """The scan-rate relay test of a plant (300 scans a period, input bias 0.25 a, 20 periods,
    5 periods of steady baseline), its oscillation amplitude and its true ultimate point."""
    key = (name, h)
    if key not in _SIMS:
        plant, _ = PLANTS[name]
        Ku, wu = Plant(plant.num, plant.den, plant.delay, abs(plant.gain)).ultimate()
        pu = 2 * math.pi / wu
        a = 4 * h / (math.pi * Ku)
        sim = simulate(
            plant,
            Relay(h=h, delta_i=0.25 * a),
            duration=20 * pu,
            scan_time=pu / 307.3,
            u0=50.0,
            y0=20.0,
            pre_time=5 * pu,
            action=1 if plant.gain > 0 else -1,
        )
        _SIMS[key] = (sim, a, Ku, wu)
    return _SIMS[key]


def _store(case: str, a: float) -> tuple[str, str, int | None]:
    """(rule for u, rule for y, digits) of a storage case."""
    if case.startswith("every:"):
        return case, case, None
    if case == "rates":  # u every 10th scan, y every 4th from the scan after
        return "every:10", "every:4:1", None
    if case == "exception":  # u on change, y deadband 0.5 % of a (PI-style, with previous)
        return "on-change", f"deadband:{0.005 * a!r}", None
    if case.startswith("sd:"):  # u on change, y swinging door, deviation in % of a
        return "on-change", f"swinging-door:{float(case[3:]) / 100 * a!r}", None
    if case == "round4":
        return "every:10", "every:10", 4
    raise AssertionError(case)


def _write(tmp_path, sim, store, fmt):  # type: ignore[no-untyped-def]
    ru, ry, digits = store
    series = archive.store_series(
        sim.t, {"TIC101.OP": (sim.u, ru), "TIC101.PV": (sim.y, ry)}, digits=digits
    )
    if fmt == "parquet":
        path = tmp_path / "log.parquet"
        write_parquet(path, series, EPOCH)
    elif fmt == "csv-wide":  # signals on their own timestamps: blank cells between events
        path = tmp_path / "log.csv"
        write_csv(path, series, EPOCH, time_style="iso")
    else:  # a PI-style long export
        path = tmp_path / "log.csv"
        write_csv(path, series, EPOCH, layout="long", time_style="historian", quality="text")
    return path


MATRIX = [
    ("sopdt", "every:1", "parquet"),
    ("fopdt-lag", "every:2", "parquet"),
    ("fopdt-lag", "every:20", "csv-wide"),
    ("fopdt-lag", "exception", "csv-long"),
    ("fopdt-lag", "sd:2", "csv-wide"),
    ("fopdt-delay", "every:10", "csv-long"),
    ("fopdt-delay", "rates", "csv-wide"),
    ("fopdt-delay", "sd:1", "parquet"),
    ("sopdt", "every:5", "csv-wide"),
    ("sopdt", "every:20", "parquet"),
    ("sopdt", "exception", "csv-long"),
    ("sopdt", "sd:0.5", "parquet"),
    ("negative", "every:2", "csv-long"),
    ("negative", "every:20", "parquet"),
    ("negative", "sd:2", "csv-wide"),
    ("lag4", "every:10", "parquet"),
    ("lag4", "exception", "csv-long"),
    ("lag4", "sd:1", "csv-wide"),
    ("fopdt-lag", "round4", "parquet"),
    ("sopdt", "round4", "csv-wide"),
]


@pytest.mark.parametrize(("plant", "storage", "fmt"), MATRIX, ids=lambda x: str(x))
def test_stored_log_gives_the_true_plant(tmp_path, plant, storage, fmt):
    # rounding to 4 significant digits of y ~ 20 is a step of 0.01: a relay of h = 2 makes it
    # about 1 % of the amplitude, as on a temperature loop swinging by 1 degree
    h = 2.0 if storage == "round4" else 1.0
    sim, a, Ku, wu = _test_of(plant, h)
    true_plant, structure = PLANTS[plant]
    path = _write(tmp_path, sim, _store(storage, a), fmt)
    rep = analyze_file(path, u="TIC101.OP", y="TIC101.PV").to_dict()
    assert len(rep["tests"]) == 1, [t["window"] for t in rep["tests"]]
    t = rep["tests"][0]
    kp = t["estimates"]["Kp"]["value"]
    # docs/benchmarks.md (sampling): the bounds are Kp 1 %, Ku / wu 2 %, the model's parameters
    # 5 % (FOPDT) / 10 % (SOPDT): the claim itself, per storage (the table's rows, measured)
    assert abs(kp / true_plant.dc_gain - 1) <= KP_GOAL, kp
    ult = t.get("ultimate")
    if ult is None and structure is None:
        # the SOPDT of the fourth-order lag logged every 10th scan: its exact point is 0.5 %
        # from the truth, but the interval its covariance gives is +-54 %: withheld as
        # ultimate-uncertain (issue 31: an interval wider than +-50 % is not a point to tune on)
        assert "ultimate-uncertain" in {w["code"] for w in t["warnings"]}
    else:
        assert abs(ult["Ku"] / Ku - 1) <= ULTIMATE_GOAL, ult
        assert abs(ult["wu"] / wu - 1) <= ULTIMATE_GOAL, ult
    rec = t["recommended"]
    if structure is None:
        # no FOPDT or SOPDT is the fourth-order lag: a SOPDT replays its test to about 5 %,
        # recommended or refused by the gate depending on the storage; a refusal says why
        # and gives no model-based tuning
        if rec is None:
            assert t["trust"]["reason"]
            rows = (t.get("tuning") or {}).get("settings") or []
            assert all(r["source"] == "ultimate" for r in rows)
        return
    assert rec is not None, t["trust"]
    assert t["trust"]["trusted"]
    if structure is not None:
        assert rec["structure"] == structure
        tol = FOPDT_GOAL if structure == "fopdt" else SOPDT_GOAL
        p = rec["params"]
        truth = {"Kp": true_plant.gain, "D": true_plant.delay}
        if structure == "fopdt":
            truth["tau"] = true_plant.den[0]
        else:
            t1, t2 = sorted(-1 / np.roots(true_plant.den).real, reverse=True)
            truth.update(tau1=t1, tau2=t2)
        for k, v in truth.items():
            assert abs(p[k] / v - 1) <= tol, (k, p[k], v)
    # nothing read from the sampling as noise, drift or a phase change
    codes = {w["code"] for w in t["warnings"]}
    assert not codes & {"noisy-amplitude", "drift", "phase-skipped", "no-trusted-model"}, codes
    assert t["noise"]["noise_to_signal"] is not None
    # no claim: the rounding's (step / sqrt(12) of a ~ 1 %) or nothing's noise, a sanity bound
    assert t["noise"]["noise_to_signal"] < (0.01 if storage == "round4" else 0.003)
    kinds = t["sampling"]
    ru, ry, _ = _store(storage, a)
    pu = 2 * math.pi / wu
    if ry.startswith("every") and kinds["y"]["interval_s"] > pu / 20:
        assert "coarse-sampling" in codes
    if ry.startswith("swinging"):
        assert "compressed-signal" in codes
    assert kinds["u"]["kind"] == ("on-change" if ru == "on-change" else "regular")
    assert kinds["y"]["kind"] == ("regular" if ry.startswith("every") else kinds["y"]["kind"])
    if ry.startswith("swinging"):
        assert kinds["y"]["kind"] in ("compressed", "mixed")


def test_the_issue_rows(tmp_path):
    """The five logs of the issue's table, as a new user would write them."""
    cases = [
        # FOPDT 2.5 e^-8s/(40s+1), 0.1 s scan, every 1 s, wide CSV: one test, Kp 2.5, Ku 3.40
        (Plant.fopdt(2.5, 40, 8), Relay(h=2, delta_i=0.27), 0.1, 500, "every:10", "every:10"),
        # SOPDT -0.8 e^-1.5s/((12s+1)(3s+1)), 0.05 s scan, every 0.2 s
        (Plant.sopdt(-0.8, 12, 3, 1.5), Relay(h=2, delta_i=0.1), 0.05, 300, "every:4", "every:4"),
        # SOPDT 2 e^-4s/((30s+1)(5s+1)), 0.1 s scan, every 2 s (14 samples a period)
        (Plant.sopdt(2, 30, 5, 4), Relay(h=1, delta_i=0.15), 0.1, 600, "every:20", "every:20"),
        # lag-dominant FOPDT, y swinging-door compressed (1 % of a ~ 0.001), u on change
        (Plant.fopdt(1.0, 50, 3), Relay(h=2, delta_i=0.05), 0.1, 400, "on-change", "sd"),
    ]
    for plant, relay, ts, dur, ru, ry in cases:
        pre = 400.0 if ry == "sd" else 200.0
        y0 = 62.0 if ry == "sd" else 20.0
        sim = simulate(
            plant,
            relay,
            duration=dur,
            scan_time=ts,
            u0=50.0,
            y0=y0,
            pre_time=pre,
            action=1 if plant.gain > 0 else -1,
        )
        ry = "swinging-door:0.001" if ry == "sd" else ry
        series = archive.store_series(sim.t, {"TIC.OP": (sim.u, ru), "TIC.PV": (sim.y, ry)})
        path = tmp_path / "issue.csv"
        write_csv(path, series, EPOCH, time_style="iso")
        rep = analyze_file(path, u="TIC.OP", y="TIC.PV").to_dict()
        assert len(rep["tests"]) == 1
        t = rep["tests"][0]
        Ku, wu = Plant(plant.num, plant.den, plant.delay, abs(plant.gain)).ultimate()
        # the sampling table's bounds (docs/benchmarks.md: Kp 1 %, Ku 2 %, the model 5 %)
        assert abs(t["estimates"]["Kp"]["value"] / plant.dc_gain - 1) < KP_GOAL
        assert abs(t["ultimate"]["Ku"] / Ku - 1) < ULTIMATE_GOAL
        assert t["recommended"] is not None
        assert abs(t["recommended"]["params"]["Kp"] / plant.dc_gain - 1) < FOPDT_GOAL
        assert t["relay"]["baseline_source"] == "pre-test"
        assert abs(t["relay"]["y0"] - y0) < 1e-3  # no claim: a sanity bound on the baseline


def test_the_fourth_order_lag_exception_log_prints_no_wild_tuning(tmp_path, run_cli):
    """The issue's worst row: 1.5/(5s+1)^4, PI-style long CSV, u on change, y deadband
    0.002.  relayid 0.1 recommended FOPDT Kp 0.278, tau 0.027 s and printed Ziegler-Nichols
    Kc 58,900; now every printed controller gain is that of a model within a few per cent of
    the plant's ultimate point."""
    plant = Plant.lags(1.5, [5.0, 5.0, 5.0, 5.0])
    sim = simulate(
        plant, Relay(h=1, delta_i=0.1), duration=600, scan_time=0.1, u0=50.0, y0=20.0, pre_time=200
    )
    series = archive.store_series(
        sim.t, {"TIC.OP": (sim.u, "on-change"), "TIC.PV": (sim.y, "deadband:0.002")}
    )
    path = tmp_path / "pi.csv"
    write_csv(path, series, EPOCH, layout="long", time_style="historian", quality="text")
    out = tmp_path / "r.json"
    rc, _, err = run_cli("analyze", path, "--u", "TIC.OP", "--y", "TIC.PV", "-o", out)
    assert rc == 0
    import json

    t = json.loads(out.read_text())["tests"][0]
    Ku, _wu = plant.ultimate()
    # the sampling table's bounds (docs/benchmarks.md: Ku 2 %; the model's Kp 5 %)
    assert abs(t["ultimate"]["Ku"] / Ku - 1) < ULTIMATE_GOAL
    assert t["recommended"] is not None and t["recommended"]["params"]["Kp"] == pytest.approx(
        1.5, rel=FOPDT_GOAL
    )
    for row in t["tuning"]["settings"]:
        assert 0 < row["Kc"] < Ku, row  # no controller gain beyond the ultimate gain
    assert "Kc 5" not in err


# -- the trust gate --------------------------------------------------------------------------


_INVERSE: dict[int, tuple] = {}


def _inverse_response_log(every: int = 1):  # type: ignore[no-untyped-def]
    """A plant with an inverse response, e^{-2s} (1 - 5s)/((10s + 1)(3s + 1)): no FOPDT or
    SOPDT replays its relay test.  The recording and its report (cached)."""
    if every in _INVERSE:
        return _INVERSE[every]
    plant = Plant((-5.0, 1.0), (30.0, 13.0, 1.0), 2.0, 1.0)
    Ku, wu = plant.ultimate()
    pu = 2 * math.pi / wu
    a = 4 / (math.pi * Ku)
    sim = simulate(
        plant,
        Relay(h=1, delta_i=0.25 * a),
        duration=12 * pu,
        scan_time=pu / 200,
        pre_time=3 * pu,
        u0=50.0,
        y0=20.0,
    )
    sl = slice(None, None, every)
    rec = Recording(
        {
            "u": Signal(sim.t[sl], sim.u[sl], "u", kind="step"),
            "y": Signal(sim.t[sl], sim.y[sl], "y"),
        },
        SourceInfo("inverse.csv", "simulation"),
    )
    _INVERSE[every] = (rec, analyze(rec).to_dict())
    return _INVERSE[every]


@pytest.mark.parametrize("every", [1, 8])
def test_a_model_that_fails_its_own_checks_is_not_recommended(every):
    _rec, rep = _inverse_response_log(every)
    t = rep["tests"][0]
    assert t["recommended"] is None
    trust = t["trust"]
    assert trust["trusted"] is False and trust["candidates"]
    assert all(not c["trusted"] for c in trust["candidates"])
    assert "replay misses" in trust["reason"] or "misses the measured harmonic" in trust["reason"]
    codes = [w["code"] for w in t["warnings"]]
    assert "no-trusted-model" in codes
    # no model-based tuning; the ultimate-point rows say which point they use, no margins
    rows = (t.get("tuning") or {}).get("settings") or []
    assert rows and all(r["source"] == "ultimate" for r in rows)
    assert all(r["gain_margin"] is None and r["stable"] is None for r in rows)
    assert t["tuning"]["model"] is None
    assert (
        "measured" in t["tuning"]["ultimate_point"] or "describing" in t["tuning"]["ultimate_point"]
    )


def test_the_terminal_batch_and_figure_say_no_model_is_trusted(tmp_path, run_cli):
    from relayid.batch import summarize
    from relayid.report import Report, format_summary

    _rec, rep = _inverse_response_log(1)
    text = format_summary(rep)
    assert "no model is recommended: none passes relayid's own checks" in text
    assert " model\n" not in text and "  model" not in text.split("tuning")[-1]
    row = summarize(Report.from_dict(rep))
    assert row.get("model") is None
    assert row["model_reason"].startswith("no trusted model")
    import jsonschema

    from relayid.report import schema

    jsonschema.validate(rep, schema())  # recommended: null is a valid report


# -- the pieces ------------------------------------------------------------------------------


def test_swinging_door_keeps_every_sample_within_its_deviation():
    t = np.arange(0, 200, 0.1)
    v = np.sin(t / 7.0) + 0.3 * np.sin(t / 2.3)
    for dev in (0.001, 0.01, 0.05):
        ta, va = archive.swinging_door(t, v, dev)
        assert ta[0] == t[0] and ta[-1] == t[-1]
        # the classic algorithm archives the last value, not a point on the doors: the line
        # between archived points passes within twice the deviation of every value
        err = np.max(np.abs(np.interp(t, ta, va) - v))
        assert dev < err <= 2 * dev * (1 + 1e-9)
        assert ta.size < t.size
    flat = np.full(4000, 62.0)
    ta, va = archive.swinging_door(np.arange(4000.0), flat, 0.01)
    assert ta.tolist() == [0.0, 3999.0]  # a flat stretch is its two end points


def test_exception_report_keeps_the_value_before_each_exception():
    t = np.arange(100.0)
    v = np.r_[np.zeros(50), np.linspace(0, 1, 50)]
    ta, va = archive.exception_report(t, v, 0.1)
    assert np.max(np.abs(np.interp(t, ta, va) - v)) <= 0.1 + 1e-12
    assert ta[0] == 0 and ta[-1] == 99


def test_storage_rules_are_parsed_never_evaluated():
    assert archive.parse_store("every:5:2") == ("every", (5.0, 2.0))
    for bad in ("every:2.5", "every", "swinging-door:-1", "__import__('os')", "deadband:x"):
        with pytest.raises(ValueError):
            archive.parse_store(bad)
    assert archive.round_significant(np.array([62.3456, -0.0012345, 0.0]), 4).tolist() == [
        62.35,
        -0.001234,
        0.0,
    ]


def test_time_grid_of_signals_at_other_phases():
    assert time_grid(np.arange(0, 100, 1.0)) == pytest.approx(1.0)
    both = np.unique(np.r_[np.arange(0, 100, 1.0), np.arange(0.3, 100, 1.0)])
    assert time_grid(both) == pytest.approx(0.1)
    assert time_grid(np.array([0.0, 0.1])) is None
    assert time_grid(np.array([0.0, 0.1, 0.1 * math.pi])) is None  # no common grid


def test_sampling_models_are_inferred_from_the_data():
    sim, a, _Ku, _wu = _test_of("fopdt-lag")
    u = Signal(*archive.on_change(sim.t, sim.u), "u", kind="step")
    y = Signal(*archive.swinging_door(sim.t, sim.y, 0.01 * a), "y")
    rec = Recording({"u": u, "y": y}, SourceInfo("x", "simulation"))
    s = describe(rec)
    assert s.signals["u"].kind == "on-change"
    assert s.signals["y"].kind == "compressed"
    assert s.scan_s == pytest.approx(sim.scan_time, rel=1e-6)  # from the archive's timestamps
    reg = Signal(sim.t[::10], sim.y[::10], "y")
    assert signal_sampling(reg).kind == "regular"
    assert signal_sampling(reg).interval_s == pytest.approx(10 * sim.scan_time)
    # a lost stretch of data leaves a regular log regular (the gap rule rejects its period)
    keep = np.ones(reg.t.size, bool)
    keep[300:320] = False
    assert signal_sampling(Signal(reg.t[keep], reg.values[keep], "y")).kind == "regular"
    # a regular log is silent about the scan
    rr = Recording(
        {"u": Signal(sim.t[::10], sim.u[::10], "u", kind="step"), "y": reg},
        SourceInfo("x", "simulation"),
    )
    assert describe(rr).scan_s is None


def test_reconstructed_switches_land_within_the_scan_of_the_true_ones(tmp_path):
    sim, _a, _Ku, _wu = _test_of("fopdt-lag")
    du = np.diff(sim.u)
    true_up, true_dn = sim.t[1:][du > 0], sim.t[1:][du < 0]
    path = _write(tmp_path, sim, ("every:20", "every:20", None), "parquet")
    t = analyze(read(path, u="TIC101.OP", y="TIC101.PV")).to_dict()["tests"][0]
    info = t["sampling"]["switch_instants"]
    assert info["instants"] == "reconstructed"
    for got, true in (
        (t["periods"]["switches_up_s"], true_up),
        (t["periods"]["switches_down_s"], true_dn),
    ):
        got = np.array(got)
        j = np.clip(np.searchsorted(true, got), 1, true.size - 1)
        near = np.minimum(np.abs(true[j] - got), np.abs(true[j - 1] - got))
        # the log keeps one scan in 20; each instant is found to within one scan
        assert np.max(near) <= 1.05 * sim.scan_time


def test_the_scan_time_given_places_the_switches_on_the_scan(tmp_path, run_cli):
    """``--scan-time``: a log of every 5th scan has its switches reconstructed and moved to
    the controller's scan; a negative scan is a usage error."""
    sim, a, Ku, wu = _test_of("fopdt-lag")
    path = _write(tmp_path, sim, ("every:5", "every:5", None), "parquet")
    out = tmp_path / "r.json"
    rc, _out, err = run_cli(
        "analyze",
        path,
        "--u",
        "TIC101.OP",
        "--y",
        "TIC101.PV",
        "--scan-time",
        repr(sim.scan_time),
        "-o",
        out,
        "-q",
    )
    assert rc == 0, err
    import json

    t = json.loads(out.read_text())["tests"][0]
    assert t["sampling"]["scan_s"] == pytest.approx(sim.scan_time)
    assert t["sampling"]["switch_instants"]["instants"] == "reconstructed"
    assert abs(t["estimates"]["Kp"]["value"] / 2.5 - 1) < 0.01  # the sampling table's Kp bound
    rc, _out, err = run_cli("analyze", path, "--scan-time", "-1", "-q")
    assert rc == 2 and "scan_time must be a positive" in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("plant", "storage"),
    [("fopdt-lag", "round4"), ("sopdt", "round4"), ("lag4", "every:20")],
    ids=str,
)
def test_a_kp_the_log_cannot_pin_says_so_and_its_interval_holds_the_gain(tmp_path, plant, storage):
    # h = 1: rounding y ~ 20 to 4 digits is a step of 2.7 % (FOPDT) and 3.6 % (SOPDT) of a;
    # the fourth-order lag has no FOPDT/SOPDT to fit the instants with
    sim, a, _Ku, _wu = _test_of(plant, 1.0)
    true_plant, _structure = PLANTS[plant]
    path = _write(tmp_path, sim, _store(storage, a), "parquet")
    t = analyze_file(path, u="TIC101.OP", y="TIC101.PV").to_dict()["tests"][0]
    kp = t["estimates"]["Kp"]
    lo, hi = kp["ci95"]
    assert lo <= true_plant.dc_gain <= hi, kp
    assert kp["switch_instants"]["relative_half_width"] > 0
    codes = {w["code"] for w in t["warnings"]}
    err = abs(kp["value"] / true_plant.dc_gain - 1)
    # the sampling table's Kp bound (docs/benchmarks.md: 1 %)
    if err > 0.01:  # the goal's bound missed: the report must say the log cannot pin Kp
        assert "kp-instants-uncertain" in codes, (err, kp)
        assert kp["switch_instants"]["relative_half_width"] >= err
    if storage == "round4":
        assert "quantised-y" in codes
    if plant == "fopdt-lag":  # the rounding no longer collapses the switch brackets
        assert err <= 0.01, kp


def test_a_kp_the_log_interval_locks_out_is_null_not_a_number(tmp_path):
    """A biased relay whose period (75 s, on a 0.5 s scan) is exactly 25 log intervals of 3 s:
    every switch is seen at the same phase of the log, the brackets never narrow, and the
    instants they allow move the net input area through zero (Kp was -1.31 +- 1.4 for a true
    2.0, the range of Kp at the corners [-1.32, 1.43] missing it).  Kp is then undetermined:
    null, with the reason, no interval made up, and no model-based tuning."""
    from helpers import recording_of  # noqa: F401  (the tests' path)
    from test_multi_tests import _block

    from relayid.io.archive import store_series

    sim, _Ku, _wu = _block(2.0, 1, pi_time=300.0)
    t, u, y = sim.t[::2], sim.u[::2], sim.y[::2]
    series = store_series(t, {"TIC.OP": (u, "every:3"), "TIC.PV": (y, "every:3")})
    path = tmp_path / "locked.parquet"
    write_parquet(path, series, dt.datetime(2026, 3, 5, tzinfo=dt.timezone.utc))
    test = analyze_file(path, u="TIC.OP", y="TIC.PV").to_dict()["tests"][0]
    kp = test["estimates"]["Kp"]
    assert kp["value"] is None and kp["ci95"] is None, kp
    si = kp["switch_instants"]
    assert si["undetermined"] is True
    lo, hi = si["input_area_range"]
    assert lo < 0 < hi
    msg = next(w["message"] for w in test["warnings"] if w["code"] == "kp-instants-uncertain")
    assert "undetermined" in msg
    assert all(row["Kp"] is None for row in test["convergence"])
    # no model rests on it: the only tuning is the measured ultimate point's (Ku, Pu)
    assert test.get("recommended") is None and test["tuning"]["model"] is None
    assert {s["source"] for s in test["tuning"]["settings"]} == {"ultimate"}


def test_a_model_held_at_fitted_instants_keeps_their_uncertainty(tmp_path):
    """Noise N/S 0.01 on a log of every 10th scan: the dead time shares an unknown relay lag
    with the instants, and the model held at the fitted instants inherits the joint fit's
    covariance (held alone, D came out 8.048 +- 0.003 for a true 8)."""
    plant = Plant.fopdt(2.5, 40.0, 8.0)
    Ku, wu = plant.ultimate()
    pu = 2 * math.pi / wu
    a = 4 / (math.pi * Ku)
    sim = simulate(
        plant,
        Relay(h=1.0, delta_i=0.25 * a, hysteresis=0.03 * a),
        duration=20 * pu,
        scan_time=pu / 307.3,
        u0=50.0,
        y0=20.0,
        pre_time=5 * pu,
        noise_std=0.01 * a,
        seed=1,
    )
    path = _write(tmp_path, sim, ("every:10", "every:10", None), "parquet")
    t = analyze_file(path, u="TIC101.OP", y="TIC101.PV").to_dict()["tests"][0]
    rec = t["recommended"]
    assert rec is not None and rec["structure"] == "fopdt"
    m = next(m for m in t["models"] if (m["structure"], m["method"]) == ("fopdt", "output-error"))
    assert "joint fit" in m["fit_quality"]["covariance"]
    for k, v in {"Kp": 2.5, "tau": 40.0, "D": 8.0}.items():
        assert m["ci95"][k][0] <= v <= m["ci95"][k][1], (k, m["params"][k], m["ci95"][k])
    lo, hi = t["estimates"]["Kp"]["ci95"]
    assert lo <= 2.5 <= hi
    assert t["ultimate"]["Ku_ci95"][0] <= Ku <= t["ultimate"]["Ku_ci95"][1]


def test_value_step_finds_rounding_and_adc_steps():
    rng = np.random.default_rng(3)
    v = 20 + 0.3 * np.sin(np.linspace(0, 60, 2000)) + 0.001 * rng.standard_normal(2000)
    assert value_step(v) is None  # stored as measured
    assert value_step(np.round(v, 2)) == pytest.approx(0.01)
    # an ADC of 12 bits over 0-150 with an offset: steps of 150/4096, not a decimal
    adc = 3.7 + np.round((v - 3.7) / (150 / 4096)) * (150 / 4096)
    assert value_step(adc) == pytest.approx(150 / 4096, rel=1e-6)


def test_switch_instants_solver_finds_the_first_crossing_to_float_resolution():
    """The multisection behind the reconstructed switch instants: each bracket's first
    crossing, to a few ulps of the times (a month's times are ~2.6e6 s), also when the
    function crosses five times inside the bracket (noise on y)."""
    from relayid.switching import _first_past

    rng = np.random.default_rng(3)
    base = np.sort(np.r_[10.0, 2.6e6, rng.uniform(0, 2.6e6, 30)])
    root = base + rng.uniform(0.01, 0.99, base.size)
    calls = []

    def g(q):
        calls.append(q.size)
        return q - root[np.searchsorted(base, q) - 1]

    b = _first_past(g, base, base + 1.0)
    ulp = np.spacing(base + 1.0)
    assert np.all(b >= root) and np.all(b - root <= 8 * ulp)
    # 16 sections a step: the steps to shrink 1 s to 4 ulps of the smallest time (t = 10 s)
    assert len(calls) <= math.ceil(math.log(1.0 / (4 * np.spacing(11.0)), 16))
    # -cos(5 pi x) rises through zero at x = 0.1, falls at 0.3, rises at 0.5 ...: the first
    first = _first_past(lambda q: -np.cos(5 * np.pi * (q - 100.0)), np.r_[100.0], np.r_[101.0])
    assert abs(first[0] - 100.1) < 1e-12


def test_a_model_whose_gain_misses_the_area_ratio_kp_is_not_trusted():
    """The biased relay's point at w = 0: on the inverse-response plant (true gain 1) logged
    every 8th scan, every non-integrating candidate is checked against the area-ratio Kp, and
    each whose gain misses it by more than its tolerance is refused for that reason."""
    _rec, rep = _inverse_response_log(8)
    t = rep["tests"][0]
    kp = t["estimates"]["Kp"]
    assert kp["ci95"][0] < 1.0 < kp["ci95"][1]  # the measured Kp holds the true gain
    checked = [c for c in t["trust"]["candidates"] if "gain" in c]
    assert checked
    for c in checked:
        g = c["gain"]
        half = 0.5 * (kp["ci95"][1] - kp["ci95"][0]) / kp["value"]
        assert g["tolerance"] == pytest.approx(max(0.15, 3 * half), rel=1e-12)
        assert g["ok"] is (g["rel_error"] <= g["tolerance"])
        if not g["ok"]:
            assert not c["trusted"] and "misses the area-ratio Kp" in c["reason"]
    assert any(not c["gain"]["ok"] for c in checked)
