"""Start-up is part of speed (issue 14): what importing the CLI and reading a log pull in.

Each check runs in a fresh interpreter, so that nothing another test imported counts."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


def _modules_after(code: str) -> set[str]:
    out = subprocess.run(
        [sys.executable, "-c", code + "\nimport sys, json; print(json.dumps(sorted(sys.modules)))"],
        check=True,
        capture_output=True,
        text=True,
        cwd=ROOT,
    ).stdout
    return set(json.loads(out.strip().splitlines()[-1]))


def test_importing_the_cli_loads_no_heavy_module():
    # pandas 0.8 s, scipy.stats 0.6 s, scipy.signal 1.4 s, pyarrow 0.3 s on this machine
    mods = _modules_after("import relayid.cli")
    heavy = {"pandas", "scipy", "scipy.stats", "scipy.signal", "scipy.optimize", "pyarrow"}
    assert not heavy & mods, heavy & mods


@pytest.mark.parametrize("name", ["ex3_fopdt.csv", "ex3_fopdt.parquet", "ex4_sopdt_50ms.long.csv"])
def test_reading_a_historian_export_does_not_import_pandas(tmp_path, name):
    """pyarrow's ``to_numpy`` imports pandas (0.8 s): the readers take numbers and booleans
    from the arrays' buffers (``relayid.io.tabular.values.arrow_numpy``)."""
    path = ROOT / "sample_logs" / name
    mods = _modules_after(f"import relayid.io as io\nio.read({str(path)!r})")
    assert "pandas" not in mods


@pytest.mark.parametrize(
    ("name", "loaded"),
    [
        ("ex3_fopdt.csv", {"relayid.io.tabular.csv"}),
        ("ex3_fopdt.parquet", {"relayid.io.tabular.parquet"}),
        ("ex4_sopdt_50ms.mcap", {"relayid.io.ros.mcap"}),
    ],
)
def test_detecting_a_format_loads_only_the_readers_it_could_be(name, loaded):
    """A file's first bytes rule out the binary formats it does not start like: reading a
    CSV loads neither the Parquet nor the ROS readers (nor the ROS libraries)."""
    path = ROOT / "sample_logs" / name
    mods = _modules_after(f"import relayid.io as io\nio.read({str(path)!r})")
    readers = {
        "relayid.io.tabular.csv",
        "relayid.io.tabular.parquet",
        "relayid.io.ros.mcap",
        "relayid.io.ros.bag1",
        "relayid.io.ros.bag2",
    }
    assert readers & mods == loaded
    if "relayid.io.ros.mcap" not in loaded:
        assert not {"mcap", "rosbags", "sqlite3"} & mods


def test_arrow_numpy_is_pyarrows_to_numpy():
    import pyarrow as pa

    from relayid.io.tabular.values import arrow_numpy

    rng = np.random.default_rng(0)
    f = rng.standard_normal(1000)
    cases = [
        pa.array(f),
        pa.array(f).slice(7, 500),  # an offset into the buffer
        pa.chunked_array([pa.array(f[:300]), pa.array(f[300:])]),
        pa.array(rng.integers(-5, 5, 1000)),
        pa.array(rng.integers(0, 5, 1000).astype(np.uint16)),
        pa.array(rng.random(1000) > 0.5).slice(3, 990),  # bits not byte-aligned
        pa.array(f.astype(np.float32)),
        pa.array((f * 1e9).astype("int64")).cast(pa.timestamp("ns")),
        pa.array([1.0, None, 3.0]),  # nulls: pyarrow's own conversion
        pa.array([True, None]),
    ]
    for arr in cases:
        ref = np.asarray(arr.to_numpy(zero_copy_only=False))
        got = arrow_numpy(arr)
        assert got.dtype == ref.dtype, (arr.type, got.dtype, ref.dtype)
        np.testing.assert_array_equal(got, ref)


@pytest.mark.parametrize("name", ["ex3_fopdt.csv", "ex4_sopdt_50ms.mcap", "ex1_wood_berry.parquet"])
def test_listing_the_signals_of_a_log_imports_no_scipy(name):
    """``relayid signals`` reads and lists: no fit, so none of scipy (0.3-0.9 s to import
    here; the analysis itself takes scipy's solvers and filters, imported inside the fits)."""
    path = ROOT / "sample_logs" / name
    argv = ["relayid", "signals", str(path)]
    code = f"import sys\nfrom relayid.cli import main\nsys.argv = {argv!r}\nmain()"
    mods = _modules_after(code)
    assert "relayid.cli" in mods
    assert not {m for m in mods if m == "scipy" or m.startswith("scipy.")}
    assert "pandas" not in mods
