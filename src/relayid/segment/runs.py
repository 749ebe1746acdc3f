"""The jumps of ``u`` and the runs of them that are relay tests (step 1 of
:mod:`relayid.segment`).

A relay switch is a jump of ``u`` larger than 30 % of the 8th-largest jump; consecutive jumps of
alternating sign form a run, split where their spacing exceeds eight times its median.  Bursts
of chatter and a relay's switching on noise are merged into single transitions first.  A run is
relay-like (:func:`_relay_like`) when it has at least ``MIN_RELAY_TRANSITIONS`` transitions and
``u`` holds its level between them; the errors that say why a recording has none are here too.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import sampling as _sampling
from ..errors import NoRelayTestError
from ..records import Recording, Signal


@dataclass(frozen=True)
class _Run:
    """Transitions of u: a burst of chatter counts as one transition."""

    idx: np.ndarray  # index into u of the first jump of each transition
    last: np.ndarray  # index of its last jump (== idx without chatter)
    sign: np.ndarray  # +1 rising, -1 falling (net)
    jumps: int  # raw jumps of u in the run
    glitches: int  # chatter bursts with no net change of level (dropped)
    # index into u of the first jump of each dropped burst
    dropped: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))


def _jump_runs(u: Signal, path: str) -> list[_Run]:
    v = u.values
    if v.size < 5:  # (stored on change: a sample a switch, five hold two whole periods)
        raise NoRelayTestError(f"{path}: too few samples of u ({v.size}) for a relay test")
    du = np.diff(v)
    mag = np.abs(du)
    n_moved = int(np.count_nonzero(mag))
    if n_moved < 4:
        raise NoRelayTestError(_no_relay_message(u, path))
    ref = _kth_largest(mag, min(8, n_moved))
    cand = np.nonzero(mag > 0.3 * ref)[0] + 1
    if cand.size < 4:
        raise NoRelayTestError(_no_relay_message(u, path))
    sign = np.sign(du[cand - 1]).astype(int)
    t = u.t[cand]
    runs: list[_Run] = []
    start = 0
    for i in range(1, cand.size + 1):  # split where the sign does not alternate
        if i == cand.size or sign[i] == sign[i - 1]:
            merged = _merge_chatter(cand[start:i], sign[start:i], t[start:i])
            if merged.jumps == merged.idx.size:  # no bursts of a few samples: noise switching?
                merged = _merge_noise_switching(
                    cand[start:i], sign[start:i], t[start:i], mag[cand[start:i] - 1]
                )
            runs.extend(_split_by_gaps(merged, u.t))
            start = i
    return runs


def _kth_largest(x: np.ndarray, k: int) -> float:
    """The ``k``-th largest of ``x`` (no NaN): partitioned among the values at or above the
    ``k``-th largest of an even subsample (at least ``k`` of them), not all of ``x`` (a copy
    and a partition of a month's 2.6 M changes of u: 0.1 s)."""
    if x.size > 64 * k * 16:
        sub = x[:: max(1, x.size // 65536)]
        x = x[x >= np.partition(sub, sub.size - k)[sub.size - k]]
    return float(np.partition(x, x.size - k)[x.size - k])


#: the jumps of a burst of chatter are at most this many samples of u apart (median)
CHATTER_SAMPLES = 5


def _merge_chatter(idx: np.ndarray, sign: np.ndarray, t: np.ndarray) -> _Run:
    """Merge bursts of chatter (a relay without hysteresis on a noisy y switches many times
    each time e crosses its threshold) into single transitions.

    The gaps between jumps of a chattering relay fall into two groups, a few samples inside a
    burst and half a period between bursts; the largest ratio between consecutive sorted gaps
    separates them when it exceeds 10 (the two half-periods of a strongly biased relay differ
    by less), the short group holds at least half as many gaps as the long one (a stray
    short gap, such as the relay stopping just after a switch, is not chatter), and its jumps
    are at most ``CHATTER_SAMPLES`` samples of u apart (a long export's tests, hours apart,
    make half-periods look short).  A burst with
    an odd number of jumps is one transition at its first jump; one with an even number leaves
    the level as it was and is dropped.
    """
    n = idx.size
    if n < 6:
        return _Run(idx, idx, sign, n, 0)
    gaps = np.diff(t)
    s = np.sort(gaps)
    ratios = s[1:] / np.maximum(s[:-1], 1e-300)
    # candidate split after s[i]: s[:i+1] short, s[i+1:] long; chatter means most
    # transitions come with a burst, so the short group is not a stray few
    n_short = np.arange(1, s.size)
    n_long = s.size - n_short
    ok = (n_long >= 3) & (n_short >= np.maximum(4, n_long // 2))
    if not np.any(ok) or float(np.max(ratios[ok])) < 10.0:
        return _Run(idx, idx, sign, n, 0)
    i = int(np.argmax(np.where(ok, ratios, 0.0)))
    thr = float(np.sqrt(s[i] * s[i + 1]))
    # a burst of chatter lasts while noise keeps e at its threshold: a few samples of u; short
    # gaps of many samples are half-periods, and the long ones the time between two tests
    short = gaps[gaps <= thr]
    if np.median(np.diff(idx)[gaps <= thr]) > CHATTER_SAMPLES or short.size == 0:
        return _Run(idx, idx, sign, n, 0)
    return _bursts(idx, sign, gaps <= thr)


def _bursts(idx: np.ndarray, sign: np.ndarray, joined: np.ndarray) -> _Run:
    """The transitions of a run of jumps ``idx`` (signs ``sign``) whose gaps ``joined[j]``
    (between jumps ``j`` and ``j + 1``) join bursts: an odd burst is one transition at its
    first jump, an even one leaves the level as it was and is dropped."""
    n = idx.size
    first, last, sg, dropped = [], [], [], []
    b0 = 0
    for j in range(1, n + 1):
        if j == n or not joined[j - 1]:
            if (j - b0) % 2 == 1:
                first.append(idx[b0])
                last.append(idx[j - 1])
                sg.append(sign[b0])
            else:
                dropped.append(idx[b0])
            b0 = j
    # dropping even bursts can leave two transitions of the same sign in a row: keep the first
    f, la, sgn = np.array(first), np.array(last), np.array(sg)
    keep = np.r_[True, sgn[1:] != sgn[:-1]] if sgn.size else np.array([], bool)
    return _Run(f[keep], la[keep], sgn[keep], n, len(dropped), np.array(dropped, np.int64))


#: a hold of u shorter than this fraction of the dominant hold of its level is switching on noise
NOISE_HOLD_FRACTION = 0.4
#: holds per level over which the dominant (longest) hold is sought: a burst of noise switching
#: holds fewer short holds of one level than this
_DOMINANT_WINDOW = 5


def _dominant_holds(gaps: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """Per hold of ``u`` (``gaps[j]`` [s] after the jump of sign ``sign[j]``): the dominant hold
    of its level, the median over the level's holds of the longest of every
    ``_DOMINANT_WINDOW`` consecutive ones (a burst of noise switching leaves at least one
    whole half-cycle in each such window)."""
    out = np.empty(gaps.size)
    for lvl in (1, -1):
        sel = np.nonzero(sign[: gaps.size] == lvl)[0]
        if not sel.size:
            continue
        g = gaps[sel]
        w = min(_DOMINANT_WINDOW, g.size)
        run_max = np.lib.stride_tricks.sliding_window_view(g, w).max(axis=1)
        out[sel] = float(np.median(run_max))
    return out


def _merge_noise_switching(
    idx: np.ndarray, sign: np.ndarray, t: np.ndarray, size: np.ndarray
) -> _Run:
    """Merge the switches of a relay that switches on noise (no hysteresis on a noisy ``y``)
    into the transitions of its dominant oscillation.

    Near each crossing of its threshold, and at heavy noise anywhere in a half-cycle, such a
    relay flips on every sample whose noise crosses it: holds of one to several samples whose
    lengths spread continuously up to a fraction of the half-period, so the two groups of
    :func:`_merge_chatter` are not apart by a factor of 10.  Here a hold is noise when it is
    shorter than ``NOISE_HOLD_FRACTION`` of the dominant hold of its level
    (:func:`_dominant_holds`; per level, so that the short half-cycle of a strongly biased
    relay, as regular as the long one, is its own reference) and at most ``CHATTER_SAMPLES``
    samples of u long (median; a coarse log's short half-cycles are not noise).  The jumps
    joined by such holds form a burst: an odd one is one transition at its first jump, an even
    one leaves the level as it was and is dropped.  Only jumps of one size (``size``, to 10 %)
    join: a burst is between the two relay levels, and the step out of the test just after a
    switch is not noise.  Stretches apart by more than eight dominant holds (tests of a long
    export) are merged each on its own dominant holds.
    """
    n = idx.size
    if n < 8:
        return _Run(idx, idx, sign, n, 0)
    gaps = np.diff(t)
    # tests of a long export, apart by idle stretches: each on its own dominant holds
    dom = _dominant_holds(gaps, sign)
    idle = np.nonzero(gaps > 8.0 * np.maximum(dom, 1e-300))[0]
    edges = [0, *(int(k) + 1 for k in idle), n]
    short = np.zeros(gaps.size, bool)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        if b - a >= 8:
            g = gaps[a : b - 1]
            short[a : b - 1] = g < NOISE_HOLD_FRACTION * _dominant_holds(g, sign[a:b])
    short &= np.abs(np.diff(size)) <= 0.1 * np.maximum(size[1:], size[:-1])
    if not np.any(short) or np.median(np.diff(idx)[short]) > CHATTER_SAMPLES:
        return _Run(idx, idx, sign, n, 0)
    return _bursts(idx, sign, short)


def _split_by_gaps(run: _Run, t_u: np.ndarray) -> list[_Run]:
    """Split where the spacing of transitions exceeds eight times its median."""
    if run.idx.size < 2:
        return [run]
    gaps = np.diff(t_u[run.idx])
    med = float(np.median(gaps))
    cut = np.nonzero(gaps > 8.0 * med)[0]
    if not cut.size:
        return [run]
    out = []
    lo = 0
    for c in list(cut) + [run.idx.size - 1]:
        sl = slice(lo, c + 1)
        out.append(
            _Run(run.idx[sl], run.last[sl], run.sign[sl], run.jumps, run.glitches, run.dropped)
        )
        lo = c + 1
    return out


#: a stretch of u with at least this many alternating jumps between two levels is relay-like
MIN_RELAY_TRANSITIONS = 3


def relay_stretches(rec: Recording) -> list[tuple[float, float]]:
    """The ``(first jump, last jump)`` [s] of every stretch of relay-like activity of ``rec``,
    in time order: the numbering of its tests (``RelayTest.test_index``)."""
    u = rec.u
    try:
        runs = _relay_runs(u, rec.source.path, _sample_step(u))
    except NoRelayTestError:
        return []
    return [(float(u.t[r.idx[0]]), float(u.t[r.last[-1]])) for r in runs]


def _relay_runs(u: Signal, path: str, step: float) -> list[_Run]:
    """The relay-like runs of jumps of ``u`` (:func:`_relay_like`), in time order."""
    runs = [r for r in _jump_runs(u, path) if _relay_like(u, r, step)]
    return sorted(runs, key=lambda r: float(u.t[r.idx[0]]))


def _multi_level_error(u: Signal, path: str) -> NoRelayTestError | None:
    """Where no relay test was found and ``u`` holds three or more levels (each for at least
    5 % of the time, levels told apart to 5 % of its range: a PWM duty, a PID output, a
    stepped profile), the error that says so (None: ``u`` is two-level or has no such
    levels), not how few of its changes ran between two of them."""
    v, t = u.values, u.t
    span = float(np.ptp(v)) if v.size else 0.0
    if v.size < 3 or not span > 0:
        return None
    dt = np.diff(t)  # held: each sample's value lasts to the next
    bins = np.round((v[:-1] - v.min()) / (0.05 * span))
    levels, inv = np.unique(bins, return_inverse=True)
    share = np.bincount(inv, weights=dt) / max(float(np.sum(dt)), 1e-300)
    held = int(np.count_nonzero(share >= 0.05))
    if held < 3:
        return None
    changes = int(np.count_nonzero(np.diff(v)))
    return NoRelayTestError(
        f"{path}: no relay test found: u is not two-level (it changes {changes} times and "
        f"holds {held} levels for 5 % of the time or more, {levels.size} in all); a relay or "
        "on/off test switches u between two levels"
    )


def _sample_step(u: Signal) -> float:
    """The time grid of ``u``'s timestamps [s] (:func:`relayid.sampling.time_grid`: the scan of
    a log at the scan, the interval of a decimated one), or 0 when they have none that the
    samples explain (``u`` stored on change, whose closest samples are half-periods apart)."""
    return _sampling.time_grid(u.t) or 0.0


def _relay_like(u: Signal, run: _Run, step: float) -> bool:
    """A run of jumps is a relay's when it has at least ``MIN_RELAY_TRANSITIONS`` of them and
    ``u`` holds its level between them: transitions at least three sample steps apart (median;
    ``step`` from :func:`_sample_step`), and between two transitions ``u`` stays within a
    quarter of a jump (median over the holds: a valve position logged as ``u`` may carry a
    little noise).  A PI controller on a noisy ``y`` moves ``u`` at nearly every sample, and its
    larger moves alternate in sign too; a ``u`` stored on change has only its jumps, each a
    half-period after the last."""
    if run.idx.size < MIN_RELAY_TRANSITIONS:
        return False
    if float(np.median(np.diff(u.t[run.idx]))) < 3.0 * step:
        return False
    v = u.values
    jump = float(np.median(np.abs(v[run.idx] - v[run.idx - 1])))
    # the holds: from the last jump of each transition to the first of the next
    bounds = np.empty(2 * (run.idx.size - 1), dtype=np.int64)
    bounds[0::2], bounds[1::2] = run.last[:-1], run.idx[1:]
    hi = np.maximum.reduceat(v, bounds)[0::2]
    lo = np.minimum.reduceat(v, bounds)[0::2]
    return bool(np.median(hi - lo) <= 0.25 * jump)


def _no_relay_message(u: Signal, path: str) -> str:
    """What ``u`` does, for the error that no relay test was found in it."""
    d = np.diff(u.values)
    jumps = int(np.count_nonzero(d))
    if jumps == 0:
        return f"{path}: u never changes ({u.values.size} samples); no relay test found"
    return (
        f"{path}: no relay test found: u changes {jumps} time(s) but never jumps back and forth "
        "between two levels three times (a relay test needs at least one whole period)"
    )
