"""A string time column: numbers written as strings, ISO 8601 by Arrow's own cast (the fast
path), or the first historian style (:mod:`.styles`) that half of a sample matches."""

from __future__ import annotations

import re
from typing import Any

import numpy as np

from ....errors import ReaderError
from ..values import NUMBER, arrow_numpy, decimal_strings
from .columns import _numeric_times
from .record import Times
from .styles import _Y_MAX, _Y_MIN, STYLES, _parse_styled, sample_zone

_NUMBER = re.compile(r"^\s*[+-]?(\d+([.,]\d*)?|[.,]\d+)([eE][+-]?\d+)?\s*$")


def _sample(strings: Any, k: int = 200) -> list[str]:
    import pyarrow.compute as pc

    nn = pc.drop_null(strings)
    n = len(nn)
    if n <= k:
        vals = nn.to_pylist()
    else:
        vals = nn.slice(0, k // 2).to_pylist() + nn.slice(n - k // 2).to_pylist()
    return [v for v in vals if v]


def _string_times(s: Any, *, path: str, name: str, unit: str | None) -> Times:
    """A string time column: numbers, ISO 8601 (Arrow's cast), or the first style of
    :data:`STYLES` that half of a sample of the values match."""
    sample = _sample(s)
    if not sample:
        raise ReaderError(f"{path}: time column {name!r} has no values")
    nums = sum(1 for v in sample if _NUMBER.match(v))
    if nums >= 0.9 * len(sample):
        return _number_string_times(s, sample, unit)
    iso = _iso_times(s, sample)
    if iso is not None:
        return iso
    for style, regex in STYLES:
        hits = sum(1 for v in sample if re.match(regex, v))
        if hits >= 0.5 * len(sample):
            out = _parse_styled(s, style, regex, path, name)
            out.bad_examples = _bad_examples(s, out.valid)
            return out
    raise ReaderError(
        f"{path}: cannot read the times in column {name!r} (e.g. {sample[0]!r}); "
        "expected ISO 8601, a historian style like '05-Mar-2026 08:00:00.000', epoch or seconds"
    )


def _number_string_times(s: Any, sample: list[str], unit: str | None) -> Times:
    """Numbers written as strings (a decimal comma allowed): epoch or relative times; integers
    exactly if the sample is all integers."""
    import pyarrow as pa
    import pyarrow.compute as pc

    s2, okn, vals = decimal_strings(s, NUMBER)
    if all(re.fullmatch(r"[+-]?\d+", v) for v in sample) and okn.any():
        ints = pc.cast(pc.if_else(pc.match_substring_regex(s2, r"^[+-]?\d+$"), s2, "0"), pa.int64())
        vals_i = np.asarray(arrow_numpy(ints), dtype=np.int64)
        out = _numeric_times(vals_i, okn, unit)
    else:
        out = _numeric_times(vals, okn, unit)
    out.bad_examples = _bad_examples(s, out.valid)
    return out


def _iso_times(s: Any, sample: list[str]) -> Times | None:
    """The fast path: ISO 8601 times read by Arrow's own cast, if the sample is all ISO 8601,
    all or none with a UTC offset, and the cast reads every value; else ``None``."""
    import pyarrow as pa
    import pyarrow.compute as pc

    iso_re = STYLES[0][1]
    if not all(re.match(iso_re, v) for v in sample):
        return None
    zoned = [bool(re.search(r"(Z|UTC|GMT|[+-]\d{2}(:?\d{2})?)$", v)) for v in sample]
    tz = "UTC" if all(zoned) else None
    if not (all(zoned) or not any(zoned)):
        return None
    try:
        arr_ns = pc.cast(s, pa.timestamp("ns", tz=tz))
        valid = np.asarray(arrow_numpy(arr_ns.is_valid()), dtype=bool)
        # Arrow's cast wraps a year outside int64 nanoseconds (9999 -> 1815): not a time
        year = np.asarray(
            arrow_numpy(pc.cast(pc.utf8_slice_codeunits(s, 0, 4), pa.int64()), fill=_Y_MIN)
        )
        valid &= (year >= _Y_MIN) & (year <= _Y_MAX)
        ns = np.asarray(
            arrow_numpy(arr_ns.cast(pa.int64()), fill=0),
            dtype=np.int64,
        )
        return Times(
            "utc" if tz else "naive",
            valid,
            ns=ns,
            style="ISO 8601" + (" with UTC offset" if tz else ""),
            zone=sample_zone(sample) if tz else None,
        )
    except (pa.ArrowInvalid, pa.ArrowNotImplementedError):
        return None  # some bad values or an unusual spelling: the regex parser


def _bad_examples(strings: Any, valid: np.ndarray, k: int = 3) -> list[str]:
    bad = np.flatnonzero(~valid)[:k]
    return [str(strings[int(i)].as_py()) for i in bad]
