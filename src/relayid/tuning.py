"""PI and PID settings from an identified model or from the ultimate point, with the robustness
each one gives on the model.

Controller form (the ideal, ISA standard form, with a filtered derivative; the report's
``tuning.form`` text calls it "parallel", a misnomer kept for old readers: ``form_name``
says ``ideal``; the series and parallel forms: :mod:`relayid.forms`)::

    C(s) = Kc (1 + 1/(Ti s) + Td s / (1 + Td s / N)),   N = 10

Rules (``K``, ``tau``, ``theta`` the gain, lag and dead time of a first-order model; a SOPDT model
is reduced to one by Skogestad's half rule, ``tau = tau1 + tau2/2``, ``theta = D + tau2/2``, for
the rules that need a FOPDT; an integrating model ``Kv e^{-theta s}/s``, FOIPDT with
``theta = D + tau``):

* **SIMC** (Skogestad 2003), ``tau_c = theta``: PI ``Kc = tau/(K (tau_c + theta))``,
  ``Ti = min(tau, 4 (tau_c + theta))``; PID for a SOPDT (or FOIPDT) model: the same with
  ``tau1``, and ``Td = tau2`` in series form, converted to the ideal form.  Integrating:
  ``Kc = 1/(Kv (tau_c + theta))``, ``Ti = 4 (tau_c + theta)``.
* **AMIGO** (Åström & Hägglund 2006): PI ``Kc = 0.15/K + (0.35 - theta tau/(theta + tau)^2)
  tau/(K theta)``, ``Ti = 0.35 theta + 13 theta tau^2/(tau^2 + 12 theta tau + 7 theta^2)``; PID
  ``Kc = (0.2 + 0.45 tau/theta)/K``, ``Ti = theta (0.4 theta + 0.8 tau)/(theta + 0.1 tau)``,
  ``Td = 0.5 theta tau/(0.3 theta + tau)``; integrating: PI ``0.35/(Kv theta)``, ``13.4 theta``;
  PID ``0.45/(Kv theta)``, ``8 theta``, ``0.5 theta``.
* **lambda** (IMC), ``lambda = max(tau, 3 theta)`` (``3 theta`` for an integrating model): PI
  ``Kc = tau/(K (lambda + theta))``, ``Ti = tau``; PID for a SOPDT: ``Ti = tau1 + tau2``,
  ``Td = tau1 tau2/(tau1 + tau2)``, ``Kc = Ti/(K (lambda + theta))`` (cancels both lags); for a
  FOPDT (Rivera et al. 1986): ``Kc = (2 tau + theta)/(K (2 lambda + theta))``,
  ``Ti = tau + theta/2``, ``Td = tau theta/(2 tau + theta)``; integrating PI:
  ``Kc = (2 lambda + theta)/(Kv (lambda + theta)^2)``, ``Ti = 2 lambda + theta``.
* From ``Ku`` and ``Pu``: **Ziegler–Nichols** PI ``0.45 Ku, Pu/1.2``; PID ``0.6 Ku, Pu/2, Pu/8``;
  **Tyreus–Luyben** PI ``Ku/3.2, 2.2 Pu``; PID ``Ku/2.2, 2.2 Pu, Pu/6.3``.

Robustness (:func:`margins`) is computed on the model's exact frequency response, dead time
included: the loop ``L = C G`` on a dense logarithmic grid (its phase unwrapped analytically),
each crossing refined by root finding: gain margin ``1/|L|`` at the phase crossovers (the
smallest), phase margin at the gain crossovers (the smallest), ``Ms = max |1/(1 + L)|`` refined
around the grid maximum.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ._json import finite_or_none as _num
from .plant import Plant
from .results import TuningSetting

__all__ = ["Controller", "Margins", "margins", "model_rules", "ultimate_rules", "tuning_table"]

DERIVATIVE_FILTER_N = 10.0


@dataclass(frozen=True)
class Controller:
    """A PI or PID controller, ideal (ISA standard) form ``Kc (1 + 1/(Ti s) + Td s/(1 + Td s/N))``.

    ``Kc`` [u/y], ``Ti`` and ``Td`` [s]; ``Td = 0`` is a PI controller.
    """

    Kc: float
    Ti: float
    Td: float = 0.0
    N: float = DERIVATIVE_FILTER_N

    def __post_init__(self) -> None:
        if not (math.isfinite(self.Kc) and self.Ti > 0 and self.Td >= 0):
            raise ValueError(
                f"controller: need finite Kc, Ti > 0 and Td >= 0 (Kc={self.Kc}, Ti={self.Ti}, "
                f"Td={self.Td})"
            )

    @property
    def kind(self) -> str:
        return "PID" if self.Td > 0 else "PI"

    def freqresp(self, w: np.ndarray | float) -> np.ndarray:
        s = 1j * np.asarray(w, dtype=float)
        out: np.ndarray = self.Kc * (
            1 + 1 / (self.Ti * s) + self.Td * s / (1 + self.Td * s / self.N)
        )
        return out


@dataclass(frozen=True)
class Margins:
    gain_margin: float  # [-] (inf: the phase never crosses -180 deg where |L| matters)
    phase_margin_deg: float  # [deg]
    Ms: float  # [-] maximum sensitivity
    wc: float  # [rad/s] gain crossover (of the smallest phase margin)
    w180: float  # [rad/s] phase crossover (of the smallest gain margin)
    stable: bool | None  # gain margin > 1 and phase margin > 0 (None: no model to tell)

    @classmethod
    def unknown(cls) -> Margins:
        """No trusted model: the margins cannot be computed."""
        nan = math.nan
        return cls(nan, nan, nan, nan, nan, None)


def _series_to_ideal(Kc: float, Ti: float, Td: float) -> tuple[float, float, float]:
    """``Kc (1 + 1/(Ti s))(1 + Td s)`` as ``Kc' (1 + 1/(Ti' s) + Td' s)``."""
    return Kc * (1 + Td / Ti), Ti + Td, Ti * Td / (Ti + Td)


