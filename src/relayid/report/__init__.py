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
from typing import TYPE_CHECKING, Any

from .._fs import atomic_write_text
from .._json import finite_tree
from .._version import __version__
from .._zones import local_text, zone_name
from ..records import Estimate, ModelFit, RejectedTest, Warning_, merge_warnings
from ..results import (
    BaselineSensitivity,
    Drift,
    NoiseLevel,
    PeriodBounds,
    Recommendation,
    RelaySettings,
    Replay,
    ReportSource,
    ResponsePoint,
    TestSpan,
    Trust,
    Tuning,
    UltimatePoint,
)
from . import codec

if TYPE_CHECKING:
    from ..models import Model
    from ..records import Recording, TestAnalysis
    from ..sampling import Sampling
    from ..segment import Segmentation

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

SCHEMA = "relayid.report/1"


@dataclass(frozen=True)
class Report:
    """A report: the source, one entry per relay test found, warnings and processing steps."""

    source: Mapping[str, Any]
    tests: Sequence[Mapping[str, Any]]
    warnings: Sequence[Warning_] = ()
    processing: Sequence[Mapping[str, Any]] = field(default_factory=list)
    #: stretches of relay-like activity in the recording (analysed or not); None: not counted
    tests_found: int | None = None
    #: the stretches that were not analysed, with the reason
    rejected_tests: Sequence[Mapping[str, Any]] = ()
    #: of a report read back (:meth:`from_dict`): the relayid version and the schema that
    #: wrote it (None: made here; :meth:`to_dict` writes this relayid's)
    written_by: str | None = field(default=None, compare=False)
    written_schema: str | None = field(default=None, compare=False)

    @property
    def n_analysed(self) -> int:
        """The relay tests analysed (the distinct ``tests[].test``; its phases count once)."""
        return len({r.test_id for r in self.results()})

    @property
    def n_found(self) -> int:
        """The stretches of relay-like activity found (:attr:`tests_found`; when not counted,
        the tests analysed)."""
        return self.tests_found if self.tests_found is not None else self.n_analysed

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "relayid_version": __version__,
            "source": dict(self.source),
            "warnings": [codec.warning_json(w) for w in self.warnings],
            "tests_found": self.n_found,
            "tests_analysed": self.n_analysed,
            "rejected_tests": [dict(r) for r in self.rejected_tests],
            "tests": [dict(t) for t in self.tests],
            "processing": [dict(p) for p in self.processing],
        }

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False) + "\n"

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Report:
        """The report of its JSON form (:meth:`to_dict`, or a parsed report file of any
        ``relayid.report/`` version: later versions only add fields), so that its accessors
        (frames, models, pages) work on a report read back;
        ``Report.from_dict(r.to_dict()).to_dict() == r.to_dict()``.

        Raises
        ------
        ConfigError
            Not a relayid report.
        """
        from ..errors import ConfigError

        schema = d.get("schema") if isinstance(d, Mapping) else None
        if not isinstance(schema, str) or not schema.startswith("relayid.report/"):
            raise ConfigError(f"not a relayid report (schema {schema!r}, expected {SCHEMA!r})")
        return cls(
            source=dict(d.get("source") or {}),
            tests=[dict(t) for t in d.get("tests") or []],
            warnings=tuple(codec.warning_of(w) for w in d.get("warnings") or []),
            processing=[dict(p) for p in d.get("processing") or []],
            tests_found=d.get("tests_found"),
            rejected_tests=[dict(r) for r in d.get("rejected_tests") or []],
            written_by=d.get("relayid_version"),
            written_schema=schema,
        )

    @classmethod
    def from_json(cls, text: str) -> Report:
        """:meth:`from_dict` of a report's JSON text.

        Raises
        ------
        ConfigError
            Not JSON, or not a relayid report.
        """
        from ..errors import ConfigError

        try:
            d = json.loads(text)
        except ValueError as err:
            raise ConfigError(f"not a JSON report ({err})") from None
        return cls.from_dict(d)

    @property
    def source_info(self) -> ReportSource:
        """The :attr:`source` as a typed record."""
        return codec.source_of(self.source)

    def results(self) -> tuple[TestResult, ...]:
        """Every entry of :attr:`tests` as a :class:`TestResult`."""
        return tuple(TestResult(self, i) for i in range(len(self.tests)))

    def by_test(self) -> dict[int, tuple[TestResult, ...]]:
        """The entries grouped by relay test (:attr:`TestResult.test_id`, its phases in
        order); a report from before the tests were numbered (no ``tests[].test``) is one
        test, 0."""
        groups: dict[int, list[TestResult]] = {}
        for r in self.results():
            groups.setdefault(r.test_id if "test" in r.entry else 0, []).append(r)
        return {k: tuple(v) for k, v in groups.items()}

    def rejected(self) -> tuple[RejectedTest, ...]:
        """The stretches of relay-like activity that were not analysed (``rejected_tests``)."""
        return tuple(codec.rejected_test_of(r) for r in self.rejected_tests)

    # -- from Python: DataFrames (relayid.frames) and model objects (relayid.models); each
    # ``*_frame`` covers every entry of ``tests`` (columns ``test``, ``phase``), or entry
    # ``test`` only; pandas is imported when one is called

    def test(self, i: int = 0) -> TestResult:
        """Entry ``i`` of :attr:`tests` (one per relay test phase; ``test(i).entry["test"]``
        is its number in the recording), with the same frame and model methods."""
        self.tests[i]  # IndexError now rather than later
        return TestResult(self, i)

    def estimates_frame(self, test: int | None = None) -> Any:
        """See :func:`relayid.frames.estimates_frame`."""
        from ..tables import estimates_frame

        return estimates_frame(self, test)

    def periods_frame(self, test: int | None = None) -> Any:
        """See :func:`relayid.frames.periods_frame`."""
        from ..tables import periods_frame

        return periods_frame(self, test)

    def convergence_frame(self, test: int | None = None) -> Any:
        """See :func:`relayid.frames.convergence_frame`."""
        from ..tables import convergence_frame

        return convergence_frame(self, test)

    def models_frame(self, test: int | None = None) -> Any:
        """See :func:`relayid.frames.models_frame`."""
        from ..tables import models_frame

        return models_frame(self, test)

    def tuning_frame(self, test: int | None = None) -> Any:
        """See :func:`relayid.frames.tuning_frame`."""
        from ..tables import tuning_frame

        return tuning_frame(self, test)

    def warnings_frame(self, test: int | None = None) -> Any:
        """See :func:`relayid.frames.warnings_frame`."""
        from ..tables import warnings_frame

        return warnings_frame(self, test)

    def to_frame(self, loop: str | None = None) -> Any:
        """The report's batch-summary rows (see :func:`relayid.frames.summary_frame`)."""
        from ..frames import summary_frame

        return summary_frame(self, loop=loop)

    def models(self, test: int | None = None) -> list[Model]:
        """The fitted models as :class:`relayid.models.Model` objects (``freqresp``,
        ``to_control``), of every entry or of entry ``test``."""
        from ..models import models_of

        return models_of(self, test)

    def recommended_model(self, test: int = 0) -> Model | None:
        """The recommended model of entry ``test`` (None: no model passed the checks)."""
        return next((m for m in self.models(test) if m.recommended), None)

    def _repr_html_(self) -> str:
        from ..tables import report_html

        return report_html(self)

    def __repr__(self) -> str:
        """One line: the source, its format and the tests (``print(report)`` printed the
        whole report, 28 kB; ``to_json()`` gives it all, ``format_summary`` the tables)."""
        from .._words import count

        src = self.source_info
        tests = ", ".join(repr(t) for t in self.results()[:3])
        more = f", ... ({self.n_analysed} tests)" if len(self.results()) > 3 else ""
        return (
            f"<relayid Report of {src.path!r} ({src.format}): "
            f"{count(self.n_analysed, 'relay test')} analysed"
            f"{', ' + count(len(self.warnings), 'warning') if self.warnings else ''}"
            f"{': ' + tests + more if tests else ''}>"
        )

    __str__ = __repr__


