"""Integrals and interpolation of sampled signals (each signal on its own timestamps)."""

from __future__ import annotations

import numpy as np

__all__ = ["integrate_linear", "integrate_step", "interp_at"]


def integrate_linear(t: np.ndarray, v: np.ndarray, a: float, b: float) -> float:
    """``int_a^b v dt`` of a signal linear between samples (trapezoid, interpolated ends)."""
    if b <= a:
        return 0.0
    i0, i1 = np.searchsorted(t, [a, b], side="right")
    tt = np.concatenate(([a], t[i0:i1], [b]))
    ends = interp_at(np.array([a, b]), t, v)
    vv = np.concatenate(([ends[0]], v[i0:i1], [ends[1]]))
    return float(np.sum(0.5 * (vv[1:] + vv[:-1]) * np.diff(tt)))


def integrate_step(t: np.ndarray, v: np.ndarray, a: float, b: float) -> float:
    """``int_a^b v dt`` of a step-hold signal: ``v[k]`` holds on ``[t[k], t[k+1])``.

    Before the first sample the first value is assumed.
    """
    if b <= a:
        return 0.0
    i0 = max(int(np.searchsorted(t, a, side="right")) - 1, 0)
    i1 = int(np.searchsorted(t, b, side="left"))
    edges = np.concatenate(([a], t[i0 + 1 : i1], [b]))
    vals = v[i0 : i0 + edges.size - 1]
    return float(np.sum(vals * np.diff(edges)))


def interp_at(q: np.ndarray, t: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``np.interp(q, t, v)`` for a few ``q`` in a long signal: a binary search per point,
    ``O(len(q) log len(t))`` (``np.interp`` costs ``O(len(t))`` a call, 10 ms on a month at
    1 s, and the bisections call it thousands of times)."""
    q = np.asarray(q, float)
    if t.size < 2:
        return np.full(q.shape, float(v[0]) if v.size else np.nan)
    j = np.clip(np.searchsorted(t, q, side="right") - 1, 0, t.size - 2)
    t0, t1 = t[j], t[j + 1]
    # (a zero-width interval is reached only through the clips: at a repeated last instant,
    # q >= t1, the value after the step, as np.interp gives it; before a repeated first, v[0])
    step = (q >= t1).astype(float)
    w = np.clip(np.where(t1 > t0, (q - t0) / np.where(t1 > t0, t1 - t0, 1.0), step), 0.0, 1.0)
    out: np.ndarray = v[j] + w * (v[j + 1] - v[j])
    return out
