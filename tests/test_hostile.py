"""Hostile and corrupted input (issue 13): each defect class found by fuzzing from outside,
rebuilt here from a known recording, with the behaviour relayid promises: a clean one-line
error, or a report whose numbers still match the true plant, with a warning naming what was
wrong.  The seeded mutation fuzzing of every reader is in ``tests/fuzz/``."""

from __future__ import annotations

import datetime as dt
import math

import numpy as np
import pytest

from relayid.analyze import analyze_file
from relayid.io.export import write_csv
from relayid.plant import Plant
from relayid.simulate import Relay, simulate

PLANT = Plant.fopdt(1.0, 10.0, 2.0)
EPOCH = dt.datetime(2026, 3, 5, 8, tzinfo=dt.timezone.utc)


@pytest.fixture(scope="module")
def sim():  # type: ignore[no-untyped-def]
    return simulate(PLANT, Relay(h=1.0, delta_i=0.05), duration=150, scan_time=0.05, pre_time=20)


def _lines(path) -> list[bytes]:  # type: ignore[no-untyped-def]
    return path.read_bytes().split(b"\n")


def _kp(report) -> float:  # type: ignore[no-untyped-def]
    return float(report.to_dict()["tests"][0]["estimates"]["Kp"]["value"])


def _codes(report) -> set[str]:  # type: ignore[no-untyped-def]
    d = report.to_dict()
    return {w["code"] for w in d["warnings"]} | {
        w["code"] for t in d["tests"] for w in t["warnings"]
    }


@pytest.mark.parametrize(
    "where, row",
    [
        ("head", b"junk ascii,row,with,too,many,fields"),  # inside the sniffed head
        ("late", b"junk\xff\xfe,row,with,too,many,fields"),  # past it, not UTF-8
        ("head", b"junk\xff\xfe,row,with,too,many,fields"),
    ],
)
def test_a_junk_row_in_the_data_is_skipped_with_a_warning(tmp_path, sim, where, row):
    clean = tmp_path / "clean.csv"
    write_csv(clean, sim.series(), EPOCH, time_style="iso")
    lines = _lines(clean)
    k = 40 if where == "head" else len(lines) - 200  # the head is the first 64 KiB
    bad = tmp_path / "junk.csv"
    bad.write_bytes(b"\n".join(lines[:k] + [row] + lines[k:]))
    rep0, rep = analyze_file(clean), analyze_file(bad)
    assert rep.to_dict()["source"]["samples"] == rep0.to_dict()["source"]["samples"]
    assert _kp(rep) == pytest.approx(_kp(rep0), rel=1e-12)
    assert "junk-lines-skipped" in _codes(rep)
    if b"\xff" in row and where == "late":
        assert "not-utf8" in _codes(rep)


def test_a_value_that_is_not_utf8_is_a_bad_value_not_a_bad_file(tmp_path, sim):
    clean = tmp_path / "clean.csv"
    write_csv(clean, sim.series(), EPOCH, time_style="iso")
    lines = _lines(clean)
    k = len(lines) - 300
    fields = lines[k].split(b",")
    fields[1] = b"5\xff0"
    lines[k] = b",".join(fields)
    bad = tmp_path / "bad_value.csv"
    bad.write_bytes(b"\n".join(lines))
    rep = analyze_file(bad)
    n0 = analyze_file(clean).to_dict()["source"]["samples"]
    n = rep.to_dict()["source"]["samples"]
    assert sum(n.values()) == sum(n0.values()) - 1, (n, n0)
    assert {"not-utf8", "bad-values-dropped"} <= _codes(rep)
    assert math.isfinite(_kp(rep))
    assert np.isclose(_kp(rep), PLANT.dc_gain, rtol=1e-3)
