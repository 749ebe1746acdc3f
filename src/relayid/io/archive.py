"""How historians and loggers store a signal: the inverse of what relayid's readers undo.

A controller scans every ``Ts`` seconds; the archive keeps far less.  These functions turn a
scan-rate series ``(t, v)`` into what an archive holds, with each kept sample at its original
timestamp (historians timestamp an archived value with the scan that produced it):

* :func:`every_nth` -- a logger that keeps every n-th scan (a 1 s historian on a 100 ms loop),
  optionally starting at an offset (two signals stored at different phases);
* :func:`on_change` -- a step signal (a controller output) stored only when it changes;
* :func:`exception_report` -- PI-style exception reporting: a value is reported when it moves
  more than ``deadband`` from the last reported one (with the value just before it, as PI does,
  when ``with_previous``), plus a report at least every ``max_interval`` seconds;
* :func:`swinging_door` -- swinging-door compression (PI, AVEVA, Canary): an archived point is
  kept only when a straight line from the last archived point can no longer pass within
  ``deviation`` of every value since;
* :func:`round_significant` -- stored values rounded to ``digits`` significant digits.

They are used by the tests, the benchmarks and ``relayid simulate --store`` to write logs the
way users have them.  Each returns new arrays; the inputs are not changed.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "every_nth",
    "on_change",
    "exception_report",
    "swinging_door",
    "round_significant",
    "store",
    "store_series",
    "parse_store",
]


def every_nth(
    t: np.ndarray, v: np.ndarray, n: int, offset: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Every ``n``-th sample, starting at sample ``offset``."""
    if n < 1 or offset < 0:
        raise ValueError("every_nth: n must be >= 1 and offset >= 0")
    sl = slice(int(offset), None, int(n))
    return np.array(t[sl], float), np.array(v[sl], float)


