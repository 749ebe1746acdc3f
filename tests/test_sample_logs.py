"""A fresh analysis of every sample log reproduces its committed expected report."""

import math
import os

import pytest
from helpers import REPO, load_json

from relayid.analyze import analyze_file

EXPECTED = sorted((REPO / "sample_logs" / "expected").glob("*.json"))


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
