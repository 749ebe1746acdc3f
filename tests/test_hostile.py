"""Hostile and corrupted input (issue 13): each defect class found by fuzzing from outside,
rebuilt here from a known recording, with the behaviour relayid promises: a clean one-line
error, or a report whose numbers still match the true plant, with a warning naming what was
wrong.  The seeded mutation fuzzing of every reader is in ``tests/fuzz/``."""

from __future__ import annotations

import datetime as dt
import math
import os

import numpy as np
import pytest

from relayid.analyze import analyze_file
from relayid.io.writers import write_csv
from relayid.plant import Plant
from relayid.simulate import Relay, simulate

PLANT = Plant.fopdt(1.0, 10.0, 2.0)
EPOCH = dt.datetime(2026, 3, 5, 8, tzinfo=dt.timezone.utc)
#: docs/hostile-input.md: a chunk whose CRC fails, its Kp "to 1e-5" of the clean file's; a
#: damaged first chunk "(to 1e-4)"; with wild samples dropped Kp "within 1e-4" of the truth
CRC_KP_TOL = 1e-5
FIRST_CHUNK_KP_TOL = 1e-4
WILD_KP_TOL = 1e-4


@pytest.fixture(scope="module")
def sim():  # type: ignore[no-untyped-def]
    return simulate(PLANT, Relay(h=1.0, delta_i=0.05), duration=150, scan_time=0.05, pre_time=20)


def _lines(path) -> list[bytes]:  # type: ignore[no-untyped-def]
    return path.read_bytes().split(b"\n")


def _kp(report) -> float:  # type: ignore[no-untyped-def]
    return float(report.to_dict()["tests"][0]["estimates"]["Kp"]["value"])


def _codes(report) -> set[str]:  # type: ignore[no-untyped-def]
    d = report.to_dict()
    return {w["code"] for w in d["warnings"]} | {
        w["code"] for t in d["tests"] for w in t["warnings"]
    }


@pytest.mark.parametrize(
    "where, row",
    [
        ("head", b"junk ascii,row,with,too,many,fields"),  # inside the sniffed head
        ("late", b"junk\xff\xfe,row,with,too,many,fields"),  # past it, not UTF-8
        ("head", b"junk\xff\xfe,row,with,too,many,fields"),
    ],
)
def test_a_junk_row_in_the_data_is_skipped_with_a_warning(tmp_path, sim, where, row):
    clean = tmp_path / "clean.csv"
    write_csv(clean, sim.series(), EPOCH, time_style="iso")
    lines = _lines(clean)
    k = 40 if where == "head" else len(lines) - 200  # the head is the first 64 KiB
    bad = tmp_path / "junk.csv"
    bad.write_bytes(b"\n".join(lines[:k] + [row] + lines[k:]))
    rep0, rep = analyze_file(clean), analyze_file(bad)
    assert rep.to_dict()["source"]["samples"] == rep0.to_dict()["source"]["samples"]
    assert _kp(rep) == pytest.approx(_kp(rep0), rel=1e-12)
    assert "junk-lines-skipped" in _codes(rep)
    if b"\xff" in row and where == "late":
        assert "not-utf8" in _codes(rep)


def test_a_value_that_is_not_utf8_is_a_bad_value_not_a_bad_file(tmp_path, sim):
    clean = tmp_path / "clean.csv"
    write_csv(clean, sim.series(), EPOCH, time_style="iso")
    lines = _lines(clean)
    k = len(lines) - 300
    fields = lines[k].split(b",")
    fields[1] = b"5\xff0"
    lines[k] = b",".join(fields)
    bad = tmp_path / "bad_value.csv"
    bad.write_bytes(b"\n".join(lines))
    rep = analyze_file(bad)
    n0 = analyze_file(clean).to_dict()["source"]["samples"]
    n = rep.to_dict()["source"]["samples"]
    assert sum(n.values()) == sum(n0.values()) - 1, (n, n0)
    assert {"not-utf8", "bad-values-dropped"} <= _codes(rep)
    assert math.isfinite(_kp(rep))
    # docs/benchmarks.md (kp_scan): Example 3 at 50 ms -3.6e-6, the same measured here; 1e-5:
    # that plus room for the dropped value (0 measured) and float noise
    assert np.isclose(_kp(rep), PLANT.dc_gain, rtol=1e-5)


