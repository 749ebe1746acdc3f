"""The identify stage's options (:class:`IdentifyOptions`) and its record of one test window
(:class:`Identification`)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ..harmonics import HarmonicOptions, Harmonics
from ..records import ModelFit, Warning_
from ..results import (
    Recommendation,
    Replay,
    Trust,
    Tuning,
    UltimatePoint,
)


@dataclass(frozen=True)
class Identification:
    """The identify stage's record of one test window.

    ``harmonics``: the measured frequency response (None: none); ``recommended`` the model
    that passes relayid's own checks (None: none does, ``trust.reason`` says why), ``trust``
    every candidate's checks, ``replay`` the recommended model's re-simulation of the test,
    ``ultimate`` the ultimate point (the recommended model's exact crossover, or measured
    between harmonics), ``tuning`` the tuning table; ``models`` the fitted models (appended
    to ``tests[].models``) and ``warnings``.  ``trust`` is None only when no model choice was
    made.

    For the second analysis of a coarse log (:mod:`relayid.analyze`), not in the report:
    ``candidate`` the best-scoring output-error model, trusted or not, with the switch
    instants it fitted, ``joint_covariance`` per structure the covariance of the joint
    fits of model and instants, and ``warm_starts`` the parameters of every fit, keyed
    ``"frequency:fopdt"``, ``"output-error:sopdt"`` ... (the second analysis starts there).
    ``provisional``: the options' ``provisional`` held for ``candidate``, and the model
    choice, replay, ultimate point and tuning were left to the second analysis (None here).
    """

    harmonics: Harmonics | None = None
    recommended: Recommendation | None = None
    trust: Trust | None = None
    replay: Replay | None = None
    ultimate: UltimatePoint | None = None
    tuning: Tuning | None = None
    models: tuple[ModelFit, ...] = ()
    warnings: tuple[Warning_, ...] = ()
    candidate: ModelFit | None = None
    joint_covariance: Mapping[str, Any] | None = None
    warm_starts: Mapping[str, Mapping[str, float]] | None = None
    provisional: bool = False


@dataclass(frozen=True)
class IdentifyOptions:
    """Options of :func:`identify`.

    Parameters
    ----------
    harmonics : HarmonicOptions
    structures : tuple of str
        Structures fitted (``fopdt``, ``sopdt``, ``ipdt``, ``foipdt``).
    resolution : float
        Floor of the residual standard deviation in the information criterion, as a fraction of
        the oscillation amplitude ``a``.
    min_extra_lag : float
        A second lag below this fraction of the first does not count (parsimony).
    replay : bool
        Re-simulate the test on the recommended model.
    tuning : bool
    fit_instants : bool
        With reconstructed switch instants (a coarse log), fit every instant together with
        the FOPDT and SOPDT output-error models.
    trust_tolerance : float
        A model is recommended only when its replay of the test (period, amplitude) and its
        response at the measured fundamental are within this fraction of the measured ones.
    joint_covariance : mapping
        Per structure, the covariance of the parameters from the joint fit of model and switch
        instants (a first analysis of a coarse log).  A fit with the instants held where that
        fit put them is blind to what they leave open, and takes this covariance instead.
        An entry ``"<structure>:from"`` names the structure whose joint fit gave it (a SOPDT
        that fitted no better than the FOPDT had none of its own).
    warm_starts : mapping
        :attr:`Identification.warm_starts` of a first analysis of the same test: each
        frequency and output-error fit then starts from its first-analysis parameters alone
        (one fit per structure, no search over starts or switching levels), as the second
        analysis of a coarse log does -- its data differ from the first's only by the held
        instants and ``y`` between its samples.
    provisional : callable
        A first analysis's test of its best-scoring output-error model: True when a second
        analysis will follow (:mod:`relayid.analyze`), which makes its own model choice; the
        model choice, the replays of the trust checks, the ultimate point and the tuning are
        then left out (:attr:`Identification.provisional`).  They took 0.03-0.05 s of a
        20-period test (``bench_per_test.py``).
    """

    harmonics: HarmonicOptions = field(default_factory=HarmonicOptions)
    structures: tuple[str, ...] = ("fopdt", "sopdt", "ipdt", "foipdt")
    resolution: float = 1e-3
    min_extra_lag: float = 0.02
    replay: bool = True
    tuning: bool = True
    fit_instants: bool = True
    trust_tolerance: float = 0.05
    joint_covariance: Mapping[str, Any] | None = None
    warm_starts: Mapping[str, Mapping[str, float]] | None = None
    provisional: Callable[[ModelFit], bool] | None = None
