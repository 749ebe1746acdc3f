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

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from .records import Recording, RelayTest, Signal

__all__ = [
    "Brackets",
    "SwitchGeometry",
    "switch_events",
    "refine_instants",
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
        return lambda q: np.interp(q, t, v)

    def f(q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, float)
        j = np.clip(np.searchsorted(t, q, side="right") - 1, 1, t.size - 3)
        idx = [j - 1, j, j + 1, j + 2]
        out = np.zeros(q.shape)
        for a in range(4):
            w = np.ones(q.shape)
            for b in range(4):
                if a != b:
                    w *= (q - t[idx[b]]) / (t[idx[a]] - t[idx[b]])
            out += w * v[idx[a]]
        inside = (q >= t[0]) & (q <= t[-1])
        return np.where(inside, out, np.interp(q, t, v))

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
        ysp = np.interp(times, rec.sp.t, rec.sp.values)
    else:
        ysp = np.full(times.shape, y0)
    return action * (ysp - yf(times))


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
) -> Brackets:
    """The bracket of each logged switch at ``times`` (see the module doc).

    ``sampled_u``: ``u`` is stored at regular samples, so a switch lies between the previous
    sample and the logged one; otherwise ``u`` is stored on change and ``times`` are exact: the
    bracket is the scan before the switch (``scan``), or the interval of ``y`` before it.
    ``regular_y`` with an exact switch keeps what the controller saw: the last sample of ``y``
    at or before the switch and the one before it.
    """
    u, y = rec.u, rec.y
    times = np.asarray(times, float)
    if times.size == 0:
        z = np.zeros(0)
        return Brackets(z, z, z, z)
    if not sampled_u and regular_y:
        # what the controller saw: the samples of y at or before the switch
        j = np.clip(np.searchsorted(y.t, times, side="right") - 1, 1, y.t.size - 1)
        t_lo, t_hi = y.t[j - 1], y.t[j]
        if rec.sp is not None and rec.sp.t.size:
            ysp = np.interp(times, rec.sp.t, rec.sp.values)
        else:
            ysp = np.full(times.shape, y0)
        e_lo = action * (ysp - y.values[j - 1])
        e_hi = action * (ysp - y.values[j])
        return Brackets(np.asarray(t_lo), np.asarray(t_hi), e_lo, e_hi)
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
        t_lo, t_hi, error_at(rec, yf, t_lo, y0, action), error_at(rec, yf, t_hi, y0, action)
    )


def bracket_level(lo_vals: np.ndarray, hi_vals: np.ndarray) -> float:
    """A level ``T`` with ``lo_vals <= T < hi_vals`` for every switch: the middle of the common
    bracket, or the median of the bracket midpoints when noise leaves no common bracket."""
    lo, hi = float(np.max(lo_vals)), float(np.min(hi_vals))
    if lo <= hi:
        return 0.5 * (lo + hi)
    return float(np.median(0.5 * (lo_vals + hi_vals)))


