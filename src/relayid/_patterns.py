"""The pattern a batch's tag names follow (:mod:`relayid.batch.tags` names the tags by it; the
config checks it with the rest of a config file): the pattern and its check, and nothing else."""

from __future__ import annotations

import string

__all__ = ["DEFAULT_PATTERN", "PATTERN_FIELDS", "check_pattern"]


#: how a tag is named: ``{loop}`` the loop's name, ``{name}`` the quantity (``KP``)
DEFAULT_PATTERN = "{loop}.RELAYID.{name}"


#: the fields a pattern may use: the loop, the quantity, the input's file stem, the test number
PATTERN_FIELDS = ("loop", "name", "input", "test")


def check_pattern(pattern: str, where: str = "--tag-pattern") -> str | None:
    """Why ``pattern`` cannot name tags (None: it can): it must use ``{name}`` and no field
    but :data:`PATTERN_FIELDS`, with no format spec, and be one line."""
    if not isinstance(pattern, str) or not pattern.strip():
        return f"{where} must be a non-empty string such as {DEFAULT_PATTERN!r}"
    if any(ord(c) < 32 for c in pattern):
        return f"{where} must be one line"
    try:
        fields = [
            (f, spec, conv)
            for _t, f, spec, conv in string.Formatter().parse(pattern)
            if f is not None
        ]
    except ValueError as err:
        return f"{where}: {pattern!r} is not a valid pattern ({err})"
    for f, spec, conv in fields:
        if f not in PATTERN_FIELDS:
            known = ", ".join("{" + k + "}" for k in PATTERN_FIELDS)
            return f"{where}: {pattern!r} uses {{{f}}}; the fields are {known}"
        if spec or conv:
            return f"{where}: {pattern!r}: {{{f}}} takes no format spec or conversion"
    if "name" not in {f for f, _s, _c in fields}:
        return f"{where}: {pattern!r} must use {{name}} (the quantity: KP, KU ...)"
    return None
