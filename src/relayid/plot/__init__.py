"""Post-mortem figures of a relay test (issue 7): the report and the recording, at a glance.

:func:`plot_report` draws one figure per relay test of a report (``tests[]``) and writes it as
PNG, SVG or PDF (by the suffix).  Each figure has four panels:

1. ``y`` and ``u`` against time: the test window, the baseline ``(u0, y0)`` and the span it was
   taken from, the rising and falling switches, the accepted periods shaded (alternately, so each
   one shows) and the rejected stretches in red with their reason;
2. the convergence of ``Kp``, ``Ku`` and ``wu`` with the number of periods, with the 95 %
   interval as a band, the final value as a dashed line and, when given, the true value;
3. the Nyquist plot of the measured frequency-response points (harmonics ``k``, 95 % error bars),
   the steady-state gain, the describing-function and exact ultimate points and the fitted
   models' curves (the recommended one in black);
4. the recommended model simulated on the logged ``u`` (the output-error fit's simulator,
   :func:`relayid.fit.simulate_output`) against the measured ``y``, with the residuals.

The estimates with their intervals, the recommended model and the warnings are printed under
the panels.  A panel whose report fields are missing says so instead of failing.

matplotlib is the optional extra ``relayid[plot]``; it is imported only inside these functions
(the figures are :class:`matplotlib.figure.Figure` objects on the Agg canvas: no pyplot, no
global state, no display needed).  Without it, :class:`~relayid.errors.MissingExtraError`.

The modules (issue 37): :mod:`.files` (the entry points: figures as files and objects),
:mod:`.figure` (one test's figure laid out), one module per panel (:mod:`.signals`,
:mod:`.convergence`, :mod:`.nyquist`, :mod:`.replay`), :mod:`.text` (the title and the text
under the panels) and :mod:`.shared` (matplotlib, the formats, colours and a test's values).
"""

from __future__ import annotations

from .files import figure_labels as figure_labels
from .files import figure_pngs as figure_pngs
from .files import figure_targets as figure_targets
from .files import make_figures, plot_batch, plot_report
from .shared import FIGURE_FORMATS, figure_format, require_matplotlib
from .text import _time_label as _time_label

__all__ = [
    "FIGURE_FORMATS",
    "figure_format",
    "make_figures",
    "plot_batch",
    "plot_report",
    "require_matplotlib",
]
