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
from .report import read_source

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from .records import Recording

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
    report: Mapping[str, Any],
    recording: Recording | None,
    path: str | os.PathLike[str],
    *,
    true_values: Mapping[str, float] | None = None,
    loop: str | None = None,
    dpi: float = 100,
) -> list[str]:
    """Draw the post-mortem figure(s) of ``report`` (a report dict) and write them to ``path``.

    Parameters
    ----------
    report : the report dict (:meth:`relayid.report.Report.to_dict` or the parsed JSON)
    recording : the :class:`~relayid.records.Recording` the report was made from; None reads it
        again from ``report["source"]`` (path, format and signal names)
    path : ``.png``, ``.svg`` or ``.pdf``.  A PDF holds one page per relay test; for PNG and SVG
        the first test goes to ``path`` and test ``i`` (i >= 2) to ``<stem>-test<i><suffix>``.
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
        The suffix is not .png, .svg or .pdf.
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
    for f, target in zip(figs, figure_targets(p, len(figs)), strict=True):

        def _save(tmp: str, f: Figure = f) -> None:
            f.savefig(tmp, format=fmt, dpi=dpi, metadata=_metadata(fmt))

        atomic_write(target, _save)
        written.append(target)
    return written


def figure_targets(path: str | os.PathLike[str], n: int) -> list[str]:
    """The files of ``n`` figures drawn to ``path`` (PNG, SVG): ``path`` for the first test,
    ``<stem>-test<i><suffix>`` for test ``i >= 2``."""
    p = os.fspath(path)
    stem, suffix = os.path.splitext(p)
    return [p if i == 0 else f"{stem}-test{i + 1}{suffix}" for i in range(n)]


def figure_pngs(
    report: Mapping[str, Any], recording: Recording, *, loop: str | None = None, dpi: float = 100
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
    report: Mapping[str, Any],
    recording: Recording,
    *,
    true_values: Mapping[str, float] | None = None,
    loop: str | None = None,
) -> list[Figure]:
    """One :class:`matplotlib.figure.Figure` per relay test of ``report`` (see the module doc).
    A report without tests gives one figure with the recording and a note."""
    require_matplotlib()
    tests = list(report.get("tests") or [])
    if not tests:
        return [_figure(report, {}, 0, 0, recording, true_values, loop)]
    return [
        _figure(report, t, i, len(tests), recording, true_values, loop) for i, t in enumerate(tests)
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
    import json

    from .config import default_config, load_config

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
            with open(rpath, encoding="utf-8") as f:
                report = json.load(f)
            spec = specs.get(str(row.get("loop")))
            kwargs = spec.analyze_kwargs() if spec is not None else {}
            rec = read_source(report, kwargs.get("read_options"))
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
    report: Mapping[str, Any],
    test: Mapping[str, Any],
    i: int,
    n: int,
    rec: Recording,
    true_values: Mapping[str, float] | None,
    loop: str | None,
) -> Figure:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 9.5), dpi=100)
    units = test.get("units") or {}
    uu, yu = units.get("u"), units.get("y")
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
    others = [t for k, t in enumerate(report.get("tests") or []) if k != i]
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


def _value(test: Mapping[str, Any], key: str) -> float:
    e = (test.get("estimates") or {}).get(key) or {}
    return _num(e.get("value"))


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


def _span(test: Mapping[str, Any], rec: Recording) -> tuple[float, float]:
    """The time range shown: the test window and the baseline span before it, plus 4 %."""
    tmin = float(min(rec.u.t[0], rec.y.t[0]))
    tmax = float(max(rec.u.t[-1], rec.y.t[-1]))
    w = test.get("window") or {}
    t0, t1 = w.get("start_s"), w.get("end_s")
    if t0 is None or t1 is None:
        return tmin, tmax
    bspan = (test.get("relay") or {}).get("baseline_span_s")
    lo = float(min(t0, bspan[0])) if bspan else float(t0)
    hi = float(t1)
    pad = 0.04 * (hi - lo)
    return max(lo - pad, tmin), min(hi + pad, tmax)


# ----------------------------------------------------------------------------- panel 1


def _short_reason(reason: str) -> str:
    head = reason.split(":")[0].split("(")[0].strip()
    return head if len(head) <= 24 else head[:23] + "…"


def _panel_test(
    ay: Axes,
    au: Axes,
    test: Mapping[str, Any],
    rec: Recording,
    others: Sequence[Mapping[str, Any]],
    uu: str | None,
    yu: str | None,
) -> None:
    lo, hi = _span(test, rec)
    relay = test.get("relay") or {}
    periods = test.get("periods") or {}
    uv = _draw_signals(ay, au, rec, relay, lo, hi)
    # accepted periods, alternately shaded; rejected stretches in red with their reason
    _shade_accepted(ay, au, periods.get("bounds_s") or [])
    _shade_rejected(ay, au, periods.get("rejected") or [], hi - lo)
    _mark_window(ay, au, test.get("window") or {}, relay)
    _mark_switches(au, periods, relay, uv)
    _shade_others(ay, au, others)
    ay.set_xlim(lo, hi)
    _headroom(ay, top=0.45, bottom=0.25)
    _headroom(au, top=0.35, bottom=0.35)
    ay.set_ylabel(_label("y", yu))
    au.set_ylabel(_label("u", uu))
    au.set_xlabel("time [s]")
    ay.tick_params(labelbottom=False)
    ay.set_title(
        "(1) the test: accepted periods shaded, rejected ones hatched with their reason",
        loc="left",
        fontsize=9.5,
    )
    ay.legend(loc="upper right", fontsize=7, ncol=6, framealpha=0.85)
    au.legend(loc="upper right", fontsize=7, ncol=6, framealpha=0.85)


def _draw_signals(
    ay: Axes, au: Axes, rec: Recording, relay: Mapping[str, Any], lo: float, hi: float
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
    y0, u0 = relay.get("y0"), relay.get("u0")
    if y0 is not None:
        ay.axhline(y0, color="k", ls="--", lw=0.8, label=f"baseline y0 = {_g(y0)}", zorder=2)
    if u0 is not None:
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
    ay: Axes, au: Axes, rejected: Sequence[Mapping[str, Any]], width: float
) -> None:
    """The rejected stretches hatched in red, each tagged R# (and its reason, if it is wide
    enough) at the foot of ``ay``."""
    for k, r in enumerate(rejected):
        s, e = r.get("start_s"), r.get("end_s")
        if s is None or e is None:
            continue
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
            tag += " " + _short_reason(str(r.get("reason", "rejected")))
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


def _mark_window(ay: Axes, au: Axes, w: Mapping[str, Any], relay: Mapping[str, Any]) -> None:
    """The test window (lines on both axes) and the baseline span (shaded on ``au``)."""
    t0, t1 = w.get("start_s"), w.get("end_s")
    for ax in (ay, au):
        for j, x in enumerate((t0, t1)):
            if x is not None:
                label = "test window" if j == 0 and ax is ay else None
                ax.axvline(x, color="k", lw=1.1, zorder=4, label=label)
    bspan = relay.get("baseline_span_s")
    if bspan:
        au.axvspan(
            bspan[0],
            bspan[1],
            color="tab:blue",
            alpha=0.08,
            lw=0,
            label=f"baseline span ({relay.get('baseline_source', '')})",
        )


def _mark_switches(
    au: Axes, periods: Mapping[str, Any], relay: Mapping[str, Any], uv: np.ndarray
) -> None:
    """The switching instants on u: rising at the relay's high level, falling at its low."""
    up, dn = periods.get("switches_up_s") or [], periods.get("switches_down_s") or []
    uh, ul = relay.get("u_high"), relay.get("u_low")
    if up:
        au.plot(
            up,
            [uh if uh is not None else np.nanmax(uv)] * len(up),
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
            [ul if ul is not None else np.nanmin(uv)] * len(dn),
            ls="none",
            marker="v",
            ms=4,
            color="tab:purple",
            label="falling switch",
            zorder=5,
        )


