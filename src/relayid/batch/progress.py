"""Progress of a batch: a ``tqdm`` bar on a terminal, one log line per input for cron.

The bar goes to the batch's stream (``sys.stderr`` by default); ``run_batch`` draws it only when
that stream is a terminal (``progress="auto"``) or when asked (``progress="bar"``), else it
writes the log lines.  ``tqdm`` is imported when a bar is drawn, not with the package.
"""

from __future__ import annotations

import os
from typing import IO, Any


def without_path(error: str | None, display: str) -> str:
    """``error`` without its leading ``"<path>: "`` when that path is the input ``display``
    names (as given, or the same file by another name): a line that names the input already
    need not repeat it (``failed default in/x.csv: /abs/in/x.csv: cannot pick ...``)."""
    text = error or ""
    head, sep, rest = text.partition(": ")
    if not sep or not rest:
        return text
    if head == display:
        return rest
    try:
        same = os.path.basename(head) == os.path.basename(display) and (
            os.path.realpath(head) == os.path.realpath(display)
        )
    except (OSError, ValueError):
        same = False
    return rest if same else text


# ---------------------------------------------------------------------------- progress


class Progress:
    """A progress bar on a terminal (done/total, rate, ETA, failures), else one log line per
    result; ``quiet`` prints only failures.  A failure is always a line of its own, above the
    bar."""

    def __init__(self, total: int, stream: IO[str], mode: str) -> None:
        self.total, self.stream, self.mode = total, stream, mode
        self.done = self.failed = 0
        self._bar: Any = _bar(total, stream) if mode == "bar" and total else None

    def line(self, text: str) -> None:
        """One line of text (above the bar, which is drawn again below it)."""
        if self._bar is not None:
            self._bar.write(text, file=self.stream)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def update(self, status: str, loop: str, display: str, error: str | None) -> None:
        self.done += 1
        if status == "failed":
            self.failed += 1
        n = f"[{self.done}/{self.total}]"
        if status == "failed":
            self.line(f"relayid batch: {n} failed {loop} {display}: {without_path(error, display)}")
        elif self.mode == "log":
            self.line(f"relayid batch: {n} ok {loop} {display}")
        if self._bar is not None:
            if status == "failed":
                self._bar.set_postfix_str(f"{self.failed} failed", refresh=False)
            self._bar.update(1)

    def close(self) -> None:
        """The bar drawn a last time, complete, and left on its line."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
            self.stream.flush()


def _bar(total: int, stream: IO[str]) -> Any:
    """A ``tqdm`` bar of ``total`` inputs on ``stream``, drawn at most every 0.1 s."""
    from tqdm import tqdm

    class _Bar(tqdm):  # type: ignore[misc]  # (tqdm ships no type hints)
        # no monitor thread: the local engine forks its workers while the bar is up
        monitor_interval = 0

    return _Bar(
        total=total,
        file=stream,
        desc="relayid batch",
        unit="input",
        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} "
        "[{elapsed}, ETA {remaining}, {rate_fmt}{postfix}]",
        dynamic_ncols=True,
        mininterval=0.1,
        disable=False,  # the caller decided: a bar even when the stream is no terminal
        leave=True,
    )
