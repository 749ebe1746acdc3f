"""Write signals as MCAP files and ROS bags, with the real writers (for tests and sample logs).

Every writer takes ``series``: ``{signal name: (t [s], values)}`` and the absolute ``epoch`` of
``t = 0``.  A name ``/topic`` becomes a ``std_msgs/msg/Float64`` topic (JSON: ``{"data": v}``;
protobuf: a message with one ``double data``); names ``/topic.field`` sharing a topic become one
custom message type per topic, ``relayid_msgs/msg/<Topic>``, with a ``std_msgs/Header header``
(stamp = the sample time), a ``string note``, an ``int32 count`` (the sample index) and one
``float64`` per field, in the order the names are given.  The series of one topic must share
their times.  The log time of every message is its sample time plus ``log_delay`` [s] (so that
the header stamp and the log time can be told apart).

Writers used: ``mcap_ros2.writer`` (ROS 2 CDR in MCAP), ``mcap.writer`` (JSON, protobuf),
``rosbags.rosbag1.Writer`` and ``rosbags.rosbag2.Writer``; and ``openpyxl`` for a PI DataLink
workbook (:func:`write_datalink_xlsx`).

And the coarse relay test of the per-test benchmarks (:func:`coarse_relay_test`,
:func:`coarse_relay_recording`): a relay test on a plant logged at 1 s, as
``benchmarks/bench_per_test.py``, ``benchmarks/bench_long_export.py`` and
``tests/test_per_test_cost.py`` use it.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import re
import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .plant import Plant
    from .records import Recording
    from .simulate import Simulation

__all__ = [
    "CHROMIUM",
    "CHROMIUM_ARGS",
    "write_mcap_ros2",
    "write_mcap_json",
    "write_mcap_protobuf",
    "write_rosbag1",
    "write_rosbag2",
    "write_datalink_xlsx",
    "DATALINK_TITLES",
    "coarse_relay_test",
    "coarse_relay_recording",
]

Series = Mapping[str, tuple[Any, Any]]
_SEP = "=" * 80
_HEADER_ROS2 = f"{_SEP}\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
_HEADER_ROS2 += f"{_SEP}\nMSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"


@dataclass
class _Topic:
    topic: str
    fields: list[str]  # empty: std_msgs/msg/Float64
    t_ns: np.ndarray  # sample times [ns since the Unix epoch]
    values: list[np.ndarray]

    @property
    def custom(self) -> bool:
        return bool(self.fields)

    @property
    def short(self) -> str:
        """Type name: ``/plant/state`` -> ``PlantState``."""
        parts = [p for p in re.split(r"[^A-Za-z0-9]+", self.topic) if p]
        return "".join(p[:1].upper() + p[1:] for p in parts) or "Signals"

    @property
    def msgtype(self) -> str:
        return f"relayid_msgs/msg/{self.short}" if self.custom else "std_msgs/msg/Float64"

    def body_msg(self) -> str:
        """The custom type's own fields (ROS 2 and ROS 1 spell them the same)."""
        lines = ["std_msgs/Header header", "string note", "int32 count"]
        lines += [f"float64 {f}" for f in self.fields]
        return "\n".join(lines) + "\n"


def _epoch_ns(epoch: _dt.datetime) -> int:
    if epoch.tzinfo is None:
        raise ValueError("epoch must be a timezone-aware datetime")
    delta = epoch - _dt.datetime(1970, 1, 1, tzinfo=_dt.timezone.utc)
    return (delta.days * 86400 + delta.seconds) * 1_000_000_000 + delta.microseconds * 1000


def _topics(series: Series, epoch: _dt.datetime) -> list[_Topic]:
    e = _epoch_ns(epoch)
    out: dict[str, _Topic] = {}
    for name, (t, v) in series.items():
        t = np.asarray(t, dtype=np.float64)
        v = np.asarray(v, dtype=np.float64)
        if t.shape != v.shape or t.ndim != 1:
            raise ValueError(f"{name}: t and values must be 1-D arrays of equal length")
        head, dot, fld = name.partition(".")
        t_ns = e + np.round(t * 1e9).astype(np.int64)
        if head in out:
            top = out[head]
            if not dot or not top.fields:
                raise ValueError(f"{name}: topic {head} is given both as /topic and /topic.field")
            if not np.array_equal(top.t_ns, t_ns):
                raise ValueError(f"{name}: the fields of topic {head} must share their times")
            top.fields.append(fld)
            top.values.append(v)
        else:
            out[head] = _Topic(head, [fld] if dot else [], t_ns, [v])
    return list(out.values())


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": int(ns // 1_000_000_000), "nanosec": int(ns % 1_000_000_000)}


