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
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import ConfigError, MissingExtraError, RelayIdError
from .report import Report, TestResult, read_source

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from .records import Estimate, Recording
    from .results import PeriodBounds, RelaySettings, ResponsePoint, TestSpan

__all__ = [
    "FIGURE_FORMATS",
    "figure_format",
    "make_figures",
    "plot_batch",
    "plot_report",
    "require_matplotlib",
]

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


# ----------------------------------------------------------------------------- entry points


def plot_report(
    report: Report | Mapping[str, Any],
    recording: Recording | None,
    path: str | os.PathLike[str],
    *,
    true_values: Mapping[str, float] | None = None,
    loop: str | None = None,
    dpi: float = 100,
) -> list[str]:
    """Draw the post-mortem figure(s) of ``report`` and write them to ``path``.

    Parameters
    ----------
    report : the :class:`~relayid.report.Report` (or its dict: ``Report.to_dict()`` or the
        parsed JSON)
    recording : the :class:`~relayid.records.Recording` the report was made from; None reads it
        again from the report's ``source`` (path, format and signal names)
    path : ``.png``, ``.svg`` or ``.pdf``.  A PDF holds one page per relay test; for PNG and SVG
        the first test goes to ``path`` and each other to ``<stem>-test<N><suffix>``, ``N`` its
        number in the report (``tests[].test``; ``-test<N>-phase<P>`` for a phase of a test
        with several), see :func:`figure_targets`.
    true_values : ``{"Kp": .., "Ku": .., "wu": ..}`` of a known plant, drawn in the convergence
        panel (any subset)
    loop : a loop name for the title (batch)
    dpi : resolution of PNG output (1200 x 950 px at 100)

    Returns
    -------
    list of str : the files written (each atomically).

    Raises
    ------
    MissingExtraError
        matplotlib is not installed.
    ConfigError
        The suffix is not .png, .svg or .pdf, or ``report`` is not a relayid report.
    """
    from ._fs import atomic_write

    fmt = figure_format(path)
    require_matplotlib()
    if recording is None:
        recording = read_source(report)
    figs = make_figures(report, recording, true_values=true_values, loop=loop)
    p = os.fspath(path)
    written: list[str] = []
    if fmt == "pdf":
        from matplotlib.backends.backend_pdf import PdfPages

        def _pdf(tmp: str) -> None:
            with PdfPages(tmp, metadata={"Creator": "relayid"}) as pdf:
                for f in figs:
                    pdf.savefig(f)

        atomic_write(p, _pdf)
        return [p]
    labels = figure_labels(report)
    for f, target in zip(figs, figure_targets(p, len(figs), labels), strict=True):

        def _save(tmp: str, f: Figure = f) -> None:
            f.savefig(tmp, format=fmt, dpi=dpi, metadata=_metadata(fmt))

        atomic_write(target, _save)
        written.append(target)
    return written


def figure_labels(report: Report | Mapping[str, Any]) -> list[tuple[int, int]]:
    """``(test, phase)`` of each figure of ``report`` (one per entry of ``tests[]``, as the
    report numbers them)."""
    tests = report.tests if isinstance(report, Report) else report.get("tests") or []
    return [(int(t.get("test", i)), int(t.get("phase", 0))) for i, t in enumerate(tests)]


def figure_targets(
    path: str | os.PathLike[str], n: int, labels: Sequence[tuple[int, int]] | None = None
) -> list[str]:
    """The files of ``n`` figures drawn to ``path`` (PNG, SVG): ``path`` for the first,
    ``<stem>-test<N><suffix>`` for each other, ``N`` the test's number in the report
    (``labels``: the :func:`figure_labels`; None: the figures' indices, from 0), and
    ``<stem>-test<N>-phase<P><suffix>`` for a phase of a test with several."""
    p = os.fspath(path)
    stem, suffix = os.path.splitext(p)
    lab = list(labels) if labels is not None and len(labels) == n else [(i, 0) for i in range(n)]
    phases: dict[int, int] = {}
    for t, _ph in lab:
        phases[t] = phases.get(t, 0) + 1
    out = []
    for i, (t, ph) in enumerate(lab):
        tail = f"-test{t}" + (f"-phase{ph}" if phases[t] > 1 else "")
        out.append(p if i == 0 else f"{stem}{tail}{suffix}")
    return out


