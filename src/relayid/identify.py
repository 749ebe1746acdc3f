"""Identification beyond the describing function (issue 5): harmonic analysis, the exact
ultimate point, frequency-domain and output-error model fits, model choice, replay, tuning.

:func:`identify` is called by :mod:`relayid.analyze` for every relay test; it returns the
report fields it adds (``frequency_response``, ``ultimate``, ``recommended``, ``replay``,
``tuning``), further ``models[]`` entries and warnings.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from .records import Estimate, ModelFit, Recording, RelayTest, Warning_

__all__ = ["Identification", "identify"]


@dataclass(frozen=True)
class Identification:
    fields: Mapping[str, Any] = field(default_factory=dict)  # extra keys of tests[]
    models: tuple[ModelFit, ...] = ()  # appended to tests[].models
    warnings: tuple[Warning_, ...] = ()


def identify(
    rec: Recording, test: RelayTest, estimates: Mapping[str, Estimate]
) -> Identification:
    """Everything the log tells beyond the paper's two Nyquist points (not written yet)."""
    return Identification()
