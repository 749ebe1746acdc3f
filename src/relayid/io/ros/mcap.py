"""MCAP reader, and the message decoding shared with the ROS bag readers.

The container is parsed here (records, chunks, summary statistics) rather than through the
``mcap`` package, so that a truncated file still yields the messages before the damage and so that
numeric topics are decoded in bulk:

* The messages of a chunk are located from the Message Index records that follow it, in bulk,
  and checked against the records (:func:`_chunk_bulk`); a chunk without index, or whose index
  disagrees, is walked record by record.  Payloads are kept as offsets into one buffer
  (:class:`Packed`), not as one object per message.
* ROS 2 CDR (``cdr``) and ROS 1 (``ros1``) channels are decoded from the message definitions
  embedded in the file (``ros2msg``, ``ros2idl``, ``ros1msg`` schemas; custom types included).
  The type is walked once over all payloads at a time (:class:`_VecWalker`: positions are arrays,
  string and sequence lengths gathered with numpy), so a field costs one gather whatever the
  layouts; payloads that are cut short, and types with sequences of structures, go through the
  layout-by-layout path (the fields of every message sharing a layout gathered at once).
  ``BULK = False`` switches the bulk paths off (the tests compare the two).
* JSON channels: numeric leaves become fields (``/topic.a.b``, ``/topic.list[2]``).
* protobuf channels: decoded from the ``FileDescriptorSet`` in the schema with a small wire-format
  decoder (no dependency on the ``protobuf`` package).

A signal is ``/topic.field.sub`` (``/topic.field[3]`` for an array element), or ``/topic`` when
the message has exactly one numeric field.  Times come from the message log time, or from
``header.stamp`` with ``time_source="header"``.  The counts read are compared with the file's
summary statistics and a shortfall is reported as a warning.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import re
import struct
import zlib
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import ReaderError, SignalNotFoundError, TruncatedFileError
from ..records import Recording, Signal, SourceInfo, Warning_, handover
from . import BackgroundHash, read_bytes

__all__ = ["sniff", "read", "list_signals", "MCAP_MAGIC"]

MCAP_MAGIC = b"\x89MCAP0\r\n"

# ---------------------------------------------------------------------------------------------
# message types: definitions -> numeric leaves and their byte positions
# ---------------------------------------------------------------------------------------------

#: primitive -> (numpy dtype code without byte order, size [bytes])
_PRIMS: dict[str, tuple[str, int]] = {
    "bool": ("u1", 1),
    "boolean": ("u1", 1),
    "byte": ("u1", 1),
    "octet": ("u1", 1),
    "char": ("u1", 1),
    "uint8": ("u1", 1),
    "int8": ("i1", 1),
    "int16": ("i2", 2),
    "uint16": ("u2", 2),
    "int32": ("i4", 4),
    "uint32": ("u4", 4),
    "int64": ("i8", 8),
    "uint64": ("u8", 8),
    "float32": ("f4", 4),
    "float64": ("f8", 8),
    "float": ("f4", 4),
    "double": ("f8", 8),
}
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4
_LIST_CAP = 64  # array elements offered by list_signals per array
_MAX_LAYOUTS = 16  # distinct layouts decoded in bulk before falling back to message by message
_ENC_NAME = re.compile(r"^(.*)\[(\d+)\]$")
#: bulk paths on (chunk indexes, sqlite group_concat, vector walk); off, every message is walked
#: and decoded the plain way -- the tests compare the two
BULK = True


class _Malformed(Exception):
    """A payload ends before its type says it should."""


class _Unsupported(Exception):
    """A type relayid cannot lay out (wstring ...)."""


@dataclass
class _Plan:
    """Positions of the numeric leaves of one message (or of a type, without a message)."""

    leaves: dict[str, tuple[str, int | None]] = field(default_factory=dict)  # path -> (prim, off)
    guards: list[tuple[int, int]] = field(default_factory=list)  # (offset, uint32 length) checks
    end: int = 0
    has_sequence: bool = False


class _Walker:
    """Walk a message type over one payload (or over the definition alone, ``payload=None``).

    ``ros1``: no alignment, no encapsulation header.  CDR: primitives aligned to their size (at
    most ``maxalign``) relative to the byte after the 4-byte encapsulation header.
    """

    def __init__(
        self,
        types: Mapping[str, Any],
        payload: bytes | memoryview | None,
        *,
        ros1: bool,
        little: bool = True,
        maxalign: int = 8,
        wanted: set[str] | None = None,
        cap: int = _LIST_CAP,
    ) -> None:
        self.types = types
        self.payload = payload
        self.ros1 = ros1
        self.origin = 0 if ros1 else 4
        self.maxalign = 1 if ros1 else maxalign
        self.u32 = struct.Struct("<I" if little else ">I")
        self.wanted = wanted
        self.cap = cap
        self.plan = _Plan()
        # wanted array elements: array path -> indices
        self.want_idx: dict[str, set[int]] = {}
        self.want_prefix: set[str] = set()
        if wanted is not None:
            for w in wanted:
                for m in re.finditer(r"\[(\d+)\]", w):
                    self.want_idx.setdefault(w[: m.start()], set()).add(int(m.group(1)))
                for m in re.finditer(r"[.\[]", w):
                    self.want_prefix.add(w[: m.start()])

    # -- helpers ---------------------------------------------------------------------------
    def _align(self, pos: int | None, size: int) -> int | None:
        if pos is None:
            return None
        a = min(size, self.maxalign)
        if a <= 1:
            return pos
        rel = pos - self.origin
        return self.origin + (rel + a - 1) // a * a

    def _length(self, pos: int | None) -> tuple[int | None, int | None]:
        """Read a uint32 length at ``pos`` (aligned to 4); (position after it, value)."""
        p = self._align(pos, 4)
        if p is None or self.payload is None:
            return None, None
        if p + 4 > len(self.payload):
            raise _Malformed
        (n,) = self.u32.unpack_from(self.payload, p)
        self.plan.guards.append((p, n))
        return p + 4, n

    def _leaf(self, path: str) -> bool:
        return self.wanted is None or path in self.wanted

    def _interesting(self, path: str) -> bool:
        return self.wanted is None or path in self.want_prefix or path in self.wanted

    def _fields(self, tname: str) -> list[Any]:
        try:
            return list(self.types[tname][1])
        except KeyError:
            raise _Unsupported(f"no definition of message type {tname}") from None

    # -- walking ---------------------------------------------------------------------------
    def run(self, tname: str) -> _Plan:
        end = self._walk(tname, "", self.origin)
        self.plan.end = end if end is not None else -1
        if self.payload is not None and end is not None and end > len(self.payload):
            raise _Malformed
        return self.plan

    def _walk(self, tname: str, prefix: str, pos: int | None) -> int | None:
        fields = self._fields(tname)
        if not fields and not self.ros1:  # ROS 2: an empty struct holds one dummy uint8
            return None if pos is None else pos + 1
        for fname, (kind, spec) in fields:
            pos = self._node(int(kind), spec, prefix + fname, pos)
        return pos

    def _node(self, kind: int, spec: Any, path: str, pos: int | None) -> int | None:
        if kind == _BASE:
            return self._base(spec[0], path, pos)
        if kind == _NAME:
            return self._walk(spec, path + ".", pos)
        if kind == _ARRAY:
            sub, n = spec
            return self._elements(sub, int(n), path, pos)
        if kind == _SEQUENCE:
            sub, _bound = spec
            self.plan.has_sequence = True
            pos, n = self._length(pos)
            if n is None:
                return None
            return self._elements(sub, n, path, pos)
        raise _Unsupported(f"unknown field kind {kind}")

    def _base(self, prim: str, path: str, pos: int | None) -> int | None:
        if prim == "string":
            pos, n = self._length(pos)
            return None if pos is None or n is None else pos + n
        if prim == "wstring":
            raise _Unsupported("wstring fields are not supported")
        try:
            _code, size = _PRIMS[prim]
        except KeyError:
            raise _Unsupported(f"unknown primitive type {prim}") from None
        p = self._align(pos, size)
        if self._leaf(path):
            self.plan.leaves[path] = (prim, p)
        return None if p is None else p + size

    def _elements(self, sub: Any, n: int, path: str, pos: int | None) -> int | None:
        skind, sspec = int(sub[0]), sub[1]
        if skind == _BASE and sspec[0] in _PRIMS:
            prim = sspec[0]
            size = _PRIMS[prim][1]
            p = self._align(pos, size) if n else pos
            if self.wanted is None:
                idx: Iterable[int] = range(min(n, self.cap))
            else:
                idx = sorted(i for i in self.want_idx.get(path, ()) if i < n)
            for i in idx:
                self.plan.leaves[f"{path}[{i}]"] = (prim, None if p is None else p + i * size)
            return None if p is None else p + n * size
        for i in range(n):
            epath = f"{path}[{i}]"
            if i >= self.cap and self.wanted is None or not self._interesting(epath):
                # still walk, to find where the next field starts, but record nothing
                saved = self.wanted
                self.wanted = set()
                pos = self._node(skind, sspec, epath, pos)
                self.wanted = saved
            else:
                pos = self._node(skind, sspec, epath, pos)
            if pos is None and self.payload is not None:
                return None
        return pos


def _split_sections(text: str, marker: str) -> list[tuple[str | None, str]]:
    """Split concatenated definitions at ``====`` lines followed by ``MSG: name``/``IDL: name``."""
    parts = re.split(r"^=+\s*$", text, flags=re.M)
    out: list[tuple[str | None, str]] = []
    for i, part in enumerate(parts):
        m = re.search(rf"^\s*{marker}:\s*(\S+)\s*$", part, flags=re.M)
        if i == 0 and not m:
            out.append((None, part))
        elif m:
            out.append((m.group(1), part[m.end() :]))
    return out


_STORE_TYPES: dict[str, Any] | None = None


def _store_types() -> dict[str, Any]:
    """Field definitions of the common ROS 2 types (for bags that embed none)."""
    global _STORE_TYPES
    if _STORE_TYPES is None:
        from rosbags.typesys import Stores, get_typestore

        _STORE_TYPES = dict(get_typestore(Stores.LATEST).fielddefs)
    return _STORE_TYPES


_TYPES_CACHE: dict[tuple[str, str, str], dict[str, Any]] = {}


def _parse_definitions(msgtype: str, schema_encoding: str, text: str) -> dict[str, Any]:
    """Field definitions ``{type: (consts, fields)}`` from a ``ros2msg``/``ros1msg``/``ros2idl``."""
    key = (msgtype, schema_encoding, text)
    if key in _TYPES_CACHE:
        return _TYPES_CACHE[key]
    from rosbags.typesys import get_types_from_idl, get_types_from_msg

    types: dict[str, Any] = {}
    if text.strip():
        if schema_encoding == "ros2idl":
            for _name, part in _split_sections(text, "IDL"):
                types.update(get_types_from_idl(part))
        else:
            sep = "=" * 80
            norm = re.sub(r"^=+\s*$", sep, text, flags=re.M)
            types.update(get_types_from_msg(norm, msgtype))
    store = _store_types()
    # resolve types referenced but not defined from the standard definitions
    todo = list(types) or [msgtype]
    seen: set[str] = set()
    while todo:
        t = todo.pop()
        if t in seen:
            continue
        seen.add(t)
        if t not in types:
            if t in store:
                types[t] = store[t]
            else:
                continue
        for _f, (kind, spec) in types[t][1]:
            k = int(kind)
            sub = spec if k == _NAME else spec[0] if k in (_ARRAY, _SEQUENCE) else None
            if k == _NAME:
                todo.append(spec)
            elif sub is not None and int(sub[0]) == _NAME:
                todo.append(sub[1])
    _TYPES_CACHE[key] = types
    return types


# ---------------------------------------------------------------------------------------------
# decoders
# ---------------------------------------------------------------------------------------------

HEADER_SEC = ("header.stamp.sec", "header.stamp.secs")
HEADER_NSEC = ("header.stamp.nanosec", "header.stamp.nsec", "header.stamp.nsecs")


@dataclass
class _Decoded:
    """Decoded numeric leaves of a list of payloads: values and a per-leaf validity mask."""

    values: dict[str, np.ndarray]
    ok: dict[str, np.ndarray]
    failed: int = 0  # payloads that could not be decoded at all
    reason: str = ""
    mismatch: int = 0  # payloads longer than their definition says (definition does not fit)


def _decode_each(
    payloads: Any,
    wanted: list[str],
    flatten: Callable[[Any, dict[str, float]], None],
    errors: tuple[type[Exception], ...],
    why: Callable[[Exception], str],
) -> _Decoded:
    """Decode payload by payload: ``flatten`` fills ``{leaf: value}`` of one message; a payload
    raising one of ``errors`` counts as failed (the first reason kept)."""
    n = len(payloads)
    values = {w: np.full(n, np.nan) for w in wanted}
    ok = {w: np.zeros(n, dtype=bool) for w in wanted}
    res = _Decoded(values, ok)
    for i, p in enumerate(payloads):
        flat: dict[str, float] = {}
        try:
            flatten(p, flat)
        except errors as err:
            res.failed += 1
            res.reason = res.reason or why(err)
            continue
        for w in wanted:
            v = flat.get(w)
            if v is not None:
                values[w][i] = v
                ok[w][i] = True
    return res


class _Decoder:
    """Base decoder: static leaves, leaves of a sample message, bulk decoding."""

    kind = "?"

    def leaves(self, sample: bytes | None) -> dict[str, str]:  # path -> type name
        raise NotImplementedError

    def single(self) -> bool:
        """True when the type has exactly one numeric field (signal named by the topic)."""
        raise NotImplementedError

    def decode(self, payloads: Any, wanted: list[str]) -> _Decoded:
        raise NotImplementedError

    def header_paths(self, sample: bytes | None) -> tuple[str, str] | None:
        names = self.leaves(sample)
        s = next((p for p in HEADER_SEC if p in names), None)
        n = next((p for p in HEADER_NSEC if p in names), None)
        return (s, n) if s and n else None


class _RosDecoder(_Decoder):
    """ROS 2 CDR or ROS 1 serialisation, laid out from the message definitions."""

    def __init__(self, msgtype: str, types: Mapping[str, Any], *, ros1: bool) -> None:
        self.msgtype = msgtype
        self.types = types
        self.ros1 = ros1
        self.kind = "ros1" if ros1 else "cdr"
        if msgtype not in types:
            raise _Unsupported(f"no definition of message type {msgtype}")
        self._static = _Walker(types, None, ros1=ros1, cap=1 << 30).run(msgtype)

    def single(self) -> bool:
        return len(self._static.leaves) == 1 and not self._seq_numeric()

    def _seq_numeric(self) -> bool:
        return self._static.has_sequence

    def leaves(self, sample: bytes | None) -> dict[str, str]:
        if sample is not None and self._static.has_sequence:
            try:
                plan = self._plan(sample, None)
                return {k: v[0] for k, v in plan.leaves.items()}
            except (_Malformed, _Unsupported, ValueError):
                pass
        st = _Walker(self.types, None, ros1=self.ros1).run(self.msgtype)
        return {k: v[0] for k, v in st.leaves.items()}

    def _enc(self, payload: bytes) -> tuple[bool, int]:
        if self.ros1:
            return True, 1
        if len(payload) < 4:
            raise _Malformed
        rep = payload[1] | (payload[0] << 8)
        if rep in (0x0000, 0x0001):
            return rep == 1, 8
        if rep in (0x0006, 0x0007):
            return rep == 7, 4
        raise _Unsupported(f"CDR representation 0x{rep:04x} is not supported")

    def _plan(self, payload: bytes, wanted: set[str] | None) -> _Plan:
        little, maxalign = self._enc(payload)
        w = _Walker(
            self.types, payload, ros1=self.ros1, little=little, maxalign=maxalign, wanted=wanted
        )
        return w.run(self.msgtype)

    def decode(self, payloads: Any, wanted: list[str]) -> _Decoded:
        n = len(payloads)
        values = {w: np.full(n, np.nan) for w in wanted}
        ok = {w: np.zeros(n, dtype=bool) for w in wanted}
        res = _Decoded(values, ok)
        if n == 0:
            return res
        if isinstance(payloads, Packed):  # already one buffer: no per-message objects
            buf, starts, lens = payloads.buf, payloads.starts, payloads.lens
        else:
            lens = np.fromiter(map(len, payloads), dtype=np.int64, count=n)
            starts = np.zeros(n, dtype=np.int64)
            np.cumsum(lens[:-1], out=starts[1:])
            buf = np.frombuffer(b"".join(payloads) + bytes(8), dtype=np.uint8)
        if self.ros1:
            rep = np.ones(n, dtype=np.int64)
        else:
            short = lens < 4
            s4 = np.where(short, 0, starts)
            rep = np.where(
                short, -1, (buf[s4].astype(np.int64) << 8) | buf[np.minimum(s4 + 1, buf.size - 1)]
            )
            if rep.size and (rep == rep[0]).all():  # one representation (the usual case)
                rep = np.full(n, rep[0])
        wset = set(wanted)
        if BULK:
            remaining = self._decode_vector(buf, starts, lens, rep, wanted, res)
        else:
            remaining = np.arange(n)
        layouts = 0
        while remaining.size and layouts < _MAX_LAYOUTS:
            s = int(remaining[0])
            try:
                plan = self._plan(payloads[s], wset)
            except (_Malformed, _Unsupported) as err:
                res.failed += 1
                res.reason = res.reason or _why(err)
                remaining = remaining[1:]
                continue
            layouts += 1
            r = remaining
            match = (rep[r] == rep[s]) & (lens[r] >= plan.end)
            little = self.ros1 or rep[s] in (1, 7)
            bo = "<" if little else ">"
            for off, val in plan.guards:
                cand = r[match]
                got = _gather(buf, starts[cand], off, np.dtype(bo + "u4"))
                sub = np.zeros(r.size, dtype=bool)
                sub[np.flatnonzero(match)] = got == val
                match &= sub
            idx = r[match]
            res.mismatch += int(np.count_nonzero(lens[idx] - plan.end > 8))
            for w in wanted:
                leaf = plan.leaves.get(w)
                if leaf is None or leaf[1] is None:
                    continue
                prim, off = leaf[0], int(leaf[1])
                dt = np.dtype(bo + _PRIMS[prim][0])
                values[w][idx] = _gather(buf, starts[idx], off, dt)
                ok[w][idx] = True
            remaining = r[~match]
        for s in remaining.tolist():  # many layouts: message by message
            try:
                plan = self._plan(payloads[s], wset)
            except (_Malformed, _Unsupported) as err:
                res.failed += 1
                res.reason = res.reason or _why(err)
                continue
            little = self.ros1 or rep[s] in (1, 7)
            for w in wanted:
                leaf = plan.leaves.get(w)
                if leaf is None or leaf[1] is None:
                    continue
                prim, off = leaf[0], int(leaf[1])
                dt = np.dtype(("<" if little else ">") + _PRIMS[prim][0])
                values[w][s] = np.frombuffer(bytes(payloads[s]), dtype=dt, count=1, offset=off)[0]
                ok[w][s] = True
        return res

    def _decode_vector(
        self,
        buf: np.ndarray,
        starts: np.ndarray,
        lens: np.ndarray,
        rep: np.ndarray,
        wanted: list[str],
        res: _Decoded,
    ) -> np.ndarray:
        """Decode every message at once with :class:`_VecWalker`, one representation at a time;
        the indices of the messages left to the layout-by-layout path (those that are cut short,
        of an unknown representation, or of a type the vector walk does not handle)."""
        left = []
        reps = _distinct(rep)
        for r in reps:
            sub = np.arange(rep.size) if len(reps) == 1 else np.flatnonzero(rep == r)
            if self.ros1:
                little, maxalign = True, 1
            elif r in (0, 1, 6, 7):
                little, maxalign = r in (1, 7), 8 if r in (0, 1) else 4
            else:
                left.append(sub)
                continue
            w = _VecWalker(self.types, buf, starts[sub], lens[sub], self.ros1, little, maxalign)
            try:
                got = w.run(self.msgtype, set(wanted))
            except _Unsupported:
                left.append(sub)
                continue
            good = ~w.bad
            res.mismatch += int(np.count_nonzero((lens[sub] - w.end > 8) & good))
            bo = "<" if little else ">"
            for leaf in wanted:
                if leaf not in got:
                    continue
                prim, off, valid = got[leaf]
                m = good if valid is None else good & valid
                at = sub[m]
                o = off if np.isscalar(off) else off[m]
                res.values[leaf][at] = _gather(buf, starts[at], o, np.dtype(bo + _PRIMS[prim][0]))
                res.ok[leaf][at] = True
            left.append(sub[w.bad])
        return np.sort(np.concatenate(left)) if left else np.zeros(0, np.int64)


class _VecWalker:
    """The message walk of :class:`_Walker` done for many payloads at once: positions are int64
    arrays (one per payload, relative to its start; a plain int while no string or sequence has
    made them differ).  Lengths of strings and sequences are gathered from ``buf``; a payload
    whose reads run past its end is marked in ``bad`` (the caller decodes those one by one, to
    report them as the record walk does).  Sequences of structures raise :class:`_Unsupported`
    (their element counts differ per payload), and so does ``wstring``."""

    def __init__(
        self,
        types: Mapping[str, Any],
        buf: np.ndarray,
        starts: np.ndarray,
        lens: np.ndarray,
        ros1: bool,
        little: bool,
        maxalign: int,
    ) -> None:
        self.types = types
        self.buf = buf
        self.starts = starts
        self.lens = lens
        self.origin = 0 if ros1 else 4
        self.maxalign = 1 if ros1 else maxalign
        self.ros1 = ros1
        self.u32 = np.dtype("<u4" if little else ">u4")
        self.bad = np.zeros(starts.size, dtype=bool)
        self.end: Any = 0
        self.leaves: dict[str, tuple[str, Any, np.ndarray | None]] = {}
        self.wanted: set[str] = set()
        self.want_idx: dict[str, list[int]] = {}

    def run(self, tname: str, wanted: set[str]) -> dict[str, tuple[str, Any, np.ndarray | None]]:
        """{leaf: (primitive, offset int or int64 array, valid mask or None)} of ``wanted``."""
        self.wanted = wanted
        for w in wanted:
            for m in re.finditer(r"\[(\d+)\]", w):
                self.want_idx.setdefault(w[: m.start()], []).append(int(m.group(1)))
        end = self._walk(tname, "", self.origin)
        self.bad |= np.asarray(end) > self.lens
        self.end = end
        return self.leaves

    def _align(self, pos: Any, size: int) -> Any:
        a = min(size, self.maxalign)
        if a <= 1:
            return pos
        return self.origin + (pos - self.origin + a - 1) // a * a

    def _length(self, pos: Any) -> tuple[Any, np.ndarray]:
        p = self._align(pos, 4)
        p_arr = np.broadcast_to(np.asarray(p, dtype=np.int64), self.starts.shape)
        fits = p_arr + 4 <= self.lens
        self.bad |= ~fits
        n = np.zeros(self.starts.size, dtype=np.int64)
        at = np.flatnonzero(fits)
        if at.size:
            got = _rows(self.buf, self.starts[at] + p_arr[at], 4).view(self.u32).reshape(-1)
            n[at] = got
        n[self.bad] = 0  # keeps the positions of bad payloads finite
        return p + 4, n

    def _fields(self, tname: str) -> list[Any]:
        try:
            return list(self.types[tname][1])
        except KeyError:
            raise _Unsupported(f"no definition of message type {tname}") from None

    def _walk(self, tname: str, prefix: str, pos: Any) -> Any:
        fields = self._fields(tname)
        if not fields and not self.ros1:
            return pos + 1
        for fname, (kind, spec) in fields:
            pos = self._node(int(kind), spec, prefix + fname, pos)
        return pos

    def _node(self, kind: int, spec: Any, path: str, pos: Any) -> Any:
        if kind == _BASE:
            prim = spec[0]
            if prim == "string":
                p, n = self._length(pos)
                return p + n
            if prim not in _PRIMS:
                raise _Unsupported(f"primitive type {prim} is not handled in bulk")
            size = _PRIMS[prim][1]
            p = self._align(pos, size)
            if path in self.wanted:
                self.leaves[path] = (prim, p, None)
            return p + size
        if kind == _NAME:
            return self._walk(spec, path + ".", pos)
        sub, count = spec
        skind, sspec = int(sub[0]), sub[1]
        prim_elems = skind == _BASE and sspec[0] in _PRIMS
        if kind == _ARRAY:
            k = int(count)
            if prim_elems:
                size = _PRIMS[sspec[0]][1]
                p = self._align(pos, size) if k else pos
                for i in self.want_idx.get(path, ()):
                    if i < k:
                        self.leaves[f"{path}[{i}]"] = (sspec[0], p + i * size, None)
                return p + k * size
            for i in range(k):
                pos = self._node(skind, sspec, f"{path}[{i}]", pos)
            return pos
        if kind == _SEQUENCE and prim_elems:
            size = _PRIMS[sspec[0]][1]
            p, cnt = self._length(pos)
            p = np.where(cnt > 0, self._align(p, size), p)
            for i in self.want_idx.get(path, ()):
                self.leaves[f"{path}[{i}]"] = (sspec[0], p + i * size, cnt > i)
            return p + cnt * size
        raise _Unsupported("sequences of structures are not decoded in bulk")


def _why(err: Exception) -> str:
    return str(err) if isinstance(err, _Unsupported) else "payload shorter than its type"


def _gather(buf: np.ndarray, starts: np.ndarray, off: Any, dtype: np.dtype) -> np.ndarray:
    """Values of ``dtype`` at ``starts + off`` of ``buf`` (uint8), as float64 (uint32 kept)."""
    size = dtype.itemsize
    if starts.size == 0:
        return np.zeros(0)
    raw = _rows(buf, starts + off, size)
    vals = raw.view(dtype).reshape(-1)
    return vals if dtype.kind == "u" and size == 4 else vals.astype(np.float64)


def _rows(buf: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    """The ``width`` bytes at each of ``starts`` of ``buf`` (uint8), as a (len(starts), width)
    array (rows of a sliding-window view: one gather, no index matrix)."""
    if width == 0:
        return np.zeros((starts.size, 0), np.uint8)
    win = np.lib.stride_tricks.sliding_window_view(buf, width)
    return win[starts]


def _distinct(a: np.ndarray) -> list[Any]:
    """The distinct values of ``a`` in increasing order (cheap when there is only one)."""
    if a.size == 0:
        return []
    if (a == a[0]).all():
        return [a[0].item()]
    if a.dtype.kind in "iu":
        lo, hi = int(a.min()), int(a.max())
        if hi - lo < 1 << 16:  # small integer range: counting beats hashing
            return (np.flatnonzero(np.bincount((a - lo).astype(np.int64))) + lo).tolist()
    return list(np.unique(a).tolist())


def _u32_at(buf: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Little-endian uint32 at each of ``starts`` of ``buf``, as int64."""
    return _rows(buf, starts, 4).view("<u4").reshape(-1).astype(np.int64)


