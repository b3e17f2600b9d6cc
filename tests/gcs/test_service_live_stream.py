"""GET /events?live=true: the live-only telemetry and execution events on the stream of stored events, never
stored and without an id (so Last-Event-ID replay is as before); and the console's page, config and static files,
open without the token."""

from __future__ import annotations

import json
import socket
import threading
import time

import httpx
import pytest
from pydantic import ValidationError

from gcs.core.config import Settings
from gcs.services.live_stream import local_positions, vehicle_snapshot
from gcs.store import Store
from links.geodesy import GeodeticPoint, LocalFrame
from tests.gcs.conftest import hand_made_scenario_data
from tests.gcs.service_helpers import ROLE_MOTHER, client_for, settings_for, view
from tests.robustness.service_helpers import served

# WGS-84: a degree of longitude on the equator, and of latitude at the equator (meridian arc), in metres.
EQUATOR_DEGREE_OF_LONGITUDE_M = 111_319.490_8
EQUATOR_DEGREE_OF_LATITUDE_M = 110_574.4


def _frames(text: str) -> list[dict]:
    """Each SSE frame of a body as {"id": the id line or None, "event", "data"}."""
    frames = []
    for block in text.strip().split("\n\n"):
        lines = dict(line.split(": ", 1) for line in block.splitlines() if not line.startswith(":"))
        frames.append({"id": lines.get("id"), "event": lines["event"], "data": json.loads(lines["data"])})
    return frames


def test_a_live_stream_carries_the_stored_events_then_telemetry_and_execution_without_ids(tmp_path):
    with client_for(settings_for(tmp_path)) as client:
        plan = client.post("/plans", json=hand_made_scenario_data()).json()
        frames = _frames(client.get("/events", params={"live": "true", "follow": "false"}).text)
        assert [f["event"] for f in frames] == ["plan", "telemetry", "execution"]
        stored, telemetry, execution = frames
        assert stored["id"] == str(stored["data"]["id"]) and stored["data"]["data"]["plan_id"] == plan["id"]
        assert telemetry["id"] is None and telemetry["data"]["id"] is None
        assert telemetry["data"]["data"] == {"vehicles": []}  # no MAVLink link: nothing heard
        assert execution["id"] is None and execution["data"]["data"]["plan_id"] is None  # nothing started
        # A reconnect after the plan event gets no stored event again, only the live ones.
        again = client.get(
            "/events", params={"live": "true", "follow": "false"}, headers={"Last-Event-ID": stored["id"]}
        )
        assert [f["event"] for f in _frames(again.text)] == ["telemetry", "execution"]
        # Without live, the stream is as it was.
        assert [f["event"] for f in _frames(client.get("/events", params={"follow": "false"}).text)] == ["plan"]
    store = Store(tmp_path / "recovery.sqlite3")
    try:
        assert [document["kind"] for _id, document in store.events_after(0, 100)] == ["plan"]
    finally:
        store.close()


def test_a_vehicle_snapshot_is_in_the_local_plane_and_stale_by_the_setting():
    frame = LocalFrame(GeodeticPoint(0.0, 0.0))
    views = [
        view(3, lat_deg=0.0, lon_deg=0.01, age_s=0.5),
        view(250, role=ROLE_MOTHER, lat_deg=0.01, age_s=4.0),
        view(4, has_pose=False),
    ]
    east, north, unplaced = (
        vehicle_snapshot(v, 3.0, at) for v, at in zip(views, local_positions(views, frame), strict=True)
    )
    assert east["east_m"] == pytest.approx(0.01 * EQUATOR_DEGREE_OF_LONGITUDE_M, abs=0.05)
    assert east["north_m"] == pytest.approx(0.0, abs=0.01) and east["stale"] is False
    assert north["north_m"] == pytest.approx(0.01 * EQUATOR_DEGREE_OF_LATITUDE_M, abs=0.5)
    assert north["stale"] is True and north["role"] == ROLE_MOTHER
    assert unplaced["east_m"] is None and unplaced["stale"] is True
    # One vehicle beyond the local plane's 500 km has no local position, and hides no other.
    views.append(view(5, lat_deg=20.0))
    local = local_positions(views, frame)
    assert local[3] is None and local[0] == pytest.approx((0.01 * EQUATOR_DEGREE_OF_LONGITUDE_M, 0.0), abs=0.05)


