"""The pages' markup: escaping, the numbers as printed (:func:`fmt`), tables, the style
sheet and the HTML document around a page's body."""

from __future__ import annotations

import html as _html
import math
import numbers
from collections.abc import Iterable, Sequence
from typing import Any

from .._version import __version__

#: significant digits of the numbers on a page (as ``relayid analyze``'s summary)
DIGITS = 5


class _Raw(str):
    """HTML that is inserted as it is (already escaped or built here)."""


def _safe(s: str) -> str:
    """Lone surrogates (a file name's undecodable bytes) as U+FFFD: the page stays UTF-8."""
    return s.encode("utf-8", "surrogateescape").decode("utf-8", "replace")


def esc(x: Any) -> _Raw:
    """``x`` as text, HTML-escaped (quotes too)."""
    if isinstance(x, _Raw):
        return x
    return _Raw(_html.escape(_safe(str(x)), quote=True))


def _missing(x: Any) -> bool:
    if x is None:
        return True
    if isinstance(x, numbers.Real) and not isinstance(x, numbers.Integral):
        return not math.isfinite(float(x))
    return type(x).__name__ in ("NAType", "NaTType")


def fmt(x: Any, digits: int = DIGITS) -> str:
    """A number as the pages print it: floats to ``digits`` significant digits
    (``f"{x:.5g}"``), integers as they are, a missing or non-finite number as an en dash."""
    if _missing(x):
        return "\u2013"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, numbers.Integral):
        return str(int(x))
    if isinstance(x, numbers.Real):
        return f"{float(x):.{digits}g}"
    return _safe(str(x))


def _num(x: Any, digits: int = DIGITS) -> _Raw:
    return esc(fmt(x, digits))


def _interval(lo: Any, hi: Any) -> _Raw:
    if _missing(lo) or _missing(hi):
        return _Raw("")
    return esc(f"[{fmt(lo)}, {fmt(hi)}]")


def _pct(x: Any) -> str:
    return "\u2013" if _missing(x) else f"{100 * float(x):.3g} %"


def _text(x: Any) -> str:
    """A text cell: missing values empty."""
    return "" if _missing(x) else _safe(str(x))


def _table(
    head: Sequence[str],
    rows: Iterable[Sequence[Any]],
    *,
    numeric: Iterable[int] = (),
    wide: Iterable[int] = (),
    cls: str = "",
    caption: str | None = None,
) -> str:
    """A table in a box that scrolls sideways on a narrow screen: cells do not wrap, except
    the ``wide`` (text) columns; ``numeric`` columns are right-aligned.  Cells are escaped
    unless they are :class:`_Raw`."""
    nums, texts = set(numeric), set(wide)
    out = ['<div class="scroll">', f'<table class="{esc(cls)}">' if cls else "<table>"]
    if caption:
        out.append(f"<caption>{esc(caption)}</caption>")
    out.append(
        "<thead><tr>"
        + "".join(f'<th scope="col"{_cl(i, nums, texts)}>{esc(h)}</th>' for i, h in enumerate(head))
        + "</tr></thead><tbody>"
    )
    for r in rows:
        out.append(
            "<tr>"
            + "".join(f"<td{_cl(i, nums, texts)}>{esc(c)}</td>" for i, c in enumerate(r))
            + "</tr>"
        )
    out.append("</tbody></table></div>")
    return "\n".join(out)


def _cl(i: int, nums: set[int], texts: set[int]) -> str:
    return ' class="n"' if i in nums else ' class="w"' if i in texts else ""


