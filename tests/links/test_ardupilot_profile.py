"""The ArduPlane upload guidance against the simulator's ArduPilot mission storage (sim mission_storage="ardupilot").

The `loiter` profile with a leading home item, loiter radii on a 10 m step and start item 1 verifies,
starts and is flown along the planned path. Without the home item the vehicle's own home overwrites
item 0 (the speed change): the read-back catches it, and a vehicle started anyway flies the wrong speed.
Without the radius step the read-back fails on the stored radius; with start item 0 set-current never confirms.
"""

import math
import time

import numpy as np
import pytest

from links.connection import ConnectionSettings, MavlinkConnection
from links.geodesy import GeodeticPoint, LocalFrame
from links.mission_encoding import EncodingOptions, encode_path
from links.mission_upload import UploadOptions, UploadStep, upload_missions
from planner.path import Path, Pose, Segment
from sim.config import SimConfig
from sim.scenario import parse_scenario
from sim.simulator import SimulatorProcess
from tests.links.path_fixtures import distance_to_path_m
from tests.links.sim_fixtures import MOTHER_SYSTEM_ID, ORIGIN, swarm_scenario

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(120)]

FRAME = LocalFrame(GeodeticPoint(ORIGIN["lat_deg"], ORIGIN["lon_deg"], ORIGIN["alt_m"]))
SPEEDUP = 50.0
SCENARIO_SPEED_M_S = 100.0  # the UAVs' cruise speed before any mission (swarm_scenario)
PLANNED_SPEED_M_S = 80.0  # differs from the cruise speed, so a lost DO_CHANGE_SPEED shows
# UAV 1 starts at (0, 0) heading 45 deg at 100 m/s; the path starts 12 km ahead on that course: a right
# quarter turn, a line, a left full circle of 2504 m (ArduPlane stores 2500: above 255 m radii are kept
# in 10 m steps), a line.
CIRCLE_RADIUS_M = 2504.0
START = Pose(12000.0 * math.cos(math.pi / 4), 12000.0 * math.sin(math.pi / 4), math.pi / 4)
PATH = Path(
    START,
    (
        Segment.line(2000.0),
        Segment.arc(2500.0, -math.pi / 2),
        Segment.line(3000.0),
        Segment.arc(CIRCLE_RADIUS_M, 2 * math.pi),
        Segment.line(3000.0),
    ),
)
# Guidance settling at arc entries, as tests/links/test_sim_flight.py allows for the loiter profile (15 m),
# plus the stored circle's 4 m smaller radius: tangent at the entry, so up to 8 m inside the planned one.
TOLERANCE_M = 15.0 + 2 * (CIRCLE_RADIUS_M - 2500.0)

ARDUPLANE_ENCODING = EncodingOptions(
    profile="loiter", speed_m_s=PLANNED_SPEED_M_S, leading_home_item=True, loiter_radius_step_m=10.0
)
ARDUPLANE_UPLOAD = UploadOptions(leading_home_item=True, loiter_radius_step_m=10.0, start_item=1)


def ardupilot_simulator():
    config = SimConfig(
        parse_scenario(swarm_scenario(1)),
        link_urls=("udpin:127.0.0.1:0",),
        mother_system_id=MOTHER_SYSTEM_ID,
        speedup=SPEEDUP,
        start_utc_s=1_700_000_000.0,
        mission_storage="ardupilot",
    )
    return SimulatorProcess(config)


def upload(process, items, options):
    port = process.addresses()[0].port
    with MavlinkConnection(ConnectionSettings((f"udpout:127.0.0.1:{port}",))) as connection:
        return upload_missions(connection, {1: items}, options)[1]


def fly_until_finished(process, flight_s: float):
    east, north, speeds = [], [], []
    deadline = time.monotonic() + (flight_s + 200.0) / SPEEDUP + 10.0
    snapshot = process.snapshot(1)
    while time.monotonic() < deadline and not snapshot.mission_finished:
        snapshot = process.snapshot(1)
        east.append(snapshot.state.east_m)
        north.append(snapshot.state.north_m)
        speeds.append(snapshot.state.speed_m_s)
        time.sleep(0.02)
    assert snapshot.mission_finished
    return np.array(east), np.array(north), np.array(speeds)


