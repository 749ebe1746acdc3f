"""The SQLite column types of the tables of a rosbag2 storage file, and the check that refuses
a table (one line naming the file) whose rows have another."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ....errors import ReaderError

#: the SQLite types each column must have (a hostile or damaged schema: a NULL payload, a text
#: topic id, a REAL or ISO-text timestamp, a NULL or BLOB topic name gave tracebacks)
_TOPIC_TYPES = {
    "id": ("integer",),
    "name": ("text",),
    "type": ("text",),
    "serialization_format": ("text", "null"),
}


_DEFINITION_TYPES = {
    "topic_type": ("text",),
    "encoding": ("text", "null"),
    "encoded_message_definition": ("text", "null"),
}


_MESSAGE_TYPES = {
    "topic_id": ("integer",),
    "timestamp": ("integer",),
    "data": ("blob",),
}


def _check_types(
    path: str, con: Any, table: str, key: str, types: Mapping[str, tuple[str, ...]]
) -> None:
    """Refuse a table whose rows have a column of another SQLite type than ``types`` says (one
    pass over the table when every row is right).

    Raises
    ------
    ReaderError
        One line naming the file, the table, the column, how many rows, and an example.
    """
    bad = {
        col: "typeof({}) NOT IN ({})".format(col, ", ".join(f"'{t}'" for t in ok))
        for col, ok in types.items()
    }
    if con.execute(f"SELECT 1 FROM {table} WHERE {' OR '.join(bad.values())} LIMIT 1").fetchone():
        for col, where in bad.items():
            row = con.execute(
                f"SELECT {key}, typeof({col}), substr(quote({col}), 1, 40) FROM {table}"
                f" WHERE {where} LIMIT 1"
            ).fetchone()
            if row is None:
                continue
            (n,) = con.execute(f"SELECT count(*) FROM {table} WHERE {where}").fetchone()
            what = " or ".join("NULL" if t == "null" else t for t in types[col])
            raise ReaderError(
                f"{path}: {n} row(s) of table {table} have {col} of type {row[1]} (e.g. "
                f"{row[2]} at {key} {row[0]!r}), not {what}: a damaged or foreign rosbag2 "
                "storage file"
            )
