"""Linear process models with dead time: ``G(s) = K e^{-D s} N(s) / D(s)``.

The model type shared by the simulator, the fits and the tests (python-control's ``tf`` with
a delay).  Coefficients are highest power of ``s`` first, as in ``scipy.signal``.  Model strings
from the command line are *parsed* as numbers (:func:`parse_coefficients`), never evaluated.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import ConfigError

__all__ = ["Plant", "parse_coefficients"]


def parse_coefficients(text: str, what: str = "coefficients") -> tuple[float, ...]:
    """Parse ``"16.8 1"``, ``"16.8, 1"`` or ``"[16.8, 1]"`` into floats (highest power first).

    Raises
    ------
    ConfigError
        Anything that is not a list of finite numbers.
    """
    body = text.strip().removeprefix("[").removesuffix("]")
    parts = [p for p in re.split(r"[\s,;]+", body) if p]
    if not parts:
        raise ConfigError(f"{what}: empty list of numbers")
    try:
        vals = tuple(float(p) for p in parts)
    except ValueError:
        raise ConfigError(f"{what}: {text!r} is not a list of numbers") from None
    if not all(math.isfinite(v) for v in vals):
        raise ConfigError(f"{what}: {text!r} holds a non-finite number")
    return vals


@dataclass(frozen=True)
class Plant:
    """``gain * exp(-delay s) * N(s)/D(s)``; ``num``/``den`` highest power first.

    Parameters
    ----------
    num, den : sequence of float
        Numerator and denominator of ``N(s)/D(s)``; must be proper (``len(num) <= len(den)``).
    delay : float [s]
        Dead time ``D >= 0``.
    gain : float
        ``K`` [units of y per unit of u] (multiplies ``N/D``).
    """

    num: tuple[float, ...]
    den: tuple[float, ...]
    delay: float = 0.0
    gain: float = 1.0

    def __post_init__(self) -> None:
        num = tuple(
            float(c) for c in np.trim_zeros(np.atleast_1d(np.asarray(self.num, float)), "f")
        )
        den = tuple(
            float(c) for c in np.trim_zeros(np.atleast_1d(np.asarray(self.den, float)), "f")
        )
        if not den:
            raise ConfigError("plant: the denominator is zero")
        if not num:
            num = (0.0,)
        if len(num) > len(den):
            raise ConfigError("plant: improper transfer function (numerator degree > denominator)")
        if not (self.delay >= 0 and math.isfinite(self.delay)):
            raise ConfigError(f"plant: dead time must be a finite number >= 0, got {self.delay}")
        object.__setattr__(self, "num", num)
        object.__setattr__(self, "den", den)
        object.__setattr__(self, "delay", float(self.delay))
        object.__setattr__(self, "gain", float(self.gain))

    # -- constructors of the usual structures --------------------------------------------------
    @classmethod
    def fopdt(cls, K: float, tau: float, D: float) -> Plant:
        """``K e^{-Ds} / (tau s + 1)`` (Eq. 21/28)."""
        return cls((1.0,), (tau, 1.0), D, K)

    @classmethod
    def sopdt(cls, K: float, tau1: float, tau2: float, D: float) -> Plant:
        """``K e^{-Ds} / ((tau1 s + 1)(tau2 s + 1))`` (Eq. 31)."""
        return cls((1.0,), tuple(np.polymul([tau1, 1.0], [tau2, 1.0])), D, K)

    @classmethod
    def lags(cls, K: float, taus: Sequence[float], D: float = 0.0) -> Plant:
        """``K e^{-Ds} / prod(tau_i s + 1)``."""
        den = np.array([1.0])
        for tau in taus:
            den = np.polymul(den, [tau, 1.0])
        return cls((1.0,), tuple(den), D, K)

    # -- properties -----------------------------------------------------------------------------
    @property
    def integrating(self) -> bool:
        """True when ``D(s)`` has a root at the origin."""
        return self.den[-1] == 0.0

    @property
    def dc_gain(self) -> float:
        """``G(0)`` [y/u]; inf for an integrating plant."""
        if self.integrating:
            return math.inf
        return self.gain * self.num[-1] / self.den[-1]

    def freqresp(self, w: np.ndarray | float) -> np.ndarray:
        """``G(j w)`` at angular frequencies ``w`` [rad/s] (complex array)."""
        s = 1j * np.asarray(w, dtype=float)
        out: np.ndarray = (
            self.gain * np.polyval(self.num, s) / np.polyval(self.den, s) * np.exp(-self.delay * s)
        )
        return out

    def phase(self, w: np.ndarray | float) -> np.ndarray:
        """Unwrapped phase of ``G(j w)`` [rad], continuous in ``w`` from ``w -> 0``."""
        w = np.asarray(w, dtype=float)
        s = 1j * w
        ph = np.zeros_like(w)
        zeros, poles = self._roots()
        for r in zeros:
            ph = ph + np.angle(s - r) - (np.angle(-r) if r != 0 else 0.0)
        for r in poles:
            ph = ph - np.angle(s - r) + (np.angle(-r) if r != 0 else 0.0)
        lead = 0.0 if self.gain * self.num[-1] / (self.den[-1] or 1.0) >= 0 else -math.pi
        if self.integrating:
            lead = 0.0 if self.gain * self.num[-1] * self._den_lowest() >= 0 else -math.pi
        out: np.ndarray = ph - self.delay * w + lead
        return out

    def _roots(self) -> tuple[tuple[complex, ...], tuple[complex, ...]]:
        """The zeros and poles, computed once (a phase crossover search asks for them
        hundreds of times)."""
        got = self.__dict__.get("_roots_cache")
        if got is None:
            got = (
                tuple(np.roots(self.num)) if len(self.num) > 1 else (),
                tuple(np.roots(self.den)) if len(self.den) > 1 else (),
            )
            object.__setattr__(self, "_roots_cache", got)
        return got

    def _den_lowest(self) -> float:
        nz = [c for c in self.den if c != 0.0]
        return nz[-1]

    def ultimate(self) -> tuple[float, float]:
        """The true ultimate point ``(Ku, wu)``: the first phase crossover of ``-pi`` [rad/s].

        Raises
        ------
        ValueError
            The phase never reaches ``-pi`` (no finite ultimate gain).
        """
        from scipy.optimize import brentq

        def f(w: float) -> float:
            return float(self.phase(w)) + math.pi

        lo, hi = 1e-6, 1e-6
        while f(hi) > 0:
            lo, hi = hi, hi * 1.5
            if hi > 1e6:
                raise ValueError("the plant's phase never reaches -180 degrees")
        wu = brentq(f, lo, hi, xtol=1e-14, rtol=1e-13)
        return 1.0 / float(abs(self.freqresp(wu))), float(wu)

    def describe(self) -> str:
        def poly(c: tuple[float, ...]) -> str:
            return " ".join(f"{x:g}" for x in c)

        return f"{self.gain:g} * [{poly(self.num)}]/[{poly(self.den)}] * exp(-{self.delay:g} s)"