def margins(plant: Plant, ctrl: Controller, *, points: int = 4000) -> Margins:
    """Gain margin, phase margin and maximum sensitivity of ``ctrl`` on ``plant``.

    The signs of the plant gain and of ``Kc`` are taken as matching (a controller of the right
    action); the loop is computed with their magnitudes.

    Raises
    ------
    ValueError
        The plant has no dynamics (a pure gain) or a zero gain.
    """
    if plant.gain == 0 or len(plant.den) < 2:
        raise ValueError("margins: the plant must have a non-zero gain and at least one pole")
    pl = Plant(plant.num, plant.den, plant.delay, abs(plant.gain))
    c = Controller(abs(ctrl.Kc), ctrl.Ti, ctrl.Td, ctrl.N)
    poles = np.roots(pl.den)
    fast = [abs(p) for p in poles if abs(p) > 0]
    scales = [1.0 / c.Ti] + fast + ([1.0 / pl.delay] if pl.delay > 0 else [])
    lo, hi = 1e-3 * min(scales), 1e3 * max(scales) * (c.N if c.Td > 0 else 1.0)
    w = np.geomspace(lo, hi, points)
    L = _Loop(pl, c, poles, lo)
    ph, mg = L.phase(w), L.mag(w)
    gm, w180 = _gain_margin(L, w, ph, mg)
    pm, wc = _phase_margin(L, w, mg)
    ms = _max_sensitivity(L, w)
    return Margins(gm, pm, ms, wc, w180, bool(gm > 1 and pm > 0))


