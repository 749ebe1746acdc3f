"""Recordings on object storage: a real local S3 server (moto in server mode, one per test
session, in a subprocess) with real buckets and objects read through s3fs; a Dask LocalCluster
of two worker processes that read from it (issue 36)."""

from __future__ import annotations

import datetime as dt
import json
import pickle
import shutil
import sqlite3
from pathlib import Path

import pytest

pytest.importorskip("s3fs", reason="the s3 extra (s3fs) is not installed: pip install 'relayid[s3]'")
pytest.importorskip("moto.server", reason="moto[server] is not installed (the test extra)")

from store_server import SECRET, get_objects, start_s3_server  # noqa: E402

EPOCH = dt.datetime(2026, 3, 1, 6, 0, tzinfo=dt.timezone.utc)
TAGS = {"u": "TIC101.OP", "y": "TIC101.PV", "sp": "TIC101.SP"}
TOPICS = {"u": "/tic101/op", "y": "/tic101/pv", "sp": "/tic101/sp"}
CLIENT_KEY = "CLIENTKEY"
WORKER_KEY = "WORKERKEY"


@pytest.fixture(scope="session")
def s3(tmp_path_factory):
    """The server, and this process's credentials for it (``CLIENT_KEY``)."""
    srv = start_s3_server(tmp_path_factory.mktemp("moto"))
    mp = pytest.MonkeyPatch()
    for k, v in srv.env(CLIENT_KEY).items():
        mp.setenv(k, v)
    try:
        yield srv
    finally:
        mp.undo()
        srv.stop()


@pytest.fixture(scope="session")
def sim():
    from relayid.plant import Plant
    from relayid.simulate import Relay, simulate

    return simulate(
        Plant.fopdt(1.0, 10.0, 2.0), Relay(1.0, 0.05), duration=100, scan_time=0.02, pre_time=20
    )


@pytest.fixture(scope="session")
def files(sim, tmp_path_factory):
    from relayid.io.writers import write_csv, write_parquet
    from relayid.testing import write_mcap_ros2

    d = tmp_path_factory.mktemp("store-recordings")
    write_csv(d / "a.csv", sim.series(TAGS), EPOCH)
    write_parquet(d / "b.parquet", sim.series(TAGS), EPOCH)
    write_mcap_ros2(d / "c.mcap", sim.series(TOPICS), EPOCH)
    return d


def _fs():
    import s3fs

    return s3fs.S3FileSystem(skip_instance_cache=True)


_N = [0]


@pytest.fixture
def bucket(s3):
    """A fresh bucket."""
    _N[0] += 1
    name = f"plant-{_N[0]}-{id(s3) % 9973}"
    _fs().mkdir(name)
    return name


def _put(bucket: str, files: Path, names: dict[str, str]) -> None:
    fs = _fs()
    for key, local in names.items():
        fs.put_file(str(files / local), f"{bucket}/{key}")


def test_read_url_gives_the_local_recording(s3, bucket, files):
    import numpy as np

    import relayid

    _put(bucket, files, {"x/a.csv": "a.csv", "x/b.parquet": "b.parquet", "x/c.mcap": "c.mcap"})
    for key, local, u, y in (
        ("x/a.csv", "a.csv", TAGS["u"], TAGS["y"]),
        ("x/b.parquet", "b.parquet", TAGS["u"], TAGS["y"]),
        ("x/c.mcap", "c.mcap", TOPICS["u"], TOPICS["y"]),
    ):
        url = f"s3://{bucket}/{key}"
        a = relayid.read(url, u=u, y=y)
        b = relayid.read(files / local, u=u, y=y)
        assert a.source.path == url
        assert a.source.format == b.source.format
        for role in ("u", "y"):
            np.testing.assert_array_equal(a.signals[role].t, b.signals[role].t)
            np.testing.assert_array_equal(a.signals[role].values, b.signals[role].values)
