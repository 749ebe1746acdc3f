"""A phase split where the switching level of ``e`` changes (an input bias applied): the walk
of the switches' level brackets (:class:`_LevelWalk`) and the cut of the phase at its finds."""

from __future__ import annotations

import numpy as np

from .. import switching as _sw
from ..records import Recording
from .baseline import _Baseline
from .levels import _Phase, _raw_jumps
from .switches import _action, _Mode


def _threshold_phases(rec: Recording, ph: _Phase, base: _Baseline, mode: _Mode) -> list[_Phase]:
    """Split a phase where the switching level of e changes (an input bias applied).

    Each switch brackets its level between the errors at the two ends of its time bracket
    (one scan on a scan-rate log, one log interval on a coarse one).  A switch whose bracket
    lies clear of the running level (the intersection of the brackets of the last three
    switches of its direction) by more than the tolerance, followed by another of the same
    direction on the same side, starts a new phase: a coarse log widens the brackets, not the
    level.
    """
    if ph.up.size < 4 or ph.down.size < 4:
        return [ph]
    action = _action(rec, ph)
    times = np.r_[ph.up, ph.down]
    kinds = np.r_[np.ones(ph.up.size, int), -np.ones(ph.down.size, int)]
    order = np.argsort(times)
    times, kinds = times[order], kinds[order]
    br = _sw.brackets(rec, times, base.y0, action, **mode.kwargs())  # type: ignore[arg-type]
    seg = rec.y.window(ph.start, ph.end).values
    a = 0.5 * float(np.ptp(seg)) if seg.size else 0.0
    tol = max(0.05 * a, 5.0 * base.noise_std)
    cuts = _LevelWalk(br).cuts(times, kinds, tol)
    if not cuts:
        return [ph]
    return _split_phase(rec, ph, cuts)


class _LevelWalk:
    """The brackets of the switching level of a phase's switches, in time order, widened by
    half the rounding step of y, walked for a change of the level (:func:`_threshold_phases`)."""

    def __init__(self, br: _sw.Brackets) -> None:
        self.lo_a = np.minimum(br.e_lo, br.e_hi) - br.half_step
        self.hi_a = np.maximum(br.e_lo, br.e_hi) + br.half_step
        self.mid_a = 0.5 * (self.lo_a + self.hi_a)

    def cuts(self, times: np.ndarray, kinds: np.ndarray, tol: float) -> list[float]:
        """[s] the switches that start a new phase: clear of the running level of their
        direction by more than ``tol``, and the next switch of that direction on the same side.

        The running level of a direction is :meth:`_levels` of its last three switches since
        the last cut; the walk is taken a stretch at a time (from one cut to the next), each
        stretch in a few array operations (a loop over the switches cost 0.15 s for the 6,663
        switches of a 2 M-sample log)."""
        cuts: list[float] = []
        kinds = np.asarray(kinds)
        next_same = np.asarray(_next_same(kinds), dtype=np.int64)
        s = 0
        while s < times.size:
            k = self._first_cut(kinds, next_same, s, tol)
            if k < 0:
                break
            cuts.append(float(times[k]))
            s = k  # the walk starts afresh at the cut: its switch is the first of its level
        return cuts

    def _first_cut(self, kinds: np.ndarray, next_same: np.ndarray, s: int, tol: float) -> int:
        """The first switch after ``s`` that starts a new phase (-1: none) when the level
        ranges are those of the switches from ``s`` on."""
        best = -1
        for kd in (1, -1):
            idx = s + np.flatnonzero(kinds[s:] == kd)
            if idx.size < 3:
                continue
            r_lo, r_hi = self._levels(idx)
            k = idx[2:]
            dev = self._outside(k, r_lo, r_hi)
            q = next_same[k]
            dq = self._outside(np.maximum(q, 0), r_lo, r_hi)
            cut = (np.abs(dev) > tol) & (q >= 0) & (np.abs(dq) > tol) & ((dq > 0) == (dev > 0))
            hit = np.flatnonzero(cut)
            if hit.size and (best < 0 or k[hit[0]] < best):
                best = int(k[hit[0]])
        return best

    def _levels(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """For each switch ``idx[j]``, ``j >= 2``, the level its direction's last three
        switches before it allow (two for ``j = 2``): their brackets' intersection, or the span
        of their middles when noise leaves it empty."""
        lo, hi, mid = self.lo_a[idx], self.hi_a[idx], self.mid_a[idx]
        prev = [slice(1, -1), slice(0, -2)]  # the switches j-1 and j-2 before switch j >= 2
        ll = np.maximum(lo[prev[0]], lo[prev[1]])
        hh = np.minimum(hi[prev[0]], hi[prev[1]])
        m_lo = np.minimum(mid[prev[0]], mid[prev[1]])
        m_hi = np.maximum(mid[prev[0]], mid[prev[1]])
        # switch j - 3, from j = 3 on
        ll[1:] = np.maximum(ll[1:], lo[:-3])
        hh[1:] = np.minimum(hh[1:], hi[:-3])
        m_lo[1:] = np.minimum(m_lo[1:], mid[:-3])
        m_hi[1:] = np.maximum(m_hi[1:], mid[:-3])
        meet = ll <= hh
        return np.where(meet, ll, m_lo), np.where(meet, hh, m_hi)

    def _outside(self, q: np.ndarray, ref_lo: np.ndarray, ref_hi: np.ndarray) -> np.ndarray:
        """Signed distance of brackets ``q`` from the level ranges (0 where they meet)."""
        lo, hi = self.lo_a[q], self.hi_a[q]
        return np.where(lo > ref_hi, lo - ref_hi, np.where(hi < ref_lo, hi - ref_lo, 0.0))


def _next_same(kinds: np.ndarray) -> list[int]:
    """The next switch of the same direction after each (-1: none)."""
    # (one pass from the end: linear)
    next_same = [-1] * kinds.size
    last = {1: -1, -1: -1}
    for k in range(kinds.size - 1, -1, -1):
        kd = int(kinds[k])
        next_same[k] = last[kd]
        last[kd] = k
    return next_same


def _split_phase(rec: Recording, ph: _Phase, cuts: list[float]) -> list[_Phase]:
    """``ph`` cut at the instants ``cuts`` [s] where its switching level changed."""
    out = []
    edges = [ph.start, *cuts, ph.end]
    for a0, b0 in zip(edges[:-1], edges[1:], strict=True):
        up = ph.up[(ph.up >= a0) & (ph.up < b0)]
        down = ph.down[(ph.down >= a0) & (ph.down < b0)]
        # the switch that shows the new threshold opens the new phase; it is not a relay
        # switch of the settled oscillation of either phase
        if a0 != ph.start:
            up, down = up[up > a0], down[down > a0]
        out.append(
            _Phase(
                a0,
                b0,
                ph.u_hi,
                ph.u_lo,
                up,
                down,
                _raw_jumps(rec.u, a0, b0),
                int(up.size + down.size),
                ph.chatter.within(a0, b0) if ph.chatter is not None else None,
            )
        )
    return out
