"""The pipeline: Recording -> relay tests -> estimates -> models -> Report."""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields, replace
from typing import Any

import numpy as np

from . import estimate as _est
from . import fit as _fit
from . import identify as _identify
from . import quality as _quality
from . import sampling as _sampling
from . import screen as _screen
from . import switching as _switching
from ._json import finite_or_none
from ._stages import SILENT, Stages
from .errors import AnalysisError, ConfigError, FitError
from .io import ReadOptions, file_sha256
from .io import read as _read
from .records import ModelFit, Recording, RelayTest, TestAnalysis, TestWindow, Warning_
from .report import Report, build_report, test_entry
from .results import NoiseLevel
from .segment import (
    Segmentation,
    SegmentOptions,
    relay_stretches,
    segment,
    with_instants,
)

__all__ = ["AnalysisOptions", "analyze", "analyze_file", "read_and_analyze"]


@dataclass(frozen=True)
class AnalysisOptions:
    """Options of the analysis: the segmenter's (see :class:`~relayid.segment.SegmentOptions`)
    and the limits of ``u``.

    u_min, u_max : float or None [u units]
        The range of the actuator (a valve's 0-100 %).  A relay level at or beyond a limit is
        warned as ``u-saturated``.  When both are None and ``u`` is in percent, 0 and 100.
    scan_time : float or None [s]
        The controller's scan.  A log of ``u`` coarser than it has its switch instants
        reconstructed from ``y``; None: inferred where the timestamps tell it.
    start, end : float, str or None
        Analyse only this window of the recording: seconds in the report's time base
        (``window.start_s``), or ISO 8601 times (UTC when no zone is given).
    test : int or None
        Analyse only the relay test of this index (``tests[].test``: the recording's relay
        tests in time order, from 0).
    pv_range, op_range : (LO, HI) or None
        The ranges of the PV (``y``) and the OP (``u``) in their engineering units: the
        tuning's ``Kc_pct = Kc (PV span)/(OP span)`` [%/%].  ``op_range`` None and ``u`` in
        percent: 0-100.
    """

    u0: float | None = None
    y0: float | None = None
    settle_tolerance: float = 0.005
    baseline_periods: float = 10.0
    gap_factor: float = 5.0
    min_settled_periods: int = 2
    u_min: float | None = None
    u_max: float | None = None
    scan_time: float | None = None
    start: float | str | None = None
    end: float | str | None = None
    test: int | None = None
    pv_range: tuple[float, float] | None = None
    op_range: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        from .forms import check_range

        for name in ("pv_range", "op_range"):
            try:
                object.__setattr__(self, name, check_range(getattr(self, name), name))
            except ValueError as err:
                raise ConfigError(str(err)) from None
        for name in ("u0", "y0", "u_min", "u_max"):
            x = getattr(self, name)
            if x is not None and not (isinstance(x, (int, float)) and math.isfinite(x)):
                raise ConfigError(f"{name} must be a finite number, not {x!r}")
        if self.test is not None and (isinstance(self.test, bool) or self.test < 0):
            raise ConfigError(f"test must be a test index (0, 1, ...), not {self.test}")
        if self.scan_time is not None and not (
            math.isfinite(self.scan_time) and self.scan_time > 0
        ):
            raise ConfigError(
                f"scan_time must be a positive number of seconds, not {self.scan_time}"
            )
        if self.u_min is not None and self.u_max is not None and self.u_min >= self.u_max:
            raise ConfigError(f"u_min ({self.u_min}) must be below u_max ({self.u_max})")

    def segment_options(self) -> SegmentOptions:
        seg = {f.name for f in fields(SegmentOptions)}
        return SegmentOptions(**{k: v for k, v in asdict(self).items() if k in seg})


def analyze(
    rec: Recording,
    options: AnalysisOptions | None = None,
    *,
    jobs: int = 1,
    stages: Stages = SILENT,
) -> Report:
    """Analyse a recording: find its relay test(s), estimate, fit, and build the report.

    ``jobs``: the relay tests of the recording are analysed in up to this many processes at
    once (a month's export holds several; one test's phases stay together).  The report is the
    same whatever ``jobs`` is.  ``stages``: told of each stage and test (the progress bar of
    ``relayid analyze``, :mod:`relayid._stages`).

    Raises
    ------
    NoRelayTestError, InsufficientPeriodsError
        The recording holds no usable relay test.
    """
    opts = options or AnalysisOptions()
    _check_jobs(jobs)
    rec = _screen.screen(rec)  # wild samples out, values and times the numerics can carry
    _screen.check_levels(rec, {k: getattr(opts, k) for k in ("u0", "y0", "u_min", "u_max")})
    seg_opts = opts.segment_options()
    numbering = None
    if opts.start is not None or opts.end is not None:
        numbering = relay_stretches(rec)  # the tests keep the recording's numbers
        rec = _window(rec, opts)
    stages.stage("segmenting")
    whole = _sampling.describe(rec, scan_time=opts.scan_time)
    seg = segment(rec, seg_opts, whole, numbering)
    tests = _chosen(seg, opts, numbering, rec.source.path)
    entries, late, _rms = _analyse_all(rec, tests, opts, jobs, stages)
    if late is not None:
        # the logged switches come late by part of a log interval: the log may be coarser
        # than the relay; analysed as such, the fit must then be clearly better (a model a
        # little off can mimic late switches)
        forced = segment(rec, replace(seg_opts, force_reconstruct=True), whole, numbering)
        said = [
            replace(t, switch_info={**t.switch_info, "late_switches": late})
            for t in _chosen(forced, opts)
        ]
        stages.stage("reanalysing (switches logged late)")
        entries2, _late, rms2 = _analyse_all(rec, said, opts, jobs, stages)
        rms1 = late["fit_rms"]
        if rms2 is not None and rms1 is not None and rms2 <= rms1 / 3.0:
            entries = entries2
    window = (opts.start, opts.end, opts.test)
    report = build_report(
        rec,
        whole,
        seg,
        entries,
        window=window if window != (None, None, None) else None,
        segment_options=asdict(seg_opts),
        u_limits=_quality.u_limits(rec, (opts.u_min, opts.u_max)),
    )
    from .report.tune import with_ranges

    return with_ranges(report, rec.u.unit, opts.pv_range, opts.op_range)


