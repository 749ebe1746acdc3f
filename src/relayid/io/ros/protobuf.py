"""protobuf channels, decoded from the ``FileDescriptorSet`` in the MCAP schema with a small
wire-format decoder (no dependency on the ``protobuf`` package)."""

from __future__ import annotations

import struct
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from .decoding import LIST_CAP, Decoded, Decoder, Malformed, Unsupported, decode_each, why

__all__ = ["ProtobufDecoder"]

# -- protobuf (wire format and FileDescriptorSet, without the protobuf package) ---------------

_PB_VARINT_TYPES = {3: "int64", 4: "uint64", 5: "int32", 8: "bool", 13: "uint32", 14: "enum"}
_PB_ZIGZAG = {17: "sint32", 18: "sint64"}
_PB_FIXED64 = {1: "double", 6: "fixed64", 16: "sfixed64"}
_PB_FIXED32 = {2: "float", 7: "fixed32", 15: "sfixed32"}
_PB_NAMES = {**_PB_VARINT_TYPES, **_PB_ZIGZAG, **_PB_FIXED64, **_PB_FIXED32}
_PB_STRUCT = {1: "<d", 6: "<Q", 16: "<q", 2: "<f", 7: "<I", 15: "<i"}
#: the wire type of each numeric type: a field sent with another is not that field (protobuf
#: keeps it as an unknown field), except a repeated one's packed (LEN) elements
_PB_WIRE = {t: 0 for t in (*_PB_VARINT_TYPES, *_PB_ZIGZAG)} | {t: 1 for t in _PB_FIXED64}
_PB_WIRE |= {t: 5 for t in _PB_FIXED32}


def _pb_varint(buf: bytes, pos: int) -> tuple[int, int]:
    shift = result = 0
    while True:
        if pos >= len(buf) or shift > 63:  # ten bytes at most
            raise Malformed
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
                raise Malformed
            v, pos = buf[pos : pos + 8], pos + 8
        elif wt == 2:
            ln, pos = _pb_varint(buf, pos)
            if pos + ln > n:
                raise Malformed
            v, pos = buf[pos : pos + ln], pos + ln
        elif wt == 5:
            if pos + 4 > n:
                raise Malformed
            v, pos = buf[pos : pos + 4], pos + 4
        else:
            raise Unsupported(f"protobuf wire type {wt} is not supported")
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
    for num, _wt, fbytes in _pb_fields(fds):
        if num == 1:  # FileDescriptorSet.file
            _pb_file(fbytes, out)
    return out


def _pb_file(buf: bytes, out: dict[str, dict[int, _PbField]]) -> None:
    """The message types of a FileDescriptorProto (package 2, message_type 4) into ``out``."""
    package = ""
    msgs: list[bytes] = []
    for fnum, _fwt, fv in _pb_fields(buf):
        if fnum == 2:
            package = bytes(fv).decode()
        elif fnum == 4:
            msgs.append(fv)
    for m in msgs:
        _pb_message(m, package, out)


#: message types declared (or messages) nested deeper than this are refused: the readers recurse
#: per level (a schema nested 3,000 deep was a RecursionError)
MAX_NESTING = 100


def _pb_message(
    buf: bytes, scope: str, out: dict[str, dict[int, _PbField]], depth: int = 0
) -> None:
    """A DescriptorProto (name 1, field 2, nested_type 3) and its nested types into ``out``."""
    if depth > MAX_NESTING:
        raise Unsupported(f"message types declared more than {MAX_NESTING} deep")
    name = ""
    fields: list[_PbField] = []
    nested: list[bytes] = []
    for num, _wt, v in _pb_fields(buf):
        if num == 1:
            name = bytes(v).decode()
        elif num == 2:
            fields.append(_pb_field(v))
        elif num == 3:
            nested.append(v)
    full = f"{scope}.{name}" if scope else name
    out[full] = {f.number: f for f in fields}
    for nb in nested:
        _pb_message(nb, full, out, depth + 1)


