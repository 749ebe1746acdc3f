"""Panel 1: ``y`` and ``u`` against time, the window, the baseline, the switches, the accepted
periods and the rejected stretches."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..report import TestResult
from .shared import _ACCEPTED, _REJECTED, _g, _label, _relay, _span, _thin, _window
from .text import _time_label

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

    from ..records import Recording
    from ..results import PeriodBounds, RelaySettings, TestSpan


def _short_reason(reason: str) -> str:
    head = reason.split(":")[0].split("(")[0].strip()
    return head if len(head) <= 24 else head[:23] + "…"


def _panel_test(
    ay: Axes,
    au: Axes,
    test: TestResult,
    rec: Recording,
    others: Sequence[TestResult],
    uu: str | None,
    yu: str | None,
) -> None:
    lo, hi = _span(test, rec)
    relay = _relay(test)
    periods = test.periods
    uv = _draw_signals(ay, au, rec, relay, lo, hi)
    # accepted periods, alternately shaded; rejected stretches in red with their reason
    _shade_accepted(ay, au, periods.bounds_s)
    _shade_rejected(ay, au, periods.rejected, hi - lo)
    _mark_window(ay, au, _window(test), relay)
    _mark_switches(au, periods, relay, uv)
    _shade_others(ay, au, others)
    ay.set_xlim(lo, hi)
    _headroom(ay, top=0.45, bottom=0.25)
    _headroom(au, top=0.35, bottom=0.35)
    ay.set_ylabel(_label("y", yu))
    au.set_ylabel(_label("u", uu))
    au.set_xlabel(_time_label(rec))
    ay.tick_params(labelbottom=False)
    ay.set_title(
        "(1) the test: accepted periods shaded, rejected ones hatched with their reason",
        loc="left",
        fontsize=9.5,
    )
    for ax in (ay, au):
        _legend_clear_of_traces(ax, ax.legend(loc="upper right", fontsize=7, ncol=6))


def _legend_clear_of_traces(ax: Axes, legend: Any) -> None:
    """Raise the top of ``ax`` until its data lie below ``legend`` (a strip across the top):
    the legends of panel 1 covered the peaks of y and the rising switches of u."""
    if legend is None:
        return
    try:
        box = legend.get_window_extent()
        axes_box = ax.get_window_extent()
    except (AttributeError, RuntimeError, ValueError):  # no renderer: as drawn
        return
    if not axes_box.height > 0:
        return
    # the legend's share of the height, with a margin of 6 px below it
    share = (axes_box.y1 - box.y0 + 6.0) / axes_box.height
    if not 0.0 < share < 0.75:
        return
    lo, top = ax.get_ylim()
    # the lines in data coordinates (not axvline's 0..1 of the axes)
    ys = [
        np.asarray(line.get_ydata(), float)
        for line in ax.get_lines()
        if line.get_transform() == ax.transData
    ]
    finite = [float(np.nanmax(y)) for y in ys if y.size and np.isfinite(y).any()]
    data_top = max(finite, default=None)
    if data_top is None or not math.isfinite(data_top) or not data_top > lo:
        return
    needed = lo + (data_top - lo) / (1.0 - share)
    if needed > top:
        ax.set_ylim(lo, needed)


def _draw_signals(
    ay: Axes, au: Axes, rec: Recording, relay: RelaySettings | None, lo: float, hi: float
) -> np.ndarray:
    """y and the setpoint on ``ay``, u on ``au`` (thinned to the span), their baselines; the u
    values drawn."""
    ty, yv = _thin(rec.y.t, rec.y.values, lo, hi)
    tu, uv = _thin(rec.u.t, rec.u.values, lo, hi)
    ay.plot(ty, yv, color="tab:blue", lw=1.0, label=f"y ({rec.y.name})", zorder=3)
    if rec.sp is not None and len(rec.sp):
        ts, sv = _thin(rec.sp.t, rec.sp.values, lo, hi)
        ay.plot(ts, sv, color="0.45", lw=0.8, label=f"setpoint ({rec.sp.name})", zorder=2)
    au.plot(tu, uv, color="tab:orange", lw=1.0, drawstyle="steps-post", label=f"u ({rec.u.name})")
    if relay is not None:
        y0, u0 = relay.y0, relay.u0
        ay.axhline(y0, color="k", ls="--", lw=0.8, label=f"baseline y0 = {_g(y0)}", zorder=2)
        au.axhline(u0, color="k", ls="--", lw=0.8, label=f"baseline u0 = {_g(u0)}")
    return uv


def _shade_accepted(ay: Axes, au: Axes, bounds: Sequence[Sequence[float]]) -> None:
    """The accepted periods, alternately shaded, on both axes."""
    for k, (s, e) in enumerate(bounds):
        for ax in (ay, au):
            ax.axvspan(
                s,
                e,
                color=_ACCEPTED[0],
                alpha=_ACCEPTED[1 + k % 2],
                lw=0,
                label="accepted period" if k == 0 and ax is ay else None,
            )


def _shade_rejected(
    ay: Axes, au: Axes, rejected: Sequence[tuple[int, float, float, str]], width: float
) -> None:
    """The rejected stretches hatched in red, each tagged R# (and its reason, if it is wide
    enough) at the foot of ``ay``."""
    for k, (_index, s, e, reason) in enumerate(rejected):
        for ax in (ay, au):
            ax.axvspan(
                s,
                e,
                facecolor=_REJECTED,
                alpha=0.16,
                hatch="//",
                edgecolor=_REJECTED,
                lw=0,
                label="rejected (R#, reasons below)" if k == 0 and ax is ay else None,
            )
        tag = f"R{k + 1}"
        if (e - s) >= 0.12 * width:
            tag += " " + _short_reason(reason)
        ay.text(
            0.5 * (s + e),
            0.03,
            tag,
            transform=ay.get_xaxis_transform(),
            ha="center",
            va="bottom",
            fontsize=7,
            color="#8b0000",
            fontweight="bold",
            clip_on=True,
            zorder=5,
        )


def _mark_window(ay: Axes, au: Axes, w: TestSpan | None, relay: RelaySettings | None) -> None:
    """The test window (lines on both axes) and the baseline span (shaded on ``au``)."""
    if w is not None:
        for ax in (ay, au):
            for j, x in enumerate((w.start_s, w.end_s)):
                label = "test window" if j == 0 and ax is ay else None
                ax.axvline(x, color="k", lw=1.1, zorder=4, label=label)
    bspan = relay.baseline_span_s if relay is not None else None
    if relay is not None and bspan:
        au.axvspan(
            bspan[0],
            bspan[1],
            color="tab:blue",
            alpha=0.08,
            lw=0,
            label=f"baseline span ({relay.baseline_source})",
        )


def _mark_switches(
    au: Axes, periods: PeriodBounds, relay: RelaySettings | None, uv: np.ndarray
) -> None:
    """The switching instants on u: rising at the relay's high level, falling at its low."""
    up, dn = periods.switches_up_s, periods.switches_down_s
    if up:
        au.plot(
            up,
            [relay.u_high if relay is not None else np.nanmax(uv)] * len(up),
            ls="none",
            marker="^",
            ms=4,
            color="tab:red",
            label="rising switch",
            zorder=5,
        )
    if dn:
        au.plot(
            dn,
            [relay.u_low if relay is not None else np.nanmin(uv)] * len(dn),
            ls="none",
            marker="v",
            ms=4,
            color="tab:purple",
            label="falling switch",
            zorder=5,
        )


def _shade_others(ay: Axes, au: Axes, others: Sequence[TestResult]) -> None:
    """The windows of the recording's other relay tests, shaded grey."""
    for k, o in enumerate(others):
        ow = _window(o)
        if ow is None:
            continue
        for ax in (ay, au):
            ax.axvspan(
                ow.start_s,
                ow.end_s,
                color="0.5",
                alpha=0.12,
                lw=0,
                label="other relay test" if k == 0 and ax is ay else None,
            )


def _headroom(ax: Axes, top: float, bottom: float) -> None:
    a, b = ax.get_ylim()
    d = (b - a) or 1.0
    ax.set_ylim(a - bottom * d, b + top * d)
