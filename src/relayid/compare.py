"""``relayid compare``: the change of each estimate between two relay tests (of two reports, or
two tests of one), with its significance as ``relayid history`` judges it: significant when
``|B - A| > sqrt(hA^2 + hB^2)``, ``h`` the half-widths of the two 95 % intervals."""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from typing import Any

from .errors import ConfigError

__all__ = ["compare_reports", "compare_tests", "format_comparison", "parse_spec"]

#: the estimates compared, from ``tests[].estimates`` (the describing function's Ku, wu)
_ESTIMATES = ("Kp", "Ku", "wu", "Pu")


def parse_spec(spec: str) -> tuple[str, int | None]:
    """``REPORT.json#N`` as ``(path, N)``; a plain path (or one whose ``#...`` is part of an
    existing file's name) as ``(path, None)``."""
    m = re.fullmatch(r"(.+)#(\d+)", spec)
    if m is None or os.path.exists(spec):
        return spec, None
    return m.group(1), int(m.group(2))


def _entry(report: Any, path: str, test: int | None) -> Any:
    """The entry standing for test ``test`` (None: the first) of ``report``: its phase with a
    ``Kp`` (the input-biased phase of a two-step test), else its first, as the batch summary
    and ``history`` take it.

    Raises
    ------
    ConfigError
        The report has no such test (or no test at all)."""
    from .report.rows import phase_of

    groups = report.by_test()
    if not groups:
        raise ConfigError(f"{path}: the report holds no analysed relay test")
    if test is None:
        test = min(groups)
    if test not in groups:
        have = ", ".join(str(k) for k in sorted(groups))
        raise ConfigError(f"{path}: the report has no test {test} (its tests: {have})")
    return phase_of(groups[test])


def _pair(a: Any, ca: Any, b: Any, cb: Any) -> dict[str, Any]:
    """One quantity of both tests: the values, intervals, change and its significance."""
    from .batch.history import _significant

    def num(x: Any) -> float | None:
        return float(x) if isinstance(x, (int, float)) and math.isfinite(x) else None

    a, b = num(a), num(b)
    ca = [ca[0], ca[1]] if ca is not None and None not in (num(ca[0]), num(ca[1])) else None
    cb = [cb[0], cb[1]] if cb is not None and None not in (num(cb[0]), num(cb[1])) else None
    out: dict[str, Any] = {"a": a, "a_ci95": ca, "b": b, "b_ci95": cb}
    out["change"] = out["change_pct"] = out["significant"] = None
    if a is not None and b is not None:
        out["change"] = b - a
        out["change_pct"] = 100.0 * (b - a) / abs(a) if a != 0 else None
        out["significant"] = _significant({"v": a, "v_ci95": ca}, {"v": b, "v_ci95": cb}, "v")
    return out


def _side(path: str, report: Any, t: Any) -> dict[str, Any]:
    span = t.span
    return {
        "report": path,
        "input": report.source_info.path,
        "test": t.test_id,
        "phase": t.phase,
        "start_s": span.start_s,
        "start_time": span.start_time,
        "end_time": span.end_time,
        "timezone": report.source_info.timezone,
    }


def _model_of(t: Any) -> tuple[str, str, Mapping[str, Any], Mapping[str, Any]] | None:
    """The recommended model of a test entry: structure, method, parameters and their 95 %
    intervals (from the fit of that structure and method; empty: none given)."""
    rec = t.recommended
    if rec is None or t.refused:
        return None
    for m in t.fits:
        if (m.structure, m.method) == (rec.structure, rec.method):
            return m.structure, m.method, m.params, m.ci95 or {}
    return rec.structure, rec.method, rec.params, {}


def compare_tests(a: Any, b: Any, a_path: str = "A", b_path: str = "B") -> dict[str, Any]:
    """The comparison of two report entries (:class:`relayid.report.TestResult`): ``a`` and
    ``b`` (which test of which report), ``quantities`` (``Kp``, ``Ku``, ``wu``, ``Pu`` of the
    estimates, ``Ku_exact``, ``wu_exact`` of the ``ultimate`` point, and ``model.<param>`` of
    the recommended model when both tests recommend the same structure), each with ``a``,
    ``b``, their ``*_ci95``, ``change``, ``change_pct`` and ``significant`` (None: an interval
    is missing), and ``model`` (the two recommended models, and a ``note`` when their
    parameters are not compared)."""
    rows: list[dict[str, Any]] = []
    for k in _ESTIMATES:
        ea, eb = a.estimates.get(k), b.estimates.get(k)
        unit = (ea or eb).unit if (ea or eb) is not None else None
        rows.append(
            {
                "name": k,
                "unit": unit,
                **_pair(
                    ea.value if ea else None,
                    ea.ci95 if ea else None,
                    eb.value if eb else None,
                    eb.ci95 if eb else None,
                ),
            }
        )
    ua, ub = a.ultimate, b.ultimate
    for k, unit in (("Ku", rows[1]["unit"]), ("wu", "rad/s")):
        va, vb = (getattr(u, k) if u is not None else None for u in (ua, ub))
        ca, cb = (getattr(u, f"{k}_ci95") if u is not None else None for u in (ua, ub))
        rows.append({"name": f"{k}_exact", "unit": unit, **_pair(va, ca, vb, cb)})
    ma, mb = _model_of(a), _model_of(b)
    model: dict[str, Any] = {
        "a": None if ma is None else {"structure": ma[0], "method": ma[1]},
        "b": None if mb is None else {"structure": mb[0], "method": mb[1]},
        "note": None,
    }
    if ma is None or mb is None:
        which = "A nor B" if ma is None and mb is None else "A" if ma is None else "B"
        model["note"] = f"no recommended model in {which}: its parameters not compared"
    elif ma[0] != mb[0]:
        model["note"] = (
            f"the recommended models differ ({ma[0]} against {mb[0]}): parameters not compared"
        )
    else:
        units = {**_units(a), **_units(b)}
        for p, va in ma[2].items():
            if p not in mb[2]:
                continue
            ca, cb = ma[3].get(p), mb[3].get(p)
            rows.append({"name": f"model.{p}", "unit": units.get(p), **_pair(va, ca, mb[2][p], cb)})
    return {
        "a": _side(a_path, a.report, a),
        "b": _side(b_path, b.report, b),
        "quantities": rows,
        "model": model,
        "rule": "significant: |B - A| > sqrt(hA^2 + hB^2), h the half-widths of the 95 % "
        "intervals (as relayid history)",
    }


