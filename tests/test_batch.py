"""relayid batch and history: loop config, catalog, reruns, crash safety, Dask."""

from __future__ import annotations

import csv
import datetime as dt
import io
import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from relayid.batch import (
    BatchError,
    MissingExtraError,
    discover,
    history,
    run_batch,
    summarize,
)
from relayid.catalog import CatalogError
from relayid.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]
EPOCH = dt.datetime(2026, 3, 1, 6, 0, tzinfo=dt.timezone.utc)
TAGS = {"u": "TIC101.OP", "y": "TIC101.PV", "sp": "TIC101.SP"}
TOPICS = {"u": "/tic101/op", "y": "/tic101/pv", "sp": "/tic101/sp"}

CONFIG = """\
# loops of the test plant
[[loop]]
name = "TIC101"
match = ["*.csv", "*.parquet"]
u = "TIC101.OP"
y = "TIC101.PV"
sp = "TIC101.SP"

[[loop]]
name = "TIC101"
match = ["ros/*.mcap", "ros/*.bag"]
u = "/tic101/op"
y = "/tic101/pv"

[[loop]]
name = "TIC101-fixed-baseline"
match = "a.csv"
u = "TIC101.OP"
y = "TIC101.PV"
u0 = 0.0
y0 = 0.0
"""


@pytest.fixture(scope="module")
def sim():
    from relayid.plant import Plant
    from relayid.simulate import Relay, simulate

    return simulate(
        Plant.fopdt(1.0, 10.0, 2.0), Relay(1.0, 0.05), duration=100, scan_time=0.02, pre_time=20
    )


@pytest.fixture(scope="module")
def files(sim, tmp_path_factory):
    """One recording in every format (written once; copied into each test's folder)."""
    from relayid.io.writers import write_csv, write_parquet
    from relayid.testing import write_mcap_ros2, write_rosbag1

    d = tmp_path_factory.mktemp("recordings")
    write_csv(d / "a.csv", sim.series(TAGS), EPOCH)
    write_parquet(d / "b.parquet", sim.series(TAGS), EPOCH)
    write_mcap_ros2(d / "c.mcap", sim.series(TOPICS), EPOCH)
    write_rosbag1(d / "d.bag", sim.series(TOPICS), EPOCH)
    return d


def _plant(files: Path, root: Path, *, bad: bool = True) -> Path:
    """A plant folder: good recordings in four formats (+ a garbage and an empty file)."""
    p = root / "plant"
    (p / "ros").mkdir(parents=True)
    shutil.copy(files / "a.csv", p / "a.csv")
    shutil.copy(files / "b.parquet", p / "b.parquet")
    shutil.copy(files / "c.mcap", p / "ros" / "c.mcap")
    shutil.copy(files / "d.bag", p / "ros" / "d.bag")
    (p / "notes.md").write_text("# not a recording\n")
    (p / "expected").mkdir()
    (p / "expected" / "a.csv.json").write_text('{"schema": "relayid.report/1"}\n')
    if bad:
        (p / "garbage.csv").write_bytes(b"\x00\x01\x02garbage\xff\xfe" * 50)
        (p / "empty.parquet").write_bytes(b"")
    return p


@pytest.fixture
def plant(files, tmp_path):
    p = _plant(files, tmp_path)
    (tmp_path / "loops.toml").write_text(CONFIG)
    return p


def _summary(out: Path) -> list[dict[str, str]]:
    with open(out / "summary.csv", newline="") as f:
        return list(csv.DictReader(f))


def _by(rows, *key):
    return {tuple(r[k] for k in key): r for r in rows}


def _check_consistent(out: Path) -> list[sqlite3.Row]:
    """Every catalog row points at a complete report of that content; no stray files."""
    db = sqlite3.connect(out / "catalog.sqlite")
    db.row_factory = sqlite3.Row
    rows = db.execute("SELECT * FROM results").fetchall()
    db.close()
    referenced = set()
    for r in rows:
        if r["status"] == "ok":
            rep = json.loads((out / r["report"]).read_text())
            assert rep["source"]["sha256"] == r["sha256"]
            assert os.path.abspath(rep["source"]["path"]) == r["input"]
            referenced.add(r["report"])
        else:
            assert r["report"] is None and r["error"]
    on_disk = {f"reports/{n}" for n in os.listdir(out / "reports")}
    assert on_disk == referenced  # no broken, missing, stale or temporary file
    return rows


# ---------------------------------------------------------------------------- acceptance