def on_change(t: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The first sample and every sample whose value differs from the one before (a step
    signal stored on change; its timestamps are exact)."""
    v = np.asarray(v, float)
    keep = np.r_[True, v[1:] != v[:-1]] if v.size else np.zeros(0, bool)
    return np.array(t, float)[keep], v[keep]


def exception_report(
    t: np.ndarray,
    v: np.ndarray,
    deadband: float,
    *,
    with_previous: bool = True,
    max_interval: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """PI-style exception reporting with a ``deadband`` [units of v].

    A sample is reported when it differs from the last reported value by more than
    ``deadband``; with ``with_previous`` the sample before it is reported too (so that a
    straight line between reported values follows the signal), and with ``max_interval`` [s]
    a value is reported at least that often.  The first and the last sample are kept.
    """
    t = np.asarray(t, float)
    v = np.asarray(v, float)
    n = v.size
    if n == 0:
        return t.copy(), v.copy()
    keep = np.zeros(n, bool)
    keep[0] = keep[-1] = True
    last_v, last_t = v[0], t[0]
    for i in range(1, n):
        if abs(v[i] - last_v) > deadband or (
            max_interval is not None and t[i] - last_t >= max_interval
        ):
            keep[i] = True
            if with_previous:
                keep[i - 1] = True
            last_v, last_t = v[i], t[i]
    return t[keep], v[keep]


def swinging_door(
    t: np.ndarray, v: np.ndarray, deviation: float, *, max_interval: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Swinging-door compression with a compression ``deviation`` [units of v].

    From the last archived point ``A`` two "doors" pivot at ``A +- deviation``; each new value
    narrows the range of slopes a straight line from ``A`` may take and still pass within
    ``deviation`` of every value since ``A``.  When the range closes, the previous value is
    archived and becomes the new pivot.  The first and the last sample are always archived,
    so a flat stretch is stored as its two end points.  As in the classic algorithm the
    archived point is the last value itself, not a point on the doors, so the straight line
    between archived points passes within twice the deviation of every value (1.7 times on a
    smooth signal).  ``max_interval`` [s] archives a value
    at least that often (PI's CompMax).
    """
    t = np.asarray(t, float)
    v = np.asarray(v, float)
    n = v.size
    if n <= 2:
        return t.copy(), v.copy()
    keep = np.zeros(n, bool)
    keep[0] = keep[-1] = True
    a = 0
    lo, hi = -math.inf, math.inf
    i = 1
    while i < n:
        dt = t[i] - t[a]
        if dt <= 0:
            i += 1
            continue
        s_hi = (v[i] + deviation - v[a]) / dt  # steepest line through A within the band
        s_lo = (v[i] - deviation - v[a]) / dt
        new_lo, new_hi = max(lo, s_lo), min(hi, s_hi)
        too_long = max_interval is not None and dt > max_interval
        if (new_lo > new_hi or too_long) and i - 1 > a:
            a = i - 1
            keep[a] = True
            lo, hi = -math.inf, math.inf
            continue  # re-examine sample i against the new pivot
        lo, hi = new_lo, new_hi
        i += 1
    return t[keep], v[keep]


def round_significant(v: np.ndarray, digits: int) -> np.ndarray:
    """``v`` rounded to ``digits`` significant digits (as an archive that stores 4 digits)."""
    v = np.asarray(v, float)
    out: np.ndarray = v.copy()
    nz = (v != 0) & np.isfinite(v)
    mag = np.floor(np.log10(np.abs(v[nz])))
    scale = 10.0 ** (digits - 1 - mag)
    out[nz] = np.round(v[nz] * scale) / scale
    return out


def store(t: np.ndarray, v: np.ndarray, how: str) -> tuple[np.ndarray, np.ndarray]:
    """Apply a storage rule written as text (see :func:`parse_store`)."""
    kind, arg = parse_store(how)
    if kind == "scan":
        return np.array(t, float), np.array(v, float)
    if kind == "every":
        return every_nth(t, v, int(arg[0]), int(arg[1]) if len(arg) > 1 else 0)
    if kind == "on-change":
        return on_change(t, v)
    if kind == "deadband":
        return exception_report(t, v, arg[0])
    if kind == "swinging-door":
        return swinging_door(t, v, arg[0])
    raise ValueError(f"unknown storage {how!r}")  # pragma: no cover - parse_store checks


def parse_store(how: str) -> tuple[str, tuple[float, ...]]:
    """Parse ``scan``, ``every:N[:OFFSET]``, ``on-change``, ``deadband:X`` or
    ``swinging-door:X`` (numbers parsed, never evaluated).

    Raises
    ------
    ValueError
        Anything else.
    """
    parts = how.strip().split(":")
    kind = parts[0].strip().lower()
    try:
        args = tuple(float(p) for p in parts[1:])
    except ValueError:
        raise ValueError(f"storage {how!r}: the arguments must be numbers") from None
    need = {"scan": (0, 0), "on-change": (0, 0), "every": (1, 2), "deadband": (1, 1)}
    need["swinging-door"] = (1, 1)
    if kind not in need:
        raise ValueError(
            f"unknown storage {how!r} (scan, every:N[:OFFSET], on-change, deadband:X, "
            "swinging-door:X)"
        )
    lo, hi = need[kind]
    if not lo <= len(args) <= hi or not all(math.isfinite(a) and a >= 0 for a in args):
        raise ValueError(f"storage {how!r}: wrong number or sign of arguments")
    if kind == "every" and (args[0] < 1 or args[0] != int(args[0])):
        raise ValueError(f"storage {how!r}: N must be a whole number >= 1")
    return kind, args


def store_series(
    t: np.ndarray,
    signals: dict[str, tuple[np.ndarray, str]],
    *,
    digits: int | None = None,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Store several scan-rate signals sampled at ``t``, each by its own rule.

    ``signals`` maps a name to ``(values, rule)`` (a rule of :func:`parse_store`); ``digits``
    rounds every stored value to that many significant digits (after the rule has chosen the
    samples, as an archive that keeps a value rounds it).  Returns ``{name: (t, values)}`` for
    the writers of :mod:`relayid.io.writers`.
    """
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for name, (v, rule) in signals.items():
        ts, vs = store(t, v, rule)
        if digits is not None:
            vs = round_significant(vs, digits)
        out[name] = (ts, vs)
    return out
