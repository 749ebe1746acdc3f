"""Frozen records passed between the stages of the pipeline.

``read -> Recording -> segment -> RelayTest -> TestWindow -> estimate (Estimates) ->
diagnose (Diagnosis) -> identify (Identification) -> TestAnalysis -> Report``

The records of later stages are theirs (``Estimates`` in :mod:`relayid.estimate`, ``Diagnosis``
in :mod:`relayid.quality`, ``Identification`` in :mod:`relayid.identify`), and the record that
holds them, :class:`~relayid.analysis.TestAnalysis`, lies above those stages
(:mod:`relayid.analysis`): this module imports no stage.

Records are never mutated: a stage returns a new record.  Arrays inside them are made read-only.
Times are float64 seconds from the recording's epoch; each signal keeps its own timestamps.
"""

from __future__ import annotations

import datetime as _dt
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

__all__ = [
    "first_few",
    "handover",
    "parse_iso_time",
    "Warning_",
    "merge_warnings",
    "Signal",
    "SourceInfo",
    "Recording",
    "Period",
    "RejectedPeriod",
    "RelayTest",
    "NO_BASELINE",
    "TestWindow",
    "Estimate",
    "ModelFit",
]

SignalKind = Literal["step", "linear"]


def _frozen_array(a: Any) -> np.ndarray:
    """A read-only float64 array of ``a``.

    A read-only 1-D float64 array is taken as it is: a reader hands its arrays over with
    :func:`handover` instead of paying for a copy of millions of samples.  Anything else is
    copied, so that the caller's later changes cannot reach the record.
    """
    if (
        isinstance(a, np.ndarray)
        and a.dtype == np.float64
        and a.ndim == 1
        and not (a.flags.writeable)
    ):
        return a
    arr = np.array(a, dtype=np.float64, copy=True)
    arr.setflags(write=False)
    return arr


def parse_iso_time(text: str) -> _dt.datetime:
    """The tz-aware time of an ISO 8601 string (``Z`` for UTC; a time without a zone is UTC).

    Raises
    ------
    ValueError
        Not an ISO 8601 time.
    """
    at = _dt.datetime.fromisoformat(text.strip().replace("Z", "+00:00"))
    return at if at.tzinfo is not None else at.replace(tzinfo=_dt.timezone.utc)


def handover(a: Any) -> np.ndarray:
    """Make ``a`` a read-only float64 array for a :class:`Signal` without copying it when it
    already is float64 (the caller promises not to change it afterwards)."""
    arr = np.ascontiguousarray(a, dtype=np.float64)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Warning_:
    """A data problem that does not stop the analysis, with a stable machine-readable ``code``."""

    code: str
    message: str


def first_few(items: Sequence[str], sep: str = ", ", most: int = 3) -> str:
    """The first ``most`` of ``items`` joined by ``sep``, and how many more there are (a
    warning that names what it covers without listing a thousand row groups)."""
    more = f" and {len(items) - most} more" if len(items) > most else ""
    return sep.join(items[:most]) + more


def merge_warnings(warnings: Sequence[Warning_]) -> tuple[Warning_, ...]:
    """One warning per code, in the order the codes first appear: the distinct messages of a
    code joined by ``"; "`` (each names what it covers: ``"FOPDT (atv): ...; SOPDT (atv):
    ..."``, ``"u is logged ...; y is logged ..."``), a repeated message once.  (A test entry
    carried ``fit-failed`` five times, ``not-settled`` and ``coarse-sampling`` twice.)"""
    order: dict[str, list[str]] = {}
    for w in warnings:
        msgs = order.setdefault(w.code, [])
        if w.message not in msgs:
            msgs.append(w.message)
    return tuple(Warning_(code, "; ".join(msgs)) for code, msgs in order.items())


