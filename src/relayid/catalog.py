"""The SQLite catalog of ``relayid batch`` (``DIR/catalog.sqlite``, stdlib :mod:`sqlite3`).

Tables:

* ``results`` -- the current state of every input x loop ever processed into ``DIR``: path
  (or URL), size, mtime, sha256 (of an object on a store: ``etag:<ETag>:<size>``, never a
  hash), format, config hash, status, error, report path (relative to ``DIR``),
  tool version, timestamps and the summary row (JSON).  A rerun compares against it.
* ``history`` -- append-only, one row per relay test of each processing: the test's index in
  its recording (``test``), its estimates (``Kp``, ``Ku``, ``wu``, ``Pu``, periods; the row's
  ``summary`` JSON holds the interval of ``Kp`` and the model) with the test's start and the
  processing's time; ``relayid history`` reads it.  (Schema 1 catalogs gain the ``test`` column
  when a batch next writes to them.)
* ``runs`` -- one row per ``relayid batch`` run: times, version, config, counts.

The catalog is in WAL mode and has one writer (the driver).  A result is committed only after
its report file is in place (renamed over its final name), so a batch killed at any point
leaves every committed row pointing at a complete report; a report without a row is simply
redone by the next run.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import sqlite3
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from ._json import finite_or_none as _num
from .errors import CatalogError

__all__ = ["CATALOG_NAME", "Catalog", "CatalogError", "PreviousResult", "catalog_path", "now"]

CATALOG_NAME = "catalog.sqlite"
_SCHEMA_VERSION = 2  # 2: history.test (one history row per relay test of a recording)

_DDL = """
CREATE TABLE IF NOT EXISTS runs (
    run_id        INTEGER PRIMARY KEY AUTOINCREMENT,
    started_at    TEXT NOT NULL,
    finished_at   TEXT,
    tool_version  TEXT NOT NULL,
    config_path   TEXT,
    config_sha256 TEXT,
    engine        TEXT,
    jobs          INTEGER,
    inputs        TEXT,
    n_tasks       INTEGER,
    n_ok          INTEGER,
    n_failed      INTEGER,
    n_skipped     INTEGER
);
CREATE TABLE IF NOT EXISTS results (
    input         TEXT NOT NULL,
    loop          TEXT NOT NULL,
    display       TEXT NOT NULL,
    size          INTEGER,
    mtime_ns      INTEGER,
    sha256        TEXT,
    format        TEXT,
    config_hash   TEXT NOT NULL,
    status        TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    error         TEXT,
    report        TEXT,
    tool_version  TEXT NOT NULL,
    first_seen_at TEXT NOT NULL,
    processed_at  TEXT NOT NULL,
    run_id        INTEGER,
    duration_s    REAL,
    summary       TEXT,
    PRIMARY KEY (input, loop)
);
CREATE TABLE IF NOT EXISTS history (
    id            INTEGER PRIMARY KEY AUTOINCREMENT,
    run_id        INTEGER,
    input         TEXT NOT NULL,
    loop          TEXT NOT NULL,
    display       TEXT NOT NULL,
    sha256        TEXT,
    config_hash   TEXT,
    status        TEXT NOT NULL,
    error         TEXT,
    recorded_at   TEXT,
    processed_at  TEXT NOT NULL,
    Kp REAL, Ku REAL, wu REAL, Pu REAL, periods INTEGER,
    report        TEXT,
    summary       TEXT,
    test          INTEGER
);
CREATE INDEX IF NOT EXISTS history_loop ON history (loop, recorded_at, processed_at);
"""


#: upsert of a ``results`` row (:meth:`Catalog.record`)
_UPSERT_RESULT = """INSERT INTO results (input, loop, display, size, mtime_ns, sha256, format,
       config_hash, status, error, report, tool_version, first_seen_at,
       processed_at, run_id, duration_s, summary)
   VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)
   ON CONFLICT (input, loop) DO UPDATE SET
       display = excluded.display, size = excluded.size,
       mtime_ns = excluded.mtime_ns, sha256 = excluded.sha256,
       format = excluded.format, config_hash = excluded.config_hash,
       status = excluded.status, error = excluded.error,
       report = excluded.report, tool_version = excluded.tool_version,
       processed_at = excluded.processed_at, run_id = excluded.run_id,
       duration_s = excluded.duration_s, summary = excluded.summary"""

#: a ``history`` row (:meth:`Catalog.record`)
_INSERT_HISTORY = """INSERT INTO history (run_id, input, loop, display, sha256, config_hash,
       status, error, recorded_at, processed_at, Kp, Ku, wu, Pu, periods,
       report, summary, test)
   VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)"""


def _history_values(
    one: Mapping[str, Any], recorded_at: str | None, processed_at: str, report: str | None
) -> tuple[Any, ...]:
    """The columns of a ``history`` row from ``recorded_at`` on, for the summary row ``one`` of
    one relay test (the test's start, else the recording's time)."""
    return (
        one.get("test_start") or recorded_at,
        processed_at,
        _num(one.get("Kp")),
        _num(one.get("Ku")),
        _num(one.get("wu")),
        _num(one.get("Pu")),
        one.get("periods"),
        report,
        json.dumps(dict(one), allow_nan=False, default=str),
        one.get("test"),
    )


def now() -> str:
    """The current UTC time, ISO 8601 with microseconds."""
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="microseconds")


def catalog_path(where: str | os.PathLike[str]) -> str:
    """``where`` itself if it is a file, else ``where/catalog.sqlite``."""
    p = os.fspath(where)
    return p if os.path.isfile(p) else os.path.join(p, CATALOG_NAME)


@dataclass(frozen=True)
class PreviousResult:
    """A ``results`` row."""

    input: str
    loop: str
    sha256: str | None
    config_hash: str
    status: str
    error: str | None
    report: str | None
    tool_version: str
    first_seen_at: str
    summary: Mapping[str, Any]
    size: int | None = None
    mtime_ns: int | None = None


def _read_only(path: str) -> sqlite3.Connection:
    """The catalog opened read-only (``relayid history``); in a folder relayid cannot write in
    (a catalog copied off a read-only share: WAL mode needs its ``-shm`` file written), opened
    immutable ("unable to open database file" or "attempt to write a readonly database"
    before)."""
    from urllib.parse import quote

    uri = f"file:{quote(os.path.abspath(path))}"
    db = sqlite3.connect(f"{uri}?mode=ro", uri=True, timeout=30.0, isolation_level=None)
    try:
        db.execute("SELECT count(*) FROM sqlite_master").fetchone()
        return db
    except sqlite3.OperationalError:  # (WAL mode, and no -shm relayid may write or read)
        db.close()
    return sqlite3.connect(f"{uri}?immutable=1", uri=True, isolation_level=None)


class Catalog:
    """The catalog of one output folder; a context manager."""

    def __init__(self, path: str | os.PathLike[str], *, create: bool = True) -> None:
        self.path = os.fspath(path)
        if not create and not os.path.isfile(self.path):
            raise CatalogError(
                f"{self.path}: no catalog here (run `relayid batch --out DIR` first)"
            )
        try:
            self.db = (
                sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
                if create
                else _read_only(self.path)
            )
            self.db.row_factory = sqlite3.Row
            if create:
                self.db.execute("PRAGMA journal_mode=WAL")
                self.db.execute("PRAGMA synchronous=NORMAL")
            version = self.db.execute("PRAGMA user_version").fetchone()[0]
            tables = {
                r[0] for r in self.db.execute("SELECT name FROM sqlite_master WHERE type='table'")
            }
            if version == 0 and not tables and create:
                self.db.executescript(_DDL)
                self.db.execute(f"PRAGMA user_version={_SCHEMA_VERSION}")
            elif version == 1 and "history" in tables and create:
                # schema 1 had one history row per recording: the column of the test is added
                self.db.execute("ALTER TABLE history ADD COLUMN test INTEGER")
                self.db.execute(f"PRAGMA user_version={_SCHEMA_VERSION}")
            elif version not in (1, _SCHEMA_VERSION) or "results" not in tables:
                raise CatalogError(
                    f"{self.path}: not a relayid catalog (schema {version}, tables "
                    f"{', '.join(sorted(tables)) or 'none'})"
                )
        except sqlite3.DatabaseError as err:
            raise CatalogError(f"{self.path}: cannot open the catalog: {err}") from err

    def close(self) -> None:
        self.db.close()

    def __enter__(self) -> Catalog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ----------------------------------------------------------------- runs

    def start_run(self, **fields: Any) -> int:
        fields = {"started_at": now(), **fields}
        cols = ", ".join(fields)
        qs = ", ".join("?" for _ in fields)
        with self._tx():
            cur = self.db.execute(f"INSERT INTO runs ({cols}) VALUES ({qs})", list(fields.values()))
        return int(cur.lastrowid or 0)

    def finish_run(self, run_id: int, **counts: Any) -> None:
        sets = ", ".join(f"{k} = ?" for k in ("finished_at", *counts))
        with self._tx():
            self.db.execute(
                f"UPDATE runs SET {sets} WHERE run_id = ?", [now(), *counts.values(), run_id]
            )

    # ----------------------------------------------------------------- results

    def previous(self) -> dict[tuple[str, str], PreviousResult]:
        """Every ``results`` row, by (input, loop)."""
        out = {}
        for r in self.db.execute("SELECT * FROM results"):
            out[(r["input"], r["loop"])] = PreviousResult(
                r["input"],
                r["loop"],
                r["sha256"],
                r["config_hash"],
                r["status"],
                r["error"],
                r["report"],
                r["tool_version"],
                r["first_seen_at"],
                json.loads(r["summary"]) if r["summary"] else {},
                r["size"],
                r["mtime_ns"],
            )
        return out

    def record(
        self,
        *,
        input: str,
        loop: str,
        display: str,
        size: int | None,
        mtime_ns: int | None,
        sha256: str | None,
        config_hash: str,
        status: str,
        error: str | None,
        report: str | None,
        tool_version: str,
        run_id: int,
        duration_s: float | None,
        summary: Mapping[str, Any],
        recorded_at: str | None,
    ) -> None:
        """Commit one result (upsert into ``results``, append to ``history``), in one
        transaction.  Call it only once the report file is in place."""
        t = now()
        blob = json.dumps(dict(summary), allow_nan=False, default=str)
        with self._tx():
            self.db.execute(
                _UPSERT_RESULT,
                (
                    input,
                    loop,
                    display,
                    size,
                    mtime_ns,
                    sha256,
                    summary.get("format"),
                    config_hash,
                    status,
                    error,
                    report,
                    tool_version,
                    t,
                    t,
                    run_id,
                    duration_s,
                    blob,
                ),
            )
            # one history row per relay test of the recording (one for a failure)
            for one in summary.get("per_test") or [dict(summary)]:
                self.db.execute(
                    _INSERT_HISTORY,
                    (run_id, input, loop, display, sha256, config_hash, status, error)
                    + _history_values(one, recorded_at, t, report),
                )

    def forget(self, input: str, loop: str) -> None:
        """Drop the ``results`` row of ``(input, loop)`` (its ``history`` rows stay)."""
        with self._tx():
            self.db.execute("DELETE FROM results WHERE input = ? AND loop = ?", (input, loop))

    def history(self, loop: str) -> list[dict[str, Any]]:
        """Every processing of ``loop``, oldest recording first (then oldest processing)."""
        rows = self.db.execute(
            """SELECT h.*, r.run_id AS run FROM history h LEFT JOIN runs r USING (run_id)
               WHERE h.loop = ?
               ORDER BY COALESCE(h.recorded_at, h.processed_at), h.processed_at, h.id""",
            (loop,),
        )
        return [dict(r) for r in rows]

    def loops(self) -> list[str]:
        return [r[0] for r in self.db.execute("SELECT DISTINCT loop FROM history ORDER BY loop")]

    def results(self) -> list[dict[str, Any]]:
        return [dict(r) for r in self.db.execute("SELECT * FROM results ORDER BY input, loop")]

    class _Tx:
        def __init__(self, db: sqlite3.Connection) -> None:
            self.db = db

        def __enter__(self) -> None:
            self.db.execute("BEGIN IMMEDIATE")

        def __exit__(self, exc_type: object, *_: object) -> None:
            self.db.execute("ROLLBACK" if exc_type else "COMMIT")

    def _tx(self) -> Catalog._Tx:
        return Catalog._Tx(self.db)

    def __iter__(self) -> Iterator[dict[str, Any]]:
        return iter(self.results())