@dataclass(frozen=True)
class TestResult:
    """One entry of :attr:`Report.tests` (``report.test(i)``), with the report's frame and
    model methods for it alone."""

    __test__ = False  # (not a pytest test class)

    report: Report
    index: int

    def __repr__(self) -> str:
        """One line: the test (and phase), its Kp and Ku, the exact Ku and the recommended
        model (``print(report.test(0))`` printed its report whole)."""

        def g(name: str) -> str:
            e = self.estimates.get(name)
            return "-" if e is None or e.value is None else f"{e.value:.5g}"

        ult, rec = self.ultimate, self.recommended
        phase = f" phase {self.phase}" if self.phase else ""
        exact = f", Ku exact {ult.Ku:.5g}" if ult is not None else ""
        model = f", {rec.structure} ({rec.method})" if rec is not None else ", no trusted model"
        return f"<test {self.test_id}{phase}: Kp {g('Kp')}, Ku {g('Ku')}{exact}{model}>"

    __str__ = __repr__

    @property
    def entry(self) -> Mapping[str, Any]:
        """The entry's dict, as in the JSON report."""
        return self.report.tests[self.index]

    def to_dict(self) -> dict[str, Any]:
        return dict(self.entry)

    # -- the entry as typed records (relayid.results, relayid.records); None where the
    # entry has no such part (a refusal has no ``recommended``, a test without a crossover
    # no ``ultimate``)

    @property
    def test_id(self) -> int:
        """The test's number in the recording (``tests[].test``)."""
        return int(self.entry.get("test", self.index))

    @property
    def phase(self) -> int:
        """The phase within the test (two-step tests have two)."""
        return int(self.entry.get("phase", 0))

    @property
    def span(self) -> TestSpan:
        return codec.span_of(self.entry["window"])

    @property
    def relay(self) -> RelaySettings:
        return codec.relay_of(self.entry["relay"])

    @property
    def periods(self) -> PeriodBounds:
        return codec.periods_of(self.entry.get("periods") or {})

    @property
    def u_unit(self) -> str | None:
        """The unit of u as the recording names it (``tests[].units.u``; None: none)."""
        return (self.entry.get("units") or {}).get("u")

    @property
    def y_unit(self) -> str | None:
        """The unit of y as the recording names it (``tests[].units.y``; None: none)."""
        return (self.entry.get("units") or {}).get("y")

    @property
    def estimates(self) -> dict[str, Estimate]:
        """The estimates by name (``Kp``, ``Ku``, ``wu``, ``Pu``, ``a`` ...)."""
        return {k: codec.estimate_of(v) for k, v in (self.entry.get("estimates") or {}).items()}

    @property
    def fits(self) -> tuple[ModelFit, ...]:
        """Every fitted model (``tests[].models``), the paper's (``atv``) first."""
        return tuple(codec.fit_of(m) for m in self.entry.get("models") or [])

    @property
    def warnings(self) -> tuple[Warning_, ...]:
        return tuple(codec.warning_of(w) for w in self.entry.get("warnings") or [])

    @property
    def recommended(self) -> Recommendation | None:
        d = self.entry.get("recommended")
        return codec.recommendation_of(d) if d else None

    @property
    def refused(self) -> bool:
        """relayid states that no model is recommended (``recommended`` is null: none passes
        its checks); False when there is a recommendation, or no such field at all."""
        return "recommended" in self.entry and not self.entry["recommended"]

    @property
    def trust(self) -> Trust | None:
        d = self.entry.get("trust")
        return codec.trust_of(d) if d else None

    @property
    def ultimate(self) -> UltimatePoint | None:
        d = self.entry.get("ultimate")
        return codec.ultimate_of(d) if d else None

    @property
    def replay(self) -> Replay | None:
        d = self.entry.get("replay")
        return codec.replay_of(d) if d else None

    @property
    def tuning(self) -> Tuning | None:
        d = self.entry.get("tuning")
        return codec.tuning_of(d) if d else None

    @property
    def noise(self) -> NoiseLevel | None:
        d = self.entry.get("noise")
        return codec.noise_of(d) if d else None

    @property
    def drift(self) -> Drift | None:
        """The drift of a disturbance across the periods (None: fewer than 5 periods)."""
        d = self.entry.get("drift")
        return codec.drift_of(d) if d else None

    @property
    def baseline_sensitivity(self) -> BaselineSensitivity | None:
        d = self.entry.get("baseline_sensitivity")
        return codec.baseline_sensitivity_of(d) if d else None

    @property
    def frequency_response(self) -> tuple[ResponsePoint, ...]:
        """The measured harmonics, increasing ``k``."""
        return tuple(codec.response_point_of(p) for p in self.entry.get("frequency_response") or [])

    @property
    def per_period(self) -> tuple[Mapping[str, Any], ...]:
        """The per-period rows (``index``, ``start_s``, ``end_s``, ``Pu`` [s], ``wu`` [rad/s],
        ``a`` [y], ``Ku`` [u/y], ``Kp`` [y/u]): a table, keyed by column."""
        return tuple(self.entry.get("per_period") or [])

    @property
    def convergence(self) -> tuple[Mapping[str, Any], ...]:
        """The convergence rows (estimates and intervals over the first ``periods``): a
        table, keyed by column."""
        return tuple(self.entry.get("convergence") or [])

    @property
    def periods_needed(self) -> Mapping[str, Mapping[str, int | None]]:
        """Periods a next test needs for 95 % intervals of +-5 % (``pm5pct``) and +-1 %
        (``pm1pct``), by estimate."""
        return dict(self.entry.get("periods_needed") or {})

    def estimates_frame(self) -> Any:
        return self.report.estimates_frame(self.index)

    def periods_frame(self) -> Any:
        return self.report.periods_frame(self.index)

    def convergence_frame(self) -> Any:
        return self.report.convergence_frame(self.index)

    def models_frame(self) -> Any:
        return self.report.models_frame(self.index)

    def tuning_frame(self) -> Any:
        return self.report.tuning_frame(self.index)

    def warnings_frame(self) -> Any:
        return self.report.warnings_frame(self.index)

    def models(self) -> list[Model]:
        return self.report.models(self.index)

    def recommended_model(self) -> Model | None:
        return self.report.recommended_model(self.index)

    def _repr_html_(self) -> str:
        from ..tables import report_html

        return report_html(self.report, self.index)


