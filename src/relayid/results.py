"""Typed records of what the analysis of one relay test found: the parts of a report's
``tests[]`` entry past the estimates.

The identify stage returns them (:class:`relayid.identify.Identification`); a report read back
gives the same records (``Report.test(i).recommended``, ``.trust``, ``.ultimate``, ...).  Only
:mod:`relayid.report` turns them into JSON and back.  Units: times in seconds, frequencies in
rad/s, ``Kp`` in units of y per unit of u, ``Ku`` in units of u per unit of y.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "unstable_note",
    "BaselineSensitivity",
    "ComplexPoint",
    "Correction",
    "Drift",
    "NoiseLevel",
    "Oscillation",
    "PaperCheck",
    "PeriodBounds",
    "Recommendation",
    "RelaySettings",
    "Replay",
    "ReportSource",
    "ResponsePoint",
    "TestSpan",
    "Trust",
    "TrustCheck",
    "Tuning",
    "TuningSetting",
    "UltimatePoint",
]


@dataclass(frozen=True)
class ReportSource:
    """The recording a report was made from: its path, format, SHA-256, the source's names
    of the roles ``u``, ``y``, ``sp`` (None: not read), its epoch (ISO 8601; None: relative
    time), the samples read of each role and the zone its times are shown in (``timezone``:
    an IANA name, an offset such as ``+01:00`` or ``UTC``; None without an epoch)."""

    path: str | None
    format: str | None
    sha256: str | None = None
    signals: Mapping[str, str | None] = field(default_factory=dict)
    epoch: str | None = None
    samples: Mapping[str, int] = field(default_factory=dict)
    timezone: str | None = None


class ComplexPoint:
    """Magnitude and phase of a point ``G`` of a frequency response (a mixin)."""

    G: complex

    @property
    def mag(self) -> float:
        return abs(self.G)

    @property
    def phase_deg(self) -> float:
        return math.degrees(math.atan2(self.G.imag, self.G.real))


@dataclass(frozen=True)
class ResponsePoint(ComplexPoint):
    """A measured point of the frequency response: ``G(j w)`` [y/u] at harmonic ``k`` of the
    cycle, ``w`` [rad/s], its standard error (complex modulus, None: undefined) and the
    relative bound of the interpolation error of a coarse log (0: negligible)."""

    k: int
    w: float
    G: complex
    stderr: float | None = None
    interpolation_error: float = 0.0


@dataclass(frozen=True)
class TestSpan:
    """Where a test lies in its recording: ``start_s``/``end_s`` [s from the recording's
    start] and, with an epoch, the absolute times (ISO 8601; None without one)."""

    __test__ = False  # (not a pytest test class)

    start_s: float
    end_s: float
    start_time: str | None = None
    end_time: str | None = None


@dataclass(frozen=True)
class RelaySettings:
    """The relay the segmenter found: amplitude ``h`` [u], input bias ``delta_i`` [u], output
    bias ``delta_o`` [u], ``hysteresis`` [y], the operating point ``u0`` [u] / ``y0`` [y], the
    levels ``u_high``/``u_low`` [u], ``action`` ("reverse" or "direct"), the baseline's source
    and span [s] (None: none) and the baseline's noise ``noise_std`` [y]."""

    kind: str
    h: float
    u0: float
    y0: float
    u_high: float
    u_low: float
    action: str
    delta_i: float = 0.0
    delta_o: float = 0.0
    hysteresis: float = 0.0
    baseline_source: str | None = None
    baseline_span_s: tuple[float, float] | None = None
    noise_std: float | None = None


@dataclass(frozen=True)
class PeriodBounds:
    """The test's settled whole periods: ``bounds_s`` [s] ``(start, end)`` of each, their
    ``indices`` in the test, ``starts_on`` ("rising" or "falling"), the rejected stretches
    (``(index, start_s, end_s, reason)``) and the switch instants of u [s]."""

    count: int
    bounds_s: tuple[tuple[float, float], ...]
    indices: tuple[int, ...] = ()
    starts_on: str | None = None
    rejected: tuple[tuple[int, float, float, str], ...] = ()
    switches_up_s: tuple[float, ...] = ()
    switches_down_s: tuple[float, ...] = ()


