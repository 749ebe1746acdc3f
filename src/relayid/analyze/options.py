"""The options of the analysis (:class:`AnalysisOptions`): the segmenter's, the limits and
the scan of ``u``, the window and the test to analyse, the PV and OP ranges of the tuning."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from ..errors import ConfigError
from ..segment import SegmentOptions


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
        from ..forms import check_range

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