# -- ROS 2 bags and MCAP -------------------------------------------------------------------------


def _bag(tmp_path, sim, name="bag"):  # type: ignore[no-untyped-def]
    from relayid.testing import write_rosbag2

    return write_rosbag2(tmp_path / name, sim.series(), EPOCH)


def test_a_metadata_topic_entry_that_is_a_string_is_warned_not_a_traceback(tmp_path, sim):
    bag = _bag(tmp_path, sim)
    meta = tmp_path / "bag" / "metadata.yaml"
    text = meta.read_text()
    i = text.index("  - message_count: 3400\n    topic_metadata:\n      name: sp")
    meta.write_text(text[:i] + "  - sp\n" + text[text.index("  version:") :])
    rep = analyze_file(bag)
    assert "bad-metadata" in _codes(rep)
    # docs/benchmarks.md (kp_scan): Example 3 at 50 ms -3.6e-6, the same measured here; 1e-5:
    # that plus room for the warned metadata (0 measured) and float noise
    assert _kp(rep) == pytest.approx(PLANT.dc_gain, rel=1e-5)


@pytest.mark.parametrize("stamp", [-(2**63), 0, 2**63 - 1])
def test_one_message_stamped_far_outside_the_recording_is_dropped_not_the_epoch(
    tmp_path, sim, stamp
):
    """A log time of INT64_MIN (an OverflowError), 0 or 2262 (which moved the epoch and the
    recommended model): dropped with a warning, the epoch and Kp as without it."""
    import sqlite3

    clean = analyze_file(_bag(tmp_path, sim, "clean")).to_dict()
    bag = _bag(tmp_path, sim)
    con = sqlite3.connect(tmp_path / "bag" / "bag.db3")
    with con:
        con.execute("UPDATE messages SET timestamp = ? WHERE id = 500", (stamp,))
    con.close()
    rep = analyze_file(bag)
    d = rep.to_dict()
    assert "implausible-times" in _codes(rep)
    assert d["source"]["epoch"] == clean["source"]["epoch"]
    assert sum(d["source"]["samples"].values()) == sum(clean["source"]["samples"].values()) - 1
    assert _kp(rep) == pytest.approx(clean["tests"][0]["estimates"]["Kp"]["value"], rel=1e-4)


def test_a_protobuf_double_cut_short_is_an_undecodable_message(tmp_path, sim):
    """A protobuf message whose last fixed64 field ends early (``struct.error`` before): that
    message is undecodable and counted, the rest of the topic is read."""
    from mcap.writer import Writer

    from relayid import testing as rx

    path = tmp_path / "cut.mcap"
    topics = rx._topics(sim.series(), EPOCH)
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="test")
        chans = {}
        for top in topics:
            name, fds = rx._pb_schema(top)
            chans[top.topic] = w.register_channel(
                top.topic, "protobuf", w.register_schema(name, "protobuf", fds)
            )
        for k, (log_ns, top, msg) in enumerate(rx._interleave(topics, 0.0)):
            payload = rx._pb_encode(top, msg)
            if k == 900:
                payload = payload[:-3]  # the double's last 3 bytes are gone
            w.add_message(chans[top.topic], log_ns, payload, log_ns)
        w.finish()
    rep = analyze_file(path)
    assert "undecodable-messages" in _codes(rep)
    # docs/benchmarks.md (kp_scan): Example 3 at 50 ms -3.6e-6, the same measured here; 1e-5:
    # that plus room for the dropped message (0 measured) and float noise
    assert _kp(rep) == pytest.approx(PLANT.dc_gain, rel=1e-5)


# -- wild samples and numeric extremes -----------------------------------------------------------


def _with(rec, role, f):  # type: ignore[no-untyped-def]
    from dataclasses import replace

    s = rec.signals[role]
    t, v = f(s.t.copy(), s.values.copy())
    return replace(rec, signals={**rec.signals, role: replace(s, t=t, values=v)})


