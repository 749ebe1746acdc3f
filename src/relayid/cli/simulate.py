"""``relayid simulate``: a relay test of a given plant simulated and written as a log."""

from __future__ import annotations

import argparse
import sys


def _simulate(args: argparse.Namespace) -> int:
    from ..errors import ConfigError
    from ..io.writers import write_log
    from ..plant import Plant, parse_coefficients
    from ..records import parse_iso_time
    from ..simulate import Relay, simulate

    plant = Plant(
        parse_coefficients(args.num, "--num"),
        parse_coefficients(args.den, "--den"),
        args.delay,
        args.gain,
    )
    names = [n.strip() for n in args.names.split(",")]
    if len(names) != 3 or not all(names):
        raise ConfigError("--names takes three comma-separated names: u,y,sp")
    try:
        epoch = parse_iso_time(args.start_time) if args.start_time else None
    except ValueError:
        raise ConfigError(f"--start-time: {args.start_time!r} is not ISO 8601") from None
    try:
        sim = simulate(
            plant,
            Relay(args.h, args.delta_i, args.delta_o, args.hysteresis),
            duration=args.duration,
            scan_time=args.scan_time,
            u0=args.u0,
            y0=args.y0,
            pre_time=args.pre,
            post_time=args.post,
            noise_std=args.noise_std,
            seed=args.seed,
            record_every=args.record_every,
        )
    except ValueError as err:
        raise ConfigError(f"simulate: {err}") from err
    series = sim.series(dict(zip(("u", "y", "sp"), names, strict=True)), with_sp=not args.no_sp)
    out = args.output
    try:
        write_log(out, series, epoch)
    except ValueError as err:
        raise ConfigError(str(err)) from None
    print(f"relayid: wrote {len(sim.t)} samples to {out}", file=sys.stderr)
    return 0