@dataclass(frozen=True)
class Signal:
    """One sampled signal on its own timestamps.

    Parameters
    ----------
    t : array [s]
        Sample times, seconds from the recording's epoch, non-decreasing.
    values : array [engineering units]
    name : str
        The name in the source (column, tag or ``/topic.field``).
    unit : str or None
    kind : ``"step"`` or ``"linear"``
        ``"step"``: the value is held from one sample to the next (controller outputs, relay
        levels); ``"linear"``: a measurement, linear between samples.
    """

    t: np.ndarray
    values: np.ndarray
    name: str
    unit: str | None = None
    kind: SignalKind = "linear"

    def __post_init__(self) -> None:
        t = _frozen_array(self.t)
        v = _frozen_array(self.values)
        if t.shape != v.shape or t.ndim != 1:
            raise ValueError(f"signal {self.name!r}: t and values must be 1-D of equal length")
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "values", v)

    def __len__(self) -> int:
        return int(self.t.size)

    def window(self, start: float, end: float) -> Signal:
        """The samples with ``start <= t <= end`` (a new Signal)."""
        i0, i1 = (
            np.searchsorted(self.t, [start, end], side="left")[0],
            np.searchsorted(self.t, end, side="right"),
        )
        return Signal(self.t[i0:i1], self.values[i0:i1], self.name, self.unit, self.kind)


@dataclass(frozen=True)
class SourceInfo:
    """Where a recording came from.

    ``pending_sha256``: a reader asked to defer the hash (``ReadOptions(defer_hash=True)``)
    leaves ``sha256`` None and the hash computing in a thread here; :meth:`resolved` joins it.
    """

    path: str
    format: str
    sha256: str | None = None
    names: Mapping[str, str] = field(default_factory=dict)  # role -> name in the source
    details: Mapping[str, Any] = field(default_factory=dict)  # reader-specific facts
    pending_sha256: Any = field(default=None, compare=False, repr=False)

    def resolved(self) -> SourceInfo:
        """This source with its SHA-256 (a deferred one joined; raises its ``ReaderError``)."""
        if self.sha256 is not None or self.pending_sha256 is None:
            return self
        return replace(self, sha256=self.pending_sha256.result(), pending_sha256=None)


@dataclass(frozen=True)
class Recording:
    """The signals of one recording, by role (``"u"``, ``"y"``, optionally ``"sp"``).

    ``epoch`` is the absolute time (tz-aware, UTC) of ``t = 0``, or None when the file only has
    relative times.  ``zone``: the zone its times are shown in and a time typed without a zone
    is read in (``--timezone``, else the zone of the file's own times: an IANA name or an offset
    such as ``+01:00``); None is UTC.
    """

    signals: Mapping[str, Signal]
    source: SourceInfo
    epoch: _dt.datetime | None = None
    warnings: tuple[Warning_, ...] = ()
    zone: str | None = None

    @property
    def u(self) -> Signal:
        return self.signals["u"]

    @property
    def y(self) -> Signal:
        return self.signals["y"]

    @property
    def sp(self) -> Signal | None:
        return self.signals.get("sp")

    @property
    def y_logged(self) -> Signal:
        """The samples of ``y`` as logged: ``y`` itself, unless ``y`` holds a denser curve
        through them (role ``"y_logged"``; see :func:`relayid.sampling.between_samples`)."""
        return self.signals.get("y_logged", self.signals["y"])

    def time_at(self, t: float) -> str | None:
        """ISO 8601 (UTC) of ``t`` seconds after the epoch, or None without an epoch."""
        if self.epoch is None:
            return None
        return (self.epoch + _dt.timedelta(seconds=float(t))).isoformat()

    def local_time_at(self, t: float) -> str | None:
        """``t`` seconds after the epoch as shown, in :attr:`zone` with the zone
        (``2026-03-01 09:01:00 +01:00``, ``... UTC``), or None without an epoch."""
        from ._zones import local_text

        return local_text(self.time_at(t), self.zone)

    def span(self) -> str:
        """Where the recording's samples lie: ``the recording runs from A to B (0-3600 s)``,
        the times in :attr:`zone` (the seconds alone without an epoch)."""
        from ._zones import span_text

        starts = [float(s.t[0]) for s in self.signals.values() if len(s)]
        ends = [float(s.t[-1]) for s in self.signals.values() if len(s)]
        if not starts:
            return "the recording holds no sample"
        a, b = min(starts), max(ends)
        return span_text(self.time_at(a), self.time_at(b), self.zone, a, b)

    def seconds_at(self, when: float | str) -> float:
        """``when`` in the recording's time base [s after the epoch]: a number is taken as
        such (the ``start_s``/``end_s`` of a report); a string as an ISO 8601 time (a time
        without a zone is in :attr:`zone`: ``--timezone``, else the file's zone, else UTC).

        Raises
        ------
        ValueError
            A string that is no ISO 8601 time, or a recording without an epoch.
        """
        if not isinstance(when, str):
            return float(when)
        try:
            return float(when)
        except ValueError:
            pass
        from ._zones import parse_local

        try:
            at = parse_local(when, self.zone)
        except ValueError:
            raise ValueError(
                f"{when!r} is neither a number of seconds nor an ISO 8601 time"
            ) from None
        if self.epoch is None:
            raise ValueError(f"{when!r}: the recording has relative times only; give seconds")
        return (at - self.epoch).total_seconds()

    def window(self, start: float | None, end: float | None) -> Recording:
        """The recording cut to ``start <= t <= end`` [s] (None: open)."""
        lo = -np.inf if start is None else float(start)
        hi = np.inf if end is None else float(end)
        return replace(self, signals={r: s.window(lo, hi) for r, s in self.signals.items()})