_CSS = """
:root { color-scheme: light; --ink: #1b1b1b; --muted: #5b5b5b; --line: #dcdcdc;
  --ok: #17692b; --bad: #a4161a; --okbg: #eef7f0; --badbg: #fbeeee; --warnbg: #fff7e0; }
* { box-sizing: border-box; }
html { -webkit-text-size-adjust: 100%; text-size-adjust: 100%; }
body { margin: 0; color: var(--ink); background: #fff; overflow-wrap: anywhere;
  font: 15px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif; }
main { max-width: 75rem; margin: 0 auto; padding: 1rem 1.25rem 2rem; }
h1 { font-size: 1.45rem; margin: 0.2rem 0 0.3rem; }
h2 { font-size: 1.2rem; margin: 1.8rem 0 0.5rem; padding-bottom: 0.2rem;
  border-bottom: 2px solid var(--line); }
h3 { font-size: 1rem; margin: 1.2rem 0 0.4rem; }
p { margin: 0.35rem 0; }
.muted, caption { color: var(--muted); }
caption { text-align: left; font-size: 0.9em; padding: 0.2rem 0; }
code, .mono { font-family: ui-monospace, "DejaVu Sans Mono", Menlo, Consolas, monospace;
  font-size: 0.92em; word-break: break-all; }
.scroll { overflow-x: auto; max-width: 100%; margin: 0.3rem 0 0.6rem; }
table { border-collapse: collapse; font-variant-numeric: tabular-nums; }
th, td { padding: 0.25rem 0.55rem; border-bottom: 1px solid var(--line); text-align: left;
  vertical-align: top; overflow-wrap: normal; white-space: nowrap; }
td.w { white-space: normal; min-width: 15rem; overflow-wrap: anywhere; }
th { font-weight: 600; background: #f6f6f6; white-space: nowrap; }
td.n, th.n { text-align: right; white-space: nowrap; }
table.kv th { background: none; }
dl.key { display: flex; flex-wrap: wrap; gap: 0.5rem; margin: 0.6rem 0; }
dl.key div { border: 1px solid var(--line); border-radius: 6px; padding: 0.35rem 0.7rem;
  min-width: 8.5rem; }
dl.key dt { font-size: 0.85em; color: var(--muted); }
dl.key dd { margin: 0; font-size: 1.25rem; font-variant-numeric: tabular-nums; }
.box { border-left: 4px solid; padding: 0.45rem 0.8rem; margin: 0.6rem 0; border-radius: 2px; }
.box.ok { border-color: var(--ok); background: var(--okbg); }
.box.refused { border-color: var(--bad); background: var(--badbg); }
.box.note { border-color: #b58a00; background: var(--warnbg); }
.pass { color: var(--ok); font-weight: 600; }
.fail { color: var(--bad); font-weight: 600; }
ul.warnings { padding-left: 1.2rem; margin: 0.3rem 0; }
ul.warnings li { margin: 0.2rem 0; }
figure { margin: 0.6rem 0; }
figure svg { display: block; width: 100%; height: auto; max-width: 68rem; }
figure svg * { stroke-linejoin: round; stroke-linecap: butt; }
svg.trend { display: inline-block; vertical-align: middle; }
footer { margin-top: 2rem; font-size: 0.85em; color: var(--muted); }
a { color: #0b57a4; }
@media (max-width: 40rem) {
  body { font-size: 14px; }
  main { padding: 0.6rem 0.7rem 1.5rem; }
  dl.key div { min-width: 45%; }
  figure { overflow-x: auto; }
  figure svg { min-width: 46rem; }
}
@media print {
  body { font-size: 9.5pt; }
  main { max-width: none; padding: 0; }
  .scroll { overflow: visible; }
  a { color: inherit; text-decoration: none; }
  section.test + section.test { break-before: page; }
  figure, dl.key, .box, tr { break-inside: avoid; }
  h2, h3 { break-after: avoid; }
  th { background: none; }
}
"""


def _document(title: str, body: Sequence[str]) -> str:
    return "\n".join(
        [
            "<!DOCTYPE html>",
            '<html lang="en">',
            "<head>",
            '<meta charset="utf-8">',
            '<meta name="viewport" content="width=device-width, initial-scale=1">',
            f'<meta name="generator" content="relayid {esc(__version__)}">',
            f"<title>{esc(title)}</title>",
            f"<style>{_CSS}</style>",
            "</head>",
            "<body>",
            "<main>",
            *body,
            "</main>",
            "</body>",
            "</html>",
            "",
        ]
    )


def _records(df: Any) -> list[dict[str, Any]]:
    """A DataFrame's rows as dicts (pandas' missing values as None)."""
    rows: list[dict[str, Any]] = df.to_dict("records")
    return [{k: (None if _missing(v) else v) for k, v in r.items()} for r in rows]


def _int(x: Any) -> int | None:
    return None if _missing(x) else int(x)
