"""Message definitions: ``ros2msg``/``ros1msg``/``ros2idl`` text -> ``{type: (consts, fields)}``
(:func:`parse_definitions`, types without a definition taken from the standard ROS 2 ones) and
the refusal of recursive or too deeply nested types (:func:`check_nesting`)."""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping
from typing import Any

from ..decoding import Unsupported

_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4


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


#: message types nested deeper than this are refused (the walkers recurse per level)
MAX_NESTING = 100


def _sub_type(kind: int, spec: Any) -> str | None:
    """The message type a field of ``kind``/``spec`` holds (itself or as elements), or None."""
    if kind == _NAME:
        return str(spec)
    if kind in (_ARRAY, _SEQUENCE) and int(spec[0][0]) == _NAME:
        return str(spec[0][1])
    return None


def check_nesting(msgtype: str, types: Mapping[str, Any]) -> None:
    """Refuse a type that holds itself (a recursive definition: a RecursionError of 3,000
    lines) or is nested deeper than :data:`MAX_NESTING` (iterative: never recurses).

    Raises
    ------
    Unsupported
        Naming the type and the cycle or the depth.
    """

    def kids(t: str) -> Iterator[str]:
        fields = types[t][1] if t in types else []
        return iter(
            [k for _f, (kind, spec) in fields if (k := _sub_type(int(kind), spec)) is not None]
        )

    depth: dict[str, int] = {}  # type -> levels of it and below, once walked
    below = {msgtype: 0}
    stack = [(msgtype, kids(msgtype))]
    on_path = [msgtype]
    too_deep = f"the message type {msgtype} is nested more than {MAX_NESTING} deep"
    while stack:
        t, it = stack[-1]
        k = next(it, None)
        if k is None:
            stack.pop()
            on_path.pop()
            depth[t] = 1 + below.pop(t)
            if stack:
                p = stack[-1][0]
                below[p] = max(below[p], depth[t])
            continue
        if k in below:  # on the path
            cycle = " -> ".join(on_path[on_path.index(k) :] + [k])
            raise Unsupported(f"the message type {k} holds itself ({cycle})")
        if k in depth:
            below[t] = max(below[t], depth[k])
            continue
        if len(on_path) >= MAX_NESTING:
            raise Unsupported(too_deep)
        stack.append((k, kids(k)))
        on_path.append(k)
        below[k] = 0
    if depth[msgtype] > MAX_NESTING:
        raise Unsupported(too_deep)


_STORE_TYPES: dict[str, Any] | None = None


def _store_types() -> dict[str, Any]:
    """Field definitions of the common ROS 2 types (for bags that embed none)."""
    global _STORE_TYPES
    if _STORE_TYPES is None:
        from rosbags.typesys import Stores, get_typestore

        _STORE_TYPES = dict(get_typestore(Stores.LATEST).fielddefs)
    return _STORE_TYPES


_TYPES_CACHE: dict[tuple[str, str, str], dict[str, Any]] = {}


def parse_definitions(msgtype: str, schema_encoding: str, text: str) -> dict[str, Any]:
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
