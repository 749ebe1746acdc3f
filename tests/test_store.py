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

    names = {"a.csv": "a.csv", "b.parquet": "b.parquet", "ros/c.mcap": "c.mcap"}
    _put(bucket, files, {"exports/" + k: v for k, v in names.items()})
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


def test_rerun_skips_unchanged_objects_unread_and_redoes_a_replaced_one(
    s3, bucket, files, tmp_path, sim
):
    from relayid.batch import run_batch
    from relayid.io.writers import write_csv

    _put(bucket, files, {"in/a.csv": "a.csv", "in/b.parquet": "b.parquet"})
    cat = tmp_path / "cat.sqlite"

    def run():
        return run_batch(
            [f"s3://{bucket}/in/"], f"s3://{bucket}/out", jobs=1, progress="quiet", catalog=cat
        )

    first = run()
    assert (first.processed, first.ok, first.skipped) == (2, 2, 0)
    with sqlite3.connect(cat) as db:
        rows = dict(db.execute("SELECT input, sha256 FROM results"))
    info = _fs().info(f"{bucket}/in/a.csv")
    assert rows[f"s3://{bucket}/in/a.csv"] == f"etag:{info['ETag'].strip(chr(34))}:{info['size']}"
    before = _objects(bucket, "out/")
    s3.reset()
    second = run()
    assert (second.processed, second.skipped) == (0, 2)
    assert _get_inputs(s3, CLIENT_KEY, bucket, "in/") == []  # unchanged: not read, not hashed
    # a.csv replaced by an export of the same test with the gain doubled
    import dataclasses

    sim2 = dataclasses.replace(sim, y=sim.y0 + 2 * (sim.y - sim.y0))
    write_csv(tmp_path / "a2.csv", sim2.series(TAGS), EPOCH)
    _fs().put_file(str(tmp_path / "a2.csv"), f"{bucket}/in/a.csv")
    third = run()
    assert (third.processed, third.skipped, third.ok) == (1, 1, 1)
    after = _objects(bucket, "out/")
    assert after["out/reports/default__b.json"] == before["out/reports/default__b.json"]
    kp = json.loads(after["out/reports/default__a.json"])["tests"][0]["estimates"]["Kp"]["value"]
    assert 1.9 < kp < 2.1  # the new object's gain, 2 (5 %)
    summary = after["out/summary.csv"].decode()
    assert summary.count("\n") == 3 and ",skipped," in summary and ",ok," in summary
    # a report deleted from the store is written again (the listing says it is gone)
    _fs().rm_file(f"{bucket}/out/reports/default__b.json")
    fourth = run()
    assert (fourth.processed, fourth.skipped) == (1, 1)
    again = json.loads(_objects(bucket, "out/")["out/reports/default__b.json"])
    assert again["tests"] == json.loads(before["out/reports/default__b.json"])["tests"]


def test_analyze_cli_reads_a_url_and_writes_the_report_there(s3, bucket, files, run_cli):
    _put(bucket, files, {"x/b.parquet": "b.parquet"})
    url = f"s3://{bucket}/x/b.parquet"
    code, out, err = run_cli("analyze", url, "-o", f"s3://{bucket}/r/b.json", "-q")
    assert code == 0, err
    report = json.loads(_fs().cat_file(f"{bucket}/r/b.json"))
    assert report["source"]["path"] == url and report["source"]["format"] == "parquet"
    _truth_checked(report)
    code, out, err = run_cli("analyze", f"s3://{bucket}/x/missing.parquet")
    assert code == 2
    assert err.strip().splitlines() == [
        f"relayid: error: s3://{bucket}/x/missing.parquet: cannot open (no such object)"
    ]
    assert SECRET not in out + err


