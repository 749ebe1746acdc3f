"""Controller forms (relayid.forms, ``relayid tune``): each form converted back to the ideal one
gives the same loop (the same frequency response, the same margins on the model), the %/% gain
by hand, the series form only where it exists, and the command on a saved report."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from relayid.forms import (
    controller_forms,
    ideal_to_parallel,
    ideal_to_series,
    parallel_to_ideal,
    percent_gain,
    resolve_form,
    series_to_ideal,
)
from relayid.plant import Plant
from relayid.tuning import Controller, margins, model_rules, ultimate_rules

SAMPLE = Path(__file__).resolve().parents[1] / "sample_logs" / "expected" / "ex4_sopdt.csv.json"

#: plants and their models: every rule's settings are converted
CASES = [
    (Plant.sopdt(1.0, 10.0, 1.0, 2.0), "sopdt", {"Kp": 1.0, "tau1": 10.0, "tau2": 1.0, "D": 2.0}),
    (Plant.fopdt(2.0, 5.0, 1.0), "fopdt", {"Kp": 2.0, "tau": 5.0, "D": 1.0}),
    (Plant((1.0,), (1.0, 0.0), 2.0, 0.1), "ipdt", {"Kv": 0.1, "D": 2.0}),
    (Plant((1.0,), (4.0, 1.0, 0.0), 1.0, 0.5), "foipdt", {"Kv": 0.5, "tau": 4.0, "D": 1.0}),
]
W = np.geomspace(1e-4, 1e3, 400)
#: docs/controller-forms.md: "each form's own equation has the ideal form's frequency response
#: to 1e-12" and "the same gain margin, phase margin and `Ms` to 1e-9"
FORM_RESPONSE_TOL = 1e-12
FORM_MARGIN_TOL = 1e-9


def _controllers():
    for plant, st, p in CASES:
        rows = model_rules(st, p) + ultimate_rules(1.5, 7.0)
        for rule, c, _ in rows:
            yield plant, rule, c


def _same_margins(plant, a: Controller, b: Controller) -> None:
    ma, mb = margins(plant, a), margins(plant, b)
    for f in ("gain_margin", "phase_margin_deg", "Ms"):
        x, y = getattr(ma, f), getattr(mb, f)
        assert (x == y) if math.isinf(x) else abs(x - y) <= FORM_MARGIN_TOL * max(1.0, abs(x)), f
    assert ma.stable == mb.stable


def test_parallel_back_to_ideal_keeps_the_loop_and_its_margins():
    n = 0
    for plant, _rule, c in _controllers():
        kp, ki, kd = ideal_to_parallel(c.Kc, c.Ti, c.Td)
        # the parallel equation, filter Tf = Td/N on the derivative, is the ideal one exactly
        s = 1j * W
        par = kp + ki / s + kd * s / (1 + (c.Td / c.N) * s)
        np.testing.assert_allclose(par, c.freqresp(W), rtol=FORM_RESPONSE_TOL)
        back = Controller(*parallel_to_ideal(kp, ki, kd), N=c.N)
        _same_margins(plant, c, back)
        n += 1
    assert n >= 30


def test_series_back_to_ideal_keeps_the_loop_and_its_margins():
    n = 0
    for plant, _rule, c in _controllers():
        if c.Ti < 4 * c.Td:
            continue
        ks, ts, ds = ideal_to_series(c.Kc, c.Ti, c.Td)
        s = 1j * W
        series = ks * (1 + 1 / (ts * s)) * (1 + ds * s)  # unfiltered: the two forms agree
        ideal = c.Kc * (1 + 1 / (c.Ti * s) + c.Td * s)
        np.testing.assert_allclose(series, ideal, rtol=FORM_RESPONSE_TOL)
        back = Controller(*series_to_ideal(ks, ts, ds), N=c.N)
        _same_margins(plant, c, back)
        n += 1
    assert n >= 25


def test_simc_pid_series_settings_come_back():
    # SIMC's PID on a SOPDT is series by design: Kc = tau1/(K 2 D), Ti = min(tau1, 8 D), Td = tau2
    c = next(c for r, c, _ in model_rules("sopdt", CASES[0][2]) if r == "SIMC" and c.kind == "PID")
    ks, ts, ds = ideal_to_series(c.Kc, c.Ti, c.Td)
    assert (ks, ts, ds) == pytest.approx((2.5, 10.0, 1.0), rel=1e-12)


def test_series_form_needs_ti_at_least_four_td():
    assert ideal_to_series(2.0, 4.0, 1.0) == pytest.approx((1.0, 2.0, 2.0))  # the double zero
    with pytest.raises(ValueError, match="Ti = 3.*< 4 Td = 4"):
        ideal_to_series(2.0, 3.0, 1.0)
    row = controller_forms({"rule": "x", "controller": "PID", "Kc": 2.0, "Ti_s": 3.0, "Td_s": 1.0})
    assert row["series"] is None and "complex zeros" in row["series_note"]
    assert row["parallel"]["Kd_s"] == pytest.approx(2.0)


def test_percent_gain_by_hand():
    # Kc 0.5 u/y, PV 20-120 (span 100), OP 4-20 (span 16): 0.5 * 100 / 16 = 3.125 %/%
    assert percent_gain(0.5, (20, 120), (4, 20)) == pytest.approx(3.125, rel=1e-15)
    assert percent_gain(2.0, (0, 150), (0, 100)) == pytest.approx(3.0, rel=1e-15)
    assert percent_gain(2.0, None, (0, 100)) is None
    with pytest.raises(ValueError, match="PV range: need LO < HI"):
        percent_gain(2.0, (5, 1), (0, 100))
    r = controller_forms(
        {"rule": "x", "controller": "PID", "Kc": 2.0, "Ti_s": 120.0, "Td_s": 6.0},
        pv_range=(0, 150),
        op_range=(0, 100),
    )
    ideal = r["ideal"]
    assert ideal["Kc_pct"] == pytest.approx(3.0) and ideal["PB_pct"] == pytest.approx(100 / 3)
    assert ideal["Ti_min"] == pytest.approx(2.0) and ideal["repeats_per_min"] == pytest.approx(0.5)
    assert ideal["Td_min"] == pytest.approx(0.1) and r["Tf_s"] == pytest.approx(0.6)
    assert r["parallel"]["Ki_per_min"] == pytest.approx(1.0)
    assert r["parallel"]["Ki_pct_per_s"] == pytest.approx(3.0 / 120)
    assert r["action"] == "reverse"


def test_form_names():
    assert resolve_form("ISA") == "ideal" and resolve_form("interacting") == "series"
    assert resolve_form("independent") == "parallel"
    assert resolve_form("siemens-pid-compact") == "siemens-pid-compact"
    with pytest.raises(ValueError, match="unknown controller form 'velocity'"):
        resolve_form("velocity")


def test_tune_on_a_saved_report_round_trips(run_cli):
    rep = json.loads(SAMPLE.read_text())
    settings = rep["tests"][0]["tuning"]["settings"]
    rc, out, err = run_cli(
        "tune", SAMPLE, "--json", "--pv-range", "0", "10", "--op-range", "0", "50"
    )
    assert rc == 0 and err == ""
    doc = json.loads(out)
    rows = doc["tests"][0]["rows"]
    assert len(rows) == len(settings)
    for r, s in zip(rows, settings, strict=True):
        assert r["ideal"]["Kc"] == s["Kc"] and r["ideal"]["Ti_s"] == s["Ti_s"]
        assert r["ideal"]["Kc_pct"] == pytest.approx(s["Kc"] * 10 / 50, rel=1e-15)
        if r["series"] is not None:
            back = series_to_ideal(r["series"]["Kc"], r["series"]["Ti_s"], r["series"]["Td_s"])
            assert back == pytest.approx((s["Kc"], s["Ti_s"], s["Td_s"]), rel=1e-12)
    rc, out, err = run_cli("tune", SAMPLE, "--form", "series")
    assert rc == 0 and out.startswith("test 0: model sopdt (output-error)")
    assert "series (interacting)" in out and "Kc in %/% needs --pv-range" in out
    rc, out, _ = run_cli("tune", SAMPLE, "--form", "siemens-pid-compact")
    assert rc == 0 and "A5E35300227-AC" in out and "TdFiltRatio" in out


def test_tune_op_range_defaults_to_percent(run_cli, tmp_path):
    rep = json.loads(SAMPLE.read_text())
    rep["tests"][0]["units"]["u"] = "%"
    p = tmp_path / "pct.json"
    p.write_text(json.dumps(rep))
    rc, out, _ = run_cli("tune", p, "--json", "--pv-range", "0", "4")
    assert rc == 0
    t = json.loads(out)["tests"][0]
    assert t["op_range"] == [0.0, 100.0]
    kc = rep["tests"][0]["tuning"]["settings"][0]["Kc"]
    assert t["rows"][0]["ideal"]["Kc_pct"] == pytest.approx(kc * 4 / 100, rel=1e-15)


@pytest.mark.parametrize(
    ("args", "said"),
    [
        (("--form", "velocity"), "--form: unknown controller form 'velocity'"),
        (("--pv-range", "5", "1"), "--pv-range must be two finite numbers LO < HI"),
        (("--test", "9"), "no test 9 in the report"),
    ],
)
def test_tune_bad_input_is_one_line(run_cli, args, said):
    rc, out, err = run_cli("tune", SAMPLE, *args)
    assert rc == 2 and out == ""
    assert said in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_tune_on_a_file_that_is_no_report(run_cli):
    csv = SAMPLE.parents[1] / "ex4_sopdt.csv"
    rc, _out, err = run_cli("tune", csv)
    assert rc == 2 and err.startswith(f"relayid: error: {csv}: not a JSON report")


def _valve_recording(unit):
    from relayid.records import Recording, Signal, SourceInfo
    from relayid.simulate import Relay, simulate

    sim = simulate(Plant.fopdt(1.0, 10.0, 2.0), Relay(1.0, 0.05), duration=80, u0=50.0, pre_time=20)
    return Recording(
        {"u": Signal(sim.t, sim.u, "u", unit=unit, kind="step"), "y": Signal(sim.t, sim.y, "y")},
        SourceInfo("valve", "simulation"),
    )


@pytest.fixture(scope="module")
def valve_reports():
    from relayid.analyze import AnalysisOptions, analyze

    pct = analyze(_valve_recording("%"), AnalysisOptions(pv_range=(0.0, 150.0))).to_dict()
    given = analyze(
        _valve_recording(None), AnalysisOptions(pv_range=[20, 120], op_range=[4, 20])
    ).to_dict()
    bare = analyze(_valve_recording(None)).to_dict()
    return pct, given, bare


def test_analysis_reports_kc_in_percent(valve_reports):
    import jsonschema

    from relayid.report import schema

    pct, given, bare = valve_reports
    for rep in valve_reports:
        jsonschema.validate(rep, schema())
    t = pct["tests"][0]["tuning"]
    assert t["form_name"] == "ideal" and t["pv_range"] == [0.0, 150.0]
    assert t["op_range"] == [0.0, 100.0] and t["op_range_source"] == "u in %"
    for s in t["settings"]:
        assert s["Kc_pct"] == pytest.approx(s["Kc"] * 150 / 100, rel=1e-15)
    t = given["tests"][0]["tuning"]
    assert t["op_range"] == [4.0, 20.0] and t["op_range_source"] == "given"
    for s in t["settings"]:
        assert s["Kc_pct"] == pytest.approx(s["Kc"] * 100 / 16, rel=1e-15)
    t = bare["tests"][0]["tuning"]
    assert t["pv_range"] is None and t["op_range"] is None and t["op_range_source"] is None
    assert all(s["Kc_pct"] is None for s in t["settings"])


def test_ranges_survive_the_report_codec(valve_reports):
    from relayid.report import Report

    pct = valve_reports[0]
    tun = Report.from_dict(pct).test(0).tuning
    assert tun.form_name == "ideal" and tun.pv_range == (0.0, 150.0)
    assert tun.op_range == (0.0, 100.0) and tun.op_range_source == "u in %"
    assert tun.settings[0].Kc_pct == pytest.approx(tun.settings[0].Kc * 1.5, rel=1e-15)
    frame = Report.from_dict(pct).tuning_frame(0)
    np.testing.assert_allclose(frame["Kc_pct"], frame["Kc"] * 1.5, rtol=1e-15)


def test_ranges_as_batch_keys(tmp_path):
    from relayid.config import load_config
    from relayid.errors import ConfigError

    p = tmp_path / "loops.toml"
    p.write_text('[[loop]]\nname = "A"\npv_range = [0, 150]\nop_range = [0, 100]\n')
    [spec] = load_config(p).loops
    assert spec.settings["analysis"] == {"pv_range": [0, 150], "op_range": [0, 100]}
    p.write_text('[[loop]]\nname = "A"\npv_range = [150, 0]\n')
    with pytest.raises(ConfigError, match=r"line 1: \[\[loop\]\] #1 'A': pv_range must be two"):
        load_config(p)
    p.write_text('[[loop]]\nname = "A"\nop_range = 100\n')
    with pytest.raises(ConfigError, match=r"op_range must be two finite numbers"):
        load_config(p)


def test_the_python_docs_example_runs(monkeypatch):
    """docs/python.md, "The tuning in a controller's form": its code runs and gives SIMC's
    series settings on the ex4 plant (Kc 2.5, Ti 10, Td 1)."""
    root = SAMPLE.parents[2]
    text = (root / "docs" / "python.md").read_text()
    start = text.index("```python\n", text.index("### The tuning in a controller's form")) + 10
    monkeypatch.chdir(root)
    ns: dict = {}
    exec(compile(text[start : text.index("```", start)], "docs/python.md", "exec"), ns)
    s = ns["forms"]["series"]
    assert (s["Kc"], s["Ti_s"], s["Td_s"]) == pytest.approx((2.5, 10.0, 1.0), rel=1e-9)


def test_the_summary_shows_kc_in_percent_with_the_ranges(valve_reports):
    from relayid.report import format_summary

    pct, _given, bare = valve_reports
    head = next(ln for ln in format_summary(pct).splitlines() if ln.lstrip().startswith("tuning"))
    assert head.split()[:5] == ["tuning", "ctrl", "Kc", "Kc", "[%/%]"]
    simc = next(ln for ln in format_summary(pct).splitlines() if ln.lstrip().startswith("SIMC"))
    kc, kc_pct = (float(x) for x in simc.split()[2:4])
    assert kc_pct == pytest.approx(kc * 1.5, rel=1e-3)  # PV 0-150, OP 0-100 (u in %)
    assert "[%/%]" not in format_summary(bare)


def test_batch_keys_reach_the_reports(run_cli, tmp_path):
    csv = SAMPLE.parents[1] / "ex4_sopdt.csv"
    cfg = tmp_path / "loops.toml"
    cfg.write_text('[[loop]]\nname = "TIC"\npv_range = [0, 10]\nop_range = [0, 50]\n')
    rc, _out, err = run_cli("batch", csv, "--out", tmp_path / "out", "--config", cfg, "-q")
    assert rc == 0, err
    [rep] = (tmp_path / "out" / "reports").glob("*.json")
    tun = json.loads(rep.read_text())["tests"][0]["tuning"]
    assert tun["pv_range"] == [0.0, 10.0] and tun["op_range"] == [0.0, 50.0]
    for s in tun["settings"]:
        assert s["Kc_pct"] == pytest.approx(s["Kc"] * 10 / 50, rel=1e-15)
