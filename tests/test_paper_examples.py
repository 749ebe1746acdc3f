"""The paper's Examples 1, 3 and 4, simulated, written to CSV and analysed through the CLI."""

import json

import pytest
from helpers import rel_err
from paper import EXAMPLES

from relayid.io.writers import write_csv
from relayid.simulate import Relay, simulate

DURATION = {"ex1": 60.0, "ex3": 100.0, "ex4": 130.0}


def _analyse(run_cli, path):
    rc, out, err = run_cli("analyze", path, "-o", "-")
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


#: README (benchmarks/accuracy_paper.py's table): every printed value within 0.4 % (the paper
#: prints 3-4 digits; Example 3's second lag excepted); tested at the claim
PAPER = 0.004


@pytest.mark.parametrize("name", ["ex1", "ex3", "ex4"])
def test_kp_ku_wu_match_the_published_values(run_cli, paper_csv, name):
    test, _ = _analyse(run_cli, paper_csv[name])
    pub = EXAMPLES[name]["published"]
    e = test["estimates"]
    for key in ("Kp", "Ku", "wu"):
        assert rel_err(e[key]["value"], pub[key]) < PAPER, (key, e[key]["value"], pub[key])
    # the paper's own Kp (12.79, 0.999, 0.998) is 0.08-0.2 % low; the area ratio is exact
    assert rel_err(e["Kp"]["value"], EXAMPLES[name]["plant"].gain) < 4e-5
    assert test["relay"]["kind"] == "input-biased"
    assert test["relay"]["h"] == pytest.approx(1.0, rel=1e-9)
    assert test["relay"]["delta_i"] == pytest.approx(EXAMPLES[name]["delta_i"], abs=2e-4)
    assert test["relay"]["delta_o"] == pytest.approx(0.0, abs=1e-9)
    assert test["relay"]["baseline_source"] == "pre-test"


def test_example1_describing_function_kp_and_oscillation_shape(run_cli, paper_csv):
    test, _ = _analyse(run_cli, paper_csv["ex1"])
    e, pub = test["estimates"], EXAMPLES["ex1"]["published"]
    for key in ("Kp_df", "a", "delta_a"):
        assert rel_err(e[key]["value"], pub[key]) < PAPER, (key, e[key]["value"], pub[key])
    # Eq. 18 overestimates Kp by ~47 %, the area ratio is exact (1 ms scan)
    assert e["Kp_df"]["value"] > 1.4 * 12.8
    assert rel_err(e["Kp"]["value"], 12.8) < 4e-5


def _model(test, structure):
    [m] = [m for m in test["models"] if m["structure"] == structure and m["method"] == "atv"]
    return m


def test_example3_atv_fits_match_the_paper(run_cli, paper_csv):
    test, _ = _analyse(run_cli, paper_csv["ex3"])
    f = _model(test, "fopdt")["params"]
    assert rel_err(f["tau"], 8.118) < PAPER and rel_err(f["D"], 2.005) < PAPER
    s = _model(test, "sopdt")["params"]
    assert rel_err(s["tau1"], 8.118) < PAPER
    # "effectively a first-order system": the paper's tau2 = 0.0035; README: within 2e-4 s
    assert s["tau2"] == pytest.approx(0.0035, abs=2e-4)
    checks = _model(test, "fopdt")["checks"]
    assert checks["D_observed"] == pytest.approx(2.0, abs=0.01)
    assert rel_err(checks["D_calculated"], 2.005) < PAPER  # Eq. 30, as the paper prints it


def test_example4_sopdt_atv_fit_matches_the_paper(run_cli, paper_csv):
    test, _ = _analyse(run_cli, paper_csv["ex4"])
    s = _model(test, "sopdt")["params"]
    assert rel_err(s["tau1"], 9.14) < PAPER and rel_err(s["tau2"], 1.044) < PAPER
    f = _model(test, "fopdt")["params"]
    assert rel_err(f["tau"], 10.82) < PAPER
    # the paper's own Eq. 30 gives D = 2.89 here (it prints 2.00): the calculated dead time
    # disagrees with the observed 2.0, which is the hint that FOPDT is the wrong structure
    assert rel_err(f["D"], 2.89) < PAPER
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
