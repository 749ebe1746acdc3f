"""The settling test of a phase's whole periods (step 5 of :mod:`relayid.segment`): leading
periods are start-up until two in a row are within 3 robust sd of the last half, later ones
beyond 5 robust sd are disturbed, the tolerances at least what the log resolves
(:func:`_scan_resolution`); a short test keeps what it has, provisionally."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import switching as _sw
from ..errors import NoRelayTestError
from ..records import Period, RejectedPeriod, Warning_
from .options import SegmentOptions
from .periods import _Cand, _Measures, _period
from .switches import _Mode, _robust_sd, _Switches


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