def _set(k, x):  # type: ignore[no-untyped-def]
    def f(t, v):  # type: ignore[no-untyped-def]
        v[k] = x
        return t, v

    return f


@pytest.mark.parametrize(
    "role, changes",
    [
        ("y", [(2000, 1e300), (2500, -1e300)]),  # Kp was -1.9e297
        ("y", [(2000, 1.7e308)]),  # OverflowError in fit_frequency
        ("u", [(2000, 9.2e18)]),  # Kp 0.45 +- 3.2e16
        ("y", [(2000, 116.0), (2001, 116.0), (2002, 116.0)]),  # a corrupted chunk (y ~ 0)
    ],
)
def test_wild_samples_are_dropped_with_a_warning_and_the_plant_is_found(sim, role, changes):
    from helpers import recording_of

    from relayid.analyze import analyze

    rec = recording_of(sim)
    for k, x in changes:
        rec = _with(rec, role, _set(k, x))
    rep = analyze(rec)
    d = rep.to_dict()
    assert "wild-samples" in _codes(rep)
    assert d["source"]["samples"][role] == sim.t.size - len(changes)
    kp = d["tests"][0]["estimates"]["Kp"]
    assert kp["value"] == pytest.approx(PLANT.dc_gain, rel=WILD_KP_TOL)
    assert kp["ci95"][0] <= PLANT.dc_gain * (1 + WILD_KP_TOL) and kp["ci95"][1] >= PLANT.dc_gain * (
        1 - WILD_KP_TOL
    )


@pytest.mark.parametrize(
    "what, f, message",
    [
        ("values x1e300", lambda t, v: (t, v * 1e300), "rescale the signal"),
        ("values x1e-300", lambda t, v: (t, v * 1e-300 + 1e-300), "rescale the signal"),
        ("times x1e300", lambda t, v: (t * 1e300, v), "not seconds"),
    ],
)
def test_numbers_beyond_the_estimators_range_are_a_clear_error(
    tmp_path, sim, run_cli, what, f, message
):
    """Overflow and division by zero deep inside the fits before; now one line naming the file
    and the problem, exit 1, no report."""
    from relayid.io.writers import write_parquet

    path = tmp_path / "extreme.parquet"
    write_parquet(path, {k: f(t.copy(), v.copy()) for k, (t, v) in sim.series().items()})
    out = tmp_path / "r.json"
    rc, _o, err = run_cli("analyze", path, "-o", out)
    assert rc == 1 and "Traceback" not in err and not out.exists()
    line = err.strip().splitlines()[-1]
    assert "extreme.parquet" in line and message in line, err


def test_epochs_in_picoseconds_are_refused_and_a_period_of_months_is_warned(tmp_path, sim, run_cli):
    """Epoch picoseconds were read as seconds (Pu = 7.4e12 s, no warning)."""
    rows = ["t,u,y"]
    t0 = 1.772697600e21  # 2026-03-05 in ps
    rows += [
        f"{t0 + t * 1e12:.17g},{u:.9g},{y:.9g}" for t, u, y in zip(sim.t, sim.u, sim.y, strict=True)
    ]
    ps = tmp_path / "ps.csv"
    ps.write_text("\n".join(rows) + "\n")
    rc, _o, err = run_cli("analyze", ps, "-o", tmp_path / "r.json")
    assert rc == 1 and "Traceback" not in err
    assert "ps.csv" in err and "not seconds" in err.strip().splitlines()[-1]
    from relayid import io as rio

    # the reader says no epoch unit fits
    assert "implausible-time-unit" in {w.code for w in rio.read(ps).warnings}
    # relative microseconds without a unit: read as seconds, the relay's period is 85 days
    us = tmp_path / "us.csv"
    rows = ["t,u,y"] + [
        f"{t * 1e6:.9g},{u:.9g},{y:.9g}" for t, u, y in zip(sim.t, sim.u, sim.y, strict=True)
    ]
    us.write_text("\n".join(rows) + "\n")
    rep = analyze_file(us)
    assert "implausible-time-unit" in _codes(rep)
    assert rep.to_dict()["tests"][0]["estimates"]["Pu"]["value"] == pytest.approx(7.4e6, rel=1e-3)


