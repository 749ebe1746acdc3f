"""The fits' set-up: where the output-error fits start (the steady baseline, or the relay's
limit cycle prepended to a log that starts inside it), the area-ratio ``Kp`` as the frequency
fits' DC point, the starts at the switching levels of a coarse log, the misfit rule, and the
covariance with what reconstructed switch instants leave open."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from .. import fit as _fit
from ..errors import FitError
from ..records import ModelFit, Recording, RelayTest
from .options import IdentifyOptions


def fit_start(rec: Recording, test: RelayTest) -> tuple[float, bool]:
    """Where the output-error fits start [s], and whether that is a steady baseline (the plant
    at rest at ``(u0, y0)``): the start of the pre-test baseline, else the start of the data."""
    steady = test.baseline_span is not None and "pre-test" in test.baseline_source
    start = test.baseline_span[0] if steady and test.baseline_span else float(rec.u.t[0])
    return start, steady


def _no_rest_before(test: RelayTest, steady: bool) -> bool:
    """Whether the data hold no rest of the plant before the test, so that the fits start in
    the limit cycle (:func:`periodic_lead`): no baseline at all, or a rest point read from
    elsewhere than the data before the test -- the steady state after it, an ambient signal
    -- with none before it.  A user's or a setpoint's ``y0`` keeps the fits starting at rest
    at the data's start (a log that starts with the test)."""
    if steady:
        return False
    src = test.baseline_source
    return not test.has_baseline or src.startswith(("post-test", "ambient"))


#: at most this many samples of ``u`` are prepended by :func:`periodic_lead`
LEAD_SAMPLES = 200_000


def _settling_time(freq: Mapping[str, ModelFit]) -> float:
    """Five time constants plus the dead time of the slowest frequency fit [s] (NaN: none):
    how long a model started at rest takes to forget it."""
    out = math.nan
    for m in freq.values():
        p = m.params
        lags = sum(float(p[k]) for k in ("tau", "tau1", "tau2") if k in p)
        if m.structure in _fit.INTEGRATING:
            continue
        v = 5.0 * lags + float(p.get("D", 0.0))
        out = v if not math.isfinite(out) else max(out, v)
    return out


def periodic_lead(rec: Recording, test: RelayTest, settle_s: float) -> tuple[Recording, float]:
    """``rec`` with ``u`` extended back before the data by the relay's own limit cycle -- the
    first settled period repeated, at ``u``'s sample interval -- for ``settle_s`` seconds (at
    least 10 periods), and the new start [s].

    A log that starts inside the oscillation (no baseline) gives no rest point to start a
    simulation from; a model driven by the periodic ``u`` for long enough is in its limit
    cycle when the data begin, and an offset of ``y`` (fitted) stands for the unknown
    ``y0``.  On the test of ``tests/test_field.py`` (FOPDT 30 e^-40s/(600s+1) logged at 1 s
    from inside its oscillation) the model at the true parameters then misses ``y`` by
    1.1e-3 of its amplitude (rms), against 1.6e-2 with copies of the first period's length."""
    u = rec.u
    p = test.periods[0]
    # the mean period, not the first one's length: on a log at the scan each period is a
    # whole number of scans, and a lead of copies of one would drift from the limit cycle
    L = float(np.mean([q.end - q.start for q in test.periods]))
    dt = float(np.median(np.diff(u.t))) if u.t.size > 1 else 0.0
    if not (L > 0 and dt > 0):
        return rec, float(u.t[0])
    lead = max(10.0 * L, settle_s if math.isfinite(settle_s) else 0.0)
    n = int(min(math.ceil(lead / dt), LEAD_SAMPLES))
    t0 = float(u.t[0])
    tl = t0 - dt * np.arange(n, 0, -1)
    phase = p.start + np.mod(tl - p.start, L)
    k = np.clip(np.searchsorted(u.t, phase, side="right") - 1, 0, u.t.size - 1)
    sig = replace(u, t=np.r_[tl, u.t], values=np.r_[u.values[k], u.values])
    return replace(rec, signals={**rec.signals, "u": sig}), float(tl[0]) if n else t0


