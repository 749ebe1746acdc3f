"""``relayid tests`` (the tests of a recording, segmentation only) and ``relayid compare`` (the
change of each estimate between two reports' tests), on the sample logs and their committed
reports; the significance against a hand computation of history's rule."""

from __future__ import annotations

import json
import math

import pytest
from helpers import REPO, load_json

SAMPLES = REPO / "sample_logs"
EXPECTED = SAMPLES / "expected"


@pytest.mark.parametrize("name", ["ex4_sopdt.csv", "ex1_wood_berry.parquet", "ex4_sopdt_50ms.bag"])
def test_tests_lists_what_the_report_found(run_cli, name):
    """Each phase's times, relay levels and kind, settled periods and mean period are those of
    the committed report (the analysis segments the same way)."""
    rep = load_json(EXPECTED / f"{name}.json")
    rc, out, err = run_cli("tests", SAMPLES / name, "--json")
    assert rc == 0, err
    doc = json.loads(out)
    assert doc["tests_found"] == rep["tests_found"]
    assert len(doc["phases"]) == len(rep["tests"])
    for p, t in zip(doc["phases"], rep["tests"], strict=True):
        assert (p["test"], p["phase"]) == (t["test"], t["phase"])
        assert p["start_s"] == pytest.approx(t["window"]["start_s"], abs=1e-9)
        assert p["end_s"] == pytest.approx(t["window"]["end_s"], abs=1e-9)
        assert p["start_time"] == t["window"]["start_time"]
        for k in ("kind", "u_high", "u_low", "h", "baseline_source"):
            assert p[k] == t["relay"][k], k
        assert p["delta_i"] == pytest.approx(t["relay"]["delta_i"], rel=1e-9)
        assert p["periods"] == t["periods"]["count"]
        assert p["Pu_s"] == pytest.approx(t["estimates"]["Pu"]["value"], rel=1e-9)
    assert doc["rejected"] == []


def test_tests_table_has_one_line_per_phase(run_cli):
    rc, out, err = run_cli("tests", SAMPLES / "ex3_fopdt.csv")
    assert rc == 0, err
    lines = out.splitlines()
    assert "1 relay test found, 1 analysable" in lines[0]
    assert lines[1].split()[:2] == ["test", "phase"]
    row = lines[2].split()
    # test 0, phase 0, 30-180 s, input-biased relay 49/51, 20 settled periods of 7.3655 s
    # (the start time shown with its zone: the file's times are UTC, said as such)
    assert row[:9] == ["0", "0", "30", "180", "2026-03-05", "08:00:30", "UTC", "input-biased", "49"]
    assert row[9:13] == ["51", "0.05", "20", "7.3655"]


def test_tests_of_a_recording_without_a_relay_test_exit_1(run_cli, tmp_path):
    f = tmp_path / "flat.csv"
    f.write_text("t,u,y\n" + "".join(f"{i},50,{20 + 0.01 * i}\n" for i in range(200)))
    rc, out, err = run_cli("tests", f, "--u", "u", "--y", "y")
    assert rc == 1 and out == ""
    assert err.count("\n") == 1 and str(f) in err and "Traceback" not in err


def _hand(a: float, ca: list[float], b: float, cb: list[float]) -> bool:
    """History's rule by hand: |b - a| beyond the root sum of squares of the half-widths."""
    ha, hb = (ca[1] - ca[0]) / 2, (cb[1] - cb[0]) / 2
    return abs(b - a) > math.sqrt(ha * ha + hb * hb)


def _reported(t: dict, name: str) -> tuple[float | None, list[float] | None]:
    """A quantity of a report entry as the report itself gives it."""
    if name in ("Kp", "Ku", "wu", "Pu"):
        e = t["estimates"][name]
        return e["value"], e["ci95"]
    if name.endswith("_exact"):
        k = name.removesuffix("_exact")
        return t["ultimate"][k], t["ultimate"][f"{k}_ci95"]
    p = name.removeprefix("model.")
    rec = t["recommended"]
    (fit,) = [
        m for m in t["models"] if (m["structure"], m["method"]) == (rec["structure"], rec["method"])
    ]
    return fit["params"][p], fit["ci95"][p]


