"""The REST routes through FastAPI's TestClient: explicit-scenario plans against closed-form answers,
422/404/409/401 paths, auth on and off, restart persistence, concurrent plan requests."""

from __future__ import annotations

import copy
import json
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path as FilePath

import pytest

from gcs.services.planning import plan_document
from links.mission_upload import UploadStep, VehicleProgress, VehicleUploadResult
from tests.gcs.service_helpers import ROLE_MOTHER, client_for, settings_for, view

EXAMPLES = FilePath(__file__).resolve().parents[2] / "examples"
MOTHER_SPEED_M_S = 150.0


def test_explicit_scenario_plan_matches_closed_form(tmp_path, scenario_data):
    with client_for(settings_for(tmp_path)) as client:
        response = client.post("/plans", json=scenario_data)
        assert response.status_code == 201, response.text
        record = response.json()
        assert record["source"] == "scenario" and record["epoch_utc_s"] is None
        # The same plan as the planner gives for the same scenario outside the service.
        direct = plan_document(scenario_data).plan
        assert record["plan"]["sequence"] == direct["sequence"]
        assert record["plan"]["objective"] == pytest.approx(direct["objective"], rel=1e-12)
        uavs = {uav["id"]: uav for uav in record["plan"]["uavs"]}
        assert uavs[1]["recovered"] and uavs[2]["recovered"]
        assert not uavs[3]["recovered"] and uavs[3]["reason"]
        for uav_id in (1, 2):
            # The mother flies east from the origin at 150 m/s: at time t she is at (150 t, 0), heading east.
            time_s, pose = uavs[uav_id]["recovery_time_s"], uavs[uav_id]["recovery_pose"]
            assert pose["east_m"] == pytest.approx(MOTHER_SPEED_M_S * time_s, abs=1e-6)
            assert pose["north_m"] == pytest.approx(0.0, abs=1e-6) and pose["heading_deg"] == pytest.approx(90.0)
            assert uavs[uav_id]["path"]["length_m"] == pytest.approx(100.0 * time_s, abs=1e-3)
        # Read back, listed, missions and plots.
        assert client.get(f"/plans/{record['id']}").json() == record
        assert [p["id"] for p in client.get("/plans").json()] == [record["id"]]
        mission = client.get(f"/plans/{record['id']}/missions/1").json()
        assert mission["system_id"] == 11
        # DO_CHANGE_SPEED (178) at the plan's speed: an airspeed (param1 0) first; a ground speed (1), when asked for,
        # after the start waypoint (16), where the UAV's prediction to the plan's start ends.
        airspeed = client.get(f"/plans/{record['id']}/missions/1", params={"speed_type": "airspeed"}).json()["items"]
        ground = client.get(f"/plans/{record['id']}/missions/1", params={"speed_type": "ground_speed"}).json()["items"]
        assert (airspeed[0]["command"], airspeed[0]["params"][:2], airspeed[1]["command"]) == (178, [0.0, 100.0], 16)
        assert (ground[0]["command"], ground[1]["command"], ground[1]["params"][:2]) == (16, 178, [1.0, 100.0])
        assert airspeed == mission["items"]

        def without_seq(items: list[dict]) -> list[dict]:
            return [{key: value for key, value in item.items() if key != "seq"} for item in items]

        assert without_seq(airspeed[1:]) == without_seq([ground[0], *ground[2:]])
        bad = client.get(f"/plans/{record['id']}/missions/1", params={"speed_type": "mach"})
        assert bad.status_code == 422 and "speed_type" in bad.text
        assert abs(mission["path_length_m"] - 100.0 * uavs[1]["recovery_time_s"]) < 1e-6
        wpl = client.get(f"/plans/{record['id']}/missions/2", params={"format": "wpl", "profile": "waypoints"})
        assert wpl.status_code == 200 and wpl.text.startswith("QGC WPL 110")
        qgc = client.get(f"/plans/{record['id']}/missions/2", params={"format": "plan", "profile": "loiter"}).json()
        assert qgc["fileType"] == "Plan"
        png = client.get(f"/plans/{record['id']}/plot/timeline.png")
        assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n"