def reconstruct(
    rec: Recording,
    br: Brackets,
    level: float,
    direction: int,
    y0: float,
    action: int,
    *,
    cubic: bool,
    scan: float | None = None,
) -> np.ndarray:
    """The instants at which ``e`` crossed ``level`` inside each bracket [s].

    ``direction`` +1: ``e`` rose through the level (a rising switch of ``u``), -1: it fell.
    Bisection on ``y``'s interpolant (50 halvings: to rounding); a bracket whose ends do not
    straddle the level (noise) keeps the end that is on the far side.  With the controller's
    ``scan`` the instant is moved to the first scan at or after the crossing, counted back
    from the logged switch (which is on a scan).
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
    a, b = lo[todo], hi[todo]
    for _ in range(50):
        m = 0.5 * (a + b)
        sm = direction * (error_at(rec, yf, m, y0, action) - level)
        past = sm > 0
        b = np.where(past, m, b)
        a = np.where(past, a, m)
    out[todo] = b
    if scan is not None and scan > 0:
        back = np.floor((br.t_hi - out) / scan + 1e-9)
        out = np.maximum(br.t_hi - back * scan, br.t_lo + 1e-12 * scan)
    return out


def relay_u(rec: Recording, test: RelayTest) -> Recording:
    """``rec`` with ``u`` carrying the test's reconstructed switch instants (an extra sample
    holding the new level at each), or ``rec`` itself when the instants are the logged ones."""
    if test.switch_source != "reconstructed":
        return rec
    u = rec.u
    new_t = np.r_[test.switches_up, test.switches_down]
    logged = np.r_[test.logged_up, test.logged_down]
    k = np.searchsorted(u.t, logged, side="left")
    k = np.clip(k, 0, u.t.size - 1)
    vals = u.values[k]
    keep = new_t < u.t[k]
    t_all = np.r_[u.t, new_t[keep]]
    v_all = np.r_[u.values, vals[keep]]
    order = np.argsort(t_all, kind="stable")
    nu = Signal(t_all[order], v_all[order], u.name, u.unit, u.kind)
    return replace(rec, signals={**rec.signals, "u": nu})


def slopes(rec: Recording, geo: SwitchGeometry, times: np.ndarray) -> np.ndarray:
    """``de/dt`` at ``times`` [y/s] (central difference of the interpolant over 1e-4 of the
    brackets' median width)."""
    yf = y_interpolant(rec.y, geo.cubic)
    widths = np.r_[geo.up.t_hi - geo.up.t_lo, geo.down.t_hi - geo.down.t_lo]
    h = 1e-4 * float(np.median(widths)) if widths.size else 1e-6
    e1 = error_at(rec, yf, times + h, geo.y0, geo.action)
    e0 = error_at(rec, yf, times - h, geo.y0, geo.action)
    return (e1 - e0) / (2 * h)


def switch_events(rec: Recording, test: RelayTest, start: float, end: float):  # type: ignore[no-untyped-def]
    """``u - u0`` of ``rec`` (already carrying the test's instants, :func:`relay_u`) over
    ``[start, end]`` as a :class:`relayid.fit.EventInput` whose reconstructed relay switches
    move with the switching levels (None when the instants are the logged ones)."""
    from .fit import EventInput, event_input

    geo = test.switch_geometry
    if test.switch_source != "reconstructed" or geo is None:
        return None
    ev = event_input(rec.u.t, rec.u.values, test.u0, start, end)
    rows = []
    for times, br, kind in ((test.switches_up, geo.up, 1), (test.switches_down, geo.down, -1)):
        j = np.searchsorted(ev.t, times)
        ok = (j < ev.t.size) & (ev.t[np.clip(j, 0, ev.t.size - 1)] == times)
        rows.append((j[ok], br.t_lo[ok], br.t_hi[ok], np.full(int(ok.sum()), kind), times[ok]))
    idx = np.concatenate([r[0] for r in rows]).astype(np.int64)
    if idx.size == 0:
        return ev
    t_m = np.concatenate([r[4] for r in rows])
    rate = slopes(rec, geo, t_m)
    kind = np.concatenate([r[3] for r in rows])
    # the level is crossed upwards (rising switch) or downwards: the instant moves by d / rate
    good = np.abs(rate) > 0
    return EventInput(
        ev.t,
        ev.dv,
        idx[good],
        rate[good],
        kind[good],
        np.concatenate([r[1] for r in rows])[good],
        np.concatenate([r[2] for r in rows])[good],
    )


def refine_instants(
    rec: Recording,
    test: RelayTest,
    structure: str,
    params: dict[str, float],
    start: float,
    noise_std: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, dict[str, object]]:
    """Switch instants located by ``y``'s response to each switch, given a model.

    The crossing of the switching level places each reconstructed switch to within the
    interpolation of ``y`` and the (unknown) scan; but the plant saw the switch where it was,
    and ``y`` after it carries that: ``y(t) = sum_j dv_j S(t - s_j - D)``.  For each switch
    ``j`` the samples from its earliest possible onset (``t_lo + D``) to that of the next switch
    hold the partial residual ``r_j = y - y_model + dv_j S(t - s_j - D)``, the model's response
    with switch ``j``'s own contribution added back; ``s_j`` and a constant offset (which takes
    up the slow tails of the other switches' errors) are fitted to it by Gauss-Newton, all
    switches at once, within the switch's log interval.  Each instant is then the
    inverse-variance mean of that estimate and the crossing (taken as uncertain to a tenth of
    the log interval): a noisy ``y`` leaves the crossing, a clean one moves to the response.

    ``rec`` carries the test's current instants (:func:`relay_u`).  Returns the rising and
    the falling instants (in the test's order) and a summary for the report.
    """
    from .fit import STRUCTURES, event_input, event_response, step_and_impulse

    geo = test.switch_geometry
    if test.switch_source != "reconstructed" or geo is None:
        return test.switches_up, test.switches_down, {}
    x = np.array([float(params[k]) for k in STRUCTURES[structure]])
    D = max(float(x[-1]), 0.0)
    ev = event_input(rec.u.t, rec.u.values, test.u0, start, test.end)
    yw = rec.y.window(start, test.end)
    ty, yv = yw.t, yw.values - test.y0
    resid = yv - event_response(structure, x, ev.t, ev.dv, ty)
    s0 = np.r_[test.switches_up, test.switches_down]
    lo = np.r_[geo.up.t_lo, geo.down.t_lo]
    hi = np.r_[geo.up.t_hi, geo.down.t_hi]
    n_up = test.switches_up.size
    order = np.argsort(s0)
    s0, lo, hi = s0[order], lo[order], hi[order]
    j_ev = np.clip(np.searchsorted(ev.t, s0), 0, max(ev.t.size - 1, 0))
    found = (ev.t.size > 0) & (ev.t[j_ev] == s0)
    dv = np.where(found, ev.dv[j_ev] if ev.t.size else 0.0, 0.0)
    # each switch's window of samples: [lo_j + D, lo_{j+1} + D)
    a = np.searchsorted(ty, lo + D, side="left")
    b = np.r_[a[1:], np.searchsorted(ty, test.end, side="right")]
    b = np.maximum(b, a)
    cnt = b - a
    seg = np.repeat(np.arange(s0.size), cnt)
    idx = (
        np.concatenate([np.arange(p, q) for p, q in zip(a, b, strict=True)])
        if cnt.sum()
        else (np.zeros(0, np.int64))
    )
    tt = ty[idx]
    S_old, _ = step_and_impulse(structure, x, tt - s0[seg] - D)
    r = resid[idx] + dv[seg] * S_old
    s = s0.copy()
    c = np.zeros(s0.size)
    nb = s0.size
    ok = (cnt >= 3) & found
    var_r = np.full(nb, np.inf)
    for _ in range(8):
        S, g = step_and_impulse(structure, x, tt - s[seg] - D)
        e = r - c[seg] - dv[seg] * S
        j2 = -dv[seg] * g  # d(prediction)/d s_j
        n1 = np.bincount(seg, minlength=nb).astype(float)
        s2 = np.bincount(seg, j2, minlength=nb)
        s22 = np.bincount(seg, j2 * j2, minlength=nb)
        b1 = np.bincount(seg, e, minlength=nb)
        b2 = np.bincount(seg, j2 * e, minlength=nb)
        det = n1 * s22 - s2 * s2
        good = ok & (det > 1e-300) & (s22 > 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            dc = np.where(good, (s22 * b1 - s2 * b2) / det, 0.0)
            ds = np.where(good, (n1 * b2 - s2 * b1) / det, 0.0)
        c = c + dc
        s = np.clip(s + ds, lo, hi)
        sse = np.bincount(seg, e * e, minlength=nb)
        with np.errstate(divide="ignore", invalid="ignore"):
            sig2 = np.maximum(sse / np.maximum(n1 - 2, 1), noise_std**2)
            var_r = np.where(good, sig2 * n1 / det, np.inf)
        if float(np.max(np.abs(ds), initial=0.0)) <= 1e-9 * float(np.median(hi - lo)):
            break
    var_p = (0.1 * (hi - lo)) ** 2
    w = np.where(np.isfinite(var_r), var_p / (var_p + var_r), 0.0)
    new = s0 + w * (s - s0)
    out = np.empty_like(new)
    out[order] = new
    wts = np.empty_like(w)
    wts[order] = w
    info: dict[str, object] = {
        "instants_refined_by": f"y's response to each switch ({structure} model)",
        "response_weight": {"median": float(np.median(wts)), "min": float(np.min(wts))},
        "moved_s": {
            "median": float(np.median(np.abs(out - np.r_[test.switches_up, test.switches_down]))),
            "max": float(np.max(np.abs(out - np.r_[test.switches_up, test.switches_down]))),
        },
    }
    return out[:n_up], out[n_up:], info
