"""Issue 9, items 4 and 6 (store side): a database of the first release (documents only) is migrated in place
and keeps working, a newer one is refused by name, an upload cut short by a crash is marked `interrupted`,
and telemetry tracks come back from the store after a restart."""

from __future__ import annotations

import json
import sqlite3

import pytest

from gcs.services.fleet_link import CaptureReport, TrackSample
from gcs.services.track_archive import TrackArchive
from gcs.store import SCHEMA_VERSION, Store, StoreError
from tests.gcs.conftest import hand_made_scenario_data
from tests.gcs.service_helpers import client_for, settings_for

pytestmark = pytest.mark.timeout(60)

# The first release's schema, verbatim.
FIRST_RELEASE_SCHEMA = """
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


def _plan_documents(tmp_path, count: int) -> list[dict]:
    with client_for(settings_for(tmp_path / "source")) as client:
        return [
            client.post("/plans", json=dict(hand_made_scenario_data(), name=f"plan {i}")).json() for i in range(count)
        ]


def _running_upload(plan_id: str) -> dict:
    return {
        "plan_id": plan_id,
        "state": "running",
        "profile": "arc",
        "start": True,
        "started_utc_s": 1000.0,
        "finished_utc_s": None,
        "vehicles": [
            {
                "uav_id": 1,
                "system_id": 11,
                "step": "upload",
                "ok": None,
                "items_done": 3,
                "items_total": 9,
                "attempts": 1,
            },
            {
                "uav_id": 2,
                "system_id": 12,
                "step": "done",
                "ok": True,
                "items_done": 9,
                "items_total": 9,
                "attempts": 1,
                "verified": True,
            },
        ],
    }


def test_a_first_release_database_is_migrated_and_keeps_working(tmp_path):
    documents = _plan_documents(tmp_path, 3)
    path = tmp_path / "old.sqlite3"
    old = sqlite3.connect(path)
    old.executescript(FIRST_RELEASE_SCHEMA)
    for document in documents:
        old.execute(
            "INSERT INTO plans VALUES (?, ?, ?)", (document["id"], document["created_utc_s"], json.dumps(document))
        )
    old.execute(
        "INSERT INTO uploads VALUES (?, ?, ?)",
        (documents[0]["id"], 1000.0, json.dumps(_running_upload(documents[0]["id"]))),
    )
    old.commit()
    old.close()

    with client_for(settings_for(tmp_path, database_path=str(path))) as client:
        listing = client.get("/plans").json()
        assert [summary["id"] for summary in listing] == [d["id"] for d in documents]
        assert [summary["name"] for summary in listing] == ["plan 0", "plan 1", "plan 2"]
        assert all(s["recovered"] == 2 and s["uav_count"] == 3 and s["solver_status"] for s in listing)
        assert client.get(f"/plans/{documents[1]['id']}").json() == documents[1]
        # The crash that left the upload running is recorded as such, vehicle by vehicle.
        upload = client.get(f"/plans/{documents[0]['id']}/upload").json()
        assert upload["state"] == "interrupted"
        by_system = {v["system_id"]: v for v in upload["vehicles"]}
        assert by_system[11]["ok"] is False and "crash or a kill" in by_system[11]["reason"]
        assert by_system[11]["step"] == "upload" and by_system[11]["items_done"] == 3
        assert by_system[12]["ok"] is True  # finished before the crash: kept as it was
        assert client.post("/plans", json=hand_made_scenario_data()).status_code == 201

    check = sqlite3.connect(path)
    try:
        assert check.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
        assert check.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        assert check.execute("SELECT COUNT(*) FROM plans WHERE solver_status IS NULL").fetchone()[0] == 0
    finally:
        check.close()


def test_a_database_from_a_newer_version_is_refused_by_name(tmp_path):
    path = tmp_path / "newer.sqlite3"
    newer = sqlite3.connect(path)
    newer.execute("PRAGMA user_version = 99")
    newer.close()
    with pytest.raises(StoreError, match="schema version 99, newer than"):
        Store(path)


def test_a_damaged_file_is_a_store_error_not_a_traceback(tmp_path):
    path = tmp_path / "garbage.sqlite3"
    path.write_bytes(b"this is not a database" * 100)
    with pytest.raises(StoreError, match="cannot"):
        Store(path)


class FakeRecorder:
    """The link's TrackRecorder interface, fed by the test."""

    def __init__(self):
        self.samples: dict[int, list[TrackSample]] = {}
        self.reports: list[CaptureReport] = []

    def track(self, system_id, since_utc_s=float("-inf")):
        return [s for s in self.samples.get(system_id, []) if s.utc_s >= since_utc_s]

    def track_after(self, system_id, after_utc_s):
        return [s for s in self.samples.get(system_id, []) if s.utc_s > after_utc_s]

    def captures(self):
        return list(self.reports)

    def vehicle_now_utc_s(self, system_id):
        samples = self.samples.get(system_id)
        return samples[-1].utc_s if samples else None


def test_tracks_and_captures_come_back_from_the_store_after_a_restart(tmp_path):
    path = tmp_path / "tracks.sqlite3"
    before = FakeRecorder()
    before.samples[3] = [TrackSample(1000.0 + i, 45.0, 7.0 + i * 1e-4, 90.0, 100.0) for i in range(50)]
    before.samples[250] = [TrackSample(1000.0 + i, 45.0, 7.0 + i * 1e-4, 90.0, 150.0) for i in range(50)]
    before.reports = [CaptureReport(3, 1040.5, "UAV 3 captured")]
    store = Store(path)
    archive = TrackArchive(before, store, lambda: [3, 250], retention_s=3600.0)
    archive.copy_new()
    before.samples[3].append(TrackSample(1050.0, 45.0, 7.005, 90.0, 100.0))
    archive.copy_new()  # only the new sample is written
    store.close()

    # A new process: the recorder starts empty and hears UAV 3 again from 2000 s on.
    after = FakeRecorder()
    after.samples[3] = [TrackSample(2000.0, 45.0, 7.1, 90.0, 100.0)]
    restarted = TrackArchive(after, Store(path), lambda: [3, 250], retention_s=3600.0)
    track = restarted.track(3, 1000.0)
    assert [s.utc_s for s in track] == [1000.0 + i for i in range(50)] + [1050.0, 2000.0]
    assert len(restarted.track(250, 1010.0)) == 40
    assert restarted.captures() == [CaptureReport(3, 1040.5, "UAV 3 captured")]
