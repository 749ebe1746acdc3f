"""Hostile inputs, second round (issue 32): outputs that would land on or inside an input,
reads from outside a bag folder, FIFOs and devices, and bombs (YAML aliases, decompression,
huge definitions, backtracking globs).  Each test builds a small hostile file in ``tmp_path``
and runs the command a user would, in a child process: one line naming the file and the
problem, exit 1 or 2, no traceback, no Python warning, nothing written; for the bombs under a
memory limit (``RLIMIT_AS``) that the unbounded code exceeded."""

from __future__ import annotations

import datetime as dt
import os
import subprocess
import sys

import pytest

from relayid.io.writers import write_csv
from relayid.plant import Plant
from relayid.simulate import Relay, simulate

PLANT = Plant.fopdt(1.0, 10.0, 2.0)
EPOCH = dt.datetime(2026, 3, 5, 8, tzinfo=dt.timezone.utc)

#: the address space of a child that reads a bomb: the clean reads of these small files need
#: ~1.2 GB of it (numpy, pyarrow and their thread pools mapped), a bomb needs gigabytes more
AS_LIMIT = 2 << 30


@pytest.fixture(scope="module")
def sim():  # type: ignore[no-untyped-def]
    return simulate(PLANT, Relay(h=1.0, delta_i=0.05), duration=150, scan_time=0.05, pre_time=20)