def _chosen(
    seg: Segmentation,
    opts: AnalysisOptions,
    numbering: list[tuple[float, float]] | None = None,
    path: str | None = None,
) -> list[RelayTest]:
    """The tests of ``seg`` to analyse: all, or test ``opts.test`` alone.

    Raises
    ------
    AnalysisError
        (with ``path``) ``opts.test`` was not analysed, is outside the window, or does not
        exist."""
    if opts.test is None:
        return list(seg.tests)
    tests = [t for t in seg.tests if t.test_index == opts.test]
    if tests or path is None:
        return tests
    why = next((r.reason for r in seg.rejected if r.index == opts.test), None)
    if why:
        what = f"was not analysed: {why}"
    elif numbering is not None and opts.test < len(numbering):
        a, b = numbering[opts.test]
        what = f"({a:g}-{b:g} s) is outside the window --start/--end"
    else:
        from ._words import count

        n = count(seg.found, "relay test")
        what = f"does not exist: the recording has {n}, " + (
            f"0 to {seg.found - 1}" if seg.found > 1 else "number 0"
        )
    raise AnalysisError(f"{path}: relay test {opts.test} {what}")


def _check_jobs(jobs: object) -> None:
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ConfigError(f"jobs must be a number of processes (1, 2, ...), not {jobs!r}")


def _window(rec: Recording, opts: AnalysisOptions) -> Recording:
    """``rec`` cut to the window of ``opts.start``/``opts.end``."""
    path = rec.source.path
    try:
        lo = rec.seconds_at(opts.start) if opts.start is not None else None
        hi = rec.seconds_at(opts.end) if opts.end is not None else None
    except ValueError as err:
        raise ConfigError(f"{path}: --start/--end: {err}") from None
    if lo is not None and hi is not None and not lo < hi:
        raise ConfigError(
            f"{path}: the window's start ({_when(rec, lo)}) is not before its end "
            f"({_when(rec, hi)}); {rec.span()}"
        )
    cut = rec.window(lo, hi)
    # (u stored on change has a sample a switch: five hold two whole periods)
    if len(cut.u) < 5 or len(cut.y) < 10:
        secs = f"{lo if lo is not None else '-inf'}-{hi if hi is not None else 'inf'} s"
        a = rec.local_time_at(lo) if lo is not None else "the start"
        b = rec.local_time_at(hi) if hi is not None else "the end"
        raise AnalysisError(
            f"{path}: the window {secs}"
            + (f" ({a} to {b})" if rec.epoch is not None else "")
            + f" holds {len(cut.u)} samples of u and {len(cut.y)} of y: too few for a relay "
            f"test; {rec.span()}"
        )
    return cut


def _when(rec: Recording, t: float) -> str:
    """``t`` [s] in an error: the seconds and the time in the recording's zone
    (``3660 s, 2026-03-01 10:01:00 +01:00``), the seconds alone without an epoch."""
    at = rec.local_time_at(t)
    return f"{t:g} s, {at}" if at else f"{t:g} s"


def analyze_file(
    path: str | os.PathLike[str],
    *,
    u: str | None = None,
    y: str | None = None,
    sp: str | None = None,
    format: str | None = None,
    read_options: ReadOptions | None = None,
    options: AnalysisOptions | None = None,
    jobs: int = 1,
    y0_from: str | None = None,
) -> Report:
    """Read ``path`` (see :func:`relayid.io.read`; ``y0_from``: an ambient signal, the
    baseline ``y0``) and :func:`analyze` it (``jobs``: as there)."""
    return read_and_analyze(
        path,
        u=u,
        y=y,
        sp=sp,
        y0_from=y0_from,
        format=format,
        read_options=read_options,
        options=options,
        jobs=jobs,
    )[1]


def read_and_analyze(
    path: str | os.PathLike[str],
    *,
    u: str | None = None,
    y: str | None = None,
    sp: str | None = None,
    format: str | None = None,
    read_options: ReadOptions | None = None,
    options: AnalysisOptions | None = None,
    jobs: int = 1,
    y0_from: str | None = None,
    stages: Stages = SILENT,
) -> tuple[Recording, Report]:
    """:func:`analyze_file` that also returns the recording it read (for figures drawn from
    the same samples, without a second read); ``stages`` as in :func:`analyze`."""
    _check_jobs(jobs)  # before the read
    # the input's SHA-256 runs beside the analysis; the report joins it (Recording.source)
    ropts = replace(read_options or ReadOptions(), defer_hash=True)
    stages.stage("reading")
    rec = _read(path, u=u, y=y, sp=sp, format=format, options=ropts, y0_from=y0_from)
    if rec.source.sha256 is None and rec.source.pending_sha256 is None and not _is_url(rec):
        rec = replace(rec, source=replace(rec.source, sha256=file_sha256(path)))
    return rec, analyze(rec, options, jobs=jobs, stages=stages)


def _is_url(rec: Recording) -> bool:
    """The recording was read from a URL: not hashed (that would read the whole object; the
    store's ETag names its version, :mod:`relayid._store`)."""
    from ._store import is_url

    return is_url(rec.source.path)


