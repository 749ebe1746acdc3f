"""Method ``"atv"`` (autotune variation, Shen, Wu & Yu 1996, Eqs. 28-33): the FOPDT and the SOPDT
from the steady-state gain ``Kp`` (area ratio) and the describing-function ultimate point
``(Ku, wu)`` in closed form."""

from __future__ import annotations

import math

from ..errors import FitError
from ..records import ModelFit


def _units(y_per_u: str) -> dict[str, str]:
    return {"Kp": y_per_u, "tau": "s", "tau1": "s", "tau2": "s", "D": "s"}


def fopdt_atv(
    Kp: float, Ku: float, wu: float, *, D_observed: float | None = None, gain_unit: str = "y/u"
) -> ModelFit:
    """FOPDT by Eqs. 29-30.

    Parameters
    ----------
    Kp : float [y/u]
    Ku : float [u/y]
    wu : float [rad/s]
    D_observed : float or None [s]
        Reported beside the calculated dead time (the paper's structure check).

    Raises
    ------
    FitError
        ``|Kp| Ku <= 1``: no lag satisfies Eq. 29; or the phase condition needs a negative
        dead time.
    """
    g = abs(Kp) * Ku
    if not (math.isfinite(g) and wu > 0):
        raise FitError("FOPDT (atv): Kp, Ku or wu is not a finite positive number")
    if g <= 1.0:
        raise FitError(f"FOPDT (atv): |Kp| Ku = {g:.4g} <= 1, Eq. 29 has no solution")
    tau = math.sqrt(g * g - 1.0) / wu
    D = (math.pi - math.atan(tau * wu)) / wu
    u = _units(gain_unit)
    checks: dict[str, float | str | None] = {"D_calculated": D, "D_observed": D_observed}
    if D_observed is not None and math.isfinite(D_observed) and D_observed > 0:
        checks["D_ratio"] = D / D_observed
    return ModelFit(
        "fopdt",
        "atv",
        {"Kp": Kp, "tau": tau, "D": D},
        {k: u[k] for k in ("Kp", "tau", "D")},
        checks=checks,
    )


def sopdt_atv(Kp: float, Ku: float, wu: float, D: float, *, gain_unit: str = "y/u") -> ModelFit:
    """SOPDT by Eqs. 32-33 with the dead time ``D`` [s] observed from the response.

    Raises
    ------
    FitError
        No real pair of time constants satisfies both equations.
    """
    g = abs(Kp) * Ku
    if not (math.isfinite(g) and wu > 0 and math.isfinite(D) and D >= 0):
        raise FitError("SOPDT (atv): Kp, Ku, wu or the observed D is not usable")
    s = math.pi - wu * D  # alpha + beta
    if not 0 < s < math.pi:
        raise FitError(f"SOPDT (atv): wu D = {wu * D:.4g} rad leaves no phase for the lags")
    c = 2.0 / g - math.cos(s)  # cos(alpha - beta)
    if 1.0 < c <= 1.0 + 1e-12:  # one lag (beta = 0) up to rounding: the FOPDT's ultimate
        c = 1.0  # point gave 1 + 2.2e-16
    if not -1.0 <= c <= 1.0:
        raise FitError(f"SOPDT (atv): Eqs. 32-33 have no real solution (cos(alpha-beta) = {c:.4g})")
    diff = math.acos(c)
    alpha, beta = 0.5 * (s + diff), 0.5 * (s - diff)
    if not (0 <= beta <= alpha < math.pi / 2):
        raise FitError("SOPDT (atv): Eqs. 32-33 give a negative or infinite time constant")
    tau1, tau2 = math.tan(alpha) / wu, math.tan(beta) / wu
    u = _units(gain_unit)
    return ModelFit(
        "sopdt",
        "atv",
        {"Kp": Kp, "tau1": tau1, "tau2": tau2, "D": D},
        {k: u[k] for k in ("Kp", "tau1", "tau2", "D")},
        checks={"D_observed": D},
    )
