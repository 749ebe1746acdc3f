"""The small SVG trends of a batch index: ``Kp`` and ``Ku`` over a loop's history in the catalog."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from .._words import count
from .markup import _missing, _Raw, _records, _table, esc, fmt

#: a trend's scale spans at least this fraction of its values' size: a 0.1 % change is a
#: small step, not a cliff from the bottom of the box to its top
TREND_MIN_SPAN = 0.02


def _trend_scale(lo: float, hi: float) -> tuple[float, float]:
    """The bottom and top of a trend's scale: the values' range, widened about its middle to
    :data:`TREND_MIN_SPAN` of their size when narrower (``(-1, 1)`` for values all 0)."""
    need = TREND_MIN_SPAN * max(abs(lo), abs(hi))
    if hi - lo < need:
        mid = 0.5 * (lo + hi)
        lo, hi = mid - 0.5 * need, mid + 0.5 * need
    if hi == lo:
        lo, hi = lo - 1.0, hi + 1.0
    return lo, hi


def trend_svg(values: Sequence[Any], label: str, *, width: int = 210, height: int = 40) -> str:
    """A small inline SVG line of ``values`` (oldest first; missing ones skipped) with a value
    axis: the bottom and top of its scale written at the left, the scale at least
    :data:`TREND_MIN_SPAN` of the values' size (so that 1.000 to 1.001 shows as the 0.1 % it
    is); an empty string when there is no finite value."""
    pts = [(i, float(v)) for i, v in enumerate(values) if not _missing(v)]
    if not pts:
        return ""
    lo = min(v for _i, v in pts)
    hi = max(v for _i, v in pts)
    bottom, top = _trend_scale(lo, hi)
    n = max(len(values) - 1, 1)
    pad, left = 5.0, 50.0  # the axis labels take the left 50 px

    def xy(i: int, v: float) -> tuple[float, float]:
        x = left + 4 + (width - left - 4 - pad) * (i / n if len(values) > 1 else 0.5)
        y = pad + (height - 2 * pad) * (top - v) / (top - bottom)
        return x, y

    coords = [xy(i, v) for i, v in pts]
    line = " ".join(f"{x:.1f},{y:.1f}" for x, y in coords)
    dots = "".join(f'<circle cx="{x:.1f}" cy="{y:.1f}" r="2"/>' for x, y in coords)
    desc = (
        f"{label} over {count(len(pts), 'test')}: first {fmt(pts[0][1])}, last "
        f"{fmt(pts[-1][1])}, range {fmt(lo)} to {fmt(hi)}; the axis from {fmt(bottom)} to "
        f"{fmt(top)}"
    )
    axis = (
        f'<line x1="{left:.0f}" y1="{pad:.0f}" x2="{left:.0f}" y2="{height - pad:.0f}" '
        'stroke="#8a8a8a"/>'
        f'<g font-size="9" fill="#5b5b5b" text-anchor="end">'
        f'<text x="{left - 3:.0f}" y="{pad + 6:.0f}">{esc(fmt(top))}</text>'
        f'<text x="{left - 3:.0f}" y="{height - pad:.0f}">{esc(fmt(bottom))}</text></g>'
    )
    return (
        f'<svg class="trend" viewBox="0 0 {width} {height}" width="{width}" height="{height}" '
        f'role="img" aria-label="{esc(desc)}"><title>{esc(desc)}</title>'
        f'<rect x="{left:.0f}.5" y="0.5" width="{width - left - 1:.0f}" height="{height - 1}" '
        'fill="none" stroke="#dcdcdc"/>'
        f"{axis}"
        f'<polyline points="{line}" fill="none" stroke="#0b57a4" stroke-width="1.5"/>'
        f'<g fill="#0b57a4">{dots}</g></svg>'
    )


def _trends(base: str, summary: Sequence[Mapping[str, Any]]) -> dict[str, str]:
    """Per loop: its history in the catalog as a small table of SVG trends of Kp and Ku."""
    from ..errors import BatchError, CatalogError
    from ..frames import history_frame

    out: dict[str, str] = {}
    for loop in dict.fromkeys(str(r.get("loop")) for r in summary):
        try:
            h = _records(history_frame(base, loop))
        except (BatchError, CatalogError):
            continue
        ok = [r for r in h if r.get("status") == "ok"]
        rows = []
        for key in ("Kp", "Ku", "Ku_exact"):
            vals = [r.get(key) for r in ok]
            finite = [float(v) for v in vals if v is not None and not _missing(v)]
            if not finite:
                continue
            change = (
                f"{100.0 * (finite[-1] - finite[0]) / abs(finite[0]):+.3g} %"
                if finite[0] != 0
                else ""
            )
            rows.append(
                (
                    key,
                    _Raw(trend_svg(vals, f"{key} of loop {loop}")),
                    fmt(finite[0]),
                    fmt(finite[-1]),
                    change,
                    f"{fmt(min(finite))} to {fmt(max(finite))}",
                )
            )
        if rows:
            out[loop] = _table(
                ("", "trend", "first", "last", "change", "range"),
                rows,
                numeric=(2, 3, 4),
                caption=f"History of the loop in the catalog: {count(len(ok), 'test')}, oldest "
                f"recording first (relayid history {loop}); each trend's axis spans at least "
                f"{100 * TREND_MIN_SPAN:g} % of its values",
            )
    return out