@pytest.mark.slow
def test_arduplane_guidance_verifies_starts_and_flies_the_path():
    items = encode_path(PATH, FRAME, ARDUPLANE_ENCODING).items
    with ardupilot_simulator() as process:
        result = upload(process, items, ARDUPLANE_UPLOAD)
        assert result.ok, result.reason
        assert result.step == UploadStep.DONE and result.verified and result.started
        east, north, speeds = fly_until_finished(process, PATH.length_m / PLANNED_SPEED_M_S + 150.0)
    # Samples from the start point to the end point (before it the UAV flies in on the same line; after the
    # last item it holds its course).
    along_start = (east - START.east_m) * math.cos(START.heading_rad) + (north - START.north_m) * math.sin(
        START.heading_rad
    )
    end = PATH.end
    past_end = (east - end.east_m) * math.cos(end.heading_rad) + (north - end.north_m) * math.sin(end.heading_rad)
    on_path = (np.arange(len(east)) >= int(np.argmax(along_start >= 0))) & (past_end <= 0)
    distances = distance_to_path_m(east[on_path], north[on_path], PATH)
    assert len(distances) > 100
    print(f"largest distance from the planned path: {np.max(distances):.1f} m")
    assert np.max(distances) < TOLERANCE_M
    assert np.all(speeds[on_path] == pytest.approx(PLANNED_SPEED_M_S))  # the DO_CHANGE_SPEED was flown
    # All the way round the circle: samples near it in every 30 degree sector.
    circle_pose = PATH.segment_start_poses()[3]
    centre_east = circle_pose.east_m - CIRCLE_RADIUS_M * math.sin(circle_pose.heading_rad)
    centre_north = circle_pose.north_m + CIRCLE_RADIUS_M * math.cos(circle_pose.heading_rad)
    near_circle = np.abs(np.hypot(east - centre_east, north - centre_north) - CIRCLE_RADIUS_M) < TOLERANCE_M
    sectors = np.floor(np.degrees(np.arctan2(north - centre_north, east - centre_east)[near_circle]) % 360 / 30)
    assert set(sectors.astype(int)) == set(range(12))
    assert math.hypot(east[-1] - end.east_m, north[-1] - end.north_m) < 600.0


def test_without_the_home_item_the_read_back_fails_on_item_0():
    items = encode_path(
        PATH, FRAME, EncodingOptions(profile="loiter", speed_m_s=PLANNED_SPEED_M_S, loiter_radius_step_m=10.0)
    ).items
    with ardupilot_simulator() as process:
        result = upload(process, items, UploadOptions(loiter_radius_step_m=10.0))
    assert not result.ok and result.step == UploadStep.VERIFY
    assert "item 0" in result.reason, result.reason
    assert not result.started


def test_without_the_radius_step_the_read_back_fails_on_the_loiter_radius():
    items = encode_path(
        PATH, FRAME, EncodingOptions(profile="loiter", speed_m_s=PLANNED_SPEED_M_S, leading_home_item=True)
    ).items
    with ardupilot_simulator() as process:
        result = upload(process, items, UploadOptions(leading_home_item=True, start_item=1))
    assert not result.ok and result.step == UploadStep.VERIFY, result.reason
    loiter_seq = next(index for index, item in enumerate(items) if item.command == 18)
    assert f"item {loiter_seq}" in result.reason, result.reason


@pytest.mark.slow
def test_without_the_home_item_a_vehicle_started_anyway_loses_the_speed_change():
    items = encode_path(
        PATH, FRAME, EncodingOptions(profile="loiter", speed_m_s=PLANNED_SPEED_M_S, loiter_radius_step_m=10.0)
    ).items
    with ardupilot_simulator() as process:
        result = upload(process, items, UploadOptions(verify=False, loiter_radius_step_m=10.0, start_item=1))
        assert result.ok and result.started, result.reason
        # Item 0 (the DO_CHANGE_SPEED) now holds home and is never flown; the vehicle keeps its cruise speed.
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and process.snapshot(1).current_seq < 2:
            time.sleep(0.02)
        snapshot = process.snapshot(1)
    assert snapshot.current_seq >= 2
    assert snapshot.state.speed_m_s == pytest.approx(SCENARIO_SPEED_M_S)  # planned: PLANNED_SPEED_M_S


def test_with_a_home_item_start_item_0_means_the_first_item_after_home():
    # ArduPilot makes item 1 current for MISSION_SET_CURRENT 0 (item 0 is home) and confirms 1; links asks
    # for 1 itself when a home item leads, so the default start_item=0 works against ArduPilot too.
    items = encode_path(PATH, FRAME, ARDUPLANE_ENCODING).items
    with ardupilot_simulator() as process:
        result = upload(process, items, UploadOptions(leading_home_item=True, loiter_radius_step_m=10.0, start_item=0))
    assert result.ok and result.verified and result.started, result.reason
