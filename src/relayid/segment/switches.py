"""The relay switches of a phase and the error at them (step 4 of :mod:`relayid.segment`): how
the log gives the switch instants (:class:`_Mode`: logged, or reconstructed from ``y`` when
``u`` is logged coarser than the relay acted), the loop's action, the switching levels of ``e``
(``delta_i``, hysteresis), and the check that ``u`` switches when ``y`` crosses a fixed level."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .. import sampling as _sampling
from .. import switching as _sw
from ..errors import NoRelayTestError
from ..records import Recording, Signal
from .levels import _Phase
from .options import SegmentOptions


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


def _robust_sd(x: Sequence[float] | np.ndarray) -> float:
    x = np.asarray(x, float)
    if x.size < 3:
        return 0.0
    return float(1.4826 * np.median(np.abs(x - np.median(x))))
