"""The same simulated relay test, written in every format and layout with the real writers,
gives the same Kp, Ku and wu -- and the true ones.

Measured 2026-12-25: every format and layout gives the reference CSV's ``Kp``, ``Ku``, ``wu`` to
8e-15 (the same samples, the same arithmetic); the two that drop 25 bad rows of ``y`` move
``Kp`` by 9.5e-9 (``Ku``, ``wu`` to 0); ``Kp`` is within 4.9e-9 of the true gain.  The
tolerances below are those figures' decade (docs/formats.md says 1e-8)."""

import datetime as dt

import numpy as np
import pytest
from helpers import example3_test, rel_err

from relayid import testing
from relayid.analyze import analyze_file
from relayid.io import ReadOptions, writers
from relayid.plant import Plant

EPOCH = dt.datetime(2026, 3, 5, 8, 0, tzinfo=dt.timezone.utc)
PLANT = Plant.fopdt(1.0, 10.0, 2.0)
#: the same samples in another format: the same numbers, to rounding
SAME_FORMAT_TOL = 1e-12
#: 25 bad rows of y dropped (docs/formats.md: "within 1e-8 of each other")
BAD_ROWS_TOL = 1e-8
#: Kp against the true gain on every format
KP_TRUTH_TOL = 1e-8


@pytest.fixture(scope="module")
def sim():
    return example3_test(PLANT)


def _bad_rows(sim, n=25, seed=3):
    """Sample indices of y to spoil, away from the switches of u."""
    rng = np.random.default_rng(seed)
    idx = rng.choice(np.arange(10, sim.t.size - 10), n, replace=False)
    states = ["Bad Input", "I/O Timeout", "Comm Fail", "nan", "quality"]
    return {int(i): states[k % len(states)] for k, i in enumerate(idx)}


TAGS = {"u": "TIC101.OP", "y": "TIC101.PV"}
TOPICS = {"u": "/tic101/op", "y": "/tic101/pv"}
FIELDS = {"u": "/loop/state.u", "y": "/loop/state.y"}


def _series(sim, names):
    return {names["u"]: (sim.t, sim.u), names["y"]: (sim.t, sim.y)}


CASES = {
    "csv-wide": (TAGS, lambda p, s, sim: writers.write_csv(p, s, EPOCH), ".csv"),
    "csv-wide-semicolon-decimal-comma-junk": (
        TAGS,
        lambda p, s, sim: writers.write_csv(
            p,
            s,
            EPOCH,
            delimiter=";",
            decimal=",",
            time_style="historian",
            timezone="Europe/Amsterdam",
            junk_before=["Export of unit 1", "by PI DataLink"],
            junk_after=["End of report"],
        ),
        ".csv",
    ),
    "csv-long-quality-bad-rows": (
        TAGS,
        lambda p, s, sim: writers.write_csv(
            p, s, EPOCH, layout="long", quality="text", bad={TAGS["y"]: _bad_rows(sim)}
        ),
        ".csv",
    ),
    "parquet-wide": (TAGS, lambda p, s, sim: writers.write_parquet(p, s, EPOCH), ".parquet"),
    "parquet-long-opc-quality": (
        TAGS,
        lambda p, s, sim: writers.write_parquet(
            p, s, EPOCH, layout="long", quality="opc", bad={TAGS["y"]: _bad_rows(sim)}
        ),
        ".parquet",
    ),
    "mcap-ros2-float64": (
        TOPICS,
        lambda p, s, sim: testing.write_mcap_ros2(p, s, EPOCH),
        ".mcap",
    ),
    "mcap-ros2-custom-type": (
        FIELDS,
        lambda p, s, sim: testing.write_mcap_ros2(p, s, EPOCH),
        ".mcap",
    ),
    "mcap-json": (TOPICS, lambda p, s, sim: testing.write_mcap_json(p, s, EPOCH), ".mcap"),
    "mcap-protobuf": (
        TOPICS,
        lambda p, s, sim: testing.write_mcap_protobuf(p, s, EPOCH),
        ".mcap",
    ),
    "rosbag1": (TOPICS, lambda p, s, sim: testing.write_rosbag1(p, s, EPOCH), ".bag"),
    "rosbag1-lz4": (
        TOPICS,
        lambda p, s, sim: testing.write_rosbag1(p, s, EPOCH, compression="lz4"),
        ".bag",
    ),
    "rosbag1-bz2": (
        FIELDS,
        lambda p, s, sim: testing.write_rosbag1(p, s, EPOCH, compression="bz2"),
        ".bag",
    ),
    "ros2bag-sqlite3": (TOPICS, lambda p, s, sim: testing.write_rosbag2(p, s, EPOCH), ""),
    "ros2bag-mcap": (
        FIELDS,
        lambda p, s, sim: testing.write_rosbag2(p, s, EPOCH, storage="mcap"),
        "",
    ),
}


@pytest.fixture(scope="module")
def reference(sim, tmp_path_factory):
    path = tmp_path_factory.mktemp("ref") / "ref.csv"
    writers.write_csv(path, _series(sim, TAGS), None)
    return analyze_file(path, u=TAGS["u"], y=TAGS["y"]).to_dict()["tests"][0]["estimates"]


@pytest.mark.parametrize("case", list(CASES))
def test_every_format_gives_the_same_estimates(case, sim, reference, tmp_path):
    names, write, suffix = CASES[case]
    path = tmp_path / f"rec{suffix}" if suffix else tmp_path / "bag"
    write(path, _series(sim, names), sim)
    tz = "Europe/Amsterdam" if "junk" in case else None  # naive local times in that one
    rep = analyze_file(
        path, u=names["u"], y=names["y"], read_options=ReadOptions(timezone=tz)
    ).to_dict()
    [test] = rep["tests"]
    tol = BAD_ROWS_TOL if "bad-rows" in case or "quality" in case else SAME_FORMAT_TOL
    for key in ("Kp", "Ku", "wu"):
        got = test["estimates"][key]["value"]
        assert rel_err(got, reference[key]["value"]) < tol, (case, key, got)
    assert rel_err(test["estimates"]["Kp"]["value"], PLANT.gain) < KP_TRUTH_TOL
    assert test["window"]["start_time"].startswith("2026-03-05T08:00:20")
    if "bad-rows" in case or "quality" in case:
        codes = {w["code"] for w in rep["warnings"]}
        assert "bad-values-dropped" in codes, rep["warnings"]
