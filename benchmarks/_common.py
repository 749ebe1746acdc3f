"""Shared bits of the benchmark scripts: the machine line, markdown tables, and timing one
contender in a fresh child process (time, CPU time and peak RSS)."""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable, Sequence


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return (
        f"{platform.system()} {platform.machine()}, {os.cpu_count()} cores ({cpu}), "
        f"Python {platform.python_version()}, {_dt.date.today().isoformat()}"
    )


def table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    def cell(x: object) -> str:
        return x if isinstance(x, str) else ("-" if x is None else f"{x:.3g}")

    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cell(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def _status_mib(key: str) -> float:
    # VmHWM is the peak RSS of this process image (ru_maxrss would include the parent's)
    with open("/proc/self/status") as f:
        line = next(ln for ln in f if ln.startswith(key + ":"))
    return int(line.split()[1]) / 1024


def measure_in_child(work: Callable[[], int]) -> None:
    """Run ``work`` (returns a row count) once in this child process and print JSON: wall and
    CPU seconds (all threads), peak RSS and RSS before the work [MiB].  Imports belong before
    the call, so that they are not measured."""
    base = _status_mib("VmRSS")
    c0 = os.times()
    t0 = time.perf_counter()
    rows = work()
    sec = time.perf_counter() - t0
    c1 = os.times()
    cpu = (c1.user - c0.user) + (c1.system - c0.system)
    peak = _status_mib("VmHWM")
    import resource

    # the largest peak RSS of the processes this one started (a pool's workers) [MiB]
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    print(
        json.dumps(
            {
                "seconds": sec,
                "cpu": cpu,
                "peak_mib": peak,
                "base_mib": base,
                "children_peak_mib": kids,
                "rows": rows,
            }
        )
    )


def run_child(script: str, mode: str, path: str) -> dict[str, float]:
    """``python SCRIPT --child MODE PATH`` and the JSON it printed last."""
    out = subprocess.run(
        [sys.executable, script, "--child", mode, path], check=True, capture_output=True, text=True
    ).stdout
    result: dict[str, float] = json.loads(out.strip().splitlines()[-1])
    return result