def _shade_others(ay: Axes, au: Axes, others: Sequence[Mapping[str, Any]]) -> None:
    """The windows of the recording's other relay tests, shaded grey."""
    for k, o in enumerate(others):
        ow = o.get("window") or {}
        if ow.get("start_s") is None or ow.get("end_s") is None:
            continue
        for ax in (ay, au):
            ax.axvspan(
                ow["start_s"],
                ow["end_s"],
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
    axes: Sequence[Axes], test: Mapping[str, Any], true_values: Mapping[str, float] | None
) -> None:
    conv = test.get("convergence") or []
    est = test.get("estimates") or {}
    if not conv:
        _note(axes[1], "no convergence table in the report")
    n = np.array([c.get("periods", k + 1) for k, c in enumerate(conv)], float)
    names = {"Kp": "Kp", "Ku": "Ku", "wu": "wu"}
    for ax, key in zip(axes, ("Kp", "Ku", "wu"), strict=True):
        v = np.array([_num(c.get(key)) for c in conv], float)
        ci = [c.get(f"{key}_ci95") or (None, None) for c in conv]
        lo = np.array([_num(a) for a, _ in ci], float)
        hi = np.array([_num(b) for _, b in ci], float)
        unit = (est.get(key) or {}).get("unit")
        ax.set_ylabel(_label(names[key], unit), fontsize=8)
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