@dataclass(frozen=True)
class Period:
    """One complete oscillation period: rising switch of ``u`` to the next rising switch, or
    (a short test that has more of them) falling switch to the next falling switch."""

    index: int
    start: float  # [s]
    end: float  # [s]
    switch_down: float  # [s] the falling switch of the period (its start if it starts falling)
    switch_up: float | None = None  # [s] the rising switch inside a falling-to-falling period
    #: [y] amplitude of the fundamental of y over the period, as the segmenter measured it
    #: (None when the period was moved since, e.g. to reconstructed switch instants)
    a_fund: float | None = None

    @property
    def length(self) -> float:
        return self.end - self.start

    @property
    def rising_first(self) -> bool:
        """True for a rising-to-rising period."""
        return self.switch_up is None

    @property
    def duty(self) -> float:
        """The fraction of the period with ``u`` high."""
        high = (
            self.switch_down - self.start if self.switch_up is None else self.end - self.switch_up
        )
        return high / self.length

    def halves(self) -> tuple[tuple[float, float, bool], tuple[float, float, bool]]:
        """The period's two half-cycles in time order: ``(start, end, u_high)`` [s]."""
        if self.switch_up is None:
            return (self.start, self.switch_down, True), (self.switch_down, self.end, False)
        return (self.start, self.switch_up, False), (self.switch_up, self.end, True)


@dataclass(frozen=True)
class RejectedPeriod:
    """A period (or partial period) left out of the estimates, and why."""

    index: int
    start: float
    end: float
    reason: str


RelayKind = Literal["ideal", "input-biased", "output-biased", "input-and-output-biased"]


def relay_kind_of(input_biased: bool, output_biased: bool) -> RelayKind:
    """The name of a relay with (or without) an input and an output bias."""
    if input_biased:
        return "input-and-output-biased" if output_biased else "input-biased"
    return "output-biased" if output_biased else "ideal"


@dataclass(frozen=True)
class RejectedTest:
    """A stretch of relay-like activity (u jumping back and forth) that was not analysed."""

    index: int  # its index among the relay-like stretches of the recording (tests[].test)
    start: float  # [s] its first jump
    end: float  # [s] its last jump
    transitions: int  # jumps of u between the two levels
    reason: str
    start_time: str | None = None  # ISO 8601 of ``start`` (a report read back; None: no epoch)


#: ``RelayTest.baseline_source`` of a test without a baseline
NO_BASELINE = "none"


