"""The record walk: a message type laid over one payload (or over its definition alone), the
positions of its numeric leaves (:class:`_Plan`)."""

from __future__ import annotations

import re
import struct
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ..decoding import LIST_CAP, Malformed, Unsupported
from .definitions import _ARRAY, _BASE, _NAME, _SEQUENCE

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
_ENC_NAME = re.compile(r"^(.*)\[(\d+)\]$")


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
        cap: int = LIST_CAP,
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
            raise Malformed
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
            raise Unsupported(f"no definition of message type {tname}") from None

    # -- walking ---------------------------------------------------------------------------
    def run(self, tname: str) -> _Plan:
        end = self._walk(tname, "", self.origin)
        self.plan.end = end if end is not None else -1
        if self.payload is not None and end is not None and end > len(self.payload):
            raise Malformed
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
        raise Unsupported(f"unknown field kind {kind}")

    def _base(self, prim: str, path: str, pos: int | None) -> int | None:
        if prim == "string":
            pos, n = self._length(pos)
            return None if pos is None or n is None else pos + n
        if prim == "wstring":
            raise Unsupported("wstring fields are not supported")
        try:
            _code, size = _PRIMS[prim]
        except KeyError:
            raise Unsupported(f"unknown primitive type {prim}") from None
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
