"""Panel 4: the recommended model simulated on the logged ``u`` against the measured ``y``."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..report import TestResult
from .shared import _g, _label, _note
from .signals import _headroom, _legend_clear_of_traces

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

    from ..records import Recording


def _panel_replay(ar: Axes, ae: Axes, test: TestResult, rec: Recording, yu: str | None) -> None:
    from matplotlib.ticker import MaxNLocator

    ae.set_xlabel("time [s]")
    ar.set_ylabel(_label("y", yu))
    ae.set_ylabel(_label("residual", yu), fontsize=8)
    ar.tick_params(labelbottom=False)
    best = test.recommended
    title = "(4) the recommended model simulated on the logged u"
    if best is None or not best.structure or not best.params:
        ar.set_title(title, loc="left", fontsize=9.5)
        trust = test.trust
        _note(
            ar,
            "no model is recommended: none passes relayid's own checks"
            if trust is not None and trust.reason
            else "no recommended model in the report",
        )
        return
    structure, params = best.structure, best.params
    data, meas, model, fq = _replay(test, rec, structure, params, best.method)
    resid = meas - model
    ar.plot(data.ty, meas, color="tab:blue", lw=1.0, label="measured y")
    ps = ", ".join(f"{k}={_g(v)}" for k, v in params.items())
    ar.plot(
        data.ty,
        model,
        color="k",
        lw=1.0,
        ls="--",
        label=f"{structure.upper()} ({best.method}): {ps}",
    )
    big = float(np.max(np.abs(resid))) if resid.size else 0.0
    exp = int(math.floor(math.log10(big))) if big > 0 and math.isfinite(big) else 0
    if abs(exp) >= 3:  # the power of ten in the label, not in an offset text over the panel
        ae.plot(data.ty, resid / 10.0**exp, color="tab:red", lw=0.8)
        ae.set_ylabel(_label(f"resid. x1e{exp}", yu), fontsize=8)
    else:
        ae.plot(data.ty, resid, color="tab:red", lw=0.8)
    ae.axhline(0, color="0.5", lw=0.6)
    rms = float(np.sqrt(np.mean(resid**2))) if resid.size else math.nan
    if fq.get("fit_percent") is not None:
        title += f": fit {_g(float(fq['fit_percent']), 6)} %, rms {_g(rms, 3)}"
    else:
        title += f": rms residual {_g(rms, 3)}"
    ar.set_title(title, loc="left", fontsize=9.5)
    _headroom(ar, top=0.35, bottom=0.08)
    _legend_clear_of_traces(ar, ar.legend(loc="upper right", fontsize=7, ncol=2, framealpha=0.85))
    ae.tick_params(labelsize=7)
    ae.set_xlabel("time [s]")
    ae.yaxis.set_major_locator(MaxNLocator(3))
    ar.yaxis.set_major_locator(MaxNLocator(4))


def _replay(
    test: TestResult,
    rec: Recording,
    structure: str,
    params: Mapping[str, float | None],
    method: str,
) -> tuple[Any, np.ndarray, np.ndarray, Mapping[str, Any]]:
    """The output-error fit's data (its window as relayid.identify takes it: from the steady
    baseline, or else from the first settled period, the model at rest at (u0, y0) before the
    start), the measured y and the model's output on it (with the fit's offset), and the
    model's fit quality."""
    from .. import fit as _fit

    relay = test.relay
    u0, y0 = relay.u0, relay.y0
    bspan = relay.baseline_span_s
    steady = bool(bspan) and "pre-test" in str(relay.baseline_source or "")
    start = float(bspan[0]) if steady and bspan else float(rec.u.t[0])
    bounds = test.periods.bounds_s
    fit_from = start if steady or not bounds else float(bounds[0][0])
    end = test.span.end_s
    data = _fit.output_error_data(
        rec.u.t,
        rec.u.values,
        rec.y.t,
        rec.y.values,
        u0=u0,
        y0=y0,
        start=start,
        end=end,
        fit_from=fit_from,
        max_samples=12000,
    )
    x = np.array([float(params[k]) for k in _fit.STRUCTURES[structure]])  # type: ignore[arg-type]
    ym = _fit.simulate_output((structure, x), data)
    offset, fq = 0.0, dict[str, Any]()
    for m in test.fits:
        if m.structure == structure and m.method == method:
            fq = dict(m.fit_quality or {})
            offset = float(fq.get("y_offset") or 0.0)
    model: np.ndarray = y0 + ym + offset  # the fit's residual is sim - y + offset
    meas: np.ndarray = y0 + data.y
    return data, meas, model, fq
