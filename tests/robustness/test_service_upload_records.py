"""Issue 9, item 6 (upload records) and item 10 (/health): an upload is in the store before its first MAVLink
byte, a store that refuses the record stops the upload before anything is sent (503), progress reaches the
store while the upload runs; /health says `degraded`, with the reason, when every vehicle is stale."""

from __future__ import annotations

import threading

import pytest

import gcs.services.fleet_link as fleet_link
import gcs.services.uploads as uploads_service
from links.mission_upload import UploadStep
from tests.gcs.conftest import hand_made_scenario_data
from tests.gcs.service_helpers import ROLE_MOTHER, client_for, settings_for, verified_upload, view
from tests.robustness.service_helpers import wait_until

pytestmark = pytest.mark.timeout(60)


def test_the_upload_is_recorded_before_its_first_byte(tmp_path, monkeypatch):
    seen_in_store = []
    with client_for(settings_for(tmp_path)) as client:
        store = client.app.state.services.store

        def transfer(connection, missions, options, monitor=None):
            # The first thing a transfer does is send MISSION_COUNT: the record must already be there.
            seen_in_store.append((sorted(missions), store.upload(plan_id)))
            return {sid: verified_upload(sid, len(items)) for sid, items in missions.items()}

        monkeypatch.setattr(fleet_link, "upload_missions", transfer)
        monkeypatch.setattr(client.app.state.services.link, "require_connection", lambda: object())
        plan_id = client.post("/plans", json=hand_made_scenario_data()).json()["id"]
        response = client.post(f"/plans/{plan_id}/upload", json={})
        assert response.status_code == 200 and response.json()["state"] == "done"
        assert store.upload(plan_id)["state"] == "done"
    ((system_ids, record),) = seen_in_store  # one transfer, links running UAVs 1 and 2 (system ids 11, 12) side by side
    assert system_ids == [11, 12]
    assert record is not None and record["state"] == "running"


def test_a_store_that_refuses_the_record_stops_the_upload_before_anything_is_sent(tmp_path, monkeypatch):
    sent = []
    monkeypatch.setattr(fleet_link, "upload_missions", lambda *args, **kwargs: sent.append(args))
    with client_for(settings_for(tmp_path)) as client:
        monkeypatch.setattr(client.app.state.services.link, "require_connection", lambda: object())
        plan_id = client.post("/plans", json=hand_made_scenario_data()).json()["id"]
        db = client.app.state.services.store._db
        db.execute("PRAGMA query_only = ON")
        try:
            refused = client.post(f"/plans/{plan_id}/upload", json={})
        finally:
            db.execute("PRAGMA query_only = OFF")
        assert refused.status_code == 503, refused.text
        assert "was not started" in refused.json()["error"]
        assert sent == []
        # Nothing is left claimed: the same upload goes once the store takes records again.
        monkeypatch.setattr(
            fleet_link,
            "upload_missions",
            lambda connection, missions, options, monitor=None: {
                sid: verified_upload(sid, len(items)) for sid, items in missions.items()
            },
        )
        assert client.post(f"/plans/{plan_id}/upload", json={}).json()["state"] == "done"


def test_progress_reaches_the_store_while_the_upload_runs(tmp_path, monkeypatch):
    monkeypatch.setattr(uploads_service, "PROGRESS_SAVE_PERIOD_S", 0.0)
    release = threading.Event()

    def slow_transfer(connection, missions, options, monitor=None):
        for sid in missions:
            monitor.update(sid, step=UploadStep.UPLOAD, items_done=2, attempt=1)
        assert release.wait(10), "the test never released the transfer"
        return {sid: verified_upload(sid, len(items)) for sid, items in missions.items()}

    monkeypatch.setattr(fleet_link, "upload_missions", slow_transfer)
    with client_for(settings_for(tmp_path)) as client:
        store = client.app.state.services.store
        monkeypatch.setattr(client.app.state.services.link, "require_connection", lambda: object())
        plan_id = client.post("/plans", json=hand_made_scenario_data()).json()["id"]
        try:
            assert client.post(f"/plans/{plan_id}/upload", json={"wait": False}).status_code == 202
            stored = wait_until(
                "progress in the store",
                10,
                lambda: (
                    (record := store.upload(plan_id))
                    and all(v["items_done"] == 2 for v in record["vehicles"])
                    and record
                ),
            )
            assert stored["state"] == "running"
        finally:
            release.set()
        wait_until("the final record", 10, lambda: store.upload(plan_id)["state"] == "done")


def test_health_is_degraded_with_the_reason_when_every_vehicle_is_stale(tmp_path, monkeypatch):
    with client_for(settings_for(tmp_path, stale_after_s=3.0)) as client:
        link = client.app.state.services.link
        assert client.get("/health").json() == {
            "status": "ok",
            "mavlink": False,
            "vehicles": 0,
            "stale_vehicles": 0,
            "reason": None,
            "fresh_vehicles": 0,
            "stale_system_ids": [],
            "links": [],
            "tlog_error": None,
            "mothers": [{"system_id": 250, "heard": False, "stale": True}],
        }
        views = {1: view(1, age_s=12.0), 2: view(2, age_s=40.0), 250: view(250, role=ROLE_MOTHER, age_s=9.0)}
        monkeypatch.setattr(link, "vehicles", lambda: views)
        degraded = client.get("/health").json()
        assert degraded["status"] == "degraded" and degraded["stale_vehicles"] == 3
        assert "every vehicle heard (3) is stale" in degraded["reason"]
        assert "RECOVERY_STALE_AFTER_S" in degraded["reason"]
        views[2] = view(2, age_s=0.5)
        mother_stale = client.get("/health").json()  # no live plan can be made without her
        assert mother_stale["status"] == "degraded" and "the mother (system 250) is stale" in mother_stale["reason"]
        views[250] = view(250, role=ROLE_MOTHER, age_s=0.5)
        fresh_one = client.get("/health").json()
        assert fresh_one["status"] == "ok" and fresh_one["stale_vehicles"] == 1 and fresh_one["reason"] is None
        assert fresh_one["stale_system_ids"] == [1] and fresh_one["fresh_vehicles"] == 2


def test_a_uav_whose_id_is_no_system_id_is_refused_before_anything_is_sent(tmp_path, monkeypatch):
    sent = []
    monkeypatch.setattr(fleet_link, "upload_missions", lambda *args, **kwargs: sent.append(args))
    data = hand_made_scenario_data()
    data["uavs"][0].update(id=1000)
    del data["uavs"][0]["system_id"]
    with client_for(settings_for(tmp_path)) as client:
        monkeypatch.setattr(client.app.state.services.link, "require_connection", lambda: object())
        plan = client.post("/plans", json=data)
        assert plan.status_code == 201, plan.text  # planning needs no system id
        refused = client.post(f"/plans/{plan.json()['id']}/upload", json={})
        assert refused.status_code == 422 and "system id (1 to 255) for UAV ids 1000" in refused.json()["error"]
    assert sent == []