def _kp_with_stderr(rec: Recording, test: RelayTest, pv: Any = None) -> tuple[float, float]:
    """Area-ratio ``Kp`` (Eq. 20) and its period-to-period standard error; NaN without a net
    input area (an ideal relay).  ``pv``: the test's :class:`relayid.estimate.PeriodValues`
    when the caller has them (computed here otherwise)."""
    from ..estimate import period_values

    if not test.has_baseline:
        return math.nan, math.nan
    pv = pv if pv is not None else period_values(rec, test)
    ok = np.isfinite(pv.int_u) & np.isfinite(pv.int_y)
    iu, iy = pv.int_u[ok], pv.int_y[ok]
    if iu.size == 0:
        return math.nan, math.nan
    su = float(np.sum(iu))
    # no net area: the mean of u - u0 below 0.5 % of h
    if abs(su) <= 5e-3 * test.h * float(np.sum(pv.length[ok])):
        return math.nan, math.nan
    kp = float(np.sum(iy)) / su
    n = iu.size
    if n < 2:
        return kp, math.nan
    se = math.sqrt(float(np.sum((iy - kp * iu) ** 2)) / (n * (n - 1))) / abs(su / n)
    return kp, se


def _level_starts(
    rec: Recording,
    test: RelayTest,
    structure: str,
    data: _fit.OutputErrorData,
    starts: list[tuple[Mapping[str, float], _fit.OutputErrorData]],
    resolution: float,
    steady: bool,
    cache: dict[Any, Any] | None = None,
) -> tuple[list[tuple[Mapping[str, float], _fit.OutputErrorData]], float]:
    """The starts of the joint fit of model and switch instants on a coarse log: for each of
    the switching levels the brackets allow (:func:`relayid.switching.level_candidates`) the
    output-error fit from the first of ``starts`` with the instants held; the ``LEVEL_STARTS``
    that leave the smallest residual come first, then ``starts`` -- the duty cycle is found by
    search, not left to a local descent; and the least rms of those fits.  ``cache`` keeps
    the events at each pair of levels for the next structure (they do not depend on the
    model).  (Searching the next structure
    only at the first one's best levels saved a third of these fits but moved the median Kp
    error of an SOPDT logged every 10th scan from 2.0 % to 3.1 % in
    ``benchmarks/coverage_stored.py``: every structure searches every level.)"""
    from ..switching import events_at_level_pairs, level_candidates

    params0 = starts[0][0]
    found: list[tuple[float, Mapping[str, float], _fit.OutputErrorData]] = []
    cache = {} if cache is None else cache
    pairs = [(float(lu), float(ld)) for lu, ld in level_candidates(test)]
    missing = [key for key in pairs if key not in cache]
    if missing:  # (the switch instants at these levels: one multisection a direction)
        cache.update(events_at_level_pairs(rec, test, data.events, missing))
    for key in pairs:
        d_k = replace(data, events=cache[key])
        try:
            m = _fit.fit_output_error(
                structure, d_k, params0, resolution=resolution, fit_offset=not steady, max_nfev=40
            )
        except FitError:
            continue
        found.append((float((m.fit_quality or {}).get("rms", math.inf)), m.params, d_k))
    found.sort(key=lambda f: f[0])
    # the joint fit is tried from the best few, and from the given starts after them
    best = found[0][0] if found else math.inf
    return [(p, d) for _r, p, d in found[:LEVEL_STARTS]] + starts, best


#: joint fits of model and instants tried from this many of the best switching levels
LEVEL_STARTS = 3


#: a structure whose output-error fits at the best switching levels (the instants held)
#: leave an rms this many times that of another structure's, which the joint fit of model and
#: instants brought down to the noise, cannot win the information criterion: it is fitted
#: with the instants held, from its frequency fits, and the second analysis of the log fits
#: it afresh (no warm start; :meth:`_Steps._fit_in_turn`).  On ``bench_per_test.py``'s SOPDT
#: test the FOPDT's held fits left 0.23 against the SOPDT's 0.012 (which its joint fit took
#: to the noise, 0.0020); the
#: FOPDT's five joint fits took 0.59 s of the test's 1.16 s to reach 0.030, still 15 times
#: the SOPDT's.  (Against the joint fit's rms instead of the held one: a test with 20 samples
#: a period left the right FOPDT's held fits 44 times its joint fit's.)
MISFIT_RMS = 10.0


#: a structure and the one it holds as a special case (the SOPDT is the FOPDT at a second
#: lag of zero)
NESTS = {"sopdt": "fopdt"}

#: a structure whose held fits at the best switching levels leave at least this fraction of
#: the rms of those of the structure it nests (:data:`NESTS`), which the joint fit of model and
#: instants brought down to the noise, gets no joint fit of its own: its extra lag bought
#: nothing (its second lag at its bound, the SOPDT the FOPDT), and the joint fit could at best
#: take it to the same noise with one parameter more, which the information criterion does
#: not choose (:meth:`_Steps._fit_in_turn`).  On ``bench_per_test.py``'s two FOPDT tests the
#: SOPDT's held fits left the FOPDT's rms to 1e-6 (0.0039984, 0.084167), and its joint fit (27
#: and 60 evaluations) went to ``tau2`` 1.5e-5 and 9e-8 s; on its SOPDT test the SOPDT's held
#: fits left 0.05 of the FOPDT's.
NESTED_RMS = 0.999