class _Loop:
    """The loop ``L = C G`` of a plant (positive gain) and a controller: its frequency
    response and its phase, unwrapped analytically from the low end ``lo`` of the grid."""

    def __init__(self, pl: Plant, c: Controller, poles: np.ndarray, lo: float) -> None:
        self.pl, self.c, self.poles = pl, c, poles
        self.zeros = np.roots(pl.num) if len(pl.num) > 1 else np.zeros(0)
        lead = float(pl.phase(np.array([lo]))[0])  # the analytic unwrapped phase at the low end
        for r in self.zeros:
            lead -= float(np.angle(1j * lo - r))
        for r in poles:
            lead += float(np.angle(1j * lo - r))
        lead += pl.delay * lo
        self.lead = lead

    def phase(self, x: np.ndarray | float) -> np.ndarray:
        # unwrapped: each root's angle is continuous in w > 0, C's phase lies in (-90, 90) deg
        xc = np.asarray(x, float)
        s = 1j * xc
        ph = np.full(xc.shape, self.lead)
        for r in self.zeros:
            ph = ph + np.angle(s - r)
        for r in self.poles:
            ph = ph - np.angle(s - r)
        out_: np.ndarray = ph - self.pl.delay * xc + np.angle(self.c.freqresp(xc))
        return out_

    def response(self, x: np.ndarray | float) -> np.ndarray:
        pl = self.pl
        xc = np.asarray(x, float)
        s = 1j * xc
        g = pl.gain * np.polyval(pl.num, s) / np.polyval(pl.den, s) * np.exp(-pl.delay * s)
        out: np.ndarray = g * self.c.freqresp(xc)
        return out

    def mag(self, x: np.ndarray | float) -> np.ndarray:
        out_: np.ndarray = np.abs(self.response(x))
        return out_


def _gain_margin(L: _Loop, w: np.ndarray, ph: np.ndarray, mg: np.ndarray) -> tuple[float, float]:
    """The smallest gain margin ``1/|L|`` over the phase crossovers (phase = -pi - 2 pi m)
    where ``|L|`` is near its largest, and its frequency; ``(inf, nan)`` without one."""
    from scipy.optimize import brentq

    m = np.floor((-ph - math.pi) / (2 * math.pi))
    gm, w180 = math.inf, math.nan
    cross = np.nonzero(np.diff(m) != 0)[0]
    if cross.size:  # refine only the crossings where |L| is near its largest value
        big = np.maximum(mg[cross], mg[cross + 1])
        cross = cross[big >= 0.5 * big.max()][:20]
    for i in cross:
        target = -math.pi - 2 * math.pi * max(m[i], m[i + 1])
        f = lambda x, t=target: float(L.phase(x)) - t  # noqa: E731
        try:
            wx = brentq(f, w[i], w[i + 1], xtol=1e-14 * w[i], maxiter=200)
        except ValueError:
            continue
        g = 1.0 / float(L.mag(wx))
        if g < gm:
            gm, w180 = g, wx
    return gm, w180


def _phase_margin(L: _Loop, w: np.ndarray, mg: np.ndarray) -> tuple[float, float]:
    """The smallest phase margin [deg] over the gain crossovers, and its frequency; ``(inf,
    nan)`` without one."""
    from scipy.optimize import brentq

    pm, wc = math.inf, math.nan
    lm = np.log(mg)
    for i in np.nonzero(np.sign(lm[:-1]) != np.sign(lm[1:]))[0]:
        wx = brentq(lambda x: math.log(float(L.mag(x))), w[i], w[i + 1], xtol=1e-14 * w[i])
        p = math.degrees(float(L.phase(wx)) + math.pi)
        p = (p + 180.0) % 360.0 - 180.0
        if p < pm:
            pm, wc = p, wx
    return pm, wc


def _max_sensitivity(L: _Loop, w: np.ndarray) -> float:
    """``Ms = max |1/(1 + L)|``: the grid's maximum, refined between its neighbours."""
    from scipy.optimize import minimize_scalar

    S = 1.0 / np.abs(1 + L.response(w))
    j = int(np.argmax(S))
    a, b = math.log(w[max(j - 1, 0)]), math.log(w[min(j + 1, w.size - 1)])
    ms = float(S[j])
    if b > a:
        res = minimize_scalar(
            lambda lx: -1.0 / abs(1 + complex(L.response(math.exp(lx)))),
            bounds=(a, b),
            method="bounded",
            options={"xatol": 1e-10},
        )
        ms = max(ms, -float(res.fun))
    return ms


