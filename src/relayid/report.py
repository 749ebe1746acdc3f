"""The versioned JSON report (schema ``relayid.report/1``).

The schema is documented as a JSON Schema file shipped with the package
(``relayid/schema/report-1.json``, see :func:`schema`).  Later versions add fields; they never
rename or drop one.  Units: times in seconds (``*_s``), frequencies in rad/s, gains in units of
``y`` per unit of ``u`` (each estimate and model carries its ``unit``/``units``).  Numbers that
are not finite are written as ``null`` (JSON has no NaN).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ._fs import atomic_write_text
from ._version import __version__
from .records import Warning_

__all__ = ["SCHEMA", "Report", "schema", "write_report"]

SCHEMA = "relayid.report/1"


@dataclass(frozen=True)
class Report:
    """A report: the source, one entry per relay test found, warnings and processing steps."""

    source: Mapping[str, Any]
    tests: Sequence[Mapping[str, Any]]
    warnings: Sequence[Warning_] = ()
    processing: Sequence[Mapping[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "relayid_version": __version__,
            "source": dict(self.source),
            "warnings": [w.to_dict() for w in self.warnings],
            "tests": [dict(t) for t in self.tests],
            "processing": [dict(p) for p in self.processing],
        }

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False) + "\n"


def write_report(report: Report, path: str | os.PathLike[str]) -> None:
    """Write ``report`` as JSON to ``path`` atomically (a temporary file renamed over it)."""
    atomic_write_text(path, report.to_json())


def schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of the report."""
    from importlib.resources import files

    text = files("relayid").joinpath("schema/report-1.json").read_text(encoding="utf-8")
    result: dict[str, Any] = json.loads(text)
    return result


def _fmt(x: Any, digits: int = 4) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    return str(x)


def format_summary(report: Mapping[str, Any]) -> str:
    """A compact human summary of a report dict (for stderr)."""
    lines = [f"relayid {report['relayid_version']}: {report['source']['path']}"]
    for w in report.get("warnings", []):
        lines.append(f"  warning [{w['code']}]: {w['message']}")
    for i, t in enumerate(report["tests"]):
        r, e = t["relay"], t["estimates"]
        lines.append(
            f"test {i + 1}: {r['kind']} relay, h={_fmt(r['h'])}, delta_i={_fmt(r['delta_i'])}, "
            f"delta_o={_fmt(r['delta_o'])}, window {_fmt(t['window']['start_s'])}-"
            f"{_fmt(t['window']['end_s'])} s, {t['periods']['count']} settled periods"
        )
        for k in ("Kp", "Kp_df", "Ku", "wu", "Pu", "a", "delta_a", "D_observed"):
            if k in e:
                lines.append(
                    f"  {k:<10} {_fmt(e[k]['value']):>10}  {e[k]['unit']:<8} {e[k]['method']}"
                )
        for m in t["models"]:
            ps = ", ".join(f"{k}={_fmt(v)}" for k, v in m["params"].items())
            lines.append(f"  model {m['structure']} ({m['method']}): {ps}")
        for w in t.get("warnings", []):
            lines.append(f"  warning [{w['code']}]: {w['message']}")
    return "\n".join(lines)
