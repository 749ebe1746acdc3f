"""Parquet historian exports (minimal wide-layout reader; the full reader replaces this)."""

from __future__ import annotations

from collections.abc import Mapping

from ..errors import ReaderError
from ..records import Recording
from . import ReadOptions, SignalSummary


def sniff(path: str) -> bool:
    try:
        with open(path, "rb") as f:
            return f.read(4) == b"PAR1"
    except OSError:
        return False


def read(path: str, roles: Mapping[str, str | None], opts: ReadOptions) -> Recording:
    raise ReaderError(f"{path}: the Parquet reader is not written yet")


def list_signals(path: str, opts: ReadOptions) -> list[SignalSummary]:
    raise ReaderError(f"{path}: the Parquet reader is not written yet")
