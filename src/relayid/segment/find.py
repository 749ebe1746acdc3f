"""Every relay test of a recording (:func:`segment`, :func:`find_relay_tests`): the relay-like
runs of ``u``, numbered in time order, each split into its phases (levels, then switching
levels of ``e``) and analysed, or listed as rejected with the reason."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from .. import sampling as _sampling
from ..errors import InsufficientPeriodsError, NoRelayTestError
from ..records import Recording, RejectedTest, RelayTest, Warning_
from .baseline import _baseline, _steady_lead
from .levels import _level_phases, _Phase
from .options import SegmentOptions
from .phase import _analyse_phase
from .runs import _multi_level_error, _no_relay_message, _relay_runs, _Run, _sample_step
from .switches import _check_relay_signature, _mode
from .thresholds import _threshold_phases


def find_relay_tests(
    rec: Recording,
    options: SegmentOptions | None = None,
    sampling: _sampling.Sampling | None = None,
) -> list[RelayTest]:
    """Find every relay test in ``rec`` and split each into its phases (:func:`segment`,
    without the stretches it rejected).

    A phase is a stretch of constant relay settings: a change of the relay levels (an output
    bias applied) or of the switching levels of ``e`` (an input bias applied) starts a new one,
    as in the paper's two-step procedure (ideal, output-biased, then input-biased relay).  All
    phases share the baseline measured before the test.

    ``sampling``: the recording's :func:`relayid.sampling.describe` when the caller has it.

    Returns
    -------
    list of RelayTest
        One entry per phase with enough settled periods, in time order, every test's
        (``test_index``).  A phase too short to analyse is left out with a ``phase-skipped``
        warning on its neighbour.

    Raises
    ------
    NoRelayTestError
        ``u`` holds no sustained two-level oscillation that switches at a fixed level of ``y``.
    InsufficientPeriodsError
        A test was found but no phase has ``min_settled_periods`` whole, settled periods.
    """
    return segment(rec, options, sampling).tests


@dataclass(frozen=True)
class Segmentation:
    """Every relay test of a recording: the phases analysed, and the stretches that were not."""

    tests: list[RelayTest]  # every analysable phase of every test, in time order
    rejected: list[RejectedTest]  # relay-like stretches not analysed, with the reason
    found: int  # stretches of relay-like activity (analysed or not)


def segment(
    rec: Recording,
    options: SegmentOptions | None = None,
    sampling: _sampling.Sampling | None = None,
    numbering: Sequence[tuple[float, float]] | None = None,
) -> Segmentation:
    """Find every relay test in ``rec``, in time order (see :func:`find_relay_tests`).

    Each stretch of relay-like activity -- ``u`` jumping back and forth, at least three
    times, between two levels -- is a test; the tests are numbered in time order
    (``RelayTest.test_index``) and each is split into its phases.  A stretch that cannot be
    analysed (too short, never settled, ...) is listed in ``rejected`` with the reason.  The
    baseline of a test is looked for only after the previous test (the second half of the time
    between them), never in its oscillation.  ``numbering``: the :func:`relay_stretches` of the
    whole recording when ``rec`` is a window of it, so that a test keeps its index.

    Raises
    ------
    NoRelayTestError, InsufficientPeriodsError
        No test can be analysed: the error of the longest stretch.
    """
    opts = options or SegmentOptions()
    path = rec.source.path
    u = rec.u
    whole = sampling or _sampling.describe(rec, scan_time=opts.scan_time)
    su = whole.signals.get("u")
    # the grid of u's timestamps: the recording's description has it already
    step = (su.grid_s or 0.0) if su is not None else _sample_step(u)
    runs = _relay_runs(u, path, step)
    if not runs:
        raise NoRelayTestError(_no_relay_message(u, path))
    longest = max(range(len(runs)), key=lambda k: runs[k].idx.size)
    tests: list[RelayTest] = []
    rejected: list[RejectedTest] = []
    errors: dict[int, Exception] = {}

    def index_of(k: int, t0: float, t1: float) -> int:
        if not numbering:
            return k
        over = [i for i, (a, b) in enumerate(numbering) if a <= t1 and t0 <= b]
        return over[0] if over else k

    for k, run in enumerate(runs):
        t0, t1 = float(u.t[run.idx[0]]), float(u.t[run.last[-1]])
        prev_end = float(u.t[runs[k - 1].last[-1]]) if k else -np.inf
        not_before = 0.5 * (prev_end + t0) if k else -np.inf
        try:
            found = _tests_of_run(rec, run, opts, whole, not_before)
        except (InsufficientPeriodsError, NoRelayTestError) as err:
            errors[k] = err
            msg = str(err).removeprefix(f"{path}: ")
            rejected.append(RejectedTest(index_of(k, t0, t1), t0, t1, int(run.idx.size), msg))
            continue
        tests.extend(replace(t, test_index=index_of(k, t0, t1)) for t in found)
    if not tests:
        raise _multi_level_error(u, path) or errors[longest]
    return Segmentation(tests, rejected, len(numbering) if numbering else len(runs))


def _tests_of_run(
    rec: Recording,
    run: _Run,
    opts: SegmentOptions,
    whole: _sampling.Sampling,
    not_before: float,
) -> list[RelayTest]:
    """The phases of the relay test in one stretch of relay-like activity."""
    path = rec.source.path
    u, y = rec.u, rec.y
    if run.idx.size < 5:
        n = int(run.idx.size)
        raise InsufficientPeriodsError(
            f"{path}: u switches only {n} times between its two levels, the steps into and "
            "out of the test included: less than one whole period (two switches of one "
            "direction with one of the other between); a relay test needs at least five"
        )
    phases = _level_phases(u, run, path)
    phases[0] = first = _steady_lead(rec, phases[0])
    _check_relay_signature(path, y, first.up, first.down, first.start, first.end)
    pu_est = float(np.median(np.diff(first.up))) if first.up.size > 1 else first.end - first.start
    base = _baseline(rec, first, pu_est, opts, whole, not_before, after=phases[-1])
    split: list[_Phase] = []
    for ph in phases:
        split.extend(_threshold_phases(rec, ph, base, _mode(rec, ph, opts, whole)))
    tests: list[RelayTest] = []
    pending: list[Warning_] = []
    last_err: Exception | None = None
    for i, ph in enumerate(split):
        try:
            _check_relay_signature(path, y, ph.up, ph.down, ph.start, ph.end)
            # a test of one phase that is short is analysed provisionally; a short phase of a
            # two-step test is left out (its neighbours carry the test)
            test = _analyse_phase(
                rec, ph, base, opts, _mode(rec, ph, opts, whole), provisional=len(split) == 1
            )
        except (InsufficientPeriodsError, NoRelayTestError) as err:
            if len(split) == 1:
                raise
            last_err = err
            msg = str(err).removeprefix(f"{path}: ")
            pending.append(
                Warning_(
                    "phase-skipped",
                    f"relay phase {i + 1} of {len(split)} "
                    f"({ph.start:.4g}-{ph.end:.4g} s) left out: {msg}",
                )
            )
            continue
        if pending:
            test = replace(test, warnings=tuple(pending) + test.warnings)
            pending = []
        tests.append(test)
    if not tests:
        assert last_err is not None
        raise InsufficientPeriodsError(
            f"{path}: no relay phase has {opts.min_settled_periods} settled whole periods"
        ) from last_err
    if pending:
        tests[-1] = replace(tests[-1], warnings=tests[-1].warnings + tuple(pending))
    return tests
