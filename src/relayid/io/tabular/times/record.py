"""The parsed times of a column (:class:`Times`), and ``NS``, nanoseconds a second."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ....records import Warning_

NS = 1_000_000_000


@dataclass
class Times:
    """Parsed times of a column, one entry per row.

    ``ns`` int64 nanoseconds since 1970 (UTC when ``kind == "utc"``, wall clock when
    ``"naive"``), or ``seconds`` float64 relative seconds when ``kind == "relative"``.
    ``valid`` marks rows whose time parsed.  ``zone``: the file's own zone of times with a UTC
    offset (``+01:00``, an Arrow timestamp's zone), when one zone holds for all; else None.
    """

    kind: str  # "utc" | "naive" | "relative"
    valid: np.ndarray
    ns: np.ndarray | None = None
    seconds: np.ndarray | None = None
    style: str = ""
    notes: list[Warning_] = field(default_factory=list)
    bad_examples: list[str] = field(default_factory=list)
    zone: str | None = None

    def take(self, idx: np.ndarray | slice) -> Times:
        """The rows ``idx`` (a ``slice`` is a view, no copy)."""
        return Times(
            self.kind,
            self.valid[idx],
            None if self.ns is None else self.ns[idx],
            None if self.seconds is None else self.seconds[idx],
            self.style,
            zone=self.zone,
        )