def _analyse_all(
    rec: Recording,
    tests: list[RelayTest],
    opts: AnalysisOptions,
    jobs: int = 1,
    stages: Stages = SILENT,
) -> tuple[list[dict[str, Any]], dict[str, Any] | None, float | None]:
    """The report entries of the tests, the evidence of switches logged late (the first
    test's, see :func:`_late_switches`) when the log was taken at the scan without being so,
    and the rms residual of the first test's best output-error fit [y].

    The tests are independent (a test's phases are not: the two-step reference is the
    previous phase of the same test), so with ``jobs > 1`` each test's phases go to a
    process of a pool; every process gets only its test's windows of the recording."""
    groups: list[list[tuple[Recording, RelayTest]]] = []
    for t in tests:
        w = (test_window(rec, t), t)
        if groups and groups[-1][0][1].test_index == t.test_index:
            groups[-1].append(w)
        else:
            groups.append([w])
    workers = min(int(jobs), len(groups))
    stages.tests(len(groups))
    if workers > 1:
        done = _in_pool(groups, opts, workers, stages)
    else:
        from ._pool import one_blas_thread_here

        done = []
        with one_blas_thread_here():  # the arithmetic of a pool's worker: jobs does not matter
            for k, g in enumerate(groups):
                done.append(_analyse_test(g, opts, first=k == 0))
                stages.test_done()
    entries = [e for got in done for e in got[0]]
    late, rms = (done[0][1], done[0][2]) if done else (None, None)
    return entries, late, rms


def _analyse_test(
    phases: list[tuple[Recording, RelayTest]], opts: AnalysisOptions, first: bool
) -> tuple[list[dict[str, Any]], dict[str, Any] | None, float | None]:
    """The report entries of one relay test's phases (``(window, phase)`` in time order); for
    the recording's ``first`` test also the late-switch evidence and the first phase's best
    rms, as :func:`_analyse_all` returns them."""
    entries = []
    late = None
    rms = None
    prev: tuple[RelayTest, _est.PeriodValues] | None = None
    for i, (rt, t) in enumerate(phases):
        result, pv, cand = _analysed(rt, t, prev, opts)
        result = _scan_time_hint(result, opts)
        t = result.window.test
        entry = test_entry(replace(result, phase=i))
        if first and i == 0:
            rms = (cand.fit_quality or {}).get("rms") if cand is not None else None
            late = _late_switches(rt, t, cand)
            if late is not None:
                late["fit_rms"] = rms
        entries.append(entry)
        prev = (t, pv)
    return entries, late, rms


#: ``scan-time-would-help`` when the exact Ku's 95 % interval is wider than this (+-, relative)
SCAN_HINT_WIDTH = 0.01


def _scan_time_hint(result: TestAnalysis, opts: AnalysisOptions) -> TestAnalysis:
    """The warning ``scan-time-would-help``: no ``--scan-time`` was given and none is known, u
    is logged coarser than the relay acted (the switch instants are reconstructed inside
    their log intervals), and the exact ``Ku``'s interval is wider than
    :data:`SCAN_HINT_WIDTH` -- the scan would pin the instants (on a 10x decimated log of
    ``e^{-2s}/(10s+1)``: +-3.7 % without it, +-0.001 % with it)."""
    t = result.window.test
    ult = result.identification.ultimate
    sampling = t.sampling
    if opts.scan_time is not None or t.switch_source != "reconstructed" or ult is None:
        return result
    if getattr(sampling, "scan_s", None) is not None or ult.Ku_ci95 is None or not ult.Ku > 0:
        return result
    half = 0.5 * (ult.Ku_ci95[1] - ult.Ku_ci95[0]) / ult.Ku
    if not half > SCAN_HINT_WIDTH:
        return result
    u_dt = getattr(getattr(sampling, "signals", {}).get("u"), "interval_s", None)
    logged = f"u is logged every {u_dt:.3g} s" if u_dt else "u is logged"
    msg = (
        f"the exact Ku's 95 % interval is +-{100 * half:.2g} %: {logged} at an unknown scan, "
        "so the switch instants are only known inside their log intervals; if the "
        "controller's scan time is known, --scan-time SECONDS (AnalysisOptions.scan_time, the "
        "batch key scan_time) "
        "pins them and can narrow it many times"
    )
    return replace(result, warnings=(*result.warnings, Warning_("scan-time-would-help", msg)))


