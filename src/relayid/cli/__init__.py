"""Command line: parse, call the library, print.  No analysis logic lives here.

Exit status: 0 success; 1 the input was read but holds no usable relay test (or, in a batch,
some input failed); 2 usage errors and unreadable input.  Errors are printed as one line on
stderr, never as a traceback.

The modules (issue 37): :mod:`.parser` (the parser of every subcommand), one module of
handlers per kind of subcommand (:mod:`.analyze`: ``analyze`` and ``tests``; :mod:`.signals`;
:mod:`.simulate`; :mod:`.batch`: ``batch`` and ``history``; :mod:`.reports`: ``tune`` and
``compare``) and :mod:`.options` (what they share); :func:`main` here dispatches."""

from __future__ import annotations

import sys
from collections.abc import Sequence

from ..errors import AnalysisError, RelayIdError
from .analyze import _analyze, _tests
from .batch import _batch, _history
from .parser import _parser
from .reports import _compare, _tune
from .signals import _signals
from .simulate import _simulate

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``relayid`` command; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    if getattr(args, "u", None) is not None and args.u == getattr(args, "y", None):
        print(
            f"relayid: error: --u and --y both name {args.u!r}: u (the controller output) and "
            "y (the process measurement) must be two signals",
            file=sys.stderr,
        )
        return 2
    try:
        if args.command == "analyze":
            return _analyze(args)
        if args.command == "simulate":
            return _simulate(args)
        if args.command == "signals":
            return _signals(args)
        if args.command == "batch":
            return _batch(args)
        if args.command == "history":
            return _history(args)
        if args.command == "tune":
            return _tune(args)
        if args.command == "tests":
            return _tests(args)
        if args.command == "compare":
            return _compare(args)
    except AnalysisError as err:
        print(f"relayid: error: {err}", file=sys.stderr)
        return 1
    except RelayIdError as err:
        print(f"relayid: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("relayid: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `relayid signals big.bag | head`
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    parser.error(f"unknown command {args.command}")
    return 2
