"""The whole exception hierarchy of relayid.

Every error relayid raises on purpose derives from :class:`RelayIdError`; each subclass also
inherits the builtin exception that fits, so callers may catch either (``except KeyError`` works
for a missing signal).  Messages are one line and name the file where one is involved; the CLI
prints them as they are and maps them to exit codes.
"""

from __future__ import annotations

__all__ = [
    "RelayIdError",
    "ReaderError",
    "UnknownFormatError",
    "SignalNotFoundError",
    "TruncatedFileError",
    "AnalysisError",
    "NoRelayTestError",
    "InsufficientPeriodsError",
    "FitError",
    "ConfigError",
    "MissingExtraError",
    "BatchError",
    "CatalogError",
]


class RelayIdError(Exception):
    """Base class of every relayid error."""


class ReaderError(RelayIdError, OSError):
    """A recording could not be read (unreadable, corrupt, empty, unsupported content)."""


class UnknownFormatError(ReaderError, ValueError):
    """The format of a recording could not be detected, or ``format=`` names no reader."""


class SignalNotFoundError(ReaderError, KeyError):
    """A requested signal (column, tag or topic field) is not in the recording."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class TruncatedFileError(ReaderError):
    """The file ends before its own structure says it should, and nothing usable was before it."""


class AnalysisError(RelayIdError, ValueError):
    """The recording was read, but the analysis cannot give an answer."""


class NoRelayTestError(AnalysisError):
    """No relay-feedback test (a sustained two-level oscillation of ``u``) was found."""


class InsufficientPeriodsError(AnalysisError):
    """A relay test was found, but it has too few complete, settled periods to estimate from."""


class FitError(AnalysisError):
    """A model could not be fitted (no real solution, or the optimiser failed)."""


class ConfigError(RelayIdError, ValueError):
    """A configuration file or a command-line option is invalid."""


class MissingExtraError(RelayIdError, ImportError):
    """An optional dependency is not installed (the message names the extra to install)."""


class BatchError(RelayIdError, RuntimeError):
    """The batch cannot run (bad input path, output folder in use, scheduler unreachable)."""


class CatalogError(RelayIdError, OSError):
    """The catalog cannot be opened, or is not a relayid catalog."""
