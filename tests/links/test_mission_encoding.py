"""Planner paths -> mission items -> paths, for every profile, against the original geometry."""

import math

import numpy as np
import pytest

from links.geodesy import GeodeticPoint, LocalFrame
from links.mission_encoding import (
    CORNER_TOLERANCE_RAD,
    EncodingError,
    EncodingOptions,
    canonical_segments,
    decode_mission,
    encode_path,
)
from links.mission_items import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_DO_FOLLOW,
    MAV_CMD_NAV_ARC_WAYPOINT,
    MAV_CMD_NAV_LOITER_TURNS,
    MAV_CMD_NAV_WAYPOINT,
    SPEED_TYPE_AIRSPEED,
    SPEED_TYPE_GROUNDSPEED,
    MissionItem,
)
from planner.path import Path, Pose, Segment
from tests.links.path_fixtures import distance_to_path_m, random_path

FRAME = LocalFrame(GeodeticPoint(47.3977, 8.5456, 488.0))
ONE_CM = 0.01


def _max_distance_between(path_a: Path, path_b: Path, spacing_m: float = 40.0) -> float:
    """Symmetric: farthest sample of either path from the other path."""
    a = path_a.sample_every(spacing_m)
    b = path_b.sample_every(spacing_m)
    return max(
        float(np.max(distance_to_path_m(a.east_m, a.north_m, path_b))),
        float(np.max(distance_to_path_m(b.east_m, b.north_m, path_a))),
    )


def _random_paths(seed: int, count: int):
    rng = np.random.default_rng(seed)
    return [random_path(rng) for _ in range(count)]


@pytest.mark.parametrize("path", _random_paths(11, 12))
def test_arc_profile_round_trip_within_one_centimetre(path):
    encoded = encode_path(path, FRAME, EncodingOptions(profile="arc", speed_m_s=100.0))
    decoded = decode_mission(encoded.items, FRAME)
    assert decoded.corner_count == 0
    assert decoded.speed_m_s == pytest.approx(100.0)
    assert _max_distance_between(path, decoded.path) < ONE_CM
    assert decoded.path.end.distance_to_m(path.end) < ONE_CM
    # The end heading comes from the last leg's rounded end points: good to about 1.5 cm over its chord.
    last_chord_m = path.segment_start_poses()[-2].distance_to_m(path.end)
    heading_error = abs(math.remainder(decoded.path.end.heading_rad - path.end.heading_rad, 2 * math.pi))
    assert heading_error < 1.5 * ONE_CM / last_chord_m
    # Arc length from a rounded chord: each piece's length may move by ~pi/2 times the chord's rounding.
    pieces = sum(1 for item in encoded.items if item.command == MAV_CMD_NAV_ARC_WAYPOINT)
    assert abs(decoded.path.length_m - path.length_m) < ONE_CM * (1 + 1.6 * pieces)
    assert encoded.length_change_m == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("profile", ["loiter", "waypoints"])
@pytest.mark.parametrize("path", _random_paths(12, 6))
def test_densifying_profiles_stay_within_chord_tolerance_and_report_length(profile, path):
    tolerance_m = 2.0
    encoded = encode_path(path, FRAME, EncodingOptions(profile=profile, chord_tolerance_m=tolerance_m))
    decoded = decode_mission(encoded.items, FRAME)
    distance = _max_distance_between(path, decoded.path)
    assert distance < tolerance_m + ONE_CM
    # The polyline cuts inside each arc by the full tolerance, so the bound is reached, not loose.
    assert distance > 0.5 * tolerance_m
    # Every waypoint lies on the original path.
    vertices = decoded.path.segment_start_poses()
    assert np.max(distance_to_path_m([p.east_m for p in vertices], [p.north_m for p in vertices], path)) < ONE_CM
    assert decoded.path.length_m == pytest.approx(path.length_m + encoded.length_change_m, abs=3 * ONE_CM)
    assert encoded.length_change_m < 0


