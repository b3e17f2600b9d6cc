"""Issue 9, items 2 and 10 (REST): mission options are bounded, a mission over RECOVERY_MAX_MISSION_ITEMS or
MAVLink's 65535 is refused up front (422 naming the UAV and the count), missions are built off the event loop
so /health keeps answering, a build past RECOVERY_MISSION_BUILD_TIMEOUT_S is a 504, and GET
/plans/ID/missions/N honours chord_tolerance_m and loiter_radius_step_m as uploads do."""

from __future__ import annotations

import json
import math
import random
import threading
import time

import httpx
import pytest

from links.geodesy import GeodeticPoint, LocalFrame
from links.mission_encoding import EncodingOptions, count_items, encode_path
from links.mission_items import MAV_CMD_NAV_LOITER_TURNS
from planner.path import Path, Pose, Segment
from tests.gcs.conftest import hand_made_scenario_data
from tests.gcs.service_helpers import client_for, settings_for
from tests.robustness.service_helpers import served

pytestmark = pytest.mark.timeout(120)

LOOP_RADIUS_M = 4000.0


def _store_plan_with_loops(client, circles: int) -> str:
    """A plan whose UAV 2 first flies `circles` loops of 4 km radius (as homotopy-2 paths do, in fewer
    loops), stored as the service stores plans."""
    record = client.post("/plans", json=hand_made_scenario_data()).json()
    uav = next(u for u in record["plan"]["uavs"] if u["id"] == 2)
    loop_m = 2.0 * math.pi * LOOP_RADIUS_M * circles
    uav["path"]["segments"].insert(0, {"kind": "arc", "length_m": loop_m, "radius_m": LOOP_RADIUS_M, "turn": "left"})
    uav["path"]["length_m"] += loop_m
    record["id"] = f"loops{circles}"
    client.app.state.services.store.save_plan(record["id"], record["created_utc_s"] + 1, record)
    return record["id"]


def _uav2_path(client, plan_id: str) -> Path:
    from gcs.convert import path_from_model
    from gcs.schemas import PathModel

    record = client.app.state.services.store.plan(plan_id)
    return path_from_model(PathModel.model_validate(next(u for u in record["plan"]["uavs"] if u["id"] == 2)["path"]))


def _waypoint_options(chord_tolerance_m: float) -> EncodingOptions:
    return EncodingOptions(profile="waypoints", speed_m_s=100.0, chord_tolerance_m=chord_tolerance_m)


def _encoded_count(client, plan_id: str, chord_tolerance_m: float) -> int:
    """Items links' encoder really makes for UAV 2 (outside the service)."""
    frame = LocalFrame(GeodeticPoint(0.0, 0.0, 0.0))
    return len(encode_path(_uav2_path(client, plan_id), frame, _waypoint_options(chord_tolerance_m)).items)


def _counted(client, plan_id: str, chord_tolerance_m: float) -> int:
    return int(count_items(_uav2_path(client, plan_id), _waypoint_options(chord_tolerance_m)))


def test_chord_tolerance_below_a_tenth_of_a_metre_is_refused(tmp_path):
    with client_for(settings_for(tmp_path)) as client:
        plan_id = client.post("/plans", json=hand_made_scenario_data()).json()["id"]
        for tolerance in ("1e-12", "1e-6", "0.05"):
            response = client.get(
                f"/plans/{plan_id}/missions/2", params={"profile": "waypoints", "chord_tolerance_m": tolerance}
            )
            assert response.status_code == 422 and response.json()["detail"][0]["field"] == "chord_tolerance_m"
        assert (
            client.get(
                f"/plans/{plan_id}/missions/2", params={"profile": "waypoints", "chord_tolerance_m": "0.1"}
            ).status_code
            == 200
        )


