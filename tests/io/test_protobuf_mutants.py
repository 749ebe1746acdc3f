"""relayid's protobuf decoder (``io/ros/protobuf.py``) against Google's ``protobuf`` library.

Schemas are built with ``descriptor_pb2`` and messages serialized by the library; relayid's
decoding of each payload is compared with the library's own parse of the same bytes: every
numeric field type at its extremes (varints of both signs, zigzag, fixed widths, float32),
packed and unpacked repeated fields, nested and repeated messages, merged (concatenated)
messages, unknown fields, every prefix of a payload (the library's accept/reject is the
truth of where a payload is too short), and the schema's own structure (packages, nested
types, labels).  No MCAP file: the decoder alone, so that a mutant costs a second
(``python scripts/mutation.py protobuf``).
"""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from relayid.io.ros.decoding import Malformed, Unsupported
from relayid.io.ros.protobuf import MAX_NESTING, ProtobufDecoder, _pb_varint

pytest.importorskip("google.protobuf", reason="the protobuf package (test extra) is needed")

#: every numeric scalar type: (name, FieldDescriptorProto.Type, values at the extremes)
I64, U64, I32, U32 = 2**63, 2**64, 2**31, 2**32
SCALARS = (
    ("d", 1, (0.0, -1.5e300, 2.5e-310, math.pi)),
    ("f", 2, (0.0, 1e-3, -3.0e38, 1.4e-45)),
    ("i64", 3, (0, -1, -I64, I64 - 1, -123456789012)),
    ("u64", 4, (0, 1, U64 - 1, I64, 300)),
    ("i32", 5, (0, -1, -I32, I32 - 1, -7)),
    ("x64", 6, (0, U64 - 1, I64 + 5, 1)),
    ("x32", 7, (0, U32 - 1, I32, 1)),
    ("b", 8, (False, True)),
    ("u32", 13, (0, U32 - 1, 127, 128)),
    ("e", 14, (0, -1, 3, -(I32), I32 - 1)),
    ("sx32", 15, (0, -1, -I32, I32 - 1)),
    ("sx64", 16, (0, -1, -I64, I64 - 1)),
    ("s32", 17, (0, -1, 1, -I32, I32 - 1)),
    ("s64", 18, (0, -1, 1, -I64, I64 - 1)),
)
F32 = np.float32


def _fdp(syntax: str = "proto3", package: str = "plant"):  # type: ignore[no-untyped-def]
    """A FileDescriptorProto: ``Scalars`` (every numeric type, singular, plus a string and
    bytes), ``Lists`` (each repeated: packed in proto3), ``Outer`` (a nested type declared
    inside it, a singular and a repeated message of it), ``Node`` (recursive)."""
    from google.protobuf import descriptor_pb2

    F = descriptor_pb2.FieldDescriptorProto
    fdp = descriptor_pb2.FileDescriptorProto(name=f"{package or 'nopkg'}/{syntax}.proto")
    if package:
        fdp.package = package
    fdp.syntax = syntax
    pre = f".{package}." if package else "."
    en = fdp.enum_type.add(name="Mode")
    for name, num in (("ZERO", 0), ("NEG", -1), ("THREE", 3), ("LO", -I32), ("HI", I32 - 1)):
        en.value.add(name=name, number=num)
    opt = F.LABEL_REQUIRED if syntax == "proto2" else F.LABEL_OPTIONAL
    sc = fdp.message_type.add(name="Scalars")
    li = fdp.message_type.add(name="Lists")
    for i, (name, typ, _vals) in enumerate(SCALARS, start=1):
        tn = pre + "Mode" if typ == 14 else None
        sc.field.add(name=name, number=i, type=typ, label=opt, type_name=tn)
        li.field.add(name=name, number=i, type=typ, label=F.LABEL_REPEATED, type_name=tn)
    sc.field.add(name="note", number=40, type=F.TYPE_STRING, label=F.LABEL_OPTIONAL)
    sc.field.add(name="raw", number=41, type=F.TYPE_BYTES, label=F.LABEL_OPTIONAL)
    li.field.add(name="notes", number=40, type=F.TYPE_STRING, label=F.LABEL_REPEATED)
    outer = fdp.message_type.add(name="Outer")
    inner = outer.nested_type.add(name="Inner")
    inner.field.add(name="x", number=1, type=F.TYPE_DOUBLE, label=F.LABEL_OPTIONAL)
    inner.field.add(name="n", number=2, type=F.TYPE_SINT32, label=F.LABEL_OPTIONAL)
    inner.field.add(name="xs", number=3, type=F.TYPE_INT32, label=F.LABEL_REPEATED)
    deep = inner.nested_type.add(name="Deep")
    deep.field.add(name="z", number=1, type=F.TYPE_FIXED32, label=F.LABEL_OPTIONAL)
    inner.field.add(
        name="deep", number=4, type=F.TYPE_MESSAGE, label=F.LABEL_OPTIONAL,
        type_name=pre + "Outer.Inner.Deep",
    )  # fmt: skip
    for name, num, lab in (("one", 1, F.LABEL_OPTIONAL), ("many", 2, F.LABEL_REPEATED)):
        outer.field.add(
            name=name, number=num, type=F.TYPE_MESSAGE, label=lab, type_name=pre + "Outer.Inner"
        )
    outer.field.add(name="k", number=3, type=F.TYPE_UINT64, label=F.LABEL_OPTIONAL)
    outer.field.add(name="sc", number=4, type=F.TYPE_MESSAGE, label=F.LABEL_OPTIONAL,
                    type_name=pre + "Scalars")  # fmt: skip
    node = fdp.message_type.add(name="Node")
    node.field.add(name="v", number=1, type=F.TYPE_DOUBLE, label=F.LABEL_OPTIONAL)
    node.field.add(name="child", number=2, type=F.TYPE_MESSAGE, label=F.LABEL_OPTIONAL,
                   type_name=pre + "Node")  # fmt: skip
    node.field.add(name="kids", number=3, type=F.TYPE_MESSAGE, label=F.LABEL_REPEATED,
                   type_name=pre + "Node")  # fmt: skip
    return fdp


