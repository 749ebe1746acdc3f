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

pytest.importorskip("s3fs", reason="s3fs (the s3 extra) is not installed: pip install relayid[s3]")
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


def _get_inputs(s3, key_id: str, bucket: str, prefix: str) -> list[dict]:
    return [
        r
        for r in get_objects(s3.requests(), key_id, bucket)
        if r["url"].split(bucket + "/", 1)[-1].startswith(prefix)
    ]


def _objects(bucket: str, prefix: str) -> dict[str, bytes]:
    fs = _fs()
    return {p[len(bucket) + 1 :]: fs.cat_file(p) for p in fs.find(f"{bucket}/{prefix}")}


def _truth_checked(report: dict) -> None:
    """The plant is e^-2s/(10s+1): a static gain of 1 (the docs' 5 % on a clean test)."""
    kp = report["tests"][0]["estimates"]["Kp"]["value"]
    assert 0.95 < kp < 1.05


def test_dask_workers_read_the_objects_and_the_client_reads_none(s3, bucket, files, tmp_path):
    pytest.importorskip("dask.distributed")
    from dask.distributed import Client, LocalCluster

    from relayid.batch import run_batch

    _put(
        bucket,
        files,
        {"exports/a.csv": "a.csv", "exports/b.parquet": "b.parquet", "exports/ros/c.mcap": "c.mcap"},
    )
    _fs().pipe_file(f"{bucket}/exports/notes.md", b"# not a recording\n")
    local = run_batch([files], tmp_path / "local", jobs=1, progress="quiet")
    assert local.ok == 3
    s3.reset()
    log = tmp_path / "stderr.txt"
    with (
        LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            env=s3.env(WORKER_KEY),
        ) as cluster,
        Client(cluster) as client,
        open(log, "w") as stream,
    ):
        res = run_batch(
            [f"s3://{bucket}/exports/"],
            f"s3://{bucket}/relayid/",
            engine="dask",
            dask_client=client,
            catalog=tmp_path / "cat.sqlite",
            progress="log",
            stream=stream,
        )
    assert res.exit_code == 0 and res.ok == 3 and res.failed == 0
    assert res.passed_over == {"not a recording": 1}
    # the workers read the inputs (signed with their key); the client read none of their bytes
    assert len(_get_inputs(s3, WORKER_KEY, bucket, "exports/")) >= 3
    assert _get_inputs(s3, CLIENT_KEY, bucket, "exports/") == []
    out = _objects(bucket, "relayid/")
    assert set(out) == {
        "relayid/summary.csv",
        "relayid/summary.parquet",
        "relayid/reports/default__a.json",
        "relayid/reports/default__b.json",
        "relayid/reports/default__ros_c.json",
    }
    for name, here in (("a", "a"), ("b", "b"), ("ros_c", "c")):
        got = json.loads(out[f"relayid/reports/default__{name}.json"])
        want = json.loads((tmp_path / "local" / "reports" / f"default__{here}.json").read_text())
        assert got["source"]["path"].startswith(f"s3://{bucket}/exports/")
        assert got["source"]["sha256"] is None  # not hashed: the ETag names the version
        assert got["tests"] == want["tests"]  # the same numbers as from the local files
        _truth_checked(got)
    # the credentials are in no output, no log line, the catalog, nor the tasks sent
    from relayid.batch.plan import Task
    from relayid.config import default_config

    loop = default_config().loops[0]
    graph = pickle.dumps([Task(f"s3://{bucket}/exports/a.csv", loop)])
    for blob in [*out.values(), (tmp_path / "cat.sqlite").read_bytes(), log.read_bytes(), graph]:
        assert SECRET.encode() not in blob
    assert SECRET.encode() not in str(s3.requests()).encode()  # (the secret signs, unsent)
