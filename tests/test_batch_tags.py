"""``relayid batch --tags``: the results as historian tags (long layout), read back with
relayid's own reader of long exports."""

from __future__ import annotations

import csv
import datetime as dt
import math
from pathlib import Path

import pytest

from relayid.batch import run_batch
from relayid.batch.tags import check_pattern
from relayid.report import read_report

EPOCH = dt.datetime(2026, 3, 1, 6, 0, tzinfo=dt.timezone.utc)
SIGNALS = {"u": "TIC101.OP", "y": "TIC101.PV", "sp": "TIC101.SP"}
GAINS = (1.0, 1.2, 1.4)  # three nights of TIC101, its gain up 0.2 a night
CONFIG = """\
[[loop]]
name = "TIC101"
match = "night*.parquet"
u = "TIC101.OP"
y = "TIC101.PV"

[[loop]]
name = "TIC102"
match = "ideal.parquet"
u = "TIC101.OP"
y = "TIC101.PV"
tag_pattern = "PLANT/{loop}/RELAYID/{name}"
"""


def _fopdt_ultimate(K: float, tau: float, D: float) -> tuple[float, float]:
    """The exact ultimate point of K exp(-D s)/(tau s + 1): atan(w tau) + w D = pi."""
    from scipy.optimize import brentq

    wu = brentq(lambda w: math.atan(w * tau) + w * D - math.pi, 1e-6, math.pi / D)
    return math.hypot(1.0, wu * tau) / K, wu


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    """Three nights of a biased-relay test of TIC101 and an ideal-relay test of TIC102 (no
    Kp: Bad), analysed once; the batch's output folder."""
    from relayid.io.writers import write_parquet
    from relayid.plant import Plant
    from relayid.simulate import Relay, simulate

    d = tmp_path_factory.mktemp("tags")
    src = d / "in"
    src.mkdir()
    for night, gain in enumerate(GAINS):
        sim = simulate(
            Plant.fopdt(gain, 10.0, 2.0), Relay(1.0, 0.05), duration=100, scan_time=0.02,
            pre_time=20,
        )  # fmt: skip
        write_parquet(src / f"night{night}.parquet", sim.series(SIGNALS), EPOCH + night * DAY)
    ideal = simulate(
        Plant.fopdt(1.0, 10.0, 2.0), Relay(1.0, 0.0), duration=100, scan_time=0.02, pre_time=20
    )
    write_parquet(src / "ideal.parquet", ideal.series(SIGNALS), EPOCH)
    (d / "loops.toml").write_text(CONFIG)
    out = d / "out"
    result = run_batch([src], out, config=d / "loops.toml", jobs=1, progress="quiet")
    assert result.ok == 4
    return d, out, result


DAY = dt.timedelta(days=1)


def _csv_rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _run_tags(run_cli, d: Path, out: Path, target: Path, *extra: str) -> str:
    rc, _o, err = run_cli(
        "batch", d / "in", "--out", out, "--config", d / "loops.toml", "--jobs", "1",
        "--tags", target, *extra,
    )  # fmt: skip
    assert rc == 0, err
    return err


def _expected(out: Path) -> dict[tuple[str, str], tuple[float | None, str]]:
    """(tag, UTC end time) -> (value, quality) from the reports themselves."""
    exp: dict[tuple[str, str], tuple[float | None, str]] = {}
    for night in range(3):
        rep, _ = read_report(out / "reports" / f"TIC101__night{night}.json")
        t = rep.test(0)
        end = dt.datetime.fromisoformat(t.span.end_time).astimezone(dt.timezone.utc).isoformat()
        kp, ku = t.estimates["Kp"], t.estimates["Ku"]
        q = "Uncertain" if t.warnings else "Good"
        exp[("TIC101.RELAYID.KP", end)] = (kp.value, q)
        exp[("TIC101.RELAYID.KP_LO", end)] = (kp.ci95[0], q)
        exp[("TIC101.RELAYID.KP_HI", end)] = (kp.ci95[1], q)
        exp[("TIC101.RELAYID.KU", end)] = (ku.value, q)
        exp[("TIC101.RELAYID.PU", end)] = (t.estimates["Pu"].value, q)
        exp[("TIC101.RELAYID.KU_EXACT", end)] = (t.ultimate.Ku, q)
        exp[("TIC101.RELAYID.WU_EXACT_HI", end)] = (t.ultimate.wu_ci95[1], q)
        for p, v in t.recommended.params.items():
            exp[(f"TIC101.RELAYID.MODEL_{p.upper()}", end)] = (v, q)
    return exp


@pytest.mark.parametrize("suffix", ["csv", "parquet"])
def test_tags_read_back_with_relayids_long_reader_give_the_reports_values(batch, run_cli, suffix):
    from relayid.io import list_signals, read

    d, out, _ = batch
    target = d / f"tags.{suffix}"
    err = _run_tags(run_cli, d, out, target)
    assert f"wrote {target}" in err
    exp = _expected(out)
    good = {}
    for (tag, end), (v, q) in exp.items():
        if q == "Good":
            good.setdefault(tag, {})[end] = v
    assert len(good) >= 8  # noise-free nights: no warning
    for tag, by_time in good.items():
        rec = read(target, u=tag, y=tag)
        assert rec.source.format == suffix
        sig = rec.signals["u"]
        times = [(rec.epoch + dt.timedelta(seconds=float(s))).isoformat() for s in sig.t]
        # the same numbers (CSV: repr of each float; Parquet: float64) at the tests' ends
        assert dict(zip(times, sig.values.tolist(), strict=True)) == by_time
    names = {s.name: s for s in list_signals(target)}
    # TIC102's ideal relay: no Kp (its quality Bad), so relayid's reader finds no good sample
    assert names["PLANT/TIC102/RELAYID/KP"].count == 0
    assert "TIC102.RELAYID.KP" not in names  # its own pattern, from the config


