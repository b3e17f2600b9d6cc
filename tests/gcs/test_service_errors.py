"""Errors are JSON, with a status that fits: positions outside the origin's local plane (links.geodesy's
500 km) and paths that cannot be encoded are 422 with the reason, one far vehicle does not break GET
/vehicles, and anything unforeseen is a JSON 500 with its traceback in the log."""

from __future__ import annotations

import logging

import pytest

from gcs.schemas import OriginModel
from gcs.services.live_problem import frame_of
from links.mother_route import MotherRoute
from planner.path import Path, Pose, Segment
from tests.gcs.conftest import hand_made_scenario_data
from tests.gcs.service_helpers import ROLE_MOTHER, client_for, settings_for, view

ORIGIN = OriginModel(lat_deg=45.0, lon_deg=7.0, alt_m=0.0)
# 10 degrees of latitude north of ORIGIN: about 1110 km, outside the 500 km local plane.
FAR_LAT_DEG = 55.0


def _near(east_m: float, north_m: float) -> tuple[float, float]:
    lat, lon, _ = frame_of(ORIGIN).to_geodetic(east_m, north_m)
    return float(lat), float(lon)


def _origin_settings(tmp_path, **overrides):
    return settings_for(tmp_path, origin_lat_deg=ORIGIN.lat_deg, origin_lon_deg=ORIGIN.lon_deg, **overrides)


def test_a_far_vehicle_is_listed_without_local_coordinates(tmp_path, monkeypatch):
    near_lat, near_lon = _near(3000.0, 4000.0)
    views = {
        1: view(1, lat_deg=near_lat, lon_deg=near_lon, course_deg=80.0),
        2: view(2, lat_deg=FAR_LAT_DEG, lon_deg=7.0),
    }
    with client_for(_origin_settings(tmp_path)) as client:
        monkeypatch.setattr(client.app.state.services.link, "vehicles", lambda: views)
        response = client.get("/vehicles")
        assert response.status_code == 200, response.text
        by_id = {v["system_id"]: v for v in response.json()}
    assert by_id[1]["east_m"] == pytest.approx(3000.0, abs=0.01) and by_id[1]["note"] is None
    assert by_id[1]["course_deg"] == 80.0 and by_id[1]["heading_deg"] == 90.0
    assert by_id[2]["east_m"] is None and by_id[2]["north_m"] is None
    assert by_id[2]["lat_deg"] == FAR_LAT_DEG and "km from the origin" in by_id[2]["note"]


def _far_scenario() -> dict:
    """The hand-made scenario moved 450 km east: UAV 2's path ends 530 km from the origin."""
    data = hand_made_scenario_data()
    data["mother"]["route"]["start"]["east_m"] += 450_000.0
    for uav in data["uavs"]:
        uav["east_m"] += 450_000.0
    return data


def test_missions_that_leave_the_local_plane_or_bad_options_are_422(tmp_path, monkeypatch):
    with client_for(settings_for(tmp_path)) as client:
        plan_id = client.post("/plans", json=_far_scenario()).json()["id"]
        far = client.get(f"/plans/{plan_id}/missions/2")
        assert far.status_code == 422 and "UAV 2" in far.json()["error"] and "530 km" in far.json()["error"]
        infinite = client.get(f"/plans/{plan_id}/missions/1", params={"altitude_m": "inf"})
        assert infinite.status_code == 422 and infinite.json()["detail"][0]["field"] == "altitude_m"
        monkeypatch.setattr(client.app.state.services.link, "require_connection", lambda: None)
        upload = client.post(f"/plans/{plan_id}/upload", json={"uav_ids": [2]})
        assert upload.status_code == 422 and "530 km" in upload.json()["error"]


def test_a_live_plan_with_a_far_uav_is_422_naming_it(tmp_path, monkeypatch):
    mother_lat, mother_lon = _near(1000.0, 0.0)
    views = {
        250: view(250, role=ROLE_MOTHER, lat_deg=mother_lat, lon_deg=mother_lon, heading_deg=90.0, speed_m_s=150.0),
        7: view(7, lat_deg=FAR_LAT_DEG, lon_deg=7.0),
    }
    route = MotherRoute(
        system_id=250,
        path=Path(Pose(0.0, 0.0, 0.0), (Segment.line(300_000.0),)),
        speed_m_s=150.0,
        item_count=2,
        corner_count=0,
    )
    with client_for(_origin_settings(tmp_path, mother_system_id=250)) as client:
        services = client.app.state.services
        monkeypatch.setattr(services.link, "vehicles", lambda: views)
        monkeypatch.setattr(services.link, "require_connection", lambda: None)
        monkeypatch.setattr(services.routes, "route", lambda frame, refresh=False, mother_system_id=None: route)
        response = client.post("/plans", json={"source": "live"})
    assert response.status_code == 422, response.text
    assert "UAV 7" in response.json()["error"] and "km from the origin" in response.json()["error"]


def test_an_unforeseen_error_is_a_json_500_logged_with_its_traceback(tmp_path, monkeypatch, caplog):
    def broken():
        raise RuntimeError("the disk caught fire")

    with client_for(settings_for(tmp_path), raise_server_exceptions=False) as client:
        monkeypatch.setattr(client.app.state.services.plans, "summaries", broken)
        with caplog.at_level(logging.ERROR, logger="gcs.main"):
            response = client.get("/plans")
    assert response.status_code == 500
    assert set(response.json()) == {"error", "detail"}
    assert response.json()["detail"] == {"kind": "internal", "exception": "RuntimeError", "path": "/plans"}
    assert "the disk caught fire" not in response.text  # the details stay in the log
    logged = [record for record in caplog.records if record.name == "gcs.main" and record.exc_info]
    assert logged and "the disk caught fire" in str(logged[0].exc_info[1])
