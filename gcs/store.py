"""SQLite persistence of plans, upload records and telemetry tracks, so all three survive a restart.

Plans and uploads are stored as JSON documents (the public pydantic models dumped), keyed by plan id, with
the fields a listing needs copied into columns: `GET /plans` reads those columns and never a document.
Telemetry tracks (position samples and capture reports) are rows, so execution reports still have them
after a restart.

stdlib sqlite3 is synchronous: the services call these methods from worker threads (anyio.to_thread), and
one lock serialises access to the single connection. A busy or read-only database, a full disk or any other
sqlite3 failure raises StoreError naming what was being done, which the API answers with a 503.

Schema versions (PRAGMA user_version): 0 is the first release's (documents only); 2 adds the summary
columns, the upload state column and the track tables. Opening a version-0 file migrates it in one
transaction, filling the new columns from the stored documents.
"""

from __future__ import annotations

import json
import sqlite3
import threading
from collections.abc import Callable, Iterable
from pathlib import Path as FilePath
from typing import TypeVar

from gcs.errors import ServiceError
from gcs.schemas import JsonObject

SCHEMA_VERSION = 3

_TABLES = """
CREATE TABLE IF NOT EXISTS plans (
    id TEXT PRIMARY KEY,
    created_utc_s REAL NOT NULL,
    document TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS uploads (
    plan_id TEXT PRIMARY KEY REFERENCES plans(id),
    updated_utc_s REAL NOT NULL,
    document TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS track_samples (
    system_id INTEGER NOT NULL,
    utc_s REAL NOT NULL,
    lat_deg REAL NOT NULL,
    lon_deg REAL NOT NULL,
    heading_deg REAL NOT NULL,
    ground_speed_m_s REAL NOT NULL,
    PRIMARY KEY (system_id, utc_s)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS captures (
    system_id INTEGER NOT NULL,
    utc_s REAL NOT NULL,
    text TEXT NOT NULL,
    PRIMARY KEY (system_id, utc_s, text)
);
CREATE TABLE IF NOT EXISTS events (
    id INTEGER PRIMARY KEY,
    utc_s REAL NOT NULL,
    kind TEXT NOT NULL,
    document TEXT NOT NULL
);
"""

# Columns added in version 2, with the document field each is filled from.
_PLAN_SUMMARY_COLUMNS = {
    "source": "TEXT",
    "epoch_utc_s": "REAL",
    "name": "TEXT",
    "recovered": "INTEGER",
    "uav_count": "INTEGER",
    "objective": "REAL",
    "solver_status": "TEXT",
}
_UPLOAD_COLUMNS = {"state": "TEXT"}
SUMMARY_FIELDS = ("id", "source", "created_utc_s", *[name for name in _PLAN_SUMMARY_COLUMNS if name != "source"])
_MIGRATION_BATCH = 200

# (system_id, utc_s, lat_deg, lon_deg, heading_deg, ground_speed_m_s), as save_track_samples takes them.
TrackSampleRow = tuple[int, float, float, float, float, float]
# (utc_s, lat_deg, lon_deg, heading_deg, ground_speed_m_s), as track_samples returns them.
StoredTrackSample = tuple[float, float, float, float, float]
# (system_id, utc_s, text) of a capture report.
CaptureRow = tuple[int, float, str]

_Result = TypeVar("_Result")


class StoreError(ServiceError, RuntimeError):
    """The database cannot be opened, read or written (locked, read-only, full, corrupt): 503."""

    http_status = 503

    def message(self) -> str:
        return f"{self}; retry once the database is writable (RECOVERY_DATABASE_PATH)"

    def detail(self) -> object:
        return {"kind": "store_unavailable"}


def plan_summary_values(document: JsonObject) -> dict[str, object]:
    """The summary columns of a stored plan record."""
    plan = document["plan"]
    return {
        "source": document["source"],
        "epoch_utc_s": document.get("epoch_utc_s"),
        "name": plan["name"],
        "recovered": plan["recovered"],
        "uav_count": plan["uav_count"],
        "objective": plan["objective"],
        "solver_status": plan["solver"]["status"],
    }


def _document(text: str) -> JsonObject:
    """A stored document back as JSON data (only this module writes them: always an object)."""
    document: JsonObject = json.loads(text)
    return document


