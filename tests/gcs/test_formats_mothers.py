"""Several mothers in the formats: the scenario's `mothers`, the plan's per-UAV mother and per-mother sequences,
through `recovery plan` and POST /plans, the plots' colours, the missions' DO_FOLLOW; and M = 1 as before.

The hand-made scenario: two mothers fly east at 150 m/s on parallel lines 60 km apart (21 at north 0, 22 at north
60 km, her service time 90 s), two UAVs beside each line and one far away, which nobody can reach.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from gcs.cli import main
from gcs.convert import path_from_model, plan_to_model
from gcs.plan_scenario import plan_scenario
from gcs.plots import distance_figure, mother_colour, paths_figure, timeline_figure, write_plots
from gcs.scenario_io import InvalidScenarioError, load_scenario, parse_scenario, to_problem
from gcs.schemas import PlanModel, ScenarioModel, UavPlanModel
from gcs.services.live_problem import frame_of
from gcs.services.missions import MissionSettings, build_mission
from links.mavlink_dialect import get_mavwp
from links.mission_encoding import decode_mission
from links.mission_files import read_wpl_text
from links.mission_items import MAV_CMD_DO_FOLLOW
from planner.fleet_problem import MAX_MOTHERS
from planner.solve import plan_recovery
from sim.config import SimConfig
from sim.mission_items import MissionItem as SimMissionItem
from sim.recovery import DEFAULT_CAPTURE_RADIUS_M
from sim.scenario import parse_scenario as parse_sim_scenario
from sim.simulator import Simulator
from tests.gcs.service_helpers import client_for, settings_for

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
TWO_MOTHERS = EXAMPLES / "two_mothers_60.json"


def _line(east_m: float, north_m: float, length_m: float = 300_000.0) -> dict:
    return {
        "start": {"east_m": east_m, "north_m": north_m, "heading_deg": 90.0},
        "segments": [{"kind": "line", "length_m": length_m}],
    }


def two_mothers_data() -> dict:
    return {
        "name": "two mothers, hand-made",
        "mothers": [
            {"system_id": 21, "speed_m_s": 150.0, "route": _line(0.0, 0.0)},
            {"system_id": 22, "speed_m_s": 150.0, "route": _line(0.0, 60_000.0), "service_time_s": 90.0},
        ],
        "uavs": [
            {"id": 1, "east_m": 20_000.0, "north_m": 0.0, "heading_deg": 90.0, "system_id": 11},
            {"id": 2, "east_m": 40_000.0, "north_m": -3_000.0, "heading_deg": 90.0},
            {"id": 3, "east_m": 20_000.0, "north_m": 60_000.0, "heading_deg": 90.0},
            {"id": 4, "east_m": 40_000.0, "north_m": 63_000.0, "heading_deg": 90.0},
            {"id": 5, "east_m": -80_000.0, "north_m": 200_000.0, "heading_deg": 0.0},
        ],
    }


def _issues(data: dict) -> dict[str, str]:
    with pytest.raises(InvalidScenarioError) as raised:
        parse_scenario(data)
    return {issue.field: issue.message for issue in raised.value.issues}


def _changed(edit) -> dict:
    data = two_mothers_data()
    edit(data)
    return data


def _mother_block() -> dict:
    return {"speed_m_s": 150.0, "route": _line(0.0, 0.0), "system_id": 21}


# ---------------------------------------------------------------- the scenario format


@pytest.mark.parametrize(
    ("edit", "field", "words"),
    [
        (lambda d: d.update(mother=_mother_block()), "mothers", "not both"),
        (lambda d: d.pop("mothers"), "mother", "give `mother` (one mother aircraft) or `mothers`"),
        (lambda d: d.update(mothers=[]), "mothers", "at least 1 item"),
        (lambda d: d.update(mothers=d["mothers"] * 5), "mothers", f"at most {MAX_MOTHERS} items"),
        (lambda d: d["mothers"][0].pop("system_id"), "mothers[0].system_id", "required field is missing"),
        (lambda d: d["mothers"][1].update(system_id=255), "mothers[1].system_id", "less than or equal to 254"),
        (lambda d: d["mothers"][1].update(system_id=True), "mothers[1].system_id", "valid integer"),
        (lambda d: d["mothers"][1].update(system_id=21), "mothers[1].system_id", "also mothers[0].system_id"),
        (lambda d: d["mothers"][1].update(system_id=11), "mothers[1].system_id", "also used by uavs[0].system_id"),
        # UAV 3 gives no system id: its id is its system id. UAV 1's id is what the simulator flies it as.
        (lambda d: d["mothers"][0].update(system_id=3), "mothers[0].system_id", "also used by uavs[2].id"),
        (lambda d: d["mothers"][0].update(system_id=1), "mothers[0].system_id", "also used by uavs[0].id"),
        (lambda d: d["mothers"][1].update(speed_m_s=0.5), "mothers[1].speed_m_s", "airspeed from 1 to 1000"),
        (lambda d: d["mothers"][1].update(service_time_s=0), "mothers[1].service_time_s", "greater than 0"),
        (lambda d: d["mothers"][0].update(colour="red"), "mothers[0].colour", "unknown field"),
        (lambda d: d["mothers"][0]["route"].update(segments=[]), "mothers[0].route.segments", "zero length"),
        (
            lambda d: d.update(committed_recovery_times_s=[100.0]),
            "committed_recovery_times_s",
            "give each mother hers, as mothers[i].committed_recovery_times_s",
        ),
        (
            lambda d: d["mothers"][1].update(committed_recovery_times_s=[100.0, "soon"]),
            "mothers[1].committed_recovery_times_s[1]",
            "valid number",
        ),
        (
            lambda d: d["mothers"][0].update(committed_recovery_times_s=[1e9]),
            "mothers[0].committed_recovery_times_s[0]",
            "less than or equal to 864000",
        ),
        (
            lambda d: d["mothers"][0].update(committed_recovery_times_s=100.0),
            "mothers[0].committed_recovery_times_s",
            "valid list",
        ),
    ],
)
def test_each_mistake_in_mothers_is_named_by_its_field(edit, field, words):
    issues = _issues(_changed(edit))
    assert field in issues, issues
    assert words in issues[field]


def test_a_missing_mother_is_named_beside_the_other_mistakes():
    data = two_mothers_data()
    del data["mothers"]
    data["uavs"][1]["heading_deg"] = "north"
    assert set(_issues(data)) == {"mother", "uavs[1].heading_deg"}


def test_the_papers_ga_is_refused_for_several_mothers(tmp_path, capsys):
    # The paper's GA is for one mother: refused, naming the field, exit 2 and no traceback.
    data = _changed(lambda d: d.update(solver={"method": "ga"}))
    file = tmp_path / "ga.json"
    file.write_text(json.dumps(data))
    assert main(["plan", str(file)]) == 2
    error = capsys.readouterr().err
    assert f"invalid scenario {file}: solver.method: 'ga' is the paper's GA for one mother" in error
    assert "Traceback" not in error


def test_the_simulator_reads_the_same_file_and_a_dumped_scenario(tmp_path):
    data = two_mothers_data()
    scenario = ScenarioModel.model_validate(data)
    dumped = scenario.model_dump(mode="json")
    # The other block and a mother's unset service time are left out, not null: the simulator refuses both.
    assert "mother" not in dumped and "service_time_s" not in dumped["mothers"][0]
    for document in (data, dumped):
        simulated = parse_sim_scenario(document)
        assert [(m.system_id, m.speed_m_s, m.service_time_s) for m in simulated.mothers] == [
            (21, 150.0, 60.0),
            (22, 150.0, 90.0),
        ]
    one = {key: value for key, value in copy.deepcopy(data).items() if key != "mothers"}
    single = ScenarioModel.model_validate({**one, "mother": _mother_block()})
    assert "mothers" not in single.model_dump(mode="json")
    example = parse_sim_scenario(json.loads(TWO_MOTHERS.read_text()))
    assert [m.system_id for m in example.mothers] == [250, 251] and len(example.uavs) == 60


# ---------------------------------------------------------------- the plan


def _check_plan_of_several(plan: PlanModel, scenario: ScenarioModel) -> None:
    """Each recovered UAV names its mother; each mother's sequence is hers, in time order, a service time apart."""
    assert plan.mothers is not None and plan.mother is None and scenario.mothers is not None
    uavs = {uav.id: uav for uav in plan.uavs}
    given = {m.system_id: m for m in scenario.mothers}
    claimed: list[int] = []
    for mother in plan.mothers:
        service_s = given[mother.system_id].service_time_s or scenario.recovery.service_time_s
        assert mother.service_time_s == service_s and mother.route == given[mother.system_id].route
        assert mother.recovered == len(mother.sequence) == len(mother.recovery_times_s)
        for uav_id, time_s in zip(mother.sequence, mother.recovery_times_s, strict=True):
            assert uavs[uav_id].mother_system_id == mother.system_id and uavs[uav_id].recovery_time_s == time_s
        gaps = [b - a for a, b in zip(mother.recovery_times_s, mother.recovery_times_s[1:], strict=False)]
        assert all(gap >= service_s - 1e-9 for gap in gaps), (mother.system_id, gaps)
        last_s = mother.recovery_times_s[-1] + service_s if mother.sequence else 0.0
        assert mother.completion_time_s == pytest.approx(last_s, abs=1e-9)
        claimed += mother.sequence
    assert sorted(claimed) == sorted(uav.id for uav in plan.uavs if uav.recovered)
    assert plan.recovered == len(claimed)
    assert plan.completion_time_s == pytest.approx(max(m.completion_time_s for m in plan.mothers), abs=1e-9)
    assert plan.sequence == sorted(claimed, key=lambda uav_id: uavs[uav_id].recovery_time_s)
    for uav in plan.uavs:
        assert (uav.mother_system_id is None) == (not uav.recovered)
        assert len(uav.windows_by_mother_s or []) == len(plan.mothers)
        if uav.recovered:
            assert uav.path is not None and uav.recovery_time_s is not None
            assert uav.path.length_m == pytest.approx(plan.uav.speed_m_s * uav.recovery_time_s, abs=1e-6)
            index = [m.system_id for m in plan.mothers].index(uav.mother_system_id)
            # It meets her: its recovery pose is where her route puts her at its recovery time.
            mother = plan.mothers[index]
            at = path_from_model(mother.route).sample([mother.speed_m_s * uav.recovery_time_s])
            assert uav.recovery_pose.east_m == pytest.approx(float(at.east_m[0]), abs=1e-3)
            assert uav.recovery_pose.north_m == pytest.approx(float(at.north_m[0]), abs=1e-3)
            assert any(a - 1e-9 <= uav.recovery_time_s <= b + 1e-9 for a, b in uav.windows_by_mother_s[index])
        else:
            assert uav.reason


