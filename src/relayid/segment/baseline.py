"""The baseline of a test, ``(u0, y0)`` and the noise of ``y`` (step 3 of
:mod:`relayid.segment`): from the user, an ambient signal, the steady data before the test (a
regular log's samples, or a signal stored on change or compressed read between them), the
steady state after it, or the setpoint; the stretch at rest before the first switch
(:func:`_steady_lead`) is cut off the test first."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .. import sampling as _sampling
from ..records import NO_BASELINE, Period, Recording, Signal, Warning_
from .levels import _Phase
from .options import SegmentOptions


@dataclass(frozen=True)
class _Baseline:
    u0: float
    y0: float
    source: str
    span: tuple[float, float] | None
    noise_std: float
    warnings: tuple[Warning_, ...]
    noise_source: str = "baseline"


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
    from .._numerics.integrate import integrate_linear, integrate_step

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