def _flatten_json(obj: Any, prefix: str, out: dict[str, float], cap: int | None) -> None:
    if isinstance(obj, bool):
        out[prefix] = float(obj)
    elif isinstance(obj, (int, float)):
        out[prefix] = float(obj)
    elif isinstance(obj, dict):
        for k, v in obj.items():
            _flatten_json(v, f"{prefix}.{k}" if prefix else str(k), out, cap)
    elif isinstance(obj, list):
        for i, v in enumerate(obj if cap is None else obj[:cap]):
            _flatten_json(v, f"{prefix}[{i}]", out, cap)


class _JsonDecoder(_Decoder):
    """JSON-encoded channels: every numeric leaf of the object is a field."""

    kind = "json"

    def __init__(self) -> None:
        self._single: bool | None = None

    def leaves(self, sample: bytes | None) -> dict[str, str]:
        if sample is None:
            return {}
        out: dict[str, float] = {}
        try:
            _flatten_json(json.loads(sample), "", out, _LIST_CAP)
        except (ValueError, UnicodeDecodeError):
            return {}
        self._single = len(out) == 1
        return {k: "json number" for k in out}

    def single(self) -> bool:
        return bool(self._single)

    def decode(self, payloads: Any, wanted: list[str]) -> _Decoded:
        def flatten(p: Any, flat: dict[str, float]) -> None:
            _flatten_json(json.loads(p), "", flat, None)

        return _decode_each(
            payloads,
            wanted,
            flatten,
            (ValueError, UnicodeDecodeError, RecursionError),
            lambda err: "not valid JSON",
        )