def _records(buf: bytes, pos: int, end: int):  # type: ignore[no-untyped-def]
    """(opcode, body start, body end) of the MCAP records in ``buf[pos:end]``."""
    import struct

    while pos + 9 <= end:
        op, ln = buf[pos], struct.unpack_from("<Q", buf, pos + 1)[0]
        yield op, pos + 9, pos + 9 + ln
        pos += 9 + ln


@pytest.mark.parametrize("which", [0, 7])
def test_an_mcap_chunk_whose_crc_fails_is_left_out_with_a_warning(tmp_path, sim, which):
    """One corrupted log time in an uncompressed chunk moved the epoch from 2026 to 2024 with
    a normal report; the chunk's CRC says it is damaged, as the mcap library would."""
    import struct

    from relayid.testing import write_mcap_ros2

    path = tmp_path / "crc.mcap"
    write_mcap_ros2(path, sim.series(), EPOCH, compression="none", chunk_size=1 << 15)
    clean = analyze_file(path).to_dict()
    buf = bytearray(path.read_bytes())
    chunks = [(b, e) for op, b, e in _records(bytes(buf), 8, len(buf)) if op == 0x06]
    assert len(chunks) > 5
    b, e = chunks[which]  # the first holds the channel records, the middle one is in the test
    (n,) = struct.unpack_from("<I", buf, b + 28)  # compression string length (empty)
    recs = b + 32 + n + 8
    op, mb, _me = next(r for r in _records(bytes(buf), recs, e) if r[0] == 0x05)
    buf[mb + 6 + 6] ^= 0x01  # a bit of the log time: 2.3 years earlier, a new epoch
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(buf))
    rep = analyze_file(bad)
    d = rep.to_dict()
    assert "corrupt-chunk" in _codes(rep)
    assert sum(d["source"]["samples"].values()) < sum(clean["source"]["samples"].values())
    # (absolute times are those of the clean file; without the first chunk the recording
    # starts at its first sound sample)
    w, w0 = d["tests"][0]["window"], clean["tests"][0]["window"]
    assert (w["start_time"], w["end_time"]) == (w0["start_time"], w0["end_time"])
    kp0 = clean["tests"][0]["estimates"]["Kp"]["value"]
    if which:  # the periods across the hole are rejected as a gap; Kp from the others
        assert d["source"]["epoch"] == clean["source"]["epoch"]
        assert _kp(rep) == pytest.approx(kp0, rel=CRC_KP_TOL)
        assert any("gap" in r["reason"] for r in d["tests"][0]["periods"]["rejected"])
    else:  # the channels come from the summary section; the baseline is shorter
        assert _kp(rep) == pytest.approx(kp0, rel=FIRST_CHUNK_KP_TOL)


# -- output: a full disk in batch, a symlink under --out -----------------------------------------


def _two_inputs(tmp_path, sim):  # type: ignore[no-untyped-def]
    """``a.csv`` with one relay test and ``b.csv`` with four (a report four times the size)."""
    src = tmp_path / "in"
    src.mkdir()
    write_csv(src / "a.csv", sim.series(), EPOCH, time_style="iso")
    gap = sim.t[-1] + 60.0
    four = {
        k: (np.concatenate([t + j * gap for j in range(4)]), np.tile(v, 4))
        for k, (t, v) in sim.series().items()
    }
    write_csv(src / "b.csv", four, EPOCH, time_style="iso")
    return src


def _batch(src, out, fsize=None):  # type: ignore[no-untyped-def]
    import resource
    import signal
    import subprocess
    import sys

    def limit() -> None:  # writes beyond fsize fail with EFBIG, as on a full disk with ENOSPC
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))

    return subprocess.run(
        [sys.executable, "-m", "relayid", "batch", str(src), "--out", str(out), "--jobs", "1"],
        capture_output=True,
        text=True,
        preexec_fn=limit if fsize else None,
        timeout=300,
    )


