import json
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest

from relayid.report import schema


def _run(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "relayid", *map(str, args)], capture_output=True, text=True, cwd=cwd
    )


def test_python_dash_m_relayid_runs():
    r = _run("--version")
    assert r.returncode == 0 and r.stdout.startswith("relayid ")


@pytest.fixture(scope="module")
def ex3_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli") / "ex3.csv"
    from relayid.cli import main

    assert (
        main(
            [
                "simulate",
                str(path),
                "--den",
                "10 1",
                "--delay",
                "2",
                "--delta-i",
                "0.05",
                "--duration",
                "100",
                "--pre",
                "20",
            ]
        )
        == 0
    )
    return path


def test_analyze_writes_the_report_and_a_summary(run_cli, ex3_csv, tmp_path):
    out = tmp_path / "sub" / "ex3.json"
    rc, stdout, stderr = run_cli("analyze", ex3_csv, "-o", out)
    assert rc == 0 and stdout == ""
    rep = json.loads(out.read_text())
    import jsonschema

    jsonschema.validate(rep, schema())
    kp = rep["tests"][0]["estimates"]["Kp"]["value"]
    assert kp == pytest.approx(1.0, rel=4e-6)  # README: within 4e-6 at a 10 ms scan
    assert "Kp" in stderr and "fopdt (atv)" in stderr


def test_analyze_to_stdout_with_quiet(run_cli, ex3_csv):
    rc, stdout, stderr = run_cli("analyze", ex3_csv, "-q", "--u", "u", "--y", "y", "-o", "-")
    assert rc == 0 and stderr == ""
    assert json.loads(stdout)["source"]["signals"] == {"u": "u", "y": "y", "sp": None}


def test_simulate_parquet_holds_the_named_columns(run_cli, tmp_path):
    out = tmp_path / "s.parquet"
    rc, _, err = run_cli(
        "simulate",
        out,
        "--den",
        "16.8 1",
        "--gain",
        "12.8",
        "--delay",
        "1",
        "--delta-i",
        "0.1",
        "--duration",
        "20",
        "--names",
        "OP,PV,SP",
        "--start-time",
        "2026-03-05T08:00:00Z",
    )
    assert rc == 0, err
    table = pq.read_table(out)
    assert table.column_names == ["timestamp", "OP", "PV", "SP"]
    assert table.num_rows == 2000
    assert str(table.column("timestamp")[0].as_py()) == "2026-03-05 08:00:00+00:00"


@pytest.mark.parametrize(
    "args, code, needle",
    [
        (["analyze", "{missing}"], 2, "no such file"),
        (["analyze", "{garbage}"], 2, "{garbage}"),
        (["analyze", "{empty}"], 2, "the file is empty"),
        (["analyze", "{csv}", "--u", "nope"], 2, "no signal 'nope' for u"),
        (
            ["simulate", "{out}", "--den", "__import__('os').system('true')", "--duration", "5"],
            2,
            "is not a list of numbers",
        ),
        (
            ["simulate", "{out}", "--den", "1 1", "--duration", "5", "--scan-time", "0"],
            2,
            "scan_time",
        ),
    ],
)
def test_bad_input_is_one_line_no_traceback_and_nonzero(tmp_path, ex3_csv, args, code, needle):
    garbage = tmp_path / "garbage.bin"
    garbage.write_bytes(bytes(range(256)) * 10)
    empty = tmp_path / "empty.csv"
    empty.write_bytes(b"")
    names = {
        "missing": tmp_path / "nope.csv",
        "garbage": garbage,
        "empty": empty,
        "csv": ex3_csv,
        "out": tmp_path / "o.csv",
    }
    argv = [a.format(**names) for a in args]
    r = _run(*argv)
    assert r.returncode == code
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert needle.format(**names) in lines[0]
    assert not (tmp_path / "o.csv").exists()


def test_package_import_is_light_and_the_public_api_resolves():
    code = (
        "import sys, relayid; heavy = [m for m in ('scipy', 'pandas', 'pyarrow', 'matplotlib', "
        "'mcap', 'rosbags', 'dask') if m in sys.modules]; print(heavy); "
        "print(relayid.analyze.analyze.__name__, relayid.simulate.simulate.__name__, "
        "relayid.read.__name__)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == ["[]", "analyze simulate read"]


def test_time_column_option_picks_the_time_column(run_cli, tmp_path):
    from relayid.io.writers import write_csv
    from relayid.plant import Plant
    from relayid.simulate import Relay, simulate

    sim = simulate(
        Plant.fopdt(1.0, 10.0, 2.0), Relay(1.0, 0.05), duration=100, scan_time=0.02, pre_time=20
    )
    n = np.arange(sim.t.size, dtype=float)  # a row counter first, the real seconds last
    path = tmp_path / "odd.csv"
    write_csv(
        path,
        {"n": (sim.t, n), "OP": (sim.t, sim.u), "PV": (sim.t, sim.y), "secs": (sim.t, sim.t)},
        None,
        time_style="none",
    )
    rc, out, err = run_cli(
        "analyze", path, "--u", "OP", "--y", "PV", "-q", "--time-column", "secs", "-o", "-"
    )
    assert rc == 0, err
    e = json.loads(out)["tests"][0]["estimates"]
    # Example 3 at 20 ms: 1.3e-7 in the README's Kp-against-scan table
    assert e["Kp"]["value"] == pytest.approx(1.0, rel=1e-6)
    assert e["Pu"]["value"] == pytest.approx(7.37, rel=0.01)


def _ex3():  # type: ignore[no-untyped-def]
    from helpers import REPO

    return REPO / "sample_logs" / "ex3_fopdt.csv"


@pytest.mark.parametrize("target", ["folder", "symlink", "device"])
def test_a_report_target_relayid_must_not_replace_is_a_one_line_error(tmp_path, run_cli, target):
    import os

    keep = tmp_path / "keep.txt"
    keep.write_text("the user's file\n")
    out = {
        "folder": tmp_path,
        "symlink": tmp_path / "link.json",
        "device": "/dev/null",
    }[target]
    if target == "symlink":
        os.symlink(keep, out)
    rc, stdout, err = run_cli("analyze", _ex3(), "-q", "-o", out)
    assert rc == 2 and stdout == ""
    assert len(err.strip().splitlines()) == 1 and str(out) in err and "Traceback" not in err
    assert keep.read_text() == "the user's file\n"
    if target == "symlink":
        assert os.path.islink(out)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".tmp-")]


@pytest.mark.skipif(not __import__("os").path.exists("/dev/full"), reason="no /dev/full here")
def test_a_full_standard_output_is_a_one_line_error():
    with open("/dev/full", "w") as full:
        res = subprocess.run(
            [sys.executable, "-m", "relayid", "analyze", str(_ex3()), "-q", "-o", "-"],
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
            check=False,
        )
    assert res.returncode == 2
    assert res.stderr.strip() == (
        "relayid: error: cannot write the report to standard output (No space left on device)"
    )
    with open("/dev/full", "w") as full:  # without -o the summary is the output
        res = subprocess.run(
            [sys.executable, "-m", "relayid", "analyze", str(_ex3()), "-q"],
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
            check=False,
        )
    assert res.returncode == 2
    assert res.stderr.strip() == (
        "relayid: error: cannot write the summary to standard output (No space left on device)"
    )
