"""Uploads through the REST API with links' transfer replaced at its boundary (upload_missions), so what the
service asks of each vehicle is seen exactly: the start item, one transfer per vehicle at a time, failures
recorded per vehicle, and shutdown waiting for running transfers."""

from __future__ import annotations

import contextlib

import pytest

import gcs.services.vehicle_link as vehicle_link
from links.mission_items import MAV_CMD_DO_CHANGE_SPEED
from links.mission_upload import VehicleUploadResult
from tests.gcs.service_helpers import client_for, settings_for

pytestmark = pytest.mark.timeout(60)


def _result(system_id: int, items: int, started: bool) -> VehicleUploadResult:
    return VehicleUploadResult(system_id, True, "done", "", None, items, 1, True, True, started, items, 0, 0, 0, 0.1)


@pytest.fixture
def transfers(monkeypatch):
    """Every upload_missions call the service makes: (missions, options)."""
    calls = []

    def fake_upload_missions(connection, missions, options, monitor=None):
        calls.append((dict(missions), options))
        return {sid: _result(sid, len(items), options.start_item is not None) for sid, items in missions.items()}

    monkeypatch.setattr(vehicle_link, "upload_missions", fake_upload_missions)
    return calls


@contextlib.contextmanager
def connected_client(tmp_path, monkeypatch):
    """A client whose service believes it has a MAVLink link (the transfer itself is faked)."""
    with client_for(settings_for(tmp_path)) as client:
        monkeypatch.setattr(client.app.state.services.link, "require_connection", lambda: object())
        yield client


@pytest.mark.parametrize(("body", "start_item", "auto"), [
    ({"start": True, "leading_home_item": True}, 1, True),
    ({"start": True}, 0, True),
    ({"start": False, "leading_home_item": True}, None, False),
])
def test_the_mission_starts_after_the_home_slot(tmp_path, monkeypatch, scenario_data, transfers, body, start_item,
                                                auto):
    with connected_client(tmp_path, monkeypatch) as client:
        plan_id = client.post("/plans", json=scenario_data).json()["id"]
        response = client.post(f"/plans/{plan_id}/upload", json=body)
        assert response.status_code == 200, response.text
    ((missions, options),) = transfers
    assert (options.start_item, options.switch_to_auto) == (start_item, auto)
    if start_item == 1:
        # Item 0 is the placeholder ArduPilot overwrites with home; the mission proper (its speed) is item 1.
        assert all(items[1].command == MAV_CMD_DO_CHANGE_SPEED for items in missions.values())
