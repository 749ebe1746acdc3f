"""mcap reader (to be written)."""

from __future__ import annotations


def sniff(path: str) -> bool:
    return False