def test_parquet_on_a_store_is_read_by_ranges_not_whole(s3, bucket, sim, tmp_path):
    """A wide export of 40 tags of which the loop uses two: the worker fetches the footer and
    those two columns' chunks, under a quarter of the object."""
    import numpy as np

    from relayid import _store, read
    from relayid.io.writers import write_parquet

    series = sim.series(TAGS)
    rng = np.random.default_rng(1)
    t = series[TAGS["u"]][0]
    for k in range(40):
        series[f"OTHER{k:02d}.PV"] = (t, rng.normal(size=t.size))
    write_parquet(tmp_path / "wide.parquet", series, EPOCH)
    _fs().put_file(str(tmp_path / "wide.parquet"), f"{bucket}/w/wide.parquet")
    size = (tmp_path / "wide.parquet").stat().st_size
    n0 = _store.bytes_read()
    rec = read(f"s3://{bucket}/w/wide.parquet", u=TAGS["u"], y=TAGS["y"])
    fetched = _store.bytes_read() - n0
    local = read(tmp_path / "wide.parquet", u=TAGS["u"], y=TAGS["y"])
    np.testing.assert_array_equal(rec.signals["y"].values, local.signals["y"].values)
    assert 0 < fetched < size / 4, (fetched, size)


def test_read_an_open_fsspec_file_and_the_url_errors(s3, bucket, files):
    import numpy as np

    from relayid import read
    from relayid.errors import ReaderError

    _put(bucket, files, {"f/a.csv": "a.csv"})
    fs = _fs()
    with fs.open(f"{bucket}/f/a.csv", "rb") as f:
        rec = read(f, u=TAGS["u"], y=TAGS["y"])
    assert rec.source.path == f"s3://{bucket}/f/a.csv"
    local = read(files / "a.csv", u=TAGS["u"], y=TAGS["y"])
    np.testing.assert_array_equal(rec.signals["u"].values, local.signals["u"].values)
    with pytest.raises(ReaderError, match=rf"^s3://{bucket}/f/: is a prefix \(a folder\)"):
        read(f"s3://{bucket}/f/")
    fs.pipe_file(f"{bucket}/f/empty.csv", b"")
    with pytest.raises(ReaderError, match=rf"^s3://{bucket}/f/empty.csv: the file is empty$"):
        read(f"s3://{bucket}/f/empty.csv")
    with pytest.raises(ReaderError, match=r"^nosuch://x/y.csv: unknown protocol 'nosuch'"):
        read("nosuch://x/y.csv")


def test_batch_on_a_missing_bucket_is_one_line(s3, tmp_path, run_cli):
    code, out, err = run_cli(
        "batch", "s3://no-such-bucket-here/x/", "--out", str(tmp_path / "o"), "-q"
    )
    assert code == 2
    assert err.strip().splitlines() == [
        "relayid: error: s3://no-such-bucket-here/x/: cannot open (no such object)"
    ]
    code, out, err = run_cli("batch", str(tmp_path), "--out", "s3://no-such-bucket-here/o/")
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    assert err.startswith("relayid: error: s3://no-such-bucket-here/o/.relayid-probe-")


def test_file_urls_read_and_batch_out_atomically(files, tmp_path):
    """``file://`` through fsspec as any other store: the reports appear whole under their
    names (a temporary name moved over the final one), nothing else is left behind."""
    import numpy as np

    from relayid import read
    from relayid.batch import run_batch

    rec = read(f"file://{files}/b.parquet", u=TAGS["u"], y=TAGS["y"])
    local = read(files / "b.parquet", u=TAGS["u"], y=TAGS["y"])
    np.testing.assert_array_equal(rec.signals["y"].values, local.signals["y"].values)
    src = tmp_path / "in"
    src.mkdir()
    shutil.copy(files / "a.csv", src / "a.csv")
    res = run_batch(
        [f"file://{src}/"],
        f"file://{tmp_path}/out",
        jobs=1,
        progress="quiet",
        catalog=tmp_path / "cat.sqlite",
    )
    assert res.exit_code == 0 and res.ok == 1
    left = sorted(p.relative_to(tmp_path / "out").as_posix() for p in (tmp_path / "out").rglob("*"))
    assert left == ["reports", "reports/default__a.json", "summary.csv", "summary.parquet"]
    _truth_checked(json.loads((tmp_path / "out" / "reports" / "default__a.json").read_text()))


