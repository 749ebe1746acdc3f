"""Find the relay test in a recording: window, baseline, relay levels, switches, periods.

The segmenter works on the controller output ``u`` first (a relay test is the stretch where
``u`` jumps back and forth between two levels), then on ``y`` (baseline, switching levels of the
error, settling of period and amplitude).

Steps (:func:`find_relay_tests`):

1. **Jumps of u.**  A relay switch is a jump of ``u`` larger than 30 % of the 8th-largest jump in
   the recording (a test of even a few periods has at least eight jumps of size ``2h``; normal
   operation moves ``u`` in small steps).  Consecutive jumps of alternating sign, none separated
   by more than eight times their median spacing, form a run; every run of at least three
   transitions is a relay test (numbered in time order), analysed or listed as rejected.
   Bursts of chatter, and a relay's switching on noise (holds far below the dominant hold of
   their level, :func:`_merge_noise_switching`), are merged into single transitions first.
2. **Levels.**  The value held after each rising (falling) jump gives the high (low) level;
   ``h = (u_high - u_low)/2``; the jump into the run from the baseline and the jump out of it are
   not relay switches.
3. **Baseline.**  ``--u0/--y0`` when given; otherwise the median of ``u`` and the mean of ``y``
   over the steady segment before the test (at most ten periods long), otherwise the setpoint
   for ``y0`` and the relay centre for ``u0`` (with a warning: then ``delta_o = 0`` is assumed).
4. **Switching levels of e.**  ``e = sp - y`` (or ``y0 - y``; sign flipped for a reverse-acting
   loop).  A digital relay switched between the previous scan and this one, so each switch
   brackets its threshold between two samples of ``e``; the thresholds are taken from the
   intersection of those brackets (their median when noise makes it empty).
   ``delta_i = (e_up + e_down)/2`` and ``hysteresis = (e_up - e_down)/2`` (the half-width).
5. **Periods.**  Rising switch to rising switch (a short test with more whole periods from
   falling switch to falling switch is cut that way).  Leading periods are rejected as
   start-up until two in a row have settled (length, half peak-to-peak amplitude and
   amplitude of the fundamental within three robust standard deviations of the median of the
   last half; the tolerance at least what the log resolves: 2.5 widths within which the
   period's end switches are known, a robust sd of a few periods not below the sampling's
   own spread); later clear outliers (five robust standard deviations) are rejected as
   disturbed; periods with a gap in the data are rejected; the part before the first switch
   the periods start on and after the last one are not whole periods.  Every rejected stretch
   keeps its reason.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from . import sampling as _sampling
from . import switching as _sw
from ._numerics import ranges as _rg
from .errors import InsufficientPeriodsError, NoRelayTestError
from .records import (
    NO_BASELINE,
    Period,
    Recording,
    RejectedPeriod,
    RejectedTest,
    RelayTest,
    Signal,
    Warning_,
    relay_kind_of,
)

__all__ = [
    "SegmentOptions",
    "Segmentation",
    "segment",
    "relay_stretches",
    "find_relay_tests",
    "relay_kind",
    "with_instants",
]

MIN_SETTLED_PERIODS = 2


@dataclass(frozen=True)
class SegmentOptions:
    """Options of the segmenter.

    Parameters
    ----------
    u0, y0 : float or None
        Baseline given by the user (overrides the pre-test segment).
    settle_tolerance : float
        Relative tolerance of period length and amplitude for a period to count as settled.
    baseline_periods : float
        How many (median) periods of pre-test data to use for the baseline at most.
    gap_factor : float
        A gap between samples longer than this many median sample intervals invalidates the
        period that holds it (for a compressed ``y``, an interval longer than half a period:
        no straight line follows the oscillation through a turn).
    scan_time : float or None [s]
        The controller's scan, when known.  Without it the scan is inferred where the
        timestamps tell it (:mod:`relayid.sampling`).
    force_reconstruct : bool
        Reconstruct the switch instants of a regular ``u`` from ``y`` even when its interval
        could be the scan (set by the analysis when the logged switches prove late).
    """

    u0: float | None = None
    y0: float | None = None
    settle_tolerance: float = 0.005
    baseline_periods: float = 10.0
    gap_factor: float = 5.0
    min_settled_periods: int = MIN_SETTLED_PERIODS
    scan_time: float | None = None
    force_reconstruct: bool = False


def relay_kind(delta_i: float, delta_o: float, a: float, h: float) -> str:
    """Classify the relay: a bias counts when it exceeds 3 % of ``a`` (input) or ``h`` (output)."""
    return relay_kind_of(abs(delta_i) > 0.03 * a, abs(delta_o) > 0.03 * h)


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


def _held_level(u: Signal, i0: int, i1: int) -> float:
    """Median of u over samples i0 .. i1-1 (the value held after a jump at i0)."""
    return float(np.median(u.values[i0 : max(i1, i0 + 1)]))


def _max_gaps(t: np.ndarray, cands: Sequence[tuple[int, float, float, float]]) -> list[float]:
    """The longest sample interval of ``t`` over each candidate period ``(i, a, b, mid)``,
    the intervals into and out of it included (inf without one)."""
    if not cands:
        return []
    i0 = np.searchsorted(t, [c[1] for c in cands])
    i1 = np.searchsorted(t, [c[2] for c in cands])
    s0, s1 = np.maximum(i0 - 1, 0), np.minimum(i1 + 1, t.size)
    lo, hi = int(s0.min()), int(s1.max())
    gaps = np.diff(t[lo:hi])
    out_: list[float] = _rg.range_reduce(
        np.maximum, gaps, s0 - lo, s1 - 1 - lo, empty=np.inf
    ).tolist()
    return out_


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


@dataclass(frozen=True)
class _Baseline:
    u0: float
    y0: float
    source: str
    span: tuple[float, float] | None
    noise_std: float
    warnings: tuple[Warning_, ...]
    noise_source: str = "baseline"


def find_relay_tests(
    rec: Recording,
    options: SegmentOptions | None = None,
    sampling: _sampling.Sampling | None = None,
) -> list[RelayTest]:
    """Find every relay test in ``rec`` and split each into its phases (:func:`segment`,
    without the stretches it rejected).

    A phase is a stretch of constant relay settings: a change of the relay levels (an output
    bias applied) or of the switching levels of ``e`` (an input bias applied) starts a new one,
    as in the paper's two-step procedure (ideal, output-biased, then input-biased relay).  All
    phases share the baseline measured before the test.

    ``sampling``: the recording's :func:`relayid.sampling.describe` when the caller has it.

    Returns
    -------
    list of RelayTest
        One entry per phase with enough settled periods, in time order, every test's
        (``test_index``).  A phase too short to analyse is left out with a ``phase-skipped``
        warning on its neighbour.

    Raises
    ------
    NoRelayTestError
        ``u`` holds no sustained two-level oscillation that switches at a fixed level of ``y``.
    InsufficientPeriodsError
        A test was found but no phase has ``min_settled_periods`` whole, settled periods.
    """
    return segment(rec, options, sampling).tests


@dataclass(frozen=True)
class Segmentation:
    """Every relay test of a recording: the phases analysed, and the stretches that were not."""

    tests: list[RelayTest]  # every analysable phase of every test, in time order
    rejected: list[RejectedTest]  # relay-like stretches not analysed, with the reason
    found: int  # stretches of relay-like activity (analysed or not)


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


def segment(
    rec: Recording,
    options: SegmentOptions | None = None,
    sampling: _sampling.Sampling | None = None,
    numbering: Sequence[tuple[float, float]] | None = None,
) -> Segmentation:
    """Find every relay test in ``rec``, in time order (see :func:`find_relay_tests`).

    Each stretch of relay-like activity -- ``u`` jumping back and forth, at least three
    times, between two levels -- is a test; the tests are numbered in time order
    (``RelayTest.test_index``) and each is split into its phases.  A stretch that cannot be
    analysed (too short, never settled, ...) is listed in ``rejected`` with the reason.  The
    baseline of a test is looked for only after the previous test (the second half of the time
    between them), never in its oscillation.  ``numbering``: the :func:`relay_stretches` of the
    whole recording when ``rec`` is a window of it, so that a test keeps its index.

    Raises
    ------
    NoRelayTestError, InsufficientPeriodsError
        No test can be analysed: the error of the longest stretch.
    """
    opts = options or SegmentOptions()
    path = rec.source.path
    u = rec.u
    whole = sampling or _sampling.describe(rec, scan_time=opts.scan_time)
    su = whole.signals.get("u")
    # the grid of u's timestamps: the recording's description has it already
    step = (su.grid_s or 0.0) if su is not None else _sample_step(u)
    runs = _relay_runs(u, path, step)
    if not runs:
        raise NoRelayTestError(_no_relay_message(u, path))
    longest = max(range(len(runs)), key=lambda k: runs[k].idx.size)
    tests: list[RelayTest] = []
    rejected: list[RejectedTest] = []
    errors: dict[int, Exception] = {}

    def index_of(k: int, t0: float, t1: float) -> int:
        if not numbering:
            return k
        over = [i for i, (a, b) in enumerate(numbering) if a <= t1 and t0 <= b]
        return over[0] if over else k

    for k, run in enumerate(runs):
        t0, t1 = float(u.t[run.idx[0]]), float(u.t[run.last[-1]])
        prev_end = float(u.t[runs[k - 1].last[-1]]) if k else -np.inf
        not_before = 0.5 * (prev_end + t0) if k else -np.inf
        try:
            found = _tests_of_run(rec, run, opts, whole, not_before)
        except (InsufficientPeriodsError, NoRelayTestError) as err:
            errors[k] = err
            msg = str(err).removeprefix(f"{path}: ")
            rejected.append(RejectedTest(index_of(k, t0, t1), t0, t1, int(run.idx.size), msg))
            continue
        tests.extend(replace(t, test_index=index_of(k, t0, t1)) for t in found)
    if not tests:
        raise _multi_level_error(u, path) or errors[longest]
    return Segmentation(tests, rejected, len(numbering) if numbering else len(runs))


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


def _tests_of_run(
    rec: Recording,
    run: _Run,
    opts: SegmentOptions,
    whole: _sampling.Sampling,
    not_before: float,
) -> list[RelayTest]:
    """The phases of the relay test in one stretch of relay-like activity."""
    path = rec.source.path
    u, y = rec.u, rec.y
    if run.idx.size < 5:
        n = int(run.idx.size)
        raise InsufficientPeriodsError(
            f"{path}: u switches only {n} times between its two levels, the steps into and "
            "out of the test included: less than one whole period (two switches of one "
            "direction with one of the other between); a relay test needs at least five"
        )
    phases = _level_phases(u, run, path)
    phases[0] = first = _steady_lead(rec, phases[0])
    _check_relay_signature(path, y, first.up, first.down, first.start, first.end)
    pu_est = float(np.median(np.diff(first.up))) if first.up.size > 1 else first.end - first.start
    base = _baseline(rec, first, pu_est, opts, whole, not_before, after=phases[-1])
    split: list[_Phase] = []
    for ph in phases:
        split.extend(_threshold_phases(rec, ph, base, _mode(rec, ph, opts, whole)))
    tests: list[RelayTest] = []
    pending: list[Warning_] = []
    last_err: Exception | None = None
    for i, ph in enumerate(split):
        try:
            _check_relay_signature(path, y, ph.up, ph.down, ph.start, ph.end)
            # a test of one phase that is short is analysed provisionally; a short phase of a
            # two-step test is left out (its neighbours carry the test)
            test = _analyse_phase(
                rec, ph, base, opts, _mode(rec, ph, opts, whole), provisional=len(split) == 1
            )
        except (InsufficientPeriodsError, NoRelayTestError) as err:
            if len(split) == 1:
                raise
            last_err = err
            msg = str(err).removeprefix(f"{path}: ")
            pending.append(
                Warning_(
                    "phase-skipped",
                    f"relay phase {i + 1} of {len(split)} "
                    f"({ph.start:.4g}-{ph.end:.4g} s) left out: {msg}",
                )
            )
            continue
        if pending:
            test = replace(test, warnings=tuple(pending) + test.warnings)
            pending = []
        tests.append(test)
    if not tests:
        assert last_err is not None
        raise InsufficientPeriodsError(
            f"{path}: no relay phase has {opts.min_settled_periods} settled whole periods"
        ) from last_err
    if pending:
        tests[-1] = replace(tests[-1], warnings=tests[-1].warnings + tuple(pending))
    return tests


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


#: a stretch at one relay level before the first switch is a baseline when ``y`` drifts
#: over it by at most this fraction of the oscillation's peak-to-peak
STEADY_LEAD_DRIFT = 0.1


def off_on(u_lo: float, u_hi: float) -> bool:
    """A relay between off and on: its low level is 0 (a heater's ``heater_on`` 0/1, a
    0-100 % output switched to 0).  Its natural ``u0`` is the off level, and a setpoint is no
    baseline for it (the plant at rest with the heater off sits at the ambient, not at the
    setpoint)."""
    return u_lo == 0.0 and u_hi > 0.0


def _steady_lead(rec: Recording, ph: _Phase) -> _Phase:
    """``ph`` starting at its first relay switch when ``u`` held one relay level from the
    start of the data (not from a step into the test) to that switch and ``y`` was steady
    over it (drift within
    ``STEADY_LEAD_DRIFT`` of the oscillation's peak-to-peak, at least 5 samples), and the
    first switch came at a ``y`` away from the level the later switches of its direction
    come at: that stretch is the plant at rest, a baseline, not part of the test.
    Unchanged otherwise."""
    firsts = [a[0] for a in (ph.up, ph.down) if a.size]
    if not firsts:
        return ph
    sw = float(min(firsts))
    if not ph.start < sw:
        return ph
    u = rec.u
    i0 = int(np.searchsorted(u.t, ph.start))
    if i0 > 0 and u.values[i0 - 1] != u.values[min(i0, u.values.size - 1)]:
        return ph  # u stepped into the level at the start: the lead is the test's response
    lead = rec.y.window(ph.start, float(np.nextafter(sw, -np.inf)))
    after = rec.y.window(sw, ph.end).values
    if lead.t.size < 5 or after.size < 5:
        return ph
    p2p = float(np.percentile(after, 98) - np.percentile(after, 2))
    tt = lead.t - lead.t[0]
    span = float(tt[-1])
    if not (span > 0 and p2p > 0):
        return ph
    slope = float(np.polyfit(tt, lead.values, 1)[0])
    v = lead.values
    # and still at rest when the relay first switched: a plant driven to the switching level
    # by u already at a relay level (a test started before the log) moves at the lead's end
    # (its last tenth, at least 3 samples: a response that starts late in the lead)
    moved = abs(float(np.mean(v[-max(v.size // 10, 3) :]) - np.median(v[: max(v.size // 2, 2)])))
    if abs(slope) * span > STEADY_LEAD_DRIFT * p2p or moved > 0.5 * STEADY_LEAD_DRIFT * p2p:
        return ph
    # and the first switch was the test's start (a heater switched on at ambient), not y
    # reaching the level the later switches of that direction happen at (a relay that ran
    # from the start of the log and switched on its response)
    same = ph.up if ph.up.size and ph.up[0] == sw else ph.down
    if same.size > 1:
        at = np.interp([sw, *same[1:]], rec.y.t, rec.y.values)
        if abs(float(at[0] - np.median(at[1:]))) < STEADY_LEAD_DRIFT * p2p:
            return ph
    return replace(ph, start=sw)


def _baseline(
    rec: Recording,
    first: _Phase,
    pu_est: float,
    opts: SegmentOptions,
    samp: _sampling.Sampling | None = None,
    not_before: float = -np.inf,
    after: _Phase | None = None,
) -> _Baseline:
    """``(u0, y0)`` from the user, an ambient signal, the steady data before the test, or
    the setpoint; without any, a provisional ``y0`` (the oscillation's centre, source
    ``"none"``): the oscillation still gives ``Ku``, ``Pu``, ``a``, the harmonics and the
    exact ultimate point, and ``Kp`` is left null (``kp-needs-baseline``).

    A regular log gives the median of ``u`` and the mean of ``y`` over the steady segment,
    and the noise of ``y`` from its sample-to-sample differences.  A signal stored on change
    or compressed is read as what it is -- ``u`` held between its samples, ``y`` linear
    between its archived points -- so a flat baseline archived as its two end points is a
    valid baseline: its time average over the segment.  Its noise is not in the archive
    (compression keeps nothing within its deviation) and is reported as 0 with that reason.

    An ``ambient`` signal (``--y0-from``: what ``y`` settles to with no input, a heater's
    room temperature) gives ``y0`` as its mean over the test, with ``u0 = 0``.  A relay
    between off and on (:func:`off_on`) has ``u0`` at its off level, and no ``y0`` from a
    setpoint.
    """
    t_first = first.start
    warnings: list[Warning_] = []
    b_lo = max(float(rec.u.t[0]), t_first - opts.baseline_periods * pu_est, not_before)
    pre = _pre_test(rec, b_lo, t_first)
    u0_pre, y0_pre = pre.u0, pre.y0
    source = ""
    onoff = off_on(first.u_lo, first.u_hi)
    amb = rec.signals.get("ambient")
    if amb is not None and opts.y0 is None:
        w = amb.window(t_first, first.end).values
        if w.size == 0:
            w = amb.values
        y0_pre, u0_pre = float(np.mean(w)), 0.0
        source = f"ambient ({amb.name})"
        pre = replace(pre, span=None)  # (its noise stays: y's own, before the test)
    elif pre.span is not None:
        if t_first - pre.span[0] < 0.5 * pu_est:
            warnings.append(
                Warning_(
                    "baseline-short",
                    f"only {t_first - pre.span[0]:.3g} s of steady data before the test "
                    f"(half a period is {0.5 * pu_est:.3g} s)",
                )
            )
        source = "pre-test"
    post = None if y0_pre is not None or after is None else _post_test(rec, after, pu_est)
    if post is not None:
        u0_pre, y0_pre, tail = post
        pre = replace(pre, span=tail)
        source = "post-test"
    if y0_pre is None and rec.sp is not None and not onoff:
        y0_pre = float(np.median(rec.sp.window(t_first, first.end).values))
        source = "setpoint"
    if u0_pre is None:
        u0_pre, src = _u0_fallback(first, onoff, opts, warnings)
        source = source or src
    if y0_pre is None and opts.y0 is None:
        # no baseline: the oscillation's centre stands in for y0 where the switching levels
        # of e are read; nothing that needs the plant's rest point (Kp) is computed from it
        y0_pre = float(np.median(rec.y.window(t_first, first.end).values))
        source = NO_BASELINE
    u0 = opts.u0 if opts.u0 is not None else u0_pre
    y0 = opts.y0 if opts.y0 is not None else y0_pre
    assert y0 is not None
    if opts.u0 is not None and opts.y0 is not None:
        source = "user"
    elif opts.y0 is not None:
        source = "user" if source in ("", NO_BASELINE, "off-level") else source + "+user"
    elif opts.u0 is not None:
        source = source + "+user"
    return _Baseline(
        float(u0), float(y0), source, pre.span, pre.noise_std, tuple(warnings), pre.noise_source
    )


def _u0_fallback(
    first: _Phase, onoff: bool, opts: SegmentOptions, warnings: list[Warning_]
) -> tuple[float, str]:
    """``u0`` with no steady data before the test: the off level of an off/on relay, else
    the relay's centre (``baseline-assumed`` unless the user gives ``u0``)."""
    if onoff:
        return first.u_lo, "off-level"
    if opts.u0 is None:
        warnings.append(
            Warning_(
                "baseline-assumed",
                "no steady data before the test: u0 taken as the relay centre "
                "(delta_o = 0 assumed)",
            )
        )
    return 0.5 * (first.u_hi + first.u_lo), "relay-center"


#: a stretch after the last relay switch is the plant's steady state when it is this many
#: (estimated) periods long at least; its last third, where ``y`` drifts by at most
#: ``STEADY_LEAD_DRIFT`` of the oscillation's peak-to-peak, gives ``y0``
POST_TEST_PERIODS = 3.0


def _post_test(
    rec: Recording, last: _Phase, pu_est: float
) -> tuple[float, float, tuple[float, float]] | None:
    """``(u0, y0)`` from the steady state after the test: ``u`` held at one level from the
    last relay switch of ``last`` to its next change (or the end of the data) for at least
    :data:`POST_TEST_PERIODS` periods, and ``y`` settled over the last third of that stretch
    (a heater left off after its thermostat test, cooling to the room), and that third's
    span [s].  None: no such stretch."""
    sws = [a[-1] for a in (last.up, last.down) if a.size]
    if not sws or not pu_est > 0:
        return None
    t_last = float(max(sws))
    u = rec.u
    i = int(np.searchsorted(u.t, t_last, side="right"))
    level = float(u.values[i - 1]) if i > 0 else float(u.values[0])
    moves = np.nonzero(u.values[i:] != level)[0]
    t_end = float(u.t[i + moves[0]]) if moves.size else float(max(u.t[-1], rec.y.t[-1]))
    if t_end - t_last < POST_TEST_PERIODS * pu_est:
        return None
    tail = rec.y.window(t_end - (t_end - t_last) / 3.0, t_end)
    osc = rec.y.window(last.start, t_last).values
    if tail.t.size < 5 or osc.size < 5:
        return None
    p2p = float(np.percentile(osc, 98) - np.percentile(osc, 2))
    span = float(tail.t[-1] - tail.t[0])
    if not (p2p > 0 and span > 0):
        return None
    slope = float(np.polyfit(tail.t - tail.t[0], tail.values, 1)[0])
    if abs(slope) * span > STEADY_LEAD_DRIFT * p2p:
        return None
    # y0: the mean of the stretch's last tenth (the furthest on of a decay that may not be
    # quite over; estimate.baseline_reference takes its difference from the last third's
    # mean as a systematic error of y0)
    return level, post_test_y0(tail.values), (float(tail.t[0]), float(tail.t[-1]))


def post_test_y0(values: np.ndarray) -> float:
    """``y0`` from the steady stretch after a test (:func:`_post_test`): the mean of its last
    tenth (at least 3 samples)."""
    return float(np.mean(values[-max(values.size // 10, 3) :]))


@dataclass(frozen=True)
class _PreTest:
    """What the data before a test tell of its baseline (None: nothing)."""

    span: tuple[float, float] | None = None  # [s] the steady segment read
    u0: float | None = None
    y0: float | None = None
    noise_std: float = 0.0  # [y]
    noise_source: str = "baseline"


def _pre_test(rec: Recording, b_lo: float, t_first: float) -> _PreTest:
    """The baseline of the steady data from ``b_lo`` to the test's start ``t_first``: a regular
    log's samples, or a signal stored on change or compressed read between its samples."""
    u, y = rec.u, rec.y
    before = np.nextafter(t_first, -np.inf)
    pre_u = u.window(b_lo, before)
    pre_y = y.window(b_lo, before)
    y_reg = _sampling.signal_sampling(y, b_lo, before).kind == "regular"
    u_reg = _sampling.signal_sampling(u, b_lo, before).kind == "regular"
    if t_first > b_lo and pre_y.t.size >= 2 and pre_u.t.size >= 1 and y_reg:
        return _PreTest(
            (b_lo, t_first),
            float(np.median(pre_u.values)),
            float(np.mean(pre_y.values)),
            _diff_noise(pre_y.values),
        )
    if t_first > b_lo and y.t[0] < t_first and u.t[0] < t_first:
        # stored on change or compressed: the signal between its samples is data
        lo = max(b_lo, float(y.t[0]))
        if t_first - lo > 0:
            return _archived_pre_test(rec, pre_u, pre_y, lo, t_first, u_reg)
    return _PreTest()


def _archived_pre_test(
    rec: Recording, pre_u: Signal, pre_y: Signal, lo: float, t_first: float, u_reg: bool
) -> _PreTest:
    """The baseline from ``lo`` to ``t_first`` of a signal stored on change or compressed: the
    time averages of ``u`` held and ``y`` linear between their samples."""
    from ._numerics.integrate import integrate_linear, integrate_step

    u, y = rec.u, rec.y
    # linear between the archived points before the test, the last one held to its
    # start: the line to the first point inside the test would carry the response
    k = int(np.searchsorted(y.t, t_first, side="right"))
    ty_b, vy_b = np.r_[y.t[:k], t_first], np.r_[y.values[:k], y.values[k - 1]]
    y0_pre = integrate_linear(ty_b, vy_b, lo, t_first) / (t_first - lo)
    if pre_u.t.size >= 3 and u_reg:
        u0_pre = float(np.median(pre_u.values))
    else:
        u0_pre = integrate_step(u.t, u.values, lo, t_first) / (t_first - lo)
    if pre_y.t.size >= 20:
        noise_std = _diff_noise(pre_y.values)
        noise_source = "baseline (archived points only)"
    else:
        noise_std = 0.0
        noise_source = (
            f"not recorded: the baseline is archived as {pre_y.t.size} point(s) "
            "(compression keeps nothing within its deviation)"
        )
    return _PreTest((lo, t_first), u0_pre, y0_pre, noise_std, noise_source)


def _diff_noise(values: np.ndarray) -> float:
    """Robust sd of the noise of ``values`` from their sample-to-sample differences."""
    d = np.diff(values)
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2))


@dataclass(frozen=True)
class _Mode:
    """How the switches of one phase are read from the log (see :mod:`relayid.switching`)."""

    sampling: _sampling.Sampling  # of the phase window
    sampled_u: bool  # u stored at regular samples (not on change) in the phase
    regular_y: bool
    cubic: bool  # y a coarse regular log: cubic interpolation between its samples
    reconstruct: bool  # switch instants from y (u stored coarser than the relay acted)
    scan: float | None  # [s] the controller's scan when known
    dt_u: float  # [s] interval of u's samples (sampled u), or the scan
    dt_y: float  # [s] interval of y (mean interval when irregular)
    pu: float  # [s] rough period
    why: str
    y_step: float | None  # [y] the rounding step of the stored y in the phase (None: none)

    def kwargs(self) -> dict[str, object]:
        return {
            "sampled_u": self.sampled_u,
            "cubic": self.cubic,
            "regular_y": self.regular_y,
            "scan": self.scan,
            "y_step": self.y_step,
        }


COARSE_SAMPLES_PER_PERIOD = _sampling.COARSE_SAMPLES_PER_PERIOD


def _mode(rec: Recording, ph: _Phase, opts: SegmentOptions, whole: _sampling.Sampling) -> _Mode:
    pu = float(np.median(np.diff(ph.up))) if ph.up.size > 1 else ph.end - ph.start
    samp = _sampling.describe(rec, ph.start, ph.end, scan_time=opts.scan_time, period=pu)
    su, sy = samp.signals["u"], samp.signals["y"]
    # stored on change, u holds about one sample a transition; sampled, many more
    sampled_u = su.n > 1.5 * max(ph.transitions, 1) + 2
    regular_y = sy.kind == "regular"
    dt_y = sy.interval_s if regular_y else sy.mean_interval_s
    scan = samp.scan_s if samp.scan_s is not None else whole.scan_s
    dt_u = su.interval_s if sampled_u else (scan if scan is not None else dt_y)
    cubic = regular_y and dt_y > pu / COARSE_SAMPLES_PER_PERIOD
    if not sampled_u:
        rebuild, why = False, "u is stored on change: its timestamps are the switch instants"
    elif scan is not None:
        rebuild = dt_u > 1.5 * scan
        why = (
            f"u is logged every {dt_u:.4g} s, the controller scans every {scan:.4g} s"
            if rebuild
            else "u is logged at the controller's scan"
        )
    elif opts.force_reconstruct:
        rebuild = True
        why = (
            f"u is logged every {dt_u:.4g} s and its logged switches are late by a varying "
            "part of that: the log is coarser than the relay"
        )
    elif dt_y < dt_u / 1.5:
        rebuild = True
        why = f"u is logged every {dt_u:.4g} s, y every {dt_y:.4g} s: the relay acted finer"
    else:
        rebuild = dt_u > pu / COARSE_SAMPLES_PER_PERIOD
        why = (
            f"u is logged every {dt_u:.4g} s, {pu / dt_u:.3g} samples a period, at an unknown "
            "scan: taken as coarser than the relay acted (give --scan-time if it is the scan)"
            if rebuild
            else f"u is logged every {dt_u:.4g} s ({pu / dt_u:.3g} samples a period): taken as "
            "the controller's scan"
        )
    # (once for the phase: every bracket of its switches knows e to half of it)
    y_step = _sampling.value_step(rec.y.window(ph.start, ph.end).values)
    return _Mode(samp, sampled_u, regular_y, cubic, rebuild, scan, dt_u, dt_y, pu, why, y_step)


def _action(rec: Recording, ph: _Phase) -> int:
    """+1 for a reverse-acting loop (``e = sp - y``: ``u`` goes high as ``y`` falls through the
    switching level), -1 for a direct-acting one.

    Told by the direction ``y`` moves at the switches (over a fiftieth of a period): it is
    moving fast there, while the levels of ``y`` at rising and falling switches differ only by
    the hysteresis -- nothing at all without one, and less than the interpolation error of a
    coarse or compressed log.  The levels decide when the slopes do not.
    """
    y = rec.y
    yu = _sw.interp_at(ph.up, y.t, y.values)
    yd = _sw.interp_at(ph.down, y.t, y.values)
    if ph.up.size > 1:
        w = 0.02 * float(np.median(np.diff(ph.up)))

        def slope(t: np.ndarray) -> float:
            return float(
                np.median(_sw.interp_at(t + w, y.t, y.values) - _sw.interp_at(t - w, y.t, y.values))
            )

        s_up, s_dn = slope(ph.up), slope(ph.down)
        if s_up < 0 < s_dn:
            return 1
        if s_dn < 0 < s_up:
            return -1
    return 1 if np.mean(yu) < np.mean(yd) else -1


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


def _analyse_phase(
    rec: Recording,
    ph: _Phase,
    base: _Baseline,
    opts: SegmentOptions,
    mode: _Mode,
    provisional: bool = False,
    again: bool = False,
) -> RelayTest:
    """The relay test of one phase: its switches and switching levels of e, its whole periods,
    settled or rejected with why (``provisional``: a short test keeps what it has).  With an
    ambient signal as the baseline, ``y0`` is its mean over the periods kept (``again``: the
    second pass, about that ``y0``)."""
    path = rec.source.path
    warnings: list[Warning_] = list(base.warnings)
    chatter = _chatter_warning(ph)
    if chatter is not None:
        warnings.append(chatter)
    sw = _phase_switches(rec, ph, base.y0, mode)
    cands, rejected, starts_rising = _candidate_periods(sw.up, sw.down, ph, opts, path)
    kept, dt_u, dt_y = _gap_free_periods(rec, ph, cands, rejected, opts, mode)
    ms = _period_measures(rec.y, kept)
    res = _scan_resolution(mode, dt_u, dt_y, sw, kept, starts_rising)
    st = _settling(ms, opts, base.noise_std, res)
    periods = _settled_periods(kept, ms.F, st, starts_rising, rejected)
    if len(periods) < opts.min_settled_periods:
        if not (provisional and kept):
            raise InsufficientPeriodsError(
                f"{path}: only {len(periods)} settled whole period(s) in the relay test "
                f"(need {opts.min_settled_periods})"
            )
        periods, rejected = _provisional_periods(
            path, kept, ms.F, periods, rejected, starts_rising, opts, base.noise_std, warnings
        )
    rejected.sort(key=lambda r: (r.start, r.index))
    y0_amb = None if again else _ambient_over(rec, base, periods)
    if y0_amb is not None:  # once more, about the ambient over the periods kept
        base = replace(base, y0=y0_amb)
        return _analyse_phase(rec, ph, base, opts, mode, provisional, again=True)
    A_ref = float(np.median(ms.A[len(kept) - st.half :]))
    return _relay_test(ph, base, mode, sw, A_ref, periods, rejected, warnings)


def _ambient_over(rec: Recording, base: _Baseline, periods: list[Period]) -> float | None:
    """The mean of the ambient signal over the whole periods kept, where ``y0`` is the
    ambient's and differs from it (None: nothing to change).  The area ratio over whole
    periods with this ``y0`` is the one of ``y`` minus the ambient sample by sample: a room
    temperature that drifts by 0.3 K over a test moved the incubator's Kp by 3 %."""
    amb = rec.signals.get("ambient")
    if amb is None or not base.source.startswith("ambient") or not periods:
        return None
    w = amb.window(periods[0].start, periods[-1].end).values
    if w.size == 0:
        return None
    y0 = float(np.mean(w))
    return None if y0 == base.y0 else y0


def _chatter_warning(ph: _Phase) -> Warning_ | None:
    """The warning that u chattered in the phase (None: it did not): how many bursts of
    switching on noise were merged or dropped, how long they lasted, and over what span."""
    ch = ph.chatter
    if ch is None:
        if ph.jumps > 1.5 * max(ph.transitions, 1):
            return Warning_(
                "chatter",
                f"u switched {ph.jumps} times for {ph.transitions} relay transitions: the "
                "chatter of a relay without enough hysteresis on a noisy y was merged into "
                "half-cycles (each starts at its first switch)",
            )
        return None
    sw = np.sort(np.r_[ph.up, ph.down])
    half = float(np.median(np.diff(sw))) if sw.size > 1 else np.nan
    at = np.r_[ch.merged, ch.dropped]
    longest = float(np.max(ch.span)) if ch.span.size else 0.0
    return Warning_(
        "chatter",
        f"u switched on noise (a relay without enough hysteresis on a noisy y): {ph.jumps} "
        f"switches for {ph.transitions} relay transitions; {ch.merged.size} burst(s) merged "
        f"into one transition each, at its first switch (the longest {longest:.3g} s, "
        f"{100.0 * longest / half:.3g} % of the median half-period {half:.3g} s), and "
        f"{ch.dropped.size} burst(s) with no net change of level dropped, over "
        f"{float(at.min()):.6g}-{float(at.max()):.6g} s",
    )


@dataclass(frozen=True)
class _Switches:
    """The relay switches of a phase and the error at them: action, switching levels of e."""

    action: int
    bu: _sw.Brackets  # of the rising switches (as logged)
    bd: _sw.Brackets  # of the falling ones
    e_up: float  # [y] switching level of e at the rising switches
    e_dn: float  # [y] ... at the falling ones
    up: np.ndarray  # [s] rising switch instants (logged or reconstructed)
    down: np.ndarray  # [s] falling ones
    info: dict[str, object]  # RelayTest.switch_info

    @property
    def delta_i(self) -> float:
        return 0.5 * (self.e_up + self.e_dn)

    @property
    def hysteresis(self) -> float:
        return 0.5 * (self.e_up - self.e_dn)


def _phase_switches(rec: Recording, ph: _Phase, y0: float, mode: _Mode) -> _Switches:
    """Error at the switches: action, ``delta_i``, hysteresis; the switch instants rebuilt from
    y when u is logged coarser than the relay acted."""
    up, down = ph.up, ph.down
    action = _action(rec, ph)
    kw = mode.kwargs()
    bu = _sw.brackets(rec, up, y0, action, **kw)  # type: ignore[arg-type]
    bd = _sw.brackets(rec, down, y0, action, **kw)  # type: ignore[arg-type]
    e_up = _sw.bracket_level(bu, rising=True)  # rising: e went from <= T to > T
    e_dn = _sw.bracket_level(bd, rising=False)  # falling: e went from >= T to < T
    switch_info: dict[str, object] = {
        "instants": "logged",
        "reason": mode.why,
        "e_up_bracket": list(bu.level_range(True)) if up.size else None,
        "e_down_bracket": list(bd.level_range(False))[::-1] if down.size else None,
    }
    if mode.reconstruct:
        up = _sw.reconstruct(rec, bu, e_up, 1, y0, action, cubic=mode.cubic, scan=mode.scan)
        down = _sw.reconstruct(rec, bd, e_dn, -1, y0, action, cubic=mode.cubic, scan=mode.scan)
        shift = np.r_[ph.up - up, ph.down - down]
        switch_info.update(
            {
                "instants": "reconstructed",
                "method": "crossing of the switching level of e by y's "
                + ("local cubic" if mode.cubic else "linear")
                + " interpolant inside each switch's log interval"
                + (f", moved to the scan ({mode.scan:.4g} s)" if mode.scan else ""),
                "shift_s": {
                    "median": float(np.median(shift)) if shift.size else None,
                    "max": float(np.max(shift)) if shift.size else None,
                },
            }
        )
    return _Switches(action, bu, bd, e_up, e_dn, up, down, switch_info)


_Cand = tuple[int, float, float, float]  # a candidate period: (index, start, end, mid switch)


def _candidate_periods(
    up: np.ndarray, down: np.ndarray, ph: _Phase, opts: SegmentOptions, path: str
) -> tuple[list[_Cand], list[RejectedPeriod], bool]:
    """The candidate whole periods, the stretches that are not, and whether they start on
    rising switches."""
    # rising switch to rising switch; a short test with more whole periods from falling switch
    # to falling switch (one that starts and ends falling) is taken that way instead
    rising = _whole_periods(up, down, ph.start, ph.end, "rising", "falling")
    falling = _whole_periods(down, up, ph.start, ph.end, "falling", "rising")
    if len(rising[0]) >= opts.min_settled_periods + 2 or len(rising[0]) >= len(falling[0]):
        cands, rejected = rising
        starts_rising = True
    else:
        cands, rejected = falling
        starts_rising = False
    if not cands and max(up.size, down.size) < 2:
        raise InsufficientPeriodsError(f"{path}: the relay test has no whole period")
    return cands, rejected, starts_rising


def _gap_free_periods(
    rec: Recording,
    ph: _Phase,
    cands: list[_Cand],
    rejected: list[RejectedPeriod],
    opts: SegmentOptions,
    mode: _Mode,
) -> tuple[list[_Cand], float, float]:
    """The candidate periods without a gap in y (the others go to ``rejected``), and the
    median sample intervals [s] of u and y in the phase."""
    u, y = rec.u, rec.y
    # gaps: missing data, not compression (a compressed y is linear between its archived
    # points; only an interval that spans a turn of the oscillation cannot be)
    # (the intervals in the phase: a long export's elsewhere are not this test's)
    ty, tu = y.window(ph.start, ph.end).t, u.window(ph.start, ph.end).t
    ty, tu = (ty if ty.size > 1 else y.t), (tu if tu.size > 1 else u.t)
    dt_y = float(np.median(np.diff(ty))) if ty.size > 1 else np.inf
    dt_u = float(np.median(np.diff(tu))) if tu.size > 1 else np.inf
    gap_limit = opts.gap_factor * dt_y
    if not mode.regular_y:
        gap_limit = max(gap_limit, 0.5 * mode.pu)
    kept: list[_Cand] = []
    for (i, a, b, mid), gy in zip(cands, _max_gaps(y.t, cands), strict=True):
        if gy > gap_limit:
            rejected.append(
                RejectedPeriod(i, a, b, f"gap of {gy:.3g} s in y (median interval {dt_y:.3g} s)")
            )
            continue
        kept.append((i, a, b, mid))
    if not kept:
        raise InsufficientPeriodsError(
            f"{rec.source.path}: no whole period of the relay test is usable"
        )
    return kept, dt_u, dt_y


@dataclass(frozen=True)
class _Measures:
    """What the settling test compares, per kept period."""

    P: np.ndarray  # [s] length
    A: np.ndarray  # [y] half peak-to-peak amplitude of y
    F: np.ndarray  # [y] amplitude of the fundamental of y
    step: float  # [y] median of each period's largest sample-to-sample step of y


def _period_measures(y: Signal, kept: list[_Cand]) -> _Measures:
    """Length, amplitude and fundamental amplitude of every kept period (all at once)."""
    P = np.array([b - a for _, a, b, _ in kept])
    ka, kb = _rg.bounds(y.t, [a for _, a, _, _ in kept], [b for _, _, b, _ in kept])
    A = 0.5 * _rg.range_ptp(y.values, ka, kb)
    F = fundamental_amplitudes(
        y, np.array([a for _, a, _, _ in kept]), np.array([b for _, _, b, _ in kept])
    )
    # a sampled peak misses the true one by up to one sample step of y
    # the largest sample-to-sample step of each period: steps k .. k+1 inside its samples
    lo, hi = int(ka.min()), int(kb.max())
    dy = np.abs(np.diff(y.values[lo:hi]))
    step = float(np.median(_rg.range_reduce(np.maximum, dy, ka - lo, kb - 1 - lo, empty=0.0)))
    return _Measures(P, A, F, step)


@dataclass(frozen=True)
class _Resolution:
    """What the sampling can resolve of a period's switches [s] and of ``y`` [y]."""

    scan: float  # [s] the relay's own scan (its period moves by whole scans): start-up test
    scan_d: float  # [s] ... for the test of a disturbed period
    instant: np.ndarray  # [s] per kept period: the width within which its end switches are
    #   known (a logged one to its sample interval; a reconstructed one to the rounding of y
    #   over the slope of e, at most the log interval)
    y_step: float  # [y] the rounding step of the stored y (0: none)
    samples: float  # samples of y a period


def _scan_resolution(
    mode: _Mode, dt_u: float, dt_y: float, sw: _Switches, kept: list[_Cand], starts_rising: bool
) -> _Resolution:
    """How far a switch may be off the relay's own instant (for the start-up test and for the
    test of a disturbed period), and how well the log knows each kept period's switches and
    ``y``."""
    # the relay switches on the scan: a period is one scan longer or shorter, and the shape of
    # y, its fundamental included, changes by about twice that fraction
    if mode.reconstruct:
        # instants to a fraction of the log interval for the start-up; but the relay's own
        # period moves by whole scans, and an unknown scan may be as long as half the log
        # interval, which a later period may show without being disturbed
        scan = mode.scan if mode.scan is not None else 0.1 * mode.dt_u
        scan_d = mode.scan if mode.scan is not None else 0.5 * mode.dt_u
        at, br = (sw.up, sw.bu) if starts_rising else (sw.down, sw.bd)
        w = _rounding_widths(br)
        ka = np.searchsorted(at, [c[1] for c in kept])
        kb = np.searchsorted(at, [c[2] for c in kept])
        instant = np.maximum(np.maximum(w[ka], w[kb]), scan)
    else:
        if not mode.sampled_u:  # on-change timestamps: exact to the (unknown) scan
            scan = mode.scan if mode.scan is not None else min(mode.dt_y, mode.pu / 200)
        else:  # a logged switch is known to its sample interval
            scan = max(dt_u, dt_y)
        scan_d = scan
        instant = np.full(len(kept), scan)
    q = mode.y_step or 0.0
    return _Resolution(scan, scan_d, instant, q, mode.pu / dt_y if dt_y > 0 else np.inf)


def _rounding_widths(br: _sw.Brackets) -> np.ndarray:
    """[s] per switch: the width within which the rounding of ``y`` leaves its reconstructed
    instant.  ``e`` at the bracket's ends and the switching level are each known to half the
    step of ``y``, so the crossing to a step over the slope of ``e`` either way; at most the
    bracket (the log interval of ``u``: a switch where ``e`` hardly moves, as at the onset of
    the response to the step into the test, is known to no better)."""
    span = br.t_hi - br.t_lo
    if br.half_step <= 0:
        return np.zeros(span.size)
    rise = np.abs(br.e_hi - br.e_lo)
    w = 4.0 * br.half_step * span / np.where(rise > 0, rise, np.inf)
    out: np.ndarray = np.where(rise > 0, np.minimum(w, span), span)
    return out


_MEASURE_NAMES = ("period", "amplitude", "fundamental amplitude")
_MEASURE_UNITS = (" s", "", "")


_Limits = tuple[tuple[np.ndarray, np.ndarray, np.ndarray], tuple[float, float, float]]


def _floors(ms: _Measures, noise_std: float, res: _Resolution, sc: float) -> _Limits:
    """The least tolerances of period (per period), amplitude and fundamental amplitude for
    a relay scan ``sc`` [s], and the spread the sampling alone gives each between periods (a
    robust sd of a few periods is not taken below it)."""
    f_scan = 5.0 * sc / float(np.median(ms.P)) * float(np.median(ms.F))
    n = ms.P.size
    floors = (
        2.5 * np.maximum(res.instant, sc),
        np.full(n, max(3.0 * noise_std, ms.step)),
        np.full(n, f_scan),
    )
    # a length: two instants, each anywhere in its width; a peak: within the floor's step;
    # the fundamental: the rounding's (and noise's) sd on a Fourier coefficient of N samples
    sd_f = float(np.hypot(res.y_step / np.sqrt(12.0), noise_std) * np.sqrt(2.0 / res.samples))
    return floors, (float(np.median(res.instant)) / np.sqrt(6.0), 0.0, sd_f)


def _deviations(
    ms: _Measures,
    limits: _Limits,
    ref_from: int,
    k: float,
    settle: float,
) -> tuple[np.ndarray, list[str]]:
    """Per period: the largest deviation in units of its tolerance, and why.  The tolerance
    is ``k`` times the spread of the reference periods -- their robust sd, not below the
    spread the sampling gives -- and at least the floor and ``settle`` of the value."""
    n = ms.P.size
    z = np.zeros(n)
    why = [""] * n
    floors, res_sd = limits
    for x, floor, sd_s, name, unit in zip(
        (ms.P, ms.A, ms.F), floors, res_sd, _MEASURE_NAMES, _MEASURE_UNITS, strict=True
    ):
        tail = x[ref_from:]
        ref = float(np.median(tail))
        tol = np.maximum(max(settle * abs(ref), k * max(_robust_sd(tail), sd_s)), floor)
        zx = np.abs(x - ref) / np.where(tol > 0, tol, np.inf)
        for j in np.nonzero(zx > z)[0]:
            z[j] = zx[j]
            why[j] = f"{name} {x[j]:.4g}{unit} vs settled {ref:.4g}{unit}"
    return z, why


@dataclass(frozen=True)
class _Settling:
    """Which kept periods are start-up and which are disturbed."""

    half: int  # the last half of the periods: the start-up test's reference
    settled_at: int  # the first period within tolerance after the start-up
    first: int  # the first settled period (one more after a transient that was seen)
    why0: list[str]  # per period: why it is not settled
    z1: np.ndarray  # per period: its deviation from the settled ones, in tolerances
    why1: list[str]  # ... and why


def _settling(ms: _Measures, opts: SegmentOptions, noise_std: float, res: _Resolution) -> _Settling:
    """The start-up periods and the disturbed ones among the kept periods."""
    n = ms.P.size
    settle = opts.settle_tolerance
    # start-up: leading periods until two in a row are within 3 robust sd of the last half
    # (the fundamental amplitude sees a start-up transient that noise hides from the peaks)
    half = max(1, int(np.ceil(n / 2)))
    z0, why0 = _deviations(ms, _floors(ms, noise_std, res, res.scan), n - half, 3.0, settle)
    ok0 = z0 <= 1.0
    first = next((j for j in range(n) if ok0[j] and (j + 1 == n or ok0[j + 1])), n)
    # a transient that was seen decays geometrically: the first period within tolerance after
    # it still carries some of it (on the slow SOPDT with hysteresis at N/S 0.02 its start
    # state varied 1.4 times as much as a settled one's), so one more period goes
    settled_at = first
    if 0 < first < n - opts.min_settled_periods:
        first += 1
    # disturbed: a later period beyond 5 robust sd of all the settled ones.  Noise alone makes
    # the spread of period and amplitude heavy-tailed (a chatter burst merged one scan early
    # or late), and every period dropped from the middle leaves two uncancelled end terms in
    # the area ratio, so only clear outliers go.
    lim = _floors(ms, noise_std, res, res.scan_d)
    # Their spread is taken from the first period within tolerance on (the one dropped after
    # a transient too): the robust sd of the two or three periods after it collapses to the
    # floor when two of them agree (the incubator's 710.4, 732.4, 710.4 s: 0, and 732 s
    # rejected at 3 %, where its seven periods spread by 1.7 %)
    z1, why1 = _deviations(ms, lim, min(settled_at, n - 1), 5.0, settle)
    return _Settling(half, settled_at, first, why0, z1, why1)


def _period(starts_rising: bool, i: int, a: float, b: float, mid: float, f: float) -> Period:
    """The Period ``i`` from ``a`` to ``b`` [s], its switch of the other direction at ``mid``."""
    if starts_rising:
        return Period(i, a, b, mid, a_fund=f)
    return Period(i, a, b, a, switch_up=mid, a_fund=f)


def _settled_periods(
    kept: list[_Cand],
    F: np.ndarray,
    st: _Settling,
    starts_rising: bool,
    rejected: list[RejectedPeriod],
) -> list[Period]:
    """The settled periods; the start-up and disturbed ones go to ``rejected`` with why."""
    periods: list[Period] = []
    for j, (i, a, b, mid) in enumerate(kept):
        if j < st.settled_at:
            rejected.append(RejectedPeriod(i, a, b, f"start-up: not settled ({st.why0[j]})"))
        elif j < st.first:
            rejected.append(
                RejectedPeriod(i, a, b, "start-up: the first period after the transient")
            )
        elif st.z1[j] > 1.0:
            rejected.append(RejectedPeriod(i, a, b, f"disturbed ({st.why1[j]})"))
        else:
            periods.append(_period(starts_rising, i, a, b, mid, float(F[j])))
    return periods


def _provisional_periods(
    path: str,
    kept: list[_Cand],
    F: np.ndarray,
    periods: list[Period],
    rejected: list[RejectedPeriod],
    starts_rising: bool,
    opts: SegmentOptions,
    noise_std: float,
    warnings: list[Warning_],
) -> tuple[list[Period], list[RejectedPeriod]]:
    """The periods of a short or aborted test, with the ``not-settled`` warning (appended to
    ``warnings``): the settled ones, or the last period when none is."""
    # a short or aborted test: what it has, said to be provisional (a post-mortem needs
    # Ku and Pu from the cycles there are) -- if y answers the relay at all: a few jumps of
    # u in normal operation whose y "oscillation" is its noise are no test
    f_y = float(np.median(F))
    if not f_y > 2.0 * noise_std:
        raise NoRelayTestError(
            f"{path}: no relay test found: {len(kept)} whole period(s) of u switching "
            "between two levels, but y "
            f"does not oscillate above its noise (amplitude {f_y:.3g}, noise sd "
            f"{noise_std:.3g}): not a relay test"
        )
    n_settled = len(periods)
    if not periods:
        i, a, b, mid = kept[-1]
        periods = [_period(starts_rising, i, a, b, mid, float(F[-1]))]
        rejected = [r for r in rejected if not (r.index == i and r.start == a)]
    warnings.append(
        Warning_(
            "not-settled",
            f"provisional: the test has {len(kept)} whole period(s), {n_settled} of them "
            f"settled (a settled oscillation needs {opts.min_settled_periods}); its numbers "
            f"rest on {len(periods)} period(s) that may still carry the start-up",
        )
    )
    return periods, rejected


def _relay_test(
    ph: _Phase,
    base: _Baseline,
    mode: _Mode,
    sw: _Switches,
    A_ref: float,
    periods: list[Period],
    rejected: list[RejectedPeriod],
    warnings: list[Warning_],
) -> RelayTest:
    """The RelayTest of a phase, from its parts."""
    h = 0.5 * (ph.u_hi - ph.u_lo)
    delta_o = 0.5 * (ph.u_hi + ph.u_lo) - base.u0
    delta_i = sw.delta_i
    kind = relay_kind(delta_i, delta_o, A_ref, h)
    return RelayTest(
        start=ph.start,
        end=ph.end,
        u0=float(base.u0),
        y0=float(base.y0),
        baseline_source=base.source,
        baseline_span=base.span,
        u_high=ph.u_hi,
        u_low=ph.u_lo,
        h=float(h),
        delta_o=float(delta_o),
        delta_i=float(delta_i),
        hysteresis=float(sw.hysteresis),
        action=sw.action,
        kind=kind,  # type: ignore[arg-type]
        switches_up=sw.up,
        switches_down=sw.down,
        periods=tuple(periods),
        rejected=tuple(rejected),
        warnings=tuple(warnings),
        noise_std=base.noise_std,
        switch_source="reconstructed" if mode.reconstruct else "logged",
        logged_up=ph.up,
        logged_down=ph.down,
        sampling=mode.sampling,
        switch_info=sw.info,
        noise_source=base.noise_source,
        switch_geometry=_sw.SwitchGeometry(
            sw.bu, sw.bd, sw.e_up, sw.e_dn, mode.cubic, mode.scan, sw.action, base.y0
        )
        if mode.reconstruct
        else None,
        logged_start=ph.start if mode.reconstruct else None,
    )


def _whole_periods(
    starts: np.ndarray, mids: np.ndarray, t_first: float, t_end: float, one: str, other: str
) -> tuple[list[tuple[int, float, float, float]], list[RejectedPeriod]]:
    """Candidate whole periods from each switch in ``starts`` to the next, with the one switch
    of the other direction inside (``(index, start, end, that switch)``), and the stretches that
    are not whole periods, with why."""
    rejected: list[RejectedPeriod] = []
    if starts.size and starts[0] > t_first:
        rejected.append(
            RejectedPeriod(-1, t_first, float(starts[0]), f"lead-in before the first {one} switch")
        )
    cands: list[tuple[int, float, float, float]] = []
    # the switches of the other direction strictly inside each period, by bisection (a mask
    # over all of them per period cost 0.1 s for the 3,333 periods of a 2 M-sample log)
    ms = np.sort(np.asarray(mids, float))
    lo = np.searchsorted(ms, starts[:-1], side="right")
    count = np.searchsorted(ms, starts[1:], side="left") - lo
    for i in range(starts.size - 1):
        a, b = float(starts[i]), float(starts[i + 1])
        if count[i] != 1:
            n_in = max(int(count[i]), 0)
            rejected.append(RejectedPeriod(i, a, b, f"{n_in} {other} switches in the period"))
            continue
        cands.append((i, a, b, float(ms[lo[i]])))
    if starts.size and t_end > starts[-1]:
        rejected.append(
            RejectedPeriod(starts.size - 1, float(starts[-1]), t_end, "partial trailing period")
        )
    return cands, rejected


def _check_relay_signature(
    path: str, y: Signal, up: np.ndarray, down: np.ndarray, t0: float, t1: float
) -> None:
    """A relay switches when y crosses a fixed level: y at the rising switches (and at the
    falling ones) must agree to a fraction of the oscillation of y.  A teleoperated or
    scheduled square wave of u does not have this property."""
    seg = y.window(t0, t1)
    # one whole period at least: two switches of one direction and one of the other between
    if max(up.size, down.size) < 2 or min(up.size, down.size) < 1 or seg.t.size < 4:
        raise NoRelayTestError(
            f"{path}: no relay test found (u switches {up.size} time(s) up and {down.size} "
            "time(s) down between its relay levels with y data: a relay test needs one whole "
            "period, two switches of one direction with one of the other between)"
        )
    p2p = float(np.ptp(seg.values))
    if not p2p > 0:
        raise NoRelayTestError(f"{path}: no relay test found (y does not move while u switches)")
    yu = _sw.interp_at(up, y.t, y.values)
    yd = _sw.interp_at(down, y.t, y.values)
    spread = max(
        _robust_sd(yu) if yu.size >= 3 else float(np.ptp(yu)),
        _robust_sd(yd) if yd.size >= 3 else float(np.ptp(yd)),
    )
    if spread > 0.15 * p2p:
        raise NoRelayTestError(
            f"{path}: no relay test found (u switches between two levels, but not when y "
            "crosses a fixed level)"
        )


def fundamental_amplitude(y: Signal, a: float, b: float) -> float:
    """``|Y_1|``: amplitude of the first harmonic of ``y`` over one period ``[a, b]``.

    Noise averages out of this Fourier integral, while it adds to the peaks of ``y``: the
    robust alternative to the half peak-to-peak ``a`` of Eq. 1, and the settling test's
    measure of a start-up transient.  The integral is exact for ``y`` linear between its
    samples (:func:`relayid.harmonics.fourier_linear_periods`; a trapezoid rule on
    ``y e^{-iwt}`` would err by several % on a compressed ``y`` with a few points a period).
    """
    return float(fundamental_amplitudes(y, np.array([a]), np.array([b]))[0])


def fundamental_amplitudes(y: Signal, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """:func:`fundamental_amplitude` of every period ``[a_i, b_i]`` at once
    (:func:`relayid.harmonics.fourier_linear_fundamental`: a few passes over the samples, not
    a call per period)."""
    from ._numerics.fourier import fourier_linear_fundamental

    a = np.asarray(a, float)
    b = np.asarray(b, float)
    if a.size == 0:
        return np.zeros(0)
    c = fourier_linear_fundamental(y.t, y.values, a, b)
    return np.abs(c * 2.0 / np.where(b > a, b - a, np.nan))


def _robust_sd(x: Sequence[float] | np.ndarray) -> float:
    x = np.asarray(x, float)
    if x.size < 3:
        return 0.0
    return float(1.4826 * np.median(np.abs(x - np.median(x))))


def with_instants(
    test: RelayTest,
    up: np.ndarray,
    down: np.ndarray,
    info: dict[str, object] | None = None,
    start: float | None = None,
) -> RelayTest:
    """``test`` with new switch instants (one for each of its switches, in the same order):
    its periods and rejected stretches move with them; ``info`` is added to ``switch_info``.
    ``start`` [s]: a new instant of the step into the test (the baseline ends there)."""
    move = dict(zip(map(float, test.switches_up), map(float, up), strict=True))
    move.update(zip(map(float, test.switches_down), map(float, down), strict=True))

    def m(x: float) -> float:
        return move.get(float(x), float(x))

    periods = tuple(
        replace(
            p,
            start=m(p.start),
            end=m(p.end),
            switch_down=m(p.switch_down),
            switch_up=None if p.switch_up is None else m(p.switch_up),
            a_fund=None,
        )
        for p in test.periods
    )
    rejected = tuple(replace(r, start=m(r.start), end=m(r.end)) for r in test.rejected)
    sinfo = {**dict(test.switch_info), **(info or {})}
    shift = np.r_[test.logged_up - up, test.logged_down - down]
    if shift.size:
        sinfo["shift_s"] = {"median": float(np.median(shift)), "max": float(np.max(shift))}
    extra: dict[str, object] = {}
    if start is not None and test.logged_start is not None:
        extra["start"] = float(start)
        if test.baseline_span is not None and test.baseline_span[1] == test.start:
            extra["baseline_span"] = (test.baseline_span[0], float(start))
        sinfo["start_shift_s"] = float(test.logged_start - start)
    return replace(
        test,
        switches_up=up,
        switches_down=down,
        periods=periods,
        rejected=rejected,
        switch_info=sinfo,
        **extra,  # type: ignore[arg-type]
    )
