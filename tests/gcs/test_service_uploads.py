"""Uploads through the REST API with links' transfer replaced at its boundary (upload_missions), so what the
service asks of each vehicle is seen exactly: the start item, one transfer per vehicle at a time, failures
recorded per vehicle, and shutdown waiting for running transfers. Where one vehicle's failure must stay its
own, only links' per-vehicle worker (mission_upload._deliver) is replaced, so that links' own isolation of
each vehicle is what is tested."""

from __future__ import annotations

import contextlib
import copy
import threading
import time

import pytest

import gcs.services.fleet_link as fleet_link
import gcs.services.missions as missions_service
import links.mission_upload as mission_upload
from links.mission_items import MAV_CMD_DO_CHANGE_SPEED
from tests.gcs.service_helpers import client_for, settings_for, verified_upload

pytestmark = pytest.mark.timeout(60)


@pytest.fixture
def transfers(monkeypatch):
    """Every upload_missions call the service makes: (missions, options)."""
    calls = []

    def fake_upload_missions(connection, missions, options, monitor=None):
        calls.append((dict(missions), options))
        return {
            sid: verified_upload(sid, len(items), options.start_item is not None) for sid, items in missions.items()
        }

    monkeypatch.setattr(fleet_link, "upload_missions", fake_upload_missions)
    return calls


@contextlib.contextmanager
def connected_client(tmp_path, monkeypatch):
    """A client whose service believes it has a MAVLink link (the transfer itself is faked)."""
    with client_for(settings_for(tmp_path)) as client:
        monkeypatch.setattr(client.app.state.services.link, "require_connection", lambda: object())
        yield client


@pytest.mark.parametrize(
    ("body", "start_item", "auto"),
    [
        ({"start": True, "leading_home_item": True}, 1, True),
        ({"start": True}, 0, True),
        ({"start": False, "leading_home_item": True}, None, False),
    ],
)
def test_the_mission_starts_after_the_home_slot(
    tmp_path, monkeypatch, scenario_data, transfers, body, start_item, auto
):
    with connected_client(tmp_path, monkeypatch) as client:
        plan_id = client.post("/plans", json=scenario_data).json()["id"]
        response = client.post(f"/plans/{plan_id}/upload", json=body)
        assert response.status_code == 200, response.text
    assert sorted(sid for missions, _ in transfers for sid in missions) == [11, 12]
    for missions, options in transfers:
        assert (options.start_item, options.switch_to_auto) == (start_item, auto)
        # Verification knows item 0 is the home slot, which ArduPilot reads back as its own home.
        assert options.leading_home_item == body.get("leading_home_item", False)
        if start_item == 1:
            # Item 0 is the placeholder ArduPilot overwrites with home; the mission proper (its speed) is item 1.
            assert all(items[1].command == MAV_CMD_DO_CHANGE_SPEED for items in missions.values())


class Gate:
    """Each vehicle's transfer (links' per-vehicle worker) replaced by one that waits for release() (bounded),
    logging what happened."""

    def __init__(self, fail_system_ids: frozenset[int] = frozenset()):
        self.released = threading.Event()
        self.events: list[str] = []
        self.fail_system_ids = fail_system_ids

    def release(self) -> None:
        self.released.set()

    def deliver(self, connection, system_id, items, options, monitor):
        assert self.released.wait(10), "the test never released the transfer"
        if system_id in self.fail_system_ids:
            self.events.append(f"failed {system_id}")
            raise RuntimeError(f"socket buffer vanished under vehicle {system_id}")
        self.events.append(f"done {system_id}")
        return verified_upload(system_id, len(items), options.start_item is not None)


@pytest.fixture
def gate(monkeypatch):
    gate = Gate()
    monkeypatch.setattr(mission_upload, "_deliver", gate.deliver)
    yield gate
    gate.release()  # never leave a transfer thread waiting


def _with_system_ids(scenario_data: dict, system_ids: dict[int, int]) -> dict:
    data = copy.deepcopy(scenario_data)
    for uav in data["uavs"]:
        if uav["id"] in system_ids:
            uav["system_id"] = system_ids[uav["id"]]
    return data


def _wait_state(client, plan_id: str, timeout_s: float = 10.0) -> dict:
    deadline = time.monotonic() + timeout_s
    while (body := client.get(f"/plans/{plan_id}/upload").json())["state"] == "running":
        assert time.monotonic() < deadline, "the upload never finished"
        time.sleep(0.02)
    return body


def test_a_second_upload_to_a_busy_vehicle_is_409_naming_it(tmp_path, monkeypatch, scenario_data, gate):
    with connected_client(tmp_path, monkeypatch) as client:
        first = client.post("/plans", json=scenario_data).json()["id"]  # system ids 11, 12
        overlapping = client.post("/plans", json=_with_system_ids(scenario_data, {1: 31})).json()["id"]  # 31, 12
        separate = client.post("/plans", json=_with_system_ids(scenario_data, {1: 21, 2: 22})).json()["id"]
        assert client.post(f"/plans/{first}/upload", json={"wait": False}).status_code == 202
        refused = client.post(f"/plans/{overlapping}/upload", json={"wait": False})
        assert refused.status_code == 409, refused.text
        message = refused.json()["error"]
        # The plan id is random hex and may hold "31" itself: look for the system ids elsewhere.
        named = message.replace(first, "")
        assert "12" in named and "31" not in named and first in message
        # Other vehicles are not held up by the busy ones.
        assert client.post(f"/plans/{separate}/upload", json={"wait": False}).status_code == 202
        gate.release()
        assert _wait_state(client, first)["state"] == "done"
        assert _wait_state(client, separate)["state"] == "done"
        # Once the transfer to 12 is over, the overlapping plan may go.
        again = client.post(f"/plans/{overlapping}/upload", json={})
        assert again.status_code == 200 and again.json()["state"] == "done"


