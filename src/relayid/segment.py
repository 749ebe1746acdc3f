"""Find the relay test in a recording: window, baseline, relay levels, switches, periods.

The segmenter works on the controller output ``u`` first (a relay test is the stretch where
``u`` jumps back and forth between two levels), then on ``y`` (baseline, switching levels of the
error, settling of period and amplitude).

Steps (:func:`find_relay_tests`):

1. **Jumps of u.**  A relay switch is a jump of ``u`` larger than 30 % of the 8th-largest jump in
   the recording (a test of even a few periods has at least eight jumps of size ``2h``; normal
   operation moves ``u`` in small steps).  Consecutive jumps of alternating sign, none separated
   by more than eight times their median spacing, form a run; the longest run is the test.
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
5. **Periods.**  Rising switch to rising switch.  Leading periods are rejected as start-up until
   two in a row have settled (length and half peak-to-peak amplitude within tolerance of the
   median of the last half); later outliers are rejected as disturbed; periods with a gap in the
   data are rejected; the part before the first rising switch and after the last one are not
   whole periods.  Every rejected stretch keeps its reason.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import InsufficientPeriodsError, NoRelayTestError
from .records import Period, Recording, RejectedPeriod, RelayTest, Signal, Warning_

__all__ = ["SegmentOptions", "find_relay_tests", "relay_kind"]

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
        period that holds it.
    """

    u0: float | None = None
    y0: float | None = None
    settle_tolerance: float = 0.005
    baseline_periods: float = 10.0
    gap_factor: float = 5.0
    min_settled_periods: int = MIN_SETTLED_PERIODS


def relay_kind(delta_i: float, delta_o: float, a: float, h: float) -> str:
    """Classify the relay: a bias counts when it exceeds 3 % of ``a`` (input) or ``h`` (output)."""
    bi = abs(delta_i) > 0.03 * a
    bo = abs(delta_o) > 0.03 * h
    return {
        (False, False): "ideal",
        (True, False): "input-biased",
        (False, True): "output-biased",
        (True, True): "input-and-output-biased",
    }[(bi, bo)]


@dataclass(frozen=True)
class _Run:
    idx: np.ndarray  # indices into u of the jumps (new value first seen at u.t[idx])
    sign: np.ndarray  # +1 rising, -1 falling


def _jump_runs(u: Signal, path: str) -> list[_Run]:
    v = u.values
    if v.size < 10:
        raise NoRelayTestError(f"{path}: too few samples of u ({v.size}) for a relay test")
    du = np.diff(v)
    mag = np.abs(du)
    nz = mag[mag > 0]
    if nz.size < 4:
        raise NoRelayTestError(f"{path}: u never switches; no relay test found")
    k = min(8, nz.size)
    ref = np.partition(nz, nz.size - k)[nz.size - k]
    cand = np.nonzero(mag > 0.3 * ref)[0] + 1
    if cand.size < 4:
        raise NoRelayTestError(f"{path}: u does not oscillate between two levels; no relay test")
    sign = np.sign(du[cand - 1]).astype(int)
    t = u.t[cand]
    # split where the sign does not alternate
    runs: list[_Run] = []
    start = 0
    for i in range(1, cand.size + 1):
        if i == cand.size or sign[i] == sign[i - 1]:
            runs.extend(_split_by_gaps(cand[start:i], sign[start:i], t[start:i]))
            start = i
    return runs


def _split_by_gaps(idx: np.ndarray, sign: np.ndarray, t: np.ndarray) -> list[_Run]:
    if idx.size < 2:
        return [_Run(idx, sign)]
    gaps = np.diff(t)
    med = float(np.median(gaps))
    cut = np.nonzero(gaps > 8.0 * med)[0]
    out = []
    lo = 0
    for c in list(cut) + [idx.size - 1]:
        out.append(_Run(idx[lo : c + 1], sign[lo : c + 1]))
        lo = c + 1
    return out


def _held_level(u: Signal, i0: int, i1: int) -> float:
    """Median of u over samples i0 .. i1-1 (the value held after a jump at i0)."""
    return float(np.median(u.values[i0 : max(i1, i0 + 1)]))


def _bracket_threshold(lo_vals: np.ndarray, hi_vals: np.ndarray) -> float:
    """A threshold T with lo_vals <= T < hi_vals for every switch: the middle of the common
    bracket, or the median of the bracket midpoints when noise leaves no common bracket."""
    lo, hi = float(np.max(lo_vals)), float(np.min(hi_vals))
    if lo <= hi:
        return 0.5 * (lo + hi)
    return float(np.median(0.5 * (lo_vals + hi_vals)))