def _fit_order(plan: list[tuple[float, str, Any, Any]]) -> list[tuple[float, str, Any, Any]]:
    """``plan`` (``(level_rms, structure, ...)``) in the order of the structures' fits: by
    the least rms of their held fits at the switching levels, a structure that fits no
    better than the one it nests (:data:`NESTED_RMS`) after that one."""
    lr = {p[1]: p[0] for p in plan}

    def key(p: tuple[float, str, Any, Any]) -> tuple[float, int]:
        inner = NESTS.get(p[1])
        if inner in lr and math.isfinite(p[0]) and p[0] >= NESTED_RMS * lr[inner]:
            return lr[inner], 1
        return p[0], 0

    return sorted(plan, key=key)


def _nested_down(structure: str, level_rms: float, down: Mapping[str, float]) -> bool:
    """Whether ``structure`` fits no better in its held fits (``level_rms``) than the
    structure it nests did, which the joint fit brought down to the noise (``down``: their
    held rms by structure): no joint fit for it (:data:`NESTED_RMS`)."""
    inner = NESTS.get(structure)
    return (
        inner is not None
        and inner in down
        and math.isfinite(level_rms)
        and level_rms >= NESTED_RMS * down[inner]
    )


def _rms(f: ModelFit) -> float:
    """The rms residual of a fit [y] (inf: none)."""
    return float((f.fit_quality or {}).get("rms", math.inf))


def _fits_down_to(fits: list[ModelFit], floor: float) -> bool:
    """Some fit leaves residuals no larger than ``floor`` [y] (rms)."""
    return any(_rms(f) <= floor for f in fits)


def _instant_uncertainty(m: ModelFit, test: RelayTest, opts: IdentifyOptions) -> ModelFit:
    """The covariance of an output-error model ``m`` with what reconstructed switch instants
    leave open.

    * Held at the instants a joint fit placed (the second analysis of a coarse log), the
      model takes that joint fit's covariance (``opts.joint_covariance``); a structure
      given the joint covariance of the one it nests (its ``"<structure>:from"`` entry:
      :func:`relayid.identify.stage._hand_over`) has a note that names that one.
    * At an unknown controller scan the relay acted up to one scan after ``e`` crossed its
      level, and the scan may be as long as the log interval of ``u``: every instant then
      shares an unknown lag, which only the dead time absorbs (``D`` and a common shift of the
      instants are one and the same to ``y``).  ``D``'s variance gets that of a lag uniform over
      the log interval, ``dt_u^2 / 12``; ``--scan-time`` removes it.  The other parameters'
      intervals stay conditional on the relay having acted at the fitted instants, and the
      note says so: on the noise-free 1 s log of issue 31 without a scan, ``Kp`` and ``tau``
      erred by +0.009 % against intervals of +-0.005 % (the relay's sampling of ``e`` at the
      unknown scan, which no covariance of a noise-free fit holds).
    """
    geo = test.switch_geometry
    if test.switch_source != "reconstructed" or geo is None or m.covariance is None:
        return m
    cov = np.array(m.covariance, float)
    note = None
    joint = (opts.joint_covariance or {}).get(m.structure)
    if m.instants is None and joint is not None and np.shape(joint) == cov.shape:
        cov = np.array(joint, float)
        note = "the joint fit of the model and the switch instants"
        inner = (opts.joint_covariance or {}).get(f"{m.structure}:from")
        if inner is not None:
            note = (
                f"the joint fit of the {inner.upper()} model and the switch instants for the "
                f"parameters the two share (the {m.structure.upper()}'s held fits no better than "
                f"the {inner.upper()}'s: no joint fit of its own)"
            )
    names = list(m.params)
    if geo.scan is None and "D" in names and geo.up.t_hi.size:
        dt_u = float(np.median(geo.up.t_hi - geo.up.t_lo))
        k = names.index("D")
        cov[k, k] += dt_u * dt_u / 12.0
        note = (note + "; " if note else "") + (
            f"D with an unknown relay lag of up to the log interval ({dt_u:.3g} s); the "
            "other parameters' intervals are conditional on the relay having acted at the "
            "fitted instants (its sampling of e at an unknown scan is not modelled: "
            "--scan-time removes this)"
        )
    if note is None:
        return m
    return _fit.with_covariance(m, cov, note)
