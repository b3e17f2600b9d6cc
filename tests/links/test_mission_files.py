"""QGC .plan and WPL 110 exports: pymavlink's own loader reads the WPL, both files read back item for item."""

import json

import numpy as np
import pytest

from links.geodesy import GeodeticPoint, LocalFrame
from links.mavlink_dialect import get_mavwp
from links.mission_encoding import PROFILES, EncodingOptions, encode_path
from links.mission_files import (
    MissionFileError,
    read_qgc_plan_text,
    read_wpl_text,
    write_qgc_plan_text,
    write_wpl_text,
)
from links.mission_items import same_on_the_wire, to_deg_e7
from tests.links.path_fixtures import random_path

FRAME = LocalFrame(GeodeticPoint(-35.3632, 149.1652, 584.0))


def _mission(profile):
    path = random_path(np.random.default_rng(3), segment_count=6)
    return encode_path(path, FRAME, EncodingOptions(profile=profile, speed_m_s=100.0, chord_tolerance_m=5.0)).items


@pytest.mark.parametrize("profile", PROFILES)
def test_wpl_loads_in_pymavlink_mavwp_item_for_item(profile, tmp_path):
    items = _mission(profile)
    file = tmp_path / "mission.waypoints"
    file.write_text(write_wpl_text(items))
    loader = get_mavwp().MAVWPLoader()
    assert loader.load(str(file)) == len(items)
    for index, item in enumerate(items):
        loaded = loader.wp(index)
        assert (loaded.seq, loaded.command, loaded.frame) == (index, item.command, item.frame)
        assert loaded.param1 == pytest.approx(item.param1) and loaded.param3 == pytest.approx(item.param3)
        if item.is_position:
            assert to_deg_e7(loaded.x) == item.x and to_deg_e7(loaded.y) == item.y
        assert loaded.z == pytest.approx(item.z)
    assert read_wpl_text(file.read_text()) == items


@pytest.mark.parametrize("profile", PROFILES)
def test_qgc_plan_is_mission_version_2_and_reads_back(profile):
    items = _mission(profile)
    text = write_qgc_plan_text(items, cruise_speed_m_s=100.0)
    document = json.loads(text)
    assert document["fileType"] == "Plan" and document["mission"]["version"] == 2
    plan_items = document["mission"]["items"]
    assert [entry["command"] for entry in plan_items] == [item.command for item in items]
    assert all(len(entry["params"]) == 7 and entry["type"] == "SimpleItem" for entry in plan_items)
    assert document["mission"]["plannedHomePosition"][:2] == pytest.approx([items[1].lat_deg, items[1].lon_deg])
    back = read_qgc_plan_text(text)
    assert all(same_on_the_wire(a, b) for a, b in zip(items, back, strict=True))


def test_bad_files_raise_typed_errors():
    with pytest.raises(MissionFileError, match="QGC WPL 110"):
        read_wpl_text("QGC WPL 100\n")
    with pytest.raises(MissionFileError, match="12 fields"):
        read_wpl_text("QGC WPL 110\n0 1 0 16 0 0\n")
    with pytest.raises(MissionFileError, match="version 2"):
        read_qgc_plan_text('{"fileType": "Plan", "mission": {"version": 1}}')
