"""The mother's route as the service reads it: ArduPilot's home item is skipped when configured, a mission
that is not a route and a mother that does not answer are the service's errors, and the route is cached."""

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
