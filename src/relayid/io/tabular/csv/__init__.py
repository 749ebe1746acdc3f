"""CSV historian exports, read with pyarrow's CSV reader.

The dialect is sniffed from the first 64 KiB (:func:`dialect`): encoding (UTF-8 with or without
BOM, UTF-16 with BOM, else Latin-1), delimiter (``,`` ``;`` tab ``|``), decimal comma, the
header line (the first line of the biggest block -- lines x fields -- of consecutive lines with
the same number of fields; lines before it are junk) and whether there is a header at all.
Lines after the header with a different number of fields (junk after the data, a broken row)
are skipped by pyarrow's ``invalid_row_handler`` and counted.  A row of short texts under the
header (``s;%;degC``) is a units row.  The layout (wide or long, a time column or a date and a
time-of-day column) comes from the header, see :func:`relayid.io.tabular.layout.detect_layout`;
without a time column ``ReadOptions.sample_time`` numbers the rows.  Empty cells of a wide
export are "no sample" (exception-compressed exports); in a long export an empty value is a
bad sample.

Limits: the header must be within the first 400 lines (64 KiB) of the file; the junk lines
before it must not have as many fields as the header.

Warning codes: ``junk-lines-skipped``, ``bad-values-dropped``, ``bad-timestamps-dropped``,
``signals-picked``, ``sample-time-ignored``, ``timezone-assumed-utc``, ``times-sorted``,
``ambiguous-local-times``, ``nonexistent-local-times``, ``ambiguous-date-order``.

Parts: :mod:`.sniffing` (the dialect, :func:`sniff`), :mod:`.table` (pyarrow's reading, junk
lines, bytes that are not UTF-8) and :mod:`.reader` (:func:`read`, :func:`list_signals`).
"""

from __future__ import annotations

from .reader import list_signals, read
from .sniffing import Dialect, dialect, header_rows, sniff, title_rows

__all__ = ["sniff", "read", "list_signals", "dialect", "Dialect", "title_rows", "header_rows"]