def test_loiter_profile_turns_whole_circles_into_loiter_turns():
    radius_m = 2500.0
    path = Path(Pose(0.0, 0.0, 0.3), (Segment.line(3000.0), Segment.arc(radius_m, -4 * math.pi), Segment.line(2000.0)))
    encoded = encode_path(path, FRAME, EncodingOptions(profile="loiter"))
    commands = [item.command for item in encoded.items]
    assert commands == [MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LOITER_TURNS, MAV_CMD_NAV_WAYPOINT]
    loiter = encoded.items[2]
    assert loiter.param1 == 2.0
    assert loiter.param3 == pytest.approx(radius_m)  # right turn = clockwise = positive radius
    # The centre is one radius to the right of the tangent point (heading 0.3 rad CCW from east).
    east, north, _ = FRAME.to_local(loiter.lat_deg, loiter.lon_deg)
    tangent = path.segment_start_poses()[1]
    assert east == pytest.approx(tangent.east_m + radius_m * math.sin(0.3), abs=ONE_CM)
    assert north == pytest.approx(tangent.north_m - radius_m * math.cos(0.3), abs=ONE_CM)
    decoded = decode_mission(encoded.items, FRAME)
    assert _max_distance_between(path, decoded.path) < ONE_CM
    assert decoded.path.length_m == pytest.approx(path.length_m, abs=2 * ONE_CM)
    assert encoded.length_change_m == pytest.approx(0.0, abs=1e-6)


def test_arc_profile_items_follow_the_spec():
    # A left quarter turn of 1 km radius from heading north: 90 deg counter-clockwise -> param1 = -90,
    # exit point 1 km west and 1 km north of the start.
    path = Path(Pose(0.0, 0.0, math.pi / 2), (Segment.arc(1000.0, math.pi / 2),))
    encoded = encode_path(path, FRAME, EncodingOptions(speed_m_s=30.0))
    speed, start, arc = encoded.items
    assert (speed.command, speed.param2) == (MAV_CMD_DO_CHANGE_SPEED, 30.0)
    assert start.command == MAV_CMD_NAV_WAYPOINT
    assert arc.command == MAV_CMD_NAV_ARC_WAYPOINT and arc.param1 == pytest.approx(-90.0)
    east, north, _ = FRAME.to_local(arc.lat_deg, arc.lon_deg)
    assert (east, north) == (pytest.approx(-1000.0, abs=ONE_CM), pytest.approx(1000.0, abs=ONE_CM))


def test_arcs_of_359_degrees_or_more_are_split():
    path = Path(Pose(0.0, 0.0, 0.0), (Segment.arc(2000.0, math.radians(359.5)),))
    encoded = encode_path(path, FRAME, EncodingOptions(max_arc_piece_deg=358.0))
    angles = [item.param1 for item in encoded.items if item.command == MAV_CMD_NAV_ARC_WAYPOINT]
    assert len(angles) == 2 and sum(angles) == pytest.approx(-359.5) and max(map(abs, angles)) < 359
    assert all(
        abs(a) <= 180
        for a in (i.param1 for i in encode_path(path, FRAME).items if i.command == MAV_CMD_NAV_ARC_WAYPOINT)
    )


def test_chord_tolerance_sets_the_number_of_waypoints():
    # Sagitta R(1 - cos(phi/2)) = tol -> phi = 2 acos(1 - tol/R); a half circle of R = 1000 m at 1 m.
    path = Path(Pose(0.0, 0.0, 0.0), (Segment.arc(1000.0, math.pi),))
    encoded = encode_path(path, FRAME, EncodingOptions(profile="waypoints", chord_tolerance_m=1.0))
    expected_pieces = math.ceil(math.pi / (2 * math.acos(1 - 1.0 / 1000.0)))
    assert len(encoded.items) == 1 + expected_pieces
    chord = 2 * 1000.0 * math.sin(math.pi / expected_pieces / 2)
    assert encoded.length_change_m == pytest.approx(expected_pieces * chord - 1000.0 * math.pi, abs=1e-9)


