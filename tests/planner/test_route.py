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


# The 270 degree arcs of 30 km radius as examples/swarm10_maneuvering.json gives them (to the micrometre).
_ARC_270_M = 141_371.669412


def _lanes_route(middle_line_m: float = 60_000.0) -> Path:
    """examples/swarm10_maneuvering.json's mother route: from (100, 0) km north 80 km, a left 270 degree turn of
    30 km radius (centre (70, 80) km) to (70, 50) km heading east, east middle_line_m, a right 270 degree turn
    (centre (40 km + middle_line_m, 20 km)), then north 100 km. With the 60 km of the example the last line runs on
    x = 100 km from y = 20 to 120 km, on top of the first (y 0 to 80 km); with more it is that much farther east."""
    return Path(
        Pose(100_000.0, 0.0, math.pi / 2),
        (
            Segment.line(80_000.0),
            Segment(1.0 / 30_000.0, _ARC_270_M),
            Segment.line(middle_line_m),
            Segment(-1.0 / 30_000.0, _ARC_270_M),
            Segment.line(100_000.0),
        ),
    )


# Where the last line of _lanes_route starts, along the route.
_LAST_LINE_START_M = 80_000.0 + _ARC_270_M + 60_000.0 + _ARC_270_M


@pytest.mark.parametrize("north_m", [20_500.0, 35_000.0, 50_000.0, 64_321.0, 79_500.0])
@pytest.mark.parametrize("last_line_offset_m", [-0.01, 0.0, 0.01])
def test_on_overlapping_legs_the_earlier_pass_is_chosen(north_m, last_line_offset_m):
    # The last line lies on the first, to the micrometre of the example's arc lengths, or (offset) to the centimetre
    # a route decoded from a mission keeps of degE7 rounding: which one is nearer is noise. The mother flies the
    # route from its start, so she reaches the first pass first.
    route = _lanes_route(60_000.0 + last_line_offset_m)
    assert route.segment_start_poses()[4].east_m == pytest.approx(100_000.0 + last_line_offset_m, abs=1e-5)
    for cross_m in (-3.0, -0.1, -1e-6, 0.0, 1e-6, 0.1, 3.0):
        for heading_noise_rad in (-0.01, 0.0, 0.01):
            position = locate_on_route(route, 100_000.0 + cross_m, north_m, math.pi / 2 + heading_noise_rad)
            assert position.segment_index == 0, (cross_m, heading_noise_rad)
            assert position.along_track_m == pytest.approx(north_m, abs=1e-6)
            assert position.cross_track_m == pytest.approx(-cross_m, abs=1e-3)  # east of a northbound leg: right


def test_legs_apart_by_more_than_the_tie_tolerance_are_chosen_by_distance():
    # Middle line 2 m longer: the last line runs on x = 100002 m, 2 m east of the first. Half-way plus 0.2 m east,
    # the last line is nearer (0.8 vs 1.2 m), and 2 m apart the legs are told apart by distance.
    apart = _lanes_route(60_002.0)
    on_last = locate_on_route(apart, 100_001.2, 50_000.0, math.pi / 2)
    assert on_last.segment_index == 4
    assert on_last.along_track_m == pytest.approx(_LAST_LINE_START_M + 2.0 + 30_000.0, abs=1e-3)
    # 0.5 m apart (within ROUTE_TIE_TOLERANCE_M) the legs are one to a position's eye: the earlier pass.
    close = _lanes_route(60_000.5)
    assert locate_on_route(close, 100_000.4, 50_000.0, math.pi / 2).segment_index == 0
    assert locate_on_route(close, 100_000.4, 50_000.0, math.pi / 2, tie_tolerance_m=0.0).segment_index == 4


def test_a_lapped_circle_places_the_aircraft_on_its_first_lap():
    # Two left laps of a 1 km circle (centre (0, 1000)): every point is passed twice, exactly.
    route = Path(Pose(0.0, 0.0, 0.0), (Segment.arc(1000.0, 4 * math.pi),))
    position = locate_on_route(route, 1010.0, 1000.0, math.pi / 2)
    assert position.along_track_m == pytest.approx(1000.0 * math.pi / 2, abs=1e-6)


def test_the_tie_rule_does_not_pull_a_position_back_along_one_pass():
    # 100 m outside ROUTE's arc, 0.001 rad into it: the nearest point is 0.5 m into the arc. The line's end, 0.5 m
    # before it on the same pass, is within a metre of that distance, but it is no other pass of the route.
    angle_rad = -math.pi / 2 + 0.001
    east, north = 1000.0 + 600.0 * math.cos(angle_rad), 500.0 + 600.0 * math.sin(angle_rad)
    position = locate_on_route(ROUTE, east, north, 0.001)
    assert position.along_track_m == pytest.approx(1000.0 + 0.5, abs=1e-6)
    assert position.distance_m == pytest.approx(100.0, abs=1e-6)


def test_an_along_track_range_restricts_the_candidates():
    route = _lanes_route()
    last = locate_on_route(route, 100_000.0, 50_000.0, math.pi / 2, along_track_range_m=(_LAST_LINE_START_M, 1e9))
    assert (last.segment_index, last.along_track_m) == (4, pytest.approx(_LAST_LINE_START_M + 30_000.0, abs=1e-3))
    first = locate_on_route(route, 100_000.0, 50_000.0, math.pi / 2, along_track_range_m=(0.0, 80_000.0))
    assert (first.segment_index, first.along_track_m) == (0, pytest.approx(50_000.0, abs=1e-6))
    # A range that cuts a leg: the nearest point in it is its end, 10 km short of the aircraft.
    short = locate_on_route(route, 100_000.0, 50_000.0, math.pi / 2, along_track_range_m=(30_000.0, 40_000.0))
    assert (short.along_track_m, short.distance_m) == (pytest.approx(40_000.0), pytest.approx(10_000.0))


def test_a_range_without_an_admissible_point_falls_back_to_the_whole_route():
    # The first arc's second half heads south to east: nothing in it heads within 60 degrees of north.
    route = _lanes_route()
    quarter_m = 30_000.0 * math.pi / 2
    position = locate_on_route(
        route,
        100_000.0,
        50_000.0,
        math.pi / 2,
        along_track_range_m=(80_000.0 + 2 * quarter_m, 80_000.0 + 3 * quarter_m),
    )
    assert (position.segment_index, position.along_track_m) == (0, pytest.approx(50_000.0, abs=1e-6))
    # Past the route's end too.
    beyond = locate_on_route(route, 100_000.0, 50_000.0, math.pi / 2, along_track_range_m=(1e7, 2e7))
    assert beyond.segment_index == 0


@pytest.mark.parametrize("bad", [(10.0, 5.0), (math.nan, 5.0), (0.0, math.inf), (-math.inf, 1.0)])
def test_a_bad_along_track_range_is_refused(bad):
    with pytest.raises(RouteError, match="along_track_range_m"):
        locate_on_route(ROUTE, 400.0, 30.0, along_track_range_m=bad)


def test_a_bad_tie_tolerance_is_refused():
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(RouteError, match="tie_tolerance_m"):
            locate_on_route(ROUTE, 400.0, 30.0, tie_tolerance_m=bad)
