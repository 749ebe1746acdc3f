"""Log times and stamps: int64 nanoseconds (:func:`ns_array`), the implausible ones
(:func:`plausible_stamps`), the epoch and its datetime."""

from __future__ import annotations

import datetime as _dt
from collections.abc import Mapping
from typing import Any

import numpy as np

from ....records import Warning_


def ns_array(times: Any) -> np.ndarray:
    """Log times [ns] as int64.  A uint64 time beyond int64 (a damaged record) becomes -1,
    which :func:`plausible_stamps` drops."""
    if isinstance(times, np.ndarray) and times.dtype == np.int64:
        return times
    try:
        return np.asarray(times, dtype=np.int64)
    except OverflowError:
        a = np.asarray(times, dtype=np.uint64)
        out = a.astype(np.int64)
        out[a > np.uint64(np.iinfo(np.int64).max)] = -1
        return out


def plausible_stamps(
    times: Mapping[str, np.ndarray], path: str
) -> tuple[dict[str, np.ndarray], list[Warning_]]:
    """Per signal, the mask of the stamps [ns] that belong to the recording, and a warning for
    each signal that had others: negative stamps, and stamps far outside the recording
    (:func:`relayid.screen.stray_masks`: a log time of 0 or of 2262, a flipped bit), which
    would move the epoch and stretch the time base by years."""
    from ...._numerics.stray import stray_masks

    keys = list(times)
    arrs = [np.asarray(times[k]) for k in keys]
    ok = [a >= 0 for a in arrs]
    ref = min((float(np.min(a[m])) for a, m in zip(arrs, ok, strict=True) if m.any()), default=0)
    secs = [
        np.where(m, (a.astype(np.float64) - ref) / 1e9, np.nan)
        for a, m in zip(arrs, ok, strict=True)
    ]
    masks = {k: m & s for k, m, s in zip(keys, ok, stray_masks(secs), strict=True)}
    warns = []
    for k, a in zip(keys, arrs, strict=True):
        bad = a[~masks[k]]
        if bad.size:
            ex = ", ".join(_stamp_text(int(x)) for x in bad[:3])
            warns.append(
                Warning_(
                    "implausible-times",
                    f"{path}: {k}: dropped {bad.size} of {a.size} message(s) stamped far "
                    f"outside the recording ({ex}{', ...' if bad.size > 3 else ''}); they "
                    "would have moved its start",
                )
            )
    return masks, warns


def _stamp_text(ns: int) -> str:
    try:
        return _to_datetime(ns).isoformat()
    except (OverflowError, ValueError):
        return f"{ns} ns"


def _epoch_ns(t0: int) -> int:
    return t0 - t0 % 1000  # microseconds, so that the datetime epoch is exact


def _to_datetime(ns: int) -> _dt.datetime:
    return _dt.datetime(1970, 1, 1, tzinfo=_dt.timezone.utc) + _dt.timedelta(
        microseconds=ns // 1000
    )
