"""relayid: process models from recordings of (biased-)relay feedback tests.

The public API::

    relayid.read(path, u=..., y=...)                  -> Recording   (relayid.io)
    relayid.analyze_file(path, u=..., y=...)          -> Report
    relayid.analyze_frame(df, u=..., y=...)           -> Report      (relayid.frames)
    relayid.analyze_arrays(t, u, y)                   -> Report
    relayid.recording_from_frame(df, ...), relayid.recording_from_arrays(t, u, y)
                                                      -> Recording   (relayid.io.frame)
    report.estimates_frame(), .models(), ...          (relayid.frames, relayid.models)
    relayid.read_summary(out_dir), relayid.history_frame(catalog, loop)   -> DataFrame
    relayid.analyze.analyze(recording)                -> Report
    relayid.simulate.simulate(plant, relay, ...)      -> Simulation
    relayid.Plant, relayid.Relay, relayid.Phase, relayid.write_report, relayid.schema
"""

from __future__ import annotations

# Every module imported here needs only numpy: scipy, pandas, pyarrow, matplotlib, mcap,
# rosbags and dask are imported inside the functions that use them.  The modules
# ``relayid.analyze`` and ``relayid.simulate`` keep their names (their main functions are
# ``relayid.analyze.analyze`` and ``relayid.simulate.simulate``).
from . import analyze, simulate
from ._version import __version__
from .analyze import AnalysisOptions, analyze_file  # noqa: E402
from .errors import (
    AnalysisError,
    ConfigError,
    FitError,
    InsufficientPeriodsError,
    NoRelayTestError,
    ReaderError,
    RelayIdError,
    SignalNotFoundError,
    UnknownFormatError,
)
from .frames import analyze_arrays, analyze_frame, history_frame, read_summary  # noqa: E402
from .io import ReadOptions, detect_format, list_signals, read  # noqa: E402
from .io.frame import recording_from_arrays, recording_from_frame  # noqa: E402
from .models import Model  # noqa: E402
from .plant import Plant  # noqa: E402
from .records import Recording, Signal  # noqa: E402
from .report import Report, TestResult, schema, write_report  # noqa: E402
from .simulate import Phase, Relay  # noqa: E402

__all__ = [
    "__version__",
    "AnalysisError",
    "ConfigError",
    "FitError",
    "InsufficientPeriodsError",
    "NoRelayTestError",
    "ReaderError",
    "RelayIdError",
    "SignalNotFoundError",
    "UnknownFormatError",
    "AnalysisOptions",
    "analyze",  # the module
    "analyze_file",
    "analyze_frame",
    "analyze_arrays",
    "recording_from_frame",
    "recording_from_arrays",
    "read_summary",
    "history_frame",
    "Model",
    "TestResult",
    "ReadOptions",
    "detect_format",
    "list_signals",
    "read",
    "Plant",
    "Recording",
    "Signal",
    "Report",
    "schema",
    "write_report",
    "Phase",
    "Relay",
    "simulate",  # the module
]
