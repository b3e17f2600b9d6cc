"""The mother's route as the service reads it: ArduPilot's home item is skipped when configured."""

import math

import pytest

from gcs.services.mother_route import MotherRouteService
from links.geodesy import GeodeticPoint, LocalFrame
from links.mission_encoding import EncodingOptions, encode_path
from planner.path import Path, Pose, Segment

FRAME = LocalFrame(GeodeticPoint(45.0, 7.0, 0.0))
ROUTE = Path(Pose(10000.0, 0.0, math.pi / 2), (Segment.line(30000.0), Segment.arc(8000.0, math.pi / 2),
                                                Segment.line(20000.0)))


class _Link:
    """Stands in for the MAVLink side: a mother whose mission holds an ArduPilot-style home in item 0."""

    mother_system_id = 250

    def __init__(self, items):
        self._items = items

    def download_mission(self, system_id):
        assert system_id == 250
        return self._items


def _home_then_route():
    # A waypoint near (0, 0), 10 km from the route's start: where an ArduPilot mother keeps her home.
    home = next(item for item in encode_path(Path(Pose(0.0, 0.0, 0.0), (Segment.line(1.0),)), FRAME).items
                if item.command == 16)
    route_items = encode_path(ROUTE, FRAME, EncodingOptions(speed_m_s=150.0)).items
    return (home, *route_items)


def test_with_skip_items_the_home_is_not_part_of_the_route():
    route = MotherRouteService(_Link(_home_then_route()), skip_items=1).route(FRAME)
    assert route.path.start.distance_to_m(ROUTE.start) < 0.01
    assert route.path.length_m == pytest.approx(ROUTE.length_m, abs=0.1)
    assert route.speed_m_s == pytest.approx(150.0)


def test_without_it_the_home_becomes_a_spurious_first_leg():
    route = MotherRouteService(_Link(_home_then_route()), skip_items=0).route(FRAME)
    assert route.path.start.distance_to_m(Pose(0.0, 0.0, 0.0)) < 2.0
    assert route.path.length_m > ROUTE.length_m + 9000.0
