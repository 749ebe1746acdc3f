"""The result records (:mod:`relayid.results`) and their JSON (:mod:`relayid.report.codec`):
every part of every sample report, and of reports of refusals and coarse logs, reads back as
its record and writes as the same JSON."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from relayid.report import Report, codec

REPO = Path(__file__).resolve().parents[1]
SAMPLES = sorted(
    p for p in (REPO / "sample_logs" / "expected").glob("*.json") if p.name != "truth.json"
)

PARTS = {
    "recommended": (codec.recommendation_of, codec.recommendation_json),
    "trust": (codec.trust_of, codec.trust_json),
    "ultimate": (codec.ultimate_of, codec.ultimate_json),
    "replay": (codec.replay_of, codec.replay_json),
    "tuning": (codec.tuning_of, codec.tuning_json),
}


def _round_trips(entry: dict) -> None:
    for key, (read, write) in PARTS.items():
        d = entry.get(key)
        if d:
            assert write(read(d)) == d, key


@pytest.mark.parametrize("path", SAMPLES, ids=lambda p: p.name)
def test_sample_report_parts_round_trip(path: Path) -> None:
    d = json.loads(path.read_text())
    for entry in d["tests"]:
        _round_trips(entry)


def test_records_hold_the_true_plant() -> None:
    """The typed records of a sample report say what its JSON says, and the JSON holds the
    true plant: Ku and wu exact to 1e-6, the recommended structure and its parameters."""
    truth = json.loads((REPO / "sample_logs" / "expected" / "truth.json").read_text())
    path = REPO / "sample_logs" / "expected" / "ex3_fopdt.csv.json"
    r = Report.from_json(path.read_text())
    true = next(
        v for v in truth.values() if isinstance(v, dict) and "ex3_fopdt.csv" in v.get("files", [])
    )
    t = r.test(0)
    assert t.ultimate is not None and t.recommended is not None
    assert abs(t.ultimate.Ku / true["Ku"] - 1) < 1e-6
    assert abs(t.ultimate.wu / true["wu_rad_s"] - 1) < 1e-6
    assert math.isclose(t.ultimate.Pu_s, 2 * math.pi / t.ultimate.wu)
    assert t.recommended.structure == true["structure"]
    for k, v in true["params"].items():
        assert abs(t.recommended.params[k] / v - 1) < 1e-6
    assert t.trust is not None and t.trust.trusted and t.trust.candidates[0].trusted
    assert t.replay is not None and t.replay.worst_rel_error() < 0.05
    assert t.tuning is not None and all(s.Kc > 0 for s in t.tuning.settings)
    kp = t.estimates["Kp"]
    assert kp.ci95 is not None and kp.ci95[0] <= kp.value <= kp.ci95[1]
    assert r.source_info.sha256 == r.source["sha256"]
