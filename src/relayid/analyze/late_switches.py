"""Switches logged late (:func:`_late_switches`): the evidence, under the best output-error
model, that a regular log taken as the controller's scan is coarser than the relay (the
pipeline then analyses the recording again with its switch instants reconstructed)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .. import identify as _identify
from ..records import ModelFit, Recording, RelayTest

#: switches logged late: their spread (after the model) exceeds this fraction of the log
#: interval and three of its standard errors
LATE_SPREAD = 0.05


def _late_switches(rec: Recording, t: RelayTest, best: ModelFit | None) -> dict[str, Any] | None:
    """Evidence that a regular log taken as the controller's scan is coarser than the relay.

    At the scan a logged switch is where the relay switched; on a log of every n-th scan it
    is up to one log interval late, by a different amount at each switch.  Under the
    best-scoring output-error model, the shift of each switch that best explains ``y``'s
    response to it is one Gauss-Newton step of the instant (template ``-dv_j g(t - s_j - D)``).
    A shift common to all switches is the model's dead time.  Late switches show as a spread
    of the shifts within each direction of more than ``LATE_SPREAD`` of the interval and three
    standard errors, or -- when the log interval divides the relay's period, so that every
    switch of a direction sits at the same phase of the log -- as a difference between the
    directions of more than ``LATE_SPREAD`` and four standard errors; a switch is late by less
    than one interval, so a spread beyond half of it, or a difference beyond 1.5 of it, is
    the model's misfit and no evidence.  A model a little off
    can mimic the latter; :func:`analyze` therefore keeps the reanalysis only when it fits
    clearly better.  Returns that evidence, or None.
    """
    from ..fit import STRUCTURES

    samp = t.sampling
    if (
        t.switch_source != "logged"
        or samp is None
        or samp.scan_s is not None
        or not samp.signals["u"].regular
    ):
        return None
    if best is None or best.structure not in ("fopdt", "sopdt"):
        return None
    dt_u = samp.signals["u"].interval_s
    pu = float(np.median([p.length for p in t.periods]))
    if not (dt_u > 0 and pu / dt_u < 1000):
        return None
    structure = best.structure
    x = np.array([float(best.params[k]) for k in STRUCTURES[structure]])
    got = _switch_shifts(rec, t, structure, x)
    if got is None:
        return None
    shift, se, up = got
    sh, upm = np.array(shift), np.array(up)
    if upm.sum() < 3 or (~upm).sum() < 3:
        return None
    res = np.r_[sh[upm] - np.median(sh[upm]), sh[~upm] - np.median(sh[~upm])]
    spread = float(1.4826 * np.median(np.abs(res)))
    se_med = float(np.median(se))
    # the relay's period is a whole number of scans: when the log interval divides it, every
    # switch of a direction is late by the same amount, and only the duty cycle shows it
    duty = float(np.median(sh[upm]) - np.median(sh[~upm]))
    se_duty = se_med * math.sqrt(math.pi / 2 * (1 / upm.sum() + 1 / (~upm).sum()))
    # a switch logged late is late by less than one log interval: shifts beyond that are the
    # model's misfit (a nonlinear plant, a wrong structure), not the log
    varying = LATE_SPREAD * dt_u < spread <= 0.5 * dt_u and spread > 3.0 * se_med
    constant = LATE_SPREAD * dt_u < abs(duty) <= 1.5 * dt_u and abs(duty) > 4.0 * max(
        se_duty, spread
    )
    if varying or constant:
        what = (
            f"late by a varying {spread:.3g} s (robust spread, {spread / se_med:.3g} standard "
            "errors)"
            if varying
            else f"late by {abs(duty):.3g} s more in one direction than in the other (every "
            "switch at the same phase of the log)"
        )
        return {
            "spread_s": spread,
            "duty_shift_s": duty,
            "log_interval_s": dt_u,
            "stderr_s": se_med,
            "reason": f"under the {structure} model the logged switches are {what}: the log is "
            "coarser than the relay, so its switch instants were reconstructed",
        }
    return None


def _switch_shifts(
    rec: Recording, t: RelayTest, structure: str, x: np.ndarray
) -> tuple[list[float], list[float], list[bool]] | None:
    """For each logged switch of ``t`` (with at least 3 samples of ``y`` after it), the shift
    [s] that best explains ``y``'s response to it under the model ``(structure, x)`` -- one
    Gauss-Newton step of the instant, template ``-dv_j g(t - s_j - D)`` -- its standard error
    [s], and whether it rises; None without at least 6 of them."""
    from ..fit import event_input, event_response, step_and_impulse

    D = max(float(x[-1]), 0.0)
    start, _steady = _identify.fit_start(rec, t)
    ev = event_input(rec.u.t, rec.u.values, t.u0, start, t.end)
    yw = rec.y_logged.window(start, t.end)
    ty, r = yw.t, yw.values - t.y0
    r = r - event_response(structure, x, ev.t, ev.dv, ty)
    s0 = np.sort(np.r_[t.switches_up, t.switches_down])
    j = np.clip(np.searchsorted(ev.t, s0), 0, max(ev.t.size - 1, 0))
    if ev.t.size == 0:
        return None
    dv = ev.dv[j]
    a = np.searchsorted(ty, s0 + D)
    b = np.r_[a[1:], ty.size]
    s2 = float(r @ r) / max(r.size, 1)
    shift, se, up = [], [], []
    for k in range(s0.size):
        tt = ty[a[k] : b[k]]
        if tt.size < 3:
            continue
        _S, g = step_and_impulse(structure, x, tt - s0[k] - D)
        gj = -dv[k] * g
        den = float(gj @ gj)
        if den > 0:
            shift.append(float(gj @ r[a[k] : b[k]]) / den)
            se.append(math.sqrt(s2 / den))
            up.append(bool(dv[k] > 0))
    return (shift, se, up) if len(shift) >= 6 else None