def build_report(
    rec: Recording,
    sampling: Sampling,
    seg: Segmentation,
    entries: Sequence[Mapping[str, Any]],
    *,
    window: tuple[Any, Any, Any] | None,
    segment_options: Mapping[str, Any],
    u_limits: tuple[float | None, float | None],
) -> Report:
    """The report of an analysis: its ``source`` (the recording's, the SHA-256 joined if it was
    deferred, its sampling), the ``processing`` steps, the tests' ``entries``
    (:func:`test_entry`) and the segmenter's rejected stretches.  ``window``: the
    ``(start, end, test)`` the user chose (None: the whole recording)."""
    src = rec.source.resolved()
    source: dict[str, Any] = {
        "path": src.path,
        "format": src.format,
        "sha256": src.sha256,
        "signals": {
            r: src.names.get(r, rec.signals[r].name) if r in rec.signals else None
            for r in ("u", "y", "sp")
        },
        "epoch": rec.epoch.isoformat() if rec.epoch is not None else None,
        "timezone": zone_name(rec.zone) if rec.epoch is not None else None,
        "samples": {r: len(s) for r, s in rec.signals.items()},
    }
    if src.details:
        source["details"] = dict(src.details)
    source["sampling"] = codec.sampling_json(sampling)
    processing: list[dict[str, Any]] = [
        {"step": "read", "format": src.format},
        *(
            [{"step": "window", "start": window[0], "end": window[1], "test": window[2]}]
            if window is not None
            else []
        ),
        {"step": "segment", "options": dict(segment_options)},
        {"step": "estimate", "method": "paper (Shen, Wu & Yu 1996) with intervals"},
        {
            "step": "diagnose",
            "checks": "noise, chatter, drift, clipping, quantisation, saturation of u",
            "u_limits": list(u_limits),
        },
        {"step": "fit", "method": "atv"},
        {"step": "identify", "methods": "harmonics, frequency and output-error fits, tuning"},
    ]
    rejected = [
        {
            **codec.rejected_test_json(r),
            "start_time": rec.time_at(r.start),
            "end_time": rec.time_at(r.end),
        }
        for r in seg.rejected
    ]
    return Report(source, entries, tuple(rec.warnings), processing, seg.found, rejected)