@dataclass(frozen=True)
class RelayTest:
    """One relay test (one phase of constant relay settings) found in a recording."""

    start: float  # [s] first switch away from the baseline
    end: float  # [s] last relay sample (u leaves the relay levels, or the data ends)
    u0: float
    y0: float
    # "pre-test" | "ambient (NAME)" | "setpoint" | "relay-center" | "off-level" | "user"
    # (or combined with "+user"), or "none": no baseline, y0 the oscillation's centre
    baseline_source: str
    baseline_span: tuple[float, float] | None  # [s] the steady segment used, if any
    u_high: float
    u_low: float
    h: float
    delta_o: float
    delta_i: float
    hysteresis: float
    action: int  # +1: e = sp - y (positive process gain); -1: e = y - sp
    kind: RelayKind
    switches_up: np.ndarray  # [s] rising switches of u
    switches_down: np.ndarray  # [s] falling switches of u
    periods: tuple[Period, ...]  # the settled periods used by the estimators
    rejected: tuple[RejectedPeriod, ...]
    warnings: tuple[Warning_, ...] = ()
    noise_std: float = 0.0  # [y units] standard deviation of y in the baseline
    # "logged": the switch instants are the logged ones; "reconstructed": u was stored coarser
    # than the relay acted and each instant is the crossing of the switching level by e
    switch_source: str = "logged"
    logged_up: np.ndarray = field(default_factory=lambda: np.zeros(0))  # [s] as logged
    logged_down: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sampling: Any = None  # relayid.sampling.Sampling of the test window
    switch_info: Mapping[str, Any] = field(default_factory=dict)  # how the instants were found
    noise_source: str = "baseline"  # how noise_std was obtained
    switch_geometry: Any = None  # relayid.switching.SwitchGeometry of reconstructed instants
    # [s] the logged time of the step into the test when the instants are reconstructed (the
    # step itself, ``start``, may then be placed earlier inside its log interval)
    logged_start: float | None = None
    # which relay test of the recording this phase belongs to (its index among the stretches
    # of relay-like activity, in time order: stable whatever is analysed or rejected)
    test_index: int = 0

    def __post_init__(self) -> None:
        for name in ("switches_up", "switches_down", "logged_up", "logged_down"):
            object.__setattr__(self, name, _frozen_array(getattr(self, name)))

    @property
    def has_baseline(self) -> bool:
        """Whether ``y0`` is the plant's rest point (from the user, an ambient signal, steady
        data or a setpoint); False: it is only the oscillation's centre, and ``Kp`` (which
        needs the rest point) is not computed."""
        return self.baseline_source != NO_BASELINE

    @property
    def starts_on(self) -> str:
        """``"rising"``, or ``"falling"`` when the periods run falling switch to falling switch
        (a short test that has more whole periods that way)."""
        return "rising" if all(p.rising_first for p in self.periods) else "falling"


@dataclass(frozen=True)
class Estimate:
    """An estimated quantity with its unit and (when known) uncertainty."""

    value: float
    unit: str
    method: str
    n_periods: int | None = None
    ci95: tuple[float, float] | None = None
    stderr: float | None = None
    # how reconstructed switch instants widened the interval (the area-ratio Kp of a coarse
    # log: relayid.analyze); None: they did not enter
    switch_instants: Mapping[str, Any] | None = None

    def n_periods_or(self, default: int) -> int:
        return self.n_periods if self.n_periods is not None else default


@dataclass(frozen=True)
class ModelFit:
    """A fitted process model (python-control's naming of the structures)."""

    structure: str  # "fopdt" | "sopdt" | ...
    method: str  # "atv" | ...
    params: Mapping[str, float]
    units: Mapping[str, str]
    stderr: Mapping[str, float] | None = None
    fit_quality: Mapping[str, Any] | None = None
    checks: Mapping[str, Any] | None = None
    ci95: Mapping[str, tuple[float, float]] | None = None
    # covariance of the parameters, in the order of ``params`` (None: not estimated)
    covariance: tuple[tuple[float, ...], ...] | None = None
    # [s] relay switch instants fitted with the model (reconstructed switches of a coarse log,
    # in the order of the fit's movable events); not part of the report
    instants: Any = None
    # the covariance of those instants, as an object with ``var(g)`` [s^2]: the variance of
    # ``g . instants`` (relayid.fit.InstantCovariance); not part of the report
    instants_cov: Any = None


@dataclass(frozen=True)
class TestWindow:
    """One relay test (phase) and the part of the recording its analysis reads: the input of
    every stage after segmentation (:func:`relayid.estimate.estimate`,
    :func:`relayid.quality.diagnose`, :func:`relayid.identify.identify`).

    ``recording`` is cut once (:func:`relayid.analyze.test_window`) from the test's baseline
    (or a lead as long as the test) to one test length after its end, its ``u`` carrying the
    switch instants the segmenter found (reconstructed on a coarse log): the stages cost in
    the window's samples, not the recording's.  ``u_limits`` [u units] is the actuator range
    the user gave (None: not given).
    """

    __test__ = False  # (not a pytest test class)

    recording: Recording
    test: RelayTest
    u_limits: tuple[float | None, float | None] = (None, None)
