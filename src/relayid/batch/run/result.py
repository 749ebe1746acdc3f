"""What a batch run was asked (:class:`BatchOptions`, checked before any work starts) and what it
did (:class:`BatchResult`)."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Any

from ..._store import is_url
from ..._store import join as _url_join
from ...errors import ConfigError
from ..engines import ENGINES


class _OutputFailed(Exception):
    """Writing a result into ``--out`` failed: the batch stops (see :func:`run_batch`)."""

    def __init__(self, path: str, err: BaseException) -> None:
        super().__init__(path)
        self.path = path
        self.reason = getattr(err, "strerror", None) or str(err) or type(err).__name__


@dataclass
class BatchResult:
    """What :func:`run_batch` did."""

    out: str
    rows: list[dict[str, Any]] = field(default_factory=list)  # the summary, one per input x loop
    processed: int = 0  # analysed in this run
    skipped: int = 0  # unchanged since the last run
    ok: int = 0
    failed: int = 0
    ignored: int = 0  # recordings that matched no loop
    hashed: int = 0  # inputs the parent read for their SHA-256 (a changed size or mtime)
    pruned: int = 0  # results of input x loop pairs gone since the last run, dropped (prune)
    stale: int = 0  # such results kept (no prune)
    elapsed_s: float = 0.0
    run_id: int = 0
    notes: list[str] = field(default_factory=list)
    #: figures and pages the workers drew (plots, html), as written; the drawings that failed
    drawn: list[str] = field(default_factory=list)
    output_errors: list[str] = field(default_factory=list)
    #: inputs left out because their file name is not UTF-8 text (as found, escaped)
    bad_names: list[str] = field(default_factory=list)
    #: files found in folders or by globs that are not analysed, by reason (``".xlsx"``,
    #: ``"not a recording"``)
    passed_over: dict[str, int] = field(default_factory=dict)
    #: nothing to analyse: no recording under the inputs, or none that matched a loop
    empty: bool = False
    #: ``allow_empty``: a batch with nothing to analyse succeeds
    allow_empty: bool = False

    @property
    def exit_code(self) -> int:
        """0 every input x loop succeeded (or was unchanged), 1 some failed, or there was
        nothing to analyse (unless :attr:`allow_empty`)."""
        if self.failed or self.bad_names:
            return 1
        return 1 if self.empty and not self.allow_empty else 0

    #: the catalog file (``DIR/catalog.sqlite``, ``--catalog PATH``, or for ``--out`` on a
    #: store a file under ``~/.cache/relayid/stores/``)
    catalog: str = ""
    #: bytes the workers fetched from stores for the inputs analysed (0 for local files)
    bytes_read: int = 0

    @property
    def summary_csv(self) -> str:
        return (
            _url_join(self.out, "summary.csv")
            if is_url(self.out)
            else (os.path.join(self.out, "summary.csv"))
        )

    @property
    def summary_parquet(self) -> str:
        return (
            _url_join(self.out, "summary.parquet")
            if is_url(self.out)
            else (os.path.join(self.out, "summary.parquet"))
        )


@dataclass(frozen=True)
class BatchOptions:
    """How a batch runs (see :func:`run_batch` for each field); :meth:`check` refuses a bad one
    before any work starts."""

    jobs: int | None = None
    engine: str = "local"
    scheduler: str | None = None
    force: bool = False
    progress: str = "auto"
    timeout_s: float | None = None
    prune: bool = False
    plots: bool = False
    html: bool = False

    def check(self) -> None:
        """Raise :class:`~relayid.errors.ConfigError` for an option that cannot work."""
        if self.engine not in ENGINES:
            raise ConfigError(f"unknown engine {self.engine!r}; choose local or dask")
        if self.jobs is not None and self.jobs < 1:
            raise ConfigError(f"--jobs must be at least 1, not {self.jobs}")
        if self.scheduler and self.engine != "dask":
            raise ConfigError("--scheduler needs --engine dask")
        t = self.timeout_s
        if t is not None and not (t > 0 and math.isfinite(t)):
            raise ConfigError(f"--timeout must be a positive number of seconds, not {t}")
        if t is not None and self.engine != "local":
            raise ConfigError(
                "--timeout works with the local engine only (a dask task cannot be stopped)"
            )
        if self.progress not in ("auto", "bar", "log", "quiet"):
            raise ConfigError(f"unknown progress mode {self.progress!r}")

    @property
    def n_jobs(self) -> int:
        return self.jobs or os.cpu_count() or 1

    @property
    def outputs(self) -> tuple[str, ...]:
        """What the workers draw besides the report (:attr:`relayid.batch.plan.Task.outputs`)."""
        return (*(("png",) if self.plots else ()), *(("page",) if self.html else ()))