def test_422_names_the_fields(tmp_path, scenario_data):
    with client_for(settings_for(tmp_path)) as client:
        duplicate = copy.deepcopy(scenario_data)
        duplicate["uavs"][2]["id"] = 1
        body = client.post("/plans", json=duplicate)
        assert body.status_code == 422
        assert body.json()["detail"][0]["field"] == "uavs[2].id" and "duplicate" in body.json()["error"]
        unknown = dict(scenario_data, speed=3)
        assert client.post("/plans", json=unknown).json()["detail"][0]["field"] == "speed"
        live = client.post("/plans", json={"source": "live", "lead_time_s": -5})
        assert live.status_code == 422 and live.json()["detail"][0]["field"] == "lead_time_s"
        broken = client.post("/plans", content=b"{not json", headers={"content-type": "application/json"})
        assert broken.status_code == 422 and "error" in broken.json()
        plan_id = client.post("/plans", json=scenario_data).json()["id"]
        bad_upload = client.post(f"/plans/{plan_id}/upload", json={"profile": "spline"})
        assert bad_upload.status_code == 422 and bad_upload.json()["detail"][0]["field"] == "profile"


def test_404_for_unknown_ids(tmp_path, scenario_data):
    with client_for(settings_for(tmp_path)) as client:
        for path in (
            "/plans/nope",
            "/plans/nope/execution",
            "/plans/nope/upload",
            "/plans/nope/plot/paths.png",
            "/plans/nope/missions/1",
        ):
            response = client.get(path)
            assert response.status_code == 404, path
            assert "nope" in response.json()["error"]
        plan_id = client.post("/plans", json=scenario_data).json()["id"]
        assert client.get(f"/plans/{plan_id}/missions/42").status_code == 404
        not_recovered = client.get(f"/plans/{plan_id}/missions/3")
        assert not_recovered.status_code == 404 and "not recovered" in not_recovered.json()["error"]
        assert client.get(f"/plans/{plan_id}/upload").status_code == 404  # never uploaded


def test_live_plan_409_names_stale_and_missing_vehicles(tmp_path, monkeypatch):
    with client_for(settings_for(tmp_path, mother_system_id=250)) as client:
        link = client.app.state.services.link
        assert client.post("/plans", json={"source": "live"}).status_code == 503  # no MAVLink link at all
        views = {
            1: view(1),
            2: view(2, age_s=12.5),
            3: view(3, has_pose=False),
            250: view(250, role=ROLE_MOTHER, speed_m_s=150.0),
        }
        monkeypatch.setattr(link, "vehicles", lambda: views)
        monkeypatch.setattr(link, "require_connection", lambda: None)
        response = client.post("/plans", json={"source": "live", "uav_ids": [1, 2, 3]})
        assert response.status_code == 409
        body = response.json()
        assert body["detail"] == {"missing": [3], "stale": [2]}
        assert "UAV 3" in body["error"] and "UAV 2 (12.5 s)" in body["error"]
        # Naming no UAVs, the stale and position-less ones are left out, and the plan says so.
        monkeypatch.setattr(link, "vehicles", lambda: {sid: v for sid, v in views.items() if sid != 1})
        response = client.post("/plans", json={"source": "live"})
        assert response.status_code == 409 and "every UAV heard is stale" in response.json()["error"]
        monkeypatch.setattr(link, "vehicles", lambda: views)
        response = client.post("/plans", json={"source": "live", "uav_ids": [1, 7]})
        assert response.status_code == 409 and response.json()["detail"]["missing"] == [7]
        del views[250]
        response = client.post("/plans", json={"source": "live", "uav_ids": [1]})
        assert response.status_code == 409 and "mother 250" in response.json()["error"]


def test_auth_on_and_off(tmp_path, scenario_data):
    with client_for(settings_for(tmp_path)) as client:
        assert client.get("/plans").status_code == 200
    secured = settings_for(tmp_path, api_token="s3cret")
    with client_for(secured) as client:
        assert client.get("/health").status_code == 200
        for method, path in (("get", "/plans"), ("get", "/vehicles"), ("get", "/mother/route"), ("post", "/plans")):
            response = getattr(client, method)(path)
            assert response.status_code == 401, path
            assert "bearer" in response.json()["error"].lower()
        assert client.get("/plans", headers={"Authorization": "Bearer wrong"}).status_code == 401
        good = {"Authorization": "Bearer s3cret"}
        assert client.get("/plans", headers=good).status_code == 200
        assert client.post("/plans", json=scenario_data, headers=good).status_code == 201


