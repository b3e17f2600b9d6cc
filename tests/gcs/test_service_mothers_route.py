"""Each mother's route is read from her own autopilot and cached on its own; GET /mothers lists the configured
mothers, GET /mothers/{system_id}/route gives any one's route, GET /mother/route stays the first mother's."""

import math

import pytest

import gcs.services.fleet_link as fleet_link
from gcs.services.fleet_link import VehicleLink
from gcs.services.mother_route import MotherRouteService, UnknownMotherError
from links.geodesy import GeodeticPoint, LocalFrame
from links.mission_encoding import EncodingOptions, encode_path
from planner.path import Path, Pose, Segment
from tests.gcs.service_helpers import client_for, settings_for

FRAME = LocalFrame(GeodeticPoint(0.0, 0.0, 0.0))  # the service's default origin
# Two mothers with different routes: 250 flies north for 30 km, 251 east for 20 km then a quarter turn.
ROUTES = {
    250: Path(Pose(10000.0, 0.0, math.pi / 2), (Segment.line(30000.0),)),
    251: Path(Pose(0.0, 5000.0, 0.0), (Segment.line(20000.0), Segment.arc(8000.0, math.pi / 2))),
}


def _fake_autopilots(link, monkeypatch):
    """The link's MAVLink exchange alone replaced: each mother answers a download with her own mission."""
    downloads: list[int] = []

    class MotherClient:
        def __init__(self, connection, system_id, *args, **kwargs):
            self.system_id = system_id

        def download(self):
            downloads.append(self.system_id)
            return encode_path(ROUTES[self.system_id], FRAME, EncodingOptions(speed_m_s=140.0)).items

    monkeypatch.setattr(link, "require_connection", lambda: object())
    monkeypatch.setattr(fleet_link, "MissionClient", MotherClient)
    return downloads


def test_each_mother_gets_her_own_route_cached_on_its_own(tmp_path, monkeypatch):
    link = VehicleLink(settings_for(tmp_path, mother_system_ids="250,251"))
    downloads = _fake_autopilots(link, monkeypatch)
    service = MotherRouteService(link)
    first = service.route(FRAME)
    second = service.route(FRAME, mother_system_id=251)
    assert (first.system_id, second.system_id) == (250, 251)
    for route, system_id in ((first, 250), (second, 251)):
        assert route.path.length_m == pytest.approx(ROUTES[system_id].length_m, abs=0.5)
        assert route.path.start.distance_to_m(ROUTES[system_id].start) < 0.5
    assert service.route(FRAME, mother_system_id=250) is first and service.route(FRAME, False, 251) is second
    assert downloads == [250, 251]
    service.route(FRAME, refresh=True, mother_system_id=251)
    assert downloads == [250, 251, 251]
    planning = service.planning_route(FRAME, source="mission", mother_system_id=251)
    assert planning.source == "mission" and planning.path.length_m == pytest.approx(ROUTES[251].length_m, abs=0.5)


def test_a_mother_that_is_not_configured_is_refused_naming_the_mothers(tmp_path, monkeypatch):
    link = VehicleLink(settings_for(tmp_path, mother_system_ids="250,251"))
    downloads = _fake_autopilots(link, monkeypatch)
    with pytest.raises(UnknownMotherError, match="system 7 is not a mother: the mothers are 250, 251"):
        MotherRouteService(link).planning_route(FRAME, mother_system_id=7)
    assert downloads == []


def test_rest_mothers_and_each_ones_route(tmp_path, monkeypatch):
    with client_for(settings_for(tmp_path, mother_system_ids="251,250")) as client:
        downloads = _fake_autopilots(client.app.state.services.link, monkeypatch)
        listed = client.get("/mothers")
        assert listed.status_code == 200
        assert listed.json() == {
            "mothers": [
                {"system_id": 251, "heard": False, "stale": True},
                {"system_id": 250, "heard": False, "stale": True},
            ]
        }
        first = client.get("/mother/route").json()
        other = client.get("/mothers/250/route").json()
        assert first["system_id"] == 251 and other["system_id"] == 250
        assert first["length_m"] == pytest.approx(ROUTES[251].length_m, abs=0.5)
        assert other["length_m"] == pytest.approx(ROUTES[250].length_m, abs=0.5)
        assert other["speed_m_s"] == pytest.approx(140.0)
        assert downloads == [251, 250]
        unknown = client.get("/mothers/9/route")
        assert unknown.status_code == 404 and "system 9 is not a mother" in unknown.json()["error"]
        assert unknown.json()["detail"]["kind"] == "unknown_mother"


def test_without_a_link_a_mothers_route_is_503(tmp_path):
    with client_for(settings_for(tmp_path, mother_system_ids="250,251")) as client:
        answer = client.get("/mothers/251/route")
        assert answer.status_code == 503 and "no MAVLink link is configured" in answer.json()["error"]