def test_home_placeholder_and_skipped_items():
    path = Path(Pose(100.0, 50.0, 1.0), (Segment.line(500.0), Segment.arc(800.0, 1.0)))
    encoded = encode_path(path, FRAME, EncodingOptions(leading_home_item=True, speed_m_s=20.0))
    assert encoded.items[0].command == MAV_CMD_NAV_WAYPOINT and encoded.items[1].command == MAV_CMD_DO_CHANGE_SPEED
    assert _max_distance_between(path, decode_mission(encoded.items, FRAME).path) < ONE_CM
    # ArduPilot replaces item 0 with its real home, far away: skip it.
    moved = (
        MissionItem(MAV_CMD_NAV_WAYPOINT, x=encoded.items[0].x + 100_000, y=encoded.items[0].y),
        *encoded.items[1:],
    )
    assert _max_distance_between(path, decode_mission(moved, FRAME, skip_items=1).path) < ONE_CM


def test_plain_waypoint_corners_are_counted():
    items = [
        MissionItem(MAV_CMD_NAV_WAYPOINT, x=473977000 + dx, y=85456000 + dy)
        for dx, dy in [(0, 0), (10000, 0), (10000, 10000)]
    ]
    decoded = decode_mission(items, FRAME)
    assert decoded.corner_count == 1
    turns = [s.turn_rad for s in decoded.path.segments if abs(s.turn_rad) > CORNER_TOLERANCE_RAD]
    assert len(turns) == 1 and turns[0] < 0  # north then east: a right turn


def test_errors_are_typed_and_actionable():
    with pytest.raises(EncodingError, match="profile"):
        EncodingOptions(profile="spline")
    with pytest.raises(EncodingError, match="needs a waypoint before"):
        decode_mission([MissionItem(MAV_CMD_NAV_ARC_WAYPOINT, param1=90.0, x=473977000, y=85456000)], FRAME)
    with pytest.raises(EncodingError, match="navigation command 21"):
        decode_mission([MissionItem(21)], FRAME)
    with pytest.raises(EncodingError, match="fewer than two"):
        decode_mission([MissionItem(MAV_CMD_NAV_WAYPOINT, x=473977000, y=85456000)], FRAME)


def test_canonical_segments_merge_split_arcs():
    path = Path(Pose(0, 0, 0), (Segment.arc(100, 1.0), Segment.arc(100, 1.0), Segment.line(0.0), Segment.line(5)))
    merged = canonical_segments(path)
    assert len(merged) == 2 and merged[0].turn_rad == pytest.approx(2.0)


def test_loiter_radius_step_rounds_the_radius_and_reports_the_length_change():
    # ArduPlane stores loiter radii above 255 m in 10 m steps: 2346 m becomes 2350 m.
    path = Path(Pose(0.0, 0.0, 0.0), (Segment.line(1000.0), Segment.arc(2346.0, 2 * 2 * math.pi), Segment.line(500.0)))
    encoded = encode_path(path, FRAME, EncodingOptions(profile="loiter", loiter_radius_step_m=10.0))
    loiter = next(item for item in encoded.items if item.command == MAV_CMD_NAV_LOITER_TURNS)
    assert loiter.param3 == pytest.approx(-2350.0)
    assert encoded.length_change_m == pytest.approx(2 * 2 * math.pi * 4.0)
    decoded = decode_mission(encoded.items, FRAME)
    assert decoded.path.length_m == pytest.approx(path.length_m + encoded.length_change_m, abs=2 * ONE_CM)
    assert decoded.path.end.distance_to_m(path.end) < ONE_CM