def test_a_mission_over_the_configured_cap_is_422_naming_the_uav_and_the_count(tmp_path, monkeypatch):
    with client_for(settings_for(tmp_path, max_mission_items=500)) as client:
        plan_id = _store_plan_with_loops(client, circles=3)
        built = []
        monkeypatch.setattr(
            "gcs.services.missions.encode_path", lambda *a, **k: built.append(a) or encode_path(*a, **k)
        )
        query = {"profile": "waypoints", "chord_tolerance_m": "0.1"}
        response = client.get(f"/plans/{plan_id}/missions/2", params=query)
        assert response.status_code == 422, response.text
        message = response.json()["error"]
        assert built == []  # refused before anything was encoded
        real_count = _encoded_count(client, plan_id, 0.1)
        assert "UAV 2" in message and f"{real_count} items" in message and "RECOVERY_MAX_MISSION_ITEMS" in message
        monkeypatch.setattr(client.app.state.services.link, "require_connection", lambda: object())
        upload = client.post(f"/plans/{plan_id}/upload", json={"profile": "waypoints", "chord_tolerance_m": 0.1})
        assert upload.status_code == 422 and "UAV 2" in upload.json()["error"]
        assert built == [] and client.get(f"/plans/{plan_id}/upload").status_code == 404  # nothing started
        # The same plan as exact arcs is small.
        assert client.get(f"/plans/{plan_id}/missions/2", params={"profile": "arc"}).status_code == 200


def test_a_mission_over_mavlinks_65535_items_is_refused(tmp_path):
    with client_for(settings_for(tmp_path, max_mission_items=65535)) as client:
        plan_id = _store_plan_with_loops(client, circles=150)
        started = time.monotonic()
        response = client.get(
            f"/plans/{plan_id}/missions/2", params={"profile": "waypoints", "chord_tolerance_m": "0.1"}
        )
        assert response.status_code == 422, response.text
        # 150 circles at about 444 chords each (2 acos(1 - 0.1 / 4000) rad per chord), and the rest of the path.
        expected = _counted(client, plan_id, 0.1)
        assert expected > 65535 and f"{expected} items" in response.json()["error"]
        assert "16 bits" in response.json()["error"]
        assert time.monotonic() - started < 2.0  # counted, not built


def test_health_answers_while_a_large_mission_is_built(tmp_path):
    latencies_s = []
    with served(settings_for(tmp_path, max_mission_items=65535)) as (base_url, app):
        with client_for(settings_for(tmp_path / "seed")) as seeder:
            plan_id = _store_plan_with_loops(seeder, circles=30)  # about 13 000 waypoints
            record = seeder.app.state.services.store.plan(plan_id)
        app.state.services.store.save_plan(plan_id, record["created_utc_s"], record)
        done = threading.Event()
        result = {}

        def fetch_mission():
            with httpx.Client(base_url=base_url, timeout=60) as client:
                started = time.monotonic()
                result["response"] = client.get(
                    f"/plans/{plan_id}/missions/2", params={"profile": "waypoints", "chord_tolerance_m": "0.1"}
                )
                result["elapsed_s"] = time.monotonic() - started
            done.set()

        threading.Thread(target=fetch_mission, daemon=True).start()
        with httpx.Client(base_url=base_url, timeout=10) as client:
            while not done.wait(0.02):
                started = time.monotonic()
                assert client.get("/health").status_code == 200
                latencies_s.append(time.monotonic() - started)
        assert done.wait(60)
    assert result["response"].status_code == 200
    assert len(result["response"].json()["items"]) > 13_000
    # The build took a while and was watched: polled every 0.02 s, each answer under 0.5 s (below), so at least one
    # answer per 0.52 s of it (on a loaded machine 7 in 1.07 s, each up to 0.26 s: a count like 10 is the machine's).
    assert result["elapsed_s"] > 0.5 and len(latencies_s) >= int(result["elapsed_s"] / 0.52)
    assert max(latencies_s) < 0.5, max(latencies_s)


def test_a_mission_build_past_its_timeout_is_a_json_504(tmp_path):
    with client_for(settings_for(tmp_path, max_mission_items=65535, mission_build_timeout_s=0.1)) as client:
        plan_id = _store_plan_with_loops(client, circles=30)
        started = time.monotonic()
        response = client.get(
            f"/plans/{plan_id}/missions/2", params={"profile": "waypoints", "chord_tolerance_m": "0.1"}
        )
        assert response.status_code == 504, response.text
        assert "RECOVERY_MISSION_BUILD_TIMEOUT_S" in response.json()["error"]
        assert time.monotonic() - started < 1.0
        assert client.get("/health").status_code == 200


