"""SQLite persistence of plans and upload results, so both survive a restart of the service.

Records are stored as JSON documents (the public pydantic models dumped), keyed by plan id. stdlib
sqlite3 is synchronous: the routes call these methods through a worker thread (anyio.to_thread), and
one lock serialises access to the single connection.
"""

from __future__ import annotations

import json
import sqlite3
import threading
from pathlib import Path as FilePath

_SCHEMA = """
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
"""


class StoreError(RuntimeError):
    """The database file cannot be opened or written."""


class Store:
    def __init__(self, path: str | FilePath):
        self.path = str(path)
        try:
            if self.path != ":memory:":
                FilePath(self.path).parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(self.path, check_same_thread=False)
            self._db.executescript(_SCHEMA)
            self._db.commit()
        except (sqlite3.Error, OSError) as error:
            raise StoreError(f"cannot open the database {self.path!r}: {error}") from error
        self._lock = threading.Lock()

    def close(self) -> None:
        with self._lock:
            self._db.close()

    # -- plans ---------------------------------------------------------------------------------------------

    def save_plan(self, plan_id: str, created_utc_s: float, document: dict) -> None:
        with self._lock, self._db:
            self._db.execute("INSERT INTO plans (id, created_utc_s, document) VALUES (?, ?, ?)",
                             (plan_id, created_utc_s, json.dumps(document)))

    def plan(self, plan_id: str) -> dict | None:
        with self._lock:
            row = self._db.execute("SELECT document FROM plans WHERE id = ?", (plan_id,)).fetchone()
        return None if row is None else json.loads(row[0])

    def plans(self) -> list[dict]:
        """Every plan, oldest first."""
        with self._lock:
            rows = self._db.execute("SELECT document FROM plans ORDER BY created_utc_s, id").fetchall()
        return [json.loads(row[0]) for row in rows]

    # -- uploads -------------------------------------------------------------------------------------------

    def save_upload(self, plan_id: str, updated_utc_s: float, document: dict) -> None:
        with self._lock, self._db:
            self._db.execute("INSERT OR REPLACE INTO uploads (plan_id, updated_utc_s, document) VALUES (?, ?, ?)",
                             (plan_id, updated_utc_s, json.dumps(document)))

    def upload(self, plan_id: str) -> dict | None:
        with self._lock:
            row = self._db.execute("SELECT document FROM uploads WHERE plan_id = ?", (plan_id,)).fetchone()
        return None if row is None else json.loads(row[0])
