"""The loop configuration of ``relayid batch`` (TOML).

One ``[[loop]]`` table per control loop::

    [defaults]                     # optional: keys every loop inherits
    timezone = "Europe/Amsterdam"

    [[loop]]
    name = "TIC101"                # names the reports: reports/TIC101__<input>.json
    match = ["*.csv", "*.parquet"] # glob(s) relative to the input folder (default "*": all)
    u = "TIC101.OP"                # controller output; u/y omitted: picked as in `analyze`
    y = "TIC101.PV"
    sp = "TIC101.SP"               # optional
    u0 = 50.0                      # any analysis or reading option (see LOOP_KEYS)

A pattern without ``/`` is matched against the file name at any depth; one with ``/`` against
the path relative to the input folder (``**`` spans folders).  A file may match several loops
(a plant-wide export).  Several tables may share a ``name``: the same loop recorded under
different signal names by different sources; a file takes the first of them that matches.

Every key is validated before any work starts; an error names the file and the line.  The text
is parsed by :mod:`tomllib` (``tomli`` on Python 3.10), never evaluated.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import os
import re
import sys
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ._patterns import check_pattern
from .errors import ConfigError

__all__ = [
    "BatchConfig",
    "LoopSpec",
    "default_config",
    "glob_regex",
    "load_config",
    "loop_keys",
    "parse_config",
]

#: Keys of a [[loop]] table that are not reading or analysis options.
_SIGNAL_KEYS = ("u", "y", "sp", "y0_from", "format")
_TIME_SOURCES = ("log", "header")


def _option_fields() -> tuple[dict[str, Any], dict[str, Any]]:
    """(ReadOptions field -> type, AnalysisOptions field -> type), read from the dataclasses so
    that a new option is accepted in the config without touching this module."""
    from .analyze import AnalysisOptions
    from .io import ReadOptions

    out = []
    for cls in (ReadOptions, AnalysisOptions):
        hints = typing.get_type_hints(cls)
        out.append({f.name: hints.get(f.name, Any) for f in dataclasses.fields(cls)})
    return out[0], out[1]


def loop_keys() -> tuple[str, ...]:
    """Every key a ``[[loop]]`` table accepts."""
    read, analysis = _option_fields()
    return ("name", "match", *_SIGNAL_KEYS, "tag_pattern", *read, *analysis)


@dataclass(frozen=True)
class LoopSpec:
    """One ``[[loop]]`` table, with ``[defaults]`` applied.

    ``settings`` holds plain JSON values: ``u``, ``y``, ``sp``, ``format`` (each possibly None),
    ``read`` (ReadOptions fields) and ``analysis`` (AnalysisOptions fields) -- only the keys
    that were given, so that the config hash does not change when a default does.
    """

    name: str
    match: tuple[str, ...] = ("*",)
    settings: Mapping[str, Any] = field(default_factory=dict)
    line: int | None = None  # of the [[loop]] header in the config file
    index: int = 0
    #: how ``batch --tags`` names this loop's tags (None: the default); not in the hash
    tag_pattern: str | None = None

    @property
    def config_hash(self) -> str:
        """SHA-256 of what decides the analysis (name and settings; not ``match``)."""
        blob = json.dumps({"name": self.name, **self.settings}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()

    def matches(self, relpath: str) -> bool:
        """Whether the input at ``relpath`` (relative to its input folder, ``/``-separated)
        is one of this loop's."""
        return any(_match(p, relpath) for p in self.match)

    def analyze_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of :func:`relayid.analyze.analyze_file`."""
        from .analyze import AnalysisOptions
        from .io import ReadOptions

        s = self.settings
        return {
            "u": s.get("u"),
            "y": s.get("y"),
            "sp": s.get("sp"),
            "y0_from": s.get("y0_from"),
            "format": s.get("format"),
            "read_options": ReadOptions(**s.get("read", {})),
            "options": AnalysisOptions(**s.get("analysis", {})),
        }


@dataclass(frozen=True)
class BatchConfig:
    """A loaded loop configuration."""

    loops: tuple[LoopSpec, ...]
    path: str | None = None
    sha256: str | None = None  # of the file's bytes

    def loops_for(self, relpath: str) -> list[LoopSpec]:
        """The loops an input belongs to: every matching table, the first one of each name."""
        seen: set[str] = set()
        out = []
        for spec in self.loops:
            if spec.name not in seen and spec.matches(relpath):
                seen.add(spec.name)
                out.append(spec)
        return out


def default_config() -> BatchConfig:
    """Without a config: one loop ``default`` over every input, signals picked by name."""
    return BatchConfig((LoopSpec("default", ("*",), {"read": {}, "analysis": {}}),))


# ---------------------------------------------------------------------------- loading


def _tomllib() -> Any:
    if sys.version_info >= (3, 11):
        import tomllib

        return tomllib
    import tomli  # pragma: no cover - Python 3.10

    return tomli  # pragma: no cover


def load_config(path: str | os.PathLike[str]) -> BatchConfig:
    """Read and validate a loop configuration.

    Raises
    ------
    ConfigError
        The file is missing, is not TOML, or a key or value is invalid; the message names the
        file and the line.
    """
    p = os.fspath(path)
    try:
        with open(p, "rb") as f:
            raw = f.read()
    except OSError as err:
        raise ConfigError(f"{p}: cannot read the config: {err.strerror or err}") from err
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError(f"{p}: the config is not UTF-8 text") from err
    tl = _tomllib()
    try:
        doc = tl.loads(text)
    except tl.TOMLDecodeError as err:
        raise ConfigError(f"{p}: invalid TOML: {err}") from err
    lines = _Lines(text)
    return _build(doc, p, lines, hashlib.sha256(raw).hexdigest())


def parse_config(text: str, path: str = "<config>") -> BatchConfig:
    """:func:`load_config` from a string (for tests and embedding)."""
    tl = _tomllib()
    try:
        doc = tl.loads(text)
    except tl.TOMLDecodeError as err:
        raise ConfigError(f"{path}: invalid TOML: {err}") from err
    return _build(doc, path, _Lines(text), hashlib.sha256(text.encode()).hexdigest())


class _Lines:
    """Finds the line of a table or key in the TOML text (tomllib keeps no positions)."""

    _HEADER = re.compile(r"^\s*\[\[\s*loop\s*\]\]")
    _TABLE = re.compile(r"^\s*\[\s*([A-Za-z0-9_\-\"' .]+?)\s*\]")
    _KEY = re.compile(r"^\s*(?:\"([^\"]*)\"|'([^']*)'|([A-Za-z0-9_\-]+))\s*[=.]")

    def __init__(self, text: str) -> None:
        self.lines = text.splitlines()
        self._cache: list[tuple[str, int]] | None = None
        self._first: dict[str, int] = {}  # table id -> its first index in the tables

    def _tables(self) -> list[tuple[str, int]]:
        """(table id, 1-based line) of every header: ``loop#N`` or the table's name (found
        once: a config of 3,000 loops looked them all up again for each, 26 s)."""
        if self._cache is None:
            self._cache = self._find_tables()
            for k, (t, _i) in enumerate(self._cache):
                self._first.setdefault(t, k)
        return self._cache

    def _find_tables(self) -> list[tuple[str, int]]:
        out, n = [], 0
        for i, line in enumerate(self.lines, 1):
            if self._HEADER.match(line):
                out.append((f"loop#{n}", i))
                n += 1
            else:
                m = self._TABLE.match(line)
                if m and not line.lstrip().startswith("[["):
                    out.append((m.group(1).strip().strip("\"'"), i))
        return out

    def table(self, tid: str) -> int | None:
        tables = self._tables()
        k = self._first.get(tid)
        return None if k is None else tables[k][1]

    def key(self, tid: str | None, key: str) -> int | None:
        """Line of ``key`` inside table ``tid`` (None: the top level), else of the table."""
        tables = self._tables()
        start, end = 1, len(self.lines) + 1
        if tid is not None:
            k = self._first.get(tid)
            if k is None:
                return self._top_key(tid.split("#")[0])
            start = tables[k][1] + 1
            end = tables[k + 1][1] if k + 1 < len(tables) else end
        elif tables:
            end = tables[0][1]
        for i in range(start, end):
            m = self._KEY.match(self.lines[i - 1])
            if m and key in m.groups():
                return i
        if tid is not None:
            return self.table(tid) or self._top_key(tid.split("#")[0])
        return None

    def _top_key(self, key: str) -> int | None:
        return self.key(None, key)


def _where(path: str, line: int | None) -> str:
    return f"{path}, line {line}" if line else path


def _build(doc: Mapping[str, Any], path: str, lines: _Lines, sha: str) -> BatchConfig:
    def fail(line: int | None, msg: str) -> typing.NoReturn:
        raise ConfigError(f"{_where(path, line)}: {msg}")

    for key in doc:
        if key not in ("loop", "defaults"):
            fail(
                lines.key(None, key) or lines.table(key),
                f"unknown key {key!r} (known: loop, defaults)",
            )
    read_f, analysis_f = _option_fields()
    known = ("name", "match", *_SIGNAL_KEYS, "tag_pattern", *read_f, *analysis_f)

    defaults = doc.get("defaults", {})
    if not isinstance(defaults, dict):
        fail(lines.key(None, "defaults"), "'defaults' must be a table: [defaults]")
    if "name" in defaults:
        fail(lines.key("defaults", "name"), "[defaults] cannot set 'name'")
    for k, v in defaults.items():
        _check_key(
            k,
            v,
            known,
            read_f,
            analysis_f,
            lambda k=k: lines.key("defaults", k),
            fail,
            "[defaults]",
        )

    loops = doc.get("loop")
    if loops is None:
        fail(None, "no [[loop]] table: name at least one loop")
    if not isinstance(loops, list) or not all(isinstance(t, dict) for t in loops):
        fail(lines.key(None, "loop"), "'loop' must be an array of tables: [[loop]]")
    if not loops:
        fail(lines.key(None, "loop"), "no [[loop]] table: name at least one loop")
    specs = []
    for n, table in enumerate(loops):
        tid = f"loop#{n}"
        head = lines.table(tid) or lines.key(None, "loop")
        label = f"[[loop]] #{n + 1}" + (
            f" {table['name']!r}" if isinstance(table.get("name"), str) else ""
        )
        if "name" not in table:
            fail(head, f"{label} has no 'name'")
        for k, v in table.items():
            _check_key(
                k, v, known, read_f, analysis_f, lambda k=k, tid=tid: lines.key(tid, k), fail, label
            )
        merged = {**defaults, **table}
        match = merged.get("match", "*")
        match_t = (match,) if isinstance(match, str) else tuple(match)
        settings: dict[str, Any] = {k: merged[k] for k in _SIGNAL_KEYS if k in merged}
        settings["read"] = {k: merged[k] for k in read_f if k in merged}
        settings["analysis"] = {k: merged[k] for k in analysis_f if k in merged}
        try:  # the options' own cross-checks (u_min < u_max), with this table's line
            from .analyze import AnalysisOptions

            AnalysisOptions(**settings["analysis"])
        except ConfigError as err:
            fail(head, f"{label}: {err}")
        pattern = merged.get("tag_pattern")
        specs.append(LoopSpec(table["name"], match_t, settings, head, n, pattern))
    return BatchConfig(tuple(specs), path, sha)


def _check_key(
    key: str,
    value: Any,
    known: Sequence[str],
    read_f: Mapping[str, Any],
    analysis_f: Mapping[str, Any],
    line: Any,
    fail: Any,
    label: str,
) -> None:
    if key not in known:
        hint = _closest(key, known)
        fail(
            line(),
            f"{label}: unknown key {key!r}"
            + (f" (did you mean {hint!r}?)" if hint else f" (known: {', '.join(known)})"),
        )
    where = f"{label}: {key!r}"
    check = _KEY_CHECKS.get(key)
    if check is not None:
        msg = check(value, where)
    else:
        msg = _option_error(key, value, where, read_f.get(key, analysis_f.get(key)))
    if msg:
        fail(line(), msg)


def _name_error(value: Any, where: str) -> str | None:
    if not isinstance(value, str) or not value.strip():
        return f"{where} must be a non-empty string"
    if any(ord(c) < 32 for c in value) or len(value) > 100:
        return f"{where} must be one line of at most 100 characters"
    return None


def _match_error(value: Any, where: str) -> str | None:
    pats = [value] if isinstance(value, str) else value
    if not isinstance(pats, list) or not pats or not all(isinstance(p, str) and p for p in pats):
        return f"{where} must be a glob or a non-empty list of globs"
    for p in pats:
        if p.startswith("/") or ".." in p.split("/"):
            return f"{where}: {p!r} must be relative to the input folder"
        try:
            glob_regex(p)
        except re.error as err:
            return f"{where}: {p!r} is not a valid glob ({err})"
    return None


def _signal_error(value: Any, where: str) -> str | None:
    if not isinstance(value, str) or not value:
        return f"{where} must be a non-empty string (a column, tag or /topic.field)"
    return None


def _format_error(value: Any, where: str) -> str | None:
    from .io import FORMATS

    if not isinstance(value, str) or value not in FORMATS:
        return f"{where} must be one of {', '.join(FORMATS)}, not {value!r}"
    return None


def _tag_pattern_error(value: Any, where: str) -> str | None:
    return check_pattern(value, where)


# the keys that are not a field of ReadOptions or AnalysisOptions: their own checks
_KEY_CHECKS: dict[str, typing.Callable[[Any, str], str | None]] = {
    "name": _name_error,
    "match": _match_error,
    "u": _signal_error,
    "y": _signal_error,
    "sp": _signal_error,
    "y0_from": _signal_error,
    "format": _format_error,
    "tag_pattern": _tag_pattern_error,
}
_POSITIVE_KEYS = ("sample_time", "settle_tolerance", "baseline_periods", "gap_factor", "scan_time")


def _option_error(key: str, value: Any, where: str, tp: Any) -> str | None:
    """Why ``value`` does not fit the option ``key`` (annotated ``tp``), or None."""
    msg = _type_error(value, tp)
    if msg:
        return f"{where} {msg}"
    if key == "time_source" and (not isinstance(value, str) or value not in _TIME_SOURCES):
        return f"{where} must be one of {', '.join(_TIME_SOURCES)}, not {value!r}"
    if key == "timezone":
        import zoneinfo

        try:
            zoneinfo.ZoneInfo(value)
        except (zoneinfo.ZoneInfoNotFoundError, ValueError, OSError):  # (America: a folder)
            return f"{where}: {value!r} is not an IANA time zone (e.g. Europe/Amsterdam)"
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if not math.isfinite(value):
            return f"{where} must be finite"
        if key in _POSITIVE_KEYS and value <= 0:
            return f"{where} must be positive"
        if key == "min_settled_periods" and value < 1:
            return f"{where} must be at least 1"
    return None


def _type_error(value: Any, tp: Any) -> str | None:
    """Why ``value`` (a TOML value) does not fit the annotation ``tp``, or None."""
    if tp is Any or tp is None:
        return None
    args = typing.get_args(tp)
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        members = [a for a in args if a is not type(None)]
        errs = [_type_error(value, a) for a in members]
        return None if any(e is None for e in errs) else errs[0]
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"must be a number, not {_tname(value)}"
        return None
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            return f"must be an integer, not {_tname(value)}"
        return None
    if tp is bool:
        return None if isinstance(value, bool) else f"must be true or false, not {_tname(value)}"
    if tp is str:
        return None if isinstance(value, str) else f"must be a string, not {_tname(value)}"
    return None  # an annotation we do not know: the options class decides


def _tname(v: Any) -> str:
    return {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "an array",
        dict: "a table",
    }.get(type(v), type(v).__name__)


def _closest(key: str, known: Sequence[str]) -> str | None:
    import difflib

    m = difflib.get_close_matches(key, known, n=1, cutoff=0.7)
    return m[0] if m else None


# ---------------------------------------------------------------------------- globs


class Glob:
    """A compiled glob (:func:`glob_regex`), matched without backtracking: the string is read
    once, left to right, carrying the set of pattern positions that can be reached (an NFA),
    so that a match costs at most (length of the string) x (tokens of the pattern) steps,
    whatever the pattern (a regex of ``a*a*a*a*b`` backtracks exponentially on ``aaaa...``)."""

    # token kinds: a literal character, "?" (one character but /), "[...]", "*" (any run
    # without /), "**" (any run), "**/" (nothing, or any run ending in /)
    _LIT, _ONE, _SET, _STAR, _ANY, _DIRS = range(6)

    def __init__(self, pattern: str) -> None:
        self.pattern = pattern
        self.tokens = tuple(_glob_tokens(pattern))

    def _closure(self, states: set[int]) -> set[int]:
        """``states`` and what each reaches by matching nothing (a star is skippable)."""
        out, todo = set(states), list(states)
        while todo:
            i = todo.pop()
            if i < len(self.tokens) and self.tokens[i][0] in (self._STAR, self._ANY, self._DIRS):
                if i + 1 not in out:
                    out.add(i + 1)
                    todo.append(i + 1)
        return out

    def match(self, s: str) -> bool:
        """True when the whole of ``s`` matches."""
        toks, end = self.tokens, len(self.tokens)
        states = self._closure({0})
        for c in s:
            nxt: set[int] = set()
            for i in states:
                if i == end:
                    continue
                kind, arg = toks[i]
                if kind == self._LIT:
                    if c == arg:
                        nxt.add(i + 1)
                elif kind == self._ONE:
                    if c != "/":
                        nxt.add(i + 1)
                elif kind == self._SET:
                    if arg.match(c):
                        nxt.add(i + 1)
                elif kind == self._STAR:
                    if c != "/":
                        nxt.add(i)
                elif kind == self._ANY:
                    nxt.add(i)
                else:  # "**/": stay, and leave after a "/"
                    nxt.add(i)
                    if c == "/":
                        nxt.add(i + 1)
            if not nxt:
                return False
            states = self._closure(nxt)
        return end in states


def _glob_tokens(pattern: str) -> list[tuple[int, Any]]:
    """The tokens of :class:`Glob` (a ``[...]`` class as a one-character regex).

    Raises
    ------
    re.error
        An unterminated ``[``, or a class that is not valid.
    """
    i, n = 0, len(pattern)
    out: list[tuple[int, Any]] = []
    while i < n:
        c = pattern[i]
        if pattern.startswith("**", i):
            j = i + 2
            if j < n and pattern[j] == "/":
                out.append((Glob._DIRS, None))
                j += 1
            else:
                out.append((Glob._ANY, None))
            i = j
            continue
        if c == "*":
            out.append((Glob._STAR, None))
        elif c == "?":
            out.append((Glob._ONE, None))
        elif c == "[":
            j = pattern.find("]", i + 2 if pattern[i + 1 : i + 2] in ("!", "]") else i + 1)
            if j < 0:
                raise re.error("unterminated [")
            body = pattern[i + 1 : j]
            if body.startswith("!"):
                body = "^" + body[1:]
            # one character: a class cannot backtrack
            out.append((Glob._SET, re.compile("[" + body.replace("\\", "\\\\") + "]")))
            i = j + 1
            continue
        else:
            out.append((Glob._LIT, c))
        i += 1
    return out


@functools.lru_cache(maxsize=256)
def glob_regex(pattern: str) -> Glob:
    """Compile a glob: ``*`` and ``?`` within one path component, ``[...]`` a character class
    (``[!...]`` negated), ``**`` any number of folders.  (Despite the name, kept for its
    callers, a :class:`Glob`: no regex over the whole pattern, which could backtrack.)

    Raises
    ------
    re.error
        The pattern is not valid (an unterminated ``[``).
    """
    return Glob(pattern)


def _match(pattern: str, relpath: str) -> bool:
    target = relpath if "/" in pattern else relpath.rsplit("/", 1)[-1]
    return glob_regex(pattern).match(target)