def test_entry(result: TestAnalysis) -> dict[str, Any]:
    """The ``tests[]`` entry of the schema of one analysis pass's record (non-finite numbers
    as None)."""
    window, est, diag, ident = (
        result.window,
        result.estimates,
        result.diagnosis,
        result.identification,
    )
    rec, test, ref = window.recording, window.test, est.reference
    values = {k: codec.estimate_json(v) for k, v in est.values.items() if k != "D_observed"}
    if "D_observed" in est.values:
        values["D_observed"] = codec.estimate_json(est.values["D_observed"])
    entry: dict[str, Any] = {
        "test": test.test_index,
        "phase": result.phase,
        "window": {
            "start_s": test.start,
            "end_s": test.end,
            "start_time": rec.time_at(test.start),
            "end_time": rec.time_at(test.end),
        },
        "units": {"time": "s", "frequency": "rad/s", "u": rec.u.unit, "y": rec.y.unit},
        "relay": {
            "kind": test.kind,
            "h": test.h,
            "delta_i": test.delta_i,
            "delta_o": test.delta_o,
            "hysteresis": test.hysteresis,
            "u0": test.u0,
            "y0": test.y0,
            "u_high": test.u_high,
            "u_low": test.u_low,
            "action": "reverse" if test.action > 0 else "direct",
            "baseline_source": test.baseline_source,
            "baseline_span_s": list(test.baseline_span) if test.baseline_span else None,
            "noise_std": test.noise_std,
        },
        "periods": {
            "count": len(test.periods),
            "bounds_s": [[p.start, p.end] for p in test.periods],
            "indices": [p.index for p in test.periods],
            "starts_on": test.starts_on,
            "rejected": [codec.rejected_period_json(r) for r in test.rejected],
            "switches_up_s": [float(x) for x in test.switches_up],
            "switches_down_s": [float(x) for x in test.switches_down],
        },
        "sampling": {
            **(codec.sampling_json(test.sampling) if test.sampling is not None else {}),
            "switch_instants": dict(test.switch_info),
            **(
                {"y_between_samples": result.y_between_samples}
                if result.y_between_samples is not None
                else {}
            ),
        },
        "estimates": values,
        "models": [codec.fit_json(m) for m in result.models],
        "warnings": [codec.warning_json(w) for w in merge_warnings(result.warnings)],
        "kp_reference": {
            "source": ref.source,
            "u": ref.u,
            "y": ref.y,
            "u_stderr": ref.sigma_u,
            "y_stderr": ref.sigma_y,
        },
        "per_period": [dict(r) for r in est.per_period],
        "convergence": [dict(r) for r in est.convergence],
        "periods_needed": {k: dict(v) for k, v in result.periods_needed.items()},
    }
    entry.update(codec.diagnosis_json(diag))
    entry.update(codec.identification_json(ident))
    out: dict[str, Any] = finite_tree(entry)
    return out