def _classes(*fdps):  # type: ignore[no-untyped-def]
    """(FileDescriptorSet bytes, {full name: message class})."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    pool = descriptor_pool.DescriptorPool()
    fds = descriptor_pb2.FileDescriptorSet()
    out = {}
    for fdp in fdps:
        pool.Add(fdp)
        fds.file.add().CopyFrom(fdp)
        pre = fdp.package + "." if fdp.package else ""
        for name in ("Scalars", "Lists", "Outer", "Outer.Inner", "Node"):
            out[pre + name] = message_factory.GetMessageClass(
                pool.FindMessageTypeByName(pre + name)
            )
    return fds.SerializeToString(), out


def _truth(msg, prefix: str = "") -> dict[str, float]:  # type: ignore[no-untyped-def]
    """The numeric leaves of a parsed message as relayid names them, from the library: every
    singular scalar (absent: its default), the elements of repeated ones, the leaves of each
    message present."""
    out: dict[str, float] = {}
    for fd in msg.DESCRIPTOR.fields:
        path = prefix + fd.name
        if fd.type in (fd.TYPE_STRING, fd.TYPE_BYTES):
            continue
        value = getattr(msg, fd.name)
        repeated = fd.is_repeated
        if fd.type == fd.TYPE_MESSAGE:
            if repeated:
                for i, m in enumerate(value):
                    out |= _truth(m, f"{path}[{i}].")
            elif msg.HasField(fd.name):
                out |= _truth(value, path + ".")
        elif repeated:
            out |= {f"{path}[{i}]": float(x) for i, x in enumerate(value)}
        else:
            out[path] = float(value)
    return out


def _relayid(dec: ProtobufDecoder, payload: bytes) -> dict[str, float]:
    flat: dict[str, float] = {}
    dec._flat(payload, dec.msgtype, "", flat, None)
    return flat


def _same(got: dict[str, float], want: dict[str, float]) -> None:
    assert sorted(got) == sorted(want)
    for k, v in want.items():
        assert got[k] == v or (math.isnan(v) and math.isnan(got[k])), k


def _scalars(Cls, j: int):  # type: ignore[no-untyped-def]
    kw = {name: vals[j % len(vals)] for name, _t, vals in SCALARS}
    kw["f"] = float(F32(kw["f"]))
    return Cls(**kw, note="relay ✓", raw=b"\x00\xff")


def test_every_scalar_type_at_its_extremes_reads_as_the_protobuf_library_reads_it():
    fds, cls = _classes(_fdp())
    dec = ProtobufDecoder("plant.Scalars", fds)
    for j in range(6):
        msg = _scalars(cls["plant.Scalars"], j)
        payload = msg.SerializeToString()
        want = _truth(cls["plant.Scalars"].FromString(payload))
        _same(_relayid(dec, payload), want)
        assert want["i64"] == float(msg.i64) and want["u64"] == float(msg.u64)
    # signed varints in the wire format: -1 (int32, int64, enum) is ten bytes, two's complement
    got = _relayid(dec, cls["plant.Scalars"](i32=-1, i64=-1, e=-1, s32=-1).SerializeToString())
    assert (got["i32"], got["i64"], got["e"], got["s32"]) == (-1.0, -1.0, -1.0, -1.0)
    assert got["u64"] == 0.0 and got["d"] == 0.0  # proto3: an absent scalar is zero


def test_repeated_fields_packed_and_unpacked_read_as_the_library_reads_them():
    """proto3 packs repeated scalars (one LEN field), proto2 writes one field per element:
    the library reads either into the same list, so must relayid."""
    fds, cls = _classes(_fdp(), _fdp("proto2", "old"))
    dec = ProtobufDecoder("plant.Lists", fds)
    kw = {name: list(vals) for name, _t, vals in SCALARS}
    kw["f"] = [float(F32(x)) for x in kw["f"]]
    packed = cls["plant.Lists"](**kw, notes=["a", "b"]).SerializeToString()
    unpacked = cls["old.Lists"](**kw, notes=["a", "b"]).SerializeToString()
    assert packed != unpacked
    for payload in (packed, unpacked, packed + unpacked, unpacked + packed):
        want = _truth(cls["plant.Lists"].FromString(payload))
        _same(_relayid(dec, payload), want)
    assert _relayid(dec, packed + unpacked)["i64[9]"] == float(kw["i64"][4])
    assert _relayid(dec, b"") == {}  # no singular scalar: nothing


def test_nested_and_repeated_messages_and_merged_payloads_read_as_the_library_reads_them():
    fds, cls = _classes(_fdp())
    Outer, Inner = cls["plant.Outer"], cls["plant.Outer.Inner"]
    dec = ProtobufDecoder("plant.Outer", fds)
    a = Outer(k=U64 - 1, one=Inner(x=1.5, n=-3, xs=[-1, 2]))
    a.one.deep.z = U32 - 1
    a.many.add(x=-2.0, n=7).deep.z = 5
    a.many.add(xs=[-(I32)])
    a.sc.CopyFrom(_scalars(cls["plant.Scalars"], 2))
    b = Outer(one=Inner(n=9, xs=[3]), k=3)
    b.many.add(x=4.0)
    for payload in (a.SerializeToString(), b.SerializeToString()):
        _same(_relayid(dec, payload), _truth(Outer.FromString(payload)))
    # concatenated messages merge: the last scalar wins, repeated ones and messages go on
    merged = a.SerializeToString() + b.SerializeToString()
    want = _truth(Outer.FromString(merged))
    _same(_relayid(dec, merged), want)
    assert want["one.x"] == 1.5 and want["one.n"] == 9.0 and want["many[2].x"] == 4.0
    assert want["one.xs[2]"] == 3.0 and want["k"] == 3.0


def test_fields_the_schema_does_not_know_are_skipped_whatever_their_wire_type():
    """A payload of a newer schema (``Scalars`` has fields of every wire type) read with a
    type of fewer fields: the known ones as the library reads them."""
    from google.protobuf import descriptor_pb2

    fdp = _fdp()
    few = fdp.message_type.add(name="Few")
    F = descriptor_pb2.FieldDescriptorProto
    few.field.add(name="i32", number=5, type=F.TYPE_INT32, label=F.LABEL_OPTIONAL)
    few.field.add(name="s64", number=14, type=F.TYPE_SINT64, label=F.LABEL_OPTIONAL)
    fds, cls = _classes(fdp)
    dec = ProtobufDecoder("plant.Few", fds)
    for j in range(5):
        payload = _scalars(cls["plant.Scalars"], j).SerializeToString()
        s = cls["plant.Scalars"].FromString(payload)
        assert _relayid(dec, payload) == {"i32": float(s.i32), "s64": float(s.s64)}


def _prefix_cases(cls):  # type: ignore[no-untyped-def]
    outer = cls["plant.Outer"](k=U64 - 1, one={"x": -1.0, "n": -5, "xs": [-1, 300]})
    outer.many.add(x=2.0).deep.z = 7
    lists = cls["plant.Lists"](i64=[-1, 2**40], u32=[1, 2**31], s32=[-(I32)], d=[1.0, -2.0])
    lists.x32.extend([1, 2])
    return [
        ("plant.Scalars", _scalars(cls["plant.Scalars"], 1).SerializeToString()),
        ("plant.Outer", outer.SerializeToString()),
        ("plant.Lists", lists.SerializeToString()),
    ]


def test_every_prefix_of_a_payload_is_refused_or_read_as_the_library_does():
    """Cut anywhere: where the library refuses the bytes, relayid counts the payload as failed
    (payload shorter than its type); where the library reads them, relayid reads the same."""
    from google.protobuf.message import DecodeError

    fds, cls = _classes(_fdp())
    for msgtype, payload in _prefix_cases(cls):
        dec = ProtobufDecoder(msgtype, fds)
        wanted = sorted(_truth(cls[msgtype].FromString(payload)))
        refused = 0
        for cut in range(len(payload) + 1):
            p = payload[:cut]
            try:
                want = _truth(cls[msgtype].FromString(p))
            except DecodeError:
                want = None
            res = dec.decode([p], wanted)
            if want is None:
                refused += 1
                assert res.failed == 1, (msgtype, cut)
                assert res.reason == "payload shorter than its type"
                assert not any(res.ok[w][0] for w in wanted)
                continue
            assert res.failed == 0, (msgtype, cut)
            got = {w: res.values[w][0] for w in wanted if res.ok[w][0]}
            assert got == {k: v for k, v in want.items() if k in wanted}, (msgtype, cut)
            assert all(np.isnan(res.values[w][0]) for w in wanted if not res.ok[w][0])
        assert refused > len(payload) // 4  # most cuts fall inside a field


def test_decode_fills_the_wanted_leaves_of_each_payload_and_counts_the_failed():
    fds, cls = _classes(_fdp())
    Outer = cls["plant.Outer"]
    dec = ProtobufDecoder("plant.Outer", fds)
    ok1 = Outer(k=5, one={"x": 1.25}).SerializeToString()
    ok2 = Outer(many=[{"x": 2.5}, {"x": 3.5}]).SerializeToString()
    group = bytes([(9 << 3) | 3])  # a group start (wire type 3): not supported
    bad_wt = bytes([(9 << 3) | 7])  # wire type 7 does not exist
    res = dec.decode([ok1, ok2, ok1[:-1], group, bad_wt], ["k", "one.x", "many[1].x", "nope"])
    np.testing.assert_array_equal(res.values["k"], [5.0, 0.0, np.nan, np.nan, np.nan])
    np.testing.assert_array_equal(res.ok["k"], [True, True, False, False, False])
    np.testing.assert_array_equal(res.values["one.x"], [1.25, np.nan, np.nan, np.nan, np.nan])
    np.testing.assert_array_equal(res.values["many[1].x"], [np.nan, 3.5, np.nan, np.nan, np.nan])
    assert not res.ok["nope"].any()
    assert res.failed == 3
    assert res.reason == "payload shorter than its type"  # the first failure's reason
    res = dec.decode([group, bad_wt], ["k"])
    assert (res.failed, res.reason) == (2, "protobuf wire type 3 is not supported")
    assert dec.decode([bad_wt], ["k"]).reason == "protobuf wire type 7 is not supported"


def test_varints_read_as_the_wire_format_defines_them():
    from google.protobuf.internal import decoder, encoder

    for n in (0, 1, 127, 128, 300, 2**32, 2**63, U64 - 1):
        b = encoder._VarintBytes(n)
        assert _pb_varint(b"\x07" + b + b"\x01", 1) == (n, 1 + len(b))
        assert decoder._DecodeVarint(b, 0) == (n, len(b))
    with pytest.raises(Malformed):
        _pb_varint(b"\x80\x80", 0)  # ends inside
    with pytest.raises(Malformed):
        _pb_varint(b"", 0)
    with pytest.raises(Malformed):
        _pb_varint(b"\xff" * 12 + b"\x01", 0)  # no end in sight: refused, not read on


@pytest.mark.parametrize("via", ["child", "kids"])
def test_messages_nested_past_the_limit_fail_alone(via):
    """Nested through a singular (``child``) or a repeated (``kids``) message field: 100
    levels are read, 101 are refused (that payload alone)."""
    from google.protobuf.internal.encoder import _VarintBytes as vb

    fds, cls = _classes(_fdp())
    Node = cls["plant.Node"]
    dec = ProtobufDecoder("plant.Node", fds)
    num = 2 if via == "child" else 3

    def chain(levels: int) -> bytes:  # by hand: the library parses 100 levels at most
        p = Node(v=float(levels)).SerializeToString()
        for i in range(levels - 1, -1, -1):
            p = Node(v=float(i)).SerializeToString() + vb(num << 3 | 2) + vb(len(p)) + p
        return p

    step = "child." if via == "child" else "kids[0]."
    flat = _relayid(dec, chain(MAX_NESTING))
    assert flat["v"] == 0.0 and flat[step + "v"] == 1.0
    assert flat[step * MAX_NESTING + "v"] == float(MAX_NESTING)
    assert len(flat) == MAX_NESTING + 1
    short = chain(3)
    assert _relayid(dec, short) == _truth(Node.FromString(short))
    res = dec.decode([chain(MAX_NESTING + 1), short], ["v", step * 3 + "v"])
    assert res.failed == 1 and res.reason == f"a message nested more than {MAX_NESTING} deep"
    np.testing.assert_array_equal(res.values["v"], [np.nan, 0.0])
    np.testing.assert_array_equal(res.values[step * 3 + "v"], [np.nan, 3.0])


def test_the_static_leaves_of_a_schema_are_its_singular_numeric_fields():
    fds, cls = _classes(_fdp(), _fdp("proto3", ""))
    dec = ProtobufDecoder("plant.Outer", fds)
    names = {n: t for n, t in [(name, typ) for name, typ, _v in SCALARS]}
    want = {"k": "uint64", "one.x": "double", "one.n": "sint32", "one.deep.z": "fixed32"}
    pb_names = {1: "double", 2: "float", 3: "int64", 4: "uint64", 5: "int32", 6: "fixed64"}
    pb_names |= {7: "fixed32", 8: "bool", 13: "uint32", 14: "enum", 15: "sfixed32"}
    pb_names |= {16: "sfixed64", 17: "sint32", 18: "sint64"}
    want |= {f"sc.{n}": pb_names[t] for n, t in names.items()}
    assert dec.leaves(None) == want
    assert not dec.single()
    # a sample adds its repeated elements, as numbers; a broken sample adds nothing
    sample = cls["plant.Outer"](many=[{"x": 1.0, "xs": [4, 5]}]).SerializeToString()
    got = dec.leaves(sample)
    assert {k: v for k, v in got.items() if k not in want} == {
        "many[0].x": "protobuf number",
        "many[0].n": "protobuf number",
        "many[0].xs[0]": "protobuf number",
        "many[0].xs[1]": "protobuf number",
    }
    assert {k: got[k] for k in want} == want
    assert dec.leaves(sample[:-1]) == want
    assert dec.leaves(bytes([(9 << 3) | 3])) == want
    # the file without a package: names without one
    nopkg = ProtobufDecoder("Outer.Inner", fds)
    assert nopkg.leaves(None) == {"x": "double", "n": "sint32", "deep.z": "fixed32"}
    assert ProtobufDecoder("Outer.Inner.Deep", fds).single()
    # a recursive type: its static leaves stop 16 levels down
    node = ProtobufDecoder("plant.Node", fds).leaves(None)
    assert node == {"child." * i + "v": "double" for i in range(17)}


def test_a_repeated_element_list_offered_is_capped_but_decode_reads_them_all():
    from relayid.io.ros.decoding import LIST_CAP

    fds, cls = _classes(_fdp())
    dec = ProtobufDecoder("plant.Lists", fds)
    n = LIST_CAP + 3
    payload = cls["plant.Lists"](i32=range(-n, 0), d=[0.5] * n).SerializeToString()
    got = dec.leaves(payload)
    assert sorted(k for k in got if k.startswith("i32[")) == sorted(
        f"i32[{i}]" for i in range(LIST_CAP)
    )
    res = dec.decode([payload], [f"i32[{n - 1}]", f"d[{n - 1}]"])
    assert res.values[f"i32[{n - 1}]"][0] == -1.0 and res.values[f"d[{n - 1}]"][0] == 0.5
    Outer = cls["plant.Outer"]
    outer = ProtobufDecoder("plant.Outer", fds)
    many = Outer(many=[{"x": float(i)} for i in range(n)]).SerializeToString()
    assert sum(k.endswith("].x") for k in outer.leaves(many)) == LIST_CAP
    res = outer.decode([many], [f"many[{n - 1}].x"])
    assert res.values[f"many[{n - 1}].x"][0] == float(n - 1)
    # lists inside messages, singular or repeated, are capped alike
    inner = Outer(one={"xs": range(n)}, many=[{"xs": range(n)}]).SerializeToString()
    got = outer.leaves(inner)
    for path in ("one.xs", "many[0].xs"):
        assert sorted(k for k in got if k.startswith(path + "[")) == sorted(
            f"{path}[{i}]" for i in range(LIST_CAP)
        )
    res = outer.decode([inner], [f"one.xs[{n - 1}]", f"many[0].xs[{n - 1}]"])
    assert res.values[f"one.xs[{n - 1}]"][0] == res.values[f"many[0].xs[{n - 1}]"][0] == n - 1


def test_a_schema_relayid_cannot_use_is_refused_with_what_is_wrong():
    fds, _cls = _classes(_fdp())
    with pytest.raises(Unsupported, match="does not define plant.Missing"):
        ProtobufDecoder("plant.Missing", fds)
    for bad in (b"\x0a\x05ab", b"\x0a\x02\x12\xff", b"\x0b"):
        with pytest.raises(Unsupported, match="protobuf schema"):
            ProtobufDecoder("plant.Outer", bad)
    # types declared more than MAX_NESTING deep (by hand: the library refuses to build them)
    from google.protobuf.internal.encoder import _VarintBytes as vb

    def ln(num: int, b: bytes) -> bytes:
        return vb(num << 3 | 2) + vb(len(b)) + b

    field_v = ln(1, b"v") + b"\x18\x01\x20\x01\x28\x01"  # number 1, optional, double

    def declared(levels: int) -> bytes:  # T0 { T1 { ... T<levels> } }, each with a double v
        m = b""
        for i in range(levels, -1, -1):
            m = ln(1, f"T{i}".encode()) + ln(2, field_v) + (ln(3, m) if m else b"")
        return ln(1, ln(1, b"deep.proto") + ln(2, b"p") + ln(4, m))

    with pytest.raises(Unsupported, match=f"more than {MAX_NESTING} deep"):
        ProtobufDecoder("p.T0", declared(MAX_NESTING + 1))
    at_limit = declared(MAX_NESTING)
    name = "p." + ".".join(f"T{i}" for i in range(MAX_NESTING + 1))
    assert ProtobufDecoder(name, at_limit).leaves(None) == {"v": "double"}
    assert ProtobufDecoder("p.T0", at_limit).leaves(None) == {"v": "double"}


def _wire(num: int, wt: int, x: int) -> bytes:
    """One field of wire type ``wt`` holding ``x`` (LEN: packed varints ``x, 1``)."""
    from google.protobuf.internal.encoder import _VarintBytes as vb

    key = vb(num << 3 | wt)
    if wt == 0:
        return key + vb(x)
    if wt == 1:
        return key + (x % U64).to_bytes(8, "little")
    if wt == 5:
        return key + (x % U32).to_bytes(4, "little")
    body = vb(x) + vb(1)
    return key + vb(len(body)) + body


#: varints outside their type's range (a 32-bit type's value in 64 bits, high bits in the
#: tenth byte): the library keeps the low 32 or 64 bits, as the protobuf spec says
ODD_VARINTS = (2**32 + 5, U32 - 1, 2**33 + 3, I64 + 7, U64 - 2, 2, 3 * U64 // 2)


@pytest.mark.parametrize("wt", [0, 1, 2, 5])
def test_a_field_of_any_wire_type_and_any_varint_reads_as_the_library_reads_it(wt):
    """A field sent with another wire type than its type's is not that field (the library
    keeps it as an unknown field); a varint too wide for its type is cut to the type's bits."""
    from google.protobuf.message import DecodeError

    fds, cls = _classes(_fdp())
    refused = 0
    for msgtype in ("plant.Scalars", "plant.Lists"):
        dec = ProtobufDecoder(msgtype, fds)
        for num in range(1, len(SCALARS) + 1):
            for x in ODD_VARINTS + (0, 1, U64 - 1):
                if wt != 0 and x >= U64:
                    continue
                p = _wire(num, wt, x)
                if x >= U64:  # 3 * 2**63: ten bytes, the tenth above bit 63
                    p = p[:-1] + bytes([p[-1] | 0x7E])
                try:
                    want = _truth(cls[msgtype].FromString(p))
                except DecodeError:  # packed fixed-width values in a length not their multiple
                    with pytest.raises(Malformed):
                        _relayid(dec, p)
                    refused += 1
                    continue
                _same(_relayid(dec, p), want)
    # packed bodies of 2, 6 or 11 bytes: in a fixed-width type's list, all refused
    assert refused == (6 * sum(x < U64 for x in ODD_VARINTS + (0, 1, U64 - 1)) if wt == 2 else 0)