def test_recovery_plan_with_two_mothers(tmp_path, capsys):
    data = two_mothers_data()
    file = tmp_path / "two.json"
    file.write_text(json.dumps(data))
    assert main(["plan", str(file), "-o", str(tmp_path / "plan.json"), "--plot", str(tmp_path / "plots")]) == 0
    summary = capsys.readouterr().err
    document = json.loads((tmp_path / "plan.json").read_text())
    plan = PlanModel.model_validate(document)
    _check_plan_of_several(plan, ScenarioModel.model_validate(data))
    # Both lines have their two UAVs recovered by their own mother; UAV 5 is nobody's.
    assert {m.system_id: sorted(m.sequence) for m in plan.mothers} == {21: [1, 2], 22: [3, 4]}
    assert "mother" not in document and document["uavs"][4]["mother_system_id"] is None
    assert "4/5 recovered" in summary.splitlines()[0]
    assert "mother 21 2 (completion" in summary and "mother 22 2 (completion" in summary
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == ["distance.png", "paths.png", "timeline.png"]


def test_post_plans_with_two_mothers(tmp_path):
    data = two_mothers_data()
    with client_for(settings_for(tmp_path)) as client:
        response = client.post("/plans", json=data)
        assert response.status_code == 201, response.text
        record = response.json()
        plan = PlanModel.model_validate(record["plan"])
        _check_plan_of_several(plan, ScenarioModel.model_validate(data))
        assert record["scenario"]["mothers"][1]["service_time_s"] == 90.0 and "mother" not in record["scenario"]
        assert client.get(f"/plans/{record['id']}").json() == record
        png = client.get(f"/plans/{record['id']}/plot/paths.png")
        assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n"
        # The mission names the UAV's mother, for pymavlink's own reader of the file too.
        wpl = client.get(f"/plans/{record['id']}/missions/4", params={"format": "wpl"})
        assert wpl.status_code == 200
        file = tmp_path / "uav4.waypoints"
        file.write_text(wpl.text)
        loader = get_mavwp().MAVWPLoader()
        loader.load(str(file))
        follows = [loader.wp(i) for i in range(loader.count()) if loader.wp(i).command == MAV_CMD_DO_FOLLOW]
        assert [int(item.param1) for item in follows] == [22]
        assert decode_mission(read_wpl_text(wpl.text), frame_of(plan.origin)).mother_system_id == 22
        # None of its mothers is the service's (its one mother, 250): a live plan cannot replace it.
        refused = client.post("/plans", json={"source": "live", "replaces": record["id"]})
        assert refused.status_code == 422
        assert refused.json()["detail"][0]["field"] == "replaces"
        assert "21, 22" in refused.json()["detail"][0]["message"]


