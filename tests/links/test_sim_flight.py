"""Every profile, uploaded to the simulator and flown: the aircraft follows the planned path.

This checks that our encoding means to an autopilot what we mean by it (arc angle sign, loiter centre
and direction, densified arcs), not only that the items arrive.
"""

import math
import time

import numpy as np
import pytest

from links.connection import ConnectionSettings, MavlinkConnection
from links.geodesy import GeodeticPoint, LocalFrame
from links.mission_encoding import PROFILES, EncodingOptions, encode_path
from links.mission_upload import UploadOptions, upload_missions
from links.telemetry import TelemetryRegistry
from planner.path import Path, Pose, Segment
from tests.links.path_fixtures import distance_to_path_m
from tests.links.sim_fixtures import ORIGIN, running_simulator

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(120)]

FRAME = LocalFrame(GeodeticPoint(ORIGIN["lat_deg"], ORIGIN["lon_deg"], ORIGIN["alt_m"]))
SPEEDUP = 50.0
# UAV 1 starts at (0, 0) heading 45 deg compass (= 45 deg math) at 100 m/s. The path starts 12 km ahead on
# that course, as a plan starts at the UAV's predicted pose: a right quarter turn, a line, a left full
# circle (a homotopy-2 loop), a line.
START = Pose(12000.0 * math.cos(math.pi / 4), 12000.0 * math.sin(math.pi / 4), math.pi / 4)
PATH = Path(
    START,
    (
        Segment.line(2000.0),
        Segment.arc(2500.0, -math.pi / 2),
        Segment.line(3000.0),
        Segment.arc(2500.0, 2 * math.pi),
        Segment.line(3000.0),
    ),
)
# Largest distance from the path once on it: guidance settling at arc entries (the simulated UAV turns
# at most on 0.95 R) and, for densified profiles, the corner fillets the navigator flies.
TOLERANCE_M = {"arc": 10.0, "loiter": 15.0, "waypoints": 20.0}  # measured: 2.1, 5.1, 5.9 m


@pytest.mark.parametrize("profile", PROFILES)
def test_uploaded_profile_is_flown_along_the_path(profile):
    items = encode_path(PATH, FRAME, EncodingOptions(profile=profile, speed_m_s=100.0, chord_tolerance_m=5.0)).items
    flight_s = PATH.length_m / 100.0
    with running_simulator(1, speedup=SPEEDUP) as process:
        port = process.addresses()[0].port
        with MavlinkConnection(ConnectionSettings((f"udpout:127.0.0.1:{port}",))) as connection:
            registry = TelemetryRegistry().attach(connection)
            result = upload_missions(connection, {1: items}, UploadOptions())[1]
            assert result.ok, result.reason
            east, north = [], []
            deadline = time.monotonic() + (flight_s + 200.0) / SPEEDUP + 10.0
            while time.monotonic() < deadline:
                snapshot = process.snapshot(1)
                east.append(snapshot.state.east_m)
                north.append(snapshot.state.north_m)
                if snapshot.mission_finished:
                    break
                time.sleep(0.02)
            assert snapshot.mission_finished
            time.sleep(0.5)
            progress = registry.get(1).mission
        # Mission progress as telemetry reports it: the last item reached, out of all of them.
        assert progress.last_reached_seq == len(items) - 1
        assert progress.total_items in (None, len(items))
    east, north = np.array(east), np.array(north)
    # Samples from the start point on (before it the UAV is still on its way in, on the same line)...
    along_start = (east - START.east_m) * math.cos(START.heading_rad) + (north - START.north_m) * math.sin(
        START.heading_rad
    )
    # ...and up to the end point (after the last item the UAV holds its course, beyond the path).
    end = PATH.end
    past_end = (east - end.east_m) * math.cos(end.heading_rad) + (north - end.north_m) * math.sin(end.heading_rad)
    on_path = (along_start >= 0) & (np.arange(len(east)) >= int(np.argmax(along_start >= 0))) & (past_end <= 0)
    distances = distance_to_path_m(east[on_path], north[on_path], PATH)
    assert len(distances) > 100
    assert np.max(distances) < TOLERANCE_M[profile]
    # It went all the way round the full circle: samples near the circle in every 30 degree sector.
    circle_pose = PATH.segment_start_poses()[3]
    centre_east = circle_pose.east_m - 2500.0 * math.sin(circle_pose.heading_rad)
    centre_north = circle_pose.north_m + 2500.0 * math.cos(circle_pose.heading_rad)
    near_circle = np.abs(np.hypot(east - centre_east, north - centre_north) - 2500.0) < TOLERANCE_M[profile]
    sectors = np.floor(np.degrees(np.arctan2(north - centre_north, east - centre_east)[near_circle]) % 360 / 30)
    assert set(sectors.astype(int)) == set(range(12))
    # And it finished near the path's end.
    assert math.hypot(east[-1] - PATH.end.east_m, north[-1] - PATH.end.north_m) < 600.0
