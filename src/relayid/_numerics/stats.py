"""Student's t quantile and the log-scale interval of a positive quantity."""

from __future__ import annotations

import functools
import math

__all__ = ["t975", "log_interval"]


@functools.lru_cache(maxsize=4096)
def t975(dof: float) -> float:
    """The 97.5 % quantile of Student's t on ``dof`` degrees of freedom (a two-sided 95 %
    interval's factor), for a real ``dof`` (a Welch-Satterthwaite one too).
    ``scipy.special.stdtrit`` (``dof`` may be ``inf``: the normal quantile)."""
    from scipy.special import stdtrit

    return float(stdtrit(dof, 0.975))


def log_interval(m: float, se: float, q: float) -> tuple[float, float] | None:
    """The interval ``m exp(+-q se/m)`` of a positive quantity ``m`` of standard error ``se``:
    the interval of ``ln m`` (standard error ``se/m`` by the delta method) mapped back, so that
    it never reaches 0 (a symmetric ``m +- q se`` of a period or an amplitude measured on few
    noisy periods went below 0).  To first order in ``se/m`` it is the symmetric one.  None
    where ``m`` is not positive."""
    if not (m > 0 and math.isfinite(se) and se >= 0):
        return None
    r = math.exp(min(q * se / m, 300.0))  # (capped: m / r stays a positive float)
    return (m / r, m * r)