def _messages(top: _Topic, log_delay: float) -> list[tuple[int, dict[str, Any]]]:
    """(log time [ns], message as a dict) of a topic."""
    delay = int(round(log_delay * 1e9))
    out = []
    for i, ns in enumerate(top.t_ns.tolist()):
        if top.custom:
            msg: dict[str, Any] = {
                "header": {"stamp": _stamp(ns), "frame_id": "plant" if i % 2 else "pl"},
                "note": "x" * (i % 3),
                "count": i,
            }
            for f, v in zip(top.fields, top.values, strict=True):
                msg[f] = float(v[i])
        else:
            msg = {"data": float(top.values[0][i])}
        out.append((ns + delay, msg))
    return out


def _mcap_compression(compression: str) -> Any:
    from mcap.writer import CompressionType

    try:
        return {
            "zstd": CompressionType.ZSTD,
            "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE,
        }[compression]
    except KeyError:
        raise ValueError(f"compression must be zstd, lz4 or none, not {compression!r}") from None


def write_mcap_ros2(
    path: str | os.PathLike[str],
    series: Series,
    epoch: _dt.datetime,
    *,
    compression: str = "zstd",
    chunk_size: int = 1 << 20,
    log_delay: float = 0.0,
) -> str:
    """MCAP with ROS 2 CDR messages (``mcap_ros2.writer``), definitions embedded as ``ros2msg``."""
    from mcap_ros2.writer import Writer

    p = os.fspath(path)
    topics = _topics(series, epoch)
    with open(p, "wb") as f:
        w = Writer(f, chunk_size=chunk_size, compression=_mcap_compression(compression))
        schemas = {}
        for top in topics:
            if top.custom:
                schemas[top.topic] = w.register_msgdef(top.msgtype, top.body_msg() + _HEADER_ROS2)
            else:
                schemas[top.topic] = w.register_msgdef("std_msgs/msg/Float64", "float64 data\n")
        for log_ns, top, msg in _interleave(topics, log_delay):
            w.write_message(
                top.topic, schemas[top.topic], msg, log_time=log_ns, publish_time=log_ns
            )
        _finish(w)
    return p


def _finish(writer: Any) -> None:
    """``writer.finish()`` of an ``mcap``/``mcap_ros2`` writer (untyped in those packages)."""
    writer.finish()


def _interleave(topics: Sequence[_Topic], log_delay: float) -> list[tuple[int, _Topic, Any]]:
    allm = [(ns, i, top, m) for i, top in enumerate(topics) for ns, m in _messages(top, log_delay)]
    allm.sort(key=lambda x: (x[0], x[1]))
    return [(ns, top, m) for ns, _i, top, m in allm]


def write_mcap_json(
    path: str | os.PathLike[str],
    series: Series,
    epoch: _dt.datetime,
    *,
    compression: str = "zstd",
    log_delay: float = 0.0,
) -> str:
    """MCAP with JSON-encoded channels (``jsonschema`` schemas), with ``mcap.writer``."""
    from mcap.writer import Writer

    p = os.fspath(path)
    topics = _topics(series, epoch)
    with open(p, "wb") as f:
        w = Writer(f, compression=_mcap_compression(compression))
        w.start(profile="", library="relayid")
        chans = {}
        for top in topics:
            props: dict[str, Any] = {"data": {"type": "number"}}
            if top.custom:
                props = {
                    "header": {"type": "object"},
                    "note": {"type": "string"},
                    "count": {"type": "integer"},
                    **{fl: {"type": "number"} for fl in top.fields},
                }
            schema = {"type": "object", "properties": props}
            sid = w.register_schema(top.msgtype, "jsonschema", json.dumps(schema).encode())
            chans[top.topic] = w.register_channel(top.topic, "json", sid)
        for log_ns, top, msg in _interleave(topics, log_delay):
            w.add_message(chans[top.topic], log_ns, json.dumps(msg).encode(), log_ns)
        _finish(w)
    return p


