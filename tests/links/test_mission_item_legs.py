"""Which stretch of a decoded route each mission item flies (DecodedMission.item_legs), against the geometry the
encoders are known to give: the simulator's route_to_mission (the mother's mission) and the `loiter` profile."""

import math

import pytest

from links.geodesy import GeodeticPoint, LocalFrame
from links.mission_encoding import EncodingOptions, decode_mission, encode_path, leg_of_item
from links.mission_items import MAV_CMD_NAV_WAYPOINT, MissionItem
from planner.path import Path, Pose, Segment
from sim.route_mission import route_to_mission

ORIGIN = GeodeticPoint(0.0, 0.0, 0.0)
FRAME = LocalFrame(ORIGIN)
# degE7 rounds a point by up to 1.1 cm a side; a leg's ends move by that, and the sums along the route add up.
ROUNDING_M = 0.1

LINE_1_M, ARC_M, LINE_2_M, LINE_3_M = 80_000.0, 141_371.669412, 60_000.0, 100_000.0
# examples/swarm10_maneuvering.json's mother route (the planner's tests/planner/test_route.py has it too).
LANES = Path(
    Pose(100_000.0, 0.0, math.pi / 2),
    (
        Segment.line(LINE_1_M),
        Segment(1.0 / 30_000.0, ARC_M),
        Segment.line(LINE_2_M),
        Segment(-1.0 / 30_000.0, ARC_M),
        Segment.line(LINE_3_M),
    ),
)
# route_to_mission: item 0 DO_CHANGE_SPEED, item 1 the start, then one item per line and per arc piece of at most
# 180 degrees (each 270 degree arc: two of 135). Item seq -> (start, end) along the route.
LANES_LEGS_M = {
    2: (0.0, LINE_1_M),
    3: (LINE_1_M, LINE_1_M + ARC_M / 2),
    4: (LINE_1_M + ARC_M / 2, LINE_1_M + ARC_M),
    5: (LINE_1_M + ARC_M, LINE_1_M + ARC_M + LINE_2_M),
    6: (LINE_1_M + ARC_M + LINE_2_M, LINE_1_M + 1.5 * ARC_M + LINE_2_M),
    7: (LINE_1_M + 1.5 * ARC_M + LINE_2_M, LINE_1_M + 2 * ARC_M + LINE_2_M),
    8: (LINE_1_M + 2 * ARC_M + LINE_2_M, LANES.length_m),
}


def _links_items(sim_items) -> list[MissionItem]:
    return [
        MissionItem(
            item.command, item.frame, item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z
        )
        for item in sim_items
    ]


def _legs_m(decoded) -> dict[int, tuple[float, float]]:
    return {leg.seq: (leg.start_m, leg.end_m) for leg in decoded.item_legs}


def test_the_mothers_mission_items_map_to_their_legs():
    items = _links_items(route_to_mission(LANES, 150.0, 100.0, ORIGIN))
    assert len(items) == 9
    decoded = decode_mission(items, FRAME)
    legs = _legs_m(decoded)
    assert sorted(legs) == sorted(LANES_LEGS_M)
    for seq, (start_m, end_m) in LANES_LEGS_M.items():
        assert legs[seq] == (pytest.approx(start_m, abs=ROUNDING_M), pytest.approx(end_m, abs=ROUNDING_M)), seq
    # They tile the decoded path exactly: no gap, no overlap, from 0 to its end.
    ordered = list(decoded.item_legs)
    assert ordered[0].start_m == 0.0 and ordered[-1].end_m == pytest.approx(decoded.path.length_m, abs=1e-9)
    assert all(before.end_m == after.start_m for before, after in zip(ordered, ordered[1:], strict=False))


def test_ardupilot_home_in_item_0_shifts_every_seq_by_one():
    # ArduPilot stores its home in item 0 (far from the route) and the route after it: skip_items=1, and the seqs
    # stay the mission's own, as MISSION_CURRENT counts them.
    route_items = _links_items(route_to_mission(LANES, 150.0, 100.0, ORIGIN))
    home = MissionItem(MAV_CMD_NAV_WAYPOINT, x=route_items[1].x + 50_000_000, y=route_items[1].y)
    decoded = decode_mission([home, *route_items], FRAME, skip_items=1)
    legs = _legs_m(decoded)
    assert sorted(legs) == [seq + 1 for seq in sorted(LANES_LEGS_M)]
    for seq, (start_m, end_m) in LANES_LEGS_M.items():
        assert legs[seq + 1] == (pytest.approx(start_m, abs=ROUNDING_M), pytest.approx(end_m, abs=ROUNDING_M))


def test_items_without_a_leg_have_none():
    decoded = decode_mission(_links_items(route_to_mission(LANES, 150.0, 100.0, ORIGIN)), FRAME)
    for seq in (None, -1, 0, 1, 9, 10_000):  # no seq, out of range, the speed change, the start, past the end
        assert leg_of_item(decoded.item_legs, seq) is None
    assert leg_of_item(decoded.item_legs, 8) == decoded.item_legs[-1]


def test_a_loiter_item_flies_its_whole_circles():
    radius_m = 2500.0
    path = Path(Pose(0.0, 0.0, 0.3), (Segment.line(3000.0), Segment.arc(radius_m, -4 * math.pi), Segment.line(2000.0)))
    encoded = encode_path(path, FRAME, EncodingOptions(profile="loiter", speed_m_s=20.0))
    # 0 speed, 1 start, 2 the line's end, 3 two loiter turns, 4 the last line's end.
    legs = _legs_m(decode_mission(encoded.items, FRAME))
    circles_m = 4 * math.pi * radius_m
    expected = {2: (0.0, 3000.0), 3: (3000.0, 3000.0 + circles_m), 4: (3000.0 + circles_m, path.length_m)}
    assert sorted(legs) == sorted(expected)
    for seq, (start_m, end_m) in expected.items():
        assert legs[seq] == (pytest.approx(start_m, abs=ROUNDING_M), pytest.approx(end_m, abs=ROUNDING_M))
