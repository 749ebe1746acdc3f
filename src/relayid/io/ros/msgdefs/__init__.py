"""ROS 1 and ROS 2 message definitions -> numeric fields, and the walkers of their payloads.

ROS 2 CDR (``cdr``) and ROS 1 (``ros1``) messages are decoded from the message definitions
embedded in the file (``ros2msg``, ``ros2idl``, ``ros1msg`` schemas; custom types included;
types without a definition are taken from the standard ROS 2 definitions).  The type is walked
once over all payloads at a time (:class:`_VecWalker`: positions are arrays, string and sequence
lengths gathered with numpy), so a field costs one gather whatever the layouts; payloads that are
cut short, and types with sequences of structures, go through the layout-by-layout path (the
fields of every message sharing a layout gathered at once).  ``decoding.BULK = False`` switches
the bulk paths off (the tests compare the two).

The modules: :mod:`.definitions` (:func:`parse_definitions`, :func:`check_nesting`),
:mod:`.walk` (the record walk over one payload, :class:`_Walker`), :mod:`.vecwalk` (the bulk
walk, :class:`_VecWalker`) and :mod:`.decoder` (:class:`RosDecoder`).  Every name of the former
module ``msgdefs.py`` is importable from here (``_MAX_LAYOUTS`` is read in :mod:`.decoder`: patch
it there).
"""

from __future__ import annotations

from .decoder import _MAX_LAYOUTS as _MAX_LAYOUTS
from .decoder import RosDecoder as RosDecoder
from .definitions import _ARRAY as _ARRAY
from .definitions import _BASE as _BASE
from .definitions import _NAME as _NAME
from .definitions import _SEQUENCE as _SEQUENCE
from .definitions import _TYPES_CACHE as _TYPES_CACHE
from .definitions import MAX_NESTING as MAX_NESTING
from .definitions import _split_sections as _split_sections
from .definitions import _store_types as _store_types
from .definitions import _sub_type as _sub_type
from .definitions import check_nesting as check_nesting
from .definitions import parse_definitions as parse_definitions
from .vecwalk import _VecWalker as _VecWalker
from .walk import _ENC_NAME as _ENC_NAME
from .walk import _PRIMS as _PRIMS
from .walk import _Plan as _Plan
from .walk import _Walker as _Walker

__all__ = ["RosDecoder", "parse_definitions"]