# -- protobuf, encoded by hand (no dependency on the protobuf package) ------------------------


def _varint(n: int) -> bytes:
    if n < 0:
        n += 1 << 64
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def _pb(num: int, value: Any, kind: str) -> bytes:
    if kind == "varint":
        return _varint(num << 3) + _varint(int(value))
    if kind == "double":
        return _varint(num << 3 | 1) + struct.pack("<d", value)
    data = value.encode() if isinstance(value, str) else bytes(value)
    return _varint(num << 3 | 2) + _varint(len(data)) + data


def _pb_field(name: str, number: int, ftype: int, type_name: str = "") -> bytes:
    b = (
        _pb(1, name, "len")
        + _pb(3, number, "varint")
        + _pb(4, 1, "varint")
        + _pb(5, ftype, "varint")
    )
    return b + (_pb(6, type_name, "len") if type_name else b"")


def _pb_message(name: str, fields: list[bytes]) -> bytes:
    return _pb(1, name, "len") + b"".join(_pb(2, f, "len") for f in fields)


def _pb_schema(top: _Topic) -> tuple[str, bytes]:
    """(full type name, FileDescriptorSet) of a topic."""
    msgs = [
        _pb_message("Time", [_pb_field("sec", 1, 3), _pb_field("nanosec", 2, 13)]),
        _pb_message(
            "Header", [_pb_field("stamp", 1, 11, ".relayid.Time"), _pb_field("frame_id", 2, 9)]
        ),
    ]
    if top.custom:
        fields = [
            _pb_field("header", 1, 11, ".relayid.Header"),
            _pb_field("note", 2, 9),
            _pb_field("count", 3, 3),
        ]
        fields += [_pb_field(fl, 4 + i, 1) for i, fl in enumerate(top.fields)]
    else:
        fields = [_pb_field("data", 1, 1)]
    msgs.append(_pb_message(top.short, fields))
    fdp = _pb(1, f"relayid/{top.short}.proto", "len") + _pb(2, "relayid", "len")
    fdp += b"".join(_pb(4, m, "len") for m in msgs) + _pb(12, "proto3", "len")
    return f"relayid.{top.short}", _pb(1, fdp, "len")


def _pb_encode(top: _Topic, msg: Mapping[str, Any]) -> bytes:
    if not top.custom:
        return _pb(1, msg["data"], "double")
    st = msg["header"]["stamp"]
    stamp = _pb(1, st["sec"], "varint") + _pb(2, st["nanosec"], "varint")
    header = _pb(1, stamp, "len") + _pb(2, msg["header"]["frame_id"], "len")
    out = _pb(1, header, "len") + _pb(2, msg["note"], "len") + _pb(3, msg["count"], "varint")
    for i, fl in enumerate(top.fields):
        out += _pb(4 + i, msg[fl], "double")
    return out


def write_mcap_protobuf(
    path: str | os.PathLike[str],
    series: Series,
    epoch: _dt.datetime,
    *,
    compression: str = "zstd",
    log_delay: float = 0.0,
) -> str:
    """MCAP with protobuf channels; the schema is a ``FileDescriptorSet`` (``mcap.writer``).

    The descriptors and messages are encoded by hand, so the ``protobuf`` package is not needed.
    """
    from mcap.writer import Writer

    p = os.fspath(path)
    topics = _topics(series, epoch)
    with open(p, "wb") as f:
        w = Writer(f, compression=_mcap_compression(compression))
        w.start(profile="", library="relayid")
        chans = {}
        for top in topics:
            name, fds = _pb_schema(top)
            sid = w.register_schema(name, "protobuf", fds)
            chans[top.topic] = w.register_channel(top.topic, "protobuf", sid)
        for log_ns, top, msg in _interleave(topics, log_delay):
            w.add_message(chans[top.topic], log_ns, _pb_encode(top, msg), log_ns)
        _finish(w)
    return p


# -- ROS bags (rosbags) -----------------------------------------------------------------------