# -- protobuf (wire format and FileDescriptorSet, without the protobuf package) ---------------

_PB_VARINT_TYPES = {3: "int64", 4: "uint64", 5: "int32", 8: "bool", 13: "uint32", 14: "enum"}
_PB_ZIGZAG = {17: "sint32", 18: "sint64"}
_PB_FIXED64 = {1: "double", 6: "fixed64", 16: "sfixed64"}
_PB_FIXED32 = {2: "float", 7: "fixed32", 15: "sfixed32"}
_PB_NAMES = {**_PB_VARINT_TYPES, **_PB_ZIGZAG, **_PB_FIXED64, **_PB_FIXED32}
_PB_STRUCT = {1: "<d", 6: "<Q", 16: "<q", 2: "<f", 7: "<I", 15: "<i"}


def _pb_varint(buf: bytes, pos: int) -> tuple[int, int]:
    shift = result = 0
    while True:
        if pos >= len(buf) or shift > 70:
            raise _Malformed
        b = buf[pos]
        pos += 1
        result |= (b & 0x7F) << shift
        if not b & 0x80:
            return result, pos
        shift += 7


def _pb_fields(buf: bytes) -> Iterable[tuple[int, int, Any]]:
    """(field number, wire type, value) of one serialized message (value bytes for LEN)."""
    pos = 0
    n = len(buf)
    v: Any
    while pos < n:
        key, pos = _pb_varint(buf, pos)
        num, wt = key >> 3, key & 7
        if wt == 0:
            v, pos = _pb_varint(buf, pos)
        elif wt == 1:
            if pos + 8 > n:
                raise _Malformed
            v, pos = buf[pos : pos + 8], pos + 8
        elif wt == 2:
            ln, pos = _pb_varint(buf, pos)
            if pos + ln > n:
                raise _Malformed
            v, pos = buf[pos : pos + ln], pos + ln
        elif wt == 5:
            if pos + 4 > n:
                raise _Malformed
            v, pos = buf[pos : pos + 4], pos + 4
        else:
            raise _Unsupported(f"protobuf wire type {wt} is not supported")
        yield num, wt, v


