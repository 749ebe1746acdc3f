"""The segmenter's options (:class:`SegmentOptions`): the user's baseline, the settling
tolerance, the baseline's length, the gap rule, the scan."""

from __future__ import annotations

from dataclasses import dataclass

MIN_SETTLED_PERIODS = 2


@dataclass(frozen=True)
class SegmentOptions:
    """Options of the segmenter.

    Parameters
    ----------
    u0, y0 : float or None
        Baseline given by the user (overrides the pre-test segment).
    settle_tolerance : float
        Relative tolerance of period length and amplitude for a period to count as settled.
    baseline_periods : float
        How many (median) periods of pre-test data to use for the baseline at most.
    gap_factor : float
        A gap between samples longer than this many median sample intervals invalidates the
        period that holds it (for a compressed ``y``, an interval longer than half a period:
        no straight line follows the oscillation through a turn).
    scan_time : float or None [s]
        The controller's scan, when known.  Without it the scan is inferred where the
        timestamps tell it (:mod:`relayid.sampling`).
    force_reconstruct : bool
        Reconstruct the switch instants of a regular ``u`` from ``y`` even when its interval
        could be the scan (set by the analysis when the logged switches prove late).
    """

    u0: float | None = None
    y0: float | None = None
    settle_tolerance: float = 0.005
    baseline_periods: float = 10.0
    gap_factor: float = 5.0
    min_settled_periods: int = MIN_SETTLED_PERIODS
    scan_time: float | None = None
    force_reconstruct: bool = False
