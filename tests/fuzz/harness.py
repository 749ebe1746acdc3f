"""Seeded mutation fuzzing of relayid's readers (issue 13).

For each format a small valid recording is written with the project's writers (``mcap``,
``rosbags``, pyarrow), then mutated: truncated, bytes flipped, inserted, deleted, a range
duplicated or zeroed, a length field overwritten with a huge number, a ROS 2 ``metadata.yaml``
broken.  Each mutant is read with :func:`relayid.io.read` and must give

* a clean error: a :class:`relayid.errors.RelayIdError` whose message is one line naming the
  file, or
* a recording whose signals are sane (finite, sorted times; finite values; no more samples
  than the file could hold) and, for the containers that count their messages (MCAP with a
  summary, ROS bags), a warning whenever it holds fewer or more samples than the original;

within ``--timeout`` seconds a mutant (no hang) and, run as a script, within the address-space
limit ``--memory-mib`` (no blow-up; a ``MemoryError`` is a failure).  A failure prints the
format, seed and mutation, so that it can be replayed with ``--format F --seed S --n 1``.

    python tests/fuzz/harness.py [--format F ...] [--n N] [--seed S] [--memory-mib M]

The suite (``tests/fuzz/test_fuzz.py``) runs it for every format with ``RELAYID_FUZZ_N``
mutants each (default 40), in a child process under a 2 GiB address-space limit.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import random
import shutil
import signal
import sys
import tempfile
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

EPOCH = dt.datetime(2026, 3, 5, 8, tzinfo=dt.timezone.utc)

#: formats and how to write their clean file into a folder (returns the path to read)
FORMATS = (
    "csv-wide",
    "csv-long",
    "parquet",
    "mcap-ros2",
    "mcap-json",
    "mcap-protobuf",
    "rosbag1",
    "rosbag2-sqlite3",
    "rosbag2-mcap",
)
#: formats whose files say how many messages they hold
COUNTED = {"mcap-ros2", "mcap-json", "mcap-protobuf", "rosbag1", "rosbag2-sqlite3", "rosbag2-mcap"}


def _series() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    from relayid.plant import Plant
    from relayid.simulate import Relay, simulate

    sim = simulate(
        Plant.fopdt(1.0, 10.0, 2.0), Relay(h=1.0, delta_i=0.05), duration=60, scan_time=0.1
    )
    return sim.series()


def write_clean(fmt: str, d: str) -> str:
    """The clean file of ``fmt`` in folder ``d``."""
    from relayid import testing
    from relayid.io import writers

    s = _series()
    if fmt == "csv-wide":
        p = os.path.join(d, "w.csv")
        writers.write_csv(p, s, EPOCH, time_style="iso")
        return p
    if fmt == "csv-long":
        p = os.path.join(d, "l.csv")
        writers.write_csv(p, s, EPOCH, layout="long", time_style="iso")
        return p
    if fmt == "parquet":
        p = os.path.join(d, "w.parquet")
        writers.write_parquet(p, s, EPOCH)
        return p
    if fmt == "mcap-ros2":
        return testing.write_mcap_ros2(os.path.join(d, "r.mcap"), s, EPOCH, chunk_size=1 << 13)
    if fmt == "mcap-json":
        return testing.write_mcap_json(os.path.join(d, "j.mcap"), s, EPOCH)
    if fmt == "mcap-protobuf":
        return testing.write_mcap_protobuf(os.path.join(d, "p.mcap"), s, EPOCH)
    if fmt == "rosbag1":
        return testing.write_rosbag1(os.path.join(d, "b.bag"), s, EPOCH, chunk_threshold=1 << 13)
    if fmt == "rosbag2-sqlite3":
        return testing.write_rosbag2(os.path.join(d, "bag2"), s, EPOCH)
    if fmt == "rosbag2-mcap":
        return testing.write_rosbag2(os.path.join(d, "bag2m"), s, EPOCH, storage="mcap")
    raise ValueError(fmt)


def _target(path: str) -> str:
    """The file a mutation changes: the storage file of a ROS 2 bag folder, else ``path``."""
    if os.path.isdir(path):
        data = [n for n in sorted(os.listdir(path)) if n.endswith((".db3", ".mcap"))]
        return os.path.join(path, data[0])
    return path


MUTATIONS = ("truncate", "flip", "insert", "delete", "duplicate", "zero", "huge-length", "metadata")


def mutate(buf: bytes, rng: random.Random, op: str) -> bytes:
    """``buf`` changed by one mutation ``op`` (positions and sizes from ``rng``)."""
    n = len(buf)
    b = bytearray(buf)
    pos = rng.randrange(n)
    size = min(rng.choice((1, 4, 16, 256, 4096)), n - pos)
    if op == "truncate":
        return bytes(b[: rng.randrange(n)])
    if op == "flip":
        for _ in range(rng.choice((1, 1, 3, 10))):
            i = rng.randrange(n)
            b[i] ^= 1 << rng.randrange(8)
        return bytes(b)
    if op == "insert":
        return bytes(b[:pos] + bytes(rng.randrange(256) for _ in range(size)) + b[pos:])
    if op == "delete":
        return bytes(b[:pos] + b[pos + size :])
    if op == "duplicate":
        return bytes(b[: pos + size] + b[pos : pos + size] + b[pos + size :])
    if op == "zero":
        b[pos : pos + size] = bytes(size)
        return bytes(b)
    if op == "huge-length":
        b[pos : pos + 8] = rng.choice((b"\xff" * 8, b"\xff\xff\xff\x7f\x00\x00\x00\x00"))[: n - pos]
        return bytes(b)
    raise ValueError(op)


_METADATA_BREAKS: tuple[Callable[[str], str], ...] = (
    lambda m: m.replace("topic_metadata:", "topic_metadata: broken\n    x:", 1),
    lambda m: m.replace("message_count: ", "message_count: -", 1),
    lambda m: m.replace("name: u", "name: [u, 2]", 1),
    lambda m: m[: len(m) // 2],
    lambda m: m.replace("relative_file_paths:", "relative_file_paths: 7\n  old_paths:", 1),
    lambda m: "rosbag2_bagfile_information: [1, 2]\n",
    lambda m: m.replace("- message_count: ", "- just a string\n  - message_count: ", 1),
)


class _Hang(Exception):
    pass


def run_one(clean: str, fmt: str, seed: int, op: str, work: str, timeout: float, base: Any):
    """Read one mutant; returns None when relayid behaved, else a description of the failure."""
    from relayid import io as rio
    from relayid.errors import RelayIdError

    rng = random.Random(f"{fmt}-{seed}-{op}")
    d = os.path.join(work, f"m{seed}")
    shutil.rmtree(d, ignore_errors=True)
    if os.path.isdir(clean):
        shutil.copytree(clean, d)
        path = d
        if op == "metadata":
            meta = os.path.join(d, "metadata.yaml")
            text = Path(meta).read_text()
            Path(meta).write_text(rng.choice(_METADATA_BREAKS)(text))
        else:
            tgt = _target(d)
            Path(tgt).write_bytes(mutate(Path(tgt).read_bytes(), rng, op))
    else:
        os.makedirs(d)
        path = os.path.join(d, os.path.basename(clean))
        if op == "metadata":
            op = "flip"
        Path(path).write_bytes(mutate(Path(clean).read_bytes(), rng, op))
    what = f"{fmt} seed {seed} {op}"

    def alarm(_s: int, _f: Any) -> None:
        raise _Hang()

    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout)
    try:
        rec = rio.read(path)
    except RelayIdError as err:
        msg = str(err)
        if "\n" in msg or (path not in msg and os.path.basename(clean) not in msg and d not in msg):
            return f"{what}: error message not one line naming the file: {msg!r}"
        return None
    except _Hang:
        return f"{what}: no answer after {timeout:g} s (a hang)"
    except MemoryError:
        return f"{what}: MemoryError (memory not bounded)"
    except Exception:  # noqa: BLE001 - exactly what the harness looks for
        tb = traceback.format_exc().strip().splitlines()
        return f"{what}: traceback: {tb[-1]} (at {tb[-3].strip() if len(tb) > 2 else '?'})"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        shutil.rmtree(d, ignore_errors=True)
    for role, s in rec.signals.items():
        t, v = np.asarray(s.t), np.asarray(s.values)
        if t.size == 0:
            return f"{what}: signal {role} with no samples and no error"
        if not (np.all(np.isfinite(t)) and np.all(np.diff(t) >= 0)):
            return f"{what}: signal {role} with times not finite or not sorted"
        if not np.all(np.isfinite(v)):
            return f"{what}: signal {role} with values that are not finite"
        n0 = base.get(role)
        if n0 is not None and t.size > 2 * n0 + 16:
            return f"{what}: signal {role} holds {t.size} samples, the file {n0}"
        if fmt in COUNTED and n0 is not None and t.size != n0 and not rec.warnings:
            return f"{what}: signal {role} holds {t.size} of {n0} samples without a warning"
    return None


def fuzz(fmt: str, n: int, seed0: int = 0, timeout: float = 20.0) -> list[str]:
    """``n`` mutants of ``fmt``; the failures."""
    from relayid import io as rio

    work = tempfile.mkdtemp(prefix=f"relayid-fuzz-{fmt}-")
    try:
        cdir = os.path.join(work, "clean")
        os.makedirs(cdir)
        clean = write_clean(fmt, cdir)
        base = {r: len(s) for r, s in rio.read(clean).signals.items()}
        ops = [op for op in MUTATIONS if op != "metadata" or os.path.isdir(clean)]
        fails = []
        for k in range(n):
            seed = seed0 + k
            f = run_one(clean, fmt, seed, ops[seed % len(ops)], work, timeout, base)
            if f:
                fails.append(f)
        return fails
    finally:
        shutil.rmtree(work, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--format", action="append", choices=FORMATS)
    ap.add_argument("--n", type=int, default=int(os.environ.get("RELAYID_FUZZ_N", "40")))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=20.0)
    ap.add_argument("--memory-mib", type=int, default=0, help="address-space limit (0: none)")
    args = ap.parse_args(argv)
    if args.memory_mib:
        import resource

        lim = args.memory_mib << 20
        resource.setrlimit(resource.RLIMIT_AS, (lim, lim))
    out = {}
    for fmt in args.format or FORMATS:
        out[fmt] = fuzz(fmt, args.n, args.seed, args.timeout)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "src"))
    raise SystemExit(main())