def _typestore(topics: Sequence[_Topic], ros1: bool) -> Any:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.LATEST)
    types: dict[str, Any] = {}
    for top in topics:
        if top.custom:
            types.update(get_types_from_msg(top.body_msg(), top.msgtype))
    if types:
        ts.register(types)
    return ts


def _ros_msg(ts: Any, top: _Topic, msg: Mapping[str, Any], ros1: bool) -> Any:
    if not top.custom:
        return ts.types["std_msgs/msg/Float64"](data=msg["data"])
    Time = ts.types["builtin_interfaces/msg/Time"]  # noqa: N806
    Header = ts.types["std_msgs/msg/Header"]  # noqa: N806
    st = msg["header"]["stamp"]
    stamp = Time(sec=st["sec"], nanosec=st["nanosec"])
    if ros1:
        header = Header(seq=msg["count"], stamp=stamp, frame_id=msg["header"]["frame_id"])
    else:
        header = Header(stamp=stamp, frame_id=msg["header"]["frame_id"])
    values = {fl: msg[fl] for fl in top.fields}
    return ts.types[top.msgtype](header=header, note=msg["note"], count=msg["count"], **values)


def _write_messages(
    w: Any, ts: Any, topics: Sequence[_Topic], log_delay: float, *, ros1: bool
) -> None:
    """Open a rosbags writer, add the topics, write every message in log-time order, close."""
    w.open()
    try:
        conns = {
            top.topic: w.add_connection(top.topic, top.msgtype, typestore=ts) for top in topics
        }
        serialize = ts.serialize_ros1 if ros1 else ts.serialize_cdr
        for log_ns, top, msg in _interleave(topics, log_delay):
            w.write(conns[top.topic], log_ns, serialize(_ros_msg(ts, top, msg, ros1), top.msgtype))
    finally:
        w.close()


def write_rosbag1(
    path: str | os.PathLike[str],
    series: Series,
    epoch: _dt.datetime,
    *,
    compression: str = "none",
    chunk_threshold: int | None = None,
    log_delay: float = 0.0,
) -> str:
    """ROS 1 bag (``rosbags.rosbag1.Writer``): ``compression`` ``none``, ``lz4`` or ``bz2``."""
    from rosbags.rosbag1 import Writer

    p = os.fspath(path)
    if os.path.exists(p):
        os.remove(p)
    topics = _topics(series, epoch)
    ts = _typestore(topics, ros1=True)
    w = Writer(p)
    if compression == "lz4":
        w.set_compression(Writer.CompressionFormat.LZ4)
    elif compression == "bz2":
        w.set_compression(Writer.CompressionFormat.BZ2)
    elif compression != "none":
        raise ValueError(f"compression must be none, lz4 or bz2, not {compression!r}")
    if chunk_threshold is not None:
        w.chunk_threshold = chunk_threshold
    _write_messages(w, ts, topics, log_delay, ros1=True)
    return p