def _result(
    system_id: int, items: int, ok: bool, started: bool, duration_s: float, reason: str = ""
) -> VehicleUploadResult:
    """links' result for one vehicle: done (verified, and started if asked), or failed at the upload."""
    return VehicleUploadResult(
        system_id=system_id,
        ok=ok,
        step=UploadStep.DONE if ok else UploadStep.UPLOAD,
        reason="" if ok else reason,
        result_name=None,
        items=items,
        attempts=1,
        verified=ok,
        acknowledged=ok,
        started=started and ok,
        requests=items if ok else 0,
        re_requests=0,
        resends=0,
        legacy_requests=0,
        duration_s=duration_s,
    )


def test_plans_and_upload_results_survive_a_restart(tmp_path, scenario_data, monkeypatch):
    settings = settings_for(tmp_path)
    with client_for(settings) as client:
        plan_id = client.post("/plans", json=scenario_data).json()["id"]
        link = client.app.state.services.link
        sent = {}

        def fake_upload(missions, transfer, on_progress=None):
            sent.update(missions)
            return {
                sid: _result(
                    sid,
                    len(items),
                    ok=sid != 12,
                    started=transfer.start_item is not None,
                    reason="vehicle 12: upload: no answer",
                    duration_s=0.1,
                )
                for sid, items in missions.items()
            }

        monkeypatch.setattr(link, "require_connection", lambda: None)
        monkeypatch.setattr(link, "upload", fake_upload)
        result = client.post(f"/plans/{plan_id}/upload", json={"start": True})
        assert result.status_code == 200, result.text
        assert sorted(sent) == [11, 12]  # the system ids of the recovered UAVs
        first = result.json()
    with client_for(settings) as client:
        assert client.get(f"/plans/{plan_id}").json()["id"] == plan_id
        stored = client.get(f"/plans/{plan_id}/upload").json()
        assert stored == first
        assert stored["state"] == "partial"
        by_system = {v["system_id"]: v for v in stored["vehicles"]}
        assert by_system[11]["ok"] and by_system[11]["started"]
        assert not by_system[12]["ok"] and "no answer" in by_system[12]["reason"]


def test_upload_progress_while_running(tmp_path, scenario_data, monkeypatch):
    """wait: false answers 202 at once; GET shows the running upload's per-vehicle progress, then the results."""
    with client_for(settings_for(tmp_path)) as client:
        plan_id = client.post("/plans", json=scenario_data).json()["id"]
        link = client.app.state.services.link
        release = threading.Event()

        def slow_upload(missions, transfer, on_progress=None):
            progress = {
                sid: VehicleProgress(
                    system_id=sid, step=UploadStep.UPLOAD, items_done=2, items_total=len(items), attempt=1
                )
                for sid, items in missions.items()
            }
            on_progress(progress)
            assert release.wait(10), "the test never released the upload"
            started = transfer.start_item is not None
            return {
                sid: _result(sid, len(items), ok=True, started=started, duration_s=0.2)
                for sid, items in missions.items()
            }

        monkeypatch.setattr(link, "require_connection", lambda: None)
        monkeypatch.setattr(link, "upload", slow_upload)
        accepted = client.post(f"/plans/{plan_id}/upload", json={"wait": False, "profile": "waypoints"})
        assert accepted.status_code == 202 and accepted.json()["state"] == "running"

        def running_with_progress():
            body = client.get(f"/plans/{plan_id}/upload").json()
            return body["state"] == "running" and all(v["items_done"] == 2 for v in body["vehicles"])

        deadline = time.monotonic() + 5
        while not running_with_progress():
            assert time.monotonic() < deadline, "no progress reported"
            time.sleep(0.02)
        assert client.post(f"/plans/{plan_id}/upload", json={}).status_code == 409  # one upload at a time
        release.set()
        deadline = time.monotonic() + 5
        while (body := client.get(f"/plans/{plan_id}/upload").json())["state"] == "running":
            assert time.monotonic() < deadline, "the upload never finished"
            time.sleep(0.02)
        assert body["state"] == "done" and body["profile"] == "waypoints"
        assert all(v["ok"] and v["verified"] and v["items_done"] == v["items_total"] for v in body["vehicles"])


