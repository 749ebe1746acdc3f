"""``relayid signals``: the signals a recording offers."""

from __future__ import annotations

import argparse

from .options import _g, _out, _read_options


def _signals(args: argparse.Namespace) -> int:
    import json

    from .._words import count
    from .._zones import local_text
    from ..io import detect_format, list_signals
    from ..io.ros.topics import list_topics
    from ..report.codec import warning_json

    fmt = args.format or detect_format(args.path)
    sigs = list_signals(args.path, format=fmt, options=_read_options(args))
    warns = list(getattr(sigs, "warnings", []))
    other = getattr(sigs, "other", None)
    if other is None:
        names = {s.name for s in sigs}
        # topics without a numeric field relayid reads (a String, an image): not analysable
        other = [
            {**t.to_dict(), "reason": "no numeric field relayid reads"}
            for t in list_topics(args.path, fmt) or []
            if t.name not in names and not any(n.startswith(t.name + ".") for n in names)
        ]
    else:
        other = [o.to_dict() for o in other]
    if args.json:
        doc = {
            "path": args.path,
            "format": fmt,
            "signals": [s.to_dict() for s in sigs],
            "not_analysable": other,
            "warnings": [warning_json(w) for w in warns],
        }
        _out(json.dumps(doc, indent=2), "the signals")
        return 0
    rows = [("signal", "type", "samples", "first [s]", "last [s]", "median dt [s]", "first time")]
    for s in sigs:
        rows.append(
            (
                s.name,
                s.type,
                str(s.count),
                _g(s.first_s),
                _g(s.last_s),
                _g(s.median_interval_s),
                local_text(s.first_time, args.timezone) or "-",
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = [f"{args.path} ({fmt}): {len(sigs)} signals"]
    for r in rows:
        lines.append(
            "  ".join(
                c.ljust(w) if i in (0, 1, 6) else c.rjust(w)
                for i, (c, w) in enumerate(zip(r, widths, strict=True))
            ).rstrip()
        )
    if other:
        lines.append(
            f"{count(len(other), 'topic')} without a signal relayid can analyse (not analysable):"
        )
        tw = max(len(t["topic"]) for t in other)
        yw = max(len(t["type"]) for t in other)
        for t in other:
            n = "? messages" if t["messages"] is None else count(t["messages"], "message")
            lines.append(f"  {t['topic'].ljust(tw)}  {t['type'].ljust(yw)}  {n}: {t['reason']}")
    for w in warns:
        lines.append(f"warning [{w.code}]: {w.message}")
    _out("\n".join(lines), "the signals")
    return 0