@dataclass(frozen=True)
class Oscillation:
    """A limit cycle: ``period`` [s], ``amplitude`` [y] (half the peak-to-peak of y) and
    ``duty`` (the fraction of the period u is high).  As relative errors, dimensionless and
    None where the measured value is 0."""

    period: float | None
    amplitude: float | None
    duty: float | None


@dataclass(frozen=True)
class Replay:
    """The relay test re-simulated on a model: the measured and replayed limit cycles, their
    relative errors (replayed/measured - 1) and the scan ``scan_time_s`` [s] replayed at."""

    measured: Oscillation
    replayed: Oscillation
    rel_error: Oscillation
    scan_time_s: float
    #: how the replay's scan was obtained: "given" (``--scan-time``); "grid" (an archive's
    #: time grid) or "log interval" (u logged at the scan), "... / 2", "... / 4" or "fine"
    #: (500 relay actions a period), whichever replays closest (the log's scan may be a
    #: multiple of the relay's); "unknown" (500 actions a period); None: not said (a report of
    #: an older relayid)
    scan_source: str | None = None
    #: what was compared: "settled cycle" (the last half of the replay, which settled within
    #: the test's length or 30 periods) or "logged periods" (a test too short for that: the
    #: replay from the step into the test against the log's own periods and switch instants)
    compared: str | None = None
    n_periods: int | None = None  # the logged periods compared
    #: the largest distance of a replayed switch instant from the logged one, as a fraction of
    #: the mean period ("logged periods" only)
    switch_rel_error: float | None = None
    #: the relative standard deviation the test's noise leaves the measured amplitude (the
    #: half peak-to-peak of noisy samples, a mean over the test's periods); None: no noise
    amplitude_rel_sd: float | None = None

    def amplitude_tolerance(self, tol: float, cap: float) -> float:
        """The amplitude's tolerance: ``tol``, or 1.96 of ``amplitude_rel_sd`` where that is
        wider, at most ``cap * tol``."""
        sd = self.amplitude_rel_sd or 0.0
        return max(tol, min(cap * tol, 1.96 * sd))

    def passes(self, tol: float, cap: float) -> bool:
        """The period and (comparing the logged periods) the switch instants within ``tol``,
        the amplitude within :meth:`amplitude_tolerance`."""
        if self.worst_rel_error() is None:
            return False
        amp = self.rel_error.amplitude
        return all(
            v is None or abs(v) <= t
            for v, t in (
                (self.rel_error.period, tol),
                (self.switch_rel_error, tol),
                (amp, self.amplitude_tolerance(tol, cap)),
            )
        )

    def worst_rel_error(self) -> float | None:
        """The largest relative error of the period, the amplitude and (comparing the logged
        periods) the switch instants (None: none)."""
        vals = (self.rel_error.period, self.rel_error.amplitude, self.switch_rel_error)
        errs = [abs(v) for v in vals if v is not None]
        return max(errs) if errs else None


@dataclass(frozen=True)
class TrustCheck:
    """relayid's own checks of one candidate model: its replay (``replay_ok``, the worst
    relative error of period and amplitude) and its response at the measured fundamental
    (harmonic ``fundamental_k``, ``|G_measured / G_model - 1|``); trusted when both pass;
    ``reason`` says why not ("passes" when trusted)."""

    structure: str
    method: str
    trusted: bool
    reason: str
    replay_ok: bool = False
    replay_worst_rel_error: float | None = None
    replay_checked: bool = False  # False: no replay to compare (its error is then absent)
    fundamental_ok: bool = False
    fundamental_k: int | None = None
    fundamental_rel_error: float | None = None
    #: the tolerances the evidence widened (None: ``trust_tolerance``): the measured
    #: fundamental's 95 % radius, the noise's spread of the measured amplitude
    fundamental_tolerance: float | None = None
    replay_amplitude_tolerance: float | None = None
    #: the model's steady-state gain against the area-ratio ``Kp`` (Eq. 20), the biased
    #: relay's point at w = 0: ``|Kp_model / Kp - 1|`` and its tolerance (None: not checked,
    #: no measured Kp with an interval, or an integrating model)
    gain_ok: bool | None = None
    gain_rel_error: float | None = None
    gain_tolerance: float | None = None


