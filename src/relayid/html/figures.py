"""The post-mortem figure on a page: :mod:`relayid.plot`'s figures as inline SVG, or the note
saying why a page has none."""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

from ..errors import MissingExtraError, RelayIdError
from ..report import Report
from .markup import esc

if TYPE_CHECKING:  # pragma: no cover
    from ..records import Recording


_NO_MPL = "The figure is not included: matplotlib is not installed (pip install 'relayid[plot]')."

_PROLOG = re.compile(r"\A.*?(?=<svg\b)", re.S)

_METADATA = re.compile(r"<metadata>.*?</metadata>\s*", re.S)

_SIZE = re.compile(r'\s(?:width|height)="[^"]*"')

_SVG_STYLE = re.compile(r"<style[^>]*>.*?</style>\s*", re.S)


def _inline_svg(svg: str, label: str) -> str:
    """matplotlib's SVG document as an element of the page: no XML prolog or DOCTYPE, no RDF
    metadata, scaled by CSS (width/height off the root, its viewBox kept), and no ``<style>``
    of its own (in HTML a style sheet applies to the whole page: the page's CSS has its rule,
    ``* {stroke-linejoin: round; stroke-linecap: butt}``, for the figure only)."""
    svg = _METADATA.sub("", _PROLOG.sub("", svg, count=1), count=1)
    svg = _SVG_STYLE.sub("", svg)
    head_end = svg.index(">")
    root = _SIZE.sub("", svg[:head_end])
    return f'{root} role="img" aria-label="{esc(label)}"{svg[head_end:]}'


def figure_svgs(report: Report, recording: Recording, *, loop: str | None = None) -> list[str]:
    """The post-mortem figures of ``report`` (one per test entry, drawn by
    :func:`relayid.plot.make_figures`) as inline ``<svg>`` elements (text as text).

    Raises
    ------
    MissingExtraError
        matplotlib is not installed.
    """
    import io

    from ..plot import make_figures, require_matplotlib

    mpl = require_matplotlib()
    figs = make_figures(report, recording, loop=loop)
    out = []
    for i, f in enumerate(figs):
        buf = io.StringIO()
        with mpl.rc_context({"svg.fonttype": "none", "svg.hashsalt": f"relayid-{i}"}):
            f.savefig(buf, format="svg", metadata={"Creator": "relayid", "Date": None})
        out.append(_inline_svg(buf.getvalue(), f"post-mortem figure of test entry {i}"))
    return out


def _figures_or_note(
    report: Report, recording: Recording | None, loop: str | None
) -> tuple[list[str] | None, str | None]:
    if recording is None:
        return None, "The figure is not included: the recording was not given."
    try:
        return figure_svgs(report, recording, loop=loop), None
    except MissingExtraError:
        return None, _NO_MPL
    except (KeyError, TypeError, ValueError, IndexError, ArithmeticError, RelayIdError) as err:
        return None, f"The figure could not be drawn: {' '.join(str(err).split())}"