def _grouped_mcap(path: Path, sim, others: int) -> None:
    """A ROS 2 MCAP holding the loop's three topics (interleaved in time, as recorded) and
    ``others`` other topics of the plant written one after the other, so that these lie in
    chunks of their own (256 KiB chunks, zstd)."""
    import numpy as np
    from mcap_ros2.writer import Writer

    series = sim.series(TOPICS)
    t = series[TOPICS["u"]][0]
    ns = np.int64(EPOCH.timestamp() * 1e9) + np.round(t * 1e9).astype(np.int64)
    rng = np.random.default_rng(3)
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=1 << 18)
        sch = w.register_msgdef("std_msgs/msg/Float64", "float64 data\n")
        for k in range(others):
            for tk, v in zip(ns, rng.normal(size=t.size), strict=True):
                w.write_message(f"/plant/fic{k}", sch, {"data": float(v)}, int(tk), int(tk))
        for i, tk in enumerate(ns):
            for topic in TOPICS.values():
                v = float(series[topic][1][i])
                w.write_message(topic, sch, {"data": v}, int(tk), int(tk))
        w.finish()


def _range_bytes(requests: list[dict], bucket: str, key: str) -> int:
    """The bytes the server sent of ``bucket/key``: the sum of the GETs' ``Range`` sizes (a GET
    without one: the whole object, counted as -1 to fail the caller's bound)."""
    total = 0
    for r in requests:
        url = r.get("url", "")
        if r.get("method") != "GET" or not url.split("?", 1)[0].endswith(f"/{bucket}/{key}"):
            continue
        rng = {k.lower(): v for k, v in (r.get("headers") or {}).items()}.get("range")
        if rng is None:
            return -1
        a, b = rng.removeprefix("bytes=").split("-")
        total += int(b) - int(a) + 1
    return total


def test_mcap_on_a_store_is_read_by_chunks_not_whole(s3, bucket, sim, tmp_path):
    """An MCAP of 20 other topics besides the loop's three: the footer and summary are read,
    then the chunks that hold the loop's topics (and the few bytes between chunks); the rest of
    the object is not fetched.  The signals are those of the local file, the gain the plant's."""
    import numpy as np

    from relayid import _store, analyze_file, read

    local = tmp_path / "robot.mcap"
    _grouped_mcap(local, sim, 20)
    size = local.stat().st_size
    _fs().put_file(str(local), f"{bucket}/logs/robot.mcap")
    url = f"s3://{bucket}/logs/robot.mcap"
    s3.reset()
    n0 = _store.bytes_read()
    rec = read(url, u=TOPICS["u"], y=TOPICS["y"])
    fetched = _store.bytes_read() - n0
    served = _range_bytes(s3.requests(), bucket, "logs/robot.mcap")
    want = read(local, u=TOPICS["u"], y=TOPICS["y"])
    for role in ("u", "y"):
        np.testing.assert_array_equal(rec.signals[role].t, want.signals[role].t)
        np.testing.assert_array_equal(rec.signals[role].values, want.signals[role].values)
    assert rec.warnings == want.warnings == ()
    assert rec.source.details == want.source.details  # counts read = the summary's
    assert 0 < served <= fetched < size / 4, (served, fetched, size)
    _truth_checked(analyze_file(url, u=TOPICS["u"], y=TOPICS["y"]).to_dict())


