"""Report files: reading one back (:func:`read_report`), its recording again
(:func:`read_source`), writing one atomically (:func:`write_report`) and the JSON Schema."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from .._fs import atomic_write_text
from . import codec
from .document import Report

if TYPE_CHECKING:
    from ..records import Recording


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