@dataclass
class _PbField:
    name: str
    number: int
    type: int  # FieldDescriptorProto.Type
    repeated: bool
    type_name: str


def _pb_descriptors(fds: bytes) -> dict[str, dict[int, _PbField]]:
    """Message types of a FileDescriptorSet: full name -> {field number: field}."""
    out: dict[str, dict[int, _PbField]] = {}

    def message(buf: bytes, scope: str) -> None:
        name = ""
        fields: list[_PbField] = []
        nested: list[bytes] = []
        for num, _wt, v in _pb_fields(buf):
            if num == 1:
                name = bytes(v).decode()
            elif num == 2:
                f = _PbField("", 0, 0, False, "")
                for fnum, _fwt, fv in _pb_fields(v):
                    if fnum == 1:
                        f.name = bytes(fv).decode()
                    elif fnum == 3:
                        f.number = fv
                    elif fnum == 4:
                        f.repeated = fv == 3
                    elif fnum == 5:
                        f.type = fv
                    elif fnum == 6:
                        f.type_name = bytes(fv).decode().lstrip(".")
                fields.append(f)
            elif num == 3:
                nested.append(v)
        full = f"{scope}.{name}" if scope else name
        out[full] = {f.number: f for f in fields}
        for nb in nested:
            message(nb, full)

    for num, _wt, fbytes in _pb_fields(fds):
        if num != 1:
            continue
        package = ""
        msgs: list[bytes] = []
        for fnum, _fwt, fv in _pb_fields(fbytes):
            if fnum == 2:
                package = bytes(fv).decode()
            elif fnum == 4:
                msgs.append(fv)
        for m in msgs:
            message(m, package)
    return out