def _units(t: Any) -> Mapping[str, str]:
    rec = t.recommended
    return dict(rec.units) if rec is not None else {}


def compare_reports(
    a: str, b: str | None = None, *, tests: Sequence[int] | None = None
) -> dict[str, Any]:
    """:func:`compare_tests` of two report files.  ``a``, ``b``: paths, each optionally
    ``#N`` (its test ``N``, ``tests[].test``; default: the first); ``b`` None: ``a`` again
    (then ``tests`` or two ``#N`` are needed).  ``tests``: ``(N, M)``, test ``N`` of ``a`` and
    ``M`` of ``b`` (overriding any ``#N``).

    Raises
    ------
    ConfigError
        Unreadable or not a report, no such test, or nothing to compare (one report, one test).
    """
    from .report import read_report

    pa, na = parse_spec(a)
    pb, nb = parse_spec(b) if b is not None else (pa, None)
    if tests is not None:
        na, nb = int(tests[0]), int(tests[1])
    if b is None and tests is None:
        raise ConfigError(
            f"{pa}: compare needs two reports, or two tests of one (--tests N M, or "
            "A.json#N A.json#M)"
        )
    ra, _ = read_report(pa)
    rb = ra if os.path.abspath(pb) == os.path.abspath(pa) else read_report(pb)[0]
    ta, tb = _entry(ra, pa, na), _entry(rb, pb, nb)
    if rb is ra and ta.test_id == tb.test_id:
        raise ConfigError(f"{pa}: test {ta.test_id} compared with itself; name two tests")
    return compare_tests(ta, tb, a if tests is None else pa, (b or pb) if tests is None else pb)


def _g(x: Any) -> str:
    return "-" if x is None else f"{x:.5g}"


def _pct(ch: float) -> str:
    """A change in percent: two decimals, or three digits when smaller than 0.01 %."""
    return f"{ch:+.2f} %" if abs(ch) >= 0.01 or ch == 0 else f"{ch:+.2g} %"


def _interval(ci: Any) -> str:
    return "-" if not ci else f"[{ci[0]:.5g}, {ci[1]:.5g}]"


def format_comparison(doc: Mapping[str, Any]) -> str:
    """:func:`compare_tests`' result as a text table; a change beyond both intervals is
    starred, as in ``relayid history``."""
    from ._zones import local_text

    lines = []
    for side in ("a", "b"):
        s = doc[side]
        when = local_text(s["start_time"], s.get("timezone")) or f"{s['start_s']:g} s"
        lines.append(f"{side.upper()}: {s['report']} test {s['test']} (phase {s['phase']}), {when}")
    head = ("quantity", "A", "A 95 % interval", "B", "B 95 % interval", "change", "unit")
    table: list[tuple[str, ...]] = [head]
    for q in doc["quantities"]:
        ch = q["change_pct"]
        change = (
            "-"
            if q["change"] is None
            else (_pct(ch) if ch is not None else f"{q['change']:+.5g}")
            + (" *" if q["significant"] else "")
        )
        table.append(
            (
                q["name"],
                _g(q["a"]),
                _interval(q["a_ci95"]),
                _g(q["b"]),
                _interval(q["b_ci95"]),
                change,
                q["unit"] or "",
            )
        )
    widths = [max(len(t[i]) for t in table) for i in range(len(head))]
    for t in table:
        lines.append(
            "  ".join(
                c.ljust(w) if i in (0, 6) else c.rjust(w)
                for i, (c, w) in enumerate(zip(t, widths, strict=True))
            ).rstrip()
        )
    m = doc["model"]
    if m["a"] and m["b"] and not m["note"]:
        lines.append(f"recommended model: {m['a']['structure']} ({m['a']['method']}) in both")
    if m["note"]:
        lines.append(m["note"])
    if any(q["significant"] for q in doc["quantities"]):
        lines.append("* changed by more than the two tests' 95 % intervals allow")
    else:
        lines.append("no change beyond the two tests' 95 % intervals")
    return "\n".join(lines)