def test_tag_values_agree_with_the_true_plants_and_the_trend_is_flagged(batch, run_cli):
    d, out, _ = batch
    target = d / "truth.csv"
    _run_tags(run_cli, d, out, target)
    rows = _csv_rows(target)
    assert list(rows[0]) == ["tag", "time", "value", "quality"]
    by_tag: dict[str, list[dict[str, str]]] = {}
    for r in rows:
        by_tag.setdefault(r["tag"], []).append(r)
    kp = by_tag["TIC101.RELAYID.KP"]
    assert [r["time"] for r in kp] == sorted(r["time"] for r in kp)  # time order
    for r, gain in zip(kp, GAINS, strict=True):
        assert r["time"].endswith("+00:00") and r["quality"] == "Good"
        # the area-ratio Kp of a noise-free log (no docs claim; 1.1e-6 measured), at 1e-5
        assert float(r["value"]) == pytest.approx(gain, rel=1e-5)
    for r, gain in zip(by_tag["TIC101.RELAYID.KU_EXACT"], GAINS, strict=True):
        ku, _wu = _fopdt_ultimate(gain, 10.0, 2.0)
        assert float(r["value"]) == pytest.approx(ku, rel=1e-4)  # the model's crossover
    lo, hi = by_tag["TIC101.RELAYID.KP_LO"], by_tag["TIC101.RELAYID.KP_HI"]
    for a, b, k in zip(lo, hi, kp, strict=True):
        assert float(a["value"]) < float(k["value"]) < float(b["value"])
        assert a["time"] == b["time"] == k["time"]
    # Kp up 0.2 a night: 20 % of the first a day, significant
    (trend,) = by_tag["TIC101.RELAYID.KP_TREND"]
    (slope,) = by_tag["TIC101.RELAYID.KP_TREND_PCT_PER_DAY"]
    assert trend["value"] == "1.0" and trend["time"] == kp[-1]["time"]
    assert float(slope["value"]) == pytest.approx(20.0, rel=1e-3)
    # TIC102 (ideal relay): Kp null in its report -> an empty Bad row; Ku is there
    (kp2,) = by_tag["PLANT/TIC102/RELAYID/KP"]
    assert kp2["value"] == "" and kp2["quality"] == "Bad"
    (ku2,) = by_tag["PLANT/TIC102/RELAYID/KU"]
    assert float(ku2["value"]) > 0 and ku2["quality"] in ("Good", "Uncertain")
    assert "PLANT/TIC102/RELAYID/KP_TREND" not in by_tag  # one test: no trend


def test_the_tag_pattern_option_wins_and_the_file_is_replaced_atomically(batch, run_cli):
    d, out, _ = batch
    target = d / "pattern.csv"
    target.write_text("old\n")
    _run_tags(run_cli, d, out, target, "--tag-pattern", "{loop}:{name}:T{test}")
    tags = {r["tag"] for r in _csv_rows(target)}
    assert "TIC101:KP:T0" in tags and "TIC102:KU:T0" in tags
    assert not [p for p in d.iterdir() if p.name.startswith(".tmp-")]


@pytest.mark.parametrize(
    "args, msg",
    [
        (["--tags", "x.txt"], "--tags writes OUT.csv or OUT.parquet"),
        (["--tags", "x.csv", "--tag-pattern", "{loop}.KP"], "must use {name}"),
        (["--tags", "x.csv", "--tag-pattern", "{plant}.{name}"], "uses {plant}"),
        (["--tags", "x.csv", "--tag-pattern", "{name:>8}"], "takes no format spec"),
        (["--tags", "x.csv", "--tag-pattern", "{name"], "not a valid pattern"),
        (["--tag-pattern", "{name}"], "--tag-pattern needs --tags"),
    ],
)
def test_bad_tag_options_are_one_line_usage_errors_before_any_work(tmp_path, run_cli, args, msg):
    (tmp_path / "in").mkdir()
    rc, out, err = run_cli("batch", tmp_path / "in", "--out", tmp_path / "o", *args)
    assert rc == 2 and msg in err and len(err.strip().splitlines()) == 1 and out == ""
    assert not (tmp_path / "o").exists()


def test_a_tag_file_inside_an_input_folder_is_refused_but_inside_out_is_fine(tmp_path, run_cli):
    inp = tmp_path / "in"
    inp.mkdir()
    rc, _o, err = run_cli("batch", inp, "--out", inp / "o", "--tags", inp / "tags.csv")
    assert rc == 2 and "is inside the input folder" in err and len(err.splitlines()) == 1
    rc, _o, err = run_cli(
        "batch", inp, "--out", inp / "o", "--tags", inp / "o" / "tags.csv", "--allow-empty"
    )
    assert rc == 0, err
    assert (inp / "o" / "tags.csv").read_text() == "tag,time,value,quality\n"


def test_a_bad_tag_pattern_in_the_config_names_the_line(tmp_path, run_cli):
    (tmp_path / "in").mkdir()
    cfg = tmp_path / "loops.toml"
    cfg.write_text('[[loop]]\nname = "A"\ntag_pattern = "{loop}.RELAYID"\n')
    rc, _o, err = run_cli("batch", tmp_path / "in", "--out", tmp_path / "o", "--config", cfg)
    assert rc == 2 and f"{cfg}, line 3" in err and "must use {name}" in err


def test_check_pattern_accepts_the_documented_fields():
    assert check_pattern("{loop}.RELAYID.{name}") is None
    assert check_pattern("{input}-{test}/{name}") is None
