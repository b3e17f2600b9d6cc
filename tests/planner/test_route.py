import math

import pytest

from planner.path import Path, Pose, Segment
from planner.route import RouteError, locate_on_route, mother_position_at, route_ahead, sample_route

# East 1000 m, then a left quarter circle of 500 m radius (centre (1000, 500)), then north 1000 m.
ROUTE = Path(Pose(0.0, 0.0, 0.0), (Segment.line(1000.0), Segment.arc(500.0, math.pi / 2), Segment.line(1000.0)))


def test_samples_are_passed_at_the_mothers_speed():
    samples = sample_route(ROUTE, 150.0, 100.0)
    assert samples.arc_length_m[-1] == pytest.approx(ROUTE.length_m)
    assert samples.times_s == pytest.approx(samples.arc_length_m / 150.0)
    east, north = mother_position_at(ROUTE, 150.0, [1000.0 / 150.0])
    assert (east[0], north[0]) == pytest.approx((1000.0, 0.0))


def test_locate_on_line_and_arc():
    on_line = locate_on_route(ROUTE, 400.0, 30.0)
    assert (on_line.along_track_m, on_line.cross_track_m, on_line.segment_index) == (
        pytest.approx(400.0),
        pytest.approx(30.0),
        0,
    )
    # A point 100 m outside the arc, 45 degrees into it (angle -45 deg about its centre), right of track.
    east, north = 1000.0 + 600.0 * math.cos(-math.pi / 4), 500.0 + 600.0 * math.sin(-math.pi / 4)
    on_arc = locate_on_route(ROUTE, east, north)
    assert on_arc.segment_index == 1
    assert on_arc.along_track_m == pytest.approx(1000.0 + 500.0 * math.pi / 4, abs=1e-6)
    assert on_arc.cross_track_m == pytest.approx(-100.0, abs=1e-6)
    assert on_arc.distance_m == pytest.approx(100.0, abs=1e-6)


def test_heading_tells_the_legs_of_a_self_crossing_route_apart():
    # East 5 km, a left 270 degree turn of radius 2 km (centre (5000, 2000)) ending at (3000, 2000) heading
    # south, then south 5 km: the route crosses itself at (3000, 0), first heading east, then south.
    route = Path(Pose(0.0, 0.0, 0.0), (Segment.line(5000.0), Segment.arc(2000.0, 1.5 * math.pi), Segment.line(5000.0)))
    second_pass_m = 5000.0 + 2000.0 * 1.5 * math.pi + 2000.0
    assert locate_on_route(route, 3000.0, 10.0, 0.0).along_track_m == pytest.approx(3000.0)
    assert locate_on_route(route, 3010.0, 0.0, -math.pi / 2).along_track_m == pytest.approx(second_pass_m)
    with pytest.raises(RouteError, match="against its route"):
        locate_on_route(Path(Pose(0, 0, 0), (Segment.line(1000.0),)), 500.0, 0.0, math.pi)


def test_on_an_arc_the_nearest_admissible_point_can_be_at_the_heading_band_edge():
    # A left half circle (radius 1 km, centre (0, 1000)) from (0, 0) heading east to (0, 2000) heading west.
    # An aircraft at the circle's centre-right, flying north-west (135 deg), only matches route points with
    # a heading in [75, 195] deg: the nearest of them is where the route heads 75 deg.
    route = Path(Pose(0.0, 0.0, 0.0), (Segment.arc(1000.0, math.pi),))
    position = locate_on_route(route, 1500.0, 300.0, math.radians(135.0))
    assert position.along_track_m == pytest.approx(1000.0 * math.radians(75.0), abs=1e-6)


def test_route_ahead_cuts_inside_an_arc_and_refuses_past_the_end():
    ahead = route_ahead(ROUTE, 1000.0 + 500.0 * math.pi / 4)
    assert ahead.start.east_m == pytest.approx(1000.0 + 500.0 * math.sin(math.pi / 4))
    assert ahead.start.north_m == pytest.approx(500.0 - 500.0 * math.cos(math.pi / 4))
    assert ahead.start.heading_rad == pytest.approx(math.pi / 4)
    assert ahead.length_m == pytest.approx(ROUTE.length_m - 1000.0 - 500.0 * math.pi / 4)
    assert ahead.end.distance_to_m(ROUTE.end) < 1e-9
    assert route_ahead(ROUTE, -5.0).length_m == pytest.approx(ROUTE.length_m)
    with pytest.raises(RouteError, match="past the route's end"):
        route_ahead(ROUTE, ROUTE.length_m + 1.0)
