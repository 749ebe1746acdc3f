"""What the figures' parts share: matplotlib (the optional extra), the file formats, the
colours and line styles, a panel's guard and note, and a test's values as numbers."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ConfigError, MissingExtraError, RelayIdError
from ..report import TestResult

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes

    from ..records import Recording
    from ..results import RelaySettings, TestSpan


#: figure suffix -> matplotlib format
FIGURE_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}

_MISSING = "plotting needs matplotlib, the optional extra: pip install 'relayid[plot]'"

_STRUCT_COLOR = {
    "fopdt": "tab:orange",
    "sopdt": "tab:green",
    "ipdt": "tab:purple",
    "foipdt": "tab:brown",
}


_METHOD_STYLE = {"atv": ":", "frequency": "-.", "output-error": "--"}

_ACCEPTED = ("#2ca02c", 0.07, 0.15)  # colour, alternating alphas

_REJECTED = "#d62728"


def require_matplotlib() -> Any:
    """The ``matplotlib`` module, or :class:`~relayid.errors.MissingExtraError` naming the extra."""
    try:
        import matplotlib
        from matplotlib.figure import Figure  # noqa: F401
    except ImportError as err:
        raise MissingExtraError(_MISSING) from err
    return matplotlib


def figure_format(path: str | os.PathLike[str]) -> str:
    """``"png"``, ``"svg"`` or ``"pdf"`` from the suffix of ``path`` (else ConfigError)."""
    suffix = os.path.splitext(os.fspath(path))[1].lower()
    try:
        return FIGURE_FORMATS[suffix]
    except KeyError:
        raise ConfigError(
            f"{os.fspath(path)}: a figure must end in .png, .svg or .pdf, not {suffix or '(none)'}"
        ) from None


def _guard(notes: list[str], what: str, axes: Sequence[Axes], fn: Any, *args: Any) -> None:
    """Draw a panel; a report that lacks (or has malformed) fields gets a note, not a crash."""
    try:
        fn(*args)
    except (KeyError, TypeError, ValueError, IndexError, ArithmeticError, RelayIdError) as err:
        msg = f"{what} not drawn: {type(err).__name__}: {err}"
        notes.append(msg)
        for ax in axes:
            ax.cla()
        _note(axes[0], msg)


def _note(ax: Axes, text: str) -> None:
    ax.text(
        0.5,
        0.5,
        text,
        transform=ax.transAxes,
        ha="center",
        va="center",
        fontsize=9,
        color="0.35",
        wrap=True,
    )


def _label(name: str, unit: str | None) -> str:
    return f"{name} [{unit}]" if unit else name


def _g(x: Any, digits: int = 4) -> str:
    if x is None:
        return "-"
    if isinstance(x, (int, float)):
        if not math.isfinite(x):
            return "-"
        return f"{x:.{digits}g}"
    return str(x)


def _num(x: Any) -> float:
    """A float from a report number (None -> NaN)."""
    return math.nan if x is None else float(x)


def _value(test: TestResult, key: str) -> float:
    """The value of estimate ``key`` (NaN: absent or null)."""
    e = test.estimates.get(key)
    return e.value if e is not None else math.nan


def _thin(
    t: np.ndarray, v: np.ndarray, lo: float, hi: float, n: int = 3000
) -> tuple[np.ndarray, np.ndarray]:
    """The samples in ``[lo, hi]``, min/max-decimated to about ``2 n`` points when there are
    many more (hours of a historian log draw fast and look the same)."""
    i0, i1 = np.searchsorted(t, [lo, hi])
    i0, i1 = max(int(i0) - 1, 0), min(int(i1) + 1, t.size)
    t, v = t[i0:i1], v[i0:i1]
    if t.size <= 4 * n:
        return t, v
    edges = np.linspace(0, t.size, n + 1).astype(int)
    out_t, out_v = [], []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        seg = v[a:b]
        j, k = int(np.argmin(seg)), int(np.argmax(seg))
        for m in sorted((j, k)):
            out_t.append(t[a + m])
            out_v.append(seg[m])
    return np.asarray(out_t), np.asarray(out_v)


def _unit(test: TestResult, key: str) -> str | None:
    """The unit of estimate ``key`` (None: absent)."""
    e = test.estimates.get(key)
    return e.unit if e is not None else None


def _relay(test: TestResult) -> RelaySettings | None:
    """The test's relay; None where the entry has none (or a malformed one)."""
    try:
        return test.relay
    except (KeyError, TypeError, ValueError):
        return None


def _window(test: TestResult) -> TestSpan | None:
    """The test's window; None where the entry has none (or a malformed one)."""
    try:
        return test.span
    except (KeyError, TypeError, ValueError):
        return None


def _span(test: TestResult, rec: Recording) -> tuple[float, float]:
    """The time range shown: the test window and the baseline span before it, plus 4 %."""
    tmin = float(min(rec.u.t[0], rec.y.t[0]))
    tmax = float(max(rec.u.t[-1], rec.y.t[-1]))
    w = _window(test)
    if w is None:
        return tmin, tmax
    relay = _relay(test)
    bspan = relay.baseline_span_s if relay is not None else None
    lo = float(min(w.start_s, bspan[0])) if bspan else float(w.start_s)
    hi = float(w.end_s)
    pad = 0.04 * (hi - lo)
    return max(lo - pad, tmin), min(hi + pad, tmax)