def test_a_varint_of_more_than_ten_bytes_is_refused_as_the_library_refuses_it():
    from google.protobuf.message import DecodeError

    fds, cls = _classes(_fdp())
    dec = ProtobufDecoder("plant.Scalars", fds)
    ten = b"\x18" + b"\xff" * 9 + b"\x01"  # int64 -1
    assert _relayid(dec, ten)["i64"] == -1.0 == cls["plant.Scalars"].FromString(ten).i64
    eleven = b"\x18" + b"\xff" * 10 + b"\x01"
    with pytest.raises(DecodeError):
        cls["plant.Scalars"].FromString(eleven)
    assert dec.decode([eleven], ["i64"]).failed == 1
    with pytest.raises(Malformed):
        _pb_varint(b"\x80" * 10 + b"\x00", 0)


def test_a_field_of_a_message_type_the_schema_does_not_hold_is_skipped():
    """A FileDescriptorSet without one of the files it imports: a field of a type it does not
    define has no leaves, and its bytes are passed over."""
    from google.protobuf import descriptor_pb2

    F = descriptor_pb2.FieldDescriptorProto
    fdp = descriptor_pb2.FileDescriptorProto(name="a.proto", package="p", syntax="proto3")
    m = fdp.message_type.add(name="M")
    m.field.add(name="ext", number=1, type=F.TYPE_MESSAGE, type_name=".other.Missing", label=1)
    m.field.add(name="exts", number=2, type=F.TYPE_MESSAGE, type_name=".other.Missing", label=3)
    m.field.add(name="v", number=3, type=F.TYPE_DOUBLE, label=F.LABEL_OPTIONAL)
    fds = descriptor_pb2.FileDescriptorSet(file=[fdp]).SerializeToString()
    dec = ProtobufDecoder("p.M", fds)
    assert dec.leaves(None) == {"v": "double"} and dec.single()
    _fds, cls = _classes(_fdp())
    inner = cls["plant.Outer"](k=7, one={"x": 2.0}).SerializeToString()
    # ext (an Outer's bytes), exts (empty), v = 0.5 (field 3, fixed64)
    payload = b"\x0a" + bytes([len(inner)]) + inner + b"\x12\x00" + b"\x19"
    payload += struct.pack("<d", 0.5)
    assert _relayid(dec, payload) == {"v": 0.5}
    assert dec.leaves(payload) == {"v": "double"}


def test_a_field_without_a_label_is_singular_as_the_library_reads_its_descriptor():
    """``label`` is optional in descriptor.proto (proto2): absent, it is LABEL_OPTIONAL."""
    from google.protobuf import descriptor_pb2
    from google.protobuf.internal.encoder import _VarintBytes as vb

    def ln(num: int, b: bytes) -> bytes:
        return vb(num << 3 | 2) + vb(len(b)) + b

    no_label = ln(1, b"v") + b"\x18\x01\x28\x01"  # name v, number 1, type double
    fdp = ln(1, b"a.proto") + ln(2, b"p") + ln(4, ln(1, b"M") + ln(2, no_label))
    fds = ln(1, fdp)
    lib = descriptor_pb2.FileDescriptorSet.FromString(fds).file[0].message_type[0].field[0]
    assert lib.label == lib.LABEL_OPTIONAL and lib.type == lib.TYPE_DOUBLE
    dec = ProtobufDecoder("p.M", fds)
    assert dec.leaves(None) == {"v": "double"} and dec.single()
    assert _relayid(dec, b"\x09" + struct.pack("<d", -2.5)) == {"v": -2.5}