@pytest.mark.parametrize(
    "a,b",
    [
        ("ex4_sopdt.csv", "ex4_sopdt_50ms.mcap"),  # the same plant, logged at 10 ms and 50 ms
        ("ex3_fopdt.csv", "ex4_sopdt.csv"),  # two plants: different recommended models
    ],
)
def test_compare_gives_the_reports_values_and_history_s_significance(run_cli, a, b):
    ra, rb = load_json(EXPECTED / f"{a}.json"), load_json(EXPECTED / f"{b}.json")
    ta, tb = ra["tests"][0], rb["tests"][0]
    rc, out, err = run_cli("compare", EXPECTED / f"{a}.json", EXPECTED / f"{b}.json", "--json")
    assert rc == 0, err
    doc = json.loads(out)
    names = [q["name"] for q in doc["quantities"]]
    assert names[:6] == ["Kp", "Ku", "wu", "Pu", "Ku_exact", "wu_exact"]
    same = ta["recommended"]["structure"] == tb["recommended"]["structure"]
    if same:
        assert names[6:] == [f"model.{p}" for p in ta["recommended"]["params"]]
        assert doc["model"]["note"] is None
    else:
        assert names[6:] == [] and "differ" in doc["model"]["note"]
    n_star = 0
    for q in doc["quantities"]:
        va, ca = _reported(ta, q["name"])
        vb, cb = _reported(tb, q["name"])
        assert (q["a"], q["b"], q["a_ci95"], q["b_ci95"]) == (va, vb, ca, cb), q["name"]
        assert q["change"] == pytest.approx(vb - va, rel=1e-12, abs=1e-15)
        assert q["change_pct"] == pytest.approx(100 * (vb - va) / abs(va), rel=1e-9, abs=1e-12)
        assert q["significant"] is _hand(va, ca, vb, cb), q["name"]
        n_star += q["significant"]
    rc, text, err = run_cli("compare", EXPECTED / f"{a}.json", EXPECTED / f"{b}.json")
    assert rc == 0, err
    starred = [ln.split()[0] for ln in text.splitlines() if ln.rstrip().split()[-2:-1] == ["*"]]
    assert starred == [q["name"] for q in doc["quantities"] if q["significant"]]
    assert len(starred) == n_star


def test_compare_in_the_same_plant_keeps_kp_within_the_intervals(run_cli):
    """The 10 ms and the 50 ms log of one plant: their Kp agree within the intervals (not
    starred), while the describing function's Pu of the coarser log moves by 0.7 %, beyond
    the 10 ms log's tight interval."""
    rc, out, _ = run_cli(
        "compare",
        EXPECTED / "ex4_sopdt.csv.json",
        EXPECTED / "ex4_sopdt_50ms.mcap.json",
        "--json",
    )
    q = {r["name"]: r for r in json.loads(out)["quantities"]}
    assert q["Kp"]["significant"] is False
    assert q["Pu"]["significant"] is True and 0.5 < q["Pu"]["change_pct"] < 1.0


def _two_test_report(tmp_path):
    """One report holding two tests (the sample reports of ex3 and ex4, numbered 0 and 1)."""
    r = load_json(EXPECTED / "ex3_fopdt.csv.json")
    t1 = dict(load_json(EXPECTED / "ex4_sopdt.csv.json")["tests"][0], test=1)
    r["tests"] = [*r["tests"], t1]
    r["tests_found"] = r["tests_analysed"] = 2
    p = tmp_path / "two.json"
    p.write_text(json.dumps(r))
    return p


def test_compare_two_tests_of_one_report_by_hash_and_by_tests(run_cli, tmp_path):
    p = _two_test_report(tmp_path)
    rc, by_hash, err = run_cli("compare", f"{p}#0", f"{p}#1", "--json")
    assert rc == 0, err
    rc, by_opt, err = run_cli("compare", p, "--tests", 0, 1, "--json")
    assert rc == 0, err
    d1, d2 = json.loads(by_hash), json.loads(by_opt)
    assert d1["quantities"] == d2["quantities"]
    assert (d1["a"]["test"], d1["b"]["test"]) == (0, 1)
    want = load_json(EXPECTED / "ex4_sopdt.csv.json")["tests"][0]["estimates"]["Kp"]["value"]
    assert d1["quantities"][0]["b"] == want


@pytest.mark.parametrize(
    "args,message",
    [
        (["{two}#5", "{two}#0"], "has no test 5 (its tests: 0, 1)"),
        (["{two}"], "compare needs two reports"),
        (["{two}", "--tests", "1", "1"], "compared with itself"),
        (["{bad}", "{two}"], "not a JSON report"),
        (["{missing}", "{two}"], "cannot read the report"),
    ],
)
def test_compare_refuses_in_one_line(run_cli, tmp_path, args, message):
    two = _two_test_report(tmp_path)
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    paths = {"two": two, "bad": bad, "missing": tmp_path / "nope.json"}
    rc, out, err = run_cli("compare", *[a.format(**paths) for a in args])
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and message in err, err