class Store:
    def __init__(self, path: str | FilePath, timeout_s: float = 5.0):
        """Open (creating or migrating) the database. timeout_s is how long a write waits for another
        connection's lock before the operation fails with StoreError."""
        self.path = str(path)
        self._lock = threading.Lock()
        try:
            if self.path != ":memory:":
                FilePath(self.path).parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(self.path, timeout=timeout_s, check_same_thread=False)
        except (sqlite3.Error, OSError) as error:
            raise StoreError(f"cannot open the database {self.path!r}: {error}") from error
        try:
            self._migrate()
        except (sqlite3.Error, OSError, ValueError, KeyError) as error:
            self._db.close()
            raise StoreError(f"cannot prepare the database {self.path!r}: {error}") from error

    def close(self) -> None:
        with self._lock:
            self._db.close()

    # -- schema --------------------------------------------------------------------------------------------

    def _columns(self, table: str) -> set[str]:
        return {row[1] for row in self._db.execute(f"PRAGMA table_info({table})")}

    def _migrate(self) -> None:
        version = self._db.execute("PRAGMA user_version").fetchone()[0]
        if version > SCHEMA_VERSION:
            raise ValueError(
                f"it has schema version {version}, newer than this service's {SCHEMA_VERSION}: "
                "use the newer service, or another RECOVERY_DATABASE_PATH"
            )
        if version == SCHEMA_VERSION:
            return
        # One transaction: a migration interrupted half-way leaves the old schema, never a mix.
        with self._db:
            self._db.execute("BEGIN IMMEDIATE")
            for statement in _TABLES.split(";"):
                if statement.strip():
                    self._db.execute(statement)
            for table, columns in (("plans", _PLAN_SUMMARY_COLUMNS), ("uploads", _UPLOAD_COLUMNS)):
                present = self._columns(table)
                for name, kind in columns.items():
                    if name not in present:
                        self._db.execute(f"ALTER TABLE {table} ADD COLUMN {name} {kind}")
            self._fill_plan_summaries()
            self._fill_upload_states()
            self._db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    def _fill_plan_summaries(self) -> None:
        """Copy each older plan's summary out of its document, a batch of documents at a time."""
        while True:
            rows = self._db.execute(
                "SELECT id, document FROM plans WHERE solver_status IS NULL LIMIT ?", (_MIGRATION_BATCH,)
            ).fetchall()
            if not rows:
                return
            for plan_id, document in rows:
                values = plan_summary_values(json.loads(document))
                assignments = ", ".join(f"{name} = ?" for name in values)
                self._db.execute(f"UPDATE plans SET {assignments} WHERE id = ?", (*values.values(), plan_id))

    def _fill_upload_states(self) -> None:
        rows = self._db.execute("SELECT plan_id, document FROM uploads WHERE state IS NULL").fetchall()
        for plan_id, document in rows:
            self._db.execute("UPDATE uploads SET state = ? WHERE plan_id = ?", (json.loads(document)["state"], plan_id))

    def _run(self, what: str, operation: Callable[[sqlite3.Connection], _Result]) -> _Result:
        """operation(db) under the lock, in a transaction; sqlite3 failures become StoreError naming `what`."""
        try:
            with self._lock, self._db:
                return operation(self._db)
        except sqlite3.Error as error:
            raise StoreError(f"the database {self.path!r} could not {what}: {error}") from error

    # -- plans ---------------------------------------------------------------------------------------------

    def save_plan(self, plan_id: str, created_utc_s: float, document: JsonObject) -> None:
        values = plan_summary_values(document)
        names = ", ".join(values)
        marks = ", ".join("?" for _ in values)
        text = json.dumps(document)
        self._run(
            "store the plan",
            lambda db: db.execute(
                f"INSERT INTO plans (id, created_utc_s, document, {names}) VALUES (?, ?, ?, {marks})",
                (plan_id, created_utc_s, text, *values.values()),
            ),
        )

    def plan(self, plan_id: str) -> JsonObject | None:
        row = self._run(
            "read the plan", lambda db: db.execute("SELECT document FROM plans WHERE id = ?", (plan_id,)).fetchone()
        )
        return None if row is None else _document(row[0])

    def plan_summaries(self) -> list[dict[str, object]]:
        """Every plan's summary (SUMMARY_FIELDS), oldest first, from the columns alone."""
        rows = self._run(
            "list the plans",
            lambda db: db.execute(
                f"SELECT {', '.join(SUMMARY_FIELDS)} FROM plans ORDER BY created_utc_s, id"
            ).fetchall(),
        )
        return [dict(zip(SUMMARY_FIELDS, row, strict=True)) for row in rows]

    # -- uploads -------------------------------------------------------------------------------------------

    def save_upload(self, plan_id: str, updated_utc_s: float, document: JsonObject) -> None:
        text = json.dumps(document)
        self._run(
            "store the upload record",
            lambda db: db.execute(
                "INSERT OR REPLACE INTO uploads (plan_id, updated_utc_s, document, state) VALUES (?, ?, ?, ?)",
                (plan_id, updated_utc_s, text, document["state"]),
            ),
        )

    def upload(self, plan_id: str) -> JsonObject | None:
        row = self._run(
            "read the upload record",
            lambda db: db.execute("SELECT document FROM uploads WHERE plan_id = ?", (plan_id,)).fetchone(),
        )
        return None if row is None else _document(row[0])

    def uploads_in_state(self, state: str) -> list[JsonObject]:
        rows = self._run(
            "read the upload records",
            lambda db: db.execute("SELECT document FROM uploads WHERE state = ? ORDER BY plan_id", (state,)).fetchall(),
        )
        return [_document(row[0]) for row in rows]

    # -- telemetry tracks ----------------------------------------------------------------------------------

    def save_track_samples(self, samples: Iterable[TrackSampleRow]) -> None:
        """(system_id, utc_s, lat_deg, lon_deg, heading_deg, ground_speed_m_s) rows; repeats are ignored."""
        rows = list(samples)
        if rows:
            self._run(
                "store telemetry",
                lambda db: db.executemany("INSERT OR IGNORE INTO track_samples VALUES (?, ?, ?, ?, ?, ?)", rows),
            )

    def track_samples(self, system_id: int, since_utc_s: float, before_utc_s: float) -> list[StoredTrackSample]:
        """(utc_s, lat_deg, lon_deg, heading_deg, ground_speed_m_s) in [since, before), oldest first."""
        return self._run(
            "read telemetry",
            lambda db: db.execute(
                "SELECT utc_s, lat_deg, lon_deg, heading_deg, ground_speed_m_s FROM track_samples "
                "WHERE system_id = ? AND utc_s >= ? AND utc_s < ? ORDER BY utc_s",
                (system_id, since_utc_s, before_utc_s),
            ).fetchall(),
        )

    def save_captures(self, captures: Iterable[CaptureRow]) -> None:
        rows = list(captures)
        if rows:
            self._run(
                "store capture reports",
                lambda db: db.executemany("INSERT OR IGNORE INTO captures VALUES (?, ?, ?)", rows),
            )

    def captures(self) -> list[CaptureRow]:
        return self._run(
            "read capture reports",
            lambda db: db.execute("SELECT system_id, utc_s, text FROM captures ORDER BY utc_s").fetchall(),
        )

    def save_event(self, utc_s: float, kind: str, document: JsonObject, min_id: int = 1) -> int:
        """Store an event; its id (the SSE stream's event id): at least min_id and above every stored one. Given
        explicitly, since SQLite would reuse the ids of forgotten (deleted) events, and a client's Last-Event-ID
        must never name two events."""

        def insert(db: sqlite3.Connection) -> int:
            cursor = db.execute(
                "INSERT INTO events (id, utc_s, kind, document) "
                "VALUES (MAX(?, (SELECT IFNULL(MAX(id), 0) + 1 FROM events)), ?, ?, ?)",
                (min_id, utc_s, kind, json.dumps(document)),
            )
            return int(cursor.lastrowid or 0)

        return self._run("store an event", insert)

    def newest_event_id(self) -> int:
        row = self._run("read events", lambda db: db.execute("SELECT MAX(id) FROM events").fetchone())
        return int(row[0] or 0)

    def events_after(self, after_id: int, limit: int) -> list[tuple[int, JsonObject]]:
        """Up to `limit` stored events with an id above after_id, oldest first."""
        rows = self._run(
            "read events",
            lambda db: db.execute(
                "SELECT id, document FROM events WHERE id > ? ORDER BY id LIMIT ?", (after_id, limit)
            ).fetchall(),
        )
        return [(int(event_id), _document(document)) for event_id, document in rows]

    def forget_events_before(self, utc_s: float) -> int:
        """Delete the events published before utc_s (ground time); how many went."""

        def forget(db: sqlite3.Connection) -> int:
            return int(db.execute("DELETE FROM events WHERE utc_s < ?", (utc_s,)).rowcount)

        return self._run("forget old events", forget)

    def forget_telemetry_before(self, utc_s: float) -> None:
        def forget(db: sqlite3.Connection) -> None:
            db.execute("DELETE FROM track_samples WHERE utc_s < ?", (utc_s,))
            db.execute("DELETE FROM captures WHERE utc_s < ?", (utc_s,))

        self._run("forget old telemetry", forget)
