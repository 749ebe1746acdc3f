"""The relay levels of a run and its phases of constant levels (step 2 of
:mod:`relayid.segment`): the level ``u`` holds after each transition, the cuts where the levels
change (an output bias applied), and each phase's span and relay switches."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._numerics import ranges as _rg
from ..errors import NoRelayTestError
from ..records import Signal
from .runs import _Run


def _held_level(u: Signal, i0: int, i1: int) -> float:
    """Median of u over samples i0 .. i1-1 (the value held after a jump at i0)."""
    return float(np.median(u.values[i0 : max(i1, i0 + 1)]))


@dataclass(frozen=True)
class _Phase:
    """Relay switches of one phase (constant relay levels and switching thresholds)."""

    start: float  # [s] the transition into the phase
    end: float  # [s] the transition out of it, or the end of the data
    u_hi: float
    u_lo: float
    up: np.ndarray  # [s] rising relay switches
    down: np.ndarray  # [s] falling relay switches
    jumps: int  # raw jumps of u in the phase (chatter included)
    transitions: int
    chatter: _Chatter | None = None  # the bursts merged or dropped in the phase (None: none)


@dataclass(frozen=True)
class _Chatter:
    """The bursts of switching on noise merged into a phase's transitions, and dropped."""

    merged: np.ndarray  # [s] the first jump of each burst merged into one transition
    span: np.ndarray  # [s] its length, first to last jump
    dropped: np.ndarray  # [s] the first jump of each burst with no net change of level

    def within(self, a: float, b: float) -> _Chatter | None:
        """The bursts from ``a`` to ``b`` [s] (None: none)."""
        m = (self.merged >= a) & (self.merged < b)
        d = self.dropped[(self.dropped >= a) & (self.dropped < b)]
        if not (np.any(m) or d.size):
            return None
        return _Chatter(self.merged[m], self.span[m], d)


def _run_chatter(u: Signal, run: _Run, js: np.ndarray) -> _Chatter | None:
    """The bursts of the run's transitions ``js`` (and every burst it dropped)."""
    burst = js[run.last[js] != run.idx[js]]
    if not (burst.size or run.dropped.size):
        return None
    t0, t1 = u.t[run.idx[burst]], u.t[run.last[burst]]
    return _Chatter(t0, t1 - t0, u.t[run.dropped])


def _level_phases(u: Signal, run: _Run, path: str) -> list[_Phase]:
    """Cut the run where the relay levels change; find each phase's relay switches."""
    held, before = _held_levels(u, run)
    bounds = _level_bounds(held, before, run.sign)
    phases: list[_Phase] = []
    for p, (j0, j1) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
        levels = _relay_levels(held, run.sign, j0, j1)
        if levels is None:
            if len(bounds) == 2:
                raise NoRelayTestError(
                    f"{path}: no relay test found (u has no two repeated levels)"
                )
            continue
        u_hi, u_lo = levels
        if not u_hi > u_lo:
            continue
        phases.append(_level_phase(u, run, held, before, j0, j1, p == 0, u_hi, u_lo))
    if not phases:
        raise NoRelayTestError(f"{path}: no relay test found (u has no two repeated levels)")
    return phases


def _held_levels(u: Signal, run: _Run) -> tuple[np.ndarray, np.ndarray]:
    """The level u holds after each transition of the run, and before it."""
    idx, last = run.idx, run.last
    n_u = u.values.size
    nxt = np.r_[idx[1:], n_u]
    # the hold after the run's last jump lasts to the next run (days of normal operation in a
    # long export): its level is read over a few of the run's holds, not all of it
    lens = nxt - last
    cap = int(max(3 * np.median(lens[:-1]) if lens.size > 1 else lens[0], 16))
    held = _rg.range_median(u.values, last, np.maximum(np.minimum(nxt, last + cap), last + 1))
    before = np.r_[_held_level(u, max(idx[0] - 5, 0), idx[0]), held[:-1]]
    return held, before


def _level_bounds(held: np.ndarray, before: np.ndarray, sign: np.ndarray) -> list[int]:
    """The transitions where a new phase of relay levels starts (first 0, last the run's size)."""
    jump = np.abs(held - before)
    n = sign.size
    # walk the transitions (the last one leaves the run); a held level unlike the phase's
    # reference level of that direction starts a new phase
    bounds = [0]
    ref: dict[int, float] = {}
    for j in range(n - 1):
        sj = int(sign[j])
        tol = 0.05 * (abs(ref[1] - ref[-1]) if 1 in ref and -1 in ref else jump[j])
        if sj in ref and abs(held[j] - ref[sj]) > tol:
            # only a lasting change is a new phase: the next held level of this direction
            # must agree with this one
            later = [k for k in range(j + 1, n - 1) if sign[k] == sj][:1]
            if later and abs(held[later[0]] - held[j]) <= tol:
                bounds.append(j)
                ref = {}
        ref.setdefault(sj, float(held[j]))
    bounds.append(n)
    return bounds