def test_a_following_live_stream_sends_telemetry_at_the_rate_setting_and_still_delivers_stored_events(tmp_path):
    settings = settings_for(tmp_path, stream_telemetry_rate_hz=5.0, stream_execution_rate_hz=1.0)
    with served(settings) as (base, app):
        kinds: list[str] = []
        stop = threading.Event()

        def read_stream() -> None:
            with httpx.stream("GET", f"{base}/events", params={"live": "true"}, timeout=10.0) as answer:
                for line in answer.iter_lines():
                    if line.startswith("event: "):
                        kinds.append(line[len("event: ") :])
                    if stop.is_set():
                        return

        reader = threading.Thread(target=read_stream, daemon=True)
        reader.start()
        time.sleep(1.0)
        app.state.services.events.publish("vehicle_seen", {"system_id": 7, "role": "uav"})
        time.sleep(2.0)
        stop.set()
        reader.join(10.0)
    assert "vehicle_seen" in kinds
    # About 3 s of stream: 5 Hz telemetry and 1 Hz execution, counted loosely (the machine is shared).
    assert 8 <= kinds.count("telemetry") <= 20, kinds
    assert 2 <= kinds.count("execution") <= 5, kinds


def test_the_console_is_served_open_without_the_token_and_the_api_is_not(tmp_path):
    with client_for(settings_for(tmp_path, api_token="s3cret")) as client:
        page = client.get("/")
        assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
        assert 'data-state="connecting"' in page.text
        policy = page.headers["content-security-policy"]
        assert "default-src 'self'" in policy and "connect-src 'self'" in policy
        leaflet = client.get("/console/static/vendor/leaflet-1.9.4/leaflet.js")
        assert leaflet.status_code == 200 and "Leaflet 1.9.4" in leaflet.text[:300]
        assert client.get("/console/static/vendor/leaflet-1.9.4/LICENSE").status_code == 200
        config = client.get("/console/config.json").json()
        assert config["token_required"] is True and config["tile_url"] is None and config["mavlink"] is False
        assert "s3cret" not in json.dumps(config)
        assert client.get("/events", params={"follow": "false"}).status_code == 401
        assert "/" not in client.get("/openapi.json").json()["paths"]


def test_a_path_through_the_open_prefix_does_not_reach_the_api(tmp_path):
    # Sent raw: httpx and browsers remove the dot segments, a hand-written client need not.
    with served(settings_for(tmp_path, api_token="s3cret")) as (base, _app):
        port = int(base.rsplit(":", 1)[1])
        statuses = {}
        for path in ("/console/../plans", "/console/static/../../plans", "/console/static/%2e%2e/%2e%2e/plans"):
            with socket.create_connection(("127.0.0.1", port), timeout=10) as connection:
                connection.sendall(f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n".encode())
                statuses[path] = connection.recv(4096).split(b" ", 2)[1].decode()
    assert set(statuses.values()) <= {"401", "404"}, statuses


def test_a_tile_url_is_checked_and_allowed_as_images_only(tmp_path):
    tiles = "https://{s}.tiles.example.org/{z}/{x}/{y}.png"
    with client_for(settings_for(tmp_path, console_tile_url=tiles)) as client:
        policy = client.get("/").headers["content-security-policy"]
        assert "img-src 'self' data: blob: https://*.tiles.example.org;" in policy
        assert "connect-src 'self';" in policy
        assert client.get("/console/config.json").json()["tile_url"] == tiles
    for wrong in ("tiles.example.org/{z}/{x}/{y}.png", "https://tiles.example.org/{z}/{x}.png"):
        with pytest.raises(ValidationError, match="RECOVERY_CONSOLE_TILE_URL"):
            Settings(console_tile_url=wrong)