def _model_curves(test: Mapping[str, Any]) -> list[tuple[str, str, Any, bool]]:
    """(structure, method, Plant, recommended?) of each model in the report, recommended last."""
    from .fit import model_plant

    rec = test.get("recommended") or {}
    key = (rec.get("structure"), rec.get("method"))
    out, seen = [], set()
    for m in test.get("models") or []:
        k = (m.get("structure"), m.get("method"))
        params = m.get("params") or {}
        if k in seen or any(v is None for v in params.values()):
            continue
        try:
            plant = model_plant(str(k[0]), params)
        except (KeyError, ValueError, RelayIdError):
            continue
        seen.add(k)
        out.append((str(k[0]), str(k[1]), plant, k == key))
    if key[0] and key not in seen and rec.get("params"):
        try:
            out.append((str(key[0]), str(key[1]), model_plant(str(key[0]), rec["params"]), True))
        except (KeyError, ValueError, TypeError, RelayIdError):
            pass
    out.sort(key=lambda c: c[3])
    return out


def _panel_nyquist(ax: Axes, al: Axes, test: Mapping[str, Any]) -> None:
    fr = test.get("frequency_response") or []
    est = test.get("estimates") or {}
    gain_unit = (est.get("Kp") or {}).get("unit")
    sign = -1.0 if (test.get("relay") or {}).get("action", "reverse") != "direct" else 1.0
    box: list[complex] = [0j]
    pts = [p for p in fr if p.get("re") is not None and p.get("im") is not None and p.get("w")]
    _nyquist_models(ax, test, np.array([float(p["w"]) for p in pts]))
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


def _nyquist_models(ax: Axes, test: Mapping[str, Any], w_pts: np.ndarray) -> None:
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


def _nyquist_points(ax: Axes, pts: Sequence[Mapping[str, Any]]) -> list[complex]:
    """The measured harmonics with their 95 % bars (the first three labelled ``k=``); the
    corners of the bars, for the limits."""
    re = np.array([float(p["re"]) for p in pts])
    im = np.array([float(p["im"]) for p in pts])
    se = np.array([1.96 * _num(p.get("stderr")) for p in pts])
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
            f"k={p.get('k', '?')}",
            (x, y),
            xytext=(4, 3),
            textcoords="offset points",
            fontsize=6.5,
            color="tab:blue",
        )
    box = [complex(x + s, y + s) for x, y, s in zip(re, im, se, strict=True)]
    box += [complex(x - s, y - s) for x, y, s in zip(re, im, se, strict=True)]
    return box


