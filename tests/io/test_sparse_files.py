"""A 10 GiB file that starts like a recording and holds nothing (a sparse file: a zeroed or
never-written tail) is refused in one line, at once and in little memory, by every reader --
not walked nine bytes at a time (the MCAP record scan read opcode 0 records for hours)."""

from __future__ import annotations

import os
import resource
import subprocess
import sys

import pytest

SIZE = 10 * 2**30

HEADS = {
    "mcap": (b"\x89MCAP0\r\n", "no complete message"),
    "rosbag1": (b"#ROSBAG V2.0\n", "header record is missing"),
    "parquet": (b"PAR1", "truncated Parquet file"),
    "csv": (b"time,u,y\n", "not a recording relayid can read"),
}


@pytest.mark.parametrize("fmt", list(HEADS))
def test_a_10_gib_sparse_file_is_refused_in_one_line(tmp_path, fmt):
    head, why = HEADS[fmt]
    p = tmp_path / f"sparse.{fmt}"
    with open(p, "wb") as f:
        f.write(head)
        f.truncate(SIZE)
    if os.stat(p).st_blocks * 512 > 2**24:
        pytest.skip("this file system does not keep sparse files sparse")
    r = subprocess.run(
        [sys.executable, "-m", "relayid.cli", "analyze", str(p), "-q"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    peak_kib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss  # (any child so far)
    assert r.returncode == 2 and r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(p) in lines[0] and why in lines[0], r.stderr
    assert peak_kib < 2**20  # under 1 GiB
