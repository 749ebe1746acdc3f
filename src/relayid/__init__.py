"""relayid: process models from recordings of (biased-)relay feedback tests."""

from ._version import __version__

__all__ = ["__version__"]
