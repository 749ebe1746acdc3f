"""The bulk walk: the record walk done for many payloads at once, positions as numpy arrays."""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..decoding import Unsupported, rows
from .definitions import _ARRAY, _BASE, _NAME, _SEQUENCE
from .walk import _PRIMS


class _VecWalker:
    """The message walk of :class:`_Walker` done for many payloads at once: positions are int64
    arrays (one per payload, relative to its start; a plain int while no string or sequence has
    made them differ).  Lengths of strings and sequences are gathered from ``buf``; a payload
    whose reads run past its end is marked in ``bad`` (the caller decodes those one by one, to
    report them as the record walk does).  Sequences of structures raise :class:`Unsupported`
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
            got = rows(self.buf, self.starts[at] + p_arr[at], 4).view(self.u32).reshape(-1)
            n[at] = got
        n[self.bad] = 0  # keeps the positions of bad payloads finite
        return p + 4, n

    def _fields(self, tname: str) -> list[Any]:
        try:
            return list(self.types[tname][1])
        except KeyError:
            raise Unsupported(f"no definition of message type {tname}") from None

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
                raise Unsupported(f"primitive type {prim} is not handled in bulk")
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
        raise Unsupported("sequences of structures are not decoded in bulk")
