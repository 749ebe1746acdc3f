"""Progress of one analysis (``relayid analyze``): a ``tqdm`` bar of its stages and relay
tests, on a terminal only.

:func:`stages_bar` gives a bar when the stream is a terminal, else :data:`SILENT`, which does
nothing: a bar is never written into a captured or redirected stderr (a test's, a cron job's
log).  The bar shows itself only once the analysis has taken :data:`DELAY_S` (a short file
draws nothing); ``tqdm`` is imported only then a bar is made."""

from __future__ import annotations

import threading
from typing import IO, Any

#: seconds before the bar shows itself: only long files draw one
DELAY_S = 1.5


class Stages:
    """What :func:`relayid.analyze.analyze` tells of its work: ``stage("segmenting")``, then
    ``tests(n)`` and ``test_done()`` once per relay test.  This one does nothing."""

    def stage(self, name: str) -> None:
        """A new stage of the analysis (``"reading"``, ``"segmenting"`` ...)."""

    def tests(self, n: int) -> None:
        """The analysis of ``n`` relay tests starts."""

    def test_done(self) -> None:
        """One relay test analysed (may be called from another thread)."""

    def close(self) -> None:
        """The bar, if any, cleared."""


SILENT = Stages()


class _Bar(Stages):
    """A ``tqdm`` bar on ``stream``: the stage as its description, the tests as its count."""

    def __init__(self, stream: IO[str], label: str, delay: float) -> None:
        from tqdm import tqdm

        class _Quiet(tqdm):  # type: ignore[misc]  # (tqdm ships no type hints)
            monitor_interval = 0  # no monitor thread: a pool of --jobs may fork

        self._lock = threading.Lock()
        self._bar: Any = _Quiet(
            total=None,
            file=stream,
            desc=f"{label}: reading",
            unit="test",
            bar_format="{desc} {n_fmt}/{total_fmt} tests [{elapsed}]",
            delay=1e9,  # drawn by our timer (_show), not by tqdm's delay
            leave=False,  # the summary follows: the bar goes when done
            mininterval=0.2,
            dynamic_ncols=True,
        )
        self._label = label
        self._shown = False
        # drawn first after ``delay`` (tqdm's own delay waits for an update, and a long read
        # is one call); one timer, which ends when it has fired or is cancelled
        self._timer = threading.Timer(delay, self._show)
        self._timer.daemon = True
        self._timer.start()

    def _show(self) -> None:
        with self._lock:
            if self._bar is not None:
                self._shown = True
                self._bar.refresh()

    def _set(self, desc: str) -> None:
        self._bar.set_description_str(f"{self._label}: {desc}", refresh=self._shown)

    def stage(self, name: str) -> None:
        with self._lock:
            self._set(name)

    def tests(self, n: int) -> None:
        with self._lock:
            self._bar.total, self._bar.n, self._bar.last_print_n = n, 0, 0
            self._set("analysing")

    def test_done(self) -> None:
        with self._lock:
            self._bar.n += 1
            if self._shown:
                self._bar.refresh()

    def close(self) -> None:
        self._timer.cancel()
        with self._lock:
            if self._shown:
                self._bar.delay = 0  # (tqdm clears only a bar drawn after its delay)
                self._bar.close()  # cleared from its line (leave=False)
            else:  # never drawn: nothing to clear (close would write a blank line)
                self._bar.disable = True
            self._bar = None


def stages_bar(stream: IO[str], label: str, *, delay: float = DELAY_S) -> Stages:
    """A bar of an analysis on ``stream`` when it is a terminal, else :data:`SILENT`."""
    isatty = getattr(stream, "isatty", None)
    try:
        tty = bool(isatty()) if isatty is not None else False
    except (OSError, ValueError):  # a closed stream
        tty = False
    if not tty:
        return SILENT
    try:
        return _Bar(stream, label, delay)
    except ImportError:  # tqdm is a dependency; without it: no bar
        return SILENT