def _nyquist_ultimate(ax: Axes, test: Mapping[str, Any], sign: float) -> list[complex]:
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
    ult = test.get("ultimate") or {}
    ku = _num(ult.get("Ku"))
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


def _panel_replay(
    ar: Axes, ae: Axes, test: Mapping[str, Any], rec: Recording, yu: str | None
) -> None:
    from matplotlib.ticker import MaxNLocator

    ae.set_xlabel("time [s]")
    ar.set_ylabel(_label("y", yu))
    ae.set_ylabel(_label("residual", yu), fontsize=8)
    ar.tick_params(labelbottom=False)
    best = test.get("recommended")
    title = "(4) the recommended model simulated on the logged u"
    if not best or not best.get("structure") or not best.get("params"):
        ar.set_title(title, loc="left", fontsize=9.5)
        why = (test.get("trust") or {}).get("reason")
        _note(
            ar,
            "no model is recommended: none passes relayid's own checks"
            if why
            else "no recommended model in the report",
        )
        return
    structure, params = str(best["structure"]), best["params"]
    data, meas, model, fq = _replay(test, rec, structure, params, best.get("method"))
    resid = meas - model
    ar.plot(data.ty, meas, color="tab:blue", lw=1.0, label="measured y")
    ps = ", ".join(f"{k}={_g(v)}" for k, v in params.items())
    ar.plot(
        data.ty,
        model,
        color="k",
        lw=1.0,
        ls="--",
        label=f"{structure.upper()} ({best.get('method')}): {ps}",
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
    ar.legend(loc="upper right", fontsize=7, ncol=2, framealpha=0.85)
    ae.tick_params(labelsize=7)
    ae.set_xlabel("time [s]")
    ae.yaxis.set_major_locator(MaxNLocator(3))
    ar.yaxis.set_major_locator(MaxNLocator(4))


def _replay(
    test: Mapping[str, Any],
    rec: Recording,
    structure: str,
    params: Mapping[str, Any],
    method: Any,
) -> tuple[Any, np.ndarray, np.ndarray, Mapping[str, Any]]:
    """The output-error fit's data (its window as relayid.identify takes it: from the steady
    baseline, or else from the first settled period, the model at rest at (u0, y0) before the
    start), the measured y and the model's output on it (with the fit's offset), and the
    model's fit quality."""
    from . import fit as _fit

    relay = test.get("relay") or {}
    w = test.get("window") or {}
    periods = test.get("periods") or {}
    u0, y0 = float(relay["u0"]), float(relay["y0"])
    bspan = relay.get("baseline_span_s")
    steady = bool(bspan) and "pre-test" in str(relay.get("baseline_source") or "")
    start = float(bspan[0]) if steady and bspan else float(rec.u.t[0])
    bounds = periods.get("bounds_s") or []
    fit_from = start if steady or not bounds else float(bounds[0][0])
    end = float(w["end_s"])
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
    x = np.array([float(params[k]) for k in _fit.STRUCTURES[structure]])
    ym = _fit.simulate_output((structure, x), data)
    offset, fq = 0.0, dict[str, Any]()
    for m in test.get("models") or []:
        if m.get("structure") == structure and m.get("method") == method:
            fq = m.get("fit_quality") or {}
            offset = float(fq.get("y_offset") or 0.0)
    model: np.ndarray = y0 + ym + offset  # the fit's residual is sim - y + offset
    meas: np.ndarray = y0 + data.y
    return data, meas, model, fq


# ----------------------------------------------------------------------------- text


def _title(
    fig: Figure,
    report: Mapping[str, Any],
    test: Mapping[str, Any],
    i: int,
    n: int,
    rec: Recording,
    loop: str | None,
) -> None:
    src = report.get("source") or {}
    sig = src.get("signals") or {}
    head = str(src.get("path") or rec.source.path)
    head += f"  —  loop {loop}" if loop else ""
    head += f"  (u = {sig.get('u') or rec.u.name}, y = {sig.get('y') or rec.y.name})"
    if n == 0:
        fig.suptitle(head + "\nno relay test in the report", fontsize=12, y=0.985)
        return
    r = test.get("relay") or {}
    p = test.get("periods") or {}
    w = test.get("window") or {}
    sub = (
        f"relay test {i + 1} of {n}: {r.get('kind', '?')} relay, h = {_g(r.get('h'))}, "
        f"delta_i = {_g(r.get('delta_i'))}, delta_o = {_g(r.get('delta_o'))}, window "
        f"{_g(w.get('start_s'))}–{_g(w.get('end_s'))} s, {p.get('count', '?')} settled periods"
    )
    if n > 1:
        sub += f"  (one figure per test; {'the others are' if n > 2 else 'the other is'} grey)"
    fig.suptitle(head, fontsize=12, y=0.987, fontweight="bold")
    fig.text(0.5, 0.948, sub, ha="center", va="center", fontsize=9.5)


def _ci(e: Mapping[str, Any]) -> str:
    ci = e.get("ci95")
    if ci and ci[0] is not None and ci[1] is not None:
        return f" [{_g(ci[0], 5)}, {_g(ci[1], 5)}]"
    return ""


def _footer(
    fig: Figure, report: Mapping[str, Any], test: Mapping[str, Any], notes: Sequence[str]
) -> None:
    lines: list[tuple[str, str]] = []
    est = test.get("estimates") or {}
    rows: tuple[tuple[str, ...], ...] = (("Kp", "Ku", "wu"), ("Pu", "a", "D_observed"))
    for keys in rows:
        parts = []
        for k in keys:
            e = est.get(k)
            if e and e.get("value") is not None:
                parts.append(f"{k} = {_g(e['value'], 5)}{_ci(e)} {e.get('unit') or ''}".rstrip())
        ult = test.get("ultimate") or {}
        if keys[0] == "Pu" and ult.get("Ku") is not None:
            parts.append(
                f"exact ultimate point Ku = {_g(ult['Ku'], 5)}, wu = {_g(ult.get('wu'), 5)} rad/s"
            )
        if parts:
            head = "estimates, 95 % intervals: " if keys[0] == "Kp" else "    "
            lines.append((head + ";  ".join(parts), "k"))
    best = test.get("recommended")
    if best:
        ps = ", ".join(f"{k} = {_g(v)}" for k, v in (best.get("params") or {}).items())
        txt = f"recommended: {str(best.get('structure')).upper()} ({best.get('method')}) {ps}"
        chk = best.get("paper_check") or {}
        if chk.get("ratio") is not None:
            txt += (
                f";  paper check D_calculated/D_observed = {_g(chk['ratio'], 3)}"
                f" ({'consistent' if chk.get('consistent') else 'the FOPDT structure is wrong'})"
            )
        lines.append((txt, "k"))
    elif "recommended" in test:
        why = (test.get("trust") or {}).get("reason") or "no model could be fitted"
        lines.append((f"no model is recommended (none passes relayid's checks): {why}", "#8b0000"))
    rej = [
        f"R{k + 1} {_g(r.get('start_s'))}–{_g(r.get('end_s'))} s {r.get('reason')}"
        for k, r in enumerate((test.get("periods") or {}).get("rejected") or [])
    ]
    if rej:
        lines.append(("rejected: " + ";  ".join(rej), "#8b0000"))
    warns = [*(report.get("warnings") or []), *(test.get("warnings") or [])]
    msgs = [f"warning [{w.get('code')}]: {w.get('message')}" for w in warns]
    msgs += [f"note: {m}" for m in notes]
    room = max(8 - len(lines), 1)
    if len(msgs) > room:
        msgs = msgs[: room - 1] + [f"... and {len(msgs) - room + 1} more (see the report)"]
    lines += [(m, "#8b0000") for m in msgs]
    if not warns and not notes:
        lines.append(("no warnings", "0.35"))
    y = 0.122
    for text, color in lines:
        if len(text) > 190:
            text = text[:189] + "…"
        fig.text(0.012, y, text, fontsize=8, color=color, ha="left", va="top")
        y -= 0.0148