@dataclass(frozen=True)
class Trust:
    """Whether a model is recommended (``trusted``), the criteria, every candidate's checks in
    the order they were offered, and without a recommendation the ``reason``."""

    trusted: bool
    criteria: str
    candidates: tuple[TrustCheck, ...] = ()
    reason: str | None = None


@dataclass(frozen=True)
class PaperCheck:
    """The atv FOPDT's calculated dead time (the paper's Eq. 30) against the observed one
    [s]: their ``ratio`` and whether they agree within 20 % (``consistent``); ``error`` when
    the atv model could not be made."""

    method: str
    D_calculated_s: float | None = None
    D_observed_s: float | None = None
    ratio: float | None = None
    consistent: bool | None = None
    error: str | None = None


@dataclass(frozen=True)
class Recommendation:
    """The recommended model: its structure, fit method, parameters (``units`` by name), why
    it was chosen (``reason``, ``criterion`` and the output-error fits' ``scores``) and the
    paper's dead-time check."""

    structure: str
    method: str
    params: Mapping[str, float | None]
    units: Mapping[str, str]
    reason: str
    criterion: str = "BIC"
    scores: Mapping[str, float | None] = field(default_factory=dict)
    paper_check: PaperCheck | None = None


@dataclass(frozen=True)
class Correction:
    """The measured/model ratio at harmonic ``k`` a model's crossover was corrected by:
    magnitude ratio and phase [deg]."""

    k: int
    mag_ratio: float
    phase_deg: float


@dataclass(frozen=True)
class UltimatePoint:
    """The ultimate point: ``Ku`` [u/y], ``wu`` [rad/s] and how it was found (``method``);
    from a model, the model's own crossover (``model_Ku``, ``model_wu``), the ``correction``
    by a measured harmonic, and the delta-method standard errors and 95 % intervals."""

    Ku: float
    wu: float
    method: str
    model_Ku: float | None = None
    model_wu: float | None = None
    correction: Correction | None = None
    uncertainty: str | None = None
    Ku_stderr: float | None = None
    Ku_ci95: tuple[float, float] | None = None
    wu_stderr: float | None = None
    wu_ci95: tuple[float, float] | None = None

    @property
    def Pu_s(self) -> float:
        """The ultimate period [s]."""
        return 2 * math.pi / self.wu if self.wu else math.nan

    @property
    def from_model(self) -> bool:
        """The point is a model's crossover (not interpolated between measured harmonics)."""
        return self.model_Ku is not None


@dataclass(frozen=True)
class TuningSetting:
    """One rule's PID settings ``Kc`` [u/y], ``Ti_s``, ``Td_s`` [s] (from the ``"model"`` or
    the ``"ultimate"`` point) and the margins they give on the recommended model (None
    without one): gain margin, phase margin [deg], ``Ms``, crossover and -180 degree
    frequencies [rad/s]; ``Kc_pct`` [%/%] with the PV and OP ranges (None without)."""

    rule: str
    controller: str
    source: str
    Kc: float
    Ti_s: float | None
    Td_s: float | None
    gain_margin: float | None = None
    phase_margin_deg: float | None = None
    Ms: float | None = None
    wc_rad_s: float | None = None
    w180_rad_s: float | None = None
    stable: bool | None = None
    note: str = ""
    Kc_pct: float | None = None