def figure_pngs(
    report: Report | Mapping[str, Any],
    recording: Recording,
    *,
    loop: str | None = None,
    dpi: float = 100,
) -> list[bytes]:
    """The post-mortem figures of ``report`` as PNG files in memory (what :func:`plot_report`
    writes to a ``.png``; a batch's workers return them to the driver, which writes them)."""
    import io

    require_matplotlib()
    out = []
    for f in make_figures(report, recording, loop=loop):
        buf = io.BytesIO()
        f.savefig(buf, format="png", dpi=dpi, metadata=_metadata("png"))
        out.append(buf.getvalue())
    return out


def make_figures(
    report: Report | Mapping[str, Any],
    recording: Recording,
    *,
    true_values: Mapping[str, float] | None = None,
    loop: str | None = None,
) -> list[Figure]:
    """One :class:`matplotlib.figure.Figure` per relay test of ``report`` (a
    :class:`~relayid.report.Report` or its dict; see the module doc).  A report without tests
    gives one figure with the recording and a note."""
    require_matplotlib()
    rep = report if isinstance(report, Report) else Report.from_dict(report)
    tests = rep.results()
    if not tests:
        empty = TestResult(Report(source={}, tests=[{}]), 0)  # (every part absent)
        return [_figure(rep, empty, 0, 0, recording, true_values, loop)]
    return [
        _figure(rep, t, i, len(tests), recording, true_values, loop) for i, t in enumerate(tests)
    ]


def plot_batch(
    rows: Sequence[Mapping[str, Any]],
    out: str | os.PathLike[str],
    config: str | os.PathLike[str] | None = None,
    *,
    force: bool = False,
) -> tuple[list[str], list[str]]:
    """Figures of a batch run: ``DIR/figures/<report-stem>.png`` for each summary row (of
    :attr:`relayid.batch.BatchResult.rows`) that has a report.  A figure newer than its report
    is kept (unless ``force``).  The recording is read again from the report's source with the
    loop's read options from ``config``.

    Returns ``(written, errors)``: the figures written and one line per input that failed.
    """
    from .config import default_config, load_config
    from .report import read_report

    require_matplotlib()
    cfg = load_config(config) if config is not None else default_config()
    specs = {s.name: s for s in cfg.loops}
    base = os.fspath(out)
    written: list[str] = []
    errors: list[str] = []
    seen: set[str] = set()
    for row in rows:
        rel = row.get("report")
        if not rel or row.get("status") not in ("ok", "skipped") or rel in seen:
            continue  # (a report with several tests has a summary row for each)
        seen.add(rel)
        rpath = os.path.join(base, rel)
        stem = os.path.splitext(os.path.basename(rel))[0]
        fpath = os.path.join(base, "figures", stem + ".png")
        try:
            if (
                not force
                and os.path.isfile(fpath)
                and os.path.getmtime(fpath) >= os.path.getmtime(rpath)
            ):
                continue
            report, d = read_report(rpath)
            spec = specs.get(str(row.get("loop")))
            kwargs = spec.analyze_kwargs() if spec is not None else {}
            rec = read_source(d, kwargs.get("read_options"))
            written += plot_report(report, rec, fpath, loop=str(row.get("loop") or "") or None)
        except (OSError, ValueError, KeyError, RelayIdError) as err:
            msg = " ".join(str(err).split())
            errors.append(f"{row.get('input')} ({row.get('loop')}): figure failed: {msg}")
    return written, errors


def _metadata(fmt: str) -> dict[str, str | None]:
    if fmt == "png":
        return {"Software": "relayid"}
    if fmt == "svg":
        return {"Creator": "relayid", "Date": None}  # no date: reproducible files
    return {"Creator": "relayid"}


# ----------------------------------------------------------------------------- the figure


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


# ----------------------------------------------------------------------------- panel 1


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


# ----------------------------------------------------------------------------- panel 2


