"""Arcs joined with no straight between them, flown by the simulator against the exact geometry.

A planner path of the shapes the recovery paths take (a 2 km turn straight into a 10.5 km arc the other way,
then a 2 km turn back, a loop, a line) is encoded as the service does (`arc` profile: NAV_ARC_WAYPOINTs) and
flown by the navigator and the kinematics at the simulator's 0.1 s step. At every step the aircraft is set
against where the path puts it at that time: the pose at arc length speed * t, in closed form
(planner.path.advance_pose: circles and lines). Legs end where they end (sim.navigator), so the error stays
at rounding and the degE7 positions (about a centimetre); switching legs at the first step past each junction
flew 1.8 m off and fell about 2 m behind per change of curvature.
"""

from __future__ import annotations

import math

import pytest

from links.geodesy import GeodeticPoint, LocalFrame
from links.mission_encoding import EncodingOptions, encode_path
from planner.path import Path, Pose, Segment, advance_pose
from sim.aircraft import ROLE_UAV, Aircraft
from sim.guidance import GuidanceTuning
from sim.kinematics import KinematicState, VehicleLimits
from sim.navigator import Navigator
from tests.sim.test_encoded_paths import as_sim_items

TURN_RADIUS_M = 2000.0
SPEED_M_S = 100.0
STEP_S = 0.1
LEAD_M = 2000.0  # the aircraft starts this far before the path, on its line, as an uploaded UAV does
ORIGIN = GeodeticPoint(2.125, 0.449, 0.0)  # the two-mother example's
# Arc to arc with no straight between, both ways round, of 2 km and 10.5 km radius; a full loop; a line.
PATH = Path(
    Pose(3000.0, -4000.0, 0.7),
    (
        Segment.arc(TURN_RADIUS_M, -1.1),
        Segment.arc(10_500.0, 0.9),
        Segment.arc(TURN_RADIUS_M, 0.8),
        Segment.arc(10_500.0, -0.4),
        Segment.arc(TURN_RADIUS_M, 2.0 * math.pi + 0.3),
        Segment.line(4000.0),
    ),
)


def planned_position(distance_m: float) -> tuple[float, float]:
    """Where the path is distance_m along it (beyond its end: on along its last heading)."""
    pose = PATH.start
    for segment in PATH.segments:
        if distance_m <= segment.length_m:
            at = advance_pose(pose, segment, distance_m)
            return at.east_m, at.north_m
        pose = advance_pose(pose, segment)
        distance_m -= segment.length_m
    end = PATH.end
    return end.east_m + distance_m * math.cos(end.heading_rad), end.north_m + distance_m * math.sin(end.heading_rad)


@pytest.mark.timeout(30)
def test_arcs_joined_without_a_straight_are_flown_on_the_exact_path_and_on_time():
    frame = LocalFrame(ORIGIN)
    encoded = encode_path(PATH, frame, EncodingOptions(speed_m_s=SPEED_M_S, altitude_m=100.0))
    limits = VehicleLimits(0.95 * TURN_RADIUS_M)  # the simulator's turn_radius_fraction
    navigator = Navigator(ORIGIN, limits, GuidanceTuning(), TURN_RADIUS_M)
    start = PATH.start
    aircraft = Aircraft(
        1,
        ROLE_UAV,
        KinematicState(
            start.east_m - LEAD_M * math.cos(start.heading_rad),
            start.north_m - LEAD_M * math.sin(start.heading_rad),
            start.heading_rad,
            SPEED_M_S,
            100.0,
        ),
        limits,
        navigator,
    )
    navigator.replace_mission(as_sim_items(encoded.items))
    # Two seconds beyond the path's end: after its last item the aircraft holds its course, on the line.
    steps = round((LEAD_M + PATH.length_m) / SPEED_M_S / STEP_S) + 20
    worst_m = 0.0
    for index in range(steps):
        aircraft.step(STEP_S, index * STEP_S)
        flown_m = (index + 1) * STEP_S * SPEED_M_S - LEAD_M
        if flown_m >= 0.0:
            east_m, north_m = planned_position(flown_m)
            worst_m = max(worst_m, math.hypot(aircraft.state.east_m - east_m, aircraft.state.north_m - north_m))
    assert navigator.finished
    # Against the exact circles and line, in space and time: a few centimetres, the items' degE7 rounding.
    assert worst_m < 0.1, worst_m