def _fo_equivalent(structure: str, p: Mapping[str, float]) -> tuple[float, float, float]:
    """``(K, tau, theta)`` of a self-regulating model (half rule for a SOPDT)."""
    if structure == "fopdt":
        return p["Kp"], p["tau"], p["D"]
    t1, t2 = max(p["tau1"], p["tau2"]), min(p["tau1"], p["tau2"])
    return p["Kp"], t1 + t2 / 2, p["D"] + t2 / 2


def model_rules(structure: str, p: Mapping[str, float]) -> list[tuple[str, Controller, str]]:
    """SIMC, AMIGO and lambda settings for a model ``structure`` with parameters ``p``.

    Returns ``(rule, controller, note)`` triples; rules that do not apply are left out.

    Raises
    ------
    ValueError
        Unknown structure, or a model without dead time and lag (no rule applies).
    """
    out: list[tuple[str, Controller, str]] = []
    if structure in ("fopdt", "sopdt"):
        _self_regulating_rules(structure, p, out)
        return out
    if structure in ("ipdt", "foipdt"):
        _integrating_rules(structure, p, out)
        return out
    raise ValueError(f"tuning: unknown model structure {structure!r}")


_Rules = list[tuple[str, Controller, str]]


def _add(out: _Rules, rule: str, Kc: float, Ti: float, Td: float, note: str) -> None:
    """The rule's controller, unless its settings are no controller (a rule left out)."""
    try:
        out.append((rule, Controller(Kc, Ti, Td), note))
    except ValueError:
        pass


def _self_regulating_rules(structure: str, p: Mapping[str, float], out: _Rules) -> None:
    """SIMC, AMIGO and lambda rules of a FOPDT or SOPDT model."""
    K, tau, th = _fo_equivalent(structure, p)
    if not (K != 0 and tau > 0 and th > 0):
        raise ValueError(f"tuning: the {structure} model needs a lag and a dead time > 0")
    half = " (half-rule FOPDT of the SOPDT)" if structure == "sopdt" else ""
    tc = th
    _add(out, "SIMC", tau / (K * (tc + th)), min(tau, 4 * (tc + th)), 0.0, "tau_c = theta" + half)
    if structure == "sopdt":
        t1, t2 = max(p["tau1"], p["tau2"]), min(p["tau1"], p["tau2"])
        D = p["D"]
        if t2 > 0 and D > 0:
            kc, ti, td = _series_to_ideal(t1 / (K * 2 * D), min(t1, 8 * D), t2)
            _add(out, "SIMC", kc, ti, td, "tau_c = theta, series Td = tau2, in the ideal form")
    L, T = th, tau
    _add(
        out,
        "AMIGO",
        0.15 / K + (0.35 - L * T / (L + T) ** 2) * T / (K * L),
        0.35 * L + 13 * L * T * T / (T * T + 12 * L * T + 7 * L * L),
        0.0,
        "FOPDT rule" + half,
    )
    _add(
        out,
        "AMIGO",
        (0.2 + 0.45 * T / L) / K,
        L * (0.4 * L + 0.8 * T) / (L + 0.1 * T),
        0.5 * L * T / (0.3 * L + T),
        "FOPDT rule" + half,
    )
    lam = max(tau, 3 * th)
    _add(out, "lambda", tau / (K * (lam + th)), tau, 0.0, f"lambda = {lam:.4g} s" + half)
    if structure == "sopdt" and min(p["tau1"], p["tau2"]) > 0:
        t1, t2, D = p["tau1"], p["tau2"], p["D"]
        lam2 = max(t1 + t2, 3 * D)
        ti = t1 + t2
        _add(out, "lambda", ti / (K * (lam2 + D)), ti, t1 * t2 / ti, f"lambda = {lam2:.4g} s")
    else:
        _add(
            out,
            "lambda",
            (2 * tau + th) / (K * (2 * lam + th)),
            tau + th / 2,
            tau * th / (2 * tau + th),
            f"lambda = {lam:.4g} s, Pade dead time (Rivera et al.)",
        )