def _panel_convergence(
    axes: Sequence[Axes], test: TestResult, true_values: Mapping[str, float] | None
) -> None:
    conv = test.convergence
    if not conv:
        _note(axes[1], "no convergence table in the report")
    n = np.array([c.get("periods", k + 1) for k, c in enumerate(conv)], float)
    names = {"Kp": "Kp", "Ku": "Ku", "wu": "wu"}
    for ax, key in zip(axes, ("Kp", "Ku", "wu"), strict=True):
        v = np.array([_num(c.get(key)) for c in conv], float)
        ci = [c.get(f"{key}_ci95") or (None, None) for c in conv]
        lo = np.array([_num(a) for a, _ in ci], float)
        hi = np.array([_num(b) for _, b in ci], float)
        ax.set_ylabel(_label(names[key], _unit(test, key)), fontsize=8)
        final = _value(test, key)
        true = (true_values or {}).get(key)
        if v.size and np.isfinite(lo).any():
            ax.fill_between(n, lo, hi, color="tab:blue", alpha=0.22, lw=0, label="95 % interval")
        if v.size and np.isfinite(v).any():
            ax.plot(n, v, "o-", color="tab:blue", ms=3, lw=1, label="after n periods")
        elif conv:
            _note(ax, f"no {key} in this test")
        if math.isfinite(final):
            ax.axhline(final, color="k", ls="--", lw=0.9, label="final value")
            ax.annotate(
                f"final {_g(final, 5)}",
                (0.01, 0.96),
                xycoords="axes fraction",
                ha="left",
                va="top",
                fontsize=7,
            )
        if true is not None and math.isfinite(true):
            ax.axhline(true, color="tab:red", ls=":", lw=1.3, label="true value")
            ax.annotate(
                f"true {_g(true, 5)}",
                (0.01, 0.04),
                xycoords="axes fraction",
                ha="left",
                va="bottom",
                fontsize=7,
                color="tab:red",
            )
        vals = [x for x in (*v[np.isfinite(v)], final, true) if x is not None and math.isfinite(x)]
        if vals:
            a, b = min(vals), max(vals)
            mid, half = 0.5 * (a + b), 0.5 * (b - a)
            half = max(1.3 * half, 0.005 * abs(mid), 1e-12)  # at least +-0.5 %: flat is flat
            ax.set_ylim(mid - half, mid + half)
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.tick_params(labelsize=7)
        if ax is not axes[-1]:
            ax.tick_params(labelbottom=False)
    handles, labels = [], []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if handles:
        axes[0].legend(handles, labels, loc="upper right", fontsize=6.5, ncol=4, framealpha=0.8)
    axes[-1].set_xlabel("number of periods averaged", fontsize=8)
    axes[0].set_title(
        "(2) convergence with the number of periods (95 % band)", loc="left", fontsize=9.5
    )


# ----------------------------------------------------------------------------- panel 3


def _model_curves(test: TestResult) -> list[tuple[str, str, Any, bool]]:
    """(structure, method, Plant, recommended?) of each model in the report, recommended last."""
    from .fit import model_plant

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


# ----------------------------------------------------------------------------- panel 4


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
    from . import fit as _fit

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


# ----------------------------------------------------------------------------- text


def _local(when: str | None, zone: str | None) -> str:
    """An ISO 8601 time of the report in its zone, with the zone."""
    from ._zones import local_text

    return local_text(when, zone) or "-"


def _time_label(rec: Recording) -> str:
    """The time axis: seconds, and after what time (in the recording's zone) when known."""
    t0 = rec.local_time_at(0.0)
    return f"time [s] after {t0}" if t0 else "time [s]"


def _title(
    fig: Figure,
    report: Report,
    test: TestResult,
    i: int,
    n: int,
    rec: Recording,
    loop: str | None,
) -> None:
    src = report.source_info
    head = str(src.path or rec.source.path)
    head += f"  —  loop {loop}" if loop else ""
    u_name, y_name = src.signals.get("u"), src.signals.get("y")
    head += f"  (u = {u_name or rec.u.name}, y = {y_name or rec.y.name})"
    if n == 0:
        fig.suptitle(head + "\nno relay test in the report", fontsize=12, y=0.985)
        return
    r, w = _relay(test), _window(test)
    count = test.periods.count
    sub = (
        f"relay test {i + 1} of {n}: {r.kind if r else '?'} relay, h = {_g(r.h if r else None)}, "
        f"delta_i = {_g(r.delta_i if r else None)}, delta_o = {_g(r.delta_o if r else None)}, "
        f"window {_g(w.start_s if w else None)}–{_g(w.end_s if w else None)} s"
        + (f" (from {_local(w.start_time, src.timezone)})" if w and w.start_time else "")
        + f", {count} settled periods"
    )
    if n > 1:
        sub += f"  (one figure per test; {'the others are' if n > 2 else 'the other is'} grey)"
    fig.suptitle(head, fontsize=12, y=0.987, fontweight="bold")
    fig.text(0.5, 0.948, sub, ha="center", va="center", fontsize=9.5)


