"""relayid batch on object storage: N recordings in a local S3 server (moto in server mode, a
subprocess), analysed by a Dask LocalCluster of 1 and 2 worker processes that read the objects
themselves; recordings per second, and the bytes the workers fetched per recording against the
object's size.

The recordings: the relay test of ``bench_batch.py`` (``e^{-2s}/(10s+1)``, h = 1, delta_i =
0.05, 6000 samples at a 20 ms scan, a noise seed per file) as a historian would export it: a
wide Parquet file holding the loop's three tags and ``--others`` other tags of the plant (each
6000 samples of noise), of which the loop's analysis reads two (``u``, ``y``; ``sp`` too when
named).  The cluster is started before the clock and reused (an existing cluster, as a nightly
job sees one); each row is one ``run_batch`` from ``s3://bench/in/`` to ``s3://bench/out-W/``,
then the unchanged rerun (the catalog's URL, size and ETag: no object read).  The row "local
folder" runs the same files from the local disk on one worker: the store's own cost.

The MCAP table (``--mcap N``): N robot logs of the same test as ROS 2 MCAP (CDR
``std_msgs/msg/Float64``, zstd chunks of 1 MiB) holding the loop's three topics and
``--others`` other topics, in two layouts: "as recorded" (every topic interleaved in time, as
a recorder writes them: each chunk holds every topic) and "by topic" (the other topics written
one after the other, each in chunks of its own); ``relayid batch`` on one worker from the
store: the bytes fetched per log against its size (the footer and summary, the chunks holding
the loop's topics, the records between chunks) and the time per log.

The second table: the month of ``bench_long_export.py`` (30 days at 1 s of one loop with four
relay tests) as a wide CSV and as a plant-wide long Parquet of 100 tags, each analysed whole by
``relayid.analyze_file`` in this process (``jobs=1``) from the local disk and from the store:
the per-loop cost and bytes of ``docs/scale.md``.

    python benchmarks/bench_object_store.py [--n 200] [--others 17] [--quick] [--no-month]
                                            [--mcap 40] [--mcap-only]
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "tests"))
from _common import machine, table  # noqa: E402

NAMES = {"u": "TIC101.OP", "y": "TIC101.PV", "sp": "TIC101.SP"}


def loop_test(seed: int):  # type: ignore[no-untyped-def]
    """The loop of every recording here: a relay test of ``e^-2s/(10s+1)``, 100 s at a 20 ms
    scan after 20 s of baseline, light noise (``seed`` its draw)."""
    from relayid.plant import Plant
    from relayid.simulate import Relay, simulate

    return simulate(
        Plant.fopdt(1.0, 10.0, 2.0),
        Relay(1.0, 0.05),
        duration=100,
        scan_time=0.02,
        pre_time=20,
        noise_std=0.002,
        seed=seed,
    )


def make_inputs(folder: Path, n: int, others: int) -> int:
    """``n`` wide Parquet exports in ``folder``; returns their total size [bytes]."""
    import numpy as np

    from relayid.io.writers import write_parquet

    folder.mkdir(parents=True, exist_ok=True)
    epoch = dt.datetime(2026, 3, 1, tzinfo=dt.timezone.utc)
    total = 0
    for i in range(n):
        path = folder / f"test{i:04d}.parquet"
        if not path.exists():
            sim = loop_test(i)
            series = sim.series(NAMES)
            t = series[NAMES["u"]][0]
            rng = np.random.default_rng(i)
            for k in range(others):
                series[f"FIC{200 + k}.PV"] = (t, 50 + rng.normal(size=t.size))
            write_parquet(path, series, epoch + dt.timedelta(hours=i))
        total += path.stat().st_size
    return total


TOPICS = {"u": "/tic101/op", "y": "/tic101/pv", "sp": "/tic101/sp"}


def write_mcap(path: Path, seed: int, others: int, by_topic: bool) -> None:
    """One robot log (see the module's docstring): the loop's topics interleaved in time, the
    ``others`` interleaved with them (as recorded) or written topic after topic (by topic)."""
    import struct

    import numpy as np
    from mcap.writer import Writer

    sim = loop_test(seed)
    series = sim.series(TOPICS)
    t = series[TOPICS["u"]][0]
    ns = (1_772_344_800 + 3600 * seed) * 10**9 + np.round(t * 1e9).astype(np.int64)
    rng = np.random.default_rng(seed)
    values = {topic: series[topic][1] for topic in TOPICS.values()}
    rest = {f"/plant/fic{200 + k}": 50 + rng.normal(size=t.size) for k in range(others)}
    cdr = struct.Struct("<4sd")
    with open(path, "wb") as f:
        w = Writer(f)
        w.start("ros2", "bench_object_store")
        sch = w.register_schema("std_msgs/msg/Float64", "ros2msg", b"float64 data\n")
        chans = {p: w.register_channel(p, "cdr", sch) for p in [*values, *rest]}

        def put(topics: dict, rows: range) -> None:
            for i in rows:
                tk = int(ns[i])
                for topic, v in topics.items():
                    w.add_message(chans[topic], tk, cdr.pack(b"\x00\x01\x00\x00", v[i]), tk)

        if by_topic:
            for topic, v in rest.items():
                put({topic: v}, range(t.size))
            put(values, range(t.size))
        else:
            put({**values, **rest}, range(t.size))
        w.finish()


def mcap_rows(tmp: Path, n: int, others: int, env: dict) -> list[tuple[object, ...]]:
    """relayid batch of ``n`` logs of each layout from the store, one worker."""
    from dask.distributed import Client, LocalCluster

    from relayid.batch import run_batch
    from relayid.config import parse_config

    cfg = parse_config(
        '[[loop]]\nname = "TIC101"\nmatch = "*.mcap"\n'
        + "".join(f'{role} = "{topic}"\n' for role, topic in TOPICS.items())
    )
    rows = []
    with (
        LocalCluster(
            n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None, env=env
        ) as cluster,
        Client(cluster) as client,
    ):
        client.run(lambda: __import__("relayid.analyze"))
        for by_topic in (False, True):
            name = "by-topic" if by_topic else "recorded"
            d = tmp / f"mcap-{name}"
            d.mkdir()
            for i in range(n):
                write_mcap(d / f"log{i:04d}.mcap", i, others, by_topic)
            size = sum(p.stat().st_size for p in d.iterdir())
            upload(d, f"bench-{name}")
            t0 = time.perf_counter()
            res = run_batch(
                [f"s3://bench-{name}/in/"],
                f"s3://bench-{name}/out/",
                config=cfg,
                engine="dask",
                dask_client=client,
                catalog=str(tmp / f"cat-{name}.sqlite"),
                progress="quiet",
            )
            sec = time.perf_counter() - t0
            assert res.exit_code == 0 and res.ok == n, (res.ok, res.failed, res.rows[:1])
            rows.append(
                (
                    "as recorded (interleaved)" if not by_topic else "by topic",
                    size / n / 1024,
                    sec / n,
                    res.bytes_read / n / 1024,
                    res.bytes_read / size,
                )
            )
    return rows


def print_mcap(tmp: Path, n: int, others: int, env: dict) -> None:
    rows = mcap_rows(tmp, n, others, env)
    load = os.getloadavg()
    print(
        f"relayid batch --engine dask, 1 worker, {n} ROS 2 MCAP logs of each layout ({3 + others}"
        f" topics, 6000 messages each, zstd chunks of 1 MiB) in a local S3 server (moto); "
        f"{machine()}; load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}\n"
    )
    print(
        table(
            (
                "layout",
                "KiB per log",
                "s per log",
                "KiB fetched per log",
                "fetched / object size",
            ),
            rows,
        )
    )


def upload(src: Path, bucket: str) -> None:
    import s3fs

    fs = s3fs.S3FileSystem(skip_instance_cache=True)
    fs.mkdir(bucket)
    fs.put(str(src) + "/", f"{bucket}/in/", recursive=True)


LOOPS = """[[loop]]
name = "TIC101"
match = "*.parquet"
u = "TIC101.OP"
y = "TIC101.PV"
sp = "TIC101.SP"
"""


def one_row(
    label: str, inp: str, out: str, client, cat: str, n: int, size: int
) -> tuple[object, ...]:
    from relayid.batch import run_batch
    from relayid.config import parse_config

    kw = dict(engine="dask", dask_client=client, catalog=cat, progress="quiet")
    cfg = parse_config(LOOPS)
    t0 = time.perf_counter()
    res = run_batch([inp], out, config=cfg, **kw)
    first = time.perf_counter() - t0
    assert res.exit_code == 0 and res.ok == n, (res.ok, res.failed, res.rows[:1])
    t0 = time.perf_counter()
    again = run_batch([inp], out, config=cfg, **kw)
    rerun = time.perf_counter() - t0
    assert again.skipped == n and again.processed == 0 and again.bytes_read == 0
    per = res.bytes_read / n
    return (
        label,
        first,
        n / first,
        first / n,
        per / 1024 if inp.startswith("s3://") else None,
        per / (size / n) if inp.startswith("s3://") else None,
        rerun,
    )


def month_rows(tmp: Path) -> list[tuple[object, ...]]:
    """analyze_file of the month's two files, local and from the store: time, bytes fetched."""
    import s3fs
    from bench_long_export import U, Y, write

    from relayid import _store
    from relayid.analyze import analyze_file

    d = tmp / "month"
    d.mkdir()
    paths = write(str(d))
    fs = s3fs.S3FileSystem(skip_instance_cache=True)
    rows = []
    for path in paths:
        name = os.path.basename(path)
        fs.put_file(path, f"bench/month/{name}")
        size = os.path.getsize(path)
        for where in (path, f"s3://bench/month/{name}"):
            b0 = _store.bytes_read()
            t0 = time.perf_counter()
            rep = analyze_file(where, u=U, y=Y)
            sec = time.perf_counter() - t0
            fetched = _store.bytes_read() - b0
            kps = ", ".join(f"{t['estimates']['Kp']['value']:.3f}" for t in rep.to_dict()["tests"])
            remote = where.startswith("s3://")
            rows.append(
                (
                    name,
                    size / 2**20,
                    "s3" if remote else "local disk",
                    sec,
                    fetched / 2**20 if remote else None,
                    fetched / size if remote else None,
                    kps,
                )
            )
    return rows


def _fs_mkdir(bucket: str) -> None:
    import s3fs

    s3fs.S3FileSystem(skip_instance_cache=True).mkdir(bucket)


def print_month(tmp: Path) -> None:
    month = month_rows(tmp)
    load = os.getloadavg()
    print(
        "A month at 1 s of one loop with four relay tests (bench_long_export.py's files; "
        "process gains 2, 2.2, 2.4, 2.6), analysed whole by relayid.analyze_file, jobs=1; "
        f"{machine()}; load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}\n"
    )
    print(
        table(
            (
                "file",
                "size [MiB]",
                "from",
                "analysis [s]",
                "MiB fetched",
                "fetched / size",
                "Kp of the tests",
            ),
            month,
        )
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--others", type=int, default=17, help="other tags in each export")
    ap.add_argument("--quick", action="store_true", help="20 recordings, 1 worker (development)")
    ap.add_argument("--no-month", action="store_true", help="without the month's table")
    ap.add_argument("--month-only", action="store_true", help="the month's table alone")
    ap.add_argument("--mcap", type=int, default=40, help="MCAP logs of each layout")
    ap.add_argument("--mcap-only", action="store_true", help="the MCAP table alone")
    a = ap.parse_args()
    n = 20 if a.quick else a.n
    from dask.distributed import Client, LocalCluster
    from store_server import SECRET, start_s3_server

    tmp = Path(tempfile.mkdtemp(prefix="bench_store-"))
    srv = start_s3_server(tmp, record=False)
    env = {
        "AWS_ENDPOINT_URL": srv.endpoint,
        "AWS_ACCESS_KEY_ID": "bench",
        "AWS_SECRET_ACCESS_KEY": SECRET,
        "AWS_DEFAULT_REGION": "us-east-1",
    }
    os.environ.update(env)
    try:
        if a.month_only:
            _fs_mkdir("bench")
            return print_month(tmp)
        if a.mcap_only:
            return print_mcap(tmp, 5 if a.quick else a.mcap, a.others, env)
        t0 = time.perf_counter()
        size = make_inputs(tmp / "in", n, a.others)
        upload(tmp / "in", "bench")
        print(
            f"{n} recordings ({size / n / 1024:.0f} KiB each) written and uploaded in "
            f"{time.perf_counter() - t0:.1f} s",
            file=sys.stderr,
        )
        rows = []
        for workers in (1,) if a.quick else (1, 2):
            with (
                LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    env=env,
                ) as cluster,
                Client(cluster) as client,
            ):
                client.run(lambda: __import__("relayid.analyze"))  # imports before the clock
                rows.append(
                    one_row(
                        f"s3, {workers} worker{'s' if workers > 1 else ''}",
                        "s3://bench/in/",
                        f"s3://bench/out-{workers}/",
                        client,
                        str(tmp / f"cat-{workers}.sqlite"),
                        n,
                        size,
                    )
                )
                if workers == 1:
                    rows.append(
                        one_row(
                            "local folder, 1 worker",
                            str(tmp / "in"),
                            str(tmp / "out-local"),
                            client,
                            str(tmp / "cat-local.sqlite"),
                            n,
                            size,
                        )
                    )
        load = os.getloadavg()
        print(
            f"relayid batch --engine dask, {n} wide Parquet exports of {3 + a.others} tags "
            f"({size / n / 1024:.0f} KiB each) in a local S3 server (moto); {machine()}; "
            f"load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}\n"
        )
        print(
            table(
                (
                    "inputs, workers",
                    "run [s]",
                    "recordings/s",
                    "s per recording",
                    "KiB fetched per recording",
                    "fetched / object size",
                    "unchanged rerun [s]",
                ),
                rows,
            )
        )
        if not (a.quick or a.no_month):
            print()
            print_month(tmp)
        print()
        print_mcap(tmp, 5 if a.quick else a.mcap, a.others, env)
    finally:
        srv.stop()
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