def write_rosbag2(
    path: str | os.PathLike[str],
    series: Series,
    epoch: _dt.datetime,
    *,
    storage: str = "sqlite3",
    compression: str = "none",
    log_delay: float = 0.0,
) -> str:
    """ROS 2 bag directory (``rosbags.rosbag2.Writer``), ``sqlite3`` or ``mcap`` storage;
    ``compression`` ``none``, ``file`` or ``message`` (zstd)."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

    p = os.fspath(path)
    topics = _topics(series, epoch)
    ts = _typestore(topics, ros1=False)
    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}.get(storage)
    if plugin is None:
        raise ValueError(f"storage must be sqlite3 or mcap, not {storage!r}")
    w = Writer(p, version=Writer.VERSION_LATEST, storage_plugin=plugin)
    if compression in ("file", "message"):
        mode = CompressionMode.FILE if compression == "file" else CompressionMode.MESSAGE
        w.set_compression(mode, CompressionFormat.ZSTD)
    elif compression != "none":
        raise ValueError(f"compression must be none, file or message, not {compression!r}")
    _write_messages(w, ts, topics, log_delay, ros1=False)
    return p


#: Debian's chromium (``apt-get install chromium``), for the page's browser tests and the
#: README's screenshot
CHROMIUM = "/usr/bin/chromium"
#: its flags on this closed network: headless as root, and no background connections (without
#: them chromium's requests are refused, many at a time)
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


#: the title rows of a PI DataLink export above its header (a "PI DataLink export" sheet)
DATALINK_TITLES: tuple[tuple[str, ...], ...] = (
    ("PI DataLink export",),
    ("Server: PISRV01",),
    ("Start:", "05-Mar-2026 08:00:00"),
    (),
)


def write_datalink_xlsx(
    path: str | os.PathLike[str],
    series: Mapping[str, tuple[np.ndarray, np.ndarray]],
    epoch: _dt.datetime,
    *,
    titles: Sequence[Sequence[str]] = DATALINK_TITLES,
    sheets: Sequence[str] = ("Notes",),
) -> None:
    """An Excel workbook as PI DataLink (Excel's "Sampled Data"/"Timed Data") writes one: a
    sheet ``Data`` with ``titles`` rows, the header (``Timestamp`` and the tag names), then
    one row per sample time of the signals (all on the same times), the timestamps as Excel
    date cells holding the naive wall-clock time of ``epoch + t`` in UTC; before it, small
    sheets named ``sheets`` (a note each), which the reader must pass over.  Needs openpyxl
    (the test extra)."""
    import openpyxl

    names = list(series)
    t = series[names[0]][0]
    for n in names[1:]:
        if not np.array_equal(series[n][0], t):
            raise ValueError("write_datalink_xlsx: the signals must share their times")
    wb = openpyxl.Workbook()
    wb.remove(wb.active)
    for s in sheets:
        wb.create_sheet(s).append([f"{s}: exported with PI DataLink"])
    ws = wb.create_sheet("Data")
    for row in titles:
        ws.append(list(row))
    ws.append(["Timestamp", *names])
    wall = epoch.astimezone(_dt.timezone.utc).replace(tzinfo=None)
    cols = [np.asarray(series[n][1], dtype=float) for n in names]
    for k, tk in enumerate(np.asarray(t, dtype=float)):
        ws.append([wall + _dt.timedelta(seconds=float(tk)), *(float(c[k]) for c in cols)])
    for (cell,) in ws.iter_rows(min_row=len(titles) + 2, min_col=1, max_col=1):
        cell.number_format = "yyyy-mm-dd hh:mm:ss.000"
    wb.save(os.fspath(path))


def coarse_relay_test(
    plant: Plant, pi: tuple[float, float], *, periods: int = 20, seed: int = 3
) -> Simulation:
    """A relay test of ``periods`` periods on ``plant`` logged at 1 s with no scan known: an
    input-biased relay (``h`` 2, ``delta_i`` a quarter of the amplitude ``a = 8 / (pi Ku)``
    the ideal relay would give), ``u0`` 40, ``y0`` 80, noise 0.002 (``seed``), an hour of
    operation under the PI controller ``pi`` (gain, integral time [s]) before and after.  The
    per-test cost benchmark's tests (20 periods, seed 3) and the month export's four (12
    periods, seeded by their day) are these."""
    import math

    from .simulate import Relay, simulate

    Ku, wu = plant.ultimate()
    a = 8.0 / (math.pi * Ku)
    return simulate(
        plant,
        Relay(h=2.0, delta_i=0.25 * a),
        duration=periods * 2 * math.pi / wu,
        scan_time=1.0,
        u0=40.0,
        y0=80.0,
        pre_time=3600.0,
        post_time=3600.0,
        noise_std=0.002,
        normal_pi=pi,
        seed=seed,
    )


def coarse_relay_recording(
    plant: Plant, pi: tuple[float, float], *, periods: int = 20, seed: int = 3
) -> Recording:
    """:func:`coarse_relay_test` as a :class:`relayid.records.Recording` (``u`` a step
    signal, ``y``; no setpoint)."""
    from .records import Recording, Signal, SourceInfo

    sim = coarse_relay_test(plant, pi, periods=periods, seed=seed)
    return Recording(
        {"u": Signal(sim.t, sim.u, "u", kind="step"), "y": Signal(sim.t, sim.y, "y")},
        SourceInfo("sim", "simulation"),
    )
