"""Plausibility of the samples, before anything is estimated from them.

A corrupted chunk, a flipped bit or a sensor fault puts a few samples where no process goes
(two samples at +-1e300 once gave Kp = -1.9e297; a ROS 1 chunk with y jumping from 20 to 116,
Kp = -914).  :func:`screen` drops such **wild samples** and says how many and where:

* a sample of any signal stamped far outside the recording (:func:`stray_masks`) is dropped
  and the time base starts at the first sample left;
* a sample of ``u`` or ``y`` is wild when it is absurd for its signal (more than ``ABSURD``
  times the signal's typical magnitude: 9.2e18 in a valve position, 1e300), or when it lies more
  than ``WILD_RANGES`` times the signal's robust range (from the ``max(3, 0.1 %)``-th smallest
  to the as-many-th largest value) outside that range in a short, isolated run: at most
  ``WILD_RUN`` consecutive samples with no other such sample within ``WILD_ISOLATION``
  samples (a corrupted chunk, a spike).  A relay test in a
  month of quiet operation lies far outside the month's robust range too (its samples are
  fewer than the 0.1 % the quantiles cut), but it is a long run, or many short ones close
  together when the historian stored few samples of each swing: it is kept.

And it refuses what relayid's numerics cannot carry, with a message that says why, instead of
an overflow deep inside a fit:

* values whose magnitude or range is beyond ``1e100`` (or both below ``1e-100``): rescale
  the signal -- unless a minority of the samples lie beyond ``1e100`` (2 % at 1e300): they
  are named as out-of-range samples, with their count, values and times;
* times spanning more than ``1e10`` s (317 years): a time unit the reader could not tell (an
  epoch in picoseconds read as seconds).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np

from ._numerics.stray import STRAY_MIN_S as STRAY_MIN_S
from ._numerics.stray import STRAY_SPANS as STRAY_SPANS
from ._numerics.stray import stray_limits_sorted as stray_limits_sorted
from ._numerics.stray import stray_masks
from .errors import AnalysisError
from .records import Recording, Warning_

__all__ = [
    "screen",
    "WILD_RANGES",
    "WILD_RUN",
    "WILD_ISOLATION",
    "ABSURD",
    "MAX_MAGNITUDE",
    "MAX_SPAN_S",
    "check_levels",
]

#: a short, isolated run of samples beyond the robust range of its signal by this many ranges
#: is wild
WILD_RANGES = 10.0
#: at most this many consecutive samples ...
WILD_RUN = 5
#: ... with no other sample beyond the range within this many samples on either side
WILD_ISOLATION = 50
#: a sample beyond this many times the signal's magnitude (its largest robust quantile in
#: absolute value, at least 1) is wild wherever it lies
ABSURD = 1e6
#: values (or their range) beyond this, or a range below its inverse, are refused
MAX_MAGNITUDE = 1e100
#: a recording spanning more than this [s] is in a time unit that is not seconds
MAX_SPAN_S = 1e10


def screen(rec: Recording) -> Recording:
    """``rec`` without samples stamped far outside it (``implausible-times``) and without wild
    samples of ``u`` and ``y`` (``wild-samples``).

    Raises
    ------
    AnalysisError
        Values or times beyond what the estimators can carry (see the module doc).
    """
    path = rec.source.path
    warns: list[Warning_] = []
    rec = _stray_times(rec, warns)
    signals = dict(rec.signals)
    for role in ("u", "y"):
        s = signals.get(role)
        if s is None or s.values.size == 0:
            continue
        v = s.values
        span = float(s.t[-1] - s.t[0]) if s.t.size else 0.0
        if not span <= MAX_SPAN_S:
            raise AnalysisError(
                f"{path}: the times of {role} span {span:.3g} s ({span / 3.156e7:.3g} years): "
                "not seconds -- give the time unit (a column name with [ms], [us], [ns]) or "
                "check the time column"
            )
        if v.size < 20:
            continue
        # robust range: the order statistics that leave out k = max(3, 0.1 %) samples at each
        # end (interpolated 0.1 % quantiles of 900 samples take in a single wild one)
        k = max(3, v.size // 1000)
        lo, hi = _robust_ends(v, k)
        rng = float(hi - lo)
        big = max(abs(float(lo)), abs(float(hi)), rng)
        if not big <= MAX_MAGNITUDE:
            _out_of_range(rec, role, s)
        if not big <= MAX_MAGNITUDE or (0 < rng < 1 / MAX_MAGNITUDE and big < 1 / MAX_MAGNITUDE):
            raise AnalysisError(
                f"{path}: {role} {s.name!r} holds values of {big:.3g}: relayid's estimators "
                f"need a magnitude and range below {MAX_MAGNITUDE:g}, not all below "
                f"{1 / MAX_MAGNITUDE:g} (rescale the signal)"
            )
        if rng <= 0:
            continue
        wild = _wild(v, float(lo), float(hi))
        n = int(np.count_nonzero(wild))
        if n == 0:
            continue
        where = s.t[wild]
        at = ", ".join(_at(rec, float(x)) for x in where[:3]) + (", ..." if n > 3 else "")
        ex = ", ".join(f"{x:.3g}" for x in v[wild][:3])
        warns.append(
            Warning_(
                "wild-samples",
                f"{path}: {role} {s.name!r}: dropped {n} of {v.size} samples far outside its "
                f"range {float(lo):.4g} to {float(hi):.4g} (values {ex}{', ...' if n > 3 else ''}"
                f" at {at}): a corrupted record or a sensor fault, not the process",
            )
        )
        signals[role] = replace(s, t=s.t[~wild], values=v[~wild])
    if not warns:
        return rec
    return replace(rec, signals=signals, warnings=tuple(rec.warnings) + tuple(warns))


def _robust_ends(v: np.ndarray, k: int) -> tuple[Any, Any]:
    """The ``k``-th smallest and ``k``-th largest values of ``v`` (0-based), as
    ``np.partition(v, (k, v.size - 1 - k))`` gives them.  Of a long signal with no NaN or inf
    each is taken among the values beyond a bound that a strided sample's order statistics
    put past it (counted: the bound is used only when enough values lie beyond it), a few
    thousand values instead of the whole signal (a month at 1 s: 2.6 M values, 20-40 ms a
    signal for the partition of all of them)."""
    n = v.size
    if n >= 100_000 and math.isfinite(float(np.sum(v))):  # (no NaN, no inf)
        step = n // 20_000
        sub = np.array(v[::step])
        r = min(sub.size // 2 - 1, 2 * (k // step) + 50)
        cand = np.partition(sub, (r, sub.size - 1 - r))
        below = v <= cand[r]
        above = v >= cand[sub.size - 1 - r]
        c_lo, c_hi = int(np.count_nonzero(below)), int(np.count_nonzero(above))
        if k < c_lo < n // 4 and k < c_hi < n // 4:
            lo = np.partition(v[below], k)[k]
            hi = np.partition(v[above], c_hi - 1 - k)[c_hi - 1 - k]
            return lo, hi
    lo, hi = np.partition(v, (k, n - 1 - k))[[k, n - 1 - k]]
    return lo, hi


def _out_of_range(rec: Recording, role: str, s: Any) -> None:
    """Refuse samples beyond ``MAX_MAGNITUDE`` that are too many to be dropped as wild (more
    than the 0.1 % the robust range leaves out) but a minority: they are named as such, not
    answered with "rescale the signal" (2 % of samples at 1e300).

    Raises
    ------
    AnalysisError
        When less than half of the samples are beyond the bound (else the caller's message).
    """
    v = s.values
    with np.errstate(invalid="ignore"):
        out = ~(np.abs(v) <= MAX_MAGNITUDE)
    n = int(np.count_nonzero(out))
    if not 0 < n < v.size / 2:
        return
    at = ", ".join(_at(rec, float(x)) for x in s.t[out][:3]) + (", ..." if n > 3 else "")
    ex = ", ".join(f"{x:.3g}" for x in v[out][:3]) + (", ..." if n > 3 else "")
    raise AnalysisError(
        f"{rec.source.path}: {role} {s.name!r}: {n} of {v.size} samples ({100 * n / v.size:.2g} "
        f"%) are out of range, beyond {MAX_MAGNITUDE:g} (values {ex} at {at}): corrupted records "
        "or a sensor fault, too many to drop as wild samples -- remove them from the recording "
        "or analyse a window without them (--start/--end)"
    )


def check_levels(rec: Recording, levels: dict[str, float | None]) -> None:
    """Refuse a given baseline or limit of ``u`` (``u0``, ``u_min``, ``u_max``) or ``y``
    (``y0``) beyond ``ABSURD`` times the magnitude of its signal (``--u0 1e300`` overflowed
    deep inside the fits; ``--y0 1e100`` gave NaN degrees of freedom).

    Raises
    ------
    ConfigError
        One line naming the option, the signal and its range.
    """
    from .errors import ConfigError

    for name, x in levels.items():
        if x is None:
            continue
        role = "y" if name == "y0" else "u"
        s = rec.signals.get(role)
        if s is None or s.values.size == 0:
            continue
        lo, hi = float(np.min(s.values)), float(np.max(s.values))
        scale = max(abs(lo), abs(hi), hi - lo, 1.0)
        if not abs(x) <= ABSURD * scale:
            raise ConfigError(
                f"{rec.source.path}: {name} = {x:g} is beyond {ABSURD:g} times the magnitude of "
                f"{role} {s.name!r} (its values {lo:.4g} "
                f"to {hi:.4g}): not a level of this signal"
            )


def _wild(v: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """The mask of the wild samples of ``v`` (time order), its robust quantiles ``lo``, ``hi``
    (the rule in the module doc)."""
    rng = hi - lo
    scale = max(abs(lo), abs(hi), 1.0)
    big = ABSURD * scale
    with np.errstate(invalid="ignore"):
        # (masks only, no array of |v|: the same samples, NaN and inf too)
        wild = v >= -big
        wild &= v <= big
        np.logical_not(wild, out=wild)
        far = v < lo - WILD_RANGES * rng
        far |= v > hi + WILD_RANGES * rng
    if not np.any(far) or not np.any(far & ~wild):
        out_: np.ndarray = wild
        return out_
    far |= wild
    # runs of consecutive far samples, and the gap to the next far sample on either side
    far_idx = np.flatnonzero(far)
    brk = np.flatnonzero(np.diff(far_idx) > 1)
    starts = far_idx[np.r_[0, brk + 1]]
    ends = far_idx[np.r_[brk, far_idx.size - 1]]
    gap_before = np.r_[np.inf, starts[1:] - ends[:-1] - 1]
    gap_after = np.r_[starts[1:] - ends[:-1] - 1, np.inf]
    short = (ends - starts + 1 <= WILD_RUN) & (gap_before > WILD_ISOLATION)
    short &= gap_after > WILD_ISOLATION
    # the runs are disjoint, so the running sum of their edges is 0 or 1: int8 (a byte a
    # sample, not the 41 MB of int64 a month at 1 s would take)
    edge = np.zeros(v.size + 1, np.int8)
    edge[starts[short]] = 1
    edge[ends[short] + 1] = -1
    out_ = wild | (np.cumsum(edge[:-1], dtype=np.int8) > 0)
    return out_


def _stray_times(rec: Recording, warns: list[Warning_]) -> Recording:
    """``rec`` without samples stamped far outside the recording (:func:`stray_masks`;
    ``implausible-times``), its time base starting at the first sample that is left: a stray
    stamp in 1999 or 2262 must not move the epoch.  (The ROS and MCAP readers apply the same
    rule to their stamps, before they choose the epoch.)"""
    roles = list(rec.signals)
    masks = dict(zip(roles, stray_masks([rec.signals[r].t for r in roles]), strict=True))
    signals = dict(rec.signals)
    changed = False
    for role, s in rec.signals.items():
        m = masks[role]
        n = int(m.size - np.count_nonzero(m))
        if n == 0:
            continue
        changed = True
        at = ", ".join(_at(rec, float(x)) for x in s.t[~m][:3]) + (", ..." if n > 3 else "")
        warns.append(
            Warning_(
                "implausible-times",
                f"{rec.source.path}: {role} {s.name!r}: dropped {n} of {m.size} samples "
                f"stamped far outside the recording ({at}): a corrupted timestamp",
            )
        )
        signals[role] = replace(s, t=s.t[m], values=s.values[m])
    if not changed:
        return rec
    t0 = min(float(s.t[0]) for s in signals.values() if s.t.size)
    epoch = rec.epoch
    if epoch is not None and t0 != 0.0:
        import datetime as dt

        shift = round(t0 * 1e6) / 1e6  # (the epoch to the microsecond, as the readers keep it)
        epoch = epoch + dt.timedelta(microseconds=round(t0 * 1e6))
        signals = {r: replace(s, t=s.t - shift) for r, s in signals.items()}
    return replace(rec, signals=signals, epoch=epoch)


def _at(rec: Recording, t: float) -> str:
    when = rec.time_at(t) if rec.epoch is not None else None
    return f"{t:.6g} s" + (f" ({when})" if when else "")


def period_unit_warning(pu: float) -> Warning_ | None:
    """A relay period of more than a week is a time unit that is not seconds."""
    if math.isfinite(pu) and pu > 7 * 86400:
        return Warning_(
            "implausible-time-unit",
            f"the relay's period is {pu:.3g} s ({pu / 86400:.3g} days): are the timestamps in "
            "another unit than the reader took (ps, ns, ms)?",
        )
    return None
