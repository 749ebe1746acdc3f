"""The ROS 2 CDR / ROS 1 decoder (:class:`RosDecoder`): bulk walk first, then layout by
layout, then message by message."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .. import decoding
from ..decoding import Decoded, Decoder, Malformed, Packed, Unsupported, distinct, gather, why
from .definitions import check_nesting
from .vecwalk import _VecWalker
from .walk import _PRIMS, _Plan, _Walker

_MAX_LAYOUTS = 16  # distinct layouts decoded in bulk before falling back to message by message


class RosDecoder(Decoder):
    """ROS 2 CDR or ROS 1 serialisation, laid out from the message definitions."""

    def __init__(self, msgtype: str, types: Mapping[str, Any], *, ros1: bool) -> None:
        self.msgtype = msgtype
        self.types = types
        self.ros1 = ros1
        self.kind = "ros1" if ros1 else "cdr"
        if msgtype not in types:
            raise Unsupported(f"no definition of message type {msgtype}")
        check_nesting(msgtype, types)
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
            except (Malformed, Unsupported, ValueError):
                pass
        st = _Walker(self.types, None, ros1=self.ros1).run(self.msgtype)
        return {k: v[0] for k, v in st.leaves.items()}

    def _enc(self, payload: bytes) -> tuple[bool, int]:
        if self.ros1:
            return True, 1
        if len(payload) < 4:
            raise Malformed
        rep = payload[1] | (payload[0] << 8)
        if rep in (0x0000, 0x0001):
            return rep == 1, 8
        if rep in (0x0006, 0x0007):
            return rep == 7, 4
        raise Unsupported(f"CDR representation 0x{rep:04x} is not supported")

    def _plan(self, payload: bytes, wanted: set[str] | None) -> _Plan:
        little, maxalign = self._enc(payload)
        w = _Walker(
            self.types, payload, ros1=self.ros1, little=little, maxalign=maxalign, wanted=wanted
        )
        return w.run(self.msgtype)

    def decode(self, payloads: Any, wanted: list[str]) -> Decoded:
        n = len(payloads)
        values = {w: np.full(n, np.nan) for w in wanted}
        ok = {w: np.zeros(n, dtype=bool) for w in wanted}
        res = Decoded(values, ok)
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
        if decoding.BULK:
            remaining = self._decode_vector(buf, starts, lens, rep, wanted, res)
        else:
            remaining = np.arange(n)
        layouts = 0
        while remaining.size and layouts < _MAX_LAYOUTS:
            s = int(remaining[0])
            try:
                plan = self._plan(payloads[s], wset)
            except (Malformed, Unsupported) as err:
                res.failed += 1
                res.reason = res.reason or why(err)
                remaining = remaining[1:]
                continue
            layouts += 1
            r = remaining
            match = (rep[r] == rep[s]) & (lens[r] >= plan.end)
            little = self.ros1 or rep[s] in (1, 7)
            bo = "<" if little else ">"
            for off, val in plan.guards:
                cand = r[match]
                got = gather(buf, starts[cand], off, np.dtype(bo + "u4"))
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
                values[w][idx] = gather(buf, starts[idx], off, dt)
                ok[w][idx] = True
            remaining = r[~match]
        for s in remaining.tolist():  # many layouts: message by message
            try:
                plan = self._plan(payloads[s], wset)
            except (Malformed, Unsupported) as err:
                res.failed += 1
                res.reason = res.reason or why(err)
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
        res: Decoded,
    ) -> np.ndarray:
        """Decode every message at once with :class:`_VecWalker`, one representation at a time;
        the indices of the messages left to the layout-by-layout path (those that are cut short,
        of an unknown representation, or of a type the vector walk does not handle)."""
        left = []
        reps = distinct(rep)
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
            except Unsupported:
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
                res.values[leaf][at] = gather(buf, starts[at], o, np.dtype(bo + _PRIMS[prim][0]))
                res.ok[leaf][at] = True
            left.append(sub[w.bad])
        return np.sort(np.concatenate(left)) if left else np.zeros(0, np.int64)