def _relay_levels(
    held: np.ndarray, sign: np.ndarray, j0: int, j1: int
) -> tuple[float, float] | None:
    """``(u_hi, u_lo)`` of the phase of transitions ``j0 .. j1-1``: the medians of the levels
    held after its rising and falling ones (None: not two of each)."""
    if j1 == sign.size:  # the last transition of the run leaves it: not a relay level
        hi = held[j0 : j1 - 1][sign[j0 : j1 - 1] > 0]
        lo = held[j0 : j1 - 1][sign[j0 : j1 - 1] < 0]
    else:
        hi = held[j0:j1][sign[j0:j1] > 0]
        lo = held[j0:j1][sign[j0:j1] < 0]
    if hi.size < 2 or lo.size < 2:
        return None
    return float(np.median(hi)), float(np.median(lo))


def _level_phase(
    u: Signal,
    run: _Run,
    held: np.ndarray,
    before: np.ndarray,
    j0: int,
    j1: int,
    opens_run: bool,
    u_hi: float,
    u_lo: float,
) -> _Phase:
    """The phase of transitions ``j0 .. j1-1``: its span and relay switches (a transition from
    one relay level to the other, to a tenth of ``u_hi - u_lo``)."""
    idx, last, sign = run.idx, run.last, run.sign
    tol = 0.1 * (u_hi - u_lo)
    js = np.arange(j0, j1)
    is_sw = np.where(
        sign[js] > 0,
        (np.abs(before[js] - u_lo) < tol) & (np.abs(held[js] - u_hi) < tol),
        (np.abs(before[js] - u_hi) < tol) & (np.abs(held[js] - u_lo) < tol),
    )
    sw = js[is_sw]
    t_start = float(u.t[idx[j0]])
    if opens_run and is_sw.size and is_sw[0]:
        # the run starts with a relay switch: the test began before it, when u last
        # entered the relay level (at the start of the data if it never left it)
        lvl = u_lo if sign[j0] > 0 else u_hi
        off = np.nonzero(np.abs(u.values[: idx[j0]] - lvl) >= tol)[0]
        t_start = float(u.t[off[-1] + 1]) if off.size else float(u.t[0])
    t_end = float(u.t[idx[j1]]) if j1 < idx.size else float(u.t[-1])
    if j1 == idx.size and sw.size and sw[-1] == idx.size - 1:
        t_end = _end_after_last_switch(u.t[idx[sw]], sign[sw], float(u.t[-1]))
    elif j1 == idx.size:
        t_end = float(u.t[idx[-1]])
    t_sw = u.t[idx[sw]]
    jumps = (
        int(np.sum([1 + (last[k] != idx[k]) for k in js])) if run.jumps > idx.size else (js.size)
    )
    ch = _run_chatter(u, run, js)
    return _Phase(
        t_start,
        t_end,
        u_hi,
        u_lo,
        t_sw[sign[sw] > 0],
        t_sw[sign[sw] < 0],
        jumps if run.jumps == idx.size else _raw_jumps(u, t_start, t_end),
        int(js.size),
        ch.within(t_start, t_end + 1e-12 * abs(t_end)) if ch is not None else None,
    )


#: a relay holding its level after its last switch for this many times the longest hold of
#: that level in the test has stopped (a heater left off): the test ends there
HOLD_ENDS_TEST = 1.5


def _end_after_last_switch(t_sw: np.ndarray, sign: np.ndarray, data_end: float) -> float:
    """The end [s] of a test whose last transition is a relay switch: the end of the data
    when they end inside the test, or -- when ``u`` stays at the level it switched to for
    longer than :data:`HOLD_ENDS_TEST` times the longest hold of that level in the test (the
    relay stopped at one of its levels, as an on/off heater left off does) -- that much after
    the last switch.  (The end of the data ran the test on to the end of the recording: 14 s
    for a test that ended at 2.9 s, and an ``--end`` just after it changed the test.)"""
    same = sign[:-1] == sign[-1]  # the switches to the level the last one switched to
    holds = np.diff(t_sw)[same]
    if not holds.size:
        return data_end
    return min(data_end, float(t_sw[-1]) + HOLD_ENDS_TEST * float(np.max(holds)))


def _raw_jumps(u: Signal, a: float, b: float) -> int:
    seg = u.window(a, b).values
    return int(np.count_nonzero(np.diff(seg))) if seg.size > 1 else 0
