"""`recovery mission` / `recovery upload` from a plan file for several mothers: each UAV's mission names its own
mother (DO_FOLLOW, param1 her system id), item for item the mission the service builds from the same plan; a plan
for one mother names none. The plan is `recovery plan`'s own output for the hand-made two-mother scenario of
tests/gcs/test_formats_mothers.py (two parallel routes 60 km apart: UAVs 1-2 beside mother 21, 3-4 beside 22).
"""

from __future__ import annotations

import json

import pytest

from gcs.cli import main
from gcs.schemas import PlanModel
from gcs.services.missions import MissionSettings, build_mission
from links.geodesy import GeodeticPoint, LocalFrame
from links.mission_encoding import decode_mission
from links.mission_items import MAV_CMD_DO_FOLLOW, MissionItem
from links.plan_paths import PlanFileError, read_plan_paths
from tests.gcs.test_formats_mothers import two_mothers_data


def _items(document: dict) -> list[MissionItem]:
    return [MissionItem(i["command"], i["frame"], *i["params"], i["x"], i["y"], i["z"]) for i in document["items"]]


@pytest.fixture(scope="module")
def two_mothers_plan(tmp_path_factory) -> dict:
    folder = tmp_path_factory.mktemp("mothers")
    scenario = folder / "scenario.json"
    scenario.write_text(json.dumps(two_mothers_data()))
    plan_file = folder / "plan.json"
    assert main(["plan", str(scenario), "--output", str(plan_file)]) == 0
    return {"file": plan_file, "document": json.loads(plan_file.read_text())}


def test_each_mission_names_the_uavs_mother_as_the_service_does(two_mothers_plan, capsys):
    document = two_mothers_plan["document"]
    plan = PlanModel.model_validate(document)
    mothers_seen = set()
    recovered = [u for u in document["uavs"] if u["recovered"]]
    assert len(recovered) == 4  # the far UAV (5) is recovered by nobody
    for uav in recovered:
        capsys.readouterr()
        assert main(["mission", str(two_mothers_plan["file"]), "--uav", str(uav["id"])]) == 0
        items = _items(json.loads(capsys.readouterr().out))
        follows = [item for item in items if item.command == MAV_CMD_DO_FOLLOW]
        assert [int(item.param1) for item in follows] == [uav["mother_system_id"]]
        origin = document["origin"]
        frame = LocalFrame(GeodeticPoint(origin["lat_deg"], origin["lon_deg"], origin["alt_m"]))
        assert decode_mission(items, frame).mother_system_id == uav["mother_system_id"]
        assert items == list(build_mission(plan, uav["id"], MissionSettings()).items)
        mothers_seen.add(uav["mother_system_id"])
    assert mothers_seen == {21, 22}  # each line's UAVs go to the mother beside them


def test_a_plan_for_one_mother_names_none(tmp_path, capsys):
    data = two_mothers_data()
    data["mother"] = data.pop("mothers")[0]
    data["uavs"] = data["uavs"][:2]
    scenario, plan_file = tmp_path / "scenario.json", tmp_path / "plan.json"
    scenario.write_text(json.dumps(data))
    assert main(["plan", str(scenario), "--output", str(plan_file)]) == 0
    capsys.readouterr()
    assert main(["mission", str(plan_file), "--uav", "1"]) == 0
    items = _items(json.loads(capsys.readouterr().out))
    assert MAV_CMD_DO_FOLLOW not in [item.command for item in items]


@pytest.mark.parametrize("bad", [0, 256, -3, 2.5, "21", True])
def test_a_mother_system_id_that_is_no_system_id_is_refused_naming_the_field(two_mothers_plan, bad):
    document = json.loads(json.dumps(two_mothers_plan["document"]))
    document["uavs"][1]["mother_system_id"] = bad
    with pytest.raises(PlanFileError, match=r"uavs\[1\]\.mother_system_id: must be a MAVLink system id"):
        read_plan_paths(document)


def test_null_and_absent_mother_name_none(two_mothers_plan):
    document = json.loads(json.dumps(two_mothers_plan["document"]))
    document["uavs"][0]["mother_system_id"] = None
    del document["uavs"][1]["mother_system_id"]
    plan = read_plan_paths(document)
    assert plan.uavs[0].mother_system_id is None and plan.uavs[1].mother_system_id is None
    assert plan.uavs[2].mother_system_id == two_mothers_plan["document"]["uavs"][2]["mother_system_id"]
