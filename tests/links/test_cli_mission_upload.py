"""`recovery mission` and `recovery upload` end to end: a plan file in, items / an upload to the simulator out."""

import json
import math

import pytest

from gcs.cli import main
from links.geodesy import GeodeticPoint, LocalFrame
from links.mavlink_dialect import get_mavwp
from links.mission_encoding import decode_mission
from links.mission_files import read_qgc_plan_text
from links.mission_items import MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_NAV_ARC_WAYPOINT, MissionItem
from tests.links.path_fixtures import distance_to_path_m
from tests.links.sim_fixtures import ORIGIN, running_simulator
from tests.links.udp_helpers import FakeVehicle, free_udp_port

FRAME = LocalFrame(GeodeticPoint(ORIGIN["lat_deg"], ORIGIN["lon_deg"], ORIGIN["alt_m"]))


def _plan(tmp_path, uav_ids=(1, 2, 3)):
    """A plan in the format `recovery plan` writes (only the fields these commands read)."""
    uavs = []
    for uav_id in uav_ids:
        uavs.append(
            {
                "id": uav_id,
                "recovered": True,
                "recovery_time_s": 200.0,
                "path": {
                    "start": {"east_m": 5000.0 * (uav_id - 1), "north_m": 0.0, "heading_deg": 45.0},
                    "length_m": 20000.0 + math.pi * 1000.0,
                    "homotopy": "1",
                    "segments": [
                        {"kind": "line", "length_m": 10000.0},
                        {"kind": "arc", "length_m": math.pi * 2000.0, "radius_m": 2000.0, "turn": "right"},
                        {"kind": "line", "length_m": 10000.0},
                    ],
                },
            }
        )
    uavs.append({"id": 9, "recovered": False, "path": None})
    file = tmp_path / "plan.json"
    file.write_text(json.dumps({"uavs": uavs, "origin": ORIGIN, "uav": {"speed_m_s": 100.0}}))
    return file


def test_mission_json_is_the_planned_path(tmp_path, capsys):
    assert main(["mission", str(_plan(tmp_path)), "--uav", "2"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert document["profile"] == "arc" and document["length_change_m"] == 0.0
    items = [MissionItem(i["command"], i["frame"], *i["params"], i["x"], i["y"], i["z"]) for i in document["items"]]
    assert items[0].command == MAV_CMD_DO_CHANGE_SPEED and items[0].param2 == 100.0
    assert [i.command for i in items].count(MAV_CMD_NAV_ARC_WAYPOINT) == 1  # a half circle: one 180 deg piece
    decoded = decode_mission(items, FRAME).path
    samples = decoded.sample_every(100.0)
    # The half circle to the right of a 45 deg (compass) line ends 4 km across, heading 225 deg.
    assert decoded.length_m == pytest.approx(20000.0 + math.pi * 2000.0, abs=0.05)
    assert max(distance_to_path_m(samples.east_m, samples.north_m, decoded)) < 1e-6
    assert math.degrees(decoded.end.heading_rad) % 360 == pytest.approx((90 - 225) % 360, abs=0.01)


def test_mission_speed_type_ground_speed_sets_it_at_the_start_waypoint(tmp_path, capsys):
    assert main(["mission", str(_plan(tmp_path)), "--uav", "2", "--speed-type", "ground_speed"]) == 0
    items = json.loads(capsys.readouterr().out)["items"]
    assert [item["command"] for item in items[:2]] == [16, MAV_CMD_DO_CHANGE_SPEED]
    assert items[1]["params"][:2] == [1.0, 100.0]  # param1 1: a ground speed


@pytest.mark.parametrize("file_format", ["plan", "wpl"])
def test_mission_files_load(tmp_path, file_format):
    output = tmp_path / f"mission.{file_format}"
    assert (
        main(
            [
                "mission",
                str(_plan(tmp_path)),
                "--uav",
                "1",
                "--profile",
                "waypoints",
                "--format",
                file_format,
                "-o",
                str(output),
            ]
        )
        == 0
    )
    if file_format == "wpl":
        loader = get_mavwp().MAVWPLoader()
        assert loader.load(str(output)) > 20
    else:
        assert len(read_qgc_plan_text(output.read_text())) > 20


def test_mission_errors_are_user_errors(tmp_path, capsys):
    assert main(["mission", str(_plan(tmp_path)), "--uav", "9"]) == 2
    assert "no path" in capsys.readouterr().err
    assert main(["mission", str(_plan(tmp_path)), "--uav", "5"]) == 2


@pytest.mark.sitl
@pytest.mark.timeout(90)
def test_upload_prints_a_table_and_json_and_fails_only_the_missing_vehicle(tmp_path, capsys):
    plan = _plan(tmp_path, uav_ids=(1, 2, 3, 4))
    with running_simulator(3) as process:
        port = process.addresses()[0].port
        code = main(
            [
                "upload",
                str(plan),
                "--connect",
                f"udpout:127.0.0.1:{port}",
                "--response-timeout-s",
                "0.5",
                "--retries",
                "2",
                "--json",
                str(tmp_path / "results.json"),
            ]
        )
        snapshots = {sid: process.snapshot(sid) for sid in (1, 2, 3)}
    assert code == 1
    table = capsys.readouterr().out
    assert table.splitlines()[0].split()[:3] == ["sysid", "uav", "result"]
    results = {r["system_id"]: r for r in json.loads((tmp_path / "results.json").read_text())["results"]}
    assert [results[sid]["ok"] for sid in (1, 2, 3, 4)] == [True, True, True, False]
    assert "FAILED" in table and "no answer to MISSION_COUNT" in results[4]["reason"]
    assert all(snapshots[sid].mission_count == results[sid]["items"] for sid in (1, 2, 3))


@pytest.mark.sitl
@pytest.mark.timeout(60)
def test_upload_with_home_item_verifies_against_a_vehicle_that_keeps_its_home_in_item_0(tmp_path):
    port = free_udp_port()
    with FakeVehicle(port, 1, home_in_item_0=(47.1, 8.2, 612.0)) as vehicle:
        code = main(
            [
                "upload",
                str(_plan(tmp_path, uav_ids=(1,))),
                "--uav",
                "1",
                "--connect",
                f"udpin:127.0.0.1:{port}",
                "--home-item",
                "--no-start",
                "--response-timeout-s",
                "0.5",
                "--retries",
                "2",
                "--json",
                str(tmp_path / "results.json"),
            ]
        )
    result = json.loads((tmp_path / "results.json").read_text())["results"][0]
    assert code == 0 and result["ok"] and result["verified"], result["reason"]
    assert vehicle.items[0].x == round(47.1 * 1e7)


def test_upload_requires_signing_when_a_passphrase_is_set_unless_told_not_to(monkeypatch):
    import argparse

    from gcs.commands.upload import _connection_settings

    args = argparse.Namespace(connect=["udpin:127.0.0.1:14999"], gcs_system_id=None, require_signing=False)
    monkeypatch.delenv("RECOVERY_SIGNING_PASSPHRASE", raising=False)
    monkeypatch.delenv("RECOVERY_REQUIRE_SIGNING", raising=False)
    assert _connection_settings(args).signing_required is False
    monkeypatch.setenv("RECOVERY_SIGNING_PASSPHRASE", "correct horse")
    assert _connection_settings(args).signing_required is True
    monkeypatch.setenv("RECOVERY_REQUIRE_SIGNING", "false")
    assert _connection_settings(args).signing_required is False