@dataclass(frozen=True)
class Tuning:
    """The tuning table: the model it rests on (``(structure, method)``, None without a
    trusted one), the ultimate point's source, the controller form (``form_name``: the ideal,
    ISA standard form) and its rows, the PV and OP ranges of ``Kc_pct`` (None: not given)."""

    model: tuple[str, str] | None
    ultimate_point: str | None
    settings: tuple[TuningSetting, ...]
    form: str = "Kc (1 + 1/(Ti s) + Td s/(1 + Td s/N)), parallel, N = 10"
    derivative_filter_N: float = 10.0
    #: the form's name: ``form``'s word "parallel" (kept for old readers) means this one
    form_name: str = "ideal"
    pv_range: tuple[float, float] | None = None
    op_range: tuple[float, float] | None = None
    op_range_source: str | None = None


@dataclass(frozen=True)
class NoiseLevel:
    """The measurement noise of y: its standard deviation ``std`` [y], where it was measured
    (``"baseline"`` or ``"residual"``: inside the test), the noise-to-signal ratio ``std / a``
    (None: no amplitude) and, when y moves in steps of ``q``, their ``rounding_std =
    q/sqrt(12)`` [y].  Both estimates [y]: ``baseline_std`` (None: no baseline) and
    ``in_test_std`` (the residual about a locally smooth waveform inside the test, rounding
    taken out; None: not measured); ``synchronous_std`` [y] the residual about the
    period-synchronous mean waveform (None: not measured); ``amplitude_bias`` the upward bias of
    the peak-to-peak ``a`` that noise of ``std`` causes, as a fraction of the noise-free ``a``
    (None: not measured)."""

    std: float
    source: str
    noise_to_signal: float | None
    rounding_std: float | None = None
    baseline_std: float | None = None
    in_test_std: float | None = None
    synchronous_std: float | None = None
    amplitude_bias: float | None = None


@dataclass(frozen=True)
class Drift:
    """A trend or step of a disturbance of y across the settled periods: the slope
    ``rate_per_s`` [y/s] with its standard error, its effect ``over_test`` [y], its
    t-statistic, and ``kind`` (``"linear"``, ``"step"`` or None: neither is significant).  A
    step: where (``step_at_s`` [s]) and how large (``step`` [y]).  A linear drift: its start
    ``start_s`` [s], and the least-squares slope and standard error the corrected ``Kp``'s
    refinement replaced (``*_least_squares``)."""

    rate_per_s: float
    stderr_per_s: float
    over_test: float
    t_statistic: float
    kind: str | None = None
    step_at_s: float | None = None
    step: float | None = None
    start_s: float | None = None
    rate_per_s_least_squares: float | None = None
    stderr_per_s_least_squares: float | None = None


@dataclass(frozen=True)
class BaselineSensitivity:
    """How the area-ratio ``Kp`` moves with the baseline: ``dKp_dy0`` [1/u] and ``dKp_du0``
    [y/u^2], the standard errors of the baseline ``y0`` [y] and ``u0`` [u], and which
    reference ``Kp`` is taken against."""

    dKp_dy0: float
    dKp_du0: float
    y0_stderr: float
    u0_stderr: float
    reference: str


def unstable_note(row: Mapping[str, Any]) -> str | None:
    """Why a tuning row is marked, None when it is not: ``stable`` false, the setting makes
    the loop unstable on the recommended model (its gain and phase margins said).  ``row``: a
    setting's JSON form (``tests[].tuning.settings[]``) or a ``tuning_frame`` record."""
    st = row.get("stable")
    if st is None or bool(st):  # (NaN, a frame's missing value, is truthy: not marked)
        return None
    said = []
    gm, pm = row.get("gain_margin"), row.get("phase_margin_deg")
    if isinstance(gm, (int, float)) and math.isfinite(gm):
        said.append(f"gain margin {gm:.3g}")
    if isinstance(pm, (int, float)) and math.isfinite(pm):
        said.append(f"phase margin {pm:.3g} deg")
    return "UNSTABLE on the recommended model" + (f" ({', '.join(said)})" if said else "")