def test_loiters_too_large_for_the_radius_storage_are_flown_as_waypoints():
    # 255 steps of 10 m: a 3 km homotopy-2 loop cannot be a LOITER_TURNS on ArduPlane; a 2.5 km one can.
    for radius_m, loiters in ((3000.0, False), (2500.0, True)):
        path = Path(
            Pose(0.0, 0.0, 0.0), (Segment.line(1000.0), Segment.arc(radius_m, 2 * math.pi), Segment.line(500.0))
        )
        encoded = encode_path(path, FRAME, EncodingOptions(profile="loiter", loiter_radius_step_m=10.0))
        commands = {item.command for item in encoded.items}
        assert (MAV_CMD_NAV_LOITER_TURNS in commands) == loiters
        decoded = decode_mission(encoded.items, FRAME)
        assert decoded.path.end.distance_to_m(path.end) < ONE_CM
        assert decoded.path.length_m == pytest.approx(path.length_m + encoded.length_change_m, abs=0.05)


def test_speed_is_an_airspeed_by_default_and_decodes_from_either_type():
    # ArduPlane takes speed type 1 (ground speed) as a minimum ground speed only, so the planned speed
    # is sent as airspeed (0), the cruise target of both ArduPlane and PX4.
    path = Path(Pose(0.0, 0.0, 0.0), (Segment.line(1000.0),))
    default = encode_path(path, FRAME, EncodingOptions(speed_m_s=25.0)).items[0]
    assert (default.command, default.param1, default.param2) == (MAV_CMD_DO_CHANGE_SPEED, SPEED_TYPE_AIRSPEED, 25.0)
    ground = encode_path(path, FRAME, EncodingOptions(speed_m_s=25.0, speed_type=SPEED_TYPE_GROUNDSPEED)).items
    # A ground speed follows the start waypoint: it takes effect where the path starts.
    assert [item.command for item in ground[:2]] == [MAV_CMD_NAV_WAYPOINT, MAV_CMD_DO_CHANGE_SPEED]
    assert (ground[1].param1, ground[1].param2) == (SPEED_TYPE_GROUNDSPEED, 25.0)
    with_home = EncodingOptions(
        speed_m_s=25.0, speed_type=SPEED_TYPE_GROUNDSPEED, leading_home_item=True, mother_system_id=7
    )
    commands = [item.command for item in encode_path(path, FRAME, with_home).items]
    assert commands == [
        MAV_CMD_NAV_WAYPOINT,
        MAV_CMD_DO_FOLLOW,
        MAV_CMD_NAV_WAYPOINT,
        MAV_CMD_DO_CHANGE_SPEED,
        MAV_CMD_NAV_WAYPOINT,
    ]
    for items in (encode_path(path, FRAME, EncodingOptions(speed_m_s=25.0)).items, ground):
        assert decode_mission(items, FRAME).speed_m_s == pytest.approx(25.0)
    with pytest.raises(EncodingError, match="speed_type"):
        EncodingOptions(speed_m_s=25.0, speed_type=2)


def test_a_decoded_route_reads_without_its_rounding_turns():
    from links.mission_encoding import CORNER_RADIUS_M, without_rounding_turns
    from planner.path import Path, Pose, Segment

    rounding = Segment.arc(CORNER_RADIUS_M, 2e-7)  # what degE7 rounding leaves where legs meet
    corner = Segment.arc(CORNER_RADIUS_M, 0.5)  # a real waypoint corner
    path = Path(
        Pose(0.0, 0.0, 0.0),
        (Segment.line(1000.0), rounding, Segment.line(500.0), corner, Segment.line(200.0), Segment.arc(3000.0, 1e-3)),
    )
    shown = without_rounding_turns(path)
    assert shown.segments == (
        Segment.line(1000.0),
        Segment.line(500.0),
        corner,
        Segment.line(200.0),
        Segment.arc(3000.0, 1e-3),
    )
    assert shown.end.distance_to_m(path.end) < 0.02
