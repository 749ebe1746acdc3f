"""The JSON form of the result records (:mod:`relayid.results`, and the estimates, models and
warnings of :mod:`relayid.records`), both ways: ``*_json`` writes a record as the schema's
object, ``*_of`` reads one back from a parsed report.  Non-finite numbers are written as
null; a null read back is None.  The readers take reports of any ``relayid.report/``
version (later versions only add keys: unknown keys are ignored, absent optional ones are
None).

The modules: :mod:`.writing` (the ``*_json`` writers) and :mod:`.reading` (the ``*_of``
readers)."""

from __future__ import annotations

from .reading import baseline_sensitivity_of as baseline_sensitivity_of
from .reading import drift_of as drift_of
from .reading import estimate_of as estimate_of
from .reading import fit_of as fit_of
from .reading import noise_of as noise_of
from .reading import periods_of as periods_of
from .reading import recommendation_of as recommendation_of
from .reading import rejected_test_of as rejected_test_of
from .reading import relay_of as relay_of
from .reading import replay_of as replay_of
from .reading import response_point_of as response_point_of
from .reading import source_of as source_of
from .reading import span_of as span_of
from .reading import trust_of as trust_of
from .reading import tuning_of as tuning_of
from .reading import ultimate_of as ultimate_of
from .reading import warning_of as warning_of
from .writing import _setting_json as _setting_json
from .writing import baseline_sensitivity_json as baseline_sensitivity_json
from .writing import diagnosis_json as diagnosis_json
from .writing import drift_json as drift_json
from .writing import estimate_json as estimate_json
from .writing import fit_json as fit_json
from .writing import frequency_point_json as frequency_point_json
from .writing import harmonics_json as harmonics_json
from .writing import identification_json as identification_json
from .writing import noise_json as noise_json
from .writing import oscillation_json as oscillation_json
from .writing import paper_check_json as paper_check_json
from .writing import recommendation_json as recommendation_json
from .writing import rejected_period_json as rejected_period_json
from .writing import rejected_test_json as rejected_test_json
from .writing import replay_json as replay_json
from .writing import sampling_json as sampling_json
from .writing import signal_sampling_json as signal_sampling_json
from .writing import trust_check_json as trust_check_json
from .writing import trust_json as trust_json
from .writing import tuning_json as tuning_json
from .writing import ultimate_json as ultimate_json
from .writing import warning_json as warning_json

__all__ = [
    "baseline_sensitivity_json",
    "baseline_sensitivity_of",
    "diagnosis_json",
    "drift_json",
    "drift_of",
    "estimate_json",
    "estimate_of",
    "fit_json",
    "fit_of",
    "frequency_point_json",
    "harmonics_json",
    "identification_json",
    "noise_json",
    "noise_of",
    "oscillation_json",
    "paper_check_json",
    "periods_of",
    "recommendation_json",
    "recommendation_of",
    "rejected_period_json",
    "rejected_test_json",
    "rejected_test_of",
    "relay_of",
    "replay_json",
    "replay_of",
    "response_point_of",
    "sampling_json",
    "signal_sampling_json",
    "source_of",
    "span_of",
    "trust_json",
    "trust_of",
    "tuning_json",
    "tuning_of",
    "ultimate_json",
    "ultimate_of",
    "warning_json",
    "warning_of",
]
