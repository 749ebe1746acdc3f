"""Switching levels and switch instants of a relay test, from logs coarser than the relay.

A digital relay switches at the first scan at which the error ``e`` has passed its switching
level (``e > delta_i + eps`` up, ``e < delta_i - eps`` down).  Each logged switch of ``u``
therefore *brackets* its level: ``e`` was on one side of it at the start of the bracket and on
the other at its end.  The bracket is one scan wide on a scan-rate log, and one log interval
wide when ``u`` is stored every n-th scan.

1. **Brackets** (:func:`brackets`): the time bracket of each switch -- ``(previous sample of u,
   logged switch]`` for a sampled ``u``; for a ``u`` stored on change (exact timestamps) the
   scan before the change -- and the error ``e = action (sp - y)`` at its two ends, ``y`` read
   on its own samples (linear between them, or a local cubic through four samples when ``y``
   is a coarse regular log, whose curvature a straight line would miss).
2. **Levels** (:func:`bracket_level`): the level of all rising (falling) switches together is
   the middle of the intersection of their brackets: many switches at unrelated sampling
   phases pin it far more tightly than any one bracket.  ``delta_i = (e_up + e_down)/2``,
   ``hysteresis = (e_up - e_down)/2``.
3. **Instants** (:func:`reconstruct`): when ``u`` is stored coarser than the relay acted, each
   switch happened when ``e`` crossed its level inside the bracket; the crossing is found by
   bisection on ``y``'s interpolant and, when the controller's scan is known, moved to the
   first scan at or after it (the relay acts on a scan).  On-change timestamps are exact and
   kept as they are.
4. :func:`relay_u` returns the recording with ``u`` carrying those instants (one extra held
   sample at each), which every later stage -- the areas, the periods, the harmonics, the
   fits -- then uses.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ._numerics.integrate import interp_at as interp_at
from ._numerics.lti import EventInput, event_input
from .records import Recording, RelayTest, Signal
from .sampling import value_step

__all__ = [
    "Brackets",
    "SwitchGeometry",
    "switch_events",
    "instants_consistent",
    "level_candidates",
    "events_at_levels",
    "y_interpolant",
    "error_at",
    "brackets",
    "bracket_level",
    "reconstruct",
    "relay_u",
]


@dataclass(frozen=True)
class Brackets:
    """Time brackets of switches and the error ``e`` at their ends."""

    t_lo: np.ndarray  # [s] the switch happened after this time ...
    t_hi: np.ndarray  # [s] ... and at or before this one (the logged switch)
    e_lo: np.ndarray  # [y] e at t_lo
    e_hi: np.ndarray  # [y] e at t_hi
    #: [y] half the step y's stored values move in (rounding): each e is known to +- this
    half_step: float = 0.0

    def level_range(self, rising: bool) -> tuple[float, float]:
        """The levels all switches of a direction allow [y]: the intersection of their
        brackets, each widened by the rounding of ``y`` (``lo > hi`` when it is empty)."""
        lo_v, hi_v = (self.e_lo, self.e_hi) if rising else (self.e_hi, self.e_lo)
        return (
            float(np.max(lo_v)) - self.half_step,
            float(np.min(hi_v)) + self.half_step,
        )


@dataclass(frozen=True)
class SwitchGeometry:
    """What reconstructing the switch instants of a test needs to do it again with other
    switching levels: the brackets, the interpolation and the scan."""

    up: Brackets
    down: Brackets
    level_up: float  # [y] the levels the instants were reconstructed with
    level_down: float
    cubic: bool
    scan: float | None
    action: int
    y0: float


def y_interpolant(y: Signal, cubic: bool) -> Callable[[np.ndarray], np.ndarray]:
    """``y`` at arbitrary times: linear between samples, or the cubic through the four samples
    around each time (Lagrange, on the samples' own, possibly uneven, times)."""
    t, v = y.t, y.values
    if not cubic or t.size < 4:
        return lambda q: interp_at(q, t, v)

    def f(q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, float)
        j = np.clip(np.searchsorted(t, q, side="right") - 1, 1, t.size - 3)
        idx = [j - 1, j, j + 1, j + 2]
        out = np.zeros(q.shape)
        with np.errstate(divide="ignore", invalid="ignore"):  # (repeated times: below)
            for a in range(4):
                w = np.ones(q.shape)
                for b in range(4):
                    if a != b:
                        w *= (q - t[idx[b]]) / (t[idx[a]] - t[idx[b]])
                out += w * v[idx[a]]
        # inside, and four distinct times (stamps of 1 s resolution repeat): else linear
        cubic_ok = (q >= t[0]) & (q <= t[-1]) & (np.diff(t[np.stack(idx)], axis=0) > 0).all(0)
        return np.where(cubic_ok, out, interp_at(q, t, v))

    return f


def error_at(
    rec: Recording,
    yf: Callable[[np.ndarray], np.ndarray],
    times: np.ndarray,
    y0: float,
    action: int,
) -> np.ndarray:
    """``e = action (sp - y)`` at ``times`` (``sp`` linear between its samples, else ``y0``)."""
    times = np.asarray(times, float)
    if rec.sp is not None and rec.sp.t.size:
        ysp = interp_at(times, rec.sp.t, rec.sp.values)
    else:
        ysp = np.full(times.shape, y0)
    out_: np.ndarray = action * (ysp - yf(times))
    return out_


def brackets(
    rec: Recording,
    times: np.ndarray,
    y0: float,
    action: int,
    *,
    sampled_u: bool,
    cubic: bool,
    regular_y: bool,
    scan: float | None,
    y_step: float | None = -1.0,
) -> Brackets:
    """The bracket of each logged switch at ``times`` (see the module doc).

    ``sampled_u``: ``u`` is stored at regular samples, so a switch lies between the previous
    sample and the logged one; otherwise ``u`` is stored on change and ``times`` are exact: the
    bracket is the scan before the switch (``scan``), or the interval of ``y`` before it.
    ``regular_y`` with an exact switch keeps what the controller saw: the last sample of ``y``
    at or before the switch and the one before it.  ``y_step`` [y]: the rounding step of the
    stored ``y`` (:func:`relayid.sampling.value_step`; None: not rounded; negative: measured
    here over the switches' span).
    """
    u, y = rec.u, rec.y
    times = np.asarray(times, float)
    if times.size == 0:
        z = np.zeros(0)
        return Brackets(z, z, z, z)
    # rounding of the stored y: e at a bracket's ends is known to half its step
    q = y_step
    if q is not None and q < 0:
        q = value_step(y.window(float(times.min()), float(times.max())).values)
    half = 0.5 * q if q is not None else 0.0
    if not sampled_u and regular_y:
        # what the controller saw: the samples of y at or before the switch
        j = np.clip(np.searchsorted(y.t, times, side="right") - 1, 1, y.t.size - 1)
        t_lo, t_hi = y.t[j - 1], y.t[j]
        if rec.sp is not None and rec.sp.t.size:
            ysp = interp_at(times, rec.sp.t, rec.sp.values)
        else:
            ysp = np.full(times.shape, y0)
        e_lo = action * (ysp - y.values[j - 1])
        e_hi = action * (ysp - y.values[j])
        return Brackets(np.asarray(t_lo), np.asarray(t_hi), e_lo, e_hi, half)
    yf = y_interpolant(y, cubic)
    if sampled_u:
        k = np.searchsorted(u.t, times, side="left")
        t_lo = u.t[np.clip(k - 1, 0, u.t.size - 1)]
    elif scan is not None and scan > 0:
        t_lo = times - scan
    else:
        j = np.clip(np.searchsorted(y.t, times, side="left") - 1, 0, y.t.size - 1)
        t_lo = np.minimum(y.t[j], times - 1e-9)
    t_hi = times
    return Brackets(
        t_lo,
        t_hi,
        error_at(rec, yf, t_lo, y0, action),
        error_at(rec, yf, t_hi, y0, action),
        half,
    )


def bracket_level(br: Brackets, rising: bool) -> float:
    """A level ``T`` with ``e_lo <= T < e_hi`` (rising; ``e_hi < T <= e_lo`` falling) for
    every switch, to the rounding of ``y``: the middle of the common bracket, or the median of
    the bracket midpoints when noise leaves no common bracket."""
    lo, hi = br.level_range(rising)
    if lo <= hi:
        return 0.5 * (lo + hi)
    return float(np.median(0.5 * (br.e_lo + br.e_hi)))


def _first_past(
    g: Callable[..., np.ndarray],
    a: np.ndarray,
    b: np.ndarray,
    sections: int = 16,
    arg: np.ndarray | None = None,
) -> np.ndarray:
    """For brackets with ``g(a) <= 0 < g(b)``, the first time past the first crossing of
    ``g`` in each (``g > 0`` there), to the float resolution of the times.

    Multisection, vectorised over the brackets: each step evaluates ``sections - 1`` points
    inside every bracket in one call of ``g`` and keeps the section of the first sign change
    (a 1 s bracket in 8 calls where 50 halvings made 50; the cost is the calls, not the
    points).  With ``arg`` (one value a bracket) ``g`` is called as ``g(q, arg_q)``, each
    point with its bracket's value (brackets of several problems in one multisection)."""
    a, b = a.astype(float).copy(), b.astype(float).copy()
    tol = 4.0 * np.finfo(float).eps * np.maximum(np.abs(a), np.abs(b))
    frac = np.arange(1, sections) / sections
    live = np.flatnonzero(b - a > tol)
    while live.size:
        al, bl = a[live], b[live]
        q = al[:, None] + (bl - al)[:, None] * frac[None, :]
        gq = g(q.ravel()) if arg is None else g(q.ravel(), np.repeat(arg[live], sections - 1))
        past = np.c_[gq.reshape(q.shape) > 0, np.ones(live.size, bool)]
        k = np.argmax(past, axis=1)  # the first section end past the level
        q = np.c_[al, q, bl]
        rows = np.arange(live.size)
        new_a, new_b = q[rows, k], q[rows, k + 1]
        stuck = (new_a == al) & (new_b == bl)  # (float resolution: no point inside)
        a[live], b[live] = new_a, new_b
        live = live[(new_b - new_a > tol[live]) & ~stuck]
    return b


def reconstruct(
    rec: Recording,
    br: Brackets,
    level: float | np.ndarray,
    direction: int,
    y0: float,
    action: int,
    *,
    cubic: bool,
    scan: float | None = None,
) -> np.ndarray:
    """The instants at which ``e`` crossed ``level`` inside each bracket [s].

    ``direction`` +1: ``e`` rose through the level (a rising switch of ``u``), -1: it fell.
    Multisection on ``y``'s interpolant (:func:`_first_past`), to the float resolution of the
    times: the first time past the level's first crossing in the bracket; a bracket whose
    ends do not straddle the level (noise) keeps the end that is on the far side.  With the
    controller's ``scan`` the instant is moved to the first scan at or after the crossing,
    counted back from the logged switch (which is on a scan).  ``level`` may be an array,
    one level a bracket (:func:`reconstruct_levels`).
    """
    yf = y_interpolant(rec.y, cubic)
    lo = br.t_lo.astype(float).copy()
    hi = br.t_hi.astype(float).copy()
    s_lo = direction * (error_at(rec, yf, lo, y0, action) - level)
    s_hi = direction * (error_at(rec, yf, hi, y0, action) - level)
    out = hi.copy()
    early = s_lo > 0  # already past the level at the start of the bracket
    out[early] = lo[early]
    todo = (s_lo <= 0) & (s_hi > 0)
    out[todo] = _first_past(
        lambda q, lev: direction * (error_at(rec, yf, q, y0, action) - lev),
        lo[todo],
        hi[todo],
        arg=np.broadcast_to(np.asarray(level, float), lo.shape)[todo],
    )
    if scan is not None and scan > 0:
        back = np.floor((br.t_hi - out) / scan + 1e-9)
        out = np.maximum(br.t_hi - back * scan, br.t_lo + 1e-12 * scan)
    out_: np.ndarray = out
    return out_


def reconstruct_levels(
    rec: Recording,
    br: Brackets,
    levels: np.ndarray,
    direction: int,
    y0: float,
    action: int,
    *,
    cubic: bool,
    scan: float | None = None,
) -> np.ndarray:
    """:func:`reconstruct` at each of ``levels`` [y] (a row a level, ``(levels, brackets)``
    [s]), in one multisection over every bracket at every level: the same instants as one
    call a level (each bracket's search is its own), in a third of the calls of ``y``'s
    interpolant for three levels."""
    levels = np.asarray(levels, float)
    k, n = levels.size, br.t_lo.size
    tiled = Brackets(
        np.tile(br.t_lo, k), np.tile(br.t_hi, k), np.tile(br.e_lo, k), np.tile(br.e_hi, k)
    )
    out = reconstruct(
        rec, tiled, np.repeat(levels, n), direction, y0, action, cubic=cubic, scan=scan
    )
    return out.reshape(k, n)


def relay_u(rec: Recording, test: RelayTest) -> Recording:
    """``rec`` with ``u`` carrying the test's reconstructed switch instants (an extra sample
    holding the new level at each), or ``rec`` itself when the instants are the logged ones."""
    if test.switch_source != "reconstructed":
        return rec
    u = rec.u
    new_t = np.r_[test.switches_up, test.switches_down]
    logged = np.r_[test.logged_up, test.logged_down]
    if test.logged_start is not None and test.start < test.logged_start:
        new_t, logged = np.r_[new_t, test.start], np.r_[logged, test.logged_start]
    k = np.searchsorted(u.t, logged, side="left")
    k = np.clip(k, 0, u.t.size - 1)
    vals = u.values[k]
    keep = new_t < u.t[k]
    t_all = np.r_[u.t, new_t[keep]]
    v_all = np.r_[u.values, vals[keep]]
    order = np.argsort(t_all, kind="stable")
    nu = Signal(t_all[order], v_all[order], u.name, u.unit, u.kind)
    return replace(rec, signals={**rec.signals, "u": nu})


def switch_events(rec: Recording, test: RelayTest, start: float, end: float):  # type: ignore[no-untyped-def]
    """``u - u0`` of ``rec`` (already carrying the test's instants, :func:`relay_u`) over
    ``[start, end]`` as a :class:`relayid.fit.EventInput` whose reconstructed relay switches
    (rising, then falling, in the test's order) may move inside their log intervals; None when
    the instants are the logged ones."""
    geo = test.switch_geometry
    if test.switch_source != "reconstructed" or geo is None:
        return None
    ev = event_input(rec.u.t, rec.u.values, test.u0, start, end)
    times = np.r_[test.switches_up, test.switches_down]
    lo, hi = np.r_[geo.up.t_lo, geo.down.t_lo], np.r_[geo.up.t_hi, geo.down.t_hi]
    if test.logged_start is not None and start < test.start:
        # the step into the test: somewhere in the log interval before its logged sample
        k = int(np.searchsorted(rec.u.t, test.logged_start, side="left"))
        prev = float(rec.u.t[k - 1]) if k > 0 else float(test.logged_start)
        times = np.r_[times, test.start]
        lo, hi = np.r_[lo, min(prev, test.start)], np.r_[hi, test.logged_start]
    j = np.asarray(np.searchsorted(ev.t, times), np.int64)
    jc = np.clip(j, 0, max(ev.t.size - 1, 0))
    if ev.t.size == 0 or not np.all((j < ev.t.size) & (ev.t[jc] == times)):
        return ev  # a switch outside the fit window: leave the instants as they are
    return EventInput(ev.t, ev.dv, j, lo, hi)


def level_candidates(test: RelayTest, n: int = 3) -> list[tuple[float, float]]:
    """Switching levels to start from, spanning what the brackets allow.

    The levels pin the duty cycle, and with it the small net input area of a biased relay:
    on a coarse log the bracket intersections leave them uncertain by a good part of the
    bias, and an output-error fit started at their middles can stay in the wrong duty cycle
    (a model of the wrong gain that replays the oscillation as well).  The candidates are the
    ``n x n`` grid over the two intersections (or over the median +- the spread of the
    bracket middles when noise leaves one empty).
    """
    geo = test.switch_geometry
    if geo is None:
        return []

    def span(br: Brackets, rising: bool, mid: float) -> np.ndarray:
        lo, hi = br.level_range(rising)
        if not lo <= hi:
            half = float(np.std(0.5 * (br.e_lo + br.e_hi)))
            lo, hi = mid - half, mid + half
        return np.linspace(lo, hi, n + 2)[1:-1] if n > 1 else np.array([mid])

    ups = span(geo.up, True, geo.level_up)
    dns = span(geo.down, False, geo.level_down)
    return [(float(a), float(b)) for a in ups for b in dns]


def events_at_levels(rec: Recording, test: RelayTest, ev, level_up: float, level_down: float):  # type: ignore[no-untyped-def]
    """``ev`` (:func:`switch_events`) with its movable switches reconstructed again for the
    switching levels ``level_up``, ``level_down`` [y]."""
    geo = test.switch_geometry
    if geo is None or ev is None or ev.movable is None:
        return ev
    up = reconstruct(rec, geo.up, level_up, 1, geo.y0, geo.action, cubic=geo.cubic, scan=geo.scan)
    dn = reconstruct(
        rec, geo.down, level_down, -1, geo.y0, geo.action, cubic=geo.cubic, scan=geo.scan
    )
    return _with_switches(ev, up, dn)


def events_at_level_pairs(rec: Recording, test: RelayTest, ev, pairs):  # type: ignore[no-untyped-def]
    """:func:`events_at_levels` at each ``(level_up, level_down)`` of ``pairs``, as a dict by
    pair: each distinct level of a direction reconstructed once, all of a direction in one
    multisection (:func:`reconstruct_levels`; the 3 x 3 grid of :func:`level_candidates` in
    two searches where one a pair made 18)."""
    geo = test.switch_geometry
    if geo is None or ev is None or ev.movable is None:
        return {p: ev for p in pairs}
    ups = sorted({float(p[0]) for p in pairs})
    dns = sorted({float(p[1]) for p in pairs})
    kw = {"cubic": geo.cubic, "scan": geo.scan}
    t_up = reconstruct_levels(rec, geo.up, np.array(ups), 1, geo.y0, geo.action, **kw)
    t_dn = reconstruct_levels(rec, geo.down, np.array(dns), -1, geo.y0, geo.action, **kw)
    return {
        p: _with_switches(ev, t_up[ups.index(float(p[0]))], t_dn[dns.index(float(p[1]))])
        for p in pairs
    }


def _with_switches(ev, up: np.ndarray, dn: np.ndarray):  # type: ignore[no-untyped-def]
    """``ev`` with its movable switches at ``up``, ``dn`` (``ev`` itself where they would pass
    another change of ``u``)."""
    t = ev.t.copy()
    t[ev.movable[: up.size + dn.size]] = np.r_[up, dn]  # (the step into the test stays)
    order = np.argsort(t, kind="stable")
    if np.any(order != np.arange(t.size)):
        return ev  # the moved switches would pass another change of u: keep the instants
    return EventInput(t, ev.dv, ev.movable, ev.lo, ev.hi)


def instants_consistent(
    rec: Recording, test: RelayTest, up: np.ndarray, down: np.ndarray
) -> dict[str, object]:
    """Whether switch instants fitted with a model still describe a relay.

    A relay switches where ``e`` passes one fixed level a direction; the brackets of the log
    say where that level can lie (their intersection).  Instants that a model placed to absorb
    its own misfit (a fourth-order lag fitted by a SOPDT) imply levels -- ``e`` at the fitted
    instants, median over each direction -- outside that range.  Accepted when both medians lie
    within the intersections widened by their own width on each side, and by what the noise
    of ``y`` moves them: the relay switched on a noisy ``e`` (up to about two noise standard
    deviations early: the first scan whose noise carried ``e`` past the level), and the
    median of ``n`` noisy implied levels errs by ``1.25 s / sqrt(n)`` itself (``s`` their
    spread; three of those).  Without that widening a right model's instants were rejected on
    noisy coarse logs (FOPDT every 10th scan at N/S 2 %: median 0.07 noise deviations outside
    a bracket 0.13 deviations wide) and the area-ratio ``Kp`` fell back on crossings of the
    noisy samples, 17 % low.
    """
    geo = test.switch_geometry
    if geo is None:
        return {"consistent": True}
    yf = y_interpolant(rec.y_logged, geo.cubic)
    out: dict[str, object] = {"consistent": True}
    for name, times, br, up_dir in (("up", up, geo.up, True), ("down", down, geo.down, False)):
        if times.size == 0:
            continue
        levels = error_at(rec, yf, times, geo.y0, geo.action)
        implied = float(np.median(levels))
        lo, hi = br.level_range(up_dir)
        if lo > hi:
            lo, hi = hi, lo
        w = max(hi - lo, 1e-12)
        # the relay switched at the first scan past the level: e there is beyond the level by
        # up to its change over a scan, at most a log interval (a bracket's width)
        past = float(np.median(np.abs(br.e_hi - br.e_lo)))
        # ... or before it, when the noise of that scan carried e past it; and the median of
        # the noisy implied levels has its own error
        early = 2.0 * float(test.noise_std) if math.isfinite(test.noise_std) else 0.0
        spread = 1.4826 * float(np.median(np.abs(levels - implied))) if levels.size > 1 else 0.0
        w += 3.0 * 1.2533 * spread / math.sqrt(max(levels.size, 1))
        ok = lo - w - (early if up_dir else past) <= implied <= hi + w + (past if up_dir else early)
        out[f"level_{name}"] = implied
        out[f"level_{name}_range"] = [lo, hi]
        if not ok:
            out["consistent"] = False
            out["reason"] = (
                f"the fitted instants put the {name} switching level at {implied:.4g}, outside "
                f"the {lo:.4g}-{hi:.4g} the log's switch brackets allow: the model's misfit "
                "moved them, so the reconstructed crossings are kept"
            )
    return out