def test_batch_folder_of_formats_isolates_bad_inputs(plant, tmp_path, run_cli):
    out = tmp_path / "out"
    rc, stdout, err = run_cli(
        "batch", plant, "--out", out, "--config", tmp_path / "loops.toml", "--jobs", "2"
    )
    assert rc == 1
    assert "Traceback" not in err and stdout == ""
    rows = _summary(out)
    by = _by(rows, "input", "loop")
    good = ["a.csv", "b.parquet", "ros/c.mcap", "ros/d.bag"]
    assert len(rows) == 7  # 4 good + 2 bad + a.csv again for the second loop
    for name in good:
        r = by[(str(plant / name), "TIC101")]
        assert r["status"] == "ok" and r["error"] == ""
        # docs/method.md: Kp within 4e-6 at 5-10 ms; this 20 ms, 13-period Example 3 gives
        # -7.2e-7 in every format (measured; kp_scan at 20 ms, 20 periods: 1.3e-7); margin: the
        # summary's printed digits and float noise
        assert abs(float(r["Kp"]) - 1.0) < 4e-6 and int(r["periods"]) >= 5
        assert r["model"] == "fopdt" and float(r["model_tau"]) > 0 and r["model_D"]
        rep = json.loads((out / r["report"]).read_text())
        assert rep["tests"][0]["estimates"]["Kp"]["value"] == pytest.approx(float(r["Kp"]))
        assert r["report"].startswith("reports/TIC101__")
    assert by[(str(plant / "a.csv"), "TIC101-fixed-baseline")]["status"] == "ok"
    garbage = by[(str(plant / "garbage.csv"), "TIC101")]
    empty = by[(str(plant / "empty.parquet"), "TIC101")]
    assert garbage["status"] == "failed" and "not a recording" in garbage["error"]
    assert empty["status"] == "failed" and "empty" in empty["error"]
    assert garbage["report"] == "" and garbage["Kp"] == ""
    # the failures are one line each on stderr, and in the catalog
    failed_lines = [ln for ln in err.splitlines() if " failed TIC101 " in ln]
    assert len(failed_lines) == 2
    assert "2 failed" in err.splitlines()[-1]
    cat = _check_consistent(out)
    assert sorted(r["status"] for r in cat) == ["failed"] * 2 + ["ok"] * 5
    assert all(r["size"] is not None and r["tool_version"] for r in cat)
    # notes.md and expected/*.json are not recordings
    assert not any("notes" in r["input"] or "expected" in r["input"] for r in rows)
    # parquet summary = csv summary
    import pyarrow.parquet as pq

    t = pq.read_table(out / "summary.parquet").to_pylist()
    assert [r["input"] for r in t] == [r["input"] for r in rows]
    assert [r["status"] for r in t] == [r["status"] for r in rows]
    for a, b in zip(t, rows, strict=True):
        assert a["Kp"] == (float(b["Kp"]) if b["Kp"] else None)
        assert a["periods"] == (int(b["periods"]) if b["periods"] else None)


def test_rerun_unchanged_skips_and_retries_only_failed(plant, tmp_path):
    out = tmp_path / "out"
    cfg = tmp_path / "loops.toml"
    first = run_batch([plant], out, config=cfg, jobs=1, progress="quiet")
    assert (first.processed, first.ok, first.failed) == (7, 5, 2)
    log = io.StringIO()
    again = run_batch([plant], out, config=cfg, jobs=1, progress="log", stream=log)
    assert again.skipped == 5 and again.processed == 2  # the two failed ones are retried
    assert again.exit_code == 1
    assert "5 unchanged since the last run, skipped" in log.getvalue()
    assert [r["status"] for r in again.rows].count("skipped") == 5
    skipped = next(r for r in again.rows if r["status"] == "skipped")
    assert skipped["Kp"] is not None and skipped["report"]  # values of the previous run
    _check_consistent(out)


