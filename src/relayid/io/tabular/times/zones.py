"""Naive local wall-clock times to UTC (:func:`localize`, ``--timezone``): the zone's offset
changes, ambiguous times by the data order, non-existent ones with the offset before."""

from __future__ import annotations

import datetime as _dt
from typing import Any

import numpy as np

from ....errors import ReaderError
from ....records import Warning_
from .record import NS


def _zone(tz: str, path: str) -> Any:
    from ...._zones import zone_of

    try:
        return zone_of(tz)
    except ValueError as err:
        raise ReaderError(f"{path}: {err}") from None


def _transitions(zone: Any, lo_s: int, hi_s: int) -> tuple[list[int], list[int]]:
    """UTC instants [s] of offset changes in ``[lo_s, hi_s]`` and the offsets [s] around them.

    Returns ``(T, offsets)``, ``len(offsets) == len(T) + 1``: ``offsets[j]`` is in force before
    ``T[j]``.
    """
    utc = _dt.timezone.utc

    def off(s: int) -> int:
        o = _dt.datetime.fromtimestamp(s, tz=utc).astimezone(zone).utcoffset()
        return int(o.total_seconds()) if o is not None else 0

    step = 3600 if hi_s - lo_s < 3 * 366 * 86400 else 86400
    grid = list(range(lo_s, hi_s + step, step))
    offs = [off(s) for s in grid]
    T: list[int] = []
    offsets: list[int] = [offs[0]]
    for i in range(1, len(grid)):
        if offs[i] != offs[i - 1]:
            a, b = grid[i - 1], grid[i]  # off(a) != off(b): bisect to the second
            while b - a > 1:
                mid = (a + b) // 2
                if off(mid) == offs[i - 1]:
                    a = mid
                else:
                    b = mid
            T.append(b)
            offsets.append(offs[i])
    return T, offsets


def localize(
    wall_ns: np.ndarray, tz: str, *, path: str, name: str
) -> tuple[np.ndarray, list[Warning_]]:
    """Naive local wall-clock times [ns] of one signal, in data order -> UTC [ns].

    Ambiguous times (the repeated hour) are resolved by the data order, see the module
    docstring; non-existent times get the offset in force before the change.
    """
    zone = _zone(tz, path)
    notes: list[Warning_] = []
    if wall_ns.size == 0:
        return wall_ns.copy(), notes
    lo = int(wall_ns.min() // NS) - 2 * 86400
    hi = int(wall_ns.max() // NS) + 2 * 86400
    T, offsets = _transitions(zone, lo, hi)
    o = np.asarray(offsets, dtype=np.int64) * NS
    if not T:
        return wall_ns - o[0], notes
    t = np.asarray(T, dtype=np.int64) * NS
    local_start = t + o[1:]  # local wall time at which segment j (after T[j-1]) starts
    seg = np.searchsorted(local_start, wall_ns, side="right")  # 0 .. len(T)
    utc = wall_ns - o[seg]
    for j in range(len(T)):
        a, b = o[j], o[j + 1]  # offset before and after T[j]
        if b > a:  # spring forward: wall times in [T+a, T+b) do not exist
            gap = (wall_ns >= t[j] + a) & (wall_ns < t[j] + b)
            if gap.any():
                utc[gap] = wall_ns[gap] - a
                when = _dt.datetime.fromtimestamp(int(t[j] // NS), tz=_dt.timezone.utc)
                notes.append(
                    Warning_(
                        "nonexistent-local-times",
                        f"{path}: {int(gap.sum())} samples of {name!r} have local times that "
                        "do not "
                        f"exist in {tz} (clocks went forward at {when.isoformat()}); read with the "
                        "offset before the change",
                    )
                )
        elif b < a:  # fall back: wall times in [T+b, T+a) happen twice
            amb = np.flatnonzero((wall_ns >= t[j] + b) & (wall_ns < t[j] + a))
            if amb.size == 0:
                continue
            early = wall_ns[amb] - a
            late = wall_ns[amb] - b
            prev_amb = np.concatenate(([False], np.diff(amb) == 1))
            steps = np.flatnonzero(prev_amb & (np.diff(wall_ns[amb], prepend=wall_ns[amb][0]) <= 0))
            if steps.size:
                s0 = steps[0]
                choice = np.where(np.arange(amb.size) < s0, early, late)
            else:
                choice = early
                when = _dt.datetime.fromtimestamp(int(t[j] // NS), tz=_dt.timezone.utc)
                notes.append(
                    Warning_(
                        "ambiguous-local-times",
                        f"{path}: {amb.size} samples of {name!r} fall in the repeated hour of {tz} "
                        f"(clocks went back at {when.isoformat()}) and their order does not tell "
                        "which pass; read as the first pass (summer time)",
                    )
                )
            utc[amb] = choice
    return utc, notes
