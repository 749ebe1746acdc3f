"""The fitted models of a report as objects: frequency responses and python-control models.

``report.models()`` (:func:`models_of`) turns each entry of a test's ``models`` into a
:class:`Model` (``structure``, ``method``, ``params``, ``stderr``, ``units`` ...).  A model
gives its frequency response with the exact dead time (:meth:`Model.freqresp`, numpy only,
through :class:`relayid.plant.Plant`), its own phase crossover (:meth:`Model.ultimate`), and
a python-control model (:meth:`Model.to_control`, the optional extra ``relayid[control]``):

* by default a ``control.TransferFunction`` whose dead time is a Padé approximant
  (``control.pade(D, pade_order)``): all-pass, so its gain is exact at every frequency and
  its phase is off by about ``(n!)^2 / ((2n)! (2n+1)!) (w D)^(2n+1)`` rad at ``w`` (order 5:
  2e-7 rad at ``w D = 2``), growing fast beyond ``w D ~ n``;
* with ``exact_delay=True`` a ``control.FrequencyResponseData`` of the exact
  ``G(jw) = N(jw)/D(jw) e^{-jwD}`` on a frequency grid (Nyquist and Bode plots, margins by
  interpolation), with no approximation of the delay.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import ConfigError, FitError, MissingExtraError
from .plant import Plant

if TYPE_CHECKING:
    from .records import ModelFit
    from .report.document import Report

__all__ = ["Model", "models_of", "pade_phase_error"]


def pade_phase_error(order: int, wd: float) -> float:
    """The leading term of the phase error [rad] of the ``order``-th diagonal Padé
    approximant of ``e^{-s D}`` at ``w D = wd``: ``(n!)^2 / ((2n)! (2n+1)!) wd^(2n+1)``
    (the approximant is all-pass on the imaginary axis, so the error is all phase)."""
    n = int(order)
    c = math.factorial(n) ** 2 / (math.factorial(2 * n) * math.factorial(2 * n + 1))
    return c * abs(wd) ** (2 * n + 1)


def _control() -> Any:
    try:
        import control
    except ImportError:
        raise MissingExtraError(
            "python-control is not installed: pip install 'relayid[control]' (or control)"
        ) from None
    return control


@dataclass(frozen=True)
class Model:
    """One fitted process model of a report (see :func:`relayid.fit.model_plant` for the
    structures: ``fopdt`` ``Kp e^{-Ds}/(tau s + 1)``, ``sopdt``
    ``Kp e^{-Ds}/((tau1 s + 1)(tau2 s + 1))``, ``ipdt`` ``Kv e^{-Ds}/s``, ``foipdt``
    ``Kv e^{-Ds}/(s (tau s + 1))``).

    ``params``, ``stderr`` and ``ci95`` by parameter name, in ``units`` (times in s, gains in
    units of y per unit of u); ``stderr``/``ci95`` None where the method gives none (the
    paper's ``atv`` fits).  ``recommended``: the report's recommended model of its test;
    ``test``/``phase``: the test entry it belongs to.
    """

    structure: str
    method: str
    params: Mapping[str, float]
    units: Mapping[str, str] = field(default_factory=dict)
    stderr: Mapping[str, float | None] | None = None
    ci95: Mapping[str, tuple[float | None, float | None]] | None = None
    fit_quality: Mapping[str, Any] | None = None
    recommended: bool = False
    test: int = 0
    phase: int = 0

    @classmethod
    def from_dict(
        cls, m: Mapping[str, Any], *, recommended: bool = False, test: int = 0, phase: int = 0
    ) -> Model:
        """A model from its report entry (``tests[].models[]``, read as
        :func:`relayid.report.codec.fit_of` reads it)."""
        from .report.codec import fit_of

        return cls.from_fit(fit_of(m), recommended=recommended, test=test, phase=phase)

    @classmethod
    def from_fit(
        cls, m: ModelFit, *, recommended: bool = False, test: int = 0, phase: int = 0
    ) -> Model:
        """A model from a fitted model read back from a report (:attr:`TestResult.fits`; its
        nulls, read as NaN, are None again, as in :meth:`from_dict`)."""
        return cls(
            structure=m.structure,
            method=m.method,
            params={k: _none_if_nan(v) for k, v in m.params.items()},
            units=dict(m.units),
            stderr={k: _none_if_nan(v) for k, v in m.stderr.items()}
            if m.stderr is not None
            else None,
            ci95={k: (lo, hi) for k, (lo, hi) in m.ci95.items()} if m.ci95 is not None else None,
            fit_quality=dict(m.fit_quality) if m.fit_quality is not None else None,
            recommended=recommended,
            test=test,
            phase=phase,
        )

    @property
    def delay(self) -> float:
        """The dead time ``D`` [s]."""
        return self.plant().delay

    def plant(self) -> Plant:
        """The model as a :class:`~relayid.plant.Plant` (``gain * N(s)/D(s) * e^{-Ds}``).

        Raises
        ------
        FitError
            A parameter is missing or not finite (the report holds null for it).
        """
        from .fit import STRUCTURES, model_plant

        names = STRUCTURES.get(self.structure)
        if names is None:
            raise FitError(f"unknown model structure {self.structure!r}")
        bad = [k for k in names if not _finite(self.params.get(k))]
        if bad:
            raise FitError(
                f"the {self.structure} ({self.method}) model has no finite {', '.join(bad)}"
            )
        return model_plant(self.structure, {k: float(self.params[k]) for k in names})

    def freqresp(self, w: Any) -> np.ndarray:
        """``G(jw)`` at angular frequencies ``w`` [rad/s], exact dead time (complex array)."""
        return self.plant().freqresp(np.asarray(w, dtype=float))

    def ultimate(self) -> tuple[float, float]:
        """The model's ultimate point ``(Ku, wu)``: its first phase crossover of -180 deg."""
        return self.plant().ultimate()

    def to_control(
        self, pade_order: int = 5, *, exact_delay: bool = False, omega: Any = None
    ) -> Any:
        """The model in python-control (``pip install 'relayid[control]'``).

        Parameters
        ----------
        pade_order : int
            Default: a ``control.TransferFunction`` ``N(s)/D(s)`` times ``control.pade(D,
            pade_order)`` -- the dead time as a Padé approximant of this order (gain exact,
            phase error :func:`pade_phase_error`).  No Padé factor when ``D = 0``.
        exact_delay : bool
            Instead, a ``control.FrequencyResponseData`` of the exact ``G(jw)`` (the dead time
            not approximated) at the frequencies ``omega``.
        omega : array [rad/s] or None
            The frequencies of the exact response; None: 500 points, log-spaced over five
            decades around the model's time scale (``1e-3 .. 1e2`` divided by the sum of its
            time constants and dead time).

        Raises
        ------
        MissingExtraError
            python-control is not installed.
        ConfigError
            ``pade_order`` below 1 for a model with a dead time.
        """
        ctl = _control()
        p = self.plant()
        if exact_delay:
            w = self._omega() if omega is None else np.asarray(omega, dtype=float)
            return ctl.frd(p.freqresp(w), w)
        g = ctl.tf(list(np.asarray(p.num, float) * p.gain), list(p.den))
        if p.delay > 0:
            if isinstance(pade_order, bool) or int(pade_order) != pade_order or pade_order < 1:
                raise ConfigError(
                    f"pade_order must be a whole number >= 1, not {pade_order!r} "
                    "(or exact_delay=True)"
                )
            num, den = ctl.pade(p.delay, int(pade_order))
            g = g * ctl.tf(num, den)
        return g

    def _omega(self) -> np.ndarray:
        scale = self.delay + sum(
            abs(float(v)) for k, v in self.params.items() if k.startswith("tau") and _finite(v)
        )
        scale = scale if scale > 0 else 1.0
        return np.logspace(-3, 2, 500) / scale

    def __str__(self) -> str:
        ps = ", ".join(
            f"{k}={v:.5g}" if _finite(v) else f"{k}=None" for k, v in self.params.items()
        )
        mark = ", recommended" if self.recommended else ""
        return f"{self.structure} ({self.method}{mark}): {ps}"


def _none_if_nan(v: float) -> Any:
    return None if math.isnan(v) else v


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def models_of(report: Report, test: int | None = None) -> list[Model]:
    """The models of every entry of ``report.tests`` (``test``: of that entry only), in the
    report's order, as :class:`Model` objects."""
    picked = report.results() if test is None else (report.test(test),)
    out = []
    for t in picked:
        rec = t.recommended
        best = (rec.structure, rec.method) if rec is not None else None
        for m in t.fits:
            out.append(
                Model.from_fit(
                    m,
                    recommended=best == (m.structure, m.method),
                    test=t.test_id,
                    phase=t.phase,
                )
            )
    return out