def _without_mother(entry: UavPlanModel) -> UavPlanModel:
    return UavPlanModel.model_validate(entry.model_dump(exclude={"mother_system_id", "windows_by_mother_s"}))


def test_missions_of_a_two_mother_plan_name_their_mother_and_decode_to_the_same_path():
    plan = plan_scenario(ScenarioModel.model_validate(two_mothers_data()))
    frame = frame_of(plan.origin)
    plain_plan = plan.model_copy(update={"uavs": [_without_mother(uav) for uav in plan.uavs]})
    for uav in plan.uavs:
        if not uav.recovered:
            continue
        mission = build_mission(plan, uav.id, MissionSettings())
        plain = build_mission(plain_plan, uav.id, MissionSettings())
        follows = [item for item in mission.items if item.command == MAV_CMD_DO_FOLLOW]
        assert [item.param1 for item in follows] == [float(uav.mother_system_id)]
        assert mission.items[1] == follows[0]  # right after the speed change, in force from the start
        assert len(mission.items) == len(plain.items) + 1 and not any(
            item.command == MAV_CMD_DO_FOLLOW for item in plain.items
        )
        decoded, decoded_plain = decode_mission(mission.items, frame), decode_mission(plain.items, frame)
        assert decoded.mother_system_id == uav.mother_system_id and decoded_plain.mother_system_id is None
        assert decoded.path == decoded_plain.path
        assert decoded.path.length_m == pytest.approx(uav.path.length_m, abs=1.0)