@pytest.mark.slow
def test_concurrent_plan_requests_each_answered_correctly(tmp_path):
    """Four plans at once in the process pool, each equal to planning its scenario directly; /health
    keeps answering meanwhile (the event loop is never blocked by planning)."""
    base = json.loads((EXAMPLES / "swarm10_maneuvering.json").read_text())
    scenarios = []
    for count in (3, 5, 7, 10):
        scenario = copy.deepcopy(base)
        scenario["name"] = f"first {count}"
        scenario["uavs"] = scenario["uavs"][:count]
        scenarios.append(scenario)
    expected = [plan_document(s).plan for s in scenarios]
    with client_for(settings_for(tmp_path, planning_executor="process", planning_workers=2)) as client:
        client.post("/plans", json=scenarios[0])  # start the worker processes before timing anything
        health_latencies = []
        done = threading.Event()

        def poll_health():
            while not done.is_set():
                started = time.monotonic()
                assert client.get("/health").status_code == 200
                health_latencies.append(time.monotonic() - started)
                time.sleep(0.05)

        poller = threading.Thread(target=poll_health, daemon=True)
        poller.start()
        with ThreadPoolExecutor(4) as pool:
            responses = list(pool.map(lambda s: client.post("/plans", json=s), scenarios))
        done.set()
        poller.join(timeout=5)
    assert [r.status_code for r in responses] == [201] * 4
    for response, want in zip(responses, expected, strict=True):
        got = response.json()["plan"]
        assert got["name"] == want["name"]
        assert got["uav_count"] == want["uav_count"]
        assert got["sequence"] == want["sequence"]
        assert got["objective"] == pytest.approx(want["objective"], rel=1e-12)
    assert len({r.json()["id"] for r in responses}) == 4
    assert health_latencies and max(health_latencies) < 1.0


def test_serve_command_binds_loopback_by_default(tmp_path, monkeypatch):
    import uvicorn

    from gcs.cli import main

    served = {}
    monkeypatch.setattr(uvicorn, "run", lambda app, host, port, **_: served.update(app=app, host=host, port=port))
    monkeypatch.delenv("RECOVERY_HOST", raising=False)
    monkeypatch.delenv("RECOVERY_PORT", raising=False)
    monkeypatch.delenv("RECOVERY_API_TOKEN", raising=False)
    database = str(tmp_path / "serve.sqlite3")
    assert (
        main(
            [
                "serve",
                "--mavlink",
                "udpin:127.0.0.1:14550",
                "--mavlink",
                "udpout:127.0.0.1:14560",
                "--database",
                database,
            ]
        )
        == 0
    )
    assert (served["host"], served["port"]) == ("127.0.0.1", 8000)
    settings = served["app"].state.settings
    assert settings.mavlink_url_list == ("udpin:127.0.0.1:14550", "udpout:127.0.0.1:14560")
    assert settings.database_path == database
    monkeypatch.setenv("RECOVERY_API_TOKEN", "s3cret")  # a public address needs a token
    assert main(["serve", "--host", "0.0.0.0", "--port", "9001", "--database", database]) == 0
    assert (served["host"], served["port"]) == ("0.0.0.0", 9001)


def test_a_track_keeps_vehicle_time_order_and_reads_recent_samples_from_its_end():
    from gcs.services.fleet_link import TrackSample, _Track

    track = _Track()
    for ground_s, utc_s in ((0.0, 10.0), (0.1, 11.0), (0.2, 10.5), (0.3, 12.0), (0.4, 12.0)):
        track.add(ground_s, TrackSample(utc_s, 0.0, 0.0, 0.0, 0.0))
    assert [s.utc_s for s in track.samples] == [10.0, 11.0, 12.0, 12.0]  # the delayed 10.5 is dropped
    assert [s.utc_s for s in track.since(11.0)] == [11.0, 12.0, 12.0]
    assert [s.utc_s for s in track.since(11.0, inclusive=False)] == [12.0, 12.0]
    assert track.since(13.0) == []
