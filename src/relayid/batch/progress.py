"""Progress of a batch on the terminal: a bar on a terminal, one log line per input for cron."""

from __future__ import annotations

import shutil
import time
from typing import IO

# ---------------------------------------------------------------------------- progress


class Progress:
    """A progress bar on a terminal (counts, rate, ETA), else one log line per result;
    ``quiet`` prints only failures."""

    def __init__(self, total: int, stream: IO[str], mode: str) -> None:
        self.total, self.stream, self.mode = total, stream, mode
        self.done = self.failed = 0
        self.t0 = time.monotonic()
        self._last_draw = 0.0
        if mode == "bar" and total:
            self._draw(force=True)

    def line(self, text: str) -> None:
        if self.mode == "bar":
            self.stream.write("\r\x1b[K")
        self.stream.write(text + "\n")
        if self.mode == "bar":
            self._draw(force=True)
        self.stream.flush()

    def update(self, status: str, loop: str, display: str, error: str | None) -> None:
        self.done += 1
        if status == "failed":
            self.failed += 1
        n = f"[{self.done}/{self.total}]"
        if status == "failed":
            self.line(f"relayid batch: {n} failed {loop} {display}: {error}")
        elif self.mode == "log":
            self.line(f"relayid batch: {n} ok {loop} {display}")
        elif self.mode == "bar":
            self._draw()

    def _draw(self, force: bool = False) -> None:
        t = time.monotonic()
        if not force and t - self._last_draw < 0.1 and self.done < self.total:
            return
        self._last_draw = t
        el = t - self.t0
        rate = self.done / el if el > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else None
        width = max(10, min(40, shutil.get_terminal_size((80, 20)).columns - 60))
        fill = int(width * self.done / self.total) if self.total else width
        bar = "#" * fill + "-" * (width - fill)
        eta_s = _clock(eta) if eta is not None else "--:--"
        fail = f"  {self.failed} failed" if self.failed else ""
        self.stream.write(
            f"\r\x1b[Krelayid batch [{bar}] {self.done}/{self.total} "
            f"{100 * self.done / max(self.total, 1):3.0f}%  {rate:.1f}/s  ETA {eta_s}{fail}"
        )
        self.stream.flush()

    def close(self) -> None:
        if self.mode == "bar" and self.total:
            self._draw(force=True)
            self.stream.write("\n")
            self.stream.flush()


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:d}:{s:02d}"