@pytest.mark.timeout(120)
def test_the_simulator_flies_the_missions_and_each_mother_captures_her_own_uavs():
    """The plan's missions flown by the simulator (in-process, from t = 0, as the plan's epoch): each recovered UAV
    is captured by the mother the plan gives it, by its own rule (capture radius and heading), at its planned time
    less the capture radius over the closing speed; the UAV nobody recovers is captured by nobody."""
    data = two_mothers_data()
    plan = plan_scenario(ScenarioModel.model_validate(data))
    simulator = Simulator(SimConfig(parse_sim_scenario(data), speedup=0.0, link_urls=("udpin:127.0.0.1:0",)))
    try:
        for uav in plan.uavs:
            if uav.recovered:
                mission = build_mission(plan, uav.id, MissionSettings())
                simulator.aircraft[uav.id].navigator.replace_mission(
                    tuple(
                        SimMissionItem(
                            seq, item.frame, item.command, 0, item.autocontinue, *item.params(), item.x, item.y, item.z
                        )
                        for seq, item in enumerate(mission.items)
                    )
                )
        end_s = max(uav.recovery_time_s or 0.0 for uav in plan.uavs) + 30.0
        while simulator.time_s < end_s:
            simulator.step()
        captures = {e.uav_id: e for e in simulator.recovery.events if e.kind == "capture"}
    finally:
        simulator.close()
    early_s = DEFAULT_CAPTURE_RADIUS_M / (150.0 - plan.uav.speed_m_s)
    assert set(captures) == {uav.id for uav in plan.uavs if uav.recovered}
    for uav in plan.uavs:
        if uav.recovered:
            assert captures[uav.id].mother_id == uav.mother_system_id
            # Within 1.5 s but for UAV 2, whose homotopy-1 path joins arcs of 2 and 10.5 km radius with no line
            # between: the simulator's guidance cuts those joins (213 m off the path, 2.5 s early at its end), a
            # shape its encoding contract (tests/sim/test_encoded_paths.py) does not cover; it is taken 5.2 s late.
            assert captures[uav.id].time_s == pytest.approx(uav.recovery_time_s - early_s, abs=6.0), uav.id


