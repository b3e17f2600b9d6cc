"""MAVSDK (the native mavsdk 4.x binding, an independent C++ MAVLink implementation) as the ground station."""

from __future__ import annotations

import contextlib
import math
import time

import pytest

from sim.aircraft import MODE_AUTO, MODE_LOITER
from sim.lossy_link import LossSettings
from tests.sim.helpers import lines_arcs_loiter_mission, wait_until

pytestmark = pytest.mark.sitl
mavsdk = pytest.importorskip("mavsdk")
from mavsdk.plugins.mission_raw import MissionItem, MissionRaw  # noqa: E402

FIELDS = (
    "seq",
    "frame",
    "command",
    "current",
    "autocontinue",
    "param1",
    "param2",
    "param3",
    "param4",
    "x",
    "y",
    "z",
    "mission_type",
)


@contextlib.contextmanager
def mavsdk_ground_station(port: int):
    instance = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION))
    try:
        assert instance.add_any_connection(f"udpout://127.0.0.1:{port}") == mavsdk.ConnectionResult.SUCCESS
        system = instance.first_autopilot(10.0)
        assert system is not None, "MAVSDK did not discover the simulated autopilot"
        yield system
    finally:
        instance.destroy()


def to_mavsdk(items):
    return [MissionItem(*(getattr(item, name) for name in FIELDS)) for item in items]


def assert_same_items(downloaded, uploaded):
    assert len(downloaded) == len(uploaded)
    for got, sent in zip(downloaded, uploaded, strict=True):
        for name in FIELDS:
            assert getattr(got, name) == pytest.approx(getattr(sent, name), rel=0, abs=0), (sent.seq, name)


def test_mission_raw_upload_download_lines_arcs_loiter_then_clear(start_sim):
    sim = start_sim(speedup=5.0, port_per_vehicle_base=0)
    items = lines_arcs_loiter_mission()
    with mavsdk_ground_station(sim.port_of(1)) as system:
        assert system.get_system_id() == 1
        mission_raw = MissionRaw(system)
        mission_raw.upload_mission(to_mavsdk(items))
        assert_same_items(mission_raw.download_mission(), items)
        assert wait_until(lambda: sim.snapshot(1).mission_count == len(items))
        assert wait_until(lambda: sim.snapshot(1).current_seq >= 1)  # it flies it
        mission_raw.set_current_mission_item(4)
        assert wait_until(lambda: sim.snapshot(1).current_seq == 4)
        mission_raw.pause_mission()  # ArduPilot-type: MAVSDK switches to LOITER
        assert wait_until(lambda: sim.snapshot(1).mode == MODE_LOITER)
        mission_raw.start_mission()  # and back to AUTO
        assert wait_until(lambda: sim.snapshot(1).mode == MODE_AUTO and sim.snapshot(1).current_seq == 4)
        # MAVSDK "clears" an ArduPilot-type vehicle by uploading a single zeroed item: harmless here.
        mission_raw.clear_mission()
        assert wait_until(lambda: sim.snapshot(1).mission_count <= 1 and sim.snapshot(1).mission_finished)
        heading = sim.snapshot(1).state.heading_rad
        time.sleep(0.3)
        assert sim.snapshot(1).state.heading_rad == pytest.approx(heading, abs=1e-9)  # holds course
        assert sim.is_running()


def test_mission_raw_download_of_the_mother_route(start_sim):
    sim = start_sim(port_per_vehicle_base=0)
    with mavsdk_ground_station(sim.port_of(sim.mother_system_id)) as system:
        downloaded = MissionRaw(system).download_mission()
    assert [item.command for item in downloaded] == [178, 16, 16, 36, 16]
    assert downloaded[3].param1 == pytest.approx(-90.0, abs=1e-3)  # a left quarter turn, compass sense
    assert math.isclose(downloaded[1].z, 100.0)


@pytest.mark.slow
def test_mission_raw_upload_through_20_percent_loss(start_sim):
    sim = start_sim(port_per_vehicle_base=0, loss=LossSettings(drop_fraction=0.2, seed=3))
    items = lines_arcs_loiter_mission()
    with mavsdk_ground_station(sim.port_of(1)) as system:
        mission_raw = MissionRaw(system)
        uploaded = False
        for _attempt in range(3):  # MAVSDK itself may give up on a transfer; a GCS would try again
            try:
                mission_raw.upload_mission(to_mavsdk(items))
                uploaded = True
                break
            except Exception:
                assert sim.snapshot(1).mission_count in (0, len(items))  # never half replaced
        assert uploaded
        for _attempt in range(3):
            try:
                downloaded = mission_raw.download_mission()
                break
            except Exception:
                downloaded = None
        assert downloaded is not None
        assert_same_items(downloaded, items)
