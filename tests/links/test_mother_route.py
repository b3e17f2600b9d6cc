"""The mother's route: placing a position on it (closed forms) and downloading it from the simulator."""

import math

import pytest

from links.connection import ConnectionSettings, MavlinkConnection
from links.geodesy import GeodeticPoint, LocalFrame
from links.mission_protocol import MissionClient
from links.mother_route import download_mother_route, locate_mother
from links.telemetry import RoleConfig, TelemetryRegistry
from planner.path import Path, Pose, Segment
from tests.links.path_fixtures import distance_to_path_m
from tests.links.sim_fixtures import MOTHER_SYSTEM_ID, ORIGIN, running_simulator, swarm_scenario


@pytest.mark.sitl
@pytest.mark.timeout(60)
def test_download_from_simulator_matches_its_route_and_finds_the_mother():
    frame = LocalFrame(GeodeticPoint(ORIGIN["lat_deg"], ORIGIN["lon_deg"], ORIGIN["alt_m"]))
    with running_simulator(2, speedup=5.0) as process:
        port = process.addresses()[0].port
        with MavlinkConnection(ConnectionSettings((f"udpout:127.0.0.1:{port}",))) as connection:
            registry = TelemetryRegistry(RoleConfig(MOTHER_SYSTEM_ID)).attach(connection)
            assert registry.wait_for_pose([MOTHER_SYSTEM_ID], 5.0)
            route = download_mother_route(MissionClient(connection, MOTHER_SYSTEM_ID), frame)
            mother = locate_mother(route, registry, frame)
    scenario_route = swarm_scenario(2)["mother"]["route"]
    assert route.system_id == MOTHER_SYSTEM_ID and route.item_count > 0
    assert route.corner_count == 0 and route.speed_m_s == pytest.approx(150.0)
    expected_length = sum(segment["length_m"] for segment in scenario_route["segments"])
    assert route.path.length_m == pytest.approx(expected_length, abs=0.05)
    start = scenario_route["start"]
    assert route.path.start.distance_to_m(Pose(start["east_m"], start["north_m"], 0.0)) < 0.01
    samples = route.path.sample_every(500.0)
    truth = Path(
        Pose(-20000.0, -10000.0, 0.0), (Segment.line(30000.0), Segment.arc(4000.0, math.pi / 2), Segment.line(40000.0))
    )
    assert max(distance_to_path_m(samples.east_m, samples.north_m, truth)) < 0.01
    # She started at the route's start at 150 m/s: along-track = 150 m/s x her vehicle time.
    assert mother.position.along_track_m == pytest.approx(150.0 * mother.pose_time_boot_s, abs=20.0)
    assert abs(mother.position.cross_track_m) < 5.0
    assert mother.remaining.length_m == pytest.approx(route.path.length_m - mother.position.along_track_m, abs=1e-6)
