"""What the subcommands share: the reading and analysis options from the parsed arguments, and
writing to standard output (a failed write is one line)."""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

from ..errors import ConfigError


def _read_options(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    from ..io import ReadOptions

    return ReadOptions(
        sample_time=args.sample_time,
        timezone=args.timezone,
        time_source=args.time_source,
        time_column=args.time_column,
        tag_column=args.tag_column,
        value_column=args.value_column,
        quality_column=args.quality_column,
    )


def _out(text: str, what: str, end: str = "\n") -> None:
    """Write ``text`` to standard output; a failed write (a full disk, ``> /dev/full``) is one
    line, not a traceback (and not a second one when Python flushes stdout at exit)."""
    try:
        sys.stdout.write(text + end)
        sys.stdout.flush()
    except BrokenPipeError:
        raise
    except OSError as err:
        try:  # what is still buffered would fail again at exit
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        why = err.strerror or err
        raise ConfigError(f"cannot write {what} to standard output ({why})") from None


def _g(x: float | None) -> str:
    return "-" if x is None else f"{x:.6g}"


def _read_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The reading options of ``analyze`` and ``tests``: signals, format and reader options."""
    return {
        "u": args.u,
        "y": args.y,
        "sp": args.sp,
        "y0_from": args.y0_from,
        "format": args.format,
        "read_options": _read_options(args),
    }


def _analysis_options(args: argparse.Namespace, **extra: Any) -> Any:
    """The :class:`relayid.analyze.AnalysisOptions` of ``analyze`` and ``tests``."""
    from ..analyze import AnalysisOptions

    return AnalysisOptions(
        u0=args.u0,
        y0=args.y0,
        u_min=args.u_min,
        u_max=args.u_max,
        scan_time=args.scan_time,
        start=args.start,
        end=args.end,
        test=args.test,
        **extra,
    )