def test_unchanged_rerun_of_good_inputs_processes_nothing(files, tmp_path):
    p = _plant(files, tmp_path, bad=False)
    out = tmp_path / "out"
    first = run_batch([p], out, jobs=1, progress="quiet")
    again = run_batch([p], out, jobs=1, progress="quiet")
    # inputs the catalog has never seen are analysed anyway: the parent does not read them
    # for a hash, the workers' reports carry the SHA-256 of what they analysed
    assert first.processed == 4 and first.exit_code == 0 and first.hashed == 0
    from relayid.io import file_sha256

    for r in first.rows:
        assert r["sha256"] == file_sha256(str(p / r["input"])), r
    assert again.processed == 0 and again.skipped == 4 and again.exit_code == 0
    assert {r["status"] for r in again.rows} == {"skipped"}
    # same size and modification time: the SHA-256 of the last run is kept, nothing re-read
    # (the time it saves is measured in benchmarks/bench_batch.py)
    assert again.hashed == 0
    # a touched file is read again, found unchanged, and skipped
    one = next(f for f in sorted(p.iterdir()) if f.is_file())
    st = one.stat()
    os.utime(one, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
    touched = run_batch([p], out, jobs=1, progress="quiet")
    assert touched.hashed == 1 and touched.processed == 0 and touched.skipped == 4
    # --force redoes everything (the workers read every input; the parent none)
    forced = run_batch([p], out, jobs=1, progress="quiet", force=True)
    assert forced.hashed == 0 and forced.processed == 4


def test_changed_content_reprocesses_only_that_input(plant, tmp_path, sim):
    from relayid.io.writers import write_csv

    out = tmp_path / "out"
    cfg = tmp_path / "loops.toml"
    os.remove(plant / "garbage.csv")
    os.remove(plant / "empty.parquet")
    run_batch([plant], out, config=cfg, jobs=1, progress="quiet")
    series = sim.series(TAGS)
    t, y = series["TIC101.PV"]
    series["TIC101.PV"] = (t, y + 5.0)
    write_csv(plant / "b.csv", series, EPOCH)  # a new file
    os.replace(plant / "b.csv", plant / "a.csv")  # ... renamed over a.csv: new content
    again = run_batch([plant], out, config=cfg, jobs=1, progress="quiet")
    done = {(r["input"], r["loop"]) for r in again.rows if r["status"] != "skipped"}
    assert done == {
        (str(plant / "a.csv"), "TIC101"),
        (str(plant / "a.csv"), "TIC101-fixed-baseline"),
    }
    assert again.processed == 2 and again.skipped == 3
    _check_consistent(out)
    assert len(history("TIC101", out)) == 4 + 1


def test_force_redoes_everything_and_config_change_redoes_that_loop(plant, tmp_path):
    out = tmp_path / "out"
    cfg = tmp_path / "loops.toml"
    for f in ("garbage.csv", "empty.parquet"):
        os.remove(plant / f)
    run_batch([plant], out, config=cfg, jobs=1, progress="quiet")
    forced = run_batch([plant], out, config=cfg, jobs=1, progress="quiet", force=True)
    assert forced.processed == 5 and forced.skipped == 0
    cfg.write_text(CONFIG.replace("y0 = 0.0", "y0 = 0.5"))
    changed = run_batch([plant], out, config=cfg, jobs=1, progress="quiet")
    assert changed.processed == 1 and changed.skipped == 4
    (redone,) = [r for r in changed.rows if r["status"] != "skipped"]
    assert redone["loop"] == "TIC101-fixed-baseline" and redone["status"] == "ok"


def test_failed_input_fixed_is_reprocessed_and_a_broken_one_loses_its_report(
    plant, tmp_path, files
):
    out = tmp_path / "out"
    cfg = tmp_path / "loops.toml"
    run_batch([plant], out, config=cfg, jobs=1, progress="quiet")
    shutil.copy(files / "a.csv", plant / "garbage.csv")  # fixed
    (plant / "b.parquet").write_bytes(b"PAR1 truncated")  # broken now
    res = run_batch([plant], out, config=cfg, jobs=1, progress="quiet")
    by = _by(res.rows, "input", "loop")
    assert by[(str(plant / "garbage.csv"), "TIC101")]["status"] == "ok"
    assert by[(str(plant / "b.parquet"), "TIC101")]["status"] == "failed"
    assert by[(str(plant / "empty.parquet"), "TIC101")]["status"] == "failed"
    _check_consistent(out)  # b.parquet's stale report is gone


def test_killed_batch_rerun_completes_consistently(files, tmp_path):
    src = tmp_path / "many"
    src.mkdir()
    n = 16
    for i in range(n):
        shutil.copy(files / "b.parquet", src / f"r{i:03d}.parquet")
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    proc = subprocess.Popen(
        [sys.executable, "-m", "relayid", "batch", str(src), "--out", str(out), "--jobs", "1"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
    )
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / "reports").is_dir() and any(
                n.endswith(".json") and not n.startswith(".") for n in os.listdir(out / "reports")
            ):
                break
            time.sleep(0.005)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    for name in os.listdir(out / "reports"):  # whatever is there under a final name is whole
        if not name.startswith("."):
            json.loads((out / "reports" / name).read_text())
    res = run_batch([src], out, jobs=2, progress="quiet")
    assert res.exit_code == 0 and res.processed >= 1 and res.processed + res.skipped == n
    rows = _check_consistent(out)
    assert len(rows) == n and all(r["status"] == "ok" for r in rows)
    assert len(os.listdir(out / "reports")) == n


def test_dask_local_cluster_gives_the_same_summary(files, tmp_path):
    pytest.importorskip("dask.distributed")
    from dask.distributed import Client, LocalCluster

    src = tmp_path / "two"
    src.mkdir()
    shutil.copy(files / "a.csv", src / "a.csv")
    shutil.copy(files / "b.parquet", src / "b.parquet")
    local = run_batch([src], tmp_path / "local", jobs=1, progress="quiet")
    with (
        LocalCluster(
            n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        dask = run_batch(
            [src], tmp_path / "dask", engine="dask", dask_client=client, progress="quiet"
        )
    assert dask.exit_code == local.exit_code == 0
    assert (tmp_path / "dask" / "summary.csv").read_text() == (
        tmp_path / "local" / "summary.csv"
    ).read_text()
    _check_consistent(tmp_path / "dask")


# ---------------------------------------------------------------------------- details


def test_without_config_signals_are_picked_and_loop_is_default(files, tmp_path, run_cli):
    shutil.copy(files / "b.parquet", tmp_path / "b.parquet")
    rc, _out, err = run_cli("batch", tmp_path / "b.parquet", "--out", tmp_path / "o", "-q")
    assert rc == 0 and err == ""
    (row,) = _summary(tmp_path / "o")
    assert row["loop"] == "default" and row["report"] == "reports/default__b.json"
    rep = json.loads((tmp_path / "o" / row["report"]).read_text())
    assert rep["source"]["signals"]["u"] == "TIC101.OP"


def test_sample_logs_batch_exits_zero(tmp_path, run_cli):
    rc, _out, err = run_cli(
        "batch",
        REPO / "sample_logs",
        "--out",
        tmp_path / "o",
        "--config",
        REPO / "sample_logs" / "loops.toml",
        "--jobs",
        "2",
    )
    assert rc == 0, err
    rows = _summary(tmp_path / "o")
    assert len(rows) == 12 and {r["status"] for r in rows} == {"ok"}
    assert len({r["report"] for r in rows}) == 12  # a.csv and a.parquet keep apart
    assert not any("expected" in r["input"] for r in rows)
    ros2 = [r for r in rows if r["input"].endswith(".ros2")]
    assert len(ros2) == 1 and ros2[0]["format"] == "ros2bag"  # one input, not a folder
    rc, out, _err = run_cli("history", "ex4_sopdt", "--catalog", tmp_path / "o")
    assert rc == 0 and "loop ex4_sopdt: 8 test(s) processed, 8 ok" in out


def test_history_shows_estimates_across_runs(files, tmp_path, run_cli, sim):
    from relayid.io.writers import write_parquet

    src = tmp_path / "nightly"
    src.mkdir()
    out = tmp_path / "o"
    for night, gain in enumerate((1.0, 1.5)):
        series = sim.series(TAGS)
        t, y = series["TIC101.PV"]
        y0 = y[0]
        series["TIC101.PV"] = (t, y0 + gain * (y - y0))
        write_parquet(src / f"night{night}.parquet", series, EPOCH + dt.timedelta(days=night))
        assert run_batch([src], out, jobs=1, progress="quiet").processed == 1
    rows = history("default", out)
    assert [r["status"] for r in rows] == ["ok", "ok"]
    # no docs claim: the area ratio is linear in y about y0, exact (2.4e-15 measured); noise-free
    # exact at 1e-6
    assert rows[1]["Kp"] / rows[0]["Kp"] == pytest.approx(1.5, rel=1e-6)
    assert rows[0]["recorded_at"] < rows[1]["recorded_at"]
    rc, text, _err = run_cli("history", "default", "--catalog", out)
    assert rc == 0 and "Kp +50.0 %" in text and "night1.parquet" in text
    rc, js, _err = run_cli("history", "default", "--catalog", out / "catalog.sqlite", "--json")
    assert rc == 0 and len(json.loads(js)["history"]) == 2


def test_history_errors(tmp_path, files, run_cli):
    with pytest.raises(CatalogError, match="no catalog here"):
        history("TIC101", tmp_path)
    shutil.copy(files / "b.parquet", tmp_path / "b.parquet")
    run_batch([tmp_path / "b.parquet"], tmp_path / "o", jobs=1, progress="quiet")
    with pytest.raises(BatchError, match=r"no loop 'TIC999' in the catalog \(loops: default\)"):
        history("TIC999", tmp_path / "o")
    rc, _out, err = run_cli("history", "TIC999", "--catalog", tmp_path / "o")
    assert rc == 2 and err.count("\n") == 1 and "no loop 'TIC999'" in err
    (tmp_path / "x.sqlite").write_bytes(b"not sqlite at all" * 100)
    with pytest.raises(CatalogError, match="x.sqlite"):
        history("TIC101", tmp_path / "x.sqlite")


def test_glob_inputs_and_output_inside_input_folder(plant, tmp_path):
    out = plant / "out"  # inside the searched folder: never searched itself
    res = run_batch([str(plant / "**" / "*.bag"), plant / "a.csv"], out, jobs=1, progress="quiet")
    assert [r["input"] for r in res.rows] == [str(plant / "ros" / "d.bag"), str(plant / "a.csv")]
    again = run_batch([plant], out, jobs=1, progress="quiet")
    assert not any("/out/" in r["input"] for r in again.rows)
    found, notes = discover([str(tmp_path / "nothing*.csv")])
    assert found == [] and "matches nothing" in notes[0]


def test_report_names_are_safe_and_distinct(files, tmp_path):
    src = tmp_path / "in"
    (src / "sub").mkdir(parents=True)
    shutil.copy(files / "b.parquet", src / "x y.parquet")
    shutil.copy(files / "b.parquet", src / "sub" / "x y.parquet")
    shutil.copy(files / "a.csv", src / "x y.csv")
    cfg = tmp_path / "c.toml"
    cfg.write_text('[[loop]]\nname = "../../etc/passwd"\nmatch = "**"\n')
    res = run_batch([src], tmp_path / "o", config=cfg, jobs=1, progress="quiet")
    names = [r["report"] for r in res.rows]
    assert len(set(names)) == 3
    for n in names:
        assert n.startswith("reports/etc_passwd__") and "/" not in n[len("reports/") :]
        assert (tmp_path / "o" / n).is_file()
    assert "reports/etc_passwd__sub_x_y.json" in names


def test_progress_bar_on_a_terminal(files, tmp_path):
    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    for i in range(3):
        shutil.copy(files / "b.parquet", tmp_path / f"b{i}.parquet")
    stream = Tty()
    run_batch([tmp_path], tmp_path / "o", jobs=1, stream=stream)
    text = stream.getvalue()
    assert "\r" in text and "3/3" in text and "/s" in text and "ETA" in text
    assert "[1/3] ok" not in text  # a bar, not the log lines


def test_progress_bar_forced_on_shows_done_total_and_failures(files, tmp_path):
    """``progress="bar"`` draws tqdm's bar on any stream (here no terminal): the counts, and
    each failure as a line of its own above the bar and as a count on it."""
    for i in range(2):
        shutil.copy(files / "b.parquet", tmp_path / f"b{i}.parquet")
    (tmp_path / "bad.csv").write_text("time,x\n0,1\n")  # no relay test in it
    stream = io.StringIO()
    res = run_batch([tmp_path], tmp_path / "o", jobs=1, progress="bar", stream=stream)
    assert (res.ok, res.failed) == (2, 1)
    text = stream.getvalue()
    last = text.rstrip("\n").split("\r")[-1]  # the bar as left on the screen
    assert "relayid batch" in last and "3/3" in last and "100%" in last and "1 failed" in last
    assert "/s" in last and "ETA" in last
    failure = [ln for ln in text.replace("\r", "\n").splitlines() if " failed default " in ln]
    assert len(failure) == 1 and failure[0].startswith("relayid batch: [")
    assert "bad.csv" in failure[0]
    assert "ok default" not in text  # no log lines under a bar


def test_progress_log_lines_when_the_stream_is_no_terminal(files, tmp_path):
    shutil.copy(files / "b.parquet", tmp_path / "b.parquet")
    stream = io.StringIO()  # not a terminal: "auto" writes log lines, no bar
    run_batch([tmp_path], tmp_path / "o", jobs=1, stream=stream)
    text = stream.getvalue()
    assert "relayid batch: [1/1] ok default " in text and "\r" not in text and "%|" not in text


def test_the_bar_is_drawn_with_tqdm_imported_only_then():
    import io as _io

    from relayid.batch.progress import Progress

    code = "import relayid.batch, relayid.cli, sys; print('tqdm' in sys.modules)"
    out = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True, cwd=REPO
    ).stdout
    assert out.strip() == "False"
    s = _io.StringIO()
    p = Progress(2, s, "bar")
    p.update("ok", "L", "a.csv", None)
    p.update("failed", "L", "b.csv", "b.csv: no relay test")
    p.close()
    assert "tqdm" in sys.modules and p.done == 2 and p.failed == 1
    text = s.getvalue()
    # the error's own "b.csv: " not repeated after the input's name (issue 34)
    assert "relayid batch: [2/2] failed L b.csv: no relay test\n" in text
    assert "2/2" in text.split("\r")[-1] and "1 failed" in text.split("\r")[-1]
    quiet = _io.StringIO()
    q = Progress(2, quiet, "quiet")
    q.update("ok", "L", "a.csv", None)
    q.update("failed", "L", "b.csv", "boom")
    q.close()
    assert quiet.getvalue() == "relayid batch: [2/2] failed L b.csv: boom\n"


def test_usage_errors_exit_2_with_one_line(tmp_path, run_cli, monkeypatch):
    cases = [
        (("batch", tmp_path / "missing.csv", "--out", tmp_path / "o"), "no such file"),
        (("batch", tmp_path, "--out", tmp_path / "o", "--jobs", "0"), "at least 1"),
        (("batch", tmp_path, "--out", tmp_path / "o", "--scheduler", "x:1"), "--engine dask"),
        (("batch", tmp_path, "--out", tmp_path / "o", "--config", tmp_path / "no.toml"), "no.toml"),
    ]
    for args, msg in cases:
        rc, _out, err = run_cli(*args)
        assert rc == 2 and msg in err and err.count("\n") == 1 and "Traceback" not in err
    (tmp_path / "f").write_text("x")
    rc, _out, err = run_cli("batch", tmp_path, "--out", tmp_path / "f")
    assert rc == 2 and "must be a folder" in err
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    rc, _out, err = run_cli("batch", tmp_path, "--out", tmp_path / "o", "--engine", "dask")
    assert rc == 2 and "relayid[dask]" in err and err.count("\n") == 1
    with pytest.raises(MissingExtraError, match=r"pip install 'relayid\[dask\]'"):
        run_batch([tmp_path], tmp_path / "o", engine="dask")
    with pytest.raises(ConfigError, match="unknown engine 'spark'"):
        run_batch([tmp_path], tmp_path / "o", engine="spark")


def test_invalid_config_refused_before_any_work(plant, tmp_path, run_cli):
    bad = tmp_path / "bad.toml"
    bad.write_text(CONFIG.replace("y0 = 0.0", 'y0 = "zero"'))
    rc, _out, err = run_cli("batch", plant, "--out", tmp_path / "o", "--config", bad)
    line = CONFIG.splitlines().index("y0 = 0.0") + 1
    assert rc == 2 and f"{bad}, line {line}: [[loop]] #3 'TIC101-fixed-baseline'" in err
    assert "'y0' must be a number, not a string" in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_second_batch_on_the_same_folder_is_refused(tmp_path):
    import fcntl

    out = tmp_path / "o"
    out.mkdir()
    with open(out / ".relayid-batch.lock", "a") as f:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX)
        with pytest.raises(BatchError, match="another relayid batch is writing here"):
            run_batch([tmp_path], out, jobs=1, progress="quiet")


def test_summarize_uses_the_recommended_model_and_any_params():
    from relayid.report import Report

    test = {
        "window": {"start_s": 0.0, "end_s": 60.0},
        "estimates": {"Kp": {"value": 2.0}, "Ku": {"value": 3.0}, "wu": {"value": 0.5}},
        "periods": {"count": 9},
        "models": [
            {"structure": "fopdt", "method": "atv", "params": {"Kp": 2.0, "tau": 4.0, "D": 1.0}},
            {
                "structure": "sopdt",
                "method": "fd-ls",
                "params": {"Kp": 2.0, "tau1": 4.0, "tau2": 0.5, "D": 1.0, "zeta": 1.2},
            },
        ],
        "recommended": {"structure": "sopdt", "method": "fd-ls", "reason": "smallest residual"},
    }
    row = summarize(Report({"format": "csv"}, [test]))
    assert row["model"] == "sopdt" and row["model_method"] == "fd-ls"
    assert row["model_zeta"] == 1.2 and row["model_reason"] == "smallest residual"
    assert row["Pu"] is None and row["periods"] == 9
    del test["recommended"]
    row = summarize(Report({"format": "csv"}, [test]))
    assert row["model"] == "fopdt" and row["model_tau"] == 4.0 and row["model_reason"] is None
    assert summarize(Report({}, [])) == {"format": None, "tests": 0, "warnings": 0}


def test_a_crashing_worker_fails_only_its_input(files, tmp_path, monkeypatch):
    import multiprocessing

    if multiprocessing.get_start_method() != "fork":
        pytest.skip("the patched analysis reaches the workers only through fork")
    import relayid.analyze

    real = relayid.analyze.read_and_analyze  # what a worker calls

    def crashing(path, **kw):
        if str(path).endswith("crash.parquet"):
            os._exit(3)  # a segfault or the OOM killer, as the pool sees it
        return real(path, **kw)

    monkeypatch.setattr(relayid.analyze, "read_and_analyze", crashing)
    for name in ("a.parquet", "crash.parquet", "z.parquet"):
        shutil.copy(files / "b.parquet", tmp_path / name)
    res = run_batch([tmp_path], tmp_path / "o", jobs=2, progress="quiet")
    by = {Path(r["input"]).name: r for r in res.rows}
    assert by["crash.parquet"]["status"] == "failed"
    assert "the worker process died" in by["crash.parquet"]["error"]
    assert by["a.parquet"]["status"] == by["z.parquet"]["status"] == "ok"
    assert res.exit_code == 1
    _check_consistent(tmp_path / "o")


def test_unreachable_scheduler_is_refused_before_any_work(files, tmp_path, monkeypatch):
    dd = pytest.importorskip("dask.distributed")

    def refuse(address, **kw):
        raise OSError(f"Timed out trying to connect to {address}")

    monkeypatch.setattr(dd, "Client", refuse)
    shutil.copy(files / "b.parquet", tmp_path / "b.parquet")
    out = tmp_path / "o"
    with pytest.raises(BatchError, match=r"cannot reach the dask scheduler at tcp://h:1: Timed"):
        run_batch([tmp_path / "b.parquet"], out, engine="dask", scheduler="tcp://h:1")
    assert not (out / "summary.csv").exists()
    assert sqlite3.connect(out / "catalog.sqlite").execute("SELECT * FROM runs").fetchall() == []


def test_an_input_over_the_timeout_fails_alone(files, tmp_path, run_cli):
    """A recording that takes seconds to analyse (6.2 M samples: a relay test at a 0.25 ms scan,
    about 8 s on a quiet machine, 20x a small one) fails as timed out; the small ones beside it
    are done, and the batch exits 1 with the one failure.  The timeout is 4x the slowest small
    analysis measured here first (at least 2 s), so that a loaded machine slows both sides."""
    import time

    from relayid.analyze import analyze_file
    from relayid.io.writers import write_parquet
    from relayid.plant import Plant
    from relayid.simulate import Relay, simulate

    p = _plant(files, tmp_path, bad=False)
    small = 0.0
    for f in ("a.csv", "b.parquet", "ros/c.mcap", "ros/d.bag"):
        t0 = time.perf_counter()
        analyze_file(p / f)
        small = max(small, time.perf_counter() - t0)
    timeout = f"{max(2.0, 4.0 * small):.3g}"
    sim = simulate(
        Plant.fopdt(1.0, 10.0, 2.0), Relay(1.0, 0.05), duration=1500, scan_time=0.01, pre_time=50
    )
    t = np.arange(int(sim.t[-1] / 2.5e-4)) * 2.5e-4  # (held u, interpolated y: 40x finer)
    j = np.searchsorted(sim.t, t, side="right") - 1
    fine = {"u": (t, sim.u[j]), "y": (t, np.interp(t, sim.t, sim.y))}
    write_parquet(p / "long.parquet", {TAGS[k]: v for k, v in fine.items()}, EPOCH)
    rc, _out, err = run_cli(
        "batch", p, "--out", tmp_path / "o", "--jobs", "2", "--timeout", timeout
    )
    assert rc == 1, err
    rows = {Path(r["input"]).name: r for r in _summary(tmp_path / "o")}
    assert rows["long.parquet"]["status"] == "failed"
    assert rows["long.parquet"]["error"].endswith(f"long.parquet: timed out after {timeout} s")
    assert {n for n, r in rows.items() if r["status"] == "ok"} == {
        "a.csv",
        "b.parquet",
        "c.mcap",
        "d.bag",
    }
    assert not (tmp_path / "o" / "reports" / "long.parquet.json").exists()


@pytest.mark.parametrize(
    ("args", "msg"),
    [
        (("--timeout", "0"), "--timeout must be a positive number of seconds"),
        (("--timeout", "5", "--engine", "dask"), "--timeout works with the local engine only"),
    ],
)
def test_bad_timeouts_are_usage_errors(files, tmp_path, run_cli, args, msg):
    rc, out, err = run_cli("batch", files / "a.csv", "--out", tmp_path / "o", *args)
    assert rc == 2 and out == "" and msg in err and len(err.strip().splitlines()) == 1


def test_prune_drops_the_results_of_deleted_inputs(files, tmp_path, run_cli):
    p = _plant(files, tmp_path, bad=False)
    out = tmp_path / "out"
    first = run_batch([p], out, jobs=1, progress="quiet")
    assert first.ok == 4
    report = out / next(r["report"] for r in first.rows if r["input"] == str(p / "a.csv"))
    os.remove(p / "a.csv")
    kept = run_batch([p], out, jobs=1, progress="quiet")
    assert kept.stale == 1 and kept.pruned == 0 and len(kept.rows) == 3
    assert report.exists()  # without --prune nothing is lost
    rc, _o, err = run_cli("batch", p, "--out", out, "--prune")
    assert rc == 0 and "1 gone since the last run, pruned" in err
    assert not report.exists()
    assert len(list((out / "reports").iterdir())) == 3
    with sqlite3.connect(out / "catalog.sqlite") as db:
        inputs = {r[0] for r in db.execute("SELECT input FROM results")}
        hist = {r[0] for r in db.execute("SELECT input FROM history")}
    assert str(p / "a.csv") not in inputs and len(inputs) == 3
    assert str(p / "a.csv") in hist  # the trend keeps what was measured
    _check_consistent(out)


def test_a_schema_1_catalog_gains_the_test_column_and_stays_readable(tmp_path):
    import sqlite3

    from relayid.catalog import Catalog

    path = tmp_path / "catalog.sqlite"
    with Catalog(path):
        pass
    db = sqlite3.connect(path)  # what relayid before issue 12 wrote: no history.test
    db.execute("ALTER TABLE history DROP COLUMN test")
    db.execute("PRAGMA user_version=1")
    db.commit()
    db.close()
    with Catalog(path, create=False) as cat:  # reading (relayid history) leaves it as it is
        assert cat.history("x") == []
    assert sqlite3.connect(path).execute("PRAGMA user_version").fetchone()[0] == 1
    with Catalog(path):  # a batch writing to it migrates it
        pass
    db = sqlite3.connect(path)
    cols = [r[1] for r in db.execute("PRAGMA table_info(history)")]
    assert "test" in cols and db.execute("PRAGMA user_version").fetchone()[0] == 2


def test_summary_csv_cells_never_start_a_formula(tmp_path):
    import csv

    import pyarrow.parquet as pq

    from relayid.batch import write_summary

    rows = [{"input": "-rm.csv", "loop": "=HYPERLINK(1)", "status": "ok", "Kp": -0.5, "tests": 1}]
    write_summary(rows, tmp_path)
    with open(tmp_path / "summary.csv", newline="") as f:
        (row,) = list(csv.DictReader(f))
    assert row["loop"] == "'=HYPERLINK(1)" and row["input"] == "'-rm.csv"  # text, not formulas
    assert float(row["Kp"]) == -0.5  # numbers stay numbers
    table = pq.read_table(tmp_path / "summary.parquet")
    assert table.column("loop")[0].as_py() == "=HYPERLINK(1)"


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this platform")
def test_a_fifo_among_the_inputs_fails_alone_and_never_hangs(tmp_path, run_cli):
    import csv

    d = tmp_path / "in"
    d.mkdir()
    (d / "junk.csv").write_text("not,a\nrecording,at all\n")  # fails, as inputs do
    os.mkfifo(d / "pipe.csv")  # found in a folder: not a recording, skipped
    named = tmp_path / "named.csv"
    os.mkfifo(named)  # named on the command line: a failed row
    rc, _o, err = run_cli("batch", d, named, "--out", tmp_path / "o", "--jobs", "1")
    assert rc == 1, err
    with open(tmp_path / "o" / "summary.csv", newline="") as f:
        rows = {os.path.basename(r["input"]): r for r in csv.DictReader(f)}
    assert set(rows) == {"junk.csv", "named.csv"}
    assert rows["named.csv"]["status"] == "failed" and "is a FIFO" in rows["named.csv"]["error"]
    for cmd in (["analyze", named, "-q"], ["signals", named]):
        rc, out, err = run_cli(*cmd)
        assert rc == 2 and out == "" and err.strip().endswith("relayid reads regular files")
