"""One test's figure: the four panels laid out, each drawn under a guard, the text under them."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from ..report import Report, TestResult
from .convergence import _panel_convergence
from .nyquist import _panel_nyquist
from .replay import _panel_replay
from .shared import _guard
from .signals import _panel_test
from .text import _footer, _title

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from ..records import Recording


def _figure(
    report: Report,
    test: TestResult,
    i: int,
    n: int,
    rec: Recording,
    true_values: Mapping[str, float] | None,
    loop: str | None,
) -> Figure:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 9.5), dpi=100)
    uu, yu = test.u_unit, test.y_unit
    outer = fig.add_gridspec(
        3,
        2,
        left=0.065,
        right=0.985,
        top=0.905,
        bottom=0.175,
        height_ratios=[1.25, 1.15, 0.95],
        hspace=0.42,
        wspace=0.2,
    )
    g1 = outer[0, :].subgridspec(2, 1, height_ratios=[1.7, 1], hspace=0.06)
    ay = fig.add_subplot(g1[0])
    au = fig.add_subplot(g1[1], sharex=ay)
    g2 = outer[1, 0].subgridspec(3, 1, hspace=0.12)
    ac = [fig.add_subplot(g2[0])]
    ac += [fig.add_subplot(g2[k], sharex=ac[0]) for k in (1, 2)]
    g3 = outer[1, 1].subgridspec(1, 2, width_ratios=[1.5, 1], wspace=0.04)
    an = fig.add_subplot(g3[0])
    al = fig.add_subplot(g3[1])
    al.set_axis_off()
    g4 = outer[2, :].subgridspec(2, 1, height_ratios=[1.5, 1], hspace=0.06)
    ar = fig.add_subplot(g4[0], sharex=ay)
    ae = fig.add_subplot(g4[1], sharex=ay)

    notes: list[str] = []
    others = [t for t in report.results() if t.index != i]
    _guard(notes, "time-series panel", [ay, au], _panel_test, ay, au, test, rec, others, uu, yu)
    _guard(notes, "convergence panel", ac, _panel_convergence, ac, test, true_values)
    _guard(notes, "Nyquist panel", [an], _panel_nyquist, an, al, test)
    _guard(notes, "replay panel", [ar, ae], _panel_replay, ar, ae, test, rec, yu)
    _title(fig, report, test, i, n, rec, loop)
    _footer(fig, report, test, notes)
    return fig