class _ProtobufDecoder(_Decoder):
    """protobuf channels, from the FileDescriptorSet in the MCAP schema."""

    kind = "protobuf"

    def __init__(self, msgtype: str, schema: bytes) -> None:
        try:
            self.types = _pb_descriptors(schema)
        except (_Malformed, _Unsupported, UnicodeDecodeError) as err:
            raise _Unsupported("the protobuf schema is not a valid FileDescriptorSet") from err
        if msgtype not in self.types:
            raise _Unsupported(f"the protobuf schema does not define {msgtype}")
        self.msgtype = msgtype
        self._static: dict[str, str] = {}
        self._static_leaves(msgtype, "", self._static, 0)

    def _static_leaves(self, t: str, prefix: str, out: dict[str, str], depth: int) -> None:
        if depth > 16:
            return
        for f in self.types.get(t, {}).values():
            path = prefix + f.name
            if f.type == 11 and not f.repeated:
                self._static_leaves(f.type_name, path + ".", out, depth + 1)
            elif f.type in _PB_NAMES and not f.repeated:
                out[path] = _PB_NAMES[f.type]

    def single(self) -> bool:
        return len(self._static) == 1

    def leaves(self, sample: bytes | None) -> dict[str, str]:
        if sample is None:
            return dict(self._static)
        out: dict[str, float] = {}
        try:
            self._flat(sample, self.msgtype, "", out, _LIST_CAP)
        except (_Malformed, _Unsupported):
            return dict(self._static)
        types: dict[str, str] = dict(self._static)
        for k in out:
            types.setdefault(k, "protobuf number")
        return types

    def _flat(
        self, buf: bytes, t: str, prefix: str, out: dict[str, float], cap: int | None
    ) -> None:
        fields = self.types.get(t, {})
        counts: dict[int, int] = {}
        for f in fields.values():  # proto3: absent scalars are zero
            if f.type in _PB_NAMES and not f.repeated:
                out.setdefault(prefix + f.name, 0.0)
        for num, wt, v in _pb_fields(buf):
            fd = fields.get(num)
            if fd is None:
                continue
            f = fd
            path = prefix + f.name
            if f.type == 11:
                if f.repeated:
                    i = counts.get(num, 0)
                    counts[num] = i + 1
                    if cap is None or i < cap:
                        self._flat(v, f.type_name, f"{path}[{i}].", out, cap)
                else:
                    self._flat(v, f.type_name, path + ".", out, cap)
                continue
            if f.type not in _PB_NAMES:
                continue
            vals = self._scalars(f.type, wt, v)
            if f.repeated:
                i = counts.get(num, 0)
                for x in vals:
                    if cap is None or i < cap:
                        out[f"{path}[{i}]"] = x
                    i += 1
                counts[num] = i
            elif vals:
                out[path] = vals[-1]

    @staticmethod
    def _scalars(ftype: int, wt: int, v: Any) -> list[float]:
        if wt == 2:  # packed
            vals: list[float] = []
            buf = bytes(v)
            pos = 0
            if ftype in _PB_STRUCT:
                st = struct.Struct(_PB_STRUCT[ftype])
                return [float(x[0]) for x in st.iter_unpack(buf[: len(buf) // st.size * st.size])]
            while pos < len(buf):
                x, pos = _pb_varint(buf, pos)
                vals.append(_PbVarint(ftype, x))
            return vals
        if wt == 0:
            return [_PbVarint(ftype, v)]
        if ftype in _PB_STRUCT:
            st = struct.Struct(_PB_STRUCT[ftype])
            b = bytes(v)
            if len(b) != st.size:
                raise _Malformed(f"a {st.size}-byte field holds {len(b)} bytes")
            return [float(st.unpack(b)[0])]
        return []

    def decode(self, payloads: Any, wanted: list[str]) -> _Decoded:
        def flatten(p: Any, flat: dict[str, float]) -> None:
            self._flat(p, self.msgtype, "", flat, None)

        return _decode_each(
            payloads, wanted, flatten, (_Malformed, _Unsupported, RecursionError), _why
        )


def _PbVarint(ftype: int, x: int) -> float:  # noqa: N802 - reads like a conversion
    if ftype in (17, 18):
        return float((x >> 1) ^ -(x & 1))
    if ftype in (3, 5, 14) and x >= 1 << 63:
        return float(x - (1 << 64))
    return float(x)


_DECODER_CACHE: dict[tuple[str, str, str, bytes], _Decoder] = {}


def make_decoder(encoding: str, msgtype: str, schema_encoding: str, schema: bytes) -> _Decoder:
    """The decoder of one channel/connection.

    Raises
    ------
    _Unsupported
        With the reason (unknown encoding, missing definition ...).
    """
    key = (encoding, msgtype, schema_encoding, bytes(schema))
    dec = _DECODER_CACHE.get(key)
    if dec is not None:
        return dec
    if encoding in ("cdr", "ros1"):
        try:
            text = bytes(schema).decode("utf-8")
        except UnicodeDecodeError:
            raise _Unsupported("the message definition is not UTF-8 text") from None
        try:
            types = _parse_definitions(msgtype, schema_encoding, text)
        except Exception as err:  # rosbags' parser errors
            msg = str(err).splitlines()[0] if str(err) else type(err).__name__
            raise _Unsupported(f"cannot parse the message definition of {msgtype} ({msg})") from err
        dec = _RosDecoder(msgtype, types, ros1=encoding == "ros1")
    elif encoding == "json":
        dec = _JsonDecoder()
    elif encoding == "protobuf":
        dec = _ProtobufDecoder(msgtype, bytes(schema))
    else:
        raise _Unsupported(
            f"message encoding {encoding!r} cannot be decoded (relayid reads cdr, ros1, json and"
            " protobuf)"
        )
    _DECODER_CACHE[key] = dec
    return dec


# ---------------------------------------------------------------------------------------------
# container-independent part: streams of raw messages -> signals, summaries
# ---------------------------------------------------------------------------------------------


class Packed:
    """The payloads of one stream as one byte buffer: message ``i`` is
    ``buf[starts[i] : starts[i] + lens[i]]``.  A read-only sequence of ``bytes`` for the code that
    looks at single messages; the decoders use the arrays directly."""

    __slots__ = ("buf", "starts", "lens")

    def __init__(self, buf: np.ndarray, starts: np.ndarray, lens: np.ndarray) -> None:
        self.buf = buf
        self.starts = starts
        self.lens = lens

    def __len__(self) -> int:
        return int(self.starts.size)

    def __getitem__(self, i: int) -> bytes:
        s = int(self.starts[i])
        return self.buf[s : s + int(self.lens[i])].tobytes()

    def __iter__(self) -> Any:
        return (self[i] for i in range(len(self)))


@dataclass
class _Block:
    """Messages of one stream found in bulk in one buffer (a chunk): log times, and when the
    payloads are kept, their offsets and lengths in ``blob``."""

    times: np.ndarray  # int64 [ns]
    blob: Any = None
    starts: np.ndarray | None = None
    lens: np.ndarray | None = None


@dataclass
class Stream:
    """The raw messages of one channel (MCAP), connection (ROS 1) or topic of one storage file.

    While a container is scanned, messages are either appended one by one to ``times`` and
    ``payloads`` (lists) or added in bulk with :meth:`add_block`; :func:`finish_streams` then
    turns a stream with blocks into an int64 ``times`` array and a :class:`Packed`
    ``payloads``, in file order."""

    topic: str
    msgtype: str
    encoding: str
    schema_encoding: str
    schema: bytes
    times: Any = field(default_factory=list)  # log time [ns]: list[int], or int64 array
    payloads: Any = None  # list of bytes-like, Packed, or None when not kept
    first: bytes | None = None
    count: int = 0  # messages seen (also when payloads are not kept)
    blocks: list[_Block] = field(default_factory=list)

    def add_block(self, times: np.ndarray, blob: Any, starts: np.ndarray, lens: np.ndarray) -> None:
        """Messages found in bulk in ``blob`` (kept only when the stream keeps payloads)."""
        self._flush()
        if self.payloads is not None:
            self.blocks.append(_Block(times, blob, starts, lens))
        else:
            self.blocks.append(_Block(times))
        self.count += int(times.size)

    def _flush(self) -> None:
        """Messages appended one by one so far become a block (keeps the file order)."""
        if not len(self.times):
            return
        t = ns_array(self.times)
        if self.payloads is not None:
            p = list(self.payloads)
            lens = np.fromiter(map(len, p), dtype=np.int64, count=len(p))
            starts = np.zeros(len(p), dtype=np.int64)
            np.cumsum(lens[:-1], out=starts[1:])
            self.blocks.append(_Block(t, b"".join(p), starts, lens))
            self.payloads = []
        else:
            self.blocks.append(_Block(t))
        self.times = []


def finish_streams(streams: Iterable[Stream]) -> None:
    """Merge the blocks of every stream that has some (see :class:`Stream`).  The buffers that
    hold kept payloads are joined once for all streams (no copy when there is only one)."""
    streams = [s for s in streams if s.blocks]
    for s in streams:
        s._flush()
    blobs: dict[int, Any] = {}
    for s in streams:
        for b in s.blocks:
            if b.blob is not None:
                blobs.setdefault(id(b.blob), b.blob)
    base: dict[int, int] = {}
    pos = 0
    for k, b in blobs.items():
        base[k] = pos
        pos += len(b)
    if len(blobs) == 1:
        joined = next(iter(blobs.values()))
    else:
        joined = b"".join(blobs.values())
    buf = np.frombuffer(joined, dtype=np.uint8) if blobs else np.zeros(0, np.uint8)
    for s in streams:
        blocks, s.blocks = s.blocks, []
        s.times = np.concatenate([b.times for b in blocks]).astype(np.int64, copy=False)
        if s.payloads is not None:
            starts = [b.starts + base[id(b.blob)] for b in blocks if b.starts is not None]
            lens = [b.lens for b in blocks if b.lens is not None]
            s.payloads = Packed(
                buf,
                np.concatenate(starts).astype(np.int64, copy=False),
                np.concatenate(lens).astype(np.int64, copy=False),
            )


@dataclass
class Scan:
    """What a container pass found."""

    streams: list[Stream]
    expected: dict[str, int] | None  # topic -> message count from the file's metadata
    warnings: list[Warning_] = field(default_factory=list)
    truncated: bool = False
    details: dict[str, Any] = field(default_factory=dict)


@dataclass
class _TopicInfo:
    topic: str
    msgtype: str
    decoders: list[tuple[Stream, _Decoder]]
    leaves: dict[str, str]  # path -> type
    single: bool
    error: str | None = None

    def name(self, leaf: str) -> str:
        return self.topic if self.single else f"{self.topic}.{leaf}"


def _sample(s: Stream) -> bytes | None:
    if s.first is not None:
        return s.first
    return bytes(s.payloads[0]) if s.payloads else None


def _topics(streams: list[Stream]) -> dict[str, _TopicInfo]:
    out: dict[str, _TopicInfo] = {}
    for s in streams:
        info = out.get(s.topic)
        if info is None:
            info = out[s.topic] = _TopicInfo(s.topic, s.msgtype, [], {}, False)
        try:
            dec = make_decoder(s.encoding, s.msgtype, s.schema_encoding, s.schema)
        except _Unsupported as err:
            if not info.decoders:
                info.error = info.error or f"topic {s.topic} ({s.msgtype}): {err}"
            continue
        first = not info.decoders
        info.decoders.append((s, dec))
        info.error = None
        for k, v in dec.leaves(_sample(s)).items():
            info.leaves.setdefault(k, v)
        if first:
            info.single = dec.single()
    for info in out.values():
        if info.single and len(info.leaves) != 1:
            info.single = False
    return out


def _name_map(topics: Mapping[str, _TopicInfo]) -> tuple[dict[str, tuple[str, str]], list[str]]:
    """{signal name or alias: (topic, leaf)} and the canonical names in file order."""
    names: dict[str, tuple[str, str]] = {}
    canonical: list[str] = []
    for info in topics.values():
        for leaf in info.leaves:
            n = info.name(leaf)
            names[n] = (info.topic, leaf)
            canonical.append(n)
            names.setdefault(f"{info.topic}.{leaf}", (info.topic, leaf))
    return names, canonical


def _lookup(
    name: str, names: Mapping[str, tuple[str, str]], topics: Mapping[str, _TopicInfo], path: str
) -> tuple[str, str]:
    if name in names:
        return names[name]
    # a topic with an unreadable encoding, or a topic without numeric field
    best = max((t for t in topics if name == t or name.startswith(t + ".")), key=len, default=None)
    if best is not None:
        info = topics[best]
        if info.error:
            raise ReaderError(f"{path}: {info.error}")
        if name != best and "[" in name:  # sequence element not in the first message
            return best, name[len(best) + 1 :]
        if not info.leaves:
            raise SignalNotFoundError(
                f"{path}: topic {best} ({info.msgtype}) has no numeric field; numeric signals:"
                f" {_short([n for n in names if n in _canon(topics)])}"
            )
    raise SignalNotFoundError(f"{path}: no signal {name!r}; it has: {_short(list(_canon(topics)))}")


def _canon(topics: Mapping[str, _TopicInfo]) -> list[str]:
    return [info.name(leaf) for info in topics.values() for leaf in info.leaves]


def _short(names: list[str], limit: int = 20) -> str:
    if not names:
        return "none"
    s = ", ".join(names[:limit])
    return s + (f", ... ({len(names)} in all)" if len(names) > limit else "")


def _no_signals_error(path: str, topics: Mapping[str, _TopicInfo]) -> ReaderError | None:
    """The error to raise when the file offers no numeric signal at all."""
    if any(info.leaves for info in topics.values()):
        return None
    errs = [info.error for info in topics.values() if info.error]
    if errs:
        more = f" (and {len(errs) - 1} more topics)" if len(errs) > 1 else ""
        return ReaderError(f"{path}: {errs[0]}{more}")
    if not topics:
        return ReaderError(f"{path}: the recording has no topics")
    listing = ", ".join(f"{t} ({i.msgtype})" for t, i in topics.items())
    return SignalNotFoundError(f"{path}: no topic has a numeric field ({listing})")


def ns_array(times: Any) -> np.ndarray:
    """Log times [ns] as int64.  A uint64 time beyond int64 (a damaged record) becomes -1,
    which :func:`plausible_stamps` drops."""
    if isinstance(times, np.ndarray) and times.dtype == np.int64:
        return times
    try:
        return np.asarray(times, dtype=np.int64)
    except OverflowError:
        a = np.asarray(times, dtype=np.uint64)
        out = a.astype(np.int64)
        out[a > np.uint64(np.iinfo(np.int64).max)] = -1
        return out


def plausible_stamps(
    times: Mapping[str, np.ndarray], path: str
) -> tuple[dict[str, np.ndarray], list[Warning_]]:
    """Per signal, the mask of the stamps [ns] that belong to the recording, and a warning for
    each signal that had others: negative stamps, and stamps far outside the recording
    (:func:`relayid.screen.stray_masks`: a log time of 0 or of 2262, a flipped bit), which
    would move the epoch and stretch the time base by years."""
    from ..screen import stray_masks

    keys = list(times)
    arrs = [np.asarray(times[k]) for k in keys]
    ok = [a >= 0 for a in arrs]
    ref = min((float(np.min(a[m])) for a, m in zip(arrs, ok, strict=True) if m.any()), default=0)
    secs = [
        np.where(m, (a.astype(np.float64) - ref) / 1e9, np.nan)
        for a, m in zip(arrs, ok, strict=True)
    ]
    masks = {k: m & s for k, m, s in zip(keys, ok, stray_masks(secs), strict=True)}
    warns = []
    for k, a in zip(keys, arrs, strict=True):
        bad = a[~masks[k]]
        if bad.size:
            ex = ", ".join(_stamp_text(int(x)) for x in bad[:3])
            warns.append(
                Warning_(
                    "implausible-times",
                    f"{path}: {k}: dropped {bad.size} of {a.size} message(s) stamped far "
                    f"outside the recording ({ex}{', ...' if bad.size > 3 else ''}); they "
                    "would have moved its start",
                )
            )
    return masks, warns


def _stamp_text(ns: int) -> str:
    try:
        return _to_datetime(ns).isoformat()
    except (OverflowError, ValueError):
        return f"{ns} ns"


def _epoch_ns(t0: int) -> int:
    return t0 - t0 % 1000  # microseconds, so that the datetime epoch is exact


def _to_datetime(ns: int) -> _dt.datetime:
    return _dt.datetime(1970, 1, 1, tzinfo=_dt.timezone.utc) + _dt.timedelta(
        microseconds=ns // 1000
    )


def _decode_topic(
    info: _TopicInfo, leaves: list[str], time_source: str, path: str
) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], int, int, str]:
    """{leaf: (t_ns int64, values)} sorted by time, messages read, undecodable, reason."""
    parts: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {leaf: [] for leaf in leaves}
    total = failed = mismatch = 0
    reason = ""
    for s, dec in info.decoders:
        payloads = s.payloads or []
        total += len(payloads)
        wanted = list(leaves)
        hdr = None
        if time_source == "header":
            hdr = dec.header_paths(_sample(s))
            if hdr is None:
                raise ReaderError(
                    f"{path}: topic {info.topic} ({info.msgtype}) has no header.stamp;"
                    " use the log time (--time-source log)"
                )
            wanted += [h for h in hdr if h not in wanted]
        res = dec.decode(payloads, wanted)
        failed += res.failed
        reason = reason or res.reason
        mismatch += res.mismatch
        if hdr is not None:
            hok = res.ok[hdr[0]] & res.ok[hdr[1]]
            sec = np.where(hok, res.values[hdr[0]], 0).astype(np.int64)
            t = sec * 1_000_000_000 + np.where(hok, res.values[hdr[1]], 0).astype(np.int64)
        else:
            hok = np.ones(len(payloads), dtype=bool)
            t = ns_array(s.times)
        for leaf in leaves:
            m = res.ok[leaf] & hok
            parts[leaf].append((t[m], res.values[leaf][m]))
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for leaf, lst in parts.items():
        if lst:
            t = np.concatenate([a for a, _ in lst])
            v = np.concatenate([b for _, b in lst])
        else:
            t, v = np.zeros(0, np.int64), np.zeros(0)
        if t.size > 1 and np.any(t[1:] < t[:-1]):
            order = np.argsort(t, kind="stable")
            t, v = t[order], v[order]
        out[leaf] = (t, v.astype(np.float64))
    if mismatch:
        reason = (reason + "; " if reason else "") + (
            f"{mismatch} messages are longer than the message definition in the file says, so the"
            " definition may not be the one they were written with"
        )
    return out, total, failed, reason


def _completeness(
    scan: Scan, topics: Iterable[str], counts: Mapping[str, int], path: str
) -> list[Warning_]:
    warns: list[Warning_] = []
    for topic in topics:
        n = counts.get(topic, 0)
        exp = scan.expected.get(topic) if scan.expected is not None else None
        if exp is not None and n < exp:
            warns.append(
                Warning_(
                    "missing-messages",
                    f"{path}: read {n} of the {exp} messages on {topic} that the file's metadata"
                    " counts",
                )
            )
    return warns


def build_recording(
    path: str,
    fmt: str,
    roles: Mapping[str, str | None],
    opts: Any,
    catalog: Callable[[], Scan],
    load: Callable[[set[str]], Scan],
) -> Recording:
    """Shared ``read``: names from ``catalog()``, payloads of the needed topics from ``load``."""
    from .roles import resolve_roles

    time_source = getattr(opts, "time_source", "log") or "log"
    if time_source not in ("log", "header"):
        raise ReaderError(f"{path}: time source must be 'log' or 'header', not {time_source!r}")
    sha = BackgroundHash(path)  # hashed while the container is read
    cat = catalog()
    topics = _topics(cat.streams)
    names, canonical = _name_map(topics)
    given = {r: n for r, n in roles.items() if n is not None}
    cut = f"{path}: the file is truncated and holds no complete message of %s before the damage"
    if roles.get("u") is None or roles.get("y") is None:
        err = _no_signals_error(path, topics)
        if err is not None:
            if cat.truncated:
                raise TruncatedFileError(cut % "any numeric signal") from err
            raise err
    targets: dict[str, tuple[str, str]] = {}
    for role, name in given.items():
        try:
            targets[role] = _lookup(name, names, topics, path)
        except SignalNotFoundError as err:
            if cat.truncated:
                raise TruncatedFileError(cut % repr(name)) from err
            raise
    canon_roles = {
        r: (topics[targets[r][0]].name(targets[r][1]) if r in targets else None) for r in roles
    }
    avail = list(canonical) + [
        topics[t].name(leaf) for t, leaf in targets.values() if topics[t].name(leaf) not in names
    ]
    picked, notes = resolve_roles(avail, canon_roles, path=path)
    for role, name in picked.items():
        if role not in targets:
            targets[role] = names[name]
    need = {t for t, _ in targets.values()}
    scan = load(need)
    loaded = _topics([s for s in scan.streams if s.topic in need])
    warns = list(scan.warnings)
    warns += [Warning_("signals-picked", n) for n in notes]
    decoded: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
    counts: dict[str, int] = {}
    for topic in sorted(need):
        info = loaded.get(topic)
        if info is None or not info.decoders:
            if info is not None and info.error:
                raise ReaderError(f"{path}: {info.error}")
            raise ReaderError(f"{path}: no messages on topic {topic}")
        leaves = sorted({leaf for t, leaf in targets.values() if t == topic})
        decoded[topic], counts[topic], failed, reason = _decode_topic(
            info, leaves, time_source, path
        )
        if reason and not failed:
            warns.append(Warning_("definition-mismatch", f"{path}: {topic}: {reason}"))
        if failed:
            warns.append(
                Warning_(
                    "undecodable-messages",
                    f"{path}: {failed} of {counts[topic]} messages on {topic} could not be decoded"
                    f" ({reason})",
                )
            )
        for leaf in leaves:
            got = decoded[topic][leaf][0].size
            if got < counts[topic] - failed:
                warns.append(
                    Warning_(
                        "missing-values",
                        f"{path}: {topic}.{leaf} is absent from {counts[topic] - failed - got}"
                        f" of {counts[topic]} messages",
                    )
                )
    warns += _completeness(scan, sorted(need), counts, path)
    keys = {role: f"{topic}.{leaf}" if leaf else topic for role, (topic, leaf) in targets.items()}
    masks, stamp_warns = plausible_stamps(
        {keys[r]: decoded[tp][lf][0] for r, (tp, lf) in targets.items()}, path
    )
    warns += stamp_warns
    for role, (topic, leaf) in targets.items():
        t, v = decoded[topic][leaf]
        m = masks[keys[role]]
        finite = np.isfinite(v)
        if not finite.all():  # a damaged payload decodes to NaN or inf
            n_bad = int(np.count_nonzero(~finite & m))
            warns.append(
                Warning_(
                    "bad-values-dropped",
                    f"{path}: {keys[role]}: dropped {n_bad} of {v.size} values that are not "
                    "finite numbers (NaN or inf)",
                )
            )
            m = m & finite
        if not m.all():
            decoded[topic][leaf] = (t[m], v[m])
    firsts = []
    for topic, leaf in targets.values():
        t, _v = decoded[topic][leaf]
        if t.size == 0:
            if scan.truncated:
                raise TruncatedFileError(cut % repr(topics[topic].name(leaf)))
            raise ReaderError(f"{path}: signal {topics[topic].name(leaf)} has no samples")
        firsts.append(int(t[0]))
    epoch = _epoch_ns(min(firsts))
    signals: dict[str, Signal] = {}
    for role in ("u", "y", "sp"):
        if role not in targets:
            continue
        topic, leaf = targets[role]
        t, v = decoded[topic][leaf]
        signals[role] = Signal(
            handover((t - epoch) / 1e9),
            handover(v),
            topics[topic].name(leaf),
            None,
            "step" if role == "u" else "linear",
        )
    details = dict(scan.details)
    details["message_counts"] = counts
    if scan.expected is not None:
        details["expected_counts"] = {t: scan.expected.get(t) for t in sorted(need)}
    details["time_source"] = time_source
    source = SourceInfo(
        path=path,
        format=fmt,
        sha256=sha.result(),
        names={r: s.name for r, s in signals.items()},
        details=details,
    )
    return Recording(signals, source, _to_datetime(epoch), tuple(_dedupe(warns)))


def _dedupe(warns: list[Warning_]) -> list[Warning_]:
    return list(dict.fromkeys(warns))


def build_summaries(path: str, opts: Any, scan: Scan) -> list[Any]:
    """Shared ``list_signals`` from a scan that kept the first payload of every stream (and all
    payloads when ``opts.time_source == "header"``)."""
    from . import SignalSummary

    time_source = getattr(opts, "time_source", "log") or "log"
    topics = _topics(scan.streams)
    err = _no_signals_error(path, topics)
    if err is not None and any(info.error for info in topics.values()):
        raise err
    times: dict[str, np.ndarray] = {}
    for topic, info in topics.items():
        if not info.leaves:
            continue
        if time_source == "header":
            if not any(d.header_paths(_sample(s)) for s, d in info.decoders):
                continue
            leaf = next(iter(info.leaves))
            dec, _n, _f, _r = _decode_topic(info, [leaf], "header", path)
            times[topic] = dec[leaf][0]
        else:
            arrs = [ns_array(s.times) for s, _d in info.decoders]
            t = np.concatenate(arrs) if arrs else np.zeros(0, np.int64)
            times[topic] = np.sort(t, kind="stable")
    masks, _w = plausible_stamps(times, path)
    times = {k: t[masks[k]] for k, t in times.items()}
    starts = [int(t[0]) for t in times.values() if t.size]
    epoch = _epoch_ns(min(starts)) if starts else 0
    out = []
    for topic, info in topics.items():
        if topic not in times:
            continue
        t = times[topic]
        ts = (t - epoch) / 1e9
        med = float(np.median(np.diff(ts))) if ts.size > 1 else None
        for leaf, typ in info.leaves.items():
            out.append(
                SignalSummary(
                    name=info.name(leaf),
                    type=typ,
                    count=int(t.size),
                    first_s=float(ts[0]) if ts.size else None,
                    last_s=float(ts[-1]) if ts.size else None,
                    median_interval_s=med,
                    first_time=_to_datetime(int(t[0])).isoformat() if t.size else None,
                )
            )
    return out


# ---------------------------------------------------------------------------------------------
# the MCAP container
# ---------------------------------------------------------------------------------------------

_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_MSG = struct.Struct("<HIQ")
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 1, 2, 3, 4, 5, 6
_OP_MESSAGE_INDEX, _OP_STATISTICS, _OP_DATA_END = 0x07, 0x0B, 0x0F
_MAX_GAPS = 64  # non-message stretches of a chunk walked one record at a time in the bulk path


def _str(buf: Any, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    if pos + n > len(buf):
        raise _Malformed
    return bytes(buf[pos : pos + n]).decode("utf-8", "replace"), pos + n


def sniff(path: str) -> bool:
    """True when ``path`` is a file starting with the MCAP magic."""
    try:
        if not os.path.isfile(path):
            return False
        with open(path, "rb") as f:
            return f.read(8) == MCAP_MAGIC
    except OSError:
        return False


def _load_bytes(path: str) -> bytes:
    data = read_bytes(path)
    if data[:8] != MCAP_MAGIC:
        raise ReaderError(f"{path}: not an MCAP file (no MCAP magic at the start)")
    return data


class _McapState:
    def __init__(self, keep: set[str] | None, keep_first: bool) -> None:
        self.keep = keep
        self.keep_first = keep_first
        self.schemas: dict[int, tuple[str, str, bytes]] = {}
        self.channels: dict[int, Stream] = {}
        self.stats: dict[int, int] | None = None
        self.warnings: list[Warning_] = []
        self.orphans = 0
        self.footer_end: int | None = None  # where the footer record ends
        self.chunks = 0
        self.bad_chunks = 0

    def schema(self, buf: Any, pos: int) -> None:
        (sid,) = _U16.unpack_from(buf, pos)
        name, pos = _str(buf, pos + 2)
        enc, pos = _str(buf, pos)
        (n,) = _U32.unpack_from(buf, pos)
        self.schemas[sid] = (name, enc, bytes(buf[pos + 4 : pos + 4 + n]))

    def channel(self, buf: Any, pos: int) -> None:
        cid, sid = struct.unpack_from("<HH", buf, pos)
        topic, pos = _str(buf, pos + 4)
        enc, pos = _str(buf, pos)
        if cid in self.channels:
            return
        name, senc, data = self.schemas.get(sid, ("", "", b""))
        s = Stream(topic, name, enc, senc, data)
        if self.keep is None or topic in self.keep:
            s.payloads = []
        self.channels[cid] = s

    def statistics(self, buf: Any, pos: int) -> None:
        (n,) = _U32.unpack_from(buf, pos + 42)
        p = pos + 46
        counts: dict[int, int] = {}
        for _ in range(n // 10):
            cid, c = struct.unpack_from("<HQ", buf, p)
            counts[cid] = c
            p += 10
        self.stats = counts


def _scan_records(
    st: _McapState, buf: Any, pos: int, end: int, *, top: bool, path: str
) -> tuple[bool, bool]:
    """Walk records in ``buf[pos:end]``; return (footer seen, truncated)."""
    channels = st.channels
    u64 = _U64.unpack_from
    msg = _MSG.unpack_from
    while pos < end:
        if pos + 9 > end:
            return False, True
        op = buf[pos]
        (ln,) = u64(buf, pos + 1)
        body = pos + 9
        nxt = body + ln
        if nxt > end:
            return False, True
        if op == _OP_MESSAGE:
            cid, _seq, lt = msg(buf, body)
            ch = channels.get(cid)
            if ch is None:
                st.orphans += 1
            else:
                ch.count += 1
                ch.times.append(lt)
                if ch.payloads is not None:
                    ch.payloads.append(buf[body + 22 : nxt])
                elif ch.first is None and st.keep_first:
                    ch.first = bytes(buf[body + 22 : nxt])
        elif op == _OP_CHUNK:
            index = None
            if top:  # the message indexes that follow the chunk
                index, after = _message_indexes(buf, nxt, end)
            _chunk(st, buf, body, nxt, path, index)
            if index is not None:
                nxt = after
        elif op == _OP_SCHEMA:
            st.schema(buf, body)
        elif op == _OP_CHANNEL:
            st.channel(buf, body)
        elif op == _OP_STATISTICS and top:
            st.statistics(buf, body)
        elif op == _OP_FOOTER and top:
            st.footer_end = nxt
            return True, False
        pos = nxt
    return False, False


def _message_indexes(buf: Any, pos: int, end: int) -> tuple[dict[int, list[np.ndarray]], int]:
    """The Message Index records at ``buf[pos:end]`` (they follow their chunk): channel id ->
    (log_time, offset) uint64 pairs, and the position after the last complete one."""
    out: dict[int, list[np.ndarray]] = {}
    u64 = _U64.unpack_from
    while pos + 9 <= end and buf[pos] == _OP_MESSAGE_INDEX:
        (ln,) = u64(buf, pos + 1)
        body = pos + 9
        if body + ln > end or ln < 6:
            break
        (cid,) = _U16.unpack_from(buf, body)
        (rl,) = _U32.unpack_from(buf, body + 2)
        if 6 + rl <= ln:
            k = rl // 16
            arr = np.frombuffer(buf, dtype="<u8", count=2 * k, offset=body + 6).reshape(k, 2)
            out.setdefault(cid, []).append(arr)
        pos = body + ln
    return out, pos


def _walk_gap(st: _McapState, buf: Any, pos: int, end: int) -> bool:
    """Walk the records of a stretch of a chunk between indexed messages: schema and channel
    records are taken; False when a record does not fit or is a message (the index missed it)."""
    while pos < end:
        if pos + 9 > end:
            return False
        op = buf[pos]
        nxt = pos + 9 + _U64.unpack_from(buf, pos + 1)[0]
        if nxt > end or op in (_OP_MESSAGE, _OP_CHUNK):
            return False
        if op == _OP_SCHEMA:
            st.schema(buf, pos + 9)
        elif op == _OP_CHANNEL:
            st.channel(buf, pos + 9)
        pos = nxt
    return True


def _chunk_bulk(st: _McapState, data: Any, index: dict[int, list[np.ndarray]]) -> bool:
    """The messages of one decompressed chunk located from its Message Index records, without a
    Python step per message.  False (nothing recorded) unless the index accounts for every
    message of the chunk, so that the result is the one of walking the records one by one.

    Layout: a Message record is opcode ``0x05`` (1 byte), record length (uint64), channel id
    (uint16), sequence (uint32), log time (uint64), publish time (uint64), then the payload; the
    index offsets point at the opcode.  Checked for every indexed message: opcode, channel id
    equal to the index's, record inside the chunk, records not overlapping; the stretches between
    them may only hold schema/channel records.  Times are the records' log times."""
    if not index:
        return False
    arr = np.frombuffer(data, dtype=np.uint8)
    n = arr.size
    cids = []
    offs = []
    for cid, parts in index.items():
        ent = parts[0] if len(parts) == 1 else np.concatenate(parts)
        if ent.size:
            cids.append(np.full(ent.shape[0], cid, dtype=np.int64))
            offs.append(ent[:, 1])
    if not offs:
        return False
    off_u = np.concatenate(offs)
    if int(off_u.max()) + 31 > n:
        return False
    off = off_u.astype(np.int64)
    cid_of = np.concatenate(cids)
    order = np.argsort(off, kind="stable")
    off, cid_of = off[order], cid_of[order]
    head = _rows(arr, off, 31)
    ln = np.ascontiguousarray(head[:, 1:9]).view("<u8").reshape(-1)
    if not ((head[:, 0] == _OP_MESSAGE).all() and (ln >= 22).all()):
        return False
    if int(ln.max()) > n:
        return False
    ends = off + 9 + ln.astype(np.int64)
    if int(ends[-1]) > n or (ends[:-1] > off[1:]).any():
        return False
    gaps = np.flatnonzero(ends[:-1] < off[1:])
    if gaps.size > _MAX_GAPS:
        return False
    stretches = [(0, int(off[0]))] + [(int(ends[g]), int(off[g + 1])) for g in gaps]
    stretches.append((int(ends[-1]), n))
    if not all(_walk_gap(st, data, a, b) for a, b in stretches if a < b):
        return False
    rec_cid = np.ascontiguousarray(head[:, 9:11]).view("<u2").reshape(-1)
    chans = _distinct(cid_of)
    if (rec_cid != cid_of).any() or any(c not in st.channels for c in chans):
        return False
    times = np.ascontiguousarray(head[:, 15:23]).view("<u8").reshape(-1).astype(np.int64)
    for c in chans:
        sel = np.flatnonzero(cid_of == c)
        ch = st.channels[c]
        ps, pl = off[sel] + 31, ln[sel].astype(np.int64) - 22
        if ch.payloads is None and ch.first is None and st.keep_first:
            ch.first = arr[ps[0] : ps[0] + pl[0]].tobytes()
        ch.add_block(times[sel], data, ps, pl)
    return True


def _chunk(
    st: _McapState,
    buf: Any,
    pos: int,
    end: int,
    path: str,
    index: dict[int, list[np.ndarray]] | None = None,
) -> None:
    st.chunks += 1
    usize = _U64.unpack_from(buf, pos + 16)[0]
    comp, p = _str(buf, pos + 28)
    (rlen,) = _U64.unpack_from(buf, p)
    raw = buf[p + 8 : min(p + 8 + rlen, end)]
    try:
        if comp == "":
            data = raw
        elif comp == "zstd":
            import zstandard

            data = zstandard.ZstdDecompressor().decompress(raw, max_output_size=usize)
        elif comp == "lz4":
            import lz4.frame

            data = lz4.frame.decompress(raw)
        else:
            raise _Unsupported(f"chunk compression {comp!r} is not supported")
    except _Unsupported as err:
        st.bad_chunks += 1
        st.warnings.append(Warning_("unreadable-chunk", f"{path}: {err}"))
        return
    except Exception as err:  # corrupt compressed data
        st.bad_chunks += 1
        st.warnings.append(
            Warning_("corrupt-chunk", f"{path}: a {comp} chunk could not be decompressed ({err})")
        )
        return
    (crc,) = _U32.unpack_from(buf, pos + 24)
    if len(data) != usize or (crc and zlib.crc32(data) != crc):
        # what the mcap library refuses: a chunk whose records are not the ones written
        st.bad_chunks += 1
        what = (
            f"{len(data)} bytes where the chunk says {usize}"
            if len(data) != usize
            else "its CRC does not match its records"
        )
        st.warnings.append(
            Warning_("corrupt-chunk", f"{path}: a chunk was left out: {what} (damaged data)")
        )
        return
    if index and BULK and _chunk_bulk(st, data, index):
        return
    _footer, trunc = _scan_records(st, data, 0, len(data), top=False, path=path)
    if trunc:
        st.warnings.append(Warning_("corrupt-chunk", f"{path}: a chunk ends inside a record"))


def scan_mcap(
    path: str,
    keep: set[str] | None,
    *,
    keep_first: bool = False,
    data: bytes | None = None,
) -> Scan:
    """One pass over an MCAP file: every channel with its log times, payloads of ``keep`` topics
    (all with None), and the summary statistics."""
    if data is None:
        data = _load_bytes(path)
    st = _McapState(keep, keep_first)
    _summary_channels(st, data, path)
    try:
        footer, trunc = _scan_records(st, data, 8, len(data), top=True, path=path)
    except (struct.error, _Malformed, IndexError) as err:
        raise ReaderError(f"{path}: corrupt MCAP record ({err})") from err
    finish_streams(st.channels.values())
    warns = list(st.warnings)
    if not footer:
        trunc = True
    elif st.footer_end is not None and len(data) > st.footer_end + 8:
        warns.append(
            Warning_(
                "trailing-bytes",
                f"{path}: {len(data) - st.footer_end - 8} bytes after the MCAP footer and its "
                "magic were ignored (the file was padded or appended to)",
            )
        )
    if trunc:
        n = sum(c.count for c in st.channels.values())
        warns.insert(
            0,
            Warning_(
                "truncated-file",
                f"{path}: the file is truncated (no MCAP footer); read the {n} messages before"
                " the damage",
            ),
        )
    expected: dict[str, int] | None = None
    if st.stats is not None:
        expected = {}
        for cid, c in st.stats.items():
            topic = st.channels[cid].topic if cid in st.channels else f"<channel {cid}>"
            expected[topic] = expected.get(topic, 0) + c
    details = {"chunks": st.chunks}
    return Scan(list(st.channels.values()), expected, warns, trunc, details)


def _summary_span(data: Any) -> tuple[int, int] | None:
    """``(start, end)`` of the summary section when the file ends in an intact footer."""
    end = len(data)
    if end < 8 + 8 + 37 or data[end - 8 :] != MCAP_MAGIC or data[end - 37] != _OP_FOOTER:
        return None
    sstart = _U64.unpack_from(data, end - 28)[0]
    if sstart == 0 or sstart >= end - 37:
        return None
    return int(sstart), end - 37


def _summary_channels(st: _McapState, data: Any, path: str) -> None:
    """Register the schemas and channels of the summary section (when the file has an intact
    footer) before the data section is walked: a damaged chunk that held a channel's record
    then loses its own messages only, not every later message of that channel."""
    span = _summary_span(data)
    if span is None:
        return
    pre = _McapState(st.keep, st.keep_first)
    try:
        _scan_records(pre, data, *span, top=True, path=path)
    except (struct.error, _Malformed, IndexError):
        return  # a damaged summary: the data section's own records are used
    st.schemas.update(pre.schemas)
    st.channels.update(pre.channels)


def mcap_summary(path: str, data: bytes | None = None) -> Scan | None:
    """Channels and statistics from the summary section, or None when it has no channels."""
    if data is None:
        data = _load_bytes(path)
    span = _summary_span(data)
    if span is None:
        return None
    st = _McapState(set(), False)
    try:
        _scan_records(st, data, *span, top=True, path=path)
    except (struct.error, _Malformed, IndexError):
        return None
    if not st.channels or st.stats is None:
        return None
    expected: dict[str, int] = {}
    streams = list(st.channels.values())
    for cid, c in st.stats.items():
        if cid in st.channels:
            t = st.channels[cid].topic
            expected[t] = expected.get(t, 0) + c
            st.channels[cid].count = c
    return Scan(streams, expected)


def mcap_catalog(path: str, data: bytes | None = None) -> Scan:
    """Channels and expected counts: the summary section when it has them and no channel needs a
    sample message to know its fields (JSON), else a pass over the data."""
    if data is None:
        data = _load_bytes(path)
    summ = mcap_summary(path, data)
    if summ is not None and not any(s.encoding == "json" for s in summ.streams):
        return summ
    return scan_mcap(path, set(), keep_first=True, data=data)


def read(path: str, roles: Mapping[str, str | None], opts: Any) -> Recording:
    """Read the ``u``/``y``/``sp`` signals of an MCAP file.

    Parameters
    ----------
    path : str
    roles : {"u": name or None, "y": name or None, "sp": name or None}
    opts : ReadOptions
        ``time_source``: ``"log"`` (message log time) or ``"header"`` (``header.stamp``).

    Raises
    ------
    ReaderError
        Unreadable, empty or corrupt file; an encoding that cannot be decoded.
    TruncatedFileError
        The file is cut before the first message of a requested signal.
    SignalNotFoundError
        A named signal is absent or has no numeric field; ``u``/``y`` cannot be picked.
    """
    path = os.fspath(path)
    data = _load_bytes(path)

    def catalog() -> Scan:
        return mcap_catalog(path, data)

    def load(need: set[str]) -> Scan:
        return scan_mcap(path, need, data=data)

    return build_recording(path, "mcap", roles, opts, catalog, load)


def list_signals(path: str, opts: Any) -> list[Any]:
    """Every numeric signal of an MCAP file, with count, first/last time and median interval."""
    path = os.fspath(path)
    header = (getattr(opts, "time_source", "log") or "log") == "header"
    scan = scan_mcap(path, None if header else set(), keep_first=True)
    for s in scan.streams:
        if s.first is None and s.payloads:
            s.first = bytes(s.payloads[0])
    return build_summaries(path, opts, scan)