def test_the_mission_file_honours_chord_tolerance_and_loiter_step(tmp_path):
    with client_for(settings_for(tmp_path)) as client:
        plan_id = _store_plan_with_loops(client, circles=1)
        path = f"/plans/{plan_id}/missions/2"

        def items(**query):
            response = client.get(path, params=query)
            assert response.status_code == 200, response.text
            return json.loads(response.text)["items"]

        coarse = items(profile="waypoints", chord_tolerance_m=50)
        fine = items(profile="waypoints", chord_tolerance_m=0.5)
        assert len(fine) > 5 * len(coarse)
        loiter = [i for i in items(profile="loiter") if i["command"] == MAV_CMD_NAV_LOITER_TURNS]
        stepped = [
            i for i in items(profile="loiter", loiter_radius_step_m=30) if i["command"] == MAV_CMD_NAV_LOITER_TURNS
        ]
        assert loiter and stepped
        assert abs(stepped[0]["params"][2]) % 30 == pytest.approx(0.0, abs=1e-9)
        assert abs(loiter[0]["params"][2]) == pytest.approx(LOOP_RADIUS_M)
        wpl = client.get(
            path,
            params={"format": "wpl", "profile": "loiter", "leading_home_item": "true", "loiter_radius_step_m": "10"},
        )
        assert wpl.status_code == 200 and wpl.text.startswith("QGC WPL 110")  # the README's ArduPlane recipe


def test_the_item_count_is_the_encoders_on_random_paths():
    rng = random.Random(9)
    frame = LocalFrame(GeodeticPoint(45.0, 7.0, 0.0))
    for _ in range(120):
        segments = []
        for _ in range(rng.randint(1, 5)):
            if rng.random() < 0.4:
                segments.append(Segment.line(rng.uniform(0.0, 5000.0)))
            else:
                radius_m = rng.choice([rng.uniform(50.0, 5000.0), 2000.0, 2540.0, 2560.0])
                turn_rad = rng.choice([-1, 1]) * rng.choice(
                    [rng.uniform(0.01, 3.0), 2 * math.pi, 2 * math.pi * rng.randint(1, 3) + rng.uniform(0, 1)]
                )
                segments.append(Segment.arc(radius_m, turn_rad))
        path = Path(Pose(rng.uniform(-5e4, 5e4), rng.uniform(-5e4, 5e4), rng.uniform(-3, 3)), tuple(segments))
        options = EncodingOptions(
            profile=rng.choice(["arc", "loiter", "waypoints"]),
            speed_m_s=rng.choice([None, 100.0]),
            chord_tolerance_m=rng.choice([1.0, 5.0, 100.0, 10_000.0]),
            leading_home_item=rng.random() < 0.5,
            loiter_radius_step_m=rng.choice([None, 10.0, 0.1]),
        )
        assert count_items(path, options) == len(encode_path(path, frame, options).items), (path, options)


@pytest.mark.parametrize("file_format", ["json", "plan", "wpl"])
def test_rest_and_cli_give_the_same_mission_file(tmp_path, capsys, file_format):
    from gcs.cli import main

    options = {
        "profile": "loiter",
        "altitude_m": "120",
        "chord_tolerance_m": "2.5",
        "loiter_radius_step_m": "10",
        "leading_home_item": "true",
    }
    with client_for(settings_for(tmp_path)) as client:
        plan_id = _store_plan_with_loops(client, circles=2)
        rest = client.get(f"/plans/{plan_id}/missions/2", params={**options, "format": file_format})
        assert rest.status_code == 200, rest.text
        plan_file = tmp_path / "plan.json"
        plan_file.write_text(json.dumps(client.get(f"/plans/{plan_id}").json()["plan"]))
    capsys.readouterr()
    assert (
        main(
            [
                "mission",
                str(plan_file),
                "--uav",
                "2",
                "--profile",
                "loiter",
                "--altitude-m",
                "120",
                "--chord-tolerance-m",
                "2.5",
                "--loiter-radius-step-m",
                "10",
                "--home-item",
                "--format",
                file_format,
            ]
        )
        == 0
    )
    cli = capsys.readouterr().out
    if file_format == "wpl":
        assert rest.text == cli
    else:
        assert json.loads(rest.text) == json.loads(cli)  # one shape for both: uav, profile, items with lat/lon
