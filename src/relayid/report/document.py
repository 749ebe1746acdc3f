"""The report and its test entries (:class:`Report`, :class:`TestResult`): the JSON document with
its typed accessors, the frames and models of :mod:`relayid.frames` and :mod:`relayid.models`."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from .._version import __version__
from ..records import Estimate, ModelFit, RejectedTest, Warning_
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
        from ..tables import summary_frame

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