def _max_gap(t: np.ndarray, a: float, b: float) -> float:
    i0, i1 = np.searchsorted(t, [a, b])
    seg = t[max(i0 - 1, 0) : min(i1 + 1, t.size)]
    return float(np.max(np.diff(seg))) if seg.size > 1 else float("inf")


def find_relay_tests(rec: Recording, options: SegmentOptions | None = None) -> list[RelayTest]:
    """Find the relay test(s) in ``rec``.

    Returns
    -------
    list of RelayTest
        One entry per relay phase (currently the single longest test).

    Raises
    ------
    NoRelayTestError
        ``u`` holds no sustained two-level oscillation.
    InsufficientPeriodsError
        A test was found but fewer than ``min_settled_periods`` whole, settled periods.
    """
    opts = options or SegmentOptions()
    path = rec.source.path
    u = rec.u
    runs = _jump_runs(u, path)
    run = max(runs, key=lambda r: r.idx.size)
    if run.idx.size < 5:
        raise NoRelayTestError(
            f"{path}: no relay test found (u never oscillates for two whole periods)"
        )
    return [_analyse_run(rec, run, opts)]


def _analyse_run(rec: Recording, run: _Run, opts: SegmentOptions) -> RelayTest:
    path = rec.source.path
    u, y = rec.u, rec.y
    warnings: list[Warning_] = []
    idx, sign = run.idx, run.sign
    n_u = u.values.size
    # level held after each jump of the run (the last one is after the test)
    nxt = np.r_[idx[1:], n_u]
    held = np.array([_held_level(u, i, j) for i, j in zip(idx, nxt, strict=True)])
    inner = np.arange(idx.size - 1)  # levels between jumps inside the run
    hi_lv = held[inner][sign[inner] > 0]
    lo_lv = held[inner][sign[inner] < 0]
    if hi_lv.size < 2 or lo_lv.size < 2:
        raise NoRelayTestError(f"{path}: no relay test found (u has no two repeated levels)")
    u_hi, u_lo = float(np.median(hi_lv)), float(np.median(lo_lv))
    h = 0.5 * (u_hi - u_lo)
    if not h > 0:
        raise NoRelayTestError(f"{path}: no relay test found (u levels do not alternate)")
    tol = 0.1 * (u_hi - u_lo)
    before = np.r_[_held_level(u, max(idx[0] - 5, 0), idx[0]), held[:-1]]
    is_switch = np.where(
        sign > 0,
        (np.abs(before - u_lo) < tol) & (np.abs(held - u_hi) < tol),
        (np.abs(before - u_hi) < tol) & (np.abs(held - u_lo) < tol),
    )
    sw = np.nonzero(is_switch)[0]
    if sw.size < 4:
        raise NoRelayTestError(f"{path}: no relay test found (fewer than two relay periods)")
    t_first = float(u.t[idx[0]])
    if is_switch[0]:
        # the first jump is already a relay switch: the test began before it, when u last
        # entered the relay level (at the start of the data if it never left it)
        lvl = u_lo if sign[0] > 0 else u_hi
        off = np.nonzero(np.abs(u.values[: idx[0]] - lvl) >= tol)[0]
        t_first = float(u.t[off[-1] + 1]) if off.size else float(u.t[0])
    last_sw = sw[-1]
    t_end = float(u.t[idx[last_sw + 1]]) if last_sw + 1 < idx.size else float(u.t[-1])
    # a jump out of the run right after the last switch also ends the test
    t_sw = u.t[idx[sw]]
    up = t_sw[sign[sw] > 0]
    down = t_sw[sign[sw] < 0]
    _check_relay_signature(path, y, up, down, t_first, t_end)
    med_half = float(np.median(np.diff(t_sw)))
    pu_est = 2 * med_half

    # -- baseline ---------------------------------------------------------------------------
    b_lo = max(float(u.t[0]), t_first - opts.baseline_periods * pu_est)
    pre_u = u.window(b_lo, np.nextafter(t_first, -np.inf))
    pre_y = y.window(b_lo, np.nextafter(t_first, -np.inf))
    span: tuple[float, float] | None = None
    noise_std = 0.0
    if t_first > b_lo and pre_y.t.size >= 2 and pre_u.t.size >= 1:
        span = (b_lo, t_first)
        u0_pre = float(np.median(pre_u.values))
        y0_pre = float(np.mean(pre_y.values))
        d = np.diff(pre_y.values)
        noise_std = float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(2))
        if t_first - b_lo < 0.5 * pu_est:
            warnings.append(
                Warning_(
                    "baseline-short",
                    f"only {t_first - b_lo:.3g} s of steady data before the test "
                    f"(half a period is {0.5 * pu_est:.3g} s)",
                )
            )
        source = "pre-test"
    else:
        u0_pre = None
        y0_pre = None
        source = ""
    if y0_pre is None and rec.sp is not None:
        y0_pre = float(np.median(rec.sp.window(t_first, t_end).values))
        source = "setpoint"
    if u0_pre is None:
        u0_pre = 0.5 * (u_hi + u_lo)
        warnings.append(
            Warning_(
                "baseline-assumed",
                "no steady data before the test: u0 taken as the relay centre "
                "(delta_o = 0 assumed)",
            )
        )
        source = source or "relay-center"
    if y0_pre is None:
        raise InsufficientPeriodsError(
            f"{path}: no baseline for y (no data before the test and no setpoint); give --y0"
        )
    u0 = opts.u0 if opts.u0 is not None else u0_pre
    y0 = opts.y0 if opts.y0 is not None else y0_pre
    if opts.u0 is not None or opts.y0 is not None:
        source = "user" if (opts.u0 is not None and opts.y0 is not None) else source + "+user"
    delta_o = 0.5 * (u_hi + u_lo) - u0

    # -- error at the switches: action, delta_i, hysteresis ------------------------------------
    def y_pair(ts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        j = np.searchsorted(y.t, ts, side="right") - 1
        j = np.clip(j, 1, y.t.size - 1)
        return y.values[j - 1], y.values[j]

    def ysp_at(ts: np.ndarray) -> np.ndarray:
        if rec.sp is not None and rec.sp.t.size:
            return np.interp(ts, rec.sp.t, rec.sp.values)
        return np.full(ts.shape, y0)

    yu_prev, yu_now = y_pair(up)
    yd_prev, yd_now = y_pair(down)
    action = 1 if np.mean(yu_now) < np.mean(yd_now) else -1
    eu_prev, eu_now = action * (ysp_at(up) - yu_prev), action * (ysp_at(up) - yu_now)
    ed_prev, ed_now = action * (ysp_at(down) - yd_prev), action * (ysp_at(down) - yd_now)
    e_up = _bracket_threshold(eu_prev, eu_now)  # rising: e went from <= T to > T
    e_dn = _bracket_threshold(ed_now, ed_prev)  # falling: e went from >= T to < T
    delta_i = 0.5 * (e_up + e_dn)
    hyst = 0.5 * (e_up - e_dn)

    # -- periods ------------------------------------------------------------------------------
    rejected: list[RejectedPeriod] = []
    if up.size < 2:
        raise InsufficientPeriodsError(f"{path}: the relay test has no whole period")
    if up[0] > t_first:
        rejected.append(
            RejectedPeriod(-1, t_first, float(up[0]), "lead-in before the first rising switch")
        )
    cands: list[tuple[int, float, float, float]] = []
    for i in range(up.size - 1):
        a, b = float(up[i]), float(up[i + 1])
        dn = down[(down > a) & (down < b)]
        if dn.size != 1:
            rejected.append(RejectedPeriod(i, a, b, f"{dn.size} falling switches in the period"))
            continue
        cands.append((i, a, b, float(dn[0])))
    n_complete = up.size - 1
    if t_end > up[-1]:
        rejected.append(RejectedPeriod(n_complete, float(up[-1]), t_end, "partial trailing period"))
    # gaps
    dt_y = float(np.median(np.diff(y.t))) if y.t.size > 1 else np.inf
    dt_u = float(np.median(np.diff(u.t))) if u.t.size > 1 else np.inf
    kept: list[tuple[int, float, float, float]] = []
    for i, a, b, dn in cands:
        gy = _max_gap(y.t, a, b)
        if gy > opts.gap_factor * dt_y:
            rejected.append(
                RejectedPeriod(i, a, b, f"gap of {gy:.3g} s in y (median interval {dt_y:.3g} s)")
            )
            continue
        kept.append((i, a, b, dn))
    if not kept:
        raise InsufficientPeriodsError(f"{path}: no whole period of the relay test is usable")
    P = np.array([b - a for _, a, b, _ in kept])
    A = np.array([_half_p2p(y, a, b) for _, a, b, _ in kept])
    half = max(1, int(np.ceil(len(kept) / 2)))
    P_ref, A_ref = float(np.median(P[-half:])), float(np.median(A[-half:]))
    tolP = max(opts.settle_tolerance * P_ref, 2.0 * dt_u, 2.0 * dt_y, 3.0 * _robust_sd(P[-half:]))
    # a sampled peak misses the true one by up to one sample step of y
    step = float(np.median([_max_step(y, a, b) for _, a, b, _ in kept]))
    tolA = max(opts.settle_tolerance * A_ref, 3.0 * _robust_sd(A[-half:]), 3.0 * noise_std, step)
    ok = (np.abs(P - P_ref) <= tolP) & (np.abs(A - A_ref) <= tolA)
    first = next(
        (j for j in range(len(kept)) if ok[j] and (j + 1 == len(kept) or ok[j + 1])), len(kept)
    )
    periods: list[Period] = []
    for j, (i, a, b, dn) in enumerate(kept):
        why = (
            f"period {P[j]:.4g} s vs settled {P_ref:.4g} s"
            if abs(P[j] - P_ref) > tolP
            else f"amplitude {A[j]:.4g} vs settled {A_ref:.4g}"
        )
        if j < first:
            rejected.append(RejectedPeriod(i, a, b, f"start-up: not settled ({why})"))
        elif not ok[j]:
            rejected.append(RejectedPeriod(i, a, b, f"disturbed ({why})"))
        else:
            periods.append(Period(i, a, b, dn))
    if len(periods) < opts.min_settled_periods:
        raise InsufficientPeriodsError(
            f"{path}: only {len(periods)} settled whole period(s) in the relay test "
            f"(need {opts.min_settled_periods})"
        )
    rejected.sort(key=lambda r: (r.start, r.index))
    kind = relay_kind(delta_i, delta_o, A_ref, h)
    return RelayTest(
        start=t_first,
        end=t_end,
        u0=float(u0),
        y0=float(y0),
        baseline_source=source,
        baseline_span=span,
        u_high=u_hi,
        u_low=u_lo,
        h=float(h),
        delta_o=float(delta_o),
        delta_i=float(delta_i),
        hysteresis=float(hyst),
        action=action,
        kind=kind,  # type: ignore[arg-type]
        switches_up=up,
        switches_down=down,
        periods=tuple(periods),
        rejected=tuple(rejected),
        warnings=tuple(warnings),
        noise_std=noise_std,
    )


def _check_relay_signature(
    path: str, y: Signal, up: np.ndarray, down: np.ndarray, t0: float, t1: float
) -> None:
    """A relay switches when y crosses a fixed level: y at the rising switches (and at the
    falling ones) must agree to a fraction of the oscillation of y.  A teleoperated or
    scheduled square wave of u does not have this property."""
    seg = y.window(t0, t1)
    if up.size < 2 or down.size < 2 or seg.t.size < 4:
        raise NoRelayTestError(f"{path}: no relay test found (too few switches of u with y data)")
    p2p = float(np.ptp(seg.values))
    if not p2p > 0:
        raise NoRelayTestError(f"{path}: no relay test found (y does not move while u switches)")
    yu = np.interp(up, y.t, y.values)
    yd = np.interp(down, y.t, y.values)
    spread = max(
        _robust_sd(yu) if yu.size >= 3 else float(np.ptp(yu)),
        _robust_sd(yd) if yd.size >= 3 else float(np.ptp(yd)),
    )
    if spread > 0.15 * p2p:
        raise NoRelayTestError(
            f"{path}: no relay test found (u switches between two levels, but not when y "
            "crosses a fixed level)"
        )


def _half_p2p(y: Signal, a: float, b: float) -> float:
    seg = y.window(a, b).values
    return 0.5 * float(np.max(seg) - np.min(seg)) if seg.size else float("nan")


def _max_step(y: Signal, a: float, b: float) -> float:
    seg = y.window(a, b).values
    return float(np.max(np.abs(np.diff(seg)))) if seg.size > 1 else 0.0


def _robust_sd(x: Sequence[float] | np.ndarray) -> float:
    x = np.asarray(x, float)
    if x.size < 3:
        return 0.0
    return float(1.4826 * np.median(np.abs(x - np.median(x))))
