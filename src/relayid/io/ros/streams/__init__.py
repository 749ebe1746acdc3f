"""The container-independent part of the ROS/MCAP wing: streams of raw messages -> signals.

A container reader (:mod:`.mcap`, :mod:`.bag1`, :mod:`.bag2`) finds the messages of every
channel/connection/topic as a :class:`Stream` (log times and payloads, kept in one buffer as a
:class:`~.decoding.Packed`) and returns a :class:`Scan`; :func:`build_recording` and
:func:`build_summaries` name the signals, look up the requested ones, decode them
(:func:`make_decoder`) and build the :class:`~relayid.records.Recording` or the signal listing.

A signal is ``/topic.field.sub`` (``/topic.field[3]`` for an array element), or ``/topic`` when
the message has exactly one numeric field.  Times come from the message log time, or from
``header.stamp`` with ``time_source="header"``.  The counts read are compared with the file's
own counts and a shortfall is reported as a warning.

The parts: :mod:`.decoders` (:func:`make_decoder` and its cache), :mod:`.stamps` (log times as
int64, implausible stamps, the epoch), :mod:`.scan` (:class:`Stream`, :func:`finish_streams`,
:class:`Scan`), :mod:`.naming` (the topics' leaves, signal names and their lookup), :mod:`.decode`
(the needed topics decoded, with their warnings), :mod:`.recording` (:func:`build_recording`) and
:mod:`.summaries` (:func:`build_summaries`).
"""

from __future__ import annotations

from .decode import _decode_targets as _decode_targets
from .decode import _decode_topic as _decode_topic
from .decode import _decode_warnings as _decode_warnings
from .decode import _Decoded as _Decoded
from .decode import _Targets as _Targets
from .decoders import _DECODER_CACHE as _DECODER_CACHE
from .decoders import DEFINITION_LIMIT as DEFINITION_LIMIT
from .decoders import make_decoder as make_decoder
from .naming import _canon as _canon
from .naming import _lookup as _lookup
from .naming import _name_map as _name_map
from .naming import _no_signals_error as _no_signals_error
from .naming import _sample as _sample
from .naming import _short as _short
from .naming import _TopicInfo as _TopicInfo
from .naming import _topics as _topics
from .recording import _completeness as _completeness
from .recording import _dedupe as _dedupe
from .recording import _drop_bad_samples as _drop_bad_samples
from .recording import _first_stamps as _first_stamps
from .recording import _role_targets as _role_targets
from .recording import build_recording as build_recording
from .scan import Scan as Scan
from .scan import Stream as Stream
from .scan import _Block as _Block
from .scan import fill_firsts as fill_firsts
from .scan import finish_streams as finish_streams
from .stamps import _epoch_ns as _epoch_ns
from .stamps import _stamp_text as _stamp_text
from .stamps import _to_datetime as _to_datetime
from .stamps import ns_array as ns_array
from .stamps import plausible_stamps as plausible_stamps
from .summaries import build_summaries as build_summaries

__all__ = [
    "Stream",
    "Scan",
    "finish_streams",
    "fill_firsts",
    "make_decoder",
    "build_recording",
    "build_summaries",
    "ns_array",
    "plausible_stamps",
]
