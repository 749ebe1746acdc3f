"""``relayid tests``: the relay tests of a recording as the segmenter finds them, without the
estimates and fits of the analysis (read, screen, segment: the first steps of
:func:`relayid.analyze.analyze`)."""

from __future__ import annotations

import os
from typing import Any

from .records import Recording, RelayTest
from .report.codec import warning_json

__all__ = ["format_survey", "survey", "survey_file"]


def survey(rec: Recording, options: Any = None) -> dict[str, Any]:
    """The relay tests of ``rec`` (``options``: a :class:`relayid.analyze.AnalysisOptions`;
    its baseline, scan and window are used, ``test`` keeps one test).

    Returns
    -------
    dict
        ``path``, ``tests_found`` (stretches of relay-like activity), ``phases`` (one per phase
        of constant relay settings: ``test``, ``phase``, times, relay levels and kind, periods)
        and ``rejected`` (the stretches the analysis would not analyse, with the reason), the
        numbers the report's ``tests[]`` and ``rejected_tests`` would have.

    Raises
    ------
    NoRelayTestError, InsufficientPeriodsError
        No relay test can be analysed (the analysis' own errors).
    """
    from . import sampling as _sampling
    from . import screen as _screen
    from ._zones import zone_name
    from .analyze import AnalysisOptions, _chosen, _window
    from .segment import relay_stretches, segment

    opts = options or AnalysisOptions()
    rec = _screen.screen(rec)
    _screen.check_levels(rec, {k: getattr(opts, k) for k in ("u0", "y0", "u_min", "u_max")})
    numbering = None
    if opts.start is not None or opts.end is not None:
        numbering = relay_stretches(rec)
        rec = _window(rec, opts)
    whole = _sampling.describe(rec, scan_time=opts.scan_time)
    seg = segment(rec, opts.segment_options(), whole, numbering)
    tests = _chosen(seg, opts, numbering, rec.source.path)
    phases: list[dict[str, Any]] = []
    for t in tests:
        k = sum(1 for p in phases if p["test"] == t.test_index)
        phases.append(_phase(rec, t, k))
    rejected = [
        {
            "test": r.index,
            "start_s": r.start,
            "end_s": r.end,
            "start_time": rec.time_at(r.start),
            "transitions": r.transitions,
            "reason": r.reason,
        }
        for r in seg.rejected
        if opts.test is None or r.index == opts.test
    ]
    return {
        "path": rec.source.path,
        "format": rec.source.format,
        "signals": {k: s.name for k, s in rec.signals.items() if k in ("u", "y", "sp")},
        "timezone": zone_name(rec.zone) if rec.epoch is not None else None,
        "tests_found": seg.found,
        "phases": phases,
        "rejected": rejected,
        "warnings": [warning_json(w) for w in rec.warnings],
    }


def _phase(rec: Recording, t: RelayTest, phase: int) -> dict[str, Any]:
    """One phase of a relay test as :func:`survey` lists it."""
    import numpy as np

    lengths = np.array([p.length for p in t.periods], float)
    return {
        "test": t.test_index,
        "phase": phase,
        "start_s": t.start,
        "end_s": t.end,
        "start_time": rec.time_at(t.start),
        "end_time": rec.time_at(t.end),
        "duration_s": t.end - t.start,
        "kind": str(t.kind),
        "u_high": t.u_high,
        "u_low": t.u_low,
        "h": t.h,
        "delta_o": t.delta_o,
        "delta_i": t.delta_i,
        "hysteresis": t.hysteresis,
        "u0": t.u0,
        "y0": t.y0,
        "baseline_source": t.baseline_source,
        "switches": int(len(t.switches_up) + len(t.switches_down)),
        "periods": int(lengths.size),
        "Pu_s": float(lengths.mean()) if lengths.size else None,
        "rejected_periods": len(t.rejected),
        "switch_source": t.switch_source,
        "warnings": [warning_json(w) for w in t.warnings],
    }


def survey_file(
    path: str | os.PathLike[str],
    *,
    u: str | None = None,
    y: str | None = None,
    sp: str | None = None,
    y0_from: str | None = None,
    format: str | None = None,
    read_options: Any = None,
    options: Any = None,
) -> dict[str, Any]:
    """Read ``path`` (as :func:`relayid.analyze.analyze_file` does, without its hash) and
    :func:`survey` it."""
    from dataclasses import replace

    from .io import ReadOptions
    from .io import read as _read

    ropts = replace(read_options or ReadOptions(), defer_hash=True)
    rec = _read(path, u=u, y=y, sp=sp, format=format, options=ropts, y0_from=y0_from)
    return survey(rec, options)


def _g(x: Any, digits: int = 5) -> str:
    return "-" if x is None else f"{x:.{digits}g}" if isinstance(x, float) else str(x)


def format_survey(doc: dict[str, Any]) -> str:
    """:func:`survey`'s result as a text table: one line per phase, then the stretches not
    analysed and the warnings."""
    from ._zones import local_text

    phases, rejected = doc["phases"], doc["rejected"]
    zone = doc.get("timezone")
    n_tests = len({p["test"] for p in phases})
    found = doc["tests_found"]
    lines = [
        f"{doc['path']} ({doc['format']}): {found} relay test{'s' if found != 1 else ''} found, "
        f"{n_tests} analysable"
        + (f", {len(phases)} phases" if len(phases) != n_tests else "")
        + " (segmentation only: no estimates; `relayid analyze` gives them)"
    ]
    head: tuple[str, ...] = ("test", "phase", "start [s]", "end [s]", "start time", "kind")
    head += ("u low", "u high", "delta_i", "periods", "Pu [s]", "baseline")
    rows: list[tuple[str, ...]] = [head]
    for p in phases:
        rows.append(
            (
                str(p["test"]),
                str(p["phase"]),
                _g(p["start_s"], 6),
                _g(p["end_s"], 6),
                local_text(p["start_time"], zone) or "-",
                p["kind"],
                _g(p["u_low"]),
                _g(p["u_high"]),
                _g(p["delta_i"], 3),
                str(p["periods"]),
                _g(p["Pu_s"]),
                p["baseline_source"],
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    for r in rows:
        lines.append(
            "  ".join(
                c.ljust(w) if i in (4, 5, 11) else c.rjust(w)
                for i, (c, w) in enumerate(zip(r, widths, strict=True))
            ).rstrip()
        )
    for r in rejected:
        when = local_text(r["start_time"], zone) or f"{_g(r['start_s'], 6)} s"
        lines.append(f"test {r['test']} at {when} not analysable: {r['reason']}")
    for w in doc["warnings"] + [w for p in phases for w in p["warnings"]]:
        lines.append(f"warning [{w['code']}]: {w['message']}")
    return "\n".join(lines)
