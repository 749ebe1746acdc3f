"""Times as shown to people: in a zone, and always with it.

Every time relayid prints, draws or writes into a page carries its zone: the recording's
(``--timezone``, else the zone of the file's own times, else UTC), as
``2026-03-01 09:01:00 +01:00`` or ``2026-03-01 08:01:00 UTC``.  A report keeps its times in
UTC (``start_time`` ...) and names the zone to show them in (``source.timezone``).

* :func:`zone_of` -- the ``tzinfo`` of a zone name (IANA, ``+01:00``, ``UTC``), or a
  :class:`ValueError` of one line;
* :func:`local_text` -- an ISO 8601 time (or a ``datetime``) in a zone, as text with the zone;
* :func:`parse_local` -- an ISO 8601 time typed by a person: without a zone it is in the zone
  given;
* :func:`span_text` -- "from A to B" of a recording, for errors about windows.
"""

from __future__ import annotations

import datetime as _dt
import re
from functools import lru_cache
from typing import Any

__all__ = ["zone_of", "zone_name", "local_text", "parse_local", "offset_name", "span_text"]

_UTC = _dt.timezone.utc
_OFFSET = re.compile(r"^(?:UTC|GMT)?\s*([+-])(\d{1,2})(?::?(\d{2}))?$")


@lru_cache(maxsize=64)
def zone_of(name: str | None) -> _dt.tzinfo:
    """The ``tzinfo`` of ``name``: an IANA zone (``Europe/Amsterdam``), a fixed offset
    (``+01:00``, ``-0500``) or ``UTC``/``Z``; None is UTC.

    Raises
    ------
    ValueError
        An unknown zone (the message is one line, for ``--timezone``).
    """
    if name is None:
        return _UTC
    text = str(name).strip()
    if text.upper() in ("UTC", "Z", "GMT", "ETC/UTC", "UTC (ASSUMED)"):
        return _UTC
    m = _OFFSET.match(text)
    if m:
        sign, hh, mm = m.group(1), int(m.group(2)), int(m.group(3) or 0)
        if hh > 23 or mm > 59:
            raise ValueError(f"unknown time zone {name!r} (an offset is -23:59 to +23:59)")
        off = _dt.timedelta(hours=hh, minutes=mm) * (-1 if sign == "-" else 1)
        return _UTC if not off else _dt.timezone(off)
    from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

    try:
        if not text or text.startswith(("/", ".")) or "\0" in text:
            raise ValueError(text)
        return ZoneInfo(text)
    except (ZoneInfoNotFoundError, ValueError, OSError):  # (a folder: IsADirectoryError)
        raise ValueError(
            f"unknown time zone {name!r} (use an IANA name such as 'Europe/Amsterdam', "
            "an offset such as '+01:00', or UTC)"
        ) from None


def zone_name(name: str | None) -> str:
    """The name a zone is shown by: the IANA name or offset as given, ``UTC`` for None."""
    if name is None or zone_of(name) is _UTC:
        return "UTC"
    return str(name).strip()


def offset_name(seconds: int) -> str:
    """``+01:00`` of an offset in seconds (``UTC`` for 0)."""
    if not seconds:
        return "UTC"
    sign = "-" if seconds < 0 else "+"
    h, rem = divmod(abs(int(seconds)), 3600)
    return f"{sign}{h:02d}:{rem // 60:02d}"


def _as_datetime(when: Any) -> _dt.datetime | None:
    if when is None:
        return None
    if isinstance(when, _dt.datetime):
        at = when
    else:
        try:
            at = _dt.datetime.fromisoformat(str(when).strip().replace("Z", "+00:00"))
        except ValueError:
            return None
    return at if at.tzinfo is not None else at.replace(tzinfo=_UTC)


def local_text(when: Any, zone: str | None = None, *, seconds: bool = True) -> str | None:
    """``when`` (ISO 8601 text, a time without a zone is UTC, or a ``datetime``) in ``zone``
    as ``2026-03-01 09:01:00 +01:00`` (``... UTC`` in UTC); to the second (``seconds=False``:
    to the minute); None for None.  Text that is no time comes back as it is."""
    at = _as_datetime(when)
    if at is None:
        return None if when is None else str(when)
    try:
        tz = zone_of(zone)
    except ValueError:
        tz = _UTC
    local = at.astimezone(tz)
    text = local.strftime("%Y-%m-%d %H:%M:%S" if seconds else "%Y-%m-%d %H:%M")
    off = local.utcoffset()
    return f"{text} {offset_name(int(off.total_seconds()) if off is not None else 0)}"


def parse_local(text: str, zone: str | None = None) -> _dt.datetime:
    """The time (in UTC) of ISO 8601 ``text``: with its own offset or ``Z`` as given; without
    one, a wall-clock time in ``zone`` (None: UTC), the first of a repeated hour.

    Raises
    ------
    ValueError
        Not an ISO 8601 time, or an unknown zone.
    """
    s = str(text).strip()
    if s.upper().endswith(" UTC"):
        s = s[:-4] + "+00:00"
    at = _dt.datetime.fromisoformat(s.replace("Z", "+00:00"))
    if at.tzinfo is None:
        at = at.replace(tzinfo=zone_of(zone))
    return at.astimezone(_UTC)


def span_text(first: Any, last: Any, zone: str | None, first_s: float, last_s: float) -> str:
    """``the recording runs from A to B (0-3600 s)`` with the times in ``zone`` (without an
    epoch: the seconds alone)."""
    secs = f"{first_s:g}-{last_s:g} s"
    a, b = local_text(first, zone), local_text(last, zone)
    if a is None or b is None:
        return f"the recording runs {secs}"
    return f"the recording runs from {a} to {b} ({secs})"
