import json
import math

import jsonschema
import pytest
from helpers import recording_of

from relayid.analyze import analyze
from relayid.plant import Plant
from relayid.report import SCHEMA, Report, schema, write_report
from relayid.simulate import Relay, simulate


@pytest.fixture(scope="module")
def report():
    sim = simulate(
        Plant.sopdt(1.0, 10.0, 1.0, 2.0),
        Relay(1.0, 0.05),
        duration=130,
        scan_time=0.01,
        pre_time=20,
    )
    return analyze(recording_of(sim, path="ex4.csv"))


def test_schema_file_is_a_valid_json_schema():
    jsonschema.Draft202012Validator.check_schema(schema())


def test_report_validates_against_its_schema(report):
    d = json.loads(report.to_json())
    jsonschema.validate(d, schema())
    assert d["schema"] == SCHEMA == "relayid.report/1"


def test_report_carries_units_and_the_published_fields(report):
    t = report.to_dict()["tests"][0]
    assert set(t) >= {"window", "relay", "periods", "estimates", "models", "warnings"}
    assert t["units"] == {"time": "s", "frequency": "rad/s", "u": None, "y": None}
    assert t["estimates"]["wu"]["unit"] == "rad/s" and t["estimates"]["Pu"]["unit"] == "s"
    assert {m["structure"] for m in t["models"]} == {"fopdt", "sopdt"}
    assert t["periods"]["count"] == len(t["periods"]["bounds_s"])
    assert all("reason" in r for r in t["periods"]["rejected"])


def test_non_finite_numbers_become_null(report):
    d = report.to_dict()
    d["tests"][0]["estimates"]["Kp_df"]["value"] = None  # what NaN becomes
    jsonschema.validate(d, schema())
    from relayid.records import Estimate
    from relayid.report.codec import estimate_json

    assert estimate_json(Estimate(math.nan, "y/u", "x"))["value"] is None


def test_write_report_is_atomic_and_leaves_nothing_on_failure(tmp_path, report):
    path = tmp_path / "r.json"
    write_report(report, path)
    good = path.read_text()
    assert json.loads(good)["schema"] == SCHEMA
    broken = Report(report.source, report.tests, (), [{"step": "x", "value": math.nan}])
    with pytest.raises(ValueError):
        write_report(broken, path)
    assert path.read_text() == good  # the old report is untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]  # no temporary left


def test_a_report_read_back_is_the_report_written(tmp_path, report):
    """Report.from_json / read_report: the JSON of a report read back is the JSON written, and
    its accessors work on it (the recommended model's Ku at wu is the report's)."""
    from relayid.errors import ConfigError
    from relayid.report import read_report

    text = report.to_json()
    back = Report.from_json(text)
    assert back.to_json() == text
    path = tmp_path / "r.json"
    write_report(report, path)
    again, d = read_report(path)
    assert again.to_dict() == report.to_dict() == d
    t = d["tests"][0]
    m = again.recommended_model()
    assert m is not None and m.structure == t["recommended"]["structure"]
    g = complex(m.freqresp(t["ultimate"]["wu"]))
    assert abs(g + 1 / t["ultimate"]["Ku"]) <= 1e-6 * abs(g)
    (tmp_path / "x.json").write_text('{"schema": "other/1"}')
    with pytest.raises(ConfigError, match=r"x\.json: not a relayid report"):
        read_report(tmp_path / "x.json")
    with pytest.raises(ConfigError, match="not a JSON report"):
        Report.from_json("{")
