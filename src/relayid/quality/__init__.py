"""Data-quality diagnostics of a relay test: noise, drift and load steps, baseline
sensitivity, clipping, quantisation, asymmetry, settling.

Each check returns report fields and :class:`~relayid.records.Warning_` records with stable
codes; none of them changes the estimates except the drift-corrected ``Kp``, which is reported
beside the uncorrected one.

The modules: :mod:`.noise` (the noise of ``y``), :mod:`.disturbance` (drift and load steps,
the drift-corrected ``Kp``), :mod:`.checks` (the warnings of the signals: saturation,
sampling, settling, clipping and quantisation) and :mod:`.diagnosis` (the stage and its
record).
"""

from __future__ import annotations

from .checks import PERCENT_UNITS, sampling_warnings, saturation, u_limits
from .diagnosis import MIN_GOOD_PERIODS, Diagnosis, diagnose
from .disturbance import drift, drift_corrected_kp
from .noise import noise_level

__all__ = [
    "Diagnosis",
    "MIN_GOOD_PERIODS",
    "diagnose",
    "noise_level",
    "drift",
    # and the names the pipeline and the report use
    "drift_corrected_kp",
    "PERCENT_UNITS",
    "u_limits",
    "saturation",
    "sampling_warnings",
]
