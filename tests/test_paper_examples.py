"""The paper's Examples 1, 3 and 4, simulated, written to CSV and analysed through the CLI."""

import json

import pytest
from helpers import rel_err
from paper import EXAMPLES

from relayid.io.export import write_csv
from relayid.simulate import Relay, simulate

DURATION = {"ex1": 60.0, "ex3": 100.0, "ex4": 130.0}


def _analyse(run_cli, path):
    rc, out, err = run_cli("analyze", path)
    assert rc == 0, err
    report = json.loads(out)
    assert len(report["tests"]) == 1
    return report["tests"][0], err


@pytest.fixture(scope="module")
def paper_csv(tmp_path_factory):
    """Each example at a 1 ms scan (the paper's results are continuous-time)."""
    d = tmp_path_factory.mktemp("paper")
    out = {}
    for name, ex in EXAMPLES.items():
        sim = simulate(
            ex["plant"],
            Relay(1.0, ex["delta_i"]),
            duration=DURATION[name],
            scan_time=0.001,
            pre_time=20.0,
        )
        write_csv(d / f"{name}.csv", sim.series())
        out[name] = d / f"{name}.csv"
    return out


@pytest.mark.parametrize("name", ["ex1", "ex3", "ex4"])
def test_kp_ku_wu_match_the_published_values_within_1_percent(run_cli, paper_csv, name):
    test, _ = _analyse(run_cli, paper_csv[name])
    pub = EXAMPLES[name]["published"]
    e = test["estimates"]
    for key in ("Kp", "Ku", "wu"):
        assert rel_err(e[key]["value"], pub[key]) < 0.01, (key, e[key]["value"], pub[key])
    assert test["relay"]["kind"] == "input-biased"
    assert test["relay"]["h"] == pytest.approx(1.0, rel=1e-9)
    assert test["relay"]["delta_i"] == pytest.approx(EXAMPLES[name]["delta_i"], abs=2e-4)
    assert test["relay"]["delta_o"] == pytest.approx(0.0, abs=1e-9)
    assert test["relay"]["baseline_source"] == "pre-test"


def test_example1_describing_function_kp_and_oscillation_shape(run_cli, paper_csv):
    test, _ = _analyse(run_cli, paper_csv["ex1"])
    e, pub = test["estimates"], EXAMPLES["ex1"]["published"]
    assert rel_err(e["Kp_df"]["value"], pub["Kp_df"]) < 0.05
    assert rel_err(e["a"]["value"], pub["a"]) < 0.01
    assert rel_err(e["delta_a"]["value"], pub["delta_a"]) < 0.01
    # Eq. 18 overestimates Kp by ~47 %, the area ratio is within 1 % of the true 12.8
    assert e["Kp_df"]["value"] > 1.4 * 12.8
    assert rel_err(e["Kp"]["value"], 12.8) < 0.01


def _model(test, structure):
    [m] = [m for m in test["models"] if m["structure"] == structure and m["method"] == "atv"]
    return m


def test_example3_atv_fits_within_2_percent(run_cli, paper_csv):
    test, _ = _analyse(run_cli, paper_csv["ex3"])
    f = _model(test, "fopdt")["params"]
    assert rel_err(f["tau"], 8.118) < 0.02 and rel_err(f["D"], 2.005) < 0.02
    s = _model(test, "sopdt")["params"]
    assert rel_err(s["tau1"], 8.118) < 0.02
    assert s["tau2"] < 0.05 * s["tau1"]  # "effectively a first-order system"
    checks = _model(test, "fopdt")["checks"]
    assert checks["D_observed"] == pytest.approx(2.0, abs=0.01)
    assert checks["D_calculated"] == pytest.approx(f["D"])


def test_example4_sopdt_atv_fit_within_2_percent(run_cli, paper_csv):
    test, _ = _analyse(run_cli, paper_csv["ex4"])
    s = _model(test, "sopdt")["params"]
    assert rel_err(s["tau1"], 9.14) < 0.02 and rel_err(s["tau2"], 1.044) < 0.02
    f = _model(test, "fopdt")["params"]
    assert rel_err(f["tau"], 10.82) < 0.02
    # the paper's own Eq. 30 gives D = 2.89 here (it prints 2.00): the calculated dead time
    # disagrees with the observed 2.0, which is the hint that FOPDT is the wrong structure
    assert f["D"] == pytest.approx(2.89, abs=0.05)
    assert _model(test, "fopdt")["checks"]["D_observed"] == pytest.approx(2.0, abs=0.02)


@pytest.fixture(scope="module")
def hour_csvs(tmp_path_factory):
    """Each example after an hour of noisy normal operation under PI control, and alone."""
    d = tmp_path_factory.mktemp("hour")
    out = {}
    for name, ex in EXAMPLES.items():
        kw = dict(duration=DURATION[name], scan_time=0.01, u0=40.0, y0=60.0)
        long = simulate(
            ex["plant"],
            Relay(1.0, ex["delta_i"]),
            pre_time=3600.0,
            post_time=1800.0,
            noise_std=0.003,
            test_noise_std=0.0,
            normal_pi=(0.3 / ex["plant"].gain, 10.0),
            seed=11,
            **kw,
        )
        short = simulate(ex["plant"], Relay(1.0, ex["delta_i"]), pre_time=20.0, **kw)
        write_csv(d / f"{name}_hour.csv", long.series(), None)
        write_csv(d / f"{name}_alone.csv", short.series(), None)
        out[name] = (d / f"{name}_hour.csv", d / f"{name}_alone.csv", long)
    return out


@pytest.mark.parametrize("name", ["ex1", "ex3", "ex4"])
def test_test_after_an_hour_of_noisy_operation_is_found_with_the_same_numbers(
    run_cli, hour_csvs, name
):
    hour, alone, sim = hour_csvs[name]
    t_hour, _ = _analyse(run_cli, hour)
    t_alone, _ = _analyse(run_cli, alone)
    assert t_hour["window"]["start_s"] == pytest.approx(sim.test_start, abs=0.02)
    assert t_hour["window"]["end_s"] == pytest.approx(sim.test_end, abs=0.02)
    assert t_hour["relay"]["u0"] == pytest.approx(40.0, abs=0.01)
    assert t_hour["relay"]["y0"] == pytest.approx(60.0, abs=0.002)
    pub = EXAMPLES[name]["published"]
    for key in ("Kp", "Ku", "wu"):
        v_hour, v_alone = t_hour["estimates"][key]["value"], t_alone["estimates"][key]["value"]
        assert rel_err(v_hour, v_alone) < 0.005, key
        assert rel_err(v_hour, pub[key]) < 0.01, key
    f_hour, f_alone = _model(t_hour, "fopdt")["params"], _model(t_alone, "fopdt")["params"]
    assert rel_err(f_hour["tau"], f_alone["tau"]) < 0.02
    assert rel_err(f_hour["D"], f_alone["D"]) < 0.02


def test_recording_without_a_relay_test_is_a_clear_error(run_cli, tmp_path):
    ex = EXAMPLES["ex3"]
    sim = simulate(
        ex["plant"],
        Relay(1.0, 0.05),
        duration=0.0,
        scan_time=0.05,
        pre_time=3600,
        noise_std=0.01,
        normal_pi=(0.3, 10.0),
        u0=40.0,
        y0=60.0,
    )
    path = tmp_path / "normal.csv"
    write_csv(path, sim.series())
    out_json = tmp_path / "report.json"
    rc, out, err = run_cli("analyze", path, "-o", out_json)
    assert rc == 1
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and "no relay test" in lines[0]
    assert not out_json.exists()