def _cli(  # type: ignore[no-untyped-def]
    *args, limit_as: int | None = None, fsize: int | None = None, tmpdir=None, timeout=120.0
):
    """``relayid ARGS`` in a child (warnings shown: ``-W default``), optionally under an
    address-space and a file-size limit; (rc, stdout, stderr)."""

    def limit() -> None:
        import resource
        import signal

        if limit_as:
            resource.setrlimit(resource.RLIMIT_AS, (limit_as, limit_as))
        if fsize:  # a write past it fails with EFBIG
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    env = {
        **os.environ,
        "OPENBLAS_NUM_THREADS": "1",
        "OMP_NUM_THREADS": "1",
        "PYTHONWARNINGS": "default",
    }
    if tmpdir is not None:
        env["TMPDIR"] = str(tmpdir)
    proc = subprocess.run(
        [sys.executable, "-m", "relayid", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        preexec_fn=limit if (limit_as or fsize) else None,
    )
    return proc.returncode, proc.stdout, proc.stderr


def _one_clean_line(rc: int, err: str, *needles: str) -> str:
    """The error is one line (after the summary lines relayid may print), exit 1 or 2, with no
    traceback and no Python warning; returns it."""
    assert rc in (1, 2), err
    assert "Traceback" not in err and "Warning:" not in err, err
    lines = [ln for ln in err.strip().splitlines() if ln.startswith("relayid: error:")]
    assert len(lines) == 1, err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def _csv(tmp_path, sim, name="in.csv"):  # type: ignore[no-untyped-def]
    path = tmp_path / name
    write_csv(path, sim.series(), EPOCH, time_style="iso")
    return path


def _bag(tmp_path, sim, name="bag"):  # type: ignore[no-untyped-def]
    import pathlib

    from relayid.testing import write_rosbag2

    return pathlib.Path(write_rosbag2(tmp_path / name, sim.series(), EPOCH))


# -- outputs over or inside an input -----------------------------------------------------------


@pytest.mark.parametrize("flag", ["-o", "--html"])
def test_an_output_that_is_the_input_is_refused(tmp_path, sim, flag):
    src = _csv(tmp_path, sim)
    before = src.read_bytes()
    rc, _o, err = _cli("analyze", src, flag, src)
    _one_clean_line(rc, err, "in.csv", "input")
    assert src.read_bytes() == before
    # by another name: a hard link, a path through a symlinked folder
    os.link(src, tmp_path / "hard.csv")
    (tmp_path / "via").symlink_to(tmp_path)
    for other in (tmp_path / "hard.csv", tmp_path / "via" / "in.csv"):
        rc, _o, err = _cli("analyze", src, flag, other)
        _one_clean_line(rc, err, "input")
        assert src.read_bytes() == before


@pytest.mark.parametrize("target", ["metadata.yaml", "report.json", "sub/report.html"])
def test_an_output_inside_the_input_bag_folder_is_refused(tmp_path, sim, target):
    bag = _bag(tmp_path, sim)
    listing = sorted(os.listdir(bag))
    meta = (bag / "metadata.yaml").read_bytes()
    flag = "--html" if target.endswith(".html") else "-o"
    for given in (bag, bag / "metadata.yaml"):
        rc, _o, err = _cli("analyze", given, flag, bag / target)
        _one_clean_line(rc, err, target.split("/")[-1], "inside the input bag folder")
        assert sorted(os.listdir(bag)) == listing
        assert (bag / "metadata.yaml").read_bytes() == meta


@pytest.mark.parametrize("where", ["same", "inside"])
def test_a_batch_writing_into_its_input_folder_does_not_read_its_outputs(tmp_path, sim, where):
    """The second run read its own summary.csv as a recording (and failed on it, every run).
    (``--out`` inside the input folder was already left out of the search.)"""
    src = tmp_path / "in"
    src.mkdir()
    _csv(src, sim, "a.csv")
    dest = src if where == "same" else src / "out"
    for _ in range(2):
        rc, out, err = _cli("batch", src, "--out", dest, "--jobs", "1")
        assert rc == 0, err
        assert "Traceback" not in err
    assert "0 ok, 0 failed, 1 skipped" in out + err, out + err
    import csv

    with open(dest / "summary.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["input"].rsplit("/", 1)[-1] for r in rows] == ["a.csv"]


@pytest.mark.parametrize(
    "name", ["catalog.sqlite", ".relayid-batch.lock", "figures", "summary.csv", "index.html"]
)
def test_a_batch_does_not_write_through_a_symlink_in_out(tmp_path, sim, name):
    src = tmp_path / "in"
    src.mkdir()
    _csv(src, sim, "a.csv")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = tmp_path / "out"
    out.mkdir()
    victim = elsewhere / "victim"
    if name == "figures":
        (out / name).symlink_to(elsewhere)
    else:
        victim.write_bytes(b"precious")
        (out / name).symlink_to(victim)
    rc, _o, err = _cli("batch", src, "--out", out, "--jobs", "1", "--plots")
    _one_clean_line(rc, err, name, "symlink")
    if name == "figures":
        assert list(elsewhere.iterdir()) == []
    else:
        assert victim.read_bytes() == b"precious"
    assert not (out / "reports").exists() or list((out / "reports").iterdir()) == []


# -- a bag's metadata.yaml naming files outside it, or twice -------------------------------------


def _relist(bag, names) -> None:  # type: ignore[no-untyped-def]
    meta = bag / "metadata.yaml"
    text = meta.read_text()
    i = text.index("relative_file_paths:")
    j = text.index("\n", text.index("- ", i))
    lines = "".join(f"\n  - {n}" for n in names)
    meta.write_text(text[: i + len("relative_file_paths:")] + lines + text[j:])


@pytest.mark.parametrize("name", ["../outside.db3", "ABSOLUTE", "sub/../../outside.db3"])
def test_a_storage_file_outside_the_bag_folder_is_refused(tmp_path, sim, name):
    bag = _bag(tmp_path, sim)
    (db3,) = [n for n in os.listdir(bag) if n.endswith(".db3")]
    outside = tmp_path / "outside.db3"
    os.replace(bag / db3, outside)
    _relist(bag, [str(outside) if name == "ABSOLUTE" else name])
    rc, _o, err = _cli("analyze", bag, "-o", tmp_path / "r.json")
    _one_clean_line(rc, err, "metadata.yaml", "outside the bag folder")
    assert not (tmp_path / "r.json").exists()


def test_a_storage_file_listed_twice_is_read_once_with_a_warning(tmp_path, sim):
    from relayid.analyze import analyze_file

    bag = _bag(tmp_path, sim)
    clean = analyze_file(bag).to_dict()
    (db3,) = [n for n in os.listdir(bag) if n.endswith(".db3")]
    _relist(bag, [db3, "./" + db3])
    d = analyze_file(bag).to_dict()
    assert "duplicate-file" in {w["code"] for w in d["warnings"]}
    assert d["source"]["samples"] == clean["source"]["samples"]
    kp, kp0 = (r["tests"][0]["estimates"]["Kp"]["value"] for r in (d, clean))
    assert kp == kp0


# -- FIFOs and devices ---------------------------------------------------------------------------


@pytest.mark.parametrize("where", ["unlisted", "listed", "metadata", "dev-zero"])
@pytest.mark.parametrize("command", ["analyze", "signals"])
def test_a_fifo_or_device_in_a_bag_folder_is_refused_unopened(tmp_path, sim, where, command):
    """A FIFO no one writes to: an ``open`` blocks for ever, so a pass means it was not
    opened (the child's timeout would fail the test)."""
    bag = _bag(tmp_path, sim)
    (db3,) = [n for n in os.listdir(bag) if n.endswith(".db3")]
    if where == "unlisted":
        os.mkfifo(bag / "notes.txt")
        bad = "notes.txt"
    elif where == "listed":
        os.unlink(bag / db3)
        os.mkfifo(bag / db3)
        bad = db3
    elif where == "metadata":
        os.unlink(bag / "metadata.yaml")
        os.mkfifo(bag / "metadata.yaml")
        bad = "metadata.yaml"
    else:
        os.unlink(bag / "metadata.yaml")
        (bag / "metadata.yaml").symlink_to("/dev/zero")
        bad = "metadata.yaml"
    args = [command, bag] + (["-o", tmp_path / "r.json"] if command == "analyze" else [])
    rc, _o, err = _cli(*args, timeout=60)
    line = _one_clean_line(rc, err, bad)
    assert "FIFO" in line or "device" in line
    assert not (tmp_path / "r.json").exists()


# -- bombs: YAML aliases, decompression, huge definitions -----------------------------------------

_ZEROS = bytes(1 << 20)


def _compress_zeros(kind: str, mib: int) -> bytes:
    """``mib`` MiB of zeros compressed by streaming (never held inflated here)."""
    if kind == "zstd":
        import zstandard

        c = zstandard.ZstdCompressor(level=1).compressobj()
        return b"".join([c.compress(_ZEROS) for _ in range(mib)] + [c.flush()])
    if kind == "lz4":
        import lz4.frame

        c = lz4.frame.LZ4FrameCompressor()
        return c.begin() + b"".join([c.compress(_ZEROS) for _ in range(mib)] + [c.flush()])
    import bz2  # concatenated streams of 64 MiB each (one stream of GBs takes a minute)

    one = bz2.compress(bytes(64 << 20))
    return one * (mib // 64)


def test_a_yaml_alias_bomb_in_metadata_is_refused(tmp_path, sim):
    """1.5 KB of nested aliases, nine levels of nine: 387 million entries expanded."""
    bag = _bag(tmp_path, sim)
    meta = bag / "metadata.yaml"
    bomb = 'a0: &a0 ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    for k in range(1, 10):
        bomb += f"a{k}: &a{k} [" + ",".join([f"*a{k - 1}"] * 9) + "]\n"
    meta.write_text(bomb + meta.read_text())
    assert meta.stat().st_size < 1500 + len(meta.read_text()) - len(bomb)
    rc, _o, err = _cli("analyze", bag, "-o", tmp_path / "r.json", limit_as=AS_LIMIT, timeout=60)
    _one_clean_line(rc, err, "metadata.yaml", "alias")
    assert not (tmp_path / "r.json").exists()


def test_a_zstd_storage_bomb_is_refused_without_its_inflated_size_anywhere(tmp_path, sim):
    """A 2 GiB-inflating ``.db3.zstd`` of 64 KB: it was read into memory whole and written to a
    temporary file (the error named that file).  Now refused once past its limit (1000x, at
    least 64 MiB): under a 1 GiB address space and a 256 MiB file size limit, the temporary
    folder empty after, and the line names the input."""
    bag = _bag(tmp_path, sim)
    (db3,) = [n for n in os.listdir(bag) if n.endswith(".db3")]
    import zstandard

    head = zstandard.ZstdCompressor().compress(b"SQLite format 3\x00")  # a first frame
    (bag / (db3 + ".zstd")).write_bytes(head + _compress_zeros("zstd", 2048))
    os.unlink(bag / db3)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    rc, _o, err = _cli(
        "analyze", bag, "-o", tmp_path / "r.json", limit_as=1 << 30, fsize=256 << 20, tmpdir=tmp
    )
    line = _one_clean_line(rc, err, db3 + ".zstd", "decompression bomb")
    assert str(tmp) not in line
    assert list(tmp.iterdir()) == []
    assert not (tmp_path / "r.json").exists()


def test_zstd_message_bombs_share_one_budget(tmp_path, sim):
    """A bag compressed per message whose 30 messages of ``y`` each inflate to 64 MiB (2 KB
    each): every message was allowed the 64 MiB floor (1.9 GiB in all).  Now the messages share
    one limit, that of their total compressed size: refused, naming the bag."""
    import sqlite3

    from relayid.testing import write_rosbag2

    bag = tmp_path / "bag"
    write_rosbag2(bag, sim.series(), EPOCH, compression="message")
    (db3,) = [n for n in os.listdir(bag) if n.endswith(".db3")]
    one = _compress_zeros("zstd", 64)
    con = sqlite3.connect(bag / db3)
    with con:
        (tid,) = con.execute("SELECT id FROM topics WHERE name = 'y'").fetchone()
        ids = [r[0] for r in con.execute("SELECT id FROM messages WHERE topic_id = ?", (tid,))]
        con.executemany("UPDATE messages SET data = ? WHERE id = ?", [(one, i) for i in ids[:30]])
    con.close()
    rc, _o, err = _cli("analyze", bag, "-o", tmp_path / "r.json", limit_as=1 << 30)
    _one_clean_line(rc, err, "bag", "zstd-compressed message", "decompression bomb")
    assert not (tmp_path / "r.json").exists()


def test_a_decompression_bomb_in_an_mcap_chunk_is_left_out_bounded(tmp_path, sim):
    """An lz4 chunk that says 1,000 bytes and inflates to 2 GiB: the library inflated all of it
    (MemoryError under the limit).  Now it is inflated only to the size it states: the chunk
    is left out with a ``corrupt-chunk`` warning, the unchunked messages before it read."""
    from relayid import testing as rx

    path = tmp_path / "bomb.mcap"
    _mcap_with_chunk(path, sim, rx, "lz4", _compress_zeros("lz4", 2048), declared=1000)
    got = _read_in_child(path, limit_as=1 << 30)
    assert got["n"] == {"u": sim.t.size, "y": sim.t.size, "sp": sim.t.size}
    assert "corrupt-chunk" in got["codes"]
    assert any("bomb.mcap" in m and "1000 bytes" in m for m in got["messages"]), got


def test_a_chunk_stating_a_huge_size_is_refused_before_inflating(tmp_path, sim):
    from relayid import testing as rx

    path = tmp_path / "huge.mcap"
    _mcap_with_chunk(path, sim, rx, "zstd", _compress_zeros("zstd", 16), declared=900 << 20)
    got = _read_in_child(path, limit_as=1 << 30)
    assert got["n"] == {"u": sim.t.size, "y": sim.t.size, "sp": sim.t.size}
    assert any("corrupt-chunk" == c for c in got["codes"])
    assert any("decompression bomb" in m for m in got["messages"]), got


def test_a_bz2_bomb_in_a_ros1_chunk_is_left_out_bounded(tmp_path, sim):
    """A ROS 1 chunk whose bz2 data inflate to 2 GiB (2.5-6 GB RSS before): only the size its
    header states is inflated, the chunk left out with a warning, the other chunks read."""
    import struct

    from relayid import testing as rx

    clean = tmp_path / "clean.bag"
    rx.write_rosbag1(clean, sim.series(), EPOCH, compression="bz2", chunk_threshold=1 << 14)
    buf = clean.read_bytes()
    pos = len(b"#ROSBAG V2.0\n")
    chunks = 0
    while True:  # the top-level records: the third chunk (op 0x05; the first holds connections)
        (hlen,) = struct.unpack_from("<I", buf, pos)
        hdr = buf[pos + 4 : pos + 4 + hlen]
        (dlen,) = struct.unpack_from("<I", buf, pos + 4 + hlen)
        if b"op=\x05" in hdr:
            chunks += 1
            if chunks == 3:
                break
        pos += 8 + hlen + dlen
    ds = pos + 8 + hlen
    bomb = _compress_zeros("bz2", 2048)
    bad = tmp_path / "bomb.bag"
    bad.write_bytes(buf[: ds - 4] + struct.pack("<I", len(bomb)) + bomb + buf[ds + dlen :])
    got = _read_in_child(bad, limit_as=1 << 30)
    assert "corrupt-chunk" in got["codes"], got
    # (a MemoryError was caught as "could not be decompressed": the bound is what is said now)
    assert any("bomb.bag" in m and "bytes it states" in m for m in got["messages"]), got
    assert 0 < got["n"]["y"] < sim.t.size


# -- ROS 1 bags: every size the index and the chunks state, bounded ------------------------------

_HUGE = 0xFFFFFFFF


def _ros1_records(buf: bytes) -> list[tuple[int, int, dict[bytes, int], int]]:
    """The top-level records of a ROS 1 bag: (position, header length, field name -> offset of
    its value in ``buf``, data length)."""
    import struct

    out, pos = [], len(b"#ROSBAG V2.0\n")
    while pos < len(buf):
        (hlen,) = struct.unpack_from("<I", buf, pos)
        fields, f = {}, pos + 4
        while f < pos + 4 + hlen:
            (n,) = struct.unpack_from("<I", buf, f)
            name = buf[f + 4 : f + 4 + n].partition(b"=")[0]
            fields[name] = f + 4 + len(name) + 1
            f += 4 + n
        (dlen,) = struct.unpack_from("<I", buf, pos + 4 + hlen)
        out.append((pos, hlen, fields, dlen))
        pos += 8 + hlen + dlen
    return out


def _op(buf: bytes, fields: dict[bytes, int]) -> int:
    return buf[fields[b"op"]]


def _ros1_bag(tmp_path, sim, compression="lz4"):  # type: ignore[no-untyped-def]
    """A clean bag of several chunks, its bytes and top-level records."""
    from relayid import testing as rx

    clean = tmp_path / "clean.bag"
    rx.write_rosbag1(clean, sim.series(), EPOCH, compression=compression, chunk_threshold=1 << 14)
    buf = clean.read_bytes()
    return buf, _ros1_records(buf)


def _put_u32(buf: bytes, at: int, value: int) -> bytes:
    import struct

    return buf[:at] + struct.pack("<I", value) + buf[at + 4 :]


@pytest.mark.parametrize("what", ["connections", "messages", "total"])
def test_a_ros1_chunk_info_stating_impossible_counts_is_one_line(tmp_path, sim, what):
    """A chunk info record whose ``count`` of connections does not fill its data, or whose
    message count (one, or their sum over the bag) exceeds the Index Data entries the file has
    room for (12 bytes a message): the index is refused in one line, by ``signals`` (which
    takes the counts from the index) and ``analyze``.  Before, the library read 4 billion pairs
    till the end of the file, and ``signals`` listed 4294967295 messages."""
    buf, recs = _ros1_bag(tmp_path, sim)
    infos = [(pos, hlen, f) for pos, hlen, f, _d in recs if _op(buf, f) == 6]
    pos, hlen, f = infos[0]
    if what == "connections":
        bad, needle = _put_u32(buf, f[b"count"], _HUGE), "states 4294967295 connections"
    elif what == "messages":  # the first pair's message count
        bad, needle = _put_u32(buf, pos + 8 + hlen + 4, _HUGE), "connection "
    else:  # every chunk info's first count a third of what the file can hold: the sum is over
        third = len(buf) // 12 // 3 + 1
        bad = buf
        for p, h, _f in infos:
            bad = _put_u32(bad, p + 8 + h + 4, third)
        needle = "more than a bag of"
    path = tmp_path / "counts.bag"
    path.write_bytes(bad)
    for cmd in (["signals", path], ["analyze", path, "-o", tmp_path / "r.json"]):
        rc, _o, err = _cli(*cmd, limit_as=AS_LIMIT)
        line = _one_clean_line(rc, err, "counts.bag", "damaged ROS bag index", needle)
        assert len(line) < 400, line
    assert not (tmp_path / "r.json").exists()


def _peak_traced(path) -> dict:  # type: ignore[no-untyped-def]
    """``relayid.io.read(path)`` in a child with ``tracemalloc`` on (what Python allocated,
    whether or not the pages were touched): the peak, the counts and the warnings."""
    import json

    code = (
        "import sys, json, tracemalloc\n"
        "from relayid import io\n"
        "tracemalloc.start()\n"
        "rec = io.read(sys.argv[1])\n"
        "peak = tracemalloc.get_traced_memory()[1]\n"
        "print(json.dumps({'peak': peak, 'n': {r: len(s) for r, s in rec.signals.items()},"
        " 'codes': [w.code for w in rec.warnings]}))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-W", "default", "-c", code, str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"},
    )
    assert proc.returncode == 0 and "Warning" not in proc.stderr, proc.stderr[-1500:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("what", ["index data", "connection header"])
def test_a_ros1_length_past_the_end_is_not_allocated(tmp_path, sim, what):
    """The data length of an Index Data record, or the header length of a connection record
    of the index, stated 4 GiB in a bag of 200 KB: ``rosbags``' reader asked ``read`` for 4 GiB
    (allocated whole before it checked what it got: a 4 GiB peak under ``tracemalloc``).  Its
    reads now ask for at most the bytes left in the file; the library refuses the bag, and the
    hand walk reads what is sound with a warning."""
    buf, recs = _ros1_bag(tmp_path, sim)
    if what == "index data":
        pos, hlen, _f, _d = next(r for r in recs if _op(buf, r[2]) == 4)
        bad = _put_u32(buf, pos + 4 + hlen, _HUGE)
    else:
        pos, _h, _f, _d = next(r for r in recs if _op(buf, r[2]) == 7)
        bad = _put_u32(buf, pos, _HUGE)
    path = tmp_path / "long.bag"
    path.write_bytes(bad)
    got = _peak_traced(path)
    assert got["peak"] < 256 << 20, got
    assert "truncated-file" in got["codes"], got
    assert got["n"]["u"] > 0 and got["n"]["y"] > 0


def test_a_ros1_chunk_stating_a_size_past_the_end_is_not_read(tmp_path, sim):
    """The last chunk's data length stated 4 GiB, its chunk info listing no connection (so the
    library reads no Index Data after it and opens the bag): relayid read 4 GiB from the
    library's file (a ``MemoryError`` traceback under a 2 GiB address space).  A chunk running
    past the file is now not read through the library; the hand walk keeps the chunks before
    it, ``truncated-file``."""
    import struct

    buf, recs = _ros1_bag(tmp_path, sim)
    chunk = [r for r in recs if _op(buf, r[2]) == 5][-1]
    pos, hlen, _f, _d = chunk
    infos = [r for r in recs if _op(buf, r[2]) == 6]
    ipos, ihlen, ifields, idlen = next(
        r for r in infos if struct.unpack_from("<Q", buf, r[2][b"chunk_pos"])[0] == pos
    )
    info = _put_u32(buf[ipos : ipos + 4 + ihlen], ifields[b"count"] - ipos, 0)
    bad = buf[:ipos] + info + struct.pack("<I", 0) + buf[ipos + 8 + ihlen + idlen :]
    bad = _put_u32(bad, pos + 4 + hlen, _HUGE)
    path = tmp_path / "past.bag"
    path.write_bytes(bad)
    got = _read_in_child(path, limit_as=AS_LIMIT)
    assert "truncated-file" in got["codes"], got
    assert 0 < got["n"]["y"] < sim.t.size


def test_a_ros1_chunk_stating_a_huge_uncompressed_size_is_left_out(tmp_path, sim):
    """An lz4 chunk of an intact, indexed bag whose header states 4 GiB uncompressed: the
    library's path ignored the stated size (the hand walk checked it).  Now both refuse it
    before inflating (over the ratio limit): ``corrupt-chunk`` naming the size, the other
    chunks read."""
    buf, recs = _ros1_bag(tmp_path, sim)
    _p, _h, fields, _d = [r for r in recs if _op(buf, r[2]) == 5][2]
    path = tmp_path / "size.bag"
    path.write_bytes(_put_u32(buf, fields[b"size"], _HUGE))
    got = _read_in_child(path, limit_as=AS_LIMIT)
    assert "corrupt-chunk" in got["codes"], got
    assert any("size.bag" in m and "states 4294967295 bytes" in m for m in got["messages"]), got
    assert 0 < got["n"]["y"] < sim.t.size


def test_a_ros1_index_of_many_records_at_one_offset_is_not_gathered(tmp_path, sim):
    """A chunk of 4 MiB whose first four bytes state a record header of 4 MiB, and an Index
    Data record listing 300,000 messages all at that offset (the library opens the bag: its
    chunk info lists them): the bulk locator gathered each record's header, 300,000 x 4 MiB
    (a ``MemoryError`` traceback).  Records do not overlap, so their headers must fit the chunk
    together before any is gathered; the chunk is walked record by record instead."""
    import struct

    buf, recs = _ros1_bag(tmp_path, sim, compression="none")
    [(bh_pos, _h, bh, _d)] = [r for r in recs if _op(buf, r[2]) == 3]
    (index_pos,) = struct.unpack_from("<Q", buf, bh[b"index_pos"])
    (chunk_count,) = struct.unpack_from("<I", buf, bh[b"chunk_count"])
    cid = next(r for r in recs if _op(buf, r[2]) == 7 and r[0] >= index_pos)[2][b"conn"]
    conn = buf[cid : cid + 4]

    def record(fields: dict[bytes, bytes], data: bytes) -> bytes:
        hdr = b"".join(
            struct.pack("<I", len(k) + 1 + len(v)) + k + b"=" + v for k, v in fields.items()
        )
        return struct.pack("<I", len(hdr)) + hdr + struct.pack("<I", len(data)) + data

    n, k = 4 << 20, 300_000
    blob = struct.pack("<I", n - 16) + bytes(n - 4)
    chunk = record({b"op": b"\x05", b"compression": b"none", b"size": struct.pack("<I", n)}, blob)
    entries = b"".join([struct.pack("<III", 1, 0, 0)] * k)
    index = record(
        {
            b"op": b"\x04",
            b"ver": struct.pack("<I", 1),
            b"conn": conn,
            b"count": struct.pack("<I", k),
        },
        entries,
    )
    info = record(
        {
            b"op": b"\x06",
            b"ver": struct.pack("<I", 1),
            b"chunk_pos": struct.pack("<Q", index_pos),
            b"start_time": struct.pack("<II", 1, 0),
            b"end_time": struct.pack("<II", 1, 0),
            b"count": struct.pack("<I", 1),
        },
        conn + struct.pack("<I", k),
    )
    bad = buf[:index_pos] + chunk + index + buf[index_pos:] + info
    bad = (
        bad[: bh[b"index_pos"]]
        + struct.pack("<Q", index_pos + len(chunk) + len(index))
        + bad[bh[b"index_pos"] + 8 :]
    )
    bad = _put_u32(bad, bh[b"chunk_count"], chunk_count + 1)
    assert bh_pos < index_pos
    path = tmp_path / "gather.bag"
    path.write_bytes(bad)
    got = _read_in_child(path, limit_as=AS_LIMIT)
    assert got["n"]["u"] > 0 and got["n"]["y"] > 0, got


def test_a_protobuf_length_past_the_schema_is_refused_before_allocating(tmp_path, sim):
    """A FileDescriptorSet whose field-name length is a varint of 1.5e9 (it allocated 4.4 GB):
    the length is checked against the bytes left; one line, under a 1 GiB address space."""
    from mcap.writer import Writer

    from relayid import testing as rx

    path = tmp_path / "pb.mcap"
    topics = rx._topics(sim.series(), EPOCH)
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="test")
        chans = {}
        for top in topics:
            bad = rx._varint(1 << 3 | 2) + rx._varint(1_500_000_000) + b"data"
            msg = rx._pb(1, top.short, "len") + rx._pb(2, bad, "len")
            fds = rx._pb(1, rx._pb(4, msg, "len"), "len")
            sid = w.register_schema(top.short, "protobuf", fds)
            chans[top.topic] = w.register_channel(top.topic, "protobuf", sid)
        for log_ns, top, msg in rx._interleave(topics, 0.0):
            w.add_message(chans[top.topic], log_ns, rx._pb_encode(top, msg), log_ns)
        w.finish()
    rc, _o, err = _cli("analyze", path, "-o", tmp_path / "r.json", limit_as=1 << 30)
    _one_clean_line(rc, err, "pb.mcap", "not a valid FileDescriptorSet")


def test_a_huge_message_definition_is_refused_by_its_size(tmp_path, sim):
    """A 3 MB ROS 2 definition (230,000 fields) took 30 s to parse; over the 256 KiB limit it
    is refused unparsed, its topic named as not decodable."""
    from relayid import testing as rx

    path = tmp_path / "def.mcap"
    rx.write_mcap_ros2(path, sim.series(), EPOCH)
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with open(path, "rb") as f:
        r = make_reader(f)
        summ = r.get_summary()
        msgs = list(r.iter_messages())
    huge = "".join(f"float64 field_{i}\n" for i in range(230_000)).encode()
    bad = tmp_path / "huge_def.mcap"
    with open(bad, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="test")
        ids = {}
        for cid, ch in summ.channels.items():
            sc = summ.schemas[ch.schema_id]
            data = sc.data if ch.topic != "y" else b"float64 data\n" + huge
            sid = w.register_schema(sc.name, sc.encoding, data)
            ids[cid] = w.register_channel(ch.topic, ch.message_encoding, sid)
        for _sc, ch, m in msgs:
            w.add_message(ids[ch.id], m.log_time, m.data, m.publish_time)
        w.finish()
    assert len(huge) > 3_000_000
    rc, _o, err = _cli(
        "analyze", bad, "--u", "u", "--y", "y", "-o", tmp_path / "r.json", timeout=60
    )
    _one_clean_line(rc, err, "huge_def.mcap", "over relayid's limit of 262144")


def _mcap_with_chunk(path, sim, rx, comp, data, declared):  # type: ignore[no-untyped-def]
    """An MCAP of JSON channels whose messages are unchunked, then one Chunk record of ``comp``
    ``data`` stating ``declared`` bytes uncompressed (records built by the ``mcap`` library)."""
    import json

    from mcap.data_stream import RecordBuilder
    from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, Schema

    b = RecordBuilder()
    Header(profile="", library="test").write(b)
    topics = rx._topics(sim.series(), EPOCH)
    chans = {}
    for i, top in enumerate(topics, 1):
        schema = {"type": "object", "properties": {"data": {"type": "number"}}}
        Schema(
            id=i, name=top.msgtype, encoding="jsonschema", data=json.dumps(schema).encode()
        ).write(b)
        Channel(id=i, topic=top.topic, message_encoding="json", metadata={}, schema_id=i).write(b)
        chans[top.topic] = i
    last = 0
    for seq, (log_ns, top, msg) in enumerate(rx._interleave(topics, 0.0)):
        Message(chans[top.topic], log_ns, json.dumps(msg).encode(), log_ns, seq).write(b)
        last = log_ns
    Chunk(
        compression=comp,
        data=data,
        message_start_time=last,
        message_end_time=last,
        uncompressed_crc=0,
        uncompressed_size=declared,
    ).write(b)
    DataEnd(0).write(b)
    Footer(0, 0, 0).write(b)
    path.write_bytes(b"\x89MCAP0\r\n" + b.end() + b"\x89MCAP0\r\n")


def _read_in_child(path, limit_as: int):  # type: ignore[no-untyped-def]
    """``relayid.io.read(path)`` in a child under an address-space limit: the counts and the
    warnings (codes and messages)."""
    import json

    code = (
        "import resource, sys, json\n"
        f"resource.setrlimit(resource.RLIMIT_AS, ({limit_as}, {limit_as}))\n"
        "from relayid import io\n"
        "rec = io.read(sys.argv[1])\n"
        "print(json.dumps({'n': {r: len(s) for r, s in rec.signals.items()},"
        " 'codes': [w.code for w in rec.warnings],"
        " 'messages': [w.message for w in rec.warnings]}))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-W", "default", "-c", code, str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"},
    )
    assert proc.returncode == 0, proc.stderr[-1500:]
    assert "Warning" not in proc.stderr, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


# -- batch configs: globs and many loops -----------------------------------------------------------


def test_a_backtracking_glob_in_a_batch_config_does_not_hang(tmp_path, sim):
    """``match = "a*a*...a*b"`` compiled to a regex backtracked for ever on a file named
    ``aaa...a.csv``; matched as a glob (an NFA, no backtracking) it is a plain miss.  (The
    child's timeout is the guard: the regex never returned.)"""
    src = tmp_path / "in"
    src.mkdir()
    _csv(src, sim, "a" * 60 + ".csv")
    _csv(src, sim, "a" * 30 + "b.csv")
    cfg = tmp_path / "loops.toml"
    cfg.write_text(f'[[loop]]\nname = "L"\nmatch = "{"a*" * 30}b.csv"\n')
    out = tmp_path / "out"
    rc, stdout, err = _cli("batch", src, "--out", out, "--config", cfg, "--jobs", "1", timeout=90)
    assert rc == 0 and "Traceback" not in err, err
    assert "1 ok" in stdout + err and "1 matched no loop" in stdout + err, stdout + err


@pytest.mark.parametrize(
    "pattern, path, hit",
    [
        ("a*a*a*a*a*a*a*a*b", "a" * 40, False),
        ("a*a*a*a*a*a*a*a*b", "a" * 40 + "b", True),
        ("**/x*.csv", "d/e/xy.csv", True),
        ("**/x*.csv", "xy.csv", True),
        ("d/**/x?.csv", "d/xy.csv", True),
        ("d/**", "d/e/f", True),
        ("*.csv", "d/a.csv", True),  # no "/": the file name at any depth
        ("d/*.csv", "d/e/a.csv", False),  # "*" stays inside one folder
        ("[!a]*.csv", "b.csv", True),
        ("[!a]*.csv", "a.csv", False),
        ("[a-c]?[]]", "bz]", True),
    ],
)
def test_globs_match_as_before_without_a_regex(pattern, path, hit):
    import fnmatch

    from relayid.config import parse_config

    spec = parse_config(f'[[loop]]\nname = "L"\nmatch = "{pattern}"\n').loops[0]
    assert spec.matches(path) is hit
    if "/" not in pattern and "**" not in pattern:  # one folder: as the standard library
        assert fnmatch.fnmatchcase(path.rsplit("/", 1)[-1], pattern) is hit


def _lines_run(n: int) -> int:
    """The lines of relayid/config.py executed to parse a config of ``n`` loops (a count of
    steps, not a time)."""
    from relayid import config

    text = "".join(f'[[loop]]\nname = "L{i}"\nmatch = "x{i}_*.csv"\nu0 = 0.5\n\n' for i in range(n))
    count = 0

    def tracer(frame, event, arg):  # type: ignore[no-untyped-def]
        nonlocal count
        if frame.f_code.co_filename == config.__file__:
            if event == "line":
                count += 1
            return tracer
        return None

    sys.settrace(tracer)
    try:
        cfg = config.parse_config(text)
    finally:
        sys.settrace(None)
    assert len(cfg.loops) == n and cfg.loops[-1].line == 5 * n - 4
    return count


def test_a_config_of_thousands_of_loops_loads_in_linear_steps():
    """3,000 loops took 26 s: each loop's line was found by scanning every table header again.
    Four times the loops must cost about four times the steps (quadratic was 16)."""
    small, large = _lines_run(150), _lines_run(600)
    assert 3.5 < large / small < 4.5, (small, large)
