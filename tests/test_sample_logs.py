"""A fresh analysis of every sample log reproduces its committed expected report, and every
expected report holds the true plant (``sample_logs/expected/truth.json``) to the README's
stated accuracy."""

import math
import os

import pytest
from helpers import REPO, load_json

from relayid.analyze import analyze_file

TRUTH_FILE = REPO / "sample_logs" / "expected" / "truth.json"
EXPECTED = sorted(p for p in (REPO / "sample_logs" / "expected").glob("*.json") if p != TRUTH_FILE)


def _compare(got, want, where="report"):
    if isinstance(want, dict):
        assert isinstance(got, dict) and set(got) == set(want), where
        for k in want:
            _compare(got[k], want[k], f"{where}.{k}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), where
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            _compare(g, w, f"{where}[{i}]")
    elif isinstance(want, float) and isinstance(got, float):
        assert math.isclose(got, want, rel_tol=1e-7, abs_tol=1e-9), (where, got, want)
    else:
        assert got == want, (where, got, want)


def test_every_sample_log_has_an_expected_report():
    logs = [
        p
        for p in (REPO / "sample_logs").iterdir()
        if p.name not in ("expected", "loops.toml", "README.md") and not p.name.startswith(".")
    ]
    assert logs, "sample_logs/ is empty"
    assert {p.name + ".json" for p in logs} == {p.name for p in EXPECTED}


@pytest.mark.parametrize("expected", EXPECTED, ids=lambda p: p.stem)
def test_fresh_analysis_matches_the_expected_report(expected, monkeypatch):
    want = load_json(expected)
    monkeypatch.chdir(REPO)
    s = want["source"]["signals"]
    got = analyze_file(want["source"]["path"], u=s["u"], y=s["y"], sp=s["sp"]).to_dict()
    got["relayid_version"] = want["relayid_version"]  # a release bump alone changes nothing
    _compare(got, want)
    assert os.path.exists(REPO / want["source"]["path"])


def _kp_tolerance(scan_s: float) -> float:
    """The README's Kp precision for a noise-free log at the scan: 4e-6 at 5-10 ms; at 50 ms
    its Kp-against-scan table gives 1.16e-3 for Example 4 (the window ends miss y's slope)."""
    return 4e-6 if scan_s <= 0.01 else 1.2e-3


@pytest.mark.parametrize("expected", EXPECTED, ids=lambda p: p.stem)
def test_expected_report_holds_the_true_plant(expected):
    truth = load_json(TRUTH_FILE)
    name = expected.name.split(".")[0]
    true = truth[name]
    assert expected.name[: -len(".json")] in true["files"]
    [t] = load_json(expected)["tests"]
    kp = t["estimates"]["Kp"]["value"]
    assert abs(kp / true["params"]["Kp"] - 1) < _kp_tolerance(true["scan_s"]), kp
    # exact identification, noise-free (README exact table: 1e-13 to 1e-10 %): 1e-6
    assert abs(t["ultimate"]["Ku"] / true["Ku"] - 1) < 1e-6
    assert abs(t["ultimate"]["wu"] / true["wu_rad_s"] - 1) < 1e-6
    r = t["recommended"]
    assert (r["structure"], r["method"]) == (true["structure"], "output-error")
    for k, v in true["params"].items():
        assert abs(r["params"][k] / v - 1) < 1e-6, (k, r["params"][k], v)
    assert t["relay"]["delta_i"] == pytest.approx(true["relay"]["delta_i"], abs=1e-3)
