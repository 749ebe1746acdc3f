"""Find the relay test in a recording: window, baseline, relay levels, switches, periods.

The segmenter works on the controller output ``u`` first (a relay test is the stretch where
``u`` jumps back and forth between two levels), then on ``y`` (baseline, switching levels of the
error, settling of period and amplitude).

Steps (:func:`find_relay_tests`):

1. **Jumps of u.**  A relay switch is a jump of ``u`` larger than 30 % of the 8th-largest jump in
   the recording (a test of even a few periods has at least eight jumps of size ``2h``; normal
   operation moves ``u`` in small steps).  Consecutive jumps of alternating sign, none separated
   by more than eight times their median spacing, form a run; every run of at least three
   transitions is a relay test (numbered in time order), analysed or listed as rejected.
   Bursts of chatter, and a relay's switching on noise (holds far below the dominant hold of
   their level, :func:`_merge_noise_switching`), are merged into single transitions first.
2. **Levels.**  The value held after each rising (falling) jump gives the high (low) level;
   ``h = (u_high - u_low)/2``; the jump into the run from the baseline and the jump out of it are
   not relay switches.
3. **Baseline.**  ``--u0/--y0`` when given; otherwise the median of ``u`` and the mean of ``y``
   over the steady segment before the test (at most ten periods long), otherwise the setpoint
   for ``y0`` and the relay centre for ``u0`` (with a warning: then ``delta_o = 0`` is assumed).
4. **Switching levels of e.**  ``e = sp - y`` (or ``y0 - y``; sign flipped for a reverse-acting
   loop).  A digital relay switched between the previous scan and this one, so each switch
   brackets its threshold between two samples of ``e``; the thresholds are taken from the
   intersection of those brackets (their median when noise makes it empty).
   ``delta_i = (e_up + e_down)/2`` and ``hysteresis = (e_up - e_down)/2`` (the half-width).
5. **Periods.**  Rising switch to rising switch (a short test with more whole periods from
   falling switch to falling switch is cut that way).  Leading periods are rejected as
   start-up until two in a row have settled (length, half peak-to-peak amplitude and
   amplitude of the fundamental within three robust standard deviations of the median of the
   last half; the tolerance at least what the log resolves: 2.5 widths within which the
   period's end switches are known, a robust sd of a few periods not below the sampling's
   own spread); later clear outliers (five robust standard deviations) are rejected as
   disturbed; periods with a gap in the data are rejected; the part before the first switch
   the periods start on and after the last one are not whole periods.  Every rejected stretch
   keeps its reason.

The modules, in the order of the steps: :mod:`.options` (:class:`SegmentOptions`), :mod:`.runs`
(step 1), :mod:`.levels` (step 2), :mod:`.baseline` (step 3), :mod:`.switches` (step 4, and how
the log gives the switch instants), :mod:`.thresholds` (a phase split where the switching level
of ``e`` changes), :mod:`.periods` and :mod:`.settling` (step 5), :mod:`.phase` (the relay test
of one phase) and :mod:`.find` (every test of a recording).
"""

from __future__ import annotations

from .baseline import POST_TEST_PERIODS, STEADY_LEAD_DRIFT, off_on, post_test_y0
from .find import Segmentation, find_relay_tests, segment
from .levels import HOLD_ENDS_TEST
from .options import MIN_SETTLED_PERIODS, SegmentOptions
from .periods import fundamental_amplitude, fundamental_amplitudes
from .phase import relay_kind, with_instants
from .runs import CHATTER_SAMPLES, MIN_RELAY_TRANSITIONS, NOISE_HOLD_FRACTION, relay_stretches
from .switches import COARSE_SAMPLES_PER_PERIOD

__all__ = [
    "SegmentOptions",
    "Segmentation",
    "segment",
    "relay_stretches",
    "find_relay_tests",
    "relay_kind",
    "with_instants",
    # and the names the estimate stage and the docs use
    "fundamental_amplitude",
    "fundamental_amplitudes",
    "post_test_y0",
    "off_on",
    "MIN_SETTLED_PERIODS",
    "MIN_RELAY_TRANSITIONS",
    "CHATTER_SAMPLES",
    "NOISE_HOLD_FRACTION",
    "HOLD_ENDS_TEST",
    "STEADY_LEAD_DRIFT",
    "POST_TEST_PERIODS",
    "COARSE_SAMPLES_PER_PERIOD",
]
