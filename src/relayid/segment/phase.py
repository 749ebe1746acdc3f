"""The relay test of one phase (:func:`_analyse_phase`): its switches, periods and settling put
together into a :class:`~relayid.records.RelayTest`, the chatter warning, the relay's kind, and
the same test with new switch instants (:func:`with_instants`)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .. import switching as _sw
from ..errors import InsufficientPeriodsError
from ..records import Period, Recording, RejectedPeriod, RelayTest, Warning_, relay_kind_of
from .baseline import _ambient_over, _Baseline
from .levels import _Phase
from .options import SegmentOptions
from .periods import _candidate_periods, _gap_free_periods, _period_measures
from .settling import _provisional_periods, _scan_resolution, _settled_periods, _settling
from .switches import _Mode, _phase_switches, _Switches


def relay_kind(delta_i: float, delta_o: float, a: float, h: float) -> str:
    """Classify the relay: a bias counts when it exceeds 3 % of ``a`` (input) or ``h`` (output)."""
    return relay_kind_of(abs(delta_i) > 0.03 * a, abs(delta_o) > 0.03 * h)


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
