"""The pipeline: Recording -> relay tests -> estimates -> models -> Report.

This module reads, screens and segments the recording, analyses its tests (over a pool of
processes with ``jobs > 1``) and builds the report.  Its parts: :mod:`.options`
(:class:`AnalysisOptions`), :mod:`.one_test` (one test's analysis: the passes of the stages
over its window), :mod:`.kp` (``Kp``'s interval from the switch instants, its sign and
baseline warnings) and :mod:`.late_switches` (the evidence of switches logged late).
"""

from __future__ import annotations

import os
from dataclasses import asdict, replace
from typing import Any

import numpy as np

from .. import estimate as _est
from .. import quality as _quality
from .. import sampling as _sampling
from .. import screen as _screen
from .._stages import SILENT, Stages
from ..errors import AnalysisError, ConfigError
from ..io import ReadOptions, file_sha256
from ..io import read as _read
from ..records import Recording, RelayTest
from ..report import Report, build_report, test_entry
from ..segment import Segmentation, relay_stretches, segment
from .late_switches import _late_switches
from .one_test import SCAN_HINT_WIDTH as SCAN_HINT_WIDTH
from .one_test import _analysed, _scan_time_hint
from .options import AnalysisOptions

__all__ = ["AnalysisOptions", "analyze", "analyze_file", "read_and_analyze"]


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
    from ..report.tune import with_ranges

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
        from .._words import count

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
    from .._store import is_url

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
        from .._pool import one_blas_thread_here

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
    from .._pool import FIT_MODULES, preload, worker_init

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