def _pb_field(buf: bytes) -> _PbField:
    """A FieldDescriptorProto: name 1, number 3, label 4 (3: repeated), type 5, type_name 6."""
    f = _PbField("", 0, 0, False, "")
    for fnum, _fwt, fv in _pb_fields(buf):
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
    return f


class ProtobufDecoder(Decoder):
    """protobuf channels, from the FileDescriptorSet in the MCAP schema."""

    kind = "protobuf"

    def __init__(self, msgtype: str, schema: bytes) -> None:
        try:
            self.types = _pb_descriptors(schema)
        except Unsupported as err:
            raise Unsupported(f"the protobuf schema is not supported ({err})") from err
        except (Malformed, UnicodeDecodeError) as err:
            raise Unsupported("the protobuf schema is not a valid FileDescriptorSet") from err
        if msgtype not in self.types:
            raise Unsupported(f"the protobuf schema does not define {msgtype}")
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
            self._flat(sample, self.msgtype, "", out, LIST_CAP)
        except (Malformed, Unsupported):
            return dict(self._static)
        types: dict[str, str] = dict(self._static)
        for k in out:
            types.setdefault(k, "protobuf number")
        return types

    def _flat(
        self,
        buf: bytes,
        t: str,
        prefix: str,
        out: dict[str, float],
        cap: int | None,
        depth: int = 0,
        counts: dict[str, int] | None = None,
    ) -> None:
        if depth > MAX_NESTING:
            raise Unsupported(f"a message nested more than {MAX_NESTING} deep")
        fields = self.types.get(t, {})
        # elements so far of each repeated field, by path: a singular message given twice is
        # merged (protobuf's rule), its repeated fields going on where the first one ended
        counts = {} if counts is None else counts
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
                    i = counts.get(path, 0)
                    counts[path] = i + 1
                    if cap is None or i < cap:
                        self._flat(v, f.type_name, f"{path}[{i}].", out, cap, depth + 1, counts)
                else:
                    self._flat(v, f.type_name, path + ".", out, cap, depth + 1, counts)
                continue
            if f.type not in _PB_NAMES or wt != _PB_WIRE[f.type] and not (wt == 2 and f.repeated):
                continue
            vals = self._scalars(f.type, wt, v)
            if f.repeated:
                i = counts.get(path, 0)
                for x in vals:
                    if cap is None or i < cap:
                        out[f"{path}[{i}]"] = x
                    i += 1
                counts[path] = i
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
                if len(buf) % st.size:
                    raise Malformed(f"packed {st.size}-byte values in {len(buf)} bytes")
                return [float(x[0]) for x in st.iter_unpack(buf)]
            while pos < len(buf):
                x, pos = _pb_varint(buf, pos)
                vals.append(_PbVarint(ftype, x))
            return vals
        if wt == 0:
            return [_PbVarint(ftype, v)]
        return [float(struct.unpack(_PB_STRUCT[ftype], v)[0])]  # 8 or 4 bytes: its wire type

    def decode(self, payloads: Any, wanted: list[str]) -> Decoded:
        def flatten(p: Any, flat: dict[str, float]) -> None:
            self._flat(p, self.msgtype, "", flat, None)

        return decode_each(payloads, wanted, flatten, (Malformed, Unsupported, RecursionError), why)


def _PbVarint(ftype: int, x: int) -> float:  # noqa: N802 - reads like a conversion
    """A varint as its type reads it: the low 64 bits, of a 32-bit type the low 32 (protobuf's
    cast of a value out of range), two's complement or zigzag for the signed ones."""
    x &= (1 << 64) - 1
    if ftype in (5, 13, 14, 17):  # int32, uint32, enum, sint32
        x &= (1 << 32) - 1
    if ftype in (17, 18):
        return float((x >> 1) ^ -(x & 1))
    if ftype == 8:
        return float(x != 0)
    bits = 32 if ftype in (5, 14) else 64
    if ftype in (3, 5, 14) and x >= 1 << (bits - 1):
        return float(x - (1 << bits))
    return float(x)
