"""The one home of the JSON number convention: JSON has no NaN or infinity, so a number that is
not finite is written as null (``None``), and a null read back is a missing number."""

from __future__ import annotations

import math
from typing import Any

__all__ = ["finite_or_none", "finite_tree"]


def finite_or_none(x: Any) -> float | None:
    """``x`` as a float when it is a finite number (int, float, numpy scalar), else None."""
    if x is None or isinstance(x, (str, bytes)):
        return None
    try:
        f = float(x)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def finite_tree(x: Any) -> Any:
    """``x`` with every non-finite float inside dicts, lists and tuples replaced by None
    (tuples become lists; everything else is kept as it is)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: finite_tree(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite_tree(v) for v in x]
    return x