def _in_pool(
    groups: list[list[tuple[Recording, RelayTest]]],
    opts: AnalysisOptions,
    workers: int,
    stages: Stages = SILENT,
) -> list[tuple[list[dict[str, Any]], dict[str, Any] | None, float | None]]:
    """:func:`_analyse_test` of each group on a pool of ``workers`` processes, in order."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    # a deferred SHA-256 (a thread of this process) stays here: the windows travel without it
    sent = [
        [(replace(r, source=replace(r.source, pending_sha256=None)), t) for r, t in g]
        for g in groups
    ]
    from ._pool import FIT_MODULES, preload, worker_init

    # the fits' modules (the recording is read): inherited by the workers, whose BLAS
    # libraries one_blas_thread limits
    preload(FIT_MODULES)
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    from concurrent.futures.process import BrokenProcessPool

    try:
        with ProcessPoolExecutor(  # (workers that die with this process: worker_init)
            max_workers=workers, mp_context=ctx, initializer=worker_init, initargs=(os.getpid(),)
        ) as ex:
            futures = [ex.submit(_analyse_test, g, opts, k == 0) for k, g in enumerate(sent)]
            for f in futures:
                f.add_done_callback(lambda _f: stages.test_done())
            return [f.result() for f in futures]
    except BrokenProcessPool:  # a worker killed (out of memory, a signal)
        path = groups[0][0][0].source.path
        raise AnalysisError(
            f"{path}: a process analysing its relay tests died (out of memory?); "
            "--jobs 1 analyses them one at a time in this process"
        ) from None


def test_window(rec: Recording, t: RelayTest) -> Recording:
    """``rec`` cut to what the analysis of test ``t`` reads: from its baseline (or, without
    one, a lead as long as the test itself) to one test length after its end.  Every stage
    after segmentation then costs in proportion to the test, not to the recording (a month's
    export holds a few tests among weeks of normal operation)."""
    length = max(t.end - t.start, 0.0)
    lo, hi = t.start - length, t.end + length
    if t.baseline_span is not None:
        lo = min(lo, t.baseline_span[0])
    sigs = {}
    for role, s in rec.signals.items():
        i0 = int(np.searchsorted(s.t, lo, side="left"))
        if s.kind == "step" and i0 > 0:
            i0 -= 1  # a held signal (u on change): the value held at the window's start
        i1 = int(np.searchsorted(s.t, hi, side="right"))
        sigs[role] = replace(s, t=s.t[i0:i1], values=s.values[i0:i1])
    return replace(rec, signals=sigs)


#: switches logged late: their spread (after the model) exceeds this fraction of the log
#: interval and three of its standard errors
LATE_SPREAD = 0.05


def _late_switches(rec: Recording, t: RelayTest, best: ModelFit | None) -> dict[str, Any] | None:
    """Evidence that a regular log taken as the controller's scan is coarser than the relay.

    At the scan a logged switch is where the relay switched; on a log of every n-th scan it
    is up to one log interval late, by a different amount at each switch.  Under the
    best-scoring output-error model, the shift of each switch that best explains ``y``'s
    response to it is one Gauss-Newton step of the instant (template ``-dv_j g(t - s_j - D)``).
    A shift common to all switches is the model's dead time.  Late switches show as a spread
    of the shifts within each direction of more than ``LATE_SPREAD`` of the interval and three
    standard errors, or -- when the log interval divides the relay's period, so that every
    switch of a direction sits at the same phase of the log -- as a difference between the
    directions of more than ``LATE_SPREAD`` and four standard errors; a switch is late by less
    than one interval, so a spread beyond half of it, or a difference beyond 1.5 of it, is
    the model's misfit and no evidence.  A model a little off
    can mimic the latter; :func:`analyze` therefore keeps the reanalysis only when it fits
    clearly better.  Returns that evidence, or None.
    """
    from .fit import STRUCTURES

    samp = t.sampling
    if (
        t.switch_source != "logged"
        or samp is None
        or samp.scan_s is not None
        or not samp.signals["u"].regular
    ):
        return None
    if best is None or best.structure not in ("fopdt", "sopdt"):
        return None
    dt_u = samp.signals["u"].interval_s
    pu = float(np.median([p.length for p in t.periods]))
    if not (dt_u > 0 and pu / dt_u < 1000):
        return None
    structure = best.structure
    x = np.array([float(best.params[k]) for k in STRUCTURES[structure]])
    got = _switch_shifts(rec, t, structure, x)
    if got is None:
        return None
    shift, se, up = got
    sh, upm = np.array(shift), np.array(up)
    if upm.sum() < 3 or (~upm).sum() < 3:
        return None
    res = np.r_[sh[upm] - np.median(sh[upm]), sh[~upm] - np.median(sh[~upm])]
    spread = float(1.4826 * np.median(np.abs(res)))
    se_med = float(np.median(se))
    # the relay's period is a whole number of scans: when the log interval divides it, every
    # switch of a direction is late by the same amount, and only the duty cycle shows it
    duty = float(np.median(sh[upm]) - np.median(sh[~upm]))
    se_duty = se_med * math.sqrt(math.pi / 2 * (1 / upm.sum() + 1 / (~upm).sum()))
    # a switch logged late is late by less than one log interval: shifts beyond that are the
    # model's misfit (a nonlinear plant, a wrong structure), not the log
    varying = LATE_SPREAD * dt_u < spread <= 0.5 * dt_u and spread > 3.0 * se_med
    constant = LATE_SPREAD * dt_u < abs(duty) <= 1.5 * dt_u and abs(duty) > 4.0 * max(
        se_duty, spread
    )
    if varying or constant:
        what = (
            f"late by a varying {spread:.3g} s (robust spread, {spread / se_med:.3g} standard "
            "errors)"
            if varying
            else f"late by {abs(duty):.3g} s more in one direction than in the other (every "
            "switch at the same phase of the log)"
        )
        return {
            "spread_s": spread,
            "duty_shift_s": duty,
            "log_interval_s": dt_u,
            "stderr_s": se_med,
            "reason": f"under the {structure} model the logged switches are {what}: the log is "
            "coarser than the relay, so its switch instants were reconstructed",
        }
    return None


def _switch_shifts(
    rec: Recording, t: RelayTest, structure: str, x: np.ndarray
) -> tuple[list[float], list[float], list[bool]] | None:
    """For each logged switch of ``t`` (with at least 3 samples of ``y`` after it), the shift
    [s] that best explains ``y``'s response to it under the model ``(structure, x)`` -- one
    Gauss-Newton step of the instant, template ``-dv_j g(t - s_j - D)`` -- its standard error
    [s], and whether it rises; None without at least 6 of them."""
    from .fit import event_input, event_response, step_and_impulse

    D = max(float(x[-1]), 0.0)
    start, _steady = _identify.fit_start(rec, t)
    ev = event_input(rec.u.t, rec.u.values, t.u0, start, t.end)
    yw = rec.y_logged.window(start, t.end)
    ty, r = yw.t, yw.values - t.y0
    r = r - event_response(structure, x, ev.t, ev.dv, ty)
    s0 = np.sort(np.r_[t.switches_up, t.switches_down])
    j = np.clip(np.searchsorted(ev.t, s0), 0, max(ev.t.size - 1, 0))
    if ev.t.size == 0:
        return None
    dv = ev.dv[j]
    a = np.searchsorted(ty, s0 + D)
    b = np.r_[a[1:], ty.size]
    s2 = float(r @ r) / max(r.size, 1)
    shift, se, up = [], [], []
    for k in range(s0.size):
        tt = ty[a[k] : b[k]]
        if tt.size < 3:
            continue
        _S, g = step_and_impulse(structure, x, tt - s0[k] - D)
        gj = -dv[k] * g
        den = float(gj @ gj)
        if den > 0:
            shift.append(float(gj @ r[a[k] : b[k]]) / den)
            se.append(math.sqrt(s2 / den))
            up.append(bool(dv[k] > 0))
    return (shift, se, up) if len(shift) >= 6 else None


def _analysed(
    rec: Recording,
    t: RelayTest,
    prev: tuple[RelayTest, _est.PeriodValues] | None,
    opts: AnalysisOptions,
) -> tuple[TestAnalysis, _est.PeriodValues, ModelFit | None]:
    """The analysis of test ``t`` (its window's test: ``t`` as analysed), its period values and
    the best-scoring output-error model (:attr:`relayid.identify.Identification.candidate`).

    On a coarse or compressed log the test is analysed a second time with what the first
    analysis's recommended output-error model tells about the log:

    * reconstructed switch instants are where the fit located them from ``y``'s response;
    * between its samples ``y`` follows the model's curve through them
      (:func:`relayid.sampling.between_samples`), when the model fits the samples to within
      their noise: the areas, peaks and harmonics are then those of the plant's ``y``, not of
      straight lines between samples.
    """

    refs: list[_est.KpReference] = []

    def reference(rt: Recording, t: RelayTest) -> tuple[_est.KpReference, _est.KpReference]:
        """The reference point of Kp, and the baseline's."""
        base = ref = _est.baseline_reference(rt, t)
        if prev is not None and _same_levels(prev[0], t) and prev[0].kind != t.kind:
            # two-step procedure: the input bias is measured against the oscillation before it
            ref = _est.phase_reference(prev[1], prev[0], base.noise_rate, base.rate_dof)
        return ref, base

    def one(
        t: RelayTest, fit_instants: bool, r: Recording = rec, *more: Any
    ) -> tuple[TestAnalysis, _est.PeriodValues]:
        # u with the switch instants the segmenter found (reconstructed on a coarse log)
        rt = _switching.relay_u(r, t)
        pv = _est.period_values(rt, t)
        ref, base = reference(rt, t)
        refs.append(ref)
        window = TestWindow(rt, t, (opts.u_min, opts.u_max))
        return _test_result(window, pv, ref, base, fit_instants, *more), pv

    def kp_at(t: RelayTest, r: Recording) -> tuple[float, float]:
        """The output and input areas of the area-ratio Kp of ``t`` (its instants as they
        are) on ``r``."""
        rt = _switching.relay_u(r, t)
        pv = _est.period_values(rt, t)
        _has, iy, iu, _L = _est.kp_arrays(pv, t, reference(rt, t)[0])
        return float(np.sum(iy)), float(np.sum(iu))

    reconstructed = t.switch_source == "reconstructed"
    coarse = _sampling.coarse_y(t)
    result, pv = one(t, reconstructed, rec, None, None, _second_follows(rec, t, coarse))
    joint, cand = result.identification.joint_covariance, result.identification.candidate
    if not (reconstructed or coarse) or cand is None:
        if reconstructed:
            result = _kp_instants(result, None, rec, kp_at, pv, refs[-1])
        return _signed(result), pv, cand
    fits = _fits_to_noise(cand, result.diagnosis.noise)
    t, inst = _held_instants(rec, t, cand, fits) if reconstructed else (t, None)
    r2 = rec
    if coarse and fits:
        start, _steady = _identify.fit_start(rec, t)
        r2 = _sampling.between_samples(
            _switching.relay_u(rec, t), t, cand.structure, cand.params, start
        )
    if r2 is rec and inst is None and result.identification.provisional:
        refs.pop()  # (_second_follows was wrong: y kept between its samples after all)
        result, pv = one(t, reconstructed)
    if not (r2 is rec and inst is None):
        # the model's uncertainty is the joint fit's: the instants are held where it put them;
        # each fit starts where the first analysis's ended (one fit per structure)
        warm = result.identification.warm_starts
        result, pv = one(t, False, r2, joint if inst is not None else None, warm)
        if r2 is not rec:
            what = f"the {cand.structure} output-error model's curve through the samples"
            result = replace(result, y_between_samples=what)
    if reconstructed:
        fitted = cand if inst is not None else None
        result = _kp_instants(result, fitted, r2, kp_at, pv, refs[-1])
    return _signed(result), pv, result.identification.candidate


def _second_follows(
    rec: Recording, t: RelayTest, coarse: bool
) -> Callable[[ModelFit, NoiseLevel], bool] | None:
    """Whether a second analysis of test ``t`` follows the first, given its best-scoring
    output-error model and the diagnosed noise (None: never, neither its instants
    reconstructed nor ``y`` coarse): the model's fitted instants are held, or ``y`` follows
    it between its samples (:func:`_analysed`).  The first analysis then leaves its model
    choice, replay and tuning out (``IdentifyOptions.provisional``)."""
    reconstructed = t.switch_source == "reconstructed"
    if not (reconstructed or coarse):
        return None

    def follows(cand: ModelFit, noise: NoiseLevel) -> bool:
        fits = _fits_to_noise(cand, noise)
        held = reconstructed and _held_instants(rec, t, cand, fits)[1] is not None
        return held or (coarse and fits)

    return follows


def _signed(result: TestAnalysis) -> TestAnalysis:
    """``result`` with :func:`_kp_sign` applied to a test of reconstructed switch instants
    (after their widening of Kp's interval)."""
    t = result.window.test
    got = _kp_sign(result.estimates["Kp"], t) if t.switch_source != "logged" else None
    if got is None:
        return result
    est = replace(result.estimates, values={**result.estimates.values, "Kp": got[0]})
    return replace(result, estimates=est, warnings=(*result.warnings, got[1]))


def _held_instants(
    rec: Recording, t: RelayTest, cand: ModelFit, fits: bool
) -> tuple[RelayTest, np.ndarray | None]:
    """Test ``t`` with the switch instants the first analysis's best output-error model
    (``cand``) fitted, and those instants; or, when they are not consistent with the log's
    brackets or the model misses ``y`` by more than its noise (``fits`` False: its instants
    absorb its misfit), ``t`` with the reason in ``switch_info`` and None."""
    if cand.instants is None:
        return t, None
    inst = np.asarray(cand.instants)
    n_up, n_sw = t.switches_up.size, t.switches_up.size + t.switches_down.size
    verdict = _switching.instants_consistent(rec, t, inst[:n_up], inst[n_up:n_sw])
    if verdict["consistent"] and not fits:
        q = cand.fit_quality or {}
        verdict = {
            "consistent": False,
            "fit_nrmse": q.get("nrmse"),
            "reason": f"the {cand.structure} model misses y by more than its noise "
            f"(nrmse {q.get('nrmse', math.nan):.3g}): the instants it fitted absorb its "
            "misfit, so the reconstructed crossings are kept",
        }
    if not verdict["consistent"]:
        return replace(t, switch_info={**t.switch_info, "fitted_instants_rejected": verdict}), None
    info: dict[str, object] = {
        "instants_fitted_by": f"the {cand.structure} output-error fit (y's response "
        "to each switch, inside its log interval)"
    }
    entry_step = float(inst[n_sw]) if inst.size > n_sw else None
    return with_instants(t, inst[:n_up], inst[n_up:n_sw], info, start=entry_step), inst


#: a Kp whose switch instants leave it uncertain by more than this fraction is flagged
KP_INSTANTS_WARN = 0.05


def _kp_instants(
    result: TestAnalysis,
    fitted: ModelFit | None,
    r: Recording,
    kp_at: Any,
    pv: _est.PeriodValues,
    ref: _est.KpReference,
) -> TestAnalysis:
    """Widen the area-ratio ``Kp``'s interval by what the reconstructed switch instants leave
    open (a coarse log does not say when the relay switched; the small net input area of a
    biased relay moves by ``2h`` per second a switch moves).

    * Instants fitted with a model that fits ``y`` to its noise: the standard error of the
      input area from the fit's covariance of the instants (model parameters eliminated).
    * Crossings of the switching levels: the levels are known only to the intersection of
      the brackets (widened by ``y``'s rounding); ``Kp`` at the four corners of that range
      bounds what the instants leave open.

    The half-width goes into ``ci95`` in quadrature with the period-to-period part;
    ``estimates.Kp.switch_instants`` says how, and ``kp-instants-uncertain`` warns when it
    exceeds 5 % of ``Kp``.

    When the instants the log allows put the net input area on both sides of zero (the area
    of a small bias is less than what the brackets leave open: a relay period locked to the
    log interval never samples another phase), ``Kp = int y / int u`` is not bounded at all:
    its value and interval are null, ``switch_instants.undetermined`` is true and the warning
    says so (the corners of ``Kp`` itself would bound nothing: it passes through infinity).
    """
    t = result.window.test
    kpe = result.estimates.values.get("Kp")
    kp = kpe.value if kpe is not None else math.nan
    if kpe is None or not math.isfinite(kp) or kp == 0:
        return result
    has, iy, iu, L = _est.kp_arrays(pv, t, ref)
    su = float(np.sum(iu))
    if not su:
        return result
    got: _KpRange | None
    if fitted is not None and fitted.instants_cov is not None:
        got = _kp_range_fitted(t, fitted, kp, su)
    else:
        got = _kp_range_corners(t, r, kp_at, kp)
    if got is None:
        return result
    info, (r_lo, r_hi), (su_lo, su_hi) = got
    if not (su_lo > 0 or su_hi < 0):
        return _kp_undetermined(result, info, su_lo, su_hi)
    info["undetermined"] = False
    ci, se = kpe.ci95, kpe.stderr
    info["period_stderr"] = se
    if ci is not None and all(math.isfinite(x) for x in ci):
        ci = (kp - math.hypot(kp - ci[0], r_lo), kp + math.hypot(ci[1] - kp, r_hi))
    if se is not None and math.isfinite(se):
        se = math.hypot(se, 0.5 * (r_lo + r_hi) / 1.96)
    got_r = _est.kp_residual_se(iy, iu, L, ref, _est.window_runs(pv, has))
    ci, se = _residual_check(kp, ci, se, got_r, info)
    rel = max(r_lo, r_hi) / abs(kp)
    info["relative_half_width"] = rel
    warn: tuple[Warning_, ...] = ()
    if rel > KP_INSTANTS_WARN:
        warn = (
            Warning_(
                "kp-instants-uncertain",
                f"the area-ratio Kp rests on switch instants the log does not pin: they "
                f"leave it uncertain by +-{100 * rel:.2g} % (u logged coarser than the relay "
                "acted; a log of u at the controller's scan, or on change, removes this)",
            ),
        )
    est = result.estimates
    kp_new = replace(kpe, ci95=ci, stderr=se, switch_instants=info)
    est = replace(est, values={**est.values, "Kp": kp_new})
    return replace(result, estimates=est, warnings=result.warnings + warn)


def _residual_check(
    kp: float,
    ci: tuple[float, float] | None,
    se: float | None,
    got: tuple[float, float] | None,
    info: dict[str, Any],
) -> tuple[tuple[float, float] | None, float | None]:
    """``Kp``'s interval and standard error, from the period residuals
    (:func:`relayid.estimate.kp_residual_se`: ``got``, the standard error and its degrees of
    freedom) where they show more of the instants' errors than the instants' part did."""
    if got is None or ci is None or se is None or not math.isfinite(se):
        return ci, se
    se_r, dof_r = got
    info["residual_stderr"] = se_r
    if se_r <= se:
        info["stderr_from"] = "instants' covariance or corners"
        return ci, se
    info["stderr_from"] = "period residuals"
    hw_r = _est.t975(dof_r) * se_r
    return (kp - max(kp - ci[0], hw_r), kp + max(ci[1] - kp, hw_r)), se_r


def _kp_undetermined(
    result: TestAnalysis, info: dict[str, Any], su_lo: float, su_hi: float
) -> TestAnalysis:
    """The net input area may be zero or of the other sign (``su_lo`` to ``su_hi`` [u*s]):
    ``Kp`` is not bounded, its value, interval and per-period values are null, and warned."""
    info["range"] = None
    info["input_area_range"] = [su_lo, su_hi]
    info["undetermined"] = True
    est = result.estimates
    kpe = replace(est["Kp"], value=math.nan, ci95=None, stderr=None, switch_instants=info)
    est = replace(
        est,
        values={**est.values, "Kp": kpe},
        # (each rests on the same instants)
        convergence=tuple({**row, "Kp": None, "Kp_ci95": None} for row in est.convergence),
        per_period=tuple({**row, "Kp": None} for row in est.per_period),
    )
    warn = Warning_(
        "kp-instants-uncertain",
        "the area-ratio Kp is undetermined: the switch instants the log allows put "
        f"the net input area anywhere from {su_lo:.3g} to {su_hi:.3g} (u*s), zero "
        "included, so int y / int u is not bounded (u logged coarser than the relay "
        "acted, at a relay period the log interval does not sample at other phases; "
        "a log of u at the controller's scan, or on change, removes this)",
    )
    return replace(result, estimates=est, warnings=(*result.warnings, warn))


_KpRange = tuple[dict[str, Any], tuple[float, float], tuple[float, float]]


def _kp_range_fitted(t: RelayTest, fitted: ModelFit, kp: float, su: float) -> _KpRange:
    """What fitted switch instants leave open of ``Kp``: its ``switch_instants`` info, the
    95 % half-widths below and above ``kp`` [y/u], and the range of the net input area [u*s]
    (from the fit's covariance of the instants, model parameters eliminated)."""
    lo_s, hi_s = t.periods[0].start, t.periods[-1].end
    inst = np.asarray(fitted.instants, float)
    n_up, n_dn = t.switches_up.size, t.switches_down.size
    dv = np.r_[np.full(n_up, 2.0 * t.h), np.full(n_dn, -2.0 * t.h)]
    g = np.zeros(inst.size)
    inside = (inst[: n_up + n_dn] > lo_s) & (inst[: n_up + n_dn] < hi_s)
    g[: n_up + n_dn] = np.where(inside, -dv, 0.0)  # d(int u)/d(instant)
    # the fit's covariance, the crossings' scatter beyond its prior's, their common error
    parts = fitted.instants_cov.crossing_parts(g)
    su_se = math.sqrt(max(sum(parts), 0.0))  # of the input area
    se = abs(kp) * su_se / abs(su)
    info = {
        "method": "the output-error fit's covariance of the switch instants",
        "stderr": se,
        "stderr_parts": {
            k: abs(kp) * math.sqrt(max(v, 0.0)) / abs(su)
            for k, v in zip(("fit", "crossing_scatter", "crossing_common"), parts, strict=True)
        },
    }
    return info, (1.96 * se, 1.96 * se), (su - 1.96 * su_se, su + 1.96 * su_se)


def _kp_range_corners(t: RelayTest, r: Recording, kp_at: Any, kp: float) -> _KpRange | None:
    """As :func:`_kp_range_fitted` for reconstructed crossings: ``Kp`` at the four corners
    of the switching levels the brackets allow, each widened by two noise standard
    deviations of ``y`` (the relay switched on a noisy ``e``: the brackets of noisy samples
    can exclude its level, and their intersection was empty on 14 of 30 SOPDT tests logged
    every 10th scan at N/S 5 %, which left ``Kp``'s interval without the instants' part);
    an intersection that is still empty spans the conflicting brackets.  None when the
    test has no switch geometry."""
    geo = t.switch_geometry
    if geo is None:
        return None
    areas = []
    sigma = float(t.noise_std) if math.isfinite(t.noise_std) else 0.0

    def widened(rng: tuple[float, float]) -> tuple[float, float]:
        lo, hi = sorted(rng)  # (an empty intersection: the span of the conflict)
        return lo - 2.0 * sigma, hi + 2.0 * sigma

    up_r, dn_r = widened(geo.up.level_range(True)), widened(geo.down.level_range(False))
    for lu in up_r:
        for ld in dn_r:
            up = _switching.reconstruct(
                r, geo.up, lu, 1, geo.y0, geo.action, cubic=geo.cubic, scan=geo.scan
            )
            dn = _switching.reconstruct(
                r, geo.down, ld, -1, geo.y0, geo.action, cubic=geo.cubic, scan=geo.scan
            )
            try:
                areas.append(kp_at(with_instants(t, up, dn), r))
            except (ValueError, IndexError):
                continue
    areas = [(iy, iu) for iy, iu in areas if math.isfinite(iy) and math.isfinite(iu)]
    if not areas:
        return None
    kps = [iy / iu for iy, iu in areas if iu]
    info = {
        "method": "Kp at the corners of the switching levels the brackets allow",
        "range": [min(kps), max(kps)] if kps else None,
    }
    r_lo = max(0.0, kp - min(kps)) if kps else math.inf
    r_hi = max(0.0, max(kps) - kp) if kps else math.inf
    return info, (r_lo, r_hi), (min(a[1] for a in areas), max(a[1] for a in areas))


def _fits_to_noise(cand: ModelFit, nz: NoiseLevel) -> bool:
    """The model fits the samples of y to within their noise (rms residual below 1 % of y's
    rms, or twice the noise and rounding): its curve may stand for y between the samples, and
    the switch instants it fitted for the relay's."""
    if cand.structure not in ("fopdt", "sopdt"):
        return False
    q = cand.fit_quality or {}
    rms, nrmse = q.get("rms"), q.get("nrmse")
    if rms is None or not nrmse:
        return False
    scale = rms / nrmse
    # rounding of the stored y is noise to a fit (a noise that is not finite counts as none)
    noise = math.hypot(finite_or_none(nz.std) or 0.0, finite_or_none(nz.rounding_std) or 0.0)
    return bool(rms <= max(0.01 * scale, 2.0 * noise))


def _same_levels(a: RelayTest, b: RelayTest) -> bool:
    tol = 0.02 * (a.u_high - a.u_low)
    return abs(a.u_high - b.u_high) <= tol and abs(a.u_low - b.u_low) <= tol


def _kp_needs_baseline(window: TestWindow) -> Warning_:
    """``kp-needs-baseline``: the test has no baseline, so ``Kp`` is null; what would give it."""
    t = window.test
    return Warning_(
        "kp-needs-baseline",
        "Kp is null: the area ratio (Eq. 20) and the paper's models (Eqs. 28-33) need the "
        "plant's rest point (u0, y0), and the log has no steady stretch before the test, no "
        "setpoint that is one, and no --y0. Ku, Pu, a, the harmonics and the exact ultimate "
        "point need none and are given. To get Kp: --y0 VALUE (with --u0, default "
        f"{t.u0:g}), --y0-from COLUMN (an ambient signal: what y settles to with u = 0, a "
        "heater's room temperature), or a log with a steady stretch before or after the test",
    )


def _kp_sign(kp: Any, test: RelayTest) -> tuple[Any, Warning_] | None:
    """``Kp`` made null with a ``kp-sign`` warning when its interval lies wholly on the side
    the relay's action rules out (``y`` rises when ``u`` rises: a positive gain, and the
    reverse); None when it agrees (or is null).  A gain of the wrong sign is a wrong baseline
    (a setpoint or an assumed ``u0`` that is not the plant's rest point), never the plant."""
    v = kp.value
    if not math.isfinite(v) or v * test.action >= 0:
        return None
    ci = kp.ci95
    if ci is not None and all(math.isfinite(c) for c in ci) and ci[0] <= 0 <= ci[1]:
        return None
    want = "positive" if test.action > 0 else "negative"
    moves = "rises" if test.action > 0 else "falls"
    warn = Warning_(
        "kp-sign",
        f"the area-ratio Kp came out {v:.4g}, but y {moves} when u rises (the relay's action), "
        f"so the gain is {want}: the baseline (u0 {test.u0:g}, y0 {test.y0:g}, from "
        f"{test.baseline_source}) is not the plant's rest point; Kp is left null (give --u0 "
        "and --y0, or --y0-from an ambient signal)",
    )
    method = f"not given: the area ratio {v:.4g} has the sign the relay's action rules out"
    return replace(kp, value=math.nan, ci95=None, stderr=None, method=method), warn


def _test_result(
    window: TestWindow,
    pv: _est.PeriodValues,
    ref: _est.KpReference,
    base: _est.KpReference,
    fit_instants: bool = True,
    joint_covariance: Any = None,
    warm_starts: Any = None,
    redo: Callable[[ModelFit, NoiseLevel], bool] | None = None,
) -> TestAnalysis:
    """One pass of the stages over a test window: estimate, diagnose, the paper's models,
    identify (each entered once, with the window).  ``redo``: whether a second analysis
    follows a best-scoring model (with the diagnosed noise; identify's ``provisional``)."""
    test = window.test
    est = _est.estimate(window, pv, ref, base)
    diag = _quality.diagnose(window, est)
    values = dict(est.values)
    values.update(diag.estimates)
    est = replace(est, values=values)
    warnings = list(test.warnings) + list(diag.warnings)
    unit_warning = _screen.period_unit_warning(values["Pu"].value)
    if unit_warning is not None:
        warnings.append(unit_warning)
    # (reconstructed instants widen Kp's interval first: checked after that, in _analysed)
    sign = _kp_sign(values["Kp"], test) if test.switch_source == "logged" else None
    if sign is not None:
        values["Kp"], warn = sign
        warnings.append(warn)
        est = replace(est, values=values)
    if not test.has_baseline:
        warnings.append(_kp_needs_baseline(window))
    kp, ku, wu = values["Kp"].value, values["Ku"].value, values["wu"].value
    d_obs = values["D_observed"].value
    gain_unit = values["Kp"].unit
    models: list[ModelFit] = []
    builders: tuple[Callable[[], ModelFit], ...] = (
        lambda: _fit.fopdt_atv(kp, ku, wu, D_observed=d_obs, gain_unit=gain_unit),
        lambda: _fit.sopdt_atv(kp, ku, wu, d_obs, gain_unit=gain_unit),
    )
    # the paper's models (Eqs. 28-33) need Kp: without one they are not built (said by the
    # warning that tells why Kp is null)
    for build in builders if math.isfinite(kp) or test.kind == "ideal" else ():
        try:
            models.append(build())
        except FitError as err:
            warnings.append(Warning_("fit-failed", str(err)))
    if not math.isfinite(values["Kp_df"].value) and test.has_baseline:
        warnings.append(Warning_("kp-df-undefined", "Eq. 18 is undefined for this test"))
    ident = _identify.identify(
        window,
        est,
        _identify.IdentifyOptions(
            fit_instants=fit_instants,
            joint_covariance=joint_covariance,
            warm_starts=warm_starts,
            provisional=(lambda c: redo(c, diag.noise)) if redo is not None else None,
        ),
    )
    models.extend(ident.models)
    warnings.extend(ident.warnings)
    needed = _est.periods_needed(values, test, ref, pv)
    return TestAnalysis(window, est, diag, ident, tuple(models), tuple(warnings), needed)
