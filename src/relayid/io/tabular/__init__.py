"""The tabular wing: CSV and Parquet historian exports.

* :mod:`.layout` -- wide or long, from the column names; the rows of each tag of a long export;
* :mod:`.times` -- time styles, epochs, naive local times to UTC (DST);
* :mod:`.values` -- numbers, digital states, quality; pyarrow arrays as numpy without pandas;
* :mod:`.assemble` -- raw signals -> :class:`~relayid.records.Recording`, signal summaries;
* :mod:`.csv`, :mod:`.parquet` -- the readers (``sniff``/``read``/``list_signals``) over them.

Importing this package imports no reader and nothing heavy.
"""
