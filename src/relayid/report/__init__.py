"""The versioned JSON report (schema ``relayid.report/1``).

The schema is documented as a JSON Schema file shipped with the package
(``relayid/schema/report-1.json``, see :func:`schema`).  Later versions add fields; they never
rename or drop one.  Units: times in seconds (``*_s``), frequencies in rad/s, gains in units of
``y`` per unit of ``u`` (each estimate and model carries its ``unit``/``units``).  Numbers that
are not finite are written as ``null`` (JSON has no NaN).

The modules (issue 37): :mod:`.document` (:class:`Report` and :class:`TestResult`, the
report read through typed accessors), :mod:`.build` (an analysis's report and its test
entries), :mod:`.codec` (every record to and from its JSON), :mod:`.files` (report files,
the source recording again, the JSON Schema), :mod:`.summary` (the terminal summary) and
:mod:`.tune` (a saved report's tuning in a controller's form).
"""

from __future__ import annotations

from . import codec as codec
from .build import build_report, test_entry
from .document import SCHEMA, Report, TestResult
from .files import read_report, read_source, schema, write_report
from .summary import format_summary as format_summary

__all__ = [
    "SCHEMA",
    "Report",
    "TestResult",
    "build_report",
    "read_report",
    "read_source",
    "schema",
    "test_entry",
    "write_report",
]
