"""A batch killed mid-way and run again ends with the reports of a batch never interrupted: the
same report names and the same contents (issue 32: the names differed)."""

from __future__ import annotations

import datetime as dt
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
EPOCH = dt.datetime(2026, 3, 1, 6, 0, tzinfo=dt.timezone.utc)
TAGS = {"u": "TIC101.OP", "y": "TIC101.PV", "sp": "TIC101.SP"}

#: two loops whose names share a safe name (``TIC_101``): their reports' names collide too
CONFIG = """\
[[loop]]
name = "TIC_101"
match = ["*.csv", "*.parquet"]
u = "TIC101.OP"
y = "TIC101.PV"

[[loop]]
name = "TIC/101"
match = ["*.csv", "*.parquet"]
u = "TIC101.OP"
y = "TIC101.PV"
"""


@pytest.fixture(scope="module")
def folder(tmp_path_factory):  # type: ignore[no-untyped-def]
    """Three pairs of inputs whose stems collide (``r000.csv`` and ``r000.parquet``: reports named
    by their suffix), under two loops whose names collide (a hash added), and the config."""
    from relayid.io.writers import write_csv, write_parquet
    from relayid.plant import Plant
    from relayid.simulate import Relay, simulate

    sim = simulate(
        Plant.fopdt(1.0, 10.0, 2.0), Relay(1.0, 0.05), duration=100, scan_time=0.05, pre_time=20
    )
    d = tmp_path_factory.mktemp("interrupted")
    src = d / "in"
    src.mkdir()
    write_csv(src / "r000.csv", sim.series(TAGS), EPOCH)
    write_parquet(src / "r000.parquet", sim.series(TAGS), EPOCH)
    for i in range(1, 3):
        for ext in (".csv", ".parquet"):
            shutil.copy(src / f"r000{ext}", src / f"r{i:03d}{ext}")
    (d / "loops.toml").write_text(CONFIG)
    return d


def _batch(folder: Path, out: Path) -> subprocess.Popen[bytes]:
    cmd = [sys.executable, "-m", "relayid", "batch", str(folder / "in"), "--out", str(out)]
    cmd += ["--config", str(folder / "loops.toml"), "--jobs", "1"]
    env = {**os.environ, "PYTHONPATH": str(REPO / "src"), "OPENBLAS_NUM_THREADS": "1"}
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)


def _reports(out: Path) -> dict[str, dict]:  # type: ignore[type-arg]
    """Report name -> content, without what differs between any two runs (the time the
    report was written and relayid's run time)."""
    got = {}
    for name in sorted(os.listdir(out / "reports")):
        rep = json.loads((out / "reports" / name).read_text())
        for volatile in ("created_at", "generated_at", "elapsed_s", "timings"):
            rep.pop(volatile, None)
        got[name] = rep
    return got


def _kill_after(proc: subprocess.Popen[bytes], out: Path, reports: int) -> None:
    """SIGKILL ``proc`` once ``reports`` reports are under their final names."""
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            d = out / "reports"
            if d.is_dir() and sum(not n.startswith(".") for n in os.listdir(d)) >= reports:
                break
            time.sleep(0.005)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()


@pytest.fixture(scope="module")
def uninterrupted(folder):  # type: ignore[no-untyped-def]
    out = folder / "clean"
    proc = _batch(folder, out)
    _o, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err.decode()[-2000:]
    want = _reports(out)
    assert len(want) == 12  # 6 inputs x 2 loops
    assert len({n.split("__")[1].split(".")[0] for n in want}) == 3  # stems collide: suffixes
    return want


@pytest.mark.parametrize("after", [1, 3, 7])
def test_a_killed_batch_rerun_has_the_reports_of_an_uninterrupted_one(
    folder, uninterrupted, tmp_path, after
):
    """Killed once ``after`` reports are written (the tasks run in order, four a stem: 3 and 7
    leave one task of a stem's four, which the rerun named alone, without suffix or hash)."""
    want = uninterrupted
    out = tmp_path / "killed"
    _kill_after(_batch(folder, out), out, after)
    assert 0 < len(os.listdir(out / "reports")) < 12  # killed mid-way
    proc = _batch(folder, out)
    _o, err = proc.communicate(timeout=600)
    assert proc.returncode == 0, err.decode()[-2000:]
    got = _reports(out)
    assert sorted(got) == sorted(want)
    for name, rep in want.items():
        assert got[name] == rep, name
