"""Times of historian exports: parsing the styles, and naive local times to UTC.

:func:`parse_times`: ISO 8601 with ``Z`` or an offset, naive ISO 8601, historian styles
(``05-Mar-2026 08:00:00.000``, ``05-Mar-26 08:00:00``, ``2026/03/05 08:00:00``,
``05.03.2026 08:00:00``, ``3/5/2026 8:00:00 AM``, ``05/03/2026 08:00``), epoch
seconds/ms/us/ns (by magnitude, or by a unit in the column name), plain seconds, ``HH:MM:SS``
elapsed time.  Naive local times are converted with :func:`localize` (``--timezone``).

**Ambiguous local times** (the repeated hour when DST ends) are resolved by the order of the
data: a sample in the repeated hour is taken as the *first* pass (summer time) until the wall
clock of that signal steps back (or repeats) inside the repeated hour; from that sample on it is
the *second* pass (standard time).  When a signal's samples never step back inside the repeated
hour the order cannot tell; they are taken as the first pass and a warning says how many.
Non-existent local times (the skipped hour when DST starts) get the offset in force before the
change (like :mod:`zoneinfo` with ``fold=0``) and a warning.

The modules: :mod:`.record` (:class:`Times`), :mod:`.parse` (the entry points),
:mod:`.columns` (typed and numeric columns), :mod:`.strings` (string columns), :mod:`.styles`
(the historian styles) and :mod:`.zones` (:func:`localize`).  Every name of the former module
``times.py`` is importable from here, its parts (``_FixedFields``, ...) as well.
"""

from __future__ import annotations

from .columns import _duration_times as _duration_times
from .columns import _number_column_times as _number_column_times
from .columns import _numeric_times as _numeric_times
from .columns import _past_midnight as _past_midnight
from .columns import _time_of_day_times as _time_of_day_times
from .columns import _timestamp_times as _timestamp_times
from .parse import (
    parse_layout_times,
    parse_times,
)
from .record import (
    NS,
    Times,
)
from .strings import _NUMBER as _NUMBER
from .strings import _bad_examples as _bad_examples
from .strings import _iso_times as _iso_times
from .strings import _number_string_times as _number_string_times
from .strings import _sample as _sample
from .strings import _string_times as _string_times
from .styles import _HMS as _HMS
from .styles import _MONTHS as _MONTHS
from .styles import _MONTHS_EXTRA as _MONTHS_EXTRA
from .styles import _TZ as _TZ
from .styles import _Y_MAX as _Y_MAX
from .styles import _Y_MIN as _Y_MIN
from .styles import (
    STYLES,
    sample_zone,
)
from .styles import _calendar_days as _calendar_days
from .styles import _day_month as _day_month
from .styles import _days_from_civil as _days_from_civil
from .styles import _FixedFields as _FixedFields
from .styles import _offset_zone as _offset_zone
from .styles import _parse_styled as _parse_styled
from .styles import _RegexFields as _RegexFields
from .zones import _transitions as _transitions
from .zones import _zone as _zone
from .zones import localize

__all__ = [
    "NS",
    "STYLES",
    "Times",
    "parse_times",
    "parse_layout_times",
    "localize",
    "sample_zone",
]
