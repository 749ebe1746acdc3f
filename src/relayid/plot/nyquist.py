"""Panel 3: the Nyquist plot of the measured frequency-response points, the ultimate points and
the fitted models' curves."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import RelayIdError
from ..report import TestResult
from .shared import _METHOD_STYLE, _STRUCT_COLOR, _g, _label, _note, _num, _relay, _unit, _value

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

    from ..results import ResponsePoint


def _model_curves(test: TestResult) -> list[tuple[str, str, Any, bool]]:
    """(structure, method, Plant, recommended?) of each model in the report, recommended last."""
    from ..fit import model_plant

    best = test.recommended
    key = (best.structure, best.method) if best is not None else (None, None)
    out, seen = [], set()
    for m in test.fits:
        k = (m.structure, m.method)
        if k in seen or any(math.isnan(v) for v in m.params.values()):
            continue
        try:
            plant = model_plant(m.structure, m.params)
        except (KeyError, ValueError, RelayIdError):
            continue
        seen.add(k)
        out.append((m.structure, m.method, plant, k == key))
    if best is not None and best.structure and key not in seen and best.params:
        try:
            plant = model_plant(best.structure, best.params)  # type: ignore[arg-type]
            out.append((best.structure, best.method, plant, True))
        except (KeyError, ValueError, TypeError, RelayIdError):
            pass
    out.sort(key=lambda c: c[3])
    return out


def _sign(test: TestResult) -> float:
    """-1 for a reverse-acting loop (a positive gain: the ultimate point at -1/Ku), else 1."""
    relay = _relay(test)
    return -1.0 if (relay.action if relay is not None else "reverse") != "direct" else 1.0


def _panel_nyquist(ax: Axes, al: Axes, test: TestResult) -> None:
    gain_unit = _unit(test, "Kp")
    sign = _sign(test)
    box: list[complex] = [0j]
    pts = [p for p in test.frequency_response if p.w]
    _nyquist_models(ax, test, np.array([p.w for p in pts]))
    if pts:
        box += _nyquist_points(ax, pts)
    else:
        _note(ax, "no frequency response in the report")
    box += _nyquist_ultimate(ax, test, sign)
    _nyquist_kp_and_limits(ax, _value(test, "Kp"), np.array(box))
    ax.axhline(0, color="0.6", lw=0.6, zorder=1)
    ax.axvline(0, color="0.6", lw=0.6, zorder=1)
    ax.set_xlabel(_label("Re G(jw)", gain_unit), fontsize=8)
    ax.set_ylabel(_label("Im G(jw)", gain_unit), fontsize=8)
    ax.tick_params(labelsize=7)
    ax.set_aspect("equal", adjustable="box")
    ax.set_title("(3) Nyquist: harmonics, ultimate points, models", loc="left", fontsize=9.5)
    h, lab = ax.get_legend_handles_labels()
    al.legend(h, lab, loc="center left", fontsize=7, frameon=False, borderaxespad=0.0)


def _nyquist_models(ax: Axes, test: TestResult, w_pts: np.ndarray) -> None:
    """The Nyquist curve of each model in the report, the recommended one bold, from 1e-3 of
    the lowest measured frequency (or ``wu``) to 1.3 times the highest."""
    wu = _value(test, "wu")
    w_ref = float(w_pts.min()) if w_pts.size else (wu if math.isfinite(wu) else 1.0)
    w_top = float(w_pts.max()) * 1.3 if w_pts.size else 10 * w_ref
    w = np.geomspace(w_ref * 1e-3, w_top, 1500)
    for structure, method, plant, best in _model_curves(test):
        G = plant.freqresp(w)
        ax.plot(
            G.real,
            G.imag,
            color="k" if best else _STRUCT_COLOR.get(structure, "0.4"),
            ls="-" if best else _METHOD_STYLE.get(method, "-"),
            lw=2.0 if best else 1.1,
            label=f"{structure.upper()} ({method})" + (", recommended" if best else ""),
            zorder=4 if best else 3,
        )


def _nyquist_points(ax: Axes, pts: Sequence[ResponsePoint]) -> list[complex]:
    """The measured harmonics with their 95 % bars (the first three labelled ``k=``); the
    corners of the bars, for the limits."""
    re = np.array([p.G.real for p in pts])
    im = np.array([p.G.imag for p in pts])
    se = np.array([1.96 * _num(p.stderr) for p in pts])
    se = np.where(np.isfinite(se), se, 0.0)
    ax.errorbar(
        re,
        im,
        xerr=se,
        yerr=se,
        fmt="o",
        ms=5,
        color="tab:blue",
        mec="k",
        mew=0.5,
        ecolor="tab:blue",
        capsize=2,
        label="measured G(j k w0) ± 95 %",
        zorder=6,
    )
    for p, x, y in list(zip(pts, re, im, strict=True))[:3]:  # the rest crowd the origin
        ax.annotate(
            f"k={p.k}",
            (x, y),
            xytext=(4, 3),
            textcoords="offset points",
            fontsize=6.5,
            color="tab:blue",
        )
    box = [complex(x + s, y + s) for x, y, s in zip(re, im, se, strict=True)]
    box += [complex(x - s, y - s) for x, y, s in zip(re, im, se, strict=True)]
    return box


def _nyquist_ultimate(ax: Axes, test: TestResult, sign: float) -> list[complex]:
    """The describing function's and the exact ultimate points ``sign/Ku`` on the real axis;
    the points drawn, for the limits."""
    box: list[complex] = []
    ku_df = _value(test, "Ku")
    if math.isfinite(ku_df) and ku_df > 0:
        x = sign / ku_df
        ax.plot(
            [x],
            [0],
            "s",
            ms=7,
            mfc="none",
            mec="tab:red",
            mew=1.5,
            zorder=7,
            label=f"describing function, Ku = {_g(ku_df)}",
        )
        box.append(complex(x, 0))
    ult = test.ultimate
    ku = ult.Ku if ult is not None else math.nan
    if math.isfinite(ku) and ku > 0:
        x = sign / ku
        ax.plot(
            [x],
            [0],
            "*",
            ms=12,
            color="gold",
            mec="k",
            mew=0.7,
            zorder=8,
            label=f"exact ultimate point, Ku = {_g(ku)}",
        )
        box.append(complex(x, 0))
    return box


def _nyquist_kp_and_limits(ax: Axes, kp: float, b: np.ndarray) -> None:
    """The static gain on the real axis (an arrow towards it when it lies far outside the
    points ``b``), and equal-aspect limits around what is drawn."""
    xr = (float(b.real.min()), float(b.real.max()))
    yr = (float(b.imag.min()), float(b.imag.max()))
    ext = max(xr[1] - xr[0], yr[1] - yr[0], 1e-12)
    if math.isfinite(kp):
        if kp - xr[1] <= 1.5 * ext and xr[0] - kp <= 1.5 * ext:
            ax.plot(
                [kp],
                [0],
                "D",
                ms=6,
                color="tab:green",
                mec="k",
                mew=0.5,
                zorder=7,
                label=f"Kp = {_g(kp)} (area ratio)",
            )
            xr = (min(xr[0], kp), max(xr[1], kp))
        else:  # far outside the harmonics: an arrow towards it
            ax.annotate(
                f"Kp = {_g(kp)} →" if kp > 0 else f"← Kp = {_g(kp)}",
                xy=(0.99 if kp > 0 else 0.01, 0.52),
                xycoords="axes fraction",
                ha="right" if kp > 0 else "left",
                fontsize=7.5,
                color="tab:green",
            )
    ext = max(xr[1] - xr[0], yr[1] - yr[0], 1e-12)
    cx, cy = 0.5 * (xr[0] + xr[1]), 0.5 * (yr[0] + yr[1])
    half = 0.62 * ext
    ax.set_xlim(cx - 1.25 * half, cx + 1.25 * half)
    ax.set_ylim(cy - half, cy + half)