def _ci(e: Estimate) -> str:
    if e.ci95 is not None:
        return f" [{_g(e.ci95[0], 5)}, {_g(e.ci95[1], 5)}]"
    return ""


def _estimate_lines(test: TestResult) -> list[tuple[str, str]]:
    """The footer's lines of the estimates (95 % intervals) and the exact ultimate point."""
    lines: list[tuple[str, str]] = []
    est = test.estimates
    ult = test.ultimate
    rows: tuple[tuple[str, ...], ...] = (("Kp", "Ku", "wu"), ("Pu", "a", "D_observed"))
    for keys in rows:
        parts = []
        for k in keys:
            e = est.get(k)
            if e is not None and not math.isnan(e.value):
                parts.append(f"{k} = {_g(e.value, 5)}{_ci(e)} {e.unit}".rstrip())
        if keys[0] == "Pu" and ult is not None:
            parts.append(f"exact ultimate point Ku = {_g(ult.Ku, 5)}, wu = {_g(ult.wu, 5)} rad/s")
        if parts:
            head = "estimates, 95 % intervals: " if keys[0] == "Kp" else "    "
            lines.append((head + ";  ".join(parts), "k"))
    return lines


def _recommendation_line(test: TestResult) -> list[tuple[str, str]]:
    """The footer's line of the recommended model (and the paper's check), or the refusal."""
    best = test.recommended
    if best is not None:
        ps = ", ".join(f"{k} = {_g(v)}" for k, v in best.params.items())
        txt = f"recommended: {best.structure.upper()} ({best.method}) {ps}"
        chk = best.paper_check
        if chk is not None and chk.ratio is not None:
            txt += (
                f";  paper check D_calculated/D_observed = {_g(chk.ratio, 3)}"
                f" ({'consistent' if chk.consistent else 'the FOPDT structure is wrong'})"
            )
        return [(txt, "k")]
    if test.refused:
        trust = test.trust
        why = (trust.reason if trust is not None else None) or "no model could be fitted"
        return [(f"no model is recommended (none passes relayid's checks): {why}", "#8b0000")]
    return []


def _footer(fig: Figure, report: Report, test: TestResult, notes: Sequence[str]) -> None:
    lines = _estimate_lines(test) + _recommendation_line(test)
    rej = [
        f"R{k + 1} {_g(s)}–{_g(e)} s {reason}"
        for k, (_index, s, e, reason) in enumerate(test.periods.rejected)
    ]
    lines = [(piece, c) for text, c in lines for piece in _wrapped(text)]
    lines += _rejected_lines(rej, room=max(_FOOTER_LINES - 1 - len(lines), 1))
    warns = [*report.warnings, *test.warnings]
    msgs = [f"warning [{w.code}]: {w.message}" for w in warns]
    msgs += [f"note: {m}" for m in notes]
    room = max(_FOOTER_LINES - len(lines), 1)
    if len(msgs) > room:
        msgs = msgs[: room - 1] + [f"... and {len(msgs) - room + 1} more (see the report)"]
    lines += [(m if len(m) <= _WIDTH else m[: _WIDTH - 1] + "…", "#8b0000") for m in msgs]
    if not warns and not notes:
        lines.append(("no warnings", "0.35"))
    y = 0.122
    for text, color in lines:
        fig.text(0.012, y, text, fontsize=8, color=color, ha="left", va="top")
        y -= 0.0148


#: the footer's lines (below panel 4) and the characters a line holds at 8 pt
_FOOTER_LINES, _WIDTH = 8, 190


def _wrapped(text: str, indent: str = "    ") -> list[str]:
    """``text`` in lines of at most :data:`_WIDTH` characters, broken at spaces."""
    import textwrap

    return textwrap.wrap(text, _WIDTH, subsequent_indent=indent, break_long_words=True) or [""]


def _rejected_lines(rej: Sequence[str], room: int) -> list[tuple[str, str]]:
    """The rejected stretches, whole, wrapped in up to ``room`` lines (it was one line cut
    at 190 characters with an ellipsis); beyond that the first ones and how many more."""
    if not rej:
        return []
    for shown in range(len(rej), 0, -1):
        more = len(rej) - shown
        text = "rejected: " + ";  ".join(rej[:shown])
        if more:
            text += f";  and {more} more (see the report's periods.rejected)"
        pieces = _wrapped(text)
        if len(pieces) <= room:
            return [(p, "#8b0000") for p in pieces]
    return [(f"rejected: {len(rej)} stretches (see the report's periods.rejected)", "#8b0000")]