def test_a_batch_that_cannot_write_stops_cleanly_keeps_what_it_finished(tmp_path, sim):
    """A full disk aborted the whole batch with ``OSError: [Errno 28]``.  Now: one line naming
    the file and the reason, exit 2, the finished report and its catalog row kept, nothing
    half-written, and a rerun does only the rest."""
    src = _two_inputs(tmp_path, sim)
    free = tmp_path / "free"
    assert _batch(src, free).returncode == 0
    sizes = {p.name: p.stat().st_size for p in (free / "reports").iterdir()}
    (a_name,) = [n for n in sizes if "__a" in n]
    (b_name,) = [n for n in sizes if "__b" in n]
    fsize = sizes[b_name] * 3 // 4  # (the catalog and its write-ahead log stay below it)
    assert sizes[a_name] < fsize
    out = tmp_path / "out"
    proc = _batch(src, out, fsize)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    last = proc.stderr.strip().splitlines()[-1]
    assert b_name in last and "cannot write" in last and "stopped after 1 of 2" in last, last
    assert sorted(p.name for p in (out / "reports").iterdir()) == [a_name]  # no temporary
    assert (out / "reports" / a_name).read_bytes() == (free / "reports" / a_name).read_bytes()
    again = _batch(src, out)
    assert again.returncode == 0 and "1 ok, 0 failed, 1 skipped" in again.stdout + again.stderr


def test_a_symlink_at_out_reports_is_refused_not_followed(tmp_path, sim, run_cli):
    src = _two_inputs(tmp_path, sim)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = tmp_path / "out"
    out.mkdir()
    (out / "reports").symlink_to(elsewhere)
    rc, _o, err = run_cli("batch", src, "--out", out)
    assert rc == 2 and "symlink" in err.strip().splitlines()[-1]
    assert list(elsewhere.iterdir()) == []


def test_a_huge_padded_mcap_is_read_by_offset_not_into_memory(tmp_path, sim):
    """A valid MCAP padded with zeros to 10 GB was read whole (MemoryError under a 4 GB limit).
    Padded here to 1.5 GiB and read in a child whose data segment is limited to 512 MiB: the
    signals are the clean file's, and the padding is warned.  (The SHA-256 of the file still
    reads all of it, in blocks.)"""
    import subprocess
    import sys

    from relayid.testing import write_mcap_ros2

    path = tmp_path / "padded.mcap"
    write_mcap_ros2(path, sim.series(), EPOCH)
    size = path.stat().st_size
    with open(path, "r+b") as f:
        f.truncate(size + (3 << 29))  # sparse: no disk used
    code = (
        "import resource, sys, json\n"
        "resource.setrlimit(resource.RLIMIT_DATA, (1 << 29, 1 << 29))\n"
        "from relayid import io\n"
        "rec = io.read(sys.argv[1])\n"
        "print(json.dumps({'n': {r: len(s) for r, s in rec.signals.items()},"
        " 'codes': [w.code for w in rec.warnings]}))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, str(path)],
        capture_output=True,
        text=True,
        timeout=120,
        # one BLAS thread: on a machine with many cores its buffers alone would eat the limit
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"},
    )
    assert proc.returncode == 0, proc.stderr[-1500:]
    import json

    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert got["n"] == {"u": sim.t.size, "y": sim.t.size, "sp": sim.t.size}
    assert "trailing-bytes" in got["codes"]


@pytest.mark.parametrize("stray", ["1999-01-01T00:00:00Z", "2261-12-31T00:00:00Z"])
def test_a_csv_row_stamped_in_another_century_does_not_move_the_epoch(tmp_path, sim, stray):
    clean = tmp_path / "clean.csv"
    write_csv(clean, sim.series(), EPOCH, time_style="iso")
    lines = clean.read_text().splitlines()
    k = len(lines) // 2
    lines[k] = stray + lines[k][lines[k].index(",") :]
    bad = tmp_path / "stray.csv"
    bad.write_text("\n".join(lines) + "\n")
    rep0, rep = analyze_file(clean).to_dict(), analyze_file(bad)
    d = rep.to_dict()
    assert "implausible-times" in _codes(rep)
    assert d["source"]["epoch"] == rep0["source"]["epoch"]
    t, t0 = d["tests"][0], rep0["tests"][0]
    assert t["window"]["start_time"] == t0["window"]["start_time"]
    assert _kp(rep) == pytest.approx(t0["estimates"]["Kp"]["value"], rel=1e-6)
