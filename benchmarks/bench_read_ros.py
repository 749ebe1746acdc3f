"""Speed of the MCAP / ROS bag readers against decoding message by message.

Baselines (same files, same run): MCAP -- ``mcap_ros2``'s ``iter_decoded_messages``; ROS 1 and
ROS 2 bags -- ``rosbags``' reader with ``deserialize_ros1`` / ``deserialize_cdr`` per message.
Both read ``/loop/u`` (std_msgs/msg/Float64) and ``/plant/state.y`` (a custom type with a header
and a string, so several layouts).  Target (issue 3): relayid at least 5x faster.  relayid's
time is a whole ``relayid.io.read`` (catalog, messages, decoding, file hash); the two are timed
alternately, best of the repeats.

    python benchmarks/bench_read_ros.py [--quick]
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import tempfile
import time
from collections.abc import Callable

import numpy as np

from relayid import testing as rx
from relayid.io import read

EPOCH = dt.datetime(2026, 1, 1, tzinfo=dt.timezone.utc)


def _best_pair(
    ours: Callable[[], object], base: Callable[[], object], repeat: int
) -> tuple[float, float]:
    """Best times of ``ours`` and ``base``, run alternately (so that a busy machine slows both
    alike)."""
    best = [float("inf"), float("inf")]
    for _ in range(repeat):
        for i, fn in enumerate((ours, base)):
            t0 = time.perf_counter()
            fn()
            best[i] = min(best[i], time.perf_counter() - t0)
    return best[0], best[1]


def _mcap_baseline(path: str) -> tuple[int, int]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    nu = ny = 0
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _s, ch, _m, msg in reader.iter_decoded_messages(topics=["/loop/u", "/plant/state"]):
            if ch.topic == "/loop/u":
                _ = float(msg.data)
                nu += 1
            else:
                _ = float(msg.y)
                ny += 1
    return nu, ny


def _rosbags_baseline(path: str, ros1: bool) -> tuple[int, int]:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    if ros1:
        from rosbags.rosbag1 import Reader
    else:
        from rosbags.rosbag2 import Reader  # type: ignore[assignment]
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.LATEST)
    nu = ny = 0
    with Reader(path) as r:
        for c in r.connections:
            if c.msgtype.startswith("relayid_msgs"):
                ts.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        conns = [c for c in r.connections if c.topic in ("/loop/u", "/plant/state")]
        deser = ts.deserialize_ros1 if ros1 else ts.deserialize_cdr
        for c, _t, raw in r.messages(connections=conns):
            msg = deser(raw, c.msgtype)
            if c.topic == "/loop/u":
                _ = float(msg.data)
                nu += 1
            else:
                _ = float(msg.y)
                ny += 1
    return nu, ny


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small files, one repeat")
    args = ap.parse_args(argv)
    n = 20_000 if args.quick else 200_000
    repeat = 1 if args.quick else 3
    print(f"date: {dt.datetime.now(dt.timezone.utc).isoformat(timespec='seconds')}")
    print(
        f"machine: {platform.platform()}, {platform.processor() or platform.machine()},"
        f" {os.cpu_count()} CPUs, Python {platform.python_version()}, numpy {np.__version__}"
    )
    t = np.arange(n) * 0.001
    series = {
        "/loop/u": (t, np.sign(np.sin(t * 7.0))),
        "/plant/state.y": (t, np.sin(t)),
        "/plant/state.sp": (t, np.zeros(n)),
    }
    print(f"messages: {2 * n} ({n} per topic), best of {repeat}")
    with tempfile.TemporaryDirectory() as tmp:
        cases = {
            "MCAP ROS 2 (zstd)": (
                rx.write_mcap_ros2(os.path.join(tmp, "a.mcap"), series, EPOCH),
                _mcap_baseline,
                "mcap_ros2 iter_decoded_messages",
            ),
            "ROS 1 bag (lz4)": (
                rx.write_rosbag1(os.path.join(tmp, "b.bag"), series, EPOCH, compression="lz4"),
                lambda p: _rosbags_baseline(p, True),
                "rosbags Reader + deserialize_ros1",
            ),
            "ROS 2 bag (sqlite3)": (
                rx.write_rosbag2(os.path.join(tmp, "c"), series, EPOCH),
                lambda p: _rosbags_baseline(p, False),
                "rosbags Reader + deserialize_cdr",
            ),
            "ROS 2 bag (mcap)": (
                rx.write_rosbag2(os.path.join(tmp, "d"), series, EPOCH, storage="mcap"),
                lambda p: _rosbags_baseline(p, False),
                "rosbags Reader + deserialize_cdr",
            ),
        }
        worst = float("inf")
        for label, (path, baseline, what) in cases.items():
            rec = read(path, u="/loop/u", y="/plant/state.y")
            assert len(rec.u) == n and len(rec.y) == n, label
            assert baseline(path) == (n, n), label
            ours, base = _best_pair(
                lambda p=path: read(p, u="/loop/u", y="/plant/state.y"),
                lambda p=path, b=baseline: b(p),
                repeat,
            )
            ratio = base / ours
            worst = min(worst, ratio)
            print(
                f"{label:22s} relayid {ours * 1e3:8.1f} ms   {what}: {base * 1e3:8.1f} ms"
                f"   ratio {ratio:5.1f}x"
            )
        print(f"slowest ratio: {worst:.1f}x (target >= 5x): {'ok' if worst >= 5 else 'MISSED'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
