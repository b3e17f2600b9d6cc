"""The contract between the ground side's mission encoding (links/) and the simulator's flying.

A planner path (line, full circle, line, right arc, line: the shapes homotopies 1 and 2 produce) is
encoded by links.mission_encoding in each profile, then flown by the simulator's own navigator from
the path's start pose. Stated tolerances: `arc` and `loiter` profiles stay within 2 m of the path and
reach its end within 0.5 s of length / speed (timing is what a rendezvous needs); `waypoints`
(densified, 1 m chord tolerance) within 5 m and 1 % of the time.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from links.geodesy import LocalFrame
from links.mission_encoding import EncodingOptions, encode_path
from planner.path import Path, Pose, Segment
from sim import mission_items as mi
from sim.aircraft import ROLE_UAV, Aircraft
from sim.guidance import GuidanceTuning
from sim.kinematics import KinematicState, VehicleLimits
from sim.navigator import Navigator
from tests.sim.helpers import ORIGIN

PLANNER_RADIUS_M = 300.0
SPEED_M_S = 20.0
DT_S = 0.1

PATH = Path(
    Pose(0.0, 0.0, 0.0),
    (
        Segment.line(1500.0),
        Segment.arc(PLANNER_RADIUS_M, 2 * math.pi),  # a full loop to the left (homotopy 2)
        Segment.line(1000.0),
        Segment.arc(400.0, -math.pi / 2),  # a right quarter turn
        Segment.line(800.0),
    ),
)


def as_sim_items(encoded_items) -> tuple[mi.MissionItem, ...]:
    return tuple(
        mi.MissionItem(
            seq,
            item.frame,
            item.command,
            1 if seq == 0 else 0,
            item.autocontinue,
            item.param1,
            item.param2,
            item.param3,
            item.param4,
            item.x,
            item.y,
            item.z,
        )
        for seq, item in enumerate(encoded_items)
    )


@pytest.mark.parametrize(
    "profile, distance_tolerance_m, time_tolerance_s",
    [
        ("arc", 2.0, 0.5),
        ("loiter", 2.0, 0.5),
        ("waypoints", 5.0, 0.01 * PATH.length_m / SPEED_M_S),
    ],
)
def test_encoded_path_is_flown_on_the_path_and_on_time(profile, distance_tolerance_m, time_tolerance_s):
    frame = LocalFrame(ORIGIN)
    encoded = encode_path(PATH, frame, EncodingOptions(profile=profile, speed_m_s=SPEED_M_S, altitude_m=100.0))
    items = as_sim_items(encoded.items)
    limits = VehicleLimits(0.95 * PLANNER_RADIUS_M)
    navigator = Navigator(ORIGIN, limits, GuidanceTuning(), PLANNER_RADIUS_M)
    aircraft = Aircraft(1, ROLE_UAV, KinematicState(0.0, 0.0, 0.0, 15.0, 100.0), limits, navigator)
    navigator.replace_mission(items)
    # After its last item the vehicle holds course: compare against the path plus that straight extension.
    samples = Path(PATH.start, PATH.segments + (Segment.line(100.0),)).sample_every(1.0)
    path_points = np.column_stack([samples.east_m, samples.north_m])
    worst_m, t = 0.0, 0.0
    while not navigator.finished and t < 2 * PATH.length_m / SPEED_M_S:
        aircraft.step(DT_S, t)
        t += DT_S
        position = np.array([aircraft.state.east_m, aircraft.state.north_m])
        worst_m = max(worst_m, float(np.min(np.linalg.norm(path_points - position, axis=1))))
    assert navigator.finished
    assert aircraft.state.speed_m_s == SPEED_M_S  # from the encoded DO_CHANGE_SPEED
    assert worst_m < distance_tolerance_m
    # The last waypoint is reached on passing it: within one step of the true crossing time.
    assert t == pytest.approx(PATH.length_m / SPEED_M_S, abs=time_tolerance_s + DT_S)
