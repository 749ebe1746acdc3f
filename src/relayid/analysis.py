"""What the analysis of one relay test found: :class:`TestAnalysis`, the record that holds the
stage records of the test (its window, ``Estimates``, ``Diagnosis``, ``Identification``), the
models and the warnings (issue 37: above the stages it holds and below :mod:`relayid.report`,
which writes it as a ``tests[]`` entry; :mod:`relayid.records` holds the records the stages
pass on and imports no stage).  Records are never mutated: the pipeline returns a new one."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .records import ModelFit, TestWindow, Warning_

if TYPE_CHECKING:
    from .estimate import Estimates
    from .identify import Identification
    from .quality import Diagnosis

__all__ = ["TestAnalysis"]


@dataclass(frozen=True)
class TestAnalysis:
    """What the analysis found of one :class:`TestWindow`: the typed ``tests[]`` entry of a
    report, written as JSON by :func:`relayid.report.test_entry` (the only module that knows
    the JSON keys).

    ``models`` are all fitted models, the paper's (``atv``) first; ``warnings`` the test's,
    the segmenter's and every stage's; ``periods_needed`` the periods a next test needs for
    95 % intervals of +-5 % and +-1 % (:func:`relayid.estimate.periods_needed`)."""

    __test__ = False  # (not a pytest test class)

    window: TestWindow
    estimates: Estimates
    diagnosis: Diagnosis
    identification: Identification
    models: tuple[ModelFit, ...]
    warnings: tuple[Warning_, ...]
    periods_needed: Mapping[str, Mapping[str, int | None]]
    #: the phase within the test (two-step tests have two)
    phase: int = 0
    #: how ``y`` between its samples was read, when not as straight lines (a coarse log)
    y_between_samples: str | None = None