def read_report(path: str | os.PathLike[str]) -> tuple[Report, dict[str, Any]]:
    """A report file as a :class:`Report` and its parsed JSON.

    Raises
    ------
    ConfigError
        Unreadable, not JSON, or not a relayid report (the message names the file).
    """
    from ..errors import ConfigError

    p = os.fspath(path)
    try:
        with open(p, encoding="utf-8") as f:
            d = json.load(f)
    except OSError as err:
        raise ConfigError(f"{p}: cannot read the report ({err.strerror or err})") from None
    except ValueError as err:
        raise ConfigError(f"{p}: not a JSON report ({err})") from None
    try:
        return Report.from_dict(d), d
    except ConfigError as err:
        raise ConfigError(f"{p}: {err}") from None


def read_source(report: Report | Mapping[str, Any], read_options: Any = None) -> Recording:
    """The recording a report (a :class:`Report` or its JSON form) was made from, read again
    from the path, format and signals its ``source`` names (``read_options``: a
    :class:`relayid.io.ReadOptions`, as the analysis had them).

    Raises
    ------
    RelayIdError
        The report names no source recording (or the reader's error).
    """
    from ..errors import RelayIdError
    from ..io import read

    src = (
        report.source_info
        if isinstance(report, Report)
        else codec.source_of(report.get("source") or {})
    )
    if not src.path:
        raise RelayIdError("the report names no source recording")
    return read(
        src.path,
        u=src.signals.get("u"),
        y=src.signals.get("y"),
        sp=src.signals.get("sp"),
        format=src.format,
        options=read_options,
    )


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

    rows = [("tuning", "ctrl", "Kc", "Ti [s]", "Td [s]", "GM", "PM [deg]", "Ms", "from")]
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