def test_plots_draw_each_mother_and_her_recoveries_in_her_colour():
    from matplotlib.colors import to_rgba

    plan = plan_scenario(ScenarioModel.model_validate(two_mothers_data()))
    colour_of = {m.system_id: mother_colour(index) for index, m in enumerate(plan.mothers)}
    assert to_rgba(colour_of[21]) != to_rgba(colour_of[22])
    lines = {line.get_gid(): line for line in paths_figure(plan).axes[0].lines if line.get_gid()}
    for system_id, colour in colour_of.items():
        assert to_rgba(lines[f"route {system_id}"].get_color()) == to_rgba(colour)
    for uav in plan.uavs:
        if uav.recovered:
            expected = to_rgba(colour_of[uav.mother_system_id])
            assert to_rgba(lines[f"path {uav.id}"].get_color()) == expected
            assert to_rgba(lines[f"recovery {uav.id}"].get_color()) == expected
        else:
            assert f"path {uav.id}" not in lines
    distances = {line.get_gid(): line for line in distance_figure(plan).axes[0].lines if line.get_gid()}
    assert to_rgba(distances["path 3"].get_color()) == to_rgba(colour_of[22])
    # The timeline: a panel per mother, with her UAVs only, and one for the UAV nobody recovers.
    panels = timeline_figure(plan).axes
    assert [axes.get_title().split(":")[0] for axes in panels] == ["mother 21", "mother 22", "not recovered"]
    assert [[t.get_text() for t in axes.get_yticklabels()] for axes in panels] == [
        ["UAV 1", "UAV 2"],
        ["UAV 3", "UAV 4"],
        ["UAV 5"],
    ]
    assert to_rgba(panels[1].collections[0].get_facecolor()[0], alpha=1.0) == to_rgba(colour_of[22])


# ---------------------------------------------------------------- one mother, as before


def _plan_json(scenario: ScenarioModel) -> dict:
    document = plan_scenario(scenario).model_dump(mode="json")
    document["solver"].pop("runtime_s")
    return document


