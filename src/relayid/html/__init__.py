"""Post-mortem pages: one self-contained HTML file per report, and a batch's index (issue 17).

:func:`write_page` writes a report as one HTML file that needs nothing else: no network, no
scripts, no external fonts or stylesheets (one inline ``<style>``), the post-mortem figure of
:mod:`relayid.plot` inline as SVG (without matplotlib the page says so and has no figure).  It
holds the key numbers, the recommendation and its reason (or relayid's refusal, as the report
states it), the estimates with their 95 % intervals, the periods, the models with relayid's
checks, the tuning with its margins, the warnings, and the source: the inputs' SHA-256, the
relayid version and the report schema.  It reads on a phone (tables scroll sideways in their
own box) and prints (``@media print``).

:func:`write_batch_html` writes ``index.html`` in a batch's output folder: one row per input x
loop x test of the summary (status, ``Kp``, ``Ku``, ``wu``, the recommended model, the
warnings, a link to the test on its report's page) and, per loop, a small SVG trend of ``Kp``
and ``Ku`` over the loop's history in the catalog; each report's page is written next to it
(``reports/<name>.html``).

Every number comes from the :class:`~relayid.report.Report` through its accessors (the frames
of :mod:`relayid.frames`, :meth:`~relayid.report.Report.models`), printed by :func:`fmt` (five
significant digits, as the terminal summary); every text from the report is HTML-escaped.
Files are written atomically (:mod:`relayid._fs`).  pandas and matplotlib are imported inside
the functions.

The modules (issue 37): :mod:`.markup` (escaping, :func:`fmt`, tables, the style sheet and
the document), :mod:`.figures` (the figure as inline SVG), :mod:`.sections` and
:mod:`.tables` (a page's parts), :mod:`.page` (the page of a report), :mod:`.trends` (a
loop's SVG trends), :mod:`.index` (the batch index's markup) and :mod:`.batch` (writing a
batch's index and pages).
"""

from __future__ import annotations

from .batch import BatchPages, batch_page, page_rel, write_batch_html
from .figures import figure_svgs
from .index import index_html
from .markup import DIGITS, fmt
from .markup import esc as esc
from .page import check_page_target, page_html, write_page
from .trends import TREND_MIN_SPAN as TREND_MIN_SPAN
from .trends import trend_svg

__all__ = [
    "DIGITS",
    "BatchPages",
    "batch_page",
    "check_page_target",
    "page_rel",
    "figure_svgs",
    "fmt",
    "index_html",
    "page_html",
    "trend_svg",
    "write_batch_html",
    "write_page",
]
