"""The event log and its SSE stream: plans and replans, uploads and the watcher's vehicle, route and execution
events, each stored with an increasing id and replayed to a client that reconnects after an id."""

from __future__ import annotations

import json
import time
from dataclasses import replace

from gcs.api.models import UavExecution
from gcs.services.events import EventLog
from gcs.services.monitor import MonitorThresholds
from gcs.services.watcher import ExecutionWatcher
from gcs.store import Store
from tests.gcs.conftest import hand_made_scenario_data
from tests.gcs.service_helpers import ROLE_MOTHER, client_for, settings_for, view


def _sse_events(text: str) -> list[dict]:
    """The data objects of an SSE body, checking each frame's id and event lines against them."""
    events = []
    for frame in text.strip().split("\n\n"):
        lines = dict(line.split(": ", 1) for line in frame.splitlines() if not line.startswith(":"))
        data = json.loads(lines["data"])
        assert (int(lines["id"]), lines["event"]) == (data["id"], data["kind"])
        events.append(data)
    return events


def test_a_plan_is_an_event_on_the_stream_and_a_reconnect_gets_only_what_it_missed(tmp_path):
    with client_for(settings_for(tmp_path)) as client:
        first = client.post("/plans", json=hand_made_scenario_data()).json()
        second = client.post("/plans", json=hand_made_scenario_data()).json()
        answer = client.get("/events", params={"follow": "false"})
        assert answer.status_code == 200 and answer.headers["content-type"].startswith("text/event-stream")
        events = _sse_events(answer.text)
        assert [(e["kind"], e["data"]["plan_id"]) for e in events] == [("plan", first["id"]), ("plan", second["id"])]
        assert events[0]["id"] < events[1]["id"]
        again = client.get("/events", params={"follow": "false"}, headers={"Last-Event-ID": str(events[0]["id"])})
        assert [e["data"]["plan_id"] for e in _sse_events(again.text)] == [second["id"]]


def test_events_survive_a_restart_and_ids_keep_increasing(tmp_path):
    store = Store(tmp_path / "events.sqlite3")
    log = EventLog(store)
    first = log.publish("vehicle_seen", {"system_id": 1})
    store.close()
    store = Store(tmp_path / "events.sqlite3")
    log = EventLog(store)
    second = log.publish("vehicle_lost", {"system_id": 1})
    assert second.id > first.id
    assert [(e.kind, e.data) for e in log.after(0)] == [
        ("vehicle_seen", {"system_id": 1}),
        ("vehicle_lost", {"system_id": 1}),
    ]
    store.close()


class _Tracks:
    def track(self, system_id, since_utc_s=0.0):
        return []

    def captures(self):
        return []

    def vehicle_now_utc_s(self, system_id):
        return None


def test_the_watcher_reports_vehicles_seen_and_lost_and_the_mothers_mission_changing():
    log = EventLog(None)
    vehicles = {1: view(1), 250: replace(view(250, role=ROLE_MOTHER), mission_total_items=6)}
    watcher = ExecutionWatcher(log, lambda: vehicles, _Tracks(), list, 250, MonitorThresholds())
    watcher.check()
    assert sorted(e.data["system_id"] for e in log.after(0) if e.kind == "vehicle_seen") == [1, 250]
    seen = log.last_id
    watcher.check()
    assert log.after(seen) == []  # nothing changed, nothing said
    vehicles[1] = replace(view(1, age_s=9.0), stale=True)
    vehicles[250] = replace(vehicles[250], mission_total_items=8)  # a new leg on her route
    watcher.check()
    assert [(e.kind, e.data["system_id"]) for e in log.after(seen)] == [
        ("vehicle_lost", 1),
        ("mother_route_change", 250),
    ]
    assert log.after(seen)[1].data["items_before"] == 6 and log.after(seen)[1].data["items_now"] == 8
    del vehicles[1]  # expired after being lost: no second word
    mark = log.last_id
    watcher.check()
    assert log.after(mark) == []


def test_the_watcher_reports_each_mothers_mission_changing_on_its_own():
    log = EventLog(None)
    vehicles = {
        mother_id: replace(view(mother_id, role=ROLE_MOTHER), mission_total_items=items)
        for mother_id, items in ((250, 6), (251, 9))
    }
    watcher = ExecutionWatcher(log, lambda: vehicles, _Tracks(), list, 250, MonitorThresholds())
    watcher.check()
    mark = log.last_id
    vehicles[251] = replace(vehicles[251], mission_total_items=4)  # the second mother's route cut short
    watcher.check()
    [change] = log.after(mark)
    assert change.kind == "mother_route_change"
    assert (change.data["system_id"], change.data["items_before"], change.data["items_now"]) == (251, 9, 4)
    mark = log.last_id
    vehicles[250] = replace(vehicles[250], mission_total_items=7)
    watcher.check()
    assert [(e.data["system_id"], e.data["items_before"]) for e in log.after(mark)] == [(250, 6)]


