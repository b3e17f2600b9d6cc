"""The mother's route as the service reads it: ArduPilot's home item is skipped when configured, a mission
that is not a route and a mother that does not answer are the service's errors, the route is cached, and with
source auto a mission that cannot be read or is no route gives way to her route predicted from her track,
saying why."""

import math

import pytest

import gcs.services.fleet_link as fleet_link
from gcs.services.fleet_link import MissionTransferError, VehicleLink
from gcs.services.mother_route import MotherRouteService, RouteUnavailableError
from links.geodesy import GeodeticPoint, LocalFrame
from links.mission_encoding import EncodingOptions, encode_path
from links.mission_protocol import MissionProtocolError
from planner.path import Path, Pose, Segment
from tests.gcs.service_helpers import settings_for

FRAME = LocalFrame(GeodeticPoint(45.0, 7.0, 0.0))
ROUTE = Path(
    Pose(10000.0, 0.0, math.pi / 2), (Segment.line(30000.0), Segment.arc(8000.0, math.pi / 2), Segment.line(20000.0))
)


def _home_then_route():
    # A waypoint near (0, 0), 10 km from the route's start: where an ArduPilot mother keeps her home.
    home = next(
        item for item in encode_path(Path(Pose(0.0, 0.0, 0.0), (Segment.line(1.0),)), FRAME).items if item.command == 16
    )
    route_items = encode_path(ROUTE, FRAME, EncodingOptions(speed_m_s=150.0)).items
    return (home, *route_items)


@pytest.fixture
def mother_link(tmp_path, monkeypatch):
    """A VehicleLink whose MAVLink exchange alone is replaced: a mother (250) holding `downloads` missions,
    one per download, or raising the MissionProtocolError found there."""
    downloads = []

    class MotherClient:
        def __init__(self, connection, system_id, *args, **kwargs):
            assert system_id == 250
            self.system_id = system_id

        def download(self):
            answer = downloads.pop(0)
            if isinstance(answer, Exception):
                raise answer
            return answer

    link = VehicleLink(settings_for(tmp_path, mother_system_id=250))
    monkeypatch.setattr(link, "require_connection", lambda: object())
    monkeypatch.setattr(fleet_link, "MissionClient", MotherClient)
    link.downloads = downloads
    return link


def test_with_skip_items_the_home_is_not_part_of_the_route(mother_link):
    mother_link.downloads.append(_home_then_route())
    route = MotherRouteService(mother_link, skip_items=1).route(FRAME)
    assert route.path.start.distance_to_m(ROUTE.start) < 0.01
    assert route.path.length_m == pytest.approx(ROUTE.length_m, abs=0.1)
    assert route.speed_m_s == pytest.approx(150.0)
    assert route.system_id == 250 and route.item_count == len(_home_then_route())


def test_without_it_the_home_becomes_a_spurious_first_leg(mother_link):
    mother_link.downloads.append(_home_then_route())
    route = MotherRouteService(mother_link, skip_items=0).route(FRAME)
    assert route.path.start.distance_to_m(Pose(0.0, 0.0, 0.0)) < 2.0
    assert route.path.length_m > ROUTE.length_m + 9000.0


def test_the_route_is_cached_until_refreshed(mother_link):
    mother_link.downloads.extend([_home_then_route(), _home_then_route()[1:]])
    service = MotherRouteService(mother_link, skip_items=1)
    first = service.route(FRAME)
    assert service.route(FRAME) is first
    refreshed = service.route(FRAME, refresh=True)
    assert refreshed.item_count == first.item_count - 1 and not mother_link.downloads


def test_a_mission_that_is_no_route_and_a_silent_mother_are_the_services_errors(mother_link):
    mother_link.downloads.extend([(), MissionProtocolError(250, "download", "no MISSION_COUNT after 5 retries")])
    service = MotherRouteService(mother_link)
    with pytest.raises(RouteUnavailableError, match="mother 250's mission is not a route of lines and arcs"):
        service.route(FRAME)
    with pytest.raises(MissionTransferError, match="vehicle 250: download: no MISSION_COUNT"):
        service.route(FRAME)


class _StraightTrack:
    """The recorder's view of a mother heard flying north at 150 m/s from (10 km, 0) for the last 60 s."""

    def __init__(self, now_utc_s: float):
        self.now_utc_s = now_utc_s

    def vehicle_now_utc_s(self, system_id):
        return self.now_utc_s if system_id == 250 else None

    def track(self, system_id, since_utc_s=0.0):
        samples = []
        for step in range(61):
            utc_s = self.now_utc_s - 60.0 + step
            lat_deg, lon_deg, _ = FRAME.to_geodetic(10000.0, 150.0 * step)
            samples.append(type("Sample", (), {"utc_s": utc_s, "lat_deg": lat_deg, "lon_deg": lon_deg})())
        return [s for s in samples if s.utc_s >= since_utc_s]


@pytest.mark.parametrize(
    "answer, why",
    [
        (MissionProtocolError(250, "download", "no MISSION_COUNT after 5 retries"), "no MISSION_COUNT"),
        ((), "not a route of lines and arcs"),
    ],
)
def test_auto_falls_back_to_her_predicted_route_when_her_mission_fails_and_says_why(mother_link, answer, why):
    mother_link.downloads.append(answer)
    mother_link.recorder = _StraightTrack(now_utc_s=1_700_000_060.0)
    route = MotherRouteService(mother_link, source="auto", prediction_horizon_s=600.0).planning_route(FRAME)
    assert route.source == "predicted"
    assert why in route.note and "straight" in route.note
    # Her line north from where she was last heard, at her speed, for the horizon.
    assert route.path.start.east_m == pytest.approx(10000.0, abs=1.0)
    assert route.path.start.north_m == pytest.approx(9000.0, abs=1.0)
    assert route.speed_m_s == pytest.approx(150.0, rel=1e-3)
    end = route.path.end
    assert (end.east_m, end.north_m) == pytest.approx((10000.0, 9000.0 + 150.0 * 600.0), abs=5.0)


def test_source_mission_does_not_fall_back(mother_link):
    mother_link.downloads.append(MissionProtocolError(250, "download", "no MISSION_COUNT after 5 retries"))
    mother_link.recorder = _StraightTrack(now_utc_s=1_700_000_060.0)
    with pytest.raises(MissionTransferError, match="no MISSION_COUNT"):
        MotherRouteService(mother_link, source="mission").planning_route(FRAME)


def test_auto_with_no_track_either_says_both_reasons(mother_link):
    mother_link.downloads.append(MissionProtocolError(250, "download", "no MISSION_COUNT after 5 retries"))
    mother_link.recorder = type("Silent", (), {"vehicle_now_utc_s": lambda self, sid: None})()
    with pytest.raises(RouteUnavailableError, match="no MISSION_COUNT.*and her route cannot be predicted: no track"):
        MotherRouteService(mother_link, source="auto").planning_route(FRAME)
