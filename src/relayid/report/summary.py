"""The terminal summary of a report (:func:`format_summary`), as ``relayid analyze`` prints it."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from .._zones import local_text


def _fmt(x: Any, digits: int = 4) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    return str(x)


def _cut(text: str, width: int) -> str:
    return text if len(text) <= width else text[: width - 3] + "..."


def _table(
    rows: Sequence[Sequence[str]], indent: str = "  ", right: Sequence[int] = ()
) -> list[str]:
    """Rows as aligned columns (the first row is the header); ``right``: right-aligned columns."""
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return [
        indent
        + "  ".join(
            c.rjust(w) if i in right else c.ljust(w)
            for i, (c, w) in enumerate(zip(r, widths, strict=True))
        ).rstrip()
        for r in rows
    ]


def _interval(e: Mapping[str, Any]) -> str:
    ci = e.get("ci95")
    if ci and ci[0] is not None and ci[1] is not None:
        return f"[{_fmt(ci[0], 5)}, {_fmt(ci[1], 5)}]"
    return ""


def format_summary(report: Mapping[str, Any]) -> str:
    """A compact human summary of a report dict (for stderr): per relay test the estimates with
    their 95 % intervals, the exact ultimate point, the models, the recommended one, the
    suggested tuning and the warnings, as aligned tables (at most about 100 columns)."""
    lines = _summary_head(report)
    zone = report["source"].get("timezone")
    for i, t in enumerate(report["tests"]):
        lines += _summary_header(i, t, zone)
        lines += _summary_lead(t)
        lines += _table(_estimate_rows(t), right=(1,))
        lines += _summary_models(t)
        lines += _summary_tuning(t)
        for w in t.get("warnings", []):
            lines.append(f"  warning [{w['code']}]: {w['message']}")
    return "\n".join(lines)


def _summary_head(report: Mapping[str, Any]) -> list[str]:
    """The summary's first lines: the source, the report's warnings, the tests found and those
    not analysed."""
    from .._words import count

    lines = [f"relayid {report['relayid_version']}: {report['source']['path']}"]
    for w in report.get("warnings", []):
        lines.append(f"  warning [{w['code']}]: {w['message']}")
    found = report.get("tests_found")
    rejected = report.get("rejected_tests") or []
    if found is not None and (found > 1 or rejected):
        lines.append(
            f"{count(found, 'relay test')} found, {report.get('tests_analysed', found)} analysed"
            + (f", {len(rejected)} not:" if rejected else "")
        )
        zone = report["source"].get("timezone")
        for r in rejected:
            when = local_text(r.get("start_time"), zone) or f"{_fmt(r['start_s'])} s"
            lines.append(f"  test {r['test']} at {when}: {r['reason']}")
    return lines


def _summary_header(i: int, t: Mapping[str, Any], zone: str | None = None) -> list[str]:
    """The relay and the window of the ``i``-th entry of ``tests[]`` (its times in ``zone``,
    with the zone)."""
    r = t["relay"]
    label = f"test {t['test']}, phase {t['phase']}" if "test" in t else f"test {i + 1}"
    win = t["window"]
    return [
        f"{label}: {r['kind']} relay, h={_fmt(r['h'])}, delta_i={_fmt(r['delta_i'])}, "
        f"delta_o={_fmt(r['delta_o'])}, {t['periods']['count']} settled periods",
        f"  window {_fmt(win['start_s'])}-{_fmt(win['end_s'])} s"
        + (
            f" ({local_text(win['start_time'], zone)} to {local_text(win['end_time'], zone)})"
            if win.get("start_time")
            else ""
        ),
    ]


def _summary_lead(t: Mapping[str, Any]) -> list[str]:
    """The headline: the exact ultimate point with its intervals and where it comes from, or
    that there is none (the describing-function values are the paper's approximation)."""
    e, ult = t["estimates"], t.get("ultimate") or {}
    unit = e.get("Ku", {}).get("unit", "")
    df = e.get("Ku", {}).get("value")
    if ult.get("Ku") is None or ult.get("wu") is None:
        return [
            "  ultimate point: no trusted exact one; Ku "
            + (f"{_fmt(df, 5)} {unit} " if df is not None else "")
            + "below is the describing function's (10-20 % low on typical plants)"
        ]
    src = "the recommended model" if ult.get("model_Ku") is not None else "measured harmonics"
    ku_ci = _interval({"ci95": ult.get("Ku_ci95")})
    wu_ci = _interval({"ci95": ult.get("wu_ci95")})
    line = f"  ultimate point: Ku {_fmt(ult['Ku'], 5)}{' ' + ku_ci if ku_ci else ''} {unit}"
    line2 = f"    wu {_fmt(ult['wu'], 5)}{' ' + wu_ci if wu_ci else ''} rad/s"
    if df is not None and ult["Ku"]:
        line2 += (
            f"; the describing function's Ku {_fmt(df, 5)} is {100 * (df / ult['Ku'] - 1):+.1f} %"
        )
    return [f"{line}, from {src}", line2]


def _estimate_rows(t: Mapping[str, Any]) -> list[tuple[str, ...]]:
    """The rows of the estimates table: the estimates, then the exact ultimate point."""
    e = t["estimates"]
    rows: list[tuple[str, ...]] = [("estimate", "value", "95 % interval", "unit", "method")]
    for k in ("Kp", "Kp_df", "Ku", "wu", "Pu", "a", "delta_a", "D_observed"):
        if k in e:
            rows.append(
                (
                    k,
                    _fmt(e[k]["value"], 5),
                    _interval(e[k]),
                    str(e[k].get("unit") or ""),
                    _cut(str(e[k].get("method") or ""), 44),
                )
            )
    ult = t.get("ultimate") or {}
    if ult.get("Ku") is not None:
        ku_ci = _interval({"ci95": ult.get("Ku_ci95")})
        wu_ci = _interval({"ci95": ult.get("wu_ci95")})
        ku_unit = e.get("Ku", {}).get("unit", "")
        rows.append(("Ku exact", _fmt(ult["Ku"], 5), ku_ci, ku_unit, "phase crossover"))
        rows.append(("wu exact", _fmt(ult.get("wu"), 5), wu_ci, "rad/s", "phase crossover"))
    return rows


def _summary_models(t: Mapping[str, Any]) -> list[str]:
    """The models table (the recommended one marked ``*``) and the recommendation, or why there
    is none."""
    lines: list[str] = []
    best = t.get("recommended") or {}
    rows = [("model", "parameters", "fit")]
    for m in t["models"]:
        ps = ", ".join(f"{k}={_fmt(v)}" for k, v in m["params"].items())
        q = m.get("fit_quality") or {}
        fit = f"{q['fit_percent']:.2f} %" if q.get("fit_percent") is not None else ""
        key = (m["structure"], m["method"])
        mark = " *" if key == (best.get("structure"), best.get("method")) else ""
        rows.append((f"{m['structure']} ({m['method']}){mark}", ps, fit))
    if len(rows) > 1:
        lines += _table(rows, right=(2,))
    if best:
        ps = ", ".join(f"{k}={_fmt(v)}" for k, v in (best.get("params") or {}).items())
        lines.append(
            f"  recommended (*): {best['structure']} ({best['method']}) {ps}"
            + (f"; {_cut(str(best['reason']), 40)}" if best.get("reason") else "")
        )
    elif "recommended" in t:
        why = (t.get("trust") or {}).get("reason") or "no model could be fitted"
        lines.append(
            "  no model is recommended: none passes relayid's own checks "
            f"({_cut(str(why), 160)}); no model-based tuning"
        )
    return lines


def _summary_tuning(t: Mapping[str, Any]) -> list[str]:
    """The tuning table, with a note when it rests on the describing-function ultimate point;
    a row unstable on the recommended model marked ``!`` and said under the table."""
    lines: list[str] = []
    tun = t.get("tuning") or {}
    df_point = str(tun.get("ultimate_point") or "").startswith("the describing")
    if df_point:
        lines.append(
            "  tuning from the describing-function ultimate point (no trusted exact one): "
            "the paper's approximation, 10-20 % off Ku on typical plants"
        )
    settings = tun.get("settings") or []
    if not settings:
        return lines
    from ..results import unstable_note

    rows: list[tuple[str, ...]] = [
        ("tuning", "ctrl", "Kc", "Ti [s]", "Td [s]", "GM", "PM [deg]", "Ms", "from")
    ]
    marked = []
    for s_ in settings:
        note = unstable_note(s_)
        if note is not None:
            marked.append(f"  ! {s_.get('rule')} {s_.get('controller')}: {note}, do not use it")
        rows.append(
            (
                ("! " if note is not None else "") + str(s_.get("rule")),
                str(s_.get("controller")),
                _fmt(s_.get("Kc")),
                _fmt(s_.get("Ti_s")),
                _fmt(s_.get("Td_s")),
                _fmt(s_.get("gain_margin"), 3),
                _fmt(s_.get("phase_margin_deg"), 3),
                _fmt(s_.get("Ms"), 3),
                "DF point"
                if df_point and s_.get("source") == "ultimate"
                else str(s_.get("source") or ""),
            )
        )
    if any(s_.get("Kc_pct") is not None for s_ in settings):  # the ranges given: Kc in %/%
        pct = ["Kc [%/%]"] + [_fmt(s_.get("Kc_pct")) for s_ in settings]
        rows = [(*r[:3], p, *r[3:]) for r, p in zip(rows, pct, strict=True)]
        lines += _table(rows, right=(2, 3, 4, 5, 6, 7, 8))
    else:
        lines += _table(rows, right=(2, 3, 4, 5, 6, 7))
    return lines + marked