def _integrating_rules(structure: str, p: Mapping[str, float], out: _Rules) -> None:
    """SIMC, AMIGO and lambda rules of an IPDT or FOIPDT model (its lag added to the dead
    time)."""
    Kv, D = p["Kv"], p["D"]
    tau = p.get("tau", 0.0)
    th = D + tau
    if not (Kv != 0 and th > 0):
        raise ValueError(f"tuning: the {structure} model needs a dead time > 0")
    note = " (lag added to the dead time)" if structure == "foipdt" else ""
    _add(out, "SIMC", 1 / (Kv * 2 * th), 8 * th, 0.0, "tau_c = theta" + note)
    if structure == "foipdt" and tau > 0 and D > 0:
        kc, ti, td = _series_to_ideal(1 / (Kv * 2 * D), 8 * D, tau)
        _add(out, "SIMC", kc, ti, td, "tau_c = theta, series Td = tau, in the ideal form")
    _add(out, "AMIGO", 0.35 / (Kv * th), 13.4 * th, 0.0, "integrating rule" + note)
    _add(out, "AMIGO", 0.45 / (Kv * th), 8 * th, 0.5 * th, "integrating rule" + note)
    lam = 3 * th
    _add(
        out,
        "lambda",
        (2 * lam + th) / (Kv * (lam + th) ** 2),
        2 * lam + th,
        0.0,
        f"lambda = {lam:.4g} s" + note,
    )


def ultimate_rules(Ku: float, Pu: float, sign: float = 1.0) -> list[tuple[str, Controller, str]]:
    """Ziegler–Nichols and Tyreus–Luyben settings from ``Ku`` [u/y] and ``Pu`` [s].

    Raises
    ------
    ValueError
        ``Ku`` or ``Pu`` is not a finite positive number.
    """
    if not (math.isfinite(Ku) and Ku > 0 and math.isfinite(Pu) and Pu > 0):
        raise ValueError(f"tuning: Ku and Pu must be finite and > 0 (Ku={Ku}, Pu={Pu})")
    s = 1.0 if sign >= 0 else -1.0
    return [
        ("Ziegler-Nichols", Controller(s * 0.45 * Ku, Pu / 1.2), "from Ku, Pu"),
        ("Ziegler-Nichols", Controller(s * 0.6 * Ku, Pu / 2, Pu / 8), "from Ku, Pu"),
        ("Tyreus-Luyben", Controller(s * Ku / 3.2, 2.2 * Pu), "from Ku, Pu"),
        ("Tyreus-Luyben", Controller(s * Ku / 2.2, 2.2 * Pu, Pu / 6.3), "from Ku, Pu"),
    ]


def tuning_table(
    plant: Plant | None,
    structure: str | None,
    params: Mapping[str, float] | None,
    *,
    Ku: float | None = None,
    Pu: float | None = None,
    sign: float | None = None,
) -> list[TuningSetting]:
    """Every applicable rule with its settings and the margins it gives on ``plant``
    (:class:`relayid.results.TuningSetting`; ``source`` is ``"model"`` or ``"ultimate"``).
    Without a (trusted) ``plant`` there are no model rules and no margins: only the
    ultimate-point rules, their margins null (``sign``: the sign of the process gain).
    """
    rows: list[tuple[str, Controller, str, str]] = []
    if plant is not None and structure is not None and params is not None:
        try:
            rows += [(r, c, n, "model") for r, c, n in model_rules(structure, params)]
        except ValueError:
            pass
    if Ku is not None and Pu is not None:
        try:
            sg = sign if sign is not None else (1.0 if plant is None or plant.gain >= 0 else -1.0)
            rows += [(r, c, n, "ultimate") for r, c, n in ultimate_rules(Ku, Pu, sg)]
        except ValueError:
            pass
    out = []
    for rule, c, note, source in rows:
        mg = margins(plant, c) if plant is not None else Margins.unknown()
        out.append(
            TuningSetting(
                rule=rule,
                controller=c.kind,
                source=source,
                Kc=c.Kc,
                Ti_s=c.Ti,
                Td_s=c.Td,
                gain_margin=_num(mg.gain_margin),
                phase_margin_deg=_num(mg.phase_margin_deg),
                Ms=_num(mg.Ms),
                wc_rad_s=_num(mg.wc),
                w180_rad_s=_num(mg.w180),
                stable=mg.stable,
                note=note,
            )
        )
    return out
