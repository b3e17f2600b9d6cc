"""The DO_FOLLOW item naming a UAV's mother aircraft: encoded where documented, ignored by path decoding, kept
by the QGC .plan and WPL 110 files (and pymavlink's own WPL loader), and checked against pymavlink's dialect."""

from __future__ import annotations

import json

import numpy as np
import pytest

from links.geodesy import GeodeticPoint, LocalFrame
from links.mavlink_dialect import get_dialect, get_mavwp
from links.mission_encoding import (
    PROFILES,
    EncodingError,
    EncodingOptions,
    count_items,
    decode_mission,
    encode_path,
)
from links.mission_files import read_qgc_plan_text, read_wpl_text, write_qgc_plan_text, write_wpl_text
from links.mission_items import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_DO_FOLLOW,
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_MISSION,
    MissionItem,
    same_on_the_wire,
)
from tests.links.path_fixtures import random_path

FRAME = LocalFrame(GeodeticPoint(-35.3632, 149.1652, 584.0))


def _path():
    return random_path(np.random.default_rng(11), segment_count=6)


def test_do_follow_is_mavlinks_begin_following_command_with_the_target_system_in_param1():
    dialect = get_dialect()
    assert MAV_CMD_DO_FOLLOW == dialect.MAV_CMD_DO_FOLLOW
    entry = dialect.enums["MAV_CMD"][MAV_CMD_DO_FOLLOW]
    assert entry.name == "MAV_CMD_DO_FOLLOW"
    assert "System ID" in entry.param[1]  # the target's system id (0: stop following)


@pytest.mark.parametrize("profile", PROFILES)
def test_the_item_follows_the_speed_change_and_the_rest_is_the_mission_without_it(profile):
    path = _path()
    plain = encode_path(path, FRAME, EncodingOptions(profile=profile, speed_m_s=100.0, chord_tolerance_m=5.0))
    options = EncodingOptions(profile=profile, speed_m_s=100.0, chord_tolerance_m=5.0, mother_system_id=251)
    named = encode_path(path, FRAME, options)
    follow = MissionItem(MAV_CMD_DO_FOLLOW, MAV_FRAME_MISSION, param1=251.0)
    assert named.items == (plain.items[0], follow, *plain.items[1:])
    assert named.items[0].command == MAV_CMD_DO_CHANGE_SPEED and named.items[2].command == MAV_CMD_NAV_WAYPOINT
    assert count_items(path, options) == len(named.items) == len(plain.items) + 1
    assert named.mission_length_m == plain.mission_length_m
    # Decoding ignores it for the path (bit for bit the same legs) and reports the mother it names.
    decoded, decoded_plain = decode_mission(named.items, FRAME), decode_mission(plain.items, FRAME)
    assert decoded.path == decoded_plain.path and decoded.speed_m_s == decoded_plain.speed_m_s
    assert decoded.skipped_commands == () and decoded.mother_system_id == 251
    assert decoded_plain.mother_system_id is None


def test_without_the_option_missions_are_unchanged_and_with_home_the_item_comes_after_speed():
    path = _path()
    assert EncodingOptions().mother_system_id is None
    assert encode_path(path, FRAME, EncodingOptions(speed_m_s=50.0, mother_system_id=None)) == encode_path(
        path, FRAME, EncodingOptions(speed_m_s=50.0)
    )
    items = encode_path(path, FRAME, EncodingOptions(leading_home_item=True, mother_system_id=7)).items
    assert [item.command for item in items[:3]] == [MAV_CMD_NAV_WAYPOINT, MAV_CMD_DO_FOLLOW, MAV_CMD_NAV_WAYPOINT]
    assert decode_mission(items, FRAME, skip_items=1).mother_system_id == 7


def test_the_last_do_follow_decides_and_zero_names_no_mother():
    items = encode_path(_path(), FRAME, EncodingOptions(mother_system_id=250)).items
    assert (
        decode_mission((*items, MissionItem(MAV_CMD_DO_FOLLOW, MAV_FRAME_MISSION, 251.0)), FRAME).mother_system_id
        == 251
    )
    assert (
        decode_mission((*items, MissionItem(MAV_CMD_DO_FOLLOW, MAV_FRAME_MISSION, 0.0)), FRAME).mother_system_id is None
    )
    with pytest.raises(EncodingError, match="not a MAVLink system id"):
        decode_mission((*items, MissionItem(MAV_CMD_DO_FOLLOW, MAV_FRAME_MISSION, 250.5)), FRAME)


@pytest.mark.parametrize("bad", [0, 256, -1, True, 250.0, "250"])
def test_a_mother_system_id_that_is_no_system_id_is_refused(bad):
    with pytest.raises(EncodingError, match="mother_system_id must be a MAVLink system id 1..255"):
        EncodingOptions(mother_system_id=bad)


@pytest.mark.parametrize("profile", PROFILES)
def test_qgc_plan_and_wpl_files_keep_the_item(profile, tmp_path):
    options = EncodingOptions(profile=profile, speed_m_s=100.0, chord_tolerance_m=5.0, mother_system_id=252)
    items = encode_path(_path(), FRAME, options).items
    plan_text = write_qgc_plan_text(items, cruise_speed_m_s=100.0)
    follow_entry = json.loads(plan_text)["mission"]["items"][1]
    assert follow_entry["command"] == MAV_CMD_DO_FOLLOW and follow_entry["params"][0] == 252
    from_plan = read_qgc_plan_text(plan_text)
    assert all(same_on_the_wire(a, b) for a, b in zip(items, from_plan, strict=True))
    file = tmp_path / "mission.waypoints"
    file.write_text(write_wpl_text(items))
    assert read_wpl_text(file.read_text()) == items
    loader = get_mavwp().MAVWPLoader()  # pymavlink's own reader of the file
    assert loader.load(str(file)) == len(items)
    assert (loader.wp(1).command, loader.wp(1).frame, loader.wp(1).param1) == (
        MAV_CMD_DO_FOLLOW,
        MAV_FRAME_MISSION,
        252,
    )
    for read_back in (from_plan, read_wpl_text(file.read_text())):
        decoded = decode_mission(read_back, FRAME)
        assert decoded.mother_system_id == 252
        assert decoded.path == decode_mission(read_back[:1] + read_back[2:], FRAME).path