@pytest.mark.parametrize("name", ["swarm10_straight", "swarm10_maneuvering"])
def test_one_mother_plans_as_before(name, tmp_path, capsys):
    file = EXAMPLES / f"{name}.json"
    scenario = load_scenario(file)
    # `recovery plan` writes what the single-mother planner's plan is in the format of one mother: none of the
    # fields of several mothers, byte for byte the JSON of plan_to_model (the run time aside).
    assert main(["plan", str(file), "-o", str(tmp_path / "plan.json")]) == 0
    capsys.readouterr()
    text = (tmp_path / "plan.json").read_text()
    written = json.loads(text)
    direct = plan_to_model(plan_recovery(to_problem(scenario)), scenario)
    direct = direct.model_copy(update={"solver": direct.solver.model_copy(update={"runtime_s": 0.0})})
    written["solver"]["runtime_s"] = 0.0
    assert PlanModel.model_validate(written).model_dump_json(indent=2) + "\n" == direct.model_dump_json(indent=2) + "\n"
    assert text == json.dumps(json.loads(text), indent=2) + "\n"  # what model_dump_json(indent=2) writes
    assert not set(written) & set(PlanModel.SEVERAL_MOTHERS_FIELDS)
    assert not any(set(uav) & set(UavPlanModel.SEVERAL_MOTHERS_FIELDS) for uav in written["uavs"])
    assert list(written) == [name for name in PlanModel.model_fields if name not in PlanModel.SEVERAL_MOTHERS_FIELDS]
    # A one-element `mothers` list is one mother too, planned by the same planner: the same plan, written in
    # the format of its scenario (each UAV naming her, her sequence in `mothers`).
    assert scenario.mother is not None
    mother = scenario.mother.model_dump(mode="json")
    listed = scenario.model_copy(update={"mother": None, "mothers": None}).model_dump(mode="json")
    listed["mothers"] = [{"system_id": mother["system_id"], "speed_m_s": mother["speed_m_s"], "route": mother["route"]}]
    one, single = _plan_json(ScenarioModel.model_validate(listed)), _plan_json(scenario)
    (her,) = one.pop("mothers")
    assert her["sequence"] == single["sequence"] and her["completion_time_s"] == single["completion_time_s"]
    assert one.pop("route_warnings") == [] and one.pop("mother_conflicts") == []
    assert one.pop("min_mother_separation_m") is None
    for uav in one["uavs"]:
        assert uav.pop("mother_system_id") == (mother["system_id"] if uav["recovered"] else None)
        assert uav.pop("windows_by_mother_s") == [uav["windows_s"]]
    assert one == {key: value for key, value in single.items() if key != "mother"}


# ---------------------------------------------------------------- the bundled example


@pytest.mark.timeout(240)
def test_the_two_mothers_example_shares_the_work_and_beats_either_mother_alone(tmp_path, capsys):
    assert main(["plan", str(TWO_MOTHERS), "-o", str(tmp_path / "plan.json")]) == 0
    capsys.readouterr()
    scenario = load_scenario(TWO_MOTHERS)
    plan = PlanModel.model_validate_json((tmp_path / "plan.json").read_text())
    _check_plan_of_several(plan, scenario)
    assert plan.uav_count == 60 and plan.recovered >= 57 and plan.separation_ok
    assert [m.system_id for m in plan.mothers] == [250, 251] and all(m.recovered >= 10 for m in plan.mothers)
    data = json.loads(TWO_MOTHERS.read_text())
    alone = []
    for entry in data["mothers"]:
        single = {key: value for key, value in data.items() if key != "mothers"}
        single["mother"] = {"speed_m_s": entry["speed_m_s"], "route": entry["route"], "system_id": entry["system_id"]}
        alone.append(_plan_json(ScenarioModel.model_validate(single)))
    best = max(alone, key=lambda p: (p["recovered"], -p["completion_time_s"]))
    assert plan.recovered > best["recovered"] or (
        plan.recovered == best["recovered"] and plan.completion_time_s < best["completion_time_s"]
    ), (plan.recovered, plan.completion_time_s, [(p["recovered"], p["completion_time_s"]) for p in alone])


def test_a_plan_of_several_mothers_needs_its_mothers():
    plan = plan_scenario(ScenarioModel.model_validate(two_mothers_data())).model_dump(mode="json")
    plan["mother"] = _mother_block()
    with pytest.raises(ValueError, match="either `mother`"):
        PlanModel.model_validate(plan)
    plan.pop("mother")
    plan.pop("mothers")
    with pytest.raises(ValueError, match="either `mother`"):
        PlanModel.model_validate(plan)


def test_write_plots_of_two_mothers(tmp_path):
    plan = plan_scenario(ScenarioModel.model_validate(two_mothers_data()))
    files = write_plots(plan, tmp_path)
    assert all(file.stat().st_size > 1000 for file in files)