def test_an_unexpected_error_in_one_vehicle_is_its_failure_and_is_stored(tmp_path, monkeypatch, scenario_data, gate):
    gate.fail_system_ids = frozenset({12})
    gate.release()
    settings = settings_for(tmp_path)
    with client_for(settings) as client:
        monkeypatch.setattr(client.app.state.services.link, "require_connection", lambda: object())
        plan_id = client.post("/plans", json=scenario_data).json()["id"]
        response = client.post(f"/plans/{plan_id}/upload", json={"start": True})
        assert response.status_code == 200, response.text
    with client_for(settings) as client:
        stored = client.get(f"/plans/{plan_id}/upload").json()
    assert stored["state"] == "partial"
    by_system = {v["system_id"]: v for v in stored["vehicles"]}
    assert by_system[11]["ok"] and by_system[11]["started"]
    assert not by_system[12]["ok"] and "RuntimeError" in by_system[12]["reason"]
    assert "socket buffer vanished under vehicle 12" in by_system[12]["reason"]


def test_shutdown_waits_for_a_running_upload_before_closing_the_links(tmp_path, monkeypatch, scenario_data, gate):
    settings = settings_for(tmp_path)
    real_close = fleet_link.VehicleLink.close

    def close_logged(link):
        gate.events.append("links closed")
        real_close(link)

    monkeypatch.setattr(fleet_link.VehicleLink, "close", close_logged)
    with client_for(settings) as client:
        monkeypatch.setattr(client.app.state.services.link, "require_connection", lambda: object())
        plan_id = client.post("/plans", json=scenario_data).json()["id"]
        assert client.post(f"/plans/{plan_id}/upload", json={"wait": False}).status_code == 202
        threading.Timer(0.5, gate.release).start()
        shutdown_started = time.monotonic()
    waited_s = time.monotonic() - shutdown_started
    assert waited_s >= 0.3  # the lifespan waited for the transfer (released after 0.5 s)
    assert sorted(gate.events[:2]) == ["done 11", "done 12"] and gate.events[2] == "links closed"
    with client_for(settings) as client:
        assert client.get(f"/plans/{plan_id}/upload").json()["state"] == "done"


def test_shutdown_is_bounded_and_records_unfinished_uploads_as_failed(tmp_path, monkeypatch, scenario_data, gate):
    settings = settings_for(tmp_path, upload_shutdown_timeout_s=0.3)
    with client_for(settings) as client:
        monkeypatch.setattr(client.app.state.services.link, "require_connection", lambda: object())
        plan_id = client.post("/plans", json=scenario_data).json()["id"]
        assert client.post(f"/plans/{plan_id}/upload", json={"wait": False}).status_code == 202
        shutdown_started = time.monotonic()
    assert time.monotonic() - shutdown_started < 5.0  # the transfer is still held: shutdown did not wait for it
    gate.release()
    with client_for(settings) as client:
        stored = client.get(f"/plans/{plan_id}/upload").json()
    assert stored["state"] == "failed"
    assert all(not v["ok"] and "shut down" in v["reason"] for v in stored["vehicles"])


def test_loiter_radii_are_sent_in_the_autopilots_step_and_verified_so(tmp_path, monkeypatch, scenario_data, transfers):
    encoded_with = []
    real_encode = missions_service.encode_path

    def encode_recorded(path, frame, options):
        encoded_with.append(options)
        return real_encode(path, frame, options)

    monkeypatch.setattr(missions_service, "encode_path", encode_recorded)
    with connected_client(tmp_path, monkeypatch) as client:
        plan_id = client.post("/plans", json=scenario_data).json()["id"]
        body = {"profile": "loiter", "loiter_radius_step_m": 10.0, "uav_ids": [2]}
        assert client.post(f"/plans/{plan_id}/upload", json=body).status_code == 200
    # The encoder rounds loiter radii to the step, and the read-back accepts the vehicle's rounding to it.
    ((_, options),) = transfers
    assert [o.loiter_radius_step_m for o in encoded_with] == [10.0] and options.loiter_radius_step_m == 10.0


def test_everything_is_closed_even_when_one_close_fails(tmp_path, monkeypatch):
    import gcs.main
    import gcs.services.planning as planning

    closed = []

    def failing_link_close(link):
        closed.append("links")
        raise RuntimeError("the serial port vanished")

    real_planning_close, real_store_close = planning.PlanningService.close, gcs.main.Store.close
    monkeypatch.setattr(fleet_link.VehicleLink, "close", failing_link_close)
    monkeypatch.setattr(
        planning.PlanningService, "close", lambda service: (closed.append("planner"), real_planning_close(service))
    )
    monkeypatch.setattr(gcs.main.Store, "close", lambda store: (closed.append("store"), real_store_close(store)))
    with pytest.raises(RuntimeError, match="serial port vanished"), client_for(settings_for(tmp_path)) as client:
        assert client.get("/health").status_code == 200
    assert closed == ["links", "planner", "store"]