def test_mcap_on_a_store_without_index_or_cut_is_read_whole_as_a_local_file(
    s3, bucket, sim, tmp_path
):
    """Where the summary cannot say where the messages are (no summary; a file cut short) the
    object is read whole, with the warnings of the local file."""
    import struct

    import numpy as np
    from mcap.writer import Writer

    from relayid import _store, read

    series = sim.series(TOPICS)
    t = series[TOPICS["u"]][0]
    plain = tmp_path / "plain.mcap"
    with open(plain, "wb") as f:  # unchunked: no chunk index in the summary
        w = Writer(f, use_chunking=False)
        w.start()
        sch = w.register_schema("std_msgs/msg/Float64", "ros2msg", b"float64 data\n")
        chans = {p: w.register_channel(p, "cdr", sch) for p in TOPICS.values()}
        for i, tk in enumerate(t):
            ns = int(EPOCH.timestamp() * 1e9 + round(tk * 1e9))
            for topic, cid in chans.items():
                cdr = b"\x00\x01\x00\x00" + struct.pack("<d", series[topic][1][i])
                w.add_message(cid, log_time=ns, data=cdr, publish_time=ns)
        w.finish()
    grouped = tmp_path / "grouped.mcap"
    _grouped_mcap(grouped, sim, 4)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(grouped.read_bytes()[: grouped.stat().st_size * 2 // 3])
    for p in (plain, cut):
        _fs().put_file(str(p), f"{bucket}/w/{p.name}")
        n0 = _store.bytes_read()
        got = read(f"s3://{bucket}/w/{p.name}", u=TOPICS["u"], y=TOPICS["y"])
        assert _store.bytes_read() - n0 >= p.stat().st_size
        want = read(p, u=TOPICS["u"], y=TOPICS["y"])
        np.testing.assert_array_equal(got.signals["y"].values, want.signals["y"].values)
        codes = [w.code for w in got.warnings]
        assert codes == [w.code for w in want.warnings]
        assert ("truncated-file" in codes) == (p is cut)


def test_batch_html_to_a_store_writes_its_index_there(s3, bucket, files, tmp_path, run_cli):
    """``--html`` with ``--out`` on the store: ``index.html`` is put beside the reports and
    pages, linking each; an unchanged rerun puts it again (its rows skipped), nothing else is
    left on the store (no temporary object) and nothing is written beside the inputs."""
    _put(bucket, files, {"in/a.csv": "a.csv", "in/b.parquet": "b.parquet"})
    inputs = set(_objects(bucket, "in/"))
    out = f"s3://{bucket}/site"
    cat = str(tmp_path / "cat.sqlite")
    for run in (1, 2):
        code, _o, err = run_cli(
            "batch", f"s3://{bucket}/in/", "--out", out, "--html", "--catalog", cat
        )
        assert code == 0, err
        assert f"relayid batch: wrote {out}/index.html" in err
        got = _objects(bucket, "site/")
        assert set(got) == {
            "site/index.html",
            "site/summary.csv",
            "site/summary.parquet",
            "site/reports/default__a.json",
            "site/reports/default__a.html",
            "site/reports/default__b.json",
            "site/reports/default__b.html",
        }
        index = got["site/index.html"].decode()
        for name in ("a", "b"):  # each row links its page (its test's section)
            assert f'href="reports/default__{name}.html#test-0"' in index
        assert (",skipped," in got["site/summary.csv"].decode()) == (run == 2)
        kp = json.loads(got["site/reports/default__a.json"])["tests"][0]["estimates"]["Kp"]
        assert f"{kp['value']:.3g}"[:4] in index  # the row's Kp, as on the page
        _truth_checked(json.loads(got["site/reports/default__b.json"]))
    assert set(_objects(bucket, "in/")) == inputs


def test_batch_of_a_url_glob_takes_the_matching_objects(s3, bucket, files, tmp_path):
    """``s3://bucket/exports/*.parquet``: the Parquet objects directly under the prefix (one
    listing), not the CSV beside them nor the Parquet a level down; a pattern that matches
    nothing is a note, as a local one."""
    from relayid.batch import run_batch

    _put(
        bucket,
        files,
        {
            "exports/b.parquet": "b.parquet",
            "exports/a.csv": "a.csv",
            "exports/old/c.parquet": "b.parquet",
        },
    )
    res = run_batch(
        [f"s3://{bucket}/exports/*.parquet", f"s3://{bucket}/exports/*.bag"],
        tmp_path / "out",
        jobs=1,
        progress="quiet",
    )
    assert res.exit_code == 0
    assert [r["input"] for r in res.rows] == [f"s3://{bucket}/exports/b.parquet"]
    assert res.notes == [f"s3://{bucket}/exports/*.bag: the pattern matches nothing"]
    _truth_checked(json.loads((tmp_path / "out" / "reports" / "default__b.json").read_text()))
    res = run_batch(
        [f"s3://{bucket}/exports/**/*.parquet"], tmp_path / "out2", jobs=1, progress="quiet"
    )
    assert sorted(r["input"] for r in res.rows) == [
        f"s3://{bucket}/exports/b.parquet",
        f"s3://{bucket}/exports/old/c.parquet",
    ]


def test_ros1_bag_by_url_and_a_ros2_bag_refused_in_one_line(s3, bucket, sim, tmp_path, run_cli):
    """A ROS 1 bag on the store is read (once, into memory, bounded) with the local file's
    signals and warnings; a ROS 2 bag's SQLite file by URL is one line: copy it down."""
    import numpy as np

    from relayid import _store, read
    from relayid.testing import write_rosbag1, write_rosbag2

    bag = tmp_path / "run.bag"
    write_rosbag1(bag, sim.series(TOPICS), EPOCH, compression="lz4")
    _fs().put_file(str(bag), f"{bucket}/bags/run.bag")
    n0 = _store.bytes_read()
    got = read(f"s3://{bucket}/bags/run.bag", u=TOPICS["u"], y=TOPICS["y"])
    fetched = _store.bytes_read() - n0
    want = read(bag, u=TOPICS["u"], y=TOPICS["y"])
    assert got.source.format == want.source.format == "rosbag1"
    for role in ("u", "y"):
        np.testing.assert_array_equal(got.signals[role].t, want.signals[role].t)
        np.testing.assert_array_equal(got.signals[role].values, want.signals[role].values)
    assert got.warnings == want.warnings
    assert bag.stat().st_size <= fetched < 1.1 * bag.stat().st_size  # read once
    code, _o, err = run_cli("analyze", f"s3://{bucket}/bags/run.bag", "-q")
    assert code == 0, err
    ros2 = tmp_path / "ros2"
    write_rosbag2(ros2, sim.series(TOPICS), EPOCH)
    db3 = next(ros2.glob("*.db3"))
    _fs().put_file(str(db3), f"{bucket}/bags/{db3.name}")
    code, out, err = run_cli("analyze", f"s3://{bucket}/bags/{db3.name}")
    assert code == 2
    assert err.strip().splitlines() == [
        f"relayid: error: s3://{bucket}/bags/{db3.name}: a ROS 2 bag (SQLite .db3, metadata.yaml)"
        " is read from a local path only: copy its folder down first (from a URL relayid reads"
        " MCAP, ROS 1 bags, Parquet, CSV)"
    ]


def test_batch_plots_and_prune_on_a_store(s3, bucket, files, tmp_path, run_cli):
    """``--plots`` with ``--out`` on the store: the workers' figures put there; a figure gone
    from the store is drawn again on an unchanged rerun (the recording read from its URL);
    ``--prune`` drops the report of an input deleted from the store."""
    pytest.importorskip("matplotlib")
    _put(bucket, files, {"in/a.csv": "a.csv", "in/b.parquet": "b.parquet"})
    out = f"s3://{bucket}/res"
    cat = str(tmp_path / "cat.sqlite")
    args = ("batch", f"s3://{bucket}/in/", "--out", out, "--plots", "--catalog", cat)
    code, _o, err = run_cli(*args)
    assert code == 0, err
    figs = {k: v for k, v in _objects(bucket, "res/").items() if k.startswith("res/figures/")}
    assert set(figs) == {"res/figures/default__a.png", "res/figures/default__b.png"}
    assert all(v.startswith(b"\x89PNG\r\n\x1a\n") for v in figs.values())
    _fs().rm_file(f"{bucket}/res/figures/default__a.png")
    code, _o, err = run_cli(*args)
    assert code == 0, err
    assert "relayid batch: 1 figure written" in err
    again = _objects(bucket, "res/")
    assert again["res/figures/default__a.png"].startswith(b"\x89PNG\r\n\x1a\n")
    assert ",skipped," in again["res/summary.csv"].decode()
    _fs().rm_file(f"{bucket}/in/b.parquet")
    code, _o, err = run_cli(*args, "--prune")
    assert code == 0, err
    left = _objects(bucket, "res/")
    assert "res/reports/default__b.json" not in left
    assert "res/reports/default__a.json" in left
    assert left["res/summary.csv"].decode().count("\n") == 2  # the header and a's row
    _truth_checked(json.loads(left["res/reports/default__a.json"]))
