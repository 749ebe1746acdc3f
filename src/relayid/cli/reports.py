"""The subcommands of saved reports: ``relayid tune`` and ``relayid compare``."""

from __future__ import annotations

import argparse

from .options import _out


def _tune(args: argparse.Namespace) -> int:
    import json

    from ..errors import ConfigError
    from ..forms import format_forms, resolve_form
    from ..report import read_report
    from ..report.tune import tune_tests

    try:
        form = resolve_form(args.form)
    except ValueError as err:
        raise ConfigError(f"--form: {err}") from None
    _report, d = read_report(args.report)
    try:
        tests = tune_tests(d, args.test, args.pv_range, args.op_range)
    except ValueError as err:
        raise ConfigError(f"{args.report}: {err}") from None
    if not tests:
        what = "no analysed test" if args.test is None else f"no test {args.test}"
        raise ConfigError(f"{args.report}: {what} in the report")
    lines: list[str] = []
    for doc, head in tests:
        lines += ([""] if lines else []) + [head]
        if doc["rows"]:
            pct = doc["pv_range"] is not None and doc["op_range"] is not None
            lines.append(format_forms(doc["rows"], form, pct=pct, N=doc["N"]))
    if args.json:
        out = {"report": args.report, "form": form, "tests": [doc for doc, _ in tests]}
        _out(json.dumps(out, indent=2), "the tuning")
    else:
        _out("\n".join(lines), "the tuning")
    return 0


def _compare(args: argparse.Namespace) -> int:
    import json

    from .._json import finite_tree
    from ..compare import compare_reports, format_comparison

    doc = compare_reports(args.a, args.b, tests=args.tests)
    if args.json:
        _out(json.dumps(finite_tree(doc), indent=2, allow_nan=False), "the comparison")
    else:
        _out(format_comparison(doc), "the comparison")
    return 0