def test_the_watcher_reports_state_changes_of_the_active_plans_uavs_not_a_swarm_on_track():
    log = EventLog(None)
    watcher = ExecutionWatcher(log, dict, _Tracks(), list, 250, MonitorThresholds())

    def uav(uav_id: int, state: str, mode: str = "AUTO") -> UavExecution:
        return UavExecution(
            id=uav_id,
            system_id=uav_id,
            planned_recovered=True,
            planned_time_s=100.0,
            captured=state == "captured",
            status="pending",
            state=state,
            mode=mode,
        )

    watcher._check_plan([("p1", uav(1, "on_track")), ("p1", uav(2, "on_track")), ("p0", uav(3, "off_plan", "LOITER"))])
    # UAV 3 is held by the plan p1 replaced (p1 kept it): its events name that plan.
    assert [(e.kind, e.data["uav_id"], e.data["state"], e.data["plan_id"]) for e in log.after(0)] == [
        ("deviation", 3, "off_plan", "p0")
    ]
    mark = log.last_id
    watcher._check_plan([("p1", uav(1, "captured")), ("p1", uav(2, "missed")), ("p0", uav(3, "on_track"))])
    assert [(e.kind, e.data["uav_id"], e.data["previous"]) for e in log.after(mark)] == [
        ("capture", 1, "on_track"),
        ("miss", 2, "on_track"),
        ("deviation", 3, "off_plan"),
    ]
    # A plan for one mother names none (tests/gcs/test_execution_two_mothers.py: one for several does).
    assert all("mother_system_id" not in e.data for e in log.after(0))


def test_a_following_stream_delivers_an_event_published_after_it_opened(tmp_path):
    # A real uvicorn server: the stream stays open, and an event published later arrives on it.
    import threading

    import httpx

    from tests.robustness.service_helpers import served

    with served(settings_for(tmp_path)) as (base, app):
        received: list[dict] = []

        def read_stream() -> None:
            with httpx.stream("GET", f"{base}/events", timeout=10.0) as answer:
                for line in answer.iter_lines():
                    if line.startswith("data: "):
                        received.append(json.loads(line[len("data: ") :]))
                        return

        reader = threading.Thread(target=read_stream, daemon=True)
        reader.start()
        time.sleep(0.5)  # the stream is open and waiting
        assert received == []
        published = app.state.services.events.publish("vehicle_seen", {"system_id": 7, "role": "uav"})
        reader.join(10.0)
        assert received and received[0]["id"] == published.id and received[0]["data"]["system_id"] == 7


def test_events_older_than_the_retention_are_forgotten_at_start_and_as_events_come(tmp_path, monkeypatch):
    import gcs.services.events as events_module

    store = Store(tmp_path / "events.sqlite3")
    clock = {"utc_s": 1_000_000.0}
    monkeypatch.setattr(events_module.time, "time", lambda: clock["utc_s"])
    monkeypatch.setattr(events_module, "_PRUNE_EVERY_EVENTS", 5)
    log = EventLog(store, retention_s=100.0)
    old = [log.publish("vehicle_seen", {"system_id": n}) for n in range(3)]
    clock["utc_s"] += 150.0
    # Restarted 150 s later: the three are past the 100 s retention.
    log = EventLog(store, retention_s=100.0)
    assert store.events_after(0, 100) == []
    fresh = [log.publish("vehicle_lost", {"system_id": n}) for n in range(2)]  # ids 4 and 5: 5 prunes
    assert [event.id for event in fresh] == [old[-1].id + 1, old[-1].id + 2]
    clock["utc_s"] += 150.0
    later = [log.publish("vehicle_seen", {"system_id": n}) for n in range(5)]  # ids 6..10: 10 prunes
    assert [event_id for event_id, _ in store.events_after(0, 100)] == [event.id for event in later]
    # A subscriber behind by some events gets them in order, from memory.
    assert [event.id for event in log.after(later[1].id)] == [event.id for event in later[2:]]
    store.close()


def test_an_event_id_is_decimal_digits_in_the_query_and_the_header(tmp_path):
    # pydantic alone would read "0.0" as 0 (found by schemathesis: a request the schema says is invalid, accepted).
    with client_for(settings_for(tmp_path)) as client:
        for text in ("0.0", "1e3", " 1", "-1", "١"):  # the last: an Arabic-Indic one, a digit to str.isdigit
            answer = client.get("/events", params={"after": text, "follow": "false"})
            assert answer.status_code == 422, (text, answer.text)
        for text in ("0.0", "1e3", "-1"):  # HTTP headers are ASCII
            assert client.get("/events", params={"follow": "false"}, headers={"Last-Event-ID": text}).status_code == 422
        assert client.get("/events", params={"after": "0", "follow": "false"}).status_code == 200
        assert client.get("/events", params={"follow": "false"}, headers={"Last-Event-ID": "12"}).status_code == 200
